r"""Identify the planner's point-mass vehicle (:class:`bcbs_ros.core.vehicle.Vehicle`) from a
JSBSim aircraft (the J3Cub) at one altitude.

What is measured in JSBSim, and how each field follows:

* **mass, wing area**: JSBSim's ``inertia/mass-slugs`` and ``metrics/Sw-sqft``; air density
  ``atmosphere/rho-slugs_ft3`` at the altitude (the planner holds it constant).
* **lift and drag**: straight level trims over the speed range and steady-turn trims at
  a few banks (JSBSim's ``do_trim``), each giving the wind-axis aerodynamic forces
  (``forces/fwz-aero-lbs`` lift, ``forces/fwx-aero-lbs`` drag), the dynamic pressure and
  the body angle of attack alpha_b. Least squares: :math:`C_L = C_{L\alpha}(\alpha_b -
  \alpha_0)` gives the slope and the zero-lift body angle alpha_0 (the planner's alpha is
  measured from the zero-lift line, alpha = alpha_b - alpha_0); :math:`C_D = C_{D0} + K C_L^2`
  gives the drag polar.
* **stall speed**: the lowest speed at which a straight level trim exists (bisection);
  ``v_min`` is it times :data:`STALL_SPEED_MARGIN`.
* **propeller map**: thrust along the engine axis at throttle settings x airspeeds, each
  the steady state of the engine and propeller with the airframe held at its level trim
  (JSBSim's initial condition re-applied every frame while the engine settles). The
  planner's thrust limits are the worst case over [v_min, v_max]: ``thrust_max`` the least
  full-throttle thrust times :data:`THRUST_MARGIN`, ``thrust_min`` the largest idle
  thrust (at least 0) plus :data:`IDLE_MARGIN` of the thrust range.
* **v_max**: the highest trimmed level speed needing at most :data:`V_MAX_THRUST_SHARE`
  of the planner's thrust_max, so that a plan on v_max keeps thrust for corrections.
* **alpha_max**: the alpha of the fitted lift line at C_L,max (the lift coefficient of
  level flight at the stall speed), divided by STALL_SPEED_MARGIN: level flight at v_min
  keeps a load-factor margin of STALL_SPEED_MARGIN before alpha_max.
* **phi_max**: the largest bank of the :data:`TURN_BANKS_DEG` grid whose steady turn trims
  at v_min with alpha within alpha_max; **a_max** g tan(phi_max) (the acceleration of
  that level turn); **gamma_max / gamma_min**: the steepest climb and descent of the
  identified model with the planner's thrust limits at the best speed, times
  :data:`GAMMA_MARGIN`.

Left out by the point-mass model, and covered by those margins and by the autopilot's
feedback: thrust varies with speed and settles with the engine's lag (the constant limits
are the worst case), the control surfaces and the engine respond with lags, lift also
depends on propwash, pitch rate and Reynolds number, the thrust axis is the body axis (at
alpha_b, not alpha, from the velocity), and the aircraft flies with a little sideslip.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path

import numpy as np

from ..core.vehicle import Vehicle
from .aircraft import Aircraft, TrimError
from .units import FT2_M2, SLUG_KG

#: The J3Cub identification shipped with the package (beside this module), written by
#: bench/identify_jsbsim.py with the scenario j3cub_case1.
PACKAGED = "j3cub_identification.json"
#: v_min / v_stall (the customary 1.3 of approach speeds would leave too little range).
STALL_SPEED_MARGIN = 1.25
#: thrust_max / the least full-throttle thrust over the speed range.
THRUST_MARGIN = 0.85
#: (thrust_min - the largest idle thrust) / (thrust_max - that idle thrust).
IDLE_MARGIN = 0.05
#: Share of thrust_max a level flight at v_max may need.
V_MAX_THRUST_SHARE = 0.6
#: gamma limits / the steepest steady climb or descent the identified model allows.
GAMMA_MARGIN = 0.7
#: Speeds of the level trims, m/s (those below the trimmable speed are skipped).
LEVEL_SPEEDS_MPS = tuple(float(v) for v in range(18, 47, 2))
#: Banks of the steady-turn trims, deg; their speeds are TURN_SPEEDS_MPS. Up to 30 deg,
#: the customary limit of a trainer: near the stall speed JSBSim's J3Cub runs out of
#: elevator to trim steeper turns.
TURN_BANKS_DEG = (10.0, 15.0, 20.0, 25.0, 30.0)
TURN_SPEEDS_MPS = (22.0, 26.0, 30.0, 34.0)
#: Throttle settings of the propeller map.
MAP_THROTTLES = (0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
#: Seconds of JSBSim time the engine gets to settle at each map point (its speed
#: settles with a time constant well inside it; idle is the slowest).
MAP_SETTLE_S = 10.0


@dataclass(frozen=True)
class TrimPoint:
    """One JSBSim trim: airspeed (m/s), bank (rad, Eq. (1) sign), body angle of attack
    (rad), lift and drag (N, wind axes), thrust (N, engine axis), dynamic pressure (Pa),
    and the trimmed commands throttle, elevator, aileron, rudder (normalised)."""

    speed_mps: float
    bank_rad: float
    alpha_body_rad: float
    lift_n: float
    drag_n: float
    thrust_n: float
    qbar_pa: float
    throttle: float
    elevator: float
    aileron: float
    rudder: float


@dataclass(frozen=True)
class PropellerMap:
    """Steady thrust F(throttle, airspeed), N: ``thrust_n[i, j]`` at ``throttles[i]`` (m,)
    and ``speeds_mps[j]`` (k,); bilinear in between, clamped at the edges."""

    throttles: tuple
    speeds_mps: tuple
    thrust_n: tuple

    def _column(self, speed_mps: float) -> np.ndarray:
        table = np.asarray(self.thrust_n)
        return np.array([np.interp(speed_mps, self.speeds_mps, row) for row in table])

    def thrust(self, throttle: float, speed_mps: float) -> float:
        """Steady thrust at a throttle setting and airspeed, N."""
        return float(np.interp(throttle, self.throttles, self._column(speed_mps)))

    def throttle_for(self, thrust_n: float, speed_mps: float) -> float:
        """The throttle in [0, 1] whose steady thrust at this airspeed is ``thrust_n``
        (thrust grows with throttle; outside the map, the end setting)."""
        column = np.maximum.accumulate(self._column(speed_mps))  # guard a flat, noisy idle end
        return float(np.interp(thrust_n, column, self.throttles))


@dataclass(frozen=True)
class Identification:
    """The identified vehicle and what it came from.

    vehicle : the planner's Vehicle. alpha0_rad : zero-lift body angle of attack (rad;
    alpha_b = alpha + alpha0). altitude_m : where it was measured. stall_speed_mps :
    lowest level trim speed. cl_rms, cd_rms : root-mean-square residuals of the two
    fits (-). level, turns : the trims used (tuples of TrimPoint). propeller : the
    thrust map. climb_rad, descent_rad : steepest steady climb / descent of the model
    with the thrust limits (before GAMMA_MARGIN). full_thrust_min_n, idle_thrust_max_n :
    worst cases of the map over [v_min, v_max], N.
    """

    vehicle: Vehicle
    alpha0_rad: float
    altitude_m: float
    stall_speed_mps: float
    cl_rms: float
    cd_rms: float
    level: tuple
    turns: tuple
    propeller: PropellerMap
    climb_rad: float
    descent_rad: float
    full_thrust_min_n: float
    idle_thrust_max_n: float

    def to_dict(self) -> dict:
        """JSON-ready mapping (vehicle in its public spelling); :meth:`from_dict` inverts it."""
        out = {f.name: getattr(self, f.name) for f in fields(self)}
        out["vehicle"] = self.vehicle.to_public_dict()
        out["level"] = [asdict(p) for p in self.level]
        out["turns"] = [asdict(p) for p in self.turns]
        out["propeller"] = asdict(self.propeller)
        return out

    @classmethod
    def from_dict(cls, data: dict) -> "Identification":
        """The Identification that :meth:`to_dict` wrote."""
        values = dict(data)
        values["vehicle"] = Vehicle.from_public_dict(data["vehicle"])
        values["level"] = tuple(TrimPoint(**p) for p in data["level"])
        values["turns"] = tuple(TrimPoint(**p) for p in data["turns"])
        prop = data["propeller"]
        values["propeller"] = PropellerMap(throttles=tuple(prop["throttles"]), speeds_mps=tuple(prop["speeds_mps"]),
                                           thrust_n=tuple(tuple(row) for row in prop["thrust_n"]))
        return cls(**values)

    def save(self, path) -> None:
        """Write :meth:`to_dict` as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n", encoding="utf-8")

    @classmethod
    def load(cls, path=None) -> "Identification":
        """Read a saved identification; default the packaged J3Cub one (:data:`PACKAGED`)."""
        path = Path(path) if path is not None else Path(__file__).with_name(PACKAGED)
        return cls.from_dict(json.loads(path.read_text(encoding="utf-8")))

    def elevator_trim(self, speed_mps: float) -> float:
        """Level-trim elevator command at an airspeed (interpolated over the level trims)."""
        return float(np.interp(speed_mps, [p.speed_mps for p in self.level], [p.elevator for p in self.level]))


