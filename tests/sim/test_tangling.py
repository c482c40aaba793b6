"""Tangling comes from geometry: straight bars are not dragged out, staples with legs are.

Slow (accurate physics, 2 x 18 piles, 16.5 min on one core):
`pytest -m slow tests/sim/test_tangling.py`. 18 piles, not 6: with the guarded descent
(session 11) a legged pick drags in about a third of the piles, so 6 are too few to show it
(seeds 100-105 drag one staple in all; the unguarded descent, which drove the plates through
the staples to the floor, lifted 44 there and dragged 9; sim/README.md, "Crushed under the
plate tips").
"""

import numpy as np
import pytest
from snp_host.orchestrator.experiments.stats import mann_whitney
from snp_sim.direct import DirectPick, direct_pick

SEEDS = range(100, 118)


def _dragged(leg_mm: float) -> list[int]:
    pick = DirectPick(aperture_mm=40.0, close_speed_mm_s=40.0)
    return [direct_pick("staples", seed, pick, protrusion_mm=leg_mm)[0].items_dragged
            for seed in SEEDS]


@pytest.fixture(scope="module")
def dragged() -> dict[str, list[int]]:
    return {"bars": _dragged(0.0), "legged": _dragged(10.0)}


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_straight_bars_are_almost_never_dragged_out(dragged):
    assert sum(dragged["bars"]) <= 1, dragged["bars"]


@pytest.mark.slow
@pytest.mark.timeout(3600)
def test_staples_with_10_mm_legs_drag_neighbours_out(dragged):
    legged = dragged["legged"]
    assert sum(legged) >= 2 and sum(d > 0 for d in legged) >= 3, legged
    # and more often than bars do, on the same piles' seeds
    assert mann_whitney(np.array(legged), np.array(dragged["bars"])).p < 0.05, dragged
