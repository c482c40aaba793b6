"""Short versions of each experiment: outputs produced and well-formed; resume after kill -9."""

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from snp_host.orchestrator.experiments.runner import run_experiment
from snp_host.store import TrialStore

BENCH = "bench:make_bench_station"


def _check_outputs(res, n_min):
    assert res.n_trials >= n_min and res.n_ok == res.n_trials
    md = res.tables_md.read_text()
    assert md.startswith(f"# Experiment {res.name}") and "| " in md and "±" in md
    for p in res.tables_csv:
        rows = list(csv.reader(open(p)))
        assert len(rows) >= 2 and all(len(r) == len(rows[0]) for r in rows)
    for p in res.plots:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 5000


@pytest.mark.parametrize("name, kwargs, n_min", [
    ("h1", {"apertures": (20.0, 40.0)}, 4 * 3),
    ("h2", {"lengths": (6.0, 12.0)}, 4 * 3),
    ("h3", {}, 18 * 3),
    ("closed-loop", {}, 10 * 3),
])
def test_short_experiment_writes_tables_and_plots(tmp_path, cfg, name, kwargs, n_min):
    res = run_experiment(name, tmp_path / "t.db", tmp_path, trials=3, config=cfg, factory=BENCH,
                         protocol_kwargs=kwargs)
    _check_outputs(res, n_min)
    if name == "closed-loop":
        text = res.tables_md.read_text()
        assert "CLOSED_LOOP PE" in text and "closed-loop actions" in text
        # the registered test: every target's portions in one comparison
        cl = TrialStore(tmp_path / "t.db").trials(method="closed_loop", status="ok")
        snp = [r for r in TrialStore(tmp_path / "t.db").trials(method="snp", status="ok") if r.target_g]
        assert f"n = {len(cl)}/{len(snp)}" in text and "pooled over targets, CLOSED_LOOP" in text
    if name == "h3":
        assert "parsley, rocket model" in res.tables_md.read_text()
        assert "parsley, rocket model: pooled over targets, SNP" in res.tables_md.read_text()
    if name in ("h1", "h2"):
        # pooled over cells by deviations from each cell's median, not over raw masses
        assert "deviations from each cell's median" in res.tables_md.read_text()


def test_rerun_resumes_and_runs_nothing_twice(tmp_path, cfg):
    kw = dict(trials=2, config=cfg, factory=BENCH, protocol_kwargs={"lengths": (8.0,)})
    first = run_experiment("h2", tmp_path / "t.db", tmp_path, **kw)
    again = run_experiment("h2", tmp_path / "t.db", tmp_path, **kw)
    assert first.experiment_id == again.experiment_id
    assert first.n_run_now == 4 and again.n_run_now == 0 and again.n_trials == 4


def test_another_station_config_starts_a_new_experiment_and_says_so(tmp_path, cfg, caplog):
    import dataclasses

    kw = dict(trials=1, factory=BENCH, protocol_kwargs={"lengths": (8.0,)})
    first = run_experiment("h2", tmp_path / "t.db", tmp_path, config=cfg, **kw)
    other = dataclasses.replace(cfg, vibrator=dataclasses.replace(cfg.vibrator, duty=cfg.vibrator.duty / 2))
    with caplog.at_level("WARNING"):
        second = run_experiment("h2", tmp_path / "t.db", tmp_path, config=other, **kw)
    assert second.experiment_id != first.experiment_id and second.n_run_now == 2
    assert f"experiment {first.experiment_id} has this protocol and seed" in caplog.text
    caplog.clear()
    with caplog.at_level("WARNING"):  # the same config again resumes, with nothing to say
        again = run_experiment("h2", tmp_path / "t.db", tmp_path, config=other, **kw)
    assert again.experiment_id == second.experiment_id and again.n_run_now == 0
    assert "has this protocol" not in caplog.text


def test_more_trials_extend_the_stored_run_and_fewer_report_only_those(tmp_path, cfg):
    kw = dict(config=cfg, factory=BENCH, protocol_kwargs={"lengths": (8.0,)})
    first = run_experiment("h2", tmp_path / "t.db", tmp_path, trials=2, **kw)
    more = run_experiment("h2", tmp_path / "t.db", tmp_path, trials=3, **kw)
    assert more.experiment_id == first.experiment_id
    assert more.n_run_now == 2 and more.n_trials == 6      # one new repetition per cell
    old = TrialStore(tmp_path / "t.db").trials(experiment_id=first.experiment_id)
    assert len({r.trial_index for r in old}) == 6 and len({r.seed for r in old}) == 6
    fewer = run_experiment("h2", tmp_path / "t.db", tmp_path, trials=1, **kw)
    assert fewer.n_run_now == 0 and fewer.n_trials == 2    # the table covers what was asked


