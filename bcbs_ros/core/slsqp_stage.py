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
from .dynamics import N_ROWS
from .nlp import CooperativeNlp, Selection
from .objective import objective_for
from .options import SolverOptions
from .problem import Problem
from .stage import Clock, StageResult, refine_grids
from .stats import StatsBuilder
from .verify import verify
from .wind import is_still

#: A round that crosses an unseen row by more than this (scaled units: 10 % of a limit,
#: or a separation 5 % short) restarts part of the way back along its step
#: (:func:`backtrack`); a smaller crossing is repaired from where it ended, which keeps
#: the progress made.
REVERT_VIOLATION = 0.1
#: In wind, the working set also holds every local minimum over the nodes of each UAV's
#: row of each kind (``ROW_NAMES``) whose scaled slack is below this (:func:`row_minima`).
WIND_MINIMA_BAND = 1.0
#: In wind, the first path grid has this many times ``problem.nodes`` LGL nodes, and the
#: separation grid this many times ``separation_nodes`` points (:func:`initial_grids`).
WIND_PATH_FACTOR = 1.5
WIND_SEPARATION_FACTOR = 2
#: x[0] = T / T_ref is held above this share of the start's T: T never reaches 0.
T_FLOOR_FRACTION = 0.05
#: ``OptimizeResult.status`` of a run stopped because its iterate's T fell below zero
#: (SLSQP's own codes are 0-9).
DIVERGED_STATUS = -1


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
    In wind the rows' local minima join (:func:`row_minima`).
    """
    keep = np.empty(rows.shape, dtype=bool)
    keep[: nlp.n_path_rows] = rows[: nlp.n_path_rows] < opts.active_threshold
    keep[nlp.n_path_rows :] = rows[nlp.n_path_rows :] < separation_band(nlp.problem, opts)
    if not is_still(nlp.problem.wind_mps):
        keep[: nlp.n_path_rows] |= row_minima(nlp, rows, WIND_MINIMA_BAND)
    return np.flatnonzero(keep & ~nlp.constant_rows)


def row_minima(nlp: CooperativeNlp, rows: np.ndarray, band: float) -> np.ndarray:
    """Mask (n_path_rows,) of the path rows that are a local minimum over the nodes of
    their UAV and kind with scaled slack below ``band``.

    Why in wind: the start bends a downwind UAV away from its limits, so the band of
    :func:`working_set` holds few of its rows, and the preconditioner (built from the
    working set's Jacobian) leaves the directions they would limit unscaled. SLSQP then
    steps far along them and crosses climb and thrust rows it does not see, and the next
    round repeats the first. One row per dip of every kind watches those directions.
    """
    G = rows[: nlp.n_path_rows].reshape(len(nlp.problem.uavs), nlp.path_tau.size, N_ROWS)
    padded = np.pad(G, ((0, 0), (1, 1), (0, 0)), mode="edge")
    return ((G <= padded[:, :-2]) & (G <= padded[:, 2:]) & (G < band)).reshape(-1)


class _Stalled(Exception):
    """Raised from SLSQP's callback by a stop rule (T stalled, or T below zero) where SciPy
    does not honour ``StopIteration`` there (before 1.17 it propagates out of
    ``minimize``), and caught around ``minimize``. Carries the iterate to keep (z) and the
    callbacks so far."""

    def __init__(self, z: np.ndarray, nit: int):
        super().__init__("SLSQP run stopped by a stop rule")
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
    stopped has ``status`` 0, ``success`` True and ``stalled`` True; one stopped because
    its T fell below zero has ``status`` ``DIVERGED_STATUS`` and ``success`` False."""
    objective = objective_for(nlp, opts)
    # With T fixed (time on target) z spans the control points only: x[0] stays x_start[0].
    free = np.arange(1 if objective.fixes_T else 0, nlp.n_vars)
    n = free.size
    M = np.zeros((nlp.n_vars, n))
    if opts.precondition and sel.size:
        J0 = nlp.jacobian(x_start, sel)[:, free]
        H = opts.precondition_scale * (J0.T @ J0) + opts.precondition_eps * np.eye(n)
        L = scipy.linalg.cholesky(H, lower=True)
        M[free] = scipy.linalg.solve_triangular(L, np.eye(n), lower=True).T  # M = L^-T
    else:
        M[free] = np.eye(n)
    margins = np.full(sel.size, opts.row_margin)
    margins[sel.n_path :] = opts.separation_margin

    def x_of(z):
        return x_start + M @ z

    def fun(z):
        return objective.value(x_of(z))

    def grad(z):
        return M.T @ objective.gradient(x_of(z))

    R, r = objective.linear_rows  # rows of the objective's own (the max-T no-loop rule)
    if R is None:
        R, r = np.zeros((0, nlp.n_vars)), np.zeros(0)
    # The constant rows of the constraints' Jacobian written once; SciPy copies it out.
    jac_out = np.vstack((np.empty((sel.size, n)), M[0:1], R @ M))

    def cons(z):
        clock.check()
        x = x_of(z)
        return np.concatenate((nlp.rows(x, sel) - margins, [x[0] - T_FLOOR_FRACTION], R @ x + r))

    def cons_jac(z):
        clock.check()
        np.matmul(nlp.jacobian(x_of(z), sel), M, out=jac_out[: sel.size])
        return jac_out

    history = []  # T (-T for the max-T solve) of the iterates that (nearly) satisfy the working set, s
    callbacks = 0  # SLSQP's major iterations so far, as its callbacks count them
    stopped = []  # (why, z) of the iterate a rule stopped at: "stalled" or "diverged"
    honoured = _slsqp_honours_stop_iteration()

    def stop(why, zk):
        stopped.append((why, zk.copy()))
        raise StopIteration if honoured else _Stalled(zk.copy(), callbacks)

    def callback(zk):
        # Stop once T has improved by less than stall_time_s over the last stall_window
        # such iterates: the tail of a slow creep along the limits. Stop at once when T
        # falls below zero: the curves mean nothing there, and a run that got there (a
        # start whose lines cut across the UAVs' headings) can wander on for hundreds of
        # iterations; the round loop goes on from part of the way back (backtrack).
        nonlocal callbacks
        callbacks += 1
        x = x_of(zk)
        if x[0] < 0.0:
            stop("diverged", zk)
        if sel.size and np.min(nlp.rows(x, sel) - margins) < -opts.stall_feasibility:
            return
        history.append(objective.stall_value(nlp, x))
        w = opts.stall_window
        if len(history) > w and history[-w - 1] - history[-1] < opts.stall_time_s:
            stop("stalled", zk)

    try:
        res = minimize(fun, np.zeros(n), jac=grad, method="SLSQP",
                       constraints=[{"type": "ineq", "fun": cons, "jac": cons_jac}],
                       callback=callback if opts.stall_window and not objective.fixes_T else None,
                       options={"ftol": opts.ftol, "maxiter": opts.max_iterations})
    except _Stalled as exc:  # not ``as stop``: that would unbind the stop() the callback calls
        res = OptimizeResult(x=exc.z, nit=exc.nit)
    if stopped and stopped[0][0] == "stalled":
        res.x = stopped[0][1]
        res.status, res.success, res.message = 0, True, f"T stalled, improved by < {opts.stall_time_s:g} s " \
            f"over {opts.stall_window} iterations"
        res.stalled = True
    elif stopped:
        res.x = stopped[0][1]
        res.status, res.success, res.message = DIVERGED_STATUS, False, "T fell below zero: run stopped"
    return SlsqpRun(x_of(res.x), res)


def backtrack(nlp: CooperativeNlp, x_prev: np.ndarray, x_end: np.ndarray, opts: SolverOptions) -> np.ndarray:
    """The start of the next round after a round from ``x_prev`` ended at ``x_end`` far
    across rows it did not see: the point ``x_prev + t (x_end - x_prev)`` with the largest
    ``t`` of ``opts.backtrack_steps`` whose T is positive and every row finite and crossed
    by at most ``REVERT_VIOLATION``, else ``x_prev``. A long round at a high degree makes most of its
    progress in directions the crossed rows do not limit: reverting all of it would throw
    that progress away (``bench/bench_solver.py`` measures the difference).
    """
    keep = ~nlp.constant_rows
    for t in opts.backtrack_steps:
        x_t = x_prev + t * (x_end - x_prev)
        if not x_t[0] > 0.0:  # T <= 0: no curve to check
            continue
        rows = nlp.all_rows(x_t)[keep]
        if np.all(np.isfinite(rows)) and rows.min() >= -REVERT_VIOLATION:
            return x_t
    return x_prev


def initial_grids(problem: Problem, opts: SolverOptions):
    """(path tau, separation tau) of a stage's first round, ndarrays in [0, 1].

    Still air: ``problem.nodes`` LGL nodes and :func:`separation_nodes` uniform points.
    In wind the airspeed of a minimum-time plan peaks between nodes (and the closest
    approaches fall between separation points) by more than the rows' margin, and the
    dense check would send almost every solve into a refinement round: a denser first
    grid costs less than that round (``bench/wind.py``).
    """
    if is_still(problem.wind_mps):
        return bernstein.lgl_nodes(problem.nodes), np.linspace(0.0, 1.0, separation_nodes(problem, opts))
    return (bernstein.lgl_nodes(round(WIND_PATH_FACTOR * problem.nodes)),
            np.linspace(0.0, 1.0, WIND_SEPARATION_FACTOR * separation_nodes(problem, opts)))


def solve_fixed_degree(problem: Problem, x0_cps, T0, opts: SolverOptions, clock: Clock,
                       stats: StatsBuilder, *, run_round=None) -> StageResult:
    """Working-set loop at the problem's own degrees from control points ``x0_cps`` (per UAV
    three axis arrays, m) and T0 (s); counts rounds and rows into ``stats``. ``run_round``
    runs the optimizer on one working set (:func:`slsqp_round`'s signature and result;
    None: SLSQP)."""
    run_round = run_round or slsqp_round
    path_tau, sep_tau = initial_grids(problem, opts)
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
        run = run_round(nlp, x, sel, opts, clock)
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
        diverged = last.status == DIVERGED_STATUS
        if violated.any() or diverged:
            # Rows outside the working set were crossed. Add them (and those near them);
            # from a point far across them, not finite, or with T below zero go part of
            # the way back along the step (backtrack): such a point is a poor start, may
            # not be finite, and one with T <= 0 cannot be verified.
            grow = working_set(nlp, rows, opts) if finite \
                else np.flatnonzero(violated & ~nlp.constant_rows)
            selected = np.union1d(selected, grow)
            if diverged or not finite or rows[~nlp.constant_rows].min() < -REVERT_VIOLATION:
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


