"""`snp demo`: the simulated station picking target masses end to end (what `make demo` runs)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from snp_host.cli.registry import Cli


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc


def register(cli: Cli) -> None:
    p = cli.command("demo", "simulated station (pybullet + the real firmware in the emulator) "
                    "picking target masses over Zenoh", _run)
    p.add_argument("--material", default="herbs-plastic",
                   help="herbs-plastic (default), staples, herbs-plain, rocket, parsley")
    p.add_argument("--targets-g", type=_floats, default=(),
                   help="comma-separated target masses in grams (default: four targets "
                        "spread over what the fitted mass model covers)")
    p.add_argument("--method", default="closed_loop", choices=("snp", "gi", "closed_loop"),
                   help="closed_loop (default: SnP, then differential weighing on the board scale "
                        "returns or tops up material), snp (the paper's open-loop pick) or gi")
    p.add_argument("--calibration-mm", type=_floats, default=(20.0, 35.0, 50.0, 65.0),
                   help="apertures of the quick calibration run the mass model is fitted from")
    p.add_argument("--calibration-repeats", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, default=Path("out/demo"))
    p.add_argument("--station-id", default="demo")
    p.add_argument("--endpoint", default="tcp/127.0.0.1:7447",
                   help="Zenoh endpoint the station listens on (loopback by default)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--seed-dataset", type=Path, default=None,
                   help="trials (JSON lines) the mass model starts from; default: the shipped "
                        "sim/snp_sim/data/seed-<material>.jsonl when present")
    p.add_argument("--write-seed", metavar="REPEATS", type=int, default=0,
                   help="instead of the demo: regenerate the shipped seed dataset with REPEATS "
                        "simulated SnP trials per calibration aperture")


def _run(args: argparse.Namespace) -> int:
    from snp_sim.demo import DemoOptions, run_demo, seed_path, write_seed_dataset

    from snp_host.service.arm import shorten_switch_interval

    # The co-simulation steps pybullet, which holds the GIL, beside the device link's and
    # Zenoh's threads: a short switch interval keeps them prompt (docs/zenoh.md, "Stop latency").
    shorten_switch_interval()

    if args.calibration_repeats < 0:
        raise ValueError("--calibration-repeats must be >= 0")
    if args.write_seed:
        path = args.seed_dataset or seed_path(args.material)
        n = write_seed_dataset(args.material, args.calibration_mm, args.write_seed, args.seed, path)
        print(f"wrote {n} trials to {path}")
        return 0
    seed_file = args.seed_dataset or seed_path(args.material)
    if args.seed_dataset is not None and not seed_file.is_file():
        raise ValueError(f"seed dataset {seed_file} not found")
    opts = DemoOptions(material=args.material, targets_g=args.targets_g, method=args.method,
                       calibration_apertures_mm=args.calibration_mm,
                       calibration_repeats=args.calibration_repeats, seed=args.seed,
                       out_dir=args.out, station_id=args.station_id, endpoint=args.endpoint,
                       seed_dataset=seed_file if seed_file.is_file() else None)
    say = (lambda _msg: None) if args.json else (lambda msg: print(msg, flush=True))
    result = run_demo(opts, say)
    summary = result.summary()
    if args.json:
        print(json.dumps(summary))
    else:
        pe = summary["pe_g"]
        sd = summary["pe_sd_g"]
        print(f"summary: {summary['ok']}/{summary['portions']} portions ok; "
              f"PE {pe:.2f} ± {sd or 0:.2f} g; " if pe is not None else "summary: no portion weighed; ",
              end="")
        if summary["picked_mean_g"] is not None:
            print(f"picked {summary['picked_mean_g']:.2f} ± {summary['picked_sd_g'] or 0:.2f} g; ",
                  end="")
        print(f"{summary['actions_mean']:.1f} actions per portion; published == stored: "
              f"{summary['published_match']}; {summary['wall_s']} s")
        print(f"outputs (summary.json, portions.png, overlays/, trials.db) in {result.out_dir}")
    return 0 if summary["ok"] == summary["portions"] and summary["published_match"] else 1
