"""Flexible herb stems: a herb as a chain of stem pieces on spherical joints with bending springs.

A rigid 70-100 mm stem that a plate pushes moves whole, so a spread shifts the entire tangle
instead of separating it (sim/README.md, "Flexible stems"). Here the stem (the item's first
segments, a polyline) is cut into `pieces` equal lengths; each side branch rides on the piece its root lies
on. Pieces are Featherstone links joined by spherical joints. Each joint is a linear elastic
hinge: torque -k r - c w, with r the joint's rotation vector, k = EI / L (beam bending over one
piece length L), and c a fraction of critical damping for the child piece about its joint. The
torques are applied explicitly every step, so a hinge must be slow against the step (w dt at
most MAX_OMEGA_DT, checked for every herb at build).

A frozen herb (SimStation's resting-pile freeze) gets a fixed base and joints locked by motors,
with collisions off: Featherstone links cannot be given zero mass.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from snp_sim.bodies import capsule_shapes
from snp_sim.materials import ItemShape, MaterialSpec, mass_properties
from snp_sim.settings import SimSettings

_LOCK_FORCE = 1e9   # world torque units: a frozen herb's joints do not move
MAX_OMEGA_DT = 0.5


@dataclass
class FlexHerb:
    body: int
    joints: list[int]
    k: np.ndarray             # bending stiffness per joint, world torque per rad
    c: np.ndarray             # bending damping, world torque per rad/s
    k_twist: np.ndarray       # torsion about the stem
    c_twist: np.ndarray
    axis: np.ndarray          # the stem's direction in every piece's frame
    link_mass: np.ndarray     # world mass units, base first
    base_inertia: list[float]
    frozen: bool = False


def _quat_from_axes(axes: np.ndarray) -> list[float]:
    m = axes
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax([m[0, 0], m[1, 1], m[2, 2]]))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k]) * 2
        q = [0.0, 0.0, 0.0, (m[k, j] - m[j, k]) / s]
        q[i] = s / 4
        q[j] = (m[j, i] + m[i, j]) / s
        q[k] = (m[k, i] + m[i, k]) / s
    return [float(v) for v in q]


def stem_pieces(item: ItemShape, pieces: int) -> tuple[list[np.ndarray], list[list[tuple]]]:
    """Cut points along the stem (pieces + 1, item frame, mm) and each piece's capsules.

    The stem (item.segments[:stem_segments], a polyline) is cut into equal arc lengths; each
    side branch rides on the piece its root lies on."""
    segs = [(np.array(g.a_mm), np.array(g.b_mm), g.radius_mm) for g in item.segments]
    stem, branches = segs[:item.stem_segments], segs[item.stem_segments:]
    lengths = np.array([float(np.linalg.norm(b - a)) for a, b, _ in stem])
    starts = np.concatenate([[0.0], np.cumsum(lengths)])
    total = float(starts[-1])

    def at(s: float) -> np.ndarray:
        i = min(len(stem) - 1, int(np.searchsorted(starts, s, side="right")) - 1)
        a, b, _ = stem[i]
        return a + (b - a) * ((s - starts[i]) / lengths[i])

    marks = [total * k / pieces for k in range(pieces + 1)]
    cuts = [at(s) for s in marks]
    parts: list[list[tuple]] = []
    for k in range(pieces):
        lo, hi = marks[k], marks[k + 1]
        part = []
        for i, (_, _, r) in enumerate(stem):   # the stem's sub-segments inside [lo, hi]
            s0, s1 = max(lo, starts[i]), min(hi, starts[i + 1])
            if s1 - s0 > 1e-9:
                part.append((at(s0) if s0 > starts[i] else stem[i][0],
                             at(s1) if s1 < starts[i + 1] else stem[i][1], r))
        parts.append(part)
    for a, b, r in branches:
        near = [_nearest_on_segment(a, sa, sb) for sa, sb, _ in stem]   # (distance, t) on each
        i = int(np.argmin([d for d, _ in near]))
        s = starts[i] + near[i][1] * lengths[i]
        parts[min(pieces - 1, max(0, int(s / total * pieces)))].append((a, b, r))
    return cuts, parts


def _nearest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Distance from `p` to segment a-b, and where along it (0..1) the nearest point lies."""
    d = b - a
    t = float(np.clip((p - a) @ d / (d @ d), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * d))), t


