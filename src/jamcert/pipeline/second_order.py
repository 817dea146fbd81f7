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
    HK_FLOPPY_RTOL,
    HK_SHIFT_RTOL,
    HV_EIG_RTOL,
    PAPER_K,
    SDP_STRESS_RESIDUAL_RTOL,
    STRESS_SIGN_RTOL,
)
from .stages import Backbone, NullSpaceResult, Outcome, inconclusive, preceded_by
from .witness import find_witness


def eig_tol(H) -> float:
    """Zero tolerance for eigenvalues of H_V = Vᵀ H V (‖V‖ = 1): relative to H(f), never
    to H_V itself — an H_V that is exactly zero must not pass as negative definite."""
    scale = float(abs(H).max()) if H.nnz else 0.0
    return HV_EIG_RTOL * max(scale, 1e-300)


def hv_test(backbone: Backbone, system, nulls: NullSpaceResult, f, *, solver, clock) -> Outcome:
    """Second order on the dense route: the largest eigenvalue of H_V = Vᵀ H(f) V.

    Negative definite ⇒ ``jammed`` (pre-stress stable); several self-stresses ⇒
    `prestress_sdp`; a positive eigenvalue with a unique stress ⇒ its eigenvector goes to
    `second_order_witness`; zero within tolerance ⇒ ``inconclusive`` (third order decides).
    """
    V = nulls.V
    with clock("second_order"):
        H = system.stress_matrix(f)
        w, X = np.linalg.eigh(projected_stress(V, H))
    tol = eig_tol(H)
    lmax = float(w[-1])
    checks = {"H_V": {"max_eig": lmax, "min_eig": float(w[0]), "zero_tol": tol}}
    if lmax < -tol:
        return Outcome("jammed", 2, "numerical", "H_V = V^T H(f) V is negative definite for a strict "
                       "self-stress (pre-stress stable)", f=f, max_eig=lmax, checks=checks)
    if nulls.n_stresses > 1:
        return preceded_by(checks, prestress_sdp(backbone, system, nulls, f, lmax, solver=solver,
                                                 clock=clock))
    if lmax > tol:
        found = second_order_witness(backbone, system, f, V @ X[:, -1], lmax, solver=solver, clock=clock)
        if found.verdict == "not_jammed":
            return preceded_by(checks, found)
        return preceded_by(checks, inconclusive(2, f"H_V has a positive eigenvalue {lmax:.3g}, but "
                                                f"{found.reason}", found.checks, f=f, max_eig=lmax))
    return inconclusive(2, f"the largest eigenvalue of H_V is zero within tolerance ({lmax:.3g}, "
                           f"tol {tol:.2g}): third-order terms would decide", checks, f=f, max_eig=lmax)


def prestress_sdp(backbone: Backbone, system, nulls: NullSpaceResult, f_lp, lmax_lp, *, solver,
                  clock) -> Outcome:
    """Several self-stresses: the pre-stress SDP (`jamcert.opt.sdp.prestress_stability`).

    t* > 0 with the returned f re-checked (H_V(f) negative definite by an eigenvalue
    computation, f ≥ 0, ‖A f‖ small) ⇒ ``jammed``.  Otherwise the worst floppy mode of the
    SDP's (or LP (13)'s, ``f_lp``) stress is tried as a witness, else ``inconclusive``.
    """
    from ..opt import sdp
    from ..opt.solve import SDP_SOLVERS

    S, V = nulls.S, nulls.V
    # an LP-only backend cannot take the SDP: Clarabel does, and the route says so
    sdp_solver = solver if solver in SDP_SOLVERS else "clarabel"
    with clock("sdp"):
        G = [projected_stress(V, system.stress_matrix(S[:, q])) for q in range(S.shape[1])]
        res = sdp.prestress_stability(S, G, solver=sdp_solver)
        record = {"status": res.status, "t": res.t, "message": res.message}
        checks = {"sdp": record, "route": {"lp": solver, "sdp": sdp_solver}}
        if not (res.t is not None and res.t > 0) and sdp_solver != "scs":
            # Clarabel can stop with a solver error on these SDPs; SCS is the measured fallback
            alt = sdp.prestress_stability(S, G, solver="scs")
            checks["sdp_fallback_scs"] = {"status": alt.status, "t": alt.t, "message": alt.message}
            if alt.t is not None and (res.t is None or alt.t > res.t):
                res = alt
                checks["route"]["sdp"] = "scs"
    if res.f is not None and res.t is not None and res.t > 0:
        f = np.asarray(res.f, dtype=float)
        Hf = system.stress_matrix(f)
        lmax = float(np.linalg.eigvalsh(projected_stress(V, Hf))[-1])
        af = float(np.linalg.norm(system.A @ f) / (np.linalg.norm(f) * max(nulls.sigma_max, 1e-300)))
        record.update({"recomputed_max_eig": lmax, "min_f": float(f.min()), "rel_residual_Af": af})
        if lmax < -eig_tol(Hf) and f.min() >= -STRESS_SIGN_RTOL * f.max() and af < SDP_STRESS_RESIDUAL_RTOL:
            return Outcome("jammed", 2, "numerical", "the pre-stress SDP found a self-stress making H_V "
                           "negative definite (re-checked by an eigenvalue computation)", f=f,
                           max_eig=lmax, checks=checks)
    # no self-stress blocks every floppy mode: try to unjam along the worst one
    f_try = f_lp if res.f is None else np.asarray(res.f, dtype=float)
    Hf = system.stress_matrix(f_try)
    w, X = np.linalg.eigh(projected_stress(V, Hf))
    if w[-1] > eig_tol(Hf):
        found = second_order_witness(backbone, system, f_try, V @ X[:, -1], float(w[-1]),
                                     solver=solver, clock=clock)
        if found.verdict == "not_jammed":
            return preceded_by(checks, found)
        checks.update(found.checks)
    return inconclusive(2, f"several self-stresses and neither the LP (13) stress (max eig H_V = "
                           f"{lmax_lp:.3g}) nor the SDP ({res.status}, t = {res.t}) blocks every "
                           "floppy mode", checks, f=f_lp, max_eig=lmax_lp)


