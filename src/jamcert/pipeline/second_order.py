"""Second order (Section V.C step 3, numerics of Section VI.B): a strict self-stress and floppy modes.

`hv_test` decides on H_V = Vᵀ H(f) V (dense route), handing several self-stresses to
`prestress_sdp`; `hk_test` decides on H_k = k A Aᵀ − H(f) (sparse route); a positive
curvature is extended to an unjamming motion by `second_order_witness`.  A ``jammed``
outcome here is numerical: `rigorous.attach_proof` may strengthen it.

The *largest* eigenvalue of H_V decides (the sign convention of `certify`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse.linalg as spla

from ..packing import Shape
from ..rigidity.spectral import (
    ldl_inertia,
    projected_stress,
    smallest_eigs_shift_invert,
)
from ..tolerances import (
    BUNDLE_F_MIN,
    DECISION_BAND,
    HK_FLOPPY_RTOL,
    HK_SHIFT_RTOL,
    HV_EIG_RTOL,
    LP13_BASIS_MAX,
    PAPER_K,
    PRESTRESS_SDP_MAX_FLOPPY,
    RANK_RTOL,
    SDP_FLEX_MAX_TRIES,
    SDP_STRESS_RESIDUAL_RTOL,
    STRESS_RESIDUAL_FACTOR,
    STRESS_SIGN_RTOL,
)
from .margins import BELOW, side, sign_class
from .stages import Backbone, NullSpaceResult, Outcome, inconclusive, preceded_by
from .witness import find_witness


def eig_tol(H) -> float:
    """Zero tolerance for eigenvalues of H_V = Vᵀ H V (‖V‖ = 1): relative to H(f), never
    to H_V itself — an H_V that is exactly zero must not pass as negative definite."""
    scale = float(abs(H).max()) if H.nnz else 0.0
    return HV_EIG_RTOL * max(scale, 1e-300)


def hv_test(backbone: Backbone, system, nulls: NullSpaceResult, f, *, solver, clock,
            method="auto") -> Outcome:
    """Second order on the dense route: the largest eigenvalue of H_V = Vᵀ H(f) V.

    Negative definite ⇒ ``jammed`` (pre-stress stable); several self-stresses ⇒
    `prestress_sdp` (with ``method="auto"``, `prestress_bundle` beyond
    PRESTRESS_SDP_MAX_FLOPPY floppy modes); a positive eigenvalue with a unique stress ⇒
    its eigenvector goes to `second_order_witness`; zero within tolerance ⇒
    ``inconclusive`` (third order decides).
    """
    V = nulls.V
    with clock("second_order"):
        H = system.stress_matrix(f)
        w, X = np.linalg.eigh(projected_stress(V, H))
    tol = eig_tol(H)
    lmax = float(w[-1])
    checks = {"H_V": {"max_eig": lmax, "min_eig": float(w[0]), "zero_tol": tol}}
    # the margins rule: "negative definite" needs lmax beyond DECISION_BAND·tol
    sign = sign_class(lmax, tol)
    if sign == "negative":
        return Outcome("jammed", 2, "numerical", "H_V = V^T H(f) V is negative definite for a strict "
                       "self-stress (pre-stress stable)", f=f, max_eig=lmax, checks=checks)
    if nulls.n_stresses > 1 and method == "auto" and nulls.n_floppy > PRESTRESS_SDP_MAX_FLOPPY:
        # the dense SDP would be slow here (docs/lp_sdp.md): the bundle method needs no V
        return preceded_by(checks, prestress_bundle(backbone, system, nulls, f, solver=solver,
                                                    clock=clock))
    if nulls.n_stresses > 1:
        return preceded_by(checks, prestress_sdp(backbone, system, nulls, f, lmax, solver=solver,
                                                 clock=clock))
    if lmax > 0 and sign != "zero":
        # a motion proves itself: an undecided positive eigenvalue may still give a witness
        found = second_order_witness(backbone, system, f, V @ X[:, -1], lmax, solver=solver, clock=clock)
        if found.verdict == "not_jammed":
            return preceded_by(checks, found)
        return preceded_by(checks, inconclusive(2, f"H_V has a positive eigenvalue {lmax:.3g}, but "
                                                f"{found.reason}", found.checks, f=f, max_eig=lmax))
    if sign is None:
        return inconclusive(2, f"the largest eigenvalue of H_V ({lmax:.3g}) is within a factor "
                               f"{DECISION_BAND:g} of its zero tolerance {tol:.2g}: rounding, not the "
                               "packing, would decide its sign", checks, f=f, max_eig=lmax)
    return inconclusive(2, f"the largest eigenvalue of H_V is zero within tolerance ({lmax:.3g}, "
                           f"tol {tol:.2g}): third-order terms would decide", checks, f=f, max_eig=lmax)


def prestress_sdp(backbone: Backbone, system, nulls: NullSpaceResult, f_lp, lmax_lp, *, solver,
                  clock) -> Outcome:
    """Several self-stresses: the pre-stress SDP (`jamcert.opt.sdp.prestress_stability`).

    t* > 0 with the returned f re-checked (H_V(f) negative definite by an eigenvalue
    computation, f ≥ 0, ‖A f‖ small) ⇒ ``jammed``.  Otherwise `sdp_flex` looks for a
    second-order flex among the directions of the SDP's dual and the top eigenvectors of
    H_V, else ``inconclusive`` with the best candidate's numbers in ``checks["sdp_flex"]``.
    """
    from ..opt import sdp
    from ..opt.solve import SDP_SOLVERS

    S, V = nulls.S, nulls.V
    # an LP-only backend cannot take the SDP: Clarabel does, and the route says so
    sdp_solver = solver if solver in SDP_SOLVERS else "clarabel"
    with clock("sdp"):
        G = np.stack([projected_stress(V, system.stress_matrix(S[:, q])) for q in range(S.shape[1])])
        res = sdp.prestress_stability(S, G, solver=sdp_solver)
        record = {"status": res.status, "t": res.t, "message": res.message, "solver": sdp_solver}
        checks = {"sdp": record}
        if (res.t is None or res.status not in ("optimal", "infeasible")) and sdp_solver != "scs":
            # Clarabel can stop with a solver error on these SDPs; SCS is the measured fallback
            clock.fell_back("sdp", sdp_solver, "scs", f"{res.status}: {res.message}")
            alt = sdp.prestress_stability(S, G, solver="scs")
            checks["sdp_fallback_scs"] = {"status": alt.status, "t": alt.t, "message": alt.message}
            if alt.t is not None and (res.t is None or alt.t > res.t):
                res = alt
                record["answer_from"] = "scs"
    if res.f is not None and res.t is not None and res.t > 0:
        f = np.asarray(res.f, dtype=float)
        Hf = system.stress_matrix(f)
        lmax = float(np.linalg.eigvalsh(projected_stress(V, Hf))[-1])
        af = float(np.linalg.norm(system.A @ f) / (np.linalg.norm(f) * max(nulls.sigma_max, 1e-300)))
        record.update({"recomputed_max_eig": lmax, "min_f": float(f.min()), "rel_residual_Af": af})
        if (sign_class(lmax, eig_tol(Hf)) == "negative" and f.min() >= -STRESS_SIGN_RTOL * f.max()
                and af < SDP_STRESS_RESIDUAL_RTOL):
            return Outcome("jammed", 2, "numerical", "the pre-stress SDP found a self-stress making H_V "
                           "negative definite (re-checked by an eigenvalue computation)", f=f,
                           max_eig=lmax, checks=checks)
    found = sdp_flex(backbone, system, nulls, G, res, f_lp, solver=solver, clock=clock)
    if found.verdict == "not_jammed":
        return preceded_by(checks, found)
    return inconclusive(2, f"several self-stresses and neither the LP (13) stress (max eig H_V = "
                           f"{lmax_lp:.3g}) nor the SDP ({res.status}, t = {res.t}) blocks every "
                           f"floppy mode, and {found.reason}", {**checks, **found.checks},
                        f=f_lp, max_eig=lmax_lp)


def sdp_flex(backbone: Backbone, system, nulls: NullSpaceResult, G, res, f_lp, *, solver,
             clock) -> Outcome:
    """Search a second-order flex Q̇ = V x when no self-stress blocks every floppy mode.

    Candidates (`jamcert.opt.sdp.flex_directions`): the top eigenvectors of H_V for the
    SDP's and LP (13)'s stresses, the range of the SDP's dual Z and random directions in
    it.  Each is screened by its least curvature over the self-stresses met so far,
    min_f xᵀH_V(f)x with mean force 1 (an upper bound on LP (19)'s ε*: a candidate some
    known stress blocks cannot be a strict flex); the best unscreened-out one gets LP (18)
    and a motion check (`second_order_witness`), and LP (18)'s dual — the stress that
    blocks it most — joins the screen.  At most SDP_FLEX_MAX_TRIES candidates are tried.

    The dual Z is re-checked first: LP (19) on the mixed curvatures ⟨VᵀH_cV, Z⟩ gives
    ε(Z) = min_f ⟨H_V(f), Z⟩; ε(Z) > 0 shows no self-stress blocks every floppy mode
    (``checks["sdp_flex"]["dual_epsilon"]``).

    Returns
    -------
    Outcome
        ``not_jammed`` (order 2, witness), or ``inconclusive`` with ``checks["sdp_flex"]``:
        the number of candidates and tries, and per try its kind, H_V curvature, screen and
        LP (18) ε; the witness record of the best try is ``checks["witness"]``.
    """
    from ..opt import lp, sdp

    S, V = nulls.S, nulls.V
    m = S.shape[0]
    # the SDP's stress first when it gave one: its H_V is the best found
    stresses = [np.asarray(f, dtype=float) for f in (res.f, f_lp) if f is not None]
    extra, hv, tops = [], [], []
    for f in stresses:
        Hf = system.stress_matrix(f)
        hv.append(projected_stress(V, Hf))
        w, X = np.linalg.eigh(hv[-1])
        tops.append(float(w[-1]))
        extra.append(X[:, -2:][:, w[-2:] > eig_tol(Hf)][:, ::-1])
    lmax = tops[0]
    X, kinds = sdp.flex_directions(res.dual, np.hstack(extra))
    record = {"n_candidates": len(kinds), "dual_rank": kinds.count("dual_eigvec")}
    if not kinds:
        return inconclusive(2, "no candidate flex direction (no dual, no positive curvature)",
                            {"sdp_flex": {**record, "tries": []}})
    if res.dual is not None:
        with clock("lp18"):
            dual = lp.second_order_flex(system.A, np.einsum("kab,ab->k", sdp_contact_forms(system, V),
                                                            res.dual), solver=solver)
        record["dual_epsilon"] = dual.epsilon
    # the stresses of the screen in the basis S (f = S w: their curvatures are those of H_V)
    screen = [S @ np.linalg.lstsq(S, f * (m / f.sum()), rcond=None)[0] for f in stresses]
    return flex_search(backbone, system, (V @ X, kinds), screen, lmax, solver=solver, clock=clock,
                       key="sdp_flex", record=record, curvature=np.einsum("aj,ab,bj->j", X, hv[0], X),
                       found=f"no self-stress blocks every floppy mode (SDP t = {res.t:.3g})",
                       max_eig=lmax)


def sdp_contact_forms(system, V) -> np.ndarray:
    """Vᵀ H_c V for every contact c, (M, n, n): ⟨Vᵀ H_c V, Z⟩ is contact c's mixed curvature."""
    idx = np.maximum(system.index, 0)
    rows = np.where((system.index >= 0)[:, :, None], V[idx], 0.0)  # (M, K, n)
    return np.einsum("cka,ckl,clb->cab", rows, system.blocks, rows)


