"""The judge of "safe": dense check and the Bernstein separation certificate."""
import functools
import math

import numpy as np
import pytest

from bcbs_ros.core import bernstein
from bcbs_ros.core.bernstein import MAX_DEGREE
from bcbs_ros.core.pairs import squared_distance_coefficients
from bcbs_ros.core.verify import CONSTRAINT_NAMES, MAX_SUBDIVISIONS, VERIFY_RTOL, certify_separation, verify

from reference import bezier, closest_pair

RNG_SEED = 12345


def _line(p0, p1, degree=6):
    return bernstein.elevate(np.array([p0, p1], dtype=float), degree)


def test_certificate_catches_a_head_on_pass_that_a_100_point_check_misses():
    # Opposite tracks 295 m apart at 30 m/s each, closest at t = 100 s of T = 200 s,
    # between two samples of a 100-point uniform grid.
    T, E_d = 200.0, 300.0
    a = _line([-3000.0, 0.0, 3000.0], [3000.0, 0.0, 3000.0])
    b = _line([3000.0, 295.0, 3000.0], [-3000.0, 295.0, 3000.0])
    tau = np.linspace(0.0, 1.0, 100)
    sampled = np.linalg.norm(bernstein.evaluate(a, tau) - bernstein.evaluate(b, tau), axis=1)
    assert sampled.min() > E_d, "the construction must fool the 100-point check"
    cert = certify_separation([a, b], T, E_d, ("a", "b"))
    assert cert.status == "violated"
    assert cert.min_lower_bound_m == pytest.approx(295.0, abs=1e-3)
    assert cert.t_s == pytest.approx(100.0, abs=0.5)
    assert cert.pair == ("a", "b")


def test_squared_distance_coefficients_are_the_polynomial():
    rng = np.random.default_rng(RNG_SEED)
    Pi, Pj = rng.normal(size=(7, 3)), rng.normal(size=(5, 3))
    c = squared_distance_coefficients(Pi, Pj)
    assert c.shape == (13,)
    t = np.linspace(0, 1, 33)
    d2 = np.sum((bernstein.evaluate(Pi, t) - bernstein.evaluate(Pj, t)) ** 2, axis=1)
    np.testing.assert_allclose(bernstein.evaluate(c, t)[:, 0], d2, atol=1e-12)


def _assert_certificate_brackets(cert, dense, E_d):
    """The certificate against the dense minimum ``dense`` of the same curves, m."""
    assert cert.min_lower_bound_m <= dense + 1e-9
    assert cert.min_sampled_m >= cert.min_lower_bound_m
    assert cert.min_sampled_m - dense < 2e-3  # the bracket is refined to 1e-3 m
    if cert.certified:
        assert dense >= E_d
    if dense < E_d - 1e-3:
        assert cert.status == "violated"


def test_certificate_brackets_the_dense_minimum_on_seeded_random_plans():
    """Cross-check (mav_trajectory_generation style): certified implies the dense sample agrees."""
    rng = np.random.default_rng(RNG_SEED)
    t = np.linspace(0.0, 1.0, 20001)
    for _ in range(300):
        N = int(rng.integers(2, 5))
        cps = [rng.normal(size=(7, 3)) * 400.0 + rng.normal(size=3) * 300.0 for _ in range(N)]
        E_d = float(rng.uniform(50.0, 400.0))
        cert = certify_separation(cps, 100.0, E_d)
        pos = [bernstein.evaluate(P, t) for P in cps]
        dense = min(np.linalg.norm(pos[i] - pos[j], axis=1).min() for i in range(N) for j in range(i + 1, N))
        _assert_certificate_brackets(cert, dense, E_d)


def _mixed_degree_uav(rng, degrees):
    """One UAV's random per-axis curves of ``degrees`` (3 ints): the axes' own control
    points (for the independent evaluation), and the (n+1, 3) array elevated to the
    highest, as the solver returns mixed-degree plans."""
    axes = [rng.normal(size=n + 1) * 400.0 + rng.normal() * 300.0 for n in degrees]
    top = max(degrees)
    return axes, np.column_stack([bernstein.elevate(c, top)[:, 0] for c in axes])


