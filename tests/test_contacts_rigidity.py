"""Tests of contact detection (``geometry.contacts``) and of A, H(f), H_k (``rigidity``).

* contact detection against a brute force over all pairs and periodic images;
* A against the pair gradients projected on the DOF bases, and against finite
  differences of ζ for whole-packing motions (every particle moved along a global DOF
  vector, straight lines in the exponential chart);
* H(f) against second differences of fᵀζ along the same motions;
* the spheroid spin is a null direction of the local Hessian;
* invariances (hypothesis, deterministic): translation, rotation, relabelling, scaling.
"""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from naive import naive_canonical, naive_pair_zetas
from scipy.spatial.transform import Rotation

from jamcert.errors import InvalidPackingError, OverlapError
from jamcert.geometry.contacts import candidate_pairs, contact_network, pair_geometry
from jamcert.geometry.pw import FLAG_OK, pw_contact, pw_derivatives
from jamcert.packing import Packing, Shape, dof_model, matrix_to_quaternion, symmetry_axis_index
from jamcert.rigidity.assembly import assemble
from jamcert.scenes import scene

#: Deterministic hypothesis profile (scipy's conftest style), applied per test.
HYP = settings(derandomize=True, max_examples=8, deadline=None, database=None)

#: Largest tol for which every pair with ζ ≤ tol is guaranteed to be a candidate:
#: ζ ≤ tol ⇒ centre distance ≤ √(1 + tol)·(sum of bounding radii), and candidates reach
#: (1 + NEAR_MARGIN) = 1.25 of it; √1.5 ≈ 1.22 < 1.25.
BRUTE_TOL = 0.5

#: ζ, A and H after a rigid motion or relabelling: the same float64 computation on
#: rotated/translated inputs, so they agree to rounding (measured ≲ 1e-13 relative).
INV_RTOL = 1e-10

#: Finite differences of ζ along whole-packing motions (float64, Richardson h, h/2):
#: first derivatives resolve ~1e-10, second ~1e-7 relative (rounding ε/h²); these
#: are ~30× above the measured worst.
A_FD_RTOL = 1e-8
H_FD_RTOL = 3e-6


# --------------------------------------------------------------------------- builders
def random_orientations(d, n, rng):
    if d == 2:
        return rng.uniform(-np.pi, np.pi, n)
    return Rotation.random(n, random_state=rng).as_quat()[:, [3, 0, 1, 2]]


