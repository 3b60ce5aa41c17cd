#!/usr/bin/env python3
"""Tracking error at a plan switch against setpoint latency, offline (no DDS, no clock).

The fault report's cut10 scenario saw up to 2.63 m of tracking error 2-5 s after the
epoch of a replan that reached the followers in time (docs/faults.md). This script
replays that switch with the real pieces and nothing else:

- plan A: paper case 1 (:func:`bcbs_ros.core.solver.solve`);
- at ``--epoch-s`` into plan A, plan B: uav2 and uav3 swap goals, every UAV starting from
  plan A's position and velocity there (what the planner predicts for a UAV on its plan);
- the follower's evaluation (Bernstein curve, then :func:`bcbs_ros.core.dynamics.invert`
  for the feedforward) and the sim's control law and RK4 step
  (:func:`bcbs_ros.ros.sim_uav.control_law`, :func:`bcbs_ros.ros.sim_uav.rk4_step`,
  default gains), both at 50 Hz;
- the sim sees every setpoint and feedforward ``latency`` s of sim time late and
  extrapolates the setpoint from its stamp at constant acceleration, as it does.

A plan's boundary conditions fix position and velocity only, so the commanded
acceleration jumps at the switch. For ``latency`` s the sim still extrapolates plan A;
the velocity error it builds then is corrected by the PD feedback, whose error response
peaks about 1 / omega = 2.5 s later. Where the new plan starts on a control limit (here
zero thrust, braking), the correction saturates and the error grows further.

Usage: ``python bench/switch_transient.py [--epoch-s 80] [--latency-s 0 0.02 0.05 0.1 0.2 0.3]``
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

RATE_HZ = 50.0
KP_PER_S2, KD_PER_S = 0.16, 0.8  # sim_uav's defaults
AFTER_S = 30.0  # flown past the epoch, s


def plans(epoch_s: float):
    """(problem, plan A, plan B): B from A's states at ``epoch_s``, uav2/uav3 goals swapped."""
    problem = load_scenario("case1")
    a = solve(problem)
    uavs = []
    for P, u in zip(a.control_points, problem.uavs):
        p, v, _ = (x[0] for x in BezierTrajectory(P, a.T_s).sample(np.array([epoch_s])))
        speed = float(np.linalg.norm(v))
        uavs.append(replace(u, start=BoundaryState(tuple(p), speed, math.asin(v[2] / speed),
                                                   math.atan2(v[1], v[0]))))
    goals = [u.goal for u in uavs]
    goals[1], goals[2] = goals[2], goals[1]
    b = solve(replace(problem, uavs=tuple(replace(u, goal=g) for u, g in zip(uavs, goals))))
    return problem, a, b


def fly(traj_a, traj_b, epoch_s, vehicle, latency_s):
    """Fly A then B with the sim's law; returns (worst error before, worst after the epoch
    (m), time of the worst after (s), fraction of ticks after the epoch on a control limit)."""
    dt = 1.0 / RATE_HZ

    def commanded(t):
        tr, tt = (traj_a, t) if t < epoch_s else (traj_b, t - epoch_s)
        return tuple(x[0] for x in tr.sample(np.array([tt])))

    p, v, _ = commanded(0.0)
    speed = float(np.linalg.norm(v))
    state = np.array([*p, speed, math.asin(v[2] / speed), math.atan2(v[1], v[0])])
    before = after = 0.0
    after_t = math.nan
    saturated = ticks = 0
    steps = int(round((epoch_s + AFTER_S) * RATE_HZ))
    lag = int(round(latency_s * RATE_HZ))
    for k in range(steps):
        t = k * dt
        ts = max(0, k - lag) * dt  # the newest setpoint the sim has
        P, V, A = commanded(ts)
        fs = invert(V, A, vehicle)
        stamp = int(round(ts * 1e9))
        sp = Setpoint(stamp, P, V, A, 0.0, 0.0)
        ff = Feedforward(stamp, float(fs.thrust_n[0]), float(fs.alpha_rad[0]), float(fs.phi_rad[0]))
        u = control_law(state, sp, ff, int(round(t * 1e9)), vehicle, KP_PER_S2, KD_PER_S)
        if t >= epoch_s:
            ticks += 1
            saturated += bool(u[0] <= vehicle.thrust_min_n or u[0] >= vehicle.thrust_max_n
                              or abs(u[1]) >= vehicle.alpha_max_rad or abs(u[2]) >= vehicle.phi_max_rad)
        state = rk4_step(state, u, dt, vehicle)
        err = float(np.linalg.norm(commanded(t + dt)[0] - state[:3]))
        if t + dt < epoch_s:
            before = max(before, err)
        elif err > after:
            after, after_t = err, t + dt - epoch_s
    return before, after, after_t, saturated / max(ticks, 1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epoch-s", type=float, default=80.0, help="switch time into plan A, s")
    ap.add_argument("--latency-s", type=float, nargs="+", default=[0.0, 0.02, 0.05, 0.1, 0.2, 0.3],
                    help="setpoint latency seen by the sim, s of sim time")
    args = ap.parse_args(argv)
    problem, a, b = plans(args.epoch_s)
    vehicle = problem.uavs[0].vehicle
    print(f"plan A: T = {a.T_s:.3f} s ({a.status.value}); plan B from t = {args.epoch_s:g} s: "
          f"T = {b.T_s:.3f} s ({b.status.value})\n")
    print("| UAV | acceleration jump at the switch (m/s^2) | plan B's first 10 s: thrust (N), |roll| max (rad) |")
    print("|---|---|---|")
    for P_a, P_b, u in zip(a.control_points, b.control_points, problem.uavs):
        acc_a = BezierTrajectory(P_a, a.T_s).sample(np.array([args.epoch_s]))[2][0]
        tb = BezierTrajectory(P_b, b.T_s)
        acc_b = tb.sample(np.array([0.0]))[2][0]
        fs = tb.flight_state(np.linspace(0.0, 10.0, 501), vehicle)
        print(f"| {u.id} | {np.linalg.norm(acc_b - acc_a):.2f} | {fs.thrust_n.min():.2f}-{fs.thrust_n.max():.2f} "
              f"(limits {vehicle.thrust_min_n:g}-{vehicle.thrust_max_n:g}), {np.abs(fs.phi_rad).max():.3f} "
              f"(limit {vehicle.phi_max_rad:.3f}) |")
    print("\n| latency (s) | UAV | worst error before the switch (m) | worst after (m) "
          "| at (s after the epoch) | ticks after the epoch on a control limit |")
    print("|---|---|---|---|---|---|")
    for lat in args.latency_s:
        for P_a, P_b, u in zip(a.control_points, b.control_points, problem.uavs):
            before, after, at, sat = fly(BezierTrajectory(P_a, a.T_s), BezierTrajectory(P_b, b.T_s),
                                         args.epoch_s, vehicle, lat)
            print(f"| {lat:g} | {u.id} | {before:.3f} | {after:.3f} | {at:.2f} | {100 * sat:.1f} % |")


if __name__ == "__main__":
    main()
