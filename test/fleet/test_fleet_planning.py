"""One request from trigger to plan, with the real solver on case 1."""
import numpy as np
import pytest

from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import SolverOptions, solve
from bcbs_ros.core.trigger import ReplanRequest
from bcbs_ros.fleet.planning import plan_request
from bcbs_ros.fleet.requests import Request
from fleet_cases import odom

S = 10**9
NOW = 50 * S


@pytest.fixture(scope="module")
def case1():
    return load_scenario("case1")


def case1_request(problem, t0_ns):
    """A trigger naming every UAV of case 1 with its goal, each UAV at its start at t0."""
    ids = tuple(u.id for u in problem.uavs)
    trig = ReplanRequest(NOW, ids, np.array([u.goal.position for u in problem.uavs]),
                         np.array([u.goal.velocity for u in problem.uavs]))
    dt = (t0_ns - NOW) * 1e-9
    odometry = {u.id: odom(NOW, u.start.position - u.start.velocity * dt, u.start.velocity) for u in problem.uavs}
    values = {"max_odom_age_s": 0.5, "max_plan_deviation_m": 50.0, "degree": 6, "separation_m": problem.separation_m,
              "nodes": problem.nodes, "solve_budget_s": 0.0, "optimizer": "slsqp", "start_delay_s": 2.0}
    return Request(1, "", trig, NOW, t0_ns, odometry, values)


def plan(problem, req, clock_ns):
    return plan_request(req, req.trigger.uav_ids, None, lambda uid, t: None, lambda values: problem.uavs[0].vehicle,
                        solve, SolverOptions, clock_ns)


def test_a_request_in_time_gives_a_plan_at_its_epoch_from_the_predicted_starts(case1):
    req = case1_request(case1, NOW + 2 * S)
    out = plan(case1, req, lambda: NOW + S)
    assert out.answer is None and out.result.success
    assert out.plan.stamp_ns == req.t0_ns and out.plan.uav_ids == req.trigger.uav_ids
    for u in case1.uavs:
        np.testing.assert_allclose(out.plan.control_points_of(u.id)[0], u.start.position, atol=1e-6)
        np.testing.assert_allclose(out.plan.final_state(u.id).position_m, u.goal.position, atol=1e-6)
    assert out.stats["start_states"] == "; ".join(f"{u.id} from odometry" for u in case1.uavs)


def test_a_solve_that_ends_after_the_epoch_publishes_nothing(case1):
    req = case1_request(case1, NOW + 2 * S)
    out = plan(case1, req, lambda: req.t0_ns)
    assert out.plan is None and out.answer.event == "late"
    assert out.answer.message.startswith("trigger 1: the solve finished 0.000 s after the plan epoch")


def test_a_goal_out_of_the_limits_is_refused_before_any_solve(case1):
    req = case1_request(case1, NOW + 2 * S)
    fast = np.array(req.trigger.goal_velocities) * 10.0
    bad = Request(1, "", ReplanRequest(NOW, req.trigger.uav_ids, req.trigger.goal_positions, fast), NOW,
                  req.t0_ns, req.odometry, req.values)
    out = plan(case1, bad, lambda: NOW)
    assert out.plan is None and out.result is None and out.answer.event == "trigger_refused"
    assert "invalid start or goal: points[0].velocities[0].linear" in out.answer.message
