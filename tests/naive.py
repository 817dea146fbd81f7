"""Slow, independent references shared by all tests (as stumpy's tests/naive.py).

Nothing here uses jamcert's neighbour search, contact detection, DOF expansion or mover:
pairs are enumerated by brute force over images, rotations go through scipy's expm, and
pairs are put in order by a rule written out here.  The only jamcert call is the scalar
PW contact function `pw_contact` (itself tested against independent numpy/scipy Newton
in test_pw.py).
"""

import itertools

import numpy as np
import scipy.linalg as sla

from jamcert.geometry.pw import pw_contact
from jamcert.packing import matrix_to_quaternion


def naive_canonical(i, j, n):
    """(i, j, image) in standard order: i ≤ j; a self-image keeps the lexicographically
    positive image (seen from j, the pair (i, j, n) is (j, i, −n))."""
    n = tuple(int(v) for v in n)
    if i > j or (i == j and n < tuple(-v for v in n)):
        return (int(j), int(i), tuple(-v for v in n))
    return (int(i), int(j), n)


def naive_pair_zetas(p, reach=1, cutoff=None, skip_frozen_pairs=False):
    """ζ of every pair and periodic image (|n_k| ≤ reach), keyed by `naive_canonical`.

    ``cutoff`` (a multiple of the pair's bounding radii sum) skips far pairs, whose ζ is
    large and irrelevant for contact and overlap checks.
    """
    P = p.shape_matrices_inv()
    images = (list(itertools.product(range(-reach, reach + 1), repeat=p.dim)) if p.periodic
              else [(0,) * p.dim])
    out = {}
    for i in range(p.n):
        for j in range(i, p.n):
            if skip_frozen_pairs and p.frozen[i] and p.frozen[j]:
                continue
            for n in images:
                if i == j and not any(n):
                    continue
                key = naive_canonical(i, j, n)
                if key in out:
                    continue
                rB = p.centers[j] + (np.array(n) @ p.box if p.periodic else 0.0)
                if cutoff is not None and (np.linalg.norm(rB - p.centers[i])
                                           > cutoff * (p.bounding_radii[i] + p.bounding_radii[j])):
                    continue
                out[key] = pw_contact(p.centers[i], P[i], rB, P[j], -1.0)[0]
    return out


def naive_min_zeta(p, skip_frozen_pairs=True):
    """min ζ over all pairs and the nearest periodic images, by brute force."""
    z = naive_pair_zetas(p, reach=1, cutoff=2.5, skip_frozen_pairs=skip_frozen_pairs)
    return min(z.values(), default=np.inf)


def skew(v):
    """[v]×, the cross-product matrix of v (3,)."""
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def naive_move(p, local):
    """``p`` displaced by local coordinates (N, d + n_rot): r + Δr, and θ + Δφ (2D) or
    expm([Δφ]×) R (3D, scipy's expm — independent of jamcert's Rodrigues formula)."""
    d = p.dim
    if d == 2:
        return p.replace(centers=p.centers + local[:, :2], orientations=p.orientations + local[:, 2],
                         contacts=None)
    R = p.rotations
    Rn = np.array([sla.expm(skew(local[i, 3:])) @ R[i] for i in range(p.n)])
    return p.replace(centers=p.centers + local[:, :3], orientations=matrix_to_quaternion(Rn),
                     contacts=None)
