"""Sparse symbolic Cholesky (elimination tree, patterns of L) against a naive reference.

A missed fill entry would make the sparse interval Cholesky skip updates, so the
pattern is checked against the nonzeros of a dense floating-point Cholesky of a
matrix with generic values (no accidental cancellation) on the same pattern.
"""

import numpy as np
import pytest
import scipy.sparse as sp

from jamcert.verify.cholesky import symbolic


def naive_pattern(S):
    """Pattern of L by dense symbolic elimination on booleans (the textbook rule)."""
    n = S.shape[0]
    P = S.toarray() != 0
    P |= np.eye(n, dtype=bool)
    L = np.zeros((n, n), dtype=bool)
    for j in range(n):
        L[j:, j] = P[j:, j]
        rows = np.flatnonzero(P[j + 1 :, j]) + j + 1
        # eliminating j connects all its later neighbours
        P[np.ix_(rows, rows)] = True
    return L


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("n, density", [(12, 0.2), (40, 0.08), (90, 0.03)])
def test_symbolic_pattern_matches_naive_elimination(seed, n, density):
    rng = np.random.default_rng(seed)
    R = sp.random(n, n, density=density, random_state=rng)
    S = sp.csc_matrix(R + R.T + sp.eye(n))
    up = sp.triu(S, k=1, format="csc")
    up.sort_indices()
    sym = symbolic(up.indptr, up.indices, n)
    want = naive_pattern(S)
    got = np.zeros((n, n), dtype=bool)
    cptr, cidx = sym["cptr"], sym["cidx"]
    for j in range(n):
        col = cidx[cptr[j] : cptr[j + 1]]
        assert col[0] == j and np.all(np.diff(col) > 0)  # diagonal first, sorted
        got[col, j] = True
    assert np.array_equal(got, want)
    assert np.array_equal(sym["row_counts"], want.sum(axis=1))
    # and it contains the numerical fill of a generic SPD matrix with this pattern
    M = S.toarray() != 0
    V = np.where(M, rng.uniform(0.1, 1.0, (n, n)), 0.0)
    V = V + V.T + 2 * n * np.eye(n)
    Lnum = np.linalg.cholesky(V)
    assert np.all(got[np.abs(Lnum) > 0])
