"""``bcbs-plan``: solve a scenario file once, print what came out, optionally save it.

::

    bcbs-plan SCENARIO [--degree N] [--nodes M] [--separation METRES] [--wind WX,WY,WZ]
              [--budget S] [--arrival-time SECONDS] [--json OUT] [--plot OUT.png]
    bcbs-plan --list

SCENARIO is a YAML file (layout: :mod:`bcbs_ros.core.scenario`) or a packaged name
(``case1``, ``case1_nofly``, ``case5`` ... ``case13``). Exit status: 0 when a safe plan was
found (converged, dense check passed, separation and no-fly zones certified for all t), 1 when none was, 2 on bad input
(the message names the key or option and its value).

The ``--json`` file has these keys, which other tools rely on: ``status``, ``safe``,
``T_s``, ``solve_time_s``, ``iterations``, ``certified_min_separation_m``,
``max_violation`` (object: constraint name -> violation >= 0 in the unit of
``constraints[].unit``; ``separation_m`` in m) and ``uavs`` (list of ``{id, degree,
control_points}``, control points as a list of [x, y, z] in ENU metres, tau = t / T).
``no_fly_zones`` (list, one per zone of the scenario: ``center_m``, ``radius_m``,
``z_min_m``, ``z_max_m`` (``null``: open), the certificate's ``status``,
``clearance_lower_bound_m`` and ``clearance_sampled_m`` (smallest horizontal distance to
the zone's surface while in its altitude band, m, bound and attained value; ``null``: no
time in the band, or none evaluated there), ``uav_id`` and ``t_s``).
Values that do not exist (T of a refused problem, the separation of a single UAV) are
``null``. ``wind_mps`` is the wind planned for, [wx, wy, wz] in ENU m/s (the scenario's,
or ``--wind``'s). Extra keys (``message``, ``constraints``, ``optimizer``: what gave the
plan, ``slsqp`` or ``interior``, ``airspeed_mps`` and ``ground_speed_mps``: [min, max]
over the dense grid, ...) are informative.

Time on target (``--arrival-time`` or the scenario key ``arrival_time_s``): T is fixed to
that value. ``arrival_time_s`` is the fixed T, s (``null``: minimum time);
``feasible_range_s`` is ``[T_min, T_max]`` s when no plan exists at it (status
``arrival_time_infeasible``: the minimum T and the longest T the degree in use flies
without loops, ``null`` for an end not found), else ``null``.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

from . import __version__
from .core.errors import BcbsError, InvalidInputError, ScenarioError
from .core.result import PlanResult, SolveStatus
from .core.time_on_target import range_text
from .core.wind import speed_ranges

__all__ = ["main", "result_to_json", "format_summary"]

EXIT_SAFE, EXIT_NO_SAFE_PLAN, EXIT_BAD_INPUT = 0, 1, 2
# Report units that read better converted for people; the JSON keeps SI and radians.
_DISPLAY = {"rad": ("deg", math.degrees)}


def _finite_or_none(x):
    return float(x) if x is not None and math.isfinite(x) else None


def _speeds(problem, result: PlanResult):
    """The result's SpeedRanges, or None without curves."""
    if not result.control_points or not math.isfinite(result.T_s):
        return None
    return speed_ranges(result.control_points, result.T_s, problem.wind_mps)


