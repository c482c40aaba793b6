"""How the Zenoh command clients (`snp pick`, `snp stop`) report a station's reply."""

from __future__ import annotations

import json
from typing import Any


class CommandFailed(ValueError):
    """The station answered with an error (or not at all): one `snp: error:` line, exit 2."""


def json_or_refusal(r: Any, as_json: bool) -> int | None:
    """`--json`: print the reply (a `client.CommandResult`), exit 0 if ok else 1. Otherwise
    raise CommandFailed for a refusal, or return None: the caller prints its own line."""
    if as_json:
        print(json.dumps({"ok": r.ok, "station": r.station, "data": r.data,
                          "error": None if r.ok else {"code": r.code, "message": r.message},
                          "round_trip_s": r.round_trip_s}, indent=2))
        return 0 if r.ok else 1
    if not r.ok:
        raise CommandFailed(f"{r.station}: {r.code}: {r.message}")
    return None
