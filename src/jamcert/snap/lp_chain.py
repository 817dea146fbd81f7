"""The LP chain of the snap: contacts proposed from the gaps, then chained sparse LPs.

For a packing without a contact list (e.g. from another tool), :func:`propose_contacts`
finds the near-contact cluster in the distribution of ζ over the candidate pairs: a
nearly jammed packing at reduced pressure p has its contacts open by ~1/p and the next
pairs open by far more, so the sorted ζ show a break (the largest ratio between
consecutive values beyond the fewest contacts a rigid backbone needs).

:func:`lp_chain` then follows CALiPPSO (Artiaco, Díaz Hernández Rojas, Parisi &
Ricci-Tersenghi, arXiv:2203.05654): each step linearises every near pair p (those
proposed and any within a margin of the trust radius) and solves the sparse LP

    maximise δt  subject to  ζ_p + ∇ζ_pᵀ δQ + c_p δt ≥ 0,   |δQ_k| ≤ ℓ u_k,  |δt| ≤ ℓ,

with A = ∇_Q ζ the rigidity matrix (`jamcert.rigidity.assemble`), c = ∂ζ/∂t
(:func:`jamcert.snap.newton.size_derivative`) and u_k the smallest semiaxis for a
translation, 1 rad for a rotation.  It is the SQP's model (:mod:`jamcert.snap.sqp`)
without the Hessian.  By LP duality its optimum is min_f fᵀζ over f ≥ 0, A f = 0,
cᵀf = −1: the multipliers of the active pairs are the self-stress of Eq. (5).  The
particles are moved (exact exponential chart) and grown, the exact ζ of every candidate
pair is computed and the mobile particles are shrunk until none overlaps
(:func:`jamcert.snap.sqp.restore`); a step whose actual gain falls short of the LP's
prediction is rejected and ℓ shrinks.  When the LP's gain and the moves of the loaded
particles are small, the active pairs and the multipliers go to the Newton polish
(:func:`jamcert.snap.newton.newton_rounds`), so ζ = 0 holds to rounding.

Only sparse factorisations run (HiGHS's interior point with crossover, or Clarabel's for
disks, through `jamcert.opt.solve.solve_box_lp`, and the sparse LDLᵀ of
`jamcert.rigidity.ldl` in the polish).  May import: errors,
tolerances, packing, geometry, rigidity, opt, and :mod:`jamcert.snap.newton`,
:mod:`jamcert.snap.sqp`.
"""

from __future__ import annotations

from functools import partial
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..errors import NotNearJammingError, OverlapError, SnapError
from ..geometry.contacts import (
    ContactNetwork,
    backbone_contacts,
    near_contact_cluster,
    pair_key,
    pair_keys,
)
from ..opt.solve import solve_box_lp
from ..packing import Packing, dof_model, local_width
from ..rigidity.assembly import assemble
from ..tolerances import (
    LP_ACCEPT_RATIO,
    LP_ACTIVE,
    LP_ACTIVE_IPM,
    LP_CLIMB_LPS,
    LP_CREEP_DT,
    LP_CREEP_SLOPE,
    LP_DELTA0_FACTOR,
    LP_DONE_DT,
    LP_DONE_SLOPE,
    LP_FAST_GROWTH,
    LP_LINEAR_RATIO,
    LP_MAX_OVERLAP,
    LP_MIN_DELTA,
    LP_MOVE_PENALTY,
    LP_NEAR_RADII,
    LP_PROPOSE_MAX_ZETA,
    LP_REPOLISH_LPS,
    LP_SLOW_CLIMB_LPS,
    LP_TOUCH_FLOOR,
    POLISH_ZETA,
    SNAP_MAX_STEP,
    SQP_GOOD_RATIO,
)
from .newton import NewtonRounds, move_and_grow, newton_rounds, size_derivative
from .sqp import all_pairs, dof_scale, restore


