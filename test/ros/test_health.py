"""Health on /diagnostics (issue 5, item 4).

- A follower's heartbeat (``bcbs_follower/<uav_id>``) through its life: WARN with no
  odometry and no plan, WARN holding straight flight, WARN holding with a plan accepted
  for later (``pending_plan_stamp``), OK flying it (``plan_stamp``, ``time_into_plan_s``,
  ``T_s``), WARN loitering past T.
- The planner's heartbeat is WARN, naming the UAV and its age, while a UAV's odometry is
  older than ``max_odom_age_s``, and OK again once it reports.
"""
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_fleet import Recorder, StraightOdometry, case1
from trajectory_msgs.msg import MultiDOFJointTrajectory

from bcbs_ros.core.plan import make_plan
from bcbs_ros.ros import codec, qos

OK, WARN = 0, 1


class Heartbeats:
    """Heartbeat statuses of one status name: (level, message, kv, header stamp ns)."""

    def __init__(self, probe, name):
        self.name = name
        self.items = []
        probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS, self._on)

    def _on(self, msg):
        for st in msg.status:
            kv = {v.key: v.value for v in st.values}
            if st.name == self.name and kv.get("event") == "heartbeat":
                self.items.append((codec.status_level(st), st.message, kv, codec.time_to_ns(msg.header.stamp)))

    def wait(self, probe, predicate, what, timeout=30.0):
        start = len(self.items)
        return probe.wait_for(lambda: [h for h in self.items[start:] if predicate(h)], timeout, what)[0]


