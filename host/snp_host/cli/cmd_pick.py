"""`snp pick`: ask a running station for a target mass (or a pick at an aperture)."""

from __future__ import annotations

import argparse

from snp_host.cli.registry import Cli


def register(cli: Cli) -> None:
    from snp_host.service.cli_args import add_zenoh_args

    p = cli.command("pick", "Ask a running station (over Zenoh) to pick a target mass, or to "
                    "pick at an aperture (the station's mass model learns from every stored pick).", _run)
    p.add_argument("--station", required=True, metavar="ID")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--target-g", type=float)
    what.add_argument("--aperture-mm", type=float, help="a pick at this aperture (no model needed)")
    p.add_argument("--method", default="snp")
    p.add_argument("--material", default=None, help="default: the station's first material")
    p.add_argument("--timeout-s", type=float, default=300.0)
    p.add_argument("--json", action="store_true", help="print the reply as JSON")
    add_zenoh_args(p, listens=False)


def _run(args: argparse.Namespace) -> int:
    import zenoh

    from snp_host.cli.replies import json_or_refusal
    from snp_host.service import client
    from snp_host.service.cli_args import client_config

    with zenoh.open(client_config(args)) as session:
        r = client.pick(session, args.station, args.target_g, args.method, args.material,
                        timeout_s=args.timeout_s, aperture_mm=args.aperture_mm)
    code = json_or_refusal(r, args.json)
    if code is not None:
        return code
    d = r.data
    asked = (f"target {d.get('target_g')} g" if args.aperture_mm is None
             else f"at {d.get('aperture_mm')} mm")
    print(f"{args.station}: trial {d.get('trial_id')} {d.get('method')} {d.get('material')} "
          f"{asked} picked {d.get('picked_g')} g in {d.get('wall_s', 0.0):.1f} s")
    return 0
