"""A disordered binary ellipse packing by LS compression, snapped, then certified.

At finite pressure p the MD contact network has gaps ~1/p, and A has only an
approximate self-stress. The certifier with default tolerances then sees no stress at
all. `snap_to_contact` moves the packing to the jamming point of its network, the
largest particles with every contact touching. There the self-stress is exact and the
default rank rule finds it.

Run:  PYTHONPATH=src python3 examples/disordered_ellipses.py [N] [alpha] [seed]
"""

import sys

import numpy as np

import jamcert
from jamcert.md import generate_packing

#: Reduced pressure of the final state (gaps ~ 1/p of the particle size).
TARGET_PRESSURE = 1e6


def main(n=40, alpha=1.5, seed=1):
    packing, contacts, forces, st = generate_packing(
        n, 2, ratio=alpha, mixture="binary", target_pressure=TARGET_PRESSURE, rng=seed,
        progress=True)
    print(f"N = {n}, alpha = {alpha}: phi = {st['phi']:.4f}, Z = {st['z_mean']:.3f}, "
          f"rattlers = {st['n_rattlers']}, {st['collisions']} collisions in "
          f"{st['wall_time']:.1f} s")
    print(f"MD forces: |A f|/|A||f| = {st['residual_rel']:.2e}, "
          f"corr(f, null(A)) = {st['correlation']}")
    cert = jamcert.certify(packing)
    print(f"MD snapshot, default tolerances: {cert.verdict} (order {cert.order}): {cert.reason}")
    snap = jamcert.snap_to_contact(packing, forces=forces)
    corr = snap.forces @ forces / np.linalg.norm(snap.forces) / np.linalg.norm(forces)
    print(f"snapped in {snap.iterations} Newton steps: max |zeta| {snap.zeta_before:.2e} -> "
          f"{snap.zeta_after:.1e}, sizes x {snap.scale:.9f}, max move "
          f"{snap.max_translation:.2e} semiaxes / {snap.max_rotation:.2e} rad; "
          f"corr(MD forces, snapped stress) = {corr:.5f}")
    cert = jamcert.certify(snap.packing, rigorous=True)
    print(f"snapped packing: {cert.verdict} (order {cert.order}, evidence {cert.evidence}): "
          f"{cert.reason}")
    return snap.packing, cert


if __name__ == "__main__":
    args = sys.argv[1:]
    main(int(args[0]) if args else 40, float(args[1]) if len(args) > 1 else 1.5,
         int(args[2]) if len(args) > 2 else 1)
