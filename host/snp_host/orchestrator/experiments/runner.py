"""Run an experiment: phases of trial specs on stations, stored as they finish, then tables.

Resumption: the experiment is identified in the store by (name, protocol parameters but
the repetitions per cell, config, factory, seed). Running it again skips every trial index
already stored, so a run killed at any moment continues where it stopped, and a run asked
again with more trials per cell adds only the new repetitions; the tables and fits are
built from the store's trials of the requested repetitions. Under another config (hash) a new
experiment starts, with a warning naming the stored one.
Parallelism: `jobs` > 1 runs trials in worker processes started with the spawn method
(pybullet and threads do not survive fork); the parent is the only store writer.
"""

from __future__ import annotations

import hashlib
import json
import logging
import threading
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from snp_host.config import StationConfig, load_config
from snp_host.interfaces import NullTelemetry, Telemetry
from snp_host.model import FitError, fit_model, samples_from_trials
from snp_host.orchestrator.experiments import analysis
from snp_host.orchestrator.experiments.protocols import EXPERIMENTS, Protocol, TrialSpec
from snp_host.orchestrator.experiments.worker import (
    DEFAULT_FACTORY,
    TrialRunner,
    init_worker,
    run_in_worker,
)
from snp_host.orchestrator.records import TrialRecord
from snp_host.store import TrialStore
from snp_host.store.trials import canonical_json

log = logging.getLogger(__name__)


class ExperimentStopped(Exception):
    pass


@dataclass(frozen=True)
class ExperimentResult:
    experiment_id: str
    name: str
    out_dir: Path
    tables_md: Path
    tables_csv: list[Path]
    plots: list[Path]
    n_trials: int
    n_ok: int
    n_run_now: int           # trials run by this call (the rest were resumed from the store)
    wall_s: float
    summary: dict[str, Any]


def _config_hash(cfg: StationConfig) -> str:
    d = cfg.to_dict()
    d.pop("source", None)
    return hashlib.sha1(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()[:12]


def _find_or_create(st: TrialStore, name: str, params: dict[str, Any], seed: int) -> str:
    """The experiment to resume, or a new one. A run of the same protocol and seed under
    another station config is not resumed (its trials were made on other physics or limits),
    but the operator is told, since a setting added by a newer version changes the config's
    hash too and the same command then starts from scratch."""
    eid = st.find_experiment(name, params, seed)
    if eid is not None:
        return eid
    same = canonical_json({k: v for k, v in params.items() if k != "config"})
    for e in reversed(st.experiments()):
        if (e.name == name and e.seed == seed
                and canonical_json({k: v for k, v in e.params.items() if k != "config"}) == same):
            log.warning("experiment %s has this protocol and seed but station config %s (now %s): "
                        "not resumed, a new experiment starts; run the version and config it was "
                        "made with to resume it or regenerate its report",
                        e.experiment_id, e.params.get("config"), params.get("config"))
            break
    return st.create_experiment(name, params, seed, 0)


def _fit_all(proto: Protocol, store: TrialStore, eid: str,
             planned: set[int]) -> tuple[dict[str, Any], dict[str, str]]:
    models: dict[str, Any] = {}
    desc: dict[str, str] = {}
    for key, (kind, mats, method) in proto.fits.items():
        recs = store.trials(experiment_id=eid, material=mats, method=method, status="ok")
        # Training picks of the requested repetitions only (an earlier, larger run's extra
        # repetitions stay stored but do not enter this run's fits).
        recs = [r for r in recs if r.target_g is None and r.trial_index in planned]
        model, desc[key] = fit_described(kind, recs)
        if model is not None:
            models[key] = model
    return models, desc


def fit_described(kind: str, recs: list[TrialRecord]) -> tuple[Any, str]:
    """The model of `kind` fitted to these training picks and its description for the fits
    table, or None and why it could not be fitted."""
    try:
        model = fit_model(kind, samples_from_trials(recs))
    except FitError as exc:
        return None, f"not fitted: {exc}"
    return model, model.describe()


class _Progress:
    def __init__(self, enabled: bool, title: str) -> None:
        self.enabled = enabled
        self._p: Any = None
        self._task: Any = None
        self.title = title

    def __enter__(self) -> _Progress:
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self._p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                               TimeRemainingColumn())
            self._p.start()
        return self

    def phase(self, name: str, total: int, done: int) -> None:
        if self._p is not None:
            self._task = self._p.add_task(f"{self.title} {name}", total=total, completed=done)

    def advance(self) -> None:
        if self._p is not None and self._task is not None:
            self._p.advance(self._task)

    def __exit__(self, *exc: object) -> None:
        if self._p is not None:
            self._p.stop()


