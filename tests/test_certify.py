"""certify() on the canonical scenes, witnesses re-checked independently, invariances."""

import importlib
import json

import numpy as np
import pytest
from naive import naive_min_zeta, naive_move

import jamcert
from jamcert import Packing, certify
from jamcert.rigidity.spectral import projected_stress, smallest_eigs_shift_invert
from jamcert.scenes import SCENES, scene

#: ζ is evaluated to ~1e-16; a witness must keep every pair at ζ ≥ −ZETA_ROUNDOFF.
ZETA_ROUNDOFF = 1e-13

REQUIRED_KEYS = {"verdict", "order", "evidence", "reason", "n_particles", "n_dof", "n_contacts",
                 "n_stresses", "n_floppy", "contacts", "self_stress", "unjamming_motion",
                 "max_eig_HV", "rattlers", "rigorous", "timings"}


@pytest.fixture(scope="module")
def certificates():
    return {name: certify(scene(name)) for name in SCENES}


@pytest.mark.parametrize("name", list(SCENES))
def test_scene_verdicts(certificates, name):
    expected, order = SCENES[name][1], SCENES[name][2]
    cert = certificates[name]
    assert cert.verdict == expected, cert.reason
    if order is not None:
        assert cert.order == order, cert.reason
    if cert.verdict == "jammed":
        assert cert.evidence in ("numerical", "rigorous")
        assert cert.self_stress is not None and np.all(cert.self_stress > 0)
        assert np.isclose(np.mean(cert.self_stress), 1.0)
    if cert.verdict == "not_jammed":
        assert cert.evidence == "witness"


@pytest.mark.parametrize("name", [n for n in SCENES if SCENES[n][1] == "not_jammed"])
def test_witness_unjams_by_brute_force(certificates, name):
    """Move the particles along the reported motion with an independent implementation."""
    cert = certificates[name]
    p = scene(name)
    v = np.asarray(cert.unjamming_motion["velocity"])
    a = np.asarray(cert.unjamming_motion["acceleration"])
    assert np.abs(v).max() > 0
    assert np.all(v[p.frozen] == 0) and np.all(a[p.frozen] == 0)
    scale = np.abs(v).max()
    for t in (1e-2 / scale, 1e-3 / scale):
        moved = naive_move(p, v * t + 0.5 * a * t * t)
        assert naive_min_zeta(moved) >= -ZETA_ROUNDOFF


def test_jammed_scene_has_no_motion_along_floppy_mode(certificates):
    """fig5: moving along the floppy mode (either way) makes some pair overlap (ζ < 0)."""
    cert = certificates["fig5"]
    p = scene("fig5")
    V = cert.details["floppy_basis"]
    assert V.shape[1] == 1
    dof = cert.details["dof"]
    for sign in (1, -1):
        v = dof.expand(sign * V[:, 0])
        moved = naive_move(p, 1e-3 * v / np.abs(v).max())
        assert naive_min_zeta(moved) < -1e-9


def test_certificate_json(certificates):
    for cert in certificates.values():
        data = json.loads(cert.to_json())
        assert REQUIRED_KEYS <= set(data)
        assert data["format"] == "jamcert.certificate" and data["version"] == 1
        assert len(data["contacts"]) == data["n_contacts"]
        if data["self_stress"] is not None:
            assert len(data["self_stress"]) == data["n_contacts"]
        if data["unjamming_motion"] is not None:
            assert len(data["unjamming_motion"]["velocity"]) == len(scene_n(cert))


def scene_n(cert):
    return range(cert.details["dof"].ndof.shape[0])


def test_dense_and_hk_routes_agree(certificates):
    """λ_min(k A Aᵀ − H) → −max eig(H_V) as k → ∞ (Sec. VI.B) on every scene with floppy modes."""
    checked = 0
    for name, cert in certificates.items():
        V = cert.details["floppy_basis"]
        system = cert.details["system"]
        if cert.self_stress is None or V is None or V.shape[1] == 0 or cert.max_eig_HV is None:
            continue
        f = cert.self_stress
        HV = projected_stress(V, system.stress_matrix(f))
        target = -np.linalg.eigvalsh(HV)[-1]
        Hk = system.stiffness_hessian(f, 1e7)
        w, _ = smallest_eigs_shift_invert(Hk, k=1, shift=-1.0)
        assert abs(w[0] - target) <= 1e-4 * max(1.0, abs(target)), name
        checked += 1
    assert checked >= 2


