"""Waiting on an emulated board by its own clock: a loaded CI machine may run the board well
below real time, so a wall-clock budget would fail it for time it never ran."""

from __future__ import annotations

import time
from collections.abc import Callable

from snp_sim.emulator import Emulator


def wait_board(cond: Callable[[], object], emu: Emulator, board_s: float, what: str) -> None:
    """Return once `cond()` holds; fail with `what` after `board_s` of board time."""
    deadline = emu.board_time_us() + board_s * 1e6
    while not cond():
        assert emu.board_time_us() < deadline, what
        time.sleep(0.01)
