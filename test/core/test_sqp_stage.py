"""The sparse SQP stage (``optimizer="sqp"``) and its interior-point QP: the QP against
closed forms and SciPy's SLSQP, the sparse Jacobian against the dense one, and the stage
against the SLSQP stage (T within 0.1 %, the plan certified)."""
from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from bcbs_ros.core import bernstein
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.nlp import CooperativeNlp, Selection
from bcbs_ros.core.objective import ControlEffort
from bcbs_ros.core.options import SolverOptions
from bcbs_ros.core.qp import QpStatus, solve_qp
from bcbs_ros.core.scenario import circle_problem, load_scenario
from bcbs_ros.core.solver import solve
from bcbs_ros.core.sparse_jacobian import sparse_jacobian
from bcbs_ros.core.sqp_stage import MERIT_DESCENT, _penalties, _qp_step

from reference import min_pair_distance


def _spd(rng, n):
    G = rng.standard_normal((n, n))
    return G @ G.T + n * np.eye(n)


def test_qp_with_equalities_matches_the_kkt_solution_and_ignores_slack_rows():
    # min 1/2 d'Hd + g'd s.t. E d = e: d and y solve [[H, -E'], [E, 0]] [d; y] = [-g; e].
    # Inequality rows with room at that point must change nothing.
    rng = np.random.default_rng(7)
    n, p = 8, 3
    H, g = _spd(rng, n), rng.standard_normal(n)
    E, e = rng.standard_normal((p, n)), rng.standard_normal(p)
    K = np.block([[H, -E.T], [E, np.zeros((p, p))]])
    d_ref, y_ref = np.split(np.linalg.solve(K, np.concatenate((-g, e))), [n])
    A = sp.csr_matrix(rng.standard_normal((5, n)))
    b = 10.0 + np.abs(A @ d_ref) - A @ d_ref  # A d_ref + b >= 10: inactive
    res = solve_qp(H, g, A, b, E, e)
    assert res.status is QpStatus.SOLVED
    np.testing.assert_allclose(res.d, d_ref, atol=1e-7)
    np.testing.assert_allclose(res.y, y_ref, atol=1e-7)
    assert np.all(res.z < 1e-7)


def test_box_qp_is_the_clipped_unconstrained_minimum():
    # Diagonal H: the minimiser over a box is -g/h clipped to the box, coordinate by coordinate;
    # the multiplier of a clipped bound is |h d + g| there.
    rng = np.random.default_rng(11)
    n = 12
    h, g = rng.uniform(0.5, 3.0, n), rng.standard_normal(n) * 3.0
    lo, hi = -np.ones(n) * 0.5, np.ones(n) * 0.8
    A = sp.vstack((sp.eye(n), -sp.eye(n)), format="csr")  # d - lo >= 0, hi - d >= 0
    res = solve_qp(np.diag(h), g, A, np.concatenate((-lo, hi)))
    assert res.solved
    d_ref = np.clip(-g / h, lo, hi)
    np.testing.assert_allclose(res.d, d_ref, atol=1e-7)
    grad = h * d_ref + g
    np.testing.assert_allclose(res.z[:n] - res.z[n:], grad, atol=1e-7)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_qp_agrees_with_scipy_slsqp(seed):
    # A random strictly convex QP with 40 rows over 10 variables, feasible at a known point.
    rng = np.random.default_rng(seed)
    n, m = 10, 40
    H, g = _spd(rng, n), rng.standard_normal(n) * 5.0
    A = rng.standard_normal((m, n))
    b = rng.uniform(0.1, 1.0, m) - A @ rng.standard_normal(n) * 0.1
    ref = minimize(lambda d: 0.5 * d @ H @ d + g @ d, np.zeros(n), jac=lambda d: H @ d + g, method="SLSQP",
                   constraints=[{"type": "ineq", "fun": lambda d: A @ d + b, "jac": lambda d: A}],
                   options={"ftol": 1e-10, "maxiter": 500})
    assert ref.success
    res = solve_qp(H, g, sp.csr_matrix(A), b)
    assert res.solved
    np.testing.assert_allclose(res.d, ref.x, atol=1e-5)
    assert res.objective(H, g) <= ref.fun + 1e-8
    assert np.min(A @ res.d + b) >= -1e-9


def test_qp_reports_an_infeasible_problem_instead_of_solving_it():
    # d >= 1 and d <= -1 together: no point; the method must not claim a solution.
    A = sp.csr_matrix(np.array([[1.0], [-1.0]]))
    res = solve_qp(np.eye(1), np.zeros(1), A, np.array([-1.0, -1.0]), max_iterations=40)
    assert not res.solved
    assert res.primal_residual > 0.1


