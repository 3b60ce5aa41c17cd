#!/usr/bin/env python3
"""The paper's Table 3 (cases 1, 5-13) and Table 4 (degree 6, 10, 16, 20), side by side.

For every case: the paper's figures, our BCBS (:func:`bcbs_ros.core.solver.solve`) and our
Gauss pseudospectral baseline (:mod:`bcbs_ros.baseline.collocation`, 50 LG roots, seeded
with the BCBS plan as in the paper), measured here in one process.

- ``GPM`` is the paper's transcription: separation at the 50 roots only. Its dense
  minimum separation shows how much it gains by passing between roots.
- ``GPM+`` (``--no-refine`` turns it off) is the same solver with separation points added
  where the dense check finds a violation, re-solved until the dense separation holds:
  the reference optimum of a plan that is actually separated.

The seeded baseline warm-starts IPOPT (``WARM_START_IPOPT_OPTIONS``), as an IPOPT user
given a nearly optimal point would. Two more baseline timings put that in context
(``--no-alternatives`` skips them): the same seed with IPOPT's defaults (without the warm
start IPOPT spends several times the iterations), and the GPM from a straight line, the start of a user who has no BCBS plan. The time ratio is given
against the seeded GPM (the paper's protocol) and against the fastest of the three that
reached the best T.

Times are medians over ``--repeats`` runs after a warm-up, wall clock and process CPU
time (BCBS: the whole ``solve`` call including verification; baseline: the IPOPT call,
plus its graph/solver construction reported apart). On a machine shared with other work
the wall time inflates and the CPU time does not, so the time ratio is taken on CPU time.
Delta/GPM = (T_BCBS - T_GPM) / T_GPM.

Usage: ``python bench/reproduce_paper.py [--cases case1 case5 ...] [--repeats 5]
[--baseline-repeats 3] [--degrees 6 10 16 20] [--json out.json] [--plot sep.png] [--docs [PAGE]]``;
``--docs`` alone writes docs/bench/reproduction.md, with the plot as
docs/reproduction/separation_case1.png unless ``--plot`` names another file.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from bcbs_ros.baseline import BaselineStatus, solve_collocation, solve_collocation_refined
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import solve
from bcbs_ros.core.verify import VERIFY_RTOL

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/reproduction.md"
DOCS_PLOT = "docs/reproduction/separation_case1.png"  # the figure a --docs run draws when --plot is not given

#: Paper Table 3: case -> (changed parameter, value, T Bezier s, T GPM s, Delta/GPM %,
#: time Bezier s, time GPM s, Bezier/GPM time %). MATLAB on an i7-10710U (ERRATA item 12).
PAPER_TABLE3 = {
    "case1": ("original", "-", 197.8359, 191.444, 3.34, 0.548, 747.857, 0.07),
    "case5": ("F_Tmax (N)", "6", 246.2240, 236.309, 4.20, 0.432, 974.221, 0.04),
    "case6": ("v_i (m/s)", "18", 211.8294, 200.381, 5.71, 0.323, 1165.951, 0.03),
    "case7": ("v_i (m/s)", "22", 201.0632, 195.375, 2.91, 0.272, 1221.367, 0.02),
    "case8": ("v_i (m/s)", "28", 196.2861, 192.183, 2.14, 0.729, 1057.931, 0.07),
    "case9": ("v_i (m/s)", "32", 233.2417, 232.118, 0.48, 0.275, 106.748, 0.26),
    "case10": ("v_max (m/s)", "28", 222.1560, 218.526, 1.66, 0.880, 628.799, 0.14),
    "case11": ("v_max (m/s)", "30", 208.9886, 203.710, 2.59, 0.290, 1419.212, 0.02),
    "case12": ("v_max (m/s)", "34", 178.4852, 171.514, 4.06, 0.409, 985.204, 0.04),
    "case13": ("v_max (m/s)", "40", 160.7717, 154.785, 3.87, 0.276, 1356.190, 0.02),
}
#: Paper Table 4 (case 1): degree -> (calculation time s, flight time s).
PAPER_TABLE4 = {6: (0.5478, 197.8359), 10: (3.8892, 193.2861), 16: (11.0066, 192.4758),
                20: (20.5503, 191.9353)}


def _median_time(fn, repeats):
    """(last result, median wall time, median process CPU time of ``fn()``, s)."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return out, statistics.median(walls), statistics.median(cpus)


