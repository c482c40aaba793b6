"""Bring-up operations behind `snp device ...` and `snp calibrate ...`: each opens the
board, does one thing, and returns a plain dict (what `--json` prints)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from snp_host.device.board import Board


def _open(port: str, rate_sps: int = 80) -> Board:
    """Open for a bring-up command. The previous command's session ended without a goodbye,
    so the board has latched HEARTBEAT_LOSS by now: a new session clears that one fault
    (and says so); every other latched fault stays for the user to see and clear."""
    b = Board.open(port, rate_sps=rate_sps)
    try:
        if "HEARTBEAT_LOSS" in b.faults():
            b.clear_faults(["HEARTBEAT_LOSS"])
            b.cleared_on_open = ["HEARTBEAT_LOSS"]
    except BaseException:
        b.close()
        raise
    return b


def info(port: str) -> dict[str, Any]:
    with _open(port) as b:
        out = b.info.as_dict()
        out["config"] = b.config.all()
        st = b.gripper.state()
        out["state"] = getattr(st.state, "name", str(st.state))
        out["faults"] = [f.name for f in type(st.faults) if f & st.faults]
        out["aperture_mm"] = float(st.aperture_mm)
        out["pulse_us"] = int(st.pulse_us)
        out["cleared_on_open"] = b.cleared_on_open
        return out


def move(port: str, aperture_mm: float, speed_mm_s: float) -> dict[str, Any]:
    with _open(port) as b:
        r = b.gripper.move_to(aperture_mm, speed_mm_s)
        st = b.gripper.state()
        return {"reached": r.reached, "aperture_mm": r.aperture_mm, "duration_s": r.duration_s,
                "pulse_us": int(st.pulse_us), "target_mm": aperture_mm, "speed_mm_s": speed_mm_s}


def spread(port: str, max_mm: float | None, close_mm: float | None, open_speed_mm_s: float,
           close_speed_mm_s: float, dwell_s: float) -> dict[str, Any]:
    with _open(port) as b:
        g = b.gripper
        r = g.spread(g.max_aperture_mm if max_mm is None else max_mm, open_speed_mm_s, dwell_s,
                     g.min_aperture_mm if close_mm is None else close_mm, close_speed_mm_s)
        phases = [{"phase": getattr(p.phase, "name", str(p.phase)).lower(),
                   "aperture_mm": float(p.aperture_mm), "elapsed_s": float(p.elapsed_s)}
                  for p in g.last_phases]
        return {"max_reached_mm": r.max_reached_mm, "final_mm": r.final_mm,
                "reached_max": r.reached_max, "phase_s": r.phase_s, "phases": phases}


def stream(port: str, seconds: float, rate_sps: int = 80) -> dict[str, Any]:
    if not seconds > 0:
        raise ValueError("--seconds must be > 0")
    with _open(port, rate_sps) as b:
        ring = b.link.ring
        b.scale.ensure_streaming()
        start = ring.stats()
        t0 = time.monotonic()
        for _batch in b.scale.stream(duration_s=seconds):
            pass
        w = ring.since(0)
        keep = w.epoch == ring.epoch
        tb = w.t_board_us[keep]
        if tb.size:
            keep[keep] = tb < tb[0] + seconds * 1e6  # exactly the streamed span
        counts = w.counts[keep].tolist()
        t_board = w.t_board_us[keep].tolist()
        b.scale.stop_streaming()
        end = ring.stats()
        span_s = (t_board[-1] - t_board[0]) / 1e6 if len(t_board) > 1 else 0.0
        arr = np.asarray(counts, dtype=np.float64)
        return {
            "count": len(counts), "seconds_board": span_s,
            "seconds_wall": time.monotonic() - t0,
            "rate_sps": (len(counts) - 1) / span_s if span_s > 0 else math.nan,
            "lost": end.lost - start.lost, "duplicated": end.duplicated - start.duplicated,
            "min_counts": int(arr.min()) if arr.size else None,
            "mean_counts": float(arr.mean()) if arr.size else None,
            "max_counts": int(arr.max()) if arr.size else None,
        }


def calibrate_scale(port: str, known_g: float,
                    prompt: Callable[[str], object] | None = None) -> dict[str, Any]:
    """Tare (empty scale), then calibrate with `known_g` on it; `prompt` waits for the user."""
    with _open(port) as b:
        if prompt is not None:
            prompt("Empty the scale, then press Enter to tare... ")
        b.scale.tare()
        if prompt is not None:
            prompt(f"Place the {known_g} g reference mass, then press Enter... ")
        cpg = b.scale.calibrate(known_g)
        reading = b.scale.mass_g(window_s=0.5, settle_std_g=0.05, timeout_s=5.0)
        return {"counts_per_g": cpg, "offset_counts": b.scale.offset_counts,
                "check_mass_g": reading.mass_g, "check_std_g": reading.std_g,
                "stored": "EEPROM (board persisted the calibration)"}


CAL_KEYS = (("SERVO_CAL0_MM", "SERVO_CAL0_US"), ("SERVO_CAL1_MM", "SERVO_CAL1_US"),
            ("SERVO_CAL2_MM", "SERVO_CAL2_US"))


def check_gripper_points(points: list[tuple[float, float]]) -> None:
    """Aperture must grow strictly and the pulse change strictly one way (monotonic table)."""
    if len(points) != len(CAL_KEYS):
        raise ValueError(f"the board's table has {len(CAL_KEYS)} points, got {len(points)}")
    mm = [p[0] for p in points]
    us = [p[1] for p in points]
    if any(b <= a for a, b in zip(mm, mm[1:], strict=False)):
        raise ValueError(f"apertures must increase strictly: {mm}")
    d = [b - a for a, b in zip(us, us[1:], strict=False)]
    if not (all(x > 0 for x in d) or all(x < 0 for x in d)):
        raise ValueError(f"pulses must change monotonically with aperture: {us}")


def calibrate_gripper(port: str, points: list[tuple[float, float]] | None,
                      verify_speed_mm_s: float = 50.0) -> dict[str, Any]:
    """Write the (mm, us) table, persist it, then move to each point and read the pulse back."""
    with _open(port) as b:
        if points is None:
            points = [(b.config.get(k_mm), b.config.get(k_us)) for k_mm, k_us in CAL_KEYS]
        check_gripper_points(points)
        for (k_mm, k_us), (mm, us) in zip(CAL_KEYS, points, strict=True):
            b.config.set(k_mm, mm)
            b.config.set(k_us, us)
        b.config.save()
        b.gripper.refresh_limits()
        verify = []
        for mm, us in points:
            target = min(max(mm, b.gripper.min_aperture_mm), b.gripper.max_aperture_mm)
            r = b.gripper.move_to(target, verify_speed_mm_s)
            verify.append({"aperture_mm": r.aperture_mm, "expected_pulse_us": us,
                           "pulse_us": int(b.gripper.state().pulse_us)})  # what the servo gets
        return {"points": [{"aperture_mm": mm, "pulse_us": us} for mm, us in points],
                "stored": "EEPROM", "verify": verify}
