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

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.problem import Problem
from bcbs_ros.core.wind import is_still

from .lg import DEFAULT_COLLOCATION_NODES, differentiation_matrix, gauss_nodes, lagrange_matrix, support_points
from .results import IPOPT_STATUS, BaselineStatus, CollocationResult, CollocationStats, CollocationTrajectory
from .seeds import T_MIN_S, Guess, seed_guess
from .verification import DEFAULT_DENSE_SAMPLES, verify_collocation

__all__ = ["WARM_START_IPOPT_OPTIONS", "solve_collocation", "solve_collocation_refined"]

#: Variable scales (physical = scale * scaled): x, y, z in km, v in 10 m/s, angles in rad.
_STATE_SCALE = np.array([1000.0, 1000.0, 1000.0, 10.0, 1.0, 1.0])
#: F_T in 10 N, alpha and phi in rad.
_CONTROL_SCALE = np.array([10.0, 1.0, 1.0])
#: T in 100 s: the objective is T / 100 s, of order 1-3 for the paper's cases.
_TIME_SCALE = 100.0

#: IPOPT options for a start from a nearly optimal point (a BCBS plan, an earlier
#: collocation solution): the barrier starts small and the seed is not pushed off its
#: bounds, so IPOPT does not first move it back into the interior, which from such a seed
#: costs many iterations and can end at a worse local optimum (``bench/reproduce_paper.py``
#: measures both settings). Not faster from every seed.
WARM_START_IPOPT_OPTIONS = {"mu_init": 1e-5, "bound_push": 1e-8, "bound_frac": 1e-8}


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


def _wrap_near(angle: float, reference: float) -> float:
    """``angle + 2 pi k`` nearest ``reference``."""
    return angle + 2.0 * math.pi * round((reference - angle) / (2.0 * math.pi))


def _goal_state(uav, guess_states: np.ndarray) -> np.ndarray:
    """The goal as a state (6,), its heading unwrapped next to the guess's last heading."""
    g = uav.goal
    psi = _wrap_near(g.heading_rad, float(guess_states[-1, 5]))
    return np.array([*g.position, g.speed_mps, g.flight_path_angle_rad, psi])


def _start_state(uav) -> np.ndarray:
    """The start as a state (6,): position m, speed m/s, gamma and psi rad."""
    s = uav.start
    return np.array([*s.position, s.speed_mps, s.flight_path_angle_rad, s.heading_rad])




class _Rows:
    """The NLP being built: decision variables with bounds and start, constraint rows
    with bounds (scaled units), in the order IPOPT sees them."""

    def __init__(self):
        self.xs, self.lbx, self.ubx, self.x0 = [], [], [], []
        self.g, self.lbg, self.ubg = [], [], []

    def constrain(self, expr, count: int, lower: float, upper: float):
        self.g.append(expr)
        self.lbg += [lower] * count
        self.ubg += [upper] * count


@dataclass(frozen=True)
class _Grid:
    """The transcription's constants: K roots, the quadrature weights and the operators
    as CasADi matrices, and the extra separation points (``Lt`` None without any)."""

    K: int
    Dt: object  # D^T, (K+1, K)
    w_col: object  # LG weights (K,)
    Lt: object  # Lagrange basis at the extra points, transposed (K+1, extra), or None
    extra: int


