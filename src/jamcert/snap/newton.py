"""Newton's method of the snap: the optimality conditions of the jamming point.

The jamming point of a contact network is the point of the manifold {ζ_c = 0 for every
contact c} where the mobile particles are largest:

    maximise t  subject to  ζ_c(Q, t) = 0 for every contact c,

with Q the particle coordinates (the DOF model's exponential chart) and t the
logarithm of a common size factor of the mobile particles.  With multipliers f
(the Lagrangian t + Σ f_c ζ_c) the conditions are

    A f = 0   (Eq. 5: f is a self-stress),   1 + cᵀ f = 0,   ζ(Q, t) = 0,

with c = ∂ζ/∂t, and Newton's step solves the sparse symmetric system

    [ H(f)  0   A ] [δQ]     [ A f      ]
    [ 0     0   cᵀ] [δt] = − [ 1 + cᵀ f ]
    [ Aᵀ    c   0 ] [δf]     [ ζ        ]

with H(f) the stress matrix of Eq. (20).  (The t-derivatives of A and c are left out
of the matrix: they multiply δt, which is O(ζ); convergence stays superlinear.)  The
system is regular exactly when the network has one self-stress and H(f) is definite
on the floppy modes — the pre-stress stability of Section IV — so a well-jammed
network converges in a few iterations from the MD state, with the MD forces as the
starting multipliers.  By the envelope theorem at λ* (notation of
:mod:`jamcert.geometry.pw`: Y = λ P_B + (1 − λ) P_A, n = Y⁻¹ r, s = λ(1 − λ)),

    c = ∂ζ/∂t = −2 s [(1 − λ) nᵀ P_A n · [A mobile] + λ nᵀ P_B n · [B mobile]],

which is −2(1 + ζ) when both particles grow; frozen particles keep their size.

Contacts whose multiplier comes out negative are dropped (they would open on further
compression) and non-contacts that would overlap are added, up to ``SNAP_MAX_ROUNDS``
times (the active-set loop of :func:`newton_rounds`).

Public here because the SQP (:mod:`jamcert.snap.sqp`) builds on them:
:func:`size_derivative`, :func:`move_and_grow`, :func:`newton_rounds` (its polish) and
:class:`NewtonRounds`.  May import: errors, tolerances, packing, geometry, rigidity.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..errors import SnapError
from ..geometry.contacts import ContactNetwork, contact_network
from ..packing import Packing, dof_model, local_width, move
from ..rigidity.assembly import assemble, balance_defect
from ..rigidity.ldl import solve_symmetric
from ..tolerances import (
    POLISH_ZETA,
    SNAP_MAX_DAMPED,
    SNAP_MAX_ROUNDS,
    SNAP_MAX_STEP,
    SNAP_STALL_ITER,
    SNAP_STALL_RATIO,
)


class NetworkSolve(NamedTuple):
    """Outcome of the Newton iterations on one contact set (:func:`newton_rounds`'s step).

    Attributes
    ----------
    packing : Packing
        The moved and grown packing, with the contact set attached.
    forces : (M,) float array
        The multipliers f, normalised by cᵀ f = −1.
    log_scale : float
        Change of the common log-size t.
    displacement : (N, d + n_rot) float array
        Total local move (exponential chart, :func:`jamcert.packing.move`).
    history : list of (float, float)
        (max |ζ|, ‖A f‖ / ‖|A| |f|‖) before each iteration.
    steps : int
        Newton steps taken.
    """

    packing: Packing
    forces: np.ndarray
    log_scale: float
    displacement: np.ndarray
    history: list
    steps: int


class NewtonRounds(NamedTuple):
    """Outcome of :func:`newton_rounds`: the jamming point of the final contact set.

    Attributes
    ----------
    packing : Packing
        The snapped packing, with the final contact list attached.
    forces : (M,) float array
        The multipliers (cᵀ f = −1), one per contact of ``contacts``.
    contacts : list of (i, j, image)
        The final contact list (input minus dropped plus added).
    dropped, added : list of (i, j, image)
        Contacts dropped for a negative multiplier, and pairs added because they
        would overlap.
    history : list of (float, float)
        (max |ζ|, residual) over all rounds.
    steps : int
        Newton steps over all rounds.
    displacement : (N, d + n_rot) float array
        Total local move.
    log_scale : float
        Total change of the common log-size t.
    """

    packing: Packing
    forces: np.ndarray
    contacts: list
    dropped: list
    added: list
    history: list
    steps: int
    displacement: np.ndarray
    log_scale: float


def size_derivative(packing: Packing, net: ContactNetwork, grow=None) -> np.ndarray:
    """c_c = ∂ζ_c/∂t for a common log-size t of the particles ``grow`` (module docstring).

    ``grow`` defaults to the mobile particles.  Uses the λ* stored in ``net`` (by the
    envelope theorem λ* need not be differentiated).
    """
    grow = ~packing.frozen if grow is None else np.asarray(grow, dtype=bool)
    P = packing.shape_matrices_inv()
    r = packing.centers[net.j] - packing.centers[net.i]
    if packing.periodic:
        r = r + net.image @ packing.box
    lam = net.lam
    Y = lam[:, None, None] * P[net.j] + (1.0 - lam)[:, None, None] * P[net.i]
    n = np.linalg.solve(Y, r[..., None])[..., 0]
    qa = np.einsum("ci,cij,cj->c", n, P[net.i], n)
    qb = np.einsum("ci,cij,cj->c", n, P[net.j], n)
    s = lam * (1.0 - lam)
    return -2.0 * s * ((1.0 - lam) * qa * grow[net.i] + lam * qb * grow[net.j])


def move_and_grow(packing: Packing, local, dt, grow) -> Packing:
    """``packing`` moved by the local coordinates ``local`` (exponential chart,
    :func:`jamcert.packing.move`) with the semiaxes of ``grow`` scaled by e^dt."""
    moved = move(packing, local)
    semi = moved.semiaxes.copy()
    semi[grow] *= np.exp(dt)
    return moved.replace(semiaxes=semi)


def initial_stress(A, c):
    """The approximate self-stress f minimising ‖A f‖ subject to cᵀ f = −1.

    f ∝ (AᵀA + εI)⁻¹ c (one inverse-iteration step towards A's smallest right singular
    vector, weighted by c), with ε = 1e-12 ‖A‖²_max keeping AᵀA regular.
    """
    m = A.shape[1]
    G = (A.T @ A).tocsc()
    eps = 1e-12 * max(float(abs(G).max()), 1e-300)
    y = solve_symmetric(G + eps * sp.identity(m, format="csc"), c)
    return -y / float(c @ y)


def _kkt_step(H, A, c, f, zeta):
    """Newton step (δQ, δt, δf) of the optimality conditions (module docstring).

    A proximal term −εI in the (f, f) block (ε = 1e-10 ‖A‖²) keeps the matrix regular
    when the network has several self-stresses (f then is not unique); it changes
    the step, never the fixed point (δ = 0 still means ζ = 0, A f = 0).
    """
    n, m = A.shape
    cc = sp.csc_matrix(c[None, :])
    eps = 1e-10 * max(float(abs(A).max()), 1e-300) ** 2
    K = sp.bmat([[H, None, A], [None, sp.csc_matrix((1, 1)), cc],
                 [A.T, cc.T, -eps * sp.identity(m)]], format="csc")
    rhs = -np.concatenate([A @ f, [1.0 + c @ f], zeta])
    try:
        x = solve_symmetric(K, rhs)
    except RuntimeError as exc:  # exactly singular: a first-order mechanism
        raise SnapError(f"snap_to_contact: the optimality system is singular ({exc}): the "
                        "network has a mechanism that its self-stress does not block") from None
    return x[:n], x[n], x[n + 1:]


def _gauss_newton_step(A, c, zeta):
    """Minimum-norm solution of [Aᵀ c] (δQ, δt) = −ζ (sparse augmented system)."""
    n, m = A.shape
    J = sp.hstack([A.T, sp.csc_matrix(c[:, None])], format="csc")
    eps = 1e-14 * max(float(abs(J).max()), 1e-300) ** 2
    K = sp.bmat([[sp.identity(n + 1, format="csc"), J.T], [J, -eps * sp.identity(m)]],
                format="csc")
    x = solve_symmetric(K, np.concatenate([np.zeros(n + 1), -zeta]))
    return x[:n], x[n]


def _solve_network(packing, contact_list, f0, grow, tol, max_iter, amin, degenerate_ok=False):
    """Newton iterations for one contact set (``degenerate_ok``: :func:`newton_rounds`).

    Returns
    -------
    NetworkSolve
    """
    if not len(contact_list):
        raise SnapError("snap_to_contact: no contacts to solve for (an empty contact set)")
    contacted = np.zeros(packing.n, dtype=bool)
    for i, j, _ in contact_list:
        contacted[i] = contacted[j] = True
    # particles without contacts (rattlers) are fixed during the solve; the global
    # translations are pinned when no frozen particle carries a contact
    solve_frozen = packing.frozen | ~contacted
    pin = packing.periodic and not (packing.frozen & contacted).any()
    current = packing.replace(contacts=contact_list)
    dof = dof_model(current.replace(frozen=solve_frozen), remove_global_translations=pin)
    d = packing.dim
    total = np.zeros((packing.n, local_width(d)))
    log_scale = 0.0
    f = None if f0 is None else np.asarray(f0, dtype=float)
    history = []
    steps = 0
    damped = 0
    mark = 0  # history index from which a stall is judged
    polish = False  # Gauss–Newton on ζ = 0 alone, after the optimality system stalled
    for it in range(max_iter + 1):
        net = contact_network(current, check_overlaps=False)
        system = assemble(current, net, dof)
        A = system.A.tocsc()
        c = size_derivative(current, net, grow)
        if f is None:
            f = initial_stress(A, c)
        elif it == 0:
            f = -f / float(c @ f)  # normalise: cᵀ f = −1
        zmax = float(np.abs(net.zeta).max())
        if polish:
            f = initial_stress(A, c)
        res = balance_defect(A, f)
        history.append((zmax, res))
        if zmax <= tol and (res <= tol or polish):
            return NetworkSolve(current, f, log_scale, total, history, steps)
        merit = [max(h[0], 0.0 if polish else h[1])
                 for h in history[max(mark, len(history) - 1 - SNAP_STALL_ITER):]]
        if len(merit) > SNAP_STALL_ITER and merit[-1] > SNAP_STALL_RATIO * merit[0]:
            if polish or zmax > POLISH_ZETA:
                raise SnapError(
                    f"snap_to_contact: max |ζ| stalls at {zmax:.3g} (‖Af‖/‖|A||f|‖ = "
                    f"{res:.3g}): the contact equations have no solution near the packing — "
                    "more contacts than its jamming point can close (e.g. a spurious "
                    "contact in an overconstrained disk/sphere network)")
            # several self-stresses and a degenerate optimum: the multipliers stall while
            # the geometry is within POLISH_ZETA of the jamming point; close the gaps
            polish = True
            mark = len(history) - 1
        if it == max_iter:
            break
        if not polish:
            try:
                dQ, dt, df = _kkt_step(system.stress_matrix(f).tocsc(), A, c, f, net.zeta)
            except SnapError:
                if not (degenerate_ok and zmax <= POLISH_ZETA):
                    raise
                polish = True  # a degenerate optimum (see the stall above): close the gaps
                mark = len(history) - 1
        if polish:
            dQ, dt = _gauss_newton_step(A, c, net.zeta)
            df = 0.0
        local = dof.expand(dQ)
        big = max(np.abs(local[:, :d]).max() / amin, np.abs(local[:, d:]).max(), abs(dt))
        if not np.isfinite(big):
            raise SnapError(f"snap_to_contact: Newton step {it + 1} is not finite")
        if big > SNAP_MAX_STEP:  # damped Newton far from the optimum: at most SNAP_MAX_STEP
            damp = SNAP_MAX_STEP / big
            local, dt, df = local * damp, dt * damp, df * damp
            damped += 1
            if damped > SNAP_MAX_DAMPED:
                raise SnapError(f"snap_to_contact: {damped} damped Newton steps (the last "
                                f"asked for {big:.3g} particle sizes/radians): the contact "
                                "network is not close to a jamming point")
            mark = len(history)  # restart the stall count after a damped step
        current = move_and_grow(current, local, dt, grow).replace(contacts=contact_list)
        total += local
        log_scale += dt
        f = f + df
        steps += 1
    raise SnapError(f"snap_to_contact: not converged after {max_iter} Newton steps (max |ζ|, "
                    f"‖Af‖/‖|A||f|‖) = {history[-1][0]:.3g}, {history[-1][1]:.3g} (tol {tol:g})")


def newton_rounds(packing: Packing, contact_list, f0, grow, tol: float, max_iter: int,
                  amin: float, degenerate_ok: bool = False) -> NewtonRounds:
    """Newton on the optimality conditions (module docstring) inside the active-set loop:
    drop contacts with a negative multiplier, add overlapping pairs, at most
    ``SNAP_MAX_ROUNDS`` rounds.

    Parameters
    ----------
    packing : Packing
        The start (not checked for overlaps).
    contact_list : list of (i, j, image)
        The contacts whose ζ = 0 is solved for.
    f0 : (M,) float array or None
        Starting multipliers (any scale; normalised to cᵀ f = −1); None: the
        approximate self-stress (:func:`initial_stress`).
    grow : (N,) bool array
        The particles whose common log-size t is maximised.
    tol : float
        Target for max |ζ| and the balance defect (`jamcert.rigidity.assembly.balance_defect`);
        also the sign test of the multipliers and the overlap test of the added pairs.
    max_iter : int
        Newton iterations per round.
    amin : float
        Length unit of the step-size limit (the smallest semiaxis).
    degenerate_ok : bool
        A singular optimality system within ``POLISH_ZETA`` of touching is a degenerate
        optimum: close the gaps by Gauss–Newton (as after a stall) instead of raising.
        Only for a start already known to be a first-order jamming point (the end of
        the LP chain, whose LP gains nothing at a trust radius ≫ the gaps).

    Returns
    -------
    NewtonRounds

    Raises
    ------
    SnapError
        No convergence, a stall, too many damped steps, a singular system, every
        contact dropped, or an active set still changing after ``SNAP_MAX_ROUNDS``.
    """
    current = packing
    dropped, added, history = [], [], []
    readded = set()
    steps = 0
    total = np.zeros((packing.n, local_width(packing.dim)))
    log_scale = 0.0
    for _round in range(SNAP_MAX_ROUNDS):
        solved = _solve_network(current, contact_list, f0, grow, tol, max_iter, amin,
                                degenerate_ok)
        current, f = solved.packing, solved.forces
        steps += solved.steps
        total += solved.displacement
        log_scale += solved.log_scale
        history += solved.history[1:] if history else solved.history
        neg = np.array([k for k in np.flatnonzero(f < -tol * np.abs(f).max())
                        if contact_list[k] not in readded], dtype=np.int64)
        check = contact_network(current, tol=tol, check_overlaps=False)
        over = np.flatnonzero(check.near["zeta"] < -tol)
        if neg.size == 0 and over.size == 0:
            return NewtonRounds(current, f, contact_list, dropped, added, history, steps, total,
                                log_scale)
        keep = np.setdiff1d(np.arange(len(contact_list)), neg)
        dropped += [contact_list[k] for k in neg]
        new = [(int(check.near["i"][k]), int(check.near["j"][k]),
                tuple(int(v) for v in check.near["image"][k])) for k in over]
        # a dropped contact that overlaps once it may open is touching but unloaded:
        # it goes back and stays (no cycling)
        readded.update(c for c in new if c in dropped)
        added += [c for c in new if c not in dropped]
        dropped = [c for c in dropped if c not in readded]
        contact_list = [contact_list[k] for k in keep] + new
        f0 = np.concatenate([f[keep], np.zeros(len(new))])
        if not contact_list:
            raise SnapError("snap_to_contact: every contact was dropped")
    raise SnapError(f"snap_to_contact: the active set still changes after {SNAP_MAX_ROUNDS} "
                    f"rounds (dropped {dropped}, added {added})")
