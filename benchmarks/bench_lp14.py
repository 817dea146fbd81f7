"""LP (14) backends at scale, and whether another backend's flex passes a motion check the first failed.

Issue 14 (scale): on 1000 MD ellipses Clarabel's LP (14) took 1.7 s of a 1.9 s certificate;
the fallback after a flex that fails its motion check (clarabel → highs → scs) ran
> 10 CPU min on the unsnapped 10⁴-disk list.  For every packing where ``certify`` runs
LP (14) (no non-negative self-stress), this script solves LP (14) on the same backbone with
Clarabel and HiGHS through cvxpy (`jamcert.opt.lp.flex_strict_on_set`), HiGHS called
directly (``solver="highs_direct"``, `jamcert.opt.solve.solve_lp_direct`) and SCS (only up to
``--scs-max-m`` contacts), in one run (the first two best of 2 solves; HiGHS through cvxpy only up to
``--cvxpy-highs-max-m``), and moves the particles along each flex
(`jamcert.pipeline.witness.find_witness`).  It prints, per packing and backend, the wall
seconds, ε, whether the flex is strict, and whether the motion check passed; then the count
of packings where some backend passed and the first (Clarabel) did not.

Packings: bench_auto's tuned and held-out sets (scenes, lattices, snapped MD packings) and
the unsnapped MD lists of the speed_vs_accuracy / bench_auto caches (``*.json`` that are
not ``.snapped``), up to ``--max-n`` particles.  BLAS on one thread; 2 shared cores.

Usage: ``PYTHONPATH=src python3 benchmarks/bench_lp14.py [--max-n 1000] [--scs-max-m 3000]``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):  # before numpy loads
    os.environ[_var] = "1"

import argparse  # noqa: E402
import glob  # noqa: E402
import re  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
from bench_auto import AUTO_CACHE, held_out, tuned  # noqa: E402  (this folder is on sys.path)
from speed_vs_accuracy import CACHE  # noqa: E402
from stability_common import markdown_table  # noqa: E402

from jamcert import certify  # noqa: E402
from jamcert.geometry.contacts import contact_network, remove_rattlers  # noqa: E402
from jamcert.io import read_packing  # noqa: E402
from jamcert.opt import lp  # noqa: E402
from jamcert.pipeline.stages import Stopwatch, make_backbone  # noqa: E402
from jamcert.pipeline.witness import find_witness  # noqa: E402
from jamcert.rigidity.assembly import assemble  # noqa: E402

BACKENDS = ("clarabel", "highs", "highs_direct", "scs")


def md_lists(max_n):
    """(name, packing) of the cached unsnapped MD lists with at most ``max_n`` particles."""
    for cache in (CACHE, AUTO_CACHE):
        for path in sorted(glob.glob(os.path.join(cache, "*.json"))):
            if path.endswith(".snapped.json"):
                continue
            m = re.search(r"-n(\d+)-", os.path.basename(path))
            if m and int(m.group(1)) <= max_n:
                yield "MD list " + os.path.basename(path)[:-5], read_packing(path).packing


def backbone_of(p):
    """The backbone and rigidity system certify analyses (working units, rattlers removed)."""
    unit = p.length_unit()
    q = p if unit == 1.0 else p.rescaled(1.0 / unit)
    net = contact_network(q, n_near=None)
    rattlers, keep = remove_rattlers(q.n, q.dim, net.i, net.j, q.frozen)
    bb = make_backbone(q, net, rattlers, keep)
    return bb, assemble(bb.packing, bb.contacts, bb.dof)


def run(name, p, scs_max_m, cvxpy_highs_max_m=1000, repeat=2):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = certify(p)
    if "lp14" not in c.checks:
        return []
    bb, system = backbone_of(p)
    A = system.A
    if A.shape != c.details["system"].A.shape:  # a rattler restart: not the system LP (14) saw
        return [{"packing": name, "backend": "—", "verdict": "skipped: other backbone"}]
    rows = []
    for backend in BACKENDS:
        if (backend == "scs" and A.shape[1] > scs_max_m) or \
                (backend == "highs" and A.shape[1] > cvxpy_highs_max_m):
            continue
        t = np.inf
        # the two candidates for the first backend: best of ``repeat`` (same-process noise)
        for _ in range(repeat if backend in ("clarabel", "highs_direct") else 1):
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                res = lp.flex_strict_on_set(A, np.ones(A.shape[1], dtype=bool), solver=backend)
            t = min(t, time.perf_counter() - t0)
        passed = None
        if res.found and res.q is not None:
            motion, _ = find_witness(bb.packing, bb.dof, bb.contacts, system, res.q, clock=Stopwatch())
            passed = motion is not None
        rows.append({"packing": name, "N_f": A.shape[0], "M": A.shape[1], "backend": backend,
                     "seconds": t, "status": res.status, "epsilon": res.epsilon,
                     "strict flex": res.found, "motion check": passed,
                     "verdict": f"{c.verdict}/{c.order}"})
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--max-n", type=int, default=1000)
    ap.add_argument("--scs-max-m", type=int, default=3000)
    ap.add_argument("--cvxpy-highs-max-m", type=int, default=1000,
                    help="HiGHS through cvxpy only up to this M (it took minutes on the 1000 "
                         "MD spheres' list)")
    ap.add_argument("--quick", action="store_true", help="scenes and MD lists of N = 100 only")
    args = ap.parse_args(argv)
    plist = [*tuned(args.quick), *held_out(args.quick),
             *md_lists(100 if args.quick else args.max_n)]
    rows = []
    for name, p in plist:
        new = run(name, p, args.scs_max_m, args.cvxpy_highs_max_m)
        rows.extend(new)
        for r in new:
            print(f"[{name}] {r.get('backend')} {r.get('seconds', 0):.3g} s {r.get('status')} "
                  f"flex {r.get('strict flex')} motion {r.get('motion check')}", file=sys.stderr, flush=True)
    cols = ("packing", "N_f", "M", "verdict", "backend", "seconds", "status", "epsilon", "strict flex",
            "motion check")
    print(markdown_table(rows, cols))
    by = {}
    for r in rows:
        by.setdefault(r["packing"], {})[r["backend"]] = r
    rescued = [n for n, d in by.items() if d.get("clarabel", {}).get("motion check") is not True
               and any(d.get(b, {}).get("motion check") for b in BACKENDS[1:])]
    first_failed = [n for n, d in by.items() if d.get("clarabel", {}).get("motion check") is False]
    print(f"\npackings with LP (14): {len(by)}; Clarabel's flex failed the motion check on "
          f"{len(first_failed)}; another backend's flex passed where Clarabel's did not on "
          f"{len(rescued)}: {rescued}")


if __name__ == "__main__":
    main()
