#!/usr/bin/env python3
"""Solve time and T against the number of UAVs and against the degree / node count.

1. N UAVs on the circle scenario (:func:`bcbs_ros.core.scenario.circle_problem`, every
   path crosses the centre; R = 3 km, or the smallest whole number of km that keeps
   neighbouring starts 300 m apart: :func:`circle_radius_m`, 5 km at N = 100), N in ``--n``
   (default 3 6 10 16 24 32 50 100): BCBS (median of
   ``--repeats`` runs after a warm-up) and the collocation baseline seeded with the BCBS
   plan (50 LG roots; up to ``--baseline-max-n`` UAVs; a straight-line seed where BCBS gave
   no verified plan). IPOPT is capped at ``--baseline-max-wall-s`` of wall time: a capped
   run is printed as ``limit_reached`` and its time is a lower bound. A BCBS solve whose
   warm-up takes longer than ``--single-run-above-s`` is timed by that one run only (the
   table says how many runs each median is of). ``--bcbs-budget-s`` caps one BCBS solve.
   The growth exponent is the least-squares slope of log(CPU time) against log(N), over
   all N, over N >= 6 and over N = 10-50 (successful runs only).
2. Case 1 against the Bezier degree n (BCBS) and against the number of LG roots K (baseline).
3. Where the time goes: BCBS's own counters (``PlanResult.stats``: working-set rows per
   round, rounds, restarts) plus a cProfile of one solve for each N in ``--profile-n``
   (own time by module, C built-ins such as SLSQP's Fortran by name; capped by
   ``--bcbs-budget-s`` like the sweep); the baseline's split
   between CasADi function evaluations and IPOPT's internal work (KKT factorisation), and
   its NLP size.

``--optimizer slsqp sqp`` solves every N of the sweep once per optimizer named
(``slsqp``: SLSQP at every fleet size, ``large_fleet_optimizer = "slsqp"``; ``sqp``: the
sparse SQP stage, :mod:`bcbs_ros.core.sqp_stage`; ``default``: the default options) and
prints them side by side with the growth of each; the first one named fills the main
table and seeds the baseline. ``--optimizer-max-n slsqp=50`` leaves the larger N of the
sweep to the others (a solve known to run out of its budget is not worth its minutes).

``--plot`` writes solve time against N on log axes.

Usage: ``python bench/scaling.py [--n 3 6 10 16 24] [--degrees 6 8 10 12]
[--nodes 20 30 40 50] [--baseline-max-wall-s 600] [--profile-n 3 10] [--plot scaling.png]
[--json out.json] [--docs [PAGE]]``; ``--docs`` alone writes docs/bench/scaling.md, with the
plot as docs/reproduction/scaling.png unless ``--plot`` names another file.
"""
from __future__ import annotations

import argparse
import cProfile
import io
import json
import math
import pstats
import statistics
import sys
import time

from bcbs_ros.core.scenario import circle_problem, load_scenario
from bcbs_ros.core.solver import SolverOptions, solve

import numpy as np  # noqa: E402  (after bcbs_ros: it sets one BLAS thread before numpy loads)

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/scaling.md"
DOCS_PLOT = "docs/reproduction/scaling.png"  # the figure a --docs run draws when --plot is not given


#: Closest spacing of neighbouring starts on the circle, m (issue 16: 300 m or more).
MIN_START_SPACING_M = 300.0


def circle_radius_m(n_uavs: int) -> float:
    """Radius of the N-UAV circle, m: 3 km, or the smallest whole number of km that keeps
    neighbouring starts (chord 2 R sin(pi / N)) at least 300 m apart."""
    radius = 3000.0
    while n_uavs > 1 and 2.0 * radius * math.sin(math.pi / n_uavs) < MIN_START_SPACING_M:
        radius += 1000.0
    return radius


def circle(n_uavs: int):
    """The circle problem of the sweep for ``n_uavs``."""
    return circle_problem(n_uavs, radius_m=circle_radius_m(n_uavs))


#: ``--optimizer`` names and their options (None: the defaults).
OPTIMIZER_OPTIONS = {"default": None,
                     "slsqp": SolverOptions(optimizer="slsqp", large_fleet_optimizer="slsqp"),
                     "sqp": SolverOptions(optimizer="sqp")}


