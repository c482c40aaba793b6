"""Simulator benchmarks (measurements, not tests). Figures go to sim/README.md.

    python sim/bench/bench_sim.py breakdown --trials 5           # trial time breakdown
    python sim/bench/bench_sim.py compare --trials 12 --jobs 2   # fast vs accurate physics
    python sim/bench/bench_sim.py freeze --trials 12 --jobs 2    # freezing on vs off
    python sim/bench/bench_sim.py tangle --trials 12 --jobs 2    # l = 0 vs l = 10 dragging
    python sim/bench/bench_sim.py converge --trials 16 --seed 300 --presets accurate30,accurate240
                                                       # each preset against --reference, same piles
    python sim/bench/bench_sim.py vibration --trials 12 --method fp   # shaking at pile vs trial step
    python sim/bench/bench_sim.py sweep --trials 8 --apertures 20,40,60 --plate-widths 20,40
                                                       # direct FP picks: mass against aperture

Times are CPU seconds of the trial's process (the machine is shared; wall time varies).
"""

from __future__ import annotations

import argparse
import json
import statistics
from dataclasses import replace

from snp_sim.trial import TrialSpec, run_trials


def _picked(rs: list[dict]) -> list[float]:
    return [r["picked_g"] for r in rs if r["picked_g"] is not None]


def _summ(xs: list[float]) -> str:
    if not xs:
        return "n=0"
    sd = statistics.stdev(xs) if len(xs) > 1 else 0.0
    return f"n={len(xs)} mean {statistics.fmean(xs):.3f} s.d. {sd:.3f}"


def _ks(a: list[float], b: list[float]) -> float:
    """Two-sample Kolmogorov-Smirnov statistic D (no scipy needed)."""
    pts = sorted(set(a) | set(b))
    return max(abs(sum(x <= p for x in a) / len(a) - sum(x <= p for x in b) / len(b))
               for p in pts) if a and b else float("nan")


def breakdown(args: argparse.Namespace) -> None:
    base = TrialSpec(material="staples", method=args.method, protrusion_mm=10.0,
                     aperture_mm=40.0, cache_dir=args.cache_dir, config_path=args.config)
    specs = [replace(base, seed=args.seed + k) for k in range(args.trials)]
    rs = run_trials(specs, args.jobs)
    for r in rs:
        t = r["timing"]
        print(json.dumps({"seed": r["spec"]["seed"], "status": r["status"],
                          "picked_g": r["picked_g"], "cpu_s": round(t["cpu_s"], 2),
                          "pile_generate_wall_s": round(t["pile_generate_wall_s"], 2),
                          "sim_s": round(t["sim_s"], 2), "steps": t["steps"],
                          "step_wall_s": round(t["step_wall_s"], 2),
                          "phase_s": {k: round(v, 3) for k, v in r["phase_s"].items()}}))
    print("cpu per trial:", _summ([r["timing"]["cpu_s"] for r in rs]))


def _pair(args: argparse.Namespace, a: TrialSpec, b: TrialSpec, label_a: str,
          label_b: str) -> None:
    seeds = range(args.seed, args.seed + args.trials)
    ra = run_trials([replace(a, seed=s) for s in seeds], args.jobs)
    rb = run_trials([replace(b, seed=s) for s in seeds], args.jobs)
    pa, pb = _picked(ra), _picked(rb)
    print(f"{label_a}: picked {_summ(pa)} g; cpu {_summ([r['timing']['cpu_s'] for r in ra])} s")
    print(f"{label_b}: picked {_summ(pb)} g; cpu {_summ([r['timing']['cpu_s'] for r in rb])} s")
    print(f"KS D = {_ks(pa, pb):.3f} (n = {len(pa)}, {len(pb)})")
    for key in ("lifted", "dragged", "between_plates"):
        print(f"  items {key}: {label_a} {_summ([r['items'][key] for r in ra])}; "
              f"{label_b} {_summ([r['items'][key] for r in rb])}")


def compare(args: argparse.Namespace) -> None:
    base = TrialSpec(material="staples", method=args.method, protrusion_mm=10.0,
                     cache_dir=args.cache_dir)
    _pair(args, replace(base, physics=args.physics), replace(base, physics="accurate"),
          args.physics, "accurate")


def freeze(args: argparse.Namespace) -> None:
    base = TrialSpec(material="staples", method=args.method, protrusion_mm=10.0,
                     cache_dir=args.cache_dir)
    _pair(args, base, replace(base, freeze=False), "freeze", "no-freeze")


