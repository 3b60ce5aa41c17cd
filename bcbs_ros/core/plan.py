r"""The fleet plan as data: epoch, ids, flight time and Bezier control points per UAV.

A plan gives UAV k the curve :math:`p_k(t) = \sum_j B_{n,j}(\tau) P_{k,j}` with
:math:`\tau = (t - t_0)/T`, flown from the epoch t0 to t0 + T; after t0 + T the UAV
loiters on the level circle through p_k(T) tangent to p_k'(T)
(:func:`bcbs_ros.core.loiter.loiter_circle`). The plan carries the wind it was made for
(``wind_mps``): the curves are ground-relative, and every follower inverts them, and
sizes its loiter, with that same wind. :meth:`UavFlight.state_at` is the one
implementation of "on the curve, then on the loiter circle" that the planner (to predict)
and the follower (to command) share.

Times: ROS times as integer nanoseconds (``*_ns``) so that no epoch loses digits in
float; durations and times relative to the epoch in float seconds. Positions m,
velocities m/s, ENU ``map`` frame. Validation raises
:class:`bcbs_ros.core.errors.PlanFormatError` naming the field of the ``/fleet/plan``
layout (``msg_schemas/``). numpy only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .bernstein import MAX_DEGREE, elevate, subdivide
from .errors import InvalidInputError, PlanFormatError
from .loiter import LoiterCircle, loiter_circle
from .problem import UAV_ID_PATTERN, UAV_ID_RULE
from .trajectory import BezierTrajectory
from .vehicle import Vehicle
from .wind import MAX_WIND_MPS, ZERO_WIND

#: Longest plan accepted, s. An hour is far past any leg a fixed-wing replanner is used
#: for; the bound keeps a hostile plan from making a follower sample absurd horizons.
MAX_PLAN_DURATION_S = 3600.0
#: Shortest plan accepted, s: below a millisecond the ns-resolution times j T / n collide.
MIN_PLAN_DURATION_S = 1e-3
#: Largest |coordinate| accepted, m. A local ENU map 1000 km from its origin is no
#: longer flat, and float64 still resolves micrometres there.
MAX_ABS_POSITION_M = 1.0e6
#: Most UAVs in one plan or trigger; bounds the work a hostile message can cause.
MAX_UAVS = 256
#: Nanoseconds per second.
NS_PER_S = 1_000_000_000


def check_ids(ids, field: str = "joint_names") -> tuple:
    """``ids`` as a tuple of 1..MAX_UAVS unique ROS name tokens; PlanFormatError otherwise."""
    ids = tuple(ids)
    if not ids:
        raise PlanFormatError(field, ids, "must name at least one UAV")
    if len(ids) > MAX_UAVS:
        raise PlanFormatError(field, len(ids), f"at most {MAX_UAVS} UAVs")
    for k, uid in enumerate(ids):
        if not isinstance(uid, str) or not UAV_ID_PATTERN.match(uid):
            raise PlanFormatError(f"{field}[{k}]", uid, UAV_ID_RULE)
    dupes = sorted({u for u in ids if ids.count(u) > 1})
    if dupes:
        raise PlanFormatError(field, dupes, "ids must be unique")
    return ids


def check_finite_bounded(a: np.ndarray, bound: float, field: str, unit: str) -> None:
    """PlanFormatError naming the first entry of ``a`` that is not finite or exceeds ``bound``."""
    bad = ~np.isfinite(a)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise PlanFormatError(f"{field}{list(idx)}", float(a[idx]), "must be finite")
    big = np.abs(a) > bound
    if big.any():
        idx = tuple(int(i) for i in np.argwhere(big)[0])
        raise PlanFormatError(f"{field}{list(idx)}", float(a[idx]), f"|value| must be <= {bound:g} {unit}")


def readonly(a) -> np.ndarray:
    """A read-only float copy of ``a``."""
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


class EndState(NamedTuple):
    """A UAV's state at the end of its plan (tau = 1): position (3,) m, velocity (3,) m/s."""

    position_m: np.ndarray
    velocity_mps: np.ndarray


class PlanState(NamedTuple):
    """Where a plan puts a UAV at one time (a named tuple: ``mode, p, v, a = state``).

    Attributes
    ----------
    mode : ``"plan"`` on the curve (t <= t0 + T; before t0 the curve's start), ``"loiter"``
        on the hold circle after t0 + T (the follower adds ``"hold"``, before any plan).
    position_m, velocity_mps, acceleration_mps2 : ndarray (3,), ENU m, m/s, m/s^2.
    """

    mode: str
    position_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray


