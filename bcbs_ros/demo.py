"""``python -m bcbs_ros.demo`` (``bcbs-demo``): fly paper case 1 with a mid-flight reallocation.

Every node runs in its own process over real DDS: ``sim_clock``, three ``sim_uav``, three
``follower`` and the ``planner``, started as a user would (``ros2 run``'s executables,
:mod:`bcbs_ros.installation`) with only ``--ros-args``, a namespace ``/<id>`` for a UAV's
nodes and params files: the installed ``config/<executable>.yaml`` and the fleet file
``OUT/fleet_params.yaml`` (:func:`bcbs_ros.fleet_layout.fleet_params`). The demo itself is
one more ROS node (:class:`bcbs_ros.demo_monitor.Monitor`) that sends the triggers and
watches:

1. the UAVs start from the Table 1 states; the demo sends the Table 1 mission points,
2. at ``--swap-at`` seconds into that plan it swaps the goals of uav2 and uav3,
3. a live line shows sim time, each UAV's distance to go and the smallest separation
   measured from odometry so far,
4. at the end: solve times, arrival spread, minimum separation, worst tracking error; a
   plot of the flown trajectories against the plans (``OUT/demo_case1.png``), a summary
   (``OUT/demo_summary.json``) and every node's log (``OUT/logs/``); with ``--bag`` every
   topic of the flight in a rosbag2 MCAP bag (``OUT/bag/``, :mod:`bcbs_ros.ros.bag_recorder`),
5. one line ``verdict: PASS (...)`` or ``verdict: FAIL: ...`` from the flight's own checks
   (:mod:`bcbs_ros.demo_checks`); the exit status is 0 on PASS, 1 on FAIL. A node that
   died, a timeout, a refused first trigger or Ctrl-C is a FAIL with that reason.

Sim time runs at x0.05 while a plan is solved (so a slow solve on a loaded machine costs
little sim time and the planner's 1 s start delay holds), at real speed until the first
trigger, and at ``--speedup`` otherwise.

``--sim jsbsim`` flies ``j3cub_case1`` with ``sim_jsbsim`` (JSBSim's J3Cub under the
autopilot of :mod:`bcbs_ros.sim.autopilot`) instead of ``sim_uav``: the same summary keys
and plot (``OUT/demo_j3cub_case1.png``), plus ``OUT/demo_controls.png``, the thrust,
angle of attack and roll JSBSim flew against the plan's feedforward. Each JSBSim process
needs CPU in proportion to ``--speedup``: one that falls behind the clock logs it, and its
odometry lags the commands (lower ``--speedup`` on a loaded machine).
"""
from __future__ import annotations

import argparse
import contextlib
import faulthandler
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from . import demo_checks, flight_metrics
from .core.errors import InvalidInputError
from .fleet_layout import DEMO_PARAMETERS, fleet_layout, fleet_params, ros_arguments, write_params_file
from .installation import find_installation

