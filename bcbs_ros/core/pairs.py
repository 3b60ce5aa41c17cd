r"""Pair screening: lower bounds on the distance of two Bezier curves at equal tau.

A Bezier curve on ``[a, b]`` lies in the convex hull of the control points of that piece
(de Casteljau subdivision), so in their axis-aligned box. For UAVs i and j and a piece s
of ``[0, 1]`` cut into ``S`` equal pieces, with boxes :math:`[l_i, h_i]`, :math:`[l_j, h_j]`,

.. math::

    \min_{\tau \in s} |p_i(\tau) - p_j(\tau)| \;\ge\; \Big|\max\big(0,\ l_i - h_j,\ l_j - h_i\big)\Big|,

the gap taken per axis. The bound of a pair is the minimum over its pieces. A pair whose
bound is at least ``reach_m`` provably never comes closer than that: the solver's
screening of separation rows and the certificate use this to skip work on far pairs
without losing any pair (:func:`screen_pairs`).

Also the pair list i < j every pairwise module uses (:func:`all_pairs`) and the exact
Bernstein coefficients of a pair's squared distance (:func:`squared_distance_coefficients`,
the certificates' polynomial).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import bernstein
from .errors import InvalidInputError

#: Pieces per curve of the default screen (a power of two: halving twice more than
#: once costs little and tightens the boxes near a crossing).
DEFAULT_SEGMENTS = 8


@dataclass(frozen=True)
class HullBoxes:
    """Axis-aligned boxes of the control polygons of each curve's pieces.

    Attributes
    ----------
    lower, upper : ndarray (N, S, 3), m: corners of the box of piece s of UAV k.
    """

    lower: np.ndarray
    upper: np.ndarray

    @property
    def segments(self) -> int:
        return int(self.lower.shape[1])


@dataclass(frozen=True)
class PairScreen:
    """Which pairs can come within ``reach_m``.

    Attributes
    ----------
    pairs : ndarray (P, 2) of UAV indices (i < j).
    lower_bound_m : ndarray (P,), m: a lower bound of each pair's distance over [0, 1].
    reach_m : the distance screened against, m.
    near : ndarray (P,) bool, ``lower_bound_m < reach_m``: the pairs that keep their rows.
    """

    pairs: np.ndarray
    lower_bound_m: np.ndarray
    reach_m: float
    near: np.ndarray

    @property
    def n_far(self) -> int:
        """Pairs provably farther apart than ``reach_m`` at every tau."""
        return int(np.count_nonzero(~self.near))


def all_pairs(n_uavs: int) -> np.ndarray:
    """Every pair i < j of ``n_uavs`` UAVs, ndarray (P, 2) in order (0, 1), (0, 2) ..."""
    N = int(n_uavs)
    return np.array([(i, j) for i in range(N) for j in range(i + 1, N)], dtype=int).reshape(-1, 2)


def pair_differences(positions: np.ndarray, pairs: np.ndarray):
    """(delta, d2): p_i - p_j of every pair at every node, (ks, P, 3) m (a view), and its
    squared norm, (P, ks) m^2, from positions (ks, N, 3) m and pairs (P, 2).

    Gathered UAV by UAV, whole (ks, 3) blocks at a time: the same numbers as gathering
    along the UAV axis of ``positions``, which copies three floats at a time.
    """
    by_uav = positions.transpose(1, 0, 2).copy()
    d = by_uav[pairs[:, 0]] - by_uav[pairs[:, 1]]
    return d.transpose(1, 0, 2), np.einsum("pqa,pqa->pq", d, d)


def squared_distance_coefficients(P_i, P_j) -> np.ndarray:
    """Bernstein coefficients of |p_i(tau) - p_j(tau)|^2, shape (2n+1,), m^2.

    Parameters
    ----------
    P_i, P_j : ndarray (n_i+1, 3), (n_j+1, 3); elevated to the larger degree first.
    """
    n = max(P_i.shape[0], P_j.shape[0]) - 1
    D = bernstein.elevate(P_i, n) - bernstein.elevate(P_j, n)
    return bernstein.product(D.T, D.T).sum(axis=0)


def _common_degree(control_points) -> np.ndarray:
    """Control points of every curve at the highest degree, ndarray (N, n+1, 3), m."""
    cps = [np.asarray(P, dtype=float) for P in control_points]
    for k, P in enumerate(cps):
        if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 1 or not np.all(np.isfinite(P)):
            raise InvalidInputError(f"control_points[{k}]", getattr(P, "shape", P),
                                    "must be a finite (n+1, 3) array, m")
    n = max(P.shape[0] for P in cps) - 1
    return np.stack([bernstein.elevate(P, n) for P in cps])


def hull_boxes(control_points, segments: int = DEFAULT_SEGMENTS) -> HullBoxes:
    """Boxes of each curve's pieces, ``segments`` equal pieces of [0, 1] (a power of 2).

    Parameters
    ----------
    control_points : sequence of ndarray (n_k+1, 3), m (elevated to the highest degree).
    segments : pieces per curve, a power of two >= 1.
    """
    if isinstance(segments, bool) or not isinstance(segments, (int, np.integer)) or segments < 1 \
            or segments & (segments - 1):
        raise InvalidInputError("segments", segments, "must be a power of two >= 1")
    P = _common_degree(control_points)  # (N, n+1, 3)
    pieces = P.transpose(0, 2, 1)[:, None]  # (N, 1, 3, n+1): pieces along axis 1
    while pieces.shape[1] < segments:
        left, right = bernstein.subdivide_many(pieces, 0.5)
        # Interleave so that piece order follows tau.
        pieces = np.stack((left, right), axis=2).reshape(pieces.shape[0], -1, *pieces.shape[2:])
    return HullBoxes(lower=pieces.min(axis=-1), upper=pieces.max(axis=-1))


def pair_lower_bounds(boxes: HullBoxes, pairs) -> np.ndarray:
    """Per pair and piece, a lower bound of the distance at equal tau, ndarray (P, S), m."""
    pairs = np.asarray(pairs, dtype=int).reshape(-1, 2)
    i, j = pairs[:, 0], pairs[:, 1]
    gap = np.maximum(0.0, np.maximum(boxes.lower[i] - boxes.upper[j], boxes.lower[j] - boxes.upper[i]))
    return np.sqrt(np.einsum("psa,psa->ps", gap, gap))


def screen_pairs(control_points, reach_m: float, *, pairs=None,
                 segments: int = DEFAULT_SEGMENTS) -> PairScreen:
    """The pairs whose curves can come within ``reach_m`` of each other (hull bound).

    Parameters
    ----------
    control_points : sequence of ndarray (n_k+1, 3), one per UAV, m.
    reach_m : distance, m (> 0).
    pairs : ndarray (P, 2) of UAV indices; default every pair i < j.
    segments : pieces per curve for the boxes (power of two).
    """
    if not (isinstance(reach_m, (int, float, np.floating)) and np.isfinite(reach_m) and reach_m > 0):
        raise InvalidInputError("reach_m", reach_m, "must be a finite distance > 0, m")
    pairs = all_pairs(len(control_points)) if pairs is None else np.asarray(pairs, dtype=int).reshape(-1, 2)
    if not pairs.size:
        empty = np.zeros(0)
        return PairScreen(pairs, empty, float(reach_m), empty.astype(bool))
    lower = pair_lower_bounds(hull_boxes(control_points, segments), pairs).min(axis=1)
    return PairScreen(pairs, lower, float(reach_m), lower < reach_m)