def trim_point(aircraft: Aircraft, altitude_m: float, speed_mps: float, bank_rad: float = 0.0) -> TrimPoint:
    """Trim straight level (bank 0) or in a steady level turn; TrimError if none."""
    aircraft.set_initial([0.0, 0.0, altitude_m], speed_mps, 0.0, 0.0, phi_rad=bank_rad)
    aircraft.trim(turn=bank_rad != 0.0)
    lift, drag, qbar, _ = aircraft.aero_forces()
    s = aircraft.state()
    throttle, elevator, aileron, rudder = aircraft.controls()
    return TrimPoint(speed_mps=s.airspeed_mps, bank_rad=s.phi_rad, alpha_body_rad=s.alpha_rad,
                     lift_n=lift, drag_n=drag, thrust_n=s.thrust_n, qbar_pa=qbar, throttle=throttle,
                     elevator=elevator, aileron=aileron, rudder=rudder)


def settled_thrust(aircraft: Aircraft, altitude_m: float, speed_mps: float, throttle: float,
                   settle_s: float = MAP_SETTLE_S) -> float:
    """Thrust (N) once the engine settles at ``throttle`` with the airframe held at its
    level trim at ``speed_mps`` (the initial condition re-applied each frame)."""
    trim_point(aircraft, altitude_m, speed_mps)
    aircraft.fdm["fcs/throttle-cmd-norm"] = throttle
    for _ in range(int(round(settle_s / aircraft.dt_s))):
        aircraft.fdm.run_ic()
        aircraft.step()
    return aircraft.state().thrust_n


