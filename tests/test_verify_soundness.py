"""Soundness: neither rigorous method ever proves an indefinite or singular matrix PD.

Every matrix here is a floating-point matrix whose definiteness is known exactly:
built from dyadic rationals so that it is exactly representable, or decided by
exact rational LDL^T (fractions.Fraction) of the float entries themselves.
"""

from fractions import Fraction

import flint
import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from jamcert.verify import certified_lower_bound, prove_positive_definite
from jamcert.verify.cholesky import dense_interval_cholesky
from jamcert.verify.interval import midrad_to_lohi
from jamcert.verify.proof import IntervalCholeskySparse, RumpDense, RumpSparse, prepare_interval_matrix

DET = settings(derandomize=True, max_examples=40, deadline=None)
METHODS = ("rump", "interval_cholesky")


def exact_ldl_pivots(M):
    """Exact pivots d_j of the LDL^T of the rational matrix M (no pivoting).

    Returns the list of pivots up to and including the first nonpositive one.
    """
    n = len(M)
    A = [[Fraction(x) for x in row] for row in M]
    piv = []
    for j in range(n):
        d = A[j][j]
        piv.append(d)
        if d <= 0:
            return piv
        for i in range(j + 1, n):
            f = A[i][j] / d
            for k in range(j + 1, n):
                A[i][k] -= f * A[j][k]
    return piv


def exactly_pd(M):
    piv = exact_ldl_pivots(M)
    return len(piv) == len(M) and all(d > 0 for d in piv)


def assert_not_proved(M, rad=None):
    for m in METHODS:
        for sparse in (False, True):
            Mi = sp.csc_matrix(M) if sparse else M
            Ri = None if rad is None else (sp.csc_matrix(rad) if sparse else rad)
            p = prove_positive_definite(Mi, Ri, method=m)
            assert not p.proved, (m, sparse, p.message)
            q = certified_lower_bound(Mi, Ri, method=m, max_iter=8)
            assert not q.proved and q.lower_bound is None


def ldl_dyadic(n, rng, tiny_pivot, at, check=True):
    """A = L D L^T with small integer L and dyadic D: exactly representable."""
    L = np.tril(rng.integers(-2, 3, size=(n, n)), -1) + np.eye(n, dtype=int)
    d = [Fraction(int(x)) for x in rng.integers(1, 4, size=n)]
    d[at] = Fraction(tiny_pivot)
    A = [
        [sum(Fraction(int(L[i, k])) * d[k] * int(L[j, k]) for k in range(n)) for j in range(n)]
        for i in range(n)
    ]
    Af = np.array([[float(x) for x in row] for row in A])
    exact = all(Fraction(Af[i, j]) == A[i][j] for i in range(n) for j in range(n))
    if check:
        assert exact
    return Af if exact else None


@DET
@given(st.integers(3, 12), st.integers(0, 2**32 - 1), st.integers(20, 45), st.data())
def test_ldl_with_one_tiny_negative_pivot_is_never_proved(n, seed, e, data):
    rng = np.random.default_rng(seed)
    at = data.draw(st.integers(0, n - 1))
    A = ldl_dyadic(n, rng, -(2.0**-e), at)
    assert not exactly_pd(A)
    assert_not_proved(A)


@DET
@given(st.integers(3, 12), st.integers(0, 2**32 - 1), st.data())
def test_ldl_with_zero_pivot_singular_is_never_proved(n, seed, data):
    rng = np.random.default_rng(seed)
    A = ldl_dyadic(n, rng, 0.0, data.draw(st.integers(0, n - 1)))
    assert_not_proved(A)


def graph_laplacian(n, rng, p=0.3):
    W = np.triu((rng.random((n, n)) < p).astype(float), 1)
    for i in range(n - 1):  # a path keeps it connected
        W[i, i + 1] = 1.0
    W = W + W.T
    return np.diag(W.sum(1)) - W


@pytest.mark.parametrize("n", [5, 30, 120])
@pytest.mark.parametrize("eps_exp", [10, 30, 50])
def test_nearly_singular_laplacian(n, eps_exp):
    """lambda_min(L + eps I) = eps exactly (connected graph): sign of eps decides."""
    rng = np.random.default_rng(n + eps_exp)
    L = graph_laplacian(n, rng)
    eps = 2.0**-eps_exp
    assert_not_proved(L - eps * np.eye(n))
    assert_not_proved(L)  # PSD and singular
    # interval containing a singular matrix: [L + eps I +- eps] contains L
    assert_not_proved(L + eps * np.eye(n), np.full((n, n), eps) * (L != 0) + eps * np.eye(n))
    # PD side: whatever is certified must not exceed eps
    for m in METHODS:
        q = certified_lower_bound(L + eps * np.eye(n), method=m, max_iter=20)
        if q.proved and q.lower_bound is not None:
            assert 0 < q.lower_bound <= eps, (m, q.lower_bound, eps)
        # strength: a margin of 2^-10 of a unit-scale Laplacian is certified
        if eps_exp == 10:
            assert q.proved and q.lower_bound > 0.9 * eps, (m, q.lower_bound)


