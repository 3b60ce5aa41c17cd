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

In a wind w (:mod:`bcbs_ros.core.wind`) the circle stays fixed to the ground and is
flown at the constant final *airspeed* V_a, so the ground speed varies around it: with
the tangent :math:`\hat t(\theta)` at angle :math:`\beta` from the horizontal wind
w_h (|w_h| = W) and the horizontal airspeed :math:`V = \sqrt{V_a^2 - w_z^2}`,
:math:`|V_g \hat t - w_h| = V` gives :math:`V_g = W\cos\beta + \sqrt{V^2 - W^2\sin^2\beta}`
and :math:`d\theta/ds = d\,V_g/R`. Since
:math:`1/V_g = (\sqrt{V^2 - W^2\sin^2\beta} - W\cos\beta)/(V^2 - W^2)`, the time to a
phase is closed-form, with E the incomplete elliptic integral of the second kind,

.. math:: s(\beta) = \frac{d\,R}{V^2 - W^2}\Big[V E(\beta \mid W^2/V^2) - W\sin\beta\Big]_{\beta_0}^{\beta},
    \qquad \text{period} = \frac{4 R V E(W^2/V^2)}{V^2 - W^2},

and the phase at a time is its inverse, found by safeguarded Newton steps (s is strictly
increasing with slope R / V_g). The radius is first sized for the highest ground speed
V_a + |w|, then grown until the exact inversion with the wind keeps bank, angle of attack,
thrust and acceleration within the limits at ``WIND_CHECK_SAMPLES`` phases round the
circle. Still air takes the formulas above unchanged.

