"""Replan latency over real DDS: trigger -> plan accepted by every follower.

Starts sim_clock (real time), three sim_uav, three follower and the planner, each its own
process, for paper case 1. Then sends ``--triggers`` replans (the Table 1 mission points,
from wherever the UAVs are) one after another and, for each, measures:

- ``latency``: trigger published -> the last of the three followers reported
  ``plan_accepted`` for the new plan on /diagnostics (this process's monotonic clock, so
  it includes one extra DDS hop back to this process, well under a millisecond locally),
- ``latency (logs)``: the same end point read from the followers' own log lines
  ("plan accepted: epoch ...", stamped by rcutils with the system clock when the
  follower accepts, just before its diagnostic): free of the hop back, and of its
  retransmissions on a lossy link,
- ``delivery``: the planner's "plan published" log line -> the last follower's
  "plan accepted" line (system clock): plan transport, decode and acceptance,
- ``to bench``: trigger published -> the plan itself received here,
- ``handling``: the planner's ``handling_ms``, trigger arrival -> plan published,
- ``solve``: the planner's own ``solve_time_ms`` (solve and verification),
- ``reference solve``: the problem the planner solved, rebuilt here (every UAV's start
  state taken from the previous plan at the new epoch, as the planner predicts it when
  odometry agrees with the plan) and solved in this process between triggers, so that
  the planner's solve can be compared with the same solve under the same load. A replan
  from mid-flight states takes more SLSQP iterations than case 1 from its Table 1 start.

Prints medians (and min / max) after one warm-up trigger, which is shown on its own, and
the load average before and after.

``--loss PCT`` (root; iproute2 and nftables) runs everything inside a fresh network
namespace whose nftables input chain drops PCT % of UDP datagrams, with Fast DDS on UDP
only (as ``test/faults/netns.py`` does, and for the reasons it gives).
``--planner-param NAME=VALUE`` overrides a planner parameter (e.g.
``plan_repeat_period_s=0`` to switch the plan repeats off).

    python bench/bench_replan_latency.py [--triggers 20] [--domain-id 57] [--loss 20]
        [--solver-isolation both [--isolation-rounds 1]] [--docs [PAGE]]

``--docs`` also writes the run as docs/bench/replan_latency.md (or PAGE).

``--solver-isolation both`` runs the whole measurement with the planner's
``solver_isolation`` ``thread``, then ``process`` (``--isolation-rounds`` times, in turn,
each with fresh nodes) and ends with a table of the two side by side: every round's
per-trigger latencies and the planner's handling minus its solve (the cost of handing the
solve to the solver process shows there, free of the solve's own spread).

``--scopes N`` adds a second table: one UAV of an N-UAV fleet replanned with
``replan_scope`` ``named`` against ``fleet``, the same replans through the planner's
request path in this process (``bench/scope_latency.py``; ``--scope-replans`` of them).
``--scopes-only`` prints that table alone (no nodes started).
"""
from __future__ import annotations

import argparse
import datetime
import math
import os
import re
import statistics
import subprocess
import sys
import threading
import time

import numpy as np

import docs_page  # bench/ is on sys.path when run as a script

DOCS_PAGE = "docs/bench/replan_latency.md"
NETNS_ENV = "BCBS_LATENCY_NETNS"  # set in the re-executed child: the namespace it runs in


def _param_value(text):
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(text, text)


