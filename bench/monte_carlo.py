#!/usr/bin/env python3
"""Monte Carlo over perturbed start states (the paper's Fig. 4), seeded.

Case 1 (Table 1, E_d = 300 m) with each UAV's start state perturbed independently;
goals unchanged. The distribution (the paper does not give one; this is ours):

- start position: + N(0, ``--sigma-xy`` m) on x and y, + N(0, ``--sigma-z`` m) on z;
- start speed: U(``--speed-lo``, ``--speed-hi``) m/s;
- start heading: + N(0, ``--sigma-heading`` deg); start flight-path angle:
  N(0, ``--sigma-gamma`` deg) clipped to the vehicle's limits.

Draws use ``numpy.random.default_rng(--seed)`` (default 12345), so a run is repeatable.
Per run: BCBS :func:`bcbs_ros.core.solver.solve` (status, certified separation, T, wall
time); for the first ``--baseline-runs`` runs also the collocation baseline seeded with
the BCBS plan, for Delta/GPM. Prints success and certified-safe rates and the
distributions (percentiles) of T, solve time and Delta; ``--plot`` writes histograms.

Usage: ``python bench/monte_carlo.py [--runs 100] [--baseline-runs 10] [--degree 16]
[--optimizer interior] [--plot mc.png] [--docs [PAGE]]``; ``--docs`` alone writes
docs/bench/monte_carlo.md with docs/reproduction/monte_carlo.png (with ``--optimizer interior``:
docs/bench/monte_carlo_interior.md and monte_carlo_interior.png).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import replace

from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import SolverOptions, solve

import numpy as np  # noqa: E402  (after bcbs_ros: it sets one BLAS thread before numpy loads)

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/monte_carlo.md"
DOCS_PLOT = "docs/reproduction/monte_carlo.png"  # the figure a --docs run draws when --plot is not given
#: --docs alone with --optimizer interior: quality mode's page and figure beside the default's.
DOCS_PAGE_INTERIOR = "docs/bench/monte_carlo_interior.md"
DOCS_PLOT_INTERIOR = "docs/reproduction/monte_carlo_interior.png"


def perturbed(problem, rng, args):
    """``problem`` with every start state perturbed as the module docstring says."""
    uavs = []
    for u in problem.uavs:
        s, veh = u.start, u.vehicle
        pos = np.array(s.position) + rng.normal(0.0, [args.sigma_xy, args.sigma_xy, args.sigma_z])
        gamma = float(np.clip(rng.normal(0.0, math.radians(args.sigma_gamma)),
                              veh.gamma_min_rad, veh.gamma_max_rad))
        start = BoundaryState(tuple(pos), float(rng.uniform(args.speed_lo, args.speed_hi)), gamma,
                              s.heading_rad + rng.normal(0.0, math.radians(args.sigma_heading)))
        uavs.append(replace(u, start=start))
    return replace(problem, uavs=tuple(uavs))


def percentiles(values):
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return "-"
    p = np.percentile(v, [0, 5, 50, 95, 100])
    return " / ".join(f"{x:.4g}" for x in p)


def plot(path, T, times, deltas):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 3 if deltas else 2
    fig, axes = plt.subplots(1, n, figsize=(4.2 * n, 3.4))
    axes[0].hist(T, bins=20, color="tab:blue")
    axes[0].set_xlabel("flight time T (s)")
    axes[0].set_ylabel("runs")
    axes[1].hist(np.asarray(times) * 1e3, bins=20, color="tab:orange")
    axes[1].set_xlabel("BCBS solve time, CPU (ms)")
    if deltas:
        axes[2].hist(deltas, bins=10, color="tab:green")
        axes[2].set_xlabel("Δ/GPM (%)")
    fig.suptitle(f"BCBS Monte Carlo, {len(T)} runs (case 1, perturbed starts)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, help="perturbed missions solved (default 100)")
    ap.add_argument("--seed", type=int, default=12345, help="seed of numpy's default_rng (default 12345)")
    ap.add_argument("--scenario", default="case1", help="packaged scenario name or YAML file (default case1)")
    ap.add_argument("--sigma-xy", type=float, default=100.0, help="std of the horizontal start offset, m")
    ap.add_argument("--sigma-z", type=float, default=50.0, help="std of the altitude offset, m")
    ap.add_argument("--speed-lo", type=float, default=22.0, help="start speed drawn uniform from here, m/s")
    ap.add_argument("--speed-hi", type=float, default=28.0, help="... to here, m/s")
    ap.add_argument("--sigma-heading", type=float, default=10.0, help="std of the start heading offset, deg")
    ap.add_argument("--sigma-gamma", type=float, default=3.0, help="std of the start flight-path angle, deg")
    ap.add_argument("--degree", type=int, help="Bezier degree of every axis (default: the scenario's)")
    ap.add_argument("--optimizer", default="slsqp",
                    help="SolverOptions.optimizer: slsqp (default) or interior (quality mode)")
    ap.add_argument("--baseline-runs", type=int, default=10,
                    help="also solve the first runs with the collocation baseline (needs casadi)")
    ap.add_argument("--baseline-nodes", type=int, default=50, help="collocation roots of the baseline (default 50)")
    ap.add_argument("--plot", help="write histograms to this PNG")
    ap.add_argument("--json", help="write every run to this file")
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    default_plot = DOCS_PLOT
    if args.docs == DOCS_PAGE and args.optimizer == "interior":
        args.docs, default_plot = DOCS_PAGE_INTERIOR, DOCS_PLOT_INTERIOR
    return docs_page.run_with_page(args, run, title="Monte Carlo over perturbed case-1 starts",
                                   script=__file__, argv=argv, extras=("CasADi",), plot=default_plot,
                                   caption="histograms of T, solve time and the gap to the baseline")


def run(args):
    """The run itself, printing its tables to stdout."""

    base = load_scenario(args.scenario)
    if args.degree is not None:
        base = base.with_changes(degree=args.degree)
    options = SolverOptions(optimizer=args.optimizer)
    rng = np.random.default_rng(args.seed)
    solve(base, options=options)  # warm-up: imports and cached bases are not part of any run's time
    runs = []
    for k in range(args.runs):
        problem = perturbed(base, rng, args)
        t0, c0 = time.perf_counter(), time.process_time()
        res = solve(problem, options=options)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        sep = res.report.separation if res.report is not None else None
        run = {"run": k, "status": res.status.value, "success": res.success, "safe": res.safe,
               "certificate": None if sep is None else sep.status,
               "min_sep_lower_m": None if sep is None else sep.min_lower_bound_m,
               "T_s": res.T_s, "time_s": wall, "cpu_s": cpu, "iterations": res.iterations, "message": res.message}
        if k < args.baseline_runs and res.success:
            from bcbs_ros.baseline import solve_collocation
            g = solve_collocation(problem, nodes=args.baseline_nodes, seed=res)
            run.update(gpm_status=g.status.value, gpm_T_s=g.T_s, gpm_time_s=g.solve_time_s,
                       gpm_cpu_s=g.stats.cpu_s,
                       gpm_dense_min_sep_m=g.report.dense_min_separation_m,
                       delta_pct=100.0 * (res.T_s - g.T_s) / g.T_s if g.status.solved else None)
        runs.append(run)
        print(f"run {k:3d}: {run['status']:>15s} T = {res.T_s:8.3f} s  {wall * 1e3:7.1f} ms"
              + (f"  GPM {run['gpm_T_s']:.3f} s ({run['delta_pct']:+.2f} %)" if "gpm_T_s" in run else ""),
              file=sys.stderr, flush=True)

    ok = [r for r in runs if r["success"]]
    safe = [r for r in runs if r["success"] and r["safe"] and r["certificate"] == "certified"]
    T = [r["T_s"] for r in ok]
    times = [r["time_s"] for r in runs]
    deltas = [r["delta_pct"] for r in runs if r.get("delta_pct") is not None]
    degrees = sorted({max(u.degree) for u in base.uavs})
    print(f"\n### Monte Carlo: {args.runs} runs of {args.scenario}, degree {'/'.join(map(str, degrees))}, "
          f"optimizer {args.optimizer}, seed {args.seed}\n")
    print(f"Perturbation: position N(0, {args.sigma_xy:g} m) x/y, N(0, {args.sigma_z:g} m) z; "
          f"speed U({args.speed_lo:g}, {args.speed_hi:g}) m/s; heading N(0, {args.sigma_heading:g} deg); "
          f"flight-path angle N(0, {args.sigma_gamma:g} deg).\n")
    print("| figure | value |")
    print("|---|---|")
    print(f"| success (converged and verified) | {len(ok)} / {len(runs)} |")
    print(f"| certified-safe successes | {len(safe)} / {len(runs)} |")
    print(f"| T (s): min / p5 / median / p95 / max | {percentiles(T)} |")
    print(f"| solve time, wall (ms): min / p5 / median / p95 / max | {percentiles(np.asarray(times) * 1e3)} |")
    cpus = np.asarray([r["cpu_s"] for r in runs]) * 1e3
    print(f"| solve time, CPU (ms): min / p5 / median / p95 / max | {percentiles(cpus)} |")
    print(f"| iterations: min / p5 / median / p95 / max | {percentiles([r['iterations'] for r in runs])} |")
    if deltas:
        print(f"| Δ/GPM (%), {len(deltas)} runs: min / p5 / median / p95 / max | {percentiles(deltas)} |")
        gt = [r["gpm_time_s"] for r in runs if "gpm_time_s" in r]
        print(f"| GPM IPOPT time, wall (s), {len(gt)} runs: min / p5 / median / p95 / max | {percentiles(gt)} |")
        gc = [r["gpm_cpu_s"] for r in runs if "gpm_cpu_s" in r]
        print(f"| GPM IPOPT time, CPU (s), {len(gc)} runs: min / p5 / median / p95 / max | {percentiles(gc)} |")
    failed = [r for r in runs if not (r["success"] and r["safe"])]
    for r in failed:
        print(f"\nrun {r['run']}: {r['status']}: {r['message']}")
    if args.plot:
        plot(args.plot, T, [r["cpu_s"] for r in runs], deltas)
        print(f"\nplot: {args.plot}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(runs, fh, indent=1)


if __name__ == "__main__":
    main()
