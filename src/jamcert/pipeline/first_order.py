"""First order (Section V.C steps 1–2): null spaces of A, the self-stress, first-order flexes.

`find_null_spaces` counts self-stresses and floppy modes (dense SVD or sparse shift-invert),
`find_self_stress` finds a non-negative self-stress (unique one, or LP (13)) and re-checks
it, `idle_particles` names the particles a non-strict stress leaves unloaded, and
`first_order_flex` / `rattler_flex` turn "no self-stress" into a checked unjamming motion.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..packing import dof_model
from ..rigidity.assembly import assemble
from ..rigidity.spectral import null_spaces, sparse_self_stresses
from ..tolerances import (
    DECISION_BAND,
    LP13_BASIS_MAX,
    MIN_GAP,
    PRESTRESS_SDP_MAX_FLOPPY,
    RANK_RTOL,
    STRESS_EPS_TOL,
    STRESS_RESIDUAL_FACTOR,
    STRESS_SIGN_RTOL,
)
from .margins import ABOVE, BELOW, UNDECIDED, side, sign_class
from .routes import for_size, lp14_solvers
from .stages import Backbone, NullSpaceResult, Outcome, SelfStress, inconclusive, preceded_by
from .witness import find_witness


def find_null_spaces(system, *, rank_rtol, sparse_first_dof, dense_dof_limit, method, clock):
    """Self-stresses (null space of A) and floppy modes (null space of Aᵀ), Section VI.B.

    Above ``sparse_first_dof`` DOFs the smaller null space is computed by shift-invert and
    the other follows from rank-nullity (hypoconstrained packings have few stresses,
    overconstrained ones few floppy modes); the dense SVD is used when affordable
    (N_f ≤ ``dense_dof_limit``) and V is needed (several stresses and floppy modes).

    Parameters
    ----------
    system : RigidSystem
    rank_rtol : float or None
        See `jamcert.rigidity.spectral.numerical_rank`.
    sparse_first_dof, dense_dof_limit : int
        `tolerances.SPARSE_FIRST_DOF` and `tolerances.DENSE_DOF_LIMIT` (arguments so that
        a test can force the sparse route).
    method : {"auto", "dense", "sparse"}
        `routes.METHODS`: "dense" is the SVD at any size, "sparse" shift-invert at any
        size (and no floppy basis), "auto" the rule above, and the dense SVD when the
        sparse one resolves no non-zero eigenvalue (logged on ``clock``, a `Stopwatch`).

    Returns
    -------
    NullSpaceResult, or Outcome (inconclusive) when the sparse null spaces of A and Aᵀ
    disagree.
    """
    A = system.A
    nf, m = A.shape
    sparse_first = method == "sparse" or (method == "auto" and nf > sparse_first_dof)
    if sparse_first:
        if m <= nf:
            spec = sparse_self_stresses(A, rank_rtol=rank_rtol)
            n_ss = spec.S.shape[1]
            n_fl, S = nf - m + n_ss, spec.S
            route = "sparse (shift-invert A^T A)"
        else:
            spec = sparse_self_stresses(A.T.tocsc(), rank_rtol=rank_rtol)
            n_fl = spec.S.shape[1]
            n_ss = m - nf + n_fl
            # k above the n_ss that rank-nullity gives: with k = n_ss every computed eigenvalue
            # is zero and the cluster goes to the block iteration (10⁴ MD disks, n_ss = 6:
            # 2.9-4.4 CPU s with k = 6, 0.55-0.62 s with k = 8, the same 6 stresses)
            S = (sparse_self_stresses(A, rank_rtol=rank_rtol, k=max(6, n_ss + 2)).S
                 if n_ss <= LP13_BASIS_MAX else None)
            if S is not None and S.shape[1] != n_ss:
                return inconclusive(1, f"the null spaces of A and A^T disagree ({S.shape[1]} stresses, "
                                       f"{n_ss} by rank-nullity)", {})
            route = "sparse (shift-invert A A^T)"
        record = {"route": route, "gap": spec.gap, "rank_rtol": rank_rtol,
                  "smallest_eigs": spec.eigenvalues.tolist()}
        result = NullSpaceResult(n_ss, n_fl, S=S, sigma_max=spec.sigma_max, gap=spec.gap,
                                 zero_rtol=spec.zero_rtol, complete=spec.complete)
        # several stresses and floppy modes need V for H_V and the SDP: dense if affordable
        # and the SDP is the faster method (beyond, the bundle method needs no V)
        sparse_first = method == "sparse" or not (n_ss > 1 and 0 < n_fl <= PRESTRESS_SDP_MAX_FLOPPY
                                                  and nf <= dense_dof_limit)
        if method == "auto" and not spec.complete and nf <= dense_dof_limit:
            sparse_first = False
            clock.fell_back("null_spaces", "sparse", "dense", f"every computed eigenvalue of "
                            f"A^T A ({len(spec.eigenvalues)}) is zero: the sparse route does not "
                            "resolve the self-stress space")
    if not sparse_first:
        dense = null_spaces(A, rank_rtol=rank_rtol)
        record = {"route": "dense SVD", "residuals": dense.residuals, "gap": dense.gap,
                  "rank_rtol": rank_rtol,
                  "sigma_min": float(dense.sigma.min()) if dense.sigma.size else None}
        result = NullSpaceResult(dense.n_stresses, dense.n_floppy, S=dense.S, V=dense.V,
                                 sigma_max=float(dense.sigma[0]), gap=dense.gap,
                                 zero_rtol=dense.zero_rtol)
    if result.complete:
        record["zero_rtol"] = result.zero_rtol
    return replace(result, checks={"null_spaces": record})


def find_self_stress(backbone: Backbone, system, nulls: NullSpaceResult, *, solvers, clock):
    """Step 1 of Section V.C: a non-negative self-stress, or why there is none.

    One self-stress: it is used if it has one sign (else ``not_jammed`` via
    `first_order_flex`, unless the singular-value gap is ambiguous).  Several: LP (13) of
    Donev et al. (2007).  The stress f (mean 1) is re-checked against A: ‖A f‖/(σ_max ‖f‖)
    ≤ STRESS_RESIDUAL_FACTOR · max(zero_rtol, RANK_RTOL).

    Every decision keeps the margin of `margins.side` (docs/stability.md): the sign of the
    smallest entry and the equilibrium re-check above.  An LP (13) answer its own re-checks
    left undecided (e.g. a residual just above PRIMAL_RTOL), and a re-check residual within
    the band, are polished (`polish_stress`, the least-squares projection onto null(A)) and
    decided on the polished stress; any other quantity within its band makes the outcome
    ``inconclusive`` with the reason.

    ``solvers`` (`routes.lp_solvers`: ``certify``'s solver, then the fallbacks of "auto") are
    the LP backends tried in turn while LP (13) stays undecided, each switch logged on ``clock``.

    Returns
    -------
    SelfStress, or Outcome when the verdict is already decided (or undecidable).
    """
    A = system.A
    m = A.shape[1]
    checks = {}
    if nulls.n_stresses == 0:
        return first_order_flex(backbone, system, "no self-stress exists", solvers=solvers, clock=clock)
    if nulls.n_stresses == 1:
        s = nulls.S[:, 0]
        s = s if s.sum() >= 0 else -s
        # the smallest entry relative to the largest: both signs, a zero entry, or strict
        sign = sign_class(s.min() / np.abs(s).max(), STRESS_SIGN_RTOL)
        if sign == "negative":
            if nulls.gap < MIN_GAP:
                return inconclusive(1, f"the unique self-stress has both signs but the singular-value "
                                       f"gap {nulls.gap:.3g} is ambiguous", checks)
            return first_order_flex(backbone, system, "the unique self-stress is not non-negative",
                                    solvers=solvers, clock=clock)
        f = s * (m / s.sum())
        if sign is None:
            return inconclusive(1, undecided_reason("the smallest entry of the unique self-stress, "
                                                    "relative to the largest,", f.min() / f.max(),
                                                    STRESS_SIGN_RTOL, "STRESS_SIGN_RTOL"), checks, f=f)
        kind = "strict" if sign == "positive" else "non_strict"
    else:
        from ..opt import lp  # cvxpy costs ~1 s to import: only when an LP is needed

        basis = nulls.S if nulls.n_stresses <= LP13_BASIS_MAX else None
        chain = for_size(solvers, m)
        for n_try, backend in enumerate(chain):
            with clock("lp13"):
                # f = S w removes the dependent rows of A f = 0, but with many stresses S is a
                # large dense block: measured, the full form is faster beyond a few dozen (lp_sdp.md)
                res = lp.strict_self_stress(A, S=basis, solver=backend)
            checks["lp13"] = {"status": res.status, "kind": res.kind, "epsilon": res.epsilon,
                              "message": res.message, "solver": backend}
            kind, f, why = lp13_decision(res, nulls, m, checks["lp13"])
            if kind is not None:
                break
            if n_try + 1 < len(chain):
                clock.fell_back("lp13", backend, chain[n_try + 1], why)
        if kind is None:
            return inconclusive(1, why, checks, f=f)
        if kind == "none":
            return preceded_by(checks, first_order_flex(backbone, system, "LP (13): no non-negative "
                                                        "self-stress", solvers=solvers, clock=clock))
    # re-check the self-stress against the original matrix, polishing it when within the band
    limit = STRESS_RESIDUAL_FACTOR * max(nulls.zero_rtol, RANK_RTOL)
    af = relative_residual(A, f, nulls.sigma_max)
    checks["self_stress"] = {"kind": kind, "min": float(f.min()), "max": float(f.max()),
                             "rel_residual_Af": af, "limit": limit}
    if side(af, limit) == UNDECIDED and nulls.S is not None:
        f = polish_stress(f, nulls.S, m)
        af = relative_residual(A, f, nulls.sigma_max)
        checks["self_stress"].update({"polished": True, "min": float(f.min()), "max": float(f.max()),
                                      "rel_residual_Af": af})
    verdict = side(af, limit)
    if verdict != BELOW:
        what = ("fails the equilibrium re-check" if verdict == ABOVE else
                f"is within a factor {DECISION_BAND:g} of the equilibrium limit {limit:.2g}, even polished")
        return inconclusive(1, f"the self-stress {what} (|Af|/(|A||f|) = {af:.2g})", checks, f=f)
    return SelfStress(f, kind, checks)


def lp13_decision(res, nulls: NullSpaceResult, m, record):
    """What an LP (13) answer decides: ``(kind, f, why)``.

    ``kind`` is "strict", "non_strict" or "none" (no non-negative self-stress, f None), or
    None when the answer decides nothing: then ``why`` is the reason and f the polished
    stress, if any.  An answer its own re-checks left undecided (the snapped rectangular
    lattice: rel ‖Af‖ 1.09e-7 against PRIMAL_RTOL 1e-7; a jittered triangular lattice:
    primal_ineq 1.16e-7) is polished onto span(S): any f ≥ 0 with A f = 0 and a clearly
    positive minimum proves "strict", optimal or not (the caller re-checks it against A).
    The polish goes to ``record`` (checks.lp13).
    """
    if res.kind is None and res.f is not None and nulls.S is not None:
        f = polish_stress(res.f, nulls.S, m)
        record["polished"] = {"rel_Af_lp": res.residuals.get("rel_Af"), "min_f": float(f.min())}
        if sign_class(float(f.min()), STRESS_EPS_TOL) == "positive":
            return "strict", f, None
        why = undecided_reason("its smallest entry (mean 1)", f.min(), STRESS_EPS_TOL,
                               "STRESS_EPS_TOL") if f.min() > 0 else "has a non-positive entry"
        return None, f, (f"LP (13) left the self-stress undecided ({res.status}: {res.message}) and "
                         f"its polished stress {why}")
    if res.kind is None or (res.f is None and res.kind != "none"):
        return None, None, f"LP (13) left the self-stress undecided ({res.status}: {res.message})"
    return res.kind, res.f, None


def relative_residual(A, f, sigma_max) -> float:
    """‖A f‖ / (σ_max ‖f‖): the equilibrium defect of f, scale-free."""
    return float(np.linalg.norm(A @ f) / (np.linalg.norm(f) * max(sigma_max, 1e-300)))


def polish_stress(f, S, m):
    """The least-squares projection of ``f`` onto the self-stress space, with mean 1.

    S has orthonormal columns (either null-space route), so the projection is S (Sᵀ f):
    it removes the solver's equilibrium error outside span(S).

    Parameters
    ----------
    f : (M,) float array
    S : (M, n_stresses) float array
    m : int
        Number of contacts (the normalisation eᵀf = M of LP (13)).

    Returns
    -------
    (M,) float array
    """
    g = S @ (S.T @ np.asarray(f, dtype=float))
    return g * (m / g.sum())


def undecided_reason(what, value, threshold, name) -> str:
    """The reason of an ``inconclusive`` outcome whose quantity sat within the margin band."""
    return (f"{what} {value:.3g}, is within the margin band of {name} = {threshold:g} "
            f"(docs/stability.md): undecided, not decided by rounding")


def idle_particles(backbone: Backbone, f):
    """Mobile particles none of whose contacts carries force in ``f``: rattlers (docs/architecture.md).

    Returns
    -------
    idle : (N,) bool array
    n_unloaded : int
        Contacts with |f_c| ≤ STRESS_SIGN_RTOL · max|f|.
    """
    sub = backbone.contacts
    zero = np.abs(f) <= STRESS_SIGN_RTOL * np.abs(f).max()
    loaded = np.zeros(backbone.packing.n, dtype=bool)
    loaded[sub.i[~zero]] = True
    loaded[sub.j[~zero]] = True
    return (~backbone.packing.frozen) & ~loaded, int(zero.sum())


def first_order_flex(backbone: Backbone, system, reason, *, solvers, clock) -> Outcome:
    """Not jammed at first order: a strict flex (LP (14) on all contacts), checked by motion.

    ``reason`` says why there is no usable self-stress; the outcome is ``not_jammed``
    (order 1, witness) when the flex passes `find_witness`, else ``inconclusive``.  While
    LP (14) ends undecided (inaccurate, error), the next of `routes.lp14_solvers` is tried
    and the switch logged on ``clock``.  A flex that fails the motion check is final: on
    every packing of benchmarks/bench_lp14.py where one backend's flex failed, every
    other backend's failed too, and the fallback had cost up to > 10 CPU min (SCS on the
    unsnapped 10⁴-disk list, docs/auto.md).
    """
    from ..opt import lp

    A = system.A
    backends = lp14_solvers(solvers, A.shape[1], backbone.packing.dim) if A.shape[1] else (None,)
    for n_try, backend in enumerate(backends):
        if backend is None:  # no contacts (e.g. rattlers kept): every motion is a strict flex
            q, checks = np.eye(A.shape[0])[0], {}
        else:
            with clock("lp14"):
                res = lp.flex_strict_on_set(A, np.ones(A.shape[1], dtype=bool), solver=backend)
            checks = {"lp14": {"status": res.status, "epsilon": res.epsilon, "message": res.message,
                               "solver": backend}}
            q = res.q if res.found else None
        if q is not None:
            motion, checks["witness"] = find_witness(backbone.packing, backbone.dof, backbone.contacts,
                                                     system, q, clock=clock)
            if motion is not None:
                how = "LP 14" if A.shape[1] else "any motion: nothing touches"
                return Outcome("not_jammed", 1, "witness", reason + f"; a strict first-order flex "
                               f"({how}) was checked by moving the particles", motion=motion,
                               checks=checks)
            why = "the LP (14) flex failed the motion check"
            break
        else:
            why = f"LP (14) found no strict flex ({res.status}: {res.message})"
            if res.status in ("optimal", "infeasible"):
                break  # a decided "no strict flex": another backend would say the same
        if n_try + 1 < len(backends):
            clock.fell_back("lp14", backend, backends[n_try + 1], why)
    return inconclusive(1, reason + f", but {why}", checks)


def only_trivial_motions() -> Outcome:
    """``jammed`` at first order for a packing with no degree of freedom left: a periodic
    packing whose one mobile particle is pinned moves only by global translations, which
    are trivial (docs/architecture.md, "Degrees of freedom")."""
    return Outcome("jammed", 1, "numerical", "no degree of freedom left: the only motions are "
                   "global translations of the periodic packing (trivial)")


def rattler_flex(backbone: Backbone, *, solver, clock):
    """Every mobile particle is a rattler: move the first along a strict flex of its contacts.

    Returns
    -------
    backbone : Backbone
        What the certificate describes: the single moved particle's DOFs, no contacts, the
        rattlers as before.
    outcome : Outcome
        ``not_jammed`` (order 1, witness) or ``inconclusive`` when the motion check fails.
    """
    from ..opt import lp

    net, rattlers = backbone.network, backbone.rattlers
    i = int(np.flatnonzero(rattlers)[0])
    frozen = np.ones(backbone.packing.n, dtype=bool)
    frozen[i] = False
    single = backbone.packing.replace(frozen=frozen)
    dof = dof_model(single)
    if dof.n_dof == 0:  # the one particle of a periodic packing
        return backbone, only_trivial_motions()
    sub = net.select((net.i == i) | (net.j == i))
    system = assemble(single, sub, dof)
    if sub.m == 0:
        qdot = np.zeros(dof.n_dof)
        qdot[0] = 1.0
    else:
        with clock("lp14"):
            res = lp.flex_strict_on_set(system.A, np.ones(sub.m, dtype=bool), solver=solver)
        qdot = res.q if res.found and res.q is not None else None
    motion, checks = None, {}
    if qdot is not None:
        motion, checks["witness"] = find_witness(single, dof, sub, system, qdot, clock=clock)
    shown = Backbone(single, net, np.zeros(net.m, dtype=bool), rattlers, dof)
    if motion is None:
        return shown, inconclusive(1, "every mobile particle is a rattler but the motion check of "
                                      f"particle {i} failed", checks)
    return shown, Outcome("not_jammed", 1, "witness", "every mobile particle is a rattler (fewer than "
                          f"d + 1 contacts); particle {i} was moved along a strict flex and checked",
                          motion=motion, checks=checks)
