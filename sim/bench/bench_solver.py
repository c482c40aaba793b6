"""How many solver iterations a trial's steps use, and what an early-exit residual does
(a measurement, not a test; figures in sim/README.md, "Why an early-exit residual does
not help").

    python sim/bench/bench_solver.py --seed 300 --residual default,1e-4,1 --cache-dir DIR

Each setting runs one trial in this process. pybullet's solver analytics are switched on
by wrapping `pybullet.stepSimulation` (the station sets its engine parameters at every pile
reset, so the wrapper re-asserts them every 50 steps); each step reports, per island, the
iterations it used and the least-squares residual left (squared velocity error in world
units: cm/s with the station's centimetre world).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from typing import Any

import numpy as np
import pybullet as pb
from snp_sim.trial import TrialSpec, run_trial

REASSERT_EVERY_STEPS = 50


def measure(spec: TrialSpec, residual: float | None) -> dict[str, Any]:
    left: list[tuple[int, float]] = []  # (iterations used, residual left) per island
    step = pb.stepSimulation
    n = [0]

    def analysed(*args: Any, **kw: Any) -> Any:
        if n[0] % REASSERT_EVERY_STEPS == 0:
            extra = {} if residual is None else {"solverResidualThreshold": residual}
            pb.setPhysicsEngineParameter(reportSolverAnalytics=1,
                                         physicsClientId=kw.get("physicsClientId", 0), **extra)
        n[0] += 1
        out = step(*args, **kw)
        left.extend((int(i["numIterationsUsed"]), float(i["remainingResidual"])) for i in out or ())
        return out

    pb.stepSimulation = analysed
    try:
        r = run_trial(spec)
    finally:
        pb.stepSimulation = step
    iterations = Counter(used for used, _ in left)
    cap = max(iterations) if iterations else 0
    at_cap = [x for used, x in left if used == cap]
    islands = sum(iterations.values())
    return {"residual": residual, "status": r["status"], "picked_g": r["picked_g"],
            "cpu_s": round(r["timing"]["cpu_s"], 2), "steps": r["timing"]["steps"],
            "islands": islands, "islands_at_cap": iterations[cap], "cap": cap,
            "mean_iterations": round(sum(k * v for k, v in iterations.items()) / max(islands, 1), 1),
            "residual_at_cap_pct_5_25_50_75_95": [float(f"{x:.3g}") for x in
                                                  np.percentile(at_cap, [5, 25, 50, 75, 95])]
            if at_cap else []}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--seed", type=int, default=300)
    ap.add_argument("--material", default="staples")
    ap.add_argument("--method", default="snp")
    ap.add_argument("--residual", default="default,1e-4,1",
                    help="comma-separated thresholds; 'default' leaves pybullet's")
    ap.add_argument("--cache-dir", default=None)
    args = ap.parse_args()
    spec = TrialSpec(material=args.material, method=args.method, seed=args.seed, aperture_mm=40.0,
                     protrusion_mm=10.0 if args.material == "staples" else None,
                     cache_dir=args.cache_dir)
    for item in args.residual.split(","):
        print(json.dumps(measure(spec, None if item == "default" else float(item))), flush=True)


if __name__ == "__main__":
    main()
