"""No-fly zones: the zone type and its refusals, the certificate, the NLP rows, the solve."""
import dataclasses
import math

import numpy as np
import pytest

from bcbs_ros.core import bernstein
from bcbs_ros.core.boundary import BoundaryState
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.nlp import CooperativeNlp, Selection
from bcbs_ros.core.problem import Problem, UavSpec
from bcbs_ros.core.vehicle import Vehicle
from bcbs_ros.core.zones import (NoFlyZone, certify_zone, push_outside, zone_from_dict, zones_from_flat,
                                 zones_to_flat)

from core_cases import make_case1
from reference import bezier

RNG_SEED = 2468
DENSE = 20001
COLUMN = NoFlyZone((0.0, 0.0), 1000.0)


def dense_inside(P, zone: NoFlyZone, samples: int = DENSE):
    """(any sample strictly inside, smallest horizontal clearance of the samples in the
    band) by the reference binomial-sum evaluation, m."""
    pos = bezier(P, np.linspace(0.0, 1.0, samples))
    d = np.hypot(pos[:, 0] - zone.center_m[0], pos[:, 1] - zone.center_m[1])
    band = (pos[:, 2] > zone.z_min_m) & (pos[:, 2] < zone.z_max_m)
    inside = bool(np.any(band & (d < zone.radius_m)))
    return inside, (float(d[band].min()) - zone.radius_m) if band.any() else math.inf


def line(p0, p1, degree=6):
    return bernstein.elevate(np.array([p0, p1], dtype=float), degree)


# ------------------------------------------------------------------ the zone itself

@pytest.mark.parametrize("kwargs, field", [
    (dict(center_m=(0.0, 0.0), radius_m=0.0), "no_fly_zone.radius_m"),
    (dict(center_m=(0.0, 0.0), radius_m=-5.0), "no_fly_zone.radius_m"),
    (dict(center_m=(0.0, 0.0), radius_m=math.nan), "no_fly_zone.radius_m"),
    (dict(center_m=(math.nan, 0.0), radius_m=10.0), "no_fly_zone.center_m[0]"),
    (dict(center_m=(0.0, math.inf), radius_m=10.0), "no_fly_zone.center_m"),
    (dict(center_m=(0.0,), radius_m=10.0), "no_fly_zone.center_m"),
    (dict(center_m=(0.0, 0.0), radius_m=10.0, z_min_m=math.nan), "no_fly_zone.z_min_m"),
    (dict(center_m=(0.0, 0.0), radius_m=10.0, z_min_m=500.0, z_max_m=100.0), "no_fly_zone.z_min_m"),
    (dict(center_m=(0.0, 0.0), radius_m=10.0, z_min_m=100.0, z_max_m=100.0), "no_fly_zone.z_min_m"),
    (dict(center_m=(0.0, 0.0), radius_m=True), "no_fly_zone.radius_m"),
])
def test_bad_zone_is_refused_naming_the_field(kwargs, field):
    with pytest.raises(InvalidInputError) as info:
        NoFlyZone(**kwargs)
    assert info.value.field == field


def test_scenario_form_names_the_list_entry_and_key():
    with pytest.raises(InvalidInputError) as info:
        zone_from_dict({"center_m": [0, 0], "radius_m": -1}, "no_fly_zones[2]")
    assert info.value.field == "no_fly_zones[2].radius_m" and info.value.value == -1
    with pytest.raises(InvalidInputError) as info:
        zone_from_dict({"center_m": [0, 0], "radius": 1}, "no_fly_zones[0]")
    assert info.value.field == "no_fly_zones[0].radius"
    z = zone_from_dict({"center_m": [1, 2], "radius_m": 3, "z_max_m": 40}, "z")
    assert z.z_min_m == -math.inf and z.z_max_m == 40.0 and not z.column


def test_flat_form_round_trips_and_refuses_a_partial_zone():
    zones = (NoFlyZone((1.0, 2.0), 300.0), NoFlyZone((-5.0, 7.0), 50.0, 0.0, 120.0))
    flat = zones_to_flat(zones)
    assert flat == [1.0, 2.0, 300.0, -math.inf, math.inf, -5.0, 7.0, 50.0, 0.0, 120.0]
    assert zones_from_flat(flat) == zones
    assert zones_from_flat([]) == () and zones_from_flat(None) == ()
    with pytest.raises(InvalidInputError, match="need 5 per zone"):
        zones_from_flat(flat[:7])
    with pytest.raises(InvalidInputError) as info:
        zones_from_flat(flat[:5] + [0.0, 0.0, 10.0, 9.0, 1.0])
    assert info.value.field == "no_fly_zones[1].z_min_m"


