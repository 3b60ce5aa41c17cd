"""Judging a collocation solution between its nodes, as BCBS is judged.

On a dense grid: the limits of Eq. (6) on the state and control interpolants and, as
:mod:`bcbs_ros.core.verify` judges a BCBS curve, on the position polynomial; the defects
between the polynomials and Eq. (1); the pairwise separation between nodes; and the end
error of flying the interpolated controls open loop.
"""
from __future__ import annotations

import math

import numpy as np

from bcbs_ros.core import dynamics
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.problem import Problem
from bcbs_ros.core.result import ConstraintCheck
from bcbs_ros.core.verify import CONSTRAINT_NAMES, CONSTRAINTS, VERIFY_RTOL, constraint_margins

from .results import SEPARATION_TOL_M, CollocationReport, CollocationResult

__all__ = ["DEFAULT_DENSE_SAMPLES", "INTEGRATION_STEPS", "verify_collocation"]

#: Dense verification grid in tau (at least 2000).
DEFAULT_DENSE_SAMPLES = 4000


def _rhs_and_accel(X: np.ndarray, U: np.ndarray, veh):
    """Eq. (1)-(2) at k states: X (k, 6), U (k, 3) -> (f (k, 6), |p_ddot| (k,) m/s^2)."""
    f = dynamics.point_mass_rhs(X.T, U[:, 0], U[:, 1], U[:, 2], veh).T
    v, gam = X[:, 3], X[:, 4]
    accel = np.sqrt(f[:, 3] ** 2 + (v * f[:, 4]) ** 2 + (v * np.cos(gam) * f[:, 5]) ** 2)
    return f, accel


def _interpolant_margins(veh, X: np.ndarray, U: np.ndarray, accel: np.ndarray) -> np.ndarray:
    """Margins (k, 10) in the order of ``verify.CONSTRAINTS`` for states and controls."""
    v, gam, thrust, alpha, phi = X[:, 3], X[:, 4], U[:, 0], U[:, 1], U[:, 2]
    return np.stack((
        v - veh.v_min_mps, veh.v_max_mps - v, veh.a_max_mps2 - accel,
        gam - veh.gamma_min_rad, veh.gamma_max_rad - gam,
        veh.alpha_max_rad - alpha, alpha + veh.alpha_max_rad,
        veh.phi_max_rad - np.abs(phi), thrust - veh.thrust_min_n, veh.thrust_max_n - thrust,
    ), axis=1)


def _checks(margins, limits, t, ids) -> tuple:
    """ConstraintCheck per constraint, worst over UAVs; margins (N, k, 10), limits (N, 10)."""
    out = []
    for c, (name, unit) in enumerate(CONSTRAINTS):
        m = np.where(np.isfinite(margins[:, :, c]), margins[:, :, c], -np.inf)
        i, q = np.unravel_index(int(np.argmin(m)), m.shape)
        limit = float(limits[i, c])
        worst = float(m[i, q])
        value = limit + worst if name.endswith("_min") else limit - worst
        out.append(ConstraintCheck(name, unit, limit, value, worst, ids[i], float(t[q])))
    return tuple(out)


def _within_tolerance(check: ConstraintCheck, vehicle_scales: dict) -> bool:
    """The check's margin within ``verify``'s relative tolerance of its scale."""
    return check.margin >= -VERIFY_RTOL * vehicle_scales[check.name]


def _scales(veh) -> dict:
    """The tolerance scale of each constraint, as in ``verify.constraint_margins``."""
    _, _, scales = constraint_margins(veh, np.array([[veh.v_min_mps, 0.0, 0.0]]), np.zeros((1, 3)))
    return dict(zip(CONSTRAINT_NAMES, map(float, scales)))


def _separation(problem, result, t, kin):
    """(node min, dense min, sampled lower bound, closest pair, its t, violations) of the pairs, m and s."""
    ids = result.uav_ids
    if len(ids) < 2:
        return math.inf, math.inf, math.inf, None, float("nan"), ()
    node_min, dense_min, lower = math.inf, math.inf, math.inf
    pair, t_min, violations = None, float("nan"), []
    h = t[1] - t[0]
    E = problem.separation_m
    for i in range(len(ids)):
        for j in range(i + 1, len(ids)):
            ti, tj = result.trajectories[i], result.trajectories[j]
            tn = ti.node_times_s
            dn = np.linalg.norm(ti.kinematics(tn)[0] - tj.kinematics(tn)[0], axis=1)
            node_min = min(node_min, float(dn.min()))
            d = np.linalg.norm(kin[i][0] - kin[j][0], axis=1)
            k = int(np.argmin(d))
            if d[k] < dense_min:
                dense_min, pair, t_min = float(d[k]), (ids[i], ids[j]), float(t[k])
            # |d'| <= |p_i' - p_j'|; between two samples d >= (d_k + d_{k+1} - vrel h) / 2.
            # vrel is itself sampled (5 % allowance), so this is a sampled bound only.
            vrel = 1.05 * float(np.max(np.linalg.norm(kin[i][1] - kin[j][1], axis=1)))
            lower = min(lower, float(np.min(0.5 * (d[:-1] + d[1:] - vrel * h))))
            below = d < E - SEPARATION_TOL_M
            if below.any():
                edges = np.flatnonzero(np.diff(np.concatenate(([0], below.astype(int), [0]))))
                for a, b in zip(edges[::2], edges[1::2]):
                    q = a + int(np.argmin(d[a:b]))
                    violations.append(((ids[i], ids[j]), float(t[a]), float(t[b - 1]),
                                       float(t[q]), float(d[q])))
    return node_min, dense_min, lower, pair, t_min, tuple(violations)



