"""Faults on the staple station's vibrator path, end to end: the container stands on the
board's scale (the emulated HX711) and the vibrator, driven by the firmware's PWM pin, shakes
the pile before each pick (the agitate phase). The physics shakes while, and only while, the
co-simulation reads the pin on (CoSimStation.shakes records each span), so what the world did
is checked, not what the host believes: the pin and the shaking stop with the fault, the trial
is stored and published with a clear status, nothing is lost, and the next pick succeeds.

Cheap settings that still run the path: a 1.5 s vibrator run (the shipped 10 s would shake
2400 physics steps per pick), long enough that a fault injected from the test's thread lands
inside the run however late a loaded machine schedules that thread; the experiments' short
scale window. The shipped duty (100 %): the firmware drives the pin's PORT level there
(tests/firmware: test_full_duty_vibrator_drives_the_pin_high)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import pytest
from snp_sim.cosim import CoSimStation
from snp_sim.demo import DemoStation
from snp_sim.emulator import Emulator

from .conftest import served_station
from .faults_helpers import (
    PhaseWatch,
    assert_failed_clearly,
    assert_safe,
    assert_stored_and_published,
    operator_clear,
    stored,
    stored_ids,
    target_g,
    wait_link_event,
)

RUN_S = 1.5       # vibrator.duration_s
SYNC_US = 20_000  # the co-simulation reads the pin once per servo frame of physics
# What the simulated staple pile itself ends some picks with, whatever the board does: 9 of
# 192 H2 trials on the direct simulator (docs/results.md: no_pick 4, scale_not_settled 5).
PILE_OUTCOMES = ("no_pick", "scale_not_settled")
DROP_LEAD_US = 200_000  # ten servo frames: the injection lands inside the run however late
DROP_TAIL_US = 40_000   # vibrate_done is a few bytes at 115200 baud: well gone by then
OVERRIDES = {"vibrator.duration_s": RUN_S, "scale.window_s": 0.25,
             "scale.settle_std_g": 0.2}


@pytest.fixture(scope="module")
def station(tmp_path_factory):
    """Staples in the container on the board's scale; the mass model from the shipped seed
    trials (sim/snp_sim/data/seed-staples.jsonl), no calibration picks."""
    yield from served_station(tmp_path_factory.mktemp("faults-staples"), "staples-faults", 21,
                              (), material="staples", config_overrides=OVERRIDES)


def _world(station: DemoStation) -> CoSimStation:
    return station.station


def _when_shaking(watch: PhaseWatch, station: DemoStation, after_us: float,
                  fault: Callable[[], float | None]) -> tuple[threading.Event, dict]:
    """At the agitate phase: once the world shakes (the pin is on) and `after_us` more of
    board time ran, note the board time and the pin, run `fault`, then read the pin again.
    The board time noted is the one the fault took effect at when `fault` returns it
    (Emulator.inject does): the board runs on between a reading and the injection."""
    world, emu, seen = _world(station), station.emulator, {}

    def inject() -> None:
        deadline = time.monotonic() + 30.0
        while world.pin_duty <= 0.0 and time.monotonic() < deadline:
            time.sleep(0.002)
        t_on = emu.board_time_us()
        while emu.board_time_us() - t_on < after_us and time.monotonic() < deadline:
            time.sleep(0.002)
        seen["pin_before"] = emu.vibrator()
        seen["t_us"] = emu.board_time_us()
        t_fault_us = fault()
        if t_fault_us is not None:
            seen["t_us"] = t_fault_us
        if emu.running:
            seen["pin_after"] = emu.vibrator()

    return watch.when("agitate", inject), seen


def _assert_pin_stays_off(emu: Emulator, for_us: float = 300_000) -> None:
    t0 = emu.board_time_us()  # the board runs in real time while physics idles
    while emu.board_time_us() - t0 < for_us:
        assert not emu.vibrator().on, "the vibrator pin came back on"
        time.sleep(0.02)


def _assert_ended_in_agitate(watch: PhaseWatch, trial_id: str) -> None:
    phases = watch.phases(trial_id, until=("agitate", "failed"))
    assert ("agitate", "failed") in phases, phases
    assert {p for p, _ in phases} == {"agitate"}, f"the trial went on after the vibrator: {phases}"


def _assert_next_pick_shakes_and_succeeds(station: DemoStation) -> set[str]:
    """The station picks again: each pick shakes for the whole run and no longer, none is a
    device fault, and one ends ok. A fresh pile is tried (at most twice more) only after an
    outcome of the simulated pile itself (PILE_OUTCOMES); the stored trials' ids."""
    world, ids = _world(station), set()
    for _ in range(3):
        n_shakes = len(world.shakes)
        row = station.pick(target_g(station))
        ids.add(row.trial_id)
        assert row.status == "ok" or row.status in PILE_OUTCOMES, row
        assert_stored_and_published(station, row.trial_id, row.status)
        shakes = world.shakes[n_shakes:]
        assert len(shakes) == 1 and shakes[0].ended_by == "pin_off", shakes
        run_us = shakes[0].end_board_us - shakes[0].start_board_us
        assert abs(run_us - RUN_S * 1e6) <= 2 * SYNC_US, run_us  # the whole run, and no longer
        if row.status == "ok":
            assert row.picked_g is not None
            return ids
        print(f"  the pile's own outcome, a fresh pile: {row.message}")
    raise AssertionError(f"no ok pick on three fresh piles: {row}")


