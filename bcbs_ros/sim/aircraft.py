r"""One JSBSim aircraft (the bundled J3Cub by default) seen in SI units, ENU and radians.

JSBSim flies on a WGS84 Earth in feet, knots and NED; this wrapper is the one boundary:

* positions: a local east-north-up frame whose origin is latitude 0, longitude 0 at sea
  level, x east = (lon - 0) N, y north = (lat - 0) M with the WGS84 radii of curvature M
  (meridian) and N (prime vertical) at the equator, z = geometric height above sea level.
  Over a mission of a few kilometres the flat projection is exact to well under a metre
  horizontally;
* heading psi counter-clockwise from +x (east) as in Eq. (1): JSBSim's true heading is
  pi/2 - psi; roll phi positive toward increasing psi (a left bank), JSBSim's is -phi;
* wind: ENU m/s in, NED ft/s to ``atmosphere/wind-*-fps`` (a start in wind: :meth:`Aircraft.start`).

Controls are the normalised JSBSim commands (throttle in [0, 1], elevator, aileron and
rudder in [-1, 1]); JSBSim's own flight-control system adds its actuator limits.
"""
from __future__ import annotations

import contextlib
import io
import math
from dataclasses import dataclass

import numpy as np

from ..core.errors import InvalidInputError
from .units import FT_M, LBF_N, PSF_PA, SLUGFT3_KGM3

#: WGS84 radii of curvature at the equator, m: meridian M = a (1 - e^2), prime vertical N = a.
_WGS84_A = 6378137.0
_WGS84_E2 = 6.69437999014e-3
MERIDIAN_RADIUS_M = _WGS84_A * (1.0 - _WGS84_E2)
PRIME_VERTICAL_RADIUS_M = _WGS84_A
#: The aircraft flown unless asked otherwise (bundled with the PyPI wheel).
DEFAULT_MODEL = "J3Cub"
#: Throttle guess before JSBSim's trim (it needs the engine running and a start value).
TRIM_THROTTLE_GUESS = 0.6


class TrimError(RuntimeError):
    """JSBSim's trim found no steady state for the asked condition (a result of the
    physics, e.g. below the trimmable speed; not a caller mistake)."""


def load_jsbsim():
    """The ``jsbsim`` module, or InvalidInputError naming the missing extra."""
    try:
        import jsbsim
    except ImportError as exc:  # the optional extra
        raise InvalidInputError("jsbsim", None,
                                f"the JSBSim simulator needs the extra: pip install 'bcbs_ros[jsbsim]' ({exc})") from None
    return jsbsim


