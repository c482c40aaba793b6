"""A plate tip landing on a light item: the solver lets an unguarded arm pass through it; the
guarded descent stops on it (sim/README.md, "Crushed under the plate tips")."""

import numpy as np
import pybullet as pb
import pytest
from snp_host.interfaces import Pose
from snp_sim.arm import SimArm
from snp_sim.gripper import SimGripper
from snp_sim.materials import material
from snp_sim.settings import ACCURATE
from snp_sim.station import SimStation

GROUND_Z_MM = -10.5          # the ground's top beside the container (SimStation)
STEM_R_MM, STEM_L_MM = 1.5, 60.0
APERTURE_MM = 30.0
Y_MM = 120.0                 # beside the container, on bare ground


@pytest.fixture(scope="module")
def station():
    s = SimStation(material("staples", pile_mass_g=0.4), seed=2, settings=ACCURATE)
    yield s
    s.close()


def _stem_under_left_plate(s: SimStation, mass_g: float) -> int:
    """A stem lying on the ground along y, under the left plate's tip (yaw 0: plates at +-x)."""
    st = s.settings
    col = pb.createCollisionShape(pb.GEOM_CAPSULE, radius=st.u(STEM_R_MM), height=st.u(STEM_L_MM),
                                  physicsClientId=s.client)
    x = APERTURE_MM / 2 + 1.5
    b = pb.createMultiBody(st.m(mass_g), col, -1, [st.u(x), st.u(Y_MM), st.u(GROUND_Z_MM + STEM_R_MM)],
                           pb.getQuaternionFromEuler([np.pi / 2, 0, 0]), physicsClientId=s.client)
    pb.changeDynamics(b, -1, lateralFriction=0.6, physicsClientId=s.client)
    return b


def _deepest_mm(s: SimStation, body: int) -> float:
    """The stem's deepest penetration into anything (the plate, or the ground it is pushed into)."""
    cps = pb.getContactPoints(bodyA=body, physicsClientId=s.client)
    return -min((cp[8] for cp in cps), default=0.0) / s.settings.u(1.0)


def _descend(s: SimStation, mass_g: float, stop_force_n: float | None) -> tuple[float, float]:
    """(plate-tip height reached, the stem's deepest penetration), both mm."""
    arm, g = SimArm(s), SimGripper(s)
    arm.move_to(Pose(0.0, Y_MM, 20.0, 0.0), 250.0)
    g.move_to(APERTURE_MM, 100.0)
    stem = _stem_under_left_plate(s, mass_g)
    try:
        s.advance(0.05)
        reached = arm.move_to(Pose(0.0, Y_MM, GROUND_Z_MM + 0.3, 0.0), 100.0, stop_force_n)
        s.advance(0.2)
        return reached.z_mm, _deepest_mm(s, stem)
    finally:
        pb.removeBody(stem, physicsClientId=s.client)
        arm.move_to(Pose(0.0, Y_MM, 20.0, 0.0), 250.0)


def test_an_unguarded_arm_crushes_a_light_stem(station):
    # The solver's limit, not physics: a 0.7 g stem between an 800 g carriage and the ground
    # passes only a few newtons per 120 iterations, so the plate goes down through it.
    z, pen = _descend(station, 0.7, None)
    assert pen > 1.0 and z < GROUND_Z_MM + 1.5


def test_a_guarded_descent_rests_on_the_stem(station):
    z, pen = _descend(station, 0.7, 10.0)
    # on the stem (its top at 3 mm, the target 0.3 mm), not through it
    assert GROUND_Z_MM + 2 * STEM_R_MM - 1.0 < z < GROUND_Z_MM + 2 * STEM_R_MM + 0.5
    assert pen < 0.75   # measured 0.56 mm at 10 N (the solver yields a little); unguarded 2.5


def test_a_guarded_descent_with_nothing_below_reaches_its_pose(station):
    arm = SimArm(station)
    arm.move_to(Pose(0.0, Y_MM, 20.0, 0.0), 250.0)
    reached = arm.move_to(Pose(0.0, Y_MM, GROUND_Z_MM + 0.3, 0.0), 100.0, 10.0)
    assert reached.z_mm == pytest.approx(GROUND_Z_MM + 0.3, abs=1.0)
    arm.move_to(Pose(0.0, Y_MM, 20.0, 0.0), 250.0)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_a_guard_force_must_be_positive(station, bad: float) -> None:
    arm = SimArm(station)
    before = arm.pose()
    with pytest.raises(ValueError, match="stop_force_n"):
        arm.move_to(Pose(0.0, Y_MM, 10.0, 0.0), 100.0, bad)
    assert arm.pose() == before
