"""The no-fly layer of /fleet/plan_markers and the planner's ``no_fly_zones`` parameter
check (no ROS graph needed)."""
import math

import numpy as np
import pytest

pytest.importorskip("rclpy")

from visualization_msgs.msg import Marker  # noqa: E402

from bcbs_ros.core.errors import InvalidInputError  # noqa: E402
from bcbs_ros.core.plan import make_plan  # noqa: E402
from bcbs_ros.core.zones import NoFlyZone  # noqa: E402
from bcbs_ros.ros import markers  # noqa: E402
from bcbs_ros.ros.planner_params import planner_params  # noqa: E402


def _plan():
    # Two straight level-ish lines between z = 1000 and 1400 m.
    P1 = np.linspace([-3000.0, 0.0, 1000.0], [3000.0, 0.0, 1200.0], 7)
    P2 = np.linspace([0.0, -3000.0, 1100.0], [0.0, 3000.0, 1400.0], 7)
    return make_plan(5 * 10**18, ("uav1", "uav2"), (P1, P2), 200.0)


def test_zones_are_cylinders_after_the_curves_and_cleared_by_the_deleteall():
    zones = (NoFlyZone((100.0, -50.0), 700.0), NoFlyZone((2000.0, 2000.0), 300.0, 200.0, 900.0))
    array = markers.plan_markers(_plan(), None, zones=zones, frame_id="map")
    assert array.markers[0].action == Marker.DELETEALL
    cyl = [m for m in array.markers if m.ns == markers.ZONE_NAMESPACE]
    assert [m.id for m in cyl] == [0, 1] and all(m.type == Marker.CYLINDER for m in cyl)
    column, finite = cyl
    assert (column.pose.position.x, column.pose.position.y) == (100.0, -50.0)
    assert column.scale.x == column.scale.y == 1400.0
    # The open column spans the plan's altitudes [1000, 1400] plus the margin each side.
    lo = column.pose.position.z - column.scale.z / 2
    hi = column.pose.position.z + column.scale.z / 2
    assert lo == pytest.approx(1000.0 - markers.ZONE_DRAW_MARGIN_M)
    assert hi == pytest.approx(1400.0 + markers.ZONE_DRAW_MARGIN_M)
    assert finite.pose.position.z == pytest.approx(550.0) and finite.scale.z == pytest.approx(700.0)
    assert all(m.header.frame_id == "map" and m.color.a < 1.0 for m in cyl)


def test_a_zone_open_below_and_under_the_plan_is_drawn_up_to_its_top():
    zone = NoFlyZone((0.0, 0.0), 100.0, -math.inf, 300.0)
    (m,) = markers.zone_markers((zone,), _plan())
    assert m.pose.position.z + m.scale.z / 2 == pytest.approx(300.0) and m.scale.z > 0


def test_without_zones_there_is_no_zone_layer():
    array = markers.plan_markers(_plan(), None)
    assert not [m for m in array.markers if m.ns == markers.ZONE_NAMESPACE]


def _zones_param():
    return next(p for p in planner_params() if p.name == "no_fly_zones")


def test_zones_parameter_reads_the_flat_form_and_empty_as_none():
    p = _zones_param()
    assert p.check([]) == () and p.check(None) == ()
    assert p.check([0.0, 0.0, 1000.0, -math.inf, math.inf]) == (NoFlyZone((0.0, 0.0), 1000.0),)
    assert p.check([1, 2, 3, 0, 10]) == (NoFlyZone((1.0, 2.0), 3.0, 0.0, 10.0),)
    d = p.descriptor()
    assert d.dynamic_typing and "[c_x, c_y, r, z_min, z_max]" in d.description


@pytest.mark.parametrize("value, field", [
    ([0.0, 0.0, 1000.0, 0.0], "no_fly_zones"),
    ([0.0, 0.0, -1.0, 0.0, 1.0], "no_fly_zones[0].radius_m"),
    ([0.0, 0.0, 10.0, 0.0, 1.0, 5.0, 5.0, 10.0, math.nan, 1.0], "no_fly_zones[1].z_min_m"),
    ([0.0, 0.0, 10.0, 50.0, 1.0], "no_fly_zones[0].z_min_m"),
    ("0 0 10", "no_fly_zones"),
])
def test_zones_parameter_refuses_a_bad_value_naming_it(value, field):
    with pytest.raises(InvalidInputError) as info:
        _zones_param().check(value)
    assert info.value.field == field
