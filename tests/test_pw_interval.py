"""Tests of the rigorous PW derivative enclosures (``jamcert.verify.pw_interval``).

The reference (stumpy's ``naive_*`` pattern; tests/naive.py) is an independent mpmath
evaluation at ``MP_DPS`` digits: ζ = max_λ F(λ) by a secant iteration on F'(λ) with
linear solves (no inverse formula, no derivative formula of pw.py), rotations by
Rodrigues' formula of the exponential chart, and the gradient/Hessian by central finite
differences of ζ itself.  The float centres/semiaxes/orientations are converted to
mpmath exactly, so the reference describes the stored geometry.

(a) enclosures contain the reference: cos/sin, λ*, local gradients and Hessians of
    random 2D/3D pairs (touching and separated, aspect ratios up to 10, spheroids), and
    the projected A / blocks of small packings (spheroid bases, periodic images);
(b) the radii are small (relative widths reported and bounded);
(c) end to end: the Fig. 5 scene (and the rectangular lattice with a flat-loaded
    stress) is proved jammed with the radii.
"""

import time

import mpmath as mp
import numpy as np
import pytest

import jamcert
from jamcert.geometry.pw import pw_contact, pw_derivatives
from jamcert.packing import Packing, Shape, symmetry_axis_index
from jamcert.scenes import scene
from jamcert.verify import prove_jammed
from jamcert.verify.geometry_enclosure import (
    derivative_enclosure,
    derivative_radii,
    exact_shape_matrices_3d,
    interval_inputs,
)
from jamcert.verify.pw_interval import (
    IV_OK,
    PIO2_1,
    PIO2_2,
    PIO2_3HI,
    PIO2_3LO,
    iv_cos_sin,
    iv_pair_derivatives,
)

#: Working precision of the reference.
MP_DPS = 60
#: Finite-difference step of the reference: central differences have truncation
#: ~h² ≈ 1e-32 and rounding ~10^-MP_DPS / h² ≈ 1e-32 (relative to the entries' scale).
FD_H = mp.mpf("1e-16")
#: Slack allowed outside an enclosure, relative to the block scale: the reference's own
#: error (~1e-30) is far below the enclosure widths (~1e-15), so this cannot hide a bug.
REF_SLACK = 1e-26
#: Relative widths the enclosures must beat (measured: ≤ ~3e-14 on these cases; the
#: rigorous proofs only need the radii far below the certified margin).
MAX_REL_WIDTH = 1e-10


