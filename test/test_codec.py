"""The message codec against the layouts in msg_schemas/ and against closed forms."""
import copy
import importlib
import json
import math
import pathlib
import re

import numpy as np
import pytest

pytest.importorskip("rclpy")

from geometry_msgs.msg import Transform, Twist, Vector3  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import Marker  # noqa: E402

from bcbs_ros.core.bernstein import evaluate  # noqa: E402
from bcbs_ros.core.errors import PlanFormatError  # noqa: E402
from bcbs_ros.core.plan import make_plan  # noqa: E402
from bcbs_ros.ros import codec  # noqa: E402
from bcbs_ros.ros.markers import plan_markers  # noqa: E402

SCHEMAS = pathlib.Path(__file__).resolve().parents[1] / "msg_schemas"


def load_schema(name):
    return json.loads((SCHEMAS / name).read_text())


# ---------------------------------------------------------------- a JSON-schema subset
# jsonschema is not a dependency; the schemas use only these keywords, so this checker
# covers them all and fails loudly on any other.
_KNOWN = {"$schema", "$id", "title", "description", "examples", "type", "required",
          "properties", "items", "minItems", "maxItems", "uniqueItems", "const", "pattern",
          "minimum", "maximum", "$ref", "$defs"}


def _resolve(schema, root):
    while "$ref" in schema:
        ref = schema["$ref"]
        assert ref.startswith("#/"), ref
        node = root
        for part in ref[2:].split("/"):
            node = node[part]
        schema = node
    return schema


def schema_errors(instance, schema, root=None, path="$"):
    root = root if root is not None else schema
    schema = _resolve(schema, root)
    errors = []
    unknown = {k for k in schema if not k.startswith("x-")} - _KNOWN
    assert not unknown, f"checker does not know {unknown}"
    t = schema.get("type")
    types = {"object": dict, "array": list, "string": str}
    if t in types and not isinstance(instance, types[t]):
        return [f"{path}: not {t}"]
    if t == "integer" and (isinstance(instance, bool) or not isinstance(instance, int)):
        return [f"{path}: not integer"]
    if t == "number" and (isinstance(instance, bool) or not isinstance(instance, (int, float))
                          or not math.isfinite(instance)):
        return [f"{path}: not a finite number"]
    if "const" in schema and instance != schema["const"]:
        errors.append(f"{path}: {instance!r} != {schema['const']!r}")
    if "pattern" in schema and not re.search(schema["pattern"], instance):
        errors.append(f"{path}: {instance!r} does not match {schema['pattern']}")
    if "minimum" in schema and instance < schema["minimum"]:
        errors.append(f"{path}: {instance} < {schema['minimum']}")
    if "maximum" in schema and instance > schema["maximum"]:
        errors.append(f"{path}: {instance} > {schema['maximum']}")
    if isinstance(instance, dict):
        for key in schema.get("required", []):
            if key not in instance:
                errors.append(f"{path}: missing {key}")
        for key, sub in schema.get("properties", {}).items():
            if key in instance:
                errors += schema_errors(instance[key], sub, root, f"{path}.{key}")
    if isinstance(instance, list):
        if len(instance) < schema.get("minItems", 0):
            errors.append(f"{path}: fewer than {schema['minItems']} items")
        if len(instance) > schema.get("maxItems", math.inf):
            errors.append(f"{path}: more than {schema['maxItems']} items")
        if schema.get("uniqueItems") and len({json.dumps(i, sort_keys=True) for i in instance}) != len(instance):
            errors.append(f"{path}: items not unique")
        if "items" in schema:
            for i, item in enumerate(instance):
                errors += schema_errors(item, schema["items"], root, f"{path}[{i}]")
    return errors


def schema_field_paths(schema, root=None, prefix=""):
    """Every property path the schema names, array levels written as []."""
    root = root if root is not None else schema
    schema = _resolve(schema, root)
    out = set()
    for key, sub in schema.get("properties", {}).items():
        out.add(prefix + key)
        out |= schema_field_paths(sub, root, prefix + key + ".")
    if "items" in schema:
        out |= schema_field_paths(schema["items"], root, prefix.rstrip(".") + "[].")
    return out


