#!/usr/bin/env python3
"""The planner under a large fleet's odometry, over real DDS.

Starts the planner for ``--uavs`` UAVs (ids ``uav1`` ..., the starts of the N-UAV circle
of ``bench/scaling.py``) and one publisher process that publishes every UAV's
``/<id>/odom`` at ``--rate-hz`` (each UAV flying straight and level at 25 m/s from its
start, outward, away from the centre, so that the fleet spreads), so ``uavs x rate``
messages a second reach the planner. It measures two windows of ``--duration-s``, the
first with odometry only, the second with ``--triggers`` replan triggers (one every
``duration / triggers`` seconds from its start), in this process:

- the planner's heartbeats (1 Hz on a steady timer): how many came, their spacing (a
  planner whose executor falls behind its odometry callbacks beats late), and how many
  reported a UAV's odometry older than ``max_odom_age_s`` (a backlog of odometry shows as
  stale samples: the planner would be holding messages it has not read yet);
- the planner's CPU (utime + stime of its process over the window, from /proc), per
  odometry message published, and the publisher's rate against its target;
- each trigger, naming every UAV (the planner refuses a trigger that leaves a flying UAV
  out), with goals 4 km further out and 300 m up: the time to the planner's answer and
  what it was (a plan, or a refusal: odometry not fresh, which a backlog would cause, or
  the solve budget ``--solve-budget-s`` spent).

The planner's CPU is its own process's and, with ``solver_isolation`` ``process``, its
solver child's (the live child's and those it has reaped). ``--solver-isolation both``
(the default) runs the whole measurement twice, the solve in a thread of the planner
(before: SLSQP's Fortran holds the GIL, and the executor waits) and in its child process
(after), one after the other in one run, and prints one table.

    python bench/planner_load.py [--uavs 50] [--rate-hz 50] [--duration-s 30] [--triggers 1]
        [--solve-budget-s 20] [--max-odom-age-s 0.5] [--solver-isolation both] [--domain-id 63]
        [--docs [PAGE]]

``--docs`` writes the run as docs/bench/planner_load.md (or PAGE).
"""
from __future__ import annotations

import argparse
import math
import os
import pathlib
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass

import docs_page  # bench/ is on sys.path when run as a script

DOCS_PAGE = "docs/bench/planner_load.md"
#: Boundary speed of the UAVs the publisher flies, m/s (the circle scenario's).
SPEED_MPS = 25.0
#: Goal of a trigger: this far ahead along the UAV's heading, m, and this much higher, m.
GOAL_AHEAD_M = 4000.0
GOAL_CLIMB_M = 300.0


def _circle_starts(n_uavs: int):
    """(ids, positions (N, 3) m, outward headings (N,) rad) of the N-UAV circle's starts."""
    from scaling import circle  # the same circle as the scaling bench (bench/ is on sys.path)

    problem = circle(n_uavs)
    ids = [u.id for u in problem.uavs]
    pos = [u.start.position_m for u in problem.uavs]
    heading = [u.start.heading_rad + math.pi for u in problem.uavs]
    return ids, pos, heading


