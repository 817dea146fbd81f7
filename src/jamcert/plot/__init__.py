"""Pictures (matplotlib, Agg canvas, no pyplot state): packings, forces, motions, basins.

* `packing.py`: the packing with its contact network, forces (line width and colour),
  rattlers, floppy modes and unjamming motions as arrows; `save_figure`.
* `basin.py`: the map of δ̃(ΔQ) of Eq. (28) for one mobile particle (Figs. 7 and 8).
* `animate.py`: an animation of a motion, the particles moved in the exponential chart.

Imports jamcert's lower layers only (packing, io, geometry, pipeline).
"""

from .animate import ANIMATION_EXTS, Animation, animate_motion, motion_path
from .basin import BasinMap, basin_map, delta_tilde, plot_basin
from .packing import certificate_parts, plot_certificate, plot_packing, save_figure

__all__ = [
    "ANIMATION_EXTS", "Animation", "BasinMap", "animate_motion", "basin_map", "certificate_parts",
    "delta_tilde", "motion_path", "plot_basin", "plot_certificate", "plot_packing", "save_figure",
]
