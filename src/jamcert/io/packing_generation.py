"""Reader for the output of the packing-generation C++ code (VasiliBaranov/packing-generation).

That program writes a periodic cubic packing of spheres as three files in one folder:

* ``packing.xyzd`` — little-endian float64, four per sphere: x, y, z, d (centre and
  *unscaled* diameter);
* ``generation.conf`` — ``Particles count: N`` and ``Packing size: Lx Ly Lz`` (the box);
* ``packing.nfo`` — ``Theoretical Porosity: ε_t`` and ``Final Porosity: ε_f``.

As the program's README says, the final diameters are the stored ones times
((1 − ε_f)/(1 − ε_t))^(1/3).  The result is a jamcert :class:`~jamcert.packing.Packing`
of spheres in the periodic box diag(Lx, Ly, Lz), without a contact list (the program
writes none).  `write_packing_generation` writes the three files for such a packing, with
equal porosities in ``packing.nfo`` (a scale of exactly 1).  May import: errors, packing, io.
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..errors import InvalidPackingError
from ..packing import Packing
from .atomic import atomic_write
from .native import PackingFile

__all__ = ["diameter_scale", "load_packing_generation", "read_packing_generation",
           "write_packing_generation"]


def _field(text, name, source, count=1):
    """The ``count`` numbers after ``name:`` in ``text`` (error naming the field and file)."""
    m = re.search(rf"^\s*{re.escape(name)}\s*:\s*(.*)$", text, flags=re.MULTILINE)
    if m is None:
        raise InvalidPackingError(f"{source}: missing field {name!r}")
    words = m.group(1).split()[:count]
    try:
        vals = [float(w) for w in words]
    except ValueError:
        raise InvalidPackingError(f"{source}: field {name!r} must be {count} number(s) "
                                  f"(got {m.group(1).strip()!r})") from None
    if len(vals) != count or not all(np.isfinite(vals)):
        raise InvalidPackingError(f"{source}: field {name!r} must be {count} finite number(s) "
                                  f"(got {m.group(1).strip()!r})")
    return vals


def _read(path):
    try:
        with open(path, encoding="utf-8") as fh:
            return fh.read()
    except OSError as exc:
        raise InvalidPackingError(f"{path}: cannot read ({exc.strerror})") from None


def diameter_scale(nfo_path) -> float:
    """((1 − final porosity)/(1 − theoretical porosity))^(1/3) from ``packing.nfo``."""
    text = _read(nfo_path)
    (eps_t,) = _field(text, "Theoretical Porosity", nfo_path)
    (eps_f,) = _field(text, "Final Porosity", nfo_path)
    for name, v in (("Theoretical Porosity", eps_t), ("Final Porosity", eps_f)):
        if not 0.0 <= v < 1.0:
            raise InvalidPackingError(f"{nfo_path}: field {name!r} must be in [0, 1) (got {v!r})")
    return float(((1.0 - eps_f) / (1.0 - eps_t)) ** (1.0 / 3.0))


def load_packing_generation(path, *, conf=None, nfo=None) -> Packing:
    """Read a packing-generation ``.xyzd`` file, with the diameters scaled (module docstring).

    Parameters
    ----------
    path : str or path
        The ``.xyzd`` file, or the folder holding ``packing.xyzd``.
    conf, nfo : str or path, optional
        ``generation.conf`` and ``packing.nfo``; default: next to ``path``.

    Returns
    -------
    Packing
        Spheres (radius d/2 after scaling) in the periodic box diag(Lx, Ly, Lz), no contacts.

    Raises
    ------
    InvalidPackingError
        A missing file or field, a size that is not 32 bytes per sphere, a particle count
        that disagrees with ``generation.conf``, a non-positive box side or diameter.
    """
    path = os.fspath(path)
    if os.path.isdir(path):
        path = os.path.join(path, "packing.xyzd")
    folder = os.path.dirname(path)
    conf = os.fspath(conf) if conf is not None else os.path.join(folder, "generation.conf")
    nfo = os.fspath(nfo) if nfo is not None else os.path.join(folder, "packing.nfo")
    try:
        raw = np.fromfile(path, dtype="<f8")
    except OSError as exc:
        raise InvalidPackingError(f"{path}: cannot read ({exc.strerror})") from None
    if raw.size % 4:
        raise InvalidPackingError(f"{path}: size must be 32 bytes (x, y, z, d as float64) per "
                                  f"sphere (got {raw.size * 8} bytes)")
    data = raw.reshape(-1, 4)
    text = _read(conf)
    (count,) = _field(text, "Particles count", conf)
    box = np.array(_field(text, "Packing size", conf, count=3))
    if count != data.shape[0]:
        raise InvalidPackingError(f"{path}: holds {data.shape[0]} spheres, but {conf} says "
                                  f"'Particles count: {count:g}'")
    if not np.all(box > 0):
        raise InvalidPackingError(f"{conf}: field 'Packing size' must be positive (got {box.tolist()})")
    if not np.all(np.isfinite(data)):
        bad = int(np.flatnonzero(~np.isfinite(data).all(axis=1))[0])
        raise InvalidPackingError(f"{path}: sphere {bad} has a non-finite value {data[bad].tolist()}")
    if not np.all(data[:, 3] > 0):
        bad = int(np.flatnonzero(data[:, 3] <= 0)[0])
        raise InvalidPackingError(f"{path}: sphere {bad} has diameter {data[bad, 3]!r} (must be > 0)")
    radius = 0.5 * data[:, 3] * diameter_scale(nfo)
    n = data.shape[0]
    return Packing(dim=3, centers=data[:, :3].copy(), semiaxes=np.repeat(radius[:, None], 3, axis=1),
                   orientations=np.tile([1.0, 0.0, 0.0, 0.0], (n, 1)), box=np.diag(box))


def read_packing_generation(path, *, frame=None, dim=None) -> PackingFile:
    """`load_packing_generation` as the format table's reader (one packing, 3D)."""
    if frame not in (None, 0, -1):
        raise InvalidPackingError(f"{path}: --frame {frame}: a .xyzd file holds one packing")
    if dim not in (None, 3):
        raise InvalidPackingError(f"{path}: packing-generation packings are 3D (got dimension {dim})")
    return PackingFile(load_packing_generation(path), {"source": {"format": "xyzd"}}, {})


