"""`snp fit`, `snp trials export|list` and `snp experiment` argument handling, through main()."""

import csv
import io

from bench import bench_devices
from snp_host.cli.main import main
from snp_host.orchestrator import PickCycle, PickRequest
from snp_host.store import TrialStore


def _fill(db, cfg):
    store = TrialStore(db)
    for w in (20.0, 30.0, 40.0, 50.0, 60.0):
        for _ in range(3):
            devices, _ = bench_devices()
            store.add_trial(PickCycle(devices, cfg).run(PickRequest(method="snp", material="staples",
                                                                    aperture_mm=w)))
    store.close()


def test_fit_prints_the_fit_residuals_and_writes_a_plot(tmp_path, cfg, capsys):
    db = tmp_path / "t.db"
    _fill(db, cfg)
    png = tmp_path / "fit.png"
    assert main(["fit", "--material", "staples", "--db", str(db), "--target", "8", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "linear: mass =" in out and "isotonic (PAVA)" in out and "residuals:" in out
    assert "target 8 g -> aperture" in out
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_fit_with_portions_adds_their_first_picks_as_the_service_learns_them(tmp_path, cfg, capsys):
    from snp_host.model import Samples, fit_model
    from snp_host.orchestrator import Method, Status

    db = tmp_path / "t.db"
    _fill(db, cfg)
    devices, ledger = bench_devices()
    ledger.spill_fraction = 0.25  # 8 g held, 6 g dropped: a first pick dropped as it came, then a top-up
    line = fit_model("linear", Samples.of([20, 40, 60], [4.8, 9.6, 14.4]))
    rec = PickCycle(devices, cfg).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                  target_g=8.0, model=line))
    assert rec.status is Status.OK and "first_pick" in rec.extra
    with TrialStore(db) as store:
        store.add_trial(rec)
    assert main(["fit", "--material", "staples", "--db", str(db), "--method", "snp"]) == 0
    assert "staples / snp: 15 trials" in capsys.readouterr().out
    assert main(["fit", "--material", "staples", "--db", str(db), "--method", "snp", "--with-portions"]) == 0
    out = capsys.readouterr().out
    assert "staples / snp: 16 trials" in out and "33.3" in out  # the portion's first aperture
    assert main(["fit", "--material", "staples", "--db", str(db), "--method", "gi", "--with-portions"]) == 2
    assert "use --method snp" in capsys.readouterr().err


def test_fit_refuses_out_of_range_target_with_one_clean_line(tmp_path, cfg, capsys):
    db = tmp_path / "t.db"
    _fill(db, cfg)
    assert main(["fit", "--material", "staples", "--db", str(db), "--target", "500"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("snp: error: target 500 g is outside") and err.count("\n") == 1


def test_trials_export_csv_and_list(tmp_path, cfg, capsys):
    db = tmp_path / "t.db"
    _fill(db, cfg)
    assert main(["trials", "export", "--format", "csv", "--db", str(db), "--method", "snp"]) == 0
    rows = list(csv.DictReader(io.StringIO(capsys.readouterr().out)))
    assert len(rows) == 15 and {r["aperture_mm"] for r in rows} == {"20.0", "30.0", "40.0", "50.0", "60.0"}
    assert all(float(r["picked_g"]) > 0 for r in rows)
    assert main(["trials", "list", "--db", str(db)]) == 0
    assert "15 trials" in capsys.readouterr().out
    assert main(["trials", "export", "--db", str(tmp_path / "missing.db")]) == 2


def test_experiment_rejects_bad_overrides(tmp_path, capsys):
    assert main(["experiment", "h2", "--out", str(tmp_path), "--set", "gripper.max_aperture_mm=-1"]) == 2
    assert "gripper.max_aperture_mm" in capsys.readouterr().err
    assert main(["experiment", "h2", "--out", str(tmp_path), "--set", "novalue"]) == 2


def test_experiment_pool_refuses_a_missing_store_in_one_line(tmp_path, capsys):
    args = ["experiment", "pool", "h2", "--db", str(tmp_path / "a.db"), "--db", str(tmp_path / "b.db"),
            "--out", str(tmp_path / "pooled")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err == f"snp: error: no trial store at {tmp_path / 'a.db'}\n"
    assert not (tmp_path / "a.db").exists() and not (tmp_path / "pooled").exists()