def publisher(args) -> int:
    """Child process: every UAV's odometry at ``rate_hz`` until SIGINT; prints a summary."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.executors import ExternalShutdownException

    from bcbs_ros.ros import codec, qos

    ids, pos, heading = _circle_starts(args.uavs)
    rclpy.init()
    node = rclpy.create_node("bcbs_load_odometry")
    pubs = [node.create_publisher(Odometry, f"/{u}/odom", qos.ODOMETRY) for u in ids]
    t0 = time.monotonic()
    sent = [0]
    last = [0.0, 0.0]  # time of the last round, s since t0; longest gap between rounds, s

    def tick():
        t = time.monotonic() - t0
        last[1] = max(last[1], t - last[0]) if sent[0] else 0.0
        last[0] = t
        # A late timer (a loaded machine) publishes the rounds it missed, up to a second's
        # worth: the planner is to see the target rate on average.
        due = min(int(t * args.rate_hz) + 1 - sent[0] // len(pubs), int(args.rate_hz))
        stamp = node.get_clock().now()
        for _ in range(max(due, 0)):
            for k, pub in enumerate(pubs):
                x = pos[k][0] + SPEED_MPS * t * math.cos(heading[k])
                y = pos[k][1] + SPEED_MPS * t * math.sin(heading[k])
                pub.publish(codec.encode_odometry(stamp, ids[k], (x, y, pos[k][2], SPEED_MPS, 0.0, heading[k])))
            sent[0] += len(pubs)

    node.create_timer(1.0 / args.rate_hz, tick)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        wall = time.monotonic() - t0
        cpu = time.process_time()
        print(f"SENT {sent[0]} {wall:.3f} {cpu:.3f} {last[1]:.3f}", flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _stat(pid: int) -> list:
    """The fields of /proc/<pid>/stat after the command name (field 3, the state, first)."""
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().rsplit(")", 1)[1].split()


def _cpu_s(pid: int) -> tuple:
    """(utime + stime of process ``pid``, that of its children: those it has reaped plus
    those alive), s."""
    tick = os.sysconf("SC_CLK_TCK")
    fields = _stat(pid)
    children = int(fields[13]) + int(fields[14])  # cutime + cstime: the reaped ones
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                child = _stat(int(entry))
            except OSError:  # ended meanwhile
                continue
            if int(child[1]) == pid:
                children += int(child[11]) + int(child[12])
    return (int(fields[11]) + int(fields[12])) / tick, children / tick


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--uavs", type=int, default=50, help="fleet size, >= 2 (default 50)")
    ap.add_argument("--rate-hz", type=float, default=50.0, help="odometry rate per UAV, Hz (default 50)")
    ap.add_argument("--duration-s", type=float, default=30.0,
                    help="length of each measured window (odometry only, then with triggers), wall s (default 30)")
    ap.add_argument("--triggers", type=int, default=1,
                    help="whole-fleet triggers sent in the second window (default 1; 0: no second window)")
    ap.add_argument("--solve-budget-s", type=float, default=20.0,
                    help="the planner's solve_budget_s, s (default 20)")
    ap.add_argument("--max-odom-age-s", type=float, default=0.5,
                    help="the planner's max_odom_age_s, s (default 0.5, the planner's default); a loaded "
                         "machine that pauses the publisher needs more for a trigger to be planned")
    ap.add_argument("--solver-isolation", choices=("both", "thread", "process"), default="both",
                    help="the planner's solver_isolation: thread, process, or both, one after the other "
                         "(default both)")
    ap.add_argument("--domain-id", type=int, default=63, help="ROS_DOMAIN_ID of the run (default 63)")
    ap.add_argument("--publisher", action="store_true", help=argparse.SUPPRESS)
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    if args.uavs < 2 or args.rate_hz <= 0 or args.duration_s <= 0 or args.triggers < 0:
        ap.error("--uavs >= 2, --rate-hz > 0, --duration-s > 0, --triggers >= 0")
    if args.publisher:
        return publisher(args)
    with docs_page.record(args.docs, "The planner under a large fleet's odometry", script=__file__, argv=argv,
                          extras=("rclpy",)):
        isolations = ("thread", "process") if args.solver_isolation == "both" else (args.solver_isolation,)
        runs = [run(args, isolation) for isolation in isolations]
        _report(args, runs)
        return 0


def _start_publisher(args, env, logs: pathlib.Path):
    out = open(logs / "publisher.log", "w")
    cmd = [sys.executable, os.path.abspath(__file__), "--publisher", "--uavs", str(args.uavs),
           "--rate-hz", str(args.rate_hz)]
    return subprocess.Popen(cmd, env=env, stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL), out


def _stop(proc, out, timeout_s=10.0):
    """SIGINT, then SIGTERM; the child's printed output."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        if proc.poll() is None:
            proc.send_signal(sig)
            try:
                proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                continue
    out.close()
    return pathlib.Path(out.name).read_text(errors="replace")


