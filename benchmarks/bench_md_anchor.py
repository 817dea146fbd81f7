"""Side by side: jamcert's generator against the packing-generation C++ code (spheres).

The anchor is VasiliBaranov/packing-generation (public, MIT), built outside this
repository (``cd _Release && make``).  For each N it runs, in one process of this
script, the anchor's route from its README — ``-fba`` (force-biased, collision-free
densification of a Poisson start in a box of nominal density ``--nominal-density``),
then ``-ls`` (Lubachevsky–Stillinger until its reduced pressure exceeds 10¹²) — and
jamcert's ``generate_packing`` for mono spheres to the same final pressure, and prints
a markdown table:

* CPU s: the anchor's own "Time:" lines of ``-fba`` plus ``-ls`` (``clock()``, CPU
  seconds; its final "contraction energies" post-processing is excluded); jamcert's
  CPU seconds (``time.process_time``) of ``generate_packing`` with a measurement run of
  one collision per particle (the contact network, which the anchor does not build,
  is left out: the spheres' rows give no Z̄); the ratio is taken on these;
* wall s: the anchor's two processes as a whole (post-processing included) and
  jamcert's call: on a shared machine these include waiting for a core;
* events/particle: the anchor counts every event it processes (20 per particle per
  step: collisions and its cell/neighbour events); jamcert's events are its heap pops
  (collisions, transfers, re-predictions), counted only with the profile counters;
* collisions/particle and collisions/s (jamcert: compression only);
* φ_J: the final packing fraction (anchor: 1 − "Final Porosity" of ``packing.nfo``);
* ratio: jamcert's CPU time over the anchor's.

Without ``--anchor`` only jamcert runs and the anchor's numbers recorded in
docs/md.md (``RECORDED``) are printed beside it.  ``--others`` adds jamcert's rates for
binary disks, binary ellipses (α = 2) and ellipsoids 1 : 1.22 : 1.5 (α = 1.5, β = 1/2)
at ``--others-n`` (with the full measurement run), and their CPU time over the anchor's
spheres of the same N and seed in the same run (issue 12: ellipsoids within 10×).

Run:  PYTHONPATH=src python3 benchmarks/bench_md_anchor.py
      [--anchor /path/to/PackingGeneration.exe] [--sizes 1000] [--large] [--seeds 1]
      [--pressure 1e12] [--contraction 1e-2] [--others] [--others-n 200]
      [--others-pressure 1e6] [--others-shapes disks ellipses ellipsoids] [--workdir DIR]

``--large`` adds N = 10⁴.  The timings are wall times on whatever the machine is doing:
compare only rows of one run.
"""

import argparse
import math
import os
import re
import subprocess
import tempfile
import time

from jamcert.md import generate_packing

#: The anchor's numbers as recorded in docs/md.md (measured by this script with
#: --anchor on 2026-12-17; key (N, seed): CPU s of -fba + -ls, wall s of its two
#: processes, events, φ_J, final pressure).  Shared 2-core machine.
RECORDED = {
    (1000, 1): {"cpu": 13.7, "wall": 26.1, "events": 2680 * 1000, "phi": 0.6416,
                "pressure": 1.1e12},
    (1000, 2): {"cpu": 14.4, "wall": 98.8, "events": 2660 * 1000, "phi": 0.6413,
                "pressure": 1.0e12},
    (1000, 3): {"cpu": 15.3, "wall": 33.5, "events": 2880 * 1000, "phi": 0.6405,
                "pressure": 1.1e12},
    (10000, 1): {"cpu": 286.4, "wall": 959.4, "events": 2740 * 10000, "phi": 0.6405,
                 "pressure": 1.2e12},
}

#: --others: key → (name, generator keywords)
OTHERS = {
    "disks": ("binary disks", dict(dim=2, ratio=1.0, mixture="binary")),
    "ellipses": ("binary ellipses α = 2", dict(dim=2, ratio=2.0, mixture="binary")),
    "ellipsoids": ("ellipsoids 1 : 1.22 : 1.5", dict(dim=3, ratio=1.5, beta=0.5, mixture="mono")),
}

CONF = """Particles count: {n}
Packing size: {L!r} {L!r} {L!r}
Generation start: {start}
Seed: {seed}
Steps to write: 1000
Boundaries mode: 1
Contraction rate: {rate:g}
"""


def _anchor_stage(exe, folder, option, n, L, seed, rate, start):
    with open(os.path.join(folder, "generation.conf"), "w") as fh:
        fh.write(CONF.format(n=n, L=L, start=start, seed=seed, rate=rate))
    nfo = os.path.join(folder, "packing.nfo")
    if os.path.exists(nfo):  # the anchor skips folders that have one
        os.remove(nfo)
    t0 = time.perf_counter()
    out = subprocess.run([exe, option], cwd=folder, capture_output=True, text=True,
                         check=True).stdout
    wall = time.perf_counter() - t0  # includes its post-processing
    m = re.search(r"Time: ([0-9.eE+-]+) s, iterations are (\d+)", out)
    if m is None:
        raise RuntimeError(f"anchor {option}: no final 'Time: ... s, iterations' line")
    with open(nfo) as fh:
        por = float(re.search(r"Final Porosity: ([0-9.eE+-]+)", fh.read()).group(1))
    pressures = re.findall(r"reduced pressure: ([0-9.eE+-]+)", out)
    return {"time": float(m.group(1)), "iterations": int(m.group(2)), "wall": wall,
            "phi": 1.0 - por, "pressure": float(pressures[-1]) if pressures else None}


