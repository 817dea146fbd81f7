"""Profile of the event-driven MD per collision: what the kernels do for one collision.

For each shape, a compression from the random start to ``--pressure`` (plus a short
fixed-density run), then the kernels' counters (``MDEngine.profile``,
``_kernels.PROFILE_KEYS``) divided by the number of collisions: predictions (one
loop over a particle's neighbour list), pair collision-time computations,
conservative-advancement (CA) steps (ellipses/ellipsoids: one PW evaluation each),
heap pushes, pops, stale pops, sift swaps, transfers (neighbourhood crossings, the
engine's cell moves) and re-checks (capped ellipsoid searches resumed), with the wall
µs per collision.

Run:  PYTHONPATH=src python3 benchmarks/bench_md_profile.py [--pressure 1e4]
      [--cases spheres disks ellipses ellipsoids] [--n 500 500 200 200] [--seed 1]
"""

import argparse
import time

from jamcert.md import generate_packing

CASES = {
    "spheres": dict(dim=3, ratio=1.0, mixture="mono"),
    "disks": dict(dim=2, ratio=1.0, mixture="binary"),
    "ellipses": dict(dim=2, ratio=2.0, mixture="binary"),
    "ellipsoids": dict(dim=3, semiaxes=[1.5, 1.22, 1.0], mixture="mono"),
}
LABEL = {"spheres": "mono spheres", "disks": "binary disks",
         "ellipses": "binary ellipses α = 2", "ellipsoids": "ellipsoids 1 : 1.22 : 1.5"}
COLUMNS = ("predictions", "pair_times", "ca_steps", "heap_pushes", "heap_pops",
           "stale_events", "heap_sifts", "transfers", "rechecks")


def profile(case, n, pressure, seed):
    kw = dict(CASES[case])
    t0 = time.perf_counter()
    _, _, _, st = generate_packing(n, kw.pop("dim"), target_pressure=pressure, rng=seed,
                                   final_collisions=20 * n, check=False, **kw)
    wall = time.perf_counter() - t0
    coll = st["collisions"]
    row = {k: st["profile"].get(k, 0) / coll for k in COLUMNS if k != "transfers"}
    row["transfers"] = st["totals"]["transfers"] / coll
    row.update(collisions=coll, us=1e6 * wall / coll, phi=st["phi"])
    return row


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pressure", type=float, default=1e4)
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--n", type=int, nargs="+", default=None,
                    help="one N per case (default 500 for disks/spheres, 200 otherwise)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    ns = args.n or [500 if c in ("spheres", "disks") else 200 for c in args.cases]
    generate_packing(20, 2, target_pressure=10.0, rng=0, final_collisions=10)  # JIT warm-up
    print(f"per collision, compression to p = {args.pressure:g} + 20 N collisions at fixed "
          f"density, seed {args.seed}\n")
    print("| shape | N | collisions | µs | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|---|" + "---|" * len(COLUMNS))
    for case, n in zip(args.cases, ns, strict=True):
        r = profile(case, n, args.pressure, args.seed)
        cells = " | ".join(f"{r[k]:.3g}" for k in COLUMNS)
        print(f"| {LABEL[case]} | {n} | {r['collisions']:.3g} | {r['us']:.1f} | {cells} |",
              flush=True)


if __name__ == "__main__":
    main()