def test_follower_heartbeat_reports_hold_plan_and_loiter(launch, wall_probe):
    probe = wall_probe
    uav = case1().uavs[0]
    uid = uav.id
    setpoints = []
    probe.record(f"/{uid}/command/trajectory", MultiDOFJointTrajectory, qos.COMMAND,
                 lambda m: setpoints.append(codec.decode_setpoint(m)))
    beats = Heartbeats(probe, f"bcbs_follower/{uid}")
    plan_pub = probe.publisher("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN)
    with launch("follower", {"uav_id": uid, "rate_hz": 20.0}) as follower:
        level, message, kv, _ = beats.wait(probe, lambda h: True, "the first heartbeat")
        assert level == WARN and "no odometry" in message and kv["plan_stamp"] == "", (message, kv)

        odometry = StraightOdometry(probe, [uav])
        level, message, kv, _ = beats.wait(probe, lambda h: h[2]["mode"] == "hold", "holding")
        assert level == WARN and message.startswith("no plan: holding straight flight"), message
        assert kv["plan_stamp"] == kv["time_into_plan_s"] == kv["pending_plan_stamp"] == ""

        # A straight 4 s plan from where the hold will be, 3 s from now, then the loiter.
        hold = probe.wait_for(lambda: setpoints, 30.0, "a hold setpoint")[-1]
        epoch = probe.now_ns() + 3_000_000_000
        start, _ = hold.extrapolate(epoch)
        T = 4.0
        P = np.array([start + hold.velocity_mps * T * j / 3 for j in range(4)])
        plan = make_plan(epoch, (uid,), [P], T)
        plan_pub.publish(codec.plan_to_msg(plan))
        stamp = f"{plan.stamp_ns * 1e-9:.9f}"
        level, message, kv, _ = beats.wait(probe, lambda h: h[2]["pending_plan_stamp"] == stamp,
                                           "the accepted plan pending")
        assert level == WARN and "accepted, takes over then" in message and kv["mode"] == "hold", message

        level, message, kv, t_ns = beats.wait(probe, lambda h: h[2]["mode"] == "plan", "flying the plan")
        assert level == OK and message == "flying the plan", message
        assert kv["plan_stamp"] == stamp and kv["pending_plan_stamp"] == "" and kv["T_s"] == "4.000", kv
        into = float(kv["time_into_plan_s"])
        assert 0.0 <= into <= T and abs(into - (t_ns - epoch) * 1e-9) < 1e-3, (into, t_ns)

        level, message, kv, t_ns = beats.wait(probe, lambda h: h[2]["mode"] == "loiter", "loitering")
        assert level == WARN and "past the plan's T" in message and "loitering" in message, message
        assert kv["plan_stamp"] == stamp and float(kv["time_into_plan_s"]) > T, kv
        assert abs(float(kv["time_into_plan_s"]) - (t_ns - epoch) * 1e-9) < 1e-3
        odometry.close()
        assert follower.alive()


def test_planner_heartbeat_warns_of_stale_odometry(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    beats = Heartbeats(probe, codec.PLANNER_STATUS_NAME)
    with launch("planner", {"uav_ids": ids, "max_odom_age_s": 0.5}) as planner:
        level, message, kv, _ = beats.wait(probe, lambda h: True, "the first heartbeat")
        assert level == WARN and "uav1 none" in kv["stale_odometry"] and "missing" in message, (message, kv)

        odometry = StraightOdometry(probe, problem.uavs)
        rec.wait_odometry()
        level, message, kv, _ = beats.wait(probe, lambda h: h[2]["fresh_odometry"] == "uav1,uav2,uav3",
                                           "every UAV fresh")
        assert level == OK and kv["stale_odometry"] == "", (message, kv)

        odometry.silence("uav2")
        level, message, kv, _ = beats.wait(probe, lambda h: "uav2" in h[2]["stale_odometry"], "uav2 stale")
        assert level == WARN and kv["fresh_odometry"] == "uav1,uav3", kv
        assert "uav2" in message and "max_odom_age_s = 0.5 s" in message, message
        age = float(kv["stale_odometry"].split()[1])
        assert age > 0.5, kv

        odometry.resume("uav2")
        level, message, kv, _ = beats.wait(probe, lambda h: h[2]["stale_odometry"] == "", "uav2 fresh again")
        assert level == OK and kv["fresh_odometry"] == "uav1,uav2,uav3", kv
        odometry.close()
        assert planner.alive()


class EarlySimOdometry(StraightOdometry):
    """Odometry stamped 0.2 s, as a simulator's first samples are: younger than
    max_odom_age_s even against a clock still at 0."""

    def publish(self):
        for uid, u in self.uavs.items():
            s = u.start
            self._pubs[uid].publish(codec.encode_odometry(
                200_000_000, uid, [*s.position, s.speed_mps, s.flight_path_angle_rad, s.heading_rad]))


@pytest.mark.parametrize("stamps", ["wall", "early_sim"])
def test_planner_without_ros_time_refuses_to_plan(launch, wall_probe, stamps):
    """Under use_sim_time with no /clock, ROS time is 0: the planner's heartbeat calls
    every UAV's odometry stale (no ROS time yet), and it refuses a trigger rather than
    plan from t = 0 (a restarted planner whose /clock had not arrived once published a
    plan whose epoch was 38 s in the past). Regression guard for ``early_sim``: odometry
    stamped 0.2 s used to count as fresh against a clock at 0, and the fault report's
    mission driver, waiting for fresh odometry, sent a trigger the planner refused (20 %
    loss: the planner's /clock reader matched seconds after its odometry readers)."""
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    beats = Heartbeats(probe, codec.PLANNER_STATUS_NAME)
    odometry = (StraightOdometry if stamps == "wall" else EarlySimOdometry)(probe, problem.uavs)
    with launch("planner", {"uav_ids": ids, "use_sim_time": True}) as planner:
        rec.wait_planner_listening()
        # Every UAV's odometry received, none of it fresh without a clock.
        level, message, kv, _ = beats.wait(probe, lambda h: "none" not in h[2]["stale_odometry"],
                                           "odometry of every UAV")
        assert level == WARN and kv["fresh_odometry"] == "", kv
        assert all(f"{u} (no ROS time yet: no /clock received)" in kv["stale_odometry"] for u in ids), kv
        goals = np.array([u.goal.position for u in problem.uavs])
        vels = np.array([u.goal.velocity for u in problem.uavs])
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(1)
        assert level == 2 and "the clock has not started" in message, message
        assert not rec.plans and planner.alive()
    odometry.close()
