"""SQLite (WAL) trial store: every trial committed before `add_trial` returns.

Durability: WAL journal with synchronous=FULL, one transaction per trial, so a process
killed at any moment (kill -9) loses no trial whose `add_trial` returned, and the file
is never left half-written. One connection per TrialStore, guarded by a lock, so the
service's threads may share it.
"""

from __future__ import annotations

import csv
import json
import sqlite3
import threading
import time
import uuid
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from snp_host.orchestrator.records import TrialRecord
from snp_host.orchestrator.version import software_version
from snp_host.store.filters import NULL
from snp_host.store.schema import MIGRATIONS, SCHEMA_VERSION


class StoreError(ValueError):
    """The store file is unusable (newer schema, not a trial store, ...)."""


@dataclass(frozen=True)
class ExperimentInfo:
    experiment_id: str
    name: str
    params: dict[str, Any]
    seed: int
    n_planned: int
    created_at: float
    status: str
    n_done: int


_SCALARS = (
    "trial_id", "experiment_id", "trial_index", "status", "method", "material", "protrusion_mm",
    "target_g", "aperture_mm", "aperture_source", "predicted_g", "predicted_sd_g",
    "aperture_reached_mm", "tip_z_reached_mm", "spread_max_mm", "spread_reached_max", "grasp_final_mm",
    "pile_before_g", "pile_after_g", "held_g", "tray_before_g", "tray_after_g", "picked_g",
    "error", "started_at", "wall_s", "seed", "overlay_path", "firmware_version", "software_version",
)
_PLAN = ("x_mm", "y_mm", "yaw_deg", "spread_yaw_deg", "tip_z_mm", "top_z_mm", "score")
COLUMNS = (*_SCALARS, *(f"plan_{k}" for k in _PLAN), "n_actions", "cell", "record_json")


def canonical_json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


