"""Hostile plans and triggers over real DDS (issue 5, item 5): >= 500 each, published
from the test to a running follower and a running planner.

Neither node may crash or stop answering; each refusal is logged with its reason; the
follower never flies anything but the valid plan in force (its setpoints stay exactly on
that plan's curve), and both still take a valid plan or trigger afterwards.

The hostile messages are the in-process fuzz's (:mod:`hostile`, hypothesis,
derandomized). A follower refuses a plan it cannot decode; one that decodes is a
well-formed plan, which a follower rightly takes if it is newer, so such messages are
sent with an epoch older than the plan in force: every message sent must be refused.
Messages are sent one at a time, each after the previous one's answer (a diagnostic),
because ``/fleet/plan`` keeps only the newest sample (depth 1) and a burst would test
the queue, not the validation.
"""
from __future__ import annotations

import collections
import re

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from hostile import hostile_plans, hostile_triggers
from hypothesis import HealthCheck, Phase, given, settings
from nav_msgs.msg import Odometry
from ros_harness import harness, ros_fleet
from trajectory_msgs.msg import MultiDOFJointTrajectory

from bcbs_ros.core.errors import BcbsError
from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.ros import codec, qos

EXAMPLES = 520
FUZZ = settings(max_examples=EXAMPLES, derandomize=True, database=None, deadline=None,
                phases=[Phase.generate], suppress_health_check=list(HealthCheck))
ANSWER_TIMEOUT_S = 20.0
ERROR = 2


@pytest.fixture
def wall_probe(ros_env):
    """The harness probe on wall time (the nodes here run without /clock)."""
    p = harness.Probe(use_sim_time=False)
    yield p
    p.close()


class FollowerDiagnostics:
    def __init__(self, probe, uid):
        self.name = f"bcbs_follower/{uid}"
        self.events = []
        probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS, self._on)

    def _on(self, msg):
        for st in msg.status:
            if st.name == self.name:
                kv = {v.key: v.value for v in st.values}
                self.events.append((codec.status_level(st), kv.get("event"), st.message))

    def count(self, event):
        return sum(1 for e in self.events if e[1] == event)


def _line_plan(epoch_ns, ids, T=600.0):
    """A straight level line at 25 m/s per UAV (valid, slow, long)."""
    P = []
    for k, _ in enumerate(ids):
        start = np.array([0.0, 1000.0 * k, 3000.0])
        P.append(np.linspace(start, start + [25.0 * T, 0.0, 0.0], 4))
    return make_plan(epoch_ns, ids, P, T)


