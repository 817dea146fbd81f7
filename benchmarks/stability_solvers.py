"""Stability study: solver tolerances (issue 15, item 2; docs/stability.md, "Solver tolerances").

LP (13) (``max ε s.t. A f = 0, f ≥ ε e, eᵀf = M``, `jamcert.opt.lp.strict_self_stress`,
the A form: every row of A f = 0 is a constraint) and the pre-stress SDP of Section V.B
(``max t s.t. S w ≥ 0, eᵀS w = M, Σ w_k G_k + t I ⪯ 0``, `jamcert.opt.sdp.solve_sdp`, the
direct method) are solved by every backend cvxpy has for them (LP: Clarabel, HiGHS,
OSQP, SCS; SDP: Clarabel, SCS) at tolerance settings 1e-3 … 1e-10 (Clarabel: tol_feas =
tol_gap_abs = tol_gap_rel; HiGHS: primal/dual feasibility tolerances (its floor is 1e-10);
OSQP and SCS: eps_abs = eps_rel).  For each solve:

- what the backend *reports*: its status through cvxpy (``optimal`` claims the setting
  was met) and, for the SDP, its t;
- what it *delivers*, recomputed on the original matrices: ‖A f‖/(‖A‖₂‖f‖), min f
  (mean f = 1), the error of ε against the reference ε* (Clarabel at the project's
  defaults, re-checked); for the SDP, t_rec = −λ_max(Σ w_k G_k) and min f of f = S w;
- what the certifier's re-checks make of it: the status of the project's solver layer
  (``optimal`` only when the recomputed KKT residuals pass `jamcert.opt.checks`;
  ``inaccurate`` otherwise) for LP (13), and `prestress_stability`'s status (which
  recomputes t from w) for the SDP;
- CPU time.

A setting *lies* when the backend says ``optimal`` but a recomputed residual exceeds 10×
the setting or 10× the residual it reports (or min f < −10× the setting: the "self-stress"
pulls).  It *misleads* when it says ``optimal`` and the answer is wrong for the question
asked though within its tolerance: LP (13) "solved" where no self-stress exists, or an
SDP t of the wrong sign or more than 10% from t*.

Scenes: Fig. 5 (α = 2; one self-stress), the 6 × 6 frozen-ring rectangular lattice (α = 2;
many stresses, SDP), the ellipse among four (SDP) at α = 2 and at α − 1 = 1e-6 (the
SDP's t ~ 1e-5), `fig5_near_concurrent` at δ = 1e-6 (A nonsingular with σ_min/σ_max ≈
1e-7: LP (13) is infeasible, but only by that much), and, without ``--quick``, a snapped MD
packing of 60 binary disks (p = 1e6, seed 1, from the cache of
benchmarks/stability_distance.py).  Usage:
``PYTHONPATH=src python3 benchmarks/stability_solvers.py [--quick]``; prints markdown tables
and writes ``docs/img/stability_solvers.png``.  Times are ``time.process_time``.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path

import numpy as np
from stability_common import markdown_table, pyplot, quick_parser, save_figure, write_chart  # noqa: E402

from jamcert import certify, scenes
from jamcert.opt import lp, sdp
from jamcert.opt.solve import backend_options
from jamcert.rigidity.spectral import projected_stress

IMG = Path(__file__).resolve().parent.parent / "docs" / "img"
TOLS = (1e-3, 1e-4, 1e-6, 1e-8, 1e-10)


def tol_options(solver, tol):
    """The backend's tolerance options set to ``tol``."""
    if solver == "clarabel":
        return {"tol_feas": tol, "tol_gap_abs": tol, "tol_gap_rel": tol}
    if solver == "highs":
        return {"highs_options": {"primal_feasibility_tolerance": tol,
                                  "dual_feasibility_tolerance": tol,
                                  "ipm_optimality_tolerance": tol}}
    return {"eps_abs": tol, "eps_rel": tol}


def scene_systems(quick):
    """(name, A dense, S, G) of each scene, from its certificate."""
    out = []
    todo = [("fig5", scenes.fig5(2.0)), ("ellipse_among_four", scenes.ellipse_among_four(2.0)),
            ("rectangular_lattice 6x6", scenes.rectangular_lattice(6, 6, alpha=2.0)),
            # ill-conditioned: the sphere point (SDP margin ~8 (α − 1)), and A nearly singular
            # with no self-stress at all (LP (13) is infeasible, by σ_min ≈ 0.09 δ)
            ("ellipse_among_four, α − 1 = 1e-6", scenes.ellipse_among_four(1.0 + 1e-6)),
            ("fig5_near_concurrent, δ = 1e-6", scenes.fig5_near_concurrent(2.0, 1e-6))]
    if not quick:
        from stability_distance import cached_packing

        from jamcert.snap import snap_to_contact

        todo.append(("MD 60 disks, snapped", snap_to_contact(cached_packing("disks", 1e6)[0]).packing))
    for name, p in todo:
        c = certify(p)
        d = c.details
        system, S, V = d["system"], d["stress_basis"], d["floppy_basis"]
        A = system.A.toarray() if hasattr(system.A, "toarray") else np.asarray(system.A)
        G = None
        if S is not None and V is not None and V.shape[1] and S.shape[1] > 1:
            G = np.stack([projected_stress(V, system.stress_matrix(S[:, q])) for q in range(S.shape[1])])
        out.append((name, A, S, G, c.verdict))
    return out


