"""Benchmark jamcert.opt.lp (LP (13)) and jamcert.opt.sdp (pre-stress SDP); prints tables.

LP (13) of Donev et al. 2007 on packing-like rigidity matrices (a jittered
triangular net of disks with a frozen boundary: N_f = 2 N_mobile, M ≈ 3 N),
time vs M per backend, each as a ratio against one sparse LU factorisation of
A Aᵀ + I measured in the same run. Then the pre-stress SDP, direct vs cutting
plane, time vs n_floppy, as a ratio against one dense ``eigvalsh`` of side n.

Usage: ``python benchmarks/bench_lp_sdp.py [--full]`` (default run: a couple of
minutes on 2 cores; ``--full`` goes to larger sizes).
"""

from __future__ import annotations

import argparse
import time
import warnings

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.spatial import cKDTree

from jamcert.opt.lp import strict_self_stress
from jamcert.opt.sdp import prestress_stability


def triangular_net(nx: int, ny: int, rng: np.random.Generator, jitter: float = 0.02):
    """Rigidity matrix of a jittered triangular net of unit disks, boundary frozen."""
    j, i = np.divmod(np.arange(nx * ny), nx)
    pts = np.column_stack([i + 0.5 * (j % 2), j * np.sqrt(3) / 2])
    pts = pts + jitter * rng.standard_normal(pts.shape)
    frozen = (i == 0) | (i == nx - 1) | (j == 0) | (j == ny - 1)
    pairs = cKDTree(pts).query_pairs(1.3, output_type="ndarray")
    pairs = pairs[~(frozen[pairs[:, 0]] & frozen[pairs[:, 1]])]
    row = -np.ones(len(pts), dtype=int)
    row[~frozen] = np.arange((~frozen).sum())
    g = 2.0 * (pts[pairs[:, 0]] - pts[pairs[:, 1]])  # (R_i + R_j)² = 1
    rows, cols, vals = [], [], []
    m = np.arange(len(pairs))
    for end, sgn in ((0, 1.0), (1, -1.0)):
        p = row[pairs[:, end]]
        ok = p >= 0
        for d in range(2):
            rows.append(2 * p[ok] + d)
            cols.append(m[ok])
            vals.append(sgn * g[ok, d])
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(2 * int((~frozen).sum()), len(pairs)))
    return A


def _time(fn, *args, **kw):
    t0 = time.perf_counter()
    out = fn(*args, **kw)
    return time.perf_counter() - t0, out


def bench_lp13(sizes, solvers):
    print("\nLP (13), strict_self_stress on jittered triangular nets")
    print(f"{'N_f':>7} {'M':>7} {'ref LU s':>9} | " + " | ".join(
        f"{s:>8} s  ratio  kind    ε*      " for s in solvers))
    rng = np.random.default_rng(0)
    for nx in sizes:
        A = triangular_net(nx, nx, rng)
        t_ref, _ = _time(spla.splu, (A @ A.T + sp.identity(A.shape[0])).tocsc())
        cells = []
        for s in solvers:
            opts = {"highs_options": {"time_limit": 30.0}} if s == "highs" else None
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                dt, res = _time(strict_self_stress, A, solver=s, solver_options=opts)
            eps = f"{res.epsilon:.4f}" if res.epsilon is not None else "  -   "
            cells.append(f"{dt:8.2f}  {dt / t_ref:7.0f}  {str(res.kind):7} {eps:7} "
                         f"{res.status[:4]}")
        print(f"{A.shape[0]:7d} {A.shape[1]:7d} {t_ref:9.4f} | " + " | ".join(cells), flush=True)


def few_stress_A(nf: int, k: int, rng: np.random.Generator):
    """A = [B, −B G] (B sparse, well conditioned; G dense > 0): exactly k self-stresses.

    null(A) = {(G y, y)}: strict for y > 0. The k columns −B G are dense, which is
    the worst case for the full form of LP (13) (fill in the KKT factorisation).
    """
    B = sp.random(nf, nf, density=4 / nf, random_state=rng, format="csc")
    B = B + 4 * sp.identity(nf, format="csc")
    G = 0.5 + rng.random((nf, k))
    A = sp.hstack([B, sp.csc_matrix(-(B @ G))], format="csc")
    S, _ = np.linalg.qr(np.vstack([G, np.eye(k)]))
    return A, S


