r"""What the SLSQP stage minimises: the flight time T, -T, or the control effort at a fixed T.

* ``"min"`` (default): T itself, the paper's objective.
* ``"max"``: -T, the longest flight time the degree in use can fly within the limits
  without loops (the upper end of the feasible range of a time on target). Without a
  rule against loops the longest T has no meaning: a curve that circles flies as long as
  it likes. "No loop" is monotone progress, certified for all t by the convex hull of the
  hodograph: for every UAV whose start and goal velocities both point toward the goal
  side of its start (``v . d > 0``, d the unit vector from start to goal), the control
  points of ``p'(tau) . d`` are >= 0 (:func:`progress_rows`, linear in x), so its
  velocity never points back. A UAV whose boundary velocity points back gets no such
  rows (its shortest plan already turns round).
* A problem with ``arrival_time_s``: T is fixed to it and the objective is the control
  effort, the time integral of the squared acceleration per UAV, in g^2 s,

.. math::

    E(X) = \frac{1}{N T^3 g^2} \sum_{i, a} \int_0^1 \big(p''_{i,a}(\tau)\big)^2 d\tau
         = \frac{1}{N g^2} \sum_i \int_0^T |\ddot p_i(t)|^2 dt,

with :math:`p''(\tau) = n(n-1)\sum_k \Delta^2 P_k B^{n-2}_k(\tau)` and
:math:`\int_0^1 B^m_i B^m_j d\tau = \binom{m}{i}\binom{m}{j} / ((2m+1)\binom{2m}{i+j})`,
so per axis :math:`\int (p'')^2 = P^T Q P`, :math:`Q = D^T G D` (:func:`effort_matrix`).
Why this objective: with T fixed it is a convex quadratic in the free control points with
a constant, closed-form Hessian, so SLSQP's quasi-Newton model is exact after a few steps;
it keeps the aircraft away from its acceleration, roll, alpha and thrust limits without
singling one out (a max-min margin would be non-smooth and need an extra variable), and
it spends the time to lose on gentle, wide curves rather than sharp turns.
"""
from __future__ import annotations

from math import comb

import numpy as np

from . import bernstein
from .nlp import L_REF_M, CooperativeNlp

#: Largest T of a max-T stage over its T_ref (its start): -T has no curvature to stop a
#: long SLSQP step, which can run T far past the limits and leave SLSQP stranded there.
#: :func:`bcbs_ros.core.time_on_target.feasible_range` continues from a capped plan.
MAX_T_GROWTH = 1.5
#: The g of the effort's unit, m/s^2: a scale only (SLSQP's ftol on E is in g^2), not physics.
EFFORT_G_MPS2 = 9.81


def effort_matrix(n: int) -> np.ndarray:
    """Q, shape (n+1, n+1): ``P @ Q @ P`` = the integral over tau in [0, 1] of the squared
    second derivative of the degree-n Bezier curve with control points P (n+1,), m^2."""
    if n < 2:
        return np.zeros((n + 1, n + 1))
    m = n - 2
    D = np.zeros((m + 1, n + 1))
    for k in range(m + 1):
        D[k, k : k + 3] = (1.0, -2.0, 1.0)
    D *= n * (n - 1)
    G = np.array([[comb(m, i) * comb(m, j) / ((2 * m + 1) * comb(2 * m, i + j)) for j in range(m + 1)]
                  for i in range(m + 1)])
    return D.T @ G @ D


def progress_rows(nlp: CooperativeNlp):
    """(R, r): rows ``R @ x + r >= 0``, R shape (s, n_vars), r (s,), the control points of
    ``p_i'(tau) . d_i / L_REF_M`` (d_i the unit vector from start to goal) of every UAV
    whose start and goal velocities have ``v . d_i > 0``; (None, None) when no UAV has."""
    R, r = [], []
    for i, uav in enumerate(nlp.problem.uavs):
        d = uav.goal.position - uav.start.position
        d = d / max(float(np.linalg.norm(d)), 1e-9)
        if uav.start.velocity @ d <= 0.0 or uav.goal.velocity @ d <= 0.0:
            continue
        n = max(uav.degree)
        A = np.zeros((n + 1, nlp.n_vars))  # sum_a d_a P_a (elevated to n) = A x + a0, m
        a0 = np.zeros(n + 1)
        for curve in (c for c in nlp.curves if c.uav == i):
            k = curve.degree
            E = bernstein.elevate(np.eye(k + 1), n)  # (n+1, k+1)
            fi = curve.fixed_index
            a0 += d[curve.axis] * (E[:, fi] @ curve.F0)
            A[:, 0] += d[curve.axis] * nlp.T_ref * (E[:, fi] @ curve.F1)
            A[:, curve.cols] += d[curve.axis] * L_REF_M * E[:, 2 : k - 1]
        # Differences of the control points: the hodograph's, up to the factor n.
        R.append(np.diff(A, axis=0) / L_REF_M)
        r.append(np.diff(a0) / L_REF_M)
    if not R:
        return None, None
    return np.vstack(R), np.concatenate(r)


