"""Placement of the per-UAV nodes (bcbs_ros.ros.names): namespace and uav_id from the
process's ROS arguments, read before the node exists."""
import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.context import Context  # noqa: E402

from bcbs_ros.core.errors import InvalidInputError  # noqa: E402
from bcbs_ros.ros.follower import follower_params  # noqa: E402
from bcbs_ros.ros.names import place_vehicle_node  # noqa: E402

NAMES = [p.name for p in follower_params()]


@pytest.fixture
def context_with(monkeypatch, tmp_path):
    """``context_with(*ros_args)``: a private Context initialised with those arguments."""
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))
    made = []

    def make(*args):
        ctx = Context()
        rclpy.init(args=["prog", "--ros-args", *args], context=ctx, domain_id=0)
        made.append(ctx)
        return ctx
    yield make
    for ctx in made:
        rclpy.try_shutdown(context=ctx)


def test_the_namespace_gives_the_uav_id(context_with):
    placement = place_vehicle_node("follower", NAMES, context=context_with("-r", "__ns:=/fleet/uav7"))
    assert (placement.namespace, placement.uav_id, placement.overrides) == ("/fleet/uav7", "uav7", ())


def test_without_a_namespace_the_node_goes_to_its_uav_id_or_uav1(context_with):
    assert place_vehicle_node("follower", NAMES, context=context_with()).namespace == "/uav1"
    placement = place_vehicle_node("follower", NAMES, context=context_with("-p", "uav_id:=uav3"))
    assert (placement.namespace, placement.uav_id) == ("/uav3", "uav3")


def test_parameters_keyed_by_the_root_name_follow_the_node_into_its_namespace(context_with, tmp_path):
    params = tmp_path / "follower.yaml"
    params.write_text("/follower:\n  ros__parameters:\n    uav_id: uav4\n    rate_hz: 7.0\n")
    ctx = context_with("--params-file", str(params))
    placement = place_vehicle_node("follower", NAMES, context=ctx)
    assert placement.namespace == "/uav4"
    assert {p.name: p.value for p in placement.overrides} == {"uav_id": "uav4", "rate_hz": 7.0}


def test_a_uav_id_the_namespace_contradicts_is_refused_naming_both(context_with):
    with pytest.raises(InvalidInputError) as info:
        place_vehicle_node("follower", NAMES, context=context_with("-r", "__ns:=/uav2", "-p", "uav_id:=uav3"))
    text = str(info.value)
    assert "uav_id" in text and "uav3" in text and "'/uav2'" in text, text
