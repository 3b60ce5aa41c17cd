"""``ros2 run`` layout after colcon build (issue 3, behaviour 5) and parameter refusals."""
import os
from pathlib import Path

import pytest
from colcon_build import colcon_install as build_install
from ros_fleet import set_parameter

EXECUTABLES = ("planner", "follower", "sim_uav", "sim_clock")


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    """colcon build of a copy of the package sources (the repo's .venv stays out)."""
    return build_install(tmp_path_factory.mktemp("colcon"))


def test_colcon_build_installs_every_executable_where_ros2_run_looks(colcon_install, ros_env, monkeypatch):
    from ament_index_python.packages import get_package_prefix, get_package_share_directory
    prefix_path = os.pathsep.join([str(colcon_install / "bcbs_ros"), ros_env["AMENT_PREFIX_PATH"]])
    monkeypatch.setenv("AMENT_PREFIX_PATH", prefix_path)
    prefix = Path(get_package_prefix("bcbs_ros"))
    assert prefix == colcon_install / "bcbs_ros"
    lib = prefix / "lib" / "bcbs_ros"
    for name in EXECUTABLES:
        assert os.access(lib / name, os.X_OK), name
    share = Path(get_package_share_directory("bcbs_ros"))
    assert (share / "msg_schemas" / "fleet_plan.schema.json").is_file()
    assert (share / "scenarios" / "case1.yaml").is_file()
    for name in ("planner", "follower", "sim_uav", "sim_clock", "case1_fleet"):
        assert (share / "config" / f"{name}.yaml").is_file(), name
    assert (share / "launch" / "sim_fleet.launch.py").is_file()
    assert (share / "rviz" / "fleet.rviz").is_file()


def test_each_installed_executable_starts_and_stops_cleanly(colcon_install, ros_env, launch, probe):
    site = next((colcon_install / "bcbs_ros" / "lib").glob("python3*/site-packages"))
    env = dict(ros_env, AMENT_PREFIX_PATH=os.pathsep.join([str(colcon_install / "bcbs_ros"),
                                                           ros_env["AMENT_PREFIX_PATH"]]),
               PYTHONPATH=str(site))
    lib = colcon_install / "bcbs_ros" / "lib" / "bcbs_ros"
    for name in EXECUTABLES:
        with launch(cmd=[str(lib / name)], env=env, label=f"installed_{name}") as proc:
            probe.wait_for(lambda: name in probe.node.get_node_names() or not proc.alive(),
                           60.0, f"node {name} in the graph")
            assert proc.alive(), proc.output()
        assert proc.popen.returncode == 0, proc.output()


@pytest.mark.parametrize("node, params, words", [
    ("follower", {"rate_hz": -5.0}, ["rate_hz", "-5.0"]),
    ("sim_uav", {"v_max_mps": 10.0}, ["v_max_mps", "must exceed v_min_mps"]),
    ("planner", {"uav_ids": ["uav1", "uav1"]}, ["uav_ids", "unique"]),
    ("planner", {"optimizer": "ipopt"}, ["optimizer", "ipopt", "'slsqp', 'interior'"]),
    ("planner", {"replan_scope": "all"}, ["replan_scope", "all", "'fleet', 'named'"]),
    ("follower", {"uav_id": "9lives"}, ["uav_id", "ROS name"]),
])
def test_bad_start_parameters_are_refused_with_a_reason(launch, node, params, words):
    with launch(node, params, expect_exit=2) as proc:
        proc.popen.wait(timeout=60)
    assert proc.popen.returncode == 2, proc.output()
    for w in words:
        assert w in proc.output(), (w, proc.output())


def test_bad_runtime_parameter_is_refused_and_the_old_value_kept(launch, probe):
    with launch("planner", {}) as proc:
        probe.wait_for(lambda: "planner" in probe.node.get_node_names(), 60.0, "planner up")
        result = set_parameter(probe, "planner", "v_min_mps", 40.0)
        assert not result.successful and "must exceed v_min_mps" in result.reason, result
        result = set_parameter(probe, "planner", "separation_m", -1.0)
        assert not result.successful and "separation_m" in result.reason, result
        result = set_parameter(probe, "planner", "separation_m", 250.0)
        assert result.successful
        result = set_parameter(probe, "planner", "optimizer", "IPOPT")
        assert not result.successful and "optimizer" in result.reason and "IPOPT" in result.reason, result
        result = set_parameter(probe, "planner", "optimizer", "interior")
        assert result.successful
        assert proc.alive()
