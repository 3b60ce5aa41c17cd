#!/usr/bin/env python3
"""Solve times on Ubuntu 24.04's Python stack beside this environment's, in one run.

A ROS 2 Jazzy install on Noble brings Python 3.12, numpy 1.26.4 and SciPy 1.11.4;
the project's own venv has newer releases. This script solves the same problems under
both interpreters, alternating them problem by problem so that the machine's load falls
on both alike, and prints per problem T and iterations of each (they must agree: the
same algorithm) and the ratio of the median CPU times, Noble over this one.

The Noble interpreter is the venv that ``scripts/test-noble`` creates (``.venv-noble``;
``--noble-python`` names another). Each measurement is a child process of that
interpreter running this file with ``--child``, which prints one JSON line.

Run: python bench/noble_stack.py [--runs 7] [--rounds 2] [--docs]
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

import docs_page  # bench/ is on sys.path when run as a script

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS_PAGE = "docs/bench/noble_stack.md"
#: Problems of bench/bench_solver.py: the default degree, a higher one, a fleet, quality mode.
PROBLEMS = ("case1 n=6 m=100", "case1 n=10", "circle N=10", "case1 n=16 interior")


def _problem(name):
    """(problem, options) of ``name``, from bench_solver's list."""
    import bench_solver  # bench/ is on sys.path
    for label, problem, options in bench_solver.problems(quick=False):
        if label == name:
            return problem, options
    raise SystemExit(f"unknown problem {name!r}; one of {PROBLEMS}")


def child(name: str, runs: int) -> None:
    """Solve ``name`` once to warm up, then ``runs`` times; print one JSON line."""
    import numpy
    import scipy
    from bcbs_ros.core.solver import solve

    problem, options = _problem(name)
    solve(problem, options=options)
    cpus, walls = [], []
    for _ in range(runs):
        c0 = time.process_time()
        r = solve(problem, options=options)
        cpus.append(time.process_time() - c0)
        walls.append(r.solve_time_s)
    print(json.dumps({"python": sys.version.split()[0], "numpy": numpy.__version__, "scipy": scipy.__version__,
                      "T_s": r.T_s, "iterations": r.iterations, "safe": bool(r.success),
                      "cpu_ms": statistics.median(cpus) * 1e3, "wall_ms": statistics.median(walls) * 1e3}))


def measure(python: str, name: str, runs: int) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
               OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.run([python, __file__, "--child", name, "--runs", str(runs)], env=env,
                          capture_output=True, text=True, timeout=1800, cwd=ROOT)
    if proc.returncode != 0:
        raise SystemExit(f"{python} failed on {name!r}:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def table(args) -> int:
    envs = {"this": sys.executable, "noble": args.noble_python}
    results = {name: {"this": [], "noble": []} for name in PROBLEMS}
    for _ in range(args.rounds):
        for name in PROBLEMS:
            for env in ("noble", "this") if len(results[name]["this"]) % 2 else ("this", "noble"):
                results[name][env].append(measure(envs[env], name, args.runs))
    first = {env: results[PROBLEMS[0]][env][0] for env in envs}
    print(f"This environment: Python {first['this']['python']}, numpy {first['this']['numpy']}, "
          f"SciPy {first['this']['scipy']}. Noble: Python {first['noble']['python']}, numpy "
          f"{first['noble']['numpy']}, SciPy {first['noble']['scipy']}. {args.runs} timed solves per "
          f"measurement after a warm-up, {args.rounds} measurements per environment and problem, "
          "alternating; times are medians, verification included.\n")
    print("| problem | T this (s) | T noble (s) | iterations this / noble | CPU this (ms) | CPU noble (ms) "
          "| noble / this |")
    print("|---|---|---|---|---|---|---|")
    worst = 0.0
    bad = False
    for name in PROBLEMS:
        a, b = results[name]["this"], results[name]["noble"]
        cpu_a = statistics.median(m["cpu_ms"] for m in a)
        cpu_b = statistics.median(m["cpu_ms"] for m in b)
        ratio = cpu_b / cpu_a
        worst = max(worst, ratio)
        bad |= not (a[-1]["safe"] and b[-1]["safe"])
        print(f"| {name} | {a[-1]['T_s']:.3f} | {b[-1]['T_s']:.3f} | {a[-1]['iterations']} / "
              f"{b[-1]['iterations']} | {cpu_a:.1f} | {cpu_b:.1f} | {ratio:.2f} |", flush=True)
    print(f"\nLargest ratio: {worst:.2f} (the Noble-stack target: at most 1.5).")
    return 1 if bad else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="timed solves per measurement (after one warm-up)")
    ap.add_argument("--rounds", type=int, default=2, help="measurements per environment and problem")
    ap.add_argument("--noble-python", default=str(ROOT / ".venv-noble" / "bin" / "python"),
                    help="interpreter of the Noble stack (default: the venv of scripts/test-noble)")
    ap.add_argument("--child", metavar="PROBLEM", help=argparse.SUPPRESS)
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    if args.child:
        child(args.child, args.runs)
        return 0
    if not pathlib.Path(args.noble_python).exists():
        raise SystemExit(f"{args.noble_python} not found: run `bash scripts/test-noble` once to create it")
    with docs_page.record(args.docs, "Solve times on Ubuntu 24.04's Python stack", script=__file__, argv=argv):
        return table(args)


if __name__ == "__main__":
    sys.exit(main())