def run_experiment(name: str, store: TrialStore | str | Path, out_dir: str | Path, *, trials: int,
                   jobs: int = 1, seed: int = 0, config: StationConfig | None = None,
                   factory: str = DEFAULT_FACTORY, progress: bool = False,
                   stop_event: threading.Event | None = None, telemetry: Telemetry | None = None,
                   protocol_kwargs: dict[str, Any] | None = None,
                   on_experiment_id: Any = None) -> ExperimentResult:
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r} (known: {', '.join(EXPERIMENTS)})")
    if trials < 1 or jobs < 1:
        raise ValueError("trials and jobs must be >= 1")
    t0 = time.perf_counter()
    cfg = config or load_config(None)
    own_store = not isinstance(store, TrialStore)
    st = TrialStore(store) if own_store else store
    tel = telemetry or NullTelemetry()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    proto = EXPERIMENTS[name](trials, seed, **(protocol_kwargs or {}))
    params = {**proto.identity(), "config": _config_hash(cfg), "factory": factory}
    eid = _find_or_create(st, name, params, seed)
    if on_experiment_id is not None:
        on_experiment_id(eid)
    st.set_experiment_status(eid, "running")
    n_now = 0
    planned: set[int] = set()
    skipped: list[str] = []
    pool: ProcessPoolExecutor | None = None
    runner: TrialRunner | None = None
    try:
        with _Progress(progress, name) as bar:
            models: dict[str, Any] = {}
            phases = proto.iter_phases(models)
            while True:
                try:
                    phase = next(phases)
                except StopIteration:
                    break
                except ValueError as exc:  # e.g. no training fit can be inverted: report it
                    skipped.append(str(exc))
                    break
                done = st.completed_indices(eid)
                planned.update(s.index for s in phase.specs)
                todo = [s for s in phase.specs if s.index not in done]
                bar.phase(phase.name, len(phase.specs), len(phase.specs) - len(todo))
                if todo and jobs > 1 and pool is None:
                    import multiprocessing as mp

                    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=mp.get_context("spawn"),
                                               initializer=init_worker, initargs=(cfg, factory))
                if todo and jobs == 1 and runner is None:
                    runner = TrialRunner(cfg, factory)
                n_now += _run_phase(todo, eid, models, st, pool, runner, bar, stop_event, tel, name)
                models.update(_fit_all(proto, st, eid, planned)[0])
    except (ExperimentStopped, KeyboardInterrupt):
        st.set_experiment_status(eid, "interrupted")
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
        if runner is not None:
            runner.close()
    st.set_experiment_status(eid, "done")
    res = _report(name, proto, st, eid, out, n_now, time.perf_counter() - t0, skipped, planned)
    tel.publish("experiment", {"experiment_id": eid, "name": name, "state": "done",
                               "done": res.n_trials, "total": res.n_trials})
    if own_store:
        st.close()
    return res


def _run_phase(todo: list[TrialSpec], eid: str, models: dict[str, Any], st: TrialStore,
               pool: ProcessPoolExecutor | None, runner: TrialRunner | None, bar: _Progress,
               stop_event: threading.Event | None, tel: Telemetry, name: str) -> int:
    n = 0

    def store(d: dict[str, Any], spec: TrialSpec) -> None:
        nonlocal n
        rec = TrialRecord.from_dict(d)
        st.add_trial(rec, spec.cell)
        n += 1
        bar.advance()
        tel.publish("experiment", {"experiment_id": eid, "name": name, "state": "running",
                                   "done": n, "total": len(todo)})

    def model_for(spec: TrialSpec) -> Any:
        if spec.model_key is None:
            return None
        if spec.model_key not in models:
            raise FitError(f"model {spec.model_key} could not be fitted from the training phase")
        return models[spec.model_key]

    if pool is None:
        assert runner is not None or not todo
        for spec in todo:
            if stop_event is not None and stop_event.is_set():
                raise ExperimentStopped(eid)
            assert runner is not None
            store(runner.run(spec, eid, model_for(spec)), spec)
        return n
    pending: dict[Future[dict[str, Any]], TrialSpec] = {}
    queue = list(todo)
    max_inflight = 2 * pool._max_workers  # keep the queue short so a stop is prompt
    while queue or pending:
        while queue and len(pending) < max_inflight:
            spec = queue.pop(0)
            pending[pool.submit(run_in_worker, spec, eid, model_for(spec))] = spec
        finished, _ = wait(pending, timeout=0.5, return_when=FIRST_COMPLETED)
        for f in finished:
            store(f.result(), pending.pop(f))
        if stop_event is not None and stop_event.is_set():
            # Queued trials are dropped; those already running finish and are kept.
            for f in [f for f in pending if not f.cancel()]:
                store(f.result(), pending[f])
            raise ExperimentStopped(eid)
    return n


def _report(name: str, proto: Protocol, st: TrialStore, eid: str, out: Path, n_now: int,
            wall_s: float, skipped: list[str], planned: set[int]) -> ExperimentResult:
    recs = [r for r in st.trials(experiment_id=eid) if r.trial_index in planned]
    _, fits = _fit_all(proto, st, eid, planned)
    an = analysis.analyse(name, recs, out, fits)
    tp = analysis.throughput(recs)
    for reason in skipped:
        an.tables[0].notes.append(f"later phase not run: {reason}")
    head = (f"# Experiment {name} ({eid})\n\n{len(recs)} trials ({int(tp['ok'])} ok), "
            f"median {tp['median_wall_s']:.2f} s wall per trial; protocol {json.dumps(proto.params)}\n\n")
    md, csvs = analysis.write_report(an, out, name.replace("-", "_"), head)
    return ExperimentResult(eid, name, out, md, csvs, an.plots, len(recs), int(tp["ok"]), n_now, wall_s,
                            {**an.summary, "throughput": tp})


def start_experiment(name: str, store_path: str | Path, out_dir: str | Path, **kwargs: Any
                     ) -> tuple[str, threading.Thread, threading.Event]:
    """Run an experiment in a background thread; returns (experiment_id, thread, stop_event) once
    the id is known. The thread opens its own store connection."""
    stop = threading.Event()
    got = threading.Event()
    box: dict[str, Any] = {}

    def set_id(eid: str) -> None:
        box["id"] = eid
        got.set()

    def body() -> None:
        try:
            run_experiment(name, store_path, out_dir, stop_event=stop, on_experiment_id=set_id, **kwargs)
        except ExperimentStopped:
            pass
        except BaseException as exc:  # reported to the caller through the box
            box["error"] = exc
            got.set()

    th = threading.Thread(target=body, name=f"experiment-{name}", daemon=True)
    th.start()
    got.wait()
    if "error" in box:
        raise box["error"]
    return box["id"], th, stop
