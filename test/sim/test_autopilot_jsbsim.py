"""The autopilot (bcbs_ros.sim.autopilot) flying JSBSim's J3Cub: a trim holds, a step in
bank settles, a plan of j3cub_case1 is tracked; the unit boundary of the JSBSim wrapper."""
import math

import numpy as np
import pytest

pytest.importorskip("jsbsim", reason="JSBSim tests need the jsbsim extra: pip install 'bcbs_ros[jsbsim]'")

from bcbs_ros.core.dynamics import invert  # noqa: E402
from bcbs_ros.core.plan import UavFlight, make_plan  # noqa: E402
from bcbs_ros.core.scenario import load_scenario  # noqa: E402
from bcbs_ros.core.solver import solve  # noqa: E402
from bcbs_ros.sim.aircraft import Aircraft  # noqa: E402
from bcbs_ros.sim.autopilot import Autopilot, Command  # noqa: E402
from bcbs_ros.sim.flight import PlannedCommands, fly, start_trimmed  # noqa: E402
from bcbs_ros.sim.identify import Identification  # noqa: E402

SPEED = 26.0
START = np.array([100.0, -200.0, 600.0])


@pytest.fixture(scope="module")
def ident():
    return Identification.load()


def straight_then_circle(vehicle, turn_at_s: float | None, radius_m: float, direction: float = 1.0):
    """Commands: level straight flight east at SPEED from START, then (t >= turn_at_s) a
    level circle of radius_m, to the left (direction 1) or right (-1); feedforward by
    the inversion of Eq. (1)."""
    vel0 = np.array([SPEED, 0.0, 0.0])
    rate = direction * SPEED / radius_m

    def command(t):
        if turn_at_s is None or t < turn_at_s:
            p, v, a = START + vel0 * t, vel0, np.zeros(3)
        else:
            s = t - turn_at_s
            th = rate * s
            entry = START + vel0 * turn_at_s
            centre = entry + np.array([0.0, direction * radius_m, 0.0])
            p = centre + direction * radius_m * np.array([math.sin(th), -math.cos(th), 0.0])
            v = SPEED * np.array([math.cos(th), math.sin(th), 0.0])
            a = SPEED * rate * np.array([-math.sin(th), math.cos(th), 0.0])
        fs = invert(v, a, vehicle)
        return Command(p, v, a, (fs.thrust_n[0], fs.alpha_rad[0], fs.phi_rad[0]))
    return command


def test_wrapper_reports_the_enu_state_it_was_started_in():
    aircraft = Aircraft()
    psi = math.radians(30.0)
    aircraft.start(START, SPEED, 0.0, psi)
    s = aircraft.state()
    np.testing.assert_allclose(s.position_m, START, atol=1e-6)
    np.testing.assert_allclose(s.velocity_mps, SPEED * np.array([math.cos(psi), math.sin(psi), 0.0]), atol=1e-4)
    assert s.psi_rad == pytest.approx(psi, abs=1e-9)
    aircraft.set_wind([3.0, -4.0, 0.5])  # ENU m/s -> NED ft/s
    assert aircraft["atmosphere/wind-north-fps"] == pytest.approx(-4.0 / 0.3048)
    assert aircraft["atmosphere/wind-east-fps"] == pytest.approx(3.0 / 0.3048)
    assert aircraft["atmosphere/wind-down-fps"] == pytest.approx(-0.5 / 0.3048)


def test_trimmed_level_flight_holds_under_the_autopilot(ident):
    aircraft, autopilot = Aircraft(), Autopilot(ident)
    command = straight_then_circle(ident.vehicle, None, 1.0)
    start_trimmed(aircraft, autopilot, START, [SPEED, 0.0, 0.0])
    record = fly(aircraft, autopilot, command, 40.0)
    assert record.tracking_error_m.max() < 3.0
    assert np.abs(np.degrees(record.flown[:, 2])).max() < 2.0  # wings level


@pytest.mark.parametrize("direction", (1.0, -1.0))
def test_a_step_in_bank_settles_on_the_commanded_turn(ident, direction):
    radius = 200.0
    bank = direction * math.atan(SPEED**2 / (ident.vehicle.gravity_mps2 * radius))
    aircraft, autopilot = Aircraft(), Autopilot(ident)
    start_trimmed(aircraft, autopilot, START, [SPEED, 0.0, 0.0])
    record = fly(aircraft, autopilot, straight_then_circle(ident.vehicle, 5.0, radius, direction), 45.0)
    settled = record.t_s >= 25.0
    roll = record.flown[settled, 2]
    assert np.abs(np.degrees(roll - bank)).max() < 2.5, np.degrees(roll).round(1)
    assert record.tracking_error_m[settled].max() < 5.0
    assert record.tracking_error_m.max() < 15.0


def test_one_j3cub_tracks_the_first_40_s_of_its_j3cub_case1_plan(ident):
    problem = load_scenario("j3cub_case1")
    result = solve(problem)
    assert result.success, result.message
    plan = make_plan(0, [u.id for u in problem.uavs], result.control_points, result.T_s)
    uav = problem.uavs[1]
    aircraft, autopilot = Aircraft(), Autopilot(ident)
    commands = PlannedCommands(UavFlight(plan, uav.id, uav.vehicle), 40.0, aircraft.dt_s)
    start_trimmed(aircraft, autopilot, commands.position_m[0], commands.velocity_mps[0])
    record = fly(aircraft, autopilot, commands, 40.0)
    err = record.tracking_error_m
    assert err.max() < 5.0 and np.median(err) < 2.0, (err.max(), np.median(err))
    alpha_flown = record.flown[:, 1]
    assert alpha_flown.max() < ident.vehicle.alpha_max_rad


@pytest.mark.parametrize("wind", ([5.0, 0.0, 0.0], [0.0, -5.0, 0.0], [3.0, 4.0, 0.0]))
def test_a_start_in_wind_trims_the_air_relative_state_and_holds_it(wind):
    aircraft = Aircraft()
    aircraft.set_wind(wind)
    psi = math.radians(60.0)
    aircraft.start(START, SPEED, 0.0, psi)
    air = SPEED * np.array([math.cos(psi), math.sin(psi), 0.0])
    for _ in range(int(round(5.0 / aircraft.dt_s))):
        aircraft.step()
    s = aircraft.state()
    np.testing.assert_allclose(s.air_velocity_mps, air, atol=0.1)
    np.testing.assert_allclose(s.velocity_mps, air + np.array(wind), atol=0.1)
    np.testing.assert_allclose(s.position_m, START + 5.0 * (air + np.array(wind)), atol=1.0)
