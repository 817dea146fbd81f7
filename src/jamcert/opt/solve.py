"""The verified-solve layer: every optimisation jamcert runs goes through here.

One table of backends (names, default options, status maps), one retry rule, one
statistics record, and the re-checks that turn a backend's answer into a jamcert
status.  The paper's LPs (`jamcert.opt.lp`), the pre-stress SDP (`jamcert.opt.sdp`) and
the snap's QPs (`jamcert.snap.sqp`) call these functions; none talks to a solver itself.

Every LP is written once in the standard form

    minimize cᵀx  subject to  A_eq x = b_eq  (multiplier y),
                              G x ≤ h        (multiplier z ≥ 0),

with sparse ``A_eq``, ``G``.  cvxpy's multipliers satisfy ``c + A_eqᵀ y + Gᵀ z = 0`` at
an optimum, and a Farkas certificate of infeasibility satisfies ``A_eqᵀ y + Gᵀ z = 0``,
``b_eqᵀ y + hᵀ z < 0``, ``z ≥ 0`` (checked on these machines for Clarabel, HiGHS, OSQP
and SCS through cvxpy 1.9).  Nothing the backend says is trusted: `solve_lp_once`
recomputes the KKT residuals (`jamcert.opt.checks.kkt_report`); an "optimal" answer
whose residuals exceed the named tolerances becomes ``"inaccurate"`` with a message
naming the tolerance, and an infeasibility claim is kept only when its Farkas
certificate checks.  Conversely a backend's ``optimal_inaccurate`` (Clarabel's
``AlmostSolved``) is accepted as ``"optimal"`` when every recomputed residual is within
tolerance; the message says so and ``backend_status`` keeps the raw status.

cvxpy is imported only inside the functions that solve (it costs ~1 s; the CLI reads
`LP_SOLVERS` at start-up).
May import: errors, tolerances, and opt.checks, opt.results.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from dataclasses import dataclass
from functools import partial
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
import scipy.sparse as sp

from ..errors import InaccurateSolveWarning
from ..tolerances import DUAL_RTOL, FARKAS_MARGIN_RTOL, PRIMAL_RTOL
from .checks import empty_rows, farkas_residuals, kkt_report, standard_form
from .results import LPResult, SolverStats

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = [
    "Backend",
    "BACKENDS",
    "LP_SOLVERS",
    "DIRECT_LP_SOLVERS",
    "SDP_SOLVERS",
    "CLARABEL_RETRY",
    "BOX_LP_BACKENDS",
    "CLARABEL_NATIVE_STATUSES",
    "check_solver",
    "backend_options",
    "map_status",
    "retry_options",
    "solver_stats",
    "solve_problem",
    "solve_lp_once",
    "solve_lp",
    "warn_if_inaccurate",
    "QPResult",
    "solve_qp",
    "BoxLPResult",
    "box_farkas",
    "solve_box_lp",
]


# --------------------------------------------------------------------------
# Backends: one cvxpy name, default options and status table per backend.
# cvxpy already maps each backend's native statuses onto its own strings
# (e.g. Clarabel ``AlmostSolved`` → ``optimal_inaccurate``); each table maps
# those onto jamcert's statuses, with "error" as the default of the lookup.
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class Backend:
    """One solver backend as jamcert drives it through cvxpy.

    Attributes
    ----------
    cvxpy_name : str
        The name cvxpy's ``Problem.solve(solver=...)`` takes.
    statuses : dict
        cvxpy status → jamcert status (`jamcert.opt.results.JAMCERT_STATUSES`); a
        status missing from the table is ``"error"``.
    lp_options : dict
        Default options for the LPs (``solver_options=`` is merged over them).
    sdp_options : dict or None
        Default options for the SDP; None when the backend cannot solve SDPs.
    """

    cvxpy_name: str
    statuses: dict[str, str]
    lp_options: dict[str, Any]
    sdp_options: dict[str, Any] | None = None


# Interior-point and first-order backends report the same statuses through cvxpy.
_CONIC_STATUSES = {
    "optimal": "optimal",
    "optimal_inaccurate": "inaccurate",  # Clarabel: AlmostSolved, InsufficientProgress
    "infeasible": "infeasible",
    "infeasible_inaccurate": "inaccurate",  # Clarabel: AlmostPrimalInfeasible
    "unbounded": "unbounded",
    "unbounded_inaccurate": "inaccurate",
    "user_limit": "inaccurate",  # MaxIterations / MaxTime
    "solver_error": "error",
}

BACKENDS: dict[str, Backend] = {
    "clarabel": Backend("CLARABEL", _CONIC_STATUSES, {}, {}),
    "highs": Backend(
        "HIGHS",
        {
            "optimal": "optimal",
            "optimal_inaccurate": "inaccurate",
            "infeasible": "infeasible",
            "unbounded": "unbounded",
            "infeasible_or_unbounded": "error",
            "user_limit": "inaccurate",
            "solver_error": "error",
        },
        # HiGHS: options must go inside highs_options={...} (cvxpy 1.9).
        {"highs_options": {"primal_feasibility_tolerance": 1e-9,
                           "dual_feasibility_tolerance": 1e-9}},
    ),
    # cvxpy silently sets OSQP to eps 1e-5; tighten and polish.
    "osqp": Backend("OSQP", _CONIC_STATUSES,
                    {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 400_000, "polishing": True}),
    "scs": Backend("SCS", _CONIC_STATUSES,
                   {"eps_abs": 1e-9, "eps_rel": 1e-9, "max_iters": 200_000},
                   {"eps_abs": 1e-8, "eps_rel": 1e-8, "max_iters": 100_000}),
}

#: Backends that solve the LPs (``certify(solver=...)``, ``jamcert certify --solver``).
LP_SOLVERS = tuple(BACKENDS)

#: LP backends called without cvxpy (`solve_lp_direct`), which `jamcert.pipeline.routes`
#: picks by a measured rule (LP (14) of 3D packings, `LP14_DIRECT_M`): against Clarabel
#: through cvxpy on LP (14) it was 0.17–4.8× as fast (docs/auto.md, "LP (14) at scale").
DIRECT_LP_SOLVERS = ("highs_direct",)

#: HiGHS model status (``modelStatusToString``) → cvxpy-like status of `map_status`.
HIGHS_DIRECT_STATUSES = {"Optimal": "optimal", "Infeasible": "infeasible"}

#: Backends that solve the pre-stress SDP (those with a PSD cone).
SDP_SOLVERS = tuple(name for name, b in BACKENDS.items() if b.sdp_options is not None)

#: Clarabel retry: on a solver error, solve once more with a larger static
#: regularisation. Measured: LP (13) in the S form (max ε s.t. S w ≥ εe) with a dense
#: orthonormal S fails at iteration 1 (NumericalError) with Clarabel's default 1e-8 and
#: solves with 1e-7; so does the direct SDP of the 10×10 rectangular lattice (n = 64,
#: n_ss = 16; t* = 3.2714, as SCS).
CLARABEL_RETRY = {"static_regularization_constant": 1e-7}

#: Clarabel's native statuses (the snap calls it without cvxpy) → jamcert status.
CLARABEL_NATIVE_STATUSES = {"Solved": "optimal", "AlmostSolved": "inaccurate"}


def check_solver(solver: str, where: str, *, problem: str = "lp") -> str:
    """The backend key of ``solver`` (case-insensitive), or ValueError naming ``where``.

    Parameters
    ----------
    solver : str
    where : str
        The public function whose argument this is (for the message).
    problem : {"lp", "sdp"}
        Which list the backend must be in: `LP_SOLVERS` or `SDP_SOLVERS`.

    Returns
    -------
    str
    """
    allowed = SDP_SOLVERS if problem == "sdp" else LP_SOLVERS + DIRECT_LP_SOLVERS
    key = str(solver).lower()
    if key not in allowed:
        msg = f"{where}: solver must be one of {sorted(allowed)}, got {solver!r}"
        raise ValueError(msg)
    return key


def backend_options(solver: str, user: dict[str, Any] | None, *,
                    problem: str = "lp") -> dict[str, Any]:
    """The backend's default options for ``problem`` with ``user`` merged over them.

    ``highs_options`` is merged key by key (the user's tolerances replace ours, the
    others stay); every other key is replaced.

    Parameters
    ----------
    solver : str
        A key of `BACKENDS`.
    user : dict or None
    problem : {"lp", "sdp"}

    Returns
    -------
    dict
        A fresh dict (nested dicts copied): safe to modify.
    """
    b = BACKENDS[solver]
    defaults = b.sdp_options if problem == "sdp" else b.lp_options
    opts = {k: (dict(v) if isinstance(v, dict) else v) for k, v in (defaults or {}).items()}
    for k, v in (user or {}).items():
        if k == "highs_options" and isinstance(v, dict):
            opts.setdefault("highs_options", {}).update(v)
        else:
            opts[k] = v
    return opts


def map_status(solver: str, backend_status: str) -> str:
    """cvxpy's status string → jamcert status, by the backend's table ("error" if unknown)."""
    if solver in DIRECT_LP_SOLVERS:
        return HIGHS_DIRECT_STATUSES.get(backend_status, "error")
    return BACKENDS[solver].statuses.get(backend_status, "error")


def retry_options(solver: str, status: str,
                  options: dict[str, Any] | None) -> dict[str, Any] | None:
    """The one retry rule: the options to solve once more with, or None.

    Only Clarabel is retried, only on a hard failure (jamcert status ``"error"``: no
    usable answer), and only when the caller did not set `CLARABEL_RETRY`'s options
    itself.  An "inaccurate" answer is not retried: for a large LP it would double the
    time (51 s for LP (13) at N_f = 6e4) for no measured gain.

    Parameters
    ----------
    solver : str
    status : str
        The jamcert status of the first solve.
    options : dict or None
        The options of the first solve.

    Returns
    -------
    dict or None
        ``options`` with `CLARABEL_RETRY` merged over them, when a retry is due.
    """
    user = options or {}
    if solver == "clarabel" and status == "error" and not any(k in user for k in CLARABEL_RETRY):
        return {**user, **CLARABEL_RETRY}
    return None


def solver_stats(name: str, prob: cp.Problem | None, wall: float) -> SolverStats:
    """`SolverStats` of a solved cvxpy problem (None fields when it did not run)."""
    st = getattr(prob, "_solver_stats", None) if prob is not None else None
    return SolverStats(
        solver_name=name,
        solve_time=getattr(st, "solve_time", None),
        setup_time=getattr(st, "setup_time", None),
        num_iters=getattr(st, "num_iters", None),
        compile_time=getattr(prob, "compilation_time", None) if prob is not None else None,
        wall_time=wall,
    )


def solve_problem(prob: cp.Problem, solver: str, options: dict[str, Any], *,
                  verbose: bool = False) -> tuple[str, str, SolverStats]:
    """Solve a cvxpy problem once with a backend; a failing backend is a status, not an exception.

    Parameters
    ----------
    prob : cvxpy.Problem
    solver : str
        A key of `BACKENDS`.
    options : dict
        Complete backend options (see `backend_options`).
    verbose : bool

    Returns
    -------
    backend_status : str
        cvxpy's status, or ``"solver_error"`` when the backend raised.
    backend_message : str
        The exception (type and text) when it raised, else "".
    stats : SolverStats
        ``wall_time`` measured around ``Problem.solve``.
    """
    import cvxpy as cp

    options = dict(options)
    verbose = bool(options.pop("verbose", verbose))  # a user's verbose= in the options wins
    t0 = time.perf_counter()
    backend_msg = ""
    try:
        prob.solve(solver=BACKENDS[solver].cvxpy_name, verbose=verbose, **options)
        backend_status = str(prob.status)
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        backend_status = "solver_error"
        backend_msg = f"{type(exc).__name__}: {exc}"
    return backend_status, backend_msg, solver_stats(solver, prob, time.perf_counter() - t0)


def warn_if_inaccurate(status: str, message: str, *, stacklevel: int = 2) -> None:
    """Warn (`InaccurateSolveWarning`) when ``status`` is "inaccurate" or "error".

    An inaccurate solve is a status plus a warning, never an exception or a verdict.
    ``stacklevel`` is counted from the caller of this function, as in ``warnings.warn``
    (the default 2 points at the caller's caller: the user of the public function).
    """
    if status in ("inaccurate", "error"):
        warnings.warn(message, InaccurateSolveWarning, stacklevel=stacklevel + 1)


# --------------------------------------------------------------------------
# The verified LP solve
# --------------------------------------------------------------------------


def solve_lp(
    c: np.ndarray,
    A_eq: sp.spmatrix | None,
    b_eq: np.ndarray | None,
    G: sp.spmatrix | None,
    h: np.ndarray | None,
    *,
    solver: str,
    solver_options: dict[str, Any] | None = None,
    verbose: bool = False,
) -> LPResult:
    """Solve ``min cᵀx s.t. A_eq x = b_eq, G x ≤ h`` and check the answer, with the retry rule.

    `solve_lp_once`, then once more with `retry_options` when that rule says so (the
    message then records the first failure).  Parameters and result as in
    `solve_lp_once`.
    """
    res = solve_lp_once(c, A_eq, b_eq, G, h, solver=solver, solver_options=solver_options,
                        verbose=verbose)
    retry = retry_options(solver, res.status, solver_options)
    if retry is not None:
        again = solve_lp_once(c, A_eq, b_eq, G, h, solver=solver, solver_options=retry,
                              verbose=verbose)
        if again.status != "error":
            note = f"; retried with {CLARABEL_RETRY} after: {res.message}"
            return dataclasses.replace(again, message=again.message + note)
    return res


def solve_lp_once(
    c: np.ndarray,
    A_eq: sp.spmatrix | None,
    b_eq: np.ndarray | None,
    G: sp.spmatrix | None,
    h: np.ndarray | None,
    *,
    solver: str,
    solver_options: dict[str, Any] | None = None,
    verbose: bool = False,
) -> LPResult:
    """Solve ``min cᵀx s.t. A_eq x = b_eq (y), G x ≤ h (z ≥ 0)`` once with cvxpy and check it.

    Parameters
    ----------
    c, A_eq, b_eq, G, h : the standard form
        Shapes as in `jamcert.opt.checks.standard_form`; None for an absent block.
    solver : str
        A key of `BACKENDS` (already checked, see `check_solver`).
    solver_options : dict, optional
        Merged over the backend's LP defaults (`backend_options`).
    verbose : bool

    Returns
    -------
    LPResult
        ``"optimal"`` only when every recomputed KKT residual is within tolerance;
        ``"infeasible"`` only with a verified Farkas certificate (in ``y``, ``z``).
    """
    c, A_eq, b_eq, G, h = standard_form(c, A_eq, b_eq, G, h)
    if solver in DIRECT_LP_SOLVERS:
        backend_status, backend_msg, stats, xv, yv, zv = solve_lp_direct(c, A_eq, b_eq, G, h)
    else:
        backend_status, backend_msg, stats, xv, yv, zv = solve_lp_cvxpy(
            c, A_eq, b_eq, G, h, solver, backend_options(solver, solver_options), verbose)
    mapped = map_status(solver, backend_status)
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
            residuals, failures, yv, zv = farkas_residuals(A_eq, b_eq, G, h, yv, zv)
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
    return LPResult(status=status, message=message, x=xv, y=yv, z=zv, objective=objective,
                    kkt=kkt, residuals=residuals, solver_stats=stats,
                    backend_status=backend_status)


def _finite(v) -> np.ndarray | None:
    if v is None:
        return None
    v = np.asarray(v, dtype=float).ravel()
    return v if np.all(np.isfinite(v)) else None


def solve_lp_cvxpy(c, A_eq, b_eq, G, h, solver, options, verbose):
    """The standard form through cvxpy: (backend status, message, stats, x, y, z)."""
    import cvxpy as cp

    x = cp.Variable(c.size)
    cons = []
    ce = ci = None
    if A_eq.shape[0]:
        ce = A_eq @ x == b_eq
        cons.append(ce)
    if G.shape[0]:
        ci = G @ x <= h
        cons.append(ci)
    prob = cp.Problem(cp.Minimize(c @ x), cons)
    backend_status, backend_msg, stats = solve_problem(prob, solver, options, verbose=verbose)
    yv = _finite(ce.dual_value) if ce is not None else np.zeros(0)
    zv = _finite(ci.dual_value) if ci is not None else np.zeros(0)
    return backend_status, backend_msg, stats, _finite(x.value), yv, zv


def solve_lp_direct(c, A_eq, b_eq, G, h):
    """The standard form by HiGHS called directly (``"highs_direct"``, no cvxpy).

    Rows of G with one entry become column bounds (LP (14)'s box |q| ≤ 1), the others
    rows; interior point, then crossover to a vertex (exact multipliers), with the
    tolerances of `solve_box_lp`.  The multipliers are mapped back to cvxpy's convention
    (c + A_eqᵀy + Gᵀz = 0, z ≥ 0), a bound's from its column's reduced cost, so that the
    caller re-checks them with the same `kkt_report`.  No dual ray is asked for: an
    "Infeasible" comes back without a certificate (the caller makes it "inaccurate").

    Returns
    -------
    (backend status, message, stats, x, y, z)
        The status is HiGHS's model status string.
    """
    import highspy

    t0 = time.perf_counter()
    n = c.size
    G = sp.csr_matrix(G)
    nnz_row = np.diff(G.indptr)
    single = nnz_row == 1
    # column bounds from the singleton rows g x_j <= h_i: the tightest on each side
    lower, upper = np.full(n, -np.inf), np.full(n, np.inf)
    lo_row, up_row = np.full(n, -1), np.full(n, -1)
    for i in np.flatnonzero(single):
        j, g = int(G.indices[G.indptr[i]]), float(G.data[G.indptr[i]])
        b = h[i] / g
        if g > 0 and b < upper[j]:
            upper[j], up_row[j] = b, i
        elif g < 0 and b > lower[j]:
            lower[j], lo_row[j] = b, i
    rows = sp.vstack([A_eq, G[~single]], format="csc")
    m_eq = A_eq.shape[0]
    row_lo = np.concatenate([b_eq, np.full(rows.shape[0] - m_eq, -highspy.kHighsInf)])
    row_hi = np.concatenate([b_eq, h[~single]])
    inf = highspy.kHighsInf
    hs = highs_ipm(c, np.where(np.isfinite(lower), lower, -inf),
                   np.where(np.isfinite(upper), upper, inf), rows, row_lo, row_hi)
    backend = hs.modelStatusToString(hs.getModelStatus())
    x = y = z = None
    if backend == "Optimal":
        sol = hs.getSolution()
        x = _finite(sol.col_value)
        row_dual = _finite(sol.row_dual)
        col_dual = _finite(sol.col_dual)
        if row_dual is not None and col_dual is not None:
            # HiGHS: c − rowsᵀ row_dual − col_dual = 0; cvxpy: c + A_eqᵀy + Gᵀz = 0
            y = -row_dual[:m_eq]
            z = np.zeros(G.shape[0])
            z[~single] = -row_dual[m_eq:]
            for j in range(n):
                d = col_dual[j]  # > 0 at a lower bound, < 0 at an upper bound (minimisation)
                i = lo_row[j] if d > 0 else up_row[j]
                if d != 0 and i >= 0:
                    z[i] = -d / G.data[G.indptr[i]]
    wall = time.perf_counter() - t0
    stats = SolverStats(solver_name="highs_direct", solve_time=wall, setup_time=None,
                        num_iters=int(hs.getInfo().ipm_iteration_count), compile_time=None,
                        wall_time=wall)
    return backend, "", stats, x, y, z


# --------------------------------------------------------------------------
# The snap's QP (Clarabel directly)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class QPResult:
    """Outcome of :func:`solve_qp`.

    Attributes
    ----------
    status : {"optimal", "inaccurate", "error"}
        "optimal" when Clarabel reports ``Solved``; ``AlmostSolved`` is "inaccurate" (still
        usable by a caller that re-checks the step, as the SQP does by moving particles).
    x : (n,) float array or None
    z : (m,) float array or None
        Multipliers of ``G x ≤ h`` (≥ 0).
    backend_status : str
    wall_time : float
    """

    status: str
    x: np.ndarray | None
    z: np.ndarray | None
    backend_status: str
    wall_time: float


def solve_qp(P, q, G, h, *, max_iter: int = 200) -> QPResult:
    """min ½ xᵀ P x + qᵀ x  s.t.  G x ≤ h, by Clarabel called directly (no cvxpy: the
    snap solves many small QPs, where canonicalisation would dominate).

    Parameters
    ----------
    P : (n, n) sparse, symmetric positive semidefinite (only its upper triangle is read)
    q : (n,) float array
    G : (m, n) sparse
    h : (m,) float array
    max_iter : int

    Returns
    -------
    QPResult
    """
    import clarabel

    t0 = time.perf_counter()
    P = sp.triu(sp.csc_matrix(P), format="csc")
    G = sp.csc_matrix(G)
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.max_iter = int(max_iter)
    solver = clarabel.DefaultSolver(P, np.asarray(q, dtype=float), G, np.asarray(h, dtype=float),
                                    [clarabel.NonnegativeConeT(G.shape[0])], settings)
    sol = solver.solve()
    backend = str(sol.status)
    status = CLARABEL_NATIVE_STATUSES.get(backend, "error")
    x = z = None
    if status != "error":
        x = np.asarray(sol.x, dtype=float)
        z = np.maximum(np.asarray(sol.z, dtype=float), 0.0)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
            status, x, z = "error", None, None
    return QPResult(status, x, z, backend, time.perf_counter() - t0)


# --------------------------------------------------------------------------
# The snap's LPs (HiGHS directly)
# --------------------------------------------------------------------------


@dataclass(frozen=True)
class BoxLPResult:
    """Outcome of :func:`solve_box_lp`.

    Attributes
    ----------
    status : {"optimal", "inaccurate", "infeasible", "error"}
        "optimal" only when the backend reports an optimum *and* the recomputed primal and dual
        residuals (``residuals``) are within `PRIMAL_RTOL` / `DUAL_RTOL`; "infeasible"
        only when HiGHS reports ``Infeasible`` *and* its dual ray passes `box_farkas`
        on the original data (``y`` is then the certificate); any other answer, a
        refuted or unchecked (``farkas=False``) infeasibility claim included, is "error".
    x : (n,) float array or None
    y : (m,) float array or None
        Multipliers of the rows ``G x ≥ g`` (≥ 0 at a minimum: c = Gᵀ y + z), or the
        verified Farkas multipliers of an "infeasible" answer.
    residuals : dict
        ``primal``: the largest violation of rows and bounds, the larger of its value
        relative to 1 + max|g| and its value per row (per column) relative to the row's
        scale (the column's bound); ``dual``: ‖c − Gᵀy − z‖∞ (z the column duals) and the
        sign violation of y, likewise relative to 1 + max|c| and per column / row.
        After an ``Infeasible`` from HiGHS: the Farkas residuals of `box_farkas`.
    backend_status : str
    wall_time : float
    """

    status: str
    x: np.ndarray | None
    y: np.ndarray | None
    residuals: dict
    backend_status: str
    wall_time: float


def solve_box_lp(c, G, g, lower, upper, *, farkas=True, backend="highs") -> BoxLPResult:
    """min cᵀx  s.t.  G x ≥ g,  lower ≤ x ≤ upper, by HiGHS (or Clarabel) called directly
    (no cvxpy: the snap's LP chain solves tens of sparse LPs with thousands of rows, where
    cvxpy's canonicalisation would cost more than the solve), with the answer re-checked.

    Parameters
    ----------
    c : (n,) float array
    G : (m, n) sparse
    g : (m,) float array
    lower, upper : (n,) float arrays (finite)
    farkas : bool
        Ask HiGHS for its dual ray after an ``Infeasible`` and check it (`box_farkas`).
        The ray costs a second solve (5 s after a 0.2 s solve on LP (13) of 1000 MD
        ellipses, docs/speed_vs_accuracy.md); a caller that treats "infeasible" as "error"
        anyway (the snap's LP chain) passes False and gets "error".
    backend : {"highs", "clarabel", "clarabel-faer"}
        HiGHS: interior point with crossover, so ``y`` is a vertex's (inactive rows exactly
        0). Clarabel: interior point only, ``y`` from the centre of the optimal face
        (inactive rows ~1e-8 of the largest, degenerate rows mixed), with its KKT system
        factored by QDLDL (``"clarabel"``) or by faer's supernodal Cholesky
        (``"clarabel-faer"``, one thread). Measured on the snap's LPs (docs/snap.md, CPU s):
        10⁴ MD disks 3.4–3.9 (QDLDL) against 11.3–11.4 (HiGHS) and 8.7–9.0 (faer); 1000 MD
        ellipses 0.3 (either) against 1.4; 1000 MD ellipsoids 7.5 (faer) against 46 (QDLDL)
        and 100 (HiGHS), where the 3D contact graph's fill makes QDLDL's unblocked
        factorisation slow. Clarabel's infeasibility claims are not checked: "error".

    Returns
    -------
    BoxLPResult
    """
    if backend not in BOX_LP_BACKENDS:
        raise ValueError(f"solve_box_lp: backend must be one of {BOX_LP_BACKENDS} (got {backend!r})")

    t0 = time.perf_counter()
    c = np.asarray(c, dtype=float)
    g = np.asarray(g, dtype=float)
    lower = np.asarray(lower, dtype=float)
    upper = np.asarray(upper, dtype=float)
    G = sp.csc_matrix(G)
    m, n = G.shape
    # HiGHS solves a scaled copy: columns by their bound (x = s u, |u| ≤ 1), rows by their
    # largest entry or right-hand side, the cost to max 1. The snap's LPs have bounds
    # ℓ ~ 1e-9 and right-hand sides ~ζ, below HiGHS's absolute tolerances: unscaled, its
    # answers violated rows by ~1e-10 and its crossover took 2·10⁴ degenerate pivots
    # (42 s on the first LP of 1000 spheres; scaled: exact to 1e-21 in 7.8 s).
    s = np.maximum(np.abs(lower), np.abs(upper))
    s[~(s > 0)] = 1.0
    Gs = (G @ sp.diags(s)).tocsc()
    r = np.maximum(abs(Gs).max(axis=1).toarray().ravel(), np.abs(g))
    r[~(r > 0)] = 1.0
    Gs = (sp.diags(1.0 / r) @ Gs).tocsc()
    cm = float(np.abs(c * s).max(initial=0.0)) or 1.0
    run = (partial(_box_lp_clarabel, kkt=CLARABEL_KKT[backend]) if backend in CLARABEL_KKT
           else partial(_box_lp_highs, farkas=farkas))
    raw = run(c * s / cm, Gs, g / r, lower / s, upper / s)
    text = raw.text
    x = y = None
    residuals: dict[str, float] = {}
    status = "error"
    if raw.x is not None:
        x, y, z = s * raw.x, cm * raw.y / r, cm * raw.z / s
        if np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.isfinite(z)):
            # re-checked on the original data, both absolutely (relative to the largest
            # |g|, |c|) and row by row / column by column in the scales above
            row = np.maximum(g - G @ x, 0.0)
            col = np.maximum(np.maximum(lower - x, x - upper), 0.0)
            residuals["primal"] = max(
                float(max(row.max(initial=0.0), col.max(initial=0.0)))
                / (1.0 + float(np.abs(g).max(initial=0.0))),
                float(max((row / r).max(initial=0.0), (col / s).max(initial=0.0))))
            dual = np.abs(c - G.T @ y - z)
            neg = np.maximum(-y, 0.0)
            residuals["dual"] = max(
                float(max(dual.max(initial=0.0), neg.max(initial=0.0)))
                / (1.0 + float(np.abs(c).max(initial=0.0))),
                float(max((dual * s).max(initial=0.0), (neg * r).max(initial=0.0))) / cm)
            ok = residuals["primal"] <= PRIMAL_RTOL and residuals["dual"] <= DUAL_RTOL
            status = "optimal" if ok else "inaccurate"
        else:
            x = y = None
    elif text == "Infeasible" and farkas:
        # the claim stands only with a dual ray that proves it on the original data
        if raw.ray is not None:
            ray = raw.ray / r  # the multipliers of the unscaled rows
            residuals, failures, y = box_farkas(G, g, lower, upper, ray)
            if failures:
                text += " (dual ray refuted: " + "; ".join(failures) + ")"
                y = None
            else:
                status = "infeasible"
        else:
            text += " (no dual ray)"
    return BoxLPResult(status, x, y, residuals, text, time.perf_counter() - t0)


class _RawLP(NamedTuple):
    """A backend's answer to the scaled box LP: its status text, and (x, y, z) when it
    reports an optimum (z the column duals, c = Gᵀy + z) or its dual ray."""

    text: str
    x: np.ndarray | None = None
    y: np.ndarray | None = None
    z: np.ndarray | None = None
    ray: np.ndarray | None = None


#: `solve_box_lp`'s backends, and Clarabel's KKT solver for each of its two
CLARABEL_KKT = {"clarabel": "qdldl", "clarabel-faer": "faer"}
BOX_LP_BACKENDS = ("highs", *CLARABEL_KKT)


def _box_lp_clarabel(c, G, g, lower, upper, kkt="qdldl") -> _RawLP:
    """The scaled box LP by Clarabel with the KKT solver ``kkt`` (no infeasibility
    certificate is read)."""
    import clarabel

    m, n = G.shape
    eye = sp.identity(n, format="csc")
    # G x ≥ g, x ≤ upper, x ≥ lower as A x + s = b, s ≥ 0; stationarity c + Aᵀ(z) = 0
    A = sp.vstack([-G, eye, -eye], format="csc")
    b = np.concatenate([-g, upper, -lower])
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    # named, not "auto": Clarabel 0.11's auto picks faer, 2.3-2.7x slower than QDLDL on 2D
    # LPs (10⁴ MD disks: 8.7-9.0 against 3.4-3.9 s CPU) and 6x faster on 3D ones; one
    # thread, so that a machine's core count does not change the answer's rounding
    settings.direct_solve_method = kkt
    settings.max_threads = 1
    sol = clarabel.DefaultSolver(sp.csc_matrix((n, n)), c, A, b,
                                 [clarabel.NonnegativeConeT(m + 2 * n)], settings).solve()
    if CLARABEL_NATIVE_STATUSES.get(str(sol.status)) != "optimal":
        return _RawLP(f"clarabel: {sol.status}")
    z = np.asarray(sol.z, dtype=float)
    # c = Gᵀy + (z_lower − z_upper): HiGHS's convention for the column duals
    return _RawLP("Optimal (clarabel)", np.asarray(sol.x, dtype=float), z[:m],
                  z[m + n:] - z[m:m + n])


def highs_ipm(c, lower, upper, rows, row_lo, row_hi):
    """min cᵀx s.t. row_lo ≤ rows x ≤ row_hi, lower ≤ x ≤ upper by HiGHS's interior point
    with crossover (a vertex: exact multipliers; measured on the 500-sphere snap LP, 1498
    columns and 1360 rows, 0.37 s against 2.4 s for dual simplex); the solved ``Highs``."""
    import highspy

    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = rows.shape[1], rows.shape[0]
    lp.col_cost_ = c
    lp.col_lower_ = lower
    lp.col_upper_ = upper
    lp.row_lower_ = row_lo
    lp.row_upper_ = row_hi
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_ = rows.indptr
    lp.a_matrix_.index_ = rows.indices
    lp.a_matrix_.value_ = rows.data
    h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    h.setOptionValue("solver", "ipm")
    h.setOptionValue("primal_feasibility_tolerance", 1e-10)
    h.setOptionValue("dual_feasibility_tolerance", 1e-10)
    h.passModel(lp)
    h.run()
    return h


def _box_lp_highs(c, G, g, lower, upper, *, farkas) -> _RawLP:
    """The scaled box LP by HiGHS (its dual ray after ``Infeasible`` when ``farkas``)."""
    import highspy

    h = highs_ipm(c, lower, upper, G, g, np.full(G.shape[0], highspy.kHighsInf))
    text = h.modelStatusToString(h.getModelStatus())
    if text == "Optimal":
        sol = h.getSolution()
        return _RawLP(text, np.asarray(sol.col_value, dtype=float),
                      np.asarray(sol.row_dual, dtype=float), np.asarray(sol.col_dual, dtype=float))
    if text == "Infeasible" and farkas:
        _, has_ray, ray = h.getDualRay()
        return _RawLP(text, ray=np.asarray(ray, dtype=float) if has_ray else None)
    return _RawLP(text)


def box_farkas(G, g, lower, upper, ray):
    """Check that ``G x ≥ g, lower ≤ x ≤ upper`` has no solution, from a candidate ray.

    Farkas' lemma for the box: y ≥ 0 with  max over the box of yᵀG x  <  yᵀg  shows that no
    x in the box has G x ≥ g (it would give yᵀG x ≥ yᵀg).  With v = Gᵀy the maximum is
    upperᵀv₊ − lowerᵀv₋, so the certificate of `jamcert.opt.checks.farkas_residuals` in
    the form ``[−G; I; −I] x ≤ [−g; upper; −lower]`` is z = (y, v₊, v₋), stationary by
    construction.  ``ray`` (HiGHS's dual ray, either sign) is clipped to y ≥ 0, and the
    value −yᵀg + upperᵀv₊ − lowerᵀv₋ must be negative by more than `FARKAS_MARGIN_RTOL`
    times the size of its terms, far above its rounding error.

    Parameters
    ----------
    G : (m, n) sparse
    g : (m,) float array
    lower, upper : (n,) float arrays
    ray : (m,) float array

    Returns
    -------
    residuals : dict
        Those of `farkas_residuals` and ``farkas_margin`` (−value / size of its terms) of
        the better sign.
    failures : list of str
        Empty when the certificate checks.
    y : (m,) float array
        The certificate's row multipliers (≥ 0), normalised to value −1.
    """
    G = sp.csr_matrix(G)
    m, n = G.shape
    best = None
    for sign in (1.0, -1.0):
        y = np.maximum(sign * np.asarray(ray, dtype=float), 0.0)
        v = G.T @ y
        vp, vm = np.maximum(v, 0.0), np.maximum(-v, 0.0)
        value = float(-(g @ y) + upper @ vp - lower @ vm)
        size = float(np.abs(g) @ y + np.maximum(np.abs(lower), np.abs(upper)) @ (abs(G).T @ y))
        margin = -value / size if size > 0 else -np.inf
        if best is None or margin > best[0]:
            best = (margin, y, vp, vm)
    margin, y, vp, vm = best
    Gf = sp.vstack([-G, sp.identity(n), -sp.identity(n)], format="csr")
    hf = np.concatenate([-g, upper, -lower])
    residuals, failures, _, z = farkas_residuals(empty_rows(n), np.zeros(0), Gf, hf, np.zeros(0),
                                                 np.concatenate([y, vp, vm]))
    residuals["farkas_margin"] = margin
    if not margin > FARKAS_MARGIN_RTOL:
        failures.append(f"farkas_margin {margin:.3g} <= FARKAS_MARGIN_RTOL={FARKAS_MARGIN_RTOL:g}")
    return residuals, failures, z[:m]
