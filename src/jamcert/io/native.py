"""The native packing formats of docs/architecture.md: JSON (``jamcert.packing`` v1) and NPZ.

The readers validate every field before a `Packing` is built: presence, shape, dtype
(no cast that loses precision; lower-precision floats are accepted exactly with an
`InputWarning`), finite values, unit quaternions, centres inside the periodic cell
(within one cell of it, or wrapped into it with a warning).  Fields the format does not know are kept, with a
warning, in `PackingFile.extra`, and written back by `save_packing`; the optional
``metadata`` object (who made the packing, how) is kept without a warning.
"""

from __future__ import annotations

import json
import os
import warnings
import zipfile
from typing import NamedTuple

import numpy as np

from ..errors import InputWarning, InvalidPackingError
from ..packing import Packing
from ..tolerances import CELL_DRIFT_MAX, QUATERNION_NOT_UNIT_TOL
from .atomic import atomic_write
from .jsonable import json_ready

FORMAT = "jamcert.packing"
VERSION = 1
_FIELDS = ("format", "version", "dim", "box", "centers", "semiaxes", "orientations", "frozen",
           "contacts", "metadata")
_REQUIRED = ("dim", "centers", "semiaxes", "orientations")
# NPZ spells the contact list as two integer arrays
_NPZ_FIELDS = (*_FIELDS[:-2], "contacts_ij", "contacts_image", "metadata")
_EXACT_INT = 2**53  # integers up to this convert to float64 exactly


class PackingFile(NamedTuple):
    """What a packing file holds.

    Attributes
    ----------
    packing : Packing
    metadata : dict
        The file's ``metadata`` object (empty when absent): free-form, e.g. the generator's
        parameters and statistics.
    extra : dict
        Fields the format does not know, kept verbatim (arrays for NPZ) so that
        `save_packing` writes them back.
    """

    packing: Packing
    metadata: dict
    extra: dict


def packing_to_dict(packing: Packing, *, metadata=None, extra=None) -> dict:
    """The JSON-ready dict of a packing (keys as in docs/architecture.md), then
    ``metadata`` and the ``extra`` fields (see `PackingFile`)."""
    out = {
        "format": FORMAT,
        "version": VERSION,
        "dim": packing.dim,
        "box": None if packing.box is None else packing.box.tolist(),
        "centers": packing.centers.tolist(),
        "semiaxes": packing.semiaxes.tolist(),
        "orientations": packing.orientations.tolist(),
        "frozen": packing.frozen.tolist(),
    }
    if packing.contacts is not None:
        out["contacts"] = [[i, j, list(n)] if any(n) else [i, j] for i, j, n in packing.contacts]
    if metadata:
        out["metadata"] = json_ready(metadata)
    out.update(_checked_extra(extra, _FIELDS, json_ready))
    return out


def _checked_extra(extra, known, convert):
    """``extra`` converted for writing; a name that is a format field is refused (it would
    overwrite the packing's own)."""
    extra = dict(extra or {})
    clash = sorted(set(extra) & set(known))
    if clash:
        raise InvalidPackingError(f"save_packing: extra: {clash} are format fields, not extra ones")
    return {k: convert(v) for k, v in extra.items()}


# ──── field checks (shared by the JSON and NPZ readers) ───────────────────────

def _fail(source, name, msg):
    return InvalidPackingError(f"{source}: {name}: {msg}")


