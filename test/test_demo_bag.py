"""``bcbs-demo --bag``: the bag is read back by a reader written apart from the recorder.

The recorder writes with ``rosbags``; these tests read with the ``mcap`` library (its own
MCAP parser) and decode each message with rclpy's ``deserialize_message`` into the ROS
message type the topic must carry, so a wrong type, a truncated record or a bad schema
fails here. The flight is the short mission of ``test/test_demo.py`` with ``--bag``: the
very flight that file checks (the session's ``short_mission``, test/conftest.py).
"""
from __future__ import annotations

import json

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")
mcap_reader = pytest.importorskip("mcap.reader")
yaml = pytest.importorskip("yaml")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rcl_interfaces.msg import Log  # noqa: E402
from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from test_demo import DEMO_TIMEOUT_S, Demo, domain_id  # noqa: E402,F401 (fixture)
from trajectory_msgs.msg import MultiDOFJointTrajectory  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from bcbs_ros.ros import codec  # noqa: E402
from bcbs_ros.ros.bag_recorder import BagWriter, Topic, fleet_topics  # noqa: E402
from bcbs_ros.ros import qos  # noqa: E402

IDS = ("uav1", "uav2", "uav3")
#: The topics of a flight and the type each must carry, written out here (not taken from
#: the recorder's list).
EXPECTED = {"/clock": Clock, "/fleet/replan": MultiDOFJointTrajectory, "/fleet/plan": MultiDOFJointTrajectory,
            "/fleet/plan_markers": MarkerArray, "/diagnostics": DiagnosticArray, "/rosout": Log,
            **{f"/{u}/odom": Odometry for u in IDS},
            **{f"/{u}/command/trajectory": MultiDOFJointTrajectory for u in IDS},
            **{f"/{u}/command/feedforward": JointState for u in IDS},
            **{f"/{u}/command/mode": String for u in IDS}}
#: Rates of the demo's nodes, Hz of sim time (bcbs_ros/demo.py): the followers' setpoints
#: and the sims' odometry.
SETPOINT_HZ, ODOMETRY_HZ = 5.0, 10.0
#: Fewest messages per timer period expected in the bag. A timer on sim time fires at most
#: once per period and once per clock step: at speedup 10 the 50 Hz clock steps 0.2 s, so
#: the sims' odometry comes at 5 Hz, and a node starved on a loaded machine sees fewer,
#: longer steps. The upper bound (one per period) is the hard one.
LOW = 0.1


def ros_type_name(cls) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def read_bag(path):
    """{topic: [(log_time_ns, decoded message)]} and {topic: schema name} of the single
    MCAP file of the bag directory ``path``, every message decoded into EXPECTED's type."""
    files = sorted(path.glob("*.mcap"))
    assert len(files) == 1, files
    messages, schemas = {}, {}
    with open(files[0], "rb") as f:
        reader = mcap_reader.make_reader(f)
        for channel in reader.get_summary().channels.values():
            assert channel.message_encoding == "cdr"
            schemas[channel.topic] = reader.get_summary().schemas[channel.schema_id].name
            messages.setdefault(channel.topic, [])
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            msg = deserialize_message(message.data, EXPECTED.get(channel.topic, String))
            messages[channel.topic].append((message.log_time, msg))
    return messages, schemas


def metadata(path) -> dict:
    """metadata.yaml of the bag at ``path``: {topic name: topic_metadata with its count}."""
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["version"] == 9
    return {t["topic_metadata"]["name"]: {**t["topic_metadata"], "count": t["message_count"]}
            for t in info["topics_with_message_count"]}


