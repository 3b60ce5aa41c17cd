"""Helpers of the multi-process tests: start the case-1 fleet, record it, measure it."""
from __future__ import annotations

import contextlib
import math
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from bcbs_ros import flight_metrics
from bcbs_ros.core.errors import BcbsError
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.ros import codec, qos

#: Test timing: sim seconds per wall second, /clock publications per wall second,
#: follower and simulator rates in sim Hz. 0.2 sim s per clock tick; the simulator takes
#: two RK4 steps per tick and the follower's setpoints are extrapolated in between.
SPEEDUP = 5.0
CLOCK_HZ = 50.0
FOLLOWER_HZ = 5.0
SIM_HZ = 10.0


def case1():
    return load_scenario("case1")


def sim_params(uav):
    s = uav.start
    return {"use_sim_time": True, "uav_id": uav.id, "initial_position_m": list(s.position_m),
            "initial_speed_mps": s.speed_mps,
            "initial_flight_path_angle_deg": math.degrees(s.flight_path_angle_rad),
            "initial_heading_deg": math.degrees(s.heading_rad), "rate_hz": SIM_HZ,
            # A follower starved of CPU for a moment must not send its UAV straight
            # (the simulator's fallback after the timeout).
            "command_timeout_s": 3.0}


def record_heartbeats(probe) -> list:
    """A list the probe fills with the planner's heartbeats as they arrive: (monotonic s
    here, its ``busy`` value)."""
    beats = []
    probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS, lambda m: beats.extend(
        (time.monotonic(), {v.key: v.value for v in st.values}.get("busy")) for st in m.status
        if st.name == codec.PLANNER_STATUS_NAME and any(v.key == "event" and v.value == "heartbeat"
                                                         for v in st.values)))
    return beats


def goals_of(problem):
    pos = np.array([u.goal.position for u in problem.uavs])
    vel = np.array([u.goal.velocity for u in problem.uavs])
    return pos, vel


