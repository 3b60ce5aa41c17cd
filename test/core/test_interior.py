"""The interior-point optimizer (quality mode): its derivatives, its pieces, case 1 at n = 16."""
import math

import numpy as np
import pytest

from bcbs_ros.core import BoundaryState, Problem, SolveStatus, UavSpec, bernstein
from bcbs_ros.core.dynamics import FIRST_AERO_ROW, N_ROWS, VehicleArrays, path_rows, path_rows_hessian
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.grids import closest_approach_tau, merge_tau
from bcbs_ros.core.interior import barrier_weights, carry_multipliers, interior_point
from bcbs_ros.core.nlp import CooperativeNlp, Selection
from bcbs_ros.core.solver import SolverOptions, solve
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.core.verify import verify

from core_cases import straight_flight_bound_s
from reference import assert_plan_within_limits

RNG_SEED = 12345
#: Case 1's collocation optimum (GPM, 50 LG roots, roots-only separation) as
#: docs/reproduction.md (Table 3, bench/reproduce_paper.py) quotes it; the quality test
#: solves the baseline itself and checks this figure too.
CASE1_GPM_T = 190.918
QUALITY = SolverOptions(optimizer="interior")


@pytest.fixture(scope="module")
def case1_degree16_quality(case1_problem):
    """Case 1 at degree 16 in quality mode (the interior-point optimizer)."""
    return solve(case1_problem.with_changes(degree=16, nodes=100), options=QUALITY)


@pytest.fixture(scope="module")
def case1_collocation_T(case1_problem):
    """Case 1's optimum T, s, by the Gauss pseudospectral baseline (CasADi + IPOPT, 50 LG
    roots, separation at the roots): another transcription of the same problem, the
    reference quality mode is judged by. Some seconds of IPOPT."""
    pytest.importorskip("casadi")  # the optional "bench" extra (absent in scripts/test-noble's stack)
    from bcbs_ros.baseline.collocation import BaselineStatus, solve_collocation
    ref = solve_collocation(case1_problem, verify=False)
    assert ref.status is BaselineStatus.CONVERGED, ref.message
    return ref.T_s


def _lagrangian_gradient(nlp, sel, z, x):
    return -(nlp.jacobian(x, sel).T @ z[sel.flat(nlp)])


def _finite_difference_hessian(nlp, sel, z, x, h=1e-6):
    H = np.empty((nlp.n_vars, nlp.n_vars))
    for v in range(nlp.n_vars):
        e = np.zeros(nlp.n_vars)
        e[v] = h
        H[:, v] = (_lagrangian_gradient(nlp, sel, z, x + e) - _lagrangian_gradient(nlp, sel, z, x - e)) / (2 * h)
    return H


@pytest.mark.parametrize("degrees", [16, (8, 7, 5)], ids=["one degree", "mixed degrees"])
def test_lagrangian_hessian_matches_finite_differences_of_the_exact_jacobian(case1_problem, case1_result, degrees):
    problem = case1_problem.with_changes(degree=degrees, nodes=24)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(24), np.linspace(0, 1, 40), T_ref=case1_result.T_s)
    rng = np.random.default_rng(RNG_SEED)
    # Near a real plan (the degree-6 optimum, least-squares fitted where degrees are lower),
    # so that speeds and the aerodynamic inversion are in their flight range.
    tau = np.linspace(0, 1, 200)
    cps = []
    for P, u in zip(case1_result.control_points, problem.uavs):
        pts = bernstein.evaluate(P, tau)
        cps.append([np.linalg.lstsq(bernstein.basis(n, tau), pts[:, a], rcond=None)[0]
                    for a, n in enumerate(u.degree)])
    x = nlp.pack(case1_result.T_s, cps) + 1e-4 * rng.standard_normal(nlp.n_vars)
    keep = np.flatnonzero(~nlp.constant_rows)
    sel = Selection.from_flat(nlp, keep)
    z = np.zeros(nlp.n_rows)
    z[keep] = rng.random(keep.size)  # every row weighted: every node differenced
    W = nlp.lagrangian_hessian(x, z)
    fd = _finite_difference_hessian(nlp, sel, z, x)
    np.testing.assert_allclose(W, W.T, atol=1e-9 * np.abs(W).max())
    assert np.abs(W - fd).max() <= 1e-6 * np.abs(fd).max()


