"""Rigorous positive-definiteness proofs of interval matrices (re-exported by
:mod:`jamcert.verify`).

The claim "jammed at second order" rests on H_k = k A A^T - H(f) being positive
definite (Donev et al. 2007, Sections VI.B and VIII.B, where k = 10^6 was used and
the proof was Rump's test [36]).  The functions here prove positive definiteness of
*every* symmetric matrix in an interval matrix [H_mid - H_rad, H_mid + H_rad] and
give certified lower bounds on its smallest eigenvalue.

Layers: :func:`prepare_interval_matrix` checks and lays out [H_mid ± H_rad]; one
*engine* per method and storage factors it at a given shift (:class:`RumpDense`,
:class:`RumpSparse`, :class:`IntervalCholeskyDense`, :class:`IntervalCholeskySparse`;
each is built as ``Engine(mid, rad, n)`` from what :func:`prepare_interval_matrix`
returns, dense or sparse to match);
:func:`prove_positive_definite` and :func:`certified_lower_bound` drive the engines.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg.lapack as lapack
import scipy.sparse as sp

from ..tolerances import (
    BISECTION_GEOMETRIC_FLOOR,
    BISECTION_GEOMETRIC_RATIO,
    BISECTION_MAX_ITER,
    BISECTION_RTOL,
    RUMP_ESTIMATE_FACTOR,
    RUMP_RETRY_MARGIN,
    RUMP_SHIFT_FACTOR,
)
from .cholesky import (
    STATUS_NONFINITE,
    STATUS_PROVED,
    dense_interval_cholesky,
    shift_diagonal_interval,
    sparse_interval_cholesky,
    symbolic,
)
from .interval import interval_sub, midrad_to_lohi
from .rump import (
    abs_row_sum_max,
    backward_error_bound,
    certified_sigma,
    shifted_diagonal,
)

__all__ = [
    "Proof",
    "prove_positive_definite",
    "certified_lower_bound",
    "prepare_interval_matrix",
    "RumpDense",
    "RumpSparse",
    "IntervalCholeskyDense",
    "IntervalCholeskySparse",
]

METHODS = ("rump", "interval_cholesky", "both")
ORDERINGS = ("amd", "rcm", "natural")


@dataclass(frozen=True)
class Proof:
    """Outcome of a positive-definiteness proof attempt.

    Attributes
    ----------
    proved : bool
        True only when a rigorous argument shows that every symmetric matrix in the
        interval matrix is positive definite.  False means "not proved" (never
        "indefinite").
    method : str
        ``"rump"``, ``"interval_cholesky"`` or ``"both"``.
    lower_bound : float or None
        A certified sigma with sigma <= lambda_min(H) for every H in the enclosure
        (sigma > 0 when proved); None when none was certified.
    enclosure_width : float or None
        Interval Cholesky: largest relative width (hi - lo) / |hi| of a pivot
        enclosure.  Rump: the relative shift c / max_j |h_jj|.
    shift : float or None
        The shift actually used in the final successful (or last) factorisation.
    failed_pivot : int or None
        Interval Cholesky: index (in the factorisation order) of the first pivot
        whose enclosure reached zero.
    n : int
        Matrix order.
    timings : dict
        Seconds per stage (``"symbolic"``, ``"factor"``, ``"total"`` ...).
    message : str
        Human-readable reason.
    parts : tuple of Proof
        For ``method="both"``: the two individual proofs.
    factorizations : int
        Number of (interval or floating-point) factorisations performed.
    """

    proved: bool
    method: str
    lower_bound: float | None
    enclosure_width: float | None
    shift: float | None
    failed_pivot: int | None
    n: int
    timings: dict = field(default_factory=dict)
    message: str = ""
    parts: tuple = ()
    factorizations: int = 0


# ---------------------------------------------------------------------------
# Input handling.
# ---------------------------------------------------------------------------


def _canonical(M, name, fn):
    if sp.issparse(M):
        M = sp.csc_matrix(M, dtype=np.float64, copy=True)
        M.sum_duplicates()
        M.sort_indices()
        is_sparse = True
    else:
        M = np.asarray(M, dtype=np.float64)
        is_sparse = False
    if M.ndim != 2 or M.shape[0] != M.shape[1]:
        raise ValueError(f"{fn}: {name} must be a square matrix, got shape {M.shape}")
    data = M.data if is_sparse else M
    if not np.all(np.isfinite(data)):
        raise ValueError(f"{fn}: {name} has non-finite entries (NaN or inf)")
    diff = M - M.T
    asym = abs(diff).max() if diff.size else 0.0
    if asym != 0.0:
        raise ValueError(f"{fn}: {name} must be exactly symmetric; max |{name} - {name}^T| = {asym!r}")
    return M, is_sparse


def _on_pattern(pat, M):
    """M's values placed on the (superset) pattern of pat, explicit zeros kept."""
    pat = sp.csc_matrix(pat)
    pat.sum_duplicates()
    pat.sort_indices()
    n = pat.shape[0]
    cols = np.repeat(np.arange(n, dtype=np.int64), np.diff(pat.indptr))
    keys = cols * n + pat.indices.astype(np.int64)
    C = sp.csc_matrix(M)
    C.sum_duplicates()
    C.sort_indices()
    if (
        C.nnz == pat.nnz and np.array_equal(C.indptr, pat.indptr) and np.array_equal(C.indices, pat.indices)
    ):  # fast path: same pattern already
        return sp.csc_matrix(
            (C.data.astype(np.float64, copy=True), pat.indices.copy(), pat.indptr.copy()),
            shape=pat.shape,
        )
    mcols = np.repeat(np.arange(n, dtype=np.int64), np.diff(C.indptr))
    mkeys = mcols * n + C.indices.astype(np.int64)
    pos = np.searchsorted(keys, mkeys)
    if mkeys.size and (pos.max() >= keys.size or np.any(keys[pos] != mkeys)):
        raise AssertionError("internal: pattern does not contain the matrix")
    data = np.zeros(keys.size)
    data[pos] = C.data
    return sp.csc_matrix((data, pat.indices.copy(), pat.indptr.copy()), shape=pat.shape)


