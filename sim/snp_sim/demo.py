"""The station end to end, simulated: what `make demo` (`snp demo`) runs.

Chain: the pybullet station (CoSimStation) co-simulated with the real firmware ELF in
the emulator; the host reaches the board only through the pty with the device link
(snp_host.device), exactly as a real Arduino; the orchestrator's pick cycle over the
device interfaces; the trial store (SQLite); the Zenoh station service. Target-mass
picks are asked for over Zenoh by a client session, like an operator's `snp pick`,
and a subscriber checks every published result against the stored trial.

Steps: bring-up (gripper table measured on the simulated linkage, scale tare and
calibration with a known mass, as `snp calibrate` does on a real board), a quick
calibration run at a few apertures (the mass model is fitted from it), then the target
picks, a summary, plots and plan overlays in the output folder.
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

AUTO_TARGETS = (0.2, 0.4, 0.6, 0.8)


@dataclass(frozen=True)
class DemoOptions:
    material: str = "herbs-plastic"
    targets_g: tuple[float, ...] = ()   # () = AUTO_TARGETS fractions of the model's coverage
    method: str = "closed_loop"   # measured: PE 0.27 g in 3 actions against open-loop SnP's 2.04 g
    calibration_apertures_mm: tuple[float, ...] = (20.0, 35.0, 50.0, 65.0)
    calibration_repeats: int = 1
    seed: int = 0
    out_dir: Path = Path("out/demo")
    station_id: str = "demo"
    endpoint: str = "tcp/127.0.0.1:7447"
    pile_cache: Path | None = Path("build/pile-cache")  # settled piles, reused across runs
    seed_dataset: Path | None = None  # shipped trials the mass model starts from (JSON lines)
    # Station config overrides (load_config's), e.g. {"vibrator.duration_s": 0.5}: the
    # cycle and the served station run with the same values.
    config_overrides: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class PortionRow:
    target_g: float
    picked_g: float | None
    error_g: float | None
    actions: int
    wall_s: float
    status: str
    trial_id: str
    message: str = ""


@dataclass
class DemoResult:
    rows: list[PortionRow] = field(default_factory=list)
    calibration: list[dict[str, Any]] = field(default_factory=list)
    published_match: bool = False
    wall_s: float = 0.0
    out_dir: Path = Path(".")
    firmware: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        errs = np.array([r.error_g for r in self.rows if r.error_g is not None])
        picked = np.array([r.picked_g for r in self.rows if r.picked_g is not None])
        ok = sum(r.status == "ok" for r in self.rows)
        return {
            "portions": len(self.rows), "ok": ok,
            "pe_g": float(errs.mean()) if len(errs) else None,
            "pe_sd_g": float(errs.std(ddof=1)) if len(errs) > 1 else None,
            "picked_mean_g": float(picked.mean()) if len(picked) else None,
            "picked_sd_g": float(picked.std(ddof=1)) if len(picked) > 1 else None,
            "actions_mean": float(np.mean([r.actions for r in self.rows])) if self.rows else None,
            "published_match": self.published_match, "wall_s": round(self.wall_s, 1),
            "out_dir": str(self.out_dir),
        }


def _calibrate_board(board: Any, emulator: Any, linkage: Any, say: Callable[[str], None]) -> None:
    """What a person does with calipers and a 100 g mass, done on the simulated parts."""
    from snp_host.device.bringup import CAL_KEYS, check_gripper_points

    n = len(CAL_KEYS)
    span = linkage.max_aperture_mm
    points = [(round(span * i / (n - 1), 2), round(linkage.pulse_for_aperture_us(span * i / (n - 1)), 1))
              for i in range(n)]
    check_gripper_points(points)
    for (k_mm, k_us), (mm, us) in zip(CAL_KEYS, points, strict=True):
        board.config.set(k_mm, mm)
        board.config.set(k_us, us)
    board.config.save()
    board.gripper.refresh_limits()
    say(f"gripper table measured on the linkage: {points}")
    emulator.set_load_g(0.0)
    board.scale.tare()
    emulator.set_load_g(100.0)
    cpg = board.scale.calibrate(100.0)
    emulator.set_load_g(0.0)
    say(f"scale calibrated with a 100 g mass: {cpg:.1f} counts/g (stored in EEPROM)")


class DemoStation:
    """The co-simulated station with its service, in stages the demo and the tests share.

    `with DemoStation(opts) as ds:` brings the board up; then `calibration_run()`,
    `serve()`, `pick(target_g)`; `close()` (on exit) leaves nothing running."""

    def __init__(self, opts: DemoOptions, say: Callable[[str], None] = print) -> None:
        self.opts = opts
        self.say = say
        self.out = Path(opts.out_dir)
        self.db_path = self.out / "trials.db"
        self.stack = contextlib.ExitStack()
        self.published: dict[str, dict[str, Any]] = {}
        self._lock = threading.Lock()
        self._pile_seed = opts.seed
        self.runtime: Any = None
        self.session: Any = None

    def __enter__(self) -> DemoStation:
        try:
            self._bring_up()
        except BaseException:
            self.stack.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self.stack.close()

    def _bring_up(self) -> None:
        from snp_host.config import load_config
        from snp_host.device import Board
        from snp_host.orchestrator import Devices

        from snp_sim.arm import SimArm
        from snp_sim.camera import sim_camera
        from snp_sim.cosim import (
            CoSimGripper,
            CoSimScale,
            CoSimStation,
            CoSimulation,
            CoSimVibrator,
        )
        from snp_sim.emulator import Emulator, ensure_built
        from snp_sim.scale import SimScale
        from snp_sim.station import Layout

        opts, say = self.opts, self.say
        self.out.mkdir(parents=True, exist_ok=True)
        for suffix in ("", "-wal", "-shm"):  # a demo run starts from an empty store
            Path(str(self.db_path) + suffix).unlink(missing_ok=True)
        self.cfg = cfg = load_config(None, opts.config_overrides)
        if opts.material not in cfg.materials:
            raise ValueError(f"unknown material {opts.material!r}; known: {', '.join(cfg.materials)}")
        lim = cfg.limits
        for t in opts.targets_g:
            if not (lim.target_mass_min_g <= t <= lim.target_mass_max_g):
                raise ValueError(f"target {t} g outside the station's range "
                                 f"[{lim.target_mass_min_g}, {lim.target_mass_max_g}] g")
        ensure_built()
        self.emulator = emu = Emulator().start(realtime=False)
        self.stack.callback(emu.close)
        say(f"firmware running in the emulator; board UART on {emu.pty_path}")
        self.board = board = Board.open(str(emu.pty_path))
        self.stack.callback(board.close)
        self.firmware = info = board.info.as_dict()
        say(f"board: {info['board_type']} firmware {info['firmware']} protocol "
            f"{info['protocol_version']} schema {info['schema_hash']}")
        cache = opts.pile_cache
        if cache is not None:
            cache.mkdir(parents=True, exist_ok=True)
        self.station = st = CoSimStation(opts.material, seed=opts.seed,
                                         layout=Layout.from_config(cfg), cache_dir=cache)
        self.stack.callback(st.close)
        _calibrate_board(board, emu, st.linkage, say)
        # Start the stream once, here: the cycle and the telemetry thread then share it.
        board.scale.ensure_streaming()
        self.cosim = cosim = CoSimulation(st, emu)
        self.stack.callback(cosim.close)
        container = cfg.materials[opts.material].pile == "container"
        self.devices = Devices(
            camera=sim_camera(st, cfg.camera, seed=opts.seed), arm=SimArm(st),
            gripper=CoSimGripper(board.gripper, cosim),
            scale=SimScale(st, "tray", seed=opts.seed), pile_scale=CoSimScale(board.scale, cosim),
            vibrator=CoSimVibrator(board.vibrator, cosim) if container else None,
            firmware_version=str(info["firmware"]), extras={"board": board})

    def next_pile(self) -> int:
        self._pile_seed += 1
        self.station.reset_pile(self._pile_seed)
        return self._pile_seed

    def calibration_run(self) -> list[dict[str, Any]]:
        """Open-loop picks at the calibration apertures, stored: the mass model's data. Of
        the method that sizes the demo's portions (SnP for the closed loop): each method's
        targets are sized by a model of its own picks."""
        from snp_host.orchestrator import PickCycle, PickRequest
        from snp_host.orchestrator.model_book import model_method
        from snp_host.store import TrialStore

        opts = self.opts
        cycle = PickCycle(self.devices, self.cfg, overlay_dir=self.out / "overlays")
        method = model_method(opts.method)
        self.say(f"calibration run: {method} at {list(opts.calibration_apertures_mm)} mm "
                 f"x {opts.calibration_repeats}")
        rows = []
        with TrialStore(self.db_path) as store:
            seed_file = opts.seed_dataset
            if seed_file is not None and seed_file.is_file():
                n = load_seed_dataset(seed_file, store)
                self.say(f"mass model data: {n} shipped simulated SnP trials from {seed_file}"
                         + (", plus" if method == "snp" else f" (not used by a {method} model);")
                         + " this calibration run through the firmware")
            for rep in range(opts.calibration_repeats):
                for w in opts.calibration_apertures_mm:
                    seed = self.next_pile()
                    rec = cycle.run(PickRequest(method=method, material=opts.material,
                                                aperture_mm=w, seed=seed,
                                                tags={"demo": "calibration", "repeat": rep}))
                    store.add_trial(rec)
                    rows.append({"aperture_mm": w, "picked_g": rec.picked_g,
                                 "status": str(rec.status), "wall_s": round(rec.wall_s, 1)})
                    self.say(f"  w={w:5.1f} mm  picked={_fmt(rec.picked_g)} g  {rec.status}  "
                             f"{rec.wall_s:5.1f} s")
        return rows

    def serve(self) -> None:
        """The station service on Zenoh (models fitted from the store), and an operator's
        session subscribed to the published results."""
        import zenoh
        from snp_host.service import codec, keys
        from snp_host.service.runner import StationOptions, StationRuntime
        from snp_host.service.session import make_config

        opts = self.opts
        sopts = StationOptions(station_id=opts.station_id, db_path=self.db_path,
                               listen=(opts.endpoint,), overlay_dir=self.out / "overlays",
                               reset_pile_each_pick=False,
                               config_overrides=dict(opts.config_overrides))
        self.runtime = rt = StationRuntime(sopts, devices=self.devices, firmware=self.firmware)
        rt.__enter__()
        self.stack.callback(rt.close)
        stop_stream = threading.Event()
        streamer = threading.Thread(target=self._stream_mass,
                                    args=(rt.service.telemetry.mass_callback(), stop_stream),
                                    daemon=True, name="mass-stream")
        streamer.start()
        self.stack.callback(stop_stream.set)
        self.say(f"station '{opts.station_id}' serving on Zenoh at {opts.endpoint}; watch it live:")
        self.say(f"  snp monitor --station {opts.station_id} --connect {opts.endpoint}")
        self.session = zenoh.open(make_config(mode="peer", connect=(opts.endpoint,)))
        self.stack.callback(self.session.close)

        def on_trial(sample: Any) -> None:
            try:
                ev = codec.decode_event(sample.payload.to_bytes())
            except codec.CodecError:
                return
            with self._lock:
                self.published[str(ev.data.get("trial_id"))] = ev.data

        sub = self.session.declare_subscriber(keys.trials_all(opts.station_id), on_trial)
        self.stack.callback(sub.undeclare)
        time.sleep(0.5)  # let the two sessions meet before the first command

    def _stream_mass(self, callback: Callable[[list[tuple[float, float]]], None],
                     stop: threading.Event) -> None:
        """The board's samples to the Zenoh mass stream, stamped in board time.

        Board time is the one clock that is monotonic here: in co-simulation it runs
        slower or faster than the wall, so host-time stamps mapped from it can step back."""
        scale, ring = self.board.scale, self.board.link.ring
        mark = ring.total
        while not stop.is_set():
            if not ring.wait_total(mark + 1, 0.5):
                continue
            w = ring.since(mark)
            mark += len(w)
            keep = w.epoch == ring.epoch
            if keep.any():
                grams = np.atleast_1d(scale.to_g(w.counts[keep]))
                callback([(float(t) / 1e6, float(g))
                          for t, g in zip(w.t_board_us[keep], grams, strict=True)])

    def model_coverage_g(self) -> tuple[float, float] | None:
        model = self.runtime.cycle.models.get(self.opts.material, self.opts.method) if self.runtime else None
        return None if model is None else tuple(model.coverage_g())  # type: ignore[return-value]

    def auto_targets(self) -> tuple[float, ...]:
        """Targets spread over what the fitted model covers (and the station accepts).

        The simulated picks weigh far less than the paper's (see docs/results.md), so
        fixed paper targets would all be refused as outside the model: the demo asks for
        masses the model can honestly be inverted at, as the experiments do."""
        coverage = self.model_coverage_g()
        if coverage is None:
            self.say("no mass model could be fitted from the calibration data: "
                     "every target will be refused")
            return (max(self.cfg.limits.target_mass_min_g, 1.0),)
        lo = max(coverage[0], self.cfg.limits.target_mass_min_g)
        hi = min(coverage[1], self.cfg.limits.target_mass_max_g)
        if hi <= lo:
            self.say(f"the model covers {coverage[0]:.2f}-{coverage[1]:.2f} g, below the "
                     f"station's minimum target of {lo:.2f} g: targets will be refused")
            return (round(lo, 2),)
        targets = tuple(round(lo + f * (hi - lo), 2) for f in AUTO_TARGETS)
        self.say(f"the model covers {coverage[0]:.2f}-{coverage[1]:.2f} g: targets {list(targets)} g")
        return targets

    def pick(self, target_g: float, method: str | None = None,
             fresh_pile: bool = True) -> PortionRow:
        """Ask the station over Zenoh for one portion, as `snp pick` does (method: the
        options' unless given), on a fresh pile unless `fresh_pile` is False (the pile as the
        last pick left it)."""
        from snp_host.service import client

        if fresh_pile:
            self.next_pile()
        t0 = time.monotonic()
        reply = client.pick(self.session, self.opts.station_id, target_g,
                            method=method or self.opts.method, material=self.opts.material,
                            timeout_s=300.0)
        wall = time.monotonic() - t0
        trial = reply.data or {}  # a refused pick still carries its stored trial
        picked = trial.get("picked_g")
        return PortionRow(target_g=target_g, picked_g=picked,
                          error_g=None if picked is None else abs(target_g - picked),
                          actions=len(trial.get("actions") or ()), wall_s=wall,
                          status=str(trial.get("status", reply.code or "error")),
                          trial_id=str(trial.get("trial_id", "")),
                          message="" if reply.ok else reply.message)

    def published_trial(self, trial_id: str, timeout_s: float = 5.0) -> dict[str, Any] | None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if trial_id in self.published:
                    return self.published[trial_id]
            time.sleep(0.05)
        return None


def run_demo(opts: DemoOptions, say: Callable[[str], None] = print) -> DemoResult:
    t_start = time.monotonic()
    result = DemoResult(out_dir=Path(opts.out_dir))
    with DemoStation(opts, say) as ds:
        result.firmware = ds.firmware
        result.calibration = ds.calibration_run()
        ds.serve()
        targets = opts.targets_g or ds.auto_targets()
        say(f"portions over Zenoh, method {opts.method}"
            + (" (SnP, then the held mass weighed on the board scale and corrected)"
               if opts.method == "closed_loop" else ""))
        say(f"{'target g':>9} {'picked g':>9} {'error g':>8} {'actions':>7} {'time s':>7}  status")
        for target in targets:
            row = ds.pick(target)
            result.rows.append(row)
            say(f"{target:9.2f} {_fmt(row.picked_g):>9} {_fmt(row.error_g):>8} {row.actions:7d} "
                f"{row.wall_s:7.1f}  {row.status}" + (f" ({row.message})" if row.message else ""))
        result.published_match = bool(result.rows) and all(
            published_matches_store(ds.db_path, ds.published_trial(r.trial_id), r.trial_id)
            for r in result.rows)
        result.wall_s = time.monotonic() - t_start
        _write_outputs(result, ds.out)
    return result


def published_matches_store(db_path: Path, published: dict[str, Any] | None,
                            trial_id: str) -> bool:
    """A published pick result equals the trial stored under its id."""
    from snp_host.store import TrialStore

    if published is None or not trial_id:
        return False
    with TrialStore(db_path) as store:
        stored = store.get_trial(trial_id)
    if stored is None:
        return False
    want = json.loads(json.dumps(stored.to_dict(), default=str))
    return all(published.get(k) == want.get(k) for k in _COMPARED)


_COMPARED = ("trial_id", "status", "method", "material", "target_g", "aperture_mm", "picked_g",
             "held_g", "actions", "phase_s", "seed")


SEED_DIR = Path(__file__).parent / "data"


def seed_path(material: str) -> Path:
    return SEED_DIR / f"seed-{material}.jsonl"


def write_seed_dataset(material: str, apertures_mm: tuple[float, ...], repeats: int, seed: int,
                       path: Path, say: Callable[[str], None] = print) -> int:
    """Open-loop SnP trials on the simulated station (direct gripper path), one JSON line
    each: the shipped data the demo's mass model starts from. Deterministic per seed."""
    from snp_host.config import load_config
    from snp_host.orchestrator import PickCycle, PickRequest

    from snp_sim.devices import sim_devices

    cfg = load_config(None)
    st, devices = sim_devices(material, None, seed, cfg)
    n = 0
    try:
        cycle = PickCycle(devices, cfg)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("w") as f:
            for rep in range(repeats):
                for w in apertures_mm:
                    pile_seed = seed * 1000 + n
                    st.reset_pile(pile_seed)
                    rec = cycle.run(PickRequest(method="snp", material=material, aperture_mm=w,
                                                seed=pile_seed,
                                                tags={"seed_dataset": True, "repeat": rep}))
                    f.write(json.dumps(rec.to_dict()) + "\n")
                    n += 1
                    say(f"  w={w:5.1f} mm  picked={_fmt(rec.picked_g)} g  {rec.status}")
    finally:
        st.close()
    return n


