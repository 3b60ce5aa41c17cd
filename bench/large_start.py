#!/usr/bin/env python3
"""The start of a large fleet: the offset start against the spread start, in one run.

Per problem and start (``SolverOptions.large_fleet_initial_guess``): T, certified, the
solve's iterations and rounds, its CPU (``time.process_time``) and wall time, the start's
own CPU and T0, and which attempt answered. Problems: the circles of ``bench/scaling.py``
(``circle(n)``, every path through the centre) for N in ``--n``, and ``--random`` seeded
random fleets (``--random-n`` UAVs, starts and goals drawn on a ``--square-km`` square,
every start and every goal at least ``MIN_SPACING_M`` from the others, altitudes 2.5-3.5 km,
level at 25 m/s along the start-to-goal line): no symmetry for a start to lean on.

Usage: ``python bench/large_start.py [--n 24 32 50] [--random 3] [--random-n 30]
[--budget-s 300] [--starts offset spread] [--json out.json]``.
"""
from __future__ import annotations

import argparse
import json
import math
import time

from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.guess import initial_guess
from bcbs_ros.core.problem import Problem, UavSpec
from bcbs_ros.core.solver import SolverOptions, solve

import numpy as np  # noqa: E402  (after bcbs_ros: it sets one BLAS thread before numpy loads)

from scaling import circle  # noqa: E402  (bench/ is on sys.path when run as a script)

#: Closest spacing of the random fleets' starts, and of their goals, m.
MIN_SPACING_M = 300.0


def random_fleet(n_uavs: int, seed: int, square_m: float) -> Problem:
    """``n_uavs`` UAVs with seeded random starts and goals on a square of side ``square_m``."""
    rng = np.random.default_rng(seed)

    def points():
        out = []
        while len(out) < n_uavs:
            p = rng.uniform(0.0, square_m, 2)
            if all(np.hypot(*(p - q)) >= MIN_SPACING_M for q in out):
                out.append(p)
        return np.array(out)

    starts, goals = points(), points()
    uavs = []
    for k in range(n_uavs):
        z0, z1 = rng.uniform(2500.0, 3500.0, 2)
        heading = math.atan2(*(goals[k] - starts[k])[::-1])
        uavs.append(UavSpec(id=f"uav{k + 1}",
                            start=BoundaryState((*starts[k], z0), 25.0, 0.0, heading),
                            goal=BoundaryState((*goals[k], z1), 25.0, 0.0, heading)))
    return Problem(uavs=tuple(uavs))


def run(problem: Problem, start: str, budget_s: float) -> dict:
    """One solve of ``problem`` with ``start`` for large fleets, and the start alone."""
    c0 = time.process_time()
    T0, _ = initial_guess(problem, method=start)
    start_cpu = time.process_time() - c0
    options = SolverOptions(large_fleet_initial_guess=start)
    t0, c0 = time.perf_counter(), time.process_time()
    res = solve(problem, budget_s=budget_s, options=options)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    sep = res.report.separation if res.report is not None else None
    return {"start": start, "T0_s": T0, "start_cpu_s": start_cpu, "status": res.status.value,
            "T_s": res.T_s, "certified": None if sep is None else sep.status,
            "iterations": res.iterations, "rounds": res.rounds, "restarts": res.stats.restarts,
            "cpu_s": cpu, "wall_s": wall, "message": res.message}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="*", default=[24, 32, 50])
    ap.add_argument("--random", type=int, default=0, help="seeded random fleets (seeds 0 ..)")
    ap.add_argument("--random-n", type=int, default=30)
    ap.add_argument("--square-km", type=float, default=10.0)
    ap.add_argument("--starts", nargs="+", default=["offset", "spread"])
    ap.add_argument("--budget-s", type=float, default=300.0)
    ap.add_argument("--json")
    args = ap.parse_args(argv)
    problems = [(f"circle N = {n}", circle(n)) for n in args.n]
    problems += [(f"random N = {args.random_n} seed {s}", random_fleet(args.random_n, s, 1e3 * args.square_km))
                 for s in range(args.random)]
    rows = []
    print("| problem | start | T0 (s) | start CPU (s) | T (s) | certified | iterations | rounds | restarts "
          "| CPU (s) | wall (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, problem in problems:
        for start in args.starts:
            r = {"problem": name, **run(problem, start, args.budget_s)}
            rows.append(r)
            print(f"| {name} | {start} | {r['T0_s']:.2f} | {r['start_cpu_s']:.3f} | {r['T_s']:.3f} ({r['status']}) "
                  f"| {r['certified']} | {r['iterations']} | {r['rounds']} | {r['restarts']} | {r['cpu_s']:.2f} "
                  f"| {r['wall_s']:.2f} |", flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
