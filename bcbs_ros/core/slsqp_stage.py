"""The SLSQP stage: working-set rounds at fixed degrees until the plan verifies.

SLSQP sees only the rows whose slack is below the working-set band, with their exact
Jacobian, in preconditioned variables ``x = x0 + M z`` with
``M^T (c J^T J + eps I) M = I`` (J: the working set's Jacobian), so that its initial
identity quasi-Newton matrix means the Gauss-Newton curvature of the rows scaled down to
the size of the Lagrangian's. After each run every row is re-checked: crossed or nearly
active rows join and SLSQP runs again; a run that verified on the dense grid ends the
stage, one that failed the dense check refines the grids (:func:`~bcbs_ros.core.stage.refine_grids`).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import OptimizeResult, minimize

from . import bernstein
from .nlp import CooperativeNlp, Selection
from .options import SolverOptions
from .problem import Problem
from .stage import Clock, StageResult, refine_grids
from .stats import StatsBuilder
from .verify import verify

#: A round that crosses an unseen row by more than this (scaled units: 10 % of a limit,
#: or a separation 5 % short) restarts part of the way back along its step
#: (:func:`backtrack`); a smaller crossing is repaired from where it ended, which keeps
#: the progress made.
REVERT_VIOLATION = 0.1



def separation_band(problem: Problem, opts: SolverOptions) -> float:
    """The separation row band of the working set for this fleet size."""
    if len(problem.uavs) >= opts.large_fleet_uavs:
        return opts.large_fleet_separation_threshold
    return opts.separation_threshold


def separation_nodes(problem: Problem, opts: SolverOptions) -> int:
    """Uniform tau of the separation rows before refinement, for this fleet size."""
    if len(problem.uavs) >= opts.large_fleet_uavs:
        return opts.large_fleet_separation_nodes
    return opts.separation_nodes


def working_set(nlp: CooperativeNlp, rows: np.ndarray, opts: SolverOptions) -> np.ndarray:
    """Flat indices of the rows SLSQP sees at a point whose rows are ``rows``: every path
    row with scaled slack below ``active_threshold``, every separation row below
    :func:`separation_band`, except the constants fixed by the boundary.

    A band, not just the nearest rows: thinning it to the local minima of each row
    (tried) let SLSQP cross the rows it did not see and cost more rounds.
    """
    keep = np.empty(rows.shape, dtype=bool)
    keep[: nlp.n_path_rows] = rows[: nlp.n_path_rows] < opts.active_threshold
    keep[nlp.n_path_rows :] = rows[nlp.n_path_rows :] < separation_band(nlp.problem, opts)
    return np.flatnonzero(keep & ~nlp.constant_rows)


class _Stalled(Exception):
    """Raised from SLSQP's callback by the stall rule where SciPy does not honour
    ``StopIteration`` there (before 1.17 it propagates out of ``minimize``), and caught
    around ``minimize``. Carries the iterate to keep (z) and the callbacks so far."""

    def __init__(self, z: np.ndarray, nit: int):
        super().__init__("T stalled")
        self.z = z
        self.nit = nit


@dataclass(frozen=True)
class SlsqpRun:
    """One SLSQP run: the NLP point it reached (``nlp.pack`` layout) and SciPy's result
    (of the preconditioned variables z; ``stalled`` True when the stall rule stopped it)."""

    x: np.ndarray
    result: OptimizeResult


@functools.cache
def _slsqp_honours_stop_iteration() -> bool:
    """Whether this SciPy's SLSQP ends on a callback's ``StopIteration`` (tried once on a
    one-variable problem). Where it does, that stop is used: its result counts SLSQP's own
    iterations, which a count of callbacks can miss by one."""
    def stop(_):
        raise StopIteration
    try:
        minimize(lambda z: float(z[0] ** 2), np.ones(1), method="SLSQP", callback=stop)
    except StopIteration:
        return False
    return True


def slsqp_round(nlp: CooperativeNlp, x_start, sel: Selection, opts: SolverOptions, clock: Clock) -> SlsqpRun:
    """One SLSQP run on the working set ``sel`` from ``x_start``. A run the stall rule
    stopped has ``status`` 0, ``success`` True and ``stalled`` True."""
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
    callbacks = 0  # SLSQP's major iterations so far, as its callbacks count them
    stalled = []
    honoured = _slsqp_honours_stop_iteration()

    def callback(zk):
        # Stop once T has improved by less than stall_time_s over the last stall_window
        # such iterates: the tail of a slow creep along the limits.
        nonlocal callbacks
        callbacks += 1
        x = x_of(zk)
        if sel.size and np.min(nlp.rows(x, sel) - margins) < -opts.stall_feasibility:
            return
        history.append(nlp.T_of(x))
        w = opts.stall_window
        if len(history) > w and history[-w - 1] - history[-1] < opts.stall_time_s:
            stalled.append(zk.copy())
            raise StopIteration if honoured else _Stalled(zk.copy(), callbacks)

    try:
        res = minimize(fun, np.zeros(n), jac=lambda z: grad, method="SLSQP",
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       callback=callback if opts.stall_window else None,
                       options={"ftol": opts.ftol, "maxiter": opts.max_iterations})
    except _Stalled as stop:
        res = OptimizeResult(x=stop.z, nit=stop.nit)
    if stalled:
        res.x = stalled[0]
        res.status, res.success, res.message = 0, True, f"T stalled, improved by < {opts.stall_time_s:g} s " \
            f"over {opts.stall_window} iterations"
        res.stalled = True
    return SlsqpRun(x_of(res.x), res)


def backtrack(nlp: CooperativeNlp, x_prev: np.ndarray, x_end: np.ndarray, opts: SolverOptions) -> np.ndarray:
    """The start of the next round after a round from ``x_prev`` ended at ``x_end`` far
    across rows it did not see: the point ``x_prev + t (x_end - x_prev)`` with the largest
    ``t`` of ``opts.backtrack_steps`` whose every row is finite and crossed by at most
    ``REVERT_VIOLATION``, else ``x_prev``. A long round at a high degree makes most of its
    progress in directions the crossed rows do not limit: reverting all of it would throw
    that progress away (``bench/bench_solver.py`` measures the difference).
    """
    keep = ~nlp.constant_rows
    for t in opts.backtrack_steps:
        x_t = x_prev + t * (x_end - x_prev)
        rows = nlp.all_rows(x_t)[keep]
        if np.all(np.isfinite(rows)) and rows.min() >= -REVERT_VIOLATION:
            return x_t
    return x_prev


def solve_fixed_degree(problem: Problem, x0_cps, T0, opts: SolverOptions, clock: Clock,
                       stats: StatsBuilder) -> StageResult:
    """Working-set loop at the problem's own degrees from control points ``x0_cps`` (per UAV
    three axis arrays, m) and T0 (s); counts rounds and rows into ``stats``."""
    path_tau = bernstein.lgl_nodes(problem.nodes)
    sep_tau = np.linspace(0.0, 1.0, separation_nodes(problem, opts))
    nlp = CooperativeNlp(problem, path_tau, sep_tau, T_ref=T0)
    x = nlp.pack(T0, x0_cps)
    selected = working_set(nlp, nlp.all_rows(x), opts)
    iterations = 0
    report = None
    last = None
    best_violation = math.inf
    for rnd in range(opts.max_rounds):
        sel = Selection.from_flat(nlp, selected)
        stats.working_set_rows.append(int(sel.size))
        x_prev = x
        run = slsqp_round(nlp, x, sel, opts, clock)
        x, last = run.x, run.result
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
            # the step (backtrack): such a point is a poor start and may not be finite.
            grow = working_set(nlp, rows, opts) if finite \
                else np.flatnonzero(violated & ~nlp.constant_rows)
            selected = np.union1d(selected, grow)
            if not finite or rows[~nlp.constant_rows].min() < -REVERT_VIOLATION:
                x = backtrack(nlp, x_prev, x, opts)
            continue
        check = refine_grids(problem, nlp, x, opts)
        report = check.report
        if check.verified:
            stats.rounds = rnd + 1
            return StageResult(nlp, x, last, iterations, report, rnd + 1)
        nlp = CooperativeNlp(problem, check.path_tau, check.sep_tau, T_ref=T0)
        selected = working_set(nlp, nlp.all_rows(x), opts)
        stats.refinements += 1
    stats.rounds = opts.max_rounds
    if report is None:
        T = nlp.T_of(x)
        report = verify(problem, T, nlp.control_points(x), samples=opts.verify_samples) \
            if math.isfinite(T) and T > 0 else None
    return StageResult(nlp, x, last, iterations, report, opts.max_rounds)


