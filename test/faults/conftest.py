"""Fixtures of the fault tests (issue 5).

The multi-process harness of ``test/ros/conftest.py`` (domain ids, ``launch``, ``probe``)
is reused, not copied: it is loaded here under its own module name and its fixtures
re-exported, and ``test/ros`` is put on ``sys.path`` for ``ros_fleet``.
"""
from __future__ import annotations

import importlib.util
import pathlib
import sys

_ROS_TESTS = pathlib.Path(__file__).resolve().parent.parent / "ros"
if str(_ROS_TESTS) not in sys.path:
    sys.path.insert(0, str(_ROS_TESTS))


def _load_ros_harness():
    name = "bcbs_ros_test_harness"
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, _ROS_TESTS / "conftest.py")
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


harness = _load_ros_harness()
ros_env = harness.ros_env
launch = harness.launch
probe = harness.probe
