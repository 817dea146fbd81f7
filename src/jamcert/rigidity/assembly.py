"""Sparse assembly of the rigidity matrix A, the stress matrix H(f) and H_k.

* A = ∇_Q ζ, shape (N_f, M) (Section III.B): column c holds ∇_i ζ_c in particle i's DOF
  rows and ∇_j ζ_c in particle j's, projected on each particle's DOF basis.
* H(f) = Σ_c f_c H_c with H_c the Hessian of ζ_c (Eq. 20), in the same DOFs.
* H_k = k A Aᵀ − H(f) (Section VI.B / VIII.B).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..geometry.contacts import ContactNetwork
from ..geometry.pw import pw_derivatives_batch, raise_for_flags
from ..packing import DOFModel, Packing, dof_model


@dataclass(frozen=True, eq=False)
class RigidSystem:
    """A, the per-contact Hessian blocks and the index maps needed to assemble H(f).

    Attributes
    ----------
    A : scipy.sparse.csc_matrix, (N_f, M)
    blocks : (M, K, K) float array
        Per-contact Hessians in reduced DOFs, K = 2 max_dof; rows/cols padded with zeros.
    index : (M, K) int array
        Global DOF index of each block row (−1 for padding).
    dof : DOFModel
    grad_local, hess_local : arrays
        The unprojected pair derivatives in local coordinates [r_i, φ_i, r_j, φ_j].
    """

    A: sp.csc_matrix
    blocks: np.ndarray
    index: np.ndarray
    dof: DOFModel
    zeta: np.ndarray
    grad_local: np.ndarray
    hess_local: np.ndarray

    @property
    def n_dof(self) -> int:
        return self.dof.n_dof

    @property
    def m(self) -> int:
        return self.A.shape[1]

    def stress_matrix(self, f) -> sp.csr_matrix:
        """H(f) = Σ_c f_c H_c (Eq. 20), symmetric sparse (N_f, N_f)."""
        f = np.asarray(f, dtype=float)
        if f.shape != (self.m,):
            raise ValueError(f"stress_matrix: f must have shape ({self.m},) (got {f.shape})")
        pattern = self._pattern()
        data = np.bincount(pattern["slot"], weights=(self.blocks * f[:, None, None])[pattern["valid"]],
                           minlength=pattern["nnz"])
        return sp.csr_matrix((data, pattern["indices"], pattern["indptr"]), shape=(self.n_dof, self.n_dof))

    def _pattern(self):
        """Sparsity pattern of H(f), computed once: each valid block entry's CSR slot."""
        cached = self.__dict__.get("_hpattern")
        if cached is not None:
            return cached
        m, K, _ = self.blocks.shape
        n = self.n_dof
        rows = np.broadcast_to(self.index[:, :, None], (m, K, K))
        cols = np.broadcast_to(self.index[:, None, :], (m, K, K))
        valid = (rows >= 0) & (cols >= 0)
        keys = rows[valid].astype(np.int64) * max(n, 1) + cols[valid]
        uniq, slot = np.unique(keys, return_inverse=True)
        r = uniq // max(n, 1)
        indptr = np.zeros(n + 1, dtype=np.int64)
        np.cumsum(np.bincount(r, minlength=n), out=indptr[1:])
        pattern = {"valid": valid, "slot": slot, "nnz": uniq.size, "indices": uniq % max(n, 1),
                   "indptr": indptr}
        object.__setattr__(self, "_hpattern", pattern)  # frozen dataclass: cache by hand
        return pattern

    def contact_hessian(self, c) -> sp.csr_matrix:
        """H_c of one contact as an (N_f, N_f) sparse matrix."""
        return _assemble_blocks(self.blocks[c:c + 1], self.index[c:c + 1], self.n_dof)

    def quadratic_forms(self, Qdot) -> np.ndarray:
        """q̇ᵀ H_c q̇ for every contact c (the vector entering LP (18)/(19))."""
        Qdot = np.asarray(Qdot, dtype=float)
        v = np.where(self.index >= 0, Qdot[np.maximum(self.index, 0)], 0.0)
        return np.einsum("ck,ckl,cl->c", v, self.blocks, v)

    def gram(self) -> sp.csr_matrix:
        """A Aᵀ, computed once."""
        cached = self.__dict__.get("_gram")
        if cached is None:
            cached = (self.A @ self.A.T).tocsr()
            object.__setattr__(self, "_gram", cached)
        return cached

    def stiffness_hessian(self, f, k) -> sp.csr_matrix:
        """H_k = k A Aᵀ − H(f) (Section VI.B)."""
        return (k * self.gram() - self.stress_matrix(f)).tocsr()


