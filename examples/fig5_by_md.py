"""Fig. 5 of Donev et al. (2007) by MD: one ellipse (α = 2) grown among three fixed ones.

The three fixed ellipses have infinite mass and no velocity (as in the paper); all four
ellipses have the same size and grow at the same rate until the mobile one is trapped
and the reduced pressure reaches ``TARGET_PRESSURE``.  Three same-size ellipses cannot
close a cage around a fourth one that still moves freely, so the mobile ellipse may
slip out at the start; the script then tries the next seed.  The contact network is
read off a fixed-density run, snapped to exact contact (`jamcert.snap_to_contact`) and
handed to the certifier.

Run:  PYTHONPATH=src python3 examples/fig5_by_md.py
"""

import numpy as np

import jamcert
from jamcert.geometry.pw import pw_contact
from jamcert.md import MDEngine
from jamcert.md import generate as G
from jamcert.packing import Packing

ALPHA = 2.0
#: Reduced pressure at which the compression stops; gaps are then ~1e-7 of the size.
TARGET_PRESSURE = 1e7
#: Distance of the fixed ellipses from the mobile one, in units of the minor semiaxis.
CAGE_RADIUS = 3.1
#: Start at this fraction of the largest size at which the mobile ellipse fits.
START_FRACTION = 0.9
#: Fast growth (κ = g D / v_th) traps the mobile ellipse before it wanders off.
GROWTH_RATE = 0.1
MAX_CYCLES = 4000


def cage_engine(seed):
    rng = np.random.default_rng(seed)
    angles = np.deg2rad([90.0, 210.0, 330.0])
    centers = np.vstack([[0.0, 0.0], CAGE_RADIUS * np.c_[np.cos(angles), np.sin(angles)]])
    orient = np.concatenate([[rng.uniform(0, np.pi)], angles + np.pi / 2])  # tangential
    semiaxes = np.tile([ALPHA, 1.0], (4, 1))
    P = Packing(2, centers, semiaxes, orient).shape_matrices_inv()
    # largest common scale without overlap: min over mobile-fixed pairs of μ = sqrt(1 + ζ)
    mu = min(np.sqrt(1.0 + pw_contact(centers[0], P[0], centers[k], P[k], -1.0)[0])
             for k in (1, 2, 3))
    frozen = np.array([False, True, True, True])
    vel = np.zeros((4, 2))
    vel[0] = rng.normal(size=2)
    om = np.zeros(4)
    om[0] = rng.normal()
    e = MDEngine(2, centers, semiaxes * START_FRACTION * mu, orient, box=None, frozen=frozen,
                 velocities=vel, omegas=om)
    e.thermostat(1.0)
    return e


def main(max_seeds=20):
    for seed in range(max_seeds):
        e = cage_engine(seed)
        comp = G.compress(e, target_pressure=TARGET_PRESSURE, growth_rate=GROWTH_RATE,
                          max_cycles=MAX_CYCLES)
        if comp["converged"] and np.linalg.norm(e.x[0]) < CAGE_RADIUS:
            break
        print(f"seed {seed}: the mobile ellipse escaped, trying the next seed")
    else:
        raise SystemExit("no seed trapped the mobile ellipse")
    net = G.measure_network(e, n_collisions=20000)
    packing, contacts, forces, stats = G.network_result(e, net)
    print(f"seed {seed}: p = {comp['pressure']:.3g} after {comp['collisions']} collisions")
    print(f"contacts {contacts}, forces {np.round(forces, 4).tolist()}")
    print(f"|A f|/|f| = {stats['residual']:.2e}, corr(f, null(A)) = {stats['correlation']:.6f}")
    cert = jamcert.certify(packing)
    print(f"MD snapshot, default tolerances: {cert.verdict} (order {cert.order}): {cert.reason}")
    # the snapshot's normals meet only to σ_min(A) ~ 1e-3; snap the mobile ellipse to the
    # jamming point of its three contacts (the fixed ellipses keep their size and place)
    snap = jamcert.snap_to_contact(packing, forces=forces)
    print(f"snapped ({snap.method}, {snap.iterations} Newton steps): max |zeta| "
          f"{snap.zeta_before:.2e} -> {snap.zeta_after:.1e}, size x {snap.scale:.9f}, "
          f"move {snap.max_translation:.2e} semiaxes / {snap.max_rotation:.2e} rad, "
          f"forces {np.round(snap.forces, 4).tolist()}")
    cert = jamcert.certify(snap.packing, rigorous=True)
    print(f"snapped packing: {cert.verdict} (order {cert.order}, evidence {cert.evidence}): "
          f"{cert.reason}")
    return snap.packing, cert


if __name__ == "__main__":
    main()
