"""An honest in-process station for the service tests: timed phases, stop, a SQLite store.

It implements the service's `StationBackend` and `TrialSource` the way the orchestrator
adapter does (pick blocks, stores, then returns the stored trial; stop interrupts at once),
so the Zenoh layer is exercised without the simulator.
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
import uuid
from pathlib import Path
from typing import Any

from snp_host.service.commands import CommandLimits, PickCommand


class TimedStation:
    def __init__(self, db: Path, station: str, pick_s: float = 0.2, tel: Any = None) -> None:
        self.station = station
        self.pick_s = pick_s
        self.tel = tel  # a Telemetry, set by the test once the service exists
        self._stop = threading.Event()
        self._db = sqlite3.connect(str(db), check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("CREATE TABLE IF NOT EXISTS trials (trial_id TEXT PRIMARY KEY, "
                         "started_at REAL, record_json TEXT)")
        self._lock = threading.Lock()
        self.picks = 0
        self.tares = 0

    # StationBackend
    def pick(self, cmd: PickCommand) -> dict[str, Any]:
        t0 = time.time()
        status, error = "ok", ""
        for phase in ("capture", "plan", "descend", "spread", "lift", "weigh"):
            if self.tel is not None:
                self.tel.publish("phase", {"phase": phase, "state": "start"})
            if self._stop.wait(self.pick_s / 6):
                status, error = "stopped", "stop requested"
                break
        rec = {"trial_id": uuid.uuid4().hex, "status": status, "error": error,
               "method": cmd.method, "material": cmd.material, "target_g": cmd.target_g,
               "aperture_mm": cmd.aperture_mm,
               "picked_g": None if status != "ok" else (
                   cmd.target_g * 1.05 if cmd.target_g is not None else 0.1 * cmd.aperture_mm),
               "started_at": t0, "wall_s": time.time() - t0, "station": self.station}
        with self._lock:
            self._db.execute("INSERT INTO trials VALUES (?, ?, ?)",
                             (rec["trial_id"], t0, json.dumps(rec)))
            self.picks += 1
        return rec

    def tare(self) -> dict[str, Any]:
        time.sleep(0.05)
        self.tares += 1
        return {"tared": True}

    def stop(self) -> None:
        self._stop.set()

    def clear_stop(self) -> None:
        self._stop.clear()

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def config(self) -> dict[str, Any]:
        lim = self.limits()
        return {"station": self.station, "limits": {"target_g_min": lim.target_g_min,
                                                    "target_g_max": lim.target_g_max}}

    def limits(self) -> CommandLimits:
        return CommandLimits(0.5, 60.0, ("staples", "parsley"), ("fp", "gi", "snp"), ("h1",),
                             "staples")

    def begin_experiment(self, name: str, params: dict[str, Any]):
        exp_id = uuid.uuid4().hex[:12]

        def run() -> dict[str, Any]:
            done = 0
            for _ in range(params.get("trials", 2)):
                if self._stop.is_set():
                    break
                self.pick(PickCommand(5.0, "snp", "staples"))
                done += 1
            return {"trials": done}

        return exp_id, run

    # TrialSource
    def get(self, trial_id: str) -> dict[str, Any] | None:
        with self._lock:
            r = self._db.execute("SELECT record_json FROM trials WHERE trial_id=?",
                                 (trial_id,)).fetchone()
        return None if r is None else json.loads(r[0])

    def recent(self, limit: int, since_s: float | None = None) -> list[dict[str, Any]]:
        with self._lock:
            rows = self._db.execute("SELECT record_json FROM trials WHERE started_at >= ? "
                                    "ORDER BY started_at DESC LIMIT ?",
                                    (since_s or 0.0, limit)).fetchall()
        return [json.loads(r[0]) for r in reversed(rows)]

    def close(self) -> None:
        self._db.close()
