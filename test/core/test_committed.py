"""Named replans: rows and certificate against other UAVs' committed flights."""
import math
from dataclasses import replace

import numpy as np
import pytest

from bcbs_ros.core import bernstein
from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.committed import (CommittedFlight, certify_after_arrival, certify_committed,
                                     circle_distance_sq, circles_distance_sq, merge_certificates)
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.loiter import LoiterCircle, loiter_circle
from bcbs_ros.core.nlp import CooperativeNlp, Selection
from bcbs_ros.core.plan import make_plan
from bcbs_ros.core.problem import Problem, UavSpec
from bcbs_ros.core.result import SeparationCertificate
from bcbs_ros.core.solver import solve
from bcbs_ros.core.vehicle import Vehicle

from reference import DENSE_SAMPLES, bezier, committed_positions

RNG_SEED = 2024
#: uav2's new mission point after 10 s of case 1 (azimuth 150 deg on the 3 km circle,
#: heading 60 deg): replanned alone, its path passes tens of metres from uav1 or uav3.
T_INTO_PLAN_S = 10.0
NEW_GOAL = np.array([3000.0 * math.cos(math.radians(150.0)), 3000.0 * math.sin(math.radians(150.0)), 4000.0])
NEW_GOAL_VELOCITY = 25.0 * np.array([math.cos(math.radians(60.0)), math.sin(math.radians(60.0)), 0.0])


def _line(p0, p1, degree=6):
    return bernstein.elevate(np.array([p0, p1], dtype=float), degree)


def _circle(center, radius, speed=25.0, direction=-1, phase=0.0):
    return LoiterCircle(np.array(center, dtype=float), float(radius), speed, direction, phase)


@pytest.fixture(scope="module")
def named_replan(case1_problem, case1_result):
    """uav2 replanned alone toward NEW_GOAL against uav1 and uav3 on the case-1 plan."""
    plan = make_plan(0, case1_problem.ids, case1_result.control_points, case1_result.T_s)
    vehicle = case1_problem.uavs[0].vehicle
    t0_ns = int(T_INTO_PLAN_S * 1e9)
    state = plan.state_at("uav2", t0_ns, vehicle)
    uav2 = replace(case1_problem.uavs[1], start=BoundaryState.from_position_velocity(state.position_m, state.velocity_mps),
                   goal=BoundaryState.from_position_velocity(NEW_GOAL, NEW_GOAL_VELOCITY))
    committed = tuple(CommittedFlight(u, plan.control_points_of(u), -T_INTO_PLAN_S, plan.duration_s,
                                      plan.flight_of(u, vehicle).loiter) for u in ("uav1", "uav3"))
    problem = Problem((uav2,), separation_m=case1_problem.separation_m, committed=committed)
    return problem, solve(problem), solve(replace(problem, committed=()))


def _dense_distance_to_committed(P, T, committed):
    t = np.linspace(0.0, T, DENSE_SAMPLES)
    p = bezier(P, t / T)
    return min(float(np.linalg.norm(p - committed_positions(c.control_points, c.start_s, c.duration_s,
                                                            c.loiter, t), axis=1).min()) for c in committed)


def test_named_replan_keeps_E_d_from_the_committed_flights_on_an_independent_dense_check(named_replan):
    problem, result, alone = named_replan
    assert result.success, result.message
    E_d = problem.separation_m
    # The committed flights end (enter their loiter) before the new plan does: the check
    # covers the loiter, too.
    assert max(c.end_s for c in problem.committed) < result.T_s
    assert result.report.separation.certified
    assert result.report.separation.min_lower_bound_m >= E_d
    dense = _dense_distance_to_committed(result.control_points[0], result.T_s, problem.committed)
    assert dense >= E_d * (1 - 1e-6), dense
    assert result.report.separation.min_lower_bound_m <= dense + 1e-6
    # Without the committed rows the same UAV passes far inside E_d of them.
    assert alone.success
    assert _dense_distance_to_committed(alone.control_points[0], alone.T_s, problem.committed) < 0.5 * E_d


