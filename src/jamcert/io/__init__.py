"""Readers and writers: native JSON/NPZ packings, atomic writes, JSON-ready values.

May import: errors, tolerances, packing (nothing above them).
"""

from .atomic import atomic_write
from .jsonable import json_ready
from .native import PackingFile, load_packing, packing_from_dict, packing_to_dict, read_packing, save_packing

__all__ = ["PackingFile", "atomic_write", "json_ready", "load_packing", "packing_from_dict",
           "packing_to_dict", "read_packing", "save_packing"]
