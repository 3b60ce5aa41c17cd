"""Bad triggers (issue 3, behaviour 3): an ERROR diagnostic naming the problem, no plan
published, the plan in force kept, and the planner answers the next valid trigger."""
import math

import numpy as np
from ros_fleet import Recorder, case1, fleet, goals_of, set_parameter

from bcbs_ros.ros import codec

ERROR = 2


def test_each_bad_trigger_is_refused_by_name_and_the_plan_in_force_stays(launch, probe):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    # uav4 is a UAV the planner commands but whose odometry never comes.
    with fleet(launch, problem, followers=False,
               planner_params={"uav_ids": ids + ["uav4"], "start_delay_s": 10.0}) as procs:
        rec.wait_odometry()
        goals, vels = goals_of(problem)
        rec.trigger(ids, goals, vels)
        assert rec.wait_answer(1)[0] == 0
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the first plan")[-1]
        stamp = f"{plan.stamp_ns * 1e-9:.9f}"

        def raw(ids_, g, v, frame="map"):
            msg = codec.encode_trigger(ids_, np.ones((len(ids_), 3)) * 1e4, np.ones((len(ids_), 3)))
            msg.header.frame_id = frame
            for k, (p, vv) in enumerate(zip(g, v)):
                t = msg.points[0].transforms[k].translation
                t.x, t.y, t.z = (float(c) for c in p)
                lin = msg.points[0].velocities[k].linear
                lin.x, lin.y, lin.z = (float(c) for c in vv)
            return msg

        nan_goals = goals.copy()
        nan_goals[1, 2] = math.nan
        fast = vels.copy()
        fast[2] *= 2.0  # 50 m/s, above v_max 32 m/s
        close = goals.copy()
        close[1] = close[0] + [100.0, 0.0, 0.0]
        short = raw(ids, goals, vels)
        short.points[0].velocities.pop()
        cases = [
            ("unknown id", raw(["uav1", "uav9"], goals[:2], vels[:2]), ["uav9", "unknown"]),
            ("NaN", raw(ids, nan_goals, vels), ["finite", "points[0].transforms[k].translation[1, 2]"]),
            ("mismatched lengths", short, ["points[0].velocities", "3"]),
            ("wrong frame", raw(ids, goals, vels, frame="odom"), ["header.frame_id", "odom"]),
            ("goal speed above v_max", raw(ids, goals, fast), ["invalid start or goal", "goal speed of uav3",
                                                               "50.00 m/s"]),
            ("goals closer than E_d", raw(ids, close, vels), ["invalid start or goal", "uav[uav1].goal.position_m",
                                                              "from uav[uav2] goal", "separation_m"]),
            ("missing odometry", raw(["uav1", "uav4"], goals[:2], vels[:2]), ["/uav4/odom", "no odometry"]),
        ]
        seq = 1
        for label, msg, words in cases:
            seq += 1
            rec.trigger_pub.publish(msg)
            level, message, kv = rec.wait_answer(seq)
            assert level == ERROR, (label, message)
            for w in words:
                assert w in message, (label, w, message)
            assert kv["plan_stamp"] == stamp, (label, kv)
        # Stale odometry: stop uav3's simulator and wait until the planner sees it stale.
        # Sim time at x1 from here, so that the restarted simulator below resumes close to
        # where uav3 was.
        set_parameter(probe, "sim_clock", "speedup", 1.0)
        procs["sim_uav3"].stop()
        probe.wait_for(lambda: rec.heartbeats and "uav3" not in rec.heartbeats[-1][2]["fresh_odometry"],
                       30.0, "uav3 odometry stale")
        seq += 1
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(seq)
        assert level == ERROR and "/uav3/odom" in message and "stale" in message, message
        assert kv["plan_stamp"] == stamp
        # A trigger that leaves uav3 out is refused too: uav3 flies the plan in force, so
        # the new plan must cover it, and the planner does not know where it is.
        seq += 1
        rec.trigger(ids[:2], goals[:2], vels[:2])
        level, message, kv = rec.wait_answer(seq)
        assert level == ERROR and "/uav3/odom" in message and "must cover it" in message, message
        assert kv["plan_stamp"] == stamp
        assert len(rec.plans) == 1  # nothing was published for any bad trigger
        # The planner still answers a valid trigger once uav3 reports again: the plan
        # covers all three, uav3 keeping its goal.
        last = rec.odom["uav3"][-1]
        v = last.velocity_mps
        restart = {"use_sim_time": True, "uav_id": "uav3", "initial_position_m": [float(c) for c in last.position_m],
                   "initial_speed_mps": float(np.linalg.norm(v)),
                   "initial_flight_path_angle_deg": math.degrees(math.atan2(v[2], math.hypot(v[0], v[1]))),
                   "initial_heading_deg": math.degrees(math.atan2(v[1], v[0])), "rate_hz": 10.0}
        with launch("sim_uav", restart, name="sim_uav3_again"):
            probe.wait_for(lambda: rec.heartbeats and "uav3" in rec.heartbeats[-1][2]["fresh_odometry"],
                           60.0, "uav3 odometry fresh again")
            seq += 1
            rec.trigger(ids[:2], goals[:2], vels[:2])
            level, message, kv = rec.wait_answer(seq)
            assert level == 0, message
            second = probe.wait_for(lambda: len(rec.plans) == 2 and rec.plans, 30.0, "the second plan")[-1]
            assert second.uav_ids == tuple(ids) and second.stamp_ns > plan.stamp_ns
            np.testing.assert_allclose(second.control_points_of("uav3")[-1], goals[2], atol=1e-6)
            assert kv["plan_stamp"] == f"{second.stamp_ns * 1e-9:.9f}"
            assert kv["kept_goals"] == "uav3" and kv["left_out"] == "uav4", kv
            assert kv["optimizer"] == "slsqp"
            # Quality mode at run time: the interior optimizer at degree 16, same request.
            assert set_parameter(probe, "planner", "optimizer", "interior").successful
            assert set_parameter(probe, "planner", "degree", 16).successful
            seq += 1
            rec.trigger(ids[:2], goals[:2], vels[:2])
            level, message, kv = rec.wait_answer(seq)
            assert level == 0 and kv["optimizer"] == "interior", (message, kv)
            third = probe.wait_for(lambda: len(rec.plans) == 3 and rec.plans, 30.0, "the degree-16 plan")[-1]
            assert third.control_points_of("uav1").shape == (17, 3)
            assert float(kv["certified_min_separation_m"]) >= 300.0
            assert procs["planner"].alive()
