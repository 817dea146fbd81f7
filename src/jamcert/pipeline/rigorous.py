"""The rigorous proof of a ``jammed`` outcome: H_k ≻ 0 on an enclosure (issue #4, Sec. VI.B).

`attach_proof` runs `jamcert.verify.prove_jammed` on the enclosure of H_k = k A Aᵀ − H(f)
built from the stored geometry and upgrades the evidence to ``rigorous`` on success.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..errors import EnclosureError
from .stages import Backbone, Outcome


def float_estimate(outcome: Outcome, sigma_max):
    """The float λ_min the stage that decided ``jammed`` already computed, for the proof.

    Order 1: σ_min(A)² from the null spaces (the dense SVD's σ_min, or the sparse route's
    smallest eigenvalue of A Aᵀ/σ_max², times ``sigma_max``²).  Order 2: ``(k, λ_min(H_k))``
    of `second_order.hk_test` or of the bundle, or ``(None, −λ_max(H_V))`` of the dense
    test or of the SDP's stress (λ_min(H_k) ≤ −λ_max(H_V), equal as k → ∞).  None when no stage computed one.
    Only a starting shift for Rump's margin search (`jamcert.verify.prove_positive_definite`).
    """
    checks = outcome.checks
    if outcome.order == 1:
        null = checks.get("null_spaces", {})
        if null.get("sigma_min") is not None:
            return float(null["sigma_min"]) ** 2
        eigs = null.get("smallest_eigs")
        if eigs and "A A^T" in null.get("route", "") and sigma_max:
            return float(eigs[0]) * float(sigma_max) ** 2
        return None
    if "bundle" in checks:
        return float(checks["bundle"]["k"]), float(checks["bundle"]["lambda_min"])
    if checks.get("H_k", {}).get("smallest_eigs"):
        return float(checks["H_k"]["k"]), float(checks["H_k"]["smallest_eigs"][0])
    if "sdp" in checks:  # H_V of the SDP's stress, recomputed by its re-check
        lmax = checks["sdp"].get("recomputed_max_eig")
        return None if lmax is None else (None, -float(lmax))
    if "H_V" in checks:
        return None, -float(checks["H_V"]["max_eig"])
    return None


def rescaled_estimate(estimate, s, rotations):
    """`float_estimate` of the working copy, for the exact copy whose lengths are ``s`` times its.

    The exact copy's matrices are D M D with D = 1/s on translation DOFs and 1 on rotation
    DOFs (ζ is scale-free), at the same k and f: λ_min scales by exactly 1/s² without
    rotational DOFs, and by a factor between g_lo = min(1, 1/s²) and g_hi = max(1, 1/s²)
    with them.  The estimate then becomes λ·g_hi, λ·√(g_lo g_hi), λ·g_lo, tried in turn:
    the first that proves gives a margin within √(g_lo/g_hi) of λ_min (≥ 0.94 for
    |s² − 1| ≤ 0.12, the MD packings of bench_scale; 0.71 at worst, s² = 2), in one to
    three factorisations (g_hi proved a lattice whose bottom mode translates, √(g_lo g_hi)
    the MD ellipses).
    """
    if estimate is None:
        return None
    lo, hi = min(1.0, 1.0 / s**2), max(1.0, 1.0 / s**2)
    factors = (1.0 / s**2,) if not rotations else (hi, float(np.sqrt(lo * hi)), lo)

    def scale(lam):
        return tuple(lam * g for g in factors)
    if np.isscalar(estimate):
        return scale(estimate)
    return estimate[0], scale(estimate[1])


def prove(backbone: Backbone, system, f, k, *, first_order=False, estimate=None) -> dict:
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
    estimate : optional
        `float_estimate` of the matrix proved: σ_min² (or a tuple of candidates) at order 1,
        ``(k, λ)`` at order 2.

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
    rank = None
    if first_order and k is None:
        rank = prove_full_row_rank(system, A_rad=radii.get("A_rad"),
                                   estimate=estimate)
    proof = rank
    if rank is None or not rank["proved"]:
        proof = prove_jammed(system, f, k=k, estimate=None if first_order else estimate, **radii)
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


def attach_proof(outcome: Outcome, backbone: Backbone, system, *, k, clock, estimate=None) -> Outcome:
    """``outcome`` (``jammed``, numerical) with the proof of `prove` and its evidence.

    A proof on the enclosed geometry makes the evidence ``rigorous``; a proof for the
    floating matrices only, or a failed one, is said in the reason.  ``estimate`` is
    `float_estimate` of ``system`` (None when the proof runs on another copy of the geometry).
    """
    with clock("rigorous"):
        proof = prove(backbone, system, outcome.f, k, first_order=outcome.order == 1,
                      estimate=estimate)
    reason, evidence = outcome.reason, outcome.evidence
    if proof.get("proved") and proof.get("geometry_enclosed"):
        evidence = "rigorous"
    elif proof.get("proved"):
        reason += ("; H_k > 0 is proved for the floating matrices, but without an enclosure of "
                   "the geometry the evidence stays numerical")
    else:
        reason += f"; the rigorous proof failed ({proof.get('message')})"
    return replace(outcome, evidence=evidence, reason=reason, rigorous=proof)
