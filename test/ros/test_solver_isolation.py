"""The planner stays alive on the graph while its solver works (issue 16).

With ``solver_isolation`` ``process`` (the default) the solve runs in the planner's child
process: during a solve of several seconds (the 24-UAV circle) the heartbeats keep coming
at about 1 Hz, saying busy; a solver child killed with SIGTERM is answered by name
(``solve_failed``, ``cause`` ``solver_process_died``) and replaced, and a spent budget
is answered ``budget_exceeded``; each time the plan in force stays and the next trigger
is planned.
"""
import os
import signal
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from ros_fleet import Recorder, StraightOdometry, goals_of, set_parameter

from bcbs_ros.core.scenario import circle_problem
from bcbs_ros.ros import codec, qos

ERROR = 2
#: The fleet whose solve takes seconds: the 24-UAV circle of the scaling bench, R = 3 km.
N_UAVS = 24
#: Wall bound on one 24-UAV solve on a loaded 2-core machine, s.
SOLVE_BOUND_S = 600.0
#: Largest gap between two heartbeats during a solve, s: period 1 s plus the delays of a
#: loaded machine; a planner whose executor waits for the solver's GIL misses many.
HEARTBEAT_GAP_BOUND_S = 2.5
#: Least solve time for the heartbeat check to mean something, s.
LONG_SOLVE_S = 3.0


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


def test_heartbeats_flow_during_a_long_solve_and_a_lost_solver_keeps_the_plan(launch, wall_probe):
    probe = wall_probe
    problem = circle_problem(N_UAVS, radius_m=3000.0)
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    beats = []  # (monotonic s, busy)
    probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS, lambda m: beats.extend(
        (time.monotonic(), {v.key: v.value for v in st.values}.get("busy")) for st in m.status
        if st.name == codec.PLANNER_STATUS_NAME and any(v.key == "event" and v.value == "heartbeat"
                                                         for v in st.values)))
    odometry = StraightOdometry(probe, problem.uavs, period_s=0.2, moving=False)
    goals, vels = goals_of(problem)
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": SOLVE_BOUND_S,
              "max_odom_age_s": 5.0}
    with launch("planner", params) as planner:
        rec.wait_odometry(timeout=180.0)
        [child] = _solver_children(planner.popen.pid)

        # A solve of several seconds: heartbeats at about 1 Hz all along, saying busy.
        t0 = time.monotonic()
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(1, SOLVE_BOUND_S)
        t1 = time.monotonic()
        assert level == 0 and kv["event"] == "plan_published", message
        solve_s = float(kv["solve_time_ms"]) / 1e3
        assert solve_s >= LONG_SOLVE_S, f"the {N_UAVS}-UAV solve took {solve_s:.2f} s: pick a longer problem"
        plan_a = probe.wait_for(lambda: rec.plans, 30.0, "plan A")[-1]
        stamp_a = kv["plan_stamp"]
        during = [t for t, _ in beats if t0 <= t <= t1]
        gaps = np.diff([t0] + during + [t1])
        assert gaps.max() < HEARTBEAT_GAP_BOUND_S, gaps
        assert sum(1 for t, busy in beats if t0 <= t <= t1 and busy == "true") >= int(solve_s) - 1

        # The solver child killed during a solve (goals moved: no warm start, a long solve):
        # answered by name, the plan in force kept, a new child started.
        n_beats = len(beats)
        rec.trigger(ids, goals + np.array([200.0, 0.0, 0.0]), vels)
        probe.wait_for(lambda: any(b == "true" for _, b in beats[n_beats:]), 60.0, "a busy heartbeat")
        os.kill(child, signal.SIGTERM)
        level, message, kv = rec.wait_answer(2, SOLVE_BOUND_S)
        assert level == ERROR and kv["event"] == "solve_failed" and kv["cause"] == "solver_process_died", message
        assert "ended by signal SIGTERM" in message and "plan in force kept" in message
        assert kv["plan_stamp"] == stamp_a
        [replacement] = _solver_children(planner.popen.pid)
        assert replacement != child

        # A spent budget: answered budget_exceeded, the plan in force kept.
        assert set_parameter(probe, "planner", "solve_budget_s", 1.0).successful
        rec.trigger(ids, goals + np.array([400.0, 0.0, 0.0]), vels)
        level, message, kv = rec.wait_answer(3, SOLVE_BOUND_S)
        assert level == ERROR and kv["event"] == "solve_failed" and kv["cause"] == "budget_exceeded", message
        assert "solve_budget_s = 1 s exceeded" in message and kv["plan_stamp"] == stamp_a
        assert len(rec.plans) == 1 and rec.plans[0].same_as(plan_a)
        assert planner.alive()
    odometry.close()
    print(f"{N_UAVS}-UAV solve {solve_s:.1f} s: {len(during)} heartbeats during it, longest gap {gaps.max():.2f} s")