CVXPY_NAMES = {"clarabel": "CLARABEL", "highs": "HIGHS", "osqp": "OSQP", "scs": "SCS"}


def reported_residuals(solver, prob):
    """(primal, dual) residuals as the backend reports them through cvxpy, or None."""
    es = prob.solver_stats.extra_stats if prob.solver_stats is not None else None
    if es is None:
        return None, None  # Clarabel through cvxpy 1.9: the status only
    if solver == "scs":
        return es["info"]["res_pri"], es["info"]["res_dual"]
    if solver == "osqp":
        return es.info.prim_res, es.info.dual_res
    if solver == "highs":
        return es.max_primal_infeasibility, es.max_dual_infeasibility
    return None, None


def lp13_direct(A, solver, tol):
    """LP (13) in the A form, solved by the backend directly through cvxpy."""
    import cvxpy as cp

    m = A.shape[1]
    f, eps = cp.Variable(m), cp.Variable()
    prob = cp.Problem(cp.Maximize(eps), [A @ f == 0, f >= eps, cp.sum(f) == m])
    try:
        prob.solve(solver=CVXPY_NAMES[solver], **backend_options(solver, tol_options(solver, tol)))
    except Exception as exc:  # a solver failure is a result too
        return f"error: {type(exc).__name__}", None, None, None
    rp, rd = reported_residuals(solver, prob)
    fv = None if f.value is None else np.asarray(f.value, dtype=float)
    return prob.status, fv, rp, rd


