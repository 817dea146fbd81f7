"""What the verified-solve layer returns: solver statistics, KKT reports and the results.

Every answer of `jamcert.opt` is a frozen dataclass derived from `SolveResult`, which
carries what all of them share (cvxpy's ``SolverStats`` pattern, scipy's checked
``OptimizeResult``): a jamcert ``status``, a ``message`` naming any tolerance that
failed, the recomputed ``residuals`` and the backend's ``solver_stats``.  Each program
adds its witness (a self-stress, a flex, an acceleration, forces).  Fields are
keyword-only: results are built by name, read by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..tolerances import PRIMAL_RTOL

__all__ = [
    "JAMCERT_STATUSES",
    "SolverStats",
    "KKTReport",
    "SolveResult",
    "LPResult",
    "ContactFlexResult",
    "SelfStressResult",
    "BasisStressResult",
    "SetFlexResult",
    "SecondOrderFlexResult",
    "LoadResult",
    "SDPSolve",
    "SDPResult",
]

#: The statuses every result of `jamcert.opt` carries.
JAMCERT_STATUSES = ("optimal", "infeasible", "unbounded", "inaccurate", "error")


@dataclass(frozen=True)
class SolverStats:
    """What the backend and cvxpy report about a solve (as cvxpy's ``SolverStats``).

    ``wall_time`` is measured by jamcert around ``Problem.solve`` (compilation included).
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

    All residuals are relative (see `jamcert.opt.checks.kkt_report`); ``failures``
    names every tolerance that is exceeded, ``ok`` is ``not failures``.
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


@dataclass(frozen=True, kw_only=True)
class SolveResult:
    """What every answer of `jamcert.opt` carries.

    Attributes
    ----------
    status : one of `JAMCERT_STATUSES`
    message : str
        Human-readable account, naming any tolerance that failed.
    residuals : dict
        The recomputed residuals (KKT, Farkas, or the program's own checks).
    solver_stats : SolverStats or None
        Of the (last) backend solve; None when no backend ran.
    """

    status: str
    message: str
    residuals: dict[str, float] = field(default_factory=dict)
    solver_stats: SolverStats | None = None


@dataclass(frozen=True, kw_only=True)
class LPResult(SolveResult):
    """A solved standard-form LP, checked against its own matrices.

    Attributes
    ----------
    status, message, residuals, solver_stats : as in `SolveResult`
        ``residuals`` are the KKT residuals, or the Farkas-certificate residuals
        when infeasible.
    x : (n,) float array or None
        Primal solution (or None when the backend gave none).
    y, z : float arrays or None
        Multipliers of ``A_eq x = b_eq`` and ``G x ≤ h``; when ``status ==
        "infeasible"`` they are the (verified) Farkas certificate.
    objective : float or None
        ``cᵀx`` of the standard (minimisation) form.
    kkt : KKTReport or None
    backend_status : str
        cvxpy's status string, unmapped.
    """

    x: np.ndarray | None
    y: np.ndarray | None
    z: np.ndarray | None
    objective: float | None
    kkt: KKTReport | None
    backend_status: str


@dataclass(frozen=True, kw_only=True)
class ProgramResult(SolveResult):
    """A program of the paper solved through one or more `LPResult` (``lp``: the last)."""

    lp: LPResult


@dataclass(frozen=True, kw_only=True)
class ContactFlexResult(ProgramResult):
    """Result of LP (10)/(11) (`jamcert.opt.lp.flex_strict_on_contact`).

    Attributes
    ----------
    exists : bool or None
        True: a first-order flex strict on ``contact`` exists (``q``). False: none
        exists, and ``certificate`` is f̃ ≥ 0 with A(f̃ + e_c) = 0. None: undecided.
    q : (N_f,) array or None
        The flex (boxed: ‖q‖∞ ≤ box), when ``exists``.
    strength : float or None
        The LP objective (A e_c)ᵀ q = ζ̇_c.
    certificate : (M,) array or None
        f̃ of the dual LP (11), when ``exists is False``.
    lp : LPResult
    """

    exists: bool | None
    q: np.ndarray | None
    strength: float | None
    certificate: np.ndarray | None


@dataclass(frozen=True, kw_only=True)
class BasisStressResult(ProgramResult):
    """Result of LP (13) in a self-stress basis (`jamcert.opt.lp.strictest_combination`).

    Attributes
    ----------
    epsilon : float or None
        min_c f_c of the returned f (recomputed; mean force 1).
    w : (n_ss,) array or None
        Coefficients of the solution, f = S w, eᵀf = M.
    f : (M,) array or None
    lp : LPResult
    """

    epsilon: float | None
    w: np.ndarray | None
    f: np.ndarray | None


@dataclass(frozen=True, kw_only=True)
class SelfStressResult(ProgramResult):
    """Result of LP (13) (`jamcert.opt.lp.strict_self_stress`).

    Attributes
    ----------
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
    lp : LPResult
    """

    kind: str | None
    epsilon: float | None
    f: np.ndarray | None
    w: np.ndarray | None
    flex: np.ndarray | None
    flex_source: str | None


@dataclass(frozen=True, kw_only=True)
class SetFlexResult(ProgramResult):
    """Result of LP (14)/(15) (`jamcert.opt.lp.flex_strict_on_set`).

    Attributes
    ----------
    found : bool or None
        True when ε* > 0 beyond tolerance: ``q`` is a first-order flex strict on
        every contact of the mask.
    epsilon : float or None
        ε* of the boxed LP (14).
    q : (N_f,) array or None
    f : (M,) array or None
        The dual f of LP (15) (multipliers of Aᵀq ≥ εẽ), ẽᵀf = 1.
    lp : LPResult
    """

    found: bool | None
    epsilon: float | None
    q: np.ndarray | None
    f: np.ndarray | None


@dataclass(frozen=True, kw_only=True)
class SecondOrderFlexResult(ProgramResult):
    """Result of LP (18)/(19) (`jamcert.opt.lp.second_order_flex`).

    Attributes
    ----------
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
    lp : LPResult
    """

    found: bool | None
    epsilon: float | None
    qdd: np.ndarray | None
    f: np.ndarray | None
    box: float
    box_binding: bool | None


@dataclass(frozen=True, kw_only=True)
class LoadResult(ProgramResult):
    """Result of LP (21) (`jamcert.opt.lp.active_contacts_under_load`).

    Attributes
    ----------
    status : as in `SolveResult`; ``"infeasible"`` when the load cannot be resisted
        by repulsive forces.
    f : (M,) array or None
        Contact forces, A f = −B, f ≥ 0.
    active : (M,) bool array or None
        f_c > ACTIVE_RTOL · max(f).
    objective : float or None
        eᵀf.
    certificate : (N_f,) array or None
        When infeasible: a first-order flex q (Aᵀq ≥ 0) on which the load does
        positive work, Bᵀq > 0 (Farkas), normalised to Bᵀq = 1.
    lp : LPResult
    """

    f: np.ndarray | None
    active: np.ndarray | None
    objective: float | None
    certificate: np.ndarray | None


@dataclass(frozen=True, kw_only=True)
class SDPSolve(SolveResult):
    """One backend solve of the pre-stress SDP (`jamcert.opt.sdp.solve_sdp`), unchecked.

    Attributes
    ----------
    status : str
        The backend's status mapped to jamcert's; ``"unbounded"`` is an ``"error"`` (t
        is bounded by construction).  Not a verdict: `prestress_stability` recomputes t.
    backend_status : str
        cvxpy's status string, unmapped (``"solver_error"`` when the backend raised).
    w : (n_ss,) array or None
    t : float or None
        The backend's t (an upper bound on t* when the PSD constraint is restricted).
    dual : (p, p) array or None
        The multiplier Z ⪰ 0 of the LMI (symmetrised, unchecked).
    """

    backend_status: str
    w: np.ndarray | None
    t: float | None
    dual: np.ndarray | None = None


@dataclass(frozen=True, kw_only=True)
class SDPResult(SolveResult):
    """Result of `jamcert.opt.sdp.prestress_stability`.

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
    dual : (n_floppy, n_floppy) array or None
        The LMI's multiplier Z ⪰ 0 with tr Z = 1 (negative eigenvalues clipped).  At a dual
        optimum ⟨H_V(f), Z⟩ ≥ −t*·eᵀf/M for every proper self-stress f, so when t* < 0 its
        range holds the floppy directions no self-stress blocks (`sdp.flex_directions`;
        unchecked here: the caller re-checks by LP (19)).  From the cutting plane it is
        P Z_p Pᵀ of the small SDP with the best bound.  None: the backend gave none.
    solver_stats : SolverStats or None
    residuals : dict
        Empty: t, max_eig and min_f are the recomputed checks.
    """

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
    dual: np.ndarray | None = None
