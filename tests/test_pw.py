"""Tests of the Perram–Wertheim kernels in ``jamcert.geometry.pw``.

Every kernel is checked against an independent evaluation (stumpy's ``naive_*``
pattern, as in tests/naive.py):

(a) λ* and ζ against a vectorised numpy Newton/bisection on F'(λ) (using the
    paper's F_λλ identity and ``numpy.linalg.solve``) and against
    ``scipy.optimize.minimize_scalar`` on −F(λ);
(b) every gradient/Hessian block against Richardson-extrapolated finite differences
    of ζ itself in the exponential chart (never differences of the gradient at a moved
    point: in 3D the chart moves);
(c) the disk/sphere limit, Eq. (4);
(d) the explicit formulas of Section VI.A (with the typos documented in
    docs/derivatives.md and next to each formula below);
(e) coincident centres and needle-like shapes.
"""

import re
import zlib

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.spatial.transform import Rotation

from jamcert.errors import InvalidPackingError
from jamcert.geometry.contacts import contact_network
from jamcert.geometry.pw import (
    FLAG_COINCIDENT,
    FLAG_OK,
    pw_contact,
    pw_contact_batch,
    pw_derivatives,
    pw_derivatives_batch,
    pw_lambda,
)
from jamcert.packing import Packing
from jamcert.rigidity.assembly import pair_derivatives

EPS = np.finfo(float).eps

#: |λ − λ_ref| allowed where F'' is not small: the brief's target (1e-12).  Where F is
#: flat the root of F' is ill-conditioned: δλ ≈ δF'/|F''| with δF' ~ ε·(|s'rᵀGr| +
#: |s nᵀY_λn|); we allow LAM_COND_FACTOR times that (the observed worst case over
#: 10⁴ random pairs was ~30 ε·cond).
LAM_ATOL = 1e-12
LAM_COND_FACTOR = 1e3

#: ζ agreement, relative to μ² = 1 + ζ (ζ itself is ~0 for touching pairs).  Both sides
#: are maximal values of the same F, so they agree to a few ulps of μ².
ZETA_RTOL = 1e-13

#: Finite differences must agree to ≥ 7 significant digits (docs/architecture.md, targets),
#: relative to the block's largest entry.  Richardson with h and h/2 has truncation
#: ~h⁴; ζ is evaluated in extended precision (rounding ~1e-18, amplified by 1/h²).
#: In float64 the rounding term alone reached 1e-4 relative for aspect ratio 10 with
#: sizes 1:100 (measured), hence the extended-precision reference.
FD_RTOL = 1e-7
FD_H = 2e-3