class Proposal(NamedTuple):
    """Contacts proposed from the gaps by :func:`propose_contacts`.

    Attributes
    ----------
    contacts : list of (i, j, image)
        The near-contact cluster, in standard order.
    zeta_max : float
        Largest ζ in the cluster.
    zeta_next : float or None
        Smallest ζ beyond it (None: no other candidate pair).
    zeta_min : float
        Smallest ζ (negative: the input overlaps).
    overlapping : int
        Pairs with ζ < 0 (accepted down to ``LP_MAX_OVERLAP``).
    few : int
        Mobile particles with fewer than d + 1 proposed contacts (rattler candidates).
    """

    contacts: list
    zeta_max: float
    zeta_next: float | None
    zeta_min: float
    overlapping: int
    few: int

    def as_dict(self) -> dict:
        """JSON-ready summary (the contacts as a count)."""
        return {"proposed": len(self.contacts), "zeta_max": self.zeta_max,
                "zeta_next": self.zeta_next, "zeta_min": self.zeta_min,
                "overlapping": self.overlapping, "few_contacts": self.few}


class ChainResult(NamedTuple):
    """Outcome of :func:`lp_chain`.

    Attributes
    ----------
    polish : NewtonRounds
        The Newton polish from the chain's end point (the snapped packing).
    displacement : (N, d + n_rot) float array
        The chain's own local move (the polish's is in ``polish``).
    log_scale : float
        The chain's own change of log-size.
    iterations : int
        LPs solved.
    history : list of tuple
        One entry per LP: (LP's δt, actual gain, step, loaded move, ℓ, active pairs,
        accepted, LP seconds).
    contacts : list of (i, j, image)
        The active pairs handed to the polish.
    """

    polish: NewtonRounds
    displacement: np.ndarray
    log_scale: float
    iterations: int
    history: list
    contacts: list


def net_keys(net: ContactNetwork):
    """Standard-order keys (`jamcert.geometry.contacts.pair_keys`) of the pairs of ``net``."""
    return pair_keys(net.i, net.j, net.image)


def propose_contacts(packing: Packing, net: ContactNetwork | None = None) -> Proposal:
    """The near-contact cluster of the candidate pairs, as contacts to snap.

    The cluster is :func:`jamcert.geometry.contacts.near_contact_cluster` over the exact ζ
    of the candidate pairs, with at least the contacts a rigid backbone of the mobile
    particles needs (:func:`jamcert.geometry.contacts.backbone_contacts`).

    Parameters
    ----------
    packing : Packing
    net : ContactNetwork, optional
        The candidate pairs with their exact ζ (default: :func:`jamcert.snap.sqp.all_pairs`).

    Returns
    -------
    Proposal

    Raises
    ------
    OverlapError
        Some pair overlaps by more than ``LP_MAX_OVERLAP`` (ζ < −LP_MAX_OVERLAP).
    SnapError
        No candidate pair lies within ``LP_PROPOSE_MAX_ZETA``: nothing to snap.
    """
    net = all_pairs(packing) if net is None else net
    z = net.zeta
    bad = np.flatnonzero(z < -LP_MAX_OVERLAP)
    if bad.size:
        bad = bad[np.argsort(z[bad])]
        pairs = [(int(net.i[k]), int(net.j[k]), net.image[k].tolist(), float(z[k])) for k in bad]
        shown = ", ".join(f"({a}, {b}, image {n}): ζ = {v:.3g}" for a, b, n, v in pairs[:5])
        raise OverlapError(f"snap_to_contact: {len(pairs)} pair(s) overlap by more than the "
                           f"{LP_MAX_OVERLAP:g} the snap accepts: {shown}", pairs)
    order = np.argsort(z)
    zs = z[order]
    cut = near_contact_cluster(zs, backbone_contacts(packing.dim, int((~packing.frozen).sum())))
    if cut == 0:
        raise SnapError(f"snap_to_contact: no pair lies within ζ < {LP_PROPOSE_MAX_ZETA:g}: "
                        "the packing is not nearly jammed")
    chosen = order[:cut]
    count = np.zeros(packing.n, dtype=np.int64)
    np.add.at(count, net.i[chosen], 1)
    np.add.at(count, net.j[chosen], 1)
    few = int(((count < packing.dim + 1) & ~packing.frozen).sum())
    contacts = pair_keys(net.i[chosen], net.j[chosen], net.image[chosen])
    return Proposal(contacts, float(zs[cut - 1]), float(zs[cut]) if cut < zs.size else None,
                    float(zs[0]), int((zs < 0).sum()), few)


