"""The Zenoh arm contract: `ZenohArm` (an `Arm` backend) and `ArmAgent` (serves any `Arm`).

Keys under `snp/<station>/arm/` (docs/zenoh.md has message examples):

    move   queryable (agent): goal {"goal_id", "pose": {x_mm, y_mm, z_mm, yaw_deg},
           "speed_mm_s", ["stop_force_n"]} (with stop_force_n a guarded move, which ends
           without error where the plates land on material); replies when the move ends: ok {"goal_id", "pose", "duration_s"}
           or error {"code": rejected|busy|failed|stopped, "message"}
    stop   queryable (agent): halt at once and hold, a goal it overtook included; replies
           {"stopped": true, "pose"}; sent REAL_TIME + express
    pose   queryable (agent): the current pose
    state  publication (agent): {"pose", "moving", "goal_id"} every `state_period_s`
    alive  liveliness token of the agent

A real-arm driver (a ROS 2 node through the Zenoh-ROS 2 bridge, a vendor SDK process)
implements the agent's side of these keys; the orchestrator is unchanged. The agent runs in
its own process: a CPU-bound Python driver (the pybullet simulator) holds the GIL, and every
Zenoh callback and reply wake-up in its process waits for it (docs/zenoh.md, "Stop latency").
"""

from __future__ import annotations

import json
import logging
import math
import sys
import threading
import time
import uuid
from typing import Any

import zenoh

from snp_host.interfaces import Arm, DeviceError, Pose
from snp_host.service import codec, keys

log = logging.getLogger(__name__)


def pose_dict(p: Pose) -> dict[str, float]:
    return {"x_mm": p.x_mm, "y_mm": p.y_mm, "z_mm": p.z_mm, "yaw_deg": p.yaw_deg}


def pose_from(d: Any) -> Pose:
    if not isinstance(d, dict):
        raise ValueError("pose must be an object with x_mm, y_mm, z_mm, yaw_deg")
    vals = []
    for k in ("x_mm", "y_mm", "z_mm", "yaw_deg"):
        v = d.get(k)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"pose.{k} must be a finite number, got {v!r}")
        vals.append(float(v))
    return Pose(*vals)


def _enc(kind: str) -> zenoh.Encoding:
    return zenoh.Encoding(codec.json_encoding(kind))


# While an agent serves, the interpreter's GIL switch interval is at most this (CPython's
# default is 5 ms). A CPU-bound driver (the pybullet simulator, which never releases the GIL)
# holds the GIL through a move; every hand-over on the stop path (the callback thread waking,
# the driver's lock, the reply) waits up to one interval for it. docs/zenoh.md, "Stop latency".
STOP_SWITCH_INTERVAL_S = 0.0005
_switch_lock = threading.Lock()
_switch = {"agents": 0, "before": 0.0, "set": 0.0}      # set 0: the interval was not lowered


def shorten_switch_interval(interval_s: float = STOP_SWITCH_INTERVAL_S) -> None:
    """For the whole life of a process that steps a CPU-bound simulator beside Zenoh or
    device-link threads (`snp station --sim`, `snp demo`): never lengthens the interval."""
    sys.setswitchinterval(min(sys.getswitchinterval(), interval_s))


def _cap_switch_interval(interval_s: float) -> None:
    with _switch_lock:
        if _switch["agents"] == 0:
            _switch["before"] = sys.getswitchinterval()
            _switch["set"] = interval_s if _switch["before"] > interval_s else 0.0
            if _switch["set"]:
                sys.setswitchinterval(interval_s)
        _switch["agents"] += 1


def _release_switch_interval() -> None:
    """The last agent out restores the interval, unless someone changed it meanwhile."""
    with _switch_lock:
        _switch["agents"] -= 1
        if _switch["agents"] == 0 and _switch["set"] and sys.getswitchinterval() == _switch["set"]:
            sys.setswitchinterval(_switch["before"])


