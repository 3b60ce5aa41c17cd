#!/usr/bin/env python3
"""Time on target on case 1: solves at a fixed T against the min-time solve, in one run.

Per round, in turn: the min-time solve, then T fixed to each target (200, 220, 250 s by
default); each round alternates the order so that the machine's load falls on all alike.
Printed per problem: T reached and its distance to the target, safe, iterations, the
median CPU time and its ratio to the min-time solve's, and the control effort
E = (1 / (N g^2)) sum_i int |p''_i(t)|^2 dt of the plan (core/objective.py). Then the
refusal below the minimum (180 s by default): its status, the feasible range found and
its CPU time against the min-time solve's.

Run: python bench/time_on_target.py [--rounds 5] [--targets 200 220 250] [--below 180] [--docs]
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

# One BLAS thread: CPU time then measures this process's work, not a thread pool's.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/time_on_target.md"


def effort(problem, result) -> float:
    """E of ``result``'s curves, g^2 s (the fixed-T objective, evaluated the same way for
    the min-time plan)."""
    from bcbs_ros.core.objective import EFFORT_G_MPS2, effort_matrix
    T, total = result.T_s, 0.0
    for P in result.control_points:
        Q = effort_matrix(P.shape[0] - 1)
        total += sum(float(P[:, a] @ Q @ P[:, a]) for a in range(3))
    return total / (len(problem.uavs) * T**3 * EFFORT_G_MPS2**2)


def _timed(problem):
    from bcbs_ros.core.solver import solve
    c0 = time.process_time()
    result = solve(problem)
    return result, time.process_time() - c0


def run(args) -> int:
    from dataclasses import replace

    from bcbs_ros.core.scenario import load_scenario
    base = load_scenario("case1")
    labels = ["min time"] + [f"T = {t:g} s" for t in args.targets]
    problems = [base] + [replace(base, arrival_time_s=float(t)) for t in args.targets]
    cpu = {k: [] for k in labels}
    last = {}
    for problem in problems:  # warm-up: first calls of every path
        _timed(problem)
    for r in range(args.rounds):
        order = list(zip(labels, problems))
        for label, problem in (order if r % 2 == 0 else order[::-1]):
            result, c = _timed(problem)
            cpu[label].append(c)
            last[label] = (problem, result)
    ref = statistics.median(cpu["min time"])
    print(f"case 1, degree 6, {args.rounds} rounds; CPU time of the solve (process time, one BLAS thread)\n")
    print("| problem | T (s) | abs(T - target) (s) | safe | iterations | median CPU (ms) | CPU / min time | effort E (g^2 s) |")
    print("|---|---|---|---|---|---|---|---|")
    ok = True
    for label in labels:
        problem, result = last[label]
        target = problem.arrival_time_s
        gap = "" if target is None else f"{abs(result.T_s - target):.1e}"
        med = statistics.median(cpu[label])
        ok &= result.success and (target is None or abs(result.T_s - target) <= 1e-9)
        print(f"| {label} | {result.T_s:.3f} | {gap} | {'yes' if result.success else 'no'} | {result.iterations} "
              f"| {med * 1e3:.1f} | {med / ref:.2f} | {effort(problem, result):.4f} |")
    below, cpus = None, []
    for _ in range(max(1, args.rounds // 2)):
        below, c = _timed(replace(base, arrival_time_s=float(args.below)))
        cpus.append(c)
    lo, hi = below.feasible_range_s if below.feasible_range_s is not None else (float("nan"),) * 2
    med = statistics.median(cpus)
    print(f"\nBelow the minimum, T = {args.below:g} s ({len(cpus)} runs): status `{below.status.value}`, "
          f"feasible range found [{lo:.3f}, {hi:.3f}] s, median CPU {med * 1e3:.1f} ms "
          f"({med / ref:.1f} x the min-time solve: the failed fixed-T solve, then the min-T and max-T solves).\n")
    print(f"Message: {below.message}")
    ok &= below.status.value == "arrival_time_infeasible"
    return 0 if ok else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5, help="rounds of the interleaved solves (default 5)")
    parser.add_argument("--targets", type=float, nargs="+", default=[200.0, 220.0, 250.0], metavar="S",
                        help="fixed T values, s (default 200 220 250)")
    parser.add_argument("--below", type=float, default=180.0, metavar="S",
                        help="a T below the minimum, s, for the refusal (default 180)")
    return docs_page.parse_and_run(parser, run, page=DOCS_PAGE,
                                   title="Time on target: fixed-T solves against the min-time solve",
                                   script=__file__, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