def prepare_interval_matrix(H_mid, H_rad, fn, sparse):
    """Check [H_mid ± H_rad] and lay it out for the engines.

    Parameters
    ----------
    H_mid : (n, n) float array or scipy sparse matrix
        Exactly symmetric, finite midpoint.
    H_rad : (n, n) nonnegative float array or sparse matrix, or None
        Entrywise radius (exactly symmetric); None for a point matrix.
    fn : str
        Name of the public function, for the error messages.
    sparse : bool or None
        Storage of the result; None follows the type of ``H_mid``.

    Returns
    -------
    mid, rad : (n, n) float arrays, or CSC matrices on one common pattern that holds the
        patterns of both and the full diagonal (values unchanged, explicit zeros kept)
    n : int
    use_sparse : bool

    Raises
    ------
    ValueError
        Non-square, non-finite or non-symmetric input, a negative radius, or shapes
        that differ.
    """
    mid, mid_sparse = _canonical(H_mid, "H_mid", fn)
    n = mid.shape[0]
    if H_rad is None:
        rad = sp.csc_matrix((n, n)) if (mid_sparse or sparse) else np.zeros((n, n))
    else:
        rad, _ = _canonical(H_rad, "H_rad", fn)
        if rad.shape != mid.shape:
            raise ValueError(f"{fn}: H_rad shape {rad.shape} != H_mid shape {mid.shape}")
        rdata = rad.data if sp.issparse(rad) else rad
        if np.any(rdata < 0):
            raise ValueError(f"{fn}: H_rad must be nonnegative; min is {rdata.min()!r}")
    use_sparse = mid_sparse if sparse is None else bool(sparse)
    if use_sparse:
        mid = sp.csc_matrix(mid)
        rad = sp.csc_matrix(rad)
        # common pattern (mid, rad and the full diagonal), values kept exactly
        pat = (abs(mid) + abs(rad) + sp.eye(n, format="csc")).tocsc()
        mid = _on_pattern(pat, mid)
        rad = _on_pattern(pat, rad)
    else:
        mid = mid.toarray() if sp.issparse(mid) else np.array(mid)
        rad = rad.toarray() if sp.issparse(rad) else np.array(rad)
    return mid, rad, n, use_sparse


