"""Every conversion between ROS messages and bcbs_ros values, in one module.

Layouts of the two fleet messages are written down in ``msg_schemas/`` (a JSON schema
and prose each); this module is their executable form and validates them on both sides:
:func:`encode_plan` refuses to build a plan :func:`decode_plan` would refuse, so a
sender finds its own mistakes.

- ``/fleet/plan`` (trajectory_msgs/MultiDOFJointTrajectory): ``header.stamp`` = plan
  epoch t0, ``frame_id`` ``map``, ``joint_names`` = UAV ids,
  ``points[j].transforms[k].translation`` = Bezier control point j of UAV k (identity
  rotation), ``points[j].time_from_start`` = j T / n; in wind, ``points[0].velocities[k].linear``
  = the plan's wind (ENU, m/s, the same for every k; empty: still air).
- ``/fleet/replan`` (same type): ``joint_names`` = ids to replan, one point,
  ``transforms[k].translation`` = new mission point, ``velocities[k].linear`` = velocity
  there (ENU, m/s, air-relative: the velocity over the air mass), ``time_from_start`` =
  time on target: the arrival time of every UAV after ``header.stamp`` (0: as early as
  possible).
- ``/fleet/wind`` (geometry_msgs/Vector3Stamped): the wind estimate, ENU m/s, in the world frame.
- ``/<id>/command/trajectory``, ``/<id>/command/feedforward``, ``/<id>/command/mode``,
  ``/<id>/odom`` and ``/diagnostics``: see the functions; ``/fleet/plan_markers``:
  :mod:`bcbs_ros.ros.markers`.

Times: ROS times as integer nanoseconds (``*_ns``) so that no epoch loses digits in
float; durations and times relative to an epoch in float seconds. Positions m,
velocities m/s, angles rad, ENU world frame (REP-103; ``map`` unless the nodes'
``world_frame`` parameter names another: every encoder and decoder of a world-frame
message takes it as the keyword ``frame``), body frames FLU.

Attitude convention used for setpoints and odometry: the rotation from the body frame
to ``map`` is ``R = Rz(heading) Ry(-flight_path_angle) Rx(roll)`` (yaw about z up,
a positive flight-path angle pitches the nose up, positive roll lowers the right wing),
so a body x axis along the velocity gives ``velocity = R (v, 0, 0)``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, Quaternion, Transform, Twist, Vector3, Vector3Stamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from ..core.bernstein import MAX_DEGREE
from ..core.errors import PlanFormatError
from ..core.plan import (MAX_ABS_POSITION_M, MAX_PLAN_DURATION_S, MIN_PLAN_DURATION_S, NS_PER_S as _NS_PER_S,
                         FleetPlan, check_finite_bounded, check_ids, make_plan)
from ..core.trigger import ReplanRequest
from ..core.wind import MAX_WIND_MPS, is_still

#: The default world frame every plan, trigger, setpoint and odometry pose is expressed
#: in (the ``frame`` keyword of the functions below, the nodes' ``world_frame``).
MAP_FRAME = "map"
#: |points[j].time_from_start - j T / n| allowed, s. Encoding rounds to 1 ns; a sender
#: that computes j T / n in float and rounds differently is still within 1 us.
TIME_TOLERANCE_S = 1e-6
#: Names of the three feedforward "joints" and their units (JointState.position).
FEEDFORWARD_NAMES = ("thrust", "angle_of_attack", "roll")
#: Follower command modes published on ``/<id>/command/mode``.
MODES = ("hold", "plan", "loiter")
#: Status name of the planner's diagnostics.
PLANNER_STATUS_NAME = "bcbs_planner"


# --------------------------------------------------------------------------- times

def time_to_ns(stamp) -> int:
    """ROS time as integer nanoseconds from builtin_interfaces/Time, rclpy Time or int."""
    if isinstance(stamp, (int, np.integer)) and not isinstance(stamp, bool):
        return int(stamp)
    if isinstance(stamp, Time):
        return int(stamp.sec) * _NS_PER_S + int(stamp.nanosec)
    nanoseconds = getattr(stamp, "nanoseconds", None)  # rclpy.time.Time
    if isinstance(nanoseconds, int):
        return nanoseconds
    raise PlanFormatError("stamp", stamp, "must be an int (ns), builtin_interfaces/Time or rclpy Time")


def ns_to_time(ns: int) -> Time:
    """builtin_interfaces/Time from integer nanoseconds (floor division keeps nanosec >= 0)."""
    sec, nanosec = divmod(int(ns), _NS_PER_S)
    return Time(sec=sec, nanosec=nanosec)


def seconds_to_duration(seconds: float) -> Duration:
    """builtin_interfaces/Duration from seconds (>= 0), rounded to 1 ns."""
    sec, nanosec = divmod(int(round(float(seconds) * _NS_PER_S)), _NS_PER_S)
    return Duration(sec=sec, nanosec=nanosec)


def duration_to_seconds(d: Duration) -> float:
    return int(d.sec) + int(d.nanosec) * 1e-9


# --------------------------------------------------------------------------- checks

def _check_frame(frame_id, frame: str, field: str = "header.frame_id") -> None:
    if frame_id != frame:
        raise PlanFormatError(field, frame_id, f"must be '{frame}'")


# --------------------------------------------------------------------------- plan

def plan_to_msg(plan: FleetPlan, *, frame: str = MAP_FRAME) -> MultiDOFJointTrajectory:
    """The ``/fleet/plan`` message of a validated plan (layout in msg_schemas/), in ``frame``."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = ns_to_time(plan.stamp_ns)
    msg.header.frame_id = frame
    msg.joint_names = list(plan.uav_ids)
    n = plan.degree
    for j in range(n + 1):
        point = MultiDOFJointTrajectoryPoint()
        point.transforms = [
            Transform(translation=Vector3(x=float(c[0]), y=float(c[1]), z=float(c[2])),
                      rotation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))
            for c in plan.control_points[:, j, :]
        ]
        point.time_from_start = seconds_to_duration(j * plan.duration_s / n)
        msg.points.append(point)
    if not is_still(plan.wind_mps):  # a still-air plan keeps the layout it always had
        msg.points[0].velocities = [Twist(linear=_vec(plan.wind_mps)) for _ in plan.uav_ids]
    return msg


