"""Which plans ``/fleet/plan``'s writer history must hold, so a late follower gets its own.

After a named replan, plans of different epochs are in force at once, and a follower that
starts (or restarts) late needs the newest plan naming its UAV, which need not be the
newest message. The planner's writer is transient-local with a history of ``depth``
messages (:func:`bcbs_ros.ros.qos.plan_writer`), replayed oldest first to a late reader.
:class:`LatchedPlans` mirrors that history and says, before each publication (a new plan,
or a repeat of it), which plans in force would no longer be in it afterwards: the planner
re-publishes those first, each restricted to the UAVs it is in force for
(:func:`bcbs_ros.fleet.history.in_force`), so that no follower holding a newer plan is
sent an older plan naming it, and the newest plan stays the last message (a depth-1
reader still gets it). A follower that holds the restricted plan's epoch and row ignores
it as a re-publication (``docs/planner.md``).
"""
from __future__ import annotations

from collections import deque

from ..core.plan import FleetPlan


class LatchedPlans:
    """The (epoch ns, ids) of the last ``depth`` messages this writer published, oldest first.

    With ``depth`` above the number of UAVs, the plans in force (at most one per UAV) and
    the message being published all fit; a smaller depth keeps the newest of them only.
    """

    def __init__(self, depth: int):
        self.depth = int(depth)
        self._sent = deque(maxlen=self.depth)

    def to_republish(self, newest: FleetPlan, in_force) -> list:
        """The plans of ``in_force`` (FleetPlans, oldest first, from
        :func:`bcbs_ros.fleet.history.in_force`) to publish before ``newest``: none when
        every one of them is still covered once ``newest`` is appended (a message of its
        epoch naming all its UAVs among the last ``depth``), else all the others, so
        that the last messages are exactly the plans in force."""
        others = [p for p in in_force if p.stamp_ns != newest.stamp_ns]
        window = list(self._sent)[-(self.depth - 1):] if self.depth > 1 else []

        def covered(plan):
            return any(stamp == plan.stamp_ns and set(plan.uav_ids) <= ids for stamp, ids in window)
        return [] if all(covered(p) for p in others) else others

    def sent(self, plan: FleetPlan) -> None:
        """``plan`` was published (the oldest message leaves a full history)."""
        self._sent.append((plan.stamp_ns, frozenset(plan.uav_ids)))
