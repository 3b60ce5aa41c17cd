"""A named replan (``replan_scope`` = ``named``): only the UAVs a trigger names get new curves.

Every other UAV keeps flying the plan it flies at the new epoch, untouched, and gets no
new message: the plan published names only the named UAVs, and their curves are certified
pairwise and against those plans (:mod:`bcbs_ros.core.committed`: each other UAV's curve,
then its whole loiter circle, over the new plan's [t0, t0 + T]). The named UAVs arrive
together (one T).

A UAV that is not named is, at the new epoch t0:

* flying a plan of this planner (:meth:`bcbs_ros.fleet.history.PlanHistory.plan_at`:
  the newest one naming it that its follower neither refused nor passed over): a committed
  flight. Its odometry must be fresh and within ``max_plan_deviation_m`` of that plan, or
  the trigger is refused: the new curves would be certified against a flight it does not
  fly;
* with no plan and fresh odometry: refused, as in the fleet scope (it flies, and nothing
  says where it will be);
* with no plan and no fresh odometry: left out (not flying, as far as the planner knows).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..core.committed import CommittedFlight
from ..core.errors import InvalidInputError
from ..core.plan import NS_PER_S
from ..core.vehicle import Vehicle
from .freshness import check_fresh, is_recent
from .goals import FleetGoals, named_goals

#: Values of the planner parameter ``replan_scope``: ``fleet`` replans every UAV flying a
#: plan (the unnamed keep their goals), ``named`` only the UAVs a trigger names.
REPLAN_SCOPES = ("fleet", "named")


@dataclass(frozen=True)
class NamedRequest:
    """The parts of a named replan.

    Attributes
    ----------
    goals : :class:`bcbs_ros.fleet.goals.FleetGoals` of the named UAVs only (``kept``
        empty, ``left_out`` the unnamed UAVs with no plan and no fresh odometry).
    committed : tuple of :class:`bcbs_ros.core.committed.CommittedFlight`, one per unnamed
        UAV flying a plan, times from the new epoch.
    """

    goals: FleetGoals
    committed: tuple


def named_request(uav_ids, trigger, odometry: dict, now_ns: int, t0_ns: int, values: dict, vehicle: Vehicle,
                  plan_at: Callable) -> NamedRequest:
    """The goals of the UAVs ``trigger`` names and the committed flights of the others.

    Parameters
    ----------
    uav_ids : every UAV of the planner; ``trigger``: the ReplanRequest.
    odometry : {id: sample or None} at the trigger; ``now_ns``, ``t0_ns``: ROS time then
        and the new epoch, ns.
    values : the planner's parameters (``max_odom_age_s``, ``max_plan_deviation_m``).
    vehicle : the airframe of the loiter circles.
    plan_at : ``plan_at(uid, t_ns)``, the plan ``uid`` flies then, or None.

    Raises InvalidInputError (field ``joint_names``) for an unnamed UAV no committed
    flight can be certified against (module docstring).
    """
    named = named_goals(trigger)
    ordered = {uid: named[uid] for uid in uav_ids if uid in named}
    committed, left_out, uncovered = [], [], []
    for uid in uav_ids:
        if uid in named:
            continue
        odom = odometry.get(uid)
        plan = plan_at(uid, t0_ns)
        if plan is None:
            (uncovered if is_recent(odom, now_ns, values["max_odom_age_s"]) else left_out).append(uid)
            continue
        why = f" ({uid} is not named and keeps its plan in force: the named UAVs are certified against it)"
        check_fresh(uid, odom, now_ns, values["max_odom_age_s"], why)
        _check_on_plan(uid, odom, plan_at(uid, odom.stamp_ns), vehicle, values["max_plan_deviation_m"], trigger)
        committed.append(CommittedFlight(uid, plan.control_points_of(uid), (plan.stamp_ns - t0_ns) / NS_PER_S,
                                         plan.duration_s, plan.flight_of(uid, vehicle).loiter))
    if uncovered:
        raise InvalidInputError(
            "joint_names", list(trigger.uav_ids),
            f"{', '.join(uncovered)} {'fly' if len(uncovered) > 1 else 'flies'} (fresh odometry) with no plan "
            "in force: a named replan cannot be certified against a UAV with no plan; name it too")
    return NamedRequest(FleetGoals(ordered, (), tuple(left_out)), tuple(committed))


def _check_on_plan(uid: str, odom, plan_now, vehicle: Vehicle, max_dev_m: float, trigger) -> None:
    """InvalidInputError when ``uid``'s odometry is further than ``max_dev_m`` from the plan
    it flew at the odometry's stamp (none then: its plan starts later, nothing to check)."""
    if plan_now is None:
        return
    dev = float(np.linalg.norm(plan_now.state_at(uid, odom.stamp_ns, vehicle).position_m - odom.position_m))
    if dev > max_dev_m:
        raise InvalidInputError(
            "joint_names", list(trigger.uav_ids),
            f"{uid} is {dev:.1f} m off its plan in force (max_plan_deviation_m = {max_dev_m:g}): a named replan "
            "would be certified against a flight it does not fly; name it too")
