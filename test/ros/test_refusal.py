"""A follower refuses the planner's plan: the planner says so, rejoins once, and plans
the refusing UAV from what it really flies (issue 5: the fleet must not silently split).

uav2's follower is told its airframe tops out at 25 m/s (the planner plans to 32 m/s), so
it refuses every plan of the case-1 mission on its own envelope check, deterministically,
while uav1 and uav3 take them.
"""
import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from ros_fleet import PlanOdometry, Recorder, case1, fleet, goals_of, set_parameter

from bcbs_ros.ros import codec, qos

OK, WARN, ERROR = 0, 1, 2


def test_a_refused_plan_is_reported_rejoined_once_and_the_refuser_planned_from_what_it_flies(launch, probe):
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids)
    with fleet(launch, problem, speedup=1.0, planner_params={"start_delay_s": 3.0, "rejoin_on_refusal": True},
               follower_params={"uav2": {"v_max_mps": 25.0}}) as procs:
        rec.wait_odometry()
        goals, vels = goals_of(problem)
        rec.trigger(ids, goals, vels)
        assert rec.wait_answer(1)[0] == OK
        plan1 = probe.wait_for(lambda: rec.plans, 30.0, "plan 1")[-1]

        def events(name):
            return [d for d in rec.diags if d[2].get("event") == name]

        refusals = probe.wait_for(lambda: events("plan_refused_by_follower"), 30.0, "the refusal report")
        level, message, kv = refusals[0]
        assert level == ERROR and kv["refused_by"] == "uav2", refusals[0]
        assert kv["refused_plan_stamp"] == f"{plan1.stamp_ns * 1e-9:.9f}"
        assert "speed" in message and "v_max 25 m/s" in message and "straight flight" in message, message
        assert "rejoin" in message, message
        # The rejoin: a new plan toward the same goals, answering no trigger of ours.
        rejoin = probe.wait_for(lambda: [d for d in rec.diags if d[2].get("rejoin_of") == "1"
                                         and d[2].get("event") == "plan_published"], 60.0, "the rejoin plan")[0]
        assert rejoin[2]["trigger"] == "" and rejoin[1].startswith("rejoin after trigger 1: plan published")
        assert "uav2 from odometry" in rejoin[2]["start_states"], rejoin[2]
        assert "uav1 from plan" in rejoin[2]["start_states"], rejoin[2]
        plan2 = probe.wait_for(lambda: [p for p in rec.plans if p.stamp_ns > plan1.stamp_ns], 30.0, "plan 2")[0]
        # uav2 refuses that one too; the rejoin for trigger 1 is spent, so the planner stops there.
        spent = probe.wait_for(lambda: [d for d in events("plan_refused_by_follower")
                                        if d[2]["refused_plan_stamp"] == f"{plan2.stamp_ns * 1e-9:.9f}"], 30.0,
                               "the second refusal")[0]
        assert "already spent" in spent[1], spent
        warn = probe.wait_for(lambda: [h for h in rec.heartbeats if h[2].get("refused_by") == "uav2"
                                       and h[2].get("plan_stamp") == f"{plan2.stamp_ns * 1e-9:.9f}"], 30.0,
                              "a heartbeat naming uav2")[0]
        assert warn[0] == WARN and "refused by uav2" in warn[1], warn
        assert len(rec.plans) == 2

        # The operator fixes uav2's limits and triggers again: one plan for everyone.
        assert set_parameter(probe, "uav2/follower_uav2", "v_max_mps", 32.0).successful
        rec.trigger(ids, goals, vels)
        level, message, kv = rec.wait_answer(2)
        assert level == OK, message
        assert kv["start_states"] == "uav1 from plan; uav2 from odometry; uav3 from plan", kv
        plan3 = probe.wait_for(lambda: [p for p in rec.plans if p.stamp_ns > plan2.stamp_ns], 30.0, "plan 3")[0]
        probe.wait_for(lambda: [h for h in rec.heartbeats if h[2].get("plan_stamp") == f"{plan3.stamp_ns * 1e-9:.9f}"
                                and h[2].get("refused_by") == "" and h[0] == OK], 30.0, "an OK heartbeat on plan 3")
        for uid in ids:
            f = procs[f"follower_{uid}"]
            probe.wait_for(lambda: f.output().count("plan accepted") >= (1 if uid == "uav2" else 3), 30.0,
                           f"{uid} accepting plan 3")
        assert procs["planner"].alive()


def _taken(plans, skip, uid):
    """The plans of ``plans`` that ``uid`` takes: all but the stamps ``skip[uid]`` names."""
    return [p for p in plans if p.stamp_ns not in skip.get(uid, ())]


