"""Contact detection: candidate pairs by k-d tree (any triclinic periodic box), ζ by PW.

A pair (i, j, n) pairs particle i with the periodic image of j at r_j + Λᵀ n (rows of
Λ are the lattice vectors).  A candidate is a *contact* when

* ``|ζ| ≤ tol`` — the relative (scale-free) form: ζ = μ² − 1 ≈ 2 h / (r·n̂), so
  ``tol`` bounds the gap relative to the particle size; or, when ``gap_tol`` is given,
* ``h ≤ gap_tol`` — the absolute form, on the Euclidean gap estimate h in length units.

Pairs with ζ < −tol overlap and are rejected with :class:`~jamcert.errors.OverlapError`
listing them.  Pairs of two frozen particles are dropped.
"""

from __future__ import annotations

import itertools
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputWarning, InvalidPackingError, OverlapError
from ..tolerances import (
    DEFAULT_CONTACT_TOL,
    LP_BREAK_MIN_RATIO,
    LP_PROPOSE_MAX_ZETA,
    LP_TOUCH_FLOOR,
    NEAR_MARGIN,
)
from .pw import pw_contact_batch, raise_for_flags


@dataclass(frozen=True, eq=False)
class ContactNetwork:
    """Contacts of a packing with their PW geometry.

    Attributes
    ----------
    i, j : (M,) int arrays
        Particle indices (i < j unless the contact is with a periodic self-image).
    image : (M, d) int array
        Periodic image of j (zeros without a box).
    zeta, lam, gap : (M,) float arrays
        PW ζ, its λ*, and the Euclidean gap estimate.
    normal, point : (M, d) float arrays
        Unit normal from i towards j and the contact point.
    near : dict of arrays
        The closest non-contact candidate pairs (``i, j, image, zeta, gap``), sorted by ζ.
    tol, gap_tol : float or None
        The tolerances used.
    unlisted : dict of arrays
        With an explicit contact list: the candidate pairs (``i, j, image, zeta``) that
        touch (|ζ| ≤ tol, or gap ≤ gap_tol) but are not in the list — the list then
        leaves out constraints the geometry has, so a motion "unjamming" it proves nothing.
        Empty for detected networks.
    """

    i: np.ndarray
    j: np.ndarray
    image: np.ndarray
    zeta: np.ndarray
    lam: np.ndarray
    gap: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    near: dict
    tol: float
    gap_tol: float | None
    unlisted: dict = field(default_factory=dict)

    @property
    def m(self) -> int:
        return int(self.i.shape[0])

    def select(self, keys) -> ContactNetwork:
        """The sub-network of the contacts ``keys`` (index array or mask); ``near`` and
        the tolerances are kept."""
        return replace(self, i=self.i[keys], j=self.j[keys], image=self.image[keys],
                       zeta=self.zeta[keys], lam=self.lam[keys], gap=self.gap[keys],
                       normal=self.normal[keys], point=self.point[keys])

    def as_list(self):
        """Contacts as ``[[i, j, [n...]], ...]`` (the native JSON form)."""
        return [[int(a), int(b), [int(v) for v in n]] for a, b, n in zip(self.i, self.j, self.image)]


def canonical_pairs(i, j, image):
    """Put pairs in the one standard order: i ≤ j, and for a periodic self-image (i = j)
    the lexicographically positive image.  Seen from j, the pair (i, j, n) is (j, i, −n).

    Parameters
    ----------
    i, j : (K,) int arrays
    image : (K, d) int array

    Returns
    -------
    i, j, image : new arrays in standard order
    """
    i = np.array(i, dtype=np.int64, copy=True)
    j = np.array(j, dtype=np.int64, copy=True)
    image = np.array(image, dtype=np.int64, copy=True)
    if image.ndim != 2:  # a list of image tuples; none at all has no width
        image = image.reshape(i.shape[0], -1) if i.shape[0] else np.zeros((0, 0), np.int64)
    flip = i > j
    same = i == j
    if same.any() and image.shape[1]:
        first = image[np.arange(i.shape[0]), np.argmax(image != 0, axis=1)]
        flip |= same & (first < 0)
    i[flip], j[flip] = j[flip], i[flip].copy()
    image[flip] = -image[flip]
    return i, j, image


