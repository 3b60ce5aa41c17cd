"""The solve loop: paper case 1, status handling, determinism, regressions."""
import math
from dataclasses import replace

import numpy as np
import pytest

from bcbs_ros.core import BoundaryState, Problem, SolveStatus, UavSpec, Vehicle, bernstein
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.nlp import CooperativeNlp, Selection
from bcbs_ros.core.solver import SolverOptions, solve
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.core.verify import verify

from core_cases import make_case1, straight_flight_bound_s
from reference import assert_plan_within_limits

RNG_SEED = 12345
PAPER_CASE1_BCBS_T = 197.8359  # Table 3


def test_case1_is_certified_safe_and_beats_the_paper(case1_problem, case1_result):
    r = case1_result
    assert r.status is SolveStatus.CONVERGED and r.success and r.safe
    assert r.T_s <= PAPER_CASE1_BCBS_T
    # No plan beats the kinematic bound of the slowest UAV flying alone (core_cases).
    assert max(straight_flight_bound_s(u) for u in case1_problem.uavs) < r.T_s
    assert r.report.separation.certified
    assert r.report.separation.min_lower_bound_m >= 300.0
    assert r.iterations > 0 and r.solve_time_s > 0
    assert [P.shape for P in r.control_points] == [(7, 3)] * 3
    # The result's own report is what verify() says again (the same judge: a consistency
    # check; the independent one is the next test).
    again = verify(case1_problem, r.T_s, r.control_points)
    assert again.ok and again.separation.min_lower_bound_m == pytest.approx(r.report.separation.min_lower_bound_m)


def test_case1_plan_meets_every_limit_and_E_d_on_an_independent_dense_evaluation(case1_problem, case1_result):
    # Curves by binomial sums and controls by a 2 x 2 Newton on Eq. (1) written in the
    # test's own module, at ten times verify's samples: neither bernstein nor dynamics
    # nor verify is asked.
    r = case1_result
    closest = assert_plan_within_limits(case1_problem, r.T_s, r.control_points)
    # The certificate's bracket contains the dense minimum.
    assert r.report.separation.min_lower_bound_m <= closest + 1e-9


def test_case1_plan_meets_the_boundary_conditions_exactly(case1_problem, case1_result):
    T = case1_result.T_s
    for uav, P in zip(case1_problem.uavs, case1_result.control_points):
        np.testing.assert_allclose(P[0], uav.start.position, atol=1e-9)
        np.testing.assert_allclose(P[-1], uav.goal.position, atol=1e-9)
        vel = bernstein.evaluate(P, [0.0, 1.0], 1) / T
        np.testing.assert_allclose(vel[0], uav.start.velocity, atol=1e-9)
        np.testing.assert_allclose(vel[1], uav.goal.velocity, atol=1e-9)


def test_solve_is_deterministic(case1_problem, case1_result):
    again = solve(case1_problem)
    assert again.T_s == case1_result.T_s
    for a, b in zip(again.control_points, case1_result.control_points):
        np.testing.assert_array_equal(a, b)


def test_result_arrays_are_read_only(case1_result):
    with pytest.raises(ValueError):
        case1_result.control_points[0][0, 0] = 1.0


def test_paper_initial_guess_also_gives_a_certified_plan(case1_problem):
    r = solve(case1_problem, options=SolverOptions(initial_guess="paper"))
    assert r.success and r.safe and r.T_s < 200.0


def test_tiny_budget_is_reported_and_never_a_success(case1_problem):
    r = solve(case1_problem, budget_s=1e-4)
    assert r.status is SolveStatus.BUDGET_EXCEEDED and not r.success
    assert "solve_budget_s" in r.message


def _budget_runs_out_at_the_top_degree(monkeypatch, top: int):
    """Make the budget run out as the top degree's phase starts, after the chain's lower
    degrees finished: deterministic, unlike a wall-time budget on a shared machine."""
    from bcbs_ros.core import slsqp_stage
    from bcbs_ros.core.stage import BudgetExceeded

    real = slsqp_stage.solve_fixed_degree

    def phase(problem, *args, **kwargs):
        if max(problem.uavs[0].degree) == top:
            raise BudgetExceeded
        return real(problem, *args, **kwargs)

    monkeypatch.setattr(slsqp_stage, "solve_fixed_degree", phase)


