"""``/fleet/plan_markers`` reaches a reader that starts late with RViz's default QoS.

RViz's MarkerArray display subscribes reliable, volatile, depth 10 unless told otherwise:
the latched sample never reaches it. The planner re-publishes the newest array every
second: such a reader, created after the plan was published, still draws it (the curves
of the plan on /fleet/plan, as BezierTrajectory samples them), and so does a
transient-local reader (the profile serves both). After a second plan, the first array
that reader gets of it starts with DELETEALL. A planner that recovers its plan from its
state file draws it for such a reader too, without a trigger, and after a named replan each
UAV from the plan it flies. Planner alone, on wall time.
"""
import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros_fleet import Recorder, StraightOdometry, case1, goals_of
from visualization_msgs.msg import Marker, MarkerArray

from bcbs_ros.core.plan import make_plan
from bcbs_ros.ros import plan_store, qos
from bcbs_ros.ros.markers import LOITER_NAMESPACE, PLAN_NAMESPACE

#: A MarkerArray display's subscription when its QoS is left alone.
RVIZ_DEFAULT = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
#: Wall bound on a late reader's first array, s: several re-publication periods and DDS
#: discovery on a loaded 2-core machine.
LATE_READER_BOUND_S = 30.0
#: The planner's start_delay_s: the epochs do not matter here, and a solve on a loaded
#: machine must not outlast it (the plan would be refused).
START_DELAY_S = 60.0


def _curves(array):
    return [m for m in array.markers if m.ns == PLAN_NAMESPACE]


def _draws(array, plan) -> bool:
    """Whether ``array``'s curves are ``plan``'s (1e-9 m), sampled by its trajectories."""
    curves = _curves(array)
    if [m.text for m in curves] != list(plan.uav_ids):
        return False
    for m in curves:
        xyz = np.array([[p.x, p.y, p.z] for p in m.points])
        t = np.linspace(0.0, plan.duration_s, len(xyz))
        want = plan.trajectory_of(m.text).sample(t)[0]
        if not np.allclose(xyz, want, rtol=0.0, atol=1e-9):
            return False
    return True


