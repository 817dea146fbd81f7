"""HOOMD-blue GSD files (the ``hoomd`` schema), read and written with the ``gsd`` package
(``pip install 'jamcert[gsd]'``).

Conventions of the schema (docs/formats.md):

* ``particles/type_shapes`` (one JSON object per type): ``Ellipsoid`` gives the semiaxes
  ``a, b, c``; ``Sphere`` gives the ``diameter``.  Files from HOOMD 2 give the shapes as
  ``state/hpmc/ellipsoid/{a,b,c}`` and ``state/hpmc/sphere/radius`` instead.
* ``particles/orientation`` is scalar first, (w, x, y, z), as jamcert's; in 2D the angle is
  θ = 2·atan2(z, w).
* ``configuration/box`` is ``[Lx, Ly, Lz, xy, xz, yz]`` with *dimensionless* tilts: the
  lattice is a = (Lx, 0, 0), b = (xy·Ly, Ly, 0), c = (xz·Lz, yz·Lz, Lz), centred at 0;
  Lz = 0 means 2D, unless ``configuration/dimensions`` is stored (HOOMD 2 wrote 2D boxes
  with Lz = 1 and dimensions = 2).  Centres are kept as stored (jamcert needs no origin).
* A chunk missing from frame k is the one of frame 0, else the schema's default.

HOOMD boxes are always periodic and the schema has no frozen particles: jamcert keeps both
as logged quantities, ``log/jamcert/periodic`` (0 for a packing without a box, which is
then written in a box enclosing it) and ``log/particles/jamcert/frozen`` (OVITO shows such
``log/particles/…`` chunks as particle properties).  Writing is in double precision
through ``gsd.fl``: ``gsd.hoomd`` stores the box as float32 whatever its precision.
May import: errors, tolerances, packing, io.
"""

from __future__ import annotations

import json
import os
import warnings

import numpy as np

from ..errors import InputWarning, InvalidPackingError
from ..packing import Packing
from ..tolerances import FLOAT32_EXACT_BOX_GRID
from .atomic import atomic_path
from .conventions import (
    angles_to_quaternions,
    enclosing_box,
    lattice_rows,
    pick_frame,
    quaternions_to_angles,
    require,
    triclinic_parameters,
)
from .native import PackingFile

__all__ = ["read_gsd", "write_gsd"]

_PERIODIC, _FROZEN = "jamcert/periodic", "particles/jamcert/frozen"


def _type_semiaxes(frame, fl, k, dim, source):
    """(ntypes, dim) semiaxes from ``type_shapes``, else HOOMD 2's ``state/hpmc``, else an
    explicit ``particles/diameter`` (spheres)."""
    types = list(frame.particles.types)
    shapes = frame.particles.type_shapes
    if shapes and any(shapes):
        out = []
        for t, s in zip(types, shapes, strict=False):
            kind = (s or {}).get("type")
            try:
                if kind == "Ellipsoid":
                    out.append([float(s["a"]), float(s["b"]), float(s["c"])][:dim])
                elif kind == "Sphere":
                    out.append([0.5 * float(s["diameter"])] * dim)
                else:
                    raise InvalidPackingError(
                        f"{source}: particles/type_shapes: type {t!r} is {kind!r}; jamcert reads "
                        "'Ellipsoid' (a, b, c semiaxes) and 'Sphere' (diameter)")
            except KeyError as exc:
                raise InvalidPackingError(f"{source}: particles/type_shapes: type {t!r} ({kind}) has "
                                          f"no {exc.args[0]!r}") from None
        if len(out) < len(types):
            raise InvalidPackingError(f"{source}: particles/type_shapes: {len(out)} shapes for "
                                      f"{len(types)} types")
        return np.array(out)
    def state(name):  # gsd >= 4 no longer reads state/: the file layer does, frame k else 0
        for j in (k, 0):
            if fl.chunk_exists(frame=j, name=f"state/hpmc/{name}"):
                return np.asarray(fl.read_chunk(frame=j, name=f"state/hpmc/{name}"), dtype=float)
        return None

    abc = [state(f"ellipsoid/{x}") for x in "abc"]
    if all(v is not None for v in abc):
        if not len(abc[0]) == len(abc[1]) == len(abc[2]) >= len(types):
            raise InvalidPackingError(f"{source}: state/hpmc/ellipsoid/{{a,b,c}}: {[len(v) for v in abc]} "
                                      f"values for {len(types)} types")
        return np.stack(abc, axis=1)[:, :dim]
    radius = state("sphere/radius")
    if radius is not None:
        return np.repeat(radius[:, None], dim, axis=1)
    if any(fl.chunk_exists(frame=j, name="particles/diameter") for j in (k, 0)):
        return None  # per-particle diameters (spheres), read by the caller
    raise InvalidPackingError(f"{source}: no particle shapes: particles/type_shapes, "
                              "state/hpmc/{ellipsoid,sphere}/… and particles/diameter are all missing")


