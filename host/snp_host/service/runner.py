"""Running a station service: devices, orchestrator, store, Zenoh session, clean shutdown.

    opts = StationOptions(station_id="s1", sim_material="staples", db_path="trials.db",
                          listen=["tcp/127.0.0.1:7447"])
    with StationRuntime(opts) as rt:       # opens the session, serves snp/s1/...
        rt.service, rt.cycle, rt.store
        rt.wait()                          # until SIGINT/SIGTERM or rt.shutdown()

`snp station` is a thin layer over this. Every exit path closes the service, the session,
the store and the simulator (an unclosed session with callbacks keeps a process alive).
"""

from __future__ import annotations

import contextlib
import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from snp_host.service.session import Identity, Roles, make_config, station_acl

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class StationOptions:
    station_id: str
    db_path: str | Path = "trials.db"
    config_path: str | Path | None = None        # station TOML; None = shipped default
    config_overrides: dict[str, Any] = field(default_factory=dict)  # load_config's, dotted keys
    sim_material: str | None = None              # --sim: the simulated station's material
    serial_port: str | None = None               # --serial: a real board
    seed: int = 0
    arm: str = "sim"                             # "sim" (in-process) or "zenoh" (an arm agent)
    camera: str | None = None                    # serial: "realsense" or "frames:<DIR>"
    zenoh_config: str | Path | None = None
    mode: str = "peer"
    listen: tuple[str, ...] | None = None
    connect: tuple[str, ...] | None = None
    identity: Identity | None = None
    credentials_file: str | Path | None = None   # enables auth + the station ACL
    roles: Roles = field(default_factory=Roles)
    overlay_dir: str | Path | None = None
    experiments_dir: str | Path = "experiments"  # cmd/experiment writes its tables here
    mass_rate_hz: float = 80.0
    reset_pile_each_pick: bool = True            # sim: a fresh pile per pick, as in the paper


class SimMassStream:
    """The simulated tray load cell as a stream: sampled every 1/`rate_hz` s of wall time
    into a MassCallback, like the HX711's 80 Hz. The simulator's clock is the board clock
    while physics runs; while the station idles (physics frozen, load constant) the clock
    advances with wall time, so timestamps stay monotonic and evenly spaced."""

    def __init__(self, station: Any, callback: Any, rate_hz: float = 80.0,
                 gripper: Any = None, gripper_every: int = 8) -> None:
        self.station = station
        self.callback = callback
        self.gripper = gripper            # called with {"aperture_mm"} every `gripper_every` samples
        self.gripper_every = gripper_every
        self.period_s = 1.0 / rate_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="sim-mass")
        self._thread.start()

    def _run(self) -> None:
        import time

        with self.station.lock:
            last_sim = board_t = self.station.sim_time_s
        last_wall = time.monotonic()
        n = 0
        while not self._stop.wait(self.period_s):
            with self.station.lock:
                sim_t = self.station.sim_time_s
                g = self.station.tray_load_g()
                aperture = self.station.aperture_mm() if n % self.gripper_every == 0 else None
            n += 1
            if aperture is not None and self.gripper is not None:
                self.gripper({"aperture_mm": round(aperture, 2), "t_s": sim_t})
            now = time.monotonic()
            board_t += (sim_t - last_sim) if sim_t > last_sim else (now - last_wall)
            last_sim, last_wall = sim_t, now
            self.callback([(board_t, g)])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


class BoardMassStream:
    """The board's HX711 samples, with their board timestamps, into a MassCallback."""

    def __init__(self, board: Any, callback: Any, poll_s: float = 0.02) -> None:
        self.board = board
        self.callback = callback
        self.poll_s = poll_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="board-mass")
        self._thread.start()

    def _run(self) -> None:
        scale, ring = self.board.scale, self.board.link.ring
        try:
            scale.ensure_streaming()
        except Exception as exc:  # the cycle will meet the same fault; report, do not crash
            log.warning("scale stream not started: %s", exc)
            return
        mark = ring.total
        while not self._stop.wait(self.poll_s):
            w = ring.since(mark)
            mark += len(w)
            if len(w):
                grams = scale.to_g(w.counts)
                self.callback([(float(t) * 1e-6, float(g))
                               for t, g in zip(w.t_board_us, grams, strict=True)])

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