def run_bcbs(problem, repeats):
    solve(problem)  # warm-up: imports, cached bases
    res, wall, cpu = _median_time(lambda: solve(problem), repeats)
    sep = res.report.separation if res.report is not None else None
    return {"status": res.status.value, "T_s": res.T_s, "time_s": wall, "cpu_s": cpu,
            "iterations": res.iterations,
            "certified_min_sep_m": None if sep is None else sep.min_lower_bound_m,
            "certificate": None if sep is None else sep.status, "result": res}


def run_baseline(problem, seed, repeats, nodes, warm_start=None, verify=True):
    runs = [solve_collocation(problem, nodes=nodes, seed=seed, warm_start=warm_start, verify=verify)
            for _ in range(repeats)]
    r = runs[-1]
    timing = {"status": r.status.value, "T_s": r.T_s, "iterations": r.iterations,
              "solve_time_s": statistics.median(x.solve_time_s for x in runs),
              "cpu_s": statistics.median(x.stats.cpu_s for x in runs),
              "setup_time_s": statistics.median(x.setup_time_s for x in runs)}
    if not verify:
        return timing
    rep = r.report
    # Violations past verify's tolerance (1e-6 of the limit, at least 1e-6 in its unit).
    violated = sorted((c for c in rep.constraints if c.margin < -VERIFY_RTOL * max(abs(c.limit), 1.0)),
                      key=lambda c: c.margin)
    worst = ", ".join(f"{c.name} {c.violation:.3g} {c.unit}" for c in violated) or "none violated"
    return {**timing, "node_min_sep_m": rep.node_min_separation_m, "dense_min_sep_m": rep.dense_min_separation_m,
            "violated_between_roots": worst,
            "end_error_m": rep.integration_end_error_m, "result": r}


def run_refined(problem, seed, nodes):
    t0 = time.perf_counter()
    r = solve_collocation_refined(problem, nodes=nodes, seed=seed)
    wall = time.perf_counter() - t0
    return {"status": r.status.value, "T_s": r.T_s, "rounds": r.stats.rounds,
            "solve_time_s": r.solve_time_s, "cpu_s": r.stats.cpu_s, "wall_s": wall,
            "dense_min_sep_m": r.report.dense_min_separation_m,
            "separation_points": r.separation_points, "result": r}


