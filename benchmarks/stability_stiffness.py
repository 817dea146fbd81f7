"""Stability study: the stiffness k of H_k = k A Aᵀ − H(f) (issue 15, item 2; docs/stability.md).

H_k ≻ 0 for some k > 0 iff the packing is pre-stress stable for the stress f (Sec. VI.B of
Donev et al. 2007).  Too small a k leaves H_k indefinite (the −H(f) of the non-floppy
directions wins); too large a k makes λ_min(H_k) ≈ −max eig H_V a quantity of order 1 under
entries of order k‖AAᵀ‖, so rounding (~u k‖AAᵀ‖) eats its digits and the rigorous error
terms (~k) swamp it.  For each scene and each k = 10⁰ … 10¹² this script measures

- λ_min(H_k) by dense ``eigvalsh`` and by a reference free of that cancellation: the
  fixed point λ = λ_min(S(λ)) of the Schur complement S(λ) = −H_V − B (C − λ)⁻¹ Bᵀ on the
  floppy block (V the floppy basis, W an orthonormal basis of range(A), B = −VᵀHW,
  C = k WᵀAAᵀW − WᵀHW), valid once λ lies below C's spectrum;
- the sparse routes: ARPACK shift-invert at −HK_SHIFT_RTOL·max|H| (the route of
  ``pipeline.second_order.hk_test``, with its qdldl factorisation) and LOBPCG (no
  preconditioner), each with convergence and error against the reference; and the qdldl
  LDLᵀ inertia (negative pivots);
- the rigorous margins: Rump's test and interval Cholesky (``jamcert.verify.prove_jammed``
  with the geometry enclosure of ``verify.geometry_enclosure.derivative_radii``);
- the k that ``certify(rigorous=True)`` uses (PAPER_K·k_ref first, then ``choose_k``) and
  the k that ``choose_k`` picks over its grid.

Scenes: Fig. 5 (α = 2), the ellipse among four (α = 2, the SDP's stress), the 6 × 6
rectangular lattice, and without ``--quick`` an MD packing of 100 ellipses (α = 1.5,
p = 1e6, snapped).  Usage: ``PYTHONPATH=src python3 benchmarks/stability_stiffness.py
[--quick]``; prints markdown tables and writes ``docs/img/stability_stiffness.png``.
Times are ``time.process_time``.
"""

from __future__ import annotations

import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import scipy.sparse.linalg as spla

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from stability_common import IMG, markdown_table, pyplot, quick_parser, save_figure  # noqa: E402

from jamcert import certify, scenes  # noqa: E402
from jamcert.rigidity.spectral import ldl_inertia, ldl_inverse_operator  # noqa: E402
from jamcert.tolerances import HK_SHIFT_RTOL  # noqa: E402
from jamcert.verify import choose_k, prove_jammed, reference_stiffness  # noqa: E402
from jamcert.verify.geometry_enclosure import derivative_radii  # noqa: E402


def md_ellipses(n=100, seed=1):
    """An MD packing of ``n`` ellipses (α = 1.5) at p = 1e6, snapped to its jamming point."""
    from jamcert.md import generate_packing
    from jamcert.snap import snap_to_contact

    p = generate_packing(n, 2, ratio=1.5, target_pressure=1e6, rng=seed)[0]
    return snap_to_contact(p).packing


def schur_lambda_min(A, H, V, k, iters=50):
    """λ_min(H_k) on the floppy block without the cancellation of k A Aᵀ − H (see module)."""
    U, s, _ = np.linalg.svd(A, full_matrices=False)
    W = U[:, s > s[0] * 1e-9]
    B = -V.T @ H @ W
    C = k * np.diag(s[: W.shape[1]] ** 2) - W.T @ H @ W
    HV = -V.T @ H @ V
    lam = float(np.linalg.eigvalsh(HV)[0])
    for _ in range(iters):
        S = HV - B @ np.linalg.solve(C - lam * np.eye(C.shape[0]), B.T)
        new = float(np.linalg.eigvalsh(0.5 * (S + S.T))[0])
        if abs(new - lam) <= 1e-15 * abs(new):
            lam = new
            break
        lam = new
    # valid only if λ is below C's spectrum (then it is the smallest eigenvalue of H_k)
    ok = lam < float(np.linalg.eigvalsh(C)[0])
    return lam if ok else None


