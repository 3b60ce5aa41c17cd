r"""The hold after a plan ends: a level coordinated circle through the final point.

Fixed-wing aircraft cannot stop, so when a plan's flight time T is over the follower
loiters, as PX4 Hold mode and ArduPlane LOITER do: a horizontal circle through the final
point p_f, entered tangentially along the final heading, flown at the final speed V.
Its radius is the smallest a level coordinated turn allows at a bank of
``BANK_FRACTION * phi_max``,

.. math:: R = \frac{V^2}{g \tan(\phi)}, \qquad a = V^2 / R \le a_{max},

grown (by ``RADIUS_GROWTH`` steps) until the exact inversion of Eq. (1) on the circle
also keeps the angle of attack and the thrust within their limits. The circle is
level: a non-zero final flight-path angle is levelled by the follower's tracking.

With s = t - T >= 0, centre c, direction d (+1 counter-clockwise seen from above,
-1 clockwise), omega = d V / R and theta(s) = theta_0 + omega s:

.. math::

    p(s) = c + R(\cos\theta, \sin\theta, 0), \quad
    \dot p = R\omega(-\sin\theta, \cos\theta, 0), \quad
    \ddot p = -R\omega^2(\cos\theta, \sin\theta, 0).

numpy only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .dynamics import invert
from .errors import InvalidInputError
from .vehicle import Vehicle

#: Share of the roll limit the loiter uses: the rest is left to the tracking feedback
#: (wind, errors), as autopilots keep a margin below their bank limit in a hold.
BANK_FRACTION = 0.8
#: Radius growth per step while alpha or thrust would exceed their limits on the circle.
RADIUS_GROWTH = 1.1
#: Steps before giving up on alpha/thrust (1.1^60 ~ 300x the bank-limited radius).
MAX_GROWTH_STEPS = 60
#: Clockwise seen from above, the default of PX4 and ArduPlane.
CLOCKWISE = -1
COUNTER_CLOCKWISE = 1


@dataclass(frozen=True)
class LoiterCircle:
    """A level circle flown at constant speed.

    Attributes
    ----------
    center_m : ndarray (3,), ENU m (z = altitude of the circle).
    radius_m : R, m.
    speed_mps : V, m/s.
    direction : +1 counter-clockwise, -1 clockwise (seen from above).
    phase0_rad : theta_0, angle of p_f - c from +x, rad.
    """

    center_m: np.ndarray
    radius_m: float
    speed_mps: float
    direction: int
    phase0_rad: float

    @property
    def rate_radps(self) -> float:
        """omega = d V / R, rad/s (the heading rate)."""
        return self.direction * self.speed_mps / self.radius_m

    @property
    def period_s(self) -> float:
        return 2.0 * math.pi * self.radius_m / self.speed_mps

    def sample(self, s):
        """Position (m), velocity (m/s), acceleration (m/s^2), each (k, 3), at ``s`` s
        after entering the circle (s may be a scalar or (k,))."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        th = self.phase0_rad + self.rate_radps * s
        c, sn = np.cos(th), np.sin(th)
        z = np.zeros_like(s)
        R, w = self.radius_m, self.rate_radps
        pos = self.center_m + R * np.stack([c, sn, z], axis=1)
        vel = R * w * np.stack([-sn, c, z], axis=1)
        acc = -R * w * w * np.stack([c, sn, z], axis=1)
        return pos, vel, acc


def _feasible(V: float, R: float, direction: int, vehicle: Vehicle) -> bool:
    w = direction * V / R
    fs = invert(np.array([[V, 0.0, 0.0]]), np.array([[0.0, V * w, 0.0]]), vehicle)
    return bool(abs(fs.alpha_rad[0]) <= vehicle.alpha_max_rad
                and vehicle.thrust_min_n <= fs.thrust_n[0] <= vehicle.thrust_max_n
                and abs(fs.phi_rad[0]) <= vehicle.phi_max_rad
                and V * V / R <= vehicle.a_max_mps2)


def loiter_circle(final_position, final_velocity, vehicle: Vehicle, *,
                  direction: int = CLOCKWISE, bank_fraction: float = BANK_FRACTION) -> LoiterCircle:
    """The hold circle through ``final_position`` tangent to ``final_velocity``.

    Parameters
    ----------
    final_position : array_like (3,), p_f, ENU m.
    final_velocity : array_like (3,), m/s; its norm is the loiter speed V and its
        horizontal direction the entry heading (must not be vertical).
    vehicle : limits (phi_max, a_max, alpha_max, thrust) and model.
    direction : CLOCKWISE (-1, default) or COUNTER_CLOCKWISE (+1).
    bank_fraction : share of phi_max used, in (0, 1].

    Returns
    -------
    LoiterCircle. If no radius keeps alpha and thrust within limits (the speed itself
    is outside what the vehicle can hold), the bank-limited circle is returned and the
    follower's controls saturate.
    """
    p = np.asarray(final_position, dtype=float).reshape(-1)
    v = np.asarray(final_velocity, dtype=float).reshape(-1)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidInputError("final_position", final_position, "must be 3 finite numbers (m)")
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InvalidInputError("final_velocity", final_velocity, "must be 3 finite numbers (m/s)")
    if direction not in (CLOCKWISE, COUNTER_CLOCKWISE):
        raise InvalidInputError("direction", direction, "must be -1 (clockwise) or +1 (counter-clockwise)")
    if not 0.0 < bank_fraction <= 1.0:
        raise InvalidInputError("bank_fraction", bank_fraction, "must be in (0, 1]")
    V = float(np.linalg.norm(v))
    vh = math.hypot(v[0], v[1])
    if V <= 0.0 or vh < 1e-6 * V:
        raise InvalidInputError("final_velocity", tuple(v), "needs a horizontal component to set the heading")
    psi = math.atan2(v[1], v[0])
    bank = bank_fraction * vehicle.phi_max_rad
    R = max(V * V / (vehicle.gravity_mps2 * math.tan(bank)), V * V / vehicle.a_max_mps2)
    R0 = R
    for _ in range(MAX_GROWTH_STEPS):
        if _feasible(V, R, direction, vehicle):
            break
        R *= RADIUS_GROWTH
    else:
        R = R0
    # The centre lies on the turn side: left of the heading for counter-clockwise.
    normal = direction * np.array([-math.sin(psi), math.cos(psi), 0.0])
    center = p + R * normal
    phase0 = math.atan2(p[1] - center[1], p[0] - center[0])
    return LoiterCircle(center_m=center, radius_m=float(R), speed_mps=V, direction=int(direction),
                        phase0_rad=phase0)