def instance_paths(instance, prefix=""):
    out = set()
    if isinstance(instance, dict):
        for k, v in instance.items():
            out.add(prefix + k)
            out |= instance_paths(v, prefix + k + ".")
    elif isinstance(instance, list):
        for v in instance:
            out |= instance_paths(v, prefix.rstrip(".") + "[].")
    return out


# ---------------------------------------------------------------- message <-> JSON form

def msg_to_dict(msg):
    if hasattr(msg, "get_fields_and_field_types"):
        return {name: msg_to_dict(getattr(msg, name)) for name in msg.get_fields_and_field_types()}
    if isinstance(msg, (list, tuple)) or type(msg).__name__ == "array":
        return [msg_to_dict(v) for v in msg]
    return msg


def _element_class(type_name):
    inner = re.match(r"sequence<(.+?)(?:, \d+)?>", type_name).group(1)
    if "/" not in inner:
        return None
    package, name = inner.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def dict_to_msg(d, msg):
    types = msg.get_fields_and_field_types()
    for key, value in d.items():
        type_name = types[key]
        if isinstance(value, dict):
            dict_to_msg(value, getattr(msg, key))
        elif isinstance(value, list):
            cls = _element_class(type_name)
            setattr(msg, key, [dict_to_msg(v, cls()) if cls else v for v in value])
        elif type_name in ("double", "float"):
            setattr(msg, key, float(value))
        else:
            setattr(msg, key, value)
    return msg


# ---------------------------------------------------------------- fixtures

CASE1_IDS = ("uav1", "uav2", "uav3")


def random_rows(rng, degrees):
    return [rng.uniform(-3000.0, 3000.0, size=(n + 1, 3)) for n in degrees]


# ---------------------------------------------------------------- plan

def test_plan_layout_matches_schema_and_names_every_field():
    rng = np.random.default_rng(12345)
    schema = load_schema("fleet_plan.schema.json")
    msg = codec.encode_plan(12_500_000_000, CASE1_IDS, random_rows(rng, (6, 6, 6)), 197.8)
    d = msg_to_dict(msg)
    assert schema_errors(d, schema) == []
    missing = schema_field_paths(schema) - instance_paths(d)
    # A still-air plan leaves the wind slot empty (a plan in wind names it: test below).
    assert {p for p in missing if not p.startswith("points[].velocities[]")} == set()


def test_plan_fields_are_the_issue_layout():
    rng = np.random.default_rng(12345)
    rows = random_rows(rng, (6, 6, 6))
    T = 197.803
    msg = codec.encode_plan(codec.ns_to_time(12_000_000_123), CASE1_IDS, rows, T)
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 123)
    assert msg.header.frame_id == "map"
    assert list(msg.joint_names) == list(CASE1_IDS)
    assert len(msg.points) == 7
    for j, point in enumerate(msg.points):
        assert codec.duration_to_seconds(point.time_from_start) == pytest.approx(j * T / 6, abs=1e-9)
        for k, tf in enumerate(point.transforms):
            assert (tf.translation.x, tf.translation.y, tf.translation.z) == tuple(rows[k][j])
            assert (tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w) == (0, 0, 0, 1)


def test_schema_examples_decode():
    schema = load_schema("fleet_plan.schema.json")
    for example in schema["examples"]:
        assert schema_errors(example, schema) == []
        plan = codec.decode_plan(dict_to_msg(example, MultiDOFJointTrajectory()))
        assert plan.uav_ids == tuple(example["joint_names"])
        assert plan.degree == len(example["points"]) - 1
        assert plan.duration_s == 80.0
        assert plan.stamp_ns == 12_500_000_000
        np.testing.assert_array_equal(plan.control_points_of("uav2")[1], [1000.0, 1000.0, 3000.0])


def test_mixed_degrees_are_elevated_without_changing_the_curves():
    rng = np.random.default_rng(12345)
    rows = random_rows(rng, (4, 6, 9))
    plan = codec.decode_plan(serialize_roundtrip(codec.encode_plan(0, CASE1_IDS, rows, 150.0)))
    assert plan.degree == 9
    tau = rng.uniform(0.0, 1.0, 50)
    for k, uid in enumerate(CASE1_IDS):
        np.testing.assert_allclose(evaluate(plan.control_points_of(uid), tau), evaluate(rows[k], tau),
                                   atol=1e-9, rtol=0)


