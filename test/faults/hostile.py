"""Hypothesis strategies for hostile ``/fleet/plan`` and ``/fleet/replan`` messages, and
independent checks of what a decoded message must satisfy.

A hostile message is built as a real ``trajectory_msgs/MultiDOFJointTrajectory``: a
well-formed message (random size, degree, ids, values) with 0 to 3 mutations from a menu
of what a broken or malicious sender can put on the wire (NaN, inf, huge values, empty,
duplicate or non-ROS ids, mismatched lengths, negative, non-monotonic or non-normalised
times, negative stamps, wrong frames, degrees out of range, non-identity rotations,
extra velocities). Every value respects the ROS field types (int32 sec, uint32 nanosec,
float64), because the wire cannot carry anything else.

The checks (:func:`check_plan`, :func:`check_trigger`) restate the layout of
``msg_schemas/`` from the message itself, without the codec's helpers, so that a codec
that accepted a bad message would be caught.
"""
from __future__ import annotations

import math
import re

import numpy as np
from builtin_interfaces.msg import Duration, Time
from geometry_msgs.msg import Quaternion, Transform, Twist, Vector3
from hypothesis import strategies as st
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from bcbs_ros.core.bernstein import MAX_DEGREE
from bcbs_ros.core.plan import MAX_ABS_POSITION_M, MAX_PLAN_DURATION_S, MAX_UAVS, MIN_PLAN_DURATION_S, FleetPlan
from bcbs_ros.core.trigger import MAX_ABS_VELOCITY_MPS, ReplanRequest
from bcbs_ros.ros import codec

INT32 = (-2**31, 2**31 - 1)
UINT32_MAX = 2**32 - 1
#: Field names a refusal may start with: every one is a part of the message.
PLAN_FIELD_ROOTS = ("header.frame_id", "header.stamp", "joint_names", "points", "control_points", "T ")
TRIGGER_FIELD_ROOTS = ("header.frame_id", "header.stamp", "joint_names", "points")
_ID = re.compile(r"^[A-Za-z][A-Za-z0-9_]{0,62}$")

#: Floats a hostile sender likes: non-finite, the largest doubles, the codec's bounds
#: and the doubles either side of them, subnormals, negative zero.
SPECIAL_FLOATS = (math.nan, math.inf, -math.inf, 1.7976931348623157e308, -1.7976931348623157e308,
                  MAX_ABS_POSITION_M, -MAX_ABS_POSITION_M,
                  math.nextafter(MAX_ABS_POSITION_M, math.inf), 1e300, 5e-324, -0.0, 0.0,
                  MAX_ABS_VELOCITY_MPS, math.nextafter(MAX_ABS_VELOCITY_MPS, math.inf))
hostile_float = st.one_of(st.sampled_from(SPECIAL_FLOATS),
                          st.floats(allow_nan=True, allow_infinity=True),
                          st.floats(-1e4, 1e4))
hostile_id = st.one_of(
    st.sampled_from(["", "uav1", "uav2", "1uav", "uav 1", "uav-1", "/uav1", "_uav", "UAV1", "a" * 63, "a" * 64,
                     "uav1\x00", "üav", "uav1/odom", "map"]),
    st.text(max_size=12))
int32 = st.integers(*INT32)
uint32 = st.integers(0, UINT32_MAX)


# ----------------------------------------------------------------------------- build

def _transform(p, q=(0.0, 0.0, 0.0, 1.0)) -> Transform:
    return Transform(translation=Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                     rotation=Quaternion(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def _duration_of(seconds: float) -> Duration:
    sec, nanosec = divmod(int(round(seconds * 1e9)), 1_000_000_000)
    return Duration(sec=sec, nanosec=nanosec)


def build_plan(stamp_ns: int, ids, control_points, duration_s: float) -> MultiDOFJointTrajectory:
    """A plan message written field by field (no codec validation), points (N, n+1, 3)."""
    msg = MultiDOFJointTrajectory()
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    msg.header.frame_id = "map"
    msg.joint_names = list(ids)
    P = np.asarray(control_points, dtype=float)
    n = P.shape[1] - 1
    for j in range(n + 1):
        pt = MultiDOFJointTrajectoryPoint()
        pt.transforms = [_transform(P[k, j]) for k in range(P.shape[0])]
        pt.time_from_start = _duration_of(j * duration_s / n)
        msg.points.append(pt)
    return msg


def build_trigger(ids, positions, velocities) -> MultiDOFJointTrajectory:
    """A trigger message written field by field (no codec validation), (N, 3) each."""
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = "map"
    msg.joint_names = list(ids)
    pt = MultiDOFJointTrajectoryPoint()
    pt.transforms = [_transform(p) for p in positions]
    pt.velocities = [Twist(linear=Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))) for v in velocities]
    msg.points = [pt]
    return msg