def _rad_norm(rad, n):
    """‖rad‖_∞ rounded up (rad dense or sparse)."""
    r = sp.csc_matrix(rad)
    return abs_row_sum_max(r.indptr.astype(np.int64), r.indices.astype(np.int64), r.data, n)


# ---------------------------------------------------------------------------
# Rump's test.
# ---------------------------------------------------------------------------


class RumpDense:
    """Rump's test on a dense interval matrix: LAPACK Cholesky of mid − c I.

    Methods
    -------
    apriori_shift()
        The a-priori bound on the Cholesky error plus ‖rad‖_∞: the shift c to try first
        (before :data:`~jamcert.tolerances.RUMP_SHIFT_FACTOR`).
    run(c) -> (ok, sigma)
        Factor mid − c I; ``ok`` when the factorisation completed, and then ``sigma`` is
        the certified lower bound on λ_min of every member (:func:`rump.certified_sigma`;
        positive means proved).
    """

    def __init__(self, mid, rad, n):
        self.mid = np.asfortranarray(mid)
        self.diag = np.ascontiguousarray(np.diag(mid))
        self.n = n
        self.rad_norm = _rad_norm(rad, n)
        self.t = np.arange(1, n + 1, dtype=np.int64)  # row j of L has j+1 entries
        self.timings = {"symbolic": 0.0}

    def apriori_shift(self):
        e = backward_error_bound(np.abs(self.diag), self.t)
        return e + self.rad_norm

    def run(self, c):
        t0 = time.perf_counter()
        bdiag = np.empty(self.n)
        derr = shifted_diagonal(self.diag, c, bdiag)
        B = self.mid.copy(order="F")
        B[np.diag_indices(self.n)] = bdiag
        Lf, info = lapack.dpotrf(B, lower=1, clean=0, overwrite_a=1)
        self.timings["factor"] = self.timings.get("factor", 0.0) + time.perf_counter() - t0
        if info != 0:
            return False, None
        ld = np.diag(Lf)
        # defence in depth, as for CHOLMOD: a completed factor has a positive diagonal
        if not (np.all(np.isfinite(ld)) and np.all(ld > 0)):
            return False, None
        err = backward_error_bound(bdiag, self.t)
        if err < 0:
            return False, None
        return True, certified_sigma(c, err, derr, self.rad_norm)


