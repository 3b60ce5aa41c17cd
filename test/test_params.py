"""Parameter declaration: descriptors with units and ranges, refusals with reasons."""
import math

import pytest

rclpy = pytest.importorskip("rclpy")

from rcl_interfaces.msg import ParameterType  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.exceptions import InvalidParameterValueException  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from bcbs_ros.core.errors import InvalidInputError  # noqa: E402
from bcbs_ros.core.vehicle import Vehicle  # noqa: E402
from bcbs_ros.ros.params import (Param, ParameterBlock, check_world_frame, validate_vehicle,  # noqa: E402
                                 vehicle_params)


@pytest.fixture
def context(monkeypatch, tmp_path):
    monkeypatch.setenv("ROS_LOG_DIR", str(tmp_path))
    ctx = Context()
    rclpy.init(context=ctx, domain_id=0)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_every_vehicle_key_is_declared_with_unit_and_range():
    params = {p.name: p for p in vehicle_params()}
    assert list(params) == Vehicle.public_keys()
    defaults = Vehicle().to_public_dict()
    for key, p in params.items():
        assert p.default == pytest.approx(defaults[key])
        d = p.descriptor()
        assert d.type == ParameterType.PARAMETER_DOUBLE
        assert d.floating_point_range[0].from_value <= p.default <= d.floating_point_range[0].to_value
        assert "Range [" in d.description
    assert "deg" in params["phi_max_deg"].description and "m/s" in params["v_max_mps"].description


@pytest.mark.parametrize("value, reason", [
    (float("nan"), "finite"), (True, "number"), ("fast", "number"), (1500.0, "[0.1, 1000]")])
def test_float_check_refuses_with_the_name_and_value(value, reason):
    p = Param("rate_hz", 50.0, "Rate, Hz.", 0.1, 1000.0)
    with pytest.raises(InvalidInputError) as info:
        p.check(value)
    assert info.value.field == "rate_hz" and reason in info.value.reason
    assert p.check(20) == 20.0 and isinstance(p.check(20), float)


def test_list_params_check_type_and_size():
    p = Param("initial_position_m", [0.0, 0.0, 0.0], "Position, m.", size=3)
    assert p.check([1, 2, 3]) == [1.0, 2.0, 3.0]
    for bad in ([1.0, 2.0], [1.0, math.inf, 2.0], []):
        with pytest.raises(InvalidInputError, match="initial_position_m"):
            p.check(bad)


def test_block_refuses_inconsistent_sets_and_keeps_the_old_value(context):
    node = rclpy.create_node("params_test", context=context)
    try:
        block = ParameterBlock(node, [Param("speedup", 5.0, "x", 0.1, 100.0), *vehicle_params()],
                               validate=validate_vehicle)
        (res,) = node.set_parameters([Parameter("v_max_mps", value=10.0)])
        assert not res.successful and "must exceed v_min_mps" in res.reason
        assert node.get_parameter("v_max_mps").value == 32.0 and block.vehicle().v_max_mps == 32.0
        (res,) = node.set_parameters([Parameter("speedup", value=500.0)])
        assert not res.successful and block["speedup"] == 5.0
        (res,) = node.set_parameters([Parameter("v_max_mps", value=30.0)])
        assert res.successful and block.vehicle().v_max_mps == 30.0
        # An integer for a float parameter is accepted as a float.
        (res,) = node.set_parameters([Parameter("speedup", value=7)])
        assert res.successful and block["speedup"] == 7.0
    finally:
        node.destroy_node()


def test_block_refuses_a_bad_override_at_start(context):
    node = rclpy.create_node("params_test2", context=context, cli_args=["--ros-args", "-p", "speedup:=-1.0"])
    try:
        with pytest.raises(InvalidParameterValueException, match="speedup"):
            ParameterBlock(node, [Param("speedup", 5.0, "x", 0.1, 100.0)])
    finally:
        node.destroy_node()


def test_planner_optimizer_values_are_the_solvers():
    # The planner repeats the list so as not to import the solver (SciPy's optimizers) at
    # start-up; this guards the two from drifting apart.
    from bcbs_ros.core.solver import OPTIMIZERS
    from bcbs_ros.ros.planner import OPTIMIZERS as PLANNER_OPTIMIZERS
    assert PLANNER_OPTIMIZERS == OPTIMIZERS


#: The planner's string parameters with a fixed set of values: (name, values, refused ones).
_CHOICES = [("replan_scope", ("fleet", "named"), ["", "Named", "all", "fleet "]),
            ("solver_isolation", ("process", "thread"), ["", "Process", "fork", "thread "])]


@pytest.mark.parametrize("name, choices, bad", [(n, c, b) for n, c, bads in _CHOICES for b in bads])
def test_planner_refuses_a_replan_scope_or_solver_isolation_outside_its_values(name, choices, bad):
    from bcbs_ros.ros.planner_params import planner_params, validate_planner
    values = {p.name: p.default for p in planner_params()}
    assert values[name] == choices[0]  # the default
    for good in choices:
        values[name] = good
        validate_planner(values)
    values[name] = bad
    with pytest.raises(InvalidInputError, match=rf"{name}.*must be one of '{choices[0]}', '{choices[1]}'"):
        validate_planner(values)


@pytest.mark.parametrize("frame", ["map", "odom", "uav1/odom", "earth_2"])
def test_world_frame_accepts_tf2_frame_ids(frame):
    check_world_frame(frame)


@pytest.mark.parametrize("frame", ["", "/map", "map/", "2map", "my frame", "map//odom"])
def test_world_frame_refuses_what_is_not_a_frame_id(frame):
    with pytest.raises(InvalidInputError) as info:
        check_world_frame(frame)
    assert info.value.field == "world_frame" and "frame id" in info.value.reason
