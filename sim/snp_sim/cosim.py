"""Co-simulation: the real firmware in the emulator, in lock-step with the pybullet station.

The emulated board's servo pulse drives the simulated gripper (`set_servo_pulse_us`),
and the simulated pile platform's load drives the emulated HX711 (`set_load_g`). Board
time follows physics time: after every `sync_period_s` of physics the emulator is run
to the same instant (`step_to`), so a slew, a dwell or a tare lasts as long for the
firmware as for the physics, however fast this machine is. When nothing steps the
physics for a while (the host idles between picks), the board is released to run in
real time so that its heartbeats with the host go on; the next step re-anchors it.

The host still talks to the board only through the pty with the device link, exactly
as to a real Arduino. A host call that waits on the board (a move, a spread, a tare,
a settled reading) must let physics run meanwhile: `CoSimulation.run_blocking` runs it
on a worker thread while the caller's thread steps the station, which keeps every
pybullet call on one thread at a time.

The vibrator pin is read at every sync too: the physics shakes the container whenever, and
only while, the pin is on (SimStation.vibrate's model), whoever switched it: a reset or the
firmware's safe state stops the shaking at the second off reading (two sync periods), a
pulled board at once.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

from snp_host.interfaces import DeviceError, MassReading, MoveResult, SpreadResult

from snp_sim.emulator import Emulator, EmulatorError
from snp_sim.station import SimStation

T = TypeVar("T")


class _PinOff(Exception):
    """Ends a shake from inside its physics step: the vibrator pin went off (or the board away)."""


@dataclass(frozen=True)
class Shake:
    """One span of shaking physics, as the world saw it (board time, us)."""

    duty: float
    start_board_us: float
    end_board_us: float
    ended_by: str   # "pin_off" | "board_gone" | "max_s"


class CoSimStation(SimStation):
    """A SimStation whose physics steps also advance an attached emulated board."""

    _board: Emulator | None = None
    _resetting = False
    _anchored = False
    _shaking = False
    pin_duty = 0.0   # the vibrator pin at the last sync (0: off)
    _shake_duty = 0.0  # what the physics shakes at
    _off_since_us: float | None = None  # board time of the first off reading while shaking
    MAX_SHAKE_S = 61.0  # the firmware's longest run is 60 s: one shake covers any run

    def attach_board(self, board: Emulator, sync_period_s: float = 0.02,
                     idle_release_s: float = 0.15, load_tau_s: float = 0.25) -> None:
        """`sync_period_s`: one servo frame (50 Hz), the rate at which a pulse can change at
        all, so syncing faster buys nothing. `load_tau_s`: the load cell's first-order response. Bullet's contact forces on a
        resting pile jitter by ~0.4 g from step to step, a solver artefact no real beam cell
        shows: the filter stands for the cell and platform's mechanical low-pass."""
        with self.lock:
            self._board = board
            self._load_tau_s = load_tau_s
            self._load_g: float | None = None
            self._load_t_s = 0.0   # sim time of the load filter's last update
            self._resetting = False
            self._sync_period_s = sync_period_s
            self._sync_steps = self._steps_per_sync(self.settings.dt_s)
            self._pending_steps = 0
            self.pin_duty = 0.0
            self.shakes: list[Shake] = []
            self._anchored = False
            self._offset_us = 0.0
            self._last_step_wall = time.monotonic()
            self.sync_count = 0
            self.sync_wall_s = 0.0
        self._idle_release_s = idle_release_s
        self._idle_stop = threading.Event()
        self._idle_thread = threading.Thread(target=self._idle_loop, name="cosim-idle",
                                             daemon=True)
        self._idle_thread.start()

    def detach_board(self) -> None:
        idle_stop = getattr(self, "_idle_stop", None)
        if idle_stop is not None:  # also when the board went away on its own
            idle_stop.set()
            self._idle_thread.join(timeout=2.0)
        board = self._board
        if board is None:
            return
        with self.lock:
            if self._anchored and board.running:
                board.set_pacing(True)
            self._board = None

    def close(self) -> None:
        self.detach_board()
        super().close()

    def reset_pile(self, seed: int) -> None:
        # Rebuilding the world restarts physics time at 0 and the load is meaningless while
        # the pile is placed: keep the board out of it and re-anchor on the next step.
        with self.lock:
            self._resetting = True
            board = self._board
            if board is not None and self._anchored and board.running:
                board.set_pacing(True)  # a rebuild can take seconds: keep the board alive
                self._anchored = False
            try:
                super().reset_pile(seed)
            finally:
                self._resetting = False
                self._anchored = False
                self._pending_steps = 0
                self._load_g = None

    def _steps_per_sync(self, dt_s: float) -> int:
        return max(1, int(round(self._sync_period_s / dt_s)))

    def step(self, n: int = 1) -> None:
        board = self._board
        if board is None or self._resetting:
            if self._shaking and board is None:
                raise _PinOff("board_gone")
            super().step(n)
            return
        with self.lock:
            if not self._anchored:
                # Board time ran in real time while we idled: hold it, continue from there.
                try:
                    board.set_pacing("lockstep")
                    self._offset_us = board.board_time_us() - self.sim_time_s * 1e6
                    self._anchored = True
                except EmulatorError:
                    self._board_gone()
            while n > 0:
                per_sync = self._steps_per_sync(self._dt_s)  # the shake runs at another step
                m = max(1, min(n, per_sync - self._pending_steps))
                super().step(m)
                n -= m
                self._pending_steps += m
                if self._pending_steps >= per_sync and self._board is not None:
                    self._sync(board)
                    if self._shaking and self._board is None:
                        raise _PinOff("board_gone")
                    if self._shaking and self.pin_duty <= 0.0:
                        # Off at the second off reading in a row, dated to the first: the
                        # emulator's duty meter reads a steady run as 0 for a sync now and
                        # then (a mid-run split seen in CI), and a spinning motor does not
                        # stop within 20 ms either.
                        if self._off_since_us is not None:
                            raise _PinOff("pin_off")
                        self._off_since_us = self._board_time_us()
                    elif self._shaking:
                        self._off_since_us = None
                    if self._shaking and self.pin_duty > self._shake_duty + 0.02:
                        raise _PinOff("duty_up")
            self._last_step_wall = time.monotonic()
        if not self._shaking and self.pin_duty > 0.0:
            self._shake()  # outside the lock: each of its steps takes it, as any step does

    def _shake(self) -> None:
        """Shake while the pin stays on: SimStation.vibrate's physics, ended from its own step
        by the second sync in a row that finds the pin off (its settle skipped: physics just
        goes on).

        The emulator's meter under-reads the duty at about one sync in four (0.01-0.4 for a
        steady 0.90, measured), never over: a higher reading restarts the shake at it."""
        start_us = self._board_time_us()
        ended_by = "max_s"
        self._shaking = True
        self._off_since_us = None
        try:
            while True:
                self._shake_duty = self.pin_duty
                try:
                    self.vibrate(self._shake_duty, self.MAX_SHAKE_S)
                    break
                except _PinOff as why:
                    self._use_physics(self.settings)
                    if str(why) != "duty_up":
                        ended_by = str(why)
                        break
        finally:
            self._shaking = False
        end_us = self._board_time_us()
        if ended_by == "pin_off" and self._off_since_us is not None:
            end_us = self._off_since_us
        self.shakes.append(Shake(self._shake_duty, start_us, end_us, ended_by))

    def _board_time_us(self) -> float:
        """Board time as physics time maps to it (no round trip; exact while anchored)."""
        return self.sim_time_s * 1e6 + self._offset_us

    def _board_gone(self) -> None:
        """The emulated board stopped (closed, crashed, unplugged): physics goes on without
        it, as a station's does when its Arduino is pulled; the host's link notices the
        silence itself and fails what waits on the board (a DeviceError, trial stored)."""
        self._board = None
        self._anchored = False
        self.pin_duty = 0.0  # a pulled (USB-powered) board's motor stops with it

    def _sync(self, board: Emulator) -> None:
        t0 = time.perf_counter()
        self._pending_steps = 0
        try:  # the board: its time, its servo pulse in, the container's load out
            board.step_to(self.sim_time_s * 1e6 + self._offset_us)
            pulse_us = board.servo().pulse_us
            if pulse_us > 0:  # 0 until the firmware has started the PWM
                self.set_servo_pulse_us(pulse_us)
            raw_g = self.container_load_g()
            if self._load_g is None:
                self._load_g = raw_g
            else:
                # The simulated time since the last sync: a sync spans more time while a
                # shake runs at the pile's coarser step.
                dt_s = self.sim_time_s - self._load_t_s
                self._load_g += (raw_g - self._load_g) * (1.0 - math.exp(-dt_s / self._load_tau_s))
            self._load_t_s = self.sim_time_s
            board.set_load_g(self._load_g)
            vib = board.vibrator()
            self.pin_duty = vib.duty if vib.on else 0.0
        except EmulatorError:
            self._board_gone()
            return
        self.sync_count += 1
        self.sync_wall_s += time.perf_counter() - t0

    def _idle_loop(self) -> None:
        while not self._idle_stop.wait(self._idle_release_s / 3):
            with self.lock:
                board = self._board
                idle = time.monotonic() - self._last_step_wall > self._idle_release_s
                if board is not None and self._anchored and idle and board.running:
                    try:
                        board.set_pacing(True)  # real time, so heartbeats go on
                    except EmulatorError:
                        self._board_gone()
                    self._anchored = False


