"""The LP chain of the snap (jamcert.snap.lp_chain) and the packing-generation reader.

References are independent of the code under test: brute-force ζ over all pairs and
images (tests/naive.py), the snap of the same packing *with* its MD contact list
(Newton, a different method), and the raw bytes of the .xyzd file.
"""

import os

import numpy as np
import pytest
from naive import naive_canonical, naive_pair_zetas

from jamcert import certify
from jamcert.errors import InvalidPackingError, NotNearJammingError, OverlapError
from jamcert.geometry.contacts import backbone_contacts, near_contact_cluster
from jamcert.io.packing_generation import diameter_scale, load_packing_generation
from jamcert.scenes import scene
from jamcert.snap import snap_to_contact
from jamcert.snap.lp_chain import propose_contacts

DATA = os.path.join(os.path.dirname(__file__), "data", "packing-generation-500")


def naive_zetas(p):
    return naive_pair_zetas(p, reach=1, cutoff=1.5)


@pytest.fixture(scope="module")
def md_disks(md_binary_ellipses):
    """40 binary ellipses (α = 1.5) from MD at p = 10⁶, seed 1, the engine's default."""
    return md_binary_ellipses(None, 1)


@pytest.fixture(scope="module")
def snapped_with_list(md_disks):
    packing, contacts, forces, _ = md_disks
    return snap_to_contact(packing.replace(contacts=contacts), forces=forces)


def _assert_snapped(res):
    """Every listed contact touches, no pair overlaps (brute force over all pairs)."""
    return _assert_touching(res.packing)


def _assert_touching(packing, listed_tol=1e-13):
    z = naive_zetas(packing)
    listed = {naive_canonical(i, j, n) for i, j, n in packing.contacts}
    assert max(abs(z[k]) for k in listed) <= listed_tol
    assert min(z.values()) >= -1e-13
    return z


def test_reader_matches_the_raw_bytes_and_the_readme_scaling():
    p = load_packing_generation(DATA)
    raw = np.fromfile(os.path.join(DATA, "packing.xyzd"), dtype="<f8").reshape(-1, 4)
    assert p.n == 500 and p.dim == 3 and p.contacts is None
    np.testing.assert_array_equal(p.centers, raw[:, :3])
    scale = ((1 - 0.360867634732621) / (1 - 0.359999999999953)) ** (1 / 3)
    assert diameter_scale(os.path.join(DATA, "packing.nfo")) == pytest.approx(scale, rel=1e-15)
    np.testing.assert_allclose(p.semiaxes, 0.5 * raw[:, 3:4] * scale * np.ones((1, 3)), rtol=1e-15)
    np.testing.assert_allclose(np.diag(p.box), 7.4232864176894235, rtol=1e-15)


def test_reader_names_the_bad_field(tmp_path):
    for name in ("generation.conf", "packing.nfo"):
        (tmp_path / name).write_bytes(open(os.path.join(DATA, name), "rb").read())
    (tmp_path / "packing.xyzd").write_bytes(b"\0" * 40)
    with pytest.raises(InvalidPackingError, match="32 bytes"):
        load_packing_generation(tmp_path)
    (tmp_path / "packing.xyzd").write_bytes(np.ones(8).astype("<f8").tobytes())
    with pytest.raises(InvalidPackingError, match="Particles count"):
        load_packing_generation(tmp_path)
    (tmp_path / "packing.nfo").write_text("Final Porosity: 0.3\n")
    with pytest.raises(InvalidPackingError, match="Theoretical Porosity"):
        diameter_scale(tmp_path / "packing.nfo")


def test_proposal_finds_the_near_contact_cluster(md_disks):
    packing, contacts, _, _ = md_disks
    prop = propose_contacts(packing.replace(contacts=None))
    want = {naive_canonical(i, j, n) for i, j, n in contacts}
    assert {naive_canonical(*c) for c in prop.contacts} == want
    # the break: everything proposed is closer than everything else, by the brute force ζ
    z = naive_zetas(packing)
    others = [v for k, v in z.items() if k not in want]
    assert max(z[k] for k in want) < min(others) == pytest.approx(prop.zeta_next, rel=1e-9)


