"""Flexible herb stems (snp_sim.stems): elastic hinges of the set EI, stable, frozen and thawed."""

import math
from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from snp_host.config import load_config
from snp_sim.bodies import create_ground
from snp_sim.devices import sim_station
from snp_sim.materials import make_item, material
from snp_sim.settings import ACCURATE, FLEX, SimSettings, pile_settings
from snp_sim.stems import (
    apply_springs,
    centre_of_mass_mm,
    create_flexible_herb,
    freeze,
    rotation_vector,
    thaw,
)


@pytest.fixture
def world():
    c = pb.connect(pb.DIRECT)
    pb.setGravity(0, 0, -FLEX.gravity, physicsClientId=c)
    pb.setPhysicsEngineParameter(fixedTimeStep=FLEX.dt_s, numSolverIterations=FLEX.solver_iterations,
                                 physicsClientId=c)
    yield c
    pb.disconnect(c)


def _herb(c: int, seed: int, z_mm: float, yaw: float = 0.0, st: SimSettings = FLEX, name: str = "herbs-plain"):
    spec = material(name)
    item = make_item(spec, np.random.default_rng(seed))
    quat = np.array(pb.getQuaternionFromEuler([0.0, 0.0, yaw]))
    return item, create_flexible_herb(c, item, spec, st, np.array([0.0, 0.0, z_mm]), quat, (0, 1, 0, 1))


def _run(c: int, herbs: list, steps: int) -> None:
    for _ in range(steps):
        apply_springs(c, herbs)
        pb.stepSimulation(physicsClientId=c)


def test_a_flexible_herb_has_the_rigid_herbs_mass_and_centre(world):
    item, h = _herb(world, 1, 100.0)
    assert float(h.link_mass.sum()) == pytest.approx(item.mass_g, rel=1e-9)
    np.testing.assert_allclose(centre_of_mass_mm(world, h, FLEX), [0.0, 0.0, 100.0], atol=1e-6)


def test_a_clamped_stem_sags_by_its_moment_over_ei_per_length(world):
    item, h = _herb(world, 1, 100.0)     # a plain stem, lying along its principal x axis
    pb.changeDynamics(h.body, -1, mass=0.0, physicsClientId=world)   # clamp the first piece
    _run(world, [h], 3000)
    bend = float(np.linalg.norm(rotation_vector(pb.getJointStateMultiDof(h.body, 0, physicsClientId=world)[0])))
    child = pb.getLinkState(h.body, 0, physicsClientId=world)
    lever_m = FLEX.mm(math.dist(child[0][:2], child[4][:2])) / 1000
    weight_n = h.link_mass[1] / FLEX.mass_per_g / 1000 * 9.80665
    k_n_m = FLEX.herb_flexural_rigidity_n_m2 / (item.stem_length_mm / 2 / 1000)
    assert bend == pytest.approx(weight_n * lever_m / k_n_m, rel=0.02)


def test_dropped_herbs_come_to_rest_nearly_straight(world):
    create_ground(world, FLEX, 0.0)
    herbs = [_herb(world, k, 20.0 + 25.0 * k, yaw=0.6 * k, name="herbs-plastic")[1] for k in range(4)]
    _run(world, herbs, 2500)
    for h in herbs:
        v = pb.getBaseVelocity(h.body, physicsClientId=world)[0]
        assert FLEX.mm(float(np.linalg.norm(v))) < 1.0
        q = pb.getJointStateMultiDof(h.body, 0, physicsClientId=world)[0]
        assert math.degrees(float(np.linalg.norm(rotation_vector(q)))) < 10.0
        assert 0.0 < centre_of_mass_mm(world, h, FLEX)[2] < 100.0


def test_a_frozen_herb_hangs_where_it_was_and_thaws_into_a_fall(world):
    _, h = _herb(world, 2, 50.0, name="herbs-plastic")
    freeze(world, h)
    _run(world, [h], 300)
    np.testing.assert_allclose(centre_of_mass_mm(world, h, FLEX), [0.0, 0.0, 50.0], atol=1e-3)
    thaw(world, h)
    _run(world, [h], 100)     # 0.1 s of free fall: 49 mm
    assert centre_of_mass_mm(world, h, FLEX)[2] == pytest.approx(50.0 - 0.5 * 9806.65 * 0.1 ** 2, abs=2.0)


def test_a_stem_too_stiff_for_the_step_is_refused(world):
    stiff = replace(FLEX, herb_flexural_rigidity_n_m2=4e-3)     # E = 1 GPa
    with pytest.raises(ValueError, match="w dt"):
        _herb(world, 1, 50.0, st=stiff)


def test_piles_are_generated_with_rigid_stems():
    assert pile_settings(FLEX).herb_stem_pieces == 1
    assert pile_settings(FLEX).key() == pile_settings(ACCURATE).key()
    assert FLEX.key() != ACCURATE.key()
    with pytest.raises(ValueError, match="herb_stem_pieces"):
        replace(ACCURATE, herb_stem_pieces=0)


def test_the_station_config_turns_flexible_stems_on_and_the_heap_rests():
    cfg = load_config(None, overrides={"materials.herbs-plastic.sim_stem_pieces": 2})
    st = sim_station("herbs-plastic", None, 300, cfg)
    try:
        assert st.settings.herb_stem_pieces == 2 and len(st.flex) == len(st.items)
        st.freeze_resting = False
        st.thaw()
        # The heap was generated rigid: draped stems first sag into their bend, then rest. One
        # herb of seed 300's heap sags by 3.2 mm in 0.2 s on the machines of sessions 10-12 and
        # by 5.3 mm on session 13's (Bullet's last bits differ between CPUs, and a heap is
        # chaotic): the bound is "sags, does not fall", which would be 100+ mm in 0.2 s.
        before = st.item_positions_mm().copy()
        st.step(200)
        sag = np.linalg.norm(st.item_positions_mm() - before, axis=1)
        assert np.median(sag) < 0.2 and sag.max() < 10.0
        before = st.item_positions_mm().copy()
        st.step(200)
        moved = np.linalg.norm(st.item_positions_mm() - before, axis=1)
        assert np.median(moved) < 0.2 and moved.max() < 2.0
    finally:
        st.close()
