#!/usr/bin/env python3
"""Wind: case 1 planned in 5 and 10 m/s winds from 8 directions, and the still-air plan flown in wind.

Part 1. For each wind (``--speeds`` m/s from each of 8 directions, the wind blowing
toward the angle, ENU), case 1 is solved with that wind ``--repeats`` times after a
warm-up; the table gives T, whether the plan is certified (dense check passed and
separation certified), the iterations, the median process CPU time and wall time, and
the CPU ratio to the still-air median. Still-air solves are interleaved with the windy
ones (one before each timed windy solve), so that the ratio compares runs under the same
machine load; the still-air median is over all of them. Issue 13's target: ratio <= 1.5.

Part 2. The still-air case-1 plan (its curves and T unchanged) judged by the dense check
in a ``--check-speed`` m/s wind from each of the 8 directions: every limit it breaks, by
how much (in the limit's unit), which UAV and when.

Usage: ``python bench/wind.py [--speeds 5 10] [--repeats 9] [--check-speed 10] [--docs [PAGE]]``;
``--docs`` alone writes docs/bench/wind.md.
"""
from __future__ import annotations

import argparse
import math
import statistics
import time

from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import solve
from bcbs_ros.core.verify import verify

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/wind.md"
#: The 8 directions the wind blows toward, degrees from +x (east) toward +y (north).
DIRECTIONS_DEG = tuple(range(0, 360, 45))
#: Issue 13's bound on the solve time in wind, as a multiple of the still-air median.
TARGET_RATIO = 1.5


def wind_of(speed: float, direction_deg: float) -> tuple:
    """(wx, wy, 0) in m/s of a horizontal wind blowing toward ``direction_deg``."""
    a = math.radians(direction_deg)
    return (round(speed * math.cos(a), 12) + 0.0, round(speed * math.sin(a), 12) + 0.0, 0.0)


def timed_solve(problem):
    """(result, wall s, CPU s) of one solve."""
    t0, c0 = time.perf_counter(), time.process_time()
    result = solve(problem)
    return result, time.perf_counter() - t0, time.process_time() - c0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speeds", nargs="*", type=float, default=[5.0, 10.0], help="wind speeds, m/s")
    ap.add_argument("--repeats", type=int, default=9, help="timed solves per wind after a warm-up (median)")
    ap.add_argument("--check-speed", type=float, default=10.0,
                    help="wind speed, m/s, in which the still-air plan is checked (part 2)")
    return docs_page.parse_and_run(ap, run, page=DOCS_PAGE,
                                   title="Wind: case 1 planned in wind, and the still-air plan flown in it",
                                   script=__file__, argv=argv)


def run(args):
    """The run itself, printing its tables to stdout."""
    base = load_scenario("case1")
    still, _, _ = timed_solve(base)  # warm-up, and the plan of part 2
    still_cpu, rows = [], []
    for speed in args.speeds:
        for direction in DIRECTIONS_DEG:
            problem = base.with_changes(wind_mps=wind_of(speed, direction))
            timed_solve(problem)  # warm-up
            walls, cpus, result = [], [], None
            for _ in range(args.repeats):
                still_cpu.append(timed_solve(base)[2])
                result, wall, cpu = timed_solve(problem)
                walls.append(wall)
                cpus.append(cpu)
            rows.append((speed, direction, result, statistics.median(walls), statistics.median(cpus)))
    ref = statistics.median(still_cpu)

    print("## Part 1: case 1 planned in wind\n")
    print(f"Still air: T = {still.T_s:.3f} s, {still.iterations} iterations, median CPU "
          f"{ref * 1e3:.1f} ms over {len(still_cpu)} interleaved solves.\n")
    print("| wind (m/s) | toward (deg) | T (s) | certified | iterations | CPU median (ms) | wall median (ms) "
          "| CPU / still air |")
    print("|---:|---:|---:|:---:|---:|---:|---:|---:|")
    ratios = []
    for speed, direction, result, wall, cpu in rows:
        ok = "yes" if result.success and result.safe else f"no ({result.status.value})"
        ratios.append(cpu / ref)
        print(f"| {speed:g} | {direction} | {result.T_s:.3f} | {ok} | {result.iterations} | {cpu * 1e3:.1f} "
              f"| {wall * 1e3:.1f} | {cpu / ref:.2f} |")
    certified = sum(r[2].success and r[2].safe for r in rows)
    print(f"\n{certified} of {len(rows)} plans certified; CPU ratio to still air: median "
          f"{statistics.median(ratios):.2f}, largest {max(ratios):.2f} (target <= {TARGET_RATIO:g}).\n")

    print(f"## Part 2: the still-air plan (T = {still.T_s:.3f} s) checked in a {args.check_speed:g} m/s wind\n")
    print("Limits broken on the dense grid (2001 samples per UAV), air-relative; the worst value "
          "over the fleet, its excess over the limit, the UAV and the time.\n")
    print("| toward (deg) | limit | worst | limit value | excess | uav | t (s) |")
    print("|---:|---|---:|---:|---:|---|---:|")
    for direction in DIRECTIONS_DEG:
        problem = base.with_changes(wind_mps=wind_of(args.check_speed, direction))
        report = verify(problem, still.T_s, still.control_points)
        broken = [c for c in report.constraints if c.violation > 0.0]
        if not broken:
            print(f"| {direction} | none | | | | | |")
        for c in broken:
            value, limit, excess, unit = c.worst_value, c.limit, c.violation, c.unit
            if unit == "rad":
                value, limit, excess, unit = (math.degrees(value), math.degrees(limit), math.degrees(excess), "deg")
            print(f"| {direction} | {c.name} | {value:.3f} {unit} | {limit:.3f} {unit} | {excess:.3f} {unit} "
                  f"| {c.uav_id} | {c.t_s:.1f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
