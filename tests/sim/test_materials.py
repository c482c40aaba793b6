import math

import numpy as np
import pytest
from snp_sim.materials import STEEL_G_CM3, make_item, material, pile_items


@pytest.mark.parametrize("leg_mm", [0.0, 6.0, 10.0, 12.0])
def test_staple_mass_is_wire_length_times_section_times_steel(leg_mm):
    spec = material("staples", protrusion_mm=leg_mm)
    item = make_item(spec, np.random.default_rng(0))
    wire_mm = 12.0 + 2 * leg_mm
    expected_g = math.pi * 0.75 ** 2 * wire_mm * STEEL_G_CM3 * 1e-3
    assert item.mass_g == pytest.approx(expected_g, rel=1e-9)
    assert len(item.segments) == (1 if leg_mm == 0 else 3)
    # Segments are in the principal frame: the centre of mass is at the origin.
    com = sum(np.add(s.a_mm, s.b_mm) / 2 * s.length_mm for s in item.segments)
    assert np.allclose(com, 0.0, atol=1e-9)


def test_staple_crown_and_legs_have_the_given_lengths():
    item = make_item(material("staples", protrusion_mm=8.0), np.random.default_rng(0))
    lengths = sorted(round(s.length_mm, 9) for s in item.segments)
    assert lengths == [8.0, 8.0, 12.0]


@pytest.mark.parametrize("name", ["staples", "herbs-plastic", "herbs-plain", "rocket", "parsley"])
def test_pile_reaches_its_mass_within_one_item(name):
    spec = material(name)
    items = pile_items(spec, seed=3)
    total = sum(i.mass_g for i in items)
    biggest = max(i.mass_g for i in items)
    assert abs(total - spec.pile_mass_g) <= biggest


def test_herbs_with_protrusions_have_branches_and_plain_ones_do_not():
    rng = np.random.default_rng(1)
    branched = make_item(material("herbs-plastic"), rng)
    assert len(branched.segments) >= branched.stem_segments + 4
    plain = make_item(material("herbs-plain"), rng)
    assert len(plain.segments) == plain.stem_segments == 2     # a bowed stem, nothing else


def test_bad_material_is_rejected():
    with pytest.raises(ValueError, match="unknown material"):
        material("gravel")
    with pytest.raises(ValueError, match="protrusion_mm"):
        material("staples", protrusion_mm=-1)