def pair_keys(i, j, image):
    """Hashable standard-order keys (i, j, image tuple) of many pairs (`canonical_pairs`),
    vectorised: the snap looks up every candidate pair in every iteration."""
    ci, cj, cn = canonical_pairs(i, j, image)
    return list(zip(ci.tolist(), cj.tolist(), map(tuple, cn.tolist()), strict=True))


def pair_key(i, j, image):
    """Hashable standard-order key (i, j, image tuple) of one pair (see `canonical_pairs`)."""
    return pair_keys([i], [j], [tuple(int(v) for v in image)])[0]


def remove_rattlers(n, dim, ci, cj, frozen):
    """Recursively drop mobile particles with fewer than d + 1 contacts (Section IV.A).

    Parameters
    ----------
    n, dim : int
    ci, cj : (M,) int arrays
        The contacts' particle indices.
    frozen : (N,) bool array

    Returns
    -------
    rattlers : (N,) bool array
    keep : (M,) bool array
        Contacts between two non-rattlers.
    """
    rattler = np.zeros(n, dtype=bool)
    keep = np.ones(ci.shape[0], dtype=bool)
    while True:
        deg = np.bincount(ci[keep], minlength=n) + np.bincount(cj[keep], minlength=n)
        new = (~rattler) & (~frozen) & (deg < dim + 1)
        if not new.any():
            return rattler, keep
        rattler |= new
        keep &= ~(rattler[ci] | rattler[cj])


def backbone_contacts(dim, mobile) -> int:
    """The fewest contacts a rigid backbone of ``mobile`` particles needs, d·n/2, less a
    tenth for rattlers (at least 1): below it a network cannot be jammed (Section III)."""
    return max(1, int(dim * mobile * 0.9 / 2))


def near_contact_cluster(zeta_sorted, kmin) -> int:
    """How many of the smallest ζ form the near-contact cluster of a nearly jammed packing.

    A packing at reduced pressure p has its contacts open by ~1/p and the next pairs by
    far more, so the sorted ζ show a break: the largest ratio ζ_{k+1}/ζ_k among the pairs
    with ζ < ``LP_PROPOSE_MAX_ZETA``, for k ≥ ``kmin`` (:func:`backbone_contacts`).  ζ
    below ``LP_TOUCH_FLOOR`` counts as touching (ratios at the rounding level of ζ mean
    nothing); a ratio below ``LP_BREAK_MIN_RATIO`` is no break, and then every pair up to
    ``LP_PROPOSE_MAX_ZETA`` is in the cluster.

    Parameters
    ----------
    zeta_sorted : (K,) float array
        ζ of the candidate pairs, ascending.
    kmin : int
        The fewest pairs the cluster may hold.

    Returns
    -------
    int
        The cluster's size (0: no pair within ``LP_PROPOSE_MAX_ZETA``).
    """
    zs = np.asarray(zeta_sorted, dtype=float)
    near = int(np.searchsorted(zs, LP_PROPOSE_MAX_ZETA))
    kmin = max(1, int(kmin))
    if near <= kmin:
        return near
    zc = np.maximum(zs[:near + 1] if near < zs.size else zs[:near], LP_TOUCH_FLOOR)
    ratio = zc[kmin:] / zc[kmin - 1:-1]
    k = int(np.argmax(ratio))
    return kmin + k if ratio[k] >= LP_BREAK_MIN_RATIO else near


def _image_shifts(box, cutoff):
    """All integer images n ≠ 0 (one of each ±n pair) that may hold a partner within cutoff."""
    d = box.shape[0]
    inv = np.linalg.inv(box)  # s = r @ inv are fractional coordinates
    reach = [int(np.ceil(cutoff * np.linalg.norm(inv[:, k]))) + 1 for k in range(d)]
    shifts = []
    for n in itertools.product(*[range(-k, k + 1) for k in reach]):
        n = np.array(n)
        nz = np.flatnonzero(n)
        if nz.size and n[nz[0]] > 0:  # lexicographically positive half
            shifts.append(n)
    return shifts