def serialize_roundtrip(msg):
    return deserialize_message(serialize_message(msg), type(msg))


def test_plan_is_read_only_and_stamps_are_exact():
    rng = np.random.default_rng(12345)
    big_ns = 1_797_215_446_950_005_002  # a wall-clock stamp, past float64's ns resolution
    plan = make_plan(big_ns, ("a",), random_rows(rng, (3,)), 10.0)
    assert codec.decode_plan(codec.plan_to_msg(plan)).stamp_ns == big_ns
    with pytest.raises(ValueError):
        plan.control_points[0, 0, 0] = 1.0


def _plan_msg():
    rng = np.random.default_rng(12345)
    return codec.encode_plan(5_000_000_000, CASE1_IDS, random_rows(rng, (6, 6, 6)), 120.0)


def _set_wind(msg, winds):
    """Fill the wind slot of ``msg`` with one Twist per entry of ``winds`` ((3,) m/s each)."""
    msg.points[0].velocities = [Twist(linear=Vector3(x=w[0], y=w[1], z=w[2])) for w in winds]


def _set_time(msg, j, seconds):
    msg.points[j].time_from_start = codec.seconds_to_duration(seconds)


BAD_PLANS = {
    "frame": (lambda m: setattr(m.header, "frame_id", "odom"), "header.frame_id"),
    "no ids": (lambda m: (setattr(m, "joint_names", []), [setattr(p, "transforms", []) for p in m.points]),
               "joint_names"),
    "duplicate id": (lambda m: setattr(m, "joint_names", ["uav1", "uav1", "uav3"]), "joint_names"),
    "id not a ROS name": (lambda m: setattr(m, "joint_names", ["uav1", "2uav", "uav3"]), "joint_names[1]"),
    # Regression: "$" in the id pattern let a trailing newline through.
    "id with a newline": (lambda m: setattr(m, "joint_names", ["uav1", "uav2\n", "uav3"]), "joint_names[1]"),
    "one point": (lambda m: setattr(m, "points", m.points[:1]), "points"),
    "too many transforms": (lambda m: m.points[3].transforms.append(m.points[3].transforms[0]),
                            "points[3].transforms"),
    "velocities present": (lambda m: m.points[2].velocities.append(Twist()),
                           "points[2].velocities/accelerations"),
    "rotation": (lambda m: setattr(m.points[1].transforms[0].rotation, "w", 0.5),
                 "points[1].transforms[0].rotation"),
    "nan": (lambda m: setattr(m.points[4].transforms[2].translation, "y", float("nan")),
            "control_points[2, 4, 1]"),
    "inf": (lambda m: setattr(m.points[0].transforms[1].translation, "z", float("inf")),
            "control_points[1, 0, 2]"),
    "huge": (lambda m: setattr(m.points[0].transforms[1].translation, "x", 2e6),
             "control_points[1, 0, 0]"),
    "non-uniform time": (lambda m: _set_time(m, 2, 41.0), "points[2].time_from_start"),
    "decreasing time": (lambda m: (_set_time(m, 1, 30.0), _set_time(m, 2, 10.0)), "points[2].time_from_start"),
    "nonzero first time": (lambda m: _set_time(m, 0, 1.0), "points[0].time_from_start"),
    "zero T": (lambda m: [_set_time(m, j, 0.0) for j in range(7)], "points[6].time_from_start"),
    "T too long": (lambda m: [_set_time(m, j, j * 4000.0 / 6) for j in range(7)], "points[6].time_from_start"),
    # The wind slot (points[0].velocities): a plan in wind made bad in one way each.
    "wind slot of one entry for three ids": (lambda m: _set_wind(m, [(8.0, 0.0, 0.0)]), "points[0].velocities"),
    "winds differ": (lambda m: _set_wind(m, [(8.0, 0.0, 0.0)] * 2 + [(7.0, 0.0, 0.0)]),
                     "points[0].velocities[2].linear"),
    "wind with an angular part": (lambda m: (_set_wind(m, [(8.0, 0.0, 0.0)] * 3),
                                             setattr(m.points[0].velocities[1].angular, "z", 0.1)),
                                  "points[0].velocities[1].angular"),
    "nan wind": (lambda m: _set_wind(m, [(8.0, math.nan, 0.0)] * 3), "points[0].velocities[0].linear"),
    "wind above 100 m/s": (lambda m: _set_wind(m, [(150.0, 0.0, 0.0)] * 3), "points[0].velocities[0].linear"),
}


