"""Moving particles along a motion Q(t) = Q̇ t + Q̈ t²/2 and checking it with exact ζ.

An unjamming motion is never reported on the strength of a linear program alone: the
particles are actually moved (rotations through the exponential map) and the exact PW
contact function of every nearby pair is evaluated along the path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.contacts import candidate_pairs, pair_geometry
from ..packing import DOFModel, Packing, move
from ..tolerances import WITNESS_OPEN_TOL, WITNESS_TIMES


@dataclass(frozen=True)
class MotionCheck:
    """Outcome of moving the particles along a candidate unjamming motion.

    ``times`` are the path parameters checked: WITNESS_TIMES divided by the motion's
    magnitude, and further by 10/ζ₀ when the nearest non-contact has ζ₀ < 10, so that the
    displacements stay below the gaps of near contacts.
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
    key = {(int(p), int(q), tuple(int(t) for t in n)) for p, q, n in zip(ci, cj, cn)}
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
                      for p, q, n in zip(pi, pj, pn)], dtype=bool) & ~both
    z0 = pair_geometry(packing, pi[other], pj[other], pn[other])[0] if other.any() else np.zeros(0)
    shrink = min(1.0, 0.1 * float(z0.min())) if z0.size else 1.0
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
                          for p, q, n in zip(pi, pj, pn)], dtype=bool) & ~both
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
