"""``follower``: one per UAV; turns the fleet plan into setpoints and feedforward.

Names: its topics are relative (``odom``, ``command/...``), resolved in its namespace:
``--ros-args -r __ns:=/uav2`` gives ``/uav2/...`` and uav_id ``uav2``; without a namespace
it runs in ``/<uav_id>`` (:mod:`bcbs_ros.ros.names`). ``/fleet/plan`` and ``/diagnostics``
are absolute. Frames: plans and odometry must be in ``world_frame`` (default ``map``;
others are refused, naming it), and setpoints are stamped with it.

Subscribes ``/fleet/plan`` and ``/<uav_id>/odom``. At ``rate_hz`` (ROS time) it
publishes

- ``/<uav_id>/command/trajectory`` (trajectory_msgs/MultiDOFJointTrajectory, one point:
  position, attitude from heading and flight-path angle, velocity and acceleration, in
  ``world_frame``; ``header.stamp`` = the time the setpoint is for),
- ``/<uav_id>/command/feedforward`` (sensor_msgs/JointState, names ``thrust``,
  ``angle_of_attack``, ``roll``; positions in N, rad, rad; roll with the sign of Eq. (1)),
  the exact inversion of Eq. (1) (:func:`bcbs_ros.core.dynamics.invert`) at the setpoint,
  air-relative: with the wind the plan carries (setpoints stay ground-relative; in hold,
  before any plan, with the parameter ``wind_mps``, still air by default),
- ``/<uav_id>/command/mode`` (std_msgs/String, on change): ``hold``, ``plan`` or ``loiter``,
- ``/diagnostics`` (status ``bcbs_follower/<uav_id>``) on every plan accepted or refused and
  once a wall second (event ``heartbeat``): key-values ``event``, ``mode``, ``plan_stamp``
  (epoch of the plan flown, s; for ``plan_accepted`` / ``plan_refused`` the plan in
  question), ``time_into_plan_s`` (now - that epoch, s of ROS time), ``T_s`` (its flight
  time), ``pending_plan_stamp`` (an accepted plan waiting for its epoch, s, or empty).
  The heartbeat is WARN while it has no plan (holding straight flight, or waiting for
  its first odometry) and while it loiters past t0 + T, OK while it flies a plan; a
  refused plan is ERROR.

What it commands:

- **hold** (before any plan): straight flight at the velocity of the first odometry it
  received, from where the UAV was then; nothing is published before that odometry.
- **plan**: its own row of the plan in force, evaluated from the Bernstein polynomials
  at tau = (t - t0) / T. A new plan takes over at its epoch t0, not before; the plan in
  force is flown until then.
- **loiter** (after t0 + T): the level coordinated circle through the final point at the
  final speed (:func:`bcbs_ros.core.loiter.loiter_circle`, clockwise, radius from 80 %
  of the bank limit), as PX4 Hold and ArduPlane LOITER do; in wind a ground-fixed circle
  (:meth:`bcbs_ros.core.plan.UavFlight.state_at`); the setpoints and the feedforward are
  those of the circle.

A plan is refused, with a logged reason, and the current plan kept, when: it fails
:func:`bcbs_ros.ros.codec.decode_plan` (malformed, wrong frame, bad times or sizes); it
is older than the newest plan this follower holds; its wind is at or above this vehicle's
v_min; its own row leaves this vehicle's airspeed (in the plan's wind) or acceleration
envelope by more than ``ENVELOPE_TOLERANCE`` (a plan for another
airframe, or a corrupt one that still decodes); or it arrives after its epoch and
taking it over now would move the commanded position by more than
``late_plan_max_jump_m``. A follower that flies no plan yet (it started late, or
restarted) takes over the plan in force at once, whatever its epoch: the fleet's
separation assumes every UAV flies it. A plan that does not name this UAV is not for it
(ignored): a partial plan of a named replan (the planner's ``replan_scope`` ``named``)
names only the replanned UAVs, and this follower then keeps flying the plan it holds,
its curve and then its loiter, which the partial plan was certified against. A plan with the stamp of the one held and the same T, wind and own row is
a re-publication (a restarted planner sends the plans in force again for late joiners,
each restricted to the UAVs it is in force for): it is logged at info level and ignored.
The same stamp with another T, wind or own row is refused. A late follower receives the
planner's writer history oldest first (``qos.PLAN_IN_FORCE``): a newer plan naming it
whose epoch is before the time this follower took its first plan was in force when it
joined, and replaces the plan held at once (no jump check): this UAV flies the newest
plan naming it.
"""
from __future__ import annotations

