"""Seed-to-seed scatter of MD packings of binary ellipses, and their certificates.

For each aspect ratio α, size N and seed, runs

    generate_packing(N, 2, ratio=α, mixture="binary", target_pressure=p, rng=seed)
    jamcert.certify(packing, rank_rtol=RTOL)

saves the packing (``OUT/ellipses_a{α}_n{N}_s{seed}.json``, with its backbone contacts,
so it can be re-certified), the forces (``..._forces.npy``) and the certificate
(``..._cert.json``), and appends one row per run to ``OUT/results.json`` (rewritten
after every run, so an interrupted sweep keeps what it finished). It prints the raw
per-seed table, the mean ± sample standard deviation (ddof = 1) of φ_J, Z̄ and the
number of rattlers per (α, N), and the count of verdicts, all in markdown. α = 1 is
binary disks.

Run:  PYTHONPATH=src python3 benchmarks/md_seed_stats.py [--ratios 1 1.1 1.5 2]
      [--seeds 1 2 3 4 5] [--n 100] [--pressure 1e6] [--rank-rtol 1e-3]
      [--out /tmp/seedstats] [--report]

``--report`` runs nothing and prints the tables for every row in ``OUT/results.json``
(e.g. after separate N = 100 and N = 200 sweeps into the same directory).
"""

import argparse
import json
import os
import time
from collections import Counter

import numpy as np

import jamcert
from jamcert.md import generate_packing


def tag(ratio, n, seed):
    return f"ellipses_a{ratio:g}_n{n}_s{seed}"


def run_one(ratio, n, seed, pressure, rank_rtol, out):
    t0 = time.perf_counter()
    packing, contacts, forces, st = generate_packing(n, 2, ratio=ratio, mixture="binary",
                                                     target_pressure=pressure, rng=seed)
    wall = time.perf_counter() - t0
    load_gen = os.getloadavg()[0]
    base = os.path.join(out, tag(ratio, n, seed))
    jamcert.save_packing(packing, base + ".json")
    np.save(base + "_forces.npy", forces)
    t1 = time.perf_counter()
    cert = jamcert.certify(packing, rank_rtol=rank_rtol)
    t_cert = time.perf_counter() - t1
    cert.save(base + "_cert.json")
    f = lambda x: None if x is None else float(x)  # noqa: E731
    return {
        "ratio": ratio, "n": n, "seed": seed, "pressure_target": pressure,
        "phi": f(st["phi"]), "z_mean": f(st["z_mean"]), "n_rattlers": int(st["n_rattlers"]),
        "n_contacts": int(st["n_contacts"]), "residual_rel": f(st["residual_rel"]),
        "correlation": f(st["correlation"]), "sigma_min": f(st["sigma_min"]),
        "collisions": int(st["collisions"]), "wall_s": wall,
        "compression_s": f(st["compression_time"]), "converged": bool(st["converged"]),
        "pressure_final": f(st["pressure_final"]), "load_gen": load_gen,
        "rank_rtol": rank_rtol, "verdict": cert.verdict, "order": cert.order,
        "evidence": cert.evidence, "reason": cert.reason, "max_eig_HV": f(cert.max_eig_HV),
        "n_floppy": cert.n_floppy, "n_stresses": cert.n_stresses, "certify_s": t_cert,
        "load_cert": os.getloadavg()[0], "file": base + ".json",
    }


def fmt(x, spec):
    return "—" if x is None else format(x, spec)


def raw_table(rows):
    lines = ["| α | N | seed | φ_J | Z̄ | rattlers | ‖Af‖/‖\\|A\\|f‖ | corr | collisions "
             "| wall s | load | certify (rtol) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        v = r["verdict"] + (f" (order {r['order']}, {r['evidence']})" if r["order"] else
                            f" ({r['evidence']})" if r["evidence"] else "")
        lines.append(
            f"| {r['ratio']:g} | {r['n']} | {r['seed']} | {r['phi']:.4f} | {r['z_mean']:.3f} "
            f"| {r['n_rattlers']} | {fmt(r['residual_rel'], '.2e')} "
            f"| {fmt(r['correlation'], '.4f')} | {r['collisions'] / 1e6:.2f}e6 "
            f"| {r['wall_s']:.0f} | {r['load_gen']:.1f} | {v} ({r['rank_rtol']:g}) |")
    return "\n".join(lines)


