"""Snapping a nearly jammed packing onto its jamming point: every contact touching.

A packing from event-driven MD at reduced pressure p has gaps of relative size ~1/p
between the particles of its contact network (~1/(p f_c) for a weak contact), so its
rigidity matrix has only an *approximate* self-stress, which the certifier can read
only with a hand-set ``rank_rtol``.  Closing the gaps alone is not enough: with fewer
contacts than degrees of freedom (ellipses, ellipsoids) the configurations with every
contact touching form a manifold, and at a generic point of it A has no self-stress
at all.  The jamming point the MD approaches as p → ∞ is the point of that manifold
where the particles are largest.  :func:`snap_to_contact` finds it by Newton's method
on the optimality conditions of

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

The snapped packing is a different packing from the input (by the reported
displacements, O(1/p)); a certificate of it says nothing rigorous about the unsnapped
one.  Contacts whose multiplier comes out negative are dropped (they would open on
further compression) and non-contacts that would overlap are added, up to
``MAX_ROUNDS`` times (an active-set loop).  When Newton fails, ``method="auto"`` falls
back to the overlap-free SQP of :mod:`jamcert.snap.sqp`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..errors import InvalidPackingError, SnapError
from ..geometry.contacts import ContactNetwork, contact_network, pair_key
from ..packing import Packing, dof_model, local_width, move
from ..rigidity.assembly import assemble
from ..tolerances import POLISH_ZETA, SNAP_MAX_STEP, SNAP_TOL

#: Newton iterations per active-set round before giving up.
MAX_ITER = 25

#: Newton iterations without halving max |ζ| after which the equations count as
#: inconsistent (quadratic convergence gains far more per step).
STALL_ITER = 4

#: Active-set rounds (contacts dropped for negative multipliers / added for overlaps).
MAX_ROUNDS = 4

MAX_DAMPED = 10

#: Most QPs of the SQP fallback (``method="sqp"``, or ``"auto"`` after Newton fails;
#: :mod:`jamcert.snap.sqp`).
SQP_MAX_ITER = 200

METHODS = ("auto", "newton", "sqp")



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
        Largest |ζ| over the contacts before and after.
    residual : float
        ‖A f‖ / ‖|A| |f|‖ after snapping.
    min_force : float
        Smallest multiplier (mean 1).
    min_other_zeta : float or None
        Smallest ζ among the nearest non-contact pairs after snapping.
    iterations : int
        Newton iterations over all rounds.
    dropped, added : tuple of (i, j, image)
        Contacts dropped (negative multiplier) and added (would overlap).
    history : tuple of (float, float)
        (max |ζ|, residual) after each iteration.
    method : str
        ``"newton"`` or ``"sqp"``: the method that produced the result.
    sqp_iterations : int
        QPs solved (0 for Newton); ``iterations`` then counts the Newton polish.
    newton_error : str or None
        With ``method="auto"``, why Newton failed before the SQP took over.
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

    def as_dict(self) -> dict:
        """The scalar fields and contact changes (for JSON reports)."""
        out = {k: getattr(self, k) for k in (
            "scale", "max_translation", "max_rotation", "zeta_before", "zeta_after",
            "residual", "min_force", "min_other_zeta", "iterations", "method",
            "sqp_iterations", "newton_error")}
        out["dropped"] = [list(c[:2]) + [list(c[2])] for c in self.dropped]
        out["added"] = [list(c[:2]) + [list(c[2])] for c in self.added]
        out["history"] = [list(h) for h in self.history]
        return out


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
    :func:`jamcert.pipeline.witness.move`) with the semiaxes of ``grow`` scaled by e^dt."""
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
    y = spla.splu((G + eps * sp.identity(m, format="csc")).tocsc()).solve(c)
    return -y / float(c @ y)


def _residual(A, f):
    num = np.linalg.norm(A @ f)
    den = np.linalg.norm(abs(A) @ np.abs(f))
    return float(num / den) if den > 0 else np.inf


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
        x = spla.splu(K).solve(rhs)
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
    x = spla.splu(K).solve(np.concatenate([np.zeros(n + 1), -zeta]))
    return x[:n], x[n]