class TrialStore:
    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(str(self.path), timeout=30.0, isolation_level=None,
                                   check_same_thread=False)
        self._db.row_factory = sqlite3.Row
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("PRAGMA foreign_keys=ON")
            self._migrate()
        except sqlite3.DatabaseError as exc:
            self._db.close()
            raise StoreError(f"{self.path}: not a usable trial store: {exc}") from None

    # ---- schema ---------------------------------------------------------------------------

    @property
    def schema_version(self) -> int:
        return int(self._db.execute("PRAGMA user_version").fetchone()[0])

    def _migrate(self) -> None:
        current = self.schema_version
        if current > SCHEMA_VERSION:
            raise StoreError(f"{self.path}: schema version {current} is newer than this software's "
                             f"{SCHEMA_VERSION}; upgrade snp")
        for version, sql in MIGRATIONS:
            if version <= current:
                continue
            with self._lock:
                self._db.execute("BEGIN IMMEDIATE")
                try:
                    # Re-check inside the write lock: another process may have migrated meanwhile.
                    if self.schema_version >= version:
                        self._db.execute("COMMIT")
                        continue
                    for stmt in _statements(sql):
                        self._db.execute(stmt)
                    self._db.execute(f"PRAGMA user_version = {version}")
                    self._db.execute("COMMIT")
                except BaseException:
                    self._db.execute("ROLLBACK")
                    raise

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def __enter__(self) -> TrialStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---- trials ---------------------------------------------------------------------------

    def add_trial(self, rec: TrialRecord, cell: str | None = None) -> None:
        """Insert one trial, committed (durable) on return. Re-adding a trial_id is an error."""
        row = _row(rec, cell)
        sql = f"INSERT INTO trials ({', '.join(COLUMNS)}) VALUES ({', '.join('?' * len(COLUMNS))})"
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.execute(sql, [row[c] for c in COLUMNS])
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise

    def get_trial(self, trial_id: str) -> TrialRecord | None:
        with self._lock:
            r = self._db.execute("SELECT record_json FROM trials WHERE trial_id = ?", (trial_id,)).fetchone()
        return None if r is None else TrialRecord.from_dict(json.loads(r[0]))

    def _where(self, **filters: Any) -> tuple[str, list[Any]]:
        clauses, args = [], []
        for key, value in filters.items():
            if value is None:
                continue
            if key not in COLUMNS:
                raise StoreError(f"unknown trial filter {key!r}")
            if value is NULL:
                clauses.append(f"{key} IS NULL")
            elif isinstance(value, list | tuple | set):
                clauses.append(f"{key} IN ({', '.join('?' * len(value))})")
                args.extend(str(v) if hasattr(v, "value") else v for v in value)
            else:
                clauses.append(f"{key} = ?")
                args.append(value.value if hasattr(value, "value") else value)
        return (" WHERE " + " AND ".join(clauses)) if clauses else "", args

    def trials(self, *, limit: int | None = None, **filters: Any) -> list[TrialRecord]:
        """Trials matching column filters, oldest first, e.g. trials(material="staples", status="ok")."""
        where, args = self._where(**filters)
        sql = f"SELECT record_json FROM trials{where} ORDER BY started_at, rowid"
        if limit is not None:
            sql += f" LIMIT {int(limit)}"
        with self._lock:
            rows = self._db.execute(sql, args).fetchall()
        return [TrialRecord.from_dict(json.loads(r[0])) for r in rows]

    def rows(self, **filters: Any) -> list[dict[str, Any]]:
        """Scalar columns (no record_json) of matching trials, as dicts."""
        where, args = self._where(**filters)
        cols = [c for c in COLUMNS if c != "record_json"]
        with self._lock:
            rows = self._db.execute(f"SELECT {', '.join(cols)} FROM trials{where} ORDER BY started_at, rowid",
                                    args).fetchall()
        return [dict(zip(cols, r, strict=True)) for r in rows]

    def count(self, **filters: Any) -> int:
        where, args = self._where(**filters)
        with self._lock:
            return int(self._db.execute(f"SELECT COUNT(*) FROM trials{where}", args).fetchone()[0])

    def export_csv(self, out: TextIO, **filters: Any) -> int:
        """Write matching trials as CSV (scalar columns + one phase_<name>_s column per phase)."""
        where, args = self._where(**filters)
        cols = [c for c in COLUMNS if c != "record_json"]
        with self._lock:
            rows = self._db.execute(f"SELECT {', '.join(cols)}, record_json FROM trials{where} "
                                    "ORDER BY started_at, rowid", args).fetchall()
        phases: list[str] = []
        parsed = []
        for r in rows:
            rec = json.loads(r["record_json"])
            for p in rec.get("phase_s", {}):
                if p not in phases:
                    phases.append(p)
            parsed.append((r, rec))
        w = csv.writer(out)
        w.writerow([*cols, *(f"phase_{p}_s" for p in phases)])
        for r, rec in parsed:
            ph = rec.get("phase_s", {})
            w.writerow([*("" if r[c] is None else r[c] for c in cols),
                        *("" if p not in ph else f"{ph[p]:.6f}" for p in phases)])
        return len(parsed)

    # ---- experiments ----------------------------------------------------------------------

    def create_experiment(self, name: str, params: dict[str, Any], seed: int, n_planned: int) -> str:
        eid = f"{name}-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}"
        with self._lock:
            self._db.execute(
                "INSERT INTO experiments VALUES (?, ?, ?, ?, ?, ?, 'running', ?)",
                (eid, name, canonical_json(params), int(seed), int(n_planned), time.time(),
                 software_version()))
        return eid

    def find_experiment(self, name: str, params: dict[str, Any], seed: int) -> str | None:
        """The latest experiment with exactly this protocol and seed (to resume it)."""
        with self._lock:
            r = self._db.execute(
                "SELECT experiment_id FROM experiments WHERE name = ? AND params_json = ? AND seed = ? "
                "ORDER BY created_at DESC LIMIT 1", (name, canonical_json(params), int(seed))).fetchone()
        return None if r is None else str(r[0])

    def experiment(self, experiment_id: str) -> ExperimentInfo:
        with self._lock:
            r = self._db.execute("SELECT * FROM experiments WHERE experiment_id = ?", (experiment_id,)).fetchone()
            if r is None:
                raise StoreError(f"no experiment {experiment_id!r}")
            n = self._db.execute("SELECT COUNT(*) FROM trials WHERE experiment_id = ?", (experiment_id,)).fetchone()[0]
        return ExperimentInfo(r["experiment_id"], r["name"], json.loads(r["params_json"]), r["seed"],
                              r["n_planned"], r["created_at"], r["status"], int(n))

    def experiments(self) -> list[ExperimentInfo]:
        with self._lock:
            ids = [r[0] for r in self._db.execute("SELECT experiment_id FROM experiments ORDER BY created_at")]
        return [self.experiment(i) for i in ids]

    def completed_indices(self, experiment_id: str) -> set[int]:
        with self._lock:
            rows = self._db.execute("SELECT trial_index FROM trials WHERE experiment_id = ?",
                                    (experiment_id,)).fetchall()
        return {int(r[0]) for r in rows if r[0] is not None}

    def set_experiment_status(self, experiment_id: str, status: str) -> None:
        with self._lock:
            self._db.execute("UPDATE experiments SET status = ? WHERE experiment_id = ?", (status, experiment_id))


def _statements(sql: str) -> Iterable[str]:
    lines = [ln.split("--", 1)[0] for ln in sql.splitlines()]
    for stmt in "\n".join(lines).split(";"):
        if stmt.strip():
            yield stmt


def _row(rec: TrialRecord, cell: str | None) -> dict[str, Any]:
    d = rec.to_dict()
    row: dict[str, Any] = {c: d.get(c) for c in _SCALARS}
    if row["spread_reached_max"] is not None:
        row["spread_reached_max"] = int(bool(row["spread_reached_max"]))
    plan = d.get("plan") or {}
    for k in _PLAN:
        row[f"plan_{k}"] = plan.get(k)
    row["n_actions"] = len(d.get("actions") or ())
    row["cell"] = cell if cell is not None else (rec.tags.get("cell") if rec.tags else None)
    row["record_json"] = canonical_json(d)
    return row
