"""Time on target in a trigger: the absolute arrival time against the plan epoch.

A trigger whose ``points[0].time_from_start`` is non-zero asks every UAV of the plan to
reach its mission point at ``header.stamp + time_from_start`` (ROS time). The plan then
flies T = arrival - t0 (t0 the plan epoch) exactly, or is refused: an arrival at or
before t0 here, one outside the feasible range by the solve
(:mod:`bcbs_ros.core.time_on_target`, the answer in :func:`bcbs_ros.fleet.answers.arrival_refused`).
"""
from __future__ import annotations

from dataclasses import replace

from ..core.errors import InvalidInputError
from ..core.plan import NS_PER_S
from ..core.problem import Problem

#: The trigger field that carries the arrival time (relative to ``header.stamp``).
ARRIVAL_FIELD = "points[0].time_from_start"


def ahead_s(trigger) -> float:
    """The trigger's ``time_from_start``, s."""
    return (trigger.arrival_ns - trigger.stamp_ns) / NS_PER_S


def on_target(problem: Problem, trigger, t0_ns: int) -> Problem:
    """``problem`` with ``arrival_time_s`` = arrival - t0 (s) when ``trigger`` (a
    ReplanRequest) has an arrival time, else ``problem``. Raises InvalidInputError (field
    :data:`ARRIVAL_FIELD`) for an arrival at or before the epoch."""
    if trigger.arrival_ns is None:
        return problem
    T = (trigger.arrival_ns - t0_ns) / NS_PER_S
    if T <= 0.0:
        raise InvalidInputError(ARRIVAL_FIELD, ahead_s(trigger),
                                f"the arrival time {trigger.arrival_ns / NS_PER_S:.3f} s is {-T:.3f} s before "
                                f"the plan epoch {t0_ns / NS_PER_S:.3f} s: it has passed")
    return replace(problem, arrival_time_s=T)
