"""The analysis of a certificate on its packing, as plain arrays: one row per contact, one
row per particle, and the floppy modes (docs/exports.md).

Everything is computed from the packing and the certificate's JSON fields (``contacts``,
``self_stress``, ``rattlers``, ``unjamming_motion``, ``checks.null_spaces.rank_rtol``), so a
certificate read back from a file exports exactly as the one `jamcert.certify` returned.
What the certificate does not store is recomputed and named in `Analysis.notes`: the
contact normal and point (PW, Eqs. 25–27, on the stored geometry) and the floppy modes
(null space of Aᵀ on the backbone, Section III.B).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidPackingError
from ..geometry.contacts import ContactNetwork, canonical_pairs
from ..packing import Packing, dof_model, local_width
from ..pipeline.fit import certificate_contacts, certificate_network
from ..rigidity.assembly import RigidSystem, assemble, pair_derivatives
from ..rigidity.spectral import null_spaces
from ..tolerances import DENSE_DOF_LIMIT

__all__ = ["Analysis", "analysis_tables", "backbone_system", "gradient_norms", "network_forces"]


@dataclass(frozen=True, eq=False)
class Analysis:
    """A certificate laid out on its packing.

    Attributes
    ----------
    packing : Packing
        The packing as given (rattlers not frozen).
    i, j : (M,) int arrays
        The certificate's contacts (backbone contacts, original numbering).
    image : (M, d) int array
        Periodic image of j (zeros without a box).
    force : (M,) float array or None
        The certificate's self-stress (PW scaling, Section III.C, mean 1); None when the
        certificate has none (e.g. ``not_jammed`` at first order).
    force_normal : (M,) float array or None
        The same contact forces as Euclidean normal forces, f_c ‖∇_{r_i} ζ_c‖ (the normal
        force whose generalised force is f_c ∇ζ_c), scaled to mean 1: what a DEM or MD
        code reports as the contact force.
    zeta, normal, point : arrays (M,), (M, d), (M, d)
        PW ζ, the unit normal from i towards j and the contact point, on ``packing``.
    contact_number : (N,) int array
        Backbone contacts per particle (a contact with its own image counts twice).
    rattler, frozen : (N,) bool arrays
    force_sum : (N,) float array or None
        Σ f over each particle's contacts.
    velocity, acceleration : (N, d + n_rot) arrays or None
        The certificate's unjamming motion (user units), [translation, rotation].
    floppy_modes : (K, N, d + n_rot) array or None
        An orthonormal basis of the floppy modes (null space of Aᵀ) in the certificate's
        working units (lengths in ``length_unit``), expanded per particle (zeros for
        frozen particles and rattlers).
    length_unit : float
    verdict : str
    notes : list of str
        What was recomputed, and what could not be.
    """

    packing: Packing
    i: np.ndarray
    j: np.ndarray
    image: np.ndarray
    force: np.ndarray | None
    force_normal: np.ndarray | None
    zeta: np.ndarray
    normal: np.ndarray
    point: np.ndarray
    contact_number: np.ndarray
    rattler: np.ndarray
    frozen: np.ndarray
    force_sum: np.ndarray | None
    velocity: np.ndarray | None
    acceleration: np.ndarray | None
    floppy_modes: np.ndarray | None
    length_unit: float
    verdict: str
    notes: list = field(default_factory=list)

    @property
    def m(self) -> int:
        return int(self.i.shape[0])

    def other_end(self) -> np.ndarray:
        """(M, d) position of the image of j that touches i: r_j + Λᵀ n."""
        shift = self.image @ self.packing.box if self.packing.periodic else 0.0
        return self.packing.centers[self.j] + shift


def certificate_unit(packing: Packing, cert) -> float:
    """The length unit the certificate computed in (``checks.length_unit``), else the
    packing's."""
    unit = cert.checks.get("length_unit") if isinstance(cert.checks, dict) else None
    return packing.length_unit() if unit is None else float(unit)


def backbone_system(packing: Packing, net: ContactNetwork, rattlers, unit=None):
    """A (`RigidSystem`) of the backbone as `certify` builds it: rattlers frozen, global
    translations pinned iff nothing was frozen, lengths in ``unit`` (default
    ``packing.length_unit()``; a certificate records its own as ``checks.length_unit``).

    Returns
    -------
    system : RigidSystem
    unit : float
    """
    rat = np.zeros(packing.n, dtype=bool)
    rat[np.asarray(rattlers, dtype=np.int64)] = True
    unit = packing.length_unit() if unit is None else float(unit)
    bb = packing.replace(frozen=packing.frozen | rat, contacts=None).rescaled(1.0 / unit)
    dof = dof_model(bb, remove_global_translations=not packing.frozen.any())
    return assemble(bb, net, dof), unit  # A uses the pairs only: ζ is scale-free


