"""Plan delivery rules of the planner (msg_schemas/README.md, "/fleet/plan"):

1. Every plan's epoch is later than every earlier plan's, even for two triggers at one
   ROS time (a stalled or coarse ``/clock``): a follower refuses a plan with the stamp of
   the one it holds and other content, so two plans with one epoch would split the
   planner (which takes the second for the plan in force) from the fleet.
2. Until every ``/fleet/plan`` reader has acknowledged the newest plan, the planner sends
   the same message again every ``plan_repeat_period_s``; it stops once they have. A
   stopped follower process (SIGSTOP) cannot acknowledge: the plan is repeated, each
   repeat identical to the plan, and the repeats stop after the follower resumes, which
   then accepts the plan once and ignores the copies.
"""
import signal
import time

import numpy as np
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock as ClockMsg
from ros_fleet import Recorder, StraightOdometry, case1, goals_of

from bcbs_ros.ros import codec, qos

#: Wall seconds the planner keeps repeating an unacknowledged plan here, and the bound on
#: the last copy after the follower resumed: generous for a loaded machine, and far below
#: REPEAT_FOR_S, so that only the acknowledgement can have stopped the repeats.
REPEAT_FOR_S = 180.0
ACK_BOUND_S = 60.0
#: No copy for this long counts as stopped (the repeat period is 0.1 s), s.
QUIET_S = 2.0

#: The frozen ROS time of test 1, s.
FROZEN_S = 100.0


def _follower_statuses(probe, uid):
    """[(key-values, message)] of follower ``uid``'s statuses on /diagnostics, in order."""
    return [({v.key: v.value for v in st.values}, st.message)
            for msg in list(probe.messages.get("/diagnostics", [])) for st in msg.status
            if st.name == f"bcbs_follower/{uid}"]


def _follower_events(probe, uid):
    """[(event, plan_stamp, message)] of follower ``uid``'s statuses other than heartbeats."""
    return [(kv.get("event"), kv.get("plan_stamp"), message) for kv, message in _follower_statuses(probe, uid)
            if kv.get("event") != "heartbeat"]


def _follower_heartbeats(probe, uid) -> int:
    """How many heartbeats of follower ``uid`` the probe has heard."""
    return sum(kv.get("event") == "heartbeat" for kv, _ in _follower_statuses(probe, uid))


def _follower_heartbeat_heard(probe, uid):
    return _follower_heartbeats(probe, uid) > 0


def _plan_messages(probe):
    """Every /fleet/plan message the probe received, decoded, copies included."""
    return [codec.decode_plan(m) for m in list(probe.messages.get("/fleet/plan", []))]


def _planner_repeats(rec):
    return int(rec.heartbeats[-1][2].get("plan_repeats") or 0) if rec.heartbeats else 0