def test_without_contacts_snaps_to_the_same_jamming_point(md_disks, snapped_with_list):
    packing = md_disks[0].replace(contacts=None)
    res = snap_to_contact(packing)
    ref = snapped_with_list
    assert res.method == "lp" and res.lp_iterations >= 1
    assert res.proposal["proposed"] == len(md_disks[1])
    _assert_snapped(res)
    assert res.scale == pytest.approx(ref.scale, rel=1e-10)
    assert np.abs(res.packing.centers - ref.packing.centers).max() <= 1e-8 * packing.semiaxes.min()
    assert certify(res.packing).verdict == "jammed"


def test_small_overlaps_are_accepted_and_reported(snapped_with_list):
    ref = snapped_with_list.packing
    semi = ref.semiaxes * (1 + 5e-8)  # contacts overlap by ζ ≈ −1e-7
    res = snap_to_contact(ref.replace(semiaxes=semi, contacts=None))
    assert res.proposal["overlapping"] > 0 and res.proposal["zeta_min"] < -5e-8
    _assert_snapped(res)
    assert res.scale * (1 + 5e-8) == pytest.approx(1.0, rel=1e-9)  # back to the jamming point
    with pytest.raises(OverlapError, match="overlap by more than"):
        snap_to_contact(ref.replace(semiaxes=ref.semiaxes * (1 + 1e-4), contacts=None))


def test_a_spurious_near_contact_is_dropped(md_snap_case):
    """A listed pair that is open at the jamming point is dropped by the LP chain, which
    then reaches the jamming point of the list without it.  The spurious pair is the
    nearest unlisted pair that the snap of the MD list (Newton, another method) leaves
    open by ζ ≥ 10⁻³; which pair that is depends on the trajectory (conftest.MD_SNAP_CASES
    has several, with the stored-direction bound on and off)."""
    packing, contacts, forces, _ = md_snap_case
    ref = snap_to_contact(packing.replace(contacts=contacts), forces=forces)
    z = naive_zetas(packing)
    z_ref = _assert_snapped(ref)
    ref_keys = {naive_canonical(*c) for c in ref.packing.contacts}
    want = {naive_canonical(i, j, n) for i, j, n in contacts}
    spurious = min((k for k in z if k not in want and z_ref.get(k, np.inf) >= 1e-3),
                   key=lambda k: z[k])
    assert z[spurious] > 1e-4 and spurious not in ref_keys  # clearly open, before and after
    res = snap_to_contact(packing.replace(contacts=list(contacts) + [spurious]), method="lp")
    assert spurious in {naive_canonical(*c) for c in res.dropped}
    z_out = _assert_snapped(res)
    assert z_out[spurious] >= 1e-3
    # the same jamming point and contact network as the snap without the spurious pair
    assert {naive_canonical(*c) for c in res.packing.contacts} == ref_keys
    assert res.scale == pytest.approx(ref.scale, rel=1e-10)


def test_method_checks():
    p = load_packing_generation(DATA)
    with pytest.raises(InvalidPackingError, match="lp_max_iter"):
        snap_to_contact(p, lp_max_iter=0)
    with pytest.raises(InvalidPackingError, match="no contact list"):
        snap_to_contact(p, method="newton")


def _break_by_loops(zs, kmin, floor=1e-12, top=1e-2, min_ratio=2.0):
    """The cluster size by plain loops (reference for near_contact_cluster)."""
    near = sum(1 for v in zs if v < top)
    if near <= kmin:
        return near
    best, where = 0.0, None
    for k in range(kmin, near + (1 if near < len(zs) else 0)):
        if k >= len(zs):
            break
        r = max(zs[k], floor) / max(zs[k - 1], floor)
        if r > best:
            best, where = r, k
    return where if best >= min_ratio else near


