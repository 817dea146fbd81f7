"""The stability harness (issue 10, item 1; docs/stability.md): no verdict on the last bits.

Every canonical scene and a generated family of each kind is certified, then re-certified
after relative noise of 1e-14 … 1e-12 in centres and orientations, after relabelling the
particles, and after a rigid rotation and translation of the whole scene: the verdict, the
order and the kind of evidence never change.  Every scene's verdict is known by
construction (the comment at each family says which argument gives it) and is asserted,
so a family that comes out ``inconclusive`` fails.

The scenes keep their explicit contact lists: noise of 1e-12 opens or closes a touching
pair by ~1e-12, far inside the default contact tolerance 1e-9, so the network is the
construction's and only the last digits change.  ``pytest -s`` prints the counts; the
wider sweep is marked ``slow``.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jamcert import certify
from jamcert.packing import Packing
from jamcert.pipeline.margins import ABOVE, BELOW, UNDECIDED, side, sign_class
from jamcert.scenes import (
    SCENES,
    disk_among_three,
    ellipse_among_four,
    ellipsoid_among_six,
    fig5,
    fig5_flexible,
    rectangular_lattice,
    scene,
    sphere_among_four,
    square_lattice_disks,
    tangent_center,
    three_contacts_nonconcurrent,
    triangular_lattice_disks,
)
from jamcert.tolerances import DECISION_BAND


# ───────────────────────────────────────────────────────────── scenes built here
def ellipsoid_among_four(semiaxes, rho=0.5, turn=(0.3, -0.2, 0.5)):
    """A mobile ellipsoid touching four fixed spheres in tetrahedral body directions.

    Four contacts against 6 (general ellipsoid) or 5 (spheroid) DOFs with normals and
    lever arms in general position (skewed directions): A has full column rank 4, so there
    is no self-stress and, by Gordan's alternative, a strict first-order flex: ``not_jammed`` at order 1.
    """
    a = np.asarray(semiaxes, float)
    rot = Rotation.from_rotvec(turn)
    R = rot.as_matrix()
    PA = R @ np.diag(a**2) @ R.T
    X = R @ np.diag(a**-2.0) @ R.T
    # tetrahedral directions skewed: the symmetric ones balance forces and torques (a stress)
    dirs = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3.0)
    dirs += np.array([[0.2, 0.0, 0.0], [0.0, 0.3, 0.0], [0.0, 0.0, -0.25], [0.1, 0.1, 0.0]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    centers = [np.zeros(3)]
    for u in dirs:
        p = R @ (a * u)
        n = X @ p
        rB, _ = tangent_center(np.zeros(3), PA, rho**2 * np.eye(3), p, n / np.linalg.norm(n))
        centers.append(rB)
    x, y, z, w = rot.as_quat()
    q = np.vstack([[w, x, y, z]] + [[1.0, 0.0, 0.0, 0.0]] * 4)
    semi = np.vstack([a] + [[rho] * 3] * 4)
    return Packing(dim=3, centers=np.array(centers), semiaxes=semi, orientations=q,
                   frozen=[False] + [True] * 4, contacts=[(0, k) for k in range(1, 5)])


#: name → (builder, expected verdict, expected order).  The construction argument is in
#: the comment of each group; the builders' docstrings (jamcert.scenes) give the details.
FAMILIES = {}
# one ellipse among three fixed, concurrent normals, two flat contacts + one tip: the
# rotation about the common point I closes the flat contacts at second order (H_V < 0,
# fig5 docstring: every α in 1.05 … 5 with the default I)
for _a in (1.3, 1.5, 3.0, 4.0):
    FAMILIES[f"fig5[alpha={_a}]"] = (lambda a=_a: fig5(alpha=a), "jammed", 2)
# concurrent normals, two tips + one flat side: the tips open faster than the flat side
# closes (H_V > 0 with the unique self-stress): not jammed at second order
for _a in (1.3, 1.5, 3.0):
    FAMILIES[f"fig5_flexible[alpha={_a}]"] = (lambda a=_a: fig5_flexible(alpha=a), "not_jammed", 2)
# one ellipse among three, normals not concurrent: A (3 × 3) is nonsingular, no
# self-stress, v = A^-T 1 opens every contact at first order
for _a, _s in ((1.5, 0.1), (2.5, -0.3), (3.0, 0.4)):
    FAMILIES[f"nonconcurrent[alpha={_a},shift={_s}]"] = (
        lambda a=_a, s=_s: three_contacts_nonconcurrent(alpha=a, feet=(0.5 * np.pi + s, 1.5 * np.pi + s,
                                                                         np.pi)), "not_jammed", 1)
# one ellipse among four fixed (App. A): two self-stresses, and those with f_flat > f_curv
# make H_V = f_curv h_curv + f_flat h_flat negative (the pre-stress SDP finds one)
for _a, _r in ((1.2, 1.0), (1.5, 0.7), (3.0, 2.0)):
    FAMILIES[f"ellipse_among_four[alpha={_a},r={_r}]"] = (
        lambda a=_a, r=_r: ellipse_among_four(alpha=a, r=r), "jammed", 2)
# a disk among three at 120°: uniform unique self-stress, A (2 × 3) of full row rank
for _r in (0.5, 3.0):
    FAMILIES[f"disk_among_three[r={_r}]"] = (lambda r=_r: disk_among_three(radius=r), "jammed", 1)
# a sphere among four at the vertices of a tetrahedron: the 3D analogue, order 1
for _r in (0.5, 3.0):
    FAMILIES[f"sphere_among_four[r={_r}]"] = (lambda r=_r: sphere_among_four(radius=r), "jammed", 1)
# 3D ellipsoids among four fixed spheres: no self-stress (see ellipsoid_among_four above)
for _sa in ((2.0, 1.5, 1.0), (2.0, 1.0, 1.0)):
    FAMILIES[f"ellipsoid_among_four[{_sa}]"] = (lambda sa=_sa: ellipsoid_among_four(sa), "not_jammed", 1)
# an ellipsoid among six along its axes: H_V is diagonal in the rotations and negative for
# f_z > f_y > f_x (a > b > c), which the SDP finds; a spheroid has the analogous orderings
for _sa in ((3.0, 2.0, 1.0), (1.5, 1.2, 1.0), (2.0, 1.0, 1.0)):
    FAMILIES[f"ellipsoid_among_six[{_sa}]"] = (lambda sa=_sa: ellipsoid_among_six(semiaxes=sa), "jammed", 2)
# rectangular lattices with a frozen ring (Fig. 17): flat-loaded chain stresses above
# lattice_critical_ratio block every rotation: jammed at second order
for _nx, _ny, _a in ((4, 4, 1.5), (5, 4, 2.0), (4, 5, 2.5)):
    FAMILIES[f"rectangular_lattice[{_nx}x{_ny},alpha={_a}]"] = (
        lambda nx=_nx, ny=_ny, a=_a: rectangular_lattice(nx, ny, a), "jammed", 2)
# periodic square lattices of disks: a row slides, its cross contacts open at second order
for _n in (2, 3, 5):
    FAMILIES[f"square_lattice_disks[n={_n}]"] = (lambda n=_n: square_lattice_disks(n), "not_jammed", 2)
# periodic triangular lattices of disks: collectively jammed, A of full row rank
for _nx, _ny in ((3, 2), (5, 6)):
    FAMILIES[f"triangular_lattice_disks[{_nx}x{_ny}]"] = (
        lambda nx=_nx, ny=_ny: triangular_lattice_disks(nx, ny), "jammed", 1)

ALL = {**{name: (lambda n=name: scene(n), v, o) for name, (_, v, o, _) in SCENES.items()}, **FAMILIES}


# ───────────────────────────────────────────────────────────── perturbations
def noisy(p: Packing, eps, rng) -> Packing:
    """Relative noise ``eps`` in every centre (× the largest semiaxis) and orientation."""
    size = float(p.semiaxes.max())
    centers = p.centers + eps * size * rng.normal(size=p.centers.shape)
    if p.dim == 2:
        ori = p.orientations + eps * rng.normal(size=p.n)
    else:
        ori = p.orientations + eps * rng.normal(size=p.orientations.shape)
        ori /= np.linalg.norm(ori, axis=1, keepdims=True)
    return p.replace(centers=centers, orientations=ori)


def relabelled(p: Packing, rng) -> Packing:
    """The same packing with the particles in a random order (contacts renamed)."""
    perm = rng.permutation(p.n)  # new particle k is old particle perm[k]
    new = np.empty(p.n, dtype=int)
    new[perm] = np.arange(p.n)
    contacts = [(int(new[i]), int(new[j]), tuple(int(x) for x in img)) if p.periodic
                else (int(new[i]), int(new[j])) for i, j, img in p.contacts]
    return p.replace(centers=p.centers[perm], semiaxes=p.semiaxes[perm],
                     orientations=p.orientations[perm], frozen=p.frozen[perm], contacts=contacts)


def moved(p: Packing, rng) -> Packing:
    """The whole scene (box included) rotated by a random rotation and translated."""
    shift = 3.7 * float(p.semiaxes.max()) * rng.normal(size=p.dim)
    if p.dim == 2:
        beta = float(rng.uniform(0.1, 2 * np.pi - 0.1))
        R = np.array([[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]])
        ori = p.orientations + beta
    else:
        rot = Rotation.from_rotvec(rng.normal(size=3))
        R = rot.as_matrix()
        old = Rotation.from_quat(np.roll(p.orientations, -1, axis=1))  # scipy: scalar last
        ori = np.roll((rot * old).as_quat(), 1, axis=1)
    box = None if p.box is None else p.box @ R.T  # rows are lattice vectors
    return p.replace(centers=p.centers @ R.T + shift, orientations=ori, box=box)


def copies(p: Packing, seed: int, wide: bool = False):
    """(label, packing) pairs: noise at three scales, relabelled, moved, and all at once."""
    rng = np.random.default_rng(seed)
    scales = (1e-14, 1e-13, 1e-12) if not wide else tuple(10.0 ** np.linspace(-14, -12, 5))
    out = [(f"noise {e:.0e}", noisy(p, e, rng)) for e in scales for _ in range(1 if not wide else 3)]
    out.append(("relabelled", relabelled(p, rng)))
    out.append(("rotated+translated", moved(p, rng)))
    out.append(("relabelled+moved+noise 1e-12", noisy(moved(relabelled(p, rng), rng), 1e-12, rng)))
    if wide:
        out += [(f"moved #{k}+noise 1e-12", noisy(moved(p, rng), 1e-12, rng)) for k in range(3)]
    return out


N_COPIES = len(copies(scene("disk_among_three"), 0))
COUNTS = (f"harness: {len(ALL)} scenes ({len(SCENES)} canonical + {len(FAMILIES)} generated) "
          f"× {N_COPIES} copies")


def outcome(cert):
    return cert.verdict, cert.order, cert.evidence


def check_scene(name, seed, wide=False):
    build, verdict, order = ALL[name]
    base = build()
    cert = certify(base)
    assert (cert.verdict, cert.order) == (verdict, order), (
        f"{name}: expected {verdict} order {order} by construction, got {cert.verdict} "
        f"order {cert.order}: {cert.reason} ({COUNTS})")
    reps = copies(base, seed, wide)
    for k, (label, p) in enumerate(reps, 1):
        other = certify(p)
        assert outcome(other) == outcome(cert), (
            f"{name}, copy {k}/{len(reps)} ({label}): {outcome(other)} instead of {outcome(cert)}: "
            f"{other.reason} ({COUNTS})")
    print(f"\nstability {name}: {verdict} order {order}, 1 scene + {len(reps)} of "
          f"{len(reps)} copies agree ({COUNTS})")


@pytest.mark.parametrize("name", list(ALL))
def test_verdict_survives_last_digit_changes(name):
    check_scene(name, seed=sum(map(ord, name)))


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ALL))
def test_verdict_survives_wider_sweep(name):
    check_scene(name, seed=7 + sum(map(ord, name)), wide=True)


@pytest.mark.parametrize("n, beta", [(2, 0.3), (3, 1.0)])
def test_rotated_square_lattice_keeps_its_witness(n, beta):
    """The square lattice rotated rigidly by β (box included) is still not jammed.  The
    harness's first finding: H_V is degenerate, its eigenvectors are arbitrary mixtures of
    sliding rows and columns and none passed the motion check; the flex search over the
    SDP's dual (pipeline/second_order.py, issue 10 item 3) finds a witness."""
    p = square_lattice_disks(n)
    R = np.array([[np.cos(beta), -np.sin(beta)], [np.sin(beta), np.cos(beta)]])
    q = p.replace(centers=p.centers @ R.T, orientations=p.orientations + beta, box=p.box @ R.T)
    assert outcome(certify(p)) == ("not_jammed", 2, "witness")
    cert = certify(q)
    assert outcome(cert) == ("not_jammed", 2, "witness"), cert.reason


