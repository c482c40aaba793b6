import dataclasses
import io
import os
import signal
import sqlite3
import subprocess
import sys
import textwrap

import pytest
from bench import bench_devices
from snp_host.orchestrator import PickCycle, PickRequest
from snp_host.store import NULL, SCHEMA_VERSION, StoreError, TrialStore
from snp_host.store.schema import MIGRATIONS


def _trial(cfg, **req):
    devices, _ = bench_devices()
    return PickCycle(devices, cfg).run(PickRequest(material="staples", aperture_mm=40.0, **req))


def test_round_trip_keeps_every_field(tmp_path, cfg):
    store = TrialStore(tmp_path / "t.db")
    rec = _trial(cfg, method="snp", seed=11, pile_state={"pool": 3}, tags={"cell": "x"})
    store.add_trial(rec)
    assert store.trials() == [rec]
    assert store.get_trial(rec.trial_id) == rec
    row = store.rows()[0]
    assert row["picked_g"] == pytest.approx(rec.picked_g) and row["cell"] == "x"
    assert row["plan_yaw_deg"] == pytest.approx(rec.plan.yaw_deg)
    with pytest.raises(sqlite3.IntegrityError):
        store.add_trial(rec)


def test_filters_and_csv_export(tmp_path, cfg):
    store = TrialStore(tmp_path / "t.db")
    for m in ("fp", "gi", "snp"):
        store.add_trial(_trial(cfg, method=m))
    assert store.count(method="snp") == 1 and store.count(method=["fp", "gi"]) == 2
    buf = io.StringIO()
    assert store.export_csv(buf, method=["gi", "snp"]) == 2
    lines = buf.getvalue().splitlines()
    header = lines[0].split(",")
    assert "picked_g" in header and "phase_spread_s" in header and "phase_grasp_s" in header
    assert len(lines) == 3
    with pytest.raises(StoreError):
        store.count(nonsense=1)


def test_null_filter_selects_trials_outside_experiments(tmp_path, cfg):
    store = TrialStore(tmp_path / "t.db")
    eid = store.create_experiment("probe", {}, seed=1, n_planned=1)
    own = _trial(cfg, method="snp")
    store.add_trial(own)
    store.add_trial(dataclasses.replace(_trial(cfg, method="snp"), experiment_id=eid, trial_index=0))
    assert [r.trial_id for r in store.trials(experiment_id=NULL)] == [own.trial_id]
    assert store.count(experiment_id=None) == 2  # None still means "no filter"
    assert store.count(experiment_id=eid) == 1


def test_migrations_upgrade_an_old_store_and_refuse_a_newer_one(tmp_path):
    p = tmp_path / "old.db"
    db = sqlite3.connect(p)
    for stmt in MIGRATIONS[0][1].split(";"):
        if stmt.strip():
            db.execute(stmt)
    db.execute("PRAGMA user_version = 1")
    db.commit()
    db.close()
    store = TrialStore(p)
    assert store.schema_version == SCHEMA_VERSION
    cols = [r[1] for r in store._db.execute("PRAGMA table_info(trials)")]
    assert "cell" in cols and "tip_z_reached_mm" in cols
    store.close()
    db = sqlite3.connect(p)
    db.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    db.commit()
    db.close()
    with pytest.raises(StoreError, match="newer"):
        TrialStore(p)


def test_not_a_store_is_a_clean_error(tmp_path):
    p = tmp_path / "junk.db"
    p.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(StoreError):
        TrialStore(p)


WRITER = textwrap.dedent("""
    import sys
    sys.path.insert(0, sys.argv[2])
    from bench import bench_devices
    from snp_host.config import load_config
    from snp_host.orchestrator import PickCycle, PickRequest
    from snp_host.store import TrialStore
    cfg = load_config(overrides={"vibrator.duration_s": 0.0})
    store = TrialStore(sys.argv[1])
    eid = store.create_experiment("durability", {"n": 10**6}, 0, 10**6)
    i = 0
    while True:
        devices, _ = bench_devices()
        rec = PickCycle(devices, cfg).run(PickRequest(material="staples", aperture_mm=40.0,
                                                      method="gi", experiment_id=eid, trial_index=i))
        store.add_trial(rec)
        print(rec.trial_id, flush=True)
        i += 1
""")


def test_kill_9_mid_write_loses_no_committed_trial(tmp_path):
    db = tmp_path / "kill.db"
    here = os.path.dirname(__file__)
    proc = subprocess.Popen([sys.executable, "-c", WRITER, str(db), here], stdout=subprocess.PIPE,
                            text=True)
    committed = []
    try:
        for line in proc.stdout:
            committed.append(line.strip())
            if len(committed) >= 40:
                break
    finally:
        proc.send_signal(signal.SIGKILL)  # mid-loop: it keeps writing until the signal lands
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    con = sqlite3.connect(db)
    assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    con.close()
    store = TrialStore(db)
    ids = {t.trial_id for t in store.trials()}
    assert set(committed) <= ids
    (exp,) = store.experiments()
    done = store.completed_indices(exp.experiment_id)
    assert done == set(range(len(done)))  # no gaps: a resume continues at len(done)
