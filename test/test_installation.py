"""bcbs_ros.installation: the executables and params files found as ``ros2 run`` finds them.

An install prefix here is a directory laid out as colcon installs an ament_python package
(the index's marker file, ``lib/<package>/<executable>``, ``share/<package>/config``);
the ament index itself is read by ament_index_python, as ``ros2 run`` reads it.
"""
import os
import subprocess
import sys
from pathlib import Path

import pytest

from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.installation import find_installation

pytest.importorskip("ament_index_python")

REPO = Path(__file__).resolve().parents[1]


def _install_prefix(root: Path, executables=("planner",)) -> Path:
    """A prefix holding bcbs_ros: its ament index marker, executables that print their
    arguments, and a config directory."""
    (root / "share" / "ament_index" / "resource_index" / "packages").mkdir(parents=True)
    (root / "share" / "ament_index" / "resource_index" / "packages" / "bcbs_ros").write_text("")
    (root / "share" / "bcbs_ros" / "config").mkdir(parents=True)
    lib = root / "lib" / "bcbs_ros"
    lib.mkdir(parents=True)
    for name in executables:
        (lib / name).write_text(f"#!/bin/sh\necho {name} \"$@\"\n")
        (lib / name).chmod(0o755)
    return root


def test_an_indexed_install_runs_prefix_lib_package_executable_with_its_share_files(tmp_path, monkeypatch):
    other = tmp_path / "other"  # an earlier prefix without the package: skipped, as by ros2 run
    other.mkdir()
    prefix = _install_prefix(tmp_path / "install")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{other}:{prefix}:{sys.prefix}")
    installation = find_installation()
    assert installation.prefix == prefix
    cmd = installation.command("planner")
    assert cmd == [str(prefix / "lib" / "bcbs_ros" / "planner")]
    assert installation.params_file("config/planner.yaml") == prefix / "share" / "bcbs_ros" / "config" / "planner.yaml"
    out = subprocess.run(cmd + ["--ros-args", "-r", "__ns:=/uav1"], capture_output=True, text=True, timeout=30)
    assert out.returncode == 0 and out.stdout.split() == ["planner", "--ros-args", "-r", "__ns:=/uav1"]


def test_an_indexed_install_without_the_executable_is_refused_naming_its_path(tmp_path, monkeypatch):
    prefix = _install_prefix(tmp_path / "install", executables=())
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(prefix))
    with pytest.raises(InvalidInputError, match="follower") as exc:
        find_installation().command("follower")
    assert str(prefix / "lib" / "bcbs_ros" / "follower") in str(exc.value)


@pytest.mark.parametrize("prefix_path", [None, "", "{tmp}"], ids=["unset", "empty", "without_bcbs_ros"])
def test_without_an_indexed_install_nodes_run_as_modules_with_the_source_trees_files(tmp_path, monkeypatch,
                                                                                     prefix_path):
    if prefix_path is None:
        monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    else:
        monkeypatch.setenv("AMENT_PREFIX_PATH", prefix_path.format(tmp=tmp_path))
    installation = find_installation()
    assert installation.prefix is None
    assert installation.command("sim_uav") == [sys.executable, "-m", "bcbs_ros.ros.sim_uav"]
    assert installation.params_file("config/sim_uav.yaml") == REPO / "config" / "sim_uav.yaml"


def test_the_demo_with_an_install_lacking_an_executable_starts_no_node_and_fails_naming_it(tmp_path, monkeypatch,
                                                                                          capsys):
    from bcbs_ros import demo
    prefix = _install_prefix(tmp_path / "install", executables=("sim_clock", "sim_uav", "follower"))
    # demo.main applies its ROS environment to this process: restored after the test.
    for key in ("ROS_DOMAIN_ID", "ROS_LOG_DIR", "ROS_AUTOMATIC_DISCOVERY_RANGE"):
        if key in os.environ:
            monkeypatch.setenv(key, os.environ[key])
        else:
            monkeypatch.delenv(key, raising=False)
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{prefix}:{sys.prefix}")
    assert demo.main(["--out", str(tmp_path / "out"), "--domain-id", "0"]) == 1
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("verdict: FAIL: cannot start the fleet:") and "planner" in last, last
    assert str(prefix / "lib" / "bcbs_ros" / "planner") in last
    assert not list((tmp_path / "out" / "logs").glob("*.log"))  # no node was started
