"""The scenario ``j3cub_case1``: paper case 1's geometry flown by the identified J3Cub.

Case 1's horizontal geometry is kept (three UAVs cross a 3 km circle to the opposite
point, a 6 km leg: a flight of a few minutes at the J3Cub's speeds); the climb is scaled
to what the J3Cub holds with the planner's worst-case thrust: from :data:`START_ALT_M` to
:data:`GOAL_ALT_M` (the identification's altitude is their middle), and the boundary
speed is :data:`SPEED_MPS`, inside [v_min, v_max]. E_d stays 300 m.
"""
from __future__ import annotations

import math

from pathlib import Path

from ..core.scenario import circle_problem, dump_scenario
from .identify import (GAMMA_MARGIN, IDLE_MARGIN, STALL_SPEED_MARGIN, THRUST_MARGIN, V_MAX_THRUST_SHARE,
                       Identification)

START_ALT_M, GOAL_ALT_M = 500.0, 700.0
SPEED_MPS = 26.0
#: Significant digits of the identified figures written to the file.
DIGITS = 4


def mission_altitude_m() -> float:
    """The altitude the vehicle is identified at: the middle of the climb, m."""
    return 0.5 * (START_ALT_M + GOAL_ALT_M)


def _rounded(vehicle):
    public = {k: float(f"{v:.{DIGITS}g}") for k, v in vehicle.to_public_dict().items()}
    return vehicle.from_public_dict(public)


def header(ident: Identification) -> str:
    """The comment block saying how each figure of the vehicle block was obtained."""
    lines = [
        "j3cub_case1: paper case 1's geometry (a 3 km circle crossed by three UAVs) flown by",
        f"JSBSim's J3Cub; climb {START_ALT_M:g} -> {GOAL_ALT_M:g} m, boundary speed {SPEED_MPS:g} m/s, E_d 300 m.",
        "Written by bench/identify_jsbsim.py (bcbs_ros.sim.identify) from JSBSim trims at "
        f"{ident.altitude_m:g} m:",
        "- mass_kg, wing_area_m2: JSBSim's inertia/mass-slugs and metrics/Sw-sqft; air_density: its",
        "  atmosphere at that altitude; gravity_mps2: standard.",
        f"- cl_alpha, cd0, k_induced: least squares over {len(ident.level)} level and {len(ident.turns)} "
        "steady-turn trims of JSBSim's",
        "  wind-axis lift and drag: C_L = C_La (alpha_b - alpha_0), C_D = C_D0 + K C_L^2; zero-lift body",
        f"  angle alpha_0 = {math.degrees(ident.alpha0_rad):.2f} deg (planner alpha = alpha_b - alpha_0); "
        f"residuals RMS C_L {ident.cl_rms:.3f}, C_D {ident.cd_rms:.4f}.",
        f"- v_min_mps: {STALL_SPEED_MARGIN:g} x the lowest level-trim speed {ident.stall_speed_mps:.2f} m/s; "
        f"v_max_mps: highest level trim needing <= {V_MAX_THRUST_SHARE:g} thrust_max.",
        f"- thrust_max_n: {THRUST_MARGIN:g} x the least full-throttle thrust over [v_min, v_max] "
        f"({ident.full_thrust_min_n:.0f} N); thrust_min_n:",
        f"  the largest idle thrust there ({ident.idle_thrust_max_n:.0f} N) + {IDLE_MARGIN:g} of the range "
        "(both worst cases: thrust varies with speed).",
        f"- alpha_max_deg: the lift line's alpha at C_L,max (level at the stall speed) / {STALL_SPEED_MARGIN:g}.",
        "- phi_max_deg: the steepest bank (grid up to 30 deg) trimmed at v_min with alpha <= alpha_max;",
        "  a_max_mps2: g tan(phi_max).",
        f"- gamma_max_deg / gamma_min_deg: {GAMMA_MARGIN:g} x the steepest steady climb "
        f"({math.degrees(ident.climb_rad):.2f} deg) / descent ({math.degrees(ident.descent_rad):.2f} deg)",
        "  of this model with the thrust limits.",
        f"Figures rounded to {DIGITS} significant digits.",
    ]
    return "".join(f"# {line}\n" for line in lines)


def write_scenario(ident: Identification, path) -> None:
    """Write j3cub_case1 to ``path``: the header, then the scenario as
    :func:`bcbs_ros.core.scenario.dump_scenario` writes it."""
    problem = circle_problem(3, start_alt_m=START_ALT_M, goal_alt_m=GOAL_ALT_M, speed_mps=SPEED_MPS,
                             vehicle=_rounded(ident.vehicle))
    description = ("Paper case 1's geometry flown by JSBSim's J3Cub (identified vehicle): three UAVs cross "
                   f"a 3 km circle, climbing {START_ALT_M:g} -> {GOAL_ALT_M:g} m at {SPEED_MPS:g} m/s; E_d 300 m.")
    dump_scenario(problem, path, name="j3cub_case1", description=description)
    path = Path(path)
    path.write_text(header(ident) + path.read_text(encoding="utf-8"), encoding="utf-8")