def test_psd_rank_deficient_gram_matrix():
    rng = np.random.default_rng(3)
    B = rng.integers(-3, 4, size=(20, 12)).astype(float)
    G = B @ B.T  # integer entries, exact; rank <= 12 < 20
    assert_not_proved(G)


@pytest.mark.parametrize("n", [6, 10, 14])
def test_float_hilbert_matrix_agrees_with_exact_decision(n):
    """The float Hilbert matrix: if a method proves it PD, exact LDL^T agrees."""
    H = np.array([[1.0 / (i + j + 1) for j in range(n)] for i in range(n)])
    truth = exactly_pd(H)
    for m in METHODS:
        p = prove_positive_definite(H, method=m)
        if p.proved:
            assert truth
    # shifted so that it is indefinite by a margin below the smallest eigenvalue size
    # (the shift only needs to be roughly right: exact LDL^T decides the truth)
    lam_min = np.linalg.eigvalsh(H)[0]
    Hs = H - 2.0 * abs(lam_min) * np.eye(n) - 2.0**-40 * np.eye(n)
    if not exactly_pd(Hs):
        assert_not_proved(Hs)


def test_certified_lower_bound_below_high_precision_eigenvalue():
    """sigma <= lambda_min computed by mpmath at 50 digits, for random SPD matrices."""
    import mpmath

    mpmath.mp.dps = 50
    rng = np.random.default_rng(11)
    for n in (4, 9, 16):
        X = rng.standard_normal((n, n))
        A = X @ X.T / n + 1e-3 * np.eye(n)
        A = 0.5 * (A + A.T)
        E = mpmath.eigsy(mpmath.matrix(A.tolist()), eigvals_only=True)
        lam = min(E)
        for m in METHODS:
            q = certified_lower_bound(A, method=m, rtol=1e-6, max_iter=60)
            assert q.proved
            assert mpmath.mpf(q.lower_bound) <= lam
            assert q.lower_bound > 0.99 * float(lam)  # and it is close (strength)


@pytest.mark.parametrize("n", [5, 12])
def test_interval_cholesky_pivots_contain_exact_pivots(n):
    rng = np.random.default_rng(n)
    X = rng.standard_normal((n, n))
    A = X @ X.T + n * np.eye(n)
    A = 0.5 * (A + A.T)
    rad = np.abs(A) * 2.0**-30
    lo = np.empty(n * n)
    hi = np.empty(n * n)
    midrad_to_lohi(A.ravel(), rad.ravel(), lo, hi)
    lo, hi = lo.reshape(n, n), hi.reshape(n, n)
    status, idx, _, _, dlo, dhi = dense_interval_cholesky(lo, hi)
    assert status == 0
    # the midpoint, both corners and random symmetric members of the interval matrix
    members = [A, lo, hi]
    for _ in range(5):
        t = rng.integers(0, 2, size=(n, n))
        t = np.triu(t) + np.triu(t, 1).T
        members.append(np.where(t == 1, lo, hi))
    for M in members:
        piv = exact_ldl_pivots(M)
        assert len(piv) == n
        for j in range(n):
            assert Fraction(dlo[j]) <= piv[j] <= Fraction(dhi[j]), (j, dlo[j], piv[j], dhi[j])


def test_sparse_interval_cholesky_pivots_contain_exact_pivots():
    rng = np.random.default_rng(5)
    n = 25
    L = graph_laplacian(n, rng, p=0.15) + 0.5 * np.eye(n)
    mid, rad, n, _ = prepare_interval_matrix(sp.csc_matrix(L), None, "t", True)
    eng = IntervalCholeskySparse(mid, rad, n)
    status, idx, dlo, dhi = eng.run(0.0)
    assert status == 0
    P = eng.perm
    piv = exact_ldl_pivots(L[np.ix_(P, P)])
    for j in range(n):
        assert Fraction(dlo[j]) <= piv[j] <= Fraction(dhi[j])
    # pivots of the shifted interval matrix contain those of L - sigma I
    sigma = 0.25
    status, idx, dlo, dhi = eng.run(sigma)
    piv = exact_ldl_pivots((L - sigma * np.eye(n))[np.ix_(P, P)])
    assert status == 0
    for j in range(n):
        assert Fraction(dlo[j]) <= piv[j] <= Fraction(dhi[j])


