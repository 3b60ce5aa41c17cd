r"""The no-fly-zone rows of the NLP and their exact Jacobian.

One row per UAV i, zone z and separation node q (tau of ``CooperativeNlp.sep_tau``),
ordered (uav, zone, node), ``>= 0`` when satisfied, on one of three branches:

* horizontal: :math:`g = (|p_{xy} - c|^2 - r^2) / r^2`, smooth, the only branch of a
  whole column;
* above: :math:`g = (z - z_{max}) / r`; below: :math:`g = (z_{min} - z) / r`.

A finite zone asks "outside horizontally OR above OR below", a disjunction no smooth row
states. Each row's branch is fixed when the NLP first evaluates a point (the stage's
start, or after a grid refinement the previous iterate): the branch with the largest
scaled slack there. Within one NLP the rows are then smooth and their union is a
sufficient condition; a plan that leaves the zone another way later is re-branched when
the grids are refined, and the certificate (:mod:`bcbs_ros.core.zones`) judges the plan
whatever the branches were. Rows at tau = 0 and 1 are constants (the boundary states,
which :class:`bcbs_ros.core.problem.Problem` checks are outside every zone).

With :math:`p = B_{fixed}(F_0 + T F_1) + B_{free} X` at node q, :math:`T = T_{ref} x_0`
and :math:`X = L\,x_{cols}`: :math:`\partial g/\partial x_0 = T_{ref}\, w \cdot B_{fixed}F_1`
and :math:`\partial g/\partial x_{cols(a)} = L\, w_a B_{free}[q]`, where
:math:`w = \partial g / \partial p` is :math:`(2\Delta_x, 2\Delta_y, 0)/r^2`,
:math:`(0, 0, 1/r)` or :math:`(0, 0, -1/r)`.
"""
from __future__ import annotations

import numpy as np

HORIZONTAL, ABOVE, BELOW = 0, 1, 2


class ZoneRows:
    """Rows of ``zones`` for N UAVs on the separation grid ``tau``.

    Parameters
    ----------
    zones : tuple of NoFlyZone.
    n_uavs : N.
    tau : ndarray (ks,), the separation nodes.
    """

    def __init__(self, zones, n_uavs: int, tau):
        self.zones = tuple(zones)
        self.Z = len(self.zones)
        self.N = int(n_uavs)
        tau = np.asarray(tau, dtype=float)
        self.ks = tau.size
        self.n_rows = self.N * self.Z * self.ks
        if self.Z:
            self.center = np.array([z.center_m for z in self.zones])  # (Z, 2)
            self.radius = np.array([z.radius_m for z in self.zones])  # (Z,)
            self.z_min = np.array([z.z_min_m for z in self.zones])
            self.z_max = np.array([z.z_max_m for z in self.zones])
        ends = (tau == 0.0) | (tau == 1.0)
        self.constant_rows = np.broadcast_to(ends, (self.N, self.Z, self.ks)).reshape(-1).copy()
        self.branch = None  # (N, Z, ks) of HORIZONTAL / ABOVE / BELOW, set at the first point

    def _candidates(self, p0: np.ndarray) -> np.ndarray:
        """Every branch's value, (3, N, Z, ks); -inf where a bound is open. p0: (ks, N, 3), m."""
        pos = p0.transpose(1, 0, 2)[:, None, :, :]  # (N, 1, ks, 3)
        r = self.radius[None, :, None]
        d = pos[..., :2] - self.center[None, :, None, :]
        horizontal = (np.einsum("nzqa,nzqa->nzq", d, d) - r**2) / r**2
        above = (pos[..., 2] - self.z_max[None, :, None]) / r  # -inf for an open top
        below = (self.z_min[None, :, None] - pos[..., 2]) / r
        return np.stack((horizontal, above, below))

    def values(self, p0: np.ndarray) -> np.ndarray:
        """Rows at positions p0 (ks, N, 3), m; shape (N * Z * ks,). The first call fixes
        the branches."""
        if not self.n_rows:
            return np.zeros(0)
        cand = self._candidates(p0)
        if self.branch is None:
            self.branch = np.argmax(cand, axis=0)
        return np.take_along_axis(cand, self.branch[None], axis=0)[0].reshape(-1)

    def jacobian(self, nlp, index: np.ndarray, p0: np.ndarray, out: np.ndarray) -> None:
        """Write d rows[index] / dx into ``out`` (len(index), n_vars), zeroed by the caller.

        nlp : the CooperativeNlp (:meth:`CooperativeNlp.position_rows_jacobian` maps the
        position gradient to the variables); p0 : (ks, N, 3) positions at x, m.
        """
        i, z, q = np.unravel_index(index, (self.N, self.Z, self.ks))
        b = self.branch[i, z, q]
        r = self.radius[z]
        w = np.zeros((index.size, 3))
        h = b == HORIZONTAL
        w[h, :2] = 2.0 * (p0[q[h], i[h], :2] - self.center[z[h]]) / r[h, None] ** 2
        w[b == ABOVE, 2] = 1.0 / r[b == ABOVE]
        w[b == BELOW, 2] = -1.0 / r[b == BELOW]
        nlp.position_rows_jacobian(i, q, w, out)
