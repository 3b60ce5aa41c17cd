"""The working set's Jacobian as a sparse matrix, assembled from the rows' block structure.

With one degree n for every axis of every UAV (``CooperativeNlp.uniform_degree``) a path
row depends on T and on its UAV's 3 (n - 3) free control points only, and a separation
row on T and on the two UAVs' points (the second UAV's block is the first's negative):
every row has a fixed number of non-zeros, so the CSR index arrays follow from the
selection alone. The values are the dense Jacobian's (:meth:`CooperativeNlp.jacobian`),
from the same block products. Rows against committed flights and no-fly-zone rows, few
and of another structure, and problems with mixed degrees, go through the dense
assembly and are converted.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .nlp import CooperativeNlp, Selection


def sparse_jacobian(nlp: CooperativeNlp, x: np.ndarray, sel: Selection) -> sp.csr_matrix:
    """d rows / dx of the selected rows at x, CSR (sel.size, nlp.n_vars), rows in the
    order of :meth:`CooperativeNlp.rows`."""
    if nlp.uniform_degree is None:
        return sp.csr_matrix(nlp.jacobian(x, sel))
    T = nlp.T_of(x)
    parts = []
    if sel.n_path:
        col0, gu, gw = nlp.path_row_gradients(x, sel)
        block = nlp.path_block(gu, gw, sel.path_node, T)
        cols = np.hstack((np.zeros((sel.n_path, 1), dtype=np.int64), nlp.uav_cols[sel.path_uav]))
        parts.append(_fixed_width_csr(np.hstack((col0[:, None], block)), cols, nlp.n_vars))
    if sel.n_sep:
        i, j = nlp.pairs[sel.pair, 0], nlp.pairs[sel.pair, 1]
        block = nlp.sep_block(x, sel)
        col0 = nlp.sep_T_column(x, sel)
        cols = np.hstack((np.zeros((sel.n_sep, 1), dtype=np.int64), nlp.uav_cols[i], nlp.uav_cols[j]))
        parts.append(_fixed_width_csr(np.hstack((col0[:, None], block, -block)), cols, nlp.n_vars))
    if sel.n_obs or sel.n_zone:
        rest = Selection(nlp, (), (), sel.obs_index, sel.zone_index)
        parts.append(sp.csr_matrix(nlp.jacobian(x, rest)))
    if not parts:
        return sp.csr_matrix((0, nlp.n_vars))
    return sp.vstack(parts, format="csr")


def _fixed_width_csr(values: np.ndarray, cols: np.ndarray, n_cols: int) -> sp.csr_matrix:
    """CSR of rows with the same number of entries: ``values`` and column indices
    ``cols``, both (rows, width); a row's columns are distinct."""
    rows, width = values.shape
    indptr = np.arange(0, rows * width + 1, width, dtype=np.int64)
    return sp.csr_matrix((values.reshape(-1), cols.reshape(-1), indptr), shape=(rows, n_cols))
