"""Tuning of :func:`bcbs_ros.core.solver.solve`: what each option does and why it is there.

The defaults are the settings the bench scripts measure best (``bench/bench_solver.py``,
``bench/scaling.py``, ``bench/quality_mode.py``; their pages under ``docs/`` hold the
figures). Every option is validated on construction (:class:`InvalidInputError` naming
the field).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import InvalidInputError
from .guess import START_METHODS
from .verify import DEFAULT_SAMPLES

__all__ = ["OPTIMIZERS", "BACKTRACK_STEPS", "TIME_OBJECTIVES", "SolverOptions"]

#: Values of ``SolverOptions.optimizer``.
OPTIMIZERS = ("slsqp", "interior", "sqp")

#: Values of ``SolverOptions.time_objective``.
TIME_OBJECTIVES = ("min", "max")

#: Fractions of a crossing round's step tried, largest first, before reverting to its start.
BACKTRACK_STEPS = (0.5, 0.25, 0.125)


@dataclass(frozen=True)
class SolverOptions:
    """Tuning of :func:`bcbs_ros.core.solver.solve`.

    Attributes
    ----------
    initial_guess : ``"offset"`` (default: straight lines bent sideways at mid-flight, which
        breaks the symmetric mid-air collision), ``"paper"`` (Eq. (21)-(24)) or
        ``"layered"`` (:mod:`bcbs_ros.core.layered_guess`: rings of bent lines stacked in
        altitude layers, T0 from the longest bent path). From ``large_fleet_uavs`` UAVs
        on it comes second when ``large_fleet_initial_guess`` names another start.
    large_fleet_initial_guess : None (default: ``initial_guess`` for every fleet) or a
        start tried first from ``large_fleet_uavs`` UAVs on, then ``initial_guess``, then
        the fallbacks; the degree-raised attempt uses it too (``bench/large_start.py``
        measures the starts of large fleets).
    fallback_guesses : starts tried in turn when a start gives no verified plan within the
        budget; ``()`` for none.
    fallback_degree_step : then, once more with every degree raised by this much (0: off).
        A start near the edge of the envelope (a steep descent at high speed) can need a
        pull-up that a degree-6 curve cannot draw; the result's degrees say what was used.
    ftol : SLSQP's tolerance on the objective and the constraint violation.
    time_tol_s : the objective is scaled so that SLSQP's ``ftol`` on it is this change of T, s.
    row_margin : path rows are imposed as ``g >= row_margin`` (scaled units: fractions of
        v_max^2, a_max^2, alpha_max ...), so the plan keeps that room between nodes.
    separation_margin : the same for separation rows, in units of E_d^2.
    active_threshold : path rows with scaled slack below it are in the working set.
    separation_threshold : the same for separation rows (0.3: closer than 1.14 E_d). Wider
        than the path band because a new degree of freedom that bends a path toward a
        neighbour is invisible to SLSQP until a separation row sees it.
    large_fleet_uavs, large_fleet_separation_threshold : with at least that many UAVs the
        separation band is the second value (3.0: closer than 2 E_d) from the first round.
        In a large fleet a narrow band lets SLSQP steer unwatched pairs through each other
        round after round; for small fleets the wide band only costs time
        (``bench/scaling.py`` measures both).
    separation_nodes : uniform tau of the separation rows before refinement.
    large_fleet_separation_nodes : the same with at least ``large_fleet_uavs`` UAVs. Most
        separation rows of a large fleet's working set belong to neighbours flying side by
        side, whose distance changes slowly along tau: a coarser grid keeps them watched
        with fewer rows in SLSQP's dense QP, and the refinement adds the closest
        approaches the grid misses (``bench/scaling.py`` measures both).
    max_rounds : working-set / refinement rounds before giving up.
    max_iterations : SLSQP iterations per round.
    warm_start_degrees : degrees solved first, in order, when a UAV's degree is higher
        (empty: off); each step starts from a plan already near its optimum.
    precondition : use the starting-curvature change of variables ``x = x0 + M z``.
    precondition_eps : the regularisation eps in ``M^T (c J^T J + eps I) M = I`` (larger:
        fewer iterations, a slightly worse T).
    precondition_scale : c in that formula. SLSQP's quasi-Newton matrix stands for the
        Hessian of the Lagrangian, whose curvature is far smaller than that of ``J^T J``
        of the working set; with c = 1 its first steps are short.
    backtrack_steps : after a round that crossed unseen rows by more than 10 % of a limit,
        the next round starts at the largest of these fractions of that round's step whose
        crossing is below 10 % (else at the round's start): reverting all the way throws
        away long rounds at high degree.
    stall_window, stall_time_s : an SLSQP run stops once T has fallen by less than
        ``stall_time_s`` over the last ``stall_window`` iterates that (nearly) satisfy the
        working set (0: off). At high degree SLSQP creeps along the speed limits for
        hundreds of iterations of negligible gain; the rule cuts that tail. Every plan is
        still verified; the result's message says when the last SLSQP run stopped on a
        stall. The interior optimizer applies the same rule to its last barrier problem.
    stall_feasibility : iterates whose working-set rows miss their margin by more than this
        (scaled units) do not count for the stall rule (SLSQP is still repairing them).
    verify_samples : dense grid of the final check, per UAV.
    optimizer : ``"slsqp"`` (default) or ``"interior"``: what solves the requested degree.
        The warm-start chain's lower degrees always use SLSQP, and with ``"interior"`` only
        the chain's first degree is solved. ``"interior"`` is the primal-dual interior-point
        method of :mod:`bcbs_ros.core.interior`, for quality mode at high degree
        (``bench/quality_mode.py``): every row at once, node rows with
        ``interior_row_margin``, separation rows on the uniform grid plus rows packed
        around the start's closest approaches. ``"sqp"`` (:mod:`bcbs_ros.core.sqp_stage`)
        solves every degree, the chain's too, by SLSQP's working-set rounds with a sparse
        QP step: SLSQP's model, the QP's cost following the rows' non-zeros, for large
        fleets (``bench/scaling.py --optimizer``).
    large_fleet_optimizer : ``"sqp"`` (default) or ``"slsqp"``: what solves every degree in
        place of SLSQP from ``large_fleet_uavs`` UAVs on (``optimizer="interior"`` is left
        as it is). SLSQP's dense QP leaves the circles of 32 and more UAVs without a plan
        within minutes; the SQP certifies them (``bench/scaling.py --optimizer``).
    interior_row_margin : path-row margin of the interior solve (scaled units as
        ``row_margin``), large enough to cover the overshoot between nodes so that no
        refinement round is needed.
    interior_mu0, interior_mu_stop : first and last barrier parameter (scaled row units).
    interior_max_iterations : Newton steps per interior solve.
    interior_max_rounds : interior solves (refinement rounds) before SLSQP takes over from
        the same start; a solve that does not settle in a few rounds is not going to.
    anytime : when ``budget_s`` runs out after a lower degree of the warm-start chain gave
        a verified plan, return that plan (elevated to the requested degree: the same
        curve, so the same verification) as a success instead of nothing.
    time_objective : ``"min"`` (default): the minimum T; ``"max"``: the longest T the
        degree in use flies within the limits (the top of a time on target's feasible
        range, :mod:`bcbs_ros.core.time_on_target`). Ignored when the problem fixes T
        (``arrival_time_s``): then the control effort is minimised.
    """

    initial_guess: str = "offset"
    large_fleet_initial_guess: str | None = None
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
    large_fleet_separation_nodes: int = 50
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
    large_fleet_optimizer: str = "sqp"
    interior_row_margin: float = 5e-4
    interior_mu0: float = 3e-5
    interior_mu_stop: float = 1e-6
    interior_max_iterations: int = 100
    interior_max_rounds: int = 4
    anytime: bool = True
    time_objective: str = "min"

    def __post_init__(self):
        if self.optimizer not in OPTIMIZERS:
            raise InvalidInputError("optimizer", self.optimizer, f"must be one of {', '.join(map(repr, OPTIMIZERS))}")
        if self.large_fleet_optimizer not in ("slsqp", "sqp"):
            raise InvalidInputError("large_fleet_optimizer", self.large_fleet_optimizer, "must be 'slsqp' or 'sqp'")
        if self.time_objective not in TIME_OBJECTIVES:
            raise InvalidInputError("time_objective", self.time_objective,
                                    f"must be one of {', '.join(map(repr, TIME_OBJECTIVES))}")
        starts = ", ".join(map(repr, START_METHODS))
        for name in ("initial_guess", "large_fleet_initial_guess"):
            if getattr(self, name) not in START_METHODS and not (name == "large_fleet_initial_guess"
                                                                 and getattr(self, name) is None):
                raise InvalidInputError(name, getattr(self, name), f"must be one of {starts}")
        for g in self.fallback_guesses:
            if g not in START_METHODS:
                raise InvalidInputError("fallback_guesses", self.fallback_guesses, f"each must be one of {starts}")
        for name in ("ftol", "time_tol_s", "row_margin", "separation_margin", "active_threshold",
                     "separation_threshold", "large_fleet_separation_threshold",
                     "precondition_eps", "precondition_scale", "stall_time_s", "stall_feasibility",
                     "interior_row_margin", "interior_mu0", "interior_mu_stop"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InvalidInputError(name, v, "must be a finite number > 0")
        for name, low in (("separation_nodes", 2), ("large_fleet_separation_nodes", 2), ("fallback_degree_step", 0), ("max_rounds", 1),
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