def test_committed_rows_jacobian_matches_central_differences(named_replan):
    problem, result, _ = named_replan
    # Shorter committed flights, one starting after the new epoch: every piece (hold,
    # curve, loiter) is on the grid.
    committed = (replace(problem.committed[0], start_s=20.0, duration_s=60.0), problem.committed[1])
    problem = replace(problem, committed=committed)
    nlp = CooperativeNlp(problem, bernstein.lgl_nodes(30), np.linspace(0.0, 1.0, 101), T_ref=result.T_s)
    rng = np.random.default_rng(RNG_SEED)
    x = nlp.pack(result.T_s, [result.control_points[0]]) + 1e-3 * rng.standard_normal(nlp.n_vars)
    obs = np.arange(nlp.n_path_rows + nlp.n_sep_rows, nlp.n_rows)
    sel = Selection.from_flat(nlp, obs)
    assert sel.n_obs == obs.size == 2 * 101
    J = nlp.jacobian(x, sel)
    h = 1e-7
    fd = np.stack([(nlp.rows(x + h * e, sel) - nlp.rows(x - h * e, sel)) / (2 * h) for e in np.eye(nlp.n_vars)], axis=1)
    np.testing.assert_allclose(J, fd, atol=1e-5 * np.abs(J).max())


def test_circle_bound_brackets_the_closed_form_distance_of_a_pass_beside_the_circle():
    # A level straight pass at the circle's altitude whose closest horizontal approach to
    # the centre is 1400 m: the distance to the circle of radius 800 m is 600 m.
    T, E_d = 200.0, 550.0
    circle = _circle([0.0, 0.0, 3000.0], 800.0)
    P = _line([-3000.0, 1400.0, 3000.0], [3000.0, 1400.0, 3000.0])
    flight = CommittedFlight("other", _line([0.0, 800.0, 3000.0], [0.0, 800.0, 3000.0], 3), -500.0, 100.0, circle)
    cert = certify_committed(("me",), [P], T, (flight,), E_d)
    assert cert.status == "certified"
    assert cert.min_lower_bound_m <= 600.0 <= cert.min_lower_bound_m + 1e-2, cert


def test_crossing_the_loiter_circle_is_not_certified_even_where_the_loiterer_is_elsewhere():
    # The pass crosses the circle's ring; the loiterer is on the far side of the circle then
    # (the real distance stays above E_d), but the bound is phase-free: not certified.
    T, E_d = 120.0, 300.0
    R = 800.0
    circle = _circle([0.0, 0.0, 3000.0], R, speed=25.0, direction=-1, phase=0.0)
    P = _line([-R, -3000.0, 3000.0], [-R, 3000.0, 3000.0])
    flight = CommittedFlight("other", _line([R, 0.0, 3000.0], [R, 0.0, 3000.0], 3), -200.0, 100.0, circle)
    t = np.linspace(0.0, T, DENSE_SAMPLES)
    real = np.linalg.norm(bezier(P, t / T) - committed_positions(flight.control_points, flight.start_s,
                                                                   flight.duration_s, circle, t), axis=1)
    assert real.min() > E_d
    cert = certify_committed(("me",), [P], T, (flight,), E_d)
    assert cert.status == "indeterminate"
    assert cert.min_lower_bound_m < E_d < cert.min_sampled_m
    assert circle_distance_sq(np.array([[-R, 0.0, 3000.0]]), circle)[0] == pytest.approx(0.0, abs=1e-6)


def test_certificate_finds_a_head_on_pass_with_a_committed_curve_of_another_epoch():
    # The committed UAV started 50 s earlier on a 300 s plan; both fly the x axis in
    # opposite directions 200 m apart in y: violated, and the time of the meeting is found.
    T, E_d = 100.0, 300.0
    P = _line([-1500.0, 0.0, 3000.0], [1500.0, 0.0, 3000.0])  # 30 m/s, at x = 0 at t = 50 s
    Q = _line([3000.0, 200.0, 3000.0], [-6000.0, 200.0, 3000.0])  # 30 m/s from t = -50 s
    flight = CommittedFlight("other", Q, -50.0, 300.0, _circle([-6000.0, -800.0, 3000.0], 1000.0))
    cert = certify_committed(("me",), [P], T, (flight,), E_d)
    assert cert.status == "violated"
    # Closing at 60 m/s, abreast where 30 t - 1500 = 3000 - 30 (t + 50): t = 50 s, 200 m apart.
    assert cert.pair == ("me", "other")
    assert cert.min_lower_bound_m <= 200.0 <= cert.min_sampled_m < E_d
    assert abs(cert.t_s - 50.0) * 60.0 <= math.sqrt(cert.min_sampled_m**2 - 200.0**2) + 1e-6


