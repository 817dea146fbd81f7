"""LAMMPS data files (``read_data``/``write_data``) and text dump files (``dump custom``).

Conventions of the LAMMPS manual (docs/formats.md):

* ``atom_style ellipsoid``: the Atoms section is ``atom-ID atom-type ellipsoidflag density
  x y z``; the Ellipsoids section is ``atom-ID shapex shapey shapez quatw quati quatj quatk``,
  shape as **diameters** (twice the semiaxes) and the quaternion scalar first.
* ``atom_style sphere``: ``atom-ID atom-type diameter density x y z``.
* Either may end with three image flags.  The box is ``xlo xhi``, ``ylo yhi``, ``zlo zhi``
  and ``xy xz yz`` tilts that are *lengths*: a = (xhi − xlo, 0, 0), b = (xy, yhi − ylo, 0),
  c = (xz, yz, zhi − zlo).
* A dump's ``ITEM: ATOMS`` line names its columns: ``x y z`` (or scaled ``xs``, unwrapped
  ``xu``, ``xsu``), ``quatw quati quatj quatk``, ``shapex shapey shapez`` (diameters) or
  ``diameter``/``radius``.  ``ITEM: BOX BOUNDS xy xz yz`` gives the *bounding box* of a
  triclinic cell, xlo_bound = xlo + min(0, xy, xz, xy + xz) and so on, which the reader
  undoes.  The two-letter flags (pp, ff, …) say which directions are periodic.

A data file does not say whether the box is periodic, nor the dimension, nor which atoms
are frozen: jamcert writes ``boundary p p p``/``f f f`` and ``dimension 2`` into the
title line (LAMMPS ignores it) and a type labelled ``frozen`` (the ``Atom Type Labels``
section); the reader takes them from there, and otherwise uses LAMMPS' defaults
(periodic, no frozen atoms) and `infer_dim`.  A dump gives frozen atoms as an ``i_frozen``
column (``fix property/atom i_frozen``).  May import: errors, tolerances, packing, io.
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..errors import InvalidPackingError
from ..packing import Packing
from .atomic import atomic_write
from .conventions import (
    angles_to_quaternions,
    enclosing_box,
    infer_dim,
    lattice_rows,
    number,
    pick_frame,
    quaternions_to_angles,
    triclinic_parameters,
)
from .native import PackingFile

__all__ = ["read_lammps_data", "read_lammps_dump", "write_lammps_data", "write_lammps_dump"]

_HEADER = {"atoms": 1, "ellipsoids": 1, "atom types": 1, "xlo xhi": 2, "ylo yhi": 2, "zlo zhi": 2,
           "xy xz yz": 3}
_STYLES = {"ellipsoid", "sphere"}


def _lines(path):
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read().splitlines()
    except OSError as exc:
        raise InvalidPackingError(f"{path}: cannot read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InvalidPackingError(f"{path}: not a text file") from None


def _is_number(word):
    try:
        float(word)
    except ValueError:
        return False
    return True


def _title_hints(title):
    """``(dim, periodic)`` from a title such as jamcert writes ("dimension 2, boundary f f f")."""
    m = re.search(r"\bdimension\s+(\d)\b", title)
    b = re.search(r"\bboundary\s+([pfsm])\s+([pfsm])\s+([pfsm])\b", title)
    return (int(m.group(1)) if m else None), (None if b is None else b.groups() == ("p", "p", "p"))


# ──── data files ──────────────────────────────────────────────────────────────

def _data_sections(path, lines):
    """``header, sections``: header keyword → numbers; section name → (style comment,
    [(line number, words)])."""
    header, sections, current = {}, {}, None
    for no, raw in enumerate(lines[1:], start=2):
        text, _, comment = raw.partition("#")
        words = text.split()
        if not words:
            continue
        if not _is_number(words[0]):  # a section keyword: every row starts with a number
            current = " ".join(words)
            if current in sections:
                raise InvalidPackingError(f"{path}:{no}: a second {current!r} section")
            sections[current] = (comment.strip(), [])
            continue
        if current is not None:
            sections[current][1].append((no, words))
            continue
        for key, count in _HEADER.items():
            kw = key.split()
            if words[count:count + len(kw)] == kw:
                if len(words) != count + len(kw):
                    raise InvalidPackingError(f"{path}:{no}: header line {raw.strip()!r} must be "
                                              f"{count} number(s) then {key!r}")
                header[key] = [number(w, f"{path}:{no}: {key}") for w in words[:count]]
                break
    return header, sections


def _rows(path, sections, name, width, count):
    """The rows of section ``name`` as floats, (count, width) (+3 image flags allowed)."""
    if name not in sections:
        raise InvalidPackingError(f"{path}: missing section {name!r}")
    rows = sections[name][1]
    if len(rows) != count:
        raise InvalidPackingError(f"{path}: section {name!r} has {len(rows)} rows, the header says "
                                  f"{count}")
    out = np.empty((count, width))
    for k, (no, words) in enumerate(rows):
        if len(words) not in (width, width + 3):
            raise InvalidPackingError(f"{path}:{no}: {name}: {len(words)} columns (expected {width}, "
                                      f"or {width + 3} with image flags)")
        out[k] = [number(w, f"{path}:{no}: {name} column {c + 1}") for c, w in enumerate(words[:width])]
    return out


def _ids(path, values, what):
    ids = values.astype(np.int64)
    if np.any(ids != values) or np.any(ids < 1):
        raise InvalidPackingError(f"{path}: {what}: atom IDs must be positive integers")
    if np.unique(ids).size != ids.size:
        raise InvalidPackingError(f"{path}: {what}: duplicate atom IDs")
    return ids


def _frozen_types(path, sections):
    """Atom types labelled ``frozen`` in the ``Atom Type Labels`` section."""
    rows = sections.get("Atom Type Labels", ("", []))[1]
    return {int(number(w[0], f"{path}:{no}: Atom Type Labels")) for no, w in rows
            if len(w) >= 2 and w[1].lower() == "frozen"}


def read_lammps_data(path, *, frame=None, dim=None) -> PackingFile:
    """Read a LAMMPS data file of ``atom_style ellipsoid`` or ``sphere`` (module docstring).

    Raises
    ------
    InvalidPackingError
        A missing header line or section, a row with the wrong number of columns or a word
        that is not a number (the message names the line), an ellipsoid-style atom without
        a shape (ellipsoidflag 0), an unsupported atom style.
    """
    path = os.fspath(path)
    if frame not in (None, 0, -1):
        raise InvalidPackingError(f"{path}: --frame {frame}: a data file holds one packing")
    lines = _lines(path)
    if not lines:
        raise InvalidPackingError(f"{path}: empty file")
    header, sections = _data_sections(path, lines)
    for key in ("atoms", "xlo xhi", "ylo yhi", "zlo zhi"):
        if key not in header:
            raise InvalidPackingError(f"{path}: missing header line '… {key}'")
    n = int(header["atoms"][0])
    if "Atoms" not in sections:
        raise InvalidPackingError(f"{path}: missing section 'Atoms'")
    style = sections["Atoms"][0].split()[0] if sections["Atoms"][0] else (
        "ellipsoid" if "Ellipsoids" in sections else "sphere")
    if style not in _STYLES:
        raise InvalidPackingError(f"{path}: Atoms # {style}: jamcert reads atom styles ellipsoid and "
                                  "sphere (the others have no particle sizes)")
    atoms = _rows(path, sections, "Atoms", 7, n)
    ids = _ids(path, atoms[:, 0], "Atoms")
    order = np.argsort(ids)
    atoms, ids = atoms[order], ids[order]
    pos = atoms[:, 4:7]
    if style == "ellipsoid":
        flags = atoms[:, 2]
        if np.any(flags != 1):
            bad = int(np.flatnonzero(flags != 1)[0])
            raise InvalidPackingError(f"{path}: Atoms: atom {ids[bad]} has ellipsoidflag {flags[bad]:g} "
                                      "(a point particle without a shape; must be 1)")
        count = int(header.get("ellipsoids", [n])[0])
        ell = _rows(path, sections, "Ellipsoids", 8, count)
        eids = _ids(path, ell[:, 0], "Ellipsoids")
        if set(eids.tolist()) != set(ids.tolist()):
            missing = sorted(set(ids.tolist()) - set(eids.tolist()))
            raise InvalidPackingError(f"{path}: Ellipsoids: no row for atom {missing[0]}" if missing else
                                      f"{path}: Ellipsoids: rows for atoms not in Atoms")
        ell = ell[np.argsort(eids)]
        semiaxes3, quats = 0.5 * ell[:, 1:4], ell[:, 4:8]
    else:
        semiaxes3 = np.repeat(0.5 * atoms[:, 2:3], 3, axis=1)
        quats = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    title_dim, title_periodic = _title_hints(lines[0])
    d = infer_dim(dim if dim is not None else title_dim, pos[:, 2], quats, path)
    (xlo, xhi), (ylo, yhi), (zlo, zhi) = header["xlo xhi"], header["ylo yhi"], header["zlo zhi"]
    xy, xz, yz = header.get("xy xz yz", [0.0, 0.0, 0.0])
    periodic = True if title_periodic is None else title_periodic
    frozen_types = _frozen_types(path, sections)
    frozen = np.isin(atoms[:, 1].astype(np.int64), sorted(frozen_types)) if frozen_types else None
    packing = _packing(path, d, pos, semiaxes3, quats, periodic,
                       (xhi - xlo, yhi - ylo, zhi - zlo, xy, xz, yz), frozen, "Ellipsoids")
    return PackingFile(packing, {"source": {"format": "lammps-data", "atom_style": style}}, {})


def _packing(source, d, pos, semiaxes3, quats, periodic, params, frozen, qname):
    """A jamcert packing from 3D columns; 2D drops z after `quaternions_to_angles`."""
    lx, ly, lz, xy, xz, yz = params
    if d == 2:
        if xz or yz:
            raise InvalidPackingError(f"{source}: box: a 2D packing with tilts xz = {float(xz)!r}, "
                                      f"yz = {float(yz)!r}")
        ori = quaternions_to_angles(quats, source, qname)
        return Packing(2, pos[:, :2], semiaxes3[:, :2], ori,
                       box=lattice_rows(2, lx, ly, lz, xy, xz, yz) if periodic else None, frozen=frozen)
    box = lattice_rows(3, lx, ly, lz, xy, xz, yz) if periodic else None
    return Packing(3, pos, semiaxes3, quats, box=box, frozen=frozen)


def _columns_3d(packing):
    """``(lo, params, pos, diameters3, quats)``: the packing laid out in LAMMPS' 3D columns.

    A 2D packing gets z = 0, a box of height 1 (or its enclosing size) and quaternions about
    z; an ellipse's third diameter is its smaller one."""
    d, n = packing.dim, packing.n
    pos = np.zeros((n, 3))
    pos[:, :d] = packing.centers
    if packing.periodic:
        lx, ly, lz, xy, xz, yz = triclinic_parameters(packing.box, "LAMMPS")
        lo = np.zeros(3)
    else:
        lo3, size = enclosing_box(packing)
        lo = np.zeros(3)
        lo[:d] = lo3
        lx, ly, lz = size[0], size[1], (size[2] if d == 3 else 0.0)
        xy = xz = yz = 0.0
    if d == 2:
        lz, lo[2] = 1.0, -0.5
    diam = np.empty((n, 3))
    diam[:, :d] = 2 * packing.semiaxes
    if d == 2:
        diam[:, 2] = 2 * packing.semiaxes.min(axis=1)
    quats = packing.orientations if d == 3 else angles_to_quaternions(packing.orientations)
    return lo, (lx, ly, lz, xy, xz, yz), pos, diam, quats


