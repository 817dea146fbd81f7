"""The rigorous proof of a ``jammed`` outcome: H_k ≻ 0 on an enclosure (issue #4, Sec. VI.B).

`attach_proof` runs `jamcert.verify.prove_jammed` on the enclosure of H_k = k A Aᵀ − H(f)
built from the stored geometry and upgrades the evidence to ``rigorous`` on success.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import EnclosureError
from .stages import Backbone, Outcome


def prove(backbone: Backbone, system, f, k, *, first_order=False) -> dict:
    """Rigorous H_k ≻ 0 for the stress ``f``, with the equilibrium defect ‖A f‖.

    ``first_order`` (a ``jammed`` at order 1: no floppy mode) first tries the proof of
    A Aᵀ ≻ 0 (`jamcert.verify.prove_full_row_rank`, the k → ∞ limit of H_k / k, no k to
    choose), and proves H_k only if that fails (unless ``k`` is given: then H_k at that k).

    Rigorous radii of A and of the Hessian blocks (interval Newton on λ*, interval
    evaluation of the derivative formulas) go into Rump's test / interval Cholesky; when
    the geometry cannot be enclosed, A and H(f) are taken as exact floating matrices and
    ``geometry_enclosed`` is False.

    Parameters
    ----------
    backbone : Backbone
    system : RigidSystem
    f : (M,) float array
    k : float or None
        Stiffness of H_k (None: chosen to maximise the certified margin).

    Returns
    -------
    dict
        The record of `jamcert.verify.prove_jammed` plus ``equilibrium_defect`` and
        ``geometry_enclosed``.
    """
    # the verify kernels load on first use: only when a proof is asked for
    from ..verify import prove_full_row_rank, prove_jammed
    from ..verify.geometry_enclosure import derivative_radii

    radii, enclosed, enclosure_note = {}, False, ""
    try:
        A_rad, blocks_rad = derivative_radii(backbone.packing, backbone.contacts, system)
        radii = {"A_rad": A_rad, "blocks_rad": blocks_rad}
        enclosed = True
    except EnclosureError as exc:
        enclosure_note = f"; the geometry enclosure failed: {exc}"
    rank = prove_full_row_rank(system, A_rad=radii.get("A_rad")) if first_order and k is None else None
    proof = rank
    if rank is None or not rank["proved"]:
        proof = prove_jammed(system, f, k=k, **radii)
        if rank is not None:
            proof["full_row_rank"] = {"proved": False, "message": rank["message"]}
    Af = system.A @ f
    proof["equilibrium_defect"] = {"norm_Af": float(np.linalg.norm(Af)),
                                   "relative": float(np.linalg.norm(Af) / (np.linalg.norm(f)
                                                     * max(abs(system.A).max(), 1e-300)))}
    proof["geometry_enclosed"] = enclosed
    if not enclosed:
        proof["message"] = (proof.get("message", "") + "; A and H(f) were taken as exact floating "
                            "matrices (no enclosure of the derivative rounding errors)" + enclosure_note)
    return proof


def attach_proof(outcome: Outcome, backbone: Backbone, system, *, k, clock) -> Outcome:
    """``outcome`` (``jammed``, numerical) with the proof of `prove` and its evidence.

    A proof on the enclosed geometry makes the evidence ``rigorous``; a proof for the
    floating matrices only, or a failed one, is said in the reason.
    """
    with clock("rigorous"):
        proof = prove(backbone, system, outcome.f, k, first_order=outcome.order == 1)
    reason, evidence = outcome.reason, outcome.evidence
    if proof.get("proved") and proof.get("geometry_enclosed"):
        evidence = "rigorous"
    elif proof.get("proved"):
        reason += ("; H_k > 0 is proved for the floating matrices, but without an enclosure of "
                   "the geometry the evidence stays numerical")
    else:
        reason += f"; the rigorous proof failed ({proof.get('message')})"
    return replace(outcome, evidence=evidence, reason=reason, rigorous=proof)
