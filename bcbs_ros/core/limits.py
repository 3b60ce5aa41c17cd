"""The one check of a boundary state against the vehicle's speed and climb limits.

A start or goal whose speed lies outside [v_min, v_max] or whose flight-path angle lies
outside [gamma_min, gamma_max] has no feasible plan: the curve's end derivatives are
fixed by it. Every place that takes a boundary state (the problem, scenario files, the
CLI, the planner's triggers) asks this function, and words the answer in its own
vocabulary (its field names and units), so the rule itself lives here once. The speed
and angle are air-relative (:mod:`bcbs_ros.core.wind`): the limits are the airframe's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .vehicle import Vehicle


@dataclass(frozen=True)
class LimitViolation:
    """A boundary quantity outside the vehicle's limits.

    Attributes
    ----------
    quantity : ``"speed"`` (m/s) or ``"flight_path_angle"`` (rad).
    value : the offending value, in that unit.
    lower, upper : the vehicle's limits of that quantity, same unit.
    """

    quantity: str
    value: float
    lower: float
    upper: float

    @property
    def unit(self) -> str:
        return "m/s" if self.quantity == "speed" else "rad"

    def describe(self) -> str:
        """E.g. ``speed 35 m/s outside [18, 32] m/s``; angles in degrees for reading."""
        if self.quantity == "speed":
            return f"speed {self.value:g} m/s outside [{self.lower:g}, {self.upper:g}] m/s"
        deg = math.degrees
        return (f"flight-path angle {deg(self.value):.2f} deg outside "
                f"[{deg(self.lower):.2f}, {deg(self.upper):.2f}] deg")


def boundary_limit_violation(speed_mps: float, flight_path_angle_rad: float,
                             vehicle: Vehicle) -> LimitViolation | None:
    """The first limit a boundary state breaks (speed first), or None if it is flyable.

    Parameters
    ----------
    speed_mps : airspeed at the boundary, m/s.
    flight_path_angle_rad : air-relative flight-path angle there, rad (positive climbing).
    vehicle : whose ``v_min_mps``, ``v_max_mps``, ``gamma_min_rad``, ``gamma_max_rad`` apply.

    A NaN value is outside every interval and so is reported.
    """
    if not vehicle.v_min_mps <= speed_mps <= vehicle.v_max_mps:
        return LimitViolation("speed", float(speed_mps), vehicle.v_min_mps, vehicle.v_max_mps)
    if not vehicle.gamma_min_rad <= flight_path_angle_rad <= vehicle.gamma_max_rad:
        return LimitViolation("flight_path_angle", float(flight_path_angle_rad),
                              vehicle.gamma_min_rad, vehicle.gamma_max_rad)
    return None