import collections

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.logging import LoggingSeverity
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ..core.dynamics import invert
from ..core.errors import BcbsError, InvalidInputError
from ..core.plan import FleetPlan, PlanState
from ..core.wind import air_velocity, check_wind
from ..fleet.acceptance import stamp_text
from . import codec, fast_log, qos, run_node
from .names import DEFAULT_UAV_ID, VehicleNode
from .params import (Param, ParameterBlock, check_uav_id, check_world_frame, rate_param, uav_id_param,
                     validate_vehicle, vehicle_from_values, vehicle_params, wind_param, world_frame_param)


def follower_params(uav_id: str = DEFAULT_UAV_ID):
    """The follower's parameters; ``uav_id`` the default of ``uav_id`` (its namespace's)."""
    return [
        uav_id_param(uav_id),
        world_frame_param(),
        rate_param(50.0, "Setpoint and feedforward rate"),
        wind_param("The wind estimate of the feedforward in hold, before the first plan (a plan's own wind "
                   "replaces it)"),
        Param("late_plan_max_jump_m", 1.0,
              "A plan that arrives after its epoch is taken over only if the commanded position "
              "moves by at most this much, m.", 0.0, 1.0e4),
        *vehicle_params(),
    ]


def _validate(values):
    check_uav_id(values["uav_id"])
    check_world_frame(values["world_frame"])
    validate_vehicle(values)
    check_wind(values["wind_mps"], vehicle_from_values(values))


#: A plan row is refused when, at any of ENVELOPE_SAMPLES evenly spaced times, its speed
#: leaves [v_min, v_max] or its |acceleration| exceeds a_max by more than this fraction.
#: The planner verifies far tighter (2 001 samples, relative 1e-6); this slack only keeps
#: rounding from refusing a verified plan, while a corrupt or foreign plan is caught.
ENVELOPE_TOLERANCE = 0.02
ENVELOPE_SAMPLES = 201
#: Refused plans remembered, newest last, so that their copies are not judged again (a
#: follower refuses a plan or two per replan; older ones have long stopped being repeated).
REFUSED_PLANS_KEPT = 64


def _check_flyable(trajectory, uav_id: str, vehicle, wind_mps) -> None:
    """Raise InvalidInputError if ``trajectory`` leaves this vehicle's airspeed (in the
    wind (3,) m/s) or acceleration envelope (m/s, m/s^2) by more than ENVELOPE_TOLERANCE."""
    t = np.linspace(0.0, trajectory.duration_s, ENVELOPE_SAMPLES)
    _, v, a = trajectory.sample(t)
    speed, accel = np.linalg.norm(air_velocity(v, wind_mps), axis=1), np.linalg.norm(a, axis=1)
    tol = ENVELOPE_TOLERANCE
    checks = (("speed", speed.min(), speed.min() < vehicle.v_min_mps * (1.0 - tol),
               f">= v_min {vehicle.v_min_mps:g} m/s"),
              ("speed", speed.max(), speed.max() > vehicle.v_max_mps * (1.0 + tol),
               f"<= v_max {vehicle.v_max_mps:g} m/s"),
              ("acceleration", accel.max(), accel.max() > vehicle.a_max_mps2 * (1.0 + tol),
               f"<= a_max {vehicle.a_max_mps2:g} m/s^2"))
    for name, value, bad, limit in checks:
        if bad:
            raise InvalidInputError(f"plan row {uav_id} {name}", round(float(value), 3),
                                    f"this vehicle cannot fly it (needs {limit}, {tol:.0%} slack)")


class _Active:
    """A plan this follower flies, checked flyable: its flight (curve, then loiter circle),
    built once when the plan is accepted."""

    def __init__(self, plan: FleetPlan, uav_id: str, vehicle):
        self.plan = plan
        self.wind_mps = check_wind(plan.wind_mps, vehicle, field="plan wind (points[0].velocities)")
        self.flight = plan.flight_of(uav_id, vehicle)
        _check_flyable(self.flight.trajectory, uav_id, vehicle, self.wind_mps)
        self.loiter = self.flight.loiter  # built now: a plan it could not hold after T is refused now

    def command(self, now_ns: int) -> PlanState:
        """The setpoint at ``now_ns``: mode, position, velocity, acceleration (3,)."""
        return self.flight.state_at(now_ns)


