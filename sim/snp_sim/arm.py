"""`Arm` backend: the gripper carriage moved in x, y, z and yaw with speed/accel limits."""

from __future__ import annotations

import math

from snp_host.interfaces import DeviceError, Pose

from snp_sim.station import SimStation
from snp_sim.trajectory import Trajectory


class SimArm:
    """Blocking moves that step the station's physics until the pose is reached."""

    def __init__(self, station: SimStation, accel_mm_s2: float = 1500.0,
                 yaw_speed_deg_s: float = 180.0, yaw_accel_deg_s2: float = 720.0,
                 max_speed_mm_s: float = 1000.0, tolerance_mm: float = 1.0,
                 workspace_mm: tuple[float, float, float, float, float, float] = (
                     -400.0, 500.0, -300.0, 300.0, -15.0, 400.0)) -> None:
        self.station = station
        self.accel_mm_s2 = accel_mm_s2
        self.yaw_speed_deg_s = yaw_speed_deg_s
        self.yaw_accel_deg_s2 = yaw_accel_deg_s2
        self.max_speed_mm_s = max_speed_mm_s
        self.tolerance_mm = tolerance_mm
        self.workspace_mm = workspace_mm
        self._stopped = False

    def pose(self) -> Pose:
        q = self.station.joint_positions()
        return Pose(q[0], q[1], q[2], q[3])

    def _check(self, pose: Pose, speed_mm_s: float) -> None:
        x0, x1, y0, y1, z0, z1 = self.workspace_mm
        if not (x0 <= pose.x_mm <= x1 and y0 <= pose.y_mm <= y1 and z0 <= pose.z_mm <= z1):
            raise ValueError(f"pose {pose} outside the arm's workspace {self.workspace_mm}")
        if not 0 < speed_mm_s <= self.max_speed_mm_s:
            raise ValueError(f"speed must be in (0, {self.max_speed_mm_s}] mm/s, got {speed_mm_s}")
        if not all(math.isfinite(v) for v in (pose.x_mm, pose.y_mm, pose.z_mm, pose.yaw_deg)):
            raise ValueError(f"pose must be finite, got {pose}")

    def move_to(self, pose: Pose, speed_mm_s: float, stop_force_n: float | None = None) -> Pose:
        self._check(pose, speed_mm_s)
        if stop_force_n is not None and not (math.isfinite(stop_force_n) and stop_force_n > 0):
            raise ValueError(f"stop_force_n must be a positive number of newtons, got {stop_force_n}")
        st = self.station
        self._stopped = False
        start = st.arm_trajectory().sample(st.sim_time_s)[0]
        # Yaw: take the short way round, yaw and yaw + 180 being the same grasp is the
        # caller's business; here yaw is a joint angle.
        goal = (pose.x_mm, pose.y_mm, pose.z_mm, pose.yaw_deg)
        traj = Trajectory(start, goal, speed_mm_s, self.accel_mm_s2, self.yaw_speed_deg_s,
                          self.yaw_accel_deg_s2)
        st.set_arm_trajectory(traj)
        end = st.arm_trajectory().end_time_s()
        while st.sim_time_s < end and not self._stopped:
            self._step_guarded(stop_force_n)
        # Let the servo loop converge (at most 0.3 s).
        settle_end = st.sim_time_s + 0.3
        while not self._stopped and st.sim_time_s < settle_end:
            reached = self.pose()
            if (math.dist((reached.x_mm, reached.y_mm, reached.z_mm), goal[:3]) < self.tolerance_mm
                    and abs(reached.yaw_deg - goal[3]) < 0.5):
                break
            self._step_guarded(stop_force_n)
        reached = self.pose()
        if self._stopped:
            return reached
        err = math.dist((reached.x_mm, reached.y_mm, reached.z_mm), goal[:3])
        if err > 10 * self.tolerance_mm:
            raise DeviceError(f"arm blocked {err:.1f} mm short of {pose} (collision)")
        return reached

    def _step_guarded(self, stop_force_n: float | None) -> None:
        self.station.step(1)
        # Why a guard: the solver cannot hold the arm off a light item pinned under a plate
        # tip, so an unguarded arm passes through it and the item is later shot out
        # (sim/README.md, "Crushed under the plate tips"). The plates rest where they land.
        if stop_force_n is not None and self.station.plate_lift_force_n() > stop_force_n:
            self.stop()

    def stop(self) -> None:
        """Hold where the arm is now (safe from another thread: takes effect next step)."""
        self._stopped = True
        p = self.pose()
        self.station.set_arm_trajectory(Trajectory.hold((p.x_mm, p.y_mm, p.z_mm, p.yaw_deg)))
