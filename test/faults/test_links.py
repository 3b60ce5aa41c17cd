"""Lossy and broken links (issue 5, item 6): case 1 flown closed loop inside a private
network namespace whose nftables rule drops UDP, every node its own process, Fast DDS on
UDP only (:mod:`netns` says why).

First the loss is proven to reach the DDS traffic; then the mission with 20 % loss; then
a mid-flight reallocation while the planner's links are cut for 10 s, once with the plan
delivered before its epoch and once with an epoch that passes during the cut (the
follower's documented late-plan policy: take over if the setpoint jumps by at most
``late_plan_max_jump_m`` = 1 m, else refuse with a logged reason and keep the plan in
force; the planner reports each refusal). The missions run in :mod:`fault_mission`;
here only the verdicts.
"""
import os
import re

#: E_d - 10 m, the issue's separation floor measured from odometry.
SEPARATION_MARGIN_M = 10.0
#: Commanded positions must lie on a verified plan (curve or loiter) to float rounding.
ON_PLAN_TOLERANCE_M = 1e-6


def _common_checks(r):
    assert r["error"] is None, r.get("traceback", r["error"])
    assert all(r["alive"].values()), r["alive"]
    # Every node ran to the end and exited with code 0 at SIGINT.
    assert not r["unclean_exits"], "\n\n".join(r["unclean_exits"].values())
    assert r["dropped_datagrams"] > 0
    # Once on a verified plan, no UAV ever commanded off one (a first plan delivered late
    # by the lossy link is taken over late: first_plan_taken_over_s_after_epoch, reported),
    # and the fleet stayed separated.
    assert r["off_plan_m"] < ON_PLAN_TOLERANCE_M, r["off_plan_m"]
    assert r["min_separation_m"] >= r["separation_m"] - SEPARATION_MARGIN_M, r["min_separation_m"]
    # Everyone reached the end of the plan it flies, on time and together.
    assert max(r["miss_m"]) < 10.0, r["miss_m"]
    assert max(abs(x) for x in r["arrival_late_s"]) < 1.0, r["arrival_late_s"]


def test_udp_loss_rule_reaches_the_dds_traffic(run_driver):
    r = run_driver("loss-probe", "--loss", "30", "--count", "300")
    print(f"30 % rule: {r['received']} of {r['window']} best-effort samples arrived, "
          f"{r['dropped_datagrams']} datagrams dropped")
    assert r["sender_exit"] == 0
    assert r["dropped_datagrams"] > 0
    # Binomial(300, 0.3): the share lost is within 0.15-0.45 except with odds < 1e-9.
    assert 0.15 <= r["lost_share"] <= 0.45, r


def test_case1_arrives_separated_with_20_percent_udp_loss(run_driver):
    r = run_driver("mission", "--loss", "20")
    print({k: r.get(k) for k in ("dropped_datagrams", "min_separation_m", "tracking_error_m", "miss_m",
                                 "arrival_spread_s", "followers", "first_plan_taken_over_s_after_epoch", "wall_s")})
    _common_checks(r)
    # The plan arrived (reliable QoS) at every follower, once, and was flown.
    assert all(c == {"accepted": 1, "refused": 0, "late_taken_over": 0} for c in r["followers"].values())
    assert len(r["plans"]) == 1
    assert r["arrival_spread_s"] < 1.0


