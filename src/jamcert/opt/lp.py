"""The linear programs of Section V of Donev et al. 2007, on the verified-solve layer.

Every program of Section V.A/B/D of Donev, Connelly, Stillinger & Torquato,
Phys. Rev. E 75, 051304 (2007) is a named function here:

=============================  ==========================================
function                       program
=============================  ==========================================
`flex_strict_on_contact`       LP (10) and its dual (11)
`strict_self_stress`           LP (13) (and a first-order flex, by Gordan)
`strictest_combination`        LP (13) in a self-stress basis, f = S w
`flex_strict_on_set`           LP (14) and its dual (15)
`second_order_flex`            LP (18) and its dual (19)
`active_contacts_under_load`   LP (21)
=============================  ==========================================

Inputs are plain matrices: ``A`` is the ``(N_f, M)`` rigidity matrix (rows are
degrees of freedom, columns are contacts, ``Δζ = Aᵀ ΔQ``, ``A f`` is the net
generalized force).  Each function validates its input (bad input raises ValueError
naming the function, the argument and the value), writes its program in the standard
form of `jamcert.opt.solve` with ``A_eq``, ``G`` assembled by vectorised
scipy.sparse operations (no Python loop over contacts, ``A`` is never a cvxpy
Parameter), solves it with `jamcert.opt.solve.solve_lp` (which re-checks the KKT
conditions or the Farkas certificate against these matrices) and then checks its
witness against ``A`` itself.

The result classes, `kkt_report`, `InaccurateSolveWarning` and the tolerances are
re-exported here for the callers of the programs.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from ..errors import InaccurateSolveWarning
from ..tolerances import (
    ACTIVE_RTOL,
    COMPL_RTOL,
    DUAL_RTOL,
    FARKAS_RTOL,
    FLEX_RTOL,
    GAP_RTOL,
    PRIMAL_RTOL,
    STRESS_EPS_TOL,
)
from .checks import inf_norm, kkt_report, strict_flex_check
from .results import (
    JAMCERT_STATUSES,
    BasisStressResult,
    ContactFlexResult,
    KKTReport,
    LoadResult,
    LPResult,
    SecondOrderFlexResult,
    SelfStressResult,
    SetFlexResult,
    SolverStats,
)
from .solve import check_solver, solve_lp, warn_if_inaccurate

__all__ = [
    "JAMCERT_STATUSES",
    "PRIMAL_RTOL",
    "DUAL_RTOL",
    "GAP_RTOL",
    "COMPL_RTOL",
    "FARKAS_RTOL",
    "STRESS_EPS_TOL",
    "FLEX_RTOL",
    "ACTIVE_RTOL",
    "InaccurateSolveWarning",
    "SolverStats",
    "KKTReport",
    "LPResult",
    "ContactFlexResult",
    "SelfStressResult",
    "BasisStressResult",
    "SetFlexResult",
    "SecondOrderFlexResult",
    "LoadResult",
    "kkt_report",
    "as_stress_basis",
    "flex_strict_on_contact",
    "strict_self_stress",
    "strictest_combination",
    "flex_strict_on_set",
    "second_order_flex",
    "active_contacts_under_load",
]


# --------------------------------------------------------------------------
# Input validation (the public boundary)
# --------------------------------------------------------------------------


def _require_finite(arr: np.ndarray, name: str, where: str) -> None:
    if not np.all(np.isfinite(arr)):
        msg = f"{where}: {name} has non-finite entries"
        raise ValueError(msg)


def _as_rigidity(A: Any, where: str) -> sp.csc_matrix:
    if sp.issparse(A):
        # copy: eliminate_zeros() below must not prune the caller's matrix in place
        A = sp.csc_matrix(A, dtype=float, copy=True)
    else:
        arr = np.asarray(A, dtype=float)
        if arr.ndim != 2:
            msg = f"{where}: A must be a 2-D (N_f, M) matrix, got shape {arr.shape}"
            raise ValueError(msg)
        A = sp.csc_matrix(arr)
    if A.shape[0] == 0 or A.shape[1] == 0:
        msg = f"{where}: A must have at least one row and one column, got shape {A.shape}"
        raise ValueError(msg)
    _require_finite(A.data, "A", where)
    A.eliminate_zeros()
    return A


def _as_vector(v: Any, n: int, name: str, where: str) -> np.ndarray:
    arr = np.asarray(v, dtype=float).ravel()
    if arr.shape != (n,):
        msg = f"{where}: {name} must have length {n}, got shape {np.shape(v)}"
        raise ValueError(msg)
    _require_finite(arr, name, where)
    return arr


def _as_box(box: float, where: str) -> float:
    box = float(box)
    if not (np.isfinite(box) and box > 0):
        msg = f"{where}: box must be a positive finite number, got {box!r}"
        raise ValueError(msg)
    return box


def as_stress_basis(S: Any, where: str, *, m: int | None = None) -> np.ndarray:
    """A self-stress basis S as a dense (M, n_ss) float array, or ValueError naming ``where``.

    Parameters
    ----------
    S : (M, n_ss) or (M,) array or sparse matrix
        One stress per column (a vector is one stress).
    where : str
        The public function whose argument this is (for the message).
    m : int, optional
        The number of contacts S must have rows for (any M ≥ 1 when None).

    Returns
    -------
    (M, n_ss) float array
        With n_ss ≥ 1 and finite entries.  Completeness and independence of the
        columns are the caller's to check.
    """
    S = np.asarray(S.toarray() if sp.issparse(S) else S, dtype=float)
    if S.ndim == 1:
        S = S[:, None]
    if m is None and (S.ndim != 2 or S.shape[0] == 0 or S.shape[1] == 0):
        msg = f"{where}: S must be a 2-D (M, n_ss) array with n_ss ≥ 1, got shape {S.shape}"
        raise ValueError(msg)
    if m is not None and (S.ndim != 2 or S.shape[0] != m or S.shape[1] == 0):
        msg = f"{where}: S must have shape ({m}, n_ss) with n_ss ≥ 1, got {S.shape}"
        raise ValueError(msg)
    _require_finite(S, "S", where)
    return S


def _gordan_flex(
    A: sp.csc_matrix, cand: np.ndarray | None, cand_source: str, solver: str,
    solver_options: dict[str, Any] | None,
) -> tuple[np.ndarray | None, str | None, float]:
    """A strict first-order flex (Aᵀq > 0), from a multiplier candidate or LP (14)."""
    if cand is not None:
        for sign in (1.0, -1.0):
            q = sign * cand
            nq = inf_norm(q)
            if nq == 0.0:
                continue
            q = q / nq
            ok, worst = strict_flex_check(A, q)
            if ok:
                return q, cand_source, worst
    res14 = flex_strict_on_set(A, np.ones(A.shape[1], dtype=bool), box=1.0, solver=solver,
                               solver_options=solver_options)
    if res14.found and res14.q is not None:
        q = res14.q / inf_norm(res14.q)
        ok, worst = strict_flex_check(A, q)
        if ok:
            return q, "lp14", worst
    return None, None, -np.inf


# --------------------------------------------------------------------------
# LP (10)/(11)
# --------------------------------------------------------------------------


def flex_strict_on_contact(
    A: Any,
    c: int,
    *,
    box: float = 1.0,
    solver: str = "clarabel",
    solver_options: dict[str, Any] | None = None,
) -> ContactFlexResult:
    """Is there a first-order flex strict on contact ``c``? LP (10)/(11) of Donev et al. 2007.

    Solves LP (10), ``max (A e_c)ᵀ q s.t. Aᵀq ≥ 0``. As written the LP is
    unbounded whenever such a flex exists, and cvxpy returns no ray, so it is
    made bounded by the box ``−box ≤ q ≤ box`` (which does not change the
    answer: the feasible set is a cone). The optimum is then 0 exactly when no
    first-order flex is strict on ``c``, and the multipliers f̃ ≥ 0 of
    ``Aᵀq ≥ 0`` solve the dual LP (11), ``A(f̃ + e_c) = 0``: a self-stress
    ``f̃ + e_c`` strict on ``c``. That certificate is recomputed and checked.

    Parameters
    ----------
    A : (N_f, M) sparse or dense matrix
        Rigidity matrix.
    c : int
        Contact index, 0 ≤ c < M.
    box : float
        Half-width of the box on q.
    solver : {"clarabel", "highs", "osqp", "scs"}
    solver_options : dict, optional
        Passed to cvxpy's ``solve`` (merged over this module's defaults).

    Returns
    -------
    ContactFlexResult
        ``exists`` is True when the optimum exceeds FLEX_RTOL · box · ‖A e_c‖₁
        (the largest value the boxed LP can reach).
    """
    where = "flex_strict_on_contact"
    A = _as_rigidity(A, where)
    solver = check_solver(solver, where)
    box = _as_box(box, where)
    nf, m = A.shape
    if not (isinstance(c, int | np.integer) and 0 <= int(c) < m):
        msg = f"{where}: contact index c must be an integer in [0, {m}), got {c!r}"
        raise ValueError(msg)
    c = int(c)
    a_c = A[:, c].toarray().ravel()
    eye = sp.identity(nf, format="csr")
    G = sp.vstack([-A.T, eye, -eye], format="csr")
    h = np.concatenate([np.zeros(m), np.full(2 * nf, box)])
    lp = solve_lp(-a_c, None, None, G, h, solver=solver, solver_options=solver_options)
    residuals = dict(lp.residuals)
    exists = q = strength = cert = None
    message = lp.message
    status = lp.status
    if lp.x is not None and status in ("optimal", "inaccurate"):
        q = lp.x
        strength = float(a_c @ q)
        scale = box * float(np.abs(a_c).sum())
        residuals["strength"] = strength
        if scale == 0.0:
            message += "; contact column A e_c is zero"
            exists = False if status == "optimal" else None
        elif strength > FLEX_RTOL * scale and lp.kkt is not None and lp.kkt.primal_ok:
            # A feasible point with positive objective proves existence, whatever
            # the optimality residuals say.
            exists = True
        elif status == "optimal":
            exists = False
            f_t = lp.z[:m].copy()
            cert_f = f_t.copy()
            cert_f[c] += 1.0
            r = A @ cert_f
            rel = inf_norm(r) / (1.0 + inf_norm(abs(A) @ np.abs(cert_f)))
            neg = inf_norm(np.maximum(-f_t, 0.0)) / (1.0 + inf_norm(f_t))
            residuals["certificate_equilibrium"] = rel
            residuals["certificate_sign"] = neg
            if rel > DUAL_RTOL or neg > DUAL_RTOL:
                status = "inaccurate"
                exists = None
                message += (f"; dual certificate of LP (11) rejected: equilibrium {rel:.3g}, "
                            f"sign {neg:.3g} vs DUAL_RTOL={DUAL_RTOL:g}")
            else:
                cert = np.maximum(f_t, 0.0)
            q = None
        if exists is not True and q is not None and status != "optimal":
            q = None
    warn_if_inaccurate(status, message)
    return ContactFlexResult(status=status, message=message, exists=exists, q=q, strength=strength,
                             certificate=cert, residuals=residuals, solver_stats=lp.solver_stats,
                             lp=lp)


# --------------------------------------------------------------------------
# LP (14)/(15)
# --------------------------------------------------------------------------


def flex_strict_on_set(
    A: Any,
    mask: Any,
    *,
    box: float = 1.0,
    solver: str = "clarabel",
    solver_options: dict[str, Any] | None = None,
) -> SetFlexResult:
    """First-order flex strict on a set of contacts: LP (14)/(15) of Donev et al. 2007.

    Solves ``max ε s.t. Aᵀq ≥ ε ẽ`` where ẽ is the indicator of ``mask``.
    The LP as written is unbounded whenever the answer is yes, so it is
    normalised by the box ``−box ≤ q ≤ box`` (``box = 1`` by default, the
    normalisation ‖q‖∞ ≤ 1). ε* ≥ 0 always (q = 0); ε* > 0 means q is strict on
    every masked contact (and a first-order flex on the others). The
    multipliers f of ``Aᵀq ≥ εẽ`` are the dual LP (15): ``A f = 0``,
    ``ẽᵀf = 1``, ``f ≥ 0`` when the box is not binding (ε* = 0).

    Parameters
    ----------
    A : (N_f, M) sparse or dense matrix
    mask : (M,) bool array
        The contacts of ẽ (at least one).
    box : float
    solver : {"clarabel", "highs", "osqp", "scs"}
    solver_options : dict, optional

    Returns
    -------
    SetFlexResult
        ``found`` is True when ε* > FLEX_RTOL · box · min_{c ∈ mask} ‖A e_c‖₁.
    """
    where = "flex_strict_on_set"
    A = _as_rigidity(A, where)
    solver = check_solver(solver, where)
    box = _as_box(box, where)
    nf, m = A.shape
    mask_arr = np.asarray(mask)
    if mask_arr.shape != (m,) or mask_arr.dtype != bool:
        msg = f"{where}: mask must be a bool array of length {m}, got {mask_arr.dtype} " \
              f"{mask_arr.shape}"
        raise ValueError(msg)
    if not mask_arr.any():
        msg = f"{where}: mask selects no contact (LP (14) would be unbounded)"
        raise ValueError(msg)
    e_t = mask_arr.astype(float)
    eye = sp.identity(nf, format="csr")
    zc = sp.csr_matrix((nf, 1))
    G = sp.bmat([[-A.T, sp.csr_matrix(e_t[:, None])], [eye, zc], [-eye, zc]], format="csr")
    h = np.concatenate([np.zeros(m), np.full(2 * nf, box)])
    cvec = np.zeros(nf + 1)
    cvec[-1] = -1.0
    lp = solve_lp(cvec, None, None, G, h, solver=solver, solver_options=solver_options)
    residuals = dict(lp.residuals)
    status, message = lp.status, lp.message
    found = eps = q = f = None
    if lp.x is not None and status in ("optimal", "inaccurate"):
        q = lp.x[:nf]
        r = A.T @ q
        eps_achieved = float(np.min(r[mask_arr]))  # ε recomputed from q itself
        eps = float(lp.x[-1])
        colsum = np.asarray(abs(A).sum(axis=0)).ravel()
        scale = box * float(np.min(colsum[mask_arr]))
        residuals["epsilon_recomputed"] = eps_achieved
        unmasked = r[~mask_arr]
        residuals["min_Atq_unmasked"] = float(unmasked.min()) if unmasked.size else 0.0
        if eps_achieved > FLEX_RTOL * scale and lp.kkt is not None and lp.kkt.primal_ok:
            found = True
        elif status == "optimal":
            found = False
        if status == "optimal" and lp.z is not None:
            f = lp.z[:m]
        if found is not True and status != "optimal":
            q = None
    warn_if_inaccurate(status, message)
    return SetFlexResult(status=status, message=message, found=found, epsilon=eps, q=q, f=f,
                         residuals=residuals, solver_stats=lp.solver_stats, lp=lp)


# --------------------------------------------------------------------------
# LP (13)
# --------------------------------------------------------------------------


def _lp13_standard_form(A: sp.csc_matrix | None, S: np.ndarray | None) -> tuple:
    """LP (13), ``max ε s.t. A f = 0, f ≥ ε e, eᵀf = M``, as (c, A_eq, b_eq, G, h).

    Variables (f, ε) with ``A`` (S None), or (w, ε) with f = S w: then ``A f = 0``
    holds by construction and the LP is ``max ε s.t. S w ≥ ε e, eᵀS w = M``.
    """
    if S is None:
        nf, m = A.shape
        n = m + 1
        A_eq = sp.bmat([[A, sp.csc_matrix((nf, 1))],
                        [sp.csr_matrix(np.ones((1, m))), None]], format="csr")
        b_eq = np.concatenate([np.zeros(nf), [float(m)]])
        G = sp.hstack([-sp.identity(m), sp.csr_matrix(np.ones((m, 1)))], format="csr")
    else:
        m, nss = S.shape
        n = nss + 1
        ones = np.ones(m)
        A_eq = sp.csr_matrix(np.concatenate([ones @ S, [0.0]])[None, :])
        b_eq = np.array([float(m)])
        G = sp.csr_matrix(np.hstack([-S, ones[:, None]]))
    cvec = np.zeros(n)
    cvec[-1] = -1.0
    return cvec, A_eq, b_eq, G, np.zeros(m)


def strictest_combination(
    S: Any,
    *,
    solver: str = "clarabel",
    solver_options: dict[str, Any] | None = None,
) -> BasisStressResult:
    """The most strictly positive stress in span(S): LP (13) of Donev et al. 2007 in the basis S.

    Solves ``max ε s.t. S w ≥ ε e, eᵀS w = M`` (LP (13) with f = S w, n_ss + 1
    variables), re-checked like every LP of this module.  ε* > 0 gives a strictly
    positive f = S w (the pre-stress SDP starts there); infeasible means no
    combination has a non-zero sum.  Unlike `strict_self_stress` it needs no rigidity
    matrix: equilibrium is the caller's (S is a basis of null(A)).

    Parameters
    ----------
    S : (M, n_ss) array
        Stresses as columns.
    solver : {"clarabel", "highs", "osqp", "scs"}
    solver_options : dict, optional

    Returns
    -------
    BasisStressResult
        ``epsilon`` = min f recomputed from the returned w (not the LP's ε).
    """
    where = "strictest_combination"
    S = as_stress_basis(S, where)
    solver = check_solver(solver, where)
    m = S.shape[0]
    lp = solve_lp(*_lp13_standard_form(None, S), solver=solver, solver_options=solver_options)
    residuals = dict(lp.residuals)
    eps = w = f = None
    if lp.x is not None and lp.status in ("optimal", "inaccurate"):
        w = lp.x[:-1]
        f = S @ w
        eps = float(f.min())
        residuals["min_f"] = eps
        residuals["sum_f_minus_M"] = float(f.sum() - m)
    warn_if_inaccurate(lp.status, lp.message)
    return BasisStressResult(status=lp.status, message=lp.message, epsilon=eps, w=w, f=f,
                             residuals=residuals, solver_stats=lp.solver_stats, lp=lp)


def strict_self_stress(
    A: Any,
    *,
    S: Any = None,
    solver: str = "clarabel",
    solver_options: dict[str, Any] | None = None,
    find_flex: bool = True,
) -> SelfStressResult:
    """Does a (strict) self-stress exist? LP (13) of Donev et al. 2007.

    Solves ``max ε s.t. A f = 0, f ≥ ε e, eᵀf = M`` and classifies ε*:
    ``"strict"`` (ε* > STRESS_EPS_TOL), ``"non_strict"`` (|ε*| ≤ STRESS_EPS_TOL)
    or ``"none"`` (ε* < −STRESS_EPS_TOL, or LP (13) infeasible: no stress with
    non-zero sum at all).

    ``A f = 0`` has N_f rows but rank ≤ M, so large packings give thousands of
    dependent rows; Clarabel copes (its answer is often ``AlmostSolved`` with an
    excellent primal), HiGHS and OSQP were measured to stall. Passing a basis
    ``S`` of null(A) (computed spectrally by the caller) writes f = S w and
    removes those rows: LP (13) becomes ``max ε s.t. S w ≥ ε e, eᵀS w = M``.
    Residuals are always recomputed with A.

    When no self-stress exists, Gordan's alternative gives a strict first-order
    flex q, Aᵀq > 0: it is read off the multipliers of ``A f = 0`` (optimal
    case: Aᵀy = z − (ε*/M) e > 0) or the Farkas certificate (infeasible case:
    Aᵀy ∝ e), and otherwise (or with ``S``) found by LP (14) over all contacts
    with the box ‖q‖∞ ≤ 1. It is checked per contact against FLEX_RTOL.

    A primal-feasible answer (recomputed) with ε > STRESS_EPS_TOL proves
    ``"strict"`` even when the duality gap was not closed.

    Parameters
    ----------
    A : (N_f, M) sparse or dense matrix
    S : (M, n_ss) array, optional
        Basis of null(A) (columns). Not checked for completeness, only that
        ‖A S‖ is small; f = S w is checked with A.
    solver : {"clarabel", "highs", "osqp", "scs"}
    solver_options : dict, optional
    find_flex : bool
        Look for the strict first-order flex when the answer is ``"none"``.

    Returns
    -------
    SelfStressResult
    """
    where = "strict_self_stress"
    A = _as_rigidity(A, where)
    solver = check_solver(solver, where)
    nf, m = A.shape
    if S is not None:
        S = as_stress_basis(S, where, m=m)
    cvec, A_eq, b_eq, G, h = _lp13_standard_form(A, S)
    lp = solve_lp(cvec, A_eq, b_eq, G, h, solver=solver, solver_options=solver_options)
    residuals = dict(lp.residuals)
    status, message = lp.status, lp.message
    kind = eps = f = w = flex = flex_source = None

    if lp.x is not None and status in ("optimal", "inaccurate"):
        eps = float(lp.x[-1])
        if S is None:
            f = lp.x[:m]
        else:
            w = lp.x[:-1]
            f = S @ w
        rel_af = inf_norm(A @ f) / (1.0 + inf_norm(abs(A) @ np.abs(f)))
        residuals["max_abs_Af"] = inf_norm(A @ f)
        residuals["rel_Af"] = rel_af
        residuals["min_f"] = float(f.min())
        residuals["sum_f_minus_M"] = float(f.sum() - m)
        primal_ok = lp.kkt is not None and lp.kkt.primal_ok and rel_af <= PRIMAL_RTOL
        if S is not None and rel_af > PRIMAL_RTOL:
            message += (f"; f = S w is not in equilibrium: rel ‖Af‖ {rel_af:.3g} > "
                        f"PRIMAL_RTOL={PRIMAL_RTOL:g} (is S a basis of null(A)?)")
            status = "inaccurate"
        if primal_ok and float(f.min()) > STRESS_EPS_TOL:
            kind = "strict"
        elif status == "optimal":
            if eps >= -STRESS_EPS_TOL:
                kind = "non_strict"
            else:
                kind = "none"
        if kind == "strict" and status != "optimal":
            message += "; ε > STRESS_EPS_TOL on a recomputed-feasible f proves 'strict'"
    elif status == "infeasible":
        kind = "none"
        message += "; no stress with non-zero sum (A f = 0, eᵀf = M infeasible)"

    # Undecided, but the backend leaned towards "none": a verified strict flex
    # proves it (Gordan), whatever the LP residuals said.
    maybe_none = kind is None and (
        lp.backend_status.startswith("infeasible")
        or (eps is not None and eps < -STRESS_EPS_TOL))
    if find_flex and (kind == "none" or maybe_none):
        flex, flex_source, worst = _gordan_flex(
            A, lp.y[:nf] if (S is None and lp.y is not None) else None,
            "farkas" if lp.backend_status.startswith("infeasible") else "dual",
            solver, solver_options)
        if flex is None:
            message += "; no strict first-order flex could be verified"
        else:
            residuals["flex_min_ratio"] = worst
            message += f"; strict first-order flex from {flex_source} (verified)"
            if maybe_none:
                kind = "none"
                message += " proves kind 'none'"
    if kind == "none" and status != "infeasible":
        f = None
    warn_if_inaccurate(status, message)
    return SelfStressResult(status=status, message=message, kind=kind, epsilon=eps, f=f, w=w,
                            flex=flex, flex_source=flex_source, residuals=residuals,
                            solver_stats=lp.solver_stats, lp=lp)


# --------------------------------------------------------------------------
# LP (18)/(19)
# --------------------------------------------------------------------------


def second_order_flex(
    A: Any,
    HQ: Any,
    *,
    box: float = 1.0,
    max_box_growth: int = 3,
    solver: str = "clarabel",
    solver_options: dict[str, Any] | None = None,
) -> SecondOrderFlexResult:
    """Extend a floppy mode q̇ to a strict second-order flex: LP (18)/(19) of Donev et al. 2007.

    Solves ``max ε s.t. Aᵀq̈ ≥ ε e − HQ`` with the box ``−box ≤ q̈ ≤ box``,
    where ``HQ_c = q̇ᵀ H_c q̇`` is computed by the caller for a null first-order
    flex q̇ (Aᵀq̇ = 0). Its dual (19) is ``min HQᵀf s.t. A f = 0, eᵀf = 1,
    f ≥ 0``, so without the box ε* = min over self-stresses of q̇ᵀH(f)q̇. The
    box can only lower ε*; when the box multipliers are non-zero and ε* is
    not positive the box is grown ×10 (at most ``max_box_growth`` times).

    Parameters
    ----------
    A : (N_f, M) sparse or dense matrix
    HQ : (M,) float array
    box : float
        Initial half-width of the box on q̈.
    max_box_growth : int
    solver : {"clarabel", "highs", "osqp", "scs"}
    solver_options : dict, optional

    Returns
    -------
    SecondOrderFlexResult
        ``found`` when ε* > FLEX_RTOL · (‖HQ‖∞ + box · max_c ‖A e_c‖₁) and the
        recomputed min(Aᵀq̈ + HQ) is that positive too.
    """
    where = "second_order_flex"
    A = _as_rigidity(A, where)
    solver = check_solver(solver, where)
    box = _as_box(box, where)
    nf, m = A.shape
    HQ = _as_vector(HQ, m, "HQ", where)
    eye = sp.identity(nf, format="csr")
    zc = sp.csr_matrix((nf, 1))
    G = sp.bmat([[-A.T, sp.csr_matrix(np.ones((m, 1)))], [eye, zc], [-eye, zc]], format="csr")
    cvec = np.zeros(nf + 1)
    cvec[-1] = -1.0
    colmax = float(np.asarray(abs(A).sum(axis=0)).max())
    for attempt in range(max_box_growth + 1):
        h = np.concatenate([HQ, np.full(2 * nf, box)])
        lp = solve_lp(cvec, None, None, G, h, solver=solver, solver_options=solver_options)
        residuals = dict(lp.residuals)
        status, message = lp.status, lp.message
        found = eps = qdd = f = binding = None
        if lp.x is not None and status in ("optimal", "inaccurate"):
            qdd = lp.x[:nf]
            eps = float(lp.x[-1])
            achieved = float(np.min(A.T @ qdd + HQ))
            residuals["epsilon_recomputed"] = achieved
            scale = inf_norm(HQ) + box * colmax
            if achieved > FLEX_RTOL * scale and lp.kkt is not None and lp.kkt.primal_ok:
                found = True
            elif status == "optimal":
                found = False
            if lp.z is not None:
                f = lp.z[:m]
                box_mass = box * float(np.abs(lp.z[m:]).sum())
                residuals["box_multiplier_mass"] = box_mass
                binding = box_mass > GAP_RTOL * (1.0 + abs(eps))
            if found is not True and status != "optimal":
                qdd = None
        if found is True or not binding or attempt == max_box_growth:
            break
        box *= 10.0
    if binding and found is not True:
        message += f"; box {box:g} still binding, ε* may be underestimated"
    warn_if_inaccurate(status, message)
    return SecondOrderFlexResult(status=status, message=message, found=found, epsilon=eps,
                                 qdd=qdd, f=f, box=box, box_binding=binding,
                                 residuals=residuals, solver_stats=lp.solver_stats, lp=lp)


# --------------------------------------------------------------------------
# LP (21)
# --------------------------------------------------------------------------


def active_contacts_under_load(
    A: Any,
    B: Any,
    *,
    solver: str = "clarabel",
    solver_options: dict[str, Any] | None = None,
) -> LoadResult:
    """Contact forces resisting an applied load: LP (21) of Donev et al. 2007.

    Solves ``min eᵀf s.t. A f = −B, f ≥ 0`` (virtual work, equilibrium,
    repulsion only). At a vertex solution (HiGHS' simplex) at most rank(A)
    forces are positive; an interior-point solver (Clarabel) returns a point
    in the relative interior of the optimal face, so in degenerate cases its
    active set is the union over optimal vertices. When the load cannot be
    resisted the status is ``"infeasible"`` and ``certificate`` is a
    first-order flex q (Aᵀq ≥ 0) with Bᵀq = 1 > 0, from the verified Farkas
    certificate.

    Parameters
    ----------
    A : (N_f, M) sparse or dense matrix
    B : (N_f,) float array
        Applied generalized force.
    solver : {"clarabel", "highs", "osqp", "scs"}
    solver_options : dict, optional

    Returns
    -------
    LoadResult
    """
    where = "active_contacts_under_load"
    A = _as_rigidity(A, where)
    solver = check_solver(solver, where)
    nf, m = A.shape
    B = _as_vector(B, nf, "B", where)
    G = -sp.identity(m, format="csr")
    lp = solve_lp(np.ones(m), sp.csr_matrix(A), -B, G, np.zeros(m), solver=solver,
                   solver_options=solver_options)
    residuals = dict(lp.residuals)
    status, message = lp.status, lp.message
    f = active = objective = cert = None
    if lp.x is not None and status in ("optimal", "inaccurate"):
        f = lp.x
        objective = float(f.sum())
        fmax = float(f.max()) if f.size else 0.0
        active = f > ACTIVE_RTOL * fmax if fmax > 0 else np.zeros(m, dtype=bool)
        residuals["rel_equilibrium"] = inf_norm(A @ f + B) / (
            1.0 + max(inf_norm(abs(A) @ np.abs(f)), inf_norm(B)))
        residuals["min_f"] = float(f.min())
    elif status == "infeasible" and lp.y is not None:
        q = lp.y.copy()
        work = float(B @ q)
        if work > 0:
            q = q / work
            r = A.T @ q
            viol = inf_norm(np.maximum(-r, 0.0)) / (1.0 + inf_norm(abs(A).T @ np.abs(q)))
            residuals["certificate_flex_violation"] = viol
            if viol <= FARKAS_RTOL:
                cert = q
        if cert is None:
            status = "inaccurate"
            message += "; load-work certificate (Aᵀq ≥ 0, Bᵀq > 0) did not check"
    warn_if_inaccurate(status, message)
    return LoadResult(status=status, message=message, f=f, active=active, objective=objective,
                      certificate=cert, residuals=residuals, solver_stats=lp.solver_stats, lp=lp)

