"""State machine transitions and failure paths on the bench station (fault injection)."""

import dataclasses
import threading

import pytest
from bench import Ledger, bench_devices
from snp_host.model import Samples, fit_model
from snp_host.orchestrator import Method, PickCycle, PickRequest, Status


class Recorder:
    def __init__(self):
        self.events = []

    def publish(self, topic, payload):
        self.events.append((topic, payload))


def run(cfg, faults=(), **req):
    devices, ledger = bench_devices()
    ledger.faults.update(faults)
    tel = Recorder()
    rec = PickCycle(devices, cfg, tel).run(PickRequest(**{"material": "staples", "aperture_mm": 40.0, **req}))
    return rec, ledger, tel


def test_snp_runs_every_phase_in_order_and_weighs_the_portion(cfg):
    rec, ledger, tel = run(cfg, method="snp")
    assert rec.status is Status.OK, rec.error
    phases = [p["phase"] for t, p in tel.events if t == "phase" and p["state"] == "start"]
    assert phases == ["agitate", "weigh_before", "park", "capture", "plan", "approach", "descend",
                      "spread", "lift", "weigh_held", "weigh_tray", "transfer", "drop", "weigh"]
    assert set(rec.phase_s) == set(phases)
    assert rec.picked_g == pytest.approx(ledger.tray_g)
    assert rec.held_g == pytest.approx(rec.picked_g)
    assert rec.spread_reached_max is True and rec.spread_max_mm == pytest.approx(71.12)
    assert [t for t, _ in tel.events][-2:] == ["trial", "status"]


def test_fp_and_gi_grasp_without_spreading(cfg):
    for method in ("fp", "gi"):
        rec, ledger, _ = run(cfg, method=method)
        assert rec.status is Status.OK
        assert "spread" not in rec.phase_s and "grasp" in rec.phase_s
        assert not any(e.startswith("spread") for e in ledger.log)
    rec, _, _ = run(cfg, method="fp")
    assert rec.plan.yaw_deg == 90.0 and (rec.plan.x_mm, rec.plan.y_mm) == (0.0, 0.0)


def test_spread_stopped_by_material_is_recorded_not_hidden(cfg):
    devices, ledger = bench_devices()
    ledger.spread_limit_mm = 55.0
    rec = PickCycle(devices, cfg).run(PickRequest(method="snp", material="staples", aperture_mm=40))
    assert rec.status is Status.OK
    assert rec.spread_reached_max is False and rec.spread_max_mm == pytest.approx(55.0)


def test_a_descent_that_lands_on_material_picks_from_there_and_records_it(cfg):
    assert cfg.arm.descend_stop_force_n > 0            # the shipped config guards the descent
    rec, _, _ = run(cfg, method="fp")
    assert rec.status is Status.OK and rec.tip_z_reached_mm == pytest.approx(rec.plan.tip_z_mm)
    rec, _, _ = run(cfg, faults={"arm_lands"}, method="fp")
    assert rec.status is Status.OK, rec.error
    assert rec.tip_z_reached_mm == pytest.approx(rec.plan.tip_z_mm + 8.0)


def test_with_the_guard_off_the_descent_is_a_plain_move(cfg):
    from dataclasses import replace

    unguarded = replace(cfg, arm=replace(cfg.arm, descend_stop_force_n=0.0))
    devices, ledger = bench_devices()
    ledger.faults.add("arm_lands")          # the bench lands only a guarded move
    rec = PickCycle(devices, unguarded).run(PickRequest(method="fp", material="staples", aperture_mm=40.0))
    assert rec.status is Status.OK and rec.tip_z_reached_mm == pytest.approx(rec.plan.tip_z_mm)


