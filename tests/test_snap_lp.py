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
from jamcert.errors import InvalidPackingError, OverlapError, SnapError
from jamcert.io.packing_generation import diameter_scale, load_packing_generation
from jamcert.snap import snap_to_contact
from jamcert.snap.lp_chain import propose_contacts

DATA = os.path.join(os.path.dirname(__file__), "data", "packing-generation-500")


def naive_zetas(p):
    return naive_pair_zetas(p, reach=1, cutoff=1.5)


@pytest.fixture(scope="module")
def md_disks():
    from jamcert.md import generate_packing

    return generate_packing(40, 2, ratio=1.5, mixture="binary", target_pressure=1e6, rng=1)


@pytest.fixture(scope="module")
def snapped_with_list(md_disks):
    packing, contacts, forces, _ = md_disks
    return snap_to_contact(packing.replace(contacts=contacts), forces=forces)


def _assert_snapped(res):
    """Every listed contact touches, no pair overlaps (brute force over all pairs)."""
    z = naive_zetas(res.packing)
    listed = {naive_canonical(i, j, n) for i, j, n in res.packing.contacts}
    assert max(abs(z[k]) for k in listed) <= 1e-13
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


def test_a_spurious_near_contact_is_dropped(md_disks, snapped_with_list):
    packing, contacts, _, _ = md_disks
    z = naive_zetas(packing)
    want = {naive_canonical(i, j, n) for i, j, n in contacts}
    spurious = min((k for k in z if k not in want), key=lambda k: z[k])
    assert z[spurious] > 1e-4  # clearly open
    res = snap_to_contact(packing.replace(contacts=list(contacts) + [spurious]), method="lp")
    assert spurious in {naive_canonical(*c) for c in res.dropped}
    _assert_snapped(res)
    assert res.scale == pytest.approx(snapped_with_list.scale, rel=1e-10)


def test_method_checks():
    p = load_packing_generation(DATA)
    with pytest.raises(InvalidPackingError, match="lp_max_iter"):
        snap_to_contact(p, lp_max_iter=0)
    with pytest.raises(InvalidPackingError, match="no contact list"):
        snap_to_contact(p, method="newton")


@pytest.mark.heavy  # 150-390 s on 2 cores: run with `python3 -m pytest -m heavy` (docs/snap.md)
def test_packing_generation_file_is_snapped_or_refused_with_evidence():
    p = load_packing_generation(DATA)
    try:
        res = snap_to_contact(p)
    except SnapError as exc:
        # the measured outcome (docs/snap.md): the chain climbs, i.e. the packing grows
        # without overlap far beyond its gaps; the message says so with numbers
        assert "not near a jamming point" in str(exc)
        return
    _assert_snapped(res)
    cert = certify(res.packing)
    assert cert.verdict == "jammed" and cert.order == 1
