"""Snapping nearly jammed packings onto the jamming point of their contact network."""

import json

import numpy as np
import pytest
from naive import naive_canonical, naive_pair_zetas

from jamcert import certify
from jamcert.cli import main
from jamcert.errors import InvalidPackingError
from jamcert.geometry.contacts import contact_network
from jamcert.geometry.pw import pw_contact
from jamcert.io import save_packing
from jamcert.packing import Packing, dof_model
from jamcert.rigidity.assembly import assemble
from jamcert.scenes import scene
from jamcert.snap import SnapError, size_derivative, snap_to_contact


def with_contacts(packing):
    return packing.replace(contacts=contact_network(packing).as_list())


def exact_zeta(packing):
    """ζ of every listed contact by the scalar PW kernel (independent of the batch path)."""
    P = packing.shape_matrices_inv()
    out = []
    for i, j, img in packing.contacts:
        rB = packing.centers[j] + (np.asarray(img) @ packing.box if packing.periodic else 0.0)
        out.append(pw_contact(packing.centers[i].copy(), P[i], rB, P[j], -1.0)[0])
    return np.array(out)


@pytest.mark.parametrize("dim, frozen_a", [(2, False), (2, True), (3, False), (3, True)])
def test_size_derivative_matches_finite_differences(dim, frozen_a):
    rng = np.random.default_rng(3 + dim)
    n_rot = 1 if dim == 2 else 4
    ori = rng.uniform(0, np.pi, 2) if dim == 2 else rng.normal(size=(2, 4))
    if dim == 3:
        ori /= np.linalg.norm(ori, axis=1, keepdims=True)
    semi = rng.uniform(0.5, 2.0, size=(2, dim))
    centers = np.array([np.zeros(dim), rng.normal(size=dim) * 3.0 + 4.0])
    pk = Packing(dim, centers, semi, ori, frozen=[frozen_a, False], contacts=[(0, 1)])
    assert n_rot  # orientation layout as in Packing
    net = contact_network(pk, check_overlaps=False)
    grow = ~pk.frozen
    h = 1e-6

    def zeta(t):
        s = semi.copy()
        s[grow] *= np.exp(t)
        return contact_network(pk.replace(semiaxes=s), check_overlaps=False).zeta[0]

    fd = (zeta(h) - zeta(-h)) / (2 * h)
    c = size_derivative(pk, net)[0]
    assert c == pytest.approx(fd, rel=1e-7)
    if not frozen_a:
        assert c == pytest.approx(-2.0 * (1.0 + net.zeta[0]), rel=1e-12)


def test_fig5_perturbed_snaps_back_to_the_scene():
    """Fig. 5 is a strict local maximum of the mobile ellipse's size (it is pre-stress
    stable), so snapping a shrunk, displaced copy must return exactly to it."""
    ref = with_contacts(scene("fig5"))
    mob = np.flatnonzero(~ref.frozen)
    assert mob.size == 1
    k = mob[0]
    semi = ref.semiaxes.copy()
    semi[k] *= 1 - 1e-5
    centers = ref.centers.copy()
    centers[k] += [2e-6, -1e-6]
    ori = ref.orientations.copy()
    ori[k] += 3e-6
    pert = ref.replace(semiaxes=semi, centers=centers, orientations=ori)
    res = snap_to_contact(pert)
    out = res.packing
    assert res.zeta_after <= 1e-13 and np.abs(exact_zeta(out)).max() <= 1e-13
    np.testing.assert_allclose(out.centers, ref.centers, atol=1e-10)
    np.testing.assert_allclose(out.orientations, ref.orientations, atol=1e-10)
    np.testing.assert_allclose(out.semiaxes, ref.semiaxes, rtol=1e-11)
    np.testing.assert_array_equal(out.semiaxes[ref.frozen], ref.semiaxes[ref.frozen])
    assert res.scale == pytest.approx(1 / (1 - 1e-5), rel=1e-11)
    assert res.min_force > 0 and res.residual <= 1e-13
    cert = certify(out)
    assert cert.verdict == "jammed" and cert.order == 2
    assert res.iterations <= 6


@pytest.mark.parametrize("name", ["fig5", "ellipse_among_four", "disk_among_three",
                                  "sphere_among_four", "ellipsoid_among_six",
                                  "rectangular_lattice", "triangular_lattice_disks",
                                  "fig5_flexible"])
