"""Compliant staple contacts (SimSettings.staple_stiffness_n_per_mm): springs of the set stiffness."""

from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from snp_sim.bodies import create_item, item_shapes
from snp_sim.materials import make_item, material
from snp_sim.settings import ACCURATE, SOFT, SimSettings, pile_settings

from .conftest import floor_world


def _sink_under_mm(st: SimSettings, load_n: float) -> tuple[float, int]:
    """How far a staple lying flat on a static floor sinks when pressed with `load_n`."""
    with floor_world(st) as c:
        spec = material("staples", 10.0)
        item = make_item(spec, np.random.default_rng(0))
        body = create_item(c, item_shapes(c, item, st, (1, 1, 1, 1)), item, spec, st,
                           np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0, 0.0, 1.0]))
        for _ in range(500):
            pb.stepSimulation(physicsClientId=c)
        z0 = pb.getBasePositionAndOrientation(body, physicsClientId=c)[0][2]
        for _ in range(500):
            pos = pb.getBasePositionAndOrientation(body, physicsClientId=c)[0]
            pb.applyExternalForce(body, -1, [0, 0, -st.force(load_n)], pos, pb.WORLD_FRAME,
                                  physicsClientId=c)
            pb.stepSimulation(physicsClientId=c)
        z1 = pb.getBasePositionAndOrientation(body, physicsClientId=c)[0][2]
        return st.mm(z0 - z1), len(pb.getContactPoints(body, physicsClientId=c))


def test_a_compliant_staple_sinks_by_load_over_its_contact_springs():
    sink_mm, points = _sink_under_mm(SOFT, 1.0)
    assert points >= 1
    # Each contact point is one spring of the set stiffness, in parallel.
    assert sink_mm == pytest.approx(1.0 / (points * SOFT.staple_stiffness_n_per_mm), rel=0.2)


def test_a_rigid_staple_does_not_sink():
    sink_mm, _ = _sink_under_mm(ACCURATE, 1.0)
    assert abs(sink_mm) < 1e-3


def test_piles_are_generated_rigid_so_every_preset_starts_from_the_same_pile():
    assert pile_settings(SOFT).staple_stiffness_n_per_mm == 0.0
    assert pile_settings(SOFT).key() == pile_settings(ACCURATE).key()
    assert SOFT.key() != ACCURATE.key()


def test_negative_stiffness_is_rejected():
    with pytest.raises(ValueError, match="stiffness"):
        replace(ACCURATE, staple_stiffness_n_per_mm=-1.0)
