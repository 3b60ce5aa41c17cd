r"""A primal-dual interior-point method for convex QPs with many sparse inequality rows.

.. math::

    \min_d\ \tfrac12 d^T H d + g^T d \quad\text{s.t.}\quad A d + b \ge 0,\quad E d = e,

H (n, n) symmetric positive semidefinite (dense), A (m, n) sparse or dense with m >> n,
E (p, n) dense with few rows. With slacks s = A d + b > 0 and multipliers z > 0 (y free
for E), each iteration is a Mehrotra predictor-corrector step on the perturbed KKT
conditions

.. math::

    H d + g - A^T z - E^T y = 0,\qquad A d + b - s = 0,\qquad E d - e = 0,\qquad s_i z_i = \sigma\mu,

in which ds and dz are eliminated, leaving one system in n unknowns,
:math:`(H + A^T \Sigma A)\,\Delta d - E^T\Delta y = \ldots`, :math:`\Sigma = \mathrm{diag}(z/s)`.
Why this form: the SQP subproblems of a large fleet have thousands of rows of about ten
non-zeros over a few hundred variables, so the cost is in forming :math:`A^T\Sigma A`
(by row pattern, :mod:`bcbs_ros.core.weighted_gram`: the rows share few patterns), and
the reduced matrix is small enough for a dense Cholesky factorisation
(a symmetric indefinite solve when E has rows). Numpy and SciPy only.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.sparse as sp

from .weighted_gram import WeightedGram

#: Fraction of the way to the boundary a step may go (slacks and multipliers stay > 0).
STEP_FRACTION = 0.995
#: Multiple of I added to the reduced matrix, relative to its largest diagonal entry, when
#: a Cholesky factorisation fails (H only semidefinite, or Sigma badly scaled late on).
REGULARISATION = 1e-12


class QpStatus(enum.Enum):
    """How :func:`solve_qp` ended."""

    SOLVED = "solved"
    MAX_ITERATIONS = "max_iterations"
    NUMERICAL = "numerical"  # the reduced matrix did not factor, or a step was not finite


@dataclass(frozen=True)
class QpResult:
    """The end of an interior-point QP solve.

    Attributes
    ----------
    status : QpStatus.
    d : ndarray (n,), the primal point.
    z : ndarray (m,), multipliers of ``A d + b >= 0`` (>= 0).
    y : ndarray (p,), multipliers of ``E d = e``.
    iterations : predictor-corrector steps taken.
    primal_residual : max |A d + b - s|, |E d - e| and the largest violation max(0, -(A d + b)).
    dual_residual : max |H d + g - A^T z - E^T y|.
    gap : the mean complementarity mu = s^T z / m.
    """

    status: QpStatus
    d: np.ndarray
    z: np.ndarray
    y: np.ndarray
    iterations: int
    primal_residual: float
    dual_residual: float
    gap: float

    @property
    def solved(self) -> bool:
        return self.status is QpStatus.SOLVED

    def objective(self, H, g) -> float:
        """1/2 d'Hd + g'd of this point for the QP's ``H``, ``g``."""
        return float(0.5 * self.d @ (H @ self.d) + g @ self.d)


