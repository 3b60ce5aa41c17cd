"""The BCBS solve loop: start, working set, SLSQP, verify, refine, repeat.

1. Start (:mod:`bcbs_ros.core.guess`): by default straight lines bent sideways at
   mid-flight so that the symmetric mid-air collision is broken, T near distance / v.
2. Stages (:mod:`bcbs_ros.core.slsqp_stage`): SLSQP sees only the working set, the rows
   whose slack is small, in variables preconditioned with the Gauss-Newton curvature of
   those rows; after each run every row is re-checked and crossed rows join.
3. Rows are shifted by ``row_margin`` so that the answer satisfies them with room for
   SLSQP's own tolerance.
4. Verification (:mod:`bcbs_ros.core.verify`) on a dense grid and the separation
   certificate. Where it finds a violation between nodes, that tau joins the grids and
   the loop goes on. Only a verified plan is a success.
5. Degree above 6: solve at 6 first (then 10 on the way to a higher degree),
   elevate, solve again: each step starts from a plan already near its optimum. With
   ``optimizer="interior"`` the requested degree is solved by
   :mod:`bcbs_ros.core.interior_stage` from the chain's verified plan.
6. A round that crossed unseen rows far restarts part of the way back along its step,
   and an SLSQP run whose T has stalled is stopped (``stall_*`` options): at high degree
   both cut long tails of slow creep. A run whose T falls below zero has left the
   problem: it is stopped at once, and the round loop goes on from part of the way back.
7. A budget that runs out after a degree of the chain gave a verified plan returns that
   plan (``anytime``): a planner asked for degree 16 flies a verified degree-10 plan
   rather than none.
8. A start that gives no verified plan is followed by the fallback starts
   (``fallback_guesses``, ``fallback_degree_step``).
9. Time on target (``Problem.arrival_time_s``): T is held fixed and the control effort
   minimised; without a plan at that T, :mod:`bcbs_ros.core.time_on_target` searches the
   feasible range.

Options: :mod:`bcbs_ros.core.options` (re-exported here); statistics of a solve:
:class:`bcbs_ros.core.stats.SolveStats` (``PlanResult.stats``).
"""
from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np

from . import bernstein, interior_stage, slsqp_stage, sqp_stage, time_on_target
from .errors import InvalidInputError
from .guess import initial_guess, start_T
from .options import BACKTRACK_STEPS, OPTIMIZERS, SolverOptions
from .problem import Problem
from .result import PlanResult, SolveStatus, VerificationReport
from .stage import BudgetExceeded, Clock, StageResult, failure_message, optimizer_name
from .stats import StatsBuilder

__all__ = ["solve", "SolverOptions", "OPTIMIZERS", "BACKTRACK_STEPS"]

_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class _Verified:
    """A verified plan of a warm-start chain, kept for an ``anytime`` result."""

    degree: int
    T_s: float
    control_points: list  # per UAV (n_low+1, 3), m
    report: VerificationReport
    iterations: int  # SLSQP iterations of the attempt up to this plan
    rounds: int  # working-set / refinement rounds of the stage that gave it


@dataclass(frozen=True)
class _ChainEnd:
    """Where the warm-start chain of an attempt left the start of the requested degree.

    T0 : starting T, s. cps0 : per UAV, three axis arrays of control points, m.
    iterations : SLSQP iterations of the chain. degrees, stage_iterations : the chain
    degrees solved and the iterations of each. from_verified : the start is a verified
    lower-degree plan (elevated).
    """

    T0: float
    cps0: list
    iterations: int
    degrees: tuple
    stage_iterations: tuple
    from_verified: bool


@dataclass(frozen=True)
class _Attempt:
    """One start tried by :func:`solve`: its stage result and which start it was."""

    stage: StageResult
    index: int  # 0-based position in the list of attempts
    method: str  # initial-guess method
    problem: Problem  # the problem it solved (degrees raised for the last fallback)


class _Progress:
    """What the attempts have done so far, readable when a budget or a numerical failure
    interrupts them: iterations summed, and the last attempt that finished."""

    def __init__(self):
        self.iterations = 0
        self.stage: StageResult | None = None


def _final_stage(opts: SolverOptions, from_verified: bool, problem: Problem):
    """The fixed-degree loop that solves the requested degree. The interior optimizer is
    used from a verified lower-degree plan or a warm start only: from the raw initial
    guess it is slower than SLSQP and less reliable. Its barrier carries no no-fly-zone
    rows: a problem with zones is solved by SLSQP."""
    if opts.optimizer == "interior" and from_verified and not problem.no_fly_zones:
        return interior_stage.solve_quality
    return _chain_stage(opts, problem)


