"""``/fleet/plan_markers`` builders (bcbs_ros.ros.markers), without a ROS graph.

References: the binomial Bernstein sum of test/reference.py (curves); circle identities (one
distance to the centre, level, through the curve's end, centre square to the end
velocity) and core.loiter's radius (circles); a model of what a marker display keeps,
as visualization_msgs/Marker documents ADD and DELETEALL (clearing).
"""

import numpy as np
import pytest
from reference import bezier

pytest.importorskip("rclpy")

from visualization_msgs.msg import Marker  # noqa: E402

from bcbs_ros.core.errors import InvalidInputError  # noqa: E402
from bcbs_ros.core.loiter import loiter_circle  # noqa: E402
from bcbs_ros.core.plan import make_plan  # noqa: E402
from bcbs_ros.core.scenario import load_scenario  # noqa: E402
from bcbs_ros.ros import markers  # noqa: E402

IDS = ("uav1", "uav2", "uav3")
VEHICLE = load_scenario("case1").uavs[0].vehicle
T_S = 240.0


def _plan(rng, ids=IDS, degree=6, stamp_ns=5 * 10**18):
    rows = rng.uniform(-3000.0, 3000.0, size=(len(ids), degree + 1, 3))
    rows[:, :, 2] = rng.uniform(2500.0, 4500.0, size=(len(ids), degree + 1))
    return make_plan(stamp_ns, ids, rows, T_S)


def _xyz(marker):
    return np.array([[p.x, p.y, p.z] for p in marker.points])


def _layer(array, ns):
    return [m for m in array.markers if m.ns == ns]


class _Display:
    """What a marker display keeps: ADD sets (ns, id); DELETEALL with an empty ns clears."""

    def __init__(self):
        self.kept = {}

    def take(self, array):
        for m in array.markers:
            if m.action == Marker.DELETEALL:
                self.kept = {k: v for k, v in self.kept.items() if m.ns and k[0] != m.ns}
            elif m.action == Marker.ADD:
                self.kept[(m.ns, m.id)] = m


def test_every_array_starts_with_one_deleteall_then_one_strip_per_uav():
    plan = _plan(np.random.default_rng(1))
    array = markers.plan_markers(plan, VEHICLE)
    head, rest = array.markers[0], array.markers[1:]
    assert head.action == Marker.DELETEALL and head.ns == ""
    assert all(m.action == Marker.ADD for m in rest)
    curves = _layer(array, markers.PLAN_NAMESPACE)
    assert [m.type for m in curves] == [Marker.LINE_STRIP] * 3
    assert [m.id for m in curves] == [0, 1, 2] and [m.text for m in curves] == list(IDS)
    assert len({(m.ns, m.id) for m in rest}) == len(rest)


def test_curve_points_are_the_bernstein_sum_of_the_control_points():
    plan = _plan(np.random.default_rng(2))
    samples = 17
    curves = _layer(markers.plan_markers(plan, samples=samples), markers.PLAN_NAMESPACE)
    for k, m in enumerate(curves):
        P = plan.control_points[k]
        want = bezier(P, np.linspace(0.0, 1.0, samples))
        np.testing.assert_allclose(_xyz(m), want, rtol=0.0, atol=1e-9)
        np.testing.assert_array_equal(_xyz(m)[[0, -1]], P[[0, -1]])


def test_a_plan_with_fewer_uavs_leaves_no_marker_of_the_earlier_one():
    rng = np.random.default_rng(3)
    display = _Display()
    display.take(markers.plan_markers(_plan(rng), VEHICLE))
    assert len(display.kept) == 6
    second = _plan(rng, ids=("uav2",))
    display.take(markers.plan_markers(second, VEHICLE))
    assert sorted(display.kept) == [(markers.LOITER_NAMESPACE, 0), (markers.PLAN_NAMESPACE, 0)]
    assert all(m.text == "uav2" for m in display.kept.values())
    np.testing.assert_array_equal(_xyz(display.kept[(markers.PLAN_NAMESPACE, 0)])[-1],
                                  second.control_points[0, -1])