class RumpSparse:
    """Rump's test on a sparse interval matrix: CHOLMOD (LLᵀ, cvxopt's AMD order).

    Same interface as :class:`RumpDense` (``mid``, ``rad``: CSC matrices); the error
    bound uses the actual row counts of each factor, the a-priori shift those predicted
    by our symbolic analysis.
    """

    def __init__(self, mid, rad, n):
        import cvxopt
        import cvxopt.amd
        import cvxopt.cholmod

        self.cvxopt = cvxopt
        self.cholmod = cvxopt.cholmod
        t0 = time.perf_counter()
        self.n = n
        ones = sp.csc_matrix(mid, copy=True)
        ones.data[:] = 1.0
        low = _on_pattern(sp.tril(ones, format="csc"), sp.tril(mid, format="csc"))
        self.low = low
        self.diag = np.ascontiguousarray(mid.diagonal())
        # positions of the diagonal inside low.data (present: prepare_interval_matrix added it)
        is_diag = low.indices == np.repeat(np.arange(n), np.diff(low.indptr))
        self.diag_pos = np.flatnonzero(is_diag)
        if self.diag_pos.size != n:
            raise AssertionError("internal: diagonal missing from the pattern")
        self.rad_norm = _rad_norm(rad, n)
        coo = low.tocoo()
        self.I = cvxopt.matrix(np.ascontiguousarray(coo.row, dtype=np.int64), tc="i")
        self.J = cvxopt.matrix(np.ascontiguousarray(coo.col, dtype=np.int64), tc="i")
        # order of coo entries equals the CSC data order (tocoo keeps it)
        M = self._spmatrix(low.data)
        perm = cvxopt.amd.order(M)
        self.perm = np.array(perm, dtype=np.int64).ravel()
        self.perm_cvx = perm
        # predicted row counts under our AMD order (for the a-priori shift only)
        P = sp.csc_matrix(mid)[self.perm][:, self.perm]
        up = sp.triu(P, k=1, format="csc")
        up.sort_indices()
        sym = symbolic(up.indptr, up.indices, n)
        self.t_pred = np.sort(sym["row_counts"])
        self.timings = {"symbolic": time.perf_counter() - t0}

    def _symbolic(self, M):
        old = dict(self.cholmod.options)
        self.cholmod.options["supernodal"] = 2  # LL^T: the analysed algorithm
        try:
            return self.cholmod.symbolic(M, p=self.perm_cvx, uplo="L")
        finally:
            self.cholmod.options.clear()
            self.cholmod.options.update(old)

    def _spmatrix(self, data):
        return self.cvxopt.spmatrix(self.cvxopt.matrix(data), self.I, self.J, (self.n, self.n))

    def apriori_shift(self):
        e = backward_error_bound(np.sort(np.abs(self.diag)), self.t_pred)
        return e + self.rad_norm

    def run(self, c):
        t0 = time.perf_counter()
        bdiag = np.empty(self.n)
        derr = shifted_diagonal(self.diag, c, bdiag)
        data = self.low.data.copy()
        data[self.diag_pos] = bdiag
        M = self._spmatrix(data)
        # A fresh symbolic object for every numeric factorisation: measured with
        # cvxopt 1.3, numeric() on a factor that once succeeded does NOT raise
        # ArithmeticError for a later non-PD matrix (tests/test_verify_rump.py).
        F = self._symbolic(M)
        old = dict(self.cholmod.options)
        self.cholmod.options["supernodal"] = 2
        try:
            self.cholmod.numeric(M, F)
            ok = True
        except ArithmeticError:
            ok = False
        finally:
            self.cholmod.options.clear()
            self.cholmod.options.update(old)
        if not ok:
            self.timings["factor"] = self.timings.get("factor", 0.0) + time.perf_counter() - t0
            return False, None
        L = self.cholmod.getfactor(F)
        # zero-copy views of the cvxopt buffers (PEP 3118)
        rows = np.asarray(memoryview(L.I)).ravel()
        cols = np.asarray(memoryview(L.J)).ravel()
        vals = np.asarray(memoryview(L.V)).ravel()
        dmask = rows == cols
        ldiag = vals[dmask]
        # defence in depth: a completed LL^T has n positive finite diagonal entries
        if ldiag.size != self.n or not np.all(np.isfinite(vals)) or not np.all(ldiag > 0):
            self.timings["factor"] = self.timings.get("factor", 0.0) + time.perf_counter() - t0
            return False, None
        t = np.sort(np.bincount(rows, minlength=self.n).astype(np.int64))
        self.timings["factor"] = self.timings.get("factor", 0.0) + time.perf_counter() - t0
        err = backward_error_bound(np.sort(bdiag), t)
        if err < 0:
            return False, None
        return True, certified_sigma(c, err, derr, self.rad_norm)


# ---------------------------------------------------------------------------
# Interval Cholesky.
# ---------------------------------------------------------------------------


