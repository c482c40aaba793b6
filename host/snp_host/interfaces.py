"""The four device interfaces the orchestrator depends on, and the values they exchange.

Backends (simulated in `snp_sim`, emulated/real firmware in `snp_host.device`, RealSense,
recorded frames, Zenoh arm) each live in their own module and implement these
Protocols; the orchestrator imports only this module.

Station frame: millimetres, z up, origin on the picking surface directly below the
camera's optical centre. The top-down camera's image +x is station +x and image +y
(rows, downwards) is station -y. Yaw is degrees about +z, counter-clockwise seen from
above, and names the direction of the gripper's opening axis (the line joining the
plates), so yaw and yaw+180 are the same grasp.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np


class DeviceError(OSError):
    """A device failed or faulted (arm error, gripper fault, scale fault, lost link)."""


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics in pixels, as a RealSense reports them."""

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int


@dataclass(frozen=True)
class DepthFrame:
    """One top-down depth image.

    `depth_mm` is uint16 millimetres along the optical axis, 0 = no data (as the
    RealSense delivers it). `surface_mm` is the optical-axis distance from the camera to
    the picking surface (the plane the planner measures heights from).
    """

    depth_mm: np.ndarray
    intrinsics: Intrinsics
    surface_mm: float
    t_s: float = 0.0
    rgb: np.ndarray | None = None


def pixel_to_station_mm(
    frame: DepthFrame, x_px: float, y_px: float, height_mm: float = 0.0
) -> tuple[float, float]:
    """Station (x, y) in mm of an image pixel seen at `height_mm` above the surface."""
    k = frame.intrinsics
    z_mm = frame.surface_mm - height_mm
    return ((x_px - k.cx) * z_mm / k.fx, -(y_px - k.cy) * z_mm / k.fy)


def image_theta_to_yaw_deg(theta_deg: float) -> float:
    """Image angle (from +x towards +y, rows down) to station yaw, folded into [0, 180)."""
    return (-theta_deg) % 180.0


def station_to_pixel(frame: DepthFrame, x_mm: float, y_mm: float, height_mm: float = 0.0) -> tuple[float, float]:
    """Inverse of `pixel_to_station_mm`."""
    k = frame.intrinsics
    z_mm = frame.surface_mm - height_mm
    return (x_mm * k.fx / z_mm + k.cx, -y_mm * k.fy / z_mm + k.cy)


@runtime_checkable
class Camera(Protocol):
    def capture(self) -> DepthFrame:
        """Grab one depth frame; raises DeviceError if the camera is missing or times out."""
        ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class Pose:
    """Gripper pose in the station frame: plate-tip point position (mm) and yaw (deg)."""

    x_mm: float
    y_mm: float
    z_mm: float
    yaw_deg: float


@runtime_checkable
class Arm(Protocol):
    def move_to(self, pose: Pose, speed_mm_s: float, stop_force_n: float | None = None) -> Pose:
        """Move and block until reached; returns the pose reached; raises DeviceError.

        With `stop_force_n`, a guarded move: it also ends, without error, once the plates
        bear that much upward contact force (landing on material), and the pose returned says
        where. Rigid material under a plate tip cannot be pushed through.
        """
        ...

    def pose(self) -> Pose: ...

    def stop(self) -> None:
        """Halt at once and hold; must work from any thread."""
        ...


@dataclass(frozen=True)
class MoveResult:
    reached: bool          # False when stalled (material round the plates) or stopped
    aperture_mm: float     # aperture at the end of the move
    duration_s: float


@dataclass(frozen=True)
class SpreadResult:
    max_reached_mm: float  # widest aperture actually reached while spreading
    final_mm: float        # aperture after the close
    reached_max: bool
    phase_s: dict[str, float] = field(default_factory=dict)  # "open", "dwell", "close" durations


@runtime_checkable
class Gripper(Protocol):
    max_aperture_mm: float

    def aperture_mm(self) -> float: ...

    def move_to(self, aperture_mm: float, speed_mm_s: float) -> MoveResult:
        """Slew-limited move that blocks until done; out-of-range raises ValueError, nothing moves."""
        ...

    def spread(
        self, max_mm: float, open_speed_mm_s: float, dwell_s: float, close_mm: float,
        close_speed_mm_s: float,
    ) -> SpreadResult:
        """Open outward to `max_mm`, dwell, close to `close_mm`, as one manoeuvre."""
        ...

    def stop(self) -> None:
        """Halt any motion at once, holding position; must work from any thread."""
        ...


@dataclass(frozen=True)
class MassReading:
    mass_g: float
    std_g: float
    n_samples: int
    settled: bool          # std within the settle threshold over the window
    t_s: float = 0.0


@runtime_checkable
class Scale(Protocol):
    def tare(self) -> None:
        """Zero the reading; returns when the tare has completed."""
        ...

    def mass_g(self, window_s: float = 0.5, settle_std_g: float = 0.05,
               timeout_s: float = 5.0) -> MassReading:
        """Average over `window_s`, waiting up to `timeout_s` for a settled window."""
        ...


@runtime_checkable
class Vibrator(Protocol):
    def vibrate(self, duty: float, duration_s: float) -> None:
        """Run at duty in [0, 1] for duration_s, then stop on its own."""
        ...


@runtime_checkable
class Telemetry(Protocol):
    """Where the orchestrator reports what it does (Zenoh in the service, nothing in tests).

    Implementations must never block the caller (bounded queues)."""

    def publish(self, topic: str, payload: dict[str, Any]) -> None: ...


class NullTelemetry:
    def publish(self, topic: str, payload: dict[str, Any]) -> None:
        return None


MassCallback = Callable[[list[tuple[float, float]]], None]  # [(t_s, mass_g), ...]
