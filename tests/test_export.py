"""Exports of a certificate with its packing (jamcert.export) and the second opinion.

Every export is read back with an independent reader: the csv module and numpy, networkx
for GraphML, gsd.hoomd for GSD, and xml.etree for the VTK file.  The numbers are checked
against independent references: contact points on both particles' surfaces
((p − r)ᵀ X (p − r) = 1, Eq. 23), contact numbers counted from the certificate's list,
floppy modes that leave every contact closed to first order (finite differences of ζ), and
for the second opinion the textbook equilibrium of a disk among three (equal normal forces
at 120°).
"""

import csv
import json
import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from jamcert import certify
from jamcert.cli import main
from jamcert.errors import InvalidPackingError, MissingExtraError
from jamcert.export import analysis_tables, export, read_forces, second_opinion
from jamcert.export.second_opinion import OtherForces
from jamcert.geometry.contacts import pair_geometry
from jamcert.io import save_packing
from jamcert.packing import Packing, move
from jamcert.pipeline.certificate import Certificate
from jamcert.scenes import scene

SCENES = ("fig5", "periodic_rectangular_lattice", "sphere_among_four", "rattler_in_cage")


@pytest.fixture(scope="module")
def certified():
    out = {}
    for name in SCENES:
        p = scene(name)
        out[name] = (p, certify(p))
    return out