@dataclass(frozen=True)
class AircraftState:
    """What the autopilot and the odometry read, SI/ENU/radians.

    position_m (3,) ENU; velocity_mps (3,) ENU over the ground; air_velocity_mps (3,) ENU
    relative to the air; airspeed_mps; alpha_rad, beta_rad (body angle of attack and
    sideslip, JSBSim's); phi_rad (roll, Eq. (1) sign: positive = left bank), theta_rad
    (pitch, nose up), psi_rad (heading, ENU); p_radps, q_radps, r_radps (JSBSim body
    rates: roll right, pitch up, yaw right positive); thrust_n (propeller thrust along
    the engine axis); time_s (JSBSim's clock).
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    air_velocity_mps: np.ndarray
    airspeed_mps: float
    alpha_rad: float
    beta_rad: float
    phi_rad: float
    theta_rad: float
    psi_rad: float
    p_radps: float
    q_radps: float
    r_radps: float
    thrust_n: float
    time_s: float


class Aircraft:
    """A JSBSim executive with one aircraft loaded; :meth:`start` places and trims it,
    :meth:`step` flies one JSBSim frame (``dt_s``) on held controls."""

    def __init__(self, model: str = DEFAULT_MODEL):
        self._jsbsim = load_jsbsim()
        self._trim_failure = self._jsbsim.TrimFailureError
        self.model = model
        self._load()
        self.dt_s = float(self.fdm.get_delta_t())
        self.wind_mps = np.zeros(3)

    def _load(self) -> None:
        self._jsbsim.FGJSBBase().debug_lvl = 0  # no start-up banner on stdout
        self.fdm = self._jsbsim.FGFDMExec(None)
        self.fdm.set_debug_level(0)
        if not self.fdm.load_model(self.model):
            raise InvalidInputError("model", self.model, "JSBSim could not load this aircraft")
        self._ground_velocity_set = False

    def __getitem__(self, name):
        return self.fdm[name]

    def set_wind(self, wind_mps) -> None:
        """Constant wind, ENU m/s (the air mass's velocity over the ground), from now on and
        for the next :meth:`start` (JSBSim's ``run_ic`` and trim reset the atmosphere's wind,
        so it is set again after them)."""
        w = np.asarray(wind_mps, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise InvalidInputError("wind_mps", wind_mps, "must be 3 finite numbers (ENU, m/s)")
        self.wind_mps = w
        self._apply_wind()

    def _apply_wind(self) -> None:
        w = self.wind_mps
        self.fdm["atmosphere/wind-north-fps"] = w[1] / FT_M
        self.fdm["atmosphere/wind-east-fps"] = w[0] / FT_M
        self.fdm["atmosphere/wind-down-fps"] = -w[2] / FT_M

    def set_initial(self, position_m, airspeed_mps: float, gamma_rad: float, psi_rad: float,
                    phi_rad: float = 0.0) -> None:
        """Write JSBSim's initial conditions (ENU position, true airspeed, air-relative
        flight-path angle and heading, roll) and run them, engine started."""
        if self._ground_velocity_set:
            # An initial condition given by ground velocity (a start in wind) leaves JSBSim's
            # trim unable to start from an airspeed again: a fresh executive.
            self._load()
        x, y, z = (float(c) for c in position_m)
        f = self.fdm
        f["ic/lat-geod-rad"] = y / MERIDIAN_RADIUS_M
        f["ic/long-gc-rad"] = x / PRIME_VERTICAL_RADIUS_M
        f["ic/h-sl-ft"] = z / FT_M
        # Angles before the airspeed: JSBSim's setters keep the ground speed, not the airspeed.
        # Alpha and beta zeroed: what a previous start left in the initial condition goes.
        f["ic/alpha-rad"] = 0.0
        f["ic/beta-rad"] = 0.0
        f["ic/psi-true-rad"] = math.pi / 2.0 - psi_rad
        f["ic/gamma-rad"] = gamma_rad
        f["ic/phi-rad"] = -phi_rad
        f["ic/vt-fps"] = airspeed_mps / FT_M
        f.run_ic()
        self._apply_wind()
        f["propulsion/set-running"] = -1
        f["fcs/mixture-cmd-norm"] = 1.0
        f["propulsion/magneto_cmd"] = 3
        f["fcs/throttle-cmd-norm"] = TRIM_THROTTLE_GUESS

    def trim(self, *, turn: bool = False) -> None:
        """JSBSim's trim from the initial conditions: full (straight) or steady turn at
        the initial roll. Raises TrimError when it finds no steady state."""
        # JSBSim's trim prints its progress through Python's stdout whatever the debug level.
        try:
            with contextlib.redirect_stdout(io.StringIO()):
                self.fdm.do_trim(5 if turn else 1)
        except self._trim_failure as exc:
            raise TrimError(str(exc)) from None
        finally:
            self._apply_wind()  # the trim's run of the initial condition reset it

    def start(self, position_m, airspeed_mps: float, gamma_rad: float, psi_rad: float) -> None:
        """Place the aircraft and trim it straight at that airspeed, air-relative
        flight-path angle and heading, in the wind of :meth:`set_wind`.

        JSBSim's trim does not hold a wind (its initial condition takes the wind with the
        opposite sign of the atmosphere's), so in a wind the aircraft is trimmed in still
        air at the air-relative state, then started again on that attitude and those
        controls with the ground velocity v_a + w, and the wind set.
        """
        wind = self.wind_mps.copy()
        self.wind_mps = np.zeros(3)
        try:
            self.set_initial(position_m, airspeed_mps, gamma_rad, psi_rad)
            self.trim()
        finally:
            self.wind_mps = wind
        if not np.any(wind):
            return
        f = self.fdm
        ground = self.state().air_velocity_mps + wind
        f["ic/theta-rad"], f["ic/phi-rad"] = f["attitude/theta-rad"], f["attitude/phi-rad"]
        f["ic/psi-true-rad"] = f["attitude/psi-rad"]
        f["ic/vn-fps"], f["ic/ve-fps"], f["ic/vd-fps"] = ground[1] / FT_M, ground[0] / FT_M, -ground[2] / FT_M
        f.run_ic()
        self._ground_velocity_set = True
        self._apply_wind()

    def set_controls(self, throttle: float, elevator: float, aileron: float, rudder: float) -> None:
        """Normalised commands; each clipped to its range."""
        f = self.fdm
        f["fcs/throttle-cmd-norm"] = min(max(throttle, 0.0), 1.0)
        f["fcs/elevator-cmd-norm"] = min(max(elevator, -1.0), 1.0)
        f["fcs/aileron-cmd-norm"] = min(max(aileron, -1.0), 1.0)
        f["fcs/rudder-cmd-norm"] = min(max(rudder, -1.0), 1.0)

    def controls(self) -> tuple:
        """The commands in force (throttle, elevator incl. pitch trim, aileron, rudder)."""
        f = self.fdm
        return (f["fcs/throttle-cmd-norm"], f["fcs/elevator-cmd-norm"] + f["fcs/pitch-trim-cmd-norm"],
                f["fcs/aileron-cmd-norm"] + f["fcs/roll-trim-cmd-norm"],
                f["fcs/rudder-cmd-norm"] + f["fcs/yaw-trim-cmd-norm"])

    def trimmed_controls(self) -> tuple:
        """After :meth:`trim`: fold JSBSim's pitch trim into the elevator command (so the
        autopilot owns one elevator signal) and return (throttle, elevator, aileron, rudder)."""
        u = self.controls()
        f = self.fdm
        f["fcs/pitch-trim-cmd-norm"] = 0.0
        f["fcs/roll-trim-cmd-norm"] = 0.0
        f["fcs/yaw-trim-cmd-norm"] = 0.0
        self.set_controls(*u)
        return u

    def step(self) -> None:
        """One JSBSim frame of ``dt_s`` seconds."""
        self.fdm.run()

    def state(self) -> AircraftState:
        f = self.fdm
        vel = np.array([f["velocities/v-east-fps"], f["velocities/v-north-fps"], -f["velocities/v-down-fps"]]) * FT_M
        wind = np.array([f["atmosphere/total-wind-east-fps"], f["atmosphere/total-wind-north-fps"],
                         -f["atmosphere/total-wind-down-fps"]]) * FT_M
        pos = np.array([f["position/long-gc-rad"] * PRIME_VERTICAL_RADIUS_M,
                        f["position/lat-geod-rad"] * MERIDIAN_RADIUS_M, f["position/h-sl-meters"]])
        return AircraftState(
            position_m=pos, velocity_mps=vel, air_velocity_mps=vel - wind,
            airspeed_mps=f["velocities/vt-fps"] * FT_M,
            alpha_rad=f["aero/alpha-rad"], beta_rad=f["aero/beta-rad"],
            phi_rad=-f["attitude/phi-rad"], theta_rad=f["attitude/theta-rad"],
            psi_rad=math.remainder(math.pi / 2.0 - f["attitude/psi-rad"], 2.0 * math.pi),
            p_radps=f["velocities/p-rad_sec"], q_radps=f["velocities/q-rad_sec"],
            r_radps=f["velocities/r-rad_sec"],
            thrust_n=f["propulsion/engine/thrust-lbs"] * LBF_N, time_s=f["simulation/sim-time-sec"])

    def aero_forces(self) -> tuple:
        """(lift N, drag N, dynamic pressure Pa, air density kg/m^3) of the current frame,
        from JSBSim's wind-axis aerodynamic forces."""
        f = self.fdm
        return (f["forces/fwz-aero-lbs"] * LBF_N, f["forces/fwx-aero-lbs"] * LBF_N,
                f["aero/qbar-psf"] * PSF_PA, f["atmosphere/rho-slugs_ft3"] * SLUGFT3_KGM3)
