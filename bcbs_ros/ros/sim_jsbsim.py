r"""``sim_jsbsim``: one UAV flown by JSBSim's 6-DOF J3Cub under our autopilot.

The drop-in of ``sim_uav`` for a model the planner did not write: the same topics and
parameters (:func:`bcbs_ros.ros.sim_uav.sim_params`), relative names resolved in its
namespace as the follower's. It subscribes ``command/trajectory`` and
``command/feedforward`` and publishes ``odom`` (nav_msgs/Odometry, pose in
``world_frame``, twist in ``<uav_id>/base_link``: the state given to
:func:`bcbs_ros.ros.codec.encode_odometry` is the ground velocity's speed, flight-path
angle and heading, its roll JSBSim's).

Time: one JSBSim instance runs at its own rate (120 Hz). JSBSim time 0 is the first ROS
time the node sees (sim time under ``use_sim_time``, following ``/clock``); on every tick
(``rate_hz`` of ROS time) it runs JSBSim frames until JSBSim's clock has caught up with
ROS time (at most :data:`MAX_FRAMES_PER_TICK` per tick: a starved process falls behind,
says so, and stamps its odometry with the time of the state), then publishes the
odometry. A ROS time that goes back restarts that mapping (the aircraft flies on).

Each frame the autopilot (:mod:`bcbs_ros.sim.autopilot`) turns the newest setpoint
(extrapolated to the frame time) and feedforward, each ignored once older than
``command_timeout_s``, into JSBSim's throttle, elevator, aileron and rudder; with no fresh
setpoint it holds the straight line on from the state where the commands stopped. Its
guidance gains are ``kp_per_s2`` and ``kd_per_s``; its model is the vehicle parameters (the identified J3Cub of the scenario
``j3cub_case1``) with the propeller map, trims and zero-lift angle of ``identification``
(default: the packaged J3Cub identification). The initial state parameters are the
air-relative state at the first tick: JSBSim trims straight flight there. Wind:
``wind_mps`` (ENU, m/s) becomes JSBSim's constant wind (NED, ft/s).
"""
from __future__ import annotations

import math

import numpy as np
from nav_msgs.msg import Odometry
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from ..core.errors import InvalidInputError
from ..sim.aircraft import Aircraft
from ..sim.autopilot import Autopilot, Command, Gains
from ..sim.controls_log import ControlsLogWriter
from ..sim.flight import flown_controls, start_trimmed
from ..sim.identify import Identification
from . import codec, qos, run_node
from .names import DEFAULT_UAV_ID, VehicleNode
from .params import Param, ParameterBlock
from .sim_uav import SimUav, sim_params, velocity_of
from .sim_uav import _validate as _validate_sim

#: JSBSim frames one tick may run (a second of JSBSim time): a tick that finds JSBSim
#: further behind ROS time returns to the executor, so that new commands are taken in
#: before it catches up, and the odometry is stamped with the time of its state.
MAX_FRAMES_PER_TICK = 120
#: JSBSim behind ROS time by more than this is logged (at most every 10 s), s.
LAG_WARN_S = 0.5


def jsbsim_params(uav_id: str = DEFAULT_UAV_ID):
    """sim_uav's parameters (its ``wind_mps`` the truth JSBSim flies in), plus the
    identification file and the controls log."""
    extra = [Param("identification", "",
                   "Identification JSON of the aircraft (bench/identify_jsbsim.py --save); empty: the packaged "
                   "J3Cub one.", read_only=True),
             Param("controls_log", "",
                   "CSV file to write the flown thrust (N), alpha and roll (rad) beside the feedforward at each "
                   "odometry tick (bcbs_ros.sim.controls_log); empty: none.", read_only=True)]
    return sim_params(uav_id) + extra


def _controls(ff):
    """(thrust N, alpha rad, phi rad) of a :class:`~bcbs_ros.ros.codec.Feedforward`, or None."""
    return None if ff is None else (ff.thrust_n, ff.alpha_rad, ff.phi_rad)


