"""Rump's floating-point Cholesky test for positive definiteness, with certified shift.

Theorem implemented (after S. M. Rump, "Verification of positive definiteness",
BIT 46 (2006) 433-452, Lemma 2.1 and Theorem 2.3, and the backward error analysis
of Demmel (1989) / Higham, *Accuracy and Stability of Numerical Algorithms*,
2nd ed., Theorem 10.3).  IEEE 754 binary64, rounding to nearest, gradual
underflow, any order of summation, with or without FMA (standard, not Strassen,
matrix products: LAPACK/OpenBLAS ``dpotrf`` and CHOLMOD's supernodal LL^T).

  Let B be a symmetric floating-point n x n matrix whose floating-point Cholesky
  factorisation runs to completion with computed factor L, and let t_j be the
  number of stored entries of row j of L (diagonal included).  Then

      lambda_min(B) >= - sum_j  g_j * b_jj  -  e_uf,
      g_j  = gamma_{t_j+2} / (1 - gamma_{t_j+2}),   gamma_k = k u / (1 - k u),
      e_uf = 2 n (2 n + 2 + max_j b_jj) eta,      u = 2^-53, eta = 2^-1074.

Proof sketch (the constants are ours and are one unit more conservative than
Rump's): entry (i, j) of L L^T - B is an inner product of at most
t = min(t_i, t_j) terms followed by a division or a square root, so
|L L^T - B| <= gamma_{t+1} |L| |L|^T (+ underflow terms), Higham Thm 10.3 with
the count sharpened to the row counts; Cauchy-Schwarz and
gamma_min(t_i,t_j) <= sqrt(gamma_{t_i} gamma_{t_j}) make the bounding matrix
rank one, d d^T with d_j^2 = gamma_{t_j+1} ||l_j||^2 <= g_j b_jj, and
||d d^T||_2 = sum_j d_j^2.  Each product or quotient may add at most eta/2 in
underflow, which over at most n terms per entry and n entries per row gives
e_uf (with a factor 2 of slack).  Since L L^T is PSD, B + E >= 0 with
||E||_2 <= sum_j g_j b_jj + e_uf.  We use gamma_{t+2}: gamma_{t+1} suffices for the
textbook algorithm, and the extra unit covers BLAS triangular solves that multiply
by a computed reciprocal 1/l_jj (reference/OpenBLAS dtrsm inside blocked dpotrf and
CHOLMOD's supernodes), which rounds twice where a division rounds once.

Applied to B = fl(A_mid - c I) with interval input [A_mid - A_rad, A_mid + A_rad]:

  lambda_min(A) >= c - sum_j g_j b_jj - e_uf - max_j |a_jj - c - b_jj| - ||A_rad||_inf

for every symmetric A in the interval matrix (||A_rad||_2 <= ||A_rad||_inf for a
symmetric nonnegative A_rad; the rounding error of each shifted diagonal entry is
computed exactly with TwoSum).  Every term is evaluated with directed rounding
(outward), so the returned ``sigma`` is a rigorous lower bound, and A is proved
positive definite when sigma > 0.  When the row counts' pairing with the diagonal
is unknown (CHOLMOD may reorder), the sum is bounded by pairing both sorted
(rearrangement inequality), which is never smaller than the true pairing.
"""

from __future__ import annotations

import numba
import numpy as np

from .interval import add_down, add_up, div_up, mul_up

# Unit roundoff of binary64 in rounding to nearest (IEEE 754-2008).
UNIT_ROUNDOFF = 2.0**-53
# Smallest positive subnormal binary64 number.
ETA = 2.0**-1074


@numba.njit(cache=True)
def gamma_up(k):
    """Upper bound on gamma_k = k u / (1 - k u) (k a nonnegative integer < 2^50)."""
    num = k * UNIT_ROUNDOFF  # exact: integer times a power of two
    den = add_down(1.0, -num)
    return div_up(num, den)


@numba.njit(cache=True)
def _g_up(k):
    g = gamma_up(k)
    return div_up(g, add_down(1.0, -g))


@numba.njit(cache=True)
def backward_error_bound(bdiag_sorted, tcounts_sorted):
    """Upper bound on sum_j g(t_j) b_jj + e_uf (inputs sorted ascending, b >= 0).

    ``bdiag_sorted`` and ``tcounts_sorted`` may be sorted independently (pairing by
    the rearrangement inequality gives an upper bound on any pairing).  Returns
    ``-1.0`` when some diagonal entry is negative or not finite (no proof possible).
    """
    n = bdiag_sorted.size
    s = 0.0
    bmax = 0.0
    for j in range(n):
        b = bdiag_sorted[j]
        if not (b >= 0.0) or not np.isfinite(b):
            return -1.0
        if b > bmax:
            bmax = b
        s = add_up(s, mul_up(_g_up(tcounts_sorted[j] + 2), b))
    nn = float(n)
    e_uf = mul_up(mul_up(2.0 * nn, add_up(add_up(2.0 * nn, 2.0), bmax)), ETA)
    return add_up(s, e_uf)


@numba.njit(cache=True)
def shifted_diagonal(adiag, c, bdiag):
    """b_jj = fl(a_jj - c) and max_j |a_jj - c - b_jj| (exact errors via TwoSum)."""
    emax = 0.0
    for j in range(adiag.size):
        a = adiag[j]
        s = a - c
        bb = s - a
        e = (a - (s - bb)) + (-c - bb)
        bdiag[j] = s
        ae = abs(e)
        if not np.isfinite(ae):
            return np.inf
        if ae > emax:
            emax = ae
    return emax


@numba.njit(cache=True)
def abs_row_sum_max(ptr, idx, vals, n):
    """Upper bound on ||R||_inf for a CSC/CSR matrix of nonnegative entries."""
    rows = np.zeros(n)
    for j in range(ptr.size - 1):
        for p in range(ptr[j], ptr[j + 1]):
            rows[idx[p]] = add_up(rows[idx[p]], abs(vals[p]))
    m = 0.0
    for i in range(n):
        if rows[i] > m:
            m = rows[i]
    return m


@numba.njit(cache=True)
def certified_sigma(c, err_bound, diag_err, rad_norm):
    """c - (err_bound + diag_err + rad_norm), rounded down."""
    t = add_up(add_up(err_bound, diag_err), rad_norm)
    return add_down(c, -t)