def test_canonical_scenes_snap_back(name):
    """Shrunk (1e-5) and displaced (1e-6) copies of the exactly touching scenes return to
    them (up to a rigid translation in a periodic box) with the same verdict; the
    lattices have several self-stresses (a degenerate optimum) and take the polish path."""
    ref = with_contacts(scene(name))
    mob = ~ref.frozen
    semi = ref.semiaxes.copy()
    semi[mob] *= 1 - 1e-5
    centers = ref.centers.copy()
    centers[mob] += 1e-6 * np.random.default_rng(1).normal(size=centers[mob].shape)
    res = snap_to_contact(ref.replace(semiaxes=semi, centers=centers))
    out = res.packing
    assert np.abs(exact_zeta(out)).max() <= 1e-13
    shift = out.centers - ref.centers
    if ref.periodic:
        shift -= shift.mean(axis=0)
    assert np.abs(shift).max() <= 1e-9
    assert res.scale == pytest.approx(1 / (1 - 1e-5), rel=1e-9)
    assert certify(out).verdict == certify(ref).verdict


def test_a_degenerate_newton_optimum_hands_over_to_the_lp_chain():
    """The shrunk rectangular lattice (several self-stresses): Newton's Gauss–Newton polish
    closes the gaps but leaves the ellipses rotated (by ~2e-7), where the stress is only
    approximate, and the certifier cannot call that geometry jammed; ``"auto"`` goes on to
    the LP chain, which returns to the lattice."""
    ref = with_contacts(scene("rectangular_lattice"))
    mob = ~ref.frozen
    semi = ref.semiaxes.copy()
    semi[mob] *= 1 - 1e-5
    centers = ref.centers.copy()
    centers[mob] += 1e-6 * np.random.default_rng(1).normal(size=centers[mob].shape)
    start = ref.replace(semiaxes=semi, centers=centers)
    alone = snap_to_contact(start, method="newton")
    assert alone.residual > 1e-9 and np.abs(exact_zeta(alone.packing)).max() <= 1e-13
    cert = certify(alone.packing)
    assert cert.verdict == "inconclusive" and "no exact self-stress" in cert.reason, cert.reason
    res = snap_to_contact(start)
    assert res.method != "newton" and "approximate" in res.newton_error
    assert res.residual <= 1e-13
    assert np.abs(res.packing.orientations - ref.orientations).max() <= 1e-9
    assert certify(res.packing).verdict == "jammed"


@pytest.fixture(scope="module")
def md_ellipses(md_binary_ellipses):
    """The seed-1 MD packing of the engine's default (conftest.md_binary_ellipses)."""
    return md_binary_ellipses(None, 1)


def test_md_ellipse_packing_snaps_to_a_jammed_packing(md_snap_case):
    """MD packings of 40 binary ellipses at p = 10⁶ (several seeds, the stored-direction
    bound on and off: conftest.MD_SNAP_CASES) snap to a jammed packing.  How many contacts
    the MD list misses or has too many depends on the trajectory (a weak contact may be
    open at 10⁻³ at p = 10⁶), so the test checks the snap's own accounting of them."""
    packing, contacts, forces, stats = md_snap_case
    res = snap_to_contact(packing, forces=forces)
    out = res.packing
    # every contact touches (independent scalar kernel), nothing else touches or overlaps
    assert np.abs(exact_zeta(out)).max() <= 1e-13
    assert res.min_other_zeta is not None and res.min_other_zeta > 1e-8
    z = naive_pair_zetas(out, reach=1, cutoff=1.5)  # brute force (far pairs cannot touch)
    listed = {naive_canonical(*c) for c in out.contacts}
    assert len(listed) == len(out.contacts)
    assert min(v for k, v in z.items() if k not in listed) > 1e-8
    # the contacts out are those in, less the dropped, plus the added: the added pairs
    # touch now (listed above) and were not listed, the dropped are open and were listed
    given = {naive_canonical(*c) for c in contacts}
    dropped = {naive_canonical(*c) for c in res.dropped}
    added = {naive_canonical(*c) for c in res.added}
    assert dropped <= given and not added & given
    assert listed == (given - dropped) | added
    assert all(z.get(k, np.inf) > 1e-8 for k in dropped)
    assert len(dropped) + len(added) <= 0.05 * len(given)  # the MD list is nearly right
    # the multipliers are a strictly positive self-stress of the snapped A ...
    system = assemble(out, contact_network(out), dof_model(out))
    f = res.forces
    assert f.min() > 0
    assert np.linalg.norm(system.A @ f) <= 1e-12 * np.linalg.norm(abs(system.A) @ f)
    # ... and agree with the MD forces (time-averaged momentum transfer) on the contacts
    # both have
    md_force = {naive_canonical(*c): fk for c, fk in zip(contacts, forces)}
    both = [k for k, c in enumerate(out.contacts) if naive_canonical(*c) in md_force]
    assert len(both) == len(given - dropped)
    fs = f[both]
    fm = np.array([md_force[naive_canonical(*out.contacts[k])] for k in both])
    assert fs @ fm / np.linalg.norm(fs) / np.linalg.norm(fm) > 0.99
    # a small correction: sizes grow by O(1/p), particles move along floppy modes
    assert 1.0 < res.scale < 1.0 + 1e-4
    assert res.max_translation < 0.05 and res.max_rotation < 0.05
    cert = certify(out)  # default rank rule: the self-stress is now exact
    assert cert.verdict == "jammed" and cert.order == 2 and cert.n_stresses == 1