def _chain_stage(opts: SolverOptions, problem: Problem):
    """The fixed-degree loop of the warm-start chain's degrees: SQP's with
    ``optimizer="sqp"``, or in place of SLSQP from ``large_fleet_uavs`` UAVs on with
    ``large_fleet_optimizer="sqp"``; else SLSQP's."""
    large = opts.optimizer == "slsqp" and opts.large_fleet_optimizer == "sqp" \
        and len(problem.uavs) >= opts.large_fleet_uavs
    return sqp_stage.solve_fixed_degree if opts.optimizer == "sqp" or large else slsqp_stage.solve_fixed_degree


def _lowered(problem: Problem, degree: int) -> Problem:
    """``problem`` with every axis degree capped at ``degree``."""
    return replace(problem, uavs=tuple(replace(u, degree=tuple(min(k, degree) for k in u.degree))
                                       for u in problem.uavs))


def _warm_start_chain(problem: Problem, method: str, opts: SolverOptions, clock: Clock,
                      verified: list) -> _ChainEnd:
    """Solve the chain's lower degrees in turn (SLSQP), each from the last one elevated;
    append every verified plan to ``verified``. A degree without a verified plan ends the
    chain and the requested degree starts from the raw guess."""
    top = max(max(u.degree) for u in problem.uavs)
    chain = [d for d in opts.warm_start_degrees if d < top]
    if opts.optimizer == "interior":
        # The interior solve needs a verified start, not one near its optimum: a further
        # chain stage costs time and saves it no Newton step.
        chain = chain[:1]
    T0, cps0 = initial_guess(problem, method=method)
    iterations, stage_its, from_verified = 0, [], False
    for i, d in enumerate(chain):
        low = _lowered(problem, d)
        if i == 0:
            T0, cps0 = initial_guess(low, method=method)
        stage = _chain_stage(opts, low)(low, cps0, T0, opts, clock, StatsBuilder())
        iterations += stage.iterations
        stage_its.append(stage.iterations)
        if not stage.verified:
            # No verified plan at the lower degree: it is no start for the higher one.
            T0, cps0 = initial_guess(problem, method=method)
            break
        from_verified = True
        nlp, x = stage.nlp, stage.x
        verified.append(_Verified(d, nlp.T_of(x), nlp.control_points(x), stage.report, iterations, stage.rounds))
        # Elevation keeps the curve: the next degree starts where this one ended.
        T0 = nlp.T_of(x)
        nxt = chain[i + 1] if i + 1 < len(chain) else top
        cps0 = [[bernstein.elevate(axis, min(u.degree[a], nxt))[:, 0] for a, axis in enumerate(axes)]
                for axes, u in zip(nlp.axis_control_points(x), problem.uavs)]
    return _ChainEnd(T0, cps0, iterations, tuple(chain[: len(stage_its)]), tuple(stage_its), from_verified)


def _attempt(problem: Problem, method: str, opts: SolverOptions, clock: Clock, stats: StatsBuilder,
             warm=None, verified: list | None = None) -> StageResult:
    """One full solve from the start ``method``: the degree chain, then the target degree.
    With ``warm`` (checked by :func:`_check_warm_start`): its T and curves, the others
    from ``method``, at the target degree at once (a warm curve is already there).
    Each verified plan of the chain is appended to ``verified`` (a :class:`_Verified`).
    The result's iterations are those of the whole attempt.
    """
    if warm is not None:
        _, cps0 = initial_guess(problem, method=method)
        cps0 = [list(cps0[k]) if P is None else [P[:, 0], P[:, 1], P[:, 2]] for k, P in enumerate(warm[1])]
        stats.warm_start = tuple(P is not None for P in warm[1])
        # A time on target starts at its own T: the stage holds T where it starts.
        T0 = start_T(problem, warm[0])
        return _final_stage(opts, True, problem)(problem, cps0, T0, opts, clock, stats)
    chain = _warm_start_chain(problem, method, opts, clock, [] if verified is None else verified)
    if chain.stage_iterations:
        stats.warm_start_iterations = chain.stage_iterations
        stats.warm_start_degrees = chain.degrees
    stage = _final_stage(opts, chain.from_verified, problem)(problem, chain.cps0, chain.T0, opts, clock, stats)
    return replace(stage, iterations=chain.iterations + stage.iterations)


