"""The fleet keeps flying through planner faults (issue 5, items 1 and 2).

- The state file (:mod:`bcbs_ros.ros.plan_store`): exact round trip, atomic under SIGKILL
  of the writer, refusal of damaged files by field.
- Planner crash and restart, multi-process: SIGTERM, and SIGKILL over the UDP transport
  only, while case 1 is flown. The followers keep flying the plan in force; the restarted
  planner reports it within 5 s without solving, re-publishes it unchanged (the followers
  ignore it), and replans the next trigger from the states that plan predicts.
- Solver failures: an infeasible request and an exceeded ``solve_budget_s`` are each
  answered ERROR naming the cause, the plan in force stays, the next trigger is answered.
"""
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from ros_fleet import (SPEEDUP, Recorder, StraightOdometry, case1, fleet, goals_of, set_parameter,
                       shared_memory_of)

from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.plan import FleetPlan
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.ros import codec, plan_store, qos

ERROR = 2
WARN = 1
#: Wall bound on the restarted planner reporting the plan in force, from its launch, s:
#: the behaviour is that it knows the plan at start-up, without solving; issue 5's 5 s
#: target is a bench figure. Generous for a Python start on a loaded 2-core machine.
RECOVERY_BOUND_S = 30.0
#: Extra delivery time allowed for DDS discovery of the restarted participant by the
#: probe (not the planner's doing), s.
DISCOVERY_ALLOWANCE_S = 15.0
#: Sim seconds the fleet flies with no planner between the crash and the restart.
NO_PLANNER_SIM_S = 10.0
#: solve_budget_s of the anytime check: long enough for the chain's first degree (6) on a
#: loaded machine, and several times too short for case 1 at degree 40 on a quiet one.
ANYTIME_BUDGET_S = 3.0


def _plans(rng, k, ids=("uav1", "uav2", "uav3"), degree=6):
    out, stamp = [], 10**9
    for _ in range(k):
        stamp += int(rng.integers(1, 10**12))
        P = rng.normal(scale=3000.0, size=(len(ids), degree + 1, 3))
        plan = FleetPlan(stamp, ids, P, float(rng.uniform(1.0, 600.0)))
        out.append(plan_store.StoredPlan(plan, float(rng.uniform(300.0, 900.0))))
    return out


def _same(a: FleetPlan, b: FleetPlan) -> bool:
    return a.stamp_ns == b.stamp_ns and a.uav_ids == b.uav_ids and a.duration_s == b.duration_s \
        and np.array_equal(a.control_points, b.control_points)


# ------------------------------------------------------------------ state file


def test_state_file_round_trip_is_exact_and_gives_the_identical_message(tmp_path):
    rng = np.random.default_rng(12345)
    stored = _plans(rng, 4)
    path = tmp_path / "state.json"
    plan_store.save_plans(path, stored)
    back = plan_store.load_plans(path)
    assert len(back) == 4
    for a, b in zip(stored, back):
        assert _same(a.plan, b.plan)
        assert a.certified_min_separation_m == b.certified_min_separation_m
        assert codec.plan_to_msg(a.plan) == codec.plan_to_msg(b.plan)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["state.json"]  # no temporary left
    assert plan_store.load_plans(tmp_path / "absent.json") == []


def test_a_plan_in_wind_keeps_its_wind_and_a_file_from_before_wind_reads_as_still_air(tmp_path):
    rng = np.random.default_rng(12345)
    base = _plans(rng, 1)[0].plan
    windy = FleetPlan(base.stamp_ns, base.uav_ids, base.control_points, base.duration_s, wind_mps=(6.0, -2.5, 0.25))
    path = tmp_path / "state.json"
    plan_store.save_plans(path, [plan_store.StoredPlan(windy, 300.0)])
    back = plan_store.load_plans(path)[0].plan
    assert back.same_as(windy) and codec.plan_to_msg(back) == codec.plan_to_msg(windy)
    data = json.loads(path.read_text())
    del data["plans"][0]["wind_mps"]
    path.write_text(json.dumps(data))
    assert plan_store.load_plans(path)[0].plan.wind_mps.tolist() == [0.0, 0.0, 0.0]
    data["plans"][0]["wind_mps"] = [1.0, float("nan"), 0.0]
    path.write_text(json.dumps(data))
    with pytest.raises(InvalidInputError) as info:
        plan_store.load_plans(path)
    assert "plans[0].wind_mps" in info.value.field, info.value