def encode_plan(stamp, uav_ids, control_points, duration_s: float, *,
                frame: str = MAP_FRAME, wind_mps=None) -> MultiDOFJointTrajectory:
    """``/fleet/plan`` from the epoch, ids, per-UAV control points (n_k+1, 3) m in ``frame``,
    T (s) and the wind the plan was made for (3,) m/s (None: still air).

    Degrees are elevated to a common one (see :func:`make_plan`); raises
    :class:`PlanFormatError` for anything :func:`decode_plan` would refuse.
    """
    return plan_to_msg(make_plan(time_to_ns(stamp), uav_ids, control_points, duration_s, wind_mps=wind_mps),
                       frame=frame)


def decode_plan(msg: MultiDOFJointTrajectory, *, frame: str = MAP_FRAME) -> FleetPlan:
    """Validate a ``/fleet/plan`` message and return its :class:`FleetPlan`.

    Raises
    ------
    PlanFormatError naming the field: frame not ``frame``; ids empty, duplicate or not ROS
    names; fewer than 2 or more than 41 points; a point whose transform count differs
    from the id count; accelerations present, or velocities other than the wind slot
    (:func:`_plan_wind`); a rotation that is not the identity; non-finite or out-of-range
    coordinates; times not equal to j T / n within TIME_TOLERANCE_S; T out of
    [MIN_PLAN_DURATION_S, MAX_PLAN_DURATION_S].
    """
    _check_frame(msg.header.frame_id, frame)
    ids = check_ids(msg.joint_names)
    points = msg.points
    if not 2 <= len(points) <= MAX_DEGREE + 1:
        raise PlanFormatError("points", len(points), f"need n+1 points, n in [1, {MAX_DEGREE}]")
    n = len(points) - 1
    P = np.empty((len(ids), n + 1, 3))
    times = np.empty(n + 1)
    for j, point in enumerate(points):
        if len(point.transforms) != len(ids):
            raise PlanFormatError(f"points[{j}].transforms", len(point.transforms),
                                  f"need one per joint name ({len(ids)})")
        if (j > 0 and len(point.velocities)) or len(point.accelerations):
            raise PlanFormatError(f"points[{j}].velocities/accelerations",
                                  (len(point.velocities), len(point.accelerations)),
                                  "must be empty: a plan carries control points only")
        for k, tf in enumerate(point.transforms):
            r = tf.rotation
            if (r.x, r.y, r.z, r.w) != (0.0, 0.0, 0.0, 1.0):
                raise PlanFormatError(f"points[{j}].transforms[{k}].rotation", (r.x, r.y, r.z, r.w),
                                      "must be the identity (0, 0, 0, 1)")
            t = tf.translation
            P[k, j] = (t.x, t.y, t.z)
        times[j] = duration_to_seconds(point.time_from_start)
    check_finite_bounded(P, MAX_ABS_POSITION_M, "control_points", "m")
    T = times[-1]
    if not MIN_PLAN_DURATION_S <= T <= MAX_PLAN_DURATION_S:
        raise PlanFormatError(f"points[{n}].time_from_start", T,
                              f"T must be in [{MIN_PLAN_DURATION_S:g}, {MAX_PLAN_DURATION_S:g}] s")
    expected = np.arange(n + 1) * T / n
    off = np.abs(times - expected)
    if off.max() > TIME_TOLERANCE_S:
        j = int(np.argmax(off))
        raise PlanFormatError(f"points[{j}].time_from_start", float(times[j]),
                              f"must be j*T/n = {expected[j]:.9f} s (T = {T:.9f} s, n = {n})")
    return FleetPlan(time_to_ns(msg.header.stamp), ids, P, float(T), wind_mps=_plan_wind(points[0].velocities, ids))