def _title(packing):
    b = "p p p" if packing.periodic else "f f f"
    return f"jamcert packing: dimension {packing.dim}, boundary {b}"


def write_lammps_data(packing: Packing, path, *, metadata=None, extra=None) -> None:
    """Write ``packing`` atomically as a LAMMPS data file: ``atom_style sphere`` when every
    particle is a disk or sphere, else ``atom_style ellipsoid``; frozen particles are of
    type 2, labelled ``frozen``.  Numbers are written with 17 significant digits."""
    lo, (lx, ly, lz, xy, xz, yz), pos, diam, quats = _columns_3d(packing)
    sphere = packing.round
    n = packing.n
    types = np.where(packing.frozen, 2, 1)
    g = "{:.17g}".format
    out = [_title(packing), "", f"{n} atoms", "2 atom types"]
    if not sphere:
        out.append(f"{n} ellipsoids")
    out += ["", f"{g(lo[0])} {g(lo[0] + lx)} xlo xhi", f"{g(lo[1])} {g(lo[1] + ly)} ylo yhi",
            f"{g(lo[2])} {g(lo[2] + lz)} zlo zhi"]
    if xy or xz or yz:
        out.append(f"{g(xy)} {g(xz)} {g(yz)} xy xz yz")
    out += ["", "Atom Type Labels", "", "1 mobile", "2 frozen", "",
            f"Atoms # {'sphere' if sphere else 'ellipsoid'}", ""]
    for k in range(n):
        size = g(diam[k, 0]) if sphere else "1"
        out.append(f"{k + 1} {types[k]} {size} 1 {g(pos[k, 0])} {g(pos[k, 1])} {g(pos[k, 2])}")
    if not sphere:
        out += ["", "Ellipsoids", ""]
        out += [f"{k + 1} " + " ".join(g(v) for v in (*diam[k], *quats[k])) for k in range(n)]
    with atomic_write(os.fspath(path), "w", encoding="utf-8") as fh:
        fh.write("\n".join(out) + "\n")


