"""What operators, monitors and tests call to talk to stations.

    with zenoh.open(make_config(connect=[...], identity=Identity("operator", pw))) as s:
        r = call(s, "s1", "pick", {"target_g": 10.0, "method": "snp"}, timeout_s=120)
        r.ok, r.data / r.code, r.message
        stations(s) -> ["s1", "s2"]
        fetch_trials(s, "s1", limit=20) -> [trial dict, ...]

A command no station answers (not running, or this identity is not authorised by the
station's ACL, which drops the query) comes back as code `no_reply`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import zenoh

from snp_host.service import codec, keys


@dataclass(frozen=True)
class CommandResult:
    station: str
    command: str
    ok: bool
    data: dict[str, Any] = field(default_factory=dict)
    code: str = ""
    message: str = ""
    round_trip_s: float = 0.0


def call(session: zenoh.Session, station: str, command: str,
         args: dict[str, Any] | None = None, timeout_s: float = 10.0) -> CommandResult:
    """Query `snp/<station>/cmd/<command>` with JSON arguments; one typed result."""
    import json
    import time

    key = keys.cmd(station, command)
    t0 = time.perf_counter()
    # The attachment names our session so the station's log can tie the command to the
    # transport it logged (a claim for the log, not an authentication: the ACL is that).
    replies = session.get(key, payload=json.dumps(args or {}).encode(),
                          encoding=zenoh.Encoding(codec.json_encoding("args")),
                          attachment=json.dumps({"zid": str(session.zid())}).encode(),
                          target=zenoh.QueryTarget.ALL, timeout=timeout_s)
    for reply in replies:
        dt = time.perf_counter() - t0
        body = reply.ok.payload.to_bytes() if reply.ok is not None else reply.err.payload.to_bytes()
        try:
            obj = codec.decode_json_object(body, f"{command} reply")
        except codec.CodecError as exc:
            return CommandResult(station, command, False, {}, "bad_reply", str(exc), dt)
        if obj.get("ok") is True:
            return CommandResult(station, command, True, obj.get("data") or {}, "", "", dt)
        err = obj.get("error") or {}
        return CommandResult(station, command, False, obj.get("data") or {},
                             str(err.get("code", "error")), str(err.get("message", body[:200])), dt)
    return CommandResult(station, command, False, {}, "no_reply",
                         f"no reply from station {station!r} within {timeout_s:g} s: it is not "
                         "running, or this identity may not query cmd/**", time.perf_counter() - t0)


def pick(session: zenoh.Session, station: str, target_g: float | None, method: str = "snp",
         material: str | None = None, timeout_s: float = 300.0, *,
         aperture_mm: float | None = None) -> CommandResult:
    """A pick of target_g grams, or (target_g None) one at aperture_mm, e.g. to train the
    station's mass model (it refits as each pick is stored)."""
    args: dict[str, Any] = {"method": method}
    if target_g is not None:
        args["target_g"] = target_g
    if aperture_mm is not None:
        args["aperture_mm"] = aperture_mm
    if material is not None:
        args["material"] = material
    return call(session, station, "pick", args, timeout_s)


def stations(session: zenoh.Session, timeout_s: float = 1.0) -> list[str]:
    """Station ids with a live service (liveliness tokens)."""
    out = set()
    for reply in session.liveliness().get(keys.alive("*"), timeout=timeout_s):
        if reply.ok is not None:
            st = keys.station_of(str(reply.ok.key_expr))
            if st:
                out.add(st)
    return sorted(out)


def fetch_trials(session: zenoh.Session, station: str, limit: int = 100,
                 since_s: float | None = None, timeout_s: float = 5.0) -> list[dict[str, Any]]:
    """Stored trials from the station's store (oldest first), e.g. after being away."""
    params = f"limit={int(limit)}" + (f";since={since_s}" if since_s is not None else "")
    out = []
    for reply in session.get(f"{keys.trials_all(station)}?{params}", timeout=timeout_s):
        if reply.ok is not None:
            out.append(codec.decode_event(reply.ok.payload.to_bytes(), "trial").data)
    out.sort(key=lambda t: t.get("started_at", 0.0))
    return out


def fetch_trial(session: zenoh.Session, station: str, trial_id: str,
                timeout_s: float = 5.0) -> dict[str, Any] | None:
    for reply in session.get(keys.trial(station, trial_id), timeout=timeout_s):
        if reply.ok is not None:
            return codec.decode_event(reply.ok.payload.to_bytes(), "trial").data
    return None


def info(session: zenoh.Session, station: str, timeout_s: float = 2.0) -> dict[str, Any] | None:
    for reply in session.get(keys.info(station), timeout=timeout_s):
        if reply.ok is not None:
            return codec.decode_event(reply.ok.payload.to_bytes(), "info").data
    return None