@pytest.mark.parametrize("fault, status, phase", [
    ("stall_open", Status.APERTURE_NOT_REACHED, "approach"),
    ("pile_unsettled", Status.SCALE_NOT_SETTLED, "weigh_before"),
    ("tray_scale_fault", Status.DEVICE_FAULT, "weigh_tray"),
    ("camera_fault", Status.DEVICE_FAULT, "capture"),
    ("arm_fault", Status.ARM_ERROR, "park"),
    ("arm_short", Status.ARM_ERROR, "park"),
    ("gripper_fault", Status.DEVICE_FAULT, "approach"),
])
def test_each_failure_ends_the_trial_with_its_status(cfg, fault, status, phase):
    rec, ledger, tel = run(cfg, faults={fault}, method="snp")
    assert rec.status is status
    assert rec.error
    failed = [p["phase"] for t, p in tel.events if t == "phase" and p["state"] == "failed"]
    assert failed == [phase]
    assert rec.picked_g is None and ledger.tray_g == 0.0  # nothing dropped after a failure


def test_failure_after_grasp_leaves_material_held_and_arm_raised(cfg):
    devices, ledger = bench_devices()
    cycle = PickCycle(devices, cfg)
    real = devices.pile_scale.mass_g
    calls = []

    def second_read_unsettled(*a):
        calls.append(1)
        r = real(*a)
        if len(calls) == 2:
            ledger.faults.add("pile_unsettled")
            r = devices.pile_scale.mass_g(*a)
        return r

    devices.pile_scale.mass_g = second_read_unsettled
    rec = cycle.run(PickRequest(method="gi", material="staples", aperture_mm=40))
    assert rec.status is Status.SCALE_NOT_SETTLED
    assert ledger.held_g > 0 and ledger.tray_g == 0.0
    # raised: at safe height, or above it where the clearing lift took the held portion
    assert cfg.geometry.safe_z_mm <= devices.arm.pose().z_mm <= cfg.scale.held_lift_max_z_mm


def test_no_pick_on_an_empty_pile(cfg):
    devices, ledger = bench_devices()
    ledger.pile_g = 0.0
    rec = PickCycle(devices, cfg).run(PickRequest(method="gi", material="staples", aperture_mm=40))
    assert rec.status is Status.NO_PICK and "no pick" in rec.error


def test_invalid_requests_are_refused_before_moving(cfg):
    for req, msg in [
        (dict(material="gravel"), "unknown material"),
        (dict(aperture_mm=5.0), "outside limits"),
        (dict(aperture_mm=None), "aperture_mm or target_g"),
        (dict(aperture_mm=None, target_g=5.0), "no mass model"),
        (dict(method="closed_loop", aperture_mm=40.0), "needs target_g"),
    ]:
        rec, ledger, _ = run(cfg, **req)
        assert rec.status is Status.INVALID_REQUEST and msg in rec.error
        assert ledger.log == []


def test_target_outside_model_coverage_is_refused(cfg):
    model = fit_model("linear", Samples.of([20, 20, 40, 40, 60, 60], [2, 2.2, 4, 4.1, 6, 6.2]))
    rec, ledger, _ = run(cfg, aperture_mm=None, target_g=30.0, model=model)
    assert rec.status is Status.TARGET_OUT_OF_RANGE and "refusing to extrapolate" in rec.error
    assert ledger.log == []
    rec, _, _ = run(cfg, aperture_mm=None, target_g=4.0, model=model, method="snp")
    assert rec.status is Status.OK
    assert rec.aperture_source == "model:linear" and rec.aperture_mm == pytest.approx(39.6, abs=1.0)
    assert rec.predicted_g == pytest.approx(4.0)


def test_stop_from_another_thread_halts_and_latches(cfg):
    devices, _ = bench_devices()
    devices.arm.delay_s = 0.2
    cycle = PickCycle(devices, cfg)
    threading.Timer(0.1, cycle.stop).start()
    rec = cycle.run(PickRequest(method="snp", material="staples", aperture_mm=40))
    assert rec.status is Status.STOPPED
    assert cycle.run(PickRequest(method="snp", material="staples", aperture_mm=40)).status is Status.STOPPED
    cycle.clear_stop()
    devices.arm._stop.clear()
    devices.arm.delay_s = 0.0
    assert cycle.run(PickRequest(method="fp", material="staples", aperture_mm=40)).status is Status.OK