def stall_speed(aircraft: Aircraft, altitude_m: float, low: float = 10.0, high: float = 25.0,
                tol_mps: float = 0.05) -> float:
    """Lowest airspeed with a straight level trim, m/s (bisection; ``high`` must trim)."""
    trim_point(aircraft, altitude_m, high)
    while high - low > tol_mps:
        mid = 0.5 * (low + high)
        try:
            trim_point(aircraft, altitude_m, mid)
            high = mid
        except TrimError:
            low = mid
    return high


def fit_aero(points, wing_area_m2: float) -> tuple:
    """Least squares on trims: returns (cl_alpha 1/rad, alpha0 rad, cd0, K, cl_rms, cd_rms)."""
    alpha = np.array([p.alpha_body_rad for p in points])
    cl = np.array([p.lift_n / (p.qbar_pa * wing_area_m2) for p in points])
    cd = np.array([p.drag_n / (p.qbar_pa * wing_area_m2) for p in points])
    (slope, offset), *_ = np.linalg.lstsq(np.stack([alpha, np.ones_like(alpha)], axis=1), cl, rcond=None)
    (cd0, k), *_ = np.linalg.lstsq(np.stack([np.ones_like(cl), cl**2], axis=1), cd, rcond=None)
    cl_rms = float(np.sqrt(np.mean((slope * alpha + offset - cl) ** 2)))
    cd_rms = float(np.sqrt(np.mean((cd0 + k * cl**2 - cd) ** 2)))
    return float(slope), float(-offset / slope), float(cd0), float(k), cl_rms, cd_rms


def steady_path_angles(vehicle: Vehicle, thrust_n: float, speeds) -> np.ndarray:
    """Steady flight-path angles of the point-mass model at constant thrust, rad, shape
    of ``speeds``: sin(gamma) = (F_T - D) / (M g), D with the lift of level flight."""
    v = np.asarray(speeds, dtype=float)
    qs = 0.5 * vehicle.air_density * v**2 * vehicle.wing_area_m2
    weight = vehicle.mass_kg * vehicle.gravity_mps2
    drag = qs * (vehicle.cd0 + vehicle.k_induced * (weight / qs) ** 2)
    return np.arcsin(np.clip((thrust_n - drag) / weight, -1.0, 1.0))