def test_snap_failure_is_not_an_input_error():
    """A packing that cannot be snapped is valid input with an analysis result (issue 10)."""
    from jamcert.errors import InvalidPackingError, JamcertError

    assert issubclass(SnapError, JamcertError) and not issubclass(SnapError, InvalidPackingError)


def test_inconsistent_network_raises():
    """A triangular lattice with every neighbour as a contact is overconstrained
    (3N contacts, 2N DOFs); in a box stretched along x no configuration closes them all."""
    ref = with_contacts(scene("triangular_lattice_disks"))
    stretch = np.diag([1.0 + 1e-3, 1.0])
    pert = ref.replace(centers=ref.centers @ stretch, box=ref.box @ stretch)
    assert contact_network(pert).zeta.min() > 0
    with pytest.raises(SnapError, match="snap_to_contact"):
        snap_to_contact(pert, method="newton")
    # "auto" (for disks the LP chain first) finds the stretched lattice's own jamming
    # point: the contacts that cannot close are dropped, nothing overlaps
    res = snap_to_contact(pert)
    assert res.method in ("lp", "sqp") and res.dropped and not res.added
    assert res.zeta_after <= 1e-13 and np.abs(exact_zeta(res.packing)).max() <= 1e-13
    assert res.min_other_zeta > 0
    # the unstretched lattice, shrunk, snaps back to touching (a consistent network)
    res = snap_to_contact(ref.replace(semiaxes=ref.semiaxes * (1 - 1e-4)))
    assert res.zeta_after <= 1e-13 and res.scale == pytest.approx(1 / (1 - 1e-4), rel=1e-12)


def test_no_contact_list_at_the_jamming_point():
    """Without a contact list the snap proposes the touching pairs (issue 13); Fig. 5 is at
    its jamming point already, so the Newton polish returns it unchanged."""
    pk = scene("fig5")
    res = snap_to_contact(pk.replace(contacts=None))
    assert res.method == "lp" and res.proposal["proposed"] == 3 and res.lp_iterations == 0
    assert res.scale == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(res.packing.centers, pk.centers, atol=1e-14)
    assert {tuple(c[:2]) for c in res.packing.contacts} == {tuple(c[:2]) for c in pk.contacts}


def test_bad_input():
    pk = with_contacts(scene("fig5"))
    with pytest.raises(InvalidPackingError, match="tol"):
        snap_to_contact(pk, tol=0.0)
    with pytest.raises(InvalidPackingError, match="max_iter"):
        snap_to_contact(pk, max_iter=0)
    with pytest.raises(InvalidPackingError, match="forces"):
        snap_to_contact(pk, forces=[1.0, 2.0])
    with pytest.raises(InvalidPackingError, match="frozen"):
        snap_to_contact(pk.replace(frozen=np.ones(pk.n, dtype=bool)))


