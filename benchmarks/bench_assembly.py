"""Benchmark: contact detection and assembly of A, H(f), H_k for large periodic packings.

Packings are perturbed lattices with ~2 d_f nearest neighbours (triangular in 2D, FCC
in 3D; Z̄ = 6 for ellipses, 12 for ellipsoids, the isostatic counts), in a sheared
(triclinic) periodic box.  Each particle is an ellipse/ellipsoid of random orientation
and mild random aspect ratio, then shrunk or grown to touch its nearest neighbour
without overlapping anyone (s_i = min_j μ_ij of the unit-size packing), so its other
lattice neighbours are near contact.  It is not a jammed packing, but its contact
network (found with a generous ``tol``) has the size and sparsity of one.

Printed per size: seconds per stage and per contact, and the growth exponent
log(t₂/t₁)/log(N₂/N₁) between consecutive sizes (1 = linear).  The cold JIT time is
measured in fresh subprocesses, with an empty numba cache (compile) and with the cache
filled (load).  Each timing is reported with its ratio to a reference measured in the
same run: one ``A @ A.T`` sparse product of the same system (``ref`` column).

    PYTHONPATH=src python3 benchmarks/bench_assembly.py --sizes 1000 10000 100000
    PYTHONPATH=src python3 benchmarks/bench_assembly.py --sizes 1000 --dims 2 --no-cold
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

#: Contact tolerance on ζ for the synthetic packings.  After the shrink/grow step the
#: Z̄-th nearest neighbour of a particle sits at ζ ≈ 0.40 (2D, median; 90 % below
#: 0.56) and 0.58 (3D; 90 % below 0.75), the next shell at ζ ≳ 1.1 (measured), so
#: these pick ≈ Z̄ = 2 d_f neighbours per particle.
BENCH_TOL = {2: 0.6, 3: 0.9}


def lattice(dim, n_target, rng, shear=0.1, jitter=0.03):
    """Perturbed triangular (2D) / FCC (3D) lattice, nearest-neighbour distance 1."""
    if dim == 2:
        m = max(2, int(round(np.sqrt(n_target / 2))))
        basis = np.array([[0.0, 0.0], [0.5, np.sqrt(3) / 2]])
        cell = np.array([1.0, np.sqrt(3)])
        idx = np.stack(np.meshgrid(np.arange(m), np.arange(m), indexing="ij"), -1).reshape(-1, 2)
    else:
        m = max(2, int(round((n_target / 4) ** (1 / 3))))
        a = np.sqrt(2.0)
        basis = a * np.array([[0, 0, 0], [0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]])
        cell = np.full(3, a)
        idx = np.stack(np.meshgrid(*[np.arange(m)] * 3, indexing="ij"), -1).reshape(-1, 3)
    pos = (idx[:, None, :] * cell + basis[None]).reshape(-1, dim)
    box = np.diag(cell * m)
    S = np.eye(dim)
    S[np.tril_indices(dim, -1)] = shear
    pos = pos @ S.T + rng.normal(scale=jitter, size=pos.shape)
    box = box @ S.T  # rows are lattice vectors
    return pos, box


def build_packing(dim, n_target, seed=0):
    from jamcert.geometry.contacts import candidate_pairs, pair_geometry
    from jamcert.packing import Packing

    rng = np.random.default_rng(seed)
    pos, box = lattice(dim, n_target, rng)
    n = pos.shape[0]
    shape = rng.uniform(0.85, 1.0, (n, dim))
    shape[:, 0] = 1.0
    semi = 0.5 * shape
    if dim == 2:
        ori = rng.uniform(-np.pi, np.pi, n)
    else:
        q = rng.normal(size=(n, 4))
        ori = q / np.linalg.norm(q, axis=1)[:, None]
    p = Packing(dim=dim, centers=pos, semiaxes=semi, orientations=ori, box=box)
    # shrink/grow each particle to touch its nearest neighbour: s_i = min_j μ_ij
    ci, cj, cn = candidate_pairs(p, margin=0.6)
    z = pair_geometry(p, ci, cj, cn)[0]
    mu = np.sqrt(1.0 + z)
    s = np.full(n, np.inf)
    np.minimum.at(s, ci, mu)
    np.minimum.at(s, cj, mu)
    s *= 1.0 - 1e-9  # strictly no overlap
    return p.replace(semiaxes=semi * s[:, None])


def timed(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return out, time.perf_counter() - t0


def run_stages(p, tol=None):
    """All stages on one packing; returns (timings dict, n_contacts, n_dof, nnz info)."""
    from jamcert.geometry.contacts import candidate_pairs, contact_network, pair_geometry
    from jamcert.rigidity.assembly import assemble, pair_derivatives

    tol = BENCH_TOL[p.dim] if tol is None else tol
    t = {}
    (ci, cj, cn), t["candidates"] = timed(candidate_pairs, p)
    _, t["pw_zeta"] = timed(pair_geometry, p, ci, cj, cn)
    net, t["network_total"] = timed(contact_network, p, tol=tol)
    _, t["pw_derivs"] = timed(pair_derivatives, p, net)
    sys_, t["assemble_total"] = timed(assemble, p, net)
    t["A_assembly"] = t["assemble_total"] - t["pw_derivs"]
    f = np.ones(net.m)
    _, t["H_f"] = timed(sys_.stress_matrix, f)
    Hk, t["H_k"] = timed(sys_.stiffness_hessian, f, 1.0)
    A = sys_.A
    _, t["ref_AAT"] = timed(lambda: A @ A.T)
    info = dict(
        n=p.n, m=net.m, n_cand=int(ci.size), n_dof=sys_.n_dof, nnz_Hk=int(Hk.nnz), zbar=2.0 * net.m / p.n
    )
    return t, info


COLD_SNIPPET = r"""
import time, sys
t0 = time.perf_counter()
sys.path.insert(0, {src!r})
sys.path.insert(0, {bench!r})
import numpy as np
from bench_assembly import build_packing, run_stages
t1 = time.perf_counter()
p = build_packing({dim}, 64)
t2 = time.perf_counter()
run_stages(p)
t3 = time.perf_counter()
print(f"{{t1 - t0:.3f}} {{t2 - t1:.3f}} {{t3 - t2:.3f}}")
"""


def cold_jit(dim, cache_dir, src, bench):
    """Fresh process: (import, build tiny packing, run all stages) seconds."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    code = COLD_SNIPPET.format(src=src, bench=bench, dim=dim)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return [float(v) for v in out.stdout.split()]


