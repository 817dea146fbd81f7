"""Tests of the canonical scenes (jamcert.scenes) against their documented properties.

Each property is checked with an independent computation: PW ζ of every pair, contact
detection from gaps (the explicit contact list dropped), ranks of A by SVD, floppy
modes by Aᵀv, and — for the second-order claims of Fig. 5 — a brute-force search of
the largest min-ζ over a small sphere of displacements of the mobile ellipse.
"""

import itertools

import numpy as np
import pytest
from naive import naive_canonical, naive_pair_zetas
from scipy.optimize import minimize

from jamcert import scenes
from jamcert.geometry.contacts import contact_network
from jamcert.geometry.pw import pw_contact
from jamcert.rigidity.assembly import assemble

#: Listed contacts must be exact to rounding; the constructions reach ~4e-16.
CONTACT_ZETA_TOL = 1e-12
#: Lines along the contact normals of Fig. 5 must meet to this (length units ~1).
CONCURRENCY_TOL = 1e-10
#: Relative singular-value cut for ranks of A (scene entries are O(1); exact zeros
#: come out at ~1e-16).
RANK_RTOL = 1e-10

SMALL_SCENES = [n for n in scenes.SCENES if n != "rectangular_lattice"]


def _rank(A):
    s = np.linalg.svd(A, compute_uv=False)
    return int((s > RANK_RTOL * max(s.max(initial=0.0), 1.0)).sum())


def _null(M):
    """Orthonormal basis of null(M) with the RANK_RTOL cut (scipy's default cut is ~1e-15,
    below which rounding leaves the one-dimensional null spaces of large-α scenes)."""
    U, s, Wt = np.linalg.svd(M)
    r = int((s > RANK_RTOL * max(s.max(initial=0.0), 1.0)).sum())
    return Wt[r:].T


def _spaces(p):
    net = contact_network(p)
    system = assemble(p, net)
    A = system.A.toarray()
    r = _rank(A) if A.size else 0
    return net, system, A, A.shape[1] - r, A.shape[0] - r


def _all_pair_zetas(p):
    """ζ of every pair (and periodic image within one box) by direct PW evaluation."""
    return naive_pair_zetas(p, reach=1, cutoff=1.25 * 2.0)


# ------------------------------------------------------------------ every scene
@pytest.mark.parametrize("name", list(scenes.SCENES))
def test_registry_entry(name):
    entry = scenes.SCENES[name]
    assert isinstance(entry, scenes.Scene)
    assert entry.verdict in ("jammed", "not_jammed")
    assert entry.order in (1, 2)
    assert isinstance(entry.description, str) and entry.description
    assert entry.build.__doc__ and "Expected verdict" in entry.build.__doc__
    assert f"``{entry.verdict}`` at order {entry.order}" in entry.build.__doc__
    assert entry[1:] == (entry.verdict, entry.order, entry.description)  # still a tuple


def test_unknown_scene_lists_names():
    with pytest.raises(KeyError, match="fig5"):
        scenes.scene("no_such_scene")


@pytest.mark.parametrize("name", list(scenes.SCENES))
def test_listed_contacts_are_exact(name):
    p = scenes.scene(name)
    net = contact_network(p)
    assert net.m == len(p.contacts)
    assert np.all(np.abs(net.zeta) < CONTACT_ZETA_TOL), net.zeta


@pytest.mark.parametrize("name", list(scenes.SCENES))
def test_detected_network_is_the_listed_one(name):
    p = scenes.scene(name)
    det = contact_network(p.replace(contacts=None), tol=1e-9)
    found = {naive_canonical(a, b, n) for a, b, n in zip(det.i, det.j, det.image, strict=True)}
    listed = {naive_canonical(a, b, n) for a, b, n in p.contacts}
    assert found == listed
    # the closest non-contact is far from touching
    if det.near["zeta"].size:
        assert det.near["zeta"].min() > 1e-3


@pytest.mark.parametrize("name", SMALL_SCENES + ["rectangular_lattice"])
def test_no_pair_overlaps(name):
    """No pair at all — frozen ones included — overlaps; touching pairs are listed."""
    p = scenes.scene(name, **({"nx": 4, "ny": 4} if name == "rectangular_lattice" else {}))
    listed = {naive_canonical(a, b, n) for a, b, n in p.contacts}
    for key, z in _all_pair_zetas(p).items():
        both_frozen = p.frozen[key[0]] and p.frozen[key[1]]
        if both_frozen:
            assert z > -CONTACT_ZETA_TOL, (key, z)
        elif key in listed:
            assert abs(z) < CONTACT_ZETA_TOL, (key, z)
        else:
            assert z > 1e-3, (key, z)