@dataclass(frozen=True)
class _Beat:
    """One planner heartbeat as heard here: when (monotonic s), how many UAVs' odometry it
    called fresh, its stale-odometry text ("" when none), and whether a solve was running."""

    t_s: float
    fresh: int
    stale: str
    busy: bool


class _Phase:
    """One measured window: its start (monotonic s), the planner's CPU then ((own, its
    children's), s), and the heartbeats that came in it."""

    def __init__(self, name, t0, cpu0, first_beat):
        self.name, self.t0, self.cpu0, self.first_beat = name, t0, cpu0, first_beat
        self.window = self.cpu = self.child_cpu = 0.0
        self.beats = []

    def close(self, t1, cpu1, mon):
        self.window = t1 - self.t0
        self.cpu, self.child_cpu = cpu1[0] - self.cpu0[0], cpu1[1] - self.cpu0[1]
        with mon.cond:
            self.beats = mon.beats[self.first_beat:]


@dataclass(frozen=True)
class _Run:
    """One planner's measurement: its ``solver_isolation``, the phases, the triggers sent
    ((stamp text, monotonic s)), the answers heard, the publisher's summary line, the load
    averages before and after, and the log directory."""

    isolation: str
    phases: list
    sent: list
    answers: dict
    published_summary: str
    load: tuple
    logs: pathlib.Path


class _Monitor:
    """What this process hears from the planner on /diagnostics."""

    def __init__(self):
        self.cond = threading.Condition()
        self.beats = []  # of _Beat
        self.answers = {}  # trigger stamp text -> (monotonic s, level, kv)

    def on_diag(self, msg):
        from bcbs_ros.ros import codec
        t = time.monotonic()
        with self.cond:
            for st in msg.status:
                if st.name != codec.PLANNER_STATUS_NAME:
                    continue
                kv = {v.key: v.value for v in st.values}
                if kv.get("event") == "heartbeat":
                    fresh = [u for u in kv.get("fresh_odometry", "").split(",") if u]
                    self.beats.append(_Beat(t, len(fresh), kv.get("stale_odometry", ""), kv.get("busy") == "true"))
                elif kv.get("trigger_stamp"):
                    self.answers[kv["trigger_stamp"]] = (t, codec.status_level(st), dict(kv, message=st.message))
            self.cond.notify_all()

    def wait(self, pred, timeout_s, what):
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while not pred():
                if time.monotonic() > deadline:
                    raise TimeoutError(what)
                self.cond.wait(0.1)


def _trigger_goals(pos, heading, elapsed_s):
    """Goal positions (N, 3) m and velocities (N, 3) m/s of a trigger ``elapsed_s`` after
    the publisher started: ``GOAL_AHEAD_M`` beyond where each UAV is, ``GOAL_CLIMB_M`` up."""
    goals, vels = [], []
    for k in range(len(pos)):
        c, s = math.cos(heading[k]), math.sin(heading[k])
        ahead = SPEED_MPS * elapsed_s + GOAL_AHEAD_M
        goals.append((pos[k][0] + ahead * c, pos[k][1] + ahead * s, pos[k][2] + GOAL_CLIMB_M))
        vels.append((SPEED_MPS * c, SPEED_MPS * s, 0.0))
    return goals, vels


