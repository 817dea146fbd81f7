"""Rigorous enclosures of the PW derivatives (ζ gradient and Hessian) from the stored geometry.

:mod:`jamcert.geometry.pw` computes A = ∇ζ and the per-contact Hessians ∇²ζ in floating
point.  The kernels here enclose the *exact* values — those defined by the stored float
centres, semiaxes and orientations, taken as exact real numbers — in intervals, so that
a proof about H_k = k A Aᵀ − H(f) made with the radii they give covers the exact matrix.
Notation as in :mod:`jamcert.geometry.pw` (r = r_B − r_A, P = X⁻¹, Y(λ) = λP_B + (1−λ)P_A,
G = Y⁻¹, n = G r, F(λ) = λ(1−λ) rᵀGr − 1).

1. **Inputs.**  P = c I + Σ_k (a_k² − c) R_k R_kᵀ with c = a_m² (m the median semiaxis)
   — an identity of R Rᵀ = I, exact for disks and spheres and one rank-one term for
   spheroids — with a_k² − a_m² = (a_k − a_m)(a_k + a_m) (exactly zero for equal axes).
   2D: R_0 = (cos θ, sin θ) enclosed by :func:`iv_cos_sin` (Cody–Waite reduction by
   π/2 split in two 33-bit floats plus an interval tail, then Taylor series with an
   interval remainder: no libm accuracy assumption).  3D: R is the rotation of the unit
   quaternion q/|q| (the stored q need not have norm exactly 1):
   R = I + (2/|q|²)[…], a rational function of q, evaluated in intervals.  Periodic
   images r_j + Λᵀn are summed in intervals.
2. **λ\\*.**  F is strictly concave on [0, 1] (Perram & Wertheim 1985), so the
   maximiser is the unique zero of F'.  From the float λ₀ (:func:`pw_lambda`) the interval
   Newton operator N = λ₀ − F'(λ₀)/F''(Λ) on Λ = [λ₀ − δ, λ₀ + δ] ⊂ (0, 1) is formed,
   with F'(λ₀) enclosed over the input boxes and F''(Λ) < 0 over Λ and the boxes.  When
   N ⊆ Λ, F' has exactly one zero in Λ and it lies in N (Moore 1966; Neumaier 1990,
   Thm. 5.1.7) — for every geometry in the input boxes, in particular the stored one.
3. **Derivatives.**  The gradient and Hessian formulas of :mod:`jamcert.geometry.pw` are
   rational in λ, r, P_A, P_B; evaluated in interval arithmetic with λ ∈ N they enclose
   the exact derivatives at the exact λ\\*.  The rotation terms use the identities
   (u_i = L_i n, p = P n, t_i = L_i p)

       ∂_iP n = t_i − P u_i,    nᵀ ∂_i∂_jP n = 2 u_iᵀ P u_j − u_i·t_j − u_j·t_i,

   where multiplication by a generator L_i is an exact signed permutation.
4. **Projection.**  Reduced blocks Tᵀ H T and gradients Tᵀ g with the DOF bases T in
   intervals (selections are exact; spheroid rotation columns are columns of the exact R).

Every kernel is pure (numba, ``cache=True``, never fastmath) and reports failure by a
flag.  Arithmetic is :mod:`jamcert.verify.interval` (outward rounding by error-free
transformations in round-to-nearest; no change of rounding mode).
"""

from fractions import Fraction
from math import factorial

import numba as nb
import numpy as np

from ..geometry.pw import FLAG_OK, pw_lambda
from ..geometry.pw import inv_sym as float_inv_sym
from ..packing import n_rotations
from ..tolerances import IV_COS_SIN_MAX_ARG, IV_NEWTON_RADIUS0, IV_NEWTON_RADIUS_GROWTH, IV_NEWTON_TRIES
from . import interval as _iv
from .interval import add_down, add_up, mul_up

_jit = nb.njit(cache=True, nogil=True)

# packing.n_rotations is plain Python; the kernels below call this compiled copy of it
# (a plain-Python call inside @njit fails to type).
_n_rotations = _jit(n_rotations)


# Plain (non-inline) wrappers of the interval kernels: numba's inliner rejects calls with
# *args, which keep the formulas below readable; LLVM still inlines these small bodies.
@_jit
def iadd(alo, ahi, blo, bhi):
    return _iv.iadd(alo, ahi, blo, bhi)


@_jit
def isub(alo, ahi, blo, bhi):
    return _iv.isub(alo, ahi, blo, bhi)


@_jit
def imul(alo, ahi, blo, bhi):
    return _iv.imul(alo, ahi, blo, bhi)


@_jit
def idiv(alo, ahi, blo, bhi):
    return _iv.idiv(alo, ahi, blo, bhi)


@_jit
def isqr(alo, ahi):
    return _iv.isqr(alo, ahi)

#: Flags of the enclosure kernels (0 = success).
IV_OK = 0
IV_LAMBDA_FLOAT = 1  # the float λ₀ failed (coincident centres / no convergence)
IV_NEWTON = 2  # interval Newton could not prove the enclosure of λ*
IV_SINGULAR = 3  # an interval Y(λ) or F'' could not be shown nonsingular / negative
IV_NAN = 4  # a NaN or infinity appeared in the output

# π/2 = PIO2_1 + PIO2_2 + t3 with t3 ∈ [PIO2_3LO, PIO2_3HI] (fdlibm's 33-bit splits:
# k·PIO2_1 and k·PIO2_2 are exact for |k| < 2^20; the tail bounds were computed with
# mpmath at 80 digits and are re-checked in tests/test_pw_interval.py).
PIO2_1 = float.fromhex("0x1.921fb54400000p+0")
PIO2_2 = float.fromhex("0x1.0b4611a600000p-34")
PIO2_3LO = float.fromhex("0x1.3198a2e037073p-69")
PIO2_3HI = float.fromhex("0x1.3198a2e037074p-69")