def _relabel(p, perm):
    inv = np.argsort(perm)
    contacts = None if p.contacts is None else [(inv[i], inv[j], n) for i, j, n in p.contacts]
    return Packing(p.dim, p.centers[perm], p.semiaxes[perm], p.orientations[perm], box=p.box,
                   frozen=p.frozen[perm], contacts=contacts)


def _rigid(p, angle, shift, scale):
    if p.dim != 2:
        raise NotImplementedError
    c, s = np.cos(angle), np.sin(angle)
    R = np.array([[c, -s], [s, c]])
    box = None if p.box is None else scale * p.box @ R.T
    return Packing(2, scale * p.centers @ R.T + shift, scale * p.semiaxes, p.orientations + angle,
                   box=box, frozen=p.frozen)


@pytest.mark.parametrize("name", ["fig5", "fig5_flexible", "disk_among_three",
                                  "three_contacts_nonconcurrent", "ellipse_among_four"])
def test_invariance(certificates, name):
    p = scene(name)
    ref = certificates[name]
    rng = np.random.default_rng(7)
    variants = [_relabel(p, rng.permutation(p.n)),
                _rigid(p, 0.7, np.array([3.0, -2.0]), 1.0),
                _rigid(p, 0.0, np.zeros(2), 3.5),
                _rigid(p, -1.3, np.array([0.1, 0.2]), 0.25)]
    for q in variants:
        cert = certify(q)
        assert (cert.verdict, cert.order) == (ref.verdict, ref.order), cert.reason
        assert cert.n_stresses == ref.n_stresses and cert.n_floppy == ref.n_floppy


def test_rattler_excluded_and_reported():
    p = scene("rattler_in_cage")
    cert = certify(p)
    assert cert.verdict == "not_jammed" and cert.rattlers


def test_explicit_contacts_override_detection():
    p = scene("disk_among_three")
    net = jamcert.contact_network(p)
    two = [(int(i), int(j)) for i, j in zip(net.i[:2], net.j[:2], strict=True)]
    cert = certify(p, contacts=two)
    # with two declared contacts the disk counts as a rattler, but moving it along a flex
    # of those two runs into the undeclared third neighbour: no false "not_jammed"
    assert cert.verdict == "inconclusive" and "motion check" in cert.reason
    every = [(int(i), int(j)) for i, j in zip(net.i, net.j, strict=True)]
    assert certify(p, contacts=every).verdict == "jammed"


def test_all_frozen_and_empty():
    p = Packing(2, [[0.0, 0.0], [3.0, 0.0]], [[1.0, 1.0]] * 2, [0.0, 0.0], frozen=[True, True])
    assert certify(p).n_dof == 0
    free = Packing(2, [[0.0, 0.0], [3.0, 0.0]], [[1.0, 0.5]] * 2, [0.0, 0.0])
    cert = certify(free)
    assert cert.verdict == "not_jammed" and cert.evidence == "witness"


@pytest.mark.parametrize("name", list(SCENES))
def test_sparse_route_agrees_with_dense(certificates, name, monkeypatch):
    """The large-packing route (AᵀA shift-invert, H_k inertia) gives the dense verdict."""
    C = importlib.import_module("jamcert.pipeline.certify")
    monkeypatch.setattr(C, "DENSE_DOF_LIMIT", 0)
    monkeypatch.setattr(C, "SPARSE_FIRST_DOF", 0)
    cert = certify(scene(name))
    ref = certificates[name]
    assert cert.checks.get("null_spaces", {}).get("route", "sparse").startswith("sparse")
    if ref.verdict == "inconclusive":
        return
    if ref.order == 2 and ref.n_stresses > 1:
        # the sparse route runs the bundle method instead of the SDP (and its flex search on
        # the directions it could not lift): the same verdict
        assert "bundle" in cert.checks, cert.reason
    assert (cert.verdict, cert.order) == (ref.verdict, ref.order), cert.reason
    assert cert.n_stresses == ref.n_stresses


