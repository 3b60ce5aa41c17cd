"""Time on target over real DDS: a trigger with an arrival time gets a plan that ends then;
one the fleet cannot make is refused with the feasible range, and the plan in force stays."""
from ros_fleet import PlanOdometry, Recorder, case1, goals_of

from bcbs_ros.fleet.acceptance import stamp_ns_of
from bcbs_ros.ros import codec

OK, ERROR = 0, 2
S = 10**9
START_DELAY_S = 8.0


def _send(rec, ids, goals, vels, arrival_after_s):
    """Publish a trigger stamped now whose arrival is ``arrival_after_s`` after its stamp;
    returns the arrival, ROS time ns."""
    rec.wait_planner_listening()
    stamp = rec.probe.now_ns()
    arrival = stamp + int(arrival_after_s * S)
    rec.trigger_pub.publish(codec.encode_trigger(ids, goals, vels, stamp=stamp, arrival=arrival))
    return arrival


def test_arrival_time_gives_a_plan_ending_then_and_an_impossible_one_keeps_the_plan(launch, wall_probe):
    probe, problem = wall_probe, case1()
    goals, vels = goals_of(problem)
    ids = list(problem.ids)
    rec = Recorder(probe, ids, commands=False)
    PlanOdometry(probe, problem.uavs, rec.plans)
    with launch("planner", {"uav_ids": ids, "separation_m": problem.separation_m,
                            "start_delay_s": START_DELAY_S}) as planner:
        rec.wait_odometry()
        # Arrive 230 s after the stamp: T is that less the start delay and the wait for the epoch.
        arrival = _send(rec, ids, goals, vels, START_DELAY_S + 222.0)
        level, message, kv = rec.wait_answer(1, 90.0)
        assert level == OK and kv["event"] == "plan_published", message
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the on-time plan")[-1]
        assert abs(plan.end_ns - arrival) <= 1, (plan.end_ns, arrival)
        assert kv["arrival_time_s"] == f"{(arrival - plan.stamp_ns) / S:.3f}"
        assert 215.0 < plan.duration_s < 222.0

        # 100 s after the epoch: far below the minimum T (about 197.8 s for case 1).
        _send(rec, ids, goals, vels, START_DELAY_S + 100.0)
        level, message, kv = rec.wait_answer(2, 120.0)
        assert level == ERROR and kv["event"] == "trigger_refused", message
        assert kv["cause"] == "arrival_time_infeasible" and kv["field"] == "points[0].time_from_start"
        lo, hi = (float(v) for v in kv["feasible_range_s"].split(","))
        assert 150.0 < lo < hi and "below the minimum T" in message and message.endswith("plan in force kept")
        assert stamp_ns_of(kv["earliest_arrival"]) > stamp_ns_of(kv["plan_stamp"]) + int(150.0 * S)

        # An arrival before the epoch: refused, with when the fleet could arrive.
        _send(rec, ids, goals, vels, 1.0)
        level, message, kv = rec.wait_answer(3, 120.0)
        assert level == ERROR and kv["event"] == "trigger_refused" and "has passed" in message, message
        assert kv["cause"] == "arrival_time_passed" and kv["earliest_arrival"], kv

        # The plan in force is still the on-time plan, and the planner still runs.
        probe.wait_for(lambda: rec.heartbeats and rec.heartbeats[-1][2].get("busy") == "false", 30.0, "idle")
        assert rec.heartbeats[-1][2]["plan_stamp"] == f"{plan.stamp_ns * 1e-9:.9f}"
        assert len(rec.plans) == 1 and planner.alive()