def hk_test(backbone: Backbone, system, nulls: NullSpaceResult, f, *, solver, clock) -> Outcome:
    """Second order on the sparse route: H_k = k A Aᵀ − H(f) with k = PAPER_K·max|H|/max|AAᵀ|.

    The LDLᵀ inertia of H_k − DECISION_BAND·tol·I and the eigenvalues nearest
    −HK_SHIFT_RTOL·max|H|: no eigenvalue below the margin and λ_min positive beyond it ⇒
    ``jammed``.  H_k not positive definite proves nothing at finite k unless its
    eigenvector, projected on null(Aᵀ), is a floppy mode that yields a checked witness.
    With several self-stresses (and their basis S) the LP (13) stress is tested by the
    inertia of H_k − DECISION_BAND·tol·I alone, and when it does not do,
    `prestress_bundle` searches every self-stress.
    """
    A = system.A
    several = nulls.n_stresses > 1 and nulls.S is not None
    with clock("second_order"):
        H = system.stress_matrix(f)
        AAt = system.gram()
        hmax = float(abs(H).max()) if H.nnz else 1.0
        k_eig = PAPER_K * hmax / float(abs(AAt).max())
        Hk = (k_eig * AAt - H).tocsc()
        tol = HV_EIG_RTOL * hmax
        # the margins rule: positive definite means no eigenvalue below DECISION_BAND·tol,
        # counted by LDLᵀ inertia (independent of the eigensolver)
        neg = ldl_inertia(Hk, DECISION_BAND * tol)
        if not several:
            # with several stresses only "is the LP (13) stress enough?" is asked, by the
            # inertia alone: on the periodic 60×60 lattice ARPACK ran for minutes on the
            # cluster of floppy eigenvalues near 0, and the bundle does its own eigensolves
            n_eigs = min(4, Hk.shape[0] - 1)
            w, X = smallest_eigs_shift_invert(Hk, k=n_eigs, shift=-HK_SHIFT_RTOL * hmax)
            if neg and w[0] >= DECISION_BAND * tol:
                # the inertia counts eigenvalues below the margin that the solve near 0 did not
                # return (an MD ellipse packing: lambda_min = -0.089 missed, 0.0067 returned): solve again
                # below the whole spectrum, lambda(H_k) >= -||H||_2 >= -||H||_inf
                hinf = float(abs(H).sum(axis=1).max()) if H.nnz else 1.0
                w, X = smallest_eigs_shift_invert(Hk, k=n_eigs, shift=-2.0 * hinf)
    if several:
        checks = {"H_k": {"k": k_eig, "n_negative_ldl_margin": neg, "zero_tol": tol}}
        if neg == 0:
            return Outcome("jammed", 2, "numerical", f"H_k = k A A^T - H(f) is positive definite "
                           f"(k = {k_eig:.3g}; LDL^T inertia of H_k - {DECISION_BAND:g} tol I: 0 "
                           "negative)", f=f, checks=checks)
        # the LP (13) stress does not do: maximise λ_min(H_k) over every self-stress
        return preceded_by(checks, prestress_bundle(backbone, system, nulls, f, solver=solver,
                                                    clock=clock))
    lmin = float(w[0])
    record = {"k": k_eig, "n_negative_ldl": neg, "smallest_eigs": w.tolist(), "zero_tol": tol}
    checks = {"H_k": record}
    if neg == 0 and sign_class(lmin, tol) == "positive":
        return Outcome("jammed", 2, "numerical", f"H_k = k A A^T - H(f) is positive definite "
                       f"(k = {k_eig:.3g}, lambda_min = {lmin:.3g}; LDL^T inertia of H_k - "
                       f"{DECISION_BAND:g} tol I: 0 negative)", f=f, checks=checks)
    why = "it is zero within tolerance"
    if lmin < -tol:
        # an eigenvector of H_k is floppy only up to O(‖H‖/kσ²): project it on null(Aᵀ)
        x = X[:, 0]
        z = spla.lsqr(A, x, atol=1e-15, btol=1e-15, iter_lim=20 * A.shape[0])[0]
        qdot = x - A @ z
        floppy = float(np.linalg.norm(A.T @ qdot) / (np.sqrt(abs(AAt).max()) * np.linalg.norm(qdot)))
        record["floppy_residual"] = floppy
        why = f"its eigenvector is not a floppy mode (residual {floppy:.2g})"
        if floppy < HK_FLOPPY_RTOL:
            found = second_order_witness(backbone, system, f, qdot, -lmin, solver=solver, clock=clock)
            if found.verdict == "not_jammed":
                return preceded_by(checks, found)
            checks.update(found.checks)
            why = found.reason
    if nulls.n_stresses > 1:
        why += ("; with several self-stresses and no basis of them (overconstrained, more than "
                f"{LP13_BASIS_MAX}) the sparse route tries only the LP (13) stress")
    return inconclusive(2, f"H_k is not positive definite at k = {k_eig:.3g} (lambda_min = {lmin:.3g}), "
                           f"which proves nothing at finite k, and {why}", checks, f=f)