def _assemble_blocks(blocks, index, n):
    m, K, _ = blocks.shape
    rows = np.broadcast_to(index[:, :, None], (m, K, K))
    cols = np.broadcast_to(index[:, None, :], (m, K, K))
    ok = (rows >= 0) & (cols >= 0)
    H = sp.coo_matrix((blocks[ok], (rows[ok], cols[ok])), shape=(n, n)).tocsr()
    H.sum_duplicates()
    return H


def pair_derivatives(packing: Packing, net: ContactNetwork):
    """ζ, gradient and Hessian of every contact in local coordinates [r_i, φ_i, r_j, φ_j].

    Returns
    -------
    zeta : (M,) float array
    grad : (M, 2 n_l) float array
    hess : (M, 2 n_l, 2 n_l) float array

    Raises
    ------
    InvalidPackingError
        When a contact has coincident centres or its PW λ did not converge (the
        message names the pair).
    """
    P = packing.shape_matrices_inv()
    rA = packing.centers[net.i]
    rB = packing.centers[net.j] + (net.image @ packing.box if packing.periodic else 0.0)
    zeta, lam, grad, hess, flag = pw_derivatives_batch(
        np.ascontiguousarray(rA, dtype=float), np.ascontiguousarray(P[net.i]),
        np.ascontiguousarray(rB, dtype=float), np.ascontiguousarray(P[net.j]),
    )
    raise_for_flags("pair_derivatives", flag, net.i, net.j, net.image)
    return zeta, grad, hess


def assemble(packing: Packing, net: ContactNetwork, dof: DOFModel | None = None) -> RigidSystem:
    """Build A and the per-contact Hessian blocks for ``packing`` and its contacts.

    Parameters
    ----------
    packing : Packing
    net : ContactNetwork
    dof : DOFModel, optional
        Defaults to :func:`jamcert.packing.dof_model` of the packing.
    """
    if dof is None:
        dof = dof_model(packing)
    zeta, grad, hess = pair_derivatives(packing, net)
    m = net.m
    nl = dof.basis.shape[1]
    kmax = max(int(dof.ndof.max()) if dof.ndof.size else 0, 1)
    Ti = dof.basis[net.i][:, :, :kmax]  # (M, nl, kmax)
    Tj = dof.basis[net.j][:, :, :kmax]
    # T = blockdiag(T_i, T_j): (M, 2nl, 2kmax)
    T = np.zeros((m, 2 * nl, 2 * kmax))
    T[:, :nl, :kmax] = Ti
    T[:, nl:, kmax:] = Tj
    g_red = np.einsum("clk,cl->ck", T, grad)
    # Tᵀ H T as two batched matmuls: a 3-operand einsum without `optimize` runs one
    # loop over all five indices (M·(2n_l)⁴ flops: 4.8 s at M = 2.5·10⁴ in 3D)
    blocks = T.transpose(0, 2, 1) @ hess @ T
    blocks = 0.5 * (blocks + blocks.transpose(0, 2, 1))
    ar = np.arange(kmax)
    idx_i = np.where(ar[None, :] < dof.ndof[net.i][:, None], dof.offsets[net.i][:, None] + ar, -1)
    idx_j = np.where(ar[None, :] < dof.ndof[net.j][:, None], dof.offsets[net.j][:, None] + ar, -1)
    index = np.concatenate([idx_i, idx_j], axis=1)
    ok = index >= 0
    cols = np.broadcast_to(np.arange(m)[:, None], index.shape)
    A = sp.coo_matrix((g_red[ok], (index[ok], cols[ok])), shape=(dof.n_dof, m)).tocsc()
    A.sum_duplicates()
    return RigidSystem(A=A, blocks=blocks, index=index, dof=dof, zeta=zeta,
                       grad_local=grad, hess_local=hess)


def balance_defect(A, f) -> float:
    """‖A f‖ / ‖|A| |f|‖: how far f is from a self-stress (A f = 0, Eq. 5), scale-free —
    relative to the sum of the magnitudes that cancel, so an exact self-stress of any
    packing scores at rounding (~1e-16); inf when A f has no terms."""
    f = np.asarray(f, dtype=float)
    den = float(np.linalg.norm(abs(A) @ np.abs(f)))
    return float(np.linalg.norm(A @ f)) / den if den > 0 else np.inf