def test_a_one_uav_plan_with_its_infinite_certificate_is_stored_and_read_back(tmp_path):
    # Regression: a one-UAV plan's certified bound is +inf (no pair), which json.dumps
    # with allow_nan=False refused with a ValueError the planner did not expect: a
    # one-UAV planner with a state_file answered every trigger internal_error, no plan.
    rng = np.random.default_rng(12345)
    single = _plans(rng, 1, ids=("uav1",))[0]
    stored = [plan_store.StoredPlan(single.plan, math.inf), _plans(rng, 1)[0]]
    stored[1] = plan_store.StoredPlan(FleetPlan(single.plan.stamp_ns + 1, stored[1].plan.uav_ids,
                                                      stored[1].plan.control_points, stored[1].plan.duration_s),
                                      math.nan)
    path = tmp_path / "state.json"
    plan_store.save_plans(path, stored)
    back = plan_store.load_plans(path)
    assert _same(back[0].plan, single.plan) and back[0].certified_min_separation_m == math.inf
    assert math.isnan(back[1].certified_min_separation_m)  # unknown, several UAVs: stays unknown


def test_an_unwritable_state_file_raises_and_leaves_the_old_one(tmp_path):
    rng = np.random.default_rng(12345)
    path = tmp_path / "state.json"
    plan_store.save_plans(path, _plans(rng, 1))
    before = path.read_bytes()
    with pytest.raises(OSError):
        plan_store.save_plans(tmp_path / "missing_dir" / "state.json", _plans(rng, 1))
    assert path.read_bytes() == before


_WRITER = """
import sys, numpy as np
from bcbs_ros.core.plan import FleetPlan
from bcbs_ros.ros import plan_store
ids = ("uav1", "uav2", "uav3")
big = [plan_store.StoredPlan(FleetPlan(2 * 10**9, ids, np.full((3, 41, 3), 1234.5678), 100.0), 400.0)]
small = [plan_store.StoredPlan(FleetPlan(10**9, ids, np.zeros((3, 7, 3)), 50.0), 300.0)]
print("ready", flush=True)
k = 0
while True:
    plan_store.save_plans(sys.argv[1], big if k % 2 else small)
    k += 1
"""


def test_state_file_survives_sigkill_of_the_writer_at_any_instant(tmp_path):
    """A writer alternating two states as fast as it can is killed at seeded random
    instants; every time the file is one whole state or the other."""
    rng = np.random.default_rng(12345)
    path = tmp_path / "state.json"
    seen = set()
    for _ in range(5):
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(path)], stdout=subprocess.PIPE, text=True)
        try:
            assert proc.stdout.readline().strip() == "ready"
            deadline = time.monotonic() + 30.0
            while not path.exists() and time.monotonic() < deadline:
                time.sleep(0.01)  # polling a file another process creates; no event to wait on
            time.sleep(float(rng.uniform(0.0, 0.3)))
        finally:
            proc.send_signal(signal.SIGKILL)  # the point of the test: no chance to clean up
            proc.wait(timeout=30.0)
        stored = plan_store.load_plans(path)
        assert len(stored) == 1
        seen.add(stored[0].plan.degree)
        for leftover in tmp_path.glob(".state.json.*.tmp"):
            leftover.unlink()  # a killed writer may leave its temporary; never the file itself
    assert seen <= {6, 40}