def _solve_network(packing, contact_list, f0, grow, tol, max_iter, amin):
    """Newton iterations for one contact set.

    Returns (packing, f, log_scale, local displacement, history, steps).
    """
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
        res = _residual(A, f)
        history.append((zmax, res))
        if zmax <= tol and (res <= tol or polish):
            return current, f, log_scale, total, history, steps
        merit = [max(h[0], 0.0 if polish else h[1])
                 for h in history[max(mark, len(history) - 1 - STALL_ITER):]]
        if len(merit) > STALL_ITER and merit[-1] > 0.5 * merit[0]:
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
        if polish:
            dQ, dt = _gauss_newton_step(A, c, net.zeta)
            df = 0.0
        else:
            dQ, dt, df = _kkt_step(system.stress_matrix(f).tocsc(), A, c, f, net.zeta)
        local = dof.expand(dQ)
        big = max(np.abs(local[:, :d]).max() / amin, np.abs(local[:, d:]).max(), abs(dt))
        if not np.isfinite(big):
            raise SnapError(f"snap_to_contact: Newton step {it + 1} is not finite")
        if big > SNAP_MAX_STEP:  # damped Newton: at most SNAP_MAX_STEP per step, far from the optimum
            damp = SNAP_MAX_STEP / big
            local, dt, df = local * damp, dt * damp, df * damp
            damped += 1
            if damped > MAX_DAMPED:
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



def _newton_rounds(packing, contact_list, f0, grow, tol, max_iter, amin):
    """The active-set loop around :func:`_solve_network` (drop negative multipliers, add
    overlapping pairs, at most MAX_ROUNDS rounds).

    Returns (packing, f, contact list, dropped, added, history, steps, displacement,
    log_scale).
    """
    current = packing
    dropped, added, history = [], [], []
    readded = set()
    steps = 0
    total = np.zeros((packing.n, local_width(packing.dim)))
    log_scale = 0.0
    for _round in range(MAX_ROUNDS):
        current, f, dlog, dloc, hist, n_steps = _solve_network(
            current, contact_list, f0, grow, tol, max_iter, amin)
        steps += n_steps
        total += dloc
        log_scale += dlog
        history += hist[1:] if history else hist
        neg = np.array([k for k in np.flatnonzero(f < -tol * np.abs(f).max())
                        if contact_list[k] not in readded], dtype=np.int64)
        check = contact_network(current, tol=tol, check_overlaps=False)
        over = np.flatnonzero(check.near["zeta"] < -tol)
        if neg.size == 0 and over.size == 0:
            return current, f, contact_list, dropped, added, history, steps, total, log_scale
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
    raise SnapError(f"snap_to_contact: the active set still changes after {MAX_ROUNDS} "
                    f"rounds (dropped {dropped}, added {added})")


