"""Where the Lubachevsky–Stillinger compression spends its collisions (issue 12).

For each seed and each lock pressure of the schedule (``--p-lock``, set as
``jamcert.md.generate.P_LOCK``; the first value is the reference), one
``generate_packing`` run to ``--pressure`` with its full measurement run.  Printed:

* by decade of the compression's pressure (p < 20, 20–10², …, the measurement run):
  collisions per particle, from the compression's history (cycles of [collisions, p, φ,
  κ]: a decade ends at the first cycle whose pressure reaches its upper edge), and φ
  there;
* per run: collisions per particle (compression and measurement), CPU s
  (``time.process_time`` of the call) and CPU ms per particle, CPU µs per collision,
  φ_J, Z̄ (rattlers excluded), rattlers, the measurement run's pressure, and φ_J and Z̄
  minus the reference's of the same seed (paired: the same seed gives the same start).

Run:  PYTHONPATH=src python3 benchmarks/bench_md_protocol.py [--case ellipsoids]
      [--n 200] [--seeds 1 2 3] [--p-lock 1e4 3e3] [--pressure 1e6]

Each run of the list alternates the lock pressures seed by seed in one process (after
a JIT warm-up), so CPU times of one run compare; on a shared machine they still
scatter by ±15 %.  The collisions, φ_J and Z̄ do not depend on the load.
"""

import argparse
import os
import time

import numpy as np

import jamcert.md.generate as G
from jamcert.md import generate_packing

CASES = {
    "ellipsoids": dict(dim=3, ratio=1.5, beta=0.5, mixture="mono"),
    "ellipses": dict(dim=2, ratio=2.0, mixture="binary"),
    "spheres": dict(dim=3, ratio=1.0, mixture="mono"),
    "disks": dict(dim=2, ratio=1.0, mixture="binary"),
}
LABEL = {"ellipsoids": "ellipsoids 1 : 1.22 : 1.5", "ellipses": "binary ellipses α = 2",
         "spheres": "mono spheres", "disks": "binary disks"}
EDGES = (20.0, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12)


def by_decade(history, n, pressure):
    """Collisions per particle and φ at the end of each pressure decade of a history."""
    c, p, phi = history[:, 0], history[:, 1], history[:, 2]
    rows, prev, lo = [], 0.0, 0.0
    for edge in [e for e in EDGES if e < pressure] + [pressure]:
        hit = np.flatnonzero(p >= edge)
        k = int(hit[0]) if hit.size else len(p) - 1
        rows.append((lo, edge, (c[k] - prev) / n, phi[k]))
        prev, lo = c[k], edge
    return rows


def one(case, n, seed, pressure, p_lock):
    """One run with ``generate.P_LOCK`` = p_lock: its CPU time, counts and history."""
    G.P_LOCK = p_lock
    c0 = time.process_time()
    _, _, _, st = generate_packing(n, rng=seed, target_pressure=pressure, check=False,
                                   **CASES[case])
    cpu = time.process_time() - c0
    return {"cpu": cpu, "collisions": st["collisions"], "comp": st["compression_collisions"],
            "meas": st["measurement_collisions"], "phi": st["phi"], "z": st["z_mean"],
            "rattlers": st["n_rattlers"], "p_final": st["pressure_final"],
            "history": st["history"]}


def _pw(x):
    """10³ for 1000, 20 for 20."""
    k = int(round(np.log10(x)))
    return f"10{str(k).translate(str.maketrans('0123456789', '⁰¹²³⁴⁵⁶⁷⁸⁹'))}" if x == 10.0**k else f"{x:g}"


def _fmt(x, spec):
    return "—" if x is None else format(x, spec)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--case", choices=list(CASES), default="ellipsoids")
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--p-lock", type=float, nargs="+", default=[G.P_LOCK])
    ap.add_argument("--pressure", type=float, default=1e6)
    args = ap.parse_args()
    kw = CASES[args.case]
    generate_packing(20, kw["dim"], target_pressure=10.0, rng=0, final_collisions=10)  # JIT
    default = G.P_LOCK
    res = {}
    for seed in args.seeds:
        for pl in args.p_lock:
            res[seed, pl] = one(args.case, args.n, seed, args.pressure, pl)
    G.P_LOCK = default
    n = args.n
    print(f"{LABEL[args.case]}, N = {n}, to p = {args.pressure:g} with the measurement run "
          f"({G.FINAL_COLLISIONS_PER_PARTICLE} collisions per particle); load "
          f"{os.getloadavg()[0]:.1f}\n")
    dec = by_decade(res[args.seeds[0], args.p_lock[0]]["history"], n, args.pressure)
    head = " | ".join(f"{_pw(lo)}–{_pw(hi)}" if lo else f"< {_pw(hi)}" for lo, hi, _, _ in dec)
    print(f"Collisions per particle by decade of pressure (φ at its end)\n\n| P_LOCK | seed | "
          f"{head} | measurement |\n|---|---|" + "---|" * (len(dec) + 1))
    for pl in args.p_lock:
        for seed in args.seeds:
            r = res[seed, pl]
            cells = " | ".join(f"{c:,.0f} ({phi:.4f})" for _, _, c, phi
                               in by_decade(r["history"], n, args.pressure))
            print(f"| {pl:g} | {seed} | {cells} | {r['meas'] / n:,.0f} |")
    print("\n| P_LOCK | seed | coll./particle | CPU s | CPU ms/particle | CPU µs/coll. | φ_J | "
          "Z̄ | rattlers | p_final | Δφ_J | ΔZ̄ |\n|---|---|---|---|---|---|---|---|---|---|---|---|")
    for pl in args.p_lock:
        for seed in args.seeds:
            r, ref = res[seed, pl], res[seed, args.p_lock[0]]
            dphi = r["phi"] - ref["phi"]
            dz = None if r["z"] is None or ref["z"] is None else r["z"] - ref["z"]
            print(f"| {pl:g} | {seed} | {r['collisions'] / n:,.0f} | {r['cpu']:.1f} | "
                  f"{1e3 * r['cpu'] / n:.1f} | {1e6 * r['cpu'] / r['collisions']:.1f} | "
                  f"{r['phi']:.5f} | {_fmt(r['z'], '.3f')} | {_fmt(r['rattlers'], 'd')} | "
                  f"{_fmt(r['p_final'], '.2g')} | {dphi:+.1e} | {_fmt(dz, '+.3f')} |",
                  flush=True)


if __name__ == "__main__":
    main()