def run_anchor(exe, n, seed, rate, nominal, workdir):
    """The anchor's -fba then -ls for N mono spheres of diameter 1; its numbers."""
    L = (n * math.pi / 6.0 / nominal) ** (1.0 / 3.0)
    folder = tempfile.mkdtemp(prefix=f"anchor_{n}_{seed}_", dir=workdir)
    fba = _anchor_stage(exe, folder, "-fba", n, L, seed, rate, start=1)
    ls = _anchor_stage(exe, folder, "-ls", n, L, seed, rate, start=0)
    events = 20 * n * ls["iterations"]  # LubachevsckyStillingerStep: 20 events per particle
    return {"cpu": fba["time"] + ls["time"], "events": events, "phi": ls["phi"],
            "pressure": ls["pressure"], "phi_fba": fba["phi"], "wall": fba["wall"] + ls["wall"]}


def run_jamcert(n, seed, pressure, network=False, **kw):
    """jamcert's generator; without ``network`` the measurement run is 1 collision per
    particle (so the CPU time is the compression's)."""
    kw = dict(kw) or dict(dim=3, ratio=1.0, mixture="mono")
    dim = kw.pop("dim")
    t0, c0 = time.perf_counter(), time.process_time()
    _, _, _, st = generate_packing(n, dim, target_pressure=pressure, rng=seed, check=False,
                                   final_collisions=None if network else n, **kw)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    prof = st["profile"]
    return {"cpu": cpu, "wall": wall, "collisions": st["compression_collisions"],
            "events": prof.get("heap_pops"), "phi": st["phi"], "pressure": st["pressure"],
            "pressure_final": st["pressure_final"], "z": st["z_mean"]}


def _row(code, n, seed, r, ratio=""):
    ev = f"{r['events'] / n:,.0f}" if r.get("events") else "—"
    coll = f"{r['collisions'] / n:,.0f}" if r.get("collisions") else "—"
    rate = (f"{r['collisions'] / r['cpu']:.3g}" if r.get("collisions")
            else f"{r['events'] / r['cpu']:.3g} (events)" if r.get("events") else "—")
    cpu = f"{r['cpu']:.1f}" if r.get("cpu") is not None else "—"
    wall = f"{r['wall']:.1f}" if r.get("wall") is not None else "—"
    phi = f"{r['phi']:.4f}" if r.get("phi") is not None else "—"
    p = f"{r['pressure']:.2g}" if r.get("pressure") is not None else "—"
    return (f"| {code} | {n} | {seed} | {cpu} | {wall} | {ev} | {coll} | {rate} | {p} | {phi} "
            f"| {ratio} |")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--anchor", default=None, help="path to the anchor's PackingGeneration.exe")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000])
    ap.add_argument("--large", action="store_true", help="add N = 10^4")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1])
    ap.add_argument("--pressure", type=float, default=1e12)
    ap.add_argument("--contraction", type=float, default=1e-2,
                    help="the anchor's contraction rate (-fba and -ls)")
    ap.add_argument("--nominal-density", type=float, default=0.5,
                    help="the anchor's box: N spheres of diameter 1 at this density")
    ap.add_argument("--others", action="store_true")
    ap.add_argument("--others-n", type=int, default=200)
    ap.add_argument("--others-pressure", type=float, default=1e6)
    ap.add_argument("--others-shapes", nargs="+", choices=list(OTHERS), default=list(OTHERS))
    ap.add_argument("--workdir", default=None)
    args = ap.parse_args()
    sizes = list(args.sizes) + ([10000] if args.large and 10000 not in args.sizes else [])
    generate_packing(20, 3, target_pressure=10.0, rng=0, final_collisions=10)  # JIT warm-up
    print(f"mono spheres to p = {args.pressure:g}; anchor contraction rate "
          f"{args.contraction:g}, nominal density {args.nominal_density}; load "
          f"{os.getloadavg()[0]:.1f}\n")
    print("| code | N | seed | CPU s | wall s | events/particle | collisions/particle | "
          "collisions/CPU s | p | φ_J | jamcert/anchor (CPU) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    anchor_cpu = {}  # (N, seed) → the anchor's sphere CPU s in this run (or recorded)
    for n in sizes:
        for seed in args.seeds:
            if args.anchor:
                a = run_anchor(args.anchor, n, seed, args.contraction, args.nominal_density,
                               args.workdir)
                src = "anchor"
            else:
                a = RECORDED.get((n, seed))
                src = "anchor (recorded)"
            j = run_jamcert(n, seed, args.pressure)
            if a and a.get("cpu"):
                anchor_cpu[n, seed] = a["cpu"]
                print(_row(src, n, seed, a), flush=True)
                ratio = f"{j['cpu'] / a['cpu']:.2f}"
            else:
                ratio = "—"
            print(_row("jamcert", n, seed, j, ratio), flush=True)
    if args.others:
        # the last column: CPU s over the anchor's for N spheres of the same seed (issue 12:
        # ellipsoids within 10x), when the anchor ran (or was recorded) at that N
        print(f"\njamcert alone, to p = {args.others_pressure:g} with the full measurement run "
              f"(contact network), N = {args.others_n}\n")
        print("| shape | N | seed | CPU s | wall s | events/particle | collisions/particle | "
              "collisions/CPU s | p | φ_J | Z̄ | ÷ anchor's spheres (CPU) |")
        print("|---|---|---|---|---|---|---|---|---|---|---|---|")
        for key in args.others_shapes:
            name, kw = OTHERS[key]
            for seed in args.seeds:
                j = run_jamcert(args.others_n, seed, args.others_pressure, network=True, **kw)
                z = f"{j['z']:.3f}" if j["z"] is not None else "—"
                a = anchor_cpu.get((args.others_n, seed))
                vs = f"{j['cpu'] / a:.2f}" if a else "—"
                print(_row(name, args.others_n, seed, j, z) + f" {vs} |", flush=True)


if __name__ == "__main__":
    main()
