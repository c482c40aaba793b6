"""`snp fit`: fit mass = F(aperture) for a material from the trial store, show it, plot it."""

from __future__ import annotations

import argparse

from snp_host.cli.registry import Cli

DEFAULT_DB = "trials.db"


def _fit(args: argparse.Namespace) -> int:
    import numpy as np

    from snp_host.model import fit_model, samples_from_trials
    from snp_host.model.plot import plot_fit
    from snp_host.store import TrialStore

    store = TrialStore(args.db)
    mats = args.material.split(",")
    method: str | list[str] | None = args.method
    if args.with_portions:
        if args.method not in (None, "snp"):
            raise ValueError("--with-portions adds SnP picks (portions' first picks): use --method snp")
        method = None if args.method is None else ["snp", "closed_loop"]
    recs = store.trials(material=mats, method=method, status="ok", experiment_id=args.experiment)
    samples = samples_from_trials(recs, first_picks=args.with_portions)
    if len(samples) == 0:
        raise ValueError(f"no successful open-loop trials for {args.material}"
                         + (f" ({args.method})" if args.method else "") + f" in {args.db}")
    kinds = args.kind.split(",")
    models = [fit_model(k, samples) for k in kinds]
    lp = samples.protrusion_mm[0] if args.protrusion_mm is None else args.protrusion_mm
    print(f"{args.material}{' / ' + args.method if args.method else ''}: {len(samples)} trials "
          f"at apertures {', '.join(f'{w:g}' for w in np.unique(samples.aperture_mm))} mm")
    for m in models:
        res = m.residuals_g()  # type: ignore[attr-defined]
        print(f"  {m.describe()}")
        print(f"    residuals: mean {res.mean():+.3f} g, s.d. {res.std(ddof=1):.3f} g, "
              f"max |r| {np.abs(res).max():.3f} g")
        lo, hi = m.coverage_g(lp)
        print(f"    covers targets {lo:.2f}-{hi:.2f} g")
        if args.target is not None:
            w = m.invert(args.target, lp)
            p = m.predict(w, lp)
            print(f"    target {args.target:g} g -> aperture {w:.2f} mm (predicted {p.mean_g:.2f} ± {p.sd_g:.2f} g)")
    if args.plot:
        out = plot_fit(models, args.plot, f"{args.material} ({args.method or 'all methods'})", lp)
        print(f"plot: {out}")
    return 0


def register(cli: Cli) -> None:
    p = cli.command("fit", "fit the mass model mass = F(aperture) for a material from stored trials", _fit)
    p.add_argument("--material", required=True, help="material name (comma-separated for the protrusion model)")
    p.add_argument("--method", choices=["fp", "gi", "snp"], default=None, help="only trials of this method")
    p.add_argument("--kind", default="linear,isotonic",
                   help="comma-separated model kinds: linear, isotonic, protrusion (default linear,isotonic)")
    p.add_argument("--db", default=DEFAULT_DB, help=f"trial store (default {DEFAULT_DB})")
    p.add_argument("--experiment", default=None, help="only trials of this experiment id")
    p.add_argument("--with-portions", action="store_true",
                   help="also closed-loop portions' first picks dropped as they came, as the "
                        "service's SnP model learns them")
    p.add_argument("--target", type=float, default=None, help="also invert for this target mass (g)")
    p.add_argument("--protrusion-mm", type=float, default=None, help="protrusion to predict at (protrusion model)")
    p.add_argument("--plot", default=None, metavar="OUT.png", help="write the fit and residual plot")