def bank_limit(aircraft: Aircraft, altitude_m: float, speed_mps: float, alpha0_rad: float,
               alpha_max_rad: float) -> float:
    """Largest bank of TURN_BANKS_DEG whose steady level turn at ``speed_mps`` trims with
    alpha (from the zero-lift line) within ``alpha_max_rad``, rad (the smallest bank
    of the grid if none does)."""
    best = math.radians(TURN_BANKS_DEG[0])
    for bank in TURN_BANKS_DEG:
        try:
            point = trim_point(aircraft, altitude_m, speed_mps, math.radians(bank))
        except TrimError:
            break
        if point.alpha_body_rad - alpha0_rad > alpha_max_rad:
            break
        best = math.radians(bank)
    return best


def identify(altitude_m: float = 600.0, *, model: str = "J3Cub") -> Identification:
    """Run every trim and map point of the module docstring at ``altitude_m`` (m above sea
    level) and return the identified vehicle. Takes a few seconds of CPU."""
    aircraft = Aircraft(model)
    level = []
    for v in LEVEL_SPEEDS_MPS:
        try:
            level.append(trim_point(aircraft, altitude_m, v))
        except TrimError:
            continue
    # Trims fly no time, so no fuel burns: the planner's mass is the aircraft as loaded.
    mass_kg, wing_area_m2 = aircraft["inertia/mass-slugs"] * SLUG_KG, aircraft["metrics/Sw-sqft"] * FT2_M2
    v_stall = stall_speed(aircraft, altitude_m)
    v_min = STALL_SPEED_MARGIN * v_stall
    turns = []
    for v in TURN_SPEEDS_MPS:
        for bank in TURN_BANKS_DEG:
            try:
                turns.append(trim_point(aircraft, altitude_m, v, math.radians(bank)))
            except TrimError:
                continue
    cla, alpha0, cd0, k, cl_rms, cd_rms = fit_aero(level + turns, wing_area_m2)
    rho = aircraft.aero_forces()[3]
    cl_max = mass_kg * Vehicle().gravity_mps2 / (0.5 * rho * v_stall**2 * wing_area_m2)
    alpha_max = cl_max / cla / STALL_SPEED_MARGIN
    speeds = [p.speed_mps for p in level]
    engine = Aircraft(model)  # its own fuel: the map's engine runs do not lighten the trims' aircraft
    table = tuple(tuple(settled_thrust(engine, altitude_m, v, x) for v in speeds) for x in MAP_THROTTLES)
    prop = PropellerMap(throttles=MAP_THROTTLES, speeds_mps=tuple(speeds), thrust_n=table)
    base = Vehicle(mass_kg=mass_kg, wing_area_m2=wing_area_m2, air_density=rho,
                   cd0=cd0, k_induced=k, cl_alpha=cla, v_min_mps=v_min, v_max_mps=max(speeds),
                   alpha_max_rad=alpha_max)
    # Worst cases over the range; v_max depends on thrust_max, which depends on the range:
    # the full-throttle thrust varies slowly with speed, so two passes settle it.
    v_max = max(speeds)
    for _ in range(2):
        in_range = [j for j, v in enumerate(speeds) if v_min <= v <= v_max]
        full_min = min(table[-1][j] for j in in_range)
        idle_max = max(0.0, max(table[0][j] for j in in_range))
        thrust_max = THRUST_MARGIN * full_min
        thrust_min = idle_max + IDLE_MARGIN * (thrust_max - idle_max)
        fits = [p.speed_mps for p in level if p.speed_mps >= v_min and p.thrust_n <= V_MAX_THRUST_SHARE * thrust_max]
        v_max = max(fits)
    base = base.with_changes(v_max_mps=v_max, thrust_max_n=thrust_max, thrust_min_n=thrust_min)
    grid = np.linspace(v_min, v_max, 50)
    climb = float(np.max(steady_path_angles(base, thrust_max, grid)))
    descent = float(np.min(steady_path_angles(base, thrust_min, grid)))
    phi_max = bank_limit(aircraft, altitude_m, v_min, alpha0, alpha_max)
    vehicle = base.with_changes(
        gamma_max_rad=GAMMA_MARGIN * climb, gamma_min_rad=GAMMA_MARGIN * descent, phi_max_rad=phi_max,
        a_max_mps2=base.gravity_mps2 * math.tan(phi_max))
    return Identification(vehicle=vehicle, alpha0_rad=alpha0, altitude_m=altitude_m, stall_speed_mps=v_stall,
                          cl_rms=cl_rms, cd_rms=cd_rms, level=tuple(level), turns=tuple(turns), propeller=prop,
                          climb_rad=climb, descent_rad=descent, full_thrust_min_n=full_min,
                          idle_thrust_max_n=idle_max)
