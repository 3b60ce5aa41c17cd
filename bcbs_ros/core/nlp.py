r"""The BCBS nonlinear program (paper Eq. (20)): variables, rows and their exact Jacobian.

Variables ``x`` (scaled): ``x[0] = T / T_ref`` and, per UAV ``i`` and axis ``a``, the free
control points ``P_2 .. P_{n_a-2}`` of that axis divided by ``L_REF_M``. The four fixed
control points per axis follow from the boundary states and T (Eq. (16)).

Rows, each ``>= 0`` when satisfied (see :func:`bcbs_ros.core.dynamics.path_rows` for
their scaling):

* path rows: 11 per UAV per path node (speed, acceleration, flight-path angle, angle of
  attack, roll, thrust limits), ordered (uav, node, row);
* separation rows: ``(|p_i - p_j|^2 - E_d^2) / E_d^2`` per pair per separation node,
  ordered (pair, node);
* no-fly-zone rows (:mod:`bcbs_ros.core.zone_rows`): per UAV, zone and separation node,
  ordered (uav, zone, node).

With ``p^{(r)}(\tau) = B^{(r)}_{fixed} F(T) + B^{(r)}_{free} X`` (``F`` affine in T),
``\dot p = p'/T`` and ``\ddot p = p''/T^2``, the chain rule gives

.. math::

    \frac{\partial g}{\partial X} = \frac{\partial g}{\partial \dot p}\frac{B'_{free}}{T}
        + \frac{\partial g}{\partial \ddot p}\frac{B''_{free}}{T^2},\qquad
    \frac{\partial \dot p}{\partial T} = \frac{B'_{fixed}F_1 - \dot p}{T},\qquad
    \frac{\partial \ddot p}{\partial T} = \frac{B''_{fixed}F_1}{T^2} - \frac{2\ddot p}{T}.

Jacobians are assembled only for the rows a caller selects (the solver's working set).

Wind: the path rows take the air-relative velocity ``u - w`` (``problem.wind``); for a
constant w its derivatives are those of u, so the Jacobian and Hessian are unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import bernstein
from .boundary import fixed_points_affine
from .committed import CommittedRows, committed_jacobian
from .dynamics import FIRST_AERO_ROW, N_ROWS, VehicleArrays, path_rows, path_rows_hessian
from .pairs import all_pairs, pair_differences
from .problem import Problem
from .zone_rows import ZoneRows

#: Length scale of the free control points in x, m. Mission geometry is kilometres.
L_REF_M = 1000.0


@dataclass(frozen=True)
class _Curve:
    uav: int
    axis: int
    degree: int
    cols: np.ndarray  # variable indices of the free control points, (n-3,)
    F0: np.ndarray  # fixed control points P0, P1, P_{n-1}, P_n at T = 0, (4,)
    F1: np.ndarray  # their slope in T, (4,)

    @property
    def fixed_index(self) -> list:
        """Indices of P0, P1, P_{n-1}, P_n (``F0``, ``F1``) among the curve's n+1 points."""
        return [0, 1, self.degree - 1, self.degree]


def _split(Bm: np.ndarray, n: int):
    fixed = Bm[:, [0, 1, n - 1, n]]
    free = Bm[:, 2 : n - 1]
    return fixed, free


