"""The trial store: SQLite (WAL), versioned schema, durable per trial.

    from snp_host.store import TrialStore
    store = TrialStore("trials.db")          # creates/migrates
    store.add_trial(record)                  # committed on return (kill -9 safe)
    store.trials(material="staples", method="snp", status="ok") -> list[TrialRecord]
    store.trials(experiment_id=NULL)         # NULL: "IS NULL" (None means no filter)
    store.rows(...) -> list[dict]            # scalar columns
    store.export_csv(file, **filters) -> int
    store.create_experiment(name, params, seed, n_planned) -> experiment_id
    store.find_experiment(name, params, seed) -> experiment_id | None
    store.completed_indices(experiment_id) -> set[int]   # resume
Schema: snp_host.store.schema (MIGRATIONS, SCHEMA_VERSION).
"""

from snp_host.store.filters import NULL
from snp_host.store.schema import SCHEMA_VERSION
from snp_host.store.trials import COLUMNS, ExperimentInfo, StoreError, TrialStore

__all__ = ["COLUMNS", "NULL", "SCHEMA_VERSION", "ExperimentInfo", "StoreError", "TrialStore"]