# ------------------------------------------------------------------ Fig. 5
FIG5_VARIANTS = [
    ("fig5", {}),
    ("fig5_flexible", {}),
    ("fig5", {"alpha": 1.5, "point": (0.1, -0.15)}),
    ("fig5", {"fixed": "tip"}),
]


def _fig5_point(kw):
    return np.asarray(kw.get("point", scenes.fig5_point(kw.get("alpha", 2.0))))


@pytest.mark.parametrize(("name", "kw"), FIG5_VARIANTS)
def test_fig5_normals_meet_at_I(name, kw):
    p = scenes.scene(name, **kw)
    net = contact_network(p)
    I = _fig5_point(kw)
    pts, nrm = net.point, net.normal
    for a, b in itertools.combinations(range(3), 2):
        # p_a + s n_a = p_b + u n_b
        s, u = np.linalg.solve(np.column_stack([nrm[a], -nrm[b]]), pts[b] - pts[a])
        x = pts[a] + s * nrm[a]
        assert np.linalg.norm(x - I) < CONCURRENCY_TOL
        assert np.linalg.norm(pts[b] + u * nrm[b] - I) < CONCURRENCY_TOL


@pytest.mark.parametrize(("name", "kw"), FIG5_VARIANTS)
def test_fig5_one_stress_one_floppy_rotation_about_I(name, kw):
    p = scenes.scene(name, **kw)
    net, system, A, n_ss, n_fl = _spaces(p)
    assert (n_ss, n_fl) == (1, 1)
    S = _null(A)
    assert np.all(S * np.sign(S.sum()) > 0.05)  # strict self-stress
    I = _fig5_point(kw)
    v = np.array([I[1], -I[0], 1.0])  # rotation about I, in (x, y, θ)
    assert np.abs(A.T @ v).max() < 1e-12


@pytest.mark.parametrize("alpha", [1.05, 1.2, 1.5, 3.0, 5.0])
@pytest.mark.parametrize(("name", "sign"), [("fig5", -1.0), ("fig5_flexible", 1.0)])
def test_fig5_verdict_sign_across_alpha(name, sign, alpha):
    """The default point keeps both variants valid and their H_V signs for every α."""
    p = scenes.scene(name, alpha=alpha)
    for key, z in _all_pair_zetas(p).items():
        assert z > -CONTACT_ZETA_TOL, (key, z)
    net, system, A, n_ss, n_fl = _spaces(p)
    assert (n_ss, n_fl) == (1, 1)
    I = scenes.fig5_point(alpha)
    v = np.array([I[1], -I[0], 1.0])
    assert np.abs(A.T @ v).max() < 1e-12
    S = _null(A)[:, 0]
    f = S / S.mean()
    assert f.min() > 0.01
    assert np.sign(v @ system.stress_matrix(f).toarray() @ v) == sign


def test_nonconcurrent_has_no_stress_and_opens_at_first_order():
    p = scenes.three_contacts_nonconcurrent()
    net, system, A, n_ss, n_fl = _spaces(p)
    assert (n_ss, n_fl) == (0, 0)
    v = np.linalg.solve(A.T, np.ones(3))
    v /= np.linalg.norm(v)
    for t in (1e-4, 1e-3):
        assert _min_zeta(p, t * v) > 0.5 * t / np.abs(np.linalg.inv(A.T)).sum()


def test_fig5_rejects_feet_without_positive_span():
    with pytest.raises(ValueError, match="positively"):
        scenes.fig5(contacts=("top", "bottom", "right"))
    with pytest.raises(ValueError, match="side"):
        scenes.fig5(contacts=("top", "bottom", "middle"))


def _min_zeta(p, dq):
    """min over contacts of ζ after moving the mobile particle 0 by dq = (dx, dy, dθ)."""
    P = p.shape_matrices_inv()
    c = p.centers[0] + dq[:2]
    th = p.orientations[0] + dq[2]
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    PA = R @ np.diag(p.semiaxes[0] ** 2) @ R.T
    return min(pw_contact(c, PA, p.centers[j], P[j], -1.0)[0] for _, j, _ in p.contacts)


