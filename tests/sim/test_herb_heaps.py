"""Herb heaps: poured into the return box, tipped out, and at rest when a trial begins."""

import math

import numpy as np
import pytest
from snp_sim.materials import material
from snp_sim.rest import resting, window_speeds
from snp_sim.station import SimStation


def test_resting_needs_95_percent_slow_and_nothing_fast():
    slow = np.full(100, 1.0)
    assert resting(slow, np.zeros(100))
    sp = slow.copy()
    sp[:6] = 8.0                       # 94 % slow
    assert not resting(sp, np.zeros(100))
    sp[:6] = 1.0
    sp[:4] = 8.0                       # 96 % slow
    assert resting(sp, np.zeros(100))
    sp[0] = 16.0                       # one item really moving
    assert not resting(sp, np.zeros(100))
    spin = np.zeros(100)
    spin[0] = 250.0
    assert not resting(slow, spin)


def test_window_speeds_from_poses():
    p0 = np.zeros((2, 3))
    p1 = np.array([[0.3, 0.4, 0.0], [0.0, 0.0, 0.0]])        # 0.5 mm in 0.1 s
    q0 = np.array([[0, 0, 0, 1.0], [0, 0, 0, 1.0]])
    a = math.radians(9.0)                                       # 9 deg in 0.1 s about z
    q1 = np.array([[0, 0, 0, 1.0], [0, 0, math.sin(a / 2), math.cos(a / 2)]])
    sp, spin = window_speeds((p0, q0), (p1, q1), 0.1)
    assert sp == pytest.approx([5.0, 0.0])
    assert spin == pytest.approx([0.0, 90.0])


def test_rocket_heap_is_low_on_the_area_and_at_rest_at_the_trial_step():
    # Before session 4 the lattice spawn held one 120 mm cell per layer: a 14 m column of
    # rocket leaves, still falling when the trial began, which never froze (210 s trials).
    with SimStation(material("rocket", pile_mass_g=30.0), seed=3) as s:
        pos = s.item_positions_mm()
        assert s.diagnostics().items_lost == 0
        assert np.all(pos[:, 2] > 0.0) and pos[:, 2].max() < 70.0   # within the box's height
        w, d = s.layout.area_mm
        assert np.all(np.abs(pos[:, 0]) < w / 2) and np.all(np.abs(pos[:, 1]) < d / 2)
        s.advance(0.5)
        assert len(s._frozen["pile"]) == len(s.bodies)