def solve_qp(H, g, A, b, E=None, e=None, *, tol: float = 1e-9, max_iterations: int = 60) -> QpResult:
    """Solve the QP of the module text from d = 0.

    One function, a kernel: the predictor and corrector share the iteration's
    factorisation and residuals.

    Parameters
    ----------
    H : ndarray (n, n), symmetric positive semidefinite.
    g : ndarray (n,).
    A : scipy.sparse matrix or ndarray (m, n); b : ndarray (m,).
    E : ndarray (p, n) or None; e : ndarray (p,) or None.
    tol : stop when the primal and dual residuals, scaled by 1 + the largest entry of
        (b, e) and of g, and mu are below it.
    max_iterations : predictor-corrector steps at most.
    """
    H = np.asarray(H, dtype=float)
    g = np.asarray(g, dtype=float)
    n = g.size
    A = sp.csr_matrix(A) if not sp.issparse(A) else A.tocsr()
    b = np.asarray(b, dtype=float)
    E = np.zeros((0, n)) if E is None else np.atleast_2d(np.asarray(E, dtype=float))
    e = np.zeros(0) if e is None else np.asarray(e, dtype=float)
    m, p = b.size, e.size
    At = A.T.tocsr()
    gram = WeightedGram(A)
    scale_p = 1.0 + max(float(np.abs(b).max(initial=0.0)), float(np.abs(e).max(initial=0.0)))
    scale_d = 1.0 + float(np.abs(g).max(initial=0.0))
    d = np.zeros(n)
    y = np.zeros(p)
    s = np.maximum(b, 1.0)  # any s > 0; rows the start violates keep a residual the steps close
    z = np.ones(m)
    status, it = QpStatus.MAX_ITERATIONS, 0
    r_p = r_e = r_d = None
    mu = 0.0
    # An infeasible QP drives z and Sigma toward overflow: caught as NUMERICAL, not warned.
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for it in range(max_iterations + 1):
            Ad = A @ d
            r_p = Ad + b - s
            r_e = E @ d - e
            r_d = H @ d + g - At @ z - E.T @ y
            mu = float(s @ z) / m if m else 0.0
            primal = max(float(np.abs(r_p).max(initial=0.0)), float(np.abs(r_e).max(initial=0.0)))
            if primal <= tol * scale_p and float(np.abs(r_d).max(initial=0.0)) <= tol * scale_d and mu <= tol:
                status = QpStatus.SOLVED
                break
            if it == max_iterations:
                break
            sigma_w = z / s
            K = H + gram(sigma_w)
            solve = _factor(K, E)
            if solve is None:
                status = QpStatus.NUMERICAL
                break

            def direction(r_c):
                # ds = A dd + r_p, dz = -(r_c + z ds) / s; the d-rows of the KKT system then read
                # K dd - E^T dy = -r_d - A^T (r_c / s + Sigma r_p).
                dd, dy = solve(-r_d - At @ (r_c / s + sigma_w * r_p), -r_e)
                ds = A @ dd + r_p
                return dd, dy, ds, -(r_c + z * ds) / s

            # Predictor (affine scaling), then the corrector aimed at sigma mu with the
            # predictor's second-order term.
            dd, dy, ds, dz = direction(s * z)
            a_aff = min(1.0, _max_step(s, ds), _max_step(z, dz))
            mu_aff = float((s + a_aff * ds) @ (z + a_aff * dz)) / m if m else 0.0
            sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
            dd, dy, ds, dz = direction(s * z + ds * dz - sigma * mu)
            a = min(1.0, STEP_FRACTION * min(_max_step(s, ds), _max_step(z, dz)))
            if not (np.all(np.isfinite(dd)) and np.all(np.isfinite(dz))):
                status = QpStatus.NUMERICAL
                break
            d, y, s, z = d + a * dd, y + a * dy, s + a * ds, z + a * dz
            if not (np.all(np.isfinite(s)) and np.all(np.isfinite(z))):
                status = QpStatus.NUMERICAL
                break
    violation = float(np.maximum(-(A @ d + b), 0.0).max(initial=0.0))
    primal = max(float(np.abs(r_p).max(initial=0.0)), float(np.abs(r_e).max(initial=0.0)), violation)
    return QpResult(status, d, z, y, it, primal, float(np.abs(r_d).max(initial=0.0)), mu)


def _factor(K: np.ndarray, E: np.ndarray):
    """A solver ``(r1, r2) -> (dd, dy)`` of ``[[K, -E^T], [E, 0]] [dd; dy] = [r1; r2]``,
    or None when K does not factor even regularised."""
    n = K.shape[0]
    shift = 0.0
    top = max(float(np.abs(np.diag(K)).max(initial=0.0)), 1.0)
    for _ in range(8):
        try:
            factor = scipy.linalg.cho_factor(K + shift * np.eye(n), lower=True, check_finite=False)
            break
        except np.linalg.LinAlgError:
            shift = REGULARISATION * top if shift == 0.0 else 100.0 * shift
    else:
        return None
    if not E.shape[0]:
        return lambda r1, r2: (scipy.linalg.cho_solve(factor, r1, check_finite=False), np.zeros(0))
    # Equalities by the Schur complement E K^-1 E^T (p x p, p small).
    KiEt = scipy.linalg.cho_solve(factor, E.T, check_finite=False)
    schur = E @ KiEt

    def solve(r1, r2):
        Kir1 = scipy.linalg.cho_solve(factor, r1, check_finite=False)
        # E dd = r2 with dd = K^-1 (r1 + E^T dy):  (E K^-1 E^T) dy = r2 - E K^-1 r1.
        dy = np.linalg.lstsq(schur, r2 - E @ Kir1, rcond=None)[0]
        return Kir1 + KiEt @ dy, dy

    return solve


def _max_step(v: np.ndarray, dv: np.ndarray) -> float:
    """Largest step keeping ``v + step dv >= 0`` (inf if no entry decreases)."""
    neg = dv < 0
    return float(np.min(-v[neg] / dv[neg])) if neg.any() else math.inf

