"""A JSBSim flight without ROS: the autopilot on one aircraft, commanded by a function of time.

:func:`start_trimmed` places an aircraft trimmed at a velocity (in a wind) and hands the
autopilot the lateral trims; :func:`fly` runs JSBSim frames with the autopilot, calling
``command_at(t_s)`` for the follower's command each frame, and records the flight. The
``sim_jsbsim`` node does the same stepping against ``/clock``; the tests and
``bench/jsbsim_flight.py`` use this loop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.dynamics import invert
from ..core.plan import UavFlight
from .aircraft import Aircraft, AircraftState
from .autopilot import Autopilot, Command

#: Frames between two recorded samples (JSBSim runs at 120 Hz: 10 Hz records).
RECORD_EVERY = 12


@dataclass(frozen=True)
class FlightRecord:
    """Samples of a flight, k of them.

    t_s (k,) JSBSim time from the start, s; position_m, commanded_m (k, 3) ENU flown and
    commanded; flown (k, 3): thrust N, alpha rad (body alpha minus the identified
    zero-lift angle), phi rad (Eq. (1) sign) as JSBSim flew them; aimed (k, 3): the same
    controls the autopilot aimed at; feedforward (k, 3): the command's feedforward (NaN
    where none).
    """

    t_s: np.ndarray
    position_m: np.ndarray
    commanded_m: np.ndarray
    flown: np.ndarray
    aimed: np.ndarray
    feedforward: np.ndarray

    @property
    def tracking_error_m(self) -> np.ndarray:
        """|p - p_c| per sample, m, shape (k,)."""
        return np.linalg.norm(self.position_m - self.commanded_m, axis=1)


class PlannedCommands:
    """A follower's commands for one UAV of a plan, tabulated at JSBSim's frame times.

    ``flight`` is the UAV's :class:`~bcbs_ros.core.plan.UavFlight` (its curve, then its
    loiter circle, as the follower flies them); the table holds position, velocity,
    acceleration and the feedforward (the inversion of Eq. (1) at the vehicle of
    ``flight``, in the still air the plan assumes, or at the air velocity in ``wind_mps``)
    at t = 0, dt, 2 dt, ... < duration_s from the plan's epoch. Calling it with t (s)
    returns the :class:`Command` of the frame at or before t.
    """

    def __init__(self, flight: UavFlight, duration_s: float, dt_s: float, wind_mps=(0.0, 0.0, 0.0)):
        t = np.arange(0.0, duration_s, dt_s)
        T = flight.plan.duration_s
        on_curve = t <= T
        p, v, a = flight.trajectory.sample(np.minimum(t, T))
        if not np.all(on_curve):
            lp, lv, la = flight.loiter.sample(t[~on_curve] - T)
            p[~on_curve], v[~on_curve], a[~on_curve] = lp, lv, la
        fs = invert(v - np.asarray(wind_mps, dtype=float), a, flight.vehicle)
        self.dt_s = dt_s
        self.position_m, self.velocity_mps, self.acceleration_mps2 = p, v, a
        self.feedforward = np.stack([fs.thrust_n, fs.alpha_rad, fs.phi_rad], axis=1)

    def __call__(self, t_s: float) -> Command:
        k = min(max(int(t_s / self.dt_s + 1e-6), 0), len(self.position_m) - 1)
        return Command(self.position_m[k], self.velocity_mps[k], self.acceleration_mps2[k],
                       tuple(self.feedforward[k]))


def start_trimmed(aircraft: Aircraft, autopilot: Autopilot, position_m, velocity_mps, wind_mps=(0.0, 0.0, 0.0)) -> None:
    """Trim ``aircraft`` at ``position_m`` flying the ground velocity ``velocity_mps``
    (3,) in the constant ``wind_mps`` (3,), ENU; the autopilot gets the trims."""
    wind = np.asarray(wind_mps, dtype=float)
    va = np.asarray(velocity_mps, dtype=float) - wind
    aircraft.set_wind(wind)
    aircraft.start(position_m, float(np.linalg.norm(va)), math.atan2(va[2], math.hypot(va[0], va[1])),
                   math.atan2(va[1], va[0]))
    _, _, aileron, rudder = aircraft.trimmed_controls()
    autopilot.reset()
    autopilot.set_trim(aileron, rudder)


def flown_controls(state: AircraftState, alpha0_rad: float) -> tuple:
    """(thrust N, alpha rad from the zero-lift line ``alpha0_rad``, phi rad) of ``state``:
    the point-mass controls JSBSim flew, as the feedforward gives them."""
    return state.thrust_n, state.alpha_rad - alpha0_rad, state.phi_rad


def fly(aircraft: Aircraft, autopilot: Autopilot, command_at, duration_s: float, *,
        record_every: int = RECORD_EVERY) -> FlightRecord:
    """Fly ``duration_s`` seconds of JSBSim frames; ``command_at(t_s)`` (t from the start)
    returns the :class:`~bcbs_ros.sim.autopilot.Command` of that time."""
    dt = aircraft.dt_s
    t0 = aircraft.state().time_s
    rows = []
    for frame in range(int(round(duration_s / dt))):
        s = aircraft.state()
        t = s.time_s - t0
        cmd: Command = command_at(t)
        out = autopilot.step(s, cmd, dt)
        aircraft.set_controls(out.throttle, out.elevator, out.aileron, out.rudder)
        if frame % record_every == 0:
            ff = cmd.feedforward if cmd.feedforward is not None else (math.nan,) * 3
            rows.append((t, *s.position_m, *cmd.position_m, *flown_controls(s, autopilot.ident.alpha0_rad),
                         out.thrust_n, out.alpha_rad, out.phi_rad, *ff))
        aircraft.step()
    a = np.array(rows, dtype=float).reshape(-1, 16)
    return FlightRecord(t_s=a[:, 0], position_m=a[:, 1:4], commanded_m=a[:, 4:7], flown=a[:, 7:10],
                        aimed=a[:, 10:13], feedforward=a[:, 13:16])
