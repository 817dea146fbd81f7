"""Sparse symmetric solves (jamcert.rigidity.ldl): the two LDLᵀ attempts and the singular
verdict, against dense LAPACK."""

import numpy as np
import pytest
import scipy.sparse as sp

import jamcert.rigidity.ldl as ldl
from jamcert.rigidity.ldl import backward_error, solve_symmetric
from jamcert.tolerances import LDL_BACKWARD_RTOL


def _kkt(rng, n=40, m=30, singular=False):
    """[[H, 0, A], [0, 0, cᵀ], [Aᵀ, c, −εI]]: the snap's KKT shape, with the zero diagonal
    of the size row that stops the unpivoted LDLᵀ (H indefinite)."""
    H = sp.random(n, n, density=0.1, random_state=rng)
    H = H + H.T - 0.5 * sp.identity(n)
    A = sp.random(n, m, density=0.15, random_state=rng) + sp.eye(n, m)
    c = rng.uniform(-2.2, -1.8, m)
    if singular:  # two equal contact columns: a zero-energy direction of the system
        A = sp.hstack([A[:, :-1], A[:, :1]])
        c[-1] = c[0]
    cc = sp.csc_matrix(c[None, :])
    K = sp.bmat([[H, None, A], [None, sp.csc_matrix((1, 1)), cc],
                 [A.T, cc.T, -0.0 * sp.identity(m)]], format="csc")
    return K


def test_zero_pivot_is_solved_by_the_regularised_ldl(monkeypatch):
    rng = np.random.default_rng(3)
    K = _kkt(rng)
    b = rng.standard_normal(K.shape[0])
    qdldl = pytest.importorskip("qdldl")
    with pytest.raises((ValueError, RuntimeError)):  # the plain factorisation meets the pivot
        qdldl.Solver(sp.triu(K, format="csc"))
    calls = []
    monkeypatch.setattr(ldl.spla, "splu", lambda *a, **k: calls.append(1) / 0)
    x = solve_symmetric(K, b)
    assert not calls  # no pivoted LU was needed
    assert backward_error(K, x, b) <= LDL_BACKWARD_RTOL
    ref = np.linalg.solve(K.toarray(), b)
    assert np.allclose(x, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


def test_a_singular_system_above_the_pivoted_size_is_reported(monkeypatch):
    rng = np.random.default_rng(4)
    K = _kkt(rng, singular=True)
    assert np.linalg.matrix_rank(K.toarray()) < K.shape[0]
    b = rng.standard_normal(K.shape[0])
    monkeypatch.setattr(ldl, "LDL_PIVOTED_MAX_N", K.shape[0] - 1)
    with pytest.raises(RuntimeError, match="numerically singular"):
        solve_symmetric(K, b)


def test_a_small_singular_system_goes_to_superlu(monkeypatch):
    rng = np.random.default_rng(4)
    K = _kkt(rng, singular=True)
    b = rng.standard_normal(K.shape[0])
    calls = []
    real = ldl.spla.splu
    monkeypatch.setattr(ldl.spla, "splu", lambda M: calls.append(1) or real(M))
    try:
        solve_symmetric(K, b)
    except RuntimeError:  # SuperLU's "exactly singular"
        pass
    assert calls


def test_a_quasi_definite_system_takes_the_plain_ldl(monkeypatch):
    rng = np.random.default_rng(5)
    J = sp.random(30, 50, density=0.1, random_state=rng) + sp.eye(30, 50)
    K = sp.bmat([[sp.identity(50), J.T], [J, -1e-3 * sp.identity(30)]], format="csc")
    b = rng.standard_normal(80)
    factorisations = []
    real = ldl._ldl
    monkeypatch.setattr(ldl, "_ldl", lambda M: factorisations.append(1) or real(M))
    x = solve_symmetric(K, b)
    assert len(factorisations) == 1
    assert np.allclose(x, np.linalg.solve(K.toarray(), b), rtol=1e-10, atol=1e-12)
