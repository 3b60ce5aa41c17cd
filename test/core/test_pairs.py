"""Pair screening by hull boxes, and the batched coefficients of the certificate."""
import numpy as np
import pytest

from bcbs_ros.core import bernstein
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.pairs import (all_pairs, hull_boxes, pair_differences, pair_lower_bounds, screen_pairs,
                                 squared_distance_coefficients)
from bcbs_ros.core.verify import all_squared_distance_coefficients, certify_separation

from reference import bezier, min_pair_distance

RNG_SEED = 2024


def _random_fleet(rng, n_uavs, degrees=(6,), spread_m=2000.0):
    return [rng.normal(0.0, spread_m, (int(rng.choice(degrees)) + 1, 3)) for _ in range(n_uavs)]


def test_hull_bound_never_exceeds_the_sampled_distance_on_its_piece():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(40):
        cps = _random_fleet(rng, 5, degrees=(3, 6, 9))
        boxes = hull_boxes(cps, 8)
        pairs = np.array([(i, j) for i in range(5) for j in range(i + 1, 5)])
        bound = pair_lower_bounds(boxes, pairs)  # (P, 8)
        for s in range(8):
            tau = np.linspace(s / 8, (s + 1) / 8, 401)
            for p, (i, j) in enumerate(pairs):
                sampled = np.linalg.norm(bezier(cps[i], tau) - bezier(cps[j], tau), axis=1).min()
                assert bound[p, s] <= sampled + 1e-9


def test_parallel_lines_give_their_exact_distance():
    # Two straight lines flown side by side 450 m apart: each box is its own track
    # segment, so the gap is exactly 450 m on every piece.
    a = bernstein.elevate(np.array([[0.0, 0.0, 100.0], [6000.0, 0.0, 100.0]]), 6)
    b = bernstein.elevate(np.array([[0.0, 450.0, 100.0], [6000.0, 450.0, 100.0]]), 6)
    bound = pair_lower_bounds(hull_boxes([a, b], 4), [(0, 1)])
    np.testing.assert_allclose(bound, 450.0, rtol=0, atol=1e-9)


def test_boxes_of_pieces_contain_the_curve_and_follow_tau_order():
    rng = np.random.default_rng(RNG_SEED + 1)
    P = rng.normal(0.0, 1000.0, (8, 3))
    boxes = hull_boxes([P], 16)
    for s in range(16):
        pts = bezier(P, np.linspace(s / 16, (s + 1) / 16, 101))
        assert np.all(pts >= boxes.lower[0, s] - 1e-9) and np.all(pts <= boxes.upper[0, s] + 1e-9)


def test_screen_keeps_every_pair_that_comes_within_reach():
    # The screen may keep a far pair (a box is loose) but must never drop a near one.
    rng = np.random.default_rng(RNG_SEED + 2)
    tau = np.linspace(0.0, 1.0, 2001)
    for _ in range(20):
        cps = _random_fleet(rng, 8, spread_m=3000.0)
        screen = screen_pairs(cps, 900.0)
        for (i, j), near in zip(screen.pairs, screen.near):
            closest = min_pair_distance([cps[i], cps[j]], tau)
            if closest < 900.0:
                assert near, f"pair {(i, j)} comes within {closest:.1f} m but was screened out"
        assert screen.n_far == int(np.count_nonzero(~screen.near))


def test_screen_drops_a_pair_kept_far_apart():
    a = bernstein.elevate(np.array([[0.0, 0.0, 0.0], [5000.0, 0.0, 0.0]]), 6)
    b = a + np.array([0.0, 2000.0, 0.0])
    c = a + np.array([0.0, 300.0, 0.0])
    screen = screen_pairs([a, b, c], 600.0)
    assert screen.pairs.tolist() == [[0, 1], [0, 2], [1, 2]]
    assert screen.near.tolist() == [False, True, False]


@pytest.mark.parametrize("segments", [0, 3, 2.0, True])
def test_screen_refuses_a_piece_count_that_is_not_a_power_of_two(segments):
    with pytest.raises(InvalidInputError, match="segments"):
        hull_boxes([np.zeros((7, 3))], segments)


@pytest.mark.parametrize("reach", [0.0, -5.0, float("nan"), float("inf")])
def test_screen_refuses_a_reach_that_is_not_a_positive_distance(reach):
    with pytest.raises(InvalidInputError, match="reach_m"):
        screen_pairs([np.zeros((7, 3)), np.ones((7, 3))], reach)


def test_screen_refuses_a_malformed_curve():
    with pytest.raises(InvalidInputError, match=r"control_points\[1\]"):
        screen_pairs([np.zeros((7, 3)), np.full((7, 3), np.nan)], 300.0)


def test_batched_coefficients_equal_the_pairwise_ones_and_the_sampled_square():
    rng = np.random.default_rng(RNG_SEED + 3)
    cps = _random_fleet(rng, 6, degrees=(3, 6, 8))
    pairs, coefficients = all_squared_distance_coefficients(cps)
    assert len(pairs) == len(coefficients) == 15
    tau = np.linspace(0.0, 1.0, 97)
    for (i, j), c in zip(pairs, coefficients):
        np.testing.assert_array_equal(c, squared_distance_coefficients(cps[i], cps[j]))
        d = bezier(cps[i], tau) - bezier(cps[j], tau)
        np.testing.assert_allclose(bezier(c[:, None], tau)[:, 0], np.einsum("ka,ka->k", d, d), rtol=1e-9)


def test_certificate_brackets_the_dense_minimum_over_every_pair_of_a_fleet():
    # Independent check over all pairs: the certificate's lower bound is below the
    # densely sampled minimum, its sampled minimum above the true one (within tol).
    rng = np.random.default_rng(RNG_SEED + 4)
    tau = np.linspace(0.0, 1.0, 20001)
    for _ in range(5):
        cps = _random_fleet(rng, 12, spread_m=4000.0)
        cert = certify_separation(cps, 100.0, 300.0)
        dense = min_pair_distance(cps, tau)
        assert cert.min_lower_bound_m <= dense + 1e-6
        assert cert.min_sampled_m >= cert.min_lower_bound_m
        assert cert.min_sampled_m - dense <= 1.0  # the dense grid's own step is the slack


@pytest.mark.parametrize("n_uavs", [1, 2, 5])
def test_pair_differences_are_each_pairs_offsets_and_squared_distances(n_uavs):
    rng = np.random.default_rng(RNG_SEED)
    positions = rng.normal(size=(7, n_uavs, 3)) * 1000.0
    pairs = all_pairs(n_uavs)
    delta, d2 = pair_differences(positions, pairs)
    assert delta.shape == (7, len(pairs), 3) and d2.shape == (len(pairs), 7)
    for p, (i, j) in enumerate(pairs):
        np.testing.assert_array_equal(delta[:, p], positions[:, i] - positions[:, j])
        np.testing.assert_allclose(d2[p], [float(np.dot(d, d)) for d in positions[:, i] - positions[:, j]], rtol=1e-14)
