"""Free-volume equation of state near jamming: C = p (1 − φ/φ_J) vs ε (docs/md.md).

For each case, generates a jammed packing (`generate_packing`, p = 10⁶), then runs
`jamcert.md.equation_of_state` at φ = φ_J (1 − ε) twice: with every particle mobile
(as in the MD that made the packing) and with the rattlers frozen (N = N − N_r).
φ_J = φ_s / (1 − d (1 − N_r/N) / p_s) from the state's own φ_s and p_s
(``p_state``); the column C(φ_s) uses φ_J = φ_s instead.  Prints C, C/d and
C/(d (1 − N_r/N)) per ε, the drift of p during the run (in standard errors), the
fitted φ_J, and C along the compression history (stats["history"]).

Run:  PYTHONPATH=src python3 benchmarks/bench_eos.py [--cases disks100 disks1000
      spheres200] [--seeds 1] [--eps 1e-2 3e-3 1e-3 3e-4 1e-4] [--collisions 1000]
      [--vseed 0] [--cache DIR] [--json out.json]

``--cache DIR`` keeps the generated packings (jamcert JSON + stats npz) for re-runs.
"""

import argparse
import json
import os
import time

import numpy as np

from jamcert.io import load_packing, save_packing
from jamcert.md import equation_of_state, generate_packing

CASES = {"disks100": (100, 2, "binary"), "disks1000": (1000, 2, "binary"),
         "spheres200": (200, 3, "mono"), "spheres100": (100, 3, "mono")}


def jammed(case, seed, cache):
    n, dim, mixture = CASES[case]
    if cache:
        base = os.path.join(cache, f"{case}_s{seed}")
        if os.path.exists(base + ".json"):
            z = np.load(base + ".npz")
            return load_packing(base + ".json"), {k: z[k] for k in z.files}, 0.0
    t0 = time.perf_counter()
    packing, _, _, stats = generate_packing(n, dim, mixture=mixture, target_pressure=1e6,
                                            rng=seed)
    wall = time.perf_counter() - t0
    st = {"rattlers": stats["rattlers"], "history": stats["history"],
          "phi": np.array(stats["phi"]), "pressure_final": np.array(stats["pressure_final"])}
    if cache:
        os.makedirs(cache, exist_ok=True)
        save_packing(packing, base + ".json")
        np.savez(base + ".npz", **st)
    return packing, st, wall


def history_c(history, phi_j, dim):
    """Rows (p, φ, κ, C = p (1 − φ/φ_J), C/d) of the compression at p ≈ 10, 10², …, 10⁵."""
    h = np.asarray(history)
    rows = []
    for target in (1e1, 1e2, 1e3, 1e4, 1e5, 1e6):
        k = int(np.argmin(np.abs(np.log(h[:, 1] / target))))
        p, phi, kappa = h[k, 1], h[k, 2], h[k, 3]
        c = p * (1 - phi / phi_j)
        rows.append((p, phi, kappa, c, c / dim))
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["disks100", "disks1000", "spheres200"],
                    choices=sorted(CASES))
    ap.add_argument("--seeds", nargs="+", type=int, default=[1])
    ap.add_argument("--eps", nargs="+", type=float, default=[1e-2, 3e-3, 1e-3, 3e-4, 1e-4])
    ap.add_argument("--collisions", type=int, default=1000)
    ap.add_argument("--vseed", type=int, default=0, help="seed of the EOS velocities")
    ap.add_argument("--cache", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out = []
    for case in args.cases:
        for seed in args.seeds:
            packing, st, wall = jammed(case, seed, args.cache)
            n, dim, _ = CASES[case]
            rat = np.zeros(packing.n, bool)
            rat[np.asarray(st["rattlers"], dtype=np.int64)] = True
            print(f"\n{case} seed {seed}: N = {n}, φ_s = {float(st['phi']):.6f}, "
                  f"rattlers {int(rat.sum())}, p_final = {float(st['pressure_final']):.3g}, "
                  f"generation {wall:.0f} s")
            phi_s = float(st["phi"])
            phi_j = None
            for label, mobile in (("all mobile", None), ("rattlers frozen", ~rat)):
                t0 = time.perf_counter()
                kw = ({"p_state": float(st["pressure_final"])} if phi_j is None
                      else {"phi_j": phi_j})
                r = equation_of_state(packing, args.eps, collisions=args.collisions,
                                      mobile=mobile, rattlers=rat, rng=args.vseed, **kw)
                phi_j = r["phi_j"]
                el = time.perf_counter() - t0
                ce = r["c_expected"]
                c_s = r["p"] * (1 - r["phi"] / phi_s)
                print(f"  {label}: N = {r['n_mobile']}, N_r = {r['n_rattlers']}, "
                      f"d (1 − N_r/N) = {ce:.4f}, φ_J = {r['phi_j']:.7f}, {el:.0f} s")
                print("    ε        φ          p          C(φ_s)  C              C/d     "
                      "C/(d(1−N_r/N))  C(φ_J fit)  drift_z")
                for k, e in enumerate(r["eps"]):
                    print(f"    {e:7.1e}  {r['phi'][k]:.6f}  {r['p'][k]:9.4g}  {c_s[k]:.4f}  "
                          f"{r['C'][k]:.4f}±{r['C_err'][k]:.4f}  {r['C'][k] / dim:.4f}  "
                          f"{r['C'][k] / ce:.4f}          "
                          f"{r['C_refit'][k] if r['C_refit'] is not None else np.nan:.4f}"
                          f"      {r['drift_z'][k]:+.1f}")
                if r["phi_j_fit"] is not None:
                    print(f"    fit 1/p = (1 − φ/φ_J)/C: φ_J = {r['phi_j_fit']:.7f} ± "
                          f"{r['phi_j_fit_err']:.1e} (state {r['phi_j']:.7f}), C = "
                          f"{r['c_fit']:.4f} ± {r['c_fit_err']:.4f}, χ²/dof = "
                          f"{r['chi2_fit']:.2g}")
                out.append({"case": case, "seed": seed, "mode": label, "n": n, "dim": dim,
                            "n_mobile": r["n_mobile"], "n_rattlers": r["n_rattlers"],
                            "c_expected": ce, "eps": r["eps"].tolist(),
                            "phi": r["phi"].tolist(), "p": r["p"].tolist(),
                            "p_err": r["p_err"].tolist(), "C": r["C"].tolist(),
                            "C_err": r["C_err"].tolist(), "C_phi_s": c_s.tolist(),
                            "drift_z": r["drift_z"].tolist(), "phi_j": r["phi_j"],
                            "phi_j_fit": r["phi_j_fit"], "c_fit": r["c_fit"],
                            "seconds": el})
            print("  compression history:  p, φ, κ, C = p(1 − φ/φ_J), C/d with φ_J as "
                  "above, then C with φ_J = φ_s")
            for row, row_s in zip(history_c(st["history"], phi_j, dim),
                                  history_c(st["history"], phi_s, dim)):
                print("    " + "  ".join(f"{v:.4g}" for v in row) + f"   {row_s[3]:.4g}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()
