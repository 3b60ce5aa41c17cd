"""Large-fleet shortcuts keep every answer certified and T within 0.1 %: the screened
refinement, the batched certificate and the coarse large-fleet separation grid against
independent dense computations over every pair."""
import numpy as np
import pytest

from bcbs_ros.core import bernstein
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.nlp import CooperativeNlp
from bcbs_ros.core.options import SolverOptions
from bcbs_ros.core.scenario import circle_problem
from bcbs_ros.core.solver import solve
from bcbs_ros.core.stage import refine_grids
from bcbs_ros.core.verify import certify_separation

from reference import bezier, min_pair_distance


def _start(n_uavs, radius_m):
    problem = circle_problem(n_uavs, radius_m=radius_m)
    T0, cps0 = initial_guess(problem, method="offset")
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(problem.nodes), np.linspace(0.0, 1.0, 200), T_ref=T0)
    return problem, nlp, nlp.pack(T0, cps0)


@pytest.mark.parametrize("n_uavs, radius_m", [(8, 3000.0), (12, 3000.0)])
def test_refinement_adds_the_close_approaches_of_every_pair(n_uavs, radius_m):
    # The start is not separated: the refinement adds the certificate's closest tau and
    # every dense local minimum below E_d (with the margin) of every pair. Recomputed here
    # over all pairs, unscreened, from independent curve evaluation.
    problem, nlp, x = _start(n_uavs, radius_m)
    opts = SolverOptions()
    check = refine_grids(problem, nlp, x, opts)
    assert not check.report.separation.certified, "the case must need a separation refinement"
    T = nlp.T_of(x)
    cps = nlp.control_points(x)
    tau = np.linspace(0.0, 1.0, opts.verify_samples)
    pos = [bezier(P, tau) for P in cps]
    E2 = problem.separation_m**2 * (1 + 2 * opts.row_margin)
    expected = [check.report.separation.t_s / T]
    for i in range(n_uavs):
        for j in range(i + 1, n_uavs):
            d2 = np.sum((pos[i] - pos[j]) ** 2, axis=1)
            inner = (d2[1:-1] < d2[:-2]) & (d2[1:-1] <= d2[2:]) & (d2[1:-1] < E2)
            expected.extend(tau[np.flatnonzero(inner) + 1])
    np.testing.assert_allclose(check.sep_tau, np.union1d(nlp.sep_tau, expected), rtol=0, atol=1e-12)


def test_certificate_of_a_large_fleet_brackets_the_dense_minimum_over_all_pairs():
    # 30 UAVs (435 pairs) at the offset start: the bracket holds the minimum of a dense
    # sample over every pair, computed without any screening.
    problem, nlp, x = _start(30, 3000.0)
    cps = nlp.control_points(x)
    cert = certify_separation(cps, nlp.T_of(x), problem.separation_m)
    dense = min_pair_distance(cps, np.linspace(0.0, 1.0, 20001))
    # The bracket is refined to CERTIFICATE_TOL_M around the true minimum, which the
    # dense sample can only overestimate.
    assert cert.min_lower_bound_m <= dense + 1e-6
    assert cert.min_lower_bound_m <= cert.min_sampled_m <= dense + 0.01
    assert cert.status == ("certified" if cert.min_lower_bound_m >= problem.separation_m else
                           "violated" if cert.min_sampled_m < problem.separation_m else "indeterminate")


@pytest.mark.parametrize("n_uavs", [6, 8, 12])
def test_coarse_large_fleet_separation_grid_gives_the_same_certified_T(n_uavs):
    # The large-fleet path (wide band, coarse separation grid) forced on small circles:
    # the coarse grid must reach the T of the fine one within 0.1 %, certified.
    problem = circle_problem(n_uavs)
    fine = solve(problem, options=SolverOptions(large_fleet_uavs=2, large_fleet_separation_nodes=200))
    coarse = solve(problem, options=SolverOptions(large_fleet_uavs=2))
    assert fine.success and coarse.success, (fine.message, coarse.message)
    assert coarse.report.separation.certified
    assert coarse.T_s == pytest.approx(fine.T_s, rel=1e-3)
    # Independent of the certificate: a dense sample of every pair clears E_d.
    assert min_pair_distance(coarse.control_points, np.linspace(0.0, 1.0, 20001)) >= problem.separation_m - 1e-6


@pytest.mark.parametrize("value", [1, 0, 2.5, True])
def test_large_fleet_separation_nodes_refuses_fewer_than_two_or_a_non_integer(value):
    from bcbs_ros.core.errors import InvalidInputError
    with pytest.raises(InvalidInputError, match="large_fleet_separation_nodes"):
        SolverOptions(large_fleet_separation_nodes=value)
