"""Self-stress space, floppy modes and the eigen-analysis of H_V and H_k (Section VI.B).

Two routes:

* **dense** (N_f up to a few thousand): one SVD of A gives both null spaces — the
  self-stresses S (null space of A, columns of length M) and the floppy modes V (null
  space of Aᵀ) — with the singular-value gap that separates them from the rest;
* **sparse** (large packings): the smallest eigenvalues of AᵀA by shift-invert for the
  self-stresses, and the eigenvalues of H_k = k A Aᵀ − H(f) nearest a negative shift
  (an LDLᵀ factorisation from qdldl passed as ``OPinv``) for second order.

Both routes report their residuals ‖A S‖, ‖Aᵀ V‖ and ‖VᵀV − I‖.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..tolerances import (
    AUTO_MAX_RTOL,
    BLOCK_EIG_MAX_ITER,
    BLOCK_EIG_RTOL,
    DENSE_EIG_MAX_N,
    MAX_SPARSE_STRESSES,
    MIN_GAP,
    RANK_RTOL,
    SPARSE_EIG_FLOOR,
)


def numerical_rank(s, rank_rtol=None, floor=RANK_RTOL):
    """Rank from descending singular values ``s``: fixed threshold or the gap rule.

    Returns
    -------
    rank : int
    zero_rtol : float
        Largest singular value counted as zero, relative to σ_max (0 if none).
    """
    s = np.asarray(s, dtype=float)
    if s.size == 0 or s[0] == 0:
        return 0, 0.0
    rel = s / s[0]
    rank = int(np.sum(rel > (floor if rank_rtol is None else max(rank_rtol, floor))))
    if rank_rtol is None and rank > 1:
        # the largest drop below AUTO_MAX_RTOL, if it is a real gap
        # candidate cuts k (rank k) at drops below AUTO_MAX_RTOL, the threshold's cut included
        k = np.arange(1, min(rank + 1, s.size))
        ok = rel[k] < AUTO_MAX_RTOL
        if ok.any():
            k = k[ok]
            ratio = rel[k - 1] / np.maximum(rel[k], 1e-300)
            best = int(np.argmax(ratio))
            if ratio[best] >= MIN_GAP:
                rank = int(k[best])
    zero_rtol = float(rel[rank]) if rank < s.size else 0.0
    return rank, zero_rtol


@dataclass(frozen=True, eq=False)
class NullSpaces:
    """Null spaces of the rigidity matrix.

    Attributes
    ----------
    sigma : (min(N_f, M),) float array
        Singular values of A, descending.
    S : (M, n_ss) float array
        Orthonormal self-stress basis (A S ≈ 0).
    V : (N_f, n_floppy) float array
        Orthonormal floppy-mode basis (Aᵀ V ≈ 0).
    gap : float
        Smallest nonzero singular value over the largest zero one (inf if none is zero).
    zero_rtol : float
        Largest singular value counted as zero, relative to σ_max.
    residuals : dict
        ``AS`` = ‖A S‖₂/‖A‖₂, ``AtV`` = ‖Aᵀ V‖₂/‖A‖₂, ``VtV`` = ‖VᵀV − I‖₂.
    """

    sigma: np.ndarray
    S: np.ndarray
    V: np.ndarray
    gap: float
    residuals: dict
    zero_rtol: float = 0.0

    @property
    def n_stresses(self) -> int:
        return self.S.shape[1]

    @property
    def n_floppy(self) -> int:
        return self.V.shape[1]


def null_spaces(A, *, rank_rtol=None) -> NullSpaces:
    """Self-stresses and floppy modes from one dense SVD of ``A`` (N_f × M).

    ``rank_rtol``: singular values below rank_rtol·σ_max are zero; ``None`` applies
    RANK_RTOL and the gap rule of :func:`numerical_rank`.
    """
    Ad = A.toarray() if sp.issparse(A) else np.asarray(A, dtype=float)
    nf, m = Ad.shape
    if nf == 0 or m == 0:
        return NullSpaces(np.zeros(0), np.eye(m), np.eye(nf), np.inf,
                          {"AS": 0.0, "AtV": 0.0, "VtV": 0.0}, 0.0)
    U, s, Wt = sla.svd(Ad, full_matrices=True, lapack_driver="gesdd")
    smax = s[0] if s.size else 0.0
    rank, zero_rtol = numerical_rank(s, rank_rtol)
    S = Wt[rank:].T.copy()
    V = U[:, rank:].copy()
    zero = s[rank:]
    if rank == 0:
        gap = np.inf
    else:
        largest_zero = zero.max() if zero.size else 0.0
        # count structurally missing singular values (M > N_f or N_f > M) as exact zeros
        gap = np.inf if largest_zero == 0 else s[rank - 1] / largest_zero
    norm = smax if smax > 0 else 1.0
    res = {
        "AS": float(np.linalg.norm(Ad @ S, 2) / norm) if S.size else 0.0,
        "AtV": float(np.linalg.norm(Ad.T @ V, 2) / norm) if V.size else 0.0,
        "VtV": float(np.linalg.norm(V.T @ V - np.eye(V.shape[1]), 2)) if V.size else 0.0,
    }
    return NullSpaces(sigma=s, S=S, V=V, gap=float(gap), residuals=res, zero_rtol=zero_rtol)


def projected_stress(V, H) -> np.ndarray:
    """H_V = Vᵀ H V (symmetrised), the stress matrix on the floppy modes (Sec. V.B)."""
    HV = V.T @ (H @ V)
    return 0.5 * (HV + HV.T)


def ldl_inverse_operator(M, shift):
    """LinearOperator applying (M − shift·I)⁻¹ through a qdldl LDLᵀ factorisation.

    qdldl (AMD ordering, no pivoting) had ~7× less fill than SuperLU on H_k at
    N_f = 6·10⁴ (docs/architecture.md); it needs the matrix quasi-definite, which holds for
    H_k − σI with σ below its spectrum, the only way it is used here.
    """
    import qdldl

    n = M.shape[0]
    K = sp.triu((M - shift * sp.identity(n, format="csc")).tocsc(), format="csc")
    solver = qdldl.Solver(K, upper=True)
    return spla.LinearOperator((n, n), matvec=solver.solve, dtype=float)


def smallest_eigs_shift_invert(M, k=6, shift=-1.0, tol=0.0):
    """The ``k`` eigenvalues of symmetric sparse ``M`` nearest ``shift`` (shift-invert).

    Never shift exactly onto an eigenvalue; a negative shift below a PSD-ish spectrum
    converges fast (paper Sec. VI.B used −1).
    """
    n = M.shape[0]
    if n <= DENSE_EIG_MAX_N or k >= n - 1:
        w, v = np.linalg.eigh(M.toarray() if sp.issparse(M) else M)
        k = max(min(k, n), 1)
        return w[:k], v[:, :k]
    op = ldl_inverse_operator(M, shift)
    # a fixed start vector: ARPACK's default is random, which made the run (and, on the
    # 40×40 lattice's 76-fold zero eigenvalue of AᵀA, its convergence) vary between runs
    v0 = np.random.default_rng(0).standard_normal(n)
    w, v = spla.eigsh(M, k=k, sigma=shift, which="LM", OPinv=op, tol=tol, v0=v0)
    order = np.argsort(w)
    return w[order], v[:, order]


def block_shift_invert(M, k, shift, *, rtol=BLOCK_EIG_RTOL, max_iter=BLOCK_EIG_MAX_ITER,
                       zero_tol=None):
    """The ``k`` eigenpairs of symmetric sparse ``M`` nearest ``shift`` by block inverse
    (subspace) iteration with Rayleigh–Ritz, for a cluster of equal eigenvalues.

    Single-vector Lanczos (ARPACK) finds a multiple eigenvalue one copy per restart: on the
    76- and 80-fold zero eigenvalue of AᵀA (40×40 frozen and periodic lattices) it stopped
    with "no convergence" after 3·10⁴ iterations.  A block of p = k + max(8, k/8) vectors
    takes the whole cluster at once: each step applies (M − σI)⁻¹ (one qdldl LDLᵀ, as
    `ldl_inverse_operator`) to the block, orthonormalises it and solves the small
    eigenproblem; it stops when every wanted Ritz pair has ‖Mx − θx‖ ≤ rtol·‖M‖₁ or after
    ``max_iter`` steps.  With ``zero_tol`` (a null space is wanted) it stops as soon as the
    Ritz pairs with θ ≤ zero_tol and the next one have converged: the rest of the k are not
    needed, and they converge slowly where the spectrum above the gap is clustered
    (measured 34 s instead of 2 s on the periodic 20×20 lattice).  Ritz values are upper
    bounds on the eigenvalues they approximate (Cauchy interlacing), the eigenvectors
    orthonormal.
    """
    import qdldl

    n = M.shape[0]
    k = max(1, min(k, n))
    if n <= DENSE_EIG_MAX_N or k >= n - 1:
        w, v = np.linalg.eigh(M.toarray() if sp.issparse(M) else M)
        return w[:k], v[:, :k]
    p = min(n, k + max(8, k // 8))
    K = sp.triu((M - shift * sp.identity(n, format="csc")).tocsc(), format="csc")
    solver = qdldl.Solver(K, upper=True)
    scale = float(abs(M).sum(axis=0).max())
    X = np.random.default_rng(0).standard_normal((n, p))
    for _ in range(max_iter):
        Q, _ = np.linalg.qr(np.column_stack([solver.solve(X[:, j]) for j in range(p)]))
        MQ = M @ Q
        theta, W = np.linalg.eigh(0.5 * (Q.T @ MQ + MQ.T @ Q))
        X = Q @ W
        res = np.linalg.norm(MQ @ W[:, :k] - X[:, :k] * theta[:k], axis=0)
        need = k if zero_tol is None else min(k, int(np.sum(theta[:k] <= zero_tol)) + 1)
        if np.all(res[:need] <= rtol * scale):
            break
    return theta[:k], X[:, :k]


def self_stresses_sparse(A, k=4, shift=-1e-8):
    """Smallest eigenpairs of AᵀA (M × M): near-zero ones are self-stresses."""
    AtA = (A.T @ A).tocsc()
    scale = abs(AtA).sum(axis=0).max() if AtA.nnz else 1.0
    return smallest_eigs_shift_invert(AtA / scale, k=k, shift=shift)


def ldl_inertia(M, shift=0.0):
    """Number of eigenvalues of symmetric ``M`` below ``shift`` (Sylvester's law on LDLᵀ).

    qdldl factors without pivoting; a zero or non-finite pivot means the count cannot be
    trusted and ``None`` is returned.  This is a floating-point test, not a proof.
    """
    import qdldl

    n = M.shape[0]
    K = sp.triu((M - shift * sp.identity(n, format="csc")).tocsc(), format="csc")
    try:
        d = qdldl.Solver(K, upper=True).factors()[1]
    except Exception:  # qdldl raises on a zero pivot
        return None
    if not np.all(np.isfinite(d)) or np.any(d == 0):
        return None
    return int(np.sum(d < 0))


@dataclass(frozen=True, eq=False)
class SparseSpectrum:
    """Self-stresses from the smallest eigenpairs of AᵀA (the large-packing route)."""

    eigenvalues: np.ndarray  # smallest eigenvalues of AᵀA / ‖AᵀA‖, ascending
    S: np.ndarray  # (M, n_ss) self-stress basis
    sigma_max: float
    gap: float
    complete: bool  # False when every computed eigenvalue was zero (more may exist)
    zero_rtol: float = 0.0



def sparse_zero_floor(rank_rtol=None) -> float:
    """σ/σ_max at or below which the sparse route counts a singular value as zero (before
    the gap rule): ``rank_rtol`` if given, never below RANK_RTOL nor √SPARSE_EIG_FLOOR,
    what AᵀA resolves."""
    return max(RANK_RTOL, float(np.sqrt(SPARSE_EIG_FLOOR)), rank_rtol or 0.0)


def sigma_max_estimate(AtA, iters=60):
    """σ_max of A from power iteration on AᵀA (a lower bound, within ~1e-3 after 60 steps
    on packing matrices; svds took 4.4 s at N_f = 3·10⁴ for the same normalisation)."""
    x = np.random.default_rng(0).standard_normal(AtA.shape[0])
    x /= np.linalg.norm(x)
    lam = 0.0
    for _ in range(iters):
        y = AtA @ x
        lam = float(x @ y)
        ny = np.linalg.norm(y)
        if ny == 0:
            return 1.0
        x = y / ny
    return float(np.sqrt(max(lam, 1e-300)))


def sparse_self_stresses(A, *, rank_rtol=None, k=6) -> SparseSpectrum:
    """Self-stress space of a large A from shift-invert eigenpairs of AᵀA (Sec. VI.B).

    Singular values below ``max(rank_rtol, 1e-7)·σ_max`` count as zero (see
    `SPARSE_EIG_FLOOR`); ``complete`` is False when all ``k`` computed ones were zero.
    """
    m = A.shape[1]
    AtA = (A.T @ A).tocsc()
    smax = sigma_max_estimate(AtA)
    AtA = AtA / smax**2
    floor = sparse_zero_floor()
    first = True
    while True:
        k = min(k, m - 1) if m > 1 else 1
        # a small negative shift keeps AᵀA − σI positive definite for the LDLᵀ factorisation;
        # once k eigenvalues were all zero, the null space is a cluster: block iteration
        if first:
            w, v = smallest_eigs_shift_invert(AtA, k=k, shift=-1e-6)
        else:
            w, v = block_shift_invert(AtA, k, -1e-6, zero_tol=sparse_zero_floor(rank_rtol) ** 2)
        first = False
        w = np.maximum(w, 0.0)
        sv = np.sqrt(w)[::-1]  # descending singular values of the computed part (σ/σ_max)
        rank_part, _ = numerical_rank(np.concatenate([[1.0], sv]), rank_rtol, floor)
        nzero = sv.size - (rank_part - 1)
        zero = np.arange(sv.size) < nzero  # w is ascending: the first nzero are zero
        if (~zero).any() or k >= min(m - 1, MAX_SPARSE_STRESSES) or m <= 1:
            break
        k *= 4
    S = v[:, zero]
    nz = np.sqrt(w[~zero])
    gap = float(nz.min() / max(np.sqrt(w[zero]).max(), 1e-300)) if zero.any() and nz.size else np.inf
    zr = float(np.sqrt(w[zero]).max()) if zero.any() else 0.0
    return SparseSpectrum(eigenvalues=w, S=S, sigma_max=smax, gap=gap, complete=bool((~zero).any()),
                          zero_rtol=zr)
