"""``rviz/fleet.rviz``: what can be checked without RViz (not installable here).

The file is YAML as RViz2 reads it; its Fixed Frame is the planner's; it shows
/fleet/plan_markers (both namespaces) and every case-1 UAV's odometry with
subscriptions that rclpy's QoS rules match to this package's publishers; setup.py
installs it under share/bcbs_ros/rviz/. That RViz2 draws it is not tested here.
"""
import pathlib

import pytest
import yaml

pytest.importorskip("rclpy")

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSCompatibility, QoSProfile,  # noqa: E402
                       ReliabilityPolicy, qos_check_compatible)

from bcbs_ros.core.scenario import load_scenario  # noqa: E402
from bcbs_ros.ros import qos  # noqa: E402
from bcbs_ros.ros.markers import LOITER_NAMESPACE, PLAN_NAMESPACE  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[1]
CONFIG = REPO / "rviz" / "fleet.rviz"
#: RViz2's names of the QoS policies in a display's Topic block.
RELIABILITY = {"Reliable": ReliabilityPolicy.RELIABLE, "Best Effort": ReliabilityPolicy.BEST_EFFORT}
DURABILITY = {"Volatile": DurabilityPolicy.VOLATILE, "Transient Local": DurabilityPolicy.TRANSIENT_LOCAL}


def _manager():
    return yaml.safe_load(CONFIG.read_text())["Visualization Manager"]


def _displays(cls):
    return [d for d in _manager()["Displays"] if d["Class"] == f"rviz_default_plugins/{cls}"]


def _subscription(topic_block) -> QoSProfile:
    assert topic_block["History Policy"] == "Keep Last"
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=int(topic_block["Depth"]),
                      reliability=RELIABILITY[topic_block["Reliability Policy"]],
                      durability=DURABILITY[topic_block["Durability Policy"]])


def _matches(publisher: QoSProfile, subscription: QoSProfile) -> bool:
    # WARNING, not OK, is all rclpy can say while liveliness (left to the system default
    # on both sides) is unknown; ERROR is a policy that cannot match.
    return qos_check_compatible(publisher, subscription)[0] != QoSCompatibility.ERROR


def test_fixed_frame_is_map_and_a_grid_is_drawn():
    assert _manager()["Global Options"]["Fixed Frame"] == "map"
    assert len(_displays("Grid")) == 1


def test_plan_markers_display_matches_the_planner_publisher_and_shows_both_namespaces():
    (display,) = _displays("MarkerArray")
    assert display["Enabled"] is True and display["Topic"]["Value"] == "/fleet/plan_markers"
    assert _matches(qos.MARKERS, _subscription(display["Topic"]))
    assert display["Namespaces"] == {PLAN_NAMESPACE: True, LOITER_NAMESPACE: True}


def test_odometry_displays_match_the_simulators_best_effort_publishers():
    displays = _displays("Odometry")
    ids = [u.id for u in load_scenario("case1").uavs]
    assert [d["Topic"]["Value"] for d in displays] == [f"/{u}/odom" for u in ids]
    for d in displays:
        assert _matches(qos.ODOMETRY, _subscription(d["Topic"]))


def test_the_rviz_defaults_would_match_markers_but_not_odometry():
    """Why the file sets the odometry QoS: RViz's default subscription (reliable,
    volatile) gets the markers (re-published) and no odometry at all."""
    default = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
    assert _matches(qos.MARKERS, default)
    assert not _matches(qos.ODOMETRY, default)


def test_setup_installs_the_config_under_share_rviz(monkeypatch):
    run_setup = pytest.importorskip("distutils.core").run_setup  # setuptools' shim from Python 3.12
    monkeypatch.chdir(REPO)
    dist = run_setup("setup.py", stop_after="init")
    assert ("share/bcbs_ros/rviz", ["rviz/fleet.rviz"]) in dist.data_files
