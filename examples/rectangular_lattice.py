"""The rectangular lattice of ellipses (Appendix A / Fig. 17 of Donev et al. 2007).

A 6 × 6 lattice of ellipses (aspect ratio α = 2) with the boundary ring frozen: every
mobile ellipse has Z = 4 contacts (two tips, two flat sides), each one's rotation is a
floppy mode, and there is one self-stress per row and per column chain.  Which
self-stress is used matters:

* the uniform (= least-squares) self-stress does NOT make H_V = Vᵀ H(f) V negative
  definite — the collective rotation of all ellipses in the same sense is not blocked;
* loading the flat contacts more than the curved ones does, once f_flat / f_curv
  exceeds the critical ratio r_c (:func:`jamcert.scenes.lattice_critical_ratio`;
  1 for a single ellipse among four, → α² for large lattices);
* the certificate's pre-stress SDP finds such a stress on its own.

Sign convention (docs/architecture.md): second-order jammed ⇔ H_V negative definite.

Usage::

    python examples/rectangular_lattice.py [out.png] [nx] [ny] [alpha]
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


def max_eig_hv(system, V, f):
    """Largest eigenvalue of H_V = Vᵀ H(f) V (negative ⇔ f blocks every floppy mode)."""
    HV = V.T @ (system.stress_matrix(f) @ V)
    return float(np.linalg.eigvalsh(0.5 * (HV + HV.T)).max())


def main(argv):
    out = argv[1] if len(argv) > 1 else "rectangular_lattice.png"
    nx = int(argv[2]) if len(argv) > 2 else 6
    ny = int(argv[3]) if len(argv) > 3 else 6
    alpha = float(argv[4]) if len(argv) > 4 else 2.0

    packing = scenes.rectangular_lattice(nx, ny, alpha)
    cert = certify(packing, rigorous=True)
    print(cert.summary() if hasattr(cert, "summary") else cert)
    print()

    net = cert.details["network"]
    system = cert.details["system"]
    S = cert.details["stress_basis"]
    V = cert.details["floppy_basis"]
    A = system.A
    flat = np.abs(net.normal[:, 1]) > 0.5  # contacts along the short semiaxis
    print(f"{nx} x {ny} lattice, alpha = {alpha}: {int((~packing.frozen).sum())} mobile ellipses, "
          f"{net.m} contacts ({int(flat.sum())} flat, {int((~flat).sum())} curved), "
          f"{S.shape[1]} self-stresses, {V.shape[1]} floppy modes")

    uniform = np.ones(net.m)
    lsq = S @ (S.T @ uniform)  # least-squares projection of 1 onto the self-stresses
    lsq *= net.m / lsq.sum()
    print(f"uniform self-stress:       |A f| = {np.abs(A @ uniform).max():.1e}, "
          f"max eig H_V = {max_eig_hv(system, V, uniform):+.4f}")
    print(f"least-squares self-stress: min f = {lsq.min():.4f}, "
          f"max eig H_V = {max_eig_hv(system, V, lsq):+.4f}")
    f_cert = np.asarray(cert.self_stress)
    print(f"certificate's self-stress: f_flat mean {f_cert[flat].mean():.4f}, "
          f"f_curv mean {f_cert[~flat].mean():.4f}, max eig H_V = "
          f"{max_eig_hv(system, V, f_cert):+.4f} (certificate: {cert.max_eig_HV:+.4f})")
    print()

    rc = scenes.lattice_critical_ratio(nx, ny, alpha)
    ratios = np.unique(np.concatenate([np.geomspace(0.25, 4 * alpha**2, 25), [1.0, rc]]))
    eigs = []
    print("chain self-stresses f = f_curv (tips), f_flat (flat sides), mean 1:")
    print("  f_flat/f_curv   max eig H_V")
    for r in ratios:
        f = np.where(flat, r, 1.0)
        f *= net.m / f.sum()
        e = max_eig_hv(system, V, f)
        eigs.append(e)
        mark = "  <- r_c" if r == rc else ""
        print(f"  {r:13.4f}   {e:+.6f}{mark}")
    eigs = np.array(eigs)
    print(f"critical ratio: closed form r_c = {rc:.6f}; "
          f"alpha^2 = {alpha**2:g} (the large-lattice limit)")

    fig = Figure(figsize=(12, 5))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.4, 1]})
    # the hardest floppy mode for the uniform stress: the collective rotation
    HV = V.T @ (system.stress_matrix(uniform) @ V)
    w, U = np.linalg.eigh(0.5 * (HV + HV.T))
    mode = cert.details["dof"].expand(V @ U[:, -1])
    plot.plot_packing(packing, contacts=net, forces=f_cert, motion=mode, ax=ax1,
                      title=f"{cert.verdict} (order {cert.order}, {cert.evidence}); forces: "
                            "SDP self-stress; arrows: mode unblocked by the uniform stress")
    ax1.title.set_fontsize(9)
    ax2.semilogx(ratios, eigs, "o-", ms=3)
    ax2.axhline(0.0, color="k", lw=0.8)
    ax2.axvline(rc, color="r", ls="--", lw=0.8, label=f"r_c = {rc:.3f}")
    ax2.axvline(1.0, color="0.5", ls=":", lw=0.8, label="uniform stress")
    ax2.set_xlabel("f_flat / f_curv")
    ax2.set_ylabel("max eigenvalue of H_V")
    ax2.legend()
    plot.save_figure(fig, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main(sys.argv)