@pytest.mark.parametrize("seed", range(6))
def test_near_contact_cluster_matches_plain_loops(seed):
    rng = np.random.default_rng(seed)
    k = int(rng.integers(20, 60))
    cluster = 10.0 ** rng.uniform(-13, -9, k)  # contacts: gaps ~1/p, some at the floor
    rest = 10.0 ** rng.uniform(-6, -1, 3 * k) if seed % 3 else 10.0 ** rng.uniform(-13, -1, 3 * k)
    zs = np.sort(np.concatenate([cluster, rest, -1e-15 * rng.random(3)]))
    kmin = backbone_contacts(2, k // 2)
    got = near_contact_cluster(zs, kmin)
    assert got == _break_by_loops(list(zs), kmin)
    if seed % 3:  # a clear break: exactly the cluster (and the 3 rounding-level overlaps)
        assert got == k + 3
    assert near_contact_cluster(zs[zs > 1.0], kmin) == 0


def _sphere_zetas_min_image(p):
    """ζ = (r/σ)² − 1 of every pair of equal spheres, minimum image (independent of PW)."""
    x = p.centers
    L = np.diag(p.box)
    dx = x[:, None, :] - x[None, :, :]
    dx -= L * np.round(dx / L)
    r2 = (dx ** 2).sum(-1)
    sigma = 2.0 * p.semiaxes[0, 0]
    iu = np.triu_indices(p.n, 1)
    return r2[iu] / sigma ** 2 - 1.0


def test_certify_names_the_near_contact_cluster():
    """A nearly jammed packing with no contacts at contact_tol (the packing-generation file
    shrunk by 1e-7): the verdict stays honest for the exact geometry, and the certificate
    says it is a near-contact cluster of 1338 pairs, with the command that snaps it."""
    p = load_packing_generation(DATA)
    assert np.ptp(p.semiaxes) == 0  # monodisperse: the reference ζ below applies
    q = p.replace(semiaxes=p.semiaxes * (1 - 1e-7))
    z = np.sort(_sphere_zetas_min_image(q))
    want = int((z < 1.5e-6).sum())
    assert want == 1338 and z[want] > 3e-6  # the README's count and its gap
    cert = certify(q)
    assert cert.verdict != "jammed" and cert.n_contacts == 0
    cl = cert.checks["near_cluster"]
    assert cl["size"] == want and cl["beyond_contact_tol"] == want
    assert cl["zeta_min"] == pytest.approx(z[0], rel=1e-6)
    assert cl["zeta_max"] == pytest.approx(z[want - 1], rel=1e-6)
    assert cl["zeta_next"] == pytest.approx(z[want], rel=1e-6)
    assert "near-contact cluster" in cert.reason and "--snap" in cert.reason
    # the unshrunk file has its contacts at contact_tol: no cluster note
    assert "near_cluster" not in certify(p).checks


SCENES_LP = ["fig5", "ellipse_among_four", "ellipsoid_among_six", "sphere_among_four",
             "disk_among_three", "triangular_lattice_disks", "rectangular_lattice"]


@pytest.mark.parametrize("name", SCENES_LP)
def test_lp_route_snaps_shrunk_scenes_back(name):
    """Each kind of shape, frozen and periodic, without a contact list: shrunk by 1e-5 and
    displaced by 1e-6, the snap returns to the scene (its own construction) and the
    verdict is the scene's."""
    ref = scene(name)
    mob = ~ref.frozen
    semi = ref.semiaxes.copy()
    semi[mob] *= 1 - 1e-5
    cen = ref.centers.copy()
    cen[mob] += 1e-6
    res = snap_to_contact(ref.replace(semiaxes=semi, centers=cen, contacts=None))
    assert res.proposal["proposed"] == len(ref.contacts)
    # the frozen rectangular lattice (several self-stresses) ends in the degenerate polish
    # of the chain or in the Newton fallback on the proposal: either must return the scene
    assert res.method == "lp" or (name == "rectangular_lattice" and res.method == "newton")
    assert res.scale * (1 - 1e-5) == pytest.approx(1.0, abs=1e-12)
    shift = 0.0
    if ref.periodic and not ref.frozen.any():  # a rigid translation is the same packing
        shift = (res.packing.centers - ref.centers).mean(axis=0)
    assert np.abs(res.packing.centers - shift - ref.centers).max() <= 1e-9
    assert np.abs(res.packing.orientations - ref.orientations).max() <= 1e-9
    want = certify(ref)
    got = certify(res.packing)
    assert (got.verdict, got.order) == (want.verdict, want.order)


def test_contacts_removed_from_the_list_are_found(md_disks, snapped_with_list):
    packing, contacts, _, _ = md_disks
    removed = list(contacts)[:3]
    res = snap_to_contact(packing.replace(contacts=list(contacts)[3:]), method="lp")
    assert {naive_canonical(*c) for c in removed} <= {naive_canonical(*c) for c in res.added}
    _assert_snapped(res)
    assert res.scale == pytest.approx(snapped_with_list.scale, rel=1e-10)


@pytest.mark.slow  # 50 s of CPU (60-150 s wall on 2 shared cores): docs/snap.md
def test_packing_generation_file_certifies_jammed_from_the_cli(tmp_path, capsys):
    """The issue's ask: the 500 spheres of another tool, as a native JSON without contacts,
    get `jammed`, order 1, from `jamcert certify FILE --snap`."""
    import json

    from jamcert.cli import main
    from jamcert.io import save_packing

    path = tmp_path / "pg500.json"
    save_packing(load_packing_generation(DATA), path)
    snapped = tmp_path / "snapped.json"
    assert main(["certify", str(path), "--snap", "--json", "--snapped-output", str(snapped)]) == 0
    cert = json.loads(capsys.readouterr().out)
    assert (cert["verdict"], cert["order"]) == ("jammed", 1)
    snap = cert["checks"]["snap"]
    assert snap["ok"] and snap["method"] == "lp" and snap["proposal"]["proposed"] > 1000
    from jamcert.io import read_packing

    # the solved contacts touch to 1e-13; pairs that joined the list afterwards touch at
    # the certifier's default contact_tol (docs/snap.md)
    assert snap["zeta_after"] <= 1e-13
    _assert_touching(read_packing(snapped).packing, listed_tol=1e-9)


@pytest.mark.parametrize("decay, climbs", [(1.0, True), (0.8, False)])
def test_a_slow_climb_stops_the_chain_only_when_its_gains_do_not_decay(monkeypatch, decay,
                                                                         climbs):
    """The slow-climb rule (LP_SLOW_CLIMB_LPS) on a scripted chain: every LP predicts a
    creep-sized gain (no move) and every polish fails.  Gains that stay put stop the chain
    as a slow climb; gains that decay (×0.8 per LP) do not, and the chain runs out."""
    from types import SimpleNamespace

    import jamcert.snap.lp_chain as lc
    from jamcert.errors import SnapError
    from jamcert.snap.sqp import Restored, all_pairs

    gains = iter(1e-7 * decay**k for k in range(1000))

    def lp_step(current, dof, unit, grow, net, ell, penalised=True, backend="highs"):
        y = np.ones(len(net.i))
        return (np.zeros(dof.n_dof), next(gains), y), SimpleNamespace(wall_time=0.0)

    def polish(*a, **k):
        raise SnapError("snap_to_contact: 11 damped Newton steps (scripted)")

    monkeypatch.setattr(lc, "_lp_step", lp_step)
    monkeypatch.setattr(lc, "_polish", polish)
    monkeypatch.setattr(lc, "restore", lambda p, grow, net: Restored(p, 0.0, all_pairs(p)))
    ref = scene("ellipse_among_four")
    semi = ref.semiaxes.copy()
    semi[~ref.frozen] *= 1 - 1e-3  # gaps far larger than the scripted growth
    p = ref.replace(semiaxes=semi)
    with pytest.raises(SnapError) as exc:
        lc.lp_chain(p, list(ref.contacts), ~p.frozen, 1e-13, 10, float(semi.min()), 60)
    assert ("climbs slowly" in str(exc.value)) is climbs
    assert isinstance(exc.value, NotNearJammingError) is climbs
    if not climbs:
        assert "no jamming point after 60 LPs" in str(exc.value)


def test_auto_tries_no_method_after_a_measured_climb(monkeypatch):
    """``"auto"`` with a list on ellipses runs Newton, then the LP chain, then the SQP; a
    climb measured by the LP chain ends it there (the SQP would climb too, for minutes at
    N = 1000), while any other LP failure still hands over to the SQP."""
    import jamcert.snap as snap
    from jamcert.errors import SnapError

    calls = []

    def failing(name, exc):
        def run(*a, **k):
            calls.append(name)
            raise exc
        return run

    p = scene("ellipse_among_four")
    monkeypatch.setattr(snap, "newton_rounds", failing("newton", SnapError("stalls")))
    monkeypatch.setattr(snap.snap_sqp, "sqp", failing("sqp", SnapError("no QP")))
    monkeypatch.setattr(snap.snap_lp, "lp_chain",
                        failing("lp", NotNearJammingError("the LP chain climbs slowly")))
    with pytest.raises(NotNearJammingError) as exc:
        snap_to_contact(p)
    assert calls == ["newton", "lp"]
    assert "Newton: stalls" in str(exc.value) and "SQP not tried" in str(exc.value)
    calls.clear()
    monkeypatch.setattr(snap.snap_lp, "lp_chain", failing("lp", SnapError("ℓ collapsed")))
    with pytest.raises(SnapError, match="every method failed") as exc:
        snap_to_contact(p)
    assert calls == ["newton", "lp", "sqp"] and not isinstance(exc.value, NotNearJammingError)
