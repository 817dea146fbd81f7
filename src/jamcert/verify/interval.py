"""Outward-rounded interval arithmetic in numba, without touching the rounding mode.

Intervals are pairs ``(lo, hi)`` of float64 (scalars) or two float64 arrays of one
shape.  Every kernel computes the floating-point result in the default
round-to-nearest mode and then widens it so that the exact real result is
enclosed:

* ``+`` and ``-`` use Knuth's error-free TwoSum: ``s + e == a + b`` exactly, so the
  sign of ``e`` says on which side of ``s`` the exact sum lies, and only that side
  is moved by one ulp (``np.nextafter``).  When ``s`` overflows, both sides move.
* ``*`` uses Dekker's error-free TwoProduct (Veltkamp splitting) where it is exact
  (no overflow in the split, no underflow of the error term) and falls back to a
  one-ulp widening on both sides elsewhere (round-to-nearest error is at most half
  an ulp, so one ulp in each direction always encloses the exact product, also
  across binade boundaries and in the subnormal range).
* ``/`` and ``sqrt`` are widened by one ulp on both sides.

Kernels never raise.  A NaN anywhere in the output is the failure flag (it appears
when an input is NaN or when ``0 * inf`` / ``inf - inf`` happens after overflow);
division by an interval containing zero and the square root of an interval that
reaches below zero return ``(nan, nan)``.  The Python wrappers at the bottom of this
file validate input (finite, ``lo <= hi``) and raise ``ValueError``.

References
----------
.. [1] D. E. Knuth, The Art of Computer Programming, vol. 2, Sec. 4.2.2 (TwoSum).
.. [2] T. J. Dekker, "A floating-point technique for extending the available
   precision", Numer. Math. 18 (1971) 224-242 (TwoProduct, splitting).
.. [3] T. Ogita, S. M. Rump, S. Oishi, "Accurate sum and dot product",
   SIAM J. Sci. Comput. 26 (2005) 1955-1988 (conditions for exactness).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "iadd",
    "isub",
    "imul",
    "idiv",
    "isqr",
    "isqrt",
    "interval_add",
    "interval_sub",
    "interval_mul",
    "interval_div",
    "interval_sqr",
    "interval_sqrt",
    "check_interval",
]

_INF = np.inf
# Inlining (measured, 2 cores): numba-IR inlining (inline="always") of every helper made
# the cold compile of jamcert.verify 147 s; inlining only the four one-line rounding
# helpers below takes 9 s with the same run time (LLVM inlines the rest after linking):
# sparse interval Cholesky of a 10^4 grid 0.45 s either way, 0.64 s with no inlining.
# Veltkamp splitter 2^27 + 1 for binary64 (Dekker 1971, 53-bit significand).
_SPLITTER = 134217729.0
# TwoProduct is exact when nothing overflows (the split a * (2^27 + 1) needs
# |a| <= 2^996, Ogita-Rump-Oishi 2005, Sec. 3) and nothing underflows (Boldo:
# e_a + e_b >= e_min + 53 - 1 = -970).  We use it only far inside that range,
# factors in [2^-500, 2^500] and |a*b| >= 2^-969, and widen by one ulp elsewhere.
_SPLIT_MAX = 2.0**500
_SPLIT_MIN = 2.0**-500
_PROD_MIN = 2.0**-969


@numba.njit(cache=True, inline="always")
def _down(x):
    return np.nextafter(x, -_INF)


@numba.njit(cache=True, inline="always")
def _up(x):
    return np.nextafter(x, _INF)


@numba.njit(cache=True, inline="always")
def add_down(a, b):
    """Largest float <= a + b (exact real sum); NaN propagates."""
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    if e == 0.0 or (e > 0.0 and e < _INF):
        return s
    # e < 0, or e is not finite (s overflowed, an input is NaN / inf, or an
    # intermediate of TwoSum overflowed): widen by one ulp, which is always safe.
    return _down(s)


@numba.njit(cache=True, inline="always")
def add_up(a, b):
    """Smallest float >= a + b (exact real sum); NaN propagates."""
    s = a + b
    bb = s - a
    e = (a - (s - bb)) + (b - bb)
    if e == 0.0 or (e < 0.0 and e > -_INF):
        return s
    return _up(s)


@numba.njit(cache=True)
def _two_prod_err(a, b, p):
    """Exact error e of p = fl(a*b) (a*b = p + e), valid in the safe range only."""
    c = _SPLITTER * a
    a1 = c - (c - a)
    a2 = a - a1
    c = _SPLITTER * b
    b1 = c - (c - b)
    b2 = b - b1
    return a2 * b2 - (((p - a1 * b1) - a2 * b1) - a1 * b2)


@numba.njit(cache=True)
def _safe(a, b, ap):
    """True when Dekker's TwoProduct of a*b is exact (see _SPLIT_MAX)."""
    aa = abs(a)
    ab = abs(b)
    return ap >= _PROD_MIN and aa < _SPLIT_MAX and ab < _SPLIT_MAX and aa > _SPLIT_MIN and ab > _SPLIT_MIN