#: RK4 steps of the open-loop check: enough that the end error does not depend on the
#: step count at the scale it is read (tens of metres: the open-loop flight amplifies
#: every difference, so the figure is a diagnostic, not a precise number).
INTEGRATION_STEPS = 4000


def _integrate_end_error(problem, result, steps: int = INTEGRATION_STEPS) -> float:
    """Open-loop Eq. (1) with the interpolated controls from the start state: end error, m.

    Classical RK4 on a fixed grid, so that the controls at every stage time are evaluated
    in one vectorised call before the loop; UAVs with the same vehicle step together.
    """
    h = result.T_s / steps
    stage_t = np.arange(2 * steps + 1) * (0.5 * h)  # t_k and the midpoints
    groups: dict = {}
    for k, u in enumerate(problem.uavs):
        groups.setdefault(u.vehicle, []).append(k)
    worst = 0.0
    for veh, members in groups.items():
        U = np.stack([result.trajectories[k].control(stage_t) for k in members], axis=2)  # (2s+1, 3, g)
        x = np.stack([result.trajectories[k].states[0] for k in members], axis=1)  # (6, g)
        for q in range(steps):
            a, b, c = U[2 * q], U[2 * q + 1], U[2 * q + 2]
            k1 = dynamics.point_mass_rhs(x, *a, veh)
            k2 = dynamics.point_mass_rhs(x + 0.5 * h * k1, *b, veh)
            k3 = dynamics.point_mass_rhs(x + 0.5 * h * k2, *b, veh)
            k4 = dynamics.point_mass_rhs(x + h * k3, *c, veh)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        goals = np.stack([problem.uavs[k].goal.position for k in members], axis=1)
        worst = max(worst, float(np.max(np.linalg.norm(x[:3] - goals, axis=0))))
    return worst


def verify_collocation(result: CollocationResult, problem: Problem, *,
                       samples: int = DEFAULT_DENSE_SAMPLES, integrate: bool = True,
                       integration_steps: int = INTEGRATION_STEPS) -> CollocationReport:
    """Judge a collocation solution between its nodes (the treatment BCBS gets).

    On ``samples`` uniformly spaced t in [0, T]: every limit of Eq. (6) on the state and
    control interpolants (``accel_max`` from Eq. (1) with them), the same limits judged
    exactly as :mod:`bcbs_ros.core.verify` judges a BCBS curve (the position polynomial's
    p', p'' through ``dynamics.invert``), the defects between the position/state
    polynomials and Eq. (1), the pairwise separation (node minimum against the dense
    minimum, and the intervals where the dense separation is below E_d), and the end
    error of integrating Eq. (1) open loop with the interpolated controls.

    Constraint names and tolerances are those of :mod:`bcbs_ros.core.verify`.
    ``integrate=False`` skips the integration (``integration_end_error_m`` is nan);
    ``integration_steps`` is its number of RK4 steps.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2000:
        raise InvalidInputError("samples", samples, "must be an integer >= 2000")
    t = np.linspace(0.0, result.T_s, int(samples))
    interp, kinematic, limits, kin = [], [], [], []
    pos_defect = 0.0
    state_defect = np.zeros(6)
    for u, tr in zip(problem.uavs, result.trajectories):
        X, U = tr.state(t), tr.control(t)
        f, accel = _rhs_and_accel(X, U, u.vehicle)
        interp.append(_interpolant_margins(u.vehicle, X, U, accel))
        k = tr.kinematics(t)
        kin.append(k)
        m, lim, _ = constraint_margins(u.vehicle, k[1], k[2])
        kinematic.append(m)
        limits.append(lim)
        pos_defect = max(pos_defect, float(np.max(np.linalg.norm(k[1] - f[:, :3], axis=1))))
        state_defect = np.maximum(state_defect, np.max(np.abs(tr.state_rate(t) - f), axis=0))
    limits = np.stack(limits)
    checks = _checks(np.stack(interp), limits, t, result.uav_ids)
    kin_checks = _checks(np.stack(kinematic), limits, t, result.uav_ids)
    scales = {u.id: _scales(u.vehicle) for u in problem.uavs}
    path_ok = all(_within_tolerance(c, scales[c.uav_id]) for c in checks)
    sep = _separation(problem, result, t, kin)
    return CollocationReport(
        samples_per_uav=int(samples), constraints=checks, kinematic_constraints=kin_checks,
        path_ok=path_ok,
        separation_m=problem.separation_m, node_min_separation_m=sep[0],
        dense_min_separation_m=sep[1], dense_lower_bound_m=sep[2], pair=sep[3], t_s=sep[4],
        separation_violations=sep[5], max_position_defect_mps=pos_defect,
        max_state_defect=dict(zip(("x_mps", "y_mps", "z_mps", "v_mps2", "gamma_radps", "psi_radps"),
                                  map(float, state_defect))),
        integration_end_error_m=_integrate_end_error(problem, result, integration_steps)
        if integrate else float("nan"))
