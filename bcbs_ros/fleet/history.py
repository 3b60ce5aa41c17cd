"""The plans this planner published, and which of them each UAV flies.

A plan published is not a plan flown: a follower may refuse it, or its heartbeats may show
it past the plan's epoch without it (:class:`bcbs_ros.fleet.acceptance.FleetAcceptance`).
The planner keeps the newest :data:`PLAN_HISTORY` plans, since a trigger's epoch or an
odometry stamp may fall before the newest epoch and the prediction needs the plan flown
then; the same plans are what the state file holds. A named replan publishes a plan of
some UAVs only, so the others' plans of other epochs stay in force at once: beyond the
newest :data:`PLAN_HISTORY`, the newest plan naming each UAV is kept too (:func:`trimmed`).
"""
from __future__ import annotations

import numpy as np

from ..core.plan import FleetPlan

#: Plans remembered, newest last (also what the state file holds), besides each UAV's newest.
PLAN_HISTORY = 4


def trimmed(items) -> list:
    """``items`` (stored plans, oldest first) without the plans no longer needed: the newest
    PLAN_HISTORY stay, and so does the newest plan naming each UAV (its plan in force
    after named replans of the others), in their order."""
    items = list(items)
    keep = set(range(max(len(items) - PLAN_HISTORY, 0), len(items)))
    seen = set()
    for k in range(len(items) - 1, -1, -1):
        ids = set(items[k].plan.uav_ids)
        if ids - seen:
            keep.add(k)
        seen |= ids
    return [s for k, s in enumerate(items) if k in keep]


def restricted(plan: FleetPlan, uav_ids) -> FleetPlan:
    """``plan`` with the rows of ``uav_ids`` only (in the plan's order): same epoch, T and
    wind, each kept row unchanged, so a follower of a kept UAV sees the plan it holds."""
    wanted = set(uav_ids)
    keep = [k for k, uid in enumerate(plan.uav_ids) if uid in wanted]
    return FleetPlan(plan.stamp_ns, tuple(plan.uav_ids[k] for k in keep),
                     np.asarray(plan.control_points)[keep], plan.duration_s, plan.wind_mps)


def in_force(items) -> list:
    """The plans in force of ``items`` (stored plans, oldest first): each UAV's newest plan
    naming it, restricted to the UAVs it is the newest of, oldest first. Every UAV named
    by some item is named by exactly one of them; the newest plan is the last, whole."""
    owner = {}
    for k, s in enumerate(items):
        for uid in s.plan.uav_ids:
            owner[uid] = k
    out = []
    for k, s in enumerate(items):
        ids = [uid for uid in s.plan.uav_ids if owner[uid] == k]
        if ids:
            out.append(s.plan if len(ids) == len(s.plan.uav_ids) else restricted(s.plan, ids))
    return out


class PlanHistory:
    """The newest plans published or recovered, oldest first.

    ``items`` are the stored plans (objects with ``plan``, a FleetPlan, and
    ``certified_min_separation_m``: :class:`bcbs_ros.ros.plan_store.StoredPlan`);
    ``source`` is ``"published"``, ``"recovered"`` or ``""`` (none yet).
    """

    def __init__(self, items=(), source: str = ""):
        self.items = trimmed(items)
        self.source = source

    @property
    def newest(self):
        """The newest stored plan, or None."""
        return self.items[-1] if self.items else None

    @property
    def newest_plan(self) -> FleetPlan | None:
        return self.items[-1].plan if self.items else None

    @property
    def newest_stamp_ns(self) -> int | None:
        return self.items[-1].plan.stamp_ns if self.items else None

    def plans_by_stamp(self) -> dict:
        """{epoch ns: FleetPlan} of every plan remembered."""
        return {s.plan.stamp_ns: s.plan for s in self.items}

    def in_force(self) -> list:
        """:func:`in_force` of the plans remembered."""
        return in_force(self.items)

    def with_new(self, stored) -> list:
        """The items once ``stored`` is added (the oldest dropped past PLAN_HISTORY unless
        still some UAV's newest), not yet made current: the state file is written with them first."""
        return trimmed(self.items + [stored])

    def replace(self, items, source: str) -> None:
        self.items = trimmed(items)
        self.source = source

    def plan_at(self, uid: str, t_ns: int, acceptance) -> FleetPlan | None:
        """The plan ``uid`` flies at ``t_ns``: the newest with ``uid`` whose epoch is <= t_ns
        and that its follower neither refused nor passed over (``acceptance``: a
        FleetAcceptance), or None."""
        flown = [s.plan for s in self.items if s.plan.stamp_ns <= t_ns and uid in s.plan.uav_ids
                 and not acceptance.refused(uid, s.plan.stamp_ns)
                 and not acceptance.passed_over(uid, s.plan.stamp_ns)]
        return flown[-1] if flown else None
