"""`Camera` backend: a fixed top-down depth camera with RealSense-D435-like intrinsics.

Depth is rendered by pybullet's software renderer and linearised from the z-buffer,
z = far near / (far - (far - near) d), which is planar depth along the optical axis, as the
RealSense reports it; stored as uint16 mm, 0 = no data. Optional noise: RMS error growing
with z^2 (stereo: sigma = z^2 * subpixel / (fx * baseline), 0.08 px, 50 mm baseline, about
1.5 mm at 600 mm) and holes at depth discontinuities plus a few random dropouts.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pybullet as pb
from snp_host.interfaces import DepthFrame, Intrinsics

from snp_sim.station import SimStation

D435_640x480 = Intrinsics(fx=383.0, fy=383.0, cx=320.0, cy=240.0, width=640, height=480)


def d435_like(width_px: int, height_px: int) -> Intrinsics:
    """The D435's 640 x 480 depth intrinsics at another resolution (the station's
    `camera.width_px`, `camera.height_px`): the same horizontal field of view, square pixels,
    principal point at the centre. 640 x 480 gives D435_640x480 exactly."""
    if not (width_px >= 16 and height_px >= 16):
        raise ValueError(f"camera resolution must be at least 16 x 16 px, got {width_px} x {height_px}")
    f = D435_640x480.fx * width_px / D435_640x480.width
    return Intrinsics(fx=f, fy=f, cx=width_px / 2, cy=height_px / 2, width=int(width_px),
                      height=int(height_px))


@dataclass(frozen=True)
class DepthNoise:
    subpixel_px: float = 0.08
    baseline_mm: float = 50.0
    edge_jump_mm: float = 8.0       # discontinuities larger than this may lose pixels
    edge_hole_p: float = 0.3
    random_hole_p: float = 0.002


def projection_matrix(k: Intrinsics, near: float, far: float) -> list[float]:
    """OpenGL projection (column-major) for pinhole intrinsics, rows counted downwards."""
    w, h = k.width, k.height
    m = np.zeros((4, 4))
    m[0, 0] = 2 * k.fx / w
    m[0, 2] = 1 - 2 * k.cx / w
    m[1, 1] = 2 * k.fy / h
    m[1, 2] = 2 * k.cy / h - 1
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2 * far * near / (far - near)
    m[3, 2] = -1
    return [float(v) for v in m.T.reshape(-1)]


class SimCamera:
    """Looks straight down from `camera_height_mm` above the station origin."""

    def __init__(self, station: SimStation, intrinsics: Intrinsics = D435_640x480,
                 noise: DepthNoise | None = None, seed: int = 0, rgb: bool = False) -> None:
        self.station = station
        self.intrinsics = intrinsics
        self.noise = noise
        self.rgb = rgb
        self.reseed(seed)
        self.height_mm = station.layout.camera_height_mm

    def reseed(self, seed: int) -> None:
        """Depth noise from `seed` on, as in a camera built for that trial."""
        self._rng = np.random.default_rng([seed, 5])

    def capture(self) -> DepthFrame:
        st = self.station.settings
        k = self.intrinsics
        near_mm, far_mm = 100.0, self.height_mm + 400.0
        near, far = st.u(near_mm), st.u(far_mm)
        view = pb.computeViewMatrix([0, 0, st.u(self.height_mm)], [0, 0, 0], [0, 1, 0])
        proj = projection_matrix(k, near, far)
        with self.station.lock:
            _, _, rgba, zbuf, _ = pb.getCameraImage(
                k.width, k.height, view, proj, renderer=pb.ER_TINY_RENDERER,
                flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=self.station.client)
        d = np.asarray(zbuf, dtype=np.float64).reshape(k.height, k.width)
        z_mm = far_mm * near_mm / (far_mm - (far_mm - near_mm) * d)
        valid = d < 1.0 - 1e-7
        if self.noise is not None:
            z_mm, valid = self._apply_noise(z_mm, valid)
        depth = np.where(valid, np.clip(np.rint(z_mm), 0, 65535), 0).astype(np.uint16)
        rgb = None
        if self.rgb:
            rgb = np.asarray(rgba, dtype=np.uint8).reshape(k.height, k.width, 4)[:, :, :3].copy()
        return DepthFrame(depth, k, float(self.height_mm), self.station.sim_time_s, rgb)

    def _apply_noise(self, z_mm: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = self.noise
        assert n is not None
        sigma = z_mm ** 2 * n.subpixel_px / (self.intrinsics.fx * n.baseline_mm)
        z = z_mm + self._rng.normal(0.0, 1.0, z_mm.shape) * sigma
        jump = np.zeros_like(z_mm, dtype=bool)
        jump[:, 1:] |= np.abs(np.diff(z_mm, axis=1)) > n.edge_jump_mm
        jump[1:, :] |= np.abs(np.diff(z_mm, axis=0)) > n.edge_jump_mm
        holes = (jump & (self._rng.random(z.shape) < n.edge_hole_p)) | (
            self._rng.random(z.shape) < n.random_hole_p)
        return z, valid & ~holes

    def close(self) -> None:
        return None


def sim_camera(station: SimStation, camera_cfg: Any, seed: int = 0, rgb: bool = False) -> SimCamera:
    """The station config's camera (`[camera]`: resolution, `sim_depth_noise`) in the simulator."""
    return SimCamera(station, d435_like(camera_cfg.width_px, camera_cfg.height_px),
                     noise=DepthNoise() if camera_cfg.sim_depth_noise else None, seed=seed, rgb=rgb)
