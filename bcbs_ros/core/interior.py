r"""A primal-dual interior-point method for one fixed-degree BCBS NLP (``optimizer="interior"``).

Why a second optimizer. At degree 16 and above the minimum-time plan flies at v_max for
most of the flight, so hundreds of nearly dependent speed rows are active at once. An
active-set method (SLSQP) then changes its working set a few rows per iteration and T
creeps down by a tiny amount per iteration for hundreds of iterations
(``bench/quality_mode.py``). A barrier method does not choose rows: every row
enters the Newton system with the weight :math:`z_i / s_i`, and the iteration count hardly
depends on how many are active.

The problem is :math:`\min x_0` (T / T_ref) subject to :math:`g_i(x) \ge m_i` for every
row of :class:`~bcbs_ros.core.nlp.CooperativeNlp` that is not fixed by the boundary
(m_i: the row margin). With :math:`c = g - m`, slacks s > 0 and multipliers z > 0, each
iteration takes a Newton step on the perturbed KKT conditions

.. math::

    \nabla f - J^T z = 0, \qquad s_i z_i = \mu w_i, \qquad c(x) - s = 0,

which, after eliminating ds and dz, is one symmetric positive definite system in the
n_vars unknowns (Cholesky; a multiple of I is added until it factors):

.. math::

    (W + J^T \Sigma J)\,dx = -\nabla f + J^T(\mu w / s - \Sigma r),\quad
    \Sigma = \mathrm{diag}(z/s),\ r = c - s,\ ds = J dx + r,\ dz = \mu w/s - z - \Sigma\,ds,

W the Hessian of the Lagrangian (:meth:`CooperativeNlp.lagrangian_hessian`: analytic,
but for the aerodynamic rows, whose curvature is a forward difference of their analytic
gradient at the nodes where their multipliers matter). Rows the start satisfies by more
than ``slack_push`` keep :math:`s = c(x)` (r = 0, the iterate stays feasible for them);
rows it violates (new refinement points), or clears by less, get a slack with a residual
that the step drives to zero, and join the feasible rows once they come within a factor
2 of it. A step may take each slack and multiplier at most a fraction
``tau = max(0.99, 1 - mu)`` of the way to zero (it keeps ``1 - tau`` of it: fraction to
the boundary); steps are halved until the merit
:math:`x_0 - \mu\sum w_i\log s_i + \nu\|r_V\|_1` falls
(Armijo). The barrier parameter falls as :math:`\mu \leftarrow \max(\mu_{stop},
\min(0.2\mu, \mu^{1.5}))` once the barrier problem's KKT error is below 10 mu (the
monotone Fiacco-McCormick rule, which keeps the dual feasibility a predictor-corrector
step can lose).

Weights w_i. Rows packed closer than the uniform separation grid (around the closest
approaches, :func:`bcbs_ros.core.grids.closest_approach_tau`) get w_i = their spacing
over the uniform one, so that the barrier approximates an integral over tau and does not
push T up where many rows crowd (with weight 1 the rows packed near a crossing hold T
up for the first steps).

The solve stops once mu reaches ``mu_stop`` with the KKT error below 10 mu_stop: an
interior point, with room on every node row, that the dense check then judges like any
other plan.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .nlp import CooperativeNlp, Selection

#: mu falls to min(MU_FACTOR mu, mu^MU_POWER) per barrier problem (IPOPT's defaults). Below
#: mu = 0.04 the power is the smaller, so from the default mu0 = 3e-5 the factor never acts.
MU_FACTOR = 0.2
MU_POWER = 1.5
#: Armijo constant and the number of step halvings before a step is refused.
ARMIJO = 1e-4
MAX_HALVINGS = 25
#: Rows whose Newton weight z / s is below this fraction of the largest are left out of
#: the product J^T Sigma J (not of the right-hand side or the line search).
NEGLIGIBLE_WEIGHT = 1e-7
#: Largest multiple of I added to the Newton matrix before the run gives up (status 3).
MAX_REGULARISATION = 1e8
#: Slack given to a row the start violates (scaled units of the row).
VIOLATED_SLACK = 1e-6


@dataclass(frozen=True)
class InteriorResult:
    """How an interior-point run ended; the fields the solve loop reads of SciPy's results.

    Attributes
    ----------
    success : reached ``mu_stop`` with the KKT error below 10 mu_stop.
    status : 0 success, 1 iteration limit, 2 no acceptable step, 3 no positive definite
        regularisation of the Newton matrix, 4 a start that is not finite (or T <= 0).
    message : in words.
    nit : Newton steps taken.
    mu : the barrier parameter at the end.
    kkt_error : the barrier problem's KKT error at the end (dual residual, complementarity
        and the slack residual, scaled units).
    """

    success: bool
    status: int
    message: str
    nit: int
    mu: float
    kkt_error: float


def barrier_weights(nlp: CooperativeNlp, uniform_nodes: int) -> np.ndarray:
    """Barrier weight of every row of ``nlp``, shape (n_rows,): 1 for path rows; for a
    separation row, the mean of its two tau gaps times ``uniform_nodes - 1`` (one gap at
    the ends), clipped to [1e-3, 1]: a row of the uniform grid weighs 1, rows packed
    closer share one row's weight."""
    weights = np.ones(nlp.n_rows)
    t = nlp.sep_tau
    if t.size > 1:
        gap = np.diff(t)
        local = 0.5 * (np.r_[gap, gap[-1]] + np.r_[gap[0], gap])
        weights[nlp.n_path_rows :] = np.tile(np.clip(local * (uniform_nodes - 1), 1e-3, 1.0), len(nlp.pairs))
    return weights