# ──── dump files ──────────────────────────────────────────────────────────────

def _dump_frames(path, lines):
    """``[(line number of 'ITEM: TIMESTEP', {item: (line number, header words, [lines])})]``."""
    frames, item = [], None
    for no, raw in enumerate(lines, start=1):
        if raw.startswith("ITEM:"):
            name = "BOX BOUNDS" if raw[5:].strip().startswith("BOX BOUNDS") else (
                "ATOMS" if raw[5:].strip().startswith("ATOMS") else raw[5:].strip())
            if name == "TIMESTEP":
                frames.append((no, {}))
            if not frames:
                raise InvalidPackingError(f"{path}:{no}: {raw.strip()!r} before any 'ITEM: TIMESTEP'")
            item = [no, raw[5:].split(), []]
            frames[-1][1][name] = item
        elif item is not None and raw.strip():
            item[2].append((no, raw))
    if not frames:
        raise InvalidPackingError(f"{path}: no 'ITEM: TIMESTEP' (not a LAMMPS dump file)")
    return frames


def _item(path, items, name, start):
    if name not in items:
        raise InvalidPackingError(f"{path}: frame at line {start}: missing 'ITEM: {name}'")
    return items[name]


def _dump_box(path, item):
    """``(lo (3,), params, periodic)`` from ``ITEM: BOX BOUNDS``, the triclinic bounding box
    undone."""
    no, words, rows = item
    rest = words[2:]
    triclinic = rest[:3] == ["xy", "xz", "yz"]
    if "abc" in rest:
        raise InvalidPackingError(f"{path}:{no}: BOX BOUNDS abc origin (a general triclinic box) is not "
                                  "read; dump with a restricted triclinic box (xy xz yz)")
    flags = rest[3:] if triclinic else rest
    if len(rows) != 3:
        raise InvalidPackingError(f"{path}:{no}: BOX BOUNDS: {len(rows)} lines (expected 3)")
    width = 3 if triclinic else 2
    b = np.empty((3, width))
    for k, (lno, raw) in enumerate(rows):
        w = raw.split()
        if len(w) != width:
            raise InvalidPackingError(f"{path}:{lno}: BOX BOUNDS: {len(w)} numbers (expected {width})")
        b[k] = [number(v, f"{path}:{lno}: BOX BOUNDS") for v in w]
    xy, xz, yz = (b[0, 2], b[1, 2], b[2, 2]) if triclinic else (0.0, 0.0, 0.0)
    # bounding box → box: LAMMPS manual, dump command, "triclinic" paragraph
    xlo = b[0, 0] - min(0.0, xy, xz, xy + xz)
    xhi = b[0, 1] - max(0.0, xy, xz, xy + xz)
    ylo, yhi = b[1, 0] - min(0.0, yz), b[1, 1] - max(0.0, yz)
    zlo, zhi = b[2, 0], b[2, 1]
    if flags and len(flags) != 3:
        raise InvalidPackingError(f"{path}:{no}: BOX BOUNDS: boundary flags {flags} (expected three, "
                                  "e.g. pp pp pp)")
    periodic = [f == "pp" for f in flags] if flags else [True] * 3
    return np.array([xlo, ylo, zlo]), (xhi - xlo, yhi - ylo, zhi - zlo, xy, xz, yz), periodic


