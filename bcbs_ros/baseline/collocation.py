r"""Gauss pseudospectral direct collocation (CasADi + IPOPT): the reference BCBS is judged by.

The same problem as :func:`bcbs_ros.core.solver.solve`: N UAVs, states
``x = (x, y, z, v, gamma, psi)`` and controls ``u = (F_T, alpha, phi)`` of the paper's
Eq. (1) with the exact Eq. (2) aerodynamics (``D = 0.5 rho v^2 S (C_D0 + K (C_La alpha)^2)``),
the limits of Eq. (6) including ``|p_ddot| <= a_max``, one common flight time ``T`` for all
UAVs (minimised), and ``|p_i - p_j| >= E_d`` for every pair at the collocation nodes.

Why Gauss (Legendre-Gauss, LG) and not Radau: the paper's comparison is against the Gauss
pseudospectral method (GPM) with 50 LG points, so this is the same transcription. With
``tau in [-1, 1]`` and ``t = (tau + 1) T / 2``:

- the state is the degree-K Lagrange polynomial through the K+1 support points
  ``tau_0 = -1`` and the K LG roots ``tau_1 .. tau_K``;
- the dynamics are collocated at the K LG roots: ``sum_j D_kj X_j = (T/2) f(X_k, U_k)``;
- the final state follows from Gauss quadrature, ``X_f = X_0 + (T/2) sum_k w_k f(X_k, U_k)``,
  which equals the state polynomial at ``tau = 1`` (the quadrature is exact for its
  degree-(K-1) derivative), so ``X_f`` is pinned to the goal;
- controls exist at the K LG roots only (their interpolant is of degree K-1);
- path constraints and the pairwise separation hold at the K LG roots only.

That last point is the weakness :func:`verify_collocation` measures: like the paper's
node-only separation in BCBS (ERRATA item 11), nothing keeps the interpolated solution
feasible between nodes, and two UAVs crossing at 60 m/s pass well inside E_d between
two roots. ``separation_points`` / ``separation_tau`` impose the separation on the state
polynomial at further times (rows linear in the support values, via
:func:`lagrange_matrix`), and :func:`solve_collocation_refined` adds such points where the
dense check finds a violation until the dense separation holds: the reference optimum of
a plan that is actually separated.

Scaling (IPOPT sees O(1) numbers): positions in km, speed in units of 10 m/s, thrust in
units of 10 N, T in units of 100 s; angles in rad.

CasADi is imported inside :func:`solve_collocation` only, so this module (and the
verification) import with numpy/scipy alone.
"""
from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.polynomial import legendre

from bcbs_ros.core import bernstein, dynamics
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.problem import Problem
from bcbs_ros.core.result import ConstraintCheck
from bcbs_ros.core.verify import CONSTRAINT_NAMES, CONSTRAINTS, VERIFY_RTOL, constraint_margins

#: The paper's GPM uses 50 Legendre-Gauss points (Section IV).
DEFAULT_COLLOCATION_NODES = 50
#: Dense verification grid in tau (the brief: at least 2000).
DEFAULT_DENSE_SAMPLES = 4000

#: Variable scales (physical = scale * scaled): x, y, z in km, v in 10 m/s, angles in rad.
_STATE_SCALE = np.array([1000.0, 1000.0, 1000.0, 10.0, 1.0, 1.0])
#: F_T in 10 N, alpha and phi in rad.
_CONTROL_SCALE = np.array([10.0, 1.0, 1.0])
#: T in 100 s: the objective is T / 100 s, of order 1-3 for the paper's cases.
_TIME_SCALE = 100.0
#: Lower bound of T, s: T -> 0 makes the collocation equations degenerate.
_T_MIN_S = 1.0


class BaselineStatus(enum.Enum):
    """Outcome of an IPOPT solve (node feasibility only; see :class:`CollocationReport`)."""

    #: IPOPT converged to its tolerance (a local optimum of the node-discretised NLP).
    CONVERGED = "converged"
    #: IPOPT stopped at its "acceptable" tolerance.
    ACCEPTABLE = "acceptable"
    #: IPOPT detected local infeasibility.
    INFEASIBLE = "infeasible"
    #: Iteration or time limit reached.
    LIMIT_REACHED = "limit_reached"
    #: Anything else (restoration failure, evaluation error, ...).
    FAILED = "failed"

    @property
    def solved(self) -> bool:
        return self in (BaselineStatus.CONVERGED, BaselineStatus.ACCEPTABLE)


_IPOPT_STATUS = {
    "Solve_Succeeded": BaselineStatus.CONVERGED,
    "Solved_To_Acceptable_Level": BaselineStatus.ACCEPTABLE,
    "Infeasible_Problem_Detected": BaselineStatus.INFEASIBLE,
    "Maximum_Iterations_Exceeded": BaselineStatus.LIMIT_REACHED,
    "Maximum_CpuTime_Exceeded": BaselineStatus.LIMIT_REACHED,
    "Maximum_WallTime_Exceeded": BaselineStatus.LIMIT_REACHED,
}


# ----------------------------------------------------------------------------- nodes