def test_mcu_reset_while_the_vibrator_runs_stops_the_shaking_at_once(station, watch):
    emu, world, link = station.emulator, _world(station), station.board.link
    before, n_shakes, n_events = stored_ids(station), len(world.shakes), len(link.events)
    t0 = time.monotonic()
    injected, seen = _when_shaking(watch, station, 100_000, lambda: emu.inject("reset"))
    row = station.pick(target_g(station), fresh_pile=False)
    print(f"reset while vibrating: {row.status} after {time.monotonic() - t0:.1f} s")
    assert injected.is_set(), "the reset was never injected (the world never shook)"
    assert seen["pin_before"].on and not seen["pin_after"].on, seen  # off at once, on the pin
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    assert rec.error.startswith("vibrator: board reset (EXTERNAL)"), rec.error
    _assert_ended_in_agitate(watch, row.trial_id)
    shakes = world.shakes[n_shakes:]
    assert len(shakes) == 1 and shakes[0].ended_by == "pin_off", shakes
    assert shakes[0].end_board_us - seen["t_us"] <= 2 * SYNC_US, (shakes[0], seen["t_us"])
    wait_link_event(station, "reconnected", n_events)
    assert_safe(station)
    _assert_pin_stays_off(emu)
    assert len(world.shakes) == n_shakes + 1 and world.pin_duty == 0.0

    again = _assert_next_pick_shakes_and_succeeds(station)
    assert stored_ids(station) - before == {row.trial_id, *again} and before <= stored_ids(station)
    print(f"reset while vibrating, then a good pick: {time.monotonic() - t0:.1f} s")


