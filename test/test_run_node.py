"""The process wrapper of every executable (bcbs_ros.ros.run_node), without ROS processes."""
import time

from bcbs_ros.ros import SHUTDOWN_GRACE_S, _shut_down_within


def test_a_shutdown_that_shows_a_moment_after_the_spin_error_counts_as_a_stop():
    # Regression: a planner's spin raised take_message's RuntimeError on SIGINT while
    # rclpy.ok() still said True, and the process exited with code 1 (fault mission
    # cut12_late seed 4, 2026-12-15).
    states = iter([True, True, True, False])
    assert _shut_down_within(lambda: next(states), SHUTDOWN_GRACE_S, poll_s=0.001)


def test_a_spin_error_without_a_shutdown_is_still_a_failure():
    t0 = time.monotonic()
    assert not _shut_down_within(lambda: True, 0.05, poll_s=0.005)
    assert 0.05 <= time.monotonic() - t0 < 1.0


def test_an_already_shut_down_context_needs_no_wait():
    t0 = time.monotonic()
    assert _shut_down_within(lambda: False, 5.0)
    assert time.monotonic() - t0 < 0.1