@pytest.mark.parametrize("end, zone, distance", [
    ("start", NoFlyZone((0.0, 2900.0), 200.0), "100.0 m"),
    ("goal", NoFlyZone((0.0, -3000.0), 50.0, 3900.0, 4100.0), "0.0 m"),
])
def test_start_or_goal_inside_a_zone_is_refused_with_the_distance(end, zone, distance):
    with pytest.raises(InvalidInputError) as info:
        dataclasses.replace(make_case1(), no_fly_zones=(zone,))
    assert info.value.field == f"uav[uav1].{end}.position_m"
    assert "no_fly_zones[0]" in info.value.reason and distance in info.value.reason


def test_end_above_a_finite_zone_is_accepted():
    p = dataclasses.replace(make_case1(), no_fly_zones=(NoFlyZone((0.0, 3000.0), 100.0, 0.0, 2999.0),))
    assert len(p.no_fly_zones) == 1


# ------------------------------------------------------------------- certificate

@pytest.mark.parametrize("offset_m, status", [(1001.0, "certified"), (999.0, "violated"),
                                              (1000.2, "certified"), (999.8, "violated")])
def test_certificate_of_a_straight_pass_matches_its_closed_form(offset_m, status):
    # A straight pass at offset d from the axis: the clearance is d - r exactly.
    P = line([-3000.0, offset_m, 1000.0], [3000.0, offset_m, 1000.0])
    c = certify_zone([P], 200.0, COLUMN)
    assert c.status == status
    assert c.clearance_lower_bound_m - 1e-6 <= offset_m - 1000.0 <= c.clearance_sampled_m + 1e-6
    assert c.clearance_sampled_m - c.clearance_lower_bound_m < 2e-3
    assert c.t_s == pytest.approx(100.0, abs=0.5)


def test_a_pass_over_the_top_of_a_finite_zone_is_certified_and_below_it_violated():
    zone = NoFlyZone((0.0, 0.0), 500.0, 0.0, 2000.0)
    over = line([-3000.0, 0.0, 2010.0], [3000.0, 0.0, 2010.0])
    under = line([-3000.0, 0.0, 1990.0], [3000.0, 0.0, 1990.0])
    assert certify_zone([over], 100.0, zone).certified
    assert certify_zone([over], 100.0, zone).clearance_lower_bound_m == math.inf
    assert certify_zone([under], 100.0, zone).status == "violated"


def test_a_climb_through_the_top_of_the_band_inside_the_radius_is_violated():
    # Inside the radius only for |x| < 500; z crosses z_max = 2000 at x = 0.
    zone = NoFlyZone((0.0, 0.0), 500.0, 0.0, 2000.0)
    P = line([-3000.0, 0.0, 1500.0], [3000.0, 0.0, 2500.0])
    c = certify_zone([P], 100.0, zone)
    assert c.status == "violated" and c.t_s < 50.0  # in the band only before mid-flight


@pytest.mark.parametrize("trial", range(120))
def test_certificate_never_calls_safe_what_a_dense_reference_finds_inside(trial):
    rng = np.random.default_rng(RNG_SEED + trial)
    n = int(rng.integers(3, 9))
    P = rng.uniform(-2000.0, 2000.0, size=(n + 1, 3))
    lo = rng.uniform(-2500.0, 0.0) if rng.random() < 0.6 else -math.inf
    hi = rng.uniform(0.0, 2500.0) if rng.random() < 0.6 else math.inf
    zone = NoFlyZone(tuple(rng.uniform(-500.0, 500.0, 2)), float(rng.uniform(100.0, 1500.0)), lo, hi)
    c = certify_zone([P], 10.0, zone)
    inside, clearance = dense_inside(P, zone)
    if c.certified:
        assert not inside
        assert c.clearance_lower_bound_m <= clearance + 1e-6
    if c.status == "violated":
        assert inside or clearance < 1e-6
    if c.certified and math.isfinite(clearance) and math.isfinite(c.clearance_sampled_m):
        # The bracket holds the true minimum, which the dense grid can only overestimate.
        assert c.clearance_sampled_m <= clearance + 1e-2


# ------------------------------------------------------------------------ NLP rows

def _nlp(problem, sep_nodes=40):
    return CooperativeNlp(problem, bernstein.lgl_nodes(20), np.linspace(0.0, 1.0, sep_nodes), T_ref=200.0)


