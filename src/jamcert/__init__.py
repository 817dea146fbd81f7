"""jamcert: certify that packings of hard ellipses and ellipsoids are jammed.

Follows Donev, Connelly, Stillinger & Torquato, "Hypoconstrained jammed packings of
nonspherical hard particles: ellipses and ellipsoids", Phys. Rev. E 75, 051304 (2007).
"""

import os as _os
import sys as _sys

# LLVM at -O1 instead of numba's default -O3: measured here, the PW kernels compile 2x
# faster (cold `jamcert certify` ~10 s less) and the 3D derivative batch ran 1.6x faster.
# Only when numba is not imported yet, and never over the user's own NUMBA_OPT.
if "numba" not in _sys.modules:
    _os.environ.setdefault("NUMBA_OPT", "1")

from .errors import InvalidPackingError, JamcertError, OverlapError, SolverError  # noqa: E402
from .geometry.contacts import ContactNetwork, contact_network  # noqa: E402
from .io import load_packing, save_packing  # noqa: E402
from .packing import DOFModel, Packing, Shape, dof_model  # noqa: E402
from .pipeline.certificate import Certificate  # noqa: E402
from .pipeline.certify import certify  # noqa: E402
from .rigidity.assembly import RigidSystem, assemble  # noqa: E402
from .snap import SnapError, SnapResult, snap_to_contact  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "Certificate", "ContactNetwork", "DOFModel", "InvalidPackingError", "JamcertError",
    "OverlapError", "Packing", "RigidSystem", "Shape", "SnapError", "SnapResult", "SolverError",
    "assemble", "certify", "contact_network", "dof_model", "load_packing", "save_packing",
    "snap_to_contact",
]