SLOW = 0.05  # sim speed while a plan is being solved: 1 s start delay = 20 wall seconds
#: The flight is watched until this long after the final plan's end, ns of sim time: the
#: arrival window of :mod:`bcbs_ros.demo_checks` (closest approach to the goal) ends there.
TAIL_NS = 5_000_000_000
#: Wall seconds to wait for every node up, for a plan after its OK answer.
UP_TIMEOUT_S, PLAN_TIMEOUT_S = 90.0, 30.0
#: Age of the odometry, s of sim time, the demo waits for before a trigger: well inside
#: the planner's default ``max_odom_age_s`` (0.5 s), so the planner finds it fresh too.
FRESH_ODOMETRY_S = 0.2
#: Wall seconds a node gets to stop after each signal.
STOP_WAIT_S = 10.0
#: Wall seconds the demo node's close may take at Ctrl-C before the process ends anyway.
TEARDOWN_TIMEOUT_S = 15.0
#: The fleet file the demo writes in ``--out`` and gives every node (its rates and
#: delays with the scenario's values, :func:`bcbs_ros.fleet_layout.fleet_params`).
FLEET_FILE = "fleet_params.yaml"
#: ``--sim``: the simulator executable of each UAV and the scenario it flies.
SIMULATORS = {"uav": ("sim_uav", "case1"), "jsbsim": ("sim_jsbsim", "j3cub_case1")}
#: Why ``--bag`` is refused when the optional extra is missing, and how to get it.
BAG_HINT = "--bag needs the rosbags library: pip install 'bcbs_ros[bag]' (or pip install rosbags)"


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
        """``python -m bcbs_ros.ros.<module>`` named ``name`` with ``params`` set by ``-p``."""
        cmd = [sys.executable, "-m", f"bcbs_ros.ros.{module}"] + _ros_args(params) + ["-r", f"__node:={name}"]
        self.run(name, cmd)

    def run(self, label, cmd):
        """Run the command ``cmd`` (argv), its output in ``<log_dir>/<label>.log``."""
        log = open(self.log_dir / f"{label}.log", "w")
        self.procs.append((label, subprocess.Popen(cmd, env=self.env, stdout=log, stderr=subprocess.STDOUT,
                                                   stdin=subprocess.DEVNULL), log))

    def dead(self):
        return [n for n, p, _ in self.procs if p.poll() is not None]

    def stop(self, signalled: bool = False):
        """Stop every node (SIGINT, then SIGTERM, each followed by up to STOP_WAIT_S);
        returns the names of those still running. ``signalled``: the nodes have had a
        SIGINT already (Ctrl-C in a terminal reaches the whole process group), so they
        first get STOP_WAIT_S to stop on it: a second SIGINT would break their shutdown."""
        for sig in ((None,) if signalled else ()) + (signal.SIGINT, signal.SIGTERM):
            for _, p, _ in self.procs:
                if sig is not None and p.poll() is None:
                    p.send_signal(sig)
            deadline = time.monotonic() + STOP_WAIT_S
            for _, p, _ in self.procs:
                try:
                    p.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for _, _, log in self.procs:
            log.close()
        return [n for n, p, _ in self.procs if p.poll() is None]


class FlightStopped(Exception):
    """The flight cannot go on (a node died, the first trigger was refused); the message
    is the verdict's reason."""


@dataclass(frozen=True)
class Mission:
    """What the demo asks for: the case-1 problem (starts, goals, E_d), its UAV ids, the
    Table 1 goals (N, 3) m and goal velocities (N, 3) m/s, and the same with uav2's and
    uav3's swapped."""

    problem: object
    ids: list
    goals: np.ndarray
    velocities: np.ndarray
    swapped_goals: np.ndarray
    swapped_velocities: np.ndarray

    @classmethod
    def case1(cls, scenario: str = "case1") -> "Mission":
        """Case 1 (or a scenario of its three-UAV layout, e.g. ``j3cub_case1``)."""
        from .core.scenario import load_scenario
        problem = load_scenario(scenario)
        goals = np.array([u.goal.position for u in problem.uavs])
        vels = np.array([u.goal.velocity for u in problem.uavs])
        sg, sv = goals.copy(), vels.copy()
        sg[[1, 2]], sv[[1, 2]] = goals[[2, 1]], vels[[2, 1]]
        return cls(problem, [u.id for u in problem.uavs], goals, vels, sg, sv)


@dataclass
class Flight:
    """What happened: the plans flown (plan 2 None until received, or if refused), the
    solve times, ms, and one record per trigger (the summary's ``triggers``)."""

    plan1: object = None
    plan2: object = None
    solve_ms: list = field(default_factory=list)
    triggers: list = field(default_factory=list)

    @property
    def final(self):
        return self.plan2 or self.plan1


