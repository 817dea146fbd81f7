"""Profile of the event-driven MD per collision: what the kernels do for one collision.

For each shape, a compression from the random start to ``--pressure`` (plus a short
fixed-density run), then the kernels' counters (``MDEngine.profile``,
``_kernels.PROFILE_KEYS``) divided by the number of collisions: predictions (one
loop over a particle's neighbour list), pair collision-time computations,
conservative-advancement (CA) steps (ellipses/ellipsoids: one PW evaluation each),
heap pushes, pops, stale pops, sift swaps, transfers (neighbourhood crossings, the
engine's cell moves), re-checks (capped ellipsoid searches resumed), and for the CA:
searches that reach it, those that end in a collision time ("hits"), the steps of the
searches that end without one, the steps taken within 1e-2 R of contact, and the
steps that fell back to step doubling (``_kernels.IS_NCA_FALLBACK``), with the wall and
CPU µs per collision.

Run:  PYTHONPATH=src python3 benchmarks/bench_md_profile.py [--pressure 1e4]
      [--cases spheres disks ellipses ellipsoids] [--n 500 500 200 200] [--seed 1]
      [--vs-src OTHER/src]

``--vs-src`` measures a second source tree (e.g. ``git archive <commit> src | tar -x``)
in the same run: each case runs in two child processes in turn, this tree's and the
other's (after a JIT warm-up in each), and both rows are printed with the ratio of
their µs per collision.  Counters the other tree lacks print as 0.
"""

import argparse
import json
import os
import subprocess
import sys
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
           "stale_events", "heap_sifts", "transfers", "rechecks", "ca_searches", "ca_hits",
           "ca_steps_miss", "ca_steps_near", "ca_fallbacks")


def profile(case, n, pressure, seed):
    kw = dict(CASES[case])
    t0, c0 = time.perf_counter(), time.process_time()
    _, _, _, st = generate_packing(n, kw.pop("dim"), target_pressure=pressure, rng=seed,
                                   final_collisions=20 * n, check=False, **kw)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    coll = st["collisions"]
    row = {k: st["profile"].get(k, 0) / coll for k in COLUMNS if k != "transfers"}
    row["transfers"] = st["totals"]["transfers"] / coll
    row.update(collisions=coll, us=1e6 * wall / coll, cpu_us=1e6 * cpu / coll, phi=st["phi"])
    return row


def profile_in(src, case, n, pressure, seed):
    """``profile`` in a child process whose ``jamcert`` is the tree ``src``."""
    env = dict(os.environ, PYTHONPATH=os.path.abspath(src))
    out = subprocess.run([sys.executable, __file__, "--child", case, str(n), repr(pressure),
                          str(seed)], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _warm_up():
    generate_packing(20, 2, target_pressure=10.0, rng=0, final_collisions=10)


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        case, n, pressure, seed = sys.argv[2], int(sys.argv[3]), float(sys.argv[4]), int(sys.argv[5])
        _warm_up()
        print(json.dumps(profile(case, n, pressure, seed)))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--pressure", type=float, default=1e4)
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--n", type=int, nargs="+", default=None,
                    help="one N per case (default 500 for disks/spheres, 200 otherwise)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--vs-src", default=None, help="a second source tree to measure")
    args = ap.parse_args()
    ns = args.n or [500 if c in ("spheres", "disks") else 200 for c in args.cases]
    print(f"per collision, compression to p = {args.pressure:g} + 20 N collisions at fixed "
          f"density, seed {args.seed}\n")
    print("| shape | N | tree | collisions | µs | CPU µs | " + " | ".join(COLUMNS) + " |")
    print("|---|---|---|---|---|---|" + "---|" * len(COLUMNS))
    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src")
    trees = [("this", here)] + ([("vs", args.vs_src)] if args.vs_src else [])
    for case, n in zip(args.cases, ns, strict=True):
        us = {}
        for name, src in trees:
            r = profile_in(src, case, n, args.pressure, args.seed)
            us[name] = (r["us"], r["cpu_us"])
            cells = " | ".join(f"{r.get(k, 0):.3g}" for k in COLUMNS)
            print(f"| {LABEL[case]} | {n} | {name} | {r['collisions']:.3g} | {r['us']:.1f} | "
                  f"{r['cpu_us']:.1f} | {cells} |", flush=True)
        if len(us) == 2:
            print(f"| | | this/vs | | {us['this'][0] / us['vs'][0]:.2f} | "
                  f"{us['this'][1] / us['vs'][1]:.2f} |" + " |" * len(COLUMNS), flush=True)


if __name__ == "__main__":
    main()
