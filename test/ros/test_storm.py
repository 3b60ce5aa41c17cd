"""Trigger storm (issue 5, item 3): the planner stays responsive and bounded.

Phase 1: 50 valid triggers within about a second, interleaved with 50 malformed ones,
while the solves are slow (degree 8, 300 nodes). At most one request waits and the
latest wins: every valid trigger is answered once, either with a plan or as superseded;
every malformed one is refused; ``/diagnostics`` heartbeats keep coming while the worker
solves; the plan it ends on is the last valid trigger's.
Phase 2: 1000 more triggers (500 valid, 500 malformed) in ten bursts at 200 per second,
with fast solves; the planner's resident memory grows by less than 20 MB and again the last
valid trigger's plan is the one in force.

Answers are matched to triggers by ``trigger_stamp`` (each trigger has its own header
stamp), not by the planner's count.
"""
import math
import time

import numpy as np
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from ros_fleet import Recorder, StraightOdometry, case1, goals_of, record_heartbeats, set_parameter
from trajectory_msgs.msg import MultiDOFJointTrajectory

from bcbs_ros.ros import codec

#: The operator's side keeps every trigger it sends until acknowledged (writer history
#: deep enough for a whole phase); compatible with the planner's reader (qos.TRIGGER).
SENDER = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=ReliabilityPolicy.RELIABLE,
                    durability=DurabilityPolicy.VOLATILE)
RSS_GROWTH_LIMIT_MB = 20.0
#: Wall bounds of phase 1, s: the storm's sending (paced over 1 s) and the largest gap
#: between planner heartbeats (period 1 s). Generous for a loaded 2-core machine.
STORM_SENT_BOUND_S = 5.0
HEARTBEAT_GAP_BOUND_S = 4.0
ANSWERS = {"valid": {"plan_published", "superseded"}, "malformed": {"trigger_refused"}}


def _rss_mb(pid):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError(f"no VmRSS for pid {pid}")


def _tag(stamp_ns):
    return f"{stamp_ns * 1e-9:.9f}"  # as the planner writes trigger_stamp


def _malformed(k, ids, goals, vels, stamp_ns):
    msg = codec.encode_trigger(ids, goals, vels, stamp=stamp_ns)
    kind = k % 5
    if kind == 0:
        msg.points[0].transforms[1].translation.z = math.nan
    elif kind == 1:
        msg.header.frame_id = "odom"
    elif kind == 2:
        msg.points[0].velocities.pop()
    elif kind == 3:
        msg.joint_names = ["uav1", "uav9", "uav3"]
    else:
        msg.points[0].velocities[2].linear.x = 1e9
    return msg


class Storm:
    """Sends interleaved valid and malformed triggers and keeps what each one was."""

    def __init__(self, probe, ids, goals, vels):
        self.pub = probe.publisher("/fleet/replan", MultiDOFJointTrajectory, SENDER)
        self.ids, self.goals, self.vels = ids, goals, vels
        self.kind = {}  # trigger_stamp text -> "valid" / "malformed"
        self.valid_goals = {}  # trigger_stamp text -> goal positions (N, 3)
        self.next_ns = probe.now_ns()

    def _stamp(self):
        self.next_ns += 1_000_000  # 1 ms apart: distinct in the planner's 9-decimal text
        return self.next_ns

    def send(self, n_pairs, duration_s, offset):
        """``n_pairs`` (valid, malformed) pairs spread over ``duration_s``; returns the last
        valid trigger's stamp text."""
        t_start = time.monotonic()
        last = None
        for k in range(n_pairs):
            # Each valid trigger moves every goal by a different few metres, so that its
            # plan can be told from the others'.
            goals = self.goals + np.array([float(offset + k), 0.0, 0.0])
            stamp = self._stamp()
            self.pub.publish(codec.encode_trigger(self.ids, goals, self.vels, stamp=stamp))
            last = _tag(stamp)
            self.kind[last], self.valid_goals[last] = "valid", goals
            stamp = self._stamp()
            self.pub.publish(_malformed(k, self.ids, self.goals, self.vels, stamp))
            self.kind[_tag(stamp)] = "malformed"
            # Pacing the load, not synchronising: the planner is not waited for.
            pause = t_start + (k + 1) * duration_s / n_pairs - time.monotonic()
            if pause > 0:
                time.sleep(pause)
        return last, time.monotonic() - t_start


def _check_answers(storm, answers, tags):
    by_tag = {}
    for level, message, kv in answers:
        if kv.get("trigger_stamp") in tags:
            by_tag.setdefault(kv["trigger_stamp"], []).append((kv["event"], message))
    for tag, got in by_tag.items():
        assert len(got) == 1, (tag, got)  # one answer per trigger
        assert got[0][0] in ANSWERS[storm.kind[tag]], (storm.kind[tag], got)
    return by_tag


