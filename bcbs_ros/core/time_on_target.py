"""Time on target: a fixed flight time T instead of the minimum, and its feasible range.

A :class:`~bcbs_ros.core.problem.Problem` with ``arrival_time_s`` is solved by the usual
loop (:func:`bcbs_ros.core.solver.solve`) with T held at that value and the control effort
minimised (:mod:`bcbs_ros.core.objective` says why that objective); the plan is verified
and certified as any other. When no verified plan is found at that T, the range the fleet
can fly is searched: the minimum T (the min-time solve) and the longest T the degree in use
flies within the limits (a max-T solve: objective -T, the same rows), and the result says
where the target falls (:data:`~bcbs_ros.core.result.SolveStatus.ARRIVAL_TIME_INFEASIBLE`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from .options import SolverOptions
from .problem import Problem
from .result import PlanResult, SolveStatus
from .stage import Clock

#: A target this close to an end of the range found (s) is not called outside it: the
#: min-time and max-time solves stop within SLSQP's tolerance of their optimum.
RANGE_TOLERANCE_S = 0.01
#: The max-T solve is continued from its plan while T grows by more than this, s ...
CONTINUE_GAIN_S = 0.1
#: ... at most this many times (each stage may grow T by half: 1.5^4 = 5 times the start).
MAX_CONTINUATIONS = 4


def fixed_time_options(opts: SolverOptions) -> SolverOptions:
    """``opts`` for a solve with T fixed: SLSQP (the interior stage minimises T)."""
    return opts if opts.optimizer == "slsqp" else replace(opts, optimizer="slsqp")


def _longest(free: Problem, solve, clock: Clock, opts: SolverOptions) -> PlanResult:
    """The max-T solve, continued from its own plan while T grows by more than
    :data:`CONTINUE_GAIN_S` (each stage caps T at ``MAX_T_GROWTH`` times its start), at
    most :data:`MAX_CONTINUATIONS` times; the longest verified plan, else the first result."""
    first = best = solve(free, budget_s=clock.remaining(), options=opts)
    for _ in range(MAX_CONTINUATIONS):
        if not best.success:
            break
        more = solve(free, budget_s=clock.remaining(), options=opts,
                     warm_start=(best.T_s, best.control_points))
        if not more.success or more.T_s < best.T_s + CONTINUE_GAIN_S:
            break
        best = more
    return best if best.success else first


@dataclass(frozen=True)
class FeasibleRange:
    """The flight times a fleet can fly at its degrees.

    Attributes
    ----------
    ends_s : (T_min, T_max), s: the minimum T and the longest T without loops, each nan
        when its solve gave no verified plan.
    shortest, longest : the PlanResults of the min-T and the max-T solves.
    """

    ends_s: tuple
    shortest: PlanResult
    longest: PlanResult


def feasible_range(problem: Problem, solve, *, budget_s=None, options: SolverOptions | None = None) -> FeasibleRange:
    """The :class:`FeasibleRange` of ``problem``, from ``solve`` (the solver's entry point,
    passed in: this module sits below it). ``arrival_time_s`` is ignored."""
    opts = fixed_time_options(options or SolverOptions())
    free = replace(problem, arrival_time_s=None)
    clock = Clock(budget_s)
    shortest = solve(free, budget_s=budget_s, options=replace(opts, time_objective="min"))
    longest = _longest(free, solve, clock, replace(opts, time_objective="max"))
    ends = tuple(r.T_s if r.success else math.nan for r in (shortest, longest))
    return FeasibleRange(ends, shortest, longest)


def _where(target: float, ends) -> str:
    """Where ``target`` (s) falls against the range ``ends`` (s, nan: not found), in words;
    "" when inside the range (or not comparable)."""
    lo, hi = ends
    if math.isfinite(lo) and target < lo - RANGE_TOLERANCE_S:
        return f"below the minimum T = {lo:.3f} s found"
    if math.isfinite(hi) and target > hi + RANGE_TOLERANCE_S:
        return f"above the longest T = {hi:.3f} s the degree in use flies"
    return ""


def range_text(ends) -> str:
    """The range ``ends`` (s) in words, for messages and reports."""
    return "[" + ", ".join("not found" if not math.isfinite(v) else f"{v:.3f}" for v in ends) + "] s"


def off_target_result(problem: Problem, failed: PlanResult, solve, *, budget_s=None,
                      options: SolverOptions | None = None) -> PlanResult:
    """The answer to a fixed-T solve that gave no verified plan (``failed``): the feasible
    range searched and put in ``feasible_range_s``; status ARRIVAL_TIME_INFEASIBLE when
    the target is outside it, INFEASIBLE (with the range) when inside (the solver found
    no plan where one may exist), BUDGET_EXCEEDED when the range solves ran out of time."""
    clock = Clock(None)
    found = feasible_range(problem, solve, budget_s=budget_s, options=options)
    ends, shortest, longest = found.ends_s, found.shortest, found.longest
    target = problem.arrival_time_s
    spent = failed.solve_time_s + clock.elapsed()
    iterations = failed.iterations + shortest.iterations + longest.iterations
    where = _where(target, ends)
    if where:
        status = SolveStatus.ARRIVAL_TIME_INFEASIBLE
        message = (f"arrival_time_s = {target:g} s is {where}: no plan at that T; "
                   f"feasible range found {range_text(ends)}")
    elif SolveStatus.BUDGET_EXCEEDED in (shortest.status, longest.status):
        status = SolveStatus.BUDGET_EXCEEDED
        message = f"no plan at arrival_time_s = {target:g} s; the budget ran out while searching the feasible range"
    else:
        status = SolveStatus.INFEASIBLE
        message = (f"no verified plan at arrival_time_s = {target:g} s, within the feasible range found "
                   f"{range_text(ends)}: {failed.message}")
    return replace(failed, status=status, message=message, iterations=iterations, solve_time_s=spent,
                   feasible_range_s=ends)
