"""SQP fallback of :func:`jamcert.snap.snap_to_contact`: climb to a local size maximum.

When Newton's method on the optimality conditions of the listed contacts fails (the
start is far from the jamming point along soft floppy modes, or the list has a spurious
or missing contact), this trust-region SQP solves

    maximise t  subject to  ζ_p(Q, t) ≥ 0  for every near pair p

(listed contacts, nearby candidate pairs, pairs with a positive multiplier).  Each
step is a convex QP (Clarabel) whose Hessian is the stress matrix H(f) of Eq. (20) at
the previous QP's duals, made negative definite by an augmented-Lagrangian term on the
active pairs and a small adaptive proximal term; every iterate is overlap-free (exact
size restoration) and t increases at every accepted step; a second-order correction
shifts the constraints by their curvature.  When the active set settles, the active
pairs and duals go to the Newton polish (:func:`jamcert.snap.newton.newton_rounds`), so
ζ = 0 holds exactly.  Design and measurements: docs/snap.md.

:func:`restore` (the size restoration) is public: it is the step that keeps every
iterate overlap-free, and tests observe it; so are :func:`pairs_network`,
:func:`all_pairs` and :func:`dof_scale`, which the LP chain (:mod:`jamcert.snap.lp_chain`)
shares.  May import: errors, tolerances, packing,
geometry, rigidity, opt, and :mod:`jamcert.snap.newton` (never the package itself).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import SnapError
from ..geometry.contacts import (
    ContactNetwork,
    candidate_pairs,
    contact_network,
    pair_geometry,
    pair_keys,
)
from ..opt.solve import solve_qp
from ..packing import Packing, dof_model, local_width
from ..rigidity.assembly import assemble
from ..tolerances import (
    SNAP_MAX_STEP,
    SQP_ACCEPT_RATIO,
    SQP_ACTIVE,
    SQP_AT_BOUNDARY,
    SQP_DELTA0,
    SQP_DONE_STEP,
    SQP_GOOD_RATIO,
    SQP_MAX_POLISH,
    SQP_MIN_DELTA,
    SQP_NEAR,
    SQP_NEAR_RADII,
    SQP_PENALTY,
    SQP_POLISH_STEP,
    SQP_RESTORE_ITER,
    SQP_RESTORE_MARGIN,
    SQP_T_TOL,
)
from .newton import NewtonRounds, move_and_grow, newton_rounds, size_derivative


class Restored(NamedTuple):
    """Outcome of :func:`restore`.

    Attributes
    ----------
    packing : Packing or None
        The shrunk packing, None when overlaps remain after ``SQP_RESTORE_ITER`` tries.
    log_scale : float
        Change of the common log-size of the growing particles (≤ 0).
    net : ContactNetwork
        The pairs' network at the returned sizes.
    """

    packing: Packing | None
    log_scale: float
    net: ContactNetwork


class Trial(NamedTuple):
    """One trial step of the SQP (:func:`_trial`).

    Attributes
    ----------
    packing : Packing or None
        The moved packing after restoration (None: restoration failed).
    actual : float
        Actual gain in t (the step's δt plus the restoration shrink).
    predicted : float
        The model's gain δt + ½ δQᵀ H(f) δQ.
    step : float
        Step size (translations over ``amin``, rotations, δt).
    local : (N, d + n_rot) float array
        The local move.
    net : ContactNetwork
        Every candidate pair's network at the restored packing.
    shrink : float
        The restoration's change of log-size.
    moved : Packing
        The moved packing before restoration.
    """

    packing: Packing | None
    actual: float
    predicted: float
    step: float
    local: np.ndarray
    net: ContactNetwork
    shrink: float
    moved: Packing


class SQPResult(NamedTuple):
    """Outcome of :func:`sqp`.

    Attributes
    ----------
    polish : NewtonRounds
        The Newton polish from the SQP's end point (the snapped packing).
    displacement : (N, d + n_rot) float array
        The SQP's own local move (the polish's is in ``polish``).
    log_scale : float
        The SQP's own change of log-size.
    iterations : int
        QPs solved.
    history : list of tuple
        One entry per QP: (iteration, "qp failed", radius) or (iteration, actual gain,
        step, radius, μ, active pairs, accepted).
    """

    polish: NewtonRounds
    displacement: np.ndarray
    log_scale: float
    iterations: int
    history: list


def pairs_network(packing, i, j, image):
    """ContactNetwork of the given pairs (exact PW ζ, λ* for A, H and c)."""
    zeta, lam, normal, point, gap, _flag = pair_geometry(packing, i, j, image)
    return ContactNetwork(i=i, j=j, image=image, zeta=zeta, lam=lam, gap=gap, normal=normal,
                          point=point, near={}, tol=0.0, gap_tol=None)


def all_pairs(packing):
    """Every candidate pair with a mobile particle, with its exact network."""
    i, j, img = candidate_pairs(packing)
    keep = ~(packing.frozen[i] & packing.frozen[j])
    return pairs_network(packing, i[keep], j[keep], img[keep])


def restore(packing: Packing, grow, net: ContactNetwork) -> Restored:
    """Shrink the growing particles until no pair of ``net`` overlaps.

    For two growing particles 1 + ζ scales exactly as e^(−2t) (μ of the PW function
    scales with the sizes), so s = ½ log(1 + ζ_min) closes the worst overlap at once;
    pairs with a frozen partner take Newton steps s = ζ/|c| on the exact ζ.

    Parameters
    ----------
    packing : Packing
    grow : (N,) bool array
        The particles that shrink (by a common factor).
    net : ContactNetwork
        The pairs to keep overlap-free, at ``packing`` (exact ζ).

    Returns
    -------
    Restored
    """
    s_total = 0.0
    for _ in range(SQP_RESTORE_ITER):
        bad = net.zeta < 0.0
        if not bad.any():
            return Restored(packing, s_total, net)
        both = grow[net.i] & grow[net.j]
        s = 0.0
        if (bad & both).any():
            s = 0.5 * float(np.log1p(net.zeta[bad & both].min()))
        one = bad & ~both
        if one.any():
            c = size_derivative(packing, net.select(np.flatnonzero(one)), grow)
            s = min(s, float((net.zeta[one] / np.abs(c)).min()))
        s -= SQP_RESTORE_MARGIN  # land on the feasible side of rounding
        semi = packing.semiaxes.copy()
        semi[grow] *= np.exp(s)
        packing = packing.replace(semiaxes=semi)
        s_total += s
        net = pairs_network(packing, net.i, net.j, net.image)
    if (net.zeta < 0.0).any():
        return Restored(None, s_total, net)
    return Restored(packing, s_total, net)


def _positive_definite(K):
    """Inertia test of a sparse symmetric matrix by an LU with diagonal pivots."""
    try:
        lu = spla.splu(K.tocsc(), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})
    except RuntimeError:
        return False
    if not np.array_equal(lu.perm_r, lu.perm_c):
        return False
    return bool(np.all(lu.U.diagonal() > 0))


def dof_scale(dof, dim, amin):
    """Trust-region unit of each reduced DOF: amin for translations, 1 rad for rotations."""
    scale = np.ones(dof.n_dof)
    for q in range(int(dof.ndof.max()) if dof.ndof.size else 0):
        has = dof.ndof > q
        trans = np.abs(dof.basis[has, :dim, q]).sum(axis=1) > 0
        scale[dof.offsets[:-1][has] + q] = np.where(trans, amin, 1.0)
    return scale


def _solve_qp(Kq, lin, A, c, zeta, bound):
    """min −δt + linᵀx + ½ xᵀ Kq x over x = (δQ, δt)  s.t.  ζ + Aᵀ δQ + c δt ≥ 0,
    |x| ≤ bound (through the solve layer, `jamcert.opt.solve.solve_qp`).

    Returns (δQ, δt, duals of the pair constraints) or None when not solved.
    """
    n, m = A.shape
    nv = n + 1
    q = np.array(lin, dtype=float)
    q[-1] -= 1.0
    G = sp.vstack([sp.hstack([-A.T, -sp.csc_matrix(c[:, None])]),
                   sp.identity(nv), -sp.identity(nv)], format="csc")
    h = np.concatenate([zeta, bound, bound])
    res = solve_qp(Kq, q, G, h, max_iter=200)
    if res.x is None:
        return None
    return res.x[:n], float(res.x[n]), res.z[:m]


def _trial(current, dof, grow, amin, H, dQ, dt) -> Trial:
    """Move by (δQ, δt), then restore feasibility (:func:`restore`)."""
    d = current.dim
    local = dof.expand(dQ)
    step = max(np.abs(local[:, :d]).max() / amin, np.abs(local[:, d:]).max(), abs(dt))
    pred = dt + 0.5 * float(dQ @ (H @ dQ))
    moved = move_and_grow(current, local, dt, grow)
    back = restore(moved, grow, all_pairs(moved))
    return Trial(back.packing, dt + back.log_scale, pred, step, local, back.net, back.log_scale,
                 moved)


def sqp(packing: Packing, contact_list, f0, grow, tol: float, max_iter: int, amin: float,
        sqp_max_iter: int) -> SQPResult:
    """Trust-region SQP from ``packing`` to a local maximum of t with no overlap.

    Every iterate is feasible (ζ ≥ 0 for every candidate pair, by :func:`restore`), and
    t increases at every accepted step.  The parameters are those of
    :func:`jamcert.snap.newton.newton_rounds` (``max_iter`` is the polish's), plus
    ``sqp_max_iter``, the most QPs.

    Returns
    -------
    SQPResult

    Raises
    ------
    SnapError
        No jamming point within ``sqp_max_iter`` QPs, or the trust region collapsed.
    """
    d = packing.dim
    pin = packing.periodic and not packing.frozen.any()
    dof = dof_model(packing, remove_global_translations=pin)
    unit = dof_scale(dof, d, amin)
    Dm = sp.diags(np.concatenate([1.0 / unit**2, [1.0]]))
    fmap = {}
    if f0 is not None:
        sub = packing.replace(contacts=contact_list)
        net0 = contact_network(sub, check_overlaps=False)
        c0 = size_derivative(sub, net0, grow)
        f0 = -np.asarray(f0, dtype=float) / float(c0 @ f0)
        fmap = {k: float(v) for k, v in zip(pair_keys(net0.i, net0.j, net0.image), f0) if v > 0}
    current = packing
    allnet = all_pairs(current)
    current, log_scale, allnet = restore(current, grow, allnet)  # (no-op: input checked)
    total = np.zeros((packing.n, local_width(d)))
    delta, mu = SQP_DELTA0, None
    history, stable, last_active, polish_error, polishes = [], 0, None, None, 0
    for it in range(sqp_max_iter):
        sel = np.flatnonzero((allnet.zeta < max(SQP_NEAR, SQP_NEAR_RADII * delta))
                             | np.array([k in fmap for k in pair_keys(allnet.i, allnet.j, allnet.image)],
                                        dtype=bool))
        net = allnet.select(sel)
        keys = pair_keys(net.i, net.j, net.image)
        system = assemble(current, net, dof)
        A = system.A.tocsc()
        c = size_derivative(current, net, grow)
        f = np.array([fmap.get(k, 0.0) for k in keys])
        H = system.stress_matrix(f).tocsc()
        act = f > SQP_ACTIVE * max(f.max(initial=0.0), 1e-300)
        # concave model: the Lagrangian's Hessian H(f) minus an augmented-Lagrangian
        # penalty k/2 ‖ζ_w + J_wᵀ x‖² on the linearised active pairs (x = (δQ, δt),
        # J_w = [A_w; c_wᵀ]), minus μ D: the penalty vanishes on the QP's solution when
        # the active set is right, so it convexifies without biasing the step
        Jw = sp.vstack([A[:, act], sp.csc_matrix(c[act][None, :])], format="csc")
        Hb = sp.block_diag([H, sp.csc_matrix((1, 1))], format="csc")
        href = max(float(abs(H).max()) if H.nnz else 0.0, 1e-3 / max(len(keys), 1))
        G = (Jw @ Jw.T).tocsc()
        k = SQP_PENALTY * href / max(float(abs(G).max()) if G.nnz else 0.0, 1e-300)
        M = (k * G - Hb).tocsc()
        mu = href * 1e-6 if mu is None else max(mu / 4.0, href * 1e-6)
        while not _positive_definite(M + mu * Dm):
            mu *= 4.0
        Kq = (M + mu * Dm).tocsc()
        lin_q = k * (Jw @ net.zeta[act])
        bound = np.concatenate([delta * unit, [delta]])
        qp = _solve_qp(Kq, lin_q, A, c, net.zeta, bound)
        if qp is None:
            delta *= 0.25
            history.append((it, "qp failed", delta))
            if delta < SQP_MIN_DELTA:
                break
            continue
        dQ, dt, z = qp
        trial, actual, pred, step, local, trial_net, s, moved = _trial(
            current, dof, grow, amin, H, dQ, dt)
        if trial is None or actual < SQP_GOOD_RATIO * pred:
            # second-order correction: the QP again with each pair's constraint shifted by
            # its nonlinearity at the trial point (curved constraints of weak contacts
            # otherwise cap the step through the restoration shrink)
            lin = net.zeta + A.T @ dQ + c * dt
            bend = pairs_network(moved, net.i, net.j, net.image).zeta - lin
            qp2 = _solve_qp(Kq, k * (Jw @ (net.zeta + bend)[act]), A, c, net.zeta + bend, bound)
            if qp2 is not None:
                t2 = _trial(current, dof, grow, amin, H, qp2[0], qp2[1])
                if t2.packing is not None and (trial is None or t2.actual > actual):
                    dQ, dt, z = qp2
                    trial, actual, pred, step, local, trial_net, s, moved = t2
        accept = trial is not None and actual > 0 and (pred <= 0 or actual >= SQP_ACCEPT_RATIO * pred)
        fmap = {kk: float(v) for kk, v in zip(keys, z) if v > 0}
        active = frozenset(kk for kk, v in zip(keys, z) if v > SQP_ACTIVE * max(z.max(), 1e-300))
        history.append((it, float(actual), float(step), float(delta), float(mu), len(active),
                        bool(accept)))
        done = pred <= SQP_T_TOL or step <= SQP_DONE_STEP  # nothing left to gain
        if accept:
            current, allnet = trial, trial_net
            log_scale += actual
            total += local
            if step >= SQP_AT_BOUNDARY * delta and (pred <= 0 or actual >= SQP_GOOD_RATIO * pred):
                delta = min(2.0 * delta, SNAP_MAX_STEP)
            stable = stable + 1 if active == last_active else 0
            last_active = active
        else:
            delta = 0.25 * min(delta, step)
            stable = 0
        if done or (accept and stable >= 2 and step <= SQP_POLISH_STEP):
            polishes += 1
            contacts = sorted(active)
            fa = np.array([fmap[kk] for kk in contacts])
            try:
                out = newton_rounds(current, contacts, fa, grow, tol, max_iter, amin)
            except SnapError as exc:  # not yet close enough: keep climbing
                polish_error = str(exc)
                stable = 0
                if done and polishes >= SQP_MAX_POLISH:
                    break
            else:
                return SQPResult(out, total, log_scale, it + 1, history)
        if delta < SQP_MIN_DELTA:
            break
    raise SnapError(
        f"snap_to_contact: the SQP found no jamming point after {len(history)} QPs (trust "
        f"radius {delta:.3g}; last Newton polish: {polish_error or 'not tried'})")
