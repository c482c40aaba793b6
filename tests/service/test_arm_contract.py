"""The Zenoh arm contract: ZenohArm in the (ACL-secured) station session, the agent serving SimArm."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time

import pytest
from snp_host.interfaces import Arm, DeviceError, Pose
from snp_host.service import codec, keys
from snp_host.service.arm import STOP_SWITCH_INTERVAL_S, ArmAgent, ZenohArm
from snp_host.service.bench_arm import measure_stops, move_in_background
from snp_host.service.session import loopback

from .conftest import ARM, VIEWER, client_config, secured_station_config, wait_for


@pytest.fixture(scope="module")
def sim_arm():
    from snp_sim.arm import SimArm
    from snp_sim.station import SimStation

    st = SimStation("staples", seed=0)
    yield SimArm(st)
    st.close()


@pytest.fixture
def agent_process(port, sessions, credentials, tmp_path):
    """`snp arm agent` in its own process, and a ZenohArm on the secured station session."""
    station = sessions(secured_station_config(port, credentials))
    ident = tmp_path / "arm.id"
    ident.write_text(f"{ARM.user}:{ARM.password}\n")
    with open(tmp_path / "agent.log", "w") as log:     # a file: a full pipe would stall it
        proc = subprocess.Popen(
            [sys.executable, "-m", "snp_host.cli.main", "arm", "agent", "--station-id", "s1",
             "--connect", loopback(port), "--identity-file", str(ident)],
            stdout=log, stderr=subprocess.STDOUT, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        try:
            yield ZenohArm(station, "s1", move_timeout_s=20.0, wait_agent_s=60.0)
        finally:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(20)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


@pytest.fixture
def arm_pair(sim_arm, port, sessions, credentials):
    station = sessions(secured_station_config(port, credentials))
    agent_s = sessions(client_config(port, ARM))
    agent = ArmAgent(agent_s, "s1", sim_arm)
    arm = ZenohArm(station, "s1", move_timeout_s=20.0)
    yield arm, agent, station
    agent.close()


def test_zenoh_arm_is_an_arm_and_moves_through_the_agent(arm_pair, sessions, port):
    arm, agent, station = arm_pair
    assert isinstance(arm, Arm)
    states = []
    station.declare_subscriber(keys.arm("s1", "state"),
                               lambda s: states.append(codec.decode_event(s.payload.to_bytes())))
    reached = arm.move_to(Pose(40.0, -20.0, 130.0, 45.0), 300.0)
    assert reached.x_mm == pytest.approx(40.0, abs=1.0) and reached.yaw_deg == pytest.approx(45.0, abs=0.5)
    assert arm.pose().y_mm == pytest.approx(-20.0, abs=1.0)
    assert wait_for(lambda: len(states) > 3)
    assert {"pose", "moving", "goal_id"} <= set(states[-1].data)


def test_rejected_goal_raises_value_error_and_nothing_moves(arm_pair):
    arm, _, _ = arm_pair
    before = arm.pose()
    with pytest.raises(ValueError, match="workspace"):
        arm.move_to(Pose(5000.0, 0.0, 100.0, 0.0), 100.0)
    assert arm.pose() == before


def test_stop_from_another_thread_halts_a_running_move(agent_process):
    """The agent as deployed (its own process, `snp arm agent`): every stop answers at once.

    The stop used to start seconds late now and then: each GIL hand-over on its path queued
    behind the simulator's stepping thread (docs/zenoh.md, "Stop latency")."""
    arm = agent_process
    arm.move_to(Pose(0.0, 0.0, 150.0, 90.0), 500.0)
    # 300 mm at 2 mm/s: 150 s of simulated time, far longer than the test waits in wall time
    ended, out = move_in_background(arm, Pose(300.0, 0.0, 150.0, 90.0), 2.0)
    time.sleep(0.4)
    t0 = time.monotonic()
    arm.stop()
    assert ended.wait(5.0), "the move ran on after the stop"
    assert out["t"] - t0 < 1.0
    assert -1.0 < out["pose"].x_mm < 100.0    # stopped well short of the goal
    rtts, halts, failures = measure_stops(arm, 5)
    assert failures == 0
    assert max(rtts) < 1.0 and max(halts) < 1.0, (rtts, halts)


