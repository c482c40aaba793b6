"""`snp pick`: ask a running station for a target mass."""

from __future__ import annotations

import argparse

from snp_host.cli.registry import Cli


def register(cli: Cli) -> None:
    from snp_host.service.cli_args import add_zenoh_args

    p = cli.command("pick", "Ask a running station (over Zenoh) to pick a target mass.", _run)
    p.add_argument("--station", required=True, metavar="ID")
    p.add_argument("--target-g", type=float, required=True)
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
                        timeout_s=args.timeout_s)
    code = json_or_refusal(r, args.json)
    if code is not None:
        return code
    d = r.data
    print(f"{args.station}: trial {d.get('trial_id')} {d.get('method')} {d.get('material')} "
          f"target {d.get('target_g')} g picked {d.get('picked_g')} g "
          f"in {d.get('wall_s', 0.0):.1f} s")
    return 0
