"""Request building: named goals, kept goals, left out, refused; and the goal limit check."""
import math

import numpy as np
import pytest
from fleet_cases import T0_NS, line_plan, odom, trigger

from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.core.plan import make_plan
from bcbs_ros.fleet.goals import build_problem, check_reachable, check_trigger, fleet_goals

S = 10**9
NOW = T0_NS + 10 * S
IDS = ("uav1", "uav2", "uav3")


def fresh(*ids):
    return {u: odom(NOW - S // 10, [0.0, 0.0, 3000.0], [25.0, 0.0, 0.0]) for u in ids}


def test_named_uavs_get_the_trigger_goals_and_the_others_of_the_plan_keep_theirs():
    plan = line_plan(("uav1", "uav2"))
    trig = trigger(("uav1",), goals=[[7000.0, 0.0, 3000.0]])
    got = fleet_goals(IDS, trig, fresh("uav1", "uav2"), NOW, 0.5, plan)
    assert list(got.goals) == ["uav1", "uav2"] and got.kept == ("uav2",) and got.left_out == ("uav3",)
    np.testing.assert_array_equal(got.goals["uav1"].position_m, [7000.0, 0.0, 3000.0])
    assert got.goals["uav1"].field == "points[0].velocities[0].linear"
    p, v = plan.final_state("uav2")
    np.testing.assert_array_equal(got.goals["uav2"].position_m, p)
    np.testing.assert_array_equal(got.goals["uav2"].velocity_mps, v)
    assert got.goals["uav2"].field == "goal of uav2 kept from the plan in force"


def test_an_unnamed_flying_uav_without_a_plan_is_refused():
    with pytest.raises(InvalidInputError) as err:
        fleet_goals(IDS, trigger(("uav1",)), fresh("uav1", "uav2", "uav3"), NOW, 0.5, None)
    assert err.value.field == "joint_names"
    assert "uav2, uav3 fly (fresh odometry) with no plan in force and no goal in this trigger" in str(err.value)


def test_an_unnamed_uav_of_the_plan_needs_fresh_odometry():
    plan = line_plan(("uav1", "uav2"))
    with pytest.raises(InvalidInputError, match="uav2 is not named but flies the plan in force"):
        fleet_goals(IDS, trigger(("uav1",)), fresh("uav1"), NOW, 0.5, plan)


def test_check_trigger_refuses_unknown_ids_and_missing_or_stale_odometry():
    with pytest.raises(InvalidInputError, match="unknown UAV id; this planner commands"):
        check_trigger(trigger(("uav9",)), IDS, {}, NOW, 0.5)
    with pytest.raises(InvalidInputError, match="no odometry received: cannot plan from an unknown state"):
        check_trigger(trigger(("uav1",)), IDS, {"uav1": None}, NOW, 0.5)
    old = {"uav1": odom(NOW - 2 * S, [0.0, 0.0, 0.0], [25.0, 0.0, 0.0])}
    with pytest.raises(InvalidInputError, match=r"stale odometry \(max_odom_age_s = 0.5\)"):
        check_trigger(trigger(("uav1",)), IDS, old, NOW, 0.5)
    ahead = {"uav1": odom(NOW + 2 * S, [0.0, 0.0, 0.0], [25.0, 0.0, 0.0])}
    with pytest.raises(InvalidInputError, match="the clocks disagree"):
        check_trigger(trigger(("uav1",)), IDS, ahead, NOW, 0.5)
    check_trigger(trigger(("uav1",)), IDS, fresh("uav1"), NOW, 0.5)


def goal(speed, gamma_deg):
    g = math.radians(gamma_deg)
    return BoundaryState.from_position_velocity([0.0, 0.0, 0.0], [speed * math.cos(g), 0.0, speed * math.sin(g)])


def test_goal_outside_the_speed_or_climb_limits_is_refused_with_the_trigger_field():
    v = Vehicle()
    with pytest.raises(InvalidInputError) as err:
        check_reachable("uav2", 1, goal(40.0, 0.0), v)
    assert str(err.value) == "points[0].velocities[1].linear = '40.00 m/s': goal speed of uav2 outside [18, 32] m/s"
    with pytest.raises(InvalidInputError) as err:
        check_reachable("uav1", 0, goal(25.0, -35.0), v)
    assert str(err.value) == ("points[0].velocities[0].linear = '-35.00 deg': "
                              "goal flight-path angle of uav1 outside [-20, 30] deg")
    check_reachable("uav1", 0, goal(25.0, 29.0), v)


def test_in_wind_starts_and_kept_goals_are_air_relative_and_the_problem_has_the_wind():
    """Odometry gives ground velocity: the start is v_ground - w of the request's wind; a
    kept goal is the plan's final ground velocity less the plan's own wind."""
    plan_wind, wind = np.array([4.0, 0.0, 0.0]), np.array([-3.0, 5.0, 0.0])
    base = line_plan(("uav1", "uav2"))
    plan = make_plan(base.stamp_ns, base.uav_ids, base.control_points, base.duration_s, wind_mps=plan_wind)
    ground_v = np.array([27.0, 1.0, 0.0])
    odometry = {"uav1": odom(NOW - S // 10, [0.0, 0.0, 3000.0], ground_v),
                "uav2": odom(NOW - S // 10, [0.0, 1000.0, 3000.0], ground_v)}
    trig = trigger(("uav1",), goals=[[7000.0, 0.0, 3000.0]], velocities=[[0.0, 24.0, 0.0]])
    fleet = fleet_goals(("uav1", "uav2"), trig, odometry, NOW, 0.5, plan)
    np.testing.assert_array_equal(fleet.goals["uav2"].velocity_mps, plan.final_state("uav2").velocity_mps - plan_wind)
    t0 = NOW + 2 * S
    values = {"max_plan_deviation_m": 50.0, "degree": 6, "separation_m": 200.0, "nodes": 40, "wind_mps": wind}
    built = build_problem(fleet, trig, odometry, t0, values, Vehicle(), lambda uid, t: None)
    np.testing.assert_array_equal(built.problem.wind_mps, wind)
    u1, u2 = built.problem.uavs
    np.testing.assert_allclose(u1.start.velocity, ground_v - wind, atol=1e-12)
    np.testing.assert_allclose(u1.start.position, odometry["uav1"].position_m + ground_v * 2.1, atol=1e-9)
    np.testing.assert_allclose(u1.goal.velocity, [0.0, 24.0, 0.0], atol=1e-12)  # the trigger's: air-relative
    np.testing.assert_allclose(u2.goal.velocity, plan.final_state("uav2").velocity_mps - plan_wind, atol=1e-12)