def test_flint_arb_oracle_agrees_on_determinant_sign():
    """Cross-check the exact oracle with python-flint's arb balls (det = prod pivots)."""
    rng = np.random.default_rng(2)
    A = ldl_dyadic(8, rng, 2.0**-30, 3)
    piv = exact_ldl_pivots(A)
    det_exact = np.prod([float(x) for x in piv])
    det = flint.arb_mat(A.tolist()).det()
    assert det.contains(flint.arb(det_exact)) or abs(float(det.mid()) - det_exact) < 1e-6
    assert float(det.mid()) > 0


def _fooling_matrices():
    """Exactly indefinite dyadic matrices on which plain float Cholesky succeeds."""
    import scipy.linalg.lapack as lapack

    found = []
    for seed in range(400):
        rng = np.random.default_rng(seed)
        n = 8 + seed % 9
        A = ldl_dyadic(n, rng, -(2.0 ** -(40 + seed % 8)), n - 1, check=False)
        if A is None:
            continue
        _, info = lapack.dpotrf(A.copy(order="F"), lower=1)
        if info == 0:
            found.append(A)
        if len(found) == 6:
            break
    return found


def test_rigorous_methods_are_not_fooled_where_float_cholesky_is():
    """Float Cholesky 'succeeds' on these indefinite matrices; the proofs must not."""
    mats = _fooling_matrices()
    assert len(mats) >= 3, "test has no teeth: no fooling matrix found"
    for A in mats:
        assert not exactly_pd(A)
        assert_not_proved(A)
        n = A.shape[0]
        # Rump's a-posteriori bound at a tiny shift: the factorisation succeeds, the
        # certified sigma must still be negative (the error term is subtracted).
        for eng in (
            RumpDense(A, np.zeros((n, n)), n),
            RumpSparse(*prepare_interval_matrix(sp.csc_matrix(A), None, "t", True)[:3]),
        ):
            ok, sigma = eng.run(2.0**-70)
            if ok:
                assert sigma < 0


@settings(derandomize=True, max_examples=60, deadline=None)
@given(st.integers(2, 8), st.integers(0, 2**32 - 1), st.integers(-40, 40), st.integers(0, 3))
def test_proved_interval_matrices_have_only_pd_members(n, seed, shift_num, rad_exp):
    """Whenever a method proves [M +- R] PD, exact LDL^T of members agrees."""
    rng = np.random.default_rng(seed)
    X = rng.integers(-3, 4, size=(n, n)).astype(float)
    M = X @ X.T
    lam = np.linalg.eigvalsh(M)[0]
    # shift to lambda_min close to zero on either side (dyadic, exact)
    M = M - np.round(lam * 64) / 64 * np.eye(n) + shift_num * 2.0**-12 * np.eye(n)
    R = np.zeros((n, n)) if rad_exp == 0 else np.abs(M) * 2.0 ** (-10 * rad_exp)
    members = [M, M - R, M + R]
    for _ in range(3):
        s = rng.choice([-1.0, 1.0], size=(n, n))
        s = np.triu(s) + np.triu(s, 1).T
        members.append(M + s * R)
    truth = all(exactly_pd(A) for A in members)
    for m in METHODS:
        p = prove_positive_definite(M, R, method=m)
        if p.proved:
            assert truth, (m, p.message)
            assert p.lower_bound is None or p.lower_bound > 0


@pytest.mark.parametrize("scale_exp", [-1000, -1040, -1060, 900])
def test_extreme_scaling_underflow_and_overflow_range(scale_exp):
    """Matrices scaled into the subnormal range (products underflow) or near overflow:
    exactly indefinite ones are never proved; PD ones get sigma <= exact lambda_min."""
    rng = np.random.default_rng(abs(scale_exp))
    s = 2.0**scale_exp
    n = 6
    for tiny in (-(2.0**-6), 2.0**-6):
        A = ldl_dyadic(n, rng, tiny, n - 1)
        As = A * s  # exact: a power-of-two scaling of small dyadic entries
        assert np.all(As / s == A)
        if tiny < 0:
            assert_not_proved(As)
        else:
            lam = np.linalg.eigvalsh(A)[0]  # float lambda_min of the unscaled matrix
            for m in METHODS:
                q = certified_lower_bound(As, method=m, max_iter=40)
                if q.proved and q.lower_bound is not None:
                    # a certified bound may not exceed lambda_min (1% slack for the
                    # float eigenvalue of the unscaled matrix), and is positive
                    assert 0 < q.lower_bound <= 1.01 * lam * s