#: Taylor terms of sin/cos on |t| ≤ π/4: remainders t²¹/21! and t²⁰/20! are < 1e-20.
N_TAYLOR = 10


def _recip_factorial_bounds(odd):
    """Float bounds lo ≤ 1/(2j + odd)! ≤ hi for j < N_TAYLOR (exact rationals rounded out)."""
    lo = np.empty(N_TAYLOR)
    hi = np.empty(N_TAYLOR)
    for j in range(N_TAYLOR):
        q = Fraction(1, factorial(2 * j + odd))
        f = float(q)
        lo[j] = f if Fraction(f) <= q else np.nextafter(f, -np.inf)
        hi[j] = f if Fraction(f) >= q else np.nextafter(f, np.inf)
    return lo, hi


_SIN_LO, _SIN_HI = _recip_factorial_bounds(1)
_COS_LO, _COS_HI = _recip_factorial_bounds(0)
# 1/(2n+1)! and 1/(2n)! rounded up, for the remainders.
_SIN_REM = float(np.nextafter(float(Fraction(1, factorial(2 * N_TAYLOR + 1))), np.inf))
_COS_REM = float(np.nextafter(float(Fraction(1, factorial(2 * N_TAYLOR))), np.inf))


# ---------------------------------------------------------------------------------------
# scalar helpers
# ---------------------------------------------------------------------------------------


@_jit
def _series(xlo, xhi, clo, chi):
    """Σ_j (−1)^j c_j x^j by interval Horner (x = t² ≥ 0)."""
    n = clo.shape[0]
    sg = 1.0 if (n - 1) % 2 == 0 else -1.0
    if sg > 0:
        alo, ahi = clo[n - 1], chi[n - 1]
    else:
        alo, ahi = -chi[n - 1], -clo[n - 1]
    for j in range(n - 2, -1, -1):
        alo, ahi = imul(alo, ahi, xlo, xhi)
        if j % 2 == 0:
            alo, ahi = iadd(alo, ahi, clo[j], chi[j])
        else:
            alo, ahi = isub(alo, ahi, clo[j], chi[j])
    return alo, ahi


@_jit
def _pow_up(x, k):
    """A float ≥ x^k for x ≥ 0."""
    p = 1.0
    for _ in range(k):
        p = mul_up(p, x)
    return p


@_jit
def iv_cos_sin(theta):
    """Rigorous enclosures of cos θ and sin θ for a float θ (|θ| < IV_COS_SIN_MAX_ARG = 1e6).

    Cody–Waite reduction t = θ − k π/2 in interval arithmetic (π/2 = c₁ + c₂ + [c₃]),
    then Taylor polynomials of degree 2·N_TAYLOR − 1 with the Lagrange remainder bound
    |t|^m / m! added as an interval.

    Returns
    -------
    clo, chi, slo, shi : float
        NaN when |θ| is out of range.
    """
    if not (abs(theta) < IV_COS_SIN_MAX_ARG):
        return np.nan, np.nan, np.nan, np.nan
    k = np.floor(theta / 1.5707963267948966 + 0.5)
    tlo, thi = isub(theta, theta, *imul(k, k, PIO2_1, PIO2_1))
    tlo, thi = isub(tlo, thi, *imul(k, k, PIO2_2, PIO2_2))
    tlo, thi = isub(tlo, thi, *imul(k, k, PIO2_3LO, PIO2_3HI))
    xlo, xhi = isqr(tlo, thi)
    tm = max(abs(tlo), abs(thi))
    # sin t = t − t x Σ_{j≥1} (−1)^{j−1} x^{j−1}/(2j+1)! + R_s,  |R_s| ≤ |t|^{2n+1}/(2n+1)!
    # (the leading term is added last, to the small correction: ~1 ulp instead of ~4)
    plo, phi = _series(xlo, xhi, _SIN_LO[1:], _SIN_HI[1:])
    plo, phi = imul(*imul(tlo, thi, xlo, xhi), plo, phi)
    rs = mul_up(_pow_up(tm, 2 * N_TAYLOR + 1), _SIN_REM)
    slo, shi = isub(tlo, thi, add_down(plo, -rs), add_up(phi, rs))
    # cos t = 1 − x Σ_{j≥1} (−1)^{j−1} x^{j−1}/(2j)! + R_c,  |R_c| ≤ |t|^{2n}/(2n)!
    plo, phi = _series(xlo, xhi, _COS_LO[1:], _COS_HI[1:])
    plo, phi = imul(xlo, xhi, plo, phi)
    rc = mul_up(_pow_up(tm, 2 * N_TAYLOR), _COS_REM)
    clo, chi = isub(1.0, 1.0, add_down(plo, -rc), add_up(phi, rc))
    q = int(k) % 4
    if q == 0:
        out = (clo, chi, slo, shi)
    elif q == 1:
        out = (-shi, -slo, clo, chi)
    elif q == 2:
        out = (-chi, -clo, -shi, -slo)
    else:
        out = (slo, shi, -chi, -clo)
    return max(out[0], -1.0), min(out[1], 1.0), max(out[2], -1.0), min(out[3], 1.0)



# ---------------------------------------------------------------------------------------
# small interval linear algebra: an interval array has a trailing axis (lo, hi)
# ---------------------------------------------------------------------------------------


@_jit
def _matvec(M, v, out):
    d = v.shape[0]
    for i in range(d):
        lo = 0.0
        hi = 0.0
        for j in range(d):
            plo, phi = imul(M[i, j, 0], M[i, j, 1], v[j, 0], v[j, 1])
            lo, hi = iadd(lo, hi, plo, phi)
        out[i, 0] = lo
        out[i, 1] = hi