def prestress_bundle(backbone: Backbone, system, nulls: NullSpaceResult, f_lp, *, solver,
                     clock) -> Outcome:
    """Several self-stresses without the dense SDP: max over f = S w of λ_min(H_k(w)).

    `jamcert.opt.bundle.maximise_min_eig` from the LP (13) stress, at the stiffness of
    `hk_test` (k = PAPER_K·max|H(f)|/max|AAᵀ|, Section VI.B: H_k ≻ 0 implies H_V ≺ 0 at any
    k).  Its answer is re-checked like every other (`bundle_recheck`): f = S w against A
    (the equilibrium limit of `first_order.find_self_stress`), f strictly positive and
    H_k(w) − DECISION_BAND·tol·I positive definite by an LDLᵀ inertia, all by the margins
    rule ⇒ ``jammed`` (numerical; `rigorous.attach_proof` proves the same H_k).  Otherwise
    the directions the method could not lift — the bottom eigenvectors of the best H_k(w)
    and the cutting-plane LP's dual point — are candidate flexes (`flex_search`).
    """
    from ..opt.bundle import maximise_min_eig, min_eig_stiffness

    S, A = nulls.S, system.A
    m = A.shape[1]
    w0 = np.linalg.lstsq(S, f_lp, rcond=None)[0]
    f0 = S @ w0
    # the strictest stress LP (13) found bounds how strict the bundle's may be asked to be
    f_min = min(BUNDLE_F_MIN, 0.5 * float(f0.min()) * m / float(f0.sum()))
    with clock("bundle"):
        k = min_eig_stiffness(system, f_lp, PAPER_K)
        tol = HV_EIG_RTOL * float(abs(system.stress_matrix(f_lp)).max())
        res = maximise_min_eig(system, S, w0, k, f_min=f_min, floor=DECISION_BAND * tol)
    record = {"status": res.status, "lambda_min": res.lam, "upper_bound": res.upper, "k": res.k,
              "iterations": res.iterations, "factorizations": res.factorizations,
              "f_min": f_min, "message": res.message, "time": res.wall_time}
    checks = {"bundle": record}
    f = res.f * (m / res.f.sum())
    verdict = bundle_recheck(system, nulls, f, res.k, record)
    if verdict is None:
        return Outcome("jammed", 2, "numerical", f"a self-stress found by the bundle method makes "
                       f"H_k = k A A^T - H(f) positive definite (k = {res.k:.3g}, lambda_min = "
                       f"{res.lam:.3g}; re-checked: |Af|, f > 0, LDL^T inertia of H_k - margin I)",
                       f=f, checks=checks)
    with clock("flex_candidates"):
        candidates = bundle_candidates(system, res)
    found = flex_search(backbone, system, candidates, [f, f_lp], -res.lam, solver=solver, clock=clock)
    if found.verdict == "not_jammed":
        return preceded_by(checks, found)
    bound = "" if res.upper is None else f" (cutting-plane upper bound {res.upper:.3g})"
    return inconclusive(2, f"several self-stresses and the bundle method found none making H_k "
                           f"positive definite ({verdict}; best lambda_min = {res.lam:.3g}{bound}, "
                           f"k = {res.k:.3g}), which proves nothing at finite k, and {found.reason}",
                        {**checks, **found.checks}, f=f_lp)