# --------------------------------------------------------------------------- helpers
def rot2(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def random_rotations(d, n, rng):
    if d == 2:
        return np.array([rot2(t) for t in rng.uniform(-np.pi, np.pi, n)])
    return Rotation.random(n, random_state=rng).as_matrix()


def shape_inv(R, a):
    """P = X⁻¹ = R diag(a²) Rᵀ, batched."""
    return np.einsum("nik,nk,njk->nij", R, a**2, R)


def random_semiaxes(d, n, rng, kind="general"):
    """Semiaxes: aspect ratios up to 10, overall sizes over 1:100 (log-uniform)."""
    scale = 10.0 ** rng.uniform(-1.0, 1.0, n)
    if kind == "near_sphere":
        return scale[:, None] * (1.0 + 1e-6 * rng.uniform(0.0, 1.0, (n, d)))
    if kind == "sphere":
        return np.repeat(scale[:, None], d, axis=1)
    return scale[:, None] * 10.0 ** rng.uniform(-1.0, 0.0, (n, d))


# ------------------------------------------------------------ independent reference
def ref_F(lam, r, PA, PB):
    """F(λ) = λ(1−λ) rᵀ Y⁻¹ r − 1 with numpy.linalg.solve, batched over pairs."""
    lam = np.asarray(lam, dtype=float)
    Y = lam[:, None, None] * PB + (1.0 - lam)[:, None, None] * PA
    n = np.linalg.solve(Y, r[..., None])[..., 0]
    return lam * (1.0 - lam) * np.einsum("ni,ni->n", r, n) - 1.0


def ref_lambda(r, PA, PB, iters=80):
    """Root of F'(λ) by Newton safeguarded by bisection, vectorised over pairs.

    F' = s' rᵀn − s nᵀ(P_B − P_A)n and F'' = −2 nᵀ P_B Y⁻¹ P_A n (the paper's f_λλ,
    an expression independent of the kernel's).
    """
    m = r.shape[0]
    lo, hi = np.zeros(m), np.ones(m)
    lam = np.full(m, 0.5)
    for _ in range(iters):
        Y = lam[:, None, None] * PB + (1.0 - lam)[:, None, None] * PA
        n = np.linalg.solve(Y, r[..., None])[..., 0]
        s, sp = lam * (1 - lam), 1 - 2 * lam
        rn = np.einsum("ni,ni->n", r, n)
        f1 = sp * rn - s * np.einsum("ni,nij,nj->n", n, PB - PA, n)
        pan = np.einsum("nij,nj->ni", PA, n)
        f2 = -2.0 * np.einsum("ni,nij,nj->n", n, PB, np.linalg.solve(Y, pan[..., None])[..., 0])
        lo = np.where(f1 > 0, lam, lo)
        hi = np.where(f1 < 0, lam, hi)
        new = lam - f1 / f2
        bad = ~((new > lo) & (new < hi))
        new[bad] = 0.5 * (lo[bad] + hi[bad])
        lam = np.where(f1 == 0, lam, new)
    return lam, f1, f2, sp * rn, s * np.einsum("ni,nij,nj->n", n, PB - PA, n)


def touching_distance(u, PA, PB):
    """Scale of r = t u at which the pair touches (μ is homogeneous of degree 1 in r)."""
    lam = ref_lambda(u, PA, PB)[0]
    return 1.0 / np.sqrt(ref_F(lam, u, PA, PB) + 1.0)


def make_pairs(d, m, rng, kind="general", sep=(0.3, 3.0)):
    """m random pairs: r = r_B − r_A at t × touching distance, t log-uniform in ``sep``."""
    aA = random_semiaxes(d, m, rng, kind)
    aB = random_semiaxes(d, m, rng, kind)
    PA = shape_inv(random_rotations(d, m, rng), aA)
    PB = shape_inv(random_rotations(d, m, rng), aB)
    u = rng.normal(size=(m, d))
    u /= np.linalg.norm(u, axis=1)[:, None]
    t = np.exp(rng.uniform(np.log(sep[0]), np.log(sep[1]), m))
    r = u * (t * touching_distance(u, PA, PB))[:, None]
    rA = rng.uniform(-5, 5, (m, d))
    return rA, PA, rA + r, PB


# ------------------------------------------------------------------------ (a) λ and ζ
@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("kind", ["general", "near_sphere"])
@pytest.mark.parametrize(
    "sep", [(0.3, 0.99), (1.0, 1.0), (1.01, 5.0)], ids=["overlapping", "touching", "separated"]
)
def test_lambda_and_zeta_match_numpy_newton(d, kind, sep):
    rng = np.random.default_rng(1000 * d + len(kind) + int(10 * sep[0]))
    rA, PA, rB, PB = make_pairs(d, 2000, rng, kind, sep)
    zeta, lam, normal, rC, gap, flag = pw_contact_batch(rA, PA, rB, PB)
    assert np.all(flag == FLAG_OK)
    r = rB - rA
    lam_ref, f1, f2, t1, t2 = ref_lambda(r, PA, PB)
    cond = (np.abs(t1) + np.abs(t2)) / np.abs(f2) * EPS
    err = np.abs(lam - lam_ref)
    assert np.all(err <= np.maximum(LAM_ATOL, LAM_COND_FACTOR * cond)), err.max()
    well = cond < 1e-15
    assert well.mean() > 0.5  # most pairs get the strict 1e-12 test
    assert np.all(err[well] <= LAM_ATOL)
    zeta_ref = ref_F(lam_ref, r, PA, PB)
    assert np.all(np.abs(zeta - zeta_ref) <= ZETA_RTOL * (1.0 + np.abs(zeta_ref)))
    if sep == (1.0, 1.0):
        assert np.all(np.abs(zeta) <= ZETA_RTOL)
    # normal: unit, along Y⁻¹r, pointing from A to B; contact point from Eq. (26)
    Y = lam[:, None, None] * PB + (1 - lam)[:, None, None] * PA
    n = np.linalg.solve(Y, r[..., None])[..., 0]
    np.testing.assert_allclose(normal, n / np.linalg.norm(n, axis=1)[:, None], atol=1e-12)
    assert np.all(np.einsum("ni,ni->n", normal, r) > 0)
    rC_b = rB - lam[:, None] * np.einsum("nij,nj->ni", PB, n)
    scale = np.abs(rA).max() + np.abs(r).max()
    np.testing.assert_allclose(rC, rC_b, atol=1e-12 * scale)


@pytest.mark.parametrize("d", [2, 3])
def test_zeta_matches_minimize_scalar(d):
    """ζ is the maximum of F over [0, 1]: compare with scipy's bounded Brent search.

    Brent on F values resolves λ only to ~√ε (F is quadratic at its maximum), so λ is
    compared loosely and ζ tightly; ours must never be below scipy's maximum.
    """
    rng = np.random.default_rng(7 + d)
    kinds = ["general"] * 3 + ["near_sphere"]
    for kind in kinds:
        rA, PA, rB, PB = make_pairs(d, 250, rng, kind, (0.3, 5.0))
        zeta, lam, *_, flag = pw_contact_batch(rA, PA, rB, PB)
        r = rB - rA
        for k in range(r.shape[0]):

            def negF(x, k=k, r=r, PA=PA, PB=PB):
                Y = x * PB[k] + (1 - x) * PA[k]
                return -(x * (1 - x) * r[k] @ np.linalg.solve(Y, r[k]) - 1.0)

            res = minimize_scalar(
                negF, bounds=(0.0, 1.0), method="bounded", options={"xatol": 1e-14, "maxiter": 500}
            )
            z_ms = -res.fun
            tol = ZETA_RTOL * (1.0 + abs(z_ms))
            assert zeta[k] >= z_ms - tol
            assert abs(zeta[k] - z_ms) <= tol
            assert abs(lam[k] - res.x) <= 1e-6


#: Two compilations of the same formulas agree to this (relative to the quantity's scale):
#: ~200 flops of a well-conditioned formula give ≤ 1e-13; a decade of margin.
KERNEL_RTOL = 1e-12


def test_scalar_and_batch_kernels_agree():
    rng = np.random.default_rng(3)
    for d in (2, 3):
        rA, PA, rB, PB = make_pairs(d, 50, rng)
        zb, lb, nb, cb, gb, fb = pw_contact_batch(rA, PA, rB, PB)
        zd, ld, gd, hd, fd = pw_derivatives_batch(rA, PA, rB, PB)
        # the batch kernels are other compilations of the same formulas: LLVM's FMA
        # contraction depends on the host CPU, so they agree to a few ulps, not bit for bit
        # (issue 10); flags must agree exactly
        close = dict(rtol=KERNEL_RTOL, atol=KERNEL_RTOL)
        for k in range(50):
            z, lm, nrm, rc, g, f = pw_contact(rA[k], PA[k], rB[k], PB[k], -1.0)
            assert f == fb[k]
            np.testing.assert_allclose([zb[k], lb[k]], [z, lm], **close)
            z2, l2, gr, h, f2 = pw_derivatives(rA[k], PA[k], rB[k], PB[k], -1.0)
            assert f2 == fd[k]
            np.testing.assert_allclose([z2, l2], [z, lm], **close)
            np.testing.assert_allclose(gd[k], gr, rtol=0, atol=KERNEL_RTOL * np.abs(gr).max())
            np.testing.assert_allclose(hd[k], h, rtol=0, atol=KERNEL_RTOL * np.abs(h).max())
        np.testing.assert_allclose(zd, zb, **close)


def test_warm_start_gives_same_lambda():
    rng = np.random.default_rng(11)
    rA, PA, rB, PB = make_pairs(3, 200, rng)
    for k in range(200):
        lam, f = pw_lambda(rB[k] - rA[k], PA[k], PB[k], -1.0)
        for lam0 in (1e-9, 0.3, 0.999999):
            lam2, f2 = pw_lambda(rB[k] - rA[k], PA[k], PB[k], lam0)
            assert f2 == FLAG_OK
            assert abs(lam2 - lam) <= 1e-11


def test_gap_estimate():
    """The Euclidean gap estimate is exact for spheres and of the sign of ζ otherwise."""
    rng = np.random.default_rng(5)
    rA, PA, rB, PB = make_pairs(3, 500, rng, "sphere", (0.5, 2.0))
    zeta, lam, normal, rC, gap, flag = pw_contact_batch(rA, PA, rB, PB)
    radii = np.sqrt(PA[:, 0, 0]) + np.sqrt(PB[:, 0, 0])
    np.testing.assert_allclose(gap, np.linalg.norm(rB - rA, axis=1) - radii, atol=1e-12 * radii.max())
    rA, PA, rB, PB = make_pairs(2, 500, rng, "general", (0.5, 2.0))
    zeta, lam, normal, rC, gap, flag = pw_contact_batch(rA, PA, rB, PB)
    assert np.all(np.sign(gap) == np.sign(zeta))


# ------------------------------------------------------- (b) finite differences of ζ
LD = np.longdouble  # x86-64 extended precision, ε ≈ 1.1e-19


def _adj_solve_ld(Y, r):
    """Y⁻¹ r for batched 2×2/3×3 Y by the adjugate, in extended precision."""
    if Y.shape[-1] == 2:
        det = Y[:, 0, 0] * Y[:, 1, 1] - Y[:, 0, 1] * Y[:, 1, 0]
        x0 = Y[:, 1, 1] * r[:, 0] - Y[:, 0, 1] * r[:, 1]
        x1 = -Y[:, 1, 0] * r[:, 0] + Y[:, 0, 0] * r[:, 1]
        return np.stack([x0, x1], axis=1) / det[:, None]
    c0 = np.cross(Y[:, 1], Y[:, 2])
    c1 = np.cross(Y[:, 2], Y[:, 0])
    c2 = np.cross(Y[:, 0], Y[:, 1])
    det = np.einsum("ni,ni->n", Y[:, 0], c0)
    adj = np.stack([c0, c1, c2], axis=2)  # columns are the cofactor rows: Y⁻¹ = adj/det
    return np.einsum("nij,nj->ni", adj, r) / det[:, None]


def _rot_ld(phi, d):
    """exp([φ]×) (3D, Rodrigues) or the rotation by φ (2D), in extended precision."""
    phi = phi.astype(LD)
    if d == 2:
        c, s = np.cos(phi[:, 0]), np.sin(phi[:, 0])
        return np.stack([np.stack([c, -s], 1), np.stack([s, c], 1)], 1)
    th = np.sqrt(np.einsum("ni,ni->n", phi, phi))
    safe = np.where(th > 0, th, LD(1))
    k = phi / safe[:, None]
    K = np.zeros((phi.shape[0], 3, 3), dtype=LD)
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s = np.where(th > 0, np.sin(th), LD(0))
    c1 = np.where(th > 0, 2 * np.sin(th / 2) ** 2, LD(0))
    return np.eye(3, dtype=LD) + s[:, None, None] * K + c1[:, None, None] * (K @ K)


def chart_zeta(base, X):
    """ζ at local displacements X (K, 2 n_l) from ``base`` = (rA, PA, rB, PB).

    Rotations act in the exponential chart P(φ) = E P Eᵀ, E = exp([φ]×) (2D: rotation
    by φ), the chart in which the kernel's Hessian is defined.  λ* comes from the
    float64 kernel, refined by two Newton steps, and F(λ*) is evaluated in extended
    precision (ζ is stationary in λ, so λ's error enters squared).  Rounding in ζ is
    then ~1e-18, far below what the second differences amplify.
    """
    rA, PA, rB, PB = (np.asarray(v, dtype=LD) for v in base)
    d = rA.shape[0]
    nr = 1 if d == 2 else 3
    nl = d + nr
    X = np.atleast_2d(np.asarray(X, dtype=LD))

    def rotate(P, phi):
        E = _rot_ld(phi, d)
        return np.einsum("kij,jl,kml->kim", E, P, E)

    ra = rA + X[:, :d]
    rb = rB + X[:, nl : nl + d]
    pa = rotate(PA, X[:, d:nl])
    pb = rotate(PB, X[:, nl + d :])
    r = rb - ra
    _, lam64, *_, flag = pw_contact_batch(
        np.zeros((r.shape[0], d)),
        np.ascontiguousarray(pa, dtype=float),
        np.ascontiguousarray(r, dtype=float),
        np.ascontiguousarray(pb, dtype=float),
    )
    assert np.all(flag == FLAG_OK)
    lam = lam64.astype(LD)
    for _ in range(2):
        Y = lam[:, None, None] * pb + (1 - lam)[:, None, None] * pa
        n = _adj_solve_ld(Y, r)
        f1 = (1 - 2 * lam) * np.einsum("ni,ni->n", r, n) - lam * (1 - lam) * np.einsum(
            "ni,nij,nj->n", n, pb - pa, n
        )
        f2 = -2 * np.einsum("ni,nij,nj->n", n, pb, _adj_solve_ld(Y, np.einsum("nij,nj->ni", pa, n)))
        lam = lam - f1 / f2
    Y = lam[:, None, None] * pb + (1 - lam)[:, None, None] * pa
    return lam * (1 - lam) * np.einsum("ni,ni->n", r, _adj_solve_ld(Y, r)) - 1


def fd_derivatives(base, steps):
    """Richardson-extrapolated (h, h/2, h/4; 6th-order) central differences of ζ.

    ``steps`` is the step per local coordinate.  The Hessian uses the 4-point mixed
    stencil (for i = j it degenerates to the 3-point one with step 2h).
    """
    nv = steps.shape[0]
    eye = np.eye(nv)

    def grad_h(scale):
        H = steps * scale
        pts = np.concatenate([eye * H[:, None], -eye * H[:, None]])
        z = chart_zeta(base, pts)
        return (z[:nv] - z[nv:]) / (2 * H)

    def hess_h(scale):
        H = steps * scale
        ii, jj = np.triu_indices(nv)
        ei = eye[ii] * H[ii][:, None]
        ej = eye[jj] * H[jj][:, None]
        pts = np.concatenate([ei + ej, ei - ej, -ei + ej, -ei - ej])
        z = chart_zeta(base, pts).reshape(4, -1)
        vals = (z[0] - z[1] - z[2] + z[3]) / (4 * H[ii] * H[jj])
        out = np.zeros((nv, nv))
        out[ii, jj] = vals
        out[jj, ii] = vals
        return out

    def richardson(fun):
        # central differences have even error series c₂h² + c₄h⁴ + …: two Richardson
        # levels over h, h/2, h/4 leave O(h⁶)
        d1, d2, d4 = fun(1.0), fun(0.5), fun(0.25)
        e1, e2 = (4 * d2 - d1) / 3, (4 * d4 - d2) / 3
        return (16 * e2 - e1) / 15

    return richardson(grad_h), richardson(hess_h)


def fd_steps(rA, PA, rB, PB):
    """Steps: translations in units of the pair's smallest semiaxis; rotations of a
    particle of reach a_max by FD_H·√(small/a_max) rad (measured best compromise
    between truncation, set by the small scale, and rounding, amplified by 1/h²)."""
    d = rA.shape[0]
    nr = 1 if d == 2 else 3
    ea = np.sqrt(np.linalg.eigvalsh(PA))
    eb = np.sqrt(np.linalg.eigvalsh(PB))
    small = min(ea.min(), eb.min())
    return FD_H * np.concatenate(
        [
            np.full(d, small),
            np.full(nr, np.sqrt(small / ea.max())),
            np.full(d, small),
            np.full(nr, np.sqrt(small / eb.max())),
        ]
    )


def block_slices(d):
    nr = 1 if d == 2 else 3
    nl = d + nr
    return {
        "rA": slice(0, d),
        "phiA": slice(d, nl),
        "rB": slice(nl, nl + d),
        "phiB": slice(nl + d, 2 * nl),
    }


def assert_blocks_close(d, got_g, got_h, fd_g, fd_h, rtol=FD_RTOL, floor=0.0):
    """Every gradient and Hessian block agrees with FD relative to that block's max.

    ``floor`` (× the whole Hessian's max) is only used for near-spheres, whose rotation
    blocks are ~(α − 1) smaller than the rest and below the FD rounding level.
    """
    bl = block_slices(d)
    gmax, hmax = np.abs(fd_g).max(), np.abs(fd_h).max()
    for name, s in bl.items():
        scale = max(np.abs(fd_g[s]).max(), floor * gmax)
        if scale > 0:
            err = np.abs(got_g[s] - fd_g[s]).max() / scale
            assert err <= rtol, f"gradient block {name}: relative error {err:.2e}"
        for name2, s2 in bl.items():
            scale = max(np.abs(fd_h[s, s2]).max(), floor * hmax, 1e-300)
            err = np.abs(got_h[s, s2] - fd_h[s, s2]).max() / scale
            assert err <= rtol, f"Hessian block ({name}, {name2}): relative error {err:.2e}"


FD_CASES = [(d, kind, sep) for d in (2, 3) for kind in ("general", "elongated") for sep in (0.7, 1.0, 2.0)]


@pytest.mark.parametrize("d,kind,sep", FD_CASES)
def test_derivatives_match_finite_differences(d, kind, sep):
    rng = np.random.default_rng(zlib.crc32(repr((d, kind, sep)).encode()))
    n_pairs = 12 if d == 2 else 6
    for _ in range(n_pairs):
        if kind == "elongated":  # aspect ratio 10 exactly, size ratio up to 100
            aA = np.array([[1.0] + [0.1] * (d - 1)]) * 10.0 ** rng.uniform(-1, 1)
            shape = rng.permutation(np.array([1.0] + [0.1] * (d - 1)))[None]
            aB = shape * 10.0 ** rng.uniform(-1, 1)
        else:
            aA, aB = random_semiaxes(d, 1, rng), random_semiaxes(d, 1, rng)
        PA = shape_inv(random_rotations(d, 1, rng), aA)
        PB = shape_inv(random_rotations(d, 1, rng), aB)
        u = rng.normal(size=(1, d))
        u /= np.linalg.norm(u)
        r = u * sep * touching_distance(u, PA, PB)[:, None]
        rA = rng.uniform(-1, 1, (1, d))
        base = (rA[0], PA[0], (rA + r)[0], PB[0])
        z, lam, g, h, flag = pw_derivatives(*base, -1.0)
        assert flag == FLAG_OK
        np.testing.assert_array_equal(h, h.T)
        fd_g, fd_h = fd_derivatives(base, fd_steps(*base))
        assert_blocks_close(d, g, h, fd_g, fd_h)
        # Hessian of the FD itself is symmetric by construction; the code's mixed
        # blocks must also match FD's transpose
        np.testing.assert_allclose(h, fd_h.T, atol=FD_RTOL * np.abs(fd_h).max())


@pytest.mark.parametrize("d", [2, 3])
def test_derivatives_near_sphere(d):
    """α − 1 = 1e-6: rotation blocks are ~1e-6 of the rest; compared relative to the
    whole Hessian (FD cannot resolve them to 7 digits of their own size)."""
    rng = np.random.default_rng(40 + d)
    for _ in range(4):
        aA = random_semiaxes(d, 1, rng, "near_sphere")
        aB = random_semiaxes(d, 1, rng, "near_sphere")
        PA = shape_inv(random_rotations(d, 1, rng), aA)
        PB = shape_inv(random_rotations(d, 1, rng), aB)
        u = rng.normal(size=(1, d))
        u /= np.linalg.norm(u)
        r = u * touching_distance(u, PA, PB)[:, None]
        base = (np.zeros(d), PA[0], r[0], PB[0])
        z, lam, g, h, flag = pw_derivatives(*base, -1.0)
        fd_g, fd_h = fd_derivatives(base, fd_steps(*base))
        assert_blocks_close(d, g, h, fd_g, fd_h, floor=1.0)
        # the rotation gradient is O(α − 1) and has the right size
        bl = block_slices(d)
        assert 0 < np.abs(g[bl["phiB"]]).max() < 1e-4 * np.abs(g[bl["rB"]]).max()


@pytest.mark.parametrize("d", [2, 3])
def test_derivatives_invariant_under_periodic_shift(d):
    """A contact through a periodic image: r_B + Λᵀn.  Only r_B − r_A matters."""
    rng = np.random.default_rng(60 + d)
    rA, PA, rB, PB = make_pairs(d, 20, rng)
    box = np.eye(d) * 7.3 + rng.uniform(-1, 1, (d, d))
    shift = np.array([1, -2, 1][:d]) @ box
    for k in range(20):
        z0, l0, g0, h0, _ = pw_derivatives(rA[k], PA[k], rB[k], PB[k], -1.0)
        z1, l1, g1, h1, _ = pw_derivatives(rA[k] + shift, PA[k], rB[k] + shift, PB[k], -1.0)
        z2, l2, g2, h2, _ = pw_derivatives(rA[k], PA[k], rB[k] + shift, PB[k], -1.0)
        r0 = np.linalg.norm(rB[k] - rA[k])
        tol = 1e3 * EPS * np.linalg.norm(shift) / r0
        assert abs(z1 - z0) <= tol * (1 + abs(z0))
        np.testing.assert_allclose(g1, g0, atol=tol * np.abs(g0).max())
        np.testing.assert_allclose(h1, h0, atol=tol * np.abs(h0).max())
        assert not np.isclose(z2, z0)  # the shift is really seen by the kernel


# ------------------------------------------------------------- (c) disk/sphere limit
@pytest.mark.parametrize("d", [2, 3])
def test_sphere_limit_is_eq4(d):
    """Equal semiaxes: ζ = |r|²/(O_A + O_B)² − 1 (Eq. 4), λ* = O_A/(O_A + O_B),
    ∇_{r_B}ζ = 2r/(O_A+O_B)², ∇²_{r_B r_B} = −∇²_{r_A r_B} = 2I/(O_A+O_B)², and every
    rotation entry vanishes exactly (P = O²I commutes with every generator)."""
    rng = np.random.default_rng(80 + d)
    rA, PA, rB, PB = make_pairs(d, 100, rng, "sphere", (0.5, 2.0))
    bl = block_slices(d)
    for k in range(100):
        oa, ob = np.sqrt(PA[k, 0, 0]), np.sqrt(PB[k, 0, 0])
        r = rB[k] - rA[k]
        S = (oa + ob) ** 2
        z, lam, g, h, flag = pw_derivatives(rA[k], PA[k], rB[k], PB[k], -1.0)
        assert abs(z - (r @ r / S - 1)) <= ZETA_RTOL * (1 + abs(z))
        assert abs(lam - oa / (oa + ob)) <= LAM_ATOL
        np.testing.assert_allclose(g[bl["rB"]], 2 * r / S, rtol=1e-13, atol=1e-15 / S)
        np.testing.assert_allclose(g[bl["rA"]], -2 * r / S, rtol=1e-13, atol=1e-15 / S)
        I2 = 2 * np.eye(d) / S
        for a, b, sign in (("rB", "rB", 1), ("rA", "rA", 1), ("rA", "rB", -1), ("rB", "rA", -1)):
            np.testing.assert_allclose(h[bl[a], bl[b]], sign * I2, atol=1e-13 / S)
        # P = R O² Rᵀ is O²I up to rounding, so rotation entries are rounding-level
        for name in ("phiA", "phiB"):
            assert np.abs(g[bl[name]]).max() <= 1e-14 * np.abs(g).max() * max(oa, ob)
            assert np.abs(h[bl[name], :]).max() <= 1e-14 * np.abs(h).max() * max(oa, ob) ** 2


def test_disk_limit_hessian_is_psd():
    """Section V.B.2: in the disk limit H_ij ⪰ 0 (translation block [[I, −I], [−I, I]])."""
    rng = np.random.default_rng(90)
    rA, PA, rB, PB = make_pairs(2, 50, rng, "sphere", (0.9, 1.1))
    _, _, _, H, _ = pw_derivatives_batch(rA, PA, rB, PB)
    ev = np.linalg.eigvalsh(H)
    assert np.all(ev >= -1e-13 * np.abs(ev).max(axis=1, keepdims=True))


# ------------------------------------------------- (d) Section VI.A of the paper
def _cross2_row(v):
    """2D cross-product matrices of Eq. (3): v^L = [−v_y, v_x] (row), v^R = −(v^L)ᵀ."""
    return np.array([[-v[1], v[0]]])


def _cross3(v):
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def paper_blocks(rA, PA, rB, PB, lam):
    """The formulas of Section VI.A, transcribed with the corrections below.

    Corrections (all verified against the kernel, which is verified against FD):
    1. r_AB in Eq. (27) (and in R_AB, rᵀn of Sec. III.A.1) must be r_B − r_A:
       Sec. III.A defines r_AB = r_A − r_B, which flips n and contradicts Eq. (26)
       and "n directed from A to B".
    2. ñ = λ n_B + (1−λ) n_A with n_X = Y⁻¹ r_XC; its printed second form
       "λY⁻¹r_AC + (1−λ)Y⁻¹r_BC" swaps λ and 1 − λ; correct: (1−λ)Y⁻¹r_AC + λY⁻¹r_BC.
    3. "∇_Bζ = −∇_Aζ" holds for the translation parts only; ∇_{φ_A}ζ = −2λ(1−λ) r_AC × n.
    4. In M_B = λ N^L X_B⁻¹ + R^L_CB, R_CB is the cross matrix of r_BC = r_C − r_B
       (the vector from B to C), and n_A in ∇_{φ_B}λ is Y⁻¹ r_AC.
    5. In 2D the bracket ½(r_BC nᵀ + n r_BCᵀ) − (r_BCᵀn)I reduces to −r_BCᵀn (its
       zz entry; the rotation axis is e_z) and the ½|∇ζ|× term vanishes.
    Everything else is as printed, with n = Y⁻¹r unnormalised and
    f_λλ = 2 r_BCᵀY⁻¹r_AC / (λ(1−λ)) (itself correct: it equals F''(λ)).

    Returns a dict of the B blocks (rows first index): rB, phiB, dlam_rB, dlam_phiB,
    rB_rB, phiB_rB, phiB_phiB, phiB_rA, phiB_phiA.
    """
    d = rA.shape[0]
    r = rB - rA  # correction 1
    s = lam * (1 - lam)
    Y = lam * PB + (1 - lam) * PA
    G = np.linalg.inv(Y)
    n = G @ r
    rAC = (1 - lam) * PA @ n
    rBC = -lam * PB @ n
    fll = 2 * rBC @ G @ rAC / s
    nA, nB = G @ rAC, G @ rBC
    nt = lam * nB + (1 - lam) * nA  # correction 2
    if d == 3:
        NL = NR = _cross3(n)
        RL_CB = _cross3(rBC)  # correction 4
        RR_AB = _cross3(r)
        cross_BC = np.cross(rBC, n)
        bracket = 0.5 * (np.outer(rBC, n) + np.outer(n, rBC)) - (rBC @ n) * np.eye(3)
    else:
        NL, NR = _cross2_row(n), -_cross2_row(n).T
        RL_CB = _cross2_row(rBC)
        RR_AB = -_cross2_row(r).T
        cross_BC = np.array([rBC[0] * n[1] - rBC[1] * n[0]])
        bracket = -(rBC @ n) * np.eye(1)  # correction 5
    MB = lam * NL @ PB + RL_CB
    out = {"rB": 2 * s * n, "phiB": 2 * s * cross_BC}
    out["dlam_rB"] = -2 / fll * nt
    out["dlam_phiB"] = dl = -2 / fll * (MB @ nA - lam * cross_BC)
    out["rB_rB"] = 2 * s * G - 4 / fll * np.outer(nt, nt)
    out["phiB_rB"] = 2 * s * MB @ G + 2 * np.outer(dl, nt)
    out["phiB_phiB"] = -fll * np.outer(dl, dl) + 2 * s * (bracket + lam * NL @ PB @ NR + MB @ G @ MB.T)
    out["phiB_rA"] = -out["phiB_rB"]
    skew = _cross3(out["phiB"]) if d == 3 else np.zeros((1, 1))
    out["phiB_phiA"] = -out["phiB_phiB"] + out["phiB_rB"] @ RR_AB - 0.5 * skew
    return out


#: The paper's closed forms and the kernel are two float64 evaluations of the same
#: quantities; they agree to a few hundred ulps of each block's size (measured ≲ 1e-14).
PAPER_RTOL = 1e-11

#: λ* is a float64 Newton result (error ~ε·cond); its first differences with
#: h = 1e-3 × small length resolve ~1e-9 relative (measured worst 1.2e-7 at h = 1e-4).
LAM_FD_RTOL = 1e-7


def _fd_lambda(base, steps):
    """Central differences (with one Richardson level) of λ* in the chart."""
    rA, PA, rB, PB = base
    nv = steps.shape[0]
    d = rA.shape[0]
    nl = nv // 2

    def lam_at(X):
        ra, rb = rA + X[:d], rB + X[nl : nl + d]
        if d == 2:
            EA, EB = rot2(X[d]), rot2(X[nl + d])
        else:
            EA = Rotation.from_rotvec(X[d:nl]).as_matrix()
            EB = Rotation.from_rotvec(X[nl + d :]).as_matrix()
        return pw_lambda(rb - ra, EA @ PA @ EA.T, EB @ PB @ EB.T, -1.0)[0]

    def one(scale):
        return np.array(
            [
                (lam_at(scale * steps[i] * e) - lam_at(-scale * steps[i] * e)) / (2 * scale * steps[i])
                for i, e in enumerate(np.eye(nv))
            ]
        )

    return (4 * one(0.5) - one(1.0)) / 3


@pytest.mark.parametrize("d", [2, 3])
def test_paper_section_VIA_formulas(d):
    rng = np.random.default_rng(100 + d)
    rA, PA, rB, PB = make_pairs(d, 40, rng, "general", (0.6, 2.0))
    bl = block_slices(d)
    for k in range(40):
        base = (rA[k], PA[k], rB[k], PB[k])
        z, lam, g, h, flag = pw_derivatives(*base, -1.0)
        for side, args in (("B", base), ("A", (rB[k], PB[k], rA[k], PA[k]))):
            # the A blocks follow by exchanging A and B (λ → 1 − λ), as the paper says
            p = paper_blocks(*args, lam if side == "B" else 1 - lam)
            S = (
                bl
                if side == "B"
                else {"rB": bl["rA"], "phiB": bl["phiA"], "rA": bl["rB"], "phiA": bl["phiB"]}
            )
            checks = {
                "rB": g[S["rB"]],
                "phiB": g[S["phiB"]],
                "rB_rB": h[S["rB"], S["rB"]],
                "phiB_rB": h[S["phiB"], S["rB"]],
                "phiB_phiB": h[S["phiB"], S["phiB"]],
                "phiB_rA": h[S["phiB"], S["rA"]],
                "phiB_phiA": h[S["phiB"], S["phiA"]],
            }
            for name, ref in checks.items():
                err = np.abs(p[name] - ref).max() / max(np.abs(ref).max(), 1e-300)
                assert err <= PAPER_RTOL, f"{side}: {name} relative error {err:.1e}"
        # λ derivatives against finite differences of λ*
        dl = _fd_lambda(base, 1e-3 * fd_steps(*base) / FD_H)
        p = paper_blocks(*base, lam)
        for name, s in (("dlam_rB", bl["rB"]), ("dlam_phiB", bl["phiB"])):
            err = np.abs(p[name] - dl[s]).max() / np.abs(dl[s]).max()
            assert err <= LAM_FD_RTOL, f"{name}: relative error {err:.1e}"


def test_paper_typos_are_typos():
    """The literal printed forms fail (so the corrections above are needed)."""
    rng = np.random.default_rng(120)
    rA, PA, rB, PB = (v[0] for v in make_pairs(3, 1, rng, "general", (1.0, 1.0)))
    z, lam, g, h, _ = pw_derivatives(rA, PA, rB, PB, -1.0)
    bl = block_slices(3)
    G = np.linalg.inv(lam * PB + (1 - lam) * PA)
    n_lit = G @ (rA - rB)  # r_AB = r_A − r_B as defined in Sec. III.A
    assert n_lit @ (rB - rA) < 0  # points from B to A, contradicting the text
    n = -n_lit
    rAC, rBC = (1 - lam) * PA @ n, -lam * PB @ n
    fll = 2 * rBC @ G @ rAC / (lam * (1 - lam))
    nt_lit = lam * G @ rAC + (1 - lam) * G @ rBC
    hess_lit = 2 * lam * (1 - lam) * G - 4 / fll * np.outer(nt_lit, nt_lit)
    assert not np.allclose(hess_lit, h[bl["rB"], bl["rB"]], rtol=1e-3)
    # "∇_B ζ = −∇_A ζ" fails for the rotation part
    assert not np.allclose(g[bl["phiB"]], -g[bl["phiA"]], rtol=1e-3)
    # Sec. III.A.1 form at contact, with r_AB = r_B − r_A: ∇_B ζ = 2 n̂ / (r_ABᵀ n̂)
    nh = n / np.linalg.norm(n)
    np.testing.assert_allclose(g[bl["rB"]], 2 * nh / ((rB - rA) @ nh), rtol=1e-12)
    np.testing.assert_allclose(
        g[bl["phiB"]],
        2 * np.cross(rBC, nh) / ((rB - rA) @ nh),
        rtol=1e-10,
        atol=1e-12 * np.abs(g).max(),
    )


# ------------------------------------------- (e) coincident centres, needle shapes
@pytest.mark.parametrize("d", [2, 3])
def test_coincident_centres_flagged(d):
    rng = np.random.default_rng(130 + d)
    _, PA, _, PB = make_pairs(d, 1, rng)
    rA = np.full(d, 0.37)
    lam, flag = pw_lambda(np.zeros(d), PA[0], PB[0], -1.0)
    assert flag == FLAG_COINCIDENT
    z, lam, normal, rC, gap, flag = pw_contact(rA, PA[0], rA.copy(), PB[0], -1.0)
    assert flag == FLAG_COINCIDENT and z == -1.0 and gap == -np.inf
    z, lam, g, h, flag = pw_derivatives(rA, PA[0], rA.copy(), PB[0], -1.0)
    assert flag == FLAG_COINCIDENT and z == -1.0
    assert np.all(g == 0) and np.all(h == 0)
    # a tiny but nonzero separation is not coincident (below |r| ~ 1e-154 r·r
    # underflows and the pair is reported coincident, which is harmless)
    z, lam, *_, flag = pw_contact(np.zeros(d), PA[0], np.full(d, 1e-100), PB[0], -1.0)
    assert flag == FLAG_OK and z < 0


@pytest.mark.parametrize("d", [2, 3])
def test_pair_derivatives_raises_on_coincident_centres(d):
    """The wrapper turns the kernel's FLAG_COINCIDENT into an error naming the pair."""
    centers = np.zeros((3, d))
    centers[1, 0], centers[2, 0] = 2.0, 10.0
    ori = [0.0, 0.0, 0.0] if d == 2 else [[1.0, 0, 0, 0]] * 3
    p = Packing(dim=d, centers=centers, semiaxes=[[1.0] * d] * 3, orientations=ori)
    net = contact_network(p)
    assert net.m == 1
    assert pair_derivatives(p, net)[0].shape == (1,)
    moved = centers.copy()
    moved[1] = moved[0]
    msg = f"pair_derivatives: particles 0 and 1 (image {[0] * d}) have coincident centres"
    with pytest.raises(InvalidPackingError, match=re.escape(msg)):
        pair_derivatives(p.replace(centers=moved), net)


@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("aspect", [1e1, 1e2, 1e3, 1e4])
def test_needles_converge(d, aspect):
    """Aspect ratios far beyond the paper's: λ* still converges (flag OK) to the
    maximiser of F, for all orientations and distances from 1e-3 to 10 (at 1e6 even
    the extended-precision reference loses its digits, so it is not tested)."""
    rng = np.random.default_rng(int(np.log10(aspect)) + 10 * d)
    m = 300
    a = np.ones((2 * m, d))
    a[:, 1:] = 1.0 / aspect
    a *= 10.0 ** rng.uniform(-1, 1, (2 * m, 1))
    PA = shape_inv(random_rotations(d, m, rng), a[:m])
    PB = shape_inv(random_rotations(d, m, rng), a[m:])
    u = rng.normal(size=(m, d))
    u /= np.linalg.norm(u, axis=1)[:, None]
    r = u * (10.0 ** rng.uniform(-3, 1, m))[:, None]
    zeta, lam, *_, flag = pw_contact_batch(np.zeros((m, d)), PA, r, PB)
    assert np.all(flag == FLAG_OK)
    assert np.all((lam > 0) & (lam < 1))
    # float64 cannot do better than ~ε·cond(Y) here, so the reference is extended
    # precision: F at the kernel's λ, and F's maximum refined by Newton
    Y = lam[:, None, None] * PB + (1 - lam)[:, None, None] * PA
    bound = NEEDLE_COND_FACTOR * EPS * np.linalg.cond(Y)
    f_at_lam = ld_F(lam, r, PA, PB)
    f_max = ld_F(ld_lambda(lam, r, PA, PB), r, PA, PB)
    # the kernel's λ is the maximiser as far as F can tell (F is flat there)
    assert np.all((f_max - f_at_lam) / (1 + np.abs(f_max)) <= bound)
    err = np.abs(zeta - f_max.astype(float)) / (1 + np.abs(zeta))
    assert np.all(err <= bound), (err / bound).max()


#: Needles: errors allowed, in units of ε·cond(Y).  Measured worst: 180 (3D, aspect
#: 1e3), i.e. ζ is good to ~2e-10 at aspect 100 — the kernel's adjugate inverse is
#: ~100× less accurate than an LU solve there (numpy: 9e-13); see docs/derivatives.md.
NEEDLE_COND_FACTOR = 1e3


def ld_F(lam, r, PA, PB):
    """F(λ) in extended precision."""
    lam = np.asarray(lam, dtype=LD)
    r, PA, PB = (np.asarray(v, dtype=LD) for v in (r, PA, PB))
    Y = lam[:, None, None] * PB + (1 - lam)[:, None, None] * PA
    return lam * (1 - lam) * np.einsum("ni,ni->n", r, _adj_solve_ld(Y, r)) - 1


def ld_lambda(lam, r, PA, PB, iters=8):
    """Newton on F'(λ) in extended precision from ``lam`` (kept inside (0, 1))."""
    lam = np.asarray(lam, dtype=LD)
    r, PA, PB = (np.asarray(v, dtype=LD) for v in (r, PA, PB))
    for _ in range(iters):
        Y = lam[:, None, None] * PB + (1 - lam)[:, None, None] * PA
        n = _adj_solve_ld(Y, r)
        f1 = (1 - 2 * lam) * np.einsum("ni,ni->n", r, n) - lam * (1 - lam) * np.einsum(
            "ni,nij,nj->n", n, PB - PA, n
        )
        f2 = -2 * np.einsum("ni,nij,nj->n", n, PB, _adj_solve_ld(Y, np.einsum("nij,nj->ni", PA, n)))
        new = lam - f1 / f2
        lam = np.where((new > 0) & (new < 1), new, lam)
    return lam
