"""`certify`: the jamming test of Section V.C with the numerics of Section VI.B.

1. Contacts, then rattlers removed recursively (fewer than d + 1 contacts).
2. Self-stresses (null space of A).  None, a unique one of both signs, or LP (13) finding
   none ⇒ ``not_jammed`` at first order, with a strict first-order flex checked by
   motion.  A non-strict self-stress ⇒ particles whose contacts carry no force in any
   self-stress are rattlers; if that does not resolve it ⇒ ``inconclusive``.
3. No floppy mode (A of full row rank) ⇒ ``jammed`` at first order.
4. Second order: H_V = Vᵀ H(f) V.  Negative definite ⇒ ``jammed`` (pre-stress stable);
   a positive eigenvalue with a unique self-stress ⇒ ``not_jammed`` with the flex
   (Q̇, Q̈) of LP (18), checked by motion; several self-stresses ⇒ the pre-stress SDP.

Sign convention (DESIGN.md "Signs"): the *largest* eigenvalue of H_V decides.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse.linalg as spla

from ..geometry.contacts import contact_network, remove_rattlers
from ..packing import Packing, dof_model
from ..rigidity.assembly import assemble
from ..rigidity.spectral import null_spaces, projected_stress, sparse_self_stresses
from ..tolerances import (
    DEFAULT_CONTACT_TOL,
    DENSE_DOF_LIMIT,
    HV_EIG_RTOL,
    LP13_BASIS_MAX,
    MIN_GAP,
    RANK_RTOL,
    SPARSE_FIRST_DOF,
    STRESS_SIGN_RTOL,
    WITNESS_ROUND_DIGITS,
)
from .certificate import Certificate
from .witness import check_motion


class _Run:
    """Mutable state of one certification (kept out of the public API)."""

    def __init__(self, packing, net, keep, solver, timings):
        self.packing = packing
        self.net = net
        self.keep = keep  # contact mask on `net`
        self.solver = solver
        self.timings = timings
        self.checks = {}
        self.restarts = 0

    def tic(self):
        self._t = time.perf_counter()

    def toc(self, name):
        self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - self._t


def certify(
    packing: Packing,
    *,
    contacts=None,
    contact_tol: float = DEFAULT_CONTACT_TOL,
    gap_tol: float | None = None,
    solver: str = "clarabel",
    rigorous: bool = False,
    keep_rattlers: bool = False,
    rank_rtol: float | None = None,
    k: float | None = None,
) -> Certificate:
    """Certify whether ``packing`` is jammed (Section V.C of Donev et al. 2007).

    Parameters
    ----------
    packing : Packing
    contacts : list of (i, j) or (i, j, image), optional
        Explicit contact network (overrides the packing's own and detection).
    contact_tol, gap_tol : float
        Contact detection tolerances (see :func:`jamcert.geometry.contact_network`).
    solver : str
        LP/SDP backend: "clarabel" (default), "highs", "osqp", "scs".
    rigorous : bool
        Attempt a rigorous proof that H_k ≻ 0 for a ``jammed`` verdict (interval
        Cholesky / Rump's test on an enclosure of H_k); its outcome goes to
        ``Certificate.rigorous`` and, on success, ``evidence = "rigorous"``.
    keep_rattlers : bool
        Keep rattlers in the analysis instead of excluding them.
    rank_rtol : float, optional
        Singular values of A below rank_rtol·σ_max are zero.  Default (None): 1e-9, and a
        drop by ≥ 10³ between consecutive singular values below 10⁻³σ_max also ends the
        range (`jamcert.rigidity.spectral.numerical_rank`) — the approximate self-stress of a
        packing from MD at finite pressure.
    k : float, optional
        Stiffness for H_k = k A Aᵀ − H in the rigorous proof (default: chosen to
        maximise the certified margin).

    Returns
    -------
    Certificate
    """
    timings = {}
    t0 = time.perf_counter()
    if contacts is not None:
        packing = packing.replace(contacts=contacts)
    net = contact_network(packing, tol=contact_tol, gap_tol=gap_tol)
    timings["contacts"] = time.perf_counter() - t0
    if keep_rattlers:
        rattler = np.zeros(packing.n, dtype=bool)
        keep = np.ones(net.m, dtype=bool)
    else:
        rattler, keep = remove_rattlers(packing.n, packing.dim, net.i, net.j, packing.frozen)
    run = _Run(packing, net, keep, solver, timings)
    run.rattler = rattler
    # open "contacts" (a packing at finite pressure): the summary suggests snapping
    run.checks["contact_zeta_max"] = float(np.abs(net.zeta).max()) if net.m else 0.0
    return _certify_backbone(run, rank_rtol=rank_rtol, rigorous=rigorous, k=k)


def _certificate(run, verdict, order, evidence, reason, *, f=None, motion=None, max_eig=None,
                 nulls=None, system=None, rigorous=None):
    p = run.packing
    sub = run.net.select(run.keep)
    dof = run.dof if hasattr(run, "dof") else dof_model(p)
    if rigorous is None:
        rigorous = {"attempted": False, "message": "no proof attempted"}
    return Certificate(
        verdict=verdict, order=order, evidence=evidence, reason=reason,
        n_particles=int((~run.rattler).sum()), n_dof=int(dof.n_dof), n_contacts=int(sub.m),
        n_stresses=None if nulls is None else nulls.n_stresses,
        n_floppy=None if nulls is None else nulls.n_floppy,
        contacts=sub.as_list(),
        self_stress=None if f is None else np.asarray(f, dtype=float),
        unjamming_motion=motion, max_eig_HV=None if max_eig is None else float(max_eig),
        rattlers=[int(i) for i in np.flatnonzero(run.rattler)], rigorous=rigorous,
        timings=dict(run.timings), checks=run.checks,
        details={"network": sub, "system": system,
                 "stress_basis": None if nulls is None else nulls.S,
                 "floppy_basis": None if nulls is None else nulls.V,
                 "dof": dof},
    )



def _snap(x, digits):
    x = np.asarray(x, dtype=float)
    scale = np.abs(x).max()
    return x if scale == 0 or digits is None else np.round(x / scale, digits) * scale


def _witness(run, system, Qdot, Qddot, order, reason):
    """Check candidate unjamming motions by moving the particles.

    The motion is rounded (`WITNESS_ROUND_DIGITS`, each tried in turn) so that components equal up
    to rounding become exactly equal and pairs carried by the same translation keep ζ
    exactly (motion.py).  Returns the per-particle motion of the first rounding that
    passes both the expansion (9) per contact and the exact-ζ motion check, else None.
    """
    sub = run.net.select(run.keep)
    A = system.A
    for digits in WITNESS_ROUND_DIGITS:
        qd = _snap(Qdot, digits)
        qdd = None if Qddot is None else _snap(Qddot, digits)
        run.tic()
        chk = check_motion(run.packing, run.dof, (sub.i, sub.j, sub.image), qd, qdd)
        # every contact must open at first order, or be stationary at first order and
        # open at second, or be carried rigidly
        z1 = A.T @ qd
        z2 = system.quadratic_forms(qd) + (A.T @ qdd if qdd is not None else 0.0)
        tol1 = HV_EIG_RTOL * (abs(A).max() if A.nnz else 0.0) * np.abs(qd).max()
        tol2 = HV_EIG_RTOL * max(np.abs(z2).max() if np.size(z2) else 0.0, 1e-300)
        ok_c = (z1 > tol1) | ((np.abs(z1) <= tol1) & (z2 > tol2)) | chk.rigid
        run.toc("witness_check")
        if chk.ok and not ok_c.all():
            chk = chk.failed(f"{int((~ok_c).sum())} contact(s) do not open in the expansion (9)")
        run.checks["witness"] = {"ok": chk.ok, "snap_digits": digits, "times": list(chk.times),
                                 "min_contact_zeta": list(chk.min_contact_zeta),
                                 "min_other_zeta": list(chk.min_other_zeta),
                                 "n_rigid_contacts": int(chk.rigid.sum()), "message": chk.message}
        if chk.ok:
            v = run.dof.expand(qd)
            a = run.dof.expand(np.zeros_like(qd) if qdd is None else qdd)
            return {"velocity": v, "acceleration": a}
    return None


def _first_order_flex(run, system, nulls, reason):
    """Not jammed at first order: find a strict flex (LP (14) on all contacts), check it."""
    from ..opt import lp  # cvxpy costs ~1 s to import: only when an LP is needed
    A = system.A
    res = lp.flex_strict_on_set(A, np.ones(A.shape[1], dtype=bool), solver=run.solver)
    run.checks["lp14"] = {"status": res.status, "epsilon": res.epsilon, "message": res.message}
    if res.q is not None and res.found:
        motion = _witness(run, system, res.q, None, 1, reason)
        if motion is not None:
            return _certificate(run, "not_jammed", 1, "witness", reason + "; a strict first-order "
                                "flex (LP 14) was checked by moving the particles", motion=motion,
                                nulls=nulls, system=system)
        why = "the LP (14) flex failed the motion check"
    else:
        why = f"LP (14) found no strict flex ({res.status}: {res.message})"
    return _certificate(run, "inconclusive", 1, "numerical", reason + f", but {why}",
                        nulls=nulls, system=system)


def _certify_backbone(run, *, rank_rtol, rigorous, k):
    p = run.packing
    # particles that are neither rattlers nor frozen carry the DOFs; rattlers become frozen
    bb = p.replace(frozen=p.frozen | run.rattler, contacts=None)
    run.packing = bb
    # frozen rattlers are no reference frame: pin a centroid iff the input had no frozen particle
    run.dof = dof_model(bb, remove_global_translations=not p.frozen.any())
    mobile = (~bb.frozen).any()
    sub = run.net.select(run.keep)
    if not mobile:
        rz = np.flatnonzero(run.rattler)
        if rz.size == 0:
            return _certificate(run, "jammed", 1, "numerical",
                                "no mobile particle: every particle is frozen")
        # every mobile particle is a rattler: show that one of them can move
        return _rattler_witness(run, rz)
    run.tic()
    system = assemble(bb, sub, run.dof)
    run.toc("assembly")
    A = system.A
    nf, m = A.shape
    if m == 0:
        return _first_order_flex(run, system, _Counts(0, nf), "no contacts")
    run.tic()
    sparse_first = nf > SPARSE_FIRST_DOF
    if sparse_first:
        # the smaller null space is computed, the other follows from rank-nullity:
        # hypoconstrained packings (M < N_f) have few stresses, overconstrained ones few
        # floppy modes
        if m <= nf:
            spec = sparse_self_stresses(A, rank_rtol=rank_rtol)
            n_ss = spec.S.shape[1]
            counts = _Counts(n_ss, nf - m + n_ss, S=spec.S)
            route = "sparse (shift-invert A^T A)"
        else:
            spec = sparse_self_stresses(A.T.tocsc(), rank_rtol=rank_rtol)
            n_fl = spec.S.shape[1]
            n_ss = m - nf + n_fl
            S = sparse_self_stresses(A, rank_rtol=rank_rtol).S if n_ss <= LP13_BASIS_MAX else None
            if S is not None and S.shape[1] != n_ss:
                return _certificate(run, "inconclusive", 1, "numerical",
                                    f"the null spaces of A and A^T disagree ({S.shape[1]} stresses, "
                                    f"{n_ss} by rank-nullity)", system=system)
            counts = _Counts(n_ss, n_fl, S=S)
            route = "sparse (shift-invert A A^T)"
        sigma_max, gap, complete, zero_rtol = spec.sigma_max, spec.gap, spec.complete, spec.zero_rtol
        run.checks["null_spaces"] = {"route": route, "gap": gap, "rank_rtol": rank_rtol,
                                     "smallest_eigs": spec.eigenvalues.tolist()}
        # several stresses and floppy modes need V for H_V and the SDP: dense if affordable
        sparse_first = not (counts.n_stresses > 1 and counts.n_floppy > 0 and nf <= DENSE_DOF_LIMIT)
    if not sparse_first:
        counts = null_spaces(A, rank_rtol=rank_rtol)
        sigma_max, gap, complete, zero_rtol = float(counts.sigma[0]), counts.gap, True, counts.zero_rtol
        run.checks["null_spaces"] = {"route": "dense SVD", "residuals": counts.residuals, "gap": gap,
                                     "rank_rtol": rank_rtol,
                                     "sigma_min": float(counts.sigma.min()) if counts.sigma.size else None}
    run.toc("null_spaces")
    if not complete:
        return _certificate(run, "inconclusive", 1, "numerical",
                            "every computed eigenvalue of A^T A is zero: the self-stress space is "
                            "larger than the sparse route resolves", nulls=counts, system=system)
    run.checks["null_spaces"]["zero_rtol"] = zero_rtol
    out = _self_stress(run, system, counts, gap, sigma_max, max(zero_rtol, RANK_RTOL))
    if isinstance(out, Certificate):
        return out
    f, kind = out
    if kind != "strict":
        zero = np.abs(f) <= STRESS_SIGN_RTOL * np.abs(f).max()
        # particles none of whose contacts carries force in any self-stress are rattlers
        # (DESIGN.md); drop them and start again
        loaded = np.zeros(p.n, dtype=bool)
        loaded[sub.i[~zero]] = True
        loaded[sub.j[~zero]] = True
        idle = (~bb.frozen) & ~loaded
        if idle.any() and run.restarts < 10:
            run.restarts += 1
            rat = p.frozen.copy() | run.rattler | idle
            rattler, keep = remove_rattlers(p.n, p.dim, run.net.i, run.net.j, rat)
            run.rattler = run.rattler | idle | rattler
            run.keep = run.keep & keep & ~(run.rattler[run.net.i] | run.rattler[run.net.j])
            run.packing = p
            return _certify_backbone(run, rank_rtol=rank_rtol, rigorous=rigorous, k=k)
        return _certificate(run, "inconclusive", 1, "numerical",
                            f"the self-stress is not strict: {int(zero.sum())} contact(s) carry no "
                            "force in any self-stress (Section V.C step 1)", f=f, nulls=counts,
                            system=system)
    if counts.n_floppy == 0:
        return _finish_jammed(run, system, counts, f, 1,
                              "a strict self-stress exists and A has full row rank (no floppy modes)",
                              None, rigorous, k)
    if counts.V is None:
        return _second_order_sparse(run, system, counts, f, rigorous, k)
    return _second_order(run, system, counts, f, rigorous, k)


class _Counts:
    """Null-space sizes (and S) when V is too large to form (the sparse route)."""

    def __init__(self, n_stresses, n_floppy, S=None):
        self.n_stresses = n_stresses
        self.n_floppy = n_floppy
        self.S = S
        self.V = None


def _self_stress(run, system, counts, gap, sigma_max, zero_rtol):
    """Step 1 of Section V.C: a certificate (not jammed / inconclusive) or (f, kind)."""
    A = system.A
    m = A.shape[1]
    S = counts.S
    if counts.n_stresses == 0:
        return _first_order_flex(run, system, counts, "no self-stress exists")
    if counts.n_stresses == 1:
        s = S[:, 0]
        s = s if s.sum() >= 0 else -s
        scale = np.abs(s).max()
        if s.min() < -STRESS_SIGN_RTOL * scale:
            if gap < MIN_GAP:
                return _certificate(run, "inconclusive", 1, "numerical",
                                    f"the unique self-stress has both signs but the singular-value "
                                    f"gap {gap:.3g} is ambiguous", nulls=counts, system=system)
            return _first_order_flex(run, system, counts, "the unique self-stress is not non-negative")
        f = s * (m / s.sum())
        kind = "strict" if f.min() > STRESS_SIGN_RTOL * f.max() else "non_strict"
    else:
        from ..opt import lp

        run.tic()
        # f = S w removes the dependent rows of A f = 0, but with many stresses S is a large
        # dense block: measured, the full form is faster beyond a few dozen (lp_sdp.md)
        res = lp.strict_self_stress(A, S=S if counts.n_stresses <= LP13_BASIS_MAX else None,
                                    solver=run.solver)
        run.toc("lp13")
        run.checks["lp13"] = {"status": res.status, "kind": res.kind, "epsilon": res.epsilon,
                              "message": res.message}
        if res.kind is None or (res.f is None and res.kind != "none"):
            return _certificate(run, "inconclusive", 1, "numerical",
                                f"LP (13) left the self-stress undecided ({res.status}: {res.message})",
                                nulls=counts, system=system)
        if res.kind == "none":
            return _first_order_flex(run, system, counts, "LP (13): no non-negative self-stress")
        f, kind = res.f, res.kind
    # re-check the self-stress against the original matrix
    af = float(np.linalg.norm(A @ f) / (np.linalg.norm(f) * max(sigma_max, 1e-300)))
    run.checks["self_stress"] = {"kind": kind, "min": float(f.min()), "max": float(f.max()),
                                 "rel_residual_Af": af}
    if af > 1e3 * zero_rtol:
        return _certificate(run, "inconclusive", 1, "numerical",
                            f"the self-stress fails the equilibrium re-check (|Af|/(|A||f|) = {af:.2g})",
                            f=f, nulls=counts, system=system)
    return f, kind


#: H_k = k A Aᵀ − H uses k = HK_STIFFNESS · max|H| / max|AAᵀ| (scale-free form of the
#: paper's k = 10⁶, Sec. VI.B).
HK_STIFFNESS = 1e6


def _second_order_sparse(run, system, counts, f, rigorous, k):
    """Second order for large packings: the eigenvalues of H_k nearest a negative shift."""
    from ..rigidity.spectral import ldl_inertia, smallest_eigs_shift_invert

    A = system.A
    run.tic()
    H = system.stress_matrix(f)
    AAt = system.gram()
    hmax = float(abs(H).max()) if H.nnz else 1.0
    k_eig = HK_STIFFNESS * hmax / float(abs(AAt).max())
    Hk = (k_eig * AAt - H).tocsc()
    neg = ldl_inertia(Hk, 0.0)
    w, X = smallest_eigs_shift_invert(Hk, k=min(4, Hk.shape[0] - 1), shift=-1e-3 * hmax)
    run.toc("second_order")
    lmin = float(w[0])
    tol = HV_EIG_RTOL * hmax
    run.checks["H_k"] = {"k": k_eig, "n_negative_ldl": neg, "smallest_eigs": w.tolist(), "zero_tol": tol}
    if neg == 0 and lmin > tol:
        return _finish_jammed(run, system, counts, f, 2,
                              f"H_k = k A A^T - H(f) is positive definite (k = {k_eig:.3g}, "
                              f"lambda_min = {lmin:.3g}; LDL^T inertia 0 negative)", None, rigorous, k)
    why = "it is zero within tolerance"
    if lmin < -tol:
        # an eigenvector of H_k is floppy only up to O(‖H‖/kσ²): project it on null(Aᵀ)
        x = X[:, 0]
        z = spla.lsqr(A, x, atol=1e-15, btol=1e-15, iter_lim=20 * A.shape[0])[0]
        qdot = x - A @ z
        floppy = float(np.linalg.norm(A.T @ qdot) / (np.sqrt(abs(AAt).max()) * np.linalg.norm(qdot)))
        run.checks["H_k"]["floppy_residual"] = floppy
        why = f"its eigenvector is not a floppy mode (residual {floppy:.2g})"
        if floppy < 1e-8:
            cert, why = _second_order_witness(run, system, counts, f, qdot, -lmin)
            if cert is not None:
                return cert
    if counts.n_stresses > 1:
        why += "; with several self-stresses the sparse route tries only the LP (13) stress (no SDP)"
    return _certificate(run, "inconclusive", 2, "numerical",
                        f"H_k is not positive definite at k = {k_eig:.3g} (lambda_min = {lmin:.3g}), "
                        f"which proves nothing at finite k, and {why}", f=f, nulls=counts, system=system)


def _eig_tol(H):
    """Zero tolerance for eigenvalues of H_V = Vᵀ H V (‖V‖ = 1): relative to H(f), never
    to H_V itself — an H_V that is exactly zero must not pass as negative definite."""
    scale = float(abs(H).max()) if H.nnz else 0.0
    return HV_EIG_RTOL * max(scale, 1e-300)


def _second_order(run, system, nulls, f, rigorous, k):
    V = nulls.V
    run.tic()
    H = system.stress_matrix(f)
    HV = projected_stress(V, H)
    w, X = np.linalg.eigh(HV)
    run.toc("second_order")
    tol = _eig_tol(H)
    lmax = float(w[-1])
    run.checks["H_V"] = {"max_eig": lmax, "min_eig": float(w[0]), "zero_tol": tol}
    if lmax < -tol:
        return _finish_jammed(run, system, nulls, f, 2,
                              "H_V = V^T H(f) V is negative definite for a strict self-stress "
                              "(pre-stress stable)", lmax, rigorous, k)
    if nulls.n_stresses > 1:
        return _sdp(run, system, nulls, f, lmax, rigorous, k)
    if lmax > tol:
        cert, why = _second_order_witness(run, system, nulls, f, V @ X[:, -1], lmax)
        if cert is not None:
            return cert
        return _certificate(run, "inconclusive", 2, "numerical",
                            f"H_V has a positive eigenvalue {lmax:.3g}, but {why}",
                            f=f, max_eig=lmax, nulls=nulls, system=system)
    return _certificate(run, "inconclusive", 2, "numerical",
                        f"the largest eigenvalue of H_V is zero within tolerance ({lmax:.3g}, "
                        f"tol {tol:.2g}): third-order terms would decide",
                        f=f, max_eig=lmax, nulls=nulls, system=system)


def _spheres_only(run):
    from ..packing import Shape

    mob = ~run.packing.frozen
    return bool(np.all(np.isin(run.packing.shapes[mob], (Shape.DISK, Shape.SPHERE))))


def _second_order_witness(run, system, nulls, f, qdot, lmax):
    """Extend a positive-curvature floppy mode to an unjamming motion and check it.

    LP (18) gives q̈ when a strict second-order flex exists.  For disks/spheres every
    H_c ⪰ 0 (Section V.B.2), so q̈ = 0 is tried too: the contacts then either open at
    second order or are carried rigidly, which the motion check accepts.
    """
    from ..opt import lp

    HQ = system.quadratic_forms(qdot)
    run.tic()
    res = lp.second_order_flex(system.A, HQ, solver=run.solver)
    run.toc("lp18")
    run.checks["lp18"] = {"status": res.status, "epsilon": res.epsilon, "message": res.message}
    tries = []
    if res.found and res.qdd is not None:
        tries.append((res.qdd, "the second-order flex (LP 18)"))
    if _spheres_only(run):
        tries.append((None, "the floppy mode with zero acceleration (H_c ⪰ 0 for disks/spheres, "
                            "Section V.B.2)"))
    for qdd, what in tries:
        motion = _witness(run, system, qdot, qdd, 2, "")
        if motion is not None:
            return _certificate(run, "not_jammed", 2, "witness",
                                f"H_V has a positive eigenvalue ({lmax:.3g}); {what} was checked by "
                                "moving the particles", f=f, motion=motion, max_eig=lmax,
                                nulls=nulls, system=system), ""
    if not tries:
        return None, f"LP (18) found no strict second-order flex ({res.status})"
    return None, "no candidate motion passed the motion check"


def _sdp(run, system, nulls, f_lp, lmax_lp, rigorous, k):
    from ..opt import sdp

    S, V = nulls.S, nulls.V
    run.tic()
    G = [projected_stress(V, system.stress_matrix(S[:, q])) for q in range(S.shape[1])]
    res = sdp.prestress_stability(S, G, solver=run.solver)
    run.checks["sdp"] = {"status": res.status, "t": res.t, "message": res.message}
    if not (res.t is not None and res.t > 0) and run.solver != "scs":
        # Clarabel can stop with a solver error on these SDPs; SCS is the measured fallback
        alt = sdp.prestress_stability(S, G, solver="scs")
        run.checks["sdp_fallback_scs"] = {"status": alt.status, "t": alt.t, "message": alt.message}
        if alt.t is not None and (res.t is None or alt.t > res.t):
            res = alt
    run.toc("sdp")
    if res.f is not None and res.t is not None and res.t > 0:
        f = np.asarray(res.f, dtype=float)
        Hf = system.stress_matrix(f)
        HV = projected_stress(V, Hf)
        lmax = float(np.linalg.eigvalsh(HV)[-1])
        af = float(np.linalg.norm(system.A @ f) / (np.linalg.norm(f) * nulls.sigma[0]))
        run.checks["sdp"].update({"recomputed_max_eig": lmax, "min_f": float(f.min()),
                                  "rel_residual_Af": af})
        if lmax < -_eig_tol(Hf) and f.min() >= -STRESS_SIGN_RTOL * f.max() and af < 1e-6:
            return _finish_jammed(run, system, nulls, f, 2,
                                  "the pre-stress SDP found a self-stress making H_V negative "
                                  "definite (re-checked by an eigenvalue computation)", lmax,
                                  rigorous, k)
    # no self-stress blocks every floppy mode: try to unjam along the worst one
    f_try = f_lp if res.f is None else np.asarray(res.f, dtype=float)
    Hf = system.stress_matrix(f_try)
    HV = projected_stress(V, Hf)
    w, X = np.linalg.eigh(HV)
    if w[-1] > _eig_tol(Hf):
        cert, _ = _second_order_witness(run, system, nulls, f_try, V @ X[:, -1], float(w[-1]))
        if cert is not None:
            return cert
    return _certificate(run, "inconclusive", 2, "numerical",
                        f"several self-stresses and neither the LP (13) stress (max eig H_V = "
                        f"{lmax_lp:.3g}) nor the SDP ({res.status}, t = {res.t}) blocks every "
                        "floppy mode", f=f_lp, max_eig=lmax_lp, nulls=nulls, system=system)


def _finish_jammed(run, system, nulls, f, order, reason, lmax, rigorous, k):
    proof = None
    evidence = "numerical"
    if rigorous:
        run.tic()
        proof = _prove(run, system, f, k)
        run.toc("rigorous")
        if proof.get("proved") and proof.get("geometry_enclosed"):
            evidence = "rigorous"
        elif proof.get("proved"):
            reason += ("; H_k > 0 is proved for the floating matrices, but without an enclosure of "
                       "the geometry the evidence stays numerical")
        else:
            reason += f"; the rigorous proof failed ({proof.get('message')})"
    return _certificate(run, "jammed", order, evidence, reason, f=f, max_eig=lmax, nulls=nulls,
                        system=system, rigorous=proof)


def _prove(run, system, f, k):
    """Rigorous H_k ≻ 0 (issue #4) on the enclosure of H_k built from the stored geometry:
    rigorous radii of A and of the Hessian blocks (interval Newton on λ*, interval
    evaluation of the derivative formulas) go into Rump's test / interval Cholesky."""
    try:
        from ..verify import prove_jammed
    except ImportError:
        return {"attempted": False, "proved": False,
                "message": "the rigorous verification module is not available"}
    radii = {}
    enclosed = False
    try:
        from ..verify.geometry_enclosure import EnclosureError, derivative_radii
    except ImportError:
        derivative_radii = None
    enclosure_note = ""
    if derivative_radii is not None:
        try:
            A_rad, blocks_rad = derivative_radii(run.packing, run.net.select(run.keep), system)
            radii = {"A_rad": A_rad, "blocks_rad": blocks_rad}
            enclosed = True
        except EnclosureError as exc:
            enclosure_note = f"; the geometry enclosure failed: {exc}"
    proof = prove_jammed(system, f, k=k, **radii)
    Af = system.A @ f
    proof["equilibrium_defect"] = {"norm_Af": float(np.linalg.norm(Af)),
                                   "relative": float(np.linalg.norm(Af) / (np.linalg.norm(f)
                                                     * max(abs(system.A).max(), 1e-300)))}
    proof["geometry_enclosed"] = enclosed
    if not enclosed:
        proof["message"] = (proof.get("message", "") + "; A and H(f) were taken as exact floating "
                            "matrices (no enclosure of the derivative rounding errors)" + enclosure_note)
    return proof


def _rattler_witness(run, rattlers):
    """Every mobile particle is a rattler: move one along a strict flex of its contacts."""
    from ..opt import lp
    p = run.packing
    i = int(rattlers[0])
    frozen = np.ones(p.n, dtype=bool)
    frozen[i] = False
    single = p.replace(frozen=frozen)
    run.packing = single
    run.dof = dof_model(single)
    mask = (run.net.i == i) | (run.net.j == i)
    run.keep = mask
    run.rattler = np.zeros(p.n, dtype=bool)
    sub = run.net.select(mask)
    system = assemble(single, sub, run.dof)
    if sub.m == 0:
        qdot = np.zeros(run.dof.n_dof)
        qdot[0] = 1.0
        motion = _witness(run, system, qdot, None, 1, "")
        ok = motion is not None
    else:
        res = lp.flex_strict_on_set(system.A, np.ones(sub.m, dtype=bool), solver=run.solver)
        ok = bool(res.found) and res.q is not None
        motion = _witness(run, system, res.q, None, 1, "") if ok else None
    run.rattler = np.zeros(p.n, dtype=bool)
    run.rattler[rattlers] = True
    run.keep = np.zeros(run.net.m, dtype=bool)
    if motion is None:
        return _certificate(run, "inconclusive", 1, "numerical",
                            "every mobile particle is a rattler but the motion check of "
                            f"particle {i} failed")
    return _certificate(run, "not_jammed", 1, "witness",
                        f"every mobile particle is a rattler (fewer than d + 1 contacts); particle "
                        f"{i} was moved along a strict flex and checked", motion=motion)
