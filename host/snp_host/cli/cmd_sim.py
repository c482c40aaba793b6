"""`snp sim trial` and `snp sim render`: the pybullet station from the command line."""

from __future__ import annotations

import argparse
import json
import statistics

from snp_host.cli.registry import Cli

MATERIALS = ["staples", "herbs-plastic", "herbs-plain", "rocket", "parsley"]


def _trial(args: argparse.Namespace) -> int:
    from snp_sim.trial import TrialSpec, run_trials

    if args.trials < 1 or args.jobs < 1:
        raise ValueError("--trials and --jobs must be >= 1")
    specs = [TrialSpec(material=args.material, method=args.method, seed=args.seed + k,
                       protrusion_mm=args.protrusion_mm, aperture_mm=args.aperture_mm,
                       physics=args.physics, config_path=args.config,
                       cache_dir=args.cache_dir, freeze=not args.no_freeze)
             for k in range(args.trials)]
    results = run_trials(specs, args.jobs)
    picked = [r["picked_g"] for r in results if r["picked_g"] is not None]
    if args.json:
        if len(results) == 1:
            print(json.dumps(results[0], default=str))
        else:
            summary = {"n": len(picked), "mean_g": statistics.fmean(picked) if picked else None,
                       "sd_g": statistics.stdev(picked) if len(picked) > 1 else None}
            print(json.dumps({"trials": results, "summary": summary}, default=str))
        return 0
    for r in results:
        t, it = r["timing"], r["items"]
        picked_s = "-" if r["picked_g"] is None else f"{r['picked_g']:.2f} g"
        print(f"seed {r['spec']['seed']}: {r['status']} picked {picked_s}; items lifted "
              f"{it['lifted']}, between plates {it['between_plates']}, dragged {it['dragged']}, "
              f"in tray {it['in_tray']}; wall {t['wall_s']:.2f} s (cpu {t['cpu_s']:.2f} s), "
              f"sim {t['sim_s']:.2f} s" + (f" [{r['error']}]" if r["error"] else ""))
        if len(results) == 1:
            plan = r["plan"] or {}
            print("plan: " + ", ".join(f"{k}={v:.1f}" if isinstance(v, float) else f"{k}={v}"
                                       for k, v in plan.items() if k in (
                                           "x_mm", "y_mm", "yaw_deg", "tip_z_mm",
                                           "spread_yaw_deg")))
            print("phases: " + ", ".join(f"{k} {v:.2f}s" for k, v in r["phase_s"].items()))
    if len(picked) > 1:
        print(f"picked: n={len(picked)} mean {statistics.fmean(picked):.2f} g, "
              f"s.d. {statistics.stdev(picked):.2f} g")
    return 0


def _render(args: argparse.Namespace) -> int:
    import cv2
    import numpy as np
    from snp_sim.camera import sim_camera
    from snp_sim.devices import sim_station
    from snp_sim.settings import preset

    from snp_host.config import load_config

    # The station the trials run on (layout, pile mass, camera resolution from the config).
    cfg = load_config(args.config)
    with sim_station(args.material, args.protrusion_mm, args.seed, cfg, preset(args.physics)) as st:
        frame = sim_camera(st, cfg.camera, seed=args.seed, rgb=args.rgb is not None).capture()
    if not cv2.imwrite(args.out, frame.depth_mm):
        raise OSError(f"could not write {args.out}")
    if args.rgb is not None and frame.rgb is not None:
        if not cv2.imwrite(args.rgb, cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)):
            raise OSError(f"could not write {args.rgb}")
    valid = frame.depth_mm[frame.depth_mm > 0]
    height = frame.surface_mm - valid.astype(np.float64)
    print(f"{args.out}: {frame.intrinsics.width}x{frame.intrinsics.height} uint16 mm, surface "
          f"{frame.surface_mm:.0f} mm, max height {height.max():.1f} mm")
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--material", choices=MATERIALS, default="staples")
    p.add_argument("--protrusion-mm", type=float, default=None,
                   help="staple leg / herb branch length (default: the material's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--physics", default="accurate",
                   choices=["fast", "fast30", "medium", "accurate", "accurate30", "accurate120", "si",
                            "soft", "soft240", "flex", "flex240"],
                   help="accurate (default): a converged grasp (sim/README.md); accurate30: the "
                        "default until session 7; fast lifts fewer items; soft: compliant "
                        "staples, not converged in iterations; flex: flexible herb stems")


def register(cli: Cli) -> None:
    p = cli.subcommand("sim", "trial", "run pick trials on the simulated station", _trial,
                       group_help="the pybullet station simulator")
    _common(p)
    p.add_argument("--method", choices=["fp", "gi", "snp"], default="snp")
    p.add_argument("--aperture-mm", type=float, default=40.0)
    p.add_argument("--trials", type=int, default=1, help="seeds seed..seed+N-1")
    p.add_argument("--jobs", type=int, default=1, help="parallel processes (spawn)")
    p.add_argument("--config", default=None, help="station TOML (default: shipped)")
    p.add_argument("--cache-dir", default=None, help="keep settled piles here across runs")
    p.add_argument("--no-freeze", action="store_true", help="never freeze the resting pile")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    r = cli.subcommand("sim", "render", "render the simulated camera's depth (and RGB)", _render)
    _common(r)
    r.add_argument("--out", required=True, help="depth PNG (16-bit, mm)")
    r.add_argument("--rgb", default=None, help="also write an RGB PNG here")
    r.add_argument("--config", default=None, help="station TOML (default: shipped)")
