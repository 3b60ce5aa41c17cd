"""The interior-point stage (quality mode), and SLSQP from the same start when it fails.

Every row at once (:func:`bcbs_ros.core.interior.interior_point`), then the dense check;
points found violated join the grids and the solve goes on from there, multipliers
carried over. Used for the requested degree when ``SolverOptions.optimizer`` is
``"interior"`` and the start is a verified lower-degree plan or a warm start.
"""
from __future__ import annotations

import logging

import numpy as np

from . import bernstein, slsqp_stage
from .grids import closest_approach_tau, merge_tau
from .interior import barrier_weights, carry_multipliers, interior_point
from .nlp import CooperativeNlp
from .options import SolverOptions
from .problem import Problem
from .stage import Clock, StageResult, failure_message, refine_grids
from .stats import StatsBuilder

_log = logging.getLogger(__name__)

#: Slack push of the interior solve (``interior_point``'s ``slack_push``) at its start and
#: after a refinement. The start is the lower degree's optimum, on its node rows and on
#: the separation rows of its margin: a small push off them saves Newton steps
#: (``bench/quality_mode.py``).
INTERIOR_START_PUSH = 1e-4
INTERIOR_REFINE_PUSH = 1e-5


def solve_fixed_degree_interior(problem: Problem, x0_cps, T0, opts: SolverOptions, clock: Clock,
                                stats: StatsBuilder) -> StageResult:
    """:func:`~bcbs_ros.core.slsqp_stage.solve_fixed_degree` with the interior-point method:
    every row at once, then the dense check; points it finds violated join the grids and
    the solve goes on from there (multipliers carried over, barrier parameter at its last
    value)."""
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
        stats.interior_iterations.append(last.nit)
        if last.status == 4:  # a start that is not finite: nothing to verify
            return StageResult(nlp, x, last, iterations, None, rnd)
        check = refine_grids(problem, nlp, x, opts)
        if check.verified or last.status in (2, 3) or rnd == rounds:
            # Verified; or a run that found no step (another round from the same point
            # would repeat it); or the last round. Unverified: SLSQP takes over.
            stats.rounds = rnd
            return StageResult(nlp, x, last, iterations, check.report, rnd)
        new = CooperativeNlp(problem, check.path_tau, check.sep_tau, T_ref=T0)
        z = carry_multipliers(nlp, new, z)
        nlp = new
        mu, push = opts.interior_mu_stop, INTERIOR_REFINE_PUSH
        stats.refinements += 1


def solve_quality(problem: Problem, x0_cps, T0, opts: SolverOptions, clock: Clock,
                  stats: StatsBuilder) -> StageResult:
    """The interior solve, and SLSQP from the same start if it gave no verified plan or
    took no step: the interior optimizer may be slower to fail, never less likely to give
    a plan, and a run that stopped at once does not return its start as an optimum. A
    verified plan of a run that hit its iteration limit is kept, as SLSQP's are
    ("verified, optimality not confirmed"): SLSQP from the same start would spend far
    longer for a marginally shorter T."""
    stage = solve_fixed_degree_interior(problem, x0_cps, T0, opts, clock, stats)
    if stage.iterations > 0 and stage.verified:
        stats.optimizer = "interior"
        return stage
    _log.info("interior solve gave no verified plan (%s); SLSQP from the same start",
              failure_message(stage.report, stage.last) if stage.report is not None and not stage.report.ok
              else stage.last.message)
    stats.interior_fallback = True
    fallback = slsqp_stage.solve_fixed_degree(problem, x0_cps, T0, opts, clock, stats)
    return StageResult(fallback.nlp, fallback.x, fallback.last, stage.iterations + fallback.iterations,
                       fallback.report, fallback.rounds)