def test_cli_certify_snap(tmp_path, capsys):
    ref = with_contacts(scene("fig5"))
    semi = ref.semiaxes.copy()
    semi[~ref.frozen] *= 1 - 1e-6
    path = tmp_path / "near.json"
    save_packing(ref.replace(semiaxes=semi), path)
    snapped = tmp_path / "snapped.json"
    assert main(["certify", str(path), "--snap", "--snapped-output", str(snapped),
                 "--json"]) == 0
    captured = capsys.readouterr()
    data = json.loads(captured.out)
    assert data["verdict"] == "jammed" and data["checks"]["snap"]["zeta_after"] <= 1e-13
    assert data["checks"]["snap"]["ok"] and snapped.exists()
    # the text report says how it snapped (the numbers are checks.snap's)
    assert main(["certify", str(path), "--snap"]) == 0
    assert "snapped:   by Newton" in capsys.readouterr().out
    assert main(["certify", str(path), "--snapped-output", str(snapped)]) == 2
    assert "--snap" in capsys.readouterr().err


def generate_30_disks_snapped(tmp_path):
    """`jamcert generate 30 ... --snap` (binary disks, p = 1e4, seed 4): the written
    packing and the forces/stats JSON.

    Seed 4 is a packing of the kind these tests need: 60 contacts, one above the
    isostatic 59 (2N − 2 + 1), so Newton stalls and the SQP fallback snaps it.  (Found by
    scanning seeds 1–39 after the 2026-12-17 event-loop change moved the trajectories:
    29 of 39 stall under Newton, 36 of 39 snap and certify jammed with the default
    method; the former seed 3 now gives an SQP that finds no jamming point.)"""
    import argparse

    from jamcert.io import load_packing
    from jamcert.md.cli import add_generate_parser

    ap = argparse.ArgumentParser()
    add_generate_parser(ap.add_subparsers(dest="command"))
    out = tmp_path / "p.json"
    forces = tmp_path / "f.json"
    args = ap.parse_args(["generate", "30", "--mixture", "binary", "--pressure", "1e4",
                          "--seed", "4", "-o", str(out), "--quiet", "--snap",
                          "--forces", str(forces)])
    assert args.handler(args) == 0
    return load_packing(out), json.loads(forces.read_text())


def test_cli_generate_snap_keeps_the_md_state_when_snapping_fails(tmp_path, capsys,
                                                                   monkeypatch):
    """30 binary disks at p = 1e4 (seed 4) give an overconstrained network: Newton
    stalls (the SQP fallback of method="auto" would snap it, so it is switched off here),
    and `generate --snap` still writes the (expensive) MD result."""
    import jamcert.snap

    newton_only = jamcert.snap.snap_to_contact
    monkeypatch.setattr(jamcert.snap, "snap_to_contact",
                        lambda *a, **k: newton_only(*a, method="newton", **k))
    pk, data = generate_30_disks_snapped(tmp_path)
    err = capsys.readouterr().err
    assert "not snapped" in err and "stalls" in err
    assert pk.contacts and "snap" not in data["stats"]
    assert contact_network(pk).zeta.max() > 1e-8  # the MD state, gaps open


def _fig5_missing_contact(drop):
    """Fig. 5 shrunk by 1e-2, displaced and rotated by 2 %, with contact ``drop`` missing
    from the list: Newton on the two listed contacts runs off (no isolated maximum)."""
    ref = with_contacts(scene("fig5"))
    k = np.flatnonzero(~ref.frozen)[0]
    semi = ref.semiaxes.copy()
    semi[k] *= 1 - 1e-2
    centers = ref.centers.copy()
    centers[k] += [0.02, -0.01]
    ori = ref.orientations.copy()
    ori[k] += 0.02
    contacts = [c for q, c in enumerate(ref.contacts) if q != drop]
    return ref, ref.replace(semiaxes=semi, centers=centers, orientations=ori,
                            contacts=contacts)


def test_sqp_recovers_where_newton_fails():
    ref, pert = _fig5_missing_contact(0)
    with pytest.raises(SnapError, match="damped Newton"):
        snap_to_contact(pert, method="newton")
    # "auto" takes the LP chain after Newton (docs/snap.md); both reach the same point
    for method, used in (("auto", "lp"), ("sqp", "sqp")):
        res = snap_to_contact(pert, method=method)
        assert res.method == used
        assert (res.sqp_iterations if used == "sqp" else res.lp_iterations) >= 1
        assert (res.newton_error is not None) == (method == "auto")
        out = res.packing
        np.testing.assert_allclose(out.centers, ref.centers, atol=1e-9)
        np.testing.assert_allclose(out.orientations, ref.orientations, atol=1e-9)
        np.testing.assert_allclose(out.semiaxes, ref.semiaxes, rtol=1e-9)
        assert res.added == (tuple(ref.contacts[0]),) and not res.dropped
        assert np.abs(exact_zeta(out)).max() <= 1e-13 and res.min_force > 0
        assert res.as_dict()["method"] == used
        cert = certify(out)
        assert cert.verdict == "jammed" and cert.order == 2


