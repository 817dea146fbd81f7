"""JSON-ready values: numpy arrays and scalars as plain Python, non-finite floats spelled."""

from __future__ import annotations

import numpy as np


def json_ready(obj):
    """``obj`` with every numpy value made plain, for :func:`json.dump`.

    Dicts (keys made ``str``), lists and tuples (both become lists) and arrays (via
    ``tolist``) are converted recursively; numpy integers become ``int``, numpy booleans
    ``bool``; floats become ``float``, with NaN as ``None`` and ±∞ as ``"inf"`` /
    ``"-inf"`` (strict JSON has neither).  Anything else is returned unchanged.

    Parameters
    ----------
    obj : object

    Returns
    -------
    object
        Built from dict, list, str, int, float, bool and None (for JSON-ready input).
    """
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        return x if np.isfinite(x) else (None if np.isnan(x) else ("inf" if x > 0 else "-inf"))
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