def carry_multipliers(old: CooperativeNlp, new: CooperativeNlp, z_old: np.ndarray) -> np.ndarray:
    """Multipliers of ``old``'s rows moved to the same (UAV, tau, row) or (pair, tau) of
    ``new`` (whose grids contain the old ones); rows new to ``new`` get 0."""
    z = np.zeros(new.n_rows)
    zp = z[: new.n_path_rows].reshape(new.N, new.k, -1)
    zp[:, np.searchsorted(new.path_tau, old.path_tau), :] = z_old[: old.n_path_rows].reshape(old.N, old.k, -1)
    if old.n_sep_rows and new.n_sep_rows:
        zs = z[new.n_path_rows :].reshape(len(new.pairs), new.ks)
        zs[:, np.searchsorted(new.sep_tau, old.sep_tau)] = z_old[old.n_path_rows :].reshape(len(old.pairs), old.ks)
    return z


def interior_point(nlp: CooperativeNlp, x0, *, margins, mu0: float, mu_stop: float, max_iterations: int,
                   multipliers=None, weights=None, check=None, slack_push: float = 0.0, trace=None,
                   stall_window: int = 0, stall_time_s: float = 0.0):
    """Minimise T over ``nlp`` from ``x0`` (see the module text).

    One function, a kernel: every step shares the Newton loop's state (x, s, z, mu, the
    merit weight, the regularisation, the stall history).

    Parameters
    ----------
    nlp : the NLP; its rows fixed by the boundary (``constant_rows``) are left out.
    x0 : ndarray (n_vars,), start (scaled variables).
    margins : ndarray (n_rows,), m_i: row i is imposed as ``g_i >= m_i`` (scaled units).
    mu0, mu_stop : first and last barrier parameter (scaled units of the rows).
    max_iterations : Newton steps at most.
    multipliers : ndarray (n_rows,) or None, a start for z (e.g. of the previous grid);
        each is clipped to within a factor 100 of ``mu0 w_i / s_i``.
    weights : ndarray (n_rows,) or None (all 1), the barrier weights w_i.
    check : callable or None, called once per iteration (the solve's budget clock).
    stall_window, stall_time_s : once mu is at ``mu_stop``, stop (success) when T has
        fallen by less than ``stall_time_s`` over the last ``stall_window`` steps (0: off).
        Where the Lagrangian curves down in directions no row holds (UAVs far apart), the
        last barrier problem can creep for many steps of negligible gain.
    trace : callable or None, called after every step with a dict: ``iteration``, ``T_s``,
        ``mu``, ``kkt_error``, ``max_step`` (fraction to the boundary), ``step`` (accepted),
        ``regularisation`` (the multiple of I added), ``slack_rows``.
    slack_push : rows with ``g_i - m_i <= slack_push`` start on a slack of that size
        (at least ``VIOLATED_SLACK``) instead of at their value: the start (the lower
        degree's optimum, or the previous grid's) sits on its node rows, and a start glued
        to them lets the fraction-to-the-boundary rule take only short steps.

    Returns
    -------
    (x, z, InteriorResult): x ndarray (n_vars,), z ndarray (n_rows,) (0 on left-out rows).
    """
    keep = np.flatnonzero(~nlp.constant_rows)
    sel = Selection.from_flat(nlp, keep)
    margin = np.asarray(margins, dtype=float)[keep]
    wt = np.ones(keep.size) if weights is None else np.asarray(weights, dtype=float)[keep]
    x = np.array(x0, dtype=float)
    n = nlp.n_vars
    grad_f = np.zeros(n)
    grad_f[0] = 1.0
    eye = np.eye(n)
    c = nlp.all_rows(x)[keep] - margin
    if not (np.all(np.isfinite(x)) and x[0] > 0 and np.all(np.isfinite(c))):
        bad = int(np.flatnonzero(~np.isfinite(c))[0]) if not np.all(np.isfinite(c)) else None
        where = f"row {keep[bad]}" if bad is not None else f"T = {nlp.T_of(x)!r} s"
        return x, np.zeros(nlp.n_rows), InteriorResult(False, 4, f"start not finite or T <= 0 ({where})",
                                                       0, float(mu0), math.inf)
    mu = float(mu0)
    on_slack = c <= slack_push
    s = np.where(on_slack, max(slack_push, VIOLATED_SLACK), c)
    if multipliers is None:
        z = mu * wt / s
    else:
        z = np.clip(np.asarray(multipliers, dtype=float)[keep], mu * wt / s / 100.0, 100.0 * mu * wt / s)
    nu = 1.0
    delta_last = 0.0
    err = math.inf
    status, message = 1, f"iteration limit ({max_iterations})"
    it = 0
    final_T = []  # T after each step taken at mu = mu_stop, s
    for it in range(1, max_iterations + 2):  # the last pass only checks the last step
        if check is not None:
            check()
        J = nlp.jacobian(x, sel)
        z_rows = np.zeros(nlp.n_rows)
        z_rows[keep] = z
        W = nlp.lagrangian_hessian(x, z_rows)
        r = np.where(on_slack, c - s, 0.0)
        dual = np.abs(grad_f - J.T @ z).max()

        def kkt_error():
            return max(dual, float(np.abs(s * z - mu * wt).max()), float(np.abs(r).max()))

        err = kkt_error()
        while err < 10.0 * mu and mu > mu_stop:
            mu = max(mu_stop, min(MU_FACTOR * mu, mu**MU_POWER))
            err = kkt_error()
        if mu <= mu_stop and err < 10.0 * mu_stop:
            status, message = 0, f"barrier parameter {mu:.1e} reached, KKT error {err:.1e}"
            it -= 1  # this pass only checked
            break
        if it > max_iterations:
            it -= 1
            break
        sigma = z / s
        # Rows far from their bound weigh z / s = mu w / s^2, some 1e-9 of the active
        # ones. Leaving them out of J^T Sigma J skips most of the product (most rows are
        # far from their bound at an optimum) and changes K negligibly, each step cheaper.
        K = W + _normal_matrix(nlp, sel, J, np.where(sigma > NEGLIGIBLE_WEIGHT * sigma.max(), sigma, 0.0))
        delta = 0.0
        while True:
            try:
                factor = scipy.linalg.cho_factor(K + delta * eye, lower=True, check_finite=False)
                break
            except np.linalg.LinAlgError:
                # Indefinite (the Lagrangian of a minimum-time problem curves down): add
                # the smallest multiple of I found to work, starting near the last one.
                delta = max(1e-8, delta_last / 3.0) if delta == 0.0 else 8.0 * delta
                if delta > MAX_REGULARISATION:
                    factor = None
                    break
        if factor is None:
            status, message = 3, f"no positive definite regularisation up to {MAX_REGULARISATION:g}"
            it -= 1  # no step taken in this pass
            break
        delta_last = delta
        target = mu * wt
        dx = scipy.linalg.cho_solve(factor, -grad_f + J.T @ (target / s - sigma * r), check_finite=False)
        ds = J @ dx + r
        dz = target / s - z - sigma * ds
        tau = max(0.99, 1.0 - mu)
        step_p = _max_step(s, ds, tau)
        step_d = _max_step(z, dz, tau)
        if on_slack.any():
            nu = max(nu, 1.1 * float(np.abs(z[on_slack] + dz[on_slack]).max()))

        def merit(x_, s_, c_):
            return x_[0] - mu * float(wt @ np.log(s_)) + nu * float(np.abs(c_[on_slack] - s_[on_slack]).sum())

        phi0 = merit(x, s, c)
        slope = dx[0] - mu * float(wt @ (ds / s)) - nu * float(np.abs(r[on_slack]).sum())
        a = step_p
        for _ in range(MAX_HALVINGS):
            x_new = x + a * dx
            c_new = nlp.all_rows(x_new)[keep] - margin
            s_new = np.where(on_slack, s + a * ds, c_new)
            if (x_new[0] > 0 and np.all(np.isfinite(c_new)) and np.all(s_new[~on_slack] > (1.0 - tau) * s[~on_slack])
                    and merit(x_new, s_new, c_new) <= phi0 + ARMIJO * a * min(slope, 0.0)):
                break
            a *= 0.5
        else:
            status, message = 2, f"no acceptable step (KKT error {err:.1e}, mu {mu:.1e})"
            it -= 1  # no step taken in this pass
            break
        x, c, s = x_new, c_new, s_new
        cleared = on_slack & (c >= 0.5 * s)
        on_slack &= ~cleared
        s[cleared] = c[cleared]
        z = np.clip(z + step_d * dz, mu * wt / s / 1e10, 1e10 * mu * wt / s)
        if trace is not None:
            trace(dict(iteration=it, T_s=nlp.T_of(x), mu=mu, kkt_error=err, max_step=step_p, step=a,
                       regularisation=delta, slack_rows=int(on_slack.sum())))
        if stall_window and mu <= mu_stop and not on_slack.any():
            final_T.append(nlp.T_of(x))
            if len(final_T) > stall_window and final_T[-stall_window - 1] - final_T[-1] < stall_time_s:
                status, message = 0, (f"T stalled at mu = {mu:.1e}: improved by < {stall_time_s:g} s over "
                                      f"{stall_window} steps (KKT error {err:.1e})")
                break
    z_rows = np.zeros(nlp.n_rows)
    z_rows[keep] = z
    return x, z_rows, InteriorResult(status == 0, status, message, it, mu, err)


