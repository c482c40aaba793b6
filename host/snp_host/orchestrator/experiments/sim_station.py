"""The simulated station (snp_sim backends) as an experiment station factory."""

from __future__ import annotations

from typing import Any

from snp_host.config import StationConfig
from snp_host.orchestrator.experiments.worker import StationHandle


def make_sim_station(material: str, protrusion_mm: float | None, seed: int,
                     config: StationConfig) -> StationHandle:
    """Built by `snp_sim.devices.sim_devices`, like `snp sim trial`, so the pile mass and the
    plate geometry come from the station config (they once came from built-in defaults
    here, and a `--set` of either reached only the planner)."""
    from snp_sim.devices import sim_devices

    st, devices = sim_devices(material, protrusion_mm, seed, config)
    pile = devices.extras["pile_reset"]

    def reset(trial_seed: int) -> dict[str, Any]:
        return pile.reset_pile(material, protrusion_mm, trial_seed)

    return StationHandle(devices=devices, reset_pile=reset, close=st.close)