def load_seed_dataset(path: Path, store: Any) -> int:
    """Add the shipped seed trials to a trial store (ids kept; already present ones skipped)."""
    from snp_host.orchestrator import TrialRecord

    n = 0
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        rec = TrialRecord.from_dict(json.loads(line))
        if store.get_trial(rec.trial_id) is None:
            store.add_trial(rec)
            n += 1
    return n


def _write_outputs(result: DemoResult, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    (out / "summary.json").write_text(json.dumps(
        {"summary": result.summary(), "rows": [r.__dict__ for r in result.rows],
         "calibration": result.calibration, "firmware": result.firmware}, indent=2, default=str))
    fig, ax = plt.subplots(1, 2, figsize=(10, 4))
    from snp_host.store import TrialStore

    with TrialStore(out / "trials.db") as store:
        seed = [r for r in store.trials(status="ok")
                if r.tags.get("seed_dataset") and r.picked_g is not None]
    if seed:
        ax[0].scatter([r.aperture_mm for r in seed], [r.picked_g for r in seed], c="0.7",
                      label="shipped simulated trials")
    cal = [c for c in result.calibration if c["picked_g"] is not None]
    ax[0].scatter([c["aperture_mm"] for c in cal], [c["picked_g"] for c in cal],
                  label="calibration through the firmware")
    ax[0].legend(fontsize=8)
    ax[0].set_xlabel("aperture (mm)")
    ax[0].set_ylabel("picked mass (g)")
    ax[0].set_title("mass model data (open-loop SnP)")
    done = [r for r in result.rows if r.picked_g is not None]
    lim = max([r.target_g for r in result.rows] + [r.picked_g for r in done] + [1.0]) * 1.15
    ax[1].plot([0, lim], [0, lim], "k--", lw=1, label="picked = target")
    ax[1].scatter([r.target_g for r in done], [r.picked_g for r in done], label="portions")
    ax[1].set_xlabel("target mass (g)")
    ax[1].set_ylabel("picked mass (g)")
    ax[1].set_title("target-mass picks")
    ax[1].legend()
    fig.tight_layout()
    fig.savefig(out / "portions.png", dpi=110)
    plt.close(fig)


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"