def _float_array(source, name, value, shape):
    """``value`` as a float64 array of ``shape`` (None entries: any length), finite.

    Integers are accepted when they convert exactly; floats of lower precision than
    float64 are accepted (exactly) with an `InputWarning` naming their resolution; floats
    of higher precision, booleans, strings and ragged lists are refused.
    """
    if isinstance(value, (list, tuple)):
        _scan_json_numbers(source, name, value)
    try:
        arr = np.asarray(value)
    except ValueError:  # ragged nested lists
        raise _fail(source, name, "rows of different lengths (a ragged array)") from None
    if arr.dtype == object:
        raise _fail(source, name, "not an array of numbers (ragged rows, null or nested objects)")
    if arr.dtype.kind == "b":
        raise _fail(source, name, "booleans where numbers are expected")
    if arr.dtype.kind in "iu":
        big = np.abs(arr.astype(float)) >= _EXACT_INT if arr.size else np.zeros(0, bool)
        if big.any():
            raise _fail(source, name, f"integer {arr.ravel()[np.flatnonzero(big.ravel())[0]]} "
                                      "does not convert to float64 exactly")
        arr = arr.astype(np.float64)
    elif arr.dtype.kind == "f":
        if arr.dtype.itemsize > 8:
            raise _fail(source, name, f"{arr.dtype} values would lose precision as float64; "
                                      "write them as float64")
        if arr.dtype != np.float64:
            eps = float(np.finfo(arr.dtype).eps)
            warnings.warn(f"{source}: {name}: {arr.dtype} values (resolution {eps:.1g}): contacts "
                          f"are unresolved below ~{eps:.0e} of the box or particle size; "
                          "--snap (jamcert.snap_to_contact) moves the particles onto their contacts",
                          InputWarning, stacklevel=4)
            arr = arr.astype(np.float64)
    else:
        raise _fail(source, name, f"not numbers (dtype {arr.dtype})")
    want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
    if arr.ndim != len(shape) or any(s is not None and s != t for s, t in zip(shape, arr.shape, strict=True)):
        raise _fail(source, name, f"must have shape {want} (got {arr.shape})")
    bad = np.argwhere(~np.isfinite(arr))
    if bad.size:
        idx = ", ".join(str(int(v)) for v in bad[0])
        raise _fail(source, f"{name}[{idx}]", f"non-finite value {arr[tuple(bad[0])]}")
    return arr


def _scan_json_numbers(source, name, value):
    """JSON lists mix types freely, and numpy would cast booleans and huge integers
    silently: refuse them, naming the entry."""
    stack = [((), value)]
    while stack:
        idx, v = stack.pop()
        if isinstance(v, (list, tuple)):
            stack.extend((idx + (k,), w) for k, w in enumerate(v))
        elif isinstance(v, bool) or (isinstance(v, int) and abs(v) >= _EXACT_INT):
            what = "a boolean" if isinstance(v, bool) else "an integer too large for float64"
            raise _fail(source, f"{name}[{', '.join(map(str, idx))}]", f"{what} ({v!r}) where a number "
                                                                       "is expected")


def _int_value(source, name, value):
    arr = np.asarray(value)
    if arr.shape != () or arr.dtype.kind not in "iuf" or not float(arr) == int(float(arr)):
        raise _fail(source, name, f"must be an integer (got {value!r})")
    return int(float(arr))


def _validated(source, data):
    """The keyword arguments of `Packing` from the file's fields, checked one by one."""
    for key in _REQUIRED:
        if key not in data:
            raise _fail(source, key, "missing (required: " + ", ".join(_REQUIRED) + ")")
    dim = _int_value(source, "dim", data["dim"])
    if isinstance(data["centers"], (list, tuple, np.ndarray)) and len(data["centers"]) == 0:
        raise _fail(source, "centers", "no particles (N = 0): an empty packing has nothing to certify")
    if dim not in (2, 3):
        raise _fail(source, "dim", f"must be 2 or 3 (got {dim})")
    centers = _float_array(source, "centers", data["centers"], (None, dim))
    n = centers.shape[0]
    semiaxes = _float_array(source, "semiaxes", data["semiaxes"], (n, dim))
    ori = _float_array(source, "orientations", data["orientations"], (n,) if dim == 2 else (n, 4))
    if dim == 3:
        norms = np.linalg.norm(ori, axis=1)
        off = np.flatnonzero(np.abs(norms - 1) > QUATERNION_NOT_UNIT_TOL)
        if off.size:
            raise _fail(source, f"orientations[{off[0]}]", f"not a unit quaternion (w, x, y, z): norm "
                                                         f"{norms[off[0]]:.6g} ({off.size} such)")
    box = data.get("box")
    if box is not None:
        box = _float_array(source, "box", box, (dim, dim))
    frozen = data.get("frozen")
    if frozen is not None:
        frozen = np.asarray(frozen)
        if frozen.shape != (n,) or not (frozen.dtype.kind == "b" or (
                frozen.dtype.kind in "iu" and np.isin(frozen, (0, 1)).all())):
            raise _fail(source, "frozen", f"must be {n} booleans (got {frozen.dtype} of shape "
                                          f"{frozen.shape})")
        frozen = frozen.astype(bool)
    contacts = data.get("contacts")
    if contacts is not None and not isinstance(contacts, (list, tuple)):
        raise _fail(source, "contacts", f"must be a list of [i, j] or [i, j, image] (got {contacts!r})")
    return dict(dim=dim, centers=centers, semiaxes=semiaxes, orientations=ori, box=box,
                frozen=frozen, contacts=contacts)


