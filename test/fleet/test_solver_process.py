"""The solve in a child process (bcbs_ros.fleet.solver_process): the same result as in
this process, a hard deadline that stops and replaces the child, a killed child reported
by name and replaced, and a child that never outlives its parent."""
import os
import select
import signal
import subprocess
import sys
import textwrap
import threading

import numpy as np
import pytest

from bcbs_ros.core.result import SolveStatus
from bcbs_ros.core.scenario import circle_problem, load_scenario
from bcbs_ros.core.solver import SolverOptions, solve
from bcbs_ros.fleet.solver_process import (SolverProcess, SolverProcessClosed, SolverProcessDied,
                                           child_environment, deadline_margin_s, exit_text)

#: Wall bound on a process ending once it should, s (a loaded 2-core machine).
EXIT_BOUND_S = 30.0
#: The circle whose solve takes seconds (tens on a loaded machine) with SLSQP forced on
#: it (the large-fleet SQP solves it in under one): far past a 1 s deadline.
LONG_CIRCLE_UAVS = 24
LONG_OPTIONS = SolverOptions(large_fleet_optimizer="slsqp")


def _ended_within(pid: int, timeout_s: float) -> bool:
    """Whether process ``pid`` (any, not only a child of ours) ends within ``timeout_s``:
    a pidfd turns readable when it does."""
    try:
        fd = os.pidfd_open(pid)
    except ProcessLookupError:
        return True
    try:
        return bool(select.select([fd], [], [], timeout_s)[0])
    finally:
        os.close(fd)


@pytest.fixture
def solver():
    with SolverProcess(warm_up=False) as sp:
        yield sp


def test_the_child_returns_what_the_solve_in_this_process_returns(solver):
    problem = load_scenario("case1")
    ours, theirs = solve(problem, budget_s=60.0), solver.solve(problem, budget_s=60.0)
    assert theirs.status is ours.status is SolveStatus.CONVERGED
    assert theirs.T_s == ours.T_s and theirs.iterations == ours.iterations and theirs.uav_ids == ours.uav_ids
    for a, b in zip(ours.control_points, theirs.control_points):
        np.testing.assert_array_equal(a, b)
    assert theirs.report.ok and theirs.report.separation.min_lower_bound_m == ours.report.separation.min_lower_bound_m
    assert theirs.solve_time_s > 0.0 and solver.pid != os.getpid() and solver.restarts == 0


def test_the_plan_from_the_child_has_read_only_control_points_as_in_this_process(solver):
    theirs = solver.solve(load_scenario("case1"), budget_s=60.0)
    assert theirs.success and theirs.control_points
    for P in theirs.control_points:
        assert not P.flags.writeable
        with pytest.raises(ValueError):
            P[0, 0] = 0.0


def test_a_package_of_the_same_name_in_the_working_directory_does_not_shadow_ours(tmp_path, monkeypatch):
    # A planner started in a source checkout: ``python -m`` would put the directory first
    # on the child's sys.path, and the child would import that tree instead.
    (tmp_path / "bcbs_ros").mkdir()
    (tmp_path / "bcbs_ros" / "__init__.py").write_text("raise SystemExit(7)\n")
    monkeypatch.chdir(tmp_path)
    with SolverProcess(warm_up=False) as sp:
        result = sp.solve(load_scenario("case1"), budget_s=60.0)
        assert result.success and sp.restarts == 0, result.message


def test_the_child_environment_puts_a_source_root_first_and_leaves_a_site_directory_alone():
    std, venv = "/usr/lib/python3.12", "/ws/.venv/lib/python3.12/site-packages"
    path = ["/work/bench", "/opt/other", std, "/usr/lib/python3.12/lib-dynload", venv, "/src/editable"]
    env = {"PYTHONPATH": "/opt/other", "HOME": "/home/u"}
    # A source tree found before the standard library (a script's own directory, an inserted path): first.
    assert child_environment(env, "/src/ws", path, std) == {"PYTHONPATH": "/src/ws" + os.pathsep + "/opt/other",
                                                             "HOME": "/home/u"}
    assert child_environment({}, "/work/bench/", path, std) == {"PYTHONPATH": "/work/bench/"}
    # What the site set-up adds (site-packages, a .pth entry) it adds in the child too: not ahead of the stdlib.
    for root in (venv, "/src/editable/"):
        assert child_environment(env, root, path, std) == env
    assert env == {"PYTHONPATH": "/opt/other", "HOME": "/home/u"}  # the parent's is not touched
    assert child_environment(env, venv, ["/x"], std)["PYTHONPATH"].startswith(venv)  # stdlib not found: first


