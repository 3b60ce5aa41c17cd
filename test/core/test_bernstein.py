"""Bernstein/Bezier maths against closed forms, scipy.interpolate.BPoly and identities."""
import math

import numpy as np
import pytest
from numpy.polynomial import legendre
from scipy.interpolate import BPoly

from bcbs_ros.core import bernstein
from bcbs_ros.core.errors import InvalidInputError

RNG_SEED = 12345


def test_cubic_basis_matches_hand_expansion():
    t = np.array([0.0, 0.25, 0.5, 1.0])
    expected = np.stack([(1 - t) ** 3, 3 * t * (1 - t) ** 2, 3 * t**2 * (1 - t), t**3], axis=1)
    np.testing.assert_allclose(bernstein.basis(3, t), expected, atol=1e-15)


@pytest.mark.parametrize("n", [0, 1, 3, 6, 10, 20, 40])
def test_partition_of_unity_and_derivatives_sum_to_zero(n):
    t = np.linspace(-0.2, 1.2, 57)
    np.testing.assert_allclose(bernstein.basis(n, t).sum(axis=1), 1.0, atol=1e-11)
    for order in (1, 2):
        np.testing.assert_allclose(bernstein.basis_derivative(n, t, order).sum(axis=1), 0.0,
                                   atol=1e-7 * max(1, n) ** order * 10 ** (n / 10))


@pytest.mark.parametrize("n", [3, 6, 10, 16, 20])
def test_evaluation_and_derivatives_match_scipy_bpoly(n):
    rng = np.random.default_rng(RNG_SEED + n)
    P = rng.normal(size=(n + 1, 3)) * 1000.0
    t = rng.uniform(0.0, 1.0, 101)
    ref = BPoly(P[:, None, :], [0.0, 1.0])
    for order in (0, 1, 2):
        np.testing.assert_allclose(bernstein.evaluate(P, t, order), ref(t, nu=order),
                                   rtol=1e-11, atol=1e-8 * 1000 * n**order)


def test_errata_item4_first_derivative_rule():
    # B'_{n,j} = n (B_{n-1,j-1} - B_{n-1,j}) with the out-of-range terms zero.
    n = 7
    t = np.linspace(0, 1, 13)
    lower = np.zeros((t.size, n + 2))
    lower[:, 1:-1] = bernstein.basis(n - 1, t)
    np.testing.assert_allclose(bernstein.basis_derivative(n, t, 1), n * (lower[:, :-1] - lower[:, 1:]), atol=1e-12)


def test_derivative_control_points_vs_finite_differences():
    rng = np.random.default_rng(RNG_SEED)
    P = rng.normal(size=(9, 3))
    t = np.linspace(0.1, 0.9, 9)
    h = 1e-6
    fd = (bernstein.evaluate(P, t + h) - bernstein.evaluate(P, t - h)) / (2 * h)
    np.testing.assert_allclose(bernstein.evaluate(bernstein.derivative_control_points(P), t), fd, atol=1e-7)
    D2 = bernstein.derivative_control_points(P, 2)
    np.testing.assert_allclose(bernstein.evaluate(D2, t), bernstein.evaluate(P, t, 2), atol=1e-10)


def test_endpoint_derivatives_are_eq14():
    n = 6
    B1 = bernstein.basis_derivative(n, [0.0, 1.0], 1)
    np.testing.assert_allclose(B1[0], [-n, n, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(B1[1], [0, 0, 0, 0, 0, -n, n])


def test_elevation_keeps_the_curve():
    rng = np.random.default_rng(RNG_SEED)
    P = rng.normal(size=(7, 3))
    t = rng.uniform(0, 1, 50)
    Q = bernstein.elevate(P, 15)
    assert Q.shape == (16, 3)
    np.testing.assert_allclose(bernstein.evaluate(Q, t), bernstein.evaluate(P, t), atol=1e-12)
    np.testing.assert_allclose(Q[[0, -1]], P[[0, -1]])
    with pytest.raises(InvalidInputError, match="new_degree"):
        bernstein.elevate(P, 5)


@pytest.mark.parametrize("split", [0.5, 0.3, 0.9])
def test_subdivision_halves_equal_the_parent(split):
    rng = np.random.default_rng(RNG_SEED)
    P = rng.normal(size=(8, 3))
    left, right = bernstein.subdivide(P, split)
    s = np.linspace(0, 1, 21)
    np.testing.assert_allclose(bernstein.evaluate(left, s), bernstein.evaluate(P, split * s), atol=1e-12)
    np.testing.assert_allclose(bernstein.evaluate(right, s), bernstein.evaluate(P, split + (1 - split) * s), atol=1e-12)


@pytest.mark.parametrize("split", [0.5, 0.3])
def test_row_subdivision_is_subdivide_many_bit_for_bit(split):
    # The certificate's list form must give exactly the numbers of the array form.
    rng = np.random.default_rng(RNG_SEED)
    for n in (1, 6, 12, 40):
        c = rng.normal(size=n + 1) * 1e5
        left, right = bernstein.subdivide_row(c.tolist(), split)
        ref_left, ref_right = bernstein.subdivide_many(c, split)
        assert np.array_equal(left, ref_left) and np.array_equal(right, ref_right)
        s = np.linspace(0, 1, 11)
        np.testing.assert_allclose(bernstein.evaluate(np.array(left), s)[:, 0],
                                   bernstein.evaluate(c, split * s)[:, 0], rtol=1e-12, atol=1e-7)


def test_product_coefficients_give_the_product_polynomial():
    rng = np.random.default_rng(RNG_SEED)
    a, b = rng.normal(size=6), rng.normal(size=4)
    t = np.linspace(0, 1, 17)
    c = bernstein.product(a, b)
    assert c.shape == (9,)
    np.testing.assert_allclose(bernstein.evaluate(c, t)[:, 0],
                               bernstein.evaluate(a, t)[:, 0] * bernstein.evaluate(b, t)[:, 0], atol=1e-12)


def test_lgl_nodes_are_the_roots_of_the_legendre_derivative():
    for m in (3, 10, 100):
        x = 2 * bernstein.lgl_nodes(m) - 1
        assert x[0] == -1 and x[-1] == 1 and np.all(np.diff(x) > 0)
        roots = np.sort(legendre.Legendre.basis(m - 1).deriv().roots().real)
        np.testing.assert_allclose(x[1:-1], roots, atol=1e-12)


def test_cached_basis_matrices_are_read_only():
    B = bernstein.lgl_basis_matrices(6, 20)
    assert B.B0.shape == (20, 7) and not B.B0.flags.writeable
    assert bernstein.lgl_basis_matrices(6, 20) is B


@pytest.mark.parametrize("bad", [-1, 2.5, True, 41])
def test_bad_degree_is_refused_with_its_value(bad):
    with pytest.raises(InvalidInputError, match=re_escape(repr(bad))):
        bernstein.basis(bad, [0.5])


def re_escape(s):
    import re
    return re.escape(s)


def test_non_finite_tau_is_refused():
    with pytest.raises(InvalidInputError, match="tau"):
        bernstein.basis(3, [0.1, math.nan])


def test_a_trajectory_with_a_non_finite_control_point_names_its_index_and_value():
    from bcbs_ros.core.errors import InvalidInputError
    from bcbs_ros.core.trajectory import BezierTrajectory
    P = np.zeros((7, 3))
    P[4, 2] = np.nan
    with pytest.raises(InvalidInputError) as err:
        BezierTrajectory(P, 10.0)
    assert err.value.field == "control_points[4, 2]" and "nan" in str(err.value)