def _wrapped(source, centers, box, contacts):
    """Centres more than CELL_DRIFT_MAX cells outside the periodic cell moved into it by
    lattice vectors (an `InputWarning` names them); the listed contacts' images follow,
    exactly.  Centres nearer the cell are kept as stored (exact round trips)."""
    frac = centers @ np.linalg.inv(box)
    k = np.floor(frac)
    outside = np.flatnonzero(((frac < -CELL_DRIFT_MAX) | (frac >= 1 + CELL_DRIFT_MAX)).any(axis=1))
    if not outside.size:
        return centers, contacts
    shift = np.zeros_like(k)
    shift[outside] = k[outside]
    centers = centers - shift @ box
    warnings.warn(f"{source}: centers: {outside.size} particle(s) more than {CELL_DRIFT_MAX:g} cell(s) "
                  f"outside the periodic box wrapped into it by lattice vectors (first: particle "
                  f"{outside[0]}, shift {shift[outside[0]].astype(int).tolist()}; check that the box "
                  "matches the centres); the analysis is of the wrapped packing",
                  InputWarning, stacklevel=4)
    if contacts is None:
        return centers, contacts
    m = shift.astype(np.int64)
    # validated (i, j, image) triples; r_j + Λᵀn − r_i is unchanged when n → n + m_j − m_i
    return centers, [(i, j, tuple(int(v) for v in np.asarray(n) + m[j] - m[i])) for i, j, n in contacts]


def _checked_header(source, data):
    if data.get("format", FORMAT) != FORMAT:
        raise _fail(source, "format", f"must be {FORMAT!r} (got {data.get('format')!r})")
    if "version" in data and _int_value(source, "version", data["version"]) != VERSION:
        raise _fail(source, "version", f"{data['version']!r} is not supported (expected {VERSION})")


def _unknown(source, data, known):
    extra = {k: data[k] for k in data if k not in known}
    if extra:
        warnings.warn(f"{source}: unknown field(s) {sorted(extra)} kept as they are (not used; "
                      "jamcert.io.read_packing returns them, save_packing writes them back)",
                      InputWarning, stacklevel=4)
    return extra


def packing_from_dict(data, source="packing") -> Packing:
    """Build a :class:`Packing` from the native dict; errors name the source and the field."""
    return _file_from_dict(data, source).packing


def _file_from_dict(data, source) -> PackingFile:
    if not isinstance(data, dict):
        raise InvalidPackingError(f"{source}: the top level must be a JSON object (got "
                                  f"{type(data).__name__})")
    _checked_header(source, data)
    metadata = data.get("metadata") or {}
    if not isinstance(metadata, dict):
        raise _fail(source, "metadata", f"must be a JSON object (got {type(metadata).__name__})")
    packing = _packing(source, _validated(source, data))
    if packing.box is not None:  # a valid box: wrap what lies far outside it
        centers, contacts = _wrapped(source, packing.centers, packing.box, packing.contacts)
        if centers is not packing.centers:
            packing = _packing(source, dict(dim=packing.dim, centers=centers, semiaxes=packing.semiaxes,
                                            orientations=packing.orientations, box=packing.box,
                                            frozen=packing.frozen, contacts=contacts))
    return PackingFile(packing, metadata, _unknown(source, data, _FIELDS))


def _packing(source, kwargs) -> Packing:
    try:
        return Packing(**kwargs)
    except InvalidPackingError as exc:
        raise InvalidPackingError(f"{source}: {exc}") from None


def dumps_compact(data: dict) -> str:
    """JSON with one top-level key per line (floats written with repr: exact round trip)."""
    items = [f" {json.dumps(k)}: {json.dumps(v)}" for k, v in data.items()]
    return "{\n" + ",\n".join(items) + "\n}\n"


def _npz_value(name, value):
    arr = np.asarray(value)
    if arr.dtype == object:
        raise InvalidPackingError(f"save_packing: extra field {name!r} is not an array of numbers or "
                                  "strings: NPZ cannot hold it (write .json)")
    return arr


