"""The layered start of large fleets (``core/layered_guess.py``): its curves keep the fixed boundary
points, fleets under ``large_fleet_uavs`` keep the offset start bit for bit, and a
seeded random fleet of 24 solves certified from it."""
import math

import numpy as np
import pytest

from bcbs_ros.core.boundary import BoundaryState, fixed_control_points
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.options import SolverOptions
from bcbs_ros.core.problem import Problem, UavSpec
from bcbs_ros.core.scenario import circle_problem
from bcbs_ros.core.solver import _attempt_list, solve
from bcbs_ros.core.layered_guess import layered_bends

def _random_fleet(n_uavs, seed, square_m=10_000.0, spacing_m=300.0):
    """Seeded random starts and goals on a square, each set ``spacing_m`` apart, level,
    heading along the start-to-goal line."""
    rng = np.random.default_rng(seed)

    def points():
        out = []
        while len(out) < n_uavs:
            p = rng.uniform(0.0, square_m, 2)
            if all(np.hypot(*(p - q)) >= spacing_m for q in out):
                out.append(p)
        return out

    uavs = []
    for k, (s, g) in enumerate(zip(points(), points())):
        z0, z1 = rng.uniform(2500.0, 3500.0, 2)
        heading = math.atan2(g[1] - s[1], g[0] - s[0])
        uavs.append(UavSpec(id=f"uav{k + 1}", start=BoundaryState((*s, z0), 25.0, 0.0, heading),
                            goal=BoundaryState((*g, z1), 25.0, 0.0, heading)))
    return Problem(uavs=tuple(uavs))


@pytest.mark.parametrize("problem", [circle_problem(24), _random_fleet(24, seed=3)], ids=["circle", "random"])
def test_layered_start_keeps_the_fixed_boundary_points(problem):
    T0, cps = initial_guess(problem, method="layered")
    assert T0 > 0.0
    for u, axes in zip(problem.uavs, cps):
        fixed = fixed_control_points(u.start, u.goal, u.degree, T0)  # (4, 3): P0, P1, P_{n-1}, P_n
        for a, P in enumerate(axes):
            assert P.shape == (u.degree[a] + 1,)
            np.testing.assert_array_equal(P[[0, 1, -2, -1]], fixed[:, a])


def test_layered_start_T0_flies_its_longest_bent_path_at_the_start_speed():
    # T0 is no guess about the straight distance: the longest bent line (sampled finely,
    # independent of the module's own length) over 15/16 of v_max.
    problem = circle_problem(32)
    T0, _ = initial_guess(problem, method="layered")
    bends = layered_bends(problem)
    tau = np.linspace(0.0, 1.0, 4001)
    longest = 0.0
    for u, a, b in zip(problem.uavs, bends.lateral_m, bends.vertical_m):
        p0, pf = np.array(u.start.position), np.array(u.goal.position)
        d = pf - p0
        right = np.array([d[1], -d[0], 0.0]) / math.hypot(d[0], d[1])
        path = p0 + np.outer(tau, d) + np.outer(np.sin(np.pi * tau), a * right + [0.0, 0.0, b])
        longest = max(longest, float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))))
    assert T0 == pytest.approx(longest / (15.0 / 16.0 * u.vehicle.v_max_mps), rel=1e-4)


def test_layered_start_separates_the_layers_by_more_than_the_separation():
    bends = layered_bends(circle_problem(50))
    levels = np.unique(np.round(bends.vertical_m, 6))
    assert levels.size > 1
    assert np.all(np.diff(levels) > 300.0)


def test_fleet_under_large_fleet_uavs_keeps_the_offset_start_bit_for_bit():
    # The 10-UAV circle with the layered start chosen for large fleets solves exactly as
    # with the offset start everywhere.
    problem = circle_problem(10)
    layered = SolverOptions(large_fleet_initial_guess="layered")
    assert len(problem.uavs) < layered.large_fleet_uavs
    assert [m for m, _ in _attempt_list(problem, layered)] == ["offset", "paper", "offset"]
    with_layered = solve(problem, options=layered)
    offset = solve(problem, options=SolverOptions(large_fleet_initial_guess="offset"))
    assert with_layered.success and offset.success
    assert with_layered.T_s == offset.T_s and with_layered.iterations == offset.iterations
    for P, Q in zip(with_layered.control_points, offset.control_points):
        np.testing.assert_array_equal(P, Q)


def test_large_fleet_tries_its_own_start_first_then_the_offset_start():
    problem = circle_problem(24)
    opts = SolverOptions(large_fleet_initial_guess="layered")
    assert [m for m, _ in _attempt_list(problem, opts)] == ["layered", "offset", "paper", "layered"]


def test_seeded_random_fleet_of_24_solves_certified_from_the_large_fleet_start():
    problem = _random_fleet(24, seed=3)
    result = solve(problem, options=SolverOptions(large_fleet_initial_guess="layered", fallback_guesses=(),
                                                  fallback_degree_step=0))
    assert result.success, result.message
    assert result.report.separation.certified
    assert result.stats.restarts == 0
