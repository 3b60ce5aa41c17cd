"""An independent reference for the core tests: Bezier curves, flight state and controls
computed here from the definitions, without bcbs_ros.core.bernstein or .dynamics.

- Curves: the binomial sum p(tau) = sum_j C(n, j) tau^j (1 - tau)^(n - j) P_j, its
  tau-derivatives from the difference curves n (P_{j+1} - P_j).
- Controls: Eq. (1) inverted as ERRATA item 1 writes it,
  phi = atan2(v cos(gamma) psidot, v gammadot + g cos gamma),
  Q = M sqrt((v gammadot + g cos gamma)^2 + (v cos(gamma) psidot)^2) = L(alpha) + F_T sin(alpha),
  F_T cos(alpha) = M vdot + D(alpha) + M g sin(gamma),
  the last two solved together for (F_T, alpha) by a 2 x 2 Newton iteration (no small-angle
  approximation), gamma dot and psi dot from Eq. (4) with ERRATA items 2-3.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Newton steps of the (F_T, alpha) system; it converges quadratically from the
#: drag-free estimate, so this is many more than needed.
NEWTON_STEPS = 30


def bezier(P, tau, derivative: int = 0) -> np.ndarray:
    """Binomial-sum value of the curve (or its tau-derivative), shape (k, d).

    P : (n+1, d) control points; tau : (k,) in [0, 1].
    """
    P = np.asarray(P, dtype=float)
    for _ in range(derivative):
        # The derivative of a constant is the zero curve (of degree 0).
        P = (P.shape[0] - 1) * (P[1:] - P[:-1]) if P.shape[0] > 1 else np.zeros_like(P)
    n = P.shape[0] - 1
    t = np.asarray(tau, dtype=float)[:, None]
    weights = np.array([math.comb(n, j) for j in range(n + 1)], dtype=float)
    return (weights * _powers(t, n) * _powers(1.0 - t, n)[:, ::-1]) @ P


def _powers(t, n):
    """Columns t^0 .. t^n of a (k, 1) column, by repeated products."""
    out = np.ones((t.shape[0], n + 1))
    if n:
        out[:, 1:] = np.cumprod(np.broadcast_to(t, (t.shape[0], n)), axis=1)
    return out


@dataclass(frozen=True)
class Flight:
    """Flight variables at k samples, each ndarray (k,): speed m/s, gamma rad, |a| m/s^2,
    roll phi rad, thrust F_T N, angle of attack alpha rad, and the residual of the
    (F_T, alpha) equations, N."""

    speed: np.ndarray
    gamma: np.ndarray
    accel: np.ndarray
    phi: np.ndarray
    thrust: np.ndarray
    alpha: np.ndarray
    residual: np.ndarray


def flight(P, T: float, tau, vehicle) -> Flight:
    """Flight state and controls of the curve ``P`` (m) flown in ``T`` s, at ``tau``."""
    vh = vehicle
    u = bezier(P, tau, 1) / T
    w = bezier(P, tau, 2) / T**2
    v = np.linalg.norm(u, axis=1)
    v_h = np.hypot(u[:, 0], u[:, 1])
    gamma = np.arctan2(u[:, 2], v_h)
    vdot = np.sum(u * w, axis=1) / v
    # Eq. (4): gamma = asin(zdot / v) differentiated; psi = atan2(ydot, xdot) differentiated.
    gammadot = (w[:, 2] - u[:, 2] * vdot / v) / v_h
    psidot = (w[:, 1] * u[:, 0] - u[:, 1] * w[:, 0]) / v_h**2
    g, M = vh.gravity_mps2, vh.mass_kg
    normal_up = v * gammadot + g * np.cos(gamma)
    normal_side = v * np.cos(gamma) * psidot
    phi = np.arctan2(normal_side, normal_up)
    Q = M * np.hypot(normal_up, normal_side)
    tangential = M * vdot + M * g * np.sin(gamma)
    thrust, alpha, residual = _thrust_and_alpha(0.5 * vh.air_density * v**2 * vh.wing_area_m2,
                                                tangential, Q, vh)
    return Flight(v, gamma, np.linalg.norm(w, axis=1), phi, thrust, alpha, residual)


def _thrust_and_alpha(qS, tangential, Q, vh):
    """Solve F sin(a) + L(a) = Q and F cos(a) - D(a) = tangential for (F, a), vectorised."""
    cla, cd0, K = vh.cl_alpha, vh.cd0, vh.k_induced
    alpha = Q / (qS * cla)
    F = tangential + qS * cd0

    def residuals(F, alpha):
        lift = qS * cla * alpha
        drag = qS * (cd0 + K * (cla * alpha) ** 2)
        return F * np.sin(alpha) + lift - Q, F * np.cos(alpha) - drag - tangential

    for _ in range(NEWTON_STEPS):
        r1, r2 = residuals(F, alpha)
        # Jacobian [[dr1/dF, dr1/da], [dr2/dF, dr2/da]], inverted in closed form.
        a11, a12 = np.sin(alpha), F * np.cos(alpha) + qS * cla
        a21, a22 = np.cos(alpha), -F * np.sin(alpha) - 2.0 * qS * K * cla**2 * alpha
        det = a11 * a22 - a12 * a21
        F = F - (a22 * r1 - a12 * r2) / det
        alpha = alpha - (-a21 * r1 + a11 * r2) / det
    r1, r2 = residuals(F, alpha)
    return F, alpha, np.hypot(r1, r2)


def limit_margins(f: Flight, vehicle) -> dict:
    """Margin of each limit of Eq. (6) at every sample (>= 0 met), in the limit's unit."""
    vh = vehicle
    return {
        "speed_min": f.speed - vh.v_min_mps,
        "speed_max": vh.v_max_mps - f.speed,
        "accel_max": vh.a_max_mps2 - f.accel,
        "gamma_min": f.gamma - vh.gamma_min_rad,
        "gamma_max": vh.gamma_max_rad - f.gamma,
        "alpha_max": vh.alpha_max_rad - f.alpha,
        "alpha_min": f.alpha + vh.alpha_max_rad,
        "roll_max": vh.phi_max_rad - np.abs(f.phi),
        "thrust_min": f.thrust - vh.thrust_min_n,
        "thrust_max": vh.thrust_max_n - f.thrust,
    }