#: Dense grid of the certificate cross-checks, tau.
DENSE_TAU = np.linspace(0.0, 1.0, 20001)


@functools.lru_cache(maxsize=None)
def _dense_basis(n):
    """Degree-n Bernstein basis at DENSE_TAU by binomial sums, (20001, n+1)."""
    return bezier(np.eye(n + 1), DENSE_TAU)


def _dense_minimum(uav_axes):
    """Smallest pair distance at DENSE_TAU of curves given per axis (own binomial sums), m."""
    return closest_pair(np.column_stack([_dense_basis(c.size - 1) @ c for c in axes]) for axes in uav_axes)


@pytest.mark.parametrize("degree_sets, plans", [
    ([(4, 7, 9), (9, 4, 7), (7, 9, 4), (6, 6, 6), (2, 11, 5)], 120),
    ([(MAX_DEGREE,) * 3, (4, 7, MAX_DEGREE), (MAX_DEGREE, 25, 12), (33, MAX_DEGREE, 1)], 100),
], ids=["mixed per-axis degrees", "up to MAX_DEGREE"])
def test_certificate_brackets_the_dense_minimum_for_mixed_and_high_degrees(degree_sets, plans):
    rng = np.random.default_rng(RNG_SEED)
    statuses = set()
    for _ in range(plans):
        N = int(rng.integers(2, 4))
        uavs = [_mixed_degree_uav(rng, degree_sets[int(rng.integers(len(degree_sets)))]) for _ in range(N)]
        E_d = float(rng.uniform(50.0, 400.0))
        cert = certify_separation([P for _, P in uavs], 100.0, E_d)
        _assert_certificate_brackets(cert, _dense_minimum([axes for axes, _ in uavs]), E_d)
        statuses.add(cert.status)
    assert {"certified", "violated"} <= statuses  # both outcomes were judged


def test_certificate_is_indeterminate_when_not_allowed_to_subdivide():
    a = _line([-3000.0, 0.0, 0.0], [3000.0, 0.0, 0.0])
    b = _line([3000.0, 310.0, 0.0], [-3000.0, 310.0, 0.0])
    cert = certify_separation([a, b], 200.0, 300.0, max_subdivisions=0)
    assert cert.status == "indeterminate"
    assert certify_separation([a, b], 200.0, 300.0).status == "certified"


def test_certificate_of_a_non_finite_curve_is_never_certified():
    # Non-finite coefficients take the array path, whose NaN minimum decides nothing.
    a = _line([-3000.0, 0.0, 0.0], [3000.0, 0.0, 0.0])
    b = _line([3000.0, 900.0, 0.0], [-3000.0, 900.0, 0.0])
    b[2, 1] = np.nan
    cert = certify_separation([a, b], 200.0, 300.0)
    assert cert.status == "indeterminate" and not cert.certified


def test_single_uav_is_trivially_separated():
    cert = certify_separation([_line([0, 0, 0], [1, 0, 0])], 10.0, 300.0)
    assert cert.certified and math.isinf(cert.min_lower_bound_m)


def test_case1_plan_verifies_with_every_constraint_reported(case1_problem, case1_result):
    report = verify(case1_problem, case1_result.T_s, case1_result.control_points)
    assert report.ok
    assert tuple(c.name for c in report.constraints) == CONSTRAINT_NAMES
    assert report.samples_per_uav >= 2000
    for c in report.constraints:
        assert c.margin >= -VERIFY_RTOL * max(1.0, abs(c.limit)) * 10
    assert report.separation.certified
    assert all(v == 0.0 for v in report.max_violation.values())


def test_flying_the_same_curves_faster_breaks_the_speed_limit(case1_problem, case1_result):
    report = verify(case1_problem, 0.9 * case1_result.T_s, case1_result.control_points)
    assert not report.ok
    speed = next(c for c in report.constraints if c.name == "speed_max")
    assert speed.margin < -1.0 and speed.unit == "m/s"
    assert report.max_violation["speed_max"] == pytest.approx(-speed.margin)


