"""Moving particles along a motion Q(t) = Q̇ t + Q̈ t²/2 and checking it with exact ζ.

An unjamming motion is never reported on the strength of a linear program alone: the
particles are actually moved (rotations through the exponential map) and the exact PW
contact function of every nearby pair is evaluated along the path (`check_motion`).
`find_witness` tries a candidate motion as computed and rounded (`round_motion`) and
also demands that the expansion (9) opens every contact.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..geometry.contacts import candidate_pairs, pair_geometry
from ..packing import DOFModel, Packing, move
from ..tolerances import (
    WITNESS_EXPANSION_RTOL,
    WITNESS_GAP_FRACTION,
    WITNESS_MIN_DISPLACEMENT,
    WITNESS_MIN_ULPS,
    WITNESS_OPEN_TOL,
    WITNESS_ROUND_DIGITS,
    WITNESS_SCALING_FACTOR,
    WITNESS_TIMES,
    WITNESS_WINDOW_SHIFTS,
)
from .stages import Stopwatch


@dataclass(frozen=True)
class MotionCheck:
    """Outcome of moving the particles along a candidate unjamming motion.

    ``times`` are the path parameters checked: WITNESS_TIMES · ``window`` divided by the
    motion's magnitude max(|Q̇|, √|Q̈|) (normalised by the particle size), and further by
    1/(WITNESS_GAP_FRACTION·ζ₀) when the nearest non-contact has WITNESS_GAP_FRACTION·ζ₀ < 1,
    so that the displacements stay below the gaps of near contacts.  ``displacement`` is
    the largest one at the smallest time (particle sizes or radians); ``scaling`` the worst
    factor between the observed and the predicted ratio of openings at the two largest
    times (None: no prediction given).
    """

    ok: bool
    times: tuple
    min_contact_zeta: tuple
    min_other_zeta: tuple
    scale: float
    message: str
    rigid: np.ndarray = None
    displacement: float = 0.0
    scaling: float | None = None

    def failed(self, message):
        """A copy marked as failed, with the reason."""
        return replace(self, ok=False, message=message)


def rigid_contacts(packing: Packing, v, a, contacts) -> np.ndarray:
    """Per contact: are both particles carried by the same pure translation (no rotation)?

    Such a contact keeps ζ exactly along the motion (v, a: per-particle velocity and
    acceleration, `DOFModel.expand`).
    """
    d = packing.dim
    ci, cj = (np.asarray(x) for x in contacts[:2])
    if not ci.size:
        return np.zeros(0, dtype=bool)
    same = np.all(v[ci] == v[cj], axis=1) & np.all(a[ci] == a[cj], axis=1)
    norot = np.all(v[ci][:, d:] == 0, axis=1) & np.all(a[ci][:, d:] == 0, axis=1)
    return same & norot


def motion_size(packing: Packing, x) -> float:
    """Largest component of a per-particle motion: translations in particle sizes, rotations."""
    if not x.size:
        return 0.0
    d = packing.dim
    size = float(np.mean(packing.bounding_radii))
    return max(float(np.abs(x[:, :d]).max()) / size, float(np.abs(x[:, d:]).max()) if x.shape[1] > d else 0.0)


def _resolution(packing: Packing) -> float:
    """The smallest displacement that is motion rather than rounding (`motion_size` units)."""
    size = float(np.mean(packing.bounding_radii))
    ulp = max(float(np.spacing(np.abs(packing.centers).max())) / size, float(np.spacing(np.pi)))
    return max(WITNESS_MIN_DISPLACEMENT, WITNESS_MIN_ULPS * ulp)


def check_motion(packing: Packing, dof: DOFModel, contacts, Qdot, Qddot=None, *, window=1.0,
                 predicted=None) -> MotionCheck:
    """Move the particles along Q̇t + Q̈t²/2 and evaluate the exact ζ of every pair.

    The motion is an unjamming witness when it moves some particle measurably at the
    smallest checked t (`WITNESS_MIN_DISPLACEMENT`, `WITNESS_MIN_ULPS`), at every checked t
    every contact has opened (ζ(t) − ζ(0) > WITNESS_OPEN_TOL: contacts of MD packings
    start with small gaps) and no other pair overlaps (ζ ≥ 0), and — with ``predicted`` —
    the openings scale like the expansion (9) predicts.  A contact whose two particles
    undergo the same pure translation (no rotation) keeps ζ exactly; it only has to stay
    closed within rounding (ζ ≥ −WITNESS_OPEN_TOL).

    Parameters
    ----------
    packing : Packing
    dof : DOFModel
    contacts : tuple of arrays (i, j, image)
        The contacts the motion must open.
    Qdot, Qddot : (N_f,) float arrays
    window : float
        Factor (≤ 1) on the check times: the relative margin of the expansion
        (`expansion_window`).
    predicted : tuple of (M,) arrays (z1, z2), optional
        The terms of the expansion (9) per contact, ζ_c(t) ≈ z1_c t + z2_c t²/2: the
        ratio of the openings at the two largest times must match the predicted ratio
        within WITNESS_SCALING_FACTOR (rigid contacts excepted).
    """
    Qdot = np.asarray(Qdot, dtype=float)
    Qddot = np.zeros_like(Qdot) if Qddot is None else np.asarray(Qddot, dtype=float)
    v = dof.expand(Qdot)
    a = dof.expand(Qddot)
    # both terms: neither |Q̇|t nor |Q̈|t²/2 may exceed the displacement the times allow
    mag = max(motion_size(packing, v), np.sqrt(motion_size(packing, a)))
    ci, cj, cn = (np.asarray(x) for x in contacts)
    if not mag > 0:
        return MotionCheck(False, (), (), (), 0.0, "zero velocity", np.zeros(ci.shape[0], dtype=bool))
    key = {(int(p), int(q), tuple(int(t) for t in n)) for p, q, n in zip(ci, cj, cn, strict=True)}
    rigid = rigid_contacts(packing, v, a, contacts)
    # near non-contacts limit how far "small t" may go: keep displacements below their gaps
    pi, pj, pn = candidate_pairs(packing)
    both = packing.frozen[pi] & packing.frozen[pj]
    other = np.array([(int(p), int(q), tuple(int(s) for s in n)) not in key
                      for p, q, n in zip(pi, pj, pn, strict=True)], dtype=bool) & ~both
    z0 = pair_geometry(packing, pi[other], pj[other], pn[other])[0] if other.any() else np.zeros(0)
    shrink = min(1.0, WITNESS_GAP_FRACTION * float(z0.min())) if z0.size else 1.0
    mag = mag / max(shrink * min(window, 1.0), 1e-300)
    times = tuple(t0 / mag for t0 in WITNESS_TIMES)
    t = times[-1]
    moved_by = motion_size(packing, v * t + 0.5 * a * t * t)
    if not moved_by >= _resolution(packing):
        return MotionCheck(False, times, (), (), 1.0 / mag,
                           f"the motion does not move the particles measurably (largest displacement "
                           f"{moved_by:.2g} at t = {t:.2g}, below {_resolution(packing):.2g} of a particle "
                           "size: a touching pair left out of the contacts stops it?)", rigid, moved_by)
    zc0 = pair_geometry(packing, ci, cj, cn)[0] if ci.size else np.zeros(0)
    mins_c, mins_o, opened = [], [], []
    ok = True
    for t in times:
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
        opened.append(zc)
        zc = np.where(rigid, np.where(zc >= -WITNESS_OPEN_TOL, np.inf, zc), zc)
        mc = float(zc.min()) if zc.size else np.inf
        mo = float(zo.min()) if zo.size else np.inf
        mins_c.append(mc)
        mins_o.append(mo)
        if not (mc > WITNESS_OPEN_TOL and mo >= 0.0):
            ok = False
    msg = ("every contact opened and no pair overlapped at t = " + ", ".join(f"{t:.3g}" for t in times)
           if ok else "the motion closes or keeps closed some contact (see min_contact_zeta)")
    check = MotionCheck(ok, times, tuple(mins_c), tuple(mins_o), 1.0 / mag, msg, rigid, moved_by)
    if predicted is None or not ci.size or rigid.all():
        return check
    worst = _scaling(times, opened, predicted, rigid)
    check = replace(check, scaling=worst)
    if ok and not worst <= WITNESS_SCALING_FACTOR:
        return check.failed(f"the openings do not scale like the expansion (9) predicts (off by a "
                            f"factor {worst:.3g} between t = {times[0]:.3g} and {times[1]:.3g}): the "
                            "times lie outside the range of the expansion")
    return check


def _scaling(times, opened, predicted, rigid) -> float:
    """Worst factor between observed and predicted ratios of the openings at the two largest
    times (inf when some predicted or observed opening is not positive)."""
    z1, z2 = predicted
    keep = ~rigid
    t0, t1 = times[0], times[1]
    p0 = (z1 * t0 + 0.5 * z2 * t0 * t0)[keep]
    p1 = (z1 * t1 + 0.5 * z2 * t1 * t1)[keep]
    o0, o1 = opened[0][keep], opened[1][keep]
    if not (np.all(p0 > 0) and np.all(p1 > 0) and np.all(o0 > 0) and np.all(o1 > 0)):
        return np.inf
    r = (o0 / o1) / (p0 / p1)
    return float(np.max(np.maximum(r, 1.0 / r)))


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


def expansion_terms(system, qdot, qddot=None):
    """The terms of the expansion (9) per contact: ζ_c(t) ≈ z1_c t + z2_c t²/2.

    z1 = Aᵀq̇, z2 = q̇ᵀH_c q̇ + (Aᵀq̈)_c, with the zero tolerances of each
    (`WITNESS_EXPANSION_RTOL` of its scale) and the scales each term cancels from:
    (|A|ᵀ|q̇|)_c and |q̇ᵀH_c q̇| + |(Aᵀq̈)_c|.

    Returns
    -------
    dict with ``z1, z2, tol1, tol2, scale1, scale2``
    """
    A = system.A
    hq = system.quadratic_forms(qdot)
    aq = A.T @ qddot if qddot is not None else np.zeros_like(hq)
    z1, z2 = A.T @ qdot, hq + aq
    tol1 = WITNESS_EXPANSION_RTOL * (abs(A).max() if A.nnz else 0.0) * np.abs(qdot).max()
    tol2 = WITNESS_EXPANSION_RTOL * max(np.abs(z2).max() if np.size(z2) else 0.0, 1e-300)
    return {"z1": z1, "z2": z2, "tol1": tol1, "tol2": tol2,
            "scale1": abs(A).T @ np.abs(qdot), "scale2": np.abs(hq) + np.abs(aq)}


def expansion_opens(terms, contacts_rigid) -> np.ndarray:
    """Per contact: does the expansion (9) open it?

    Contact c opens when z1_c > 0, or z1_c = 0 and z2_c > 0 (zero within the tolerances of
    `expansion_terms`), or when it is carried rigidly (``contacts_rigid``, `rigid_contacts`).

    Returns
    -------
    (M,) bool array
    """
    z1, z2, tol1, tol2 = terms["z1"], terms["z2"], terms["tol1"], terms["tol2"]
    return (z1 > tol1) | ((np.abs(z1) <= tol1) & (z2 > tol2)) | contacts_rigid


def expansion_window(terms, contacts_rigid) -> float:
    """The relative margin of the expansion (9): how much of its leading term survives.

    Per contact that is not carried rigidly, the leading term (z1 when it is positive, else
    z2) divided by the scale it cancels from (`expansion_terms`); the minimum over the
    contacts, at most 1.  The neglected next order is ~ that scale times the displacement,
    so the check times shrink with the margin (the ε of LP (14)/(18), relative).
    """
    z1, z2 = terms["z1"], terms["z2"]
    first = z1 > terms["tol1"]
    lead = np.where(first, z1, z2)
    scale = np.where(first, terms["scale1"], terms["scale2"])
    keep = ~contacts_rigid & (scale > 0)
    if not keep.any():
        return 1.0
    return float(min(1.0, np.min(np.maximum(lead[keep], 0.0) / scale[keep])))


def find_witness(packing: Packing, dof: DOFModel, contacts, system, qdot, qddot=None, *, clock=None):
    """Check a candidate unjamming motion (q̇, q̈) by moving the particles.

    The motion is tried as computed and rounded (`WITNESS_ROUND_DIGITS`, each in turn, by
    `round_motion`); a rounding passes when the expansion (9) opens every contact
    (`expansion_opens`) and `check_motion` accepts it at times scaled by the relative
    margin of the expansion (`expansion_window`), the openings scaling as predicted.  When
    they do not, the times move down by a decade (at most `WITNESS_WINDOW_SHIFTS` times).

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
    pairs = (contacts.i, contacts.j, contacts.image)
    motion, record = None, None
    for digits in WITNESS_ROUND_DIGITS:
        qd = round_motion(qdot, digits)
        qdd = None if qddot is None else round_motion(qddot, digits)
        with clock("witness_check"):
            rigid = rigid_contacts(packing, dof.expand(qd),
                                   dof.expand(np.zeros_like(qd) if qdd is None else qdd), pairs)
            terms = expansion_terms(system, qd, qdd)
            opens = expansion_opens(terms, rigid)
            window = expansion_window(terms, rigid)
            for shift in range(WITNESS_WINDOW_SHIFTS + 1):
                chk = check_motion(packing, dof, pairs, qd, qdd, window=window * 10.0**-shift,
                                   predicted=(terms["z1"], terms["z2"]))
                if chk.ok or chk.scaling is None or chk.scaling <= WITNESS_SCALING_FACTOR:
                    break
        if chk.ok and not opens.all():
            chk = chk.failed(f"{int((~opens).sum())} contact(s) do not open in the expansion (9)")
        # the key keeps its historical name: it is part of the certificate's checks
        record = {"ok": chk.ok, "snap_digits": digits, "times": list(chk.times),
                  "window": window, "window_shifts": shift, "displacement": chk.displacement,
                  "scaling": chk.scaling,
                  "min_contact_zeta": list(chk.min_contact_zeta),
                  "min_other_zeta": list(chk.min_other_zeta),
                  "n_rigid_contacts": int(chk.rigid.sum()), "message": chk.message}
        if chk.ok:
            motion = {"velocity": dof.expand(qd),
                      "acceleration": dof.expand(np.zeros_like(qd) if qdd is None else qdd)}
            break
    return motion, record
