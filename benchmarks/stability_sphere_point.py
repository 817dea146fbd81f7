"""Stability study: the sphere point (issue 15, item 2; docs/stability.md, "The sphere point").

Near α = 1 an ellipse's rotation is a floppy mode whose second-order curvature vanishes
with α − 1 (Sec. V.B of Donev et al. 2007: the disk limit has H_ij ⪰ 0).  For each scene
and each α − 1 this script certifies twice (default and ``rigorous=True``) and records the
verdict, order, evidence, the float second-order margin (max eig H_V and its zero
tolerance), the certified margin of the proof (a lower bound on λ_min(H_k)) and the CPU
time.  Past the point where the float test stops deciding, the proof is still run directly
(`jamcert.pipeline.rigorous.prove` on the certificate's stress) to see how far it reaches.

Scenes: Fig. 5 (jammed, 2), its flexible variant (not jammed, 2), the ellipse among four
(jammed, 2; two self-stresses: the SDP route) and, without ``--quick``, a small MD ellipse
packing: a snapped packing of 40 binary disks whose particles become ellipses (semiaxes
(r, r/(1 + ε)), random orientations: inscribed in the disks, so nothing overlaps) snapped
again to contact.  A high-precision H_V (mpmath, if installed) of Fig. 5 checks how many
digits the float one has at the smallest α − 1.

Usage: ``PYTHONPATH=src python3 benchmarks/stability_sphere_point.py [--quick]``; prints
markdown tables and writes ``docs/img/stability_sphere_point.png``.  Times are
``time.process_time`` (CPU seconds of this process).
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
from stability_common import (  # this folder is on sys.path
    IMG,
    loglog_slope,
    markdown_table,
    pyplot,
    quick_parser,
    save_figure,
    timed_certify,
)

from jamcert import scenes
from jamcert.errors import JamcertError
from jamcert.packing import Packing
from jamcert.pipeline.rigorous import prove

#: the scenes' true verdicts, from their constructions (jamcert.scenes)
TRUTH = {"fig5": "jammed", "fig5_flexible": "not_jammed", "ellipse_among_four": "jammed",
         "md_ellipses": "jammed"}


def direct_proof(p, c):
    """The proof on the certificate's stress, also when the verdict is not ``jammed``."""
    d = c.details
    if c.self_stress is None or d.get("system") is None:
        return None
    unit = p.length_unit()
    # certify computes in a particle size; a non-unit packing is proved on that (rounded) copy
    bb = SimpleNamespace(packing=p if unit == 1.0 else p.rescaled(1.0 / unit), contacts=d["network"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = prove(bb, d["system"], np.asarray(c.self_stress), None)
    return r.get("lower_bound") if r.get("proved") else None


def md_disks(n=40, seed=1):
    """A snapped jammed packing of ``n`` binary disks (jamcert's generator at p = 1e6)."""
    from jamcert.md import generate_packing
    from jamcert.snap import snap_to_contact

    p = generate_packing(n, 2, ratio=1.0, target_pressure=1e6, rng=seed, mixture="binary")[0]
    return snap_to_contact(p).packing


def md_ellipses(disks, eps, seed=0):
    """``disks`` turned into ellipses (r, r/(1 + ε)) at random angles, snapped to contact."""
    from jamcert.snap import snap_to_contact

    a = disks.semiaxes.copy()
    a[:, 1] /= 1.0 + eps
    theta = np.random.default_rng(seed).uniform(0.0, np.pi, disks.n)
    q = Packing(dim=2, centers=disks.centers, semiaxes=a, orientations=theta, box=disks.box,
                frozen=disks.frozen, contacts=disks.contacts)
    return snap_to_contact(q).packing


def row_for(name, eps, p, snap_s=None):
    c0, t0, err0 = timed_certify(p)
    c1, t1, err1 = timed_certify(p, rigorous=True)
    row = {"scene": name, "eps": eps, "snap_s": snap_s}
    if c0 is None or c1 is None:
        row.update({"verdict": "error", "reason": err0 or err1})
        return row
    hv = c0.checks.get("H_V", {})
    sdp = c0.checks.get("sdp", {})
    margin = sdp.get("recomputed_max_eig") if "sdp" in c0.checks else hv.get("max_eig")
    rig = c1.rigorous or {}
    row.update({
        "verdict": c0.verdict, "order": c0.order, "evidence": c0.evidence,
        "verdict_rig": c1.verdict, "evidence_rig": c1.evidence,
        "n_floppy": c0.n_floppy, "n_stresses": c0.n_stresses, "n_contacts": c0.n_contacts,
        "max_eig_HV": margin, "zero_tol": hv.get("zero_tol"),
        # a proof of the merged shape model (checks.merged_shapes) is no margin of this one
        "lower_bound": rig.get("lower_bound") if c1.verdict == "jammed" and rig.get("proved") else None,
        "merged": bool(c0.checks.get("merged_shapes")),
        "k": rig.get("k"), "t_default": t0, "t_rigorous": t1,
        "reason": c0.reason[:110],
        "wrong": c0.verdict not in (TRUTH[name], "inconclusive")
        or c1.verdict not in (TRUTH[name], "inconclusive"),
    })
    if row["lower_bound"] is None and c1.verdict == "inconclusive" and not row["merged"] \
            and TRUTH[name] == "jammed":
        row["lower_bound_direct"] = direct_proof(p, c1)
    return row


# ------------------------------------------------------------------ high precision
def mp_hv(p, dps=50):
    """max eig H_V of a one-mobile-ellipse scene at ``dps`` digits (mpmath), or None.

    Independent of the project's kernels: ζ by the PW function (Eqs. 25-27) with λ found
    by mpmath's root finder, A by central differences (h = 1e-20), f and v the singular
    vectors of the smallest singular value of A (mean f = 1, |v| = 1), and
    H_V = Σ_c f_c d²ζ_c/ds² along v by a central second difference (h = 1e-12).
    """
    try:
        import mpmath as mp
    except ImportError:
        return None
    mp.mp.dps = dps
    mob = int(np.flatnonzero(~p.frozen)[0])
    others = [j for (i, j, *_) in p.contacts if i == mob] + [i for (i, j, *_) in p.contacts if j == mob]

    def pmat(a, th):
        c, s = mp.cos(th), mp.sin(th)
        R = mp.matrix([[c, -s], [s, c]])
        return R * mp.diag([mp.mpf(float(a[0])) ** 2, mp.mpf(float(a[1])) ** 2]) * R.T

    fixed = [(mp.matrix([mp.mpf(float(v)) for v in p.centers[j]]),
              pmat(p.semiaxes[j], mp.mpf(float(p.orientations[j])))) for j in others]
    r0 = mp.matrix([mp.mpf(float(v)) for v in p.centers[mob]])
    th0 = mp.mpf(float(p.orientations[mob]))

    def zeta(q, k):
        rB, PB = fixed[k]
        PA = pmat(p.semiaxes[mob], th0 + q[2])
        r = rB - (r0 + mp.matrix([q[0], q[1]]))

        def F(lam):
            return lam * (1 - lam) * (r.T * mp.lu_solve(lam * PB + (1 - lam) * PA, r))[0]

        lam = mp.findroot(lambda x: mp.diff(F, x), mp.mpf("0.5"))
        return F(lam) - 1

    zero = [mp.mpf(0)] * 3
    h = mp.mpf("1e-20")
    A = mp.matrix(3, len(fixed))
    for k in range(len(fixed)):
        for d in range(3):
            qp, qm = list(zero), list(zero)
            qp[d] += h
            qm[d] -= h
            A[d, k] = (zeta(qp, k) - zeta(qm, k)) / (2 * h)
    U, S, W = mp.svd_r(A)  # A = U diag(S) W, S descending; A is 3 × 3 here
    f = W[W.rows - 1, :].T
    f = f / (sum(f) / f.rows)
    v = U[:, U.cols - 1]
    h2 = mp.mpf("1e-12")
    hv = mp.mpf(0)
    for k in range(len(fixed)):
        qp = [h2 * v[d] for d in range(3)]
        qm = [-h2 * v[d] for d in range(3)]
        hv += f[k] * (zeta(qp, k) - 2 * zeta(zero, k) + zeta(qm, k)) / h2**2
    return float(hv)


def float_hv(p):
    """max eig H_V of the certificate's own stress and floppy basis (float)."""
    c, _, _ = timed_certify(p)
    V, H = c.details["floppy_basis"], c.details["system"].stress_matrix(np.asarray(c.self_stress))
    return float(np.linalg.eigvalsh(V.T @ (H @ V))[-1])


# ------------------------------------------------------------------ main
def breaks(rows, name):
    """Largest ε at which each method stops: float test, proof in certify, direct proof."""
    rs = sorted((r for r in rows if r["scene"] == name and r.get("order")), key=lambda r: -r["eps"])
    truth = TRUTH[name]

    def first(pred):
        hit = [r["eps"] for r in rs if pred(r)]
        return hit[0] if hit else None

    return {"scene": name,
            "float_decides_down_to": min((r["eps"] for r in rs if r.get("verdict") == truth), default=None),
            "first_undecided": first(lambda r: r.get("verdict") != truth),
            "proof_in_certify_down_to": min((r["eps"] for r in rs if r.get("lower_bound")), default=None),
            "direct_proof_down_to": min((r["eps"] for r in rs
                                         if r.get("lower_bound") or r.get("lower_bound_direct")),
                                        default=None),
            "snap_failed_at": ", ".join(f"{r['eps']:.0e}" for r in rows
                                        if r["scene"] == name and r.get("verdict") == "snap failed") or None,
            "wrong_verdicts": sum(bool(r.get("wrong")) for r in rs)}


def chart(rows, path):
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = {"fig5": "C0", "fig5_flexible": "C1", "ellipse_among_four": "C2", "md_ellipses": "C3"}
    for name, col in colours.items():
        rs = [r for r in rows if r["scene"] == name and r.get("max_eig_HV") is not None]
        if not rs:
            continue
        e = np.array([r["eps"] for r in rs])
        m = np.array([abs(r["max_eig_HV"]) for r in rs])
        axes[0].loglog(e, m, "o-", color=col, label=f"{name}: |max eig H_V|")
        lb = [(r["eps"], r.get("lower_bound") or r.get("lower_bound_direct")) for r in rs]
        lb = [(x, y) for x, y in lb if y]
        if lb:
            axes[0].loglog(*zip(*lb), "x", color=col, ms=8, label=f"{name}: certified λ_min(H_k)")
        tol = [(r["eps"], 10 * r["zero_tol"]) for r in rs if r.get("zero_tol")]
        if tol and name == "fig5":
            axes[0].loglog(*zip(*tol), "k--", lw=1, label="10 × zero tol (decision band)")
        dec = [(r["eps"], r["t_rigorous"]) for r in rs]
        axes[1].loglog(*zip(*dec), "o-", color=col, label=name)
    axes[0].set_xlabel("α − 1")
    axes[0].set_ylabel("second-order margin")
    axes[0].legend(fontsize=7)
    axes[0].set_title("margin against α − 1 (filled: float; x: proof)")
    axes[1].set_xlabel("α − 1")
    axes[1].set_ylabel("CPU s, certify(rigorous=True)")
    axes[1].set_title("time")
    axes[1].legend(fontsize=7)
    save_figure(fig, path)


def main(argv=None):
    ap = quick_parser(__doc__, "decades only, scenes only")
    ap.add_argument("--out", default=str(IMG / "stability_sphere_point.png"))
    args = ap.parse_args(argv)
    step = 1.0 if args.quick else 0.5
    eps = 10.0 ** -np.arange(1.0, 13.0 + 1e-9, step)
    eps = np.concatenate([eps, [1e-14, 1e-15]])  # within SHAPE_RTOL: the merge
    rows = []
    for name in ("fig5", "fig5_flexible", "ellipse_among_four"):
        for e in eps:
            rows.append(row_for(name, float(e), scenes.scene(name, alpha=1.0 + float(e))))
    if not args.quick:
        t = time.process_time()
        disks = md_disks()
        print(f"MD disks: N = {disks.n}, {len(disks.contacts)} contacts, {time.process_time() - t:.1f} CPU s")
        for e in (1e-1, 3e-2, 1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7, 1e-8):
            t = time.process_time()
            try:
                p = md_ellipses(disks, e)
            except JamcertError as exc:
                rows.append({"scene": "md_ellipses", "eps": e, "verdict": "snap failed",
                             "reason": str(exc)[:110], "snap_s": time.process_time() - t})
                continue
            rows.append(row_for("md_ellipses", e, p, time.process_time() - t))
    cols = ["scene", "eps", "verdict", "order", "evidence", "evidence_rig", "n_contacts", "max_eig_HV",
            "zero_tol", "lower_bound", "lower_bound_direct", "t_default", "t_rigorous", "snap_s", "reason"]
    print(markdown_table(rows, cols, {"eps": ".1e", "t_default": ".3f", "t_rigorous": ".3f",
                                      "snap_s": ".2f"}))
    print()
    fits = []
    for name in TRUTH:
        rs = [r for r in rows if r["scene"] == name and r.get("verdict") == TRUTH[name]
              and r.get("max_eig_HV") is not None]
        if len(rs) >= 3:
            eps_d = [r["eps"] for r in rs]
            fit = {"scene": name, "range": f"{min(eps_d):.0e} … {max(eps_d):.0e}"}
            for key, cut in (("power_all", 1.0), ("power_eps<=1e-2", 1e-2), ("power_eps<=1e-4", 1e-4)):
                lo = [r for r in rs if r["eps"] <= cut]
                ok = len(lo) >= 2
                fit[key] = loglog_slope([r["eps"] for r in lo], [r["max_eig_HV"] for r in lo]) if ok else None
            fits.append(fit)
    print(markdown_table(fits, ["scene", "power_all", "power_eps<=1e-2", "power_eps<=1e-4", "range"],
                         {"power_all": ".3f", "power_eps<=1e-2": ".3f", "power_eps<=1e-4": ".3f"}))
    print()
    print(markdown_table([breaks(rows, n) for n in TRUTH if any(r["scene"] == n for r in rows)],
                         ["scene", "float_decides_down_to", "first_undecided", "proof_in_certify_down_to",
                          "direct_proof_down_to", "snap_failed_at", "wrong_verdicts"]))
    print()
    hp = []
    for e in (1e-2, 1e-8, 1e-11, 1e-13):
        p = scenes.fig5(alpha=1.0 + e)
        ref, flt = mp_hv(p), float_hv(p)
        if ref is None:
            print("mpmath not installed: no high-precision H_V")
            break
        hp.append({"eps": e, "float": flt, "mpmath_50_digits": ref, "rel_diff": abs(flt - ref) / abs(ref)})
    if hp:
        print(markdown_table(hp, ["eps", "float", "mpmath_50_digits", "rel_diff"],
                             {"eps": ".0e", "float": ".12g", "mpmath_50_digits": ".12g", "rel_diff": ".2g"}))
    chart(rows, Path(args.out))
    print(f"\nchart: {args.out}")
    return rows


if __name__ == "__main__":
    main()