def test_spawned_workers_give_the_same_trials(tmp_path, cfg):
    kw = dict(trials=2, config=cfg, factory=BENCH, protocol_kwargs={"apertures": (30.0,)})
    one = run_experiment("h1", tmp_path / "a.db", tmp_path / "a", jobs=1, **kw)
    two = run_experiment("h1", tmp_path / "b.db", tmp_path / "b", jobs=2, **kw)
    key = lambda r: (r.trial_index, r.seed, round(r.picked_g, 9))  # noqa: E731
    a = sorted(map(key, TrialStore(tmp_path / "a.db").trials(experiment_id=one.experiment_id)))
    b = sorted(map(key, TrialStore(tmp_path / "b.db").trials(experiment_id=two.experiment_id)))
    assert a == b and len(a) == 4


RUNNER = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[3])
    from snp_host.config import load_config
    from snp_host.orchestrator.experiments.runner import run_experiment
    cfg = load_config(overrides={"vibrator.duration_s": 0.0, "scale.weigh_held_open_loop": True,
                                 "planner.insertion_mm": 15.0})
    run_experiment("h1", sys.argv[1], sys.argv[2], trials=10, config=cfg,
                   factory="bench:make_slow_bench_station")
""")


def _wait_for_trials(db, n: int, timeout_s: float) -> None:
    """Until the store another process writes holds `n` trials (or the time is up)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(0.1)
        if db.exists():
            try:
                if TrialStore(db).count() >= n:
                    return
            except Exception:
                pass  # the other process may still be creating the schema


def test_experiment_killed_with_sigkill_resumes_where_it_stopped(tmp_path, cfg):
    db, out = tmp_path / "t.db", tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", RUNNER, str(db), str(out), os.path.dirname(__file__)])
    _wait_for_trials(db, 20, 60)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    store = TrialStore(db)
    before = store.count()
    (killed,) = store.experiments()
    assert killed.status == "running" and 20 <= before < 100
    res = run_experiment("h1", db, out, trials=10, config=cfg, factory="bench:make_slow_bench_station")
    assert res.experiment_id == killed.experiment_id
    assert res.n_trials == 100 and res.n_run_now == 100 - before
    assert store.completed_indices(res.experiment_id) == {t.trial_index for t in store.trials()}
    assert store.experiment(res.experiment_id).status == "done"


def test_untargetable_training_is_reported_not_crashed(tmp_path, cfg):
    res = run_experiment("h3", tmp_path / "t.db", tmp_path, trials=2, config=cfg,
                         factory="bench:make_flat_bench_station")
    text = res.tables_md.read_text()
    assert "later phase not run" in text and "not fitted" in text
    assert res.n_trials == res.n_ok == 16 * 2  # the training phase only


def test_a_closed_loop_whose_training_cannot_be_fitted_runs_without_a_model(tmp_path, cfg):
    res = run_experiment("closed-loop", tmp_path / "t.db", tmp_path, trials=2, config=cfg,
                         factory="bench:make_flat_bench_station",
                         protocol_kwargs={"targets": (6.0,), "train_apertures": (20.0, 40.0)})
    assert "not fitted" in res.tables_md.read_text()
    recs = TrialStore(tmp_path / "t.db").trials(experiment_id=res.experiment_id)
    tested = [r for r in recs if r.target_g is not None]
    # No open-loop row can target; the closed loop weighs its way there unmodelled.
    assert [r.method.value for r in tested] == ["closed_loop"] * 2
    assert all(r.status.value == "ok" and r.aperture_source.startswith("closed_loop_start")
               for r in tested)
    assert all(r.actions[0].aperture_mm == cfg.limits.closed_loop_start_aperture_mm for r in tested)
    assert "CLOSED_LOOP PE" in res.tables_md.read_text()


def _disjoint_rocket_fits() -> dict:
    """s17's rocket lines on seed 6: GI covers 1.18-1.74 g, SnP 1.75-2.86 g."""
    from snp_host.model import Samples, fit_model

    return {"rocket/gi": fit_model("linear", Samples.of([20, 30, 40], [1.18, 1.46, 1.74])),
            "rocket/snp": fit_model("linear", Samples.of([20, 30, 40], [1.75, 2.30, 2.86]))}


def test_a_closed_loop_with_no_common_target_says_so():
    from snp_host.orchestrator.experiments.protocols import closed_loop

    proto = closed_loop(2, 1, material="rocket", train_apertures=(20, 40))
    phases = proto.iter_phases(_disjoint_rocket_fits())
    next(phases)
    with pytest.raises(ValueError, match=r"coverage \(gi: 1.18-1.74 g; snp: 1.75-2.86 g\)"):
        next(phases)