@_jit
def _dot(u, v):
    lo = 0.0
    hi = 0.0
    for j in range(u.shape[0]):
        plo, phi = imul(u[j, 0], u[j, 1], v[j, 0], v[j, 1])
        lo, hi = iadd(lo, hi, plo, phi)
    return lo, hi


@_jit
def _gen_apply(i, v, out):
    """out = L_i v (exact: a signed permutation); 2D L = [[0, −1], [1, 0]], 3D L_i v = e_i × v."""
    d = v.shape[0]
    if d == 2:
        out[0, 0], out[0, 1] = -v[1, 1], -v[1, 0]
        out[1, 0], out[1, 1] = v[0, 0], v[0, 1]
        return
    j = (i + 1) % 3
    k = (i + 2) % 3
    # (e_i × v)_i = 0, (e_i × v)_j = −v_k, (e_i × v)_k = v_j
    out[i, 0], out[i, 1] = 0.0, 0.0
    out[j, 0], out[j, 1] = -v[k, 1], -v[k, 0]
    out[k, 0], out[k, 1] = v[j, 0], v[j, 1]


@_jit
def _mul2(alo, ahi, blo, bhi, clo, chi, dlo, dhi):
    """[a][b] − [c][d]."""
    plo, phi = imul(alo, ahi, blo, bhi)
    qlo, qhi = imul(clo, chi, dlo, dhi)
    return isub(plo, phi, qlo, qhi)


@_jit
def _e(M, a, b):
    return M[a, b, 0], M[a, b, 1]


@_jit
def _inv_sym(Y, G):
    """G ⊇ Y⁻¹ for every symmetric matrix in the interval matrix Y; returns False if singular."""
    d = Y.shape[0]
    if d == 2:
        dlo, dhi = imul(Y[0, 0, 0], Y[0, 0, 1], Y[1, 1, 0], Y[1, 1, 1])
        qlo, qhi = isqr(Y[0, 1, 0], Y[0, 1, 1])
        dlo, dhi = isub(dlo, dhi, qlo, qhi)
        if not dlo > 0.0:
            return False
        ilo, ihi = idiv(1.0, 1.0, dlo, dhi)
        G[0, 0, 0], G[0, 0, 1] = imul(Y[1, 1, 0], Y[1, 1, 1], ilo, ihi)
        G[1, 1, 0], G[1, 1, 1] = imul(Y[0, 0, 0], Y[0, 0, 1], ilo, ihi)
        lo, hi = imul(Y[0, 1, 0], Y[0, 1, 1], ilo, ihi)
        G[0, 1, 0], G[0, 1, 1] = -hi, -lo
        G[1, 0, 0], G[1, 0, 1] = -hi, -lo
        return True
    y = Y
    c00 = isub(*imul(*_e(y, 1, 1), *_e(y, 2, 2)), *isqr(*_e(y, 1, 2)))
    c11 = isub(*imul(*_e(y, 0, 0), *_e(y, 2, 2)), *isqr(*_e(y, 0, 2)))
    c22 = isub(*imul(*_e(y, 0, 0), *_e(y, 1, 1)), *isqr(*_e(y, 0, 1)))
    c01 = _mul2(*_e(y, 1, 2), *_e(y, 0, 2), *_e(y, 0, 1), *_e(y, 2, 2))
    c02 = _mul2(*_e(y, 0, 1), *_e(y, 1, 2), *_e(y, 1, 1), *_e(y, 0, 2))
    c12 = _mul2(*_e(y, 0, 2), *_e(y, 0, 1), *_e(y, 0, 0), *_e(y, 1, 2))
    dlo, dhi = imul(*_e(y, 0, 0), *c00)
    dlo, dhi = iadd(dlo, dhi, *imul(*_e(y, 0, 1), *c01))
    dlo, dhi = iadd(dlo, dhi, *imul(*_e(y, 0, 2), *c02))
    if not dlo > 0.0:
        return False
    ilo, ihi = idiv(1.0, 1.0, dlo, dhi)
    cof = ((0, 0, c00), (1, 1, c11), (2, 2, c22), (0, 1, c01), (0, 2, c02), (1, 2, c12))
    for a, b, c in cof:
        lo, hi = imul(c[0], c[1], ilo, ihi)
        G[a, b, 0], G[a, b, 1] = lo, hi
        G[b, a, 0], G[b, a, 1] = lo, hi
    return True


# ---------------------------------------------------------------------------------------
# inputs: shape matrices and separations
# ---------------------------------------------------------------------------------------


@_jit
def _median_index(a):
    d = a.shape[0]
    if d == 2:
        return 1
    i0, i1, i2 = 0, 1, 2
    if (a[i0] <= a[i1] <= a[i2]) or (a[i2] <= a[i1] <= a[i0]):
        return i1
    if (a[i1] <= a[i0] <= a[i2]) or (a[i2] <= a[i0] <= a[i1]):
        return i0
    return i2


@_jit
def _shape_from_rotation(R, a, P):
    """P ⊇ R diag(a²) Rᵀ = a_m² I + Σ_k (a_k − a_m)(a_k + a_m) R_k R_kᵀ, R an interval rotation."""
    d = a.shape[0]
    m = _median_index(a)
    clo, chi = isqr(a[m], a[m])
    for i in range(d):
        for j in range(d):
            if i == j:
                P[i, j, 0], P[i, j, 1] = clo, chi
            else:
                P[i, j, 0], P[i, j, 1] = 0.0, 0.0
    for k in range(d):
        if k == m or a[k] == a[m]:
            continue
        elo, ehi = imul(*isub(a[k], a[k], a[m], a[m]), *iadd(a[k], a[k], a[m], a[m]))
        for i in range(d):
            for j in range(i, d):
                plo, phi = imul(R[i, k, 0], R[i, k, 1], R[j, k, 0], R[j, k, 1])
                plo, phi = imul(elo, ehi, plo, phi)
                lo, hi = iadd(P[i, j, 0], P[i, j, 1], plo, phi)
                P[i, j, 0], P[i, j, 1] = lo, hi
                P[j, i, 0], P[j, i, 1] = lo, hi


