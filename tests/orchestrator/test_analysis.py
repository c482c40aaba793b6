"""Report notes computed from stored trials."""

import dataclasses

import numpy as np
import pytest
from bench import bench_devices
from snp_host.orchestrator import PickCycle, PickRequest
from snp_host.orchestrator.experiments.analysis import (
    analyse_h2,
    clearing_lifts,
    held_before_drop_g,
    held_vs_tray,
)
from snp_host.orchestrator.records import Action


def _with(cfg, actions, picked_g):
    devices, _ = bench_devices()
    rec = PickCycle(devices, cfg).run(PickRequest(material="staples", aperture_mm=40.0))
    return dataclasses.replace(rec, actions=tuple(actions), picked_g=picked_g)


def test_held_mass_sums_each_picks_last_weighing_before_its_drop(cfg):
    # pick 2.0 g, return to 1.4 g, drop; top-up pick 0.3 g, drop: 1.7 g went towards the tray
    acts = [Action("pick", 40.0, 2.0), Action("return", 44.0, 1.4), Action("pick", 20.0, 0.3)]
    assert held_before_drop_g(_with(cfg, acts, 1.7)) == pytest.approx(1.7)
    assert held_before_drop_g(_with(cfg, [Action("pick", 40.0, None)], 1.0)) is None


def test_items_lost_on_the_way_to_the_tray_are_counted(cfg):
    recs = [_with(cfg, [Action("pick", 40.0, 1.0)], 1.0),
            _with(cfg, [Action("pick", 40.0, 1.5)], 0.9),   # 0.6 g fell off during the transfer
            _with(cfg, [Action("pick", 40.0, None)], 0.2)]  # no container scale: not counted
    note = held_vs_tray(recs)
    assert "1 of 2 trials lost more than 0.3 g" in note and "0 gained more" in note
    assert held_vs_tray(recs[2:]) == ""


def test_held_weighings_lifted_clear_are_counted(cfg):
    recs = [_with(cfg, [Action("pick", 40.0, 1.0)], 1.0) for _ in range(3)]
    recs[0] = dataclasses.replace(recs[0], extra={**recs[0].extra, "held_lifts": 2})
    assert clearing_lifts(recs) == "held weighing lifted clear of the pile in 1 of 3 trials (2 lifts; 1 of those trials ended ok)"
    assert clearing_lifts(recs[1:]) == ""


def test_h2_reports_spread_relative_to_size_beside_the_s_d(cfg, tmp_path):
    # SnP lifts twice FP's mass with the same CV (0.4): its s.d. is the larger (the paper's
    # test goes against it), while relative to size the two are alike.
    rng = np.random.default_rng(3)
    base = _with(cfg, [Action("pick", 40.0, 1.0)], 1.0)
    recs = [dataclasses.replace(base, method=m, tags={"l": lv}, picked_g=float(mean * (1 + 0.4 * z)))
            for lv in (6.0, 10.0) for m, mean in (("fp", 1.5), ("snp", 3.0))
            for z in rng.standard_normal(40).clip(-2.4, 2.4)]
    an = analyse_h2(recs, tmp_path)
    assert an.summary["pooled_bf_p"] < 0.01
    assert an.summary["pooled_rel_bf_p"] > 0.05
    cell = an.summary["cells"][6.0]
    assert cell["snp_sd"] > cell["fp_sd"] and cell["snp_cv"] == pytest.approx(cell["fp_cv"], abs=0.15)
    assert "SnP CV (s.d. / mean) below FP's at" in an.tables[0].markdown()
