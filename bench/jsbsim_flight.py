#!/usr/bin/env python3
"""j3cub_case1 flown by JSBSim's J3Cub under our autopilot, in still air and in wind.

For each condition the scenario is solved (in the wind: ``Problem.wind_mps``), and each UAV's JSBSim aircraft, trimmed at its start, flies its
row of the plan for T + 5 s through :mod:`bcbs_ros.sim.flight` (the commands a follower
sends: setpoint and feedforward at every JSBSim frame, the loiter circle after T). No
ROS: the figures are the aircraft's and the autopilot's, not the transport's
(``bcbs-demo --sim jsbsim`` flies the same over DDS).

Printed per condition, against the targets of issue 14: arrival spread (closest approach
to each goal, s) and goal miss (m); tracking error worst and median over [0, T] (m);
minimum separation flown against E_d minus the worst tracking (m); largest flown angle of
attack against the identified limit; and the flown controls against the feedforward
(largest and RMS differences of thrust, angle of attack and roll). ``--plot`` draws the
still-air controls (``--docs`` alone: docs/bench/jsbsim_controls.png).

Usage: ``python bench/jsbsim_flight.py [--wind 5] [--plot PNG] [--docs [PAGE]]``; ``--docs``
alone writes docs/bench/jsbsim.md. Needs the ``jsbsim`` extra.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from typing import NamedTuple

import numpy as np

import docs_page  # bench/ is on sys.path when run as a script

from bcbs_ros import flight_metrics
from bcbs_ros.core.plan import UavFlight, make_plan
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import solve
from bcbs_ros.sim.aircraft import Aircraft
from bcbs_ros.sim.autopilot import Autopilot
from bcbs_ros.sim.flight import PlannedCommands, fly, start_trimmed
from bcbs_ros.sim.identify import Identification

DOCS_PAGE = "docs/bench/jsbsim.md"
PLOT = "docs/bench/jsbsim_controls.png"
SCENARIO = "j3cub_case1"
TAIL_S = 5.0
#: Targets of issue 14.
ARRIVAL_SPREAD_S, GOAL_MISS_M, WORST_TRACK_M, MEDIAN_TRACK_M = 1.0, 15.0, 15.0, 3.0
#: Wind of the wind run: toward +x (east), across uav1's southward leg and along the others'.
WIND_DIRECTION = np.array([1.0, 0.0, 0.0])


class Sample(NamedTuple):
    """A flown position as :mod:`bcbs_ros.flight_metrics` reads it."""

    stamp_ns: int
    position_m: np.ndarray


def samples_of(record) -> list:
    return [Sample(int(round(t * 1e9)), p) for t, p in zip(record.t_s, record.position_m)]


def fly_mission(problem, ident, wind):
    """Solve and fly; returns (result, {uav id: FlightRecord}, CPU s of the flights)."""
    result = solve(problem)
    if not result.success:
        raise SystemExit(f"{SCENARIO}: no verified plan ({result.message})")
    plan = make_plan(0, [u.id for u in problem.uavs], result.control_points, result.T_s)
    records, cpu = {}, 0.0
    for u in problem.uavs:
        aircraft, autopilot = Aircraft(), Autopilot(ident, vehicle=u.vehicle)
        commands = PlannedCommands(UavFlight(plan, u.id, u.vehicle), result.T_s + TAIL_S, aircraft.dt_s, wind)
        start_trimmed(aircraft, autopilot, commands.position_m[0], commands.velocity_mps[0], wind)
        c0 = time.process_time()
        records[u.id] = fly(aircraft, autopilot, commands, result.T_s + TAIL_S)
        cpu += time.process_time() - c0
    return result, records, cpu


def measure(problem, result, records) -> dict:
    """The figures of one flight (see the module docstring)."""
    T = result.T_s
    end_ns = int(round((T + TAIL_S) * 1e9))
    arrivals = {u.id: flight_metrics.closest_approach(samples_of(records[u.id]), u.goal.position, 0, end_ns)
                for u in problem.uavs}
    on_plan = {uid: r.t_s <= T for uid, r in records.items()}
    errors = np.concatenate([r.tracking_error_m[on_plan[uid]] for uid, r in records.items()])
    sep = flight_metrics.min_separation({uid: samples_of(r) for uid, r in records.items()}, 0,
                                        int(round(T * 1e9)), step_ns=100_000_000)
    diff = np.concatenate([(r.flown - r.feedforward)[on_plan[uid]] for uid, r in records.items()])
    where = [(uid, t) for uid, r in records.items() for t in r.t_s[on_plan[uid]]]
    worst_at = [where[int(k)] for k in np.argmax(np.abs(diff), axis=0)]
    times = [a[0] for a in arrivals.values()]
    return {
        "T_s": T,
        "arrival_spread_s": max(times) - min(times),
        "arrival_late_s": max(abs(t - T) for t in times),
        "goal_miss_m": max(a[1] for a in arrivals.values()),
        "worst_track_m": float(errors.max()),
        "median_track_m": float(np.median(errors)),
        "min_separation_m": sep,
        "alpha_max_flown_deg": math.degrees(float(np.max(np.concatenate([r.flown[:, 1] for r in records.values()])))),
        "diff_max": np.abs(diff).max(axis=0),
        "diff_rms": np.sqrt(np.mean(diff**2, axis=0)),
        "diff_worst_at": worst_at,
    }


def print_condition(name, problem, m, ident, cpu_s) -> bool:
    e_d = problem.separation_m
    limit_alpha = math.degrees(ident.vehicle.alpha_max_rad)
    checks = [
        ("arrival spread", f"{m['arrival_spread_s']:.2f} s", f"<= {ARRIVAL_SPREAD_S:g} s", m["arrival_spread_s"] <= ARRIVAL_SPREAD_S),
        ("goal miss (closest approach)", f"{m['goal_miss_m']:.2f} m", f"<= {GOAL_MISS_M:g} m", m["goal_miss_m"] <= GOAL_MISS_M),
        ("worst tracking error", f"{m['worst_track_m']:.2f} m", f"<= {WORST_TRACK_M:g} m", m["worst_track_m"] <= WORST_TRACK_M),
        ("median tracking error", f"{m['median_track_m']:.2f} m", f"<= {MEDIAN_TRACK_M:g} m", m["median_track_m"] <= MEDIAN_TRACK_M),
        ("minimum separation flown", f"{m['min_separation_m']:.1f} m",
         f">= E_d - worst tracking = {e_d - m['worst_track_m']:.1f} m", m["min_separation_m"] >= e_d - m["worst_track_m"]),
        ("largest angle of attack flown", f"{m['alpha_max_flown_deg']:.2f} deg", f"<= alpha_max {limit_alpha:.2f} deg",
         m["alpha_max_flown_deg"] <= limit_alpha),
    ]
    print(f"\n### {name}\n")
    print(f"Plan T = {m['T_s']:.2f} s; arrivals at most {m['arrival_late_s']:.2f} s from t0 + T; "
          f"{cpu_s:.1f} s of CPU for the three JSBSim flights.\n")
    print("| target | flown | limit | met |\n|---|---|---|---|")
    for label, value, limit, ok in checks:
        print(f"| {label} | {value} | {limit} | {'yes' if ok else 'NO'} |")
    print("\nFlown controls against the feedforward over [0, T], all UAVs:\n")
    print("| control | largest difference | where (UAV, t) | RMS difference |\n|---|---|---|---|")
    units = (("thrust F_T", 1.0, "N"), ("angle of attack", 180.0 / math.pi, "deg"), ("roll", 180.0 / math.pi, "deg"))
    for k, (label, scale, unit) in enumerate(units):
        uid, t = m["diff_worst_at"][k]
        print(f"| {label} | {m['diff_max'][k] * scale:.2f} {unit} | {uid}, {t:.1f} s | {m['diff_rms'][k] * scale:.2f} {unit} |")
    return all(ok for *_, ok in checks)


WHERE_FROM = """
Where the differences come from. The largest thrust and roll differences are at t = 0: a
plan's curve starts with the acceleration of its first manoeuvre (its feedforward has
that bank and thrust at once), while each aircraft starts trimmed in straight flight and
the engine and the roll follow after the engine's lag and the roll loop's time constant.
Over the rest of the flight the thrust differs by what the autopilot adds for what the
point-mass drag and thrust models miss (its guidance and energy corrections, through the
steady propeller map); the angle of attack by the lift fit's residual (propwash,
pitch-rate lift and Reynolds number are not in the linear model), and the roll by the
bank the guidance adds for cross-track errors. What the identification leaves out (thrust
varying with speed and its lag, actuator lags, sideslip, propwash and pitch-rate lift)
and the margins it takes for them are on docs/bench/jsbsim_identification.md.
""".strip()


def run(args) -> int:
    ident = Identification.load()
    base = load_scenario(SCENARIO)
    conditions = [("still air", np.zeros(3))]
    if args.wind > 0:
        conditions.append((f"wind {args.wind:g} m/s toward +x (east), planned with it", args.wind * WIND_DIRECTION))
    print(f"{SCENARIO} flown by JSBSim's J3Cub ({len(base.uavs)} UAVs, E_d {base.separation_m:g} m), "
          "autopilot bcbs_ros.sim.autopilot, identification bcbs_ros/sim/j3cub_identification.json.")
    ok = True
    for k, (name, wind) in enumerate(conditions):
        problem = base.with_changes(wind_mps=tuple(wind)) if np.any(wind) else base
        result, records, cpu = fly_mission(problem, ident, wind)
        ok &= print_condition(name, problem, measure(problem, result, records), ident, cpu)
        if k == 0 and args.plot:
            from bcbs_ros.plot import plot_flown_controls
            plot_flown_controls(records, docs_page.page_path(args.plot),
                                title=f"{SCENARIO} in still air: JSBSim's thrust, alpha and roll against the feedforward")
    print("\n" + WHERE_FROM)
    return 0 if ok else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wind", type=float, default=5.0, help="wind speed of the second run, m/s (0: none; default 5)")
    parser.add_argument("--plot", default=None, help="PNG of the still-air controls (with --docs: " + PLOT + ")")
    return docs_page.parse_and_run(parser, run, page=DOCS_PAGE, title="JSBSim J3Cub flying j3cub_case1",
                                   script=__file__, argv=argv, plot=PLOT,
                                   caption="Thrust, angle of attack and roll flown by JSBSim (solid) "
                                           "against the plan's feedforward (dashed), still air")


if __name__ == "__main__":
    sys.exit(main())
