"""Faults, resets, corruption and heartbeat loss, firmware in the loop."""

from __future__ import annotations

import random
import threading
import time

import pytest
import snp_protocol as sp
from snp_host.device import BoardResetError, DeviceLink
from snp_host.interfaces import DeviceError

from .conftest import pulse_for, table


def wait_event(link: DeviceLink, kind: str, timeout_s: float, since: int = 0, emu=None):
    """First `kind` event after index `since`, within `timeout_s` of board time (when `emu`
    is given: the loaded CI machine may run the board well below real time) or wall time."""
    clock = (lambda: emu.board_time_us() / 1e6) if emu is not None else time.monotonic
    deadline = clock() + timeout_s
    while clock() < deadline:
        for ev in list(link.events)[since:]:
            if ev.kind == kind:
                return ev
        time.sleep(0.01)
    raise AssertionError(f"no {kind} event in {timeout_s} s: {[e.kind for e in link.events]}")


def test_hx711_unplugged_is_reported_within_200ms(emu, board):
    board.scale.ensure_streaming()
    board.link.ring.wait_total(board.link.ring.total + 8, 3.0)
    n = len(board.link.events)
    emu.inject("hx711_unplug")
    t_unplug_us = emu.board_time_us()
    first = wait_event(board.link, "fault", 1.0, n, emu)  # HX711_NOT_READY: no data-ready
    assert first.detail["code"] in ("HX711_NOT_READY", "HX711_UNPLUGGED")
    assert first.detail["t_us"] - t_unplug_us <= 200_000
    deadline = time.monotonic() + 5
    while not any(e.kind == "fault" and e.detail["code"] == "HX711_UNPLUGGED"
                  for e in list(board.link.events)[n:]):
        assert time.monotonic() < deadline, [e.detail for e in list(board.link.events)[n:]]
        time.sleep(0.01)
    unplugged = next(e for e in list(board.link.events)[n:]
                     if e.kind == "fault" and e.detail["code"] == "HX711_UNPLUGGED")
    assert unplugged.detail["latched"]
    print(f"unplug: first fault {first.detail['code']} after "
          f"{(first.detail['t_us'] - t_unplug_us) / 1000:.1f} ms, HX711_UNPLUGGED after "
          f"{(unplugged.detail['t_us'] - t_unplug_us) / 1000:.1f} ms (board time)")
    with pytest.raises(DeviceError):
        board.scale.tare()
    with pytest.raises(DeviceError, match="kept its faults"):
        board.clear_faults(["HX711_UNPLUGGED"])  # still unplugged: the cause persists
    emu.inject("hx711_plug")


def test_mcu_reset_mid_stream_reconnects_and_reports(emu, board):
    board.scale.ensure_streaming()
    ring = board.link.ring
    ring.wait_total(ring.total + 8, 3.0)
    epoch = ring.epoch
    board.gripper.move_to(5.0, 200.0)
    failure: list[BaseException] = []

    def slow_move() -> None:
        try:
            board.gripper.move_to(65.0, 10.0)  # 6 s: the reset lands in the middle
        except BaseException as exc:  # noqa: BLE001
            failure.append(exc)

    t = threading.Thread(target=slow_move)
    t.start()
    time.sleep(0.5)
    n = len(board.link.events)
    emu.inject("reset")
    t.join(timeout=10)
    assert failure and isinstance(failure[0], BoardResetError), failure
    ev = wait_event(board.link, "reset", 2.0, n, emu)
    assert ev.detail["reset_flags"] == ["EXTERNAL"]
    wait_event(board.link, "reconnected", 2.0, n, emu)
    assert ring.epoch == epoch + 1
    total = ring.total
    assert ring.wait_total(total + 16, 5.0), "streaming did not resume after the reset"
    assert board.info.reset_flags == ["EXTERNAL"]
    time.sleep(0.3)
    # not retried: the gripper did not go on to 65 mm after the reset
    assert board.gripper.aperture_mm() < 65.0


def test_uart_corruption_never_moves_wrongly(emu, board):
    pts = table(board)
    board.scale.ensure_streaming()  # sample batches add board->host traffic to corrupt
    emu.inject("uart_corrupt", rate=1e-3, dir="both")
    rng = random.Random(4)
    done = failed = 0
    for _ in range(40):
        target = round(rng.uniform(2.0, 70.0), 2)
        try:
            r = board.gripper.move_to(target, 400.0)
        except DeviceError as exc:
            failed += 1
            assert str(exc)  # failed clearly
            continue
        done += 1
        assert r.aperture_mm == pytest.approx(target, abs=0.01)
        t_done_us = emu.board_time_us()
        frame = emu.wait_servo(lambda f, t=t_done_us: f.t_board_us > t, 2.0)
        assert abs(frame.pulse_us - pulse_for(pts, target)) <= 1.0
    st = emu.status()
    rs = board.link.ring.stats()
    print(f"samples lost to corruption {rs.lost}, duplicated {rs.duplicated}")
    assert rs.duplicated == 0
    print(f"corruption: {done} done, {failed} failed, {st['uart_corrupted']} bytes corrupted, "
          f"link {board.link.stats}")
    assert st["uart_corrupted"] > 0
    assert done >= 30


