"""`certify`: the jamming test of Section V.C with the numerics of Section VI.B.

1. Contacts, then rattlers removed recursively (fewer than d + 1 contacts): the `Backbone`.
2. Null spaces of A (`first_order.find_null_spaces`), then the self-stress
   (`first_order.find_self_stress`).  None, a unique one of both signs, or LP (13) finding
   none ⇒ ``not_jammed`` at first order, with a strict first-order flex checked by motion.
   A non-strict self-stress ⇒ particles whose contacts carry no force in any self-stress
   are rattlers and the analysis starts again; if that does not resolve it ⇒ ``inconclusive``.
3. No floppy mode (A of full row rank) ⇒ ``jammed`` at first order.
4. Second order (`second_order`): H_V = Vᵀ H(f) V.  Negative definite ⇒ ``jammed``
   (pre-stress stable); a positive eigenvalue with a unique self-stress ⇒ ``not_jammed``
   with the flex (Q̇, Q̈) of LP (18), checked by motion; several self-stresses ⇒ the
   pre-stress SDP.  Large packings decide on H_k = k A Aᵀ − H(f) instead.
5. ``jammed`` with ``rigorous=True``: the proof of `rigorous.attach_proof`.

``method`` chooses the route of steps 2–4 (`routes`): dense, sparse, or "auto", which
picks by N_f and falls back to the next LP backend or to the dense route when a route
fails; ``checks.route`` records what ran.

Each stage returns a frozen record (`stages`); the `Stopwatch` (timings and fallbacks) is
the only object passed along that changes.

Sign convention (docs/architecture.md, "Signs"): the *largest* eigenvalue of H_V decides.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..geometry.contacts import (
    backbone_contacts,
    contact_network,
    near_contact_cluster,
    remove_rattlers,
)
from ..packing import Packing
from ..rigidity.assembly import RigidSystem, assemble, balance_defect
from ..tolerances import (
    DEFAULT_CONTACT_TOL,
    DENSE_DOF_LIMIT,
    GAP_EXPLAINS_DEFECT,
    MAX_RATTLER_RESTARTS,
    NEAR_PAIR_BAND,
    NEAR_PAIR_SUGGEST_FACTOR,
    NEAR_PAIRS_SHOWN,
    RANK_RTOL,
    SPARSE_FIRST_DOF,
)
from .certificate import Certificate, format_bound, suggested_contact_tol
from .first_order import (
    find_null_spaces,
    find_self_stress,
    first_order_flex,
    idle_particles,
    only_trivial_motions,
    rattler_flex,
)
from .margins import BELOW, side
from .rigorous import attach_proof, float_estimate, rescaled_estimate
from .routes import check_dense_size, check_method, dense_would_repeat, lp_solvers, route_record
from .second_order import hk_test, hv_test
from .stages import (
    Backbone,
    NullSpaceResult,
    Outcome,
    Stopwatch,
    drop_idle,
    inconclusive,
    make_backbone,
    preceded_by,
)


def certify(
    packing: Packing,
    *,
    contacts=None,
    contact_tol: float = DEFAULT_CONTACT_TOL,
    gap_tol: float | None = None,
    solver: str = "clarabel",
    rigorous: bool = False,
    keep_rattlers: bool = False,
    rank_rtol: float | None = None,
    k: float | None = None,
    trust_contacts: bool = False,
    method: str = "auto",
) -> Certificate:
    """Certify whether ``packing`` is jammed (Section V.C of Donev et al. 2007).

    Parameters
    ----------
    packing : Packing
    contacts : list of (i, j) or (i, j, image), optional
        Explicit contact network (overrides the packing's own and detection).
    contact_tol, gap_tol : float
        Contact detection tolerances (see :func:`jamcert.geometry.contact_network`).
    solver : str
        LP/SDP backend: "clarabel" (default), "highs", "osqp", "scs".
    rigorous : bool
        Attempt a rigorous proof that H_k ≻ 0 for a ``jammed`` verdict (interval
        Cholesky / Rump's test on an enclosure of H_k); its outcome goes to
        ``Certificate.rigorous`` and, on success, ``evidence = "rigorous"``.
    keep_rattlers : bool
        Keep rattlers in the analysis instead of excluding them.
    rank_rtol : float, optional
        Singular values of A below rank_rtol·σ_max are zero.  Default (None): 1e-9, and a
        drop by ≥ 10³ between consecutive singular values below 10⁻³σ_max also ends the
        range (`jamcert.rigidity.spectral.numerical_rank`) — the approximate self-stress of a
        packing from MD at finite pressure.
    k : float, optional
        Stiffness for H_k = k A Aᵀ − H in the rigorous proof (default: chosen to
        maximise the certified margin).
    trust_contacts : bool
        With an explicit contact list that leaves out touching pairs (|ζ| ≤ contact_tol;
        ``checks.unlisted_touching``), a ``not_jammed`` answer becomes ``inconclusive``
        (the motion may run into the missing contacts) unless this is True.  ``jammed``
        stands either way: more constraints cannot unjam.
    method : {"auto", "dense", "sparse"}
        The route (`jamcert.pipeline.routes`): "dense" (SVD, H_V, pre-stress SDP; N_f ≤
        DENSE_DOF_LIMIT), "sparse" (shift-invert, H_k, bundle method), or "auto" (default):
        the measured rules of docs/auto.md, falling back to the next LP backend or to the
        dense route when a route fails.  ``checks.route`` records what ran and every
        fallback.

    Returns
    -------
    Certificate
    """
    check_method(method)
    solvers = lp_solvers(method, solver)
    clock = Stopwatch()
    if contacts is not None:
        packing = packing.replace(contacts=contacts)
    # every stage computes with lengths in a particle size, so that verdicts and margins do
    # not depend on the user's unit; the certificate reports motions in the user's units,
    # and a proof is carried out on an exact (power-of-two) copy of the stored geometry
    unit = packing.length_unit()
    # the stored semiaxes: a rescaling could round a merged pair to equality
    merged = {int(i): packing.semiaxes[i] for i in packing.merged_shapes()}
    exact = exact_copy(packing, unit)
    packing = packing if unit == 1.0 else packing.rescaled(1.0 / unit)
    with clock("contacts"):
        net = contact_network(packing, tol=contact_tol, gap_tol=None if gap_tol is None else gap_tol / unit,
                              n_near=None)
    if keep_rattlers:
        rattlers = np.zeros(packing.n, dtype=bool)
        keep = np.ones(net.m, dtype=bool)
    else:
        rattlers, keep = remove_rattlers(packing.n, packing.dim, net.i, net.j, packing.frozen)
    # open "contacts" (a packing at finite pressure): the summary suggests snapping
    checks = {"contact_zeta_max": float(np.abs(net.zeta).max()) if net.m else 0.0,
              "length_unit": unit, **network_checks(net, contact_tol, packing)}
    backbone = make_backbone(packing, net, rattlers, keep)
    for restart in range(MAX_RATTLER_RESTARTS + 1):
        analysis = analyse(backbone, solvers=solvers, rank_rtol=rank_rtol, rigorous=rigorous, k=k,
                           clock=clock, proof_packing=exact, method=method)
        checks.update(analysis.outcome.checks)
        if analysis.idle is None or restart == MAX_RATTLER_RESTARTS:
            break
        # a non-strict self-stress: its idle particles are rattlers, start again
        backbone = drop_idle(packing, backbone, analysis.idle)
    outcome = network_caveats(analysis.outcome, checks, contact_tol, trust_contacts)
    outcome = shape_caveats(outcome, checks, packing, merged, analysis.backbone)
    return _certificate(replace(analysis, outcome=outcome), checks, clock, unit, method)


def _pair_list(d, k):
    return [int(d["i"][k]), int(d["j"][k]), [int(v) for v in d["image"][k]]]


def network_checks(net, tol, packing) -> dict:
    """``checks`` entries on the contact network itself (not on the verdict).

    ``near_pairs``: the (at most NEAR_PAIRS_SHOWN) closest non-contacts with
    tol < |ζ| ≤ NEAR_PAIR_BAND·tol, ``{pair, zeta, factor}`` (factor = |ζ|/tol) — a
    slightly larger tolerance changes the network.  ``near_cluster``: with fewer contacts
    than a rigid backbone needs, the near-contact cluster of the gaps when it reaches
    beyond tol (:func:`near_cluster`).  ``unlisted_touching``: with an explicit list, the
    touching pairs it leaves out (``{pair, zeta}``).  ``open_listed``: listed contacts with
    ζ > tol (``{count, zeta_max}``).  Entries appear only when non-empty.
    """
    out = {}
    near = net.near
    cluster = near_cluster(net, packing)
    if cluster:
        out["near_cluster"] = cluster
    if tol > 0 and len(near.get("zeta", ())):
        z = np.abs(np.asarray(near["zeta"], dtype=float))
        band = np.flatnonzero((z > tol) & (z <= NEAR_PAIR_BAND * tol))[:NEAR_PAIRS_SHOWN]
        if band.size:
            out["near_pairs"] = [{"pair": _pair_list(near, k), "zeta": float(near["zeta"][k]),
                                  "factor": float(z[k] / tol)} for k in band]
    # listed contacts beyond tol: a packing at finite pressure with its MD list (gaps up to
    # 0.09 at p = 1e4 were measured, docs/stability.md)
    open_ = net.zeta > tol
    if open_.any():
        out["open_listed"] = {"count": int(open_.sum()), "zeta_max": float(net.zeta.max())}
    un = net.unlisted
    if len(un.get("zeta", ())):
        out["unlisted_touching"] = [{"pair": _pair_list(un, k), "zeta": float(un["zeta"][k])}
                                    for k in range(len(un["zeta"]))]
    return out


def near_cluster(net, packing) -> dict | None:
    """The near-contact cluster of a packing with too few contacts, or None.

    A packing at finite pressure (or from another tool) has gaps of ~1/p at its contacts,
    so at a small ``contact_tol`` it has fewer contacts than a rigid backbone of its mobile
    particles needs (:func:`jamcert.geometry.contacts.backbone_contacts`) and is honestly
    not jammed as it stands.  When the sorted ζ of the contacts and the other candidate
    pairs show a near-contact cluster (:func:`jamcert.geometry.contacts.near_contact_cluster`)
    reaching beyond the contacts, this says so: ``{size, beyond_contact_tol, zeta_min,
    zeta_max, zeta_next, contact_tol}`` (the tolerance that would take the cluster).
    """
    mobile = int((~packing.frozen).sum())
    kmin = backbone_contacts(packing.dim, mobile)
    if net.m >= kmin or mobile == 0:
        return None
    zs = np.sort(np.concatenate([net.zeta, np.asarray(net.near.get("zeta", ()), dtype=float)]))
    cut = near_contact_cluster(zs, kmin)
    if cut <= net.m:
        return None
    zmax = float(zs[cut - 1])
    return {"size": cut, "beyond_contact_tol": cut - net.m, "zeta_min": float(zs[0]),
            "zeta_max": zmax, "zeta_next": float(zs[cut]) if cut < zs.size else None,
            "contact_tol": format_bound(NEAR_PAIR_SUGGEST_FACTOR * abs(zmax), "upper")}


def network_caveats(outcome: Outcome, checks, tol, trust_contacts) -> Outcome:
    """``outcome`` with what the network leaves open said in its reason (Section V.C).

    Unlisted touching pairs (unless ``trust_contacts``) turn ``not_jammed`` into
    ``inconclusive``: the analysis saw a network without them, so its motion is evidence
    for another packing (the motion check stops most such motions already, as they cannot
    move measurably).  ``jammed`` stands: more constraints cannot unjam.
    Near pairs are named in the reason with the tolerance that would include them.
    """
    reason = outcome.reason
    unlisted = checks.get("unlisted_touching")
    if unlisted and not trust_contacts:
        shown = ", ".join(f"{tuple(p['pair'][:2])}" for p in unlisted[:5])
        shown += " ..." if len(unlisted) > 5 else ""
        note = (f"{len(unlisted)} touching pair(s) are missing from the explicit contact list ({shown}; "
                "checks.unlisted_touching); pass trust_contacts=True to analyse the list as given")
        if outcome.verdict == "not_jammed":
            outcome = replace(outcome, verdict="inconclusive", evidence="numerical", motion=None)
            reason = f"{note}: the unjamming motion of the listed contacts proves nothing ({reason})"
        else:
            reason = f"{reason}; {note}"
    opened = checks.get("open_listed")
    if opened:
        reason += (f"; {opened['count']} listed contact(s) are open (zeta up to "
                   f"{opened['zeta_max']:.3g} > contact_tol = {tol:g}; checks.open_listed): the "
                   "verdict is about the listed network closed at its jamming point, not the "
                   "packing as it stands (snap it: jamcert certify FILE --snap)")
    near = checks.get("near_pairs")
    if near:
        zmax = max(abs(p["zeta"]) for p in near)
        reason += (f"; {len(near)} pair(s) lie just outside contact_tol = {tol:g} (|zeta| up to "
                   f"{zmax:.3g}, {zmax / tol:.3g}x; checks.near_pairs): contact_tol = "
                   f"{suggested_contact_tol(near)} would make them contacts and may change the verdict")
    cluster = checks.get("near_cluster")
    if cluster:
        nxt = cluster["zeta_next"]
        reason += (f"; the packing looks nearly jammed but is not at a jamming point at contact_tol "
                   f"= {tol:g}: {cluster['size']} pairs form a near-contact cluster (zeta "
                   f"{cluster['zeta_min']:.2g} ... {cluster['zeta_max']:.2g}"
                   + (f", the next pair at {nxt:.2g}" if nxt is not None else "")
                   + "; checks.near_cluster): snap it to its jamming point (jamcert certify FILE "
                   "--snap, or jamcert.snap_to_contact) or certify that network with contact_tol "
                   f"= {cluster['contact_tol']}")
    return replace(outcome, reason=reason)


def shape_caveats(outcome: Outcome, checks, packing: Packing, merged: dict, backbone: Backbone) -> Outcome:
    """``outcome`` with the shape classes that ``shape_rtol`` merged taken into account.

    A mobile particle whose semiaxes are equal only to ``shape_rtol`` (an ellipse with
    α − 1 = 1e-14 counted as a disk) was analysed without the rotations its stored shape
    has.  Those rotations are floppy modes whose curvature is ~(α − 1)·max|H| (Sec. V.B,
    the sphere point), far below any float test, so ``jammed`` for the merged model says
    nothing about the stored one — Fig. 5's flexible variant at α − 1 = 1e-14 came out
    ``jammed``, order 1, rigorous.  It becomes ``inconclusive``; the particles go to
    ``checks.merged_shapes`` (index, stored semiaxes — ``merged`` maps index to them —,
    largest relative difference).  Other
    verdicts stand: a checked motion of the merged model keeps the orientations fixed,
    a motion of the stored particles as well.
    """
    mobile = [int(i) for i in merged if not packing.frozen[i] and not backbone.rattlers[i]]
    if not mobile or outcome.verdict != "jammed":
        return outcome
    def merged_gap(x):
        # the largest relative difference between neighbouring semiaxes that the class merged
        x = np.sort(x)
        d = np.diff(x)
        merged = (d > 0) & (d <= packing.shape_rtol * x[1:])  # classify_shapes' own test
        return float((d / x[1:])[merged].max())

    rows = [{"particle": i, "semiaxes": merged[i].tolist(), "relative_difference": merged_gap(merged[i])}
            for i in mobile]
    checks["merged_shapes"] = rows
    shown = ", ".join(str(r["particle"]) for r in rows[:5]) + (" ..." if len(rows) > 5 else "")
    worst = max(r["relative_difference"] for r in rows)
    reason = (f"'jammed' holds only for a model in which {len(rows)} mobile particle(s) ({shown}) whose "
              f"semiaxes differ by up to {worst:.2g} (relative, within shape_rtol = "
              f"{packing.shape_rtol:g}) are disks/spheres/spheroids: their remaining rotations are "
              "floppy modes with a curvature ~ that difference, which no float test resolves; make "
              "the semiaxes equal to certify that model (checks.merged_shapes) "
              f"[{outcome.verdict}, order {outcome.order}: {outcome.reason}]")
    proof = outcome.rigorous
    if proof:
        proof = {**proof, "merged_shapes": True,
                 "message": f"{proof.get('message', '')}; for the merged shape model only".lstrip("; ")}
    return replace(outcome, verdict="inconclusive", evidence="numerical", reason=reason, rigorous=proof)


@dataclass(frozen=True, eq=False)
class Analysis:
    """One pass of the test over a backbone.

    Attributes
    ----------
    backbone : Backbone
        What the certificate describes (the analysed one, or the single moved rattler's).
    outcome : Outcome
    system : RigidSystem or None
    nulls : NullSpaceResult or None
    idle : (N,) bool array or None
        Mobile particles that carry no force in a non-strict self-stress: another pass
        with them as rattlers may decide (the outcome is ``inconclusive`` meanwhile).
    """

    backbone: Backbone
    outcome: Outcome
    system: RigidSystem | None = None
    nulls: NullSpaceResult | None = None
    idle: np.ndarray | None = None


def analyse(backbone: Backbone, *, solvers, rank_rtol, rigorous, k, clock, proof_packing=None,
            method="auto") -> Analysis:
    """Section V.C on one backbone: null spaces, self-stress, first or second order, proof.

    Parameters are those of `certify`; ``clock`` collects the timings and fallbacks;
    ``proof_packing`` (see `exact_copy`) is the geometry the proof encloses when the
    backbone's is a rounded rescaling of the stored one; ``solvers`` are the LP backends to
    try in turn (`routes.lp_solvers`; the first is ``certify``'s ``solver``, which the
    second-order LPs use).  With ``method="auto"``, an ``inconclusive`` of the
    sparse route is re-analysed on the dense route when N_f ≤ DENSE_DOF_LIMIT (`routes`).
    """
    first = analyse_on(backbone, solvers=solvers, rank_rtol=rank_rtol, rigorous=rigorous, k=k,
                       clock=clock, proof_packing=proof_packing, method=method)
    nulls, system = first.nulls, first.system
    sparse_tried = system is not None and system.A.shape[1] > 0 and (nulls is None or nulls.V is None)
    if (method != "auto" or first.outcome.verdict != "inconclusive" or first.idle is not None
            or not sparse_tried or system.A.shape[0] > DENSE_DOF_LIMIT
            or dense_would_repeat(first.outcome.checks, nulls)):
        return first
    # nulls None: the sparse null spaces of A and Aᵀ disagreed
    stage = "null_spaces" if nulls is None or not nulls.complete else "second_order"
    clock.fell_back(stage, "sparse", "dense", first.outcome.reason)
    return analyse_on(backbone, solvers=solvers, rank_rtol=rank_rtol, rigorous=rigorous, k=k,
                      clock=clock, proof_packing=proof_packing, method="dense")


def analyse_on(backbone: Backbone, *, solvers, rank_rtol, rigorous, k, clock, proof_packing,
               method) -> Analysis:
    """`analyse` on one route (``method``), without the fallback to the dense route."""
    solver = solvers[0]
    if not backbone.mobile:
        if not backbone.rattlers.any():
            return Analysis(backbone, Outcome("jammed", 1, "numerical",
                                              "no mobile particle: every particle is frozen"))
        # every mobile particle is a rattler: show that one of them can move
        return Analysis(*rattler_flex(backbone, solver=solver, clock=clock))
    if backbone.dof.n_dof == 0:
        return Analysis(backbone, only_trivial_motions())
    with clock("assembly"):
        system = assemble(backbone.packing, backbone.contacts, backbone.dof)
    nf, m = system.A.shape
    check_dense_size(method, nf)
    if m == 0:
        nulls = NullSpaceResult(0, nf)
        return Analysis(backbone, first_order_flex(backbone, system, "no contacts", solvers=solvers,
                                                   clock=clock), system, nulls)
    with clock("null_spaces"):
        # the module's globals, read at call time: tests force the sparse route through them
        nulls = find_null_spaces(system, rank_rtol=rank_rtol, sparse_first_dof=SPARSE_FIRST_DOF,
                                 dense_dof_limit=DENSE_DOF_LIMIT, method=method, clock=clock)
    if isinstance(nulls, Outcome):
        return Analysis(backbone, nulls, system)
    if not nulls.complete:
        return Analysis(backbone, inconclusive(1, "every computed eigenvalue of A^T A is zero: the "
                                                  "self-stress space is larger than the sparse route "
                                                  "resolves", nulls.checks), system, nulls)
    stress = find_self_stress(backbone, system, nulls, solvers=solvers, clock=clock)
    if isinstance(stress, Outcome):
        return Analysis(backbone, preceded_by(nulls.checks, stress), system, nulls)
    checks = {**nulls.checks, **stress.checks}
    f = stress.f
    if stress.kind != "strict":
        idle, n_unloaded = idle_particles(backbone, f)
        outcome = inconclusive(1, f"the self-stress is not strict: {n_unloaded} contact(s) carry no "
                                  "force in any self-stress (Section V.C step 1)", checks, f=f)
        return Analysis(backbone, outcome, system, nulls, idle if idle.any() else None)
    if nulls.n_floppy == 0:
        outcome = Outcome("jammed", 1, "numerical", "a strict self-stress exists and A has full row "
                          "rank (no floppy modes)", f=f, checks=checks)
    else:
        if nulls.V is None:
            second = hk_test(backbone, system, nulls, f, solver=solver, clock=clock)
        else:
            second = hv_test(backbone, system, nulls, f, solver=solver, clock=clock, method=method)
        outcome = preceded_by(checks, second)
    # the auto rank rule counted singular values above the fixed floor as zero (or ones within
    # the decision band below it): the jamming test then ran on an approximate self-stress,
    # i.e. on a nearby network (docs/stability.md, "Conditioning")
    # — unless the stress that decided is itself exact to rounding: the sparse route's
    # zero_rtol is ~sqrt(eps) (eigenvalues of A^T A), 1.6e-8 on an exact lattice whose
    # stress balances to 2.5e-15
    approximate = (outcome.verdict == "jammed" and rank_rtol is None
                   and side(nulls.zero_rtol, RANK_RTOL) != BELOW)
    if approximate:
        defect = balance_defect(system.A, f if outcome.f is None else outcome.f)
        approximate = side(defect, RANK_RTOL) != BELOW
    if approximate:
        alt = analyse(backbone, solvers=solvers, rank_rtol=RANK_RTOL, rigorous=False, k=k, clock=clock,
                      method=method)
        if alt.outcome.verdict == "not_jammed" and alt.outcome.evidence == "witness":
            return replace(alt, outcome=refuted_by_motion(alt.outcome, nulls.zero_rtol))
        gaps = float(np.abs(backbone.contacts.zeta).max(initial=0.0))
        record = {"zero_rtol": nulls.zero_rtol, "rank_rtol_floor": RANK_RTOL,
                  "fixed_floor_verdict": alt.outcome.verdict, "fixed_floor_reason": alt.outcome.reason,
                  "defect": defect, "max_contact_zeta": gaps}
        if alt.outcome.verdict != "jammed" and side(gaps, GAP_EXPLAINS_DEFECT * defect) == BELOW:
            return Analysis(backbone, unexplained_stress(outcome, record), system, nulls)
        outcome = replace(outcome, checks={**outcome.checks, "approximate_stress": record})
    if rigorous and outcome.verdict == "jammed":
        proved_on = (backbone, system) if proof_packing is None else exact_backbone(proof_packing, backbone)
        estimate = float_estimate(outcome, nulls.sigma_max)
        if proof_packing is not None:  # the float λ_min is of the working copy's matrices
            s = float(proof_packing.semiaxes.max() / backbone.packing.semiaxes.max())
            rotations = bool((backbone.dof.ndof > backbone.packing.dim).any())
            estimate = rescaled_estimate(estimate, s, rotations)
        outcome = attach_proof(outcome, *proved_on, k=k, clock=clock, estimate=estimate)
        if approximate and outcome.evidence == "rigorous":
            outcome = replace(outcome, evidence="numerical", reason=outcome.reason + (
                f"; the proof is for a stress with A f != 0: the rank rule counted sigma = "
                f"{nulls.zero_rtol:.3g} sigma_max (above the fixed floor {RANK_RTOL:g}) as zero, so it "
                "holds for a nearby network with an exact self-stress, not for this packing "
                "(checks.approximate_stress)"))
    return Analysis(backbone, outcome, system, nulls)


def unexplained_stress(outcome: Outcome, record: dict) -> Outcome:
    """``inconclusive`` in place of a ``jammed`` that rested on an approximate self-stress
    which the gaps do not explain.

    An MD packing at pressure p has gaps ~1/p at its contacts, and its rigidity matrix has
    an approximate self-stress because the network with the gaps closed has an exact one;
    there the gap rule is meant to find it.  When the contacts touch (|ζ| far below the
    stress's defect ‖A f‖/‖|A| |f|‖) and the fixed floor finds no self-stress, the geometry
    itself has none: no nearby network explains it, and a strict first-order flex exists
    (Farkas), too small for the motion check to resolve.  Measured (docs/stability.md,
    Conditioning): near-concurrent normals at δ = 1e-5 … 1e-7 (|ζ| 2e-16, defect ~0.1 δ;
    truth not jammed) and the snapped rectangular lattice (|ζ| 9e-14, defect ~3e-7).
    """
    return inconclusive(outcome.order, (
        f"no exact self-stress: the auto rank rule counted sigma = {record['zero_rtol']:.3g} "
        f"sigma_max as zero and found a network with that approximate stress jammed, but the "
        f"contacts touch (max |zeta| = {record['max_contact_zeta']:.2g}), far closer than the "
        f"stress's defect ||Af||/|| |A||f| || = {record['defect']:.2g} needs, so no nearby network "
        "explains it; at the fixed rank floor: " + record["fixed_floor_reason"] + " "
        "(checks.approximate_stress)"), {**outcome.checks, "approximate_stress": record})


def refuted_by_motion(outcome: Outcome, zero_rtol: float) -> Outcome:
    """The checked motion ``outcome`` of the fixed rank floor, which overrides a ``jammed``
    that rested on an approximate self-stress (a motion checked on the packing is a proof;
    the approximate stress is a self-stress of a nearby network only)."""
    return replace(outcome, reason=outcome.reason + (
        f"; the auto rank rule had counted sigma = {zero_rtol:.3g} sigma_max as zero (an approximate "
        "self-stress) and found the nearby network with that stress jammed; the checked motion "
        "decides for this packing (checks.approximate_stress)"),
        checks={**outcome.checks, "approximate_stress": {
            "zero_rtol": zero_rtol, "rank_rtol_floor": RANK_RTOL, "refuted_by": "witness"}})


def exact_copy(packing: Packing, unit: float) -> Packing | None:
    """The stored geometry rescaled by the power of two nearest to 1/``unit`` — exact, so a
    proof for it is a proof for the stored packing (ζ is scale-free) — or None when the
    working copy (lengths / ``unit``) is already exact.

    H_k of the two copies are congruent (translation rows scale by a constant): one is
    positive definite iff the other is, so the proof may use the working copy's stress."""
    power = float(2.0 ** np.round(np.log2(unit)))
    return None if power == unit else packing.rescaled(1.0 / power)


def exact_backbone(exact: Packing, backbone: Backbone):
    """`backbone`'s contacts, rattlers and DOF model on the geometry ``exact`` (the same
    particles and pairs, in the same order), with its rigidity system."""
    p = exact.replace(frozen=backbone.packing.frozen, contacts=backbone.contacts.as_list())
    net = contact_network(p, check_overlaps=False)
    bb = Backbone(p.replace(contacts=None), net, np.ones(net.m, dtype=bool), backbone.rattlers,
                  backbone.dof)
    return bb, assemble(bb.packing, net, bb.dof)


def _in_user_units(motion, dim, unit):
    """A motion of the scaled packing in the user's units: translations × unit."""
    if motion is None or unit == 1.0:
        return motion
    out = {}
    for key, x in motion.items():
        x = np.array(x, dtype=float, copy=True)
        x[:, :dim] *= unit
        out[key] = x
    return out


def _certificate(analysis: Analysis, checks, clock, unit, method) -> Certificate:
    bb, out, nulls = analysis.backbone, analysis.outcome, analysis.nulls
    sub = bb.contacts
    rigorous = out.rigorous
    if rigorous is None:
        rigorous = {"attempted": False, "message": "no proof attempted"}
    # the stages of the final pass only: after a rattler restart ``checks`` still holds the
    # earlier passes' entries (e.g. an LP (13) that found the non-strict stress)
    checks["route"] = route_record(method, out.checks, rigorous, clock.fallbacks)
    timings = clock.timings
    return Certificate(
        verdict=out.verdict, order=out.order, evidence=out.evidence, reason=out.reason,
        n_particles=int((~bb.rattlers).sum()), n_dof=int(bb.dof.n_dof), n_contacts=int(sub.m),
        n_stresses=None if nulls is None else nulls.n_stresses,
        n_floppy=None if nulls is None else nulls.n_floppy,
        contacts=sub.as_list(),
        self_stress=None if out.f is None else np.asarray(out.f, dtype=float),
        unjamming_motion=_in_user_units(out.motion, bb.packing.dim, unit),
        max_eig_HV=None if out.max_eig is None else float(out.max_eig),
        rattlers=[int(i) for i in np.flatnonzero(bb.rattlers)], rigorous=rigorous,
        timings=dict(timings), checks=checks,
        details={"network": sub, "system": analysis.system,
                 "stress_basis": None if nulls is None else nulls.S,
                 "floppy_basis": None if nulls is None else nulls.V,
                 "dof": bb.dof},
    )