def result_to_json(problem, result: PlanResult, *, scenario: str | None = None) -> dict:
    """The ``--json`` document (see module doc); plain types, no NaN or inf."""
    report = result.report
    cert = report.separation if report is not None else None
    speeds = _speeds(problem, result)
    doc = {
        "scenario": scenario,
        "status": result.status.value,
        "message": result.message,
        "safe": bool(result.success and result.safe),
        "T_s": _finite_or_none(result.T_s),
        "solve_time_s": float(result.solve_time_s),
        "iterations": int(result.iterations),
        "rounds": int(result.rounds),
        "optimizer": result.stats.optimizer or None,
        "separation_m": problem.separation_m,
        "nodes": problem.nodes,
        "wind_mps": [float(c) for c in problem.wind_mps],
        "airspeed_mps": [speeds.air_min_mps, speeds.air_max_mps] if speeds else None,
        "ground_speed_mps": [speeds.ground_min_mps, speeds.ground_max_mps] if speeds else None,
        "certified_min_separation_m": _finite_or_none(cert.min_lower_bound_m) if cert else None,
        "sampled_min_separation_m": _finite_or_none(cert.min_sampled_m) if cert else None,
        "separation_status": cert.status if cert else None,
        "closest_pair": list(cert.pair) if cert and cert.pair else None,
        "max_violation": ({k: float(v) for k, v in report.max_violation.items()}
                          if report is not None else None),
        "constraints": ([{"name": c.name, "unit": c.unit, "limit": float(c.limit),
                          "worst_value": float(c.worst_value), "margin": float(c.margin),
                          "uav_id": c.uav_id, "t_s": float(c.t_s)} for c in report.constraints]
                        if report is not None else []),
        "arrival_time_s": problem.arrival_time_s,
        "feasible_range_s": (None if result.feasible_range_s is None
                             else [_finite_or_none(v) for v in result.feasible_range_s]),
        "uavs": [{"id": uid, "degree": int(P.shape[0] - 1),
                  "control_points": [[float(c) for c in row] for row in P]}
                 for uid, P in zip(result.uav_ids, result.control_points)],
        "no_fly_zones": _zones_json(problem, report),
    }
    return doc


def _zones_json(problem, report) -> list:
    """The ``no_fly_zones`` entries of the JSON document: each zone and its certificate."""
    certs = {c.zone: c for c in report.zones} if report is not None else {}
    out = []
    for k, z in enumerate(problem.no_fly_zones):
        entry = {"center_m": [float(v) for v in z.center_m], "radius_m": z.radius_m,
                 "z_min_m": _finite_or_none(z.z_min_m), "z_max_m": _finite_or_none(z.z_max_m)}
        c = certs.get(k)
        entry.update(status=c.status if c else None,
                     clearance_lower_bound_m=_finite_or_none(c.clearance_lower_bound_m) if c else None,
                     clearance_sampled_m=_finite_or_none(c.clearance_sampled_m) if c else None,
                     uav_id=c.uav_id if c else None, t_s=float(c.t_s) if c else None)
        out.append(entry)
    return out


def _fmt(value: float, unit: str) -> str:
    shown_unit, convert = _DISPLAY.get(unit, (unit, lambda x: x))
    return f"{convert(value):10.4f} {shown_unit:<5}"


