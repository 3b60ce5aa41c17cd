"""A follower refuses the planner's plan: the planner says so, rejoins once, and plans
the refusing UAV from what it really flies (issue 5: the fleet must not silently split).

uav2's follower is told its airframe tops out at 25 m/s (the planner plans to 32 m/s), so
it refuses every plan of the case-1 mission on its own envelope check, deterministically,
while uav1 and uav3 take them.
"""
from ros_fleet import Recorder, case1, fleet, goals_of, set_parameter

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
        assert set_parameter(probe, "follower_uav2", "v_max_mps", 32.0).successful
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
