"""Interval arithmetic kernels against exact rational arithmetic and mpmath.

Reference: fractions.Fraction (exact, covers subnormals) and mpmath with directed
rounding at 53 bits (normal range only: mpmath has an unbounded exponent).
"""

from fractions import Fraction

import mpmath
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from jamcert.verify import (
    check_interval,
    interval_add,
    interval_div,
    interval_mul,
    interval_sqr,
    interval_sqrt,
    interval_sub,
)
from jamcert.verify.interval import iadd, idiv, imul, isqr, isqrt, isub

# Deterministic hypothesis profile (scipy's conftest style): same examples every run.
DET = settings(derandomize=True, max_examples=200, deadline=None)

TINY = 5e-324  # smallest subnormal
BIG = np.finfo(float).max

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
# magnitudes that keep products and quotients finite
moderate = st.floats(min_value=-1e150, max_value=1e150, allow_nan=False, width=64)
special = st.sampled_from(
    [
        0.0,
        -0.0,
        TINY,
        -TINY,
        2.2250738585072014e-308,
        1.0,
        -1.0,
        0.1,
        3.0,
        1e300,
        -1e300,
        2.0**-1070,
        1.0 + 2.0**-52,
    ]
)
vals = st.one_of(moderate, special)


def naive_interval(op, a, b=None):
    """Exact (Fraction) hull of op over the endpoint combinations (monotone ops)."""
    fa = [Fraction(a[0]), Fraction(a[1])]
    if op == "sqr":
        pts = [x * x for x in fa]
        lo = Fraction(0) if fa[0] <= 0 <= fa[1] else min(pts)
        return lo, max(pts)
    fb = [Fraction(b[0]), Fraction(b[1])]
    f = {
        "add": lambda x, y: x + y,
        "sub": lambda x, y: x - y,
        "mul": lambda x, y: x * y,
        "div": lambda x, y: x / y,
    }[op]
    if op == "sub":
        pts = [fa[0] - fb[1], fa[1] - fb[0]]
    else:
        pts = [f(x, y) for x in fa for y in fb]
    return min(pts), max(pts)


def interval(x, y):
    return (min(x, y), max(x, y))


def contains(lohi, exact):
    lo, hi = lohi
    return Fraction(lo) <= exact[0] and exact[1] <= Fraction(hi)


def _rd(fr):
    """Largest float <= the rational fr (Fraction.__float__ rounds to nearest)."""
    x = float(fr)
    if Fraction(x) > fr:
        x = np.nextafter(x, -np.inf)
    return x


def _ru(fr):
    x = float(fr)
    if Fraction(x) < fr:
        x = np.nextafter(x, np.inf)
    return x


def tight(lohi, exact, ulps=1):
    """Each endpoint is at most `ulps` floats beyond the directed rounding of the exact value."""
    lo, hi = lohi
    lo_ref, hi_ref = _rd(exact[0]), _ru(exact[1])
    for _ in range(ulps):
        lo_ref = np.nextafter(lo_ref, -np.inf)
        hi_ref = np.nextafter(hi_ref, np.inf)
    return lo >= lo_ref, hi <= hi_ref


@DET
@given(vals, vals, vals, vals)
def test_add_sub_mul_enclose_exact(a0, a1, b0, b1):
    a, b = interval(a0, a1), interval(b0, b1)
    for name, k in (("add", iadd), ("sub", isub), ("mul", imul)):
        r2 = k(*a, *b)
        if not (np.isfinite(r2[0]) and np.isfinite(r2[1])):
            continue
        ex = naive_interval(name, a, b)
        assert contains(r2, ex), (name, a, b, r2)
        lo_t, hi_t = tight(r2, ex)
        assert lo_t and hi_t, (name, a, b, r2, ex)


@DET
@given(vals, vals, vals, vals)
def test_div_encloses_exact(a0, a1, b0, b1):
    a, b = interval(a0, a1), interval(b0, b1)
    r = idiv(*a, *b)
    if b[0] <= 0.0 <= b[1]:
        assert np.isnan(r[0]) and np.isnan(r[1])
        return
    if not (np.isfinite(r[0]) and np.isfinite(r[1])):
        return
    ex = naive_interval("div", a, b)
    assert contains(r, ex)
    assert all(tight(r, ex, ulps=1))


@DET
@given(vals, vals)
def test_sqr_and_sqrt(a0, a1):
    a = interval(a0, a1)
    r = isqr(*a)
    if np.isfinite(r[1]):
        assert contains(r, naive_interval("sqr", a))
    if a[0] >= 0:
        lo, hi = isqrt(*a)
        assert Fraction(lo) ** 2 <= Fraction(a[0])
        assert Fraction(hi) ** 2 >= Fraction(a[1])
        # one ulp from the correctly rounded root at most
        assert lo >= np.nextafter(np.sqrt(a[0]), -np.inf)
        assert hi <= np.nextafter(np.sqrt(a[1]), np.inf)
    else:
        assert np.isnan(isqrt(*a)[0])


