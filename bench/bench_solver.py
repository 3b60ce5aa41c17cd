#!/usr/bin/env python3
"""Solver benchmark: median solve time over repeated runs after a warm-up.

Prints a markdown table, per problem: T (s), SLSQP iterations, rounds, median and min wall time of the
whole solve *including verification* (dense check + separation certificate), median
CPU time of this process, and whether the plan is certified safe.

Problems: paper case 1 (n = 6, m = 100, E_d = 300 m); Table 4 degrees n = 6, 10, 16, 20;
n = 16 and 20 with the interior-point optimizer (quality mode); N = 3, 6, 10 UAVs on the 3 km circle (bcbs_ros.core.scenario.circle_problem);
case 1 replanned from 13 s into its plan, goals kept and two goals swapped.

Run: python bench/bench_solver.py [--runs 7] [--quick] [--only case1,c10] [--profile]
[--docs [PAGE]] (``--docs``: also write the run as docs/bench/solver.md, or PAGE;
``--profile``: after each problem, where one more solve's time goes, by stage: cProfile
cumulative times, which the profiler inflates, as in bench/scaling.py.)
One thread: bcbs_ros sets OPENBLAS_NUM_THREADS=1 unless the caller set it.
"""
import argparse
import statistics
import sys
import time

import bcbs_ros  # noqa: F401  (sets the BLAS thread default before numpy loads)
from bcbs_ros.core.scenario import circle_problem, load_scenario
from bcbs_ros.core.solver import SolverOptions, solve

import docs_page  # bench/ is on sys.path when run as a script

DOCS_PAGE = "docs/bench/solver.md"

DEFAULT = SolverOptions()
INTERIOR = SolverOptions(optimizer="interior")


def problems(quick: bool):
    """(name, problem, options) in table order."""
    case1 = load_scenario("case1")
    yield "case1 n=6 m=100", case1, DEFAULT
    # The start that measured best (default) against the paper's Eq. (21)-(24).
    yield "case1 paper start", case1, SolverOptions(initial_guess="paper", fallback_guesses=())
    for n in (10, 16, 20):
        if quick and n > 10:
            continue
        yield f"case1 n={n}", case1.with_changes(degree=n), DEFAULT
    # Quality mode: the interior-point optimizer at the degrees where SLSQP creeps.
    for n in (16, 20):
        if not quick:
            yield f"case1 n={n} interior", case1.with_changes(degree=n), INTERIOR
    for N in (3, 6, 10):
        yield f"circle N={N}", circle_problem(N), DEFAULT
    # Mid-flight replans of case 1, from where its plan has the UAVs 13 s in: the same goals,
    # and uav2's and uav3's goals swapped (the offset start then cuts across the headings).
    for swap in (False, True):
        yield f"case1 at 13 s, goals {'swapped' if swap else 'kept'}", _mid_flight(case1, 13.0, swap), DEFAULT


def _mid_flight(problem, t_s: float, swap: bool):
    """``problem`` restarted where its own plan has every UAV at ``t_s`` (s); with ``swap``
    uav2 and uav3 trade goals."""
    from dataclasses import replace

    from bcbs_ros.core import BoundaryState
    from bcbs_ros.core.solver import solve
    from bcbs_ros.core.trajectory import BezierTrajectory
    plan = solve(problem)
    goals = [u.goal for u in problem.uavs]
    if swap:
        goals[1], goals[2] = goals[2], goals[1]
    uavs = []
    for u, P, goal in zip(problem.uavs, plan.control_points, goals):
        p, v, _ = BezierTrajectory(P, plan.T_s).sample(t_s)
        uavs.append(replace(u, start=BoundaryState.from_position_velocity(p[0], v[0]), goal=goal))
    return replace(problem, uavs=tuple(uavs))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="timed runs per problem (after one warm-up)")
    ap.add_argument("--quick", action="store_true", help="skip n = 16 and 20")
    ap.add_argument("--only", default="", help="comma-separated substrings of problem names")
    ap.add_argument("--profile", action="store_true", help="print one profiled solve's stages per problem")
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    with docs_page.record(args.docs, "Solver benchmark", script=__file__, argv=argv):
        worst = table(args)
    return 1 if worst else 0


def table(args) -> bool:
    """Solve every problem asked for and print its row; True if any plan was not safe."""
    print(f"{args.runs} timed runs per problem after one warm-up; every time includes the verification "
          "(dense check on 2 001 tau per UAV and the separation certificate). Wall time is what the "
          "targets count; the CPU time of this process is the figure that carries over to another "
          "machine or another load.\n")
    print("| problem | T (s) | iterations | rounds | median wall (ms) | min wall (ms) | median CPU (ms) "
          "| certified min separation (m) | safe |")
    print("|---|---|---|---|---|---|---|---|---|")
    worst = False
    for name, problem, options in problems(args.quick):
        if args.only and not any(s in name for s in args.only.split(",")):
            continue
        solve(problem, options=options)  # warm-up: imports, caches
        walls, cpus = [], []
        for _ in range(args.runs):
            c0 = time.process_time()
            r = solve(problem, options=options)
            cpus.append(time.process_time() - c0)
            walls.append(r.solve_time_s)
        sep = r.report.separation.min_lower_bound_m if r.report else float("nan")
        print(f"| {name} | {r.T_s:.3f} | {r.iterations} | {r.rounds} | {statistics.median(walls) * 1e3:.1f} "
              f"| {min(walls) * 1e3:.1f} | {statistics.median(cpus) * 1e3:.1f} | {sep:.2f} "
              f"| {'yes' if r.success else 'NO: ' + r.message} |", flush=True)
        worst |= not r.success
        if args.profile:
            from scaling import profile_bcbs  # bench/ is on sys.path when run as a script

            total, _, stages = profile_bcbs(problem, options=options)
            print(f"\n{name}, one profiled solve {total * 1e3:.1f} ms: "
                  + "; ".join(f"{stage} {t * 1e3:.1f} ms ({pct:.0f} %)" for stage, t, pct in stages) + "\n",
                  flush=True)
    return worst


if __name__ == "__main__":
    sys.exit(main())
