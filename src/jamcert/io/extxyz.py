"""Extended XYZ files, read with ``ase`` (``pip install 'jamcert[ase]'``), written as text.

Conventions (OVITO's particle properties, docs/formats.md):

* ``aspherical_shape`` (OVITO's *Aspherical Shape*) are the three **semiaxes**; a row of
  zeros, or a file without the column, takes the ``radius`` column (OVITO's *Radius*);
* ``orientation`` (OVITO's *Orientation*) is the quaternion (x, y, z, w), **scalar last**
  (jamcert's is scalar first);
* ``Lattice`` holds the lattice vectors, ``pbc`` which of them are periodic;
* ase's ``move_mask`` column (its ``FixAtoms`` constraint) marks frozen particles, and an
  info key ``dimension=2`` marks a 2D packing (else `infer_dim` decides).

ase's own writer prints 8 decimals (a resolution of 1e-8 in the file's unit, too coarse
for contacts at ζ ~ 1e-9), so jamcert writes the text itself with 17 significant digits,
in the layout ase reads.  May import: errors, tolerances, packing, io.
"""

from __future__ import annotations

import os

import numpy as np

from ..errors import InvalidPackingError
from ..packing import Packing
from .atomic import atomic_write
from .conventions import angles_to_quaternions, infer_dim, pick_frame, quaternions_to_angles, require
from .native import PackingFile

__all__ = ["read_extxyz", "write_extxyz"]


def read_extxyz(path, *, frame=None, dim=None) -> PackingFile:
    """Read frame ``frame`` (default: the last) of an extended XYZ file (module docstring).

    Raises
    ------
    InvalidPackingError
        A file ase cannot parse (its message, which names the line), no sizes, a lattice or
        ``pbc`` jamcert cannot hold (periodic in some directions only).
    """
    aseio = require("ase.io", "ase", "reading extended XYZ files")
    from ase.constraints import FixAtoms  # ase is importable here

    path = os.fspath(path)
    try:
        images = aseio.read(path, index=":", format="extxyz")
    except Exception as exc:  # noqa: BLE001 - ase raises many kinds for a malformed file
        msg = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise InvalidPackingError(f"{path}: not a readable extended XYZ file ({type(exc).__name__}: "
                                  f"{msg})") from None
    k = pick_frame(len(images), frame, path)
    atoms = images[k]
    n = len(atoms)
    if n == 0:
        raise InvalidPackingError(f"{path}: frame {k}: no particles")
    pos = np.asarray(atoms.positions, dtype=float)
    arrays = atoms.arrays
    semiaxes = np.asarray(arrays["aspherical_shape"], dtype=float) if "aspherical_shape" in arrays else None
    radius = np.asarray(arrays["radius"], dtype=float).reshape(n) if "radius" in arrays else None
    if semiaxes is None and radius is None:
        raise InvalidPackingError(f"{path}: frame {k}: no particle sizes (columns aspherical_shape or "
                                  f"radius); columns: {', '.join(sorted(arrays))}")
    if semiaxes is None:
        semiaxes = np.repeat(radius[:, None], 3, axis=1)
    else:
        if semiaxes.shape != (n, 3):
            raise InvalidPackingError(f"{path}: aspherical_shape must have 3 columns (got {semiaxes.shape})")
        zero = np.all(semiaxes == 0, axis=1)
        if zero.any():
            if radius is None:
                raise InvalidPackingError(f"{path}: aspherical_shape[{int(np.flatnonzero(zero)[0])}] is "
                                          "(0, 0, 0) and there is no radius column")
            semiaxes[zero] = radius[zero, None]
    if "orientation" in arrays:
        xyzw = np.asarray(arrays["orientation"], dtype=float)
        if xyzw.shape != (n, 4):
            raise InvalidPackingError(f"{path}: orientation must have 4 columns (x, y, z, w); got "
                                      f"{xyzw.shape}")
        quats = xyzw[:, [3, 0, 1, 2]]  # scalar last → scalar first
    else:
        quats = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    d = infer_dim(dim if dim is not None else atoms.info.get("dimension"), pos[:, 2], quats, path)
    pbc = [bool(v) for v in atoms.pbc[:d]]
    if len(set(pbc)) != 1:
        raise InvalidPackingError(f"{path}: pbc = {atoms.pbc.tolist()}: periodic in some directions only; "
                                  "jamcert boxes are periodic in all or none")
    cell = np.asarray(atoms.cell[:], dtype=float)
    box = None
    if pbc[0]:
        if d == 2 and np.any(cell[:2, 2] != 0) or d == 2 and np.any(cell[2, :2] != 0):
            raise InvalidPackingError(f"{path}: Lattice: a 2D packing's lattice vectors must lie in the "
                                      f"xy plane, and the third along z (got {cell.tolist()})")
        box = cell[:d, :d]
    frozen = np.zeros(n, dtype=bool)
    for c in atoms.constraints:
        if not isinstance(c, FixAtoms):
            raise InvalidPackingError(f"{path}: constraint {type(c).__name__} (move_mask per direction): "
                                      "jamcert freezes whole particles only")
        frozen[c.index] = True
    if d == 2:
        packing = Packing(2, pos[:, :2], semiaxes[:, :2], quaternions_to_angles(quats, path, "orientation"),
                          box=box, frozen=frozen)
    else:
        packing = Packing(3, pos, semiaxes, quats, box=box, frozen=frozen)
    return PackingFile(packing, {"source": {"format": "extxyz", "frame": k, "n_frames": len(images)}}, {})


def write_extxyz(packing: Packing, path, *, metadata=None, extra=None) -> None:
    """Write ``packing`` atomically as a one-frame extended XYZ file (17 significant digits):
    species ``X``, ``pos``, ``aspherical_shape`` (semiaxes; an ellipse's third is its smaller
    one), ``orientation`` (x, y, z, w) and ``move_mask`` (False for frozen particles)."""
    d, n = packing.dim, packing.n
    g = "{:.17g}".format
    pos = np.zeros((n, 3))
    pos[:, :d] = packing.centers
    shape = np.empty((n, 3))
    shape[:, :d] = packing.semiaxes
    if d == 2:
        shape[:, 2] = packing.semiaxes.min(axis=1)
    q = packing.orientations if d == 3 else angles_to_quaternions(packing.orientations)
    xyzw = q[:, [1, 2, 3, 0]]
    head = []
    if packing.periodic:
        cell = np.eye(3)
        cell[:d, :d] = packing.box
        head.append('Lattice="' + " ".join(g(v) for v in cell.ravel()) + '"')
    head.append("Properties=species:S:1:pos:R:3:aspherical_shape:R:3:orientation:R:4:move_mask:L:1")
    flags = ["T" if packing.periodic else "F"] * d + ["F"] * (3 - d)
    head.append(f'pbc="{" ".join(flags)}"')
    if d == 2:
        head.append("dimension=2")
    rows = [f"X {' '.join(g(v) for v in (*pos[k], *shape[k], *xyzw[k]))} {'F' if packing.frozen[k] else 'T'}"
            for k in range(n)]
    with atomic_write(os.fspath(path), "w", encoding="utf-8") as fh:
        fh.write("\n".join([str(n), " ".join(head), *rows]) + "\n")