def test_reallocation_plan_survives_a_10_s_cut_of_the_planners_links(run_driver):
    r = run_driver("mission", "--cut-s", "10")
    print({k: r.get(k) for k in ("cut_sim_s", "answered_sim_s", "dropped_in_cut", "replan_received_s_after_epoch",
                                 "min_separation_m", "switch_jump_m", "followers", "replan_answer_on_diagnostics")})
    _common_checks(r)
    cut_from, cut_to = r["cut_sim_s"]
    assert cut_to - cut_from >= 10.0 - 0.2
    # The planner solved and published inside the cut; nothing of it got out until the
    # links came back, and then the plan did (reliable), before its epoch.
    assert cut_from <= r["answered_sim_s"] <= cut_to, r
    assert re.match(r"plan published", r["replan_answer_logged"]), r["replan_answer_logged"]
    assert r["dropped_in_cut"] > 0 and r["plans_seen_in_cut"] == 0
    assert r["replan_received_s_after_epoch"] < 0.0
    assert all(c == {"accepted": 2, "refused": 0, "late_taken_over": 0} for c in r["followers"].values())
    # Everyone flies the new plan (swapped goals), switched without a jump.
    second = r["plans"][1]["stamp_s"]
    assert all(abs(s - second) < 1e-6 for s in r["flown_plan_s"].values()), r["flown_plan_s"]
    assert r["switch_jump_m"] < 1.0
    assert r["arrival_spread_s"] < 1.0


def test_plan_whose_epoch_passed_during_a_cut_follows_the_late_plan_policy(run_driver):
    # Epoch 8 s after the trigger (solves take up to ~7 s on a loaded 2-core machine, and
    # a solve that ends after its epoch is not published), links back 12 s after it: the
    # plan arrives about 4 s late.
    r = run_driver("mission", "--cut-s", "12", "--replan-delay-s", "8")
    print({k: r.get(k) for k in ("replan_received_s_after_epoch", "followers", "flown_plan_s", "min_separation_m")})
    _common_checks(r)
    assert r["replan_answer_logged"].startswith("plan published"), r["replan_answer_logged"]
    assert r["replan_received_s_after_epoch"] > 2.0
    logs = {u: open(f"{r['_log_dir']}/{name}").read() for u, name in _follower_logs(r["_log_dir"]).items()}
    refusers = sorted(u for u, c in r["followers"].items() if c["refused"])
    # uav2 and uav3 swap goals: taking the late plan over would move their setpoints by
    # tens of metres, so at least they refuse it.
    assert {"uav2", "uav3"} <= set(refusers), r["followers"]
    for uid, counts in r["followers"].items():
        # The first plan, the late one (taken over or refused), the rejoin plan.
        assert counts["accepted"] + counts["refused"] == 3 and counts["refused"] <= 1, (uid, counts)
        if uid in refusers:
            # Refused by name, with the jump it would have caused.
            assert re.search(r"plan refused: it arrived [0-9.]+ s after its epoch and taking it over now would "
                             r"move the setpoint by [0-9.]+ m \(> late_plan_max_jump_m = 1\)", logs[uid]), uid
        else:
            jump = float(re.search(r"taken over \(jump ([0-9.]+) m\)", logs[uid]).group(1))
            assert jump <= 1.0, (uid, jump)
    # The planner heard every refusal on /diagnostics, said so, and (rejoin_on_refusal,
    # on by default) replanned the whole fleet toward the late plan's goals from what each
    # UAV flies: the fleet ends on one plan, certified as a whole. Regression guard: with
    # the rejoin off, fault-report seed 0 flew two plans to the end, 285.5 m apart.
    planner_log = open(os.path.join(r["_log_dir"], next(f for f in os.listdir(r["_log_dir"])
                                                        if f.endswith("_planner.log")))).read()
    for uid in refusers:
        assert f"{uid} refused the newest plan" in planner_log, uid
    assert "rejoin after trigger 2: plan published" in planner_log
    # The later refusals of the same late plan belong to the rejoin still waiting for
    # them (the fault report's planner called that rejoin "already spent").
    assert "already spent" not in planner_log
    if len(refusers) > 1:
        assert "the rejoin for this plan is waiting for every follower's answer" in planner_log
    assert len(r["plans"]) == 3, r["plans"]
    rejoin = r["plans"][2]["stamp_s"]
    assert all(abs(s - rejoin) < 1e-6 for s in r["flown_plan_s"].values()), r["flown_plan_s"]
    assert r["arrival_spread_s"] < 1.0, r


def _follower_logs(log_dir):
    return {re.search(r"follower_(\w+)\.log", f).group(1): f for f in os.listdir(log_dir) if "follower_" in f}
