"""Whether a UAV's odometry is fresh enough to plan from.

Fresh: stamped within ``max_odom_age_s`` of the planner's ROS time, either way. Older is
stale (the UAV is somewhere else by now); stamped further ahead means two clocks
disagree, and no age computed from them means anything.
"""
from __future__ import annotations

from typing import NamedTuple

from ..core.errors import InvalidInputError


class OdometryReport(NamedTuple):
    """The heartbeat's view of the odometry: ``fresh`` ids, ``stale`` texts (one per other id)."""

    fresh: list
    stale: list


def check_fresh(uid: str, odom, now_ns: int, max_age_s: float, why: str = "") -> None:
    """Raise InvalidInputError (field ``/<uid>/odom``) unless ``odom`` (with ``stamp_ns``)
    is fresh at ``now_ns`` (ns) within ``max_age_s`` (s); ``why`` ends each reason."""
    if odom is None:
        raise InvalidInputError(f"/{uid}/odom", None, f"no odometry received{why}: cannot plan from an "
                                                      "unknown state")
    age = (now_ns - odom.stamp_ns) * 1e-9
    if age > max_age_s:
        raise InvalidInputError(f"/{uid}/odom", f"{age:.3f} s old",
                                f"stale odometry (max_odom_age_s = {max_age_s:g}){why}")
    if age < -max_age_s:
        raise InvalidInputError(f"/{uid}/odom", f"{-age:.3f} s ahead",
                                f"stamped ahead of this planner's ROS time ({now_ns * 1e-9:.3f} s) by more than "
                                f"max_odom_age_s = {max_age_s:g}: the clocks disagree{why}")


def is_recent(odom, now_ns: int, max_age_s: float) -> bool:
    """``odom`` exists and is at most ``max_age_s`` old (stamps ahead count as recent)."""
    return odom is not None and (now_ns - odom.stamp_ns) * 1e-9 <= max_age_s


def odometry_report(uav_ids, odometry: dict, now_ns: int, max_age_s: float) -> OdometryReport:
    """Which UAVs have fresh odometry, for the heartbeat: each stale text is ``<id> <age> s``,
    ``<id> none``, ``... (ahead of this clock)`` or, before the first ROS time (``now_ns``
    <= 0 under ``use_sim_time``), ``<id> (no ROS time yet: no /clock received)``."""
    fresh, stale = [], []
    for u in uav_ids:
        odom = odometry.get(u)
        if odom is None:
            stale.append(f"{u} none")
        elif now_ns <= 0:
            # Without a clock every early stamp would look fresh, and a client that waits
            # for fresh odometry would send a trigger the planner must refuse.
            stale.append(f"{u} (no ROS time yet: no /clock received)")
        elif now_ns - odom.stamp_ns > max_age_s * 1e9:
            stale.append(f"{u} {(now_ns - odom.stamp_ns) * 1e-9:.2f} s")
        elif odom.stamp_ns - now_ns > max_age_s * 1e9:
            stale.append(f"{u} {(now_ns - odom.stamp_ns) * 1e-9:.2f} s (ahead of this clock)")
        else:
            fresh.append(u)
    return OdometryReport(fresh, stale)
