"""The rejoin: one replan of the whole fleet after a follower refused the newest plan.

A follower may refuse a plan the planner published (it came after its epoch and taking
it over would jump too far, or its airframe cannot fly it), and then the fleet flies
two plans never certified against each other. With ``rejoin_on_refusal`` the planner
replans every UAV of the refused plan toward that plan's goals, from the plan each UAV
really flies, once per trigger (a follower that can never fly this planner's plans must
not make it replan forever). It first waits for every follower of the refused plan to
answer it, up to :data:`REJOIN_WAIT_S`, so that each UAV is planned from what it flies;
a rejoin that publishes nothing is tried again with twice the start delay, up to
:data:`MAX_REJOIN_ATTEMPTS` in all, while its plan is still the newest and still refused.
"""
from __future__ import annotations

import enum

import numpy as np

from ..core.plan import FleetPlan
from ..core.trigger import ReplanRequest
from ..core.wind import air_velocity

#: Rejoin solves per trigger that may publish nothing (failed, or late: each next one with
#: twice the start delay) before the planner gives up and asks for a trigger.
MAX_REJOIN_ATTEMPTS = 3
#: Wall seconds a rejoin waits, after the first refusal, for every follower of the refused
#: plan to answer it (accepted or refused), so that each UAV is planned from what it flies.
REJOIN_WAIT_S = 3.0


class RejoinPolicy:
    """Whether this trigger's rejoin was spent, and the rejoin waiting for answers.

    Attributes: ``spent`` (bool); ``due_plan`` (the refused plan a rejoin waits to
    replan, or None) and ``deadline_s`` (monotonic s until which it waits).
    """

    def __init__(self):
        self.spent = False
        self.due_plan: FleetPlan | None = None
        self.deadline_s = 0.0

    def on_trigger(self) -> None:
        """A new trigger: it replans the whole fleet anyway, and earns a rejoin of its own."""
        self.spent = False
        self.due_plan = None

    def on_refusal(self, plan: FleetPlan, enabled: bool, now_s: float) -> str:
        """A follower refused ``plan``, the newest; returns what the planner does next (the
        end of its answer), and schedules the rejoin when it is one."""
        if enabled and not self.spent:
            self.spent = True
            # Not at once: the other followers' answers to the same plan come within a
            # moment, and a UAV not heard from yet would be predicted on the refused plan.
            self.due_plan, self.deadline_s = plan, now_s + REJOIN_WAIT_S
            return "replanning the fleet from the plan each UAV flies toward the same goals (rejoin)"
        if not enabled:
            return "rejoin_on_refusal is off: send a trigger"
        if self.due_plan is not None and self.due_plan.stamp_ns == plan.stamp_ns:
            return "the rejoin for this plan is waiting for every follower's answer and will plan it too"
        return "the automatic rejoin for this trigger was already spent: send a trigger"

    def take_due(self, acceptance, now_s: float) -> FleetPlan | None:
        """The plan to rejoin from, once every UAV of it answered it (``acceptance``: a
        FleetAcceptance) or the deadline passed; None while it waits or when none is due."""
        plan = self.due_plan
        if plan is None:
            return None
        # Only an answer counts, not a heartbeat that passed the plan over: heartbeats
        # queued during a link cut arrive just before the acceptance of a follower that
        # then took the late plan over, and would start the rejoin without it.
        answered = all(acceptance.refused(u, plan.stamp_ns)
                       or (acceptance.newest_held(u) or -1) >= plan.stamp_ns for u in plan.uav_ids)
        if not answered and now_s < self.deadline_s:
            return None
        self.due_plan = None
        return plan


def rejoin_delay_s(start_delay_s: float, attempt: int) -> float:
    """The start delay of rejoin attempt ``attempt`` (from 0), s: start_delay_s * 2**attempt,
    since the attempt before ended after its epoch or failed within it."""
    return start_delay_s * 2 ** attempt


def rejoin_trigger(plan: FleetPlan, now_ns: int, arrival_ns: int | None = None) -> ReplanRequest:
    """The trigger of a rejoin: every UAV of ``plan`` toward its final state there. A
    trigger's velocities are air-relative: the final ground velocity less the plan's wind.
    ``arrival_ns``: the time on target of the trigger that made ``plan`` (ROS time, ns),
    kept by the rejoin; None: as early as possible."""
    goals = [plan.final_state(u) for u in plan.uav_ids]
    return ReplanRequest(now_ns, tuple(plan.uav_ids), np.array([g.position_m for g in goals]),
                         air_velocity([g.velocity_mps for g in goals], plan.wind_mps), arrival_ns=arrival_ns)


class Retry(enum.Enum):
    """After a rejoin that published nothing: nothing to do, give up, or try again."""

    NONE = "none"
    ABANDON = "abandon"
    AGAIN = "again"


def retry_after(target: FleetPlan, attempt: int, newest: FleetPlan | None, acceptance) -> Retry:
    """What follows a rejoin toward ``target`` that was attempt ``attempt`` (from 0) and
    published nothing: again while ``target`` is still the newest plan and still refused,
    until MAX_REJOIN_ATTEMPTS attempts in all."""
    if newest is None or newest.stamp_ns != target.stamp_ns or not acceptance.refusals(newest.stamp_ns):
        return Retry.NONE
    return Retry.ABANDON if attempt + 1 >= MAX_REJOIN_ATTEMPTS else Retry.AGAIN
