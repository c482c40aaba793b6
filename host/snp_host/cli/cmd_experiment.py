"""`snp experiment h1|h2|h3|closed-loop`: the paper's protocols on the simulated station."""

from __future__ import annotations

import argparse
import sys

from snp_host.cli.registry import Cli

NAMES = ("h1", "h2", "h3", "closed-loop")
# The --param keys of each protocol (its keyword arguments but those with flags of their
# own); listed here so `--help` does not import numpy. tests/orchestrator/test_cli_params.py
# checks them against the protocol functions.
PARAMS = {"h1": ("apertures",), "h2": ("lengths", "aperture_mm"),
          "h3": ("fractions", "train", "rows", "protrusion"),
          "closed-loop": ("fractions", "targets", "train_apertures", "targets_from")}
FLAGGED = ("train_trials", "material")


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from snp_host.config import load_config
    from snp_host.orchestrator.experiments.runner import run_experiment

    cfg = load_config(args.config, overrides=parse_overrides(args.set))
    out = Path(args.out)
    db = args.db or str(out / "trials.db")
    kwargs = {}
    if args.train_trials is not None and args.name in ("h3", "closed-loop"):
        kwargs["train_trials"] = args.train_trials
    if args.material and args.name == "closed-loop":
        kwargs["material"] = args.material
    import json

    for kv in args.param:
        key, sep, value = kv.partition("=")
        if not sep:
            raise ValueError(f"--param expects KEY=JSON, got {kv!r}")
        try:
            v = json.loads(value)
        except json.JSONDecodeError as exc:
            raise ValueError(f"--param {key}: not JSON: {exc}") from None
        kwargs[key] = tuple(v) if isinstance(v, list) else v
    import multiprocessing
    import os
    import signal
    import threading

    from snp_host.orchestrator.experiments.runner import ExperimentStopped

    stop = threading.Event()

    def _term(signum: int, frame: object) -> None:
        # An exception raised here lands wherever the main thread is, and inside the worker
        # pool's shutdown it left the process hanging for ever: the first signal only asks for
        # a stop (trials under way finish and are stored), a second one ends it at once, like
        # a kill -9, which loses no committed trial either.
        if not stop.is_set():
            stop.set()
            return
        for child in multiprocessing.active_children():
            child.kill()
        os._exit(130)

    signal.signal(signal.SIGTERM, _term)
    signal.signal(signal.SIGINT, _term)
    try:
        res = run_experiment(args.name, db, out, trials=args.trials, jobs=args.jobs, seed=args.seed,
                             config=cfg, factory=args.factory, progress=not args.quiet,
                             stop_event=stop, protocol_kwargs=kwargs)
    except ExperimentStopped as exc:
        print(f"snp: experiment {exc} stopped; its stored trials are kept, and the same command "
              "resumes it", file=sys.stderr)
        return 130
    tp = res.summary["throughput"]
    print(f"{res.name} {res.experiment_id}: {res.n_trials} trials ({res.n_ok} ok, {res.n_run_now} run now) "
          f"in {res.wall_s:.0f} s; median {tp['median_wall_s']:.2f} s/trial")
    print(f"tables: {res.tables_md}  plots: {', '.join(str(p) for p in res.plots)}")
    print(res.tables_md.read_text())
    return 0


def parse_overrides(items: list[str]) -> dict[str, object]:
    """`--set KEY=VALUE` items as load_config overrides (numbers and booleans parsed)."""
    overrides = {}
    for kv in items:
        key, sep, value = kv.partition("=")
        if not sep:
            raise ValueError(f"--set expects KEY=VALUE, got {kv!r}")
        overrides[key] = _num(value)
    return overrides


def _num(v: str) -> object:
    for cast in (int, float):
        try:
            return cast(v)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(v.lower(), v)


def _pool(args: argparse.Namespace) -> int:
    from snp_host.orchestrator.experiments.pool import pool_experiments

    md, sources = pool_experiments(args.protocol, args.db, args.out)
    print(f"{args.protocol} pooled over {len(sources)} runs "
          f"({sum(s.n_trials for s in sources)} trials): {md}")
    print(md.read_text())
    return 0


def register(cli: Cli) -> None:
    p = cli.subcommand("experiment", "pool", "one report over replications stored in several trial stores",
                       _pool)
    p.add_argument("protocol", choices=NAMES, help="the protocol the runs share")
    p.add_argument("--db", action="append", required=True, metavar="STORE[#EXPERIMENT_ID]",
                   help="a run's trial store (twice or more); #ID picks one of several runs in it")
    p.add_argument("--out", required=True, help="output directory (not one of the runs' own)")
    for name in NAMES:
        p = cli.subcommand("experiment", name, f"run the {name} protocol on the simulated station", _run,
                           group_help="the paper's experiments (and the closed loop) in simulation")
        p.set_defaults(name=name)
        p.add_argument("--trials", type=int, default=20, help="trials per cell (default 20)")
        p.add_argument("--train-trials", type=int, default=None, help="h3/closed-loop: training trials per cell")
        p.add_argument("--jobs", type=int, default=1, help="worker processes (spawned)")
        p.add_argument("--seed", type=int, default=0)
        p.add_argument("--out", required=True, help="output directory (tables, plots, trials.db)")
        p.add_argument("--db", default=None, help="trial store (default OUT/trials.db)")
        p.add_argument("--config", default=None, help="station config TOML (default: shipped)")
        p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                       help="override a config value, e.g. --set vibrator.duration_s=1")
        p.add_argument("--param", action="append", default=[], metavar="KEY=JSON",
                       help=f"protocol parameter ({', '.join(PARAMS[name])}), e.g. "
                            + {"h1": "--param 'apertures=[20,40]'", "h2": "--param 'lengths=[6,10]'",
                               "h3": "--param 'fractions=[0.3,0.7]'",
                               "closed-loop": "--param 'targets_from=\"snp\"'"}[name])
        p.add_argument("--factory", default="snp_host.orchestrator.experiments.sim_station:make_sim_station",
                       help="station factory module:function")
        if name == "closed-loop":
            p.add_argument("--material", default=None, help="material (default staples)")
        else:
            p.set_defaults(material=None)
        p.add_argument("--quiet", action="store_true", help="no progress bar")
