"""The routes of `certify` (``method``) and the record of the ones a run took (``checks.route``).

``method="dense"`` is the dense SVD, H_V = Vᵀ H(f) V and the pre-stress SDP (Sections
V.C, VI.A); ``method="sparse"`` is shift-invert null spaces, the LDLᵀ inertia of
H_k = k A Aᵀ − H(f) and the bundle method (Section VI.B).  ``method="auto"`` picks one
by the measured rules of docs/auto.md and falls back to the next route when one fails,
instead of failing:

- an LP whose answer fails its re-check goes to the next backend of `LP_FALLBACK` (SCS
  only up to `SCS_FALLBACK_MAX_M` contacts, `for_size`); LP (14) of a 3D packing of
  moderate size starts with HiGHS called directly (`lp14_solvers`), and a flex that fails
  its motion check is not asked of another backend (measured: they passed or failed
  together, docs/auto.md "LP (14) at scale");
- an ``inconclusive`` of the sparse route goes to the dense one when N_f ≤
  `DENSE_DOF_LIMIT` (the more accurate route: singular values to ε, not √ε; the exact
  second-order test H_V instead of H_k at one finite k) — unless the sparse route has
  already run the motion check on a floppy eigenvector of H_k, or found no self-stress
  and run it on LP (14)'s flex (`dense_would_repeat`);
- the pre-stress SDP's Clarabel → SCS (`second_order.prestress_sdp`), and the proof's
  stiffness scan (`jamcert.verify.prove_jammed`), which run under every method.

Every fallback is logged on the run's `Stopwatch` and reported in ``checks.route``.
"""

from __future__ import annotations

import numpy as np

from ..rigidity.spectral import sparse_zero_floor
from ..tolerances import DECISION_BAND, DENSE_DOF_LIMIT, HK_FLOPPY_RTOL, LP14_DIRECT_M, SCS_FALLBACK_MAX_M

#: ``certify(method=...)``.
METHODS = ("auto", "dense", "sparse")

#: The LP backends ``method="auto"`` tries in turn after the requested one.  Never OSQP:
#: on LP (13) it took 9–68 CPU s at M = 281–551 for answers that failed the re-check
#: ("inaccurate", rel ‖Af‖ up to 1e-6) where the others took ≤ 0.3 s
#: (docs/speed_vs_accuracy.md, stage 1).  HiGHS before SCS: SCS is a first-order method
#: (rel ‖Af‖ up to 5e-12 there against ≤ 3e-13).
LP_FALLBACK = ("clarabel", "highs", "scs")


def check_method(method) -> str:
    """``method`` if it is one of `METHODS`, else ValueError naming the argument and value."""
    if method not in METHODS:
        raise ValueError(f"certify: method must be one of {METHODS}, got {method!r}")
    return method


def check_dense_size(method, n_dof) -> None:
    """ValueError for ``method="dense"`` beyond `DENSE_DOF_LIMIT` (the dense SVD of
    N_f × M needs O(N_f²) memory: 5000 DOF cost ≈ 30 s here, 6·10⁴ would need ~30 GiB)."""
    if method == "dense" and n_dof > DENSE_DOF_LIMIT:
        raise ValueError(f"certify: method='dense' handles N_f <= DENSE_DOF_LIMIT = {DENSE_DOF_LIMIT} "
                         f"degrees of freedom, this packing has N_f = {n_dof}: use 'sparse' or 'auto'")


def lp_solvers(method, solver) -> tuple:
    """The LP backends to try in order: ``solver`` alone for a fixed method, then
    `LP_FALLBACK` for ``"auto"``."""
    if method != "auto":
        return (solver,)
    return (solver,) + tuple(s for s in LP_FALLBACK if s != solver)


def for_size(solvers, m) -> tuple:
    """The chain ``solvers`` for an LP on ``m`` contacts: SCS as a fallback only up to
    `SCS_FALLBACK_MAX_M` (a chosen first backend is kept)."""
    return solvers[:1] + tuple(s for s in solvers[1:] if s != "scs" or m <= SCS_FALLBACK_MAX_M)


