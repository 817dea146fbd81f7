"""Benchmark of the event-driven MD: collisions/s vs N, and time to jam.

Prints a table of collisions per second (and µs per collision, relative to the
smallest N of the same shape: flat means the cost per collision does not grow with N)
at a fixed moderately dense fluid state, for disks, ellipses (α = 2), spheres and
ellipsoids (1 : √2 : 2), then the time for N = 10³ binary ellipses to reach p = 10⁶.
Each row also gives the µs per collision of CPU time of this process (and its ratio;
it excludes time the process waited for a core, not slowdown from a busy sibling
core), the set-up time (random start + compression of the fluid to φ = 0.70 in 2D /
0.50 in 3D; the last 5 % growth cycle overshoots to ≈ 0.75 / 0.51) and the 1-minute
load average when the row finished.

Run:  PYTHONPATH=src python3 benchmarks/bench_md.py [--sizes 100 1000 10000]
      [--seconds 5] [--shapes disks ellipses spheres ellipsoids] [--setup-limit 900]
      [--json out.json] [--jam-n 1000] [--skip-jam]

``--shapes`` takes prefixes of the shape names; ``--setup-limit`` (seconds) abandons
the larger sizes of a shape whose fluid compression exceeds it (checked per cycle).
"""

import argparse
import json
import os
import time

import numpy as np

from jamcert.md import MDEngine, generate_packing
from jamcert.md import generate as G

#: Packing fractions of the benchmark fluid: dense enough that collisions dominate,
#: far from crystallisation/jamming so it is reached fast.
FLUID_PHI = {2: 0.70, 3: 0.50}

CASES = [("disks", 2, 1.0), ("ellipses a=2", 2, 2.0), ("spheres", 3, 1.0),
         ("ellipsoids 1:1.41:2", 3, 2.0)]


class SetupTimeout(RuntimeError):
    pass


def fluid(n, dim, ratio, seed=0, limit=None):
    """Engine at φ = FLUID_PHI[dim]; returns (engine, set-up seconds, compression collisions)."""
    t0 = time.perf_counter()
    rng = np.random.default_rng(seed)
    base = G.make_semiaxes(n, dim, ratio=ratio, mixture="binary" if dim == 2 else "mono",
                           rng=rng)
    L = G.particle_volumes(dim, base).sum() ** (1.0 / dim)
    box = np.eye(dim) * L
    c, s = G.random_start(base, box, rng)
    om = rng.normal(size=(n,) if dim == 2 else (n, 3))
    e = MDEngine(dim, c, base * s, G.random_orientations(n, dim, rng), box=box,
                 velocities=rng.normal(size=(n, dim)), omegas=om)
    coll, state = 0, None
    while True:  # compress one cycle at a time so that a time limit can be applied
        res = G.compress(e, target_pressure=np.inf, target_density=FLUID_PHI[dim],
                         growth_rate=0.1, max_cycles=(state["cycle"] + 1) if state else 1,
                         state=state)
        state = res["state"]
        coll = res["collisions"]
        if res["converged"]:
            break
        if limit is not None and time.perf_counter() - t0 > limit:
            raise SetupTimeout(f"phi = {e.packing_fraction():.3f} after "
                               f"{time.perf_counter() - t0:.0f} s, {coll} collisions")
    return e, time.perf_counter() - t0, coll


def rate(e, seconds):
    """Collisions per wall second and per CPU second of this process (the second is
    the less sensitive to other jobs on the machine)."""
    e.thermostat(1.0)
    e.run_cycle(2 * e.n)  # warm-up
    done, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < seconds:
        done += e.run_cycle(5 * e.n)["collisions"]
    return done / (time.perf_counter() - t0), done / (time.process_time() - c0)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000])
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--shapes", nargs="+", default=None,
                    help="prefixes of shape names: disks ellipses spheres ellipsoids")
    ap.add_argument("--setup-limit", type=float, default=None,
                    help="seconds; abandon a shape's remaining sizes when its set-up exceeds it")
    ap.add_argument("--json", default=None, help="write the rows to this JSON file")
    ap.add_argument("--jam-n", type=int, default=1000)
    ap.add_argument("--skip-jam", action="store_true")
    args = ap.parse_args()
    cases = [c for c in CASES
             if args.shapes is None or any(c[0].startswith(s) for s in args.shapes)]
    rows = []
    print(f"{'shape':<22}{'N':>7}{'phi':>8}{'coll/s':>12}{'us/coll':>10}{'ratio':>8}"
          f"{'cpu us/coll':>12}{'cpu ratio':>10}{'setup s':>10}{'load':>7}", flush=True)
    for name, dim, ratio in cases:
        ref = None
        for n in args.sizes:
            try:
                e, t_setup, c_setup = fluid(n, dim, ratio, limit=args.setup_limit)
            except SetupTimeout as exc:
                print(f"{name:<22}{n:>7}  set-up abandoned: {exc}", flush=True)
                rows.append({"shape": name, "n": n, "setup_abandoned": str(exc),
                             "load": os.getloadavg()[0]})
                break
            r, r_cpu = rate(e, args.seconds)
            us, us_cpu = 1e6 / r, 1e6 / r_cpu
            ref = (us, us_cpu) if ref is None else ref
            load = os.getloadavg()[0]
            print(f"{name:<22}{n:>7}{e.packing_fraction():>8.3f}{r:>12.4g}{us:>10.2f}"
                  f"{us / ref[0]:>8.2f}{us_cpu:>12.2f}{us_cpu / ref[1]:>10.2f}"
                  f"{t_setup:>10.1f}{load:>7.2f}", flush=True)
            rows.append({"shape": name, "n": n, "phi": e.packing_fraction(),
                         "collisions_per_s": r, "us_per_collision": us, "ratio": us / ref[0],
                         "cpu_us_per_collision": us_cpu, "cpu_ratio": us_cpu / ref[1],
                         "setup_s": t_setup, "setup_collisions": c_setup, "load": load})
            if args.json:
                with open(args.json, "w") as fh:
                    json.dump(rows, fh, indent=1)
    if not args.skip_jam:
        t0 = time.perf_counter()
        pk, c, f, st = generate_packing(args.jam_n, 2, ratio=2.0, mixture="binary",
                                        target_pressure=1e6, rng=1, check=False)
        wall = time.perf_counter() - t0
        print(f"\nN = {args.jam_n} binary ellipses a = 2 to p = 1e6: {wall:.1f} s wall, "
              f"{st['collisions']} collisions, phi = {st['phi']:.4f}, Z = {st['z_mean']:.3f}")
        rows.append({"jam_n": args.jam_n, "wall_s": wall, "collisions": st["collisions"],
                     "phi": st["phi"], "z_mean": st["z_mean"], "load": os.getloadavg()[0]})
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