def gauss_nodes(count: int):
    """Legendre-Gauss roots and weights on [-1, 1].

    Returns
    -------
    (tau, w): each ndarray, shape (count,), tau increasing; ``sum(w) = 2``.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 3 <= count <= 400:
        raise InvalidInputError("nodes", count, "must be an integer in [3, 400]")
    tau, w = legendre.leggauss(int(count))
    return tau, w


def _support_points(count: int) -> np.ndarray:
    """``[-1, LG_1 .. LG_K]``, shape (K+1,): where the state polynomial is interpolated."""
    return np.concatenate(([-1.0], gauss_nodes(count)[0]))


def _barycentric_weights(x: np.ndarray) -> np.ndarray:
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    # Products of ~50 differences under/overflow only past a few hundred points; the
    # common factor cancels in every formula that uses these weights, so normalise it.
    logw = -np.sum(np.log(np.abs(diff)), axis=1)
    sign = np.prod(np.sign(diff), axis=1)
    return sign * np.exp(logw - logw.max())


def differentiation_matrix(count: int) -> np.ndarray:
    """GPM differentiation matrix: ``D[k, j] = L_j'(tau_k)``.

    ``L_j`` is the Lagrange basis polynomial of the support points ``[-1, LG_1..LG_K]``
    and ``tau_k`` the k-th LG root, so ``D @ X`` is dX/dtau at the LG roots.

    Returns
    -------
    ndarray, shape (K, K+1). Rows sum to zero (the derivative of a constant).
    """
    x = _support_points(count)
    w = _barycentric_weights(x)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    full = (w[None, :] / w[:, None]) / diff
    np.fill_diagonal(full, 0.0)
    np.fill_diagonal(full, -full.sum(axis=1))
    return full[1:, :]


def lagrange_matrix(count: int, tau) -> np.ndarray:
    """Values at ``tau`` (k,) in [-1, 1] of the Lagrange basis of ``[-1, LG_1..LG_K]``.

    ``lagrange_matrix(K, tau) @ X_support`` is the state polynomial at ``tau``; linear in
    the support values, which is how extra separation points enter the NLP.

    Returns
    -------
    ndarray, shape (k, K+1); rows sum to one.
    """
    x = _support_points(count)
    w = _barycentric_weights(x)
    t = np.atleast_1d(np.asarray(tau, dtype=float))
    diff = t[:, None] - x[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-14)
    diff[exact] = 1.0
    L = w[None, :] / diff
    L /= L.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    L[rows] = exact[rows].astype(float)
    return L


def _legendre_fit(x: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Legendre coefficients of the interpolant of ``values`` (k, d) at ``x`` (k,)."""
    V = legendre.legvander(x, x.size - 1)
    return np.linalg.solve(V, values)


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class CollocationTrajectory:
    """One UAV's collocation solution and its interpolants.

    Attributes
    ----------
    uav_id : str.
    T_s : common flight time, s.
    tau_support : ndarray (K+1,), ``[-1, LG_1..LG_K]``.
    states : ndarray (K+2, 6): ``(x, y, z [m], v [m/s], gamma, psi [rad])`` at the support
        points followed by the final state (tau = +1). Read-only.
    controls : ndarray (K, 3): ``(F_T [N], alpha, phi [rad])`` at the K LG roots. Read-only.
    """

    uav_id: str
    T_s: float
    tau_support: np.ndarray
    states: np.ndarray
    controls: np.ndarray
    _state_coef: np.ndarray = field(repr=False, compare=False, default=None)
    _control_coef: np.ndarray = field(repr=False, compare=False, default=None)

    def __post_init__(self):
        for name in ("tau_support", "states", "controls"):
            a = np.array(getattr(self, name), dtype=float)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "_state_coef",
                           _legendre_fit(self.tau_support, self.states[:-1]))
        object.__setattr__(self, "_control_coef",
                           _legendre_fit(self.tau_support[1:], self.controls))

    @property
    def node_times_s(self) -> np.ndarray:
        """Times of the K LG roots from the plan epoch, s, shape (K,)."""
        return 0.5 * (self.tau_support[1:] + 1.0) * self.T_s

    def _tau(self, t_s) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        return 2.0 * t / self.T_s - 1.0

    def state(self, t_s) -> np.ndarray:
        """Degree-K state interpolant at times ``t_s`` (k,) in [0, T] s; shape (k, 6)."""
        return legendre.legval(self._tau(t_s), self._state_coef).T

    def state_rate(self, t_s) -> np.ndarray:
        """d(state)/dt of the interpolant, shape (k, 6), per second."""
        c = legendre.legder(self._state_coef, 1) * (2.0 / self.T_s)
        return legendre.legval(self._tau(t_s), c).T

    def control(self, t_s) -> np.ndarray:
        """Degree-(K-1) control interpolant through the LG roots, shape (k, 3).

        GPM leaves the controls at tau = +-1 undefined: outside the first and last root
        they are held at the end values instead of extrapolating the polynomial (which
        for 50 roots swings by several newtons in the last half second).
        """
        tau = np.clip(self._tau(t_s), self.tau_support[1], self.tau_support[-1])
        return legendre.legval(tau, self._control_coef).T

    def kinematics(self, t_s):
        """Position polynomial and its time derivatives, each shape (k, 3): m, m/s, m/s^2."""
        tau = self._tau(t_s)
        c = self._state_coef[:, :3]
        c1 = legendre.legder(c, 1)
        c2 = legendre.legder(c, 2)
        s = 2.0 / self.T_s
        return (legendre.legval(tau, c).T, legendre.legval(tau, c1).T * s,
                legendre.legval(tau, c2).T * s * s)


