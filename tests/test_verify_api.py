"""Public API of jamcert.verify: validation, Proof fields, strength, Rump's constants."""

import dataclasses
from fractions import Fraction

import numpy as np
import pytest
import scipy.sparse as sp

from jamcert.verify import Proof, certified_lower_bound, prove_positive_definite
from jamcert.verify.proof import RumpSparse, prepare_interval_matrix
from jamcert.verify.rump import (
    ETA,
    UNIT_ROUNDOFF,
    backward_error_bound,
    gamma_up,
    shifted_diagonal,
)


def grid_stiffness(k, dim=2, shift=1.0):
    """Dim-D grid Laplacian + shift*I: lambda_min = shift + dim*(2 - 2cos(pi/(k+1)))."""
    T = sp.diags([-np.ones(k - 1), 2 * np.ones(k), -np.ones(k - 1)], [-1, 0, 1])
    eye = sp.eye(k)
    L = sp.kron(T, eye) + sp.kron(eye, T) if dim == 2 else None
    if dim == 3:
        L = sp.kron(sp.kron(T, eye), eye) + sp.kron(sp.kron(eye, T), eye) + sp.kron(sp.kron(eye, eye), T)
    lam = shift + dim * (2 - 2 * np.cos(np.pi / (k + 1)))
    return sp.csc_matrix(L + shift * sp.eye(L.shape[0])), lam


def test_gamma_and_error_bound_constants_against_fractions():
    u = Fraction(1, 2**53)
    for k in (1, 2, 10, 1000, 10**6):
        exact = k * u / (1 - k * u)
        assert Fraction(gamma_up(k)) >= exact
        assert Fraction(gamma_up(k)) <= exact * (1 + Fraction(1, 2**50))
    b = np.array([0.5, 1.0, 3.0])
    t = np.array([1, 2, 3], dtype=np.int64)
    got = Fraction(backward_error_bound(b, t))
    want = Fraction(0)
    for bj, tj in zip(b, t, strict=True):
        g = (tj + 2) * u / (1 - (tj + 2) * u)
        want += g / (1 - g) * Fraction(bj)
    want += 2 * 3 * (2 * 3 + 2 + 3) * Fraction(ETA)
    assert got >= want
    assert got <= want * (1 + Fraction(1, 2**40))
    assert backward_error_bound(np.array([-1.0]), np.array([1], dtype=np.int64)) == -1.0
    assert UNIT_ROUNDOFF == 2.0**-53


def test_shifted_diagonal_reports_exact_rounding_error():
    a = np.array([1.0, 1e16, 3.0])
    c = 0.1
    b = np.empty(3)
    err = shifted_diagonal(a, c, b)
    for aj, bj in zip(a, b, strict=True):
        assert abs(Fraction(aj) - Fraction(c) - Fraction(bj)) <= Fraction(err)


def test_cholmod_factor_reuse_regression():
    """cvxopt 1.3: numeric() on a factor that once succeeded stops raising for non-PD
    input -- the engine must use a fresh symbolic object every time."""
    rng = np.random.default_rng(0)
    X = rng.standard_normal((30, 30))
    A = X @ X.T / 30 + 0.1 * np.eye(30)
    A = 0.5 * (A + A.T)
    lam = np.linalg.eigvalsh(A)[0]
    eng = RumpSparse(*prepare_interval_matrix(sp.csc_matrix(A), None, "t", True)[:3])
    assert eng.run(0.5 * lam)[0]
    assert not eng.run(lam + 0.5)[0]
    assert not eng.run(2 * lam)[0]


@pytest.mark.parametrize("method", ["rump", "interval_cholesky", "both"])
def test_strength_on_well_conditioned_sparse(method):
    H, lam = grid_stiffness(60)  # n = 3600
    p = prove_positive_definite(H, method=method, margin=True)
    assert p.proved, p.message
    assert 0 < p.lower_bound <= lam
    assert p.lower_bound > 0.99 * lam
    assert p.n == 3600
    assert "total" in p.timings
    assert p.factorizations >= 2


def test_dense_and_sparse_paths_agree():
    H, lam = grid_stiffness(12)
    for m in ("rump", "interval_cholesky"):
        a = certified_lower_bound(H, method=m, rtol=1e-8, max_iter=80)
        b = certified_lower_bound(H.toarray(), method=m, rtol=1e-8, max_iter=80)
        assert a.proved and b.proved
        assert abs(a.lower_bound - b.lower_bound) < 1e-6 * lam
        assert a.lower_bound <= lam and b.lower_bound <= lam


