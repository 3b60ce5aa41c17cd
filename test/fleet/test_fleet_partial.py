"""Named replans without a graph: committed flights, refusals, the plan, the history."""
import math
from dataclasses import dataclass

import numpy as np
import pytest
from fleet_cases import odom, request, trigger

from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.plan import FleetPlan, make_plan
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import SolverOptions, solve
from bcbs_ros.fleet.acceptance import FleetAcceptance
from bcbs_ros.fleet.goals import fleet_goals
from bcbs_ros.fleet.history import PLAN_HISTORY, PlanHistory
from bcbs_ros.fleet.partial import named_request
from bcbs_ros.fleet.planning import plan_request
from bcbs_ros.ros import plan_store

from reference import DENSE_SAMPLES, bezier, committed_positions

S = 10**9
EPOCH_A = 100 * S
#: uav2's new mission point (azimuth 150 deg on case 1's 3 km circle, heading 60 deg).
NEW_GOAL = np.array([[3000.0 * math.cos(math.radians(150.0)), 3000.0 * math.sin(math.radians(150.0)), 4000.0]])
NEW_GOAL_VELOCITY = 25.0 * np.array([[math.cos(math.radians(60.0)), math.sin(math.radians(60.0)), 0.0]])


@dataclass(frozen=True)
class Stored:
    plan: FleetPlan
    certified_min_separation_m: float = 300.0


@pytest.fixture(scope="module")
def case1_plan():
    problem = load_scenario("case1")
    result = solve(problem)
    assert result.success
    return problem, make_plan(EPOCH_A, problem.ids, result.control_points, result.T_s)


def _values(problem, **kw):
    return {"max_odom_age_s": 0.5, "max_plan_deviation_m": 50.0, "degree": 6, "separation_m": problem.separation_m,
            "nodes": problem.nodes, "solve_budget_s": 0.0, "optimizer": "slsqp", "start_delay_s": 2.0,
            "replan_scope": "named", **kw}


def _on_plan(plan, vehicle, now_ns, ids=None):
    """Odometry of every UAV exactly on ``plan`` at ``now_ns``."""
    out = {}
    for uid in ids or plan.uav_ids:
        s = plan.state_at(uid, now_ns, vehicle)
        out[uid] = odom(now_ns, s.position_m, s.velocity_mps)
    return out


def _named_req(problem, plan, now_ns, odometry=None, **values):
    vehicle = problem.uavs[0].vehicle
    return request(1, now_ns + 2 * S, trigger(("uav2",), NEW_GOAL, NEW_GOAL_VELOCITY), now_ns,
                   odometry if odometry is not None else _on_plan(plan, vehicle, now_ns), _values(problem, **values))


def test_named_request_commits_the_unnamed_uavs_to_their_plans_from_the_new_epoch(case1_plan):
    problem, plan = case1_plan
    vehicle = problem.uavs[0].vehicle
    req = _named_req(problem, plan, EPOCH_A + 8 * S)
    out = named_request(problem.ids, req.trigger, req.odometry, req.now_ns, req.t0_ns, req.values, vehicle,
                        lambda uid, t: plan if t >= plan.stamp_ns else None)
    assert tuple(out.goals.goals) == ("uav2",) and out.goals.kept == () and out.goals.left_out == ()
    assert [c.uav_id for c in out.committed] == ["uav1", "uav3"]
    for c in out.committed:
        assert c.start_s == pytest.approx(-10.0, abs=1e-9)
        np.testing.assert_array_equal(c.control_points, plan.control_points_of(c.uav_id))
        # At any time, the committed flight is where the plan puts the UAV.
        for t in (0.0, 50.0, 250.0):
            np.testing.assert_allclose(c.position_at(t)[0], plan.state_at(c.uav_id, req.t0_ns + int(t * S),
                                                                          vehicle).position_m, atol=1e-6)


