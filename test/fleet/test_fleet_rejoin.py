"""The rejoin policy: once per trigger, after the answers or a wait, retried, abandoned."""
from dataclasses import replace

import numpy as np
from fleet_cases import line_plan

from bcbs_ros.fleet.acceptance import FleetAcceptance
from bcbs_ros.fleet.rejoin import (MAX_REJOIN_ATTEMPTS, REJOIN_WAIT_S, RejoinPolicy, Retry, rejoin_delay_s,
                                   rejoin_trigger, retry_after)


def test_rejoin_is_spent_once_per_trigger_and_says_why_not_after():
    plan = line_plan()
    policy = RejoinPolicy()
    assert "(rejoin)" in policy.on_refusal(plan, True, 0.0)
    assert policy.on_refusal(plan, True, 0.1) == \
        "the rejoin for this plan is waiting for every follower's answer and will plan it too"
    policy.due_plan = None  # the rejoin went out
    assert policy.on_refusal(plan, True, 5.0) == "the automatic rejoin for this trigger was already spent: send a trigger"
    policy.on_trigger()
    assert "(rejoin)" in policy.on_refusal(plan, True, 9.0)
    assert RejoinPolicy().on_refusal(plan, False, 0.0) == "rejoin_on_refusal is off: send a trigger"


def test_rejoin_waits_for_every_answer_or_the_deadline():
    plan = line_plan(("uav1", "uav2"))
    acc = FleetAcceptance()
    policy = RejoinPolicy()
    policy.on_refusal(plan, True, 100.0)
    acc.observe("uav1", "plan_refused", plan.stamp_ns, message="late")
    assert policy.take_due(acc, 100.5) is None  # uav2 has not answered
    acc.observe("uav2", "plan_accepted", plan.stamp_ns)
    assert policy.take_due(acc, 100.6) is plan
    assert policy.take_due(acc, 100.7) is None  # taken once
    policy.on_trigger()
    policy.on_refusal(plan, True, 200.0)
    silent = FleetAcceptance()
    assert policy.take_due(silent, 200.0 + REJOIN_WAIT_S - 0.01) is None
    assert policy.take_due(silent, 200.0 + REJOIN_WAIT_S) is plan


def test_rejoin_trigger_flies_every_uav_to_its_final_state():
    plan = line_plan(("uav1", "uav2"))
    trig = rejoin_trigger(plan, 123)
    assert trig.uav_ids == plan.uav_ids and trig.stamp_ns == 123
    for k, uid in enumerate(plan.uav_ids):
        np.testing.assert_array_equal(trig.goal_positions[k], plan.final_state(uid).position_m)
        np.testing.assert_array_equal(trig.goal_velocities[k], plan.final_state(uid).velocity_mps)


def test_rejoin_trigger_in_wind_asks_for_the_final_airspeed_not_the_ground_speed():
    # A trigger's velocities are air-relative (as a scenario's): the rejoin toward a plan
    # made in a wind asks for the final ground velocity less that wind.
    wind = np.array([6.0, -2.0, 0.5])
    plan = replace(line_plan(("uav1", "uav2")), wind_mps=wind)
    trig = rejoin_trigger(plan, 123)
    for k, uid in enumerate(plan.uav_ids):
        np.testing.assert_allclose(trig.goal_velocities[k] + wind, plan.final_state(uid).velocity_mps, atol=1e-12)


def test_retry_while_the_target_is_newest_and_refused_then_abandon():
    plan = line_plan()
    acc = FleetAcceptance()
    assert retry_after(plan, 0, plan, acc) is Retry.NONE  # nobody refused it (any more)
    acc.observe("uav1", "plan_refused", plan.stamp_ns, message="late")
    assert retry_after(plan, 0, plan, acc) is Retry.AGAIN
    assert retry_after(plan, MAX_REJOIN_ATTEMPTS - 2, plan, acc) is Retry.AGAIN
    assert retry_after(plan, MAX_REJOIN_ATTEMPTS - 1, plan, acc) is Retry.ABANDON
    newer = line_plan(stamp_ns=plan.stamp_ns + 10**9)
    assert retry_after(plan, 0, newer, acc) is Retry.NONE


def test_each_rejoin_attempt_doubles_the_start_delay():
    assert [rejoin_delay_s(2.0, k) for k in range(MAX_REJOIN_ATTEMPTS)] == [2.0, 4.0, 8.0][:MAX_REJOIN_ATTEMPTS]
