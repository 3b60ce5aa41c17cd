r"""Point-mass fixed-wing dynamics (paper Eq. (1)-(2)) and its exact inversion.

Forward model, state ``s = (x, y, z, v, gamma, psi)``, controls ``(F_T, alpha, phi)``:

.. math::

    \dot x = v\cos\gamma\cos\psi,\quad \dot y = v\cos\gamma\sin\psi,\quad \dot z = v\sin\gamma

    M\dot v = F_T\cos\alpha - D - Mg\sin\gamma

    Mv\dot\gamma = (L + F_T\sin\alpha)\cos\phi - Mg\cos\gamma

    Mv\cos\gamma\,\dot\psi = (L + F_T\sin\alpha)\sin\phi

with :math:`L = \bar q S C_{L\alpha}\alpha`, :math:`D = \bar q S (C_{D0} + K C_{L\alpha}^2\alpha^2)`,
:math:`\bar q = \rho v^2/2`.

Inversion (ERRATA item 1; the paper's Eq. (5) is wrong as printed). From the inertial
velocity ``u`` and acceleration ``w`` along a curve, with the specific force demand
``h = w + g e_z``:

* :math:`c_1 = v\dot\gamma + g\cos\gamma = (h_z v^2 - u_z\,u\cdot h)/(v\,v_h)` and
  :math:`c_2 = v\cos\gamma\,\dot\psi = (u_x w_y - u_y w_x)/v_h`, :math:`v_h = \sqrt{u_x^2+u_y^2}`;
* :math:`\phi = \operatorname{atan2}(c_2, c_1)` and :math:`Q = M\sqrt{c_1^2+c_2^2} = L(\alpha) + F_T\sin\alpha`;
* :math:`P = M\,u\cdot h / v = M\dot v + Mg\sin\gamma = F_T\cos\alpha - D(\alpha)`.

Eliminating F_T gives one equation in alpha,
:math:`f(\alpha) = L(\alpha) + (P + D(\alpha))\tan\alpha - Q = 0`, solved here *exactly* (no
small-angle approximation unless asked) by a few vectorised Newton steps; then
:math:`F_T = (P + D(\alpha))/\cos\alpha`. Lift is taken upright (Q >= 0, alpha >= 0 for
positive lift); ``phi`` is positive toward increasing psi (counter-clockwise seen from
above, i.e. a left bank in ENU), the sign Eq. (1) gives it.

The same quantities, scaled and with analytic gradients with respect to ``u`` and
``w``, are the NLP's path-constraint rows (:func:`path_rows`).

Wind (:mod:`bcbs_ros.core.wind`): with a constant wind w the model holds for the
air-relative velocity, ``u = p' - w``, and ``p''`` (unchanged): :func:`invert` and
:func:`point_mass_rhs` take ``wind_mps`` and their (v, gamma, psi) are air-relative.
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from .vehicle import Vehicle
from .wind import is_still, wind_vector

#: Newton steps on f(alpha) = 0. From the linear (small-angle) start the error falls
#: below 1e-14 rad within 4 steps for |alpha| < 25 deg; 6 leaves headroom.
NEWTON_STEPS = 6
#: Newton stops early once every step is below this, rad (quadratic convergence: the
#: next step would be ~1e-20).
NEWTON_TOL = 1e-10
#: Guard against division by zero for a curve that stops or flies vertically; such a
#: curve violates v_min / gamma limits long before these matter.
_TINY = 1e-12


@dataclass(frozen=True)
class FlightState:
    """Flight variables along a curve; every attribute an ndarray of shape (k,).

    The speed, angles and their rates are those of the air-relative velocity (airspeed,
    air-relative flight-path angle and heading; ground-relative in still air).
    speed_mps (v), flight_path_angle_rad (gamma), heading_rad (psi, ENU yaw),
    speed_rate_mps2 (v dot), flight_path_rate_radps (gamma dot), heading_rate_radps
    (psi dot), accel_mps2 (|p ddot|), thrust_n (F_T), alpha_rad (angle of attack),
    phi_rad (roll).
    """

    speed_mps: np.ndarray
    flight_path_angle_rad: np.ndarray
    heading_rad: np.ndarray
    speed_rate_mps2: np.ndarray
    flight_path_rate_radps: np.ndarray
    heading_rate_radps: np.ndarray
    accel_mps2: np.ndarray
    thrust_n: np.ndarray
    alpha_rad: np.ndarray
    phi_rad: np.ndarray

    def __getitem__(self, index) -> "FlightState":
        """The same fields indexed by ``index`` (e.g. one sample)."""
        return FlightState(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


def _as_k3(a, name):
    a = np.asarray(a, dtype=float)
    if a.ndim == 1:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (k, 3), got {a.shape}")
    return a


def solve_alpha(qS, P, Q, cl_alpha, cd0, k_induced, *, small_angle: bool = False):
    r"""Angle of attack and thrust from the tangential and normal force demands.

    Solves :math:`f(\alpha) = L(\alpha) + (P + D(\alpha))\tan\alpha - Q = 0` by Newton
    from the linear (small-angle, drag-free) estimate, vectorised.

    Parameters
    ----------
    qS : ndarray (k,), dynamic pressure times wing area, N.
    P : ndarray (k,), tangential demand M (v dot + g sin gamma), N.
    Q : ndarray (k,), normal demand M sqrt(c1^2 + c2^2) >= 0, N.
    cl_alpha (1/rad), cd0, k_induced : aerodynamic coefficients, scalars or (k,).
    small_angle : use sin(alpha) ~ alpha, cos(alpha) ~ 1 (the paper's approximation).

    Returns
    -------
    (alpha, thrust, f_alpha): rad, N, and df/dalpha (for implicit differentiation), each (k,).
    """
    cla, K = cl_alpha, k_induced
    alpha = Q / np.maximum(qS * (cla + cd0) + P, qS * cla * 0.5 + _TINY)
    # Products that do not change between Newton steps, hoisted in the order the
    # expressions below multiply them (the same numbers as written out in each step).
    Kc2 = K * cla**2
    qSc = qS * cla
    qS2Kc2 = 2.0 * qS * K * cla**2

    def slope(alpha):
        # (df/dalpha, P + D(alpha), tan(alpha)); the small-angle form takes alpha for tan.
        PD = P + qS * (cd0 + Kc2 * alpha**2)
        if small_angle:
            return qSc + qS2Kc2 * alpha**2 + PD, PD, alpha
        ta = np.tan(alpha)
        return qSc + qS2Kc2 * alpha * ta + PD * (1.0 + ta * ta), PD, ta

    for _ in range(NEWTON_STEPS):
        fa, PD, ta = slope(alpha)
        f = qSc * alpha + PD * ta - Q
        # A non-positive slope means a demand no thrust >= 0 can meet (heavy braking);
        # keep the step bounded so the result stays finite and the thrust row reports it.
        new = np.minimum(np.maximum(alpha - f / np.where(np.abs(fa) > _TINY, fa, _TINY), -0.7), 0.7)
        converged = (np.abs(new - alpha) <= NEWTON_TOL).all()
        alpha = new
        if converged:
            break
    fa, PD, _ = slope(alpha)
    thrust = PD if small_angle else PD / np.cos(alpha)
    return alpha, thrust, fa


def invert(velocity, acceleration, vehicle: Vehicle, *, small_angle: bool = False,
           wind_mps=None) -> FlightState:
    """Exact inversion of Eq. (1): flight state and controls from (p dot, p ddot).

    Parameters
    ----------
    velocity : array_like, shape (k, 3) or (3,), ground velocity p dot, m/s (ENU).
    acceleration : array_like, shape (k, 3) or (3,), inertial acceleration, m/s^2.
    vehicle : model and limits.
    small_angle : the paper's sin(alpha) ~ alpha, cos(alpha) ~ 1 (default: exact).
    wind_mps : array_like (3,), constant wind, m/s (default still air); the inversion
        uses the air-relative velocity p dot - w.

    Returns
    -------
    FlightState with arrays of shape (k,), air-relative.
    """
    u = _as_k3(velocity, "velocity")
    if not is_still(wind_mps):
        u = u - wind_vector(wind_mps)
    w = _as_k3(acceleration, "acceleration")
    g, M = vehicle.gravity_mps2, vehicle.mass_kg
    h = w.copy()
    h[:, 2] += g
    v = np.sqrt(np.einsum("ij,ij->i", u, u))
    vs = np.maximum(v, _TINY)
    vh_raw = np.hypot(u[:, 0], u[:, 1])
    vh = np.maximum(vh_raw, _TINY)
    uh = np.einsum("ij,ij->i", u, h)
    uw = np.einsum("ij,ij->i", u, w)
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    c1 = (h[:, 2] * v**2 - u[:, 2] * uh) / (vs * vh)
    c2 = cross / vh
    vdot = uw / vs
    qS = 0.5 * vehicle.air_density * vehicle.wing_area_m2 * v**2
    P = M * uh / vs
    Q = M * np.hypot(c1, c2)
    alpha, thrust, _ = solve_alpha(qS, P, Q, vehicle.cl_alpha, vehicle.cd0, vehicle.k_induced,
                                   small_angle=small_angle)
    return FlightState(
        speed_mps=v,
        flight_path_angle_rad=np.arctan2(u[:, 2], vh_raw),
        heading_rad=np.arctan2(u[:, 1], u[:, 0]),
        speed_rate_mps2=vdot,
        flight_path_rate_radps=(w[:, 2] * v - u[:, 2] * vdot) / (vs * vh),
        heading_rate_radps=cross / vh**2,
        accel_mps2=np.sqrt(np.einsum("ij,ij->i", w, w)),
        thrust_n=thrust,
        alpha_rad=alpha,
        phi_rad=np.arctan2(c2, c1),
    )


def point_mass_rhs(state, thrust_n, alpha_rad, phi_rad, vehicle: Vehicle, *, wind_mps=None) -> np.ndarray:
    """Right-hand side of Eq. (1).

    Parameters
    ----------
    state : array_like (6,) ``(x, y, z, v, gamma, psi)`` in m, m, m, m/s, rad, rad;
        or (6, k) for k states at once. (v, gamma, psi) are air-relative; the position
        is ground-relative, its rate the air-relative velocity plus the wind.
    thrust_n, alpha_rad, phi_rad : controls F_T (N), alpha (rad), phi (rad), scalars or (k,).
    wind_mps : array_like (3,), constant wind, m/s (default still air).

    Returns
    -------
    ndarray, the state derivative, the shape of ``state``.
    """
    s = np.asarray(state, dtype=float)
    _, _, _, v, gam, psi = s
    M, g = vehicle.mass_kg, vehicle.gravity_mps2
    qS = 0.5 * vehicle.air_density * vehicle.wing_area_m2 * v**2
    CL = vehicle.cl_alpha * alpha_rad
    L = qS * CL
    D = qS * (vehicle.cd0 + vehicle.k_induced * CL**2)
    normal = L + thrust_n * np.sin(alpha_rad)
    cg = np.cos(gam)
    rhs = np.array([
        v * cg * np.cos(psi),
        v * cg * np.sin(psi),
        v * np.sin(gam),
        (thrust_n * np.cos(alpha_rad) - D) / M - g * np.sin(gam),
        (normal * np.cos(phi_rad) - M * g * cg) / (M * v),
        normal * np.sin(phi_rad) / (M * v * cg),
    ])
    if not is_still(wind_mps):
        w = wind_vector(wind_mps)
        rhs[:3] += w.reshape((3,) + (1,) * (rhs.ndim - 1))
    return rhs


# --------------------------------------------------------------------------- NLP rows

#: Names of the rows :func:`path_rows` returns, in order. Each row is >= 0 when satisfied.
ROW_NAMES = (
    "speed_min", "speed_max", "accel_max", "gamma_min", "gamma_max",
    "alpha_max", "alpha_min", "roll_pos", "roll_neg", "thrust_min", "thrust_max",
)
N_ROWS = len(ROW_NAMES)
#: Rows 5-10 need the Newton solve for alpha; rows 0-4 are kinematic.
FIRST_AERO_ROW = 5


@dataclass(frozen=True)
class VehicleArrays:
    """Vehicle parameters broadcast to rows of stacked nodes, each an ndarray (k,).

    Lets one vectorised call evaluate UAVs with different vehicles.
    """

    M: np.ndarray
    g: np.ndarray
    rhoS: np.ndarray
    cla: np.ndarray
    cd0: np.ndarray
    K: np.ndarray
    vmin2: np.ndarray
    vmax2: np.ndarray
    amax2: np.ndarray
    sgmin: np.ndarray
    sgmax: np.ndarray
    amax: np.ndarray
    tphi: np.ndarray
    fmin: np.ndarray
    fmax: np.ndarray

    def take(self, index) -> "VehicleArrays":
        """The rows ``index`` of every field."""
        return VehicleArrays(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    @classmethod
    def stack(cls, vehicles, counts) -> "VehicleArrays":
        """Repeat each vehicle's parameters ``counts[i]`` times, in order."""
        def col(fn):
            return np.repeat(np.array([fn(vh) for vh in vehicles], dtype=float), counts)
        return cls(
            M=col(lambda q: q.mass_kg), g=col(lambda q: q.gravity_mps2),
            rhoS=col(lambda q: q.air_density * q.wing_area_m2), cla=col(lambda q: q.cl_alpha),
            cd0=col(lambda q: q.cd0), K=col(lambda q: q.k_induced),
            vmin2=col(lambda q: q.v_min_mps**2), vmax2=col(lambda q: q.v_max_mps**2),
            amax2=col(lambda q: q.a_max_mps2**2), sgmin=col(lambda q: np.sin(q.gamma_min_rad)),
            sgmax=col(lambda q: np.sin(q.gamma_max_rad)), amax=col(lambda q: q.alpha_max_rad),
            tphi=col(lambda q: np.tan(q.phi_max_rad)), fmin=col(lambda q: q.thrust_min_n),
            fmax=col(lambda q: q.thrust_max_n),
        )


def path_rows(u, w, va: VehicleArrays, *, with_gradient: bool = True, aero: bool = True):
    """Scaled path-constraint rows and their gradients with respect to u and w.

    Rows (each >= 0 when satisfied, of order one; ``ROW_NAMES``):
    ``(v^2 - v_min^2)/v_max^2``, ``(v_max^2 - v^2)/v_max^2``, ``(a_max^2 - |w|^2)/a_max^2``,
    ``u_z/v - sin(gamma_min)``, ``sin(gamma_max) - u_z/v`` (the kinematic rows 0-4), then
    ``(alpha_max -/+ alpha)/alpha_max``, ``(tan(phi_max) c1 -/+ c2)/g`` (the smooth form of
    |phi| <= phi_max, defined also where the lift vanishes), ``(F_T - F_min)/F_max``,
    ``(F_max - F_T)/F_max`` (the aerodynamic rows 5-10).

    Parameters
    ----------
    u, w : ndarray (k, 3), velocity (m/s) and acceleration (m/s^2).
    va : parameters per row, arrays (k,).
    aero : compute rows 5-10 (they need the Newton solve); if False they are NaN.

    Returns
    -------
    G : ndarray (k, 11); and if ``with_gradient``, Gu, Gw : ndarray (k, 11, 3), dG/du, dG/dw.

    One function, a kernel: every row and gradient reuses the same intermediates (speed,
    the trim inversion, lift and its derivatives); split, they would be recomputed or passed.
    """
    k = u.shape[0]
    ux, uy, uz = u[:, 0], u[:, 1], u[:, 2]
    v2 = np.einsum("ij,ij->i", u, u)
    v = np.sqrt(v2)
    sz = uz / v
    w2 = np.einsum("ij,ij->i", w, w)
    G = np.full((k, N_ROWS), np.nan)
    G[:, 0] = (v2 - va.vmin2) / va.vmax2
    G[:, 1] = (va.vmax2 - v2) / va.vmax2
    G[:, 2] = (va.amax2 - w2) / va.amax2
    G[:, 3] = sz - va.sgmin
    G[:, 4] = va.sgmax - sz
    if with_gradient:
        # d/du in columns 0-2 and d/dw in 3-5 of one array (y = (u, w)): every chain-rule
        # step below is then one operation on both halves, with the same numbers.
        Gy = np.zeros((k, N_ROWS, 6))
        Gy[:, 0, :3] = 2.0 * u / va.vmax2[:, None]
        Gy[:, 1, :3] = -Gy[:, 0, :3]
        Gy[:, 2, 3:] = -2.0 * w / va.amax2[:, None]
        dsz_du = -(uz / v**3)[:, None] * u
        dsz_du[:, 2] += 1.0 / v
        Gy[:, 3, :3] = dsz_du
        Gy[:, 4, :3] = -dsz_du
    if not aero:
        return (G, *_split_y(Gy)) if with_gradient else G

    wx, wy = w[:, 0], w[:, 1]
    hz = w[:, 2] + va.g
    vh2 = ux * ux + uy * uy
    vh = np.sqrt(vh2)
    uh = ux * wx + uy * wy + uz * hz
    cross = ux * wy - uy * wx
    N1 = hz * v2 - uz * uh
    D1 = v * vh
    c1 = N1 / D1
    c2 = cross / vh
    qS = 0.5 * va.rhoS * v2
    P = va.M * uh / v
    Qn = np.sqrt(c1 * c1 + c2 * c2)
    Q = va.M * Qn
    cla, K = va.cla, va.K
    alpha, F, fa = solve_alpha(qS, P, Q, cla, va.cd0, K)
    G[:, 5] = (va.amax - alpha) / va.amax
    G[:, 6] = (va.amax + alpha) / va.amax
    G[:, 7] = (va.tphi * c1 - c2) / va.g
    G[:, 8] = (va.tphi * c1 + c2) / va.g
    G[:, 9] = (F - va.fmin) / va.fmax
    G[:, 10] = (va.fmax - F) / va.fmax
    if not with_gradient:
        return G

    ta = np.tan(alpha)
    ca = np.cos(alpha)
    cdi = va.cd0 + K * cla**2 * alpha**2
    ez = np.zeros((k, 3))
    ez[:, 2] = 1.0
    h = w.copy()
    h[:, 2] = hz
    uhor = u.copy()
    uhor[:, 2] = 0.0
    z3 = np.zeros((k, 3))
    vh3 = vh**3
    # First derivatives of the intermediate quantities in y = (u, w), each (k, 6); the
    # w-halves of qS and D1 are zero.
    dc2 = np.zeros((k, 6))
    dc2[:, 0] = wy / vh - cross * ux / vh3
    dc2[:, 1] = -wx / vh - cross * uy / vh3
    dc2[:, 3] = -uy / vh
    dc2[:, 4] = ux / vh
    dN1 = np.concatenate((2.0 * hz[:, None] * u - uz[:, None] * h - uh[:, None] * ez,
                          v2[:, None] * ez - uz[:, None] * u), axis=1)
    dD1 = np.concatenate(((vh / v)[:, None] * u + (v / vh)[:, None] * uhor, z3), axis=1)
    dc1 = dN1 / D1[:, None] - (N1 / D1**2)[:, None] * dD1
    dP = np.concatenate((va.M[:, None] * (h / v[:, None] - (uh / v**3)[:, None] * u),
                         va.M[:, None] * u / v[:, None]), axis=1)
    Qs = np.maximum(Qn, _TINY)
    dQ = va.M[:, None] * (c1[:, None] * dc1 + c2[:, None] * dc2) / Qs[:, None]
    dqS = np.concatenate((va.rhoS[:, None] * u, z3), axis=1)
    # Implicit function theorem on f(alpha; qS, P, Q) = 0.
    f_qS = cla * alpha + cdi * ta
    inv_fa = 1.0 / np.where(np.abs(fa) > _TINY, fa, _TINY)
    dal = -(f_qS[:, None] * dqS + ta[:, None] * dP - dQ) * inv_fa[:, None]
    dDa = qS * 2.0 * K * cla**2 * alpha  # dD/dalpha
    dF = (dP + cdi[:, None] * dqS + dDa[:, None] * dal) / ca[:, None] + (F * ta)[:, None] * dal

    Gy[:, 5] = -dal / va.amax[:, None]
    Gy[:, 6] = -Gy[:, 5]
    tg = (va.tphi / va.g)[:, None]
    ig = (1.0 / va.g)[:, None]
    Gy[:, 7] = tg * dc1 - ig * dc2
    Gy[:, 8] = tg * dc1 + ig * dc2
    Gy[:, 9] = dF / va.fmax[:, None]
    Gy[:, 10] = -Gy[:, 9]
    return (G, *_split_y(Gy))


def _split_y(Gy):
    """(Gu, Gw), each (k, 11, 3) and contiguous, from the gradients in y = (u, w), (k, 11, 6)."""
    return np.ascontiguousarray(Gy[:, :, :3]), np.ascontiguousarray(Gy[:, :, 3:])


#: Relative step of the forward differences in :func:`path_rows_hessian`, times
#: max(1, |u| or |w|) of the nodes differenced. The gradients are analytic, so the error
#: is O(h) of their derivative: 1e-6 of a 32 m/s speed is 3e-5 m/s, far below the
#: scale on which the rows curve.
HESSIAN_FD_STEP = 1e-6
#: Aerodynamic rows whose multipliers are below this fraction of the largest multiplier
#: are left out of the finite differences (their curvature term is that much smaller).
HESSIAN_AERO_FLOOR = 1e-3


def path_rows_hessian(u, w, va: VehicleArrays, multipliers, *, aero_floor: float = HESSIAN_AERO_FLOOR, rows=None):
    r"""Second derivatives of :math:`\sum_j z_j G_j(u, w)` at each node, with its gradient.

    The kinematic rows 0-4 are differentiated analytically: the speed rows have Hessian
    :math:`\pm 2 I / v_{max}^2` in u, the acceleration row :math:`-2 I / a_{max}^2` in w and
    the flight-path rows :math:`\pm\nabla^2_u (u_z / v)`, with
    :math:`\partial^2 (u_z/v)/\partial u_i \partial u_j = -(\delta_{iz} u_j + \delta_{jz} u_i
    + u_z \delta_{ij})/v^3 + 3 u_z u_i u_j / v^5`. The aerodynamic rows 5-10 go through
    the Newton solve for alpha; their Hessian is the forward difference of their analytic
    gradient (:func:`path_rows`), taken only at nodes whose aerodynamic multipliers reach
    ``aero_floor`` of the largest multiplier, then symmetrised.

    Parameters
    ----------
    u, w : ndarray (k, 3), velocity (m/s) and acceleration (m/s^2) at k nodes.
    va : parameters per node, arrays (k,).
    multipliers : ndarray (k, 11), z_j per node and row (``ROW_NAMES`` order).
    rows : optional ``path_rows(u, w, va)`` already computed at these nodes.

    Returns
    -------
    (H, gu, gw): H ndarray (k, 6, 6), the Hessian in (u, w) (units of the scaled rows per
    (m/s)^2, (m/s)(m/s^2), (m/s^2)^2); gu, gw ndarray (k, 3), :math:`\sum_j z_j \partial G_j/\partial u`
    and ``/ dw``.
    """
    zp = np.asarray(multipliers, dtype=float)
    k = u.shape[0]
    _, Gu, Gw = path_rows(u, w, va) if rows is None else rows

    def weighted(z, Gu_, Gw_):
        # sum_j z_j dG_j/du and dG_j/dw, each (k, 3)
        return np.einsum("kj,kja->ka", z, Gu_), np.einsum("kj,kja->ka", z, Gw_)

    gu, gw = weighted(zp, Gu, Gw)
    H = np.zeros((k, 6, 6))
    eye = np.eye(3)
    H[:, :3, :3] = ((zp[:, 0] - zp[:, 1]) * 2.0 / va.vmax2)[:, None, None] * eye
    H[:, 3:, 3:] = (-zp[:, 2] * 2.0 / va.amax2)[:, None, None] * eye
    v = np.sqrt(np.einsum("ka,ka->k", u, u))
    uz = u[:, 2]
    ez_u = np.zeros((k, 3, 3))
    ez_u[:, 2, :] = u
    hess_sz = (-(ez_u + ez_u.transpose(0, 2, 1)) / v[:, None, None] ** 3
               - (uz / v**3)[:, None, None] * eye
               + (3.0 * uz / v**5)[:, None, None] * u[:, :, None] * u[:, None, :])
    H[:, :3, :3] += (zp[:, 3] - zp[:, 4])[:, None, None] * hess_sz
    za = zp[:, FIRST_AERO_ROW:]
    largest = float(np.abs(zp).max()) if zp.size else 0.0
    nodes = np.flatnonzero(np.abs(za).max(axis=1) > aero_floor * largest) if largest > 0 else np.empty(0, int)
    if nodes.size:
        z_aero = np.zeros((nodes.size, N_ROWS))
        z_aero[:, FIRST_AERO_ROW:] = za[nodes]
        y = np.concatenate((u[nodes], w[nodes]), axis=1)
        base = np.concatenate(weighted(z_aero, Gu[nodes], Gw[nodes]), axis=1)
        # The six perturbed copies of the nodes in one call: one call per direction would
        # pay the call overhead six times.
        steps = HESSIAN_FD_STEP * np.maximum(1.0, np.abs(y).max(axis=0))  # (6,)
        yp = np.repeat(y[None], 6, axis=0)  # (6, nodes, 6)
        yp[np.arange(6), :, np.arange(6)] += steps[:, None]
        yp = yp.reshape(-1, 6)
        _, Gup, Gwp = path_rows(yp[:, :3], yp[:, 3:], va.take(np.tile(nodes, 6)))
        grad = np.concatenate(weighted(np.tile(z_aero, (6, 1)), Gup, Gwp), axis=1)
        Ha = ((grad.reshape(6, nodes.size, 6) - base[None]) / steps[:, None, None]).transpose(1, 2, 0)
        H[nodes] += 0.5 * (Ha + Ha.transpose(0, 2, 1))
    return H, gu, gw
