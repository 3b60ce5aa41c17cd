r"""Bernstein polynomials and Bezier curves on the normalised time ``tau`` in [0, 1].

A Bezier curve of degree ``n`` with control points ``P`` (shape ``(n+1, d)``) is

.. math::

    p(\tau) = \sum_{j=0}^{n} B_{n,j}(\tau) P_j, \qquad
    B_{n,j}(\tau) = \binom{n}{j} \tau^j (1-\tau)^{n-j}.

Its derivative is again a Bezier curve, of degree ``n-1``, with control points
``n (P_{j+1} - P_j)``; equivalently (ERRATA item 4, the paper's Eq. (13) is garbled)

.. math::

    B'_{n,j}(\tau) = n \left(B_{n-1,j-1}(\tau) - B_{n-1,j}(\tau)\right),
    \qquad B_{n-1,-1} = B_{n-1,n} = 0.

Everything here is pure array code (numpy only). Basis matrices at the solver's nodes
are cached per ``(degree, nodes)`` because the solver evaluates them once and reuses
them in every iteration.

References: G. Farin, *Curves and Surfaces for CAGD* (1997), ch. 4-5;
``scipy.interpolate.BPoly`` (the same basis on an interval).
"""
from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .errors import InvalidInputError

#: Highest degree the package accepts. Binomial weights of degree 40 are ~1e11, still
#: exact in float64; past that the monomial-form evaluation used here loses digits.
MAX_DEGREE = 40


def _check_degree(n, name="degree", minimum=0) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise InvalidInputError(name, n, "must be an integer")
    if not minimum <= int(n) <= MAX_DEGREE:
        raise InvalidInputError(name, n, f"must be in [{minimum}, {MAX_DEGREE}]")
    return int(n)


def _as_tau(tau) -> np.ndarray:
    t = np.atleast_1d(np.asarray(tau, dtype=float))
    if t.ndim != 1:
        raise InvalidInputError("tau", t.shape, "must be a scalar or a 1-D array")
    if not np.all(np.isfinite(t)):
        raise InvalidInputError("tau", tau, "must be finite")
    return t


@functools.lru_cache(maxsize=None)
def _binomials(n: int) -> np.ndarray:
    """Row ``n`` of Pascal's triangle, shape (n+1,), exact in float64 up to MAX_DEGREE."""
    row = np.ones(n + 1)
    for j in range(1, n + 1):
        row[j] = row[j - 1] * (n - j + 1) / j
    return np.round(row)


def basis(n: int, tau) -> np.ndarray:
    r"""Bernstein basis of degree ``n`` at ``tau``.

    Parameters
    ----------
    n : int, degree (>= 0).
    tau : float or array_like, shape (k,), normalised time (any real; the curve's
        domain is [0, 1]).

    Returns
    -------
    ndarray, shape (k, n+1): ``B[i, j] = C(n, j) tau_i^j (1 - tau_i)^(n-j)``.
    Rows sum to one (partition of unity).
    """
    n = _check_degree(n)
    t = _as_tau(tau)[:, None]
    j = np.arange(n + 1)
    return _binomials(n) * t**j * (1.0 - t) ** (n - j)


def basis_derivative(n: int, tau, order: int = 1) -> np.ndarray:
    r"""``order``-th derivative in ``tau`` of the degree-``n`` Bernstein basis.

    Uses :math:`\frac{d^r}{d\tau^r} B_{n,j} = \frac{n!}{(n-r)!}
    \sum_{i=0}^{r} (-1)^{r-i}\binom{r}{i} B_{n-r,j-i}`, which for ``r = 1`` is ERRATA
    item 4.

    Returns
    -------
    ndarray, shape (k, n+1). Zero when ``order > n``.
    """
    n = _check_degree(n)
    order = _check_degree(order, "order")
    t = _as_tau(tau)
    if order > n:
        return np.zeros((t.size, n + 1))
    lower = basis(n - order, t)  # (k, n-order+1)
    out = np.zeros((t.size, n + 1))
    for i in range(order + 1):
        out[:, i : i + n - order + 1] += (-1) ** (order - i) * _binomials(order)[i] * lower
    falling = np.prod(np.arange(n - order + 1, n + 1, dtype=float))
    return falling * out


