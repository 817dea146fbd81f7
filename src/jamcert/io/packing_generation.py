"""Reader for the output of the packing-generation C++ code (VasiliBaranov/packing-generation).

That program writes a periodic cubic packing of spheres as three files in one folder:

* ``packing.xyzd`` — little-endian float64, four per sphere: x, y, z, d (centre and
  *unscaled* diameter);
* ``generation.conf`` — ``Particles count: N`` and ``Packing size: Lx Ly Lz`` (the box);
* ``packing.nfo`` — ``Theoretical Porosity: ε_t`` and ``Final Porosity: ε_f``.

As the program's README says, the final diameters are the stored ones times
((1 − ε_f)/(1 − ε_t))^(1/3).  The result is a jamcert :class:`~jamcert.packing.Packing`
of spheres in the periodic box diag(Lx, Ly, Lz), without a contact list (the program
writes none).  May import: errors, packing.
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..errors import InvalidPackingError
from ..packing import Packing

__all__ = ["diameter_scale", "load_packing_generation"]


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