def bench_lp13_S(sizes_full, sizes_S, k):
    print(f"\nLP (13) with k = {k} self-stresses: full form vs f = S w (A = [B, -BG])")
    print(f"{'N_f':>7} {'M':>7} | {'full s':>8} {'kind':>7} | {'S-form s':>8} {'kind':>7} "
          f"{'rel Af':>8}")
    rng = np.random.default_rng(1)
    for nf in sorted(set(sizes_full) | set(sizes_S)):
        A, S = few_stress_A(nf, k, rng)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            full = "       - -      "
            if nf in sizes_full:
                tf, rf = _time(strict_self_stress, A)
                full = f"{tf:8.2f} {str(rf.kind):>7}"
            ts, rs = _time(strict_self_stress, A, S=S)
        print(f"{nf:7d} {A.shape[1]:7d} | {full} | {ts:8.2f} {str(rs.kind):>7} "
              f"{rs.residuals.get('rel_Af', float('nan')):8.1e}", flush=True)


def sdp_instance(n: int, nss: int, m: int, seed: int = 0):
    """Stable instance: each G_k indefinite, a combination negative definite."""
    rng = np.random.default_rng(seed)
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    U = q * np.sign(np.diag(r))
    groups = np.array_split(rng.permutation(n), nss)
    c = 1.4 / (nss - 1)
    G = []
    for k in range(nss):
        d = np.full(n, -c)
        d[groups[k]] = 1.0
        R = rng.standard_normal((n, n))
        R = 0.5 * (R + R.T)
        G.append(U @ np.diag(d) @ U.T + 0.02 * R / np.linalg.norm(R, 2))
    S = rng.standard_normal((m, nss))
    S[:, 0] = 1.0 + rng.random(m) - S[:, 1:].sum(axis=1)
    return S, np.stack(G)


def bench_sdp(sizes_direct, sizes_cp, nss):
    print(f"\nPre-stress SDP, n_ss = {nss}: direct (Clarabel) vs cutting plane (Clarabel)")
    print(f"{'n_fl':>5} {'ref eig s':>9} | {'direct s':>8} {'ratio':>7} {'t*':>9} | "
          f"{'cut s':>7} {'ratio':>7} {'iters':>5} {'t':>9} {'|Δt|':>8}")
    for n in sorted(set(sizes_direct) | set(sizes_cp)):
        S, G = sdp_instance(n, nss, 2 * n)
        t_ref, _ = _time(np.linalg.eigvalsh, G[0])
        t_ref = max(t_ref, 1e-5)
        d = c = None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if n in sizes_direct:
                td, d = _time(prestress_stability, S, G, method="direct")
            if n in sizes_cp:
                tc, c = _time(prestress_stability, S, G, method="cutting_plane")
        dcol = (f"{td:8.2f} {td / t_ref:7.0f} {d.t:9.5f}" if d is not None
                else f"{'-':>8} {'-':>7} {'-':>9}")
        ccol = (f"{tc:7.2f} {tc / t_ref:7.0f} {c.iterations:5d} {c.t:9.5f}" if c is not None
                else f"{'-':>7} {'-':>7} {'-':>5} {'-':>9}")
        dt = f"{abs(d.t - c.t):8.1e}" if (d is not None and c is not None) else f"{'-':>8}"
        print(f"{n:5d} {t_ref:9.5f} | {dcol} | {ccol} {dt}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="larger sizes (tens of minutes)")
    args = ap.parse_args()
    if args.full:
        bench_lp13([10, 20, 40, 80, 120], ["clarabel", "highs"])
        bench_lp13_S([1000, 3000, 6000], [1000, 3000, 6000, 20000, 60000], 5)
        bench_sdp([20, 40, 60, 80, 100], [20, 40, 60, 80, 100, 200, 400, 800], 5)
        bench_sdp([40], [40, 100, 200], 20)
    else:
        bench_lp13([10, 20, 40, 60], ["clarabel", "highs"])
        bench_lp13_S([1000, 3000], [1000, 3000, 20000], 5)
        bench_sdp([20, 40, 60], [20, 40, 60, 100, 200], 5)


if __name__ == "__main__":
    main()
