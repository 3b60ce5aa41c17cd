"""``planner``: the central vehicle's replanner.

Subscribes ``/<uav_id>/odom`` for every id in ``uav_ids`` (sensor-data QoS) and
``/fleet/replan`` (layout in ``msg_schemas/``). On a trigger it

1. validates it (:func:`bcbs_ros.ros.codec.decode_trigger`; ids known; odometry of every
   UAV to replan present and younger than ``max_odom_age_s``),
2. fixes the plan epoch ``t0 = now + start_delay_s`` (ROS time),
3. hands the request to a worker thread (the executor never blocks on a solve; at most
   one request waits: a newer trigger replaces a waiting one, which is reported as
   superseded), which predicts every UAV's state at t0 - from the plan it flies (its
   curve, or its loiter circle after t0 + T) when it flies one and its odometry agrees
   with that plan within ``max_plan_deviation_m``, otherwise from odometry by
   straight-line flight - builds a :class:`bcbs_ros.core.problem.Problem` and calls
   :func:`bcbs_ros.core.solver.solve`,
4. publishes ``/fleet/plan`` (reliable, transient-local) and ``/fleet/plan_markers`` only
   if the result is a certified-safe success *and* it is ready before t0.

It always answers on ``/diagnostics`` (status ``bcbs_planner``): OK with what was
published, or ERROR with a message naming the problem (bad trigger field, unknown id,
missing or stale odometry, unreachable goal, failed solve, late solve); the plan in
force then stays. Key-values: ``event``, ``trigger``, ``solve_time_ms``, ``T_s``,
``certified_min_separation_m``, ``iterations``, ``plan_stamp`` (epoch of the plan in
force, s), ``uav_ids``, and for a published plan ``handling_ms`` (wall time from the
trigger's arrival to the plan's publication). A heartbeat status (``event`` = ``heartbeat``, with
``fresh_odometry``: the ids whose odometry is younger than ``max_odom_age_s``) goes out
once a wall second, also while a solve runs.

Only the UAVs a trigger names are replanned; the others keep their plans, and the
separation certificate covers the replanned UAVs among themselves.
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from trajectory_msgs.msg import MultiDOFJointTrajectory
from visualization_msgs.msg import MarkerArray

from ..core.boundary import BoundaryState
from ..core.errors import BcbsError, InvalidInputError
from ..core.loiter import loiter_circle
from ..core.problem import DEFAULT_DEGREE, DEFAULT_NODES, DEFAULT_SEPARATION_M, Problem, UavSpec
from ..core.solver import solve
from . import codec, qos, run_node
from .params import (DEGREE_PARAM_RANGE, Param, ParameterBlock, check_uav_id, validate_vehicle,
                     vehicle_from_values, vehicle_params)

OK, WARN, ERROR = DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0], DiagnosticStatus.ERROR[0]
#: Plans remembered per UAV (the newest few; a trigger's t0 may fall before the newest epoch).
PLAN_HISTORY = 4


def planner_params():
    return [
        Param("uav_ids", ["uav1", "uav2", "uav3"], "Ids of the UAVs this planner commands (ROS names).",
              read_only=True),
        Param("separation_m", DEFAULT_SEPARATION_M, "Minimum separation E_d between every pair, m.", 1.0, 1.0e5),
        Param("degree", DEFAULT_DEGREE, "Bezier degree n of every axis (-).", *DEGREE_PARAM_RANGE),
        Param("nodes", DEFAULT_NODES, "LGL nodes m at which the NLP imposes the path constraints (-).", 10, 2000),
        Param("max_odom_age_s", 0.5, "Odometry older than this (ROS time) at a trigger is stale, s.", 0.001, 3600.0),
        Param("solve_budget_s", 0.0, "Wall-time budget of one solve, s (0: none).", 0.0, 600.0),
        Param("start_delay_s", 2.0,
              "Plan epoch t0 = trigger time + this, s of ROS time: long enough to solve and deliver.",
              0.01, 600.0),
        Param("max_plan_deviation_m", 50.0,
              "A UAV whose odometry is further than this from the plan it flies is predicted from "
              "odometry instead, m.", 0.1, 1.0e5),
        *vehicle_params(),
    ]


def _validate(values):
    ids = values["uav_ids"]
    for k, uid in enumerate(ids):
        check_uav_id(uid, f"uav_ids[{k}]")
    if len(set(ids)) != len(ids):
        raise InvalidInputError("uav_ids", ids, "ids must be unique")
    validate_vehicle(values)


class _Request:
    """A validated trigger waiting for the worker."""

    def __init__(self, seq, trigger, now_ns, t0_ns, odometry, values):
        self.received = time.monotonic()
        self.seq = seq
        self.trigger = trigger
        self.now_ns = now_ns
        self.t0_ns = t0_ns
        self.odometry = odometry  # {id: OdometrySample}
        self.values = values  # parameter snapshot


class Planner(Node):
    def __init__(self):
        super().__init__("planner")
        self.params = ParameterBlock(self, planner_params(), validate=_validate)
        self.log = self.get_logger()
        self.uav_ids = tuple(self.params["uav_ids"])
        self._lock = threading.Condition()
        self._odom: dict = {}
        self._plans: dict = {uid: [] for uid in self.uav_ids}  # id -> [FleetPlan] by epoch
        self._plan_stamp_ns = None  # epoch of the newest published plan
        self._pending: _Request | None = None
        self._solving = False
        self._seq = 0
        self._closing = False
        self._pub_plan = self.create_publisher(MultiDOFJointTrajectory, "/fleet/plan", qos.PLAN)
        self._pub_markers = self.create_publisher(MarkerArray, "/fleet/plan_markers", qos.MARKERS)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        for uid in self.uav_ids:
            self.create_subscription(Odometry, f"/{uid}/odom", lambda m, u=uid: self._on_odom(u, m), qos.ODOMETRY)
        self.create_subscription(MultiDOFJointTrajectory, "/fleet/replan", self._on_trigger, qos.TRIGGER)
        self.create_timer(1.0, self._heartbeat, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._worker = threading.Thread(target=self._work, name="bcbs_solver", daemon=True)
        self._worker.start()
        self.log.info(f"planner: uav_ids {list(self.uav_ids)}, E_d {self.params['separation_m']:g} m, "
                      f"degree {self.params['degree']}, start_delay {self.params['start_delay_s']:g} s")

    def close(self):
        with self._lock:
            self._closing = True
            self._lock.notify_all()
        self._worker.join(timeout=5.0)

    # ------------------------------------------------------------------ diagnostics

    def _diag(self, level, event, message, seq=None, **values):
        with self._lock:
            stamp = self._plan_stamp_ns
        kv = {"event": event, "trigger": "" if seq is None else seq,
              "solve_time_ms": "", "T_s": "", "certified_min_separation_m": "", "iterations": "",
              "plan_stamp": "" if stamp is None else f"{stamp * 1e-9:.9f}"}
        kv.update({k: v for k, v in values.items()})
        self._pub_diag.publish(codec.diagnostic_array(self.get_clock().now().nanoseconds, level, message, kv))
        if level == ERROR:
            self.log.error(message)
        elif level == WARN:
            self.log.warn(message)
        else:
            self.log.info(message)

    def _heartbeat(self):
        now = self.get_clock().now().nanoseconds
        max_age_ns = self.params["max_odom_age_s"] * 1e9
        with self._lock:
            busy = self._solving or self._pending is not None
            fresh = [u for u in self.uav_ids if u in self._odom and now - self._odom[u].stamp_ns <= max_age_ns]
            stamp = self._plan_stamp_ns
        self._pub_diag.publish(codec.diagnostic_array(
            now, OK, "solving" if busy else "idle",
            {"event": "heartbeat", "trigger": self._seq, "fresh_odometry": ",".join(fresh),
             "plan_stamp": "" if stamp is None else f"{stamp * 1e-9:.9f}"}))

    # ------------------------------------------------------------------ inputs

    def _on_odom(self, uid, msg):
        try:
            sample = codec.decode_odometry(msg)
        except BcbsError as exc:
            self.log.warn(f"ignored odometry of {uid}: {exc}", throttle_duration_sec=5.0)
            return
        with self._lock:
            self._odom[uid] = sample

    def _on_trigger(self, msg):
        self._seq += 1
        seq = self._seq
        now = self.get_clock().now().nanoseconds
        try:
            trigger = codec.decode_trigger(msg)
            unknown = [u for u in trigger.uav_ids if u not in self.uav_ids]
            if unknown:
                raise InvalidInputError("joint_names", unknown,
                                        f"unknown UAV id; this planner commands {list(self.uav_ids)}")
            values = dict(self.params.values)
            max_age = values["max_odom_age_s"]
            with self._lock:
                odometry = {u: self._odom.get(u) for u in trigger.uav_ids}
            for uid, odom in odometry.items():
                if odom is None:
                    raise InvalidInputError(f"/{uid}/odom", None, "no odometry received: cannot plan from an "
                                                                  "unknown state")
                age = (now - odom.stamp_ns) * 1e-9
                if age > max_age:
                    raise InvalidInputError(f"/{uid}/odom", f"{age:.3f} s old",
                                            f"stale odometry (max_odom_age_s = {max_age:g})")
        except BcbsError as exc:
            self._diag(ERROR, "trigger_refused", f"trigger {seq} refused: {exc}; plan in force kept", seq)
            return
        except Exception as exc:  # a hostile message must not take the planner down
            self._diag(ERROR, "trigger_refused", f"trigger {seq} refused: unreadable ({exc!r}); plan in force "
                                                 "kept", seq)
            return
        t0 = now + int(round(values["start_delay_s"] * 1e9))
        request = _Request(seq, trigger, now, t0, odometry, values)
        with self._lock:
            replaced = self._pending
            self._pending = request
            self._lock.notify_all()
        if replaced is not None:
            self._diag(WARN, "superseded", f"trigger {replaced.seq} superseded by trigger {seq} before its solve "
                                           "started", replaced.seq)

    # ------------------------------------------------------------------ worker

    def _work(self):
        while True:
            with self._lock:
                while self._pending is None and not self._closing:
                    self._lock.wait()
                if self._closing:
                    return
                request, self._pending = self._pending, None
                self._solving = True
            try:
                self._handle(request)
            except Exception as exc:  # a bug must not kill the worker: report and go on
                self._diag(ERROR, "internal_error", f"trigger {request.seq}: internal error {exc!r}; plan in "
                                                    "force kept", request.seq)
            finally:
                with self._lock:
                    self._solving = False

    def _plan_at(self, uid, t_ns):
        """The newest plan of ``uid`` whose epoch is <= t_ns, or None."""
        with self._lock:
            plans = list(self._plans[uid])
        flown = [p for p in plans if p.stamp_ns <= t_ns]
        return flown[-1] if flown else None

    def _predict(self, uid, odom, t0_ns, vehicle, max_dev_m):
        """(position (3,), velocity (3,), source text) of ``uid`` at t0."""
        plan_then = self._plan_at(uid, t0_ns)
        plan_now = self._plan_at(uid, odom.stamp_ns)
        if plan_then is not None and plan_now is not None:
            p_odom_plan = self._plan_state(plan_now, uid, odom.stamp_ns, vehicle)[0]
            dev = float(np.linalg.norm(p_odom_plan - odom.position_m))
            if dev <= max_dev_m:
                p, v = self._plan_state(plan_then, uid, t0_ns, vehicle)
                return p, v, "plan"
            source = f"odometry ({dev:.1f} m off its plan)"
        else:
            source = "odometry"
        dt = (t0_ns - odom.stamp_ns) * 1e-9
        return odom.position_m + odom.velocity_mps * dt, odom.velocity_mps.copy(), source

    @staticmethod
    def _plan_state(plan, uid, t_ns, vehicle):
        traj = plan.trajectory_of(uid)
        t = plan.time_into_plan_s(t_ns)
        if t <= plan.duration_s:
            p, v, _ = traj.sample(max(t, 0.0))
            return p[0], v[0]
        p_end, v_end, _ = traj.sample(plan.duration_s)
        p, v, _ = loiter_circle(p_end[0], v_end[0], vehicle).sample(t - plan.duration_s)
        return p[0], v[0]

    def _handle(self, req: _Request):
        values, trig = req.values, req.trigger
        try:
            vehicle = vehicle_from_values(values)
            uavs, sources = [], []
            for k, uid in enumerate(trig.uav_ids):
                p, v, src = self._predict(uid, req.odometry[uid], req.t0_ns, vehicle, values["max_plan_deviation_m"])
                sources.append(f"{uid} from {src}")
                start = BoundaryState.from_position_velocity(p, v, field=f"{uid} start velocity")
                goal = BoundaryState.from_position_velocity(trig.goal_positions[k], trig.goal_velocities[k],
                                                            field=f"points[0].velocities[{k}].linear")
                self._check_reachable(uid, k, goal, vehicle)
                uavs.append(UavSpec(id=uid, start=start, goal=goal, vehicle=vehicle, degree=values["degree"]))
            problem = Problem(uavs=tuple(uavs), separation_m=values["separation_m"], nodes=values["nodes"])
        except BcbsError as exc:
            self._diag(ERROR, "trigger_refused", f"trigger {req.seq} refused: unreachable or invalid goal: {exc}; "
                                                 "plan in force kept", req.seq)
            return
        budget = values["solve_budget_s"] or None
        result = solve(problem, budget_s=budget)
        cert = result.report.separation.min_lower_bound_m if result.report is not None else math.nan
        stats = dict(solve_time_ms=f"{result.solve_time_s * 1e3:.1f}", T_s=f"{result.T_s:.3f}",
                     certified_min_separation_m=f"{cert:.1f}", iterations=result.iterations,
                     uav_ids=",".join(trig.uav_ids), start_states="; ".join(sources))
        if not result.success:
            self._diag(ERROR, "solve_failed", f"trigger {req.seq}: no certified-safe plan "
                                              f"({result.status.value}): {result.message}; plan in force kept",
                       req.seq, **stats)
            return
        now = self.get_clock().now().nanoseconds
        if now >= req.t0_ns:
            self._diag(ERROR, "late", f"trigger {req.seq}: the solve finished {(now - req.t0_ns) * 1e-9:.3f} s after "
                                      f"the plan epoch; raise start_delay_s ({values['start_delay_s']:g} s); "
                                      "plan in force kept", req.seq, **stats)
            return
        plan = codec.make_plan(req.t0_ns, trig.uav_ids, result.control_points, result.T_s)
        self._pub_plan.publish(codec.plan_to_msg(plan))
        stats["handling_ms"] = f"{(time.monotonic() - req.received) * 1e3:.1f}"
        self._pub_markers.publish(codec.plan_markers(plan))
        with self._lock:
            for uid in plan.uav_ids:
                self._plans[uid] = (self._plans[uid] + [plan])[-PLAN_HISTORY:]
            self._plan_stamp_ns = plan.stamp_ns
        self._diag(OK, "plan_published", f"trigger {req.seq}: plan published, T = {result.T_s:.3f} s, epoch "
                                         f"{plan.epoch_s:.3f} s, solved in {result.solve_time_s * 1e3:.1f} ms",
                   req.seq, **stats)

    @staticmethod
    def _check_reachable(uid, k, goal, vehicle):
        field = f"points[0].velocities[{k}].linear"
        if not vehicle.v_min_mps <= goal.speed_mps <= vehicle.v_max_mps:
            raise InvalidInputError(field, f"{goal.speed_mps:.2f} m/s",
                                    f"goal speed of {uid} outside [{vehicle.v_min_mps:g}, {vehicle.v_max_mps:g}] m/s")
        g = goal.flight_path_angle_rad
        if not vehicle.gamma_min_rad <= g <= vehicle.gamma_max_rad:
            lo, hi = math.degrees(vehicle.gamma_min_rad), math.degrees(vehicle.gamma_max_rad)
            raise InvalidInputError(field, f"{math.degrees(g):.2f} deg",
                                    f"goal flight-path angle of {uid} outside [{lo:g}, {hi:g}] deg")


def main(args=None):
    return run_node(Planner, args)


if __name__ == "__main__":
    raise SystemExit(main())