def arpack(Hk, shift):
    """ARPACK shift-invert at ``shift`` with the qdldl factorisation: (λ, status, CPU s)."""
    t = time.process_time()
    n = Hk.shape[0]
    try:
        op = ldl_inverse_operator(Hk, shift)
        v0 = np.random.default_rng(0).standard_normal(n)
        w = spla.eigsh(Hk, k=1, sigma=shift, which="LM", OPinv=op, v0=v0, maxiter=20 * n,
                       return_eigenvectors=False)
        return float(w[0]), "converged", time.process_time() - t
    except spla.ArpackNoConvergence:
        return None, "no convergence", time.process_time() - t
    except Exception as exc:  # qdldl raises on a zero pivot
        return None, f"failed: {type(exc).__name__}", time.process_time() - t


def arpack_regular(Hk):
    """ARPACK without shift-invert (smallest algebraic, Lanczos on H_k itself), as the
    paper's first attempt: (λ, status, CPU s)."""
    n = Hk.shape[0]
    t = time.process_time()
    if n < 20:
        return None, "n too small", 0.0
    try:
        w = spla.eigsh(Hk, k=1, which="SA", v0=np.random.default_rng(0).standard_normal(n),
                       maxiter=20 * n, return_eigenvectors=False)
        return float(w[0]), "converged", time.process_time() - t
    except spla.ArpackNoConvergence:
        return None, "no convergence", time.process_time() - t


