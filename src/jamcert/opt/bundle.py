"""Pre-stress stability without a floppy basis: max over self-stresses of λ_min(H_k).

Several self-stresses (Section V.B of Donev et al. 2007): the packing is pre-stress stable
when some strict self-stress f = S w makes H_V(f) = Vᵀ H(f) V negative definite.  On the
sparse route there is no V; instead (Section VI.B)

    φ(w) = λ_min(H_k(w)),    H_k(w) = k A Aᵀ − H(S w),

is maximised over the stresses  S w ≥ f_min,  eᵀ S w = M  (mean force 1).  H_k(w) ≻ 0
implies H_V(S w) ≺ 0 for every k (on floppy q, qᵀH_k q = −qᵀH q), and for k large enough the
converse holds, so φ > 0 at the maximiser is the certificate of the dense SDP with no
dense step.  φ is concave (a minimum of functions affine in w); every unit vector u gives
the affine upper bound (a *cut*)

    φ(w) ≤ uᵀH_k(w)u = k‖Aᵀu‖² − wᵀ Sᵀ q(u),    q_c(u) = uᵀH_c u,

exact at w when u is a bottom eigenvector (its slope −Sᵀq(u) is then a supergradient).
`maximise_min_eig` is a proximal bundle method (Helmberg & Rendl, SIAM J. Optim. 10, 673
(2000), with the bundle of bottom eigenvectors of every iterate kept as cuts): a small QP
in w per iteration (`jamcert.opt.solve.solve_qp`), one sparse LDLᵀ factorisation and
shift-invert eigensolve of H_k per iterate (`jamcert.rigidity.spectral`).  When it ends
without a positive φ, the cutting-plane LP over all cuts (`jamcert.opt.solve.solve_box_lp`)
gives an upper bound on max φ, and its multipliers on the cuts the dual point
Z = Σ_j y_j u_j u_jᵀ (tr Z = 1): a mixture of the directions no self-stress lifts, whose
eigenvectors are candidate flexes (as the dual of the SDP in `jamcert.opt.sdp`).

Nothing here decides a verdict: the caller re-checks f = S w against A and H_k(w) ≻ 0 by an
independent factorisation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..rigidity.spectral import block_shift_invert
from ..tolerances import (
    BUNDLE_DESCENT_FRACTION,
    BUNDLE_EIG_RTOL,
    BUNDLE_GAP_RTOL,
    BUNDLE_MAX_CUTS,
    BUNDLE_MAX_ITER,
    BUNDLE_N_EIGS,
    BUNDLE_NCV_FACTOR,
    BUNDLE_ROW_DUP_RTOL,
    BUNDLE_ROW_RTOL,
    BUNDLE_SHIFT_GAP,
    BUNDLE_SHIFT_MARGIN,
    BUNDLE_STEP_FRACTION,
    BUNDLE_STRESS_ROWS,
    DENSE_EIG_MAX_N,
)
from .solve import solve_box_lp, solve_qp

__all__ = ["BundleResult", "cut_planes", "maximise_min_eig", "min_eig_stiffness"]


@dataclass(frozen=True, eq=False)
class BundleResult:
    """What `maximise_min_eig` found.

    Attributes
    ----------
    status : {"positive", "nonpositive", "max_iter", "error"}
        ``"positive"``: the best φ is > 0 and the method converged (relative gap
        BUNDLE_GAP_RTOL); ``"nonpositive"``: it converged to φ ≤ 0; ``"max_iter"``:
        BUNDLE_MAX_ITER iterations; ``"error"``: the master QP failed.
    w : (n_ss,) float array
        The best stress weights; f = S w has mean 1.
    f : (M,) float array
    lam : float
        φ(w) = λ_min(H_k(w)) at the best w (floating point, from the eigensolver).
    upper : float or None
        An upper bound on max φ over f ≥ 0, eᵀf = M from the cutting-plane LP over every
        cut (computed only when the method did not end positive; None otherwise or when
        the LP failed).
    k : float
    U : (N_f, r) float array
        Bottom eigenvectors of H_k(w) at the best w, ascending eigenvalues ``eigs``.
    eigs : (r,) float array
    dual : (N_f, p) float array or None
        Z^{1/2} of the cutting-plane LP's dual point Z = Σ y_j u_j u_jᵀ (tr Z = 1): columns
        whose span holds the directions no stress lifts.
    iterations, factorizations : int
    history : list of dict
        Per iteration: ``lam`` (φ at the iterate), ``center`` (φ at the stability
        centre), ``predicted`` (the model's increase), ``serious`` (bool).
    message : str
    wall_time : float
    """

    status: str
    w: np.ndarray
    f: np.ndarray
    lam: float
    upper: float | None
    k: float
    U: np.ndarray
    eigs: np.ndarray
    dual: np.ndarray | None
    iterations: int
    factorizations: int
    history: list = field(default_factory=list)
    message: str = ""
    wall_time: float = 0.0


def min_eig_stiffness(system, f, paper_k) -> float:
    """k = paper_k · max|H(f)| / max|AAᵀ|: the stiffness of `hk_test` (Section VI.B, the
    paper's k = 10⁶ made scale-free), for the mean-1 stress ``f`` the method starts from."""
    H = system.stress_matrix(f)
    hmax = float(abs(H).max()) if H.nnz else 1.0
    return paper_k * hmax / float(abs(system.gram()).max())


def cut_planes(system, S, k, U):
    """The cuts of the unit columns of ``U``: φ(w) ≤ a_j − b_jᵀ w.

    a_j = k‖Aᵀu_j‖², b_j = Sᵀ q(u_j) with q_c(u) = uᵀH_c u (`RigidSystem.quadratic_forms`),
    so that u_jᵀ H_k(w) u_j = a_j − b_jᵀ w exactly for every w.

    Returns
    -------
    a : (r,) float array
    B : (r, n_ss) float array
    """
    AtU = system.A.T @ U
    a = k * np.einsum("ij,ij->j", AtU, AtU)
    B = np.stack([S.T @ system.quadratic_forms(U[:, j]) for j in range(U.shape[1])])
    return a, B


def _evaluate(system, S, k, w, n_eigs, guess=None):
    """φ(w) and the bottom eigenpairs of H_k(w), by shift-invert just below the spectrum.

    k A Aᵀ ⪰ 0, so λ_min(H_k) ≥ −λ_max(H) ≥ −max_i Σ_j |H_ij| (Gershgorin): a shift σ
    below that bound always lies under the spectrum.  Near the optimum the bottom
    eigenvalues cluster, and a shift that far away needs thousands of Lanczos steps
    (measured ~1800 per eigensolve on the 20×20 lattice), so σ starts BUNDLE_SHIFT_GAP
    below the previous iterate's λ_min (``guess``) and the LDLᵀ inertia of H_k − σI
    (Sylvester: no negative pivot) proves it below the spectrum, else σ moves down.  A
    shift near 0, as `hk_test` uses to decide a sign, would find the eigenvalues nearest
    0 instead of the smallest.
    """
    H = system.stress_matrix(S @ w)
    Hk = (k * system.gram() - H).tocsc()
    n = Hk.shape[0]
    r = max(1, min(n_eigs, n - 1))
    if n <= DENSE_EIG_MAX_N:
        lam, U = np.linalg.eigh(Hk.toarray())
        return lam[:r], U[:, :r]
    bound = -(1.0 + BUNDLE_SHIFT_MARGIN) * max(float(abs(H).sum(axis=1).max()) if H.nnz else 1.0, 1e-300)
    sigma = bound if guess is None else max(bound, guess - BUNDLE_SHIFT_GAP * max(abs(guess), -bound * 1e-3))
    while True:
        solver, below = _ldl_below(Hk, sigma)
        if below or sigma <= bound:
            break
        sigma = max(bound, sigma - 4.0 * (guess - sigma))
    if solver is None:  # no usable factorisation even at the Gershgorin shift
        return block_shift_invert(Hk, r, sigma)
    op = spla.LinearOperator((n, n), matvec=solver.solve, dtype=float)
    try:
        lam, U = spla.eigsh(Hk, k=r, sigma=sigma, which="LM", OPinv=op,
                            ncv=min(n - 1, BUNDLE_NCV_FACTOR * r), tol=BUNDLE_EIG_RTOL,
                            v0=np.random.default_rng(0).standard_normal(n))
    except spla.ArpackNoConvergence:
        # a cluster ARPACK cannot resolve: the block iteration takes it whole
        return block_shift_invert(Hk, r, sigma)
    order = np.argsort(lam)
    return lam[order], U[:, order]


def _ldl_below(M, sigma):
    """qdldl's LDLᵀ of M − σI and whether σ lies below the spectrum (every pivot > 0)."""
    import qdldl

    K = sp.triu((M - sigma * sp.identity(M.shape[0], format="csc")).tocsc(), format="csc")
    try:
        solver = qdldl.Solver(K, upper=True)
    except Exception:  # qdldl raises on a zero pivot: σ is no usable shift
        return None, False
    d = solver.factors()[1]
    return solver, bool(np.all(np.isfinite(d)) and np.all(d > 0))


def maximise_min_eig(system, S, w0, k, *, f_min, n_eigs=BUNDLE_N_EIGS, max_iter=BUNDLE_MAX_ITER,
                     gap_rtol=BUNDLE_GAP_RTOL, floor=0.0) -> BundleResult:
    """Maximise φ(w) = λ_min(k A Aᵀ − H(S w)) over S w ≥ f_min, eᵀ S w = M (proximal bundle).

    Parameters
    ----------
    system : RigidSystem
        Supplies ``A``, ``gram()`` (A Aᵀ), ``stress_matrix(f)`` (H(f), Eq. 20) and
        ``quadratic_forms(u)``.
    S : (M, n_ss) float array
        Self-stress basis (A S ≈ 0), full column rank.
    w0 : (n_ss,) float array
        A start with S w0 ≥ f_min (e.g. the LP (13) stress in the basis S).
    k : float
        Stiffness of H_k (`min_eig_stiffness`).
    f_min : float
        Smallest force allowed (mean force 1): keeps the answer a strict self-stress.
    n_eigs : int
        Bottom eigenvectors per iterate (the bundle's new cuts).
    max_iter : int
    gap_rtol : float
        Stop when the model's predicted increase is ≤ gap_rtol·|φ| + ``floor``.
    floor : float
        Absolute part of the stop test (the caller's zero tolerance for λ).

    Returns
    -------
    BundleResult
    """
    t_start = time.perf_counter()
    S = np.asarray(S, dtype=float)
    m, n_ss = S.shape
    c = S.sum(axis=0)  # eᵀ S w = cᵀ w
    w_hat = np.asarray(w0, dtype=float) * (m / float(c @ w0))
    N = sla.null_space(c[None, :])  # orthonormal basis of {d: cᵀd = 0}, (n_ss, n_ss − 1)
    SN = S @ N
    lam, U = _evaluate(system, S, k, w_hat, n_eigs)
    n_fact = 1
    a, B = cut_planes(system, S, k, U)
    Ucut = U  # the cuts' vectors: the dual point of the final LP is built from them
    phi_hat, U_hat, eigs_hat = float(lam[0]), U, lam
    # the first step is a fraction of the stress itself: the prox weight from the slope
    g = N.T @ (-B[0])
    rho = max(float(np.linalg.norm(g)), 1e-300) / (BUNDLE_STEP_FRACTION * float(np.linalg.norm(w_hat)))
    history, status, message = [], "max_iter", f"{max_iter} iterations"
    # the stress rows S w ≥ f_min enter the master only when nearly binding (constraint
    # generation): the smallest forces first, violated rows added until none is, and
    # one row for each group of equal rows
    rep = distinct_rows(S)
    uniq = np.unique(rep)
    rows = uniq[np.argsort((S @ w_hat)[uniq])[:min(uniq.size, BUNDLE_STRESS_ROWS * n_ss)]]
    it = 0
    for it in range(1, max_iter + 1):
        qp, rows = _master(a, B, N, SN, S @ w_hat - f_min, w_hat, rho, rows, rep)
        if qp.status == "error" or qp.x is None:
            status, message = "error", f"the master QP failed ({qp.backend_status})"
            break
        nc = a.size
        z, t_model = qp.x[:-1], float(qp.x[-1])
        w_new = w_hat + N @ z
        predicted = t_model - phi_hat
        if predicted <= gap_rtol * abs(phi_hat) + floor:
            status = "positive" if phi_hat > 0 else "nonpositive"
            message = f"converged: predicted increase {predicted:.3g} after {it - 1} iterations"
            history.append({"lam": phi_hat, "center": phi_hat, "predicted": predicted, "serious": False})
            break
        # keep the cuts the master used, then the new iterate's eigenvectors
        active = qp.z[:nc] > 1e-9 * max(float(qp.z[:nc].max()), 1e-300)
        if nc > BUNDLE_MAX_CUTS:
            a, B, Ucut = a[active], B[active], Ucut[:, active]
        lam, U = _evaluate(system, S, k, w_new, n_eigs, guess=float(lam[0]))
        n_fact += 1
        a_new, B_new = cut_planes(system, S, k, U)
        a, B, Ucut = np.concatenate([a, a_new]), np.vstack([B, B_new]), np.hstack([Ucut, U])
        phi = float(lam[0])
        serious = phi - phi_hat >= BUNDLE_DESCENT_FRACTION * predicted
        history.append({"lam": phi, "center": phi_hat, "predicted": predicted, "serious": bool(serious)})
        if serious:
            w_hat, phi_hat, U_hat, eigs_hat = w_new, phi, U, lam
            rho *= 0.5
        else:
            rho *= 2.0
    upper, dual = None, None
    if status != "positive":
        upper, y = cutting_plane_bound(S, a, B)
        if y is not None:
            keep = y > 0
            dual = Ucut[:, keep] * np.sqrt(y[keep])
    f = S @ w_hat
    return BundleResult(status=status, w=w_hat, f=f, lam=phi_hat, upper=upper, k=float(k), U=U_hat,
                        eigs=np.asarray(eigs_hat, dtype=float), dual=dual, iterations=it,
                        factorizations=n_fact, history=history, message=message,
                        wall_time=time.perf_counter() - t_start)


def distinct_rows(S):
    """For each row of S, the index of the first row equal to it within
    BUNDLE_ROW_DUP_RTOL·max|S| (by rounding: near-equal rows across a rounding boundary
    stay apart, which only costs the master a row)."""
    scale = max(float(np.abs(S).max()), 1e-300)
    _, first, inverse = np.unique(np.round(S / (scale * BUNDLE_ROW_DUP_RTOL)), axis=0,
                                  return_index=True, return_inverse=True)
    return first[np.ravel(inverse)]


def _master(a, B, N, SN, slack, w_hat, rho, rows, rep):
    """The proximal master QP in x = (z, t), w = ŵ + N z (eᵀS w = M by construction):

        min ½ρ‖z‖² − t  s.t.  t + (Nᵀb_j)ᵀz ≤ a_j − b_jᵀŵ,   −(S N z)_i ≤ (S ŵ − f_min)_i, i ∈ rows,

    re-solved until S w ≥ f_min holds on all rows (``slack`` = S ŵ − f_min): each round
    adds the representative (``rep``, `distinct_rows`) of every violated row, or the
    violated rows themselves when their representatives are in already.  Returns the
    `solve_qp` result and the rows used.
    """
    nc, n_ss = a.size, N.shape[0]
    P = np.zeros((n_ss, n_ss))
    P[np.arange(n_ss - 1), np.arange(n_ss - 1)] = rho
    q = np.concatenate([np.zeros(n_ss - 1), [-1.0]])
    cuts = np.hstack([B @ N, np.ones((nc, 1))])
    while True:
        G = np.vstack([cuts, np.hstack([-SN[rows], np.zeros((rows.size, 1))])])
        h = np.concatenate([a - B @ w_hat, slack[rows]])
        qp = solve_qp(P, q, sp.csc_matrix(G), h)
        if qp.x is None:
            return qp, rows
        atol = BUNDLE_ROW_RTOL * max(float(np.abs(slack).max()), 1.0)
        viol = np.flatnonzero(SN @ qp.x[:-1] + slack < -atol)
        new = np.setdiff1d(rep[viol], rows)
        if new.size == 0:
            new = np.setdiff1d(viol, rows)
        if new.size == 0:
            return qp, rows
        rows = np.union1d(rows, new)


def cutting_plane_bound(S, a, B):
    """max t s.t. t ≤ a_j − b_jᵀw, S w ≥ 0, eᵀS w = M: an upper bound on max φ over the
    non-negative self-stresses of mean 1 (every cut overestimates φ everywhere), by HiGHS
    (`jamcert.opt.solve.solve_box_lp`).

    The feasible set is bounded (f ≥ 0 with eᵀf = M gives ‖f‖ ≤ M, and S has full column
    rank), so the box |w_i| ≤ M/σ_min(S) and the matching box on t lose nothing.

    Returns
    -------
    upper : float or None
        None when the LP did not solve to a re-checked optimum.
    y : (n_cuts,) float array or None
        The multipliers of the cuts (≥ 0, sum 1: the dual point's weights).
    """
    m, n_ss = S.shape
    c = S.sum(axis=0)
    smin = float(np.linalg.svd(S, compute_uv=False)[-1])
    wmax = 1.01 * m / max(smin, 1e-300)
    slope = float(np.linalg.norm(B, axis=1).max())
    tmax = 1.01 * (float(np.abs(a).max()) + slope * wmax * np.sqrt(n_ss)) + 1.0
    nc = a.size
    G = np.zeros((nc + m + 2, n_ss + 1))
    G[:nc, :n_ss], G[:nc, n_ss] = -B, -1.0
    G[nc:nc + m, :n_ss] = S
    G[nc + m, :n_ss], G[nc + m + 1, :n_ss] = c, -c
    g = np.concatenate([-a, np.zeros(m), [m, -m]])
    lower = np.concatenate([np.full(n_ss, -wmax), [-tmax]])
    upper = -lower
    cost = np.zeros(n_ss + 1)
    cost[-1] = -1.0
    res = solve_box_lp(cost, sp.csc_matrix(G), g, lower, upper)
    if res.status != "optimal" or res.x is None:
        return None, None
    y = np.maximum(res.y[:nc], 0.0)
    return float(res.x[-1]), (y / y.sum() if y.sum() > 0 else None)