def test_a_bad_problem_is_answered_as_in_this_process(solver):
    ours, theirs = solve("not a problem"), solver.solve("not a problem")
    assert theirs.status is ours.status is SolveStatus.INVALID_INPUT and theirs.message == ours.message


def test_the_hard_deadline_stops_the_child_starts_another_and_the_next_solve_works():
    problem = circle_problem(LONG_CIRCLE_UAVS, radius_m=3000.0)
    # Deadline 1 s after the start of a solve whose own budget (600 s) would let it run on.
    with SolverProcess(warm_up=False, deadline_of=lambda budget_s: 1.0) as sp:
        sp.solve(load_scenario("case1"))  # ready: the deadline counts from a started child
        first = sp.pid
        result = sp.solve(problem, budget_s=600.0, options=LONG_OPTIONS)
        assert result.status is SolveStatus.BUDGET_EXCEEDED and not result.success, result.message
        assert result.message.startswith("solve_budget_s = 600 s exceeded: the solver process was stopped")
        assert 1.0 <= result.solve_time_s < EXIT_BOUND_S and result.uav_ids == tuple(u.id for u in problem.uavs)
        assert _ended_within(first, EXIT_BOUND_S)
        assert sp.pid != first and sp.restarts == 1
        again = sp.solve(load_scenario("case1"), budget_s=60.0)
        assert again.success and again.T_s == pytest.approx(solve(load_scenario("case1")).T_s, rel=0, abs=0)


def test_a_child_killed_with_sigterm_is_reported_by_name_and_replaced(solver):
    solver.solve(load_scenario("case1"))
    first = solver.pid
    os.kill(first, signal.SIGTERM)
    with pytest.raises(SolverProcessDied) as info:
        solver.solve(load_scenario("case1"))
    assert info.value.returncode == -signal.SIGTERM
    assert "ended by signal SIGTERM" in str(info.value) and "a new one was started" in str(info.value)
    assert solver.pid != first and solver.restarts == 1
    assert solver.solve(load_scenario("case1")).success


def test_close_ends_the_child_and_refuses_later_solves():
    sp = SolverProcess(warm_up=False)
    sp.solve(load_scenario("case1"))
    pid = sp.pid
    sp.close()
    assert _ended_within(pid, EXIT_BOUND_S) and sp.pid is None
    with pytest.raises(SolverProcessClosed):
        sp.solve(load_scenario("case1"))
    sp.close()  # idempotent


def test_close_from_another_thread_wakes_a_solve_in_progress():
    sp = SolverProcess(warm_up=False)
    sp.solve(load_scenario("case1"))
    pid = sp.pid
    raised = []

    def long_solve():
        try:
            sp.solve(circle_problem(LONG_CIRCLE_UAVS, radius_m=3000.0), options=LONG_OPTIONS)
        except SolverProcessClosed as exc:
            raised.append(exc)
    worker = threading.Thread(target=long_solve)
    worker.start()
    sp.close()
    worker.join(timeout=EXIT_BOUND_S)
    assert not worker.is_alive() and len(raised) == 1, raised
    assert _ended_within(pid, EXIT_BOUND_S)


_PARENT = """
import sys
from bcbs_ros.core.scenario import circle_problem
from bcbs_ros.core.solver import SolverOptions
from bcbs_ros.fleet.solver_process import SolverProcess
sp = SolverProcess(warm_up=False)
print(sp.pid, flush=True)
sp.solve(circle_problem({n}, radius_m=3000.0), options=SolverOptions(large_fleet_optimizer="slsqp"))
"""


def test_the_child_does_not_outlive_a_parent_ended_by_sigterm_during_a_solve():
    parent = subprocess.Popen([sys.executable, "-c", textwrap.dedent(_PARENT.format(n=LONG_CIRCLE_UAVS))],
                              stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert not _ended_within(child, 0.0)
        parent.send_signal(signal.SIGTERM)  # default action: no clean-up in the parent
        assert parent.wait(timeout=EXIT_BOUND_S) == -signal.SIGTERM
        assert _ended_within(child, EXIT_BOUND_S)
    finally:
        if parent.poll() is None:
            parent.terminate()
            parent.wait(timeout=EXIT_BOUND_S)
        parent.stdout.close()


def test_the_deadline_margin_and_exit_words():
    assert deadline_margin_s(1.0) == 5.0 and deadline_margin_s(20.0) == 10.0
    assert exit_text(-signal.SIGTERM) == "ended by signal SIGTERM" and exit_text(3) == "exited with code 3"