@functools.lru_cache(maxsize=64)
def _lgl_nodes_cached(m: int) -> np.ndarray:
    # Interior LGL nodes are the roots of P'_{m-1}, i.e. the Gauss-Jacobi(1, 1) nodes:
    # a symmetric tridiagonal eigenproblem, accurate and O(m^2), unlike polynomial roots.
    # Imported here, not at module level: scipy.special is slow to import, and the
    # follower and simulator (which never need nodes) must start fast.
    from scipy.special import roots_jacobi

    interior = roots_jacobi(m - 2, 1.0, 1.0)[0] if m > 2 else np.zeros(0)
    x = np.concatenate(([-1.0], np.sort(interior), [1.0]))
    nodes = 0.5 * (x + 1.0)
    nodes.setflags(write=False)
    return nodes


def lgl_nodes(m: int) -> np.ndarray:
    """``m`` Legendre-Gauss-Lobatto nodes mapped to [0, 1], shape (m,), increasing.

    The end points 0 and 1 plus the roots of P'_{m-1} (ERRATA item 6: the paper's
    Eq. (17) asks for a node set containing both ends; LGL is that set).
    """
    if isinstance(m, bool) or not isinstance(m, (int, np.integer)) or not 2 <= m <= 2000:
        raise InvalidInputError("nodes", m, "must be an integer in [2, 2000]")
    return _lgl_nodes_cached(int(m))


@dataclass(frozen=True)
class BasisMatrices:
    """Basis and its first two derivatives at fixed nodes.

    Attributes
    ----------
    degree : int
    tau : ndarray, shape (m,)
    B0, B1, B2 : ndarray, shape (m, degree+1): value, d/dtau, d^2/dtau^2. Read-only.
    """

    degree: int
    tau: np.ndarray
    B0: np.ndarray
    B1: np.ndarray
    B2: np.ndarray


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


def basis_matrices(n: int, tau) -> BasisMatrices:
    """Basis matrices at arbitrary ``tau`` (not cached); see :func:`lgl_basis_matrices`."""
    t = _as_tau(tau)
    return BasisMatrices(
        degree=int(n),
        tau=_frozen(t.copy()),
        B0=_frozen(basis(n, t)),
        B1=_frozen(basis_derivative(n, t, 1)),
        B2=_frozen(basis_derivative(n, t, 2)),
    )


@functools.lru_cache(maxsize=256)
def lgl_basis_matrices(n: int, m: int) -> BasisMatrices:
    """Cached basis matrices of degree ``n`` at the ``m`` LGL nodes of :func:`lgl_nodes`."""
    return basis_matrices(n, lgl_nodes(m))


@functools.lru_cache(maxsize=256)
def uniform_basis_matrices(n: int, m: int) -> BasisMatrices:
    """Cached basis matrices of degree ``n`` at ``m`` uniformly spaced tau in [0, 1]."""
    return basis_matrices(n, np.linspace(0.0, 1.0, m))


def _as_control_points(control_points) -> np.ndarray:
    P = np.asarray(control_points, dtype=float)
    if P.ndim == 1:
        P = P[:, None]
    if P.ndim != 2 or P.shape[0] < 1:
        raise InvalidInputError("control_points", P.shape, "must have shape (n+1, d) with n >= 0")
    _check_degree(P.shape[0] - 1)
    return P


def evaluate(control_points, tau, derivative: int = 0) -> np.ndarray:
    """Evaluate a Bezier curve (or its ``derivative``-th tau-derivative) at ``tau``.

    Parameters
    ----------
    control_points : array_like, shape (n+1, d) (a 1-D array is taken as d = 1).
    tau : float or array_like, shape (k,).
    derivative : int, order of the derivative with respect to tau.

    Returns
    -------
    ndarray, shape (k, d). Divide by ``T**derivative`` for derivatives in time.
    """
    P = _as_control_points(control_points)
    n = P.shape[0] - 1
    if derivative == 0:
        return basis(n, tau) @ P
    return basis_derivative(n, tau, derivative) @ P


def derivative_control_points(control_points, order: int = 1) -> np.ndarray:
    """Control points of the ``order``-th tau-derivative curve, shape (n+1-order, d)."""
    P = _as_control_points(control_points)
    for _ in range(order):
        n = P.shape[0] - 1
        if n == 0:
            return np.zeros((1, P.shape[1]))
        P = n * np.diff(P, axis=0)
    return P