def test_vibrate_done_lost_in_a_uart_dropout_fails_clearly_not_forever(station, watch):
    """Every byte to the host is dropped over the end of the motor's run (from DROP_LEAD_US
    before it, long after the command's ack, to DROP_TAIL_US after), so the board's
    vibrate_done never arrives: the host gives up after the run's board-time budget with a
    clear device fault; the firmware still switched the motor off itself.

    The dropout is bounded in board time and kept short in wall time: the host's link keeps
    pinging meanwhile, and a dropout longer than its retransmission budget (rto_s x
    max_retries of wall time) fails the ping first, a true fault but not the one tested here.
    A slow co-simulation stretches board time on the wall (0.24 s of board took 0.79 s here),
    so the test widens the link's retry budget for its own run and bounds the dropout's wall
    length by it."""
    emu, world = station.emulator, _world(station)
    before, n_shakes = stored_ids(station), len(world.shakes)
    link = station.board.link
    max_retries, widened_retries = link.max_retries, 4 * link.max_retries
    link.max_retries = widened_retries  # pings outlast the dropout: see the docstring

    def dropout() -> None:
        emu.inject("uart_drop", rate=1.0, dir="to_host")
        t_wall = time.monotonic()
        deadline = t_wall + 10.0
        while world.pin_duty > 0.0 and time.monotonic() < deadline:  # the run ends unseen
            time.sleep(0.002)
        t_off_us = emu.board_time_us()  # vibrate_done leaves with the pin: let it be dropped
        while emu.board_time_us() - t_off_us < DROP_TAIL_US and time.monotonic() < deadline:
            time.sleep(0.002)
        emu.inject("uart_drop", rate=0.0, dir="both")
        seen["dropout_wall_s"] = time.monotonic() - t_wall

    t0 = time.monotonic()
    injected, seen = _when_shaking(watch, station, RUN_S * 1e6 - DROP_LEAD_US, dropout)
    try:
        row = station.pick(target_g(station), fresh_pile=False)
    finally:
        emu.inject("uart_drop", rate=0.0, dir="both")
        link.max_retries = max_retries
    wall_s = time.monotonic() - t0
    print(f"vibrate_done lost: {row.status} after {wall_s:.1f} s: {row.message}; "
          f"dropout {seen.get('dropout_wall_s', float('nan')):.2f} s of wall time")
    assert injected.is_set() and seen["pin_before"].on
    # a precondition of this test, not of the station: see the docstring
    assert seen["dropout_wall_s"] < link.rto_s * widened_retries, seen
    assert wall_s < 20.0, "the host waited far beyond the run's budget"
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    assert rec.error.startswith("vibrator: vibrate: not done after"), rec.error
    _assert_ended_in_agitate(watch, row.trial_id)
    shakes = world.shakes[n_shakes:]
    assert len(shakes) == 1 and shakes[0].ended_by == "pin_off", shakes
    assert abs(shakes[0].end_board_us - shakes[0].start_board_us - RUN_S * 1e6) <= 2 * SYNC_US
    assert_safe(station)
    _assert_pin_stays_off(emu)
    assert stored_ids(station) - before == {row.trial_id}


def _plug_in_and_clear(station: DemoStation) -> None:
    """The operator's fix: plug the HX711 back in, then stop clear=true (refused, naming the
    fault, until the HX711 samples again)."""
    station.emulator.inject("hx711_plug")
    deadline = time.monotonic() + 10.0
    while not (cleared := operator_clear(station)).ok:
        assert time.monotonic() < deadline, cleared
        time.sleep(0.2)
    assert station.board.latched_faults() == []


