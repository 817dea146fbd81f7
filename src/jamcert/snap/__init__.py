"""Snapping a nearly jammed packing onto its jamming point: every contact touching.

A packing from event-driven MD at reduced pressure p has gaps of relative size ~1/p
between the particles of its contact network (~1/(p f_c) for a weak contact), so its
rigidity matrix has only an *approximate* self-stress, which the certifier can read
only with a hand-set ``rank_rtol``.  Closing the gaps alone is not enough: with fewer
contacts than degrees of freedom (ellipses, ellipsoids) the configurations with every
contact touching form a manifold, and at a generic point of it A has no self-stress
at all.  The jamming point the MD approaches as p → ∞ is the point of that manifold
where the particles are largest; :func:`snap_to_contact` finds it.

The snapped packing is a different packing from the input (by the reported
displacements, O(1/p)); a certificate of it says nothing rigorous about the unsnapped
one.

Holds the API, :func:`snap_to_contact` and :class:`SnapResult`, and the choice of
method; the methods live in the submodules: :mod:`jamcert.snap.newton` (Newton on the
optimality conditions, with the active-set rounds) and :mod:`jamcert.snap.sqp` (the
overlap-free SQP fallback, built on newton).  May import: errors, tolerances, packing,
geometry, rigidity, opt, and its own submodules.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InvalidPackingError, NotNearJammingError, SnapError
from ..geometry.contacts import contact_network, pair_key, pair_keys
from ..packing import Packing, dof_model
from ..rigidity.assembly import assemble, balance_defect
from ..tolerances import DEFAULT_CONTACT_TOL, SNAP_TOL
from . import lp_chain as snap_lp
from . import sqp as snap_sqp
from .newton import initial_stress, move_and_grow, newton_rounds, size_derivative

__all__ = ["METHODS", "NotNearJammingError", "SnapError", "SnapResult", "initial_stress",
           "move_and_grow", "size_derivative", "snap_to_contact"]

#: Default Newton iterations per active-set round (``max_iter``).
MAX_ITER = 25

#: Default most LPs of the LP chain (``lp_max_iter``; ``method="lp"``, or ``"auto"`` on a
#: packing without contacts; :mod:`jamcert.snap.lp_chain`).
LP_MAX_ITER = 150

#: Default most QPs of the SQP fallback (``sqp_max_iter``; ``method="sqp"``, or
#: ``"auto"`` after Newton fails; :mod:`jamcert.snap.sqp`).
SQP_MAX_ITER = 200

METHODS = ("auto", "newton", "sqp", "lp")


@dataclass(frozen=True)
class SnapResult:
    """Outcome of :func:`snap_to_contact`.

    Attributes
    ----------
    packing : Packing
        The snapped packing, with its contacts attached.
    forces : (M,) float array
        The self-stress (Lagrange multipliers), normalised to mean 1.
    scale : float
        Factor applied to the semiaxes of every mobile particle.
    max_translation : float
        Largest centre displacement, in units of the smallest semiaxis.
    max_rotation : float
        Largest rotation angle (radians).
    zeta_before, zeta_after : float
        Largest |ζ| over the contacts before and after (after: the solved contacts; the
        pairs that joined them at the certifier's default tolerance are not counted).
    residual : float
        ‖A f‖ / ‖|A| |f|‖ after snapping.
    min_force : float
        Smallest multiplier of the solved contacts (mean 1); pairs found touching after
        the solve (|ζ| ≤ the certifier's default ``contact_tol``) join the contacts with a
        multiplier 0 (and count in ``added``).
    min_other_zeta : float or None
        Smallest ζ among the nearest non-contact pairs after snapping.
    iterations : int
        Newton iterations over all rounds.
    dropped, added : tuple of (i, j, image)
        Contacts dropped (negative multiplier) and added (would overlap).
    history : tuple of (float, float)
        (max |ζ|, residual) after each iteration.
    method : str
        ``"newton"``, ``"sqp"`` or ``"lp"``: the method that produced the result.
    sqp_iterations : int
        QPs solved (0 for Newton); ``iterations`` then counts the Newton polish.
    newton_error : str or None
        With ``method="auto"``, why the methods tried before the one in ``method``
        failed, each named.
    lp_iterations : int
        LPs solved by the LP chain (0 otherwise); ``iterations`` then counts the polish.
    proposal : dict or None
        For a packing without contacts: the contacts proposed from the gaps
        (:meth:`jamcert.snap.lp_chain.Proposal.as_dict`: how many, the cluster's largest
        ζ, the next ζ, the smallest ζ and how many pairs overlapped); ``dropped`` and
        ``added`` are then relative to the proposed list.
    """

    packing: Packing
    forces: np.ndarray
    scale: float
    max_translation: float
    max_rotation: float
    zeta_before: float
    zeta_after: float
    residual: float
    min_force: float
    min_other_zeta: float | None
    iterations: int
    dropped: tuple
    added: tuple
    history: tuple
    method: str = "newton"
    sqp_iterations: int = 0
    newton_error: str | None = None
    lp_iterations: int = 0
    proposal: dict | None = None

    def as_dict(self) -> dict:
        """The scalar fields and contact changes (for JSON reports)."""
        out = {k: getattr(self, k) for k in (
            "scale", "max_translation", "max_rotation", "zeta_before", "zeta_after",
            "residual", "min_force", "min_other_zeta", "iterations", "method",
            "sqp_iterations", "newton_error", "lp_iterations", "proposal")}
        out["dropped"] = [list(c[:2]) + [list(c[2])] for c in self.dropped]
        out["added"] = [list(c[:2]) + [list(c[2])] for c in self.added]
        out["history"] = [list(h) for h in self.history]
        return out


def snap_to_contact(packing: Packing, *, contacts=None, forces=None, tol: float = SNAP_TOL,
                    max_iter: int = MAX_ITER, method: str = "auto",
                    sqp_max_iter: int = SQP_MAX_ITER, lp_max_iter: int = LP_MAX_ITER) -> SnapResult:
    """Move the particles and grow the mobile ones to the jamming point of the network.

    Parameters
    ----------
    packing : Packing
        A nearly jammed packing, with its contact network (``packing.contacts``, or
        ``contacts``, e.g. from :func:`jamcert.md.generate_packing`) or without one (then
        the contacts are proposed from the gaps, overlaps down to ζ = −``LP_MAX_OVERLAP``
        are accepted, and the LP chain snaps it).
    contacts : list of (i, j) or (i, j, image), optional
        Overrides the packing's contacts.
    forces : (M,) array, optional
        Starting multipliers, one per contact (e.g. the MD forces); default: the
        approximate self-stress of A (:func:`initial_stress`).
    tol : float
        Target for max |ζ| over the contacts and for ‖A f‖ / ‖|A| |f|‖.
    max_iter : int
        Newton iterations per active-set round.
    method : {"auto", "newton", "sqp"}
        ``"newton"``: Newton on the optimality conditions of the listed contacts
        (ζ = 0), with the active-set rounds.  ``"sqp"``: a trust-region SQP for
        max t s.t. ζ_p ≥ 0 over every near pair (listed or not), each step a convex QP
        (Clarabel) with the Hessian H(f) − k A Aᵀ − μ D of the Lagrangian made negative
        definite; every iterate is overlap-free (the mobile particles are shrunk to
        the first touching after each trial step) and t increases at every accepted
        step.  Once its active set is stable and its steps small, the active pairs
        (as contacts) and the QP duals (as forces) go to the Newton polish, so ζ = 0
        holds exactly; the contact list may then differ from the input one
        (``dropped``/``added``).  ``"auto"`` (default): Newton; when it raises
        :class:`SnapError`, the LP chain from the input packing, and when that fails
        too, the SQP (disks and spheres: the LP chain first); on a packing without
        contacts, the LP chain, then Newton and the SQP on the proposed contacts.  ``"lp"``: chained
        sparse LPs (CALiPPSO; max δt s.t.
        ζ_p + ∇ζ_pᵀ δQ + c_p δt ≥ 0 over every near pair, in a trust region), each step
        moved with the exact ζ and restored overlap-free, then the Newton polish on the
        LP's active pairs (:mod:`jamcert.snap.lp_chain`).
    sqp_max_iter : int
        Most QPs the SQP solves.
    lp_max_iter : int
        Most LPs the LP chain solves.

    Returns
    -------
    SnapResult
        ``method`` says which method produced it, ``newton_error`` why Newton failed
        (``"auto"``).

    Raises
    ------
    InvalidPackingError
        No contacts, every particle frozen, or bad ``tol``/``max_iter``/``forces``/
        ``method``/``sqp_max_iter``.
    SnapError
        Newton: no convergence, more than ``SNAP_MAX_DAMPED`` steps longer than
        ``SNAP_MAX_STEP``, a singular system, or an active set still changing after
        ``SNAP_MAX_ROUNDS`` rounds.  SQP (and ``"auto"`` when
        both fail): no jamming point found within ``sqp_max_iter`` QPs, or the trust
        region collapsed; the message gives both reasons.
    OverlapError
        The input already overlaps.
    """
    if method not in METHODS:
        raise InvalidPackingError(f"snap_to_contact: method must be one of {METHODS} "
                                  f"(got {method!r})")
    if not tol > 0:
        raise InvalidPackingError(f"snap_to_contact: tol must be > 0 (got {tol!r})")
    if int(max_iter) < 1:
        raise InvalidPackingError(f"snap_to_contact: max_iter must be >= 1 (got {max_iter!r})")
    if int(lp_max_iter) < 1:
        raise InvalidPackingError(f"snap_to_contact: lp_max_iter must be >= 1 (got "
                                  f"{lp_max_iter!r})")
    if int(sqp_max_iter) < 1:
        raise InvalidPackingError(f"snap_to_contact: sqp_max_iter must be >= 1 (got "
                                  f"{sqp_max_iter!r})")
    if contacts is not None:
        packing = packing.replace(contacts=contacts)
    lp_route = method == "lp" or (method == "auto" and not packing.contacts)
    if not packing.contacts and not lp_route:
        raise InvalidPackingError("snap_to_contact: contacts: the packing has no contact list "
                                  "(attach one, e.g. from jamcert.md.generate_packing, or use "
                                  "method='lp' or 'auto', which propose contacts from the gaps)")
    if packing.frozen.all():
        raise InvalidPackingError("snap_to_contact: frozen: every particle is frozen")
    contact_list = list(packing.contacts or ())
    if forces is not None:
        forces = np.asarray(forces, dtype=float)
        if forces.shape != (len(contact_list),) or not np.all(np.isfinite(forces)):
            raise InvalidPackingError(f"snap_to_contact: forces must be {len(contact_list)} "
                                      f"finite numbers, one per contact (got shape "
                                      f"{forces.shape})")
    grow = ~packing.frozen
    amin = float(packing.semiaxes.min())
    proposal = None
    if lp_route:
        # small overlaps are input here (packings of other tools): the proposal checks
        # them against LP_MAX_OVERLAP instead of the contact tolerance
        allnet = snap_sqp.all_pairs(packing)
        if not contact_list:
            prop = snap_lp.propose_contacts(packing, allnet)
            contact_list, proposal = prop.contacts, prop.as_dict()
        # "auto" without a list: the LP chain, then Newton and the SQP on the proposal
        # (when the input does not overlap): a vertex of the LP picks one self-stress of
        # several, which may leave Newton's system singular (the frozen lattices)
        order = ["lp"] if method == "lp" or float(allnet.zeta.min(initial=0.0)) < 0 else [
            "lp", "newton", "sqp"]
    else:
        # with a list: Newton first (quadratic from MD states), then the LP chain, measured
        # 10-100x cheaper than the SQP's QPs on sphere packings (docs/snap.md); the SQP,
        # with its Hessian, is the last resort.  Disks and spheres jam at first order only,
        # which is what the LP chain finds; Newton finds any KKT point of the list, and on
        # 100 MD spheres (p = 1e6) it converged to one with a floppy mode of positive
        # curvature (certify: inconclusive) where the LP chain reached a jamming point
        auto = ["lp", "newton", "sqp"] if packing.round else ["newton", "lp", "sqp"]
        order = {"auto": auto, "newton": ["newton"], "sqp": ["sqp"]}[method]
        allnet = None
    errors = []
    inexact = None  # a result without an exact self-stress, kept in case no later route works
    for route in order:
        try:
            res = _snap_by(route, packing, allnet, contact_list, forces, grow, tol, max_iter,
                           amin, lp_max_iter, sqp_max_iter, proposal, "; ".join(errors) or None)
            if res.residual <= tol or route == order[-1]:
                return res
            # a degenerate optimum whose gaps Gauss–Newton closed (several self-stresses):
            # it touches but is not the jamming point, and its stress is approximate. The
            # rectangular lattice shrunk by 1e-5: Newton left the ellipses rotated by 2.1e-7
            # with ||Af||/|||A||f||| = 1.7e-7 (certify: no exact self-stress, inconclusive);
            # the LP chain and the SQP come back to 1e-10 and 1e-16 rad (jammed, order 2)
            errors.append(f"{ROUTE_NAMES[route]}: touching, but its self-stress is approximate "
                          f"(||Af||/|||A||f||| = {res.residual:.2g} > tol {tol:g}: a degenerate "
                          "optimum, not the jamming point)")
            inexact = inexact or res
            continue
        except SnapError as exc:
            if len(order) == 1:
                raise
            errors.append(f"{ROUTE_NAMES[route]}: {exc}")
            if isinstance(exc, NotNearJammingError):
                # a measured climb: the later methods would climb the same way (the SQP at
                # N = 1000 ellipses: 200 QPs, 639 s, then the same failure)
                rest = [ROUTE_NAMES[r] for r in order[order.index(route) + 1:]]
                skipped = f" ({', '.join(rest)} not tried: they would climb too)" if rest else ""
                raise NotNearJammingError("snap_to_contact: " + "; ".join(errors) +
                                          skipped) from exc
    if inexact is not None:  # the later routes failed: the touching result, with the reasons
        return replace(inexact, newton_error="; ".join(errors))
    raise SnapError("snap_to_contact: every method failed: " + "; ".join(errors))


#: How the routes are named in error messages and reports.
ROUTE_NAMES = {"newton": "Newton", "lp": "LP chain", "sqp": "SQP"}


def _snap_by(route, packing, allnet, contact_list, forces, grow, tol, max_iter, amin,
             lp_max_iter, sqp_max_iter, proposal, failed) -> SnapResult:
    """One method of :func:`snap_to_contact`; ``failed`` says why the earlier ones failed."""
    if route == "lp":
        allnet = snap_sqp.all_pairs(packing) if allnet is None else allnet
        return _lp_result(packing, allnet, contact_list, grow, tol, max_iter, amin, lp_max_iter,
                          proposal, failed)
    net0 = contact_network(packing.replace(contacts=contact_list))  # OverlapError on overlap
    before = float(np.abs(net0.zeta).max())
    if route == "newton":
        out = newton_rounds(packing, contact_list, forces, grow, tol, max_iter, amin)
        return _result(packing, contact_list, out, 0.0, 0.0, before, amin, tol, "newton", 0,
                       failed, 0, proposal)
    climb = snap_sqp.sqp(packing, contact_list, forces, grow, tol, max_iter, amin, sqp_max_iter)
    return _result(packing, contact_list, climb.polish, climb.displacement, climb.log_scale,
                   before, amin, tol, "sqp", climb.iterations, failed, 0, proposal)


def _lp_result(packing, allnet, contact_list, grow, tol, max_iter, amin, lp_max_iter, proposal,
               newton_error) -> SnapResult:
    """The LP chain (:func:`jamcert.snap.lp_chain.lp_chain`) from ``packing`` with
    ``contact_list`` always linearised, and its SnapResult."""
    keys = {pair_key(*cc) for cc in contact_list}
    listed = np.array([k in keys for k in snap_lp.net_keys(allnet)], dtype=bool)
    before = float(np.abs(allnet.zeta[listed]).max(initial=0.0))
    chain = snap_lp.lp_chain(packing, contact_list, grow, tol, max_iter, amin, lp_max_iter)
    return _result(packing, contact_list, chain.polish, chain.displacement, chain.log_scale,
                   before, amin, tol, "lp", 0, newton_error, chain.iterations, proposal)


def _result(packing, contact_list, out, total_pre, log_pre, before, amin, tol, used, sqp_iters,
            newton_error, lp_iters, proposal) -> SnapResult:
    """The SnapResult of a polish ``out`` (NewtonRounds) after a climb (SQP or LP chain)
    that moved by ``total_pre`` and grew by ``log_pre``; the final exact-ζ overlap check."""
    current, f, final_list = out.packing, out.forces, out.contacts
    dropped, added, history, steps = out.dropped, out.added, out.history, out.steps
    total = out.displacement + total_pre
    log_scale = out.log_scale + log_pre
    min_force = float((f / f.mean()).min())
    if packing.periodic and not packing.frozen.any():
        # the solve pinned one particle; undo the mean drift by a rigid translation of
        # every particle (exact in a periodic box), so displacements are relative ones
        drift = total[:, :packing.dim].mean(axis=0)
        current = current.replace(centers=current.centers - drift)
        total[:, :packing.dim] -= drift
    final = contact_network(current, tol=tol)  # raises OverlapError on any overlap
    zeta_after = float(np.abs(final.zeta).max())
    touching = contact_network(current, tol=max(tol, DEFAULT_CONTACT_TOL)).unlisted
    if len(touching.get("zeta", ())):
        # pairs that touch without a multiplier (a vertex of the LP picks one self-stress
        # of several; Newton's list may miss a pair its move closed) are contacts too, by
        # the certifier's default tolerance: a list without them would hand the certifier
        # a network the packing does not have
        extra = pair_keys(touching["i"], touching["j"], touching["image"])
        final_list = list(final_list) + extra
        f = np.concatenate([f, np.zeros(len(extra))])
        current = current.replace(contacts=final_list)
        final = contact_network(current, tol=max(tol, DEFAULT_CONTACT_TOL))
        if used == "newton":
            listed = {pair_key(*cc) for cc in contact_list}
            added = list(added) + [cc for cc in extra if pair_key(*cc) not in listed]
    if used != "newton":  # contact changes relative to the input (or proposed) list
        old = {pair_key(*cc): cc for cc in contact_list}
        new = {pair_key(*cc): cc for cc in final_list}
        dropped = [old[kk] for kk in old if kk not in new]
        added = [new[kk] for kk in new if kk not in old]
    near = final.near["zeta"]
    system = assemble(current, final, dof_model(current, remove_global_translations=False))
    rot = total[:, packing.dim:]
    return SnapResult(
        packing=current, forces=f / f.mean(), scale=float(np.exp(log_scale)),
        max_translation=float(np.linalg.norm(total[:, :packing.dim], axis=1).max() / amin),
        max_rotation=float(np.abs(rot).max() if packing.dim == 2
                           else np.linalg.norm(rot, axis=1).max()),
        zeta_before=before, zeta_after=zeta_after,
        residual=balance_defect(system.A.tocsc(), f), min_force=min_force,
        min_other_zeta=float(near.min()) if near.size else None,
        iterations=steps, dropped=tuple(dropped), added=tuple(added),
        history=tuple(history), method=used, sqp_iterations=sqp_iters,
        newton_error=newton_error, lp_iterations=lp_iters, proposal=proposal)