def candidate_pairs(packing, margin=NEAR_MARGIN):
    """Pairs (i, j, image) whose bounding spheres come within ``(1 + margin)`` of touching.

    Returns
    -------
    i, j : (K,) int arrays
    image : (K, d) int array
    """
    d = packing.dim
    rad = packing.bounding_radii
    if packing.n < 2 and not packing.periodic:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, d), np.int64)
    cutoff = 2.0 * rad.max() * (1.0 + margin)
    pos = packing.centers
    if packing.periodic:
        box = packing.box
        frac = pos @ np.linalg.inv(box)
        k = np.floor(frac)
        wrapped = (frac - k) @ box
    else:
        wrapped = pos
        k = np.zeros_like(pos)
    tree = cKDTree(wrapped)
    out_i, out_j, out_n = [], [], []
    pairs = tree.query_pairs(cutoff, output_type="ndarray")
    if pairs.size:
        out_i.append(pairs[:, 0])
        out_j.append(pairs[:, 1])
        out_n.append(np.zeros((pairs.shape[0], d), dtype=np.int64))
    if packing.periodic:
        for n in _image_shifts(packing.box, cutoff):
            shifted = cKDTree(wrapped + n @ packing.box)
            sm = tree.sparse_distance_matrix(shifted, cutoff, output_type="ndarray")
            if sm.size:
                out_i.append(sm["i"].astype(np.int64))
                out_j.append(sm["j"].astype(np.int64))
                out_n.append(np.tile(n, (sm.shape[0], 1)))
    if not out_i:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, d), np.int64)
    i = np.concatenate(out_i)
    j = np.concatenate(out_j)
    img = np.concatenate(out_n).astype(np.int64)
    # back to the images of the stored (unwrapped) centres: n_orig = n_w − k_j + k_i
    img = img - k[j].astype(np.int64) + k[i].astype(np.int64)
    i, j, img = canonical_pairs(i, j, img)
    # keep pairs whose own bounding spheres are close enough
    rb = packing.centers[j] + img @ packing.box if packing.periodic else packing.centers[j]
    dist = np.linalg.norm(rb - packing.centers[i], axis=1)
    keep = dist <= (rad[i] + rad[j]) * (1.0 + margin)
    return i[keep], j[keep], img[keep]


def pair_geometry(packing, i, j, image):
    """PW quantities for given pairs: ζ, λ, normal, contact point, gap, flags."""
    P = packing.shape_matrices_inv()
    rA = packing.centers[i]
    rB = packing.centers[j] + (image @ packing.box if packing.periodic else 0.0)
    return pw_contact_batch(
        np.ascontiguousarray(rA, dtype=float), np.ascontiguousarray(P[i]),
        np.ascontiguousarray(rB, dtype=float), np.ascontiguousarray(P[j]),
    )


