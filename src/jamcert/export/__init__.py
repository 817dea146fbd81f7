"""Exports of a certificate with its packing, and second opinions on another code's forces
(docs/exports.md).

* `tables`: the `Analysis` — per-contact (i, j, image, force, ζ, normal, point) and
  per-particle (contact number, rattler, frozen, force sum, motion) arrays and the floppy
  modes, computed from the packing and the certificate's fields;
* `writers`: CSV, NPZ, GraphML (networkx, ``jamcert[graph]``), VTK PolyData ``.vtp``
  (ParaView) and GSD with bonds (OVITO, ``jamcert[gsd]``), chosen by extension;
* `second_opinion`: contact forces from LAMMPS ``compute pair/local`` dumps or CSV,
  matched to jamcert's contacts and compared with its rigidity matrix and self-stress.

Sits above pipeline (it needs the certificate), beside plot and cli.
May import: errors, tolerances, packing, io, geometry, rigidity, pipeline.
"""

from .second_opinion import OtherForces, SecondOpinion, read_forces, second_opinion
from .tables import Analysis, analysis_tables
from .writers import EXPORTS, export_analysis, export_kind

__all__ = ["EXPORTS", "Analysis", "OtherForces", "SecondOpinion", "analysis_tables", "export",
           "export_analysis", "export_kind", "read_forces", "second_opinion"]


def export(packing, certificate, path) -> str:
    """Write ``certificate`` laid out on ``packing`` to ``path`` (format by extension:
    ``.csv`` / ``.contacts.csv`` / ``.particles.csv`` / ``.modes.csv``, ``.npz``,
    ``.graphml``, ``.vtp``, ``.gsd``); returns the format written."""
    ex, which = export_kind(path)
    floppy = ex.name == "npz" or which == "modes"
    return export_analysis(analysis_tables(packing, certificate, floppy=floppy), path)
