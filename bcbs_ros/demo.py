"""``python -m bcbs_ros.demo`` (``bcbs-demo``): fly paper case 1 with a mid-flight reallocation.

Every node runs in its own process over real DDS: ``sim_clock``, three ``sim_uav``, three
``follower`` and the ``planner``. The demo itself is one more ROS node that sends the
triggers and watches:

1. the UAVs start from the Table 1 states; the demo sends the Table 1 mission points,
2. at ``--swap-at`` seconds into that plan it swaps the goals of uav2 and uav3,
3. a live line shows sim time, each UAV's distance to go and the smallest separation
   measured from odometry so far,
4. at the end: solve times, arrival spread, minimum separation, worst tracking error; a
   plot of the flown trajectories against the plans (``OUT/demo_case1.png``), a summary
   (``OUT/demo_summary.json``) and every node's log (``OUT/logs/``).

Sim time runs at real speed while the first plan is solved and at x0.05 during the
reallocation's solve (so a slow solve on a loaded machine costs little sim time and the
1 s start delay holds), and at ``--speedup`` otherwise.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np

from . import flight_metrics

SLOW = 0.05  # sim speed while a replan is being solved: 1 s start delay = 20 wall seconds


def _ros_args(params: dict) -> list:
    def fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(fmt(x) for x in v) + "]"
        return repr(v) if isinstance(v, float) else str(v)
    out = ["--ros-args"]
    for k, v in params.items():
        out += ["-p", f"{k}:={fmt(v)}"]
    return out


class Children:
    """Node processes; stopped with SIGINT, then SIGTERM, each waited for."""

    def __init__(self, env, log_dir: pathlib.Path):
        self.env, self.log_dir, self.procs = env, log_dir, []

    def start(self, module, name, params):
        log = open(self.log_dir / f"{name}.log", "w")
        cmd = [sys.executable, "-m", f"bcbs_ros.ros.{module}"] + _ros_args(params) + ["-r", f"__node:={name}"]
        self.procs.append((name, subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                                  stdin=subprocess.DEVNULL), log))

    def dead(self):
        return [n for n, p, _ in self.procs if p.poll() is not None]

    def stop(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            for _, p, _ in self.procs:
                if p.poll() is None:
                    p.send_signal(sig)
            deadline = time.monotonic() + 10.0
            for _, p, _ in self.procs:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for _, _, log in self.procs:
            log.close()
        return [n for n, p, _ in self.procs if p.poll() is None]


class Monitor:
    """The demo's ROS node: records odometry, setpoints, plans and planner answers."""

    def __init__(self, ids):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter
        from trajectory_msgs.msg import MultiDOFJointTrajectory

        from .ros import codec, qos
        self.codec = codec
        rclpy.init()
        self.node = rclpy.create_node("bcbs_demo", parameter_overrides=[Parameter("use_sim_time", value=True)])
        self.ids = ids
        self.lock = threading.Condition()
        self.odom = {u: [] for u in ids}
        self.setpoints = {u: [] for u in ids}
        self.plans, self.answers, self.heartbeat = [], {}, {}
        for u in ids:
            self.node.create_subscription(Odometry, f"/{u}/odom", lambda m, u=u: self._add(self.odom[u],
                                          codec.decode_odometry(m)), qos.ODOMETRY)
            self.node.create_subscription(MultiDOFJointTrajectory, f"/{u}/command/trajectory",
                                          lambda m, u=u: self._add(self.setpoints[u], codec.decode_setpoint(m)),
                                          qos.COMMAND)
        self.node.create_subscription(MultiDOFJointTrajectory, "/fleet/plan",
                                      lambda m: self._add_plan(codec.decode_plan(m)), qos.PLAN)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, qos.DIAGNOSTICS)
        self.trigger_pub = self.node.create_publisher(MultiDOFJointTrajectory, "/fleet/replan", qos.TRIGGER)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self):
        import rclpy
        while rclpy.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if not rclpy.ok():
                    return
                raise

    def _add(self, store, item):
        with self.lock:
            store.append(item)
            self.lock.notify_all()

    def _add_plan(self, plan):
        # The planner may send the newest plan again until every reader acknowledged it:
        # a copy is not a new plan.
        with self.lock:
            if not (self.plans and self.plans[-1].same_as(plan)):
                self.plans.append(plan)
                self.lock.notify_all()

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name != self.codec.PLANNER_STATUS_NAME:
                continue
            kv = {v.key: v.value for v in st.values}
            with self.lock:
                if kv.get("event") == "heartbeat":
                    self.heartbeat = kv
                else:
                    self.answers.setdefault(kv.get("trigger"), []).append(
                        (self.codec.status_level(st), st.message, kv))
                self.lock.notify_all()

    def wait(self, predicate, timeout, what):
        deadline = time.monotonic() + timeout
        with self.lock:
            while not predicate():
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"timed out after {timeout:g} s waiting for {what}")
                self.lock.wait(min(left, 0.2))

    def sim_now(self):
        return min((o[-1].stamp_ns for o in self.odom.values() if o), default=0)

    def set_speedup(self, value):
        from rcl_interfaces.msg import Parameter as P
        from rcl_interfaces.msg import ParameterType, ParameterValue
        from rcl_interfaces.srv import SetParameters
        client = self.node.create_client(SetParameters, "/sim_clock/set_parameters")
        if not client.wait_for_service(timeout_sec=20.0):
            raise TimeoutError("sim_clock parameter service")
        req = SetParameters.Request(parameters=[P(name="speedup", value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))])
        future = client.call_async(req)
        deadline = time.monotonic() + 20.0
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.01)
        self.node.destroy_client(client)
        # A mission flown at the wrong speed-up would still "succeed": say so instead.
        if not future.done():
            raise TimeoutError(f"sim_clock did not answer setting speedup = {value:g} within 20 s")
        result = future.result().results[0]
        if not result.successful:
            raise RuntimeError(f"sim_clock refused speedup = {value:g}: {result.reason}")

    def trigger(self, seq, ids, goals, velocities, timeout=120.0):
        self.trigger_pub.publish(self.codec.encode_trigger(ids, goals, velocities,
                                                           stamp=self.node.get_clock().now()))
        self.wait(lambda: str(seq) in self.answers, timeout, f"the planner's answer to trigger {seq}")
        return self.answers[str(seq)][-1]

    def close(self):
        import rclpy
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.try_shutdown()


