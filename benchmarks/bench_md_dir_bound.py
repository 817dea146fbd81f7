"""What the stored-direction bound saves per ellipse/ellipsoid collision (issue 12).

Each ellipse/ellipsoid pair search of the MD first evaluates the projection gap along
the pair's normal of its previous search (``_kernels._fixed_gap``, no PW λ solve) and
ends there when that bound proves no contact before the search's end
(``MDEngine.dir_bound``).  This script runs the same compressions (same seeds) with
the bound on and off, each in its own child process of this source tree, alternating,
and prints CPU µs per collision, collisions per CPU second, the kernels' counters per
collision (pair searches, PW evaluations = CA steps, stored-direction tests and skips)
and the packings' φ and Z̄ (Z̄ only at p ≥ ``MD_CONTACT_NETWORK_MIN_PRESSURE``).

Run:  PYTHONPATH=src python3 benchmarks/bench_md_dir_bound.py [--cases ellipses ellipsoids]
      [--n 150 1000] [--pressure 1e4] [--seeds 1 2]

Timings are CPU time (``time.process_time``) of ``generate_packing`` with its
measurement run (20 N collisions at fixed density), after a JIT warm-up in each child.

``--micro`` first prints the CPU cost of one PW evaluation (``_pair_scalars``: λ solve,
ζ, ḟ; cold λ and warm from the previous one) and of one stored-direction test
(``_fixed_gap``) in a compiled loop over random near-contact pairs, to split the time
per collision into its PW part and the rest.
"""

import argparse
import json
import os
import subprocess
import sys
import time

CASES = {
    "ellipses": dict(dim=2, ratio=2.0, mixture="binary"),
    "ellipsoids": dict(dim=3, semiaxes=[1.5, 1.22, 1.0], mixture="mono"),
}
LABEL = {"ellipses": "binary ellipses α = 2", "ellipsoids": "ellipsoids 1 : 1.22 : 1.5"}
COUNTERS = ("pair_times", "ca_searches", "ca_steps", "dir_tests", "dir_skips")


def run_one(case, n, pressure, seed, on):
    from jamcert.md import MDEngine, generate_packing

    MDEngine.dir_bound = on
    generate_packing(20, CASES[case]["dim"], target_pressure=10.0, rng=0,
                     final_collisions=10, check=False)
    kw = dict(CASES[case])
    c0 = time.process_time()
    _, _, _, st = generate_packing(n, kw.pop("dim"), target_pressure=pressure, rng=seed,
                                   final_collisions=20 * n, check=False, **kw)
    cpu = time.process_time() - c0
    coll = st["collisions"]
    row = {k: st["profile"][k] / coll for k in COUNTERS}
    row.update(collisions=coll, cpu_us=1e6 * cpu / coll, rate=coll / cpu, phi=st["phi"],
               z=st.get("z_mean") if st.get("contact_network") else None)
    return row


def micro(reps=200):
    """CPU ns per call of ``_pair_scalars`` (cold and warm λ) and ``_fixed_gap``."""
    import numba as nb
    import numpy as np

    from jamcert.md import _kernels as K

    @nb.njit(cache=True)
    def loop(x, v, q, w, a, lam, u, reps, kind):
        n = x.shape[0] // 2
        tloc = np.zeros(x.shape[0])
        sh = np.zeros(x.shape[1])
        acc = 0.0
        for _ in range(reps):
            for p in range(n):
                if kind == 2:
                    acc += K._fixed_gap(x, v, q, w, tloc, a, 0.0, 2 * p, 2 * p + 1, sh, 0.0,
                                        u[p, 0], u[p, 1], u[p, 2])[0]
                else:
                    r = K._pair_scalars(x, v, q, w, tloc, a, 0.0, 2 * p, 2 * p + 1, sh, 0.0,
                                        lam[p] if kind == 1 else -1.0)
                    acc += r[2]
        return acc

    out = {}
    rng = np.random.default_rng(0)
    for dim in (2, 3):
        n = 1000
        one = np.array([2.0, 1.0]) if dim == 2 else np.array([1.5, 1.22, 1.0])
        a = np.tile(one, (2 * n, 1))
        x = np.zeros((2 * n, dim))
        dirn = rng.normal(size=(n, dim))
        dirn /= np.linalg.norm(dirn, axis=1)[:, None]
        x[1::2] = dirn * 2 * one.max() * rng.uniform(0.6, 1.0, (n, 1))
        v = rng.normal(size=(2 * n, dim))
        if dim == 2:
            q = rng.uniform(-np.pi, np.pi, (2 * n, 1))
            w = rng.normal(size=(2 * n, 1))
        else:
            q = rng.normal(size=(2 * n, 4))
            q /= np.linalg.norm(q, axis=1)[:, None]
            w = rng.normal(size=(2 * n, 3))
        lam = np.full(n, -1.0)
        u = np.zeros((n, 3))
        for p in range(n):
            r = K._pair_scalars(x, v, q, w, np.zeros(2 * n), a, 0.0, 2 * p, 2 * p + 1,
                                np.zeros(dim), 0.0, -1.0)
            lam[p] = r[3]
            u[p] = r[6:9]
        for kind, name in ((0, "PW, cold λ"), (1, "PW, warm λ"), (2, "stored direction")):
            loop(x, v, q, w, a, lam, u, 1, kind)
            c0 = time.process_time()
            loop(x, v, q, w, a, lam, u, reps, kind)
            out[(dim, name)] = 1e9 * (time.process_time() - c0) / (reps * n)
    print("| d | call | CPU ns |\n|---|---|---|")
    for (dim, name), ns in out.items():
        print(f"| {dim} | {name} | {ns:.0f} |")
    print(flush=True)


def run_child(case, n, pressure, seed, on):
    out = subprocess.run([sys.executable, __file__, "--child", case, str(n), repr(pressure),
                          str(seed), "1" if on else "0"], env=dict(os.environ),
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        case, n, p, seed, on = sys.argv[2:7]
        print(json.dumps(run_one(case, int(n), float(p), int(seed), on == "1")))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    ap.add_argument("--n", type=int, nargs="+", default=[150, 1000])
    ap.add_argument("--pressure", type=float, default=1e4)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--micro", action="store_true", help="print the per-call costs first")
    args = ap.parse_args()
    if args.micro:
        micro()
    print(f"compression to p = {args.pressure:g} + 20 N collisions at fixed density; "
          "CPU time; counters per collision\n")
    print("| shape | N | seed | bound | collisions | CPU µs | collisions/CPU s | "
          + " | ".join(COUNTERS) + " | φ | Z̄ |")
    print("|---|---|---|---|---|---|---|" + "---|" * len(COUNTERS) + "---|---|")
    for case in args.cases:
        for n in args.n:
            for seed in args.seeds:
                us = {}
                for on in (False, True):
                    r = run_child(case, n, args.pressure, seed, on)
                    us[on] = r["cpu_us"]
                    cells = " | ".join(f"{r[k]:.3g}" for k in COUNTERS)
                    z = "—" if r["z"] is None else f"{r['z']:.3f}"
                    print(f"| {LABEL[case]} | {n} | {seed} | {'on' if on else 'off'} | "
                          f"{r['collisions']:.3g} | {r['cpu_us']:.1f} | {r['rate']:.3g} | "
                          f"{cells} | {r['phi']:.5f} | {z} |", flush=True)
                print(f"| | | | on/off | | {us[True] / us[False]:.2f} |"
                      + " |" * (len(COUNTERS) + 3), flush=True)


if __name__ == "__main__":
    main()