@_jit
def iv_rotations(dim, orientations):
    """Interval rotation matrices (N, d, d, 2) from angles (2D) or quaternions (3D).

    Returns the rotations and a flag array (nonzero where an angle is out of range).
    """
    n = orientations.shape[0]
    R = np.zeros((n, dim, dim, 2))
    flag = np.zeros(n, dtype=np.int64)
    for p in range(n):
        if dim == 2:
            clo, chi, slo, shi = iv_cos_sin(orientations[p, 0])
            if clo != clo:
                flag[p] = IV_NAN
            R[p, 0, 0, 0], R[p, 0, 0, 1] = clo, chi
            R[p, 1, 0, 0], R[p, 1, 0, 1] = slo, shi
            R[p, 0, 1, 0], R[p, 0, 1, 1] = -shi, -slo
            R[p, 1, 1, 0], R[p, 1, 1, 1] = clo, chi
            continue
        w, x, y, z = orientations[p, 0], orientations[p, 1], orientations[p, 2], orientations[p, 3]
        nlo, nhi = isqr(w, w)
        for v in (x, y, z):
            nlo, nhi = iadd(nlo, nhi, *isqr(v, v))
        slo, shi = idiv(2.0, 2.0, nlo, nhi)  # 2 / |q|²
        # R = I + (2/|q|²) M with M from the unit-quaternion formula
        xx = isqr(x, x)
        yy = isqr(y, y)
        zz = isqr(z, z)
        xy = imul(x, x, y, y)
        xz = imul(x, x, z, z)
        yz = imul(y, y, z, z)
        wx = imul(w, w, x, x)
        wy = imul(w, w, y, y)
        wz = imul(w, w, z, z)
        ms = (
            (0, 0, isub(0.0, 0.0, *iadd(*yy, *zz))),
            (1, 1, isub(0.0, 0.0, *iadd(*xx, *zz))),
            (2, 2, isub(0.0, 0.0, *iadd(*xx, *yy))),
            (0, 1, isub(*xy, *wz)),
            (1, 0, iadd(*xy, *wz)),
            (0, 2, iadd(*xz, *wy)),
            (2, 0, isub(*xz, *wy)),
            (1, 2, isub(*yz, *wx)),
            (2, 1, iadd(*yz, *wx)),
        )
        for i, j, mm in ms:
            lo, hi = imul(slo, shi, mm[0], mm[1])
            if i == j:
                lo, hi = iadd(1.0, 1.0, lo, hi)
            R[p, i, j, 0], R[p, i, j, 1] = lo, hi
    return R, flag


@_jit
def iv_shape_matrices(R, semiaxes):
    """Interval X⁻¹ = R diag(a²) Rᵀ, (N, d, d, 2), from interval rotations (N, d, d, 2)."""
    n, d = semiaxes.shape
    P = np.zeros((n, d, d, 2))
    for p in range(n):
        _shape_from_rotation(R[p], semiaxes[p], P[p])
    return P


@_jit
def iv_separations(centers, i, j, image, box):
    """Interval r = r_j + Λᵀ n − r_i, (M, d, 2); ``box`` (d, d) rows (zeros when not periodic)."""
    m = i.shape[0]
    d = centers.shape[1]
    r = np.zeros((m, d, 2))
    for c in range(m):
        for k in range(d):
            lo, hi = centers[j[c], k], centers[j[c], k]
            for q in range(d):
                if image[c, q] != 0:
                    nq = float(image[c, q])
                    lo, hi = iadd(lo, hi, *imul(nq, nq, box[q, k], box[q, k]))
            lo, hi = isub(lo, hi, centers[i[c], k], centers[i[c], k])
            r[c, k, 0], r[c, k, 1] = lo, hi
    return r


# ---------------------------------------------------------------------------------------
# λ* by interval Newton, and the derivative formulas
# ---------------------------------------------------------------------------------------


@_jit
def _mag(x):
    """max |v| over the interval x = (lo, hi)."""
    return max(abs(x[0]), abs(x[1]))


@_jit
def _refined_inverse(Y, Gc, G, Gt):
    """G ⊇ Y⁻¹ as Gt + Gc (I − Y Gt): Gt a float approximate inverse, Gc ⊇ Y⁻¹ (crude).

    Y⁻¹ = Gt + Y⁻¹(I − Y Gt) exactly; the residual E = I − Y Gt is tiny, so the width of
    G is |Gc|·width(E) — the true sensitivity to the data — instead of the naive
    cofactor formula's overestimate.  The product Gc E is bounded in magnitude only
    (|Gc E| ≤ |Gc| |E| entrywise, rounded up): E is centred near zero, and the
    four-product interval multiplication of zero-straddling factors is 8× slower.
    Both G[a, b] and G[b, a] enclose the same (symmetric) exact entry, so they are
    intersected.
    """
    d = Y.shape[0]
    E = np.empty((d, d, 2))
    for a in range(d):
        for b in range(d):
            lo, hi = (1.0, 1.0) if a == b else (0.0, 0.0)
            for k in range(d):
                plo, phi = imul(Y[a, k, 0], Y[a, k, 1], Gt[k, b], Gt[k, b])
                lo, hi = isub(lo, hi, plo, phi)
            E[a, b, 0], E[a, b, 1] = lo, hi
    for a in range(d):
        for b in range(d):
            # Gc E is tiny (E is a residual) and straddles zero: bound it by |Gc| |E|
            bnd = 0.0
            for k in range(d):
                bnd = add_up(bnd, mul_up(_mag(Gc[a, k]), _mag(E[k, b])))
            G[a, b, 0], G[a, b, 1] = add_down(Gt[a, b], -bnd), add_up(Gt[a, b], bnd)
    for a in range(d):
        for b in range(a + 1, d):
            lo = max(G[a, b, 0], G[b, a, 0])
            hi = min(G[a, b, 1], G[b, a, 1])
            G[a, b, 0], G[a, b, 1] = lo, hi
            G[b, a, 0], G[b, a, 1] = lo, hi


