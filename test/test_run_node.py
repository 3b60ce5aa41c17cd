"""The process wrapper of every executable (bcbs_ros.ros.run_node), without ROS processes."""
import time

from bcbs_ros.ros import SHUTDOWN_GRACE_S, _shut_down_within

#: Wall bounds, s, generous for a loaded machine: each is far from the behaviour it
#: tells apart (returning at once, waiting out the timeout, hanging).
GIVES_UP_WITHIN_S = 5.0
LONG_TIMEOUT_S = 60.0


def test_a_shutdown_that_shows_a_moment_after_the_spin_error_counts_as_a_stop():
    # Regression: a planner's spin raised take_message's RuntimeError on SIGINT while
    # rclpy.ok() still said True, and the process exited with code 1 (at the end of a
    # fault mission).
    states = iter([True, True, True, False])
    assert _shut_down_within(lambda: next(states), SHUTDOWN_GRACE_S, poll_s=0.001)


def test_a_spin_error_without_a_shutdown_is_still_a_failure():
    t0 = time.monotonic()
    assert not _shut_down_within(lambda: True, 0.05, poll_s=0.005)
    # It waited the timeout out, and then gave up rather than hang.
    assert 0.05 <= time.monotonic() - t0 < GIVES_UP_WITHIN_S


def test_an_already_shut_down_context_needs_no_wait():
    t0 = time.monotonic()
    assert _shut_down_within(lambda: False, LONG_TIMEOUT_S)
    assert time.monotonic() - t0 < LONG_TIMEOUT_S / 6


#: A node whose destruction blocks in C with the GIL held, as rmw_destroy_node can when
#: Fast DDS deadlocks: ctypes.PyDLL keeps the GIL through the call. It stops itself with
#: SIGINT once spinning.
_STUCK_NODE = r"""
import ctypes, os, signal
from rclpy.node import Node
from bcbs_ros.ros import run_node

class Stuck(Node):
    def __init__(self):
        super().__init__("stuck_at_exit")
        self.create_timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))

    def destroy_node(self):
        ctypes.PyDLL(None).sleep(600)

raise SystemExit(run_node(Stuck))
"""


def test_a_teardown_stuck_in_c_with_the_gil_held_still_ends_the_process():
    # Seen: a sim_clock spinning at half a core for half an hour after its SIGINT, inside
    # rmw_destroy_node; the Python-level destroy timeout never ran without the GIL.
    import os
    import subprocess
    import sys

    import pytest
    pytest.importorskip("rclpy")
    from bcbs_ros.ros import EXIT_WATCHDOG_S
    env = dict(os.environ, ROS_DOMAIN_ID="0", ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", _STUCK_NODE], env=env, capture_output=True, text=True,
                          timeout=EXIT_WATCHDOG_S + LONG_TIMEOUT_S)
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    assert "Timeout" in proc.stderr and "destroy_node" in proc.stderr, proc.stderr[-2000:]
    assert time.monotonic() - t0 >= EXIT_WATCHDOG_S  # the watchdog, not an early exit