def bundle_recheck(system, nulls: NullSpaceResult, f, k, record) -> str | None:
    """Re-check the bundle's stress f (mean 1) against the original matrices.

    Returns None when f is a strict self-stress (‖A f‖/(σ_max‖f‖) below the equilibrium
    limit, min f/max f positive, both beyond the margins band) and H_k = k A Aᵀ − H(f) is
    positive definite beyond DECISION_BAND times its zero tolerance (LDLᵀ inertia of
    H_k − DECISION_BAND·tol·I, independent of the eigensolver), else what failed.  The
    numbers go into ``record``.
    """
    from .first_order import relative_residual

    limit = STRESS_RESIDUAL_FACTOR * max(nulls.zero_rtol, RANK_RTOL)
    af = relative_residual(system.A, f, nulls.sigma_max)
    H = system.stress_matrix(f)
    tol = HV_EIG_RTOL * float(abs(H).max())
    neg = ldl_inertia((k * system.gram() - H).tocsc(), DECISION_BAND * tol)
    record.update({"rel_residual_Af": af, "residual_limit": limit, "min_f": float(f.min()),
                   "max_f": float(f.max()), "n_negative_ldl": neg, "zero_tol": tol})
    if side(af, limit) != BELOW:
        return f"its stress fails the equilibrium re-check (|Af|/(|A||f|) = {af:.2g}, limit {limit:.2g})"
    if sign_class(float(f.min()) / float(f.max()), STRESS_SIGN_RTOL) != "positive":
        return f"its stress is not strictly positive (min f = {f.min():.3g})"
    if sign_class(record["lambda_min"], tol) != "positive" or neg != 0:
        return ("H_k is not positive definite beyond the margin (LDL^T: "
                f"{neg} eigenvalue(s) below {DECISION_BAND * tol:.2g})")
    return None