def test_verify_with_margins_is_verify_plus_the_margins_it_judged(case1_problem, case1_result):
    from bcbs_ros.core.verify import dense_margins, verify_with_margins
    r = case1_result
    # A plan 1 % too fast fails its speed limit: the margins must show where.
    for T in (r.T_s, 0.99 * r.T_s):
        report, (tau, margins, limits, scales) = verify_with_margins(case1_problem, T, r.control_points)
        assert report == verify(case1_problem, T, r.control_points)
        ref = dense_margins(case1_problem, T, r.control_points)
        for got, want in zip((tau, margins, limits, scales), ref):
            np.testing.assert_array_equal(got, want)
        worst = {c.name: c.margin for c in report.constraints}
        assert worst["speed_max"] == pytest.approx(margins[:, :, CONSTRAINT_NAMES.index("speed_max")].min())
    assert not report.ok and worst["speed_max"] < 0


def test_a_boundary_state_from_vectors_names_the_position_field_it_was_given():
    from bcbs_ros.core import BoundaryState
    from bcbs_ros.core.errors import InvalidInputError
    with pytest.raises(InvalidInputError) as err:
        BoundaryState.from_position_velocity([2.0e6, 0.0, 3000.0], [25.0, 0.0, 0.0],
                                             field="uav1 start velocity", position_field="uav1 start position")
    assert err.value.field == "uav1 start position" and "(2000000.0, 0.0, 3000.0)" in str(err.value)
    with pytest.raises(InvalidInputError) as err:
        BoundaryState.from_position_velocity([0.0, 0.0, 3000.0], [0.0, 0.0, 0.0], field="uav1 start velocity")
    assert err.value.field == "uav1 start velocity"


def _crossing_pair_below(rng):
    """Two UAVs of per-axis degrees (1, MAX_DEGREE, 9) and (4, 7, MAX_DEGREE) passing
    head-on about 295 m apart at tau = 1/3 (between any dyadic subdivision point), with
    small wiggles of full degree on the lateral axes. Returns (per-axis control points of
    each, elevated (n+1, 3) arrays)."""
    def axis(start, end, degree, wiggle):
        return bernstein.elevate([start, end], degree)[:, 0] + rng.normal(size=degree + 1) * wiggle

    a = [axis(-3000.0, 3000.0, 1, 0.0), axis(0.0, 0.0, MAX_DEGREE, 3.0), axis(3000.0, 3000.0, 9, 2.0)]
    b = [axis(1000.0, -5000.0, 4, 0.0), axis(295.0, 295.0, 7, 3.0), axis(3000.0, 3000.0, MAX_DEGREE, 2.0)]
    return [a, b], [np.column_stack([bernstein.elevate(c, MAX_DEGREE)[:, 0] for c in axes]) for axes in (a, b)]


def test_certificate_never_certifies_a_high_degree_pair_that_dips_below_E_d_between_samples():
    from scipy.optimize import minimize_scalar
    rng = np.random.default_rng(RNG_SEED)
    axes, cps = _crossing_pair_below(rng)

    def distance(tau):
        return float(np.linalg.norm([bezier(c, [tau])[0] - bezier(d, [tau])[0] for c, d in zip(*axes)]))

    closest = minimize_scalar(distance, bounds=(0.3, 0.36), method="bounded", options={"xatol": 1e-12})
    assert abs(closest.x - 1 / 3) < 2e-3
    E_d = closest.fun + 1.0  # 1 m of intrusion at the closest approach
    # The construction fools a check at 101 uniform tau (spacing 0.01, the nearest 1/300
    # from the crossing, 40 m of relative travel) and the dense grid sees the intrusion.
    tau = np.linspace(0.0, 1.0, 101)
    assert closest_pair(np.column_stack([bezier(c, tau) for c in a]) for a in axes) > E_d
    assert _dense_minimum(axes) < E_d
    for cap in (0, 1, 2, 4, 8, 16, 64, MAX_SUBDIVISIONS):
        cert = certify_separation(cps, 200.0, E_d, ("a", "b"), max_subdivisions=cap)
        assert cert.status in ("violated", "indeterminate"), cap
        assert cert.min_lower_bound_m <= closest.fun + 1e-9
    assert cert.status == "violated" and cert.min_sampled_m == pytest.approx(closest.fun, abs=2e-3)
    assert cert.t_s == pytest.approx(200.0 / 3, abs=0.5)
