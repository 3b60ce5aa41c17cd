"""Which plan each UAV flies, and how many are remembered."""
from dataclasses import dataclass

from fleet_cases import T0_NS, line_plan

from bcbs_ros.core.plan import FleetPlan
from bcbs_ros.fleet.acceptance import FleetAcceptance
from bcbs_ros.fleet.history import PLAN_HISTORY, PlanHistory, in_force, restricted

S = 10**9


@dataclass(frozen=True)
class Stored:
    plan: FleetPlan
    certified_min_separation_m: float = 300.0


def test_plan_at_is_the_newest_in_force_not_refused_nor_passed_over():
    a, b = line_plan(stamp_ns=T0_NS), line_plan(stamp_ns=T0_NS + 20 * S)
    h = PlanHistory([Stored(a), Stored(b)], "published")
    acc = FleetAcceptance()
    assert h.plan_at("uav1", T0_NS + 5 * S, acc) is a
    assert h.plan_at("uav1", T0_NS + 25 * S, acc) is b
    assert h.plan_at("uav1", T0_NS - S, acc) is None
    assert h.plan_at("uav9", T0_NS + 25 * S, acc) is None
    acc.observe("uav1", "plan_refused", b.stamp_ns, message="late")
    assert h.plan_at("uav1", T0_NS + 25 * S, acc) is a
    # uav2's heartbeat after b's epoch names a: it never got b.
    acc.observe("uav2", "heartbeat", a.stamp_ns, follower_time_ns=b.stamp_ns + S)
    assert h.plan_at("uav2", T0_NS + 25 * S, acc) is a


def test_history_keeps_the_newest_plans_and_adds_before_it_commits():
    plans = [Stored(line_plan(stamp_ns=T0_NS + k * S)) for k in range(PLAN_HISTORY + 2)]
    h = PlanHistory(plans[:2])
    items = h.with_new(plans[2])
    assert h.newest is plans[1]  # not yet current
    h.replace(items, "published")
    assert h.newest is plans[2] and h.source == "published"
    for p in plans[3:]:
        h.replace(h.with_new(p), "published")
    assert h.items == plans[-PLAN_HISTORY:] and h.newest_stamp_ns == plans[-1].plan.stamp_ns
    assert set(h.plans_by_stamp()) == {p.plan.stamp_ns for p in plans[-PLAN_HISTORY:]}


def test_in_force_names_each_uav_once_with_its_newest_plan_rows_unchanged():
    ids = ("uav1", "uav2", "uav3")
    fleet_plan = line_plan(ids, stamp_ns=T0_NS)
    named2 = line_plan(("uav2",), stamp_ns=T0_NS + 10 * S, spacing=0.0)
    named3 = line_plan(("uav3",), stamp_ns=T0_NS + 20 * S, spacing=0.0)
    out = in_force([Stored(fleet_plan), Stored(named2), Stored(named3)])
    assert [(p.stamp_ns, p.uav_ids) for p in out] == [(T0_NS, ("uav1",)), (named2.stamp_ns, ("uav2",)),
                                                      (named3.stamp_ns, ("uav3",))]
    assert out[-1] is named3  # the newest whole
    kept = out[0]
    assert kept.duration_s == fleet_plan.duration_s
    assert (kept.control_points_of("uav1") == fleet_plan.control_points_of("uav1")).all()
    # A fleet plan after them all supersedes every one.
    again = line_plan(ids, stamp_ns=T0_NS + 30 * S)
    assert in_force([Stored(fleet_plan), Stored(named2), Stored(again)]) == [again]


def test_restricted_keeps_the_plan_order_and_the_rows_unchanged():
    plan = line_plan(("uav1", "uav2", "uav3"))
    sub = restricted(plan, ["uav3", "uav1"])
    assert sub.uav_ids == ("uav1", "uav3") and sub.stamp_ns == plan.stamp_ns
    assert (sub.control_points[1] == plan.control_points[2]).all()
