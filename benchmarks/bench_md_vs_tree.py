"""The MD kernels of this tree against another source tree: bit identity and CPU per collision.

A refactoring of the ellipse/ellipsoid kernels (``jamcert.md._kernels``) must leave the
trajectories bit for bit as they were; this script checks that and times the two trees
in one run (issue 12).  Each measurement runs in a child process of one tree (after a
JIT warm-up there, so compiling is not timed), alternating between the trees:

* ``--ident``: 150 binary ellipses (α = 2) and 150 ellipsoids 1 : 1.22 : 1.5 compressed
  to p = 10³ (seed 1), with the stored-direction bound (``MDEngine.dir_bound``) off and
  on; prints the collision counts and a hash of the final centres and orientations of
  both trees and whether they are identical.
* otherwise: 1000 particles of each shape from the random start for a fixed number of
  collisions (``--collisions``), ``--reps`` alternating runs per tree, CPU µs per
  collision (``time.process_time`` of ``generate_packing``) and their ratio.

Run:  python3 benchmarks/bench_md_vs_tree.py --other OTHER/src [--ident]
      [--reps 2] [--collisions 5e5] [--cases ellipses ellipsoids]

OTHER/src is e.g. ``git archive <commit> src | tar -x -C OTHER``; this tree is the
``src`` next to this script.  Timings are CPU time on whatever else the machine runs:
compare the ratios of one run.
"""

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "src")
CASES = {"ellipses": dict(dim=2, ratio=2.0, mixture="binary"),
         "ellipsoids": dict(dim=3, semiaxes=[1.5, 1.22, 1.0], mixture="mono")}


def child(case, n, pressure, seed, on, max_collisions):
    from jamcert.md import MDEngine, generate_packing

    MDEngine.dir_bound = on
    kw = dict(CASES[case])
    d = kw.pop("dim")
    generate_packing(20, d, target_pressure=10.0, rng=0, final_collisions=10, check=False, **kw)
    c0 = time.process_time()
    pk, _, _, st = generate_packing(n, d, target_pressure=pressure, rng=seed, check=False,
                                    max_collisions=max_collisions, final_collisions=0, **kw)
    cpu = time.process_time() - c0
    digest = hashlib.sha256(pk.centers.tobytes() + pk.orientations.tobytes()).hexdigest()
    return dict(collisions=st["collisions"], us=1e6 * cpu / st["collisions"],
                hash=digest[:16])


def run_in(src, *args):
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, __file__, "--child"] + [str(a) for a in args],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main():
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        case, n, p, seed, on, mc = sys.argv[2:8]
        print(json.dumps(child(case, int(n), float(p), int(seed), on == "1",
                               None if mc == "none" else int(float(mc)))))
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--other", required=True, help="the other tree's src directory")
    ap.add_argument("--ident", action="store_true", help="bit identity at N = 150")
    ap.add_argument("--reps", type=int, default=2)
    ap.add_argument("--collisions", type=float, default=5e5)
    ap.add_argument("--cases", nargs="+", default=list(CASES))
    args = ap.parse_args()
    trees = {"this": HERE, "other": args.other}
    if args.ident:
        print("| shape | N | bound | collisions (this, other) | hash (this, other) | identical |")
        print("|---|---|---|---|---|---|")
        for case in args.cases:
            for on in (0, 1):
                r = {t: run_in(src, case, 150, 1e3, 1, on, "none") for t, src in trees.items()}
                same = (r["this"]["collisions"] == r["other"]["collisions"]
                        and r["this"]["hash"] == r["other"]["hash"])
                print(f"| {case} | 150 | {'on' if on else 'off'} | {r['this']['collisions']}, "
                      f"{r['other']['collisions']} | {r['this']['hash']}, {r['other']['hash']} "
                      f"| {same} |", flush=True)
        return
    print(f"1000 particles, {args.collisions:g} collisions from the random start toward "
          "p = 10³, seed 1; CPU µs per collision\n")
    print("| shape | bound | tree | collisions | CPU µs (runs) | hash |\n|---|---|---|---|---|---|")
    for case in args.cases:
        for on in (0, 1):
            res = {t: [] for t in trees}
            for _ in range(args.reps):
                for t, src in trees.items():
                    res[t].append(run_in(src, case, 1000, 1e3, 1, on, args.collisions))
            for t in trees:
                print(f"| {case} | {'on' if on else 'off'} | {t} | {res[t][0]['collisions']} | "
                      + ", ".join(f"{x['us']:.2f}" for x in res[t])
                      + f" | {res[t][0]['hash']} |", flush=True)
            ratios = ", ".join(f"{a['us'] / b['us']:.3f}" for a, b in zip(res["this"], res["other"]))
            print(f"| | | this/other | | {ratios} | |", flush=True)


if __name__ == "__main__":
    main()