def _lp_step(current, dof, unit, grow, net, ell, penalised=True, backend="highs"):
    """Solve the LP (module docstring) on the pairs of ``net``; (δQ, δt, y) or None.

    δQ = δQ⁺ − δQ⁻ with a cost of ``LP_MOVE_PENALTY``/(n u_k) per unit of |δQ_k|: moving
    every DOF by ℓ costs LP_MOVE_PENALTY·ℓ in δt.  Without it a move along a floppy mode,
    which gains nothing at first order, is as good as none, and the simplex goes to a
    vertex of the box: near the jamming point of ``ellipsoid_among_six`` it rotated the
    ellipsoid by 2e-7 to a point where H_V was no longer negative definite, and even
    the first step from the shrunk scene (gaining 1e-5) slid it by 5e-9.
    """
    system = assemble(current, net, dof)
    A = system.A.tocsc()
    c = size_derivative(current, net, grow)
    n = A.shape[0]
    # farkas=False: an infeasible LP is a failed step here like any other non-optimal one,
    # and HiGHS's dual ray would cost a second solve
    if not penalised:  # no move penalty: HiGHS's multipliers are a vertex's, a self-stress exactly
        G = sp.hstack([A.T, sp.csc_matrix(c[:, None])], format="csc")
        bound = np.concatenate([ell * unit, [ell]])
        res = solve_box_lp(np.r_[np.zeros(n), -1.0], G, -net.zeta, -bound, bound, farkas=False,
                           backend=backend)
        return (None if res.status != "optimal" else (res.x[:n], float(res.x[n]), res.y)), res
    G = sp.hstack([A.T, -A.T, sp.csc_matrix(c[:, None])], format="csc")
    penalty = LP_MOVE_PENALTY / (max(n, 1) * unit)
    cost = np.concatenate([penalty, penalty, [-1.0]])
    upper = np.concatenate([ell * unit, ell * unit, [ell]])
    lower = np.concatenate([np.zeros(2 * n), [-ell]])
    res = solve_box_lp(cost, G, -net.zeta, lower, upper, farkas=False, backend=backend)
    if res.status != "optimal":
        return None, res
    return (res.x[:n] - res.x[n:2 * n], float(res.x[2 * n]), res.y), res


def _active(multipliers):
    """The pairs whose multiplier exceeds ``LP_ACTIVE`` × the largest, in standard order."""
    top = max(max(multipliers.values(), default=0.0), 1e-300)
    return sorted(k for k, v in multipliers.items() if v > LP_ACTIVE * top)


def _plain_multipliers(current, dof, unit, grow, allnet, keep, ell):
    """Pair → multiplier of the plain LP (no move penalty) at ``current``: a vertex's,
    a self-stress exactly; ℓ at least ``LP_DONE_DT`` (below the gaps every row is slack
    and the multipliers vanish).  Its move is not taken."""
    keys = net_keys(allnet)
    sel = np.flatnonzero((allnet.zeta < LP_NEAR_RADII * ell)
                         | np.array([k in keep for k in keys], dtype=bool))
    plain, _ = _lp_step(current, dof, unit, grow, allnet.select(sel), max(ell, LP_DONE_DT),
                        penalised=False)
    return {} if plain is None else dict(zip([keys[k] for k in sel], plain[2], strict=True))