def contact_network(packing, *, tol=DEFAULT_CONTACT_TOL, gap_tol=None, n_near=10,
                    check_overlaps=True) -> ContactNetwork:
    """Detect the contact network of ``packing`` (or evaluate its explicit contacts).

    Parameters
    ----------
    packing : Packing
    tol : float
        Relative tolerance: a pair is a contact when |ζ| ≤ tol.
    gap_tol : float, optional
        Absolute tolerance in length units: a pair is also a contact when its Euclidean
        gap estimate is ≤ gap_tol (and ζ ≥ −tol).
    n_near : int or None
        How many of the closest non-contacts to report (None: every candidate pair).
    check_overlaps : bool
        Raise :class:`OverlapError` when some pair has ζ < −tol.

    Returns
    -------
    ContactNetwork
    """
    if not tol >= 0:
        raise InvalidPackingError(f"contact_network: tol must be >= 0 (got {tol!r})")
    if gap_tol is not None and not gap_tol >= 0:
        raise InvalidPackingError(f"contact_network: gap_tol must be >= 0 (got {gap_tol!r})")
    d = packing.dim
    ci, cj, cn = candidate_pairs(packing)
    zeta, lam, normal, point, gap, flag = pair_geometry(packing, ci, cj, cn)
    raise_for_flags("contact_network", flag, ci, cj, cn)
    both_frozen = packing.frozen[ci] & packing.frozen[cj]
    if check_overlaps:
        ov = np.flatnonzero((zeta < -tol) & ~both_frozen)
        if ov.size:
            ov = ov[np.argsort(zeta[ov])]
            pairs = [(int(ci[k]), int(cj[k]), cn[k].tolist(), float(zeta[k])) for k in ov]
            shown = ", ".join(f"({a}, {b}, image {n}): ζ = {z:.3g}" for a, b, n, z in pairs[:5])
            raise OverlapError(
                f"contact_network: {len(pairs)} overlapping pair(s) with ζ < -{tol:g}: {shown}"
                + (" ..." if len(pairs) > 5 else ""),
                pairs,
            )
    unlisted = {}
    if packing.contacts is not None:
        packing = _merge_duplicate_contacts(packing)
        sel = _match_explicit(packing, ci, cj, cn)
        if np.any(sel < 0):
            # explicit contacts that are not even candidates: evaluate them directly
            ei = np.array([c[0] for c in packing.contacts], dtype=np.int64)
            ej = np.array([c[1] for c in packing.contacts], dtype=np.int64)
            en = np.array([c[2] for c in packing.contacts], dtype=np.int64).reshape(-1, d)
            z2, l2, n2, p2, g2, f2 = pair_geometry(packing, ei, ej, en)
            is_contact = np.zeros(ci.shape[0], dtype=bool)
            is_contact[sel[sel >= 0]] = True
            keep = ~(packing.frozen[ei] & packing.frozen[ej])
            net_arrays = (ei[keep], ej[keep], en[keep], z2[keep], l2[keep], g2[keep], n2[keep], p2[keep])
        else:
            is_contact = np.zeros(ci.shape[0], dtype=bool)
            is_contact[sel] = True
            idx = sel[~both_frozen[sel]]
            net_arrays = (ci[idx], cj[idx], cn[idx], zeta[idx], lam[idx], gap[idx], normal[idx], point[idx])
        touching = _touching(zeta, gap, tol, gap_tol) & ~is_contact & ~both_frozen
        unlisted = {"i": ci[touching], "j": cj[touching], "image": cn[touching], "zeta": zeta[touching]}
    else:
        is_contact = _touching(zeta, gap, tol, gap_tol)
        idx = np.flatnonzero(is_contact & ~both_frozen)
        net_arrays = (ci[idx], cj[idx], cn[idx], zeta[idx], lam[idx], gap[idx], normal[idx], point[idx])
    rest = np.flatnonzero(~is_contact & ~both_frozen)
    rest = rest[np.argsort(zeta[rest])][:n_near]  # [:None] keeps them all
    near = {"i": ci[rest], "j": cj[rest], "image": cn[rest], "zeta": zeta[rest], "gap": gap[rest]}
    i, j, image, z, lm, g, nrm, pt = net_arrays
    return ContactNetwork(i=i, j=j, image=image, zeta=z, lam=lm, gap=g, normal=nrm, point=pt,
                          near=near, tol=float(tol), gap_tol=gap_tol, unlisted=unlisted)


def _touching(zeta, gap, tol, gap_tol):
    """The contact rule: |ζ| ≤ tol (ζ ≤ tol once overlaps are excluded), or gap ≤ gap_tol."""
    out = zeta <= tol
    if gap_tol is not None:
        out |= (gap <= gap_tol) & (zeta >= -tol)
    return out


def _merge_duplicate_contacts(packing):
    """The packing with each pair of its contact list once (the first entry kept, in its own
    orientation); an `InputWarning` names the merged entries.  [i, j, n] and [j, i, −n] are
    the same pair: counted twice they would double its stress and change the verdict."""
    seen, keep, merged = {}, [], []
    for k, ((a, b, n), key) in enumerate(zip(packing.contacts, _contact_keys(packing), strict=True)):
        if key in seen:
            merged.append(f"[{k}] = [{seen[key]}] {list(key[:2]) + [list(key[2])]}")
        else:
            seen[key] = k
            keep.append((a, b, n))
    if not merged:
        return packing
    warnings.warn(f"contact_network: {len(merged)} duplicate contact(s) merged (contacts "
                  + "; ".join(merged[:5]) + (" ..." if len(merged) > 5 else "") + ")",
                  InputWarning, stacklevel=3)
    return packing.replace(contacts=keep)


def _match_explicit(packing, ci, cj, cn):
    """Index of each explicit contact among the candidates (−1 when absent)."""
    lookup = {key: k for k, key in enumerate(pair_keys(ci, cj, cn))}
    return np.array([lookup.get(key, -1) for key in _contact_keys(packing)], dtype=np.int64)


def _contact_keys(packing):
    """Standard-order keys of the packing's explicit contacts (`pair_keys`)."""
    contacts = packing.contacts
    if not contacts:
        return []
    return pair_keys([c[0] for c in contacts], [c[1] for c in contacts], [c[2] for c in contacts])
