"""Per-UAV nodes under namespaces (issue 17, item 2), and world frames other than ``map``
(item 3): every node its own process, real DDS."""
import contextlib
import sys

import numpy as np
import pytest
from ros_fleet import Recorder, StraightOdometry, case1, fleet, goals_of

from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from trajectory_msgs.msg import MultiDOFJointTrajectory

from bcbs_ros import demo
from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.ros import codec, qos


def _fqns(probe):
    """Fully qualified names of the graph's nodes, one entry per node (duplicates kept)."""
    return [ns.rstrip("/") + "/" + name for name, ns in probe.node.get_node_names_and_namespaces()]


def _accepted(probe, uid):
    return [kv for msg in probe.messages.get("/diagnostics", []) for u, _, _, kv in codec.follower_statuses(msg)
            if u == uid and kv["event"] == "plan_accepted"]


def test_fleet_started_only_with_namespaces_flies_the_plan_with_unique_node_names(launch, probe):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids)  # /uavN/odom and /uavN/command/*: the names the namespaces give
    probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    with fleet(launch, problem, namespaced=True, recorder=rec):
        expected = {f"/{u}/{node}" for u in ids for node in ("follower", "sim_uav")}
        probe.wait_for(lambda: expected <= set(_fqns(probe)), 60.0, f"nodes {sorted(expected)}")
        rec.wait_odometry()
        positions, velocities = goals_of(problem)
        rec.trigger(ids, positions, velocities)
        assert rec.wait_answer(1)[0] == 0
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the plan")[-1]
        for uid in ids:
            kv = probe.wait_for(lambda: _accepted(probe, uid), 30.0, f"{uid} accepting the plan")[-1]
            assert kv["plan_stamp"] == f"{plan.stamp_ns * 1e-9:.9f}"
        window = (plan.stamp_ns + 2_000_000_000, plan.stamp_ns + 8_000_000_000)
        rec.wait_sim_time(window[1], 120.0)
        fqns = _fqns(probe)
        assert len(fqns) == len(set(fqns)), fqns
        for uid in ids:
            assert "plan" in rec.modes[uid]
            # Its own row of the plan, on /uavN/command/trajectory ...
            traj = BezierTrajectory(plan.control_points_of(uid), plan.duration_s)
            sps = [s for s in rec.setpoints[uid] if window[0] <= s.stamp_ns < window[1]]
            assert sps, uid
            p, _, _ = traj.sample(np.array([plan.time_into_plan_s(s.stamp_ns) for s in sps]))
            assert np.max(np.linalg.norm(p - [s.position_m for s in sps], axis=1)) < 1e-6
            # ... flown by the simulator in /uavN, whose odometry follows it.
            assert rec.tracking_error(uid, *window) < 5.0, uid


class _HarnessChildren:
    """bcbs-demo's Children for its own start-up code, each command run by the harness."""

    def __init__(self, launch, stack):
        self.launch, self.stack = launch, stack

    def run(self, label, cmd):
        self.stack.enter_context(self.launch(cmd=cmd, label=label))


def test_the_fleet_as_bcbs_demo_starts_it_gives_each_uav_its_own_names_and_topics(launch, probe, tmp_path):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    expected = {"/sim_clock", "/planner", *(f"/{u}/{node}" for u in ids for node in ("sim_uav", "follower"))}
    with contextlib.ExitStack() as stack:
        demo._start_nodes(_HarnessChildren(launch, stack), problem, tmp_path, bag=False)
        probe.wait_for(lambda: expected <= set(_fqns(probe)), 60.0, f"nodes {sorted(expected)}")
        fqns = _fqns(probe)
        assert len(fqns) == len(set(fqns)), fqns
        for uid in ids:
            for topic in ("command/trajectory", "command/feedforward", "command/mode"):  # its follower's
                probe.wait_for(lambda: probe.node.count_publishers(f"/{uid}/{topic}") == 1, 30.0, f"/{uid}/{topic}")
            probe.wait_for(lambda: probe.node.count_publishers(f"/{uid}/odom") == 1, 30.0, f"/{uid}/odom")
            # Read by its follower and the planner, which keeps its absolute /<id>/odom.
            probe.wait_for(lambda: probe.node.count_subscribers(f"/{uid}/odom") == 2, 30.0, f"/{uid}/odom readers")
        assert probe.node.count_subscribers("/fleet/replan") == 1 and probe.node.count_publishers("/fleet/plan") == 1


def test_without_a_namespace_the_uav_id_places_the_node_and_remaps_apply(launch, probe):
    follower_topics = ("command/trajectory", "command/feedforward", "command/mode")
    with launch("follower", {"uav_id": "uav2"}, label="follower_plain"), \
            launch("follower", {"uav_id": "uav3"}, label="follower_uav3"), \
            launch("sim_uav", {}, namespace="/uav4"), \
            launch(cmd=[sys.executable, "-m", "bcbs_ros.ros.follower", "--ros-args", "-r", "odom:=/mocap/uav5"],
                   params={"uav_id": "uav5"}, label="follower_remapped"):
        expected = {"/uav2/follower", "/uav3/follower", "/uav4/sim_uav", "/uav5/follower"}
        probe.wait_for(lambda: expected <= set(_fqns(probe)), 60.0, f"nodes {sorted(expected)}")
        for uid in ("uav2", "uav3"):
            for topic in follower_topics:
                probe.wait_for(lambda: probe.node.count_publishers(f"/{uid}/{topic}") == 1, 30.0, f"/{uid}/{topic}")
            assert probe.node.count_subscribers(f"/{uid}/odom") == 1
        probe.wait_for(lambda: probe.node.count_publishers("/uav4/odom") == 1, 30.0, "/uav4/odom")
        assert probe.node.count_subscribers("/uav4/command/trajectory") == 1
        probe.wait_for(lambda: probe.node.count_subscribers("/mocap/uav5") == 1, 30.0, "the remapped odometry")
        assert probe.node.count_subscribers("/uav5/odom") == 0
        assert probe.node.count_publishers("/uav5/command/trajectory") == 1


