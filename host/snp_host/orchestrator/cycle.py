"""The pick cycle: one PickRequest in, one TrialRecord out, over the device interfaces only.

Phases (each timed into TrialRecord.phase_s and published as telemetry):
agitate, [weigh_before,] park, capture, plan, approach, descend, spread | grasp, lift,
[weigh_held, return | shake | dump, weigh_held ...], weigh_tray, transfer, drop, weigh.
A failure in any phase ends the trial: the status names it, the station goes to its safe
state (motion stopped, plates held, arm raised to safe height unless stopped by the
operator) and the record is returned (and stored by the caller). Nothing is retried.
With a controller board (Devices.extras["board"], a BoardFaults): a pick is refused before
anything moves while the board is in its latched safe state, and a board reset or latched
fault at any moment of the trial ends it, even with no command in flight.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from snp_host.config import StationConfig
from snp_host.interfaces import DeviceError, MassReading, NullTelemetry, Pose, Scale, Telemetry
from snp_host.orchestrator.devices import BoardFaults, Devices, Diagnostics
from snp_host.orchestrator.model_book import ModelBook
from snp_host.orchestrator.planning import NoPickError, fixed_point_plan, planner_plan
from snp_host.orchestrator.records import (
    Action,
    Method,
    PickRequest,
    PlanSummary,
    Status,
    TrialRecord,
)
from snp_host.orchestrator.version import software_version

_log = logging.getLogger(__name__)

ARM_POSITION_TOLERANCE_MM = 5.0  # a reached pose further than this from the command is an arm error


class TrialAborted(Exception):
    def __init__(self, status: Status, message: str) -> None:
        super().__init__(message)
        self.status = status


@dataclass
class _Trial:
    """Mutable working state of one trial; frozen into a TrialRecord at the end."""

    req: PickRequest
    trial_id: str
    started_at: float
    protrusion_mm: float = 0.0
    aperture_mm: float | None = None
    aperture_source: str = ""
    predicted_g: float | None = None
    predicted_sd_g: float | None = None
    plan: PlanSummary | None = None
    aperture_reached_mm: float | None = None
    tip_z_reached_mm: float | None = None
    spread_max_mm: float | None = None
    spread_reached_max: bool | None = None
    grasp_final_mm: float | None = None
    pile_before_g: float | None = None
    pile_after_g: float | None = None
    held_g: float | None = None
    tray_before_g: float | None = None
    tray_after_g: float | None = None
    picked_g: float | None = None
    actions: list[Action] = field(default_factory=list)
    phase_s: dict[str, float] = field(default_factory=dict)
    overlay_path: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


class PickCycle:
    """Runs picks on one station. One trial at a time; `stop()` may be called from any thread."""

    def __init__(self, devices: Devices, config: StationConfig, telemetry: Telemetry | None = None,
                 *, models: ModelBook | dict[str, Any] | None = None,
                 overlay_dir: str | Path | None = None,
                 clock: Callable[[], float] = time.time) -> None:
        self.devices = devices
        self.config = config
        self.telemetry: Telemetry = telemetry or NullTelemetry()
        # Models sizing target_g requests: a ModelBook (per material and method, learnt), or
        # material -> model given by hand for every method.
        if isinstance(models, ModelBook):
            self.models = models
        else:
            self.models = ModelBook.for_config(config)
            for material, model in (models or {}).items():
                self.models.set(material, model)
        self.overlay_dir = Path(overlay_dir) if overlay_dir is not None else None
        self._clock = clock
        self._stop = threading.Event()
        self._lock = threading.Lock()  # one trial at a time
        self._board_incidents: int | None = None  # the board's incident count when the trial began

    # ---- control -------------------------------------------------------------------------

    def stop(self) -> None:
        """Halt the running trial at once (motion stopped, plates held); it ends STOPPED.

        The flag stays latched until `clear_stop()`; requests run meanwhile end STOPPED."""
        self._stop.set()
        for dev in (self.devices.arm, self.devices.gripper):
            with contextlib.suppress(Exception):
                dev.stop()
        self.telemetry.publish("status", {"state": "stopped"})

    def clear_stop(self) -> None:
        """The operator's clear: the stop latch, and the board's latched faults (its safe
        state) if any. Raises DeviceError, nothing cleared, while a fault's cause persists."""
        board = self._board()
        if board is not None and board.latched_faults():
            board.clear_faults()
        self._stop.clear()
        self.telemetry.publish("status", {"state": "idle"})

    def _board(self) -> BoardFaults | None:
        board = self.devices.extras.get("board")
        return board if isinstance(board, BoardFaults) else None

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    @property
    def busy(self) -> bool:
        return self._lock.locked()

    def tare(self) -> None:
        """Zero the tray scale (and the pile scale if present)."""
        with self._lock:
            self.devices.scale.tare()
            if self.devices.pile_scale is not None:
                self.devices.pile_scale.tare()

    def set_model(self, material: str, model: Any, method: str | None = None) -> None:
        """A model given by hand for the material's picks (one method, or every method)."""
        self.models.set(material, model, method)

    # ---- the trial -----------------------------------------------------------------------

    def run(self, req: PickRequest) -> TrialRecord:
        """Run one pick; never raises: station failures, and bugs, are in the record's status."""
        with self._lock:
            t = _Trial(req=req, trial_id=uuid.uuid4().hex, started_at=self._clock())
            t0 = time.perf_counter()
            status, error = Status.OK, ""
            self.telemetry.publish("status", {"state": "running", "trial_id": t.trial_id})
            try:
                self._check_stop()
                self._prepare(t)
                self._check_board_ready()
                if req.method is Method.CLOSED_LOOP:
                    self._closed_loop(t)
                else:
                    self._open_loop(t)
            except TrialAborted as exc:
                status, error = exc.status, str(exc)
                if status is not Status.STOPPED and self._stop.is_set():
                    status = Status.STOPPED
                self._safe_state(raise_arm=status is not Status.STOPPED)
            except Exception as exc:  # a bug, not a station failure: still stored, still safe
                _log.exception("trial %s: internal error", t.trial_id)
                status, error = Status.INTERNAL_ERROR, f"internal error: {type(exc).__name__}: {exc}"
                self._safe_state(raise_arm=True)
            finally:
                self._board_incidents = None
            diag = self.devices.extras.get("diagnostics")
            if isinstance(diag, Diagnostics):
                with contextlib.suppress(Exception):
                    t.extra.update(diag.trial_diagnostics())
            rec = self._record(t, status, error, time.perf_counter() - t0)
            self.telemetry.publish("trial", rec.to_dict())
            self.telemetry.publish("status", {"state": "stopped" if self._stop.is_set() else "idle"})
            return rec

    def _prepare(self, t: _Trial) -> None:
        req, cfg = t.req, self.config
        try:
            mat = cfg.material(req.material)
        except ValueError as exc:
            raise TrialAborted(Status.INVALID_REQUEST, str(exc)) from None
        t.protrusion_mm = float(req.protrusion_mm if req.protrusion_mm is not None else mat.protrusion_mm)
        if req.method is Method.CLOSED_LOOP:
            if req.target_g is None:
                raise TrialAborted(Status.INVALID_REQUEST, "closed loop needs target_g")
            if self.devices.pile_scale is None:
                raise TrialAborted(Status.INVALID_REQUEST,
                                   "closed loop needs a pile scale under the container (differential weighing)")
        if req.target_g is not None:
            lim = cfg.limits
            if not lim.target_mass_min_g <= req.target_g <= lim.target_mass_max_g:
                raise TrialAborted(Status.INVALID_REQUEST,
                                   f"target_g {req.target_g:g} outside limits [{lim.target_mass_min_g:g}, {lim.target_mass_max_g:g}]")
        if req.aperture_mm is not None:
            t.aperture_mm, t.aperture_source = float(req.aperture_mm), "request"
            model = self._model_for(req)
            if model is not None and req.target_g is not None:
                self._predict(t, model, t.aperture_mm)
        elif req.target_g is not None:
            self._size_target(t)
        else:
            raise TrialAborted(Status.INVALID_REQUEST, "give aperture_mm or target_g")
        self._check_aperture(t.aperture_mm)

    def _size_target(self, t: _Trial) -> None:
        """The aperture for t.req.target_g, from the mass model sizing the request's picks."""
        req = t.req
        assert req.target_g is not None
        model = self._model_for(req)
        if model is None:
            why = self.models.why_not(req.material, req.method.value)
            if req.method is not Method.CLOSED_LOOP:
                raise TrialAborted(Status.INVALID_REQUEST, f"no mass model for material {req.material!r} "
                                   f"with method {req.method.value}: {why} (or give aperture_mm)")
            # Weighing while held needs no model: the rest is sized from this portion's own
            # picks (closed_loop._top_up_aperture). The first pick is at a configured aperture
            # until the station has learnt picks, then at their mass per mm: so successive
            # portions' first picks spread over apertures and a fit becomes possible.
            lim = self.config.limits
            ratio = self.models.ratio_g_per_mm(req.material, req.method.value, t.protrusion_mm)
            if ratio is None:
                t.aperture_mm = lim.closed_loop_start_aperture_mm
                t.aperture_source = f"closed_loop_start (no mass model: {why})"
                return
            g_per_mm, n = ratio
            first_g = lim.closed_loop_first_fraction * req.target_g
            t.aperture_mm = lim.clamp_aperture_mm(first_g / g_per_mm)
            t.aperture_source = (f"closed_loop_ratio ({g_per_mm:.4g} g/mm from {n} learnt picks; "
                                 f"no mass model: {why})")
            return
        first_g = req.target_g
        if req.method is Method.CLOSED_LOOP:
            # The first pick asks for its share of the target, within what one pick can
            # give; top-ups deliver the rest.
            lo, hi = model.coverage_g(t.protrusion_mm)
            first_g = min(max(self.config.limits.closed_loop_first_fraction * req.target_g, lo), hi)
        t.aperture_mm = self._invert(model, first_g, t.protrusion_mm)
        t.aperture_source = f"model:{model.name}" + ("" if first_g == req.target_g else
                                                      f" (first pick {first_g:.2f} g)")
        self._predict(t, model, t.aperture_mm)

    def _model_for(self, req: PickRequest) -> Any:
        if req.model is not None:
            return req.model
        return self.models.get(req.material, req.method.value, req.protrusion_mm)

    def _invert(self, model: Any, target_g: float, protrusion_mm: float) -> float:
        try:
            return float(model.invert(target_g, protrusion_mm=protrusion_mm))
        except ValueError as exc:  # snp_host.model.OutOfCoverage
            raise TrialAborted(Status.TARGET_OUT_OF_RANGE, str(exc)) from None

    @staticmethod
    def _predict(t: _Trial, model: Any, aperture_mm: float) -> None:
        pred = model.predict(aperture_mm, protrusion_mm=t.protrusion_mm)
        t.predicted_g, t.predicted_sd_g = float(pred.mean_g), float(pred.sd_g)

    def _check_aperture(self, aperture_mm: float) -> None:
        lim = self.config.limits
        if not lim.aperture_min_mm <= aperture_mm <= lim.aperture_max_mm:
            raise TrialAborted(Status.INVALID_REQUEST,
                               f"aperture_mm {aperture_mm:.2f} outside limits [{lim.aperture_min_mm:g}, {lim.aperture_max_mm:g}]")

    # ---- strategies ----------------------------------------------------------------------

    def _open_loop(self, t: _Trial) -> None:
        """FP, GI, SnP: one pick, weigh (held if a pile scale exists), drop, weigh the tray."""
        self._agitate(t)
        differential = self.devices.pile_scale is not None and self.config.scale.weigh_held_open_loop
        if differential:
            t.pile_before_g = self._weigh_pile(t)
        assert t.aperture_mm is not None
        self._capture_and_plan(t, t.aperture_mm)
        self._pick(t, t.aperture_mm)
        if differential:
            assert t.pile_before_g is not None
            self._weigh_held(t, t.pile_before_g)
        t.actions.append(Action("pick", t.aperture_mm, t.held_g))
        self._drop_and_weigh(t)

    def _closed_loop(self, t: _Trial) -> None:
        """Differential weighing while held: return excess over the container, top up if short."""
        from snp_host.orchestrator.closed_loop import run_closed_loop

        run_closed_loop(self, t)

    # ---- primitives (also used by closed_loop) -------------------------------------------

    def _agitate(self, t: _Trial) -> None:
        mat = self.config.material(t.req.material)
        agitate = t.req.agitate if t.req.agitate is not None else mat.pile == "container"
        if agitate and self.devices.vibrator is not None:
            with self._phase(t, "agitate"):
                v = self.config.vibrator
                self._call("vibrator", self.devices.vibrator.vibrate, v.duty, v.duration_s)

    def _capture_and_plan(self, t: _Trial, aperture_mm: float) -> None:
        g = self.config.geometry
        park = Pose(g.park_xy_mm[0], g.park_xy_mm[1], g.safe_z_mm, self.devices.arm.pose().yaw_deg)
        here = self.devices.arm.pose()
        if max(abs(here.x_mm - park.x_mm), abs(here.y_mm - park.y_mm)) > ARM_POSITION_TOLERANCE_MM:
            with self._phase(t, "park"):  # the arm out of the camera's view of the pile
                self._move(Pose(here.x_mm, here.y_mm, max(here.z_mm, g.safe_z_mm), here.yaw_deg),
                           self.config.arm.lift_speed_mm_s)
                self._move(park, self.config.arm.travel_speed_mm_s)
        with self._phase(t, "capture"):
            frame = self._call("camera", self.devices.camera.capture)
        with self._phase(t, "plan"):
            pile = self.config.material(t.req.material).pile
            if t.req.method is Method.FP:
                t.plan = fixed_point_plan(frame, self.config, pile, t.req.material)
            else:
                overlay = None
                if self.overlay_dir is not None:
                    self.overlay_dir.mkdir(parents=True, exist_ok=True)
                    overlay = str(self.overlay_dir / f"{t.trial_id}-{len(t.actions)}.png")
                try:
                    t.plan = planner_plan(frame, self.config, t.req.method, aperture_mm, pile,
                                          t.req.material, overlay)
                except NoPickError as exc:
                    raise TrialAborted(Status.NO_PICK, f"no pick: {exc}") from None
                t.overlay_path = overlay if overlay is not None and Path(overlay).exists() else None
        self.telemetry.publish("plan", {"trial_id": t.trial_id, "aperture_mm": aperture_mm,
                                        **_plain(t.plan)})

    def _pick(self, t: _Trial, aperture_mm: float) -> None:
        """approach, descend, spread|grasp, lift: the portion ends up held at safe height."""
        plan, cfg, g = t.plan, self.config, self.devices.gripper
        assert plan is not None
        spread = t.req.method in (Method.SNP, Method.CLOSED_LOOP) and plan.spread_yaw_deg is not None
        yaw = plan.spread_yaw_deg if spread else plan.yaw_deg
        assert yaw is not None
        yaw = _nearest_equivalent_yaw(yaw, self.devices.arm.pose().yaw_deg)
        safe = cfg.geometry.safe_z_mm
        with self._phase(t, "approach"):
            self._move(Pose(plan.x_mm, plan.y_mm, safe, yaw), cfg.arm.travel_speed_mm_s)
            res = self._call("gripper", g.move_to, aperture_mm, cfg.gripper.open_speed_mm_s)
            t.aperture_reached_mm = res.aperture_mm
            self._check_stop()
            if not res.reached or abs(res.aperture_mm - aperture_mm) > cfg.gripper.aperture_tolerance_mm:
                raise TrialAborted(Status.APERTURE_NOT_REACHED,
                                   f"gripper reached {res.aperture_mm:.2f} mm of {aperture_mm:.2f} mm before the descent")
        with self._phase(t, "descend"):
            above = min(safe, plan.top_z_mm + cfg.geometry.approach_clearance_mm)
            if above > plan.tip_z_mm + 1.0:
                self._move(Pose(plan.x_mm, plan.y_mm, above, yaw), cfg.arm.travel_speed_mm_s)
            self._descend(t, Pose(plan.x_mm, plan.y_mm, plan.tip_z_mm, yaw))
        if spread:
            with self._phase(t, "spread"):
                mat = cfg.material(t.req.material)
                max_mm = min(aperture_mm + (cfg.gripper.max_aperture_mm - aperture_mm) * mat.spread_scale,
                             cfg.gripper.max_aperture_mm)
                sres = self._call("gripper", g.spread, max_mm, cfg.gripper.open_speed_mm_s,
                                  cfg.gripper.spread_dwell_s, cfg.gripper.grasp_close_mm,
                                  cfg.gripper.close_speed_mm_s)
                t.spread_max_mm = max(t.spread_max_mm or 0.0, sres.max_reached_mm)
                t.spread_reached_max = sres.reached_max if t.spread_reached_max is None else (
                    t.spread_reached_max and sres.reached_max)
                t.grasp_final_mm = sres.final_mm
        else:
            with self._phase(t, "grasp"):
                # Closing onto material stalls the plates on it: that is the grasp, not a fault.
                res = self._call("gripper", g.move_to, cfg.gripper.grasp_close_mm, cfg.gripper.close_speed_mm_s)
                t.grasp_final_mm = res.aperture_mm
        self._check_stop()
        with self._phase(t, "lift"):
            self._move(Pose(plan.x_mm, plan.y_mm, safe, yaw), cfg.arm.lift_speed_mm_s)

    def _drop_and_weigh(self, t: _Trial) -> None:
        cfg = self.config
        tx, ty = cfg.geometry.tray_center_mm
        yaw = self.devices.arm.pose().yaw_deg
        # The tray is weighed after the lift and before the transfer, so the difference is the
        # portion: whatever the gripper sheds over the tray on the way counts, whatever reached
        # the tray earlier does not (a closed loop drops several times).
        with self._phase(t, "weigh_tray"):
            before = self._weigh(self.devices.scale, "tray")
            if t.tray_before_g is None:
                t.tray_before_g = before
        with self._phase(t, "transfer"):  # one move: the pick is held at safe height already
            self._move(Pose(tx, ty, cfg.geometry.drop_z_mm, yaw), cfg.arm.travel_speed_mm_s)
        with self._phase(t, "drop"):
            self._call("gripper", self.devices.gripper.move_to, cfg.limits.aperture_max_mm,
                       cfg.gripper.open_speed_mm_s)
        with self._phase(t, "weigh"):
            t.tray_after_g = self._weigh_landed(self.devices.scale, "tray")
            t.picked_g = (t.picked_g or 0.0) + (t.tray_after_g - before)
        # No separate retreat: the next capture's park move lifts the arm out of the way.

    def _weigh_pile(self, t: _Trial) -> float:
        """The pile scale before a pick: the reference its held mass is weighed against."""
        with self._phase(t, "weigh_before"):
            assert self.devices.pile_scale is not None
            return self._weigh(self.devices.pile_scale, "pile")

    def _weigh_held(self, t: _Trial, pile_ref_g: float) -> float:
        """Held mass = the pile scale's reference minus its reading with the portion lifted.

        Material hanging from the plates that still lies on the pile (a chain of rocket
        leaves) keeps the reading moving and part of the portion on the pile: the plates go
        up by scale.held_lift_step_mm until the reading settles or held_lift_max_z_mm (where
        an unsettled reading ends the trial, the portion held)."""
        s, arm = self.config.scale, self.devices.arm
        assert self.devices.pile_scale is not None
        with self._phase(t, "weigh_held"):
            while True:
                here = arm.pose()
                z = min(here.z_mm + s.held_lift_step_mm, s.held_lift_max_z_mm)
                top = s.held_lift_step_mm <= 0 or z <= here.z_mm + 0.5
                # Below the top, a short wait: hanging material drags leaves out of the heap
                # the longer it lies on it.
                r = self._read(self.devices.pile_scale, s.timeout_s if top else min(s.held_lift_after_s, s.timeout_s))
                if r.settled or top:
                    break
                self._move(Pose(here.x_mm, here.y_mm, z, here.yaw_deg), self.config.arm.lift_speed_mm_s)
                t.extra["held_lifts"] = int(t.extra.get("held_lifts", 0)) + 1
            t.pile_after_g = self._settled(r, "pile", f" with the portion held at z {here.z_mm:.0f} mm")
        t.held_g = pile_ref_g - t.pile_after_g
        return t.held_g

    def _weigh_landed(self, scale: Scale, which: str, max_reads: int = 4) -> float:
        """After a drop: settled readings until two in a row agree, so that an item still
        falling or bouncing (not on the scale, so the reading is steady without it) is
        waited for rather than missed."""
        tol = max(2.0 * self.config.scale.settle_std_g, 0.05)
        last = self._weigh(scale, which)
        for _ in range(max_reads - 1):
            now = self._weigh(scale, which)
            if abs(now - last) <= tol:
                return now
            last = now
        return last

    def _weigh(self, scale: Scale, which: str) -> float:
        return self._settled(self._read(scale), which)

    def _read(self, scale: Scale, timeout_s: float | None = None) -> MassReading:
        s = self.config.scale
        r: MassReading = self._call("scale", scale.mass_g, s.window_s, s.settle_std_g,
                                    s.timeout_s if timeout_s is None else timeout_s)
        self._check_stop()
        return r

    def _settled(self, r: MassReading, which: str, where: str = "") -> float:
        s = self.config.scale
        if not r.settled:
            raise TrialAborted(Status.SCALE_NOT_SETTLED,
                               f"{which} scale not settled within {s.timeout_s:g} s{where} (std {r.std_g:.3f} g > {s.settle_std_g:g} g)")
        return float(r.mass_g)

    def _descend(self, t: _Trial, pose: Pose) -> None:
        """To the insertion depth, guarded: the plates may land on material above it, and the
        pick goes on from there (recorded as tip_z_reached_mm)."""
        cfg = self.config.arm
        if cfg.descend_stop_force_n <= 0:
            t.tip_z_reached_mm = self._move(pose, cfg.descend_speed_mm_s).z_mm
            return
        start_z = self.devices.arm.pose().z_mm
        reached = self._call("arm", self.devices.arm.move_to, pose, cfg.descend_speed_mm_s,
                             cfg.descend_stop_force_n)
        self._check_stop()
        off_xy = max(abs(reached.x_mm - pose.x_mm), abs(reached.y_mm - pose.y_mm))
        if (off_xy > ARM_POSITION_TOLERANCE_MM or reached.z_mm < pose.z_mm - ARM_POSITION_TOLERANCE_MM
                or reached.z_mm > start_z + ARM_POSITION_TOLERANCE_MM):
            raise TrialAborted(Status.ARM_ERROR,
                               f"guarded descent ended at ({reached.x_mm:.1f}, {reached.y_mm:.1f}, "
                               f"{reached.z_mm:.1f}) for ({pose.x_mm:.1f}, {pose.y_mm:.1f}, {pose.z_mm:.1f}) mm")
        t.tip_z_reached_mm = reached.z_mm

    def _move(self, pose: Pose, speed_mm_s: float) -> Pose:
        reached = self._call("arm", self.devices.arm.move_to, pose, speed_mm_s)
        self._check_stop()
        err = max(abs(reached.x_mm - pose.x_mm), abs(reached.y_mm - pose.y_mm), abs(reached.z_mm - pose.z_mm))
        if err > ARM_POSITION_TOLERANCE_MM:
            raise TrialAborted(Status.ARM_ERROR,
                               f"arm reached ({reached.x_mm:.1f}, {reached.y_mm:.1f}, {reached.z_mm:.1f}) "
                               f"for ({pose.x_mm:.1f}, {pose.y_mm:.1f}, {pose.z_mm:.1f}) mm")
        return reached

    def _call(self, device: str, fn: Callable[..., Any], *args: Any) -> Any:
        self._check_stop()
        self._check_board_uninterrupted(device)
        try:
            value = fn(*args)
        except DeviceError as exc:
            if self._stop.is_set():
                raise TrialAborted(Status.STOPPED, "stopped") from None
            status = Status.ARM_ERROR if device == "arm" else Status.DEVICE_FAULT
            msg = str(exc)  # some drivers name themselves already ("scale: no samples ...")
            raise TrialAborted(status, msg if msg.startswith(f"{device}:") else f"{device}: {msg}") from None
        except ValueError as exc:  # a device refused an out-of-range command; nothing moved
            raise TrialAborted(Status.INVALID_REQUEST, f"{device}: {exc}") from None
        self._check_board_uninterrupted(device)
        return value

    def _check_board_ready(self) -> None:
        """A board in its safe state refuses every motion: say so before anything moves.
        Its incident count from here on tells whether it was interrupted during this trial."""
        board = self._board()
        if board is None:
            return
        faults = self._call("board", board.latched_faults)
        if faults:
            raise TrialAborted(Status.DEVICE_FAULT,
                               f"board in its safe state ({', '.join(faults)}): fix the cause, "
                               "then clear it (stop with clear=true)")
        self._board_incidents = len(board.incidents())

    def _check_board_uninterrupted(self, device: str) -> None:
        """A board that reset (lost what it was doing: plates unpowered, stream restarted) or
        latched a fault (halted) mid-trial ends the trial, even when no command was in
        flight: the next step would act on a board that is not where the trial left it."""
        board, since = self._board(), self._board_incidents
        if board is None or since is None:
            return
        new = board.incidents()[since:]
        if new:
            raise TrialAborted(Status.DEVICE_FAULT,
                               f"board {'; '.join(new)} during the pick (noticed at the "
                               f"{device} step); the pick was abandoned, nothing retried")

    def _check_stop(self) -> None:
        if self._stop.is_set():
            raise TrialAborted(Status.STOPPED, "stopped by operator")

    def _safe_state(self, raise_arm: bool) -> None:
        """Stop motion, keep the plates where they are (material stays held), raise the arm."""
        for dev in (self.devices.gripper, self.devices.arm):
            with contextlib.suppress(Exception):
                dev.stop()
        if raise_arm:
            with contextlib.suppress(Exception):
                p = self.devices.arm.pose()
                if p.z_mm < self.config.geometry.safe_z_mm:
                    self.devices.arm.move_to(Pose(p.x_mm, p.y_mm, self.config.geometry.safe_z_mm, p.yaw_deg),
                                             self.config.arm.lift_speed_mm_s)

    @contextlib.contextmanager
    def _phase(self, t: _Trial, name: str) -> Iterator[None]:
        self._check_stop()
        self.telemetry.publish("phase", {"trial_id": t.trial_id, "phase": name, "state": "start"})
        p0 = time.perf_counter()
        ok = False
        try:
            yield
            ok = True
        finally:
            dt = time.perf_counter() - p0
            t.phase_s[name] = t.phase_s.get(name, 0.0) + dt
            self.telemetry.publish("phase", {"trial_id": t.trial_id, "phase": name,
                                             "state": "end" if ok else "failed", "duration_s": dt})

    def _record(self, t: _Trial, status: Status, error: str, wall_s: float) -> TrialRecord:
        r = t.req
        return TrialRecord(
            trial_id=t.trial_id, status=status, method=Method(r.method), material=r.material,
            protrusion_mm=t.protrusion_mm, target_g=r.target_g, aperture_mm=t.aperture_mm,
            aperture_source=t.aperture_source, predicted_g=t.predicted_g, predicted_sd_g=t.predicted_sd_g,
            plan=t.plan, aperture_reached_mm=t.aperture_reached_mm, spread_max_mm=t.spread_max_mm,
            spread_reached_max=t.spread_reached_max, grasp_final_mm=t.grasp_final_mm,
            pile_before_g=t.pile_before_g, pile_after_g=t.pile_after_g, held_g=t.held_g,
            tray_before_g=t.tray_before_g, tray_after_g=t.tray_after_g, picked_g=t.picked_g,
            actions=tuple(t.actions), phase_s=dict(t.phase_s), error=error, started_at=t.started_at,
            wall_s=wall_s, seed=r.seed, experiment_id=r.experiment_id, trial_index=r.trial_index,
            pile_state=dict(r.pile_state), overlay_path=t.overlay_path,
            firmware_version=self.devices.firmware_version, software_version=software_version(),
            tags=dict(r.tags), extra=dict(t.extra), tip_z_reached_mm=t.tip_z_reached_mm,
        )


def _nearest_equivalent_yaw(yaw_deg: float, current_deg: float) -> float:
    """yaw and yaw + 180 are the same grasp: take the one the wrist reaches with least turn."""
    k = round((current_deg - yaw_deg) / 180.0)
    return yaw_deg + 180.0 * k


def _plain(obj: Any) -> dict[str, Any]:
    import dataclasses

    return dataclasses.asdict(obj) if obj is not None else {}
