"""Readers and writers: native JSON/NPZ packings, other tools' formats (GSD, LAMMPS data
and dump, extended XYZ, packing-generation; docs/formats.md), atomic writes, JSON-ready values.

May import: errors, tolerances, packing (nothing above them).
"""

from .atomic import atomic_path, atomic_write
from .formats import FORMATS, Format, format_of, load_packing, read_packing, write_packing
from .jsonable import json_ready
from .native import PackingFile, packing_from_dict, packing_to_dict, save_packing

__all__ = ["FORMATS", "Format", "PackingFile", "atomic_path", "atomic_write", "format_of", "json_ready",
           "load_packing", "packing_from_dict", "packing_to_dict", "read_packing", "save_packing",
           "write_packing"]
