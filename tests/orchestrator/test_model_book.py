"""The station's mass models per material and method: learnt from stored picks, online,
and served: aperture picks over Zenoh train the model that sizes the next target."""

from __future__ import annotations

import contextlib
import dataclasses

import pytest
from bench import bench_devices
from snp_host.model import Samples, fit_model
from snp_host.orchestrator import PickCycle, PickRequest, Status
from snp_host.orchestrator.model_book import ModelBook
from snp_host.orchestrator.records import Method, TrialRecord
from snp_host.store import TrialStore

_BASE: list[TrialRecord] = []


def _rec(method: str, w: float, m: float | None, *, status: str = "ok", material: str = "staples",
         protrusion_mm: float = 10.0) -> TrialRecord:
    """A stored trial as the cycle writes it (one real bench pick), with these values."""
    if not _BASE:
        from snp_host.config import load_config

        devices, _ = bench_devices()
        _BASE.append(PickCycle(devices, load_config(None)).run(
            PickRequest(material="staples", method="snp", aperture_mm=40.0)))
    return dataclasses.replace(_BASE[0], trial_id=f"{method}-{w}-{m}-{status}-{protrusion_mm}",
                               material=material, method=Method(method), status=Status(status),
                               aperture_mm=w, picked_g=m, protrusion_mm=protrusion_mm)


@pytest.fixture
def book(cfg):
    assert cfg.materials["staples"].protrusion_mm == 10.0
    return ModelBook.for_config(cfg)


def test_each_method_learns_from_its_own_picks_only(book):
    assert book.observe_all([_rec("snp", w, 0.05 * w) for w in (20, 40, 60)]) == 1
    snp = book.get("staples", "snp")
    assert snp is not None and snp.invert(2.0) == pytest.approx(40.0)
    assert book.get("staples", "gi") is None and "no successful gi picks" in book.why_not("staples", "gi")
    book.observe_all([_rec("gi", w, 0.1 * w) for w in (20, 40, 60)])
    assert book.get("staples", "gi").invert(2.0) == pytest.approx(20.0)
    assert book.get("staples", "snp").invert(2.0) == pytest.approx(40.0)  # untouched by GI picks
    # A closed-loop portion is made of SnP picks: it is sized by the SnP model.
    assert book.get("staples", "closed_loop") is book.get("staples", "snp")


def test_only_successful_open_loop_picks_at_the_material_protrusion_are_learnt(book):
    base = [_rec("snp", w, 0.05 * w) for w in (20, 40, 60)]
    book.observe_all(base)
    before = book.get("staples", "snp")
    for r in [_rec("snp", 30, 9.0, status="scale_not_settled"), _rec("closed_loop", 30, 9.0),
              _rec("snp", 30, None), _rec("snp", 30, 9.0, protrusion_mm=6.0),
              _rec("snp", 30, 9.0, material="gravel")]:
        assert not book.observe(r), r.trial_id
    assert book.get("staples", "snp") is before
    # A request at another leg length has no learnt model to use.
    assert book.get("staples", "snp", protrusion_mm=6.0) is None
    assert book.get("staples", "snp", protrusion_mm=10.0) is before


def test_a_pick_refits_online_and_a_flat_fit_says_why(book):
    book.observe_all([_rec("snp", 20, 1.0), _rec("snp", 40, 1.0), _rec("snp", 60, 0.9)])
    assert book.get("staples", "snp") is None
    assert "flat" in book.why_not("staples", "snp")
    assert "flat" in book.describe()["staples/snp"]
    assert book.observe(_rec("snp", 60, 4.0))   # the fourth pick makes the curve rise
    model = book.get("staples", "snp")
    assert model is not None and model.coverage_g()[1] > 2.0
    assert book.describe()["staples/snp"].startswith("isotonic")


def test_a_model_given_by_hand_wins(book):
    book.observe_all([_rec("snp", w, 0.05 * w) for w in (20, 40, 60)])
    given = fit_model("linear", Samples.of([20, 60], [1.0, 5.0], None).plus(40, 3.0))
    book.set("staples", given)
    assert book.get("staples", "snp") is given and book.get("staples", "gi") is given
    assert book.describe()["staples/*"] == "given: linear"