def test_harness_size():
    """The harness covers every canonical scene and every kind of generated scene."""
    kinds = {name.split("[")[0] for name in FAMILIES}
    assert len(ALL) >= 40 and N_COPIES >= 6, COUNTS
    assert {"fig5", "fig5_flexible", "nonconcurrent", "ellipse_among_four", "ellipsoid_among_four",
            "ellipsoid_among_six", "rectangular_lattice", "square_lattice_disks",
            "triangular_lattice_disks"} <= kinds, COUNTS
    print(f"\n{COUNTS} = {len(ALL) * (1 + N_COPIES)} certifications")


def test_perturbations_are_what_they_claim():
    """The copies really differ from the scene (in the last digits) and are rigid images of it."""
    p = scene("ellipsoid_among_six")
    rng = np.random.default_rng(0)
    q = noisy(p, 1e-12, rng)
    d = np.abs(q.centers - p.centers).max() / p.semiaxes.max()
    assert 1e-13 < d < 1e-11
    m = moved(p, rng)
    # pair distances are invariant under a rigid motion
    dist = lambda x: np.linalg.norm(x[:, None] - x[None], axis=-1)  # noqa: E731
    np.testing.assert_allclose(dist(m.centers), dist(p.centers), atol=1e-12)
    assert not np.allclose(m.centers, p.centers)
    r = relabelled(p, rng)
    assert sorted(map(tuple, r.centers.tolist())) == sorted(map(tuple, p.centers.tolist()))


