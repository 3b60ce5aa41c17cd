"""The multi-process harness of ``test/ros/`` (another engineer's), loaded for reuse.

``test/ros/conftest.py`` holds the domain-id lock, ``NodeProcess``, ``ros_args`` and the
``Probe``; ``test/ros/ros_fleet.py`` starts the case-1 fleet and measures it. Both are
imported from here (the conftest under its own module name, since every test directory
has a ``conftest``), both by the fault tests and by the fault-mission driver, which runs
outside pytest inside a network namespace.
"""
from __future__ import annotations

import importlib.util
import pathlib
import sys

ROS_TESTS = pathlib.Path(__file__).resolve().parent.parent / "ros"
if str(ROS_TESTS) not in sys.path:
    sys.path.insert(0, str(ROS_TESTS))


def _load(name: str, path: pathlib.Path):
    if name not in sys.modules:
        spec = importlib.util.spec_from_file_location(name, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[name] = module
        spec.loader.exec_module(module)
    return sys.modules[name]


harness = _load("bcbs_ros_test_harness", ROS_TESTS / "conftest.py")
import ros_fleet  # noqa: E402  (needs ROS_TESTS on sys.path)

__all__ = ["harness", "ros_fleet", "ROS_TESTS"]
