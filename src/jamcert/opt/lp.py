"""The linear programs of Section V of Donev et al. 2007, in cvxpy.

Every program of Section V.A/B/D of Donev, Connelly, Stillinger & Torquato,
Phys. Rev. E 75, 051304 (2007) is a named function here:

=============================  ==========================================
function                       program
=============================  ==========================================
`flex_strict_on_contact`       LP (10) and its dual (11)
`strict_self_stress`           LP (13) (and a first-order flex, by Gordan)
`flex_strict_on_set`           LP (14) and its dual (15)
`second_order_flex`            LP (18) and its dual (19)
`active_contacts_under_load`   LP (21)
=============================  ==========================================

Inputs are plain matrices: ``A`` is the ``(N_f, M)`` rigidity matrix (rows are
degrees of freedom, columns are contacts, ``Δζ = Aᵀ ΔQ``, ``A f`` is the net
generalized force).

Every program is written once in the standard form

    minimize cᵀx  subject to  A_eq x = b_eq  (multiplier y),
                              G x ≤ h        (multiplier z ≥ 0),

with ``A_eq``, ``G`` sparse and assembled with vectorised scipy.sparse operations
(no Python loop over contacts, ``A`` is never a cvxpy Parameter). cvxpy's
multipliers satisfy ``c + A_eqᵀ y + Gᵀ z = 0`` at an optimum, and a Farkas
certificate of infeasibility satisfies ``A_eqᵀ y + Gᵀ z = 0``,
``b_eqᵀ y + hᵀ z < 0``, ``z ≥ 0`` (checked on these machines for Clarabel,
HiGHS, OSQP and SCS through cvxpy 1.9).

Nothing the backend says is trusted: the KKT residuals are recomputed in numpy
from the original sparse matrices (`kkt_report`), an "optimal" answer whose
residuals exceed the named tolerances becomes ``"inaccurate"`` with a message
naming the tolerance (as scipy's ``linprog`` does in ``_check_result``), and an
infeasibility claim is kept only when its Farkas certificate checks.
Conversely a backend's ``optimal_inaccurate`` (Clarabel's ``AlmostSolved``) is
accepted as ``"optimal"`` when every recomputed KKT residual is within
tolerance; the message says so and ``backend_status`` keeps the raw status.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass
from typing import Any

import cvxpy as cp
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
    "SetFlexResult",
    "SecondOrderFlexResult",
    "LoadResult",
    "kkt_report",
    "flex_strict_on_contact",
    "strict_self_stress",
    "flex_strict_on_set",
    "second_order_flex",
    "active_contacts_under_load",
]

# --------------------------------------------------------------------------
# Tolerances (all relative: each residual is divided by 1 + the size of the
# terms that make it up, see `kkt_report`).
# --------------------------------------------------------------------------

#: The statuses every result of this module carries.
JAMCERT_STATUSES = ("optimal", "infeasible", "unbounded", "inaccurate", "error")

# --------------------------------------------------------------------------
# Backends: one cvxpy name, default options and status table per backend.
# cvxpy already maps each backend's native statuses onto its own strings
# (e.g. Clarabel ``AlmostSolved`` → ``optimal_inaccurate``); each table maps
# those onto jamcert's statuses, with "error" as the default of the lookup.
# --------------------------------------------------------------------------

_CVXPY_NAME = {
    "clarabel": "CLARABEL",
    "highs": "HIGHS",
    "osqp": "OSQP",
    "scs": "SCS",
}

_DEFAULT_OPTIONS: dict[str, dict[str, Any]] = {
    "clarabel": {},
    # HiGHS: options must go inside highs_options={...} (cvxpy 1.9).
    "highs": {"highs_options": {"primal_feasibility_tolerance": 1e-9,
                                "dual_feasibility_tolerance": 1e-9}},
    # cvxpy silently sets OSQP to eps 1e-5; tighten and polish.
    "osqp": {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 400_000, "polishing": True},
    "scs": {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
}

_STATUS_TABLE: dict[str, dict[str, str]] = {
    "clarabel": {
        "optimal": "optimal",
        "optimal_inaccurate": "inaccurate",  # AlmostSolved, InsufficientProgress
        "infeasible": "infeasible",
        "infeasible_inaccurate": "inaccurate",  # AlmostPrimalInfeasible
        "unbounded": "unbounded",
        "unbounded_inaccurate": "inaccurate",
        "user_limit": "inaccurate",  # MaxIterations / MaxTime
        "solver_error": "error",
    },
    "highs": {
        "optimal": "optimal",
        "optimal_inaccurate": "inaccurate",
        "infeasible": "infeasible",
        "unbounded": "unbounded",
        "infeasible_or_unbounded": "error",
        "user_limit": "inaccurate",
        "solver_error": "error",
    },
    "osqp": {
        "optimal": "optimal",
        "optimal_inaccurate": "inaccurate",
        "infeasible": "infeasible",
        "infeasible_inaccurate": "inaccurate",
        "unbounded": "unbounded",
        "unbounded_inaccurate": "inaccurate",
        "user_limit": "inaccurate",
        "solver_error": "error",
    },
    "scs": {
        "optimal": "optimal",
        "optimal_inaccurate": "inaccurate",
        "infeasible": "infeasible",
        "infeasible_inaccurate": "inaccurate",
        "unbounded": "unbounded",
        "unbounded_inaccurate": "inaccurate",
        "user_limit": "inaccurate",
        "solver_error": "error",
    },
}



# --------------------------------------------------------------------------
# Result types
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class SolverStats:
    """What the backend and cvxpy report about a solve (as cvxpy's ``SolverStats``).

    ``wall_time`` is measured here around ``Problem.solve`` (compilation included).
    """

    solver_name: str
    solve_time: float | None
    setup_time: float | None
    num_iters: int | None
    compile_time: float | None
    wall_time: float


@dataclass(frozen=True)
class KKTReport:
    """KKT residuals of ``min cᵀx s.t. A_eq x = b_eq, G x ≤ h``, recomputed in numpy.

    All residuals are relative (see `kkt_report`); ``failures`` names every
    tolerance that is exceeded, ``ok`` is ``not failures``.
    """

    primal_eq: float
    primal_ineq: float
    dual_residual: float
    dual_sign: float
    complementarity: float
    gap: float
    primal_objective: float
    dual_objective: float
    failures: tuple[str, ...]

    @property
    def ok(self) -> bool:
        return not self.failures

    @property
    def primal_ok(self) -> bool:
        return self.primal_eq <= PRIMAL_RTOL and self.primal_ineq <= PRIMAL_RTOL

    def as_dict(self) -> dict[str, float]:
        return {
            "primal_eq": self.primal_eq,
            "primal_ineq": self.primal_ineq,
            "dual_residual": self.dual_residual,
            "dual_sign": self.dual_sign,
            "complementarity": self.complementarity,
            "gap": self.gap,
        }


@dataclass(frozen=True)
class LPResult:
    """A solved standard-form LP, checked against its own matrices.

    Attributes
    ----------
    status : one of `JAMCERT_STATUSES`
    message : str
        Human-readable account, naming any tolerance that failed.
    x : (n,) float array or None
        Primal solution (or None when the backend gave none).
    y, z : float arrays or None
        Multipliers of ``A_eq x = b_eq`` and ``G x ≤ h``; when ``status ==
        "infeasible"`` they are the (verified) Farkas certificate.
    objective : float or None
        ``cᵀx`` of the standard (minimisation) form.
    kkt : KKTReport or None
    residuals : dict
        KKT residuals, or the Farkas-certificate residuals when infeasible.
    solver_stats : SolverStats
    backend_status : str
        cvxpy's status string, unmapped.
    """

    status: str
    message: str
    x: np.ndarray | None
    y: np.ndarray | None
    z: np.ndarray | None
    objective: float | None
    kkt: KKTReport | None
    residuals: dict[str, float]
    solver_stats: SolverStats
    backend_status: str


@dataclass(frozen=True)
class ContactFlexResult:
    """Result of LP (10)/(11) (`flex_strict_on_contact`).

    Attributes
    ----------
    status, message : as in `LPResult`.
    exists : bool or None
        True: a first-order flex strict on ``contact`` exists (``q``). False: none
        exists, and ``certificate`` is f̃ ≥ 0 with A(f̃ + e_c) = 0. None: undecided.
    q : (N_f,) array or None
        The flex (boxed: ‖q‖∞ ≤ box), when ``exists``.
    strength : float or None
        The LP objective (A e_c)ᵀ q = ζ̇_c.
    certificate : (M,) array or None
        f̃ of the dual LP (11), when ``exists is False``.
    residuals : dict
    lp : LPResult
    """

    status: str
    message: str
    exists: bool | None
    q: np.ndarray | None
    strength: float | None
    certificate: np.ndarray | None
    residuals: dict[str, float]
    lp: LPResult


@dataclass(frozen=True)
class SelfStressResult:
    """Result of LP (13) (`strict_self_stress`).

    Attributes
    ----------
    status, message : as in `LPResult`.
    kind : {"strict", "non_strict", "none"} or None
        None when the solve left it undecided.
    epsilon : float or None
        ε* = min_c f_c at the optimum (mean force 1).
    f : (M,) array or None
        The self-stress, eᵀf = M (None when LP (13) is infeasible).
    w : (n_ss,) array or None
        Coefficients f = S w when a basis S was passed.
    flex : (N_f,) array or None
        When ``kind == "none"``: a strict first-order flex q, Aᵀq > 0, checked
        per contact against `FLEX_RTOL` (Gordan's alternative), ‖q‖∞ = 1.
    flex_source : {"dual", "farkas", "lp14"} or None
        Where ``flex`` came from.
    residuals : dict
    lp : LPResult
    """

    status: str
    message: str
    kind: str | None
    epsilon: float | None
    f: np.ndarray | None
    w: np.ndarray | None
    flex: np.ndarray | None
    flex_source: str | None
    residuals: dict[str, float]
    lp: LPResult


@dataclass(frozen=True)
class SetFlexResult:
    """Result of LP (14)/(15) (`flex_strict_on_set`).

    Attributes
    ----------
    status, message : as in `LPResult`.
    found : bool or None
        True when ε* > 0 beyond tolerance: ``q`` is a first-order flex strict on
        every contact of the mask.
    epsilon : float or None
        ε* of the boxed LP (14).
    q : (N_f,) array or None
    f : (M,) array or None
        The dual f of LP (15) (multipliers of Aᵀq ≥ εẽ), ẽᵀf = 1.
    residuals : dict
    lp : LPResult
    """

    status: str
    message: str
    found: bool | None
    epsilon: float | None
    q: np.ndarray | None
    f: np.ndarray | None
    residuals: dict[str, float]
    lp: LPResult


@dataclass(frozen=True)
class SecondOrderFlexResult:
    """Result of LP (18)/(19) (`second_order_flex`).

    Attributes
    ----------
    status, message : as in `LPResult`.
    found : bool or None
        True when ε* > 0 beyond tolerance: (q̇, ``qdd``) is a strict second-order
        flex, Aᵀq̈ + HQ > 0.
    epsilon : float or None
    qdd : (N_f,) array or None
        The acceleration q̈, ‖q̈‖∞ ≤ ``box``.
    f : (M,) array or None
        Dual f of LP (19); a self-stress with eᵀf = 1 when the box is not binding.
    box : float
        The box finally used.
    box_binding : bool or None
        True when the box multipliers are non-zero (ε* may then be below the
        unboxed LP (18) value).
    residuals : dict
    lp : LPResult
    """

    status: str
    message: str
    found: bool | None
    epsilon: float | None
    qdd: np.ndarray | None
    f: np.ndarray | None
    box: float
    box_binding: bool | None
    residuals: dict[str, float]
    lp: LPResult


@dataclass(frozen=True)
class LoadResult:
    """Result of LP (21) (`active_contacts_under_load`).

    Attributes
    ----------
    status, message : as in `LPResult`; ``"infeasible"`` when the load cannot be
        resisted by repulsive forces.
    f : (M,) array or None
        Contact forces, A f = −B, f ≥ 0.
    active : (M,) bool array or None
        f_c > ACTIVE_RTOL · max(f).
    objective : float or None
        eᵀf.
    certificate : (N_f,) array or None
        When infeasible: a first-order flex q (Aᵀq ≥ 0) on which the load does
        positive work, Bᵀq > 0 (Farkas), normalised to Bᵀq = 1.
    residuals : dict
    lp : LPResult
    """

    status: str
    message: str
    f: np.ndarray | None
    active: np.ndarray | None
    objective: float | None
    certificate: np.ndarray | None
    residuals: dict[str, float]
    lp: LPResult


# --------------------------------------------------------------------------
# KKT residuals
# --------------------------------------------------------------------------


def _inf(v: np.ndarray | float) -> float:
    v = np.asarray(v, dtype=float)
    return float(np.max(np.abs(v))) if v.size else 0.0


def _empty_csr(n: int) -> sp.csr_matrix:
    return sp.csr_matrix((0, n))


def kkt_report(
    c: np.ndarray,
    A_eq: sp.spmatrix | None,
    b_eq: np.ndarray | None,
    G: sp.spmatrix | None,
    h: np.ndarray | None,
    x: np.ndarray,
    y: np.ndarray | None,
    z: np.ndarray | None,
) -> KKTReport:
    """KKT residuals of ``min cᵀx s.t. A_eq x = b_eq (y), G x ≤ h (z ≥ 0)``.

    Every residual is relative, divided by one plus the size of the terms it
    is made of, so that it is comparable with the tolerances `PRIMAL_RTOL`,
    `DUAL_RTOL`, `COMPL_RTOL` and `GAP_RTOL`:

    - ``primal_eq = ‖A_eq x − b_eq‖∞ / (1 + max(‖|A_eq||x|‖∞, ‖b_eq‖∞))``
    - ``primal_ineq = max(G x − h)₊ / (1 + max(‖|G||x|‖∞, ‖h‖∞))``
    - ``dual_residual = ‖c + A_eqᵀy + Gᵀz‖∞ / (1 + max(‖c‖∞, ‖|A_eq|ᵀ|y|‖∞, ‖|G|ᵀ|z|‖∞))``
    - ``dual_sign = max(−z)₊ / (1 + ‖z‖∞)``
    - ``complementarity = max_i |z_i (h − Gx)_i| / (1 + |p| + |d|)``
    - ``gap = |p − d| / (1 + |p| + |d|)`` with p = cᵀx, d = −b_eqᵀy − hᵀz.

    Parameters
    ----------
    c : (n,) float array
    A_eq : (m_eq, n) sparse matrix or None
    b_eq : (m_eq,) float array or None
    G : (m_in, n) sparse matrix or None
    h : (m_in,) float array or None
    x : (n,) float array
    y : (m_eq,) float array or None
        Missing multipliers are taken as zeros, which shows up in the residuals.
    z : (m_in,) float array or None

    Returns
    -------
    KKTReport
    """
    c = np.asarray(c, dtype=float)
    n = c.size
    x = np.asarray(x, dtype=float)
    A_eq = _empty_csr(n) if A_eq is None else sp.csr_matrix(A_eq)
    G = _empty_csr(n) if G is None else sp.csr_matrix(G)
    b_eq = np.zeros(A_eq.shape[0]) if b_eq is None else np.asarray(b_eq, dtype=float)
    h = np.zeros(G.shape[0]) if h is None else np.asarray(h, dtype=float)
    y = np.zeros(A_eq.shape[0]) if y is None else np.asarray(y, dtype=float)
    z = np.zeros(G.shape[0]) if z is None else np.asarray(z, dtype=float)
    absA, absG = abs(A_eq), abs(G)
    ax = np.abs(x)

    r_eq = A_eq @ x - b_eq
    primal_eq = _inf(r_eq) / (1.0 + max(_inf(absA @ ax), _inf(b_eq)))
    slack = h - G @ x
    viol = np.maximum(-slack, 0.0)
    primal_ineq = _inf(viol) / (1.0 + max(_inf(absG @ ax), _inf(h)))
    r_d = c + A_eq.T @ y + G.T @ z
    dual_residual = _inf(r_d) / (
        1.0 + max(_inf(c), _inf(absA.T @ np.abs(y)), _inf(absG.T @ np.abs(z)))
    )
    dual_sign = _inf(np.maximum(-z, 0.0)) / (1.0 + _inf(z))
    p = float(c @ x)
    d = float(-(b_eq @ y) - (h @ z))
    scale = 1.0 + abs(p) + abs(d)
    complementarity = _inf(z * slack) / scale
    gap = abs(p - d) / scale
    failures = []
    for name, val, tol, tname in (
        ("primal_eq", primal_eq, PRIMAL_RTOL, "PRIMAL_RTOL"),
        ("primal_ineq", primal_ineq, PRIMAL_RTOL, "PRIMAL_RTOL"),
        ("dual_residual", dual_residual, DUAL_RTOL, "DUAL_RTOL"),
        ("dual_sign", dual_sign, DUAL_RTOL, "DUAL_RTOL"),
        ("complementarity", complementarity, COMPL_RTOL, "COMPL_RTOL"),
        ("gap", gap, GAP_RTOL, "GAP_RTOL"),
    ):
        if not np.isfinite(val) or val > tol:
            failures.append(f"{name} {val:.3g} > {tname}={tol:g}")
    return KKTReport(
        primal_eq, primal_ineq, dual_residual, dual_sign, complementarity, gap, p, d,
        tuple(failures),
    )


def _farkas_residuals(
    A_eq: sp.csr_matrix, b_eq: np.ndarray, G: sp.csr_matrix, h: np.ndarray,
    y: np.ndarray, z: np.ndarray,
) -> tuple[dict[str, float], list[str], np.ndarray, np.ndarray]:
    """Check a Farkas certificate A_eqᵀy + Gᵀz = 0, b_eqᵀy + hᵀz < 0, z ≥ 0.

    Returns residuals, failures, and (y, z) normalised to b_eqᵀy + hᵀz = −1.
    """
    val = float(b_eq @ y + h @ z)
    failures = []
    if not np.isfinite(val) or val >= 0.0:
        failures.append(f"certificate value b'y + h'z = {val:.3g} is not negative")
        return {"farkas_value": val}, failures, y, z
    y, z = y / -val, z / -val
    r = A_eq.T @ y + G.T @ z
    scale = 1.0 + max(_inf(abs(A_eq).T @ np.abs(y)), _inf(abs(G).T @ np.abs(z)))
    stat = _inf(r) / scale
    sign = _inf(np.maximum(-z, 0.0)) / (1.0 + _inf(z))
    if stat > FARKAS_RTOL:
        failures.append(f"farkas_stationarity {stat:.3g} > FARKAS_RTOL={FARKAS_RTOL:g}")
    if sign > FARKAS_RTOL:
        failures.append(f"farkas_sign {sign:.3g} > FARKAS_RTOL={FARKAS_RTOL:g}")
    return {"farkas_value": val, "farkas_stationarity": stat, "farkas_sign": sign}, failures, y, z


# --------------------------------------------------------------------------
# The generic solve
# --------------------------------------------------------------------------


def _check_solver(solver: str, where: str) -> str:
    key = str(solver).lower()
    if key not in _CVXPY_NAME:
        msg = f"{where}: solver must be one of {sorted(_CVXPY_NAME)}, got {solver!r}"
        raise ValueError(msg)
    return key


def _options(solver: str, user: dict[str, Any] | None) -> dict[str, Any]:
    opts = {k: (dict(v) if isinstance(v, dict) else v)
            for k, v in _DEFAULT_OPTIONS[solver].items()}
    for k, v in (user or {}).items():
        if k == "highs_options" and isinstance(v, dict):
            opts.setdefault("highs_options", {}).update(v)
        else:
            opts[k] = v
    return opts


#: Clarabel retry: on a solver error, solve once more with a larger static
#: regularisation. Measured: LP (13) in the S form
#: (max ε s.t. S w ≥ εe) with a dense orthonormal S fails at iteration 1
#: (NumericalError) with Clarabel's default 1e-8 and solves with 1e-7.
_CLARABEL_RETRY = {"static_regularization_constant": 1e-7}


def _solve_lp(
    c: np.ndarray,
    A_eq: sp.csr_matrix | None,
    b_eq: np.ndarray | None,
    G: sp.csr_matrix | None,
    h: np.ndarray | None,
    *,
    solver: str,
    solver_options: dict[str, Any] | None,
    verbose: bool = False,
) -> LPResult:
    """Solve ``min cᵀx s.t. A_eq x = b_eq, G x ≤ h`` and check the answer (retrying Clarabel)."""
    res = _solve_lp_once(c, A_eq, b_eq, G, h, solver=solver, solver_options=solver_options,
                         verbose=verbose)
    user = solver_options or {}
    # Only a hard failure is retried: an "inaccurate" answer of a large LP would
    # double the time (51 s for LP (13) at N_f = 6e4) for no measured gain.
    if (solver == "clarabel" and res.status == "error"
            and not any(k in user for k in _CLARABEL_RETRY)):
        retry = _solve_lp_once(c, A_eq, b_eq, G, h, solver=solver,
                               solver_options={**user, **_CLARABEL_RETRY}, verbose=verbose)
        if retry.status != "error":
            note = (f"; retried with {_CLARABEL_RETRY} after: {res.message}")
            return LPResult(retry.status, retry.message + note, retry.x, retry.y, retry.z,
                            retry.objective, retry.kkt, retry.residuals, retry.solver_stats,
                            retry.backend_status)
    return res


def _solve_lp_once(
    c: np.ndarray,
    A_eq: sp.csr_matrix | None,
    b_eq: np.ndarray | None,
    G: sp.csr_matrix | None,
    h: np.ndarray | None,
    *,
    solver: str,
    solver_options: dict[str, Any] | None,
    verbose: bool = False,
) -> LPResult:
    """Solve ``min cᵀx s.t. A_eq x = b_eq, G x ≤ h`` with cvxpy and check the answer."""
    n = c.size
    A_eq = _empty_csr(n) if A_eq is None else sp.csr_matrix(A_eq)
    G = _empty_csr(n) if G is None else sp.csr_matrix(G)
    b_eq = np.zeros(A_eq.shape[0]) if b_eq is None else np.asarray(b_eq, float)
    h = np.zeros(G.shape[0]) if h is None else np.asarray(h, float)

    x = cp.Variable(n)
    cons = []
    ce = ci = None
    if A_eq.shape[0]:
        ce = A_eq @ x == b_eq
        cons.append(ce)
    if G.shape[0]:
        ci = G @ x <= h
        cons.append(ci)
    prob = cp.Problem(cp.Minimize(c @ x), cons)
    opts = _options(solver, solver_options)
    t0 = time.perf_counter()
    backend_msg = ""
    try:
        prob.solve(solver=_CVXPY_NAME[solver], verbose=verbose, **opts)
        backend_status = str(prob.status)
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        backend_status = "solver_error"
        backend_msg = f"{type(exc).__name__}: {exc}"
    wall = time.perf_counter() - t0
    st = getattr(prob, "_solver_stats", None)
    stats = SolverStats(
        solver_name=solver,
        solve_time=getattr(st, "solve_time", None),
        setup_time=getattr(st, "setup_time", None),
        num_iters=getattr(st, "num_iters", None),
        compile_time=getattr(prob, "compilation_time", None),
        wall_time=wall,
    )
    mapped = _STATUS_TABLE[solver].get(backend_status, "error")

    def val(obj: Any) -> np.ndarray | None:
        v = None if obj is None else obj.value if obj is x else obj.dual_value
        if v is None:
            return None
        v = np.asarray(v, dtype=float).ravel()
        return v if np.all(np.isfinite(v)) else None

    xv = val(x)
    yv = val(ce) if ce is not None else np.zeros(0)
    zv = val(ci) if ci is not None else np.zeros(0)
    residuals: dict[str, float] = {}
    kkt = None
    objective = None if xv is None else float(c @ xv)
    head = f"{solver}: backend status {backend_status!r}"
    if backend_msg:
        head += f" ({backend_msg})"

    if mapped in ("optimal", "inaccurate") and xv is not None:
        kkt = kkt_report(c, A_eq, b_eq, G, h, xv, yv, zv)
        residuals = kkt.as_dict()
        if yv is None or zv is None:
            status = "inaccurate"
            message = f"{head}; no multipliers returned, optimality not verified"
        elif kkt.ok:
            status = "optimal"
            message = head + "; recomputed KKT residuals within tolerances"
            if mapped == "inaccurate":
                message += " (backend's inaccurate answer accepted)"
        else:
            status = "inaccurate"
            message = head + "; recomputed " + "; ".join(kkt.failures)
    elif mapped == "infeasible":
        if yv is None or zv is None:
            status = "inaccurate"
            message = f"{head}; no Farkas certificate returned, infeasibility not verified"
        else:
            residuals, failures, yv, zv = _farkas_residuals(A_eq, b_eq, G, h, yv, zv)
            if failures:
                status = "inaccurate"
                message = head + "; Farkas certificate rejected: " + "; ".join(failures)
            else:
                status = "infeasible"
                message = head + "; Farkas certificate verified"
        xv = None
        objective = None
    elif mapped == "unbounded":
        status = "unbounded"
        message = head + "; no ray returned by cvxpy, not verified"
    else:
        status = "error" if mapped == "error" else "inaccurate"
        message = head + "; no usable answer"
    return LPResult(status, message, xv, yv, zv, objective, kkt, residuals, stats,
                    backend_status)


def _warn_if_bad(status: str, message: str) -> None:
    if status in ("inaccurate", "error"):
        warnings.warn(message, InaccurateSolveWarning, stacklevel=3)


# --------------------------------------------------------------------------
# Input validation (the public boundary)
# --------------------------------------------------------------------------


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
    if not np.all(np.isfinite(A.data)):
        msg = f"{where}: A has non-finite entries"
        raise ValueError(msg)
    A.eliminate_zeros()
    return A


def _as_vector(v: Any, n: int, name: str, where: str) -> np.ndarray:
    arr = np.asarray(v, dtype=float).ravel()
    if arr.shape != (n,):
        msg = f"{where}: {name} must have length {n}, got shape {np.shape(v)}"
        raise ValueError(msg)
    if not np.all(np.isfinite(arr)):
        msg = f"{where}: {name} has non-finite entries"
        raise ValueError(msg)
    return arr


def _as_box(box: float, where: str) -> float:
    box = float(box)
    if not (np.isfinite(box) and box > 0):
        msg = f"{where}: box must be a positive finite number, got {box!r}"
        raise ValueError(msg)
    return box


def _strict_flex_check(A: sp.csc_matrix, q: np.ndarray) -> tuple[bool, float]:
    """Is Aᵀq > FLEX_RTOL · |A|ᵀ|q| on every contact? Returns (ok, worst ratio)."""
    r = A.T @ q
    s = abs(A).T @ np.abs(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s > 0, r / s, -np.inf)
    worst = float(np.min(ratio)) if ratio.size else -np.inf
    return worst > FLEX_RTOL, worst


def _gordan_flex(
    A: sp.csc_matrix, cand: np.ndarray | None, cand_source: str, solver: str,
    solver_options: dict[str, Any] | None,
) -> tuple[np.ndarray | None, str | None, float]:
    """A strict first-order flex (Aᵀq > 0), from a multiplier candidate or LP (14)."""
    if cand is not None:
        for sign in (1.0, -1.0):
            q = sign * cand
            nq = _inf(q)
            if nq == 0.0:
                continue
            q = q / nq
            ok, worst = _strict_flex_check(A, q)
            if ok:
                return q, cand_source, worst
    res14 = flex_strict_on_set(A, np.ones(A.shape[1], dtype=bool), box=1.0, solver=solver,
                               solver_options=solver_options)
    if res14.found and res14.q is not None:
        q = res14.q / _inf(res14.q)
        ok, worst = _strict_flex_check(A, q)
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
    solver = _check_solver(solver, where)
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
    lp = _solve_lp(-a_c, None, None, G, h, solver=solver, solver_options=solver_options)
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
            rel = _inf(r) / (1.0 + _inf(abs(A) @ np.abs(cert_f)))
            neg = _inf(np.maximum(-f_t, 0.0)) / (1.0 + _inf(f_t))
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
    _warn_if_bad(status, message)
    return ContactFlexResult(status, message, exists, q, strength, cert, residuals, lp)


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
    solver = _check_solver(solver, where)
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
    lp = _solve_lp(cvec, None, None, G, h, solver=solver, solver_options=solver_options)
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
    _warn_if_bad(status, message)
    return SetFlexResult(status, message, found, eps, q, f, residuals, lp)


# --------------------------------------------------------------------------
# LP (13)
# --------------------------------------------------------------------------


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
    solver = _check_solver(solver, where)
    nf, m = A.shape
    ones = np.ones(m)
    if S is None:
        n = m + 1
        A_eq = sp.bmat([[A, sp.csc_matrix((nf, 1))],
                        [sp.csr_matrix(np.ones((1, m))), None]], format="csr")
        b_eq = np.concatenate([np.zeros(nf), [float(m)]])
        G = sp.hstack([-sp.identity(m), sp.csr_matrix(ones[:, None])], format="csr")
    else:
        S = np.asarray(S.toarray() if sp.issparse(S) else S, dtype=float)
        if S.ndim == 1:
            S = S[:, None]
        if S.ndim != 2 or S.shape[0] != m or S.shape[1] == 0:
            msg = f"{where}: S must have shape ({m}, n_ss) with n_ss ≥ 1, got {S.shape}"
            raise ValueError(msg)
        if not np.all(np.isfinite(S)):
            msg = f"{where}: S has non-finite entries"
            raise ValueError(msg)
        nss = S.shape[1]
        n = nss + 1
        A_eq = sp.csr_matrix(np.concatenate([ones @ S, [0.0]])[None, :])
        b_eq = np.array([float(m)])
        G = sp.csr_matrix(np.hstack([-S, ones[:, None]]))
    h = np.zeros(m)
    cvec = np.zeros(n)
    cvec[-1] = -1.0
    lp = _solve_lp(cvec, A_eq, b_eq, G, h, solver=solver, solver_options=solver_options)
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
        rel_af = _inf(A @ f) / (1.0 + _inf(abs(A) @ np.abs(f)))
        residuals["max_abs_Af"] = _inf(A @ f)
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
    _warn_if_bad(status, message)
    return SelfStressResult(status, message, kind, eps, f, w, flex, flex_source, residuals, lp)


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
    solver = _check_solver(solver, where)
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
        lp = _solve_lp(cvec, None, None, G, h, solver=solver, solver_options=solver_options)
        residuals = dict(lp.residuals)
        status, message = lp.status, lp.message
        found = eps = qdd = f = binding = None
        if lp.x is not None and status in ("optimal", "inaccurate"):
            qdd = lp.x[:nf]
            eps = float(lp.x[-1])
            achieved = float(np.min(A.T @ qdd + HQ))
            residuals["epsilon_recomputed"] = achieved
            scale = _inf(HQ) + box * colmax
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
    _warn_if_bad(status, message)
    return SecondOrderFlexResult(status, message, found, eps, qdd, f, box, binding,
                                 residuals, lp)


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
    solver = _check_solver(solver, where)
    nf, m = A.shape
    B = _as_vector(B, nf, "B", where)
    G = -sp.identity(m, format="csr")
    lp = _solve_lp(np.ones(m), sp.csr_matrix(A), -B, G, np.zeros(m), solver=solver,
                   solver_options=solver_options)
    residuals = dict(lp.residuals)
    status, message = lp.status, lp.message
    f = active = objective = cert = None
    if lp.x is not None and status in ("optimal", "inaccurate"):
        f = lp.x
        objective = float(f.sum())
        fmax = float(f.max()) if f.size else 0.0
        active = f > ACTIVE_RTOL * fmax if fmax > 0 else np.zeros(m, dtype=bool)
        residuals["rel_equilibrium"] = _inf(A @ f + B) / (
            1.0 + max(_inf(abs(A) @ np.abs(f)), _inf(B)))
        residuals["min_f"] = float(f.min())
    elif status == "infeasible" and lp.y is not None:
        q = lp.y.copy()
        work = float(B @ q)
        if work > 0:
            q = q / work
            r = A.T @ q
            viol = _inf(np.maximum(-r, 0.0)) / (1.0 + _inf(abs(A).T @ np.abs(q)))
            residuals["certificate_flex_violation"] = viol
            if viol <= FARKAS_RTOL:
                cert = q
        if cert is None:
            status = "inaccurate"
            message += "; load-work certificate (Aᵀq ≥ 0, Bᵀq > 0) did not check"
    _warn_if_bad(status, message)
    return LoadResult(status, message, f, active, objective, cert, residuals, lp)