@pytest.mark.parametrize("case", sorted(BAD_PLANS))
def test_malformed_plans_are_refused_naming_the_field(case):
    mutate, field = BAD_PLANS[case]
    msg = _plan_msg()
    codec.decode_plan(msg)  # valid before the change
    mutate(msg)
    with pytest.raises(PlanFormatError) as info:
        codec.decode_plan(msg)
    assert field.replace(" ", "") in info.value.field.replace(" ", ""), str(info.value)


def test_encoder_refuses_what_the_decoder_refuses():
    rng = np.random.default_rng(12345)
    rows = random_rows(rng, (6, 6, 6))
    with pytest.raises(PlanFormatError, match="T"):
        codec.encode_plan(0, CASE1_IDS, rows, float("nan"))
    with pytest.raises(PlanFormatError, match="control_points"):
        codec.encode_plan(0, CASE1_IDS, rows[:2], 100.0)
    rows[1][2, 0] = np.nan
    with pytest.raises(PlanFormatError, match=r"control_points\[1, 2, 0\]"):
        codec.encode_plan(0, CASE1_IDS, rows, 100.0)
    with pytest.raises(PlanFormatError, match="header.stamp"):
        codec.encode_plan(-1, CASE1_IDS, random_rows(rng, (6, 6, 6)), 100.0)


# ---------------------------------------------------------------- trigger

def test_trigger_example_decodes_and_matches_case1_goals():
    schema = load_schema("fleet_replan.schema.json")
    (example,) = schema["examples"]
    assert schema_errors(example, schema) == []
    req = codec.decode_trigger(dict_to_msg(example, MultiDOFJointTrajectory()))
    assert req.uav_ids == CASE1_IDS
    np.testing.assert_array_equal(req.goal_positions[0], [0.0, -3000.0, 4000.0])
    headings = np.degrees(np.arctan2(req.goal_velocities[:, 1], req.goal_velocities[:, 0]))
    np.testing.assert_allclose(headings, [-90.0, 150.0, 30.0], atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(req.goal_velocities, axis=1), 25.0, rtol=1e-12)


def test_trigger_roundtrip_and_schema_fields():
    rng = np.random.default_rng(12345)
    schema = load_schema("fleet_replan.schema.json")
    pos, vel = rng.uniform(-1e4, 1e4, (3, 3)), rng.uniform(-30, 30, (3, 3))
    msg = serialize_roundtrip(codec.encode_trigger(CASE1_IDS, pos, vel, stamp=7))
    d = msg_to_dict(msg)
    assert schema_errors(d, schema) == []
    named = {p for p in schema_field_paths(schema) if "time_from_start" not in p and "accelerations" not in p}
    assert named - instance_paths(d) == set()
    req = codec.decode_trigger(msg)
    np.testing.assert_array_equal(req.goal_positions, pos)
    np.testing.assert_array_equal(req.goal_velocities, vel)


def _trigger_msg():
    return codec.encode_trigger(CASE1_IDS, [[0, -3000, 4000], [-2600, 1500, 4000], [2600, 1500, 4000]],
                                [[0, -25, 0], [-21.65, 12.5, 0], [21.65, 12.5, 0]])


BAD_TRIGGERS = {
    "frame": (lambda m: setattr(m.header, "frame_id", "world"), "header.frame_id"),
    "two points": (lambda m: m.points.append(MultiDOFJointTrajectoryPoint()), "points"),
    "missing velocity": (lambda m: m.points[0].velocities.pop(), "points[0].velocities"),
    "extra transform": (lambda m: m.points[0].transforms.append(m.points[0].transforms[0]),
                        "points[0].transforms"),
    "nan position": (lambda m: setattr(m.points[0].transforms[1].translation, "x", float("nan")),
                     "points[0].transforms[k].translation[1, 0]"),
    "inf velocity": (lambda m: setattr(m.points[0].velocities[2].linear, "z", float("-inf")),
                     "points[0].velocities[k].linear[2, 2]"),
    "zero velocity": (lambda m: setattr(m.points[0].velocities[0], "linear", Vector3()),
                      "points[0].velocities[0].linear"),
    "duplicate id": (lambda m: setattr(m, "joint_names", ["uav1", "uav2", "uav2"]), "joint_names"),
    "empty id": (lambda m: setattr(m, "joint_names", ["uav1", "", "uav3"]), "joint_names[1]"),
}


