#!/usr/bin/env python3
"""Tracking error at a plan switch against setpoint age, offline (no DDS, no clock).

A replan that reaches the followers in time still leaves a tracking error for a few
seconds after its epoch (the fault report's cut10 scenario, docs/faults.md). This script
flies a switch like it with the real pieces and nothing else:

- plan A: paper case 1 (:func:`bcbs_ros.core.solver.solve`);
- at ``--epoch-s`` into plan A, plan B: uav2 and uav3 swap goals (as in cut10), every
  UAV starting from plan A's position and velocity there (what the planner predicts for
  a UAV on its plan); the cut10 replan itself started from odometry-checked states at
  another time, so this is the same kind of switch, not that one;
- the follower at ``--follower-hz``: at each tick the plan's position, velocity and
  acceleration (plan A before the epoch, B after) and the feedforward
  (:func:`bcbs_ros.core.dynamics.invert`), stamped with the tick's time;
- the sim at ``--sim-hz``, as ``sim_uav`` does it: each tick integrates the interval
  since the last one with one RK4 step of ``1 / sim_hz``
  (:func:`bcbs_ros.ros.sim_uav.rk4_step`), controls from
  :func:`bcbs_ros.ros.sim_uav.control_law` (default gains) on the newest setpoint it has
  received, which arrives ``latency`` s of sim time after its stamp.

The setpoint age at the switch is then the delivery latency plus where the epoch falls
between two follower ticks; ``--phases`` follower tick grids shifted across one period
are flown and the worst and median of their errors printed. A plan's boundary conditions fix
position and velocity only, so the commanded acceleration jumps at the switch: until the
sim has a setpoint of plan B it extrapolates plan A, and the velocity error it builds is
corrected by the PD feedback, whose error response peaks about 1 / omega = 2.5 s later
(omega = sqrt(k_p) = 0.4 rad/s). Where plan B starts on a control limit (here zero
thrust, braking), the correction saturates and the error grows further.

Usage: ``python bench/switch_transient.py [--epoch-s 80] [--latency-s 0 0.02 0.05 0.1 0.2]
[--follower-hz 50] [--sim-hz 50] [--phases 5]``; the ROS tests' fleet is
``--follower-hz 5 --sim-hz 10`` (test/ros/ros_fleet.py). ``--docs`` also writes the run as
docs/bench/switch_transient.md (or PAGE).
"""
from __future__ import annotations

import argparse
import math
from dataclasses import replace

import numpy as np

from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.dynamics import invert
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import solve
from bcbs_ros.core.trajectory import BezierTrajectory
from bcbs_ros.ros.codec import Feedforward, Setpoint
from bcbs_ros.ros.sim_uav import control_law, rk4_step

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/switch_transient.md"

KP_PER_S2, KD_PER_S = 0.16, 0.8  # sim_uav's defaults
AFTER_S = 30.0  # flown past the epoch, s


def plans(epoch_s: float):
    """(problem, plan A, plan B): B from A's states at ``epoch_s``, uav2/uav3 goals swapped."""
    problem = load_scenario("case1")
    a = solve(problem)
    uavs = []
    for P, u in zip(a.control_points, problem.uavs):
        p, v, _ = (x[0] for x in BezierTrajectory(P, a.T_s).sample(np.array([epoch_s])))
        uavs.append(replace(u, start=BoundaryState.from_position_velocity(p, v)))
    goals = [u.goal for u in uavs]
    goals[1], goals[2] = goals[2], goals[1]
    b = solve(replace(problem, uavs=tuple(replace(u, goal=g) for u, g in zip(uavs, goals))))
    return problem, a, b


