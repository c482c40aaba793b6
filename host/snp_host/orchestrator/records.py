"""What a pick is asked to do (PickRequest) and what it did (TrialRecord)."""

from __future__ import annotations

import dataclasses
import enum
import json
from dataclasses import dataclass, field
from typing import Any


class Method(enum.StrEnum):
    FP = "fp"                    # fixed point: pile centre, yaw 90, no spread
    GI = "gi"                    # Graspability Index pick u, no spread
    SNP = "snp"                  # Spread-and-Pick: yaw along the line of entanglement, spread
    CLOSED_LOOP = "closed_loop"  # SnP + differential weighing, return / top-up (beyond the paper)


class Status(enum.StrEnum):
    OK = "ok"
    NO_PICK = "no_pick"                          # planner found no collision-free pick
    TARGET_OUT_OF_RANGE = "target_out_of_range"  # the model does not cover the target
    INVALID_REQUEST = "invalid_request"          # unknown material, aperture out of limits, ...
    APERTURE_NOT_REACHED = "aperture_not_reached"  # gripper stalled before descending
    SCALE_NOT_SETTLED = "scale_not_settled"
    ARM_ERROR = "arm_error"
    DEVICE_FAULT = "device_fault"                # camera/gripper/scale/vibrator fault or lost link
    STOPPED = "stopped"                          # stop() from another thread
    INTERNAL_ERROR = "internal_error"            # a bug in the host software (logged with its traceback)


@dataclass(frozen=True)
class PickRequest:
    """One portion to pick. Give `aperture_mm`, or `target_g` and a model (here or the cycle's)."""

    method: Method | str = Method.SNP
    material: str = "staples"
    target_g: float | None = None
    aperture_mm: float | None = None
    protrusion_mm: float | None = None   # overrides the material's (e.g. staples l = 6..12)
    model: Any = None                    # a snp_host.model MassModel; else the cycle's for material
    seed: int | None = None              # recorded (the sim's pile seed); the cycle itself is not random
    agitate: bool | None = None          # vibrate before the pick; None = if the pile is a container
    experiment_id: str | None = None
    trial_index: int | None = None
    pile_state: dict[str, Any] = field(default_factory=dict)  # e.g. {"pile_mass_g": 60, "reset": "pool#3"}
    tags: dict[str, Any] = field(default_factory=dict)        # free labels (experiment cell, ...)

    def __post_init__(self) -> None:
        object.__setattr__(self, "method", Method(self.method))


@dataclass(frozen=True)
class PlanSummary:
    """The pick as planned, in the station frame (mm, deg) and in image pixels."""

    x_mm: float
    y_mm: float
    yaw_deg: float                 # opening axis of the grasp (GI theta, or FP's 90)
    tip_z_mm: float                # plate-tip height at insertion
    top_z_mm: float                # highest point of the pile seen
    x_px: float | None = None
    y_px: float | None = None
    score: float | None = None
    spread_yaw_deg: float | None = None  # SnP: line of peak entanglement
    entanglement_px: tuple[float, float] | None = None
    planner_ms: float | None = None


@dataclass(frozen=True)
class Action:
    """One closed-loop step: kind in {pick, return, shake, dump}."""

    kind: str
    aperture_mm: float             # a pick's aperture; the opening a return or dump reached
    held_g: float | None = None    # held mass measured by differential weighing after the action
    note: str = ""


@dataclass(frozen=True)
class TrialRecord:
    trial_id: str
    status: Status
    method: Method
    material: str
    protrusion_mm: float
    target_g: float | None
    aperture_mm: float | None          # commanded pick aperture
    aperture_source: str               # "request" | "model:<name>" | ""
    predicted_g: float | None          # model's mean at the commanded aperture
    predicted_sd_g: float | None
    plan: PlanSummary | None
    aperture_reached_mm: float | None  # before the descent
    spread_max_mm: float | None        # widest reached while spreading (SnP)
    spread_reached_max: bool | None
    grasp_final_mm: float | None       # aperture after closing on the material
    pile_before_g: float | None        # pile scale before the pick (container piles)
    pile_after_g: float | None         # pile scale with the portion held above it
    held_g: float | None               # differential: before - after, while still held
    tray_before_g: float | None
    tray_after_g: float | None
    picked_g: float | None             # the portion: tray after - before
    actions: tuple[Action, ...]
    phase_s: dict[str, float]
    error: str
    started_at: float                  # unix time
    wall_s: float
    seed: int | None
    experiment_id: str | None
    trial_index: int | None
    pile_state: dict[str, Any]
    overlay_path: str | None
    firmware_version: str
    software_version: str
    tags: dict[str, Any]
    extra: dict[str, Any]              # backend diagnostics (sim: items lifted/dragged, ...)
    tip_z_reached_mm: float | None = None  # where the guarded descent ended (plan.tip_z_mm or above)

    @property
    def ok(self) -> bool:
        return self.status is Status.OK

    @property
    def error_g(self) -> float | None:
        """|m_t - m| for a targeted pick (one term of the paper's PE)."""
        if self.target_g is None or self.picked_g is None:
            return None
        return abs(self.target_g - self.picked_g)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready plain data (enums as their values)."""
        d = dataclasses.asdict(self)
        d["status"] = self.status.value
        d["method"] = self.method.value
        return json.loads(json.dumps(d, default=str))

    @staticmethod
    def from_dict(d: dict[str, Any]) -> TrialRecord:
        d = dict(d)
        plan = d.get("plan")
        if plan is not None:
            plan = dict(plan)
            if plan.get("entanglement_px") is not None:
                plan["entanglement_px"] = tuple(plan["entanglement_px"])
            d["plan"] = PlanSummary(**plan)
        d["actions"] = tuple(Action(**a) for a in d.get("actions") or ())
        d["status"] = Status(d["status"])
        d["method"] = Method(d["method"])
        names = {f.name for f in dataclasses.fields(TrialRecord)}
        return TrialRecord(**{k: v for k, v in d.items() if k in names})
