"""The plan writer's history holds every UAV's plan in force, for late followers."""
from dataclasses import dataclass

from fleet_cases import T0_NS, line_plan

from bcbs_ros.core.plan import FleetPlan
from bcbs_ros.fleet.history import in_force
from bcbs_ros.fleet.latched import LatchedPlans

S = 10**9
IDS = ("uav1", "uav2", "uav3")


@dataclass(frozen=True)
class Stored:
    plan: FleetPlan
    certified_min_separation_m: float = 300.0


class _Writer:
    """A KEEP_LAST writer history of ``depth`` (what DDS replays to a late reader) fed as
    the planner feeds its publisher: re-publications first, then the plan."""

    def __init__(self, depth):
        self.depth, self.history, self.latched = depth, [], LatchedPlans(depth)

    def publish(self, plan, stored):
        for older in self.latched.to_republish(plan, in_force(stored)):
            self._put(older)
        self._put(plan)

    def _put(self, plan):
        self.history = (self.history + [plan])[-self.depth:]
        self.latched.sent(plan)

    def replayed_to(self, uid):
        """The plan a late follower of ``uid`` flies: the newest naming it in the replay."""
        named = [p for p in self.history if uid in p.uav_ids]
        return named[-1] if named else None


def test_after_many_named_replans_a_late_follower_of_each_uav_gets_its_plan_in_force():
    w = _Writer(depth=len(IDS) + 1)
    fleet_plan = line_plan(IDS, stamp_ns=T0_NS)
    stored = [Stored(fleet_plan)]
    w.publish(fleet_plan, stored)
    newest_of = dict.fromkeys(IDS, fleet_plan)
    for k in range(1, 12):  # uav2 and uav3 replanned in turn, uav1 never
        uid = ("uav2", "uav3")[k % 2]
        plan = line_plan((uid,), stamp_ns=T0_NS + k * S, spacing=0.0)
        stored.append(Stored(plan))
        newest_of[uid] = plan
        w.publish(plan, stored)
        assert w.history[-1] is plan  # a depth-1 reader still gets the newest message
        for u in IDS:
            got = w.replayed_to(u)
            assert got.stamp_ns == newest_of[u].stamp_ns, (k, u)
            assert (got.control_points_of(u) == newest_of[u].control_points_of(u)).all()
        # No message names a UAV with an epoch newer than its plan in force, so a running
        # follower is never sent an older plan naming it after a newer one.
        for p in w.history:
            assert all(p.stamp_ns <= newest_of[u].stamp_ns for u in p.uav_ids)


def test_nothing_is_republished_while_the_history_still_holds_every_plan_in_force():
    w = _Writer(depth=len(IDS) + 4)
    a = line_plan(IDS, stamp_ns=T0_NS)
    b = line_plan(("uav2",), stamp_ns=T0_NS + S, spacing=0.0)
    w.publish(a, [Stored(a)])
    w.publish(b, [Stored(a), Stored(b)])
    assert w.history == [a, b]


def test_a_new_writer_gets_the_older_plans_in_force_before_the_newest():
    a = line_plan(IDS, stamp_ns=T0_NS)
    b = line_plan(("uav2",), stamp_ns=T0_NS + S, spacing=0.0)
    w = _Writer(depth=len(IDS) + 4)  # a restarted planner re-publishing its state file
    w.publish(b, [Stored(a), Stored(b)])
    assert [(p.stamp_ns, p.uav_ids) for p in w.history] == [(a.stamp_ns, ("uav1", "uav3")), (b.stamp_ns, ("uav2",))]
