"""Paper case 1 flown closed-loop, every node its own process (issue 3, behaviours 1 and 2)."""
import re
from dataclasses import replace

import numpy as np
import pytest
from ros_fleet import FOLLOWER_HZ, SPEEDUP, Recorder, case1, fleet, goals_of, set_parameter

from visualization_msgs.msg import Marker, MarkerArray

from bcbs_ros.core.solver import solve
from bcbs_ros.ros import qos
from bcbs_ros.ros.markers import PLAN_NAMESPACE

#: Wall seconds allowed per sim second beyond the nominal speed-up (a loaded 2-core CI).
SLACK = 4.0


def _wall(sim_s):
    return 60.0 + SLACK * sim_s / SPEEDUP


def advanced(problem, t_s):
    """The problem with start k moved along its start velocity for t_s[k] seconds."""
    uavs = tuple(replace(u, start=replace(u.start, position_m=tuple(u.start.position + u.start.velocity * dt)))
                 for u, dt in zip(problem.uavs, t_s))
    return replace(problem, uavs=uavs)


def test_case1_closed_loop_arrives_together_separated_and_tracked(launch, probe):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids)
    markers_seen = probe.record("/fleet/plan_markers", MarkerArray, qos.MARKERS)
    # Real time until the plan is out (a 1 s start delay), then SPEEDUP: the plan starts
    # about a second of straight flight from the Table 1 states.
    with fleet(launch, problem, speedup=1.0, planner_params={"start_delay_s": 1.0},
               recorder=rec) as procs:
        probe.wait_for(lambda: probe.node.count_subscribers("/fleet/replan") >= 1, 60.0, "planner up")
        # The clock holds until every node is up and the probe hears every simulator; each
        # simulator starts from its Table 1 state at its first tick.
        rec.wait_odometry()
        first = {u: rec.odom[u][0] for u in ids}
        along_first = {}  # m flown along the Table 1 heading at the first sample heard
        for u in problem.uavs:
            # On the straight line from the Table 1 state, no further along it than the
            # sample's time allows. (Usually the first tick's sample, the state itself; but
            # the gate matches the probe's reader only, and a simulator's writer that had
            # not yet matched it sent its first best-effort samples to nobody: a full-suite
            # run's first sample was 2.6 m along.)
            sample = first[u.id]
            assert sample.stamp_ns <= 1_000_000_000
            offset = sample.position_m - u.start.position
            along = float(offset @ u.start.velocity) / u.start.speed_mps
            lateral = float(np.linalg.norm(offset - along * u.start.velocity / u.start.speed_mps))
            assert -1e-9 <= along <= u.start.speed_mps * sample.stamp_ns * 1e-9 + 0.01, (u.id, along)
            assert lateral < 0.01, (u.id, lateral)
            along_first[u.id] = along
        positions, velocities = goals_of(problem)
        rec.trigger(ids, positions, velocities)
        status = rec.wait_answer(1)
        assert status[0] == 0, status
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the plan")[-1]
        set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
        kv = status[2]
        assert kv["plan_stamp"] == f"{plan.stamp_ns * 1e-9:.9f}"
        assert float(kv["T_s"]) == pytest.approx(plan.duration_s, abs=1e-3)
        assert float(kv["certified_min_separation_m"]) >= problem.separation_m
        assert float(kv["solve_time_ms"]) > 0 and int(kv["iterations"]) > 0
        markers = probe.wait_for(lambda: markers_seen, 30.0, "plan markers")[-1]
        assert markers.markers[0].action == Marker.DELETEALL
        curves = [m for m in markers.markers if m.ns == PLAN_NAMESPACE]
        assert [m.type for m in curves] == [Marker.LINE_STRIP] * 3
        assert [m.text for m in curves] == ids
        t0, T = plan.stamp_ns, plan.duration_s
        # Until t0 the UAVs hold straight flight: the plan is the paper's case 1 from the
        # Table 1 states carried along their headings to t0, counted from the sim's first
        # tick: the first sample heard may be a later one, already along (regression: a
        # full-suite run of 2026-12-15 counted from that sample's stamp and its offline T
        # came out 0.106 s longer than the planner's, what 2.6 m at 25 m/s is worth).
        flown_s = [(t0 - first[u.id].stamp_ns) * 1e-9 + along_first[u.id] / u.start.speed_mps
                   for u in problem.uavs]
        offline = solve(advanced(problem, flown_s))
        assert T == pytest.approx(offline.T_s, abs=0.05)
        for k, u in enumerate(problem.uavs):
            np.testing.assert_allclose(plan.control_points_of(u.id)[0], offline.control_points[k][0], atol=0.1)
        end = t0 + int((T + 5.0) * 1e9)
        rec.wait_sim_time(end, _wall(t0 * 1e-9 + T + 20.0))
        for name, p in procs.items():
            assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"
        # The sims' setpoint-age record (sim_uav): the followers tick at FOLLOWER_HZ, so
        # every 10 s window flies on a setpoint about one follower period old.
        for u in ids:
            ages = [int(a) for a in re.findall(r"setpoint age up to (-?\d+) ms", procs[f"sim_{u}"].output())]
            assert len(ages) >= 10, procs[f"sim_{u}"].output()[-2000:]
            assert min(ages) >= 0.75e3 / FOLLOWER_HZ, ages
    arrivals = [rec.arrival(u.id, u.goal.position, t0, t0 + int((T + 5.0) * 1e9)) for u in problem.uavs]
    times = [a[0] for a in arrivals]
    misses = [a[1] for a in arrivals]
    sep = rec.min_separation(t0, t0 + int(T * 1e9))
    errors = [rec.tracking_error(u, t0, t0 + int(T * 1e9)) for u in ids]
    print(f"case 1 closed loop: T = {T:.3f} s, arrival spread {max(times) - min(times):.3f} s, "
          f"miss {max(misses):.2f} m, min separation {sep:.1f} m, tracking error {max(errors):.3f} m")
    assert max(misses) < 10.0, arrivals
    assert max(times) - min(times) < 1.0, arrivals
    assert abs(np.mean(times) - (t0 * 1e-9 + T)) < 1.0, arrivals
    assert sep >= problem.separation_m - 10.0, sep
    assert max(errors) < 5.0, errors