@pytest.mark.parametrize("node", ["follower", "sim_uav"])
def test_a_uav_id_other_than_the_namespace_is_refused_naming_both(launch, node):
    with launch(node, {"uav_id": "uav3"}, namespace="/fleet/uav2", expect_exit=2) as proc:
        proc.popen.wait(timeout=60)
    assert proc.popen.returncode == 2, proc.output()
    for word in ("uav_id", "uav3", "/fleet/uav2", "'uav2'"):
        assert word in proc.output(), (word, proc.output())


def _odometry(stamp_ns, frame):
    state = (0.0, 0.0, 3000.0, 25.0, 0.0, 0.0)  # east at 25 m/s
    return codec.encode_odometry(stamp_ns, "uav1", state, frame=frame)


def test_a_follower_in_world_frame_odom_takes_odom_inputs_and_refuses_map(launch, wall_probe):
    probe = wall_probe
    setpoints = probe.record("/uav1/command/trajectory", MultiDOFJointTrajectory, qos.COMMAND)
    statuses = probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
    odom_pub = probe.publisher("/uav1/odom", Odometry, qos.ODOMETRY)
    plan_pub = probe.publisher("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN)
    with launch("follower", {"uav_id": "uav1", "world_frame": "odom", "rate_hz": 10.0}) as follower:
        probe.wait_for(lambda: odom_pub.get_subscription_count() >= 1 and plan_pub.get_subscription_count() >= 1,
                       60.0, "the follower's subscriptions")
        probe.wait_for(lambda: statuses, 30.0, "a follower heartbeat")  # its /diagnostics writer matched
        odom_pub.publish(_odometry(probe.now_ns(), "map"))
        probe.wait_for(lambda: "header.frame_id = 'map': must be 'odom'" in follower.output(), 30.0,
                       "the map odometry refused")
        assert not setpoints
        # Odometry in odom: it holds straight flight from it, setpoints stamped odom.
        probe.wait_for(lambda: (odom_pub.publish(_odometry(probe.now_ns(), "odom")), setpoints)[1], 30.0,
                       "setpoints from odom odometry")
        assert setpoints[-1].header.frame_id == "odom"
        hold = codec.decode_setpoint(setpoints[-1], frame="odom")
        epoch = hold.stamp_ns + 3_000_000_000
        start, _ = hold.extrapolate(epoch)
        P = np.array([start + hold.velocity_mps * 60.0 * k / 3 for k in range(4)])
        plan = make_plan(epoch, ("uav1",), [P], 60.0)
        in_map = codec.plan_to_msg(make_plan(epoch - 1_000_000_000, ("uav1",), [P], 60.0))
        plan_pub.publish(in_map)
        probe.wait_for(lambda: "plan refused: header.frame_id = 'map': must be 'odom'" in follower.output(), 30.0,
                       "the map plan refused")
        plan_pub.publish(codec.plan_to_msg(plan, frame="odom"))
        probe.wait_for(lambda: _accepted(probe, "uav1"), 30.0, "the odom plan accepted")
        probe.wait_for(lambda: codec.decode_setpoint(setpoints[-1], frame="odom").stamp_ns > epoch, 30.0,
                       "a setpoint past the epoch")
        assert {m.header.frame_id for m in setpoints} == {"odom"}


def test_a_planner_in_world_frame_odom_plans_in_odom_and_refuses_a_map_trigger(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False, frame="odom")  # its plans decode in odom only
    StraightOdometry(probe, problem.uavs, moving=False, frame="odom")
    goals, vels = goals_of(problem)
    with launch("planner", {"uav_ids": ids, "separation_m": problem.separation_m, "world_frame": "odom"}):
        rec.wait_odometry()
        rec.trigger(ids, goals, vels, frame="map")
        level, message, _ = rec.wait_answer(1)
        assert level == 2 and "header.frame_id = 'map': must be 'odom'" in message, message
        rec.trigger(ids, goals, vels, frame="odom")
        level, message, kv = rec.wait_answer(2)
        assert level == 0, message
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the plan in odom")[-1]
        assert f"{plan.stamp_ns * 1e-9:.9f}" == kv["plan_stamp"] and not rec.bad_plans


@pytest.mark.parametrize("node", ["planner", "follower", "sim_uav"])
def test_a_world_frame_that_is_not_a_frame_id_is_refused(launch, node):
    with launch(node, {"world_frame": "/map"}, expect_exit=2) as proc:
        proc.popen.wait(timeout=60)
    assert proc.popen.returncode == 2, proc.output()
    assert "world_frame" in proc.output() and "/map" in proc.output(), proc.output()