def test_from_store_learns_what_was_stored_before_a_restart(tmp_path, book, cfg):
    with TrialStore(tmp_path / "t.db") as store:
        for r in [_rec("snp", w, 0.05 * w) for w in (20, 40, 60)] + [_rec("fp", 40, 3.0)]:
            store.add_trial(r)
        again = ModelBook.from_store(store, cfg)
    assert again.get("staples", "snp").invert(2.0) == pytest.approx(40.0)
    assert again.get("staples", "fp") is None


def test_an_experiments_trials_are_not_the_stations_picks(tmp_path, book, cfg):
    # An experiment's trials ran on its own simulated stations: a station restarted on the
    # same store must not be sized by them (online, the service never observes them).
    station = [_rec("snp", w, 0.05 * w) for w in (20, 40, 60)]
    with TrialStore(tmp_path / "t.db") as store:
        eid = store.create_experiment("h3", {}, 0, 3)
        sim = [dataclasses.replace(_rec("snp", w, 0.1 * w), trial_id=f"exp-{w}", experiment_id=eid)
               for w in (20, 40, 60)]
        assert not book.observe(sim[0])
        for r in station + sim:
            store.add_trial(r)
        again = ModelBook.from_store(store, cfg)
    assert again.get("staples", "snp").invert(2.0) == pytest.approx(40.0)


def _portion(cfg, **ledger_values) -> TrialRecord:
    """An 8 g closed-loop portion on the bench, sized by a line of what the bench lifts."""
    devices, ledger = bench_devices()
    for k, v in ledger_values.items():
        setattr(ledger, k, v)
    line = fit_model("linear", Samples.of([20, 40, 60], [4.8, 9.6, 14.4]))
    rec = PickCycle(devices, cfg).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                  target_g=8.0, model=line))
    assert rec.status is Status.OK, rec.error
    return rec


def test_a_portions_first_pick_teaches_the_snp_model_if_it_was_dropped_as_it_came(tmp_path, book, cfg):
    # 8 g held, a quarter falls back on the way: the first drop is 6 g, then a top-up.
    spilled = _portion(cfg, spill_fraction=0.25)
    assert [a.kind for a in spilled.actions] == ["pick", "pick"]
    first = spilled.extra["first_pick"]
    assert first["aperture_mm"] == pytest.approx(spilled.actions[0].aperture_mm)
    assert first["picked_g"] == pytest.approx(6.0, abs=0.05)  # that drop's tray mass, not the portion's
    # 12 g held for 8: material went back before the first drop, so the tray saw no pick.
    returned = _portion(cfg, areal_g_mm2=0.006)
    assert "return" in [a.kind for a in returned.actions] and "first_pick" not in returned.extra

    book.observe_all([_rec("snp", w, 0.05 * w) for w in (20, 40, 60)])
    before = book.get("staples", "snp")
    assert not book.observe(returned) and book.get("staples", "snp") is before
    assert book.observe(spilled)
    after = book.get("staples", "snp")
    assert after.predict(40.0).mean_g > before.predict(40.0).mean_g + 0.5  # 6 g at 33 mm pulls it up
    # ... and a restart on the store learns the same
    with TrialStore(tmp_path / "t.db") as store:
        for r in [_rec("snp", w, 0.05 * w) for w in (20, 40, 60)] + [spilled, returned]:
            store.add_trial(r)
        again = ModelBook.from_store(store, cfg)
    assert again.get("staples", "snp").predict(40.0).mean_g == pytest.approx(after.predict(40.0).mean_g)