class IntervalCholeskyDense:
    """Alefeld–Mayer interval Cholesky of a dense interval matrix.

    Methods
    -------
    run(sigma) -> (status, idx, dlo, dhi)
        Factor [mid ± rad] − sigma I: ``status`` is ``cholesky.STATUS_PROVED`` when every
        pivot enclosure [dlo, dhi] is positive; otherwise ``idx`` is the first failed
        pivot.
    """

    def __init__(self, mid, rad, n):
        self.n = n
        lo = np.empty(n * n)
        hi = np.empty(n * n)
        midrad_to_lohi(np.ascontiguousarray(mid).ravel(), np.ascontiguousarray(rad).ravel(), lo, hi)
        self.lo = lo.reshape(n, n)
        self.hi = hi.reshape(n, n)
        self.timings = {"symbolic": 0.0}

    def run(self, sigma):
        t0 = time.perf_counter()
        lo, hi = self.lo, self.hi
        if sigma != 0.0:
            lo = lo.copy()
            hi = hi.copy()
            d = np.arange(self.n)
            dlo_, dhi_ = interval_sub((lo[d, d], hi[d, d]), (np.full(self.n, sigma),) * 2)
            lo[d, d] = dlo_
            hi[d, d] = dhi_
        status, idx, _, _, dlo, dhi = dense_interval_cholesky(
            np.ascontiguousarray(lo), np.ascontiguousarray(hi)
        )
        self.timings["factor"] = self.timings.get("factor", 0.0) + time.perf_counter() - t0
        return status, idx, dlo, dhi


def _ordering(mid, n, ordering):
    """Symmetric permutation: "amd" (cvxopt.amd), "rcm" (scipy), or "natural"."""
    if ordering == "natural":
        return np.arange(n, dtype=np.int64)
    if ordering == "rcm":
        from scipy.sparse.csgraph import reverse_cuthill_mckee

        return np.asarray(reverse_cuthill_mckee(sp.csr_matrix(mid), symmetric_mode=True), dtype=np.int64)
    import cvxopt
    import cvxopt.amd

    coo = sp.tril(mid, format="coo")
    M = cvxopt.spmatrix(
        cvxopt.matrix(np.ascontiguousarray(coo.data, dtype=np.float64)),
        cvxopt.matrix(np.ascontiguousarray(coo.row, dtype=np.int64), tc="i"),
        cvxopt.matrix(np.ascontiguousarray(coo.col, dtype=np.int64), tc="i"),
        (n, n),
    )
    return np.array(cvxopt.amd.order(M), dtype=np.int64).ravel()


class IntervalCholeskySparse:
    """Alefeld–Mayer interval Cholesky of a sparse interval matrix along an ordering.

    Same interface as :class:`IntervalCholeskyDense` (``mid``, ``rad``: CSC matrices);
    pivots are in the order ``perm``
    (``ordering``: ``"amd"``, ``"rcm"`` or ``"natural"``).
    """

    def __init__(self, mid, rad, n, ordering="amd"):
        t0 = time.perf_counter()
        self.n = n
        self.perm = _ordering(mid, n, ordering)
        P = self.perm
        ones = sp.csc_matrix(mid, copy=True)
        ones.data[:] = 1.0
        pat = sp.triu(ones[P][:, P], format="csc")
        upm = _on_pattern(pat, sp.triu(sp.csc_matrix(mid)[P][:, P]))
        upr = _on_pattern(pat, sp.triu(sp.csc_matrix(rad)[P][:, P]))
        self.ptr = upm.indptr.astype(np.int64)
        self.idx = upm.indices.astype(np.int64)
        self.lo = np.empty(upm.nnz)
        self.hi = np.empty(upm.nnz)
        midrad_to_lohi(upm.data, upr.data, self.lo, self.hi)
        strict = sp.triu(upm, k=1, format="csc")
        strict.sort_indices()
        self.sym = symbolic(strict.indptr, strict.indices, n)
        self.nnz_L = int(self.sym["cptr"][-1])
        self.timings = {"symbolic": time.perf_counter() - t0}

    def run(self, sigma):
        t0 = time.perf_counter()
        lo, hi = self.lo, self.hi
        if sigma != 0.0:
            lo = np.empty_like(self.lo)
            hi = np.empty_like(self.hi)
            shift_diagonal_interval(self.ptr, self.idx, self.lo, self.hi, sigma, lo, hi)
        s = self.sym
        status, idx, dlo, dhi, _, _ = sparse_interval_cholesky(
            self.n, self.ptr, self.idx, lo, hi, s["rptr"], s["ridx"], s["cptr"], s["cidx"]
        )
        self.timings["factor"] = self.timings.get("factor", 0.0) + time.perf_counter() - t0
        return status, idx, dlo, dhi


