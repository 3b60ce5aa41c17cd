r"""The tests' one independent reference: Bezier curves, flight state and controls
computed here from the definitions, without bcbs_ros.core.bernstein or .dynamics.

- Curves: the binomial sum p(tau) = sum_j C(n, j) tau^j (1 - tau)^(n - j) P_j, its
  tau-derivatives from the difference curves n (P_{j+1} - P_j) (:func:`bezier`), and in
  time, tau = t / T (:func:`curve_at_times`).
- Controls: Eq. (1) inverted as ERRATA item 1 writes it (:func:`inversion`),
  phi = atan2(v cos(gamma) psidot, v gammadot + g cos gamma),
  Q = M sqrt((v gammadot + g cos gamma)^2 + (v cos(gamma) psidot)^2) = L(alpha) + F_T sin(alpha),
  F_T cos(alpha) = M vdot + D(alpha) + M g sin(gamma),
  the last two solved together for (F_T, alpha) by a 2 x 2 Newton iteration (no small-angle
  approximation), gamma dot and psi dot from Eq. (4) with ERRATA items 2-3
  (:func:`flight_path_rates`).
- :func:`envelope_curve`: control points whose curve provably stays inside the speed
  and acceleration envelope (convex-hull property of the derivative curves), so that a
  follower must accept it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

#: Newton steps of the (F_T, alpha) system; it converges quadratically from the
#: drag-free estimate, so this is many more than needed.
NEWTON_STEPS = 30
#: Largest force residual of the (F_T, alpha) equations :func:`inversion` accepts, N.
RESIDUAL_TOL_N = 1e-8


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


class CurveState(NamedTuple):
    """Position m, velocity m/s and acceleration m/s^2, each (k, 3)."""

    p: np.ndarray
    v: np.ndarray
    a: np.ndarray


def curve_at_times(P, T: float, t) -> CurveState:
    """The curve with control points ``P`` (n+1, 3) flown in ``T`` s, at the times ``t``
    (k,) s from its start, 0 <= t <= T."""
    tau = np.atleast_1d(np.asarray(t, dtype=float)) / T
    return CurveState(bezier(P, tau), bezier(P, tau, 1) / T, bezier(P, tau, 2) / T**2)


def flight_path_rates(u, a):
    """(v, gamma, v dot, gamma dot, psi dot), each (k,), from velocity ``u`` (k, 3) m/s and
    acceleration ``a`` (k, 3) m/s^2: v = |u|, gamma = atan2(u_z, |u_xy|) and the time
    derivatives of v, gamma and psi = atan2(u_y, u_x)."""
    u, a = np.atleast_2d(u), np.atleast_2d(a)
    v = np.linalg.norm(u, axis=1)
    vh = np.hypot(u[:, 0], u[:, 1])
    vh_dot = (u[:, 0] * a[:, 0] + u[:, 1] * a[:, 1]) / vh
    gamma = np.arctan2(u[:, 2], vh)
    v_dot = np.einsum("ij,ij->i", u, a) / v
    gamma_dot = (a[:, 2] * vh - u[:, 2] * vh_dot) / v**2
    psi_dot = (u[:, 0] * a[:, 1] - u[:, 1] * a[:, 0]) / vh**2
    return v, gamma, v_dot, gamma_dot, psi_dot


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
    u = bezier(P, tau, 1) / T
    w = bezier(P, tau, 2) / T**2
    speed, gamma, thrust, alpha, phi, residual = _controls(u, w, vehicle)
    return Flight(speed, gamma, np.linalg.norm(w, axis=1), phi, thrust, alpha, residual)


def inversion(u, a, vehicle):
    """(thrust N, angle of attack rad, roll rad), each (k,), that make the point mass of
    Eq. (1) with ``vehicle``'s constants fly velocity ``u`` (k, 3) m/s with acceleration
    ``a`` (k, 3) m/s^2; lift upright, roll positive toward increasing heading. Raises
    ArithmeticError where the Newton iteration did not converge."""
    _, _, thrust, alpha, phi, residual = _controls(u, a, vehicle)
    if residual.max() > RESIDUAL_TOL_N:
        k = int(np.argmax(residual))
        raise ArithmeticError(f"Eq. (1) inversion did not converge at sample {k}: residual {residual[k]} N")
    return thrust, alpha, phi


def _controls(u, a, vh):
    """(speed, gamma, F_T, alpha, phi, residual), each (k,), of velocity u, acceleration a."""
    v, gamma, vdot, gammadot, psidot = flight_path_rates(u, a)
    g, M = vh.gravity_mps2, vh.mass_kg
    normal_up = v * gammadot + g * np.cos(gamma)
    normal_side = v * np.cos(gamma) * psidot
    phi = np.arctan2(normal_side, normal_up)
    Q = M * np.hypot(normal_up, normal_side)
    tangential = M * vdot + M * g * np.sin(gamma)
    thrust, alpha, residual = _thrust_and_alpha(0.5 * vh.air_density * v**2 * vh.wing_area_m2,
                                                tangential, Q, vh)
    return v, gamma, thrust, alpha, phi, residual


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


def envelope_curve(start, velocity, T: float, shape, vehicle, fraction: float = 0.9):
    """Control points (n+1, 3) of a curve from ``start`` (3,) m, that would fly
    ``velocity`` (3,) m/s straight for ``T`` s, bent by ``c * shape`` ((n+1, 3), first
    row ignored) with the largest c that keeps, by the convex-hull property of the
    derivative curves, |p dot - velocity| <= ``fraction`` * the distance of |velocity| to
    the nearer speed limit, and |p ddot| <= ``fraction`` * a_max, everywhere on the curve."""
    start, velocity = np.asarray(start, float), np.asarray(velocity, float)
    shape = np.array(shape, dtype=float)
    shape[0] = 0.0
    n = shape.shape[0] - 1
    speed = float(np.linalg.norm(velocity))
    room = min(speed - vehicle.v_min_mps, vehicle.v_max_mps - speed)
    if room <= 0.0:
        raise ValueError(f"|velocity| = {speed} m/s is not inside the speed limits")
    straight = start + np.outer(np.arange(n + 1) / n, velocity * T)
    dev_v = np.max(np.linalg.norm(n * np.diff(shape, axis=0) / T, axis=1))
    dev_a = np.max(np.linalg.norm(n * (n - 1) * np.diff(shape, 2, axis=0) / T**2, axis=1)) if n >= 2 else 0.0
    scale = min(fraction * room / dev_v if dev_v > 0 else np.inf,
                fraction * vehicle.a_max_mps2 / dev_a if dev_a > 0 else np.inf)
    return straight + scale * shape if np.isfinite(scale) else straight


def committed_positions(P, start_s: float, duration_s: float, circle, t) -> np.ndarray:
    """Where a UAV flying a committed plan is at the times ``t`` (k,) s, (k, 3) m: the first
    control point before ``start_s``, the binomial-sum curve (:func:`bezier`) on
    [start_s, start_s + duration_s], then the level circle ``circle`` (its ``center_m``,
    ``radius_m``, ``speed_mps``, ``direction``, ``phase0_rad``) flown at constant speed from
    the angle phase0: theta = phase0 + direction V s / R."""
    t = np.atleast_1d(np.asarray(t, dtype=float))
    tau = np.clip((t - start_s) / duration_s, 0.0, 1.0)
    out = bezier(P, tau)
    after = t > start_s + duration_s
    s = t[after] - (start_s + duration_s)
    theta = circle.phase0_rad + circle.direction * circle.speed_mps * s / circle.radius_m
    out[after] = np.asarray(circle.center_m) + circle.radius_m * np.stack(
        [np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=1)
    return out
