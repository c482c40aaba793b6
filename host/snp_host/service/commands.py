"""Station commands: argument validation against the station config, and one-at-a-time dispatch.

`CommandDispatcher.handle(command, args, reply)` is what the `cmd/*` queryables call from
Zenoh's callback threads. It never blocks there: validation is immediate, long commands
(pick, tare, experiment) run on a worker thread that replies when done, and a second
long command while one runs is refused with error code `busy`. `stop` is handled inline
and always works, busy or not.

Replies are typed: `Reply(ok=True, data=...)` or `Reply(ok=False, code=..., message=...)`;
error codes are listed in `ERROR_CODES` and in docs/zenoh.md.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

log = logging.getLogger(__name__)

ERROR_CODES = {
    "bad_request": "arguments missing, malformed, of the wrong type or unknown",
    "out_of_range": "target mass or aperture outside the station's limits",
    "unknown_material": "material not in the station config",
    "unknown_method": "pick method not known to the station",
    "unknown_experiment": "experiment name not known to the station",
    "busy": "another command is running; only stop is accepted",
    "stopped": "the station is stopped (latched); send stop with clear=true first",
    "failed": "the command ran and failed (the message says why)",
}


@dataclass(frozen=True)
class CommandLimits:
    """What commands are checked against; built from the StationConfig."""

    target_g_min: float
    target_g_max: float
    materials: tuple[str, ...]
    methods: tuple[str, ...]
    experiments: tuple[str, ...] = ()
    default_material: str | None = None
    default_method: str = "snp"
    aperture_min_mm: float = 10.0
    aperture_max_mm: float = 71.12

    @staticmethod
    def from_config(cfg: Any, methods: tuple[str, ...], experiments: tuple[str, ...] = ()
                    ) -> CommandLimits:
        """From a `snp_host.config.StationConfig` (limits.target_mass_*_g, limits.aperture_*_mm,
        materials)."""
        mats = tuple(cfg.materials)
        lim = cfg.limits
        return CommandLimits(float(lim.target_mass_min_g), float(lim.target_mass_max_g),
                             mats, methods, experiments, mats[0] if mats else None,
                             aperture_min_mm=float(lim.aperture_min_mm),
                             aperture_max_mm=float(lim.aperture_max_mm))


@dataclass(frozen=True)
class PickCommand:
    """A target mass, or (a calibration pick) an aperture: exactly one of the two."""

    target_g: float | None
    method: str
    material: str
    aperture_mm: float | None = None


@dataclass(frozen=True)
class Reply:
    ok: bool
    data: dict[str, Any] = field(default_factory=dict)
    code: str = ""
    message: str = ""

    @staticmethod
    def error(code: str, message: str) -> Reply:
        assert code in ERROR_CODES, code
        return Reply(False, {}, code, message)


class CommandRefused(ValueError):
    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


class StationBackend(Protocol):
    """What the service drives. `snp_host.service.backend.CycleBackend` adapts the orchestrator.

    `pick` blocks until the trial is stored and returns the stored trial (JSON-ready);
    `stop` is callable from any thread at any time and returns at once.
    """

    def pick(self, cmd: PickCommand) -> dict[str, Any]: ...

    def tare(self) -> dict[str, Any]: ...

    def stop(self) -> None: ...

    def clear_stop(self) -> None: ...

    @property
    def stopped(self) -> bool: ...

    def config(self) -> dict[str, Any]: ...

    def limits(self) -> CommandLimits: ...

    def begin_experiment(self, name: str, params: dict[str, Any]
                         ) -> tuple[str, Callable[[], dict[str, Any]]]:
        """Register a named run; returns its id and the blocking runner to execute."""
        ...


def validate_pick(args: dict[str, Any], limits: CommandLimits) -> PickCommand:
    unknown = set(args) - {"target_g", "aperture_mm", "method", "material"}
    if unknown:
        raise CommandRefused("bad_request", f"unknown pick argument(s): {', '.join(sorted(unknown))}")
    if ("target_g" in args) == ("aperture_mm" in args):
        raise CommandRefused("bad_request", "pick needs exactly one of target_g (grams) and "
                             "aperture_mm (a pick at that aperture, e.g. to train the mass model)")
    target = aperture = None
    if "target_g" in args:
        target = _number(args["target_g"], "target_g")
        if not limits.target_g_min <= target <= limits.target_g_max:
            raise CommandRefused("out_of_range", f"target_g {target:g} g outside the station's "
                                 f"{limits.target_g_min:g}..{limits.target_g_max:g} g")
    else:
        aperture = _number(args["aperture_mm"], "aperture_mm")
        if not limits.aperture_min_mm <= aperture <= limits.aperture_max_mm:
            raise CommandRefused("out_of_range", f"aperture_mm {aperture:g} mm outside the station's "
                                 f"{limits.aperture_min_mm:g}..{limits.aperture_max_mm:g} mm")
    method = args.get("method", limits.default_method)
    if not isinstance(method, str) or method not in limits.methods:
        raise CommandRefused("unknown_method",
                             f"method {method!r} unknown; known: {', '.join(limits.methods)}")
    if aperture is not None and method == "closed_loop":
        raise CommandRefused("bad_request", "closed_loop picks a target mass: give target_g")
    material = args.get("material", limits.default_material)
    if not isinstance(material, str) or material not in limits.materials:
        raise CommandRefused("unknown_material", f"material {material!r} unknown; known: "
                             f"{', '.join(limits.materials) or 'none'}")
    return PickCommand(target, method, material, aperture)


def validate_experiment(args: dict[str, Any], limits: CommandLimits) -> tuple[str, dict[str, Any]]:
    unknown = set(args) - {"name", "trials", "seed", "jobs"}
    if unknown:
        raise CommandRefused("bad_request",
                             f"unknown experiment argument(s): {', '.join(sorted(unknown))}")
    name = args.get("name")
    if not isinstance(name, str) or name not in limits.experiments:
        raise CommandRefused("unknown_experiment", f"experiment {name!r} unknown; known: "
                             f"{', '.join(limits.experiments) or 'none'}")
    params: dict[str, Any] = {}
    for key, lo, hi in (("trials", 1, 100000), ("seed", 0, 2**31 - 1), ("jobs", 1, 64)):
        if key in args:
            v = args[key]
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise CommandRefused("bad_request", f"{key} must be an integer in {lo}..{hi}")
            params[key] = v
    return name, params


def _number(v: Any, name: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CommandRefused("bad_request", f"{name} must be a finite number, got {v!r}")
    return float(v)


ReplyFn = Callable[[Reply], None]


class CommandDispatcher:
    """One long command at a time; `stop` always; every outcome logged (refusals at WARNING)."""

    def __init__(self, backend: StationBackend | None, station: str,
                 on_event: Callable[[str, dict[str, Any]], None] | None = None) -> None:
        self.backend = backend
        self.station = station
        self._on_event = on_event or (lambda topic, payload: None)
        self._lock = threading.Lock()
        self._running: tuple[str, float] | None = None
        self._threads: list[threading.Thread] = []
        self.refused = 0

    @property
    def running(self) -> str | None:
        with self._lock:
            return self._running[0] if self._running else None

    def handle(self, command: str, args: dict[str, Any], reply: ReplyFn, origin: str = "?") -> None:
        """Validate and dispatch; `reply` is called exactly once (maybe from a worker thread)."""
        try:
            if self.backend is None:
                raise CommandRefused("failed", "station is starting; try again")
            if command == "stop":
                reply(self._stop(args, origin))
                return
            if command == "config":
                if args:
                    raise CommandRefused("bad_request", "config takes no arguments")
                reply(Reply(True, self.backend.config()))
                return
            if command == "pick":
                cmd = validate_pick(args, self.backend.limits())
                self._start("pick", lambda: self.backend.pick(cmd), reply, origin)
            elif command == "tare":
                if args:
                    raise CommandRefused("bad_request", "tare takes no arguments")
                self._start("tare", self.backend.tare, reply, origin)
            elif command == "experiment":
                name, params = validate_experiment(args, self.backend.limits())
                self._start_experiment(name, params, reply, origin)
            else:
                raise CommandRefused("bad_request", f"unknown command {command!r}")
        except CommandRefused as exc:
            self.refuse(command, exc.code, str(exc), reply, origin)
        except Exception as exc:  # a backend failing inline (config, stop) still gets an answer
            log.exception("station %s: %s failed", self.station, command)
            self.refuse(command, "failed", f"{type(exc).__name__}: {exc}", reply, origin)

    def refuse(self, command: str, code: str, message: str, reply: ReplyFn, origin: str) -> None:
        with self._lock:
            self.refused += 1
        log.warning("station %s refused %s from %s: %s (%s)", self.station, command, origin,
                    message, code)
        self._on_event("refused", {"command": command, "code": code, "message": message,
                                   "origin": origin})
        reply(Reply.error(code, message))

    def _stop(self, args: dict[str, Any], origin: str) -> Reply:
        unknown = set(args) - {"clear"}
        if unknown or not isinstance(args.get("clear", False), bool):
            raise CommandRefused("bad_request", "stop takes only clear: bool")
        if args.get("clear"):
            if self.running is not None:
                raise CommandRefused("busy", f"cannot clear the stop while {self.running} runs")
            self.backend.clear_stop()
            log.info("station %s stop cleared by %s", self.station, origin)
            return Reply(True, {"stopped": False})
        self.backend.stop()
        log.warning("station %s STOP from %s (running: %s)", self.station, origin, self.running)
        return Reply(True, {"stopped": True, "interrupted": self.running})

    def _claim(self, command: str) -> None:
        with self._lock:
            if self._running is not None:
                name, since = self._running
                raise CommandRefused("busy", f"{name} is running (for {time.monotonic() - since:.1f} s); "
                                     "only stop is accepted")
            if command != "config" and self.backend.stopped:
                raise CommandRefused("stopped", "station is stopped; send stop with clear=true")
            self._running = (command, time.monotonic())

    def _release(self) -> None:
        with self._lock:
            self._running = None

    def _start(self, command: str, work: Callable[[], dict[str, Any]], reply: ReplyFn,
               origin: str) -> None:
        self._claim(command)
        log.info("station %s runs %s for %s", self.station, command, origin)

        def run() -> None:
            try:
                result = work()
                out = Reply(True, result)
            except Exception as exc:  # a failing device must reach the caller as a typed error
                log.exception("station %s: %s failed", self.station, command)
                out = Reply.error("failed", f"{type(exc).__name__}: {exc}")
            finally:
                self._release()
            reply(out)

        self._spawn(run, command)

    def _start_experiment(self, name: str, params: dict[str, Any], reply: ReplyFn,
                          origin: str) -> None:
        self._claim("experiment")
        try:
            exp_id, runner = self.backend.begin_experiment(name, params)
        except Exception as exc:
            self._release()
            raise CommandRefused("failed", f"experiment {name} could not start: {exc}") from None
        log.info("station %s starts experiment %s (%s) for %s", self.station, name, exp_id, origin)
        reply(Reply(True, {"experiment_id": exp_id, "name": name, "params": params}))

        def run() -> None:
            try:
                summary = runner()
                self._on_event("experiment", {"experiment_id": exp_id, "name": name,
                                              "state": "done", "summary": summary})
            except Exception as exc:
                log.exception("experiment %s failed", exp_id)
                self._on_event("experiment", {"experiment_id": exp_id, "name": name,
                                              "state": "failed", "error": str(exc)})
            finally:
                self._release()

        self._spawn(run, f"experiment-{exp_id}")

    def _spawn(self, fn: Callable[[], None], name: str) -> None:
        t = threading.Thread(target=fn, name=f"cmd-{name}", daemon=True)
        with self._lock:
            self._threads = [x for x in self._threads if x.is_alive()]
            self._threads.append(t)
        t.start()

    def join(self, timeout_s: float = 5.0) -> None:
        """Wait for running commands (after a stop) before the session closes."""
        deadline = time.monotonic() + timeout_s
        with self._lock:
            threads = list(self._threads)
        for t in threads:
            t.join(max(0.0, deadline - time.monotonic()))
