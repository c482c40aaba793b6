"""When a group of items is at rest: the one test behind freezing and pile settling.

Resting = 95 % of the items below the creep thresholds and none really moving (above
15 mm/s or 200 deg/s); the rest is solver jitter of wedged items, which freezing stops
instead of integrating. Speeds are either instantaneous (staples: each staple is still once
wedged) or averaged over a window (herbs: branched stems interlock and the solver keeps a
heap of them trembling at 5-10 mm/s while it creeps less than 1 mm in 0.25 s; the window
average is what says whether the heap moves).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from snp_sim.settings import SimSettings

FAST_MM_S = 15.0
FAST_DEG_S = 200.0


def resting(speeds_mm_s: np.ndarray, spins_deg_s: np.ndarray, slow_mm_s: float = 6.0,
            slow_deg_s: float = 45.0) -> bool:
    if len(speeds_mm_s) == 0:
        return True
    if np.any(speeds_mm_s > FAST_MM_S) or np.any(spins_deg_s > FAST_DEG_S):
        return False
    slow = np.count_nonzero((speeds_mm_s < slow_mm_s) & (spins_deg_s < slow_deg_s))
    return bool(slow >= 0.95 * len(speeds_mm_s))


def velocities(client: int, bodies: list[int], st: SimSettings) -> tuple[np.ndarray, np.ndarray]:
    """Instantaneous speeds (mm/s) and spins (deg/s) of `bodies`."""
    sp = np.zeros(len(bodies))
    spin = np.zeros(len(bodies))
    for k, b in enumerate(bodies):
        v, w = pb.getBaseVelocity(b, physicsClientId=client)
        sp[k] = st.mm(math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))
        spin[k] = math.degrees(math.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]))
    return sp, spin


def poses(client: int, bodies: list[int], st: SimSettings) -> tuple[np.ndarray, np.ndarray]:
    """Positions (mm) and xyzw quaternions of `bodies`."""
    pos = np.zeros((len(bodies), 3))
    quat = np.zeros((len(bodies), 4))
    for k, b in enumerate(bodies):
        p, q = pb.getBasePositionAndOrientation(b, physicsClientId=client)
        pos[k] = [st.mm(v) for v in p]
        quat[k] = q
    return pos, quat


def window_speeds(before: tuple[np.ndarray, np.ndarray], after: tuple[np.ndarray, np.ndarray],
                  window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Mean speeds (mm/s) and spins (deg/s) between two `poses` taken `window_s` apart."""
    (p0, q0), (p1, q1) = before, after
    sp = np.linalg.norm(p1 - p0, axis=1) / window_s
    dot = np.clip(np.abs(np.sum(q0 * q1, axis=1)), 0.0, 1.0)
    spin = np.degrees(2.0 * np.arccos(dot)) / window_s
    return sp, spin