class BoardStatePoll:
    """The board's gripper state at `rate_hz` (an idempotent ping, whose pong carries it, beside
    the cycle's own commands) to `tel/gripper`; board faults to `tel/fault` whenever the set
    changes."""

    def __init__(self, board: Any, publish: Any, rate_hz: float = 5.0) -> None:
        self.board = board
        self.publish = publish
        self.period_s = 1.0 / rate_hz
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True, name="board-state")
        self._thread.start()

    def _run(self) -> None:
        last_faults: list[str] | None = None
        while not self._stop.wait(self.period_s):
            try:
                st = self.board.gripper.state()
            except Exception as exc:  # the link reports its own faults; keep polling
                log.debug("board state poll: %s", exc)
                continue
            faults = [f.name for f in type(st.faults) if f & st.faults]
            self.publish("gripper", {"state": getattr(st.state, "name", str(st.state)),
                                     "aperture_mm": float(st.aperture_mm),
                                     "target_mm": float(st.target_mm),
                                     "pulse_us": int(st.pulse_us), "faults": faults})
            if faults != last_faults and (faults or last_faults):
                self.publish("fault", {"source": "board", "faults": faults,
                                       "message": ", ".join(faults) or "faults cleared"})
            last_faults = faults

    def close(self) -> None:
        self._stop.set()
        self._thread.join(3.0)