def _uav_rows(ca, rows: _Rows, i: int, u, guess: Guess, grid: _Grid, T, separation_m: float):
    """Append UAV ``i``'s variables and rows (dynamics at the roots, Gauss quadrature to
    the goal, acceleration at the roots); return its positions in units of E_d at the
    roots, then at the extra points (3, K + extra)."""
    K, veh = grid.K, u.vehicle
    Xs = ca.MX.sym(f"X{i}", 6, K + 1)
    Xf = ca.MX.sym(f"Xf{i}", 6)
    Us = ca.MX.sym(f"U{i}", 3, K)
    f_scaled, a2_rel = _node_function(ca, veh).map(K)(Xs[:, 1:], Us)
    # Dynamics at the LG roots, in scaled state units per unit tau.
    rows.constrain(ca.vec(ca.mtimes(Xs, grid.Dt) - 0.5 * T * f_scaled), 6 * K, 0.0, 0.0)
    rows.constrain(Xf - Xs[:, 0] - 0.5 * T * ca.mtimes(f_scaled, grid.w_col), 6, 0.0, 0.0)
    rows.constrain(ca.vec(a2_rel), K, -np.inf, 1.0)
    p_rel = Xs[:3, :] * (_STATE_SCALE[0] / separation_m)

    start = _start_state(u)
    goal = _goal_state(u, guess.states[i])
    lo = np.tile([-np.inf, -np.inf, -np.inf, veh.v_min_mps, veh.gamma_min_rad, -np.inf], (K + 1, 1))
    hi = np.tile([np.inf, np.inf, np.inf, veh.v_max_mps, veh.gamma_max_rad, np.inf], (K + 1, 1))
    lo[0] = hi[0] = start
    rows.xs += [ca.vec(Xs), Xf, ca.vec(Us)]
    rows.lbx += [(lo / _STATE_SCALE).ravel(), goal / _STATE_SCALE]
    rows.ubx += [(hi / _STATE_SCALE).ravel(), goal / _STATE_SCALE]
    ulo = np.tile([veh.thrust_min_n, -veh.alpha_max_rad, -veh.phi_max_rad], (K, 1))
    uhi = np.tile([veh.thrust_max_n, veh.alpha_max_rad, veh.phi_max_rad], (K, 1))
    rows.lbx.append((ulo / _CONTROL_SCALE).ravel())
    rows.ubx.append((uhi / _CONTROL_SCALE).ravel())
    Xg = np.array(guess.states[i], dtype=float)
    Xg[0] = start
    Xg[-1] = goal
    Xg[1:-1, 3] = np.clip(Xg[1:-1, 3], veh.v_min_mps, veh.v_max_mps)
    Xg[1:-1, 4] = np.clip(Xg[1:-1, 4], veh.gamma_min_rad, veh.gamma_max_rad)
    Ug = np.clip(np.asarray(guess.controls[i], dtype=float), ulo, uhi)
    rows.x0 += [(Xg[:-1] / _STATE_SCALE).ravel(), Xg[-1] / _STATE_SCALE, (Ug / _CONTROL_SCALE).ravel()]
    return ca.horzcat(p_rel[:, 1:], ca.mtimes(p_rel, grid.Lt)) if grid.extra else p_rel[:, 1:]


def _transcribe(ca, problem: Problem, guess: Guess, K: int, tau_extra: np.ndarray) -> _Rows:
    """The whole GPM NLP: every UAV's block, the pairwise separation rows, then T."""
    # MX graph: the linear collocation rows (dense D) keep constant Jacobian blocks and the
    # nonlinear node function is an SX function mapped over the roots; the same NLP fully
    # in SX spends far longer on its symbolic Jacobian.
    _, w_lg = gauss_nodes(K)
    extra = tau_extra.size
    grid = _Grid(K, ca.DM(differentiation_matrix(K).T), ca.DM(w_lg),
                 ca.DM(lagrange_matrix(K, tau_extra).T) if extra else None, extra)
    t_var = ca.MX.sym("T")
    T = _TIME_SCALE * t_var
    rows = _Rows()
    positions = [_uav_rows(ca, rows, i, u, guess, grid, T, problem.separation_m)
                 for i, u in enumerate(problem.uavs)]
    for i in range(len(positions)):
        for j in range(i + 1, len(positions)):
            d = positions[i] - positions[j]
            rows.constrain(ca.vec(ca.sum1(d * d)), K + extra, 1.0, np.inf)
    rows.xs.append(t_var)
    rows.lbx.append(np.array([T_MIN_S / _TIME_SCALE]))
    rows.ubx.append(np.array([np.inf]))
    rows.x0.append(np.array([guess.T_s / _TIME_SCALE]))
    return rows