@pytest.mark.parametrize("degree", [6, (6, 5, 7)])
def test_zone_row_jacobian_matches_central_differences(degree):
    # uav1 passes the column's axis region, over the second zone and under the third.
    zones = (NoFlyZone((0.0, 0.0), 1000.0), NoFlyZone((0.0, 2000.0), 400.0, 0.0, 2500.0),
             NoFlyZone((0.0, -2000.0), 400.0, 5000.0, 6000.0))
    p = dataclasses.replace(make_case1(degree=degree), no_fly_zones=zones)
    nlp = _nlp(p)
    from bcbs_ros.core.guess import initial_guess
    T0, cps = initial_guess(p)
    rng = np.random.default_rng(RNG_SEED)
    x = nlp.pack(T0 * 1.05, cps)
    x[1:] += rng.normal(scale=0.05, size=nlp.n_vars - 1)
    zone0 = nlp.n_path_rows + nlp.n_sep_rows
    rows = nlp.all_rows(x)  # fixes the branches at x
    assert set(np.unique(nlp.zone_rows.branch)) >= {0, 1, 2}, "the test point must use every branch"
    sel = Selection.from_flat(nlp, zone0 + np.arange(nlp.n_zone_rows))
    np.testing.assert_array_equal(nlp.rows(x, sel), rows[zone0:])
    J = nlp.jacobian(x, sel)
    h = 1e-6
    fd = np.empty_like(J)
    for k in range(nlp.n_vars):
        e = np.zeros(nlp.n_vars)
        e[k] = h
        fd[:, k] = (nlp.rows(x + e, sel) - nlp.rows(x - e, sel)) / (2 * h)
    np.testing.assert_allclose(J, fd, rtol=1e-6, atol=1e-7 * np.abs(fd).max())


def test_zone_rows_join_a_mixed_selection_in_order():
    p = dataclasses.replace(make_case1(), no_fly_zones=(COLUMN,))
    nlp = _nlp(p)
    x = np.linspace(0.9, 1.1, nlp.n_vars)
    flat = np.array([3, 17, nlp.n_path_rows + 5, nlp.n_path_rows + nlp.n_sep_rows + 7, nlp.n_rows - 1])
    sel = Selection.from_flat(nlp, flat)
    np.testing.assert_array_equal(sel.flat(nlp), flat)
    np.testing.assert_allclose(nlp.rows(x, sel), nlp.all_rows(x)[flat])
    assert nlp.constant_rows[nlp.n_path_rows + nlp.n_sep_rows]  # tau = 0: fixed by the start


def test_a_column_row_is_the_scaled_squared_clearance():
    p = dataclasses.replace(make_case1(), no_fly_zones=(COLUMN,))
    nlp = _nlp(p)
    x = np.linspace(0.9, 1.1, nlp.n_vars)
    rows = nlp.all_rows(x)[nlp.n_path_rows + nlp.n_sep_rows :].reshape(3, 1, -1)
    for i, P in enumerate(nlp.control_points(x)):
        pos = bezier(P, nlp.sep_tau)
        np.testing.assert_allclose(rows[i, 0], (pos[:, 0] ** 2 + pos[:, 1] ** 2 - 1e6) / 1e6, atol=1e-9)


def test_push_outside_moves_only_the_points_inside():
    path = np.array([[0.0, 0.0, 10.0], [500.0, 0.0, 10.0], [3000.0, 0.0, 10.0], [0.0, 0.0, 99999.0]])
    zone = NoFlyZone((0.0, 0.0), 1000.0, 0.0, 50000.0)
    out = push_outside(path, [zone], np.array([0.0, -1.0, 0.0]))
    np.testing.assert_allclose(out[0], [0.0, -1050.0, 10.0])
    np.testing.assert_allclose(out[1], [1050.0, 0.0, 10.0])
    np.testing.assert_array_equal(out[2:], path[2:])


# ------------------------------------------------------------------------- solve

@pytest.mark.parametrize("zone", [COLUMN, NoFlyZone((0.0, 0.0), 1000.0, 2000.0, 3300.0),
                                  NoFlyZone((300.0, -200.0), 600.0)])
def test_case1_around_a_zone_is_certified_and_outside_by_independent_evaluation(zone):
    from bcbs_ros.core.solver import solve
    from reference import assert_plan_within_limits, min_pair_distance

    p = dataclasses.replace(make_case1(), no_fly_zones=(zone,))
    r = solve(p)
    assert r.success, r.message
    (c,) = r.report.zones
    assert c.certified and c.clearance_lower_bound_m >= 0.0
    for P in r.control_points:
        inside, clearance = dense_inside(P, zone)
        assert not inside and clearance >= c.clearance_lower_bound_m - 1e-6
    tau = np.linspace(0.0, 1.0, DENSE)
    assert min_pair_distance(r.control_points, tau) >= p.separation_m
    assert_plan_within_limits(p, r.T_s, r.control_points)
    free = solve(make_case1())
    assert r.T_s >= free.T_s - 1e-6  # a zone only removes plans


