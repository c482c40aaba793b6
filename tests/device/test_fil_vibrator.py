"""The vibrator through the real firmware: a run the board ends early is an error."""

from __future__ import annotations

import threading

import pytest
import snp_protocol as sp
from snp_host.device import OperationStopped

from tests.board_wait import wait_board


def pin_off_within(emu, board_s: float) -> None:
    """The emulator's duty meter reads over a window, so it trails the pin by a few PWM
    periods: the pin must read off within `board_s` of board time."""
    wait_board(lambda: not emu.vibrator().on, emu, board_s, "the vibrator pin stayed on")


def test_vibrate_runs_its_duration_on_the_pin(emu, board):
    t0 = emu.board_time_us()
    board.vibrator.vibrate(0.6, 0.3)
    assert emu.board_time_us() - t0 >= 0.3e6
    pin_off_within(emu, 0.1)


def test_a_run_stopped_by_the_board_raises_instead_of_passing_for_a_shake(emu, board):
    box: dict[str, BaseException] = {}

    def shake() -> None:
        try:
            board.vibrator.vibrate(0.6, 5.0)
        except BaseException as exc:  # noqa: BLE001 - handed to the test thread
            box["error"] = exc

    th = threading.Thread(target=shake)
    th.start()
    wait_board(lambda: emu.vibrator().on, emu, 5.0, "the vibrator never started")
    board.link.command(sp.Stop())
    th.join(10.0)
    assert not th.is_alive()
    assert isinstance(box.get("error"), OperationStopped), box
    assert "of 5.000 s (no fault latched" in str(box["error"])
    pin_off_within(emu, 0.1)
    with pytest.raises(ValueError):
        board.vibrator.vibrate(1.5, 1.0)   # out of range: refused before anything is sent