def test_path_rows_hessian_speed_and_acceleration_rows_in_closed_form():
    # Only speed_max and accel_max weighted: H = diag(-2/vmax^2 I, -2/amax^2 I).
    vh = Vehicle()
    va = VehicleArrays.stack([vh], [4])
    rng = np.random.default_rng(RNG_SEED)
    u = np.array([[25.0, 3.0, 1.0]]) + rng.normal(size=(4, 3))
    w = rng.normal(size=(4, 3))
    z = np.zeros((4, N_ROWS))
    z[:, 1] = 2.0
    z[:, 2] = 3.0
    H, gu, gw = path_rows_hessian(u, w, va, z)
    expected = np.zeros((6, 6))
    expected[:3, :3] = -2.0 * 2.0 / vh.v_max_mps**2 * np.eye(3)
    expected[3:, 3:] = -3.0 * 2.0 / vh.a_max_mps2**2 * np.eye(3)
    for k in range(4):
        np.testing.assert_allclose(H[k], expected, atol=1e-15)
    np.testing.assert_allclose(gu, -2.0 * 2.0 * u / vh.v_max_mps**2)
    np.testing.assert_allclose(gw, -3.0 * 2.0 * w / vh.a_max_mps2**2)


def test_path_rows_hessian_speed_min_and_flight_path_rows_match_central_differences():
    vh = Vehicle()
    va = VehicleArrays.stack([vh], [4])
    rng = np.random.default_rng(RNG_SEED)
    u = np.array([[24.0, -5.0, 3.0]]) + rng.normal(size=(4, 3))
    w = rng.normal(size=(4, 3))
    z = np.zeros((4, N_ROWS))
    z[:, [0, 3, 4]] = rng.random((4, 3))
    H, _, _ = path_rows_hessian(u, w, va, z)
    np.testing.assert_array_equal(H[:, 3:, :], 0.0)  # these rows do not depend on w
    h = 1e-5
    for d in range(3):
        up, um = u.copy(), u.copy()
        up[:, d] += h
        um[:, d] -= h
        col = (np.einsum("kj,kja->ka", z, path_rows(up, w, va)[1])
               - np.einsum("kj,kja->ka", z, path_rows(um, w, va)[1])) / (2 * h)
        np.testing.assert_allclose(H[:, :3, d], col, atol=1e-9)


def test_path_rows_hessian_skips_only_nodes_with_negligible_aerodynamic_multipliers(case1_problem, case1_result):
    # Aerodynamic multipliers of 1 at every other node and 1e-9 of that elsewhere: the
    # skipped nodes' curvature terms are that much smaller, so the Hessian still matches.
    problem = case1_problem.with_changes(degree=8, nodes=20)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(20), np.linspace(0, 1, 30), T_ref=case1_result.T_s)
    x = nlp.pack(case1_result.T_s, [bernstein.elevate(P, 8) for P in case1_result.control_points])
    keep = np.flatnonzero(~nlp.constant_rows)
    sel = Selection.from_flat(nlp, keep)
    z = np.zeros(nlp.n_rows)
    zp = z[: nlp.n_path_rows].reshape(nlp.N, nlp.k, N_ROWS)
    zp[:, :, :FIRST_AERO_ROW] = 0.5
    zp[:, ::2, FIRST_AERO_ROW:] = 1.0
    zp[:, 1::2, FIRST_AERO_ROW:] = 1e-9
    z[nlp.constant_rows] = 0.0
    W = nlp.lagrangian_hessian(x, z)
    fd = _finite_difference_hessian(nlp, sel, z, x)
    assert np.abs(W - fd).max() <= 1e-6 * np.abs(fd).max()


