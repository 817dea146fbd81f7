"""Pre-stress stability with several self-stresses: the SDP of Section V.B of Donev et al. 2007.

When a packing has several self-stresses, Section V.B of Donev, Connelly,
Stillinger & Torquato, Phys. Rev. E 75, 051304 (2007) asks for a proper
self-stress f (a solution of LP (13)) whose projected stress matrix
H_V(f) = Vᵀ H(f) V is negative definite: the packing is then pre-stress stable
(second-order jammed). With a basis S (M × n_ss) of null(A), f = S w and
H_V(f) = Σ_k w_k G_k with G_k = Vᵀ H(S[:, k]) V, and the question is the SDP

    maximise t  over (w, t)
    subject to  S w ≥ 0,  eᵀ S w = M,  Σ_k w_k G_k + t I ⪯ 0.

t* > 0 proves pre-stress stability with f = S w; t* ≤ 0 is inconclusive (the
paper: different self-stresses may be needed for different floppy modes).

Two methods:

``"direct"``
    the SDP in cvxpy, one PSD cone of side n_floppy (Clarabel by default, SCS
    selectable). Clarabel's cost grows like n⁶ (a dense block of size
    n(n+1)/2 in its KKT system): measured 0.1 s at n = 30, 2 s at n = 60, 24 s
    at n = 100 on these machines.
``"cutting_plane"``
    an eigenvalue-subspace (semidefinite cutting-plane) method: the PSD
    constraint is imposed only on a small subspace P spanned by top
    eigenvectors of the iterates, ``Pᵀ(Σ w_k G_k)P + t I ⪯ 0``; each small SDP
    gives an upper bound on t*, each iterate's exact eigenvalue a lower bound;
    the subspace is enriched with the top eigenvectors of the new iterate
    until the bounds meet. Cost per iteration: one dense partial eigensolve
    of side n and a small SDP of side ≤ ``max_subspace``.

``"auto"`` picks direct up to `SDP_DIRECT_MAX_N` floppy modes and the cutting
plane beyond. With n_ss = 1 no SDP is needed: the only candidate is
f = M S/(eᵀS) and t = −λ_max(w G_1).

Whatever the method, the returned t is recomputed from
``numpy.linalg.eigvalsh(Σ w_k G_k)`` at the returned w; solver statuses are
never trusted (Clarabel often says ``optimal_inaccurate`` on SDPs whose t* is
right).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from jamcert.opt.lp import InaccurateSolveWarning, SolverStats

from ..tolerances import (
    SDP_CP_GAP_RTOL,
    SDP_DIRECT_MAX_N,
    SDP_EIG_RTOL,
    SDP_F_NEG_TOL,
    SDP_F_STRICT_TOL,
    SDP_S_RANK_RTOL,
    SDP_SYM_RTOL,
)

__all__ = [
    "SDPResult",
    "prestress_stability",
]

#: Clarabel retry on a solver error: larger static regularisation. Measured: the
#: direct SDP of the 10×10 rectangular lattice (n = 64, n_ss = 16) fails with the
#: default 1e-8 and solves (t* = 3.2714, as SCS) with 1e-7.
_CLARABEL_RETRY = {"static_regularization_constant": 1e-7}


@dataclass(frozen=True)
class SDPResult:
    """Result of `prestress_stability`.

    Attributes
    ----------
    status : {"optimal", "infeasible", "inaccurate", "error"}
        "optimal": t is t* to the method's tolerance; "infeasible": no proper
        self-stress (f = S w ≥ 0, eᵀf = M) exists; "inaccurate": t is a valid
        value for the returned w (it is recomputed) but optimality is not shown.
    message : str
    t : float or None
        −max_eig: the recomputed margin for the returned w.
    w : (n_ss,) array or None
    f : (M,) array or None
        f = S w, eᵀf = M.
    max_eig : float or None
        Largest eigenvalue of Σ w_k G_k by ``numpy.linalg.eigvalsh``.
    min_f : float or None
    prestress_stable : bool
        t > SDP_EIG_RTOL · ‖Σ w_k G_k‖₂ and min f > 0: a floating-point proof of
        second-order jamming with this f (given that V spans all floppy modes).
    t_upper : float or None
        An upper bound on t* (the SDP's own t, or the cutting plane's bound),
        when available.
    method : {"single", "direct", "cutting_plane"}
    iterations : int
    history : tuple of (t_lower, t_upper)
        Cutting-plane bounds per iteration (empty for the other methods).
    repaired_theta : float
        Weight θ of the strictly positive f₀ mixed in to make f strict (0: none).
    solver_stats : SolverStats or None
    """

    status: str
    message: str
    t: float | None
    w: np.ndarray | None
    f: np.ndarray | None
    max_eig: float | None
    min_f: float | None
    prestress_stable: bool
    t_upper: float | None
    method: str
    iterations: int
    history: tuple[tuple[float, float], ...]
    repaired_theta: float
    solver_stats: SolverStats | None


_SDP_SOLVERS = {"clarabel": "CLARABEL", "scs": "SCS"}
_SDP_DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "clarabel": {},
    "scs": {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 100_000},
}
# cvxpy status → jamcert status, one table per backend ("error" is the default).
_SDP_STATUS_TABLE: dict[str, dict[str, str]] = {
    "clarabel": {
        "optimal": "optimal",
        "optimal_inaccurate": "inaccurate",
        "infeasible": "infeasible",
        "infeasible_inaccurate": "inaccurate",
        "unbounded": "error",  # t is bounded by construction
        "user_limit": "inaccurate",
        "solver_error": "error",
    },
    "scs": {
        "optimal": "optimal",
        "optimal_inaccurate": "inaccurate",
        "infeasible": "infeasible",
        "infeasible_inaccurate": "inaccurate",
        "unbounded": "error",
        "user_limit": "inaccurate",
        "solver_error": "error",
    },
}


# --------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------


def _validate(S: Any, G_list: Any) -> tuple[np.ndarray, np.ndarray]:
    where = "prestress_stability"
    S = np.asarray(S.toarray() if sp.issparse(S) else S, dtype=float)
    if S.ndim == 1:
        S = S[:, None]
    if S.ndim != 2 or S.shape[0] == 0 or S.shape[1] == 0:
        msg = f"{where}: S must be a 2-D (M, n_ss) array with n_ss ≥ 1, got shape {S.shape}"
        raise ValueError(msg)
    if not np.all(np.isfinite(S)):
        msg = f"{where}: S has non-finite entries"
        raise ValueError(msg)
    sv = np.linalg.svd(S, compute_uv=False)
    if sv[-1] <= SDP_S_RANK_RTOL * sv[0]:
        msg = (f"{where}: the columns of S are linearly dependent (singular values "
               f"{sv[0]:.3g} … {sv[-1]:.3g}); pass a basis of the self-stress space")
        raise ValueError(msg)
    if isinstance(G_list, np.ndarray) and G_list.ndim == 3:
        G = np.asarray(G_list, dtype=float)
    else:
        mats = [np.asarray(g.toarray() if sp.issparse(g) else g, dtype=float) for g in G_list]
        if not mats:
            msg = f"{where}: G_list is empty"
            raise ValueError(msg)
        shapes = {m.shape for m in mats}
        if len(shapes) != 1:
            msg = f"{where}: G_list matrices have different shapes {sorted(shapes)}"
            raise ValueError(msg)
        G = np.stack(mats)
    if G.ndim != 3 or G.shape[1] != G.shape[2]:
        msg = f"{where}: each G_k must be square (n_floppy, n_floppy), got {G.shape[1:]}"
        raise ValueError(msg)
    if G.shape[0] != S.shape[1]:
        msg = (f"{where}: need one G_k per column of S: S has {S.shape[1]} columns, "
               f"G_list has {G.shape[0]} matrices")
        raise ValueError(msg)
    if not np.all(np.isfinite(G)):
        msg = f"{where}: G_list has non-finite entries"
        raise ValueError(msg)
    asym = np.max(np.abs(G - G.transpose(0, 2, 1)), initial=0.0)
    size = np.max(np.abs(G), initial=0.0)
    if asym > SDP_SYM_RTOL * max(size, np.finfo(float).tiny):
        msg = f"{where}: G_k are not symmetric: max|G_k − G_kᵀ| = {asym:.3g}"
        raise ValueError(msg)
    return S, 0.5 * (G + G.transpose(0, 2, 1))


def _combo(w: np.ndarray, G: np.ndarray) -> np.ndarray:
    return np.tensordot(w, G, axes=1)


def _interior_point(S: np.ndarray) -> tuple[str, np.ndarray | None, float | None]:
    """LP (13) in the S-parametrisation: max ε s.t. S w ≥ ε e, eᵀS w = M.

    Returns (status, w0, ε0). Small (n_ss + 1 variables): solved with Clarabel.
    """
    m, nss = S.shape
    w = cp.Variable(nss)
    eps = cp.Variable()
    prob = cp.Problem(cp.Maximize(eps), [S @ w >= eps, (np.ones(m) @ S) @ w == m])
    try:
        prob.solve(solver="CLARABEL")
    except cp.error.SolverError:
        return "error", None, None
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return "infeasible", None, None
    if w.value is None:
        return "error", None, None
    w0 = np.asarray(w.value, dtype=float)
    f0 = S @ w0
    return "optimal", w0, float(f0.min())


def _normalise(S: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Rescale w so that eᵀS w = M exactly (it is up to solver accuracy)."""
    m = S.shape[0]
    s = float(np.ones(m) @ (S @ w))
    return w * (m / s) if s != 0 else w