@dataclass(frozen=True)
class CollocationReport:
    """Dense-grid verification of a collocation solution (the same judge as for BCBS).

    Attributes
    ----------
    samples_per_uav : dense grid size in tau.
    constraints : tuple of :class:`bcbs_ros.core.result.ConstraintCheck` named as
        ``verify.CONSTRAINT_NAMES``, worst over UAVs, on the state/control interpolants
        (``accel_max`` from Eq. (1) with them).
    kinematic_constraints : the same limits judged as BCBS is judged: the position
        polynomial's p', p'' inverted exactly with ``dynamics.invert``.
    path_ok : every entry of ``constraints`` within the tolerance of ``verify``.
    separation_m : E_d, m.
    node_min_separation_m : min over pairs of the distance at the LG roots, m.
    dense_min_separation_m : min over pairs and the dense grid, m.
    dense_lower_bound_m : the dense minimum less a Lipschitz allowance
        (max relative speed x half the grid spacing), m: a sampled bound, not a certificate.
    pair, t_s : closest pair (ids) and the time of the dense minimum, s.
    separation_violations : tuple of (pair, t_start_s, t_end_s, t_min_s, min_m): the
        intervals where the dense separation falls below E_d, and its minimum there.
    max_position_defect_mps : max over the dense grid of |p'(t) - v e(gamma, psi)|, m/s:
        how far the position polynomial and the state polynomial disagree between nodes.
    max_state_defect : dict name -> max |x'(t) - f(x(t), u(t))| between nodes (unit/s).
    integration_end_error_m : max over UAVs of |p(T) - p_f| when Eq. (1) is integrated
        open loop from the start with the interpolated controls, m (``nan`` if skipped).
    """

    samples_per_uav: int
    constraints: tuple
    kinematic_constraints: tuple
    separation_m: float
    node_min_separation_m: float
    dense_min_separation_m: float
    dense_lower_bound_m: float
    pair: tuple | None
    t_s: float
    separation_violations: tuple
    max_position_defect_mps: float
    max_state_defect: dict
    integration_end_error_m: float
    path_ok: bool = False

    @property
    def separated(self) -> bool:
        """The dense separation is at least E_d (up to SEPARATION_TOL_M)."""
        return self.dense_min_separation_m >= self.separation_m - SEPARATION_TOL_M

    @property
    def ok(self) -> bool:
        return self.path_ok and self.separated


@dataclass(frozen=True)
class CollocationResult:
    """Result of :func:`solve_collocation`.

    Attributes
    ----------
    status : BaselineStatus (node-discretised NLP only).
    ipopt_status : IPOPT's return status string.
    message : in words.
    uav_ids : tuple of str, problem order.
    T_s : common flight time, s.
    nodes : K, number of LG collocation roots.
    trajectories : tuple of CollocationTrajectory, one per UAV.
    iterations : IPOPT iterations.
    solve_time_s : wall time of the IPOPT call (function evaluations included), s.
    setup_time_s : wall time to build the expression graph and the solver, s.
    seed : ``"straight_line"`` or ``"bcbs"``; T0_s the initial T, s.
    separation_points : extra separation points beyond the LG roots (0 = roots only).
    report : CollocationReport (``None`` if not verified).
    stats : where the solve time went, s: ``function_eval_s`` (CasADi evaluations of the
        NLP functions and derivatives) and ``ipopt_internal_s`` (the rest: mostly the
        KKT factorisations), ``cpu_s`` (process CPU time of the IPOPT call, all threads),
        plus the NLP size ``variables``, ``constraints``, ``jac_nnz``.
    """

    status: BaselineStatus
    ipopt_status: str
    message: str
    uav_ids: tuple
    T_s: float
    nodes: int
    trajectories: tuple
    iterations: int
    solve_time_s: float
    setup_time_s: float
    seed: str
    T0_s: float
    separation_points: int = 0
    report: CollocationReport | None = None
    stats: dict = field(default_factory=dict, compare=False)

    @property
    def success(self) -> bool:
        return self.status.solved

    @property
    def total_time_s(self) -> float:
        return self.setup_time_s + self.solve_time_s

    def trajectory_of(self, uav_id: str) -> CollocationTrajectory:
        try:
            return self.trajectories[self.uav_ids.index(uav_id)]
        except ValueError:
            raise KeyError(uav_id) from None


# ----------------------------------------------------------------------------- guesses


@dataclass(frozen=True)
class _Guess:
    """Initial point: T (s), per UAV states (K+2, 6) and controls (K, 3), physical units."""

    T_s: float
    states: tuple
    controls: tuple
    kind: str


