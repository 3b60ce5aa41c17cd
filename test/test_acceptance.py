"""FleetAcceptance: which plan each follower holds, from its diagnostics."""
import pytest

from bcbs_ros.ros.acceptance import MAX_PLANS, FleetAcceptance, stamp_ns_of


def kv(plan_stamp="", pending=""):
    return {"plan_stamp": plan_stamp, "pending_plan_stamp": pending}


@pytest.mark.parametrize("text, ns", [("12.000000001", 12_000_000_001), ("0.5", 500_000_000), ("7", 7_000_000_000),
                                      ("", None), ("nan", None), ("-1.0", None), ("1.2.3", None), ("1e3", None)])
def test_stamp_text_parses_exactly_to_nanoseconds(text, ns):
    assert stamp_ns_of(text) == ns


def test_a_late_plan_refused_by_one_follower_is_reported_once_and_only_for_it():
    fa = FleetAcceptance()
    for u in ("uav1", "uav2"):
        fa.observe(u, "plan_accepted", kv("10.000000000"))
    fa.observe("uav1", "plan_accepted", kv("20.000000000"))
    refusal = fa.observe("uav2", "plan_refused", kv("20.000000000"), "plan refused: it arrived 4.2 s late")
    assert refusal.uav_id == "uav2" and refusal.stamp_ns == 20_000_000_000 and "4.2 s" in refusal.reason
    assert fa.observe("uav2", "plan_refused", kv("20.000000000"), "again") is None
    assert set(fa.refusals(20_000_000_000)) == {"uav2"}
    assert fa.newest_held("uav1") == 20_000_000_000 and fa.newest_held("uav2") == 10_000_000_000


def test_refusing_an_unreadable_message_names_the_plan_flown_and_is_not_a_refusal_of_it():
    fa = FleetAcceptance()
    fa.observe("uav1", "heartbeat", kv("10.000000000"))
    assert fa.observe("uav1", "plan_refused", kv("10.000000000"), "unreadable") is None
    assert fa.observe("uav1", "plan_refused", kv("5.000000000"), "older") is None
    assert fa.refusals(10_000_000_000) == {}


def test_a_pending_plan_in_a_heartbeat_counts_as_held():
    fa = FleetAcceptance()
    fa.observe("uav3", "heartbeat", kv("10.000000000", pending="30.000000000"))
    assert fa.newest_held("uav3") == 30_000_000_000
    assert fa.observe("uav3", "plan_refused", kv("30.000000000"), "late") is None


def test_only_the_newest_plans_are_remembered():
    fa = FleetAcceptance()
    for k in range(MAX_PLANS + 3):
        fa.observe("uav1", "plan_refused", kv(f"{k + 1}.0"), "late")
    assert fa.refusals(1_000_000_000) == {}
    assert set(fa.refusals((MAX_PLANS + 3) * 1_000_000_000)) == {"uav1"}
