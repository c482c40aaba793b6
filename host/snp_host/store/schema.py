"""The trial store's schema and its migrations (PRAGMA user_version = schema version).

Each migration runs once, in order, in its own transaction. Never edit a released
migration: append a new one. Documented in docs/results.md ("Trial store schema").

trials: one row per TrialRecord. Scalar columns for querying and CSV; `record_json` holds
the whole record (plan, actions, phase timings, pile state, tags, backend diagnostics),
so nothing is lost when a column is missing. experiments: one row per experiment run;
trials of an experiment are unique by (experiment_id, trial_index), which is what
resumption relies on.
"""

from __future__ import annotations

MIGRATIONS: list[tuple[int, str]] = [
    (1, """
CREATE TABLE experiments (
    experiment_id    TEXT PRIMARY KEY,
    name             TEXT NOT NULL,          -- h1 | h2 | h3 | closed-loop | ...
    params_json      TEXT NOT NULL,          -- protocol parameters (canonical JSON)
    seed             INTEGER NOT NULL,
    n_planned        INTEGER NOT NULL,
    created_at       REAL NOT NULL,          -- unix time
    status           TEXT NOT NULL,          -- running | done | interrupted
    software_version TEXT NOT NULL
);
CREATE INDEX experiments_by_name ON experiments(name, params_json, seed);
CREATE TABLE trials (
    trial_id            TEXT PRIMARY KEY,
    experiment_id       TEXT REFERENCES experiments(experiment_id),
    trial_index         INTEGER,
    status              TEXT NOT NULL,
    method              TEXT NOT NULL,       -- fp | gi | snp | closed_loop
    material            TEXT NOT NULL,
    protrusion_mm       REAL,
    target_g            REAL,
    aperture_mm         REAL,                -- commanded pick aperture
    aperture_source     TEXT,
    predicted_g         REAL,
    predicted_sd_g      REAL,
    plan_x_mm           REAL,
    plan_y_mm           REAL,
    plan_yaw_deg        REAL,
    plan_spread_yaw_deg REAL,
    plan_tip_z_mm       REAL,
    plan_top_z_mm       REAL,
    plan_score          REAL,
    aperture_reached_mm REAL,
    spread_max_mm       REAL,
    spread_reached_max  INTEGER,
    grasp_final_mm      REAL,
    pile_before_g       REAL,
    pile_after_g        REAL,
    held_g              REAL,
    tray_before_g       REAL,
    tray_after_g        REAL,
    picked_g            REAL,
    n_actions           INTEGER,
    error               TEXT,
    started_at          REAL,
    wall_s              REAL,
    seed                INTEGER,
    overlay_path        TEXT,
    firmware_version    TEXT,
    software_version    TEXT,
    record_json         TEXT NOT NULL,
    UNIQUE (experiment_id, trial_index)
);
CREATE INDEX trials_by_material ON trials(material, method, status);
"""),
    (2, """
-- The experiment cell a trial belongs to (e.g. "h2/l=10/fp"), for grouping in tables.
ALTER TABLE trials ADD COLUMN cell TEXT;
CREATE INDEX trials_by_cell ON trials(experiment_id, cell);
"""),
    (3, """
-- Where the guarded descent ended (plates landed on material above the insertion depth).
ALTER TABLE trials ADD COLUMN tip_z_reached_mm REAL;
"""),
]

SCHEMA_VERSION = MIGRATIONS[-1][0]