def _pivot_width(dlo, dhi, upto):
    m = dlo.size if upto < 0 else upto
    if m == 0:
        return None
    lo = dlo[:m]
    hi = dhi[:m]
    scale = np.maximum(np.abs(hi), np.abs(lo))
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(scale > 0, (hi - lo) / scale, 0.0)
    return float(np.max(w))


# ---------------------------------------------------------------------------
# Public functions.
# ---------------------------------------------------------------------------


def _check_method(method, fn, allowed=METHODS):
    if method not in allowed:
        raise ValueError(f"{fn}: method must be one of {allowed}, got {method!r}")


def _check_ordering(ordering, fn):
    if ordering not in ORDERINGS:
        raise ValueError(f"{fn}: ordering must be one of {ORDERINGS}, got {ordering!r}")


def prove_positive_definite(
    H_mid,
    H_rad=None,
    *,
    method: str = "rump",
    sparse: bool | None = None,
    margin: bool = False,
    rtol: float = BISECTION_RTOL,
    max_iter: int = BISECTION_MAX_ITER,
    ordering: str = "amd",
    estimate: float | None = None,
) -> Proof:
    """Prove that every symmetric H with |H - H_mid| <= H_rad is positive definite.

    Parameters
    ----------
    H_mid : (n, n) float array or scipy sparse matrix
        Exactly symmetric floating-point midpoint.
    H_rad : (n, n) nonnegative float array or sparse matrix, optional
        Entrywise radius (exactly symmetric).  Default: zero (H_mid is exact).
    method : {"rump", "interval_cholesky", "both"}
        ``"rump"``: Rump's shifted floating-point Cholesky (LAPACK dense, CHOLMOD
        sparse), see :mod:`jamcert.verify.rump` for the theorem.
        ``"interval_cholesky"``: Alefeld-Mayer interval Cholesky (dense, or sparse
        along an AMD ordering).  ``"both"``: run both; proved if either proves.
    sparse : bool, optional
        Force the sparse or dense path; default follows the type of ``H_mid``.
    margin : bool
        Also bisect on shifts for the best certified lower bound (see
        :func:`certified_lower_bound`).
    rtol, max_iter
        Bisection controls when ``margin`` is True.
    ordering : {"amd", "rcm", "natural"}
        Elimination order of the sparse interval Cholesky (Rump's test always lets
        CHOLMOD factor along cvxopt's AMD order).  AMD has the least fill; on
        packing-like H_k the natural (particle-by-particle) order widened less but
        filled ~10x more (docs/verify.md).
    estimate : float or sequence of float, optional
        Floating-point estimates of λ_min(H_mid) (an eigensolver's; several when only a
        range is known).  With ``margin``, Rump's test first tries the shifts
        RUMP_ESTIMATE_FACTOR·estimate, largest first: one factorisation each, and done at
        the first that succeeds (the bound is Rump's, from that factorisation); the
        bisection below the smallest when none does.  It never enters the bound itself.

    Returns
    -------
    Proof
    """
    fn = "prove_positive_definite"
    _check_method(method, fn)
    _check_ordering(ordering, fn)
    t0 = time.perf_counter()
    mid, rad, n, use_sparse = prepare_interval_matrix(H_mid, H_rad, fn, sparse)
    if method == "both":
        parts = tuple(
            _prove_one(m, mid, rad, n, use_sparse, margin, rtol, max_iter, None, ordering, estimate)
            for m in ("rump", "interval_cholesky")
        )
        proved = any(p.proved for p in parts)
        lbs = [p.lower_bound for p in parts if p.lower_bound is not None]
        return Proof(
            proved=proved,
            method="both",
            lower_bound=max(lbs) if lbs else None,
            enclosure_width=parts[1].enclosure_width,
            shift=parts[0].shift,
            failed_pivot=parts[1].failed_pivot,
            n=n,
            timings={"total": time.perf_counter() - t0},
            message="; ".join(f"{p.method}: {p.message}" for p in parts),
            parts=parts,
            factorizations=sum(p.factorizations for p in parts),
        )
    return _prove_one(method, mid, rad, n, use_sparse, margin, rtol, max_iter, t0, ordering, estimate)