def _run_in_netns(args, argv) -> int:
    """Re-run this script inside a new namespace with a UDP loss rule; delete it after."""
    if os.geteuid() != 0:
        print("--loss needs root (ip netns, nftables)", file=sys.stderr)
        return 2
    ns = f"bcbs_lat_{os.getpid()}"

    def run(*cmd):
        subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=30)
    run("ip", "netns", "add", ns)
    try:
        run("ip", "netns", "exec", ns, "ip", "link", "set", "lo", "up")
        run("ip", "netns", "exec", ns, "nft", "add", "table", "inet", "bcbs_lat")
        run("ip", "netns", "exec", ns, "nft", "add", "chain", "inet", "bcbs_lat", "in",
            "{ type filter hook input priority 0; policy accept; }")
        run("ip", "netns", "exec", ns, "nft", "add", "rule", "inet", "bcbs_lat", "in", "meta", "l4proto", "udp",
            "numgen", "random", "mod", "100", "<", str(args.loss), "counter", "drop")
        env = dict(os.environ, **{NETNS_ENV: ns, "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4",
                                  "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
        code = subprocess.call(["ip", "netns", "exec", ns, sys.executable, os.path.abspath(__file__), *argv], env=env)
        out = subprocess.run(["ip", "netns", "exec", ns, "nft", "list", "chain", "inet", "bcbs_lat", "in"],
                             capture_output=True, text=True).stdout
        m = re.search(r"packets (\d+)", out)
        print(f"UDP datagrams dropped by the {args.loss} % rule: {m.group(1) if m else '?'}")
        return code
    finally:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def _log_stamps(path, pattern):
    """{epoch text: system time s} of the log lines of ``path`` that match ``pattern``
    (group 1: the epoch), from rcutils' ``[LEVEL] [stamp] [node]: message`` format."""
    out = {}
    try:
        text = open(path, errors="replace").read()
    except OSError:
        return out
    for line in text.splitlines():
        m = re.match(r"\[\w+\] \[(\d+\.\d+)\] \[[^\]]+\]: " + pattern, line)
        if m:
            out.setdefault(m.group(2), float(m.group(1)))
    return out


def _same_problem(problem, previous, t0_ns):
    """``problem`` with every UAV starting where ``previous`` puts it at ``t0_ns``."""
    from bcbs_ros.core.boundary import BoundaryState
    from bcbs_ros.core.problem import Problem, UavSpec
    uavs = []
    for u in problem.uavs:
        _, p, v, _ = previous.state_at(u.id, t0_ns, u.vehicle)
        uavs.append(UavSpec(id=u.id, start=BoundaryState.from_position_velocity(p, v), goal=u.goal,
                            vehicle=u.vehicle, degree=u.degree))
    return Problem(uavs=tuple(uavs), separation_m=problem.separation_m, nodes=problem.nodes)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--triggers", type=int, default=20, help="replan triggers sent, >= 1 (default 20)")
    ap.add_argument("--domain-id", type=int, default=57,
                    help="ROS_DOMAIN_ID of every node of the run (default 57; the tests use 1-101)")
    ap.add_argument("--gap", type=float, default=1.0, help="wall seconds between triggers")
    ap.add_argument("--loss", type=int, default=0, help="drop this %% of UDP datagrams (netns; root)")
    ap.add_argument("--planner-param", action="append", default=[], metavar="NAME=VALUE",
                    help="a planner parameter, e.g. degree=10 or rejoin_on_refusal=true (repeatable; VALUE "
                         "is read as an int, a float, true/false, else text)")
    ap.add_argument("--accept-timeout", type=float, default=20.0,
                    help="wall seconds to wait for every follower's acceptance of a plan")
    ap.add_argument("--solver-isolation", choices=("both", "thread", "process"), default=None,
                    help="the planner's solver_isolation; both: thread and process in turn, then a "
                         "comparison table (default: the planner's own default, or --planner-param)")
    ap.add_argument("--isolation-rounds", type=int, default=1,
                    help="with --solver-isolation both: rounds of (thread, process) (default 1)")
    ap.add_argument("--scopes", type=int, default=0, metavar="N",
                    help="also compare named and fleet replans of one UAV of an N-UAV fleet (0: off)")
    ap.add_argument("--scope-replans", type=int, default=10, help="replans of the --scopes table (default 10)")
    ap.add_argument("--scopes-only", action="store_true", help="the --scopes table alone, no nodes")
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    if args.scopes_only and args.scopes < 2:
        ap.error("--scopes-only needs --scopes N with N >= 2")
    if args.triggers < 1:
        ap.error("--triggers must be >= 1")
    if not 0 <= args.loss <= 100:
        ap.error("--loss must be in [0, 100]")
    overrides = {}
    for item in args.planner_param:
        name, sep, value = item.partition("=")
        if not sep:
            ap.error(f"--planner-param {item!r}: NAME=VALUE")
        overrides[name] = _param_value(value)
    if args.loss and not os.environ.get(NETNS_ENV):
        return _run_in_netns(args, argv)
    title = "Named against fleet replans" if args.scopes_only else "Replan latency over real DDS"
    with docs_page.record(args.docs, title, script=__file__, argv=argv,
                          extras=("rclpy",)):
        if args.scopes_only:
            rc = 0
        elif args.solver_isolation == "both":
            rc = _compare_isolations(args, overrides)
        else:
            if args.solver_isolation:
                overrides["solver_isolation"] = args.solver_isolation
            rc = run(args, overrides)
        if args.scopes >= 2:
            import scope_latency
            scope_latency.print_table(scope_latency.compare(args.scopes, args.scope_replans), args.scopes)
        return rc


def _compare_isolations(args, overrides) -> int:
    """Runs with the solve in a thread and in the solver process, in turn; the table of both."""
    got = {"thread": [], "process": []}
    rc = 0
    base = args.domain_id
    for k in range(max(1, args.isolation_rounds)):
        for j, isolation in enumerate(got):
            print(f"\n### solver_isolation {isolation}\n")
            args.domain_id = base + 2 * k + j  # fresh nodes, a fresh domain: no late announcements
            rc = max(rc, run(args, dict(overrides, solver_isolation=isolation), got[isolation]))
    print("\n### thread against process, every round's replans (median, ms)\n")
    print("| solver_isolation | replans | trigger -> every follower accepted | planner: handling minus solve | "
          "planner solve_time_ms |")
    print("|---|---|---|---|---|")
    for isolation, rows in got.items():
        cols = [np.array(c) for c in zip(*rows)] if rows else [np.array([math.nan])] * 6
        cells = [statistics.median(a[np.isfinite(a)]) if np.isfinite(a).any() else math.nan
                 for a in (cols[0], cols[4] - cols[5], cols[5])]
        print(f"| {isolation} | {len(rows)} | " + " | ".join(f"{c:.1f}" for c in cells) + " |")
    _hand_over()
    return rc


def _hand_over(pairs: int = 40):
    """Print the hand-over cost of the solver process alone, in this process: ``pairs``
    case-1 solves each way, in turn, wall time minus the solve's own ``solve_time_s``."""
    from bcbs_ros.core.scenario import load_scenario
    from bcbs_ros.core.solver import solve
    from bcbs_ros.fleet.solver_process import SolverProcess

    problem = load_scenario("case1")
    extra = {"thread": [], "process": []}
    with SolverProcess() as sp:
        sp.solve(problem)
        for _ in range(pairs):
            for name, call in (("thread", solve), ("process", sp.solve)):
                t0 = time.perf_counter()
                res = call(problem)
                extra[name].append((time.perf_counter() - t0 - res.solve_time_s) * 1e3)
    th, pr = (statistics.median(extra[k]) for k in ("thread", "process"))
    print(f"\nHand-over alone, in this process ({pairs} case-1 solves each way, in turn): wall time minus the "
          f"solve's solve_time_s, median {th:.2f} ms in this thread, {pr:.2f} ms through the solver process "
          f"(max {max(extra['process']):.1f} ms).")


def run(args, overrides, collect=None) -> int:
    """Start the nodes, send the triggers, print the table; 1 if no replan succeeded.
    ``collect``: a list that gets the per-replan rows (after the warm-up) too."""
    import pathlib
    import tempfile

    from bcbs_ros.core.scenario import load_scenario
    from bcbs_ros.core.solver import solve
    from bcbs_ros.demo import Children

    load_before = os.getloadavg()
    problem = load_scenario("case1")
    ids = [u.id for u in problem.uavs]
    logs = pathlib.Path(tempfile.mkdtemp(prefix="bcbs_latency_"))
    prefix = os.environ.get("AMENT_PREFIX_PATH", "")
    if sys.prefix not in prefix.split(os.pathsep):
        prefix = os.pathsep.join(p for p in (sys.prefix, prefix) if p)
    discovery = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST") if args.loss else "LOCALHOST"
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id), ROS_LOG_DIR=str(logs / "ros"),
               ROS_AUTOMATIC_DISCOVERY_RANGE=discovery, AMENT_PREFIX_PATH=prefix, PYTHONUNBUFFERED="1",
               OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_LOG_DIR", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                            "AMENT_PREFIX_PATH")})
    children = Children(env, logs)
    children.start("sim_clock", "sim_clock", {"speedup": 1.0, "rate_hz": 50.0})
    for u in problem.uavs:
        s = u.start
        children.start("sim_uav", f"sim_{u.id}", {
            "use_sim_time": True, "uav_id": u.id, "initial_position_m": list(s.position_m),
            "initial_speed_mps": s.speed_mps, "initial_heading_deg": math.degrees(s.heading_rad),
            "rate_hz": 20.0})
        children.start("follower", f"follower_{u.id}", {"use_sim_time": True, "uav_id": u.id, "rate_hz": 20.0})
    children.start("planner", "planner", {"use_sim_time": True, "uav_ids": ids, "start_delay_s": 2.0,
                                          # a lost odometry sample must not refuse a trigger
                                          "max_odom_age_s": 2.0 if args.loss else 0.5, **overrides})

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    from bcbs_ros.ros import codec, qos

    rclpy.init()
    node = rclpy.create_node("bcbs_latency", parameter_overrides=[Parameter("use_sim_time", value=True)])
    cond = threading.Condition()
    accepted = {}  # plan_stamp -> {uid: monotonic ns}
    answers = {}  # trigger_stamp -> (level, kv, monotonic ns)
    plans = {}  # plan stamp -> monotonic ns
    decoded = {}  # plan stamp -> FleetPlan
    fresh = [""]
    busy = [True]

    def on_diag(msg):
        t = time.monotonic_ns()
        with cond:
            for st in msg.status:
                kv = {v.key: v.value for v in st.values}
                if st.name == codec.PLANNER_STATUS_NAME:
                    if kv.get("event") == "heartbeat":
                        fresh[0] = kv.get("fresh_odometry", "")
                        busy[0] = kv.get("busy") == "true"
                    elif kv.get("trigger_stamp"):
                        answers[kv["trigger_stamp"]] = (codec.status_level(st), kv, t)
                elif st.name.startswith("bcbs_follower/") and kv.get("event") == "plan_accepted":
                    accepted.setdefault(kv["plan_stamp"], {}).setdefault(st.name.split("/", 1)[1], t)
            cond.notify_all()

    def on_plan(msg):
        t = time.monotonic_ns()
        with cond:
            plan = codec.decode_plan(msg)
            key = f"{plan.stamp_ns * 1e-9:.9f}"
            plans.setdefault(key, t)
            decoded.setdefault(key, plan)
            cond.notify_all()

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos.DIAGNOSTICS)
    node.create_subscription(MultiDOFJointTrajectory, "/fleet/plan", on_plan, qos.PLAN)
    pub = node.create_publisher(MultiDOFJointTrajectory, "/fleet/replan", qos.TRIGGER)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    threading.Thread(target=lambda: ex.spin(), daemon=True).start()

    def wait(pred, timeout, what):
        deadline = time.monotonic() + timeout
        with cond:
            while not pred():
                if time.monotonic() > deadline:
                    raise TimeoutError(what)
                cond.wait(0.1)

    goals = np.array([u.goal.position for u in problem.uavs])
    vels = np.array([u.goal.velocity for u in problem.uavs])
    sent = []  # (seq, monotonic ns, system s, kv of the answer)
    reference = []
    last_stamp = -1
    try:
        # Up: the planner has everyone's odometry and has loaded its solver (heartbeat not
        # busy), and every follower's /fleet/plan subscription is known here, so that the
        # first trigger does not measure discovery (which delays the first plan).
        wait(lambda: set(ids) <= set(fresh[0].split(",")) and not busy[0]
             and node.count_subscribers("/fleet/replan") >= 1
             and node.count_subscribers("/fleet/plan") >= len(ids) + 1, 120.0, "nodes up")
        time.sleep(1.0)
        for seq in range(1, args.triggers + 2):
            stamp = max(node.get_clock().now().nanoseconds, last_stamp + 1000)  # unique: answers match by it
            last_stamp = stamp
            tag = f"{stamp * 1e-9:.9f}"
            t_pub, t_sys = time.monotonic_ns(), time.time()
            pub.publish(codec.encode_trigger(ids, goals, vels, stamp=stamp))
            wait(lambda: tag in answers, 60.0, f"answer {seq}")
            level, kv, _ = answers[tag]
            if level != 0:
                print(f"trigger {seq}: {kv}")
                continue
            plan_stamp = kv["plan_stamp"]
            epoch = f"{float(plan_stamp):.3f}"

            def everyone_accepted():
                if len(accepted.get(plan_stamp, {})) == len(ids) and plan_stamp in plans:
                    return True
                # On a lossy link the followers' diagnostics come late themselves: their
                # log lines say it first.
                return all(epoch in _log_stamps(logs / f"follower_{u}.log", r"plan accepted: epoch ([0-9.]+) s")
                           for u in ids)
            try:
                wait(everyone_accepted, args.accept_timeout, f"followers {seq}")
            except TimeoutError:
                print(f"trigger {seq}: plan {epoch} s not accepted by every follower within "
                      f"{args.accept_timeout:g} s (lost, or refused as late: see the follower logs)")
            sent.append((seq, t_pub, t_sys, kv))
            t_next = time.monotonic() + args.gap
            previous = sent[-2][3]["plan_stamp"] if len(sent) > 1 else None
            if previous in decoded and all(f"{u} from plan" in kv.get("start_states", "") for u in ids):
                same = _same_problem(problem, decoded[previous], int(round(float(plan_stamp) * 1e9)))
                res = solve(same)
                reference.append((res.solve_time_s * 1e3, res.iterations))
            else:
                reference.append((math.nan, 0))
            time.sleep(max(0.0, t_next - time.monotonic()))
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        children.stop()
    load_after = os.getloadavg()
    # Log stamps (system clock): the planner's "plan published" and each follower's
    # "plan accepted" line, by epoch (3 decimals, distinct: epochs are >= 1 ms apart).
    published = _log_stamps(logs / "planner.log", r"trigger \d+: plan published, T = [0-9.]+ s, epoch ([0-9.]+) s")
    acc_logs = {u: _log_stamps(logs / f"follower_{u}.log", r"plan accepted: epoch ([0-9.]+) s") for u in ids}
    rows = []
    for seq, t_pub, t_sys, kv in sent:
        stamp = kv["plan_stamp"]
        epoch = f"{float(stamp):.3f}"
        log_acc = [acc_logs[u].get(epoch) for u in ids]
        log_lat = (max(log_acc) - t_sys) * 1e3 if None not in log_acc else math.nan
        delivery = (max(log_acc) - published[epoch]) * 1e3 if None not in log_acc and epoch in published else math.nan
        got = accepted.get(stamp, {})
        rows.append(((max(got.values()) - t_pub) * 1e-6 if len(got) == len(ids) else math.nan, log_lat, delivery,
                     (plans[stamp] - t_pub) * 1e-6 if stamp in plans else math.nan,
                     float(kv["handling_ms"]), float(kv["solve_time_ms"])))
    if not rows:
        print("no successful replans")
        return 1
    first, rows = rows[0], rows[1:]
    if collect is not None:
        collect.extend(rows)
    mode = f", {args.loss} % UDP loss (netns, UDPv4 only)" if args.loss else ""
    params = f", planner {overrides}" if overrides else ""
    print(f"case 1, 3 UAVs, {len(rows)} replans over real DDS (after one warm-up){mode}{params}, ms; "
          f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, load average "
          f"{load_before[0]:.2f} before, {load_after[0]:.2f} after; logs {logs}\n")
    names = ("trigger -> every follower accepted the plan",
             "  the same, from the followers' log stamps",
             "planner published -> every follower accepted (log stamps)",
             "trigger -> plan received by another node",
             "planner: trigger arrival -> plan published",
             "planner solve_time_ms (solve incl. verification)")
    print("| measure | first trigger | median | min | max |")
    print("|---|---|---|---|---|")
    cols = [np.array(c) for c in zip(*rows)] if rows else [np.array([math.nan])] * len(names)
    for name, f, a in zip(names, first, cols):
        missing = int((~np.isfinite(a)).sum())
        a = a[np.isfinite(a)]
        name += f" ({missing} of {len(rows)} never)" if missing else ""
        if a.size:
            print(f"| {name} | {f:.1f} | {statistics.median(a):.1f} | {a.min():.1f} | {a.max():.1f} |")
        else:
            print(f"| {name} | {f:.1f} | - | - | - |")
    if rows and np.isfinite(cols[0] - cols[5]).any():
        lat, solve_ms = cols[0], cols[5]
        d = (lat - solve_ms)[np.isfinite(lat - solve_ms)]
        print(f"| latency minus solve (transport, decode, executors) | {first[0] - first[5]:.1f} | "
              f"{statistics.median(d):.1f} | {d.min():.1f} | {d.max():.1f} |")
        d = (cols[4] - solve_ms)[np.isfinite(cols[4] - solve_ms)]
        print(f"| planner: handling minus solve (prediction, the solve's hand-over, publication) | "
              f"{first[4] - first[5]:.1f} | {statistics.median(d):.1f} | {d.min():.1f} | {d.max():.1f} |")
    ref = np.array([r[0] for r in reference[1:]])
    ok = np.isfinite(ref)
    if ok.any():
        mine = cols[5][ok[:len(cols[5])]]
        print(f"| the same problems solved in this process (solve_time_s), {ok.sum()} of them | - | "
              f"{statistics.median(ref[ok]):.1f} | {ref[ok].min():.1f} | {ref[ok].max():.1f} |")
        print(f"\nplanner solve / same solve here, median of the ratios: "
              f"{statistics.median(mine / ref[ok]):.2f}; SLSQP iterations here: "
              f"{[r[1] for r in reference[1:] if math.isfinite(r[0])]}")
    delivery = cols[2]
    if np.isfinite(delivery).any():
        d = np.sort(delivery[np.isfinite(delivery)])
        print(f"\ndelivery (planner published -> every follower accepted), sorted, ms: "
              f"{' '.join(f'{x:.0f}' for x in d)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