@dataclass(frozen=True)
class FleetPlan:
    """A validated cooperative plan, the content of one ``/fleet/plan`` message.

    Attributes
    ----------
    stamp_ns : plan epoch t0 (tau = 0) as ROS time, integer ns.
    uav_ids : tuple of str, unique ROS names.
    control_points : read-only ndarray, shape (N, n+1, 3), ENU m: row k is UAV
        ``uav_ids[k]``, all at the common degree n.
    duration_s : flight time T, s; tau = (t - t0) / T.
    wind_mps : read-only ndarray (3,), ENU m/s, the wind the plan was made for (default
        still air); finite, each |component| <= MAX_WIND_MPS.
    """

    stamp_ns: int
    uav_ids: tuple
    control_points: np.ndarray
    duration_s: float
    wind_mps: np.ndarray = field(default_factory=lambda: ZERO_WIND)

    def __post_init__(self):
        if isinstance(self.stamp_ns, bool) or not isinstance(self.stamp_ns, (int, np.integer)) \
                or self.stamp_ns < 0:
            raise PlanFormatError("header.stamp", self.stamp_ns, "must be a ROS time >= 0 (ns)")
        object.__setattr__(self, "stamp_ns", int(self.stamp_ns))
        ids = check_ids(self.uav_ids)
        object.__setattr__(self, "uav_ids", ids)
        P = np.asarray(self.control_points, dtype=float)
        if P.ndim != 3 or P.shape[0] != len(ids) or P.shape[2] != 3:
            raise PlanFormatError("control_points", P.shape,
                                  f"must have shape ({len(ids)}, n+1, 3), one row per id")
        n = P.shape[1] - 1
        if not 1 <= n <= MAX_DEGREE:
            raise PlanFormatError("points", P.shape[1], f"need n+1 points with degree n in [1, {MAX_DEGREE}]")
        check_finite_bounded(P, MAX_ABS_POSITION_M, "control_points", "m")
        object.__setattr__(self, "control_points", readonly(P))
        T = self.duration_s
        if isinstance(T, bool) or not isinstance(T, (int, float, np.floating, np.integer)) \
                or not math.isfinite(T) or not MIN_PLAN_DURATION_S <= T <= MAX_PLAN_DURATION_S:
            raise PlanFormatError("T (points[n].time_from_start)", T,
                                  f"must be in [{MIN_PLAN_DURATION_S:g}, {MAX_PLAN_DURATION_S:g}] s")
        object.__setattr__(self, "duration_s", float(T))
        try:
            wind = np.array(self.wind_mps, dtype=float)
        except (TypeError, ValueError):
            raise PlanFormatError("wind_mps", self.wind_mps, "must be 3 numbers (m/s)") from None
        if wind.shape != (3,):
            raise PlanFormatError("wind_mps", self.wind_mps, f"must be 3 numbers (m/s), got shape {wind.shape}")
        check_finite_bounded(wind, MAX_WIND_MPS, "wind_mps", "m/s")
        object.__setattr__(self, "wind_mps", readonly(wind))

    @property
    def degree(self) -> int:
        """Common degree n."""
        return self.control_points.shape[1] - 1

    @property
    def epoch_s(self) -> float:
        """t0 in float seconds (loses sub-microsecond digits past ~2^52 ns; for display)."""
        return self.stamp_ns * 1e-9

    @property
    def end_ns(self) -> int:
        """t0 + T as ROS time, ns."""
        return self.stamp_ns + int(round(self.duration_s * NS_PER_S))

    def control_points_of(self, uav_id: str) -> np.ndarray:
        """Control points of one UAV, shape (n+1, 3), m. KeyError if not in the plan."""
        try:
            return self.control_points[self.uav_ids.index(uav_id)]
        except ValueError:
            raise KeyError(uav_id) from None

    def trajectory_of(self, uav_id: str) -> BezierTrajectory:
        """:class:`bcbs_ros.core.trajectory.BezierTrajectory` of one UAV."""
        return BezierTrajectory(self.control_points_of(uav_id), self.duration_s)

    def time_into_plan_s(self, now_ns: int) -> float:
        """(now - t0) in seconds, exact in the integer difference."""
        return (int(now_ns) - self.stamp_ns) * 1e-9

    def same_as(self, other) -> bool:
        """Whether ``other`` is this very plan: same epoch, ids, T, control points and wind
        (a copy the planner sends again, or a re-publication after its restart)."""
        return (isinstance(other, FleetPlan) and other.stamp_ns == self.stamp_ns
                and other.uav_ids == self.uav_ids and other.duration_s == self.duration_s
                and np.array_equal(other.control_points, self.control_points)
                and np.array_equal(other.wind_mps, self.wind_mps))

    def final_state(self, uav_id: str) -> EndState:
        """p(T) = P_n and p'(T) = n (P_n - P_{n-1}) / T of one UAV (m, m/s), the closed
        form of a Bezier curve's end."""
        P = self.control_points_of(uav_id)
        return EndState(P[-1].copy(), self.degree * (P[-1] - P[-2]) / self.duration_s)

    def flight_of(self, uav_id: str, vehicle: Vehicle) -> UavFlight:
        """What ``uav_id`` flies under this plan (curve, then loiter for ``vehicle``)."""
        return UavFlight(self, uav_id, vehicle)

    def state_at(self, uav_id: str, t_ns: int, vehicle: Vehicle) -> PlanState:
        """:meth:`UavFlight.state_at` of one UAV, built for this one call; a caller that
        asks many times keeps :meth:`flight_of` instead."""
        return self.flight_of(uav_id, vehicle).state_at(t_ns)

    def restart_at(self, t_ns: int) -> FleetPlan:
        r"""The rest of this plan after ``t_ns``, as a plan with epoch ``t_ns``.

        With :math:`\tau_0 = (t - t_0)/T` in (0, 1), every row is the right half of
        de Casteljau's subdivision at :math:`\tau_0` (:func:`bcbs_ros.core.bernstein.subdivide`)
        and the flight time is :math:`T (1 - \tau_0)`: the new plan at time s after
        ``t_ns`` is this plan at t + s, exactly (the same polynomial).

        Raises InvalidInputError when ``t_ns`` is not strictly inside (t0, t0 + T), and
        PlanFormatError when less than MIN_PLAN_DURATION_S would be left.
        """
        tau0 = self.time_into_plan_s(t_ns) / self.duration_s
        if not 0.0 < tau0 < 1.0:
            raise InvalidInputError("t_ns", t_ns, f"must be inside the plan ({self.stamp_ns}, {self.end_ns}) ns")
        rows = np.stack([subdivide(P, tau0)[1] for P in self.control_points])
        return FleetPlan(int(t_ns), self.uav_ids, rows, self.duration_s * (1.0 - tau0), self.wind_mps)


