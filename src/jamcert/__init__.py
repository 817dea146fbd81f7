"""jamcert: certify that packings of hard ellipses and ellipsoids are jammed.

Follows Donev, Connelly, Stillinger & Torquato, "Hypoconstrained jammed packings of
nonspherical hard particles: ellipses and ellipsoids", Phys. Rev. E 75, 051304 (2007).

The public names below are imported on first use (PEP 562), so that ``import
jamcert.cli`` reaches the command line in a fraction of a second: the numeric stack
(numba, scipy, cvxpy) costs ~2 s to import, and a cold start must be able to say that
it is compiling kernels before it pays for them (docs/first_run.md).
"""

import importlib as _importlib
import os as _os
import sys as _sys
from typing import TYPE_CHECKING

# LLVM at -O1 instead of numba's default -O3: measured here, the PW kernels compile 2x
# faster (cold `jamcert certify` ~10 s less) and the 3D derivative batch ran 1.6x faster.
# Only when numba is not imported yet, and never over the user's own NUMBA_OPT.
if "numba" not in _sys.modules:
    _os.environ.setdefault("NUMBA_OPT", "1")

__version__ = "0.1.0"

#: Public name -> the module that defines it.
_HOMES = {
    "InvalidPackingError": ".errors", "JamcertError": ".errors", "OverlapError": ".errors",
    "NotNearJammingError": ".errors", "SolverError": ".errors",
    "ContactNetwork": ".geometry.contacts", "contact_network": ".geometry.contacts",
    "load_packing": ".io", "save_packing": ".io",
    "DOFModel": ".packing", "Packing": ".packing", "Shape": ".packing", "dof_model": ".packing",
    "Certificate": ".pipeline.certificate",
    "certify": ".pipeline.certify", "certify_many": ".batch",
    "RigidSystem": ".rigidity.assembly", "assemble": ".rigidity.assembly",
    "SnapError": ".snap", "SnapResult": ".snap", "snap_to_contact": ".snap",
}

__all__ = sorted(_HOMES)


def __getattr__(name):
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'jamcert' has no attribute {name!r}")
    value = getattr(_importlib.import_module(home, __name__), name)
    globals()[name] = value  # later look-ups skip this hook
    return value


def __dir__():
    return sorted(set(globals()) | set(_HOMES))


if TYPE_CHECKING:  # what static checkers and IDEs see
    from .batch import certify_many  # noqa: F401
    from .errors import InvalidPackingError, JamcertError, NotNearJammingError, OverlapError, SolverError  # noqa: F401
    from .geometry.contacts import ContactNetwork, contact_network  # noqa: F401
    from .io import load_packing, save_packing  # noqa: F401
    from .packing import DOFModel, Packing, Shape, dof_model  # noqa: F401
    from .pipeline.certificate import Certificate  # noqa: F401
    from .pipeline.certify import certify  # noqa: F401
    from .rigidity.assembly import RigidSystem, assemble  # noqa: F401
    from .snap import SnapError, SnapResult, snap_to_contact  # noqa: F401