def run(args, isolation: str) -> _Run:
    """Start the planner (``solver_isolation`` ``isolation``) and the publisher, measure the
    windows."""
    import numpy as np
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from bcbs_ros.demo import Children, node_environment
    from bcbs_ros.fleet.acceptance import stamp_text
    from bcbs_ros.ros import codec, qos

    ids, pos, heading = _circle_starts(args.uavs)
    logs = pathlib.Path(tempfile.mkdtemp(prefix="bcbs_load_"))
    # Each isolation on its own domain: no late announcement of the previous run's nodes.
    env = node_environment(args.domain_id + ("thread", "process").index(isolation), logs)
    load_before = os.getloadavg()
    children = Children(env, logs)
    children.start("planner", "planner", {"uav_ids": ids, "start_delay_s": 1.0,
                                          "solve_budget_s": float(args.solve_budget_s),
                                          "max_odom_age_s": float(args.max_odom_age_s),
                                          "solver_isolation": isolation})
    planner_pid = children.procs[0][1].pid
    pub_proc, pub_out = _start_publisher(args, env, logs)
    t_publisher = time.monotonic()
    rclpy.init()
    node = rclpy.create_node("bcbs_load_bench")
    mon = _Monitor()
    node.create_subscription(DiagnosticArray, "/diagnostics", mon.on_diag, qos.DIAGNOSTICS)
    trig = node.create_publisher(MultiDOFJointTrajectory, "/fleet/replan", qos.TRIGGER)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    threading.Thread(target=ex.spin, daemon=True).start()
    sent = []  # (stamp text, monotonic s published, pair)
    published_summary = ""
    try:
        # Up: a heartbeat that has every UAV's odometry fresh and the solver loaded, and
        # the planner's trigger subscription known here.
        mon.wait(lambda: mon.beats and mon.beats[-1].fresh == len(ids) and not mon.beats[-1].busy
                 and node.count_subscribers("/fleet/replan") >= 1, 180.0, "planner up with every odometry fresh")
        phases = [_Phase("odometry only", time.monotonic(), _cpu_s(planner_pid), len(mon.beats))]
        time.sleep(args.duration_s)
        phases[0].close(time.monotonic(), _cpu_s(planner_pid), mon)
        if args.triggers:
            phases.append(_Phase("odometry and whole-fleet triggers", time.monotonic(), _cpu_s(planner_pid),
                                 len(mon.beats)))
            gap = args.duration_s / args.triggers
            for n in range(args.triggers):
                time.sleep(max(0.0, phases[1].t0 + n * gap - time.monotonic()))
                goals, vels = _trigger_goals(pos, heading, time.monotonic() - t_publisher)
                stamp = node.get_clock().now().nanoseconds
                sent.append((stamp_text(stamp), time.monotonic()))
                trig.publish(codec.encode_trigger(ids, np.array(goals), np.array(vels), stamp=stamp))
            time.sleep(max(0.0, phases[1].t0 + args.duration_s - time.monotonic()))
            phases[1].close(time.monotonic(), _cpu_s(planner_pid), mon)
        try:
            mon.wait(lambda: all(tag in mon.answers for tag, _ in sent), args.solve_budget_s + 60.0,
                     "every trigger answered")
        except TimeoutError:
            pass
    finally:
        published_summary = _stop(pub_proc, pub_out)
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        children.stop()
    return _Run(isolation, phases, sent, dict(mon.answers), published_summary, (load_before[0], os.getloadavg()[0]),
                logs)


def _answer_text(kv) -> str:
    """The parts of an answer's key-values worth a table cell."""
    keys = ("event", "T_s", "solve_time_ms", "iterations", "certified_min_separation_m", "message")
    return ", ".join(f"{k} = {kv[k][:160]}" for k in keys if kv.get(k))


