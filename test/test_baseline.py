"""Gauss pseudospectral baseline: transcription identities, closed-form optimum, verification.

The IPOPT solves here are small (one or two UAVs, 20 roots, well under a second each) so
the file runs in a few seconds; the paper-sized runs are benchmarks (bench/).
"""
import math
import subprocess
import sys

import numpy as np
import pytest

from bcbs_ros.baseline import collocation as col
from bcbs_ros.baseline import lg, results, seeds, verification
from bcbs_ros.core import bernstein, dynamics
from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.problem import Problem, UavSpec
from bcbs_ros.core.scenario import circle_problem
from bcbs_ros.core.vehicle import Vehicle

# Thrust far above need and a_max low: on a straight level line the along-track
# acceleration limit a_max is then the only one that binds.
ACCEL_LIMITED = Vehicle(thrust_max_n=100.0, a_max_mps2=2.0)


def straight_problem():
    """One UAV, 5 km straight and level, 25 -> 32 m/s (= v_max), a_max 2 m/s^2."""
    return Problem((UavSpec("a", BoundaryState((0.0, 0.0, 1000.0), 25.0),
                            BoundaryState((5000.0, 0.0, 1000.0), 32.0), ACCEL_LIMITED),))


def straight_minimum_time():
    """Accelerate at a_max from 25 to 32 m/s, then cruise at v_max: T*, s."""
    v0, v1, a, dist = 25.0, 32.0, 2.0, 5000.0
    return (v1 - v0) / a + (dist - (v1**2 - v0**2) / (2 * a)) / v1


# ------------------------------------------------------------------ transcription identities

@pytest.mark.parametrize("K", [3, 7, 20, 50])
def test_gauss_quadrature_is_exact_to_degree_2K_minus_1(K):
    tau, w = lg.gauss_nodes(K)
    for k in (0, 1, 2 * K - 2, 2 * K - 1):
        exact = (1.0 - (-1.0) ** (k + 1)) / (k + 1)  # integral of x^k over [-1, 1]
        assert np.dot(w, tau**k) == pytest.approx(exact, abs=1e-12)


@pytest.mark.parametrize("K", [4, 20, 50])
def test_differentiation_matrix_differentiates_degree_K_polynomials_exactly(K):
    rng = np.random.default_rng(12345)
    x = np.concatenate(([-1.0], lg.gauss_nodes(K)[0]))
    c = rng.normal(size=K + 1)  # Legendre coefficients of a random degree-K polynomial
    values = np.polynomial.legendre.legval(x, c)
    slope = np.polynomial.legendre.legval(x[1:], np.polynomial.legendre.legder(c))
    D = lg.differentiation_matrix(K)
    assert D.shape == (K, K + 1)
    np.testing.assert_allclose(D @ values, slope, atol=1e-9 * max(1.0, np.abs(slope).max()))
    np.testing.assert_allclose(D.sum(axis=1), 0.0, atol=1e-9)


def test_lagrange_matrix_reproduces_polynomials_and_is_a_partition_of_unity():
    K = 12
    x = np.concatenate(([-1.0], lg.gauss_nodes(K)[0]))
    tau = np.linspace(-1.0, 1.0, 37)
    L = lg.lagrange_matrix(K, np.concatenate((tau, x[3:4])))
    np.testing.assert_allclose(L.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(L[:-1] @ x**K, tau**K, atol=1e-12)
    np.testing.assert_allclose(L[-1], np.eye(K + 1)[3])  # exactly on a support point


# ------------------------------------------------------------------ verification (no IPOPT)

def head_on_result(K=4, offset_m=100.0, speed=30.0, T=200.0):
    """Two UAVs flying head-on on parallel lines ``offset_m`` apart, crossing at T/2.

    With an even K no LG root lies at tau = 0, so the node distances are all large while
    the true closest approach is exactly ``offset_m`` at t = T/2.
    """
    support = np.concatenate(([-1.0], lg.gauss_nodes(K)[0], [1.0]))
    half = speed * T / 2.0
    trajs = []
    for uid, sign, y in (("a", 1.0, 0.0), ("b", -1.0, offset_m)):
        X = np.zeros((K + 2, 6))
        X[:, 0] = sign * half * support
        X[:, 1] = y
        X[:, 2] = 1000.0
        X[:, 3] = speed
        X[:, 5] = 0.0 if sign > 0 else math.pi
        fs = dynamics.invert([speed, 0.0, 0.0], [0.0, 0.0, 0.0], Vehicle())  # exact trim
        U = np.tile([fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]], (K, 1))
        trajs.append(results.CollocationTrajectory(uid, T, support[:-1], X, U))
    problem = Problem((UavSpec("a", BoundaryState((-half, 0.0, 1000.0), speed),
                               BoundaryState((half, 0.0, 1000.0), speed)),
                       UavSpec("b", BoundaryState((half, offset_m, 1000.0), speed, 0.0, math.pi),
                               BoundaryState((-half, offset_m, 1000.0), speed, 0.0, math.pi))),
                      separation_m=300.0)
    result = results.CollocationResult(results.BaselineStatus.CONVERGED, "Solve_Succeeded", "", ("a", "b"), T,
                                   K, tuple(trajs), 0, 0.0, 0.0, "straight_line", T)
    return problem, result