@_jit
def _refined_solve(Y, Gc, Gt, r, n):
    """n ⊇ Y⁻¹ r as ñ + Gc (r − Y ñ) with the float ñ = Gt mid(r) (|Gc ρ| ≤ |Gc| |ρ|)."""
    d = r.shape[0]
    nt = np.zeros(d)
    for a in range(d):
        for b in range(d):
            nt[a] += Gt[a, b] * _mid(r[b])
    for a in range(d):
        rlo, rhi = r[a, 0], r[a, 1]
        for k in range(d):
            rlo, rhi = isub(rlo, rhi, *imul(Y[a, k, 0], Y[a, k, 1], nt[k], nt[k]))
        n[a, 0], n[a, 1] = rlo, rhi  # residual, temporarily
    res = n.copy()
    for a in range(d):
        bnd = 0.0
        for k in range(d):
            bnd = add_up(bnd, mul_up(_mag(Gc[a, k]), _mag(res[k])))
        n[a, 0], n[a, 1] = add_down(nt[a], -bnd), add_up(nt[a], bnd)


@_jit
def _quad_centered(x, A):
    """xᵀAx over the boxes x, A (A symmetric) in centred form.

    With x̃ = mid(x) and δ = x − x̃:  xᵀAx = x̃ᵀAx̃ + 2 (Ax̃)·δ + δᵀAδ.  The naive
    x·(Ax) has width ~|x||A|w(x); here the first-order term is |Ax̃| w(x), much smaller
    when Ax̃ cancels (as Y_λ n does for similar particles or at a flat contact).
    """
    d = x.shape[0]
    xm = np.empty((d, 2))
    dx = np.empty((d, 2))
    for a in range(d):
        v = _mid(x[a])
        xm[a, 0], xm[a, 1] = v, v
        dx[a, 0], dx[a, 1] = isub(x[a, 0], x[a, 1], v, v)
    ax = np.empty((d, 2))
    _matvec(A, xm, ax)
    lo, hi = _dot(xm, ax)
    tlo, thi = _dot(ax, dx)
    lo, hi = iadd(lo, hi, 2.0 * tlo, 2.0 * thi)
    adx = np.empty((d, 2))
    _matvec(A, dx, adx)
    return iadd(lo, hi, *_dot(dx, adx))


@_jit
def _core(llo, lhi, r, PA, YL, Y, G, n, m, Gm, sc):
    """F', F'' and the shared quantities over λ ∈ [llo, lhi] (intervals).

    The formula is :func:`jamcert.geometry.pw.f_lambda_derivatives` in outward-rounded
    interval arithmetic (a float call cannot enclose it, hence this copy).
    ``YL`` ⊇ P_B − P_A; Y = P_A + λ Y_λ (λ occurs once: no dependency overestimate).
    sc rows: 0 s = λ(1−λ), 1 s' = 1 − 2λ, 2 (1 − λ), 3 rᵀGr, 4 nᵀY_λn, 5 nᵀY_λGY_λn,
    6 F', 7 F''.  Returns False when Y(λ) is not shown nonsingular.
    """
    d = r.shape[0]
    olo, ohi = isub(1.0, 1.0, llo, lhi)
    Ym = np.empty((d, d))
    for a in range(d):
        for b in range(d):
            lo, hi = iadd(PA[a, b, 0], PA[a, b, 1], *imul(llo, lhi, YL[a, b, 0], YL[a, b, 1]))
            Y[a, b, 0], Y[a, b, 1] = lo, hi
            Ym[a, b] = 0.5 * lo + 0.5 * hi
    Gc = np.empty((d, d, 2))
    if not _inv_sym(Y, Gc):
        return False
    Gt = float_inv_sym(Ym)
    _refined_inverse(Y, Gc, G, Gt)
    _refined_solve(Y, Gc, Gt, r, n)
    _matvec(YL, n, m)  # m = Y_λ n
    _matvec(G, m, Gm)
    slo, shi = imul(llo, lhi, olo, ohi)
    plo, phi = isub(1.0, 1.0, 2.0 * llo, 2.0 * lhi)
    rgr = _dot(r, n)
    nyn = _quad_centered(n, YL)
    mgm = _quad_centered(m, G)
    f1 = isub(*imul(plo, phi, *rgr), *imul(slo, shi, *nyn))
    f2 = isub(-2.0 * rgr[1], -2.0 * rgr[0], *imul(2.0 * plo, 2.0 * phi, *nyn))
    f2 = iadd(*f2, *imul(2.0 * slo, 2.0 * shi, *mgm))
    vals = ((slo, shi), (plo, phi), (olo, ohi), rgr, nyn, mgm, f1, f2)
    for q in range(8):
        sc[q, 0], sc[q, 1] = vals[q]
    return True


@_jit
def _diff_matrix(PA, PB):
    d = PA.shape[0]
    YL = np.empty((d, d, 2))
    for a in range(d):
        for b in range(d):
            YL[a, b, 0], YL[a, b, 1] = isub(PB[a, b, 0], PB[a, b, 1], PA[a, b, 0], PA[a, b, 1])
    return YL


@_jit
def _mid(x):
    return 0.5 * x[0] + 0.5 * x[1]


