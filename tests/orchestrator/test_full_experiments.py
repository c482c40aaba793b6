"""Full experiment runs on the simulated station (`pytest -m slow tests/orchestrator`).

They check the directions the issue asks the simulated physics to show, with the tests
the tables report. They can fail: that is a finding about the physics, not a flaky test.
"""

import pytest
from snp_host.config import load_config
from snp_host.orchestrator.experiments.runner import run_experiment

# Whole experiments take 10-40 min on two cores: beyond the suite's 300 s per-test timeout.
pytestmark = [pytest.mark.slow, pytest.mark.timeout(7200)]

SIM_CFG = {"vibrator.duration_s": 0.5, "scale.window_s": 0.25, "scale.settle_std_g": 0.2}


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    return tmp_path_factory.mktemp("full")


def _run(name, out, **kw):
    return run_experiment(name, out / "trials.db", out / name, config=load_config(overrides=SIM_CFG),
                          jobs=2, seed=1, **kw)


def test_h1_protrusions_raise_picked_mass_variance(out):
    res = _run("h1", out, trials=20)
    ratios = [c["var_ratio"] for c in res.summary["cells"].values()]
    assert sum(r > 1.0 for r in ratios) >= 3


def test_h2_snp_sd_below_fp_for_most_lengths(out):
    res = _run("h2", out, trials=30)
    cells = res.summary["cells"].values()
    assert sum(c["snp_sd"] < c["fp_sd"] for c in cells) >= 3


def test_h3_snp_pe_below_gi(out):
    res = _run("h3", out, trials=10, protocol_kwargs={"train_trials": 10})
    rows = [v for k, v in res.summary.items() if k != "throughput" and v.get("gi") is not None]
    assert sum(v["snp"] < v["gi"] for v in rows) > len(rows) / 2


def test_closed_loop_pe_well_under_open_loop_snp(out):
    res = _run("closed-loop", out, trials=15, protocol_kwargs={"material": "herbs-plastic", "train_trials": 8})
    rows = [v for k, v in res.summary.items() if k != "throughput"]
    assert all(v["closed_loop"] < 0.7 * v["snp"] for v in rows)