def converge(args: argparse.Namespace) -> None:
    """`--reference` (the accurate default) against each of `--presets` on the same piles,
    with every pick printed so runs can be pooled."""
    staples = args.material == "staples"
    base = TrialSpec(material=args.material, method=args.method,
                     protrusion_mm=10.0 if staples else None, aperture_mm=40.0,
                     cache_dir=args.cache_dir, config_path=args.config)
    seeds = range(args.seed, args.seed + args.trials)
    ref_name = args.reference
    names = [ref_name, *[p for p in args.presets.split(",") if p and p != ref_name]]
    runs = {n: run_trials([replace(base, physics=n, seed=s) for s in seeds], args.jobs)
            for n in names}
    for n, rs in runs.items():
        print(json.dumps({"preset": n, "status": [r["status"] for r in rs],
                          "picked_g": [r["picked_g"] for r in rs],
                          "lifted": [r["items"]["lifted"] for r in rs],
                          "dragged": [r["items"]["dragged"] for r in rs],
                          "lost": [r["items"]["lost"] for r in rs],
                          "cpu_s": [round(r["timing"]["cpu_s"], 2) for r in rs]}))
    ref = _picked(runs[ref_name])
    for n, rs in runs.items():
        p = _picked(rs)
        print(f"{n}: picked {_summ(p)} g; lifted {_summ([r['items']['lifted'] for r in rs])}; "
              f"cpu {_summ([r['timing']['cpu_s'] for r in rs])} s; KS D vs {ref_name} "
              f"{_ks(p, ref):.3f}; items lost {sum(r['items']['lost'] for r in rs)}")


def _direct(job: tuple[float, float, int]) -> tuple[float, float, int, float, int, int]:
    from snp_sim.bodies import GripperGeometry
    from snp_sim.direct import DirectPick, direct_pick

    width_mm, aperture_mm, seed = job
    d, _ = direct_pick("staples", seed, DirectPick(aperture_mm=aperture_mm), protrusion_mm=10.0,
                       gripper=GripperGeometry(plate_width_mm=width_mm))
    return width_mm, aperture_mm, seed, d.lifted_mass_g, d.items_lifted, d.items_dragged


def sweep(args: argparse.Namespace) -> None:
    """Direct FP picks at the container centre (snp_sim.direct), staples l = 10: the true
    lifted mass per aperture and plate width, and the least-squares slope (g/mm)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    widths = [float(v) for v in args.plate_widths.split(",")]
    apertures = [float(v) for v in args.apertures.split(",")]
    jobs = [(pw, w, args.seed + k) for pw in widths for w in apertures for k in range(args.trials)]
    with ProcessPoolExecutor(args.jobs, mp_context=mp.get_context("spawn")) as pool:
        rows = list(pool.map(_direct, jobs))
    for pw in widths:
        xs, ys = [], []
        for w in apertures:
            cell = [r for r in rows if r[0] == pw and r[1] == w]
            m = [r[3] for r in cell]
            xs += [w] * len(m)
            ys += m
            print(f"plate {pw:g} mm, w {w:g} mm: lifted {_summ(m)} g; items "
                  f"{_summ([r[4] for r in cell])}; dragged {_summ([r[5] for r in cell])}")
        slope = statistics.linear_regression(xs, ys).slope if len(apertures) > 1 else 0.0
        print(f"plate {pw:g} mm: slope {slope:+.4f} g/mm over {len(ys)} picks")


def vibration(args: argparse.Namespace) -> None:
    base = TrialSpec(material="staples", method=args.method, protrusion_mm=10.0,
                     cache_dir=args.cache_dir)
    _pair(args, base, replace(base, vibrate_at_pile_physics=False), "shake-pile-step",
          "shake-trial-step")


def tangle(args: argparse.Namespace) -> None:
    base = TrialSpec(material="staples", method=args.method, protrusion_mm=10.0)
    _pair(args, replace(base, protrusion_mm=0.0), base, "l=0", "l=10")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("what", choices=["breakdown", "compare", "freeze", "tangle", "converge",
                                     "sweep", "vibration"])
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--seed", type=int, default=100)
    ap.add_argument("--method", default="snp")
    ap.add_argument("--material", default="staples", help="converge: the material (staples: l = 10)")
    ap.add_argument("--cache-dir", default=None)
    ap.add_argument("--config", default=None, help="breakdown, converge: station TOML (default: shipped)")
    ap.add_argument("--physics", default="fast", help="preset compared with accurate")
    ap.add_argument("--presets", default="accurate30,accurate240", help="converge: presets to compare")
    ap.add_argument("--reference", default="accurate", help="converge: the preset compared against")
    ap.add_argument("--apertures", default="20,40,60", help="sweep: apertures (mm)")
    ap.add_argument("--plate-widths", default="20,40", help="sweep: plate widths (mm)")
    args = ap.parse_args()
    {"breakdown": breakdown, "compare": compare, "freeze": freeze, "tangle": tangle,
     "converge": converge, "sweep": sweep, "vibration": vibration}[args.what](args)


if __name__ == "__main__":
    main()
