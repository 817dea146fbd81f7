"""Moving particles along a motion Q(t) = Q̇ t + Q̈ t²/2 and checking it with exact ζ.

An unjamming motion is never reported on the strength of a linear program alone: the
particles are actually moved (rotations through the exponential map) and the exact PW
contact function of every nearby pair is evaluated along the path (`check_motion`).
`find_witness` tries a candidate motion as computed and rounded (`round_motion`) and
also demands that the expansion (9) opens every contact.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.contacts import candidate_pairs, pair_geometry
from ..packing import DOFModel, Packing, move
from ..tolerances import (
    WITNESS_EXPANSION_RTOL,
    WITNESS_GAP_FRACTION,
    WITNESS_OPEN_TOL,
    WITNESS_ROUND_DIGITS,
    WITNESS_TIMES,
)
from .stages import Stopwatch


@dataclass(frozen=True)
class MotionCheck:
    """Outcome of moving the particles along a candidate unjamming motion.

    ``times`` are the path parameters checked: WITNESS_TIMES divided by the motion's
    magnitude, and further by 1/(WITNESS_GAP_FRACTION·ζ₀) when the nearest non-contact has
    WITNESS_GAP_FRACTION·ζ₀ < 1, so that the displacements stay below the gaps of near
    contacts.
    """

    ok: bool
    times: tuple
    min_contact_zeta: tuple
    min_other_zeta: tuple
    scale: float
    message: str
    rigid: np.ndarray = None

    def failed(self, message):
        """A copy marked as failed, with the reason."""
        return MotionCheck(False, self.times, self.min_contact_zeta, self.min_other_zeta,
                           self.scale, message, self.rigid)


def check_motion(packing: Packing, dof: DOFModel, contacts, Qdot, Qddot=None) -> MotionCheck:
    """Move the particles along Q̇t + Q̈t²/2 and evaluate the exact ζ of every pair.

    The motion is an unjamming witness when, at every checked t, every contact has
    opened (ζ(t) − ζ(0) > WITNESS_OPEN_TOL: contacts of MD packings start with small gaps) and no
    other pair overlaps (ζ ≥ 0).  A contact whose two
    particles undergo the same pure translation (no rotation) keeps ζ exactly; it only
    has to stay closed within rounding (ζ ≥ −WITNESS_OPEN_TOL).

    Parameters
    ----------
    packing : Packing
    dof : DOFModel
    contacts : tuple of arrays (i, j, image)
        The contacts the motion must open.
    Qdot, Qddot : (N_f,) float arrays
    """
    Qdot = np.asarray(Qdot, dtype=float)
    Qddot = np.zeros_like(Qdot) if Qddot is None else np.asarray(Qddot, dtype=float)
    d = packing.dim
    v = dof.expand(Qdot)
    a = dof.expand(Qddot)
    size = float(np.mean(packing.bounding_radii))
    mag = max(np.abs(v[:, :d]).max() / size if v.size else 0.0,
              np.abs(v[:, d:]).max() if v.size else 0.0)
    if not mag > 0:
        return MotionCheck(False, (), (), (), 0.0, "zero velocity",
                           np.zeros(len(contacts[0]), dtype=bool))
    ci, cj, cn = (np.asarray(x) for x in contacts)
    key = {(int(p), int(q), tuple(int(t) for t in n)) for p, q, n in zip(ci, cj, cn, strict=True)}
    # contacts carried rigidly: identical translation, no rotation of either particle
    rigid = np.zeros(ci.shape[0], dtype=bool)
    if ci.size:
        same = np.all(v[ci] == v[cj], axis=1) & np.all(a[ci] == a[cj], axis=1)
        norot = np.all(v[ci][:, d:] == 0, axis=1) & np.all(a[ci][:, d:] == 0, axis=1)
        rigid = same & norot
    # near non-contacts limit how far "small t" may go: keep displacements below their gaps
    pi, pj, pn = candidate_pairs(packing)
    both = packing.frozen[pi] & packing.frozen[pj]
    other = np.array([(int(p), int(q), tuple(int(s) for s in n)) not in key
                      for p, q, n in zip(pi, pj, pn, strict=True)], dtype=bool) & ~both
    z0 = pair_geometry(packing, pi[other], pj[other], pn[other])[0] if other.any() else np.zeros(0)
    shrink = min(1.0, WITNESS_GAP_FRACTION * float(z0.min())) if z0.size else 1.0
    mag = mag / max(shrink, 1e-300)
    zc0 = pair_geometry(packing, ci, cj, cn)[0] if ci.size else np.zeros(0)
    mins_c, mins_o = [], []
    ok = True
    for t0 in WITNESS_TIMES:
        t = t0 / mag
        moved = move(packing, v * t + 0.5 * a * t * t)
        # pairs in the moved configuration: the original contacts and every candidate
        zc = pair_geometry(moved, ci, cj, cn)[0] if ci.size else np.zeros(0)
        pi, pj, pn = candidate_pairs(moved)
        both = moved.frozen[pi] & moved.frozen[pj]
        other = np.array([(int(p), int(q), tuple(int(s) for s in n)) not in key
                          for p, q, n in zip(pi, pj, pn, strict=True)], dtype=bool) & ~both
        zo = pair_geometry(moved, pi[other], pj[other], pn[other])[0] if other.any() else np.zeros(0)
        # contacts must open relative to where they start (MD packings have small gaps)
        zc = zc - zc0
        zc = np.where(rigid, np.where(zc >= -WITNESS_OPEN_TOL, np.inf, zc), zc)
        mc = float(zc.min()) if zc.size else np.inf
        mo = float(zo.min()) if zo.size else np.inf
        mins_c.append(mc)
        mins_o.append(mo)
        if not (mc > WITNESS_OPEN_TOL and mo >= 0.0):
            ok = False
    msg = ("every contact opened and no pair overlapped at t = " + ", ".join(f"{t:g}" for t in WITNESS_TIMES)
           if ok else "the motion closes or keeps closed some contact (see min_contact_zeta)")
    return MotionCheck(ok, tuple(t / mag for t in WITNESS_TIMES), tuple(mins_c), tuple(mins_o),
                       1.0 / mag, msg, rigid)


def round_motion(x, digits):
    """``x`` rounded to ``digits`` significant digits of its largest component.

    Components equal up to rounding become exactly equal, so that pairs carried by the same
    translation keep ζ exactly along the motion.  ``digits=None`` (or a zero ``x``) returns
    ``x`` unchanged.

    Parameters
    ----------
    x : (N_f,) float array
    digits : int or None
    """
    x = np.asarray(x, dtype=float)
    scale = np.abs(x).max()
    return x if scale == 0 or digits is None else np.round(x / scale, digits) * scale


def expansion_opens(system, contacts_rigid, qdot, qddot=None) -> np.ndarray:
    """Per contact: does the expansion (9) of ζ along (q̇, q̈) open it?

    Contact c opens when (Aᵀq̇)_c > 0, or (Aᵀq̇)_c = 0 and q̇ᵀH_c q̇ + (Aᵀq̈)_c > 0 (zero
    within `WITNESS_EXPANSION_RTOL` of each term's scale), or when it is carried rigidly
    (``contacts_rigid``, from `check_motion`).

    Parameters
    ----------
    system : RigidSystem
        A and the Hessian blocks H_c of the contacts.
    contacts_rigid : (M,) bool array
    qdot, qddot : (N_f,) float arrays (``qddot`` None: zero)

    Returns
    -------
    (M,) bool array
    """
    A = system.A
    z1 = A.T @ qdot
    z2 = system.quadratic_forms(qdot) + (A.T @ qddot if qddot is not None else 0.0)
    tol1 = WITNESS_EXPANSION_RTOL * (abs(A).max() if A.nnz else 0.0) * np.abs(qdot).max()
    tol2 = WITNESS_EXPANSION_RTOL * max(np.abs(z2).max() if np.size(z2) else 0.0, 1e-300)
    return (z1 > tol1) | ((np.abs(z1) <= tol1) & (z2 > tol2)) | contacts_rigid


def find_witness(packing: Packing, dof: DOFModel, contacts, system, qdot, qddot=None, *, clock=None):
    """Check a candidate unjamming motion (q̇, q̈) by moving the particles.

    The motion is tried as computed and rounded (`WITNESS_ROUND_DIGITS`, each in turn, by
    `round_motion`); a rounding passes when `check_motion` accepts it and the expansion (9)
    opens every contact (`expansion_opens`).

    Parameters
    ----------
    packing : Packing
        The backbone (rattlers frozen).
    dof : DOFModel
    contacts : ContactNetwork
        The contacts the motion must open (those of ``system``).
    system : RigidSystem
    qdot, qddot : (N_f,) float arrays (``qddot`` None: zero acceleration)
    clock : Stopwatch, optional
        Collects the time of the checks under ``"witness_check"``.

    Returns
    -------
    motion : dict or None
        ``{"velocity", "acceleration"}`` per particle for the first rounding that passes.
    record : dict
        The check of the last rounding tried (``checks["witness"]`` of the certificate).
    """
    clock = Stopwatch() if clock is None else clock
    motion, record = None, None
    for digits in WITNESS_ROUND_DIGITS:
        qd = round_motion(qdot, digits)
        qdd = None if qddot is None else round_motion(qddot, digits)
        with clock("witness_check"):
            chk = check_motion(packing, dof, (contacts.i, contacts.j, contacts.image), qd, qdd)
            opens = expansion_opens(system, chk.rigid, qd, qdd)
        if chk.ok and not opens.all():
            chk = chk.failed(f"{int((~opens).sum())} contact(s) do not open in the expansion (9)")
        # the key keeps its historical name: it is part of the certificate's checks
        record = {"ok": chk.ok, "snap_digits": digits, "times": list(chk.times),
                  "min_contact_zeta": list(chk.min_contact_zeta),
                  "min_other_zeta": list(chk.min_other_zeta),
                  "n_rigid_contacts": int(chk.rigid.sum()), "message": chk.message}
        if chk.ok:
            motion = {"velocity": dof.expand(qd),
                      "acceleration": dof.expand(np.zeros_like(qd) if qdd is None else qdd)}
            break
    return motion, record