def lp_rows(name, A, solvers):
    norm_a = np.linalg.norm(A, 2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        # the reference: HiGHS's simplex vertex at the project's defaults (re-checked)
        ref = lp.strict_self_stress(A, solver="highs" if "highs" in solvers else "clarabel")
    eps_ref = ref.epsilon
    rows = []
    for solver in solvers:
        for tol in TOLS:
            t = time.process_time()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                status, f, rp, rd = lp13_direct(A, solver, tol)
                t_direct = time.process_time() - t
                r = lp.strict_self_stress(A, solver=solver, solver_options=tol_options(solver, tol),
                                          find_flex=False)
            row = {"scene": name, "solver": solver, "tol": tol, "reported": status,
                   "rep_primal": rp, "rep_dual": rd, "checked": r.status, "kind": r.kind,
                   "t": t_direct}
            if f is not None:
                # recomputed on the original A, in cvxpy's own (absolute, ∞-norm) measure too
                row["rec_primal"] = float(max(np.abs(A @ f).max(), abs(f.sum() - f.size),
                                              max(0.0, float(np.max(f.min() - f)))))
                f = f / np.mean(f)
                row.update({"rel_Af": float(np.linalg.norm(A @ f) / (norm_a * np.linalg.norm(f))),
                            "min_f": float(f.min()),
                            "eps_err": abs(float(f.min()) - eps_ref) if eps_ref is not None else None})
                row["lies"] = status == "optimal" and (
                    (rp is not None and row["rec_primal"] > 10 * max(rp, tol))
                    or row["rel_Af"] > 10 * tol or row["min_f"] < -10 * tol
                    or (row["eps_err"] is not None and row["eps_err"] > 10 * tol))
                row["misleads"] = status == "optimal" and eps_ref is None  # LP (13) is infeasible
            rows.append(row)
    return rows, eps_ref


def sdp_rows(name, S, G):
    rows = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = sdp.prestress_stability(S, G, solver="clarabel", method="direct")
    for solver in ("clarabel", "scs"):
        for tol in TOLS:
            opts = backend_options(solver, tol_options(solver, tol), problem="sdp")
            t = time.process_time()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                raw = sdp.solve_sdp(S, G, solver=solver, options=opts)
                chk = sdp.prestress_stability(S, G, solver=solver, method="direct",
                                              solver_options=tol_options(solver, tol))
            dt = time.process_time() - t
            row = {"scene": name, "solver": solver, "tol": tol, "reported": raw.backend_status,
                   "t_reported": raw.t, "checked": chk.status, "t_checked": chk.t, "t": dt,
                   "t_ref": ref.t}
            if raw.w is not None:
                f = S @ raw.w
                scale = np.mean(f) if np.mean(f) != 0 else 1.0
                X = np.tensordot(raw.w, G, axes=1)
                row["t_rec"] = float(-np.linalg.eigvalsh(0.5 * (X + X.T)).max() / scale)
                row["min_f"] = float(f.min() / scale)
                row["t_err"] = abs(raw.t / scale - row["t_rec"]) if raw.t is not None else None
                row["lies"] = row["reported"] == "optimal" and (
                    row["t_err"] > 10 * tol * max(1.0, abs(row["t_rec"])) or row["min_f"] < -10 * tol)
                # "optimal", but the t it reports is not the margin: off by > 10% of t*, or of
                # the other sign (a user reading t would conclude the wrong way)
                if row["reported"] == "optimal" and raw.t is not None and ref.t:
                    row["misleads"] = bool(np.sign(raw.t) != np.sign(ref.t)
                                           or abs(raw.t / scale - ref.t) > 0.1 * abs(ref.t))
            rows.append(row)
    return rows


def plot(lrows, srows, path):
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    marks = {"clarabel": "o", "highs": "s", "osqp": "^", "scs": "v"}
    # the LP's rows count when rel_Af is nonzero, the SDP's when t_err exists (as before)
    for axis, rows, col, ylabel, size in (
            (ax, lrows, "rel_Af", "LP (13): recomputed ‖Af‖/(‖A‖‖f‖)", 5),
            (bx, srows, "t_err", "SDP: |t reported − t recomputed|", 6)):
        for (scene, solver) in sorted({(r["scene"], r["solver"]) for r in rows}):
            rs = [r for r in rows if r["scene"] == scene and r["solver"] == solver
                  and (r.get(col) if col == "rel_Af" else r.get(col) is not None)]
            axis.loglog([r["tol"] for r in rs], [max(r[col], 1e-17) for r in rs], marks[solver] + "-",
                        label=f"{solver}, {scene}", ms=4, lw=0.8)
        axis.loglog([1e-10, 1e-3], [1e-10, 1e-3], "k--", lw=0.8, label="= setting")
        axis.invert_xaxis()
        axis.set_xlabel("tolerance setting")
        axis.set_ylabel(ylabel)
        axis.legend(fontsize=size)
    save_figure(fig, path)


def main(argv=None):
    import cvxpy

    ap = quick_parser(__doc__, "no MD packing")
    args = ap.parse_args(argv)
    installed = set(cvxpy.installed_solvers())
    solvers = [s for s, name in (("clarabel", "CLARABEL"), ("highs", "HIGHS"), ("osqp", "OSQP"),
                                 ("scs", "SCS")) if name in installed]
    print(f"cvxpy {cvxpy.__version__}, installed: {sorted(installed)}; LP backends used: {solvers}\n")
    t0 = time.process_time()
    lrows, srows = [], []
    for name, A, S, G, verdict in scene_systems(args.quick):
        rows, eps_ref = lp_rows(name, A, solvers)
        print(f"{name}: A {A.shape}, verdict {verdict}, reference ε* = {eps_ref}")
        lrows += rows
        if G is not None:
            srows += sdp_rows(name, S, G)
    fmt = {"tol": ".0e", "t": ".3f", "rep_primal": ".1e", "rec_primal": ".1e", "rep_dual": ".1e",
           "rel_Af": ".2e", "min_f": ".3g", "eps_err": ".1e",
           "t_reported": ".6g", "t_rec": ".6g", "t_checked": ".6g", "t_err": ".1e", "t_ref": ".6g"}
    print("\n## LP (13)\n")
    print(markdown_table(lrows, ["scene", "solver", "tol", "reported", "rep_primal", "rec_primal",
                                 "rep_dual", "rel_Af", "min_f", "eps_err", "checked", "lies", "misleads",
                                 "t"], fmt))
    print("\n## Pre-stress SDP (direct)\n")
    print(markdown_table(srows, ["scene", "solver", "tol", "reported", "t_reported", "t_rec", "t_err",
                                 "min_f", "checked", "t_checked", "lies", "misleads", "t"], fmt))
    mis = [r for r in lrows + srows if r.get("misleads")]
    print(f"\n'optimal' answers that mislead: {len(mis)}" + "".join(
        f"\n  {r['scene']}, {r['solver']} at {r['tol']:.0e}: checked {r['checked']}" for r in mis))
    lies = [r for r in lrows + srows if r.get("lies")]
    print(f"\nlying settings: {len(lies)}" + "".join(
        f"\n  {r['scene']}, {r['solver']} at {r['tol']:.0e}: reported {r['reported']}, checked {r['checked']}"
        for r in lies))
    write_chart(plot, (lrows, srows), "stability_solvers.png", t0)


if __name__ == "__main__":
    main()