@pytest.mark.parametrize("name", [n for n in SCENES if SCENES[n][1] == "jammed"])
def test_jammed_scenes_get_rigorous_evidence(name):
    """With rigorous=True every canonical jammed scene is proved (H_k ≻ 0 on the enclosure)."""
    cert = certify(scene(name), rigorous=True)
    assert cert.verdict == "jammed"
    r = cert.rigorous
    assert cert.evidence == "rigorous", r.get("message")
    assert r["proved"] and r["geometry_enclosed"] and r["lower_bound"] > 0
    # first order: A A^T > 0 (no k); second order: H_k > 0 at the k it names
    assert (r["matrix"] == "A A^T" and r["k"] is None) if cert.order == 1 else r["k"] > 0
    assert r["equilibrium_defect"]["relative"] < 1e-12


@pytest.mark.parametrize("name", [n for n in SCENES if SCENES[n][1:3] == ("jammed", 1)])
def test_first_order_proof_bounds_lambda_min_of_AAt(name):
    """The first-order proof's certified bound against a dense eigvalsh of A Aᵀ (independent):
    below it, and within 10 % (Rump's shift is tiny at this size)."""
    cert = certify(scene(name), rigorous=True)
    A = cert.details["system"].A.toarray()
    lmin = np.linalg.eigvalsh(A @ A.T)[0]
    lb = cert.rigorous["lower_bound"]
    assert 0.9 * lmin < lb <= lmin * (1 + 1e-12)


def test_full_row_rank_is_not_proved_with_a_floppy_mode():
    """fig5 has floppy modes (order 2): A Aᵀ is singular and its proof must fail; certify's
    proof of the same packing goes through H_k."""
    from jamcert.verify import prove_full_row_rank

    cert = certify(scene("fig5"), rigorous=True)
    assert not prove_full_row_rank(cert.details["system"])["proved"]
    assert cert.evidence == "rigorous" and cert.rigorous.get("matrix", "H_k") == "H_k"


def test_a_failed_first_order_proof_falls_back_to_H_k(monkeypatch):
    import jamcert.verify as V

    monkeypatch.setattr(V, "prove_full_row_rank",
                        lambda system, **kw: {"proved": False, "message": "made to fail by the test"})
    cert = certify(scene("disk_among_three"), rigorous=True)
    r = cert.rigorous
    assert cert.evidence == "rigorous" and r["k"] > 0 and "matrix" not in r
    assert r["full_row_rank"] == {"proved": False, "message": "made to fail by the test"}


def test_rigorous_never_proves_a_flexible_scene():
    """fig5_flexible: H_k(f) is indefinite for every k, so no proof may succeed."""
    from jamcert.verify import prove_jammed

    cert = certify(scene("fig5_flexible"))
    system = cert.details["system"]
    for k in (1e2, 1e4, 1e6, 1e8):
        assert not prove_jammed(system, cert.self_stress, k=k, margin=False)["proved"]


def test_periodic_rattler_keeps_global_translations_removed():
    """A shrunken particle in a periodic triangular lattice is a rattler; freezing it must
    not stop the pinning of the global translations (else they show up as floppy modes)."""
    p = scene("triangular_lattice_disks")
    semi = p.semiaxes.copy()
    semi[5] *= 0.9
    q = p.replace(semiaxes=semi, contacts=None)
    cert = certify(q)
    assert cert.rattlers == [5]
    assert cert.verdict == "jammed" and cert.n_floppy == 0, cert.reason
    assert cert.n_dof == 2 * (p.n - 1) - 2


def test_open_listed_contacts_are_named_in_the_reason():
    """A listed network whose contacts are open (an MD list at finite pressure) is
    certified as that network; the reason says so, with the largest gap measured by the
    brute-force contact function, and the exact scene gets no such caveat."""
    from naive import naive_canonical, naive_pair_zetas

    ref = scene("ellipse_among_four")
    semi = ref.semiaxes.copy()
    semi[~ref.frozen] *= 1 - 1e-4
    shrunk = ref.replace(semiaxes=semi)
    cert = certify(shrunk)
    opened = cert.checks["open_listed"]
    assert opened["count"] == len(ref.contacts)
    zetas = naive_pair_zetas(shrunk)
    want = max(zetas[naive_canonical(*c)] for c in ref.contacts)
    assert opened["zeta_max"] == pytest.approx(want, rel=1e-6)
    assert "listed contact(s) are open" in cert.reason and "--snap" in cert.reason
    assert "open_listed" not in certify(ref).checks