def bcbs(problem, repeats, single_above_s=30.0, budget_s=None, options=None):
    """Median wall and CPU time of ``solve`` after a warm-up; the warm-up alone when it
    took longer than ``single_above_s`` (one run of a long solve is not worth three)."""
    t0, c0 = time.perf_counter(), time.process_time()
    res = solve(problem, budget_s=budget_s, options=options)
    times, cpus = [time.perf_counter() - t0], [time.process_time() - c0]
    if times[0] <= single_above_s:
        times, cpus = [], []
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            res = solve(problem, budget_s=budget_s, options=options)
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
    sep = res.report.separation if res.report is not None else None
    ws = list(res.stats.working_set_rows) or [0]
    return {"status": res.status.value, "success": res.success, "T_s": res.T_s,
            "time_s": statistics.median(times), "cpu_s": statistics.median(cpus), "runs": len(times),
            "iterations": res.iterations, "certificate": None if sep is None else sep.status,
            "min_sep_lower_m": None if sep is None else sep.min_lower_bound_m,
            "max_working_set_rows": int(max(ws)), "rounds": res.rounds, "message": res.message,
            "stats": {k: v for k, v in res.stats.to_dict().items() if isinstance(v, (int, float, str, list))}}, res


def baseline(problem, seed, nodes, max_wall_time_s):
    from bcbs_ros.baseline import solve_collocation

    r = solve_collocation(problem, nodes=nodes, seed=seed, max_wall_time_s=max_wall_time_s)
    return {"status": r.status.value, "T_s": r.T_s, "solve_time_s": r.solve_time_s, "seed": r.seed,
            "setup_time_s": r.setup_time_s, "iterations": r.iterations,
            "dense_min_sep_m": r.report.dense_min_separation_m, **r.stats.to_dict()}


def slope(ns, ts, min_n=0, max_n=math.inf):
    ns, ts = np.asarray(ns, float), np.asarray(ts, float)
    ok = np.isfinite(ts) & (ts > 0) & (ns >= min_n) & (ns <= max_n)
    if ok.sum() < 2:
        return float("nan")
    return float(np.polyfit(np.log(ns[ok]), np.log(ts[ok]), 1)[0])


def profile_bcbs(problem, top=8, options=None, budget_s=None):
    prof = cProfile.Profile()
    prof.enable()
    solve(problem, options=options, budget_s=budget_s)
    prof.disable()
    st = pstats.Stats(prof, stream=io.StringIO())
    total = sum(v[2] for v in st.stats.values())
    by_module: dict = {}
    for (fname, _line, func), (_cc, _nc, tt, _ct, _) in st.stats.items():
        where = fname.split("site-packages/")[-1]
        if where.startswith(str(docs_page.ROOT) + "/"):  # this checkout's own modules, from its root
            where = where[len(str(docs_page.ROOT)) + 1:]
        key = func if where == "~" else where  # C built-ins (SLSQP's Fortran) by name
        by_module[key] = by_module.get(key, 0.0) + tt
    rows = sorted(by_module.items(), key=lambda kv: -kv[1])[:top]
    # Stages by cumulative time (they nest: SLSQP's QP calls neither rows nor Jacobian).
    stage_of = {("nlp.py", "rows"): "working-set rows", ("nlp.py", "jacobian"): "working-set Jacobian",
                ("nlp.py", "all_rows"): "all rows (re-check after a round)",
                ("slsqp_stage.py", "working_set"): "working-set selection",
                ("slsqp_stage.py", "cons_jac"): "working-set Jacobian, preconditioned (J M)",
                ("verify.py", "verify"): "verification (dense check + certificate)",
                ("verify.py", "verify_with_margins"): "verification (dense check + certificate)",
                ("guess.py", "initial_guess"): "start",
                ("~", "<built-in method scipy.optimize._slsqplib.slsqp>"): "SLSQP's own QP (Fortran)",
                ("qp.py", "solve_qp"): "SQP: sparse QP (interior point)",
                ("sparse_jacobian.py", "sparse_jacobian"): "SQP: sparse working-set Jacobian",
                ("sqp_stage.py", "_line_search"): "SQP: merit line search (rows, all rows)",
                ("sqp_stage.py", "_grown"): "SQP: working-set growth (all rows)"}
    stages = {}
    for (fname, _line, func), (_cc, _nc, _tt, ct, _) in st.stats.items():
        key = stage_of.get((fname.rsplit("/", 1)[-1], func))
        if key:
            stages[key] = stages.get(key, 0.0) + ct
    return total, [(name, tt, 100.0 * tt / total) for name, tt in rows], \
        [(name, ct, 100.0 * ct / total) for name, ct in sorted(stages.items(), key=lambda kv: -kv[1])]