def ms(vals, spec):
    a = np.asarray(vals, dtype=float)
    if a.size < 2:
        return f"{a.mean():{spec}} (one seed)"
    return f"{a.mean():{spec}} ± {a.std(ddof=1):{spec}}"


def summary_table(rows):
    groups = {}
    for r in rows:
        groups.setdefault((r["n"], r["ratio"]), []).append(r)
    lines = ["| α | N | seeds | φ_J | Z̄ | rattlers | verdicts (rtol) |",
             "|---|---|---|---|---|---|---|"]
    for (n, ratio), g in sorted(groups.items()):
        cnt = Counter(r["verdict"] + (f" o{r['order']}" if r["order"] else "") for r in g)
        verd = ", ".join(f"{k} ×{v}" for k, v in sorted(cnt.items()))
        rt = sorted({r["rank_rtol"] for r in g})
        lines.append(
            f"| {ratio:g} | {n} | {len(g)} | {ms([r['phi'] for r in g], '.4f')} "
            f"| {ms([r['z_mean'] for r in g], '.3f')} "
            f"| {ms([r['n_rattlers'] for r in g], '.1f')} "
            f"| {verd} ({', '.join(f'{x:g}' for x in rt)}) |")
    return "\n".join(lines)


def report(rows):
    print("\nPer seed:\n")
    print(raw_table(rows))
    print("\nMean ± sample standard deviation (ddof = 1) over seeds:\n")
    print(summary_table(rows))
    odd = [r for r in rows if r["verdict"] != "jammed"]
    if odd:
        print("\nNot 'jammed':\n")
        for r in odd:
            print(f"- α = {r['ratio']:g}, N = {r['n']}, seed {r['seed']}: {r['verdict']} "
                  f"(order {r['order']}, {r['evidence']}): {r['reason']}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ratios", type=float, nargs="+", default=[1.0, 1.1, 1.5, 2.0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--n", type=int, nargs="+", default=[100])
    ap.add_argument("--pressure", type=float, default=1e6)
    ap.add_argument("--rank-rtol", type=float, default=1e-3)
    ap.add_argument("--out", default="/tmp/seedstats")
    ap.add_argument("--report", action="store_true",
                    help="print the tables for OUT/results.json and exit")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    res_path = os.path.join(args.out, "results.json")
    allrows = []
    if os.path.exists(res_path):
        with open(res_path) as fh:
            allrows = json.load(fh)
    if args.report:
        report(allrows)
        return
    done = []
    for n in args.n:
        for ratio in args.ratios:
            for seed in args.seeds:
                r = run_one(ratio, n, seed, args.pressure, args.rank_rtol, args.out)
                key = (r["ratio"], r["n"], r["seed"], r["pressure_target"], r["rank_rtol"])
                allrows = [x for x in allrows if (x["ratio"], x["n"], x["seed"],
                                                  x["pressure_target"], x["rank_rtol"]) != key]
                allrows.append(r)
                done.append(r)
                with open(res_path + ".tmp", "w") as fh:
                    json.dump(allrows, fh, indent=1)
                os.replace(res_path + ".tmp", res_path)
                print(f"α = {ratio:g} N = {n} seed {seed}: φ = {r['phi']:.4f} "
                      f"Z = {r['z_mean']:.3f} rattlers {r['n_rattlers']} "
                      f"{r['collisions']} coll {r['wall_s']:.0f} s (load {r['load_gen']:.1f}) "
                      f"-> {r['verdict']} order {r['order']} ({r['certify_s']:.1f} s)",
                      flush=True)
    report(done)


if __name__ == "__main__":
    main()
