"""Late followers after a named replan get the plan they should fly, also from a restarted planner.

Case 1 is flown with ``replan_scope`` ``named`` and a state file. Mid-flight a trigger names
uav2 alone: the plan message then names uav2 only, and uav1 and uav3 keep the fleet plan.
Then the followers of uav1 and uav2 are restarted, twice: once with the planner that
published both plans (its writer history holds them), and once after that planner too was
stopped and restarted from its state file (it re-publishes every UAV's plan in force).
Each new follower must accept the plan it should fly (uav1: the fleet plan; uav2: the
named one), say so on /diagnostics, and command that plan's flight, evaluated here from the
control points received (test/reference.py), at every setpoint's time.
"""
import contextlib
import math
import re

import numpy as np
from ros_fleet import FOLLOWER_HZ, SPEEDUP, Recorder, case1, fleet, goals_of, set_parameter

from bcbs_ros.ros import codec

from reference import bezier, committed_positions

NEW_GOAL = np.array([3000.0 * math.cos(math.radians(150.0)), 3000.0 * math.sin(math.radians(150.0)), 4000.0])
NEW_GOAL_VELOCITY = 25.0 * np.array([math.cos(math.radians(60.0)), math.sin(math.radians(60.0)), 0.0])
S = 1_000_000_000
#: Sim seconds of setpoints of a new follower checked against its plan.
CHECKED_S = 5.0


def _statuses(probe, uid, start):
    """(event, plan_stamp, mode) of follower ``uid``'s statuses from message ``start`` on."""
    out = []
    for msg in probe.messages.get("/diagnostics", [])[start:]:
        for who, _level, _message, kv in codec.follower_statuses(msg):
            if who == uid:
                out.append((kv.get("event"), kv.get("plan_stamp"), kv.get("mode")))
    return out


def _stamp(plan):
    return f"{plan.stamp_ns * 1e-9:.9f}"


def _flown(plan, uid, vehicle, t_ns):
    """Positions (k, 3) of ``uid`` under ``plan`` at ROS times ``t_ns``: the Bernstein sum
    on the curve, then the hold circle after T (test/reference.py)."""
    t = (np.asarray(t_ns, dtype=float) - plan.stamp_ns) / S
    return committed_positions(plan.control_points_of(uid), 0.0, plan.duration_s,
                               plan.flight_of(uid, vehicle).loiter, t)


def _restart_followers(stack, launch, probe, rec, procs, should_fly, vehicle, label):
    """Stop and start again the followers of ``should_fly`` ({uid: plan}); check that each
    new one accepts and flies its plan."""
    for uid in should_fly:
        procs[f"follower_{uid}"].stop()
    start = len(probe.messages.get("/diagnostics", []))
    for uid in should_fly:
        params = {"use_sim_time": True, "rate_hz": FOLLOWER_HZ, "uav_id": uid}
        procs[f"follower_{uid}"] = stack.enter_context(launch("follower", params, name=f"follower_{uid}",
                                                              label=f"follower_{uid}_{label}"))
    for uid, plan in should_fly.items():
        probe.wait_for(lambda u=uid, p=plan: ("heartbeat", _stamp(p), "plan") in _statuses(probe, u, start)
                       or ("heartbeat", _stamp(p), "loiter") in _statuses(probe, u, start), 60.0,
                       f"{label}: the new follower of {uid} flying the plan with epoch {_stamp(plan)}")
    t_from = rec.sim_time()
    rec.wait_sim_time(t_from + int(CHECKED_S * S), 60.0)
    for uid, plan in should_fly.items():
        # Its plan_accepted goes out as the plan arrives, which may be before the probe's
        # reader matched its writer (/diagnostics is volatile): its log tells as well.
        seen = _statuses(probe, uid, start)
        accepted = [stamp for event, stamp, _ in seen if event == "plan_accepted"]
        assert not accepted or accepted[-1] == _stamp(plan), (label, uid, seen)
        logged = re.findall(r"plan accepted: epoch ([0-9.]+) s", procs[f"follower_{uid}"].output())
        assert logged and logged[-1] == f"{plan.epoch_s:.3f}", (label, uid, logged)
        assert not [s for s in seen if s[0] == "plan_refused"], (label, uid, seen)
        assert {stamp for event, stamp, _ in seen if event == "heartbeat"} <= {_stamp(plan), ""}, (label, uid, seen)
        sps = [s for s in rec.setpoints[uid] if t_from <= s.stamp_ns <= t_from + int(CHECKED_S * S)]
        assert len(sps) >= CHECKED_S, (label, uid, len(sps))
        want = _flown(plan, uid, vehicle, [s.stamp_ns for s in sps])
        err = np.linalg.norm(np.array([s.position_m for s in sps]) - want, axis=1)
        assert err.max() < 1e-3, (label, uid, err.max())


