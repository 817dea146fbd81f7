"""Interval enclosures of H(f) and H_k = k A A^T - H(f), and the choice of k.

Donev et al. (2007), Sections VI.B and VIII.B: with a strict self-stress f the
packing is second-order jammed when H_k = k A A^T - H(f) is positive definite for
some k > 0; the paper used k = 10^6.  Here every entry of H_k is enclosed with
outward rounding from floating A, f, H (or the per-contact Hessian blocks) and
their entrywise radii, so a proof for the enclosure holds for the exact matrices
the stored geometry defines, whatever the rounding errors of the derivative
formulas were (as long as the supplied radii bound them).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numba
import numpy as np
import scipy.sparse as sp

from ..tolerances import BISECTION_RTOL, CHOOSE_K_MAX_ITER, DEFAULT_K_GRID, PAPER_K
from .interval import iadd, imul, isub, lohi_to_midrad, midrad_to_lohi
from .proof import Proof, certified_lower_bound, prove_positive_definite

__all__ = [
    "enclose_stress_matrix",
    "enclose_stiffness_hessian",
    "choose_k",
    "KChoice",
    "prove_jammed",
    "prove_full_row_rank",
    "DEFAULT_K_GRID",
    "PAPER_K",
    "reference_stiffness",
]

@numba.njit(cache=True)
def _find(ptr, idx, col, row):
    """Position of (row, col) in a CSC with sorted row indices, or -1."""
    lo = ptr[col]
    hi = ptr[col + 1] - 1
    while lo <= hi:
        mid = (lo + hi) // 2
        r = idx[mid]
        if r == row:
            return mid
        if r < row:
            lo = mid + 1
        else:
            hi = mid - 1
    return -1


@numba.njit(cache=True)
def _aat_lower(aptr, aidx, alo, ahi, lptr, lidx, acc_lo, acc_hi):
    """acc += [A][A]^T on the lower-triangle CSC pattern (lptr, lidx). Returns flag."""
    m = aptr.size - 1
    for c in range(m):
        for p in range(aptr[c], aptr[c + 1]):
            rp = aidx[p]
            for q in range(aptr[c], aptr[c + 1]):
                rq = aidx[q]
                if rp < rq:
                    continue
                pos = _find(lptr, lidx, rq, rp)
                if pos < 0:
                    return 1
                plo, phi = imul(alo[p], ahi[p], alo[q], ahi[q])
                acc_lo[pos], acc_hi[pos] = iadd(acc_lo[pos], acc_hi[pos], plo, phi)
    return 0


@numba.njit(cache=True)
def _blocks_lower(blo, bhi, index, flo, fhi, lptr, lidx, acc_lo, acc_hi):
    """acc += sum_c [f_c] [H_c] on the lower-triangle pattern. Returns flag."""
    m, kk, _ = blo.shape
    for c in range(m):
        for a in range(kk):
            ra = index[c, a]
            if ra < 0:
                continue
            for b in range(kk):
                rb = index[c, b]
                if rb < 0 or ra < rb:
                    continue
                pos = _find(lptr, lidx, rb, ra)
                if pos < 0:
                    return 1
                plo, phi = imul(flo[c], fhi[c], blo[c, a, b], bhi[c, a, b])
                acc_lo[pos], acc_hi[pos] = iadd(acc_lo[pos], acc_hi[pos], plo, phi)
    return 0


@numba.njit(cache=True)
def _k_times_minus(k, alo, ahi, hlo, hhi, olo, ohi):
    for i in range(alo.size):
        plo, phi = imul(k, k, alo[i], ahi[i])
        olo[i], ohi[i] = isub(plo, phi, hlo[i], hhi[i])


def _lower_pattern(*mats, n):
    pat = sp.eye(n, format="csc")
    for M in mats:
        B = sp.csc_matrix(M, copy=True)
        B.data = np.ones_like(B.data)
        pat = pat + B
    low = sp.tril(sp.csc_matrix(pat), format="csc")
    low.sum_duplicates()
    low.sort_indices()
    return low.indptr.astype(np.int64), low.indices.astype(np.int64)


def _aligned(M, R, name, fn):
    """(M canonical CSC, radius data aligned with M.data)."""
    M = sp.csc_matrix(M, dtype=np.float64, copy=True)
    M.sum_duplicates()
    M.sort_indices()
    if not np.all(np.isfinite(M.data)):
        raise ValueError(f"{fn}: {name} has non-finite entries")
    if R is None:
        return M, np.zeros(M.nnz)
    R = sp.csc_matrix(R, dtype=np.float64, copy=True)
    R.sum_duplicates()
    R.sort_indices()
    if R.shape != M.shape:
        raise ValueError(f"{fn}: {name}_rad shape {R.shape} != {name} shape {M.shape}")
    if not np.all(np.isfinite(R.data)) or np.any(R.data < 0):
        raise ValueError(f"{fn}: {name}_rad must be finite and nonnegative")
    n = M.shape[0]
    keys = np.repeat(np.arange(M.shape[1], dtype=np.int64), np.diff(M.indptr)) * n + M.indices
    rkeys = np.repeat(np.arange(R.shape[1], dtype=np.int64), np.diff(R.indptr)) * n + R.indices
    pos = np.searchsorted(keys, rkeys)
    bad = (pos >= keys.size) | (keys[np.minimum(pos, keys.size - 1)] != rkeys)
    bad &= R.data != 0
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise ValueError(
            f"{fn}: {name}_rad has a nonzero outside the sparsity of {name} at "
            f"(row {int(rkeys[k] % n)}, col {int(rkeys[k] // n)})"
        )
    rad = np.zeros(M.nnz)
    ok = ~bad & (pos < keys.size)
    rad[pos[ok]] = R.data[ok]
    return M, rad


def _to_symmetric_midrad(n, lptr, lidx, lo, hi):
    mid = np.empty(lo.size)
    rad = np.empty(lo.size)
    lohi_to_midrad(lo, hi, mid, rad)
    Lm = sp.csc_matrix((mid, lidx, lptr), shape=(n, n))
    Lr = sp.csc_matrix((rad, lidx, lptr), shape=(n, n))
    # strict lower part transposed: disjoint pattern, so the sums are exact
    Hm = (Lm + sp.tril(Lm, k=-1).T).tocsc()
    Hr = (Lr + sp.tril(Lr, k=-1).T).tocsc()
    return Hm, Hr


def enclose_stress_matrix(blocks, index, f, n, *, blocks_rad=None, f_rad=None):
    """Enclose H(f) = sum_c f_c H_c (Eq. 20) from per-contact Hessian blocks.

    Parameters
    ----------
    blocks : (M, K, K) float array
        Per-contact Hessians (symmetric); only entries with index >= 0 are used.
    index : (M, K) int array
        Global DOF of each block row, -1 for padding.
    f : (M,) float array
        Contact forces (treated as exact unless ``f_rad`` is given).
    n : int
        Number of DOFs N_f.
    blocks_rad : (M, K, K) nonnegative float array, optional
        Entrywise radius of ``blocks`` (rigorous bound on their rounding errors).
    f_rad : (M,) nonnegative float array, optional

    Returns
    -------
    H_mid, H_rad : scipy.sparse.csc_matrix, (n, n)
        Exactly symmetric; every H(f) with the data in the given balls satisfies
        |H - H_mid| <= H_rad.
    """
    fn = "enclose_stress_matrix"
    lo, hi, ptr, idx = _stress_lower(blocks, index, f, n, blocks_rad, f_rad, fn, None)
    return _to_symmetric_midrad(n, ptr, idx, lo, hi)


def _check_blocks(blocks, index, f, n, blocks_rad, f_rad, fn):
    blocks = np.ascontiguousarray(blocks, dtype=np.float64)
    index = np.ascontiguousarray(index, dtype=np.int64)
    f = np.ascontiguousarray(f, dtype=np.float64)
    if blocks.ndim != 3 or blocks.shape[1] != blocks.shape[2]:
        raise ValueError(f"{fn}: blocks must have shape (M, K, K), got {blocks.shape}")
    m, kk, _ = blocks.shape
    if index.shape != (m, kk):
        raise ValueError(f"{fn}: index must have shape ({m}, {kk}), got {index.shape}")
    if f.shape != (m,):
        raise ValueError(f"{fn}: f must have shape ({m},), got {f.shape}")
    if index.size and (index.max() >= n or index.min() < -1):
        raise ValueError(f"{fn}: index entries must lie in [-1, {n - 1}]")
    for name, x in (("blocks", blocks), ("f", f)):
        if not np.all(np.isfinite(x)):
            raise ValueError(f"{fn}: {name} has non-finite entries")
    br = np.zeros_like(blocks) if blocks_rad is None else np.asarray(blocks_rad, np.float64)
    fr = np.zeros_like(f) if f_rad is None else np.asarray(f_rad, np.float64)
    if br.shape != blocks.shape:
        raise ValueError(f"{fn}: blocks_rad shape {br.shape} != blocks shape {blocks.shape}")
    if fr.shape != f.shape:
        raise ValueError(f"{fn}: f_rad shape {fr.shape} != f shape {f.shape}")
    for name, x in (("blocks_rad", br), ("f_rad", fr)):
        if not np.all(np.isfinite(x)) or np.any(x < 0):
            raise ValueError(f"{fn}: {name} must be finite and nonnegative")
    return blocks, index, f, br, fr


def _blocks_pattern(index, n):
    m, kk = index.shape
    r = np.broadcast_to(index[:, :, None], (m, kk, kk)).ravel()
    c = np.broadcast_to(index[:, None, :], (m, kk, kk)).ravel()
    ok = (r >= 0) & (c >= 0)
    return sp.csc_matrix((np.ones(int(ok.sum())), (r[ok], c[ok])), shape=(n, n))


def _stress_lower(blocks, index, f, n, blocks_rad, f_rad, fn, pattern):
    blocks, index, f, br, fr = _check_blocks(blocks, index, f, n, blocks_rad, f_rad, fn)
    if pattern is None:
        ptr, idx = _lower_pattern(_blocks_pattern(index, n), n=n)
    else:
        ptr, idx = pattern
    blo = np.empty(blocks.size)
    bhi = np.empty(blocks.size)
    midrad_to_lohi(blocks.ravel(), np.ascontiguousarray(br).ravel(), blo, bhi)
    # Blocks are Hessians (symmetric).  If the stored (a, b) and (b, a) entries differ,
    # enclose both: the hull of the two balls (only the lower entries are read later).
    blo = blo.reshape(blocks.shape)
    bhi = bhi.reshape(blocks.shape)
    blo = np.ascontiguousarray(np.minimum(blo, blo.transpose(0, 2, 1))).ravel()
    bhi = np.ascontiguousarray(np.maximum(bhi, bhi.transpose(0, 2, 1))).ravel()
    flo = np.empty(f.size)
    fhi = np.empty(f.size)
    midrad_to_lohi(f, np.ascontiguousarray(fr), flo, fhi)
    lo = np.zeros(idx.size)
    hi = np.zeros(idx.size)
    flag = _blocks_lower(
        blo.reshape(blocks.shape), bhi.reshape(blocks.shape), index, flo, fhi, ptr, idx, lo, hi
    )
    if flag:
        raise AssertionError("internal: block entry outside the pattern")
    return lo, hi, ptr, idx


def enclose_stiffness_hessian(
    A,
    k: float,
    *,
    H=None,
    A_rad=None,
    H_rad=None,
    blocks=None,
    index=None,
    f=None,
    blocks_rad=None,
    f_rad=None,
):
    """Enclose H_k = k A A^T - H(f) (Donev et al. 2007, Sec. VI.B) with outward rounding.

    Give the stress matrix either assembled (``H``, ``H_rad``) or as per-contact
    blocks (``blocks``, ``index``, ``f``, ``blocks_rad``, ``f_rad``; see
    :func:`enclose_stress_matrix`).

    Parameters
    ----------
    A : (N_f, M) sparse matrix
        Rigidity matrix (floating).
    k : float
        Stiffness, > 0, used exactly as given (its float value).
    H : (N_f, N_f) sparse matrix, optional
        Assembled H(f); only its lower triangle is read (it must be symmetric).
    A_rad : (N_f, M) sparse matrix, optional
        Entrywise radius of A, nonzero only inside A's sparsity; default 0.
    H_rad : (N_f, N_f) sparse matrix, optional
        Entrywise radius of H (lower triangle read); default 0.

    Returns
    -------
    H_mid, H_rad : scipy.sparse.csc_matrix
        Exactly symmetric midpoint and nonnegative radius of the enclosure.
    """
    fn = "enclose_stiffness_hessian"
    if not (np.isfinite(k) and k > 0):
        raise ValueError(f"{fn}: k must be finite and > 0, got {k!r}")
    A, arad = _aligned(A, A_rad, "A", fn)
    n = A.shape[0]
    if (H is None) == (blocks is None):
        raise ValueError(f"{fn}: give exactly one of H (assembled) or blocks/index/f")
    if H is not None:
        Hs = sp.csc_matrix(H, dtype=np.float64)
        Rs = None if H_rad is None else sp.csc_matrix(H_rad, dtype=np.float64)
        Hl, hrad = _aligned(sp.tril(Hs), None if Rs is None else sp.tril(Rs), "H", fn)
        # H should be symmetric; if its upper entries differ from the lower ones,
        # enclose both (hull), as for the blocks.
        Hu, urad = _aligned(sp.tril(Hs.T), None if Rs is None else sp.tril(Rs.T), "H", fn)
        if Hl.shape != (n, n):
            raise ValueError(f"{fn}: H must have shape ({n}, {n}), got {Hl.shape}")
        ptr, idx = _lower_pattern(A @ A.T, Hl, Hu, n=n)
        keys = np.repeat(np.arange(n, dtype=np.int64), np.diff(ptr)) * n + idx
        los, his = [], []
        for M, r in ((Hl, hrad), (Hu, urad)):
            lo_s = np.empty(M.nnz)
            hi_s = np.empty(M.nnz)
            midrad_to_lohi(M.data, r, lo_s, hi_s)
            lo = np.zeros(idx.size)
            hi = np.zeros(idx.size)
            cols = np.repeat(np.arange(n, dtype=np.int64), np.diff(M.indptr))
            pos = np.searchsorted(keys, cols * n + M.indices)
            lo[pos] = lo_s
            hi[pos] = hi_s
            los.append(lo)
            his.append(hi)
        hlo = np.minimum(los[0], los[1])
        hhi = np.maximum(his[0], his[1])
    else:
        if index is None or f is None:
            raise ValueError(f"{fn}: blocks needs index and f")
        bp = _blocks_pattern(np.asarray(index, dtype=np.int64), n)
        ptr, idx = _lower_pattern(A @ A.T, bp, n=n)
        hlo, hhi, _, _ = _stress_lower(blocks, index, f, n, blocks_rad, f_rad, fn, (ptr, idx))
    alo = np.empty(A.nnz)
    ahi = np.empty(A.nnz)
    midrad_to_lohi(A.data, arad, alo, ahi)
    acc_lo = np.zeros(idx.size)
    acc_hi = np.zeros(idx.size)
    flag = _aat_lower(
        A.indptr.astype(np.int64), A.indices.astype(np.int64), alo, ahi, ptr, idx, acc_lo, acc_hi
    )
    if flag:
        raise AssertionError("internal: A A^T entry outside the pattern")
    olo = np.empty(idx.size)
    ohi = np.empty(idx.size)
    _k_times_minus(float(k), acc_lo, acc_hi, hlo, hhi, olo, ohi)
    if not (np.all(np.isfinite(olo)) and np.all(np.isfinite(ohi))):
        raise ValueError(f"{fn}: the enclosure overflowed (k = {k!r} too large?)")
    return _to_symmetric_midrad(n, ptr, idx, olo, ohi)


@dataclass(frozen=True)
class KChoice:
    """Result of :func:`choose_k`.

    Attributes
    ----------
    k : float or None
        The stiffness with the largest certified margin (None if no k was proved).
    proof : Proof or None
        The certified proof at that k (full bisection).
    table : tuple of (k, lower_bound or None)
        The certified margin found for every k of the grid.
    seconds : float
    """

    k: float | None
    proof: Proof | None
    table: tuple
    seconds: float


def reference_stiffness(A, *, H=None, blocks=None, f=None, **_ignored) -> float:
    """k_ref = max|H(f)| / max_i (A A^T)_ii: the k at which both terms of H_k compare.

    Uses max_c |f_c| max|H_c| for the per-contact form (an upper bound on max|H(f)|
    up to the number of contacts per DOF, enough for a scale).  Returns 1/max(A A^T)_ii
    when H vanishes and 1.0 when A does.
    """
    A = sp.csc_matrix(A)
    aat = float(np.max(np.asarray(A.multiply(A).sum(axis=1)))) if A.nnz else 0.0
    if H is not None:
        h = float(abs(sp.csc_matrix(H)).max()) if sp.csc_matrix(H).nnz else 0.0
    elif blocks is not None and f is not None and np.size(f):
        b = np.abs(np.asarray(blocks, dtype=float)).reshape(len(f), -1).max(axis=1)
        h = float(np.max(np.abs(np.asarray(f, dtype=float)) * b))
    else:
        h = 0.0
    if not (aat > 0 and np.isfinite(aat)):
        return 1.0
    return (h if h > 0 and np.isfinite(h) else 1.0) / aat


def choose_k(
    A,
    *,
    ks=None,
    method: str = "rump",
    rtol: float = BISECTION_RTOL,
    **enclosure_kwargs,
) -> KChoice:
    """Pick k maximising the certified lower bound of lambda_min(H_k).

    In exact arithmetic lambda_min(k A A^T - H) grows with k, but the rigorous
    error terms (Rump's shift ~ u * trace, interval radii ~ k) grow too, so the
    certified margin has an interior maximum.  Each k of the geometric grid
    ``ks`` is tried with a short bisection; the best one is re-certified.

    Parameters
    ----------
    A : (N_f, M) sparse matrix
    ks : sequence of float, optional
        Absolute stiffness grid.  Default: ``reference_stiffness(...) * DEFAULT_K_GRID``
        (10^0 ... 10^8 times k_ref; the paper used 10^6 with k_ref ~ 1).
    method : {"rump", "interval_cholesky"}
    **enclosure_kwargs
        Passed to :func:`enclose_stiffness_hessian` (``H``/``H_rad`` or
        ``blocks``/``index``/``f``/``blocks_rad``/``f_rad``, and ``A_rad``).

    Returns
    -------
    KChoice
    """
    t0 = time.perf_counter()
    if ks is None:
        kref = reference_stiffness(A, **enclosure_kwargs)
        ks = [kref * g for g in DEFAULT_K_GRID]
    ks = [float(x) for x in ks]
    if not ks or any(not (np.isfinite(x) and x > 0) for x in ks):
        raise ValueError(f"choose_k: ks must be a nonempty list of finite k > 0, got {ks!r}")
    table = []
    best_k, best_lb = None, None
    for k in ks:
        mid, rad = enclose_stiffness_hessian(A, k, **enclosure_kwargs)
        p = certified_lower_bound(mid, rad, method=method, max_iter=CHOOSE_K_MAX_ITER)
        lb = p.lower_bound if p.proved else None
        table.append((k, lb))
        if lb is not None and (best_lb is None or lb > best_lb):
            best_k, best_lb = k, lb
    proof = None
    if best_k is not None:
        mid, rad = enclose_stiffness_hessian(A, best_k, **enclosure_kwargs)
        proof = certified_lower_bound(mid, rad, method=method, rtol=rtol)
    return KChoice(best_k, proof, tuple(table), time.perf_counter() - t0)


def prove_jammed(
    system, f, k=None, *, method="rump", A_rad=None, blocks_rad=None, f_rad=None, margin=True,
    estimate=None,
) -> dict:
    """Rigorous second-order test: prove H_k = k A A^T - H(f) positive definite.

    Parameters
    ----------
    system : jamcert.rigidity.RigidSystem
        Supplies ``A`` (N_f, M), ``blocks`` (M, K, K) and ``index`` (M, K).
    f : (M,) float array
        The strict self-stress (floating; the equilibrium defect ||A f|| is the
        caller's to report -- this proof is about H_k for this f).
    k : float, optional
        Stiffness.  Default: first ``PAPER_K * reference_stiffness`` (the paper's
        k = 10^6 made scale-free); only if that is not proved, :func:`choose_k` scans
        the default grid (its table is returned as ``k_table``).
    method : {"rump", "interval_cholesky", "both"}
    A_rad, blocks_rad, f_rad : optional radii (see :func:`enclose_stiffness_hessian`).
    margin : bool
        Bisect for a certified lower bound on lambda_min(H_k).
    estimate : (k_e, lam_e), optional
        A float estimate lam_e of lambda_min(k_e A A^T - H(f)) from the caller's own
        second-order test (``k_e`` None: an estimate valid at any large k, such as
        -lambda_max(H_V)).  With ``k=None`` the first k tried is then ``k_e`` (the matrix
        the estimate is of), and Rump's margin search starts at the estimate
        (`prove_positive_definite`); it only saves factorisations, never enters a bound.

    Returns
    -------
    dict
        JSON-ready: ``attempted``, ``proved``, ``method``, ``k``, ``lower_bound``,
        ``enclosure_width``, ``shift``, ``message``, ``timings``, and with
        ``k=None`` the ``k_table`` of (k, certified margin).
    """
    t0 = time.perf_counter()
    kw = dict(
        A_rad=A_rad,
        blocks=system.blocks,
        index=system.index,
        f=f,
        blocks_rad=blocks_rad,
        f_rad=f_rad,
    )
    table = None
    k_e, lam_e = estimate if estimate is not None else (None, None)
    if k is None:
        k_paper = PAPER_K * reference_stiffness(system.A, **kw) if k_e is None else float(k_e)
        mid, rad = enclose_stiffness_hessian(system.A, k_paper, **kw)
        p = prove_positive_definite(mid, rad, method=method, margin=margin, estimate=lam_e)
        k = k_paper
        if not p.proved:
            m = "rump" if method == "both" else method
            ch = choose_k(system.A, method=m, **kw)
            table = [[kk, lb] for kk, lb in ch.table]
            if ch.k is not None:
                k = ch.k
                mid, rad = enclose_stiffness_hessian(system.A, k, **kw)
                p = prove_positive_definite(mid, rad, method=method, margin=margin)
    else:
        # λ_min(k A Aᵀ − H) grows with k (A Aᵀ ⪰ 0): an estimate at k_e ≤ k stays below
        hint = lam_e if k_e is None or k >= k_e else None
        mid, rad = enclose_stiffness_hessian(system.A, k, **kw)
        p = prove_positive_definite(mid, rad, method=method, margin=margin, estimate=hint)
    out = _proof_record(p, t0, k=float(k))
    if table is not None:
        out["k_table"] = table
    return out


def prove_full_row_rank(system, *, A_rad=None, margin=True, estimate=None) -> dict:
    """Rigorous first-order test: prove A Aᵀ positive definite (A of full row rank).

    With a strict self-stress f > 0, a first-order flex q (Aᵀq ≥ 0) has fᵀAᵀq = 0, so
    Aᵀq = 0, and A Aᵀ ≻ 0 then forces q = 0: the packing is jammed at first order
    (Section V.C).  This is H_k / k in the limit k → ∞, proved without choosing k:
    one enclosure of A Aᵀ (A's radii ``A_rad``, outward rounding) and Rump's test.
    Measured on 1000 MD spheres (N_f = 2925): 0.16 s, where the H_k proof spent 2.5 s
    because k = PAPER_K·k_ref was too small and `choose_k` scanned (docs/scale.md).

    ``estimate`` (a float σ_min(A)², e.g. from the null-space stage) starts Rump's margin
    search there (`prove_positive_definite`).

    Returns
    -------
    dict
        As `prove_jammed`, with ``matrix = "A A^T"`` and ``k`` None; ``lower_bound`` is a
        certified lower bound on λ_min(A Aᵀ).
    """
    t0 = time.perf_counter()
    # H(0) = 0 through the per-contact blocks: their pattern covers every contact pair of
    # A Aᵀ, also where an entry cancels to 0 (scipy's product pattern can miss those)
    m = system.A.shape[1]
    mid, rad = enclose_stiffness_hessian(system.A, 1.0, A_rad=A_rad, blocks=system.blocks,
                                         index=system.index, f=np.zeros(m))
    p = prove_positive_definite(mid, rad, method="rump", margin=margin, estimate=estimate)
    return _proof_record(p, t0, matrix="A A^T", k=None)


def _proof_record(p: Proof, t0, **fields) -> dict:
    """The JSON-ready record of a `Proof` (``fields`` such as ``k`` go before the bound)."""
    return {
        "attempted": True,
        "proved": bool(p.proved),
        "method": p.method,
        **fields,
        "lower_bound": p.lower_bound,
        "enclosure_width": p.enclosure_width,
        "shift": p.shift,
        "factorizations": p.factorizations,
        "message": p.message,
        "timings": {**p.timings, "total": time.perf_counter() - t0},
    }