class _SlowStartArm:
    """The simulated arm behind a driver that takes a moment to start a move, as a real
    arm's command path does; `go` releases the move."""

    def __init__(self, arm: Arm) -> None:
        self.arm = arm
        self.entered = threading.Event()
        self.go = threading.Event()

    def move_to(self, pose: Pose, speed_mm_s: float, stop_force_n: float | None = None) -> Pose:
        self.entered.set()
        self.go.wait(5.0)
        return self.arm.move_to(pose, speed_mm_s, stop_force_n)

    def pose(self) -> Pose:
        return self.arm.pose()

    def stop(self) -> None:
        self.arm.stop()


def test_a_stop_that_overtakes_a_starting_goal_still_halts_it(sim_arm, port, sessions,
                                                               credentials):
    # SimArm.move_to clears a stop that came before it began: the agent halts the goal again
    slow = _SlowStartArm(sim_arm)
    station = sessions(secured_station_config(port, credentials))
    agent = ArmAgent(sessions(client_config(port, ARM)), "s1", slow)
    try:
        arm = ZenohArm(station, "s1", move_timeout_s=20.0)
        slow.go.set()
        arm.move_to(Pose(0.0, 0.0, 150.0, 90.0), 500.0)
        slow.go.clear()
        slow.entered.clear()
        ended, out = move_in_background(arm, Pose(300.0, 0.0, 150.0, 90.0), 2.0)
        assert slow.entered.wait(5.0)
        arm.stop()                       # the driver has the goal but has not started it
        slow.go.set()
        assert ended.wait(5.0), "the goal ran on after the stop"
        assert -1.0 < out["pose"].x_mm < 20.0
    finally:
        slow.go.set()
        agent.close()


def test_a_serving_agent_caps_the_gil_switch_interval(sim_arm, port, sessions):
    before = sys.getswitchinterval()
    s = sessions(client_config(port, None))
    agents = [ArmAgent(s, "s1", sim_arm), ArmAgent(s, "s2", sim_arm)]
    try:
        assert sys.getswitchinterval() <= STOP_SWITCH_INTERVAL_S
        agents.pop(0).close()
        assert sys.getswitchinterval() <= STOP_SWITCH_INTERVAL_S    # one still serves
    finally:
        for a in agents:
            a.close()
    assert sys.getswitchinterval() == before


def test_missing_agent_is_a_device_error(port, sessions, credentials):
    station = sessions(secured_station_config(port, credentials))
    with pytest.raises(DeviceError, match="no arm agent"):
        ZenohArm(station, "s1", wait_agent_s=0.5)


def test_a_viewer_cannot_serve_the_arm(sim_arm, port, sessions, credentials):
    station = sessions(secured_station_config(port, credentials))
    impostor = ArmAgent(sessions(client_config(port, VIEWER)), "s1", sim_arm)
    try:
        with pytest.raises(DeviceError):
            ZenohArm(station, "s1", wait_agent_s=1.0)
    finally:
        impostor.close()


def test_a_guarded_move_lands_through_the_agent_and_a_bad_guard_is_rejected(arm_pair):
    arm, _, _ = arm_pair
    arm.move_to(Pose(0.0, 120.0, 20.0, 0.0), 300.0)      # beside the container, bare ground
    before = arm.pose()
    with pytest.raises(ValueError, match="stop_force_n"):
        arm.move_to(Pose(0.0, 120.0, -12.0, 0.0), 100.0, -1.0)
    assert arm.pose() == before
    # The plates' tips land on the ground (top at -10.5 mm) short of the -14 mm goal: the
    # reply is the pose where they landed, not an error.
    landed = arm.move_to(Pose(0.0, 120.0, -14.0, 0.0), 100.0, 10.0)
    assert landed.z_mm == pytest.approx(-10.5, abs=1.0)
    arm.move_to(Pose(0.0, 120.0, 20.0, 0.0), 300.0)
