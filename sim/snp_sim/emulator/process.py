"""Start, drive and stop one snp-emu process (the firmware ELF on an emulated board)."""

from __future__ import annotations

import shutil
import signal
import subprocess
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, NamedTuple

from snp_sim.emulator.control import ControlClient, EmulatorError, EventListener


def repo_root() -> Path:
    return Path(__file__).resolve().parents[3]


DEFAULT_ELF = Path("build/firmware/uno/firmware.elf")  # relative to the repo root
_BINARY = Path("build/emulator/snp-emu")

FAULTS = (
    "hx711_unplug", "hx711_plug", "reset", "brownout", "power_on", "uart_corrupt", "uart_drop",
    "clear",
)


@dataclass(frozen=True)
class HX711Model:
    """Load cell + HX711: counts = offset + counts_per_g * load_g (gain 128) + drift * t + noise."""

    offset_counts: float = 8000.0
    counts_per_g: float = 420.0
    noise_counts: float = 0.0
    drift_counts_per_s: float = 0.0
    channel_b_counts: float = 0.0
    rate_sps: int = 80  # the board's RATE pin: 10 or 80
    seed: int = 1

    def counts(self, load_g: float, t_s: float = 0.0) -> float:
        """The noiseless reading the model gives for a load (channel A, gain 128)."""
        return self.offset_counts + self.counts_per_g * load_g + self.drift_counts_per_s * t_s


class ServoReading(NamedTuple):
    pulse_us: float      # commanded pulse of the current frame
    period_us: float     # frame period measured on the pin
    t_board_us: float    # board time the frame started


class VibratorReading(NamedTuple):
    duty: float
    on: bool


def emulator_binary() -> Path:
    return repo_root() / _BINARY


def ensure_built(elf: Path | None = None) -> None:
    """Build snp-emu (and the default firmware ELF when that is what will run) if needed."""
    targets = [str(_BINARY)]
    if elf is None:
        targets.append(str(DEFAULT_ELF))
    if all((repo_root() / t).exists() for t in targets):
        return
    if shutil.which("make") is None:
        raise EmulatorError("make not found: cannot build the emulator")
    proc = subprocess.run(["make", "-s", *targets], cwd=repo_root(), capture_output=True, text=True)
    if proc.returncode != 0:
        raise EmulatorError(f"build of {' '.join(targets)} failed:\n{proc.stderr[-2000:]}")