class CoSimTimeout(DeviceError, TimeoutError):
    """A board-waiting call outlived its wall-clock budget: a device failure for the cycle
    (its trial is stored), still a TimeoutError for anyone catching that."""


class CoSimulation:
    """Pairs a CoSimStation with its board; runs board-waiting host calls with physics."""

    def __init__(self, station: CoSimStation, board: Emulator) -> None:
        self.station = station
        self.board = board
        station.attach_board(board)

    def run_blocking(self, fn: Callable[..., T], *args: Any, timeout_s: float = 120.0,
                     **kwargs: Any) -> T:
        """Call fn(*args) on a worker thread, stepping physics (and so the board) meanwhile."""
        box: dict[str, Any] = {}

        def work() -> None:
            try:
                box["value"] = fn(*args, **kwargs)
            except BaseException as exc:  # re-raised in the caller's thread
                box["error"] = exc

        worker = threading.Thread(target=work, name="cosim-call", daemon=True)
        worker.start()
        deadline = time.monotonic() + timeout_s
        while worker.is_alive():
            if time.monotonic() > deadline:
                raise CoSimTimeout(f"{getattr(fn, '__name__', fn)} did not finish in {timeout_s} s")
            self.station.step(self.station._sync_steps)
        if "error" in box:
            raise box["error"]
        return box["value"]

    def close(self) -> None:
        self.station.detach_board()