numpy, and scipy.special for a circle in wind only: imported there, so that a node
flying in still air (and the planner's parameter module) starts without SciPy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .dynamics import invert
from .errors import InvalidInputError
from .vehicle import Vehicle
from .wind import ZERO_WIND, is_still, wind_vector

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
#: Phases at which a circle in wind is checked against the limits: bank, alpha and
#: thrust vary smoothly with the phase (period 2 pi), so 2-degree steps resolve their peaks.
WIND_CHECK_SAMPLES = 180
#: Newton steps of the phase at a time in wind (converges in a few; bisection guards it).
PHASE_NEWTON_STEPS = 40
#: Phase step below which the inversion stops, rad (a micrometre on a 1 km circle).
PHASE_TOL_RAD = 1e-12


@dataclass(frozen=True)
class LoiterCircle:
    """A level ground-fixed circle flown at constant airspeed.

    Attributes
    ----------
    center_m : ndarray (3,), ENU m (z = altitude of the circle).
    radius_m : R, m.
    speed_mps : V_a, the airspeed, m/s (the ground speed in still air).
    direction : +1 counter-clockwise, -1 clockwise (seen from above).
    phase0_rad : theta_0, angle of p_f - c from +x, rad.
    wind_mps : ndarray (3,), the wind it is flown in, m/s (still air by default).
    """

    center_m: np.ndarray
    radius_m: float
    speed_mps: float
    direction: int
    phase0_rad: float
    wind_mps: np.ndarray = field(default_factory=lambda: ZERO_WIND)

    @property
    def rate_radps(self) -> float:
        """omega = d V / R in still air, rad/s (the heading rate); in wind the mean rate
        d 2 pi / period_s."""
        if is_still(self.wind_mps):
            return self.direction * self.speed_mps / self.radius_m
        return self.direction * 2.0 * math.pi / self.period_s

    @property
    def period_s(self) -> float:
        """Time of one turn, s (module docstring for the closed form in wind)."""
        if is_still(self.wind_mps):
            return 2.0 * math.pi * self.radius_m / self.speed_mps
        V, W, _ = self._wind_terms()
        from scipy.special import ellipe
        return 4.0 * self.radius_m * V * float(ellipe(W * W / (V * V))) / (V * V - W * W)

    def _wind_terms(self):
        """(V, W, psi_w): horizontal airspeed m/s, horizontal wind speed m/s and its
        direction rad."""
        w = self.wind_mps
        return (math.sqrt(self.speed_mps**2 - w[2] ** 2), math.hypot(w[0], w[1]),
                math.atan2(w[1], w[0]))

    def _beta(self, theta):
        """Angle of the tangent at phase ``theta`` from the horizontal wind, rad."""
        return theta + self.direction * 0.5 * math.pi - self._wind_terms()[2]

    def _ground_speed(self, beta):
        """V_g (m/s) and dV_g/dbeta (m/s per rad) at tangent angles ``beta`` (k,)."""
        V, W, _ = self._wind_terms()
        root = np.sqrt(V * V - (W * np.sin(beta)) ** 2)
        vg = W * np.cos(beta) + root
        return vg, -W * np.sin(beta) * (1.0 + W * np.cos(beta) / root)

    def _time_to(self, beta):
        """F(beta) with s = d (F(beta) - F(beta_0)), s (module docstring)."""
        V, W, _ = self._wind_terms()
        from scipy.special import ellipeinc
        return self.radius_m * (V * ellipeinc(beta, W * W / (V * V)) - W * np.sin(beta)) / (V * V - W * W)

    def phase_at(self, s):
        """theta (rad), ndarray (k,), of the point reached ``s`` s (scalar or (k,)) after
        entering the circle: closed form in still air, the inverse of s(beta) in wind."""
        s = np.atleast_1d(np.asarray(s, dtype=float))
        if is_still(self.wind_mps):
            return self.phase0_rad + self.rate_radps * s
        d, period = self.direction, self.period_s
        turns = np.floor(s / period)
        rest = s - turns * period
        b0 = self._beta(self.phase0_rad)
        f0 = self._time_to(b0)
        lo, hi = np.zeros_like(s), np.full_like(s, 2.0 * math.pi)
        phi = 2.0 * math.pi * rest / period
        for _ in range(PHASE_NEWTON_STEPS):
            beta = b0 + d * phi
            err = d * (self._time_to(beta) - f0) - rest
            lo = np.where(err < 0.0, phi, lo)
            hi = np.where(err > 0.0, phi, hi)
            new = phi - err * self._ground_speed(beta)[0] / self.radius_m
            new = np.where((new > lo) & (new < hi), new, 0.5 * (lo + hi))
            done = np.all(np.abs(new - phi) <= PHASE_TOL_RAD)
            phi = new
            if done:
                break
        return self.phase0_rad + d * (phi + 2.0 * math.pi * turns)

    def sample(self, s):
        """Position (m), velocity (m/s), acceleration (m/s^2), each (k, 3), at ``s`` s
        after entering the circle (s may be a scalar or (k,)): ground-relative."""
        if not is_still(self.wind_mps):
            return self.at_phase(self.phase_at(s))
        s = np.atleast_1d(np.asarray(s, dtype=float))
        th = self.phase0_rad + self.rate_radps * s
        c, sn = np.cos(th), np.sin(th)
        z = np.zeros_like(s)
        R, w = self.radius_m, self.rate_radps
        pos = self.center_m + R * np.stack([c, sn, z], axis=1)
        vel = R * w * np.stack([-sn, c, z], axis=1)
        acc = -R * w * w * np.stack([c, sn, z], axis=1)
        return pos, vel, acc

    def at_phase(self, theta):
        """Position (m), ground velocity (m/s), acceleration (m/s^2), each (k, 3), at the
        phases ``theta`` (k,): p = c + R r_hat, p' = V_g t_hat,
        p'' = d V_g V_g'(beta) t_hat / R - V_g^2 r_hat / R."""
        th = np.atleast_1d(np.asarray(theta, dtype=float))
        c, sn, z = np.cos(th), np.sin(th), np.zeros_like(th)
        radial = np.stack([c, sn, z], axis=1)
        tangent = self.direction * np.stack([-sn, c, z], axis=1)
        vg, dvg = self._ground_speed(self._beta(th))
        R = self.radius_m
        pos = self.center_m + R * radial
        vel = vg[:, None] * tangent
        acc = (self.direction * vg * dvg / R)[:, None] * tangent - (vg * vg / R)[:, None] * radial
        return pos, vel, acc


def _feasible(circle: LoiterCircle, vehicle: Vehicle) -> bool:
    """Whether bank, alpha, thrust and |p''| are within the limits on a still-air
    ``circle`` (one state: the same all round)."""
    V, R = circle.speed_mps, circle.radius_m
    w = circle.direction * V / R
    fs = invert(np.array([[V, 0.0, 0.0]]), np.array([[0.0, V * w, 0.0]]), vehicle)
    return bool(abs(fs.alpha_rad[0]) <= vehicle.alpha_max_rad
                and vehicle.thrust_min_n <= fs.thrust_n[0] <= vehicle.thrust_max_n
                and abs(fs.phi_rad[0]) <= vehicle.phi_max_rad
                and V * V / R <= vehicle.a_max_mps2)


def _feasible_in_wind(circle: LoiterCircle, vehicle: Vehicle) -> bool:
    """Whether bank, alpha, thrust and |p''| stay within the limits all round ``circle``."""
    th = np.linspace(0.0, 2.0 * math.pi, WIND_CHECK_SAMPLES, endpoint=False)
    _, vel, acc = circle.at_phase(th)
    fs = invert(vel, acc, vehicle, wind_mps=circle.wind_mps)
    return bool(np.all(np.abs(fs.alpha_rad) <= vehicle.alpha_max_rad)
                and np.all((vehicle.thrust_min_n <= fs.thrust_n) & (fs.thrust_n <= vehicle.thrust_max_n))
                and np.all(np.abs(fs.phi_rad) <= vehicle.phi_max_rad)
                and np.all(fs.accel_mps2 <= vehicle.a_max_mps2))


def _circle_through(p, psi: float, R: float, V: float, direction: int, wind) -> LoiterCircle:
    """The circle of radius R through p, tangent to the horizontal heading psi there."""
    # The centre lies on the turn side: left of the heading for counter-clockwise.
    normal = direction * np.array([-math.sin(psi), math.cos(psi), 0.0])
    center = p + R * normal
    phase0 = math.atan2(p[1] - center[1], p[0] - center[0])
    return LoiterCircle(center_m=center, radius_m=float(R), speed_mps=V, direction=int(direction),
                        phase0_rad=phase0, wind_mps=wind)


def loiter_circle(final_position, final_velocity, vehicle: Vehicle, *, wind_mps=None,
                  direction: int = CLOCKWISE, bank_fraction: float = BANK_FRACTION) -> LoiterCircle:
    """The hold circle through ``final_position`` tangent to ``final_velocity``.

    Parameters
    ----------
    final_position : array_like (3,), p_f, ENU m.
    final_velocity : array_like (3,), ground velocity, m/s; the norm of its air-relative
        part (minus the wind) is the loiter airspeed V_a and its horizontal direction the
        entry track (must not be vertical).
    vehicle : limits (phi_max, a_max, alpha_max, thrust) and model.
    wind_mps : (3,) m/s, default still air: the circle is ground-fixed, flown at V_a,
        its radius sized for the ground speed V_a + |w| and checked all round.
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
    if not is_still(wind_mps):
        return _wind_circle(p, v, psi, vehicle, wind_vector(wind_mps), direction, bank)
    return _grown_circle(p, psi, V, V, direction, ZERO_WIND, bank, vehicle, _feasible)


def _wind_circle(p, v, psi: float, vehicle: Vehicle, wind: np.ndarray, direction: int,
                 bank: float) -> LoiterCircle:
    """:func:`loiter_circle` in a wind: airspeed |v - w|, radius sized for V_a + |w| and
    grown until :func:`_feasible_in_wind`; the sized circle if no radius is."""
    Va = float(np.linalg.norm(v - wind))
    W = float(np.linalg.norm(wind))
    if not W < Va:
        raise InvalidInputError("wind_mps", tuple(wind),
                                f"|w| = {W:g} m/s must be below the final airspeed {Va:g} m/s")
    return _grown_circle(p, psi, Va + W, Va, direction, wind, bank, vehicle, _feasible_in_wind)


def _grown_circle(p, psi: float, sizing_speed: float, airspeed: float, direction: int, wind,
                  bank: float, vehicle: Vehicle, feasible) -> LoiterCircle:
    """The circle through p tangent to psi, flown at ``airspeed`` (m/s): its radius sized
    for ``bank`` and a_max at ``sizing_speed`` (m/s), then grown by RADIUS_GROWTH until
    ``feasible(circle, vehicle)``; the sized circle if no radius is."""
    V2 = sizing_speed * sizing_speed
    R0 = max(V2 / (vehicle.gravity_mps2 * math.tan(bank)), V2 / vehicle.a_max_mps2)
    R = R0
    for _ in range(MAX_GROWTH_STEPS):
        circle = _circle_through(p, psi, R, airspeed, direction, wind)
        if feasible(circle, vehicle):
            return circle
        R *= RADIUS_GROWTH
    return _circle_through(p, psi, R0, airspeed, direction, wind)