@numba.njit(cache=True)
def mul_down(a, b):
    """A float <= a * b (exact real product); NaN propagates."""
    p = a * b
    ap = abs(p)
    if p == 0.0:
        if a == 0.0 or b == 0.0:
            return p
        return _down(p)  # underflow to zero
    if _safe(a, b, ap):
        e = _two_prod_err(a, b, p)
        if e < 0.0:
            return _down(p)
        return p
    return _down(p)


@numba.njit(cache=True)
def mul_up(a, b):
    """A float >= a * b (exact real product); NaN propagates."""
    p = a * b
    ap = abs(p)
    if p == 0.0:
        if a == 0.0 or b == 0.0:
            return p
        return _up(p)
    if _safe(a, b, ap):
        e = _two_prod_err(a, b, p)
        if e > 0.0:
            return _up(p)
        return p
    return _up(p)


@numba.njit(cache=True)
def div_down(a, b):
    """A float <= a / b (b != 0)."""
    q = a / b
    if a == 0.0:
        return q  # 0 / b is exactly zero
    return _down(q)


@numba.njit(cache=True)
def div_up(a, b):
    """A float >= a / b (b != 0)."""
    q = a / b
    if a == 0.0:
        return q
    return _up(q)


@numba.njit(cache=True)
def iadd(alo, ahi, blo, bhi):
    """[a] + [b], outward rounded."""
    return add_down(alo, blo), add_up(ahi, bhi)


@numba.njit(cache=True)
def isub(alo, ahi, blo, bhi):
    """[a] - [b], outward rounded."""
    return add_down(alo, -bhi), add_up(ahi, -blo)


@numba.njit(cache=True)
def _hull4(l1, l2, l3, l4, h1, h2, h3, h4):
    """(min of l's, max of h's), or (nan, nan) when any of them is NaN."""
    t = l1 + l2 + l3 + l4 + h1 + h2 + h3 + h4  # NaN iff some term is NaN (or inf - inf)
    if t != t:
        return np.nan, np.nan
    lo = l1
    if l2 < lo:
        lo = l2
    if l3 < lo:
        lo = l3
    if l4 < lo:
        lo = l4
    hi = h1
    if h2 > hi:
        hi = h2
    if h3 > hi:
        hi = h3
    if h4 > hi:
        hi = h4
    return lo, hi


@numba.njit(cache=True)
def imul(alo, ahi, blo, bhi):
    """[a] * [b], outward rounded (all four endpoint products; zero-crossing safe)."""
    if alo >= 0.0 and blo >= 0.0:
        return mul_down(alo, blo), mul_up(ahi, bhi)
    if ahi <= 0.0 and bhi <= 0.0:
        return mul_down(ahi, bhi), mul_up(alo, blo)
    if alo >= 0.0 and bhi <= 0.0:
        return mul_down(ahi, blo), mul_up(alo, bhi)
    if ahi <= 0.0 and blo >= 0.0:
        return mul_down(alo, bhi), mul_up(ahi, blo)
    return _hull4(
        mul_down(alo, blo),
        mul_down(alo, bhi),
        mul_down(ahi, blo),
        mul_down(ahi, bhi),
        mul_up(alo, blo),
        mul_up(alo, bhi),
        mul_up(ahi, blo),
        mul_up(ahi, bhi),
    )