def test_verification_finds_the_crossing_between_nodes():
    problem, result = head_on_result()
    rep = verification.verify_collocation(result, problem, samples=4001, integrate=False)
    nodes = result.trajectories[0].node_times_s
    expected_node_min = np.min(np.hypot(2 * 30.0 * np.abs(nodes - 100.0), 100.0))
    assert rep.node_min_separation_m == pytest.approx(expected_node_min, rel=1e-9)
    assert rep.node_min_separation_m > 300.0
    assert rep.dense_min_separation_m == pytest.approx(100.0, abs=1e-6)  # t = T/2 is a sample
    assert rep.t_s == pytest.approx(100.0)
    assert rep.dense_lower_bound_m <= rep.dense_min_separation_m
    assert not rep.separated and not rep.ok
    (pair, t0, t1, tmin, dmin), = rep.separation_violations
    # |d(t)| < 300 m while 60 m/s closing covers sqrt(300^2 - 100^2) on each side.
    half_width = math.sqrt(300.0**2 - 100.0**2) / 60.0
    assert pair == ("a", "b") and tmin == pytest.approx(100.0)
    assert t0 == pytest.approx(100.0 - half_width, abs=0.06)
    assert t1 == pytest.approx(100.0 + half_width, abs=0.06)


def test_verification_of_steady_flight_is_clean():
    problem, result = head_on_result()
    rep = verification.verify_collocation(result, problem, samples=2000, integration_steps=400)
    # Straight, level, constant speed with trim controls: Eq. (1) holds everywhere.
    assert rep.max_position_defect_mps < 1e-9
    assert max(rep.max_state_defect.values()) < 1e-9
    assert rep.path_ok
    assert rep.integration_end_error_m < 1e-3
    assert {c.name for c in rep.constraints} == {c.name for c in rep.kinematic_constraints}


def test_verification_refuses_a_coarse_grid():
    problem, result = head_on_result()
    with pytest.raises(InvalidInputError) as err:
        verification.verify_collocation(result, problem, samples=500)
    assert err.value.field == "samples"


# ------------------------------------------------------------------ input validation

@pytest.mark.parametrize("kwargs, field", [
    ({"nodes": 2}, "nodes"), ({"nodes": 20.0}, "nodes"),
    ({"separation_points": -1}, "separation_points"),
    ({"separation_tau": [0.5, 1.0]}, "separation_tau"),
    ({"seed": "paper"}, "seed"),
    ({"warm_start": "yes"}, "warm_start"),
])
def test_bad_inputs_are_refused_by_name(kwargs, field):
    pytest.importorskip("casadi")
    with pytest.raises(InvalidInputError) as err:
        col.solve_collocation(straight_problem(), **kwargs)
    assert err.value.field == field


def test_a_windy_problem_is_refused_because_the_baseline_models_still_air():
    pytest.importorskip("casadi")
    windy = straight_problem().with_changes(wind_mps=(5.0, 0.0, 0.0))
    with pytest.raises(InvalidInputError) as err:
        col.solve_collocation(windy)
    assert err.value.field == "problem.wind_mps" and "still air" in str(err.value)


