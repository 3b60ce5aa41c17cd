"""One request from trigger to plan: goals, starts, warm start, solve, and the checks after.

The plan is published only if the solve gives a certified-safe success *and* it is ready
before the epoch t0; otherwise the answer says why and the plan in force stays. The
solver is passed in (the node imports it in its worker, off the executor's start-up).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..core.errors import BcbsError
from ..core.plan import FleetPlan, make_plan
from ..core.result import SolveStatus
from . import answers
from .arrival import on_target
from .goals import FleetGoals, build_problem, fleet_goals
from .partial import named_request
from .prediction import warm_start


@dataclass(frozen=True)
class Planned:
    """What came of one request.

    Attributes
    ----------
    plan : the plan to publish, or None.
    answer : when ``plan`` is None, the refusal or failure to publish; else None.
    result : the solver's PlanResult (None when refused before the solve).
    fleet : the request's goals (None when they could not be built).
    stats : key-values of the solve, for the ``plan_published`` answer.
    """

    plan: FleetPlan | None
    answer: answers.Answer | None
    result: object = None
    fleet: FleetGoals | None = None
    stats: dict | None = None


def plan_request(req, uav_ids, newest: FleetPlan | None, plan_at: Callable, vehicle_of: Callable,
                 solve: Callable, options_of: Callable, clock_ns: Callable) -> Planned:
    """Plan ``req`` (a :class:`bcbs_ros.fleet.requests.Request`): for the whole fleet, or
    with ``replan_scope`` ``named`` for the named UAVs only, against the others' plans in
    force (:mod:`.partial`; the plan then names only them).

    Parameters
    ----------
    uav_ids : every UAV of the planner; ``newest``: the newest plan published, or None.
    plan_at : ``plan_at(uid, t_ns)``, the plan ``uid`` flies then, or None.
    vehicle_of : ``vehicle_of(values)``, the Vehicle of the parameter values.
    solve, options_of : :func:`bcbs_ros.core.solver.solve` and ``SolverOptions``.
    clock_ns : ROS time now, ns (read after the solve: a late plan is not published).
    """
    values = req.values
    scope = values.get("replan_scope", "fleet")
    committed = ()
    try:
        if scope == "named":
            named = named_request(uav_ids, req.trigger, req.odometry, req.now_ns, req.t0_ns, values,
                                  vehicle_of(values), plan_at)
            fleet, committed = named.goals, named.committed
        else:
            fleet = fleet_goals(uav_ids, req.trigger, req.odometry, req.now_ns, values["max_odom_age_s"], newest,
                                lambda uid: plan_at(uid, req.t0_ns))
    except BcbsError as exc:
        return Planned(None, answers.refused(req, str(exc)))
    try:
        built = build_problem(fleet, req.trigger, req.odometry, req.t0_ns, values, vehicle_of(values), plan_at,
                              committed)
    except BcbsError as exc:
        return Planned(None, answers.refused(req, f"invalid start or goal: {exc}"))
    budget, options = values["solve_budget_s"] or None, options_of(optimizer=values["optimizer"])
    try:
        problem = on_target(built.problem, req.trigger, req.t0_ns)
    except BcbsError as exc:
        # An arrival that has passed: say when the fleet could arrive instead. Imported
        # here, as the solver is: the node imports this module at start-up.
        from ..core.time_on_target import feasible_range
        ends = feasible_range(built.problem, solve, budget_s=budget, options=options).ends_s
        return Planned(None, answers.arrival_passed(req, str(exc), ends), None, fleet)
    warm = warm_start(problem.uavs, built.plans_used, req.t0_ns, wind_mps=problem.wind_mps)
    result = solve(problem, budget_s=budget, warm_start=warm, options=options)
    stats = answers.solve_values(result, answers.request_scope(fleet, req.trigger, built.sources,
                                                               problem, warm))
    stats["scope"] = scope
    if problem.arrival_time_s is not None:
        stats["arrival_time_s"] = f"{problem.arrival_time_s:.3f}"  # the T asked, s
    if result.status is SolveStatus.ARRIVAL_TIME_INFEASIBLE:
        return Planned(None, answers.arrival_refused(req, result, stats), result, fleet, stats)
    if not result.success:
        return Planned(None, answers.solve_failed(req, result, stats), result, fleet, stats)
    now = clock_ns()
    if now >= req.t0_ns:
        return Planned(None, answers.late(req, (now - req.t0_ns) * 1e-9, stats), result, fleet, stats)
    plan = make_plan(req.t0_ns, tuple(fleet.goals), result.control_points, result.T_s,
                     wind_mps=built.problem.wind_mps)
    return Planned(plan, None, result, fleet, stats)


def warm_up(solve: Callable) -> FleetPlan | None:
    """One case-1 solve and the plan path after it (the plan, the prediction on it), for
    nothing: the first trigger of a process would otherwise pay for the first calls.
    Returns the plan (for the caller's own first calls), or None if the solve failed."""
    from ..core.scenario import load_scenario
    problem = load_scenario("case1")
    result = solve(problem, budget_s=5.0)
    if not result.success:
        return None
    ids = tuple(u.id for u in problem.uavs)
    plan = make_plan(10**9, ids, result.control_points, result.T_s)
    vehicle = problem.uavs[0].vehicle
    for t_ns in (10**9, 10**9 + int(2 * result.T_s * 1e9)):
        plan.state_at(ids[0], t_ns, vehicle)
    plan.final_state(ids[0])
    return plan