def format_summary(problem, result: PlanResult, *, scenario: str = "") -> str:
    """The readable summary ``bcbs-plan`` prints (angles shown in degrees)."""
    n = len(problem.uavs)
    degrees = sorted({u.max_degree for u in problem.uavs})
    lines = [f"scenario    {scenario} ({n} UAV{'s' if n != 1 else ''}, degree "
             f"{'/'.join(map(str, degrees))}, {problem.nodes} nodes, E_d {problem.separation_m:g} m)",
             f"status      {result.status.value}: {result.message}"]
    if math.isfinite(result.T_s):
        lines.append(f"T           {result.T_s:.4f} s")
    if problem.arrival_time_s is not None:
        lines.append(f"on target   T fixed to {problem.arrival_time_s:g} s (least control effort)")
    if result.feasible_range_s is not None:
        lines.append(f"feasible    T in {range_text(result.feasible_range_s)} "
                     "(minimum T, longest T without loops at this degree)")
    lines.append(f"solve time  {result.solve_time_s * 1e3:.1f} ms  ({result.iterations} iterations, "
                 f"{result.rounds} rounds)")
    wx, wy, wz = problem.wind_mps
    lines.append(f"wind        ({wx:g}, {wy:g}, {wz:g}) m/s ENU, |w| {math.sqrt(wx * wx + wy * wy + wz * wz):.2f} m/s")
    speeds = _speeds(problem, result)
    if speeds is not None:
        lines.append(f"speed       air {speeds.air_min_mps:.2f} .. {speeds.air_max_mps:.2f} m/s, "
                     f"ground {speeds.ground_min_mps:.2f} .. {speeds.ground_max_mps:.2f} m/s")
    report = result.report
    if report is not None:
        lines.append(f"constraints worst over {report.samples_per_uav} samples per UAV "
                     "(margin >= 0 is satisfied):")
        lines.append(f"  {'name':<11} {'worst':>10}{'':6} {'limit':>10}{'':6} {'margin':>10}{'':6}  "
                     f"{'uav':<8} t (s)")
        for c in report.constraints:
            flag = "" if c.margin >= 0 else "  VIOLATED"
            lines.append(f"  {c.name:<11} {_fmt(c.worst_value, c.unit)} {_fmt(c.limit, c.unit)} "
                         f"{_fmt(c.margin, c.unit)}  {c.uav_id:<8} {c.t_s:.2f}{flag}")
        cert = report.separation
        if cert.pair is None:
            lines.append("separation  one UAV: no pairs")
        else:
            lines.append(f"separation  {cert.status}: min distance >= {cert.min_lower_bound_m:.2f} m for all t "
                         f"(sampled {cert.min_sampled_m:.2f} m, {cert.pair[0]}-{cert.pair[1]} at "
                         f"t = {cert.t_s:.2f} s; E_d {cert.separation_m:g} m)")
        for z in report.zones:
            zone = problem.no_fly_zones[z.zone]
            if math.isfinite(z.clearance_sampled_m):
                where = (f"horizontal clearance >= {z.clearance_lower_bound_m:.2f} m (sampled "
                         f"{z.clearance_sampled_m:.2f} m, {z.uav_id} at t = {z.t_s:.2f} s)")
            elif math.isfinite(z.clearance_lower_bound_m):
                where = f"horizontal clearance >= {z.clearance_lower_bound_m:.2f} m"
            else:
                where = "no UAV in its altitude band"
            lines.append(f"no-fly {z.zone:<4} {z.status}: r {zone.radius_m:g} m at "
                         f"({zone.center_m[0]:g}, {zone.center_m[1]:g}), z ({zone.z_min_m:g}, {zone.z_max_m:g}) m; "
                         f"{where}")
    else:
        lines.append("constraints not verified (nothing to verify)")
    lines.append(f"safe        {'yes' if result.success and result.safe else 'no'}")
    return "\n".join(lines)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="bcbs-plan",
        description="Minimum-time (or fixed-time) cooperative Bezier trajectories for a scenario, verified: "
                    "dense constraint check and separation certified for all t.",
        epilog="Exit status: 0 safe plan found, 1 no safe plan, 2 bad input.")
    p.add_argument("scenario", nargs="?", metavar="SCENARIO",
                   help="scenario YAML file, or a packaged name (see --list)")
    p.add_argument("--list", action="store_true", help="list the packaged scenarios and exit")
    p.add_argument("--degree", type=int, metavar="N", help="Bezier degree of every axis of every UAV")
    p.add_argument("--nodes", type=int, metavar="M", help="LGL nodes per UAV in the NLP")
    p.add_argument("--separation", type=float, metavar="METRES", help="minimum separation E_d, m")
    p.add_argument("--wind", metavar="WX,WY,WZ",
                   help="constant wind, ENU m/s (the air mass's velocity over the ground); "
                        "overrides the scenario's wind_mps")
    p.add_argument("--budget", type=float, metavar="S", help="solve time budget, s (default: none)")
    p.add_argument("--arrival-time", type=float, metavar="SECONDS",
                   help="time on target: fly exactly this T, s, instead of the minimum (overrides the "
                        "scenario's arrival_time_s); without a plan at it, the feasible range is reported")
    p.add_argument("--optimizer", default="slsqp", metavar="NAME",
                   help="what solves the requested degree: slsqp (default), interior (quality mode: "
                        "an interior-point method from the degree-6 plan, for degree 12 and up) or sqp "
                        "(SLSQP's rounds with a sparse QP step; the default from 20 UAVs on)")
    p.add_argument("--json", type=Path, metavar="OUT", help="write the result as JSON here")
    p.add_argument("--plot", type=Path, metavar="OUT.png", help="draw trajectories and dynamics here")
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    return p


def _list_scenarios(out) -> int:
    from .core.scenario import list_scenarios, read_scenario
    for name in list_scenarios():
        data, _ = read_scenario(name)
        words = data.get("description", "") if isinstance(data, dict) else ""
        print(f"{name:<8} {' '.join(str(words).split())}", file=out)
    return EXIT_SAFE


