"""Scenario files (YAML) in and out: the planning problem as a person writes it.

A scenario is a mapping with these keys (units in the key names, angles in degrees,
positions in the ENU ``map`` frame, z up)::

    name: case1                      # optional, text
    description: ...                 # optional, text
    separation_m: 300.0              # optional, E_d in m (default 300, ERRATA item 8)
    degree: 6                        # optional, int or [n_x, n_y, n_z] (default 6)
    nodes: 100                       # optional, m, LGL nodes per UAV (default 100)
    wind_mps: [0.0, 0.0, 0.0]        # optional, constant wind [wx, wy, wz], ENU m/s
    arrival_time_s: 220.0            # optional, time on target: T fixed (s); default: minimum T
    no_fly_zones:                    # optional, vertical cylinders (z bounds optional)
      - {center_m: [0.0, 0.0], radius_m: 1000.0, z_min_m: 0.0, z_max_m: 5000.0}
    vehicle:                         # optional, Table 2 for every key left out
      mass_kg: 2.6
      wing_area_m2: 0.2589
      air_density: 1.225
      gravity_mps2: 9.81
      cd0: 0.01631
      k_induced: 0.04525
      cl_alpha: 4.2                  # 1/rad
      v_min_mps: 18.0
      v_max_mps: 32.0
      a_max_mps2: 10.0
      gamma_min_deg: -20.0
      gamma_max_deg: 30.0
      alpha_max_deg: 10.0
      phi_max_deg: 24.0
      thrust_min_n: 0.0
      thrust_max_n: 10.0
    uavs:                            # required, one entry per UAV
      - id: uav1                     # a ROS name token: the UAV's namespace
        start: {position_m: [0.0, 3000.0, 3000.0], speed_mps: 25.0,
                flight_path_angle_deg: 0.0, heading_deg: -90.0}
        goal:  {position_m: [0.0, -3000.0, 4000.0], speed_mps: 25.0,
                flight_path_angle_deg: 0.0, heading_deg: -90.0}
        vehicle: {thrust_max_n: 6.0} # optional, overrides the top-level vehicle
        degree: [6, 6, 8]            # optional, overrides the top-level degree

``heading_deg`` is psi, in the x-y plane from +x (east) toward +y (north) (ENU yaw);
``flight_path_angle_deg`` is gamma, positive climbing. Every start and goal key is
required: a heading that silently defaults to east is a worse failure than a refusal.
``speed_mps``, ``heading_deg`` and ``flight_path_angle_deg`` are **air-relative** (what
the autopilot holds and the limits apply to); positions are ground positions. The wind
(the air mass's velocity over the ground) must stay below every UAV's v_min.

Every refusal is a :class:`~bcbs_ros.core.errors.ScenarioError` whose ``field`` is the
dotted key path (``uavs[1].start.speed_mps``) and whose message shows the value; YAML
syntax errors give the line and column. Nothing else escapes the loader.

YAML 1.1 (PyYAML) reads ``1e3`` and ``1.0e3`` as text; this loader reads them as the
numbers a person means (YAML 1.2 rule), and refuses duplicate keys, which PyYAML would
silently resolve to the last one.
"""
from __future__ import annotations

import difflib
import importlib.resources
import math
import os
import re
from pathlib import Path

import numpy as np
import yaml

from .bernstein import MAX_DEGREE
from .boundary import MAX_COORDINATE_M, BoundaryState
from .errors import InvalidInputError, ScenarioError
from .limits import boundary_limit_violation
from .problem import DEFAULT_DEGREE, DEFAULT_NODES, DEFAULT_SEPARATION_M, UAV_ID_PATTERN, UAV_ID_RULE, Problem, UavSpec
from .numbers import is_number
from .scenario_yaml import ScenarioDumper, parse_yaml
from .vehicle import Vehicle
from .wind import check_wind, is_still
from .zones import check_ends_outside, zone_to_dict, zones_from_list

__all__ = ["load_scenario", "read_scenario", "scenario_from_dict", "scenario_to_dict", "dump_scenario",
           "list_scenarios", "circle_problem", "MAX_FILE_BYTES"]