def _plan_wind(velocities, ids) -> np.ndarray:
    """The wind slot of ``/fleet/plan``: ``points[0].velocities`` empty (still air) or one
    Twist per joint name, every ``linear`` the same finite wind (3,) m/s, ``angular`` zero."""
    if not len(velocities):
        return np.zeros(3)
    if len(velocities) != len(ids):
        raise PlanFormatError("points[0].velocities", len(velocities),
                              f"the wind slot is empty (still air) or has one entry per joint name ({len(ids)})")
    winds = np.array([(tw.linear.x, tw.linear.y, tw.linear.z) for tw in velocities])
    spins = np.array([(tw.angular.x, tw.angular.y, tw.angular.z) for tw in velocities])
    for k in range(len(ids)):
        # (A follower also refuses a wind at or above its own v_min: not a format matter.)
        if not np.all(np.isfinite(winds[k])) or np.abs(winds[k]).max() > MAX_WIND_MPS:
            raise PlanFormatError(f"points[0].velocities[{k}].linear", winds[k].tolist(),
                                  f"the wind must be finite, each |component| <= {MAX_WIND_MPS:g} m/s")
        if np.any(winds[k] != winds[0]):
            raise PlanFormatError(f"points[0].velocities[{k}].linear", winds[k].tolist(),
                                  f"one wind for the whole plan: must equal points[0].velocities[0].linear "
                                  f"{winds[0].tolist()}")
        if np.any(spins[k] != 0.0):
            raise PlanFormatError(f"points[0].velocities[{k}].angular", spins[k].tolist(), "must be zero")
    return winds[0].copy()


# --------------------------------------------------------------------------- trigger