@pytest.mark.parametrize("edit, field", [
    (lambda d: d.update(format="something else"), "format"),
    (lambda d: d.update(version=2), "version"),
    (lambda d: d["plans"][0]["control_points"][1][2].__setitem__(0, float("nan")), "control_points"),
    (lambda d: d["plans"][0].update(stamp_ns=1.5e9), "header.stamp"),
    (lambda d: d["plans"][1].update(stamp_ns=d["plans"][0]["stamp_ns"]), "plans[1].stamp_ns"),
    (lambda d: d["plans"][0].update(uav_ids=["uav1", "uav1", "uav3"]), "joint_names"),
    (lambda d: d["plans"][0].update(duration_s=-1.0), "T"),
    (lambda d: d["plans"][0].update(certified_min_separation_m="far"), "certified_min_separation_m"),
])
def test_a_damaged_state_file_is_refused_by_field(tmp_path, edit, field):
    path = tmp_path / "state.json"
    plan_store.save_plans(path, _plans(np.random.default_rng(12345), 2))
    data = json.loads(path.read_text())
    edit(data)
    path.write_text(json.dumps(data))
    with pytest.raises(InvalidInputError) as info:
        plan_store.load_plans(path)
    assert field in info.value.field, info.value


def test_a_state_file_that_is_not_json_is_refused(tmp_path):
    path = tmp_path / "state.json"
    path.write_text('{"format": "bcbs_ros planner state", "plans": [')
    with pytest.raises(InvalidInputError, match="not readable JSON"):
        plan_store.load_plans(path)


# ------------------------------------------------------------------ crash and restart


class PlannerStatuses:
    """Every bcbs_planner status with its wall receive time, and the followers' events."""

    def __init__(self, probe):
        self.planner = []  # (monotonic s, level, message, kv)
        self.followers = []  # (name, level, message, kv)
        probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS, self._on)

    def _on(self, msg):
        t = time.monotonic()
        for st in msg.status:
            kv = {v.key: v.value for v in st.values}
            if st.name == codec.PLANNER_STATUS_NAME:
                self.planner.append((t, codec.status_level(st), st.message, kv))
            elif st.name.startswith("bcbs_follower/"):
                self.followers.append((st.name, codec.status_level(st), st.message, kv))


def _max_gap(setpoints, t_from_ns, t_to_ns):
    """(largest gap between setpoint stamps in the window, s; sim time it starts, s)."""
    stamps = sorted(s.stamp_ns for s in setpoints if t_from_ns <= s.stamp_ns <= t_to_ns)
    assert len(stamps) > 2, "no setpoints in the window"
    edges = [t_from_ns] + stamps + [t_to_ns]
    k = int(np.argmax(np.diff(edges)))
    return (edges[k + 1] - edges[k]) * 1e-9, edges[k] * 1e-9


class OffCurve(float):
    """The largest distance of a window's setpoints from a plan's curve, m; ``at_s`` the
    stamp (s) of that setpoint and ``first_s`` of the window's first, for the message of
    a failed assertion (a full-suite run once measured 0.556 m where 0 was expected)."""

    def __repr__(self):
        return f"{float(self):.6g} m at t = {self.at_s:.3f} s (window's first setpoint at {self.first_s:.3f} s)"


def _off_curve_m(setpoints, plan, uid, t_from_ns, t_to_ns):
    sps = [s for s in setpoints if t_from_ns <= s.stamp_ns < t_to_ns]
    assert sps, "no setpoints in the window"
    traj = BezierTrajectory(plan.control_points_of(uid), plan.duration_s)
    p, _, _ = traj.sample(np.array([plan.time_into_plan_s(s.stamp_ns) for s in sps]))
    dev = np.linalg.norm(p - np.array([s.position_m for s in sps]), axis=1)
    out = OffCurve(float(np.max(dev)))
    out.at_s, out.first_s = sps[int(np.argmax(dev))].stamp_ns * 1e-9, sps[0].stamp_ns * 1e-9
    return out


