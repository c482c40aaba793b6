"""The simulated station: one pybullet world with the pile, platforms, gripper and camera.

`SimStation(material, seed)` builds the world around a settled pile (cached per material,
seed and settings), owns physics time (`step`, `advance`) and the two actuators that run
continuously between steps: the arm's trajectory and the gripper servo. Device backends
(arm.py, gripper.py, camera.py, scale.py) are thin views onto it; the servo can also be
driven by pulse width (`set_servo_pulse_us`) from the emulated firmware.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pybullet as pb

from snp_sim.bodies import (
    J_LEFT,
    J_RIGHT,
    J_X,
    J_YAW,
    GripperGeometry,
    PlatformSpec,
    create_gripper,
    create_ground,
    create_item,
    create_platform,
    item_shapes,
)
from snp_sim.materials import ItemShape, MaterialSpec, material, pile_items
from snp_sim.piles import settled_pile
from snp_sim.rest import FAST_DEG_S, FAST_MM_S, poses, resting, velocities, window_speeds
from snp_sim.servo import ServoLinkage
from snp_sim.settings import ACCURATE, SimSettings, pile_settings
from snp_sim.stems import (
    FlexHerb,
    apply_springs,
    centre_of_mass_mm,
    create_flexible_herb,
    link_masses,
)
from snp_sim.stems import freeze as freeze_herb
from snp_sim.stems import thaw as thaw_herb
from snp_sim.trajectory import Trajectory


def _fz_on_a(cp: tuple) -> float:
    """Vertical force on body A of a pybullet contact point, world units: along the normal on
    B (B -> A), plus both friction directions."""
    return cp[9] * cp[7][2] + cp[10] * cp[11][2] + cp[12] * cp[13][2]


@dataclass(frozen=True)
class Layout:
    """Station geometry in mm (the shipped station.toml's values by default)."""

    container_centre_mm: tuple[float, float] = (0.0, 0.0)
    container_mm: tuple[float, float, float] = (128.0, 106.0, 20.0)
    area_centre_mm: tuple[float, float] = (0.0, 0.0)
    area_mm: tuple[float, float] = (300.0, 250.0)
    return_box_mm: tuple[float, float, float] = (180.0, 135.0, 70.0)
    tray_centre_mm: tuple[float, float] = (250.0, 0.0)
    tray_mm: tuple[float, float, float] = (150.0, 150.0, 30.0)
    camera_height_mm: float = 600.0
    safe_z_mm: float = 150.0
    park_mm: tuple[float, float] = (-250.0, 200.0)

    @classmethod
    def from_config(cls, cfg: object) -> Layout:
        g = cfg.geometry  # type: ignore[attr-defined]
        return cls(tuple(g.container_center_mm), tuple(g.container_size_mm),
                   tuple(g.picking_area_center_mm), tuple(g.picking_area_size_mm),
                   tuple(g.return_box_size_mm), tuple(g.tray_center_mm), tuple(g.tray_size_mm),
                   g.camera_height_mm, g.safe_z_mm)


@dataclass(frozen=True)
class Diagnostics:
    items_total: int
    items_lifted: int            # above the pile (held) or in the tray
    items_between_plates: int    # inside the gap between the plates at the last close
    items_dragged: int           # lifted although not between the plates: pulled by others
    items_in_tray: int
    items_lost: int              # left the container / picking area other than to the tray
    lifted_mass_g: float         # true mass of the lifted items (not a scale reading)
    tray_mass_g: float           # true mass in the tray
    sim_time_s: float
    steps: int
    step_wall_s: float


@dataclass
class _Servo:
    alpha_target_deg: float
    alpha_cmd_deg: float
    speed_deg_s: float
    plate_speed_m_s: list[float] = field(default_factory=lambda: [0.0, 0.0])  # as the motor sees it


@dataclass
class _Timing:
    freezes: int = 0
    thaws: int = 0
    steps: int = 0
    step_wall_s: float = 0.0
    phases: dict[str, float] = field(default_factory=dict)


class SimStation:
    """The simulated station. Units at the API: mm, g, s, degrees."""

    def __init__(self, material_spec: MaterialSpec | str, seed: int = 0,
                 settings: SimSettings = ACCURATE, layout: Layout | None = None,
                 gripper: GripperGeometry | None = None, gui: bool = False,
                 cache_dir: Path | None = None, protrusion_mm: float | None = None) -> None:
        if isinstance(material_spec, str):
            material_spec = material(material_spec, protrusion_mm)
        self.material = material_spec
        self.settings = settings
        self.layout = layout or Layout()
        self.gripper_geometry = gripper or GripperGeometry()
        self.linkage = ServoLinkage(max_aperture_mm=self.gripper_geometry.max_aperture_mm)
        self.cache_dir = cache_dir
        self.lock = threading.RLock()
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        self.seed = seed
        self.freeze_resting = True
        self.vibrate_at_pile_physics = True
        self.thaw_margin_mm = 25.0
        self._frozen: dict[str, set[int]] = {"pile": set(), "tray": set()}
        self._frozen_g: dict[str, float] = {"pile": 0.0, "tray": 0.0}
        self.tray_floor_mm = 40.0      # the tray stands on its own weighing point, raised
        self.sleep_speed_mm_s = 6.0
        self.sleep_spin_deg_s = 45.0
        # Herb heaps tremble in the solver while they stand still: judged on window averages.
        self.rest_window_s: float | None = 0.1 if self.material.pile == "area" else None
        self._rest_snap: dict[str, tuple[float, tuple[int, ...], tuple[np.ndarray, np.ndarray]]] = {}
        self._step_index = 0
        self.reset_pile(seed)

    # ------------------------------------------------------------------ world building
    @property
    def pile_platform(self) -> PlatformSpec:
        lay = self.layout
        if self.material.pile == "container":
            return PlatformSpec("container", lay.container_centre_mm, lay.container_mm[:2],
                                lay.container_mm[2])
        return PlatformSpec("area", lay.area_centre_mm, lay.area_mm, 0.0, mass_g=1500.0)

    def reset_pile(self, seed: int) -> None:
        """Rebuild the world around the settled pile of `seed` (deterministic per seed)."""
        with self.lock:
            self.seed = seed
            st = self.settings
            c = self.client
            pile = settled_pile(self.material, seed, pile_settings(st), self.pile_platform,
                                self.layout.return_box_mm, self.cache_dir)
            self.pile_generate_wall_s = pile.generate_wall_s
            pb.resetSimulation(physicsClientId=c)
            pb.setGravity(0, 0, -st.gravity, physicsClientId=c)
            pb.setPhysicsEngineParameter(fixedTimeStep=st.dt_s,
                                         numSolverIterations=st.solver_iterations,
                                         warmStartingFactor=st.warm_starting_factor,
                                         deterministicOverlappingPairs=1, physicsClientId=c)
            self._dt_s = st.dt_s   # the step in use (vibration runs at the pile's step)
            lay = self.layout
            self.ground = create_ground(c, st, -10.0 - 0.5)
            self.pile_pf = create_platform(c, self.pile_platform, st)
            tray = PlatformSpec("tray", lay.tray_centre_mm, lay.tray_mm[:2], lay.tray_mm[2],
                                floor_top_mm=self.tray_floor_mm)
            self.tray_pf = create_platform(c, tray, st)
            self._tray_stand(tray)
            self.items: list[ItemShape] = pile_items(self.material, seed)
            self.item_mass_g = np.array([it.mass_g for it in self.items])
            self.item_reach_mm = np.array([it.extent_mm for it in self.items])
            shapes: dict[int, tuple[int, int]] = {}
            self.bodies: list[int] = []
            # Flexible herbs by item index (settings.herb_stem_pieces > 1): jointed stems.
            self.flex: dict[int, FlexHerb] = {}
            colour = (0.75, 0.75, 0.78, 1) if self.material.kind == "staple" else (0.2, 0.6, 0.2, 1)
            flexible = self.material.kind == "herb" and st.herb_stem_pieces > 1
            for i, it in enumerate(self.items):
                if flexible:
                    h = create_flexible_herb(c, it, self.material, st, pile.positions_mm[i],
                                             pile.quats[i], colour)
                    self.flex[i] = h
                    self.bodies.append(h.body)
                    continue
                k = 0 if self.material.kind == "staple" else i
                if k not in shapes:
                    shapes[k] = item_shapes(c, it, st, colour)
                self.bodies.append(create_item(c, shapes[k], it, self.material, st,
                                               pile.positions_mm[i], pile.quats[i]))
            self._item_of = {b: i for i, b in enumerate(self.bodies)}   # body id -> item index
            self.gripper = create_gripper(c, self.gripper_geometry, st)
            self.sim_time_s = 0.0
            # The freeze check runs every 8th step: counted from this reset, or a trial's
            # outcome would depend on how many steps the trials before it on this station took.
            self._step_index = 0
            self._frozen = {"pile": set(), "tray": set()}
            self._frozen_g = {"pile": 0.0, "tray": 0.0}
            self._held_loads_g: dict[str, float] | None = None
            self._rest_snap = {}
            self.timing = _Timing()
            z0 = lay.safe_z_mm
            # Parked off the pile so the first depth frame sees all of it.
            self._arm = Trajectory.hold((*lay.park_mm, z0, 90.0))
            start_q = [st.u(self._arm.start[0]), st.u(self._arm.start[1]), st.u(z0),
                       math.radians(90.0)]
            for j, q in enumerate(start_q):
                pb.resetJointState(self.gripper, j, q, physicsClientId=c)
            half = self.gripper_geometry.max_aperture_mm / 2
            for j in (J_LEFT, J_RIGHT):
                pb.resetJointState(self.gripper, j, st.u(half), physicsClientId=c)
            a = self.linkage.alpha_deg(self.gripper_geometry.max_aperture_mm)
            self._servo = _Servo(a, a, self.linkage.speed_deg_s)
            pb.setJointMotorControlArray(self.gripper, [J_LEFT, J_RIGHT], pb.VELOCITY_CONTROL,
                                         forces=[0.0, 0.0], physicsClientId=c)
            self._between: set[int] = set()
            self._pile_top_mm = float(pile.positions_mm[:, 2].max()) if len(self.items) else 0.0
            self._apply_servo()
            self._apply_arm()
            self.advance(0.05)

    def _tray_stand(self, tray: PlatformSpec) -> None:
        """An unweighed solid stand under the raised tray, so nothing gets underneath it."""
        st = self.settings
        ground_top = -10.5
        h = tray.floor_top_mm - tray.floor_mm - ground_top
        half = [st.u((tray.inner_mm[0] + 2 * tray.wall_mm) / 2), st.u((tray.inner_mm[1] + 2 * tray.wall_mm) / 2),
                st.u(h / 2 - 0.05)]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=self.client)
        pos = [st.u(tray.centre_mm[0]), st.u(tray.centre_mm[1]), st.u(ground_top + h / 2)]
        self.tray_stand = pb.createMultiBody(0, col, -1, pos, physicsClientId=self.client)

    def close(self) -> None:
        with self.lock:
            if self.client >= 0:
                pb.disconnect(self.client)
                self.client = -1

    def __enter__(self) -> SimStation:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ physics time
    def step(self, n: int = 1) -> None:
        with self.lock:
            c = self.client
            dt = self._dt_s
            t0 = time.perf_counter()
            for _ in range(n):
                self._apply_arm()
                self._apply_servo()
                if self.flex:
                    apply_springs(c, self.flex.values())
                pb.stepSimulation(physicsClientId=c)
                self._held_loads_g = None  # the contacts are this step's now
                self.sim_time_s += dt
                self._step_index += 1
                if self.freeze_resting:
                    self._freeze_check()
            self.timing.steps += n
            self.timing.step_wall_s += time.perf_counter() - t0

    # ------------------------------------------------------------------ freezing
    def _freeze_check(self) -> None:
        """Freeze resting items while nothing can touch them; thaw before anything can.

        Two groups, each on its own platform: the pile and the tray's contents. A frozen
        item is static and outside every collision pair, so it costs nothing per step: arm
        travel, lifting, weighing and the drop run at the cost of the gripper and what it
        holds. Bullet's own sleeping cannot do this here (jittering wedged items reset its
        2 s timer; a forced sleep is undone next step). A group thaws while the plates or
        any moving item are still `thaw_margin_mm` above its top (more than 20 steps of
        travel at 250 mm/s), with mass and collisions restored where the items rested, at
        rest. Only a resting group's solver jitter is skipped; sim/README.md compares
        picked masses with freezing off.
        """
        tip = self.joint_positions()
        for group in ("pile", "tray"):
            if self._frozen[group]:
                if self._danger(group, tip):
                    self._thaw(group)
            elif self._step_index % 8 == 0:
                self._try_freeze(group, tip)

    def _group_box(self, group: str) -> tuple[tuple[float, float], tuple[float, float], float]:
        """(centre, size, top height) of a group's platform area, mm."""
        if group == "pile":
            pp = self.pile_platform
            return pp.centre_mm, pp.inner_mm, self._pile_top_mm
        lay = self.layout
        return lay.tray_centre_mm, lay.tray_mm[:2], self.tray_floor_mm + lay.tray_mm[2]

    def _over(self, group: str, x_mm: float, y_mm: float, margin_mm: float) -> bool:
        (cx, cy), (sx, sy), _ = self._group_box(group)
        return abs(x_mm - cx) < sx / 2 + margin_mm and abs(y_mm - cy) < sy / 2 + margin_mm

    def _danger(self, group: str, tip: list[float]) -> bool:
        st = self.settings
        top = self._group_box(group)[2]
        if self._over(group, tip[0], tip[1], 45.0) and tip[2] < top + self.thaw_margin_mm:
            return True
        frozen = self.frozen_items()
        for i, b in enumerate(self.bodies):
            if i in frozen:
                continue
            p, _ = pb.getBasePositionAndOrientation(b, physicsClientId=self.client)
            x, y, z = (st.mm(v) for v in p)
            if not (self._over(group, x, y, 20.0) and z < top + self.thaw_margin_mm):
                continue
            # An item at rest beside the group cannot reach it (one lying on the floor by the
            # area kept a rocket heap thawed for the rest of its trial, session 13); one inside
            # the group's area, or really moving, can.
            if self._over(group, x, y, 0.0):
                return True
            v, w = pb.getBaseVelocity(b, physicsClientId=self.client)
            if (st.mm(math.hypot(*v)) > FAST_MM_S
                    or math.degrees(math.hypot(*w)) > FAST_DEG_S):
                return True
        return False

    def _try_freeze(self, group: str, tip: list[float]) -> None:
        st = self.settings
        c = self.client
        top = self._group_box(group)[2]
        if self._over(group, tip[0], tip[1], 45.0) and tip[2] < top + 2 * self.thaw_margin_mm:
            return
        pos = self.item_positions_mm()
        (cx, cy), size, _ = self._group_box(group)
        if self.rest_window_s is None:
            members = self._in_rect(pos, (cx, cy), size, 2.0) & (pos[:, 2] < top + 5.0)
        else:
            # A herb heap reshapes under a pick (stems end higher than the first top) and a
            # held stem can hang below its tips: members are what the gripper does not hold.
            # A stem leaning off the platform's edge on the heap is one too (its centre within
            # its own reach of the edge, off the ground): left awake, it fell each time the heap
            # froze under it and thawed it again, every 0.1 s to the end of a rocket trial.
            # Frozen, all its weight is on the platform, so one touching the ground is left out.
            floor = (self.pile_platform.floor_top_mm if group == "pile" else self.tray_floor_mm)
            members = (self._in_rect(pos, (cx, cy), size, self.item_reach_mm)
                       & (pos[:, 2] > floor - 5.0))
            out = self._gripper_connected() | self._on_ground()
            members &= ~np.isin(np.arange(len(self.bodies)), list(out))
        members &= ~np.isin(np.arange(len(self.bodies)), list(self.frozen_items()))
        idx = np.nonzero(members)[0]
        if len(idx) == 0:
            return
        bodies = [self.bodies[i] for i in idx]
        if self.rest_window_s is None:
            speeds = velocities(c, bodies, st)
        else:
            speeds = self._window_speeds(group, idx)
            if speeds is None:
                return
        if not resting(*speeds, self.sleep_speed_mm_s, self.sleep_spin_deg_s):
            return
        self._hold_loads()
        for i in idx:
            b = self.bodies[i]
            if i in self.flex:
                freeze_herb(c, self.flex[i])
                self._frozen[group].add(int(i))
                continue
            pb.resetBaseVelocity(b, [0, 0, 0], [0, 0, 0], physicsClientId=c)
            pb.changeDynamics(b, -1, mass=0.0, physicsClientId=c)
            pb.setCollisionFilterGroupMask(b, -1, 0, 0, physicsClientId=c)
            self._frozen[group].add(int(i))
        self._frozen_g[group] = float(self.item_mass_g[sorted(self._frozen[group])].sum())
        if group == "pile" and self.rest_window_s is not None:
            self._pile_top_mm = max(self._pile_top_mm, float(pos[idx, 2].max()))
        self.timing.freezes += 1

    def _on_ground(self) -> set[int]:
        """Items touching the ground or the tray's stand (neither is weighed)."""
        index = self._item_of
        out = set()
        for body in (self.ground, self.tray_stand):
            for cp in pb.getContactPoints(bodyA=body, physicsClientId=self.client):
                if cp[2] in index:
                    out.add(index[cp[2]])
        return out

    def _gripper_connected(self) -> set[int]:
        """Items touching the gripper, directly or through other items."""
        index = self._item_of
        touching: dict[int, set[int]] = {}
        for cp in pb.getContactPoints(physicsClientId=self.client):
            a, b = cp[1], cp[2]
            touching.setdefault(a, set()).add(b)
            touching.setdefault(b, set()).add(a)
        seen: set[int] = set()
        todo = [b for b in touching.get(self.gripper, ()) if b in index]
        while todo:
            b = todo.pop()
            if b in seen:
                continue
            seen.add(b)
            todo.extend(n for n in touching.get(b, ()) if n in index and n not in seen)
        return {index[b] for b in seen}

    def _window_speeds(self, group: str, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Mean speeds of a group's items over the last `rest_window_s`, or None while the
        window is not yet full (or the group's members changed, restarting it)."""
        now = self.sim_time_s
        members = tuple(int(i) for i in idx)
        snap = self._rest_snap.get(group)
        fresh = (snap is not None and snap[1] == members
                 and now - snap[0] <= 2 * self.rest_window_s)
        if fresh and now - snap[0] < self.rest_window_s - 1e-9:
            return None
        current = poses(self.client, [self.bodies[i] for i in idx], self.settings)
        self._rest_snap[group] = (now, members, current)
        if not fresh:
            return None
        return window_speeds(snap[2], current, now - snap[0])

    def _hold_loads(self) -> None:
        """Before freezing or thawing: the platforms' loads as the last step left them, read
        until the next step. A thawed item's contacts only come back with that step, so
        the scales read the pile without it (0 g) for one sample otherwise."""
        if self._held_loads_g is None:
            self._held_loads_g = {g: self._group_load_g(g) for g in ("pile", "tray")}

    def _thaw(self, group: str) -> None:
        st = self.settings
        c = self.client
        self._hold_loads()
        for i in sorted(self._frozen[group]):
            if i in self.flex:
                thaw_herb(c, self.flex[i])
                continue
            b = self.bodies[i]
            it = self.items[i]
            inertia = [st.m(v) * st.length_per_mm ** 2 for v in it.inertia_g_mm2]
            pb.changeDynamics(b, -1, mass=st.m(it.mass_g), localInertiaDiagonal=inertia,
                              physicsClientId=c)
            pb.setCollisionFilterGroupMask(b, -1, 1, -1, physicsClientId=c)
            pb.changeDynamics(b, -1, activationState=pb.ACTIVATION_STATE_WAKE_UP,
                              physicsClientId=c)
        self._frozen[group] = set()
        self._frozen_g[group] = 0.0
        self.timing.thaws += 1

    def frozen_items(self) -> set[int]:
        """Indices of the items frozen now (pile and tray)."""
        return self._frozen["pile"] | self._frozen["tray"]

    def thaw(self) -> None:
        """Bring every frozen item back to life (before editing the world from outside)."""
        with self.lock:
            for group in ("pile", "tray"):
                if self._frozen[group]:
                    self._thaw(group)

    def advance(self, seconds: float) -> None:
        self.step(max(0, int(round(seconds / self.settings.dt_s))))

    # ------------------------------------------------------------------ arm
    def joint_positions(self) -> list[float]:
        st = self.settings
        js = pb.getJointStates(self.gripper, list(range(6)), physicsClientId=self.client)
        q = [s[0] for s in js]
        return [st.mm(q[0]), st.mm(q[1]), st.mm(q[2]), math.degrees(q[3]), st.mm(q[4]),
                st.mm(q[5])]

    def set_arm_trajectory(self, traj: Trajectory) -> None:
        with self.lock:
            self._arm = traj.started_at(self.sim_time_s)

    def arm_trajectory(self) -> Trajectory:
        return self._arm

    def _apply_arm(self) -> None:
        st = self.settings
        pos, vel = self._arm.sample(self.sim_time_s + self._dt_s)
        targets = [st.u(pos[0]), st.u(pos[1]), st.u(pos[2]), math.radians(pos[3])]
        vels = [st.u(vel[0]), st.u(vel[1]), st.u(vel[2]), math.radians(vel[3])]
        lin_f = st.force(200.0)
        # torque units: force units x length units
        yaw_t = st.force(50.0) * st.u(1000.0)
        pb.setJointMotorControlArray(
            self.gripper, [J_X, J_X + 1, J_X + 2, J_YAW], pb.POSITION_CONTROL,
            targetPositions=targets, targetVelocities=vels,
            forces=[lin_f, lin_f, lin_f, yaw_t], positionGains=[0.3] * 4,
            velocityGains=[1.0] * 4, physicsClientId=self.client)

    # ------------------------------------------------------------------ gripper servo
    def aperture_mm(self) -> float:
        q = self.joint_positions()
        return q[4] + q[5]

    def servo_command(self, alpha_target_deg: float, speed_deg_s: float | None = None) -> None:
        with self.lock:
            lim = self.linkage.alpha_limit_deg
            self._servo.alpha_target_deg = max(-lim, min(lim, alpha_target_deg))
            top = self.linkage.speed_deg_s
            self._servo.speed_deg_s = top if speed_deg_s is None else min(top, speed_deg_s)

    def servo_state(self) -> _Servo:
        return self._servo

    def set_servo_pulse_us(self, pulse_us: float) -> None:
        """Drive the gripper like the firmware does: a 50 Hz pulse width, 900-2100 us.

        The pulse sets the HS-422 horn target (servo.py), which slews at the servo's no-load
        speed; the plates follow through the linkage, force-limited by the stall torque.
        """
        if not 500.0 <= pulse_us <= 2500.0:
            raise ValueError(f"servo pulse must be in [500, 2500] us, got {pulse_us}")
        self.servo_command(self.linkage.pulse_to_alpha_deg(pulse_us), None)

    def servo_pulse_us(self) -> float:
        return self.linkage.alpha_to_pulse_us(self._servo.alpha_cmd_deg)

    def _apply_servo(self) -> None:
        """The servo as an explicit, saturating PD force on each plate joint.

        Explicit forces, not a motor constraint: a pybullet joint motor pinching a light
        item between two plates out-competes the contact rows and squeezes the item through
        the plate (measured: a 5 mm box ends inside a plate). A force applied before the
        solve is resisted by hard contacts, so caught material stalls the plates as it
        should. Gains are fixed (k dt^2 / m = 0.4 at 1/240 s), the same for every preset.
        """
        s = self._servo
        st = self.settings
        dt = self._dt_s
        err = s.alpha_target_deg - s.alpha_cmd_deg
        stepmax = s.speed_deg_s * dt
        s.alpha_cmd_deg += max(-stepmax, min(stepmax, err))
        half_mm = self.linkage.aperture_mm(s.alpha_cmd_deg) / 2
        f_max = self.linkage.jaw_force_n(s.alpha_cmd_deg)
        m_kg = self.gripper_geometry.plate_mass_g * 1e-3
        # Tracking gains fixed for every preset (stable at the largest step, 1/240 s), so the
        # servo behaves the same whatever the step; only contact resolution differs.
        kp = 0.4 * m_kg * 240.0 ** 2         # N/m
        kd = 0.6 * m_kg * 240.0              # N s/m
        v_max = self.linkage.aperture_rate_mm_per_deg(s.alpha_cmd_deg) * self.linkage.speed_deg_s / 2e3
        js = pb.getJointStates(self.gripper, [J_LEFT, J_RIGHT], physicsClientId=self.client)
        tau = st.servo_speed_filter_s
        forces = []
        for i, (q, v, *_) in enumerate(js):
            e_m = (half_mm - st.mm(q)) * 1e-3
            v_m = st.mm(v) * 1e-3
            if tau > 0:
                s.plate_speed_m_s[i] += min(1.0, dt / tau) * (v_m - s.plate_speed_m_s[i])
                v_line = s.plate_speed_m_s[i]
            else:
                v_line = v_m
            # Beyond a 1.5 mm lag the servo saturates towards its stall force (held material).
            sat = f_max * min(1.0, max(0.0, (abs(e_m) - 1.5e-3) / 3e-3))
            f = kp * e_m - kd * v_m + math.copysign(sat, e_m)
            if f * v_line > 0:                # torque-speed line of a DC servo
                f = math.copysign(min(abs(f), f_max * max(0.0, 1 - abs(v_line) / v_max)), f)
            forces.append(st.force(max(-f_max, min(f_max, f))))
        pb.setJointMotorControlArray(self.gripper, [J_LEFT, J_RIGHT], pb.TORQUE_CONTROL,
                                     forces=forces, physicsClientId=self.client)

    # ------------------------------------------------------------------ between plates
    def plate_frame(self) -> tuple[np.ndarray, float]:
        q = self.joint_positions()
        return np.array(q[:3]), math.radians(q[3])

    def items_between_plates(self) -> set[int]:
        """Items whose centre lies in the gap between the plates (below the palm)."""
        centre, yaw = self.plate_frame()
        geo = self.gripper_geometry
        half_gap = self.aperture_mm() / 2
        pos = self.item_positions_mm()
        rel = pos - centre
        c, s = math.cos(yaw), math.sin(yaw)
        along = rel[:, 0] * c + rel[:, 1] * s
        across = -rel[:, 0] * s + rel[:, 1] * c
        inside = ((np.abs(along) < half_gap) & (np.abs(across) < geo.plate_width_mm / 2)
                  & (rel[:, 2] > -2.0) & (rel[:, 2] < geo.plate_height_mm))
        return set(np.nonzero(inside)[0].tolist())

    def mark_close(self) -> None:
        """Record which items are between the plates as a grasp closes (for diagnostics)."""
        self._between = self.items_between_plates()

    # ------------------------------------------------------------------ loads
    def plate_lift_force_n(self) -> float:
        """Upward contact force on the two plates (normal and friction), newtons: what a
        wrist force sensor reads as the plate tips land on something."""
        fz = sum(_fz_on_a(cp) for cp in pb.getContactPoints(bodyA=self.gripper, physicsClientId=self.client)
                 if cp[3] in (J_LEFT, J_RIGHT))
        return fz / self.settings.force(1.0)

    def _platform_load_g(self, pf: object, name: str) -> float:
        """Vertical force the platform bears from everything touching it, as grams.

        The sum over contact points of normal and friction forces (so items leaning on a
        wall count through wall friction), i.e. what a load cell under it measures.
        """
        st = self.settings
        fz = 0.0
        for cp in pb.getContactPoints(bodyA=pf.body, physicsClientId=self.client):  # type: ignore[attr-defined]
            if cp[2] in (self.ground, self.tray_stand):
                continue
            fz += _fz_on_a(cp)
        return st.force_to_g(-fz)

    def container_load_g(self) -> float:
        """Instantaneous load on the pile platform (container or picking area), grams.

        While the resting pile is frozen it is in static equilibrium on the platform, so it
        weighs exactly its mass; contacts from anything awake are added.
        """
        with self.lock:
            return self._group_load_g("pile")

    def tray_load_g(self) -> float:
        with self.lock:
            return self._group_load_g("tray")

    def _group_load_g(self, group: str) -> float:
        """A group's platform load: held across a freeze or thaw (`_hold_loads`), else live."""
        if self._held_loads_g is not None:
            return self._held_loads_g[group]
        pf = self.pile_pf if group == "pile" else self.tray_pf
        return self._frozen_g[group] + self._platform_load_g(pf, group)

    # ------------------------------------------------------------------ vibration
    def vibrate(self, duty: float, duration_s: float, frequency_hz: float = 25.0,
                amplitude_mm: float = 1.2) -> None:
        """Shake the pile platform horizontally (the staple container's vibrator).

        Simulated in the container's frame, where shaking is exact for a translating rigid
        container: every item feels the inertial force -m a(t) (d'Alembert) while the static
        container stays put, so the pile is re-randomised by contact dynamics, not by moving
        items by script. The real 12000 rpm motor runs at 200 Hz, which a 1/240 s step cannot
        resolve; the model shakes at `frequency_hz` with peak acceleration
        duty x amplitude x (2 pi f)^2 (about 3 g by default) along a slowly turning direction,
        plus a vertical 0.3 of that at twice the frequency with its own phase. Until session 6
        the vertical term was the horizontal one times sin(2 w t): phase-locked to it, it made
        the container a vibratory conveyor, and 5 s of shaking swept a spread pile into a
        clump 15 mm off centre (sim/README.md, "Vibration").

        The shaking runs at the pile generator's physics (settings.pile_settings: 1/240 s,
        10 iterations), which made every pile in the first place: it only re-randomises a
        resting pile, nothing grasps, and it costs a tenth of the trial step's shaking
        (sim/README.md compares the picks either way). The 0.1 s settle after it, and
        everything else, runs at the trial's step.
        """
        if not 0.0 <= duty <= 1.0:
            raise ValueError(f"duty must be in [0, 1], got {duty}")
        if duration_s < 0:
            raise ValueError(f"duration must be >= 0, got {duration_s}")
        st = self.settings
        self.thaw()
        shake = pile_settings(st) if self.vibrate_at_pile_physics else st
        self._use_physics(shake)
        n = int(round(duration_s / shake.dt_s))
        amp_mm = amplitude_mm * duty
        omega = 2 * math.pi * frequency_hz
        masses = [st.m(m) for m in self.item_mass_g]
        # Only what lies in the container shakes with it: not a portion in the tray, nor an
        # item that fell out onto the ground.
        pf = self.pile_platform
        inside = self._in_rect(self.item_positions_mm(), pf.centre_mm, pf.inner_mm)
        shaken = []
        for i, (b, m) in enumerate(zip(self.bodies, masses, strict=True)):
            if inside[i]:
                # A jointed herb is shaken piece by piece, each by its own mass.
                shaken += ([(b, link, lm) for link, lm in link_masses(self.flex[i])]
                           if i in self.flex else [(b, -1, m)])
        for k in range(n):
            t = k * shake.dt_s
            turn = 2 * math.pi * 0.37 * t
            acc = amp_mm * omega * omega * math.sin(omega * t)        # mm/s^2
            acc_z = 0.3 * amp_mm * omega * omega * math.sin(2 * omega * t + 0.5)
            a = (acc * math.cos(turn), acc * math.sin(turn), acc_z)
            self._step_index = 1  # no freezing while shaking
            for b, link, m in shaken:
                # The container's frame accelerates by a: every item feels -m a (d'Alembert).
                p = (pb.getBasePositionAndOrientation(b, physicsClientId=self.client)[0] if link < 0
                     else pb.getLinkState(b, link, physicsClientId=self.client)[0])
                pb.applyExternalForce(b, link, [-m * st.u(a[0]), -m * st.u(a[1]), -m * st.u(a[2])],
                                      p, pb.WORLD_FRAME, physicsClientId=self.client)
            self.step(1)
        self._use_physics(st)
        self.advance(0.1)

    def _use_physics(self, st: SimSettings) -> None:
        pb.setPhysicsEngineParameter(fixedTimeStep=st.dt_s, numSolverIterations=st.solver_iterations,
                                     warmStartingFactor=st.warm_starting_factor,
                                     physicsClientId=self.client)
        self._dt_s = st.dt_s

    # ------------------------------------------------------------------ diagnostics
    def item_positions_mm(self) -> np.ndarray:
        pos = poses(self.client, self.bodies, self.settings)[0]
        for i, h in self.flex.items():
            pos[i] = centre_of_mass_mm(self.client, h, self.settings)
        return pos

    def _in_rect(self, pos: np.ndarray, centre: tuple[float, float],
                 size: tuple[float, float], margin_mm: float | np.ndarray = 0.0) -> np.ndarray:
        """Items whose centre lies within `margin_mm` (one value, or one per item) of the rect."""
        return ((np.abs(pos[:, 0] - centre[0]) < size[0] / 2 + margin_mm)
                & (np.abs(pos[:, 1] - centre[1]) < size[1] / 2 + margin_mm))

    def _in_tray(self, pos: np.ndarray) -> np.ndarray:
        """Items resting in the tray (below its rim), not those still on the plates above it."""
        lay = self.layout
        return (self._in_rect(pos, lay.tray_centre_mm, lay.tray_mm[:2])
                & (pos[:, 2] > self.tray_floor_mm - 5) & (pos[:, 2] < self.tray_floor_mm + lay.tray_mm[2]))

    def lifted_items(self) -> np.ndarray:
        pos = self.item_positions_mm()
        pp = self.pile_platform
        in_tray = self._in_tray(pos)
        held = pos[:, 2] > max(self._pile_top_mm, pp.wall_h_mm) + 15.0
        return held | in_tray

    def diagnostics(self) -> Diagnostics:
        with self.lock:
            pos = self.item_positions_mm()
            pp = self.pile_platform
            in_tray = self._in_tray(pos)
            held = pos[:, 2] > max(self._pile_top_mm, pp.wall_h_mm) + 15.0
            lifted = held | in_tray
            on_pile = self._in_rect(pos, pp.centre_mm, pp.inner_mm, 2.0) & (pos[:, 2] > -5)
            lost = ~(lifted | on_pile)
            idx = set(np.nonzero(lifted)[0].tolist())
            between = idx & self._between
            return Diagnostics(
                items_total=len(self.bodies), items_lifted=len(idx),
                items_between_plates=len(self._between), items_dragged=len(idx - between),
                items_in_tray=int(in_tray.sum()), items_lost=int(lost.sum()),
                lifted_mass_g=float(self.item_mass_g[lifted].sum()),
                tray_mass_g=float(self.item_mass_g[in_tray].sum()),
                sim_time_s=self.sim_time_s, steps=self.timing.steps,
                step_wall_s=self.timing.step_wall_s)