def _bench_model():
    """0.24 g per mm of aperture: what the bench lifts at its default areal density."""
    return fit_model("linear", Samples.of([20, 20, 40, 40, 60, 60], [4.8, 4.8, 9.6, 9.6, 14.4, 14.4]))


def test_closed_loop_returns_excess_before_dropping(cfg):
    model = _bench_model()
    devices, ledger = bench_devices()
    ledger.areal_g_mm2 = 0.006  # the bench picks 50 % more than the model predicts
    rec = PickCycle(devices, cfg).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                  target_g=8.0, model=model))
    assert rec.status is Status.OK, rec.error
    kinds = [a.kind for a in rec.actions]
    assert kinds[0] == "pick" and "return" in kinds
    assert len(rec.actions) <= cfg.limits.closed_loop_max_actions
    assert rec.picked_g == pytest.approx(ledger.tray_g)
    # the open-loop pick at the same aperture overshoots by far more
    open_rec, _, _ = run(cfg, method="snp", aperture_mm=rec.actions[0].aperture_mm)
    assert abs(rec.picked_g - 8.0) < abs(open_rec.picked_g * 1.5 - 8.0)


def _closed_loop_all_or_nothing(cfg, areal_g_mm2, aperture_mm=None, **limits):
    """The bench picks areal/0.004 times what the model predicts and every return lets all go."""
    devices, ledger = bench_devices()
    ledger.areal_g_mm2, ledger.return_fraction = areal_g_mm2, 1.0
    cfg = dataclasses.replace(cfg, limits=dataclasses.replace(cfg.limits, **limits))
    rec = PickCycle(devices, cfg).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                  target_g=8.0, model=_bench_model(), aperture_mm=aperture_mm))
    assert rec.status is Status.OK, rec.error
    assert rec.picked_g == pytest.approx(ledger.tray_g)
    return rec


def test_closed_loop_repicks_narrower_after_an_overshoot_when_asked_to(cfg):
    rec = _closed_loop_all_or_nothing(cfg, 0.006, closed_loop_repick_shrink_mm=10.0)
    picks = [a for a in rec.actions if a.kind == "pick"]
    assert [a.kind for a in rec.actions[:3]] == ["pick", "return", "pick"]
    first = picks[0].aperture_mm
    assert picks[1].aperture_mm <= first - 10.0 + 1e-9
    assert abs(rec.picked_g - 8.0) <= cfg.limits.closed_loop_tolerance_g  # 8.4 g at 23.3 mm
    # without the cap the re-pick is at the first aperture and overshoots the same way
    same = _closed_loop_all_or_nothing(cfg, 0.006, closed_loop_repick_shrink_mm=0.0)
    assert [a.aperture_mm for a in same.actions if a.kind == "pick"][1] == pytest.approx(first, abs=0.01)


def test_closed_loop_without_the_cap_may_top_up_wider_than_a_pick_that_overshot(cfg):
    # 0 switches the cap off: a top-up after an overshooting narrow pick is the model's own
    rec = _closed_loop_all_or_nothing(cfg, 0.012, aperture_mm=20.0,  # 14.4 g at 20 mm: over
                                      closed_loop_repick_shrink_mm=0.0)
    assert [a.kind for a in rec.actions[:3]] == ["pick", "return", "pick"]
    apertures = [a.aperture_mm for a in rec.actions if a.kind == "pick"]
    assert apertures[0] == pytest.approx(20.0) and apertures[1] == pytest.approx(100.0 / 3.0, abs=0.01)