def certified_lower_bound(
    H_mid,
    H_rad=None,
    *,
    method: str = "rump",
    sparse: bool | None = None,
    rtol: float = BISECTION_RTOL,
    max_iter: int = BISECTION_MAX_ITER,
    ordering: str = "amd",
) -> Proof:
    """Rigorous sigma <= lambda_min(H) for every symmetric H in the enclosure.

    Bisection on shifts: the largest sigma found for which H - sigma I is proved
    positive definite (Rump: the certified bound c - error terms of the best
    successful shift c; interval Cholesky: the largest sigma with all pivot
    enclosures of [H] - sigma I positive).  The bound may be negative-free only:
    when H itself cannot be proved PD, ``lower_bound`` is None.

    Returns
    -------
    Proof
        With ``lower_bound`` set when proved.
    """
    fn = "certified_lower_bound"
    _check_method(method, fn, ("rump", "interval_cholesky"))
    _check_ordering(ordering, fn)
    if not (rtol > 0):
        raise ValueError(f"{fn}: rtol must be > 0, got {rtol!r}")
    t0 = time.perf_counter()
    mid, rad, n, use_sparse = prepare_interval_matrix(H_mid, H_rad, fn, sparse)
    return _prove_one(method, mid, rad, n, use_sparse, True, rtol, max_iter, t0, ordering)


def _next_trial(lo, hi):
    """Next shift to try in a bracket [lo, hi] with 0 <= lo < hi."""
    base = lo if lo > 0 else hi * BISECTION_GEOMETRIC_FLOOR
    if base > 0 and hi > BISECTION_GEOMETRIC_RATIO * base:  # base may underflow to 0
        return float(np.sqrt(base) * np.sqrt(hi))
    return 0.5 * (lo + hi)


def _diag_upper(mid, rad):
    """min_j (mid_jj + rad_jj): lambda_min(H) <= h_jj for every H in the enclosure."""
    d = mid.diagonal() + rad.diagonal()
    return float(np.nextafter(np.min(d), np.inf)) if d.size else 0.0


def _hint_shifts(estimate, c0, upper):
    """The first shifts of Rump's margin search from float estimates of λ_min, descending.

    RUMP_ESTIMATE_FACTOR × each of ``estimate`` (a float or a sequence of them) that lies
    strictly between the a-priori shift ``c0`` (below it an estimate says nothing the
    a-priori try would not) and the diagonal bound ``upper``.
    """
    if estimate is None or not np.isfinite(c0):
        return []
    values = np.atleast_1d(np.asarray(estimate, dtype=float))
    shifts = {RUMP_ESTIMATE_FACTOR * float(e) for e in values if np.isfinite(e)}
    return sorted((c for c in shifts if c0 < c < upper), reverse=True)


def _rump_proof(method, eng, best, c_best, mid, n, margin, nfact, t0) -> Proof:
    """The `Proof` of a successful Rump test: bound ``best`` from the factorisation at ``c_best``."""
    maxd = float(np.max(np.abs(mid.diagonal()))) if n else 0.0
    timings = dict(eng.timings)
    timings["total"] = time.perf_counter() - t0
    msg = f"proved: Cholesky of H - c I succeeded, certified lambda_min >= {best:.6e}"
    if margin:
        msg += f" ({nfact} factorisations)"
    return Proof(
        True,
        method,
        float(best),
        c_best / maxd if maxd else None,
        float(c_best),
        None,
        n,
        timings,
        msg,
        factorizations=nfact,
    )


