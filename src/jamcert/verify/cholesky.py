"""Interval Cholesky factorisation (Alefeld & Mayer), dense and sparse, in numba.

For a symmetric interval matrix [A] (only the lower triangle is read) the interval
version of the Cholesky recursion

    [d_j]   = [a_jj] - sum_{k<j} [l_jk]^2          (the j-th pivot)
    [l_jj]  = sqrt([d_j])
    [l_ij]  = ([a_ij] - sum_{k<j} [l_ik][l_jk]) / [l_jj]      (i > j)

is evaluated with outward rounding.  By inclusion isotonicity, for every symmetric
A in [A] the exact Cholesky quantities of A lie in these intervals; so when every
pivot enclosure has ``lo > 0`` every symmetric A in [A] is positive definite
(G. Alefeld, G. Mayer, "The Cholesky method for interval data", Linear Algebra
Appl. 194 (1993) 161-182).  The converse does not hold: enclosures widen with n
and the method can fail on PD matrices (see docs/verify.md for measurements).

The sparse version works on a symmetrically permuted matrix (fill-reducing AMD
order from cvxopt.amd) in up-looking (row-by-row) form, as in T. A. Davis,
"Direct Methods for Sparse Linear Systems" (SIAM 2006), ``cs_chol``; the
elimination tree and the pattern of L are computed once by :func:`symbolic`.

Kernels return a status code and never raise: status 0 = proved, status 1 = a
pivot enclosure reached zero or below (index returned), status 2 = NaN/inf met.
"""

from __future__ import annotations

import numba
import numpy as np

from .interval import iadd, idiv, imul, isqr, isqrt, isub

STATUS_PROVED = 0
STATUS_PIVOT = 1
STATUS_NONFINITE = 2


@numba.njit(cache=True)
def dense_interval_cholesky(alo, ahi):
    """Interval Cholesky of an (n, n) symmetric interval matrix (lower triangle read).

    Returns
    -------
    status : int
    index : int
        First failing pivot (or -1).
    llo, lhi : (n, n) arrays
        Enclosure of the lower Cholesky factor (valid up to ``index``).
    dlo, dhi : (n,) arrays
        Pivot enclosures ``[d_j]`` (filled up to ``index``).
    """
    n = alo.shape[0]
    llo = np.zeros((n, n))
    lhi = np.zeros((n, n))
    dlo = np.full(n, np.nan)
    dhi = np.full(n, np.nan)
    for j in range(n):
        slo = alo[j, j]
        shi = ahi[j, j]
        for k in range(j):
            qlo, qhi = isqr(llo[j, k], lhi[j, k])
            slo, shi = isub(slo, shi, qlo, qhi)
        dlo[j] = slo
        dhi[j] = shi
        if not (np.isfinite(slo) and np.isfinite(shi)):
            return STATUS_NONFINITE, j, llo, lhi, dlo, dhi
        if not (slo > 0.0):
            return STATUS_PIVOT, j, llo, lhi, dlo, dhi
        rlo, rhi = isqrt(slo, shi)
        llo[j, j] = rlo
        lhi[j, j] = rhi
        for i in range(j + 1, n):
            slo = alo[i, j]
            shi = ahi[i, j]
            for k in range(j):
                plo, phi = imul(llo[i, k], lhi[i, k], llo[j, k], lhi[j, k])
                slo, shi = isub(slo, shi, plo, phi)
            qlo, qhi = idiv(slo, shi, rlo, rhi)
            if not (np.isfinite(qlo) and np.isfinite(qhi)):
                return STATUS_NONFINITE, j, llo, lhi, dlo, dhi
            llo[i, j] = qlo
            lhi[i, j] = qhi
    return STATUS_PROVED, -1, llo, lhi, dlo, dhi


# ---------------------------------------------------------------------------
# Sparse symbolic analysis (Davis 2006, cs_etree / cs_ereach).
# ---------------------------------------------------------------------------


@numba.njit(cache=True)
def _etree(n, up_ptr, up_idx):
    """Elimination tree from the strictly upper part, CSC (rows i < j in column j)."""
    parent = np.full(n, -1, dtype=np.int64)
    ancestor = np.full(n, -1, dtype=np.int64)
    for k in range(n):
        for p in range(up_ptr[k], up_ptr[k + 1]):
            i = up_idx[p]
            while i != -1 and i < k:
                inext = ancestor[i]
                ancestor[i] = k
                if inext == -1:
                    parent[i] = k
                i = inext
    return parent


@numba.njit(cache=True)
def _row_patterns(n, up_ptr, up_idx, parent):
    """Row patterns of L (strictly lower part), CSR with ascending columns."""
    mark = np.full(n, -1, dtype=np.int64)
    counts = np.zeros(n + 1, dtype=np.int64)
    # first pass: counts
    for k in range(n):
        mark[k] = k
        c = 0
        for p in range(up_ptr[k], up_ptr[k + 1]):
            i = up_idx[p]
            while i != -1 and mark[i] != k:
                mark[i] = k
                c += 1
                i = parent[i]
        counts[k + 1] = c
    ptr = np.cumsum(counts)
    idx = np.empty(ptr[n], dtype=np.int64)
    mark[:] = -1
    for k in range(n):
        mark[k] = k
        q = ptr[k]
        for p in range(up_ptr[k], up_ptr[k + 1]):
            i = up_idx[p]
            while i != -1 and mark[i] != k:
                mark[i] = k
                idx[q] = i
                q += 1
                i = parent[i]
        idx[ptr[k] : ptr[k + 1]].sort()
    return ptr, idx


