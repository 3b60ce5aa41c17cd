"""Legendre-Gauss (LG) nodes and the Lagrange operators of the Gauss pseudospectral method.

With ``tau in [-1, 1]`` the state is the degree-K Lagrange polynomial through the K+1
support points ``tau_0 = -1`` and the K LG roots; :func:`differentiation_matrix` gives
its derivative at the roots, :func:`lagrange_matrix` its value anywhere (both linear in
the support values). Barycentric weights keep both stable for hundreds of roots.
"""
from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre

from bcbs_ros.core.errors import InvalidInputError

__all__ = ["DEFAULT_COLLOCATION_NODES", "gauss_nodes", "support_points", "differentiation_matrix",
           "lagrange_matrix", "legendre_fit"]

#: The paper's GPM uses 50 Legendre-Gauss points (Section IV).
DEFAULT_COLLOCATION_NODES = 50


def gauss_nodes(count: int):
    """Legendre-Gauss roots and weights on [-1, 1].

    Returns
    -------
    (tau, w): each ndarray, shape (count,), tau increasing; ``sum(w) = 2``.
    """
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or not 3 <= count <= 400:
        raise InvalidInputError("nodes", count, "must be an integer in [3, 400]")
    tau, w = legendre.leggauss(int(count))
    return tau, w


def support_points(count: int) -> np.ndarray:
    """``[-1, LG_1 .. LG_K]``, shape (K+1,): where the state polynomial is interpolated."""
    return np.concatenate(([-1.0], gauss_nodes(count)[0]))


def _barycentric_weights(x: np.ndarray) -> np.ndarray:
    """Barycentric weights of the interpolation points ``x`` (k,), up to a common factor."""
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    # Products of ~50 differences under/overflow only past a few hundred points; the
    # common factor cancels in every formula that uses these weights, so normalise it.
    logw = -np.sum(np.log(np.abs(diff)), axis=1)
    sign = np.prod(np.sign(diff), axis=1)
    return sign * np.exp(logw - logw.max())


def differentiation_matrix(count: int) -> np.ndarray:
    """GPM differentiation matrix: ``D[k, j] = L_j'(tau_k)``.

    ``L_j`` is the Lagrange basis polynomial of the support points ``[-1, LG_1..LG_K]``
    and ``tau_k`` the k-th LG root, so ``D @ X`` is dX/dtau at the LG roots.

    Returns
    -------
    ndarray, shape (K, K+1). Rows sum to zero (the derivative of a constant).
    """
    x = support_points(count)
    w = _barycentric_weights(x)
    diff = x[:, None] - x[None, :]
    np.fill_diagonal(diff, 1.0)
    full = (w[None, :] / w[:, None]) / diff
    np.fill_diagonal(full, 0.0)
    np.fill_diagonal(full, -full.sum(axis=1))
    return full[1:, :]


def lagrange_matrix(count: int, tau) -> np.ndarray:
    """Values at ``tau`` (k,) in [-1, 1] of the Lagrange basis of ``[-1, LG_1..LG_K]``.

    ``lagrange_matrix(K, tau) @ X_support`` is the state polynomial at ``tau``; linear in
    the support values, which is how extra separation points enter the NLP.

    Returns
    -------
    ndarray, shape (k, K+1); rows sum to one.
    """
    x = support_points(count)
    w = _barycentric_weights(x)
    t = np.atleast_1d(np.asarray(tau, dtype=float))
    diff = t[:, None] - x[None, :]
    exact = np.isclose(diff, 0.0, atol=1e-14)
    diff[exact] = 1.0
    L = w[None, :] / diff
    L /= L.sum(axis=1, keepdims=True)
    rows = exact.any(axis=1)
    L[rows] = exact[rows].astype(float)
    return L


def legendre_fit(x: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Legendre coefficients of the interpolant of ``values`` (k, d) at ``x`` (k,)."""
    V = legendre.legvander(x, x.size - 1)
    return np.linalg.solve(V, values)
