"""WeightedGram against the dense product A^T diag(w) A it stands for."""
import numpy as np
import pytest
import scipy.sparse as sp

from bcbs_ros.core import weighted_gram
from bcbs_ros.core.errors import InvalidInputError
from bcbs_ros.core.weighted_gram import CHUNK_ROWS, WeightedGram


def _patterned_matrix(rng, n=40, patterns=12):
    """A sparse (m, n) matrix whose rows repeat a few column patterns of different widths,
    some more than CHUNK_ROWS times, plus empty rows; CSR with unsorted columns."""
    rows, cols, vals = [], [], []
    r = 0
    for p in range(patterns):
        pattern = rng.choice(n, size=rng.integers(1, 12), replace=False)
        for _ in range(int(rng.integers(1, 3 * CHUNK_ROWS))):
            rows += [r] * pattern.size
            cols += list(pattern)
            vals += list(rng.normal(size=pattern.size))
            r += 1
        r += int(p % 3 == 0)  # an empty row now and then
    A = sp.coo_matrix((vals, (rows, cols)), shape=(r, n)).tocsr()
    # Shuffle the rows (patterns interleaved) and each row's stored column order.
    A = A[rng.permutation(r)]
    for i in range(r):
        lo, hi = A.indptr[i], A.indptr[i + 1]
        perm = lo + rng.permutation(hi - lo)
        A.indices[lo:hi], A.data[lo:hi] = A.indices[perm].copy(), A.data[perm].copy()
    A.has_sorted_indices = False
    return A


def test_weighted_gram_equals_the_dense_product_for_several_weights():
    rng = np.random.default_rng(7)
    A = _patterned_matrix(rng)
    gram = WeightedGram(A)
    dense = A.toarray()
    for _ in range(3):
        w = rng.uniform(0.0, 5.0, size=A.shape[0])
        np.testing.assert_allclose(gram(w), dense.T @ (w[:, None] * dense), rtol=1e-12, atol=1e-12)


def test_weighted_gram_sums_duplicate_entries_like_the_sparse_matrix():
    A = sp.csr_matrix((np.array([1.0, 2.0, 3.0]), np.array([1, 1, 0]), np.array([0, 3])), shape=(1, 2))
    dense = A.toarray()  # row (3, 3): the two entries of column 1 summed
    np.testing.assert_allclose(WeightedGram(A)(np.array([2.0])), 2.0 * dense.T @ dense)


def test_weighted_gram_of_no_rows_is_zero():
    assert np.array_equal(WeightedGram(sp.csr_matrix((0, 4)))(np.zeros(0)), np.zeros((4, 4)))


def test_rows_whose_hashes_collide_are_grouped_exactly(monkeypatch):
    # Every pattern hashed to 0: the check must notice and group them by their columns.
    monkeypatch.setattr(weighted_gram, "_pattern_hash", lambda cols: np.zeros(cols.shape[0], dtype=np.int64))
    rng = np.random.default_rng(3)
    A = _patterned_matrix(rng, patterns=6)
    w = rng.uniform(0.5, 2.0, size=A.shape[0])
    dense = A.toarray()
    np.testing.assert_allclose(WeightedGram(A)(w), dense.T @ (w[:, None] * dense), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("from_dia", [True, False])
def test_weighted_gram_of_a_diagonal_matrix_is_the_weighted_squares(from_dia):
    d = np.arange(1.0, 6.0)
    A = sp.diags(d) if from_dia else sp.csr_matrix(np.diag(d))
    w = np.linspace(0.5, 2.5, 5)
    np.testing.assert_allclose(WeightedGram(A)(w), np.diag(w * d**2))


@pytest.mark.parametrize("size", [3, 5])
def test_weights_of_the_wrong_length_are_refused_naming_w(size):
    # One weight short or one too many (the extra one is where the padding rows look).
    gram = WeightedGram(sp.csr_matrix(np.ones((4, 2))))
    with pytest.raises(InvalidInputError, match=r"w = \(%d,\)" % size):
        gram(np.ones(size))