def test_portions_alone_bootstrap_a_model_by_sizing_first_picks_from_the_learnt_ones(book, cfg):
    # The bench lifts 0.24 g/mm. With no model the first portion starts at the configured
    # aperture; later ones at the learnt picks' g/mm, so their first picks differ and fit.
    starts = []
    for target_g in (12.0, 12.0, 6.0):
        devices, _ = bench_devices()
        rec = PickCycle(devices, cfg, models=book).run(
            PickRequest(method=Method.CLOSED_LOOP, material="staples", target_g=target_g))
        assert rec.status is Status.OK, rec.error
        assert book.get("staples", "snp") is None  # not fitted before the third pick
        starts.append((rec.actions[0].aperture_mm, rec.aperture_source.split(" ")[0]))
        assert book.observe(rec)
    assert starts[0] == (cfg.limits.closed_loop_start_aperture_mm, "closed_loop_start")
    assert starts[1][1] == starts[2][1] == "closed_loop_ratio"
    assert starts[1][0] == pytest.approx(12.0 / 0.24, abs=0.5) and starts[2][0] == pytest.approx(25.0, abs=0.5)
    model = book.get("staples", "snp")
    assert model is not None and model.invert(9.0) == pytest.approx(37.5, abs=2.0)


def test_a_cycle_without_a_model_refuses_the_target_and_names_the_method(cfg):
    devices, _ = bench_devices()
    rec = PickCycle(devices, cfg).run(PickRequest(material="staples", method="gi", target_g=2.0))
    assert rec.status is Status.INVALID_REQUEST
    assert "with method gi" in rec.error and "make picks by aperture first" in rec.error


def test_picks_by_aperture_over_zenoh_train_the_model_for_the_next_target(tmp_path, cfg):
    """The served station, end to end on the bench devices: a fresh store has no model; three
    aperture picks over Zenoh are stored and learnt; the target that follows is sized by the
    model they made, without a restart; GI still has none."""
    import zenoh
    from snp_host.service import client
    from snp_host.service.backend import CycleBackend, StoreTrials
    from snp_host.service.session import free_port, loopback, make_config
    from snp_host.service.station import StationService

    devices, ledger = bench_devices()

    def reset() -> None:
        ledger.pile_g, ledger.held_g, ledger.tray_g = 60.0, 0.0, 0.0

    port = free_port()
    with contextlib.ExitStack() as stack:
        store = stack.enter_context(TrialStore(tmp_path / "t.db"))
        cycle = PickCycle(devices, cfg, models=ModelBook.from_store(store, cfg))
        backend = CycleBackend(cycle, store, station="b1", pile_reset=reset)
        srv = stack.enter_context(zenoh.open(make_config(listen=[loopback(port)], connect=[])))
        svc = stack.enter_context(StationService(srv, "b1", backend, StoreTrials(store)))
        op = stack.enter_context(zenoh.open(make_config(listen=[], connect=[loopback(port)])))
        assert svc is not None

        def pick(**kw):  # noqa: ANN202
            r = client.call(op, "b1", "pick", {"material": "staples", **kw}, timeout_s=30)
            return r

        r = pick(target_g=4.0)
        assert not r.ok and "no mass model" in r.message and "with method snp" in r.message
        for w in (20.0, 40.0, 60.0):
            r = pick(aperture_mm=w)
            assert r.ok and r.data["aperture_mm"] == w and r.data["target_g"] is None, r
        models = client.call(op, "b1", "config").data["models"]
        assert models["staples/snp"].startswith("isotonic") and "n = 3" in models["staples/snp"]
        lo_g, hi_g = cycle.models.get("staples", "snp").coverage_g()
        assert lo_g < 10.0 < hi_g  # the bench lifts 0.004 g/mm^2 x gap x 40 mm plates
        r = pick(target_g=10.0)
        assert r.ok, r
        assert r.data["aperture_source"].startswith("model:isotonic")
        assert 20.0 < r.data["aperture_mm"] < 60.0 and r.data["picked_g"] == pytest.approx(10.0, rel=0.1)
        assert "n = 4" in client.call(op, "b1", "config").data["models"]["staples/snp"]
        r = pick(target_g=10.0, method="gi")
        assert not r.ok and "with method gi" in r.message
        assert [t.method for t in store.trials()] == [Method.SNP] * 5 + [Method.GI]
