"""A trigger that names only some UAVs still gives a plan for the whole fleet.

The gap this closes: replanning only the named UAVs certifies separation among them, not
against the UAVs that keep flying their old plans. Here uav1 alone gets a new goal while
case 1 is flown; replanned alone (what the planner used to do) its new path passes
inside E_d of uav2 or uav3 on their old plans (91-121 m measured with E_d = 300 m;
computed below). The planner instead replans all three, uav2 and uav3 keeping their
goals, and certifies every pair.
"""
from dataclasses import replace

import numpy as np
from ros_fleet import PlanOdometry, Recorder, case1, goals_of

from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.problem import Problem
from bcbs_ros.core.solver import solve
from bcbs_ros.core.trajectory import BezierTrajectory

ERROR = 2
#: uav1's new goal: 3 km from the centre at azimuth 300 deg, flying on at heading 30 deg.
NEW_GOAL = np.array([1500.0, -2598.0, 4000.0])
NEW_GOAL_VELOCITY = 25.0 * np.array([np.cos(np.radians(30.0)), np.sin(np.radians(30.0)), 0.0])


def _min_pair_distance(plan, ids, samples=4001):
    """Smallest distance between any two of ``ids`` on ``plan``, sampled densely, m."""
    t = np.linspace(0.0, plan.duration_s, samples)
    pos = {u: BezierTrajectory(plan.control_points_of(u), plan.duration_s).sample(t)[0] for u in ids}
    return min(float(np.linalg.norm(pos[a] - pos[b], axis=1).min())
               for i, a in enumerate(ids) for b in ids[i + 1:])


def test_partial_trigger_replans_and_certifies_the_whole_fleet(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    PlanOdometry(probe, problem.uavs, rec.plans)
    # uav4 is commanded but never reports: it is left out (not flying, as far as the
    # planner knows), and says so.
    params = {"uav_ids": ids + ["uav4"], "separation_m": problem.separation_m, "start_delay_s": 8.0}
    goals, vels = goals_of(problem)
    with launch("planner", params) as planner:
        rec.wait_odometry()
        # No plan in force yet: a trigger for uav1 alone cannot be certified against
        # uav2 and uav3, which fly.
        rec.trigger(["uav1"], goals[:1], vels[:1])
        level, message, kv = rec.wait_answer(1)
        assert level == ERROR and kv["event"] == "trigger_refused", message
        assert "uav2, uav3 fly (fresh odometry) with no plan in force" in message, message
        assert "name every flying UAV" in message and "joint_names" in message

        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(2, 60.0)
        assert level == 0, message
        assert kv["left_out"] == "uav4" and "left out" in message
        plan_a = probe.wait_for(lambda: rec.plans, 30.0, "plan A")[-1]
        assert plan_a.uav_ids == tuple(ids)
        # uav1 alone gets a new goal, for an epoch about 10 s into plan A.
        probe.wait_for(lambda: probe.now_ns() >= plan_a.stamp_ns + 2_000_000_000, 30.0, "plan A flown")
        rec.trigger(["uav1"], NEW_GOAL[None], NEW_GOAL_VELOCITY[None])
        level, message, kv = rec.wait_answer(3, 60.0)
        assert level == 0, message
        plan_b = probe.wait_for(lambda: len(rec.plans) >= 2 and rec.plans, 30.0, "plan B")[-1]
        assert planner.alive()

    # The whole fleet, in uav_ids order; the unnamed keep plan A's final states exactly.
    assert plan_b.uav_ids == tuple(ids)
    assert (kv["named"], kv["kept_goals"], kv["uav_ids"]) == ("uav1", "uav2,uav3", "uav1,uav2,uav3"), kv
    assert "goals kept for uav2, uav3" in message
    for uid in ("uav2", "uav3"):
        p_a, v_a = plan_a.final_state(uid)
        p_b, v_b = plan_b.final_state(uid)
        np.testing.assert_allclose(p_b, p_a, atol=1e-6)
        np.testing.assert_allclose(v_b, v_a, atol=1e-6)
    p1, v1 = plan_b.final_state("uav1")
    np.testing.assert_allclose(p1, NEW_GOAL, atol=1e-6)
    np.testing.assert_allclose(v1, NEW_GOAL_VELOCITY, atol=1e-6)
    # Certified pairwise over all three, and the dense sample agrees.
    E_d = problem.separation_m
    assert float(kv["certified_min_separation_m"]) >= E_d, kv
    dense = _min_pair_distance(plan_b, ids)
    assert dense >= E_d, dense
    # What replanning uav1 alone would have given: a path that passes far inside E_d of
    # uav2 or uav3 flying plan A.
    tau = plan_a.time_into_plan_s(plan_b.stamp_ns)
    start_p, start_v, _ = BezierTrajectory(plan_a.control_points_of("uav1"), plan_a.duration_s).sample(tau)
    uav1 = problem.uavs[0]
    solo = solve(Problem(uavs=(replace(
        uav1, start=BoundaryState.from_position_velocity(start_p[0], start_v[0]),
        goal=BoundaryState.from_position_velocity(NEW_GOAL, NEW_GOAL_VELOCITY)),), separation_m=E_d))
    assert solo.success, solo.message
    t = np.linspace(0.0, min(solo.T_s, plan_a.duration_s - tau), 4001)
    p_solo = BezierTrajectory(solo.control_points[0], solo.T_s).sample(t)[0]
    alone = min(float(np.linalg.norm(
        p_solo - BezierTrajectory(plan_a.control_points_of(u), plan_a.duration_s).sample(t + tau)[0], axis=1).min())
        for u in ("uav2", "uav3"))
    print(f"partial trigger: fleet plan min pairwise distance {dense:.1f} m (certified "
          f"{float(kv['certified_min_separation_m']):.1f} m); uav1 replanned alone would pass {alone:.1f} m "
          f"from the others")
    assert alone < E_d, alone
