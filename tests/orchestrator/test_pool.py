"""Pooling replications: one report over the trials of several stores, read only."""

import csv
import re

import pytest
from snp_host.orchestrator.experiments.pool import pool_experiments
from snp_host.orchestrator.experiments.runner import run_experiment
from snp_host.store import TrialStore

BENCH = "bench:make_bench_station"


def _run(tmp_path, cfg, name, seed, **kw):
    d = tmp_path / f"{name}-{seed}"
    return run_experiment(name, d / "trials.db", d, trials=2, seed=seed, config=cfg, factory=BENCH, **kw)


def _pooled_n(text):
    m = re.search(r"pooled over targets, .* n = (\d+)/(\d+)", text)
    assert m, text
    return int(m[1]), int(m[2])


def test_two_closed_loop_runs_pool_into_one_report(tmp_path, cfg):
    a, b = _run(tmp_path, cfg, "closed-loop", 1), _run(tmp_path, cfg, "closed-loop", 2)
    stores = [str(r.out_dir / "trials.db") for r in (a, b)]
    before = [TrialStore(s).count() for s in stores]
    md, sources = pool_experiments("closed-loop", stores, tmp_path / "pooled")
    text = md.read_text()
    assert [s.experiment_id for s in sources] == [a.experiment_id, b.experiment_id]
    assert sum(s.n_trials for s in sources) == a.n_trials + b.n_trials
    assert "pooled over 2 runs" in text and "not independent" not in text
    # the pooled test counts every portion of both runs
    na, nb = (_pooled_n(r.tables_md.read_text()) for r in (a, b))
    assert _pooled_n(text) == (na[0] + nb[0], na[1] + nb[1])
    # each run's own fits, named by its experiment
    assert f"{a.experiment_id} staples/snp" in text and f"{b.experiment_id} staples/snp" in text
    rows = list(csv.reader(open(tmp_path / "pooled" / "closed_loop_pooled.csv")))
    assert len(rows) >= 2 and all(len(r) == len(rows[0]) for r in rows)
    assert [TrialStore(s).count() for s in stores] == before  # read only


def test_runs_on_one_seed_are_flagged_as_not_independent(tmp_path, cfg):
    a = _run(tmp_path, cfg, "h2", 3, protocol_kwargs={"lengths": (8.0,)})
    b = run_experiment("h2", tmp_path / "b" / "trials.db", tmp_path / "b", trials=2, seed=3,
                       config=cfg, factory=BENCH, protocol_kwargs={"lengths": (8.0,)})
    md, _ = pool_experiments("h2", [str(r.out_dir / "trials.db") for r in (a, b)], tmp_path / "pooled")
    assert "not independent" in md.read_text()


def test_bad_sources_are_refused_with_the_reason(tmp_path, cfg):
    a = _run(tmp_path, cfg, "h2", 4, protocol_kwargs={"lengths": (8.0,)})
    db = str(a.out_dir / "trials.db")
    missing = tmp_path / "nope" / "trials.db"
    with pytest.raises(FileNotFoundError, match="no trial store"):
        pool_experiments("h2", [db, str(missing)], tmp_path / "pooled")
    assert not missing.exists()  # not created as an empty store
    with pytest.raises(ValueError, match=r"exactly one h1 experiment; h1 experiments there: none"):
        pool_experiments("h1", [db, db], tmp_path / "pooled")
    with pytest.raises(ValueError, match="given twice"):
        pool_experiments("h2", [db, f"{db}#{a.experiment_id}"], tmp_path / "pooled")
    with pytest.raises(ValueError, match="experiment h2-x"):
        pool_experiments("h2", [db, f"{db}#h2-x"], tmp_path / "pooled")
    with pytest.raises(ValueError, match="at least two"):
        pool_experiments("h2", [db], tmp_path / "pooled")
    b = _run(tmp_path, cfg, "h2", 5, protocol_kwargs={"lengths": (8.0,)})
    with pytest.raises(ValueError, match="would be overwritten"):
        pool_experiments("h2", [db, str(b.out_dir / "trials.db")], a.out_dir)