class Follower(VehicleNode):
    def __init__(self):
        super().__init__("follower", follower_params)
        self.params = ParameterBlock(self, follower_params(self.uav_id), validate=_validate)
        self.frame = self.params["world_frame"]
        self.log = self.get_logger()
        self._hold = None  # (stamp_ns, position, velocity) latched from the first odometry
        self._current: _Active | None = None
        self._pending: _Active | None = None  # accepted, epoch in the future
        self._mode = None
        self._joined_ns = None  # ROS time this follower took its first plan, ns
        # The plans refused (newest last, bounded): a refusal is final, so a copy (a repeat,
        # or the writer history delivered at once after a link cut) is not judged again,
        # not even after this follower's limits changed.
        self._refused = collections.deque(maxlen=REFUSED_PLANS_KEPT)
        self._pub_traj = self.create_publisher(MultiDOFJointTrajectory, "command/trajectory", qos.COMMAND)
        self._pub_ff = self.create_publisher(JointState, "command/feedforward", qos.COMMAND)
        self._pub_mode = self.create_publisher(String, "command/mode", qos.MODE)
        self._pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        self._status_name = codec.FOLLOWER_STATUS_PREFIX + self.uav_id
        self.create_timer(1.0, self._heartbeat, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.create_subscription(MultiDOFJointTrajectory, "/fleet/plan", self._on_plan, qos.PLAN_IN_FORCE)
        self.create_subscription(Odometry, "odom", self._on_odom, qos.ODOMETRY)
        self.create_timer(1.0 / self.params["rate_hz"], self._tick)
        self.log.info(f"follower {self.uav_id}: {self.params['rate_hz']:g} Hz, holding until a plan arrives")

    # ------------------------------------------------------------------ diagnostics

    def _diag(self, level, event, message, plan=None):
        """Publish one status; ``plan`` (a FleetPlan) is the one the key-values describe,
        by default the plan flown."""
        now = self.get_clock().now().nanoseconds
        if plan is None and self._current is not None:
            plan = self._current.plan
        pending = self._pending.plan if self._pending is not None else None
        values = {"event": event, "mode": self._mode or "",
                  "plan_stamp": stamp_text(None if plan is None else plan.stamp_ns),
                  "time_into_plan_s": "" if plan is None else f"{plan.time_into_plan_s(now):.3f}",
                  "T_s": "" if plan is None else f"{plan.duration_s:.3f}",
                  "pending_plan_stamp": stamp_text(None if pending is None else pending.stamp_ns)}
        self._pub_diag.publish(codec.diagnostic_array(now, level, message, values, name=self._status_name))

    def _refuse(self, reason, plan=None):
        if plan is not None:
            self._refused.append(plan)
        text = f"plan refused: {reason}; keeping the current plan"
        fast_log(self.log, LoggingSeverity.ERROR, text)
        self._diag(DiagnosticStatus.ERROR[0], "plan_refused", text, plan)

    def _heartbeat(self):
        WARN, OK = DiagnosticStatus.WARN[0], DiagnosticStatus.OK[0]
        waiting = "" if self._pending is None else \
            f"; plan with epoch {self._pending.plan.epoch_s:.3f} s accepted, takes over then"
        if self._current is None and self._hold is None:
            self._diag(WARN, "heartbeat", f"no plan and no odometry yet: publishing no setpoints{waiting}")
        elif self._current is None:
            self._diag(WARN, "heartbeat", f"no plan: holding straight flight{waiting}")
        elif self._mode == "loiter":
            over = self._current.plan.time_into_plan_s(self.get_clock().now().nanoseconds) \
                - self._current.plan.duration_s
            self._diag(WARN, "heartbeat", f"past the plan's T by {over:.1f} s: loitering on the hold circle"
                                          f"{waiting}")
        else:
            self._diag(OK, "heartbeat", f"flying the plan{waiting}")

    # ------------------------------------------------------------------ inputs

    def _on_odom(self, msg):
        if self._hold is not None:
            return
        try:
            odom = codec.decode_odometry(msg, frame=self.frame)
        except BcbsError as exc:
            self.log.warn(f"ignored odometry: {exc}")
            return
        self._hold = (odom.stamp_ns, odom.position_m, odom.velocity_mps)

    def _on_plan(self, msg):
        try:
            plan = codec.decode_plan(msg, frame=self.frame)
        except BcbsError as exc:
            self._refuse(str(exc))
            return
        except Exception as exc:  # a hostile message must not take the follower down
            self._refuse(f"unreadable ({exc!r})")
            return
        if self.uav_id not in plan.uav_ids:
            return
        if any(plan.same_as(refused) for refused in self._refused):
            fast_log(self.log, LoggingSeverity.INFO,
                     f"plan with epoch {plan.epoch_s:.3f} s received again: refused before, ignored")
            return
        newest = self._pending or self._current
        if newest is not None:
            if plan.stamp_ns == newest.plan.stamp_ns:
                if self._same_flight(plan, newest.plan):
                    fast_log(self.log, LoggingSeverity.INFO,
                             f"plan with epoch {plan.epoch_s:.3f} s received again: already held, ignored")
                    return
                self._refuse(f"epoch {plan.epoch_s:.3f} s is that of the plan held but the content differs",
                             plan)
                return
            if plan.stamp_ns < newest.plan.stamp_ns:
                self._refuse(f"epoch {plan.epoch_s:.3f} s is older than the plan held "
                             f"({newest.plan.epoch_s:.3f} s)", plan)
                return
        try:
            active = _Active(plan, self.uav_id, self.params.vehicle())
        except BcbsError as exc:
            self._refuse(str(exc), plan)
            return
        now = self.get_clock().now().nanoseconds
        if self._joined_ns is None:
            self._joined_ns = now
        if plan.stamp_ns <= now and self._current is not None and plan.stamp_ns > self._joined_ns:
            late = plan.time_into_plan_s(now)
            _, p_old, _, _ = self._command_of_current(now)
            _, p_new, _, _ = active.command(now)
            jump = float(np.linalg.norm(p_new - p_old))
            if jump > self.params["late_plan_max_jump_m"]:
                self._refuse(f"it arrived {late:.3f} s after its epoch and taking it over now would move "
                             f"the setpoint by {jump:.2f} m (> late_plan_max_jump_m = "
                             f"{self.params['late_plan_max_jump_m']:g})", plan)
                return
            fast_log(self.log, LoggingSeverity.WARN,
                     f"plan arrived {late:.3f} s after its epoch; taken over (jump {jump:.3f} m)")
        self._pending = active
        text = (f"plan accepted: epoch {plan.epoch_s:.3f} s, T = {plan.duration_s:.3f} s, "
                f"degree {plan.degree}, {len(plan.uav_ids)} UAVs")
        fast_log(self.log, LoggingSeverity.INFO, text)
        self._diag(DiagnosticStatus.OK[0], "plan_accepted", text, plan)

    def _same_flight(self, plan: FleetPlan, held: FleetPlan) -> bool:
        """Whether ``plan`` gives this UAV the flight ``held`` gives it: same epoch, T, wind
        and own row (other rows may differ: a re-publication restricted to some UAVs)."""
        return (plan.stamp_ns == held.stamp_ns and plan.duration_s == held.duration_s
                and np.array_equal(plan.wind_mps, held.wind_mps)
                and np.array_equal(plan.control_points_of(self.uav_id), held.control_points_of(self.uav_id)))

    # ------------------------------------------------------------------ output

    def _command_of_current(self, now_ns):
        if self._current is not None:
            return self._current.command(now_ns)
        t0, p, v = self._hold
        dt = (now_ns - t0) * 1e-9
        return PlanState("hold", p + v * dt, v.copy(), np.zeros(3))

    def _tick(self):
        now = self.get_clock().now().nanoseconds
        if self._pending is not None and self._pending.plan.stamp_ns <= now:
            self._current, self._pending = self._pending, None
        if self._current is None and self._hold is None:
            self.log.info(f"{self.uav_id}: waiting for odometry", throttle_duration_sec=5.0)
            return
        mode, p, v, a = self._command_of_current(now)
        wind = self.params["wind_mps"] if self._current is None else self._current.wind_mps
        fs = invert(v, a, self.params.vehicle(), wind_mps=wind)
        self._pub_traj.publish(codec.encode_setpoint(now, self.uav_id, p, v, a, frame=self.frame))
        self._pub_ff.publish(codec.encode_feedforward(now, fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]))
        if mode != self._mode:
            self._mode = mode
            self._pub_mode.publish(codec.encode_mode(mode))
            self.log.info(f"{self.uav_id}: mode {mode}")


def main(args=None):
    return run_node(Follower, args)


if __name__ == "__main__":
    raise SystemExit(main())