def encode_trigger(uav_ids, goal_positions, goal_velocities, stamp=0, *,
                   frame: str = MAP_FRAME, arrival=None) -> MultiDOFJointTrajectory:
    """``/fleet/replan`` from ids, goal positions (N, 3) m and goal velocities (N, 3) m/s,
    both in ``frame``; ``arrival`` (ROS time as ``stamp``, after it): time on target,
    written as ``points[0].time_from_start = arrival - stamp`` (None: 0, no time)."""
    stamp_ns = time_to_ns(stamp)
    req = ReplanRequest(stamp_ns, tuple(uav_ids), goal_positions, goal_velocities,
                        None if arrival is None else time_to_ns(arrival))
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = ns_to_time(req.stamp_ns)
    msg.header.frame_id = frame
    msg.joint_names = list(req.uav_ids)
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform(translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                                  rotation=Quaternion(w=1.0)) for p in req.goal_positions]
    point.velocities = [Twist(linear=Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2])))
                        for v in req.goal_velocities]
    if req.arrival_ns is not None:
        sec, nanosec = divmod(req.arrival_ns - req.stamp_ns, _NS_PER_S)  # exact: no float
        point.time_from_start = Duration(sec=sec, nanosec=nanosec)
    msg.points = [point]
    return msg


def decode_trigger(msg: MultiDOFJointTrajectory, *, frame: str = MAP_FRAME) -> ReplanRequest:
    """Validate a ``/fleet/replan`` message in ``frame``; raises :class:`PlanFormatError`
    naming the field."""
    _check_frame(msg.header.frame_id, frame)
    ids = check_ids(msg.joint_names)
    if len(msg.points) != 1:
        raise PlanFormatError("points", len(msg.points), "a trigger has exactly one point")
    point = msg.points[0]
    if len(point.transforms) != len(ids):
        raise PlanFormatError("points[0].transforms", len(point.transforms),
                              f"need one per joint name ({len(ids)})")
    if len(point.velocities) != len(ids):
        raise PlanFormatError("points[0].velocities", len(point.velocities),
                              f"need one per joint name ({len(ids)})")
    pos = np.array([(t.translation.x, t.translation.y, t.translation.z) for t in point.transforms])
    vel = np.array([(v.linear.x, v.linear.y, v.linear.z) for v in point.velocities])
    stamp_ns = time_to_ns(msg.header.stamp)
    # Time on target: arrival = header.stamp + time_from_start; zero (the default) is none.
    ahead_ns = int(point.time_from_start.sec) * _NS_PER_S + int(point.time_from_start.nanosec)
    try:
        return ReplanRequest(stamp_ns, ids, pos, vel, None if ahead_ns == 0 else stamp_ns + ahead_ns)
    except PlanFormatError as exc:
        field = exc.field.replace("goal_positions", "points[0].transforms[k].translation") \
            .replace("goal_velocities", "points[0].velocities[k].linear")
        raise PlanFormatError(field, exc.value, exc.reason) from None


# --------------------------------------------------------------------------- wind

@dataclass(frozen=True)
class WindSample:
    """A wind estimate from ``/fleet/wind``: ``stamp_ns`` (ns) and ``wind_mps`` (3,), the
    velocity of the air mass over the ground, ENU m/s, in the world frame."""

    stamp_ns: int
    wind_mps: np.ndarray


def encode_wind(stamp, wind_mps, *, frame: str = MAP_FRAME) -> Vector3Stamped:
    """``/fleet/wind`` (geometry_msgs/Vector3Stamped) of a wind (3,) m/s in ``frame``."""
    w = np.asarray(wind_mps, dtype=float).reshape(3)
    msg = Vector3Stamped()
    msg.header.stamp = ns_to_time(time_to_ns(stamp))
    msg.header.frame_id = frame
    msg.vector = _vec(w)
    return msg


def decode_wind(msg: Vector3Stamped, *, frame: str = MAP_FRAME) -> WindSample:
    """Validate a ``/fleet/wind`` message: in ``frame``, finite. (Whether the vehicle can
    fly in it, |w| < v_min, is the receiver's check: :func:`bcbs_ros.core.wind.check_wind`.)
    Raises :class:`PlanFormatError` naming the field."""
    _check_frame(msg.header.frame_id, frame)
    v = msg.vector
    w = np.array([v.x, v.y, v.z], dtype=float)
    if not np.all(np.isfinite(w)):
        raise PlanFormatError("vector", w.tolist(), "the wind must be finite, m/s")
    return WindSample(time_to_ns(msg.header.stamp), w)


# --------------------------------------------------------------------------- attitude

