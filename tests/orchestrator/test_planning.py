"""FP and the vision planner measure the insertion depth from the same pile top."""

import numpy as np
import pytest
from snp_host.config import load_config
from snp_host.interfaces import DepthFrame, Intrinsics
from snp_host.orchestrator.planning import fixed_point_plan, planner_plan
from snp_host.orchestrator.records import Method


def _frame_with_a_spike() -> DepthFrame:
    # 0.5 mm/px at 600 mm: a 6 mm high band of material, 30 x 60 mm, across the container's
    # centre, and one pixel 13 mm high (a staple on end, or depth speckle) beside it.
    k = Intrinsics(1200.0, 1200.0, 160.0, 120.0, 320, 240)
    h = np.zeros((240, 320))
    h[60:180, 130:190] = 6.0
    h[120, 100] = 13.0
    return DepthFrame((600.0 - h).astype(np.uint16), k, 600.0)


def test_fp_and_the_planner_plan_the_tips_from_the_same_pile_top():
    cfg = load_config(None, overrides={"materials.staples.insertion_mm": 4.0})
    frame = _frame_with_a_spike()
    fp = fixed_point_plan(frame, cfg, "container", "staples")
    snp = planner_plan(frame, cfg, Method.SNP, 40.0, "container", "staples")
    assert fp.top_z_mm == pytest.approx(6.0) and snp.top_z_mm == pytest.approx(6.0)
    assert fp.tip_z_mm == pytest.approx(2.0) and snp.tip_z_mm == pytest.approx(2.0)