def _read_csv(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _inside(p, k, x):
    """(x − r_k)ᵀ X_k (x − r_k) from the packing's semiaxes and rotation (Eq. 23)."""
    R = p.rotations[k]
    y = R.T @ (x - p.centers[k])
    return float(np.sum((y / p.semiaxes[k]) ** 2))


@pytest.mark.parametrize("name", SCENES)
def test_contact_table_reads_back(tmp_path, certified, name):
    p, cert = certified[name]
    path = tmp_path / "c.csv"
    assert export(p, cert, path) == "csv (contacts)"
    rows = _read_csv(path)
    assert len(rows) == cert.n_contacts == len(cert.contacts)
    d = p.dim
    listed = {(c[0], c[1], tuple(c[2])): k for k, c in enumerate(cert.contacts)}
    for r in rows:
        i, j = int(r["i"]), int(r["j"])
        img = tuple(int(r[f"image_{a}"]) for a in "xyz"[:d])
        k = listed[(i, j, img)]
        assert float(r["force"]) == pytest.approx(cert.self_stress[k], rel=1e-12)
        normal = np.array([float(r[f"normal_{a}"]) for a in "xyz"[:d]])
        point = np.array([float(r[f"point_{a}"]) for a in "xyz"[:d]])
        assert np.linalg.norm(normal) == pytest.approx(1.0, abs=1e-12)
        shift = np.asarray(img) @ p.box if p.periodic else 0.0
        # the contact point lies on both surfaces, and the normal points from i to j's side
        assert _inside(p, i, point) == pytest.approx(1.0, abs=1e-9)
        assert _inside(p, j, point - shift) == pytest.approx(1.0, abs=1e-9)
        assert normal @ (p.centers[j] + shift - p.centers[i]) > 0


@pytest.mark.parametrize("name", SCENES)
def test_particle_table_counts_contacts_and_flags_rattlers(tmp_path, certified, name):
    p, cert = certified[name]
    path = tmp_path / "run.particles.csv"
    export(p, cert, path)
    rows = _read_csv(path)
    count = np.zeros(p.n, dtype=int)
    fsum = np.zeros(p.n)
    for k, (i, j, _img) in enumerate(cert.contacts):
        count[i] += 1
        count[j] += 1
        if cert.self_stress is not None:
            fsum[i] += cert.self_stress[k]
            fsum[j] += cert.self_stress[k]
    assert [int(r["contact_number"]) for r in rows] == count.tolist()
    assert [int(r["rattler"]) for r in rows] == [int(k in cert.rattlers) for k in range(p.n)]
    assert [int(r["frozen"]) for r in rows] == p.frozen.astype(int).tolist()
    if cert.self_stress is None:
        assert all(r["force_sum"] == "" for r in rows)
    else:
        assert np.allclose([float(r["force_sum"]) for r in rows], fsum, rtol=1e-12)
    if cert.unjamming_motion is not None:
        v = np.asarray(cert.unjamming_motion["velocity"])
        assert np.allclose([float(r["velocity_x"]) for r in rows], v[:, 0], rtol=1e-12, atol=0)


def test_npz_holds_the_floppy_modes_that_keep_contacts_closed(tmp_path, certified):
    p, cert = certified["periodic_rectangular_lattice"]
    path = tmp_path / "a.npz"
    export(p, cert, path)
    with np.load(path) as z:
        modes = z["floppy_modes"]
        ci, cj, cn = z["contact_i"], z["contact_j"], z["contact_image"]
        assert z["verdict"].item() == "not_jammed"
        assert np.allclose(z["centers"], p.centers)
    assert modes.shape == (cert.n_floppy, p.n, 3)
    zeta0 = pair_geometry(p, ci, cj, cn)[0]
    t = 1e-5
    for q in modes[:5]:
        # first order: ζ changes by O(t²) along a floppy mode, by O(t) along a generic motion
        dz = pair_geometry(move(p, t * q), ci, cj, cn)[0] - zeta0
        assert np.abs(dz).max() < 1e-3 * t
    generic = np.random.default_rng(1).standard_normal(modes[0].shape)
    dz = pair_geometry(move(p, t * generic), ci, cj, cn)[0] - zeta0
    assert np.abs(dz).max() > 1e-2 * t


def test_graphml_reads_back_with_networkx(tmp_path, certified):
    nx = pytest.importorskip("networkx")
    p, cert = certified["periodic_rectangular_lattice"]
    path = tmp_path / "g.graphml"
    export(p, cert, path)
    g = nx.read_graphml(path)
    assert g.number_of_nodes() == p.n and g.number_of_edges() == cert.n_contacts
    forces = {}
    for a, b, data in g.edges(data=True):
        forces[data["contact"]] = (sorted((int(a), int(b))), data["force"])
    for k, (i, j, _img) in enumerate(cert.contacts):
        pair, f = forces[k]
        assert pair == sorted((i, j)) and f == pytest.approx(cert.self_stress[k], rel=1e-12)
    assert all(int(data["contact_number"]) == 4 for _, data in g.nodes(data=True))


def test_graphml_without_networkx_is_one_line(tmp_path, certified, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "networkx", None)
    p, cert = certified["fig5"]
    with pytest.raises(MissingExtraError, match=r"jamcert\[graph\]"):
        export(p, cert, tmp_path / "g.graphml")
    assert not (tmp_path / "g.graphml").exists()


def test_gsd_has_bonds_and_particle_logs(tmp_path, certified):
    hoomd = pytest.importorskip("gsd.hoomd")
    p, cert = certified["fig5"]
    path = tmp_path / "o.gsd"
    export(p, cert, path)
    with hoomd.open(str(path), "r") as traj:
        f = traj[0]
        assert f.particles.N == p.n
        assert f.bonds.N == cert.n_contacts and list(f.bonds.types) == ["contact"]
        assert sorted(map(tuple, f.bonds.group.tolist())) == sorted((c[0], c[1]) for c in cert.contacts)
        cn = f.log["particles/jamcert/contact_number"]
        assert cn.tolist() == [3, 1, 1, 1]
        assert np.allclose(f.log["particles/jamcert/force_sum"][0], np.sum(cert.self_stress), rtol=1e-12)
        assert f.particles.position.dtype == np.float64
    # and it is still a packing jamcert reads (the one GSD writer)
    from jamcert.io import read_packing

    back = read_packing(str(path)).packing
    assert back.n == p.n and np.allclose(np.diff(back.centers, axis=0), np.diff(p.centers, axis=0))


def _vtp(path):
    root = ET.parse(path).getroot()
    piece = root.find("PolyData/Piece")

    def arr(parent, name):
        node = [a for a in root.find(f"PolyData/Piece/{parent}") if a.get("Name") == name][0]
        kind = float if node.get("type").startswith("Float") else int
        vals = np.array([kind(v) for v in node.text.split()])
        ncomp = int(node.get("NumberOfComponents"))
        return vals.reshape(-1, ncomp) if ncomp > 1 else vals

    return piece, arr


@pytest.mark.parametrize("name", ["fig5", "periodic_rectangular_lattice", "sphere_among_four"])
def test_vtp_points_cells_and_the_largest_force(tmp_path, certified, name):
    p, cert = certified[name]
    path = tmp_path / "v.vtp"
    export(p, cert, path)
    piece, arr = _vtp(path)
    periodic_contacts = sum(any(c[2]) for c in cert.contacts)
    assert int(piece.get("NumberOfPoints")) == p.n + periodic_contacts
    assert int(piece.get("NumberOfLines")) == cert.n_contacts
    pts = arr("Points", "Points")
    conn = arr("Lines", "connectivity").reshape(-1, 2)
    offsets = arr("Lines", "offsets")
    assert offsets.tolist() == list(range(2, 2 * cert.n_contacts + 1, 2))
    particle = arr("PointData", "particle")
    force = arr("CellData", "force")
    # the cell with the largest force joins the pair with the largest force, at their centres
    k = int(np.argmax(force))
    c = int(np.argmax(cert.self_stress))
    i, j, img = cert.contacts[c]
    assert sorted(particle[conn[k]].tolist()) == sorted([i, j])
    a, b = pts[conn[k], : p.dim]
    shift = np.asarray(img) @ p.box if p.periodic else 0.0
    assert np.allclose(a, p.centers[i]) and np.allclose(b, p.centers[j] + shift)
    semi = arr("PointData", "semiaxes")
    assert np.allclose(semi[: p.n, : p.dim], p.semiaxes)
    shape = arr("PointData", "shape").reshape(-1, 3, 3)
    assert np.allclose(np.sort(np.linalg.eigvalsh(shape[0]))[::-1][: p.dim], np.sort(p.semiaxes[0])[::-1])


def test_a_certificate_read_back_exports_the_same(tmp_path, certified):
    p, cert = certified["fig5"]
    cert.save(tmp_path / "c.json")
    back = Certificate.load(tmp_path / "c.json")
    a, b = analysis_tables(p, cert), analysis_tables(p, back)
    assert np.allclose(a.force, b.force, rtol=1e-15) and np.allclose(a.point, b.point)
    assert np.allclose(np.abs(a.floppy_modes), np.abs(b.floppy_modes))


def test_a_certificate_of_another_packing_is_refused(certified):
    p, cert = certified["fig5"]
    moved = p.replace(centers=p.centers + np.array([[0.01, 0.0], [0, 0], [0, 0], [0, 0]]))
    with pytest.raises(InvalidPackingError, match="another packing"):
        analysis_tables(moved, cert)
    with pytest.raises(InvalidPackingError, match="beyond the packing"):
        analysis_tables(p.subset(np.array([True, True, False, False])), cert)


# ──── second opinion ──────────────────────────────────────────────────────────

def _other(cert, f, image=True):
    c = cert.contacts
    return OtherForces(i=np.array([x[0] for x in c]), j=np.array([x[1] for x in c]),
                       image=np.array([x[2] for x in c]) if image else None, f=np.asarray(f, float),
                       where=[f"row {k}" for k in range(len(c))], scaling="pw", source="test")


@pytest.mark.parametrize("name", ["fig5", "periodic_rectangular_lattice"])
def test_second_opinion_agrees_with_a_scaled_perturbed_self_stress(certified, name):
    p, cert = certified[name]
    f = 3.7 * cert.self_stress * (1 + 1e-9 * np.random.default_rng(0).standard_normal(cert.n_contacts))
    r = second_opinion(p, _other(cert, f), cert)
    assert r.n_matched == cert.n_contacts and not r.missing and not r.extra
    assert r.cosine == pytest.approx(1.0, abs=1e-12)
    assert r.factor == pytest.approx(1.0, rel=1e-8)  # both are scaled to mean 1
    assert r.residual < 1e-7 and r.distance < 1e-7
    assert r.n_stresses == cert.n_stresses


def test_second_opinion_of_another_self_stress_in_the_space(certified):
    """Several self-stresses: another one is balanced (small residual and distance) though
    not parallel to jamcert's."""
    p, cert = certified["periodic_rectangular_lattice"]
    a = analysis_tables(p, cert, floppy=False)
    from jamcert.export.tables import backbone_system
    from jamcert.pipeline.fit import certificate_network
    from jamcert.rigidity.spectral import null_spaces

    S = null_spaces(backbone_system(p, certificate_network(p, cert), cert.rattlers)[0].A).S
    f = a.force + 0.5 * S[:, 0] * np.abs(a.force).max() / np.abs(S[:, 0]).max()
    order = {(int(i), int(j), tuple(n)): k for k, (i, j, n) in enumerate(zip(a.i, a.j, a.image.tolist()))}
    f_listed = np.array([f[order[(c[0], c[1], tuple(c[2]))]] for c in cert.contacts])
    r = second_opinion(p, _other(cert, f_listed), cert)
    assert r.residual < 1e-12 and r.distance < 1e-12
    assert r.cosine < 1 - 1e-4


@pytest.mark.parametrize("name", ["fig5", "periodic_rectangular_lattice"])
def test_second_opinion_of_a_wrong_force_vector(certified, name):
    p, cert = certified[name]
    wrong = np.roll(cert.self_stress, 1) + np.linspace(0.1, 1.0, cert.n_contacts)
    r = second_opinion(p, _other(cert, wrong), cert)
    assert r.residual > 1e-2 and r.distance > 1e-1 and r.cosine < 0.99


def test_second_opinion_converts_euclidean_forces_of_ellipses(certified):
    """Fig. 5's self-stress as Euclidean normal forces F_c = f_c ‖∇_{r_i} ζ_c‖, the gradient
    norm taken by central finite differences of ζ along the normal (not jamcert's gradient
    kernels): read with scaling "normal", it is jamcert's self-stress again."""
    p, cert = certified["fig5"]
    a = analysis_tables(p, cert, floppy=False)
    h = 1e-6
    grad = []
    for c in range(a.m):
        i = a.i[c]
        zs = []
        for t in (h, -h):
            moved = p.centers.copy()
            moved[i] -= t * a.normal[c]  # i moves away from j along −n: ζ grows
            pair = (a.i[c:c + 1], a.j[c:c + 1], a.image[c:c + 1])
            zs.append(pair_geometry(p.replace(centers=moved), *pair)[0][0])
        grad.append((zs[0] - zs[1]) / (2 * h))
    assert a.i.tolist() == [c[0] for c in cert.contacts]  # the certificate's order
    other = _other(cert, a.force * np.array(grad))
    other = OtherForces(**{**other.__dict__, "scaling": "normal"})
    r = second_opinion(p, other, cert)
    assert r.cosine == pytest.approx(1.0, abs=1e-9) and r.residual < 1e-8


def _disk_among_three_of_sizes():
    """A mobile unit disk held by three frozen disks of radii 0.5, 1, 2 at 120°: the
    physical normal forces are equal by symmetry (three unit normals at 120° sum to 0)."""
    radii = [1.0, 0.5, 1.0, 2.0, 0.7]
    centers = [[0.0, 0.0]]
    for r, ang in zip(radii[1:4], (90.0, 210.0, 330.0)):
        t = math.radians(ang)
        centers.append([(1 + r) * math.cos(t), (1 + r) * math.sin(t)])
    centers.append([0.0, -6.0])  # far from everything: not a contact
    return Packing(dim=2, centers=np.array(centers), semiaxes=np.repeat(np.array(radii)[:, None], 2, 1),
                   orientations=np.zeros(5), frozen=[False, True, True, True, True])


COLS = {"i": "c_1[1]", "j": "c_1[2]", "f": "c_2[2]"}


def _lammps_local(path, frames):
    """A local dump as LAMMPS writes it for ``compute 1 all property/local patom1 patom2``,
    ``compute 2 all pair/local dist force`` and ``dump 1 all local 1 FILE index c_1[1]
    c_1[2] c_2[1] c_2[2]`` (dump local: TIMESTEP, NUMBER OF ENTRIES, BOX BOUNDS, ENTRIES)."""
    out = []
    for step, rows in frames:
        out += ["ITEM: TIMESTEP", str(step), "ITEM: NUMBER OF ENTRIES", str(len(rows)),
                "ITEM: BOX BOUNDS ff ff pp", "-10 10", "-10 10", "-0.5 0.5",
                "ITEM: ENTRIES index c_1[1] c_1[2] c_2[1] c_2[2]"]
        out += [f"{k + 1} {a} {b} {dist:.17g} {force:.17g}" for k, (a, b, dist, force) in enumerate(rows)]
    path.write_text("\n".join(out) + "\n")


def test_second_opinion_reads_a_lammps_pair_local_dump(tmp_path):
    p = _disk_among_three_of_sizes()
    cert = certify(p)
    assert cert.verdict == "jammed" and cert.n_contacts == 3
    r = p.semiaxes[:, 0]
    touching = [(1, b + 1, r[0] + r[b], 2.5) for b in (1, 2, 3)]  # atom IDs from 1
    extra = (3, 4, float(np.linalg.norm(p.centers[2] - p.centers[3])), 0.1)  # two frozen disks apart
    path = tmp_path / "forces.local"
    # frame 0: every contact and one extra pair; frame 1 (the last): one contact missing
    _lammps_local(path, [(0, touching + [extra]), (100, touching[:2])])
    first = second_opinion(p, read_forces(path, columns=COLS, frame=0), cert)
    assert first.n_matched == 3 and not first.missing
    assert first.cosine == pytest.approx(1.0, abs=1e-12) and first.residual < 1e-12
    assert [e["pair"][:2] for e in first.extra] == [[2, 3]] and first.extra[0]["rattler_or_frozen"]
    assert first.extra[0]["zeta"] > 0.1
    # equal Euclidean forces read as PW forces are out of balance for unequal sizes
    wrong = second_opinion(p, read_forces(path, columns=COLS, frame=0, scaling="pw"), cert)
    assert wrong.residual > 1e-2
    last = second_opinion(p, read_forces(path, columns=COLS), cert)
    assert last.n_matched == 2 and [m["pair"][:2] for m in last.missing] == [[0, 3]]
    assert last.residual > 1e-2
    assert "missing:" in last.report() and "1 pair(s)" in last.report()


def test_force_normal_is_the_textbook_balance(tmp_path):
    """Three normal forces at 120° balance iff they are equal, whatever the disks' sizes: the
    exported Euclidean normal forces are (1, 1, 1), the PW forces are not."""
    p = _disk_among_three_of_sizes()
    cert = certify(p)
    path = tmp_path / "c.csv"
    export(p, cert, path)
    rows = _read_csv(path)
    assert np.allclose([float(r["force_normal"]) for r in rows], 1.0, rtol=1e-12)
    assert np.ptp([float(r["force"]) for r in rows]) > 0.1


def test_lammps_dump_errors_name_the_line(tmp_path):
    path = tmp_path / "bad.local"
    _lammps_local(path, [(0, [(1, 2, 2.0, 1.0)])])
    with pytest.raises(InvalidPackingError, match=r"no column for i .*header: index c_1\[1\]"):
        read_forces(path)
    # c_2[1] is the distance here (pair/local dist force): compute columns are never guessed
    with pytest.raises(InvalidPackingError, match="no column for f"):
        read_forces(path, columns={"i": "c_1[1]", "j": "c_1[2]"})
    named = tmp_path / "named.local"
    named.write_text(path.read_text().replace("index c_1[1] c_1[2] c_2[1] c_2[2]",
                                              "index patom1 patom2 dist force"))
    got = read_forces(named)
    assert got.i.tolist() == [0] and got.j.tolist() == [1] and got.f.tolist() == [1.0]
    text = path.read_text().replace("1 1 2 2 1", "1 1 x 2 1")
    path.write_text(text)
    with pytest.raises(InvalidPackingError, match=r"bad.local:10: 'x' is not a particle ID"):
        read_forces(path, columns=COLS)


def test_cli_export_and_second_opinion(tmp_path, capsys):
    p = scene("fig5")
    save_packing(p, tmp_path / "p.json")
    assert main(["certify", str(tmp_path / "p.json"), "-o", str(tmp_path / "c.json")]) == 0
    outs = [str(tmp_path / n) for n in ("a.contacts.csv", "a.npz", "a.vtp")]
    args = ["export", str(tmp_path / "p.json"), "--certificate", str(tmp_path / "c.json")]
    assert main(args + sum((["-o", o] for o in outs), [])) == 0
    assert all((tmp_path / n).exists() for n in ("a.contacts.csv", "a.npz", "a.vtp"))
    capsys.readouterr()
    assert main(["second-opinion", str(tmp_path / "p.json"), outs[0], "--certificate",
                 str(tmp_path / "c.json"), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["n_matched"] == 3 and report["cosine"] == pytest.approx(1.0, abs=1e-12)
    assert main(args + ["-o", str(tmp_path / "a.txt")]) == 2
    assert "the format comes from the extension" in capsys.readouterr().err
    assert main(["second-opinion", str(tmp_path / "p.json"), outs[0], "--columns", "i"]) == 2
    assert "--columns: must be i=NAME,j=NAME,f=NAME" in capsys.readouterr().err
    other = scene("disk_among_three")
    save_packing(other, tmp_path / "q.json")
    assert main(["export", str(tmp_path / "q.json"), "--certificate", str(tmp_path / "c.json"),
                 "-o", str(tmp_path / "q.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another packing" in err[0] and not (tmp_path / "q.csv").exists()


def test_second_opinion_csv_images_reversed_pairs_and_duplicates(tmp_path, certified):
    """A CSV in another order: pairs seen from j (image negated), the image as one cell,
    one pair listed twice (averaged), and no image at all (matched by pair)."""
    p, cert = certified["periodic_rectangular_lattice"]
    f = [float(x) for x in cert.self_stress]
    lines = ["j,i,image,f"]  # the columns in another order too
    for (i, j, img), x in zip(cert.contacts, f, strict=True):
        lines.append(f'{i},{j},"{[-v for v in img]}",{x!r}')  # (j, i, -n) is the same contact
    i0, j0, img0 = cert.contacts[0]
    lines.append(f'{i0},{j0},"{[-v for v in img0]}",{f[0]!r}')
    path = tmp_path / "f.csv"
    path.write_text("\n".join(lines) + "\n")
    r = second_opinion(p, read_forces(path), cert)
    assert r.n_matched == cert.n_contacts and r.duplicates == 1 and not r.extra and not r.missing
    assert r.cosine == pytest.approx(1.0, abs=1e-12)
    bare = tmp_path / "g.csv"
    bare.write_text("i,j,force\n" + "".join(f"{c[1]},{c[0]},{x!r}\n" for c, x in zip(cert.contacts, f,
                                                                                      strict=True)))
    r = second_opinion(p, read_forces(bare), cert)
    assert r.n_matched == cert.n_contacts and r.cosine == pytest.approx(1.0, abs=1e-12)


def test_second_opinion_refuses_ambiguous_and_foreign_lists(tmp_path, certified):
    p, cert = certified["fig5"]
    path = tmp_path / "f.csv"
    path.write_text("i,j,f\n0,1,1.0\n0,9,1.0\n")
    with pytest.raises(InvalidPackingError, match=r"f.csv:3: j = 9 is beyond the packing's 4"):
        second_opinion(p, read_forces(path), cert)
    path.write_text("i,j,f\n0,1,\n")
    with pytest.raises(InvalidPackingError, match=r"f.csv:2: empty force"):
        read_forces(path)


LAMMPS_DATA = Path(__file__).parent / "data" / "lammps-pair-local"


def test_second_opinion_on_forces_lammps_wrote():
    """tests/data/lammps-pair-local/forces.local was written by LAMMPS itself (20250722, the
    input script beside it): harmonic contacts overlapping by 1e-6 of their size, the mobile
    disk relaxed by CG, then compute pair/local.  Its pairs come as (4, 1), (3, 1): seen from j."""
    p = _disk_among_three_of_sizes()
    cert = certify(p)
    other = read_forces(LAMMPS_DATA / "forces.local", columns=COLS)
    assert sorted(zip(other.i.tolist(), other.j.tolist())) == [(0, 1), (2, 0), (3, 0)]
    r = second_opinion(p, other, cert)
    assert r.n_matched == 3 and not r.missing and not r.extra
    # LAMMPS balanced its (shifted by ~1e-6) geometry: agreement to that order, not to rounding
    assert r.residual < 1e-5 and r.distance < 1e-5 and r.cosine == pytest.approx(1.0, abs=1e-9)
    assert second_opinion(p, read_forces(LAMMPS_DATA / "forces.local", columns=COLS, scaling="pw"),
                          cert).residual > 1e-2


def test_lammps_run_reproduces_the_stored_dump(tmp_path, monkeypatch):
    """When the lammps package runs here, the stored dump is what it writes (so the data file
    stays honest); skipped without it."""
    lammps = pytest.importorskip("lammps")
    try:
        lmp = lammps.lammps(cmdargs=["-log", "none", "-screen", "none"])
    except OSError as exc:  # the wheel needs an MPI library
        pytest.skip(f"lammps does not load: {exc}")
    monkeypatch.chdir(tmp_path)
    lmp.file(str(LAMMPS_DATA / "in.disk_among_three"))
    lmp.close()
    new, old = read_forces(tmp_path / "forces.local", columns=COLS), read_forces(
        LAMMPS_DATA / "forces.local", columns=COLS)
    assert new.i.tolist() == old.i.tolist() and new.j.tolist() == old.j.tolist()
    assert np.allclose(new.f, old.f, rtol=1e-6)