@pytest.mark.parametrize("areal, kinds", [
    (0.006, ["pick"]),             # 12 g held for 8: delivering errs 4 g, letting all go 8 g
    (0.012, ["pick", "return"]),   # 24 g held: a return cannot be worse than delivering 16 g over
])
def test_closed_loop_returns_on_its_last_action_only_when_that_cannot_be_worse(cfg, areal, kinds):
    rec = _closed_loop_all_or_nothing(cfg, areal, closed_loop_max_actions=2)
    assert [a.kind for a in rec.actions] == kinds
    assert rec.picked_g == pytest.approx(rec.actions[-1].held_g, abs=0.05)


def _clumped(cfg, ledger, **limits):
    cfg = dataclasses.replace(cfg, limits=dataclasses.replace(cfg.limits, **limits))
    devices, _ = bench_devices(ledger)
    rec = PickCycle(devices, cfg).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                  target_g=8.0, model=_bench_model()))
    assert rec.status is Status.OK, rec.error
    assert rec.picked_g == pytest.approx(ledger.tray_g)
    return rec


def test_closed_loop_dumps_a_clump_that_returns_only_peel_and_picks_afresh(cfg):
    # 8 g as modelled plus a 16 g clump; a return sheds a tenth (21.6 g held, still over
    # twice the 8 g wanted): open fully, then a fresh pick brings the 8 g the model predicts.
    ledger = Ledger(return_fraction=0.1, clumps_g=[16.0])
    rec = _clumped(cfg, ledger)
    assert [a.kind for a in rec.actions] == ["pick", "return", "dump", "pick"]
    assert rec.actions[1].held_g == pytest.approx(21.6, abs=0.01)
    assert rec.actions[2].aperture_mm == pytest.approx(cfg.limits.aperture_max_mm)
    assert rec.actions[2].held_g == pytest.approx(0.0, abs=0.01)
    assert abs(rec.picked_g - 8.0) <= cfg.limits.closed_loop_tolerance_g
    assert ledger.pile_g + ledger.tray_g + ledger.held_g == pytest.approx(60.0)


def test_closed_loop_shakes_when_a_return_releases_nothing_unless_dumping_is_better(cfg):
    # nothing falls when the plates part a little: 12 g held for 8 is shaken; 24 g is dumped
    ledger = Ledger(return_fraction=0.0, areal_g_mm2=0.006)
    assert [a.kind for a in _clumped(cfg, ledger).actions][:3] == ["pick", "return", "shake"]
    ledger = Ledger(return_fraction=0.0, areal_g_mm2=0.012)
    assert [a.kind for a in _clumped(cfg, ledger).actions][:3] == ["pick", "return", "dump"]


def test_closed_loop_puts_back_an_overfull_last_pick_instead_of_delivering_it(cfg):
    # The bench lifts half what the model says: 4 g, then a 1.2 g top-up (at the 10 mm
    # minimum: 4 g is under the model's coverage) caught in a 16 g clump on the last action.
    # Delivering 17.2 g for the 4 g left errs 13.2 g; putting it back, 4.
    ledger = Ledger(areal_g_mm2=0.002, clumps_g=[0.0, 16.0])
    rec = _clumped(cfg, ledger, closed_loop_max_actions=2)
    assert [a.kind for a in rec.actions] == ["pick", "pick", "dump"]
    assert rec.actions[1].held_g == pytest.approx(17.2, abs=0.01)
    assert rec.picked_g == pytest.approx(4.0, abs=0.01)
    assert rec.extra["closed_loop_actions"] == 3


def test_closed_loop_first_pick_aims_at_its_share_of_the_target(cfg):
    half = dataclasses.replace(cfg, limits=dataclasses.replace(cfg.limits, closed_loop_first_fraction=0.5))

    def portion(target_g):
        devices, _ = bench_devices()
        rec = PickCycle(devices, half).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                       target_g=target_g, model=_bench_model()))
        assert rec.status is Status.OK, rec.error
        return rec

    # Half of 12 g: 6 g at 25 mm on the bench's 0.24 g/mm, then a 6 g top-up.
    rec = portion(12.0)
    assert [(a.kind, round(a.aperture_mm, 2)) for a in rec.actions] == [("pick", 25.0), ("pick", 25.0)]
    assert "first pick 6.00 g" in rec.aperture_source
    assert rec.picked_g == pytest.approx(12.0, abs=0.01)
    # Half of 8 g is under what the model covers (4.8 g at 20 mm): its smallest pick.
    assert portion(8.0).actions[0].aperture_mm == pytest.approx(20.0)