def _extra_tau(separation_points: int, separation_tau) -> np.ndarray:
    """The extra separation points in [-1, 1]: ``separation_points`` uniform ones, then
    ``separation_tau`` (t / T in (0, 1)) mapped there."""
    tau_extra = np.linspace(-1.0, 1.0, int(separation_points) + 2)[1:-1]
    if separation_tau is not None:
        st = np.atleast_1d(np.asarray(separation_tau, dtype=float))
        if st.ndim != 1 or not np.all((st > 0.0) & (st < 1.0)):
            raise InvalidInputError("separation_tau", separation_tau, "must be a 1-D array in (0, 1)")
        tau_extra = np.concatenate((tau_extra, 2.0 * st - 1.0))
    return tau_extra


def _checked_arguments(problem, nodes, separation_points, warm_start):
    """Validate the arguments :func:`solve_collocation` checks itself; ``warm_start`` as
    a bool or None."""
    if not isinstance(problem, Problem):
        raise InvalidInputError("problem", problem, "must be a bcbs_ros.core.problem.Problem")
    if not is_still(problem.wind_mps):
        # The transcription integrates Eq. (1) in still air; a windy problem would get a
        # plan for the wrong air mass, silently.
        raise InvalidInputError("problem.wind_mps", problem.wind_mps,
                                "the collocation baseline models still air only")
    gauss_nodes(nodes)  # validates
    if isinstance(separation_points, bool) or not isinstance(separation_points, (int, np.integer)) \
            or not 0 <= separation_points <= 20000:
        raise InvalidInputError("separation_points", separation_points, "must be an integer in [0, 20000]")
    if warm_start is not None:
        if not isinstance(warm_start, (bool, np.bool_)):
            raise InvalidInputError("warm_start", warm_start, "must be True, False or None")
        warm_start = bool(warm_start)
    return warm_start


def _ipopt_options(max_iter, max_wall_time_s, tol, warm_start: bool, ipopt_options) -> dict:
    """CasADi's ``nlpsol`` options: quiet IPOPT, its limits, the warm-start options when
    asked, then the caller's (which win)."""
    opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.max_iter": int(max_iter), "ipopt.max_wall_time": float(max_wall_time_s),
            "ipopt.tol": float(tol)}
    for k, v in {**(WARM_START_IPOPT_OPTIONS if warm_start else {}), **(ipopt_options or {})}.items():
        opts[f"ipopt.{k}"] = v
    return opts