def test_named_request_refuses_unnamed_uavs_it_cannot_certify_against(case1_plan):
    problem, plan = case1_plan
    vehicle = problem.uavs[0].vehicle
    now = EPOCH_A + 8 * S
    req = _named_req(problem, plan, now)
    no_plan = lambda uid, t: None  # noqa: E731
    with pytest.raises(InvalidInputError, match="uav1, uav3 fly .fresh odometry. with no plan in force"):
        named_request(problem.ids, req.trigger, req.odometry, now, req.t0_ns, req.values, vehicle, no_plan)
    # Not flying as far as the planner knows (no odometry, no plan): left out.
    out = named_request(problem.ids, req.trigger, {"uav2": req.odometry["uav2"]}, now, req.t0_ns, req.values,
                        vehicle, no_plan)
    assert out.goals.left_out == ("uav1", "uav3") and out.committed == ()
    # uav3 flies 80 m off its plan: it does not fly what it would be certified against.
    off = dict(req.odometry, uav3=odom(now, req.odometry["uav3"].position_m + [80.0, 0.0, 0.0],
                                       req.odometry["uav3"].velocity_mps))
    with pytest.raises(InvalidInputError, match=r"uav3 is 80\.0 m off its plan in force"):
        named_request(problem.ids, req.trigger, off, now, req.t0_ns, req.values, vehicle, lambda uid, t: plan)
    stale = dict(req.odometry, uav1=odom(now - S, req.odometry["uav1"].position_m, req.odometry["uav1"].velocity_mps))
    with pytest.raises(InvalidInputError, match="uav1 is not named and keeps its plan in force"):
        named_request(problem.ids, req.trigger, stale, now, req.t0_ns, req.values, vehicle, lambda uid, t: plan)


def test_named_plan_names_only_the_named_uav_and_clears_the_others_on_a_dense_check(case1_plan):
    problem, plan = case1_plan
    vehicle = problem.uavs[0].vehicle
    req = _named_req(problem, plan, EPOCH_A + 8 * S)
    out = plan_request(req, problem.ids, plan, lambda uid, t: plan if t >= plan.stamp_ns else None,
                       lambda values: vehicle, solve, SolverOptions, lambda: req.t0_ns - 1)
    assert out.answer is None, out.answer
    assert out.plan.uav_ids == ("uav2",) and out.plan.stamp_ns == req.t0_ns
    assert (out.stats["scope"], out.stats["committed"], out.stats["uav_ids"]) == ("named", "uav1,uav3", "uav2")
    np.testing.assert_allclose(out.plan.final_state("uav2").position_m, NEW_GOAL[0], atol=1e-6)
    # Independent check over the new curve's span, the others on their plan (curve, loiter).
    T = out.plan.duration_s
    t = np.linspace(0.0, T, DENSE_SAMPLES)
    p = bezier(out.plan.control_points_of("uav2"), t / T)
    start_s = (plan.stamp_ns - req.t0_ns) / S
    assert start_s + plan.duration_s < T  # their loiter is part of the overlap
    for uid in ("uav1", "uav3"):
        q = committed_positions(plan.control_points_of(uid), start_s, plan.duration_s,
                                plan.flight_of(uid, vehicle).loiter, t)
        assert np.linalg.norm(p - q, axis=1).min() >= problem.separation_m * (1 - 1e-6)
    assert float(out.stats["certified_min_separation_m"]) >= problem.separation_m


def test_refusals_of_a_named_request_carry_the_scope(case1_plan):
    problem, plan = case1_plan
    req = _named_req(problem, plan, EPOCH_A + 8 * S)
    out = plan_request(req, problem.ids, None, lambda uid, t: None, lambda values: problem.uavs[0].vehicle,
                       solve, SolverOptions, lambda: 0)
    assert out.plan is None and out.answer.event == "trigger_refused"
    assert out.answer.values["scope"] == "named" and "no plan in force" in out.answer.message


