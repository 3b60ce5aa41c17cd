"""Prediction at t0 (from the plan flown, or from odometry) and the warm start from a plan."""
import numpy as np
import pytest
from fleet_cases import T0_NS, line_plan, odom

from bcbs_ros.core.bernstein import subdivide
from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.problem import UavSpec
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.fleet.prediction import predict, warm_start

S = 10**9
VEHICLE = Vehicle()


def test_uav_on_its_plan_is_predicted_from_the_plan():
    plan = line_plan()
    o = odom(T0_NS + 10 * S, [250.0 + 3.0, 0.0, 3000.0], [25.0, 0.0, 0.0])  # 3 m off
    pred = predict("uav1", o, T0_NS + 30 * S, plan, plan, VEHICLE, max_dev_m=50.0)
    assert pred.source == "plan" and pred.plan is plan
    np.testing.assert_allclose(pred.position_m, [750.0, 0.0, 3000.0], atol=1e-9)  # 25 m/s for 30 s
    np.testing.assert_allclose(pred.velocity_mps, [25.0, 0.0, 0.0], atol=1e-9)


def test_uav_past_its_plan_is_predicted_on_the_loiter_circle():
    plan = line_plan()
    o = odom(plan.end_ns + 5 * S, plan.state_at("uav1", plan.end_ns + 5 * S, VEHICLE).position_m, [0.0, -25.0, 0.0])
    pred = predict("uav1", o, plan.end_ns + 20 * S, plan, plan, VEHICLE, 50.0)
    circle = plan.flight_of("uav1", VEHICLE).loiter
    assert pred.source == "plan"
    assert np.linalg.norm(pred.position_m - circle.center_m) == pytest.approx(circle.radius_m)


def test_uav_off_its_plan_is_predicted_by_straight_flight_from_odometry():
    plan = line_plan()
    o = odom(T0_NS + 10 * S, [250.0, 80.0, 3000.0], [20.0, 5.0, 0.0])  # 80 m off
    pred = predict("uav1", o, T0_NS + 14 * S, plan, plan, VEHICLE, max_dev_m=50.0)
    assert pred.source == "odometry (80.0 m off its plan)" and pred.plan is None
    np.testing.assert_allclose(pred.position_m, [250.0 + 80.0, 80.0 + 20.0, 3000.0])
    np.testing.assert_allclose(pred.velocity_mps, [20.0, 5.0, 0.0])


def test_uav_without_a_plan_is_predicted_from_odometry():
    o = odom(T0_NS, [0.0, 0.0, 100.0], [25.0, 0.0, 1.0])
    pred = predict("uav1", o, T0_NS + 2 * S, None, None, VEHICLE, 50.0)
    assert pred.source == "odometry"
    np.testing.assert_allclose(pred.position_m, [50.0, 0.0, 102.0])


def test_plan_not_yet_in_force_at_the_odometry_is_compared_with_straight_flight_to_its_epoch():
    plan = line_plan()
    near = odom(T0_NS - 2 * S, [-50.0 + 10.0, 0.0, 3000.0], [25.0, 0.0, 0.0])  # 10 m from P_0 at t0
    assert predict("uav1", near, T0_NS + S, plan, None, VEHICLE, 50.0).source == "plan"
    far = odom(T0_NS - 2 * S, [-50.0, 60.0, 3000.0], [25.0, 0.0, 0.0])
    assert predict("uav1", far, T0_NS + S, plan, None, VEHICLE, 50.0).source == "odometry (60.0 m off its plan)"


def spec(uid, goal_p, goal_v, degree=5):
    start = BoundaryState.from_position_velocity([0.0, 0.0, 3000.0], [25.0, 0.0, 0.0])
    return UavSpec(id=uid, start=start, goal=BoundaryState.from_position_velocity(goal_p, goal_v),
                   vehicle=VEHICLE, degree=degree)


def test_warm_start_is_the_rest_of_the_plan_for_uavs_that_keep_their_goal():
    plan = line_plan()
    t0 = T0_NS + 15 * S  # tau0 = 1/4
    keeps = spec("uav1", *plan.final_state("uav1"))
    moves = spec("uav2", [9000.0, 0.0, 3000.0], [25.0, 0.0, 0.0])
    warm = warm_start([keeps, moves], [plan, plan], t0)
    assert warm.duration_s == pytest.approx(45.0)
    np.testing.assert_allclose(warm.rows[0], subdivide(plan.control_points_of("uav1"), 0.25)[1], atol=1e-9)
    assert warm.rows[1] is None


def test_no_warm_start_outside_the_plan_or_without_a_uav_that_qualifies():
    plan = line_plan()
    keeps = spec("uav1", *plan.final_state("uav1"))
    assert warm_start([keeps], [plan], plan.end_ns + S) is None
    assert warm_start([keeps], [None], T0_NS + 15 * S) is None
    assert warm_start([spec("uav1", *plan.final_state("uav1"), degree=7)], [plan], T0_NS + 15 * S) is None


def test_warm_start_in_wind_compares_air_relative_goals_and_needs_the_same_wind():
    wind = np.array([6.0, -2.0, 0.0])
    plan = make_plan(T0_NS, ("uav1",), [line_plan().control_points_of("uav1")], 60.0, wind_mps=wind)
    t0 = T0_NS + 15 * S
    p_end, v_end = plan.final_state("uav1")
    keeps = spec("uav1", p_end, v_end - wind)  # the goal is air-relative: the end's ground velocity less w
    warm = warm_start([keeps], [plan], t0, wind_mps=wind)
    assert warm is not None and warm.rows[0] is not None
    assert warm_start([spec("uav1", p_end, v_end)], [plan], t0, wind_mps=wind) is None  # ground v is not the goal
    assert warm_start([keeps], [plan], t0, wind_mps=wind + [0.5, 0.0, 0.0]) is None  # other air: other ends
    assert warm_start([keeps], [plan], t0) is None  # still air
