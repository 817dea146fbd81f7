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
right).  Backends, options, the Clarabel retry and the statistics come from the
solve layer (`jamcert.opt.solve`); the strictly positive start w₀ is LP (13) in the
S form, `jamcert.opt.lp.strictest_combination`, re-checked like every LP.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import cvxpy as cp
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp

from ..tolerances import (
    SDP_CP_GAP_RTOL,
    SDP_CP_NEW_DIRECTION_TOL,
    SDP_DIRECT_MAX_N,
    SDP_DUAL_RANK_RTOL,
    SDP_EIG_RTOL,
    SDP_F_NEG_TOL,
    SDP_F_STRICT_TOL,
    SDP_FLEX_SAMPLES,
    SDP_FLEX_SEED,
    SDP_REPAIR_THETA_ATOL,
    SDP_REPAIR_THETA_RTOL,
    SDP_S_RANK_RTOL,
    SDP_SYM_RTOL,
)
from .lp import as_stress_basis, strictest_combination
from .results import SDPResult, SDPSolve, SolverStats
from .solve import (
    backend_options,
    check_solver,
    map_status,
    retry_options,
    solve_problem,
    solver_stats,
    warn_if_inaccurate,
)

__all__ = [
    "SDPResult",
    "SDPSolve",
    "dual_point",
    "flex_directions",
    "prestress_stability",
    "solve_sdp",
    "stress_curvatures",
]

#: The backend of LP (13) for the strictly positive start w₀, whatever the SDP backend:
#: w₀ only has to be strictly positive, and Clarabel is the measured-reliable LP backend
#: (docs/lp_sdp.md).
START_LP_SOLVER = "clarabel"


# --------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------


def _validate(S: Any, G_list: Any) -> tuple[np.ndarray, np.ndarray]:
    where = "prestress_stability"
    S = as_stress_basis(S, where)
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


def _start(S: np.ndarray) -> tuple[str, np.ndarray | None, float | None]:
    """The strictly positive start: LP (13) in the S form (`strictest_combination`).

    Returns (status, w0, ε0 = min S w0); w0 is None when the LP gave no point.
    """
    res = strictest_combination(S, solver=START_LP_SOLVER)
    return res.status, res.w, res.epsilon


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
    theta = min(1.0, theta * (1.0 + SDP_REPAIR_THETA_RTOL) + SDP_REPAIR_THETA_ATOL)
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


def solve_sdp(S: np.ndarray, Gp: np.ndarray, *, solver: str,
              options: dict[str, Any]) -> SDPSolve:
    """One backend solve of ``max t s.t. S w ≥ 0, eᵀS w = M, Σ w_k Gp_k + t I ⪯ 0`` (Section V.B).

    The SDP of Donev et al. 2007, Section V.B, with f = S w; ``Gp`` are the G_k
    themselves (the direct method) or their restriction PᵀG_kP to a subspace (the
    cutting plane: t is then an upper bound on t*).  The constraint is vectorised:
    column k of ``Gmat`` is vec(Gp_k).  Solved through the layer
    (`jamcert.opt.solve.solve_problem`, with its Clarabel retry rule); nothing is
    checked here — `prestress_stability` recomputes t from the returned w.

    Parameters
    ----------
    S : (M, n_ss) float array
    Gp : (n_ss, p, p) float array, symmetric
    solver : {"clarabel", "scs"}
    options : dict
        Complete backend options (`jamcert.opt.solve.backend_options`).

    Returns
    -------
    SDPSolve
        With ``dual`` the LMI's multiplier Z (p × p, symmetrised): the Lagrangian term is
        ⟨Z, −Σ w_k Gp_k − t I⟩, so stationarity gives tr Z = 1 and
        ⟨Gp_k, Z⟩ = (Sᵀ(y − ν e))_k with y ≥ 0 the multipliers of S w ≥ 0 and ν M = t*.
    """
    m, nss = S.shape
    p = Gp.shape[1]
    w = cp.Variable(nss)
    t = cp.Variable()
    Gmat = Gp.reshape(nss, p * p).T  # column k is vec(Gp_k)
    X = cp.reshape(Gmat @ w, (p, p), order="F")
    lmi = -X - t * np.eye(p) >> 0
    cons = [S @ w >= 0, (np.ones(m) @ S) @ w == m, lmi]
    prob = cp.Problem(cp.Maximize(t), cons)
    backend_status, backend_msg, stats = solve_problem(prob, solver, options)
    status = map_status(solver, backend_status)
    retry = retry_options(solver, status, options)
    if retry is not None:
        return solve_sdp(S, Gp, solver=solver, options=retry)
    if backend_status.startswith("unbounded"):
        status = "error"  # t ≤ −λ_max over a bounded set of w: an unbounded claim is wrong
    wv = None if w.value is None else np.asarray(w.value, dtype=float)
    tv = None if t.value is None else float(t.value)
    Z = None if lmi.dual_value is None else np.asarray(lmi.dual_value, dtype=float).reshape(p, p)
    return SDPSolve(status=status, message=backend_msg, backend_status=backend_status, w=wv,
                    t=tv, dual=None if Z is None else 0.5 * (Z + Z.T), solver_stats=stats)


