r"""The ``"layered"`` start for large fleets: rings of bent lines stacked in altitude layers.

Each UAV k flies its straight line plus a bump :math:`\sin(\pi\tau)(a_k r_k + b_k e_z)`,
``r_k`` the horizontal unit vector to the right of its line, ``e_z`` up. The offset start
(:mod:`bcbs_ros.core.guess`) bends every line right by the radius of a regular N-gon of
side E_d, a ring that grows with N (2.4 km at N = 50 over a 6 km crossing): far longer
than the plan, whose fleet spreads in 3-D. Here the UAVs are dealt into L layers, each
layer a ring of its own size m, :math:`a_k = E_d / (2\sin(\pi/m))`, the layers
``LAYER_SPACING`` E_d apart at mid-flight (:math:`b_k`), centred on the straight lines.
L minimises the largest bend, the ring against the outermost layer's height weighted by
``VERTICAL_WEIGHT`` (:func:`layer_count`). The dealing is greedy: each UAV in turn joins
the non-full layer where its straight line's separation shortfall against the layer's
UAVs is least, so UAVs whose lines run close (neighbours side by side, lines crossing
near the same tau) land in different layers. Nothing in it assumes a circle.

T0 is the longest bent path over 15/16 of the slowest v_max (in wind: 0.96 of it, at the
ground speed along the straight line): the mean speed along that path is the start
speed (the offset start takes T0 from the straight line). The bend is flown uniformly in tau, so
it is fastest where it is steepest, near the ends: there the start can still exceed
v_max a little, and the solve's first steps restore it.
No-fly zones and a time on target are handled as the offset start handles them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import bernstein
from .guess import _right_of, fit_free_points, start_T  # guess imports this module only when called
from .problem import Problem
from .wind import ground_speed_along, is_still
from .zones import push_outside

#: Vertical spacing of the layers at mid-flight, in E_d: room for the Bezier fit's
#: deviation from the bent line.
LAYER_SPACING = 1.1
#: Weight of a layer's height against a ring's radius in :func:`layer_count`: climbing
#: costs thrust, and the thrust and climb limits are near at the ends of a bump.
VERTICAL_WEIGHT = 3.0
#: Separation, in E_d, under which two straight lines' shortfall counts in the dealing.
SHORTFALL_SEPARATION = 1.15
#: Uniform tau at which the dealing compares straight lines.
DEALING_SAMPLES = 41
#: Samples of a bent line for its length.
LENGTH_SAMPLES = 129


@dataclass(frozen=True)
class LayeredBends:
    """The bends of the layered start.

    layer : ndarray (N,) int, each UAV's layer, 0 the lowest.
    lateral_m : ndarray (N,), a_k, m, to the right of each UAV's line.
    vertical_m : ndarray (N,), b_k, m, up.
    """

    layer: np.ndarray
    lateral_m: np.ndarray
    vertical_m: np.ndarray


def _frames(problem: Problem):
    """Starts (N, 3) m, straight displacements (N, 3) m, right units (N, 3)."""
    p0 = np.array([u.start.position for u in problem.uavs], dtype=float)
    d = np.array([u.goal.position for u in problem.uavs], dtype=float) - p0
    return p0, d, np.array([_right_of(dk) for dk in d]).reshape(-1, 3)


def _ring_radius_m(m: int, separation_m: float) -> float:
    """Radius of a regular m-gon of side E_d, m (0 for fewer than 2)."""
    return separation_m / (2.0 * math.sin(math.pi / m)) if m >= 2 else 0.0


def layer_count(n: int, separation_m: float) -> int:
    """Layers L for N UAVs: the L minimising ring(ceil(N / L))^2 + VERTICAL_WEIGHT
    (LAYER_SPACING E_d (L - 1) / 2)^2, the squared largest bend."""
    def worst(L):
        top = LAYER_SPACING * separation_m * (L - 1) / 2.0
        return _ring_radius_m(math.ceil(n / L), separation_m) ** 2 + VERTICAL_WEIGHT * top ** 2
    return min(range(1, max(n, 1) + 1), key=worst)


def layered_bends(problem: Problem) -> LayeredBends:
    """The layers and bends of the layered start for ``problem`` (module docstring)."""
    p0, d, _ = _frames(problem)
    n = len(p0)
    E = problem.separation_m
    L = layer_count(n, E)
    room = math.ceil(n / L)
    tau = np.linspace(0.0, 1.0, DEALING_SAMPLES)
    layer = np.full(n, -1)
    for k in range(n):
        # Shortfall of k's straight line against every UAV's, summed over tau: (N,).
        rel = (p0[k] - p0)[:, None, :] + tau[None, :, None] * (d[k] - d)[:, None, :]  # (N, s, 3)
        dist2 = np.einsum("jsa,jsa->js", rel, rel)
        shortfall = np.sum(np.maximum(0.0, 1.0 - dist2 / (SHORTFALL_SEPARATION * E) ** 2) ** 2, axis=1)
        cost = [math.inf if np.count_nonzero(layer == l) >= room else float(np.sum(shortfall[layer == l]))
                for l in range(L)]
        layer[k] = int(np.argmin(cost))
    sizes = np.bincount(layer, minlength=L)
    ring = np.array([_ring_radius_m(int(m), E) for m in sizes])
    return LayeredBends(layer, ring[layer], LAYER_SPACING * E * (layer - (L - 1) / 2.0))


def _bent_paths(p0, d, right, bends: LayeredBends, tau: np.ndarray) -> np.ndarray:
    """Bent lines at ``tau`` (k,), shape (N, k, 3), m."""
    side = bends.lateral_m[:, None] * right
    side[:, 2] += bends.vertical_m
    return p0[:, None, :] + tau[None, :, None] * d[:, None, :] + np.sin(np.pi * tau)[None, :, None] * side[:, None, :]


def layered_start(problem: Problem, speed_fraction: float, wind_speed_fraction: float):
    """(T0 in s, per UAV a list of 3 control-point arrays): the layered start.

    ``speed_fraction`` (still air) or ``wind_speed_fraction`` (wind) of the slowest v_max
    is the speed T0 assumes along the longest bent path. A time on target's fixed T
    overrides T0.
    """
    p0, d, right = _frames(problem)
    bends = layered_bends(problem)
    wind = problem.wind_mps
    still = is_still(wind)
    v = min(u.vehicle.v_max_mps for u in problem.uavs) * (speed_fraction if still else wind_speed_fraction)
    fine = np.linspace(0.0, 1.0, LENGTH_SAMPLES)
    lengths = np.sum(np.linalg.norm(np.diff(_bent_paths(p0, d, right, bends, fine), axis=1), axis=2), axis=1)
    if still:
        times = lengths / v
    else:
        lines = d / np.maximum(np.linalg.norm(d, axis=1), 1e-9)[:, None]
        times = np.array([length / float(ground_speed_along(line, v, wind)) for length, line in zip(lengths, lines)])
    T0 = start_T(problem, max(float(np.max(times)), 1.0))
    tau = bernstein.lgl_nodes(problem.nodes)
    paths = _bent_paths(p0, d, right, bends, tau)
    out = []
    for k, u in enumerate(problem.uavs):
        path = push_outside(paths[k], problem.no_fly_zones, right[k])
        out.append(fit_free_points(u.start, u.goal, u.degree, T0, tau, path, wind_mps=wind))
    return T0, out
