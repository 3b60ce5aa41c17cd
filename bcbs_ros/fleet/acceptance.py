"""Which plan each follower holds, as the followers report it on ``/diagnostics``.

A plan published is not a plan flown: a follower refuses a plan that arrives after its
epoch when taking it over would move its setpoint by more than ``late_plan_max_jump_m``,
or whose row its airframe cannot fly (its own vehicle limits), and those rules are each
follower's own, so some UAVs may fly the new plan and others the previous one - two
plans never certified against each other. The
planner reads the followers' statuses (``bcbs_follower/<uav_id>``, see
:mod:`bcbs_ros.ros.follower`) into a :class:`FleetAcceptance` to know it, report it, and plan the
next request from the plan each UAV really flies.

Pure Python (no rclpy): it takes the decoded statuses of
:func:`bcbs_ros.ros.codec.follower_statuses`. Plan stamps are integer nanoseconds of the
plan epoch (``header.stamp`` of ``/fleet/plan``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.plan import NS_PER_S

#: Refusals remembered per plan stamp, and plan stamps remembered (the newest few).
MAX_PLANS = 8


def stamp_text(ns) -> str:
    """A ROS time (ns) as the statuses carry it: seconds with 9 decimals, "" for None.
    :func:`stamp_ns_of` reads it back exactly."""
    return "" if ns is None else f"{ns * 1e-9:.9f}"


def stamp_ns_of(text: str):
    """A stamp key-value as the followers write it (seconds, 9 decimals) -> int ns, or
    None for an empty or unreadable value."""
    try:
        whole, _, frac = text.strip().partition(".")
        if not whole.isdigit() or (frac and not frac.isdigit()):
            return None
        return int(whole) * NS_PER_S + int((frac + "000000000")[:9])
    except (AttributeError, ValueError):
        return None


def follower_time_ns_of(plan_stamp_ns, time_into_plan_text: str):
    """A follower's ROS time when it sent a status, ns: the epoch of the plan it names
    (int ns) plus its ``time_into_plan_s`` text; None when it names no plan or the text is
    unreadable."""
    if plan_stamp_ns is None:
        return None
    try:
        t = float(time_into_plan_text)
    except (TypeError, ValueError):
        return None
    return plan_stamp_ns + int(round(t * 1e9)) if math.isfinite(t) else None


@dataclass(frozen=True)
class Refusal:
    """Follower ``uav_id`` refused the plan with epoch ``stamp_ns`` (ns) for ``reason``."""
    uav_id: str
    stamp_ns: int
    reason: str


def match_stamp(stamp_ns, known, tolerance_ns: int = 1000):
    """The stamp of ``known`` (iterable of int ns) nearest ``stamp_ns`` if within
    ``tolerance_ns``, else ``stamp_ns`` itself (None stays None).

    Stamps travel as text of seconds with 9 decimals formatted from a float: at wall-clock
    magnitudes (1.7e9 s) that is off by up to a few hundred ns, so an exact match fails.
    """
    if stamp_ns is None:
        return None
    best = min(known, key=lambda k: abs(k - stamp_ns), default=None)
    return best if best is not None and abs(best - stamp_ns) <= tolerance_ns else stamp_ns


class FleetAcceptance:
    """What every follower said about the plans: accepted, refused, flying.

    ``observe(uav_id, event, plan_stamp_ns, pending_stamp_ns, message, follower_time_ns)``
    takes one follower status: its event (``plan_accepted``, ``plan_refused`` or
    ``heartbeat``), its ``plan_stamp`` and ``pending_plan_stamp`` as int ns (None when
    empty; see :func:`stamp_ns_of` and :func:`match_stamp`), its message, and the
    follower's own ROS time when it sent it (``plan_stamp`` + ``time_into_plan_s``; None
    when it names no plan). A heartbeat names the plan flown and the one accepted and
    waiting for its epoch; an accepted or refused status names the plan in question.

    A follower whose heartbeat was sent after a plan's epoch and names neither that plan
    nor a newer one (flown or waiting) does not fly it, whether it refused it or never
    received it: :meth:`passed_over`. Its refusal can come later than its heartbeats (on a
    lossy link, seconds after the other followers' answers), and the heartbeat already tells.
    """

    def __init__(self):
        self._refused: dict[int, dict] = {}
        self._newest_held: dict[str, int] = {}
        self._clock_of: dict[str, int] = {}  # latest follower ROS time a heartbeat showed, ns

    def observe(self, uav_id: str, event: str, plan_stamp_ns, pending_stamp_ns=None,
                message: str = "", follower_time_ns=None) -> Refusal | None:
        """Record one status; returns the :class:`Refusal` if it is a new one, else None.

        A refusal counts only for a plan newer than the newest one this follower holds:
        a follower that refuses an unreadable message names the plan it flies, and one
        that refuses an older plan keeps a newer one.
        """
        if event == "plan_accepted" and plan_stamp_ns is not None:
            self._hold(uav_id, plan_stamp_ns)
            self._refused.get(plan_stamp_ns, {}).pop(uav_id, None)
        elif event == "plan_refused":
            stamp = plan_stamp_ns
            if stamp is None or stamp <= self._newest_held.get(uav_id, -1):
                return None
            refusals = self._remember(self._refused, stamp)
            if uav_id in refusals:
                return None
            refusals[uav_id] = Refusal(uav_id, stamp, message)
            return refusals[uav_id]
        elif event == "heartbeat":
            for held in (plan_stamp_ns, pending_stamp_ns):
                if held is not None:
                    self._hold(uav_id, held)
            if follower_time_ns is not None and follower_time_ns > self._clock_of.get(uav_id, -1):
                self._clock_of[uav_id] = follower_time_ns
        return None

    def passed_over(self, uav_id: str, stamp_ns: int) -> bool:
        """Whether ``uav_id``'s heartbeats show it past the plan with epoch ``stamp_ns``
        without it: sent after that epoch, naming neither it nor a newer plan."""
        return self._clock_of.get(uav_id, -1) > stamp_ns and self._newest_held.get(uav_id, -1) < stamp_ns

    def refusals(self, stamp_ns: int) -> dict:
        """{uav_id: Refusal} of the plan with epoch ``stamp_ns``."""
        return dict(self._refused.get(stamp_ns, {}))

    def refused(self, uav_id: str, stamp_ns: int) -> bool:
        """Whether ``uav_id`` refused the plan with epoch ``stamp_ns`` (and holds none newer)."""
        return uav_id in self._refused.get(stamp_ns, ())

    def newest_held(self, uav_id: str):
        """Epoch (ns) of the newest plan ``uav_id`` said it flies or will fly, or None."""
        return self._newest_held.get(uav_id)

    def _hold(self, uav_id: str, stamp_ns: int) -> None:
        if stamp_ns > self._newest_held.get(uav_id, -1):
            self._newest_held[uav_id] = stamp_ns

    @staticmethod
    def _remember(table: dict, stamp_ns: int) -> dict:
        if stamp_ns not in table:
            table[stamp_ns] = {}
            for old in sorted(table)[:-MAX_PLANS]:
                del table[old]
        return table[stamp_ns]
