"""Faults that strike DURING a pick, on the whole co-simulated station: the real firmware in
the emulator, the device link over the pty, the orchestrator's cycle, the trial store and
Zenoh. Each fault is injected at a named moment of the pick (an operator's session watches
tel/phase), and the test checks what an operator relies on: the trial ends with a clear
status and error text, it is stored and published like any trial, the station is left
safe, and once the cause is gone the next pick on the same station succeeds."""

from __future__ import annotations

import threading
import time

import pytest

from ..device.conftest import pulse_for, table
from .conftest import served_station
from .faults_helpers import (
    assert_failed_clearly,
    assert_safe,
    assert_stored_and_published,
    operator_clear,
    stored,
    stored_ids,
    target_g,
    wait_link_event,
)


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    """No calibration picks: the mass model is fitted from the shipped seed trials alone."""
    yield from served_station(tmp_path_factory.mktemp("faults"), "faults", 11, ())


def test_mcu_reset_mid_spread_is_stored_published_safe_and_the_next_pick_succeeds(station, watch):
    emu, link = station.emulator, station.board.link
    before = stored_ids(station)
    n_events = len(link.events)

    def reset_once_spreading() -> None:
        p0 = emu.servo().pulse_us
        emu.wait_servo(lambda r: abs(r.pulse_us - p0) > 20.0, 30.0)  # the plates are opening
        emu.inject("reset")

    injected = watch.when("spread", reset_once_spreading)
    t0 = time.monotonic()
    row = station.pick(target_g(station))
    print(f"reset mid-spread: {row.status} after {time.monotonic() - t0:.1f} s")
    assert injected.is_set(), "the reset was never injected (no spread phase seen)"
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    assert rec.error.startswith("gripper: board reset (EXTERNAL)"), rec.error
    assert ("spread", "failed") in watch.phases(row.trial_id, until=("spread", "failed"))
    ev = wait_link_event(station, "reset", n_events)
    assert ev.detail["reset_flags"] == ["EXTERNAL"]
    wait_link_event(station, "reconnected", n_events)
    assert_safe(station)

    row2 = station.pick(target_g(station))
    assert row2.status == "ok", row2
    assert row2.picked_g is not None
    assert_stored_and_published(station, row2.trial_id, "ok")
    after = stored_ids(station)
    assert before <= after and after - before == {row.trial_id, row2.trial_id}


def test_mcu_reset_while_weighing_the_held_portion_ends_the_trial(station, watch):
    """No board operation is in flight over the reset (the host only reads the stream): the
    trial must still not carry on as if nothing happened."""
    emu = station.emulator
    before = stored_ids(station)
    injected = watch.when("weigh_held", lambda: emu.inject("reset"))
    row = station.pick(target_g(station), method="closed_loop")
    assert injected.is_set()
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    assert "board reset (EXTERNAL)" in rec.error, rec.error
    assert [a.kind for a in rec.actions] == [], "the trial went on after the reset"
    assert_safe(station)
    assert stored_ids(station) - before == {row.trial_id} and before <= stored_ids(station)


def test_brownout_mid_move_latches_and_the_operator_clear_releases_it(station, watch):
    """A brown-out resets the board and latches BROWNOUT_RESET: the trial names the reset,
    the board stays in its safe state, and one operator clear (the cause is gone) frees it."""
    emu, board = station.emulator, station.board
    injected = watch.when("approach", lambda: emu.inject("brownout"))
    row = station.pick(target_g(station))
    assert injected.is_set()
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    assert "BROWN_OUT" in rec.error, rec.error
    deadline = time.monotonic() + 10.0
    while "BROWNOUT_RESET" not in board.latched_faults():  # latched at boot, after the handshake
        assert time.monotonic() < deadline, board.faults()
        time.sleep(0.1)
    assert_safe(station, faulted=True)
    cleared = operator_clear(station)
    assert cleared.ok, cleared
    assert board.latched_faults() == []


def test_hx711_unplugged_mid_spread_halts_the_pick_where_it_is(station, watch):
    """The board latches HX711_UNPLUGGED and halts while the plates spread: the trial ends
    there (the portion is not carried to the tray by a halted board) with the fault named."""
    emu, board = station.emulator, station.board

    def unplug_once_spreading() -> None:
        p0 = emu.servo().pulse_us
        emu.wait_servo(lambda r: abs(r.pulse_us - p0) > 20.0, 30.0)
        emu.inject("hx711_unplug")

    injected = watch.when("spread", unplug_once_spreading)
    row = station.pick(target_g(station))
    assert injected.is_set()
    try:
        assert_failed_clearly(station, watch, row, "device_fault")
        rec = stored(station, row.trial_id)
        assert "HX711_UNPLUGGED" in rec.error, rec.error
        phases = {p for p, _ in watch.phases(row.trial_id, until=("spread", "failed"))}
        assert "transfer" not in phases and "drop" not in phases, phases
        assert "HX711_UNPLUGGED" in board.latched_faults()
        assert_safe(station, faulted=True)
    finally:  # the operator's fix, whatever the outcome, for the tests after this one
        emu.inject("hx711_plug")
        deadline = time.monotonic() + 10.0
        while not operator_clear(station).ok and time.monotonic() < deadline:
            time.sleep(0.2)
    assert board.latched_faults() == []