def quaternion_from_euler(heading_rad, flight_path_angle_rad, roll_rad=0.0) -> np.ndarray:
    """Quaternion (x, y, z, w) of ``R = Rz(heading) Ry(-flight_path_angle) Rx(roll)``."""
    hz, hy, hx = 0.5 * heading_rad, -0.5 * flight_path_angle_rad, 0.5 * roll_rad
    cz, sz, cy, sy, cx, sx = math.cos(hz), math.sin(hz), math.cos(hy), math.sin(hy), math.cos(hx), math.sin(hx)
    return np.array([
        cz * cy * sx - sz * sy * cx,
        cz * sy * cx + sz * cy * sx,
        sz * cy * cx - cz * sy * sx,
        cz * cy * cx + sz * sy * sx,
    ])


def rotation_matrix(q) -> np.ndarray:
    """Rotation matrix (3, 3) of a quaternion (x, y, z, w) (normalised first)."""
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def _quat_msg(q) -> Quaternion:
    return Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3]))


def _vec(v) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


# --------------------------------------------------------------------------- setpoints

@dataclass(frozen=True)
class Setpoint:
    """One commanded state of a UAV (``/<id>/command/trajectory``).

    Attributes
    ----------
    stamp_ns : ROS time the setpoint is for, ns.
    position_m, velocity_mps, acceleration_mps2 : ndarray (3,), ENU world frame.
    heading_rad, flight_path_angle_rad : attitude of the velocity, rad.
    """

    stamp_ns: int
    position_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray
    heading_rad: float
    flight_path_angle_rad: float

    def extrapolate(self, now_ns: int):
        """(position, velocity) at ``now_ns`` by constant acceleration, each (3,)."""
        dt = (int(now_ns) - self.stamp_ns) * 1e-9
        p = self.position_m + self.velocity_mps * dt + 0.5 * self.acceleration_mps2 * dt * dt
        return p, self.velocity_mps + self.acceleration_mps2 * dt


def encode_setpoint(stamp, uav_id: str, position, velocity, acceleration, *,
                    frame: str = MAP_FRAME) -> MultiDOFJointTrajectory:
    """``/<id>/command/trajectory``: one point, pose (attitude from heading and flight-path
    angle of ``velocity``), velocity and acceleration, all in ``frame`` (m, m/s, m/s^2)."""
    p, v, a = (np.asarray(x, dtype=float).reshape(3) for x in (position, velocity, acceleration))
    heading = math.atan2(v[1], v[0])
    gamma = math.atan2(v[2], math.hypot(v[0], v[1]))
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = ns_to_time(time_to_ns(stamp))
    msg.header.frame_id = frame
    msg.joint_names = [uav_id]
    point = MultiDOFJointTrajectoryPoint()
    point.transforms = [Transform(translation=_vec(p), rotation=_quat_msg(quaternion_from_euler(heading, gamma)))]
    point.velocities = [Twist(linear=_vec(v))]
    point.accelerations = [Twist(linear=_vec(a))]
    msg.points = [point]
    return msg


def decode_setpoint(msg: MultiDOFJointTrajectory, *, frame: str = MAP_FRAME) -> Setpoint:
    """Inverse of :func:`encode_setpoint`; PlanFormatError on a malformed message or one
    not in ``frame``."""
    _check_frame(msg.header.frame_id, frame)
    if len(msg.points) != 1 or len(msg.points[0].transforms) != 1 \
            or len(msg.points[0].velocities) != 1 or len(msg.points[0].accelerations) != 1:
        raise PlanFormatError("points", len(msg.points), "a setpoint has one point with one of each")
    pt = msg.points[0]
    t, v, a = pt.transforms[0].translation, pt.velocities[0].linear, pt.accelerations[0].linear
    arr = np.array([[t.x, t.y, t.z], [v.x, v.y, v.z], [a.x, a.y, a.z]])
    if not np.all(np.isfinite(arr)):
        raise PlanFormatError("points[0]", arr.tolist(), "must be finite")
    return Setpoint(time_to_ns(msg.header.stamp), arr[0], arr[1], arr[2],
                    math.atan2(arr[1, 1], arr[1, 0]), math.atan2(arr[1, 2], math.hypot(arr[1, 0], arr[1, 1])))


