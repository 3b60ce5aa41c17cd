"""Shared inputs of the fleet tests: odometry records, plans, and a Request."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.trigger import ReplanRequest
from bcbs_ros.fleet.requests import Request

T0_NS = 1_000 * 10**9


@dataclass(frozen=True)
class Odom:
    """An odometry sample as the planner reads it (codec.OdometrySample's fields)."""

    stamp_ns: int
    position_m: np.ndarray
    velocity_mps: np.ndarray


def odom(stamp_ns, p, v):
    return Odom(int(stamp_ns), np.asarray(p, dtype=float), np.asarray(v, dtype=float))


def line_plan(ids=("uav1", "uav2"), stamp_ns=T0_NS, T=60.0, speed=25.0, spacing=1000.0, n=5):
    """Each UAV k flies level and east from (0, k spacing, 3000) at ``speed``: P_j = start + j speed T / n."""
    rows = [np.array([[j * speed * T / n, k * spacing, 3000.0] for j in range(n + 1)]) for k in range(len(ids))]
    return make_plan(stamp_ns, ids, rows, T)


def trigger(ids, goals=None, velocities=None, stamp_ns=0):
    goals = np.asarray(goals if goals is not None else [[5000.0, 1000.0 * k, 3000.0] for k in range(len(ids))])
    velocities = np.asarray(velocities if velocities is not None else [[25.0, 0.0, 0.0]] * len(ids))
    return ReplanRequest(stamp_ns, tuple(ids), goals, velocities)


def request(seq=1, t0_ns=T0_NS, trig=None, now_ns=None, odometry=None, values=None, **kw):
    return Request(seq, f"{seq}.000000000", trig if trig is not None else trigger(("uav1",)),
                   now_ns if now_ns is not None else t0_ns - 2 * 10**9, t0_ns, odometry or {}, values or {}, **kw)