# ───────────────────────────────────────────────────────────── the margins rule
def test_side_has_a_band_of_one_decade_each_way():
    t = 1e-7
    assert side(1.09e-7, t) == UNDECIDED  # the snapped lattice's LP (13) residual
    assert side(t * DECISION_BAND * 1.01, t) == ABOVE
    assert side(t / DECISION_BAND / 1.01, t) == BELOW
    assert side(t / DECISION_BAND * 1.01, t) == UNDECIDED
    assert side(float("nan"), t) == UNDECIDED
    assert sign_class(-1.0, t) == "negative" and sign_class(2.0, t) == "positive"
    assert sign_class(1e-10, t) == "zero" and sign_class(-3e-8, t) is None
    with pytest.raises(ValueError, match="threshold"):
        side(1.0, 0.0)


def test_unique_stress_with_an_entry_in_the_band_is_inconclusive(monkeypatch):
    """A unique self-stress whose smallest entry is 3·STRESS_SIGN_RTOL of the largest is
    neither strict nor zero by a margin: inconclusive, and the reason says why."""
    import jamcert.pipeline.first_order as fo
    from jamcert.tolerances import STRESS_SIGN_RTOL

    p = disk_among_three()
    base = certify(p)
    s = base.self_stress / base.self_stress.max()
    # move the threshold instead of the geometry: the smallest entry (1.0) then sits at 3·t
    monkeypatch.setattr(fo, "STRESS_SIGN_RTOL", float(s.min()) / 3.0)
    cert = certify(p)
    assert cert.verdict == "inconclusive" and "margin band" in cert.reason, cert.reason
    monkeypatch.setattr(fo, "STRESS_SIGN_RTOL", STRESS_SIGN_RTOL)
    assert certify(p).verdict == "jammed"


