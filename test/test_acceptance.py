"""FleetAcceptance: which plan each follower holds, from its diagnostics."""
import pytest

from bcbs_ros.fleet.acceptance import MAX_PLANS, FleetAcceptance, match_stamp, stamp_ns_of

S = 1_000_000_000


@pytest.mark.parametrize("text, ns", [("12.000000001", 12 * S + 1), ("0.5", S // 2), ("7", 7 * S),
                                      ("", None), ("nan", None), ("-1.0", None), ("1.2.3", None), ("1e3", None)])
def test_stamp_text_parses_exactly_to_nanoseconds(text, ns):
    assert stamp_ns_of(text) == ns


def test_a_wall_clock_stamp_formatted_from_a_float_matches_its_plan():
    stamp = 1_765_790_000_123_456_789
    text = f"{stamp * 1e-9:.9f}"
    assert stamp_ns_of(text) != stamp  # why match_stamp exists
    assert match_stamp(stamp_ns_of(text), [stamp - 5 * S, stamp]) == stamp
    assert match_stamp(stamp + 10_000, [stamp]) == stamp + 10_000
    assert match_stamp(None, [stamp]) is None and match_stamp(5, []) == 5


def test_a_late_plan_refused_by_one_follower_is_reported_once_and_only_for_it():
    fa = FleetAcceptance()
    for u in ("uav1", "uav2"):
        fa.observe(u, "plan_accepted", 10 * S)
    fa.observe("uav1", "plan_accepted", 20 * S)
    refusal = fa.observe("uav2", "plan_refused", 20 * S, message="plan refused: it arrived 4.2 s late")
    assert refusal.uav_id == "uav2" and refusal.stamp_ns == 20 * S and "4.2 s" in refusal.reason
    assert fa.observe("uav2", "plan_refused", 20 * S, message="again") is None
    assert set(fa.refusals(20 * S)) == {"uav2"} and fa.refused("uav2", 20 * S) and not fa.refused("uav1", 20 * S)
    assert fa.newest_held("uav1") == 20 * S and fa.newest_held("uav2") == 10 * S
    # Accepted later after all (a re-publication once it had no plan): no longer refused.
    fa.observe("uav2", "plan_accepted", 20 * S)
    assert fa.refusals(20 * S) == {}


def test_refusing_an_unreadable_message_names_the_plan_flown_and_is_not_a_refusal_of_it():
    fa = FleetAcceptance()
    fa.observe("uav1", "heartbeat", 10 * S)
    assert fa.observe("uav1", "plan_refused", 10 * S, message="unreadable") is None
    assert fa.observe("uav1", "plan_refused", 5 * S, message="older") is None
    assert fa.observe("uav1", "plan_refused", None, message="no plan at all") is None
    assert fa.refusals(10 * S) == {}


def test_a_pending_plan_in_a_heartbeat_counts_as_held():
    fa = FleetAcceptance()
    fa.observe("uav3", "heartbeat", 10 * S, 30 * S)
    assert fa.newest_held("uav3") == 30 * S
    assert fa.observe("uav3", "plan_refused", 30 * S, message="late") is None


def test_only_the_newest_plans_are_remembered():
    fa = FleetAcceptance()
    for k in range(MAX_PLANS + 3):
        fa.observe("uav1", "plan_refused", (k + 1) * S, message="late")
    assert fa.refusals(S) == {}
    assert set(fa.refusals((MAX_PLANS + 3) * S)) == {"uav1"}


def test_a_heartbeat_after_an_epoch_naming_an_older_plan_passes_that_plan_over():
    # A follower whose refusal is still on its way (or that never got the plan) already
    # says in its heartbeats that it flies the older plan past the newer one's epoch.
    fa = FleetAcceptance()
    fa.observe("uav3", "plan_accepted", 10 * S)
    fa.observe("uav3", "heartbeat", 10 * S, None, follower_time_ns=19 * S)  # before plan 20's epoch
    assert not fa.passed_over("uav3", 20 * S)
    fa.observe("uav3", "heartbeat", 10 * S, None, follower_time_ns=21 * S)
    assert fa.passed_over("uav3", 20 * S) and not fa.refused("uav3", 20 * S)
    assert not fa.passed_over("uav3", 10 * S)  # the plan it flies
    # A late heartbeat sent before the epoch does not take the clock back.
    fa.observe("uav3", "heartbeat", 10 * S, None, follower_time_ns=18 * S)
    assert fa.passed_over("uav3", 20 * S)
    # Taken over after all (a late plan within late_plan_max_jump_m): it flies it.
    fa.observe("uav3", "heartbeat", 20 * S, None, follower_time_ns=22 * S)
    assert not fa.passed_over("uav3", 20 * S)


def test_a_plan_waiting_for_its_epoch_is_not_passed_over():
    fa = FleetAcceptance()
    fa.observe("uav1", "heartbeat", 10 * S, 20 * S, follower_time_ns=20 * S + 1)  # pending, switch at next tick
    assert not fa.passed_over("uav1", 20 * S)
    fb = FleetAcceptance()
    fb.observe("uav2", "heartbeat", None, None, follower_time_ns=None)  # holding, no plan: no clock known
    assert not fb.passed_over("uav2", 20 * S)