class UavFlight:
    """One UAV's flight under one plan: its curve on [t0, t0 + T], then its loiter circle.

    Built once per plan and UAV (the follower keeps one per plan it holds, and evaluates
    it at its setpoint rate); the loiter circle is built on first use, or at once by
    :meth:`loiter` for a caller that must know the plan can be held.

    Parameters
    ----------
    plan : the FleetPlan.
    uav_id : a UAV of ``plan``; KeyError otherwise.
    vehicle : the airframe whose limits set the loiter radius (in the plan's wind).
    """

    def __init__(self, plan: FleetPlan, uav_id: str, vehicle: Vehicle):
        self.plan = plan
        self.uav_id = uav_id
        self.vehicle = vehicle
        self.trajectory = plan.trajectory_of(uav_id)
        self._loiter: LoiterCircle | None = None

    @property
    def loiter(self) -> LoiterCircle:
        """The hold circle through p(T) tangent to p'(T); InvalidInputError if p'(T) has
        no horizontal component."""
        if self._loiter is None:
            p_end, v_end, _ = self.trajectory.sample(self.plan.duration_s)
            self._loiter = loiter_circle(p_end[0], v_end[0], self.vehicle, wind_mps=self.plan.wind_mps)
        return self._loiter

    def state_at(self, t_ns: int) -> PlanState:
        """The state at ROS time ``t_ns``: with t = (t_ns - t0) s, p(max(t, 0)) on the curve
        for t <= T (mode ``plan``), the loiter circle at t - T after (mode ``loiter``).
        Continuous in position and velocity at T (the circle is tangent there)."""
        T = self.plan.duration_s
        t = self.plan.time_into_plan_s(t_ns)
        if t <= T:
            p, v, a = self.trajectory.sample(max(t, 0.0))
            return PlanState("plan", p[0], v[0], a[0])
        p, v, a = self.loiter.sample(t - T)
        return PlanState("loiter", p[0], v[0], a[0])


def make_plan(stamp_ns: int, uav_ids, control_points, duration_s: float, *, wind_mps=None) -> FleetPlan:
    """A :class:`FleetPlan` from per-UAV control points of possibly different degrees.

    Parameters
    ----------
    stamp_ns : plan epoch t0, ROS time, int ns.
    uav_ids : sequence of N str.
    control_points : sequence of N arrays, shape (n_k+1, 3), m; each is elevated to the
        common degree max(n_k) with :func:`bcbs_ros.core.bernstein.elevate` (exact: the
        curve does not change).
    duration_s : T, s.
    wind_mps : (3,) m/s, the wind the plan was made for (default still air).
    """
    ids = check_ids(uav_ids)
    rows = [np.asarray(P, dtype=float) for P in control_points]
    if len(rows) != len(ids):
        raise PlanFormatError("control_points", len(rows), f"need one array per id ({len(ids)})")
    for k, P in enumerate(rows):
        if P.ndim != 2 or P.shape[1] != 3 or not 2 <= P.shape[0] <= MAX_DEGREE + 1:
            raise PlanFormatError(f"control_points[{k}]", P.shape,
                                  f"must have shape (n+1, 3) with n in [1, {MAX_DEGREE}]")
    n = max(P.shape[0] - 1 for P in rows)
    stacked = np.stack([P if P.shape[0] == n + 1 else elevate(P, n) for P in rows])
    return FleetPlan(stamp_ns, ids, stacked, duration_s, ZERO_WIND if wind_mps is None else wind_mps)