def _align_heading(psi: np.ndarray, target: float) -> np.ndarray:
    """Unwrapped ``psi`` shifted by a multiple of 2 pi so that psi[0] is nearest ``target``."""
    psi = np.unwrap(psi)
    return psi + 2.0 * math.pi * round((target - psi[0]) / (2.0 * math.pi))


def _wrap_near(angle: float, reference: float) -> float:
    """``angle + 2 pi k`` nearest ``reference``."""
    return angle + 2.0 * math.pi * round((reference - angle) / (2.0 * math.pi))


def _states_from_path(uav, pos, vel):
    """States at the K+1 support points plus the end, from positions/velocities there."""
    speed = np.linalg.norm(vel, axis=1)
    gamma = np.arcsin(np.clip(vel[:, 2] / speed, -1.0, 1.0))
    psi = _align_heading(np.arctan2(vel[:, 1], vel[:, 0]), uav.start.heading_rad)
    return np.column_stack((pos, speed, gamma, psi))


def straight_line_guess(problem: Problem, nodes: int = DEFAULT_COLLOCATION_NODES, *,
                        T0_s: float | None = None, lateral_offset_m: float | None = None):
    """A straight-line start for every UAV, bowed sideways to break symmetric collisions.

    Each UAV flies ``p(s) = p_i + s (p_f - p_i) + 4 s (1 - s) h r`` (s = t/T), r the
    horizontal unit vector to the right of ``p_f - p_i`` and ``h`` the bow at mid-flight,
    at constant speed, with steady-flight (trim) controls.

    Parameters
    ----------
    T0_s : initial T, s; default ``max_i |p_f - p_i| / (0.94 v_max,i)`` (close to v_max,
        which is where minimum-time solutions fly).
    lateral_offset_m : h, m; default ``E_d / (2 sin(pi / N))`` (0 for one UAV): UAVs on a
        circle crossing at its centre then pass it on a ring of radius about E_d/2/sin(pi/N).
    """
    tau_lg, _ = gauss_nodes(nodes)
    tau01 = 0.5 * (np.concatenate(([-1.0], tau_lg, [1.0])) + 1.0)
    n_uav = len(problem.uavs)
    if T0_s is None:
        T0_s = max(u.straight_distance_m / (0.94 * u.vehicle.v_max_mps) for u in problem.uavs)
    if not np.isfinite(T0_s) or T0_s <= _T_MIN_S:
        raise InvalidInputError("T0_s", T0_s, f"must be a finite number > {_T_MIN_S} s")
    if lateral_offset_m is None:
        lateral_offset_m = 0.0 if n_uav == 1 else problem.separation_m / (2.0 * math.sin(math.pi / n_uav))
    states, controls = [], []
    for u in problem.uavs:
        d = u.goal.position - u.start.position
        right = np.array([d[1], -d[0], 0.0])
        norm = np.linalg.norm(right)
        right = right / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])
        s = tau01[:, None]
        pos = u.start.position + s * d + 4.0 * s * (1.0 - s) * lateral_offset_m * right
        vel = (d + 4.0 * (1.0 - 2.0 * s) * lateral_offset_m * right) / T0_s
        vel = vel / np.linalg.norm(vel, axis=1, keepdims=True) * np.clip(
            np.linalg.norm(vel, axis=1, keepdims=True), u.vehicle.v_min_mps, u.vehicle.v_max_mps)
        X = _states_from_path(u, pos, vel)
        states.append(X)
        # Steady-flight (trim) controls at each node's speed and climb: zero acceleration.
        fs = dynamics.invert(vel[1:-1], np.zeros_like(vel[1:-1]), u.vehicle)
        controls.append(np.column_stack((fs.thrust_n, fs.alpha_rad, fs.phi_rad)))
    return _Guess(float(T0_s), tuple(states), tuple(controls), "straight_line")


def bcbs_guess(problem: Problem, control_points, T_s: float,
               nodes: int = DEFAULT_COLLOCATION_NODES):
    """Seed from a BCBS plan: evaluate its Bezier curves and invert Eq. (1) exactly.

    Parameters
    ----------
    control_points : sequence of ndarray (n+1, 3), one per UAV in problem order, ENU m.
    T_s : the plan's flight time, s.
    """
    if len(control_points) != len(problem.uavs):
        raise InvalidInputError("control_points", len(control_points),
                                f"need one array per UAV ({len(problem.uavs)})")
    if not np.isfinite(T_s) or T_s <= _T_MIN_S:
        raise InvalidInputError("T_s", T_s, f"must be a finite number > {_T_MIN_S} s")
    tau_lg, _ = gauss_nodes(nodes)
    tau01 = 0.5 * (np.concatenate(([-1.0], tau_lg, [1.0])) + 1.0)
    states, controls = [], []
    for u, P in zip(problem.uavs, control_points):
        P = np.asarray(P, dtype=float)
        pos = bernstein.evaluate(P, tau01)
        vel = bernstein.evaluate(P, tau01, 1) / T_s
        acc = bernstein.evaluate(P, tau01, 2) / T_s**2
        fs = dynamics.invert(vel, acc, u.vehicle)
        psi = _align_heading(np.asarray(fs.heading_rad), u.start.heading_rad)
        X = np.column_stack((pos, fs.speed_mps, fs.flight_path_angle_rad, psi))
        U = np.column_stack((fs.thrust_n, fs.alpha_rad, fs.phi_rad))[1:-1]
        states.append(X)
        controls.append(U)
    return _Guess(float(T_s), tuple(states), tuple(controls), "bcbs")