def test_spent_budget_returns_the_chains_verified_lower_degree_plan(case1_problem, monkeypatch):
    # Regression guard for the anytime result: a budget that ran out at degree 12 used to
    # return no plan although the chain had a verified degree-10 plan of the same mission.
    direct = solve(case1_problem.with_changes(degree=10))
    problem = case1_problem.with_changes(degree=12)
    _budget_runs_out_at_the_top_degree(monkeypatch, 12)
    r = solve(problem, budget_s=600.0)
    assert r.success and r.safe and r.stats.anytime_degree == 10
    assert "degree-10" in r.message and "solve_budget_s = 600 s ran out" in r.message
    # Elevated to the requested degree: same layout as a degree-12 plan, same curve.
    assert r.degrees == (12, 12, 12)
    assert r.T_s == pytest.approx(direct.T_s, abs=1e-9)
    assert r.rounds == direct.rounds >= 1  # the rounds of the stage that gave the plan
    tau = np.linspace(0.0, 1.0, 201)
    for P, Q in zip(r.control_points, direct.control_points):
        np.testing.assert_allclose(bernstein.evaluate(P, tau), bernstein.evaluate(Q, tau), atol=1e-7)
    assert verify(problem, r.T_s, r.control_points).ok


def test_spent_budget_without_anytime_returns_no_plan(case1_problem, monkeypatch):
    _budget_runs_out_at_the_top_degree(monkeypatch, 12)
    r = solve(case1_problem.with_changes(degree=12), budget_s=600.0,
              options=SolverOptions(anytime=False))
    assert r.status is SolveStatus.BUDGET_EXCEEDED and not r.success and r.stats.anytime_degree is None


def test_spent_budget_before_any_verified_plan_returns_no_plan(case1_problem, monkeypatch):
    # Degree 6 has no chain: nothing verified to fall back on.
    _budget_runs_out_at_the_top_degree(monkeypatch, 6)
    r = solve(case1_problem, budget_s=600.0)
    assert r.status is SolveStatus.BUDGET_EXCEEDED and not r.success


@pytest.mark.parametrize("budget", [0.0, -1.0, math.nan, "1"])
def test_bad_budget_is_invalid_input_naming_it(case1_problem, budget):
    r = solve(case1_problem, budget_s=budget)
    assert r.status is SolveStatus.INVALID_INPUT and "budget_s" in r.message and not r.success


def test_not_a_problem_is_invalid_input():
    r = solve({"uavs": []})
    assert r.status is SolveStatus.INVALID_INPUT and "problem" in r.message


def test_unflyable_mission_is_infeasible_with_a_reason():
    # No curve of any degree flies this: with F_Tmax = 0.5 N below the zero-lift drag at
    # v_min (1/2 rho v_min^2 S C_D0 = 0.84 N), the energy rate (F_T cos(alpha) - D) v is
    # negative everywhere, so the UAV cannot end at its start altitude and speed.
    # (An 8 km climb over 1 km of ground, used here before, is flyable: one wide loop,
    # T = 1135 s, verified at 200 001 samples; the solver found it once it got faster.)
    vehicle = Vehicle(thrust_max_n=0.5)
    drag_floor = 0.5 * vehicle.air_density * vehicle.v_min_mps**2 * vehicle.wing_area_m2 * vehicle.cd0
    assert vehicle.thrust_max_n < drag_floor
    uav = UavSpec("weak", BoundaryState((0, 0, 1000), 25.0, 0.0, 0.0), BoundaryState((4000, 0, 1000), 25.0, 0.0, 0.0),
                  vehicle=vehicle)
    r = solve(Problem((uav,)), options=SolverOptions(max_rounds=4))
    assert r.status is SolveStatus.INFEASIBLE and not r.success
    assert "violated" in r.message