def _publisher_rate(run_: _Run, target: float) -> float:
    """Print the publisher's summary of ``run_``; its rate, messages/s (nan without one)."""
    line = [ln for ln in run_.published_summary.splitlines() if ln.startswith("SENT ")]
    if not line:
        print(f"solve in a {run_.isolation}: no publisher summary")
        return math.nan
    _, n_sent, pub_wall, pub_cpu, pub_gap = line[-1].split()
    rate = int(n_sent) / float(pub_wall)
    print(f"solve in a {run_.isolation}: odometry published: {int(n_sent)} messages in {float(pub_wall):.1f} s = "
          f"{rate:.0f} /s (target {target:.0f} /s); publisher CPU {float(pub_cpu):.1f} s; its longest pause between "
          f"rounds {float(pub_gap):.2f} s (a pause that long makes every UAV's odometry that old, whatever the "
          f"planner does); load average {run_.load[0]:.2f} before, {run_.load[1]:.2f} after; logs {run_.logs}")
    return rate


def _report(args, runs):
    """Print the table: one column per phase of each run, then each trigger's answer."""
    import numpy as np

    n_uavs = args.uavs
    rates = [_publisher_rate(r, args.uavs * args.rate_hz) for r in runs]
    print(f"\n{args.uavs} UAVs' odometry at {args.rate_hz:g} Hz into the planner over real DDS, the solve in a "
          f"thread of the planner (before) and in its child process (after).\n")
    cols = [(r, p, rate) for r, rate in zip(runs, rates) for p in r.phases]
    print("| measure | " + " | ".join(f"{r.isolation}: {p.name}" for r, p, _ in cols) + " |")
    print("|---|" + "---|" * len(cols))

    def row(name, cells):
        print(f"| {name} | " + " | ".join(cells) + " |")
    row("window, s", [f"{p.window:.1f}" for _, p, _ in cols])
    row("planner CPU, s (share of one core)", [f"{p.cpu:.2f} ({100.0 * p.cpu / p.window:.0f} %)" for _, p, _ in cols])
    row("its solver process's CPU, s (share of one core)",
        [f"{p.child_cpu:.2f} ({100.0 * p.child_cpu / p.window:.0f} %)" if r.isolation == "process" else "-"
         for r, p, _ in cols])
    row("planner CPU per odometry message, us", [f"{1e6 * p.cpu / (rate * p.window):.0f}" for _, p, rate in cols])
    row("heartbeats (expected about one a second)", [f"{len(p.beats)}" for _, p, _ in cols])
    row("of them while solving (busy)", [f"{sum(1 for b in p.beats if b.busy)}" for _, p, _ in cols])
    spacing = [np.diff([b.t_s for b in p.beats]) for _, p, _ in cols]
    row("heartbeat spacing, s: median",
        [f"{statistics.median(d):.3f}" if d.size else "-" for d in spacing])
    # The window's ends count: a planner that stops beating leaves no spacing to measure.
    silence = [np.diff([p.t0] + [b.t_s for b in p.beats] + [p.t0 + p.window]).max() for _, p, _ in cols]
    row("longest time without a heartbeat, s", [f"{d:.2f}" for d in silence])
    row("heartbeats with a UAV's odometry older than max_odom_age_s",
        [f"{sum(1 for b in p.beats if b.fresh < n_uavs)} of {len(p.beats)}" for _, p, _ in cols])
    row("first stale report (oldest ages)", [_first_stale(p.beats) for _, p, _ in cols])
    for r in runs:
        for n, (tag, t_pub) in enumerate(r.sent, 1):
            got = r.answers.get(tag)
            if got is None:
                print(f"\nsolve in a {r.isolation}, trigger {n}: no answer")
                continue
            t, level, kv = got
            print(f"\nsolve in a {r.isolation}, trigger {n}: {'planned' if level == 0 else 'refused'}, answered "
                  f"after {(t - t_pub) * 1e3:.0f} ms: {_answer_text(kv)}")


def _first_stale(beats) -> str:
    """The stale list of the first heartbeat that had one, shortened to its first ages."""
    for b in beats:
        if b.stale:
            parts = b.stale.split(", ")
            return ", ".join(parts[:3]) + (f" ... ({len(parts)} UAVs)" if len(parts) > 3 else "")
    return "-"


if __name__ == "__main__":
    raise SystemExit(main())