def min_pair_distance(control_points, tau) -> float:
    """Smallest distance between any two curves at the samples ``tau``, m."""
    return closest_pair(bezier(P, tau) for P in control_points)


def closest_pair(positions) -> float:
    """Smallest distance between any two of the sampled paths (each (k, 3), m), m."""
    pos = list(positions)
    return min(float(np.linalg.norm(pos[i] - pos[j], axis=1).min())
               for i in range(len(pos)) for j in range(i + 1, len(pos)))


#: Dense grid of the independent check, tau in [0, 1] (ten times verify's default).
DENSE_SAMPLES = 20001
#: How far past a limit the independent check lets a sample go, in the limit's unit: far
#: below anything flyable, above the round-off of the evaluation.
LIMIT_TOLERANCE = {
    "speed_min": 1e-5, "speed_max": 1e-5, "accel_max": 1e-5,            # m/s, m/s, m/s^2
    "gamma_min": 1e-6, "gamma_max": 1e-6, "alpha_max": 1e-6, "alpha_min": 1e-6,
    "roll_max": 1e-6,                                                    # rad
    "thrust_min": 1e-5, "thrust_max": 1e-5,                              # N
}


def assert_plan_within_limits(problem, T: float, control_points, samples: int = DENSE_SAMPLES) -> float:
    """Assert every limit of every UAV and E_d on a dense grid; returns the smallest pair
    distance found, m."""
    tau = np.linspace(0.0, 1.0, samples)
    for uav, P in zip(problem.uavs, control_points):
        f = flight(P, T, tau, uav.vehicle)
        assert f.residual.max() < 1e-8, "the (F_T, alpha) Newton iteration did not converge"
        for name, margin in limit_margins(f, uav.vehicle).items():
            worst = int(np.argmin(margin))
            assert margin[worst] >= -LIMIT_TOLERANCE[name], (uav.id, name, float(margin[worst]), tau[worst])
    closest = min_pair_distance(control_points, tau) if len(control_points) > 1 else math.inf
    assert closest >= problem.separation_m, closest
    return closest
