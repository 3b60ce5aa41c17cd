"""The follower against hand-made plans: takeover at the epoch, refusals, late joining."""
import numpy as np
from ros_fleet import Recorder, case1, fleet, goals_of
from trajectory_msgs.msg import MultiDOFJointTrajectory

from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.ros import codec, qos


def _plan(epoch_ns, start, velocity, T=60.0, lateral=(0.0, 0.0, 0.0)):
    """A cubic from ``start`` at ``velocity``, bending ``lateral`` metres sideways."""
    start, velocity, lateral = (np.asarray(x, float) for x in (start, velocity, lateral))
    P = np.array([start, start + velocity * T / 3, start + 2 * velocity * T / 3 + lateral,
                  start + velocity * T + lateral])
    return make_plan(epoch_ns, ("uav1",), [P], T)


def _on_curve(setpoints, plan, t_from_ns, t_to_ns):
    traj = BezierTrajectory(plan.control_points_of("uav1"), plan.duration_s)
    sps = [s for s in setpoints if t_from_ns <= s.stamp_ns < t_to_ns]
    assert sps, "no setpoints in the window"
    t = np.array([plan.time_into_plan_s(s.stamp_ns) for s in sps])
    p, _, _ = traj.sample(t)
    return float(np.max(np.linalg.norm(p - np.array([s.position_m for s in sps]), axis=1)))


def test_plan_takes_over_at_its_epoch_and_bad_plans_are_refused(launch, probe):
    problem = case1()
    one = problem.__class__(uavs=problem.uavs[:1], separation_m=problem.separation_m)
    rec = Recorder(probe, ["uav1"])
    plan_pub = probe.publisher("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN)
    with fleet(launch, one) as procs:
        follower = procs["follower_uav1"]
        probe.wait_for(lambda: rec.setpoints["uav1"] and rec.modes["uav1"] == ["hold"], 60.0, "holding")
        hold = rec.setpoints["uav1"][-1]
        epoch_a = hold.stamp_ns + 10_000_000_000
        start_a, _ = hold.extrapolate(epoch_a)
        plan_a = _plan(epoch_a, start_a, hold.velocity_mps, lateral=(300.0, 0.0, 50.0))
        plan_pub.publish(codec.plan_to_msg(plan_a))
        probe.wait_for(lambda: "plan" in rec.modes["uav1"], 60.0, "mode plan")
        rec.wait_sim_time(epoch_a + 5_000_000_000, 60.0)
        # Hold until the epoch (straight line from the first odometry), plan A after it.
        before = [s for s in rec.setpoints["uav1"] if s.stamp_ns < epoch_a]
        assert max(np.linalg.norm(s.position_m - hold.extrapolate(s.stamp_ns)[0]) for s in before) < 1e-6
        assert _on_curve(rec.setpoints["uav1"], plan_a, epoch_a, epoch_a + 5_000_000_000) < 1e-6

        def refused(n):
            return follower.output().count("plan refused") >= n

        bad_frame = codec.plan_to_msg(_plan(epoch_a + 20_000_000_000, start_a, hold.velocity_mps))
        bad_frame.header.frame_id = "base_link"
        nan_msg = codec.plan_to_msg(_plan(epoch_a + 20_000_000_000, start_a, hold.velocity_mps))
        nan_msg.points[2].transforms[0].translation.x = float("nan")
        older = codec.plan_to_msg(_plan(epoch_a - 1_000_000_000, start_a, hold.velocity_mps))
        bad_times = codec.plan_to_msg(_plan(epoch_a + 20_000_000_000, start_a, hold.velocity_mps))
        bad_times.points[1].time_from_start = codec.seconds_to_duration(1.0)
        reasons = ["header.frame_id", "must be finite", "older than the plan held", "points[1].time_from_start"]
        for n, (msg, reason) in enumerate(zip([bad_frame, nan_msg, older, bad_times], reasons), start=1):
            plan_pub.publish(msg)
            probe.wait_for(lambda: refused(n), 30.0, f"refusal {n}")
            assert reason in follower.output().split("plan refused")[n], reason
        # Plan C, newer, takes over at its epoch; plan A is flown until then.
        t_now = rec.sim_time()
        epoch_c = t_now + 5_000_000_000
        traj_a = BezierTrajectory(plan_a.control_points_of("uav1"), plan_a.duration_s)
        p_c, v_c, _ = traj_a.sample(plan_a.time_into_plan_s(epoch_c))
        plan_c = _plan(epoch_c, p_c[0], v_c[0], lateral=(-200.0, 100.0, 0.0))
        plan_pub.publish(codec.plan_to_msg(plan_c))
        rec.wait_sim_time(epoch_c + 5_000_000_000, 60.0)
        assert _on_curve(rec.setpoints["uav1"], plan_a, epoch_a, epoch_c) < 1e-6
        assert _on_curve(rec.setpoints["uav1"], plan_c, epoch_c, epoch_c + 5_000_000_000) < 1e-6
        assert rec.switch_jump("uav1", epoch_c) < 1.0
        assert follower.alive()


def test_follower_started_after_the_plan_receives_it(launch, probe):
    problem = case1()
    one = problem.__class__(uavs=problem.uavs[:1], separation_m=problem.separation_m)
    rec = Recorder(probe, ["uav1"])
    with fleet(launch, one, followers=False, planner_params={"start_delay_s": 10.0}):
        rec.wait_odometry()
        goals, vels = goals_of(one)
        rec.trigger(["uav1"], goals, vels)
        assert rec.wait_answer(1)[0] == 0
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the plan")[-1]
        rec.wait_sim_time(plan.stamp_ns + 5_000_000_000, 60.0)
        with launch("follower", {"use_sim_time": True, "uav_id": "uav1", "rate_hz": 5.0},
                    name="late_follower") as late:
            probe.wait_for(lambda: "plan" in rec.modes["uav1"], 60.0, "the late follower in mode plan")
            # It may hold for a tick or two before the plan reaches it; then it flies the plan.
            t = rec.sim_time() + 1_000_000_000
            rec.wait_sim_time(t + 2_000_000_000, 30.0)
            assert _on_curve(rec.setpoints["uav1"], plan, t, t + 2_000_000_000) < 1e-6
            assert "plan accepted" in late.output()