@pytest.mark.parametrize("case", sorted(BAD_TRIGGERS))
def test_malformed_triggers_are_refused_naming_the_field(case):
    mutate, field = BAD_TRIGGERS[case]
    msg = _trigger_msg()
    codec.decode_trigger(msg)
    mutate(msg)
    with pytest.raises(PlanFormatError) as info:
        codec.decode_trigger(msg)
    assert info.value.field == field, str(info.value)


def test_schema_rejects_the_mutations_it_can_express():
    """The schema and the codec agree on per-field rules (cross-field ones are prose)."""
    schema = load_schema("fleet_plan.schema.json")
    good = msg_to_dict(_plan_msg())
    for path, value in ((("header", "frame_id"), "odom"), (("joint_names",), ["a", "a", "b"]),
                        (("points",), good["points"][:1])):
        bad = copy.deepcopy(good)
        node = bad
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value
        assert schema_errors(bad, schema), path


# ---------------------------------------------------------------- attitude, setpoints, odometry

def _rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _ry(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_quaternion_is_the_documented_rotation():
    rng = np.random.default_rng(12345)
    for psi, gamma, phi in rng.uniform(-1.5, 1.5, (20, 3)):
        R = codec.rotation_matrix(codec.quaternion_from_euler(psi, gamma, phi))
        np.testing.assert_allclose(R, _rz(psi) @ _ry(-gamma) @ _rx(phi), atol=1e-12)
    # Climbing north-east: the body x axis points up along the velocity.
    R = codec.rotation_matrix(codec.quaternion_from_euler(math.pi / 4, 0.2))
    np.testing.assert_allclose(R[:, 0], [math.cos(0.2) / math.sqrt(2)] * 2 + [math.sin(0.2)], atol=1e-12)


def test_odometry_twist_is_in_the_child_frame_and_decodes_to_map_velocity():
    state = [100.0, -200.0, 3000.0, 25.0, 0.1, 2.5]
    msg = serialize_roundtrip(codec.encode_odometry(3_000_000_000, "uav2", state, roll_rad=0.3,
                                                    rates=(0.0, 0.0, 0.05)))
    assert msg.child_frame_id == "uav2/base_link" and msg.header.frame_id == "map"
    assert (msg.twist.twist.linear.x, msg.twist.twist.linear.y, msg.twist.twist.linear.z) == (25.0, 0.0, 0.0)
    sample = codec.decode_odometry(msg)
    v = 25.0 * np.array([math.cos(0.1) * math.cos(2.5), math.cos(0.1) * math.sin(2.5), math.sin(0.1)])
    np.testing.assert_allclose(sample.velocity_mps, v, atol=1e-12)
    np.testing.assert_array_equal(sample.position_m, state[:3])
    # A level coordinated turn at heading rate r, bank phi: body rates (0, r sin phi, r cos phi).
    w = msg.twist.twist.angular
    np.testing.assert_allclose([w.x, w.y, w.z], [-0.05 * math.sin(-0.1), 0.05 * math.sin(0.3) * math.cos(0.1),
                                                 0.05 * math.cos(0.3) * math.cos(0.1)], atol=1e-12)


def test_setpoint_and_feedforward_roundtrip():
    sp = codec.decode_setpoint(serialize_roundtrip(
        codec.encode_setpoint(10, "uav1", [1.0, 2.0, 3.0], [0.0, 20.0, 5.0], [0.5, -0.5, 0.0])))
    assert sp.heading_rad == pytest.approx(math.pi / 2)
    assert sp.flight_path_angle_rad == pytest.approx(math.atan2(5.0, 20.0))
    p, v = sp.extrapolate(10 + 2_000_000_000)
    np.testing.assert_allclose(p, [1.0 + 0.5 * 0.5 * 4, 2.0 + 40.0 - 0.5 * 0.5 * 4, 13.0])
    np.testing.assert_allclose(v, [1.0, 19.0, 5.0])
    msg = codec.encode_feedforward(5, 3.2, 0.05, -0.2)
    assert list(msg.name) == ["thrust", "angle_of_attack", "roll"]
    msg.name = ["roll", "thrust", "angle_of_attack"]
    msg.position = [-0.2, 3.2, 0.05]
    ff = codec.decode_feedforward(msg)
    assert (ff.thrust_n, ff.alpha_rad, ff.phi_rad) == (3.2, 0.05, -0.2)
    msg.name = ["thrust", "alpha", "roll"]
    with pytest.raises(PlanFormatError, match="name"):
        codec.decode_feedforward(msg)


def test_markers_one_line_strip_per_uav_on_the_curve():
    # markers.plan_markers (test_markers.py) on a codec-sized plan: a DELETEALL, then the curves.
    rng = np.random.default_rng(12345)
    rows = random_rows(rng, (6, 6, 6))
    markers = plan_markers(make_plan(0, CASE1_IDS, rows, 100.0), samples=11)
    assert markers.markers[0].action == Marker.DELETEALL
    assert [m.type for m in markers.markers[1:]] == [Marker.LINE_STRIP] * 3
    p = markers.markers[2].points[5]
    np.testing.assert_allclose([p.x, p.y, p.z], evaluate(rows[1], 0.5)[0], atol=1e-9)


# ---------------------------------------------------------------- wire size

def sampled_trajectory_msg(n_samples, n_uavs):
    """The alternative the plan replaces: n_samples points of position/velocity/acceleration."""
    msg = MultiDOFJointTrajectory()
    msg.header.frame_id = "map"
    msg.joint_names = [f"uav{k + 1}" for k in range(n_uavs)]
    for j in range(n_samples):
        point = MultiDOFJointTrajectoryPoint()
        point.transforms = [Transform() for _ in range(n_uavs)]
        point.velocities = [Twist() for _ in range(n_uavs)]
        point.accelerations = [Twist() for _ in range(n_uavs)]
        point.time_from_start = codec.seconds_to_duration(j * 2.0)
        msg.points.append(point)
    return msg


def _plan_bytes(n):
    rng = np.random.default_rng(12345)
    return len(serialize_message(codec.encode_plan(0, CASE1_IDS, random_rows(rng, (n,) * 3), 197.8)))


def test_plan_is_much_smaller_on_the_wire_than_100_samples():
    plan_bytes = _plan_bytes(6)
    samples_bytes = len(serialize_message(sampled_trajectory_msg(100, 3)))
    # Per point, CDR carries 3 Transforms of 56 B (7 doubles), 3 sequence lengths of 4 B,
    # 4 B of alignment padding before the doubles and an 8 B Duration: 192 B; a sampled
    # point adds 2 x 3 Twists of 48 B and their 4 B padding: 488 B. Both share 60 B of
    # header, frame and ids.
    assert _plan_bytes(7) - plan_bytes == 3 * 56 + 3 * 4 + 4 + 8 == 192
    assert plan_bytes == 60 + 7 * 192 == 1404
    assert samples_bytes == 60 + 100 * (192 + 2 * (3 * 48 + 4)) == 48860
    # The wind slot fills points[0].velocities with 3 Twists (the length word was there,
    # the 4 B padding before the doubles is not new either): 3 x 48 B more.
    windy = codec.encode_plan(0, CASE1_IDS, random_rows(np.random.default_rng(12345), (6,) * 3), 197.8,
                              wind_mps=WIND)
    assert len(serialize_message(windy)) == plan_bytes + 3 * 48 == 1548


def test_follower_statuses_are_picked_out_of_a_diagnostics_message_by_name():
    msg = codec.diagnostic_array(5, 2, "plan refused: late", {"event": "plan_refused", "plan_stamp": "20.0"},
                                 name=codec.FOLLOWER_STATUS_PREFIX + "uav2")
    other = codec.diagnostic_array(5, 0, "heartbeat", {"event": "heartbeat"})
    bare = codec.diagnostic_array(5, 0, "x", {}, name=codec.FOLLOWER_STATUS_PREFIX)
    msg.status += other.status + bare.status
    assert codec.follower_statuses(msg) == [("uav2", 2, "plan refused: late",
                                             {"event": "plan_refused", "plan_stamp": "20.0"})]


def test_the_planner_answer_levels_are_the_diagnostic_status_bytes():
    # bcbs_ros.fleet.answers holds the levels as ints so that it needs no message package.
    from diagnostic_msgs.msg import DiagnosticStatus

    from bcbs_ros.fleet import answers
    assert (answers.OK, answers.WARN, answers.ERROR) == \
        (DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0], DiagnosticStatus.ERROR[0])