def test_hx711_unplugged_while_weighing_is_a_scale_fault_then_clear_and_pick(station, watch):
    """What the operator does after a latched board fault: fix the cause (plug the HX711
    back in), then send `stop` with `clear: true` (`snp_host.service.client.call(session,
    station, "stop", {"clear": True})`), which clears the board's latched faults; it is
    refused, naming them, while the cause persists (until the HX711 samples again)."""
    emu, board = station.emulator, station.board
    before = stored_ids(station)
    injected = watch.when("weigh_before", lambda: emu.inject("hx711_unplug"))
    t0 = time.monotonic()
    row = station.pick(target_g(station), method="closed_loop")
    print(f"HX711 unplugged while weighing: {row.status} after {time.monotonic() - t0:.1f} s")
    assert injected.is_set()
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    assert rec.error.startswith("scale:") and "HX711_UNPLUGGED" in rec.error, rec.error
    assert ("weigh_before", "failed") in watch.phases(row.trial_id, until=("weigh_before", "failed"))
    assert "HX711_UNPLUGGED" in board.latched_faults()
    assert_safe(station, faulted=True)

    # Still unplugged: the operator's clear is refused, naming the fault.
    refused = operator_clear(station)
    assert not refused.ok and refused.code == "failed" and "HX711_UNPLUGGED" in refused.message, refused
    # A pick on the latched board is refused before anything moves, saying what to do.
    pulse, pose = emu.servo().pulse_us, station.devices.arm.pose()
    blocked = station.pick(target_g(station), method="closed_loop")
    assert_failed_clearly(station, watch, blocked, "device_fault")
    assert "safe state" in blocked.message and "clear" in blocked.message
    assert emu.servo().pulse_us == pulse and station.devices.arm.pose() == pose

    # The operator plugs the HX711 back in and clears (refused until it samples again).
    emu.inject("hx711_plug")
    deadline = time.monotonic() + 10.0
    while not (cleared := operator_clear(station)).ok:
        assert time.monotonic() < deadline, cleared
        time.sleep(0.2)
    assert board.latched_faults() == []
    row2 = station.pick(target_g(station), method="closed_loop")
    assert row2.status == "ok", row2
    assert_stored_and_published(station, row2.trial_id, "ok")
    after = stored_ids(station)
    assert before <= after and after - before == {row.trial_id, blocked.trial_id, row2.trial_id}


def test_uart_corruption_and_loss_during_the_spread_never_move_outside_the_command(station, watch):
    """A burst of corrupted and dropped bytes both ways from the descent (so the spread
    command itself crosses it) to the lift: the servo pulse stays within what the pick
    commanded, and the pick completes or fails clearly."""
    emu, board, cfg = station.emulator, station.board, station.cfg
    pts = table(board)
    pulses: list[float] = []
    recording = threading.Event()
    emu.on_servo(lambda r: pulses.append(r.pulse_us) if recording.is_set() else None)
    st0 = emu.status()
    corrupted_before, dropped_before = st0["uart_corrupted"], st0["uart_dropped"]

    def burst() -> None:
        recording.set()
        emu.inject("uart_corrupt", rate=1e-2, dir="to_host")  # sample batches, replies
        emu.inject("uart_corrupt", rate=5e-2, dir="to_board")  # the few command bytes
        emu.inject("uart_drop", rate=3e-3, dir="both")

    def burst_over() -> None:
        emu.inject("uart_corrupt", rate=0.0, dir="both")
        emu.inject("uart_drop", rate=0.0, dir="both")
        recording.clear()

    started = watch.when("descend", burst)
    ended = watch.when("lift", burst_over)
    try:
        row = station.pick(target_g(station))
    finally:
        burst_over()
    assert started.is_set()
    st = emu.status()
    corrupted = st["uart_corrupted"] - corrupted_before
    print(f"corruption from descent to lift: {row.status}, {corrupted} bytes corrupted, "
          f"{st['uart_dropped'] - dropped_before} dropped, link {board.link.stats}")
    assert corrupted > 0, "the burst corrupted nothing: the test proves nothing"
    assert row.status in ("ok", "device_fault"), row
    if row.status == "ok":
        assert ended.is_set()
        assert_stored_and_published(station, row.trial_id, "ok")
    else:
        assert_failed_clearly(station, watch, row, "device_fault")
        assert_safe(station)
    rec = stored(station, row.trial_id)
    mat = cfg.material(station.opts.material)
    max_mm = min(rec.aperture_mm + (cfg.gripper.max_aperture_mm - rec.aperture_mm) * mat.spread_scale,
                 cfg.gripper.max_aperture_mm)
    lo_mm = min(cfg.gripper.grasp_close_mm, rec.aperture_mm)
    lo_us, hi_us = sorted((pulse_for(pts, lo_mm), pulse_for(pts, max_mm)))
    assert pulses, "no servo pulse changes recorded during the burst"
    assert lo_us - 1.0 <= min(pulses) and max(pulses) <= hi_us + 1.0, \
        (min(pulses), max(pulses), lo_us, hi_us)


def test_board_gone_mid_spread_is_a_stored_device_fault_not_a_lost_trial(station, watch):
    """The board vanishes (USB pulled: the emulator closed, its pty gone) while the plates
    spread. Last in this module: the station has no board afterwards."""
    emu = station.emulator
    before = stored_ids(station)

    def pull_once_spreading() -> None:
        p0 = emu.servo().pulse_us
        emu.wait_servo(lambda r: abs(r.pulse_us - p0) > 20.0, 30.0)
        emu.close()

    injected = watch.when("spread", pull_once_spreading)
    t0 = time.monotonic()
    row = station.pick(target_g(station))
    print(f"board gone mid-spread: {row.status} after {time.monotonic() - t0:.1f} s: {row.message}")
    assert injected.wait(10.0)  # closing the emulator may outlast the failed pick
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    assert rec.error.startswith("gripper:"), rec.error
    assert station.devices.arm.pose().z_mm >= station.cfg.geometry.safe_z_mm - 1.0
    assert stored_ids(station) - before == {row.trial_id} and before <= stored_ids(station)
