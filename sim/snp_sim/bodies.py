"""pybullet bodies of the station: capsule items, weighing platforms, the gripper.

Everything is built in scaled world units (see settings.py); callers speak mm and g.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from snp_sim.materials import ItemShape, MaterialSpec
from snp_sim.settings import SimSettings


def quat_turning(a: np.ndarray, b: np.ndarray) -> list[float]:
    """The shortest rotation (xyzw) taking unit vector `a` onto unit vector `b`."""
    axis = np.cross(a, b)
    s = float(np.linalg.norm(axis))
    if s < 1e-9:
        if float(a @ b) > 0:
            return [0.0, 0.0, 0.0, 1.0]
        # Opposite: half a turn about any axis across `a` (about x for a = z).
        p = np.cross([0.0, 1.0, 0.0], a)
        if np.linalg.norm(p) < 1e-9:
            p = np.cross([1.0, 0.0, 0.0], a)
        return [*(float(v) for v in p / np.linalg.norm(p)), 0.0]
    ang = math.atan2(s, float(a @ b))
    axis = axis / s
    return [float(v) for v in (*(axis * math.sin(ang / 2)), math.cos(ang / 2))]


def _capsule_frame(a: np.ndarray, b: np.ndarray) -> tuple[list[float], list[float], float]:
    """Centre, orientation (capsule axis = local z) and length of a segment."""
    d = b - a
    ln = float(np.linalg.norm(d))
    return list((a + b) / 2), quat_turning(np.array([0.0, 0, 1]), d / ln), ln


def capsule_shapes(client: int, segments: list[tuple[np.ndarray, np.ndarray, float]], st: SimSettings,
                   rgba: tuple[float, float, float, float]) -> tuple[int, int]:
    """Collision and visual shape arrays of capsules (a_mm, b_mm, radius_mm) in a body's frame."""
    pos, orn, radii, lengths = [], [], [], []
    for a, b, r in segments:
        c, q, ln = _capsule_frame(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        pos.append([st.u(v) for v in c])
        orn.append(q)
        radii.append(st.u(r))
        lengths.append(st.u(ln))
    n = len(segments)
    col = pb.createCollisionShapeArray([pb.GEOM_CAPSULE] * n, radii=radii, lengths=lengths,
                                       collisionFramePositions=pos,
                                       collisionFrameOrientations=orn, physicsClientId=client)
    vis = pb.createVisualShapeArray([pb.GEOM_CAPSULE] * n, radii=radii, lengths=lengths,
                                    visualFramePositions=pos, visualFrameOrientations=orn,
                                    rgbaColors=[list(rgba)] * n, physicsClientId=client)
    return col, vis


def item_shapes(client: int, item: ItemShape, st: SimSettings,
                rgba: tuple[float, float, float, float]) -> tuple[int, int]:
    """Collision and visual shape arrays of one item."""
    return capsule_shapes(client, [(g.a_mm, g.b_mm, g.radius_mm) for g in item.segments], st, rgba)


def contact_spring(st: SimSettings, stiffness_n_per_mm: float, mass_g: float,
                   damping_ratio: float) -> tuple[float, float]:
    """A spring-damper contact in world units (Bullet turns it into per-contact ERP/CFM):
    stiffness as force per length, damping that fraction of critical for `mass_g`."""
    k = st.force(stiffness_n_per_mm) / st.u(1.0)
    return k, damping_ratio * 2.0 * math.sqrt(k * st.m(mass_g))


def create_item(client: int, shapes: tuple[int, int], item: ItemShape, spec: MaterialSpec,
                st: SimSettings, pos_mm: np.ndarray, quat: np.ndarray) -> int:
    body = pb.createMultiBody(st.m(item.mass_g), shapes[0], shapes[1],
                              [st.u(v) for v in pos_mm], list(quat),
                              useMaximalCoordinates=True, physicsClientId=client)
    inertia = [st.m(i) * st.length_per_mm ** 2 for i in item.inertia_g_mm2]
    pb.changeDynamics(body, -1, mass=st.m(item.mass_g), localInertiaDiagonal=inertia,
                      lateralFriction=spec.friction,
                      restitution=spec.restitution, rollingFriction=st.u(spec.rolling_mm),
                      spinningFriction=st.u(spec.rolling_mm),
                      physicsClientId=client)
    if spec.kind == "staple" and st.staple_stiffness_n_per_mm > 0:
        k, c = contact_spring(st, st.staple_stiffness_n_per_mm, item.mass_g, st.staple_damping_ratio)
        pb.changeDynamics(body, -1, contactStiffness=k, contactDamping=c, physicsClientId=client)
    if spec.kind == "herb":
        # Friction anchors hold a resting contact where it is: without them a heap of
        # branched stems at rocket's friction creeps in the solver at 5-25 mm/s and never
        # rests (sim/README.md, "Herb heaps").
        pb.changeDynamics(body, -1, frictionAnchor=1, physicsClientId=client)
    return body


@dataclass(frozen=True)
class PlatformSpec:
    """A weighing platform: a floor with walls on a load cell (a fixed constraint)."""

    name: str
    centre_mm: tuple[float, float]
    inner_mm: tuple[float, float]
    wall_h_mm: float
    floor_top_mm: float = 0.0
    wall_mm: float = 8.0
    floor_mm: float = 10.0
    mass_g: float = 300.0
    friction: float = 0.39     # x 0.77 (steel) = 0.3, steel on a plastic tray


@dataclass
class Platform:
    spec: PlatformSpec
    body: int


def create_platform(client: int, spec: PlatformSpec, st: SimSettings) -> Platform:
    """A static compound body; its load cell sums the contact forces it bears (station.py).

    Static, so a resting pile can sleep (a dynamic platform mount joins the pile's island
    and keeps waking it). Thick boxes (10 mm floor, 8 mm walls) so a 1.5 mm wire cannot
    cross a wall within one step, which it does through a 2 mm floor at 1/240 s.
    """
    ix, iy = spec.inner_mm
    w, f, h = spec.wall_mm, spec.floor_mm, spec.wall_h_mm
    boxes = [((ix / 2 + w, iy / 2 + w, f / 2), (0, 0, -f / 2))]
    if h > 0:
        boxes += [
            ((w / 2, iy / 2 + w, h / 2), (ix / 2 + w / 2, 0, h / 2)),
            ((w / 2, iy / 2 + w, h / 2), (-ix / 2 - w / 2, 0, h / 2)),
            ((ix / 2, w / 2, h / 2), (0, iy / 2 + w / 2, h / 2)),
            ((ix / 2, w / 2, h / 2), (0, -iy / 2 - w / 2, h / 2)),
        ]
    half = [[st.u(v) for v in b[0]] for b in boxes]
    pos = [[st.u(v) for v in b[1]] for b in boxes]
    n = len(boxes)
    col = pb.createCollisionShapeArray([pb.GEOM_BOX] * n, halfExtents=half,
                                       collisionFramePositions=pos, physicsClientId=client)
    vis = pb.createVisualShapeArray([pb.GEOM_BOX] * n, halfExtents=half, visualFramePositions=pos,
                                    rgbaColors=[[0.55, 0.55, 0.6, 1]] * n, physicsClientId=client)
    base = [st.u(spec.centre_mm[0]), st.u(spec.centre_mm[1]), st.u(spec.floor_top_mm)]
    body = pb.createMultiBody(0, col, vis, base, useMaximalCoordinates=True,
                              physicsClientId=client)
    pb.changeDynamics(body, -1, lateralFriction=spec.friction, restitution=0.0,
                      physicsClientId=client)
    return Platform(spec, body)


def create_ground(client: int, st: SimSettings, top_mm: float) -> int:
    """A large static slab that catches whatever leaves a platform."""
    half = [st.u(800), st.u(800), st.u(25)]
    col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=client)
    body = pb.createMultiBody(0, col, -1, [0, 0, st.u(top_mm - 25)], physicsClientId=client)
    pb.changeDynamics(body, -1, lateralFriction=0.5, physicsClientId=client)
    return body