def test_radius_is_accounted_for():
    H, lam = grid_stiffness(20, shift=0.01)
    R = abs(H) * 1e-3
    a = certified_lower_bound(H, method="rump")
    b = certified_lower_bound(H, R, method="rump")
    c = certified_lower_bound(H, R, method="interval_cholesky")
    # ||R||_2 <= ||R||_inf = 1e-3 * (4 + 0.01 + 4): the bound drops by about that much
    drop = 1e-3 * 8.01
    assert b.lower_bound <= a.lower_bound - 0.99 * drop
    assert c.proved and c.lower_bound <= lam
    # a radius large enough to contain a singular matrix: no proof
    big = abs(H) * 0.5
    assert not prove_positive_definite(H, big, method="rump").proved
    assert not prove_positive_definite(H, big, method="interval_cholesky").proved


def test_proof_is_frozen_dataclass():
    p = prove_positive_definite(np.eye(3))
    assert isinstance(p, Proof) and p.proved
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.proved = False
    names = {f.name for f in dataclasses.fields(Proof)}
    assert {"proved", "method", "lower_bound", "enclosure_width", "timings", "message"} <= names


@pytest.mark.parametrize(
    "H, R, kw, match",
    [
        (np.array([[1.0, 2.0], [2.1, 1.0]]), None, {}, "exactly symmetric"),
        (np.array([[1.0, np.nan], [np.nan, 1.0]]), None, {}, "non-finite"),
        (np.ones((2, 3)), None, {}, "square"),
        (np.eye(2), -np.eye(2), {}, "nonnegative"),
        (np.eye(2), np.eye(3), {}, "shape"),
        (np.eye(2), None, {"method": "eig"}, "method must be one of"),
        (np.eye(2), None, {"ordering": "metis"}, "ordering must be one of"),
    ],
)
def test_validation_names_argument_and_value(H, R, kw, match):
    with pytest.raises(ValueError, match=match):
        prove_positive_definite(H, R, **kw)


def test_not_pd_message_and_fields():
    p = prove_positive_definite(np.diag([1.0, -1.0]), method="interval_cholesky")
    assert not p.proved and p.failed_pivot == 1 and p.lower_bound is None
    assert "not proved" in p.message
    q = prove_positive_definite(np.diag([1.0, -1.0]), method="both")
    assert not q.proved and len(q.parts) == 2


@pytest.mark.slow
@pytest.mark.parametrize("method", ["rump", "interval_cholesky"])
def test_strength_n_1e5(method):
    H, lam = grid_stiffness(317, shift=0.1)  # n = 100489
    p = prove_positive_definite(H, method=method)
    assert p.proved, p.message


def test_compiled_kernels_match_their_python_source():
    """Guards against stale numba caches: cache=True only checks the defining file's
    timestamp, so an edit to _interval.py does not invalidate cached _rump kernels
    that inlined it (seen during development).  Compiled == interpreted here."""
    from jamcert.verify import interval as iv

    xs = [1.0, 0.1, 2.0**-52, 3.0, 1e-310, 7e300, -0.3]
    for x in xs:
        for y in xs:
            for f in (iv.add_down, iv.add_up, iv.mul_down, iv.mul_up, iv.div_down, iv.div_up):
                assert f(x, y) == f.py_func(x, y), (f, x, y)
    for k in (1, 2, 3, 100, 10**6):
        assert gamma_up(k) == gamma_up.py_func(k)
    b = np.array([0.5, 2.0, 1e3])
    t = np.array([1, 5, 9], dtype=np.int64)
    assert backward_error_bound(b, t) == backward_error_bound.py_func(b, t)


def test_rump_retry_when_the_a_priori_shift_is_too_small(monkeypatch):
    """With c below the error bound the first factorisation cannot certify; the single
    retry at the a-posteriori bound must then prove (and never claim more)."""
    from jamcert.verify import proof as _proof

    H, lam = grid_stiffness(15)
    monkeypatch.setattr(_proof, "RUMP_SHIFT_FACTOR", 0.25)
    for sparse in (False, True):
        p = prove_positive_definite(H, method="rump", sparse=sparse)
        assert p.proved and 0 < p.lower_bound <= lam
    monkeypatch.setattr(_proof, "RUMP_SHIFT_FACTOR", 0.0)
    p = prove_positive_definite(H, method="rump")
    assert p.proved and 0 < p.lower_bound <= lam


@pytest.mark.parametrize("ordering", ["amd", "rcm", "natural"])
def test_sparse_interval_cholesky_orderings(ordering):
    H, lam = grid_stiffness(10)
    p = certified_lower_bound(H, method="interval_cholesky", ordering=ordering)
    assert p.proved and 0.99 * lam < p.lower_bound <= lam
    assert not prove_positive_definite(
        H - 1.01 * lam * sp.eye(100), method="interval_cholesky", ordering=ordering
    ).proved