def bundle_candidates(system, res):
    """Candidate floppy directions from a bundle run that did not lift every mode (N_f, K).

    The bottom eigenvectors of the best H_k(w) and the eigenvectors and random samples of
    the cutting-plane LP's dual point Z = F Fᵀ (`jamcert.opt.sdp.flex_directions`, in the
    span of [U, F]), each projected on null(Aᵀ): an eigenvector of H_k is floppy only up to
    O(‖H‖/kσ²).  Returns (Qdot, kinds); directions that stay non-floppy
    (residual ≥ HK_FLOPPY_RTOL) are dropped.
    """
    from ..opt.sdp import flex_directions

    A = system.A
    basis = res.U if res.dual is None else np.hstack([res.U, res.dual])
    Q, _ = np.linalg.qr(basis)
    Z = None
    if res.dual is not None:
        Fq = Q.T @ res.dual
        Z = Fq @ Fq.T
        Z = Z / np.trace(Z)
    X, kinds = flex_directions(Z, Q.T @ res.U)
    kinds = ["hk_eigvec" if kd == "hv_eigvec" else kd for kd in kinds]
    cols, keep = [], []
    scale = np.sqrt(abs(system.gram()).max())
    for j in range(X.shape[1]):
        x = Q @ X[:, j]
        z = spla.lsqr(A, x, atol=1e-15, btol=1e-15, iter_lim=20 * A.shape[0])[0]
        q = x - A @ z
        nq = float(np.linalg.norm(q))
        if nq > 0 and np.linalg.norm(A.T @ q) / (scale * nq) < HK_FLOPPY_RTOL:
            cols.append(q / nq)
            keep.append(kinds[j])
    return (np.column_stack(cols) if cols else np.zeros((A.shape[0], 0))), keep


