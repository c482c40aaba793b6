"""`Vibrator` on the board: PWM with a duration, switched off by the firmware itself."""

from __future__ import annotations

import contextlib
from collections.abc import Callable

import snp_protocol as sp

from snp_host.device.errors import OperationStopped
from snp_host.device.link import DeviceLink
from snp_host.interfaces import DeviceError


class BoardVibrator:
    """Implements snp_host.interfaces.Vibrator; `vibrate` returns when the board reports done,
    and raises OperationStopped if the board ended the run early: a pile shaken for less
    than asked is not the re-randomised pile the pick assumes."""

    def __init__(self, link: DeviceLink, faults: Callable[[], list[str]] | None = None) -> None:
        self.link = link
        self._faults = faults   # the board's latched faults, which say why a run was cut

    def vibrate(self, duty: float, duration_s: float) -> None:
        if not 0.0 <= duty <= 1.0:
            raise ValueError(f"duty {duty} outside [0, 1]")
        if not 0.0 <= duration_s <= 60.0:
            raise ValueError(f"duration {duration_s} s outside [0, 60] s")
        w = self.link.expect(lambda m: m.NAME == "vibrate_done", "vibrate")
        try:
            self.link.command(sp.Vibrate(duty_pct=round(duty * 100), duration_s=duration_s))
        except BaseException:
            self.link.cancel(w)
            raise
        done = self.link.wait(w, duration_s + 1.0)
        if done.stopped_early:
            why = "a stop, a fault or a newer request"
            if self._faults is not None:
                with contextlib.suppress(DeviceError):  # the stop is the error; faults explain it
                    latched = self._faults()
                    why = f"safe state: {', '.join(latched)}" if latched else "no fault latched: a stop or a newer request"
            raise OperationStopped(f"vibrate: the board stopped it after {done.duration_s:.3f} s of "
                                   f"{duration_s:.3f} s ({why})")
