"""Does a certificate belong to a packing? Its contacts, evaluated on the packing.

A certificate file (``jamcert certify -o C.json``) names contacts by particle index, and
an export, a picture or a second opinion lays it on a packing the user gives. Indices alone
do not tell two packings apart (Fig. 5's three contacts also touch in the disk among three),
so the contacts must touch there and the backbone must have the certificate's DOF count.
"""

from __future__ import annotations

import numpy as np

from ..errors import InvalidPackingError
from ..geometry.contacts import ContactNetwork, canonical_pairs, contact_network
from ..packing import Packing, dof_model
from ..tolerances import EXPORT_CONTACT_MISMATCH, EXPORT_MISMATCH_FACTOR

__all__ = ["certificate_contacts", "certificate_network", "check_dof_count"]


def certificate_contacts(cert, packing, source="certificate"):
    """(i, j, image) arrays of the certificate's contacts, checked against the packing's
    particle count, dimension and box."""
    n, d = packing.n, packing.dim
    i, j, img = [], [], []
    for k, c in enumerate(cert.contacts):
        try:
            a, b = int(c[0]), int(c[1])
            nimg = [int(v) for v in c[2]] if len(c) > 2 and c[2] is not None else [0] * d
        except (TypeError, ValueError, IndexError):
            raise InvalidPackingError(f"{source}: contacts[{k}]: not [i, j, image] (got {c!r})") from None
        if not (0 <= a < n and 0 <= b < n):
            raise InvalidPackingError(f"{source}: contacts[{k}] = {c!r} names a particle beyond the "
                                      f"packing's {n}: the certificate is of another packing")
        if len(nimg) != d or (any(nimg) and not packing.periodic):
            raise InvalidPackingError(f"{source}: contacts[{k}]: image {nimg!r} does not fit the "
                                      f"{d}D packing {'with' if packing.periodic else 'without'} a box")
        i.append(a)
        j.append(b)
        img.append(nimg)
    return (np.array(i, dtype=np.int64), np.array(j, dtype=np.int64),
            np.array(img, dtype=np.int64).reshape(-1, d))


def certificate_network(packing: Packing, cert, source="certificate") -> ContactNetwork:
    """The certificate's contacts evaluated on ``packing`` (PW ζ, normal, point).

    Raises
    ------
    InvalidPackingError
        A contact that names no particle of the packing, or is open by more than
        ``max(EXPORT_CONTACT_MISMATCH, EXPORT_MISMATCH_FACTOR · checks.contact_zeta_max)``, or
        a backbone whose DOF count is not ``n_dof``: the certificate was then computed for
        another packing (e.g. the snapped one).
    """
    i, j, img = certificate_contacts(cert, packing, source)
    i, j, img = canonical_pairs(i, j, img)
    listed = [[int(a), int(b), [int(v) for v in n]] for a, b, n in zip(i, j, img, strict=True)]
    net = contact_network(packing.replace(contacts=listed), check_overlaps=False, n_near=0)
    seen = cert.checks.get("contact_zeta_max") if isinstance(cert.checks, dict) else None
    limit = max(EXPORT_CONTACT_MISMATCH, EXPORT_MISMATCH_FACTOR * float(seen or 0.0))
    bad = np.flatnonzero(np.abs(net.zeta) > limit)
    if bad.size:
        k = int(bad[np.argmax(np.abs(net.zeta[bad]))])
        raise InvalidPackingError(
            f"{source}: contact ({int(net.i[k])}, {int(net.j[k])}, image {net.image[k].tolist()}) has "
            f"zeta = {net.zeta[k]:.3g} on this packing (limit {limit:.3g}): the certificate is of another "
            "packing (after --snap: export the snapped packing, --snapped-output)")
    check_dof_count(packing, cert, source)
    return net


def check_dof_count(packing, cert, source):
    """The backbone's DOF count (rattlers frozen, as `certify` counts) must be the
    certificate's ``n_dof``: contacts that also touch on another packing (Fig. 5's three
    contacts touch in the disk among three too) do not make it the same packing."""
    rat = np.zeros(packing.n, dtype=bool)
    idx = np.asarray(cert.rattlers, dtype=np.int64)
    if idx.size and (idx.min() < 0 or idx.max() >= packing.n):
        raise InvalidPackingError(f"{source}: rattlers: index {int(idx.max())} beyond the packing's "
                                  f"{packing.n}: the certificate is of another packing")
    rat[idx] = True
    pin = not packing.frozen.any()
    # a backbone left without mobile particles reports the rattlers' DOFs (its witness moves one)
    counts = {dof_model(packing.replace(frozen=packing.frozen | rat, contacts=None),
                        remove_global_translations=pin).n_dof,
              dof_model(packing.replace(contacts=None), remove_global_translations=pin).n_dof}
    if int(cert.n_dof) not in counts:
        raise InvalidPackingError(f"{source}: n_dof: the certificate counts {cert.n_dof} degrees of "
                                  f"freedom, this packing's backbone has {min(counts)}: the certificate "
                                  "is of another packing")