# ----------------------------------------------------------------------------- the NLP


def _rhs_casadi(ca, X, U, veh):
    """Eq. (1)-(2) on CasADi row vectors. X (6, K), U (3, K) physical; returns (f (6, K), a^2 (1, K))."""
    v, gam, psi = X[3, :], X[4, :], X[5, :]
    thrust, alpha, phi = U[0, :], U[1, :], U[2, :]
    qs = 0.5 * veh.air_density * v**2 * veh.wing_area_m2
    cl = veh.cl_alpha * alpha
    lift = qs * cl
    drag = qs * (veh.cd0 + veh.k_induced * cl**2)
    m, g = veh.mass_kg, veh.gravity_mps2
    normal = lift + thrust * ca.sin(alpha)
    vdot = (thrust * ca.cos(alpha) - drag - m * g * ca.sin(gam)) / m
    # v * gammadot and v cos(gamma) * psidot: the normal accelerations, kept as products
    # so that |p_ddot|^2 = vdot^2 + (v gammadot)^2 + (v cos(gamma) psidot)^2 has no division.
    an_vert = (normal * ca.cos(phi) - m * g * ca.cos(gam)) / m
    an_horz = normal * ca.sin(phi) / m
    f = ca.vertcat(v * ca.cos(gam) * ca.cos(psi), v * ca.cos(gam) * ca.sin(psi), v * ca.sin(gam),
                   vdot, an_vert / v, an_horz / (v * ca.cos(gam)))
    return f, vdot**2 + an_vert**2 + an_horz**2


def _node_function(ca, veh):
    """SX function (x_scaled (6,), u_scaled (3,)) -> (f / state scale (6,), |p_ddot|^2 / a_max^2)."""
    xs = ca.SX.sym("x", 6)
    us = ca.SX.sym("u", 3)
    f, a2 = _rhs_casadi(ca, xs * ca.DM(_STATE_SCALE), us * ca.DM(_CONTROL_SCALE), veh)
    return ca.Function("node", [xs, us], [f / ca.DM(_STATE_SCALE), a2 / veh.a_max_mps2**2])


def _goal_state(uav, guess_states: np.ndarray) -> np.ndarray:
    g = uav.goal
    psi = _wrap_near(g.heading_rad, float(guess_states[-1, 5]))
    return np.array([*g.position, g.speed_mps, g.flight_path_angle_rad, psi])


def _start_state(uav) -> np.ndarray:
    s = uav.start
    return np.array([*s.position, s.speed_mps, s.flight_path_angle_rad, s.heading_rad])


def collocation_guess(result: "CollocationResult", nodes: int = DEFAULT_COLLOCATION_NODES):
    """Warm start from an earlier collocation solution, re-interpolated to ``nodes`` roots."""
    if result.nodes == nodes:
        return _Guess(result.T_s, tuple(tr.states for tr in result.trajectories),
                      tuple(tr.controls for tr in result.trajectories), "collocation")
    tau_lg, _ = gauss_nodes(nodes)
    t = 0.5 * (np.concatenate(([-1.0], tau_lg, [1.0])) + 1.0) * result.T_s
    return _Guess(result.T_s, tuple(tr.state(t) for tr in result.trajectories),
                  tuple(tr.control(t[1:-1]) for tr in result.trajectories), "collocation")


def _seed(problem, seed, nodes):
    if seed is None or seed == "straight_line":
        return straight_line_guess(problem, nodes)
    if isinstance(seed, _Guess):
        return seed
    if isinstance(seed, CollocationResult):
        return collocation_guess(seed, nodes)
    cps = getattr(seed, "control_points", None)
    if cps is not None:  # a PlanResult
        return bcbs_guess(problem, cps, float(seed.T_s), nodes)
    try:
        cps, T = seed
    except (TypeError, ValueError):
        raise InvalidInputError("seed", seed, "must be None, 'straight_line', a PlanResult "
                                "or (control_points, T_s)") from None
    return bcbs_guess(problem, cps, float(T), nodes)


#: IPOPT options for a start from a nearly optimal point (a BCBS plan, an earlier
#: collocation solution): the barrier starts small and the seed is not pushed off its
#: bounds, so IPOPT does not first move it back into the interior. With IPOPT's defaults
#: (mu_init = 0.1) the BCBS-seeded GPM of case 1 took 119 iterations (13.3-13.9 s CPU),
#: with these 23 (1.75-1.81 s); on the paper's cases 1 and 5-13 21-29 iterations instead
#: of 26-550, the same T to 1 ms, and case 12 reached the 179.94 s optimum instead of a
#: spurious 225.20 s (2026-12-15, bench/reproduce_paper.py; docs/reproduction.md, "The
#: baseline"). Not faster from every seed: one Monte Carlo draw took 17.9 s warm.
WARM_START_IPOPT_OPTIONS = {"mu_init": 1e-5, "bound_push": 1e-8, "bound_frac": 1e-8}