def save_packing(packing: Packing, path, *, metadata=None, extra=None) -> None:
    """Write ``packing`` atomically as JSON (``.json``) or compressed NPZ (``.npz``).

    Parameters
    ----------
    packing : Packing
    path : str or os.PathLike
    metadata : dict, optional
        Written as the ``metadata`` object (NPZ: its JSON text).
    extra : dict, optional
        Further fields written as they are (`PackingFile.extra` of a file read earlier).
    """
    path = os.fspath(path)
    if path.endswith(".npz"):
        arrays = dict(
            format=np.array(FORMAT), version=np.array(VERSION), dim=np.array(packing.dim),
            centers=packing.centers, semiaxes=packing.semiaxes,
            orientations=packing.orientations, frozen=packing.frozen,
        )
        if packing.box is not None:
            arrays["box"] = packing.box
        if packing.contacts is not None:
            arrays["contacts_ij"] = np.array([c[:2] for c in packing.contacts], dtype=np.int64).reshape(-1, 2)
            images = [c[2] for c in packing.contacts]
            arrays["contacts_image"] = np.array(images, dtype=np.int64).reshape(-1, packing.dim)
        if metadata:
            arrays["metadata"] = np.array(json.dumps(json_ready(metadata)))
        arrays.update({k: _npz_value(k, v) for k, v in
                       _checked_extra(extra, _NPZ_FIELDS, lambda v: v).items()})
        with atomic_write(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return
    with atomic_write(path, "w", encoding="utf-8") as fh:
        fh.write(dumps_compact(packing_to_dict(packing, metadata=metadata, extra=extra)))


def load_packing(path) -> Packing:
    """Read a packing from native JSON or NPZ; errors name the file, field and value.

    Unknown fields are warned about (`read_packing` returns them)."""
    return read_packing(path).packing


def read_packing(path) -> PackingFile:
    """Read a native JSON or NPZ packing file with its ``metadata`` and unknown fields."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InvalidPackingError(f"{path}: no such file")
    if os.path.isdir(path):
        raise InvalidPackingError(f"{path}: a directory, not a packing file")
    if path.endswith(".npz"):
        return _read_npz(path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except json.JSONDecodeError as exc:
        hint = "" if path.endswith(".json") else " (packing files are .json or .npz)"
        raise InvalidPackingError(
            f"{path}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}{hint}"
        ) from None
    except UnicodeDecodeError:
        raise InvalidPackingError(f"{path}: not a UTF-8 text file (packing files are .json or .npz)"
                                  ) from None
    return _file_from_dict(data, path)


def _read_npz(path) -> PackingFile:
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile):
        raise InvalidPackingError(f"{path}: not a readable NPZ file (a zip archive of arrays without "
                                  "pickled objects)") from None
    out = {k: data[k] for k in ("dim", "centers", "semiaxes", "orientations", "frozen", "box") if k in data}
    for key in ("format", "metadata"):
        if key in data:
            if data[key].shape != () or data[key].dtype.kind != "U":
                raise _fail(path, key, f"must be a string (got {data[key].dtype} of shape {data[key].shape})")
            out[key] = str(data[key])
    if "version" in data:
        out["version"] = data["version"]
    if "metadata" in out:
        try:
            out["metadata"] = json.loads(out["metadata"])
        except json.JSONDecodeError as exc:
            raise _fail(path, "metadata", f"not JSON text ({exc.msg})") from None
    has_ij, has_img = "contacts_ij" in data, "contacts_image" in data
    if has_ij != has_img:
        raise _fail(path, "contacts_image" if has_ij else "contacts_ij",
                    "missing (contacts_ij and contacts_image come together)")
    if has_ij:
        ij, img = data["contacts_ij"], data["contacts_image"]
        for name, arr, width in (("contacts_ij", ij, 2), ("contacts_image", img, None)):
            if arr.dtype.kind not in "iu" or arr.ndim != 2 or (width and arr.shape[1] != width):
                raise _fail(path, name, f"must be an integer array of shape (M, {width or 'dim'}) "
                                        f"(got {arr.dtype} of shape {arr.shape})")
        if len(ij) != len(img):
            raise _fail(path, "contacts_image", f"has {len(img)} rows, contacts_ij {len(ij)}")
        out["contacts"] = [(int(a), int(b), tuple(int(v) for v in n))
                           for (a, b), n in zip(ij, img, strict=True)]
    pf = _file_from_dict(out, path)
    return pf._replace(extra=_unknown(path, data, _NPZ_FIELDS))
