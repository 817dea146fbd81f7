"""Benchmark: a batch with one process against a pool of workers (and a local Dask cluster).

Two sets of files, written to a temporary folder: many tiny scenes (milliseconds each,
where a worker's start-up — importing numpy, scipy, cvxpy and loading the numba cache,
~4 s measured here — dominates) and fewer periodic rectangular lattices of ellipses
(seconds each, where the pool can pay).  Each set is run by `jamcert.batch.certify_many`
with ``jobs=1`` and each ``--jobs`` value, and with ``--dask`` on a
``distributed.LocalCluster`` of the same size, in one run; the script prints one markdown
row per run: wall time, the sum of the rows' own times, and the ratio of wall times to
``jobs=1``.  A pool starts its workers inside its timed call; the cluster's start is
timed apart and printed in the runner's name.  The verdicts of every run are checked
equal to the one-process run's.

    python3 benchmarks/bench_batch.py                       # 40 scenes, 6 lattices 12x12; jobs 1 2
    JAMCERT_START_METHOD=spawn python3 benchmarks/bench_batch.py   # the pool without the forkserver
    python3 benchmarks/bench_batch.py --lattice 16 --n-lattices 8 --jobs 2 4 --dask
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

from jamcert.batch import certify_many
from jamcert.io import save_packing
from jamcert.scenes import rectangular_lattice, scene

TINY = ("disk_among_three", "rattler_in_cage", "ellipse_among_four", "three_contacts_nonconcurrent",
        "square_lattice_disks", "sphere_among_four", "triangular_lattice_disks")


def write_sets(folder, n_tiny, n_lattices, side):
    tiny = []
    for k in range(n_tiny):
        tiny.append(os.path.join(folder, f"tiny{k:03d}.json"))
        save_packing(scene(TINY[k % len(TINY)]), tiny[-1])
    big = []
    for k in range(n_lattices):  # near the critical ratio, as the paper's Fig. 6 lattices
        big.append(os.path.join(folder, f"lattice{k:02d}.json"))
        save_packing(rectangular_lattice(side, side, 1.2 + 0.1 * k, periodic=True), big[-1])
    return {"tiny scenes": tiny, f"{side}x{side} lattices": big}


def timed(paths, **kw):
    t0 = time.perf_counter()
    rows = certify_many(paths, **kw)
    return time.perf_counter() - t0, rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-tiny", type=int, default=40)
    ap.add_argument("--n-lattices", type=int, default=6)
    ap.add_argument("--lattice", type=int, default=12, help="lattice side (particles per row)")
    ap.add_argument("--jobs", type=int, nargs="*", default=[2])
    ap.add_argument("--dask", action="store_true", help="also on a distributed.LocalCluster")
    args = ap.parse_args(argv)
    print(f"# batch benchmark, {os.cpu_count()} cores (shared unless said otherwise)\n")
    print("| set | runner | packings | wall / s | sum of rows / s | wall vs jobs=1 |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for name, paths in write_sets(folder, args.n_tiny, args.n_lattices, args.lattice).items():
            base, ref = timed(paths, jobs=1)
            runs = [("jobs=1", base, ref)]
            for j in args.jobs:
                runs.append((f"jobs={j}", *timed(paths, jobs=j)))
            if args.dask:
                from distributed import LocalCluster

                j = max(args.jobs)
                t0 = time.perf_counter()
                with LocalCluster(n_workers=j, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
                    up = time.perf_counter() - t0  # not in the row's wall time: said beside it
                    runs.append((f"dask {j}x1 (+{up:.1f} s to start)",
                                 *timed(paths, scheduler=cluster.scheduler_address)))
            for label, wall, rows in runs:
                if [r.get("verdict") for r in rows] != [r.get("verdict") for r in ref]:
                    raise SystemExit(f"{name} {label}: the verdicts differ from jobs=1")
                print(f"| {name} | {label} | {len(rows)} | {wall:.2f} | {sum(r['time'] for r in rows):.2f} "
                      f"| {wall / base:.2f} |")


if __name__ == "__main__":
    main()
