"""The identified J3Cub (bcbs_ros/sim/j3cub_identification.json, written by
bench/identify_jsbsim.py) against fresh JSBSim trims at points the fit never saw, each
figure within its stated tolerance; and the scenario built on it solves certified."""
import math

import numpy as np
import pytest

pytest.importorskip("jsbsim", reason="JSBSim tests need the jsbsim extra: pip install 'bcbs_ros[jsbsim]'")

from bcbs_ros.core.dynamics import invert  # noqa: E402
from bcbs_ros.core.scenario import load_scenario  # noqa: E402
from bcbs_ros.core.solver import solve  # noqa: E402
from bcbs_ros.sim.aircraft import Aircraft, TrimError  # noqa: E402
from bcbs_ros.sim.identify import Identification, settled_thrust, trim_point  # noqa: E402
from bcbs_ros.sim.j3cub_case import mission_altitude_m  # noqa: E402

#: Angle of attack the identified model needs vs JSBSim's trimmed one, deg: the lift fit's
#: residual over the trimmed range, with room.
ALPHA_TOL_DEG = 0.6
#: Relative drag and thrust error of the identified model vs JSBSim.
DRAG_REL_TOL = 0.10
THRUST_REL_TOL = 0.05
#: Speeds and banks between the identification's grid points (not fitted on), m/s and deg.
CHECK_POINTS = ((23.0, 0.0), (27.0, 0.0), (31.0, 0.0), (25.0, 22.0), (29.0, 28.0))
#: J3Cub's lift table (USA-35B) peaks at 12.5 deg body angle at the Reynolds numbers flown.
TABLE_STALL_ALPHA_B_DEG = 12.5


@pytest.fixture(scope="module")
def ident():
    return Identification.load()


@pytest.fixture(scope="module")
def aircraft():
    return Aircraft()


@pytest.mark.parametrize("speed,bank_deg", CHECK_POINTS)
def test_identified_lift_and_drag_match_jsbsim_trims_between_the_fitted_points(ident, aircraft, speed, bank_deg):
    v = ident.vehicle
    p = trim_point(aircraft, mission_altitude_m(), speed, math.radians(bank_deg))
    # The identified model's level turn at that speed and bank: |a| = g tan(phi), horizontal.
    a_lat = v.gravity_mps2 * math.tan(math.radians(bank_deg))
    fs = invert(np.array([speed, 0.0, 0.0]), np.array([0.0, a_lat, 0.0]), v)
    assert math.degrees(fs.phi_rad[0]) == pytest.approx(bank_deg, abs=1e-6)
    alpha_model_b = math.degrees(fs.alpha_rad[0] + ident.alpha0_rad)
    assert alpha_model_b == pytest.approx(math.degrees(p.alpha_body_rad), abs=ALPHA_TOL_DEG)
    cl = v.cl_alpha * fs.alpha_rad[0]
    drag_model = p.qbar_pa * v.wing_area_m2 * (v.cd0 + v.k_induced * cl**2)
    assert drag_model == pytest.approx(p.drag_n, rel=DRAG_REL_TOL)


@pytest.mark.parametrize("speed,throttle", ((25.0, 0.55), (29.0, 0.85), (31.0, 0.35)))
def test_propeller_map_matches_a_settled_jsbsim_engine_off_the_grid(ident, aircraft, speed, throttle):
    measured = settled_thrust(aircraft, mission_altitude_m(), speed, throttle)
    assert ident.propeller.thrust(throttle, speed) == pytest.approx(measured, rel=THRUST_REL_TOL)
    assert ident.propeller.throttle_for(measured, speed) == pytest.approx(throttle, abs=0.03)


def test_thrust_limits_are_the_worst_case_over_the_speed_range(ident, aircraft):
    v = ident.vehicle
    for speed in (v.v_min_mps, 0.5 * (v.v_min_mps + v.v_max_mps), v.v_max_mps):
        full = settled_thrust(aircraft, mission_altitude_m(), speed, 1.0)
        idle = settled_thrust(aircraft, mission_altitude_m(), speed, 0.0)
        assert v.thrust_max_n < full, (speed, full)
        assert v.thrust_min_n > idle, (speed, idle)


def test_speed_and_alpha_limits_keep_their_margins_to_the_stall(ident, aircraft):
    v = ident.vehicle
    trim_point(aircraft, mission_altitude_m(), v.v_min_mps)  # trims: not at the edge
    with pytest.raises(TrimError):
        trim_point(aircraft, mission_altitude_m(), 0.95 * ident.stall_speed_mps)
    assert v.v_min_mps >= 1.2 * ident.stall_speed_mps
    assert math.degrees(v.alpha_max_rad + ident.alpha0_rad) < TABLE_STALL_ALPHA_B_DEG
    # Level flight at v_min fits under alpha_max with the bank limit's load factor.
    fs = invert(np.array([v.v_min_mps, 0.0, 0.0]), np.array([0.0, v.gravity_mps2 * math.tan(v.phi_max_rad), 0.0]), v)
    assert fs.alpha_rad[0] <= v.alpha_max_rad


def test_j3cub_case1_solves_certified_in_a_150_to_250_s_flight():
    problem = load_scenario("j3cub_case1")
    result = solve(problem)
    assert result.success and result.report.separation.certified, result.message
    assert 150.0 <= result.T_s <= 250.0
    assert problem.separation_m == 300.0
    zs = [u.start.position_m[2] for u in problem.uavs] + [u.goal.position_m[2] for u in problem.uavs]
    assert min(zs) >= 500.0 and max(zs) <= 700.0