def test_fleet_scope_after_a_named_plan_keeps_each_unnamed_goal_from_its_own_plan(case1_plan):
    problem, plan = case1_plan
    named = make_plan(EPOCH_A + 10 * S, ("uav2",), [plan.control_points_of("uav2")], plan.duration_s)
    vehicle = problem.uavs[0].vehicle
    now = EPOCH_A + 20 * S
    odometry = _on_plan(plan, vehicle, now, ("uav1", "uav3"))
    odometry.update(_on_plan(named, vehicle, now))
    got = fleet_goals(problem.ids, trigger(("uav2",)), odometry, now, 0.5, named,
                      lambda uid: plan if uid in ("uav1", "uav3") else named)
    assert got.kept == ("uav1", "uav3")
    np.testing.assert_array_equal(got.goals["uav1"].position_m, plan.final_state("uav1").position_m)


def test_history_and_state_file_keep_each_uavs_plan_in_force_across_named_replans(tmp_path, case1_plan):
    _, plan = case1_plan
    items = [Stored(plan)]
    for k in range(PLAN_HISTORY + 3):  # more named replans of uav2 than the history holds
        items.append(Stored(make_plan(plan.stamp_ns + (k + 1) * S, ("uav2",), [plan.control_points_of("uav2")],
                                      plan.duration_s)))
    h = PlanHistory()
    for s in items:
        h.replace(h.with_new(s), "published")
    assert h.items[0] is items[0] and len(h.items) == PLAN_HISTORY + 1
    acc = FleetAcceptance()
    later = items[-1].plan.stamp_ns + S
    assert h.plan_at("uav1", later, acc) is plan and h.plan_at("uav2", later, acc) is items[-1].plan
    path = tmp_path / "state.json"
    plan_store.save_plans(path, [plan_store.StoredPlan(s.plan, 300.0) for s in h.items])
    back = plan_store.load_fleet_plans(path, plan.uav_ids)
    assert [s.plan.stamp_ns for s in back] == [s.plan.stamp_ns for s in h.items]
    recovered = PlanHistory(back, "recovered")
    assert recovered.plan_at("uav3", later, acc).same_as(plan)
    assert recovered.plan_at("uav2", later, acc).same_as(items[-1].plan)


def test_rejoin_of_a_refused_named_plan_replans_that_uav_alone_from_the_plan_it_flies(case1_plan):
    from bcbs_ros.fleet.rejoin import rejoin_trigger
    problem, plan = case1_plan
    vehicle = problem.uavs[0].vehicle
    # A named plan B of uav2, refused by its follower: uav2 still flies the fleet plan.
    now = EPOCH_A + 8 * S
    b = plan_request(_named_req(problem, plan, now), problem.ids, plan, lambda uid, t: plan, lambda values: vehicle,
                     solve, SolverOptions, lambda: now).plan
    assert b is not None and b.uav_ids == ("uav2",)
    history = PlanHistory([Stored(plan), Stored(b)], "published")
    acceptance = FleetAcceptance()
    acceptance.observe("uav2", "plan_refused", b.stamp_ns, message="late")
    later = b.stamp_ns + 3 * S
    req = request(2, later + 2 * S, rejoin_trigger(b, later), later, _on_plan(plan, vehicle, later),
                  _values(problem), rejoin_target=b)
    out = plan_request(req, problem.ids, history.newest_plan, lambda uid, t: history.plan_at(uid, t, acceptance),
                       lambda values: vehicle, solve, SolverOptions, lambda: req.t0_ns - 1)
    assert out.answer is None, out.answer
    assert out.plan.uav_ids == ("uav2",) and out.stats["committed"] == "uav1,uav3"
    assert out.stats["start_states"] == "uav2 from plan"
    np.testing.assert_allclose(out.plan.control_points_of("uav2")[0],
                               plan.state_at("uav2", req.t0_ns, vehicle).position_m, atol=1e-6)
    np.testing.assert_allclose(out.plan.final_state("uav2").position_m, b.final_state("uav2").position_m, atol=1e-6)