class Recorder:
    """Subscribes the probe to the fleet's topics and decodes what arrives (in ``frame``)."""

    def __init__(self, probe, ids, *, commands=True, frame="map"):
        self.probe = probe
        self.frame = frame
        self.ids = tuple(ids)
        self.odom = {u: [] for u in ids}
        self.setpoints = {u: [] for u in ids}
        self.modes = {u: [] for u in ids}
        self.plans = []
        self.diags = []
        self.heartbeats = []
        for u in ids:
            probe.record(f"/{u}/odom", Odometry, qos.ODOMETRY,
                         lambda m, u=u: self.odom[u].append(codec.decode_odometry(m, frame=frame)))
            if commands:
                probe.record(f"/{u}/command/trajectory", MultiDOFJointTrajectory, qos.COMMAND,
                             lambda m, u=u: self.setpoints[u].append(codec.decode_setpoint(m, frame=frame)))
                probe.record(f"/{u}/command/mode", String, qos.MODE,
                             lambda m, u=u: self.modes[u].append(m.data))
        self.bad_plans = []
        #: Every plan sample received, copies included; ``plans`` holds each plan once.
        self.plan_samples = []
        probe.record("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN, self._on_plan)
        probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS, self._on_diag)
        self.trigger_pub = probe.publisher("/fleet/replan", MultiDOFJointTrajectory, qos.TRIGGER)

    def release_clock_when_matched(self, sims, timeout=60.0):
        """Once every ``/<id>/odom`` subscription of the probe matched its simulator,
        add the one /clock subscription a held clock (``fleet(recorder=...)``) waits for."""
        subs = [self.probe.subscriptions[f"/{u}/odom"] for u in sims]
        self.probe.wait_for(lambda: all(s.get_publisher_count() >= 1 for s in subs), timeout,
                            "the probe's odometry subscriptions matched every simulator")
        self.probe.node.create_subscription(ClockMsg, "/clock", lambda _msg: None, qos.CLOCK)

    def _on_plan(self, msg):
        try:
            plan = codec.decode_plan(msg, frame=self.frame)
        except BcbsError as exc:  # tests publish malformed plans on purpose
            self.bad_plans.append(exc)
            return
        self.plan_samples.append(plan)
        # The planner sends the newest plan again until every reader acknowledged it
        # (msg_schemas/README.md): a copy is not a new plan.
        if not (self.plans and self.plans[-1].same_as(plan)):
            self.plans.append(plan)

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name == codec.PLANNER_STATUS_NAME:
                kv = {v.key: v.value for v in st.values}
                (self.heartbeats if kv.get("event") == "heartbeat" else self.diags).append(
                    (codec.status_level(st), st.message, kv))

    def answers(self, seq):
        """Diagnostics answering trigger number ``seq`` (1-based, planner's count)."""
        return [d for d in self.diags if d[2].get("trigger") == str(seq)]

    def wait_answer(self, seq, timeout=60.0):
        return self.probe.wait_for(lambda: self.answers(seq), timeout, f"planner answer to trigger {seq}")[-1]

    def sim_time(self):
        return max((o[-1].stamp_ns for o in self.odom.values() if o), default=0)

    def wait_sim_time(self, t_ns, timeout):
        self.probe.wait_for(lambda: all(o and o[-1].stamp_ns >= t_ns for o in self.odom.values()),
                            timeout, f"sim time {t_ns * 1e-9:.1f} s")

    def wait_odometry(self, timeout=60.0, ids=None):
        """Until the probe and the planner (its heartbeat) have odometry of every UAV, and
        the planner is not busy (it loads its solver in its first seconds)."""
        ids = self.ids if ids is None else ids
        self.probe.wait_for(lambda: all(self.odom[u] for u in ids), timeout, "odometry from every UAV")

        def planner_has_all():
            return self.heartbeats and set(ids) <= set(self.heartbeats[-1][2].get("fresh_odometry", "").split(",")) \
                and self.heartbeats[-1][2].get("busy") != "true"
        self.probe.wait_for(planner_has_all, timeout, "planner heartbeat with fresh odometry of every UAV")

    def wait_planner_listening(self, timeout=60.0):
        """Until the planner's /fleet/replan reader matched the probe's trigger writer.

        The trigger QoS is volatile: a sample written before the match is lost, and
        neither the graph (``count_subscribers``) nor a planner heartbeat proves the
        match (CI once lost the first trigger that way and waited 60 s for its answer).
        """
        self.probe.wait_for(lambda: self.trigger_pub.get_subscription_count() >= 1, timeout,
                            "the planner's /fleet/replan subscription matching the probe")

    def trigger(self, ids, positions, velocities, frame="map"):
        """Publish a trigger (see :meth:`wait_planner_listening`)."""
        self.wait_planner_listening()
        msg = codec.encode_trigger(ids, positions, velocities, stamp=self.probe.now_ns())
        msg.header.frame_id = frame
        self.trigger_pub.publish(msg)

    # ------------------------------------------------------------------ measures

    def track(self, uid, t_from_ns=None, t_to_ns=None):
        """Odometry of one UAV as (t_ns (k,), positions (k, 3)), sorted, optionally cut."""
        return flight_metrics.track(self.odom[uid], t_from_ns, t_to_ns)

    def min_separation(self, t_from_ns, t_to_ns, step_s=0.2):
        """Smallest pairwise distance of odometry interpolated on a common grid, m."""
        return flight_metrics.min_separation({u: self.odom[u] for u in self.ids}, t_from_ns, t_to_ns,
                                             int(step_s * 1e9))

    def arrival(self, uid, goal, t_from_ns, t_to_ns):
        """(time s, distance m) of the closest approach of the odometry path to ``goal``
        within the window (the loiter after T passes the goal again every period)."""
        return flight_metrics.closest_approach(self.odom[uid], goal, t_from_ns, t_to_ns)

    def tracking_error(self, uid, t_from_ns, t_to_ns):
        """Largest |commanded - flown| position, m, over odometry stamps in the window."""
        return flight_metrics.tracking_error(self.setpoints[uid], self.odom[uid], t_from_ns, t_to_ns)

    def switch_jump(self, uid, t_switch_ns):
        """|first setpoint at or after the switch - the one before, carried to its stamp|, m."""
        sps = sorted(self.setpoints[uid], key=lambda s: s.stamp_ns)
        after = [s for s in sps if s.stamp_ns >= t_switch_ns]
        before = [s for s in sps if s.stamp_ns < t_switch_ns]
        first = after[0]
        p_before, _ = before[-1].extrapolate(first.stamp_ns)
        return float(np.linalg.norm(first.position_m - p_before))


