"""The replan trigger as data: which UAVs to replan, and the goal of each.

The content of one ``/fleet/replan`` message (layout in ``msg_schemas/``): N UAV ids,
and for each a new mission point (ENU m) and the velocity to reach it with (ENU m/s);
optionally an absolute arrival time (time on target: the message's
``header.stamp + points[0].time_from_start``).
Validation raises :class:`bcbs_ros.core.errors.PlanFormatError` naming the field.
numpy only.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import PlanFormatError
from .plan import MAX_ABS_POSITION_M, NS_PER_S, check_finite_bounded, check_ids, readonly

#: Largest |velocity component| accepted in a trigger, m/s (no fixed-wing UAV is near).
MAX_ABS_VELOCITY_MPS = 1.0e3
#: Arrival time after the stamp, exclusive bound, ns: what a builtin_interfaces/Duration
#: (int32 seconds) carries.
MAX_ARRIVAL_AHEAD_NS = 2**31 * NS_PER_S


@dataclass(frozen=True)
class ReplanRequest:
    """A validated ``/fleet/replan`` trigger.

    Attributes
    ----------
    stamp_ns : header stamp, ROS time ns; the reference of ``arrival_ns`` in the message.
    uav_ids : tuple of N unique ids to replan.
    goal_positions : read-only ndarray (N, 3), new mission points, ENU m.
    goal_velocities : read-only ndarray (N, 3), velocity at the mission point, ENU m/s,
        every row non-zero.
    arrival_ns : ROS time ns at which every UAV is to reach its mission point (time on
        target), after ``stamp_ns``; None (default): as early as possible.
    """

    stamp_ns: int
    uav_ids: tuple
    goal_positions: np.ndarray
    goal_velocities: np.ndarray
    arrival_ns: int | None = None

    def __post_init__(self):
        ids = check_ids(self.uav_ids)
        object.__setattr__(self, "uav_ids", ids)
        for name, bound, unit in (("goal_positions", MAX_ABS_POSITION_M, "m"),
                                  ("goal_velocities", MAX_ABS_VELOCITY_MPS, "m/s")):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.shape != (len(ids), 3):
                raise PlanFormatError(name, a.shape, f"must have shape ({len(ids)}, 3), one row per id")
            check_finite_bounded(a, bound, name, unit)
            object.__setattr__(self, name, readonly(a))
        arrival = self.arrival_ns
        if arrival is not None:
            if isinstance(arrival, bool) or not isinstance(arrival, (int, np.integer)):
                raise PlanFormatError("arrival_ns", arrival, "must be an integer ROS time (ns) or None")
            if not 0 < arrival - self.stamp_ns < MAX_ARRIVAL_AHEAD_NS:
                raise PlanFormatError("points[0].time_from_start", (arrival - self.stamp_ns) * 1e-9,
                                      "must be > 0 s (the arrival time after header.stamp) and below "
                                      f"{MAX_ARRIVAL_AHEAD_NS // NS_PER_S} s, or 0 for none")
            object.__setattr__(self, "arrival_ns", int(arrival))
        speeds = np.linalg.norm(self.goal_velocities, axis=1)
        if (speeds <= 0.0).any():
            k = int(np.argmin(speeds))
            raise PlanFormatError(f"points[0].velocities[{k}].linear", tuple(self.goal_velocities[k]),
                                  "must be non-zero: a fixed-wing UAV cannot hover at its goal")
