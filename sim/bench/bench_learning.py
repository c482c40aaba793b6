"""A station that serves only closed-loop portions, from no mass model, learning as the
service does (a measurement, not a test; figures in docs/results.md, "Session 20").

    python sim/bench/bench_learning.py --material herbs-plastic --portions 16 --target-g 3 \
        --seed 1 --set vibrator.duration_s=0.5 [--json]

Each portion runs on a fresh simulated pile (seeded per portion) through the PickCycle with
one ModelBook that observes every record, as snp_host.service's backend does: the first
portion starts at limits.closed_loop_start_aperture_mm, later ones at the learnt picks'
mass per mm until the SnP model can be fitted, then at that model's aperture. Printed per
portion: where its first pick's aperture came from, what that pick held, the portion's
final mass and actions; then the first half against the second. `--no-learn` is the
baseline on the same piles: a book that learns nothing, so every first pick is at the start
aperture.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
from snp_host.cli.cmd_experiment import parse_overrides
from snp_host.config import load_config
from snp_host.orchestrator import Method, PickCycle, PickRequest
from snp_host.orchestrator.experiments.protocols import trial_seed
from snp_host.orchestrator.experiments.sim_station import make_sim_station
from snp_host.orchestrator.model_book import ModelBook


def run(material: str, portions: int, target_g: float, seed: int,
        overrides: dict[str, Any], learn: bool = True) -> list[dict[str, Any]]:
    cfg = load_config(None, overrides=overrides)
    handle = make_sim_station(material, None, seed, cfg)
    book = ModelBook.for_config(cfg)
    cycle = PickCycle(handle.devices, cfg, models=book)
    rows = []
    try:
        for i in range(portions):
            s = trial_seed(seed, f"learning/{material}", i)
            handle.reset_pile(s)
            rec = cycle.run(PickRequest(method=Method.CLOSED_LOOP, material=material,
                                        target_g=target_g, seed=s))
            if learn:
                book.observe(rec)
            first = rec.actions[0] if rec.actions else None
            rows.append({
                "portion": i, "status": rec.status.value, "source": rec.aperture_source.split(" ")[0],
                "first_aperture_mm": None if first is None else round(first.aperture_mm, 2),
                "first_held_g": None if first is None or first.held_g is None else round(first.held_g, 3),
                "picked_g": None if rec.picked_g is None else round(rec.picked_g, 3),
                "error_g": None if rec.picked_g is None else round(rec.picked_g - target_g, 3),
                "actions": len(rec.actions), "learnt": "first_pick" in rec.extra,
                "model": book.describe().get(f"{material}/snp", "none"),
            })
            print(json.dumps(rows[-1]), flush=True)
    finally:
        if handle.close is not None:
            handle.close()
    return rows


def summary(rows: list[dict[str, Any]], target_g: float) -> dict[str, Any]:
    half = len(rows) // 2

    def part(rs: list[dict[str, Any]]) -> dict[str, Any]:
        ok = [r for r in rs if r["status"] == "ok"]
        first = np.array([abs(r["first_held_g"] - target_g) for r in ok if r["first_held_g"] is not None])
        pe = np.array([abs(r["error_g"]) for r in ok])
        return {"n": len(rs), "ok": len(ok),
                "first_pick_abs_error_g": [round(float(first.mean()), 3), round(float(first.std(ddof=1)), 3)]
                if first.size > 1 else None,
                "pe_g": [round(float(pe.mean()), 3), round(float(pe.std(ddof=1)), 3)] if pe.size > 1 else None,
                "actions": round(float(np.mean([r["actions"] for r in ok])), 2) if ok else None}

    return {"first_half": part(rows[:half]), "second_half": part(rows[half:]),
            "sources": sorted({r["source"] for r in rows})}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--material", default="herbs-plastic")
    ap.add_argument("--portions", type=int, default=16)
    ap.add_argument("--target-g", type=float, default=3.0)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--no-learn", action="store_true",
                    help="the baseline: the book learns nothing, every portion starts alike")
    ap.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    args = ap.parse_args()
    rows = run(args.material, args.portions, args.target_g, args.seed, parse_overrides(args.set),
               not args.no_learn)
    s = summary(rows, args.target_g)
    print(json.dumps(s) if args.json else
          f"first half {s['first_half']}\nsecond half {s['second_half']}\nsources {s['sources']}")


if __name__ == "__main__":
    main()
