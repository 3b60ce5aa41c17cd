"""The planner's ``no_fly_zones`` parameter over DDS: set at run time, used at the next
trigger, the plan kept out of the zone (checked here by an evaluation independent of the
solver), drawn on /fleet/plan_markers; a bad value refused, a zone over a goal refused
at the trigger, the plan in force kept both times."""
import math

import numpy as np
from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from ros_fleet import Recorder, StraightOdometry, case1, goals_of
from visualization_msgs.msg import Marker, MarkerArray

from bcbs_ros.ros import qos

from reference import bezier

OK, ERROR = 0, 2
COLUMN = [0.0, 0.0, 1000.0, -math.inf, math.inf]


def set_zones(probe, values, timeout=30.0):
    """Set the planner's no_fly_zones (a double array) through its set_parameters service."""
    client = probe.node.create_client(SetParameters, "/planner/set_parameters")
    probe.wait_for(client.service_is_ready, timeout, "/planner/set_parameters")
    pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(v) for v in values])
    future = client.call_async(SetParameters.Request(parameters=[ParameterMsg(name="no_fly_zones", value=pv)]))
    probe.wait_for(future.done, timeout, "set no_fly_zones")
    return future.result().results[0]


def horizontal_clearance_m(plan, center, radius, samples=20001):
    """Smallest distance of any curve of ``plan`` to the zone's surface, m (binomial sums)."""
    tau = np.linspace(0.0, 1.0, samples)
    return min(float(np.hypot(*(bezier(plan.control_points_of(u), tau)[:, :2] - center).T).min()) - radius
               for u in plan.uav_ids)


def test_zones_set_at_run_time_shape_the_next_plan_and_bad_ones_keep_the_plan(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    marker_arrays = probe.record("/fleet/plan_markers", MarkerArray, qos.MARKERS)
    odometry = StraightOdometry(probe, problem.uavs, moving=False)
    goals, vels = goals_of(problem)
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 8.0}
    with launch("planner", params):
        rec.wait_odometry()
        assert set_zones(probe, COLUMN).successful
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(1)
        assert level == OK, message
        plan1 = probe.wait_for(lambda: rec.plans, 30.0, "plan 1")[-1]
        # The straight paths cross at the axis; the plan goes round, outside the radius.
        clearance = horizontal_clearance_m(plan1, np.zeros(2), 1000.0)
        assert clearance >= 0.0
        # The answer's certified clearance: a lower bound of the one evaluated here (written
        # to 0.1 m, so within half of that).
        assert 0.0 <= float(kv["min_zone_clearance_m"]) <= clearance + 0.05, (kv, clearance)

        def cylinders():
            for array in reversed(marker_arrays):
                got = [m for m in array.markers if m.ns == "bcbs_no_fly"]
                if got:
                    return got
            return None
        (cyl,) = probe.wait_for(cylinders, 30.0, "the zone on /fleet/plan_markers")
        assert cyl.type == Marker.CYLINDER and cyl.scale.x == 2000.0

        # A bad value is refused with its reason; the zone in use stays.
        bad = set_zones(probe, [0.0, 0.0, -5.0, 0.0, 1.0])
        assert not bad.successful and "no_fly_zones[0].radius_m" in bad.reason, bad.reason
        partial = set_zones(probe, COLUMN[:4])
        assert not partial.successful and "5 per zone" in partial.reason, partial.reason

        # A zone around uav1's goal is a valid parameter, but the next trigger is refused.
        assert set_zones(probe, [0.0, -3000.0, 200.0, -math.inf, math.inf]).successful
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(2)
        assert level == ERROR and kv["event"] == "trigger_refused", message
        assert "uav[uav1].goal.position_m" in message and "inside no_fly_zones[0]" in message, message
        assert "0.0 m from its axis" in message, message
        assert "plan in force kept" in message
        probe.wait_for(lambda: rec.heartbeats and rec.heartbeats[-1][2].get("plan_stamp")
                       == f"{plan1.stamp_ns * 1e-9:.9f}", 30.0, "a heartbeat on plan 1")
        assert len(rec.plans) == 1
    odometry.close()