class CooperativeNlp:
    """Rows and Jacobians of the cooperative minimum-time NLP on given tau grids.

    Parameters
    ----------
    problem : the problem.
    path_tau : ndarray (k,), tau of the path rows (LGL nodes plus refinement points).
    sep_tau : ndarray (ks,), tau of the separation rows.
    T_ref : s, scale of T (x[0] = T / T_ref).
    """

    def __init__(self, problem: Problem, path_tau, sep_tau, T_ref: float):
        """Lay out the variables and build every constant block (basis matrices per degree,
        fixed-point contributions, row ranges). One function, a kernel: the blocks are built
        together from the same running column and row counters."""
        self.problem = problem
        self.N = len(problem.uavs)
        self.T_ref = float(T_ref)
        self.path_tau = np.asarray(path_tau, dtype=float)
        self.sep_tau = np.asarray(sep_tau, dtype=float)
        self.k = self.path_tau.size
        self.ks = self.sep_tau.size
        self.E2 = problem.separation_m**2
        self.wind = problem.wind
        curves = []
        col = 1
        for i, uav in enumerate(problem.uavs):
            F0, F1 = fixed_points_affine(uav.start, uav.goal, uav.degree, wind_mps=problem.wind_mps)
            for a in range(3):
                n = uav.degree[a]
                cols = np.arange(col, col + n - 3)
                col += n - 3
                curves.append(_Curve(i, a, n, cols, F0[:, a].copy(), F1[:, a].copy()))
        self.curves = tuple(curves)
        self.n_vars = col
        self.degrees = sorted({c.degree for c in curves})
        # Basis matrices per degree on both grids, split into fixed and free columns.
        self._path_B = {}
        self._sep_B = {}
        # The unrefined grids (LGL path nodes, uniform separation nodes) take the cached
        # basis matrices: built once per (degree, nodes) for every solve of a session.
        lgl = self.k >= 2 and np.array_equal(self.path_tau, bernstein.lgl_nodes(self.k))
        uniform = self.ks >= 2 and np.array_equal(self.sep_tau, np.linspace(0.0, 1.0, self.ks))
        for n in self.degrees:
            if lgl:
                Bp = bernstein.lgl_basis_matrices(n, self.k)
                B1, B2 = Bp.B1, Bp.B2
            else:
                B1 = bernstein.basis_derivative(n, self.path_tau, 1)
                B2 = bernstein.basis_derivative(n, self.path_tau, 2)
            B0s = bernstein.uniform_basis_matrices(n, self.ks).B0 if uniform else bernstein.basis(n, self.sep_tau)
            self._path_B[n] = (_split(B1, n), _split(B2, n))
            self._sep_B[n] = _split(B0s, n)
        # Constant parts per curve: d = B'_fixed F, e = B''_fixed F, c = B_fixed F (at sep nodes).
        N, k, ks = self.N, self.k, self.ks
        self.d0 = np.zeros((k, N, 3))
        self.d1 = np.zeros((k, N, 3))
        self.e0 = np.zeros((k, N, 3))
        self.e1 = np.zeros((k, N, 3))
        self.c0 = np.zeros((ks, N, 3))
        self.c1 = np.zeros((ks, N, 3))
        for c in curves:
            (B1f, _), (B2f, _) = self._path_B[c.degree]
            B0f, _ = self._sep_B[c.degree]
            self.d0[:, c.uav, c.axis] = B1f @ c.F0
            self.d1[:, c.uav, c.axis] = B1f @ c.F1
            self.e0[:, c.uav, c.axis] = B2f @ c.F0
            self.e1[:, c.uav, c.axis] = B2f @ c.F1
            self.c0[:, c.uav, c.axis] = B0f @ c.F0
            self.c1[:, c.uav, c.axis] = B0f @ c.F1
        # Curves grouped by degree for one matrix product per group.
        self._groups = []
        for n in self.degrees:
            members = [c for c in curves if c.degree == n]
            if n == 3:
                continue
            cols = np.stack([c.cols for c in members], axis=1)  # (n-3, m)
            uavs, axes = np.array([c.uav for c in members]), np.array([c.axis for c in members])
            whole = bool(np.array_equal(3 * uavs + axes, np.arange(3 * self.N)))  # every curve, in order
            self._groups.append((n, uavs, axes, cols, whole))
        # With one degree n > 3 for every axis of every UAV, UAV i's columns are
        # uav_cols[i] = (x-free, y-free, z-free), and the Jacobian is one scatter.
        self.uniform_degree = self.degrees[0] if len(self.degrees) == 1 and self.degrees[0] > 3 else None
        if self.uniform_degree is not None:
            self.uav_cols = np.stack([np.concatenate([c.cols for c in curves[3 * i : 3 * i + 3]])
                                      for i in range(N)])
            # Columns are numbered UAV by UAV, axis by axis: each UAV's are one range.
            assert all(np.array_equal(cols, np.arange(cols[0], cols[0] + cols.size)) for cols in self.uav_cols)
        self.va = VehicleArrays.stack([u.vehicle for u in problem.uavs], [k] * N)
        self.pairs = all_pairs(N)
        self.n_path_rows = N * k * N_ROWS
        self.n_sep_rows = len(self.pairs) * ks
        # Rows against other UAVs' plans in force (a named replan), after the pairs' rows;
        # then the no-fly-zone rows.
        self.committed = CommittedRows(problem.committed, self.sep_tau, problem.separation_m) \
            if problem.committed else None
        self.n_obs_rows = 0 if self.committed is None else N * self.committed.K * ks
        self.zone_rows = ZoneRows(problem.no_fly_zones, N, self.sep_tau)
        self.n_zone_rows = self.zone_rows.n_rows
        self.n_rows = self.n_path_rows + self.n_sep_rows + self.n_obs_rows + self.n_zone_rows
        # Speed and flight-path-angle rows at tau = 0 and 1 are fixed by the boundary
        # states (Problem validates them); as constants they only make the margin
        # infeasible for a start or goal on a limit, so the solver leaves them out.
        constant = np.zeros((N, k, N_ROWS), dtype=bool)
        ends = np.flatnonzero((self.path_tau == 0.0) | (self.path_tau == 1.0))
        for r in (0, 1, 3, 4):
            constant[:, ends, r] = True
        self.constant_rows = np.concatenate((constant.reshape(-1), np.zeros(self.n_sep_rows + self.n_obs_rows, dtype=bool),
                                             self.zone_rows.constant_rows))
        self._cache_x = None

    # ------------------------------------------------------------------ variables
    def pack(self, T: float, control_points) -> np.ndarray:
        """Scaled variables from T (s) and per-UAV control points (each (n_a+1, 3) per axis
        degree: a list of 3 arrays, or one (n+1, 3) array when the axes share a degree)."""
        x = np.zeros(self.n_vars)
        x[0] = T / self.T_ref
        for c in self.curves:
            P = control_points[c.uav]
            col = P[c.axis] if isinstance(P, (list, tuple)) else P[:, c.axis]
            x[c.cols] = np.asarray(col)[2 : c.degree - 1] / L_REF_M
        return x

    def T_of(self, x) -> float:
        return float(x[0]) * self.T_ref

    def axis_control_points(self, x):
        """Per UAV a list of 3 arrays (n_a+1,) of control points, m."""
        T = self.T_of(x)
        out = [[None] * 3 for _ in range(self.N)]
        for c in self.curves:
            fixed = c.F0 + T * c.F1
            out[c.uav][c.axis] = np.concatenate((fixed[:2], x[c.cols] * L_REF_M, fixed[2:]))
        return out

    def control_points(self, x):
        """Per UAV one ndarray (n+1, 3), axes elevated to the UAV's highest degree, m."""
        result = []
        for axes in self.axis_control_points(x):
            n = max(len(a) for a in axes) - 1
            result.append(np.stack([bernstein.elevate(a, n)[:, 0] for a in axes], axis=1))
        return result

    # ------------------------------------------------------------------ evaluation
    def _evaluate(self, x):
        """Curves at x on both grids (cached for the last x): positions, velocities,
        accelerations and the separation rows. Path rows come from :meth:`_path`."""
        key = np.ascontiguousarray(x, dtype=float).tobytes()  # cheaper than array_equal; hit: the same bits
        if key == self._cache_x:
            return
        T = self.T_of(x)
        p1 = self.d0 + T * self.d1
        p2 = self.e0 + T * self.e1
        p0 = self.c0 + T * self.c1
        for n, uavs, axes, cols, whole in self._groups:
            X = x[cols] * L_REF_M  # (n-3, m)
            (_, B1x), (_, B2x) = self._path_B[n]
            _, B0x = self._sep_B[n]
            for p, B in ((p1, B1x), (p2, B2x), (p0, B0x)):
                if whole:  # the (k, 3N) view of p: added in place, no fancy-index scatter
                    p.reshape(p.shape[0], -1)[...] += B @ X
                else:
                    p[:, uavs, axes] += B @ X
        u = p1 / T
        w = p2 / T**2
        delta, d2 = pair_differences(p0, self.pairs)  # (ks, P, 3), (P, ks)
        sep = (d2 - self.E2) / self.E2  # (P, ks)
        # uf, the rows' velocity, is air-relative; u stays ground (its T-derivative).
        self._cache = dict(T=T, u=u, w=w, uf=(u - self.wind).transpose(1, 0, 2).reshape(-1, 3),
                           wf=w.transpose(1, 0, 2).reshape(-1, 3), delta=delta, sep=sep,
                           p0=p0, zone=self.zone_rows.values(p0))
        if self.committed is not None:
            self._cache["obs"], self._cache["obs_gp"], self._cache["obs_gT"] = self.committed.evaluate(T, p0)
        self._cache_x = key
        self._path_cache = {}

    def _path(self, x, selection: "Selection"):
        """(G, Gu, Gw) at the selection's distinct nodes only: the working set is a few
        percent of all rows, so the expensive inversion runs where SLSQP looks."""
        self._evaluate(x)
        key = id(selection)
        hit = self._path_cache.get(key)
        if hit is None:
            c = self._cache
            idx = selection.node_flat
            va = selection.vehicle_arrays(self)
            aero = selection.node_aero
            if idx.size == self.N * self.k and aero.all():
                hit = self._all_path_rows(x)  # node_flat is sorted: every node, in order
            elif aero.all():
                hit = path_rows(c["uf"][idx], c["wf"][idx], va)
            else:
                # Most working-set rows are speed rows along the cruise; the Newton solve
                # for alpha runs only at the nodes whose aerodynamic rows are selected.
                G, Gu, Gw = path_rows(c["uf"][idx], c["wf"][idx], va, aero=False)
                a, idx_a, va_a = selection.aero_nodes(self)
                if a.size:
                    Ga, Gua, Gwa = path_rows(c["uf"][idx_a], c["wf"][idx_a], va_a)
                    G[a], Gu[a], Gw[a] = Ga, Gua, Gwa
                hit = (G, Gu, Gw)
            self._path_cache[key] = hit
        return hit

    def _all_path_rows(self, x):
        """(G, Gu, Gw) at every node, cached for the last x (shared by the Jacobian of a
        selection of every node and the Lagrangian Hessian)."""
        self._evaluate(x)
        hit = self._path_cache.get("all")
        if hit is None:
            hit = path_rows(self._cache["uf"], self._cache["wf"], self.va)
            self._path_cache["all"] = hit
        return hit

    def all_rows(self, x) -> np.ndarray:
        """Every row at x, shape (n_rows,): path rows (uav, node, row), separation, zones."""
        G = self.path_rows_at(x)
        obs = self._cache["obs"].reshape(-1) if self.committed is not None else np.empty(0)
        return np.concatenate((G.reshape(-1), self._cache["sep"].reshape(-1), obs, self._cache["zone"]))

    def path_rows_at(self, x) -> np.ndarray:
        """Path rows at x, shape (N, k, 11)."""
        self._evaluate(x)
        c = self._cache
        G = path_rows(c["uf"], c["wf"], self.va, with_gradient=False)
        return G.reshape(self.N, self.k, N_ROWS)

    def rows(self, x, selection: "Selection") -> np.ndarray:
        """Selected rows at x, shape (s,)."""
        out = np.empty(selection.size)
        if selection.n_path:
            G, _, _ = self._path(x, selection)
            out[: selection.n_path] = G[selection.node_pos, selection.path_row]
        else:
            self._evaluate(x)
        n_pairs = selection.n_path + selection.n_sep
        out[selection.n_path : n_pairs] = self._cache["sep"][selection.pair, selection.sep_node]
        if selection.n_obs:
            out[n_pairs : n_pairs + selection.n_obs] = self._cache["obs"].reshape(-1)[selection.obs_index]
        out[n_pairs + selection.n_obs :] = self._cache["zone"][selection.zone_index]
        return out

    def jacobian(self, x, selection: "Selection") -> np.ndarray:
        """d rows / dx for the selected rows, shape (s, n_vars)."""
        self._evaluate(x)
        c = self._cache
        T = c["T"]
        s = selection
        J = np.zeros((s.size, self.n_vars))
        # Path rows.
        if s.n_path:
            J[: s.n_path, 0], gu, gw = self.path_row_gradients(x, s)
            q = s.path_node
            if self.uniform_degree is not None:
                block = self.path_block(gu, gw, q, T)
                # Rows come sorted by UAV and each UAV's columns are one range, so the
                # scatter is one slice per UAV, far cheaper than a fancy-index scatter
                # of every row.
                for k, (r0, r1) in enumerate(s.path_uav_ranges):
                    if r1 > r0:
                        c0 = self.uav_cols[k][0]
                        J[r0:r1, c0 : c0 + block.shape[1]] = block[r0:r1]
            else:
                for rows, cols, n, a in s.path_blocks:
                    (_, B1x), (_, B2x) = self._path_B[n]
                    qn = q[rows]
                    J[rows[:, None], cols] = L_REF_M * (gu[rows, a, None] * B1x[qn] / T
                                                        + gw[rows, a, None] * B2x[qn] / T**2)
        # Separation rows.
        if s.n_sep:
            off = s.n_path
            p, q = s.pair, s.sep_node
            i, j = self.pairs[p, 0], self.pairs[p, 1]
            delta = c["delta"][q, p]  # (ss, 3)
            scale = 2.0 / self.E2
            J[off : off + s.n_sep, 0] = self.sep_T_column(x, s)
            if self.uniform_degree is not None:
                block = self.sep_block(x, s)
                rix = off + s.sep_rows_ix
                J[rix, self.uav_cols[i]] = block
                J[rix, self.uav_cols[j]] = -block
            else:
                for rows, cols, n, a, sign in s.sep_blocks:
                    _, B0x = self._sep_B[n]
                    J[off + rows[:, None], cols] += sign * L_REF_M * scale * delta[rows, a, None] * B0x[q[rows]]
        if s.n_obs:
            J[s.n_path + s.n_sep : s.n_path + s.n_sep + s.n_obs] = committed_jacobian(self, s.obs_index, c)
        if s.n_zone:
            self.zone_rows.jacobian(self, s.zone_index, c["p0"], J[s.n_path + s.n_sep + s.n_obs :])
        return J

    def path_row_gradients(self, x, s: "Selection"):
        """(d rows / dx[0] (sp,), gu (sp, 3), gw (sp, 3)) of the selection's path rows:
        their T column and their gradients in the velocity u and acceleration w."""
        _, Gu, Gw = self._path(x, s)
        c = self._cache
        T = c["T"]
        gu = Gu[s.node_pos, s.path_row]
        gw = Gw[s.node_pos, s.path_row]
        i, q = s.path_uav, s.path_node
        du_dT = (self.d1[q, i] - c["u"][q, i]) / T
        dw_dT = self.e1[q, i] / T**2 - 2.0 * c["w"][q, i] / T
        return self.T_ref * (np.einsum("sa,sa->s", gu, du_dT) + np.einsum("sa,sa->s", gw, dw_dT)), gu, gw

    def sep_T_column(self, x, s: "Selection") -> np.ndarray:
        """d rows / dx[0] of the selection's separation rows at x, (ss,)."""
        self._evaluate(x)
        p, q = s.pair, s.sep_node
        i, j = self.pairs[p, 0], self.pairs[p, 1]
        delta = self._cache["delta"][q, p]
        return self.T_ref * (2.0 / self.E2) * np.einsum("sa,sa->s", delta, self.c1[q, i] - self.c1[q, j])

    def path_block(self, gu, gw, q, T) -> np.ndarray:
        """With one degree n everywhere: the path rows' derivatives in their UAV's free
        columns (``uav_cols``), (s, 3 (n-3)), from the row gradients ``gu``, ``gw`` (s, 3) in
        (u, w) at path nodes ``q`` (s,): every row's block in one product."""
        (_, B1x), (_, B2x) = self._path_B[self.uniform_degree]
        block = L_REF_M * (gu[:, :, None] * (B1x[q] / T)[:, None, :]
                           + gw[:, :, None] * (B2x[q] / T**2)[:, None, :])
        return block.reshape(q.size, -1)

    def sep_block(self, x, s: "Selection") -> np.ndarray:
        """With one degree n everywhere: the selection's separation rows' derivatives at x
        in the first UAV's free columns, (ss, 3 (n-3)); the second UAV's are their negative."""
        self._evaluate(x)
        q = s.sep_node
        delta = self._cache["delta"][q, s.pair]  # p_i - p_j, (ss, 3), m
        _, B0x = self._sep_B[self.uniform_degree]
        return (L_REF_M * (2.0 / self.E2) * delta[:, :, None] * B0x[q][:, None, :]).reshape(q.size, -1)

    def position_rows_jacobian(self, uav, node, grad_p, out) -> np.ndarray:
        r"""Write into ``out`` (s, n_vars), zeroed by the caller, the Jacobian of s rows in
        the scaled variables, row r a function of UAV ``uav[r]``'s position at separation
        node ``node[r]`` with gradient ``grad_p[r]`` (s, 3; per m). With
        :math:`p_i(\tau_q) = B_{fixed}F(T) + B_{free}X`, column 0 gets
        :math:`T_{ref}\, g_p \cdot c_1` (a row's own T-dependence is the caller's to add)
        and the free points of axis a :math:`L\, g_{p,a} B_{free}`. Shared by the rows
        against committed flights and the no-fly-zone rows."""
        out[:, 0] = self.T_ref * np.einsum("sa,sa->s", grad_p, self.c1[node, uav])
        rows_of = {}  # the rows of one UAV serve its three axes' curves
        for cv in self.curves:
            if cv.degree <= 3:
                continue
            if cv.uav not in rows_of:
                rows_of[cv.uav] = np.flatnonzero(uav == cv.uav)
            rows = rows_of[cv.uav]
            if rows.size:
                _, B0x = self._sep_B[cv.degree]
                out[rows[:, None], cv.cols[None, :]] = L_REF_M * grad_p[rows, cv.axis, None] * B0x[node[rows]]
        return out

    def lagrangian_hessian(self, x, multipliers) -> np.ndarray:
        r"""Hessian of :math:`-\sum_i z_i g_i(x)` (the Lagrangian of ``min x[0]``), (n_vars, n_vars).

        One function, a kernel: the path and separation blocks accumulate into one matrix
        from the same per-UAV products (see the formula below).

        ``multipliers`` has one entry per row of :meth:`all_rows` (zero for rows left out).
        A path row at node q of UAV i depends on x through
        :math:`u = p'/T` and :math:`w = p''/T^2` only, each affine in the free control
        points X and in T through :math:`p' = B'_{fixed}(F_0 + T F_1) + B'_{free} X`, so

        .. math::

            \nabla^2 g = A^T (\nabla^2_{uw} g) A + \sum_a \Big(\frac{\partial g}{\partial u_a}
                \nabla^2 u_a + \frac{\partial g}{\partial w_a}\nabla^2 w_a\Big),

        A = d(u, w)/d(T, X) (6 x (1 + free points)); the only second derivatives of u and w
        are in T: :math:`\partial^2 u/\partial T\partial X = -B'_{free}/T^2`,
        :math:`\partial^2 u/\partial T^2 = -2 (B'_{fixed}F_1 - u)/T^2`,
        :math:`\partial^2 w/\partial T\partial X = -2 B''_{free}/T^3`,
        :math:`\partial^2 w/\partial T^2 = -4 B''_{fixed}F_1/T^3 + 6 w/T^2`. The node Hessians
        in (u, w) come from :func:`bcbs_ros.core.dynamics.path_rows_hessian`: analytic for the
        kinematic rows, a forward difference of the analytic gradient for the aerodynamic
        rows, taken at the nodes whose aerodynamic multipliers reach ``HESSIAN_AERO_FLOOR``
        (1e-3) of the largest multiplier and left out elsewhere. A separation row
        :math:`(|\Delta|^2 - E_d^2)/E_d^2` has :math:`\Delta` affine in x, so its Hessian is
        :math:`2 D^T D / E_d^2`, D = d Delta / dx. Variables are the scaled ones of
        :meth:`pack` (T / T_ref, X / L_REF_M).
        """
        z = np.asarray(multipliers, dtype=float)
        self._evaluate(x)
        c = self._cache
        T, Tr, L = c["T"], self.T_ref, L_REF_M
        N, k = self.N, self.k
        zp = z[: self.n_path_rows].reshape(N * k, N_ROWS)
        H, gu, gw = path_rows_hessian(c["uf"], c["wf"], self.va, zp, rows=self._all_path_rows(x))
        H = H.reshape(N, k, 6, 6)
        gu = gu.reshape(N, k, 3)
        gw = gw.reshape(N, k, 3)
        W = np.zeros((self.n_vars, self.n_vars))
        for i in range(N):
            curves = [cv for cv in self.curves if cv.uav == i and cv.degree > 3]
            cols = np.concatenate([[0]] + [cv.cols for cv in curves]).astype(int)
            u, w = c["u"][:, i], c["w"][:, i]
            A = np.zeros((k, 6, cols.size))
            A[:, 0:3, 0] = Tr * (self.d1[:, i] - u) / T
            A[:, 3:6, 0] = Tr * (self.e1[:, i] / T**2 - 2.0 * w / T)
            Wl = np.zeros((cols.size, cols.size))
            start = 1
            for cv in curves:
                (_, B1x), (_, B2x) = self._path_B[cv.degree]
                a, sl = cv.axis, slice(start, start + cv.cols.size)
                start += cv.cols.size
                A[:, a, sl] = L * B1x / T
                A[:, 3 + a, sl] = L * B2x / T**2
                cross = Tr * L * (gu[i, :, a] @ (-B1x / T**2) + gw[i, :, a] @ (-2.0 * B2x / T**3))
                Wl[0, sl] += cross
                Wl[sl, 0] += cross
            for a in range(3):
                Wl[0, 0] += Tr**2 * np.sum(gu[i, :, a] * (-2.0 * (self.d1[:, i, a] - u[:, a]) / T**2)
                                           + gw[i, :, a] * (-4.0 * self.e1[:, i, a] / T**3 + 6.0 * w[:, a] / T**2))
            Wl += A.reshape(-1, cols.size).T @ np.matmul(H[i], A).reshape(-1, cols.size)
            W[np.ix_(cols, cols)] -= Wl
        if self.n_sep_rows:
            # D = d Delta / dx has, per node q and axis a, T_ref (c1_i - c1_j)[q, a] in the
            # T column and +-L B0_free[q] in the columns of curve (i, a) / (j, a), so
            # D^T diag(z) D is built from t = T_ref (c1_i - c1_j) and
            # G_n = B0_free^T diag(z) B0_free per degree, without the (ks, 3, cols) product.
            zs = z[self.n_path_rows : self.n_path_rows + self.n_sep_rows].reshape(len(self.pairs), self.ks)
            scale = 2.0 / self.E2
            for p, (i, j) in enumerate(self.pairs):
                zq = zs[p]
                if not np.any(zq):
                    continue
                t = Tr * (self.c1[:, i] - self.c1[:, j])  # (ks, 3)
                W[0, 0] -= scale * float(np.sum(zq[:, None] * t * t))
                by_axis = {}
                for cv in self.curves:
                    if cv.uav in (i, j) and cv.degree > 3:
                        by_axis.setdefault(cv.axis, []).append(cv)
                gram = {}
                for a, members in by_axis.items():
                    for cv in members:
                        _, B0x = self._sep_B[cv.degree]
                        sign = 1.0 if cv.uav == i else -1.0
                        cross = scale * sign * L * ((zq * t[:, a]) @ B0x)
                        W[0, cv.cols] -= cross
                        W[cv.cols, 0] -= cross
                        for dv in members:
                            key = (cv.degree, dv.degree)
                            if key not in gram:
                                _, B0y = self._sep_B[dv.degree]
                                gram[key] = B0x.T @ (zq[:, None] * B0y)
                            sign2 = sign * (1.0 if dv.uav == i else -1.0)
                            W[np.ix_(cv.cols, dv.cols)] -= scale * sign2 * L * L * gram[key]
        return W