@numba.njit(cache=True)
def isqr(alo, ahi):
    """[a]^2 = {x^2 : x in [a]}, outward rounded (tighter than [a]*[a])."""
    if alo >= 0.0:
        return mul_down(alo, alo), mul_up(ahi, ahi)
    if ahi <= 0.0:
        return mul_down(ahi, ahi), mul_up(alo, alo)
    if alo != alo or ahi != ahi:
        return np.nan, np.nan
    m = max(-alo, ahi)
    return 0.0, mul_up(m, m)


@numba.njit(cache=True)
def idiv(alo, ahi, blo, bhi):
    """[a] / [b], outward rounded; (nan, nan) when 0 is in [b]."""
    if not (blo > 0.0 or bhi < 0.0):
        return np.nan, np.nan
    if alo != alo or ahi != ahi:
        return np.nan, np.nan
    return _hull4(
        div_down(alo, blo),
        div_down(alo, bhi),
        div_down(ahi, blo),
        div_down(ahi, bhi),
        div_up(alo, blo),
        div_up(alo, bhi),
        div_up(ahi, blo),
        div_up(ahi, bhi),
    )


@numba.njit(cache=True)
def sqrt_down(x):
    """A float <= sqrt(x) for x >= 0."""
    r = np.sqrt(x)
    if r == 0.0:
        return 0.0
    return _down(r)


@numba.njit(cache=True)
def sqrt_up(x):
    """A float >= sqrt(x) for x >= 0."""
    return _up(np.sqrt(x))


@numba.njit(cache=True)
def isqrt(alo, ahi):
    """sqrt([a]), outward rounded; (nan, nan) unless lo >= 0."""
    if not (alo >= 0.0):
        return np.nan, np.nan
    return sqrt_down(alo), sqrt_up(ahi)


# ---------------------------------------------------------------------------
# Array kernels (elementwise on 1-D contiguous arrays).
# ---------------------------------------------------------------------------


@numba.njit(cache=True)
def _add_arr(alo, ahi, blo, bhi, olo, ohi):
    for i in range(alo.size):
        olo[i], ohi[i] = iadd(alo[i], ahi[i], blo[i], bhi[i])


@numba.njit(cache=True)
def _sub_arr(alo, ahi, blo, bhi, olo, ohi):
    for i in range(alo.size):
        olo[i], ohi[i] = isub(alo[i], ahi[i], blo[i], bhi[i])


@numba.njit(cache=True)
def _mul_arr(alo, ahi, blo, bhi, olo, ohi):
    for i in range(alo.size):
        olo[i], ohi[i] = imul(alo[i], ahi[i], blo[i], bhi[i])


@numba.njit(cache=True)
def _div_arr(alo, ahi, blo, bhi, olo, ohi):
    for i in range(alo.size):
        olo[i], ohi[i] = idiv(alo[i], ahi[i], blo[i], bhi[i])


@numba.njit(cache=True)
def _sqr_arr(alo, ahi, olo, ohi):
    for i in range(alo.size):
        olo[i], ohi[i] = isqr(alo[i], ahi[i])


@numba.njit(cache=True)
def _sqrt_arr(alo, ahi, olo, ohi):
    for i in range(alo.size):
        olo[i], ohi[i] = isqrt(alo[i], ahi[i])


@numba.njit(cache=True)
def midrad_to_lohi(mid, rad, lo, hi):
    """[mid - rad, mid + rad] outward rounded, elementwise (rad >= 0)."""
    for i in range(mid.size):
        lo[i] = add_down(mid[i], -rad[i])
        hi[i] = add_up(mid[i], rad[i])


@numba.njit(cache=True)
def lohi_to_midrad(lo, hi, mid, rad):
    """A (mid, rad) pair with [lo, hi] inside [mid - rad, mid + rad], elementwise."""
    for i in range(lo.size):
        m = 0.5 * lo[i] + 0.5 * hi[i]  # scaling by 0.5 is exact above the subnormals
        if not (m >= lo[i] and m <= hi[i]):
            m = lo[i]
        mid[i] = m
        rad[i] = max(add_up(hi[i], -m), add_up(m, -lo[i]))


