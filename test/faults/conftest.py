"""Fixtures of the fault tests (issue 5).

The multi-process harness of ``test/ros/conftest.py`` (domain ids, ``launch``, ``probe``)
is reused, not copied: :mod:`ros_harness` loads it under its own module name and its
fixtures are re-exported here. ``netns`` gives a private network namespace per test.
"""
from __future__ import annotations

import pytest
from netns import NetNamespace, unavailable_reason
from ros_harness import harness

ros_env = harness.ros_env
launch = harness.launch
probe = harness.probe


@pytest.fixture
def netns():
    """A fresh network namespace (lo up, empty nftables chain), deleted afterwards."""
    reason = unavailable_reason()
    if reason:
        pytest.skip(reason)
    with NetNamespace.create() as ns:
        yield ns
