"""Fault-mission driver: runs *inside* a network namespace, starts the nodes there, flies
case 1 (or probes the loss), and writes what it measured as JSON (issue 5, item 6).

Run it as ``ip netns exec NAME python test/faults/fault_mission.py SUBCOMMAND ...`` with
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4`` and a ROS environment; every node it starts inherits
the namespace. The test (:mod:`test_links`) and ``bench/fault_report.py`` both use it.
It is a process of its own so that the in-test probe node, too, lives in the namespace
(sockets belong to the namespace of the process that opens them).

Subcommands
-----------
``burst``       publish ``--count`` numbered best-effort samples at ``--rate-hz`` once a
                subscriber matched (the loss probe's sender).
``loss-probe``  set ``--loss`` % UDP loss, receive a ``burst`` from a child process,
                report samples received and datagrams dropped by the rule.
``mission``     the closed-loop case-1 mission (3 sim_uav, 3 followers, planner,
                sim_clock; :func:`ros_fleet.fleet`) with ``--loss`` % UDP loss, and with
                ``--cut-s`` > 0 a mid-flight reallocation (uav2 and uav3 swap goals at
                t = 60 s into the first plan) during which the planner's links are cut:
                every UDP datagram to or from the planner's sockets is dropped for
                ``--cut-s`` seconds, starting once the trigger reached it.

What a cut is: the planner is the central vehicle; its radio links carry the trigger,
every UAV's odometry and the plan. The loopback of this one-machine simulation also
carries the simulation clock and each UAV's onboard follower-to-autopilot link
(setpoints, feedforward, its own odometry), which a radio outage does not cut; dropping
those too would freeze sim time (no /clock) and test nothing. So the cut drops all UDP
to and from the planner's sockets except what the clock sends. During the cut the sim
runs at x1, so the cut lasts ``--cut-s`` of both wall and sim time.
"""
from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import pathlib
import re
import subprocess
import sys
import time
import traceback
from dataclasses import replace

HERE = pathlib.Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import numpy as np  # noqa: E402
from netns import UDP_ONLY_ENV, Firewall, udp_ports_of  # noqa: E402
from ros_harness import harness, ros_fleet  # noqa: E402

#: Sim seconds per wall second while the fleet flies (the ROS tests' value).
SPEEDUP = ros_fleet.SPEEDUP
#: Plan epoch after the first trigger, s; at x1, so a lost plan datagram has time to be
#: sent again (Fast DDS reliable writers repeat on their heartbeat) before the epoch.
FIRST_START_DELAY_S = 3.0
#: Plan epoch after the reallocation trigger, s: longer than the cut plus a solve.
REPLAN_START_DELAY_S = 20.0
#: The reallocation happens this far into the first plan, s (as in the ROS tests).
REPLAN_AT_S = 60.0
#: Wall seconds per sim second allowed beyond the nominal speed-up (a loaded 2-core CI).
SLACK = 4.0


def _wall(sim_s, speedup=SPEEDUP):
    return 60.0 + SLACK * sim_s / speedup


# ---------------------------------------------------------------------------- launch

