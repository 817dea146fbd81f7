"""Sparse symmetric (indefinite) solves: AMD-ordered LDLᵀ with iterative refinement.

The snap's Newton systems (the KKT matrix of docs/snap.md, the augmented Gauss–Newton
system, AᵀA) are symmetric and indefinite.  SuperLU orders them by COLAMD on the
unsymmetric pattern and pivots for stability, which fills them in nearly densely: one
factorisation of the KKT matrix of 1000 MD spheres (5,839 unknowns) took 26.7 s with
11·10⁶ nonzeros in L + U.  QDLDL (the LDLᵀ of OSQP, the ``qdldl`` package) orders by AMD
on the symmetric pattern and does not pivot: 0.33 s on the same matrix.  Without
pivoting it is accurate only for quasi-definite matrices, so every solve is refined
against K itself and accepted only at a backward error of ``LDL_BACKWARD_RTOL``.  A zero
pivot or a refinement that falls short gets a second factorisation of K + δ S (static
regularisation, S = sign(diag K)), again refined against K itself; only then, and only
up to ``LDL_PIVOTED_MAX_N`` unknowns, SuperLU (partial pivoting).  Beyond that size a
system neither attempt solves is reported numerically singular (cond(K) ≳ 1/δ).
May import: errors, tolerances.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..tolerances import (
    LDL_BACKWARD_RTOL,
    LDL_PIVOTED_MAX_N,
    LDL_REFINE_STEPS,
    LDL_REGULARISATION,
)


def backward_error(K, x, b, knorm=None) -> float:
    """‖b − K x‖∞ / (‖K‖∞ ‖x‖∞ + ‖b‖∞): the normwise backward error of x (0 for b = 0)."""
    knorm = spla.norm(K, np.inf) if knorm is None else knorm
    r = np.abs(b - K @ x).max(initial=0.0)
    den = knorm * np.abs(x).max(initial=0.0) + np.abs(b).max(initial=0.0)
    return float(r / den) if den > 0 else 0.0


def _refined(K, b, solve, steps, knorm):
    """x from ``solve`` with up to ``steps`` refinement steps; (x, backward error).
    ``knorm`` is ‖K‖∞ (computed once per `solve_symmetric`)."""
    x = solve(b)
    err = backward_error(K, x, b, knorm) if np.all(np.isfinite(x)) else np.inf
    for _ in range(steps):
        if err <= LDL_BACKWARD_RTOL:
            break
        x2 = x + solve(b - K @ x)
        err2 = backward_error(K, x2, b, knorm) if np.all(np.isfinite(x2)) else np.inf
        if not err2 < err:
            break
        x, err = x2, err2
    return x, err


def _ldl(K):
    """QDLDL's factorisation of the symmetric K (its upper triangle), or None."""
    try:
        import qdldl

        return qdldl.Solver(sp.triu(K, format="csc"))
    except (ImportError, ValueError, RuntimeError):  # missing, or a zero pivot
        return None


def solve_symmetric(K, b) -> np.ndarray:
    """Solve K x = b for a sparse symmetric K (module docstring).

    Parameters
    ----------
    K : (n, n) sparse, symmetric
    b : (n,) float array

    Returns
    -------
    (n,) float array
        With a backward error ≤ ``LDL_BACKWARD_RTOL`` when an LDLᵀ attempt reached it;
        otherwise (n ≤ ``LDL_PIVOTED_MAX_N``) SuperLU's refined answer.

    Raises
    ------
    RuntimeError
        K is singular: exactly (SuperLU's "Factor is exactly singular"), or numerically
        (n > ``LDL_PIVOTED_MAX_N`` and neither LDLᵀ attempt reached the backward error).
    """
    K = sp.csc_matrix(K)
    b = np.asarray(b, dtype=float)
    knorm = float(spla.norm(K, np.inf))
    best = np.inf
    lf = _ldl(K)
    if lf is not None:
        x, best = _refined(K, b, lf.solve, LDL_REFINE_STEPS, knorm)
        if best <= LDL_BACKWARD_RTOL:
            return x
    diag = K.diagonal()
    delta = LDL_REGULARISATION * max(knorm, 1e-300)
    lf = _ldl(K + sp.diags(np.where(diag < 0, -delta, delta), format="csc"))
    if lf is not None:
        x, err = _refined(K, b, lf.solve, LDL_REFINE_STEPS, knorm)
        best = min(best, err)
        if err <= LDL_BACKWARD_RTOL:
            return x
    if K.shape[0] > LDL_PIVOTED_MAX_N:
        raise RuntimeError(f"numerically singular: the regularised LDLᵀ (δ = "
                           f"{LDL_REGULARISATION:g} ‖K‖) refines to a backward error of "
                           f"{best:.2g} > {LDL_BACKWARD_RTOL:g} ({K.shape[0]} unknowns)")
    lu = spla.splu(K)
    x, _ = _refined(K, b, lu.solve, 1, knorm)
    return x