def _parse_args(argv):
    parser = argparse.ArgumentParser(prog="bcbs-demo", description=(
        "Fly paper case 1 with a mid-flight reallocation: sim_clock, three sim_uav, three follower "
        "and the planner, each its own process over DDS; writes a summary, logs and a plot to --out. "
        "Exit status 0 when the flight met its checks (see the verdict line), 1 otherwise."))
    parser.add_argument("--out", default="out", help="output directory (default: out/)")
    parser.add_argument("--speedup", type=float, default=5.0, help="sim seconds per wall second, in (0, 50] (default 5)")
    parser.add_argument("--swap-at", type=float, default=60.0,
                        help="sim seconds into the first plan at which uav2 and uav3 swap goals, > 0 (default 60)")
    parser.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID", "42")),
                        help="ROS_DOMAIN_ID for every node (default: $ROS_DOMAIN_ID or 42)")
    parser.add_argument("--sim", choices=sorted(SIMULATORS), default="uav",
                        help="the simulator of each UAV: uav (sim_uav, the planner's point mass, flying case1) or "
                             "jsbsim (sim_jsbsim, JSBSim's J3Cub under our autopilot, flying j3cub_case1; needs "
                             "the extra 'jsbsim') (default uav)")
    parser.add_argument("--bag", nargs="?", const="", default=None, metavar="PATH",
                        help="record every topic of the flight to a rosbag2 bag in MCAP storage, a new "
                             "directory (default: OUT/bag/); needs the extra 'bag'")
    parser.add_argument("--wind", type=wind_arg, default=(0.0, 0.0, 0.0), metavar="WX,WY,WZ",
                        help="constant wind, ENU m/s (the air mass over the ground): the simulators fly "
                             "in it and the planner's estimate starts at it (default 0,0,0)")
    parser.add_argument("--wind-error", type=wind_arg, default=(0.0, 0.0, 0.0), metavar="WX,WY,WZ",
                        help="added to the planner's wind estimate only, m/s (default 0,0,0)")
    args = parser.parse_args(argv)
    if args.sim == "jsbsim":
        import importlib.util
        if importlib.util.find_spec("jsbsim") is None:
            parser.error("--sim jsbsim needs JSBSim: pip install 'bcbs_ros[jsbsim]' (or pip install jsbsim)")
    if not 0 < args.speedup <= 50 or not 0 < args.swap_at:
        parser.error("--speedup must be in (0, 50] and --swap-at > 0")
    if args.bag is not None:
        import importlib.util
        if importlib.util.find_spec("rosbags") is None:
            parser.error(BAG_HINT)
        args.bag = pathlib.Path(args.bag or pathlib.Path(args.out) / "bag")
        if args.bag.exists():  # as ros2 bag record: a bag is never overwritten or appended to
            parser.error(f"--bag: {args.bag} exists already; remove it or name another directory")
    return args


def wind_arg(text: str) -> tuple:
    """``WX,WY,WZ`` (m/s) as a tuple of 3 finite floats; argparse reports a bad one."""
    try:
        wind = tuple(float(x) for x in text.split(","))
    except ValueError:
        wind = ()
    if len(wind) != 3 or not all(math.isfinite(w) for w in wind):
        raise argparse.ArgumentTypeError(f"{text!r}: need three finite numbers WX,WY,WZ (m/s)")
    return wind


