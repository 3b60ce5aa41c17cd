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