def _growth_capped(nlp: CooperativeNlp, rows):
    """``rows`` (R, r) with one more, ``MAX_T_GROWTH - x[0] >= 0``: T <= MAX_T_GROWTH T_ref."""
    cap = np.zeros((1, nlp.n_vars))
    cap[0, 0] = -1.0
    R, r = rows
    if R is None:
        return cap, np.array([MAX_T_GROWTH])
    return np.vstack((R, cap)), np.concatenate((r, [MAX_T_GROWTH]))


class TimeObjective:
    """``sign * weight * x[0]``: T (sign +1) or -T (sign -1) in the scaled variables; the
    weight makes SLSQP's ``ftol`` on it a change of ``time_tol_s`` in T. With sign -1 the
    :func:`progress_rows` and the cap ``T <= MAX_T_GROWTH T_ref`` are ``linear_rows``."""

    fixes_T = False

    def __init__(self, nlp: CooperativeNlp, opts, sign: float):
        self._w = sign * opts.ftol * nlp.T_ref / opts.time_tol_s
        self._sign = sign
        self._grad = np.zeros(nlp.n_vars)
        self._grad[0] = self._w
        self.linear_rows = _growth_capped(nlp, progress_rows(nlp)) if sign < 0 else (None, None)

    def value(self, x) -> float:
        return self._w * float(x[0])

    def gradient(self, x) -> np.ndarray:
        """d value / dx, shape (n_vars,)."""
        return self._grad

    def stall_value(self, nlp: CooperativeNlp, x) -> float:
        """The quantity the stall rule watches fall, s: T for "min", -T for "max"."""
        return self._sign * nlp.T_of(x)


class ControlEffort:
    """:math:`E(X)` at the problem's fixed T, a quadratic in the scaled variables x:
    ``value = x_f @ H @ x_f / 2 + b @ x_f + c`` over the free columns. ``fixes_T``: the
    stage keeps x[0] constant (T is no variable). ``linear_rows``: the
    :func:`progress_rows`, so that a target inside the feasible range is flown the way
    the range was found, without loops."""

    fixes_T = True

    def __init__(self, nlp: CooperativeNlp):
        T = nlp.problem.arrival_time_s
        scale = 1.0 / (nlp.N * T**3 * EFFORT_G_MPS2**2)
        n = nlp.n_vars
        H = np.zeros((n, n))
        b = np.zeros(n)
        c = 0.0
        for curve in nlp.curves:
            Q = effort_matrix(curve.degree)
            fixed = curve.F0 + T * curve.F1  # P0, P1, P_{n-1}, P_n, m
            fi = curve.fixed_index
            free = np.arange(2, curve.degree - 1)
            H[np.ix_(curve.cols, curve.cols)] += 2.0 * scale * L_REF_M**2 * Q[np.ix_(free, free)]
            b[curve.cols] += 2.0 * scale * L_REF_M * (Q[np.ix_(free, fi)] @ fixed)
            c += scale * float(fixed @ Q[np.ix_(fi, fi)] @ fixed)
        self._H, self._b, self._c = H, b, c
        # The plan keeps to the rule of the feasible range's longest T: no loops.
        self.linear_rows = progress_rows(nlp)

    def value(self, x) -> float:
        x = np.asarray(x, dtype=float)
        return float(0.5 * x @ self._H @ x + self._b @ x + self._c)

    def gradient(self, x) -> np.ndarray:
        """d value / dx, shape (n_vars,); zero in x[0] (T is fixed)."""
        return self._H @ np.asarray(x, dtype=float) + self._b

    def hessian(self) -> np.ndarray:
        """d^2 value / dx^2, shape (n_vars, n_vars), constant."""
        return self._H.copy()

    def stall_value(self, nlp: CooperativeNlp, x):
        """None: T does not move, the stall rule has nothing to watch."""
        return None


def objective_for(nlp: CooperativeNlp, opts):
    """The objective of an SLSQP run on ``nlp``: the control effort when its problem has
    ``arrival_time_s``, else T (``opts.time_objective == "min"``) or -T (``"max"``)."""
    if nlp.problem.arrival_time_s is not None:
        return ControlEffort(nlp)
    return TimeObjective(nlp, opts, -1.0 if opts.time_objective == "max" else 1.0)