@_jit
def iv_lambda(r, PA, PB, lam0):
    """Enclosure [lo, hi] of the PW maximiser λ* for all data in the boxes r, P_A, P_B.

    Parameters
    ----------
    r : (d, 2) interval array
    PA, PB : (d, d, 2) interval arrays
    lam0 : float
        Float approximation of λ* (outside (0, 1): computed here with :func:`pw_lambda`).

    Returns
    -------
    lo, hi : float
    flag : int
        IV_OK, IV_LAMBDA_FLOAT or IV_NEWTON.
    """
    d = r.shape[0]
    if not (0.0 < lam0 < 1.0):
        rm = np.empty(d)
        pam = np.empty((d, d))
        pbm = np.empty((d, d))
        for a in range(d):
            rm[a] = _mid(r[a])
            for b in range(d):
                pam[a, b] = _mid(PA[a, b])
                pbm[a, b] = _mid(PB[a, b])
        lam0, fl = pw_lambda(rm, pam, pbm, -1.0)
        if fl != FLAG_OK or not (0.0 < lam0 < 1.0):
            return np.nan, np.nan, IV_LAMBDA_FLOAT
    Y = np.empty((d, d, 2))
    YL = _diff_matrix(PA, PB)
    G = np.empty((d, d, 2))
    n = np.empty((d, 2))
    m = np.empty((d, 2))
    Gm = np.empty((d, 2))
    sc = np.empty((8, 2))
    if not _core(lam0, lam0, r, PA, YL, Y, G, n, m, Gm, sc):
        return np.nan, np.nan, IV_NEWTON
    f1lo, f1hi = sc[6, 0], sc[6, 1]
    dmax = 0.5 * min(lam0, 1.0 - lam0)
    delta = IV_NEWTON_RADIUS0
    for _ in range(IV_NEWTON_TRIES):
        dl = min(delta, dmax)
        Llo = add_down(lam0, -dl)
        Lhi = add_up(lam0, dl)
        delta *= IV_NEWTON_RADIUS_GROWTH
        if not (Llo > 0.0 and Lhi < 1.0):
            continue
        if not _core(Llo, Lhi, r, PA, YL, Y, G, n, m, Gm, sc):
            continue
        if not sc[7, 1] < 0.0:
            continue
        qlo, qhi = idiv(f1lo, f1hi, sc[7, 0], sc[7, 1])
        Nlo, Nhi = isub(lam0, lam0, qlo, qhi)
        if Nlo >= Llo and Nhi <= Lhi:
            return Nlo, Nhi, IV_OK
    return np.nan, np.nan, IV_NEWTON


@_jit
def _trans_axis(x, d, nl):
    """Axis k when local variable x is a translation (x = k or nl + k), else −1."""
    if x < d:
        return x
    if nl <= x < nl + d:
        return x - nl
    return -1