def random_box(d, rng, size):
    """A triclinic box: rows are lattice vectors, sheared and of unequal lengths."""
    box = np.diag(size * rng.uniform(0.8, 1.2, d))
    box[np.tril_indices(d, -1)] = size * rng.uniform(-0.4, 0.4, d * (d - 1) // 2)
    return box


def random_packing(d, n, rng, box_size=None, shapes="mixed"):
    """Random (overlapping) particles; centres unwrapped (not inside the box)."""
    if shapes == "mixed":
        a = rng.uniform(0.3, 1.0, (n, d))
        a[: n // 4] = a[: n // 4, :1]  # disks/spheres
        if d == 3:
            a[n // 4 : n // 2, 1] = a[n // 4 : n // 2, 0]  # spheroids
    else:
        a = rng.uniform(0.3, 1.0, (n, d))
    box = None
    if box_size is None:
        c = rng.uniform(0, 1.5 * n ** (1 / d), (n, d))
    else:
        box = random_box(d, rng, box_size)
        frac = rng.uniform(-1.5, 2.5, (n, d))  # unwrapped on purpose
        c = frac @ box
    return Packing(dim=d, centers=c, semiaxes=a, orientations=random_orientations(d, n, rng), box=box)


def touching_distance(rA, PA, PB, u):
    """t such that the pair at r = t u touches (μ is homogeneous of degree 1 in r)."""
    z = pw_contact(np.zeros_like(u), PA, u, PB, -1.0)[0]
    return 1.0 / np.sqrt(z + 1.0)


def chain_packing(d, seed, n=5):
    """An open chain: each particle exactly touches the previous one (ζ ~ 1e-16),
    directions within ±35° of +x so that no other pair comes near contact."""
    rng = np.random.default_rng(seed)
    if d == 2:
        a = np.array([[1.0, 0.5], [0.7, 0.7], [1.0, 0.3], [0.6, 0.4], [0.8, 0.8]])[:n]
    else:
        a = np.array([[1.0, 0.5, 0.3], [0.7, 0.7, 0.7], [0.4, 0.4, 0.9], [0.6, 0.8, 0.5], [0.9, 0.5, 0.5]])[
            :n
        ]
    a = a * rng.uniform(0.8, 1.2, (n, 1))
    ori = random_orientations(d, n, rng)
    tmp = Packing(dim=d, centers=np.zeros((n, d)), semiaxes=a, orientations=ori)
    P = tmp.shape_matrices_inv()
    c = np.zeros((n, d))
    for k in range(1, n):
        u = np.zeros(d)
        ang = rng.uniform(-0.6, 0.6, d - 1)
        u[0] = 1.0
        u[1:] = np.tan(ang)
        u /= np.linalg.norm(u)
        c[k] = c[k - 1] + u * touching_distance(c[k - 1], P[k - 1], P[k], u)
    return Packing(dim=d, centers=c, semiaxes=a, orientations=ori)


# -------------------------------------------------------------------------- helpers
#: Agreement of two compilations of the same PW formulas (batch and single-pair kernels):
#: ~200 flops of a well-conditioned formula give ≤ 1e-13 relative; a decade of margin.
KERNEL_RTOL = 1e-12


def brute_force_contacts(p, tol, reach=3):
    return {k: z for k, z in naive_pair_zetas(p, reach=reach).items() if z <= tol}


def move(p, dof, Q, t):
    """The packing moved by t·Q (global reduced DOFs): centres r + t Δr, rotations
    exp([t Δφ]×) R (3D) or θ + t Δφ (2D) — a straight line in the exponential chart."""
    loc = dof.expand(Q)
    d = p.dim
    c = p.centers + t * loc[:, :d]
    if d == 2:
        ori = p.orientations + t * loc[:, 2]
    else:
        R = Rotation.from_rotvec(t * loc[:, 3:]).as_matrix() @ p.rotations
        ori = matrix_to_quaternion(R)
    return p.replace(centers=c, orientations=ori)


def contact_zetas(p, net):
    z, *_, flag = pair_geometry(p, net.i, net.j, net.image)
    assert np.all(flag == FLAG_OK)
    return z


def fd_motion(p, net, dof, Q, h):
    """First and second t-derivatives of ζ(t) of every contact, Richardson (h, h/2)."""
    z0 = contact_zetas(p, net)

    def diffs(hh):
        zp = contact_zetas(move(p, dof, Q, hh), net)
        zm = contact_zetas(move(p, dof, Q, -hh), net)
        return (zp - zm) / (2 * hh), (zp - 2 * z0 + zm) / hh**2

    g1, s1 = diffs(h)
    g2, s2 = diffs(h / 2)
    return (4 * g2 - g1) / 3, (4 * s2 - s1) / 3


def dense_A_from_local(p, net, sys):
    """A rebuilt densely from the local pair gradients and the DOF bases."""
    dof = sys.dof
    nl = dof.basis.shape[1]
    A = np.zeros((dof.n_dof, net.m))
    for c in range(net.m):
        for part, sl in ((net.i[c], slice(0, nl)), (net.j[c], slice(nl, 2 * nl))):
            k = dof.ndof[part]
            if k:
                o = dof.offsets[part]
                A[o : o + k, c] += dof.basis[part, :, :k].T @ sys.grad_local[c, sl]
    return A


# --------------------------------------------------------------- contact detection
@pytest.mark.parametrize("d", [2, 3])
@pytest.mark.parametrize("box_size", [None, 2.5, 4.0])
def test_contacts_match_brute_force(d, box_size):
    rng = np.random.default_rng(d * 10 + (0 if box_size is None else int(box_size)))
    n = 8 if d == 2 else 6
    p = random_packing(d, n, rng, box_size)
    net = contact_network(p, tol=BRUTE_TOL, check_overlaps=False, n_near=1000)
    got = {naive_canonical(a, b, m): z for a, b, m, z in zip(net.i, net.j, net.image, net.zeta, strict=True)}
    assert len(got) == net.m  # no duplicates
    # box_size 2.5 is smaller than the cutoff: many images of the same pair
    reach = 3 if box_size is None or box_size > 3 else 5
    ref = brute_force_contacts(p, BRUTE_TOL, reach)
    assert set(got) == set(ref)
    assert len(ref) >= 2
    for k, z in ref.items():
        assert abs(got[k] - z) <= 1e-13 * (1 + abs(z))
    # near pairs: the closest non-contacts, sorted, never contacts themselves
    near = [
        naive_canonical(a, b, m)
        for a, b, m in zip(net.near["i"], net.near["j"], net.near["image"], strict=True)
    ]
    assert not set(near) & set(got)
    assert np.all(np.diff(net.near["zeta"]) >= 0) and np.all(net.near["zeta"] > BRUTE_TOL)
    if box_size is not None:
        assert any(any(k[2]) for k in ref)  # contacts through images are exercised


@pytest.mark.parametrize("d", [2, 3])
def test_candidates_are_superset_of_bounding_sphere_pairs(d):
    rng = np.random.default_rng(5 + d)
    p = random_packing(d, 10, rng, 4.0)
    ci, cj, cn = candidate_pairs(p, margin=0.25)
    cand = {naive_canonical(a, b, m) for a, b, m in zip(ci, cj, cn, strict=True)}
    assert len(cand) == ci.size
    rad = p.bounding_radii
    for i in range(p.n):
        for j in range(i, p.n):
            for n in itertools.product(range(-3, 4), repeat=d):
                if i == j and not any(n):
                    continue
                dist = np.linalg.norm(p.centers[j] + np.array(n) @ p.box - p.centers[i])
                within = dist <= 1.25 * (rad[i] + rad[j])
                assert within == (naive_canonical(i, j, n) in cand)


def test_overlap_and_coincident_errors():
    p = Packing(
        dim=2,
        centers=[[0.0, 0], [1.5, 0], [10, 0]],
        semiaxes=[[1.0, 0.5]] * 3,
        orientations=[0.0, 0, 0],
    )
    with pytest.raises(OverlapError, match=r"\(0, 1, image \[0, 0\]\): ζ = -0\.4") as ei:
        contact_network(p)
    assert ei.value.pairs[0][:2] == (0, 1) and ei.value.pairs[0][3] < 0
    q = p.replace(centers=[[0.0, 0], [0, 0], [10, 0]])
    with pytest.raises(InvalidPackingError, match="particles 0 and 1.*coincident"):
        contact_network(q)
    # two frozen particles may overlap: their pair is dropped
    r = p.replace(frozen=[True, True, False])
    assert contact_network(r).m == 0
    with pytest.raises(InvalidPackingError, match="tol"):
        contact_network(p, tol=-1.0)
    with pytest.raises(InvalidPackingError, match="gap_tol"):
        contact_network(p, gap_tol=-1.0)


def test_gap_tol_and_explicit_contacts():
    p = Packing(
        dim=2,
        centers=[[0.0, 0], [2.001, 0], [4.3, 0.0]],
        semiaxes=[[1.0, 0.5]] * 3,
        orientations=[0.0, 0, 0],
    )
    assert contact_network(p).m == 0
    net = contact_network(p, gap_tol=2e-3)
    assert net.as_list() == [[0, 1, [0, 0]]]
    assert np.isclose(net.gap[0], 1e-3)
    # explicit contacts are evaluated whatever their gap, even far non-candidates
    q = p.replace(contacts=[[1, 0], [0, 2]])
    net = contact_network(q)
    assert [(int(a), int(b)) for a, b in zip(net.i, net.j, strict=True)] == [(1, 0), (0, 2)]
    assert net.zeta[1] > 1.0


# ------------------------------------------------------------------ A and H blocks
def periodic_test_system(d, seed, n=6):
    rng = np.random.default_rng(seed)
    p = random_packing(d, n, rng, 3.5 if d == 2 else 3.0)
    p = p.replace(frozen=[False] * (n - 1) + [bool(seed % 2)])
    net = contact_network(p, tol=BRUTE_TOL, check_overlaps=False)
    assert net.m > 0 and np.any(net.image != 0)
    return p, net, assemble(p, net)


@pytest.mark.parametrize("d,seed", [(2, 0), (2, 1), (3, 0), (3, 1)])
def test_A_columns_are_projected_pair_gradients(d, seed):
    p, net, sys = periodic_test_system(d, seed)
    A = sys.A.toarray()
    assert A.shape == (sys.dof.n_dof, net.m)
    np.testing.assert_array_equal(sys.zeta, net.zeta)
    np.testing.assert_allclose(A, dense_A_from_local(p, net, sys), rtol=0, atol=1e-14 * abs(A).max())
    # and the local gradients are the single-pair kernel's.  The batch kernel is another
    # compilation of the same formulas: LLVM may contract a·b + c into an FMA in one and not
    # the other, and the host CPU decides which (issue 10), so the two agree to a few ulps
    # of the block's scale, never bit for bit.  ~200 flops of a well-conditioned formula
    # (λ* is a simple maximum) give ≤ 1e-13 relative; 1e-12 leaves a decade.
    P = p.shape_matrices_inv()
    for c in range(net.m):
        rB = p.centers[net.j[c]] + net.image[c] @ p.box
        z, lam, g, h, f = pw_derivatives(p.centers[net.i[c]], P[net.i[c]], rB, P[net.j[c]], -1.0)
        np.testing.assert_allclose(sys.grad_local[c], g, rtol=0, atol=KERNEL_RTOL * np.abs(g).max())
        np.testing.assert_allclose(sys.hess_local[c], h, rtol=0, atol=KERNEL_RTOL * np.abs(h).max())


@pytest.mark.parametrize("d,seed", [(2, 2), (2, 3), (3, 2), (3, 3)])
def test_A_and_H_match_whole_packing_motions(d, seed):
    """Aᵀ Q = dζ/dt and Qᵀ H(f) Q = d²(fᵀζ)/dt² along t ↦ packing moved by t Q."""
    p, net, sys = periodic_test_system(d, seed)
    rng = np.random.default_rng(100 + seed)
    f = rng.uniform(0.1, 2.0, net.m)
    H = sys.stress_matrix(f).toarray()
    A = sys.A.toarray()
    for _ in range(3):
        Q = rng.normal(size=sys.dof.n_dof)
        dz, d2z = fd_motion(p, net, sys.dof, Q, h=1e-3)
        lin = A.T @ Q
        assert np.abs(lin - dz).max() <= A_FD_RTOL * np.abs(dz).max()
        quad = Q @ H @ Q
        assert abs(quad - f @ d2z) <= H_FD_RTOL * (f @ np.abs(d2z))
        # per contact: q̇ᵀ H_c q̇ (quadratic_forms) is the second derivative of ζ_c
        qf = sys.quadratic_forms(Q)
        assert np.abs(qf - d2z).max() <= H_FD_RTOL * np.abs(d2z).max()


def test_stress_and_stiffness_matrices():
    p, net, sys = periodic_test_system(3, 4)
    rng = np.random.default_rng(4)
    f = rng.uniform(0.1, 2.0, net.m)
    H = sys.stress_matrix(f)
    # symmetric to rounding only: duplicates of (r, c) and (c, r) are summed in
    # different orders by the COO→CSR conversion (measured 2.2e-16)
    assert abs(H - H.T).max() <= 1e-15 * abs(H).max()
    Hsum = sum(f[c] * sys.contact_hessian(c) for c in range(net.m))
    assert abs(H - Hsum).max() <= 1e-13 * abs(H).max()
    Hk = sys.stiffness_hessian(f, 7.5)
    A = sys.A
    assert abs(Hk - (7.5 * (A @ A.T) - H)).max() <= 1e-13 * abs(Hk).max()
    with pytest.raises(ValueError, match="stress_matrix"):
        sys.stress_matrix(f[:-1])


@pytest.mark.parametrize("seed", range(4))
def test_spheroid_spin_direction(seed):
    """Spin of a spheroid about its symmetry axis u = R e_k, v = (φ_i = u).

    ζ is constant along the chart line t ↦ t v, so ∇ζ·v = 0 and vᵀ H v = 0.  But v is
    NOT a null vector of a single contact's Hessian in the exponential chart: the
    mixed second derivative of E(φ) is the *symmetrised* ½(L_iL_u + L_uL_i), which
    differs from the spin-then-tilt composition by ½[L_i, L_u] = ½ L_{e_i × u}; so
    H_c v = −½ u × ∇_{φ_i}ζ_c in the φ_i rows and 0 elsewhere (verified here).  Summed
    with a stress f, H(f) v = −½ u × (torque on i) — zero when the torques balance
    (A f = 0), and A v = 0 always, so removing the spin from the DOF model is exact for
    self-stresses and for H_k = kAAᵀ − H(f), though not contact by contact.
    """
    rng = np.random.default_rng(seed)
    k_partners = 4
    a = rng.uniform(0.3, 1.0, (1 + k_partners, 3))
    a[0, 1] = a[0, 0]  # spheroid: symmetry axis index 2
    a[1, 2] = a[1, 0]  # a spheroid partner too (axis index 1), spin checked as particle B
    ori = random_orientations(3, 1 + k_partners, rng)
    dirs = rng.normal(size=(k_partners, 3))
    c = np.vstack([np.zeros(3), 2.0 * dirs / np.linalg.norm(dirs, axis=1)[:, None]])
    p = Packing(dim=3, centers=c, semiaxes=a, orientations=ori)
    assert p.shapes[0] == Shape.SPHEROID and p.shapes[1] == Shape.SPHEROID
    P, R, ks = p.shape_matrices_inv(), p.rotations, symmetry_axis_index(a)
    u = R[0][:, ks[0]]
    Hv_sum, torques = [], []
    for j in range(1, 1 + k_partners):
        z, lam, g, h, f = pw_derivatives(c[0], P[0], c[j], P[j], -1.0)
        assert f == FLAG_OK
        cases = [(3, u, 0)] + ([(9, R[1][:, ks[1]], 1)] if j == 1 else [])
        for off, axis, _ in cases:
            v = np.zeros(12)
            v[off : off + 3] = axis
            Hv = h @ v
            assert abs(g @ v) <= 1e-13 * np.abs(g).max()
            assert abs(v @ Hv) <= 1e-13 * np.abs(h).max()
            expect = np.zeros(12)
            expect[off : off + 3] = -0.5 * np.cross(axis, g[off : off + 3])
            np.testing.assert_allclose(Hv, expect, atol=1e-13 * np.abs(h).max())
            assert np.abs(expect).max() > 1e-3 * np.abs(g).max()  # genuinely nonzero
        v = np.zeros(12)
        v[3:6] = u
        Hv_sum.append(h @ v)
        torques.append(g[3:6])
    # a stress whose torques on the spheroid balance: H(f) v = 0
    T = np.array(torques).T  # (3, k)
    f = np.linalg.svd(T)[2][-1]  # null vector of the 3×4 torque matrix
    assert np.abs(T @ f).max() <= 1e-14 * np.abs(T).max()
    total = np.array(Hv_sum).T @ f
    assert np.abs(total).max() <= 1e-13 * np.abs(np.array(Hv_sum)).max()


# -------------------------------------------------------------------- invariances
def system(p):
    net = contact_network(p)
    return net, assemble(p, net)


def rotation_2d(alpha):
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[c, -s], [s, c]])


def trans_rot_rows(dof, d):
    """Global row indices of (translation, rotation) DOFs per particle (identity bases)."""
    rows = []
    for i in range(dof.ndof.size):
        o, k = dof.offsets[i], dof.ndof[i]
        rows.append((np.arange(o, o + d), np.arange(o + d, o + k)))
    return rows


@HYP
@given(
    seed=st.integers(0, 10**6),
    d=st.sampled_from([2, 3]),
    shift=st.lists(st.floats(-100, 100), min_size=3, max_size=3),
)
def test_translation_invariance(seed, d, shift):
    p = chain_packing(d, seed)
    net, sys = system(p)
    q = p.replace(centers=p.centers + np.array(shift[:d]))
    net2, sys2 = system(q)
    assert net2.as_list() == net.as_list() and net.m == p.n - 1
    np.testing.assert_allclose(net2.zeta, net.zeta, atol=1e-12)
    A, A2 = sys.A.toarray(), sys2.A.toarray()
    np.testing.assert_allclose(A2, A, atol=INV_RTOL * np.abs(A).max() * (1 + max(map(abs, shift))))


@HYP
@given(
    seed=st.integers(0, 10**6),
    d=st.sampled_from([2, 3]),
    rotvec=st.lists(st.floats(-3, 3), min_size=3, max_size=3),
)
def test_rotation_invariance(seed, d, rotvec):
    p = chain_packing(d, seed)
    net, sys = system(p)
    if d == 2:
        Rg = rotation_2d(rotvec[0])
        q = p.replace(centers=p.centers @ Rg.T, orientations=p.orientations + rotvec[0])
    else:
        rot = Rotation.from_rotvec(rotvec)
        Rg = rot.as_matrix()
        qs = (rot * Rotation.from_quat(p.orientations[:, [1, 2, 3, 0]])).as_quat()
        q = p.replace(centers=p.centers @ Rg.T, orientations=qs[:, [3, 0, 1, 2]])
    net2, sys2 = system(q)
    assert net2.as_list() == net.as_list()
    np.testing.assert_allclose(net2.zeta, net.zeta, atol=1e-12)
    A, A2 = sys.A.toarray(), sys2.A.toarray()
    tol = INV_RTOL * np.abs(A).max()
    for i, (tr, rr) in enumerate(trans_rot_rows(sys.dof, d)):
        np.testing.assert_allclose(A2[tr], Rg @ A[tr], atol=tol)  # forces rotate
        if d == 2 or p.shapes[i] == Shape.SPHEROID:
            # 2D angles, and spheroid coordinates in a basis that turns with the body
            np.testing.assert_allclose(A2[rr], A[rr], atol=tol)
        elif rr.size:
            np.testing.assert_allclose(A2[rr], Rg @ A[rr], atol=tol)  # torques rotate
    # normals and contact points rotate too
    np.testing.assert_allclose(net2.normal, net.normal @ Rg.T, atol=1e-12)


@HYP
@given(seed=st.integers(0, 10**6), d=st.sampled_from([2, 3]), perm=st.permutations(range(5)))
def test_relabelling_invariance(seed, d, perm):
    p = chain_packing(d, seed)
    net, sys = system(p)
    perm = np.array(perm)  # new index of old particle k is perm[k]
    inv = np.argsort(perm)
    q = Packing(dim=d, centers=p.centers[inv], semiaxes=p.semiaxes[inv], orientations=p.orientations[inv])
    net2, sys2 = system(q)
    key2 = {naive_canonical(a, b, m): c
            for c, (a, b, m) in enumerate(zip(net2.i, net2.j, net2.image, strict=True))}
    assert len(key2) == net.m
    A, A2 = sys.A.toarray(), sys2.A.toarray()
    for c in range(net.m):
        c2 = key2[naive_canonical(perm[net.i[c]], perm[net.j[c]], net.image[c])]
        assert abs(net2.zeta[c2] - net.zeta[c]) <= 1e-15
        for k in (net.i[c], net.j[c]):
            o, n = sys.dof.offsets[k], sys.dof.ndof[k]
            o2 = sys2.dof.offsets[perm[k]]
            np.testing.assert_allclose(A2[o2 : o2 + n, c2], A[o : o + n, c], atol=1e-14)
    f = np.random.default_rng(seed).uniform(0.5, 1.5, net.m)
    f2 = np.empty(net.m)
    for c in range(net.m):
        f2[key2[naive_canonical(perm[net.i[c]], perm[net.j[c]], net.image[c])]] = f[c]
    # H permutes like A's rows: compare the spectra (a permutation similarity)
    ev = np.linalg.eigvalsh(sys.stress_matrix(f).toarray())
    ev2 = np.linalg.eigvalsh(sys2.stress_matrix(f2).toarray())
    np.testing.assert_allclose(ev2, ev, atol=1e-12 * np.abs(ev).max())


@HYP
@given(seed=st.integers(0, 10**6), d=st.sampled_from([2, 3]), log_s=st.floats(-3, 3))
def test_scaling_invariance(seed, d, log_s):
    s = 10.0**log_s
    p = chain_packing(d, seed)
    net, sys = system(p)
    q = p.replace(centers=p.centers * s, semiaxes=p.semiaxes * s)
    net2, sys2 = system(q)
    assert net2.as_list() == net.as_list()
    np.testing.assert_allclose(net2.zeta, net.zeta, atol=1e-12)
    A, A2 = sys.A.toarray(), sys2.A.toarray()
    tol = INV_RTOL * np.abs(A).max()
    f = np.ones(net.m)
    H, H2 = sys.stress_matrix(f).toarray(), sys2.stress_matrix(f).toarray()
    rows = trans_rot_rows(sys.dof, d)
    for tr, rr in rows:
        np.testing.assert_allclose(A2[tr] * s, A[tr], atol=tol)
        np.testing.assert_allclose(A2[rr], A[rr], atol=tol)
    tr_all = np.concatenate([r[0] for r in rows])
    scale = np.ones(sys.dof.n_dof)
    scale[tr_all] = s  # H in units: trans–trans 1/s², trans–rot 1/s
    np.testing.assert_allclose(H2 * np.outer(scale, scale), H, atol=INV_RTOL * np.abs(H).max())


def test_duplicate_contacts_are_merged_with_a_warning():
    """[j, i, −n] beside [i, j, n], or the same entry twice, is one pair (issue 10): counted
    twice it doubled the pair's stress (Fig. 5 had 5 contacts and 2 self-stresses)."""
    import jamcert
    from jamcert.errors import InputWarning
    from jamcert.scenes import scene

    p = scene("fig5")
    a, b, n = p.contacts[0]
    dup = p.replace(contacts=list(p.contacts) + [(b, a, tuple(-v for v in n)), p.contacts[1]])
    with pytest.warns(InputWarning, match=r"2 duplicate contact\(s\) merged"):
        net = contact_network(dup)
    assert net.m == 3
    ref = jamcert.certify(p)
    with pytest.warns(InputWarning):
        cert = jamcert.certify(dup)
    assert (cert.verdict, cert.order, cert.n_contacts, cert.n_stresses) == ("jammed", 2, 3, 1)
    assert cert.max_eig_HV == pytest.approx(ref.max_eig_HV, rel=1e-12)


def test_unlisted_touching_pairs_are_reported():
    """An explicit contact list that leaves out touching pairs: the network names them."""
    from jamcert.scenes import scene

    p = scene("fig5")
    net = contact_network(p)
    assert net.unlisted == {} or net.unlisted["i"].size == 0
    short = contact_network(p.replace(contacts=list(p.contacts[:1])))
    assert short.m == 1
    got = {naive_canonical(a, b, n) for a, b, n in
           zip(short.unlisted["i"], short.unlisted["j"], short.unlisted["image"], strict=True)}
    assert got == {naive_canonical(*c) for c in p.contacts[1:]}
    assert np.all(np.abs(short.unlisted["zeta"]) <= 1e-9)
    assert contact_network(p.replace(contacts=None)).unlisted == {}


def test_balance_defect_is_rounding_for_a_self_stress_and_scale_free():
    """‖A f‖/‖|A||f|‖: ~ε for Fig. 5's self-stress (its null vector, computed here by a dense
    SVD), the size of a perturbation of f otherwise, and unchanged by scaling A or f."""
    from jamcert.rigidity.assembly import balance_defect

    p = scene("fig5")
    net = contact_network(p)
    A = assemble(p, net, dof_model(p)).A.toarray()
    f = np.linalg.svd(A)[2][-1]
    f = f * np.sign(f.sum())
    assert balance_defect(A, f) < 1e-15
    g = f + 1e-6 * np.array([1.0, -1.0, 0.5])
    d = balance_defect(A, g)
    assert 1e-8 < d < 1e-5
    assert np.isclose(balance_defect(7.0 * A, 1e-3 * g), d, rtol=1e-12)
    assert balance_defect(np.zeros((3, 3)), f) == np.inf
