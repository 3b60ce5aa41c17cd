"""Time on target: T fixed to ``arrival_time_s``, the control-effort objective, the feasible range."""
import math
from dataclasses import replace

import numpy as np
import pytest

from bcbs_ros.core import SolveStatus, bernstein
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.nlp import L_REF_M, CooperativeNlp
from bcbs_ros.core.objective import ControlEffort, effort_matrix, progress_rows
from bcbs_ros.core.options import SolverOptions
from bcbs_ros.core.solver import solve
from bcbs_ros.core.time_on_target import feasible_range

from core_cases import make_case1, straight_flight_bound_s
from reference import assert_plan_within_limits, bezier

RNG_SEED = 20261219
#: The minimum T of case 1 at degree 6 (the issue's figure, and the min-time tests').
CASE1_MIN_T_S = 197.8


def _gauss(order: int):
    """Gauss-Legendre nodes and weights on [0, 1], exact for polynomials of degree < 2 order."""
    x, w = np.polynomial.legendre.leggauss(order)
    return 0.5 * (x + 1.0), 0.5 * w


@pytest.fixture(scope="module")
def below_minimum():
    return solve(replace(make_case1(), arrival_time_s=180.0))


@pytest.mark.parametrize("n", [2, 3, 6, 9])
def test_effort_matrix_is_the_integral_of_the_squared_second_derivative(n):
    rng = np.random.default_rng(RNG_SEED + n)
    tau, w = _gauss(n + 2)
    for _ in range(5):
        P = rng.normal(scale=1000.0, size=(n + 1, 1))
        exact = float(w @ bezier(P, tau, 2)[:, 0] ** 2)
        assert P[:, 0] @ effort_matrix(n) @ P[:, 0] == pytest.approx(exact, rel=1e-10)


def test_effort_matrix_vanishes_on_straight_uniform_lines():
    # p(tau) = a + b tau has p'' = 0: control points equally spaced on a line.
    P = 3.0 + 7.0 * np.arange(7) / 6
    assert abs(P @ effort_matrix(6) @ P) < 1e-9


def _case1_nlp(T, degree=6):
    problem = replace(make_case1(degree=degree), arrival_time_s=T)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(problem.nodes), np.linspace(0, 1, 50), T_ref=T)
    rng = np.random.default_rng(RNG_SEED)
    x = np.concatenate(([1.0], rng.normal(scale=2.0, size=nlp.n_vars - 1)))
    return problem, nlp, x


@pytest.mark.parametrize("degree", [6, (5, 6, 8)])
def test_control_effort_is_the_time_integral_of_squared_acceleration_in_g2_s(degree):
    problem, nlp, x = _case1_nlp(220.0, degree)
    T = 220.0
    t, w = _gauss(12)
    # In time: 1 / (N g^2) sum_i int_0^T |p ddot_i(t)|^2 dt, with p ddot = p'' / T^2.
    total = sum(float(w @ np.sum((bezier(P, t, 2) / T**2) ** 2, axis=1)) * T for P in nlp.control_points(x))
    assert ControlEffort(nlp).value(x) == pytest.approx(total / (3 * 9.81**2), rel=1e-10)


def test_control_effort_gradient_and_hessian_match_finite_differences():
    _, nlp, x = _case1_nlp(250.0)
    effort = ControlEffort(nlp)
    g, H = effort.gradient(x), effort.hessian()
    h = 1e-5
    for k in range(nlp.n_vars):
        e = np.zeros(nlp.n_vars)
        e[k] = h
        fd = (effort.value(x + e) - effort.value(x - e)) / (2 * h)
        assert fd == pytest.approx(g[k], rel=1e-6, abs=1e-9)
        fd_row = (effort.gradient(x + e) - effort.gradient(x - e)) / (2 * h)
        np.testing.assert_allclose(fd_row, H[k], rtol=1e-6, atol=1e-9)
    assert g[0] == 0.0 and not H[0].any()  # T is no variable
    np.testing.assert_allclose(H, H.T)
    assert np.linalg.eigvalsh(H[1:, 1:]).min() > 0  # strictly convex in the control points


