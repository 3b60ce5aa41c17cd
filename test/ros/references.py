r"""Independent references of the tests, written apart from ``bcbs_ros.core``.

- :func:`bezier`: a curve and its first two derivatives from the Bernstein sums
  :math:`p(\tau) = \sum_j \binom{n}{j}(1-\tau)^{n-j}\tau^j P_j`, :math:`\tau = t / T`.
- :func:`inversion`: the controls of Eq. (1) (ERRATA item 1) from a velocity and an
  acceleration, by way of the flight-path quantities, solved with ``scipy.optimize.fsolve``:

  .. math::

      \phi = \operatorname{atan2}(v\cos\gamma\,\dot\psi,\ v\dot\gamma + g\cos\gamma),\quad
      M\sqrt{(v\dot\gamma + g\cos\gamma)^2 + (v\cos\gamma\,\dot\psi)^2} = L(\alpha) + F_T\sin\alpha,

      F_T\cos\alpha = M\dot v + D(\alpha) + Mg\sin\gamma,

  with :math:`L = \tfrac12\rho v^2 S C_L`, :math:`D = \tfrac12\rho v^2 S (C_{D0} + K C_L^2)`,
  :math:`C_L = C_{L\alpha}\alpha`.
- :func:`envelope_curve`: control points whose curve provably stays inside the speed
  and acceleration envelope (convex-hull property of the derivative curves), so that a
  follower must accept it.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import fsolve

#: fsolve's relative tolerance on (alpha, F_T), and the largest force residual of Eq. (1)
#: accepted as converged, N (fsolve may stop at machine precision saying it progresses
#: no more: the residual decides).
FSOLVE_XTOL = 1e-12
RESIDUAL_TOL_N = 1e-9


def bezier(P, T: float, t):
    """Position (m), velocity (m/s) and acceleration (m/s^2), each (k, 3), of the
    Bezier curve with control points ``P`` (n+1, 3), n >= 2, flown in ``T`` s, at the
    times ``t`` (k,) s from its start, 0 <= t <= T."""
    P = np.asarray(P, dtype=float)
    n = P.shape[0] - 1
    tau = np.atleast_1d(np.asarray(t, dtype=float)) / T

    def bernstein_sum(Q):
        m = Q.shape[0] - 1
        weights = np.stack([math.comb(m, j) * (1.0 - tau) ** (m - j) * tau**j for j in range(m + 1)], axis=1)
        return weights @ Q

    d1 = n * np.diff(P, axis=0) / T
    d2 = (n - 1) * np.diff(d1, axis=0) / T
    return bernstein_sum(P), bernstein_sum(d1), bernstein_sum(d2)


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


def inversion(u, a, vehicle):
    """(thrust N, angle of attack rad, roll rad), each (k,), that make the point mass of
    Eq. (1) with ``vehicle``'s constants fly velocity ``u`` (k, 3) with acceleration
    ``a`` (k, 3); lift upright, roll positive toward increasing heading."""
    M, g = vehicle.mass_kg, vehicle.gravity_mps2
    v, gamma, v_dot, gamma_dot, psi_dot = flight_path_rates(u, a)
    normal_up = v * gamma_dot + g * np.cos(gamma)
    normal_side = v * np.cos(gamma) * psi_dot
    phi = np.arctan2(normal_side, normal_up)
    Q = M * np.hypot(normal_up, normal_side)
    tangential = M * v_dot + M * g * np.sin(gamma)
    thrust, alpha = np.empty_like(v), np.empty_like(v)
    for k in range(v.size):
        qS = 0.5 * vehicle.air_density * v[k] ** 2 * vehicle.wing_area_m2

        def residual(x, k=k, qS=qS):
            al, F = x
            CL = vehicle.cl_alpha * al
            return [F * math.cos(al) - tangential[k] - qS * (vehicle.cd0 + vehicle.k_induced * CL * CL),
                    qS * CL + F * math.sin(al) - Q[k]]

        start = [Q[k] / (qS * vehicle.cl_alpha), tangential[k] + qS * vehicle.cd0]
        (alpha[k], thrust[k]), _, _, msg = fsolve(residual, start, xtol=FSOLVE_XTOL, full_output=True)
        if np.max(np.abs(residual((alpha[k], thrust[k])))) > RESIDUAL_TOL_N:
            raise ArithmeticError(f"Eq. (1) inversion did not converge at sample {k}: {msg}")
    return thrust, alpha, phi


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