# ---------------------------------------------------------------------------
# Python boundary.
# ---------------------------------------------------------------------------


def check_interval(lo, hi, name: str = "interval"):
    """Validate an interval array pair and return them as contiguous float64 arrays.

    Raises
    ------
    ValueError
        If shapes differ, an endpoint is NaN or infinite, or ``lo > hi`` somewhere.
    """
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    if lo.shape != hi.shape:
        raise ValueError(f"{name}: lo.shape {lo.shape} != hi.shape {hi.shape}")
    bad = ~(np.isfinite(lo) & np.isfinite(hi))
    if bad.any():
        i = int(np.flatnonzero(bad.ravel())[0])
        raise ValueError(
            f"{name}: endpoints must be finite; entry {i} is [{lo.ravel()[i]!r}, {hi.ravel()[i]!r}]"
        )
    inv = lo > hi
    if inv.any():
        i = int(np.flatnonzero(inv.ravel())[0])
        raise ValueError(f"{name}: lo > hi at entry {i}: [{lo.ravel()[i]!r}, {hi.ravel()[i]!r}]")
    return lo, hi


def _binary(kernel, a, b, what):
    alo, ahi = check_interval(*a, name=f"{what}: a")
    blo, bhi = check_interval(*b, name=f"{what}: b")
    alo, blo = np.broadcast_arrays(alo, blo)
    ahi, bhi = np.broadcast_arrays(ahi, bhi)
    shape = alo.shape
    args = [np.ascontiguousarray(x).ravel() for x in (alo, ahi, blo, bhi)]
    olo = np.empty(args[0].size)
    ohi = np.empty(args[0].size)
    kernel(*args, olo, ohi)
    return olo.reshape(shape), ohi.reshape(shape)


def _unary(kernel, a, what):
    alo, ahi = check_interval(*a, name=f"{what}: a")
    shape = alo.shape
    olo = np.empty(alo.size)
    ohi = np.empty(alo.size)
    kernel(alo.ravel(), ahi.ravel(), olo, ohi)
    return olo.reshape(shape), ohi.reshape(shape)


def interval_add(a, b):
    """Elementwise ``[a] + [b]``; ``a`` and ``b`` are ``(lo, hi)`` array pairs."""
    return _binary(_add_arr, a, b, "interval_add")


def interval_sub(a, b):
    """Elementwise ``[a] - [b]``."""
    return _binary(_sub_arr, a, b, "interval_sub")


def interval_mul(a, b):
    """Elementwise ``[a] * [b]``."""
    return _binary(_mul_arr, a, b, "interval_mul")


def interval_div(a, b):
    """Elementwise ``[a] / [b]``.

    Raises
    ------
    ValueError
        If some ``[b]`` contains zero.
    """
    blo, bhi = check_interval(*b, name="interval_div: b")
    zero = ~((blo > 0) | (bhi < 0))
    if zero.any():
        i = int(np.flatnonzero(zero.ravel())[0])
        raise ValueError(
            f"interval_div: divisor b contains zero at entry {i}: [{blo.ravel()[i]!r}, {bhi.ravel()[i]!r}]"
        )
    return _binary(_div_arr, a, (blo, bhi), "interval_div")


def interval_sqr(a):
    """Elementwise ``{x**2 : x in [a]}``."""
    return _unary(_sqr_arr, a, "interval_sqr")


def interval_sqrt(a):
    """Elementwise ``sqrt([a])``.

    Raises
    ------
    ValueError
        If some ``[a]`` has ``lo < 0``.
    """
    alo, ahi = check_interval(*a, name="interval_sqrt: a")
    neg = alo < 0
    if neg.any():
        i = int(np.flatnonzero(neg.ravel())[0])
        raise ValueError(
            f"interval_sqrt: argument reaches below zero at entry {i}: "
            f"[{alo.ravel()[i]!r}, {ahi.ravel()[i]!r}]"
        )
    return _unary(_sqrt_arr, (alo, ahi), "interval_sqrt")
