"""Benchmark: writing and reading a packing in every format of jamcert.io.FORMATS.

A periodic packing of N ellipsoids (random centres, orientations and semiaxes in a
triclinic box of HOOMD/LAMMPS form; geometry only, it is not certified) is written and
read back in each format; printed per format: the file size, seconds to write and read,
and the ratio of each to the native JSON's, measured in the same run (best of ``--repeat``).
Every read is checked against the written packing (max |Δ centre|).

    PYTHONPATH=src python3 benchmarks/bench_io_formats.py --n 10000 --repeat 3
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
import warnings

import numpy as np

from jamcert.errors import InputWarning
from jamcert.io import FORMATS, read_packing, write_packing
from jamcert.packing import Packing


def packing(n, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    side = (n * 8.0) ** (1 / 3)
    box = np.array([[side, 0, 0], [0.1 * side, side, 0], [-0.05 * side, 0.2 * side, side]])
    return Packing(3, rng.uniform(0, 1, (n, 3)) @ box, rng.uniform(0.5, 1.0, (n, 3)), q, box=box)


def best(f, repeat):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    p = packing(args.n)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, fmt in FORMATS.items():
            if name == "xyzd":
                continue  # spheres in diag boxes only
            path = os.path.join(tmp, "p" + fmt.extensions[0])
            tw, _ = best(lambda path=path, name=name: write_packing(p, path, name), args.repeat)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", InputWarning)
                tr, q = best(lambda path=path: read_packing(path).packing, args.repeat)
            err = float(np.abs(q.centers - p.centers).max())
            rows.append((name, os.path.getsize(path), tw, tr, err))
    ref_w, ref_r = rows[0][2], rows[0][3]
    print(f"N = {args.n} ellipsoids, periodic triclinic box; best of {args.repeat}")
    print(f"{'format':<12} {'bytes':>11} {'write s':>9} {'x json':>7} {'read s':>9} {'x json':>7} "
          f"{'max |dr|':>9}")
    for name, size, tw, tr, err in rows:
        print(f"{name:<12} {size:>11,d} {tw:>9.4f} {tw / ref_w:>7.2f} {tr:>9.4f} {tr / ref_r:>7.2f} "
              f"{err:>9.1e}")


if __name__ == "__main__":
    main()
