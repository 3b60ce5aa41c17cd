"""The planner stays alive on the graph while its solver works (issue 16).

With ``solver_isolation`` ``process`` (the default) the solve runs in the planner's child
process: during a 50-UAV solve (SLSQP's QP holds the GIL for seconds at a time) the
heartbeats keep coming at about 1 Hz, saying busy, and its spent budget is answered
``budget_exceeded``; a solver child killed with SIGTERM is answered by name
(``solve_failed``, ``cause`` ``solver_process_died``) and replaced, and the next trigger
is answered. The plan in force (recovered from a state file) stays throughout. A SIGINT
during a solve stops the planner (exit code 0) and its solver child with it.
"""
import os
import select
import signal
import time

import numpy as np
from ros_fleet import Recorder, StraightOdometry, goals_of, record_heartbeats

from bcbs_ros.core.plan import FleetPlan
from bcbs_ros.core.scenario import circle_problem
from bcbs_ros.ros import plan_store

ERROR = 2
#: The fleet whose solve holds SLSQP's GIL for seconds at a time: the 50-UAV circle of the
#: scaling bench (R = 3 km: neighbouring starts 377 m apart).
N_UAVS = 50
RADIUS_M = 3000.0
#: Its solve budget, s: the solve does not finish within it (it is answered
#: budget_exceeded, by the solver or at the planner's hard deadline).
BUDGET_S = 5.0
#: Wall bound on an answer, s: the hard deadline (budget + 5 s) on a loaded machine.
ANSWER_BOUND_S = 120.0
#: Largest gap between two heartbeats during a solve, s: period 1 s plus the delays of a
#: loaded machine; a planner whose executor waits for the solver's GIL misses many.
HEARTBEAT_GAP_BOUND_S = 2.5


def _solver_children(pid: int) -> list:
    """Process ids whose parent is ``pid`` (the planner's solver child)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            except OSError:
                continue
            if ppid == pid:
                out.append(int(entry))
    return out


def _state_file_with_a_plan(path, problem, stamp_ns: int, duration_s: float = 100.0):
    """A state file holding one plan in force for ``problem``'s UAVs: each flies straight
    on from its start at its start velocity (degree 6); the planner starts with it."""
    share = np.linspace(0.0, 1.0, 7)[:, None]
    P = np.array([u.start.position + share * u.start.velocity * duration_s for u in problem.uavs])
    plan = FleetPlan(stamp_ns, tuple(u.id for u in problem.uavs), P, duration_s)
    plan_store.save_plans(path, [plan_store.StoredPlan(plan, 300.0)])
    return plan


def test_heartbeats_flow_during_a_long_solve_and_a_lost_solver_keeps_the_plan(launch, wall_probe, tmp_path):
    probe = wall_probe
    problem = circle_problem(N_UAVS, radius_m=RADIUS_M)
    ids = [u.id for u in problem.uavs]
    state = tmp_path / "state.json"
    plan_a = _state_file_with_a_plan(state, problem, probe.now_ns())
    stamp_a = f"{plan_a.stamp_ns * 1e-9:.9f}"
    rec = Recorder(probe, ids, commands=False)
    beats = record_heartbeats(probe)  # (monotonic s, busy)
    odometry = StraightOdometry(probe, problem.uavs, period_s=0.2, moving=False)
    goals, vels = goals_of(problem)
    # The starts are predicted by straight flight to the epoch: a short delay keeps them
    # apart (each UAV flies 25 m/s toward the centre).
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 10.0,
              "max_odom_age_s": 5.0, "solve_budget_s": BUDGET_S, "state_file": str(state)}
    with launch("planner", params) as planner:
        rec.wait_odometry(timeout=180.0)
        assert rec.heartbeats[-1][2]["plan_stamp"] == stamp_a  # the plan in force, from the file
        # A solve that holds the GIL for seconds: heartbeats at about 1 Hz all along,
        # saying busy; the budget is spent and the plan in force stays.
        t0 = time.monotonic()
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(1, ANSWER_BOUND_S)
        t1 = time.monotonic()
        assert level == ERROR and kv["event"] == "solve_failed" and kv["cause"] == "budget_exceeded", message
        assert f"solve_budget_s = {BUDGET_S:g} s exceeded" in message and kv["plan_stamp"] == stamp_a
        during = [t for t, _ in beats if t0 <= t <= t1]
        gaps = np.diff([t0] + during + [t1])
        assert gaps.max() < HEARTBEAT_GAP_BOUND_S, gaps
        assert sum(1 for t, busy in beats if t0 <= t <= t1 and busy == "true") >= int(BUDGET_S) - 1

        # The solver child killed during a solve: answered by name, the plan in force
        # kept, a new child started, and the planner still answers.
        # (The budget's own answer leaves the child; the hard deadline replaced it.)
        [child] = _solver_children(planner.popen.pid)
        n_beats = len(beats)
        rec.trigger(ids, goals, vels)
        probe.wait_for(lambda: any(b == "true" for _, b in beats[n_beats:]), 60.0, "a busy heartbeat")
        os.kill(child, signal.SIGTERM)
        level, message, kv = rec.wait_answer(2, ANSWER_BOUND_S)
        assert level == ERROR and kv["event"] == "solve_failed" and kv["cause"] == "solver_process_died", message
        assert "ended by signal SIGTERM" in message and "plan in force kept" in message
        assert kv["plan_stamp"] == stamp_a
        [replacement] = _solver_children(planner.popen.pid)
        assert replacement != child
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(3, ANSWER_BOUND_S)
        assert kv["event"] == "solve_failed" and kv["cause"] == "budget_exceeded", message
        assert kv["plan_stamp"] == stamp_a
        assert all(p.same_as(plan_a) for p in rec.plans)  # only the recovered plan, re-published
        assert planner.alive()

        # SIGINT to the planner during a solve (the launcher's stop, on leaving this
        # block): it exits with code 0 (the launcher checks), and its child with it.
        n_beats = len(beats)
        rec.trigger(ids, goals, vels)
        probe.wait_for(lambda: any(b == "true" for _, b in beats[n_beats:]), 60.0, "a busy heartbeat")
        [last] = _solver_children(planner.popen.pid)
        last_fd = os.pidfd_open(last)  # turns readable when that process ends
    try:
        assert select.select([last_fd], [], [], ANSWER_BOUND_S)[0], "the solver child outlived the planner"
    finally:
        os.close(last_fd)
    odometry.close()
    print(f"{N_UAVS}-UAV solve, budget {BUDGET_S:g} s: {len(during)} heartbeats in {t1 - t0:.1f} s, "
          f"longest gap {gaps.max():.2f} s; {rec.answers(1)[-1][1]}")
