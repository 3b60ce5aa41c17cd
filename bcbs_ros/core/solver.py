"""The BCBS solve loop: start, working set, SLSQP, verify, refine, repeat.

1. Start (:mod:`bcbs_ros.core.guess`): by default straight lines bent sideways at
   mid-flight so that the symmetric mid-air collision is broken, T near distance / v.
2. Working set: SLSQP sees only the rows whose slack is below ``active_threshold`` (a
   few percent of all rows), with their exact Jacobian. After each SLSQP run every row
   is re-checked; violated or nearly active rows join and SLSQP runs again from there.
3. Starting curvature: SLSQP starts its quasi-Newton matrix at the identity; solving in
   ``z`` with ``x = x0 + M z``, ``M^T (c J^T J + eps I) M = I`` (J: the working set's
   Jacobian) makes that identity mean the Gauss-Newton curvature of the rows, scaled
   down by c to the size of the Lagrangian's curvature.
4. Rows are shifted by ``row_margin`` so that the answer satisfies them with room for
   SLSQP's own tolerance.
5. Verification (:mod:`bcbs_ros.core.verify`) on a dense grid and the separation
   certificate. Where it finds a violation between nodes, that tau joins the grids and
   the loop goes on. Only a verified plan is a success.
6. Degree above 6: solve at 6 first (then 10 on the way to a higher degree),
   elevate, solve again: each step starts from a plan already near its optimum.
7. A round that crossed unseen rows far restarts part of the way back along its step
   (not at its start), and an SLSQP run whose T has stalled is stopped (``stall_*``
   options): at high degree both cut hundreds of iterations of slow creep.
8. A budget that runs out after a degree of the chain gave a verified plan returns that
   plan (``anytime``): a planner asked for degree 16 flies a verified degree-10 plan
   rather than none.
"""
from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg
from scipy.optimize import minimize

from . import bernstein
from .errors import InvalidInputError
from .guess import initial_guess
from .grids import closest_approach_tau, merge_tau
from .interior import InteriorResult, barrier_weights, carry_multipliers, interior_point
from .nlp import CooperativeNlp, Selection
from .problem import Problem
from .result import PlanResult, SolveStatus, VerificationReport
from .verify import DEFAULT_SAMPLES, verify, verify_with_margins, VERIFY_RTOL

_log = logging.getLogger(__name__)

#: Values of ``SolverOptions.optimizer``.
OPTIMIZERS = ("slsqp", "interior")
#: Slack push of the interior solve (``interior_point``'s ``slack_push``) at its start and
#: after a refinement. The start is the lower degree's optimum, on its node rows and on
#: the separation rows of its margin: case 1 at n = 16 took 24 / 22 / 17 steps with a
#: start push of 0 / 1e-5 / 1e-4; refinement rounds 3-26 with 0, 2-17 with 1e-5.
INTERIOR_START_PUSH = 1e-4
INTERIOR_REFINE_PUSH = 1e-5

#: Fractions of a crossing round's step tried, largest first, before reverting to its start.
BACKTRACK_STEPS = (0.5, 0.25, 0.125)