# ------------------------------------------------------------------ mpmath reference
def mp_rot(dim, ori):
    """Rotation of the stored orientation: angle θ (2D) or quaternion q / |q| (3D)."""
    if dim == 2:
        t = mp.mpf(float(ori))
        c, s = mp.cos(t), mp.sin(t)
        return mp.matrix([[c, -s], [s, c]])
    w, x, y, z = (mp.mpf(float(v)) for v in ori)
    nn = w * w + x * x + y * y + z * z
    w, x, y, z = (v / mp.sqrt(nn) for v in (w, x, y, z))
    return mp.matrix([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def mp_shape(R, a):
    d = R.rows
    D = mp.diag([mp.mpf(float(v)) ** 2 for v in a])
    assert D.rows == d
    return R * D * R.T


def mp_expm(phi):
    """exp([φ]×) by Rodrigues' formula (2D: the rotation by φ)."""
    if len(phi) == 1:
        c, s = mp.cos(phi[0]), mp.sin(phi[0])
        return mp.matrix([[c, -s], [s, c]])
    K = mp.matrix([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    th = mp.sqrt(phi[0] ** 2 + phi[1] ** 2 + phi[2] ** 2)
    if th == 0:
        return mp.eye(3)
    return mp.eye(3) + (mp.sin(th) / th) * K + ((1 - mp.cos(th)) / th**2) * (K * K)


def mp_fprime(lam, r, PA, PB):
    Y = lam * PB + (1 - lam) * PA
    n = mp.lu_solve(Y, r)
    rgr = sum(r[k] * n[k] for k in range(r.rows))
    m = (PB - PA) * n
    nyn = sum(n[k] * m[k] for k in range(r.rows))
    return (1 - 2 * lam) * rgr - lam * (1 - lam) * nyn


def mp_F(lam, r, PA, PB):
    Y = lam * PB + (1 - lam) * PA
    n = mp.lu_solve(Y, r)
    return lam * (1 - lam) * sum(r[k] * n[k] for k in range(r.rows)) - 1


def mp_lambda(r, PA, PB, lam0):
    """Root of F' by the secant method from the float λ₀ (F is concave: unique root)."""
    x0 = mp.mpf(lam0)
    x1 = x0 * (1 + mp.mpf("1e-9"))
    f0, f1 = mp_fprime(x0, r, PA, PB), mp_fprime(x1, r, PA, PB)
    for _ in range(60):
        if f1 == f0:
            break
        x2 = x1 - f1 * (x1 - x0) / (f1 - f0)
        x0, f0 = x1, f1
        x1, f1 = x2, mp_fprime(x2, r, PA, PB)
        if abs(x1 - x0) < mp.mpf(10) ** (-MP_DPS + 5):
            break
    return x1


class MpPair:
    """ζ of one pair as a function of local coordinates [r_A, φ_A, r_B, φ_B] (mpmath)."""

    def __init__(self, rA, PA, rB, PB, lam0):
        self.rA, self.rB, self.PA, self.PB = rA, rB, PA, PB
        self.d = rA.rows
        self.nr = 1 if self.d == 2 else 3
        self.lam0 = lam0

    def zeta(self, x):
        d, nr = self.d, self.nr
        nl = d + nr
        rA = self.rA + mp.matrix(x[:d])
        rB = self.rB + mp.matrix(x[nl:nl + d])
        EA, EB = mp_expm(x[d:nl]), mp_expm(x[nl + d:])
        PA = EA * self.PA * EA.T
        PB = EB * self.PB * EB.T
        r = rB - rA
        lam = mp_lambda(r, PA, PB, self.lam0)
        return mp_F(lam, r, PA, PB)

    def derivatives(self):
        nv = 2 * (self.d + self.nr)
        h = FD_H
        z = [mp.mpf(0)] * nv
        f0 = self.zeta(z)

        def at(*steps):
            x = list(z)
            for k, s in steps:
                x[k] += s
            return self.zeta(x)

        g = [None] * nv
        H = [[None] * nv for _ in range(nv)]
        fp = [at((k, h)) for k in range(nv)]
        fm = [at((k, -h)) for k in range(nv)]
        for k in range(nv):
            g[k] = (fp[k] - fm[k]) / (2 * h)
            H[k][k] = (fp[k] - 2 * f0 + fm[k]) / h**2
        for k in range(nv):
            for q in range(k + 1, nv):
                v = (at((k, h), (q, h)) - at((k, h), (q, -h)) - at((k, -h), (q, h))
                     + at((k, -h), (q, -h))) / (4 * h * h)
                H[k][q] = H[q][k] = v
        return f0, g, H


def mp_pair(packing, i, j, image, lam0):
    d = packing.dim
    R = [mp_rot(d, packing.orientations[p]) for p in (i, j)]
    P = [mp_shape(R[k], packing.semiaxes[p]) for k, p in enumerate((i, j))]
    rA = mp.matrix([mp.mpf(float(v)) for v in packing.centers[i]])
    rB = mp.matrix([mp.mpf(float(v)) for v in packing.centers[j]])
    if packing.box is not None:
        for q in range(d):
            for k in range(d):
                rB[k] += int(image[q]) * mp.mpf(float(packing.box[q, k]))
    return MpPair(rA, P[0], rB, P[1], lam0), R


def mp_contains(iv, ref, scale):
    """lo − slack ≤ ref ≤ hi + slack, compared in mpmath (no rounding of ref)."""
    slack = mp.mpf(REF_SLACK) * scale
    return mp.mpf(float(iv[0])) - slack <= ref <= mp.mpf(float(iv[1])) + slack


# ------------------------------------------------------------------ random geometry
def random_pair(rng, dim, kind, sep):
    """Two particles of random shape/orientation, touching (sep = 1) or apart (sep > 1)."""
    if dim == 2:
        def axes():
            return np.array([1.0, rng.uniform(0.1, 1.0)]) * rng.uniform(0.5, 2.0)
        a = np.array([axes(), axes()])
        ori = rng.uniform(-np.pi, np.pi, 2)
    else:
        def axes():
            if kind == "spheroid":
                b, c = rng.uniform(0.5, 2.0), rng.uniform(0.1, 1.0)
                return np.array([b, b, b * c])[rng.permutation(3)]
            return np.array([1.0, rng.uniform(0.3, 1.0), rng.uniform(0.1, 1.0)]) * rng.uniform(0.5, 2.0)
        a = np.array([axes(), axes()])
        ori = rng.normal(size=(2, 4))
        ori /= np.linalg.norm(ori, axis=1, keepdims=True)
    p0 = Packing(dim=dim, centers=np.zeros((2, dim)), semiaxes=a, orientations=ori)
    P = p0.shape_matrices_inv()
    u = rng.normal(size=dim)
    u /= np.linalg.norm(u)
    z, *_ = pw_contact(np.zeros(dim), P[0], u, P[1], -1.0)
    c1 = u / np.sqrt(1.0 + z) * sep
    c0 = rng.uniform(-3, 3, dim)
    return Packing(dim=dim, centers=np.array([c0, c0 + c1]), semiaxes=a, orientations=ori)


def local_enclosure(packing, i=0, j=1):
    _, P = interval_inputs(packing)
    c = packing.centers
    r = np.stack([c[j] - c[i]] * 2, axis=-1)  # exact below: checked by the caller
    assert np.all((c[j] - c[i]) + c[i] == c[j])
    nv = 6 if packing.dim == 2 else 12
    grad = np.zeros((nv, 2))
    hess = np.zeros((nv, nv, 2))
    llo, lhi, flag = iv_pair_derivatives(r, P[i], P[j], -1.0, grad, hess)
    return llo, lhi, flag, grad, hess, P


# ------------------------------------------------------------------ (a) containment
def test_pi_over_two_split():
    """π/2 ∈ c₁ + c₂ + [c₃lo, c₃hi], and c₁, c₂ have ≤ 33 significant bits (exact k·c)."""
    with mp.workdps(100):
        rest = mp.pi / 2 - mp.mpf(PIO2_1) - mp.mpf(PIO2_2)
        assert mp.mpf(PIO2_3LO) <= rest <= mp.mpf(PIO2_3HI)
    for c in (PIO2_1, PIO2_2):
        m, _ = np.frexp(c)
        assert float(m * 2.0**33) == np.floor(m * 2.0**33)


@pytest.mark.parametrize("theta", [0.0, 1e-300, 0.3, -0.3, np.pi / 4, 1.0, 1.5707963267948966, -1.57,
                                   2.5, -2.5, 3.141592653589793, -7.0, 100.0, 12345.678, 9.9e5])
def test_cos_sin_enclosure(theta):
    clo, chi, slo, shi = iv_cos_sin(theta)
    with mp.workdps(MP_DPS):
        c, s = mp.cos(mp.mpf(theta)), mp.sin(mp.mpf(theta))
        assert clo <= c <= chi and slo <= s <= shi
    assert chi - clo <= 8 * np.spacing(1.0) and shi - slo <= 8 * np.spacing(1.0)


def test_cos_sin_random_and_out_of_range():
    rng = np.random.default_rng(11)
    with mp.workdps(MP_DPS):
        for theta in np.concatenate([rng.uniform(-10, 10, 200), rng.uniform(-1e5, 1e5, 50)]):
            clo, chi, slo, shi = iv_cos_sin(theta)
            assert clo <= mp.cos(mp.mpf(theta)) <= chi
            assert slo <= mp.sin(mp.mpf(theta)) <= shi
    assert np.isnan(iv_cos_sin(1e7)[0])


def test_exact_shape_matrices_3d():
    """3D X⁻¹ from exact integer arithmetic: contains the 60-digit P, ≤ 2 ulp wide."""
    rng = np.random.default_rng(8)
    q = rng.normal(size=(40, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    q[0] = [1.0, 0.0, 0.0, 0.0]
    q[1] = [3.0, -1e-9, 2.0, 0.5]  # far from unit: R is the rotation of q/|q|
    a = rng.uniform(0.1, 2.0, (40, 3))
    a[2] = [1e-3, 3e5, 1.0]
    a[0] = [1.0, 0.5, 2.0]
    P = exact_shape_matrices_3d(a, q)
    assert np.all(P[0, ..., 0] == P[0, ..., 1])  # identity rotation, dyadic a²: exact
    assert np.all(np.nextafter(np.nextafter(P[..., 0], np.inf), np.inf) >= P[..., 1])  # ≤ 2 ulp
    with mp.workdps(MP_DPS):
        for k in range(q.shape[0]):
            Pm = mp_shape(mp_rot(3, q[k]), a[k])
            for i in range(3):
                for j in range(3):
                    assert mp.mpf(P[k, i, j, 0]) <= Pm[i, j] <= mp.mpf(P[k, i, j, 1]), (k, i, j)


CASES = (
    [(2, "ellipse", 1.0, s) for s in range(4)]
    + [(2, "ellipse", 1.25, s) for s in range(2)]
    + [(3, "spheroid", 1.0, 0), (3, "ellipsoid", 1.0, 1), (3, "spheroid", 1.2, 2)]
)


@pytest.mark.parametrize("dim,kind,sep,seed", CASES)
def test_local_derivatives_contain_reference(dim, kind, sep, seed):
    """λ*, ∇ζ, ∇²ζ enclosures of random pairs contain the 60-digit reference."""
    rng = np.random.default_rng(1000 * dim + seed)
    pk = random_pair(rng, dim, kind, sep)
    llo, lhi, flag, grad, hess, _ = local_enclosure(pk)
    assert flag == IV_OK
    P = pk.shape_matrices_inv()
    zf, lamf, gf, hf, _ = pw_derivatives(pk.centers[0], P[0], pk.centers[1], P[1], -1.0)
    with mp.workdps(MP_DPS):
        ref, _ = mp_pair(pk, 0, 1, None, lamf)
        r = ref.rB - ref.rA
        lam = mp_lambda(r, ref.PA, ref.PB, lamf)
        assert llo <= lam <= lhi
        z, g, H = ref.derivatives()
        gm = np.array(g, dtype=object)
        Hm = np.array(H, dtype=object)
        scale_g = float(max(abs(v) for v in g))
        scale_h = float(max(abs(v) for row in H for v in row))
        bad_g = [k for k in range(gm.size) if not mp_contains(grad[k], gm[k], scale_g)]
        bad_h = [(k, q) for k in range(Hm.shape[0]) for q in range(Hm.shape[1])
                 if not mp_contains(hess[k, q], Hm[k, q], scale_h)]
        # the zero-radius float values are not enclosures: the test can tell
        float_miss = sum(not mp_contains((v, v), gm[k], scale_g) for k, v in enumerate(gf))
        g = np.array([float(v) for v in g])
        H = np.array([[float(v) for v in row] for row in H])
    assert not bad_g, (bad_g, grad, g)
    assert not bad_h, bad_h
    assert float_miss > 0
    # the float derivatives agree with the reference (sanity of the reference itself)
    assert np.abs(gf - g).max() <= 1e-10 * scale_g
    assert np.abs(hf - H).max() <= 1e-9 * scale_h
    # (b) small widths
    assert (grad[:, 1] - grad[:, 0]).max() <= MAX_REL_WIDTH * scale_g
    assert (hess[..., 1] - hess[..., 0]).max() <= MAX_REL_WIDTH * scale_h


def mp_basis(packing, dof, p, R):
    """Particle p's DOF basis (n_local, max_dof) in mpmath: spheroid axes from the exact R."""
    B = [[mp.mpf(float(v)) for v in row] for row in dof.basis[p]]
    if packing.dim == 3 and packing.shapes[p] == Shape.SPHEROID and dof.ndof[p] > 0:
        k = int(symmetry_axis_index(packing.semiaxes)[p])
        nd = int(dof.ndof[p])
        for c, m in zip((nd - 2, nd - 1), ((k + 1) % 3, (k + 2) % 3), strict=True):
            for a in range(3):
                B[3 + a][c] = R[a, m]
    return B


PROJECTED = [
    (2, "ellipse", 1.0, 0, False),
    (2, "ellipse", 1.0, 1, True),
    (3, "spheroid", 1.0, 0, True),
    (3, "spheroid", 1.1, 3, False),
    (2, "ellipse", 1.0, 2, "self"),
    (3, "spheroid", 1.0, 4, "self"),
]


@pytest.mark.parametrize("dim,kind,sep,seed,periodic", PROJECTED)
def test_projected_A_and_blocks_contain_reference(dim, kind, sep, seed, periodic):
    """A ± A_rad and blocks ± blocks_rad contain Tᵀ∇ζ and Tᵀ∇²ζ T of the exact geometry."""
    rng = np.random.default_rng(77 + 10 * dim + seed)
    pk = random_pair(rng, dim, kind, sep)
    if periodic == "self":
        # one particle touching its own periodic image: A sums both sides' gradients
        box = np.diag(rng.uniform(8.0, 9.0, dim))
        P = pk.shape_matrices_inv()
        z, *_ = pw_contact(np.zeros(dim), P[0], box[0], P[0], -1.0)
        box[0] = box[0] / np.sqrt(1.0 + z)
        img = np.zeros(dim, dtype=int)
        img[0] = 1
        pk = Packing(dim=dim, centers=pk.centers[:1], semiaxes=pk.semiaxes[:1],
                     orientations=pk.orientations[:1], box=box, contacts=[(0, 0, tuple(img))])
    elif periodic:
        box = np.diag(rng.uniform(8.0, 9.0, dim))
        box[0, 1] = 0.37  # triclinic
        img = np.zeros(dim, dtype=int)
        img[0] = 1
        c = pk.centers.copy()
        c[1] = c[1] - img @ box
        pk = Packing(dim=dim, centers=c, semiaxes=pk.semiaxes, orientations=pk.orientations,
                     box=box, contacts=[(0, 1, tuple(img))])
    else:
        pk = Packing(dim=dim, centers=pk.centers, semiaxes=pk.semiaxes, orientations=pk.orientations,
                     frozen=[False, False], contacts=[(0, 1)])
    net = jamcert.contact_network(pk)
    system = jamcert.assemble(pk, net)
    enc = derivative_enclosure(pk, net, system)
    A = system.A.toarray()
    Ar = enc.A_rad.toarray()
    assert enc.A_rad.nnz == system.A.nnz
    K = system.blocks.shape[1]
    kmax = K // 2
    pj = 0 if periodic == "self" else 1
    with mp.workdps(MP_DPS):
        ref, R = mp_pair(pk, 0, pj, net.image[0], float(net.lam[0]))
        _, g, H = ref.derivatives()
        nl = len(g) // 2
        T = [[mp.mpf(0)] * K for _ in range(2 * nl)]
        for side, p in enumerate((0, pj)):
            B = mp_basis(pk, system.dof, p, R[side])
            for ll in range(nl):
                for k in range(min(kmax, len(B[0]))):
                    T[side * nl + ll][side * kmax + k] = B[ll][k]
        ok = system.index[0] >= 0
        scale = float(max(abs(v) for v in g))
        hscale = float(max(abs(v) for row in H for v in row))
        gsum = {}
        for a in range(K):
            if ok[a]:
                row = system.index[0, a]
                gsum[row] = gsum.get(row, 0) + sum(T[x][a] * g[x] for x in range(2 * nl))
        for row, ga in gsum.items():
            assert mp_contains((A[row, 0] - Ar[row, 0], A[row, 0] + Ar[row, 0]), ga, scale)
        for a in range(K):
            if not ok[a]:
                continue
            for b in range(K):
                if not ok[b]:
                    continue
                hab = sum(T[x][a] * H[x][y] * T[y][b] for x in range(2 * nl) for y in range(2 * nl)
                          if T[x][a] != 0 and T[y][b] != 0)
                mid, rad = system.blocks[0, a, b], enc.blocks_rad[0, a, b]
                assert mp_contains((mid - rad, mid + rad), hab, hscale), (a, b)
    assert enc.rel_width_A <= MAX_REL_WIDTH and enc.rel_width_blocks <= MAX_REL_WIDTH
    assert np.all(enc.blocks_rad[0][~ok][:, ~ok] == 0)


# ------------------------------------------------------------------ (c) end to end
def self_stress(system):
    _, _, vt = np.linalg.svd(system.A.toarray())
    f = vt[-1]
    return f / f.mean()


def test_fig5_proved_with_geometry_radii():
    p = scene("fig5")
    net = jamcert.contact_network(p)
    system = jamcert.assemble(p, net)
    f = self_stress(system)
    assert np.all(f > 0)
    A_rad, blocks_rad = derivative_radii(p, net, system)
    assert A_rad.shape == system.A.shape and blocks_rad.shape == system.blocks.shape
    assert np.all(A_rad.data > 0)  # nonzero radii: the stored geometry is not representable
    res = prove_jammed(system, f, A_rad=A_rad, blocks_rad=blocks_rad)
    assert res["proved"], res["message"]
    # the radii enter the enclosure: huge radii must defeat the proof (the test can fail)
    big = prove_jammed(system, f, k=res["k"], A_rad=A_rad * 1e14, blocks_rad=blocks_rad * 1e14,
                       margin=False)
    assert not big["proved"]


def test_rectangular_lattice_flat_loaded_stress_proved():
    """Fig. 17 lattice: f = 1 on tip contacts, 2α² on flat ones (above the critical ratio)."""
    alpha = 2.0
    p = scene("rectangular_lattice")
    net = jamcert.contact_network(p)
    system = jamcert.assemble(p, net)
    flat = np.abs(net.normal[:, 1]) > 0.5
    f = np.where(flat, 2 * alpha**2, 1.0)
    f = f / f.mean()
    assert np.abs(system.A @ f).max() <= 1e-12
    A_rad, blocks_rad = derivative_radii(p, net, system)
    res = prove_jammed(system, f, A_rad=A_rad, blocks_rad=blocks_rad)
    assert res["proved"], res["message"]


def test_timing_many_contacts():
    """(b) speed: a 3D periodic lattice of spheroids, ~5·10³ contacts, in about a second."""
    n1 = 12
    a = np.array([1.0, 1.0, 0.6])
    g = np.stack(np.meshgrid(*[np.arange(n1)] * 3, indexing="ij"), -1).reshape(-1, 3).astype(float)
    centers = g * 2 * a
    box = np.diag(2 * a * n1)
    rng = np.random.default_rng(5)
    q = np.tile([1.0, 0, 0, 0], (centers.shape[0], 1)) + 1e-3 * rng.normal(size=(centers.shape[0], 4))
    p = Packing(dim=3, centers=centers, semiaxes=np.tile(a, (centers.shape[0], 1)),
                orientations=q / np.linalg.norm(q, axis=1, keepdims=True), box=box)
    net = jamcert.contact_network(p, tol=1e-2, check_overlaps=False)
    system = jamcert.assemble(p, net)
    derivative_enclosure(p, net, system)  # warm-up (JIT cache)
    t0 = time.perf_counter()
    enc = derivative_enclosure(p, net, system)
    dt = time.perf_counter() - t0
    print(f"M = {net.m}: {dt:.2f} s, {1e6 * dt / net.m:.1f} us/contact, rel widths "
          f"A {enc.rel_width_A:.1e}, blocks {enc.rel_width_blocks:.1e}")
    assert net.m > 5000
    assert dt < 5.0  # measured ~0.8 s (≈ 160 us/contact; float assemble ≈ 50 us/contact)
    assert enc.rel_width_A <= MAX_REL_WIDTH and enc.rel_width_blocks <= MAX_REL_WIDTH


def test_mismatched_spheroid_basis_is_refused():
    """A DOF basis that is not the exact R e_m of the quaternion must not get radii."""
    import dataclasses

    from jamcert.verify.geometry_enclosure import EnclosureError

    rng = np.random.default_rng(3)
    pk = random_pair(rng, 3, "spheroid", 1.0)
    pk = Packing(dim=3, centers=pk.centers, semiaxes=pk.semiaxes, orientations=pk.orientations,
                 contacts=[(0, 1)])
    net = jamcert.contact_network(pk)
    system = jamcert.assemble(pk, net)
    basis = system.dof.basis.copy()
    nd = int(system.dof.ndof[0])
    basis[0, 3:, nd - 1] = basis[0, 3:, nd - 2]  # wrong axis
    bad = dataclasses.replace(system, dof=dataclasses.replace(system.dof, basis=basis))
    with pytest.raises(EnclosureError, match="not the lab axis"):
        derivative_radii(pk, net, bad)


def test_rotated_ellipsoid_among_six_proved():
    """3D end to end: the ellipsoid cell, rigidly rotated to a generic orientation (so the
    geometry is not representable and the radii are nonzero), stress f_x < f_y < f_z."""
    from scipy.spatial.transform import Rotation

    p = scene("ellipsoid_among_six")
    rot = Rotation.from_rotvec([0.3, -0.5, 0.7])
    q = rot * Rotation.from_quat(np.roll(p.orientations.copy(), -1, axis=1))
    p = p.replace(centers=rot.apply(p.centers.copy()), orientations=np.roll(q.as_quat(), 1, axis=1),
                  contacts=None)
    net = jamcert.contact_network(p)
    system = jamcert.assemble(p, net)
    assert net.m == 6
    axis = np.argmax(np.abs(rot.inv().apply(net.normal.copy())), axis=1)
    f = np.array([1.0, 2.0, 3.0])[axis]
    f = f / f.mean()
    assert np.abs(system.A @ f).max() <= 1e-12
    enc = derivative_enclosure(p, net, system)
    assert enc.A_rad.data.max() > 0 and enc.blocks_rad.max() > 0
    assert enc.rel_width_A <= MAX_REL_WIDTH and enc.rel_width_blocks <= MAX_REL_WIDTH
    res = prove_jammed(system, f, A_rad=enc.A_rad, blocks_rad=enc.blocks_rad)
    assert res["proved"], res["message"]
