"""The pictures of the user guide (docs/guide.md), drawn from the canonical scenes.

Each panel is a scene certified with default options and drawn with
:func:`jamcert.plot.plot_certificate`: contacts as segments whose width and colour give
the self-stress (mean 1), an unjamming motion as blue arrows, a blocked floppy mode as
dashed black ones, rattlers as magenta crosses.

Usage::

    python examples/guide_figures.py [outdir]      # default docs/img
"""

import os
import sys

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import jamcert
from jamcert import plot
from jamcert.scenes import scene

#: (file name, scenes drawn side by side, why they are in the guide).
FIGURES = [
    ("guide-first-second-order.png", ["disk_among_three", "fig5", "fig5_flexible"],
     "first order (a disk, three contacts), second order jammed and flexible (Fig. 5)"),
    ("guide-several-stresses.png", ["rectangular_lattice", "square_lattice_disks"],
     "several self-stresses: the lattice of ellipses (SDP) and of disks (flexible)"),
    ("guide-rattler.png", ["rattler_in_cage"], "a rattler: too few contacts, excluded"),
]


def panel(ax, name):
    p = scene(name)
    cert = jamcert.certify(p)
    title = f"{name}\n{cert.verdict}, order {cert.order}"
    if cert.max_eig_HV is not None:
        title += f"\nmax eig H_V = {cert.max_eig_HV:.3g}"
    plot.plot_certificate(p, cert, ax=ax, title=title)
    return cert


def main(argv):
    outdir = argv[1] if len(argv) > 1 else os.path.join("docs", "img")
    os.makedirs(outdir, exist_ok=True)
    for fname, names, _why in FIGURES:
        fig = Figure(figsize=(4.2 * len(names) + 1.0, 4.8), layout="constrained")
        FigureCanvasAgg(fig)
        for ax, name in zip(np.atleast_1d(fig.subplots(1, len(names))), names):
            panel(ax, name)
        path = plot.save_figure(fig, os.path.join(outdir, fname), dpi=110)
        print(f"wrote {path}")


if __name__ == "__main__":
    main(sys.argv)