def _column(path, cols, table, names, start):
    """The (N, len(names)) columns ``names`` of ``table``, or None when absent."""
    if not all(c in cols for c in names):
        return None
    return table[:, [cols.index(c) for c in names]]


def read_lammps_dump(path, *, frame=None, dim=None) -> PackingFile:
    """Read frame ``frame`` (default: the last) of a LAMMPS text dump (module docstring).

    Raises
    ------
    InvalidPackingError
        A missing item or column (the message names them), a line with the wrong number of
        columns or a word that is not a number (it names the line), mixed periodic and
        non-periodic directions.
    """
    path = os.fspath(path)
    lines = _lines(path)
    frames = _dump_frames(path, lines)
    k = pick_frame(len(frames), frame, path)
    start, items = frames[k]
    nat = _item(path, items, "NUMBER OF ATOMS", start)
    if len(nat[2]) != 1:
        raise InvalidPackingError(f"{path}:{nat[0]}: NUMBER OF ATOMS must be followed by one number")
    n = int(number(nat[2][0][1].strip(), f"{path}:{nat[2][0][0]}: NUMBER OF ATOMS"))
    lo, params, periodic = _dump_box(path, _item(path, items, "BOX BOUNDS", start))
    ano, awords, arows = _item(path, items, "ATOMS", start)
    cols = awords[1:]
    if len(arows) != n:
        raise InvalidPackingError(f"{path}:{ano}: ITEM: ATOMS has {len(arows)} rows, NUMBER OF ATOMS "
                                  f"says {n}")
    table = np.empty((n, len(cols)))
    for r, (lno, raw) in enumerate(arows):
        w = raw.split()
        if len(w) != len(cols):
            raise InvalidPackingError(f"{path}:{lno}: {len(w)} columns, ITEM: ATOMS names {len(cols)}")
        table[r] = [number(v, f"{path}:{lno}: column {cols[c]!r}") for c, v in enumerate(w)]
    if "id" in cols:
        table = table[np.argsort(table[:, cols.index("id")], kind="stable")]
    lx, ly, lz, xy, xz, yz = params
    pos = None
    for names in (("x", "y", "z"), ("xu", "yu", "zu")):
        pos = _column(path, cols, table, names, ano)
        if pos is not None:
            break
    if pos is None:
        for names in (("xs", "ys", "zs"), ("xsu", "ysu", "zsu")):
            s = _column(path, cols, table, names, ano)
            if s is not None:
                # scaled → Cartesian: x = xlo + xs·lx + ys·xy + zs·xz (LAMMPS manual, dump)
                pos = lo + s @ lattice_rows(3, lx, ly, lz, xy, xz, yz)
                break
    if pos is None:
        raise InvalidPackingError(f"{path}:{ano}: ITEM: ATOMS has no positions (x y z, xu yu zu, "
                                  f"xs ys zs or xsu ysu zsu); columns: {' '.join(cols)}")
    shape = _column(path, cols, table, ("shapex", "shapey", "shapez"), ano)
    if shape is not None:
        semiaxes3 = 0.5 * shape  # shapex… are diameters
    elif "diameter" in cols:
        semiaxes3 = np.repeat(0.5 * table[:, [cols.index("diameter")]], 3, axis=1)
    elif "radius" in cols:
        semiaxes3 = np.repeat(table[:, [cols.index("radius")]], 3, axis=1)
    else:
        raise InvalidPackingError(f"{path}:{ano}: ITEM: ATOMS has no particle sizes (shapex shapey "
                                  f"shapez, diameter or radius); columns: {' '.join(cols)}")
    quats = _column(path, cols, table, ("quatw", "quati", "quatj", "quatk"), ano)
    if quats is None:
        quats = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    d = infer_dim(dim, pos[:, 2], quats, path)
    if len(set(periodic[:d])) != 1:
        raise InvalidPackingError(f"{path}: BOX BOUNDS: periodic in some directions only "
                                  f"({periodic[:d]}); jamcert boxes are periodic in all or none")
    frozen = table[:, cols.index("i_frozen")].astype(bool) if "i_frozen" in cols else None
    packing = _packing(path, d, pos, semiaxes3, quats, periodic[0], params, frozen, "quatw…quatk")
    return PackingFile(packing, {"source": {"format": "lammps-dump", "frame": k,
                                            "n_frames": len(frames)}}, {})


