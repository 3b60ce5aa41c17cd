"""The multi-process harness itself (``test/ros/conftest.py``, shared through
:mod:`ros_harness`): an unclean node exit is named, and a probe error is raised, not
swallowed. Plain child processes stand in for nodes, so that each way of exiting can be
made on purpose."""
import subprocess
import sys

import pytest
from ros_harness import harness

#: Child programs: each prints "ready" once its signal handling is in place.
_READY = "print('ready', flush=True)\n"
CLEAN = "import time\ntry:\n    " + _READY + "    time.sleep(600)\nexcept KeyboardInterrupt:\n    raise SystemExit(0)\n"
TRACEBACK_AT_SIGINT = _READY + "import time\ntime.sleep(600)\n"
IGNORES_SIGINT = "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\n" + _READY + "time.sleep(600)\n"
EXITS_AT_ONCE = _READY + "raise SystemExit({code})\n"


def _start(tmp_path, program, expect_exit=0):
    """A NodeProcess running ``program``, once it is ready."""
    popen = subprocess.Popen([sys.executable, "-c", program], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             stdin=subprocess.DEVNULL, text=True)
    assert popen.stdout.readline().strip() == "ready"
    return harness.NodeProcess(popen, tmp_path / "child.log", "child", expect_exit)


def test_a_clean_exit_at_sigint_passes(tmp_path):
    proc = _start(tmp_path, CLEAN)
    assert proc.stop() == 0 and proc.stopped_by == "SIGINT"
    assert proc.exit_problem() is None


@pytest.mark.parametrize("program, words", [
    (TRACEBACK_AT_SIGINT, "at SIGINT"),
    (IGNORES_SIGINT, "after SIGTERM"),
    (EXITS_AT_ONCE.format(code=0), "exited on its own with code 0 before the test stopped it"),
])
def test_each_unclean_exit_is_named(tmp_path, program, words):
    proc = _start(tmp_path, program)
    if program.startswith(_READY + "raise"):
        proc.popen.wait(timeout=30.0)
    proc.stop()
    problem = proc.exit_problem()
    assert problem is not None and words in problem and problem.startswith("child "), problem


def test_a_node_that_must_refuse_to_start_is_checked_for_that_code(tmp_path):
    for code, ok in ((2, True), (0, False), (1, False)):
        proc = _start(tmp_path, EXITS_AT_ONCE.format(code=code), expect_exit=2)
        proc.popen.wait(timeout=30.0)
        proc.stop()
        assert (proc.exit_problem() is None) == ok, (code, proc.exit_problem())


def test_a_node_the_test_ends_itself_is_left_to_the_test(tmp_path):
    proc = _start(tmp_path, TRACEBACK_AT_SIGINT)
    assert proc.end_with(harness.signal.SIGTERM, timeout=30.0) == -harness.signal.SIGTERM
    proc.stop()
    assert proc.exit_problem() is None


def test_an_error_in_the_probe_spin_thread_is_raised_by_wait_for_not_a_timeout(ros_env):
    probe = harness.Probe(use_sim_time=False)
    try:
        def broken_timer():
            raise ValueError("broken timer callback")
        probe.node.create_timer(0.05, broken_timer)
        with pytest.raises(RuntimeError, match="broken timer callback") as info:
            probe.wait_for(lambda: False, 60.0, "something that never comes")
        assert "spin" in str(info.value)
    finally:
        probe.close()  # already raised by wait_for: not raised again


def test_an_error_no_wait_for_saw_is_raised_at_close(ros_env):
    probe = harness.Probe(use_sim_time=False)
    fired = harness.threading.Event()

    def broken_timer():
        fired.set()
        raise ValueError("unseen")
    probe.node.create_timer(0.05, broken_timer)
    assert fired.wait(timeout=60.0)
    probe._thread.join(timeout=30.0)  # the spin thread ends on the error
    with pytest.raises(RuntimeError, match="unseen"):
        probe.close()


def test_a_probe_closes_quietly_when_nothing_failed(ros_env):
    probe = harness.Probe(use_sim_time=False)
    ticks = []
    probe.node.create_timer(0.01, lambda: ticks.append(1))
    probe.wait_for(lambda: len(ticks) >= 5, 60.0, "timer ticks")
    probe.close()
    assert probe.errors == []
