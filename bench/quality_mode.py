#!/usr/bin/env python3
"""Quality mode: the fastest way to a verified BCBS plan within 0.5 % of the baseline optimum.

Reference: the collocation baseline on case 1 (50 LG roots, seeded with BCBS), both the
paper's roots-only transcription (``GPM``) and the one refined until the separation holds
between roots (``GPM+``, the optimum of a plan that is actually separated); the target
is ``T <= 1.005 T_ref`` for a plan that :func:`bcbs_ros.core.solver.solve` verified.

Candidates, each timed (wall and process CPU) as a median of ``--repeats`` runs after a
warm-up; "fastest" compares CPU times:

- higher degree n, solved directly (``warm_start_degrees=()``);
- higher degree n, warm-started from the n = 6 plan (``(6,)``: solve n = 6, elevate,
  solve again), or through n = 10 (``(6, 10)``);
- each of those with fewer NLP nodes m (``--nodes-m``), since the cost per iteration
  grows with m;
- the interior-point optimizer (``optimizer = "interior"``, from the n = 6 plan) at each
  of ``--interior-degrees`` and ``--interior-nodes-m``: every row in one barrier problem
  instead of SLSQP's working set, so the iteration count does not grow with the number
  of active speed rows (:mod:`bcbs_ros.core.interior`);
- ``--variants``: further candidates as JSON objects, each with ``degree`` and ``nodes``
  and any :class:`~bcbs_ros.core.solver.SolverOptions` fields, e.g. an iteration budget
  (``max_iterations``), a looser stop on T (``time_tol_s``) or another warm-start chain;
  ``budget_s`` is passed to ``solve`` (wall time, s): with ``anytime`` (the default) a
  budget that runs out returns the chain's last verified plan, and the degree column
  shows the degree that plan has (``16 -> 10``: 16 asked, 10 delivered).

It ends with the trade-off: for each CPU-time class, the lowest verified T reached.

Usage: ``python bench/quality_mode.py [--degrees 8 10 12 14 16] [--nodes-m 60 100]
[--interior-degrees 12 16 20] [--interior-nodes-m 100]
[--reference-s 190.918 190.996 [--reference-names GPM GPM+]] [--variants '{"degree": 16, "nodes": 40, "warm_start_degrees": [6, 10]}']
[--json out.json] [--docs [PAGE]]``; ``--docs`` alone writes docs/bench/quality_mode.md.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import SolverOptions, solve

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/quality_mode.md"

TARGET = 0.005
#: Warm-start chains tried (``SolverOptions.warm_start_degrees``), each cut to the degrees
#: below the target degree: none, from the n = 6 plan, and through n = 10.
WARM_START_CHAINS = ((), (6,), (6, 10))


def timed(problem, options, repeats, budget_s=None):
    solve(problem, options=options, budget_s=budget_s)
    times, cpus, res = [], [], None
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        res = solve(problem, options=options, budget_s=budget_s)
        times.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return res, statistics.median(times), statistics.median(cpus)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--degrees", nargs="*", type=int, default=[8, 10, 12, 14, 16],
                    help="degrees n tried with every warm-start chain (none: only --variants)")
    ap.add_argument("--nodes-m", nargs="*", type=int, default=[100, 60], help="NLP nodes m tried with each degree")
    ap.add_argument("--interior-degrees", nargs="*", type=int, default=[12, 16, 20],
                    help="degrees n tried with optimizer='interior' from the n = 6 plan (none: skip)")
    ap.add_argument("--interior-nodes-m", nargs="*", type=int, default=[100],
                    help="NLP nodes m of the interior candidates")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per candidate after a warm-up (median)")
    ap.add_argument("--reference-s", type=float, nargs="*",
                    help="reference optimum T, s (default: solve the baseline here)")
    ap.add_argument("--reference-names", nargs="*", default=["GPM", "GPM+"],
                    help="names of the --reference-s values, in order")
    ap.add_argument("--variants", nargs="*", type=json.loads, default=[],
                    help="extra candidates: JSON objects with degree, nodes and SolverOptions fields")
    ap.add_argument("--json", help="write every row to this JSON file")
    return docs_page.parse_and_run(ap, run, page=DOCS_PAGE,
                                   title="Quality mode: the fastest verified plan within 0.5 % of the optimum",
                                   script=__file__, argv=argv, extras=("CasADi",))


def run(args):
    """The run itself, printing its tables to stdout."""

    base = load_scenario("case1")
    if args.reference_s:
        names = list(args.reference_names) + [f"given {i + 1}" for i in range(len(args.reference_s))]
        refs = {names[i]: t for i, t in enumerate(args.reference_s)}
    else:
        from bcbs_ros.baseline import solve_collocation, solve_collocation_refined
        print("baseline reference ...", file=sys.stderr, flush=True)
        seed = solve(base)
        refs = {"GPM": solve_collocation(base, seed=seed, verify=False).T_s,
                "GPM+": solve_collocation_refined(base, seed=seed).T_s}
    ref_txt = ", ".join(f"{k} = {v:.3f} s (target {v * (1 + TARGET):.3f} s)" for k, v in refs.items())
    print(f"\n### Quality mode, case 1: reference {ref_txt}\n")
    cols = " | ".join(f"gap to {k}" for k in refs)
    print(f"| degree | warm start | nodes m | other options | T (s) | time, wall (CPU) (s) | iterations "
          f"| verified | {cols} |")
    print("|---|---|---|---|---|---|---|---|" + "---|" * len(refs))
    candidates = []
    for n in args.degrees:
        chains = list(dict.fromkeys(tuple(d for d in chain if d < n) for chain in WARM_START_CHAINS))
        for wsd in chains:
            for m in args.nodes_m:
                candidates.append({"degree": n, "nodes": m, "warm_start_degrees": wsd})
    for n in args.interior_degrees:
        for m in args.interior_nodes_m:
            candidates.append({"degree": n, "nodes": m, "optimizer": "interior", "warm_start_degrees": (6,)})
    for v in args.variants:
        v = dict(v)
        if "warm_start_degrees" in v:
            v["warm_start_degrees"] = tuple(v["warm_start_degrees"])
        candidates.append(v)
    rows = []
    for c in candidates:
        n, m = c["degree"], c["nodes"]
        extra = {k: v for k, v in c.items() if k not in ("degree", "nodes")}
        budget = extra.get("budget_s")
        opts = SolverOptions(**{k: v for k, v in extra.items() if k != "budget_s"})
        other = ", ".join(f"{k} = {v}" for k, v in extra.items() if k != "warm_start_degrees") or "-"
        print(f"[n = {n}, warm asked {opts.warm_start_degrees}, m = {m}, {other}] ...", file=sys.stderr, flush=True)
        problem = base.with_changes(degree=n, nodes=m)
        res, wall, cpu = timed(problem, opts, args.repeats, budget)
        wsd = res.stats.warm_start_degrees  # the chain the solve used
        delivered = n if res.stats.anytime_degree is None else res.stats.anytime_degree
        gaps = {k: (res.T_s - v) / v for k, v in refs.items()}
        rows.append({"degree": n, "delivered_degree": delivered, "warm_start_degrees": wsd, "nodes": m, "options": extra, "T_s": res.T_s,
                     "time_s": wall, "cpu_s": cpu, "iterations": res.iterations, "success": res.success,
                     "message": res.message, "gaps": gaps})
        g = " | ".join(f"{100 * x:+.2f} %" for x in gaps.values())
        shown = str(n) if delivered == n else f"{n} -> {delivered}"
        print(f"| {shown} | {' -> '.join(map(str, wsd)) or 'none'} | {m} | {other} | {res.T_s:.3f} "
              f"| {wall:.3f} ({cpu:.3f}) | {res.iterations} | {res.success} | {g} |", flush=True)
    for k in refs:
        hits = [r for r in rows if r["success"] and r["gaps"][k] <= TARGET]
        if hits:
            best = min(hits, key=lambda r: r["cpu_s"])
            print(f"\nFastest within 0.5 % of {k}: degree {best['delivered_degree']}, warm start "
                  f"{best['warm_start_degrees']}, m = {best['nodes']}, options {best['options']}: T = {best['T_s']:.3f} s "
                  f"({100 * best['gaps'][k]:+.2f} %) in {best['time_s']:.3f} s wall, {best['cpu_s']:.3f} s CPU.")
        else:
            closest = min((r for r in rows if r["success"]), key=lambda r: r["gaps"][k], default=None)
            print(f"\nNo candidate within 0.5 % of {k}."
                  + (f" Closest: degree {closest['delivered_degree']}, m = {closest['nodes']}, "
                     f"{100 * closest['gaps'][k]:+.2f} % in {closest['cpu_s']:.3f} s CPU." if closest else ""))
    ok = [r for r in rows if r["success"]]
    if ok:
        print("\n### Trade-off: lowest verified T within a CPU time\n")
        print("| CPU time up to (s) | T (s) | " + " | ".join(f"gap to {k}" for k in refs) + " | candidate |")
        print("|---|---|" + "---|" * len(refs) + "---|")
        for limit in (0.05, 0.1, 0.25, 0.5, 1.0, 2.0, 5.0, 20.0):
            within = [r for r in ok if r["cpu_s"] <= limit]
            if not within:
                continue
            r = min(within, key=lambda r: r["T_s"])
            extra = ", ".join(f"{k} = {v}" for k, v in r["options"].items() if k != "warm_start_degrees")
            print(f"| {limit:g} | {r['T_s']:.3f} | " + " | ".join(f"{100 * x:+.2f} %" for x in r["gaps"].values())
                  + f" | n = {r['delivered_degree']}, warm {' -> '.join(map(str, r['warm_start_degrees'])) or 'none'}, "
                  f"m = {r['nodes']}{', ' + extra if extra else ''}, {r['cpu_s']:.3f} s |")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"references": refs, "rows": rows}, fh, indent=1, default=str)


if __name__ == "__main__":
    main()
