"""Benchmark: the snap against the certificate, on packings of our generator and of another tool.

For each packing the script times `jamcert.snap_to_contact` with the MD contact list
(``method="auto"``: Newton, then the LP chain, then the SQP) and without it (the
contacts proposed from the gaps, the LP chain), then `jamcert.certify` of the snapped
packing, and prints one markdown row per snap: method, LPs/QPs/Newton steps, contacts
added and dropped, the largest move (smallest semiaxes), the size gain, the verdict,
both times (wall and CPU) and their ratio (the issue's goal: snap ≤ 20× the certificate).

Packings of our generator are made once and cached outside the repository (``--cache``,
default ``~/.cache/jamcert-bench/snap``).  With ``--anchor PATH`` (the binary of the
public C++ code VasiliBaranov/packing-generation, built outside the repository) it also
makes mono-sphere packings by that code's ``-fba`` then ``-ls`` route, scales their
diameters as its README says (`jamcert.io.packing_generation`) and snaps them without a
contact list.  The 500-sphere file of that code in tests/data is always included.

    python3 benchmarks/bench_snap.py                       # N = 100, p = 1e4 1e6 1e9, 4 shapes
    python3 benchmarks/bench_snap.py --n 1000 --shapes spheres disks --pressures 1e6
    python3 benchmarks/bench_snap.py --anchor /path/PackingGeneration.exe --anchor-n 500 1000
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import tempfile
import time
import warnings

import numpy as np

import jamcert
from jamcert.io import read_packing, save_packing
from jamcert.io.packing_generation import load_packing_generation

HERE = os.path.dirname(os.path.abspath(__file__))
PG_DATA = os.path.join(HERE, os.pardir, "tests", "data", "packing-generation-500")

#: shape name -> generate_packing keywords (the issue's four kinds)
SHAPES = {
    "disks": dict(dim=2, ratio=1.0, mixture="binary"),
    "spheres": dict(dim=3, ratio=1.0, mixture="mono"),
    "ellipses": dict(dim=2, ratio=1.5, mixture="binary"),
    "ellipsoids": dict(dim=3, ratio=1.5, mixture="mono"),
}


def _timed(fn, *args, **kw):
    t, c = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            out = fn(*args, **kw)
        except jamcert.JamcertError as exc:
            out = exc
    return out, time.perf_counter() - t, time.process_time() - c


def our_packing(cache, shape, n, pressure, seed):
    """(packing with its MD contacts, MD forces), generated once and cached."""
    from jamcert.md import generate_packing

    name = os.path.join(cache, f"{shape}-n{n}-p{pressure:g}-s{seed}")
    if not os.path.exists(name + ".json"):  # (a file of `jamcert generate` may be put there)
        kw = dict(SHAPES[shape])
        dim = kw.pop("dim")
        t = time.perf_counter()
        packing, contacts, forces, _ = generate_packing(n, dim, target_pressure=pressure,
                                                        rng=seed, **kw)
        print(f"[generated {os.path.basename(name)} in {time.perf_counter() - t:.0f} s]", flush=True)
        np.save(name + ".forces.npy", forces)
        save_packing(packing.replace(contacts=contacts), name + ".json")
    forces = np.load(name + ".forces.npy") if os.path.exists(name + ".forces.npy") else None
    return read_packing(name + ".json").packing, forces


def anchor_packing(binary, cache, n, seed):
    """Mono spheres by the packing-generation code (-fba, then -ls), read with its scaling."""
    out = os.path.join(cache, f"anchor-n{n}-s{seed}")
    if not os.path.exists(os.path.join(out, "packing.xyzd")):
        work = tempfile.mkdtemp(dir=cache)
        side = (n * np.pi / 6 / 0.64) ** (1 / 3)  # the theoretical density of its README
        conf = ("Particles count: {n}\nPacking size: {L!r} {L!r} {L!r}\nGeneration start: {start}\n"
                "Seed: {seed}\nSteps to write: 100000000\nBoundaries mode: 1\n"
                "Contraction rate: 1.328910e-002\n")
        t = time.perf_counter()
        for start, flag in ((1, "-fba"), (0, "-ls")):
            with open(os.path.join(work, "generation.conf"), "w") as fh:
                fh.write(conf.format(n=n, L=side, start=start, seed=seed))
            nfo = os.path.join(work, "packing.nfo")
            if os.path.exists(nfo):  # the code skips a folder that has one
                os.remove(nfo)
            subprocess.run([binary, flag], cwd=work, check=True, stdout=subprocess.DEVNULL)
        print(f"[anchor made {n} spheres in {time.perf_counter() - t:.1f} s]", flush=True)
        os.replace(work, out)
    return load_packing_generation(out)


def snap_row(label, packing, forces):
    """Snap (with ``forces`` as the start when given) and certify; one table row."""
    res, ws, cs = _timed(jamcert.snap_to_contact, packing, forces=forces)
    if isinstance(res, Exception):
        return f"| {label} | failed: {str(res)[:160]} | | | | | | | {ws:.2f} ({cs:.2f}) | | |"
    cert, wc, cc = _timed(jamcert.certify, res.packing)
    verdict = cert if isinstance(cert, Exception) else f"{cert.verdict} {cert.order or ''}"
    steps = (f"{res.lp_iterations} LP" if res.method == "lp" else
             f"{res.sqp_iterations} QP" if res.method == "sqp" else "")
    return (f"| {label} | {res.method} | {steps} {res.iterations} N | +{len(res.added)}/−{len(res.dropped)} "
            f"| {res.max_translation:.2g} | {res.scale - 1:.2g} | {verdict} | "
            f"{len(res.packing.contacts)} | {ws:.2f} ({cs:.2f}) | {wc:.2f} ({cc:.2f}) | {ws / wc:.1f} |")


HEADER = ("| packing | method | LPs/QPs, Newton | +/− | max move | scale − 1 | certify | contacts "
          "| snap s wall (cpu) | certify s wall (cpu) | snap/certify |\n"
          "|---|---|---|---|---|---|---|---|---|---|---|")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="*", default=list(SHAPES), choices=list(SHAPES))
    ap.add_argument("--n", type=int, nargs="*", default=[100])
    ap.add_argument("--pressures", type=float, nargs="*", default=[1e4, 1e6, 1e9])
    ap.add_argument("--seeds", type=int, nargs="*", default=[1])
    ap.add_argument("--no-list", action="store_true", help="also snap each without its contact list")
    ap.add_argument("--cache", default=os.path.expanduser("~/.cache/jamcert-bench/snap"))
    ap.add_argument("--anchor", help="path to the packing-generation binary (PackingGeneration.exe)")
    ap.add_argument("--anchor-n", type=int, nargs="*", default=[500, 1000])
    args = ap.parse_args(argv)
    os.makedirs(args.cache, exist_ok=True)
    print(HEADER, flush=True)
    print(snap_row("packing-generation 500 (tests/data), no list", load_packing_generation(PG_DATA),
                   None), flush=True)
    if args.anchor:
        if not shutil.which(args.anchor) and not os.path.exists(args.anchor):
            ap.error(f"--anchor: no such binary {args.anchor!r}")
        for n in args.anchor_n:
            for seed in args.seeds:
                p = anchor_packing(os.path.abspath(args.anchor), args.cache, n, seed)
                print(snap_row(f"packing-generation {n} s{seed}, no list", p, None), flush=True)
    for shape in args.shapes:
        for n in args.n:
            for p in args.pressures:
                for seed in args.seeds:
                    packing, forces = our_packing(args.cache, shape, n, p, seed)
                    label = f"{shape} {n} p={p:g} s{seed}"
                    print(snap_row(label + ", MD list", packing, forces), flush=True)
                    if args.no_list:
                        print(snap_row(label + ", no list", packing.replace(contacts=None), None),
                              flush=True)


if __name__ == "__main__":
    main()