def create_flexible_herb(client: int, item: ItemShape, spec: MaterialSpec, st: SimSettings,
                         pos_mm: np.ndarray, quat: np.ndarray,
                         rgba: tuple[float, float, float, float]) -> FlexHerb:
    """The herb `item` at the pose a rigid one would have (COM `pos_mm`, `quat`), straight."""
    n = st.herb_stem_pieces
    cuts, parts = stem_pieces(item, n)
    rot = np.array(pb.getMatrixFromQuaternion(list(quat))).reshape(3, 3)
    cols, viss, masses, coms, orns, inertias = [], [], [], [], [], []
    bend_g_mm2, twist_g_mm2 = [], []     # each piece's smallest inertia across and along the stem
    # Torsion is about the stem's chord: a bowed stem's pieces differ from it by half the bow.
    axis = (cuts[-1] - cuts[0]) / np.linalg.norm(cuts[-1] - cuts[0])
    perp = np.linalg.svd(np.eye(3) - np.outer(axis, axis))[0][:, :2]   # two axes across the stem
    for k, part in enumerate(parts):
        origin = cuts[k]
        col, vis = capsule_shapes(client, [(a - origin, b - origin, r) for a, b, r in part], st, rgba)
        cols.append(col)
        viss.append(vis)
        m_g, com, moments, axes = mass_properties(part, spec.density_g_cm3)
        masses.append(st.m(m_g))
        rel = com - origin
        coms.append([st.u(v) for v in rel])
        orns.append(_quat_from_axes(axes))
        inertias.append([st.m(v) * st.length_per_mm ** 2 for v in moments])
        # A free piece turns about its own COM: its inertia there bounds how fast a hinge can
        # swing it, in any direction (products of inertia included).
        inv = np.linalg.inv(axes @ np.diag(moments) @ axes.T)
        twist_g_mm2.append(float(1.0 / (axis @ inv @ axis)))
        bend_g_mm2.append(float(1.0 / np.linalg.eigvalsh(perp.T @ inv @ perp).max()))
    base_world = np.asarray(pos_mm) + rot @ cuts[0]
    body = pb.createMultiBody(
        masses[0], cols[0], viss[0], [st.u(v) for v in base_world], list(quat),
        baseInertialFramePosition=coms[0], baseInertialFrameOrientation=orns[0],
        linkMasses=masses[1:], linkCollisionShapeIndices=cols[1:], linkVisualShapeIndices=viss[1:],
        linkPositions=[[st.u(v) for v in cuts[k] - cuts[k - 1]] for k in range(1, n)],
        linkOrientations=[[0.0, 0.0, 0.0, 1.0]] * (n - 1),
        linkInertialFramePositions=coms[1:], linkInertialFrameOrientations=orns[1:],
        linkParentIndices=list(range(n - 1)), linkJointTypes=[pb.JOINT_SPHERICAL] * (n - 1),
        linkJointAxis=[[0.0, 0.0, 1.0]] * (n - 1), useMaximalCoordinates=False,
        physicsClientId=client)
    for link in range(-1, n - 1):
        pb.changeDynamics(body, link, lateralFriction=spec.friction, restitution=spec.restitution,
                          rollingFriction=st.u(spec.rolling_mm), spinningFriction=st.u(spec.rolling_mm),
                          frictionAnchor=int(spec.friction_anchor), linearDamping=0.0, angularDamping=0.0,
                          jointDamping=0.0, localInertiaDiagonal=inertias[link + 1],
                          physicsClientId=client)
    joints = list(range(n - 1))
    _motors(client, body, joints, 0.0)
    piece_m = item.stem_length_mm / n / 1000.0
    k_bend_n_m = st.herb_flexural_rigidity_n_m2 / piece_m
    bend_red, twist_red = _reduced(bend_g_mm2), _reduced(twist_g_mm2)
    # An explicit spring-damper is stable for w dt well under 1 (symplectic Euler: the spring
    # alone needs w dt < 2, and damping c dt / I < 2): bending must keep w dt <= MAX_OMEGA_DT.
    omega_dt = float(np.sqrt(k_bend_n_m / (bend_red.min() * 1e-9)) * st.dt_s)
    if omega_dt > MAX_OMEGA_DT:
        raise ValueError(f"a stem hinge's w dt is {omega_dt:.2f} at a {st.dt_s * 1e3:g} ms step "
                         f"(at most {MAX_OMEGA_DT}): use fewer pieces, a softer stem or a smaller step")
    # Torsion: GJ = EI / (1 + nu) for a round rod (nu = 0.4), but a stem's twist inertia is tiny,
    # so it is capped at what the explicit step can hold.
    k_twist_n_m = np.minimum(k_bend_n_m / 1.4,
                             (MAX_OMEGA_DT / st.dt_s) ** 2 * twist_red * 1e-9)
    to_w = st.force(1.0) * st.u(1000.0)          # N m -> world torque
    i_w = st.mass_per_g * st.length_per_mm ** 2   # g mm^2 -> world inertia
    zeta = st.herb_bending_damping_ratio
    k = np.full(n - 1, k_bend_n_m * to_w)
    c = zeta * 2.0 * np.sqrt(k * bend_red * i_w)
    kt = k_twist_n_m * to_w
    ct = zeta * 2.0 * np.sqrt(kt * twist_red * i_w)
    return FlexHerb(body, joints, k, c, kt, ct, axis, np.array(masses), inertias[0])