def test_a_start_heading_into_a_zone_1m_ahead_gets_no_plan():
    # Every start sits 1 m outside a 2999 m zone up to 3500 m and heads across it: the UAVs
    # fly into the zone at once (no turn is that tight, no climb that steep), so no safe
    # plan exists. (The goals, at 4000 m, are above it: a goal whose hold circle enters a
    # zone is refused before any solve.)
    from bcbs_ros.core.result import SolveStatus
    from bcbs_ros.core.solver import solve

    zone = NoFlyZone((0.0, 0.0), 2999.0, -math.inf, 3500.0)
    p = dataclasses.replace(make_case1(), no_fly_zones=(zone,))
    r = solve(p, budget_s=120.0)
    assert r.status in (SolveStatus.INFEASIBLE, SolveStatus.BUDGET_EXCEEDED) and not r.success
    assert r.report is None or not r.report.ok


def test_a_goal_whose_hold_circle_enters_a_zone_is_refused_naming_it():
    # uav1 ends 600 m south of a 500 m column heading west; its clockwise hold circle
    # (centre north of the goal) would reach inside: no curve of the plan can prevent that.
    vehicle = Vehicle()
    start = BoundaryState.from_position_velocity(np.array([4000.0, -600.0, 3000.0]), np.array([-25.0, 0.0, 0.0]))
    goal = BoundaryState.from_position_velocity(np.array([0.0, -600.0, 3000.0]), np.array([-25.0, 0.0, 0.0]))
    zone = NoFlyZone((0.0, 0.0), 500.0)
    uav = UavSpec(id="uav1", start=start, goal=goal, vehicle=vehicle, degree=6)
    with pytest.raises(InvalidInputError, match=r"hold circle .* no_fly_zones\[0\]") as err:
        Problem((uav,), no_fly_zones=(zone,))
    assert err.value.field == "uav[uav1].goal.position_m"
    # Independently: the level coordinated circle at 80 % of the bank limit (R = V^2 / (g tan phi)),
    # centred R north of the goal, comes within 600 - 2 R of the axis.
    R = 25.0**2 / (vehicle.gravity_mps2 * math.tan(0.8 * vehicle.phi_max_rad))
    assert f"comes {600.0 - 2.0 * R:.1f} m" in str(err.value)
    # Heading east, the circle lies south of the goal, away from the zone: accepted.
    east = BoundaryState.from_position_velocity(np.array([0.0, -600.0, 3000.0]), np.array([25.0, 0.0, 0.0]))
    west_start = BoundaryState.from_position_velocity(np.array([-4000.0, -600.0, 3000.0]), np.array([25.0, 0.0, 0.0]))
    Problem((UavSpec(id="uav1", start=west_start, goal=east, vehicle=vehicle, degree=6),), no_fly_zones=(zone,))


def test_quality_mode_with_zones_solves_by_slsqp_and_certifies():
    # The interior-point stage has no zone rows: with zones the requested degree is SLSQP's.
    from bcbs_ros.core.solver import SolverOptions, solve

    p = dataclasses.replace(make_case1(degree=8), no_fly_zones=(COLUMN,))
    r = solve(p, options=SolverOptions(optimizer="interior"))
    assert r.success, r.message
    assert r.stats.optimizer == "slsqp" and r.report.zones[0].certified
    for P in r.control_points:
        assert not dense_inside(P, COLUMN)[0]


def test_refinement_points_cover_the_stretch_inside_and_its_deepest_point():
    from bcbs_ros.core.zones import REFINE_POINTS_PER_STRETCH, zone_refinement_tau

    # x from -3000 to 3000 at y = 600: inside the 1 km column for |x| < 800, i.e. tau in
    # (1/3 + 1/30 ... ) = (0.3667, 0.6333); deepest at tau = 0.5.
    P = line([-3000.0, 600.0, 1000.0], [3000.0, 600.0, 1000.0])
    tau = np.linspace(0.0, 1.0, 2001)
    got = zone_refinement_tau([P], [COLUMN], tau)
    assert got.min() >= 2200 / 6000 - 1e-3 and got.max() <= 3800 / 6000 + 1e-3
    assert np.any(np.isclose(got, 0.5)) and got.size <= REFINE_POINTS_PER_STRETCH + 1
    assert got.max() - got.min() > 0.25  # spread over the stretch, not bunched at the minimum
    assert zone_refinement_tau([P + [0.0, 500.0, 0.0]], [COLUMN], tau).size == 0  # 1.1 km: outside
