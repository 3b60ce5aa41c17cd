"""Replan latency over real DDS: trigger -> plan accepted by every follower.

Starts sim_clock (real time), three sim_uav, three follower and the planner, each its own
process, for paper case 1. Then sends ``--triggers`` replans (the Table 1 mission points,
from wherever the UAVs are) one after another and, for each, measures on this process's
monotonic clock:

- ``latency``: trigger published -> the last of the three followers reported
  ``plan_accepted`` for the new plan on /diagnostics (so it includes one extra DDS hop
  back to this process, well under a millisecond locally),
- ``to bench``: trigger published -> the plan itself received here,
- ``handling``: the planner's ``handling_ms``, trigger arrival -> plan published,
- ``solve``: the planner's own ``solve_time_ms`` (solve and verification).

Prints medians (and min / max) after one warm-up trigger.

    python bench/bench_replan_latency.py [--triggers 20] [--domain-id 57]
"""
from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import threading
import time

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--triggers", type=int, default=20)
    ap.add_argument("--domain-id", type=int, default=57)
    ap.add_argument("--gap", type=float, default=1.0, help="wall seconds between triggers")
    args = ap.parse_args(argv)
    if args.triggers < 1:
        ap.error("--triggers must be >= 1")
    import pathlib
    import tempfile

    from bcbs_ros.core.scenario import load_scenario
    from bcbs_ros.demo import Children

    problem = load_scenario("case1")
    ids = [u.id for u in problem.uavs]
    logs = pathlib.Path(tempfile.mkdtemp(prefix="bcbs_latency_"))
    prefix = os.environ.get("AMENT_PREFIX_PATH", "")
    if sys.prefix not in prefix.split(os.pathsep):
        prefix = os.pathsep.join(p for p in (sys.prefix, prefix) if p)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id), ROS_LOG_DIR=str(logs / "ros"),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", AMENT_PREFIX_PATH=prefix, PYTHONUNBUFFERED="1",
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
    children.start("planner", "planner", {"use_sim_time": True, "uav_ids": ids, "start_delay_s": 2.0})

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
    answers = {}  # trigger seq -> (level, kv, monotonic ns)
    plans = {}  # plan stamp -> monotonic ns
    fresh = [""]

    def on_diag(msg):
        t = time.monotonic_ns()
        with cond:
            for st in msg.status:
                kv = {v.key: v.value for v in st.values}
                if st.name == codec.PLANNER_STATUS_NAME:
                    if kv.get("event") == "heartbeat":
                        fresh[0] = kv.get("fresh_odometry", "")
                    else:
                        answers[kv["trigger"]] = (codec.status_level(st), kv, t)
                elif st.name.startswith("bcbs_follower/") and kv.get("event") == "plan_accepted":
                    accepted.setdefault(kv["plan_stamp"], {})[st.name.split("/", 1)[1]] = t
            cond.notify_all()

    def on_plan(msg):
        t = time.monotonic_ns()
        with cond:
            plans[f"{codec.decode_plan(msg).stamp_ns * 1e-9:.9f}"] = t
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
    rows = []
    try:
        wait(lambda: set(ids) <= set(fresh[0].split(",")) and node.count_subscribers("/fleet/replan") >= 1,
             90.0, "nodes up")
        for seq in range(1, args.triggers + 2):
            t_pub = time.monotonic_ns()
            pub.publish(codec.encode_trigger(ids, goals, vels, stamp=node.get_clock().now()))
            wait(lambda: str(seq) in answers, 60.0, f"answer {seq}")
            level, kv, _ = answers[str(seq)]
            if level != 0:
                print(f"trigger {seq}: {kv}")
                continue
            stamp = kv["plan_stamp"]
            wait(lambda: len(accepted.get(stamp, {})) == len(ids) and stamp in plans, 30.0, f"followers {seq}")
            if seq > 1:  # the first is a warm-up
                rows.append(((max(accepted[stamp].values()) - t_pub) * 1e-6, (plans[stamp] - t_pub) * 1e-6,
                             float(kv["handling_ms"]), float(kv["solve_time_ms"])))
            time.sleep(args.gap)
    finally:
        ex.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
        children.stop()
    if not rows:
        print("no successful replans")
        return 1
    lat, bench, handling, solve = (np.array(c) for c in zip(*rows))
    print(f"case 1, 3 UAVs, {len(rows)} replans over real DDS (after one warm-up), ms:")
    print("| measure | median | min | max |")
    print("|---|---|---|---|")
    for name, a in (("trigger -> every follower accepted the plan", lat),
                    ("trigger -> plan received by another node", bench),
                    ("planner: trigger arrival -> plan published", handling),
                    ("planner solve_time_ms (solve incl. verification)", solve),
                    ("latency minus solve (transport, decode, executors)", lat - solve)):
        print(f"| {name} | {statistics.median(a):.1f} | {a.min():.1f} | {a.max():.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