def fly(traj_a, traj_b, epoch_s, vehicle, *, latency_s, follower_hz, sim_hz, tick_offset_s=0.0):
    """Fly A then B; returns (worst error on plan A after its first 10 s, worst error
    after the epoch (m), its time after the epoch (s), fraction of sim steps after the
    epoch with a control on its limit, plan B's own zero thrust included)."""
    def commanded(t):
        tr, tt = (traj_a, t) if t < epoch_s else (traj_b, t - epoch_s)
        return tuple(x[0] for x in tr.sample(np.array([tt])))

    def setpoint_at(k):  # the follower's k-th tick, at k / follower_hz + tick_offset_s
        ts = k / follower_hz + tick_offset_s
        P, V, A = commanded(ts)
        fs = invert(V, A, vehicle)
        stamp = int(round(ts * 1e9))
        return (Setpoint(stamp, P, V, A, 0.0, 0.0),
                Feedforward(stamp, float(fs.thrust_n[0]), float(fs.alpha_rad[0]), float(fs.phi_rad[0])))

    dt = 1.0 / sim_hz
    start = BoundaryState.from_position_velocity(*commanded(0.0)[:2])
    state = np.array([*start.position_m, start.speed_mps, start.flight_path_angle_rad, start.heading_rad])
    before = after = 0.0
    after_t = math.nan
    saturated = steps_after = 0
    k_f, newest = -1, None
    for k in range(1, int(round((epoch_s + AFTER_S) * sim_hz)) + 1):
        t_tick = k * dt
        # The newest follower tick delivered by this sim tick.
        k_last = int(math.floor((t_tick - latency_s - tick_offset_s) * follower_hz + 1e-9))
        if k_last >= 0 and k_last != k_f:
            k_f, newest = k_last, setpoint_at(k_last)
        t = t_tick - dt  # the step integrates [t, t_tick] from its start, as sim_uav does
        setpoint, feedforward = newest or (None, None)
        u = control_law(state, setpoint, feedforward, int(round(t * 1e9)), vehicle, KP_PER_S2, KD_PER_S)
        if t >= epoch_s:
            steps_after += 1
            saturated += bool(u[0] <= vehicle.thrust_min_n or u[0] >= vehicle.thrust_max_n
                              or abs(u[1]) >= vehicle.alpha_max_rad or abs(u[2]) >= vehicle.phi_max_rad)
        state = rk4_step(state, u, dt, vehicle)
        err = float(np.linalg.norm(commanded(t_tick)[0] - state[:3]))
        if t_tick < epoch_s:
            if t_tick >= 10.0:
                before = max(before, err)
        elif err > after:
            after, after_t = err, t_tick - epoch_s
    return before, after, after_t, saturated / max(steps_after, 1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epoch-s", type=float, default=80.0, help="switch time into plan A, s")
    ap.add_argument("--latency-s", type=float, nargs="+", default=[0.0, 0.02, 0.05, 0.1, 0.2],
                    help="delivery latency of the setpoints, s of sim time")
    ap.add_argument("--follower-hz", type=float, default=50.0, help="follower rate, sim Hz (its default: 50)")
    ap.add_argument("--sim-hz", type=float, default=50.0, help="sim rate, sim Hz (its default: 50)")
    ap.add_argument("--phases", type=int, default=5,
                    help="follower tick grids, shifted by fractions of its period (each one flown)")
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    return docs_page.run_with_page(args, run, title="Tracking error at a plan switch", script=__file__,
                                   argv=argv)


def run(args):
    """The run itself, printing its tables to stdout."""
    problem, a, b = plans(args.epoch_s)
    vehicle = problem.uavs[0].vehicle
    print(f"plan A: T = {a.T_s:.3f} s ({a.status.value}); plan B from t = {args.epoch_s:g} s: "
          f"T = {b.T_s:.3f} s ({b.status.value}); follower {args.follower_hz:g} Hz, sim {args.sim_hz:g} Hz\n")
    print("| UAV | acceleration jump at the switch (m/s^2) | plan B's first 10 s: thrust (N), largest roll magnitude (rad) |")
    print("|---|---|---|")
    for P_a, P_b, u in zip(a.control_points, b.control_points, problem.uavs):
        acc_a = BezierTrajectory(P_a, a.T_s).sample(np.array([args.epoch_s]))[2][0]
        tb = BezierTrajectory(P_b, b.T_s)
        acc_b = tb.sample(np.array([0.0]))[2][0]
        fs = tb.flight_state(np.linspace(0.0, 10.0, 501), vehicle)
        print(f"| {u.id} | {np.linalg.norm(acc_b - acc_a):.2f} | {fs.thrust_n.min():.2f}-{fs.thrust_n.max():.2f} "
              f"(limits {vehicle.thrust_min_n:g}-{vehicle.thrust_max_n:g}), {np.abs(fs.phi_rad).max():.3f} "
              f"(limit {vehicle.phi_max_rad:.3f}) |")
    print(f"\nWorst distance from the plan, m, over {args.phases} follower tick grids shifted across one period: "
          "on plan A (after its first 10 s, before the epoch), and after the epoch (worst / median over "
          "the epochs), with the time of the worst after the epoch and the share of sim steps after it "
          "with a control on its limit (plan B's own zero thrust included).\n")
    print("| latency (s) | UAV | on plan A | after the switch, worst / median | at (s after the epoch) "
          "| steps on a control limit |")
    print("|---|---|---|---|---|---|")
    period = 1.0 / args.follower_hz
    for lat in args.latency_s:
        for P_a, P_b, u in zip(a.control_points, b.control_points, problem.uavs):
            ta, tb = BezierTrajectory(P_a, a.T_s), BezierTrajectory(P_b, b.T_s)
            runs = []
            for j in range(args.phases):
                # The follower's tick grid shifted by a fraction of its period: where the
                # epoch falls between two of its ticks.
                runs.append(fly(ta, tb, args.epoch_s, vehicle, latency_s=lat, follower_hz=args.follower_hz,
                                sim_hz=args.sim_hz, tick_offset_s=period * j / args.phases))
            worst = max(runs, key=lambda r: r[1])
            print(f"| {lat:g} | {u.id} | {max(r[0] for r in runs):.3f} | {worst[1]:.3f} / "
                  f"{float(np.median([r[1] for r in runs])):.3f} | {worst[2]:.2f} | {100 * worst[3]:.1f} % |")


if __name__ == "__main__":
    main()
