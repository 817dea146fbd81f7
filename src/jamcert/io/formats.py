"""The table of packing file formats: one reader and one writer per format, chosen by the
file's extension or by name (``--format``).  `read_packing` and `write_packing` are what
the command line and the library use; docs/formats.md gives each format's conventions.
May import: errors, tolerances, packing, io.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import InputWarning, InvalidPackingError
from ..packing import Packing
from . import native
from .extxyz import read_extxyz, write_extxyz
from .gsd import read_gsd, write_gsd
from .lammps import read_lammps_data, read_lammps_dump, write_lammps_data, write_lammps_dump
from .native import PackingFile
from .packing_generation import read_packing_generation, write_packing_generation

__all__ = ["FORMATS", "Format", "format_of", "load_packing", "read_packing", "write_packing"]


@dataclass(frozen=True)
class Format:
    """One file format.

    Attributes
    ----------
    name : str
        What ``--format`` takes.
    extensions : tuple of str
        Lower-case endings that select it (the first is the usual one).
    read : callable
        ``read(path, *, frame=None, dim=None) -> PackingFile``.
    write : callable
        ``write(packing, path, *, metadata=None, extra=None)``, atomic.
    extra : str or None
        The ``jamcert[extra]`` it needs, if any.
    description : str
    """

    name: str
    extensions: tuple[str, ...]
    read: Callable[..., PackingFile]
    write: Callable[..., None]
    extra: str | None
    description: str


def _read_native(path, *, frame=None, dim=None):
    if frame not in (None, 0, -1):
        raise InvalidPackingError(f"{path}: --frame {frame}: a native file holds one packing")
    pf = native.read_packing(path)
    if dim is not None and int(dim) != pf.packing.dim:
        raise InvalidPackingError(f"{path}: dim: the file's packing is {pf.packing.dim}D, not {dim}D")
    return pf


def _write_native(packing, path, *, metadata=None, extra=None):
    native.save_packing(packing, path, metadata=metadata, extra=extra)


#: Every format, by name, in the order docs/formats.md lists them.
FORMATS: dict[str, Format] = {f.name: f for f in (
    Format("json", (".json",), _read_native, _write_native, None, "jamcert's own JSON (exact)"),
    Format("npz", (".npz",), _read_native, _write_native, None, "jamcert's own NPZ (exact)"),
    Format("gsd", (".gsd",), read_gsd, write_gsd, "gsd", "HOOMD-blue GSD (hoomd schema)"),
    Format("lammps-data", (".data", ".lmp"), read_lammps_data, write_lammps_data, None,
           "LAMMPS data file (atom_style ellipsoid or sphere)"),
    Format("lammps-dump", (".dump", ".lammpstrj"), read_lammps_dump, write_lammps_dump, None,
           "LAMMPS text dump (dump custom)"),
    Format("extxyz", (".xyz", ".extxyz"), read_extxyz, write_extxyz, "ase",
           "extended XYZ (OVITO's conventions; read with ase)"),
    Format("xyzd", (".xyzd",), read_packing_generation, write_packing_generation, None,
           "packing-generation .xyzd with generation.conf and packing.nfo"),
)}


_NATIVE = ("json", "npz")


def format_of(path, format=None, option="--format") -> Format:
    """The format named ``format``, else the one ``path``'s extension selects.

    A folder holding ``packing.xyzd`` is of format ``xyzd``.  Errors name ``option`` and
    list the choices."""
    if format is not None:
        if format not in FORMATS:
            raise InvalidPackingError(f"{option}: unknown format {format!r} (choose from "
                                      f"{', '.join(FORMATS)})")
        return FORMATS[format]
    path = os.fspath(path)
    if os.path.isdir(path) and os.path.exists(os.path.join(path, "packing.xyzd")):
        return FORMATS["xyzd"]
    low = path.lower()
    for f in FORMATS.values():
        if low.endswith(f.extensions):
            return f
    exts = ", ".join(e for f in FORMATS.values() for e in f.extensions)
    raise InvalidPackingError(f"{path}: the format comes from the extension ({exts}) or {option} "
                              f"({', '.join(FORMATS)})")


def read_packing(path, format=None, *, frame=None, dim=None) -> PackingFile:
    """Read a packing from a file of any format in `FORMATS`.

    Parameters
    ----------
    path : str or path
    format : str, optional
        A name in `FORMATS`; default: from the extension.
    frame : int, optional
        The frame of a trajectory (GSD, LAMMPS dump, extended XYZ); default the last.
    dim : int, optional
        2 or 3, for formats that store every particle in 3D (LAMMPS, extended XYZ).

    Returns
    -------
    PackingFile
        Native files give their metadata and unknown fields; the others give
        ``metadata["source"]`` (format, frame) and no extra fields.
    """
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InvalidPackingError(f"{path}: no such file")
    is_dir = os.path.isdir(path)
    if is_dir and format in (None, "xyzd") and not os.path.exists(os.path.join(path, "packing.xyzd")):
        raise InvalidPackingError(f"{path}: a directory, not a packing file (a folder is read when it "
                                  "holds packing-generation's packing.xyzd)")
    fmt = format_of(path, format)
    if is_dir and fmt.name != "xyzd":
        raise InvalidPackingError(f"{path}: a directory, not a {fmt.name} file")
    return fmt.read(path, frame=frame, dim=dim)


def load_packing(path, format=None, *, frame=None, dim=None) -> Packing:
    """The packing of `read_packing` (without the file's metadata)."""
    return read_packing(path, format, frame=frame, dim=dim).packing


def write_packing(packing: Packing, path, format=None, *, metadata=None, extra=None) -> None:
    """Write ``packing`` atomically in the format ``format`` or ``path``'s extension selects.

    Only the native formats keep ``metadata``, ``extra`` and the contact list; the others
    store what their conventions hold (docs/formats.md), and a reader finds the contacts
    again from the gaps."""
    fmt = format_of(path, format, option="--format-out")
    if packing.contacts is not None and fmt.name not in _NATIVE:
        warnings.warn(f"{os.fspath(path)}: contacts: {fmt.name} has no contact list; the "
                      f"{len(packing.contacts)} listed contacts are not written (a reader finds contacts "
                      "from the gaps)",
                      InputWarning, stacklevel=2)
    fmt.write(packing, path, metadata=metadata, extra=extra)
