"""Checkpoints of `generate_packing`: the engine between two cycles, the protocol counters,
and every parameter that shaped the run, so that a resume is the same run or is refused.

The file is an ``.npz`` written atomically: ``engine_*`` (:meth:`MDEngine.state_dict`),
``proto_*`` (cycle, pressure, collisions, compression wall time, history) and
``parameters`` (JSON text; floats written with repr, so equal means bit-for-bit equal).
"""

from __future__ import annotations

import json

import numpy as np

from ..errors import ResumeMismatchError
from ..io import atomic_write

FORMAT = "jamcert.md.checkpoint"

#: Parameters that ``force_resume`` may change: they decide where the compression stops or
#: how it goes on from the saved state, not what that state is.  N, dim, the shapes, the
#: mixture, the seed and the box made the saved particles and are never overridden.
OVERRIDABLE = ("target_pressure", "target_density", "growth_rate", "final_growth_rate",
               "final_collisions", "schedule", "code_version")


def code_version():
    """The installed jamcert version (part of the parameters: kernels may change)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("jamcert")
    except PackageNotFoundError:
        return "unknown"


def save_checkpoint(path, engine, st, parameters=None):
    """Write the engine state, the protocol counters ``st`` and ``parameters`` to ``path``."""
    arrays = {f"engine_{k}": v for k, v in engine.state_dict().items()}
    arrays["format"] = np.array(FORMAT)
    arrays["proto_cycle"] = np.array(st["cycle"])
    arrays["proto_p"] = np.array(st["p"])
    arrays["proto_collisions"] = np.array(st["collisions"])
    arrays["proto_wall_time"] = np.array(float(st.get("wall_time", 0.0)))
    arrays["proto_history"] = np.array(st.get("history", []), dtype=float).reshape(-1, 4)
    arrays["parameters"] = np.array(json.dumps(parameters or {}, sort_keys=True))
    with atomic_write(path, "wb") as fh:
        np.savez(fh, **arrays)


def load_checkpoint(path):
    """``(engine_state, protocol_state, parameters)`` of a checkpoint file.

    A checkpoint of an older jamcert has no parameters (``{}``): every one differs.
    """
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        eng = {k[len("engine_"):]: v for k, v in data.items() if k.startswith("engine_")}
        st = {"cycle": int(data["proto_cycle"]), "p": float(data["proto_p"]),
              "collisions": int(data["proto_collisions"]),
              "wall_time": float(data.get("proto_wall_time", 0.0)),
              "history": [list(r) for r in data["proto_history"]]}
        params = json.loads(str(data["parameters"])) if "parameters" in data else {}
    except (OSError, ValueError, KeyError) as exc:
        raise ResumeMismatchError(f"--checkpoint {path}: not a readable jamcert checkpoint "
                                  f"({type(exc).__name__}: {exc})") from None
    return eng, st, params


def differences(saved, requested):
    """``[(name, in_checkpoint, requested)]`` for every parameter whose value differs."""
    out = []
    for key in sorted(set(saved) | set(requested)):
        a, b = saved.get(key, "<absent>"), requested.get(key, "<absent>")
        if json.dumps(a, sort_keys=True) != json.dumps(b, sort_keys=True):
            out.append((key, a, b))
    return out


def check_resume(path, saved, requested, force=False):
    """Raise :class:`ResumeMismatchError` unless ``requested`` repeats ``saved``.

    With ``force``, differences in :data:`OVERRIDABLE` parameters are accepted and
    returned; the others still refuse.
    """
    diffs = differences(saved, requested)
    fixed = [d for d in diffs if d[0] not in OVERRIDABLE]
    if diffs and (fixed or not force):
        listed = "; ".join(f"{k}: checkpoint {a!r}, now {b!r}" for k, a, b in diffs)
        hint = ("" if fixed else
                " (all of them may be changed with --force-resume / force_resume=True)")
        if fixed and force:
            hint = (f" ({', '.join(k for k, _, _ in fixed)} cannot be changed, even with "
                    "--force-resume: they made the saved particles)")
        raise ResumeMismatchError(f"--resume: {path} was written by a run with other "
                                  f"parameters: {listed}{hint}", differences=diffs)
    return diffs
