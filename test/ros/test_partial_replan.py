"""A named replan in the closed loop: uav2 gets a new goal, uav1 and uav3 keep flying.

Case 1 is flown with ``replan_scope`` ``named``. About 10 s into the fleet plan, a trigger
names uav2 alone with a new mission point whose path, replanned without the others, passes
tens of metres from them (test/core/test_committed.py). The planner publishes a plan of
uav2 only, certified against uav1's and uav3's plan in force (their curves, then their
loiter circles). Checked here: their followers accept no new plan and their setpoints stay
on the fleet plan across the new epoch; uav2's new plan keeps E_d from their flights over
its whole span by a dense evaluation of test/reference.py; the answer carries ``scope``.
"""
import math

import numpy as np
from ros_fleet import SPEEDUP, Recorder, case1, fleet, goals_of, set_parameter

from bcbs_ros.ros import codec

from reference import DENSE_SAMPLES, bezier, committed_positions

NEW_GOAL = np.array([3000.0 * math.cos(math.radians(150.0)), 3000.0 * math.sin(math.radians(150.0)), 4000.0])
NEW_GOAL_VELOCITY = 25.0 * np.array([math.cos(math.radians(60.0)), math.sin(math.radians(60.0)), 0.0])
S = 1_000_000_000
#: Sim seconds flown after the named plan's epoch: across the switch, well inside T.
AFTER_S = 30.0


def _accepted(probe, uid):
    """Epochs (ns) of the plans follower ``uid`` said it accepted."""
    out = []
    for msg in probe.messages.get("/diagnostics", []):
        for who, _level, _message, kv in codec.follower_statuses(msg):
            if who == uid and kv.get("event") == "plan_accepted":
                out.append(kv["plan_stamp"])
    return out


def test_named_replan_moves_uav2_only_and_clears_the_others_plans(launch, probe):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    E_d = problem.separation_m
    rec = Recorder(probe, ids)
    with fleet(launch, problem, planner_params={"start_delay_s": 1.0, "replan_scope": "named"},
               speedup=1.0) as procs:
        probe.wait_for(lambda: probe.node.count_subscribers("/fleet/replan") >= 1, 60.0, "planner up")
        rec.wait_odometry()
        positions, velocities = goals_of(problem)
        rec.trigger(ids, positions, velocities)
        level, message, kv = rec.wait_answer(1)
        assert level == 0 and kv["scope"] == "named" and kv["committed"] == "", (message, kv)
        first = probe.wait_for(lambda: rec.plans, 30.0, "the fleet plan")[-1]
        assert first.uav_ids == tuple(ids)
        set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
        rec.wait_sim_time(first.stamp_ns + 9 * S, 120.0)
        # Slow sim time while the planner solves (the 1 s start delay becomes 20 wall s).
        set_parameter(probe, "sim_clock", "speedup", 0.05)
        rec.trigger(["uav2"], NEW_GOAL[None], NEW_GOAL_VELOCITY[None])
        level, message, kv = rec.wait_answer(2)
        assert level == 0, message
        second = probe.wait_for(lambda: len(rec.plans) >= 2 and rec.plans, 30.0, "the named plan")[-1]
        set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
        t1, T1 = second.stamp_ns, second.duration_s
        rec.wait_sim_time(t1 + int(AFTER_S * S), 120.0)
        # A trigger the executor refuses carries the scope too.
        rec.trigger(["uav9"], NEW_GOAL[None], NEW_GOAL_VELOCITY[None])
        bad_level, bad_message, bad_kv = rec.wait_answer(3)
        assert bad_level == 2 and bad_kv["event"] == "trigger_refused" and bad_kv["scope"] == "named", bad_kv
        assert "unknown UAV id" in bad_message, bad_message
        # The followers' statuses of the new epoch are in before the look at them.
        probe.wait_for(lambda: f"{t1 * 1e-9:.9f}" in _accepted(probe, "uav2"), 30.0, "uav2 accepted the named plan")
        for name, p in procs.items():
            assert p.alive(), f"{name} died:\n{p.output()[-2000:]}"

    assert (kv["scope"], kv["uav_ids"], kv["named"], kv["committed"]) == ("named", "uav2", "uav2", "uav1,uav3"), kv
    assert "certified against the plans in force of uav1, uav3" in message
    assert second.uav_ids == ("uav2",)
    np.testing.assert_allclose(second.final_state("uav2").position_m, NEW_GOAL, atol=1e-6)
    # uav1 and uav3: no new plan accepted, and every setpoint from before the new epoch to
    # AFTER_S past it is the fleet plan at the setpoint's time (no switch, no jump).
    vehicle = problem.uavs[0].vehicle
    for uid in ("uav1", "uav3"):
        assert set(_accepted(probe, uid)) == {f"{first.stamp_ns * 1e-9:.9f}"}, uid
        sps = [s for s in rec.setpoints[uid] if t1 - 5 * S <= s.stamp_ns <= t1 + int(AFTER_S * S)]
        assert len(sps) > AFTER_S, (uid, len(sps))  # at least one a sim second (nominal FOLLOWER_HZ)
        T = first.duration_s
        tau = np.array([(s.stamp_ns - first.stamp_ns) / S for s in sps]) / T
        expected = bezier(first.control_points_of(uid), tau)
        err = np.linalg.norm(np.array([s.position_m for s in sps]) - expected, axis=1)
        assert err.max() < 1e-3, (uid, err.max())
        modes = rec.modes[uid]  # on change: into the fleet plan once, never out of it
        assert modes[-1] == "plan" and modes.count("plan") == 1 and "loiter" not in modes, modes
    # uav2 switched to its new plan at its epoch.
    sps = [s for s in rec.setpoints["uav2"] if t1 <= s.stamp_ns <= t1 + int(AFTER_S * S)]
    tau = np.array([(s.stamp_ns - t1) / S for s in sps]) / T1
    err = np.linalg.norm(np.array([s.position_m for s in sps]) - bezier(second.control_points_of("uav2"), tau), axis=1)
    assert len(sps) > AFTER_S and err.max() < 1e-3, (len(sps), err.max())
    assert rec.switch_jump("uav2", t1) < 1.0  # it starts where the fleet plan had it
    # uav2's new plan against uav1's and uav3's flights (curve, then loiter) over its span.
    t = np.linspace(0.0, T1, DENSE_SAMPLES)
    p = bezier(second.control_points_of("uav2"), t / T1)
    start_s = (first.stamp_ns - t1) / S
    closest = min(float(np.linalg.norm(p - committed_positions(
        first.control_points_of(u), start_s, first.duration_s, first.flight_of(u, vehicle).loiter, t), axis=1).min())
        for u in ("uav1", "uav3"))
    print(f"named replan: T = {T1:.3f} s, uav2 {closest:.1f} m from the others at its closest "
          f"(certified {float(kv['certified_min_separation_m']):.1f} m), solve {kv['solve_time_ms']} ms")
    assert closest >= E_d * (1 - 1e-6), closest
    assert float(kv["certified_min_separation_m"]) >= E_d
    flown = rec.min_separation(t1, t1 + int(AFTER_S * S))
    assert flown >= E_d - 10.0, flown
