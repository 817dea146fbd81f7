"""Make the pictures of docs/pictures.md and the README (docs/*.png, docs/img/*.png).

Run from the repository root: ``python3 examples/pictures.py [OUTDIR]`` (default docs/).
Fig. 7: the disk among three fixed disks and its δ̃ map (Eq. 28); Fig. 8: the ellipse of
Fig. 5, the δ̃ map at fixed orientation and in the plane of its floppy mode, with the
basin J(0.0035); the README's pictures: the forces and unjamming motion of
``fig5_flexible``, and the Fig. 8 banana.
"""

import os
import sys

import numpy as np

from jamcert import certify, plot, scenes
from jamcert.plot.packing import new_figure


def fig7(out):
    p = scenes.disk_among_three()
    fig = new_figure((11.0, 5.0))
    fig.set_layout_engine("constrained")
    plot.plot_certificate(p, certify(p), ax=fig.add_subplot(1, 2, 1))
    bm = plot.basin_map(p, extent=0.06, n=301)
    plot.plot_basin(bm, ax=fig.add_subplot(1, 2, 2), delta=0.01,
                    title="δ̃(ΔQ) of the mobile disk; J(0.01) filled")
    return plot.save_figure(fig, out, dpi=100)


def fig8(out, *, small=False):
    p = scenes.fig5()
    i = scenes.fig5_point(2.0)
    v = np.array([i[1], -i[0], 1.0])  # the floppy mode: rotation about I
    fig = new_figure((5.5, 4.5) if small else (16.0, 5.0))
    fig.set_layout_engine("constrained")
    k = 1
    if not small:
        plot.plot_certificate(p, certify(p), ax=fig.add_subplot(1, 3, 1))
        flat = plot.basin_map(p, axes=("x", "y"), extent=0.08, n=301)
        plot.plot_basin(flat, ax=fig.add_subplot(1, 3, 2), delta=0.0035,
                        title="fixed orientation: a curved triangle")
        k = 3
    bm = plot.basin_map(p, axes=(v, "x"), extent=(0.3, 0.08), n=301)
    ax = fig.add_subplot(1, 3, k) if not small else fig.add_subplot(1, 1, 1)
    plot.plot_basin(bm, ax=ax, delta=0.0035, title="along the floppy mode: a banana, J(0.0035)")
    ax.set_xlabel("s: ΔQ = s (I_y, −I_x, 1) + Δx e_x")
    return plot.save_figure(fig, out, dpi=80 if small else 100)


def forces(out):
    p = scenes.fig5_flexible()
    fig = new_figure((5.5, 4.5))
    plot.plot_certificate(p, certify(p), ax=fig.add_subplot(1, 1, 1))
    return plot.save_figure(fig, out, dpi=100)


if __name__ == "__main__":
    root = sys.argv[1] if len(sys.argv) > 1 else "docs"
    os.makedirs(os.path.join(root, "img"), exist_ok=True)
    for path in (fig7(os.path.join(root, "fig7_basin.png")), fig8(os.path.join(root, "fig8_basin.png")),
                 forces(os.path.join(root, "img", "forces_motion.png")),
                 fig8(os.path.join(root, "img", "banana.png"), small=True)):
        print(path, os.path.getsize(path), "bytes")
