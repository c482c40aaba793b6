"""Stems must not roll away: until session 10 a plastic stem, once rolling, rolled for ever.

A straight capsule rolled on at constant speed: friction anchors (set on all herbs in session
4 against a rocket heap's creep) switch Bullet's rolling friction off, and without them it
still fails on a three-point floor contact. Stems crossed the picking area and the 1.6 m
table and fell: plain-herb heaps lost 2-14 of their ~42 stems before a pick, and more at
every pick. Plastic stems are now bowed (materials.PLASTIC_STEM_KINK_DEG) and unanchored.
"""

from dataclasses import replace

import numpy as np
import pybullet as pb
import pytest
from snp_sim.bodies import create_item, item_shapes, quat_turning
from snp_sim.materials import PLASTIC_STEM_KINK_DEG, ItemShape, make_item, material, principal_item
from snp_sim.settings import ACCURATE
from snp_sim.station import SimStation

from .conftest import floor_world


def _straight(spec) -> ItemShape:
    return principal_item([(np.zeros(3), np.array([0.0, 0.0, 85.0]), spec.wire_mm / 2)],
                          spec.density_g_cm3)


def _rolled_mm(anchor: bool, straight: bool, speed_mm_s: float = 200.0,
               t_s: float = 0.6) -> tuple[float, float]:
    """A plain stem on the floor given a rolling start: (distance travelled, final speed)."""
    st = ACCURATE
    spec = replace(material("herbs-plain"), friction_anchor=anchor)
    item = _straight(spec) if straight else make_item(spec, np.random.default_rng(0))
    with floor_world(st) as c:
        r = item.segments[0].radius_mm
        # Lay the stem's chord along world x, so that rolling moves it along y.
        axis = np.array(item.segments[item.stem_segments - 1].b_mm) - np.array(item.segments[0].a_mm)
        q = np.array(quat_turning(axis / np.linalg.norm(axis), np.array([1.0, 0.0, 0.0])))
        body = create_item(c, item_shapes(c, item, st, (1, 1, 1, 1)), item, spec, st,
                           np.array([0.0, 0.0, r + 0.1]), q)
        for _ in range(300):
            pb.stepSimulation(physicsClientId=c)
        y0 = pb.getBasePositionAndOrientation(body, physicsClientId=c)[0][1]
        pb.resetBaseVelocity(body, [0, st.u(speed_mm_s), 0], [-speed_mm_s / r, 0, 0], physicsClientId=c)
        for _ in range(int(t_s / st.dt_s)):
            pb.stepSimulation(physicsClientId=c)
        y1 = pb.getBasePositionAndOrientation(body, physicsClientId=c)[0][1]
        v = pb.getBaseVelocity(body, physicsClientId=c)[0]
        return (y1 - y0) / st.u(1.0), float(np.linalg.norm(v)) / st.u(1.0)


@pytest.mark.parametrize("anchor", [False, True])
def test_a_straight_stem_set_rolling_rolls_on_in_bullet(anchor):
    # Why the stems are bowed: rolling friction (0.5 mm here) does not stop a capsule.
    rolled_mm, v = _rolled_mm(anchor, straight=True)
    assert v > 100.0 and rolled_mm > 80.0


@pytest.mark.parametrize("anchor", [False, True])
def test_a_bowed_plastic_stem_set_rolling_rocks_to_rest(anchor):
    rolled_mm, v = _rolled_mm(anchor, straight=False)
    assert v < 5.0 and abs(rolled_mm) < 20.0


def test_plastic_stems_are_bowed_by_the_kink():
    item = make_item(material("herbs-plain"), np.random.default_rng(0))
    assert item.stem_segments == 2 and len(item.segments) == 2
    a, b = (np.subtract(g.b_mm, g.a_mm) for g in item.segments)
    kink = np.degrees(np.arccos(a @ b / np.linalg.norm(a) / np.linalg.norm(b)))
    assert kink == pytest.approx(PLASTIC_STEM_KINK_DEG, abs=1e-6)
    assert make_item(material("rocket"), np.random.default_rng(0)).stem_segments == 1


def test_plastic_stems_have_no_friction_anchors_and_leaves_keep_them():
    assert not material("herbs-plain").friction_anchor
    assert not material("herbs-plastic").friction_anchor
    assert material("rocket").friction_anchor and material("parsley").friction_anchor
    assert material("herbs-plain").key() != replace(material("herbs-plain"), friction_anchor=True).key()


@pytest.mark.parametrize("seed", [1475186618, 55563602])
def test_plain_herb_heaps_keep_their_stems_on_the_area(seed):
    # These two heaps lost 5 and 2 stems before the fix (seeds of H1's first trials).
    with SimStation(material("herbs-plain"), seed=seed) as s:
        assert s.diagnostics().items_lost == 0
        s.advance(1.0)
        assert s.diagnostics().items_lost == 0
        assert s.container_load_g() == pytest.approx(float(s.item_mass_g.sum()), abs=0.3)