def _trajectories(problem: Problem, z: np.ndarray, K: int, T_s: float) -> tuple:
    """The CollocationTrajectory of every UAV from IPOPT's solution ``z`` (scaled)."""
    support = support_points(K)
    trajectories, k = [], 0
    for u in problem.uavs:
        Xs = z[k:k + 6 * (K + 1)].reshape(K + 1, 6) * _STATE_SCALE
        k += 6 * (K + 1)
        Xf = z[k:k + 6] * _STATE_SCALE
        k += 6
        Us = z[k:k + 3 * K].reshape(K, 3) * _CONTROL_SCALE
        k += 3 * K
        trajectories.append(CollocationTrajectory(u.id, T_s, support, np.vstack((Xs, Xf)), Us))
    return tuple(trajectories)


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
        defaults apart from ``ipopt_options``. ``stats.warm_start`` says which ran.

    Returns
    -------
    CollocationResult. Numerical failure is a status, never an exception.
    """
    warm_start = _checked_arguments(problem, nodes, separation_points, warm_start)
    try:
        import casadi as ca
    except ImportError as exc:  # pragma: no cover - the bench extra is optional
        raise ImportError("the collocation baseline needs CasADi: pip install 'bcbs_ros[bench]'") from exc

    t_setup = time.perf_counter()
    guess = seed_guess(problem, seed, nodes)
    if warm_start is None:
        warm_start = guess.kind != "straight_line"
    K = int(nodes)
    tau_extra = _extra_tau(separation_points, separation_tau)
    rows = _transcribe(ca, problem, guess, K, tau_extra)
    nlp = {"x": ca.vertcat(*rows.xs), "f": rows.xs[-1], "g": ca.vertcat(*rows.g)}
    solver = ca.nlpsol("gpm", "ipopt", nlp, _ipopt_options(max_iter, max_wall_time_s, tol, warm_start,
                                                           ipopt_options))
    setup_time = time.perf_counter() - t_setup

    t0, c0 = time.perf_counter(), time.process_time()
    sol = solver(x0=np.concatenate(rows.x0), lbx=np.concatenate(rows.lbx), ubx=np.concatenate(rows.ubx),
                 lbg=np.array(rows.lbg), ubg=np.array(rows.ubg))
    solve_time = time.perf_counter() - t0
    solve_cpu = time.process_time() - c0
    ipopt = solver.stats()
    ipopt_status = str(ipopt.get("return_status", "unknown"))
    z = np.asarray(sol["x"]).ravel()
    T_s = float(z[-1] * _TIME_SCALE)
    result = CollocationResult(
        status=IPOPT_STATUS.get(ipopt_status, BaselineStatus.FAILED), ipopt_status=ipopt_status,
        message=f"IPOPT: {ipopt_status} after {int(ipopt.get('iter_count', -1))} iterations, "
                f"T = {T_s:.4f} s ({K} LG nodes, seed {guess.kind})",
        uav_ids=problem.ids, T_s=T_s, nodes=K, trajectories=_trajectories(problem, z, K, T_s),
        iterations=int(ipopt.get("iter_count", -1)), solve_time_s=solve_time,
        setup_time_s=setup_time, seed=guess.kind, T0_s=guess.T_s, separation_points=tau_extra.size,
        stats=_stats(ca, ipopt, solve_time, solve_cpu, nlp, warm_start))
    if verify:
        result = replace(result, report=verify_collocation(result, problem, samples=dense_samples))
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
    summed over the rounds, ``stats.rounds`` is their number (``stats.cpu_s`` summed too). Its report has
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
        cpu += result.stats.cpu_s
        setup_time += result.setup_time_s
        iterations += result.iterations
        if not result.status.solved or result.report.separated:
            break
        new = [x for v in result.report.separation_violations for x in (v[1], v[3], v[2])]
        tau_extra = np.unique(np.concatenate((tau_extra, np.asarray(new) / result.T_s)))
        tau_extra = tau_extra[(tau_extra > 0.0) & (tau_extra < 1.0)]
    stats = replace(result.stats, rounds=r + 1, cpu_s=cpu)
    # The open-loop integration only for the answer (it costs more than a small solve).
    return replace(result, solve_time_s=solve_time, setup_time_s=setup_time,
                   iterations=iterations, stats=stats,
                   report=verify_collocation(result, problem, samples=samples))


def _stats(ca, ipopt: dict, solve_time: float, solve_cpu: float, nlp: dict, warm_start: bool) -> CollocationStats:
    """The solve's CollocationStats from IPOPT's own timers (``t_wall_nlp_*``: function
    evaluations) and the NLP's size."""
    evals = sum(v for k, v in ipopt.items() if k.startswith("t_wall_nlp_"))
    return CollocationStats(function_eval_s=float(evals), ipopt_internal_s=float(solve_time - evals),
                            cpu_s=solve_cpu, variables=int(nlp["x"].numel()), constraints=int(nlp["g"].numel()),
                            jac_nnz=int(ca.jacobian_sparsity(nlp["g"], nlp["x"]).nnz()), warm_start=warm_start)
