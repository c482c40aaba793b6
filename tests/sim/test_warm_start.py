"""SimSettings.warm_starting_factor: 0.1 is pybullet's own setting, and the factor reaches the solver."""

from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from snp_sim.bodies import create_ground, create_item, item_shapes
from snp_sim.materials import make_item, material
from snp_sim.settings import ACCURATE, WARM30, pile_settings


def _heap_after(warm: float | None, steps: int = 300) -> np.ndarray:
    """Positions of six staples dropped onto each other; `warm` None leaves pybullet's default."""
    st = ACCURATE
    c = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -st.gravity, physicsClientId=c)
        extra = {} if warm is None else {"warmStartingFactor": warm}
        pb.setPhysicsEngineParameter(fixedTimeStep=st.dt_s, numSolverIterations=st.solver_iterations,
                                     physicsClientId=c, **extra)
        create_ground(c, st, 0.0)
        spec = material("staples", 10.0)
        rng = np.random.default_rng(3)
        bodies = []
        for k in range(6):
            item = make_item(spec, rng)
            q = pb.getQuaternionFromEuler([0.0, 0.0, 0.7 * k])
            bodies.append(create_item(c, item_shapes(c, item, st, (1, 1, 1, 1)), item, spec, st,
                                      np.array([0.5 * k, 0.0, 2.0 + 2.5 * k]), np.array(q)))
        for _ in range(steps):
            pb.stepSimulation(physicsClientId=c)
        return np.array([pb.getBasePositionAndOrientation(b, physicsClientId=c)[0] for b in bodies])
    finally:
        pb.disconnect(c)


def test_the_default_factor_is_pybullets_own():
    # Every figure before session 9 ran without setting it; the explicit default must not move them.
    assert ACCURATE.warm_starting_factor == 0.1
    np.testing.assert_array_equal(_heap_after(None), _heap_after(0.1))


def test_pybullet_takes_the_factor():
    assert np.abs(_heap_after(0.85) - _heap_after(0.1)).max() > 0.0


def test_keys_change_only_away_from_the_default_and_piles_do_not():
    assert "-w" not in ACCURATE.key()
    assert WARM30.key() != replace(WARM30, warm_starting_factor=0.1).key()
    assert pile_settings(WARM30).key() == pile_settings(ACCURATE).key()


@pytest.mark.parametrize("bad", [-0.1, 1.5])
def test_out_of_range_factor_is_rejected(bad: float):
    with pytest.raises(ValueError, match="warm_starting_factor"):
        replace(ACCURATE, warm_starting_factor=bad)
