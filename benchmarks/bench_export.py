"""Benchmark: the exports of jamcert.export against the certificate they export.

A periodic rectangular lattice of nx × ny ellipses (jamcert.scenes, several self-stresses
and many floppy modes) is certified, then laid out (`analysis_tables`, with and without
the floppy modes' dense SVD) and written in every format; printed per step: seconds (best
of ``--repeat``), the file size, and the ratio to the certify time measured in the same run.
A second opinion on the certificate's own self-stress (as a contacts CSV) is timed too.

    PYTHONPATH=src python3 benchmarks/bench_export.py --n 10 20 --repeat 3
"""

from __future__ import annotations

import argparse
import os
import tempfile

from bench_io_formats import best  # the same best-of-repeat timer (this folder is on sys.path)

from jamcert import certify
from jamcert.export import analysis_tables, export_analysis, read_forces, second_opinion
from jamcert.scenes import periodic_rectangular_lattice


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[10, 20])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    certify(periodic_rectangular_lattice(4, 4))  # JIT warm-up outside the timings
    print(f"{'lattice':>8} {'N':>5} {'M':>5} {'N_f':>5} {'step':<22} {'seconds':>9} {'KiB':>8} "
          f"{'/certify':>9}")
    for n in args.n:
        p = periodic_rectangular_lattice(n, n)
        tc, cert = best(lambda p=p: certify(p), args.repeat)
        head = f"{n}x{n:<6} {p.n:>5} {cert.n_contacts:>5} {cert.n_dof:>5}"
        print(f"{head} {'certify':<22} {tc:9.3f} {'':>8} {1.0:9.2f}")
        tf, full = best(lambda p=p, cert=cert: analysis_tables(p, cert), args.repeat)
        print(f"{head} {'tables + floppy SVD':<22} {tf:9.3f} {'':>8} {tf / tc:9.2f}")
        tt, a = best(lambda p=p, cert=cert: analysis_tables(p, cert, floppy=False), args.repeat)
        print(f"{head} {'tables, no modes':<22} {tt:9.3f} {'':>8} {tt / tc:9.2f}")
        with tempfile.TemporaryDirectory() as tmp:
            for name in ("contacts.csv", "particles.csv", "modes.csv", "npz", "graphml", "vtp", "gsd"):
                path = os.path.join(tmp, "x." + name)
                src = full if name in ("npz", "modes.csv") else a
                tw, _ = best(lambda path=path, src=src: export_analysis(src, path), args.repeat)
                kib = os.path.getsize(path) / 1024
                print(f"{head} {'write ' + name:<22} {tw:9.3f} {kib:8.0f} {tw / tc:9.2f}")
            path = os.path.join(tmp, "x.contacts.csv")
            ts, r = best(lambda path=path, p=p, cert=cert: second_opinion(p, read_forces(path), cert),
                         args.repeat)
            print(f"{head} {'second opinion (csv)':<22} {ts:9.3f} {'':>8} {ts / tc:9.2f}"
                  f"   cosine {r.cosine:.15f}, residual {r.residual:.2g}")


if __name__ == "__main__":
    main()
