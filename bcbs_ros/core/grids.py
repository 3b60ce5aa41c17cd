r"""tau grids of the NLP beyond the node grids: separation rows packed where two UAVs pass close.

The separation rows sit on a uniform grid of ``separation_nodes`` points in tau. Two UAVs
that cross at relative speed v pass their closest point between two of them, and the
distance there dips below its value at the nodes by about
:math:`c h^2 / (16 d_{min})`, with :math:`c = (d^2)''` in tau units and h the grid
spacing. The refinement loop finds such dips after a
solve; packing rows around the start curves' closest approaches finds them before it.
"""
from __future__ import annotations

import math

import numpy as np

from . import bernstein


def closest_approach_tau(control_points, separation_m: float, *, grid_spacing: float, band: float = 2.0,
                         half_width: float = 0.03, spacing: float = 5e-4, dip_tol_m: float = 0.01,
                         samples: int = 2001) -> np.ndarray:
    """tau packed around every sharp local minimum of a pair's distance below ``band * E_d``.

    A minimum counts when the dip between two grid points ``grid_spacing`` apart that
    straddle it, :math:`c h^2 / (16 d_{min})` (c the second difference of the squared
    distance on the samples), exceeds ``dip_tol_m``: a crossing, not two UAVs flying side
    by side (whose distance hardly changes, so packing would put rows all along their
    flight). Around each, rows ``spacing`` apart within ``half_width``, on the
    multiples of ``spacing`` (windows that overlap give each point once). That keeps the
    dip below a centimetre without a refinement round as long as the optimum crosses
    near the start's crossing.

    Parameters
    ----------
    control_points : sequence of ndarray (n_k+1, 3), m, one per UAV.
    separation_m : E_d, m.
    grid_spacing : tau spacing of the separation grid the packed rows add to (-).

    Returns
    -------
    ndarray (k,), sorted distinct tau in [0, 1] (empty when no pair crosses that close).
    """
    tau = np.linspace(0.0, 1.0, samples)
    dt = tau[1] - tau[0]
    pos = [bernstein.evaluate(P, tau) for P in control_points]
    limit = (band * separation_m) ** 2
    ticks = set()
    for i in range(len(pos)):
        for j in range(i + 1, len(pos)):
            d = pos[i] - pos[j]
            d2 = np.einsum("ka,ka->k", d, d)
            inner = d2[1:-1]
            minima = np.flatnonzero((inner < d2[:-2]) & (inner <= d2[2:]) & (inner < limit)) + 1
            for q in minima:
                curvature = (d2[q - 1] - 2.0 * d2[q] + d2[q + 1]) / dt**2
                dip = curvature * grid_spacing**2 / (16.0 * max(math.sqrt(d2[q]), 1e-9))
                if dip <= dip_tol_m:
                    continue
                lo = max(0, math.ceil((tau[q] - half_width) / spacing))
                hi = min(round(1.0 / spacing), math.floor((tau[q] + half_width) / spacing))
                ticks.update(range(lo, hi + 1))
    return np.array(sorted(ticks), dtype=float) * spacing


def merge_tau(a, b, *, tol: float = 1e-9) -> np.ndarray:
    """Sorted union of two tau grids, points of ``b`` within ``tol`` of one of ``a``
    dropped (a packed point that repeats a uniform one up to round-off is no new row)."""
    a = np.unique(np.asarray(a, dtype=float))
    b = np.unique(np.asarray(b, dtype=float))
    if not b.size:
        return a
    pos = np.clip(np.searchsorted(a, b), 1, a.size - 1)
    near = np.minimum(np.abs(b - a[pos - 1]), np.abs(b - a[pos])) <= tol
    return np.union1d(a, b[~near])