def hk_test(backbone: Backbone, system, nulls: NullSpaceResult, f, *, solver, clock) -> Outcome:
    """Second order on the sparse route: H_k = k A Aᵀ − H(f) with k = PAPER_K·max|H|/max|AAᵀ|.

    Its LDLᵀ inertia and the eigenvalues nearest −HK_SHIFT_RTOL·max|H|: H_k ≻ 0 ⇒
    ``jammed``.  H_k not positive definite proves nothing at finite k unless its
    eigenvector, projected on null(Aᵀ), is a floppy mode that yields a checked witness.
    """
    A = system.A
    with clock("second_order"):
        H = system.stress_matrix(f)
        AAt = system.gram()
        hmax = float(abs(H).max()) if H.nnz else 1.0
        k_eig = PAPER_K * hmax / float(abs(AAt).max())
        Hk = (k_eig * AAt - H).tocsc()
        neg = ldl_inertia(Hk, 0.0)
        w, X = smallest_eigs_shift_invert(Hk, k=min(4, Hk.shape[0] - 1), shift=-HK_SHIFT_RTOL * hmax)
    lmin = float(w[0])
    tol = HV_EIG_RTOL * hmax
    record = {"k": k_eig, "n_negative_ldl": neg, "smallest_eigs": w.tolist(), "zero_tol": tol}
    checks = {"H_k": record}
    if neg == 0 and lmin > tol:
        return Outcome("jammed", 2, "numerical", f"H_k = k A A^T - H(f) is positive definite "
                       f"(k = {k_eig:.3g}, lambda_min = {lmin:.3g}; LDL^T inertia 0 negative)", f=f,
                       checks=checks)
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
        why += "; with several self-stresses the sparse route tries only the LP (13) stress (no SDP)"
    return inconclusive(2, f"H_k is not positive definite at k = {k_eig:.3g} (lambda_min = {lmin:.3g}), "
                           f"which proves nothing at finite k, and {why}", checks, f=f)


def spheres_only(packing) -> bool:
    """Whether every mobile particle is a disk or a sphere (then every H_c ⪰ 0)."""
    mob = ~packing.frozen
    return bool(np.all(np.isin(packing.shapes[mob], (Shape.DISK, Shape.SPHERE))))


def second_order_witness(backbone: Backbone, system, f, qdot, lmax, *, solver, clock):
    """Extend a positive-curvature floppy mode q̇ to an unjamming motion and check it.

    LP (18) gives q̈ when a strict second-order flex exists.  For disks/spheres every
    H_c ⪰ 0 (Section V.B.2), so q̈ = 0 is tried too: the contacts then either open at
    second order or are carried rigidly, which the motion check accepts.

    Returns
    -------
    Outcome
        ``not_jammed`` (order 2, witness) when a motion passed, else ``inconclusive`` whose
        reason says why none did (the caller words the final reason).
    """
    from ..opt import lp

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
