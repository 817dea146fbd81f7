"""Benchmark: several self-stresses — the dense pre-stress SDP against the bundle method.

Every row certifies one lattice (`jamcert.certify`) by one route and, in the same run,
times one sparse Cholesky factorisation of H_k = k A Aᵀ − H(f) of the same packing
(CHOLMOD through cvxopt, `bench_certify.cholesky_seconds`); times are also printed as a
ratio to it.  Routes:

- ``sdp``: dense SVD, H_V on the floppy basis, the SDP of `jamcert.opt.sdp` (forced by
  raising `PRESTRESS_SDP_MAX_FLOPPY`);
- ``bundle``: `jamcert.opt.bundle` on H_k (forced by lowering it to 0); on the dense
  route up to SPARSE_FIRST_DOF DOFs, on the sparse route beyond;
- ``default``: what `certify` chooses.

Scenes: frozen-ring rectangular lattices (jammed, order 2), one rigidly rotated, and
periodic lattices (not jammed, order 2), α = 2 and 1.5.

    python3 benchmarks/bench_prestress.py            # the table of docs/scale.md
    python3 benchmarks/bench_prestress.py --quick    # no 20×20 SDP (40 s), no 60×60
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_certify import cholesky_seconds  # noqa: E402

import jamcert  # noqa: E402
from jamcert.pipeline import first_order, second_order  # noqa: E402
from jamcert.scenes import rectangular_lattice  # noqa: E402
from jamcert.tolerances import PRESTRESS_SDP_MAX_FLOPPY  # noqa: E402


def rotated(p, theta):
    """The scene rotated rigidly by ``theta``: every centre and orientation."""
    R = np.array([[np.cos(theta), -np.sin(theta)], [np.sin(theta), np.cos(theta)]])
    return p.replace(centers=p.centers @ R.T, orientations=p.orientations + theta)


def run(name, packing, route):
    limit = {"sdp": 10**9, "bundle": 0, "default": PRESTRESS_SDP_MAX_FLOPPY}[route]
    first_order.PRESTRESS_SDP_MAX_FLOPPY = second_order.PRESTRESS_SDP_MAX_FLOPPY = limit
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        cert = jamcert.certify(packing)
        total = time.perf_counter() - t0
    first_order.PRESTRESS_SDP_MAX_FLOPPY = second_order.PRESTRESS_SDP_MAX_FLOPPY = PRESTRESS_SDP_MAX_FLOPPY
    system = cert.details["system"]
    f = np.asarray(cert.self_stress, dtype=float)
    chol = min(cholesky_seconds(system, f) for _ in range(3))
    b = cert.checks.get("bundle")
    s = cert.checks.get("sdp")
    ns = cert.checks.get("null_spaces", {}).get("route", "")
    how = ("bundle" if b else "sdp" if s else "lp13") + (" sparse" if ns.startswith("sparse") else " dense")
    stage = cert.timings.get("bundle", 0.0) + cert.timings.get("sdp", 0.0)
    value = b["lambda_min"] if b else (s or {}).get("t")
    iters = b["iterations"] if b else "-"
    print(f"{name:22s} {cert.n_dof:6d} {cert.n_stresses:5d} {cert.n_floppy:6d} {how:14s} {iters!s:>5} "
          f"{stage:8.2f} {total:8.2f} {value if value is None else f'{value:9.4f}':>9} "
          f"{cert.verdict:>11s} {cert.order!s:>2} {1e3 * chol:8.2f} {total / chol:9.0f} {stage / chol:9.0f}",
          flush=True)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the 20x20 SDP and the 60x60 lattice")
    args = ap.parse_args(argv)
    print(f"{'scene':22s} {'N_f':>6s} {'n_ss':>5s} {'n_fl':>6s} {'route':14s} {'iter':>5s} "
          f"{'stage s':>8s} {'total s':>8s} {'lam/t':>9s} {'verdict':>11s} {'o':>2s} "
          f"{'chol ms':>8s} {'tot/chol':>9s} {'stg/chol':>9s}")
    both = ("sdp", "bundle")
    rows = [("frozen 10x10", rectangular_lattice(10, 10, 2.0), ("sdp", "bundle")),
            ("frozen 14x14", rectangular_lattice(14, 14, 2.0), ("sdp", "bundle")),
            ("frozen 20x20", rectangular_lattice(20, 20, 2.0), ("bundle",) if args.quick else both),
            ("frozen 40x40", rectangular_lattice(40, 40, 2.0), ("default",)),
            ("frozen 40x40 rotated", rotated(rectangular_lattice(40, 40, 2.0), 0.37), ("default",)),
            ("periodic 6x6", rectangular_lattice(6, 6, 1.5, periodic=True), ("sdp", "bundle")),
            ("periodic 20x20", rectangular_lattice(20, 20, 1.5, periodic=True), ("default",))]
    if not args.quick:
        rows.append(("periodic 60x60", rectangular_lattice(60, 60, 1.5, periodic=True), ("default",)))
    for name, p, routes in rows:
        for route in routes:
            run(name, p, route)


if __name__ == "__main__":
    main()