def elevate(control_points, new_degree: int) -> np.ndarray:
    r"""Degree elevation: the same curve written with ``new_degree`` >= n.

    One step n -> n+1 is :math:`Q_j = \frac{j}{n+1} P_{j-1} + (1-\frac{j}{n+1}) P_j`.

    Returns
    -------
    ndarray, shape (new_degree+1, d).
    """
    P = _as_control_points(control_points)
    new_degree = _check_degree(new_degree, "new_degree")
    n = P.shape[0] - 1
    if new_degree < n:
        raise InvalidInputError("new_degree", new_degree, f"must be >= the current degree {n}")
    for k in range(n, new_degree):
        w = (np.arange(1, k + 1) / (k + 1))[:, None]
        P = np.vstack((P[:1], w * P[:-1] + (1 - w) * P[1:], P[-1:]))
    return P


def subdivide(control_points, t: float = 0.5):
    """De Casteljau subdivision at ``t`` in (0, 1).

    Returns
    -------
    (left, right): each ndarray, shape (n+1, d); ``left`` describes the curve on [0, t]
    and ``right`` on [t, 1], each re-parameterised to [0, 1].
    """
    P = _as_control_points(control_points)
    if not 0.0 < float(t) < 1.0:
        raise InvalidInputError("t", t, "must be in (0, 1)")
    left, right = subdivide_many(P.T, float(t))
    return left.T, right.T


def subdivide_many(coefficients: np.ndarray, t: float = 0.5):
    """Vectorised de Casteljau on a stack of coefficient rows.

    Parameters
    ----------
    coefficients : ndarray, shape (..., n+1): Bernstein coefficients along the last axis.

    Returns
    -------
    (left, right), each of the input's shape: the coefficients on [0, t] and on [t, 1].
    """
    c = np.array(coefficients, dtype=float)
    n = c.shape[-1] - 1
    left = np.empty_like(c)
    right = np.empty_like(c)
    left[..., 0] = c[..., 0]
    right[..., n] = c[..., n]
    for r in range(1, n + 1):
        c[..., : n - r + 1] = (1 - t) * c[..., : n - r + 1] + t * c[..., 1 : n - r + 2]
        left[..., r] = c[..., 0]
        right[..., n - r] = c[..., n - r]
    return left, right


def subdivide_row(coefficients, t: float = 0.5):
    """:func:`subdivide_many` of one row of coefficients held as a Python list: the same
    arithmetic, number by number (the same results bit for bit), without numpy's cost per
    call, which dominates on a row of a dozen numbers subdivided one at a time (the
    separation certificate's best-first search).

    Parameters
    ----------
    coefficients : sequence of n+1 floats, Bernstein coefficients.

    Returns
    -------
    (left, right): lists of n+1 floats, the coefficients on [0, t] and on [t, 1].
    """
    c = [float(v) for v in coefficients]
    n = len(c) - 1
    s = 1 - t
    left, right = [c[0]], [c[n]]
    for r in range(1, n + 1):
        for i in range(n - r + 1):  # ascending: c[i + 1] is still the previous level's
            c[i] = s * c[i] + t * c[i + 1]
        left.append(c[0])
        right.append(c[n - r])
    right.reverse()
    return left, right


def product(a, b) -> np.ndarray:
    r"""Bernstein coefficients of the product of two polynomials in Bernstein form.

    For ``a`` of degree p and ``b`` of degree q (coefficients along the last axis),

    .. math:: c_k = \sum_{i+j=k} \frac{\binom{p}{i}\binom{q}{j}}{\binom{p+q}{k}} a_i b_j,

    Returns
    -------
    ndarray, shape (..., p+q+1).
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    p, q = a.shape[-1] - 1, b.shape[-1] - 1
    wa = a * _binomials(p)
    wb = b * _binomials(q)
    shape = np.broadcast_shapes(a.shape[:-1], b.shape[:-1]) + (p + q + 1,)
    c = np.zeros(shape)
    for i in range(p + 1):
        c[..., i : i + q + 1] += wa[..., i : i + 1] * wb
    return c / _binomials(p + q)