def _repair(S: np.ndarray, w: np.ndarray, w0: np.ndarray | None,
            eps0: float | None) -> tuple[np.ndarray, float]:
    """Mix in the strictly positive w0 so that min(S w) ≥ SDP_F_STRICT_TOL, if needed and possible.

    By concavity of −λ_max, t((1−θ)w + θw₀) ≥ (1−θ)t(w) + θt(w₀).
    """
    f = S @ w
    if w0 is None or eps0 is None or eps0 <= SDP_F_STRICT_TOL or f.min() >= SDP_F_STRICT_TOL:
        return w, 0.0
    f0 = S @ w0
    low = f < SDP_F_STRICT_TOL
    theta = float(np.max((SDP_F_STRICT_TOL - f[low]) / (f0[low] - f[low])))
    theta = min(1.0, theta * (1.0 + 1e-9) + 1e-15)
    return _normalise(S, (1.0 - theta) * w + theta * w0), theta


def _top_eig(X: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The k largest eigenpairs of the symmetric X (ascending), by LAPACK.

    ARPACK's eigsh was measured 10× slower at n = 800: near the optimum the top
    eigenvalues cluster, which is the worst case for Lanczos.
    """
    n = X.shape[0]
    k = min(k, n)
    vals, vecs = sla.eigh(X, subset_by_index=[n - k, n - 1])
    return vals, vecs


def _small_sdp(S: np.ndarray, Gp: np.ndarray, solver: str,
               options: dict[str, Any]) -> tuple[str, np.ndarray | None, float | None,
                                                  cp.Problem]:
    """max t s.t. S w ≥ 0, eᵀS w = M, Σ w_k Gp_k + t I ⪯ 0, vectorised."""
    m, nss = S.shape
    p = Gp.shape[1]
    w = cp.Variable(nss)
    t = cp.Variable()
    Gmat = Gp.reshape(nss, p * p).T  # column k is vec(Gp_k)
    X = cp.reshape(Gmat @ w, (p, p), order="F")
    cons = [S @ w >= 0, (np.ones(m) @ S) @ w == m, -X - t * np.eye(p) >> 0]
    prob = cp.Problem(cp.Maximize(t), cons)
    try:
        prob.solve(solver=_SDP_SOLVERS[solver], **options)
        status = str(prob.status)
    except cp.error.SolverError:
        status = "solver_error"
    if (status == "solver_error" and solver == "clarabel"
            and not any(k in options for k in _CLARABEL_RETRY)):
        return _small_sdp(S, Gp, solver, {**options, **_CLARABEL_RETRY})
    wv = None if w.value is None else np.asarray(w.value, dtype=float)
    tv = None if t.value is None else float(t.value)
    return status, wv, tv, prob


def _stats(name: str, prob: cp.Problem | None, wall: float) -> SolverStats:
    st = getattr(prob, "_solver_stats", None) if prob is not None else None
    return SolverStats(
        solver_name=name,
        solve_time=getattr(st, "solve_time", None),
        setup_time=getattr(st, "setup_time", None),
        num_iters=getattr(st, "num_iters", None),
        compile_time=getattr(prob, "compilation_time", None) if prob is not None else None,
        wall_time=wall,
    )


# --------------------------------------------------------------------------
# Public
# --------------------------------------------------------------------------


def prestress_stability(
    S: Any,
    G_list: Any,
    *,
    solver: str = "clarabel",
    method: str = "auto",
    target: float | None = None,
    block: int = 6,
    max_subspace: int = 40,
    max_iter: int = 60,
    solver_options: dict[str, Any] | None = None,
) -> SDPResult:
    """Find a self-stress that makes the packing pre-stress stable (Section V.B, Donev et al. 2007).

    Solves ``max t s.t. f = S w ≥ 0, eᵀf = M, Σ_k w_k G_k + t I ⪯ 0`` — the
    SDP of Section V.B over the solutions of LP (13) — where
    ``G_k = Vᵀ H(S[:, k]) V`` so that ``H_V(S w) = Σ_k w_k G_k``. t* > 0 proves
    pre-stress stability (second-order jamming) with f = S w; t* ≤ 0 is
    inconclusive. See the module docstring for the methods.

    Parameters
    ----------
    S : (M, n_ss) array
        Basis of the self-stress space null(A), one stress per column.
    G_list : sequence of n_ss (n_floppy, n_floppy) symmetric arrays, or an
        (n_ss, n_floppy, n_floppy) array
    solver : {"clarabel", "scs"}
        SDP backend (direct method and the cutting plane's small SDPs).
    method : {"auto", "direct", "cutting_plane"}
        "auto": direct for n_floppy ≤ SDP_DIRECT_MAX_N, else the cutting plane.
        Ignored when n_ss = 1.
    target : float, optional
        Cutting plane only: stop as soon as a w with recomputed t > target is
        found (e.g. ``target=0`` when only a proof of t* > 0 is wanted); the
        status is then "inaccurate" (t is valid, but not shown optimal).
    block : int
        Cutting plane: eigenvectors added per iteration.
    max_subspace : int
        Cutting plane: largest side of the small SDPs.
    max_iter : int
        Cutting plane: iteration limit.
    solver_options : dict, optional
        Passed to cvxpy's ``solve``.

    Returns
    -------
    SDPResult
        ``t``, ``max_eig`` are recomputed by ``numpy.linalg.eigvalsh`` at the
        returned w, after f has been made strict (``repaired_theta``).
    """
    where = "prestress_stability"
    S, G = _validate(S, G_list)
    solver = str(solver).lower()
    if solver not in _SDP_SOLVERS:
        msg = f"{where}: solver must be one of {sorted(_SDP_SOLVERS)}, got {solver!r}"
        raise ValueError(msg)
    if method not in ("auto", "direct", "cutting_plane"):
        msg = f"{where}: method must be 'auto', 'direct' or 'cutting_plane', got {method!r}"
        raise ValueError(msg)
    if block < 1 or max_subspace < block or max_iter < 1:
        msg = (f"{where}: need 1 ≤ block ≤ max_subspace and max_iter ≥ 1, got block={block}, "
               f"max_subspace={max_subspace}, max_iter={max_iter}")
        raise ValueError(msg)
    m, nss = S.shape
    n = G.shape[1]
    options = {**_SDP_DEFAULT_OPTIONS[solver], **(solver_options or {})}
    t_start = time.perf_counter()

    def finish(status: str, message: str, w: np.ndarray | None, t_upper: float | None,
               meth: str, iters: int = 0, history: tuple = (), prob: cp.Problem | None = None,
               w0: np.ndarray | None = None, eps0: float | None = None,
               quiet: bool = False) -> SDPResult:
        stats = _stats(solver if meth != "single" else "numpy", prob,
                       time.perf_counter() - t_start)
        if w is None:
            if status in ("inaccurate", "error"):
                warnings.warn(message, InaccurateSolveWarning, stacklevel=3)
            return SDPResult(status, message, None, None, None, None, None, False, t_upper,
                             meth, iters, history, 0.0, stats)
        w = _normalise(S, w)
        f = S @ w
        theta = 0.0
        if f.min() < -SDP_F_NEG_TOL:
            message += f"; returned f has min {f.min():.3g} < −SDP_F_NEG_TOL={SDP_F_NEG_TOL:g}"
            status = "inaccurate"
        w, theta = _repair(S, w, w0, eps0)
        f = S @ w
        X = _combo(w, G)
        eigs = np.linalg.eigvalsh(X)
        max_eig = float(eigs[-1])
        t = -max_eig
        norm = float(max(abs(eigs[0]), abs(eigs[-1])))
        min_f = float(f.min())
        stable = bool(t > SDP_EIG_RTOL * norm and min_f > 0.0)
        if theta > 0:
            message += f"; mixed θ={theta:.3g} of the strict LP (13) stress to make f > 0"
        if min_f <= 0.0:
            message += "; f is not strict (min f ≤ 0)"
        if status in ("inaccurate", "error") and not quiet:
            warnings.warn(message, InaccurateSolveWarning, stacklevel=3)
        return SDPResult(status, message, t, w, f, max_eig, min_f, stable, t_upper, meth,
                         iters, history, theta, stats)

    if n == 0:
        # No floppy modes: nothing to block (first-order jammed when f is strict).
        if nss == 1:
            s0 = float(S[:, 0].sum())
            w = np.array([m / s0]) if s0 != 0.0 else None
        else:
            _, w, _ = _interior_point(S)
        if w is None or (S @ w).min() < -SDP_F_NEG_TOL:
            return finish("infeasible", "no floppy modes, and no proper self-stress", None,
                          None, "single")
        f = S @ w
        return SDPResult("optimal", "no floppy modes: H_V is empty, t = +inf", math.inf, w,
                         f, -math.inf, float(f.min()), bool(f.min() > 0), math.inf,
                         "single", 0, (), 0.0, _stats("numpy", None, 0.0))

    # ---- n_ss = 1: the only candidate is f = M S / eᵀS ------------------------
    if nss == 1:
        s = float(S[:, 0].sum())
        if s == 0.0:
            return finish("infeasible", "the single stress has zero sum: no proper "
                          "self-stress with eᵀf = M", None, None, "single")
        w = np.array([m / s])
        f = S[:, 0] * w[0]
        if f.min() < -SDP_F_NEG_TOL:
            return finish("infeasible", f"the single stress changes sign (min f = "
                          f"{f.min():.3g} with mean 1): no proper self-stress", None,
                          None, "single")
        return finish("optimal", "single self-stress: t = −λ_max(w G_1), no SDP", w, None,
                      "single")

    # ---- a strictly positive start (and the feasibility test) ---------------
    st0, w0, eps0 = _interior_point(S)
    if st0 == "infeasible" or (eps0 is not None and eps0 < -SDP_F_NEG_TOL):
        return finish("infeasible", "no proper self-stress: S w ≥ 0, eᵀS w = M has no "
                      f"solution (LP (13) ε* = {eps0})", None, None,
                      "direct" if method == "direct" else "cutting_plane")
    if w0 is None:
        return finish("error", "LP (13) in the S-parametrisation failed", None, None,
                      "direct" if method == "direct" else "cutting_plane")

    use_direct = method == "direct" or (method == "auto" and n <= SDP_DIRECT_MAX_N)
    fallback_note = ""
    if use_direct:
        status_cv, w, t_solver, prob = _small_sdp(S, G, solver, options)
        mapped = _SDP_STATUS_TABLE[solver].get(status_cv, "error")
        message = f"direct SDP ({solver}, n_floppy={n}): backend status {status_cv!r}"
        if w is None and method == "auto":
            use_direct = False  # fall through to the cutting plane
            fallback_note = message + " (no solution); fell back to the cutting plane; "
        elif w is None:
            return finish("error" if mapped != "infeasible" else mapped, message, None, None,
                          "direct", prob=prob)
    if use_direct:
        # Verify: the solver's t must match the recomputed one.
        eigs = np.linalg.eigvalsh(_combo(_normalise(S, w), G))
        t_rec = -float(eigs[-1])
        norm = float(max(abs(eigs[0]), abs(eigs[-1])))
        agree = t_solver is not None and abs(t_solver - t_rec) <= SDP_CP_GAP_RTOL * max(norm, 1e-300)
        if mapped in ("optimal", "inaccurate") and agree:
            status = "optimal"
            message += "; t agrees with the recomputed eigenvalue"
            if mapped == "inaccurate":
                message += " (backend's inaccurate answer accepted)"
        else:
            status = "inaccurate"
            message += (f"; solver t={t_solver} vs recomputed {t_rec:.6g} "
                        f"(SDP_CP_GAP_RTOL={SDP_CP_GAP_RTOL:g})")
        return finish(status, message, w, t_solver, "direct", prob=prob, w0=w0, eps0=eps0)

    # ---- cutting plane / eigenvalue subspace ----------------------------------
    # P: orthonormal (n, p) subspace; GP[k] = G_k P is kept up to date so that
    # each iteration only multiplies the G_k by the `block` new directions.
    w = w0.copy()
    X = _combo(w, G)
    vals, P = _top_eig(X, block)
    GP = G @ P
    best_w, best_t = w, -float(vals[-1])
    history: list[tuple[float, float]] = []
    t_up = math.inf
    status = "inaccurate"
    message = fallback_note + f"cutting plane ({solver}, n_floppy={n})"
    prob = None
    it = 0
    quiet = False
    for it in range(1, max_iter + 1):
        Gp = np.einsum("ip,kiq->kpq", P, GP)  # Pᵀ G_k P
        Gp = 0.5 * (Gp + Gp.transpose(0, 2, 1))
        st, w_new, t_new, prob = _small_sdp(S, Gp, solver, options)
        if w_new is None or t_new is None:
            message += f"; small SDP failed at iteration {it} (status {st!r})"
            break
        t_up = min(t_up, t_new)
        w_new = _normalise(S, w_new)
        X = _combo(w_new, G)
        vals, vecs = _top_eig(X, block)
        t_low = -float(vals[-1])
        if t_low > best_t and (S @ w_new).min() >= -SDP_F_NEG_TOL:
            best_w, best_t = w_new, t_low
        history.append((best_t, t_up))
        # scale: max(|λ_max|, RMS eigenvalue) ≤ ‖X‖₂, O(n²) to compute
        norm = max(abs(float(vals[-1])), float(np.linalg.norm(X)) / math.sqrt(n))
        if t_up - best_t <= SDP_CP_GAP_RTOL * max(norm, 1e-300):
            status = "optimal"
            message += f"; converged in {it} iterations (gap {t_up - best_t:.3g})"
            break
        if target is not None and best_t > target:
            message += f"; stopped at iteration {it}: t = {best_t:.6g} > target {target:g}"
            quiet = True
            break
        # compress: keep the directions of P where the new iterate is largest
        if P.shape[1] + block > max_subspace:
            Xp = np.tensordot(w_new, Gp, axes=1)
            _, U = np.linalg.eigh(0.5 * (Xp + Xp.T))
            U = U[:, -(max_subspace - block):]
            P, GP = P @ U, GP @ U
        # enrich with the new top eigenvectors (Gram–Schmidt twice)
        V = vecs - P @ (P.T @ vecs)
        V -= P @ (P.T @ V)
        Q, R = np.linalg.qr(V)
        Q = Q[:, np.abs(np.diag(R)) > 1e-8]
        if Q.shape[1] == 0:
            message += (f"; subspace stalled at iteration {it} "
                        f"(gap {t_up - best_t:.3g}, solver accuracy)")
            break
        P = np.hstack([P, Q])
        GP = np.concatenate([GP, G @ Q], axis=2)
    else:
        message += f"; no convergence in {max_iter} iterations (gap {t_up - best_t:.3g})"
    return finish(status, message, best_w, t_up, "cutting_plane", it, tuple(history), prob,
                  w0=w0, eps0=eps0, quiet=quiet)