def _max_min_zeta_on_sphere(p, rho, v):
    """max over |ΔQ| = ρ of min_k ζ_k, searched near ±v (elsewhere min ζ ~ −ρ)."""
    U = _null(v[None, :])
    best = -np.inf
    for sgn in (1.0, -1.0):

        def neg(b, sgn=sgn):
            d = sgn * v + U @ b
            return -_min_zeta(p, rho * d / np.linalg.norm(d))

        for x0 in ([0, 0], [rho, 0], [0, rho], [-rho, 0], [0, -rho]):
            x0 = np.array(x0, float)
            simplex = x0 + 3 * rho * np.array([[0, 0], [1, 0], [0, 1]])
            r = minimize(neg, x0, method="Nelder-Mead",
                         options={"initial_simplex": simplex, "xatol": 1e-6 * rho,
                                  "fatol": 1e-14 * rho**2, "maxiter": 4000})
            best = max(best, -r.fun)
    return best


@pytest.mark.parametrize(("name", "sign"), [("fig5", -1.0), ("fig5_flexible", 1.0)])
def test_fig5_brute_force_second_order(name, sign):
    """max_{|ΔQ|=ρ} min ζ ∝ −ρ² (jammed) or +ρ² (second-order flexible)."""
    p = scenes.scene(name)
    _, system, A, _, _ = _spaces(p)
    v = _null(A.T)[:, 0]
    rhos = np.geomspace(1e-3, 1e-2, 4)
    m = np.array([_max_min_zeta_on_sphere(p, r, v) for r in rhos])
    assert np.all(np.sign(m) == sign), m
    slope = np.polyfit(np.log(rhos), np.log(np.abs(m)), 1)[0]
    assert abs(slope - 2.0) < 0.05, slope
    # the coefficient agrees with the stress matrix: min ζ ≤ Σ f ζ / Σ f = vᵀHv ρ²/(2M)
    S = _null(A)[:, 0]
    f = S / S.mean()
    hv = v @ system.stress_matrix(f).toarray() @ v
    assert np.sign(hv) == sign
    np.testing.assert_allclose(m[0] / rhos[0] ** 2, hv / (2 * len(f)), rtol=1e-2)
    # and a coarse global search over the sphere finds nothing larger
    rng = np.random.default_rng(0)
    D = rng.normal(size=(500, 3))
    D /= np.linalg.norm(D, axis=1)[:, None]
    assert max(_min_zeta(p, rhos[-1] * d) for d in D) <= m[-1] + 1e-12


# ------------------------------------------------------------------ App. A / Fig. 17
def test_rectangular_lattice_counts():
    nx, ny = 6, 5
    p = scenes.rectangular_lattice(nx, ny, alpha=2.0)
    net, system, A, n_ss, n_fl = _spaces(p)
    mobile = np.flatnonzero(~p.frozen)
    Z = np.bincount(np.concatenate([net.i, net.j]), minlength=p.n)
    assert np.all(Z[mobile] == 4)
    assert n_fl == mobile.size
    assert n_ss == (nx - 2) + (ny - 2)
    # contacts along x touch at the tips, along y at the flat sides
    flat = np.abs(net.normal[:, 1]) > 0.5
    assert flat.sum() == (nx - 2) * (ny - 1)
    np.testing.assert_allclose(np.abs(net.normal[flat, 1]), 1.0, atol=1e-14)


def test_rectangular_lattice_single_rotation_is_floppy():
    p = scenes.rectangular_lattice(5, 5, alpha=2.0)
    _, system, A, _, _ = _spaces(p)
    dof = system.dof
    for i in np.flatnonzero(~p.frozen):
        v = np.zeros(dof.n_dof)
        v[dof.offsets[i] + 2] = 1.0  # [x, y, θ]: rotation about the centroid
        assert np.abs(A.T @ v).max() < 1e-13
        # translations are not floppy
        v[:] = 0
        v[dof.offsets[i]] = 1.0
        assert np.abs(A.T @ v).max() > 0.1


def _max_eig_hv(system, f):
    A = system.A.toarray()
    V = _null(A.T)
    return np.linalg.eigvalsh(V.T @ system.stress_matrix(f).toarray() @ V).max()