def _prove_one(method, mid, rad, n, use_sparse, margin, rtol, max_iter, t0=None, ordering="amd",
               estimate=None):
    if t0 is None:
        t0 = time.perf_counter()
    if n == 0:
        return Proof(True, method, None, None, None, None, 0, {}, "empty matrix")
    upper = _diag_upper(mid, rad)
    if method == "rump":
        eng = (RumpSparse if use_sparse else RumpDense)(mid, rad, n)
        c0 = RUMP_SHIFT_FACTOR * eng.apriori_shift()
        if not np.isfinite(c0):
            c0 = np.inf
        nfact, hi_c = 0, upper
        for c_hint in _hint_shifts(estimate, c0, upper) if margin else ():
            # the common case: one factorisation at a shift just below the float estimate;
            # sigma is Rump's bound from that factorisation, whatever the estimate was
            ok, sigma = eng.run(c_hint)
            nfact += 1
            if ok and sigma > 0:
                return _rump_proof(method, eng, sigma, c_hint, mid, n, margin, nfact, t0)
            hi_c = c_hint  # the estimate was too high: search below it
        ok, sigma = (False, None) if not np.isfinite(c0) else eng.run(c0)
        nfact += 1
        if ok and not sigma > 0:
            # Cholesky succeeded but the bound exceeded c: the bound at c is an upper
            # bound for the bound at any larger shift (b_jj decreases), so retry once.
            c0 = (c0 - sigma) * (1.0 + RUMP_RETRY_MARGIN)
            ok, sigma = eng.run(c0)
            nfact += 1
        best, c_best = (sigma, c0) if ok and sigma > 0 else (None, None)
        if best is not None and margin:
            lo_c = c0
            for _ in range(max_iter):
                if hi_c - lo_c <= rtol * max(best, np.finfo(float).tiny):
                    break
                c = _next_trial(lo_c, hi_c)
                ok_c, s_c = eng.run(c)
                nfact += 1
                if ok_c and s_c > 0:
                    lo_c = c
                    if s_c > best:
                        best, c_best = s_c, c
                else:
                    hi_c = c
        if best is None:
            maxd = float(np.max(np.abs(mid.diagonal()))) if n else 0.0
            timings = dict(eng.timings)
            timings["total"] = time.perf_counter() - t0
            msg = (
                f"floating-point Cholesky of H - c I failed (c = {c0:.3e}) or the error "
                "bound exceeded c: not proved"
            )
            return Proof(
                False,
                method,
                None,
                c0 / maxd if maxd else None,
                c0,
                None,
                n,
                timings,
                msg,
                factorizations=nfact,
            )
        return _rump_proof(method, eng, best, c_best, mid, n, margin, nfact, t0)

    eng = IntervalCholeskySparse(mid, rad, n, ordering) if use_sparse else IntervalCholeskyDense(mid, rad, n)
    status, idx, dlo, dhi = eng.run(0.0)
    width = _pivot_width(dlo, dhi, idx if status != STATUS_PROVED else -1)
    nfact = 1
    if status != STATUS_PROVED:
        timings = dict(eng.timings)
        timings["total"] = time.perf_counter() - t0
        why = "non-finite value" if status == STATUS_NONFINITE else "pivot enclosure reached <= 0"
        msg = f"interval Cholesky failed at pivot {idx} ({why}: [{dlo[idx]:.3e}, {dhi[idx]:.3e}]): not proved"
        return Proof(False, method, None, width, 0.0, int(idx), n, timings, msg, factorizations=nfact)
    best = None
    if margin:
        lo_s, hi_s = 0.0, upper
        for _ in range(max_iter):
            if best is not None and hi_s - lo_s <= rtol * best:
                break
            s = _next_trial(lo_s, hi_s)
            st, _, _, _ = eng.run(s)
            nfact += 1
            if st == STATUS_PROVED:
                lo_s = s
                if s > 0:
                    best = s
            else:
                hi_s = s
    timings = dict(eng.timings)
    timings["total"] = time.perf_counter() - t0
    msg = "proved: every interval pivot has a positive lower bound"
    if best is not None:
        msg += f"; certified lambda_min > {best:.6e} ({nfact} factorisations)"
    return Proof(
        True,
        method,
        best,
        width,
        best if best is not None else 0.0,
        None,
        n,
        timings,
        msg,
        factorizations=nfact,
    )