@dataclass(frozen=True)
class Feedforward:
    """Open-loop controls of Eq. (1) (``/<id>/command/feedforward``).

    Attributes: stamp_ns (ns), thrust_n (N), alpha_rad (angle of attack, rad),
    phi_rad (roll, rad), with the sign of Eq. (1) and :mod:`bcbs_ros.core.dynamics`:
    positive turns toward increasing heading, i.e. a left bank in ENU. (The REP-103
    body roll in odometry is its negative.)
    """

    stamp_ns: int
    thrust_n: float
    alpha_rad: float
    phi_rad: float


def encode_feedforward(stamp, thrust_n: float, alpha_rad: float, phi_rad: float) -> JointState:
    """sensor_msgs/JointState, names ``thrust, angle_of_attack, roll``, positions N, rad, rad."""
    msg = JointState()
    msg.header.stamp = ns_to_time(time_to_ns(stamp))
    msg.name = list(FEEDFORWARD_NAMES)
    msg.position = [float(thrust_n), float(alpha_rad), float(phi_rad)]
    return msg


def decode_feedforward(msg: JointState) -> Feedforward:
    """Inverse of :func:`encode_feedforward`; the names may come in any order."""
    if sorted(msg.name) != sorted(FEEDFORWARD_NAMES) or len(msg.position) != len(msg.name):
        raise PlanFormatError("name/position", (list(msg.name), len(msg.position)),
                              f"need positions for exactly {FEEDFORWARD_NAMES}")
    values = dict(zip(msg.name, msg.position))
    if not all(math.isfinite(x) for x in values.values()):
        raise PlanFormatError("position", list(msg.position), "must be finite")
    return Feedforward(time_to_ns(msg.header.stamp), values["thrust"], values["angle_of_attack"],
                       values["roll"])


def encode_mode(mode: str) -> String:
    """``/<id>/command/mode``: one of :data:`MODES`."""
    if mode not in MODES:
        raise PlanFormatError("mode", mode, f"must be one of {MODES}")
    return String(data=mode)


# --------------------------------------------------------------------------- odometry

@dataclass(frozen=True)
class OdometrySample:
    """A UAV's state from ``/<id>/odom``.

    Attributes: stamp_ns (ns); position_m (3,) and velocity_mps (3,) in the world frame
    (velocity = R twist.linear, REP-105).
    """

    stamp_ns: int
    position_m: np.ndarray
    velocity_mps: np.ndarray


def encode_odometry(stamp, uav_id: str, state, roll_rad: float = 0.0, rates=(0.0, 0.0, 0.0), *,
                    frame: str = MAP_FRAME, wind_mps=None) -> Odometry:
    """nav_msgs/Odometry of a point-mass state, REP-105.

    Parameters
    ----------
    state : array_like (6,): x, y, z (m, ``frame``), v (m/s), gamma (rad), psi (rad); the
        velocity (v, gamma, psi) is air-relative.
    wind_mps : the wind (3,) m/s the UAV flies in (None: still air); the twist is the
        ground velocity, ``twist.linear = (v, 0, 0) + R^T w``.
    roll_rad : bank angle of the body frame about its x axis, rad, REP-103 sign
        (positive lowers the right wing): minus the phi of Eq. (1).
    rates : (roll rate, flight-path angle rate, heading rate), rad/s.

    ``pose`` is in ``frame`` (default ``map``); ``child_frame_id`` is ``<uav_id>/base_link``, whose x axis
    is the velocity (the point mass has no sideslip and no attitude state beyond the
    air-relative velocity frame and its bank), so in still air ``twist.linear = (v, 0, 0)``
    (in wind the ground velocity adds ``R^T w``: the nose points into the air flow, the
    track is the ground velocity), and ``twist.angular`` is the body rate of
    ``R = Rz(psi) Ry(-gamma) Rx(roll)``.
    """
    x, y, z, v, gamma, psi = (float(s) for s in state)
    phidot, gammadot, psidot = (float(r) for r in rates)
    msg = Odometry()
    msg.header.stamp = ns_to_time(time_to_ns(stamp))
    msg.header.frame_id = frame
    msg.child_frame_id = f"{uav_id}/base_link"
    msg.pose.pose.position = Point(x=x, y=y, z=z)
    q = quaternion_from_euler(psi, gamma, roll_rad)
    msg.pose.pose.orientation = _quat_msg(q)
    twist = np.array([v, 0.0, 0.0])
    if wind_mps is not None:
        twist = twist + rotation_matrix(q).T @ np.asarray(wind_mps, dtype=float).reshape(3)
    msg.twist.twist.linear = _vec(twist)
    # Body rates of a Z-Y-X rotation with pitch theta = -gamma.
    theta, thetadot, phi = -gamma, -gammadot, roll_rad
    msg.twist.twist.angular = Vector3(
        x=phidot - psidot * math.sin(theta),
        y=thetadot * math.cos(phi) + psidot * math.sin(phi) * math.cos(theta),
        z=-thetadot * math.sin(phi) + psidot * math.cos(phi) * math.cos(theta))
    return msg


