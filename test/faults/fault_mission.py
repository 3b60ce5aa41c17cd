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

def make_launch(env: dict, log_dir: pathlib.Path, stopped: dict, unclean: dict):
    """A ``launch`` factory like the harness fixture's, outside pytest; exit codes of the
    stopped processes go to ``stopped`` (label -> code), and every exit that is not the
    clean one at SIGINT (:meth:`NodeProcess.exit_problem`) to ``unclean`` (label -> why)."""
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
            problem = proc.exit_problem()
            if problem:
                unclean[label] = problem

    return launch


def _close_probe(probe, result: dict) -> None:
    """Close the driver's probe; an error it kept (a callback's, the spin thread's) is
    the run's error unless an earlier one is."""
    try:
        probe.close()
    except RuntimeError as exc:
        if result["error"] is None:
            result["error"] = f"probe: {exc}"
            result["traceback"] = traceback.format_exc()


def _env(require_udp: bool = True):
    env = dict(os.environ)
    for k, v in UDP_ONLY_ENV.items():
        if require_udp and env.get(k) != v:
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


#: A commanded position this close to a plan's curve (or loiter) is on it, m.
ON_PLAN_M = 1e-6


def off_plan(setpoints, plans, uid, vehicle):
    """(largest distance of a commanded position from every verified plan that could be
    in force at its stamp - each plan's curve, and its loiter circle after T - in m;
    seconds from the first plan's epoch to the first setpoint on a plan).

    Setpoints before that first on-plan setpoint are the hold before any plan, left out
    of the distance: a follower that receives its first plan late (lossy link) holds
    straight flight past the epoch, then takes the plan over at once, as it is designed
    to; how late that was is the second value."""
    from bcbs_ros.ros.follower import _Active
    mine = sorted((p for p in plans if uid in p.uav_ids), key=lambda p: p.stamp_ns)
    sps = sorted(setpoints, key=lambda s: s.stamp_ns)
    if not mine or not sps:
        return math.nan, math.nan
    actives = [(p.stamp_ns, _Active(p, uid, vehicle)) for p in mine]

    def distance(sp):
        candidates = [a for stamp, a in actives if stamp <= sp.stamp_ns]
        if not candidates:
            return None
        return min(float(np.linalg.norm(a.command(sp.stamp_ns)[1] - sp.position_m)) for a in candidates)

    worst, taken_over_ns = 0.0, None
    for sp in sps:
        d = distance(sp)
        if d is None:
            continue
        if taken_over_ns is None:
            if d > ON_PLAN_M:
                continue
            taken_over_ns = sp.stamp_ns
        worst = max(worst, d)
    if taken_over_ns is None:
        return math.inf, math.inf
    return worst, (taken_over_ns - mine[0].stamp_ns) * 1e-9


#: Attempts at a parameter service call over a lossy link (see :func:`set_parameter`).
PARAMETER_ATTEMPTS = 3


def set_parameter(probe, node_name, name, value, result):
    """:func:`ros_fleet.set_parameter`, tried up to PARAMETER_ATTEMPTS times (each with a
    new client). Setting a parameter is idempotent, and over a lossy link a call got no
    response in 30 s although the service was ready (once in 20 missions at 20 % loss;
    likely cause: the response writer had not matched the client's new reader when the
    request came, a known race of ROS 2 services, which discovery under loss widens).
    Retries are counted in ``result["parameter_retries"]``."""
    for attempt in range(PARAMETER_ATTEMPTS):
        try:
            return ros_fleet.set_parameter(probe, node_name, name, value, timeout=15.0)
        except TimeoutError:
            result["parameter_retries"] = result.get("parameter_retries", 0) + 1
            if attempt == PARAMETER_ATTEMPTS - 1:
                raise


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


def _off_plan_results(rec, plans, ids, vehicle) -> dict:
    per = {u: off_plan(rec.setpoints[u], plans, u, vehicle) for u in ids}
    return {"off_plan_m": max(v[0] for v in per.values()),
            "first_plan_taken_over_s_after_epoch": {u: v[1] for u, v in per.items()}}


def flown_plan(follower_log: str, plans):
    """The plan a follower flies last: the newest epoch it logged as accepted."""
    epochs = [float(e) for e in re.findall(r"plan accepted: epoch ([0-9.]+) s", follower_log)]
    if not epochs or not plans:
        return None
    return min(plans, key=lambda p: abs(p.stamp_ns * 1e-9 - epochs[-1]))


_LOG_TIME = r"^\[\w+\] \[(\d+\.\d+)\] "


