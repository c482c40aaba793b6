from collections.abc import Iterator
from contextlib import contextmanager

import pybullet as pb
import pytest
from snp_sim.bodies import create_ground
from snp_sim.settings import FAST, SimSettings
from snp_sim.station import SimStation


@contextmanager
def floor_world(st: SimSettings) -> Iterator[int]:
    """A bare world at `st`'s step and iterations with the ground's top at z = 0."""
    c = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -st.gravity, physicsClientId=c)
        pb.setPhysicsEngineParameter(fixedTimeStep=st.dt_s, numSolverIterations=st.solver_iterations,
                                     physicsClientId=c)
        create_ground(c, st, 0.0)
        yield c
    finally:
        pb.disconnect(c)


@pytest.fixture(scope="module")
def staples10():
    s = SimStation("staples", seed=1, protrusion_mm=10.0, settings=FAST)
    yield s
    s.close()
