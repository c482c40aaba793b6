"""A small kinematic bench station for state-machine tests, with fault injection.

Real in-process devices (not mocks of the simulator): a mass ledger shared by two scales,
an arm that tracks its pose, a gripper with an aperture and a stall load, a camera that
renders a height-field pile. The lifted mass follows a fixed geometric rule: the pile's
areal density times the gap area (aperture x plate width), limited by what is left; the
part between the plates beyond `return_fraction` falls back when the plates reopen.
Failure paths (stall, unsettled scale, arm fault, camera fault) are switched on per test.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field

import numpy as np
from snp_host.interfaces import (
    DepthFrame,
    DeviceError,
    Intrinsics,
    MassReading,
    MoveResult,
    Pose,
    SpreadResult,
)


@dataclass
class Ledger:
    pile_g: float = 60.0
    held_g: float = 0.0
    tray_g: float = 0.0
    areal_g_mm2: float = 0.004   # lifted mass per mm^2 of gap
    faults: set[str] = field(default_factory=set)
    spread_limit_mm: float | None = None  # material round the plates stops the spread here
    return_fraction: float = 0.4  # share of the held mass a partial opening lets fall back
    spill_fraction: float = 0.0   # share that falls back into the pile on the way to the tray
    drape_clear_z_mm: float = 0.0  # held material lies on the pile while the arm is below this
    clumps_g: list[float] = field(default_factory=list)  # extra mass tangled onto each next grasp
    log: list[str] = field(default_factory=list)


class BenchScale:
    def __init__(self, ledger: Ledger, which: str, arm: BenchArm | None = None) -> None:
        self.ledger, self.which, self.offset, self.arm = ledger, which, 0.0, arm
        self.timeouts_s: list[float] = []

    def _raw(self) -> float:
        return self.ledger.pile_g if self.which == "pile" else self.ledger.tray_g

    def tare(self) -> None:
        self.offset = self._raw()

    def mass_g(self, window_s: float = 0.5, settle_std_g: float = 0.05,
               timeout_s: float = 5.0) -> MassReading:
        if f"{self.which}_scale_fault" in self.ledger.faults:
            raise DeviceError(f"{self.which} scale: HX711 not ready")
        self.timeouts_s.append(timeout_s)
        settled = f"{self.which}_unsettled" not in self.ledger.faults
        raw = self._raw()
        if self.which == "pile" and self.ledger.held_g > 0 and self.arm is not None \
                and self.arm.pose().z_mm < self.ledger.drape_clear_z_mm:
            settled, raw = False, raw + 0.5 * self.ledger.held_g  # half the portion still on the pile
        return MassReading(raw - self.offset, 0.01 if settled else 1.0, 10, settled)


class BenchArm:
    def __init__(self, ledger: Ledger) -> None:
        self.ledger = ledger
        self._pose = Pose(0.0, 0.0, 150.0, 0.0)
        self._stop = threading.Event()
        self.delay_s = 0.0

    def move_to(self, pose: Pose, speed_mm_s: float, stop_force_n: float | None = None) -> Pose:
        if "arm_fault" in self.ledger.faults:
            raise DeviceError("arm: joint limit")
        t_end = time.monotonic() + self.delay_s
        while time.monotonic() < t_end:
            if self._stop.is_set():
                return self._pose  # halted where it was
            time.sleep(0.002)
        if "arm_short" in self.ledger.faults:
            pose = Pose(pose.x_mm, pose.y_mm, pose.z_mm + 20.0, pose.yaw_deg)
        if stop_force_n is not None and "arm_lands" in self.ledger.faults:
            pose = Pose(pose.x_mm, pose.y_mm, pose.z_mm + 8.0, pose.yaw_deg)  # on material
        self._pose = pose
        self.ledger.log.append(f"arm {pose.x_mm:.0f},{pose.y_mm:.0f},{pose.z_mm:.0f}")
        return pose

    def pose(self) -> Pose:
        return self._pose

    def stop(self) -> None:
        self._stop.set()


class BenchGripper:
    max_aperture_mm = 71.12

    def __init__(self, ledger: Ledger, arm: BenchArm, plate_width_mm: float = 20.0) -> None:
        self.ledger, self.arm, self.plate_width_mm = ledger, arm, plate_width_mm
        self._ap = 0.0
        self._gap_at_pick = 0.0

    def aperture_mm(self) -> float:
        return self._ap

    def _in_pile(self) -> bool:
        return self.arm.pose().z_mm < 40.0

    def move_to(self, aperture_mm: float, speed_mm_s: float) -> MoveResult:
        if not 0.0 <= aperture_mm <= self.max_aperture_mm:
            raise ValueError(f"aperture {aperture_mm} out of range")
        if "gripper_fault" in self.ledger.faults:
            raise DeviceError("gripper: servo fault")
        if "stall_open" in self.ledger.faults and aperture_mm > self._ap:
            return MoveResult(False, self._ap + 0.3 * (aperture_mm - self._ap), 0.1)
        if aperture_mm < self._ap and self._in_pile():
            self._grasp(self._ap)
            self._ap = 2.0
            self.ledger.log.append("grasp")
            return MoveResult(False, self._ap, 0.1)  # stalled on the material: the grasp
        if aperture_mm > self._ap and self.ledger.held_g > 0 and not self._in_pile():
            self._release(aperture_mm)
        self._ap = aperture_mm
        return MoveResult(True, aperture_mm, 0.1)

    def spread(self, max_mm: float, open_speed_mm_s: float, dwell_s: float, close_mm: float,
               close_speed_mm_s: float) -> SpreadResult:
        lim = self.ledger.spread_limit_mm
        reached = max_mm if lim is None else min(max_mm, lim)
        self.ledger.log.append(f"spread {reached:.1f}")
        # Spreading separates the tangle: the gap that closes keeps the planned aperture's share.
        self._grasp(self._ap)
        self._ap = 2.0
        return SpreadResult(reached, self._ap, reached >= max_mm - 0.5, {"open": 0.1, "close": 0.1})

    def _grasp(self, gap_mm: float) -> None:
        m = self.ledger.areal_g_mm2 * gap_mm * self.plate_width_mm * 3.0
        m = min(self.ledger.pile_g, m + (self.ledger.clumps_g.pop(0) if self.ledger.clumps_g else 0.0))
        self.ledger.pile_g -= m
        self.ledger.held_g += m
        self._gap_at_pick = gap_mm

    def _release(self, aperture_mm: float) -> None:
        over_tray = self.arm.pose().x_mm > 100.0
        if aperture_mm >= 60.0 or over_tray:
            m = self.ledger.held_g
        else:  # partial opening: a share falls back
            m = self.ledger.return_fraction * self.ledger.held_g
        self.ledger.held_g -= m
        if over_tray:
            spilt = self.ledger.spill_fraction * m
            self.ledger.tray_g += m - spilt
            self.ledger.pile_g += spilt
        else:
            self.ledger.pile_g += m

    def stop(self) -> None:
        return None


class BenchCamera:
    def __init__(self, ledger: Ledger) -> None:
        self.ledger = ledger

    def capture(self) -> DepthFrame:
        if "camera_fault" in self.ledger.faults:
            raise DeviceError("camera: timeout")
        k = Intrinsics(400.0, 400.0, 80.0, 60.0, 160, 120)
        yy, xx = np.mgrid[0:120, 0:160]
        h = np.zeros((120, 160))
        for cy in (40, 80):  # clumps 60 mm apart inside the container: room for the plates
            for cx in (50, 80, 110):
                h = np.maximum(h, 25.0 * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * 2.5 ** 2)))
        h *= self.ledger.pile_g > 0
        depth = (600.0 - h).astype(np.uint16)
        return DepthFrame(depth, k, 600.0)

    def close(self) -> None:
        return None


class BenchVibrator:
    def __init__(self, ledger: Ledger) -> None:
        self.ledger = ledger

    def vibrate(self, duty: float, duration_s: float) -> None:
        self.ledger.log.append(f"vibrate {duty} {duration_s}")


def bench_devices(ledger: Ledger | None = None):  # -> (Devices, Ledger)
    from snp_host.orchestrator import Devices

    ledger = ledger or Ledger()
    arm = BenchArm(ledger)
    return Devices(camera=BenchCamera(ledger), arm=arm, gripper=BenchGripper(ledger, arm),
                   scale=BenchScale(ledger, "tray"), pile_scale=BenchScale(ledger, "pile", arm),
                   vibrator=BenchVibrator(ledger), firmware_version="bench-1"), ledger


def make_bench_station(material: str, protrusion_mm, seed: int, config):
    """Experiment station factory ("bench:make_bench_station") over the bench devices."""
    from snp_host.orchestrator.experiments.worker import StationHandle

    devices, ledger = bench_devices()

    def reset(trial_seed: int) -> dict:
        rng = np.random.default_rng(trial_seed)
        ledger.pile_g, ledger.held_g, ledger.tray_g = 60.0, 0.0, 0.0
        # more protrusion, more tangle: the bench's stand-in for the lifted-mass spread
        ledger.areal_g_mm2 = 0.004 * (1.0 + (0.05 + 0.01 * (protrusion_mm or 5.0)) * rng.normal())
        ledger.faults.clear()
        devices.arm._pose = Pose(0.0, 0.0, 150.0, 0.0)
        return {"source": "bench", "seed": trial_seed}

    return StationHandle(devices=devices, reset_pile=reset)


def make_slow_bench_station(material: str, protrusion_mm, seed: int, config, reset_s: float = 0.02):
    """The bench station with a 20 ms pile reset, so that a kill lands mid-experiment."""
    import time as _time

    h = make_bench_station(material, protrusion_mm, seed, config)
    reset = h.reset_pile

    def reset_slowly(trial_seed: int) -> dict:
        _time.sleep(reset_s)
        return reset(trial_seed)

    h.reset_pile = reset_slowly
    return h


def make_slower_bench_station(material: str, protrusion_mm, seed: int, config):
    """Trials of about a second, like the simulator's, so a stop lands mid-trial."""
    return make_slow_bench_station(material, protrusion_mm, seed, config, reset_s=1.0)


def make_flat_bench_station(material: str, protrusion_mm, seed: int, config):
    """A bench whose picks weigh slightly less at wider apertures: no model can be inverted."""
    h = make_bench_station(material, protrusion_mm, seed, config)
    grip = h.devices.gripper
    real_grasp, real_reset = grip._grasp, h.reset_pile

    def shrinking_grasp(gap_mm: float) -> None:
        real_grasp(40.0 - 0.1 * gap_mm)

    def reset(trial_seed: int) -> dict:
        out = real_reset(trial_seed)
        grip.ledger.areal_g_mm2 = 0.004  # no spread between trials
        return out

    grip._grasp = shrinking_grasp
    h.reset_pile = reset
    return h
