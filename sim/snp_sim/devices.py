"""The simulated station wired as the orchestrator's `Devices` (camera, arm, gripper, scales)."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from snp_sim.arm import SimArm
from snp_sim.bodies import GripperGeometry
from snp_sim.camera import sim_camera
from snp_sim.gripper import SimGripper
from snp_sim.materials import material as make_material
from snp_sim.scale import SimScale
from snp_sim.settings import ACCURATE, SERVO_SPEED_FILTER_S, SimSettings
from snp_sim.station import Layout, SimStation
from snp_sim.vibrator import SimVibrator


class SimDiagnostics:
    """`trial_diagnostics()` for the cycle's record: the physics' own item counts."""

    def __init__(self, station: SimStation) -> None:
        self.station = station

    def trial_diagnostics(self) -> dict[str, Any]:
        return {"sim": dataclasses.asdict(self.station.diagnostics())}


class SimPileReset:
    """`reset_pile(material, protrusion_mm, seed)`: rebuild the station around a pile.

    The noise generators (`reseed`) restart from the trial's seed too: an experiment worker
    reuses one station for many trials, and a trial must not depend on which trials that
    worker happened to run before it (it did: 2 of 46 repeated picks read 0.01 g apart)."""

    def __init__(self, station: SimStation, reseed: Sequence[Any] = ()) -> None:
        self.station = station
        self.reseed = tuple(reseed)

    def reset_pile(self, material: str, protrusion_mm: float | None, seed: int) -> dict[str, Any]:
        st = self.station
        if material != st.material.name or (
                protrusion_mm is not None and protrusion_mm != st.material.protrusion_mm):
            raise ValueError(f"this station simulates {st.material.key()}, not {material}")
        st.reset_pile(seed)
        for device in self.reseed:
            device.reseed(seed)
        return {"source": "sim", "pile_seed": seed, "material": st.material.key(),
                "items": len(st.items), "pile_mass_g": float(st.item_mass_g.sum()),
                "generate_wall_s": st.pile_generate_wall_s}


def sim_station(material: str, protrusion_mm: float | None, seed: int, config: Any,
                settings: SimSettings = ACCURATE, cache_dir: Path | None = None) -> SimStation:
    """The simulated station a station config describes (material, pile, plates, layout)."""
    mat_cfg = config.material(material)
    # The config describes the material (its protrusion is the mass model's feature), so the
    # simulated items follow it unless a trial asks for another length.
    spec = make_material(material, mat_cfg.protrusion_mm if protrusion_mm is None else protrusion_mm,
                         pile_mass_g=mat_cfg.pile_mass_g)
    if mat_cfg.sim_wire_mm is not None:
        spec = replace(spec, wire_mm=mat_cfg.sim_wire_mm)
    if spec.kind == "herb" and mat_cfg.sim_stem_pieces > 1:
        settings = replace(settings, herb_stem_pieces=mat_cfg.sim_stem_pieces,
                           herb_flexural_rigidity_n_m2=mat_cfg.sim_stem_rigidity_n_m2)
    g = config.gripper
    if g.sim_plate_contact_n_per_mm > 0:
        # Against a spring the servo needs the motor's filtered speed, or the stalled plates
        # chatter at half the grip (sim/README.md, "Soft plate faces").
        settings = replace(settings, plate_contact_n_per_mm=g.sim_plate_contact_n_per_mm,
                           servo_speed_filter_s=settings.servo_speed_filter_s or SERVO_SPEED_FILTER_S)
    geo = GripperGeometry(plate_width_mm=g.plate_width_mm, plate_thickness_mm=g.plate_thickness_mm,
                          max_aperture_mm=g.max_aperture_mm)
    return SimStation(spec, seed=seed, settings=settings, layout=Layout.from_config(config),
                      gripper=geo, cache_dir=cache_dir)


def sim_devices(material: str, protrusion_mm: float | None, seed: int, config: Any,
                settings: SimSettings = ACCURATE, cache_dir: Path | None = None) -> Any:
    """(station, Devices) for `snp_host.orchestrator.PickCycle` on the simulated station."""
    from snp_host.orchestrator.devices import Devices

    st = sim_station(material, protrusion_mm, seed, config, settings, cache_dir)
    camera = sim_camera(st, config.camera, seed=seed)
    scale, pile_scale = SimScale(st, "tray", seed=seed), SimScale(st, "container", seed=seed)
    devices = Devices(
        camera=camera, arm=SimArm(st), gripper=SimGripper(st), scale=scale, pile_scale=pile_scale,
        vibrator=SimVibrator(st), firmware_version="sim",
        extras={"diagnostics": SimDiagnostics(st),
                "pile_reset": SimPileReset(st, reseed=(camera, scale, pile_scale))})
    return st, devices