@pytest.mark.parametrize("n_uavs", [3, 7])
def test_sparse_jacobian_equals_the_dense_one(n_uavs):
    problem = circle_problem(n_uavs, radius_m=3000.0)
    T0, cps0 = initial_guess(problem, method="offset")
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(problem.nodes), np.linspace(0.0, 1.0, 60), T_ref=T0)
    x = nlp.pack(T0, cps0)
    rng = np.random.default_rng(n_uavs)
    flat = np.sort(rng.choice(nlp.n_rows, size=nlp.n_rows // 4, replace=False))
    sel = Selection.from_flat(nlp, flat[~nlp.constant_rows[flat]])
    J = sparse_jacobian(nlp, x, sel)
    assert sp.issparse(J) and J.shape == (sel.size, nlp.n_vars)
    np.testing.assert_array_equal(J.toarray(), nlp.jacobian(x, sel))
    # Each path row touches T and one UAV's 3 (n - 3) points; each separation row two UAVs'.
    n = problem.uavs[0].degree[0]
    widths = np.diff(J.indptr)
    assert np.all(widths[: sel.n_path] == 1 + 3 * (n - 3))
    assert np.all(widths[sel.n_path :] == 1 + 6 * (n - 3))


def _certified(result):
    return result.success and result.report.ok and result.report.separation.certified


@pytest.mark.parametrize("problem", [load_scenario("case1"), circle_problem(10, radius_m=3000.0)],
                         ids=["case1", "circle10"])
def test_sqp_gives_slsqps_T_within_a_tenth_of_a_percent_and_a_certified_plan(problem):
    reference = solve(problem)
    result = solve(problem, options=SolverOptions(optimizer="sqp"))
    assert _certified(reference) and _certified(result), result.message
    assert abs(result.T_s - reference.T_s) <= 1e-3 * reference.T_s
    assert result.stats.optimizer == "sqp"
    assert "converged and verified" in result.message


def test_sqp_certifies_the_24_uav_circle_by_default():
    # 24 >= large_fleet_uavs: the default options solve it by SQP.
    result = solve(circle_problem(24, radius_m=3000.0), budget_s=600.0)
    assert _certified(result), result.message
    assert result.stats.optimizer == "sqp"
    assert min_pair_distance(result.control_points, np.linspace(0.0, 1.0, 4001)) >= 300.0 - 1e-6


@pytest.mark.parametrize("large_fleet_optimizer, expected", [("sqp", "sqp"), ("slsqp", "slsqp")])
def test_large_fleet_optimizer_chooses_the_stage_from_large_fleet_uavs_on(large_fleet_optimizer, expected):
    problem = circle_problem(3, radius_m=3000.0)
    small = solve(problem, options=SolverOptions(large_fleet_optimizer=large_fleet_optimizer))
    large = solve(problem, options=SolverOptions(large_fleet_uavs=3, large_fleet_optimizer=large_fleet_optimizer))
    assert small.success and large.success
    assert small.stats.optimizer == "slsqp"
    assert large.stats.optimizer == expected


@pytest.mark.parametrize("value", ["interior", "SQP", None])
def test_large_fleet_optimizer_refuses_other_values(value):
    with pytest.raises(InvalidInputError, match="large_fleet_optimizer"):
        SolverOptions(large_fleet_optimizer=value)


def test_sqp_keeps_to_the_budget():
    result = solve(circle_problem(24, radius_m=3000.0), options=SolverOptions(optimizer="sqp"), budget_s=0.05)
    assert result.status.value == "budget_exceeded"
    assert not result.success


def test_sqp_flies_a_time_on_target_with_slsqps_control_effort():
    # T fixed (x[0] is no variable of the SQP) and the control effort minimised: the same
    # effort as SLSQP's within 1 %, T exactly the target, certified.
    problem = replace(load_scenario("case1"), arrival_time_s=210.0)
    reference = solve(problem)
    result = solve(problem, options=SolverOptions(optimizer="sqp"))
    assert _certified(reference) and _certified(result), result.message
    assert result.T_s == pytest.approx(210.0, abs=1e-9)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(problem.nodes), np.linspace(0.0, 1.0, 50), T_ref=210.0)
    effort = ControlEffort(nlp)
    e_sqp = effort.value(nlp.pack(210.0, list(result.control_points)))
    e_ref = effort.value(nlp.pack(210.0, list(reference.control_points)))
    assert e_sqp == pytest.approx(e_ref, rel=1e-2)


def test_an_inconsistent_linearisation_takes_the_elastic_step():
    # d1 >= 1 and d1 <= -1 at once: no QP point. The elastic QP relaxes both rows by t |c_i|:
    # only t = 1 makes them consistent (d1 = 0), and d2 is then the unconstrained minimiser.
    B = np.diag([2.0, 4.0])
    g = np.array([1.0, -2.0])
    A = sp.csr_matrix(np.array([[1.0, 0.0], [-1.0, 0.0]]))
    qp, t = _qp_step(B, g, A, np.array([-1.0, -1.0]))
    assert t == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(qp.d, [0.0, 0.5], atol=1e-6)
    # A consistent QP is solved as it is: no relaxation.
    qp, t = _qp_step(B, g, A, np.array([1.0, 1.0]))
    assert t == 0.0 and qp.solved
    np.testing.assert_allclose(qp.d, [-0.5, 0.5], atol=1e-7)


def test_sqp_solves_around_a_no_fly_zone_like_slsqp():
    # Zone rows reach the sparse Jacobian through the dense assembly: the same values, and
    # the same certified T within 0.1 %.
    problem = load_scenario("case1_nofly")
    T0, cps0 = initial_guess(problem, method="offset")
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(problem.nodes), np.linspace(0.0, 1.0, 60), T_ref=T0)
    x = nlp.pack(T0, cps0)
    sel = Selection.from_flat(nlp, np.flatnonzero(~nlp.constant_rows))
    assert sel.n_zone > 0
    np.testing.assert_array_equal(sparse_jacobian(nlp, x, sel).toarray(), nlp.jacobian(x, sel))
    reference = solve(problem)
    result = solve(problem, options=SolverOptions(optimizer="sqp"))
    assert _certified(reference) and _certified(result), result.message
    assert all(z.certified for z in result.report.zones)
    assert abs(result.T_s - reference.T_s) <= 1e-3 * reference.T_s


