"""`snp stop`: halt a running station (over Zenoh), or clear its stop and latched faults."""

from __future__ import annotations

import argparse

from snp_host.cli.registry import Cli


def register(cli: Cli) -> None:
    from snp_host.service.cli_args import add_zenoh_args

    p = cli.command("stop", "Halt a running station's motion (over Zenoh); --clear to resume.",
                    _run)
    p.add_argument("--station", required=True, metavar="ID")
    p.add_argument("--clear", action="store_true",
                   help="clear the stop and the board's latched faults (fix their cause first)")
    p.add_argument("--timeout-s", type=float, default=10.0)
    p.add_argument("--json", action="store_true", help="print the reply as JSON")
    add_zenoh_args(p, listens=False)


def _run(args: argparse.Namespace) -> int:
    import zenoh

    from snp_host.cli.replies import json_or_refusal
    from snp_host.service import client
    from snp_host.service.cli_args import client_config

    with zenoh.open(client_config(args)) as session:
        r = client.call(session, args.station, "stop", {"clear": True} if args.clear else {},
                        timeout_s=args.timeout_s)
    code = json_or_refusal(r, args.json)   # a refusal (a fault's cause persists) raises
    if code is not None:
        return code
    d = r.data
    if args.clear:
        print(f"{args.station}: stop cleared; ready")
    else:
        what = d.get("interrupted")
        print(f"{args.station}: stopped" + (f" (interrupted {what})" if what else ""))
    return 0