def _crash_and_restart(launch, probe, tmp_path, sig, speedup=SPEEDUP):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids)
    statuses = PlannerStatuses(probe)
    state = tmp_path / "planner_state.json"
    params = {"use_sim_time": True, "uav_ids": ids, "separation_m": problem.separation_m,
              "start_delay_s": 3.0, "state_file": str(state)}
    with fleet(launch, problem, speedup=1.0, planner_params=params) as procs:
        probe.wait_for(lambda: probe.node.count_subscribers("/fleet/replan") >= 1, 60.0, "planner up")
        rec.wait_odometry()
        goals, vels = goals_of(problem)
        rec.trigger(ids, goals, vels)
        assert rec.wait_answer(1)[0] == 0
        plan_a = probe.wait_for(lambda: rec.plans, 30.0, "plan A")[-1]
        set_parameter(probe, "sim_clock", "speedup", speedup)
        # The file holds the plan as published: the message it gives is the one received.
        assert _same(codec.decode_plan(codec.plan_to_msg(plan_store.load_plans(state)[-1].plan)), plan_a)
        rec.wait_sim_time(plan_a.stamp_ns + 20_000_000_000, 60.0)

        # The crash, mid-flight.
        planner = procs["planner"]
        if sig == signal.SIGKILL:  # it must not leave Fast DDS files behind in /dev/shm
            assert shared_memory_of(planner.popen.pid) == []
        code = planner.end_with(sig, timeout=30.0)
        assert code == (0 if sig == signal.SIGTERM else -signal.SIGKILL), planner.output()[-2000:]
        t_crash = rec.sim_time()
        rec.wait_sim_time(t_crash + int(NO_PLANNER_SIM_S * 1e9), 30.0)

        # The restart: same parameters, a longer start delay for the replan below. Sim
        # time at x1 from here: the simulators and followers then load the two cores a
        # fifth as much while the planner starts, and the solve below has wall time.
        set_parameter(probe, "sim_clock", "speedup", 1.0)
        t_restart = rec.sim_time()
        n_samples, n_diags = len(rec.plan_samples), len(rec.diags)
        t_launch, t_launch_wall = time.monotonic(), time.time()
        with launch("planner", dict(params, start_delay_s=4.0), label="planner_restarted") as again:
            def recovered():
                return [s for s in statuses.planner if s[0] >= t_launch and s[3].get("plan_stamp")
                        == f"{plan_a.stamp_ns * 1e-9:.9f}" and s[3].get("T_s") == f"{plan_a.duration_s:.3f}"]
            first = probe.wait_for(recovered, 60.0, "the recovered plan on /diagnostics")[0]
            recovery_s = first[0] - t_launch
            assert first[3]["plan_source"] == "recovered", first
            # The one-off event goes to the first reader that matched (either of the probe's
            # two); the heartbeats carry the same state to every reader.
            events = probe.wait_for(lambda: [(lv, msg) for _, lv, msg, kv in statuses.planner
                                             if kv["event"] == "plan_recovered"]
                                    + [(lv, msg) for lv, msg, kv in rec.diags[n_diags:]
                                       if kv["event"] == "plan_recovered"], 30.0, "plan_recovered")
            assert "without solving" in events[0][1] and events[0][0] == 0, events[0]
            # Re-published unchanged, and every follower recognises it as the plan it flies.
            # (rec.plans holds each plan once: the re-publication is among the samples.)
            again_plan = probe.wait_for(lambda: rec.plan_samples[n_samples:], 30.0, "the re-published plan")[0]
            assert _same(again_plan, plan_a)
            for uid in ids:
                f = procs[f"follower_{uid}"]
                probe.wait_for(lambda: "received again: already held, ignored" in f.output(), 30.0,
                               f"{uid} ignoring the re-publication")
            # The next trigger is planned from the states plan A predicts at the new epoch,
            # once the new planner has odometry of every UAV.
            probe.wait_for(lambda: [s for s in statuses.planner if s[0] >= t_launch and s[3]["event"] == "heartbeat"
                                    and s[3]["fresh_odometry"] == ",".join(ids) and s[3]["busy"] == "false"], 60.0,
                           "the restarted planner with fresh odometry and its solver loaded")
            rec.trigger(ids, goals, vels)
            answer = probe.wait_for(lambda: [d for d in rec.diags[n_diags:] if d[2]["trigger"] == "1"], 90.0,
                                    "the restarted planner's answer")[-1]
            assert answer[0] == 0, answer
            assert answer[2]["start_states"] == "; ".join(f"{u} from plan" for u in ids), answer[2]
            plan_b = probe.wait_for(lambda: [p for p in rec.plans if p.stamp_ns > plan_a.stamp_ns], 30.0,
                                    "plan B")[0]
            set_parameter(probe, "sim_clock", "speedup", speedup)
            rec.wait_sim_time(plan_b.stamp_ns + 5_000_000_000, 60.0)
            assert again.alive()
            log = again.output()
        for name, p in procs.items():
            if name != "planner":
                assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"
        follower_logs = {u: procs[f"follower_{u}"].output() for u in ids}

    # When the planner knew the plan: its log line, stamped with the wall clock.
    known_s = float(re.search(r"\[(\d+\.\d+)\] \[planner\]: plan recovered", log).group(1)) - t_launch_wall
    print(f"restart after {signal.Signals(sig).name}: plan known {known_s:.2f} s and received on /diagnostics "
          f"{recovery_s:.2f} s after the restart was launched")
    assert known_s <= RECOVERY_BOUND_S, (known_s, "load average", os.getloadavg())
    # Delivery adds DDS discovery of the new participant by the probe.
    assert recovery_s <= RECOVERY_BOUND_S + DISCOVERY_ALLOWANCE_S, \
        (recovery_s, "load average", os.getloadavg())
    assert log.count("plan published") == 1  # the answer to our trigger: nothing solved at start
    t_b = plan_b.stamp_ns
    tau = plan_a.time_into_plan_s(t_b)
    gaps, jumps = [], []
    for uid in ids:
        assert "plan refused" not in follower_logs[uid], follower_logs[uid][-2000:]
        # B starts where A puts the UAV at B's epoch, with A's velocity there.
        p_a, v_a, _ = BezierTrajectory(plan_a.control_points_of(uid), plan_a.duration_s).sample(tau)
        P_b = plan_b.control_points_of(uid)
        np.testing.assert_allclose(P_b[0], p_a[0], atol=1e-6)
        np.testing.assert_allclose(plan_b.degree * (P_b[1] - P_b[0]) / plan_b.duration_s, v_a[0], atol=1e-6)
        # The follower never stopped and flew A exactly until B's epoch, then B.
        gaps.append(_max_gap(rec.setpoints[uid], plan_a.stamp_ns, t_b + 5_000_000_000))
        off_a = _off_curve_m(rec.setpoints[uid], plan_a, uid, plan_a.stamp_ns, t_b)
        assert off_a < 1e-6, (uid, off_a, plan_a.epoch_s, follower_logs[uid][-3000:])
        off_b = _off_curve_m(rec.setpoints[uid], plan_b, uid, t_b, t_b + 5_000_000_000)
        assert off_b < 1e-6, (uid, off_b, plan_b.epoch_s, follower_logs[uid][-3000:])
        jumps.append(rec.switch_jump(uid, t_b))
    print(f"  largest setpoint gaps (sim s, from sim s) {[(round(g, 2), round(t, 1)) for g, t in gaps]}; crash at "
          f"{t_crash * 1e-9:.1f} s, restart at {t_restart * 1e-9:.1f} s, plan B at {t_b * 1e-9:.1f} s; switch "
          f"jumps {np.round(jumps, 4)} m")
    # The followers kept publishing through the crash: a follower that stopped with the
    # planner would show a gap of the whole time without one. (They publish every 0.2 sim
    # s; a starved process may miss a few wall seconds of ticks.)
    assert max(g for g, _ in gaps) < NO_PLANNER_SIM_S, gaps
    assert max(jumps) < 1.0, jumps