def plan_delivery_s(planner_log: str, follower_log: str) -> list:
    """Wall seconds from each plan's publication (planner log) to the follower's answer
    to it (accepted or refused, its log); both logs carry the same machine's wall clock.
    Answers are matched to plans in order."""
    published = [float(t) for t in re.findall(_LOG_TIME + r".*trigger \d+: plan published", planner_log, re.M)]
    answered = [float(t) for t in re.findall(_LOG_TIME + r".*plan (?:accepted|refused)", follower_log, re.M)]
    return [a - p for p, a in zip(published, answered)]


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
    planner_params = dict(args.planner_param)  # --planner-param NAME=JSON, over the mission's own
    ids = [u.id for u in problem.uavs]
    result = {"scenario": "cut" if args.cut_s > 0 else "loss", "seed": args.seed, "loss_percent": args.loss,
              "cut_s": args.cut_s, "separation_m": problem.separation_m, "error": None}
    stopped, unclean = {}, {}
    launch = make_launch(env, out_dir, stopped, unclean)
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
                             planner_params={"start_delay_s": FIRST_START_DELAY_S, **planner_params}) as procs:
            probe.wait_for(lambda: probe.node.count_subscribers("/fleet/replan") >= 1, 90.0, "planner up")
            rec.wait_odometry(timeout=120.0)
            # Every follower on sim time before the mission starts: under 20 % loss a
            # follower's /clock reader once matched seconds after its other readers, so it
            # had no ROS time, published nothing, and took its plan over 11.8 s after the
            # epoch (loss20 seed 9, 2026-12-15 21:00: a 64.7 m takeover). A follower
            # publishes a setpoint only when its clock runs and it has odometry; real
            # flight has no /clock, so this is the simulation's readiness, not a fault.
            probe.wait_for(lambda: all(rec.setpoints[u] for u in ids), 120.0,
                           "a setpoint from every follower (its sim time runs)")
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
            set_parameter(probe, "sim_clock", "speedup", SPEEDUP, result)
            last = first
            if args.cut_s > 0:
                rec.wait_sim_time(first.stamp_ns + int(REPLAN_AT_S * 1e9), _wall(REPLAN_AT_S + 20.0))
                set_parameter(probe, "sim_clock", "speedup", 1.0, result)
                set_parameter(probe, "planner", "start_delay_s", args.replan_delay_s, result)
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
                answer = re.search(r"trigger 2: (.*)", procs["planner"].output()).group(1)
                result["replan_answer_logged"] = answer
                if answer.startswith("plan published"):
                    last = probe.wait_for(lambda: len(rec.plans) >= 2 and rec.plans, 90.0, "the second plan")[-1]
                    probe.wait_for(lambda: all_followers_saw(2), 60.0, "every follower's answer to the second plan")
                    # ``received`` is filled by a second subscription of the probe, which
                    # the executor may serve after the recorder's: wait for it too.
                    arrivals = probe.wait_for(lambda: [t for t, stamp in received if stamp == last.stamp_ns],
                                              30.0, "the second plan's arrival time")
                    result["replan_received_s_after_epoch"] = (min(arrivals) - last.stamp_ns) * 1e-9
                    # A follower that refused the late plan makes the planner rejoin the
                    # fleet (rejoin_on_refusal, on by default): it waits for every answer,
                    # solves, and sets the epoch start_delay_s ahead. Real flight is x1;
                    # at x5 that epoch is 1.6 s of wall time, which a loaded machine's
                    # solve can miss. So the clock stays at x1 until the rejoin plan is out.
                    refused = any(_follower_log_counts(procs[f"follower_{u}"].output())["refused"] for u in ids)
                    if refused and planner_params.get("rejoin_on_refusal", True):
                        try:
                            probe.wait_for(lambda: len(rec.plans) >= 3, 30.0, "the planner's rejoin plan")
                            result["rejoin_plan_seen"] = True
                        except TimeoutError:
                            result["rejoin_plan_seen"] = False
                # else the planner refused (e.g. a solve that ended after its epoch): the
                # fleet flies the first plan on, which is what is then measured.
                set_parameter(probe, "sim_clock", "speedup", SPEEDUP, result)
            # Until 5 s after the end of the plan that ends last: the newest one, or an
            # older one that followers kept when they refused the newest (cut12_late seed 3
            # of 2026-12-15 ended the recording 5.5 s before the end of the plan flown).
            # A newer plan may come meanwhile (the planner's rejoin), so look again.
            end = 0
            while True:
                new_end = max(p.stamp_ns + int((p.duration_s + 5.0) * 1e9) for p in rec.plans)
                if new_end <= end:
                    break
                end = new_end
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
        _close_probe(probe, result)
    result["exit_codes"], result["unclean_exits"] = stopped, unclean
    if args.cut_s > 0:
        result["replan_answer_on_diagnostics"] = [a[1] for a in rec.answers(2)]
    result["followers"] = {u: _follower_log_counts(logs.get(f"follower_{u}", "")) for u in ids}
    planner_log = logs.get("planner", "")
    result["plan_delivery_s"] = {u: plan_delivery_s(planner_log, logs.get(f"follower_{u}", "")) for u in ids}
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
            **_off_plan_results(rec, plans_final, ids, vehicle),
            setpoints=sum(len(rec.setpoints[u]) for u in ids), odometry=sum(len(rec.odom[u]) for u in ids),
            switch_jump_m=(max(rec.switch_jump(u, flown[u].stamp_ns) for u in ids)
                           if any(p is not first for p in flown.values()) else None))
    return result