def test_codec_only_converts_messages_and_re_exports_no_bound_or_builder():
    # The bounds live in core (plan, trigger) and the marker builder in ros.markers.
    for name in ("MAX_UAVS", "MAX_ABS_VELOCITY_MPS", "plan_markers"):
        assert not hasattr(codec, name), name


def test_encode_plan_takes_a_builtin_time_stamp():
    stamp = codec.ns_to_time(1_700_000_000_123_456_789)
    msg = codec.encode_plan(stamp, ("a",), [np.zeros((4, 3))], 10.0)
    assert codec.decode_plan(msg).stamp_ns == 1_700_000_000_123_456_789


# ---------------------------------------------------------------- world frame

def _world_frame_messages(frame):
    """(encoded message, its decoder) of every world-frame layout, in ``frame``
    (``None``: the default), from the same values."""
    kw = {} if frame is None else {"frame": frame}
    rows = random_rows(np.random.default_rng(12345), (6, 6, 6))
    return [
        (codec.encode_plan(7, CASE1_IDS, rows, 100.0, **kw), codec.decode_plan),
        (codec.encode_trigger(CASE1_IDS[:1], [[0.0, 10.0, 3000.0]], [[25.0, 0.0, 0.0]], stamp=7, **kw),
         codec.decode_trigger),
        (codec.encode_setpoint(7, "uav1", [1.0, 2.0, 3.0], [0.0, 20.0, 5.0], [0.5, -0.5, 0.0], **kw),
         codec.decode_setpoint),
        (codec.encode_odometry(7, "uav1", [100.0, -200.0, 3000.0, 25.0, 0.1, 2.5], **kw), codec.decode_odometry),
    ]