def test_importing_the_baseline_does_not_need_casadi():
    code = ("import sys; sys.modules['casadi'] = None\n"
            "import bcbs_ros.baseline as b\n"
            "from bcbs_ros.core.problem import Problem, UavSpec\n"
            "from bcbs_ros.core.boundary import BoundaryState\n"
            "p = Problem((UavSpec('a', BoundaryState((0, 0, 0), 25.0), BoundaryState((1e3, 0, 0), 25.0)),))\n"
            "try:\n    b.solve_collocation(p)\nexcept ImportError as e:\n    print('needs casadi:', 'bench' in str(e))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "needs casadi: True"


# ------------------------------------------------------------------ solves (IPOPT)

@pytest.fixture(scope="module")
def straight_solution():
    pytest.importorskip("casadi")
    return col.solve_collocation(straight_problem(), nodes=20)


def test_straight_and_level_reaches_the_closed_form_minimum_time(straight_solution):
    r = straight_solution
    assert r.status is results.BaselineStatus.CONVERGED
    # The discretised optimum may sit a little either side of T* (it only sees the
    # roots); 20 roots put it within 0.1 %.
    assert r.T_s == pytest.approx(straight_minimum_time(), rel=1e-3)
    tr = r.trajectories[0]
    # Cruise at v_max for most of the flight, close to the straight level line (the
    # optimum is flat to small vertical wiggles between roots, so not exactly on it).
    assert np.median(tr.states[1:-1, 3]) == pytest.approx(32.0, abs=1e-3)
    assert np.max(np.abs(tr.states[:, 1])) < 1.0 and np.max(np.abs(tr.states[:, 2] - 1000.0)) < 10.0


def test_dynamics_hold_at_the_roots_and_the_ends_match(straight_solution):
    r = straight_solution
    tr = r.trajectories[0]
    u = straight_problem().uavs[0]
    K = r.nodes
    f = dynamics.point_mass_rhs(tr.states[1:-1].T, *tr.controls.T, u.vehicle).T
    dxdt = lg.differentiation_matrix(K) @ tr.states[:-1] * (2.0 / r.T_s)
    np.testing.assert_allclose(dxdt, f, atol=1e-6)
    # The state polynomial's end (an extrapolation past the last root) is the goal.
    np.testing.assert_allclose(tr.state([r.T_s])[0][:3], u.goal.position, atol=1e-5)
    np.testing.assert_allclose(tr.state([0.0])[0], tr.states[0], atol=1e-9)
    accel = np.max(verification._rhs_and_accel(tr.states[1:-1], tr.controls, u.vehicle)[1])
    assert accel <= u.vehicle.a_max_mps2 + 1e-6


def head_on_problem():
    """Two UAVs head-on at the same altitude, 3 km apart."""
    return circle_problem(2, radius_m=1500.0, start_alt_m=1000.0, goal_alt_m=1000.0)


@pytest.fixture(scope="module")
def head_on_solution():
    pytest.importorskip("casadi")
    return col.solve_collocation(head_on_problem(), nodes=20)


def test_two_uavs_share_T_and_are_separated_at_the_roots(head_on_solution):
    problem, r = head_on_problem(), head_on_solution
    assert r.status.solved
    for u, tr in zip(problem.uavs, r.trajectories):
        assert tr.T_s == r.T_s
        end = tr.state([r.T_s])[0]
        np.testing.assert_allclose(end[:3], u.goal.position, atol=1e-4)  # both arrive at T
    rep = r.report
    assert rep.node_min_separation_m >= problem.separation_m - 1e-3
    assert rep.dense_min_separation_m <= rep.node_min_separation_m + 1e-9
    # Head-on at the same altitude: they must get 300 m apart, so T exceeds the
    # straight-line time at v_max.
    assert r.T_s > 3000.0 / 32.0


def test_bcbs_seed_inverts_the_curve_and_converges_to_the_same_optimum(straight_solution):
    problem = straight_problem()
    T = 170.0
    # A degree-6 Bezier through the boundary conditions (the same fit the solver starts from).
    from bcbs_ros.core.guess import fit_free_points
    u = problem.uavs[0]
    tau = np.linspace(0.0, 1.0, 50)
    axes = fit_free_points(u.start, u.goal, (6, 6, 6), T, tau,
                           u.start.position + np.outer(tau, u.goal.position - u.start.position))
    P = np.column_stack(axes)
    guess = seeds.bcbs_guess(problem, [P], T, nodes=20)
    X, U = guess.states[0], guess.controls[0]
    tau01 = 0.5 * (np.concatenate(([-1.0], lg.gauss_nodes(20)[0], [1.0])) + 1.0)
    np.testing.assert_allclose(X[:, :3], bernstein.evaluate(P, tau01), atol=1e-9)
    f = dynamics.point_mass_rhs(X[1:-1].T, *U.T, u.vehicle).T
    np.testing.assert_allclose(f[:, :3], bernstein.evaluate(P, tau01[1:-1], 1) / T, atol=1e-8)
    r = col.solve_collocation(problem, nodes=20, seed=([P], T), verify=False)
    assert r.seed == "bcbs"
    assert r.T_s == pytest.approx(straight_solution.T_s, rel=1e-6)


def test_a_bcbs_seed_warm_starts_ipopt_and_a_straight_line_does_not():
    """Regression: the BCBS-seeded GPM of the reproduction report ran with IPOPT's default
    barrier start (mu_init = 0.1), which first pushes a nearly optimal seed back into the
    interior: case 1 with 50 roots took 119 iterations instead of 23, so the report's time
    ratios were measured against a baseline 7.6x slower than it needs to be."""
    pytest.importorskip("casadi")
    from bcbs_ros.core.scenario import load_scenario
    from bcbs_ros.core.solver import solve
    problem = load_scenario("case1")
    plan = solve(problem)
    warm = col.solve_collocation(problem, nodes=20, seed=plan, verify=False)
    defaults = col.solve_collocation(problem, nodes=20, seed=plan, verify=False, warm_start=False)
    assert warm.status.solved and defaults.status.solved
    assert warm.stats.warm_start and not defaults.stats.warm_start
    assert warm.T_s == pytest.approx(defaults.T_s, rel=1e-6)
    assert warm.iterations < 0.75 * defaults.iterations  # measured 18 against 35
    # The straight line is no near-optimal point: IPOPT's defaults, unless asked.
    line = col.solve_collocation(problem, nodes=20, seed="straight_line", verify=False)
    line_defaults = col.solve_collocation(problem, nodes=20, seed="straight_line", verify=False,
                                          warm_start=False)
    assert not line.stats.warm_start
    assert line.iterations == line_defaults.iterations
    # Control points and a collocation result are plan seeds too.
    P = [np.asarray(c) for c in plan.control_points]
    assert col.solve_collocation(problem, nodes=20, seed=(P, plan.T_s), verify=False,
                                 max_iter=1).stats.warm_start
    assert col.solve_collocation(problem, nodes=20, seed=warm, verify=False, max_iter=1).stats.warm_start


def test_refinement_separates_between_roots_at_a_small_cost_in_T(head_on_solution):
    problem = head_on_problem()
    coarse = head_on_solution
    # 20 roots leave the head-on pass well inside E_d between two of them.
    assert coarse.report.dense_min_separation_m < problem.separation_m - 50.0
    assert coarse.report.separation_violations
    # warm_start=False is the first round's (from the straight line it is that anyway);
    # the rounds after it restart from a solution and are warm-started regardless.
    r = col.solve_collocation_refined(problem, nodes=20, warm_start=False)
    assert r.status.solved and r.report.separated
    assert r.report.dense_min_separation_m >= problem.separation_m - results.SEPARATION_TOL_M
    assert r.separation_points > 0 and r.stats.rounds >= 2
    assert r.stats.warm_start  # the last round restarted from the previous solution
    # More separation rows cannot make the optimum faster.
    assert r.T_s >= coarse.T_s - 1e-6
    assert r.T_s < 1.05 * coarse.T_s


def test_refinement_refuses_bad_arguments():
    with pytest.raises(InvalidInputError) as err:
        col.solve_collocation_refined(head_on_problem(), rounds=0)
    assert err.value.field == "rounds"
    with pytest.raises(InvalidInputError) as err:
        col.solve_collocation_refined(head_on_problem(), max_iters=5)
    assert err.value.field == "limits"