def test_late_followers_fly_their_plans_in_force_after_a_named_replan_and_a_planner_restart(launch, probe,
                                                                                             tmp_path):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    vehicle = problem.uavs[0].vehicle
    rec = Recorder(probe, ids)
    planner_params = {"start_delay_s": 1.0, "replan_scope": "named", "state_file": str(tmp_path / "state.json")}
    with fleet(launch, problem, planner_params=planner_params, speedup=1.0) as procs, \
            contextlib.ExitStack() as stack:
        rec.wait_odometry()  # (rec.trigger waits for the planner's reader)
        rec.trigger(ids, *goals_of(problem))
        level, message, _ = rec.wait_answer(1)
        assert level == 0, message
        first = probe.wait_for(lambda: rec.plans, 30.0, "the fleet plan")[-1]
        set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
        rec.wait_sim_time(first.stamp_ns + 9 * S, 120.0)
        set_parameter(probe, "sim_clock", "speedup", 0.05)  # sim time slowed while the planner solves
        rec.trigger(["uav2"], NEW_GOAL[None], NEW_GOAL_VELOCITY[None])
        level, message, kv = rec.wait_answer(2)
        assert level == 0 and kv["scope"] == "named", message
        second = probe.wait_for(lambda: [p for p in rec.plans if p.uav_ids == ("uav2",)], 30.0, "the named plan")[-1]
        set_parameter(probe, "sim_clock", "speedup", 1.0)
        rec.wait_sim_time(second.stamp_ns + 2 * S, 120.0)
        should_fly = {"uav1": first, "uav2": second}

        _restart_followers(stack, launch, probe, rec, procs, should_fly, vehicle, "late")

        # The planner restarted from its state file: its new writer holds the plans in
        # force it re-published (uav1's and uav3's restricted to them, then uav2's).
        procs["planner"].stop()
        n_samples = len(rec.plan_samples)
        params = {"use_sim_time": True, "uav_ids": ids, "separation_m": problem.separation_m,
                  "max_odom_age_s": 2.0, **planner_params}
        procs["planner"] = stack.enter_context(launch("planner", params, label="planner_restarted"))
        # (The probe's depth-1 reader keeps only the newest message of the new writer.)
        probe.wait_for(lambda: [p for p in rec.plan_samples[n_samples:] if p.same_as(second)], 60.0,
                       "the restarted planner's newest plan")
        _restart_followers(stack, launch, probe, rec, procs, should_fly, vehicle, "after_planner_restart")
        # The new uav1 follower got the fleet plan from the re-publication restricted to
        # uav1 and uav3 (the old writer, which held it whole, is gone).
        assert re.findall(r"plan accepted: epoch ([0-9.]+) s, .* (\d+) UAVs", procs["follower_uav1"].output()) \
            == [(f"{first.epoch_s:.3f}", "2")]
        # uav3's follower ran throughout: it took the re-publication for the plan it holds.
        assert not [s for s in _statuses(probe, "uav3", 0) if s[0] == "plan_refused"]
        assert {stamp for event, stamp, _ in _statuses(probe, "uav3", 0) if event == "plan_accepted"} \
            == {_stamp(first)}
        for name, p in procs.items():
            assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"
