"""Fig. 5 of Donev et al. (PRE 75, 051304, 2007): an ellipse jammed by three fixed ones.

Builds the scene (three contacts whose normals meet at one point I, so N_stresses =
N_floppy = 1 and the floppy mode is a rotation about I), certifies it, prints the
evidence, does the same for the second-order-flexible variant (two tip contacts), and
draws both to a PNG.

Usage::

    python examples/fig5.py [out.png]        # default fig5.png
"""

import sys

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import jamcert
from jamcert import plot, scenes

certify = getattr(jamcert, "certify", None)
if not callable(certify):  # until the package root exports it
    from jamcert.pipeline.certify import certify


def report(name, packing, point):
    cert = certify(packing, rigorous=True)
    print(f"== {name} ==")
    print(cert.summary() if hasattr(cert, "summary") else cert)
    print(f"self-stress (mean 1): {np.round(cert.self_stress, 4).tolist()}")
    V = cert.details["floppy_basis"]
    v = V[:, 0] / V[2, 0]
    predicted = np.round([point[1], -point[0], 1.0], 6).tolist()
    print(f"floppy mode (x, y, theta) / theta = {np.round(v, 6).tolist()}; "
          f"rotation about I = {np.round(point, 6).tolist()} predicts {predicted}")
    if cert.unjamming_motion is not None:
        vel = np.asarray(cert.unjamming_motion["velocity"])[0]
        print(f"unjamming velocity of the mobile ellipse: {np.round(vel, 6).tolist()}")
    print()
    return cert


def draw(ax, packing, cert, point, title):
    motion = cert.unjamming_motion
    if motion is None:  # show the (blocked) floppy mode instead
        v = np.zeros((packing.n, 3))
        v[0] = cert.details["floppy_basis"][:, 0]
        motion = v
    plot.plot_packing(packing, contacts=cert.contacts, forces=cert.self_stress, motion=motion,
                      ax=ax, title=title)
    net = cert.details["network"]
    for p in net.point:  # the normal lines through I
        ax.plot([p[0], point[0]], [p[1], point[1]], ls=":", color="k", lw=0.8)
    ax.plot(*point, "k+", ms=10)
    ax.annotate("I", point, xytext=(4, 4), textcoords="offset points")


def main(argv):
    out = argv[1] if len(argv) > 1 else "fig5.png"
    alpha = 2.0
    point = scenes.fig5_point(alpha)
    jammed = scenes.fig5(alpha)
    flexible = scenes.fig5_flexible(alpha)
    cj = report("fig5 (two flat contacts + one tip)", jammed, point)
    cf = report("fig5_flexible (two tips + one flat contact)", flexible, point)
    fig = Figure(figsize=(11, 5))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    draw(ax1, jammed, cj, point, f"{cj.verdict} (order {cj.order}): "
         f"max eig H_V = {cj.max_eig_HV:.3g}")
    draw(ax2, flexible, cf, point, f"{cf.verdict} (order {cf.order}): "
         f"max eig H_V = {cf.max_eig_HV:.3g}")
    plot.save_figure(fig, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv)
