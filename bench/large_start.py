#!/usr/bin/env python3
"""The start of a large fleet: the offset start against the layered start, in one run.

Per problem and start (``SolverOptions.large_fleet_initial_guess``): T, certified, the
solve's iterations and rounds, its CPU (``time.process_time``) and wall time, the start's
own CPU and T0, and the restarts (attempts after the first). Problems: the circles of
``bench/scaling.py`` (``circle(n)``, every path through the centre) for N in ``--n``, and
``--random`` seeded random fleets
(:func:`bcbs_ros.core.random_fleet.random_fleet_problem`, ``--random-n`` UAVs starting on
a ``--square-km`` square, 300 m apart, trips of 5-6 km toward the square's centre give or
take 60 degrees): no symmetry for a start to lean on.

Usage: ``python bench/large_start.py [--n 24 32 50] [--random 3] [--random-n 30]
[--budget-s 300] [--starts offset layered] [--json out.json] [--docs [PAGE]]``; ``--docs``
alone writes docs/bench/large_start.md. Every N is at least ``large_fleet_uavs``: below
it the option is not used, and a bad N or start is refused naming the flag and value.
"""
from __future__ import annotations

import argparse
import json
import time

from bcbs_ros.core.guess import START_METHODS, initial_guess
from bcbs_ros.core.problem import Problem
from bcbs_ros.core.random_fleet import random_fleet_problem
from bcbs_ros.core.solver import SolverOptions, solve

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)
from scaling import circle  # noqa: E402

DOCS_PAGE = "docs/bench/large_start.md"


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
    ap.add_argument("--starts", nargs="+", default=["offset", "layered"])
    ap.add_argument("--budget-s", type=float, default=300.0)
    ap.add_argument("--json")
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    least = SolverOptions().large_fleet_uavs
    # Below large_fleet_uavs the option is not used: every row would be the offset start.
    for flag, n in [("--n", n) for n in args.n] + ([("--random-n", args.random_n)] if args.random else []):
        if n < least:
            ap.error(f"{flag} {n}: must be >= large_fleet_uavs ({least}), below it "
                     "large_fleet_initial_guess is not used")
    for start in args.starts:
        if start not in START_METHODS:
            ap.error(f"--starts {start!r}: must be one of {', '.join(START_METHODS)}")
    return docs_page.run_with_page(args, _run, title="The start of a large fleet: offset and layered",
                                   script=__file__, argv=argv)


def _run(args) -> int:
    """Solve every problem from every start and print the table."""
    problems = [(f"circle N = {n}", circle(n)) for n in args.n]
    problems += [(f"random N = {args.random_n} seed {s}", random_fleet_problem(args.random_n, seed=s, square_m=1e3 * args.square_km))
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