@dataclass(frozen=True)
class SolverOptions:
    """Tuning of :func:`solve`; the defaults are what measured best (README, bench/).

    Attributes
    ----------
    initial_guess : ``"offset"`` (default) or ``"paper"`` (Eq. (21)-(24)).
    fallback_guesses : starts tried in turn when a start gives no verified plan (within
        the budget); ``()`` for none.
    fallback_degree_step : then, once more with every degree raised by this much (0: off).
        A start near the edge of the envelope (a steep descent at high speed, say) can need
        a pull-up that a degree-6 curve cannot draw; the result's degrees say what was used.
    ftol : SLSQP's tolerance on the objective and constraint violation.
    time_tol_s : the objective is scaled so that SLSQP's ``ftol`` on it is this change of T, s.
    row_margin : path rows are imposed as ``g >= row_margin`` (scaled units: 1e-4 of
        v_max^2, of a_max^2, of alpha_max ...), so the plan keeps that room between nodes.
    separation_margin : the same for separation rows, in units of E_d^2 (1e-4: 1.5 cm
        at 300 m). Larger margins were tried twice: 3e-3 saved a refinement round on some
        circles and cost one on others (287034f); 2e-3 one round fewer on N = 10, one more
        at n = 16/20 (README, 2ad1523).
    active_threshold : path rows with scaled slack below it are in the working set.
    separation_threshold : the same for separation rows (0.3: closer than 1.14 E_d). Wider
        than the path band because a new degree of freedom that bends a path toward a
        neighbour is invisible to SLSQP until a separation row sees it.
    large_fleet_uavs, large_fleet_separation_threshold : with at least that many UAVs the
        separation band is the second value (3.0: closer than 2 E_d) from the first round.
        At 0.3 SLSQP steered unwatched pairs of the N = 24 circle through each other round
        after round, each working set rebuilt from the point just reached, and gave no
        plan in 300-600 s; at 3.0 a certified plan in 8.6 s CPU. For N <= 16 the wide band
        cost 1.6-2.9x, so it is kept for large fleets (measured 2026-12-15, bench/scaling.py).
    separation_nodes : uniform tau of the separation rows before refinement.
    max_rounds : working-set / refinement rounds before giving up.
    max_iterations : SLSQP iterations per round.
    warm_start_degrees : degrees solved first, in order, when a UAV's degree is higher (empty: off).
        (6, 10): n = 20 straight from the n = 10 plan took 202 iterations, through n = 16
        as well 302, same T to 1 ms (with the stall rule below).
    precondition : use the starting-curvature change of variables.
    precondition_eps : the regularisation in M^T (c J^T J + eps I) M = I (larger: fewer
        iterations, T up to 0.3 % worse, measured).
    precondition_scale : c in that formula. SLSQP's quasi-Newton matrix stands for the
        Hessian of the Lagrangian, whose largest eigenvalue measured about 3 on case 1 and
        n = 10 (finite differences, multipliers from NNLS) against 470-1 140 for J^T J of
        the same working sets; with c = 1 its first steps were short. 0.03 measured 6
        instead of 12 iterations on case 1, 13 instead of 40 on the 10-UAV circle, 80
        instead of 132 at n = 10 (same T to 5 ms). A finite-difference Lagrangian Hessian in
        its place (tried at n = 16, once per round and at every iteration) still crept
        along the speed limits, at the cost of n_vars Jacobians per use.
    backtrack_steps : after a round that crossed unseen rows by more than 10 % of a limit,
        the next round starts at the largest of these fractions of that round's step whose
        crossing is below 10 % (else at the round's start). Reverting all the way threw
        away long rounds at high degree: 710 -> 533 iterations at n = 16, 1388 -> 976 at
        n = 20 (same T to 7 ms).
    stall_window, stall_time_s : an SLSQP run stops once T has fallen by less than
        ``stall_time_s`` over the last ``stall_window`` iterates that (nearly) satisfy the
        working set (0: off). At degrees 16-20 SLSQP creeps along the speed limits with a
        fraction of a millisecond of T per iteration for hundreds of iterations; the rule
        cuts that tail: n = 16 206 instead of 428 iterations, T 191.866 s instead of
        191.821 s; n = 20 202 instead of 652, T 191.654 s instead of 191.568 s. Case 1
        and the circles never stall; n = 10 74 instead of 80 iterations, same T to 1 ms.
        Every plan is still verified; the result's message says when the last SLSQP run
        stopped on a stall. The interior optimizer applies the same rule to its last
        barrier problem (perturbed case-1 starts at n = 16: 25-64 instead of up to 100
        steps per round, T at most 0.04 s higher).
    stall_feasibility : iterates whose working-set rows miss their margin by more than this
        (scaled units) do not count for the stall rule (SLSQP is still repairing them).
    verify_samples : dense grid of the final check, per UAV.
    optimizer : ``"slsqp"`` (default) or ``"interior"``: what solves the requested degree
        (the warm-start chain's lower degrees always use SLSQP, and with ``"interior"``
        only the chain's first degree is solved). ``"interior"`` is the
        primal-dual interior-point method of :mod:`bcbs_ros.core.interior`, for quality
        mode: case 1 at n = 16, m = 100 in 17 steps where SLSQP needs 206 iterations
        (docs/reproduction.md). Its node rows are imposed with
        ``interior_row_margin``, its separation rows on the uniform grid plus rows packed
        around the start's closest approaches.
    interior_row_margin : path-row margin of the interior solve (scaled units as
        ``row_margin``). 5e-4 (0.008 m/s of speed) covers the speed overshoot between 100
        nodes at n = 16 (0.005 m/s measured with 1e-4), so no refinement round is needed.
    interior_mu0, interior_mu_stop : first and last barrier parameter (scaled row units).
        On case 1 at n = 16: starting at 1e-4 cost 2 more steps (19 instead of 17); stopping
        at 1e-9 instead of 1e-6 took 31 steps for T = 191.796 s instead of 191.824 s.
    interior_max_iterations : Newton steps per interior solve.
    interior_max_rounds : interior solves (refinement rounds) before SLSQP takes over from
        the same start. On the paper's cases at n = 16 one round sufficed but for case 13
        (two); a solve that does not settle in 4 is not going to (case 5 from the raw
        guess: 12 rounds of 100 steps, 5 s).
    anytime : when ``budget_s`` runs out after a lower degree of the warm-start chain gave
        a verified plan, return that plan (elevated to the requested degree: the same
        curve, so the same verification) as a success instead of nothing. Case 1 at
        n = 16 with a 0.25 s budget then flies the verified n = 10 plan, 0.7 % longer
        than the n = 16 one, instead of keeping the old plan (bench/quality_mode.py).
    """

    initial_guess: str = "offset"
    fallback_guesses: tuple = ("paper",)
    fallback_degree_step: int = 2
    ftol: float = 1e-5
    time_tol_s: float = 2e-3
    row_margin: float = 1e-4
    separation_margin: float = 1e-4
    active_threshold: float = 0.1
    separation_threshold: float = 0.3
    large_fleet_uavs: int = 20
    large_fleet_separation_threshold: float = 3.0
    separation_nodes: int = 200
    max_rounds: int = 12
    max_iterations: int = 400
    warm_start_degrees: tuple = (6, 10)
    precondition: bool = True
    precondition_eps: float = 1e-3
    precondition_scale: float = 0.03
    backtrack_steps: tuple = BACKTRACK_STEPS
    stall_window: int = 10
    stall_time_s: float = 0.01
    stall_feasibility: float = 1e-3
    verify_samples: int = DEFAULT_SAMPLES
    optimizer: str = "slsqp"
    interior_row_margin: float = 5e-4
    interior_mu0: float = 3e-5
    interior_mu_stop: float = 1e-6
    interior_max_iterations: int = 100
    interior_max_rounds: int = 4
    anytime: bool = True

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise InvalidInputError("optimizer", self.optimizer, f"must be one of {', '.join(map(repr, OPTIMIZERS))}")
        if self.initial_guess not in ("offset", "paper"):
            raise InvalidInputError("initial_guess", self.initial_guess, "must be 'offset' or 'paper'")
        for g in self.fallback_guesses:
            if g not in ("offset", "paper"):
                raise InvalidInputError("fallback_guesses", self.fallback_guesses,
                                        "each must be 'offset' or 'paper'")
        for name in ("ftol", "time_tol_s", "row_margin", "separation_margin", "active_threshold",
                     "separation_threshold", "large_fleet_separation_threshold",
                     "precondition_eps", "precondition_scale", "stall_time_s", "stall_feasibility",
                     "interior_row_margin", "interior_mu0", "interior_mu_stop"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InvalidInputError(name, v, "must be a finite number > 0")
        for name, low in (("separation_nodes", 2), ("fallback_degree_step", 0), ("max_rounds", 1),
                          ("large_fleet_uavs", 2),
                          ("max_iterations", 1), ("stall_window", 0), ("verify_samples", 100),
                          ("interior_max_iterations", 1), ("interior_max_rounds", 1)):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise InvalidInputError(name, v, f"must be an integer >= {low}")
        for name in ("precondition", "anytime"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidInputError(name, getattr(self, name), "must be True or False")
        if self.interior_mu_stop > self.interior_mu0:
            raise InvalidInputError("interior_mu_stop", self.interior_mu_stop,
                                    f"must not exceed interior_mu0 = {self.interior_mu0:g}")
        steps = self.backtrack_steps
        if not isinstance(steps, tuple) or not all(
                isinstance(t, (int, float)) and not isinstance(t, bool) and 0 < t < 1 for t in steps):
            raise InvalidInputError("backtrack_steps", steps, "must be a tuple of fractions in (0, 1)")


#: A round that crosses an unseen row by more than this (scaled units: 10 % of a limit,
#: or a separation 5 % short) restarts part of the way back along its step
#: (:func:`_backtrack`); a smaller crossing is repaired from where it ended, which keeps
#: the progress made.
REVERT_VIOLATION = 0.1


class _BudgetExceeded(Exception):
    pass


class _Clock:
    def __init__(self, budget_s):
        self.start = time.perf_counter()
        self.deadline = None if budget_s is None else self.start + budget_s

    def check(self):
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise _BudgetExceeded

    def elapsed(self):
        return time.perf_counter() - self.start


def _check_budget(budget_s):
    if budget_s is None:
        return None
    if isinstance(budget_s, bool) or not isinstance(budget_s, (int, float)) \
            or not math.isfinite(budget_s) or budget_s <= 0:
        raise InvalidInputError("budget_s", budget_s, "must be a finite number of seconds > 0, or None")
    return float(budget_s)


def _separation_band(problem: Problem, opts: "SolverOptions") -> float:
    """The separation row band of the working set for this fleet size."""
    if len(problem.uavs) >= opts.large_fleet_uavs:
        return opts.large_fleet_separation_threshold
    return opts.separation_threshold


def _working_set(nlp: CooperativeNlp, rows: np.ndarray, opts: "SolverOptions") -> np.ndarray:
    """Flat indices of the rows SLSQP sees at a point whose rows are ``rows``: every path
    row with scaled slack below ``active_threshold``, every separation row below
    :func:`_separation_band`, except the constants fixed by the boundary.

    A band, not just the nearest rows: thinning it to the local minima of each row
    (tried) let SLSQP cross the rows it did not see and cost more rounds.
    """
    keep = np.empty(rows.shape, dtype=bool)
    keep[: nlp.n_path_rows] = rows[: nlp.n_path_rows] < opts.active_threshold
    keep[nlp.n_path_rows :] = rows[nlp.n_path_rows :] < _separation_band(nlp.problem, opts)
    return np.flatnonzero(keep & ~nlp.constant_rows)


def _slsqp_round(nlp: CooperativeNlp, x_start, sel: Selection, opts: SolverOptions, clock: _Clock):
    """One SLSQP run on the working set; returns (x, OptimizeResult)."""
    n = nlp.n_vars
    if opts.precondition and sel.size:
        J0 = nlp.jacobian(x_start, sel)
        H = opts.precondition_scale * (J0.T @ J0) + opts.precondition_eps * np.eye(n)
        L = scipy.linalg.cholesky(H, lower=True)
        M = scipy.linalg.solve_triangular(L, np.eye(n), lower=True).T  # M = L^-T
    else:
        M = np.eye(n)
    T_floor_fraction = 0.05  # x[0] = T / T_ref stays above 5 % of the start: T never reaches 0.
    margins = np.full(sel.size, opts.row_margin)
    margins[sel.n_path :] = opts.separation_margin

    def x_of(z):
        return x_start + M @ z

    # SLSQP stops when the objective changes by less than ftol: weight T so that this
    # means a change of time_tol_s in T.
    weight = opts.ftol * nlp.T_ref / opts.time_tol_s

    def fun(z):
        return weight * float(x_start[0] + M[0] @ z)

    grad = weight * M[0]

    def cons(z):
        clock.check()
        x = x_of(z)
        return np.concatenate((nlp.rows(x, sel) - margins, [x[0] - T_floor_fraction]))

    def cons_jac(z):
        clock.check()
        J = nlp.jacobian(x_of(z), sel) @ M
        return np.vstack((J, M[0:1]))

    history = []  # T of the iterates that (nearly) satisfy the working set, s
    stalled = []

    def callback(zk):
        # Stop once T has improved by less than stall_time_s over the last stall_window
        # such iterates: the tail of a slow creep along the limits.
        x = x_of(zk)
        if sel.size and np.min(nlp.rows(x, sel) - margins) < -opts.stall_feasibility:
            return
        history.append(nlp.T_of(x))
        w = opts.stall_window
        if len(history) > w and history[-w - 1] - history[-1] < opts.stall_time_s:
            stalled.append(zk.copy())
            raise StopIteration

    res = minimize(fun, np.zeros(n), jac=lambda z: grad, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                   callback=callback if opts.stall_window else None,
                   options={"ftol": opts.ftol, "maxiter": opts.max_iterations})
    if stalled:
        res.x = stalled[0]
        res.status, res.success, res.message = 0, True, f"T stalled, improved by < {opts.stall_time_s:g} s " \
            f"over {opts.stall_window} iterations"
        res.stalled = True
    return x_of(res.x), res


def _backtrack(nlp: CooperativeNlp, x_prev: np.ndarray, x_end: np.ndarray, opts: SolverOptions) -> np.ndarray:
    """The start of the next round after a round from ``x_prev`` ended at ``x_end`` far
    across rows it did not see: the point ``x_prev + t (x_end - x_prev)`` with the largest
    ``t`` of ``opts.backtrack_steps`` whose every row is finite and crossed by at most
    ``REVERT_VIOLATION``, else ``x_prev``. A long round at a high degree makes most of its
    progress in directions the crossed rows do not limit: reverting all of it threw away
    hundreds of iterations (bench/bench_solver.py, n = 16 and 20).
    """
    keep = ~nlp.constant_rows
    for t in opts.backtrack_steps:
        x_t = x_prev + t * (x_end - x_prev)
        rows = nlp.all_rows(x_t)[keep]
        if np.all(np.isfinite(rows)) and rows.min() >= -REVERT_VIOLATION:
            return x_t
    return x_prev


def _refine_grids(problem, nlp, x, opts):
    """New (path_tau, sep_tau) with the points where the dense check or the certificate
    found a violation, or None when the plan verifies. Also returns the report."""
    T = nlp.T_of(x)
    cps = nlp.control_points(x)
    report, (tau, margins, _, scales) = verify_with_margins(problem, T, cps, samples=opts.verify_samples)
    if report.ok:
        return None, report
    path_tau, sep_tau = nlp.path_tau, nlp.sep_tau
    violated = margins < -VERIFY_RTOL * scales[:, None, :] * 0.5  # (N, samples, constraints)
    new_path = tau[np.any(violated, axis=(0, 2))]
    if new_path.size:
        # Only the worst few per stretch: neighbours of a dense violation are redundant.
        new_path = new_path[:: max(1, new_path.size // 20)]
        # And the deepest point of every violated stretch, which a subsample can miss
        # (n = 16: one refinement round fewer).
        padded = np.pad(margins, ((0, 0), (1, 1), (0, 0)), mode="edge")
        deepest = (margins <= padded[:, :-2]) & (margins <= padded[:, 2:]) & violated
        new_path = np.union1d(new_path, tau[np.any(deepest, axis=(0, 2))])
    new_sep = []
    if not report.separation.certified:
        new_sep.append(report.separation.t_s / T)
        # Also the local minima of the dense separation below E_d (+margin).
        pos = np.stack([bernstein.evaluate(P, tau) for P in cps])
        d2 = np.stack([np.einsum("ka,ka->k", pos[i] - pos[j], pos[i] - pos[j])
                       for i, j in nlp.pairs])
        E2 = problem.separation_m**2 * (1 + 2 * opts.row_margin)
        for row in d2:
            idx = np.flatnonzero((row[1:-1] < row[:-2]) & (row[1:-1] <= row[2:]) & (row[1:-1] < E2)) + 1
            new_sep.extend(tau[idx])
    path_tau = np.union1d(path_tau, new_path)
    sep_tau = np.union1d(sep_tau, np.asarray(new_sep, dtype=float))
    return (path_tau, sep_tau), report


def _solve_fixed_degree(problem: Problem, x0_cps, T0, opts: SolverOptions, clock: _Clock, stats: dict):
    """Working-set loop at the problem's own degrees from control points x0_cps."""
    path_tau = bernstein.lgl_nodes(problem.nodes)
    sep_tau = np.linspace(0.0, 1.0, opts.separation_nodes)
    nlp = CooperativeNlp(problem, path_tau, sep_tau, T_ref=T0)
    x = nlp.pack(T0, x0_cps)
    selected = _working_set(nlp, nlp.all_rows(x), opts)
    iterations = 0
    report = None
    last = None
    best_violation = math.inf
    for rnd in range(opts.max_rounds):
        sel = Selection.from_flat(nlp, selected)
        stats.setdefault("working_set_rows", []).append(int(sel.size))
        x_prev = x
        x, last = _slsqp_round(nlp, x, sel, opts, clock)
        iterations += int(last.nit)
        rows = nlp.all_rows(x)
        finite = np.all(np.isfinite(rows))
        violated = ~(rows >= -opts.ftol) & ~nlp.constant_rows
        worst = -float(np.min(rows[~nlp.constant_rows])) if finite else math.inf
        if violated.any() and last.status != 0 and worst > 0.9 * best_violation:
            # SLSQP failed and the crossing did not shrink: more rounds would repeat this
            # one. Give the remaining budget to another start instead.
            break
        best_violation = min(best_violation, worst)
        if violated.any():
            # Rows outside the working set were crossed. Add them (and those near them);
            # from a point far across them (or not finite) go part of the way back along
            # the step (_backtrack): such a point is a poor start and may not be finite.
            grow = _working_set(nlp, rows, opts) if finite \
                else np.flatnonzero(violated & ~nlp.constant_rows)
            selected = np.union1d(selected, grow)
            if not finite or rows[~nlp.constant_rows].min() < -REVERT_VIOLATION:
                x = _backtrack(nlp, x_prev, x, opts)
            continue
        grids, report = _refine_grids(problem, nlp, x, opts)
        if grids is None:
            stats["rounds"] = rnd + 1
            return nlp, x, last, iterations, report, rnd + 1
        nlp = CooperativeNlp(problem, grids[0], grids[1], T_ref=T0)
        selected = _working_set(nlp, nlp.all_rows(x), opts)
        stats["refinements"] = stats.get("refinements", 0) + 1
    stats["rounds"] = opts.max_rounds
    if report is None:
        T = nlp.T_of(x)
        report = verify(problem, T, nlp.control_points(x), samples=opts.verify_samples) \
            if math.isfinite(T) and T > 0 else None
    return nlp, x, last, iterations, report, opts.max_rounds


def _solve_fixed_degree_interior(problem: Problem, x0_cps, T0, opts: SolverOptions, clock: _Clock, stats: dict):
    """:func:`_solve_fixed_degree` with the interior-point method: every row at once,
    then the dense check; points it finds violated join the grids and the solve goes on
    from there (multipliers carried over, barrier parameter at its last value)."""
    path_tau = bernstein.lgl_nodes(problem.nodes)
    uniform = np.linspace(0.0, 1.0, opts.separation_nodes)
    nlp = CooperativeNlp(problem, path_tau, uniform, T_ref=T0)
    x = nlp.pack(T0, x0_cps)
    if len(problem.uavs) > 1:
        packed = closest_approach_tau(nlp.control_points(x), problem.separation_m,
                                      grid_spacing=1.0 / (opts.separation_nodes - 1))
        if packed.size:
            nlp = CooperativeNlp(problem, path_tau, merge_tau(uniform, packed), T_ref=T0)
            x = nlp.pack(T0, x0_cps)
    z = None
    mu = opts.interior_mu0
    push = INTERIOR_START_PUSH
    iterations = 0
    rounds = min(opts.max_rounds, opts.interior_max_rounds)
    rnd = 0
    while True:
        margins = np.full(nlp.n_rows, opts.interior_row_margin)
        margins[nlp.n_path_rows :] = opts.separation_margin
        x, z, last = interior_point(nlp, x, margins=margins, mu0=mu, mu_stop=opts.interior_mu_stop,
                                    max_iterations=opts.interior_max_iterations, multipliers=z,
                                    weights=barrier_weights(nlp, opts.separation_nodes),
                                    check=clock.check, slack_push=push,
                                    stall_window=opts.stall_window, stall_time_s=opts.stall_time_s)
        rnd += 1
        iterations += last.nit
        stats.setdefault("interior_iterations", []).append(last.nit)
        if last.status == 4:  # a start that is not finite: nothing to verify
            return nlp, x, last, iterations, None, rnd
        grids, report = _refine_grids(problem, nlp, x, opts)
        if grids is None or last.status in (2, 3) or rnd == rounds:
            # Verified; or a run that found no step (another round from the same point
            # would repeat it); or the last round. Unverified: SLSQP takes over.
            stats["rounds"] = rnd
            return nlp, x, last, iterations, report, rnd
        new = CooperativeNlp(problem, grids[0], grids[1], T_ref=T0)
        z = carry_multipliers(nlp, new, z)
        nlp = new
        mu, push = opts.interior_mu_stop, INTERIOR_REFINE_PUSH
        stats["refinements"] = stats.get("refinements", 0) + 1


def _optimizer_name(last) -> str:
    return "interior point" if isinstance(last, InteriorResult) else "SLSQP"


def _failure_message(report, last):
    parts = []
    if last is not None and not last.success:
        parts.append(f"{_optimizer_name(last)}: {last.message}")
    if report is not None:
        bad = [c for c in report.constraints if c.violation > 0]
        for c in sorted(bad, key=lambda c: -c.violation / max(abs(c.limit), 1e-9))[:3]:
            parts.append(f"{c.name} violated by {c.violation:.3g} {c.unit} ({c.uav_id}, t = {c.t_s:.1f} s)")
        sep = report.separation
        if not sep.certified:
            parts.append(f"separation {sep.status}: {sep.min_lower_bound_m:.1f} m < E_d = "
                         f"{sep.separation_m:g} m ({sep.pair[0]}-{sep.pair[1]}, t = {sep.t_s:.1f} s)")
    return "; ".join(parts) or "no feasible plan found"


def _check_warm_start(problem: Problem, warm_start):
    """``warm_start`` as (T s, [per UAV (n+1, 3) array or None]); raises InvalidInputError."""
    try:
        T, rows = warm_start
        T = float(T)
    except (TypeError, ValueError):
        raise InvalidInputError("warm_start", warm_start, "must be (T_s, [control points per UAV or None])") from None
    if not math.isfinite(T) or T <= 0.0:
        raise InvalidInputError("warm_start T_s", T, "must be finite and > 0 s")
    rows = list(rows)
    if len(rows) != len(problem.uavs):
        raise InvalidInputError("warm_start control points", len(rows), f"need one entry per UAV "
                                                                         f"({len(problem.uavs)})")
    out = []
    for u, P in zip(problem.uavs, rows):
        if P is None:
            out.append(None)
            continue
        P = np.asarray(P, dtype=float)
        n = max(u.degree)
        if u.degree != (n, n, n) or P.shape != (n + 1, 3) or not np.all(np.isfinite(P)):
            raise InvalidInputError(f"warm_start control points of {u.id}", P.shape,
                                    f"must be finite, shape ({n + 1}, 3), for a UAV of one degree on every axis "
                                    f"(its degrees: {u.degree})")
        out.append(P)
    if all(P is None for P in out):
        return None
    return T, out


@dataclass(frozen=True)
class _Verified:
    """A verified plan of a warm-start chain, kept for an ``anytime`` result."""

    degree: int
    T_s: float
    control_points: list  # per UAV (n_low+1, 3), m
    report: VerificationReport
    iterations: int  # SLSQP iterations of the attempt up to this plan
    rounds: int  # working-set / refinement rounds of the stage that gave it


def _solve_fixed_degree_quality(problem: Problem, x0_cps, T0, opts: SolverOptions, clock: _Clock, stats: dict):
    """The interior solve, and SLSQP from the same start if it gave no verified plan or
    took no step: the interior optimizer may be slower to fail, never less likely to give
    a plan, and a run that stopped at once does not return its start as an optimum. A
    verified plan of a run that hit its iteration limit is kept, as SLSQP's are ("verified,
    optimality not confirmed"): a perturbed case-1 start crept 3 ms of T per step to
    194.407 s in 100 steps, where SLSQP from the start then took 4 s for 194.352 s."""
    nlp, x, last, it, report, rounds = _solve_fixed_degree_interior(problem, x0_cps, T0, opts, clock, stats)
    if it > 0 and report is not None and report.ok:
        stats["optimizer"] = "interior"
        return nlp, x, last, it, report, rounds
    _log.info("interior solve gave no verified plan (%s); SLSQP from the same start",
              _failure_message(report, last) if report is not None and not report.ok else last.message)
    stats["interior_fallback"] = True
    nlp, x, last, it2, report, rounds = _solve_fixed_degree(problem, x0_cps, T0, opts, clock, stats)
    return nlp, x, last, it + it2, report, rounds


def _final_stage(opts: SolverOptions, from_verified: bool):
    """The fixed-degree loop that solves the requested degree. The interior optimizer is
    used from a verified lower-degree plan or a warm start only: from the raw initial
    guess it was 2-20x slower than SLSQP at degree 6 and failed on case 5."""
    if opts.optimizer == "interior" and from_verified:
        return _solve_fixed_degree_quality
    return _solve_fixed_degree


def _attempt(problem: Problem, method: str, opts: SolverOptions, clock: _Clock, stats: dict, warm=None,
             verified: list | None = None):
    """One full solve from the start ``method``: the degree chain, then the target degree.
    With ``warm`` (checked by :func:`_check_warm_start`): its T and curves, the others
    from ``method``, at the target degree at once (a warm curve is already there).
    Each verified plan of the chain is appended to ``verified`` (a :class:`_Verified`).

    Returns (nlp, x, last SLSQP result, iterations, report).
    """
    iterations = 0
    T0, cps0 = initial_guess(problem, method=method)
    if warm is not None:
        T0 = warm[0]
        cps0 = [list(cps0[k]) if P is None else [P[:, 0], P[:, 1], P[:, 2]] for k, P in enumerate(warm[1])]
        stats["warm_start"] = [P is not None for P in warm[1]]
        nlp, x, last, it, report, _ = _final_stage(opts, True)(problem, cps0, T0, opts, clock, stats)
        return nlp, x, last, it, report
    top = max(max(u.degree) for u in problem.uavs)
    chain = [d for d in opts.warm_start_degrees if d < top]
    if opts.optimizer == "interior":
        # The interior solve needs a verified start, not one near its optimum: a degree-10
        # stage between cost 0.17 s and saved no Newton step (case 1, n = 16).
        chain = chain[:1]
    warm_its = []
    from_verified = False
    for i, d in enumerate(chain):
        low = replace(problem, uavs=tuple(replace(u, degree=tuple(min(k, d) for k in u.degree))
                                          for u in problem.uavs))
        if i == 0:
            T0, cps0 = initial_guess(low, method=method)
        nlp_l, x_l, _, it_l, rep_l, rounds_l = _solve_fixed_degree(low, cps0, T0, opts, clock, {})
        iterations += it_l
        warm_its.append(it_l)
        if rep_l is None or not rep_l.ok:
            # No verified plan at the lower degree: it is no start for the higher one.
            T0, cps0 = initial_guess(problem, method=method)
            break
        from_verified = True
        if verified is not None:
            verified.append(_Verified(d, nlp_l.T_of(x_l), nlp_l.control_points(x_l), rep_l, iterations, rounds_l))
        # Elevation keeps the curve: the next degree starts where this one ended.
        T0 = nlp_l.T_of(x_l)
        nxt = chain[i + 1] if i + 1 < len(chain) else top
        cps0 = [[bernstein.elevate(axis, min(u.degree[a], nxt))[:, 0] for a, axis in enumerate(axes)]
                for axes, u in zip(nlp_l.axis_control_points(x_l), problem.uavs)]
    if warm_its:
        stats["warm_start_iterations"] = warm_its
        stats["warm_start_degrees"] = tuple(chain[: len(warm_its)])
    nlp, x, last, it, report, _ = _final_stage(opts, from_verified)(problem, cps0, T0, opts, clock, stats)
    return nlp, x, last, iterations + it, report


def _anytime_result(problem: Problem, best: _Verified, ids, budget_s, elapsed, stats) -> PlanResult:
    """The chain's verified plan, elevated to each UAV's requested degree (exact: the
    same curve, so its verification report holds), as the result of a spent budget."""
    cps = tuple(bernstein.elevate(P, max(u.degree)) for P, u in zip(best.control_points, problem.uavs))
    requested = max(max(u.degree) for u in problem.uavs)
    stats["anytime_degree"] = best.degree
    stats["optimizer"] = "slsqp"  # the chain's stages are SLSQP's
    message = (f"verified degree-{best.degree} plan of the warm-start chain, T = {best.T_s:.3f} s: "
               f"solve_budget_s = {budget_s:g} s ran out after {elapsed:.3f} s at degree {requested}")
    # The rounds of the stage that gave the plan, not those of the stage the budget cut.
    return PlanResult(SolveStatus.CONVERGED, message, ids, best.T_s, cps, best.iterations, elapsed,
                      best.report, best.rounds, stats)


def solve(problem: Problem, *, budget_s: float | None = None,
          options: SolverOptions | None = None, warm_start=None) -> PlanResult:
    """Minimum-time cooperative trajectories for ``problem``, verified.

    Parameters
    ----------
    problem : the UAVs, their boundary states and vehicles, E_d, nodes.
    budget_s : wall-time budget, s (None: unlimited). When it runs out the result has
        status BUDGET_EXCEEDED and is never a success, unless ``options.anytime`` (the
        default) and a lower degree of the warm-start chain already gave a verified plan:
        then that plan is the result (CONVERGED, ``stats["anytime_degree"]`` its degree,
        the message says the budget ran out).
    options : SolverOptions (defaults measured best).
    warm_start : optional ``(T_s, rows)``: a starting T (s) and, per UAV, its starting
        control points, ndarray (n+1, 3) at the UAV's degree, or None for the usual start.
        A replan whose goals did not change starts well from the rest of the plan in
        force (:func:`bcbs_ros.core.bernstein.subdivide` at the new epoch, T the time
        left): the first attempt then skips the degree chain; the fallbacks start as
        usual. Only the start changes: the result is verified like any other.

    Returns
    -------
    PlanResult; ``result.success`` only if converged and verified (dense check and
    separation certificate).
    """
    opts = options or SolverOptions()
    ids = tuple(u.id for u in problem.uavs) if isinstance(problem, Problem) else ()
    try:
        if not isinstance(problem, Problem):
            raise InvalidInputError("problem", type(problem).__name__, "must be a Problem")
        budget_s = _check_budget(budget_s)
        warm = None if warm_start is None else _check_warm_start(problem, warm_start)
    except InvalidInputError as exc:
        return PlanResult(SolveStatus.INVALID_INPUT, str(exc), ids, math.nan, (), 0, 0.0)
    clock = _Clock(budget_s)
    stats: dict = {}
    iterations = 0
    nlp = x = last = report = None
    verified: list = []
    attempts = [(opts.initial_guess, problem)]
    attempts += [(m, problem) for m in opts.fallback_guesses if m != opts.initial_guess]
    if opts.fallback_degree_step:
        raised = replace(problem, uavs=tuple(
            replace(u, degree=tuple(min(d + opts.fallback_degree_step, bernstein.MAX_DEGREE) for d in u.degree))
            for u in problem.uavs))
        attempts.append((opts.initial_guess, raised))
    try:
        first_failure = None
        for k, (method, attempt_problem) in enumerate(attempts):
            nlp, x, last, it, report = _attempt(attempt_problem, method, opts, clock, stats,
                                                warm if k == 0 else None, verified)
            iterations += it
            if report is not None and report.ok:
                break
            if first_failure is None and report is not None:
                first_failure = (nlp, x, last, report, k, method, attempt_problem)
            if k + 1 < len(attempts):
                _log.info("attempt %d (start %r, degree %s) gave no verified plan: %s", k + 1, method,
                          attempt_problem.uavs[0].degree, _failure_message(report, last))
                stats["restarts"] = k + 1
        else:
            # Nothing verified: report the first attempt that got as far as a checked plan
            # (the requested degree and start), not a later fallback's.
            if first_failure is not None:
                nlp, x, last, report, k, method, attempt_problem = first_failure
    except (np.linalg.LinAlgError, ValueError, ArithmeticError) as exc:
        # Numerical failure is a status, never an exception out of solve().
        elapsed = clock.elapsed()
        return PlanResult(SolveStatus.INFEASIBLE, f"numerical failure: {type(exc).__name__}: {exc}",
                          ids, math.nan, (), iterations, elapsed, None, stats.get("rounds", 0), stats)
    except _BudgetExceeded:
        elapsed = clock.elapsed()
        if opts.anytime and verified:
            return _anytime_result(problem, verified[-1], ids, budget_s, elapsed, stats)
        cps = tuple(nlp.control_points(x)) if nlp is not None and x is not None else ()
        return PlanResult(SolveStatus.BUDGET_EXCEEDED,
                          f"solve_budget_s = {budget_s:g} s exceeded after {elapsed:.3f} s",
                          ids, nlp.T_of(x) if nlp is not None and x is not None else math.nan,
                          cps, iterations, elapsed, None, stats.get("rounds", 0), stats)
    elapsed = clock.elapsed()
    T = nlp.T_of(x)
    cps = tuple(nlp.control_points(x))
    ok = report is not None and report.ok
    how = ""
    if stats.get("restarts"):
        how = f" (attempt {k + 1}: start {method!r}, degrees {[max(u.degree) for u in attempt_problem.uavs]})"
    if ok and last is not None and last.success:
        if getattr(last, "stalled", False):
            how += f" (SLSQP stopped: {last.message})"
        status, message = SolveStatus.CONVERGED, f"converged and verified: T = {T:.3f} s{how}"
    elif ok:
        # A verified plan whose last SLSQP run stopped short of its optimality test:
        # safe to fly, possibly not minimum-time.
        status, message = SolveStatus.CONVERGED, \
            f"verified, optimality not confirmed ({_optimizer_name(last)}: {last.message}){how}"
    else:
        status, message = SolveStatus.INFEASIBLE, _failure_message(report, last)
    stats.setdefault("optimizer", "slsqp")
    stats["optimizer_status"] = None if last is None else int(last.status)
    if stats["optimizer"] == "slsqp":
        stats["slsqp_status"] = stats["optimizer_status"]
    return PlanResult(status, message, ids, T, cps, iterations, elapsed, report,
                      stats.get("rounds", 0), stats)