def solve_collocation(problem: Problem, *, nodes: int = DEFAULT_COLLOCATION_NODES, seed=None,
                      max_iter: int = 3000, max_wall_time_s: float = 3600.0, tol: float = 1e-8,
                      separation_points: int = 0, separation_tau=None, verify: bool = True,
                      dense_samples: int = DEFAULT_DENSE_SAMPLES,
                      ipopt_options: dict | None = None,
                      warm_start: bool | None = None) -> CollocationResult:
    """Minimum common flight time by Gauss pseudospectral collocation (IPOPT, exact Hessian).

    Parameters
    ----------
    problem : the same :class:`bcbs_ros.core.problem.Problem` BCBS solves (its ``nodes``
        and degrees are BCBS settings and are ignored here).
    nodes : K, number of Legendre-Gauss collocation roots (the paper: 50).
    seed : ``None`` / ``"straight_line"`` (:func:`straight_line_guess`), a BCBS
        :class:`~bcbs_ros.core.result.PlanResult`, ``(control_points, T_s)`` with one
        (n+1, 3) array per UAV, or a :class:`CollocationResult` (its solution
        interpolated at these roots).
    max_iter, max_wall_time_s, tol : IPOPT limits and tolerance (on the scaled NLP).
    separation_points : extra uniformly spaced tau in (-1, 1) where the separation is also
        imposed on the state polynomial (0: at the LG roots only, like the paper's GPM).
    separation_tau : optional array of further normalised times in (0, 1) (t / T) where
        the separation is imposed (see :func:`solve_collocation_refined`).
    verify : run :func:`verify_collocation` on the result.
    ipopt_options : extra IPOPT options (names without the ``ipopt.`` prefix); they win
        over the warm-start options.
    warm_start : start IPOPT with :data:`WARM_START_IPOPT_OPTIONS` (under
        ``ipopt_options``). ``None`` (default): when the seed is a plan (a BCBS result,
        control points or a collocation result), not for the straight line, which is no
        near-optimal point. ``False``: no warm-start options from any seed, IPOPT's
        defaults apart from ``ipopt_options`` (what the reproduction tables before commit
        0cc3781 used for the seeded GPM). ``stats["warm_start"]`` says which ran.

    Returns
    -------
    CollocationResult. Numerical failure is a status, never an exception.
    """
    if not isinstance(problem, Problem):
        raise InvalidInputError("problem", problem, "must be a bcbs_ros.core.problem.Problem")
    gauss_nodes(nodes)  # validates
    if isinstance(separation_points, bool) or not isinstance(separation_points, (int, np.integer)) \
            or not 0 <= separation_points <= 20000:
        raise InvalidInputError("separation_points", separation_points, "must be an integer in [0, 20000]")
    if warm_start is not None:
        if not isinstance(warm_start, (bool, np.bool_)):
            raise InvalidInputError("warm_start", warm_start, "must be True, False or None")
        warm_start = bool(warm_start)
    try:
        import casadi as ca
    except ImportError as exc:  # pragma: no cover - the bench extra is optional
        raise ImportError("the collocation baseline needs CasADi: pip install 'bcbs_ros[bench]'") from exc

    t_setup = time.perf_counter()
    guess = _seed(problem, seed, nodes)
    if warm_start is None:
        warm_start = guess.kind != "straight_line"
    K = int(nodes)
    tau_lg, w_lg = gauss_nodes(K)
    D = differentiation_matrix(K)

    # MX graph: the linear collocation rows (dense D) keep constant Jacobian blocks and the
    # nonlinear node function is an SX function mapped over the roots. Building the same
    # NLP fully in SX took 6 s of symbolic Jacobian for case 1 with 50 roots.
    t_var = ca.MX.sym("T")
    T = _TIME_SCALE * t_var
    Dt = ca.DM(D.T)
    tau_extra = np.linspace(-1.0, 1.0, int(separation_points) + 2)[1:-1]
    if separation_tau is not None:
        st = np.atleast_1d(np.asarray(separation_tau, dtype=float))
        if st.ndim != 1 or not np.all((st > 0.0) & (st < 1.0)):
            raise InvalidInputError("separation_tau", separation_tau, "must be a 1-D array in (0, 1)")
        tau_extra = np.concatenate((tau_extra, 2.0 * st - 1.0))
    extra = tau_extra.size
    Lt = ca.DM(lagrange_matrix(K, tau_extra).T) if extra else None
    w_col = ca.DM(w_lg)
    xs, lbx, ubx, x0 = [], [], [], []
    g, lbg, ubg = [], [], []
    positions = []
    for i, u in enumerate(problem.uavs):
        veh = u.vehicle
        Xs = ca.MX.sym(f"X{i}", 6, K + 1)
        Xf = ca.MX.sym(f"Xf{i}", 6)
        Us = ca.MX.sym(f"U{i}", 3, K)
        f_scaled, a2_rel = _node_function(ca, veh).map(K)(Xs[:, 1:], Us)
        # Dynamics at the LG roots, in scaled state units per unit tau.
        g.append(ca.vec(ca.mtimes(Xs, Dt) - 0.5 * T * f_scaled))
        lbg += [0.0] * (6 * K)
        ubg += [0.0] * (6 * K)
        g.append(Xf - Xs[:, 0] - 0.5 * T * ca.mtimes(f_scaled, w_col))
        lbg += [0.0] * 6
        ubg += [0.0] * 6
        g.append(ca.vec(a2_rel))
        lbg += [-np.inf] * K
        ubg += [1.0] * K
        # Positions in units of E_d at the LG roots, then at the extra points.
        p_rel = Xs[:3, :] * (_STATE_SCALE[0] / problem.separation_m)
        positions.append(ca.horzcat(p_rel[:, 1:], ca.mtimes(p_rel, Lt)) if extra else p_rel[:, 1:])

        start = _start_state(u)
        goal = _goal_state(u, guess.states[i])
        lo = np.tile([-np.inf, -np.inf, -np.inf, veh.v_min_mps, veh.gamma_min_rad, -np.inf], (K + 1, 1))
        hi = np.tile([np.inf, np.inf, np.inf, veh.v_max_mps, veh.gamma_max_rad, np.inf], (K + 1, 1))
        lo[0] = hi[0] = start
        xs += [ca.vec(Xs), Xf, ca.vec(Us)]
        lbx += [(lo / _STATE_SCALE).ravel(), goal / _STATE_SCALE]
        ubx += [(hi / _STATE_SCALE).ravel(), goal / _STATE_SCALE]
        ulo = np.tile([veh.thrust_min_n, -veh.alpha_max_rad, -veh.phi_max_rad], (K, 1))
        uhi = np.tile([veh.thrust_max_n, veh.alpha_max_rad, veh.phi_max_rad], (K, 1))
        lbx.append((ulo / _CONTROL_SCALE).ravel())
        ubx.append((uhi / _CONTROL_SCALE).ravel())
        Xg = np.array(guess.states[i], dtype=float)
        Xg[0] = start
        Xg[-1] = goal
        Xg[1:-1, 3] = np.clip(Xg[1:-1, 3], veh.v_min_mps, veh.v_max_mps)
        Xg[1:-1, 4] = np.clip(Xg[1:-1, 4], veh.gamma_min_rad, veh.gamma_max_rad)
        Ug = np.clip(np.asarray(guess.controls[i], dtype=float), ulo, uhi)
        x0 += [(Xg[:-1] / _STATE_SCALE).ravel(), Xg[-1] / _STATE_SCALE, (Ug / _CONTROL_SCALE).ravel()]

    for i in range(len(positions)):
        for j in range(i + 1, len(positions)):
            d = positions[i] - positions[j]
            g.append(ca.vec(ca.sum1(d * d)))
            lbg += [1.0] * (K + extra)
            ubg += [np.inf] * (K + extra)

    xs.append(t_var)
    lbx.append(np.array([_T_MIN_S / _TIME_SCALE]))
    ubx.append(np.array([np.inf]))
    x0.append(np.array([guess.T_s / _TIME_SCALE]))
    nlp = {"x": ca.vertcat(*xs), "f": t_var, "g": ca.vertcat(*g)}
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iter), "ipopt.max_wall_time": float(max_wall_time_s),
            "ipopt.tol": float(tol)}
    for k, v in {**(WARM_START_IPOPT_OPTIONS if warm_start else {}), **(ipopt_options or {})}.items():
        opts[f"ipopt.{k}"] = v
    solver = ca.nlpsol("gpm", "ipopt", nlp, opts)
    setup_time = time.perf_counter() - t_setup

    t0, c0 = time.perf_counter(), time.process_time()
    sol = solver(x0=np.concatenate(x0), lbx=np.concatenate(lbx), ubx=np.concatenate(ubx),
                 lbg=np.array(lbg), ubg=np.array(ubg))
    solve_time = time.perf_counter() - t0
    solve_cpu = time.process_time() - c0
    stats = solver.stats()
    ipopt_status = str(stats.get("return_status", "unknown"))
    status = _IPOPT_STATUS.get(ipopt_status, BaselineStatus.FAILED)

    z = np.asarray(sol["x"]).ravel()
    T_s = float(z[-1] * _TIME_SCALE)
    support = _support_points(K)
    trajectories, k = [], 0
    for u in problem.uavs:
        Xs = z[k:k + 6 * (K + 1)].reshape(K + 1, 6) * _STATE_SCALE
        k += 6 * (K + 1)
        Xf = z[k:k + 6] * _STATE_SCALE
        k += 6
        Us = z[k:k + 3 * K].reshape(K, 3) * _CONTROL_SCALE
        k += 3 * K
        trajectories.append(CollocationTrajectory(u.id, T_s, support, np.vstack((Xs, Xf)), Us))
    result = CollocationResult(
        status=status, ipopt_status=ipopt_status,
        message=f"IPOPT: {ipopt_status} after {int(stats.get('iter_count', -1))} iterations, "
                f"T = {T_s:.4f} s ({K} LG nodes, seed {guess.kind})",
        uav_ids=problem.ids, T_s=T_s, nodes=K, trajectories=tuple(trajectories),
        iterations=int(stats.get("iter_count", -1)), solve_time_s=solve_time,
        setup_time_s=setup_time, seed=guess.kind, T0_s=guess.T_s, separation_points=extra,
        stats=dict(_time_split(ca, stats, solve_time, nlp), cpu_s=solve_cpu, warm_start=warm_start))
    if verify:
        result = _with_report(result, verify_collocation(result, problem, samples=dense_samples))
    return result