class Emulator:
    """One emulated board. A context manager; `close()` leaves no process or file behind.

    Board time (`board_time_us`) is the only clock to trust: without pacing the board runs
    as fast as the host CPU allows, and even paced it falls behind on a loaded machine.
    """

    def __init__(self, binary: Path | None = None, eeprom_path: Path | None = None,
                 mcu: str | None = None, pins: dict[str, str] | None = None) -> None:
        """`mcu` e.g. "atmega2560" (default: the ELF's, else atmega328p); `pins` overrides
        the Uno wiring, keys servo/vib/dout/sck/rate (the HX711 RATE input, unwired by
        default), values like "B5" (Mega: servo B5, vib G5,
        dout E4, sck E5)."""
        unknown = set(pins or {}) - {"servo", "vib", "dout", "sck", "rate"}
        if unknown:
            raise ValueError(f"unknown pins {sorted(unknown)}; known: servo vib dout sck rate")
        self._binary = binary or emulator_binary()
        self._eeprom_path = eeprom_path
        self._mcu = mcu
        self._pins = dict(pins or {})
        self._proc: subprocess.Popen[bytes] | None = None
        self._dir: Path | None = None
        self._ctl: ControlClient | None = None
        self._listener: EventListener | None = None
        self._servo_cbs: list[Callable[[ServoReading], None]] = []
        self._reset_cbs: list[Callable[[str, float], None]] = []
        self._latest_servo: ServoReading | None = None
        self._servo_cond = threading.Condition()
        self.pty_path: Path | None = None
        self.log_path: Path | None = None
        self.hx711_model = HX711Model()

    # ----------------------------------------------------------------- lifecycle

    def start(self, elf: Path | None = None, pty_link: Path | None = None, realtime: bool = True,
              hx711: HX711Model | None = None, load_g: float = 0.0,
              timeout_s: float = 10.0) -> Emulator:
        if self._proc is not None:
            raise EmulatorError("emulator already started")
        if self._binary == emulator_binary():
            ensure_built(elf)
        elf_path = Path(elf) if elf is not None else repo_root() / DEFAULT_ELF
        if not elf_path.is_file():
            raise EmulatorError(f"firmware ELF not found: {elf_path}")
        self.hx711_model = hx711 or HX711Model()
        m = self.hx711_model
        self._dir = Path(tempfile.mkdtemp(prefix="snp-emu-"))
        sock = self._dir / "ctl"
        self.pty_path = Path(pty_link) if pty_link is not None else self._dir / "tty"
        self.log_path = self._dir / "emu.log"
        cmd = [
            str(self._binary), "--elf", str(elf_path), "--pty", str(self.pty_path),
            "--control", str(sock), "--exit-with-parent", "--seed", str(m.seed),
            "--hx-offset", repr(m.offset_counts), "--hx-counts-per-g", repr(m.counts_per_g),
            "--hx-noise", repr(m.noise_counts), "--hx-drift", repr(m.drift_counts_per_s),
            "--hx-rate", str(m.rate_sps), "--load-g", repr(load_g),
        ]
        if not realtime:
            cmd.append("--free-run")
        if self._eeprom_path is not None:
            cmd += ["--eeprom", str(self._eeprom_path)]
        if self._mcu:
            cmd += ["--mcu", self._mcu]
        for part, pin in self._pins.items():
            cmd += [f"--{part}-pin", pin]
        with open(self.log_path, "wb") as log:
            self._proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT,
                                          stdin=subprocess.DEVNULL)
        deadline = time.monotonic() + timeout_s
        while True:
            if self._proc.poll() is not None:
                tail = self.log_path.read_text(errors="replace")[-1500:]
                self._cleanup_files()
                self._proc = None
                raise EmulatorError(f"snp-emu exited at start-up:\n{tail}")
            if sock.exists():
                try:
                    self._ctl = ControlClient(sock)
                    self._ctl.request("status")
                    break
                except EmulatorError:
                    if self._ctl is not None:
                        self._ctl.close()
                        self._ctl = None
            if time.monotonic() > deadline:
                self.close()
                raise EmulatorError("snp-emu did not come up in time")
            time.sleep(0.02)
        channel_b = m.channel_b_counts
        if channel_b:
            self.hx711(channel_b_counts=channel_b)
        self._listener = EventListener(sock, ["servo", "events"], self._on_event)
        return self

    def close(self) -> None:
        """Stop the emulator (EEPROM saved if a file was given) and remove its files."""
        if self._listener is not None:
            self._listener.close()
            self._listener = None
        if self._ctl is not None:
            try:
                self._ctl.request("quit", timeout_s=2.0)
            except EmulatorError:
                pass
            self._ctl.close()
            self._ctl = None
        if self._proc is not None:
            try:
                self._proc.wait(timeout=3.0)
            except subprocess.TimeoutExpired:
                self._proc.send_signal(signal.SIGTERM)
                try:
                    self._proc.wait(timeout=3.0)
                except subprocess.TimeoutExpired:
                    self._proc.kill()
                    self._proc.wait()
            self._proc = None
        self._cleanup_files()

    def _cleanup_files(self) -> None:
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None

    def __enter__(self) -> Emulator:
        if self._proc is None:
            self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    # ------------------------------------------------------------------- control

    def _req(self, cmd: str, timeout_s: float | None = None, **params: Any) -> dict[str, Any]:
        ctl = self._ctl  # read once: close() from another thread sets it to None
        if ctl is None:
            raise EmulatorError("emulator not started (or closed)")
        return ctl.request(cmd, timeout_s=timeout_s, **params)

    def status(self) -> dict[str, Any]:
        return self._req("status")

    def board_time_us(self) -> float:
        return float(self._req("status")["t_us"])

    def set_load_g(self, g: float) -> None:
        self._req("set_load", g=float(g))

    def hx711(self, **params: float) -> dict[str, Any]:
        """Change model parameters (any HX711Model field) and return the part's state."""
        known = set(asdict(HX711Model()))
        unknown = set(params) - known
        if unknown:
            raise ValueError(f"unknown HX711 parameters {sorted(unknown)}; known {sorted(known)}")
        state = self._req("hx711", **params)
        fields = {k: params[k] for k in params if k != "seed"}
        if fields:
            cur = asdict(self.hx711_model)
            cur.update(fields)
            self.hx711_model = HX711Model(**cur)
        return state

    def servo(self) -> ServoReading:
        r = self._req("servo")
        return ServoReading(float(r["pulse_us"]), float(r["period_us"]), float(r["t_us"]))

    def aperture_mm(self, linkage: Any = None) -> float:
        """The aperture the current pulse implies on the physical gripper model
        (snp_sim.servo.ServoLinkage unless another object with `aperture_for_pulse_mm`)."""
        if linkage is None:
            from snp_sim.servo import ServoLinkage

            linkage = ServoLinkage()
        return float(linkage.aperture_for_pulse_mm(self.servo().pulse_us))

    def servo_detail(self, reset_stats: bool = False) -> dict[str, Any]:
        """Pin and register views of the servo, with frame statistics since the last reset."""
        return self._req("servo", reset_stats=reset_stats) if reset_stats else self._req("servo")

    def vibrator(self) -> VibratorReading:
        r = self._req("vibrator")
        return VibratorReading(float(r["duty"]), bool(r["on"]))

    def inject(self, fault: str, **params: Any) -> float:
        """hx711_unplug, hx711_plug, reset, brownout, power_on, clear,
        uart_corrupt(rate=, dir='both'|'to_board'|'to_host'), uart_drop(rate=, dir=).
        Returns the board time (us) the fault took effect at."""
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}; known: {', '.join(FAULTS)}")
        return float(self._req("fault", name=fault, **params)["t_us"])

    def set_pacing(self, realtime: bool | str) -> None:
        """True/"realtime": board time held to wall time; False/"free": as fast as the CPU
        allows; "lockstep": the board holds and only runs when `advance_us` grants time."""
        if isinstance(realtime, str):
            if realtime not in ("realtime", "free", "lockstep"):
                raise ValueError(f"pacing must be realtime, free or lockstep, not {realtime!r}")
            self._req("pacing", mode=realtime)
        else:
            self._req("pacing", realtime=bool(realtime))

    def advance_us(self, us: float, timeout_s: float = 60.0) -> float:
        """Lock-step: run `us` more board microseconds, return the board time reached."""
        return float(self._req("advance", timeout_s=timeout_s, us=float(us))["t_us"])

    def step_to(self, t_board_us: float, timeout_s: float = 60.0) -> float:
        """Run until board time t_board_us, then hold there (lock-step co-simulation)."""
        return float(self._req("step_to", timeout_s=timeout_s, t_us=float(t_board_us))["t_us"])

    def release(self) -> None:
        """Leave lock-step: run freely (paced or not) again."""
        self._req("release")

    def pin(self, pin: str) -> bool:
        """Level of any MCU pin, e.g. "B5" (the Uno's LED, D13)."""
        return bool(self._req("pin", pin=pin)["level"])

    def save_eeprom(self) -> None:
        self._req("eeprom_save")

    # -------------------------------------------------------------------- events

    def on_servo(self, callback: Callable[[ServoReading], None]) -> None:
        """Call `callback(ServoReading)` (from the listener thread) on every pulse change."""
        self._servo_cbs.append(callback)

    def on_reset(self, callback: Callable[[str, float], None]) -> None:
        """Call `callback(cause, t_board_us)` whenever the MCU resets."""
        self._reset_cbs.append(callback)

    def latest_servo(self) -> ServoReading | None:
        """The last pulse change seen, without a socket round trip (cheap at 1 kHz)."""
        return self._latest_servo

    def wait_servo(self, predicate: Callable[[ServoReading], bool], timeout_s: float) -> ServoReading:
        """Block until a pulse change satisfies `predicate` (or the current one does)."""
        deadline = time.monotonic() + timeout_s
        with self._servo_cond:
            while self._latest_servo is None or not predicate(self._latest_servo):
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"servo condition not met in {timeout_s} s "
                                       f"(last {self._latest_servo})")
                self._servo_cond.wait(left)
            return self._latest_servo

    def _on_event(self, ev: dict[str, Any]) -> None:
        if ev["event"] == "servo":
            r = ServoReading(float(ev["pulse_us"]), float(ev["period_us"]), float(ev["t_us"]))
            with self._servo_cond:
                self._latest_servo = r
                self._servo_cond.notify_all()
            for cb in list(self._servo_cbs):
                cb(r)
        elif ev["event"] == "reset":
            for cb in list(self._reset_cbs):
                cb(str(ev["cause"]), float(ev["t_us"]))
