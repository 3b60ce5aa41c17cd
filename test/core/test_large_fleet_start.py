"""The layered start of large fleets (``core/layered_guess.py``): its curves keep the fixed boundary
points, fleets under ``large_fleet_uavs`` keep the offset start bit for bit, and a
seeded random fleet of 24 solves certified from it."""
import math
from dataclasses import replace

import numpy as np
import pytest

from bcbs_ros.core.boundary import fixed_control_points
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.layered_guess import layered_bends
from bcbs_ros.core.options import SolverOptions
from bcbs_ros.core.random_fleet import random_fleet_problem
from bcbs_ros.core.scenario import circle_problem
from bcbs_ros.core.solver import _attempt_list, solve


@pytest.mark.parametrize("problem", [circle_problem(24), random_fleet_problem(24, seed=3)], ids=["circle", "random"])
def test_layered_start_keeps_the_fixed_boundary_points(problem):
    T0, cps = initial_guess(problem, method="layered")
    assert T0 > 0.0
    for u, axes in zip(problem.uavs, cps):
        fixed = fixed_control_points(u.start, u.goal, u.degree, T0)  # (4, 3): P0, P1, P_{n-1}, P_n
        for a, P in enumerate(axes):
            assert P.shape == (u.degree[a] + 1,)
            np.testing.assert_array_equal(P[[0, 1, -2, -1]], fixed[:, a])


def test_layered_start_of_mixed_degrees_and_a_fixed_T_keeps_both():
    # Every axis its own degree (3: no free point) and a time on target: T0 is the fixed T
    # and each curve ends on the boundary points of that T and its degree.
    base = circle_problem(24)
    degrees = ((6, 9, 3), (5, 5, 7))
    problem = replace(base, arrival_time_s=480.0,
                      uavs=tuple(replace(u, degree=degrees[k % 2]) for k, u in enumerate(base.uavs)))
    T0, cps = initial_guess(problem, method="layered")
    assert T0 == 480.0
    for u, axes in zip(problem.uavs, cps):
        fixed = fixed_control_points(u.start, u.goal, u.degree, T0)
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


def test_without_a_large_fleet_start_an_explicit_start_comes_first_for_any_fleet():
    # The default (None) keeps the order the solver always had: initial_guess, fallbacks.
    problem = circle_problem(24)
    assert [m for m, _ in _attempt_list(problem, SolverOptions(initial_guess="paper"))] == ["paper", "paper"]
    assert [m for m, _ in _attempt_list(problem, SolverOptions())] == ["offset", "paper", "offset"]


def test_seeded_random_fleet_of_24_solves_certified_from_the_large_fleet_start():
    problem = random_fleet_problem(24, seed=3)
    result = solve(problem, options=SolverOptions(large_fleet_initial_guess="layered", fallback_guesses=(),
                                                  fallback_degree_step=0))
    assert result.success, result.message
    assert result.report.separation.certified
    assert result.stats.restarts == 0


@pytest.mark.parametrize("field", ["large_fleet_initial_guess", "initial_guess"])
def test_unknown_start_is_refused_naming_the_field_and_value(field):
    with pytest.raises(InvalidInputError, match=f"{field}.*ring.*'layered'"):
        SolverOptions(**{field: "ring"})