def lobpcg(Hk, tol=1e-10, maxiter=500):
    """LOBPCG for the smallest eigenvalue, no preconditioner: (λ, status, CPU s)."""
    n = Hk.shape[0]
    t = time.process_time()
    if n < 20:
        return None, "n too small", 0.0
    X = np.random.default_rng(0).standard_normal((n, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        w, _, hist = spla.lobpcg(Hk, X, largest=False, tol=tol, maxiter=maxiter, retResidualNormsHistory=True)
    res = float(np.asarray(hist[-1]).ravel()[0])
    status = "converged" if res <= tol * max(1.0, abs(float(w[0]))) * 10 else f"residual {res:.1e}"
    return float(w[0]), status, time.process_time() - t


def prove_at(system, f, k, radii, method):
    t = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            r = prove_jammed(system, f, k=k, method=method, **radii)
        except ValueError as exc:  # the enclosure overflowed
            return None, str(exc)[:60], time.process_time() - t
    return (r["lower_bound"] if r["proved"] else None), r["message"][:60], time.process_time() - t


def study(name, p):
    t = time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = certify(p, rigorous=True)
    t_cert = time.process_time() - t
    if c.rattlers:
        # the geometry enclosure below needs the backbone as a packing of its own
        p = p.subset(np.setdiff1d(np.arange(p.n), c.rattlers))
        return study(name, p)
    d = c.details
    system, f = d["system"], np.asarray(c.self_stress)
    V = d["floppy_basis"]
    A = system.A.toarray()
    H = system.stress_matrix(f)
    Hd = H.toarray()
    AAt = system.gram()
    hmax = float(abs(H).max())
    # the system is assembled on certify's working copy (lengths in a particle size): enclose
    # that geometry (radii of another scale would have to cover the difference, ~|A|)
    unit = p.length_unit()
    A_rad, blocks_rad = derivative_radii(p if unit == 1.0 else p.rescaled(1.0 / unit), d["network"], system)
    radii = {"A_rad": A_rad, "blocks_rad": blocks_rad}
    kw = {"blocks": system.blocks, "index": system.index, "f": f, **radii}
    k_ref = reference_stiffness(system.A, **kw)
    t = time.process_time()
    ch = choose_k(system.A, **kw)
    t_choose = time.process_time() - t
    info = {"scene": name, "verdict": c.verdict, "order": c.order, "evidence": c.evidence,
            "N_f": A.shape[0], "M": A.shape[1], "n_floppy": c.n_floppy, "k_ref": k_ref,
            "k_certify": (c.rigorous or {}).get("k"), "lb_certify": (c.rigorous or {}).get("lower_bound"),
            "k_choose_k": ch.k, "lb_choose_k": None if ch.proof is None else ch.proof.lower_bound,
            "t_certify": t_cert, "t_choose_k": t_choose, "max_eig_HV": c.max_eig_HV}
    rows = []
    for e in range(0, 13):
        k = 10.0**e
        Hk = (k * AAt - H).tocsc()
        dense = float(np.linalg.eigvalsh(Hk.toarray())[0])
        ref = schur_lambda_min(A, Hd, V, k) if V is not None and V.shape[1] else None
        if ref is not None and not (ref > 0 and dense > 0):
            # where H_k is indefinite its λ_min need not lie on the floppy block (the fixed
            # point then finds another eigenvalue); the cancellation it guards against is
            # a large-k effect anyway
            ref = None
        a_l, a_s, a_t = arpack(Hk, -HK_SHIFT_RTOL * hmax)
        l_l, l_s, l_t = lobpcg(Hk)
        r_l, r_s, r_t = arpack_regular(Hk)
        rump, rump_msg, rump_t = prove_at(system, f, k, radii, "rump")
        ichol, ichol_msg, ichol_t = prove_at(system, f, k, radii, "interval_cholesky")
        best = ref if ref is not None else dense

        def err(x, best=best):
            return None if x is None or best == 0 else abs(x - best) / abs(best)

        rows.append({"scene": name, "k": k, "k/k_ref": k / k_ref, "lmin_dense": dense, "lmin_ref": ref,
                     "rel_err_dense": err(dense) if ref is not None else None,
                     "arpack": a_l, "arpack_status": a_s, "rel_err_arpack": err(a_l), "t_arpack": a_t,
                     "arpack_sa": r_l, "arpack_sa_status": r_s, "rel_err_arpack_sa": err(r_l),
                     "t_arpack_sa": r_t, "lobpcg": l_l, "lobpcg_status": l_s, "rel_err_lobpcg": err(l_l),
                     "ldl_neg": ldl_inertia(Hk, 0.0),
                     "rump_lb": rump, "rump_t": rump_t, "ichol_lb": ichol, "ichol_t": ichol_t,
                     "rump_msg": rump_msg if rump is None else "",
                     "ichol_msg": ichol_msg if ichol is None else ""})
    return info, rows


def windows(info, rows):
    """The k range in which each method works, as decades."""
    def span(pred):
        ks = [r["k"] for r in rows if pred(r)]
        return f"1e{int(np.log10(min(ks)))} … 1e{int(np.log10(max(ks)))}" if ks else "none"

    return {"scene": info["scene"],
            "H_k ≻ 0 (dense)": span(lambda r: r["lmin_dense"] > 0),
            "dense 6 digits": span(lambda r: r["rel_err_dense"] is not None and r["rel_err_dense"] < 1e-6),
            "ARPACK 6 digits": span(lambda r: r["rel_err_arpack"] is not None and r["rel_err_arpack"] < 1e-6),
            "ARPACK (no shift) 6 digits": span(lambda r: r["rel_err_arpack_sa"] is not None
                                               and r["rel_err_arpack_sa"] < 1e-6),
            "LOBPCG 6 digits": span(lambda r: r["rel_err_lobpcg"] is not None and r["rel_err_lobpcg"] < 1e-6),
            "Rump proves": span(lambda r: r["rump_lb"] is not None),
            "interval Cholesky proves": span(lambda r: r["ichol_lb"] is not None),
            "Rump within 10% of λ_min": span(lambda r: r["rump_lb"] is not None and r["rump_lb"] > 0.9 * (
                r["lmin_ref"] if r["lmin_ref"] is not None else r["lmin_dense"])),
            "k_certify": info["k_certify"], "k_choose_k": info["k_choose_k"]}


def chart(results, path):
    """Row 1: λ_min(H_k) by each method; row 2: its relative error against the reference
    (dense where no reference) and the loss 1 − certified/λ_min of the proofs."""
    plt = pyplot()
    n = len(results)
    fig, axes = plt.subplots(2, n, figsize=(4.0 * n, 7.0), squeeze=False, sharex=True)
    for col, (info, rows) in enumerate(results):
        ax, ax2 = axes[0][col], axes[1][col]
        k = np.array([r["k"] for r in rows])

        def series(key, rows=rows):
            return np.array([np.nan if r[key] is None else r[key] for r in rows], float)

        dense = series("lmin_dense")
        ax.loglog(k[dense > 0], dense[dense > 0], "o-", color="C0", label="dense eigvalsh (λ>0)")
        ax.loglog(k[dense <= 0], -dense[dense <= 0], "o", mfc="none", color="C0", label="dense: −λ (λ<0)")
        ax.loglog(k, series("arpack"), "s", mfc="none", color="C1", label="ARPACK shift-invert")
        ax.loglog(k, np.abs(series("arpack_sa")), "v", mfc="none", color="C5", label="|ARPACK, no shift|")
        ax.loglog(k, np.abs(series("lobpcg")), "^", mfc="none", color="C4", label="|LOBPCG|")
        ax.loglog(k, series("rump_lb"), "x-", color="C3", label="Rump certified")
        ax.loglog(k, series("ichol_lb"), "+--", color="C2", ms=9, label="interval Cholesky certified")
        best = np.where(np.isfinite(series("lmin_ref")), series("lmin_ref"), dense)
        pos = best > 0
        for key, mk, c, lab in (("rel_err_dense", "o-", "C0", "dense"),
                                ("rel_err_arpack", "s-", "C1", "ARPACK s-i"),
                                ("rel_err_arpack_sa", "v-", "C5", "ARPACK no shift"),
                                ("rel_err_lobpcg", "^-", "C4", "LOBPCG")):
            ax2.loglog(k, np.maximum(series(key), 1e-17), mk, mfc="none", color=c, label=lab)
        for key, mk, c, lab in (("rump_lb", "x--", "C3", "1 − Rump/λ"),
                                ("ichol_lb", "+--", "C2", "1 − interval Chol./λ")):
            loss = np.where(pos, 1.0 - series(key) / np.where(pos, best, 1.0), np.nan)
            ax2.loglog(k, np.maximum(loss, 1e-17), mk, color=c, label=lab)
        for a in (ax, ax2):
            for key, ls in (("k_certify", "-"), ("k_choose_k", "--")):
                if info[key]:
                    a.axvline(info[key], color="grey", ls=ls, lw=1)
        ax.set_title(f"{info['scene']} (N_f = {info['N_f']})", fontsize=9)
        ax2.set_xlabel("k (grey: certify's k —, choose_k's k --)")
    axes[0][0].set_ylabel("λ_min(H_k)")
    axes[1][0].set_ylabel("relative error / loss of the proof")
    axes[0][0].legend(fontsize=6)
    axes[1][0].legend(fontsize=6)
    save_figure(fig, path, dpi=100)


def main(argv=None):
    ap = quick_parser(__doc__, "the two one-ellipse scenes only")
    ap.add_argument("--out", default=str(IMG / "stability_stiffness.png"))
    args = ap.parse_args(argv)
    # Fig. 5 near the sphere point: a margin of 3.6e-6 under entries of order k
    cases = [("fig5", scenes.fig5()), ("fig5 α−1=1e-6", scenes.fig5(alpha=1.0 + 1e-6)),
             ("ellipse_among_four", scenes.ellipse_among_four())]
    if not args.quick:
        cases.append(("rectangular_lattice", scenes.rectangular_lattice()))
        t = time.process_time()
        p = md_ellipses()
        print(f"MD ellipses: N = {p.n}, generated and snapped in {time.process_time() - t:.1f} CPU s")
        cases.append(("md_ellipses_100", p))
    results = [study(n, p) for n, p in cases]
    info_cols = ["scene", "verdict", "order", "evidence", "N_f", "M", "n_floppy", "max_eig_HV", "k_ref",
                 "k_certify", "lb_certify", "k_choose_k", "lb_choose_k", "t_certify", "t_choose_k"]
    print(markdown_table([i for i, _ in results], info_cols, {"t_certify": ".3f", "t_choose_k": ".3f"}))
    print()
    cols = ["scene", "k", "k/k_ref", "lmin_dense", "lmin_ref", "rel_err_dense", "arpack", "arpack_status",
            "rel_err_arpack", "arpack_sa_status", "rel_err_arpack_sa", "lobpcg", "lobpcg_status",
            "rel_err_lobpcg", "ldl_neg", "rump_lb", "ichol_lb", "rump_t", "ichol_t", "rump_msg", "ichol_msg"]
    fmt = {c: ".1e" for c in cols if c.startswith("rel_err")}
    fmt.update({"k": ".0e", "rump_t": ".3f", "ichol_t": ".3f", "lmin_dense": ".6g", "lmin_ref": ".6g"})
    print(markdown_table([r for _, rows in results for r in rows], cols, fmt))
    print()
    win_cols = ["scene", "H_k ≻ 0 (dense)", "dense 6 digits", "ARPACK 6 digits", "ARPACK (no shift) 6 digits",
                "LOBPCG 6 digits", "Rump proves", "interval Cholesky proves", "Rump within 10% of λ_min",
                "k_certify", "k_choose_k"]
    print(markdown_table([windows(i, rows) for i, rows in results], win_cols))
    chart(results, Path(args.out))
    print(f"\nchart: {args.out}")
    return results


if __name__ == "__main__":
    main()