def decode_odometry(msg: Odometry, *, frame: str = MAP_FRAME) -> OdometrySample:
    """Position and world-frame velocity from any REP-105 odometry whose pose is in
    ``frame``; PlanFormatError for another frame."""
    _check_frame(msg.header.frame_id, frame)
    p, q, tl = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear
    # Plain floats, not arrays: a planner reads thousands of these a second (one per UAV
    # at the odometry rate), and array set-up would cost more than the arithmetic.
    vals = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, tl.x, tl.y, tl.z)
    norm = math.sqrt(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w)
    if not all(map(math.isfinite, vals)) or norm == 0.0:
        raise PlanFormatError("pose/twist", list(vals), "must be finite with a non-zero quaternion")
    x, y, z, w = q.x / norm, q.y / norm, q.z / norm, q.w / norm
    u, v, t = tl.x, tl.y, tl.z
    # R(q) of rotation_matrix times the body-frame linear velocity.
    velocity = ((1 - 2 * (y * y + z * z)) * u + 2 * (x * y - z * w) * v + 2 * (x * z + y * w) * t,
                2 * (x * y + z * w) * u + (1 - 2 * (x * x + z * z)) * v + 2 * (y * z - x * w) * t,
                2 * (x * z - y * w) * u + 2 * (y * z + x * w) * v + (1 - 2 * (x * x + y * y)) * t)
    return OdometrySample(time_to_ns(msg.header.stamp), np.array(vals[:3]), np.array(velocity))


# --------------------------------------------------------------------------- diagnostics

def diagnostic_array(stamp, level: int, message: str, values: dict,
                     name: str = PLANNER_STATUS_NAME, hardware_id: str = "") -> DiagnosticArray:
    """A one-status DiagnosticArray; ``values`` become key-values (str() of each value).

    ``level`` is DiagnosticStatus.OK / WARN / ERROR / STALE (bytes in the message).
    """
    status = DiagnosticStatus(level=bytes([int(level)]), name=name, message=message,
                              hardware_id=hardware_id)
    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = ns_to_time(time_to_ns(stamp))
    arr.status = [status]
    return arr


def status_level(status: DiagnosticStatus) -> int:
    """Level of a DiagnosticStatus as an int (the field is a one-byte ``bytes``)."""
    lv = status.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)


#: Status names of the followers: FOLLOWER_STATUS_PREFIX + uav id.
FOLLOWER_STATUS_PREFIX = "bcbs_follower/"


def follower_statuses(msg: DiagnosticArray):
    """The follower statuses of a /diagnostics message: a list of
    ``(uav_id, level, message, key-values dict)``; other statuses are skipped."""
    out = []
    for st in msg.status:
        if st.name.startswith(FOLLOWER_STATUS_PREFIX) and len(st.name) > len(FOLLOWER_STATUS_PREFIX):
            out.append((st.name[len(FOLLOWER_STATUS_PREFIX):], status_level(st), st.message,
                        {kv.key: kv.value for kv in st.values}))
    return out