def test_loiter_circle_is_level_through_the_end_at_core_radius_clockwise_and_closed():
    plan = _plan(np.random.default_rng(4))
    circles = _layer(markers.plan_markers(plan, VEHICLE), markers.LOITER_NAMESPACE)
    assert [m.id for m in circles] == [0, 1, 2] and [m.text for m in circles] == list(IDS)
    n = plan.degree
    for k, m in enumerate(circles):
        xyz = _xyz(m)
        P = plan.control_points[k]
        v_end = n * (P[-1] - P[-2]) / T_S
        np.testing.assert_array_equal(xyz[0], xyz[-1])  # closed
        np.testing.assert_allclose(xyz[0], P[-1], atol=1e-9)  # entered at the curve's end
        np.testing.assert_allclose(xyz[:, 2], P[-1, 2], atol=1e-9)  # level
        center = xyz[:-1].mean(axis=0)  # evenly spaced over one turn
        radius = np.linalg.norm(xyz - center, axis=1)
        want = loiter_circle(P[-1], v_end, VEHICLE).radius_m
        np.testing.assert_allclose(radius, want, rtol=1e-9)
        assert abs(np.dot((center - P[-1])[:2], v_end[:2])) <= 1e-9 * want * np.linalg.norm(v_end)
        d = np.diff(xyz[:, :2], axis=0)
        assert np.sum(xyz[:-1, 0] * d[:, 1] - xyz[:-1, 1] * d[:, 0]) < 0.0  # clockwise seen from above


def test_a_uav_whose_curve_ends_vertically_gets_no_circle():
    plan = _plan(np.random.default_rng(5))
    P = np.array(plan.control_points)
    P[1, -2] = P[1, -1] - (0.0, 0.0, 300.0)  # p'(T) straight up
    plan = make_plan(plan.stamp_ns, IDS, P, T_S)
    circles = _layer(markers.plan_markers(plan, VEHICLE), markers.LOITER_NAMESPACE)
    assert [m.id for m in circles] == [0, 2]


def test_stamps_are_zero_and_the_frame_is_the_one_given():
    plan = _plan(np.random.default_rng(6))
    for frame in ("map", "odom"):
        kwargs = {} if frame == "map" else {"frame_id": frame}
        array = markers.plan_markers(plan, VEHICLE, **kwargs)
        assert len(array.markers) == 7
        for m in array.markers:
            assert (m.header.stamp.sec, m.header.stamp.nanosec) == (0, 0)
            assert m.header.frame_id == frame
            assert not m.frame_locked
            assert (m.lifetime.sec, m.lifetime.nanosec) == (0, 0)
            assert (m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z, m.pose.orientation.w) \
                == (0.0, 0.0, 0.0, 1.0)


def test_without_a_vehicle_only_the_curves_are_drawn():
    array = markers.plan_markers(_plan(np.random.default_rng(7)))
    assert [m.ns for m in array.markers] == [""] + [markers.PLAN_NAMESPACE] * 3


def test_layers_that_share_a_namespace_and_id_are_refused():
    plan = _plan(np.random.default_rng(8))
    curves = markers.curve_markers(plan)
    with pytest.raises(InvalidInputError, match="namespace"):
        markers.fleet_markers([curves, curves[:1]])
    extra = markers.curve_markers(plan)
    for m in extra:
        m.ns = "another_layer"
    array = markers.fleet_markers([curves, extra], frame_id="map")
    assert [m.ns for m in array.markers[1:]] == [markers.PLAN_NAMESPACE] * 3 + ["another_layer"] * 3


def test_plans_in_force_of_different_epochs_draw_every_uav_with_its_fleet_index():
    rng = np.random.default_rng(11)
    fleet_plan = _plan(rng)
    named = _plan(rng, ids=("uav2",), stamp_ns=fleet_plan.stamp_ns + 10**10)
    kept = make_plan(fleet_plan.stamp_ns, ("uav1", "uav3"), fleet_plan.control_points[[0, 2]], T_S)
    array = markers.in_force_markers([kept, named], VEHICLE, IDS, zones=())
    assert array.markers[0].action == Marker.DELETEALL
    curves = {m.id: m for m in _layer(array, markers.PLAN_NAMESPACE)}
    circles = {m.id: m for m in _layer(array, markers.LOITER_NAMESPACE)}
    assert sorted(curves) == sorted(circles) == [0, 1, 2]
    tau = np.linspace(0.0, 1.0, markers.CURVE_SAMPLES)
    for k, (uid, plan) in enumerate([("uav1", kept), ("uav2", named), ("uav3", kept)]):
        assert curves[k].text == circles[k].text == uid
        np.testing.assert_allclose(_xyz(curves[k]), bezier(plan.control_points_of(uid), tau), atol=1e-9)
        np.testing.assert_allclose(_xyz(circles[k])[0], plan.control_points_of(uid)[-1], atol=1e-9)
        r, g, b = markers.PALETTE[k]
        assert (curves[k].color.r, curves[k].color.g, curves[k].color.b) == pytest.approx((r, g, b))
    # The same fleet drawn from one plan gives the same markers (ids and points).
    whole = markers.plan_markers(fleet_plan, VEHICLE)
    for k in (0, 2):
        np.testing.assert_allclose(_xyz(curves[k]), _xyz(_layer(whole, markers.PLAN_NAMESPACE)[k]), atol=1e-9)
