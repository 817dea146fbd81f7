"""The verified-solve layer: every optimisation jamcert runs goes through here.

One table of backends (names, default options, status maps), one retry rule, one
statistics record, and the re-checks that turn a backend's answer into a jamcert
status.  The paper's LPs (`jamcert.opt.lp`), the pre-stress SDP (`jamcert.opt.sdp`) and
the snap's QPs (`jamcert.snap.sqp`) call these functions; none talks to a solver itself.
May import: errors, tolerances.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

#: Backends that solve the LPs (``certify(solver=...)``, ``jamcert certify --solver``).
LP_SOLVERS = ("clarabel", "highs", "osqp", "scs")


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
    status = {"Solved": "optimal", "AlmostSolved": "inaccurate"}.get(backend, "error")
    x = z = None
    if status != "error":
        x = np.asarray(sol.x, dtype=float)
        z = np.maximum(np.asarray(sol.z, dtype=float), 0.0)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(z))):
            status, x, z = "error", None, None
    return QPResult(status, x, z, backend, time.perf_counter() - t0)
