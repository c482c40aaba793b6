"""`Scale` on the board: raw HX711 counts streamed into the link's ring, converted here.

The board owns the tare (it averages and reports when its samples are in) and persists the
calibration; counts/g is computed here (protocol 2) from the streamed samples against the tare,
checked, and stored with config_set + config_save. The host converts counts with the board's
current offset and counts/g and does the windowed averaging and settle detection, with the
window and threshold explicit in every call.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
import snp_protocol as sp

from snp_host.device.config import BoardConfig
from snp_host.device.errors import CommandRejected
from snp_host.device.link import DeviceLink
from snp_host.interfaces import DeviceError, MassCallback, MassReading

# Calibration sanity (as the firmware checked it before protocol 2): the reference mass must move
# the mean by at least this many counts and by 10x the peak-to-peak noise of the samples.
CAL_MIN_DELTA_COUNTS = 500
CAL_NOISE_FACTOR = 10
SATURATED_HIGH, SATURATED_LOW = 0x7FFFFF, -0x800000


class BoardScale:
    """Implements snp_host.interfaces.Scale (plus calibrate and streaming)."""

    def __init__(self, link: DeviceLink, rate_sps: int = 80, gain: int = 1,
                 batch_samples: int = 4, tare_window_s: float = 0.5) -> None:
        if rate_sps not in (10, 80):
            raise ValueError(f"rate {rate_sps} SPS: the HX711 runs at 10 or 80")
        self.link = link
        self.rate_sps, self.gain, self.batch_samples = rate_sps, gain, batch_samples
        self.tare_window_s = tare_window_s
        self.config = BoardConfig(link)
        self.offset_counts = 0.0
        self.counts_per_g = 1.0
        self.refresh_calibration()

    def refresh_calibration(self) -> None:
        self.offset_counts = self.config.get("LOADCELL_OFFSET_COUNTS")
        self.counts_per_g = self.config.get("LOADCELL_COUNTS_PER_G")
        if self.counts_per_g == 0:
            raise DeviceError("board calibration has counts_per_g = 0: run snp calibrate scale")

    # ----------------------------------------------------------------- streaming

    def ensure_streaming(self) -> None:
        if self.link._stream_params != (self.rate_sps, self.gain, self.batch_samples):
            self.link.start_stream(self.rate_sps, self.gain, self.batch_samples)

    def stop_streaming(self) -> None:
        if self.link._stream_params is not None:
            self.link.stop_stream()

    def to_g(self, counts: np.ndarray | float) -> np.ndarray | float:
        return (np.asarray(counts, dtype=np.float64) - self.offset_counts) / self.counts_per_g

    def _wait_samples(self, total: int) -> None:
        """Wait for the ring to reach `total`; the budget is the link's, in wall time, since
        a sample that never comes means the board or the HX711 failed."""
        if not self.link.ring.wait_total(total, self.link.link_timeout_s):
            raise DeviceError(self._no_samples_reason())

    def _no_samples_reason(self) -> str:
        hb = self.link.last_heartbeat
        faults = [f.name for f in type(hb.faults) if f & hb.faults] if hb is not None else []
        return ("scale: no samples for "
                f"{self.link.link_timeout_s} s" + (f" (board faults: {', '.join(faults)})" if faults else ""))

    def stream(self, duration_s: float | None = None) -> Iterator[list[tuple[float, float]]]:
        """Yield batches of (t_host_s, mass_g) as they arrive, for `duration_s` of board time."""
        self.ensure_streaming()
        mark = self.link.ring.total
        t_end_us: float | None = None
        while True:
            self._wait_samples(mark + 1)
            w = self.link.ring.since(mark)
            mark += len(w)
            if not len(w):
                continue
            if t_end_us is None and duration_s is not None:
                t_end_us = float(w.t_board_us[0]) + duration_s * 1e6
            keep = w.t_board_us < t_end_us if t_end_us is not None else np.ones(len(w), bool)
            g = self.to_g(w.counts[keep])
            batch = [(float(t), float(m)) for t, m in zip(w.t_host_s[keep], g, strict=True)]
            if batch:
                yield batch
            if t_end_us is not None and not keep.all():
                return

    def subscribe(self, callback: MassCallback, stop: Callable[[], bool]) -> None:
        """Run `callback(batch)` for every batch until `stop()` is true (blocking)."""
        for batch in self.stream():
            callback(batch)
            if stop():
                return

    # -------------------------------------------------------------------- Scale

    def mass_g(self, window_s: float = 0.5, settle_std_g: float = 0.05,
               timeout_s: float = 5.0) -> MassReading:
        """Mean over the last `window_s` of samples taken after this call; settled when the
        window's standard deviation is within `settle_std_g`. Slides until settled or
        until `timeout_s` of board time has passed, then returns the last window unsettled."""
        if window_s <= 0 or settle_std_g < 0 or timeout_s < 0:
            raise ValueError("window_s > 0, settle_std_g >= 0 and timeout_s >= 0 required")
        self.ensure_streaming()
        n = max(2, math.ceil(window_s * self.rate_sps))
        mark = self.link.ring.total
        t0_us: float | None = None
        while True:
            self._wait_samples(mark + n)
            w = self.link.ring.since(mark)
            if t0_us is None:
                t0_us = float(w.t_board_us[0])
            last = self.link.ring.last(n)
            if int(last.epoch.min()) != int(last.epoch.max()):
                mark = self.link.ring.total  # stream restarted (board reset): start over
                t0_us = None
                continue
            g = np.asarray(self.to_g(last.counts))
            std = float(g.std(ddof=1))
            settled = std <= settle_std_g
            if settled or float(last.t_board_us[-1]) - t0_us >= timeout_s * 1e6:
                return MassReading(mass_g=float(g.mean()), std_g=std, n_samples=n,
                                   settled=settled, t_s=float(last.t_host_s[-1]))
            # wait for the next batch, then slide
            want = self.link.ring.total + 1
            self._wait_samples(want)

    def tare(self) -> None:
        """The board averages `tare_window_s` of samples; returns when it has (no sleeps)."""
        self.ensure_streaming()
        n = max(1, round(self.tare_window_s * self.rate_sps))
        done = self._average(sp.Tare(n_samples=n), "tare_done", n)
        self.offset_counts = float(done.offset_counts)

    def calibrate(self, known_g: float, n_samples: int | None = None) -> float:
        """With `known_g` on the tared scale: counts/g from the mean of the next `n_samples`
        streamed samples against the tare offset, stored on the board; returns once the board
        reports it in EEPROM (config_saved). Refused (DeviceError, nothing stored) when the
        delta is under CAL_MIN_DELTA_COUNTS or under CAL_NOISE_FACTOR x the samples' peak-to-peak
        noise, when a sample saturated, or when the stream restarted meanwhile."""
        if not 0.01 <= known_g <= 20000:
            raise ValueError(f"known mass {known_g} g outside [0.01, 20000] g")
        n = n_samples or max(1, round(self.tare_window_s * 2 * self.rate_sps))
        if not 1 <= n <= 1000:
            raise ValueError(f"n_samples {n} outside [1, 1000]")
        self.ensure_streaming()
        counts, epochs = self._samples_from_now(n)
        if int(epochs.min()) != int(epochs.max()):
            raise DeviceError("calibrate: the stream restarted (board reset) while averaging")
        if int(counts.max()) >= SATURATED_HIGH or int(counts.min()) <= SATURATED_LOW:
            raise DeviceError("calibrate failed: SATURATED (a sample at the HX711's full scale)")
        delta = float(counts.mean()) - self.offset_counts
        noise = float(counts.max() - counts.min())
        if abs(delta) < max(CAL_MIN_DELTA_COUNTS, CAL_NOISE_FACTOR * noise):
            raise DeviceError(f"calibrate failed: CAL_DELTA_TOO_SMALL (delta {delta:.0f} counts, "
                              f"noise {noise:.0f} counts peak to peak; needs >= "
                              f"{CAL_MIN_DELTA_COUNTS} and >= {CAL_NOISE_FACTOR} x noise)")
        cpg = round(delta / known_g, 3)
        if not -1e6 <= cpg <= 1e6:
            raise DeviceError(f"calibrate failed: {cpg} counts/g outside [-1e6, 1e6]")
        self.config.set("LOADCELL_OFFSET_COUNTS", round(self.offset_counts))
        self.counts_per_g = self.config.set("LOADCELL_COUNTS_PER_G", cpg)
        self.config.save()
        return self.counts_per_g

    def _samples_from_now(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """The counts and stream epochs of the first `n` samples the board takes from now on:
        samples already in flight (batched before this call) are skipped by their board time,
        read from the board itself (a pong's stamp: no clock estimate, which a paused or
        co-simulated board would mislead), and so is the conversion in progress then (it may
        straddle a load change)."""
        self.link.command(sp.Ping(token=0))
        t0_us = self.link.board_stamp_us()  # >= that pong's board time (unwrapped)
        mark = self.link.ring.total
        want = n + 1
        while True:
            w = self.link.ring.since(mark)
            keep = np.flatnonzero(w.t_board_us >= t0_us)
            if len(keep) >= want:
                idx = keep[1:want]
                return w.counts[idx], w.epoch[idx]
            self._wait_samples(mark + len(w) + want - len(keep))

    def _average(self, msg: sp.Message, done_name: str, n: int) -> sp.Message:
        w = self.link.expect(lambda m: m.NAME == done_name, msg.NAME)
        try:
            self.link.command(msg)
        except CommandRejected as exc:
            self.link.cancel(w)
            raise DeviceError(f"{msg.NAME} refused by the board: {exc.code}") from exc
        except BaseException:
            self.link.cancel(w)
            raise
        done = self.link.wait(w, n / self.rate_sps * 2 + 1.0)
        status = getattr(done, "status", None)
        if status is not None and int(status) != 0:
            raise DeviceError(f"{msg.NAME} failed on the board: {getattr(status, 'name', status)}")
        return done