class StationRuntime:
    """`devices` (with `firmware`, its identity) replaces the built-in sim/serial devices, e.g.
    the emulated firmware's; feed its scale stream to `rt.service.telemetry.mass_callback()`."""

    def __init__(self, opts: StationOptions, devices: Any = None,
                 firmware: dict[str, Any] | None = None) -> None:
        self.opts = opts
        self._given_devices = devices
        self._given_firmware = firmware
        self._stack = contextlib.ExitStack()
        self._done = threading.Event()
        self.session: Any = None
        self.service: Any = None
        self.cycle: Any = None
        self.store: Any = None
        self.sim: Any = None

    def __enter__(self) -> StationRuntime:
        try:
            self._start()
        except BaseException:
            self._stack.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._done.set()
        self._stack.close()

    def shutdown(self) -> None:
        self._done.set()

    def wait(self, timeout_s: float | None = None) -> bool:
        return self._done.wait(timeout_s)

    # -- construction ------------------------------------------------------------------
    def _start(self) -> None:
        import zenoh

        from snp_host.config import load_config
        from snp_host.orchestrator import PickCycle
        from snp_host.orchestrator.version import software_version
        from snp_host.service.backend import CycleBackend, StoreTrials
        from snp_host.service.station import StationService
        from snp_host.store import TrialStore

        o = self.opts
        cfg = load_config(o.config_path, o.config_overrides)
        if self._given_devices is None and (o.sim_material is None) == (o.serial_port is None):
            raise ValueError("give exactly one of --sim or --serial PORT")
        if o.sim_material is not None and o.sim_material not in cfg.materials:
            raise ValueError(f"material {o.sim_material!r} not in the station config "
                             f"(known: {', '.join(cfg.materials)})")
        self.store = TrialStore(o.db_path)
        self._stack.callback(self.store.close)

        zcfg = make_config(
            mode=o.mode, listen=o.listen, connect=o.connect, identity=o.identity,
            credentials_file=o.credentials_file,
            acl=station_acl(o.roles) if o.credentials_file is not None else None,
            base_file=o.zenoh_config)
        self.session = zenoh.open(zcfg)
        self._stack.callback(self.session.close)

        if self._given_devices is not None:
            devices, firmware = self._given_devices, dict(self._given_firmware or {})
        else:
            devices, firmware = self._devices(cfg)
        # The service is up before the cycle exists: the cycle reports through its telemetry.
        self.service = StationService(self.session, o.station_id, None, StoreTrials(self.store),
                                      firmware=firmware, software_version=software_version(),
                                      overlay_dir=o.overlay_dir)
        self._stack.callback(self.service.close)
        self.cycle = PickCycle(devices, cfg, self.service.cycle_telemetry(),
                               models=self._models(cfg), overlay_dir=o.overlay_dir)
        pile_reset = self._pile_reset() if o.reset_pile_each_pick else None
        backend = CycleBackend(self.cycle, self.store, station=o.station_id,
                               pile_reset=pile_reset, experiments=self._experiments(cfg))
        self._backend = backend
        self.service.attach(backend)
        if getattr(self, "_board", None) is not None:
            stream = BoardMassStream(self._board, self.service.telemetry.mass_callback())
            self._stack.callback(stream.close)
            poll = BoardStatePoll(self._board, self.service.telemetry.publish)
            self._stack.callback(poll.close)
        if self.sim is not None:
            stream = SimMassStream(self.sim, self.service.telemetry.mass_callback(), o.mass_rate_hz,
                                   gripper=lambda d: self.service.telemetry.publish("gripper", d))
            self._stack.callback(stream.close)
        log.info("station %s ready (%s)", o.station_id, firmware)

    def _devices(self, cfg: Any) -> tuple[Any, dict[str, Any]]:
        """The simulated station's devices as snp_sim.devices builds them (the station its
        config describes), with the arm this runtime was asked for."""
        import dataclasses

        o = self.opts
        if o.serial_port is not None:
            return self._serial_devices(cfg)
        if o.arm not in ("sim", "zenoh"):
            raise ValueError(f"arm backend must be sim or zenoh, not {o.arm!r}")
        from snp_sim.devices import sim_devices

        log.info("building the simulated station (%s, seed %d)", o.sim_material, o.seed)
        st, devices = sim_devices(o.sim_material, None, o.seed, cfg)
        self.sim = st
        self._stack.callback(st.close)
        if o.arm == "zenoh":
            from snp_host.service.arm import ZenohArm

            devices = dataclasses.replace(devices, arm=ZenohArm(self.session, o.station_id))
        return devices, {"backend": "sim", "material": o.sim_material, "seed": o.seed,
                         "firmware_version": "sim"}

    def _serial_devices(self, cfg: Any) -> tuple[Any, dict[str, Any]]:
        """A real (or emulated) board on a serial port, a camera, and the arm over Zenoh."""
        from snp_host.device import Board
        from snp_host.orchestrator import Devices
        from snp_host.service.arm import ZenohArm

        o = self.opts
        if o.arm != "zenoh":
            raise ValueError("--serial drives a real arm: use --arm zenoh (and run its agent)")
        board = Board.open(o.serial_port)
        self._stack.callback(board.close)
        camera = self._camera(cfg)
        self._stack.callback(camera.close)
        self._board = board
        devices = Devices(camera=camera, arm=ZenohArm(self.session, o.station_id),
                          gripper=board.gripper, scale=board.scale, vibrator=board.vibrator,
                          firmware_version=board.info.firmware, extras={"board": board})
        return devices, {"backend": "serial", "port": o.serial_port, **board.info.as_dict()}

    def _camera(self, cfg: Any) -> Any:
        spec = self.opts.camera or ""
        if spec == "realsense":
            from snp_host.cameras.realsense import RealSenseCamera

            return RealSenseCamera(surface_mm=float(cfg.geometry.camera_height_mm),
                                   width=cfg.camera.width_px, height=cfg.camera.height_px,
                                   fps=cfg.camera.fps)
        if spec.startswith("frames:"):
            from snp_host.cameras.recorded import RecordedCamera

            return RecordedCamera(Path(spec.removeprefix("frames:")))
        raise ValueError("--serial needs --camera realsense or --camera frames:<DIR>")

    def _experiments(self, cfg: Any) -> dict[str, Any]:
        """cmd/experiment: the orchestrator's named runs, on their own simulated stations."""
        try:
            from snp_host.orchestrator.experiments.protocols import EXPERIMENTS
            from snp_host.orchestrator.experiments.runner import start_experiment
        except ImportError:
            return {}

        def start(name: str, params: dict[str, Any]) -> tuple[str, Any]:
            out = Path(self.opts.experiments_dir) / name
            eid, thread, stop = start_experiment(
                name, self.opts.db_path, out, trials=params.get("trials", 5),
                seed=params.get("seed", 0), jobs=params.get("jobs", 1), config=cfg,
                telemetry=self.service.stored_trials_telemetry())
            self._backend.stop_hooks.append(stop.set)

            def wait() -> dict[str, Any]:
                try:
                    while thread.is_alive():
                        thread.join(0.5)
                finally:
                    self._backend.stop_hooks.remove(stop.set)
                return {"out_dir": str(out), "stopped": stop.is_set()}

            return eid, wait

        return {name: start for name in EXPERIMENTS}

    def _pile_reset(self) -> Any:
        if self.sim is None:
            return None
        counter = iter(range(self.opts.seed + 1, 2**31))
        return lambda: self.sim.reset_pile(next(counter))

    def _models(self, cfg: Any) -> Any:
        """Mass models per material and method, fitted from the store's successful picks and
        refitted as the station stores more (CycleBackend.pick)."""
        from snp_host.orchestrator.model_book import ModelBook

        book = ModelBook.from_store(self.store, cfg, "isotonic")
        for key, what in book.describe().items():
            log.info("mass model %s: %s", key, what)
        return book
