r"""The autopilot between a follower's commands and JSBSim's control surfaces.

Guidance (the outer loop, the law of ``sim_uav``): from the commanded position p_c,
velocity v_c and acceleration a_c at the current time, and the feedforward u_ff =
(F_T, alpha, phi) of Eq. (1),

.. math::

    a_{des} = a_c + k_p (p_c - p) + k_d (v_c - v), \qquad
    u = u_{ff} + \mathrm{inv}(v_a, a_{des}) - \mathrm{inv}(v_a, a_c),

with inv the exact inversion of Eq. (1) on the identified vehicle at the air-relative
velocity v_a (in a constant wind the air-relative acceleration is the ground one). Cross
track and climb errors enter through a_des, so u already carries the guidance; then each
axis is flown by its own loop on JSBSim's commands:

* **throttle**: the thrust F_T + k_E * integral of the specific-energy error
  (g (z_c - z) + (|v_c| ^2 - |v| ^2) / 2, ground speeds) through the identified propeller
  map at the airspeed: the integral removes what the drag and thrust models miss;
* **elevator**: pitch command theta_c = gamma + (alpha_c + alpha_0) cos(phi) (pitch is
  flight-path angle plus body angle of attack in a coordinated turn), gamma the measured
  air-relative flight-path angle, alpha_c the commanded alpha plus k_z * integral of the
  height error (the lift the model misses); the climb feedback is a_des's height and
  climb-rate terms, which set alpha_c;
  elevator = trim(airspeed) - k_theta (theta_c - theta) + k_q (q - q_turn)
  - k_alpha_i * integral of (alpha_c - alpha), with q_turn the body pitch rate of the
  commanded turn (not damped away) and alpha JSBSim's, from the zero-lift line: the
  integral finds the elevator a turn or a lift-model error needs beyond the level trim;
* **aileron**: roll to phi_c = the commanded phi: aileron = -k_phi (phi_c - phi) - k_p p
  (JSBSim's positive aileron rolls right, the negative of phi in Eq. (1));
* **rudder**: coordination, no sideslip: rudder = -k_beta beta + k_r (r - r_turn) (JSBSim's
  positive rudder yaws left and raises beta).

The guidance, the throttle and the elevator trim run every :data:`GUIDANCE_EVERY` frames
(their loop is slow; the inversion is the costly part), the attitude loops every frame. The gains
(:class:`Gains`) are documented with their reasons there. ENU, SI, radians;
roll phi with the sign of Eq. (1) (positive: a left bank) except JSBSim's body rates.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.dynamics import invert
from ..core.vehicle import Vehicle
from .aircraft import AircraftState
from .identify import Identification

#: JSBSim frames per guidance update (15 Hz at JSBSim's 120 Hz: the guidance loop's
#: 0.4 rad/s is two orders of magnitude slower, and followers send setpoints at a few Hz).
GUIDANCE_EVERY = 8


@dataclass(frozen=True)
class Gains:
    """Gains of the autopilot (module docstring), with the reasons for their values.

    kp_per_s2, kd_per_s : guidance, as ``sim_uav``: a critically damped position error
        at 0.4 rad/s, slow next to the attitude loops below (about 2 rad/s) and fast next
        to a plan of minutes.
    energy_i_n_per_m2s : thrust per integrated specific-energy error, N s / (m^2/s^2 s):
        an integral time of about 10 s on the 1 s energy error of a 0.1 m/s^2 drag error.
    energy_i_limit_n : clamp of that correction, N (anti wind-up; a tenth of the thrust
        range).
    height_i_rad_per_ms : alpha per integrated height error, rad / (m s): 1 m held for
        10 s adds 0.1 deg, the size of the lift fit's residual.
    height_i_limit_rad : clamp of that correction, rad (1.5 deg).
    k_theta : elevator (normalised) per rad of pitch error: 10 deg asks a third of
        the travel, a short-period-damped pitch response near 2 rad/s on the J3Cub.
    k_q_per_radps : elevator per rad/s of pitch rate: damps the short period and the
        phugoid.
    k_alpha_i_per_s : elevator per rad s of integrated alpha error: an integral time of
        k_theta / k_alpha_i = 2 s, slower than the pitch loop it trims.
    alpha_i_limit : clamp of that integral's elevator, normalised (the elevator a 30 deg
        turn near v_min needs beyond the level trim, with room).
    k_phi : aileron per rad of roll error: 10 deg asks a quarter of the travel; the
        roll mode settles within a couple of seconds.
    k_p_per_radps : aileron per rad/s of roll rate: damps the roll overshoot.
    k_beta : rudder per rad of sideslip (turn coordination; the J3Cub's adverse yaw).
    k_r_per_radps : rudder per rad/s of yaw-rate error (yaw damper around the turn rate).
    """

    kp_per_s2: float = 0.16
    kd_per_s: float = 0.8
    energy_i_n_per_m2s: float = 2.0
    energy_i_limit_n: float = 60.0
    height_i_rad_per_ms: float = 2e-4
    height_i_limit_rad: float = math.radians(1.5)
    k_theta: float = 12.0
    k_q_per_radps: float = 2.0
    k_alpha_i_per_s: float = 6.0
    alpha_i_limit: float = 0.4
    k_phi: float = 1.5
    k_p_per_radps: float = 0.3
    k_beta: float = 2.0
    k_r_per_radps: float = 0.5


@dataclass(frozen=True)
class Command:
    """What the follower asks at the current time: position_m, velocity_mps,
    acceleration_mps2 (3,) ENU ground-relative; feedforward (F_T N, alpha rad, phi rad)
    or None (then the inversion of the corrected acceleration alone)."""

    position_m: np.ndarray
    velocity_mps: np.ndarray
    acceleration_mps2: np.ndarray
    feedforward: tuple | None = None


@dataclass(frozen=True)
class Output:
    """One autopilot step: the JSBSim commands (throttle in [0, 1]; elevator, aileron,
    rudder in [-1, 1]) and the point-mass controls they aim at (thrust_n N, alpha_rad
    from the zero-lift line, phi_rad, Eq. (1) sign), after the integral corrections."""

    throttle: float
    elevator: float
    aileron: float
    rudder: float
    thrust_n: float
    alpha_rad: float
    phi_rad: float


def _clip(x, lo, hi):
    return min(max(x, lo), hi)


class Autopilot:
    """The control law of the module docstring; :meth:`step` once per JSBSim frame."""

    def __init__(self, ident: Identification, *, vehicle: Vehicle | None = None, gains: Gains | None = None):
        """``vehicle``: the point-mass model of the guidance and the limits (default the
        identified one). The wind needs no setting: the air velocity is measured."""
        self.ident = ident
        self.vehicle: Vehicle = vehicle or ident.vehicle
        self.gains = gains or Gains()
        self.reset()

    def reset(self) -> None:
        """Forget the integrals (a new flight)."""
        self._energy_i = 0.0
        self._height_i = 0.0
        self._alpha_i = 0.0
        self._trim = None
        self._frame = 0
        self._held = None
        self._throttle = None

    def set_trim(self, aileron: float, rudder: float) -> None:
        """The lateral trims JSBSim's trim found (propeller torque and slipstream)."""
        self._trim = (aileron, rudder)

    def _guidance(self, s: AircraftState, cmd: Command) -> tuple:
        g, veh = self.gains, self.vehicle
        a_des = cmd.acceleration_mps2 + g.kp_per_s2 * (cmd.position_m - s.position_m) \
            + g.kd_per_s * (cmd.velocity_mps - s.velocity_mps)
        va = s.air_velocity_mps
        fs = invert(np.stack([va, va]), np.stack([a_des, cmd.acceleration_mps2]), veh)
        u = np.array([fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]])
        if cmd.feedforward is not None:
            u = np.asarray(cmd.feedforward, dtype=float) + u - [fs.thrust_n[1], fs.alpha_rad[1], fs.phi_rad[1]]
        turn_rate = fs.heading_rate_radps[0]
        return u, turn_rate

    def step(self, s: AircraftState, cmd: Command, dt_s: float) -> Output:
        """The commands for the next frame of ``dt_s`` s, from the aircraft state ``s``."""
        g, veh, ident = self.gains, self.vehicle, self.ident
        if self._frame % GUIDANCE_EVERY == 0 or self._held is None:
            self._held = self._guidance(s, cmd)
            self._elevator_trim = ident.elevator_trim(s.airspeed_mps)
        self._frame += 1
        u, turn_rate = self._held
        # Integrals of what the point-mass model misses, each clamped (anti wind-up).
        grav = veh.gravity_mps2
        e_energy = grav * (cmd.position_m[2] - s.position_m[2]) + 0.5 * (
            cmd.velocity_mps @ cmd.velocity_mps - s.velocity_mps @ s.velocity_mps)
        self._energy_i = _clip(self._energy_i + g.energy_i_n_per_m2s * e_energy * dt_s,
                               -g.energy_i_limit_n, g.energy_i_limit_n)
        self._height_i = _clip(self._height_i + g.height_i_rad_per_ms * (cmd.position_m[2] - s.position_m[2]) * dt_s,
                               -g.height_i_limit_rad, g.height_i_limit_rad)
        thrust = _clip(u[0] + self._energy_i, veh.thrust_min_n, veh.thrust_max_n)
        alpha = _clip(u[1] + self._height_i, -veh.alpha_max_rad, veh.alpha_max_rad)
        phi = _clip(u[2], -veh.phi_max_rad, veh.phi_max_rad)
        if self._frame % GUIDANCE_EVERY == 1 or self._throttle is None:
            self._throttle = ident.propeller.throttle_for(thrust, s.airspeed_mps)
        throttle = self._throttle
        # Pitch: theta = gamma + alpha_b cos(phi) for a coordinated (beta = 0) flight.
        va = s.air_velocity_mps
        gamma = math.atan2(va[2], math.hypot(va[0], va[1]))
        theta_c = gamma + (alpha + ident.alpha0_rad) * math.cos(s.phi_rad)
        q_turn = turn_rate * math.sin(s.phi_rad) * math.cos(s.theta_rad)
        self._alpha_i = _clip(self._alpha_i - g.k_alpha_i_per_s * (alpha + ident.alpha0_rad - s.alpha_rad) * dt_s,
                              -g.alpha_i_limit, g.alpha_i_limit)
        elevator = self._elevator_trim - g.k_theta * (theta_c - s.theta_rad) \
            + g.k_q_per_radps * (s.q_radps - q_turn) + self._alpha_i
        ail_trim, rud_trim = self._trim or (0.0, 0.0)
        aileron = ail_trim - g.k_phi * (phi - s.phi_rad) - g.k_p_per_radps * s.p_radps
        r_turn = -turn_rate * math.cos(s.phi_rad) * math.cos(s.theta_rad)
        rudder = rud_trim - g.k_beta * s.beta_rad + g.k_r_per_radps * (s.r_radps - r_turn)
        return Output(throttle=throttle, elevator=_clip(elevator, -1.0, 1.0), aileron=_clip(aileron, -1.0, 1.0),
                      rudder=_clip(rudder, -1.0, 1.0), thrust_n=thrust, alpha_rad=alpha, phi_rad=phi)