def solve_collocation_refined(problem: Problem, *, rounds: int = 6, seed=None,
                              nodes: int = DEFAULT_COLLOCATION_NODES, separation_points: int = 0,
                              dense_samples: int = DEFAULT_DENSE_SAMPLES,
                              ipopt_options: dict | None = None, warm_start: bool | None = None,
                              **limits) -> CollocationResult:
    """Collocation made separated between nodes: solve, check densely, add points, repeat.

    After each solve, every interval where the dense separation falls below E_d adds its
    minimum and both ends as separation points (``separation_tau``), and IPOPT starts
    again from the last solution. Stops when the dense separation holds or after
    ``rounds`` solves. ``limits``: ``max_iter``, ``max_wall_time_s``, ``tol`` of
    :func:`solve_collocation` (per round). ``warm_start`` is that of the first round (as in
    :func:`solve_collocation`); every later round starts from the last solution, nearly
    optimal, and is always warm-started (``ipopt_options`` still win).

    Returns
    -------
    The last CollocationResult; ``solve_time_s``, ``setup_time_s`` and ``iterations`` are
    summed over the rounds, ``stats["rounds"]`` is their number. Its report has
    ``separated`` False if the rounds ran out first.
    """
    if isinstance(rounds, bool) or not isinstance(rounds, (int, np.integer)) or not 1 <= rounds <= 50:
        raise InvalidInputError("rounds", rounds, "must be an integer in [1, 50]")
    unknown = set(limits) - {"max_iter", "max_wall_time_s", "tol"}
    if unknown:
        raise InvalidInputError("limits", sorted(unknown), "unknown keyword(s)")
    user_options = dict(ipopt_options or {})
    kwargs = dict(limits, nodes=nodes, separation_points=separation_points)
    samples = dense_samples
    tau_extra = np.zeros(0)
    solve_time = setup_time = cpu = 0.0
    iterations = 0
    result = None
    for r in range(int(rounds)):
        # Every round after the first starts from the last solution, nearly optimal: a
        # cold barrier would push it back into the interior first.
        result = solve_collocation(problem, seed=seed if result is None else result,
                                   separation_tau=tau_extra if tau_extra.size else None,
                                   verify=False, ipopt_options=user_options,
                                   warm_start=warm_start if result is None else True, **kwargs)
        result = replace(result, report=verify_collocation(result, problem, samples=samples,
                                                           integrate=False))
        solve_time += result.solve_time_s
        cpu += result.stats["cpu_s"]
        setup_time += result.setup_time_s
        iterations += result.iterations
        if not result.status.solved or result.report.separated:
            break
        new = [x for v in result.report.separation_violations for x in (v[1], v[3], v[2])]
        tau_extra = np.unique(np.concatenate((tau_extra, np.asarray(new) / result.T_s)))
        tau_extra = tau_extra[(tau_extra > 0.0) & (tau_extra < 1.0)]
    stats = dict(result.stats, rounds=r + 1, cpu_s=cpu)
    # The open-loop integration only for the answer (it costs more than a small solve).
    return replace(result, solve_time_s=solve_time, setup_time_s=setup_time,
                   iterations=iterations, stats=stats,
                   report=verify_collocation(result, problem, samples=samples))


