"""Other tools' formats (jamcert.io.formats): GSD, LAMMPS data and dump, extended XYZ and
packing-generation, and `jamcert convert`.

The files that test the conventions are built independently of jamcert's writers: with
``gsd.hoomd`` (HOOMD's own writer) for GSD, ``ase.io`` for extended XYZ, and by hand from
the LAMMPS manual's layouts (read_data, dump) for LAMMPS.  Round trips through jamcert's
writers come on top.  Orientations are generic (a 180° turn is a symmetry of every
ellipsoid, so identity orientations would hide a swapped quaternion order).
"""

import json
import os
import warnings

import numpy as np
import pytest

from jamcert import certify
from jamcert.cli import main
from jamcert.errors import InputWarning, InvalidPackingError, MissingExtraError
from jamcert.io import FORMATS, format_of, read_packing, write_packing
from jamcert.io.packing_generation import diameter_scale
from jamcert.packing import Packing, quaternion_to_matrix
from jamcert.scenes import scene

gsd_hoomd = pytest.importorskip("gsd.hoomd")
ase_io = pytest.importorskip("ase.io")
import ase  # noqa: E402 - after importorskip
from ase.constraints import FixAtoms  # noqa: E402

DATA = os.path.join(os.path.dirname(__file__), "data", "packing-generation-500")


# ──── packings ────────────────────────────────────────────────────────────────

def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = np.moveaxis(b, -1, 0)
    return np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], axis=-1)


def _rotated(p, seed=5):
    """A rigid rotation of a non-periodic packing by a generic angle (its verdict is the same)."""
    rng = np.random.default_rng(seed)
    if p.dim == 2:
        a = rng.uniform(0.3, 1.2)
        R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
        return p.replace(centers=p.centers @ R.T, orientations=p.orientations + a, contacts=None)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    R = quaternion_to_matrix(q[None])[0]
    return p.replace(centers=p.centers @ R.T, orientations=_quat_mul(q, p.orientations), contacts=None)