def test_trigger_storm_latest_wins_heartbeats_flow_memory_bounded(launch, wall_probe):
    probe = wall_probe
    problem = case1()
    ids = [u.id for u in problem.uavs]
    rec = Recorder(probe, ids, commands=False)
    heartbeats = record_heartbeats(probe)  # (monotonic s, busy)
    odometry = StraightOdometry(probe, problem.uavs, moving=False)
    goals, vels = goals_of(problem)
    # Odometry may be 5 s old: the probe that publishes it shares this process with the
    # storm, and freshness is not what this test is about.
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 60.0,
              "degree": 8, "nodes": 300, "max_odom_age_s": 5.0}
    with launch("planner", params) as planner:
        rec.wait_odometry()
        storm = Storm(probe, ids, goals, vels)

        def published(tag):
            return [d for d in rec.diags if d[2].get("trigger_stamp") == tag and d[2]["event"] == "plan_published"]

        # ---------------------------------------------------------------- phase 1
        t0 = time.monotonic()
        last1, sent_s = storm.send(50, 1.0, 0)
        probe.wait_for(lambda: published(last1), 240.0, "the plan of the storm's last valid trigger")
        t1 = time.monotonic()
        tags1 = set(storm.kind)
        by_tag = _check_answers(storm, rec.diags, tags1)
        events1 = [e for got in by_tag.values() for e, _ in got]
        n_solved = events1.count("plan_published")
        beats = [t for t, _ in heartbeats if t0 <= t <= t1]
        gaps = np.diff([t0] + beats + [t1])
        busy_beats = sum(1 for t, b in heartbeats if t0 <= t <= t1 and b == "true")
        final1 = probe.wait_for(lambda: [p for p in rec.plans if np.allclose(
            p.control_points_of("uav1")[-1], storm.valid_goals[last1][0], atol=1e-6)], 30.0, "plan 1")[-1]
        assert rec.plans[-1] is final1
        for k, uid in enumerate(ids):
            np.testing.assert_allclose(final1.final_state(uid)[0], storm.valid_goals[last1][k], atol=1e-6)

        # ---------------------------------------------------------------- phase 2
        assert set_parameter(probe, "planner", "degree", 6).successful
        assert set_parameter(probe, "planner", "nodes", 100).successful
        rss_before = _rss_mb(planner.popen.pid)
        rss_peak = rss_before
        last2 = None
        # Ten bursts of 100 at 200 per second, each sent once the previous one is answered:
        # a burst fits the trigger queue (depth 100) even while the executor waits for
        # the GIL, so every trigger is answered however loaded the machine is.
        for block in range(10):
            sent_before = set(storm.kind)
            last2, _ = storm.send(50, 0.5, 1000 + 50 * block)
            burst = set(storm.kind) - sent_before
            probe.wait_for(lambda: burst <= {d[2].get("trigger_stamp") for d in rec.diags}, 240.0,
                           f"answers to burst {block + 1}")
            rss_peak = max(rss_peak, _rss_mb(planner.popen.pid))
        probe.wait_for(lambda: published(last2), 240.0, "the plan of phase 2's last valid trigger")
        probe.wait_for(lambda: heartbeats and heartbeats[-1][1] == "false", 30.0, "the planner idle")
        rss_after = _rss_mb(planner.popen.pid)
        by_tag = _check_answers(storm, rec.diags, set(storm.kind))
        final2 = probe.wait_for(lambda: rec.plans and np.allclose(
            rec.plans[-1].control_points_of("uav1")[-1], storm.valid_goals[last2][0], atol=1e-6) and rec.plans,
            30.0, "plan 2")[-1]
        for k, uid in enumerate(ids):
            np.testing.assert_allclose(final2.final_state(uid)[0], storm.valid_goals[last2][k], atol=1e-6)
        assert not [d for d in rec.diags if d[2]["event"] in ("internal_error", "late", "solve_failed")]
        assert planner.alive()
    odometry.close()

    answered = len(by_tag)
    events = [e for got in by_tag.values() for e, _ in got]
    print(f"storm phase 1: 100 triggers sent in {sent_s:.2f} s; {len(events1)} answered; {n_solved} solved, "
          f"{events1.count('superseded')} superseded, {events1.count('trigger_refused')} refused; done "
          f"{t1 - t0:.1f} s after the first; heartbeats {len(beats)} (max gap {gaps.max():.2f} s, "
          f"{busy_beats} while solving)")
    print(f"storm phase 2: 1000 triggers; {answered} of {len(storm.kind)} answered in all; "
          f"{events.count('plan_published')} solved; RSS {rss_before:.1f} MB -> {rss_after:.1f} MB "
          f"(peak {rss_peak:.1f} MB)")
    assert storm.kind[last1] == "valid" and storm.kind[last2] == "valid"
    # Every trigger answered once (the deep trigger and diagnostics queues lose none).
    assert len(events1) == 100 and answered == len(storm.kind) == 1100, (len(events1), answered)
    # Latest wins: a solve starts only when the previous one ends, so during the storm at
    # most sent_s / (shortest solve) solves end, plus the one running at its end and the
    # one for the last trigger; every other valid trigger is superseded.
    shortest_s = min(float(d[2]["solve_time_ms"]) for d in rec.diags
                     if d[2]["event"] == "plan_published" and d[2]["trigger_stamp"] in tags1) / 1e3
    # A storm: the 100 triggers, paced over 1 s, went out as one burst (a generous bound
    # for a starved sender; the pacing figures are the bench's).
    assert sent_s < STORM_SENT_BOUND_S, sent_s
    assert n_solved <= 2 + sent_s / shortest_s, (n_solved, shortest_s)
    assert events1.count("superseded") == 50 - n_solved and events1.count("trigger_refused") == 50, events1
    # /diagnostics throughout, also while solving: heartbeats that say busy came while a
    # solve ran, and no gap is longer than a few missed periods of a starved process
    # (the 1 Hz pacing itself is the bench's figure, not asserted here).
    assert busy_beats >= 1
    assert gaps.max() < HEARTBEAT_GAP_BOUND_S, gaps
    assert rss_after - rss_before < RSS_GROWTH_LIMIT_MB, (rss_before, rss_after)