@_jit
def iv_pair_derivatives(r, PA, PB, lam0, grad, hess):
    """Enclose ∇ζ and ∇²ζ of one pair in local coordinates [r_A, φ_A, r_B, φ_B].

    Parameters
    ----------
    r : (d, 2) interval array
        r_B − r_A.
    PA, PB : (d, d, 2) interval arrays
        X⁻¹ of each particle.
    lam0 : float
        Float λ* (or a value outside (0, 1) to compute it).
    grad : (nv, 2) array, output
    hess : (nv, nv, 2) array, output

    Returns
    -------
    lam_lo, lam_hi : float
        Enclosure of λ*.
    flag : int
    """
    d = r.shape[0]
    nr = _n_rotations(d)
    nl = d + nr
    nv = 2 * nl
    llo, lhi, flag = iv_lambda(r, PA, PB, lam0)
    if flag != IV_OK:
        return llo, lhi, flag
    Y = np.empty((d, d, 2))
    YL = _diff_matrix(PA, PB)
    G = np.empty((d, d, 2))
    n = np.empty((d, 2))
    m = np.empty((d, 2))
    Gm = np.empty((d, 2))
    sc = np.empty((8, 2))
    if not _core(llo, lhi, r, PA, YL, Y, G, n, m, Gm, sc):
        return llo, lhi, IV_SINGULAR
    if not sc[7, 1] < 0.0:
        return llo, lhi, IV_SINGULAR
    slo, shi = sc[0, 0], sc[0, 1]
    splo, sphi = sc[1, 0], sc[1, 1]
    olo, ohi = sc[2, 0], sc[2, 1]
    fllo, flhi = sc[7, 0], sc[7, 1]

    # rotation quantities of each particle: v_i = ∂_iP n, q_i = nᵀ∂_iP n, q2_ij = nᵀ∂_i∂_jP n
    pv = np.empty((d, 2))
    U = np.empty((nr, d, 2))
    T = np.empty((nr, d, 2))
    PU = np.empty((nr, d, 2))
    V = np.empty((2, nr, d, 2))
    q1 = np.empty((2, nr, 2))
    q2 = np.empty((2, nr, nr, 2))
    for side in range(2):
        P = PA if side == 0 else PB
        _matvec(P, n, pv)
        for i in range(nr):
            _gen_apply(i, n, U[i])
            _gen_apply(i, pv, T[i])
            _matvec(P, U[i], PU[i])
            for a in range(d):
                V[side, i, a, 0], V[side, i, a, 1] = isub(T[i, a, 0], T[i, a, 1], PU[i, a, 0], PU[i, a, 1])
            q1[side, i, 0], q1[side, i, 1] = _dot(n, V[side, i])
        for i in range(nr):
            for j in range(i, nr):
                lo, hi = _dot(U[i], PU[j])
                lo, hi = 2.0 * lo, 2.0 * hi
                lo, hi = isub(lo, hi, *_dot(U[i], T[j]))
                lo, hi = isub(lo, hi, *_dot(U[j], T[i]))
                q2[side, i, j, 0], q2[side, i, j, 1] = lo, hi
                q2[side, j, i, 0], q2[side, j, i, 1] = lo, hi

    # per-variable quantities: W = w_x, e = 2 r_xᵀn − nᵀY_x n, nᵀY_xλ n
    W = np.zeros((nv, d, 2))
    e = np.zeros((nv, 2))
    yl = np.zeros((nv, 2))
    for k in range(d):
        W[k, k, 0], W[k, k, 1] = -1.0, -1.0
        W[nl + k, k, 0], W[nl + k, k, 1] = 1.0, 1.0
        e[k, 0], e[k, 1] = -2.0 * n[k, 1], -2.0 * n[k, 0]
        e[nl + k, 0], e[nl + k, 1] = 2.0 * n[k, 0], 2.0 * n[k, 1]
    for i in range(nr):
        ia = d + i
        ib = nl + d + i
        for a in range(d):
            # w = −(1 − λ) ∂P_A n  and  −λ ∂P_B n
            W[ia, a, 0], W[ia, a, 1] = imul(-ohi, -olo, V[0, i, a, 0], V[0, i, a, 1])
            W[ib, a, 0], W[ib, a, 1] = imul(-lhi, -llo, V[1, i, a, 0], V[1, i, a, 1])
        lo, hi = imul(olo, ohi, q1[0, i, 0], q1[0, i, 1])
        e[ia, 0], e[ia, 1] = -hi, -lo
        lo, hi = imul(llo, lhi, q1[1, i, 0], q1[1, i, 1])
        e[ib, 0], e[ib, 1] = -hi, -lo
        yl[ia, 0], yl[ia, 1] = -q1[0, i, 1], -q1[0, i, 0]
        yl[ib, 0], yl[ib, 1] = q1[1, i, 0], q1[1, i, 1]

    flx = np.empty((nv, 2))
    fq = np.empty((nv, 2))  # F_λx / F_λλ
    GW = np.empty((nv, d, 2))
    ilo, ihi = idiv(1.0, 1.0, fllo, flhi)
    for x in range(nv):
        grad[x, 0], grad[x, 1] = imul(slo, shi, e[x, 0], e[x, 1])
        tr = _trans_axis(x, d, nl)
        if tr >= 0:  # w_x = ∓e_k: selections are exact
            if x < nl:
                wlo, whi = -Gm[tr, 1], -Gm[tr, 0]
                for a in range(d):
                    GW[x, a, 0], GW[x, a, 1] = -G[a, tr, 1], -G[a, tr, 0]
            else:
                wlo, whi = Gm[tr, 0], Gm[tr, 1]
                for a in range(d):
                    GW[x, a, 0], GW[x, a, 1] = G[a, tr, 0], G[a, tr, 1]
        else:
            wlo, whi = _dot(W[x], Gm)
            _matvec(G, W[x], GW[x])
        wlo, whi = iadd(2.0 * wlo, 2.0 * whi, yl[x, 0], yl[x, 1])
        flx[x, 0], flx[x, 1] = isub(*imul(splo, sphi, e[x, 0], e[x, 1]), *imul(slo, shi, wlo, whi))
        fq[x, 0], fq[x, 1] = imul(flx[x, 0], flx[x, 1], ilo, ihi)
    s2lo, s2hi = 2.0 * slo, 2.0 * shi
    for x in range(nv):
        tr = _trans_axis(x, d, nl)
        for y in range(x, nv):
            if tr >= 0:
                if x < nl:
                    wlo, whi = -GW[y, tr, 1], -GW[y, tr, 0]
                else:
                    wlo, whi = GW[y, tr, 0], GW[y, tr, 1]
            else:
                wlo, whi = _dot(W[x], GW[y])
            lo, hi = imul(s2lo, s2hi, wlo, whi)
            lo, hi = isub(lo, hi, *imul(flx[x, 0], flx[x, 1], fq[y, 0], fq[y, 1]))
            hess[x, y, 0], hess[x, y, 1] = lo, hi
    # − s (1 − λ) nᵀ∂²P_A n  and  − s λ nᵀ∂²P_B n on the rotation diagonal blocks
    calo, cahi = imul(slo, shi, olo, ohi)
    cblo, cbhi = imul(slo, shi, llo, lhi)
    for i in range(nr):
        for j in range(i, nr):
            x, y = d + i, d + j
            hess[x, y, 0], hess[x, y, 1] = isub(hess[x, y, 0], hess[x, y, 1],
                                                *imul(calo, cahi, q2[0, i, j, 0], q2[0, i, j, 1]))
            x, y = nl + d + i, nl + d + j
            hess[x, y, 0], hess[x, y, 1] = isub(hess[x, y, 0], hess[x, y, 1],
                                                *imul(cblo, cbhi, q2[1, i, j, 0], q2[1, i, j, 1]))
    for x in range(nv):
        for y in range(x + 1, nv):
            hess[y, x, 0], hess[y, x, 1] = hess[x, y, 0], hess[x, y, 1]
    for x in range(nv):
        if not (np.isfinite(grad[x, 0]) and np.isfinite(grad[x, 1])):
            return llo, lhi, IV_NAN
        for y in range(nv):
            if not (np.isfinite(hess[x, y, 0]) and np.isfinite(hess[x, y, 1])):
                return llo, lhi, IV_NAN
    return llo, lhi, IV_OK


@_jit
def iv_pair_derivatives_batch(r, PA, PB, lam0):
    """Vectorised :func:`iv_pair_derivatives`: r (M, d, 2), P (M, d, d, 2), lam0 (M,).

    Returns
    -------
    lam : (M, 2), grad : (M, nv, 2), hess : (M, nv, nv, 2), flag : (M,) int
    """
    mm, d, _ = r.shape
    nv = 6 if d == 2 else 12
    lam = np.empty((mm, 2))
    grad = np.zeros((mm, nv, 2))
    hess = np.zeros((mm, nv, nv, 2))
    flag = np.empty(mm, dtype=np.int64)
    for c in range(mm):
        lo, hi, f = iv_pair_derivatives(r[c], PA[c], PB[c], lam0[c], grad[c], hess[c])
        lam[c, 0], lam[c, 1] = lo, hi
        flag[c] = f
    return lam, grad, hess, flag


