"""The whole certificate at scale, stage by stage, against one sparse Cholesky (issue 14, item 3).

For MD packings of binary disks, mono spheres, binary ellipses (α = 1.5) and ellipsoids
(1 : 1.22 : 1.5) at N = 10², 10³ (`MD_SERIES`; 10⁴ disks with ``--big``), made by
`jamcert.md.generate_packing` with bench_snap's settings and snapped
(`speed_vs_accuracy.md_packing`, cached in ``~/.cache/jamcert-bench/sva``; a packing the
snap refuses is certified on its MD contact list, and the row says so), and for frozen-ring
and periodic rectangular lattices (several self-stresses), this script runs
``certify(rigorous=True)`` and prints, per packing, the seconds of each stage
(`Certificate.timings`), the total, one sparse Cholesky of H_k of the same packing in the
same run (`bench_certify.cholesky_seconds`) and their ratio; then, per family, the fitted
exponent of each stage's time against N_f (a least-squares log-log slope over the sizes the
family has), and a log-log chart of total and Cholesky time against N_f
(``docs/img/scale.png``; ``--quick``: ``benchmarks/out/``).

BLAS runs on one thread (docs/scale.md, "BLAS threads on shared cores"); times are wall
seconds of `certify`'s own stopwatch on 2 shared cores, so read ratios, not seconds.

Usage: ``PYTHONPATH=src python3 benchmarks/bench_scale.py [--quick] [--big]``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy loads
    os.environ[_var] = "1"

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from bench_certify import cholesky_seconds  # noqa: E402  (this folder is on sys.path)
from speed_vs_accuracy import md_packing  # noqa: E402
from stability_common import IMG, loglog_slope, markdown_table, pyplot, save_figure, timed_certify  # noqa: E402

from jamcert import scenes  # noqa: E402

OUT = Path(__file__).resolve().parent / "out"
#: family → (shape, N, pressure, seed) per size: speed_vs_accuracy's packings (cached there).
#: The ellipses at N = 1000 are at p = 10⁴ and not snapped (the snap refuses hypostatic MD
#: ellipses, docs/snap.md); ellipsoids stop at N = 100 (N = 1000 does not snap either).
MD_SERIES = {"disks": [("disks", 100, 1e6, 1), ("disks", 1000, 1e6, 1)],
             "spheres": [("spheres", 100, 1e6, 1), ("spheres", 1000, 1e6, 3)],
             "ellipses": [("ellipses", 100, 1e6, 1), ("ellipses", 1000, 1e4, 1)],
             "ellipsoids": [("ellipsoids", 100, 1e4, 1)]}
#: added by --big
MD_BIG = {"disks": [("disks", 10000, 1e9, 1)]}
#: the stages of `certify`'s stopwatch, in pipeline order
STAGES = ("contacts", "assembly", "null_spaces", "lp13", "lp14", "second_order", "sdp", "bundle",
          "flex_candidates", "lp18", "witness_check", "rigorous")


def md_rows(shapes, quick, big):
    for family in shapes:
        series = MD_SERIES[family] + (MD_BIG.get(family, []) if big else [])
        for shape, n, pressure, seed in series[:1] if quick else series:
            label, p = md_packing(shape, n, pressure, seed=seed)
            yield family, f"{label} N={n}", p


def lattice_rows(frozen, periodic):
    for nx in frozen:
        p = scenes.rectangular_lattice(nx, nx, alpha=2.0)
        yield "frozen lattices", f"rectangular_lattice {nx}x{nx}", p
    for nx in periodic:
        yield "periodic lattices", f"periodic_rectangular_lattice {nx}x{nx}", \
            scenes.periodic_rectangular_lattice(nx, nx)


def measure(family, name, p):
    t0 = time.perf_counter()
    c, _, err = timed_certify(p, rigorous=True)
    total = time.perf_counter() - t0
    row = {"family": family, "packing": name}
    if c is None:
        return {**row, "verdict": f"error: {err[:60]}"}
    system = c.details["system"]
    chol = None
    if system is not None and c.self_stress is not None:
        chol = cholesky_seconds(system, c.self_stress)
    row.update({"N_f": c.n_dof, "M": c.n_contacts, "verdict": f"{c.verdict}/{c.order}/{c.evidence}",
                "total": total, "chol": chol, "ratio": total / chol if chol else None,
                "route": c.checks.get("route", {}).get("null_spaces")})
    row.update({s: c.timings.get(s) for s in STAGES})
    return row


def exponents(rows):
    """Per family and stage: the log-log slope of time against N_f (≥ 2 sizes, times > 1 ms)."""
    out = []
    for family in dict.fromkeys(r["family"] for r in rows):
        fam = [r for r in rows if r["family"] == family and r.get("N_f")]
        rec = {"family": family, "N_f": f"{min(r['N_f'] for r in fam)}–{max(r['N_f'] for r in fam)}"
               if fam else "—"}
        for key in ("total", "chol", *STAGES):
            pts = [(r["N_f"], r[key]) for r in fam if r.get(key) and r[key] > 1e-3]
            rec[key] = loglog_slope(*zip(*pts)) if len(pts) >= 2 and len({x for x, _ in pts}) >= 2 else None
        out.append(rec)
    return out


def plot(rows, path):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for family in dict.fromkeys(r["family"] for r in rows):
        fam = sorted((r for r in rows if r["family"] == family and r.get("N_f")), key=lambda r: r["N_f"])
        if not fam:
            continue
        line, = ax.loglog([r["N_f"] for r in fam], [r["total"] for r in fam], "o-",
                          label=f"{family}: certify")
        chol = [(r["N_f"], r["chol"]) for r in fam if r.get("chol")]
        if chol:
            ax.loglog(*zip(*chol), "x:", color=line.get_color(), label=f"{family}: one Cholesky")
    ax.set_xlabel("N_f (degrees of freedom)")
    ax.set_ylabel("seconds (wall, one BLAS thread)")
    ax.set_title("rigorous certificate against one sparse Cholesky of H_k")
    ax.legend(fontsize=7)
    save_figure(fig, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="N = 100 and small lattices only")
    ap.add_argument("--big", action="store_true", help="also N = 10⁴ and the 60x60 periodic lattice")
    ap.add_argument("--shapes", nargs="*", default=list(MD_SERIES), choices=list(MD_SERIES))
    args = ap.parse_args(argv)
    import warnings

    warnings.simplefilter("ignore")
    timed_certify(scenes.scene("fig5"), rigorous=True)  # imports and numba caches off the clock
    frozen = [10, 20] if args.quick else [10, 20, 40]
    periodic = [10] if args.quick else [10, 20, 40] + ([60] if args.big else [])
    rows = []
    for family, name, p in (*md_rows(args.shapes, args.quick, args.big), *lattice_rows(frozen, periodic)):
        rows.append(measure(family, name, p))
        print(f"[{name}] {rows[-1].get('verdict')} total {rows[-1].get('total', 0):.3g} s, "
              f"ratio {rows[-1].get('ratio')}", file=sys.stderr, flush=True)
    cols = ("packing", "N_f", "M", "verdict", "route", "total", "chol", "ratio", *STAGES)
    print(markdown_table(rows, cols))
    print("\nExponents (time ∝ N_f^x, least squares over the sizes of each family):\n")
    keys = ("total", "chol", *STAGES)
    print(markdown_table(exponents(rows), ("family", "N_f", *keys), {k: ".2f" for k in keys}))
    path = (OUT if args.quick else IMG) / "scale.png"
    path.parent.mkdir(exist_ok=True)
    plot(rows, path)
    print(f"\n[chart: {path}]")


if __name__ == "__main__":
    main()
