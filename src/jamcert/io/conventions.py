"""What the readers and writers of other tools' formats share: optional imports, quaternions
of 2D particles, triclinic boxes, frames, and the choice of 2D or 3D.

jamcert's own conventions (docs/architecture.md): 2D orientations are angles θ (the first
semiaxis along (cos θ, sin θ)), 3D ones unit quaternions (w, x, y, z); a periodic box is a
d×d matrix whose rows are lattice vectors.  The formats of HOOMD-blue and LAMMPS store a
2D particle as a 3D one rotated about z, q = (cos θ/2, 0, 0, sin θ/2), and a box as
lengths and tilts of the lattice a = (Lx, 0, 0), b = (xy, Ly, 0), c = (xz, yz, Lz) — the
only lattices they can hold (docs/formats.md).  May import: errors, tolerances, packing.
"""

from __future__ import annotations

import importlib
import warnings

import numpy as np

from ..errors import InputWarning, InvalidPackingError, MissingExtraError
from ..tolerances import PLANAR_QUATERNION_TOL

__all__ = ["angles_to_quaternions", "enclosing_box", "infer_dim", "lattice_rows", "number",
           "pick_frame", "quaternions_to_angles", "require", "triclinic_parameters"]


def require(module, extra, what):
    """Import ``module`` (an optional dependency), or raise a one-line `MissingExtraError`
    naming ``pip install 'jamcert[extra]'``."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise MissingExtraError(f"{what} needs the optional package {module.split('.')[0]!r}: "
                                f"pip install 'jamcert[{extra}]'") from None


def number(text, where):
    """``float(text)``, finite, or an `InvalidPackingError` naming ``where`` (file and line)."""
    try:
        x = float(text)
    except ValueError:
        raise InvalidPackingError(f"{where}: {text!r} is not a number") from None
    if not np.isfinite(x):
        raise InvalidPackingError(f"{where}: non-finite value {text!r}")
    return x


def angles_to_quaternions(theta):
    """Quaternions (w, x, y, z) = (cos θ/2, 0, 0, sin θ/2) of rotations by θ about z, (N, 4)."""
    theta = np.asarray(theta, dtype=float)
    q = np.zeros((theta.size, 4))
    q[:, 0], q[:, 3] = np.cos(theta / 2), np.sin(theta / 2)
    return q


def quaternions_to_angles(q, source, name):
    """θ = 2·atan2(z, w) of quaternions (w, x, y, z) that rotate about z.

    Raises
    ------
    InvalidPackingError
        A quaternion with x or y beyond PLANAR_QUATERNION_TOL of its norm: the particle is
        tilted out of the plane, which a 2D packing cannot hold.
    """
    q = np.asarray(q, dtype=float)
    norm = np.linalg.norm(q, axis=1)
    tilt = np.abs(q[:, 1:3]).max(axis=1) > PLANAR_QUATERNION_TOL * np.maximum(norm, 1e-300)
    if tilt.any() or not (norm > 0).all():
        k = int(np.flatnonzero(tilt | ~(norm > 0))[0])
        raise InvalidPackingError(f"{source}: {name}[{k}]: a 2D particle must rotate about z "
                                  f"(quaternion (w, 0, 0, z)); got {q[k].tolist()}")
    return 2.0 * np.arctan2(q[:, 3], q[:, 0])


def lattice_rows(dim, lx, ly, lz, xy, xz, yz):
    """The (dim, dim) matrix of lattice rows a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz)
    (tilts as lengths, LAMMPS' convention; 2D: the upper-left 2×2 block)."""
    box = np.array([[lx, 0.0, 0.0], [xy, ly, 0.0], [xz, yz, lz]], dtype=float)
    return box[:dim, :dim]


def triclinic_parameters(box, fmt):
    """``(lx, ly, lz, xy, xz, yz)`` (tilts as lengths; 2D: lz = xz = yz = 0) of lattice rows
    of the form `lattice_rows` makes.

    Raises
    ------
    InvalidPackingError
        Any other lattice (a row with a nonzero entry above the diagonal, or a negative
        diagonal): ``fmt`` cannot hold it, and rotating the packing is the user's choice.
    """
    box = np.asarray(box, dtype=float)
    d = box.shape[0]
    upper = [(i, j) for i in range(d) for j in range(i + 1, d) if box[i, j] != 0]
    if upper or not (np.diag(box) > 0).all():
        where = f"box[{upper[0][0]}][{upper[0][1]}] = {float(box[upper[0]])!r}" if upper else \
            f"diagonal {np.diag(box).tolist()}"
        raise InvalidPackingError(
            f"box: {fmt} holds lattices a = (Lx, 0, 0), b = (xy, Ly, 0), c = (xz, yz, Lz) with "
            f"Lx, Ly, Lz > 0 only (got {where}); rotate the packing so that its box is of that form")
    full = np.zeros((3, 3))
    full[:d, :d] = box
    return full[0, 0], full[1, 1], full[2, 2], full[1, 0], full[2, 0], full[2, 1]


def enclosing_box(packing):
    """``(lo, lengths)``: a rectangular box around every particle of a non-periodic packing,
    one largest semiaxis clear of each, for formats that always have a box."""
    r = packing.bounding_radii
    pad = 2.0 * r.max()
    lo = (packing.centers - r[:, None]).min(axis=0) - pad
    hi = (packing.centers + r[:, None]).max(axis=0) + pad
    return lo, hi - lo


def pick_frame(n_frames, frame, source):
    """The index of the frame to read: ``frame`` (negative counts from the end), or the last
    one (with an `InputWarning` when there are several)."""
    if n_frames == 0:
        raise InvalidPackingError(f"{source}: no frames")
    if frame is None:
        if n_frames > 1:
            warnings.warn(f"{source}: {n_frames} frames; reading the last (--frame K chooses another)",
                          InputWarning, stacklevel=3)
        return n_frames - 1
    if not -n_frames <= frame < n_frames:
        raise InvalidPackingError(f"{source}: --frame {frame}: the file has {n_frames} frame(s) "
                                  f"(0 to {n_frames - 1}, or -1 for the last)")
    return frame % n_frames


def infer_dim(hint, z, quaternions, source):
    """2 or 3 for a file that stores every particle in 3D (LAMMPS, extended XYZ).

    ``hint`` (an explicit dimension: the caller's, or the file's own) decides.  Without it a
    file is 2D when every centre has the same z and every quaternion rotates about z — the
    layout LAMMPS' ``dimension 2`` writes — and 3D otherwise; the 2D guess is announced with
    an `InputWarning` (a 3D monolayer would be read wrongly; pass the dimension).
    """
    if hint is not None:
        if int(hint) not in (2, 3):
            raise InvalidPackingError(f"{source}: dimension must be 2 or 3 (got {hint!r})")
        return int(hint)
    q = np.asarray(quaternions, dtype=float)
    flat = z.size > 0 and bool(np.all(z == z[0]))
    planar = q.size == 0 or bool(np.all(np.abs(q[:, 1:3]) <= PLANAR_QUATERNION_TOL))
    if flat and planar:
        warnings.warn(f"{source}: every particle at z = {float(z[0])!r} and rotated about z: read as a 2D "
                      "packing (pass the dimension, e.g. --dim 3, to read it as 3D)",
                      InputWarning, stacklevel=3)
        return 2
    return 3