def test_follower_refuses_500_hostile_plans_and_flies_only_the_valid_one(launch, wall_probe):
    probe = wall_probe
    uid = "uav1"
    setpoints = []
    probe.record(f"/{uid}/command/trajectory", MultiDOFJointTrajectory, qos.COMMAND,
                 lambda m: setpoints.append(codec.decode_setpoint(m)))
    diags = FollowerDiagnostics(probe, uid)
    plan_pub = probe.publisher("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN)
    odom_pub = probe.publisher(f"/{uid}/odom", Odometry, qos.ODOMETRY)
    with launch("follower", {"uav_id": uid, "rate_hz": 20.0}) as follower:
        # The follower holds from its first odometry: give it some until it commands.
        def commanding():
            odom_pub.publish(codec.encode_odometry(probe.now_ns(), uid, [0.0, 0.0, 3000.0, 25.0, 0.0, 0.0]))
            return bool(setpoints)
        probe.wait_for(commanding, 60.0, "the follower's first setpoint")
        valid = _line_plan(probe.now_ns() + 500_000_000, (uid, "uav2"))
        plan_pub.publish(codec.plan_to_msg(valid))
        probe.wait_for(lambda: diags.count("plan_accepted") == 1, 30.0, "the valid plan accepted")

        sent = collections.Counter()

        refused = []  # the well-formed hostile plans sent, each refused once

        @FUZZ
        @given(msg=hostile_plans(ids=(uid, "uav2"), stamp_ns=valid.stamp_ns + 10**9))
        def send(msg):
            try:
                plan = codec.decode_plan(msg)
            except BcbsError:
                sent["malformed"] += 1
            else:
                if uid not in plan.uav_ids:
                    sent["skipped: not for this UAV"] += 1
                    return
                # Well-formed: make it older than the plan in force (a replayed or stale plan).
                older_ns = int(valid.stamp_ns) - 1 - (msg.header.stamp.nanosec % 10**9)
                msg.header.stamp = codec.ns_to_time(max(older_ns, 0))
                plan = codec.decode_plan(msg)
                if any(plan.same_as(p) for p in refused[-64:]):
                    # An exact copy of a plan refused before (hypothesis repeats examples): the
                    # follower answers a copy once, as it does a planner's repeat.
                    sent["exact copy of the last refused"] += 1
                    plan_pub.publish(msg)
                    assert follower.alive(), follower.output()[-3000:]
                    return
                sent["well-formed, older"] += 1
                refused.append(plan)
            before = diags.count("plan_refused")
            plan_pub.publish(msg)
            probe.wait_for(lambda: diags.count("plan_refused") > before, ANSWER_TIMEOUT_S,
                           f"refusal of hostile plan {sum(sent.values())}")
            assert follower.alive(), follower.output()[-3000:]

        send()
        n_sent = sent["malformed"] + sent["well-formed, older"]
        print("hostile plans over DDS:", dict(sent))
        assert n_sent >= 500 and sent["well-formed, older"] >= 30, sent

        # It still takes a valid, newer plan.
        newer = _line_plan(probe.now_ns() + 500_000_000, (uid,), T=300.0)
        plan_pub.publish(codec.plan_to_msg(newer))
        probe.wait_for(lambda: diags.count("plan_accepted") == 2, 30.0, "the newer valid plan accepted")
        probe.wait_for(lambda: sum(s.stamp_ns >= newer.stamp_ns for s in setpoints) >= 20, 30.0,
                       "flying the newer plan")
        assert follower.alive()
    log = follower.output()

    # Every refusal logged, each with a reason.
    refusals = re.findall(r"plan refused: (.*?); keeping the current plan", log)
    assert len(refusals) == n_sent, (len(refusals), n_sent)
    assert all(len(r) > 10 for r in refusals)
    assert diags.count("plan_refused") == n_sent
    assert all(level == ERROR for level, event, _ in diags.events if event == "plan_refused")
    # Only the valid plans were ever flown: every setpoint is finite, and after each
    # valid epoch lies on that plan's curve.
    assert all(np.all(np.isfinite(np.r_[s.position_m, s.velocity_mps, s.acceleration_mps2])) for s in setpoints)
    for plan, t_from, t_to in ((valid, valid.stamp_ns, newer.stamp_ns), (newer, newer.stamp_ns, None)):
        traj = BezierTrajectory(plan.control_points_of(uid), plan.duration_s)
        window = [s for s in setpoints if s.stamp_ns >= t_from and (t_to is None or s.stamp_ns < t_to)]
        assert len(window) > 10
        p, _, _ = traj.sample(np.array([plan.time_into_plan_s(s.stamp_ns) for s in window]))
        off = float(np.max(np.linalg.norm(p - np.array([s.position_m for s in window]), axis=1)))
        assert off < 1e-6, off


def test_planner_answers_500_hostile_triggers_and_then_a_valid_one(launch, wall_probe):
    probe = wall_probe
    problem = ros_fleet.case1()
    ids = [u.id for u in problem.uavs]
    rec = ros_fleet.Recorder(probe, ids, commands=False)
    # Straight flight from the Table 1 states, stamped now: the planner's odometry stays fresh.
    ros_fleet.StraightOdometry(probe, problem.uavs)
    # A short budget: well-formed triggers with reachable goals are solved, and a solve
    # that does not converge in it is answered as failed (the storm is item 3, not here).
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "solve_budget_s": 0.25, "start_delay_s": 5.0}
    with launch("planner", params) as planner:
        rec.wait_odometry()
        rec.wait_planner_listening()
        answers = collections.Counter()

        @FUZZ
        @given(msg=hostile_triggers(ids=ids))
        def send(msg):
            seq = sum(answers.values()) + 1
            rec.trigger_pub.publish(msg)
            level, message, kv = rec.wait_answer(seq, ANSWER_TIMEOUT_S)
            answers[kv["event"]] += 1
            assert message and kv["event"] in {"trigger_refused", "solve_failed", "late", "plan_published"}, kv
            assert planner.alive(), planner.output()[-3000:]

        send()
        n = sum(answers.values())
        print("hostile triggers over DDS:", dict(answers))
        assert n >= 500 and answers["trigger_refused"] >= 300, answers
        assert answers["solve_failed"] + answers["plan_published"] + answers["late"] >= 5, answers  # solver reached
        assert not any(d[2]["event"] == "internal_error" for d in rec.diags)

        # Still answers a valid trigger: case 1's goals, with time to solve.
        ros_fleet.set_parameter(probe, "planner", "solve_budget_s", 0.0)
        positions, velocities = ros_fleet.goals_of(problem)
        plans_before = len(rec.plans)
        rec.trigger(ids, positions, velocities)
        level, message, kv = rec.wait_answer(n + 1, 120.0)
        assert level == 0 and kv["event"] == "plan_published", message
        probe.wait_for(lambda: len(rec.plans) > plans_before, 30.0, "the valid plan")
        assert planner.alive()
    log = planner.output()
    logged = len(re.findall(r"trigger \d+ refused: .+; plan in force kept", log))
    assert logged == answers["trigger_refused"], (logged, answers)
    assert len(re.findall(r"trigger \d+: no certified-safe plan", log)) == answers["solve_failed"]