def test_snapped_lattice_is_decided_on_the_polished_stress():
    """The finding of issue 10: after snapping the rectangular lattice, LP (13) in the S form
    returns rel ‖Af‖ within a decade of PRIMAL_RTOL; the polished stress decides (jammed,
    order 2) and the certificate records the polish."""
    import warnings

    from jamcert.geometry.contacts import contact_network
    from jamcert.snap import snap_to_contact

    ref = scene("rectangular_lattice")
    ref = ref.replace(contacts=contact_network(ref).as_list())
    mob = ~ref.frozen
    semi = ref.semiaxes.copy()
    semi[mob] *= 1 - 1e-5
    centers = ref.centers.copy()
    centers[mob] += 1e-6 * np.random.default_rng(1).normal(size=centers[mob].shape)
    out = snap_to_contact(ref.replace(semiaxes=semi, centers=centers)).packing
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cert = certify(out)
    assert (cert.verdict, cert.order) == ("jammed", 2), cert.reason
    lp13 = cert.checks["lp13"]
    if "polished" in lp13:  # the residual landed in the band on this machine
        assert side(lp13["polished"]["rel_Af_lp"], 1e-7) == UNDECIDED
    assert cert.checks["self_stress"]["rel_residual_Af"] < cert.checks["self_stress"]["limit"] / DECISION_BAND


def test_jittered_triangular_lattice_is_decided_on_the_polished_stress():
    """Finding of the wide sweep: triangular_lattice_disks(5, 6) with noise 3e-14 (copy 4 of
    the slow sweep) made Clarabel stop at ``optimal_inaccurate`` on LP (13) (primal_ineq
    1.16e-7 against PRIMAL_RTOL 1e-7, dual residual 5.7e-5): inconclusive.  Its f = S w is a
    strict self-stress by a wide margin, which the polish re-check proves: jammed, order 1."""
    import warnings

    name = "triangular_lattice_disks[5x6]"
    label, p = copies(ALL[name][0](), 7 + sum(map(ord, name)), wide=True)[3]
    assert label == "noise 3e-14"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        cert = certify(p)
    assert (cert.verdict, cert.order) == ("jammed", 1), cert.reason
    assert cert.self_stress.min() > 10 * DECISION_BAND * 1e-7