def _triclinic_3d():
    """Ellipsoids with generic orientations in a triclinic box of HOOMD/LAMMPS form."""
    rng = np.random.default_rng(11)
    q = rng.normal(size=(5, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    box = np.array([[9.0, 0.0, 0.0], [1.25, 8.5, 0.0], [-0.75, 2.0, 10.0]])
    frac = rng.uniform(0, 1, (5, 3))
    return Packing(3, frac @ box, rng.uniform(0.4, 1.0, (5, 3)), q, box=box,
                   frozen=[True, False, False, True, False])


def _triclinic_2d():
    rng = np.random.default_rng(12)
    box = np.array([[9.0, 0.0], [2.5, 8.0]])
    return Packing(2, rng.uniform(0, 1, (4, 2)) @ box, rng.uniform(0.4, 1.0, (4, 2)),
                   rng.uniform(-3, 3, 4), box=box, frozen=[False, True, False, False])


def _same_geometry(p, q, *, up_to_translation=False):
    """p and q hold the same particles (orientations compared as rotations)."""
    assert (q.dim, q.n, q.periodic) == (p.dim, p.n, p.periodic)
    shift = (q.centers - p.centers).mean(axis=0) if up_to_translation else 0.0
    np.testing.assert_allclose(q.centers - shift, p.centers, rtol=0, atol=1e-13)
    np.testing.assert_allclose(q.semiaxes, p.semiaxes, rtol=1e-15)
    np.testing.assert_allclose(q.rotations, p.rotations, rtol=0, atol=1e-14)
    assert q.frozen.tolist() == p.frozen.tolist()
    if p.periodic:
        np.testing.assert_allclose(q.box, p.box, rtol=1e-15, atol=1e-15)


NON_NATIVE = ("gsd", "lammps-data", "lammps-dump", "extxyz")


# ──── round trips through jamcert's writers ───────────────────────────────────

@pytest.mark.parametrize("fmt", NON_NATIVE)
@pytest.mark.parametrize("make", [_triclinic_3d, _triclinic_2d,
                                  lambda: _rotated(scene("ellipsoid_among_six")),
                                  lambda: _rotated(scene("ellipse_among_four"))],
                         ids=["triclinic3d", "triclinic2d", "ellipsoids", "ellipses"])
def test_round_trip(tmp_path, fmt, make):
    p = make()
    path = tmp_path / f"p{FORMATS[fmt].extensions[0]}"
    write_packing(p, path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)  # the 2D guess of a dump
        q = read_packing(path).packing
    _same_geometry(p, q, up_to_translation=fmt == "gsd" and not p.periodic)


def test_packing_generation_round_trip_and_real_file(tmp_path):
    real = read_packing(DATA)  # a folder holding packing.xyzd
    p = real.packing
    assert p.n == 500 and p.dim == 3 and p.periodic
    # the box from generation.conf, the diameters (all 1.0 stored) times the packing.nfo scale
    np.testing.assert_array_equal(np.diag(p.box), [7.4232864176894235] * 3)
    scale = ((1 - 0.360867634732621) / (1 - 0.359999999999953)) ** (1 / 3)
    np.testing.assert_allclose(p.semiaxes, 0.5 * scale, rtol=1e-15)
    write_packing(p, tmp_path / "packing.xyzd")
    assert diameter_scale(tmp_path / "packing.nfo") == 1.0
    q = read_packing(tmp_path / "packing.xyzd").packing
    _same_geometry(p, q)
    with pytest.raises(InvalidPackingError, match="spheres"):
        write_packing(_triclinic_3d().replace(box=np.diag([9.0, 9.0, 9.0])), tmp_path / "e.xyzd")
    with pytest.raises(InvalidPackingError, match=r"diag\(Lx, Ly, Lz\)"):
        write_packing(p.replace(box=p.box + np.triu(np.ones((3, 3)), 1)), tmp_path / "t.xyzd")


@pytest.mark.parametrize("fmt", ["gsd", "lammps-data", "lammps-dump"])
def test_a_box_the_format_cannot_hold_is_refused(tmp_path, fmt):
    p = _triclinic_3d()
    skew = p.box.copy()
    skew[0, 1] = 0.5  # a lattice vector a with a y component: no HOOMD/LAMMPS box
    with pytest.raises(InvalidPackingError, match=r"box\[0\]\[1\] = 0.5"):
        write_packing(p.replace(box=skew), tmp_path / f"p{FORMATS[fmt].extensions[0]}")
    assert not os.listdir(tmp_path)  # nothing written, not even a temporary file


def test_contacts_not_written_are_announced(tmp_path):
    with pytest.warns(InputWarning, match="contacts are not written"):
        write_packing(scene("fig5"), tmp_path / "p.gsd")


# ──── GSD files made by gsd.hoomd ─────────────────────────────────────────────

def _hoomd_frame(p, box6, shapes=None):
    f = gsd_hoomd.Frame()
    f.configuration.box = box6
    f.particles.N = p.n
    pos = np.zeros((p.n, 3))
    pos[:, :p.dim] = p.centers
    f.particles.position = pos
    if p.dim == 3:
        f.particles.orientation = p.orientations
    else:
        t = p.orientations
        f.particles.orientation = np.column_stack([np.cos(t / 2), 0 * t, 0 * t, np.sin(t / 2)])
    f.particles.types = [f"t{k}" for k in range(p.n)]
    f.particles.typeid = np.arange(p.n)
    if shapes is None:
        shapes = [{"type": "Ellipsoid", "a": float(a[0]), "b": float(a[1]), "c": float(a[-1])}
                  for a in p.semiaxes]
    f.particles.type_shapes = shapes
    f.log["particles/jamcert/frozen"] = p.frozen.astype(np.uint8)
    if not p.periodic:
        f.log["jamcert/periodic"] = np.array([0], dtype=np.uint8)
    return f


def _write_hoomd(path, frames, precision="double"):
    with gsd_hoomd.open(str(path), mode="w", precision=precision) as t:
        for f in frames:
            t.append(f)


def test_gsd_conventions_from_gsd_hoomd(tmp_path):
    p = _triclinic_3d()
    lx, ly, lz = 9.0, 8.5, 10.0
    # HOOMD's tilts are dimensionless: b = (xy·Ly, Ly, 0), c = (xz·Lz, yz·Lz, Lz)
    box6 = [lx, ly, lz, 1.25 / ly, -0.75 / lz, 2.0 / lz]
    _write_hoomd(tmp_path / "t.gsd", [_hoomd_frame(p, box6)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InputWarning)  # gsd.hoomd rounds the box to float32
        q = read_packing(tmp_path / "t.gsd").packing
    np.testing.assert_allclose(q.box, p.box, rtol=1e-7, atol=1e-6)  # float32 box chunk
    np.testing.assert_allclose(q.centers, p.centers, rtol=0, atol=1e-14)
    np.testing.assert_allclose(q.semiaxes, p.semiaxes, rtol=1e-15)
    np.testing.assert_allclose(q.orientations, p.orientations, rtol=0, atol=1e-15)  # scalar first
    assert q.frozen.tolist() == p.frozen.tolist()


def test_gsd_2d_angle_and_spheres(tmp_path):
    p = _triclinic_2d()
    f = _hoomd_frame(p, [9.0, 8.0, 0.0, 2.5 / 8.0, 0.0, 0.0])  # Lz = 0: a 2D box
    _write_hoomd(tmp_path / "e.gsd", [f])
    q = read_packing(tmp_path / "e.gsd").packing
    assert q.dim == 2
    np.testing.assert_allclose(q.box, p.box, rtol=1e-15)
    np.testing.assert_allclose(np.cos(q.orientations - p.orientations), 1.0, rtol=0, atol=1e-14)
    disks = p.replace(semiaxes=np.full((p.n, 2), 0.7))
    f = _hoomd_frame(disks, [9.0, 8.0, 0.0, 2.5 / 8.0, 0.0, 0.0],
                     shapes=[{"type": "Sphere", "diameter": 1.4}] * p.n)
    _write_hoomd(tmp_path / "d.gsd", [f])
    np.testing.assert_array_equal(read_packing(tmp_path / "d.gsd").packing.semiaxes, 0.7)


def test_gsd_hoomd2_state_and_frames(tmp_path):
    import gsd.fl

    p = _triclinic_3d()
    # HOOMD 2 wrote the shapes as state/hpmc/… chunks, in frame 0 only (later frames inherit
    # them); gsd >= 4's Frame has no state, so this file is written with gsd's file layer
    with gsd.fl.open(str(tmp_path / "h2.gsd"), mode="w", application="HOOMD-blue v2.9.7",
                     schema="hoomd", schema_version=[1, 3]) as fl:
        for k in range(3):
            if k == 0:
                fl.write_chunk("configuration/box", np.array([9.0, 8.5, 10.0, 1.25 / 8.5, -0.075, 0.2],
                                                             dtype=np.float32))
                fl.write_chunk("particles/N", np.array([p.n], dtype=np.uint32))
                for x, v in zip("abc", (0.9, 0.6, 0.3), strict=True):
                    fl.write_chunk(f"state/hpmc/ellipsoid/{x}", np.array([v], dtype=np.float32))
                fl.write_chunk("log/particles/jamcert/frozen", p.frozen.astype(np.uint8))
                fl.write_chunk("particles/orientation", p.orientations)
            fl.write_chunk("particles/position", p.centers + 0.01 * k)
            fl.end_frame()
    with pytest.warns(InputWarning, match="3 frames; reading the last"):
        last = read_packing(tmp_path / "h2.gsd").packing
    np.testing.assert_allclose(last.centers, p.centers + 0.02, atol=1e-14)
    np.testing.assert_array_equal(last.semiaxes, np.tile(np.float32([0.9, 0.6, 0.3]), (p.n, 1)))
    np.testing.assert_allclose(last.box[1, 0], 1.25, rtol=1e-7)  # xy·Ly: a dimensionless tilt
    first = read_packing(tmp_path / "h2.gsd", frame=0).packing
    np.testing.assert_allclose(first.centers, p.centers, atol=1e-14)
    with pytest.raises(InvalidPackingError, match="--frame 3: the file has 3 frame"):
        read_packing(tmp_path / "h2.gsd", frame=3)


def test_gsd_hoomd2_2d_box_with_lz_1(tmp_path):
    import gsd.fl

    p = _triclinic_2d()
    with gsd.fl.open(str(tmp_path / "h2d.gsd"), mode="w", application="HOOMD-blue v2.9.7",
                     schema="hoomd", schema_version=[1, 3]) as fl:
        fl.write_chunk("configuration/dimensions", np.array([2], dtype=np.uint8))
        fl.write_chunk("configuration/box", np.array([9.0, 8.0, 1.0, 2.5 / 8.0, 0, 0], dtype=np.float32))
        fl.write_chunk("particles/N", np.array([p.n], dtype=np.uint32))
        fl.write_chunk("state/hpmc/sphere/radius", np.array([0.75], dtype=np.float32))
        pos = np.column_stack([p.centers, np.zeros(p.n)])
        fl.write_chunk("particles/position", pos)
        fl.end_frame()
    q = read_packing(tmp_path / "h2d.gsd").packing
    assert q.dim == 2 and np.all(q.semiaxes == 0.75)
    np.testing.assert_allclose(q.box, p.box, rtol=1e-15)
    with pytest.raises(InvalidPackingError, match="configuration/dimensions makes the file 2D, not 3D"):
        read_packing(tmp_path / "h2d.gsd", dim=3)


def test_float32_gsd_warns_and_snap_recovers_the_verdict(tmp_path):
    p = _rotated(scene("ellipse_among_four"))
    lo = p.centers.min(axis=0) - 8
    size = p.centers.max(axis=0) - p.centers.min(axis=0) + 16
    f = _hoomd_frame(p.replace(centers=p.centers - lo - size / 2), [size[0], size[1], 0.0, 0, 0, 0])
    _write_hoomd(tmp_path / "single.gsd", [f], precision="single")  # HOOMD < 7's default
    with pytest.warns(InputWarning, match=r"particles/position.*float32.*--snap"):
        q = read_packing(tmp_path / "single.gsd").packing
    from jamcert.snap import snap_to_contact

    assert certify(snap_to_contact(q).packing).verdict == certify(p).verdict == "jammed"


# ──── LAMMPS files written from the manual's layouts ──────────────────────────

def _g(x):
    return repr(float(x))


def _lammps_data_by_hand(p, style):
    """A data file in the read_data layout: diameters, quaternion (w, i, j, k), tilts as lengths."""
    pos = np.zeros((p.n, 3))
    pos[:, :p.dim] = p.centers
    if p.dim == 3:
        box, quat, shape = p.box, p.orientations, 2 * p.semiaxes
    else:
        box = np.eye(3)
        box[:2, :2] = p.box
        t = p.orientations
        quat = np.column_stack([np.cos(t / 2), 0 * t, 0 * t, np.sin(t / 2)])
        shape = np.column_stack([2 * p.semiaxes, 2 * p.semiaxes.min(axis=1)])
    lines = ["LAMMPS data file via write_data, version 2 Aug 2023, timestep = 0, units = lj", "",
             f"{p.n} atoms", "2 atom types", *([f"{p.n} ellipsoids"] if style == "ellipsoid" else []), "",
             f"0 {_g(box[0, 0])} xlo xhi", f"0 {_g(box[1, 1])} ylo yhi",
             f"-0.5 {_g(box[2, 2] - 0.5)} zlo zhi",
             f"{_g(box[1, 0])} {_g(box[2, 0])} {_g(box[2, 1])} xy xz yz", "",
             "Atom Type Labels", "", "1 big", "2 frozen", "", "Masses", "", "1 1", "2 1", "",
             f"Atoms # {style}", ""]
    order = np.random.default_rng(0).permutation(p.n)  # rows in any order; IDs decide
    for k in order:
        size = _g(shape[k, 0]) if style == "sphere" else "1"
        lines.append(f"{k + 1} {2 if p.frozen[k] else 1} {size} 1 {_g(pos[k, 0])} {_g(pos[k, 1])} "
                     f"{_g(pos[k, 2] - (0.5 if p.dim == 3 else 0))} 0 0 0")
    lines += ["", "Velocities", ""] + [f"{k + 1} 0 0 0 0 0 0" for k in range(p.n)]
    if style == "ellipsoid":
        lines += ["", "Ellipsoids", ""]
        lines += [f"{k + 1} " + " ".join(_g(v) for v in (*shape[k], *quat[k])) for k in order]
    return "\n".join(lines) + "\n"


def test_lammps_data_conventions_by_hand(tmp_path):
    p = _triclinic_3d()
    (tmp_path / "e.data").write_text(_lammps_data_by_hand(p, "ellipsoid"))
    q = read_packing(tmp_path / "e.data").packing
    shift = np.array([0, 0, -0.5])
    _same_geometry(p.replace(centers=p.centers + shift), q)
    spheres = p.replace(semiaxes=np.full((p.n, 3), 0.45))
    (tmp_path / "s.data").write_text(_lammps_data_by_hand(spheres, "sphere"))
    np.testing.assert_array_equal(read_packing(tmp_path / "s.data").packing.semiaxes, 0.45)


def test_lammps_data_2d_is_guessed_with_a_warning_or_given(tmp_path):
    p = _triclinic_2d()
    (tmp_path / "e.data").write_text(_lammps_data_by_hand(p, "ellipsoid"))
    with pytest.warns(InputWarning, match="read as a 2D packing"):
        q = read_packing(tmp_path / "e.data").packing
    np.testing.assert_allclose(q.rotations, p.rotations, atol=1e-14)
    assert read_packing(tmp_path / "e.data", dim=3).packing.dim == 3


def _dump_by_hand(p, columns, flags="pp pp pp"):
    """A ``dump custom`` frame: the triclinic BOX BOUNDS as bounding box, the manual's formula."""
    lo = np.array([-1.0, 0.5, 2.0])
    (lx, _, _), (xy, ly, _), (xz, yz, lz) = p.box
    xlo_b = lo[0] + min(0.0, xy, xz, xy + xz)
    xhi_b = lo[0] + lx + max(0.0, xy, xz, xy + xz)
    ylo_b, yhi_b = lo[1] + min(0.0, yz), lo[1] + ly + max(0.0, yz)
    cart = p.centers + lo
    frac = np.linalg.solve(p.box.T, p.centers.T).T
    values = {"id": np.arange(1, p.n + 1)[:, None], "type": 1 + p.frozen[:, None].astype(int),
              "x": cart, "xs": frac, "quatw": p.orientations, "shapex": 2 * p.semiaxes,
              "i_frozen": p.frozen[:, None].astype(int)}
    names = {"x": "x y z", "xs": "xs ys zs", "quatw": "quatw quati quatj quatk",
             "shapex": "shapex shapey shapez"}
    table = np.hstack([values[c] for c in columns])
    order = np.random.default_rng(1).permutation(p.n)
    lines = ["ITEM: TIMESTEP", "1000", "ITEM: NUMBER OF ATOMS", str(p.n),
             f"ITEM: BOX BOUNDS xy xz yz {flags}", f"{_g(xlo_b)} {_g(xhi_b)} {_g(xy)}",
             f"{_g(ylo_b)} {_g(yhi_b)} {_g(xz)}", f"{_g(lo[2])} {_g(lo[2] + lz)} {_g(yz)}",
             "ITEM: ATOMS " + " ".join(names.get(c, c) for c in columns)]
    lines += [" ".join(_g(v) if not float(v).is_integer() else str(int(v)) for v in table[k]) for k in order]
    return lines, lo


@pytest.mark.parametrize("position", ["x", "xs"])
def test_lammps_dump_conventions_by_hand(tmp_path, position):
    p = _triclinic_3d()
    lines, lo = _dump_by_hand(p, ["id", "type", position, "quatw", "shapex", "i_frozen"])
    (tmp_path / "t.dump").write_text("\n".join(lines + lines) + "\n")  # two frames
    q = read_packing(tmp_path / "t.dump", frame=1).packing
    _same_geometry(p.replace(centers=p.centers + lo), q)


def test_lammps_dump_non_periodic_and_mixed(tmp_path):
    p = _triclinic_3d()
    lines, _ = _dump_by_hand(p, ["id", "x", "quatw", "shapex"], flags="ff ff ff")
    (tmp_path / "f.dump").write_text("\n".join(lines) + "\n")
    assert not read_packing(tmp_path / "f.dump").packing.periodic
    lines, _ = _dump_by_hand(p, ["id", "x", "quatw", "shapex"], flags="pp pp ff")
    (tmp_path / "m.dump").write_text("\n".join(lines) + "\n")
    with pytest.raises(InvalidPackingError, match="periodic in some directions only"):
        read_packing(tmp_path / "m.dump")


# ──── extended XYZ made by ase ────────────────────────────────────────────────

def _ase_atoms(p):
    pos = np.zeros((p.n, 3))
    pos[:, :p.dim] = p.centers
    cell = np.eye(3) * 10
    if p.periodic:
        cell[:p.dim, :p.dim] = p.box
    a = ase.Atoms("X" * p.n, positions=pos, cell=cell, pbc=[p.periodic] * p.dim + [False] * (3 - p.dim))
    q = p.orientations if p.dim == 3 else np.column_stack(
        [np.cos(p.orientations / 2), 0 * p.orientations, 0 * p.orientations, np.sin(p.orientations / 2)])
    sa = np.column_stack([p.semiaxes, p.semiaxes.min(axis=1)]) if p.dim == 2 else p.semiaxes
    a.new_array("aspherical_shape", sa)
    a.new_array("orientation", q[:, [1, 2, 3, 0]])  # OVITO: (x, y, z, w)
    a.set_constraint(FixAtoms(indices=np.flatnonzero(p.frozen)))
    if p.dim == 2:
        a.info["dimension"] = 2
    return a


@pytest.mark.parametrize("make", [_triclinic_3d, _triclinic_2d], ids=["3d", "2d"])
def test_extxyz_conventions_from_ase(tmp_path, make):
    p = make()
    ase_io.write(tmp_path / "a.xyz", _ase_atoms(p), format="extxyz")
    q = read_packing(tmp_path / "a.xyz").packing
    assert q.frozen.tolist() == p.frozen.tolist() and q.periodic
    # ase prints 8 decimals: the file's resolution
    np.testing.assert_allclose(q.centers, p.centers, rtol=0, atol=1e-8)
    np.testing.assert_allclose(q.rotations, p.rotations, rtol=0, atol=1e-7)
    np.testing.assert_allclose(q.semiaxes, p.semiaxes, rtol=0, atol=1e-8)
    np.testing.assert_allclose(q.box, p.box, rtol=1e-15)
    # and jamcert's writer is read by ase as the same atoms, at full precision
    write_packing(p, tmp_path / "j.xyz")
    b = ase_io.read(tmp_path / "j.xyz", format="extxyz")
    q = p.orientations if p.dim == 3 else np.column_stack(
        [np.cos(p.orientations / 2), 0 * p.orientations, 0 * p.orientations, np.sin(p.orientations / 2)])
    np.testing.assert_allclose(b.arrays["orientation"], q[:, [1, 2, 3, 0]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(b.arrays["aspherical_shape"][:, :p.dim], p.semiaxes, rtol=1e-15)
    np.testing.assert_allclose(b.positions[:, :p.dim], p.centers, rtol=0, atol=1e-14)
    assert [bool(v) for v in b.pbc[:p.dim]] == [True] * p.dim


# ──── the same verdict in every format ────────────────────────────────────────

def _independent_file(p, fmt, path):
    """``p`` written by the format's own package (gsd.hoomd, ase) or from the manual's layout."""
    if fmt == "gsd":
        if p.periodic:
            box6 = [p.box[0, 0], p.box[1, 1], 0.0 if p.dim == 2 else p.box[2, 2], 0, 0, 0]
            f = _hoomd_frame(p, box6)
        else:
            f = _hoomd_frame(p, [100.0, 100.0, 0.0 if p.dim == 2 else 100.0, 0, 0, 0])
        _write_hoomd(path, [f])
    elif fmt == "extxyz":
        ase_io.write(path, _ase_atoms(p), format="extxyz")
    elif fmt == "lammps-data":
        text = _lammps_data_by_hand(p.replace(box=p.box if p.periodic else np.diag([100.0] * p.dim)),
                                    "ellipsoid")
        flags = "p p p" if p.periodic else "f f f"
        path.write_text(text.replace("units = lj", f"units = lj, boundary {flags}", 1)
                        .replace("LAMMPS data file", f"dimension {p.dim}, LAMMPS data file", 1))


SCENES = ["ellipsoid_among_six", "ellipse_among_four", "periodic_rectangular_lattice"]


@pytest.mark.parametrize("name", SCENES)
def test_every_format_certifies_to_the_native_verdict(tmp_path, name):
    """jamcert's writers (17 digits) on the scene turned by a generic rotation, and the
    formats' own packages on the scene itself (ase prints 8 decimals, which these scenes'
    coordinates survive exactly)."""
    base = scene(name)
    p = base if base.periodic else _rotated(base)
    write_packing(p, tmp_path / "p.json")
    native = certify(read_packing(tmp_path / "p.json").packing).verdict
    assert native == certify(base).verdict
    verdicts = {}
    for fmt in NON_NATIVE:
        path = tmp_path / f"p{FORMATS[fmt].extensions[0]}"
        write_packing(p, path, fmt)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InputWarning)  # the 2D guess of a dump
            verdicts[f"jamcert {fmt}"] = certify(read_packing(path).packing).verdict
    for fmt in ("gsd", "extxyz", "lammps-data"):
        path = tmp_path / f"i{FORMATS[fmt].extensions[0]}"
        _independent_file(base.replace(contacts=None), fmt, path)
        verdicts[f"own {fmt}"] = certify(read_packing(path).packing).verdict
    assert set(verdicts.values()) == {native}, verdicts


# ──── malformed files ─────────────────────────────────────────────────────────

def _data_lines(tmp_path):
    text = _lammps_data_by_hand(_triclinic_3d(), "ellipsoid")
    return text.splitlines()


@pytest.mark.parametrize("edit, needle", [
    (lambda L: [x for x in L if not x.startswith("Ellipsoids")], "missing section 'Ellipsoids'"),
    (lambda L: [x for x in L if "xlo xhi" not in x], "missing header line '… xlo xhi'"),
    (lambda L: [x.replace(" 0 0 0", " 0 0") if x.startswith("3 ") and x.count(" ") > 8 else x for x in L],
     r":\d+: Atoms: 9 columns"),
    (lambda L: [x.replace(x.split()[4], "1.5x", 1) if x.startswith("2 ") and x.count(" ") == 9 else x
                for x in L], r":\d+: Atoms column 5: '1.5x' is not a number"),
    (lambda L: [x.replace("5 atoms", "6 atoms") for x in L], "section 'Atoms' has 5 rows, the header says 6"),
    (lambda L: [x.replace("# ellipsoid", "# atomic") for x in L], "Atoms # atomic"),
])
def test_malformed_lammps_data_names_the_line_or_field(tmp_path, edit, needle):
    (tmp_path / "bad.data").write_text("\n".join(edit(_data_lines(tmp_path))) + "\n")
    with pytest.raises(InvalidPackingError, match=needle):
        read_packing(tmp_path / "bad.data")


def test_malformed_lammps_dump_names_the_line_or_column(tmp_path):
    p = _triclinic_3d()
    lines, _ = _dump_by_hand(p, ["id", "x", "quatw", "shapex"])
    bad = lines[:-1] + [lines[-1] + " 7"]
    (tmp_path / "a.dump").write_text("\n".join(bad) + "\n")
    with pytest.raises(InvalidPackingError, match=rf"a.dump:{len(lines)}: 12 columns, ITEM: ATOMS names 11"):
        read_packing(tmp_path / "a.dump")
    bad = lines[:-1] + [lines[-1].replace(lines[-1].split()[2], "nope", 1)]
    (tmp_path / "b.dump").write_text("\n".join(bad) + "\n")
    with pytest.raises(InvalidPackingError,
                       match=rf"b.dump:{len(lines)}: column 'y': 'nope' is not a number"):
        read_packing(tmp_path / "b.dump")
    lines, _ = _dump_by_hand(p, ["id", "x", "quatw"])
    (tmp_path / "c.dump").write_text("\n".join(lines) + "\n")
    with pytest.raises(InvalidPackingError, match="no particle sizes"):
        read_packing(tmp_path / "c.dump")


def test_malformed_gsd_and_extxyz(tmp_path):
    p = _triclinic_3d()
    f = _hoomd_frame(p, [9.0, 8.5, 10.0, 0, 0, 0],
                     shapes=[{"type": "ConvexPolyhedron", "vertices": []}] * p.n)
    _write_hoomd(tmp_path / "poly.gsd", [f])
    with pytest.raises(InvalidPackingError, match="type 't0' is 'ConvexPolyhedron'"):
        read_packing(tmp_path / "poly.gsd")
    (tmp_path / "junk.gsd").write_bytes(b"not a gsd file at all")
    with pytest.raises(InvalidPackingError, match="not a readable GSD file"):
        read_packing(tmp_path / "junk.gsd")
    (tmp_path / "bad.xyz").write_text("2\nProperties=species:S:1:pos:R:3\nX 0 0 0\nX 1 1\n")
    with pytest.raises(InvalidPackingError, match="not a readable extended XYZ file"):
        read_packing(tmp_path / "bad.xyz")
    (tmp_path / "nosize.xyz").write_text("1\nProperties=species:S:1:pos:R:3\nX 0 0 0\n")
    with pytest.raises(InvalidPackingError, match="no particle sizes"):
        read_packing(tmp_path / "nosize.xyz")


def test_2d_particle_tilted_out_of_plane_is_refused(tmp_path):
    p = _triclinic_2d()
    f = _hoomd_frame(p, [9.0, 8.0, 0.0, 2.5 / 8.0, 0.0, 0.0])
    f.particles.orientation[2] = [0.8, 0.6, 0.0, 0.0]
    _write_hoomd(tmp_path / "tilt.gsd", [f])
    with pytest.raises(InvalidPackingError,
                       match=r"particles/orientation\[2\]: a 2D particle must rotate about z"):
        read_packing(tmp_path / "tilt.gsd")


# ──── choice of format, missing extras, the command line ──────────────────────

def test_format_choice():
    assert format_of("a/b.GSD").name == "gsd" and format_of("x.lammpstrj").name == "lammps-dump"
    assert format_of("x.txt", "extxyz").name == "extxyz"
    assert format_of(DATA).name == "xyzd"
    with pytest.raises(InvalidPackingError, match="the format comes from the extension"):
        format_of("x.txt")
    with pytest.raises(InvalidPackingError, match="unknown format 'pdb'"):
        format_of("x.json", "pdb")


def test_missing_extra_is_one_line_naming_pip(tmp_path, monkeypatch, capsys):
    import sys

    for name in ("gsd", "gsd.hoomd", "gsd.fl"):
        monkeypatch.setitem(sys.modules, name, None)  # what an environment without gsd gives
    (tmp_path / "x.gsd").write_bytes(b"")
    with pytest.raises(MissingExtraError, match=r"pip install 'jamcert\[gsd\]'"):
        read_packing(tmp_path / "x.gsd")
    assert main(["convert", str(tmp_path / "x.gsd"), str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["jamcert: error: reading GSD files needs the optional package 'gsd': "
                   "pip install 'jamcert[gsd]'"]


def test_convert_and_certify_on_the_command_line(tmp_path, capsys):
    p = _rotated(scene("ellipsoid_among_six"))
    write_packing(p, tmp_path / "p.json")
    assert main(["convert", str(tmp_path / "p.json"), str(tmp_path / "p.gsd")]) == 0
    gsd, txt, q_json = (str(tmp_path / f) for f in ("p.gsd", "q.txt", "q.json"))
    assert main(["convert", gsd, txt, "--format-out", "lammps-data"]) == 0
    assert main(["convert", txt, q_json, "--format-in", "lammps-data"]) == 0
    out = capsys.readouterr().out
    assert "p.gsd (gsd frame 0) -> " in out and "7 particles, 3D, no box, 6 frozen" in out
    back = read_packing(tmp_path / "q.json")
    _same_geometry(p, back.packing, up_to_translation=True)
    assert back.metadata["source"]["format"] == "lammps-data"
    assert main(["certify", str(tmp_path / "q.txt"), "--format", "lammps-data", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["verdict"] == "jammed"
    # exit 2, one line, nothing written: unknown output extension, missing input, bad frame
    for argv, needle in [
        (["convert", str(tmp_path / "p.json"), str(tmp_path / "o.pdb")],
         "OUT: the format comes from the extension"),
        (["convert", str(tmp_path / "none.gsd"), str(tmp_path / "o.json")], "none.gsd: no such file"),
        (["convert", str(tmp_path / "p.gsd"), str(tmp_path / "o.json"), "--frame", "4"], "--frame 4"),
        (["certify", "--scene", "fig5", "--frame", "1"], "--frame: reads a FILE"),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], (argv, err)
    assert not (tmp_path / "o.json").exists() and not (tmp_path / "o.pdb").exists()