# ---------------------------------------------------------------------------------------
# projection onto the DOF model and radii against the floating matrices
# ---------------------------------------------------------------------------------------


@_jit
def _tmul(tlo, thi, xlo, xhi):
    """[t][x] for a basis entry t: exact shortcut when t is the point ±1 (a selection)."""
    if tlo == thi:
        if tlo == 1.0:
            return xlo, xhi
        if tlo == -1.0:
            return -xhi, -xlo
    return imul(tlo, thi, xlo, xhi)


@_jit
def _radius(mid, lo, hi):
    """Smallest float ρ with [lo, hi] ⊆ [mid − ρ, mid + ρ] up to rounding up."""
    return max(add_up(hi, -mid), add_up(mid, -lo), 0.0)


@_jit
def reduced_enclosure_batch(r, P, i, j, lam0, basis, index, blocks_mid):
    """Enclose the reduced gradients and Hessian blocks of every contact, with block radii.

    Parameters
    ----------
    r : (M, d, 2) interval separations.
    P : (N, d, d, 2) interval shape matrices X⁻¹.
    i, j : (M,) int arrays
    lam0 : (M,) float λ* (any value outside (0, 1) to recompute).
    basis : (N, nl, kmax, 2) interval DOF bases (columns beyond ndof are zero).
    index : (M, K) int array, K = 2 kmax; −1 marks padding.
    blocks_mid : (M, K, K) float blocks to measure the radii from.

    Returns
    -------
    g_lo, g_hi : (M, K) enclosure of the reduced gradients (zeros at padding).
    blocks_rad : (M, K, K) radii of ``blocks_mid`` (zeros at padding).
    lam : (M, 2) enclosure of λ*.
    flag : (M,) int.
    """
    mm, d, _ = r.shape
    nl = basis.shape[1]
    kmax = basis.shape[2]
    K = 2 * kmax
    nv = 2 * nl
    g_lo = np.zeros((mm, K))
    g_hi = np.zeros((mm, K))
    rad = np.zeros((mm, K, K))
    lam = np.empty((mm, 2))
    flag = np.zeros(mm, dtype=np.int64)
    grad = np.zeros((nv, 2))
    hess = np.zeros((nv, nv, 2))
    Tm = np.zeros((nv, K, 2))
    HT = np.zeros((nv, K, 2))
    for c in range(mm):
        lo, hi, f = iv_pair_derivatives(r[c], P[i[c]], P[j[c]], lam0[c], grad, hess)
        lam[c, 0], lam[c, 1] = lo, hi
        flag[c] = f
        if f != IV_OK:
            continue
        Tm[:] = 0.0
        for side in range(2):
            p = i[c] if side == 0 else j[c]
            for ll in range(nl):
                for k in range(kmax):
                    Tm[side * nl + ll, side * kmax + k, 0] = basis[p, ll, k, 0]
                    Tm[side * nl + ll, side * kmax + k, 1] = basis[p, ll, k, 1]
        # HT = H T (skipping exact zeros of T), red = Tᵀ HT, g = Tᵀ grad
        for b in range(K):
            if index[c, b] < 0:
                continue
            for lrow in range(nv):
                HT[lrow, b, 0], HT[lrow, b, 1] = 0.0, 0.0
            glo, ghi = 0.0, 0.0
            for mrow in range(nv):
                tlo, thi = Tm[mrow, b, 0], Tm[mrow, b, 1]
                if tlo == 0.0 and thi == 0.0:
                    continue
                glo, ghi = iadd(glo, ghi, *_tmul(tlo, thi, grad[mrow, 0], grad[mrow, 1]))
                for lrow in range(nv):
                    HT[lrow, b, 0], HT[lrow, b, 1] = iadd(
                        *_e(HT, lrow, b), *_tmul(tlo, thi, *_e(hess, lrow, mrow))
                    )
            g_lo[c, b], g_hi[c, b] = glo, ghi
        for a in range(K):
            if index[c, a] < 0:
                continue
            for b in range(a, K):
                if index[c, b] < 0:
                    continue
                blo, bhi = 0.0, 0.0
                for lrow in range(nv):
                    tlo, thi = Tm[lrow, a, 0], Tm[lrow, a, 1]
                    if tlo == 0.0 and thi == 0.0:
                        continue
                    blo, bhi = iadd(blo, bhi, *_tmul(tlo, thi, HT[lrow, b, 0], HT[lrow, b, 1]))
                rad[c, a, b] = _radius(blocks_mid[c, a, b], blo, bhi)
                rad[c, b, a] = _radius(blocks_mid[c, b, a], blo, bhi)
                if not (np.isfinite(rad[c, a, b]) and np.isfinite(rad[c, b, a])):
                    flag[c] = IV_NAN
    return g_lo, g_hi, rad, lam, flag


@_jit
def sum_radii_sorted(keys, lo, hi, ukeys, mid):
    """Interval sums of (lo, hi) over equal keys (sorted), radii against ``mid`` at ``ukeys``.

    Returns the radius per unique key, or −1 where a key of ``ukeys`` has no terms.
    """
    nu = ukeys.shape[0]
    rad = np.empty(nu)
    p = 0
    nk = keys.shape[0]
    for u in range(nu):
        slo, shi = 0.0, 0.0
        cnt = 0
        while p < nk and keys[p] < ukeys[u]:
            p += 1
        while p < nk and keys[p] == ukeys[u]:
            slo, shi = iadd(slo, shi, lo[p], hi[p])
            cnt += 1
            p += 1
        rad[u] = _radius(mid[u], slo, shi) if cnt else -1.0
    return rad