def test_regression_boundary_speed_on_the_limit_still_solves():
    """Guards the constant boundary rows: a start at v_max (paper case 9) made every row
    margin infeasible at tau = 0 before they were left out of the NLP."""
    p = make_case1(speed=32.0)
    r = solve(p)
    assert r.success, r.message
    assert r.report.separation.certified


def test_regression_boundary_outside_the_envelope_is_refused_by_name():
    with pytest.raises(InvalidInputError, match=r"uav\[a\]\.start\.speed_mps"):
        UavSpec("a", BoundaryState((0, 0, 0), 40.0), BoundaryState((5000, 0, 0), 25.0))


def test_single_uav_and_mixed_axis_degrees():
    uav = UavSpec("solo", BoundaryState((0, 0, 3000), 25.0, 0.0, 0.0),
                  BoundaryState((4000, 1000, 3200), 25.0, 0.0, 0.0), degree=(6, 7, 5))
    problem = Problem((uav,))
    r = solve(problem)
    assert r.success, r.message
    assert r.control_points[0].shape == (8, 3)  # axes elevated to the UAV's highest degree
    assert_plan_within_limits(problem, r.T_s, r.control_points)
    assert straight_flight_bound_s(uav) < r.T_s


def _assert_jacobian_matches_central_differences(nlp, x, sel):
    J = nlp.jacobian(x, sel)
    fd = np.empty_like(J)
    for v in range(nlp.n_vars):
        e = np.zeros(nlp.n_vars)
        e[v] = 1e-6
        fd[:, v] = (nlp.rows(x + e, sel) - nlp.rows(x - e, sel)) / 2e-6
    np.testing.assert_allclose(J, fd, atol=1e-6 * max(1.0, np.abs(J).max()))


def test_nlp_jacobian_matches_finite_differences_with_mixed_degrees(case1_problem):
    p = replace(case1_problem, uavs=(replace(case1_problem.uavs[0], degree=(6, 7, 5)),) + case1_problem.uavs[1:])
    nlp = CooperativeNlp(p, bernstein.lgl_nodes(30), np.linspace(0, 1, 50), T_ref=200.0)
    rng = np.random.default_rng(RNG_SEED)
    x = np.concatenate(([1.0], rng.normal(size=nlp.n_vars - 1) * 0.5))
    sel = Selection.from_flat(nlp, rng.choice(nlp.n_rows, 300, replace=False))
    _assert_jacobian_matches_central_differences(nlp, x, sel)
    # Selected rows are the same numbers as the full evaluation.
    np.testing.assert_allclose(nlp.rows(x, sel), nlp.all_rows(x)[sel.flat(nlp)])


def test_nlp_jacobian_with_one_degree_matches_finite_differences_across_uavs(case1_problem, case1_result):
    # Guards the per-UAV slice scatter of the one-degree Jacobian: rows of all three UAVs
    # and of every pair.
    problem = case1_problem.with_changes(degree=8, nodes=20)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(20), np.linspace(0, 1, 30), T_ref=case1_result.T_s)
    x = nlp.pack(case1_result.T_s, [bernstein.elevate(P, 8) for P in case1_result.control_points])
    rng = np.random.default_rng(RNG_SEED)
    sel = Selection.from_flat(nlp, np.sort(rng.choice(nlp.n_rows, 400, replace=False)))
    assert len({int(u) for u in sel.path_uav}) == 3 and sel.n_sep > 0
    _assert_jacobian_matches_central_differences(nlp, x, sel)


def test_nlp_pack_and_unpack_round_trip(case1_problem, case1_result):
    nlp = CooperativeNlp(case1_problem, bernstein.lgl_nodes(20), np.linspace(0, 1, 10), T_ref=150.0)
    x = nlp.pack(case1_result.T_s, case1_result.control_points)
    assert nlp.T_of(x) == pytest.approx(case1_result.T_s)
    for a, b in zip(nlp.control_points(x), case1_result.control_points):
        np.testing.assert_allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("bad", [dict(initial_guess="magic"), dict(ftol=0.0), dict(max_rounds=0),
                                 dict(precondition_scale=0.0), dict(stall_window=-1), dict(stall_time_s=math.inf),
                                 dict(backtrack_steps=(0.5, 1.0)), dict(anytime="yes"), dict(precondition=1)])