class ArmAgent:
    """Serves an `Arm` on the contract keys; one goal at a time, stop always.

    `switch_interval_s` caps `sys.getswitchinterval()` while agents serve (the first agent's
    value; the last agent's `close` restores it); None leaves the interpreter alone."""

    def __init__(self, session: zenoh.Session, station: str, arm: Arm,
                 state_period_s: float = 0.05,
                 switch_interval_s: float | None = STOP_SWITCH_INTERVAL_S) -> None:
        self._capped = switch_interval_s is not None
        if switch_interval_s is not None:
            _cap_switch_interval(switch_interval_s)
        self.session = session
        self.station = keys.check_station_id(station)
        self.arm = arm
        self._lock = threading.Lock()
        self._goal: str | None = None
        # Stops counted; a goal remembers the count it was accepted under, so a goal that a
        # stop overtook (sent before it, started by the driver after it) is halted again.
        self._stops = 0
        self._goal_stops = 0
        self._closing = threading.Event()
        self._decls: list[Any] = [
            session.declare_queryable(keys.arm(station, "move"), self._on_move),
            session.declare_queryable(keys.arm(station, "stop"), self._on_stop),
            session.declare_queryable(keys.arm(station, "pose"), self._on_pose),
        ]
        self._state_pub = session.declare_publisher(
            keys.arm(station, "state"), encoding=_enc("arm_state"),
            congestion_control=zenoh.CongestionControl.DROP)
        self._decls.append(self._state_pub)
        self._decls.append(session.liveliness().declare_token(keys.arm(station, "alive")))
        self._state_period_s = state_period_s
        self._last_pose: dict[str, float] | None = None
        self._state_thread = threading.Thread(target=self._publish_state, daemon=True,
                                              name=f"arm-state-{station}")
        self._state_thread.start()

    def _reply_ok(self, q: zenoh.Query, data: dict[str, Any]) -> None:
        q.reply(str(q.key_expr), codec.encode_ok("arm", data), encoding=_enc("reply"))

    def _reply_err(self, q: zenoh.Query, code: str, message: str) -> None:
        q.reply_err(codec.encode_error("arm", code, message), encoding=_enc("error"))

    def _on_move(self, q: zenoh.Query) -> None:
        try:
            goal = codec.decode_json_object(q.payload.to_bytes() if q.payload else b"", "goal")
            pose = pose_from(goal.get("pose"))
            speed = goal.get("speed_mm_s")
            if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not speed > 0:
                raise ValueError(f"speed_mm_s must be a positive number, got {speed!r}")
            stop_force = goal.get("stop_force_n")
            if stop_force is not None and (isinstance(stop_force, bool) or not isinstance(stop_force, (int, float))
                                           or not math.isfinite(stop_force) or not stop_force > 0):
                raise ValueError(f"stop_force_n must be a positive number, got {stop_force!r}")
            goal_id = str(goal.get("goal_id") or uuid.uuid4().hex)
        except ValueError as exc:
            self._reply_err(q, "rejected", str(exc))
            q.drop()
            return
        with self._lock:
            if self._goal is not None:
                busy = self._goal
                self._reply_err(q, "busy", f"goal {busy} is running")
                q.drop()
                return
            self._goal = goal_id
            self._goal_stops = self._stops
        threading.Thread(target=self._run_move,
                         args=(q, goal_id, pose, float(speed), None if stop_force is None else float(stop_force)),
                         daemon=True, name=f"arm-goal-{goal_id[:8]}").start()

    def _overtaken(self) -> bool:
        """A stop arrived after the running goal was accepted."""
        with self._lock:
            return self._goal is not None and self._stops != self._goal_stops

    def _run_move(self, q: zenoh.Query, goal_id: str, pose: Pose, speed: float,
                  stop_force_n: float | None) -> None:
        t0 = time.perf_counter()
        try:
            if self._overtaken():
                # stopped before the driver started: stay where the arm is
                reached = self.arm.pose()
            elif stop_force_n is None:   # an arm without force sensing need not take the argument
                reached = self.arm.move_to(pose, speed)
            else:
                reached = self.arm.move_to(pose, speed, stop_force_n)
            self._reply_ok(q, {"goal_id": goal_id, "pose": pose_dict(reached),
                               "duration_s": time.perf_counter() - t0})
        except ValueError as exc:
            self._reply_err(q, "rejected", str(exc))
        except Exception as exc:  # DeviceError and anything the driver raises
            self._reply_err(q, "failed", f"{type(exc).__name__}: {exc}")
        finally:
            with self._lock:
                self._goal = None
            q.drop()

    def _on_stop(self, q: zenoh.Query) -> None:
        try:
            with self._lock:
                self._stops += 1
            self.arm.stop()
            # Answer at once: reading the pose now would wait for the stepping move to let go
            # of the simulator, and a stop must never be late. The last published pose serves.
            self._reply_ok(q, {"stopped": True, "pose": self._last_pose})
        except Exception as exc:
            self._reply_err(q, "failed", f"stop: {exc}")
        finally:
            q.drop()

    def _on_pose(self, q: zenoh.Query) -> None:
        try:
            self._reply_ok(q, {"pose": pose_dict(self.arm.pose())})
        except Exception as exc:
            self._reply_err(q, "failed", f"pose: {exc}")
        finally:
            q.drop()

    def _publish_state(self) -> None:
        seq = 0
        while not self._closing.wait(self._state_period_s):
            try:
                if self._overtaken():
                    # The goal's driver call began after the stop and may have cleared it
                    # (SimArm.move_to does): halt again until that goal has ended.
                    self.arm.stop()
                with self._lock:
                    goal = self._goal
                data = {"pose": pose_dict(self.arm.pose()), "moving": goal is not None,
                        "goal_id": goal}
                self._last_pose = data["pose"]
                self._state_pub.put(codec.encode_event("arm_state", self.station, data, seq))
                seq += 1
            except Exception as exc:  # the session is closing
                log.debug("arm state not published: %s", exc)

    def close(self) -> None:
        self._closing.set()
        self._state_thread.join(2.0)
        for d in reversed(self._decls):
            try:
                d.undeclare()
            except Exception:
                pass
        self._decls.clear()
        if self._capped:
            self._capped = False
            _release_switch_interval()


