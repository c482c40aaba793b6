"""A pick at the container centre straight on the station, without the orchestrator.

Used where the grasp physics itself is measured (tangling tests, the aperture and plate-width
sweeps of sim/bench/bench_sim.py): no camera, planner, vibration or weighing in between,
so a difference comes from the physics or the geometry under test.
"""

from __future__ import annotations

from dataclasses import dataclass

from snp_host.interfaces import Pose

from snp_sim.arm import SimArm
from snp_sim.bodies import GripperGeometry
from snp_sim.gripper import SimGripper
from snp_sim.materials import MaterialSpec
from snp_sim.settings import ACCURATE, SimSettings
from snp_sim.station import Diagnostics, SimStation


@dataclass(frozen=True)
class DirectPick:
    aperture_mm: float = 40.0
    tip_mm: float = 0.3             # plate tips above the floor at the grasp
    close_speed_mm_s: float = 100.0  # the shipped gripper.close_speed_mm_s
    lift_mm: float = 60.0
    spread: bool = False            # open to the maximum aperture before closing (SnP)
    stop_force_n: float | None = 10.0  # the guarded descent of station.toml (None: unguarded)


def direct_pick(material: MaterialSpec | str, seed: int, pick: DirectPick = DirectPick(),
                protrusion_mm: float | None = None, settings: SimSettings = ACCURATE,
                gripper: GripperGeometry | None = None) -> tuple[Diagnostics, float]:
    """One FP (or SnP) pick at the pile centre, yaw 90; (diagnostics, closed aperture mm)."""
    with SimStation(material, seed=seed, settings=settings, gripper=gripper,
                    protrusion_mm=protrusion_mm) as s:
        arm, g = SimArm(s), SimGripper(s)
        arm.move_to(Pose(0.0, 0.0, 30.0, 90.0), 250.0)
        g.move_to(pick.aperture_mm, 200.0)
        arm.move_to(Pose(0.0, 0.0, pick.tip_mm, 90.0), 80.0, pick.stop_force_n)
        if pick.spread:
            g.spread(s.gripper_geometry.max_aperture_mm, 100.0, 0.3, 0.0, pick.close_speed_mm_s)
        else:
            g.move_to(0.0, pick.close_speed_mm_s)
        closed_mm = s.aperture_mm()
        arm.move_to(Pose(0.0, 0.0, pick.lift_mm, 90.0), 80.0)
        s.advance(0.3)
        return s.diagnostics(), closed_mm
