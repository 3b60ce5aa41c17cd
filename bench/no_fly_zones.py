#!/usr/bin/env python3
"""No-fly zones: case 1 around a 1 km column, and seeded random zone sets checked densely.

Part 1. Case 1 (Table 1, E_d = 300 m) with a zone of radius 1 km centred at the origin
over the whole column, where the three straight paths cross (``scenarios/case1_nofly.yaml``),
and case 1 without it, solved alternately ``--repeats`` times: certificate, T, median
solve time (wall and CPU) and the ratio of the medians (target: at most 3).

Part 2. ``--sets`` seeded random zone sets (``numpy.random.default_rng(--seed + k)`` for
set k) on case 1 and as many on random reallocations of case 1. A zone set is 1 to 3
zones, centres uniform in [-2500, 2500]^2 m, radius U(200, 1200) m, half of them whole
columns, the others a band z_min U(2000, 3500) m, z_max = z_min + U(300, 1500) m; a set
with a start or goal inside a zone is drawn again (the problem refuses it). A random
reallocation rotates case 1's goals about the z axis by U(0, 2 pi) and gives them to
the UAVs in a random order, each arriving level, heading from its start to its goal.
Every plan the solver calls safe is checked here, by binomial sums on 20001 samples per
UAV written for this script (not the solver's code): count of plans found inside a zone
or closer than E_d (target 0), with the seeds of any.

Usage: ``python bench/no_fly_zones.py [--repeats 7] [--sets 50] [--seed 2024] [--docs [PAGE]]``;
``--docs`` alone writes docs/bench/no_fly_zones.md.
"""
from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from dataclasses import replace

from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.scenario import load_scenario
from bcbs_ros.core.solver import solve
from bcbs_ros.core.zones import NoFlyZone

import numpy as np  # noqa: E402  (after bcbs_ros: it sets one BLAS thread before numpy loads)

import docs_page  # noqa: E402  (bench/ is on sys.path when run as a script)

DOCS_PAGE = "docs/bench/no_fly_zones.md"
DENSE = 20001


def binomial_positions(P, samples: int = DENSE) -> np.ndarray:
    """Positions (samples, 3) of the curve with control points P (n+1, 3), m, as the sum
    sum_j C(n, j) t^j (1 - t)^(n - j) P_j on uniform t: an evaluation independent of the
    solver's de Casteljau and basis matrices."""
    P = np.asarray(P, dtype=float)
    n = P.shape[0] - 1
    t = np.linspace(0.0, 1.0, samples)[:, None]
    j = np.arange(n + 1)[None, :]
    weights = np.array([math.comb(n, k) for k in range(n + 1)], dtype=float)
    return (weights * t**j * (1.0 - t) ** (n - j)) @ P


def dense_findings(problem, control_points) -> list:
    """What the dense check finds wrong with a plan: zones entered, pairs closer than E_d."""
    pos = [binomial_positions(P) for P in control_points]
    out = []
    for k, z in enumerate(problem.no_fly_zones):
        for uid, p in zip(problem.ids, pos):
            d = np.hypot(p[:, 0] - z.center_m[0], p[:, 1] - z.center_m[1])
            inside = (d < z.radius_m) & (p[:, 2] > z.z_min_m) & (p[:, 2] < z.z_max_m)
            if inside.any():
                out.append(f"{uid} inside zone {k} (depth {z.radius_m - d[inside].min():.3f} m)")
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            dmin = float(np.linalg.norm(pos[i] - pos[j], axis=1).min())
            if dmin < problem.separation_m:
                out.append(f"{problem.ids[i]}-{problem.ids[j]} at {dmin:.3f} m < E_d")
    return out


def random_zone(rng) -> NoFlyZone:
    center = tuple(rng.uniform(-2500.0, 2500.0, 2))
    radius = float(rng.uniform(200.0, 1200.0))
    if rng.random() < 0.5:
        return NoFlyZone(center, radius)
    lo = float(rng.uniform(2000.0, 3500.0))
    return NoFlyZone(center, radius, lo, lo + float(rng.uniform(300.0, 1500.0)))


def reallocated(base, rng):
    """Case 1 with its goals rotated about z by a random angle and given out in a random order."""
    a = rng.uniform(0.0, 2.0 * math.pi)
    rot = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
    goals = [rot @ u.goal.position for u in base.uavs]
    order = rng.permutation(len(goals))
    uavs = []
    for u, k in zip(base.uavs, order):
        g = goals[k]
        d = g - u.start.position
        heading = math.atan2(d[1], d[0])
        uavs.append(replace(u, goal=BoundaryState(tuple(g), u.goal.speed_mps, 0.0, heading)))
    return replace(base, uavs=tuple(uavs))