def test_path_rows_hessian_aerodynamic_rows_match_central_differences():
    vh = Vehicle()
    va = VehicleArrays.stack([vh], [5])
    rng = np.random.default_rng(RNG_SEED)
    u = np.array([[26.0, 4.0, 1.5]]) + rng.normal(size=(5, 3))
    w = rng.normal(size=(5, 3)) * 2.0
    z = np.zeros((5, N_ROWS))
    z[:, FIRST_AERO_ROW:] = rng.random((5, N_ROWS - FIRST_AERO_ROW))
    H, _, _ = path_rows_hessian(u, w, va, z)
    h = 1e-5
    for d in range(6):
        yp, ym = np.concatenate((u, w), 1), np.concatenate((u, w), 1)
        yp[:, d] += h
        ym[:, d] -= h
        gp = [np.einsum("kj,kja->ka", z, G) for G in path_rows(yp[:, :3], yp[:, 3:], va)[1:]]
        gm = [np.einsum("kj,kja->ka", z, G) for G in path_rows(ym[:, :3], ym[:, 3:], va)[1:]]
        col = (np.concatenate(gp, 1) - np.concatenate(gm, 1)) / (2 * h)
        np.testing.assert_allclose(H[:, :, d], col, atol=2e-5 * max(1.0, np.abs(col).max()))


def test_closest_approach_tau_packs_rows_around_the_crossing(case1_result):
    tau = closest_approach_tau(case1_result.control_points, 300.0, grid_spacing=1 / 199,
                               half_width=0.01, spacing=1e-3)
    # Case 1's three UAVs pass the centre together, near tau = 0.5: the three pairs'
    # windows overlap and give each multiple of the spacing once.
    assert 0.485 < tau.min() < 0.5 < tau.max() < 0.515
    np.testing.assert_allclose(np.diff(tau), 1e-3, rtol=1e-9)
    np.testing.assert_allclose(tau / 1e-3, np.round(tau / 1e-3), atol=1e-9)
    # Far apart: nothing to pack.
    far = [P + np.array([10_000.0 * k, 0.0, 0.0]) for k, P in enumerate(case1_result.control_points)]
    assert closest_approach_tau(far, 300.0, grid_spacing=1 / 199).size == 0


def test_regression_parallel_flight_packs_no_separation_rows():
    # Two UAVs side by side 450 m apart: every sample was a "minimum" and 58 000 packed
    # rows made a warm-started degree-12 solve 20x slower. Their distance does not dip
    # between grid points, so nothing is packed.
    s = np.linspace(0, 1, 13)[:, None]
    a = np.array([0.0, 0.0, 3000.0]) + s * np.array([6000.0, 0.0, 0.0])
    assert closest_approach_tau([a, a + [0.0, 450.0, 0.0]], 300.0, grid_spacing=1 / 199).size == 0
    # The same pair crossing does pack.
    b = np.array([3000.0, -3000.0, 3000.0]) + s * np.array([0.0, 6000.0, 0.0])
    assert closest_approach_tau([a, b], 300.0, grid_spacing=1 / 199).size > 0


def test_barrier_weights_give_packed_separation_rows_their_spacing(case1_problem):
    sep = merge_tau(np.linspace(0, 1, 11), np.arange(0.40, 0.60, 0.01))
    # 0.4 and 0.5 of the packed grid repeat uniform points up to round-off: dropped.
    assert sep.size == 11 + 20 - 2
    nlp = CooperativeNlp(case1_problem, bernstein.lgl_nodes(10), sep, T_ref=200.0)
    w = barrier_weights(nlp, 11)
    assert np.all(w[: nlp.n_path_rows] == 1.0)
    ws = w[nlp.n_path_rows :].reshape(len(nlp.pairs), nlp.ks)
    assert np.all(ws[:, sep <= 0.3] == pytest.approx(1.0))
    inside = (sep > 0.405) & (sep < 0.585)
    np.testing.assert_allclose(ws[:, inside], 0.1, rtol=1e-6)  # gaps of 0.01 over the uniform 0.1