#: Scenario files are a few kB; refusing anything far larger keeps a stray path (a log,
#: a binary) from being parsed into memory.
MAX_FILE_BYTES = 1 << 20

_TOP_KEYS = ("name", "description", "separation_m", "degree", "nodes", "wind_mps", "vehicle", "no_fly_zones",
             "uavs", "arrival_time_s")
_UAV_KEYS = ("id", "start", "goal", "vehicle", "degree")
_END_KEYS = ("position_m", "speed_mps", "flight_path_angle_deg", "heading_deg")
# Angles are written in the fewest significant digits (at least this many) that map
# back to the same radians, so a value read as degrees comes back as the same text.
_DEGREE_DIGITS = 12
# degrees(radians(d)) lands within a few ulps of d; look that far for an exact preimage.
_ULP_SEARCH = 8


# ----------------------------------------------------------------------- validation

def _number(value, path: str, *, positive=False, non_negative=False) -> float:
    """A finite real number (YAML int or float), optionally > 0 or >= 0."""
    if not is_number(value):
        raise ScenarioError(path, value, "must be a number")
    try:
        x = float(value)
    except OverflowError:
        raise ScenarioError(path, value, "is beyond the range of a float") from None
    if not math.isfinite(x):
        raise ScenarioError(path, value, "must be finite")
    if positive and x <= 0.0:
        raise ScenarioError(path, value, "must be > 0")
    if non_negative and x < 0.0:
        raise ScenarioError(path, value, "must be >= 0")
    return x