# --------------------------------------------------------------------------
# The dual: floppy directions no self-stress blocks
# --------------------------------------------------------------------------


def dual_point(Z: np.ndarray | None) -> np.ndarray | None:
    """The LMI multiplier as a dual point: symmetric, negative eigenvalues clipped, tr Z = 1.

    Returns None for a missing Z or one with no positive eigenvalue (nothing to use).
    """
    if Z is None or not np.all(np.isfinite(Z)):
        return None
    lam, U = np.linalg.eigh(0.5 * (Z + Z.T))
    lam = np.maximum(lam, 0.0)
    if not lam.sum() > 0:
        return None
    return (U * (lam / lam.sum())) @ U.T


def flex_directions(Z: np.ndarray | None, extra: np.ndarray | None = None, *,
                    n_samples: int = SDP_FLEX_SAMPLES, seed: int = SDP_FLEX_SEED) -> tuple[np.ndarray, list]:
    """Candidate first-order flexes x (floppy coordinates, Q̇ = V x) from the SDP's dual.

    Section V.B of Donev et al. 2007: a second-order flex needs one Q̇ with
    Q̇ᵀH(f)Q̇ > 0 for every self-stress f ≥ 0 (LP (18)/(19)).  When t* < 0 the dual Z
    (`dual_point`) has ⟨H_V(f), Z⟩ > 0 for every such f: Z = Σ λ_i u_i u_iᵀ is a
    *mixture* of directions that no stress blocks.  A rank-one Z is such a Q̇ itself; for
    a larger rank the eigenvectors u_i need not be, so directions x = Z^{1/2} g with
    Gaussian g (the randomised rounding of SDP relaxations, a fixed seed) are added.

    Parameters
    ----------
    Z : (n, n) array or None
        The dual point (tr Z = 1, Z ⪰ 0).
    extra : (n, k) array, optional
        Further candidates (e.g. top eigenvectors of H_V), first in the list.
    n_samples : int
        Random directions drawn when the rank of Z (eigenvalues above
        SDP_DUAL_RANK_RTOL·λ_max) exceeds 1.
    seed : int

    Returns
    -------
    X : (n, K) array
        Unit columns.
    kinds : list of str
        Per column: ``"hv_eigvec"``, ``"dual_eigvec"`` or ``"dual_sample"``.
    """
    cols, kinds = [], []
    if extra is not None:
        cols.append(np.asarray(extra, dtype=float))
        kinds += ["hv_eigvec"] * cols[-1].shape[1]
    if Z is not None:
        lam, U = np.linalg.eigh(Z)
        keep = lam > SDP_DUAL_RANK_RTOL * lam[-1]
        lam, U = lam[keep][::-1], U[:, keep][:, ::-1]
        cols.append(U)
        kinds += ["dual_eigvec"] * U.shape[1]
        if U.shape[1] > 1 and n_samples > 0:
            g = np.random.default_rng(seed).standard_normal((U.shape[1], n_samples))
            cols.append((U * np.sqrt(lam)) @ g)
            kinds += ["dual_sample"] * n_samples
    if not cols:
        return np.zeros((0 if Z is None else Z.shape[0], 0)), []
    X = np.hstack(cols)
    return X / np.linalg.norm(X, axis=0), kinds


