"""``certify(method="auto")`` against the fixed routes (issue 15, item 3; docs/auto.md).

Every packing is certified with ``rigorous=True`` by each route of
`jamcert.pipeline.routes` — ``dense`` (SVD, H_V, pre-stress SDP), ``sparse`` (shift-invert,
H_k, bundle method) and ``auto`` — in one run, and the script checks the issue's three
claims per packing:

- **speed:** auto's CPU time ≤ 2× the fastest fixed route's.  The routes run interleaved,
  ``--repeat`` rounds while a round takes under `REPEAT_BELOW` s, and the best time of each
  counts; BLAS runs on one thread (on two loaded cores its second thread made the same
  SVD 2–10× slower in CPU time, and same-route runs differed by 2×).
- **verdict:** auto's (verdict, order) equals the most accurate route's — the dense one
  where it runs (singular values to ε, the exact H_V test), else sparse;
- **margin:** for a rigorous ``jammed``, auto's certified margin (the proof's lower bound
  on λ_min(H_k)) ≥ 90 % of the best fixed route's.

Two sets: the **tuned** set is the packing set of `speed_vs_accuracy.py` (fixed before the
rules were written) plus two lattices with several self-stresses; the **held-out** set
(other seeds, other scenes) was not used to write the rules — except that its seeds 2 and 3
moved `SPARSE_FIRST_DOF`; seed 4 was added after that change.  MD packings come from
`jamcert.md.generate_packing` (bench_snap's settings), snapped, cached in
``~/.cache/jamcert-bench/{sva,auto}``.

Usage: ``PYTHONPATH=src python3 benchmarks/bench_auto.py [--quick] [--set tuned|held-out|both]``
(``--quick``: scenes and small lattices, ~20 s).  Prints one markdown table per set and a summary;
exits 1 when a claim fails.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy loads
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402

from speed_vs_accuracy import md_packing, packings  # noqa: E402  (this folder is on sys.path)
from stability_common import markdown_table, timed_certify  # noqa: E402

from jamcert import scenes  # noqa: E402

AUTO_CACHE = os.path.expanduser("~/.cache/jamcert-bench/auto")
FIXED = ("dense", "sparse")
#: the held-out MD packings: (shape, N, pressure), each at HELD_OUT_SEEDS
HELD_OUT_MD = (("disks", 100, 1e6), ("ellipses", 100, 1e6), ("spheres", 100, 1e6),
               ("ellipsoids", 100, 1e4), ("disks", 1000, 1e6), ("ellipses", 300, 1e6),
               ("spheres", 300, 1e6))
#: seeds 2 and 3 made SPARSE_FIRST_DOF move from 1000 to 500; seed 4 came after, to check it
HELD_OUT_SEEDS = (2, 3, 4)
SPEED_FACTOR = 2.0
MARGIN_FRACTION = 0.9
#: rounds (auto, dense, sparse) are repeated while one takes under this many CPU s
REPEAT_BELOW = 3.0


def tuned(quick):
    out = [(name, p) for name, _, p in packings(quick)]
    out.append(("rectangular_lattice 14x14", scenes.rectangular_lattice(14, 14, alpha=2.0)))
    if not quick:
        out.append(("rectangular_lattice 20x20", scenes.rectangular_lattice(20, 20, alpha=2.0)))
    return out


def held_out(quick):
    out = [(name, scenes.scene(name)) for name in
           ("fig5_flexible", "periodic_rectangular_lattice", "square_lattice_disks",
            "triangular_lattice_disks", "rattler_in_cage", "three_contacts_nonconcurrent")]
    out.append(("rectangular_lattice 10x10 alpha=1.5", scenes.rectangular_lattice(10, 10, alpha=1.5)))
    out.append(("periodic_rectangular_lattice 10x10",
                scenes.periodic_rectangular_lattice(10, 10)))
    if not quick:
        for shape, n, pressure in HELD_OUT_MD:
            for seed in HELD_OUT_SEEDS:
                label, p = md_packing(shape, n, pressure, AUTO_CACHE, seed=seed)
                out.append((f"{label} s{seed}", p))
    return out


def run_all(p, repeat):
    """{method: (certificate, best CPU s, error)}, the methods interleaved per round."""
    best = {}
    for _ in range(repeat):
        spent = 0.0
        for method in ("auto", *FIXED):
            c, t, err = timed_certify(p, method=method, rigorous=True)
            spent += t
            if method not in best or t < best[method][1]:
                best[method] = (c, t, err)
        if spent >= REPEAT_BELOW:
            break
    return best


def margin(c):
    r = c.rigorous if c is not None else {}
    return r.get("lower_bound") if c.evidence == "rigorous" else None


def rows_for(name, p, repeat):
    res = run_all(p, repeat)
    ok = {m: r for m, r in res.items() if r[0] is not None}
    row = {"packing": name, "N_f": ok["auto"][0].n_dof if "auto" in ok else None}
    for m, (c, t, err) in res.items():
        row[f"{m}"] = (f"{c.verdict}/{c.order}/{c.evidence}" if c is not None else f"error: {err[:40]}")
        row[f"t_{m}"] = t
        row[f"margin_{m}"] = margin(c) if c is not None else None
    c_auto = res["auto"][0]
    row["fallbacks"] = (", ".join(f"{f['stage']}: {f['tried']}→{f['then']}"
                                  for f in c_auto.checks["route"]["fallbacks"]) or "—") if c_auto else "—"
    fixed_ok = [m for m in FIXED if m in ok]
    ref = "dense" if "dense" in ok else "sparse"
    best_t = min(res[m][1] for m in fixed_ok)
    row["speed"] = res["auto"][1] / best_t
    failures = []
    if row["speed"] > SPEED_FACTOR:
        failures.append(f"time {row['speed']:.2f}x the fastest fixed route")
    if c_auto is None or (c_auto.verdict, c_auto.order) != (ok[ref][0].verdict, ok[ref][0].order):
        failures.append(f"verdict differs from {ref}")
    margins = [row[f"margin_{m}"] for m in fixed_ok if row[f"margin_{m}"] is not None]
    if margins and (row["margin_auto"] is None or row["margin_auto"] < MARGIN_FRACTION * max(margins)):
        failures.append("certified margin below 90 % of the best")
    row["claims"] = "; ".join(failures) or "ok"
    return row


COLS = ("packing", "N_f", "auto", "t_auto", "dense", "t_dense", "sparse", "t_sparse", "speed",
        "margin_auto", "margin_dense", "margin_sparse", "fallbacks", "claims")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="scenes and lattices only")
    ap.add_argument("--set", choices=("tuned", "held-out", "both"), default="both")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    timed_certify(scenes.scene("fig5"), rigorous=True)  # imports and numba caches off the clock
    sets = {"tuned": tuned, "held-out": held_out}
    chosen = list(sets) if args.set == "both" else [args.set]
    bad = 0
    for which in chosen:
        rows = []
        for name, p in sets[which](args.quick):
            rows.append(rows_for(name, p, args.repeat))
            print(f"[{which}] {name}: {rows[-1]['claims']}", file=sys.stderr, flush=True)
        print(f"\n### {which} set\n")
        print(markdown_table(rows, COLS, {"t_auto": ".3g", "speed": ".2f"}))
        n_bad = sum(r["claims"] != "ok" for r in rows)
        worst = max(r["speed"] for r in rows)
        print(f"\n{len(rows) - n_bad}/{len(rows)} packings meet every claim; slowest auto/best fixed "
              f"= {worst:.2f}")
        bad += n_bad
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