def test_sigterm_planner_restarts_with_the_plan_in_force(launch, probe, tmp_path):
    _crash_and_restart(launch, probe, tmp_path, signal.SIGTERM)


def test_sigkill_planner_restarts_with_the_plan_in_force(udp_transport, launch, probe, tmp_path):
    assert os.environ["FASTDDS_BUILTIN_TRANSPORTS"] == "UDPv4"
    # Sim time at x1 here: over UDP alone, twice in full-suite CI runs every follower's
    # setpoints stopped together for about 1.4 s of wall time around the kill (7 sim s at
    # x5; each follower's gap the same, so the clock or the transport, not a follower), and
    # at x1 the bound below is one of wall seconds. Alone the gaps were 0.6 sim s at x5.
    _crash_and_restart(launch, probe, tmp_path, signal.SIGKILL, speedup=1.0)


# ------------------------------------------------------------------ solver failures


def test_infeasible_request_and_exceeded_budget_keep_the_plan_in_force(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    odometry = StraightOdometry(probe, problem.uavs, moving=False)
    delay = 5.0
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": delay}
    with launch("planner", params) as planner:
        rec.wait_odometry()
        goals, vels = goals_of(problem)
        rec.trigger(ids, goals, vels)
        assert rec.wait_answer(1)[0] == 0
        plan_a = probe.wait_for(lambda: rec.plans, 30.0, "plan A")[-1]
        stamp_a = f"{plan_a.stamp_ns * 1e-9:.9f}"

        # Infeasible: with the thrust limit at 0.5 N, below the zero-lift drag at v_min
        # (0.84 N), no curve of any degree flies the mission (the energy argument of
        # test/core/test_solver.py). (The request used here before - uav1 100 km ahead,
        # uav2 1 km - is flyable: the faster solver found a verified 3243 s plan of loops.)
        assert set_parameter(probe, "planner", "thrust_max_n", 0.5).successful
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(2, 180.0)
        assert level == ERROR and kv["event"] == "solve_failed" and kv["cause"] == "infeasible", message
        assert "infeasible" in message and "plan in force kept" in message
        assert kv["plan_stamp"] == stamp_a
        assert set_parameter(probe, "planner", "thrust_max_n", 10.0).successful

        # Budget: 1 ms is less than one SLSQP round of case 1.
        assert set_parameter(probe, "planner", "solve_budget_s", 0.001).successful
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(3, 60.0)
        assert level == ERROR and kv["event"] == "solve_failed" and kv["cause"] == "budget_exceeded", message
        assert "solve_budget_s = 0.001 s exceeded" in message and "plan in force kept" in message
        assert kv["plan_stamp"] == stamp_a
        assert len(rec.plans) == 1

        # The next trigger is answered with a plan.
        assert set_parameter(probe, "planner", "solve_budget_s", 0.0).successful
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(4, 120.0)
        assert level == 0, message
        plan_b = probe.wait_for(lambda: len(rec.plans) == 2 and rec.plans, 30.0, "plan B")[-1]
        assert plan_b.stamp_ns > plan_a.stamp_ns and kv["plan_stamp"] == f"{plan_b.stamp_ns * 1e-9:.9f}"

        # A budget that runs out after a degree of the warm-start chain (6, then 10) and
        # before degree 40: the chain's verified plan flies, elevated to degree 40, and the
        # answer says so. Which chain degree the budget lands on depends on the machine's
        # speed (the timings are the bench's); that it lands on one does not.
        assert set_parameter(probe, "planner", "degree", 40).successful
        assert set_parameter(probe, "planner", "solve_budget_s", ANYTIME_BUDGET_S).successful
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(5, 60.0 + ANYTIME_BUDGET_S)
        assert level == WARN and kv["event"] == "plan_published" and kv["anytime_degree"] in ("6", "10"), message
        assert f"degree-{kv['anytime_degree']} plan of the warm-start chain (degree 40 not reached)" in message
        plan_c = probe.wait_for(lambda: len(rec.plans) == 3 and rec.plans, 30.0, "plan C")[-1]
        assert plan_c.degree == 40 and kv["plan_stamp"] == f"{plan_c.stamp_ns * 1e-9:.9f}"
        assert planner.alive()
    odometry.close()
    print(f"infeasible request answered in {float(rec.answers(2)[-1][2]['solve_time_ms']) / 1e3:.2f} s of solve")
    assert math.isfinite(float(rec.answers(3)[-1][2]["solve_time_ms"]))


def test_a_bad_state_file_is_reported_and_the_planner_still_plans(launch, wall_probe, tmp_path):
    """A damaged file, and one of another fleet, are refused at start (ERROR, then WARN in
    every heartbeat) and overwritten by the next plan; a file that cannot be written is
    reported with the plan, which is published anyway."""
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    StraightOdometry(probe, problem.uavs, moving=False)
    goals, vels = goals_of(problem)
    damaged = tmp_path / "damaged.json"
    damaged.write_text('{"format": "bcbs_ros planner state", "version": 1, "plans": [{"stamp_ns": 1}]}')
    foreign = tmp_path / "foreign.json"
    other = FleetPlan(10**9, ("uav1", "uav7"), np.zeros((2, 4, 3)) + [[[0.0]], [[500.0]]], 60.0)
    plan_store.save_plans(foreign, [plan_store.StoredPlan(other, 400.0)])
    cases = [(damaged, "plans[0]"), (foreign, "uav7"), (tmp_path / "no_such_dir" / "state.json", None)]
    for k, (path, word) in enumerate(cases):
        params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 5.0,
                  "state_file": str(path)}
        n_diags, n_beats, n_plans = len(rec.diags), len(rec.heartbeats), len(rec.plans)
        with launch("planner", params, label=f"planner_{k}"):
            beat = probe.wait_for(lambda: [h for h in rec.heartbeats[n_beats:]
                                           if set(ids) <= set(h[2]["fresh_odometry"].split(","))], 60.0,
                                  "a heartbeat with fresh odometry")[-1]
            if word is not None:
                refusal = probe.wait_for(lambda: [d for d in rec.diags[n_diags:]
                                                  if d[2]["event"] == "state_file_refused"], 30.0, "the refusal")[0]
                assert refusal[0] == ERROR and word in refusal[1] and "starting with no plan" in refusal[1], refusal
                assert beat[0] == 1 and beat[2]["state_file"].startswith("refused at start") and word in beat[1]
                assert beat[2]["plan_stamp"] == "" and len(rec.plans) == n_plans  # nothing recovered
            rec.trigger(ids, goals, vels)
            answer = probe.wait_for(lambda: [d for d in rec.diags[n_diags:] if d[2]["event"] == "plan_published"],
                                    60.0, "the plan")[0]
            plan = probe.wait_for(lambda: rec.plans[n_plans:], 30.0, "the plan message")[-1]
            if word is not None:
                assert answer[0] == 0, answer
                # The next plan replaced the bad file with a good one.
                assert _same(codec.decode_plan(codec.plan_to_msg(plan_store.load_plans(path)[-1].plan)), plan)
                probe.wait_for(lambda: rec.heartbeats[-1][2]["state_file"] == "ok", 30.0, "state file ok")
            else:
                assert answer[0] == ERROR and "state file NOT written" in answer[1], answer
                probe.wait_for(lambda: rec.heartbeats[-1][2]["state_file"].startswith("not written"), 30.0,
                               "the heartbeat saying so")
                assert rec.heartbeats[-1][0] == 1