def test_bad_solver_options_name_the_field(bad):
    name = next(iter(bad))
    with pytest.raises(InvalidInputError, match=name):
        SolverOptions(**bad)


def test_vehicle_validation_names_field_and_value():
    with pytest.raises(InvalidInputError, match=r"vehicle.mass_kg = -1"):
        Vehicle(mass_kg=-1)
    with pytest.raises(InvalidInputError, match="v_max_mps"):
        Vehicle(v_min_mps=30, v_max_mps=20)


def test_backtrack_keeps_part_of_a_step_that_crossed_far(case1_problem, case1_result):
    from bcbs_ros.core import slsqp_stage as S
    from bcbs_ros.core.options import BACKTRACK_STEPS
    nlp = CooperativeNlp(case1_problem, bernstein.lgl_nodes(100), np.linspace(0.0, 1.0, 200), T_ref=200.0)
    keep = ~nlp.constant_rows
    x_prev = nlp.pack(case1_result.T_s, case1_result.control_points)
    assert nlp.all_rows(x_prev)[keep].min() >= -1e-6  # a verified plan: on the right side
    # The same curves 10 % faster: v^2 grows by 1/0.81, the speed rows are crossed by 23 %.
    x_end = x_prev.copy()
    x_end[0] *= 0.9
    assert nlp.all_rows(x_end)[keep].min() < -S.REVERT_VIOLATION
    x = S.backtrack(nlp, x_prev, x_end, SolverOptions())
    t = (x[0] - x_prev[0]) / (x_end[0] - x_prev[0])
    assert any(t == pytest.approx(step) for step in BACKTRACK_STEPS)
    np.testing.assert_allclose(x, x_prev + t * (x_end - x_prev), rtol=0, atol=1e-12)
    assert nlp.all_rows(x)[keep].min() >= -S.REVERT_VIOLATION
    # With no fraction allowed it falls back to the start of the round.
    np.testing.assert_array_equal(S.backtrack(nlp, x_prev, x_end, SolverOptions(backtrack_steps=())), x_prev)


def test_backtrack_never_returns_a_point_whose_T_is_not_positive(case1_problem, case1_result):
    # A run stopped with T below zero (the divergence stop): the fractions 1/2 and 1/4 of
    # its step land at T < 0 and T = 0, where no curve exists; 1/8 is the first candidate.
    from bcbs_ros.core import slsqp_stage as S
    nlp = CooperativeNlp(case1_problem, bernstein.lgl_nodes(100), np.linspace(0.0, 1.0, 200), T_ref=200.0)
    x_prev = nlp.pack(case1_result.T_s, case1_result.control_points)
    x_end = x_prev.copy()
    x_end[0] = -3.0 * x_prev[0]  # T(t) = T_prev (1 - 4 t): zero at t = 1/4
    x = S.backtrack(nlp, x_prev, x_end, SolverOptions(backtrack_steps=(0.5, 0.25)))
    np.testing.assert_array_equal(x, x_prev)  # neither fraction has T > 0: back to the start
    x = S.backtrack(nlp, x_prev, x_end, SolverOptions(backtrack_steps=(0.5, 0.25, 0.01)))
    assert x[0] == pytest.approx(0.96 * x_prev[0])  # T 4 % shorter: crossed by less than REVERT_VIOLATION


def test_a_stalled_run_is_stopped_said_and_still_verified():
    p = make_case1(degree=10)
    full = solve(p, options=SolverOptions(stall_window=0))
    # A coarse rule (T down by < 50 ms over 5 iterates) stops the n = 10 stage early.
    r = solve(p, options=SolverOptions(stall_window=5, stall_time_s=0.05))
    assert full.success and r.success, (full.message, r.message)
    assert "stalled" in r.message and "stalled" not in full.message
    assert verify(p, r.T_s, r.control_points).ok
    assert r.iterations < full.iterations


