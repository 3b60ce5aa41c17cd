"""Parameter declaration for the bcbs_ros nodes: descriptors, ranges, validation.

Every parameter is a :class:`Param` with a description that states its unit and range;
:class:`ParameterBlock` declares a node's parameters in one call with a
``ParameterDescriptor`` each (``FloatingPointRange`` / ``IntegerRange`` where numeric), and
refuses any set - at start-up from ``--ros-args -p`` or later from a parameter client -
whose value is out of range, of the wrong type, or inconsistent with the others (for
example ``v_max_mps`` below ``v_min_mps``), with a reason naming the parameter and value.
A refused set keeps the old value.

Vehicle parameters use the public names of :meth:`bcbs_ros.core.vehicle.Vehicle.public_keys`
(angles in degrees, everything else SI).
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Callable, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.parameter import Parameter

from ..core.bernstein import MAX_DEGREE
from ..core.errors import InvalidInputError
from ..core.vehicle import Vehicle
from ..core.problem import UAV_ID_PATTERN, UAV_ID_RULE


@dataclass(frozen=True)
class Param:
    """One declared parameter.

    Attributes
    ----------
    name : parameter name.
    default : default value; its Python type fixes the parameter type: float, int, bool,
        str, list of str or list of float (a list default must not be empty).
    description : what it is, with its unit.
    low, high : inclusive numeric range (None: unbounded on that side).
    read_only : may only be set at start-up.
    size : required length of a list parameter (None: any length >= 1).
    """

    name: str
    default: object
    description: str
    low: float | None = None
    high: float | None = None
    read_only: bool = False
    size: int | None = None

    @property
    def kind(self) -> str:
        d = self.default
        if isinstance(d, bool):
            return "bool"
        if isinstance(d, int):
            return "int"
        if isinstance(d, float):
            return "float"
        if isinstance(d, str):
            return "str"
        if isinstance(d, (list, tuple)) and d and all(isinstance(x, str) for x in d):
            return "str_list"
        if isinstance(d, (list, tuple)) and d and all(isinstance(x, float) for x in d):
            return "float_list"
        raise TypeError(f"parameter {self.name}: unsupported default {d!r}")

    def range_text(self) -> str:
        if self.low is None and self.high is None:
            return ""
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return f" Range [{lo}, {hi}]."

    def descriptor(self) -> ParameterDescriptor:
        types = {"bool": ParameterType.PARAMETER_BOOL, "int": ParameterType.PARAMETER_INTEGER,
                 "float": ParameterType.PARAMETER_DOUBLE, "str": ParameterType.PARAMETER_STRING,
                 "str_list": ParameterType.PARAMETER_STRING_ARRAY,
                 "float_list": ParameterType.PARAMETER_DOUBLE_ARRAY}
        d = ParameterDescriptor(name=self.name, type=types[self.kind],
                                description=self.description + self.range_text(),
                                read_only=self.read_only)
        if self.kind == "float":
            # An integer given on the command line ("speedup:=10") is accepted for a
            # float parameter and checked here; the range below is for introspection
            # and for double values.
            d.dynamic_typing = True
            d.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if self.low is None else float(self.low),
                to_value=math.inf if self.high is None else float(self.high), step=0.0)]
        elif self.kind == "int" and (self.low is not None or self.high is not None):
            d.integer_range = [IntegerRange(
                from_value=-(2**63) if self.low is None else int(self.low),
                to_value=2**63 - 1 if self.high is None else int(self.high), step=1)]
        return d

    def check(self, value):
        """The value in its Python type, or InvalidInputError naming parameter and value."""
        kind = self.kind
        if kind == "float":
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidInputError(self.name, value, "must be a number")
            value = float(value)
            if not math.isfinite(value):
                raise InvalidInputError(self.name, value, "must be finite")
        elif kind == "int":
            if isinstance(value, bool) or not isinstance(value, int):
                raise InvalidInputError(self.name, value, "must be an integer")
        elif kind == "bool":
            if not isinstance(value, bool):
                raise InvalidInputError(self.name, value, "must be true or false")
        elif kind == "str":
            if not isinstance(value, str):
                raise InvalidInputError(self.name, value, "must be a string")
        elif kind in ("str_list", "float_list"):
            value = list(value) if value is not None and not isinstance(value, (str, bytes)) else value
            if not isinstance(value, list) or not value:
                raise InvalidInputError(self.name, value, "must be a non-empty list")
            if kind == "float_list":
                if any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
                       for x in value):
                    raise InvalidInputError(self.name, value, "must be a list of finite numbers")
                value = [float(x) for x in value]
            elif not all(isinstance(x, str) for x in value):
                raise InvalidInputError(self.name, value, "must be a list of strings")
            if self.size is not None and len(value) != self.size:
                raise InvalidInputError(self.name, value, f"must have {self.size} entries")
        if kind in ("float", "int"):
            if self.low is not None and value < self.low or self.high is not None and value > self.high:
                raise InvalidInputError(self.name, value, f"must be in [{self.low:g}, {self.high:g}]"
                                        if self.low is not None and self.high is not None
                                        else f"out of range:{self.range_text()}")
        return value


def _parameter_value(p: Parameter):
    if p.type_ == Parameter.Type.NOT_SET:
        return None
    v = p.value
    if p.type_ in (Parameter.Type.STRING_ARRAY, Parameter.Type.DOUBLE_ARRAY, Parameter.Type.INTEGER_ARRAY,
                   Parameter.Type.BOOL_ARRAY):
        return list(v)
    return v


class ParameterBlock:
    """A node's declared parameters with validation and a cache of the accepted values.

    Parameters
    ----------
    node : the rclpy Node (parameters are declared on it; the block does not own it).
    params : the Param list.
    validate : optional ``validate(values: dict) -> None`` for rules across parameters;
        raises InvalidInputError to refuse. Called with the complete candidate set.

    Raises
    ------
    rclpy.exceptions.InvalidParameterValueException (and friends) from ``__init__`` if an
    override given at start-up is refused; the message carries the reason.
    """

    def __init__(self, node, params: Sequence[Param], *,
                 validate: Callable[[dict], None] | None = None):
        self._node = node
        self._specs = {p.name: p for p in params}
        self._validate = validate
        self.values: dict = {}
        node.add_on_set_parameters_callback(self._on_set)
        node.declare_parameters("", [(p.name, list(p.default) if isinstance(p.default, tuple) else p.default,
                                      p.descriptor()) for p in params])
        self.values = {name: self._specs[name].check(_parameter_value(node.get_parameter(name)))
                       for name in self._specs}

    def __getitem__(self, name):
        return self.values[name]

    def _on_set(self, parameters) -> SetParametersResult:
        candidate = dict(self.values)
        try:
            for p in parameters:
                spec = self._specs.get(p.name)
                if spec is None:
                    continue  # use_sim_time and other parameters rclpy owns
                candidate[p.name] = spec.check(_parameter_value(p))
            if self._validate is not None and len(candidate) == len(self._specs):
                self._validate(candidate)
        except InvalidInputError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        # Accepted: cache now, since rclpy stores the values right after this returns.
        self.values = candidate
        return SetParametersResult(successful=True)

    def vehicle(self) -> Vehicle:
        """The Vehicle of the vehicle parameters (see :func:`vehicle_params`), cached until
        the next accepted set."""
        cached = getattr(self, "_vehicle", None)
        if cached is None or cached[0] is not self.values:
            cached = (self.values, vehicle_from_values(self.values))
            self._vehicle = cached
        return cached[1]


# --------------------------------------------------------------------------- vehicle

#: Description and range of each public vehicle key (Vehicle.public_keys()).
_VEHICLE_DOCS = {
    "mass_kg": ("Mass M, kg.", 0.01, 1e4),
    "wing_area_m2": ("Effective wing area S, m^2.", 1e-4, 1e3),
    "air_density": ("Air density rho, kg/m^3.", 0.01, 2.0),
    "gravity_mps2": ("Gravitational acceleration g, m/s^2.", 0.1, 30.0),
    "cd0": ("Zero-lift drag coefficient C_D0 (-).", 0.0, 1.0),
    "k_induced": ("Induced-drag factor K in C_D = C_D0 + K C_L^2 (-).", 0.0, 10.0),
    "cl_alpha": ("Lift slope C_L_alpha, 1/rad.", 0.1, 20.0),
    "v_min_mps": ("Minimum airspeed, m/s (below v_max_mps).", 0.1, 500.0),
    "v_max_mps": ("Maximum airspeed, m/s (above v_min_mps).", 0.1, 500.0),
    "a_max_mps2": ("Limit of the inertial acceleration |p''|, m/s^2.", 0.01, 200.0),
    "gamma_min_deg": ("Minimum flight-path angle, deg (positive climbing; below gamma_max_deg).", -89.0, 89.0),
    "gamma_max_deg": ("Maximum flight-path angle, deg (above gamma_min_deg).", -89.0, 89.0),
    "alpha_max_deg": ("Angle-of-attack limit |alpha|, deg (< 45: linear lift model).", 0.1, 44.9),
    "phi_max_deg": ("Roll limit |phi|, deg.", 0.1, 89.0),
    "thrust_min_n": ("Minimum thrust, N (below thrust_max_n).", 0.0, 1e5),
    "thrust_max_n": ("Maximum thrust, N (above thrust_min_n).", 0.001, 1e5),
}


def vehicle_params(base: Vehicle | None = None) -> list:
    """One Param per public vehicle key, defaults from ``base`` (default: paper Table 2)."""
    defaults = (base or Vehicle()).to_public_dict()
    out = []
    for key in Vehicle.public_keys():
        text, lo, hi = _VEHICLE_DOCS[key]
        out.append(Param(key, float(defaults[key]), "Vehicle: " + text, lo, hi))
    return out


def vehicle_from_values(values: dict) -> Vehicle:
    """Vehicle from a dict holding (at least) every public vehicle key."""
    return Vehicle.from_public_dict({k: values[k] for k in Vehicle.public_keys()}, where="parameter")


def validate_vehicle(values: dict) -> None:
    """Cross-parameter rules of the vehicle (e.g. v_min < v_max); raises InvalidInputError."""
    vehicle_from_values(values)


def uav_id_param(default: str = "uav1") -> Param:
    return Param("uav_id", default, "Id of this UAV, a ROS name; by default the last segment of the "
                 "node's namespace. Without a namespace the node runs in /<uav_id>; with one, they must "
                 "agree.", read_only=True)


#: A tf2 frame id as the nodes accept it: segments of letters, digits and '_' joined by
#: '/', no leading '/' (tf2 refuses one), not starting with a digit.
FRAME_ID_PATTERN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


def world_frame_param() -> Param:
    return Param("world_frame", "map", "The world frame (ENU, REP-103) of odometry poses, triggers, plans "
                 "and setpoints: messages are stamped with it, and odometry, triggers and plans in another "
                 "frame are refused. A tf2 frame id (no leading '/').", read_only=True)


def check_world_frame(value: str, name: str = "world_frame") -> None:
    if not FRAME_ID_PATTERN.match(value):
        raise InvalidInputError(name, value, "must be a frame id: segments of letters, digits and '_' "
                                "(not starting with a digit) joined by '/', no leading '/'")


def check_uav_id(value: str, name: str = "uav_id") -> None:
    if not UAV_ID_PATTERN.match(value):
        raise InvalidInputError(name, value, UAV_ID_RULE)


def wind_param(what: str) -> Param:
    """``wind_mps``: a constant wind (3 doubles), the velocity of the air mass over the
    ground; ``what`` says whose (an estimate, or the truth a simulator flies in)."""
    return Param("wind_mps", [0.0, 0.0, 0.0], f"{what} (wx, wy, wz): the velocity of the air mass over "
                 "the ground in world_frame, ENU, m/s; each component finite and |w| below the vehicle's "
                 "v_min_mps.", size=3)


def rate_param(default: float = 50.0, what: str = "Loop rate") -> Param:
    return Param("rate_hz", default, f"{what}, Hz of ROS time (sim time under use_sim_time).",
                 1.0, 1000.0, read_only=True)


DEGREE_PARAM_RANGE = (3, MAX_DEGREE)