def test_carry_multipliers_keeps_each_rows_value_on_a_refined_grid(case1_problem):
    old = CooperativeNlp(case1_problem, np.array([0.0, 0.5, 1.0]), np.array([0.0, 1.0]), T_ref=200.0)
    new = CooperativeNlp(case1_problem, np.array([0.0, 0.25, 0.5, 1.0]), np.array([0.0, 0.3, 1.0]), T_ref=200.0)
    z_old = np.arange(old.n_rows, dtype=float) + 1.0
    z = carry_multipliers(old, new, z_old)
    zp_old = z_old[: old.n_path_rows].reshape(old.N, old.k, N_ROWS)
    zp = z[: new.n_path_rows].reshape(new.N, new.k, N_ROWS)
    np.testing.assert_array_equal(zp[:, [0, 2, 3]], zp_old)
    assert np.all(zp[:, 1] == 0.0)
    zs = z[new.n_path_rows :].reshape(len(new.pairs), new.ks)
    np.testing.assert_array_equal(zs[:, [0, 2]], z_old[old.n_path_rows :].reshape(len(old.pairs), old.ks))
    assert np.all(zs[:, 1] == 0.0)


def test_interior_point_repairs_rows_its_start_violates(case1_problem, case1_result):
    # A start 2 % too fast violates the speed limit along the cruise; those rows start on
    # slacks and the solve must end with every node row met.
    problem = case1_problem.with_changes(degree=8, nodes=30)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(30), np.linspace(0, 1, 100), T_ref=case1_result.T_s)
    x0 = nlp.pack(case1_result.T_s * 0.98, [bernstein.elevate(P, 8) for P in case1_result.control_points])
    keep = ~nlp.constant_rows
    assert nlp.all_rows(x0)[keep].min() < -1e-3
    margins = np.full(nlp.n_rows, 1e-4)
    x, z, res = interior_point(nlp, x0, margins=margins, mu0=3e-5, mu_stop=1e-6, max_iterations=100)
    assert res.success, res.message
    assert nlp.all_rows(x)[keep].min() >= 1e-4 - 1e-9
    assert np.all(z[keep] > 0) and np.all(z[~keep] == 0)
    assert nlp.T_of(x) < case1_result.T_s  # degree 8 beats degree 6


def test_quality_mode_case1_degree16_within_half_percent_of_the_collocation_optimum(
        case1_problem, case1_degree16_quality, case1_collocation_T):
    # The quality-mode target of docs/reproduction.md: a verified plan within 0.5 % of the
    # baseline's optimum. SLSQP reaches it only after about 200 iterations at degree 16;
    # this guards the interior-point route (about 20 iterations, no refinement round).
    r = case1_degree16_quality
    assert r.status is SolveStatus.CONVERGED and r.safe, r.message
    # The interior optimizer gave the plan itself, not the SLSQP fallback (which also gets
    # within 0.5 %, so T alone would not tell them apart).
    assert r.stats.optimizer == "interior" and not r.stats.interior_fallback
    assert "optimality not confirmed" not in r.message
    assert case1_collocation_T == pytest.approx(CASE1_GPM_T, abs=1e-3)
    assert max(straight_flight_bound_s(u) for u in case1_problem.uavs) < r.T_s <= 1.005 * case1_collocation_T
    assert_plan_within_limits(case1_problem, r.T_s, r.control_points)
    # Only the chain's first degree (6) is solved before: the degree-10 stage saves nothing.
    assert len(r.stats.warm_start_iterations) == 1
    assert r.stats.interior_iterations[0] <= 40
    assert r.report.separation.certified and r.report.separation.min_lower_bound_m >= 300.0
    assert verify(case1_problem.with_changes(degree=16), r.T_s, r.control_points).ok


def test_regression_pin_case1_degree16_quality_T(case1_degree16_quality):
    """Regression pin: 191.824 s is the value this implementation gave (the interior
    optimizer's own plan, not the SLSQP fallback's), not a reference. The
    independent judgement is the collocation test above."""
    assert case1_degree16_quality.T_s == pytest.approx(191.824, abs=0.011)


