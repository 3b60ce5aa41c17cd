r"""Boundary states and the four fixed control points per axis (paper Eq. (9), (15), (16)).

With ``tau = t/T`` the end conditions on position and velocity fix, per axis,

.. math::

    P_0 = p_i, \quad P_1 = p_i + T \dot p_i / n, \quad
    P_{n-1} = p_f - T \dot p_f / n, \quad P_n = p_f,

so only ``P_2 .. P_{n-2}`` (n-3 per axis, ERRATA item 7) are free, and the fixed ones
depend linearly on the flight time T. A boundary state's speed and angles are
air-relative (what the autopilot holds); the curve is ground-relative, so in a wind w
the end derivatives are the ground velocities :math:`\dot p = v_a + w`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError
from .wind import ground_velocity


#: Largest |coordinate| of a boundary position, m: the same bound the plan message
#: puts on control points (msg_schemas/), 1000 km, far past any radio range.
MAX_COORDINATE_M = 1e6


@dataclass(frozen=True)
class BoundaryState:
    """Position and velocity of a UAV at one end of its trajectory.

    Attributes
    ----------
    position_m : tuple of 3 floats, ENU ``map`` frame, m (ground position).
    speed_mps : v > 0, m/s (airspeed; the ground speed in still air).
    flight_path_angle_rad : gamma, rad, positive climbing (air-relative).
    heading_rad : psi, rad, in the x-y plane from +x (east) toward +y (north): ENU yaw
        of the air-relative velocity.
    """

    position_m: tuple
    speed_mps: float
    flight_path_angle_rad: float = 0.0
    heading_rad: float = 0.0

    def __post_init__(self):
        try:
            p = tuple(float(c) for c in self.position_m)
        except (TypeError, ValueError):
            raise InvalidInputError("position_m", self.position_m, "must be 3 numbers") from None
        if len(p) != 3 or not all(math.isfinite(c) for c in p):
            raise InvalidInputError("position_m", self.position_m, "must be 3 finite numbers")
        if max(abs(c) for c in p) > MAX_COORDINATE_M:
            raise InvalidInputError("position_m", self.position_m,
                                    f"|coordinate| must be <= {MAX_COORDINATE_M:g} m (the plan message's bound)")
        object.__setattr__(self, "position_m", p)
        for name in ("speed_mps", "flight_path_angle_rad", "heading_rad"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise InvalidInputError(name, value, "must be a real number")
            if not math.isfinite(value):
                raise InvalidInputError(name, value, "must be finite")
            object.__setattr__(self, name, float(value))
        if self.speed_mps <= 0.0:
            raise InvalidInputError("speed_mps", self.speed_mps, "must be > 0")
        if abs(self.flight_path_angle_rad) >= math.pi / 2:
            raise InvalidInputError("flight_path_angle_rad", self.flight_path_angle_rad,
                                    "must be in (-pi/2, pi/2)")

    @property
    def position(self) -> np.ndarray:
        """Position, shape (3,), m."""
        return np.array(self.position_m)

    @property
    def velocity(self) -> np.ndarray:
        """Velocity ``v (cos g cos psi, cos g sin psi, sin g)`` (Eq. (1)), shape (3,), m/s."""
        g, psi, v = self.flight_path_angle_rad, self.heading_rad, self.speed_mps
        return v * np.array([math.cos(g) * math.cos(psi), math.cos(g) * math.sin(psi), math.sin(g)])

    def ground_velocity(self, wind_mps=None) -> np.ndarray:
        """:attr:`velocity` plus the wind (3,) m/s (default still air), shape (3,), m/s."""
        return ground_velocity(self.velocity, wind_mps)

    @classmethod
    def from_position_velocity(cls, position, velocity, *, field: str = "velocity",
                               position_field: str = "position_m") -> "BoundaryState":
        """From an ENU position (m) and velocity vector (m/s), each of shape (3,); errors
        name ``field`` (the velocity) or ``position_field`` (the position)."""
        vel = np.asarray(velocity, dtype=float).reshape(-1)
        if vel.shape != (3,) or not np.all(np.isfinite(vel)):
            raise InvalidInputError(field, velocity, "must be 3 finite numbers")
        speed = float(np.linalg.norm(vel))
        if speed <= 0.0:
            raise InvalidInputError(field, tuple(vel), "speed must be > 0 (a fixed-wing UAV cannot hover)")
        horizontal = math.hypot(vel[0], vel[1])
        try:
            return cls(position_m=tuple(float(c) for c in np.asarray(position, dtype=float).reshape(-1)),
                       speed_mps=speed,
                       flight_path_angle_rad=math.atan2(vel[2], horizontal),
                       heading_rad=math.atan2(vel[1], vel[0]))
        except InvalidInputError as exc:
            if exc.field != "position_m" or position_field == "position_m":
                raise
            raise InvalidInputError(position_field, exc.value, exc.reason) from None


def fixed_control_points(start: BoundaryState, goal: BoundaryState, degree: int, T: float, *,
                         wind_mps=None):
    """The four fixed control points of one axis set, Eq. (16).

    Parameters
    ----------
    start, goal : boundary states.
    degree : n >= 3 shared by the three axes, or 3 ints, the degree of the x, y and z
        curves.
    T : flight time, s.
    wind_mps : (3,) m/s, default still air.

    Returns
    -------
    ndarray, shape (4, 3): rows P_0, P_1, P_{n-1}, P_n, column = axis.
    """
    pi, pf = start.position, goal.position
    vi, vf = start.ground_velocity(wind_mps), goal.ground_velocity(wind_mps)
    n = np.asarray(degree, dtype=float)
    return np.array([pi, pi + T * vi / n, pf - T * vf / n, pf])


def fixed_points_affine(start: BoundaryState, goal: BoundaryState, degrees, *, wind_mps=None):
    """Fixed control points as an affine function of T: ``F(T) = F0 + T * F1``.

    Parameters
    ----------
    degrees : sequence of 3 ints, the degree of the x, y and z curves.
    wind_mps : (3,) m/s, default still air.

    Returns
    -------
    (F0, F1): each ndarray, shape (4, 3); row order P_0, P_1, P_{n-1}, P_n, column = axis.
    """
    pi, pf = start.position, goal.position
    vi, vf = start.ground_velocity(wind_mps), goal.ground_velocity(wind_mps)
    n = np.asarray(degrees, dtype=float)
    F0 = np.array([pi, pi, pf, pf])
    F1 = np.array([np.zeros(3), vi / n, -vf / n, np.zeros(3)])
    return F0, F1
