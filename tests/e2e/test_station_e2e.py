"""The whole chain: emulator (real firmware) -> pty -> device link -> simulator -> planner ->
orchestrator -> trial store -> Zenoh, checked by a subscriber written here."""

import threading

import pytest
import zenoh
from snp_host.service import codec, keys
from snp_host.service.session import make_config
from snp_host.store import TrialStore
from snp_sim.demo import published_matches_store

from .conftest import served_station


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    # two calibration picks: the model's line is fixed by the shipped seed trials too, and
    # each herb pick through the emulated board costs 25-30 s of the suite
    yield from served_station(tmp_path_factory.mktemp("e2e"), "e2e", 3, (30.0, 60.0))


@pytest.fixture(scope="module")
def watcher(station):
    """An independent monitor session: every pick result published by the station."""
    session = zenoh.open(make_config(mode="peer", connect=(station.opts.endpoint,)))
    seen: dict[str, dict] = {}
    lock = threading.Lock()

    def on_sample(sample):
        ev = codec.decode_event(sample.payload.to_bytes())
        with lock:
            seen[str(ev.data["trial_id"])] = ev.data

    sub = session.declare_subscriber(keys.trials_all(station.opts.station_id), on_sample)
    yield seen
    sub.undeclare()
    session.close()


def test_calibration_picks_run_through_the_emulated_board(station):
    assert [c["status"] for c in station.calibration] == ["ok"] * len(station.opts.calibration_apertures_mm)
    servo = station.emulator.servo_detail()
    # the simulated plates followed pulses the firmware generated on OC1A
    assert servo["frames"] > 100
    assert 900.0 <= servo["pulse_us"] <= 2100.0
    stats = station.board.link.ring.stats()
    assert stats.lost == 0 and stats.duplicated == 0


def test_target_pick_over_zenoh_is_stored_then_published(station, watcher):
    coverage = station.model_coverage_g()
    assert coverage is not None, "no mass model was fitted from the seed and calibration trials"
    target = station.auto_targets()[1]
    assert coverage[0] <= target <= coverage[1]
    row = station.pick(target)
    assert row.status == "ok", row.message
    assert row.picked_g is not None and row.error_g == pytest.approx(abs(target - row.picked_g))
    pub = station.published_trial(row.trial_id)
    assert published_matches_store(station.db_path, pub, row.trial_id)
    # and the independent subscriber saw the same result as the store holds
    for _ in range(100):
        if row.trial_id in watcher:
            break
        threading.Event().wait(0.05)
    assert published_matches_store(station.db_path, watcher.get(row.trial_id), row.trial_id)
    with TrialStore(station.db_path) as store:
        rec = store.get_trial(row.trial_id)
    assert rec.firmware_version == station.firmware["firmware"]
    assert rec.target_g == target


def test_out_of_coverage_target_is_refused_and_nothing_moves(station):
    lo, hi = station.model_coverage_g()
    before = station.emulator.servo_detail()["pulse_us"]
    row = station.pick(min(hi * 10 + 5.0, station.cfg.limits.target_mass_max_g))
    assert row.status == "target_out_of_range"
    assert row.picked_g is None
    assert station.emulator.servo_detail()["pulse_us"] == before