def _fields(value):
    return {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in vars(value).items()}


def test_the_frame_keyword_stamps_and_checks_the_world_frame():
    default = _world_frame_messages(None)
    for (msg, decode), (in_map, _) in zip(_world_frame_messages("uav1/odom"), default):
        assert msg.header.frame_id == "uav1/odom" and in_map.header.frame_id == "map"
        # Same values whichever frame they are declared in.
        assert _fields(decode(serialize_roundtrip(msg), frame="uav1/odom")) == _fields(decode(in_map))
        with pytest.raises(PlanFormatError) as info:
            decode(msg)  # the default frame is map
        assert str(info.value) == "header.frame_id = 'uav1/odom': must be 'map'", str(info.value)
        with pytest.raises(PlanFormatError) as info:
            decode(in_map, frame="uav1/odom")
        assert str(info.value) == "header.frame_id = 'map': must be 'uav1/odom'", str(info.value)


# ---------------------------------------------------------------- wind

WIND = (8.0, -3.0, 0.5)


def test_a_still_air_plan_keeps_the_layout_without_velocities():
    rng = np.random.default_rng(12345)
    msg = codec.encode_plan(5_000_000_000, CASE1_IDS, random_rows(rng, (6, 6, 6)), 120.0)
    assert all(len(p.velocities) == 0 and len(p.accelerations) == 0 for p in msg.points)
    np.testing.assert_array_equal(codec.decode_plan(msg).wind_mps, [0.0, 0.0, 0.0])


def test_a_plan_in_wind_carries_it_in_the_first_point_and_matches_the_schema():
    rng = np.random.default_rng(12345)
    schema = load_schema("fleet_plan.schema.json")
    rows = random_rows(rng, (6, 6, 6))
    msg = serialize_roundtrip(codec.encode_plan(5_000_000_000, CASE1_IDS, rows, 120.0, wind_mps=WIND))
    d = msg_to_dict(msg)
    assert schema_errors(d, schema) == []
    assert schema_field_paths(schema) - instance_paths(d) == set()
    assert [len(p.velocities) for p in msg.points] == [3] + [0] * 6
    assert all((tw.linear.x, tw.linear.y, tw.linear.z) == WIND for tw in msg.points[0].velocities)
    plan = codec.decode_plan(msg)
    np.testing.assert_array_equal(plan.wind_mps, WIND)
    for k, uid in enumerate(CASE1_IDS):
        np.testing.assert_array_equal(plan.control_points_of(uid), rows[k])
    # The wind is part of the plan's identity: the same curves in other air are another plan.
    still = codec.decode_plan(codec.encode_plan(5_000_000_000, CASE1_IDS, rows, 120.0))
    assert not plan.same_as(still) and plan.same_as(codec.decode_plan(msg))