def test_problem_refuses_a_named_start_inside_E_d_of_a_committed_uav_at_the_epoch(named_replan):
    problem, _, _ = named_replan
    c = problem.committed[0]
    too_close = replace(c, control_points=c.control_points + (problem.uavs[0].start.position - c.position_at(0.0)[0])
                        + np.array([100.0, 0.0, 0.0]))
    with pytest.raises(InvalidInputError, match=r"is 100\.0 m from uav1 on its plan in force"):
        Problem(problem.uavs, separation_m=problem.separation_m, committed=(too_close,))
    with pytest.raises(InvalidInputError, match="already a UAV of the problem"):
        Problem(problem.uavs, separation_m=problem.separation_m, committed=(replace(c, uav_id="uav2"),))
    with pytest.raises(InvalidInputError, match="duration_s"):
        replace(c, duration_s=0.0)


def test_merged_certificate_takes_the_worse_status_and_the_smaller_bounds():
    ok = SeparationCertificate("certified", 300.0, 400.0, 401.0, ("a", "b"), 5.0, 3)
    bad = SeparationCertificate("violated", 300.0, 250.0, 260.0, ("a", "c"), 9.0, 4)
    merged = merge_certificates(ok, bad)
    assert (merged.status, merged.pair, merged.t_s, merged.subdivisions) == ("violated", ("a", "c"), 9.0, 7)
    assert (merged.min_lower_bound_m, merged.min_sampled_m) == (250.0, 260.0)
    assert merge_certificates(ok, ok).certified


def test_named_replan_with_a_time_on_target_arrives_with_the_rest_of_the_fleet(named_replan):
    # Time on target (Problem.arrival_time_s) at the committed flights' own arrival: the
    # named UAV arrives with them, exactly, and stays clear of them on the dense check.
    problem, _, _ = named_replan
    arrival = problem.committed[0].end_s
    assert all(c.end_s == arrival for c in problem.committed)
    goal_p = np.array([3000.0 * math.cos(math.radians(135.0)), 3000.0 * math.sin(math.radians(135.0)), 4000.0])
    goal_v = 25.0 * np.array([math.cos(math.radians(150.0)), math.sin(math.radians(150.0)), 0.0])
    uav2 = replace(problem.uavs[0], goal=BoundaryState.from_position_velocity(goal_p, goal_v))
    result = solve(replace(problem, uavs=(uav2,), arrival_time_s=arrival))
    assert result.success, result.message
    assert result.T_s == arrival
    assert result.report.separation.certified
    dense = _dense_distance_to_committed(result.control_points[0], result.T_s, problem.committed)
    assert dense >= problem.separation_m * (1 - 1e-6), dense


def _crossing_after_arrival():
    """uav2 flies 4 km north to a goal on uav1's committed line, arriving long before uav1
    passes there (uav1: 12 km east at 25 m/s, over the goal at t = 240 s)."""
    vehicle = Vehicle()
    P = _line([-6000.0, 0.0, 3000.0], [6000.0, 0.0, 3000.0])
    committed = CommittedFlight("uav1", P, 0.0, 480.0, loiter_circle(P[-1], np.array([25.0, 0.0, 0.0]), vehicle))
    start = BoundaryState.from_position_velocity(np.array([0.0, -4000.0, 3000.0]), np.array([0.0, 25.0, 0.0]))
    goal = BoundaryState.from_position_velocity(np.array([0.0, 0.0, 3000.0]), np.array([0.0, 25.0, 0.0]))
    uav2 = UavSpec(id="uav2", start=start, goal=goal, vehicle=vehicle, degree=6)
    return Problem((uav2,), separation_m=300.0, committed=(committed,))


