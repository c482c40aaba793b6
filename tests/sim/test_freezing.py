"""Freezing the resting pile: what may and may not thaw it."""

import pybullet as pb
import pytest
from snp_sim.materials import material
from snp_sim.scale import SimScale
from snp_sim.settings import FAST
from snp_sim.station import SimStation


@pytest.fixture()
def pile_with_a_staple_beside_it():
    """A small frozen staple pile, with one staple at rest on the floor beside the container,
    inside the 20 mm margin where moving items thaw the pile."""
    s = SimStation(material("staples", pile_mass_g=3.0), seed=4, settings=FAST)
    s.advance(0.5)
    assert s.frozen_items() == set(range(len(s.bodies)))
    s.thaw()
    st = s.settings
    b = s.bodies[0]
    _, q = pb.getBasePositionAndOrientation(b, physicsClientId=s.client)
    x_mm = s.layout.container_mm[0] / 2 + 10.0 + 10.0   # outside the wall, 10 mm beyond the rect
    pb.resetBasePositionAndOrientation(b, [st.u(x_mm), 0.0, st.u(-10.5 + 2.0)], q,
                                       physicsClientId=s.client)
    s.advance(1.0)
    yield s
    s.close()


def test_an_item_at_rest_beside_the_pile_does_not_keep_it_thawed(pile_with_a_staple_beside_it):
    # Until session 13 it did: a rocket leaf on the floor by the area kept the heap awake for
    # the rest of the trial (whole-heap solver cost, and a tray scale that never settled).
    s = pile_with_a_staple_beside_it
    assert s.frozen_items() == set(range(1, len(s.bodies)))
    thaws = s.timing.thaws
    s.advance(0.5)
    assert s.timing.thaws == thaws


def test_the_same_item_moving_towards_the_pile_thaws_it(pile_with_a_staple_beside_it):
    s = pile_with_a_staple_beside_it
    pb.resetBaseVelocity(s.bodies[0], [s.settings.u(-100.0), 0.0, s.settings.u(50.0)], [0, 0, 0],
                         physicsClientId=s.client)
    s.step(2)
    assert s.frozen_items() == set()


def test_the_scales_read_the_pile_through_a_thaw():
    # Until session 15 a thaw at the end of a step left the platform with no contacts (they
    # come back with the next step) and nothing counted as frozen: the pile scale read 0 g
    # for that sample, which kept a flapping rocket heap "not settled" (std ~6 g a window).
    s = SimStation(material("staples", pile_mass_g=3.0), seed=4, settings=FAST)
    try:
        pile_g = float(s.item_mass_g.sum())
        s.advance(0.5)
        assert s.frozen_items() == set(range(len(s.bodies)))
        s.thaw()
        assert s.container_load_g() == pytest.approx(pile_g, rel=1e-9)  # until the next step
        s.freeze_resting = False
        # The next few steps bounce (0.7-1.3x the weight as contacts re-form); a sample is the
        # mean over its 12.5 ms conversion, as an HX711's.
        w = SimScale(s, "container", noise_g=0.0)._window(0.05)
        assert w == pytest.approx([pile_g] * 4, rel=0.02)
    finally:
        s.close()