def _reduced(per_piece: list[float]) -> np.ndarray:
    """At each joint, the reduced inertia of its two neighbouring pieces (a lower bound: the
    rest of the chain only adds inertia)."""
    a, b = np.array(per_piece[:-1]), np.array(per_piece[1:])
    return a * b / (a + b)


def _motors(client: int, body: int, joints: list[int], force: float,
            targets: list[list[float]] | None = None) -> None:
    """Joint motors: force 0 frees the joints for the springs; a large force locks them."""
    for j in joints:
        tgt = targets[j] if targets is not None else [0.0, 0.0, 0.0, 1.0]
        pb.setJointMotorControlMultiDof(body, j, pb.POSITION_CONTROL, targetPosition=tgt,
                                        targetVelocity=[0.0, 0.0, 0.0], positionGain=1.0,
                                        velocityGain=1.0, force=[force] * 3, physicsClientId=client)


def rotation_vector(q: tuple[float, ...]) -> np.ndarray:
    """Axis times angle (rad) of an xyzw quaternion, the short way round."""
    x, y, z, w = q
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    s = math.sqrt(x * x + y * y + z * z)
    if s < 1e-12:
        return np.array([2 * x, 2 * y, 2 * z])
    ang = 2 * math.atan2(s, w)
    return np.array([x, y, z]) * (ang / s)


def apply_springs(client: int, herbs: Iterable[FlexHerb]) -> None:
    """This step's hinge torques (pybullet clears applied torques after every step)."""
    for h in herbs:
        if h.frozen:
            continue
        states = pb.getJointStatesMultiDof(h.body, h.joints, physicsClientId=client)
        torques = []
        u = h.axis
        for j, s in enumerate(states):
            r = rotation_vector(s[0])
            w = np.asarray(s[1])
            r_t, w_t = (r @ u) * u, (w @ u) * u
            t = (-h.k[j] * (r - r_t) - h.c[j] * (w - w_t)
                 - h.k_twist[j] * r_t - h.c_twist[j] * w_t)
            torques.append([float(v) for v in t])
        pb.setJointMotorControlMultiDofArray(h.body, h.joints, pb.TORQUE_CONTROL, forces=torques,
                                             physicsClientId=client)


def freeze(client: int, h: FlexHerb) -> None:
    """Static where it lies: fixed base, joints locked at their present bend, no collisions."""
    pb.resetBaseVelocity(h.body, [0, 0, 0], [0, 0, 0], physicsClientId=client)
    states = pb.getJointStatesMultiDof(h.body, h.joints, physicsClientId=client)
    targets = [list(s[0]) for s in states]
    for j in h.joints:
        pb.resetJointStateMultiDof(h.body, j, targets[j], targetVelocity=[0.0, 0.0, 0.0],
                                   physicsClientId=client)
    pb.changeDynamics(h.body, -1, mass=0.0, physicsClientId=client)
    _motors(client, h.body, h.joints, _LOCK_FORCE, targets)
    for link in range(-1, len(h.joints)):
        pb.setCollisionFilterGroupMask(h.body, link, 0, 0, physicsClientId=client)
    h.frozen = True


def thaw(client: int, h: FlexHerb) -> None:
    pb.changeDynamics(h.body, -1, mass=float(h.link_mass[0]), localInertiaDiagonal=h.base_inertia,
                      physicsClientId=client)
    _motors(client, h.body, h.joints, 0.0)
    for link in range(-1, len(h.joints)):
        pb.setCollisionFilterGroupMask(h.body, link, 1, -1, physicsClientId=client)
    pb.changeDynamics(h.body, -1, activationState=pb.ACTIVATION_STATE_WAKE_UP,
                      physicsClientId=client)
    h.frozen = False


def centre_of_mass_mm(client: int, h: FlexHerb, st: SimSettings) -> np.ndarray:
    """The whole herb's COM (the base's pose is only its first piece's)."""
    p = [pb.getBasePositionAndOrientation(h.body, physicsClientId=client)[0]]
    if h.joints:
        p += [s[0] for s in pb.getLinkStates(h.body, h.joints, physicsClientId=client)]
    com = (np.array(p) * h.link_mass[:, None]).sum(axis=0) / h.link_mass.sum()
    return np.array([st.mm(v) for v in com])


def link_masses(h: FlexHerb) -> list[tuple[int, float]]:
    """(link index, world mass) of every piece, base first, for per-piece forces."""
    return [(link - 1, float(m)) for link, m in enumerate(h.link_mass)]
