"""The firmware's AVR side in snp-emu: reset cause from .init3, EEPROM persistence through the
non-blocking writer, HX711 power down/up, exact OC1A pulses. (The broader firmware-in-the-loop
suite is tests/device; these pin what only the chip-side code can get wrong.)"""

from __future__ import annotations

import pytest
import snp_protocol as sp
from snp_host.device import Board, CommandRejected
from snp_sim.emulator import Emulator, HX711Model

from tests.board_wait import wait_board


def _reset_event(board: Board, since: int):
    for ev in list(board.link.events)[since:]:
        if ev.kind == "reset":
            return ev
    return None


def test_brownout_is_reported_and_latched_until_cleared(emu: Emulator, board: Board) -> None:
    board.gripper.move_to(30.0, 100.0)
    n = len(board.link.events)
    emu.inject("brownout")
    wait_board(lambda: _reset_event(board, n) is not None, emu, 3.0, "no reset event")
    wait_board(lambda: "BROWN_OUT" in board.info.reset_flags, emu, 3.0, "no re-handshake")
    with pytest.raises(CommandRejected, match="FAULTED"):
        board.gripper.move_to(40.0, 100.0)
    board.link.command(sp.ClearFault(mask=sp.Faults.BROWNOUT_RESET))
    assert board.gripper.move_to(40.0, 100.0).reached


def test_saved_config_survives_a_reset(emu: Emulator, board: Board) -> None:
    assert board.config.set("MAX_SPEED_MM_S", 123.4) == pytest.approx(123.4)
    board.config.save()
    t0 = emu.board_time_us()
    wait_board(lambda: emu.board_time_us() > t0 + 400_000, emu, 2.0, "clock")  # 82 bytes x 3.4 ms
    n = len(board.link.events)
    emu.inject("reset")
    wait_board(lambda: _reset_event(board, n) is not None, emu, 3.0, "no reset event")
    wait_board(lambda: board.info.reset_flags == ["EXTERNAL"], emu, 3.0, "no re-handshake")
    assert board.config.get("MAX_SPEED_MM_S") == pytest.approx(123.4)


def test_hx711_power_down_stops_samples_and_wake_resumes(emu: Emulator, board: Board) -> None:
    ring = board.link.ring
    board.scale.ensure_streaming()
    assert ring.wait_total(ring.total + 16, 5.0)
    board.link.command(sp.ScalePower(on=False))
    t0 = emu.board_time_us()
    wait_board(lambda: emu.board_time_us() > t0 + 100_000, emu, 2.0, "clock")
    before = ring.total
    t1 = emu.board_time_us()
    wait_board(lambda: emu.board_time_us() > t1 + 500_000, emu, 3.0, "clock")
    assert ring.total == before, "samples kept coming while powered down"
    assert emu.hx711()["powered"] is False  # SCK held high > 60 us: the chip is down
    board.link.command(sp.ScalePower(on=True))
    assert ring.wait_total(before + 16, 5.0), "no samples after wake-up"
    assert emu.hx711()["powered"] is True


def test_reads_never_stretch_sck_into_power_down(emu: Emulator, board: Board) -> None:
    # Streaming at 80 SPS while the gripper slews and the link is busy: every SCK high phase
    # must stay far below 60 us, or the emulated chip powers down (and desyncs) mid-read.
    ring = board.link.ring
    board.scale.ensure_streaming()
    start = ring.total
    for mm in (10.0, 60.0, 20.0):
        board.gripper.move_to(mm, 100.0)
    state = emu.hx711()
    assert ring.total - start >= 80
    assert state["power_downs"] == 0
    assert state["desyncs"] == 0


@pytest.mark.parametrize("aperture_mm", [12.34, 30.0, 71.12])
def test_pulse_is_the_calibrated_half_microsecond(emu: Emulator, board: Board, aperture_mm: float) -> None:
    board.gripper.move_to(aperture_mm, 200.0)
    t = emu.board_time_us()
    frame = emu.wait_servo(lambda r: r.t_board_us > t + 20_000, 2.0)
    # default table: 2100 us at 0 mm, 1600 us at 35.56 mm, 1100 us at 71.12 mm
    ideal_us = 2100 - 500 * aperture_mm / 35.56 if aperture_mm <= 35.56 else \
        1600 - 500 * (aperture_mm - 35.56) / 35.56
    assert frame.pulse_us == round(ideal_us * 2) / 2  # nearest 0.5 us tick, exactly
    assert frame.period_us == pytest.approx(20_000.0, abs=0.5)


def test_a_board_wired_for_10_sps_streamed_as_80_is_flagged_stale(fw_elf) -> None:
    """The HX711 board's RATE pin is hard-wired (protocol 2: the firmware no longer drives it);
    scale_start's rate says which: told 80 SPS on a chip converting at 10, every gap is stale."""
    with Emulator().start(elf=fw_elf, realtime=True, hx711=HX711Model(rate_sps=10)) as emu, \
            Board.open(str(emu.pty_path)) as board:
        board.link.command(sp.ScaleStart(rate=sp.Hx711Rate.HZ80, gain=sp.Hx711Gain.A128, batch_samples=1))
        wait_board(lambda: "STALE_SAMPLE" in board.faults(), emu, 2.0, "no STALE_SAMPLE at 10 SPS told 80")
        assert emu.hx711()["rate_sps"] == 10


def test_full_duty_vibrator_drives_the_pin_high(emu: Emulator, board: Board) -> None:
    # duty 100 % is OCR0B = 255; simavr's Timer0 leaves the pin low at a compare on TOP (the
    # silicon drives it constantly high), so the firmware drives the PORT level there
    board.link.command(sp.Vibrate(duty_pct=100, duration_s=0.5))
    wait_board(lambda: emu.vibrator().on, emu, 0.1, "the vibrator pin never went high")
    reads = [emu.vibrator() for _ in range(10)]
    assert all(r.on and r.duty > 0.99 for r in reads), reads
    wait_board(lambda: not emu.vibrator().on, emu, 1.0, "the vibrator did not turn itself off")