def flex_search(backbone: Backbone, system, candidates, stresses, lmax, *, solver, clock,
                key="flex_search", record=None, curvature=None,
                found="no self-stress found blocks every floppy mode", max_eig=None) -> Outcome:
    """LP (18) and the motion check on candidate floppy directions, best screened first.

    ``candidates`` = (Qdot (N_f, K), kinds).  Each q̇ is screened by its least curvature
    over the known stresses, min_f q̇ᵀH(f)q̇ / M (f ≥ 0 of mean 1: a q̇ some known stress
    blocks cannot be a strict second-order flex); the best one gets LP (18) and
    `second_order_witness`, and LP (18)'s dual stress joins the screen.  At most
    SDP_FLEX_MAX_TRIES tries.  Used by `prestress_bundle` and, with Q̇ = V x, by `sdp_flex`.

    Parameters
    ----------
    key : str
        The ``checks`` entry of the search; ``record`` its first fields.
    curvature : (K,) float array, optional
        q̇ᵀH(f)q̇ of each candidate for the reference stress, recorded per try as
        ``hv_curvature``.
    found : str
        What the reason of a ``not_jammed`` outcome starts with; ``max_eig`` its max eig H_V.

    Returns
    -------
    Outcome
        ``not_jammed`` (order 2, witness) or ``inconclusive`` with ``checks[key]``.
    """
    from ..opt import lp

    Qdot, kinds = candidates
    m = system.A.shape[1]
    record = {"n_candidates": len(kinds), **(record or {}), "tries": []}
    checks = {key: record}
    if not kinds:
        return inconclusive(2, "no candidate direction is a floppy mode", checks)
    forms = np.stack([system.quadratic_forms(Qdot[:, j]) for j in range(Qdot.shape[1])])  # (K, M)
    screen = [np.asarray(f, dtype=float) * (m / np.sum(f)) for f in stresses]
    zero = HV_EIG_RTOL * float(abs(system.stress_matrix(screen[0])).max())
    tried = np.zeros(len(kinds), dtype=bool)
    best, best_eps = None, -np.inf
    for _ in range(SDP_FLEX_MAX_TRIES):
        score = np.min(forms @ np.stack(screen).T, axis=1) / m
        score[tried] = -np.inf
        j = int(np.argmax(score))
        if not score[j] > -zero:
            break  # every candidate left is blocked by a known self-stress
        tried[j] = True
        with clock("lp18"):
            flex = lp.second_order_flex(system.A, forms[j], solver=solver)
        moved = second_order_witness(backbone, system, screen[0], Qdot[:, j], lmax, solver=solver,
                                     clock=clock, flex=flex)
        entry = {"kind": kinds[j], "index": j, "screen": float(score[j]),
                 "lp18_epsilon": flex.epsilon, "lp18_status": flex.status}
        if curvature is not None:
            entry["hv_curvature"] = float(curvature[j])
        record["tries"].append(entry)
        if moved.verdict == "not_jammed":
            return Outcome("not_jammed", 2, "witness", f"{found}; a {kinds[j].replace('_', ' ')} of the "
                           f"search (try {len(record['tries'])}) is a second-order flex (LP 18, epsilon = "
                           f"{flex.epsilon:.3g}) checked by moving the particles", f=moved.f,
                           motion=moved.motion, max_eig=max_eig, checks={**checks, **moved.checks})
        eps = -np.inf if flex.epsilon is None else flex.epsilon
        if best is None or eps > best_eps:
            best, best_eps = moved, eps
        if flex.f is not None and flex.f.sum() > 0:
            screen.append(flex.f * (m / flex.f.sum()))
    n = len(record["tries"])
    why = (f"none of {n} candidate flexes tried (of {len(kinds)}) passed: {best.reason}" if best is not None
           else f"every one of the {len(kinds)} candidate flexes is blocked by a known self-stress")
    return inconclusive(2, why, {**checks, **({} if best is None else best.checks)})