@pytest.mark.parametrize("degree", [6, (5, 6, 8)])
def test_progress_rows_are_the_hodograph_control_points_along_the_goal_direction(degree):
    _, nlp, x = _case1_nlp(250.0, degree)
    x = x.copy()
    x[0] = 1.3  # T is a variable of the max-T solve: the rows follow it
    R, r = progress_rows(nlp)
    expected = []
    for uav, P in zip(nlp.problem.uavs, nlp.control_points(x)):  # elevated to one degree
        d = (uav.goal.position - uav.start.position) / uav.straight_distance_m
        expected.append(np.diff(P, axis=0) @ d / L_REF_M)
    np.testing.assert_allclose(R @ x + r, np.concatenate(expected), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("target", [200.0, 220.0, 250.0])
def test_case1_on_time_is_certified_with_exactly_that_T(target):
    problem = replace(make_case1(), arrival_time_s=target)
    r = solve(problem)
    assert r.status is SolveStatus.CONVERGED and r.success and r.safe, r.message
    assert abs(r.T_s - target) <= 1e-9
    assert r.report.separation.certified and r.feasible_range_s is None
    assert_plan_within_limits(problem, r.T_s, r.control_points)
    for uav, P in zip(problem.uavs, r.control_points):
        np.testing.assert_allclose(P[[0, -1]], [uav.start.position, uav.goal.position], atol=1e-9)
        vel = bezier(P, np.array([0.0, 1.0]), 1) / target
        np.testing.assert_allclose(vel, [uav.start.velocity, uav.goal.velocity], atol=1e-9)


def test_on_time_plan_spends_less_effort_than_its_start():
    from bcbs_ros.core.guess import initial_guess
    problem, nlp, _ = _case1_nlp(250.0)
    T0, start = initial_guess(problem)
    assert T0 == 250.0
    r = solve(problem)
    effort = ControlEffort(nlp)
    assert effort.value(nlp.pack(250.0, r.control_points)) < effort.value(nlp.pack(250.0, start))


def test_below_the_minimum_is_refused_naming_the_minimum_found(below_minimum):
    r = below_minimum
    assert r.status is SolveStatus.ARRIVAL_TIME_INFEASIBLE and not r.success
    lo, hi = r.feasible_range_s
    assert lo == pytest.approx(CASE1_MIN_T_S, abs=0.1)
    assert f"{lo:.3f}" in r.message and "below the minimum" in r.message and "180" in r.message
    # A plan exists at 250 s (above): the longest T is at least that.
    assert hi >= 250.0


def test_feasible_range_holds_against_the_straight_flight_bound_and_is_flyable():
    problem = make_case1()
    found = feasible_range(problem, solve)
    (lo, hi), shortest, longest = found.ends_s, found.shortest, found.longest
    assert shortest.success and longest.success
    # No plan is faster than the slowest UAV flying its straight line alone at v_max.
    assert lo >= max(straight_flight_bound_s(u) for u in problem.uavs)
    assert lo < 200.0 and hi > 250.0
    # The longest plan meets every limit on an independent dense evaluation, and makes
    # progress toward its goal all along (the no-loop rule of the longest T).
    assert_plan_within_limits(problem, hi, longest.control_points)
    tau = np.linspace(0.0, 1.0, 20001)
    for uav, P in zip(problem.uavs, longest.control_points):
        d = (uav.goal.position - uav.start.position) / uav.straight_distance_m
        assert (bezier(P, tau, 1) @ d).min() >= -1e-9


def test_above_the_longest_T_is_refused_naming_the_range(below_minimum):
    hi = below_minimum.feasible_range_s[1]
    r = solve(replace(make_case1(), arrival_time_s=3.0 * math.ceil(hi)))
    assert r.status is SolveStatus.ARRIVAL_TIME_INFEASIBLE
    assert "above the longest T" in r.message
    assert r.feasible_range_s[1] == pytest.approx(hi, abs=0.5)


@pytest.mark.parametrize("bad", [0.0, -5.0, math.nan, math.inf, True, "200"])
def test_bad_arrival_time_is_refused_naming_the_field(bad):
    with pytest.raises(InvalidInputError) as err:
        replace(make_case1(), arrival_time_s=bad)
    assert err.value.field == "arrival_time_s"


def test_max_time_objective_is_validated():
    with pytest.raises(InvalidInputError) as err:
        SolverOptions(time_objective="longest")
    assert err.value.field == "time_objective"