def optimizer_table(out, ns, names):
    """Print the N sweep by optimizer (``--optimizer``) and the growth of each; store the
    growth in ``out["growth_by_optimizer"]``."""
    print("\n### Against the number of UAVs, by optimizer (circle, E_d = 300 m)\n")
    print("slsqp: SLSQP at every N; sqp: the sparse SQP stage (`SolverOptions(optimizer=\"sqp\")`). "
          "Times: wall (CPU), s, median of the runs shown.\n")
    print("| N | R (km) | optimizer | T (s) | time (s), runs | iterations | rounds | largest working set (rows) "
          "| certified (lower bound m) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in ns:
        for name in names:
            e = out["n"][n]["bcbs_by_optimizer"].get(name)
            if e is None:
                print(f"| {n} | {circle_radius_m(n) / 1000:g} | {name} | not run (--optimizer-max-n) "
                      f"| - | - | - | - | - |")
                continue
            sep_txt = "-" if e["min_sep_lower_m"] is None else f"{e['min_sep_lower_m']:.2f}"
            print(f"| {n} | {circle_radius_m(n) / 1000:g} | {name} | {e['T_s']:.3f} ({e['status']}) "
                  f"| {e['time_s']:.3f} ({e['cpu_s']:.3f}), {e['runs']} | {e['iterations']} | {e['rounds']} "
                  f"| {e['max_working_set_rows']} | {e['certificate']} ({sep_txt}) |")
    growth = {}
    for name in names:
        runs = [out["n"][n]["bcbs_by_optimizer"].get(name) for n in ns]
        cpu = [e["cpu_s"] if e and e["success"] else np.nan for e in runs]
        wall = [e["time_s"] if e and e["success"] else np.nan for e in runs]
        growth[name] = {"cpu_n10_50": slope(ns, cpu, 10, 50), "wall_n10_50": slope(ns, wall, 10, 50)}
        print(f"\nGrowth, {name} (N = 10-50, successful runs): CPU ~ N^{growth[name]['cpu_n10_50']:.2f}, "
              f"wall ~ N^{growth[name]['wall_n10_50']:.2f}.")
    out["growth_by_optimizer"] = growth


def _ok(entry):
    return entry is not None and entry.get("status") in ("converged", "acceptable")


def plot(out, path):
    """Solve time (CPU) against N on log axes, from the ``out`` dict (or a saved --json)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import NullFormatter

    ns = sorted(int(n) for n in out["n"])
    row = {int(n): v for n, v in out["n"].items()}
    alt_name = ", ".join(f"{k} = {v}" for k, v in (out.get("alt_options") or {}).items())
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    series = [("bcbs", "o-", "C0", "BCBS (n = 6, defaults), verified")]
    if out.get("alt_options"):
        series.append(("bcbs_alt", "^-", "C2", f"BCBS ({alt_name}), verified"))
    series.append(("gpm", "s-", "C1", "GPM baseline (50 LG roots), converged"))
    for key, style, color, label in series:
        pts = [(n, row[n][key]) for n in ns if row[n].get(key) is not None]
        good = [(n, e["cpu_s"]) for n, e in pts if (e["success"] if key != "gpm" else _ok(e))]
        bad = [(n, e["cpu_s"]) for n, e in pts if not (e["success"] if key != "gpm" else _ok(e))]
        if good:
            ax.loglog(*zip(*good), style, color=color, label=label)
        if bad:
            ax.loglog(*zip(*bad), style[0], mfc="none", color=color, ms=9,
                      label=f"{label.split(' (')[0]}: stopped by its cap, no result")
    ax.set_xlabel("number of UAVs N")
    ax.set_ylabel("solve time, CPU (s)")
    ax.set_xticks(ns)
    ax.set_xticklabels([str(n) for n in ns])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), fontsize=7.5, ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", nargs="*", type=int, default=[3, 6, 10, 16, 24, 32, 50, 100], help="fleet sizes of the circle sweep")
    ap.add_argument("--degrees", nargs="*", type=int, default=[6, 8, 10, 12], help="Bezier degrees of the degree sweep")
    ap.add_argument("--nodes", nargs="*", type=int, default=[20, 30, 40, 50],
                    help="collocation roots K of the baseline's sweep")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per point after a warm-up (median)")
    ap.add_argument("--single-run-above-s", type=float, default=30.0,
                    help="a BCBS solve whose warm-up took longer is timed by that run alone")
    ap.add_argument("--bcbs-budget-s", type=float, default=None, help="wall-time cap of one BCBS solve, s")
    ap.add_argument("--alt-options", type=json.loads, default=None,
                    help='second BCBS variant on the N sweep: SolverOptions fields as JSON, '
                         'e.g. \'{"separation_threshold": 3.0}\'')
    ap.add_argument("--baseline-max-n", type=int, default=24, help="largest N the baseline is solved for")
    ap.add_argument("--baseline-max-wall-s", type=float, default=600.0,
                    help="IPOPT wall-time cap (max_wall_time) of one baseline solve, s")
    ap.add_argument("--no-baseline", action="store_true")
    ap.add_argument("--baseline-json", help="take the baseline rows (N and K sweeps) from this saved --json "
                                            "output instead of solving them again")
    ap.add_argument("--profile-n", nargs="*", type=int, default=[3, 10, 50],
                    help="N of the circle solves profiled with cProfile (none: no profile)")
    ap.add_argument("--optimizer", nargs="+", choices=sorted(OPTIMIZER_OPTIONS), default=None,
                    help="solve the N sweep once per optimizer named (slsqp: SLSQP at every N; sqp: the "
                         "sparse SQP stage; default: the default options); the first fills the main table")
    ap.add_argument("--optimizer-max-n", nargs="*", default={}, type=_name_and_n, metavar="NAME=N",
                    help="largest N of the sweep solved by that --optimizer (after the first one named)")
    ap.add_argument("--plot", help="write the log-log plot of solve time against N to this PNG")
    ap.add_argument("--plot-from", help="only redraw --plot from a saved --json output")
    ap.add_argument("--json", help="write every row to this JSON file")
    return docs_page.parse_and_run(ap, run, page=DOCS_PAGE,
                                   title="Scaling: solve time against N, degree and collocation roots",
                                   script=__file__, argv=argv,
                                   extras=("CasADi",), plot=DOCS_PLOT,
                                   caption="solve time against the number of UAVs (log-log)")


def _name_and_n(text: str):
    """``NAME=N`` of ``--optimizer-max-n`` as (NAME, N)."""
    name, _, n = text.partition("=")
    if name not in OPTIMIZER_OPTIONS or not n.isdigit():
        raise argparse.ArgumentTypeError(f"{text!r}: expected NAME=N with NAME one of {sorted(OPTIMIZER_OPTIONS)}")
    return name, int(n)


def run(args):
    """The run itself, printing its tables to stdout."""
    args.optimizer_max_n = dict(args.optimizer_max_n or {})
    if args.plot_from:
        with open(args.plot_from, encoding="utf-8") as fh:
            plot(json.load(fh), args.plot or "scaling.png")
        return
    out = {"n": {}, "degree": {}, "nodes": {}, "baseline_max_wall_s": args.baseline_max_wall_s,
           "alt_options": args.alt_options}
    alt = SolverOptions(**args.alt_options) if args.alt_options else None
    saved = None
    if args.baseline_json:
        with open(args.baseline_json, encoding="utf-8") as fh:
            saved = json.load(fh)
        out["baseline_from"] = args.baseline_json
        out["baseline_max_wall_s"] = saved.get("baseline_max_wall_s")
    alt_name = ", ".join(f"{k} = {v}" for k, v in (args.alt_options or {}).items())

    def dump():
        if args.json:
            with open(args.json, "w", encoding="utf-8") as fh:
                json.dump(out, fh, indent=1, default=str)

    print("\n### Against the number of UAVs (circle, E_d = 300 m)\n")
    print(f"Times: wall (CPU), s; BCBS median of the runs shown. Baseline IPOPT capped at "
          f"{out['baseline_max_wall_s']:g} s wall"
          + (f" (baseline rows from {args.baseline_json})" if saved is not None else "") + ".\n")
    print("| N | R (km) | BCBS T (s) | BCBS time (s), runs | BCBS iterations | largest working set (rows) "
          "| certificate (lower bound m) "
          "| GPM T (s) | GPM IPOPT time (s) | GPM iterations | GPM variables / constraints / Jacobian nnz "
          "| GPM eval / IPOPT-internal (s) | GPM dense min sep (m) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n in args.n:
        print(f"[N = {n}] BCBS ...", file=sys.stderr, flush=True)
        problem = circle(n)
        named = args.optimizer or ["default"]
        b, res = bcbs(problem, args.repeats, args.single_run_above_s, args.bcbs_budget_s, OPTIMIZER_OPTIONS[named[0]])
        by_optimizer = {named[0]: b}
        for name in named[1:]:
            if n > args.optimizer_max_n.get(name, math.inf):
                continue
            print(f"[N = {n}] BCBS, optimizer {name} ...", file=sys.stderr, flush=True)
            by_optimizer[name] = bcbs(problem, args.repeats, args.single_run_above_s, args.bcbs_budget_s,
                                      OPTIMIZER_OPTIONS[name])[0]
        a = None
        if alt is not None:
            print(f"[N = {n}] BCBS, {alt_name} ...", file=sys.stderr, flush=True)
            a, res_a = bcbs(problem, args.repeats, args.single_run_above_s, args.bcbs_budget_s, alt)
            if not res.success and res_a.success:
                res = res_a
        g = None
        if saved is not None:
            g = saved["n"].get(str(n), {}).get("gpm")
        elif not args.no_baseline and n <= args.baseline_max_n:
            print(f"[N = {n}] baseline ...", file=sys.stderr, flush=True)
            g = baseline(problem, res if res.success else "straight_line", 50, args.baseline_max_wall_s)
        out["n"][n] = {"bcbs": b, "bcbs_alt": a, "gpm": g, "bcbs_by_optimizer": by_optimizer}
        dump()
        gtxt = (f"{g['T_s']:.3f} ({g['status']}, seed {g['seed']}) | {g['solve_time_s']:.2f} ({g['cpu_s']:.2f}) "
                f"| {g['iterations']} | {g['variables']} / {g['constraints']} / {g['jac_nnz']} "
                f"| {g['function_eval_s']:.2f} / {g['ipopt_internal_s']:.2f} | {g['dense_min_sep_m']:.1f}"
                if g else "- | - | - | - | - | -")
        sep_txt = "-" if b["min_sep_lower_m"] is None else f"{b['min_sep_lower_m']:.2f}"
        print(f"| {n} | {circle_radius_m(n) / 1000:g} | {b['T_s']:.3f} ({b['status']}) | {b['time_s']:.3f} ({b['cpu_s']:.3f}), {b['runs']} "
              f"| {b['iterations']} | {b['max_working_set_rows']} | {b['certificate']} ({sep_txt}) | {gtxt} |",
              flush=True)
        for label, e in (("default options", b), (alt_name, a)):
            if e is not None and not e["success"]:
                print(f"  BCBS N = {n}, {label}: {e['status']}: {e['message']}", flush=True)
    ns = list(out["n"])
    if alt is not None:
        print(f"\n### BCBS with {alt_name} (everything else default)\n")
        print("| N | T (s) | time (s), runs | iterations | largest working set (rows) | rounds "
              "| certificate (lower bound m) |")
        print("|---|---|---|---|---|---|---|")
        for n in ns:
            a = out["n"][n]["bcbs_alt"]
            sep_txt = "-" if a["min_sep_lower_m"] is None else f"{a['min_sep_lower_m']:.2f}"
            print(f"| {n} | {a['T_s']:.3f} ({a['status']}) | {a['time_s']:.3f} ({a['cpu_s']:.3f}), {a['runs']} "
                  f"| {a['iterations']} | {a['max_working_set_rows']} | {a['stats'].get('rounds')} "
                  f"| {a['certificate']} ({sep_txt}) |")
        at = [out["n"][n]["bcbs_alt"]["cpu_s"] if out["n"][n]["bcbs_alt"]["success"] else np.nan for n in ns]
        out["growth_alt"] = {"bcbs": slope(ns, at), "bcbs_n6": slope(ns, at, 6)}
        print(f"\nGrowth (CPU), {alt_name}: BCBS ~ N^{slope(ns, at):.2f} (N >= 6: N^{slope(ns, at, 6):.2f}).")
    bt = [out["n"][n]["bcbs"]["cpu_s"] if out["n"][n]["bcbs"]["success"] else np.nan for n in ns]
    gt = [out["n"][n]["gpm"]["cpu_s"] if _ok(out["n"][n]["gpm"]) else np.nan for n in ns]
    wt = [out["n"][n]["bcbs"]["time_s"] if out["n"][n]["bcbs"]["success"] else np.nan for n in ns]
    print(f"\nGrowth (log-log least squares over the successful runs): BCBS CPU ~ N^{slope(ns, bt):.2f} "
          f"(N >= 6: N^{slope(ns, bt, 6):.2f}; N = 10-50: N^{slope(ns, bt, 10, 50):.2f}, wall N^{slope(ns, wt, 10, 50):.2f}), "
          f"baseline IPOPT ~ N^{slope(ns, gt):.2f} (N >= 6: N^{slope(ns, gt, 6):.2f}).")
    if args.optimizer:
        optimizer_table(out, ns, args.optimizer)
    out["growth"] = {"bcbs": slope(ns, bt), "bcbs_n6": slope(ns, bt, 6), "bcbs_n10_50": slope(ns, bt, 10, 50),
                     "bcbs_wall_n10_50": slope(ns, wt, 10, 50),
                     "gpm": slope(ns, gt), "gpm_n6": slope(ns, gt, 6)}
    dump()

    base = load_scenario("case1")
    print("\n### Case 1 against the Bezier degree (BCBS)\n")
    print("| degree | T (s) | time (s) | iterations | certificate |")
    print("|---|---|---|---|---|")
    for d in args.degrees:
        print(f"[degree {d}] BCBS ...", file=sys.stderr, flush=True)
        b, _ = bcbs(base.with_changes(degree=d), args.repeats)
        out["degree"][d] = b
        print(f"| {d} | {b['T_s']:.3f} | {b['time_s']:.3f} ({b['cpu_s']:.3f}) | {b['iterations']} "
              f"| {b['certificate']} |", flush=True)

    if not args.no_baseline and args.nodes:
        print("\n### Case 1 against the number of LG roots (baseline, seeded with BCBS n = 6)\n")
        print("| K | T (s) | IPOPT time (s) | setup (s) | iterations | eval / internal (s) | dense min sep (m) |")
        print("|---|---|---|---|---|---|---|")
        seed = solve(base) if saved is None else None
        for K in args.nodes:
            if saved is not None:
                g = saved["nodes"].get(str(K))
                if g is None:
                    continue
            else:
                print(f"[K = {K}] baseline ...", file=sys.stderr, flush=True)
                g = baseline(base, seed, K, args.baseline_max_wall_s)
            out["nodes"][K] = g
            print(f"| {K} | {g['T_s']:.3f} ({g['status']}) | {g['solve_time_s']:.2f} ({g['cpu_s']:.2f}) "
                  f"| {g['setup_time_s']:.2f} "
                  f"| {g['iterations']} | {g['function_eval_s']:.2f} / {g['ipopt_internal_s']:.2f} "
                  f"| {g['dense_min_sep_m']:.1f} |", flush=True)
        ks = list(out["nodes"])
        print(f"\nGrowth (CPU): baseline IPOPT time ~ K^{slope(ks, [out['nodes'][k]['cpu_s'] for k in ks]):.2f}.")

    for n in args.profile_n:
        entry = out["n"].get(n, {})
        use_alt = alt is not None and entry and not entry["bcbs"]["success"] and entry["bcbs_alt"]["success"]
        print(f"[profile N = {n}] ...", file=sys.stderr, flush=True)
        total, rows, stages = profile_bcbs(circle(n), options=alt if use_alt else None,
                                           budget_s=args.bcbs_budget_s)
        out.setdefault("profile", {})[n] = {"total_s": total, "rows": rows, "stages": stages,
                                            "alt_options": bool(use_alt)}
        how = f", {alt_name}" if use_alt else ""
        capped = f", capped at {args.bcbs_budget_s:g} s wall" if args.bcbs_budget_s else ""
        print(f"\n### Where BCBS spends its time: one solve, N = {n}, R = {circle_radius_m(n) / 1000:g} km{how} "
              f"(cProfile, {total:.3f} s own time{capped})\n")
        print("| module or built-in | own time (s) | share |")
        print("|---|---|---|")
        for name, tt, share in rows:
            print(f"| `{name}` | {tt:.3f} | {share:.0f} % |")
        print("\n| stage (cumulative) | time (s) | share |")
        print("|---|---|---|")
        for name, ct, share in stages:
            print(f"| {name} | {ct:.3f} | {share:.0f} % |")
        dump()

    if args.plot:
        plot(out, args.plot)
        print(f"\nplot: {args.plot}")
    dump()


if __name__ == "__main__":
    main()