# ------------------------------------------------------------------------- mutations

def _set_vector(draw, vec):
    axis = draw(st.sampled_from("xyz"))
    setattr(vec, axis, draw(hostile_float))


def _some_point(draw, msg):
    return msg.points[draw(st.integers(0, len(msg.points) - 1))] if msg.points else None


def m_frame(draw, msg):
    msg.header.frame_id = draw(st.sampled_from(["", "Map", "odom", "world", "map ", "/map", "base_link"])
                               | st.text(max_size=8))


def m_stamp(draw, msg):
    msg.header.stamp = Time(sec=draw(int32), nanosec=draw(uint32))


def m_ids_replace(draw, msg):
    if msg.joint_names:
        k = draw(st.integers(0, len(msg.joint_names) - 1))
        msg.joint_names[k] = draw(hostile_id)


def m_ids_duplicate(draw, msg):
    if msg.joint_names:
        msg.joint_names.append(draw(st.sampled_from(list(msg.joint_names))))


def m_ids_empty(draw, msg):
    msg.joint_names = []


def m_ids_many(draw, msg):
    msg.joint_names = [f"u{k}" for k in range(draw(st.sampled_from([MAX_UAVS, MAX_UAVS + 1, 1000])))]


def m_ids_drop(draw, msg):
    if msg.joint_names:
        msg.joint_names.pop()