def _polish(current, multipliers, plain, grow, tol, max_iter, amin, degenerate_ok):
    """Newton polish at the end of the chain; (NewtonRounds, contacts).

    Three starts, in order: the active pairs and multipliers of the penalised LP (a
    self-stress up to ‖A y‖ ~ the penalty; several self-stresses mixed, which the
    shrunk `ellipsoid_among_six` needs); those of the plain LP (``plain()``: a vertex,
    exact); those with the least-squares stress, a singular optimality system then being
    a degenerate optimum if ``degenerate_ok`` (only when the LP found no first-order gain
    at a trust radius far above the gaps).  Measured: at the end of the packing-generation chain
    the first two met a singular system.
    """
    contacts = _active(multipliers)
    for start in (lambda: multipliers, plain):
        found = start()
        if not found:
            continue
        contacts = _active(found)
        try:
            return newton_rounds(current, contacts, np.array([found[k] for k in contacts]),
                                 grow, tol, max_iter, amin), contacts
        except SnapError:
            pass
    return newton_rounds(current, contacts, None, grow, tol, max_iter, amin,
                         degenerate_ok=degenerate_ok), contacts


def lp_chain(packing: Packing, proposed, grow, tol: float, max_iter: int, amin: float,
             max_lps: int) -> ChainResult:
    """Chained sparse LPs from ``packing`` to its jamming point, then the Newton polish.

    Parameters
    ----------
    packing : Packing
        The start; may overlap by up to ``LP_MAX_OVERLAP`` (the first step removes it).
    proposed : list of (i, j, image)
        Pairs always linearised (the proposed or listed contacts).
    grow : (N,) bool array
        The particles whose common log-size t is maximised.
    tol, max_iter, amin :
        As for :func:`jamcert.snap.newton.newton_rounds` (``max_iter``: the polish's).
    max_lps : int
        Most LPs.

    Returns
    -------
    ChainResult

    Raises
    ------
    SnapError
        No jamming point within ``max_lps`` LPs, the trust radius collapsed, or the
        size restoration failed.
    """
    d = packing.dim
    pin = packing.periodic and not packing.frozen.any()
    dof = dof_model(packing, remove_global_translations=pin)
    unit = dof_scale(dof, d, amin)
    keep = {pair_key(*cc) for cc in proposed}
    # disks and spheres jam at first order, so their only floppy modes at a jamming point
    # are rattlers' moves, which the move penalty would merely tidy; without it the LP
    # has half the columns (1000 MD spheres: 0.9–1.5 s CPU per LP instead of 2.2–3.5 s)
    penalised = not packing.round
    # Clarabel's interior point solves the chain's LPs faster than HiGHS's (CPU s per LP:
    # 10⁴ MD disks 3.4-3.9 against 11.3-11.4; 1000 MD ellipses 0.3 against 1.4; 1000 MD
    # ellipsoids 7.5 against 100), with QDLDL on the KKT system in 2D and faer's supernodal
    # Cholesky in 3D, where QDLDL took 46 s on the ellipsoids' LP and faer 2.3-2.7x QDLDL's
    # time on the disks' (docs/snap.md).  Not spheres: their unpenalised LPs are small
    # for HiGHS (1000 MD spheres, the whole chain: 16 LPs in 25 CPU s against 17 in 42
    # with faer).  Clarabel's multipliers are the optimal face's centre's, so an active pair is
    # one above LP_ACTIVE_IPM of the largest, and the polish starts from a vertex (below)
    backend = "clarabel" if d == 2 else "highs" if packing.round else "clarabel-faer"
    active_rtol = LP_ACTIVE if backend == "highs" else LP_ACTIVE_IPM
    current = packing
    allnet = all_pairs(current)
    listed = np.array([k in keep for k in net_keys(allnet)], dtype=bool)
    zmax = max(float(np.abs(allnet.zeta[listed]).max(initial=0.0)), LP_TOUCH_FLOOR)
    ell = min(LP_DELTA0_FACTOR * zmax, SNAP_MAX_STEP)
    total = np.zeros((packing.n, local_width(d)))
    log_scale = 0.0
    history, polish_error, was_small, climb, creep = [], None, False, 0, 0
    retry_at = [0, 0]  # the next LP at which a polish may be tried: at the end, in a creep
    polish_failed = 0  # failed polishes during the current creep
    if float(np.abs(allnet.zeta[listed]).max(initial=0.0)) <= POLISH_ZETA:
        # the proposed contacts touch already: the packing sits at (or within rounding of)
        # the jamming point of that network, where the LP gains nothing at first order and
        # would only slide along floppy modes (Fig. 5); the Newton polish decides directly
        try:
            out = newton_rounds(packing, sorted(keep), None, grow, tol, max_iter, amin)
        except SnapError as exc:
            polish_error = str(exc)
        else:
            return ChainResult(out, total, 0.0, 0, history, sorted(keep))
    for it in range(max_lps):
        keys = net_keys(allnet)
        sel = np.flatnonzero((allnet.zeta < LP_NEAR_RADII * ell)
                             | np.array([k in keep for k in keys], dtype=bool))
        net = allnet.select(sel)
        keys = [keys[k] for k in sel]
        step_out, res = _lp_step(current, dof, unit, grow, net, ell, penalised, backend)
        if step_out is None:
            ell *= 0.25
            history.append((None, None, None, None, ell, 0, False, res.wall_time))
            if ell < LP_MIN_DELTA:
                break
            continue
        dQ, dt, y = step_out
        local = dof.expand(dQ)
        step = max(np.abs(local[:, :d]).max() / amin, np.abs(local[:, d:]).max(initial=0.0),
                   abs(dt))
        act = y > active_rtol * max(float(y.max(initial=0.0)), 1e-300)
        loaded = np.zeros(packing.n, dtype=bool)
        loaded[net.i[act]] = loaded[net.j[act]] = True
        lmove = float(np.abs(local[loaded]).max(initial=0.0) / amin) if loaded.any() else 0.0
        moved = move_and_grow(current, local, dt, grow)
        back = restore(moved, grow, all_pairs(moved))
        actual = dt + back.log_scale
        # a step that only removes overlaps (δt ≤ 0) is accepted once restored; a growing
        # one must keep most of its predicted gain (the nonlinearity is O(ℓ²))
        accept = back.packing is not None and (dt <= 0 or actual >= LP_ACCEPT_RATIO * dt)
        history.append((dt, actual, step, lmove, ell, int(act.sum()), bool(accept), res.wall_time))
        if accept:
            current, allnet = back.packing, back.net
            log_scale += actual
            total += local
            # a climb: the loaded particles keep moving by the largest step allowed
            climb = climb + 1 if ell >= SNAP_MAX_STEP and lmove >= 0.5 * ell else 0
            if climb >= LP_CLIMB_LPS:
                gains = [h[1] for h in history[-climb:]]
                raise NotNearJammingError(
                    f"snap_to_contact: the LP chain climbs steadily: {climb} LPs in a row moved "
                    f"the loaded particles by the largest step ({SNAP_MAX_STEP:g} smallest "
                    f"semiaxes) and grew them by {min(gains):.2g}–{max(gains):.2g} each in "
                    f"log-size (total {log_scale:.3g} after {it + 1} LPs, largest move "
                    f"{np.linalg.norm(total[:, :d], axis=1).max() / amin:.3g} smallest "
                    "semiaxes): the packing is not near a jamming point (it can be compressed "
                    "along a collective mode without overlap)")
            # unpenalised, the unloaded particles (rattlers) go to the box's corners: only
            # the loaded ones say whether ℓ limited the step
            if (step if penalised else lmove) >= 0.99 * ell and actual >= SQP_GOOD_RATIO * dt:
                grow_by = LP_FAST_GROWTH if actual >= LP_LINEAR_RATIO * dt else 2.0
                ell = min(grow_by * ell, SNAP_MAX_STEP)
        else:
            ell = 0.25 * min(ell, step)
        # done: the LP gains little and not in proportion to ℓ, or ℓ is below what the
        # LP resolves (its feasibility tolerance; it then "gains" up to ℓ from rounding)
        floor = ell <= LP_DONE_DT
        small = abs(dt) <= LP_DONE_DT and (abs(dt) <= LP_DONE_SLOPE * ell or floor)
        # a creep: the LP keeps predicting small gains that the curvature it does not see
        # takes back (hypostatic ellipses near their jamming point: 2e-8 per LP for 140
        # LPs); Newton, with the Hessian, may finish from there.  Not for disks and
        # spheres: they jam at first order, where the LP sees what Newton sees, and their
        # small gains are contacts being exchanged (1000 MD spheres: ~10 per LP for 12
        # LPs of 1e-8 each, then the LP gains 1e-15), where every attempt met a singular
        # system (4 attempts, 16 s of a 38 s snap)
        creep = creep + 1 if penalised and abs(dt) <= max(LP_CREEP_DT, LP_CREEP_SLOPE * ell) else 0
        polish_failed = polish_failed if creep else 0
        done = small and (was_small or floor)
        # a creep's failed attempt must not hold back the attempt at the chain's end
        due = it >= retry_at[0] if done else (creep >= LP_REPOLISH_LPS and it >= retry_at[1])
        if creep >= LP_SLOW_CLIMB_LPS and polish_failed >= 2:
            # the last LP_SLOW_CLIMB_LPS only: a creep that decayed to a plateau is a climb
            gains = [h[1] for h in history[-LP_SLOW_CLIMB_LPS:] if h[6]]
            third = max(len(gains) // 3, 1)
            if len(gains) >= 3 and np.mean(gains[-third:]) >= 0.5 * np.mean(gains[:third]):
                raise NotNearJammingError(
                    f"snap_to_contact: the LP chain climbs slowly: {creep} LPs in a row gained "
                    f"{min(gains):.2g}–{max(gains):.2g} each in log-size at trust radius "
                    f"{ell:.2g} without slowing (total {log_scale:.3g} after {it + 1} LPs), "
                    f"and {polish_failed} Newton polishes from there failed (last: "
                    f"{polish_error}): the packing densifies along soft collective modes, so "
                    "it is not near a jamming point along them, and the first-order LPs "
                    "creep there (MD packings of hypostatic particles stay so at any "
                    "pressure, docs/snap.md: a higher pressure need not help)")
        if due:
            try:
                # a degenerate optimum only where the LP gains nothing: during a creep it
                # still gains, and the Gauss–Newton fallback would close the gaps of a
                # packing that can still grow (measured: `inconclusive` on the
                # packing-generation file)
                # Clarabel's multipliers at the end of a chain spread over the optimal face
                # (10⁴ disks: 21,472 pairs above LP_ACTIVE_IPM where a vertex has ~19,000,
                # and Newton stalled at 3e-7 on them): round particles' polish starts from
                # a HiGHS vertex (their own LP's, if HiGHS solved it); the penalised LP's
                # active multipliers (several self-stresses mixed, which the shrunk
                # `ellipsoid_among_six` needs) are tried before the plain LP's vertex
                vertex = backend == "highs" and not penalised
                plain = dict if vertex else partial(_plain_multipliers, current, dof, unit,
                                                    grow, allnet, keep, ell)
                first = ({k: v for k, v, a in zip(keys, y, act, strict=True) if a}
                         if penalised or vertex else {})
                out, contacts = _polish(current, first, plain, grow, tol, max_iter, amin,
                                        degenerate_ok=done)
            except SnapError as exc:  # not yet close enough: go on
                polish_error = str(exc)
                polish_failed = polish_failed + 1 if creep else 0
                retry_at[0 if done else 1] = it + LP_REPOLISH_LPS
            else:
                return ChainResult(out, total, log_scale, it + 1, history, contacts)
        if not accept and ell < LP_MIN_DELTA:
            break
        was_small = small
    raise SnapError(f"snap_to_contact: the LP chain found no jamming point after {len(history)} "
                    f"LPs (trust radius {ell:.3g}; last Newton polish: "
                    f"{polish_error or 'not tried'})")