def write_lammps_dump(packing: Packing, path, *, metadata=None, extra=None) -> None:
    """Write ``packing`` atomically as a one-frame ``dump custom`` text file with columns
    ``id type x y z quatw quati quatj quatk shapex shapey shapez i_frozen`` (17 digits)."""
    lo, (lx, ly, lz, xy, xz, yz), pos, diam, quats = _columns_3d(packing)
    g = "{:.17g}".format
    flags = "pp pp pp" if packing.periodic else "ff ff ff"
    hi = lo + np.array([lx, ly, lz])
    if xy or xz or yz:
        bx = (lo[0] + min(0.0, xy, xz, xy + xz), hi[0] + max(0.0, xy, xz, xy + xz))
        by = (lo[1] + min(0.0, yz), hi[1] + max(0.0, yz))
        box = [f"ITEM: BOX BOUNDS xy xz yz {flags}", f"{g(bx[0])} {g(bx[1])} {g(xy)}",
               f"{g(by[0])} {g(by[1])} {g(xz)}", f"{g(lo[2])} {g(hi[2])} {g(yz)}"]
    else:
        box = [f"ITEM: BOX BOUNDS {flags}"] + [f"{g(lo[k])} {g(hi[k])}" for k in range(3)]
    out = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(packing.n), *box,
           "ITEM: ATOMS id type x y z quatw quati quatj quatk shapex shapey shapez i_frozen"]
    fr = packing.frozen.astype(int)
    for k in range(packing.n):
        out.append(f"{k + 1} {fr[k] + 1} " + " ".join(g(v) for v in (*pos[k], *quats[k], *diam[k]))
                   + f" {fr[k]}")
    with atomic_write(os.fspath(path), "w", encoding="utf-8") as fh:
        fh.write("\n".join(out) + "\n")