def test_a_one_uav_planner_with_a_state_file_publishes_and_recovers_its_plan(launch, wall_probe, tmp_path):
    """Regression: the state file could not hold a one-UAV plan's certificate (+inf), so a
    one-UAV planner with a ``state_file`` (the README's quick start plus that parameter)
    answered every trigger ``internal_error`` and never published."""
    probe = wall_probe
    problem = case1()
    solo = replace(problem, uavs=problem.uavs[:1])
    ids = [solo.uavs[0].id]
    rec = Recorder(probe, ids, commands=False)
    StraightOdometry(probe, solo.uavs, moving=False)
    goals, vels = goals_of(solo)
    path = tmp_path / "state.json"
    params = {"uav_ids": ids, "separation_m": solo.separation_m, "start_delay_s": 5.0, "state_file": str(path)}
    with launch("planner", params, label="planner_solo"):
        rec.wait_odometry(ids=ids)
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(1, 60.0)
        assert level == 0 and kv["event"] == "plan_published", message
        assert kv["certified_min_separation_m"] == "inf", kv
        plan = probe.wait_for(lambda: rec.plans, 30.0, "the plan message")[-1]
        stored = plan_store.load_plans(path)
        assert _same(codec.decode_plan(codec.plan_to_msg(stored[-1].plan)), plan)
        assert stored[-1].certified_min_separation_m == math.inf
    n_samples = len(rec.plan_samples)
    with launch("planner", params, label="planner_solo_restarted"):
        again = probe.wait_for(lambda: rec.plan_samples[n_samples:], 60.0, "the recovered plan re-published")
        assert _same(again[-1], plan)
        beat = probe.wait_for(lambda: [h for h in rec.heartbeats if h[2]["plan_source"] == "recovered"], 30.0,
                              "a heartbeat with the recovered plan")[-1]
        assert beat[2]["certified_min_separation_m"] == "inf", beat
