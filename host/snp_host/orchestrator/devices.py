"""The set of devices a pick cycle drives, by interface only."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from snp_host.interfaces import Arm, Camera, Gripper, Scale, Vibrator


@runtime_checkable
class PileReset(Protocol):
    """Restores the pile between trials (the sim's pool/tip reset; a person on a real station).

    Returns a description of the pile state that is stored with the trial."""

    def reset_pile(self, material: str, protrusion_mm: float | None, seed: int) -> dict[str, Any]: ...


@runtime_checkable
class Diagnostics(Protocol):
    """Optional: backend diagnostics for the trial just run (sim: items lifted/dragged)."""

    def trial_diagnostics(self) -> dict[str, Any]: ...


@runtime_checkable
class BoardFaults(Protocol):
    """Optional: the controller board behind the gripper/scale/vibrator (snp_host.device.Board).

    It latches faults in a safe state until the host clears them: a pick is refused while it
    is latched; the operator's clear (`stop` with `clear: true`) clears it, and is refused
    while a cause persists. A reset or a latched fault during a trial ends the trial, even
    between commands (a reset loses what the board was doing; a latch halts it)."""

    def latched_faults(self) -> list[str]: ...

    def clear_faults(self, names: list[str] | None = None) -> None: ...

    def incidents(self) -> list[str]: ...


@dataclass
class Devices:
    """`scale` weighs the drop tray; `pile_scale` (optional) is under the pile's container.

    Differential weighing (held mass, closed loop) needs `pile_scale`."""

    camera: Camera
    arm: Arm
    gripper: Gripper
    scale: Scale
    pile_scale: Scale | None = None
    vibrator: Vibrator | None = None
    firmware_version: str = "unknown"
    extras: dict[str, Any] = field(default_factory=dict)  # e.g. {"pile_reset", "diagnostics", "board"}
