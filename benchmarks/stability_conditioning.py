"""Stability study: conditioning (issue 15, item 2; docs/stability.md, "Conditioning").

Three ways to make the rigidity matrix A ill-conditioned, each swept until a method breaks:

- **aspect ratio** α = 1.5 … 10: Fig. 5 (jammed, 2), the ellipse among four (jammed, 2;
  the SDP route) and the frozen-ring rectangular lattice 4 × 4 (jammed, 2);
- **size ratio** R/r = 1.4 … 10: a disk of radius r among three fixed disks of radius R
  at 120° (jammed, 1; Fig. 7 with unequal sizes), and, without ``--quick``, MD packings of
  40 disks, one third of them R/r times larger (p = 1e6, seed 1, snapped);
- **near-degenerate contact geometry**: Fig. 5's ellipse (α = 2) whose third contact foot
  is moved along the boundary so that its normal misses the common point I of the other
  two by δ = 1e-1 … 1e-14.  For every δ > 0, A (3 × 3) is nonsingular: no self-stress,
  and v = A⁻ᵀ 1 opens every contact at first order, so the truth is ``not_jammed`` (1);
  δ = 0 is Fig. 5 itself (``jammed``, 2).

For each point: cond(A) = σ_max / σ_min over the singular values the certificate counts
as nonzero, the smallest singular value counted as zero (``zero_rtol``), the verdict and
evidence of ``certify`` (default) and ``certify(rigorous=True)``, the margin the verdict
rests on (|max eig H_V| or the SDP's recomputed one for order 2, min f / max f for a
first-order ``jammed``, the LP (14) ε for a first-order flex) and the certified margin,
and CPU times.

Usage: ``PYTHONPATH=src python3 benchmarks/stability_conditioning.py [--quick]``
(``--quick``: no MD packings); prints markdown tables and writes
``docs/img/stability_conditioning.png``.  Times are ``time.process_time``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from stability_common import markdown_table, pyplot, quick_parser, save_figure, timed_certify, write_chart  # noqa: E402

from jamcert import scenes
from jamcert.packing import Packing

IMG = Path(__file__).resolve().parent.parent / "docs" / "img"


def small_disk_among_three(ratio):
    """A unit disk touching three fixed disks of radius ``ratio`` at 120° (jammed, 1)."""
    R = float(ratio)
    ang = np.deg2rad([90.0, 210.0, 330.0])
    centers = np.vstack([[0.0, 0.0], (1.0 + R) * np.column_stack([np.cos(ang), np.sin(ang)])])
    semi = np.vstack([[1.0, 1.0]] + [[R, R]] * 3)
    return Packing(dim=2, centers=centers, semiaxes=semi, orientations=np.zeros(4),
                   frozen=np.array([False, True, True, True]), contacts=[(0, 1), (0, 2), (0, 3)])


def md_size_ratio(ratio, n=40, seed=1):
    """A snapped MD packing of ``n`` disks, one third of them ``ratio`` times larger."""
    from jamcert.md import generate_packing
    from jamcert.snap import snap_to_contact

    semi = np.ones((n, 2))
    semi[: n // 3] *= ratio
    p = generate_packing(n, 2, semiaxes=semi, target_pressure=1e6, rng=seed)[0]
    return snap_to_contact(p).packing


def conditioning(c):
    """cond(A) over the nonzero singular values, and σ_min/σ_max, from the certificate."""
    system = c.details.get("system")
    if system is None:
        return None, None
    s = np.linalg.svd(np.asarray(system.A.todense() if hasattr(system.A, "todense") else system.A),
                      compute_uv=False)
    zero = c.checks.get("null_spaces", {}).get("zero_rtol", 0.0) or 0.0
    nonzero = s[s > zero * s[0] * (1 + 1e-12)] if zero > 0 else s[s > 0]
    return float(s[0] / nonzero[-1]), float(s[-1] / s[0])


def margin_of(c):
    """The quantity the verdict rests on (see the module docstring)."""
    if c.order == 2:
        sdp = c.checks.get("sdp")
        return abs(sdp["recomputed_max_eig"]) if sdp and "recomputed_max_eig" in sdp else (
            abs(c.max_eig_HV) if c.max_eig_HV is not None else None)
    st = c.checks.get("self_stress")
    if c.verdict == "jammed" and st:
        return st["min"] / st["max"]
    lp = c.checks.get("lp14")
    return lp.get("epsilon") if lp else None


def row_for(study, x, p, truth, extra=None):
    c0, t0, err0 = timed_certify(p)
    c1, t1, err1 = timed_certify(p, rigorous=True)
    row = {"study": study, "x": x, "truth": truth, **(extra or {})}
    if c0 is None or c1 is None:
        row.update({"verdict": "error", "reason": (err0 or err1)[:120]})
        return row
    cond, smin = conditioning(c0)
    rig = c1.rigorous or {}
    row.update({
        "cond": cond, "sigma_min_rel": smin,
        "zero_rtol": c0.checks.get("null_spaces", {}).get("zero_rtol"),
        "verdict": f"{c0.verdict} {c0.order}", "evidence": c0.evidence,
        "verdict_rig": f"{c1.verdict} {c1.order}", "evidence_rig": c1.evidence,
        "margin": margin_of(c0),
        "lower_bound": rig.get("lower_bound") if c1.evidence == "rigorous" else None,
        "approx": "approximate_stress" in c1.checks, "t_default": t0, "t_rigorous": t1,
        "reason": c1.reason[:140],
        "wrong": c0.verdict not in (truth, "inconclusive") or c1.verdict not in (truth, "inconclusive"),
    })
    return row


def sweep(quick):
    rows = []
    for a in (1.5, 2.0, 3.0, 5.0, 7.0, 10.0):
        for name in ("fig5", "ellipse_among_four"):
            rows.append(row_for(f"aspect: {name}", a, scenes.scene(name, alpha=a), "jammed"))
        rows.append(row_for("aspect: rectangular_lattice 4x4", a,
                            scenes.rectangular_lattice(4, 4, alpha=a), "jammed"))
    for r in (1.4, 2.0, 3.0, 5.0, 7.0, 10.0):
        rows.append(row_for("size: disk among three", r, small_disk_among_three(r), "jammed"))
    if not quick:
        for r in (1.4, 2.0, 4.0, 10.0):
            t = time.process_time()
            try:
                p = md_size_ratio(r)
            except Exception as exc:  # a failed snap is a result too
                rows.append({"study": "size: MD 40 disks", "x": r, "verdict": "error",
                             "reason": f"{type(exc).__name__}: {exc}"[:120]})
                continue
            rows.append(row_for("size: MD 40 disks", r, p, "jammed",
                                {"snap_s": time.process_time() - t}))
    for e in range(1, 15):
        rows.append(row_for("near-concurrent normals", 10.0 ** -e,
                            scenes.fig5_near_concurrent(2.0, 10.0 ** -e), "not_jammed"))
    return rows


def plot(rows, path):
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    groups = [("aspect", "aspect ratio α"), ("size", "size ratio R/r"),
              ("near", "δ (normal misses I by)")]
    for ax, (key, label) in zip(axes, groups, strict=True):
        studies = sorted({r["study"] for r in rows if r["study"].startswith(key)})
        for s in studies:
            rs = [r for r in rows if r["study"] == s and r.get("cond")]
            ax.loglog([r["x"] for r in rs], [r["cond"] for r in rs], "o-", label=f"{s}: cond(A)")
            mk = [r for r in rs if r.get("margin")]
            ax.loglog([r["x"] for r in mk], [r["margin"] for r in mk], "x:", label=f"{s}: margin")
            lb = [r for r in rs if r.get("lower_bound")]
            ax.loglog([r["x"] for r in lb], [r["lower_bound"] for r in lb], "+", ms=9,
                      label=f"{s}: certified λ_min(H_k)")
        if key == "near":
            for r in rows:
                if r["study"].startswith(key) and r.get("verdict"):
                    ok = r["verdict"].split()[0]
                    ax.annotate(ok[:3] + ("*" if r.get("wrong") else ""), (r["x"], 1.0), fontsize=6,
                                rotation=90)
            ax.invert_xaxis()
        ax.set_xlabel(label)
        ax.legend(fontsize=6)
    axes[0].set_ylabel("cond(A) (nonzero σ), margin, certified bound")
    save_figure(fig, path)


def main(argv=None):
    ap = quick_parser(__doc__, "no MD packings")
    args = ap.parse_args(argv)
    t0 = time.process_time()
    rows = sweep(args.quick)
    cols = ["study", "x", "cond", "zero_rtol", "verdict", "evidence", "verdict_rig", "evidence_rig",
            "margin", "lower_bound", "t_default", "t_rigorous"]
    print(markdown_table(rows, cols, {"t_default": ".2f", "t_rigorous": ".2f", "x": ".3g"}))
    print("\n## Reasons\n")
    print(markdown_table(rows, ["study", "x", "approx", "wrong", "reason"], {"x": ".3g"}))
    wrong = [r for r in rows if r.get("wrong")]
    print(f"\nwrong verdicts: {len(wrong)}" + "".join(
        f"\n  {r['study']} x = {r['x']:g}: {r['verdict']}, {r['verdict_rig']} ({r['evidence_rig']})"
        for r in wrong))
    write_chart(plot, (rows,), "stability_conditioning.png", t0)


if __name__ == "__main__":
    main()