def stress_curvatures(G: np.ndarray, X: np.ndarray) -> np.ndarray:
    """g[k, j] = X[:, j]ᵀ G_k X[:, j]: the curvature of direction j under stress S[:, k].

    For f = S w, X[:, j]ᵀ H_V(f) X[:, j] = (gᵀ w)_j (the objective of LP (19) on Q̇ = V x).
    """
    return np.einsum("kab,aj,bj->kj", np.asarray(G, dtype=float), X, X)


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
    solver = check_solver(solver, where, problem="sdp")
    if method not in ("auto", "direct", "cutting_plane"):
        msg = f"{where}: method must be 'auto', 'direct' or 'cutting_plane', got {method!r}"
        raise ValueError(msg)
    if block < 1 or max_subspace < block or max_iter < 1:
        msg = (f"{where}: need 1 ≤ block ≤ max_subspace and max_iter ≥ 1, got block={block}, "
               f"max_subspace={max_subspace}, max_iter={max_iter}")
        raise ValueError(msg)
    m, nss = S.shape
    n = G.shape[1]
    options = backend_options(solver, solver_options, problem="sdp")
    t_start = time.perf_counter()

    def finish(status: str, message: str, w: np.ndarray | None, t_upper: float | None,
               meth: str, iters: int = 0, history: tuple = (),
               last: SolverStats | None = None, w0: np.ndarray | None = None,
               eps0: float | None = None, quiet: bool = False,
               dual: np.ndarray | None = None) -> SDPResult:
        # statistics of the last backend solve, wall time of the whole call
        wall = time.perf_counter() - t_start
        stats = (solver_stats(solver if meth != "single" else "numpy", None, wall)
                 if last is None else dataclasses.replace(last, wall_time=wall))
        fields = {"message": message, "t_upper": t_upper, "method": meth, "iterations": iters,
                  "history": history, "solver_stats": stats, "dual": dual_point(dual)}
        if w is None:
            warn_if_inaccurate(status, message, stacklevel=3)
            return SDPResult(status=status, t=None, w=None, f=None, max_eig=None, min_f=None,
                             prestress_stable=False, repaired_theta=0.0, **fields)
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
        if not quiet:
            warn_if_inaccurate(status, message, stacklevel=3)
        fields["message"] = message
        return SDPResult(status=status, t=t, w=w, f=f, max_eig=max_eig, min_f=min_f,
                         prestress_stable=stable, repaired_theta=theta, **fields)

    if n == 0:
        # No floppy modes: nothing to block (first-order jammed when f is strict).
        if nss == 1:
            s0 = float(S[:, 0].sum())
            w = np.array([m / s0]) if s0 != 0.0 else None
        else:
            _, w, _ = _start(S)
        if w is None or (S @ w).min() < -SDP_F_NEG_TOL:
            return finish("infeasible", "no floppy modes, and no proper self-stress", None,
                          None, "single")
        f = S @ w
        return SDPResult(status="optimal", message="no floppy modes: H_V is empty, t = +inf",
                         t=math.inf, w=w, f=f, max_eig=-math.inf, min_f=float(f.min()),
                         prestress_stable=bool(f.min() > 0), t_upper=math.inf, method="single",
                         iterations=0, history=(), repaired_theta=0.0,
                         solver_stats=solver_stats("numpy", None, 0.0))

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
    st0, w0, eps0 = _start(S)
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
        sol = solve_sdp(S, G, solver=solver, options=options)
        status_cv, w, t_solver, mapped = sol.backend_status, sol.w, sol.t, sol.status
        message = f"direct SDP ({solver}, n_floppy={n}): backend status {status_cv!r}"
        if w is None and method == "auto":
            use_direct = False  # fall through to the cutting plane
            fallback_note = message + " (no solution); fell back to the cutting plane; "
        elif w is None:
            return finish("error" if mapped != "infeasible" else mapped, message, None, None,
                          "direct", last=sol.solver_stats)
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
        return finish(status, message, w, t_solver, "direct", last=sol.solver_stats, w0=w0,
                      eps0=eps0, dual=sol.dual)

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
    last = None
    it = 0
    quiet = False
    dual = None  # P Z_p Pᵀ of the small SDP with the best (lowest) bound
    for it in range(1, max_iter + 1):
        Gp = np.einsum("ip,kiq->kpq", P, GP)  # Pᵀ G_k P
        Gp = 0.5 * (Gp + Gp.transpose(0, 2, 1))
        sol = solve_sdp(S, Gp, solver=solver, options=options)
        st, w_new, t_new, last = sol.backend_status, sol.w, sol.t, sol.solver_stats
        if w_new is None or t_new is None:
            message += f"; small SDP failed at iteration {it} (status {st!r})"
            break
        if t_new < t_up and sol.dual is not None:
            dual = P @ sol.dual @ P.T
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
        Q = Q[:, np.abs(np.diag(R)) > SDP_CP_NEW_DIRECTION_TOL]
        if Q.shape[1] == 0:
            message += (f"; subspace stalled at iteration {it} "
                        f"(gap {t_up - best_t:.3g}, solver accuracy)")
            break
        P = np.hstack([P, Q])
        GP = np.concatenate([GP, G @ Q], axis=2)
    else:
        message += f"; no convergence in {max_iter} iterations (gap {t_up - best_t:.3g})"
    return finish(status, message, best_w, t_up, "cutting_plane", it, tuple(history), last,
                  w0=w0, eps0=eps0, quiet=quiet, dual=dual)