def _normal_matrix(nlp: CooperativeNlp, sel: Selection, J: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """``J^T diag(weight) J`` (n_vars, n_vars), rows of zero weight skipped. With one
    degree everywhere a UAV's path rows touch only T and that UAV's columns, and a pair's
    separation rows only T and the two UAVs' columns: the product is built block by
    block (about a tenth of the dense product's work for 3 UAVs)."""
    if nlp.uniform_degree is None:
        rows = weight > 0
        Jh = J[rows]
        return (Jh.T * weight[rows]) @ Jh
    n = nlp.n_vars
    K = np.zeros((n, n))

    def add(r0, r1, uavs):
        w = weight[r0:r1]
        rows = np.flatnonzero(w > 0)
        if not rows.size:
            return
        cols = np.concatenate([[0]] + [nlp.uav_cols[u] for u in uavs])
        Jb = J[r0 + rows][:, cols]
        K[np.ix_(cols, cols)] += (Jb.T * w[rows]) @ Jb

    for u, (r0, r1) in enumerate(sel.path_uav_ranges):
        add(r0, r1, (u,))
    off = sel.n_path
    for p, (r0, r1) in enumerate(sel.sep_pair_ranges):
        add(off + r0, off + r1, tuple(nlp.pairs[p]))
    return K


def _max_step(v, dv, fraction):
    """Largest step in (0, 1] keeping ``v + step dv >= (1 - fraction) v``."""
    neg = dv < 0
    return min(1.0, float(np.min(-fraction * v[neg] / dv[neg]))) if neg.any() else 1.0