def snap_to_contact(packing: Packing, *, contacts=None, forces=None, tol: float = SNAP_TOL,
                    max_iter: int = MAX_ITER, method: str = "auto",
                    sqp_max_iter: int = SQP_MAX_ITER) -> SnapResult:
    """Move the particles and grow the mobile ones to the jamming point of the network.

    Parameters
    ----------
    packing : Packing
        A nearly jammed packing with its contact network (``packing.contacts``, or
        ``contacts``), e.g. from :func:`jamcert.md.generate_packing`.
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
        (``dropped``/``added``).  ``"auto"`` (default): Newton, then the SQP from the
        input packing when Newton raises :class:`SnapError`.
    sqp_max_iter : int
        Most QPs the SQP solves.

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
        Newton: no convergence, a step larger than ``SNAP_MAX_STEP``, a singular system, or an
        active set still changing after ``MAX_ROUNDS`` rounds.  SQP (and ``"auto"`` when
        both fail): no jamming point found within ``sqp_max_iter`` QPs, or the trust
        region collapsed; the message gives both reasons.
    OverlapError
        The input already overlaps.
    """
    from . import sqp as snap_sqp  # the fallback imports this module's Newton parts

    if method not in METHODS:
        raise InvalidPackingError(f"snap_to_contact: method must be one of {METHODS} "
                                  f"(got {method!r})")
    if not tol > 0:
        raise InvalidPackingError(f"snap_to_contact: tol must be > 0 (got {tol!r})")
    if int(max_iter) < 1:
        raise InvalidPackingError(f"snap_to_contact: max_iter must be >= 1 (got {max_iter!r})")
    if int(sqp_max_iter) < 1:
        raise InvalidPackingError(f"snap_to_contact: sqp_max_iter must be >= 1 (got "
                                  f"{sqp_max_iter!r})")
    if contacts is not None:
        packing = packing.replace(contacts=contacts)
    if not packing.contacts:
        raise InvalidPackingError("snap_to_contact: contacts: the packing has no contact list "
                                  "(attach one, e.g. from jamcert.md.generate_packing)")
    if packing.frozen.all():
        raise InvalidPackingError("snap_to_contact: frozen: every particle is frozen")
    contact_list = list(packing.contacts)
    if forces is not None:
        forces = np.asarray(forces, dtype=float)
        if forces.shape != (len(contact_list),) or not np.all(np.isfinite(forces)):
            raise InvalidPackingError(f"snap_to_contact: forces must be {len(contact_list)} "
                                      f"finite numbers, one per contact (got shape "
                                      f"{forces.shape})")
    net0 = contact_network(packing)  # raises OverlapError on an overlapping input
    before = float(np.abs(net0.zeta).max())
    grow = ~packing.frozen
    amin = float(packing.semiaxes.min())
    newton_error, used, sqp_iters = None, "newton", 0
    total_sqp = np.zeros((packing.n, local_width(packing.dim)))
    log_sqp = 0.0
    out = None
    if method in ("auto", "newton"):
        try:
            out = _newton_rounds(packing, contact_list, forces, grow, tol, max_iter, amin)
        except SnapError as exc:
            if method == "newton":
                raise
            newton_error = str(exc)
    if out is None:
        used = "sqp"
        try:
            out, total_sqp, log_sqp, sqp_iters, _hist = snap_sqp.sqp(
                packing, contact_list, forces, grow, tol, max_iter, amin, sqp_max_iter)
        except SnapError as exc:
            if newton_error is None:
                raise
            raise SnapError(f"{exc}; Newton failed before: {newton_error}") from None
    current, f, final_list, dropped, added, history, steps, total, log_scale = out
    total = total + total_sqp
    log_scale += log_sqp
    if used == "sqp":  # contact changes relative to the input list
        old = {pair_key(*cc): cc for cc in contact_list}
        new = {pair_key(*cc): cc for cc in final_list}
        dropped = [old[kk] for kk in old if kk not in new]
        added = [new[kk] for kk in new if kk not in old]
    if packing.periodic and not packing.frozen.any():
        # the solve pinned one particle; undo the mean drift by a rigid translation of
        # every particle (exact in a periodic box), so displacements are relative ones
        drift = total[:, :packing.dim].mean(axis=0)
        current = current.replace(centers=current.centers - drift)
        total[:, :packing.dim] -= drift
    final = contact_network(current, tol=tol)  # raises OverlapError on any overlap
    near = final.near["zeta"]
    system = assemble(current, final, dof_model(current, remove_global_translations=False))
    rot = total[:, packing.dim:]
    return SnapResult(
        packing=current, forces=f / f.mean(), scale=float(np.exp(log_scale)),
        max_translation=float(np.linalg.norm(total[:, :packing.dim], axis=1).max() / amin),
        max_rotation=float(np.abs(rot).max() if packing.dim == 2
                           else np.linalg.norm(rot, axis=1).max()),
        zeta_before=before, zeta_after=float(np.abs(final.zeta).max()),
        residual=_residual(system.A.tocsc(), f), min_force=float((f / f.mean()).min()),
        min_other_zeta=float(near.min()) if near.size else None,
        iterations=steps, dropped=tuple(dropped), added=tuple(added),
        history=tuple(history), method=used, sqp_iterations=sqp_iters,
        newton_error=newton_error)