@DET
@given(
    st.floats(min_value=1e-100, max_value=1e100),
    st.floats(min_value=1e-100, max_value=1e100),
    st.booleans(),
    st.booleans(),
)
def test_against_mpmath_directed_rounding(x, y, negate, negate_x):
    """Inside TwoProduct's exact range (factors in [2^-500, 2^500], see _interval)."""
    x = -x if negate_x else x
    """Lower endpoint is RD(exact) or its predecessor; upper is RU(exact) or its successor."""
    y = -y if negate else y
    mpmath.mp.prec = 53
    for name, k, fop in (
        ("add", iadd, mpmath.fadd),
        ("sub", isub, mpmath.fsub),
        ("mul", imul, mpmath.fmul),
        ("div", idiv, mpmath.fdiv),
    ):
        lo, hi = k(x, x, y, y)
        rd = float(fop(x, y, rounding="f"))
        ru = float(fop(x, y, rounding="c"))
        assert lo in (rd, np.nextafter(rd, -np.inf)), (name, x, y)
        assert hi in (ru, np.nextafter(ru, np.inf)), (name, x, y)
        if name in ("add", "sub", "mul"):
            # TwoSum / TwoProduct make these tight: exactly RD and RU
            assert (lo, hi) == (rd, ru), (name, x, y, lo, hi, rd, ru)


def test_exact_results_are_not_widened():
    assert idiv(0.0, 0.0, 3.0, 3.0) == (0.0, 0.0)
    assert iadd(1.0, 1.0, 2.0, 2.0) == (3.0, 3.0)
    assert imul(3.0, 3.0, 2.0, 2.0) == (6.0, 6.0)
    assert isub(0.5, 0.5, 0.25, 0.25) == (0.25, 0.25)
    assert imul(0.0, 0.0, -7.0, 5.0) == (0.0, 0.0)


def test_zero_crossing_multiplication():
    lo, hi = imul(-2.0, 3.0, -5.0, 7.0)
    assert (lo, hi) == (-15.0, 21.0)
    lo, hi = imul(-2.0, 3.0, 1.0, 1.0)
    assert (lo, hi) == (-2.0, 3.0)
    assert isqr(-3.0, 2.0) == (0.0, 9.0)
    assert isqr(-3.0, -2.0) == (4.0, 9.0)


def test_subnormal_and_underflow():
    # product underflowing to zero must not be reported as exactly zero
    lo, hi = imul(TINY, TINY, TINY, TINY)
    assert lo < 0.0 < hi or (lo <= 0.0 and hi > 0.0)
    assert hi == TINY
    lo, hi = imul(1e-200, 1e-200, 1e-200, 1e-200)
    assert lo <= 0.0 < hi
    # subnormal sums are exact
    assert iadd(TINY, TINY, TINY, TINY) == (2 * TINY, 2 * TINY)
    lo, hi = idiv(TINY, TINY, 3.0, 3.0)
    assert lo <= 0.0 and hi >= TINY


def test_overflow_widens_to_infinity():
    lo, hi = iadd(BIG, BIG, BIG, BIG)
    assert hi == np.inf and lo == BIG
    lo, hi = imul(1e200, 1e200, 1e200, 1e200)
    assert hi == np.inf and lo == BIG


def test_nan_is_the_failure_flag_in_kernels():
    nan = np.nan
    assert np.isnan(imul(nan, 1.0, 1.0, 2.0)[0])
    assert np.isnan(imul(-1.0, 1.0, nan, 2.0)[1])
    assert np.isnan(idiv(1.0, 2.0, -1.0, 1.0)[0])
    assert np.isnan(idiv(1.0, 2.0, 0.0, 1.0)[0])
    assert np.isnan(isqrt(-1e-300, 1.0)[0])
    assert np.isnan(iadd(nan, 1.0, 1.0, 1.0)[0])


def test_array_wrappers_match_scalar_kernels():
    rng = np.random.default_rng(0)
    a = np.sort(rng.standard_normal((2, 50)), axis=0)
    b = np.sort(rng.standard_normal((2, 50)), axis=0) + 3.0
    for fn, k in (
        (interval_add, iadd),
        (interval_sub, isub),
        (interval_mul, imul),
        (interval_div, idiv),
    ):
        lo, hi = fn((a[0], a[1]), (b[0], b[1]))
        for i in range(50):
            assert (lo[i], hi[i]) == k(a[0, i], a[1, i], b[0, i], b[1, i])
    lo, hi = interval_sqr((a[0], a[1]))
    assert np.all(lo >= 0) and np.all(lo <= hi)
    lo, hi = interval_sqrt((np.abs(a[0]), np.abs(a[0]) + 1))
    assert np.all(lo * lo <= np.abs(a[0]))


@pytest.mark.parametrize(
    "lo, hi, match",
    [
        (np.nan, 1.0, "finite"),
        (0.0, np.inf, "finite"),
        (-np.inf, 0.0, "finite"),
        (2.0, 1.0, "lo > hi"),
    ],
)
def test_boundary_rejects_bad_intervals(lo, hi, match):
    with pytest.raises(ValueError, match=match):
        check_interval(np.array([lo]), np.array([hi]), name="x")
    with pytest.raises(ValueError, match="interval_add: a"):
        interval_add((np.array([lo]), np.array([hi])), (np.zeros(1), np.zeros(1)))


def test_boundary_rejects_zero_divisor_and_negative_sqrt():
    with pytest.raises(ValueError, match="contains zero"):
        interval_div((np.ones(1), np.ones(1)), (np.array([-1.0]), np.array([1.0])))
    with pytest.raises(ValueError, match="below zero"):
        interval_sqrt((np.array([-1.0]), np.array([1.0])))
    with pytest.raises(ValueError, match="shape"):
        check_interval(np.zeros(2), np.zeros(3))