def lp14_solvers(solvers, m, dim) -> tuple:
    """The backends for LP (14) on ``m`` contacts in dimension ``dim``: with a fallback chain
    (``"auto"``), HiGHS called directly first for a 3D packing with m within
    `LP14_DIRECT_M` (docs/auto.md, "LP (14) at scale"); a fixed method's backend is kept."""
    chain = for_size(solvers, m)
    if len(solvers) > 1 and dim == 3 and LP14_DIRECT_M[0] <= m <= LP14_DIRECT_M[1]:
        return ("highs_direct",) + chain
    return chain


def dense_would_repeat(checks, nulls=None) -> bool:
    """Whether the dense route would only repeat a sparse ``inconclusive``.

    Two cases.  One self-stress, H_k with a negative eigenvalue whose eigenvector is a
    floppy mode (projected residual < HK_FLOPPY_RTOL), and the motion check of that
    direction failed: H_V's top eigenvector is the same direction; measured on the
    held-out MD ellipses (N = 300, seed 2) and ellipsoids (N = 100, seed 2), the dense route
    then failed the same motion check, in 0.45 s against the sparse route's 0.047 s and
    0.46 against 0.44 s (docs/auto.md).  Or no self-stress (``nulls``: a complete sparse
    spectrum whose smallest σ/σ_max is above DECISION_BAND × `sparse_zero_floor` at the
    run's rank_rtol, so the
    SVD counts no stress either) and LP (14)'s flex failed its motion check: the dense
    route solves the same LP (14) on the same A (measured on MD ellipse lists the snap
    refuses, N = 300, three seeds: the same inconclusive, 3.5-3.8x the sparse route's time).
    """
    hk = checks.get("H_k", {})
    if "bundle" not in checks and hk.get("floppy_residual", float("inf")) < HK_FLOPPY_RTOL:
        return True
    record = checks.get("null_spaces", {})
    eigs = record.get("smallest_eigs")
    if nulls is None or not nulls.complete or nulls.n_stresses or not eigs:
        return False
    floor = sparse_zero_floor(record.get("rank_rtol"))
    return ("lp14" in checks and "witness" in checks
            and float(np.sqrt(max(min(eigs), 0.0))) > DECISION_BAND * floor)


def route_record(method, checks, rigorous, fallbacks) -> dict:
    """``checks.route``: the method, what each stage ran, and every fallback, in order.

    Parameters
    ----------
    method : str
    checks : dict
        The checks of the final pass (the stages' own records say what ran); after a rattler
        restart the certificate's checks also hold the earlier passes' entries.
    rigorous : dict
        The proof record (``Certificate.rigorous``).
    fallbacks : list of dict
        ``{stage, tried, then, why}`` from the run's `Stopwatch`.
    """
    out = {"method": method}
    null = checks.get("null_spaces")
    if null:
        out["null_spaces"] = null.get("route")
    lp13 = checks.get("lp13")
    if lp13:
        out["self_stress"] = f"LP (13), {lp13.get('solver')}"
        out["lp"] = lp13.get("solver")
    elif "self_stress" in checks:
        out["self_stress"] = "the unique self-stress"
    if "bundle" in checks:
        out["second_order"] = "bundle method on H_k"
    elif "sdp" in checks:
        out["sdp"] = checks["sdp"].get("answer_from", checks["sdp"].get("solver"))
        out["second_order"] = f"pre-stress SDP, {out['sdp']}"
    elif "H_V" in checks:
        out["second_order"] = "H_V (dense floppy basis)"
    elif "H_k" in checks:
        out["second_order"] = "H_k (LDL^T inertia, shift-invert)"
    if rigorous.get("attempted"):
        out["proof"] = {"method": rigorous.get("method"), "matrix": rigorous.get("matrix", "H_k"),
                        "k": rigorous.get("k"), "k_scan": "k_table" in rigorous}
    out["fallbacks"] = list(fallbacks)
    return out