def test_two_triggers_at_one_ros_time_get_distinct_increasing_epochs(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    frozen_ns = int(FROZEN_S * 1e9)
    clock_pub = probe.publisher("/clock", ClockMsg, qos.CLOCK)
    odom_pubs = {u.id: probe.publisher(f"/{u.id}/odom", Odometry, qos.ODOMETRY) for u in problem.uavs}

    def tick():  # the clock stands still, and so does every UAV's odometry stamp
        clock_pub.publish(ClockMsg(clock=codec.ns_to_time(frozen_ns)))
        for u in problem.uavs:
            s = u.start
            odom_pubs[u.id].publish(codec.encode_odometry(
                frozen_ns, u.id, [*s.position, s.speed_mps, s.flight_path_angle_rad, s.heading_rad]))
    timer = probe.node.create_timer(0.05, tick)
    goals, vels = goals_of(problem)
    swapped_g, swapped_v = goals.copy(), vels.copy()
    swapped_g[[1, 2]], swapped_v[[1, 2]] = goals[[2, 1]], vels[[2, 1]]
    params = {"use_sim_time": True, "uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 5.0}
    with launch("planner", params), \
            launch("follower", {"use_sim_time": True, "uav_id": "uav2", "rate_hz": 5.0}, name="follower_uav2"):
        rec.wait_odometry()
        probe.wait_for(lambda: probe.node.count_subscribers("/fleet/plan") >= 2, 60.0, "the follower subscribed")
        # Its acceptances are read from /diagnostics (volatile): wait until a heartbeat of
        # it has reached the probe, or a loaded machine can match that link after both plans.
        probe.wait_for(lambda: _follower_heartbeat_heard(probe, "uav2"), 60.0, "a heartbeat of the follower")
        stamps = []
        for k, (g, v) in enumerate(((goals, vels), (swapped_g, swapped_v)), start=1):
            rec.trigger(ids, g, v)
            level, message, kv = rec.wait_answer(k, 60.0)
            assert level == 0 and kv["event"] == "plan_published", message
            stamps.append(kv["plan_stamp"])
        t1, t2 = (int(round(float(s) * 1e9)) for s in stamps)
        # Both triggers came at ROS time 100 s: epoch 105 s, then 1 ms later.
        assert t1 == frozen_ns + 5_000_000_000
        assert t2 == t1 + 1_000_000, stamps
        # The follower took both: the second is newer, not a clash with the first.
        events = probe.wait_for(lambda: [e for e in _follower_events(probe, "uav2") if e[0] == "plan_accepted"]
                                if len([e for e in _follower_events(probe, "uav2") if e[0] == "plan_accepted"]) >= 2
                                else None, 30.0, "the follower's two acceptances")
        assert [e[1] for e in events] == stamps, events
        assert not [e for e in _follower_events(probe, "uav2") if e[0] == "plan_refused"]
    timer.cancel()


def test_plan_repeated_until_every_reader_acknowledged(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    StraightOdometry(probe, problem.uavs, moving=False)
    goals, vels = goals_of(problem)
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 8.0,
              "plan_repeat_period_s": 0.1, "plan_repeat_for_s": REPEAT_FOR_S}
    with launch("planner", params), \
            launch("follower", {"uav_id": "uav1", "rate_hz": 5.0}, name="follower_uav1") as follower:
        rec.wait_odometry()
        probe.wait_for(lambda: probe.node.count_subscribers("/fleet/plan") >= 2, 60.0, "the follower subscribed")
        probe.wait_for(lambda: any(st.name == "bcbs_follower/uav1" for m in probe.messages.get("/diagnostics", [])
                                   for st in m.status), 30.0, "the follower's heartbeat")
        follower.popen.send_signal(signal.SIGSTOP)
        try:
            time.sleep(0.5)
            rec.trigger(ids, goals, vels)
            level, message, kv = rec.wait_answer(1, 60.0)
            assert level == 0, message
            # The stopped follower cannot acknowledge: the same plan again and again.
            probe.wait_for(lambda: len(_plan_messages(probe)) >= 6, 30.0, "repeats of the plan")
            plans = _plan_messages(probe)
            first = plans[0]
            assert f"{first.stamp_ns * 1e-9:.9f}" == kv["plan_stamp"]
            for p in plans[1:]:
                assert p.stamp_ns == first.stamp_ns and p.uav_ids == first.uav_ids
                assert p.duration_s == first.duration_s and np.array_equal(p.control_points, first.control_points)
            probe.wait_for(lambda: _planner_repeats(rec) >= 3, 10.0, "plan_repeats in the heartbeat")
        finally:
            follower.popen.send_signal(signal.SIGCONT)
        # Resumed, it acknowledges: the repeats stop (no new copy for QUIET_S), long before
        # plan_repeat_for_s would have stopped them without an acknowledgement.
        resumed = time.monotonic()
        quiet = {"n": len(_plan_messages(probe)), "since": resumed}

        def repeats_stopped():
            n = len(_plan_messages(probe))
            if n != quiet["n"]:
                quiet.update(n=n, since=time.monotonic())
            return time.monotonic() - quiet["since"] >= QUIET_S
        probe.wait_for(repeats_stopped, ACK_BOUND_S + QUIET_S, "the repeats to stop after the follower resumed")
        assert quiet["since"] - resumed < ACK_BOUND_S, quiet
        # ... and it accepted the plan exactly once, whatever number of copies reached it.
        probe.wait_for(lambda: [e for e in _follower_events(probe, "uav1") if e[0] == "plan_accepted"],
                       30.0, "the follower's acceptance")
        # The repeats have stopped; a heartbeat sent after this point follows every copy the
        # follower handled, so any second acceptance would be on /diagnostics before it.
        beats = _follower_heartbeats(probe, "uav1")
        probe.wait_for(lambda: _follower_heartbeats(probe, "uav1") > beats, 30.0, "the follower's next heartbeat")
        accepted = [e for e in _follower_events(probe, "uav1") if e[0] == "plan_accepted"]
        assert [e[1] for e in accepted] == [kv["plan_stamp"]], accepted
        assert not [e for e in _follower_events(probe, "uav1") if e[0] == "plan_refused"]
        print(f"{len(_plan_messages(probe)) - 1} copies of the plan received; heartbeat plan_repeats "
              f"{_planner_repeats(rec)}")