def spheres_only(packing) -> bool:
    """Whether every mobile particle is a disk or a sphere (then every H_c ⪰ 0)."""
    mob = ~packing.frozen
    return bool(np.all(np.isin(packing.shapes[mob], (Shape.DISK, Shape.SPHERE))))


def second_order_witness(backbone: Backbone, system, f, qdot, lmax, *, solver, clock, flex=None):
    """Extend a positive-curvature floppy mode q̇ to an unjamming motion and check it.

    LP (18) gives q̈ when a strict second-order flex exists (``flex``: its result, when the
    caller has solved it already).  For disks/spheres every
    H_c ⪰ 0 (Section V.B.2), so q̈ = 0 is tried too: the contacts then either open at
    second order or are carried rigidly, which the motion check accepts.

    Returns
    -------
    Outcome
        ``not_jammed`` (order 2, witness) when a motion passed, else ``inconclusive`` whose
        reason says why none did (the caller words the final reason).
    """
    from ..opt import lp

    res = flex
    if res is None:
        with clock("lp18"):
            res = lp.second_order_flex(system.A, system.quadratic_forms(qdot), solver=solver)
    checks = {"lp18": {"status": res.status, "epsilon": res.epsilon, "message": res.message}}
    tries = []
    if res.found and res.qdd is not None:
        tries.append((res.qdd, "the second-order flex (LP 18)"))
    if spheres_only(backbone.packing):
        tries.append((None, "the floppy mode with zero acceleration (H_c ⪰ 0 for disks/spheres, "
                            "Section V.B.2)"))
    for qdd, what in tries:
        motion, checks["witness"] = find_witness(backbone.packing, backbone.dof, backbone.contacts,
                                                 system, qdot, qdd, clock=clock)
        if motion is not None:
            return Outcome("not_jammed", 2, "witness", f"H_V has a positive eigenvalue ({lmax:.3g}); "
                           f"{what} was checked by moving the particles", f=f, motion=motion,
                           max_eig=lmax, checks=checks)
    why = (f"LP (18) found no strict second-order flex ({res.status})" if not tries
           else "no candidate motion passed the motion check")
    return inconclusive(2, why, checks)