def test_the_schema_example_in_wind_decodes_with_its_wind():
    schema = load_schema("fleet_plan.schema.json")
    winds = [codec.decode_plan(dict_to_msg(e, MultiDOFJointTrajectory())).wind_mps.tolist()
             for e in schema["examples"]]
    assert winds == [[0.0, 0.0, 0.0], [8.0, 0.0, 0.0]]


def test_wind_message_roundtrip_and_refusals():
    msg = serialize_roundtrip(codec.encode_wind(2_500_000_000, WIND))
    assert msg.header.frame_id == "map" and (msg.vector.x, msg.vector.y, msg.vector.z) == WIND
    sample = codec.decode_wind(msg)
    assert sample.stamp_ns == 2_500_000_000
    np.testing.assert_array_equal(sample.wind_mps, WIND)
    with pytest.raises(PlanFormatError) as info:
        codec.decode_wind(codec.encode_wind(0, WIND, frame="odom"))
    assert str(info.value) == "header.frame_id = 'odom': must be 'map'"
    bad = codec.encode_wind(0, WIND)
    bad.vector.z = float("inf")
    with pytest.raises(PlanFormatError, match=r"^vector = \[8.0, -3.0, inf\]: the wind must be finite"):
        codec.decode_wind(bad)


def test_odometry_in_wind_decodes_to_air_velocity_plus_wind():
    """The body x axis is the air velocity (heading psi, flight-path angle gamma); the
    decoded map velocity is the ground velocity, v (cos g cos psi, cos g sin psi, sin g) + w."""
    v, gamma, psi = 24.0, 0.1, 2.2
    state = [10.0, 20.0, 3000.0, v, gamma, psi]
    msg = serialize_roundtrip(codec.encode_odometry(1, "uav1", state, roll_rad=-0.4, wind_mps=WIND))
    air = v * np.array([math.cos(gamma) * math.cos(psi), math.cos(gamma) * math.sin(psi), math.sin(gamma)])
    np.testing.assert_allclose(codec.decode_odometry(msg).velocity_mps, air + np.array(WIND), atol=1e-12)
    still = codec.encode_odometry(1, "uav1", state, roll_rad=-0.4)
    assert msg.pose.pose.orientation == still.pose.pose.orientation  # the nose into the air flow
    # The twist's x is the airspeed plus the wind along the nose.
    assert msg.twist.twist.linear.x == pytest.approx(v + float(air @ np.array(WIND)) / v, abs=1e-12)


def test_odometry_velocity_is_the_rotation_matrix_times_the_body_twist():
    # decode_odometry rotates in plain floats; the matrix form of rotation_matrix is the
    # reference, on seeded random attitudes, banks and unnormalised quaternions.
    rng = np.random.default_rng(77)
    for _ in range(200):
        state = (*rng.normal(0.0, 1000.0, 3), 5.0 + 25.0 * rng.random(), rng.normal(0.0, 0.3), rng.uniform(-3.1, 3.1))
        msg = codec.encode_odometry(12, "uav1", state, roll_rad=rng.normal(0.0, 0.5))
        q = msg.pose.pose.orientation
        scale = rng.uniform(0.5, 2.0)
        q.x, q.y, q.z, q.w = q.x * scale, q.y * scale, q.z * scale, q.w * scale
        tl = msg.twist.twist.linear
        tl.y, tl.z = rng.normal(0.0, 2.0, 2)
        sample = codec.decode_odometry(msg)
        expected = codec.rotation_matrix([q.x, q.y, q.z, q.w]) @ np.array([tl.x, tl.y, tl.z])
        np.testing.assert_allclose(sample.velocity_mps, expected, rtol=1e-13, atol=1e-12)
        np.testing.assert_array_equal(sample.position_m, state[:3])