@dataclass(frozen=True)
class GripperGeometry:
    plate_width_mm: float = 40.0       # along the plate, across the opening axis
    plate_thickness_mm: float = 3.0
    plate_height_mm: float = 60.0
    max_aperture_mm: float = 71.12
    # A jaw's moving mass with the servo's reflected inertia. At 1 g a 16 N squeeze
    # accelerated the plate 16 mm per 1 ms step once contact broke; 30 g keeps that
    # under 0.6 mm and converges (sim/README.md "Grip force").
    plate_mass_g: float = 30.0
    palm_mass_g: float = 250.0


# Joint indices of the gripper multibody.
J_X, J_Y, J_Z, J_YAW, J_LEFT, J_RIGHT = range(6)
PLATE_DAMPING_MASS_G = 0.44   # soft plate faces are damped critically for one l = 10 staple


def create_gripper(client: int, geo: GripperGeometry, st: SimSettings) -> int:
    """Fixed-base multibody: x, y, z carriages, yaw, then two plates on prismatic joints.

    Link 3 (yaw) has its origin at the plate-tip point; each plate's inner face sits at the
    plate joint's coordinate along the opening axis (+x for the left plate, -x for the right),
    so the aperture is q_left + q_right. The plates are driven as joints (motors with force
    limits), never teleported, so they push and grasp through contacts.
    """
    t, wd, hh = geo.plate_thickness_mm, geo.plate_width_mm, geo.plate_height_mm
    plate_half = [st.u(t / 2), st.u(wd / 2), st.u(hh / 2)]
    plate_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=plate_half,
                                        physicsClientId=client)
    plate_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=plate_half,
                                     rgbaColor=[0.2, 0.3, 0.8, 1], physicsClientId=client)
    palm_half = [st.u(geo.max_aperture_mm / 2 + t + 6), st.u(wd / 2 + 4), st.u(6)]
    palm_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=palm_half,
                                       collisionFramePosition=[0, 0, st.u(hh + 6)],
                                       physicsClientId=client)
    palm_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=palm_half,
                                    visualFramePosition=[0, 0, st.u(hh + 6)],
                                    rgbaColor=[0.3, 0.3, 0.3, 1], physicsClientId=client)
    # Plate shapes are offset by t/2 so the joint coordinate is the inner-face position.
    left_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=plate_half,
                                       collisionFramePosition=[st.u(t / 2), 0, st.u(hh / 2)],
                                       physicsClientId=client)
    right_col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=plate_half,
                                        collisionFramePosition=[st.u(-t / 2), 0, st.u(hh / 2)],
                                        physicsClientId=client)
    left_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=plate_half,
                                    visualFramePosition=[st.u(t / 2), 0, st.u(hh / 2)],
                                    rgbaColor=[0.2, 0.3, 0.8, 1], physicsClientId=client)
    right_vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=plate_half,
                                     visualFramePosition=[st.u(-t / 2), 0, st.u(hh / 2)],
                                     rgbaColor=[0.2, 0.3, 0.8, 1], physicsClientId=client)
    del plate_col, plate_vis
    carriage = st.m(500.0)
    masses = [carriage, carriage, carriage, st.m(geo.palm_mass_g), st.m(geo.plate_mass_g),
              st.m(geo.plate_mass_g)]
    body = pb.createMultiBody(
        baseMass=0, basePosition=[0, 0, 0],
        linkMasses=masses,
        linkCollisionShapeIndices=[-1, -1, -1, palm_col, left_col, right_col],
        linkVisualShapeIndices=[-1, -1, -1, palm_vis, left_vis, right_vis],
        linkPositions=[[0, 0, 0]] * 6,
        linkOrientations=[[0, 0, 0, 1]] * 6,
        linkInertialFramePositions=[[0, 0, 0]] * 6,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * 6,
        linkParentIndices=[0, 1, 2, 3, 4, 4],
        linkJointTypes=[pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC,
                        pb.JOINT_REVOLUTE, pb.JOINT_PRISMATIC, pb.JOINT_PRISMATIC],
        linkJointAxis=[[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0, 1], [1, 0, 0], [-1, 0, 0]],
        useMaximalCoordinates=False, physicsClientId=client)
    # Bullet clamps a multibody's joint velocities to 100 world units/s *before* the contact
    # solve, so a 1 g plate pinching material could pass at most m * 100 / dt of force: 1 N
    # at 1 ms, 0.24 N at 1/240 s, whatever the servo commanded (measured, sim/README.md
    # "Grip force"). The cap must exceed F dt / m at the largest step (16 N -> 66 m/s).
    v_cap = st.u(1e6)
    for j in range(6):
        pb.changeDynamics(body, j, linearDamping=0.0, angularDamping=0.0, jointDamping=0.0,
                          lateralFriction=0.78, maxJointVelocity=v_cap, physicsClientId=client)
    if st.plate_contact_n_per_mm > 0:
        k, c = contact_spring(st, st.plate_contact_n_per_mm, PLATE_DAMPING_MASS_G, 1.0)
        for j in (J_LEFT, J_RIGHT):
            pb.changeDynamics(body, j, contactStiffness=k, contactDamping=c, physicsClientId=client)
    pb.changeDynamics(body, -1, activationState=pb.ACTIVATION_STATE_DISABLE_SLEEPING,
                      physicsClientId=client)
    return body
