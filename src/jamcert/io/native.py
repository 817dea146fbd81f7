"""The native packing formats of docs/architecture.md: JSON (``jamcert.packing`` v1) and NPZ."""

from __future__ import annotations

import json
import os

import numpy as np

from ..errors import InvalidPackingError
from ..packing import Packing
from .atomic import atomic_write

FORMAT = "jamcert.packing"
VERSION = 1
_KEYS = {"format", "version", "dim", "box", "centers", "semiaxes", "orientations", "frozen", "contacts"}
_REQUIRED = ("dim", "centers", "semiaxes", "orientations")


def packing_to_dict(packing: Packing) -> dict:
    """The JSON-ready dict of a packing (keys exactly as in docs/architecture.md)."""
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
    return out


def packing_from_dict(data, source="packing") -> Packing:
    """Build a :class:`Packing` from the native dict; errors name the key and the source."""
    if not isinstance(data, dict):
        raise InvalidPackingError(f"{source}: top level must be a JSON object")
    if data.get("format", FORMAT) != FORMAT:
        raise InvalidPackingError(f"{source}: format must be {FORMAT!r} (got {data.get('format')!r})")
    if data.get("version", VERSION) != VERSION:
        raise InvalidPackingError(
            f"{source}: version {data.get('version')!r} is not supported (expected {VERSION})"
        )
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise InvalidPackingError(f"{source}: unknown key(s) {unknown}")
    for key in _REQUIRED:
        if key not in data:
            raise InvalidPackingError(f"{source}: missing required key {key!r}")
    try:
        return Packing(
            dim=data["dim"], centers=data["centers"], semiaxes=data["semiaxes"],
            orientations=data["orientations"], box=data.get("box"),
            frozen=data.get("frozen"), contacts=data.get("contacts"),
        )
    except InvalidPackingError as exc:
        raise InvalidPackingError(f"{source}: {exc}") from None


def dumps_compact(data: dict) -> str:
    """JSON with one top-level key per line (floats written with repr: exact round trip)."""
    items = [f" {json.dumps(k)}: {json.dumps(v)}" for k, v in data.items()]
    return "{\n" + ",\n".join(items) + "\n}\n"


def save_packing(packing: Packing, path) -> None:
    """Write ``packing`` atomically as JSON (``.json``) or compressed NPZ (``.npz``)."""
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
        with atomic_write(path, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        return
    with atomic_write(path, "w", encoding="utf-8") as fh:
        fh.write(dumps_compact(packing_to_dict(packing)))


def load_packing(path) -> Packing:
    """Read a packing from native JSON or NPZ; errors name the file, key and value."""
    path = os.fspath(path)
    if not os.path.exists(path):
        raise InvalidPackingError(f"{path}: no such file")
    if path.endswith(".npz"):
        try:
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
        except (OSError, ValueError) as exc:
            raise InvalidPackingError(f"{path}: not a readable NPZ file ({exc})") from None
        keys = ("dim", "centers", "semiaxes", "orientations", "frozen", "box")
        out = {k: data[k] for k in keys if k in data}
        if "format" in data:
            out["format"] = str(data["format"])
        if "version" in data:
            out["version"] = int(data["version"])
        if "dim" in out:
            out["dim"] = int(out["dim"])
        if "contacts_ij" in data:
            out["contacts"] = [
                (int(a), int(b), tuple(int(v) for v in n))
                for (a, b), n in zip(data["contacts_ij"], data["contacts_image"])
            ]
        return packing_from_dict(out, source=path)
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except json.JSONDecodeError as exc:
        raise InvalidPackingError(
            f"{path}: invalid JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}"
        ) from None
    except UnicodeDecodeError:
        raise InvalidPackingError(f"{path}: not a UTF-8 text file") from None
    return packing_from_dict(data, source=path)