class _FakeFollowers:
    """The probe speaks for the followers on /diagnostics: every 0.2 s a heartbeat per UAV
    naming the newest plan it flies (epoch passed) and the one it holds waiting, from the
    plans of ``plans`` it is allowed (``skip``: {uid: stamps it never takes})."""

    def __init__(self, probe, ids, plans, skip):
        self.probe, self.ids, self.plans, self.skip = probe, ids, plans, skip
        self.pub = probe.publisher("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS)
        self.timer = probe.node.create_timer(0.2, self.beat)

    def allowed(self, uid):
        return _taken(self.plans, self.skip, uid)

    def beat(self):
        now = self.probe.now_ns()
        for uid in self.ids:
            mine = self.allowed(uid)
            flown = [p for p in mine if p.stamp_ns <= now]
            waiting = [p for p in mine if p.stamp_ns > now]
            values = {"event": "heartbeat", "mode": "plan" if flown else "hold",
                      "plan_stamp": f"{flown[-1].stamp_ns * 1e-9:.9f}" if flown else "",
                      "time_into_plan_s": f"{flown[-1].time_into_plan_s(now):.3f}" if flown else "",
                      "T_s": f"{flown[-1].duration_s:.3f}" if flown else "",
                      "pending_plan_stamp": f"{waiting[-1].stamp_ns * 1e-9:.9f}" if waiting else ""}
            self.pub.publish(codec.diagnostic_array(now, OK, "heartbeat", values,
                                                    name=f"{codec.FOLLOWER_STATUS_PREFIX}{uid}"))

    def close(self):
        self.timer.cancel()


def test_a_uav_whose_heartbeats_show_it_past_a_plan_without_it_is_planned_from_the_plan_it_flies(launch,
                                                                                                  wall_probe):
    # Regression guard for a refusal slower than the planner's wait (the fault report saw
    # one 2.85 s after the first, against REJOIN_WAIT_S = 3 s): uav3 never takes plan 2
    # and never says so, but its heartbeats past plan 2's epoch still name plan 1. The
    # next request must start uav3 where plan 1 has it, not where plan 2 would (its
    # odometry is within max_plan_deviation_m of both).
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    skip = {}
    odometry = _OdometryOf(probe, problem.uavs, rec.plans, skip)
    followers = _FakeFollowers(probe, ids, rec.plans, skip)
    goals, vels = goals_of(problem)
    swapped = goals[[0, 2, 1]]
    # 8 s: room for the swap's mid-flight solve on a loaded machine (it failed on CI when a
    # diverging SLSQP run took seconds: test_solver's T-below-zero guard).
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 8.0,
              "rejoin_on_refusal": True}
    with launch("planner", params):
        rec.wait_odometry()
        rec.trigger(ids, goals, vels)
        assert rec.wait_answer(1)[0] == OK
        plan1 = probe.wait_for(lambda: rec.plans, 30.0, "plan 1")[-1]
        probe.wait_for(lambda: probe.now_ns() > plan1.stamp_ns + 1_000_000_000, 30.0, "plan 1 flown")
        rec.trigger(ids, swapped, vels)
        level, message, kv = rec.wait_answer(2)
        assert level == OK, message
        plan2 = probe.wait_for(lambda: [p for p in rec.plans if p.stamp_ns > plan1.stamp_ns], 30.0, "plan 2")[0]
        skip["uav3"] = {plan2.stamp_ns}  # from now on uav3 flies plan 1 and names it
        probe.wait_for(lambda: probe.now_ns() > plan2.stamp_ns + 1_500_000_000, 30.0, "past plan 2's epoch")
        rec.trigger(ids, swapped, vels)
        level, message, kv = rec.wait_answer(3)
        assert level == OK, message
        assert kv["start_states"] == "uav1 from plan; uav2 from plan; uav3 from plan", kv
        plan3 = probe.wait_for(lambda: [p for p in rec.plans if p.stamp_ns > plan2.stamp_ns], 30.0, "plan 3")[0]
        t3 = plan3.stamp_ns
        on1 = plan1.trajectory_of("uav3").sample(np.array([plan1.time_into_plan_s(t3)]))[0][0]
        on2 = plan2.trajectory_of("uav3").sample(np.array([plan2.time_into_plan_s(t3)]))[0][0]
        assert np.linalg.norm(on1 - on2) > 1.0, (on1, on2)  # the two predictions differ
        np.testing.assert_allclose(plan3.control_points_of("uav3")[0], on1, atol=1e-6)
        # No refusal was ever sent: nothing to report, no rejoin.
        assert not [d for d in rec.diags if d[2].get("event") == "plan_refused_by_follower"]
    followers.close()
    odometry.close()


class _OdometryOf(PlanOdometry):
    """PlanOdometry where a UAV never flies the plans ``skip`` names for it."""

    def __init__(self, probe, uavs, plans, skip):
        self.skip = skip
        super().__init__(probe, uavs, plans)

    def plans_of(self, uid):
        return _taken(self.plans, self.skip, uid)