def test_interior_optimizer_solves_one_uav_and_mixed_axis_degrees():
    uav = UavSpec("solo", BoundaryState((0, 0, 3000), 25.0, 0.0, 0.0),
                  BoundaryState((4000, 1000, 3200), 25.0, 0.0, 0.0), degree=(9, 8, 6))
    problem = Problem((uav,), nodes=60)
    slsqp = solve(problem)
    r = solve(problem, options=QUALITY)
    assert r.success and r.safe, r.message
    assert r.stats.optimizer == "interior" and not r.stats.interior_fallback
    assert r.control_points[0].shape == (10, 3)
    assert_plan_within_limits(problem, r.T_s, r.control_points)
    # Same NLP, wider path margin: T within 0.1 % of the SLSQP optimum.
    assert r.T_s == pytest.approx(slsqp.T_s, rel=1e-3)


def test_interior_optimizer_budget_returns_the_chains_verified_plan(case1_problem, monkeypatch):
    from bcbs_ros.core import interior_stage
    from bcbs_ros.core.stage import BudgetExceeded

    def budget_spent(*args, **kwargs):
        raise BudgetExceeded

    monkeypatch.setattr(interior_stage, "solve_fixed_degree_interior", budget_spent)
    r = solve(case1_problem.with_changes(degree=16), budget_s=600.0, options=QUALITY)
    assert r.success and r.stats.anytime_degree == 6 and r.degrees == (16, 16, 16)


@pytest.mark.parametrize("bad", [dict(optimizer="ipopt"), dict(interior_row_margin=0.0),
                                 dict(interior_mu0=-1.0), dict(interior_mu_stop=math.nan),
                                 dict(interior_max_iterations=0), dict(interior_max_rounds=0),
                                 dict(interior_mu0=1e-6, interior_mu_stop=1e-5)])
def test_bad_interior_options_name_the_field(bad):
    name = next(reversed(bad))
    with pytest.raises(InvalidInputError, match=name):
        SolverOptions(**bad)


def test_interior_falls_back_to_slsqp_from_the_same_start_without_a_verified_plan(case1_problem, monkeypatch):
    from bcbs_ros.core import interior_stage
    from bcbs_ros.core.interior import InteriorResult
    from bcbs_ros.core.stage import StageResult

    starts = []

    def no_plan(problem, x0_cps, T0, opts, clock, stats):
        starts.append(T0)
        last = InteriorResult(False, 1, "iteration limit (100)", 100, 3e-5, 1.0)
        return StageResult(None, None, last, 100, None, 1)

    monkeypatch.setattr(interior_stage, "solve_fixed_degree_interior", no_plan)
    r = solve(case1_problem.with_changes(degree=10), options=QUALITY)
    assert r.success and r.safe and r.stats.interior_fallback is True
    assert starts == [pytest.approx(solve(case1_problem).T_s)]  # from the verified degree-6 plan
    assert r.T_s == pytest.approx(solve(case1_problem.with_changes(degree=10)).T_s, abs=1e-6)


def test_interior_optimizer_without_a_verified_start_uses_slsqp(case1_problem, case1_result):
    # Degree 6 has no lower stage: from the raw guess the interior method was slower and
    # failed on case 5, so SLSQP solves it.
    r = solve(case1_problem, options=QUALITY)
    assert r.success and r.stats.interior_iterations == () and r.stats.optimizer == "slsqp"
    assert r.T_s == pytest.approx(case1_result.T_s, abs=1e-9)


def test_interior_point_stops_once_T_stalls_in_its_last_barrier_problem(case1_problem, case1_result):
    problem = case1_problem.with_changes(degree=10, nodes=40)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(40), np.linspace(0, 1, 100), T_ref=case1_result.T_s)
    x0 = nlp.pack(case1_result.T_s, [bernstein.elevate(P, 10) for P in case1_result.control_points])
    margins = np.full(nlp.n_rows, 1e-4)
    steps = []
    x, _, res = interior_point(nlp, x0, margins=margins, mu0=3e-5, mu_stop=1e-6, max_iterations=100,
                               slack_push=1e-4, stall_window=3, stall_time_s=10.0, trace=steps.append)
    # A 10 s window cannot be met: the run stops 3 steps after mu reached mu_stop.
    assert res.success and "stalled" in res.message
    at_stop = [k for k, d in enumerate(steps) if d["mu"] <= 1e-6]
    assert len(steps) == at_stop[0] + 4
    assert [d["iteration"] for d in steps] == list(range(1, len(steps) + 1))
    assert nlp.T_of(x) == pytest.approx(steps[-1]["T_s"])


