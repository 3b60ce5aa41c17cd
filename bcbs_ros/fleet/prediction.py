"""Where each UAV will be at a new plan's epoch t0, and the solver's start from the old plan.

A UAV is predicted from the plan it flies (its curve, or its loiter circle after the
plan's end: :meth:`bcbs_ros.core.plan.FleetPlan.state_at`) when its odometry agrees with
that plan within ``max_plan_deviation_m``; otherwise, and when it flies no plan, from its
odometry by straight flight, p(t0) = p_odom + v_odom (t0 - t_odom). Velocities here are
ground velocities (odometry's, the curve's p'); :mod:`.goals` converts them with the wind.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..core.errors import BcbsError
from ..core.plan import FleetPlan
from ..core.vehicle import Vehicle
from ..core.wind import wind_vector


@dataclass(frozen=True)
class Prediction:
    """A UAV's predicted state at t0.

    Attributes
    ----------
    position_m, velocity_mps : ndarray (3,), ENU m and m/s (ground velocity).
    source : ``"plan"``, ``"odometry"`` or ``"odometry (<d> m off its plan)"``.
    plan : the plan it came from, or None (from odometry).
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    source: str
    plan: FleetPlan | None


def predict(uid: str, odom, t0_ns: int, plan_then: FleetPlan | None, plan_now: FleetPlan | None,
            vehicle: Vehicle, max_dev_m: float) -> Prediction:
    """The state of ``uid`` at ``t0_ns``.

    Parameters
    ----------
    odom : its odometry sample (``stamp_ns``, ``position_m`` (3,), ``velocity_mps`` (3,)).
    plan_then, plan_now : the plan it flies at t0 and at the odometry's stamp (or None).
    vehicle : its airframe (the loiter circle after a plan's end).
    max_dev_m : largest distance between odometry and plan at which the plan is trusted, m.
    """
    if plan_then is not None:
        if plan_now is not None:
            p_plan = plan_now.state_at(uid, odom.stamp_ns, vehicle).position_m
            dev = float(np.linalg.norm(p_plan - odom.position_m))
        else:
            # No plan in force yet at the odometry's stamp (a trigger between a plan's
            # publication and its epoch): the UAV holds straight flight until then, so
            # that is where the plan must start.
            dt = (plan_then.stamp_ns - odom.stamp_ns) * 1e-9
            p_hold = odom.position_m + odom.velocity_mps * dt
            dev = float(np.linalg.norm(plan_then.control_points_of(uid)[0] - p_hold))
        if dev <= max_dev_m:
            state = plan_then.state_at(uid, t0_ns, vehicle)
            return Prediction(state.position_m, state.velocity_mps, "plan", plan_then)
        source = f"odometry ({dev:.1f} m off its plan)"
    else:
        source = "odometry"
    dt = (t0_ns - odom.stamp_ns) * 1e-9
    return Prediction(odom.position_m + odom.velocity_mps * dt, odom.velocity_mps.copy(), source, None)


class WarmStart(NamedTuple):
    """The solver's start from the rest of a plan (the ``warm_start`` argument of
    :func:`bcbs_ros.core.solver.solve`): ``duration_s``, T left (s), and ``rows``, per UAV
    of the problem its control points (n+1, 3) after t0, or None."""

    duration_s: float
    rows: list


def warm_start(specs, plans, t0_ns: int, wind_mps=None) -> WarmStart | None:
    """The rest after t0 (:meth:`bcbs_ros.core.plan.FleetPlan.restart_at`) of the plan most
    of the fleet flies, for every UAV predicted from that plan that keeps its goal.

    Parameters
    ----------
    specs : the problem's UavSpecs (``id``, ``degree`` per axis, ``goal``, air-relative).
    plans : per spec, the plan its start came from, or None.
    wind_mps : the problem's wind (3,) m/s (None: still air).

    None when t0 is not inside that plan, the plan was made for another wind (its curves
    end at other ground velocities), or no UAV qualifies.
    """
    stamps = [p.stamp_ns for p in plans if p is not None]
    if not stamps:
        return None
    stamp = max(set(stamps), key=stamps.count)
    plan = next(p for p in plans if p is not None and p.stamp_ns == stamp)
    wind = wind_vector(wind_mps)
    if not np.allclose(plan.wind_mps, wind, rtol=0.0, atol=1e-9):
        return None
    tau0 = plan.time_into_plan_s(t0_ns) / plan.duration_s
    if not 0.0 < tau0 < 1.0:
        return None
    try:
        rest = plan.restart_at(t0_ns)
    except BcbsError:  # less than the shortest plan left
        return None
    rows = []
    for spec, used in zip(specs, plans):
        row = None
        if used is not None and used.stamp_ns == stamp and spec.degree == (plan.degree,) * 3:
            goal_p, goal_v = plan.final_state(spec.id)
            if np.allclose(goal_p, spec.goal.position, atol=1e-6) \
                    and np.allclose(goal_v - wind, spec.goal.velocity, atol=1e-6):
                row = rest.control_points_of(spec.id)
        rows.append(row)
    if all(r is None for r in rows):
        return None
    return WarmStart(rest.duration_s, rows)