def follower_io(probe, uid):
    """The probe records a follower's setpoints ({stamp ns: Setpoint}) and feedforward
    (list), and publishes its odometry and ``/fleet/plan``: (setpoints, ffs, odom_pub, plan_pub)."""
    setpoints, ffs = {}, []
    probe.record(f"/{uid}/command/trajectory", MultiDOFJointTrajectory, qos.COMMAND,
                 lambda m: setpoints.setdefault(codec.time_to_ns(m.header.stamp), codec.decode_setpoint(m)))
    probe.record(f"/{uid}/command/feedforward", JointState, qos.COMMAND,
                 lambda m: ffs.append(codec.decode_feedforward(m)))
    return (setpoints, ffs, probe.publisher(f"/{uid}/odom", Odometry, qos.ODOMETRY),
            probe.publisher("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN))


def set_parameter(probe, node_name, name, value, timeout=30.0):
    """Set one parameter of another node through its set_parameters service."""
    client = probe.node.create_client(SetParameters, f"/{node_name}/set_parameters")
    probe.wait_for(lambda: client.service_is_ready(), timeout, f"/{node_name}/set_parameters")
    pv = ParameterValue()
    if isinstance(value, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, value
    elif isinstance(value, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, value
    elif isinstance(value, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, value
    elif isinstance(value, str):
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, value
    elif isinstance(value, list) and all(isinstance(x, float) for x in value):
        pv.type, pv.double_array_value = ParameterType.PARAMETER_DOUBLE_ARRAY, value
    else:
        raise TypeError(value)
    future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(name=name, value=pv)]))
    probe.wait_for(future.done, timeout, f"set {node_name}.{name}")
    return future.result().results[0]


@contextlib.contextmanager
def fleet(launch, problem, *, followers=True, planner_params=None, extra_subscribers=1,
          sims=None, speedup=SPEEDUP, recorder=None, follower_params=None, namespaced=False, sim_extra=None):
    """Start sim_clock, a sim_uav and a follower per UAV, and the planner.

    The clock holds until every node (and ``extra_subscribers`` probes) subscribed to
    /clock, so the mission starts from the scenario's start states. With a ``recorder``
    it also holds until the recorder's odometry subscriptions matched every simulator:
    a /clock subscription alone says nothing of /<id>/odom, and a best-effort sample
    sent before the match is gone (CI once recorded a first sample 1 s into the flight).
    ``follower_params``: {uav id: extra parameters of that follower}. ``namespaced``:
    each simulator and follower is started in ``/<id>`` (``-r __ns:=/<id>``) with neither
    a ``uav_id`` nor a node name (the names they take from the namespace). ``sim_extra``:
    extra parameters of every simulator (e.g. the ``wind_mps`` it flies in).
    """
    ids = [u.id for u in problem.uavs]
    sims = ids if sims is None else sims
    n_nodes = len(sims) + (len(ids) if followers else 0) + 1 + extra_subscribers
    if recorder is not None:
        n_nodes += 1  # the gate subscription below
    with contextlib.ExitStack() as stack:
        clock = stack.enter_context(launch("sim_clock", {"speedup": speedup, "rate_hz": CLOCK_HZ,
                                                         "wait_for_subscribers": n_nodes}))
        procs = {"clock": clock}
        for u in problem.uavs:
            naming = {"namespace": f"/{u.id}"} if namespaced else None
            if u.id in sims:
                params = {**sim_params(u), **(sim_extra or {})}
                if naming:
                    del params["uav_id"]
                procs[f"sim_{u.id}"] = stack.enter_context(
                    launch("sim_uav", params, **(naming or {"name": f"sim_{u.id}"})))
            if followers:
                params = {"use_sim_time": True, "rate_hz": FOLLOWER_HZ, **(follower_params or {}).get(u.id, {})}
                if not naming:
                    params["uav_id"] = u.id
                procs[f"follower_{u.id}"] = stack.enter_context(
                    launch("follower", params, **(naming or {"name": f"follower_{u.id}"})))
        # max_odom_age_s 2 (sim s): at the test speed-up, 0.5 s of sim time is 0.1 s of
        # wall time, and a sim process starved that long on a busy 2-core machine tripped
        # the staleness check mid-mission (seen in CI beside other suites). The check
        # itself is tested at 0.5 s in test_health.py; tests may override.
        params = {"use_sim_time": True, "uav_ids": ids, "separation_m": problem.separation_m,
                  "start_delay_s": 15.0, "max_odom_age_s": 2.0}
        params.update(planner_params or {})
        procs["planner"] = stack.enter_context(launch("planner", params))
        if recorder is not None:
            recorder.release_clock_when_matched(sims)
        yield procs


def shared_memory_of(pid: int) -> list:
    """The Fast DDS shared-memory files (``/dev/shm/fastrtps_*``) process ``pid`` maps."""
    with open(f"/proc/{pid}/maps") as f:
        return sorted({line.split()[-1] for line in f if "/dev/shm/fastrtps" in line})


class StraightOdometry:
    """The probe publishes ``/<id>/odom`` of UAVs in straight flight from their start
    states, stamped with the probe's clock, every ``period_s`` wall seconds.

    For tests of the planner alone (no simulator, no clock: run it and the probe on wall
    time). With ``moving=False`` every sample is the start state itself (position and
    velocity), stamped now: the planner then sees the same state at every trigger, so its
    requests do not depend on how long the test took to get there. ``silence(uid)``
    stops one UAV's odometry, so that it turns stale.
    """

    def __init__(self, probe, uavs, period_s=0.05, moving=True, frame="map", wind_mps=None):
        self.probe = probe
        self.frame = frame
        #: The air mass's velocity (3,) m/s: the start velocities are air-relative, the
        #: odometry reports (and a moving UAV flies) their ground velocity, plus the wind.
        self.wind = np.zeros(3) if wind_mps is None else np.asarray(wind_mps, dtype=float)
        self.uavs = {u.id: u for u in uavs}
        self.moving = moving
        self.silent = set()
        self.t_start_ns = probe.now_ns()
        self._pubs = {uid: probe.publisher(f"/{uid}/odom", Odometry, qos.ODOMETRY) for uid in self.uavs}
        self._timer = probe.node.create_timer(period_s, self.publish)

    def state(self, uid, t_ns):
        """(position (3,) m, air velocity (3,) m/s) of ``uid`` published at ROS time ``t_ns``."""
        s = self.uavs[uid].start
        if not self.moving:
            return s.position, s.velocity
        return s.position + (s.velocity + self.wind) * (t_ns - self.t_start_ns) * 1e-9, s.velocity

    def publish(self):
        now = self.probe.now_ns()
        for uid in self.uavs:
            if uid in self.silent:
                continue
            p, v = self.state(uid, now)
            speed = float(np.linalg.norm(v))
            gamma, psi = math.atan2(v[2], math.hypot(v[0], v[1])), math.atan2(v[1], v[0])
            self._pubs[uid].publish(codec.encode_odometry(now, uid, [*p, speed, gamma, psi], frame=self.frame,
                                                          wind_mps=self.wind))

    def silence(self, uid):
        self.silent.add(uid)

    def resume(self, uid):
        self.silent.discard(uid)

    def close(self):
        self._timer.cancel()


class PlanOdometry(StraightOdometry):
    """Odometry of UAVs that track perfectly: each flies the newest plan of ``plans``
    (a list the caller keeps appending to, e.g. ``Recorder.plans``) whose epoch has
    passed, held at its end state after T, and straight flight from its start state
    before any. For tests of the planner's logic, where tracking is not the question
    (the closed-loop tests fly the simulator)."""

    def __init__(self, probe, uavs, plans, period_s=0.05):
        self.plans = plans
        super().__init__(probe, uavs, period_s)

    def plans_of(self, uid):
        """The plans ``uid`` may fly (all of them here; a subclass can leave some out)."""
        return self.plans

    def state(self, uid, t_ns):
        flown = [p for p in self.plans_of(uid) if p.stamp_ns <= t_ns and uid in p.uav_ids]
        if not flown:
            return super().state(uid, t_ns)
        plan = flown[-1]
        t = min(plan.time_into_plan_s(t_ns), plan.duration_s)
        p, v, _ = plan.trajectory_of(uid).sample(np.array([t]))
        return p[0], v[0]