class ZenohArm:
    """`Arm` over the contract: goals go to the agent, the call blocks until it answers.

    `move_timeout_s` bounds one move (the agent answers when the move ends); a missing or
    silent agent raises DeviceError, a rejected goal ValueError (nothing moved)."""

    def __init__(self, session: zenoh.Session, station: str, *, move_timeout_s: float = 30.0,
                 call_timeout_s: float = 2.0, wait_agent_s: float = 5.0) -> None:
        self.session = session
        self.station = keys.check_station_id(station)
        self.move_timeout_s = move_timeout_s
        self.call_timeout_s = call_timeout_s
        if wait_agent_s > 0 and not self.wait_for_agent(wait_agent_s):
            raise DeviceError(f"no arm agent alive on {keys.arm(station, 'alive')} "
                              f"after {wait_agent_s:g} s")
        if wait_agent_s > 0:
            # Alive is not serving: the agent must answer once before any goal.
            self._call("pose", {}, max(wait_agent_s, call_timeout_s))

    def wait_for_agent(self, timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while True:
            replies = self.session.liveliness().get(keys.arm(self.station, "alive"), timeout=0.5)
            if any(r.ok is not None for r in replies):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.1)

    def _call(self, verb: str, body: dict[str, Any], timeout_s: float,
              priority: zenoh.Priority = zenoh.Priority.DATA, express: bool = False
              ) -> dict[str, Any]:
        replies = self.session.get(keys.arm(self.station, verb), payload=json.dumps(body).encode(),
                                   encoding=_enc("arm_goal"), timeout=timeout_s,
                                   priority=priority, express=express)
        for r in replies:
            if r.ok is None and not r.err.payload.to_bytes().lstrip().startswith(b"{"):
                # not the agent's typed error: Zenoh's own (e.g. the query timed out)
                raise DeviceError(f"arm agent did not answer {verb}: "
                                  f"{r.err.payload.to_bytes()[:120]!r}")
            raw = r.ok.payload.to_bytes() if r.ok is not None else r.err.payload.to_bytes()
            try:
                obj = codec.decode_json_object(raw, f"arm {verb} reply")
            except codec.CodecError as exc:
                raise DeviceError(f"arm agent sent a bad reply: {exc}") from None
            if obj.get("ok") is True:
                return obj.get("data") or {}
            err = obj.get("error") or {}
            code, msg = err.get("code", "failed"), err.get("message", "")
            if code == "rejected":
                raise ValueError(f"arm rejected the goal: {msg}")
            raise DeviceError(f"arm {verb} {code}: {msg}")
        raise DeviceError(f"arm agent did not answer {verb} within {timeout_s:g} s")

    def move_to(self, pose: Pose, speed_mm_s: float, stop_force_n: float | None = None) -> Pose:
        goal: dict[str, Any] = {"goal_id": uuid.uuid4().hex, "pose": pose_dict(pose), "speed_mm_s": speed_mm_s}
        if stop_force_n is not None:
            goal["stop_force_n"] = stop_force_n
        data = self._call("move", goal, self.move_timeout_s)
        try:
            return pose_from(data.get("pose"))
        except ValueError as exc:
            raise DeviceError(f"arm agent reply: {exc}") from None

    def pose(self) -> Pose:
        try:
            return pose_from(self._call("pose", {}, self.call_timeout_s).get("pose"))
        except ValueError as exc:
            raise DeviceError(f"arm agent reply: {exc}") from None

    def stop(self) -> None:
        """Safe from any thread: the stop query does not wait for a running move.

        Sent at real-time priority, unbatched (the agent's reply takes the query's QoS), so
        on a link shared with telemetry it never queues behind bulk data."""
        self._call("stop", {}, self.call_timeout_s, zenoh.Priority.REAL_TIME, express=True)
