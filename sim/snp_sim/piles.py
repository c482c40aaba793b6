"""Settled piles: generated once per (material, seed, physics settings), then restored.

A pile is generated in its own fresh world by dropping the items from a loose lattice
(into the container for staples; into the return box for herbs, whose walls are then lifted
away, the box being emptied onto the picking area) and letting them settle. Only the final
poses are kept, so a trial built from a cached pile and one built from a fresh pile start
from the same numbers, which keeps trials deterministic for a seed.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet as pb

from snp_sim.bodies import PlatformSpec, create_ground, create_item, create_platform, item_shapes
from snp_sim.materials import ItemShape, MaterialSpec, pile_items
from snp_sim.rest import poses, resting, window_speeds
from snp_sim.settings import SimSettings


@dataclass(frozen=True)
class PileState:
    positions_mm: np.ndarray   # (n, 3)
    quats: np.ndarray          # (n, 4) xyzw
    generate_wall_s: float


_MEMORY: dict[str, PileState] = {}
HERB_SETTLE_MAX_S = 10.0   # a herb heap still creeping after this is used as it is
HERB_REST_WINDOW_S = 0.1
HERB_FINISH_DT_S = 1.0 / 1000.0   # the accurate trial step, whatever the trial's preset
HERB_FINISH_ITERATIONS = 30
HERB_FINISH_MAX_S = 4.0


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    u1, u2, u3 = rng.random(3)
    return np.array([math.sqrt(1 - u1) * math.sin(2 * math.pi * u2),
                     math.sqrt(1 - u1) * math.cos(2 * math.pi * u2),
                     math.sqrt(u1) * math.sin(2 * math.pi * u3),
                     math.sqrt(u1) * math.cos(2 * math.pi * u3)])


def lattice_poses(items: list[ItemShape], region_mm: tuple[float, float], centre_mm:
                  tuple[float, float], z0_mm: float, rng: np.random.Generator,
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Non-overlapping spawn poses: one item per cell of a lattice sized by the largest item."""
    cell = 2 * max(it.extent_mm for it in items) + 0.5
    nx = max(1, int(region_mm[0] // cell))
    ny = max(1, int(region_mm[1] // cell))
    per_layer = nx * ny
    pos = np.zeros((len(items), 3))
    quats = np.zeros((len(items), 4))
    order = rng.permutation(len(items))
    for k, i in enumerate(order):
        layer, rest = divmod(k, per_layer)
        cx, cy = divmod(rest, ny)
        x = centre_mm[0] + (cx + 0.5) * region_mm[0] / nx - region_mm[0] / 2
        y = centre_mm[1] + (cy + 0.5) * region_mm[1] / ny - region_mm[1] / 2
        jitter = 0.15 * cell
        pos[i] = (x + rng.uniform(-jitter, jitter), y + rng.uniform(-jitter, jitter),
                  z0_mm + (layer + 0.5) * cell * 1.05)
        quats[i] = _random_quat(rng)
    return pos, quats


def _quat_matrix(q: np.ndarray) -> np.ndarray:
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def segment_distances(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray,
                      q1: np.ndarray) -> np.ndarray:
    """Closest distances between segments p0-p1 (n, 3) and q0-q1 (m, 3): an (n, m) array."""
    d1 = (p1 - p0)[:, None, :]
    d2 = (q1 - q0)[None, :, :]
    r = p0[:, None, :] - q0[None, :, :]
    a = np.sum(d1 * d1, -1)
    e = np.sum(d2 * d2, -1)
    f = np.sum(d2 * r, -1)
    c = np.sum(d1 * r, -1)
    b = np.sum(d1 * d2, -1)
    denom = a * e - b * b
    s = np.where(denom > 1e-12, np.clip((b * f - c * e) / np.maximum(denom, 1e-12), 0, 1), 0.0)
    t = (b * s + f) / np.maximum(e, 1e-12)
    t = np.clip(t, 0, 1)
    s = np.clip((b * t - c) / np.maximum(a, 1e-12), 0, 1)
    diff = p0[:, None, :] + d1 * s[..., None] - q0[None, :, :] - d2 * t[..., None]
    return np.sqrt(np.sum(diff * diff, -1))


def cloud_poses(items: list[ItemShape], region_mm: tuple[float, float],
                centre_mm: tuple[float, float], z0_mm: float, height_mm: float,
                rng: np.random.Generator, clearance_mm: float = 0.3,
                fit_segments: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """A dense random cloud of non-overlapping items (exact capsule distances).

    Items poured as a cloud settle into interleaved piles (legs through other items' crowns),
    which a one-item-per-cell lattice never produces. The cloud grows taller when it cannot
    place an item in 200 tries. `fit_segments` bounds the items' capsules by the region
    instead of their bounding spheres: long stems then fit a box shorter than they are, at
    the orientations that fit, as when herbs are put back into the return box.
    """
    pos = np.zeros((len(items), 3))
    quats = np.zeros((len(items), 4))
    placed_a: list[np.ndarray] = []
    placed_b: list[np.ndarray] = []
    placed_r: list[float] = []
    top = z0_mm + height_mm
    for i, it in enumerate(items):
        a_loc = np.array([s.a_mm for s in it.segments])
        b_loc = np.array([s.b_mm for s in it.segments])
        radii = np.array([s.radius_mm for s in it.segments])
        for attempt in range(10_000):
            if attempt and attempt % 200 == 0:
                top += 2.0
            q = _random_quat(rng)
            rot = _quat_matrix(q)
            ext = 0.0 if fit_segments else it.extent_mm
            c = np.array([centre_mm[0] + rng.uniform(-1, 1) * max(0.0, region_mm[0] / 2 - ext),
                          centre_mm[1] + rng.uniform(-1, 1) * max(0.0, region_mm[1] / 2 - ext),
                          rng.uniform(z0_mm + ext, max(z0_mm + ext, top - ext))])
            wa = a_loc @ rot.T + c
            wb = b_loc @ rot.T + c
            if np.min(np.minimum(wa[:, 2], wb[:, 2]) - radii) < z0_mm:
                continue
            if fit_segments:
                ends = np.concatenate([wa, wb])
                r2 = np.concatenate([radii, radii])
                off = np.abs(ends[:, :2] - np.asarray(centre_mm)) + r2[:, None]
                if np.any(off > np.asarray(region_mm) / 2):
                    continue
            if placed_a:
                pa = np.concatenate(placed_a)
                pb_ = np.concatenate(placed_b)
                pr = np.concatenate(placed_r)
                dist = segment_distances(wa, wb, pa, pb_)
                if np.any(dist < radii[:, None] + pr[None, :] + clearance_mm):
                    continue
            placed_a.append(wa)
            placed_b.append(wb)
            placed_r.append(radii)
            pos[i] = c
            quats[i] = q
            break
        else:
            raise RuntimeError("could not place the pile's items")
    return pos, quats


def _key(spec: MaterialSpec, seed: int, st: SimSettings, layout: str) -> str:
    generator = "v4" if spec.pile == "container" else "v6-bow8-slump1ms"   # v4 herbs: lattice tower
    raw = f"{spec.key()}|{seed}|{st.key()}|{layout}|{generator}"
    return hashlib.sha1(raw.encode()).hexdigest()[:16]


def generate_pile(spec: MaterialSpec, seed: int, st: SimSettings, container: PlatformSpec,
                  return_box_mm: tuple[float, float, float], pour: bool = False) -> PileState:
    import time

    t0 = time.perf_counter()
    items = pile_items(spec, seed)
    rng = np.random.default_rng([seed, 11])
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -st.gravity, physicsClientId=client)
        pb.setPhysicsEngineParameter(fixedTimeStep=st.settle_dt_s,
                                     numSolverIterations=st.solver_iterations,
                                     warmStartingFactor=st.warm_starting_factor,
                                     deterministicOverlappingPairs=1, physicsClientId=client)
        create_ground(client, st, container.floor_top_mm - container.floor_mm)
        walls: list[int] = []
        if spec.pile == "container":
            create_platform(client, container, st)
            # Temporary walls above the container's rim keep falling items in (a funnel).
            funnel = PlatformSpec("funnel", container.centre_mm, container.inner_mm, 150.0,
                                  floor_top_mm=container.floor_top_mm + container.wall_h_mm)
            walls = _box_walls(client, funnel, st)
            region = (container.inner_mm[0] - 2, container.inner_mm[1] - 2)
            centre = container.centre_mm
        else:
            create_platform(client, container, st)
            bx, by, bh = return_box_mm
            box = PlatformSpec("box", container.centre_mm, (bx, by), bh,
                               floor_top_mm=container.floor_top_mm, floor_mm=1.0)
            walls = _box_walls(client, box, st)
            region = (bx - 6, by - 6)
            centre = container.centre_mm
        if spec.pile == "container" and (pour or st.pour):
            pos, quats = cloud_poses(items, region, centre, container.floor_top_mm + 0.5,
                                     container.wall_h_mm * 1.5, rng)
        elif spec.pile == "area":
            # Herbs go back into the return box as a loose tangle; a lattice sized by the
            # longest stem holds one item per layer (a 14 m column for 112 rocket leaves,
            # still falling when the trial starts).
            pos, quats = cloud_poses(items, region, centre, container.floor_top_mm + 1.0,
                                     return_box_mm[2], rng, fit_segments=True)
        else:
            pos, quats = lattice_poses(items, region, centre, container.floor_top_mm + 1.0, rng)
        bodies = []
        cache: dict[int, tuple[int, int]] = {}
        for i, it in enumerate(items):
            k = id(it) if spec.kind == "herb" else 0
            if k not in cache:
                cache[k] = item_shapes(client, it, st, (0.7, 0.7, 0.7, 1))
            bodies.append(create_item(client, cache[k], it, spec, st, pos[i], quats[i]))
        fast_steps = int(round(st.settle_fast_s / st.settle_dt_s))
        for _ in range(fast_steps):
            pb.stepSimulation(physicsClientId=client)
        if walls:
            for w in walls:
                pb.removeBody(w, physicsClientId=client)
        # A tipped-out heap slumps at 1 ms, not at the pile step: at 1/240 s a stem lying on
        # the floor gets a three-point contact whose first point carries no load, and Bullet
        # applies rolling friction at that point only, so stems rolled off the area for good.
        dt_s = HERB_FINISH_DT_S if spec.pile == "area" else st.dt_s
        pb.setPhysicsEngineParameter(fixedTimeStep=dt_s, physicsClientId=client)
        rest = max(0.0, st.settle_s - st.settle_fast_s)
        for _ in range(int(round(rest / dt_s))):
            pb.stepSimulation(physicsClientId=client)
        if spec.pile == "area":
            # A tipped-out heap of long stems slumps for seconds; the trial must start from
            # rest, or it pays for (and picks from) a collapsing heap. Then the heap settles
            # again at the trial's iterations: thin branches sink into each other at the
            # pile's, and more would push them apart (the heap rose by 9 mm in 0.4 s).
            _settle_to_rest(client, bodies, st, dt_s, HERB_SETTLE_MAX_S)
            pb.setPhysicsEngineParameter(fixedTimeStep=HERB_FINISH_DT_S,
                                         numSolverIterations=HERB_FINISH_ITERATIONS,
                                         physicsClientId=client)
            _settle_to_rest(client, bodies, st, HERB_FINISH_DT_S, HERB_FINISH_MAX_S)
        out_pos, out_q = poses(client, bodies, st)
    finally:
        pb.disconnect(client)
    return PileState(out_pos, out_q, time.perf_counter() - t0)


def _settle_to_rest(client: int, bodies: list[int], st: SimSettings, dt_s: float,
                    max_s: float) -> None:
    """Step until the items rest on window averages (rest.py), or for `max_s`."""
    check = max(1, int(round(HERB_REST_WINDOW_S / dt_s)))
    before = poses(client, bodies, st)
    for _ in range(int(round(max_s / (check * dt_s)))):
        for _ in range(check):
            pb.stepSimulation(physicsClientId=client)
        after = poses(client, bodies, st)
        if resting(*window_speeds(before, after, check * dt_s)):
            return
        before = after


def _box_walls(client: int, spec: PlatformSpec, st: SimSettings) -> list[int]:
    """The return box's four walls as static slabs (lifted away to empty the box)."""
    ix, iy = spec.inner_mm
    w, h = spec.wall_mm, spec.wall_h_mm
    out = []
    for half, centre in (
        ((w / 2, iy / 2 + w, h / 2), (ix / 2 + w / 2, 0, h / 2)),
        ((w / 2, iy / 2 + w, h / 2), (-ix / 2 - w / 2, 0, h / 2)),
        ((ix / 2, w / 2, h / 2), (0, iy / 2 + w / 2, h / 2)),
        ((ix / 2, w / 2, h / 2), (0, -iy / 2 - w / 2, h / 2)),
    ):
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[st.u(v) for v in half],
                                      physicsClientId=client)
        pos = [st.u(spec.centre_mm[0] + centre[0]), st.u(spec.centre_mm[1] + centre[1]),
               st.u(spec.floor_top_mm + centre[2])]
        out.append(pb.createMultiBody(0, col, -1, pos, physicsClientId=client))
    return out


def settled_pile(spec: MaterialSpec, seed: int, st: SimSettings, container: PlatformSpec,
                 return_box_mm: tuple[float, float, float],
                 cache_dir: Path | None = None) -> PileState:
    """The settled pile for a seed: from memory, the disk cache, or generated (and cached)."""
    key = _key(spec, seed, st, f"{container}|{return_box_mm}")
    if key in _MEMORY:
        return _MEMORY[key]
    path = cache_dir / f"pile-{key}.npz" if cache_dir is not None else None
    if path is not None and path.exists():
        data = np.load(path)
        state = PileState(data["positions_mm"], data["quats"], 0.0)
    else:
        state = generate_pile(spec, seed, st, container, return_box_mm)
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            tmp = path.with_name(path.name + f".{np.random.default_rng().integers(1 << 30)}.tmp.npz")
            np.savez(tmp, positions_mm=state.positions_mm, quats=state.quats)
            tmp.replace(path)
    _MEMORY[key] = state
    return state