def _wind_option(text: str) -> list:
    """The ``--wind`` text WX,WY,WZ as three floats, m/s."""
    try:
        wind = [float(c) for c in text.split(",")]
    except ValueError:
        wind = []
    if len(wind) != 3:
        raise InvalidInputError("--wind", text, "must be three numbers WX,WY,WZ (m/s)")
    return wind


def _apply_overrides(problem, args):
    wind = None if args.wind is None else _wind_option(args.wind)
    for option, key, value, shown in (("--degree", "degree", args.degree, args.degree),
                                      ("--nodes", "nodes", args.nodes, args.nodes),
                                      ("--separation", "separation_m", args.separation, args.separation),
                                      ("--wind", "wind_mps", wind, args.wind)):
        if value is None:
            continue
        try:
            problem = problem.with_changes(**{key: value})
        except InvalidInputError as exc:
            raise InvalidInputError(option, shown, exc.reason) from None
    if args.arrival_time is not None:
        try:
            problem = replace(problem, arrival_time_s=args.arrival_time)
        except InvalidInputError as exc:
            raise InvalidInputError("--arrival-time", args.arrival_time, exc.reason) from None
    return problem


def _check_output(option: str, path: Path | None):
    if path is not None and not path.parent.is_dir():
        raise InvalidInputError(option, str(path), f"directory {str(path.parent)!r} does not exist")


def main(argv=None) -> int:
    """Run ``bcbs-plan``; returns the exit status (0 safe, 1 no safe plan, 2 bad input)."""
    parser = _parser()
    args = parser.parse_args(argv)  # argparse itself exits 2 on a malformed command line
    out, err = sys.stdout, sys.stderr
    try:
        if args.list:
            return _list_scenarios(out)
        if args.scenario is None:
            parser.error("the SCENARIO argument is required (or --list)")
        from .core.scenario import load_scenario
        from .core.solver import SolverOptions, solve

        try:
            options = SolverOptions(optimizer=args.optimizer)
        except InvalidInputError as exc:
            raise InvalidInputError("--optimizer", args.optimizer, exc.reason) from None

        try:
            problem = load_scenario(args.scenario)
        except ScenarioError as exc:
            # Key-path errors do not say which file; file-level ones already do.
            where = "" if exc.field == "scenario" or str(args.scenario) in exc.field else f"{args.scenario}: "
            print(f"bcbs-plan: error: {where}{exc}", file=err)
            return EXIT_BAD_INPUT
        problem = _apply_overrides(problem, args)
        if args.budget is not None and not (math.isfinite(args.budget) and args.budget > 0):
            raise InvalidInputError("--budget", args.budget, "must be a finite number of seconds > 0")
        _check_output("--json", args.json)
        _check_output("--plot", args.plot)
        if args.plot is not None:
            from .plot import require_matplotlib
            require_matplotlib()
    except BcbsError as exc:
        print(f"bcbs-plan: error: {exc}", file=err)
        return EXIT_BAD_INPUT

    result = solve(problem, budget_s=args.budget, options=options)
    if result.status is SolveStatus.INVALID_INPUT:
        print(f"bcbs-plan: error: {result.message}", file=err)
        return EXIT_BAD_INPUT
    print(format_summary(problem, result, scenario=args.scenario), file=out)

    status = EXIT_SAFE if result.success and result.safe else EXIT_NO_SAFE_PLAN
    try:
        if args.json is not None:
            doc = result_to_json(problem, result, scenario=args.scenario)
            args.json.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")
            print(f"json        {args.json}", file=out)
        if args.plot is not None:
            if result.control_points and math.isfinite(result.T_s):
                from .plot import plot_result
                plot_result(problem, result, args.plot, title=Path(str(args.scenario)).stem)
                print(f"plot        {args.plot}", file=out)
            else:
                print("plot        skipped: the result has no trajectories", file=out)
    except OSError as exc:
        print(f"bcbs-plan: error: cannot write output: {exc}", file=err)
        return EXIT_BAD_INPUT
    except BcbsError as exc:
        print(f"bcbs-plan: error: {exc}", file=err)
        return EXIT_BAD_INPUT
    return status


if __name__ == "__main__":
    sys.exit(main())