def plot_separation(path, problem, bcbs_result, gpm_result, refined_result=None):
    """Closest pair distance against t for BCBS and the baseline(s), roots marked."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from bcbs_ros.core.trajectory import BezierTrajectory

    def closest(positions):
        n = len(positions)
        return np.min([np.linalg.norm(positions[i] - positions[j], axis=1)
                       for i in range(n) for j in range(i + 1, n)], axis=0)

    fig, ax = plt.subplots(figsize=(7, 3.8))
    t = np.linspace(0.0, bcbs_result.T_s, 4000)
    bz = [BezierTrajectory(P, bcbs_result.T_s).sample(t)[0] for P in bcbs_result.control_points]
    ax.plot(t, closest(bz), label=f"BCBS n = 6 (T = {bcbs_result.T_s:.2f} s)")
    for res, style, name in ((gpm_result, "-", "GPM, separation at roots"),
                             (refined_result, "--", "GPM+, refined")):
        if res is None:
            continue
        tg = np.linspace(0.0, res.T_s, 4000)
        ax.plot(tg, closest([tr.kinematics(tg)[0] for tr in res.trajectories]), style,
                label=f"{name} (T = {res.T_s:.2f} s)")
        if res is gpm_result:
            tn = res.trajectories[0].node_times_s
            ax.plot(tn, closest([tr.kinematics(tn)[0] for tr in res.trajectories]), "k.", ms=4,
                    label="GPM at its LG roots")
    ax.axhline(problem.separation_m, color="r", lw=0.8, label="E_d")
    ax.set_xlim(70.0, 120.0)
    ax.set_ylim(0.0, 3.0 * problem.separation_m)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("closest pair distance (m)")
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def _pct(a, b):
    return 100.0 * (a - b) / b


def table3(cases, repeats, baseline_repeats, nodes, refine, out, plot_path=None, alternatives=True):
    rows = []
    for name in cases:
        problem = load_scenario(name)
        print(f"[{name}] BCBS ...", file=sys.stderr, flush=True)
        b = run_bcbs(problem, repeats)
        print(f"[{name}] baseline seeded with BCBS ...", file=sys.stderr, flush=True)
        g = run_baseline(problem, b["result"], baseline_repeats, nodes)
        alt = {}
        if alternatives:
            print(f"[{name}] baseline seeded with BCBS, IPOPT defaults; from a straight line ...",
                  file=sys.stderr, flush=True)
            alt["ipopt_defaults"] = run_baseline(problem, b["result"], baseline_repeats, nodes,
                                                 warm_start=False, verify=False)
            alt["straight_line"] = run_baseline(problem, "straight_line", baseline_repeats, nodes,
                                                verify=False)
        r = run_refined(problem, b["result"], nodes) if refine else None
        if plot_path and name == "case1":
            plot_separation(plot_path, problem, b["result"], g["result"], r and r.pop("result"))
        elif r:
            r.pop("result")
        rows.append((name, b, g, r, alt))
        out.setdefault("table3", {})[name] = {
            "bcbs": {k: v for k, v in b.items() if k != "result"},
            "gpm": {k: v for k, v in g.items() if k != "result"}, "gpm_alternatives": alt,
            "gpm_refined": r, "paper": PAPER_TABLE3[name]}

    print("\n### Table 3: flight time T (s)\n")
    print("| case | changed | value | paper BCBS | paper GPM | paper Δ/GPM | our BCBS | our GPM (roots) "
          "| our Δ/GPM | our GPM+ (separated) | Δ/GPM+ |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, b, g, r, _ in rows:
        p = PAPER_TABLE3[name]
        refined = f"{r['T_s']:.3f}" if r else "-"
        d_ref = f"{_pct(b['T_s'], r['T_s']):.2f} %" if r else "-"
        print(f"| {name[4:]} | {p[0]} | {p[1]} | {p[2]:.4f} | {p[3]:.3f} | {p[4]:.2f} % | {b['T_s']:.3f} "
              f"| {g['T_s']:.3f} | {_pct(b['T_s'], g['T_s']):.2f} % | {refined} | {d_ref} |")

    print("\n### Table 3: calculation time and separation\n")
    print("Times: wall (CPU) medians, s; ratios of CPU times (robust to other load on the machine).\n")
    print("| case | paper BCBS (s) | paper GPM (s) | paper ratio | our BCBS (s) | our GPM IPOPT (s) "
          "| GPM setup (s) | our ratio (CPU) | BCBS certified min sep (m) | GPM min sep at roots / dense (m) "
          "| GPM+ time (s), rounds |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for name, b, g, r, _ in rows:
        p = PAPER_TABLE3[name]
        ratio = 100.0 * b["cpu_s"] / g["cpu_s"]
        refined = f"{r['solve_time_s']:.1f} ({r['cpu_s']:.1f}), {r['rounds']}" if r else "-"
        print(f"| {name[4:]} | {p[5]:.3f} | {p[6]:.1f} | {p[7]:.2f} % | {b['time_s']:.3f} ({b['cpu_s']:.3f}) "
              f"| {g['solve_time_s']:.2f} ({g['cpu_s']:.2f}) "
              f"| {g['setup_time_s']:.2f} | {ratio:.2f} % | {b['certified_min_sep_m']:.1f} ({b['certificate']}) "
              f"| {g['node_min_sep_m']:.1f} / {g['dense_min_sep_m']:.1f} | {refined} |")

    if any(alt for *_, alt in rows):
        print("\n### Table 3: the baseline's time by start\n")
        print("CPU medians of the IPOPT call, s (iterations); T in s. The ratio is BCBS CPU over the "
              "fastest of the three that reached the best T (to 1e-5).\n")
        print("| case | GPM seeded, warm start | GPM seeded, IPOPT defaults | GPM from a straight line "
              "| T seeded, warm / defaults / straight | our BCBS (CPU s) | ratio to the seeded GPM "
              "| ratio to the fastest |")
        print("|---|---|---|---|---|---|---|---|")
        for name, b, g, r, alt in rows:
            if not alt:
                continue
            d, sl = alt["ipopt_defaults"], alt["straight_line"]
            # Only a run that reached the best T found counts: a spurious local solution
            # (case 12 with IPOPT's defaults, 225 s against 180 s) is no faster baseline.
            solved = [x for x in (g, d, sl) if BaselineStatus(x["status"]).solved]
            best_T = min(x["T_s"] for x in solved)
            fastest = min(x["cpu_s"] for x in solved if x["T_s"] <= best_T * (1.0 + 1e-5))
            print(f"| {name[4:]} | {g['cpu_s']:.2f} ({g['iterations']}) | {d['cpu_s']:.2f} ({d['iterations']}) "
                  f"| {sl['cpu_s']:.2f} ({sl['iterations']}) | {g['T_s']:.3f} / {d['T_s']:.3f} / {sl['T_s']:.3f} "
                  f"| {b['cpu_s']:.4f} | {100.0 * b['cpu_s'] / g['cpu_s']:.2f} % "
                  f"| {100.0 * b['cpu_s'] / fastest:.2f} % |")

    print("\n### Baseline status and checks between roots\n")
    print("| case | BCBS status | GPM status, iterations | GPM limits violated between roots (by) "
          "| GPM open-loop end error (m) |")
    print("|---|---|---|---|---|")
    for name, b, g, r, _ in rows:
        print(f"| {name[4:]} | {b['status']} | {g['status']}, {g['iterations']} | {g['violated_between_roots']} "
              f"| {g['end_error_m']:.1f} |")
    return rows


def table4(degrees, repeats, reference, out):
    base = load_scenario("case1")
    print("\n### Table 4: case 1 against the Bezier degree\n")
    ref_txt = ", ".join(f"{k} {v:.3f} s" for k, v in reference.items())
    print(f"Δ against the baseline optimum ({ref_txt}).\n")
    cols = " | ".join(f"Δ/{k}" for k in reference)
    print(f"| degree | paper time (s) | paper T (s) | our time, wall (CPU) (s) | our T (s) | iterations | {cols} "
          "| certified min sep (m) |")
    print("|---|---|---|---|---|---|" + "---|" * len(reference) + "---|")
    for n in degrees:
        print(f"[degree {n}] BCBS ...", file=sys.stderr, flush=True)
        b = run_bcbs(base.with_changes(degree=n), repeats)
        pt = PAPER_TABLE4.get(n, (float("nan"), float("nan")))
        deltas = " | ".join(f"{_pct(b['T_s'], v):.2f} %" for v in reference.values())
        print(f"| {n} | {pt[0]:.4f} | {pt[1]:.4f} | {b['time_s']:.3f} ({b['cpu_s']:.3f}) | {b['T_s']:.3f} "
              f"| {b['iterations']} "
              f"| {deltas} | {b['certified_min_sep_m']:.1f} ({b['certificate']}) |")
        out.setdefault("table4", {})[n] = {k: v for k, v in b.items() if k != "result"}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="*", default=list(PAPER_TABLE3))
    ap.add_argument("--repeats", type=int, default=5, help="BCBS timing runs (median)")
    ap.add_argument("--baseline-repeats", type=int, default=3, help="baseline timing runs (median)")
    ap.add_argument("--table4-repeats", type=int, default=3, help="BCBS runs per degree in Table 4")
    ap.add_argument("--nodes", type=int, default=50, help="LG roots of the baseline (paper: 50)")
    ap.add_argument("--degrees", nargs="*", type=int, default=[6, 10, 16, 20])
    ap.add_argument("--no-refine", action="store_true", help="skip the separated baseline GPM+")
    ap.add_argument("--no-alternatives", action="store_true",
                    help="skip the baseline timings with IPOPT's defaults and from a straight line")
    ap.add_argument("--json", help="write all figures to this file")
    ap.add_argument("--plot", help="case 1: closest-pair distance against t, BCBS and baseline (PNG)")
    docs_page.add_docs_option(ap, DOCS_PAGE)
    args = ap.parse_args(argv)
    for name in args.cases:
        if name not in PAPER_TABLE3:
            ap.error(f"--cases: {name!r} is not one of {sorted(PAPER_TABLE3)}")
    return docs_page.run_with_page(
        args, run, title="The paper's Tables 3 and 4, reproduced", script=__file__, argv=argv,
        extras=("CasADi",), plot=DOCS_PLOT,
        caption="case 1: closest-pair distance against t, BCBS and the collocation baseline")


def run(args):
    """The run itself, printing its tables to stdout."""
    out: dict = {"nodes": args.nodes}
    rows = table3(args.cases, args.repeats, args.baseline_repeats, args.nodes, not args.no_refine, out,
                  args.plot, alternatives=not args.no_alternatives) if args.cases else []
    if args.degrees:
        ref = {}
        for name, b, g, r, _ in rows:
            if name == "case1":
                ref = {"GPM": g["T_s"]}
                if r:
                    ref["GPM+"] = r["T_s"]
        if not ref:
            problem = load_scenario("case1")
            ref = {"GPM": solve_collocation(problem, nodes=args.nodes, seed=solve(problem), verify=False).T_s}
        table4(args.degrees, args.table4_repeats, ref, out)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
