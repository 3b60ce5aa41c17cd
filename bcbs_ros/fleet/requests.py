"""The planner's request queue: at most one request waits, and the latest wins.

A trigger that arrives while another waits replaces it (the replaced one is answered
``superseded``); one that arrives during a solve waits for it: the solve in progress is
never abandoned, since its plan may already be the one the operator wants and a storm of
triggers must not starve every solve. Epochs strictly increase, by at least
:data:`EPOCH_STEP_NS`, over every plan published and the request being solved: two
triggers within one ``/clock`` tick (or while a simulated clock stalls) would otherwise
get one epoch, and the followers refuse a second plan with the stamp of the one they hold.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from ..core.plan import FleetPlan
from ..core.trigger import ReplanRequest

#: Smallest gap between the epochs of two requests, ns (1 ms: distinct in every
#: ``plan_stamp`` text, whose 9 decimals of a float keep 0.2 us at ROS wall time).
EPOCH_STEP_NS = 1_000_000


@dataclass(frozen=True)
class Request:
    """A validated trigger waiting for the worker, or a rejoin the planner made itself.

    Attributes
    ----------
    seq : the planner's count of the trigger (from 1); for a rejoin, the trigger it follows.
    tag : the trigger's header stamp text, s, echoed as ``trigger_stamp`` ("" for a rejoin).
    trigger : the :class:`bcbs_ros.core.trigger.ReplanRequest` (a rejoin's: the refused plan's goals).
    now_ns, t0_ns : ROS time at arrival and the plan epoch, ns.
    odometry : {id: odometry sample or None} for every id of ``uav_ids``, at arrival.
    values : the planner's parameter values at arrival.
    attempt : rejoin attempts before this one.
    rejoin_target : the refused plan whose goals a rejoin flies to (None: a trigger).
    received : monotonic time of arrival, s (for ``handling_ms``).
    """

    seq: int
    tag: str
    trigger: ReplanRequest
    now_ns: int
    t0_ns: int
    # Snapshots, left out of the repr (every parameter, every UAV's odometry).
    odometry: dict = field(repr=False)
    values: dict = field(repr=False)
    attempt: int = 0
    rejoin_target: FleetPlan | None = None
    received: float = field(default_factory=time.monotonic)

    @property
    def rejoin(self) -> bool:
        return self.rejoin_target is not None

    @property
    def label(self) -> str:
        return f"rejoin after trigger {self.seq}" if self.rejoin else f"trigger {self.seq}"

    @property
    def answers(self) -> dict:
        """The ``trigger`` key-value its answers carry (``seq``; None for a rejoin, which
        answers no trigger of the operator's) and ``rejoin_of``."""
        return {"seq": None if self.rejoin else self.seq, "rejoin_of": self.seq if self.rejoin else ""}


class RequestQueue:
    """The request waiting (at most one) and the one being solved."""

    def __init__(self):
        self.waiting: Request | None = None
        self.solving: Request | None = None

    @property
    def busy(self) -> bool:
        """A request is solved or waits."""
        return self.solving is not None or self.waiting is not None

    def next_epoch(self, now_ns: int, start_delay_s: float, newest_stamp_ns: int | None) -> int:
        """t0 = now + start_delay_s, and at least EPOCH_STEP_NS after the newest plan's
        epoch and the epoch of the request being solved, ns."""
        t0 = now_ns + int(round(start_delay_s * 1e9))
        earlier = [] if newest_stamp_ns is None else [newest_stamp_ns]
        if self.solving is not None:
            earlier.append(self.solving.t0_ns)
        return max([t0] + [e + EPOCH_STEP_NS for e in earlier])

    def put(self, request: Request) -> Request | None:
        """Make ``request`` the waiting one; returns the one it replaced (to answer
        ``superseded``), or None."""
        replaced, self.waiting = self.waiting, request
        return replaced

    def put_if_none_waits(self, request: Request) -> bool:
        """Make ``request`` the waiting one unless one already waits (a rejoin yields to a
        trigger: the trigger replans the whole fleet anyway); True if it was queued."""
        if self.waiting is not None:
            return False
        self.waiting = request
        return True

    def take(self) -> Request | None:
        """The waiting request, now the one being solved (None if none waits)."""
        request, self.waiting = self.waiting, None
        if request is not None:
            self.solving = request
        return request

    def done(self) -> None:
        """The solve in progress ended (published or not)."""
        self.solving = None
