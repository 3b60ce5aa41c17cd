r"""The weighted Gram matrix :math:`A^T \mathrm{diag}(w) A` of a sparse A, for many w.

An interior-point QP (:mod:`bcbs_ros.core.qp`) forms :math:`A^T \Sigma A` once per
iteration with the same A and a new diagonal :math:`\Sigma`. A sparse-sparse product
finds the pattern of the result again every time and adds one product per entry pair. The
rows of the cooperative NLP's Jacobian come in few patterns (a path row of UAV i covers T
and UAV i's columns, a separation row of the pair (i, j) T and both UAVs'), each shared by
tens of rows, and the result is small and dense (n x n, n a few hundred). So the rows
are grouped once by their columns and cut into chunks of ``CHUNK_ROWS`` rows of one
pattern (zero-padded); each call is then a batched dense product per chunk,

.. math::

    A^T \mathrm{diag}(w) A = \sum_{\text{chunks } c} E_c^T \, V_c^T \mathrm{diag}(w_c) V_c \, E_c,

with :math:`V_c` (CHUNK_ROWS, width) the chunk's values and :math:`E_c` its columns,
scattered into the dense result in one ``bincount``.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .errors import InvalidInputError

#: Rows per chunk: fewer make more, smaller products; more waste padding on patterns
#: shared by few rows.
CHUNK_ROWS = 32


class WeightedGram:
    """:meth:`__call__` (w) = ``A.T @ diag(w) @ A`` as a dense (n, n) array.

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray (m, n).
    """

    def __init__(self, A):
        A = sp.csr_matrix(A, copy=True)
        A.sum_duplicates()  # also sorts each row's columns: equal patterns compare equal
        self.m, self.n = A.shape
        self._parts = []  # (values (chunks, CHUNK_ROWS, width), row of each slot, flat targets)
        widths = np.diff(A.indptr)
        for width in np.unique(widths[widths > 0]):
            rows = np.flatnonzero(widths == width)
            slots = A.indptr[rows][:, None] + np.arange(width)
            self._parts.append(_chunks(rows, A.indices[slots], A.data[slots], self.m, self.n))

    def __call__(self, w) -> np.ndarray:
        """``A.T @ diag(w) @ A``, dense (n, n), for row weights w (m,)."""
        w = np.asarray(w, dtype=float)
        if w.shape != (self.m,):
            # A longer w would be read silently: its entry m is where the padding looks.
            raise InvalidInputError("w", w.shape, f"must be one weight per row of A, shape ({self.m},)")
        w_ext = np.append(w, 0.0)  # padding slots point at the 0
        out = np.zeros(self.n * self.n)
        for values, row, target in self._parts:
            weighted = values * w_ext[row][:, :, None]
            out += np.bincount(target, np.matmul(values.transpose(0, 2, 1), weighted).ravel(),
                               minlength=out.size)
        return out.reshape(self.n, self.n)


def _chunks(rows, cols, vals, m: int, n: int):
    """The chunks of rows of one width: ``rows`` (k,), their columns and values (k, width),
    grouped by column pattern and cut into CHUNK_ROWS-row pieces; padding rows are row m."""
    width = cols.shape[1]
    group, start, count, order = _groups(_pattern_hash(cols))
    ordered = cols[order]
    if not np.array_equal(ordered, np.repeat(ordered[start], count, axis=0)):
        # Two patterns share a hash (wildly unlikely): group them exactly, more slowly.
        group, start, count, order = _groups(np.unique(cols, axis=0, return_inverse=True)[1].ravel())
    rows, cols, vals = rows[order], cols[order], vals[order]
    n_chunks = (count + CHUNK_ROWS - 1) // CHUNK_ROWS
    first_chunk = np.cumsum(n_chunks) - n_chunks
    within = np.arange(group.size) - np.repeat(start, count)
    chunk = np.repeat(first_chunk, count) + within // CHUNK_ROWS
    slot = within % CHUNK_ROWS
    row = np.full((int(n_chunks.sum()), CHUNK_ROWS), m, dtype=np.int64)
    row[chunk, slot] = rows
    values = np.zeros((row.shape[0], CHUNK_ROWS, width))
    values[chunk, slot] = vals
    pattern = np.repeat(cols[start], n_chunks, axis=0)  # (chunks, width)
    pattern = pattern.astype(np.int64)  # CSR indices may be int32: n * n must not overflow
    target = (pattern[:, :, None] * n + pattern[:, None, :]).ravel()
    return values, row, target


def _pattern_hash(cols: np.ndarray) -> np.ndarray:
    """A random linear hash (wrapping int64 arithmetic) of each row of ``cols`` (k, width)."""
    weights = np.random.default_rng(0).integers(1, 2**62, size=cols.shape[1], dtype=np.int64)
    with np.errstate(over="ignore"):
        return (cols * weights).sum(axis=1)


def _groups(key: np.ndarray):
    """(group of each sorted row, first sorted row of each group, rows per group, the
    stable order that sorts the rows by group) for the keys (k,)."""
    group = np.unique(key, return_inverse=True)[1].ravel()
    order = np.argsort(group, kind="stable")
    group = group[order]
    start = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    return group, start, np.diff(np.r_[start, group.size]), order