@pytest.mark.parametrize(
    ("nx", "ny", "alpha"), [(3, 3, 2.0), (6, 6, 2.0), (5, 7, 1.5), (7, 4, 3.0)]
)
def test_lattice_critical_ratio(nx, ny, alpha):
    """H_V < 0 exactly above f_flat/f_curv = r_c (the derived closed form)."""
    p = scenes.rectangular_lattice(nx, ny, alpha)
    net = contact_network(p)
    system = assemble(p, net)
    flat = np.abs(net.normal[:, 1]) > 0.5
    A = system.A.toarray()
    rc = scenes.lattice_critical_ratio(nx, ny, alpha)
    for ratio, sign in ((rc * 0.98, 1), (rc * 1.02, -1)):
        f = np.where(flat, ratio, 1.0)
        assert np.abs(A @ f).max() < 1e-12  # the chain stresses are self-stresses
        assert np.sign(_max_eig_hv(system, f / f.mean())) == sign
    if (nx, ny) != (3, 3):
        # the uniform self-stress does not block the collective rotations
        assert _max_eig_hv(system, np.ones(net.m)) > 0


def test_ellipse_among_four_threshold_is_one():
    p = scenes.ellipse_among_four(alpha=2.5)
    net, system, A, n_ss, n_fl = _spaces(p)
    assert (n_ss, n_fl) == (2, 1)
    assert scenes.lattice_critical_ratio(3, 3, 2.5) == pytest.approx(1.0, abs=1e-14)
    flat = np.abs(net.normal[:, 1]) > 0.5
    for ratio, sign in ((0.9, 1), (1.1, -1)):
        assert np.sign(_max_eig_hv(system, np.where(flat, ratio, 1.0))) == sign
    assert abs(_max_eig_hv(system, np.ones(4))) < 1e-12


# ------------------------------------------------------------------ disks, spheres
@pytest.mark.parametrize(("name", "n_ss", "n_fl"), [
    ("disk_among_three", 1, 0),
    ("sphere_among_four", 1, 0),
    ("ellipsoid_among_six", 3, 3),
    ("triangular_lattice_disks", 18, 0),
    ("square_lattice_disks", 8, 6),
    ("rattler_in_cage", 0, 2),
])
def test_disk_and_sphere_counts(name, n_ss, n_fl):
    p = scenes.scene(name)
    _, _, A, s, f = _spaces(p)
    assert (s, f) == (n_ss, n_fl)
    if n_ss:
        # a strictly positive self-stress exists (the uniform one, by symmetry)
        assert np.abs(A @ np.ones(A.shape[1])).max() < 1e-12


@pytest.mark.parametrize("semiaxes", [(2.0, 1.5, 1.0), (3.0, 1.2, 0.7)])
def test_ellipsoid_among_six_blocked_iff_fz_gt_fy_gt_fx(semiaxes):
    """Each rotation is blocked by the pair along its shorter in-plane axis (2D result)."""
    p = scenes.ellipsoid_among_six(semiaxes)
    net, system, A, n_ss, n_fl = _spaces(p)
    assert (n_ss, n_fl) == (3, 3)
    axis = np.argmax(np.abs(net.normal), axis=1)
    np.testing.assert_array_equal(axis, [0, 0, 1, 1, 2, 2])
    V = _null(A.T)
    for fxyz, blocked in (((1, 2, 3), True), ((1, 1.1, 1.2), True), ((1, 0.9, 1.2), False),
                          ((1.1, 1.0, 1.2), False), ((1, 1.2, 1.1), False)):
        f = np.asarray(fxyz, float)[axis]
        assert np.abs(A @ f).max() < 1e-12
        lmax = np.linalg.eigvalsh(V.T @ system.stress_matrix(f).toarray() @ V).max()
        assert (lmax < -1e-3) == blocked, (fxyz, lmax)
    # the uniform stress leaves all three rotations unblocked at second order (H_V = 0)
    HV = V.T @ system.stress_matrix(np.ones(6)).toarray() @ V
    assert np.abs(HV).max() < 1e-12


def test_square_lattice_row_slides_open_at_second_order():
    n = 4
    p = scenes.square_lattice_disks(n)
    P = p.shape_matrices_inv()
    row = [i * n + 1 for i in range(n)]  # the disks with j = 1
    for t in (1e-3, 1e-2):
        c = p.centers.copy()
        c[row, 0] += t
        zs = [pw_contact(c[a], P[a], c[b] + np.array(img) @ p.box, P[b], -1.0)[0]
              for a, b, img in p.contacts]
        zs = np.array(zs)
        assert zs.min() >= -1e-15
        assert zs.max() == pytest.approx(t**2 / 4, rel=1e-6)  # |r|²/4 − 1 with r = (t, 2)


def test_scene_kwargs_pass_through():
    p = scenes.scene("rectangular_lattice", nx=4, ny=3, alpha=1.2)
    assert p.n == 12
    np.testing.assert_allclose(p.semiaxes[0], [1.2, 1.0])