def _integer(value, path: str, lo: int, hi: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ScenarioError(path, value, "must be an integer")
    if not lo <= int(value) <= hi:
        raise ScenarioError(path, value, f"must be in [{lo}, {hi}]")
    return int(value)


def _text(value, path: str) -> str:
    if not isinstance(value, str):
        raise ScenarioError(path, value, "must be text (quote it)")
    return value


def _mapping(value, path: str, keys, required=()) -> dict:
    """A mapping whose keys are all in ``keys`` and include every one of ``required``."""
    if not isinstance(value, dict):
        raise ScenarioError(path, value, "must be a mapping (key: value)")
    for key in value:
        if key not in keys:
            close = difflib.get_close_matches(str(key), keys, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ScenarioError(f"{path}.{key}" if path else str(key), value[key],
                                f"unknown key{hint} (known: {', '.join(keys)})")
    for key in required:
        if key not in value:
            raise ScenarioError(f"{path}.{key}" if path else key, None, "required key is missing")
    return value


def _degree(value, path: str) -> tuple:
    if isinstance(value, (list, tuple)):
        if len(value) != 3:
            raise ScenarioError(path, value, "must be an integer or a list of 3 integers [n_x, n_y, n_z]")
        return tuple(_integer(d, f"{path}[{k}]", 3, MAX_DEGREE) for k, d in enumerate(value))
    return (_integer(value, path, 3, MAX_DEGREE),) * 3


def _vehicle(value, path: str, base: Vehicle) -> Vehicle:
    keys = Vehicle.public_keys()
    data = _mapping(value, path, keys)
    for key, x in data.items():
        _number(x, f"{path}.{key}")
    try:
        return Vehicle.from_public_dict(dict(data), base=base, where=path)
    except InvalidInputError as exc:
        raise _respell_vehicle_error(exc, path) from None


def _respell_vehicle_error(exc: InvalidInputError, path: str) -> ScenarioError:
    """The core reports radians fields; the user wrote degree keys: say it their way."""
    field, value, reason = exc.field, exc.value, exc.reason
    respelled = False
    renames = dict(Vehicle.DEGREE_FIELDS, flight_path_angle_deg="flight_path_angle_rad", heading_deg="heading_rad")
    for deg_key, rad_key in renames.items():
        if rad_key in field:
            field, respelled = field.replace(rad_key, deg_key), True
    if respelled:
        if is_number(value):
            value = _round_degrees(math.degrees(value))
        elif isinstance(value, tuple) and all(is_number(v) for v in value):
            value = tuple(_round_degrees(math.degrees(v)) for v in value)
        reason = reason.replace("pi/2", "90 deg").replace("pi/4", "45 deg")
    return ScenarioError(field, value, reason)


def _wind(value, uavs) -> tuple:
    """The ``wind_mps`` list as 3 floats, below the v_min of every UAV's vehicle."""
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ScenarioError("wind_mps", value, "must be a list of 3 numbers [wx, wy, wz] (m/s)")
    wind = tuple(_number(c, f"wind_mps[{k}]") for k, c in enumerate(value))
    try:
        for u in uavs:
            check_wind(wind, u.vehicle)
    except InvalidInputError as exc:
        raise ScenarioError("wind_mps", value, exc.reason) from None
    return wind


def _boundary(value, path: str, vehicle: Vehicle) -> BoundaryState:
    data = _mapping(value, path, _END_KEYS, required=_END_KEYS)
    pos = data["position_m"]
    if not isinstance(pos, (list, tuple)) or len(pos) != 3:
        raise ScenarioError(f"{path}.position_m", pos, "must be a list of 3 numbers [x, y, z] (m)")
    position = tuple(_number(c, f"{path}.position_m[{k}]") for k, c in enumerate(pos))
    for k, c in enumerate(position):
        if abs(c) > MAX_COORDINATE_M:
            raise ScenarioError(f"{path}.position_m[{k}]", pos[k],
                                f"|coordinate| must be <= {MAX_COORDINATE_M:g} m (the plan message's bound)")
    speed = _number(data["speed_mps"], f"{path}.speed_mps", positive=True)
    gamma_deg = _number(data["flight_path_angle_deg"], f"{path}.flight_path_angle_deg")
    # A boundary speed or climb angle outside the envelope has no feasible plan; saying
    # so here names the key, where the solver could only report "infeasible".
    bad = boundary_limit_violation(speed, math.radians(gamma_deg), vehicle)
    if bad is not None and bad.quantity == "speed":
        raise ScenarioError(f"{path}.speed_mps", data["speed_mps"],
                            f"outside the vehicle's speed limits [{vehicle.v_min_mps:g}, "
                            f"{vehicle.v_max_mps:g}] m/s: no feasible plan exists")
    if bad is not None:
        lo, hi = (_round_degrees(math.degrees(vehicle.gamma_min_rad)),
                  _round_degrees(math.degrees(vehicle.gamma_max_rad)))
        raise ScenarioError(f"{path}.flight_path_angle_deg", data["flight_path_angle_deg"],
                            f"outside the vehicle's limits [{lo:g}, {hi:g}] deg: "
                            "no feasible plan exists")
    heading_deg = _number(data["heading_deg"], f"{path}.heading_deg")
    return BoundaryState(position_m=position, speed_mps=speed,
                         flight_path_angle_rad=math.radians(gamma_deg),
                         heading_rad=math.radians(heading_deg))


def scenario_from_dict(data, *, where: str = "scenario") -> Problem:
    """Build and validate a :class:`Problem` from a scenario mapping (layout: module doc).

    Parameters
    ----------
    data : the parsed YAML document (mapping).
    where : names the document in errors about the document as a whole (a file path).

    Raises
    ------
    ScenarioError : ``field`` is the dotted key path, the message shows the value.
    """
    if data is None:
        raise ScenarioError(where, None, "the scenario is empty")
    if not isinstance(data, dict):
        raise ScenarioError(where, data, "must be a mapping with a 'uavs' key")
    top = _mapping(data, "", _TOP_KEYS, required=("uavs",))
    for key in ("name", "description"):
        if key in top:
            _text(top[key], key)
    separation = _number(top.get("separation_m", DEFAULT_SEPARATION_M), "separation_m", positive=True)
    nodes = _integer(top.get("nodes", DEFAULT_NODES), "nodes", 10, 2000)
    degree = _degree(top.get("degree", DEFAULT_DEGREE), "degree")
    vehicle = _vehicle(top.get("vehicle", {}), "vehicle", Vehicle())
    zones = zones_from_list(top.get("no_fly_zones", []), ScenarioError)

    uavs_in = top["uavs"]
    if not isinstance(uavs_in, (list, tuple)) or not uavs_in:
        raise ScenarioError("uavs", uavs_in, "must be a non-empty list of UAVs")
    uavs, first_index = [], {}
    for i, entry in enumerate(uavs_in):
        path = f"uavs[{i}]"
        u = _mapping(entry, path, _UAV_KEYS, required=("id", "start", "goal"))
        uid = _text(u["id"], f"{path}.id")
        if not UAV_ID_PATTERN.match(uid):
            raise ScenarioError(f"{path}.id", uid, f"{UAV_ID_RULE} (it becomes the UAV's namespace)")
        if uid in first_index:
            raise ScenarioError(f"{path}.id", uid, f"duplicate of uavs[{first_index[uid]}].id")
        first_index[uid] = i
        veh = _vehicle(u["vehicle"], f"{path}.vehicle", vehicle) if "vehicle" in u else vehicle
        deg = _degree(u["degree"], f"{path}.degree") if "degree" in u else degree
        start = _boundary(u["start"], f"{path}.start", veh)
        goal = _boundary(u["goal"], f"{path}.goal", veh)
        try:
            uavs.append(UavSpec(id=uid, start=start, goal=goal, vehicle=veh, degree=deg))
        except InvalidInputError as exc:  # a UavSpec check this loader does not repeat
            raise _respell_vehicle_error(
                InvalidInputError(exc.field.replace(f"uav[{uid}]", path), exc.value, exc.reason), path) from None

    # The Problem refuses these too, but by UAV id; say it by key path.
    for end in ("start", "goal"):
        for i, a in enumerate(uavs):
            for j in range(i):
                d = float(np.linalg.norm(getattr(a, end).position - getattr(uavs[j], end).position))
                if d < separation:
                    raise ScenarioError(
                        f"uavs[{i}].{end}.position_m", list(getattr(a, end).position_m),
                        f"is {d:.1f} m from uavs[{j}].{end}.position_m, closer than "
                        f"separation_m = {separation:g}: no separated plan exists")
    check_ends_outside(zones, uavs, by_index=True, error=ScenarioError)
    wind = _wind(top.get("wind_mps", [0.0, 0.0, 0.0]), uavs)
    arrival = top.get("arrival_time_s")
    if arrival is not None:
        arrival = _number(arrival, "arrival_time_s", positive=True)
    try:
        return Problem(uavs=tuple(uavs), separation_m=separation, nodes=nodes, wind_mps=wind,
                       arrival_time_s=arrival, no_fly_zones=zones)
    except InvalidInputError as exc:  # pragma: no cover - every case is checked above
        raise ScenarioError(exc.field, exc.value, exc.reason) from None


# ------------------------------------------------------------------------- loading

def _packaged_dir():
    return importlib.resources.files("bcbs_ros") / "scenarios"


def _natural_key(name: str):
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def list_scenarios() -> list:
    """Names of the packaged scenarios (``case1``, ``case1_nofly``, ``case5`` ... ``case13``), in order."""
    names = [entry.name[:-5] for entry in _packaged_dir().iterdir()
             if entry.name.endswith(".yaml") and entry.is_file()]
    return sorted(names, key=_natural_key)


def _read_text(path, label: str) -> str:
    try:
        with open(path, "rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ScenarioError("scenario", label, f"cannot be read: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ScenarioError("scenario", label, f"is larger than {MAX_FILE_BYTES} bytes: not a scenario file")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError("scenario", label, f"is not UTF-8 text (byte {exc.start})") from None


def read_scenario(source):
    """The parsed, not yet validated, document of a scenario file or packaged name.

    Parameters
    ----------
    source : str or os.PathLike. An existing file wins; otherwise a name from
        :func:`list_scenarios` (with or without ``.yaml``).

    Returns
    -------
    (data, label): the YAML document (usually a dict) and the name errors use for it.

    Raises
    ------
    ScenarioError : unreadable or missing file, or bad YAML (with the line).
    """
    if not isinstance(source, (str, os.PathLike)):
        raise ScenarioError("scenario", source, "must be a file path or a packaged scenario name")
    path = Path(source)
    if path.is_file():
        label = str(path)
        text = _read_text(path, label)
    else:
        name = str(source)
        name = name[:-5] if name.endswith(".yaml") else name
        if os.sep in name or (os.altsep and os.altsep in name) or name not in list_scenarios():
            raise ScenarioError("scenario", str(source),
                                "no such file, and not a packaged scenario "
                                f"(packaged: {', '.join(list_scenarios())})")
        label = f"{name}.yaml"
        text = (_packaged_dir() / label).read_text(encoding="utf-8")
    return parse_yaml(text, label), label


def load_scenario(source) -> Problem:
    """Load and validate a scenario from a file path or a packaged scenario name.

    Parameters
    ----------
    source : str or os.PathLike, as for :func:`read_scenario`.

    Returns
    -------
    Problem.

    Raises
    ------
    ScenarioError : unreadable or missing file, bad YAML (with the line), or bad content
        (the dotted key path and the value).
    """
    data, label = read_scenario(source)
    return scenario_from_dict(data, where=label)


# ------------------------------------------------------------------------- writing

def _round_degrees(x: float) -> float:
    """x (degrees) to 12 significant digits, for messages."""
    return float(f"{x:.12g}") + 0.0  # + 0.0 turns -0.0 into 0.0


def _write_degrees(angle_rad: float) -> float:
    """The shortest decimal degree value whose radians are exactly ``angle_rad``.

    A value read as degrees is written back as it was typed (30.0, not
    29.999999999999996); math.radians does not reach every double, so about one angle
    in ten that never came from degrees is written 1 ulp off.
    """
    d = math.degrees(angle_rad)
    for digits in range(_DEGREE_DIGITS, 18):
        candidate = float(f"{d:.{digits}g}")
        if math.radians(candidate) == angle_rad:
            return candidate + 0.0
    lo = hi = d
    for _ in range(_ULP_SEARCH):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        for candidate in (lo, hi):
            if math.radians(candidate) == angle_rad:
                return candidate + 0.0
    return d + 0.0


def _boundary_dict(b: BoundaryState) -> dict:
    return {"position_m": [float(c) for c in b.position_m],
            "speed_mps": b.speed_mps,
            "flight_path_angle_deg": _write_degrees(b.flight_path_angle_rad),
            "heading_deg": _write_degrees(b.heading_rad)}


def _vehicle_dict(v: Vehicle) -> dict:
    out = v.to_public_dict()
    for key, rad_key in Vehicle.DEGREE_FIELDS.items():
        out[key] = _write_degrees(getattr(v, rad_key))
    return out


def _degree_value(degree: tuple):
    return degree[0] if len(set(degree)) == 1 else list(degree)


def scenario_to_dict(problem: Problem, *, name: str | None = None,
                     description: str | None = None) -> dict:
    """The scenario mapping of ``problem``; :func:`scenario_from_dict` inverts it.

    The most common vehicle and degree go to the top level; a UAV that differs gets
    its own ``vehicle`` (only the keys that differ) or ``degree``. Angles are written in
    degrees, in the fewest digits that give the same radians back: values that came from
    degrees round-trip as typed, nine in ten others exactly, the rest to 1 ulp.
    """
    if not isinstance(problem, Problem):
        raise InvalidInputError("problem", problem, "must be a Problem")
    out = {}
    if name is not None:
        out["name"] = _text(name, "name")
    if description is not None:
        out["description"] = _text(description, "description")
    vehicles = [u.vehicle for u in problem.uavs]
    degrees = [u.degree for u in problem.uavs]
    common_vehicle = max(vehicles, key=vehicles.count)
    common_degree = max(degrees, key=degrees.count)
    out["separation_m"] = problem.separation_m
    out["degree"] = _degree_value(common_degree)
    out["nodes"] = problem.nodes
    if not is_still(problem.wind_mps):  # still air is the default: files stay as they were
        out["wind_mps"] = [c + 0.0 for c in problem.wind_mps]
    if problem.arrival_time_s is not None:
        out["arrival_time_s"] = problem.arrival_time_s
    if problem.no_fly_zones:
        out["no_fly_zones"] = [zone_to_dict(z) for z in problem.no_fly_zones]
    base = _vehicle_dict(common_vehicle)
    out["vehicle"] = base
    out["uavs"] = []
    for u in problem.uavs:
        entry = {"id": u.id, "start": _boundary_dict(u.start), "goal": _boundary_dict(u.goal)}
        if u.vehicle != common_vehicle:
            entry["vehicle"] = {k: v for k, v in _vehicle_dict(u.vehicle).items() if base[k] != v}
        if u.degree != common_degree:
            entry["degree"] = _degree_value(u.degree)
        out["uavs"].append(entry)
    return out


def dump_scenario(problem: Problem, path, *, name: str | None = None,
                  description: str | None = None) -> None:
    """Write ``problem`` as a scenario file that :func:`load_scenario` reads back equal."""
    text = yaml.dump(scenario_to_dict(problem, name=name, description=description),
                     Dumper=ScenarioDumper, sort_keys=False, allow_unicode=True, width=100)
    Path(path).write_text(text, encoding="utf-8")


# -------------------------------------------------------------------- generated

def circle_problem(n_uavs: int, *, radius_m: float = 3000.0, start_alt_m: float = 3000.0,
                   goal_alt_m: float = 4000.0, speed_mps: float = 25.0,
                   separation_m: float = DEFAULT_SEPARATION_M, degree=DEFAULT_DEGREE,
                   nodes: int = DEFAULT_NODES, vehicle: Vehicle | None = None) -> Problem:
    """N UAVs evenly spaced on a circle, each flying to the diametrically opposite point.

    UAV k (id ``uav{k+1}``, k = 0 .. N-1) starts at azimuth ``theta_k = 90 - 360 k / N``
    degrees (the first on +y, then clockwise, as in the paper's Table 1), position
    ``(R cos theta_k, R sin theta_k, start_alt_m)``, and ends at
    ``(-R cos theta_k, -R sin theta_k, goal_alt_m)``, level, at ``speed_mps`` both ends,
    heading ``theta_k + 180`` degrees (along the diameter) both ends. Every path meets
    every other over the centre: the cooperative problem is all separation.

    With N = 3 this is case 1 up to the paper's rounding (2.60 km for 3 cos 30 = 2.598 km).
    Positions are rounded to 1 micrometre so that cos 90 deg writes as 0.

    Parameters
    ----------
    n_uavs : N >= 1.
    radius_m : R > 0, m. start_alt_m, goal_alt_m : z at start and goal, m.
    speed_mps : boundary speed, m/s. separation_m : E_d, m.
    degree : int or 3 ints. nodes : m. vehicle : default Table 2.
    """
    if isinstance(n_uavs, bool) or not isinstance(n_uavs, (int, np.integer)) or n_uavs < 1:
        raise InvalidInputError("n_uavs", n_uavs, "must be an integer >= 1")
    for field_name, value in (("radius_m", radius_m), ("start_alt_m", start_alt_m),
                              ("goal_alt_m", goal_alt_m)):
        if not is_number(value) or not math.isfinite(value):
            raise InvalidInputError(field_name, value, "must be a finite number")
    if radius_m <= 0:
        raise InvalidInputError("radius_m", radius_m, "must be > 0")
    vehicle = Vehicle() if vehicle is None else vehicle
    uavs = []
    for k in range(int(n_uavs)):
        # Degrees first, radians once: the headings then round-trip through a file exactly.
        theta_deg = 90.0 - 360.0 * k / n_uavs
        heading_deg = (theta_deg + 180.0) % 360.0
        heading_deg = heading_deg - 360.0 if heading_deg > 180.0 else heading_deg
        c, s = math.cos(math.radians(theta_deg)), math.sin(math.radians(theta_deg))
        xy = (round(radius_m * c, 6) + 0.0, round(radius_m * s, 6) + 0.0)
        start = BoundaryState((xy[0], xy[1], float(start_alt_m)), speed_mps, 0.0,
                              math.radians(heading_deg))
        goal = BoundaryState((-xy[0] + 0.0, -xy[1] + 0.0, float(goal_alt_m)), speed_mps, 0.0,
                             math.radians(heading_deg))
        uavs.append(UavSpec(id=f"uav{k + 1}", start=start, goal=goal, vehicle=vehicle, degree=degree))
    return Problem(uavs=tuple(uavs), separation_m=separation_m, nodes=nodes)
