r"""The SQP stage (``optimizer="sqp"``): SLSQP's working-set loop with a sparse QP step.

The rounds, the working set, the grid refinement and the verification are those of
:func:`bcbs_ros.core.slsqp_stage.solve_fixed_degree`; only the run on one working set
differs (:func:`sqp_round`). Each iteration solves

.. math::

    \min_d\ \tfrac12 d^T B d + \nabla f^T d \quad\text{s.t.}\quad c(x) + J(x)\,d \ge 0

with J the working set's Jacobian assembled sparse from its blocks
(:func:`bcbs_ros.core.sparse_jacobian.sparse_jacobian`: a path row touches T and one
UAV's points, a separation row T and two UAVs') by the interior-point QP of
:mod:`bcbs_ros.core.qp`, whose cost follows the non-zeros, where SLSQP's dense
least-squares QP grows with rows times variables squared.

- **Hessian.** B is a damped BFGS approximation of the Lagrangian's Hessian (Powell's
  damping keeps it positive definite), started from SLSQP's own metric
  :math:`c J_0^T J_0 + \epsilon I` (``precondition_scale``, ``precondition_eps``): SLSQP's
  identity start in its preconditioned variables is exactly that matrix in x, and BFGS is
  invariant under the change of variables, so the model is SLSQP's; the QP is what
  changes. B is dense, (n_vars, n_vars) with 9 variables per UAV at degree 6: the
  reduced QP matrix is dense anyway.
- **Globalisation.** The l1 merit :math:`f + \sum_i \rho_i \max(0, -c_i)` with SLSQP's
  penalty update :math:`\rho_i \leftarrow \max(z_i, (\rho_i + z_i)/2)` (z the QP's
  multipliers), and a backtracking Armijo line search on it that also refuses a step
  crossing a row outside the working set by more than ``REVERT_VIOLATION``. A QP whose
  linearised rows are inconsistent is solved again relaxed (:func:`_qp_step`).
- **Working set.** After every step the rows that came into the working-set band join
  it: all rows together are cheap to evaluate next to a QP, and a QP without warm start loses
  nothing when its rows change, where a round of SLSQP restarts its model.
- **Stop.** SLSQP's tests with its tolerance ``ftol``: before the line search, the QP's
  predicted change :math:`|\nabla f^T d| + \sum_i |z_i c_i|` and the largest row
  violation below ftol; after it, :math:`|\Delta f|` or the step's length below ftol with
  the largest violation below ftol (a sum over thousands of rows each a hair short stays
  above it). Or the stall rule on T of the SLSQP stage (``stall_window``,
  ``stall_time_s``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import slsqp_stage
from .nlp import CooperativeNlp, Selection
from .objective import objective_for
from .options import SolverOptions
from .qp import QpResult, solve_qp
from .slsqp_stage import REVERT_VIOLATION, T_FLOOR_FRACTION, SlsqpRun
from .sparse_jacobian import sparse_jacobian
from .stage import Clock, StageResult
from .stats import StatsBuilder

#: Armijo constant of the merit line search, and its step halvings before it gives up.
ARMIJO = 0.1
MAX_HALVINGS = 10
#: A QP the interior-point method did not solve is still used when its point violates its
#: rows by less than this (scaled units): late SQP iterations ask for more digits than
#: the step needs.
QP_ACCEPT_VIOLATION = 1e-7
#: Tolerance of the QP solves: the SQP's own tests are at ``ftol`` (1e-5 by default), and
#: more digits of each step cost interior-point iterations without changing the plan.
QP_TOL = 1e-7


@dataclass(frozen=True)
class SqpResult:
    """How one SQP run on a working set ended (the fields the stage loop reads).

    Attributes
    ----------
    success : converged (SLSQP's test) or stopped by the stall rule.
    status : 0 success, 1 iteration limit, 2 no step lowered the merit, 3 a QP failed.
    message : in words.
    nit : SQP iterations (QP solves whose step was taken).
    stalled : the stall rule stopped it.
    qp_iterations : interior-point steps of all its QP solves.
    """

    success: bool
    status: int
    message: str
    nit: int
    stalled: bool = False
    qp_iterations: int = 0
    optimizer_name = "SQP"  # how messages name it (:func:`bcbs_ros.core.stage.optimizer_name`)


#: The elastic QP (:func:`_qp_step`): the penalty on the relaxation t, relative to
#: 1 + the objective gradient's largest entry, and t's own curvature (strict convexity).
ELASTIC_PENALTY = 1e3
ELASTIC_CURVATURE = 1e-6
#: sigma of the penalty rule in :func:`_penalties`: the change of the merit's quadratic
#: model along the step, g'd + d'Bd / 2 - rho'v, is at most -sigma rho'v (v the violations).
MERIT_DESCENT = 0.5
#: Powell's damping: the BFGS pair (s, y) is blended toward B s until s'y >= this s'Bs.
DAMPING = 0.2


class _Rows:
    """The run's constraint rows ``c(x) >= 0`` and their sparse Jacobian in the free
    columns: the working set less its margins, the T floor, the objective's linear rows.
    ``flat``: each working-set row's index in :meth:`CooperativeNlp.all_rows`."""

    def __init__(self, nlp: CooperativeNlp, sel: Selection, opts: SolverOptions, objective, free):
        self.nlp, self.sel, self.free = nlp, sel, free
        self.flat = sel.flat(nlp)
        self.margins = np.full(sel.size, opts.row_margin)
        self.margins[sel.n_path :] = opts.separation_margin
        R, r = objective.linear_rows
        if R is None:
            R, r = np.zeros((0, nlp.n_vars)), np.zeros(0)
        floor = np.zeros((1, nlp.n_vars))
        floor[0, 0] = 1.0
        self.R, self.r = np.vstack((floor, R)), np.concatenate(([-T_FLOOR_FRACTION], r))
        self._R_free = sp.csr_matrix(self.R[:, free])
        self.unseen = ~nlp.constant_rows
        self.unseen[self.flat] = False

    def values(self, x) -> np.ndarray:
        """c(x), (sel.size + 1 + linear rows,)."""
        return np.concatenate((self.nlp.rows(x, self.sel) - self.margins, self.R @ x + self.r))

    def jacobian(self, x) -> sp.csr_matrix:
        """dc/dx in the free columns, CSR."""
        J = sparse_jacobian(self.nlp, x, self.sel)
        if self.free.size != self.nlp.n_vars:
            J = J[:, self.free]
        return sp.vstack((J, self._R_free), format="csr")

    def penalties(self, rho_all: np.ndarray) -> np.ndarray:
        """The l1 penalties of these rows from ``rho_all`` (n_rows + linear rows,)."""
        return rho_all[np.concatenate((self.flat, self.nlp.n_rows + np.arange(self.R.shape[0])))]

    def store(self, rho_all: np.ndarray, rho: np.ndarray) -> None:
        """Write these rows' penalties ``rho`` back into ``rho_all``."""
        rho_all[np.concatenate((self.flat, self.nlp.n_rows + np.arange(self.R.shape[0])))] = rho


def _bfgs_update(B: np.ndarray, s: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Powell-damped BFGS update of B (n, n) with the step s and gradient change y (n,)."""
    Bs = B @ s
    sBs = float(s @ Bs)
    if not sBs > 0.0:
        return B
    sy = float(s @ y)
    if sy < DAMPING * sBs:
        theta = (1.0 - DAMPING) * sBs / (sBs - sy)
        y = theta * y + (1.0 - theta) * Bs
        sy = float(s @ y)
    return B - np.outer(Bs, Bs) / sBs + np.outer(y, y) / sy


def _start_metric(rows: _Rows, x: np.ndarray, opts: SolverOptions) -> np.ndarray:
    """SLSQP's starting metric in x: ``c J'J + eps I`` of the working set (identity when
    ``precondition`` is off), dense (free, free)."""
    n = rows.free.size
    if not (opts.precondition and rows.sel.size):
        return np.eye(n)
    J = sparse_jacobian(rows.nlp, x, rows.sel)[:, rows.free]
    return opts.precondition_scale * (J.T @ J).toarray() + opts.precondition_eps * np.eye(n)


@dataclass
class _Point:
    """An iterate: x (n_vars,), objective f, rows c, their Jacobian A (CSR), gradient g (free,)."""

    x: np.ndarray
    f: float
    c: np.ndarray
    A: sp.csr_matrix | None = None
    g: np.ndarray | None = None


def _line_search(rows: _Rows, objective, point: _Point, step: np.ndarray, rho: np.ndarray, slope: float):
    """(alpha, the point there without A and g) of the first of 1, 1/2, 1/4 ... along
    ``step`` whose l1 merit falls by the Armijo fraction of ``slope`` and that crosses no
    row outside the working set by more than ``REVERT_VIOLATION``; None when none does."""
    phi0 = point.f + float(rho @ np.maximum(-point.c, 0.0))
    alpha = 1.0
    for _ in range(MAX_HALVINGS):
        x = point.x + alpha * step
        c = rows.values(x)
        f = objective.value(x)
        if np.all(np.isfinite(c)) and f + float(rho @ np.maximum(-c, 0.0)) <= phi0 + ARMIJO * alpha * min(slope, 0.0):
            unseen = rows.nlp.all_rows(x)[rows.unseen]
            if np.all(np.isfinite(unseen)) and unseen.min(initial=0.0) >= -REVERT_VIOLATION:
                return alpha, _Point(x, f, c)
        alpha *= 0.5
    return None


def _qp_step(B: np.ndarray, g: np.ndarray, A: sp.csr_matrix, c: np.ndarray):
    """(QpResult, t): the QP step at a point with rows c, Jacobian A; when that QP is not
    solved (its linearised rows can be inconsistent far from feasibility), the elastic QP
    of SLSQP's own remedy, with one more variable t in [0, 1] relaxing every violated row
    by t |c_i| and a penalty ``ELASTIC_PENALTY`` on t: at t = 1, d = 0 is feasible. t = 0
    for the plain QP; the result's d and z are those of the original variables and rows."""
    qp = solve_qp(B, g, A, c, tol=QP_TOL)
    if qp.solved or qp.primal_residual < QP_ACCEPT_VIOLATION:
        return qp, 0.0
    n, m = g.size, c.size
    B_el = np.zeros((n + 1, n + 1))
    B_el[:n, :n] = B
    B_el[n, n] = ELASTIC_CURVATURE
    g_el = np.concatenate((g, [ELASTIC_PENALTY * (1.0 + float(np.abs(g).max(initial=0.0)))]))
    t_rows = sp.csr_matrix(np.vstack((np.eye(1, n + 1, n), -np.eye(1, n + 1, n))))  # t >= 0, 1 - t >= 0
    A_el = sp.vstack((sp.hstack((A, sp.csr_matrix(np.maximum(-c, 0.0)[:, None]))), t_rows), format="csr")
    el = solve_qp(B_el, g_el, A_el, np.concatenate((c, [0.0, 1.0])), tol=QP_TOL)
    t = float(np.clip(el.d[n], 0.0, 1.0))
    return QpResult(el.status, el.d[:n], el.z[:m], el.y, qp.iterations + el.iterations, el.primal_residual,
                    el.dual_residual, el.gap), t


def sqp_round(nlp: CooperativeNlp, x_start, sel: Selection, opts: SolverOptions, clock: Clock) -> SlsqpRun:
    """One SQP run from ``x_start`` on the working set ``sel`` (see the module text); the
    counterpart of :func:`bcbs_ros.core.slsqp_stage.slsqp_round`, same result type.
    After every step the rows outside the working set that came into its band join it
    (:func:`bcbs_ros.core.slsqp_stage.working_set`).

    One function, a kernel: the iterations share the run's state (x, B, the penalties,
    the stall history)."""
    objective = objective_for(nlp, opts)
    free = np.arange(1 if objective.fixes_T else 0, nlp.n_vars)  # T fixed: x[0] stays
    rows = _Rows(nlp, sel, opts, objective, free)
    x = np.array(x_start, dtype=float)
    B = _start_metric(rows, x, opts)
    pt = _Point(x, objective.value(x), rows.values(x), rows.jacobian(x), objective.gradient(x)[free])
    rho_all = np.zeros(nlp.n_rows + rows.R.shape[0])
    history = []  # stall values of the iterates that (nearly) satisfy the working set
    watch_stall = bool(opts.stall_window) and not objective.fixes_T
    status, message, nit, qp_its = 1, f"iteration limit ({opts.max_iterations})", 0, 0
    for _ in range(opts.max_iterations):
        clock.check()
        qp, relaxed = _qp_step(B, pt.g, pt.A, pt.c)
        qp_its += qp.iterations
        if not (qp.solved or qp.primal_residual < QP_ACCEPT_VIOLATION) or not np.all(np.isfinite(qp.d)):
            status, message = 3, f"QP subproblem {qp.status.value} (violation {qp.primal_residual:.1e})"
            break
        d, z = qp.d, np.maximum(qp.z, 0.0)
        violation = np.maximum(-pt.c, 0.0)
        rho = _penalties(rows.penalties(rho_all), z, violation, float(pt.g @ d), float(d @ (B @ d)), relaxed)
        rows.store(rho_all, rho)
        if abs(float(pt.g @ d)) + float(np.abs(z * pt.c).sum()) < opts.ftol and violation.max(initial=0.0) < opts.ftol:
            # SLSQP's test before its line search: the model predicts no gain, the rows hold.
            status, message = 0, "converged: the QP step's predicted change and violation below ftol"
            break
        step = np.zeros(nlp.n_vars)
        step[free] = d
        # The relaxed QP's step removes a fraction 1 - relaxed of the violation, to first order.
        slope = float(pt.g @ d) - (1.0 - relaxed) * float(rho @ violation)
        found = _line_search(rows, objective, pt, step, rho, slope)
        if found is None:
            status, message = 2, "no step along the QP direction lowers the merit"
            break
        alpha, new = found
        nit += 1
        new.A, new.g = rows.jacobian(new.x), objective.gradient(new.x)[free]
        B = _bfgs_update(B, alpha * d, (new.g - new.A.T @ z) - (pt.g - pt.A.T @ z))
        converged = (abs(new.f - pt.f) < opts.ftol or alpha * float(np.linalg.norm(d)) < opts.ftol) \
            and -float(new.c.min(initial=0.0)) < opts.ftol
        grown = _grown(rows, new.x, opts, objective)
        if grown is not None:
            rows, converged = grown, False
            new.c, new.A = rows.values(new.x), rows.jacobian(new.x)
        pt = new
        if converged:
            status, message = 0, "converged: objective change and violation below ftol"
            break
        if watch_stall and np.min(pt.c[: rows.sel.size], initial=0.0) >= -opts.stall_feasibility:
            # The tail of a slow creep along the limits (the SLSQP stage's rule).
            history.append(objective.stall_value(nlp, pt.x))
            w = opts.stall_window
            if len(history) > w and history[-w - 1] - history[-1] < opts.stall_time_s:
                return SlsqpRun(pt.x, SqpResult(True, 0, f"T stalled, improved by < {opts.stall_time_s:g} s over "
                                                         f"{w} iterations", nit, True, qp_its))
    return SlsqpRun(pt.x, SqpResult(status == 0, status, message, nit, False, qp_its))


def _penalties(rho: np.ndarray, z: np.ndarray, violation: np.ndarray, gd: float, dBd: float,
               relaxed: float) -> np.ndarray:
    r"""The l1 merit's penalties of the rows for a QP step d: SLSQP's update
    :math:`\rho_i \leftarrow \max(z_i, (\rho_i + z_i)/2)`, then, for a step of the plain
    QP (``relaxed`` = 0), raised on the violated rows until d is a descent direction of the
    merit with room,

    .. math::

        \sum_i \rho_i v_i \ge \frac{g^T d + \tfrac12 d^T B d}{1 - \sigma},

    v the violations, sigma = ``MERIT_DESCENT`` (Nocedal and Wright's rule (18.36), for a
    uniform penalty). Why: with thousands of rows the interior-point QP's multipliers meet
    complementarity only on average (m mu is far above a small step's g'd), so z alone can
    price a violation below the T it costs to remove, the merit rises along every fraction
    of the step, and the run ends a hair outside its rows. An elastic step (``relaxed`` >
    0) removes only part of the violation and keeps SLSQP's update."""
    rho = np.maximum(z, 0.5 * (rho + z))
    total = float(violation.sum())
    if total > 0.0 and relaxed == 0.0:
        deficit = (gd + 0.5 * dBd) / (1.0 - MERIT_DESCENT) - float(rho @ violation)
        if deficit > 0.0:
            rho = rho + (violation > 0.0) * (deficit / total)
    return rho


def _grown(rows: _Rows, x: np.ndarray, opts: SolverOptions, objective) -> _Rows | None:
    """The rows with those of :func:`~bcbs_ros.core.slsqp_stage.working_set` at x that
    they lack, or None when they lack none."""
    nlp = rows.nlp
    want = slsqp_stage.working_set(nlp, nlp.all_rows(x), opts)
    if not np.any(rows.unseen[want]):
        return None
    return _Rows(nlp, Selection.from_flat(nlp, np.union1d(rows.flat, want)), opts, objective, rows.free)


def solve_fixed_degree(problem, x0_cps, T0, opts: SolverOptions, clock: Clock, stats: StatsBuilder) -> StageResult:
    """:func:`bcbs_ros.core.slsqp_stage.solve_fixed_degree` with :func:`sqp_round` for the
    run on each working set: the same rounds, refinement and verification."""
    stats.optimizer = "sqp"
    return slsqp_stage.solve_fixed_degree(problem, x0_cps, T0, opts, clock, stats, run_round=sqp_round)

