"""Re-checks of solver answers: nothing a backend says is trusted.

KKT residuals of a standard-form LP (primal and dual feasibility, the sign of the
multipliers, complementarity, the duality gap), the Farkas certificate of an
infeasibility claim, and the per-contact check of a strict first-order flex, all
recomputed in numpy from the original sparse matrices (as scipy's ``linprog`` does
in ``_check_result``).  Pure functions of arrays; the tolerances are those of the
"LP re-checks" section of `jamcert.tolerances`.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..tolerances import COMPL_RTOL, DUAL_RTOL, FARKAS_RTOL, FLEX_RTOL, GAP_RTOL, PRIMAL_RTOL
from .results import KKTReport

__all__ = ["inf_norm", "empty_rows", "standard_form", "kkt_report", "farkas_residuals", "strict_flex_check"]


def inf_norm(v: np.ndarray | float) -> float:
    """‖v‖∞ (0 for an empty vector)."""
    v = np.asarray(v, dtype=float)
    return float(np.max(np.abs(v))) if v.size else 0.0


def empty_rows(n: int) -> sp.csr_matrix:
    """A (0, n) sparse matrix: the constraint block of a form that has none."""
    return sp.csr_matrix((0, n))


def standard_form(
    c: np.ndarray,
    A_eq: sp.spmatrix | None,
    b_eq: np.ndarray | None,
    G: sp.spmatrix | None,
    h: np.ndarray | None,
) -> tuple[np.ndarray, sp.csr_matrix, np.ndarray, sp.csr_matrix, np.ndarray]:
    """``min cᵀx s.t. A_eq x = b_eq, G x ≤ h`` with every block present (None: no rows).

    Returns
    -------
    c : (n,) float array
    A_eq : (m_eq, n) csr matrix
    b_eq : (m_eq,) float array
    G : (m_in, n) csr matrix
    h : (m_in,) float array
    """
    c = np.asarray(c, dtype=float)
    n = c.size
    A_eq = empty_rows(n) if A_eq is None else sp.csr_matrix(A_eq)
    G = empty_rows(n) if G is None else sp.csr_matrix(G)
    b_eq = np.zeros(A_eq.shape[0]) if b_eq is None else np.asarray(b_eq, dtype=float)
    h = np.zeros(G.shape[0]) if h is None else np.asarray(h, dtype=float)
    return c, A_eq, b_eq, G, h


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
    c, A_eq, b_eq, G, h = standard_form(c, A_eq, b_eq, G, h)
    x = np.asarray(x, dtype=float)
    y = np.zeros(A_eq.shape[0]) if y is None else np.asarray(y, dtype=float)
    z = np.zeros(G.shape[0]) if z is None else np.asarray(z, dtype=float)
    absA, absG = abs(A_eq), abs(G)
    ax = np.abs(x)

    r_eq = A_eq @ x - b_eq
    primal_eq = inf_norm(r_eq) / (1.0 + max(inf_norm(absA @ ax), inf_norm(b_eq)))
    slack = h - G @ x
    viol = np.maximum(-slack, 0.0)
    primal_ineq = inf_norm(viol) / (1.0 + max(inf_norm(absG @ ax), inf_norm(h)))
    r_d = c + A_eq.T @ y + G.T @ z
    dual_residual = inf_norm(r_d) / (
        1.0 + max(inf_norm(c), inf_norm(absA.T @ np.abs(y)), inf_norm(absG.T @ np.abs(z)))
    )
    dual_sign = inf_norm(np.maximum(-z, 0.0)) / (1.0 + inf_norm(z))
    p = float(c @ x)
    d = float(-(b_eq @ y) - (h @ z))
    scale = 1.0 + abs(p) + abs(d)
    complementarity = inf_norm(z * slack) / scale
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


def farkas_residuals(
    A_eq: sp.csr_matrix, b_eq: np.ndarray, G: sp.csr_matrix, h: np.ndarray,
    y: np.ndarray, z: np.ndarray,
) -> tuple[dict[str, float], list[str], np.ndarray, np.ndarray]:
    """Check a Farkas certificate of ``A_eq x = b_eq, G x ≤ h`` having no solution.

    The certificate is ``A_eqᵀy + Gᵀz = 0``, ``b_eqᵀy + hᵀz < 0``, ``z ≥ 0`` (Farkas'
    lemma; cvxpy's sign convention).  It is normalised to ``b_eqᵀy + hᵀz = −1`` and its
    stationarity and sign are compared with `FARKAS_RTOL`.

    Parameters
    ----------
    A_eq : (m_eq, n) sparse matrix
    b_eq : (m_eq,) float array
    G : (m_in, n) sparse matrix
    h : (m_in,) float array
    y : (m_eq,) float array
    z : (m_in,) float array

    Returns
    -------
    residuals : dict
        ``farkas_value`` (before normalisation), ``farkas_stationarity``, ``farkas_sign``.
    failures : list of str
        One entry per failed test, naming the tolerance; empty when the certificate checks.
    y, z : float arrays
        The certificate normalised to ``b_eqᵀy + hᵀz = −1`` (unchanged when the value
        is not negative).
    """
    val = float(b_eq @ y + h @ z)
    failures = []
    if not np.isfinite(val) or val >= 0.0:
        failures.append(f"certificate value b'y + h'z = {val:.3g} is not negative")
        return {"farkas_value": val}, failures, y, z
    y, z = y / -val, z / -val
    r = A_eq.T @ y + G.T @ z
    scale = 1.0 + max(inf_norm(abs(A_eq).T @ np.abs(y)), inf_norm(abs(G).T @ np.abs(z)))
    stat = inf_norm(r) / scale
    sign = inf_norm(np.maximum(-z, 0.0)) / (1.0 + inf_norm(z))
    if stat > FARKAS_RTOL:
        failures.append(f"farkas_stationarity {stat:.3g} > FARKAS_RTOL={FARKAS_RTOL:g}")
    if sign > FARKAS_RTOL:
        failures.append(f"farkas_sign {sign:.3g} > FARKAS_RTOL={FARKAS_RTOL:g}")
    return {"farkas_value": val, "farkas_stationarity": stat, "farkas_sign": sign}, failures, y, z


def strict_flex_check(A: sp.csc_matrix, q: np.ndarray) -> tuple[bool, float]:
    """Is q a strict first-order flex, ``Aᵀq > FLEX_RTOL · |A|ᵀ|q|`` on every contact?

    Strictness (Section V.A of Donev et al. 2007: every contact opens, ζ̇ = Aᵀq > 0) is
    tested relative to the size of the terms of each (Aᵀq)_c, so that it is scale-free
    and not fooled by rounding.

    Parameters
    ----------
    A : (N_f, M) sparse matrix
        Rigidity matrix.
    q : (N_f,) float array

    Returns
    -------
    ok : bool
    worst : float
        min_c (Aᵀq)_c / (|A|ᵀ|q|)_c (−inf when some contact has no terms or M = 0).
    """
    r = A.T @ q
    s = abs(A).T @ np.abs(q)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(s > 0, r / s, -np.inf)
    worst = float(np.min(ratio)) if ratio.size else -np.inf
    return worst > FLEX_RTOL, worst