def _plot(mon, plans_flown, path):
    """3D view and top view: odometry (solid) against each plan over its whole T (plan 1
    dashed, so the part abandoned at the reallocation shows; plan 2 dotted)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .core.trajectory import BezierTrajectory
    fig = plt.figure(figsize=(14, 6.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax2 = fig.add_subplot(1, 2, 2)
    colours = ("tab:red", "tab:blue", "tab:green", "tab:purple", "tab:orange")
    for k, uid in enumerate(mon.ids):
        c = colours[k % len(colours)]
        _, p = flight_metrics.track(mon.odom[uid])
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], color=c, lw=2.5, alpha=0.45, label=f"{uid} flown (odometry)")
        ax2.plot(p[:, 0], p[:, 1], color=c, lw=2.5, alpha=0.45)
        ax2.plot(*p[0, :2], "o", color=c)
        for j, (plan, _, _) in enumerate(plans_flown):
            if uid not in plan.uav_ids:
                continue
            q, _, _ = BezierTrajectory(plan.control_points_of(uid), plan.duration_s).sample(
                np.linspace(0.0, plan.duration_s, 300))
            style = dict(color=c, lw=1.2, ls="--" if j == 0 else ":")
            ax3.plot(q[:, 0], q[:, 1], q[:, 2], label=f"{uid} plan {j + 1}", **style)
            ax2.plot(q[:, 0], q[:, 1], **style)
    ax3.set_xlabel("x east (m)")
    ax3.set_ylabel("y north (m)")
    ax3.set_zlabel("z up (m)")
    ax3.legend(fontsize=7, loc="upper left")
    ax2.set_xlabel("x east (m)")
    ax2.set_ylabel("y north (m)")
    ax2.set_aspect("equal")
    ax2.grid(True, alpha=0.3)
    ax2.set_title("top view (o: start)")
    fig.suptitle("bcbs_ros demo: case 1, flown (solid) against plans 1 (dashed) and 2 (dotted)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="bcbs-demo", description=(
        "Fly paper case 1 with a mid-flight reallocation: sim_clock, three sim_uav, three follower "
        "and the planner, each its own process over DDS; writes a summary, logs and a plot to --out."))
    parser.add_argument("--out", default="out", help="output directory (default: out/)")
    parser.add_argument("--speedup", type=float, default=5.0, help="sim seconds per wall second, in (0, 50] (default 5)")
    parser.add_argument("--swap-at", type=float, default=60.0,
                        help="sim seconds into the first plan at which uav2 and uav3 swap goals, > 0 (default 60)")
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "42")),
                        help="ROS_DOMAIN_ID for every node (default: $ROS_DOMAIN_ID or 42)")
    args = parser.parse_args(argv)
    if not 0 < args.speedup <= 50 or not 0 < args.swap_at:
        parser.error("--speedup must be in (0, 50] and --swap-at > 0")

    from .core.scenario import load_scenario
    problem = load_scenario("case1")
    ids = [u.id for u in problem.uavs]
    out = pathlib.Path(args.out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(args.domain_id), ROS_LOG_DIR=str((out / "logs" / "ros").resolve()),
               ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
               PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    prefix = os.environ.get("AMENT_PREFIX_PATH", "")
    if sys.prefix not in prefix.split(os.pathsep):  # rclpy's message packages live in the venv
        prefix = os.pathsep.join(p for p in (sys.prefix, prefix) if p)
    env["AMENT_PREFIX_PATH"] = prefix
    for key in ("ROS_DOMAIN_ID", "ROS_LOG_DIR", "ROS_AUTOMATIC_DISCOVERY_RANGE", "AMENT_PREFIX_PATH"):
        os.environ[key] = env[key]

    children = Children(env, out / "logs")
    n_subscribers = 2 * len(ids) + 2
    children.start("sim_clock", "sim_clock", {"speedup": 1.0, "rate_hz": 50.0,
                                              "wait_for_subscribers": n_subscribers})
    for u in problem.uavs:
        s = u.start
        children.start("sim_uav", f"sim_{u.id}", {
            "use_sim_time": True, "uav_id": u.id, "initial_position_m": list(s.position_m),
            "initial_speed_mps": s.speed_mps, "initial_flight_path_angle_deg": math.degrees(s.flight_path_angle_rad),
            "initial_heading_deg": math.degrees(s.heading_rad), "rate_hz": 10.0, "command_timeout_s": 3.0})
        children.start("follower", f"follower_{u.id}", {"use_sim_time": True, "uav_id": u.id, "rate_hz": 5.0})
    children.start("planner", "planner", {"use_sim_time": True, "uav_ids": ids,
                                          "separation_m": problem.separation_m, "start_delay_s": 1.0})
    mon = Monitor(ids)
    code = 1
    try:
        print(f"bcbs_ros demo: {len(children.procs)} node processes, ROS_DOMAIN_ID {args.domain_id}, logs in "
              f"{out / 'logs'}")
        mon.wait(lambda: all(mon.odom.values()) and set(ids) <= set(
            mon.heartbeat.get("fresh_odometry", "").split(",")), 90.0, "every node up")
        goals = np.array([u.goal.position for u in problem.uavs])
        vels = np.array([u.goal.velocity for u in problem.uavs])
        answer = mon.trigger(1, ids, goals, vels)
        print(f"trigger 1 (Table 1 mission points): {answer[1]}")
        if answer[0] != 0:
            return 1
        mon.wait(lambda: mon.plans, 30.0, "plan 1")
        plan1 = mon.plans[-1]
        mon.set_speedup(args.speedup)

        t_swap = plan1.stamp_ns + int(args.swap_at * 1e9)
        swapped_g, swapped_v = goals.copy(), vels.copy()
        swapped_g[[1, 2]], swapped_v[[1, 2]] = goals[[2, 1]], vels[[2, 1]]
        state = {"plan2": None, "end": plan1.end_ns + 5_000_000_000}
        solve_ms = [float(answer[2]["solve_time_ms"])]
        last_print = 0.0
        while True:
            now = mon.sim_now()
            if state["plan2"] is None and now >= t_swap:
                print()
                mon.set_speedup(SLOW)
                answer = mon.trigger(2, ids, swapped_g, swapped_v)
                print(f"trigger 2 (uav2 and uav3 swap goals at t = {args.swap_at:g} s): {answer[1]}")
                if answer[0] == 0:
                    mon.wait(lambda: len(mon.plans) >= 2, 30.0, "plan 2")
                    state["plan2"] = mon.plans[-1]
                    state["end"] = state["plan2"].end_ns + 5_000_000_000
                    solve_ms.append(float(answer[2]["solve_time_ms"]))
                else:
                    state["plan2"] = False  # refused: the first plan stays in force
                mon.set_speedup(args.speedup)
            if now >= state["end"]:
                break
            if children.dead():
                print(f"\nnode(s) died: {children.dead()}; see {out / 'logs'}")
                return 1
            if time.monotonic() - last_print > 0.5:
                last_print = time.monotonic()
                active = state["plan2"] or plan1
                with mon.lock:
                    togo = []
                    for k, uid in enumerate(ids):
                        g = (swapped_g if state["plan2"] else goals)[k]
                        togo.append(f"{uid} {np.linalg.norm(mon.odom[uid][-1].position_m - g) / 1000:5.2f} km")
                    sep = flight_metrics.min_separation(mon.odom, plan1.stamp_ns, now)
                print(f"\rt = {now * 1e-9:6.1f} s (plan {'2' if active is not plan1 else '1'})  to go: "
                      f"{', '.join(togo)}  min separation so far {sep:6.1f} m", end="", flush=True)
            time.sleep(0.1)
        print()
        with mon.lock:
            plan2 = state["plan2"] or None
            final = plan2 or plan1
            final_goals = swapped_g if plan2 else goals
            arrivals = [flight_metrics.closest_approach(mon.odom[u], final_goals[k], final.stamp_ns,
                                                        final.end_ns + 5_000_000_000)
                        for k, u in enumerate(ids)]
            sep = flight_metrics.min_separation(mon.odom, plan1.stamp_ns, final.end_ns)
            errors = {u: flight_metrics.tracking_error(mon.setpoints[u], mon.odom[u], plan1.stamp_ns, final.end_ns)
                      for u in ids}
            flown = [(plan1, plan1.stamp_ns, plan2.stamp_ns if plan2 else plan1.end_ns)]
            if plan2:
                flown.append((plan2, plan2.stamp_ns, plan2.end_ns))
        times = [a[0] for a in arrivals]
        summary = {
            "solve_time_ms": solve_ms,
            "T_s": [p.duration_s for p, _, _ in flown],
            "arrival_time_s": dict(zip(ids, times)),
            "arrival_spread_s": max(times) - min(times),
            "arrival_miss_m": dict(zip(ids, [a[1] for a in arrivals])),
            "min_separation_m": sep,
            "separation_required_m": problem.separation_m,
            "worst_tracking_error_m": max(errors.values()),
            "tracking_error_m": errors,
        }
        print("summary:")
        print(f"  solve times: {', '.join(f'{t:.1f} ms' for t in solve_ms)}; flight times T: "
              f"{', '.join(f'{t:.1f} s' for t in summary['T_s'])}")
        print(f"  arrival spread {summary['arrival_spread_s']:.3f} s, largest miss "
              f"{max(summary['arrival_miss_m'].values()):.2f} m")
        print(f"  minimum separation (odometry) {sep:.1f} m (E_d = {problem.separation_m:g} m)")
        print(f"  worst tracking error {summary['worst_tracking_error_m']:.3f} m")
        (out / "demo_summary.json").write_text(json.dumps(summary, indent=2))
        try:
            _plot(mon, flown, out / "demo_case1.png")
            print(f"  plot: {out / 'demo_case1.png'}; summary: {out / 'demo_summary.json'}")
        except ImportError:
            print("  (matplotlib not installed: no plot; pip install 'bcbs_ros[plot]')")
        code = 0
    except (TimeoutError, KeyboardInterrupt) as exc:
        print(f"\ndemo stopped: {exc!r}; node logs in {out / 'logs'}")
    finally:
        mon.close()
        left = children.stop()
        if left:
            print(f"could not stop: {left}")
    return code


if __name__ == "__main__":
    raise SystemExit(main())