def with_random_zones(problem, rng):
    """``problem`` with a random zone set, drawn again until no start or goal, nor a goal's
    hold circle, is inside."""
    while True:
        zones = tuple(random_zone(rng) for _ in range(int(rng.integers(1, 4))))
        try:
            return replace(problem, no_fly_zones=zones)
        except InvalidInputError:
            continue


def part1(args):
    free = load_scenario("case1")
    zoned = load_scenario("case1_nofly")
    solve(free)  # warm-up: imports and cached bases are not part of any run's time
    times = {"free": [], "zone": []}
    results = {}
    for _ in range(args.repeats):
        for key, problem in (("free", free), ("zone", zoned)):
            t0, c0 = time.perf_counter(), time.process_time()
            res = solve(problem)
            times[key].append((time.perf_counter() - t0, time.process_time() - c0))
            results[key] = res
    z = results["zone"]
    (cert,) = z.report.zones
    med = {k: (statistics.median(w for w, _ in v), statistics.median(c for _, c in v)) for k, v in times.items()}
    print(f"### Case 1 around a 1 km column at the origin ({args.repeats} solves each, alternating)\n")
    print("| figure | zone-free case 1 | with the zone |")
    print("|---|---|---|")
    print(f"| status | {results['free'].status.value} | {z.status.value} |")
    print(f"| zone certificate | - | {cert.status}, clearance >= {cert.clearance_lower_bound_m:.3f} m |")
    print(f"| separation certificate | {results['free'].report.separation.status} | {z.report.separation.status} |")
    print(f"| T (s) | {results['free'].T_s:.3f} | {z.T_s:.3f} |")
    print(f"| median solve time, wall (ms) | {med['free'][0] * 1e3:.1f} | {med['zone'][0] * 1e3:.1f} |")
    print(f"| median solve time, CPU (ms) | {med['free'][1] * 1e3:.1f} | {med['zone'][1] * 1e3:.1f} |")
    print(f"| ratio of the medians, wall / CPU (target <= 3) | 1 | {med['zone'][0] / med['free'][0]:.2f} / "
          f"{med['zone'][1] / med['free'][1]:.2f} |")
    found = dense_findings(zoned, z.control_points)
    verdict = "; ".join(found) or "outside, separated"
    print(f"| dense check of the zoned plan ({DENSE} samples per UAV) | - | {verdict} |")
    return 0 if z.success and cert.certified else 1


def part2(args):
    base = load_scenario("case1")
    rows, bad = [], []
    for family in ("case 1", "random reallocation"):
        stats = {"sets": 0, "safe": 0, "unsafe_called_safe": 0, "cpu": [], "T": []}
        for k in range(args.sets):
            seed = args.seed + k
            rng = np.random.default_rng(seed)
            problem = base if family == "case 1" else reallocated(base, rng)
            problem = with_random_zones(problem, rng)
            c0 = time.process_time()
            res = solve(problem, budget_s=args.budget)
            stats["cpu"].append(time.process_time() - c0)
            stats["sets"] += 1
            found = dense_findings(problem, res.control_points) if res.success else []
            if res.success:
                stats["safe"] += 1
                stats["T"].append(res.T_s)
            if found:
                stats["unsafe_called_safe"] += 1
                bad.append(f"{family} seed {seed}: {'; '.join(found)}")
            print(f"{family} seed {seed}: {len(problem.no_fly_zones)} zones, {res.status.value}, "
                  f"T = {res.T_s:.2f} s", file=sys.stderr, flush=True)
        rows.append((family, stats))
    print(f"\n### {args.sets} seeded random zone sets per family (seeds {args.seed} to {args.seed + args.sets - 1})\n")
    print("| family | plans called safe | of those, found inside a zone or below E_d (target 0) "
          "| median CPU per solve (ms) | T median (s) |")
    print("|---|---|---|---|---|")
    for family, s in rows:
        T = f"{statistics.median(s['T']):.2f}" if s["T"] else "-"
        print(f"| {family} | {s['safe']} / {s['sets']} | {s['unsafe_called_safe']} | "
              f"{statistics.median(s['cpu']) * 1e3:.1f} | {T} |")
    for line in bad:
        print(f"\n- {line}")
    return 1 if bad else 0


def run(args):
    status = part1(args)
    print()
    return max(status, part2(args))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="solves of each case in part 1 (default 7)")
    ap.add_argument("--sets", type=int, default=50, help="random zone sets per family in part 2 (default 50)")
    ap.add_argument("--seed", type=int, default=2024, help="seed of the first zone set (default 2024)")
    ap.add_argument("--budget", type=float, default=60.0, help="solve budget in part 2, s (default 60)")
    return docs_page.parse_and_run(ap, run, page=DOCS_PAGE,
                                   title="No-fly zones: case 1 around a column, random zone sets",
                                   script=__file__, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