STAGES = ["candidates", "pw_zeta", "network_total", "pw_derivs", "A_assembly", "H_f", "H_k"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--dims", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--no-cold", action="store_true", help="skip the cold-JIT subprocesses")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=1, help="best of this many runs per size")
    args = ap.parse_args(argv)
    here = os.path.dirname(os.path.abspath(__file__))
    src = os.path.join(os.path.dirname(here), "src")

    if not args.no_cold:
        print("Cold JIT (fresh process; import / build N≈64 packing / all stages), seconds")
        with tempfile.TemporaryDirectory() as cache:
            for dim in args.dims:
                comp = cold_jit(dim, cache, src, here)
                load = cold_jit(dim, cache, src, here)
                print(
                    f"  {dim}D  empty cache (compile): import {comp[0]:.2f}  build {comp[1]:.2f}"
                    f"  stages {comp[2]:.2f}   |  cache filled: import {load[0]:.2f}"
                    f"  build {load[1]:.2f}  stages {load[2]:.2f}"
                )
        print()

    # warm-up in this process (JIT or cache load) so the table shows warm times
    for dim in args.dims:
        run_stages(build_packing(dim, 64, args.seed))

    for dim in args.dims:
        print(f"{dim}D {'ellipses' if dim == 2 else 'ellipsoids'} (warm), seconds per stage")
        hdr = f"{'N':>7} {'M':>8} {'Zbar':>5} {'N_f':>7} " + " ".join(f"{s:>13}" for s in STAGES)
        print(hdr + f" {'ref A@A.T':>10}")
        rows = []
        for size in args.sizes:
            p = build_packing(dim, size, args.seed)
            runs = [run_stages(p) for _ in range(args.repeat)]
            info = runs[0][1]
            t = {k: min(r[0][k] for r in runs) for k in runs[0][0]}
            rows.append((info, t))
            print(
                f"{info['n']:>7} {info['m']:>8} {info['zbar']:>5.2f} {info['n_dof']:>7} "
                + " ".join(f"{t[s]:>13.4f}" for s in STAGES)
                + f" {t['ref_AAT']:>10.4f}"
            )
        print("  microseconds per contact:")
        for info, t in rows:
            print(
                f"{info['n']:>7} "
                + " ".join(f"{1e6 * t[s] / info['m']:>13.2f}" for s in STAGES)
                + f"   (candidates/contact {info['n_cand'] / info['m']:.2f}, "
                f"network/ref {t['network_total'] / t['ref_AAT']:.1f}x, "
                f"assemble/ref {(t['pw_derivs'] + t['A_assembly']) / t['ref_AAT']:.1f}x)"
            )
        if len(rows) > 1:
            print("  growth exponent log(t2/t1)/log(N2/N1) (1 = linear):")
            for (i1, t1), (i2, t2) in zip(rows[:-1], rows[1:], strict=True):
                k = np.log(i2["n"] / i1["n"])
                print(
                    f"{i1['n']:>7}->{i2['n']:<7} "
                    + " ".join(f"{np.log(max(t2[s], 1e-6) / max(t1[s], 1e-6)) / k:>13.2f}" for s in STAGES)
                )
        print()


if __name__ == "__main__":
    main()