def test_closed_loop_weighs_a_top_up_against_the_pile_as_it_is_before_that_pick(cfg):
    # 8 g held, a quarter falls back into the container on the way: 6 g delivered, the pile
    # 2 g heavier than when the portion hung above it. The top-up lifts 2.4 g (10 mm gap).
    devices, ledger = bench_devices()
    ledger.spill_fraction = 0.25
    rec = PickCycle(devices, cfg).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                  target_g=8.0, model=_bench_model()))
    assert rec.status is Status.OK, rec.error
    assert [a.kind for a in rec.actions] == ["pick", "pick"]
    assert rec.actions[0].held_g == pytest.approx(8.0, abs=0.01)
    assert rec.actions[1].held_g == pytest.approx(2.4, abs=0.01)  # not 2.4 - 2.0
    assert rec.picked_g == pytest.approx(ledger.tray_g)


def _draped(cfg, method, drape_clear_z_mm, **scale):
    """A portion that lies half on the pile until the plates are above `drape_clear_z_mm`."""
    devices, ledger = bench_devices()
    ledger.drape_clear_z_mm = drape_clear_z_mm
    cfg = dataclasses.replace(cfg, scale=dataclasses.replace(cfg.scale, **scale))
    req = {"target_g": 8.0, "model": _bench_model()} if method is Method.CLOSED_LOOP else {"aperture_mm": 40.0}
    rec = PickCycle(devices, cfg).run(PickRequest(method=method, material="staples", **req))
    return rec, ledger, devices.pile_scale.timeouts_s


@pytest.mark.parametrize("method", [Method.SNP, Method.CLOSED_LOOP])
def test_a_held_weighing_that_does_not_settle_lifts_the_portion_clear_and_weighs_again(cfg, method):
    rec, ledger, _ = _draped(cfg, method, drape_clear_z_mm=200.0)  # safe 150 + one 60 mm step clears
    assert rec.status is Status.OK, rec.error
    assert rec.extra["held_lifts"] == 1
    first = rec.actions[0]  # the whole portion (0.24 g per mm on the bench), not the half on the pile
    assert first.held_g == pytest.approx(0.24 * first.aperture_mm, abs=0.01)
    assert rec.picked_g == pytest.approx(ledger.tray_g)
    moves = [tuple(e.split()[1].split(",")) for e in ledger.log if e.startswith("arm ")]
    k = next(i for i, m in enumerate(moves) if m[2] == "210")
    assert moves[k - 1] == (*moves[k][:2], "150")  # straight up from where it was weighed,
    assert moves[k + 1][0] == "320"                # then over to the tray


def test_a_portion_that_stays_on_the_pile_up_to_the_lift_limit_ends_unsettled_and_held(cfg):
    rec, ledger, timeouts_s = _draped(cfg, Method.SNP, drape_clear_z_mm=1000.0)
    assert rec.status is Status.SCALE_NOT_SETTLED
    assert "held at z 330 mm" in rec.error
    assert rec.extra["held_lifts"] == 3  # 150 -> 210 -> 270 -> 330, the configured top
    # a short wait at each height below the top, the full timeout at the top
    s = cfg.scale
    assert timeouts_s[-4:] == [s.held_lift_after_s] * 3 + [s.timeout_s] and s.held_lift_after_s < s.timeout_s
    assert ledger.held_g > 0 and ledger.tray_g == 0  # nothing dropped on a reading it could not trust


