"""A plan for one UAV as a function of time: the Bezier curve in tau = t / T.

This is what a follower evaluates onboard from the few coefficients it receives.
"""
from __future__ import annotations

import math

import numpy as np

from . import bernstein
from .dynamics import FlightState, invert
from .errors import InvalidInputError
from .vehicle import Vehicle


class BezierTrajectory:
    r"""Position, velocity, acceleration and controls of one UAV along its plan.

    :math:`p(t) = \sum_j B_{n,j}(t/T) P_j`, :math:`\dot p = p'(\tau)/T`,
    :math:`\ddot p = p''(\tau)/T^2` (ERRATA item 4).

    Parameters
    ----------
    control_points : array_like, shape (n+1, 3), ENU metres, n >= 1.
    duration_s : T > 0, s.

    Times passed to the methods are seconds from the plan epoch. Outside [0, T] the
    polynomial is extrapolated; holding or loitering there is the caller's choice.
    """

    def __init__(self, control_points, duration_s: float):
        P = np.array(control_points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 2:
            raise InvalidInputError("control_points", P.shape, "must have shape (n+1, 3) with n >= 1")
        if not np.all(np.isfinite(P)):
            k, a = (int(i) for i in np.argwhere(~np.isfinite(P))[0])
            raise InvalidInputError(f"control_points[{k}, {a}]", float(P[k, a]), "must be finite")
        if isinstance(duration_s, bool) or not math.isfinite(float(duration_s)) or float(duration_s) <= 0:
            raise InvalidInputError("duration_s", duration_s, "must be a finite number > 0")
        P.setflags(write=False)
        self._P = P
        self._T = float(duration_s)
        self._D1 = bernstein.derivative_control_points(P, 1)
        self._D2 = bernstein.derivative_control_points(P, 2) if P.shape[0] > 2 else np.zeros((1, 3))

    @property
    def control_points(self) -> np.ndarray:
        """Read-only, shape (n+1, 3), m."""
        return self._P

    @property
    def degree(self) -> int:
        return self._P.shape[0] - 1

    @property
    def duration_s(self) -> float:
        return self._T

    def sample(self, t_s):
        """Position (m), velocity (m/s) and acceleration (m/s^2) at times ``t_s``.

        Parameters
        ----------
        t_s : float or array_like (k,), seconds from the epoch.

        Returns
        -------
        (position, velocity, acceleration), each ndarray (k, 3).
        """
        tau = np.atleast_1d(np.asarray(t_s, dtype=float)) / self._T
        n = self.degree
        pos = bernstein.basis(n, tau) @ self._P
        vel = bernstein.basis(n - 1, tau) @ self._D1 / self._T
        acc = (bernstein.basis(n - 2, tau) @ self._D2 if n >= 2 else np.zeros_like(pos)) / self._T**2
        return pos, vel, acc

    def flight_state(self, t_s, vehicle: Vehicle, *, small_angle: bool = False,
                     wind_mps=None) -> FlightState:
        """Flight variables and controls (F_T, alpha, phi) at ``t_s``; arrays (k,).

        ``wind_mps`` (3,) m/s, default still air: the state is air-relative
        (:func:`bcbs_ros.core.dynamics.invert`)."""
        _, vel, acc = self.sample(t_s)
        return invert(vel, acc, vehicle, small_angle=small_angle, wind_mps=wind_mps)