def _anytime_result(problem: Problem, best: _Verified, ids, budget_s, elapsed, stats: StatsBuilder) -> PlanResult:
    """The chain's verified plan, elevated to each UAV's requested degree (exact: the
    same curve, so its verification report holds), as the result of a spent budget."""
    cps = tuple(bernstein.elevate(P, max(u.degree)) for P, u in zip(best.control_points, problem.uavs))
    requested = max(max(u.degree) for u in problem.uavs)
    stats.anytime_degree = best.degree
    stats.optimizer = "sqp" if stats.optimizer == "sqp" else "slsqp"  # the chain's stages are the final stage's
    message = (f"verified degree-{best.degree} plan of the warm-start chain, T = {best.T_s:.3f} s: "
               f"solve_budget_s = {budget_s:g} s ran out after {elapsed:.3f} s at degree {requested}")
    # The rounds of the stage that gave the plan, not those of the stage the budget cut.
    return PlanResult(SolveStatus.CONVERGED, message, ids, best.T_s, cps, best.iterations, elapsed,
                      best.report, best.rounds, stats.freeze())


def _attempt_list(problem: Problem, opts: SolverOptions) -> list:
    """(initial-guess method, problem) of every attempt, in order: the chosen start
    (``large_fleet_initial_guess``, unless None, from ``large_fleet_uavs`` UAVs on, then
    ``initial_guess``), the fallback starts, then the chosen start with every degree
    raised. The problem is a function of no argument: the raised one is validated only if
    that attempt runs."""
    first = opts.initial_guess
    if len(problem.uavs) >= opts.large_fleet_uavs and opts.large_fleet_initial_guess not in (None, first):
        first = opts.large_fleet_initial_guess
        attempts = [(first, lambda: problem), (opts.initial_guess, lambda: problem)]
    else:
        attempts = [(first, lambda: problem)]
    attempts += [(m, lambda: problem) for m in opts.fallback_guesses if all(m != a for a, _ in attempts)]
    if opts.fallback_degree_step:
        def raised():
            return replace(problem, uavs=tuple(
                replace(u, degree=tuple(min(d + opts.fallback_degree_step, bernstein.MAX_DEGREE) for d in u.degree))
                for u in problem.uavs))
        attempts.append((first, raised))
    return attempts


def _run_attempts(problem: Problem, opts: SolverOptions, clock: Clock, stats: StatsBuilder, warm,
                  verified: list, progress: _Progress) -> _Attempt:
    """Try the attempts in turn until one gives a verified plan. Without one, the first
    attempt that got as far as a checked plan (the requested degree and start) is the
    answer, not a later fallback's."""
    attempts = _attempt_list(problem, opts)
    first_failure = None
    for k, (method, problem_of) in enumerate(attempts):
        attempt_problem = problem_of()
        stage = _attempt(attempt_problem, method, opts, clock, stats, warm if k == 0 else None, verified)
        progress.iterations += stage.iterations
        progress.stage = stage
        outcome = _Attempt(stage, k, method, attempt_problem)
        if stage.verified:
            return outcome
        if first_failure is None and stage.report is not None:
            first_failure = outcome
        if k + 1 < len(attempts):
            _log.info("attempt %d (start %r, degree %s) gave no verified plan: %s", k + 1, method,
                      attempt_problem.uavs[0].degree, failure_message(stage.report, stage.last))
            stats.restarts = k + 1
    return first_failure if first_failure is not None else outcome


def _final_result(outcome: _Attempt, ids, iterations: int, elapsed: float, stats: StatsBuilder) -> PlanResult:
    """The PlanResult of the attempt that answers: converged if verified, with how."""
    stage = outcome.stage
    nlp, x, last, report = stage.nlp, stage.x, stage.last, stage.report
    T = nlp.T_of(x)
    cps = tuple(nlp.control_points(x))
    how = ""
    if stats.restarts:
        how = (f" (attempt {outcome.index + 1}: start {outcome.method!r}, "
               f"degrees {[max(u.degree) for u in outcome.problem.uavs]})")
    if stage.verified and last is not None and last.success:
        if getattr(last, "stalled", False):
            how += f" (SLSQP stopped: {last.message})"
        status, message = SolveStatus.CONVERGED, f"converged and verified: T = {T:.3f} s{how}"
    elif stage.verified:
        # A verified plan whose last SLSQP run stopped short of its optimality test:
        # safe to fly, possibly not minimum-time.
        status, message = SolveStatus.CONVERGED, \
            f"verified, optimality not confirmed ({optimizer_name(last)}: {last.message}){how}"
    else:
        status, message = SolveStatus.INFEASIBLE, failure_message(report, last)
    stats.optimizer = stats.optimizer or "slsqp"
    stats.optimizer_status = None if last is None else int(last.status)
    return PlanResult(status, message, ids, T, cps, iterations, elapsed, report, stats.rounds or 0, stats.freeze())