@numba.njit(cache=True)
def _column_pointers(n, rptr, ridx):
    """Column pointers of L (diagonal first, then rows ascending) from row patterns."""
    cnt = np.ones(n + 1, dtype=np.int64)
    cnt[n] = 0
    for k in range(n):
        for p in range(rptr[k], rptr[k + 1]):
            cnt[ridx[p]] += 1
    cptr = np.zeros(n + 1, dtype=np.int64)
    for j in range(n):
        cptr[j + 1] = cptr[j] + cnt[j]
    cidx = np.empty(cptr[n], dtype=np.int64)
    nxt = cptr[:n].copy()
    for j in range(n):
        cidx[nxt[j]] = j
        nxt[j] += 1
    for k in range(n):
        for p in range(rptr[k], rptr[k + 1]):
            j = ridx[p]
            cidx[nxt[j]] = k
            nxt[j] += 1
    return cptr, cidx


def symbolic(up_ptr, up_idx, n):
    """Symbolic Cholesky: elimination tree, row and column patterns of L.

    Parameters
    ----------
    up_ptr, up_idx : int64 arrays
        CSC of the strictly upper triangle of the (already permuted) matrix.
    n : int

    Returns
    -------
    dict with ``parent``, ``rptr``, ``ridx`` (row patterns, strictly lower),
    ``cptr``, ``cidx`` (column patterns, diagonal first), ``row_counts``
    (nonzeros per row of L including the diagonal).
    """
    up_ptr = np.ascontiguousarray(up_ptr, dtype=np.int64)
    up_idx = np.ascontiguousarray(up_idx, dtype=np.int64)
    parent = _etree(n, up_ptr, up_idx)
    rptr, ridx = _row_patterns(n, up_ptr, up_idx, parent)
    cptr, cidx = _column_pointers(n, rptr, ridx)
    return {
        "parent": parent,
        "rptr": rptr,
        "ridx": ridx,
        "cptr": cptr,
        "cidx": cidx,
        "row_counts": np.diff(rptr) + 1,
    }


@numba.njit(cache=True)
def sparse_interval_cholesky(n, up_ptr, up_idx, up_lo, up_hi, rptr, ridx, cptr, cidx):
    """Up-looking interval Cholesky on a permuted sparse symmetric interval matrix.

    Parameters
    ----------
    up_ptr, up_idx, up_lo, up_hi
        CSC of the upper triangle *including the diagonal* of [A] (interval values).
    rptr, ridx, cptr, cidx
        Symbolic pattern from :func:`symbolic`.

    Returns
    -------
    status, index, dlo, dhi, llo, lhi
        ``llo``/``lhi`` are the values of L in the column layout ``cptr``/``cidx``.
    """
    nnz = cptr[n]
    llo = np.zeros(nnz)
    lhi = np.zeros(nnz)
    dlo = np.full(n, np.nan)
    dhi = np.full(n, np.nan)
    xlo = np.zeros(n)
    xhi = np.zeros(n)
    fill = cptr[:n] + 1  # next free slot in each column (slot cptr[j] is the diagonal)
    for k in range(n):
        # scatter column k of the upper triangle: x[i] = [a_ik], i <= k
        for p in range(rptr[k], rptr[k + 1]):
            xlo[ridx[p]] = 0.0
            xhi[ridx[p]] = 0.0
        dl = 0.0
        dh = 0.0
        for p in range(up_ptr[k], up_ptr[k + 1]):
            i = up_idx[p]
            if i == k:
                dl = up_lo[p]
                dh = up_hi[p]
            else:
                xlo[i] = up_lo[p]
                xhi[i] = up_hi[p]
        for p in range(rptr[k], rptr[k + 1]):
            j = ridx[p]
            # l_kj = x_j / l_jj
            qlo, qhi = idiv(xlo[j], xhi[j], llo[cptr[j]], lhi[cptr[j]])
            if not (np.isfinite(qlo) and np.isfinite(qhi)):
                return STATUS_NONFINITE, k, dlo, dhi, llo, lhi
            # x_i -= l_ij * l_kj for the rows i (j < i < k) already in column j
            for q in range(cptr[j] + 1, fill[j]):
                i = cidx[q]
                plo, phi = imul(llo[q], lhi[q], qlo, qhi)
                xlo[i], xhi[i] = isub(xlo[i], xhi[i], plo, phi)
            slo, shi = isqr(qlo, qhi)
            dl, dh = isub(dl, dh, slo, shi)
            q = fill[j]
            llo[q] = qlo
            lhi[q] = qhi
            fill[j] = q + 1
        dlo[k] = dl
        dhi[k] = dh
        if not (np.isfinite(dl) and np.isfinite(dh)):
            return STATUS_NONFINITE, k, dlo, dhi, llo, lhi
        if not (dl > 0.0):
            return STATUS_PIVOT, k, dlo, dhi, llo, lhi
        rlo, rhi = isqrt(dl, dh)
        llo[cptr[k]] = rlo
        lhi[cptr[k]] = rhi
    return STATUS_PROVED, -1, dlo, dhi, llo, lhi


@numba.njit(cache=True)
def shift_diagonal_interval(ptr, idx, lo, hi, sigma, out_lo, out_hi):
    """Copy [A] (CSC with the diagonal stored) into out, with [a_jj] - sigma outward."""
    n = ptr.size - 1
    for j in range(n):
        for p in range(ptr[j], ptr[j + 1]):
            if idx[p] == j:
                out_lo[p], out_hi[p] = iadd(lo[p], hi[p], -sigma, -sigma)
            else:
                out_lo[p] = lo[p]
                out_hi[p] = hi[p]