class SimJsbsim(VehicleNode):
    # sim_uav's command intake: the same decoding, refusals and freshness rule.
    _on_setpoint = SimUav._on_setpoint
    _on_feedforward = SimUav._on_feedforward
    _fresh = SimUav._fresh

    def __init__(self):
        super().__init__("sim_jsbsim", jsbsim_params)
        self.params = ParameterBlock(self, jsbsim_params(self.uav_id), validate=_validate_sim)  # the wind: below v_min, as sim_uav's
        p = self.params
        self.frame = p["world_frame"]
        self.log = self.get_logger()
        path = p["identification"] or None
        try:
            ident = Identification.load(path)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InvalidInputError("identification", path, f"cannot be read: {exc}") from None
        self.wind = np.array(p["wind_mps"], dtype=float)
        self.aircraft = Aircraft()  # without the jsbsim extra: a start-up refusal naming it
        self.autopilot = Autopilot(ident, vehicle=p.vehicle(),
                                   gains=Gains(kp_per_s2=p["kp_per_s2"], kd_per_s=p["kd_per_s"]))
        v = p["initial_speed_mps"]
        start = (*p["initial_position_m"], v, math.radians(p["initial_flight_path_angle_deg"]),
                 math.radians(p["initial_heading_deg"]))
        start_trimmed(self.aircraft, self.autopilot, p["initial_position_m"], velocity_of(start, self.wind), self.wind)
        self._setpoint = self._feedforward = None
        self._hold = None  # (t ns, position, velocity) of the straight line flown without commands
        try:
            self._controls_log = ControlsLogWriter(p["controls_log"]) if p["controls_log"] else None
        except OSError as exc:
            raise InvalidInputError("controls_log", p["controls_log"], f"cannot be written: {exc}") from None
        self._epoch_ns = None  # ROS time of JSBSim time 0
        self._last_ns = None
        self._pub = self.create_publisher(Odometry, "odom", qos.ODOMETRY)
        self.create_subscription(MultiDOFJointTrajectory, "command/trajectory", self._on_setpoint, qos.COMMAND)
        self.create_subscription(JointState, "command/feedforward", self._on_feedforward, qos.COMMAND)
        self.create_timer(1.0 / p["rate_hz"], self._tick)
        self.log.info(f"sim_jsbsim {self.uav_id}: {self.aircraft.model} trimmed at {list(p['initial_position_m'])} m, "
                      f"{v:g} m/s airspeed, wind {self.wind.tolist()} m/s; JSBSim at {1.0 / self.aircraft.dt_s:g} Hz")

    def _command(self, state, t_ns):
        sp = self._fresh(self._setpoint, t_ns)
        if sp is None:  # hold: the straight line on from where the commands stopped
            if self._hold is None:
                self._hold = (t_ns, state.position_m, state.velocity_mps)
            t0, p0, v0 = self._hold
            return Command(p0 + v0 * (t_ns - t0) * 1e-9, v0, np.zeros(3), None)
        self._hold = None
        p_c, v_c = sp.extrapolate(t_ns)
        ff = self._fresh(self._feedforward, t_ns)
        return Command(p_c, v_c, sp.acceleration_mps2, _controls(ff))

    def _tick(self):
        now = self.get_clock().now().nanoseconds
        ac = self.aircraft
        if self._epoch_ns is None or now < self._last_ns:
            # First tick, or ROS time went back: JSBSim's clock is mapped onto it afresh.
            self._epoch_ns = now - int(round(ac.state().time_s * 1e9))
        self._last_ns = now
        dt_ns = ac.dt_s * 1e9
        state = ac.state()
        t_ns = self._epoch_ns + int(round(state.time_s * 1e9))
        for _ in range(MAX_FRAMES_PER_TICK):
            if t_ns + dt_ns > now:
                break
            out = self.autopilot.step(state, self._command(state, t_ns), ac.dt_s)
            ac.set_controls(out.throttle, out.elevator, out.aileron, out.rudder)
            ac.step()
            state = ac.state()
            t_ns = self._epoch_ns + int(round(state.time_s * 1e9))
        else:
            self._report_lag(now - t_ns)
        # Stamped with the time of the state it carries: behind ROS time when starved.
        self._publish(t_ns, state)
        if self._controls_log is not None:
            ff = self._fresh(self._feedforward, t_ns)
            self._controls_log.write(t_ns * 1e-9, flown_controls(state, self.autopilot.ident.alpha0_rad),
                                     _controls(ff))

    def _report_lag(self, lag_ns: int) -> None:
        if lag_ns > LAG_WARN_S * 1e9:
            self.log.warn(f"JSBSim is {lag_ns * 1e-9:.2f} s of ROS time behind: this machine runs it slower than the "
                          "clock (lower the sim speed-up)", throttle_duration_sec=10.0)

    def close(self):
        """At exit (:func:`bcbs_ros.ros.run_node`): the controls log is closed."""
        if self._controls_log is not None:
            self._controls_log.close()

    def _publish(self, now, s):
        v = s.velocity_mps
        speed = float(np.linalg.norm(v))
        gamma, psi = math.atan2(v[2], math.hypot(v[0], v[1])), math.atan2(v[1], v[0])
        # Euler rates from JSBSim's body rates (roll right, pitch up, yaw right; JSBSim's
        # roll is -phi), given as the codec's (REP-103 roll rate, pitch-up rate standing
        # for the flight-path angle rate, ENU heading rate).
        sphi, cphi = math.sin(-s.phi_rad), math.cos(-s.phi_rad)
        turn = s.q_radps * sphi + s.r_radps * cphi
        rates = (s.p_radps + turn * math.tan(s.theta_rad), s.q_radps * cphi - s.r_radps * sphi,
                 -turn / math.cos(s.theta_rad))
        self._pub.publish(codec.encode_odometry(now, self.uav_id, (*s.position_m, speed, gamma, psi),
                                                roll_rad=-s.phi_rad, rates=rates, frame=self.frame))


def main(args=None):
    return run_node(SimJsbsim, args)


if __name__ == "__main__":
    raise SystemExit(main())
