"""Null spaces of A, the gap rule, and the H_k shift-invert route."""

import numpy as np
import pytest
import scipy.sparse as sp

from jamcert import certify
from jamcert.rigidity.spectral import (
    ldl_inertia,
    null_spaces,
    numerical_rank,
    smallest_eigs_shift_invert,
    sparse_self_stresses,
)
from jamcert.scenes import scene


@pytest.mark.parametrize("s, rtol, rank", [
    ([1.0, 0.5, 1e-16], None, 2),                # exact zero
    ([1.0, 0.5, 1e-2, 1e-7], None, 3),           # MD-like approximate stress: gap 1e5 below 1e-3
    ([1.0, 0.5, 1e-2, 1e-4], None, 4),           # drop of 100 only: no gap, full rank
    ([1.0, 0.5, 1e-5, 1e-12], None, 3),          # the largest drop wins
    ([1.0, 0.5, 1e-2, 1e-7], 1e-9, 4),           # a fixed threshold disables the gap rule
    ([1.0, 1e-2], None, 2),                      # above AUTO_MAX_RTOL: never zero
])
def test_numerical_rank(s, rtol, rank):
    assert numerical_rank(np.array(s), rtol)[0] == rank


def test_null_spaces_random_low_rank():
    rng = np.random.default_rng(0)
    A = rng.normal(size=(30, 8)) @ rng.normal(size=(8, 20))  # rank 8
    ns = null_spaces(sp.csc_matrix(A))
    assert ns.n_stresses == 12 and ns.n_floppy == 22
    assert np.abs(A @ ns.S).max() < 1e-12 and np.abs(A.T @ ns.V).max() < 1e-12
    assert ns.gap > 1e10


def test_sparse_self_stresses_match_dense():
    rng = np.random.default_rng(1)
    A = sp.random(600, 500, density=0.01, random_state=rng, format="csc")
    A = sp.hstack([A, A[:, :3] + A[:, 3:6]]).tocsc()  # three exact self-stresses
    spec = sparse_self_stresses(A)
    dense = null_spaces(A)
    assert spec.S.shape[1] == dense.n_stresses
    # same subspace: projections agree
    P1 = spec.S @ np.linalg.pinv(spec.S)
    P2 = dense.S @ dense.S.T
    assert np.abs(P1 - P2).max() < 1e-6


def test_ldl_inertia_counts_negative_eigenvalues():
    rng = np.random.default_rng(2)
    Q = np.linalg.qr(rng.normal(size=(50, 50)))[0]
    w = np.r_[-3.0, -0.5, np.linspace(0.1, 4, 48)]
    M = sp.csc_matrix(Q @ np.diag(w) @ Q.T)
    assert ldl_inertia(M, 0.0) == 2
    assert ldl_inertia(M, -1.0) == 1
    assert ldl_inertia(M, 5.0) == 50


def test_shift_invert_large_matches_dense():
    n = 900
    main = 2.0 + np.arange(n) / n
    M = sp.diags([main, -0.5 * np.ones(n - 1), -0.5 * np.ones(n - 1)], [0, -1, 1], format="csc")
    w, _ = smallest_eigs_shift_invert(M, k=3, shift=-1.0)
    ref = np.linalg.eigvalsh(M.toarray())[:3]
    assert np.allclose(w, ref, rtol=1e-9, atol=1e-12)


def test_near_jammed_fig5_with_gaps_is_jammed_by_gap_rule():
    """Shrink the mobile ellipse by 1e-7: gaps of ~1e-7, an approximate self-stress."""
    p = scene("fig5")
    mob = np.flatnonzero(~p.frozen)
    semi = p.semiaxes.copy()
    semi[mob] *= 1 - 1e-7
    q = p.replace(semiaxes=semi, contacts=None)
    strict = certify(q)  # default contact_tol: the contacts are open, nothing touches
    assert strict.verdict == "not_jammed"
    cert = certify(q, contact_tol=1e-5)
    assert cert.verdict == "jammed" and cert.order == 2, cert.reason
    assert 0 < cert.checks["null_spaces"]["zero_rtol"] < 1e-5