def _interrupted_result(exc: Exception, opts: SolverOptions, ids, budget_s, problem: Problem, clock: Clock,
                        stats: StatsBuilder, verified: list, progress: _Progress) -> PlanResult:
    """The result of a solve a spent budget or a numerical failure cut short."""
    elapsed = clock.elapsed()
    rounds = stats.rounds or 0
    if not isinstance(exc, BudgetExceeded):
        # Numerical failure is a status, never an exception out of solve().
        return PlanResult(SolveStatus.INFEASIBLE, f"numerical failure: {type(exc).__name__}: {exc}",
                          ids, math.nan, (), progress.iterations, elapsed, None, rounds, stats.freeze())
    if opts.anytime and verified:
        return _anytime_result(problem, verified[-1], ids, budget_s, elapsed, stats)
    stage = progress.stage
    have = stage is not None and stage.nlp is not None and stage.x is not None
    return PlanResult(SolveStatus.BUDGET_EXCEEDED, f"solve_budget_s = {budget_s:g} s exceeded after {elapsed:.3f} s",
                      ids, stage.nlp.T_of(stage.x) if have else math.nan,
                      tuple(stage.nlp.control_points(stage.x)) if have else (), progress.iterations, elapsed,
                      None, rounds, stats.freeze())


def solve(problem: Problem, *, budget_s: float | None = None,
          options: SolverOptions | None = None, warm_start=None) -> PlanResult:
    """Minimum-time cooperative trajectories for ``problem``, verified (or, with
    ``problem.arrival_time_s``, trajectories of exactly that T with the least control
    effort; without one, status ARRIVAL_TIME_INFEASIBLE and ``feasible_range_s``).

    Parameters
    ----------
    problem : the UAVs, their boundary states and vehicles, E_d, nodes.
    budget_s : wall-time budget, s (None: unlimited). When it runs out the result has
        status BUDGET_EXCEEDED and is never a success, unless ``options.anytime`` (the
        default) and a lower degree of the warm-start chain already gave a verified plan:
        then that plan is the result (CONVERGED, ``stats.anytime_degree`` its degree,
        the message says the budget ran out).
    options : SolverOptions (defaults: the settings the bench scripts measure best).
    warm_start : optional ``(T_s, rows)``: a starting T (s) and, per UAV, its starting
        control points, ndarray (n+1, 3) at the UAV's degree, or None for the usual start.
        A replan whose goals did not change starts well from the rest of the plan in
        force (:func:`bcbs_ros.core.bernstein.subdivide` at the new epoch, T the time
        left): the first attempt then skips the degree chain; the fallbacks start as
        usual. Only the start changes: the result is verified like any other.

    Returns
    -------
    PlanResult; ``result.success`` only if converged and verified (dense check and
    separation certificate); ``result.stats`` a :class:`~bcbs_ros.core.stats.SolveStats`.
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
    if problem.committed and opts.optimizer == "interior":
        opts = replace(opts, optimizer="slsqp")  # the interior Hessian has no committed rows
    if problem.arrival_time_s is not None:
        opts = time_on_target.fixed_time_options(opts)
    clock = Clock(budget_s)
    stats = StatsBuilder()
    verified: list = []
    progress = _Progress()
    try:
        outcome = _run_attempts(problem, opts, clock, stats, warm, verified, progress)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError, BudgetExceeded) as exc:
        return _interrupted_result(exc, opts, ids, budget_s, problem, clock, stats, verified, progress)
    result = _final_result(outcome, ids, progress.iterations, clock.elapsed(), stats)
    if problem.arrival_time_s is not None and result.status is SolveStatus.INFEASIBLE:
        return time_on_target.off_target_result(problem, result, solve, budget_s=clock.remaining(), options=opts)
    return result


def _check_budget(budget_s):
    """``budget_s`` as a float (None: unlimited); raises InvalidInputError."""
    if budget_s is None:
        return None
    if isinstance(budget_s, bool) or not isinstance(budget_s, (int, float)) \
            or not math.isfinite(budget_s) or budget_s <= 0:
        raise InvalidInputError("budget_s", budget_s, "must be a finite number of seconds > 0, or None")
    return float(budget_s)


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