def _floppy_modes(system: RigidSystem, cert, notes):
    """The floppy-mode basis per particle, or None with a note saying why."""
    if system.n_dof == 0:
        return None
    if system.n_dof > DENSE_DOF_LIMIT:
        notes.append(f"floppy modes not exported: N_f = {system.n_dof} exceeds the dense null-space "
                     f"limit DENSE_DOF_LIMIT = {DENSE_DOF_LIMIT}")
        return None
    rank_rtol = (cert.checks.get("null_spaces") or {}).get("rank_rtol") if isinstance(
        cert.checks, dict) else None
    V = null_spaces(system.A, rank_rtol=rank_rtol).V
    if cert.n_floppy is not None and V.shape[1] != cert.n_floppy:
        notes.append(f"floppy modes: {V.shape[1]} recomputed, the certificate counted {cert.n_floppy}")
    notes.append("floppy modes recomputed (dense SVD of A on the backbone; the certificate stores "
                 "only n_floppy)")
    return np.moveaxis(system.dof.expand(V), 2, 0) if V.shape[1] else None


def analysis_tables(packing: Packing, cert, *, floppy=True, source="certificate") -> Analysis:
    """Lay ``cert`` out on ``packing``: contacts, particles, motion and floppy modes.

    Parameters
    ----------
    packing : Packing
        The packing the certificate was computed for.
    cert : Certificate
        From `jamcert.certify` or `Certificate.load`.
    floppy : bool
        Compute the floppy-mode basis (a dense SVD of A).
    source : str
        Names the certificate in error messages.

    Raises
    ------
    InvalidPackingError
        The certificate does not fit the packing (see `certificate_network`), or a field
        has the wrong length (``self_stress``, ``unjamming_motion``, ``rattlers``).
    """
    n, d = packing.n, packing.dim
    net = certificate_network(packing, cert, source)
    rattler = np.zeros(n, dtype=bool)
    rattler[np.asarray(cert.rattlers, dtype=np.int64)] = True  # checked by certificate_network
    # the network keeps the listed order when the list is already canonical; map f to it
    force = network_forces(net, cert, packing, source)
    counts = np.bincount(net.i, minlength=n) + np.bincount(net.j, minlength=n)
    force_sum = None if force is None else (np.bincount(net.i, force, n) + np.bincount(net.j, force, n))
    velocity = acceleration = None
    if cert.unjamming_motion is not None:
        width = local_width(d)
        motion = {}
        for key in ("velocity", "acceleration"):
            x = np.asarray(cert.unjamming_motion.get(key, np.zeros((n, width))), dtype=float)
            if x.shape != (n, width):
                raise InvalidPackingError(f"{source}: unjamming_motion.{key}: shape {x.shape}, the packing "
                                          f"needs ({n}, {width})")
            motion[key] = x
        velocity, acceleration = motion["velocity"], motion["acceleration"]
    notes = ["contact normals and points recomputed (PW, on the packing)"]
    modes = None
    unit = certificate_unit(packing, cert)
    if floppy and net.m:
        system, unit = backbone_system(packing, net, cert.rattlers, unit)
        modes = _floppy_modes(system, cert, notes)
    force_normal = None if force is None else force.copy()
    if force is not None and net.m:
        force_normal = force * gradient_norms(packing, net)
        force_normal /= force_normal.mean()
    return Analysis(packing=packing, i=net.i, j=net.j, image=net.image, force=force,
                    force_normal=force_normal, zeta=net.zeta,
                    normal=net.normal, point=net.point, contact_number=counts, rattler=rattler,
                    frozen=packing.frozen.copy(), force_sum=force_sum, velocity=velocity,
                    acceleration=acceleration, floppy_modes=modes, length_unit=float(unit),
                    verdict=cert.verdict, notes=notes)


def gradient_norms(packing: Packing, net: ContactNetwork) -> np.ndarray:
    """‖∇_{r_i} ζ_c‖ per contact, in the packing's length unit⁻¹: the factor between a PW
    force f_c and the Euclidean normal force F_c = f_c ‖∇_{r_i} ζ_c‖ (the PW gradient is
    normal to both surfaces at the contact point, Section III.C)."""
    grad = pair_derivatives(packing, net)[1]
    return np.linalg.norm(grad[:, :packing.dim], axis=1)


def network_forces(net, cert, packing, source="certificate"):
    """The certificate's self-stress in the contact order of ``net`` (`certificate_network`),
    or None when it has none."""
    if cert.self_stress is None:
        return None
    force = np.asarray(cert.self_stress, dtype=float).ravel()
    if force.shape[0] != len(cert.contacts):
        raise InvalidPackingError(f"{source}: self_stress: {force.shape[0]} values for "
                                  f"{len(cert.contacts)} contacts")
    i, j, img = canonical_pairs(*certificate_contacts(cert, packing, source))
    where = {key: k for k, key in enumerate(zip(i.tolist(), j.tolist(), map(tuple, img.tolist())))}
    keys = zip(net.i.tolist(), net.j.tolist(), map(tuple, net.image.tolist()))
    order = [where[key] for key in keys]
    return force[np.asarray(order, dtype=np.int64)]
