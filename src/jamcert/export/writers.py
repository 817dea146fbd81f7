"""Writers of an `Analysis`: CSV tables, NPZ, GraphML (networkx), VTK PolyData (``.vtp``,
for ParaView) and GSD with bonds (for OVITO); one table of them, `EXPORTS`, chosen by the
output's extension (docs/exports.md).  Every file is written atomically (`jamcert.io.atomic`).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable
from dataclasses import dataclass
from xml.sax.saxutils import quoteattr

import numpy as np

from ..errors import InvalidPackingError
from ..io import atomic_write
from ..io.conventions import angles_to_quaternions, require
from ..io.gsd import write_gsd
from ..packing import n_rotations
from .tables import Analysis

__all__ = ["EXPORTS", "CSV_TABLES", "export_analysis", "export_kind", "table"]

AXES = "xyz"


def _axes(prefix, d):
    return [f"{prefix}_{AXES[k]}" for k in range(d)]


def _motion_names(prefix, d):
    rot = ["z"] if d == 2 else list(AXES)
    return _axes(prefix, d) + [f"{prefix}_rot_{a}" for a in rot]


def table(a: Analysis, which: str):
    """``(header, rows)`` of one CSV table.

    * ``contacts``: contact, i, j, image_*, force, force_normal, zeta, normal_*, point_*
      (forces empty when the certificate has no self-stress);
    * ``particles``: particle, contact_number, rattler, frozen, force_sum, and with an
      unjamming motion velocity_* / acceleration_* ([translation, rotation]);
    * ``modes``: mode, particle, then the mode's components ([translation, rotation]).
    """
    d = a.packing.dim
    if which == "contacts":
        header = (["contact", "i", "j"] + _axes("image", d) + ["force", "force_normal", "zeta"]
                  + _axes("normal", d) + _axes("point", d))
        force = [None] * a.m if a.force is None else a.force.tolist()
        normal_force = [None] * a.m if a.force_normal is None else a.force_normal.tolist()
        rows = [[k, int(a.i[k]), int(a.j[k]), *a.image[k].tolist(), force[k], normal_force[k],
                 float(a.zeta[k]), *a.normal[k].tolist(), *a.point[k].tolist()] for k in range(a.m)]
        return header, rows
    if which == "particles":
        header = ["particle", "contact_number", "rattler", "frozen", "force_sum"]
        cols = [np.arange(a.packing.n), a.contact_number, a.rattler.astype(int), a.frozen.astype(int),
                [None] * a.packing.n if a.force_sum is None else a.force_sum]
        if a.velocity is not None:
            header += _motion_names("velocity", d) + _motion_names("acceleration", d)
            cols += list(a.velocity.T) + list(a.acceleration.T)
        return header, [[_plain(c[k]) for c in cols] for k in range(a.packing.n)]
    if which == "modes":
        header = ["mode", "particle"] + _motion_names("q", d)
        modes = np.zeros((0, a.packing.n, d + n_rotations(d))) if a.floppy_modes is None else a.floppy_modes
        rows = [[m, p, *modes[m, p].tolist()] for m in range(modes.shape[0]) for p in range(a.packing.n)]
        return header, rows
    raise ValueError(f"table: which must be one of {CSV_TABLES} (got {which!r})")


CSV_TABLES = ("contacts", "particles", "modes")


def _plain(x):
    if x is None:
        return None
    return x.item() if hasattr(x, "item") else x


def write_csv(a: Analysis, path, which="contacts"):
    """One table (`table`) as CSV; an empty cell is a missing value."""
    header, rows = table(a, which)
    with atomic_write(path, "w", encoding="utf-8", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        # repr: floats read back exactly; an empty cell is a missing value
        w.writerows([["" if v is None else (repr(float(v)) if isinstance(v, float) else v) for v in r]
                     for r in rows])


def write_npz(a: Analysis, path):
    """Every array of the analysis and the packing in one ``.npz`` (names in docs/exports.md;
    NaN forces when the certificate has none, empty motion and modes when absent)."""
    p, d = a.packing, a.packing.dim
    width = d + n_rotations(d)
    nan_m, nan_n = np.full(a.m, np.nan), np.full(p.n, np.nan)
    arrays = {
        "centers": p.centers, "semiaxes": p.semiaxes, "orientations": p.orientations,
        "box": np.zeros((0, d)) if p.box is None else p.box,
        "contact_i": a.i, "contact_j": a.j, "contact_image": a.image,
        "contact_force": nan_m if a.force is None else a.force,
        "contact_force_normal": nan_m if a.force_normal is None else a.force_normal, "contact_zeta": a.zeta,
        "contact_normal": a.normal, "contact_point": a.point,
        "contact_number": a.contact_number, "rattler": a.rattler, "frozen": a.frozen,
        "force_sum": nan_n if a.force_sum is None else a.force_sum,
        "velocity": np.zeros((0, width)) if a.velocity is None else a.velocity,
        "acceleration": np.zeros((0, width)) if a.acceleration is None else a.acceleration,
        "floppy_modes": np.zeros((0, p.n, width)) if a.floppy_modes is None else a.floppy_modes,
        "length_unit": np.array(a.length_unit), "verdict": np.array(a.verdict),
    }
    with atomic_write(path, "wb") as fh:
        np.savez(fh, **arrays)


def write_graphml(a: Analysis, path):
    """The force network as a GraphML multigraph (networkx): nodes are particles (position,
    contact number, rattler, frozen, force sum), edges contacts (force, image, ζ, normal);
    a contact with a periodic image of the same particle is a self-loop."""
    nx = require("networkx", "graph", "writing GraphML")
    p, d = a.packing, a.packing.dim
    g = nx.MultiGraph(verdict=a.verdict, dim=d)
    for k in range(p.n):
        attrs = {f"pos_{AXES[c]}": float(p.centers[k, c]) for c in range(d)}
        attrs.update(contact_number=int(a.contact_number[k]), rattler=bool(a.rattler[k]),
                     frozen=bool(a.frozen[k]))
        if a.force_sum is not None:
            attrs["force_sum"] = float(a.force_sum[k])
        g.add_node(k, **attrs)
    for k in range(a.m):
        attrs = {f"image_{AXES[c]}": int(a.image[k, c]) for c in range(d)}
        attrs.update({f"normal_{AXES[c]}": float(a.normal[k, c]) for c in range(d)})
        attrs.update(contact=k, zeta=float(a.zeta[k]))
        if a.force is not None:
            attrs.update(force=float(a.force[k]), force_normal=float(a.force_normal[k]))
        g.add_edge(int(a.i[k]), int(a.j[k]), key=k, **attrs)
    with atomic_write(path, "wb") as fh:
        nx.write_graphml(g, fh)


def _shape_tensors(p):
    """(N, 3, 3) R diag(a) Rᵀ (semiaxes as eigenvalues, for ParaView's Tensor Glyph) and
    (N, 3) semiaxes; a 2D ellipse gets c = min(a, b), as in the GSD writer."""
    n, d = p.n, p.dim
    R = np.zeros((n, 3, 3))
    R[:, :d, :d] = p.rotations
    semi = np.zeros((n, 3))
    semi[:, :d] = p.semiaxes
    if d == 2:
        R[:, 2, 2] = 1.0
        semi[:, 2] = p.semiaxes.min(axis=1)
    return np.einsum("nik,nk,njk->nij", R, semi, R), semi


def _vtk_array(name, values, ncomp):
    kind = "Float64" if np.asarray(values).dtype.kind == "f" else "Int32"
    flat = " ".join(repr(float(v)) if kind == "Float64" else str(int(v)) for v in np.asarray(values).ravel())
    return (f'<DataArray type="{kind}" Name={quoteattr(name)} NumberOfComponents="{ncomp}" '
            f'format="ascii">{flat}</DataArray>')


def write_vtp(a: Analysis, path):
    """VTK XML PolyData (ASCII ``.vtp``, written here: no vtk dependency) for ParaView.

    Points are the particle centres, followed by one *ghost* point per periodic contact at
    the touching image r_j + Λᵀn (point data ``ghost`` = 1, the other point data copied from
    j).  Each contact is a line cell from i to j (or to its ghost), with cell data ``force``
    (when the certificate has a self-stress), ``i``, ``j`` and ``zeta``.  Point data:
    ``contact_number``, ``rattler``, ``frozen``, ``force_sum``, ``particle``, ``semiaxes``
    (3), ``orientation`` (quaternion w, x, y, z) and ``shape`` (the 3 × 3 tensor
    R diag(a) Rᵀ: ParaView's Tensor Glyph with a sphere of radius 0.5 and scale factor 2
    draws the particles at their size).
    """
    p, d = a.packing, a.packing.dim
    ghost_of = np.flatnonzero(np.any(a.image != 0, axis=1))
    src = np.concatenate([np.arange(p.n), a.j[ghost_of]])  # the particle behind each point
    pts = np.zeros((src.size, 3))
    pts[:p.n, :d] = p.centers
    pts[p.n:, :d] = a.other_end()[ghost_of]
    end = a.j.copy()
    end[ghost_of] = p.n + np.arange(ghost_of.size)
    tensor, semi = _shape_tensors(p)
    quat = p.orientations if d == 3 else angles_to_quaternions(p.orientations)
    ghost = np.zeros(src.size, dtype=np.int32)
    ghost[p.n:] = 1
    point_data = [
        _vtk_array("particle", src, 1), _vtk_array("ghost", ghost, 1),
        _vtk_array("contact_number", a.contact_number[src], 1),
        _vtk_array("rattler", a.rattler[src].astype(np.int32), 1),
        _vtk_array("frozen", a.frozen[src].astype(np.int32), 1),
        _vtk_array("semiaxes", semi[src], 3), _vtk_array("orientation", quat[src], 4),
        _vtk_array("shape", tensor[src], 9),
    ]
    cell_data = [_vtk_array("i", a.i, 1), _vtk_array("j", a.j, 1), _vtk_array("zeta", a.zeta, 1)]
    if a.force is not None:
        point_data.append(_vtk_array("force_sum", a.force_sum[src], 1))
        cell_data[:0] = [_vtk_array("force", a.force, 1), _vtk_array("force_normal", a.force_normal, 1)]
    conn = np.stack([a.i, end], axis=1)
    scalars = ' Scalars="force"' if a.force is not None else ""
    body = io.StringIO()
    body.write('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">\n'
               f'<PolyData>\n<Piece NumberOfPoints="{src.size}" NumberOfVerts="0" '
               f'NumberOfLines="{a.m}" NumberOfStrips="0" NumberOfPolys="0">\n')
    body.write('<PointData Scalars="contact_number" Tensors="shape">\n' + "\n".join(point_data)
               + "\n</PointData>\n")
    body.write(f"<CellData{scalars}>\n" + "\n".join(cell_data) + "\n</CellData>\n")
    body.write("<Points>\n" + _vtk_array("Points", pts, 3) + "\n</Points>\n")
    body.write("<Lines>\n" + _vtk_array("connectivity", conn, 1) + "\n"
               + _vtk_array("offsets", 2 * np.arange(1, a.m + 1), 1) + "\n</Lines>\n")
    body.write("</Piece>\n</PolyData>\n</VTKFile>\n")
    with atomic_write(path, "w", encoding="utf-8") as fh:
        fh.write(body.getvalue())


def write_gsd_export(a: Analysis, path):
    """The packing as GSD (`jamcert.io.gsd.write_gsd`, double precision) with the contact
    network as bonds (type ``contact``) and per-particle logs OVITO shows as properties:
    ``log/particles/jamcert/contact_number``, ``…/rattler``, ``…/force_sum``; the bond
    forces as ``log/bonds/jamcert/force``."""
    chunks = {
        "bonds/N": np.array([a.m], dtype=np.uint32),
        "bonds/types": np.frombuffer(b"contact\0", dtype=np.int8).reshape(1, -1),
        "bonds/typeid": np.zeros(a.m, dtype=np.uint32),
        "bonds/group": np.stack([a.i, a.j], axis=1).astype(np.uint32).reshape(-1, 2),
        "log/particles/jamcert/contact_number": a.contact_number.astype(np.int32),
        "log/particles/jamcert/rattler": a.rattler.astype(np.uint8),
    }
    if a.force is not None:
        chunks["log/particles/jamcert/force_sum"] = a.force_sum.astype(np.float64)
        chunks["log/bonds/jamcert/force"] = a.force.astype(np.float64)
        chunks["log/bonds/jamcert/force_normal"] = a.force_normal.astype(np.float64)
    write_gsd(a.packing, path, chunks=chunks)


@dataclass(frozen=True)
class Export:
    """One export format: ``write(analysis, path)``, the extensions that choose it, and the
    ``jamcert[extra]`` it needs."""

    name: str
    extensions: tuple[str, ...]
    write: Callable[[Analysis, str], None]
    extra: str | None
    description: str


EXPORTS = {
    "csv": Export("csv", (".csv",), write_csv, None,
                  "one table: NAME.csv or NAME.contacts.csv, NAME.particles.csv, NAME.modes.csv"),
    "npz": Export("npz", (".npz",), write_npz, None, "every array of the analysis and the packing"),
    "graphml": Export("graphml", (".graphml",), write_graphml, "graph", "the force network (networkx)"),
    "vtp": Export("vtp", (".vtp",), write_vtp, None,
                  "VTK PolyData for ParaView: contact lines, particle points"),
    "gsd": Export("gsd", (".gsd",), write_gsd_export, "gsd",
                  "HOOMD GSD with bonds and per-particle logs (OVITO)"),
}


def export_kind(path):
    """``(Export, csv table or None)`` chosen by ``path``'s extension.

    Raises
    ------
    InvalidPackingError
        An extension no export has.
    """
    low = os.fspath(path).lower()
    for ex in EXPORTS.values():
        if low.endswith(ex.extensions):
            if ex.name != "csv":
                return ex, None
            stem = low[: -len(".csv")]
            return ex, next((t for t in CSV_TABLES if stem.endswith("." + t)), "contacts")
    exts = ", ".join(e for ex in EXPORTS.values() for e in ex.extensions)
    raise InvalidPackingError(f"export: {os.fspath(path)!r}: the format comes from the extension ({exts})")


def export_analysis(a: Analysis, path) -> str:
    """Write ``a`` to ``path`` in the format its extension names; returns what was written
    (the format, and the table for CSV)."""
    ex, which = export_kind(path)
    if which is None:
        ex.write(a, path)
        return ex.name
    write_csv(a, path, which)
    return f"csv ({which})"