def test_a_named_uav_holding_where_a_committed_flight_passes_later_is_not_called_safe():
    problem = _crossing_after_arrival()
    c, E_d = problem.committed[0], problem.separation_m
    alone = solve(replace(problem, committed=()))
    assert alone.success, alone.message
    P, T = alone.control_points[0], alone.T_s
    assert T < c.end_s  # uav2 holds while uav1 still flies its curve
    # Independent dense check of the whole overlap, uav2 on its hold circle after T.
    circle = loiter_circle(P[-1], 6 * (P[-1] - P[-2]) / T, problem.uavs[0].vehicle)
    t = np.linspace(T, c.end_s, DENSE_SAMPLES)
    dense = np.linalg.norm(committed_positions(P, 0.0, T, circle, t)
                           - committed_positions(c.control_points, c.start_s, c.duration_s, c.loiter, t), axis=1)
    assert dense.min() < 0.5 * E_d
    cert = certify_after_arrival(("uav2",), [P], T, problem.committed, E_d, [circle])
    assert not cert.certified and cert.t_s >= T and cert.pair == ("uav2", "uav1")
    assert cert.min_lower_bound_m <= dense.min() + 1e-6
    # The solve against uav1 calls no plan safe: no curve to that goal avoids the crossing.
    result = solve(problem)
    assert not result.success
    assert not result.report.separation.certified


def test_after_arrival_certificate_passes_a_committed_flight_that_stays_clear_of_the_circle():
    problem = _crossing_after_arrival()
    c = problem.committed[0]
    far = replace(c, control_points=c.control_points + np.array([0.0, 2000.0, 0.0]))
    P = _line([0.0, -4000.0, 3000.0], [0.0, 0.0, 3000.0])
    circle = loiter_circle(P[-1], np.array([0.0, 25.0, 0.0]), problem.uavs[0].vehicle)
    cert = certify_after_arrival(("uav2",), [P], 160.0, (far,), problem.separation_m, [circle])
    assert cert.certified
    # Closed form: clockwise from heading north, the circle is centred at (R, 0); its
    # northernmost point (R, R) is the nearest to the level line y = 2000 m.
    assert cert.min_lower_bound_m == pytest.approx(2000.0 - circle.radius_m, abs=0.01)


def test_circles_distance_is_the_gap_of_the_planar_circles_and_the_altitude_difference():
    a = _circle([0.0, 0.0, 1000.0], 200.0)
    assert circles_distance_sq(a, _circle([1000.0, 0.0, 1000.0], 300.0)) == pytest.approx(500.0**2)
    assert circles_distance_sq(a, _circle([0.0, 300.0, 1400.0], 300.0)) == pytest.approx(400.0**2)  # they cross
    assert circles_distance_sq(a, _circle([50.0, 0.0, 1000.0], 500.0)) == pytest.approx(250.0**2)  # one inside


def test_a_named_uav_holding_near_a_committed_hold_is_not_certified_whatever_the_phases():
    # uav1's committed flight ended already; uav2's hold circle passes 100 m from uav1's.
    problem = _crossing_after_arrival()
    c, vehicle = problem.committed[0], problem.uavs[0].vehicle
    done = replace(c, start_s=-1000.0)  # in its hold (centre south of its end, clockwise) since -520 s
    gap = 100.0
    goal = c.loiter.center_m - np.array([c.loiter.radius_m + gap, 0.0, 0.0])  # west of uav1's circle
    P = _line(goal + np.array([0.0, 4000.0, 0.0]), goal)
    mine = loiter_circle(P[-1], np.array([0.0, -25.0, 0.0]), vehicle)  # clockwise: centre to the west
    cert = certify_after_arrival(("uav2",), [P], 160.0, (done,), problem.separation_m, [mine])
    assert cert.status == "indeterminate" and cert.pair == ("uav2", "uav1")
    assert cert.min_lower_bound_m == pytest.approx(gap, abs=1e-6)
    far = certify_after_arrival(("uav2",), [P], 160.0, (done,), 50.0, [mine])
    assert far.certified