def test_heartbeat_loss_reaches_the_safe_state(emu, board):
    timeout_s = board.config.get("HEARTBEAT_TIMEOUT_S")
    board.gripper.move_to(5.0, 200.0)
    board.link.command(sp.Vibrate(duty_pct=60, duration_s=30.0))
    board.link.command(sp.SetAperture(aperture_mm=65.0, speed_mm_s=5.0))
    time.sleep(0.1)
    assert emu.vibrator().on
    n = len(board.link.events)
    t0 = emu.board_time_us()
    board.link.heartbeat_enabled = False
    ev = wait_event(board.link, "fault", timeout_s + 1.0, n, emu)
    assert ev.detail["code"] == "HEARTBEAT_LOSS"
    assert ev.detail["t_us"] - t0 <= (timeout_s + 0.6) * 1e6
    time.sleep(0.1)
    assert emu.vibrator() == (0.0, False)
    held = emu.servo().pulse_us
    time.sleep(0.3)
    assert emu.servo().pulse_us == held  # motion stopped, position held
    assert all(emu.pin("B5") for _ in range(5))  # D13 LED steady on: fault latched
    board.link.heartbeat_enabled = True
    with pytest.raises(DeviceError, match="FAULTED"):
        board.gripper.move_to(30.0, 50.0)  # latched until cleared
    assert "HEARTBEAT_LOSS" in board.faults()
    board.clear_faults(["HEARTBEAT_LOSS"])
    assert "HEARTBEAT_LOSS" not in board.faults()
    assert board.gripper.move_to(30.0, 200.0).reached


@pytest.mark.parametrize("fault,flag,latched", [("brownout", "BROWN_OUT", "BROWNOUT_RESET")])
def test_brownout_is_reported_and_latched(emu, board, fault, flag, latched):
    n = len(board.link.events)
    emu.inject(fault)
    ev = wait_event(board.link, "reset", 2.0, n, emu)
    assert ev.detail["reset_flags"] == [flag]
    wait_event(board.link, "reconnected", 2.0, n, emu)
    assert latched in board.faults()
    with pytest.raises(DeviceError, match="FAULTED"):
        board.gripper.move_to(30.0, 50.0)
    board.clear_faults([latched])
    assert board.gripper.move_to(30.0, 200.0).reached


def test_uart_byte_loss_never_moves_wrongly(emu, board):
    pts = table(board)
    board.scale.ensure_streaming()
    emu.inject("uart_drop", rate=1e-3, dir="both")
    rng = random.Random(7)
    done = 0
    for _ in range(20):
        target = round(rng.uniform(2.0, 70.0), 2)
        try:
            r = board.gripper.move_to(target, 400.0)
        except DeviceError as exc:
            assert str(exc)
            continue
        done += 1
        t_done_us = emu.board_time_us()
        frame = emu.wait_servo(lambda f, t=t_done_us: f.t_board_us > t, 2.0)
        assert r.aperture_mm == pytest.approx(target, abs=0.01)
        assert abs(frame.pulse_us - pulse_for(pts, target)) <= 1.0
    assert done >= 15 and board.link.ring.stats().duplicated == 0


def test_first_move_after_a_reset_is_slewed_from_where_the_plates_were(emu, board):
    # The firmware cannot know the plates' position after a boot, so its first move is a
    # jump at full servo speed: the host sends the last reported aperture first.
    pts = table(board)
    board.gripper.move_to(60.0, 200.0)
    time.sleep(1.2)                                   # a heartbeat after the move
    n = len(board.link.events)
    emu.inject("reset")
    wait_event(board.link, "reconnected", 3.0, n, emu)
    assert board.gripper.reanchor_mm == pytest.approx(60.0, abs=0.5)
    pulses: list[float] = []
    emu.on_servo(lambda r: pulses.append(r.pulse_us))
    board.gripper.move_to(20.0, 40.0)                 # 1 s of slew from 60 mm
    seen = [p for p in pulses if p > 0]
    assert seen and seen[0] == pytest.approx(pulse_for(pts, 60.0), abs=3.0), seen[:5]
    lo, hi = sorted((pulse_for(pts, 60.0), pulse_for(pts, 20.0)))
    ramp = {round(p) for p in seen if lo + 5 < p < hi - 5}
    assert len(ramp) >= 10, seen                     # a slew, not one jump
    assert board.gripper.reanchor_mm is None