def _key_value(text: str):
    """``NAME=JSON`` -> (name, value), for ``--planner-param``."""
    name, sep, value = text.partition("=")
    if not sep or not name:
        raise argparse.ArgumentTypeError(f"--planner-param {text!r}: need NAME=JSON_VALUE")
    try:
        return name, json.loads(value)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"--planner-param {text!r}: value is not JSON ({exc})") from None


# ---------------------------------------------------------------------------- storm

def _rss_mb(pid: int) -> float:
    for line in pathlib.Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return math.nan


def cmd_storm(args) -> dict:
    """Issue 5 item 3 measured on the current planner: ``--valid`` valid triggers
    interleaved with as many malformed ones at ``--rate-hz``, then ``--rss-triggers``
    more for the memory growth. Needs no namespace (shared memory allowed)."""
    from diagnostic_msgs.msg import DiagnosticArray

    from bcbs_ros.ros import codec, qos
    env = _env(require_udp=False)
    out_dir = pathlib.Path(args.log_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    problem = ros_fleet.case1()
    ids = [u.id for u in problem.uavs]
    probe = harness.Probe(use_sim_time=False)
    rec = ros_fleet.Recorder(probe, ids, commands=False)
    beats = []  # wall receipt times of planner heartbeats
    first_answer = {}  # trigger seq -> wall receipt time of its first answer

    def on_diag(msg):
        now = time.monotonic()
        for st in msg.status:
            if st.name != codec.PLANNER_STATUS_NAME:
                continue
            kv = {v.key: v.value for v in st.values}
            if kv.get("event") == "heartbeat":
                beats.append(now)
            elif kv.get("trigger", "").isdigit():
                first_answer.setdefault(int(kv["trigger"]), now)
    probe.record("/diagnostics", DiagnosticArray, qos.DIAGNOSTICS, on_diag)
    ros_fleet.StraightOdometry(probe, problem.uavs)  # the planner's odometry stays fresh
    positions, velocities = ros_fleet.goals_of(problem)

    def valid(k):
        return codec.encode_trigger(ids, positions + [[float(k), 0.0, 0.0]] * len(ids), velocities)

    def malformed(k):
        msg = valid(k)
        kind = k % 4
        if kind == 0:
            msg.points[0].transforms[0].translation.x = math.nan
        elif kind == 1:
            msg.header.frame_id = "odom"
        elif kind == 2:
            msg.joint_names[1] = "uav9"
        else:
            msg.points[0].velocities.pop()
        return msg

    def burst(n_valid, start_seq):
        """Send valid/malformed alternately; returns {seq: (kind, k, wall time sent)}."""
        sent = {}
        period = 1.0 / args.rate_hz
        t0 = time.monotonic()
        for i in range(2 * n_valid):
            # Pacing a load generator, not synchronising: the storm's rate is the point.
            delay = t0 + i * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            kind = "valid" if i % 2 == 0 else "malformed"
            k = start_seq + i
            rec.trigger_pub.publish(valid(k) if kind == "valid" else malformed(k))
            sent[start_seq + i + 1] = (kind, k, time.monotonic())
        return sent, time.monotonic() - t0

    stopped, unclean = {}, {}
    launch = make_launch(env, out_dir, stopped, unclean)
    result = {"scenario": "storm", "error": None}
    params = {"uav_ids": ids, "separation_m": problem.separation_m, "start_delay_s": 5.0}
    try:
        with launch("planner", params) as planner:
            rec.wait_odometry()
            rec.wait_planner_listening()
            beats_before = len(beats)
            storm_t0 = time.monotonic()
            sent, duration = burst(args.valid, 0)
            last_seq = max(sent)

            def answered():
                return {int(d[2]["trigger"]) for d in rec.diags if d[2].get("trigger", "").isdigit()}
            with contextlib.suppress(TimeoutError):
                probe.wait_for(lambda: set(sent) <= answered() and not _busy(rec), 180.0, "answers to the storm")
            storm_t1 = time.monotonic()
            events = {}
            for d in rec.diags:
                events.setdefault(int(d[2]["trigger"]) if d[2].get("trigger", "").isdigit() else -1, []).append(
                    d[2]["event"])
            published = [d for d in rec.diags if d[2]["event"] == "plan_published"]
            last_valid = max(q for q, v in sent.items() if v[0] == "valid")
            gaps = np.diff([storm_t0] + [b for b in beats[beats_before:] if b <= storm_t1] + [storm_t1])
            latencies = []
            for q, (kind, _, t_sent) in sent.items():
                if kind == "malformed" and q in first_answer:
                    latencies.append(first_answer[q] - t_sent)
            final = rec.plans[-1] if rec.plans else None
            result.update(
                valid_sent=args.valid, malformed_sent=args.valid, storm_s=duration,
                answered=len(set(sent) & answered()), unanswered=sorted(set(sent) - answered())[:20],
                events={e: sum(1 for v in events.values() for x in v if x == e)
                        for e in {x for v in events.values() for x in v}},
                plans_published=len(published), published_for=[int(d[2]["trigger"]) for d in published],
                last_valid_trigger=last_valid, heartbeat_max_gap_s=float(gaps.max()),
                heartbeats_during=int(len([b for b in beats[beats_before:] if b <= storm_t1])),
                storm_to_quiet_s=storm_t1 - storm_t0,
                refusal_latency_s=(dict(median=float(np.median(latencies)), max=float(np.max(latencies)))
                                   if latencies else None),
                final_plan_goal_uav1_x=(float(final.control_points_of("uav1")[-1][0]) if final else None),
                last_valid_goal_uav1_x=float(positions[0][0] + sent[last_valid][1]))
            # Memory: RSS before and after --rss-triggers more (half valid).
            rss0 = _rss_mb(planner.popen.pid)
            sent2, _ = burst(args.rss_triggers // 2, last_seq)
            with contextlib.suppress(TimeoutError):
                probe.wait_for(lambda: set(sent2) <= answered() and not _busy(rec), 300.0, "answers (memory run)")
            # The planner numbers every trigger it receives; its heartbeat says how many.
            probe.wait_for(lambda: rec.heartbeats and beats and beats[-1] > time.monotonic() - 1.5, 10.0,
                           "a fresh heartbeat")
            result.update(rss_before_mb=rss0, rss_after_mb=_rss_mb(planner.popen.pid),
                          rss_triggers=len(sent2), rss_answered=len(set(sent2) & answered()),
                          triggers_sent_total=len(sent) + len(sent2),
                          triggers_received_by_planner=int(rec.heartbeats[-1][2]["trigger"]))
            result["alive"] = planner.alive()
    except Exception as exc:
        result["error"] = f"{type(exc).__name__}: {exc}"
        result["traceback"] = traceback.format_exc()
    finally:
        _close_probe(probe, result)
    result["exit_codes"], result["unclean_exits"] = stopped, unclean
    return result


def _busy(rec) -> bool:
    return bool(rec.heartbeats) and rec.heartbeats[-1][2].get("busy") == "true"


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
    m.add_argument("--planner-param", type=_key_value, action="append", default=[], metavar="NAME=JSON",
                   help="a planner parameter for the mission, e.g. rejoin_on_refusal=true (repeatable)")
    m.add_argument("--log-dir", required=True)
    m.add_argument("--out", required=True)
    st = sub.add_parser("storm")
    st.add_argument("--valid", type=int, default=50)
    st.add_argument("--rate-hz", type=float, default=100.0)
    st.add_argument("--rss-triggers", type=int, default=1000)
    st.add_argument("--log-dir", required=True)
    st.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    if args.cmd == "burst":
        return cmd_burst(args)
    result = {"loss-probe": cmd_loss_probe, "mission": cmd_mission, "storm": cmd_storm}[args.cmd](args)
    pathlib.Path(args.out).write_text(json.dumps(result, indent=1, default=float))
    summary = {k: v for k, v in result.items() if k not in ("traceback", "rules")}
    print(json.dumps(summary, default=float))
    return 0 if not result.get("error") else 1


if __name__ == "__main__":
    raise SystemExit(main())