def test_with_the_clearing_lift_off_an_unsettled_held_weighing_ends_the_trial(cfg):
    rec, _, timeouts_s = _draped(cfg, Method.CLOSED_LOOP, drape_clear_z_mm=200.0, held_lift_step_mm=0.0)
    assert rec.status is Status.SCALE_NOT_SETTLED and "held at z 150 mm" in rec.error
    assert timeouts_s[-1] == cfg.scale.timeout_s
    assert "held_lifts" not in rec.extra


def test_a_bug_mid_trial_is_a_stored_internal_error_with_the_station_safe(cfg, monkeypatch, caplog):
    # An exception that is not a station failure (here a planner bug after the grasp began)
    # used to escape run(): no record, nothing published, the arm left in the pile.
    devices, ledger = bench_devices()
    tel = Recorder()
    cycle = PickCycle(devices, cfg, tel)
    real_close = devices.gripper.move_to

    def buggy_move(aperture_mm, speed_mm_s):
        if devices.arm.pose().z_mm < cfg.geometry.safe_z_mm:     # in the pile
            raise ZeroDivisionError("division by zero in a new feature")
        return real_close(aperture_mm, speed_mm_s)

    monkeypatch.setattr(devices.gripper, "move_to", buggy_move)
    rec = cycle.run(PickRequest(method="gi", material="staples", aperture_mm=40))
    assert rec.status is Status.INTERNAL_ERROR
    assert rec.error == "internal error: ZeroDivisionError: division by zero in a new feature"
    assert [p["trial_id"] for t, p in tel.events if t == "trial"] == [rec.trial_id]
    assert devices.arm.pose().z_mm == cfg.geometry.safe_z_mm
    assert "internal error" in caplog.text and "Traceback" in caplog.text
    monkeypatch.setattr(devices.gripper, "move_to", real_close)
    assert cycle.run(PickRequest(method="gi", material="staples", aperture_mm=40)).status is Status.OK


def test_closed_loop_without_a_model_starts_at_the_configured_aperture_and_sizes_from_its_picks(cfg):
    devices, ledger = bench_devices()
    rec = PickCycle(devices, cfg).run(PickRequest(method=Method.CLOSED_LOOP, material="staples",
                                                  target_g=14.0))
    assert rec.status is Status.OK, rec.error
    assert rec.aperture_source.startswith("closed_loop_start (no mass model")
    picks = [a for a in rec.actions if a.kind == "pick"]
    assert picks[0].aperture_mm == cfg.limits.closed_loop_start_aperture_mm
    # 9.6 g held at 40 mm: 0.24 g/mm, so the 4.4 g left is asked of an 18.3 mm pick.
    assert picks[1].aperture_mm == pytest.approx(4.4 / (picks[0].held_g / 40.0), rel=1e-6)
    assert rec.picked_g == pytest.approx(14.0, abs=cfg.limits.closed_loop_tolerance_g)
    assert rec.picked_g == pytest.approx(ledger.tray_g)


def test_unmodelled_top_ups_widen_after_a_pick_that_held_nothing(cfg):
    from snp_host.orchestrator.closed_loop import _own_picks_aperture
    from snp_host.orchestrator.cycle import _Trial
    from snp_host.orchestrator.records import Action

    devices, _ = bench_devices()
    cycle = PickCycle(devices, cfg)
    t = _Trial(req=PickRequest(method=Method.CLOSED_LOOP, material="staples", target_g=5.0),
               trial_id="x", started_at=0.0)
    assert _own_picks_aperture(cycle, t, 5.0) == cfg.limits.closed_loop_start_aperture_mm
    t.actions.append(Action("pick", 20.0, 0.0))
    assert _own_picks_aperture(cycle, t, 5.0) == 40.0
    t.actions.append(Action("pick", 40.0, 4.0))          # 4 g over 60 mm of picks
    assert _own_picks_aperture(cycle, t, 1.0) == pytest.approx(15.0)
    assert _own_picks_aperture(cycle, t, 100.0) == cfg.limits.aperture_max_mm
    assert _own_picks_aperture(cycle, t, 0.01) == cfg.limits.aperture_min_mm
