"""Event-driven hard-particle MD (Lubachevsky–Stillinger compression) for jamcert.

``generate_packing`` produces jammed packings of disks, spheres, ellipses and
ellipsoids with their contact networks and PW-scaled contact forces;
``equation_of_state`` measures the free-volume pressure p ≈ C/(1 − φ/φ_J) near jamming.

The names are imported on first use (PEP 562), like the package's own: the ``jamcert``
command imports ``md.cli`` to build its parser, and must not pay for numba there
(docs/first_run.md).
"""

import importlib as _importlib
from typing import TYPE_CHECKING

_HOMES = {"MDEngine": ".engine", "equation_of_state": ".eos", "generate_packing": ".generate"}

__all__ = sorted(_HOMES)


def __getattr__(name):
    if name not in _HOMES:
        raise AttributeError(f"module 'jamcert.md' has no attribute {name!r}")
    value = getattr(_importlib.import_module(_HOMES[name], __name__), name)
    globals()[name] = value
    return value


if TYPE_CHECKING:
    from .engine import MDEngine  # noqa: F401
    from .eos import equation_of_state  # noqa: F401
    from .generate import generate_packing  # noqa: F401