def _float32_fields(frame, fl, k):
    """The names of chunks stored as float32 that limit the contacts' resolution (a chunk the
    file leaves out takes the schema's default, which is exact)."""
    def stored(name):
        return any(fl.chunk_exists(frame=j, name=name) for j in (k, 0))

    p = frame.particles
    names = [f"particles/{n}" for n in ("position", "orientation")
             if stored(f"particles/{n}") and np.asarray(getattr(p, n)).dtype == np.float32]
    box = np.asarray(frame.configuration.box)
    if box.dtype == np.float32 and np.any(np.mod(box.astype(float), FLOAT32_EXACT_BOX_GRID) != 0):
        names.append("configuration/box")
    return names


def read_gsd(path, *, frame=None, dim=None) -> PackingFile:
    """Read frame ``frame`` (default: the last) of a GSD file as a packing.

    Parameters
    ----------
    path : str or path
    frame : int, optional
        Negative values count from the end.
    dim : int, optional
        Must agree with the file's (Lz = 0 is 2D) when given.

    Returns
    -------
    PackingFile
        ``metadata["source"]`` names the format, the frame and the number of frames.

    Raises
    ------
    InvalidPackingError
        A missing shape, an unknown shape type, a 2D particle tilted out of the plane, a
        box with a nonzero Lz tilt in 2D; the message names the chunk.
    """
    hoomd = require("gsd.hoomd", "gsd", "reading GSD files")
    fl_mod = require("gsd.fl", "gsd", "reading GSD files")
    path = os.fspath(path)
    try:
        traj = hoomd.open(path, mode="r")
    except (OSError, RuntimeError, ValueError) as exc:
        raise InvalidPackingError(f"{path}: not a readable GSD file ({exc})") from None
    with traj, fl_mod.open(path, mode="r") as fl:
        if fl.schema != "hoomd":
            raise InvalidPackingError(f"{path}: GSD schema {fl.schema!r}, not 'hoomd'")
        n_frames = len(traj)
        k = pick_frame(n_frames, frame, path)
        f = traj[k]
        low = _float32_fields(f, fl, k)
        box6 = np.asarray(f.configuration.box, dtype=float)
        # HOOMD 2 wrote 2D boxes with Lz = 1 and said so in configuration/dimensions
        stored = [j for j in (k, 0) if fl.chunk_exists(frame=j, name="configuration/dimensions")]
        file_dim = int(fl.read_chunk(frame=stored[0], name="configuration/dimensions")[0]) if stored else (
            2 if box6[2] == 0 else 3)
        why = "configuration/dimensions" if stored else f"configuration/box: Lz = {float(box6[2])!r}"
        if file_dim not in (2, 3) or (dim is not None and int(dim) != file_dim):
            raise InvalidPackingError(f"{path}: {why} makes the file {file_dim}D"
                                      + ("" if dim is None else f", not {dim}D"))
        d = file_dim
        n = int(f.particles.N)
        if n == 0:
            raise InvalidPackingError(f"{path}: frame {k}: particles/N = 0 (nothing to certify)")
        pos = np.asarray(f.particles.position, dtype=float)
        ori = np.asarray(f.particles.orientation, dtype=float)
        typeid = np.asarray(f.particles.typeid, dtype=np.int64)
        per_type = _type_semiaxes(f, fl, k, d, path)
        if per_type is None:
            semiaxes = np.repeat(0.5 * np.asarray(f.particles.diameter, dtype=float)[:, None], d, axis=1)
        else:
            if typeid.size and (typeid.max() >= len(per_type) or typeid.min() < 0):
                bad = int(np.flatnonzero((typeid >= len(per_type)) | (typeid < 0))[0])
                raise InvalidPackingError(f"{path}: particles/typeid[{bad}] = {typeid[bad]} names no "
                                          f"type ({len(per_type)} shapes)")
            semiaxes = per_type[typeid]
        log = f.log or {}
        periodic = _PERIODIC not in log or bool(np.asarray(log[_PERIODIC]).ravel()[0])
        frozen = np.asarray(log[_FROZEN]).astype(bool) if _FROZEN in log else None
    lx, ly, lz, xy, xz, yz = box6
    if d == 2:
        if xz or yz:
            raise InvalidPackingError(f"{path}: configuration/box: a 2D box (Lz = 0) with tilts xz = "
                                      f"{float(xz)!r}, yz = {float(yz)!r}")
        if np.any(pos[:, 2] != 0):
            bad = int(np.flatnonzero(pos[:, 2] != 0)[0])
            warnings.warn(f"{path}: particles/position[{bad}]: z = {float(pos[bad, 2])!r} in a 2D box is "
                          "dropped", InputWarning, stacklevel=2)
        orientations = quaternions_to_angles(ori, path, "particles/orientation")
        centers = pos[:, :2]
    else:
        orientations, centers = ori, pos
    # dimensionless tilts: b = (xy·Ly, Ly, 0), c = (xz·Lz, yz·Lz, Lz)
    box = lattice_rows(d, lx, ly, lz, xy * ly, xz * lz, yz * lz) if periodic else None
    if low:
        warnings.warn(f"{path}: {', '.join(low)} stored as float32 (resolution ~1e-7 of the box): "
                      "contacts cannot be resolved below ~1e-7 L; --snap (jamcert.snap_to_contact) "
                      "moves the particles onto their contacts", InputWarning, stacklevel=2)
    packing = Packing(dim=d, centers=centers, semiaxes=semiaxes, orientations=orientations, box=box,
                      frozen=frozen)
    return PackingFile(packing, {"source": {"format": "gsd", "frame": k, "n_frames": n_frames}}, {})