class Selection:
    """A working set of rows, with the index plans its Jacobian assembly needs.

    Parameters
    ----------
    nlp : the NLP the row indices refer to.
    path_index : ndarray of flat path-row indices (uav, node, row order).
    sep_index : ndarray of flat separation-row indices (pair, node order).
    obs_index : ndarray of flat indices of the rows against committed flights
        (:class:`bcbs_ros.core.committed.CommittedRows` order).
    zone_index : ndarray of flat no-fly-zone row indices (uav, zone, node order).
    """

    def __init__(self, nlp: CooperativeNlp, path_index, sep_index, obs_index=(), zone_index=()):
        path_index = np.unique(np.asarray(path_index, dtype=int))
        sep_index = np.unique(np.asarray(sep_index, dtype=int))
        self.path_index, self.sep_index = path_index, sep_index
        self.path_uav, self.path_node, self.path_row = np.unravel_index(path_index, (nlp.N, nlp.k, N_ROWS))
        self.path_flat = self.path_uav * nlp.k + self.path_node
        # [start, end) of each UAV's rows (path_index is sorted, so they are contiguous).
        bounds = np.searchsorted(self.path_uav, np.arange(nlp.N + 1))
        self.path_uav_ranges = tuple(zip(bounds[:-1], bounds[1:]))
        # Distinct (uav, node) pairs the path rows need, and each row's place among them.
        self.node_flat, self.node_pos = np.unique(self.path_flat, return_inverse=True)
        self.node_aero = np.zeros(self.node_flat.size, dtype=bool)
        self.node_aero[self.node_pos[self.path_row >= FIRST_AERO_ROW]] = True
        self._va = None
        self._aero = None
        self.pair, self.sep_node = np.unravel_index(sep_index, (max(len(nlp.pairs), 1), nlp.ks))
        # [start, end) of each pair's rows among the separation rows (sorted by pair).
        bounds = np.searchsorted(self.pair, np.arange(len(nlp.pairs) + 1))
        self.sep_pair_ranges = tuple(zip(bounds[:-1], bounds[1:]))
        self.obs_index = np.unique(np.asarray(obs_index, dtype=int))
        self.zone_index = np.unique(np.asarray(zone_index, dtype=int))
        self.n_path, self.n_sep = path_index.size, sep_index.size
        self.n_obs, self.n_zone = self.obs_index.size, self.zone_index.size
        self.size = self.n_path + self.n_sep + self.n_obs + self.n_zone
        self.path_rows_ix = np.arange(self.n_path)[:, None]
        self.sep_rows_ix = np.arange(self.n_sep)[:, None]
        # Column blocks grouped by (uav curve): rows of that uav, that curve's columns; only
        # mixed degrees assemble the Jacobian from them (one degree uses ``uav_cols``).
        self.path_blocks = []
        self.sep_blocks = []
        for c in nlp.curves if nlp.uniform_degree is None else ():
            if c.degree <= 3:
                continue
            rows = np.flatnonzero(self.path_uav == c.uav)
            if rows.size:
                self.path_blocks.append((rows, c.cols[None, :], c.degree, c.axis))
            if self.n_sep:
                for side, sign in ((0, 1.0), (1, -1.0)):
                    rows = np.flatnonzero(nlp.pairs[self.pair, side] == c.uav)
                    if rows.size:
                        self.sep_blocks.append((rows, c.cols[None, :], c.degree, c.axis, sign))

    def vehicle_arrays(self, nlp: CooperativeNlp):
        if self._va is None:
            self._va = nlp.va.take(self.node_flat)
        return self._va

    def aero_nodes(self, nlp: CooperativeNlp):
        """(places among node_flat, flat indices, VehicleArrays) of the aerodynamic rows' nodes."""
        if self._aero is None:
            a = np.flatnonzero(self.node_aero)
            self._aero = (a, self.node_flat[a], self.vehicle_arrays(nlp).take(a))
        return self._aero

    @classmethod
    def from_flat(cls, nlp: CooperativeNlp, flat_index) -> "Selection":
        """From indices into :meth:`CooperativeNlp.all_rows`."""
        flat_index = np.asarray(flat_index, dtype=int)
        path = flat_index[flat_index < nlp.n_path_rows]
        obs0 = nlp.n_path_rows + nlp.n_sep_rows
        zone0 = obs0 + nlp.n_obs_rows
        sep = flat_index[(flat_index >= nlp.n_path_rows) & (flat_index < obs0)] - nlp.n_path_rows
        obs = flat_index[(flat_index >= obs0) & (flat_index < zone0)] - obs0
        return cls(nlp, path, sep, obs, flat_index[flat_index >= zone0] - zone0)

    def flat(self, nlp: CooperativeNlp) -> np.ndarray:
        obs0 = nlp.n_path_rows + nlp.n_sep_rows
        return np.concatenate((self.path_index, self.sep_index + nlp.n_path_rows, self.obs_index + obs0,
                               self.zone_index + obs0 + nlp.n_obs_rows))