def test_sqp_iterates_never_overlap(md_ellipses, monkeypatch):
    """Every trial point the SQP keeps is overlap-free for every candidate pair (exact ζ),
    and on a packing Newton snaps, the SQP reaches the same jamming point."""
    import jamcert.snap.sqp as snap
    from jamcert.geometry.contacts import candidate_pairs, pair_geometry

    def min_zeta(pk):
        i, j, img = candidate_pairs(pk)
        keep = ~(pk.frozen[i] & pk.frozen[j])
        return pair_geometry(pk, i[keep], j[keep], img[keep])[0].min()

    seen = []
    restore = snap.restore

    def checked(packing, grow, net):
        out = restore(packing, grow, net)
        if out.packing is not None:
            seen.append(min_zeta(out.packing))
        return out

    monkeypatch.setattr(snap, "restore", checked)
    packing, contacts, forces, stats = md_ellipses
    res = snap_to_contact(packing, forces=forces, method="sqp")
    assert len(seen) >= 2 and min(seen) >= -1e-14
    assert min_zeta(res.packing) >= -1e-14
    monkeypatch.setattr(snap, "restore", restore)
    ref = snap_to_contact(packing, forces=forces, method="newton")
    assert res.scale == pytest.approx(ref.scale, rel=1e-12)
    np.testing.assert_allclose(res.packing.centers, ref.packing.centers, atol=1e-8)


def test_method_validation():
    pk = with_contacts(scene("fig5"))
    with pytest.raises(InvalidPackingError, match="method"):
        snap_to_contact(pk, method="bfgs")
    with pytest.raises(InvalidPackingError, match="sqp_max_iter"):
        snap_to_contact(pk, method="sqp", sqp_max_iter=0)


@pytest.mark.slow
def test_fig5_by_md_example_snaps_and_proves():
    """examples/fig5_by_md.py: the MD snapshot (gaps ~1e-7) is snapped and then proved
    jammed at second order, as Fig. 5 itself is."""
    import os
    import subprocess
    import sys

    root = os.path.join(os.path.dirname(__file__), os.pardir)
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([os.path.join(root, "src"), env.get("PYTHONPATH", "")])
    res = subprocess.run([sys.executable, os.path.join(root, "examples", "fig5_by_md.py")],
                         capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "snapped packing: jammed (order 2, evidence rigorous)" in res.stdout


def test_cli_generate_snap_writes_the_snapped_packing(tmp_path, capsys):
    """The same 30 disks with the default method (for disks the LP chain first): the
    spurious contact is dropped, and the written packing touches exactly and certifies with
    defaults.  A vertex of the LP may leave a touching contact unloaded: forces ≥ 0."""
    pk, data = generate_30_disks_snapped(tmp_path)
    assert "snapped (" in capsys.readouterr().out
    assert np.abs(exact_zeta(pk)).max() <= 1e-13
    assert data["stats"]["snap"]["zeta_after"] <= 1e-13
    assert len(data["forces"]) == len(pk.contacts)
    assert min(data["forces"]) >= -1e-12 * max(data["forces"]) and np.mean(data["forces"]) > 0
    assert certify(pk).verdict == "jammed"


def test_summary_suggests_snapping_open_contacts(md_ellipses):
    packing = md_ellipses[0]
    cert = certify(packing)
    assert cert.checks["contact_zeta_max"] > 1e-9
    assert "note:" in cert.summary() and "--snap" in cert.summary()
    snapped = certify(snap_to_contact(packing, forces=md_ellipses[2]).packing)
    assert snapped.checks["contact_zeta_max"] <= 1e-13
    assert "note:" not in snapped.summary()
    assert "note:" not in certify(scene("fig5")).summary()
    assert json.loads(cert.to_json())["checks"]["contact_zeta_max"] > 1e-9
