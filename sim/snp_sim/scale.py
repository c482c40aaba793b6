"""`Scale` backend: a load cell under a platform, read like an HX711 at 80 samples/s
(each sample the mean load over its conversion period).

The physical load is the platform mount's constraint force (station.py); the cell adds
Gaussian noise (default 0.02 g per sample, a 10 kg parallel-beam cell on a 24-bit HX711 at
gain 128) and a full-scale nonlinearity term (default 0: the paper's 0.05 % combined error
of 10 kg is a bound, not a per-reading error).
"""

from __future__ import annotations

import numpy as np
from snp_host.interfaces import MassReading

from snp_sim.station import SimStation


class SimScale:
    def __init__(self, station: SimStation, platform: str = "container", noise_g: float = 0.02,
                 rate_hz: float = 80.0, seed: int = 0, nonlinearity_frac: float = 0.0) -> None:
        if platform not in ("container", "tray"):
            raise ValueError(f"platform must be container or tray, got {platform!r}")
        self.station = station
        self.platform = platform
        self.noise_g = noise_g
        self.rate_hz = rate_hz
        self.nonlinearity_frac = nonlinearity_frac
        self.reseed(seed)
        self._tare_g = 0.0

    def reseed(self, seed: int) -> None:
        """Cell noise from `seed` on, as in a scale built for that trial."""
        self._rng = np.random.default_rng([seed, 3 if self.platform == "container" else 4])

    def raw_load_g(self) -> float:
        st = self.station
        g = st.container_load_g() if self.platform == "container" else st.tray_load_g()
        return g * (1.0 + self.nonlinearity_frac * g / 10000.0)

    def sample_g(self, load_g: float | None = None) -> float:
        """One reading: of `load_g` (default the load now), with the cell's noise."""
        g = self.raw_load_g() if load_g is None else load_g
        return g + float(self._rng.normal(0.0, self.noise_g)) - self._tare_g

    def _window(self, window_s: float) -> np.ndarray:
        """`window_s` of samples, each the mean load over its conversion period: an HX711
        integrates over its 12.5 ms at 80 SPS, which also averages Bullet's step-to-step
        contact jitter on an awake heap (s.d. 1.45 g on a 60 g rocket heap, 0.27 g averaged)."""
        st = self.station
        n = max(1, int(round(window_s * self.rate_hz)))
        every = max(1, int(round(1.0 / (self.rate_hz * st.settings.dt_s))))
        out = np.zeros(n)
        for k in range(n):
            load_g = 0.0
            for _ in range(every):
                st.step(1)
                load_g += self.raw_load_g()
            out[k] = self.sample_g(load_g / every)
        return out

    def tare(self) -> None:
        self._tare_g = 0.0
        self._tare_g = float(np.mean(self._window(0.25)))

    def mass_g(self, window_s: float = 0.5, settle_std_g: float = 0.05,
               timeout_s: float = 5.0) -> MassReading:
        if window_s <= 0 or timeout_s <= 0:
            raise ValueError("window and timeout must be positive")
        st = self.station
        t_end = st.sim_time_s + timeout_s
        while True:
            w = self._window(window_s)
            std = float(np.std(w))
            settled = std <= settle_std_g
            if settled or st.sim_time_s >= t_end:
                return MassReading(float(np.mean(w)), std, len(w), settled, st.sim_time_s)