def test_a_late_default_qos_reader_gets_the_markers_and_deleteall_heads_a_new_plan(launch, wall_probe):
    probe, problem = wall_probe, case1()
    rec = Recorder(probe, [u.id for u in problem.uavs], commands=False)
    StraightOdometry(probe, problem.uavs, moving=False)
    ids = list(rec.ids)
    # The second trigger sends uav2 and uav3 to each other's goals: other curves.
    goals, vels = goals_of(problem)
    order = [0, 2, 1]
    with launch("planner", {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": START_DELAY_S}):
        rec.wait_odometry()
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(1, 60.0)
        assert level == 0 and kv["event"] == "plan_published", message
        first = probe.wait_for(lambda: rec.plans, 30.0, "the first plan")[0]
        # Only now the readers: one as RViz subscribes by default, one transient-local.
        late = probe.record("/fleet/plan_markers", MarkerArray, RVIZ_DEFAULT)
        arrays = probe.wait_for(lambda: late[:1], LATE_READER_BOUND_S, "markers at the late default-QoS reader")
        assert _draws(arrays[0], first)
        assert arrays[0].markers[0].action == Marker.DELETEALL
        assert [m.id for m in arrays[0].markers if m.ns == LOITER_NAMESPACE] == [0, 1, 2]
        latched = []
        probe.node.create_subscription(MarkerArray, "/fleet/plan_markers", latched.append, qos.MARKERS)
        probe.wait_for(lambda: latched, LATE_READER_BOUND_S, "markers at a late transient-local reader")
        assert _draws(latched[0], first)
        # Re-published, not only sent once: a second array of the same plan.
        probe.wait_for(lambda: len(late) >= 2, LATE_READER_BOUND_S, "a re-publication")
        assert _draws(late[1], first)

        rec.trigger(ids, goals[order], vels[order])
        level, message, kv = rec.wait_answer(2, 60.0)
        assert level == 0 and kv["event"] == "plan_published", message
        second = probe.wait_for(lambda: rec.plans[1:], 30.0, "the second plan")[0]
        assert not _draws(late[0], second)  # the two plans differ where the markers show

        def first_of_second():
            return next((a for a in list(late) if _draws(a, second)), None)
        array = probe.wait_for(first_of_second, LATE_READER_BOUND_S, "markers of the second plan")
        assert array.markers[0].action == Marker.DELETEALL and array.markers[0].ns == ""
        assert all(a.markers[0].action == Marker.DELETEALL for a in list(late))


def _straight_fleet_plan(probe, problem):
    """(ids, goals, rows, plan): case 1 flown straight to its goals (degree 3), epoch in 10 s."""
    ids = [u.id for u in problem.uavs]
    goals, _ = goals_of(problem)
    rows = [np.linspace(u.start.position, g, 4) for u, g in zip(problem.uavs, goals)]
    return ids, goals, rows, make_plan(probe.now_ns() + 10**10, ids, rows, 400.0)


def test_a_recovered_plan_is_drawn_for_a_late_default_qos_reader(launch, wall_probe, tmp_path):
    probe, problem = wall_probe, case1()
    ids, _, _, plan = _straight_fleet_plan(probe, problem)
    state = tmp_path / "state.json"
    plan_store.save_plans(state, [plan_store.StoredPlan(plan, problem.separation_m)])
    rec = Recorder(probe, ids, commands=False)
    with launch("planner", {"uav_ids": ids, "state_file": str(state)}):
        probe.wait_for(lambda: rec.plans, 60.0, "the recovered plan on /fleet/plan")
        assert rec.plans[0].same_as(plan)
        late = probe.record("/fleet/plan_markers", MarkerArray, RVIZ_DEFAULT)
        array = probe.wait_for(lambda: late[:1], LATE_READER_BOUND_S, "markers of the recovered plan")[0]
        assert array.markers[0].action == Marker.DELETEALL and _draws(array, plan)
        assert [m.id for m in array.markers if m.ns == LOITER_NAMESPACE] == [0, 1, 2]


def test_recovered_plans_of_different_epochs_draw_every_uav_from_its_own(launch, wall_probe, tmp_path):
    probe, problem = wall_probe, case1()
    ids, goals, rows, fleet_plan = _straight_fleet_plan(probe, problem)
    # A named replan of uav2 (another straight curve, another T) after the fleet plan.
    named = make_plan(fleet_plan.stamp_ns + 10**10, ["uav2"], [np.linspace(rows[1][1], goals[0] + 500.0, 4)], 300.0)
    state = tmp_path / "state.json"
    plan_store.save_plans(state, [plan_store.StoredPlan(fleet_plan, problem.separation_m),
                                  plan_store.StoredPlan(named, problem.separation_m)])
    with launch("planner", {"uav_ids": ids, "state_file": str(state)}):
        late = probe.record("/fleet/plan_markers", MarkerArray, RVIZ_DEFAULT)
        array = probe.wait_for(lambda: late[:1], LATE_READER_BOUND_S, "markers of the recovered plans")[0]
    assert array.markers[0].action == Marker.DELETEALL
    curves = {m.id: m for m in _curves(array)}
    circles = [m.id for m in array.markers if m.ns == LOITER_NAMESPACE]
    assert sorted(curves) == sorted(circles) == [0, 1, 2]
    for k, (uid, plan) in enumerate(zip(ids, (fleet_plan, named, fleet_plan))):
        xyz = np.array([[p.x, p.y, p.z] for p in curves[k].points])
        want = plan.trajectory_of(uid).sample(np.linspace(0.0, plan.duration_s, len(xyz)))[0]
        assert curves[k].text == uid
        np.testing.assert_allclose(xyz, want, rtol=0.0, atol=1e-9)
