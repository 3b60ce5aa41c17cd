#!/usr/bin/env python3
"""Identify the planner's point-mass vehicle from JSBSim's J3Cub and write ``j3cub_case1``.

Runs :func:`bcbs_ros.sim.identify.identify` at the scenario's mission altitude (the
middle of its climb), prints the trims, the fits, the propeller map and the vehicle with
how each figure was obtained, and writes ``bcbs_ros/scenarios/j3cub_case1.yaml``
(:mod:`bcbs_ros.sim.j3cub_case`) and the identification the autopilot reads
(``bcbs_ros/sim/j3cub_identification.json``). Needs the ``jsbsim`` extra.

Usage: ``python bench/identify_jsbsim.py [--scenario PATH] [--altitude M] [--docs [PAGE]]``;
``--docs`` alone writes docs/bench/jsbsim_identification.md.
"""
from __future__ import annotations

import argparse
import math
import sys

import docs_page  # bench/ is on sys.path when run as a script

from bcbs_ros.sim import identify as ident_mod
from bcbs_ros.sim.j3cub_case import mission_altitude_m, write_scenario

DOCS_PAGE = "docs/bench/jsbsim_identification.md"
SCENARIO = "bcbs_ros/scenarios/j3cub_case1.yaml"
IDENTIFICATION = "bcbs_ros/sim/" + ident_mod.PACKAGED


def print_trims(ident) -> None:
    print("| trim | airspeed m/s | bank deg | alpha_b deg | C_L | C_D | thrust N | throttle | elevator |")
    print("|---|---|---|---|---|---|---|---|---|")
    s = ident.vehicle.wing_area_m2
    for kind, points in (("level", ident.level), ("turn", ident.turns)):
        for p in points:
            print(f"| {kind} | {p.speed_mps:.1f} | {math.degrees(p.bank_rad):.0f} | {math.degrees(p.alpha_body_rad):.2f} | "
                  f"{p.lift_n / (p.qbar_pa * s):.3f} | {p.drag_n / (p.qbar_pa * s):.4f} | {p.thrust_n:.0f} | "
                  f"{p.throttle:.3f} | {p.elevator:.3f} |")


def print_map(prop) -> None:
    print("Steady thrust (N) by throttle (rows) and airspeed (columns, m/s):\n")
    print("| throttle | " + " | ".join(f"{v:.0f}" for v in prop.speeds_mps) + " |")
    print("|---|" + "---|" * len(prop.speeds_mps))
    for x, row in zip(prop.throttles, prop.thrust_n):
        print(f"| {x:.1f} | " + " | ".join(f"{t:.0f}" for t in row) + " |")


def run(args) -> int:
    ident = ident_mod.identify(args.altitude)
    print(f"JSBSim J3Cub at {ident.altitude_m:g} m.\n")
    print_trims(ident)
    print(f"\nFits: C_L = {ident.vehicle.cl_alpha:.4f} (alpha_b - ({math.degrees(ident.alpha0_rad):.3f} deg)), "
          f"RMS residual {ident.cl_rms:.4f}; C_D = {ident.vehicle.cd0:.5f} + {ident.vehicle.k_induced:.5f} C_L^2, "
          f"RMS residual {ident.cd_rms:.5f}. Lowest level trim (stall) {ident.stall_speed_mps:.2f} m/s.\n")
    print_map(ident.propeller)
    print(f"\nWorst cases over [v_min, v_max]: least full-throttle thrust {ident.full_thrust_min_n:.0f} N, "
          f"largest idle thrust {ident.idle_thrust_max_n:.0f} N. Steepest steady climb / descent of the model "
          f"with the thrust limits: {math.degrees(ident.climb_rad):.2f} / {math.degrees(ident.descent_rad):.2f} deg.\n")
    print("| vehicle field | value |\n|---|---|")
    for key, value in ident.vehicle.to_public_dict().items():
        print(f"| {key} | {value:.4g} |")
    print("\nHow each figure is obtained, and what the point-mass model leaves out (module "
          "bcbs_ros.sim.identify):\n")
    print("\n".join(line.strip() for line in (ident_mod.__doc__ or "").splitlines()[2:] if line.strip()))
    if args.scenario:
        write_scenario(ident, docs_page.page_path(args.scenario))
        print(f"\nScenario written: {args.scenario}")
    if args.save:
        ident.save(docs_page.page_path(args.save))
        print(f"Identification written (the autopilot's propeller map, elevator trims, alpha_0): {args.save}")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default=SCENARIO, help=f"scenario file to write ('' for none; default {SCENARIO})")
    parser.add_argument("--save", default=IDENTIFICATION,
                        help=f"identification JSON to write ('' for none; default {IDENTIFICATION})")
    parser.add_argument("--altitude", type=float, default=mission_altitude_m(),
                        help="altitude of the trims, m above sea level (default: the scenario's mid-climb)")
    return docs_page.parse_and_run(parser, run, page=DOCS_PAGE, title="JSBSim J3Cub: the identified point-mass vehicle",
                                   script=__file__, argv=argv)


if __name__ == "__main__":
    sys.exit(main())
