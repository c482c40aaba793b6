"""`Gripper` on the board: slew-limited moves and the spread manoeuvre run by the firmware."""

from __future__ import annotations

import snp_protocol as sp

from snp_host.device.config import BoardConfig
from snp_host.device.errors import CommandRejected
from snp_host.device.link import DeviceLink, LinkEvent, Waiter
from snp_host.interfaces import DeviceError, MoveResult, SpreadResult

_MAX_SPEED_MM_S = 500.0
_MARGIN_S = 2.0  # board-time slack over the nominal duration of a move


class BoardGripper:
    """Implements snp_host.interfaces.Gripper. Nothing a reset interrupted is re-sent.

    After a board reset the firmware does not know where the plates are, so its first move
    is a jump at the servo's full speed. The first move or spread asked for after a reset is
    therefore preceded by a jump to where the board last reported the plates (the servo went
    limp there), so that the motion asked for is slewed from it."""

    def __init__(self, link: DeviceLink) -> None:
        self.link = link
        self.config = BoardConfig(link)
        self.refresh_limits()
        self.last_phases: list[sp.Message] = []
        self.reanchor_mm: float | None = None  # due after a reset: the plates' last aperture
        self._moved = False   # a move ended in this boot, so heartbeats report real apertures
        link.add_listener(self._on_link_event)

    def _on_link_event(self, ev: LinkEvent) -> None:
        if ev.kind in ("move_done", "spread_done"):
            self._moved = True
        elif ev.kind == "reset":
            hb = self.link.last_heartbeat  # still the old boot's: the reset is seen first
            if self._moved and hb is not None:   # (before any move a boot reports 0 mm)
                self.reanchor_mm = float(hb.aperture_mm)
            self._moved = False

    def _reanchor(self) -> None:
        mm = self.reanchor_mm
        if mm is None:
            return
        mm = min(max(mm, self.min_aperture_mm), self.max_aperture_mm)
        w = self._start(sp.SetAperture(aperture_mm=mm, speed_mm_s=self.max_speed_mm_s or 100.0),
                        "move_done")
        self.link.wait(w, _MARGIN_S)      # the first move after boot: move_done after 0.5 s
        self.reanchor_mm = None

    def refresh_limits(self) -> None:
        self.min_aperture_mm = self.config.get("SOFT_MIN_MM")
        self.max_aperture_mm = self.config.get("SOFT_MAX_MM")
        self.max_speed_mm_s = self.config.get("MAX_SPEED_MM_S")

    def state(self) -> sp.Message:
        """The board's pong (protocol 2: ping is the state query): state, faults, aperture_mm,
        target_mm, pulse_us, streaming, t_us."""
        return self.link.command(sp.Ping(token=0))

    def aperture_mm(self) -> float:
        return float(self.state().aperture_mm)

    def _check(self, name: str, mm: float) -> None:
        if not self.min_aperture_mm <= mm <= self.max_aperture_mm:
            raise ValueError(f"{name} {mm} mm outside the gripper's soft limits "
                             f"[{self.min_aperture_mm}, {self.max_aperture_mm}] mm")

    @staticmethod
    def _check_speed(name: str, v: float) -> None:
        if not 0.1 <= v <= _MAX_SPEED_MM_S:
            raise ValueError(f"{name} {v} mm/s outside [0.1, {_MAX_SPEED_MM_S}] mm/s")

    def _budget_s(self, distance_mm: float, speed_mm_s: float) -> float:
        v = min(speed_mm_s, self.max_speed_mm_s) if self.max_speed_mm_s > 0 else speed_mm_s
        return abs(distance_mm) / v + _MARGIN_S

    def _start(self, msg: sp.Message, done_name: str) -> Waiter:
        w = self.link.expect(lambda m: m.NAME == done_name, msg.NAME)
        try:
            self.link.command(msg)
        except CommandRejected as exc:
            self.link.cancel(w)
            if exc.code == "OUT_OF_RANGE":
                raise ValueError(f"{msg.NAME} refused by the board as out of range; "
                                 "nothing moved") from exc
            raise
        except BaseException:
            self.link.cancel(w)
            raise
        return w

    def move_to(self, aperture_mm: float, speed_mm_s: float) -> MoveResult:
        self._check("aperture", aperture_mm)
        self._check_speed("speed", speed_mm_s)
        self._reanchor()
        here = self.aperture_mm()
        w = self._start(sp.SetAperture(aperture_mm=aperture_mm, speed_mm_s=speed_mm_s),
                           "move_done")
        done = self.link.wait(w, self._budget_s(aperture_mm - here, speed_mm_s))
        return MoveResult(reached=bool(done.reached), aperture_mm=float(done.aperture_mm),
                          duration_s=float(done.duration_s))

    def spread(self, max_mm: float, open_speed_mm_s: float, dwell_s: float, close_mm: float,
               close_speed_mm_s: float) -> SpreadResult:
        self._check("spread max", max_mm)
        self._check("spread close", close_mm)
        self._check_speed("open speed", open_speed_mm_s)
        self._check_speed("close speed", close_speed_mm_s)
        if not 0 <= dwell_s <= 60:
            raise ValueError(f"dwell {dwell_s} s outside [0, 60] s")
        self._reanchor()
        here = self.aperture_mm()
        msg = sp.Spread(max_mm=max_mm, open_speed_mm_s=open_speed_mm_s, dwell_s=dwell_s,
                        close_mm=close_mm, close_speed_mm_s=close_speed_mm_s)
        w = self._start(msg, "spread_done")
        budget = (self._budget_s(max_mm - here, open_speed_mm_s) + dwell_s
                  + self._budget_s(max_mm - close_mm, close_speed_mm_s))
        done = self.link.wait(w, budget)
        self.last_phases = [m for m in w.seen if m.NAME.startswith("spread_phase")]
        return SpreadResult(
            max_reached_mm=float(done.max_reached_mm), final_mm=float(done.final_mm),
            reached_max=bool(done.reached_max),
            phase_s={"open": float(done.open_s), "dwell": float(done.dwell_s),
                     "close": float(done.close_s)},
        )

    def stop(self) -> None:
        """Safe from any thread: the link serialises it with whatever is in flight."""
        try:
            self.link.command(sp.Stop())
        except CommandRejected as exc:
            raise DeviceError(f"stop refused by the board: {exc.code}") from exc