def _time_split(ca, stats: dict, solve_time: float, nlp: dict) -> dict:
    evals = sum(v for k, v in stats.items() if k.startswith("t_wall_nlp_"))
    return {"function_eval_s": float(evals), "ipopt_internal_s": float(solve_time - evals),
            "variables": int(nlp["x"].numel()), "constraints": int(nlp["g"].numel()),
            "jac_nnz": int(ca.jacobian_sparsity(nlp["g"], nlp["x"]).nnz())}


def _with_report(result: CollocationResult, report: CollocationReport) -> CollocationResult:
    return replace(result, report=report)


# ----------------------------------------------------------------------------- verification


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
    return check.margin >= -VERIFY_RTOL * vehicle_scales[check.name]


def _scales(veh) -> dict:
    """The tolerance scale of each constraint, as in ``verify.constraint_margins``."""
    _, _, scales = constraint_margins(veh, np.array([[veh.v_min_mps, 0.0, 0.0]]), np.zeros((1, 3)))
    return dict(zip(CONSTRAINT_NAMES, map(float, scales)))


def _separation(problem, result, t, kin):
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


#: Separation below E_d by less than this is round-off, m.
SEPARATION_TOL_M = 1e-3


#: RK4 steps of the open-loop check. For case 1 (K = 30 and 50) 4000 steps put the end
#: error within 0.05 m of its 32000-step value; the figure is a diagnostic of tens of
#: metres, not a precise number (the open-loop flight amplifies every difference).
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