def test_stall_stop_where_scipy_ignores_stop_iteration_keeps_the_stalled_iterate(monkeypatch):
    # SciPy before 1.17 lets a callback's StopIteration out of SLSQP; the stall rule then
    # stops it with its own exception. Forced here on any SciPy: the same stalled iterate,
    # so the same plan, and SLSQP's iterations counted by its callbacks.
    from bcbs_ros.core import slsqp_stage
    p = make_case1(degree=10)
    options = SolverOptions(stall_window=5, stall_time_s=0.05)
    native = solve(p, options=options)
    monkeypatch.setattr(slsqp_stage, "_slsqp_honours_stop_iteration", lambda: False)
    own = solve(p, options=options)
    assert native.success and own.success and "stalled" in own.message
    assert own.T_s == pytest.approx(native.T_s, abs=1e-9)
    assert own.rounds == native.rounds
    assert abs(own.iterations - native.iterations) <= own.rounds
    assert verify(p, own.T_s, own.control_points).ok


def _swapped_mid_flight(problem, result, t_s):
    """``problem`` restarted where ``result`` has each UAV at ``t_s``, uav2's and uav3's
    goals swapped: the offset start's straight lines then cut across the headings flown."""
    uavs = []
    for u, P, goal in zip(problem.uavs, result.control_points,
                          [problem.uavs[0].goal, problem.uavs[2].goal, problem.uavs[1].goal]):
        p, v, _ = BezierTrajectory(P, result.T_s).sample(t_s)
        uavs.append(replace(u, start=BoundaryState.from_position_velocity(p[0], v[0]), goal=goal))
    return replace(problem, uavs=tuple(uavs))


@pytest.mark.parametrize("own_exception", [False, True], ids=["this_scipys_stop", "own_exception"])
def test_a_run_whose_T_falls_below_zero_is_stopped_at_once_and_the_next_start_solves(case1_problem, case1_result,
                                                                                     monkeypatch, own_exception):
    # Regression guard: from the offset start of this replan SLSQP left the problem (T near
    # -1e6 s) and ran its 400 iterations there; the attempt took 425 in all, seconds.
    # Both ways of stopping: StopIteration where this SciPy honours it (1.17), else (and
    # forced here) the stage's own exception, as on SciPy 1.11.
    from bcbs_ros.core import slsqp_stage
    if own_exception:
        monkeypatch.setattr(slsqp_stage, "_slsqp_honours_stop_iteration", lambda: False)
    p = _swapped_mid_flight(case1_problem, case1_result, 13.0)
    r = solve(p)
    assert r.success and r.stats.restarts == 1 and "attempt 2: start 'paper'" in r.message, r.message
    assert r.iterations < 150, r.iterations  # the diverged runs stopped within a few iterations
    # The same plan as the paper start alone, solved without the diverging attempt.
    alone = solve(p, options=SolverOptions(initial_guess="paper", fallback_guesses=()))
    assert alone.success and r.T_s == pytest.approx(alone.T_s, abs=1e-9)
    assert verify(p, r.T_s, r.control_points).ok
    assert_plan_within_limits(p, r.T_s, r.control_points)


def _replan_from(problem, result, fraction):
    """``problem`` restarted at ``fraction`` of ``result``'s flight, same goals, and the rest
    of each curve there (the warm start a planner has for an unchanged mission)."""
    t = fraction * result.T_s
    uavs, rest = [], []
    for u, P in zip(problem.uavs, result.control_points):
        p, v, _ = BezierTrajectory(P, result.T_s).sample(t)
        uavs.append(replace(u, start=BoundaryState.from_position_velocity(p[0], v[0])))
        rest.append(bernstein.subdivide(P, fraction)[1])
    return replace(problem, uavs=tuple(uavs)), (result.T_s * (1.0 - fraction), rest)