def make_launch(env: dict, log_dir: pathlib.Path, stopped: dict):
    """A ``launch`` factory like the harness fixture's, outside pytest; exit codes of the
    stopped processes go to ``stopped`` (label -> code)."""
    counter = [0]

    @contextlib.contextmanager
    def launch(node=None, params=None, *, name=None, cmd=None, env_extra=None, label=None):
        counter[0] += 1
        label = label or name or node
        log_path = log_dir / f"{counter[0]:02d}_{label}.log"
        full = list(cmd or [sys.executable, "-m", f"bcbs_ros.ros.{node}"]) + harness.ros_args(params or {}, name)
        with open(log_path, "w") as log:
            popen = subprocess.Popen(full, env={**env, **(env_extra or {})}, stdout=log,
                                     stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        proc = harness.NodeProcess(popen, log_path, label)
        try:
            yield proc
        finally:
            stopped[label] = proc.stop()

    return launch


def _env():
    env = dict(os.environ)
    for k, v in UDP_ONLY_ENV.items():
        if env.get(k) != v:
            raise SystemExit(f"{k}={v} is required: without it Fast DDS uses shared memory, "
                             "which no packet filter sees")
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.update({"PYTHONUNBUFFERED": "1", "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
    return env


# ----------------------------------------------------------------------- loss probe

def cmd_burst(args) -> int:
    """Publish numbered samples at ``--rate-hz`` from the first subscriber match until
    SIGINT/SIGTERM (or ``--count`` samples if > 0)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from std_msgs.msg import String

    from bcbs_ros.ros import qos
    rclpy.init()
    node = rclpy.create_node("bcbs_burst")
    pub = node.create_publisher(String, args.topic, qos.COMMAND)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        deadline = time.monotonic() + args.timeout
        while pub.get_subscription_count() < 1:
            if time.monotonic() > deadline:
                print("no subscriber matched", file=sys.stderr)
                return 1
            executor.spin_once(timeout_sec=0.1)
        period = 1.0 / args.rate_hz
        start = time.monotonic()
        k = 0
        while args.count <= 0 or k < args.count:
            # Paced by the steady clock: the samples go out at rate_hz whatever spin costs.
            while time.monotonic() < start + k * period:
                executor.spin_once(timeout_sec=max(0.0, start + k * period - time.monotonic()))
            pub.publish(String(data=str(k)))
            k += 1
        return 0
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def cmd_loss_probe(args) -> dict:
    """Samples lost by a best-effort topic under ``--loss`` % UDP loss: of the ``--count``
    consecutive samples from the first one received (the sender starts when *its* writer
    matched; the reader matches a moment later and drops what came before, so the
    window starts at the reader's first sample, not at the sender's)."""
    from std_msgs.msg import String

    from bcbs_ros.ros import qos
    env = _env()
    fw = Firewall()
    fw.set_udp_loss(args.loss)
    probe = harness.Probe(use_sim_time=False)
    got = []
    try:
        probe.record(args.topic, String, qos.COMMAND, lambda m: got.append(int(m.data)))
        sender = subprocess.Popen([sys.executable, str(HERE / "fault_mission.py"), "burst", "--topic", args.topic,
                                   "--count", "0", "--rate-hz", str(args.rate_hz)],
                                  env=env, stdin=subprocess.DEVNULL)
        try:
            first = probe.wait_for(lambda: got and [got[0]], 90.0, "the first sample")[0]
            # Any sample past the window closes it (the window's last one may be lost).
            probe.wait_for(lambda: got[-1] >= first + args.count, 60.0 + 3 * args.count / args.rate_hz,
                           "a sample past the window")
        finally:
            sender.terminate()
            code = sender.wait(timeout=15.0)
        in_window = sorted({s for s in got if first <= s < first + args.count})
        return {"loss_percent": args.loss, "window": args.count, "first_received": first,
                "received": len(in_window), "lost_share": 1.0 - len(in_window) / args.count, "sender_exit": code,
                "dropped_datagrams": fw.dropped(), "rules": [r.get("expr") for r in fw.rules()]}
    finally:
        probe.close()
        fw.clear()


# -------------------------------------------------------------------------- mission

def perturbed_case1(seed: int):
    """Case 1; for seed > 0 each start moved by N(0, 100 m) horizontally and N(0, 30 m)
    up, its heading turned by N(0, 5 deg) and its speed changed by U(-2, 2) m/s
    (np.random.default_rng(seed)). Goals stay Table 1's."""
    problem = ros_fleet.case1()
    if seed == 0:
        return problem
    rng = np.random.default_rng(seed)
    uavs = []
    for u in problem.uavs:
        s = u.start
        pos = np.asarray(s.position_m) + rng.normal(0.0, [100.0, 100.0, 30.0])
        start = replace(s, position_m=tuple(float(c) for c in pos),
                        heading_rad=s.heading_rad + math.radians(rng.normal(0.0, 5.0)),
                        speed_mps=float(s.speed_mps + rng.uniform(-2.0, 2.0)))
        uavs.append(replace(u, start=start))
    return replace(problem, uavs=tuple(uavs))


def off_plan_m(setpoints, plans, uid, vehicle) -> float:
    """Largest distance of a commanded position from every verified plan that could be in
    force at its stamp (each plan's curve, and its loiter circle after T), m. Setpoints
    before the first plan's epoch (hold) are left out."""
    from bcbs_ros.ros.follower import _Active
    mine = sorted((p for p in plans if uid in p.uav_ids), key=lambda p: p.stamp_ns)
    if not mine:
        return math.nan
    actives = [(p.stamp_ns, _Active(p, uid, vehicle)) for p in mine]
    worst = 0.0
    for sp in setpoints:
        candidates = [a for stamp, a in actives if stamp <= sp.stamp_ns]
        if not candidates:
            continue
        best = min(float(np.linalg.norm(a.command(sp.stamp_ns)[1] - sp.position_m)) for a in candidates)
        worst = max(worst, best)
    return worst


def tracking_worst(rec, uid, t_from_ns, t_to_ns):
    """(largest |commanded - flown| position in m, its sim time in s) over the odometry
    in the window; the commanded position is the newest setpoint carried to the
    odometry stamp, as :meth:`ros_fleet.Recorder.tracking_error` does."""
    sps = sorted(rec.setpoints[uid], key=lambda s: s.stamp_ns)
    stamps = np.array([s.stamp_ns for s in sps], dtype=np.int64)
    worst = (0.0, math.nan)
    for o in rec.odom[uid]:
        if not t_from_ns <= o.stamp_ns <= t_to_ns:
            continue
        k = int(np.searchsorted(stamps, o.stamp_ns, side="right")) - 1
        if k < 0:
            continue
        err = float(np.linalg.norm(sps[k].extrapolate(o.stamp_ns)[0] - o.position_m))
        if err > worst[0]:
            worst = (err, o.stamp_ns * 1e-9)
    return worst


def flown_plan(follower_log: str, plans):
    """The plan a follower flies last: the newest epoch it logged as accepted."""
    epochs = [float(e) for e in re.findall(r"plan accepted: epoch ([0-9.]+) s", follower_log)]
    if not epochs or not plans:
        return None
    return min(plans, key=lambda p: abs(p.stamp_ns * 1e-9 - epochs[-1]))


def _follower_log_counts(text: str) -> dict:
    return {"accepted": text.count("plan accepted"), "refused": text.count("plan refused"),
            "late_taken_over": text.count("after its epoch; taken over")}


def cmd_mission(args) -> dict:
    from bcbs_ros.core.vehicle import Vehicle
    from bcbs_ros.ros import codec, qos
    from trajectory_msgs.msg import MultiDOFJointTrajectory

    env = _env()
    out_dir = pathlib.Path(args.log_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fw = Firewall()
    fw.set_udp_loss(args.loss)
    problem = perturbed_case1(args.seed)
    ids = [u.id for u in problem.uavs]
    result = {"scenario": "cut" if args.cut_s > 0 else "loss", "seed": args.seed, "loss_percent": args.loss,
              "cut_s": args.cut_s, "separation_m": problem.separation_m, "error": None}
    stopped = {}
    launch = make_launch(env, out_dir, stopped)
    probe = harness.Probe(use_sim_time=True)
    wall0 = time.monotonic()
    rec = ros_fleet.Recorder(probe, ids)
    received = []  # (probe ROS time ns, plan stamp ns) of every /fleet/plan sample
    probe.record("/fleet/plan", MultiDOFJointTrajectory, qos.PLAN,
                 lambda m: received.append((probe.now_ns(), codec.time_to_ns(m.header.stamp))))
    procs = {}
    plans_final = None
    try:
        with ros_fleet.fleet(launch, problem, speedup=1.0,
                             planner_params={"start_delay_s": FIRST_START_DELAY_S}) as procs:
            probe.wait_for(lambda: probe.node.count_subscribers("/fleet/replan") >= 1, 90.0, "planner up")
            rec.wait_odometry(timeout=120.0)
            positions, velocities = ros_fleet.goals_of(problem)
            rec.trigger(ids, positions, velocities)
            status = rec.wait_answer(1, timeout=120.0)
            if status[0] != 0:
                raise RuntimeError(f"first trigger not planned: {status[1]}")
            first = probe.wait_for(lambda: rec.plans, 60.0, "the first plan")[-1]

            def all_followers_saw(n):
                counts = [_follower_log_counts(procs[f"follower_{u}"].output()) for u in ids]
                return all(c["accepted"] + c["refused"] >= n for c in counts)
            probe.wait_for(lambda: all_followers_saw(1), 60.0, "every follower's answer to the first plan")
            ros_fleet.set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
            last = first
            if args.cut_s > 0:
                rec.wait_sim_time(first.stamp_ns + int(REPLAN_AT_S * 1e9), _wall(REPLAN_AT_S + 20.0))
                ros_fleet.set_parameter(probe, "sim_clock", "speedup", 1.0)
                ros_fleet.set_parameter(probe, "planner", "start_delay_s", args.replan_delay_s)
                swapped_p, swapped_v = positions.copy(), velocities.copy()
                swapped_p[[1, 2]], swapped_v[[1, 2]] = positions[[2, 1]], velocities[[2, 1]]
                # The links fail as the trigger arrives: the cut is in place before the
                # trigger is sent, and only this process (the operator, and the observer)
                # still reaches the planner, so the trigger gets through at once while
                # everything the planner sends (acknowledgements, plan, diagnostics) and
                # everything the fleet sends it (odometry) is dropped.
                planner_ports = udp_ports_of(procs["planner"].popen.pid)
                exempt = udp_ports_of(procs["clock"].popen.pid) + udp_ports_of(os.getpid())
                fw.isolate_ports(planner_ports, except_from=exempt)
                cut_from = rec.sim_time()
                rec.trigger(ids, swapped_p, swapped_v)
                probe.wait_for(lambda: "trigger 2:" in procs["planner"].output(), _wall(args.cut_s, 1.0),
                               "the planner's answer to the reallocation (in its log)")
                answered_at = rec.sim_time()
                rec.wait_sim_time(cut_from + int(args.cut_s * 1e9), _wall(args.cut_s, 1.0))
                dropped_in_cut = fw.dropped()
                plans_in_cut = len(rec.plans)
                fw.set_udp_loss(args.loss)
                cut_to = rec.sim_time()
                result.update(planner_ports=planner_ports, exempt_ports=exempt,
                              cut_sim_s=[cut_from * 1e-9, cut_to * 1e-9], answered_sim_s=answered_at * 1e-9,
                              dropped_in_cut=dropped_in_cut, plans_seen_in_cut=plans_in_cut - 1)
                # The plan must come through. The planner's diagnostic answer need not:
                # /diagnostics keeps 10 samples and the 1 Hz heartbeat can push an answer
                # published early in a 10 s cut out of the writer's history before the
                # link is back, so the answer is read from the planner's log.
                last = probe.wait_for(lambda: len(rec.plans) >= 2 and rec.plans, 90.0, "the second plan")[-1]
                answer = re.search(r"trigger 2: (.*)", procs["planner"].output())
                result["replan_answer_logged"] = answer.group(1) if answer else None
                probe.wait_for(lambda: all_followers_saw(2), 60.0, "every follower's answer to the second plan")
                arrivals = [t for t, stamp in received if stamp == last.stamp_ns]
                result["replan_received_s_after_epoch"] = (min(arrivals) - last.stamp_ns) * 1e-9 if arrivals else None
                ros_fleet.set_parameter(probe, "sim_clock", "speedup", SPEEDUP)
            end = last.stamp_ns + int((last.duration_s + 5.0) * 1e9)
            rec.wait_sim_time(end, _wall((end - rec.sim_time()) * 1e-9 + 20.0))
            result["alive"] = {name: p.alive() for name, p in procs.items()}
            plans_final = list(rec.plans)
    except Exception as exc:  # reported in the JSON: the caller decides
        result["error"] = f"{type(exc).__name__}: {exc}"
        result["traceback"] = traceback.format_exc()
    finally:
        result["dropped_datagrams"] = fw.dropped()
        fw.clear()
        result["wall_s"] = time.monotonic() - wall0
        logs = {name: p.output() for name, p in procs.items()}
        probe.close()
    result["exit_codes"] = stopped
    if args.cut_s > 0:
        result["replan_answer_on_diagnostics"] = [a[1] for a in rec.answers(2)]
    result["followers"] = {u: _follower_log_counts(logs.get(f"follower_{u}", "")) for u in ids}
    planner_log = logs.get("planner", "")
    result["planner"] = {"published": planner_log.count("plan published"),
                         "refused_or_failed": planner_log.count("refused") + planner_log.count("no certified-safe")}
    result["plans"] = [{"stamp_s": p.stamp_ns * 1e-9, "T_s": p.duration_s, "uav_ids": list(p.uav_ids)}
                       for p in rec.plans]
    if plans_final:
        first = plans_final[0]
        flown = {u: flown_plan(logs.get(f"follower_{u}", ""), plans_final) for u in ids}
        if any(p is None for p in flown.values()):
            result["error"] = result["error"] or f"a follower logged no accepted plan: {flown}"
            return result
        ends = {u: p.stamp_ns + int(p.duration_s * 1e9) for u, p in flown.items()}
        window_end = max(ends.values())
        arrivals = {u: rec.arrival(u, flown[u].control_points_of(u)[-1], flown[u].stamp_ns,
                                   ends[u] + 5_000_000_000) for u in ids}
        times = [a[0] for a in arrivals.values()]
        worst = {u: tracking_worst(rec, u, first.stamp_ns, window_end) for u in ids}
        vehicle = Vehicle()
        result.update(
            flown_plan_s={u: p.stamp_ns * 1e-9 for u, p in flown.items()},
            arrival_times_s=times, expected_arrival_s=[ends[u] * 1e-9 for u in ids],
            arrival_late_s=[arrivals[u][0] - ends[u] * 1e-9 for u in ids],
            miss_m=[arrivals[u][1] for u in ids], arrival_spread_s=max(times) - min(times),
            min_separation_m=rec.min_separation(first.stamp_ns, window_end),
            tracking_error_m=max(w[0] for w in worst.values()),
            tracking_error_at_s={u: w[1] for u, w in worst.items()},
            off_plan_m=max(off_plan_m(rec.setpoints[u], plans_final, u, vehicle) for u in ids),
            setpoints=sum(len(rec.setpoints[u]) for u in ids), odometry=sum(len(rec.odom[u]) for u in ids),
            switch_jump_m=(max(rec.switch_jump(u, flown[u].stamp_ns) for u in ids)
                           if any(p is not first for p in flown.values()) else None))
    return result


# ------------------------------------------------------------------------------ main

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("burst")
    b.add_argument("--topic", default="/bcbs_loss_probe")
    b.add_argument("--count", type=int, default=300)
    b.add_argument("--rate-hz", type=float, default=100.0)
    b.add_argument("--timeout", type=float, default=60.0)
    lp = sub.add_parser("loss-probe")
    lp.add_argument("--loss", type=int, default=30)
    lp.add_argument("--topic", default="/bcbs_loss_probe")
    lp.add_argument("--count", type=int, default=300)
    lp.add_argument("--rate-hz", type=float, default=100.0)
    lp.add_argument("--out", required=True)
    m = sub.add_parser("mission")
    m.add_argument("--loss", type=int, default=0)
    m.add_argument("--cut-s", type=float, default=0.0)
    m.add_argument("--replan-delay-s", type=float, default=REPLAN_START_DELAY_S,
                   help="start_delay_s of the reallocation (below --cut-s: its epoch passes during the cut)")
    m.add_argument("--seed", type=int, default=0)
    m.add_argument("--log-dir", required=True)
    m.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.cmd == "burst":
        return cmd_burst(args)
    result = cmd_loss_probe(args) if args.cmd == "loss-probe" else cmd_mission(args)
    pathlib.Path(args.out).write_text(json.dumps(result, indent=1, default=float))
    summary = {k: v for k, v in result.items() if k not in ("traceback", "rules")}
    print(json.dumps(summary, default=float))
    return 0 if not result.get("error") else 1


if __name__ == "__main__":
    raise SystemExit(main())