def m_value(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None and pt.transforms:
        _set_vector(draw, pt.transforms[draw(st.integers(0, len(pt.transforms) - 1))].translation)


def m_values_all(draw, msg):
    x = draw(hostile_float)
    for pt in msg.points:
        for tf in pt.transforms:
            tf.translation.x = x


def m_rotation(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None and pt.transforms:
        q = draw(st.tuples(hostile_float, hostile_float, hostile_float, hostile_float)
                 | st.sampled_from([(0.0, 0.0, 0.0, -1.0), (0.0, 0.0, 0.0, 0.0), (-0.0, 0.0, 0.0, 1.0)]))
        r = pt.transforms[0].rotation
        r.x, r.y, r.z, r.w = q


def m_transform_drop(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None and pt.transforms:
        pt.transforms.pop()


def m_transform_add(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None:
        pt.transforms.append(_transform((1.0, 2.0, 3.0)))


def m_velocity_add(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None:
        pt.velocities.append(Twist(linear=Vector3(x=draw(hostile_float))))


def m_velocity_drop(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None and pt.velocities:
        pt.velocities.pop()


def m_velocity_value(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None and pt.velocities:
        _set_vector(draw, pt.velocities[draw(st.integers(0, len(pt.velocities) - 1))].linear)


def m_velocity_zero(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None and pt.velocities:
        pt.velocities[draw(st.integers(0, len(pt.velocities) - 1))].linear = Vector3()


def m_acceleration_add(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None:
        pt.accelerations.append(Twist())


def m_points_truncate(draw, msg):
    del msg.points[draw(st.integers(0, max(len(msg.points) - 1, 0))):]


def m_points_extend(draw, msg):
    """More points than degree MAX_DEGREE allows (or just one more), times kept j T / n."""
    if not msg.points:
        return
    extra = draw(st.sampled_from([1, MAX_DEGREE + 2 - len(msg.points), 60]))
    template = msg.points[-1]
    for _ in range(max(extra, 1)):
        pt = MultiDOFJointTrajectoryPoint()
        pt.transforms = [_transform((t.translation.x, t.translation.y, t.translation.z)) for t in template.transforms]
        pt.velocities = list(template.velocities)
        msg.points.append(pt)
    T = codec.duration_to_seconds(template.time_from_start) or 1.0
    n = len(msg.points) - 1
    for j, pt in enumerate(msg.points):
        pt.time_from_start = _duration_of(j * T / n)


def m_time(draw, msg):
    pt = _some_point(draw, msg)
    if pt is not None:
        pt.time_from_start = Duration(sec=draw(int32 | st.sampled_from([0, -1, 3600, 3601])),
                                      nanosec=draw(uint32 | st.sampled_from([0, 999_999_999, 1_000_000_000])))


def m_time_swap(draw, msg):
    if len(msg.points) >= 2:
        i, j = draw(st.lists(st.integers(0, len(msg.points) - 1), min_size=2, max_size=2, unique=True))
        msg.points[i].time_from_start, msg.points[j].time_from_start = \
            msg.points[j].time_from_start, msg.points[i].time_from_start


def m_time_unnormalised(draw, msg):
    """The same instant written with nanosec >= 1e9 (legal on the wire)."""
    pt = _some_point(draw, msg)
    if pt is not None and pt.time_from_start.sec >= 1:
        pt.time_from_start = Duration(sec=pt.time_from_start.sec - 1,
                                      nanosec=pt.time_from_start.nanosec + 1_000_000_000)


def m_time_scale(draw, msg):
    """Every time scaled: T far outside its bounds, or all zero."""
    f = draw(st.sampled_from([0.0, 1e-9, 1e4, 1e7]))
    for pt in msg.points:
        s = codec.duration_to_seconds(pt.time_from_start) * f
        pt.time_from_start = _duration_of(min(s, INT32[1]))


def m_points_swap(draw, msg):
    """Two control points exchanged: the curve changes, the message stays well-formed."""
    if len(msg.points) >= 2:
        i, j = draw(st.lists(st.integers(0, len(msg.points) - 1), min_size=2, max_size=2, unique=True))
        msg.points[i].transforms, msg.points[j].transforms = msg.points[j].transforms, msg.points[i].transforms


PLAN_MUTATIONS = (m_frame, m_stamp, m_ids_replace, m_ids_duplicate, m_ids_empty, m_ids_many, m_ids_drop,
                  m_value, m_values_all, m_rotation, m_transform_drop, m_transform_add, m_velocity_add,
                  m_acceleration_add, m_points_truncate, m_points_extend, m_time, m_time_swap,
                  m_time_unnormalised, m_time_scale, m_points_swap)
TRIGGER_MUTATIONS = (m_frame, m_stamp, m_ids_replace, m_ids_duplicate, m_ids_empty, m_ids_many, m_ids_drop,
                     m_value, m_values_all, m_rotation, m_transform_drop, m_transform_add, m_velocity_add,
                     m_velocity_drop, m_velocity_value, m_velocity_zero, m_acceleration_add, m_points_truncate,
                     m_points_extend)


# ------------------------------------------------------------------------ strategies

# Mutations per message, drawn from this list: hypothesis favours short lists, which
# would leave most messages unmutated; about one in seven stays well-formed.
_MUTATION_COUNTS = (0, 1, 1, 2, 2, 3, 3)


@st.composite
def hostile_plans(draw, ids=None, stamp_ns=None, max_mutations=3):
    """A plan message: random valid base (1-4 UAVs, degree 1-MAX_DEGREE), 0-3 mutations.

    ``ids`` and ``stamp_ns`` fix those fields of the base (before mutation).
    """
    uav_ids = list(ids) if ids is not None else [f"uav{k + 1}" for k in range(draw(st.integers(1, 4)))]
    n = draw(st.integers(1, 8) | st.integers(1, MAX_DEGREE))
    T = draw(st.floats(MIN_PLAN_DURATION_S, MAX_PLAN_DURATION_S) | st.sampled_from([1e-3, 3600.0]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    scale = draw(st.sampled_from([1.0, 1e3, 1e5]))
    P = rng.uniform(-scale, scale, size=(len(uav_ids), n + 1, 3))
    stamp = stamp_ns if stamp_ns is not None else draw(st.integers(0, 2**62))
    msg = build_plan(stamp, uav_ids, P, T)
    count = draw(st.sampled_from([c for c in _MUTATION_COUNTS if c <= max_mutations]))
    for mutate in draw(st.lists(st.sampled_from(PLAN_MUTATIONS), min_size=count, max_size=count)):
        mutate(draw, msg)
    return msg


@st.composite
def hostile_triggers(draw, ids=None, max_mutations=3):
    """A trigger message: random valid base (1-4 UAVs), 0-3 mutations."""
    uav_ids = list(ids) if ids is not None else [f"uav{k + 1}" for k in range(draw(st.integers(1, 4)))]
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    pos = rng.uniform([-5e3, -5e3, 2e3], [5e3, 5e3, 5e3], size=(len(uav_ids), 3))
    # Mostly within Table 2's speed and climb limits, so that well-formed triggers also
    # reach the planner's solver, not only its reachability check.
    speed = rng.uniform(15.0, 35.0, len(uav_ids))
    gamma, heading = np.radians(rng.uniform(-25.0, 35.0, len(uav_ids))), rng.uniform(-np.pi, np.pi, len(uav_ids))
    vel = speed[:, None] * np.stack([np.cos(gamma) * np.cos(heading), np.cos(gamma) * np.sin(heading),
                                     np.sin(gamma)], axis=1)
    msg = build_trigger(uav_ids, pos, vel)
    count = draw(st.sampled_from([c for c in _MUTATION_COUNTS if c <= max_mutations]))
    for mutate in draw(st.lists(st.sampled_from(TRIGGER_MUTATIONS), min_size=count, max_size=count)):
        mutate(draw, msg)
    return msg


# ---------------------------------------------------------------------------- checks

def _seconds(d) -> float:
    return d.sec + d.nanosec * 1e-9


def check_plan(msg: MultiDOFJointTrajectory, plan: FleetPlan) -> None:
    """Every promise of a decoded plan, restated from the message (AssertionError if not)."""
    assert msg.header.frame_id == "map"
    ids = tuple(msg.joint_names)
    assert plan.uav_ids == ids and 1 <= len(ids) <= MAX_UAVS and len(set(ids)) == len(ids)
    assert all(_ID.match(u) for u in ids), ids
    n = len(msg.points) - 1
    assert 1 <= n <= MAX_DEGREE and plan.degree == n
    P = plan.control_points
    assert P.shape == (len(ids), n + 1, 3) and not P.flags.writeable
    assert np.all(np.isfinite(P)) and np.all(np.abs(P) <= MAX_ABS_POSITION_M)
    times = np.array([_seconds(pt.time_from_start) for pt in msg.points])
    T = plan.duration_s
    assert math.isfinite(T) and MIN_PLAN_DURATION_S <= T <= MAX_PLAN_DURATION_S
    assert T == times[-1]
    assert np.all(np.diff(times) > 0.0), times
    for j, t in enumerate(times):
        assert abs(t - j * T / n) <= codec.TIME_TOLERANCE_S, (j, t, T, n)
    for j, pt in enumerate(msg.points):
        assert len(pt.transforms) == len(ids) and not pt.velocities and not pt.accelerations
        for k, tf in enumerate(pt.transforms):
            r, t = tf.rotation, tf.translation
            assert (r.x, r.y, r.z, r.w) == (0.0, 0.0, 0.0, 1.0)
            assert tuple(P[k, j]) == (t.x, t.y, t.z)
    assert plan.stamp_ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec >= 0


def check_trigger(msg: MultiDOFJointTrajectory, req: ReplanRequest) -> None:
    """Every promise of a decoded trigger, restated from the message."""
    assert msg.header.frame_id == "map"
    ids = tuple(msg.joint_names)
    assert req.uav_ids == ids and 1 <= len(ids) <= MAX_UAVS and len(set(ids)) == len(ids)
    assert all(_ID.match(u) for u in ids), ids
    assert len(msg.points) == 1
    pt = msg.points[0]
    assert len(pt.transforms) == len(ids) and len(pt.velocities) == len(ids)
    pos = np.array([(t.translation.x, t.translation.y, t.translation.z) for t in pt.transforms])
    vel = np.array([(v.linear.x, v.linear.y, v.linear.z) for v in pt.velocities])
    assert np.array_equal(req.goal_positions, pos) and np.array_equal(req.goal_velocities, vel)
    assert np.all(np.isfinite(pos)) and np.all(np.abs(pos) <= MAX_ABS_POSITION_M)
    assert np.all(np.isfinite(vel)) and np.all(np.abs(vel) <= MAX_ABS_VELOCITY_MPS)
    assert np.all(np.linalg.norm(vel, axis=1) > 0.0)


def field_root_ok(field: str, roots) -> bool:
    return isinstance(field, str) and any(field.startswith(r.strip()) for r in roots)