def test_mid_flight_reallocation_swaps_goals_without_a_jump(launch, probe):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids)
    with fleet(launch, problem, planner_params={"start_delay_s": 1.0}, speedup=1.0) as procs:
        probe.wait_for(lambda: probe.node.count_subscribers("/fleet/replan") >= 1, 60.0, "planner up")
        rec.wait_odometry()
        positions, velocities = goals_of(problem)
        rec.trigger(ids, positions, velocities)
        assert rec.wait_answer(1)[0] == 0
        set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
        first = probe.wait_for(lambda: rec.plans, 30.0, "the first plan")[-1]
        # At t = 60 s into the first plan, uav2 and uav3 swap goals (uav1 keeps its own).
        rec.wait_sim_time(first.stamp_ns + 60_000_000_000, _wall(80.0))
        swapped_p, swapped_v = positions.copy(), velocities.copy()
        swapped_p[[1, 2]], swapped_v[[1, 2]] = positions[[2, 1]], velocities[[2, 1]]
        # Swap replans measured 0.2-2.5 s alone (one 7.3 s) on this loaded machine, more
        # while eight nodes run beside the solver: slow sim time to x0.05 until the plan is
        # out, so the 1 s start delay is 20 wall seconds (the fleet keeps flying; replan
        # latency is measured by bench/bench_replan_latency.py).
        set_parameter(probe, "sim_clock", "speedup", 0.05)
        rec.trigger(ids, swapped_p, swapped_v)
        status = rec.wait_answer(2)
        assert status[0] == 0, status
        second = probe.wait_for(lambda: len(rec.plans) >= 2 and rec.plans, 30.0, "the second plan")[-1]
        set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
        t1, T1 = second.stamp_ns, second.duration_s
        rec.wait_sim_time(t1 + int((T1 + 5.0) * 1e9), _wall(T1 + 40.0))
        for name, p in procs.items():
            assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"

    starts, jumps = [], []
    for k, uid in enumerate(ids):
        t, p = rec.track(uid)
        at_switch = np.array([np.interp(t1, t, p[:, i]) for i in range(3)])
        starts.append(float(np.linalg.norm(second.control_points_of(uid)[0] - at_switch)))
        jumps.append(rec.switch_jump(uid, t1))
    arrivals = [rec.arrival(uid, swapped_p[k], t1, t1 + int((T1 + 5.0) * 1e9)) for k, uid in enumerate(ids)]
    times = [a[0] for a in arrivals]
    sep = rec.min_separation(first.stamp_ns, t1 + int(T1 * 1e9))
    errors = [rec.tracking_error(u, first.stamp_ns, t1 + int(T1 * 1e9)) for u in ids]
    print(f"reallocation: T' = {T1:.3f} s from t = {(t1 - first.stamp_ns) * 1e-9:.1f} s into the first plan, "
          f"start offsets {np.round(starts, 3)} m, jumps {np.round(jumps, 3)} m, arrivals {arrivals}, "
          f"min separation {sep:.1f} m, tracking errors {np.round(errors, 3)} m")
    # The new plan starts from where the UAVs are (within their tracking error), and the
    # commanded position does not jump at the switch.
    assert max(starts) < 5.0
    assert max(jumps) < 1.0
    assert max(a[1] for a in arrivals) < 10.0, arrivals
    assert max(times) - min(times) < 1.0, arrivals
    assert sep >= problem.separation_m - 10.0, sep
    assert max(errors) < 5.0, errors