def test_closed_loop_targets_can_come_from_the_snp_line_alone():
    from snp_host.orchestrator.experiments.protocols import closed_loop

    proto = closed_loop(2, 6, material="rocket", train_apertures=(20, 30, 40), targets_from="snp")
    phases = proto.iter_phases(_disjoint_rocket_fits())
    next(phases)
    test = next(phases).specs
    # s18's hand-made rule: 0.3 and 0.7 of SnP's 1.75-2.86 g on 0.1 g steps; GI still asked
    assert sorted({s.target_g for s in test}) == [2.1, 2.5]
    assert {s.method for s in test} == {"gi", "snp", "closed_loop"} and len(test) == 2 * 3 * 2
    assert proto.identity()["targets_from"] == "snp" and "targets_from" not in closed_loop(2, 6).identity()
    with pytest.raises(ValueError, match="targets_from"):
        closed_loop(2, 6, targets_from="gi")


def test_targets_stay_inside_the_common_coverage_on_tenth_gram_steps():
    from snp_host.orchestrator.experiments.protocols import _targets_in

    # The case that refused a whole SnP row: GI covered 1.38-1.83 g, SnP 1.82-3.08 g, and
    # the 0.3 / 0.7 targets of [1.82, 1.83] both rounded to 1.8 g, outside SnP's range.
    assert _targets_in(1.82, 1.83, (0.3, 0.7)) == []
    assert _targets_in(1.78, 1.83, (0.3, 0.7)) == [1.8]
    for lo, hi in [(1.38, 1.83), (0.51, 0.94), (2.05, 7.96), (0.2, 0.55)]:
        ts = _targets_in(lo, hi, (0.0, 0.3, 0.7, 1.0))
        assert ts and all(max(lo, 0.5) <= t <= hi and round(t * 10) == t * 10 for t in ts)
    assert _targets_in(3.0, 2.0, (0.5,)) == []


def test_closed_loop_trains_where_asked_and_keeps_the_default_identity():
    from snp_host.orchestrator.experiments.protocols import closed_loop

    # The paper's real-herb training: ten picks at each of 20, 30, 40 mm, per method.
    proto = closed_loop(4, 6, material="rocket", train_trials=10, train_apertures=(20, 30, 40))
    train = next(proto.iter_phases({})).specs
    assert sorted({s.aperture_mm for s in train}) == [20.0, 30.0, 40.0]
    assert len(train) == 2 * 3 * 10 and {s.method for s in train} == {"gi", "snp"}
    assert proto.identity()["train_apertures"] == [20.0, 30.0, 40.0]
    # Runs stored before the option existed are found again by the same command.
    assert "train_apertures" not in closed_loop(4, 6).identity()
    with pytest.raises(ValueError, match="distinct apertures"):
        closed_loop(4, 6, train_apertures=(30, 30))


def _parallel_cli_experiment(tmp_path, min_trials: int) -> tuple[subprocess.Popen, object]:
    db, out = tmp_path / "t.db", tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([os.path.dirname(__file__), os.environ.get("PYTHONPATH", "")])}
    cmd = [sys.executable, "-m", "snp_host.cli.main", "experiment", "h1", "--trials", "10", "--jobs", "2",
           "--out", str(out), "--db", str(db), "--quiet", "--factory", "bench:make_slower_bench_station",
           "--set", "vibrator.duration_s=0", "--set", "scale.weigh_held_open_loop=true",
           "--set", "planner.insertion_mm=15"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    _wait_for_trials(db, min_trials, 90)
    return proc, db


def _exit_code(proc: subprocess.Popen, timeout_s: float) -> int:
    try:
        return proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        pytest.fail(f"snp experiment did not exit within {timeout_s:g} s of the signal")


def test_sigterm_stops_a_parallel_experiment_and_keeps_the_trials_under_way(tmp_path):
    # In session 10 a second SIGTERM, sent while `snp experiment --jobs 2` was shutting its
    # workers down, left it hanging for minutes: the handler raised inside the pool's shutdown.
    proc, db = _parallel_cli_experiment(tmp_path, 4)
    before = TrialStore(db).count()
    proc.send_signal(signal.SIGTERM)
    rc = _exit_code(proc, 20)
    err = proc.stderr.read().decode()
    assert rc == 130 and "stopped" in err and "resumes" in err, err
    store = TrialStore(db)
    (exp,) = store.experiments()
    assert exp.status == "interrupted" and before <= store.count() < 100
    assert store.completed_indices(exp.experiment_id) == {t.trial_index for t in store.trials()}


def test_a_second_sigterm_ends_the_experiment_at_once(tmp_path):
    proc, db = _parallel_cli_experiment(tmp_path, 4)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    t0 = time.monotonic()
    assert _exit_code(proc, 20) == 130
    assert time.monotonic() - t0 < 5.0          # not waiting for the trials under way (1 s each)
    store = TrialStore(db)
    assert store.completed_indices(store.experiments()[0].experiment_id) == {t.trial_index for t in store.trials()}