def _case1_degree8_nlp(case1_problem, case1_result):
    problem = case1_problem.with_changes(degree=8, nodes=30)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(30), np.linspace(0, 1, 100), T_ref=case1_result.T_s)
    x0 = nlp.pack(case1_result.T_s, [bernstein.elevate(P, 8) for P in case1_result.control_points])
    return nlp, x0, np.full(nlp.n_rows, 1e-4)


def test_interior_point_checks_its_last_step_against_the_iteration_limit(case1_problem, case1_result):
    nlp, x0, margins = _case1_degree8_nlp(case1_problem, case1_result)
    kw = dict(margins=margins, mu0=3e-5, mu_stop=1e-6, slack_push=1e-4)
    _, _, free = interior_point(nlp, x0, max_iterations=100, **kw)
    assert free.success and free.nit > 2
    _, _, exact = interior_point(nlp, x0, max_iterations=free.nit, **kw)
    assert exact.success and exact.nit == free.nit  # converged on its last allowed step
    _, _, short = interior_point(nlp, x0, max_iterations=free.nit - 1, **kw)
    assert short.status == 1 and not short.success and short.nit == free.nit - 1


def test_interior_point_start_that_is_not_finite_is_a_status_not_an_exception(case1_problem, case1_result):
    nlp, x0, margins = _case1_degree8_nlp(case1_problem, case1_result)
    bad = x0.copy()
    bad[0] = math.nan
    x, z, res = interior_point(nlp, bad, margins=margins, mu0=3e-5, mu_stop=1e-6, max_iterations=10)
    assert res.status == 4 and not res.success and res.nit == 0 and "not finite" in res.message


def test_singular_newton_matrix_is_status_3_and_slsqp_takes_over(case1_problem, monkeypatch):
    # The start (the verified degree-6 plan) would verify as it is: it must not be
    # returned as the optimum of a run that never stepped.
    from bcbs_ros.core import interior

    def never(*args, **kwargs):
        raise np.linalg.LinAlgError("not positive definite")

    monkeypatch.setattr(interior.scipy.linalg, "cho_factor", never)
    r = solve(case1_problem.with_changes(degree=10), options=QUALITY)
    assert r.success and r.stats.interior_fallback is True and r.stats.optimizer == "slsqp"
    assert r.stats.interior_iterations == (0,)  # one round: status 3 is not retried


def test_budget_checked_at_every_interior_step_returns_the_chains_plan(case1_problem, monkeypatch):
    from bcbs_ros.core import interior_stage
    from bcbs_ros.core.stage import BudgetExceeded

    real = interior_stage.interior_point
    calls = []

    def run_out_at_step_3(*args, **kwargs):
        def check():
            calls.append(1)
            if len(calls) == 3:
                raise BudgetExceeded
        kwargs["check"] = check
        return real(*args, **kwargs)

    monkeypatch.setattr(interior_stage, "interior_point", run_out_at_step_3)
    r = solve(case1_problem.with_changes(degree=16), budget_s=600.0, options=QUALITY)
    assert len(calls) == 3
    assert r.success and r.stats.anytime_degree == 6 and r.degrees == (16, 16, 16)
    assert r.stats.optimizer == "slsqp"  # the chain's degree-6 plan is SLSQP's


def test_verified_plan_of_an_interior_run_at_its_iteration_limit_is_kept_and_says_so(case1_problem,
                                                                                      case1_degree16_quality):
    r = solve(case1_problem.with_changes(degree=16), options=SolverOptions(optimizer="interior",
                                                                           interior_max_iterations=8))
    assert r.success and r.safe and r.stats.optimizer == "interior"
    assert "optimality not confirmed" in r.message and "iteration limit (8)" in r.message
    # Better than its start, short of the optimum the unlimited run reaches.
    assert solve(case1_problem).T_s > r.T_s > case1_degree16_quality.T_s
