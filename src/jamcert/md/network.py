"""Contact network and forces from collision statistics (Donev et al. 2007, Sec. VI.B).

At the final (jammed) state the engine runs at fixed density (g = 0) and logs every
collision: the pair, its impulse J and the centre-to-centre vector r_AB.  Pairs in
contact collide far more often than the others (their collision rate grows like the
reduced pressure); the contacts are the pairs above the widest gap of the
distribution of log collision counts.  The time-averaged momentum transfer of a
contact is its Euclidean force f_E; in the certifier's PW scaling (A has columns ∇ζ)
the force is f = f_E / |∇_{r_B} ζ| (for spheres = (r·n) f_E / 2), normalised to mean 1.
"""

from __future__ import annotations

import numpy as np

from ..geometry.contacts import canonical_pairs
from ..geometry.pw import pw_derivatives
from ..packing import n_rotations
from ..tolerances import COUNT_GAP_RATIO, MD_DENSE_SVD_MAX


def aggregate_collisions(log_i, log_f, centers, box):
    """Collision counts and momentum transfer per (i, j, image) at the final positions.

    Parameters
    ----------
    log_i : (L, 2) int array
        Colliding particles (A, B).
    log_f : (L, 1 + d) float array
        Impulse J and r_AB = r_B(image) − r_A at the collision.
    centers : (N, d) float array
        Final centres (in the primary cell when periodic).
    box : (d, d) float array or None

    Returns
    -------
    pairs : (P, 2) int array, images : (P, d) int array, counts : (P,) int array,
    impulse : (P,) float array
    """
    d = centers.shape[1]
    if log_i.shape[0] == 0:
        return (np.zeros((0, 2), np.int64), np.zeros((0, d), np.int64), np.zeros(0, np.int64),
                np.zeros(0))
    i = log_i[:, 0].copy()
    j = log_i[:, 1].copy()
    r = log_f[:, 1:]
    J = log_f[:, 0]
    if box is not None:
        # image n with r_j + n Λ − r_i ≈ r_AB (particles barely move at jamming)
        img = np.rint((r - (centers[j] - centers[i])) @ np.linalg.inv(box)).astype(np.int64)
    else:
        img = np.zeros((i.shape[0], d), dtype=np.int64)
    i, j, img = canonical_pairs(i, j, img)
    key = np.concatenate([i[:, None], j[:, None], img], axis=1)
    uniq, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    impulse = np.bincount(inv, weights=J, minlength=uniq.shape[0])
    return uniq[:, :2], uniq[:, 2:], counts.astype(np.int64), impulse



def split_by_count_gap(counts, ratio=COUNT_GAP_RATIO):
    """Contacts from collision counts: the pairs above the widest gap of log(count).

    The gap is used only when it spans a factor ≥ ``ratio``; otherwise every pair that
    collided is a contact (at high pressure non-contacts essentially never collide).

    Returns
    -------
    (P,) bool array
    """
    c = np.asarray(counts, dtype=float)
    if c.size == 0:
        return np.zeros(0, dtype=bool)
    lc = np.sort(np.log(c))[::-1]
    if lc.size == 1 or lc[0] == lc[-1]:
        return np.ones(c.size, dtype=bool)
    gaps = lc[:-1] - lc[1:]
    k = int(np.argmax(gaps))
    if gaps[k] < np.log(ratio):
        return np.ones(c.size, dtype=bool)
    thresh = 0.5 * (lc[k] + lc[k + 1])
    return np.log(c) > thresh


def pw_force_scale(packing, ci, cj, img):
    """|∇_{r_B} ζ| per contact: the factor from Euclidean to PW-scaled forces."""
    P = packing.shape_matrices_inv()
    out = np.empty(ci.shape[0])
    box = packing.box
    d = packing.dim
    for k in range(ci.shape[0]):
        rA = packing.centers[ci[k]]
        rB = packing.centers[cj[k]] + (img[k] @ box if box is not None else 0.0)
        _, _, grad, _, _ = pw_derivatives(np.ascontiguousarray(rA), P[ci[k]],
                                          np.ascontiguousarray(rB), P[cj[k]], -1.0)
        nr = n_rotations(d)
        gB = grad[d + nr: 2 * d + nr]
        out[k] = np.linalg.norm(gB)
    return out


def self_stress_agreement(packing, forces):
    """Compare MD forces with the rigidity matrix: ‖A f‖/‖f‖ and |cos| with the null vector.

    Returns a dict with ``residual`` = ‖A f‖ / ‖f‖, ``residual_rel`` = ‖A f‖ / ‖|A| f‖
    (scale-free), ``correlation`` = |⟨f, u⟩| / (‖f‖ ‖u‖) with u the right singular
    vector of A of the smallest singular value, and ``sigma_min`` (None when M is too
    large for a dense SVD).
    """
    from ..geometry.contacts import contact_network
    from ..rigidity.assembly import assemble

    net = contact_network(packing, tol=1.0, check_overlaps=False)
    A = assemble(packing, net).A
    f = np.asarray(forces, dtype=float)
    Af = A @ f
    res = float(np.linalg.norm(Af) / np.linalg.norm(f))
    res_rel = float(np.linalg.norm(Af) / np.linalg.norm(abs(A) @ f))
    out = {"residual": res, "residual_rel": res_rel, "correlation": None, "sigma_min": None}
    if A.shape[1] <= MD_DENSE_SVD_MAX and A.shape[0] > 0:
        _, s, vt = np.linalg.svd(A.toarray(), full_matrices=True)
        u = vt[-1]
        out["correlation"] = float(abs(u @ f) / np.linalg.norm(f))
        out["sigma_min"] = float(s[-1]) if s.size == A.shape[1] else 0.0
    return out
