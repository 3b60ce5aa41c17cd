"""The request for the whole fleet: every UAV's goal, its start at t0, and the Problem.

Every UAV the trigger names gets the goal it gives; every other UAV of ``uav_ids`` that
flies the newest plan keeps that plan's final state as its goal (position and velocity at
T), so the plan published always covers every UAV flying a plan of this planner and its
separation certificate is pairwise over all of them. A UAV neither named nor in that plan
is refused if its odometry is fresh (it flies, and no plan could be certified against it
without a goal) and left out if not (not flying as far as the planner knows). Every UAV
in the request needs fresh odometry.

Wind: goal and start velocities of the Problem are air-relative (the velocity over the
air mass, what the limits apply to). A trigger's velocities are air-relative already; a
kept goal is the plan's final ground velocity less that plan's wind; a start, predicted
as a ground velocity (odometry, or the curve), is converted with the wind estimate of
the request (``values["wind_mps"]``), so the new curve leaves the old one without a kink.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core.boundary import BoundaryState
from ..core.errors import InvalidInputError
from ..core.limits import boundary_limit_violation
from ..core.plan import FleetPlan
from ..core.problem import Problem, UavSpec
from ..core.vehicle import Vehicle
from ..core.wind import air_velocity, wind_vector
from .freshness import check_fresh, is_recent
from .prediction import predict


@dataclass(frozen=True)
class Goal:
    """A UAV's goal: ``position_m`` (3,) m, ``velocity_mps`` (3,) m/s, and ``field``, the
    name its errors give it (the trigger's field, or where the goal was kept from)."""

    position_m: np.ndarray
    velocity_mps: np.ndarray
    field: str


@dataclass(frozen=True)
class FleetGoals:
    """Goals of the request: ``goals`` {id: Goal} in ``uav_ids`` order, ``kept`` (ids that
    keep the newest plan's goal) and ``left_out`` (ids with no plan and no fresh odometry)."""

    goals: dict
    kept: tuple
    left_out: tuple


def named_goals(trigger) -> dict:
    """{id: Goal} of the UAVs ``trigger`` (a ReplanRequest) names, in its order, each with
    the field ``points[0].velocities[k].linear`` its goal came from."""
    return {uid: Goal(trigger.goal_positions[k], trigger.goal_velocities[k], f"points[0].velocities[{k}].linear")
            for k, uid in enumerate(trigger.uav_ids)}


def fleet_goals(uav_ids, trigger, odometry: dict, now_ns: int, max_age_s: float,
                newest: FleetPlan | None, plan_of: Callable | None = None) -> FleetGoals:
    """The goals of every UAV of ``uav_ids`` for ``trigger`` (a ReplanRequest).

    ``odometry``: {id: sample or None}; ``newest``: the newest plan published, or None;
    ``plan_of(uid)``: the plan in force of a UAV that ``newest`` does not name (a named
    replan published a plan without it), or None.
    Raises InvalidInputError for an unnamed UAV it cannot cover (it flies with no plan and
    no goal) or an unnamed one of ``newest`` without fresh odometry.
    """
    named = named_goals(trigger)
    goals, kept, left_out, uncovered = {}, [], [], []
    for uid in uav_ids:
        if uid in named:
            goals[uid] = named[uid]
            continue
        odom = odometry.get(uid)
        in_force = newest if newest is not None and uid in newest.uav_ids else plan_of(uid) if plan_of else None
        if in_force is not None:
            check_fresh(uid, odom, now_ns, max_age_s,
                        f" ({uid} is not named but flies the plan in force, so the new plan must cover it)")
            p, v = in_force.final_state(uid)
            goals[uid] = Goal(p, air_velocity(v, in_force.wind_mps), f"goal of {uid} kept from the plan in force")
            kept.append(uid)
        elif is_recent(odom, now_ns, max_age_s):
            uncovered.append(uid)
        else:
            left_out.append(uid)
    if uncovered:
        raise InvalidInputError(
            "joint_names", list(trigger.uav_ids),
            f"{', '.join(uncovered)} {'fly' if len(uncovered) > 1 else 'flies'} (fresh odometry) with no plan "
            "in force and no goal in this trigger: name every flying UAV, so that the plan is certified "
            "against it")
    return FleetGoals(goals, tuple(kept), tuple(left_out))


def check_reachable(uid: str, k: int, goal: BoundaryState, vehicle: Vehicle) -> None:
    """InvalidInputError (field ``points[0].velocities[k].linear``) when the goal's speed or
    flight-path angle is outside the vehicle's limits
    (:func:`bcbs_ros.core.limits.boundary_limit_violation`)."""
    bad = boundary_limit_violation(goal.speed_mps, goal.flight_path_angle_rad, vehicle)
    if bad is None:
        return
    field = f"points[0].velocities[{k}].linear"
    if bad.quantity == "speed":
        raise InvalidInputError(field, f"{bad.value:.2f} m/s",
                                f"goal speed of {uid} outside [{bad.lower:g}, {bad.upper:g}] m/s")
    deg = math.degrees
    raise InvalidInputError(field, f"{deg(bad.value):.2f} deg",
                            f"goal flight-path angle of {uid} outside [{deg(bad.lower):g}, {deg(bad.upper):g}] deg")


@dataclass(frozen=True)
class FleetProblem:
    """The problem of one request.

    Attributes
    ----------
    problem : the :class:`bcbs_ros.core.problem.Problem`, UAVs in ``uav_ids`` order.
    sources : per UAV, ``"<id> from <prediction source>"``.
    plans_used : per UAV, the plan its start was predicted from, or None.
    """

    problem: Problem
    sources: tuple
    plans_used: tuple


def build_problem(fleet: FleetGoals, trigger, odometry: dict, t0_ns: int, values: dict, vehicle: Vehicle,
                  plan_at: Callable, committed: tuple = ()) -> FleetProblem:
    """Starts predicted at ``t0_ns`` and the goals of ``fleet``, as one Problem.

    ``values``: the planner's parameters (``max_plan_deviation_m``, ``degree``,
    ``separation_m``, ``nodes``, ``wind_mps``, ``no_fly_zones`` if any); ``plan_at(uid,
    t_ns)``: the plan ``uid`` flies then, or None; ``committed``: the other UAVs' flights of
    a named replan (:mod:`bcbs_ros.fleet.partial`). Raises a BcbsError for a start or goal
    the problem refuses, or a goal of a named UAV outside the vehicle's limits.
    """
    wind = wind_vector(values.get("wind_mps"))  # absent: still air
    uavs, sources, plans_used = [], [], []
    for uid, goal_in in fleet.goals.items():
        odom = odometry[uid]
        pred = predict(uid, odom, t0_ns, plan_at(uid, t0_ns), plan_at(uid, odom.stamp_ns), vehicle,
                       values["max_plan_deviation_m"])
        plans_used.append(pred.plan)
        sources.append(f"{uid} from {pred.source}")
        start = BoundaryState.from_position_velocity(pred.position_m, air_velocity(pred.velocity_mps, wind),
                                                     field=f"{uid} start velocity",
                                                     position_field=f"{uid} start position")
        goal = BoundaryState.from_position_velocity(goal_in.position_m, goal_in.velocity_mps, field=goal_in.field)
        if uid in trigger.uav_ids:
            check_reachable(uid, trigger.uav_ids.index(uid), goal, vehicle)
        uavs.append(UavSpec(id=uid, start=start, goal=goal, vehicle=vehicle, degree=values["degree"]))
    problem = Problem(uavs=tuple(uavs), separation_m=values["separation_m"], nodes=values["nodes"],
                      wind_mps=tuple(float(w) for w in wind), committed=committed,
                      no_fly_zones=values.get("no_fly_zones", ()))
    return FleetProblem(problem, tuple(sources), tuple(plans_used))


def check_trigger(trigger, uav_ids, odometry: dict, now_ns: int, max_age_s: float) -> None:
    """InvalidInputError unless every UAV ``trigger`` names is one of ``uav_ids`` and has
    fresh odometry in ``odometry`` ({id: sample or None}) at ``now_ns``."""
    unknown = [u for u in trigger.uav_ids if u not in uav_ids]
    if unknown:
        raise InvalidInputError("joint_names", unknown, f"unknown UAV id; this planner commands {list(uav_ids)}")
    for uid in trigger.uav_ids:
        check_fresh(uid, odometry[uid], now_ns, max_age_s)