def write_packing_generation(packing: Packing, path, *, metadata=None, extra=None) -> None:
    """Write ``packing`` as ``path`` (.xyzd) and, in its folder, ``generation.conf`` and
    ``packing.nfo`` (each atomically; existing ones are replaced).

    Raises
    ------
    InvalidPackingError
        A packing the program cannot hold: not 3D, no periodic box or a box that is not
        diag(Lx, Ly, Lz), particles that are not spheres, frozen particles.
    """
    path = os.fspath(path)
    fail = None
    if packing.dim != 3:
        fail = f"dim: packing-generation packings are 3D (got {packing.dim})"
    elif not packing.periodic:
        fail = "box: packing-generation packings are periodic (got no box)"
    elif np.any(packing.box != np.diag(np.diag(packing.box))):
        fail = f"box: packing-generation boxes are diag(Lx, Ly, Lz) (got {packing.box.tolist()})"
    elif np.any(packing.semiaxes != packing.semiaxes[:, :1]):
        bad = int(np.flatnonzero(np.any(packing.semiaxes != packing.semiaxes[:, :1], axis=1))[0])
        fail = (f"semiaxes[{bad}]: packing-generation particles are spheres (got "
                f"{packing.semiaxes[bad].tolist()})")
    elif packing.frozen.any():
        fail = f"frozen: packing-generation has no frozen particles ({int(packing.frozen.sum())} here)"
    if fail:
        raise InvalidPackingError(f"{path}: {fail}")
    folder = os.path.dirname(os.path.abspath(path))
    data = np.column_stack([packing.centers, 2 * packing.semiaxes[:, 0]]).astype("<f8")
    with atomic_write(path, "wb") as fh:
        fh.write(data.tobytes())
    size = " ".join(repr(float(v)) for v in np.diag(packing.box))
    with atomic_write(os.path.join(folder, "generation.conf"), "w", encoding="utf-8") as fh:
        fh.write(f"Particles count: {packing.n}\nPacking size: {size}\n")
    porosity = repr(1.0 - packing.volume_fraction())
    with atomic_write(os.path.join(folder, "packing.nfo"), "w", encoding="utf-8") as fh:
        fh.write(f"N: {packing.n}\nTheoretical Porosity: {porosity}\nFinal Porosity: {porosity}\n")