def test_warm_start_from_the_rest_of_the_plan_in_force_converges_faster_to_the_same_T(case1_problem, case1_result):
    problem, result = case1_problem, case1_result
    replan, warm = _replan_from(problem, result, 0.3)
    cold = solve(replan)
    hot = solve(replan, warm_start=warm)
    assert cold.success and hot.success, (cold.message, hot.message)
    assert hot.stats.warm_start == (True, True, True)
    assert hot.T_s == pytest.approx(cold.T_s, rel=1e-3)
    assert hot.iterations < cold.iterations, (hot.iterations, cold.iterations)
    # Partly warm (one UAV from the usual start) is still a verified plan.
    part = solve(replan, warm_start=(warm[0], [warm[1][0], None, warm[1][2]]))
    assert part.success and part.stats.warm_start == (True, False, True)


@pytest.mark.parametrize("warm, words", [
    ((float("nan"), [None, None, None]), "warm_start T_s"),
    ((100.0, [None]), "one entry per UAV"),
    ((100.0, [np.zeros((5, 3)), None, None]), "warm_start control points of uav1"),
    ("not a pair", "warm_start"),
])
def test_a_bad_warm_start_is_invalid_input_naming_it(case1_problem, warm, words):
    problem = case1_problem
    res = solve(problem, warm_start=warm)
    assert res.status.value == "invalid_input" and words in res.message, res.message


def test_regression_pin_24_uav_circle_is_certified_with_default_options():
    """Guards the large-fleet separation band: with the 0.3 band of small fleets the
    N = 24 circle gave no plan in 300-600 s (SLSQP steered unwatched pairs through each
    other round after round); with 3.0 from the first round it solves in seconds.

    Regression pin: 215.081 s is the value this implementation gave, not a reference; the
    independent assertion beside it is the kinematic bound no plan can beat."""
    from bcbs_ros.core.scenario import circle_problem
    # Some seconds to tens of seconds on a busy machine: the one guard of the band.
    problem = circle_problem(24)
    r = solve(problem, budget_s=120.0)
    assert r.success, r.message
    assert r.report.separation.certified and r.report.separation.min_lower_bound_m >= 300.0
    assert max(straight_flight_bound_s(u) for u in problem.uavs) < r.T_s
    assert r.T_s == pytest.approx(215.081, abs=0.05)


@pytest.mark.parametrize("end", ["start", "goal"])
def test_two_starts_or_two_goals_closer_than_E_d_are_refused_by_field(case1_problem, end):
    # The planner answers these "invalid start or goal": a predicted start can be the cause.
    u0, u1 = case1_problem.uavs[:2]
    near = replace(getattr(u0, end), position_m=tuple(np.add(getattr(u0, end).position_m, (120.0, 0.0, 0.0))))
    uavs = (u0, replace(u1, **{end: near})) + case1_problem.uavs[2:]
    with pytest.raises(InvalidInputError) as err:
        replace(case1_problem, uavs=uavs)
    assert err.value.field in (f"uav[{u0.id}].{end}.position_m", f"uav[{u1.id}].{end}.position_m")
    assert "120.0 m" in str(err.value) and "separation_m = 300" in str(err.value)


def test_regression_warm_start_with_every_row_slack_still_solves():
    # Two parallel straight lines flown slowly: every row has room, the first working set
    # is empty, and the stall callback used to take the min of an empty array
    # ("numerical failure: zero-size array to reduction operation minimum").
    n = 12
    uavs = tuple(UavSpec(k, BoundaryState((0.0, y, 3000.0), 25.0, 0.0, 0.0),
                         BoundaryState((6000.0, y, 3000.0), 25.0, 0.0, 0.0), degree=n)
                 for k, y in (("a", 0.0), ("b", 450.0)))
    s = np.linspace(0, 1, n + 1)[:, None]
    lines = [np.array([0.0, y, 3000.0]) + s * np.array([6000.0, 0.0, 0.0]) for y in (0.0, 450.0)]
    for optimizer in ("slsqp", "interior"):
        r = solve(Problem(uavs, nodes=60), warm_start=(240.0, lines), options=SolverOptions(optimizer=optimizer))
        assert r.success and r.safe, (optimizer, r.message)
        assert r.T_s < 240.0
