"""The follower's own flyability check of a plan row (airspeed in the plan's wind and |a|
against its vehicle)."""
import numpy as np
import pytest

from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import solve
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.core.wind import ZERO_WIND
from bcbs_ros.ros.follower import ENVELOPE_TOLERANCE, _check_flyable


@pytest.fixture(scope="module")
def case1_rows():
    problem = load_scenario("case1")
    result = solve(problem)
    assert result.success
    return problem, result


def test_every_row_of_a_verified_plan_is_flyable(case1_rows):
    problem, result = case1_rows
    for uav, points in zip(problem.uavs, result.control_points):
        _check_flyable(BezierTrajectory(points, result.T_s), uav.id, uav.vehicle, ZERO_WIND)


def test_a_row_flown_in_half_the_time_is_refused_for_its_speed(case1_rows):
    problem, result = case1_rows
    # The same curve in T/2: every velocity doubles, far above v_max = 32 m/s.
    fast = BezierTrajectory(result.control_points[0], result.T_s / 2.0)
    with pytest.raises(InvalidInputError, match=r"plan row uav1 speed = .*<= v_max 32 m/s"):
        _check_flyable(fast, "uav1", problem.uavs[0].vehicle, ZERO_WIND)


def test_a_row_for_a_slower_airframe_is_refused_and_one_within_the_slack_is_not(case1_rows):
    problem, result = case1_rows
    row = BezierTrajectory(result.control_points[0], result.T_s)
    _, v, _ = row.sample(np.linspace(0.0, result.T_s, 201))
    top = float(np.linalg.norm(v, axis=1).max())
    within = Vehicle(v_max_mps=top / (1.0 + 0.5 * ENVELOPE_TOLERANCE))
    _check_flyable(row, "uav1", within, ZERO_WIND)
    beyond = Vehicle(v_max_mps=top / (1.0 + 2.0 * ENVELOPE_TOLERANCE))
    with pytest.raises(InvalidInputError, match="speed"):
        _check_flyable(row, "uav1", beyond, ZERO_WIND)


def test_a_row_that_turns_harder_than_the_airframe_allows_is_refused(case1_rows):
    problem, result = case1_rows
    row = BezierTrajectory(result.control_points[0], result.T_s)
    _, _, a = row.sample(np.linspace(0.0, result.T_s, 201))
    peak = float(np.linalg.norm(a, axis=1).max())
    with pytest.raises(InvalidInputError, match=r"plan row uav1 acceleration = .*<= a_max"):
        _check_flyable(row, "uav1", Vehicle(a_max_mps2=peak / (1.0 + 2.0 * ENVELOPE_TOLERANCE)), ZERO_WIND)


def test_a_row_planned_in_wind_is_flyable_in_that_wind_and_not_in_still_air():
    # Case 1 in an 8 m/s wind toward +y: every airspeed stays within [v_min, v_max]; uav1,
    # flying into it, holds 25 m/s of airspeed at its goal, 17 m/s over the ground: read as
    # still air, below v_min = 18 m/s beyond the follower's tolerance.
    wind = (0.0, 8.0, 0.0)
    problem = load_scenario("case1").with_changes(wind_mps=wind)
    result = solve(problem)
    assert result.success
    rows = [BezierTrajectory(points, result.T_s) for points in result.control_points]
    for uav, row in zip(problem.uavs, rows):
        _check_flyable(row, uav.id, uav.vehicle, np.array(wind))
    with pytest.raises(InvalidInputError, match=r"plan row uav1 speed = .*>= v_min 18 m/s"):
        for uav, row in zip(problem.uavs, rows):
            _check_flyable(row, uav.id, uav.vehicle, ZERO_WIND)