def test_hx711_unplugged_while_vibrating_or_weighing_the_held_portion_then_clear_and_pick(
        station, watch):
    """The board latches HX711_UNPLUGGED (no data-ready for its 150 ms timeout). While the
    motor runs: its safe state switches the motor off before the run's end, and the trial
    names the fault. While the closed loop weighs the portion held over the container on that
    scale: a scale fault, the portion is not carried to the tray. After each, the operator
    plugs it back in and clears (stop clear=true); then the station picks again."""
    emu, board, world = station.emulator, station.board, _world(station)
    before, n_shakes = stored_ids(station), len(world.shakes)
    t0 = time.monotonic()
    injected, seen = _when_shaking(watch, station, 0.0, lambda: emu.inject("hx711_unplug"))
    row = station.pick(target_g(station), fresh_pile=False)
    print(f"HX711 unplugged while vibrating: {row.status} after {time.monotonic() - t0:.1f} s")
    try:
        assert injected.is_set() and seen["pin_before"].on
        assert_failed_clearly(station, watch, row, "device_fault")
        rec = stored(station, row.trial_id)
        assert "HX711_UNPLUGGED" in rec.error, rec.error
        _assert_ended_in_agitate(watch, row.trial_id)
        shakes = world.shakes[n_shakes:]
        assert len(shakes) == 1 and shakes[0].ended_by == "pin_off", shakes
        # off by the safe state (the unplug timeout and a sample period after the unplug),
        # well before the run would have ended
        assert shakes[0].end_board_us - seen["t_us"] <= 150_000 + 25_000 + 2 * SYNC_US, shakes
        assert shakes[0].end_board_us - shakes[0].start_board_us < RUN_S * 1e6 - 2 * SYNC_US
        assert "HX711_UNPLUGGED" in board.latched_faults()
        assert_safe(station, faulted=True)
        _assert_pin_stays_off(emu)
    finally:  # whatever the outcome, for what follows
        _plug_in_and_clear(station)

    pile_ids: set[str] = set()
    for _ in range(3):  # a fresh pile only after the pile's own outcome, before any weighing
        n_shakes = len(world.shakes)
        injected = watch.when("weigh_held", lambda: emu.inject("hx711_unplug"))
        held = station.pick(target_g(station), method="closed_loop")
        if injected.is_set() or held.status not in PILE_OUTCOMES:
            break
        assert_stored_and_published(station, held.trial_id, held.status)
        pile_ids.add(held.trial_id)
        print(f"  the pile's own outcome, a fresh pile: {held.message}")
    print(f"HX711 unplugged while weighing the held portion: {held.status}")
    try:
        assert injected.is_set(), "no weigh_held phase seen"
        assert_failed_clearly(station, watch, held, "device_fault")
        rec = stored(station, held.trial_id)
        assert rec.error.startswith("scale:") and "HX711_UNPLUGGED" in rec.error, rec.error
        phases = watch.phases(held.trial_id, until=("weigh_held", "failed"))
        assert ("weigh_held", "failed") in phases, phases
        assert not {"transfer", "drop"} & {p for p, _ in phases}, phases
        assert rec.pile_before_g is not None and rec.pile_before_g > 0.0  # weighed, plugged in
        shakes = world.shakes[n_shakes:]  # this pick's own run, whole
        assert len(shakes) == 1 and shakes[0].ended_by == "pin_off", shakes
        assert abs(shakes[0].end_board_us - shakes[0].start_board_us - RUN_S * 1e6) <= 2 * SYNC_US
        assert "HX711_UNPLUGGED" in board.latched_faults()
        assert_safe(station, faulted=True)
    finally:
        _plug_in_and_clear(station)
    again = _assert_next_pick_shakes_and_succeeds(station)
    assert stored_ids(station) - before == {row.trial_id, held.trial_id, *pile_ids, *again}
    assert before <= stored_ids(station)
    print(f"HX711 unplugged twice, cleared, a good pick: {time.monotonic() - t0:.1f} s")


def test_board_gone_while_vibrating_stops_the_shaking_and_is_stored(station, watch):
    """The board vanishes (USB pulled: the emulator closed) while the motor runs: a
    USB-powered board's motor stops with it, so the physics stops shaking the container; the
    host's link notices the silence. Last in this module: the station has no board after."""
    emu, world = station.emulator, _world(station)
    before, n_shakes = stored_ids(station), len(world.shakes)
    t0 = time.monotonic()
    injected, seen = _when_shaking(watch, station, 100_000, emu.close)
    row = station.pick(target_g(station), fresh_pile=False)
    print(f"board gone while vibrating: {row.status} after {time.monotonic() - t0:.1f} s: "
          f"{row.message}")
    assert injected.wait(10.0) and seen["pin_before"].on
    assert_failed_clearly(station, watch, row, "device_fault")
    rec = stored(station, row.trial_id)
    # the silence named, not a run "not done" in board time that the pulled board never ran
    assert rec.error.startswith("vibrator:") and "silent" in rec.error, rec.error
    _assert_ended_in_agitate(watch, row.trial_id)
    shakes = world.shakes[n_shakes:]
    assert len(shakes) == 1 and shakes[0].ended_by == "board_gone", shakes
    assert shakes[0].end_board_us - shakes[0].start_board_us < RUN_S * 1e6
    assert world.pin_duty == 0.0
    assert station.devices.arm.pose().z_mm >= station.cfg.geometry.safe_z_mm - 1.0
    assert stored_ids(station) - before == {row.trial_id} and before <= stored_ids(station)
