"""Rigorous radii of A and of the per-contact Hessian blocks from the stored geometry.

:func:`derivative_radii` returns entrywise radii ``A_rad`` (sparsity of ``system.A``) and
``blocks_rad`` (shape of ``system.blocks``) such that the exact derivatives of ζ — at
the exact maximiser λ\\* of the exact stored geometry, projected on the exact DOF bases
— lie in ``[float ± radius]``.  Pass them to
:func:`jamcert.verify.prove_jammed` (``A_rad=..., blocks_rad=...``) so that the proof
covers H_k = k A Aᵀ − H(f) of the stored packing, not only the rounded matrices.
The method is in :mod:`jamcert.verify.pw_interval` and ``docs/verify_geometry.md``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import EnclosureError
from ..packing import Shape, symmetry_axis_index
from ..tolerances import BASIS_MATCH_TOL
from .pw_interval import (
    IV_LAMBDA_FLOAT,
    IV_NAN,
    IV_NEWTON,
    IV_OK,
    IV_SINGULAR,
    iv_rotations,
    iv_separations,
    iv_shape_matrices,
    reduced_enclosure_batch,
    sum_radii_sorted,
)

__all__ = ["DerivativeEnclosure", "derivative_enclosure", "derivative_radii", "EnclosureError"]

_FLAG_TEXT = {
    IV_LAMBDA_FLOAT: "the float PW λ failed (coincident centres or no convergence)",
    IV_NEWTON: "interval Newton could not enclose λ*",
    IV_SINGULAR: "Y(λ) or F''(λ) could not be shown nonsingular / negative in intervals",
    IV_NAN: "a non-finite value appeared in the enclosure",
}



@dataclass(frozen=True, eq=False)
class DerivativeEnclosure:
    """Result of :func:`derivative_enclosure`.

    Attributes
    ----------
    A_rad : scipy.sparse.csc_matrix, (N_f, M)
        Entrywise radius of ``system.A`` (same sparsity).
    blocks_rad : (M, K, K) float array
        Entrywise radius of ``system.blocks`` (zero on padding).
    lam : (M, 2) float array
        Enclosure [lo, hi] of λ\\* of every contact.
    rel_width_A, rel_width_blocks : float
        max radius / max |entry| over A and over the blocks.
    seconds : float
    """

    A_rad: sp.csc_matrix
    blocks_rad: np.ndarray
    lam: np.ndarray
    rel_width_A: float
    rel_width_blocks: float
    seconds: float


def _dyadic(x):
    """Integers (object array) I and exponents t with x = I·2^t exactly, elementwise."""
    m, e = np.frexp(np.asarray(x, dtype=np.float64))
    mant = (m * 2.0**53).astype(np.int64)  # exact: a binary64 significand has 53 bits
    return mant.astype(object), e.astype(np.int64) - 53


def _common_scale(x):
    """Per row: integers X (object) and an exponent t with x[p, k] = X[p, k]·2^t[p] exactly."""
    mant, t = _dyadic(x)
    tmin = t.min(axis=1)
    shift = (t - tmin[:, None]).astype(object)
    return mant * (2 ** shift), tmin


def exact_shape_matrices_3d(semiaxes, quaternions):
    """Enclosures of X⁻¹ = R diag(a²) Rᵀ, R the rotation of q/|q|, with ≤ 2-ulp widths.

    P is a rational function of the stored floats: with q = Q·2^t (integers Q),
    S = |Q|², R = (S I + 2 M(Q)) / S and a = A·2^u,
    P_ij = 2^{2u} Σ_k A_k² (S δ_ik + 2M_ik)(S δ_jk + 2M_jk) / S².  Numerator and
    denominator are computed exactly with Python integers; Python's int / int is
    correctly rounded, and the result is widened by one ulp on each side unless the
    rounded value is exact.  (Interval evaluation of the same formula gave 10–20 ulp,
    which the PW formulas amplify by cond(Y)²; see docs/verify_geometry.md.)

    Returns
    -------
    (N, 3, 3, 2) float array
    """
    Q, _ = _common_scale(quaternions)  # the scale of q cancels in R
    A, u = _common_scale(semiaxes)
    w, x, y, z = Q[:, 0], Q[:, 1], Q[:, 2], Q[:, 3]
    S = w * w + x * x + y * y + z * z
    M = [
        [-(y * y + z * z), x * y - w * z, x * z + w * y],
        [x * y + w * z, -(x * x + z * z), y * z - w * x],
        [x * z - w * y, y * z + w * x, -(x * x + y * y)],
    ]
    Rn = [[2 * M[i][j] + (S if i == j else 0) for j in range(3)] for i in range(3)]
    A2 = A * A
    den = S * S
    twou = (2 * u).astype(object)
    den_s = np.where(twou < 0, den * (2 ** np.maximum(-twou, 0)), den)
    n = quaternions.shape[0]
    P = np.empty((n, 3, 3, 2))
    for i in range(3):
        for j in range(i, 3):
            num = sum(A2[:, k] * Rn[i][k] * Rn[j][k] for k in range(3))
            num = np.where(twou > 0, num * (2 ** np.maximum(twou, 0)), num)
            f = np.array([nu / de for nu, de in zip(num, den_s, strict=True)], dtype=np.float64)
            exact = np.array([_is_exact(fv, nu, de) for fv, nu, de in zip(f, num, den_s, strict=True)],
                             dtype=bool)
            lo = np.where(exact, f, np.nextafter(f, -np.inf))
            hi = np.where(exact, f, np.nextafter(f, np.inf))
            P[:, i, j, 0], P[:, i, j, 1] = lo, hi
            P[:, j, i, 0], P[:, j, i, 1] = lo, hi
    return P


def _is_exact(f, num, den):
    p, q = float(f).as_integer_ratio()
    return p * den == q * num


def interval_inputs(packing):
    """Interval rotations (N, d, d, 2) and shape matrices X⁻¹ (N, d, d, 2) of ``packing``.

    3D shape matrices come from :func:`exact_shape_matrices_3d` (≤ 2 ulp); 2D ones from
    the interval cos/sin of :func:`jamcert.verify.pw_interval.iv_cos_sin`.
    """
    ori = np.ascontiguousarray(packing.orientations, dtype=np.float64)
    if packing.dim == 2:
        ori = ori.reshape(-1, 1)
    R, flag = iv_rotations(packing.dim, ori)
    if np.any(flag):
        k = int(np.flatnonzero(flag)[0])
        raise EnclosureError(
            f"derivative_radii: orientations[{k}] = {packing.orientations[k]!r} is out of the "
            "range of the rigorous cos/sin (|θ| < 1e6)"
        )
    semi = np.ascontiguousarray(packing.semiaxes, dtype=np.float64)
    if packing.dim == 3:
        P = exact_shape_matrices_3d(semi, ori)
    else:
        P = iv_shape_matrices(R, semi)
    return R, P


def interval_bases(packing, dof, R):
    """The DOF bases of ``dof`` as intervals (N, n_local, max_dof, 2).

    Selections (translations, ellipse/ellipsoid rotations) are exact; a spheroid's two
    rotation columns are the lab axes R e_m ⟂ its symmetry axis, taken from the interval
    rotation ``R`` of the normalised stored quaternion.
    """
    basis = np.ascontiguousarray(dof.basis, dtype=np.float64)
    out = np.stack([basis, basis], axis=-1)
    if packing.dim != 3:
        return out
    d = packing.dim
    sph = np.flatnonzero((packing.shapes == Shape.SPHEROID) & (dof.ndof > 0))
    if sph.size == 0:
        return out
    sym = symmetry_axis_index(packing.semiaxes)[sph]
    nd = dof.ndof[sph]
    for off in (1, 2):  # rotation columns nd − 2, nd − 1 are R e_m, m = k + 1, k + 2 (mod 3)
        c = nd - 3 + off
        m = (sym + off) % 3
        col = R[sph, :, m, :]  # (S, 3, 2)
        mid = 0.5 * (col[..., 0] + col[..., 1])
        fcol = basis[sph, :, c]  # (S, n_local)
        bad = (np.abs(fcol[:, d:] - mid) > BASIS_MATCH_TOL).any(axis=1) | (fcol[:, :d] != 0).any(axis=1)
        if bad.any():
            q = int(np.flatnonzero(bad)[0])
            raise EnclosureError(
                f"derivative_radii: DOF basis column {int(c[q])} of spheroid {int(sph[q])} is not the "
                f"lab axis R e_{int(m[q])} (basis {fcol[q].tolist()})"
            )
        out[sph, d:, c, :] = col
    return out


def derivative_enclosure(packing, net, system) -> DerivativeEnclosure:
    """Rigorous radii of ``system.A`` and ``system.blocks`` for the stored geometry.

    Parameters
    ----------
    packing : Packing
        The stored geometry; its float centres, semiaxes and orientations are taken as
        exact numbers (2D angles θ; 3D quaternions q, describing the rotation of q/|q|).
    net : ContactNetwork
        The contacts (i, j, image) of ``system``.
    system : RigidSystem
        From :func:`jamcert.rigidity.assemble` on ``packing`` and ``net``.

    Returns
    -------
    DerivativeEnclosure

    Raises
    ------
    EnclosureError
        When some contact cannot be enclosed (the message names it and the reason).
    """
    t0 = time.perf_counter()
    m = net.m
    blocks = np.ascontiguousarray(system.blocks, dtype=np.float64)
    index = np.ascontiguousarray(system.index, dtype=np.int64)
    if blocks.shape[0] != m or index.shape[0] != m:
        raise ValueError(
            f"derivative_radii: system has {blocks.shape[0]} contacts but net has {m}"
        )
    R, P = interval_inputs(packing)
    d = packing.dim
    box = np.zeros((d, d)) if packing.box is None else np.ascontiguousarray(packing.box, dtype=np.float64)
    r = iv_separations(
        np.ascontiguousarray(packing.centers, dtype=np.float64),
        np.ascontiguousarray(net.i, dtype=np.int64),
        np.ascontiguousarray(net.j, dtype=np.int64),
        np.ascontiguousarray(net.image, dtype=np.int64).reshape(m, d),
        box,
    )
    basis = interval_bases(packing, system.dof, R)
    kmax = blocks.shape[1] // 2
    if basis.shape[2] < kmax:
        pad = np.zeros(basis.shape[:2] + (kmax - basis.shape[2], 2))
        basis = np.concatenate([basis, pad], axis=2)
    basis = np.ascontiguousarray(basis[:, :, :kmax, :])
    lam0 = np.ascontiguousarray(net.lam, dtype=np.float64)
    g_lo, g_hi, blocks_rad, lam, flag = reduced_enclosure_batch(
        r, P, np.ascontiguousarray(net.i, dtype=np.int64), np.ascontiguousarray(net.j, dtype=np.int64),
        lam0, basis, index, blocks,
    )
    bad = np.flatnonzero(flag != IV_OK)
    if bad.size:
        c = int(bad[0])
        raise EnclosureError(
            f"derivative_radii: contact {c} (particles {int(net.i[c])}, {int(net.j[c])}, image "
            f"{np.asarray(net.image[c]).tolist()}): {_FLAG_TEXT.get(int(flag[c]), 'failed')} "
            f"({bad.size} contact(s) failed)"
        )
    A_rad = _a_radii(system.A, index, g_lo, g_hi)
    if not (np.all(np.isfinite(A_rad.data)) and np.all(np.isfinite(blocks_rad))):
        raise EnclosureError("derivative_radii: a radius is not finite (overflow in the enclosure)")
    amax = float(np.abs(system.A.data).max()) if system.A.nnz else 0.0
    bmax = float(np.abs(blocks).max()) if blocks.size else 0.0
    rel_a = float(A_rad.data.max()) / amax if A_rad.nnz and amax > 0 else 0.0
    rel_b = float(blocks_rad.max()) / bmax if blocks.size and bmax > 0 else 0.0
    return DerivativeEnclosure(
        A_rad=A_rad, blocks_rad=blocks_rad, lam=lam, rel_width_A=rel_a, rel_width_blocks=rel_b,
        seconds=time.perf_counter() - t0,
    )


def _a_radii(A, index, g_lo, g_hi):
    """Radii of A's entries: interval sums of the reduced gradients over duplicate DOFs."""
    A = sp.csc_matrix(A, dtype=np.float64, copy=True)
    A.sum_duplicates()
    A.sort_indices()
    n, m = A.shape
    ok = index >= 0
    cols = np.broadcast_to(np.arange(m, dtype=np.int64)[:, None], index.shape)[ok]
    keys = cols * n + index[ok]
    order = np.argsort(keys, kind="stable")
    keys = np.ascontiguousarray(keys[order])
    lo = np.ascontiguousarray(g_lo[ok][order])
    hi = np.ascontiguousarray(g_hi[ok][order])
    akeys = np.repeat(np.arange(m, dtype=np.int64), np.diff(A.indptr)) * n + A.indices.astype(np.int64)
    rad = sum_radii_sorted(keys, lo, hi, np.ascontiguousarray(akeys), np.ascontiguousarray(A.data))
    if np.any(rad < 0):
        k = int(np.flatnonzero(rad < 0)[0])
        raise EnclosureError(
            f"derivative_radii: A has an entry at (row {int(akeys[k] % n)}, col {int(akeys[k] // n)}) "
            "that no contact gradient produces"
        )
    uk = np.unique(keys)
    if uk.size != akeys.size or np.any(uk != np.sort(akeys)):
        raise EnclosureError("derivative_radii: some contact gradient entry is missing from A")
    return sp.csc_matrix((rad, A.indices.copy(), A.indptr.copy()), shape=A.shape)


def derivative_radii(packing, net, system):
    """Entrywise radii ``(A_rad, blocks_rad)`` of ``system.A`` and ``system.blocks``.

    Shorthand for :func:`derivative_enclosure`; see there.

    Returns
    -------
    A_rad : scipy.sparse.csc_matrix, (N_f, M)
        Same sparsity as ``system.A``.
    blocks_rad : (M, K, K) float array
        Same shape as ``system.blocks``.
    """
    enc = derivative_enclosure(packing, net, system)
    return enc.A_rad, enc.blocks_rad
