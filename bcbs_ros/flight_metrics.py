"""What a flown mission measured: separation, arrival and tracking, from recorded samples.

Used by the demo (``bcbs_ros.demo``) and by the multi-process tests, so that the figures
the demo prints and the bounds the tests assert come from one definition. numpy only.

The samples are duck-typed: an odometry sample has ``stamp_ns`` (int, ns of ROS time)
and ``position_m`` ((3,) m, ENU ``map``), e.g. :class:`bcbs_ros.ros.codec.OdometrySample`;
a setpoint also has ``extrapolate(t_ns) -> (position (3,), velocity (3,))``, e.g.
:class:`bcbs_ros.ros.codec.Setpoint`.
"""
from __future__ import annotations

import math

import numpy as np


def track(samples, t_from_ns=None, t_to_ns=None):
    """Samples as ``(t_ns (k,) int64, positions (k, 3) m)``, sorted by stamp, optionally
    cut to ``t_from_ns <= t <= t_to_ns``."""
    s = sorted(samples, key=lambda o: o.stamp_ns)
    t = np.array([o.stamp_ns for o in s], dtype=np.int64)
    p = np.array([o.position_m for o in s], dtype=float).reshape(-1, 3)
    keep = np.ones(len(t), bool)
    if t_from_ns is not None:
        keep &= t >= t_from_ns
    if t_to_ns is not None:
        keep &= t <= t_to_ns
    return t[keep], p[keep]


def min_separation(odometry: dict, t_from_ns: int, t_to_ns: int, step_ns: int = 200_000_000) -> float:
    """Smallest distance between any two UAVs, m, with each UAV's odometry interpolated
    linearly on the common grid ``t_from_ns, t_from_ns + step_ns, ... < t_to_ns``.

    ``odometry``: {uav_id: samples}. inf for an empty grid or fewer than two UAVs.
    """
    grid = np.arange(t_from_ns, t_to_ns, step_ns, dtype=np.int64)
    if grid.size == 0:
        return math.inf
    pos = []
    for samples in odometry.values():
        t, p = track(samples)
        pos.append(np.stack([np.interp(grid, t, p[:, i]) for i in range(3)], axis=1))
    return min((float(np.linalg.norm(pos[i] - pos[j], axis=1).min())
                for i in range(len(pos)) for j in range(i + 1, len(pos))), default=math.inf)


def closest_approach(samples, goal, t_from_ns: int, t_to_ns: int):
    """``(time s, distance m)`` of the closest approach to ``goal`` ((3,) m) of the
    polyline through the samples stamped in the window; ``(inf, inf)`` with fewer than
    two. A window, because a UAV loitering after its plan passes its goal again every
    circle."""
    t, p = track(samples, t_from_ns, t_to_ns)
    goal = np.asarray(goal, dtype=float)
    best = (math.inf, math.inf)
    for k in range(len(t) - 1):
        d = p[k + 1] - p[k]
        s = float(np.clip(np.dot(goal - p[k], d) / max(np.dot(d, d), 1e-12), 0.0, 1.0))
        dist = float(np.linalg.norm(p[k] + s * d - goal))
        if dist < best[1]:
            best = ((t[k] + s * (t[k + 1] - t[k])) * 1e-9, dist)
    return best


def tracking_error(setpoints, odometry, t_from_ns: int, t_to_ns: int) -> float:
    """Largest ``|commanded - flown|`` position, m, over the odometry stamped in the
    window: each sample against the newest setpoint at or before it, extrapolated to the
    sample's stamp (the follower publishes slower than the simulator). 0 if none pair."""
    sps = sorted(setpoints, key=lambda s: s.stamp_ns)
    stamps = np.array([s.stamp_ns for s in sps], dtype=np.int64)
    worst = 0.0
    for o in odometry:
        if not t_from_ns <= o.stamp_ns <= t_to_ns:
            continue
        k = int(np.searchsorted(stamps, o.stamp_ns, side="right")) - 1
        if k >= 0:
            p_cmd, _ = sps[k].extrapolate(o.stamp_ns)
            worst = max(worst, float(np.linalg.norm(p_cmd - o.position_m)))
    return worst