def node_environment(domain_id: int, out: pathlib.Path) -> dict:
    """The nodes' environment (domain, logs under ``out``, localhost discovery, one BLAS
    thread each); the ROS part is applied to this process too, for the demo's own node."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_LOG_DIR=str((out / "logs" / "ros").resolve()),
               ROS_AUTOMATIC_DISCOVERY_RANGE=os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
               PYTHONUNBUFFERED="1", OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    prefix = os.environ.get("AMENT_PREFIX_PATH", "")
    if sys.prefix not in prefix.split(os.pathsep):  # rclpy's message packages live in the venv
        prefix = os.pathsep.join(p for p in (sys.prefix, prefix) if p)
    env["AMENT_PREFIX_PATH"] = prefix
    for key in ("ROS_DOMAIN_ID", "ROS_LOG_DIR", "ROS_AUTOMATIC_DISCOVERY_RANGE", "AMENT_PREFIX_PATH"):
        os.environ[key] = env[key]
    return env


def _start_nodes(children: Children, problem, out: pathlib.Path, *, bag: bool, extra: dict | None = None,
                simulator: str = "sim_uav"):
    """Start the fleet of :func:`bcbs_ros.fleet_layout.fleet_layout` (what
    launch/sim_fleet.launch.py starts too): sim_clock held until every /clock reader is up
    (each node's time source, this monitor, and the bag's recorder if ``bag``), a simulator
    (``simulator``: sim_uav or sim_jsbsim) and a follower per UAV in ``/<id>``, the planner.
    Each node is the installed executable (:func:`bcbs_ros.installation.find_installation`)
    started only with its namespace, its ``/**`` params file and the fleet file written to
    ``out/FLEET_FILE``. sim_jsbsim writes its flown controls to ``logs/controls_<id>.csv``.

    ``extra`` : {executable: {name: value}} for every node of that executable, beside the
    demo's own :data:`bcbs_ros.fleet_layout.DEMO_PARAMETERS` (the place for a flag's
    parameters). Returns the :class:`bcbs_ros.installation.Installation` used.
    """
    observers = 1 + bool(bag)
    extra = extra or {}
    values = {exe: {**DEMO_PARAMETERS.get(exe, {}), **extra.get(exe, {})} for exe in {*DEMO_PARAMETERS, *extra}}
    specs = fleet_layout(problem, clock_observers=observers, simulator=simulator)
    document = fleet_params(problem, clock_observers=observers, extra=values, simulator=simulator)
    for spec in specs:
        if spec.executable == "sim_jsbsim":  # one CSV per UAV: a per-node value
            log = (children.log_dir / f"controls_{spec.namespace.strip('/')}.csv").resolve()
            document.setdefault(spec.fqn, {"ros__parameters": {}})["ros__parameters"]["controls_log"] = str(log)
    fleet_file = write_params_file(document, out / FLEET_FILE)
    installation = find_installation()
    # Every command first: a missing executable starts no node at all.
    commands = [(spec.label, installation.command(spec.executable)
                 + ros_arguments(spec, (installation.params_file(spec.params_file), fleet_file)))
                for spec in specs]
    for label, cmd in commands:
        children.run(label, cmd)
    return installation


def _send_trigger(mon, flight: Flight, seq: int, goals, velocities, what: str, speedup: float):
    """Trigger ``seq`` with sim time slowed to SLOW (and fresh odometry) for its solve,
    its answer printed and recorded, then sim time back at ``speedup``; returns its plan,
    or None when the planner did not answer OK."""
    mon.set_speedup(SLOW)
    mon.wait_fresh_odometry(FRESH_ODOMETRY_S, UP_TIMEOUT_S)
    level, message, kv = mon.trigger(seq, mon.ids, goals, velocities)
    print(f"trigger {seq} ({what}): {message}")
    record = {"seq": seq, "answered_ok": level == 0, "plan_received": False, "answer": message}
    flight.triggers.append(record)
    if level == 0:
        mon.wait(lambda: len(mon.plans) >= seq, PLAN_TIMEOUT_S, f"plan {seq}")
        record["plan_received"] = True
        flight.solve_ms.append(float(kv["solve_time_ms"]))
    mon.set_speedup(speedup)
    return mon.plans[-1] if level == 0 else None


def _status_line(mon, mission: Mission, flight: Flight, now_ns: int) -> str:
    """Sim time, plan in force, each UAV's distance to its goal, separation so far."""
    goals = mission.swapped_goals if flight.plan2 else mission.goals
    with mon.lock:
        togo = [f"{u} {np.linalg.norm(mon.odom[u][-1].position_m - g) / 1000:5.2f} km"
                for u, g in zip(mission.ids, goals)]
        sep = flight_metrics.min_separation(mon.odom, flight.plan1.stamp_ns, now_ns)
    return (f"\rt = {now_ns * 1e-9:6.1f} s (plan {'2' if flight.plan2 else '1'})  to go: "
            f"{', '.join(togo)}  min separation so far {sep:6.1f} m")


def _fly(mon, children: Children, mission: Mission, args, logs: pathlib.Path) -> Flight:
    """Trigger 1 when every node is up, trigger 2 at ``--swap-at``, then watch until
    TAIL_NS after the final plan's end. Raises FlightStopped or TimeoutError."""
    flight = Flight()
    mon.wait(lambda: children.dead() or all(mon.odom.values()) and set(mission.ids) <= set(
        mon.heartbeat.get("fresh_odometry", "").split(",")), UP_TIMEOUT_S, "every node up")
    if children.dead():
        raise FlightStopped(f"node(s) died at start: {', '.join(children.dead())}; see {logs}")
    flight.plan1 = _send_trigger(mon, flight, 1, mission.goals, mission.velocities, "Table 1 mission points",
                                 args.speedup)
    if flight.plan1 is None:
        raise FlightStopped(flight.triggers[0]["answer"])
    t_swap = flight.plan1.stamp_ns + int(args.swap_at * 1e9)
    last_print = 0.0
    while True:
        now = mon.sim_now()
        if len(flight.triggers) == 1 and now >= t_swap:
            print()
            # Refused, the first plan stays in force and the flight goes on (the verdict fails).
            flight.plan2 = _send_trigger(mon, flight, 2, mission.swapped_goals, mission.swapped_velocities,
                                         f"uav2 and uav3 swap goals at t = {args.swap_at:g} s", args.speedup)
        if now >= flight.final.end_ns + TAIL_NS:
            print()
            return flight
        if children.dead():
            print()
            raise FlightStopped(f"node(s) died: {', '.join(children.dead())}; see {logs}")
        if time.monotonic() - last_print > 0.5:
            last_print = time.monotonic()
            print(_status_line(mon, mission, flight, now), end="", flush=True)
        time.sleep(0.1)


def _measure(mon, mission: Mission, flight: Flight) -> dict:
    """The summary: solve times, plans' T, arrivals at the final goals, separation and
    tracking from odometry, the triggers, and the final plan's t0 + T."""
    plan1, plan2, final = flight.plan1, flight.plan2, flight.final
    goals = mission.swapped_goals if plan2 else mission.goals
    with mon.lock:
        arrivals = [flight_metrics.closest_approach(mon.odom[u], goals[k], final.stamp_ns, final.end_ns + TAIL_NS)
                    for k, u in enumerate(mission.ids)]
        sep = flight_metrics.min_separation(mon.odom, plan1.stamp_ns, final.end_ns)
        errors = {u: flight_metrics.tracking_error(mon.setpoints[u], mon.odom[u], plan1.stamp_ns, final.end_ns)
                  for u in mission.ids}
    times = [a[0] for a in arrivals]
    return {
        "solve_time_ms": flight.solve_ms,
        "T_s": [p.duration_s for p in (plan1, plan2) if p],
        "arrival_time_s": dict(zip(mission.ids, times)),
        "arrival_spread_s": max(times) - min(times),
        "arrival_miss_m": dict(zip(mission.ids, [a[1] for a in arrivals])),
        "min_separation_m": sep,
        "separation_required_m": mission.problem.separation_m,
        "worst_tracking_error_m": max(errors.values()),
        "tracking_error_m": errors,
        "triggers": flight.triggers,
        "arrival_due_s": final.end_ns * 1e-9,
    }


def _winds(args) -> dict:
    """The ``wind_mps`` of each executable: the sims fly in ``--wind``; the estimate,
    ``--wind`` plus ``--wind-error``, is the planner's and the followers' (their feedforward
    in hold, before the first plan brings its own wind)."""
    truth = [float(w) for w in args.wind]
    estimate = [w + e for w, e in zip(truth, args.wind_error)]
    return {"sim_uav": truth, "sim_jsbsim": truth, "planner": estimate, "follower": estimate}


def _print_summary(summary: dict) -> None:
    print("summary:")
    print(f"  wind {summary['wind_mps']} m/s, planner's estimate {summary['planner_wind_mps']} m/s")
    print(f"  solve times: {', '.join(f'{t:.1f} ms' for t in summary['solve_time_ms'])}; flight times T: "
          f"{', '.join(f'{t:.1f} s' for t in summary['T_s'])}")
    print(f"  arrival spread {summary['arrival_spread_s']:.3f} s, largest miss "
          f"{max(summary['arrival_miss_m'].values()):.2f} m")
    print(f"  minimum separation (odometry) {summary['min_separation_m']:.1f} m "
          f"(E_d = {summary['separation_required_m']:g} m)")
    print(f"  worst tracking error {summary['worst_tracking_error_m']:.3f} m")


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


def _write_plot(mon, flight: Flight, out: pathlib.Path, sim: str = "uav") -> None:
    """The plot, each plan drawn up to where the next one took over; with JSBSim also the
    controls flown against the feedforward (``demo_controls.png``)."""
    p1, p2 = flight.plan1, flight.plan2
    flown = [(p1, p1.stamp_ns, p2.stamp_ns if p2 else p1.end_ns)] + ([(p2, p2.stamp_ns, p2.end_ns)] if p2 else [])
    name = f"demo_{SIMULATORS[sim][1]}.png"
    try:
        _plot(mon, flown, out / name)
        print(f"  plot: {out / name}; summary: {out / 'demo_summary.json'}")
        if sim == "jsbsim":
            from .plot import plot_flown_controls
            from .sim.controls_log import read_controls_log
            traces = {u: read_controls_log(out / "logs" / f"controls_{u}.csv") for u in mon.ids}
            plot_flown_controls(traces, out / "demo_controls.png",
                                title="JSBSim J3Cub: thrust, angle of attack and roll flown against the feedforward")
            print(f"  controls plot: {out / 'demo_controls.png'}")
    except ImportError:
        print("  (matplotlib not installed: no plot; pip install 'bcbs_ros[plot]')")


def _interrupt(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


@contextlib.contextmanager
def _watchdog(log_path: pathlib.Path, armed: bool):
    """If ``armed``, end the process (exit 1, Python's stacks in ``log_path``) when the
    block takes longer than TEARDOWN_TIMEOUT_S: a DDS deadlock in the demo node's
    destruction holds the GIL, and faulthandler's timer needs none."""
    if not armed:
        yield
        return
    with open(log_path, "w") as log:
        faulthandler.dump_traceback_later(TEARDOWN_TIMEOUT_S, exit=True, file=log)
        try:
            yield
        finally:
            faulthandler.cancel_dump_traceback_later()
    log_path.unlink()  # it did not fire: nothing to keep


def _report(verdict: demo_checks.Verdict, out: pathlib.Path) -> None:
    """The verdict line; for a flight that stopped early also its summary file."""
    if verdict.stopped:
        (out / "demo_summary.json").write_text(json.dumps(verdict.as_json(), indent=2))
    print(verdict.line, flush=True)


def _close_monitor(mon, bag, quiet: bool) -> None:
    """Close the demo's node and with it the bag (named, unless ``quiet``: the verdict
    line must stay the last one); a bag that failed is said, the clean-up goes on."""
    try:
        mon.close()
    except RuntimeError as exc:  # the bag's writer failed; the node is closed all the same
        print(f"  bag incomplete: {exc}", flush=True)
        return
    if bag is not None and not quiet:
        counts = mon.recorder.received.values()
        print(f"  bag: {bag} ({sum(counts)} messages, {sum(c > 0 for c in counts)} of {len(counts)} topics)",
              flush=True)


def _run(args, out: pathlib.Path) -> demo_checks.Verdict:
    """Start the nodes, fly, measure, judge and report; every node stopped before it
    returns. The demo's node is closed before the nodes are stopped (see
    :mod:`bcbs_ros.demo_monitor`); at Ctrl-C in a terminal they are leaving already, so
    the verdict is reported first and the close is guarded by :func:`_watchdog`."""
    children = Children(node_environment(args.domain_id, out), out / "logs")
    mon, verdict, group_ctrl_c = None, None, False
    try:
        mission = Mission.case1(SIMULATORS[args.sim][1])
        winds = _winds(args)
        try:
            installation = _start_nodes(children, mission.problem, out, bag=args.bag is not None,
                                        extra={exe: {"wind_mps": wind} for exe, wind in winds.items()},
                                        simulator=SIMULATORS[args.sim][0])
        except InvalidInputError as exc:  # no install or source tree to start the nodes from
            verdict = demo_checks.stopped(f"cannot start the fleet: {exc}")
            return verdict
        from .demo_monitor import Monitor  # rclpy only for a flight
        mon = Monitor(mission.ids, bag=args.bag)
        print(f"bcbs_ros demo: {len(children.procs)} node processes, ROS_DOMAIN_ID {args.domain_id}, "
              f"logs in {out / 'logs'}")
        where = installation.prefix / "lib" / "bcbs_ros" if installation.prefix else "python -m bcbs_ros.ros.*"
        print(f"  nodes: {where}, each with --ros-args [-r __ns:=/<id>] --params-file "
              f"{installation.share_dir / 'config'}/<executable>.yaml --params-file {out / FLEET_FILE}")
        try:
            flight = _fly(mon, children, mission, args, out / "logs")
        except (FlightStopped, TimeoutError, RuntimeError) as exc:  # RuntimeError: MonitorError, sim_clock
            verdict = demo_checks.stopped(f"{exc}")
            return verdict
        summary = {**_measure(mon, mission, flight), "wind_mps": winds["sim_uav"], "planner_wind_mps": winds["planner"]}
        _print_summary(summary)
        verdict = demo_checks.judge(summary)
        (out / "demo_summary.json").write_text(json.dumps({**summary, **verdict.as_json()}, indent=2))
        _write_plot(mon, flight, out, args.sim)
        return verdict
    except KeyboardInterrupt as exc:
        print()
        group_ctrl_c = not str(exc)  # Python's own SIGINT handler; SIGTERM is ours (_interrupt)
        verdict = demo_checks.stopped(f"interrupted ({str(exc) or 'SIGINT'})")
        if group_ctrl_c:
            _report(verdict, out)
        return verdict
    finally:
        # A second Ctrl-C must not break the clean-up half-way (it is bounded in time).
        handlers = {sig: signal.signal(sig, signal.SIG_IGN) for sig in (signal.SIGINT, signal.SIGTERM)}
        if mon is not None:
            with _watchdog(out / "logs" / "demo_teardown.log", armed=group_ctrl_c):
                _close_monitor(mon, args.bag, quiet=group_ctrl_c)
        left = children.stop(signalled=group_ctrl_c)
        if left:
            print(f"could not stop: {left}")
        if verdict is not None and not group_ctrl_c:
            _report(verdict, out)
        for sig, handler in handlers.items():
            signal.signal(sig, handler)


def main(argv=None) -> int:
    """Run the demo; it prints the verdict line; 0 on PASS, 1 on FAIL."""
    args = _parse_args(argv)
    out = pathlib.Path(args.out)
    (out / "logs").mkdir(parents=True, exist_ok=True)
    (out / "demo_summary.json").unlink(missing_ok=True)  # no stale summary beside a stopped run
    previous = signal.signal(signal.SIGTERM, _interrupt)  # stopped from outside: clean up as on Ctrl-C
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        # Started in the background of a shell without job control: SIGINT arrives ignored,
        # and the nodes would inherit that and ignore the SIGINT that stops them.
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        return _run(args, out).exit_code
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    raise SystemExit(main())