def test_a_few_messages_written_come_back_decoded_in_order_with_their_type_and_qos(tmp_path):
    topics = [Topic("/uav1/command/mode", String, qos.MODE), Topic("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN),
              Topic("/clock", Clock, qos.CLOCK)]
    writer = BagWriter(tmp_path / "bag", topics)
    modes = ["hold", "plan", "loiter"]
    for k, mode in enumerate(modes):
        writer.put("/uav1/command/mode", 1_000 + 10 * k, serialize_message(String(data=mode)))
    plan = codec.encode_plan(7_000_000_000, ["uav1"], [[[0.0, 0.0, 100.0], [50.0, 0.0, 100.0],
                                                        [100.0, 10.0, 110.0]]], 12.5)
    writer.put("/fleet/plan", 2_000, serialize_message(plan))
    writer.close()
    writer.put("/uav1/command/mode", 3_000, serialize_message(String(data="late")))  # dropped, no error
    messages, schemas = read_bag(tmp_path / "bag")
    assert [(t, m.data) for t, m in messages["/uav1/command/mode"]] == [(1_000, "hold"), (1_010, "plan"),
                                                                       (1_020, "loiter")]
    (t, back), = messages["/fleet/plan"]
    assert t == 2_000 and codec.decode_plan(back).same_as(codec.decode_plan(plan))
    assert messages["/clock"] == []
    assert schemas == {"/uav1/command/mode": "std_msgs/msg/String", "/clock": "rosgraph_msgs/msg/Clock",
                       "/fleet/plan": "trajectory_msgs/msg/MultiDOFJointTrajectory"}
    meta = metadata(tmp_path / "bag")
    assert {k: v["count"] for k, v in meta.items()} == {"/uav1/command/mode": 3, "/fleet/plan": 1, "/clock": 0}
    (plan_qos,) = meta["/fleet/plan"]["offered_qos_profiles"]
    assert (plan_qos["reliability"], plan_qos["durability"], plan_qos["depth"]) == ("reliable", "transient_local", 1)
    (clock_qos,) = meta["/clock"]["offered_qos_profiles"]
    assert (clock_qos["reliability"], clock_qos["durability"]) == ("best_effort", "volatile")


def test_a_bag_is_never_written_over(tmp_path):
    (tmp_path / "bag").mkdir()
    with pytest.raises(Exception, match="exists"):
        BagWriter(tmp_path / "bag", fleet_topics(["uav1"]))


def test_the_fleet_topics_are_those_of_a_flight_with_their_types():
    assert {t.name: t.type_name for t in fleet_topics(IDS)} == {k: ros_type_name(v) for k, v in EXPECTED.items()}


def test_bag_refused_at_start_when_its_directory_exists(tmp_path, capsys):
    from bcbs_ros import demo
    (tmp_path / "bag").mkdir()
    with pytest.raises(SystemExit) as exc:
        demo.main(["--out", str(tmp_path), "--bag"])
    assert exc.value.code == 2 and "exists already" in capsys.readouterr().err


#: Wall seconds the recorder's test waits for discovery and for its messages.
GRAPH_TIMEOUT_S = 30.0


def _spin_until(executor, predicate, what):
    import time
    deadline = time.monotonic() + GRAPH_TIMEOUT_S
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        executor.spin_once(timeout_sec=0.1)


def test_the_recorder_writes_what_its_node_receives_with_the_publishers_qos(domain_id, tmp_path):
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from bcbs_ros.ros.bag_recorder import BagRecorder
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        talker = rclpy.create_node("bag_test_talker", context=context)
        listener = rclpy.create_node("bag_test_listener", context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(talker)
        executor.add_node(listener)
        topics = [t for t in fleet_topics(["uav1"]) if t.name in ("/uav1/command/mode", "/diagnostics")]
        recorder = BagRecorder(listener, tmp_path / "bag", topics)
        mode_pub = talker.create_publisher(String, "/uav1/command/mode", qos.MODE)
        diag_pub = talker.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS)
        _spin_until(executor, lambda: diag_pub.get_subscription_count() >= 1, "the recorder to match")
        mode_pub.publish(String(data="plan"))  # transient-local: kept for the late link too
        for level in range(3):
            diag_pub.publish(codec.diagnostic_array(level * 1_000_000_000, level, f"status {level}", {"k": "v"}))
        _spin_until(executor, lambda: recorder.received == {"/uav1/command/mode": 1, "/diagnostics": 3},
                    "the recorder to receive 4 messages")
        executor.shutdown()
        recorder.close()
    finally:
        rclpy.try_shutdown(context=context)
    messages, schemas = read_bag(tmp_path / "bag")
    assert [m.data for _, m in messages["/uav1/command/mode"]] == ["plan"]
    assert [m.status[0].message for _, m in messages["/diagnostics"]] == ["status 0", "status 1", "status 2"]
    # Stamped with the receive time on the system clock (not the messages' own 0, 1, 2 s).
    assert all(t > 1_600_000_000 * 10**9 for t, _ in messages["/diagnostics"])
    assert metadata(tmp_path / "bag")["/uav1/command/mode"]["offered_qos_profiles"][0]["durability"] == \
        "transient_local"


def test_ctrl_c_mid_flight_leaves_a_closed_readable_bag(domain_id, tmp_path):
    import os
    import signal
    from test_demo import STOP_TIMEOUT_S
    out = tmp_path / "out"
    demo = Demo(domain_id, out, "--speedup", "1", "--bag")
    assert demo.seen("trigger 1 (", DEMO_TIMEOUT_S), demo.text[-3000:]
    os.killpg(demo.popen.pid, signal.SIGINT)
    assert demo.finish(STOP_TIMEOUT_S) == 1 and "Traceback" not in demo.text, demo.text[-3000:]
    lines = [ln for ln in demo.text.replace("\r", "\n").splitlines() if ln.strip()]
    assert lines[-1] == "verdict: FAIL: interrupted (SIGINT)", demo.text[-3000:]
    messages, _ = read_bag(out / "bag")
    assert {k: v["count"] for k, v in metadata(out / "bag").items()} == {k: len(v) for k, v in messages.items()}
    assert len(messages["/fleet/replan"]) == 1 and messages["/uav1/odom"]


def test_bag_refused_at_start_with_the_install_hint_when_rosbags_is_missing(tmp_path):
    import subprocess
    import sys
    # A child whose import path lost site-packages once the demo module is loaded: rosbags
    # (never imported before --bag asks for it) is then missing, as without the extra.
    script = ("import sys; from bcbs_ros import demo; "
              "sys.path[:] = [p for p in sys.path if 'site-packages' not in p]; "
              f"demo.main(['--out', {str(tmp_path)!r}, '--bag'])")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2, run.stderr
    assert "pip install 'bcbs_ros[bag]'" in run.stderr and not (tmp_path / "bag").exists()
    assert not (tmp_path / "logs").exists()  # refused before anything started


def _stamps_s(records, stamp_of):
    s = [stamp_of(m) for _, m in records]
    return (max(s) - min(s)) * 1e-9


def test_a_demo_flight_with_bag_records_every_topic_and_an_independent_reader_decodes_it(short_mission):
    out, text, code = short_mission.out, short_mission.text, short_mission.code
    # The flight's own verdict is test_demo.py's business (a machine loaded enough to make a
    # solve late fails it): here the bag must hold whatever the flight did.
    assert "Traceback" not in text and code in (0, 1), text[-3000:]
    every = f"{len(EXPECTED)} of {len(EXPECTED)} topics"
    assert f"bag: {out / 'bag'} (" in text and every in text, text[-3000:]
    summary = json.loads((out / "demo_summary.json").read_text())
    assert "T_s" in summary, summary  # the flight was flown to its end
    messages, schemas = read_bag(out / "bag")
    assert schemas == {k: ros_type_name(v) for k, v in EXPECTED.items()}
    meta = metadata(out / "bag")
    assert {k: v["type"] for k, v in meta.items()} == schemas
    assert {k: v["count"] for k, v in meta.items()} == {k: len(v) for k, v in messages.items()}

    # Plans: exactly the ones the summary reports (a resent copy is the same plan).
    plans = []
    for _, msg in messages["/fleet/plan"]:
        plan = codec.decode_plan(msg)
        if not (plans and plans[-1].same_as(plan)):
            plans.append(plan)
    assert [p.duration_s for p in plans] == pytest.approx(summary["T_s"]) and plans
    assert len(messages["/fleet/replan"]) == len(summary["triggers"]) == 2 and messages["/fleet/plan_markers"]
    answers = {kv.get("trigger") for _, msg in messages["/diagnostics"] for st in msg.status
               if st.name == codec.PLANNER_STATUS_NAME for kv in [{v.key: v.value for v in st.values}]}
    assert {"1", "2"} <= answers  # the planner's answer to each trigger, OK or not
    assert messages["/clock"] and messages["/rosout"]
    for u in IDS:
        setpoints = messages[f"/{u}/command/trajectory"]
        span = _stamps_s(setpoints, lambda m: codec.decode_setpoint(m).stamp_ns)
        assert LOW * SETPOINT_HZ * span <= len(setpoints) <= 1.2 * SETPOINT_HZ * span + 1, (u, len(setpoints), span)
        assert abs(len(messages[f"/{u}/command/feedforward"]) - len(setpoints)) <= 0.1 * len(setpoints) + 5
        odometry = messages[f"/{u}/odom"]
        span = _stamps_s(odometry, lambda m: codec.decode_odometry(m).stamp_ns)
        assert LOW * ODOMETRY_HZ * span <= len(odometry) <= 1.2 * ODOMETRY_HZ * span + 1, (u, len(odometry), span)
        assert "plan" in [m.data for _, m in messages[f"/{u}/command/mode"]]
    # The sim time of the last odometry lies past the final plan's end: the whole flight is in.
    assert max(codec.decode_odometry(m).stamp_ns for _, m in messages["/uav1/odom"]) * 1e-9 >= summary["arrival_due_s"]
