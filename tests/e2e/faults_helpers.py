"""What the mid-pick fault tests check, shared by the herb and the staple station: an
operator's session on tel/phase and tel/fault (PhaseWatch), and the failed-clearly, stored and
published, and safe-state checks."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import zenoh
from snp_host.service import client, codec, keys
from snp_host.service.session import make_config
from snp_host.store import TrialStore
from snp_sim.demo import DemoStation, published_matches_store


class PhaseWatch:
    """An operator's session on the station's tel/phase and tel/fault. `when(phase, action)`
    runs `action` when that phase next starts, on its own thread (a Zenoh callback must not
    block) and returns an Event set once the action has run."""

    def __init__(self, endpoint: str, station_id: str) -> None:
        self.session = zenoh.open(make_config(mode="peer", connect=(endpoint,)))
        self._lock = threading.Lock()
        self._armed: dict[str, threading.Event] = {}
        self._seen: list[tuple[str, str, str]] = []  # (trial_id, phase, state) in order
        self._faults: list[dict] = []
        self._subs = [
            self.session.declare_subscriber(keys.tel(station_id, "phase"), self._on_phase),
            self.session.declare_subscriber(keys.tel(station_id, "fault"), self._on_fault),
        ]

    def _on_phase(self, sample: zenoh.Sample) -> None:
        d = codec.decode_event(sample.payload.to_bytes()).data
        phase, state = str(d["phase"]), str(d["state"])
        with self._lock:
            self._seen.append((str(d["trial_id"]), phase, state))
            started = self._armed.pop(phase, None) if state == "start" else None
        if started is not None:
            started.set()

    def _on_fault(self, sample: zenoh.Sample) -> None:
        d = codec.decode_event(sample.payload.to_bytes()).data
        with self._lock:
            self._faults.append(d)

    def when(self, phase: str, action: Callable[[], None]) -> threading.Event:
        started, done = threading.Event(), threading.Event()
        with self._lock:
            self._armed[phase] = started

        def run() -> None:
            if started.wait(120.0):
                action()
                done.set()

        threading.Thread(target=run, daemon=True, name=f"inject-at-{phase}").start()
        return done

    def phases(self, trial_id: str, timeout_s: float = 2.0,
               until: tuple[str, str] | None = None) -> list[tuple[str, str]]:
        """(phase, state) of one trial, in order (waiting up to `timeout_s` for `until`)."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self._lock:
                got = [(p, st) for tid, p, st in self._seen if tid == trial_id]
            if until is None or until in got or time.monotonic() > deadline:
                return got
            time.sleep(0.05)

    def fault_for(self, trial_id: str, timeout_s: float = 5.0) -> dict | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                hit = [f for f in self._faults if f.get("trial_id") == trial_id]
            if hit:
                return hit[0]
            time.sleep(0.05)
        return None

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self.session.close()


def stored_ids(station: DemoStation) -> set[str]:
    with TrialStore(station.db_path) as store:
        return {r.trial_id for r in store.trials()}


def stored(station: DemoStation, trial_id: str):
    with TrialStore(station.db_path) as store:
        return store.get_trial(trial_id)


def assert_failed_clearly(station: DemoStation, watch: PhaseWatch, row, status: str) -> None:
    """A failed pick: the operator's reply says so and names the stored trial; the trial is
    stored and published with its status and error text; tel/fault announced it."""
    assert row.status == status, row
    assert row.message.startswith(f"{status}: ") and row.trial_id in row.message, row.message
    assert_stored_and_published(station, row.trial_id, status)
    rec = stored(station, row.trial_id)
    assert rec.error and "Traceback" not in rec.error and rec.error in row.message
    fault = watch.fault_for(row.trial_id)
    assert fault is not None and fault["status"] == status and fault["message"] == rec.error


def operator_clear(station: DemoStation):
    return client.call(station.session, station.opts.station_id, "stop", {"clear": True})


def assert_stored_and_published(station: DemoStation, trial_id: str, status: str) -> None:
    rec = stored(station, trial_id)
    assert rec is not None, f"trial {trial_id} was not stored"
    assert str(rec.status) == status, (rec.status, rec.error)
    pub = station.published_trial(trial_id)
    assert pub is not None, f"trial {trial_id} was not published"
    assert published_matches_store(station.db_path, pub, trial_id)
    assert pub.get("error") == rec.error


def wait_link_event(station: DemoStation, kind: str, since: int, timeout_s: float = 10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for ev in list(station.board.link.events)[since:]:
            if ev.kind == kind:
                return ev
        time.sleep(0.02)
    raise AssertionError(f"no {kind} link event: {[e.kind for e in station.board.link.events][since:]}")


def assert_safe(station: DemoStation, faulted: bool = False) -> None:
    """Vibrator off, plates not moving (the pulse holds over board time), arm at safe height;
    `faulted`: the board is in its latched safe state (FAULTED), else idle or stopped."""
    emu = station.emulator
    assert not emu.vibrator().on
    st = station.board.gripper.state()
    want = ("FAULTED",) if faulted else ("IDLE", "STOPPED")
    assert getattr(st.state, "name", str(st.state)) in want, st
    p0, t0 = emu.servo().pulse_us, emu.board_time_us()
    while emu.board_time_us() - t0 < 300_000:  # the board runs freely while physics idles
        time.sleep(0.05)
    assert emu.servo().pulse_us == p0, "the plates kept moving after the trial ended"
    assert station.devices.arm.pose().z_mm >= station.cfg.geometry.safe_z_mm - 1.0


def target_g(station: DemoStation) -> float:
    return station.auto_targets()[1]