class CoSimGripper:
    """The board's gripper (BoardGripper over the pty), with physics running during moves."""

    def __init__(self, board_gripper: Any, cosim: CoSimulation) -> None:
        self._g = board_gripper
        self._cosim = cosim
        self.max_aperture_mm = float(board_gripper.max_aperture_mm)

    def aperture_mm(self) -> float:
        return float(self._g.aperture_mm())

    def move_to(self, aperture_mm: float, speed_mm_s: float) -> MoveResult:
        return self._cosim.run_blocking(self._g.move_to, aperture_mm, speed_mm_s)

    def spread(self, max_mm: float, open_speed_mm_s: float, dwell_s: float, close_mm: float,
               close_speed_mm_s: float) -> SpreadResult:
        return self._cosim.run_blocking(self._g.spread, max_mm, open_speed_mm_s, dwell_s,
                                        close_mm, close_speed_mm_s)

    def stop(self) -> None:
        self._g.stop()  # any thread; the board runs freely when physics is idle


class CoSimScale:
    """The board's HX711 scale, weighing the simulated pile platform."""

    def __init__(self, board_scale: Any, cosim: CoSimulation) -> None:
        self._s = board_scale
        self._cosim = cosim

    def tare(self) -> None:
        self._cosim.run_blocking(self._s.tare)

    def mass_g(self, window_s: float = 0.5, settle_std_g: float = 0.05,
               timeout_s: float = 5.0) -> MassReading:
        return self._cosim.run_blocking(self._s.mass_g, window_s, settle_std_g, timeout_s)

    def calibrate(self, known_g: float) -> Any:
        return self._cosim.run_blocking(self._s.calibrate, known_g)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._s, name)  # stream(), stats: no waiting on the board


class CoSimVibrator:
    """The board's vibrator: the firmware runs the motor for duration_s of board time and
    switches it off itself; the co-simulation shakes the container while the pin is on."""

    def __init__(self, board_vibrator: Any, cosim: CoSimulation) -> None:
        self._v = board_vibrator
        self._cosim = cosim

    def vibrate(self, duty: float, duration_s: float) -> None:
        self._cosim.run_blocking(self._v.vibrate, duty, duration_s)
        try:
            pin = self._cosim.board.vibrator()   # the simulated pin: the emulator itself
        except EmulatorError as exc:              # gone (board pulled) after its last reply
            raise DeviceError(f"vibrator: the board is gone: {exc}") from exc
        if pin.on:  # vibrate_done is sent after the pin is switched off
            raise DeviceError(f"vibrator: the board reported the run done, its pin is still "
                              f"on (duty {pin.duty:.2f})")