def _encoded_strings(words):
    """Strings as GSD stores ``types`` and ``type_shapes``: (n, width) int8, null-padded."""
    wid = max(len(w) for w in words) + 1
    return np.array(words, dtype=np.dtype((bytes, wid))).view(np.int8).reshape(len(words), wid)


def write_gsd(packing: Packing, path, *, metadata=None, extra=None, chunks=None) -> None:
    """Write ``packing`` atomically as a one-frame GSD file in double precision.

    One type per distinct semiaxes (``Sphere`` when they are equal, else ``Ellipsoid``; a
    2D ellipse gets c = min(a, b)).  A packing without a box is written in `enclosing_box`
    with ``log/jamcert/periodic`` = 0.  ``metadata`` and ``extra`` are not stored.

    ``chunks`` (name → array) are further chunks of the frame, written as given after the
    packing's: the exports' contact network (``bonds/…``) and per-particle logs
    (``log/particles/…``, docs/exports.md).  A name the packing's chunks use is refused.

    Raises
    ------
    InvalidPackingError
        A periodic box that is not of HOOMD's form (`triclinic_parameters`).
    """
    fl_mod = require("gsd.fl", "gsd", "writing GSD files")
    d, n = packing.dim, packing.n
    taken = {"configuration/step", "configuration/dimensions", "configuration/box", "particles/N",
             "particles/types", "particles/typeid", "particles/type_shapes", "particles/position",
             "particles/orientation", "log/" + _PERIODIC, "log/" + _FROZEN}
    clash = sorted(taken & set(chunks or {}))
    if clash:
        raise ValueError(f"write_gsd: chunks: {', '.join(clash)} are written from the packing")
    if packing.periodic:
        lx, ly, lz, xy, xz, yz = triclinic_parameters(packing.box, "GSD")
        box6 = [lx, ly, lz if d == 3 else 0.0, xy / ly, xz / lz if d == 3 else 0.0,
                yz / lz if d == 3 else 0.0]
        centers = packing.centers
    else:
        lo, size = enclosing_box(packing)
        box6 = [size[0], size[1], size[2] if d == 3 else 0.0, 0.0, 0.0, 0.0]
        centers = packing.centers - (lo + size / 2)  # HOOMD's box is centred at 0
    pos = np.zeros((n, 3))
    pos[:, :d] = centers
    ori = packing.orientations if d == 3 else angles_to_quaternions(packing.orientations)
    uniq, typeid = np.unique(packing.semiaxes, axis=0, return_inverse=True)
    shapes = []
    for a in uniq:
        if np.all(a == a[0]):
            shapes.append({"type": "Sphere", "diameter": float(2 * a[0])})
        else:
            abc = [float(v) for v in a] + ([float(a.min())] if d == 2 else [])
            shapes.append({"type": "Ellipsoid", "a": abc[0], "b": abc[1], "c": abc[2]})
    path = os.fspath(path)
    with atomic_path(path) as tmp:
        with fl_mod.open(tmp, mode="w", application="jamcert", schema="hoomd",
                         schema_version=[1, 4]) as fl:
            fl.write_chunk("configuration/step", np.array([0], dtype=np.uint64))
            fl.write_chunk("configuration/dimensions", np.array([d], dtype=np.uint8))
            fl.write_chunk("configuration/box", np.array(box6, dtype=np.float64))
            fl.write_chunk("particles/N", np.array([n], dtype=np.uint32))
            fl.write_chunk("particles/types", _encoded_strings([f"T{k}" for k in range(len(uniq))]))
            fl.write_chunk("particles/typeid", np.asarray(typeid, dtype=np.uint32).ravel())
            fl.write_chunk("particles/type_shapes", _encoded_strings([json.dumps(s) for s in shapes]))
            fl.write_chunk("particles/position", pos)
            fl.write_chunk("particles/orientation", np.ascontiguousarray(ori, dtype=np.float64))
            fl.write_chunk("log/" + _PERIODIC, np.array([int(packing.periodic)], dtype=np.uint8))
            fl.write_chunk("log/" + _FROZEN, packing.frozen.astype(np.uint8))
            for name, value in (chunks or {}).items():
                fl.write_chunk(name, value)
            fl.end_frame()