def test_penalties_make_a_step_that_removes_a_violation_a_descent_direction_of_the_merit():
    # The QP's multipliers price the two violated rows far below the T the step spends
    # to remove them (the case of thousands of rows, where complementarity holds only on
    # average): with SLSQP's rule alone the merit's slope g'd - rho'v is positive.
    z = np.array([1e-3, 1e-3, 0.5])
    violation = np.array([1e-4, 1e-4, 0.0])
    gd, dBd = 4e-5, 1e-6
    rho = _penalties(np.zeros(3), z, violation, gd, dBd, relaxed=0.0)
    assert gd - float(z @ violation) > 0.0
    # Raised to the bound: (1 - sigma) rho'v = g'd + d'Bd / 2, so the slope is this closed form.
    slope = gd - float(rho @ violation)
    assert slope == pytest.approx(gd - (gd + 0.5 * dBd) / (1.0 - MERIT_DESCENT), rel=1e-12)
    assert slope < 0.0
    assert rho[2] == z[2]  # a satisfied row keeps SLSQP's penalty


def test_penalties_are_slsqps_when_the_multipliers_already_price_the_violation():
    rho0, z = np.array([2.0, 0.0]), np.array([1.0, 3.0])
    violation = np.array([0.1, 0.2])
    expected = np.maximum(z, 0.5 * (rho0 + z))
    assert np.array_equal(_penalties(rho0, z, violation, gd=0.01, dBd=0.01, relaxed=0.0), expected)
    # An elastic step removes only part of the violation: it keeps SLSQP's rule.
    for relaxed in (0.5, 1.0):
        assert np.array_equal(_penalties(rho0, z, violation, gd=10.0, dBd=1.0, relaxed=relaxed), expected)


def test_penalties_give_the_merit_model_a_fall_of_sigma_times_the_penalised_violation():
    # Nocedal and Wright (18.35) on seeded random steps: after the rule, the merit model's
    # change g'd + d'Bd/2 - rho'v is at most -sigma rho'v whenever a row is violated.
    rng = np.random.default_rng(35)
    for _ in range(200):
        m = int(rng.integers(1, 20))
        z = rng.uniform(0.0, 1e-2, m) * (rng.random(m) < 0.7)
        violation = rng.uniform(0.0, 1e-3, m) * (rng.random(m) < 0.5)
        violation[0] = max(violation[0], 1e-6)
        gd, dBd = float(rng.normal()) * 1e-3, float(rng.uniform(0.0, 1e-3))
        rho = _penalties(rng.uniform(0.0, 1e-2, m), z, violation, gd, dBd, relaxed=0.0)
        change = gd + 0.5 * dBd - float(rho @ violation)
        assert change <= -MERIT_DESCENT * float(rho @ violation) + 1e-15
        assert np.all(rho >= z)
