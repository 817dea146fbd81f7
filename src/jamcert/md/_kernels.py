"""Numba kernels of the event-driven hard-particle MD (Lubachevsky–Stillinger compression).

All kernels are pure ``@numba.njit(cache=True)`` functions (no exceptions, no
``fastmath``); failures and reasons for stopping are reported through
``istate[IS_STATUS]``.

Model (Donev, Torquato & Stillinger, J. Comput. Phys. 202, 737 (2005), simplified):

* Within one *cycle* the semiaxes of every particle grow as ``a(t) = a (1 + g t)``
  (``g`` the growth rate, ``t`` the cycle time); the Python driver resets ``t = 0``
  and rescales ``a`` between cycles.
* Free flight: constant velocity ``v``; constant angular velocity ``w`` (isotropic
  moment of inertia), so the orientation follows the exponential map exactly
  (2D: θ(t) = θ + ω t; 3D: q(t) = exp(ω t / 2) ⊗ q).
* Each particle carries its own time stamp ``tloc`` ("delayed update"), so an event
  touches only the particles involved.
* Neighbourhoods: each particle owns a sphere (centre ``nc``, radius ``nrho``) that
  contains its bounding sphere until its *transfer* event; two particles can collide
  only if their neighbourhoods overlap, so collision searches use short neighbour
  lists, rebuilt for one particle at its transfer (cell grid on neighbourhood centres).
* Each particle holds one event, its earliest (a collision, its transfer or a
  re-check), in an indexed binary heap over the particles (as in the C++ codes of
  Donev et al. 2005 and Baranau & Tallarek); a collision event whose partner's event
  counter ``cnt`` changed since it was predicted re-predicts the particle.  Pair
  searches stop at the earliest event found so far.
* The event loop ``run`` is compiled without reference counting and with its helpers
  inlined (see ``_jit_nonrt``): nothing in it allocates.
* Collision times: disks/spheres exactly (quadratic with growth); ellipses/ellipsoids
  by conservative advancement on a rigorous lower bound of the Euclidean gap
  (h = (r·n̂)(1 − 1/μ), the projection gap on the normal n̂ of the separating plane of
  the μ-scaled pair), kept along that fixed n̂ by first- and second-order bounds of its
  rate (``_ellipsoid_time``); a search first tries the same bound along the pair's
  normal of its previous search (``nb_u``, closed form, no λ solve: ``_fixed_gap``).
"""

from collections import namedtuple

import numba as nb
import numpy as np

from ..geometry.pw import MAX_NEWTON as _PW_MAX_NEWTON
from ..geometry.pw import f_lambda_derivatives, inv_sym, pw_lambda, safeguarded_newton_step
from ..geometry.pw import matvec as _mv
from ..tolerances import MD_IMAGE_REACH_SLACK, MD_RATE_MARGIN

_jit = nb.njit(cache=True)
#: Hot helpers are inlined at numba-IR level: a call that numba does not inline passes
#: every array argument with a reference-count increment and decrement (atomic), which
#: for the 40-array MDState or the 10 arrays of a pair search cost more than the
#: arithmetic (measured: 0.3 µs per ``advance(S, ...)`` call, 0.2 µs per sphere pair
#: time, i.e. most of the ~20 µs per sphere collision).
_jit_inline = nb.njit(cache=True, inline="always")
#: The event loop itself runs without numba's reference counting (``_nrt=False``): with
#: the hot helpers inlined into it and allocation-free (scratch buffers ``fbuf``/``ibuf``),
#: no array is created in it, so there is nothing to count; the helpers it still calls
#: (``_search``, ``_contact_geometry``) manage their own arrays and return scalars only.
#: ``_ellipsoid_time`` allocates nothing either and runs without it too: compiled with
#: reference counting it increfs and decrefs its 13 array arguments on every call
#: (≈ 37 pair searches per collision; ≈ 10 % of the CPU per collision, docs/md.md).
_jit_nonrt = nb.njit(cache=True, _nrt=False)

# --- regions of the float scratch buffer ``fbuf`` (3 slots each) ---
BUF_R, BUF_N, BUF_RHOI, BUF_RHOJ, BUF_CI, BUF_CJ, BUF_SHIFT, BUF_XI, BUF_XJ, BUF_RC = (
    0, 3, 6, 9, 12, 15, 18, 21, 24, 27)
BUF_PREDICT = 30
BUF_SEARCH = 33
N_FBUF = 36
#: int scratch ``ibuf``: [0:3] predict's zero image, [4:7] run's image, [8:11], [12:15],
#: [16:19], [20:23] the neighbour search's image, cell, lowest image and width
N_IBUF = 24

# --- status codes (istate[IS_STATUS]) -------------------------------------------------
ST_COUNT = 0  # requested number of collisions processed
ST_TIME = 1  # t_stop reached
ST_REGRID = 2  # a neighbourhood outgrew the cell size: driver must regrid
ST_NB_OVERFLOW = 3  # neighbour list capacity exceeded
ST_HEAP_FULL = 4  # unused since the heap holds one event per particle
ST_LOG_FULL = 5  # collision log full
ST_EMPTY = 6  # no events left (nothing can move)
ST_EVENTS = 7  # event budget of this call exhausted (e.g. a particle flying off, no box)

# --- event types ---
EV_COLLISION = 0
EV_TRANSFER = 1
EV_RECHECK = 2  # continue a capped ellipsoid collision search (see FP_HORIZON)

# --- indices into fpar (parameters) ---
FP_G = 0  # growth rate g
FP_RHO_CAP = 1  # largest allowed neighbourhood radius (half the cell size)
FP_SKIN = 2  # neighbourhood radius = bounding radius * (1 + skin)
FP_TOL = 3  # a pair is "at contact" when the gap lower bound is below tol * R
FP_TSTOP = 4
FP_SKIN_MIN = 5  # smallest acceptable relative skin before a regrid is requested
FP_MAX_EVENTS = 6  # events processed per call of `run` at most
FP_HORIZON = 7  # ellipsoid searches look this far ahead, then schedule a re-check
FP_DIR_BOUND = 8  # 1: an ellipsoid search first tries the pair's stored direction (no λ solve)
N_FPAR = 9

# --- indices into fstate / istate ---
FS_T = 0  # current time
FS_VIRIAL = 1  # sum over collisions of J n·r_AB
FS_IMPULSE = 2  # sum of J
N_FSTATE = 3
IS_NCOLL = 0  # collisions processed in this call
IS_HSIZE = 1  # unused (the heap always holds N events)
IS_NLOG = 2
IS_STATUS = 3
IS_NTRANSFER = 4
IS_LOG_ON = 5
IS_NCHECK = 6  # collision events that turned out not to be contacts (re-predicted)
IS_MAXITER = 7  # conservative-advancement searches that hit the iteration cap
# profile counters (cheap integer increments; summed per run by the engine)
IS_NPREDICT = 8  # particle predictions (one loop over a neighbour list)
IS_NPAIR = 9  # pair collision-time computations
IS_NCA = 10  # conservative-advancement steps (ellipse/ellipsoid pair evaluations)
IS_NPUSH = 11  # heap insertions / key updates
IS_NPOP = 12  # heap pops (events taken from the heap, stale or not)
IS_NSTALE = 13  # popped events found invalid (discarded or re-predicted)
IS_NSIFT = 14  # heap sift steps (swaps while restoring the heap order)
IS_NRECHECK = 15  # re-check events (capped ellipsoid searches resumed)
IS_NSEARCH = 16  # pair searches that reached the conservative advancement (>= 1 CA step)
IS_NHIT = 17  # of those, searches that ended in a collision time before their t_end
IS_NCA_MISS = 18  # CA steps of the searches that ended without a collision time
IS_NCA_NEAR = 19  # CA steps taken with the gap bound h below CA_NEAR_GAP * R (near contact)
IS_NCA_FALLBACK = 20  # CA steps that used the (non-rigorous) step doubling while touching
IS_NDIR = 21  # searches that tried the projection gap along the pair's stored direction
IS_NDIR_SKIP = 22  # of those, searches that it ended (no contact before t_end, no λ solve)
N_ISTATE = 23
#: names of the profile counters, in istate order from IS_NPREDICT
PROFILE_KEYS = ("predictions", "pair_times", "ca_steps", "heap_pushes", "heap_pops",
                "stale_events", "heap_sifts", "rechecks", "ca_searches", "ca_hits",
                "ca_steps_miss", "ca_steps_near", "ca_fallbacks", "dir_tests", "dir_skips")
#: relative gap (units of the smaller bounding radius) under which a CA step counts as
#: "near contact" in the profile counter IS_NCA_NEAR (a diagnostic, decides nothing)
CA_NEAR_GAP = 1e-2

#: Iteration cap of the conservative advancement; a search that reaches it schedules a
#: "check" event at the point reached (safe: the pair is re-predicted from there).
MAX_CA_ITER = 2000

MDState = namedtuple(
    "MDState",
    [
        "x", "v", "q", "w", "tloc", "a", "rb", "sph", "inv_m", "inv_I", "cnt", "ttrans",
        "box", "boxinv", "periodic", "nc", "nrho", "nb_j", "nb_img", "nb_n", "nb_lam", "nb_u",
        "ncell",
        "head", "nxt", "prv", "cellof", "ev_t", "ev_typ", "ev_j", "ev_cj", "ev_img", "hp",
        "hpos", "fbuf", "ibuf", "fpar", "fstate", "istate",
        "log_i", "log_f", "scratch_j", "scratch_n",
    ],
)

# ------------------------------------------------------------------ small vector helpers


@_jit_inline
def _cross_w(w, r, d):
    """ω × r (2D: ω a scalar in w[0])."""
    out = np.empty(d)
    if d == 2:
        out[0] = -w[0] * r[1]
        out[1] = w[0] * r[0]
    else:
        out[0] = w[1] * r[2] - w[2] * r[1]
        out[1] = w[2] * r[0] - w[0] * r[2]
        out[2] = w[0] * r[1] - w[1] * r[0]
    return out


@_jit_inline
def _dot(a, b):
    acc = 0.0
    for k in range(a.shape[0]):
        acc += a[k] * b[k]
    return acc


@_jit_inline
def _norm(a):
    return np.sqrt(_dot(a, a))


@_jit
def _qmul(p, q):
    out = np.empty(4)
    out[0] = p[0] * q[0] - p[1] * q[1] - p[2] * q[2] - p[3] * q[3]
    out[1] = p[0] * q[1] + p[1] * q[0] + p[2] * q[3] - p[3] * q[2]
    out[2] = p[0] * q[2] - p[1] * q[3] + p[2] * q[0] + p[3] * q[1]
    out[3] = p[0] * q[3] + p[1] * q[2] - p[2] * q[1] + p[3] * q[0]
    return out


@_jit
def _orient_at(q, w, dt, d):
    """Orientation after rotating for dt at constant lab-frame angular velocity w."""
    out = q.copy()
    if d == 2:
        out[0] = q[0] + w[0] * dt
        return out
    wn = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if wn == 0.0 or dt == 0.0:
        return out
    half = 0.5 * wn * dt
    sh = np.sin(half) / wn
    dq = np.empty(4)
    dq[0] = np.cos(half)
    dq[1] = w[0] * sh
    dq[2] = w[1] * sh
    dq[3] = w[2] * sh
    out = _qmul(dq, q)
    nq = np.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2 + out[3] ** 2)
    for k in range(4):
        out[k] /= nq
    return out


@_jit
def _rotmat(q, d):
    R = np.empty((d, d))
    if d == 2:
        c, s = np.cos(q[0]), np.sin(q[0])
        R[0, 0] = c
        R[0, 1] = -s
        R[1, 0] = s
        R[1, 1] = c
        return R
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return R


@_jit
def _shape_inv(q, a, scale, d):
    """P = X⁻¹ = R diag((scale a)²) Rᵀ."""
    R = _rotmat(q, d)
    P = np.zeros((d, d))
    for i in range(d):
        for j in range(d):
            acc = 0.0
            for k in range(d):
                acc += R[i, k] * R[j, k] * (scale * a[k]) ** 2
            P[i, j] = acc
    return P


@_jit_inline
def _frac(S, p):
    """Fractional coordinates p Λ⁻¹ (row vector times the inverse box)."""
    d = p.shape[0]
    out = np.zeros(d)
    for k in range(d):
        for m in range(d):
            out[k] += p[m] * S.boxinv[m, k]
    return out


@_jit_inline
def _shift_into(out, box, periodic, img):
    d = out.shape[0]
    for m in range(d):
        out[m] = 0.0
    if periodic:
        for k in range(d):
            for m in range(d):
                out[m] += img[k] * box[k, m]


@_jit_inline
def _shift(S, img):
    out = np.zeros(S.x.shape[1])
    _shift_into(out, S.box, S.periodic, img)
    return out


# ------------------------------------------------------------------ particle state


@_jit_inline
def advance(S, i, t):
    """Bring particle i's stored state to time t (free flight)."""
    dt = t - S.tloc[i]
    if dt == 0.0:
        return
    d = S.x.shape[1]
    for k in range(d):
        S.x[i, k] += S.v[i, k] * dt
    if S.sph[i] == 0:
        if d == 2:
            S.q[i, 0] = S.q[i, 0] + S.w[i, 0] * dt
        else:
            o0, o1, o2, o3 = _orient3(S.q[i], S.w[i], dt)
            S.q[i, 0] = o0
            S.q[i, 1] = o1
            S.q[i, 2] = o2
            S.q[i, 3] = o3
    S.tloc[i] = t


@_jit
def advance_all(S, t):
    for i in range(S.x.shape[0]):
        advance(S, i, t)


@_jit_inline
def _pos_at(x, v, tloc, i, t):
    return x[i] + v[i] * (t - tloc[i])


# ------------------------------------------------------------------ event heap
# One event per particle (its earliest: a collision, its transfer or a re-check) in an
# indexed binary min-heap over the particles: ``hp[k]`` is the particle at heap slot k,
# ``hpos[i]`` the slot of particle i, ``ev_t[i]`` its key.  The heap always holds N
# entries, so it never fills, never needs compaction, and a key update moves one entry.
# Hot helpers take the arrays they need rather than the whole MDState: passing the
# namedtuple costs a reference-count update per array per call.


@_jit_inline
def _hswap(hp, hpos, a, b):
    pa = hp[a]
    pb = hp[b]
    hp[a] = pb
    hp[b] = pa
    hpos[pb] = a
    hpos[pa] = b


@_jit_inline
def _sift_up(ev_t, hp, hpos, k):
    """Move slot k up to its place; returns the number of swaps."""
    nsw = 0
    while k > 0:
        p = (k - 1) // 2
        if ev_t[hp[p]] <= ev_t[hp[k]]:
            break
        _hswap(hp, hpos, p, k)
        nsw += 1
        k = p
    return nsw


@_jit_inline
def _sift_down(ev_t, hp, hpos, k):
    """Move slot k down to its place; returns the number of swaps."""
    hs = hp.shape[0]
    nsw = 0
    while True:
        l = 2 * k + 1
        if l >= hs:
            break
        c = l
        if l + 1 < hs and ev_t[hp[l + 1]] < ev_t[hp[l]]:
            c = l + 1
        if ev_t[hp[k]] <= ev_t[hp[c]]:
            break
        _hswap(hp, hpos, k, c)
        nsw += 1
        k = c
    return nsw


@_jit_inline
def _set_event(S, i, t, typ, j, img):
    """Make (t, typ, partner j with its event counter, image) particle i's one event."""
    old = S.ev_t[i]
    S.ev_t[i] = t
    S.ev_typ[i] = typ
    S.ev_j[i] = j
    S.ev_cj[i] = S.cnt[j] if j >= 0 else 0
    for m in range(img.shape[0]):
        S.ev_img[i, m] = img[m]
    S.istate[IS_NPUSH] += 1
    if t < old:
        S.istate[IS_NSIFT] += _sift_up(S.ev_t, S.hp, S.hpos, S.hpos[i])
    elif t > old:
        S.istate[IS_NSIFT] += _sift_down(S.ev_t, S.hp, S.hpos, S.hpos[i])


# ------------------------------------------------------------------ collision prediction


@_jit_inline
def _sphere_time_coef(a, b, c):
    """First τ ≥ 0 with a τ² + 2 b τ + c = 0 crossing from positive (apart) to negative."""
    if c <= 0.0:
        if b < 0.0:
            return 0.0
        if a < 0.0:
            disc = b * b - a * c
            return (b + np.sqrt(max(disc, 0.0))) / (-a)
        return np.inf
    if a >= 0.0 and b >= 0.0:
        return np.inf
    disc = b * b - a * c
    if disc < 0.0:
        return np.inf
    den = -b + np.sqrt(disc)
    if den <= 0.0:
        return np.inf
    return c / den


@_jit_inline
def _sphere_pair_time(x, v, tloc, i, j, sh, t0, sig, gsig):
    """First τ ≥ 0 at which |r_ij(t0 + τ)| = sig + gsig τ while closing (inf if none).

    ``sig`` is the contact distance at t0 and ``gsig`` its growth speed; the quadratic
    |r0 + v τ|² = (sig + gsig τ)² is solved in its cancellation-free form.
    """
    d = x.shape[1]
    aa = 0.0
    bb = 0.0
    cc = 0.0
    for k in range(d):
        r0 = (x[j, k] + v[j, k] * (t0 - tloc[j]) + sh[k]) - (x[i, k] + v[i, k] * (t0 - tloc[i]))
        vr = v[j, k] - v[i, k]
        aa += vr * vr
        bb += r0 * vr
        cc += r0 * r0
    aa -= gsig * gsig
    bb -= sig * gsig
    cc -= sig * sig
    return _sphere_time_coef(aa, bb, cc)


@_jit
def pair_eval(x, v, q, w, tloc, a, g, i, j, shift, t, lam0=-1.0):
    """ζ, dζ/dt, gap lower bound, unit normal (i→j), contact point, r_i, r_j at time t.

    dζ/dt follows from the envelope theorem: with n = Y⁻¹ r,
    dζ/dt = λ(1−λ) [2 ṙ·n − λ nᵀṖ_B n − (1−λ) nᵀṖ_A n],
    nᵀṖn = 2 n·(ω × P n) + 2 (g / (1 + g t)) nᵀ P n  (rotation, then growth).
    """
    d = x.shape[1]
    scale = 1.0 + g * t
    gs = g / scale
    xi = _pos_at(x, v, tloc, i, t)
    xj = _pos_at(x, v, tloc, j, t) + shift
    qi = _orient_at(q[i], w[i], t - tloc[i], d)
    qj = _orient_at(q[j], w[j], t - tloc[j], d)
    PA = _shape_inv(qi, a[i], scale, d)
    PB = _shape_inv(qj, a[j], scale, d)
    r = xj - xi
    lam, flag = pw_lambda(r, PA, PB, lam0)
    Y = lam * PB + (1.0 - lam) * PA
    G = inv_sym(Y)
    n = _mv(G, r)
    sl = lam * (1.0 - lam)
    zeta = sl * _dot(r, n) - 1.0
    PAn = _mv(PA, n)
    PBn = _mv(PB, n)
    rdot = v[j] - v[i]
    term = 2.0 * _dot(rdot, n)
    term -= lam * (2.0 * _dot(n, _cross_w(w[j], PBn, d)) + 2.0 * gs * _dot(n, PBn))
    term -= (1.0 - lam) * (2.0 * _dot(n, _cross_w(w[i], PAn, d)) + 2.0 * gs * _dot(n, PAn))
    zdot = sl * term
    nn = _norm(n)
    nhat = n / nn
    rn = _dot(r, nhat)
    if zeta > -1.0:
        h = rn * (1.0 - 1.0 / np.sqrt(1.0 + zeta))
    else:
        h = -np.inf
    rC = xi + (1.0 - lam) * PAn
    if flag == 1:
        zeta = -1.0
        h = -np.inf
    return zeta, zdot, h, nhat, rC, xi, xj, lam


@_jit
def _pw_lambda2(r0, r1, a00, a01, a11, b00, b01, b11, lam0):
    """Allocation-free 2D copy of ``geometry.pw.pw_lambda`` (same iteration, scalars only)."""
    rr = r0 * r0 + r1 * r1
    if rr == 0.0:
        return 0.5, 1
    if not (0.0 < lam0 < 1.0):
        sa = np.sqrt((a00 * r0 * r0 + 2.0 * a01 * r0 * r1 + a11 * r1 * r1) / rr)
        sb = np.sqrt((b00 * r0 * r0 + 2.0 * b01 * r0 * r1 + b11 * r1 * r1) / rr)
        lam0 = sa / (sa + sb)
    lo, hi = 0.0, 1.0
    lam = lam0
    l00, l01, l11 = b00 - a00, b01 - a01, b11 - a11
    for _ in range(_PW_MAX_NEWTON):
        y00 = lam * b00 + (1.0 - lam) * a00
        y01 = lam * b01 + (1.0 - lam) * a01
        y11 = lam * b11 + (1.0 - lam) * a11
        det = y00 * y11 - y01 * y01
        g00, g01, g11 = y11 / det, -y01 / det, y00 / det
        n0 = g00 * r0 + g01 * r1
        n1 = g01 * r0 + g11 * r1
        rGr = r0 * n0 + r1 * n1
        m0 = l00 * n0 + l01 * n1
        m1 = l01 * n0 + l11 * n1
        nYn = n0 * m0 + n1 * m1
        nYGYn = g00 * m0 * m0 + 2.0 * g01 * m0 * m1 + g11 * m1 * m1
        F1, F2 = f_lambda_derivatives(lam, rGr, nYn, nYGYn)
        lam, lo, hi, done = safeguarded_newton_step(lam, lo, hi, F1, F2)
        if done:
            return lam, 0
    return lam, 2


@_jit
def _orient3(q, w, dt):
    """Allocation-free ``_orient_at`` in 3D: the quaternion as four scalars."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    wn = np.sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2])
    if wn == 0.0 or dt == 0.0:
        return q0, q1, q2, q3
    half = 0.5 * wn * dt
    sh = np.sin(half) / wn
    p0 = np.cos(half)
    p1 = w[0] * sh
    p2 = w[1] * sh
    p3 = w[2] * sh
    o0 = p0 * q0 - p1 * q1 - p2 * q2 - p3 * q3
    o1 = p0 * q1 + p1 * q0 + p2 * q3 - p3 * q2
    o2 = p0 * q2 - p1 * q3 + p2 * q0 + p3 * q1
    o3 = p0 * q3 + p1 * q2 - p2 * q1 + p3 * q0
    nq = np.sqrt(o0 ** 2 + o1 ** 2 + o2 ** 2 + o3 ** 2)
    return o0 / nq, o1 / nq, o2 / nq, o3 / nq


@_jit_inline
def _pmat2(q, w, a, k, dt, scale):
    """(00, 01, 11) of X⁻¹ = R diag((scale a)²) Rᵀ of particle k, its angle advanced by
    dt (``_shape_inv`` in 2D, scalars only)."""
    th = q[k, 0] + w[k, 0] * dt
    c, s = np.cos(th), np.sin(th)
    e0 = (scale * a[k, 0]) ** 2
    e1 = (scale * a[k, 1]) ** 2
    return c * c * e0 + s * s * e1, c * s * e0 - s * c * e1, s * s * e0 + c * c * e1


@_jit
def _pmat3(qw, qx, qy, qz, e0, e1, e2):
    """Upper triangle (00, 01, 02, 11, 12, 22) of R diag(e) Rᵀ (``_shape_inv`` in 3D)."""
    r00 = 1 - 2 * (qy * qy + qz * qz)
    r01 = 2 * (qx * qy - qw * qz)
    r02 = 2 * (qx * qz + qw * qy)
    r10 = 2 * (qx * qy + qw * qz)
    r11 = 1 - 2 * (qx * qx + qz * qz)
    r12 = 2 * (qy * qz - qw * qx)
    r20 = 2 * (qx * qz - qw * qy)
    r21 = 2 * (qy * qz + qw * qx)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    return ((r00 * r00 * e0 + r01 * r01 * e1) + r02 * r02 * e2,
            (r00 * r10 * e0 + r01 * r11 * e1) + r02 * r12 * e2,
            (r00 * r20 * e0 + r01 * r21 * e1) + r02 * r22 * e2,
            (r10 * r10 * e0 + r11 * r11 * e1) + r12 * r12 * e2,
            (r10 * r20 * e0 + r11 * r21 * e1) + r12 * r22 * e2,
            (r20 * r20 * e0 + r21 * r21 * e1) + r22 * r22 * e2)


@_jit
def _inv3(y00, y01, y02, y11, y12, y22):
    c00 = y11 * y22 - y12 * y12
    c01 = y12 * y02 - y01 * y22
    c02 = y01 * y12 - y11 * y02
    det = y00 * c00 + y01 * c01 + y02 * c02
    return (c00 / det, c01 / det, c02 / det, (y00 * y22 - y02 * y02) / det,
            (y01 * y02 - y00 * y12) / det, (y00 * y11 - y01 * y01) / det)


@_jit
def _mv3(m, u0, u1, u2):
    return (m[0] * u0 + m[1] * u1 + m[2] * u2, m[1] * u0 + m[3] * u1 + m[4] * u2,
            m[2] * u0 + m[4] * u1 + m[5] * u2)


@_jit
def _lin3(lam, A, B):
    return (lam * B[0] + (1.0 - lam) * A[0], lam * B[1] + (1.0 - lam) * A[1],
            lam * B[2] + (1.0 - lam) * A[2], lam * B[3] + (1.0 - lam) * A[3],
            lam * B[4] + (1.0 - lam) * A[4], lam * B[5] + (1.0 - lam) * A[5])


@_jit
def _pw_lambda3(r0, r1, r2, A, B, lam0):
    """Allocation-free 3D copy of ``geometry.pw.pw_lambda`` (A, B: upper triangles)."""
    rr = r0 * r0 + r1 * r1 + r2 * r2
    if rr == 0.0:
        return 0.5, 1
    if not (0.0 < lam0 < 1.0):
        u = _mv3(A, r0, r1, r2)
        sa = np.sqrt((r0 * u[0] + r1 * u[1] + r2 * u[2]) / rr)
        u = _mv3(B, r0, r1, r2)
        sb = np.sqrt((r0 * u[0] + r1 * u[1] + r2 * u[2]) / rr)
        lam0 = sa / (sa + sb)
    lo, hi = 0.0, 1.0
    lam = lam0
    L = (B[0] - A[0], B[1] - A[1], B[2] - A[2], B[3] - A[3], B[4] - A[4], B[5] - A[5])
    for _ in range(_PW_MAX_NEWTON):
        G = _inv3(*_lin3(lam, A, B))
        n0, n1, n2 = _mv3(G, r0, r1, r2)
        rGr = r0 * n0 + r1 * n1 + r2 * n2
        m0, m1, m2 = _mv3(L, n0, n1, n2)
        nYn = n0 * m0 + n1 * m1 + n2 * m2
        u0, u1, u2 = _mv3(G, m0, m1, m2)
        nYGYn = m0 * u0 + m1 * u1 + m2 * u2
        F1, F2 = f_lambda_derivatives(lam, rGr, nYn, nYGYn)
        lam, lo, hi, done = safeguarded_newton_step(lam, lo, hi, F1, F2)
        if done:
            return lam, 0
    return lam, 2


@_jit_inline
def _pair_scalars3(x, v, q, w, tloc, a, g, i, j, shift, t, lam0):
    """3D ``_pair_scalars``: ζ, dζ/dt, h, λ, n̂·v_rel, ḟ and n̂ with scalars and tuples only
    (r and the shape matrices from ``_pair_frames``)."""
    gs = g / (1.0 + g * t)
    r0, r1, r2, A, B = _pair_frames(x, v, q, w, tloc, a, g, i, j, shift, t)
    lam, flag = _pw_lambda3(r0, r1, r2, A, B, lam0)
    G = _inv3(*_lin3(lam, A, B))
    n0, n1, n2 = _mv3(G, r0, r1, r2)
    sl = lam * (1.0 - lam)
    rn0 = r0 * n0 + r1 * n1 + r2 * n2
    zeta = sl * rn0 - 1.0
    pa0, pa1, pa2 = _mv3(A, n0, n1, n2)
    pb0, pb1, pb2 = _mv3(B, n0, n1, n2)
    vn = (v[j, 0] - v[i, 0]) * n0 + (v[j, 1] - v[i, 1]) * n1 + (v[j, 2] - v[i, 2]) * n2
    term = 2.0 * vn
    # n·(ω × u) = ω·(u × n)
    rotb = (w[j, 0] * (pb1 * n2 - pb2 * n1) + w[j, 1] * (pb2 * n0 - pb0 * n2)
            + w[j, 2] * (pb0 * n1 - pb1 * n0))
    rota = (w[i, 0] * (pa1 * n2 - pa2 * n1) + w[i, 1] * (pa2 * n0 - pa0 * n2)
            + w[i, 2] * (pa0 * n1 - pa1 * n0))
    term -= lam * (2.0 * rotb + 2.0 * gs * (n0 * pb0 + n1 * pb1 + n2 * pb2))
    term -= (1.0 - lam) * (2.0 * rota + 2.0 * gs * (n0 * pa0 + n1 * pa1 + n2 * pa2))
    zdot = sl * term
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    rn = rn0 / nn
    vu = vn / nn
    fdot = -np.inf
    if zeta > -1.0:
        mu = np.sqrt(1.0 + zeta)
        h = rn * (1.0 - 1.0 / mu)
        if sl > 0.0:
            fdot = vu * (1.0 - 1.0 / mu) + zdot / (2.0 * sl * mu * nn)
    else:
        h = -np.inf
    if flag == 1:
        zeta = -1.0
        h = -np.inf
    return zeta, zdot, h, lam, vu, fdot, n0 / nn, n1 / nn, n2 / nn


@_jit_inline
def _pair_scalars(x, v, q, w, tloc, a, g, i, j, shift, t, lam0=-1.0):
    """ζ, dζ/dt, gap lower bound h, λ, n̂·v_rel, ḟ and n̂ (3 numbers, 0 last in 2D) of
    ``pair_eval``, without allocation.

    The conservative advancement needs only these numbers; they are computed with
    scalars (the same formulas as ``pair_eval``; 3D: ``_pair_scalars3``).  n̂ is the
    unit normal (i → j) of the separating plane that gives h, and ḟ the exact time
    derivative of the projection gap f(u, t) = u·r − h_i(u) − h_j(−u) along the fixed
    direction u = n̂ (h_k the support functions; f = h at this t).  The support points
    of the unscaled particles are (r_C − r_k)/μ, so by the envelope theorem
    ḟ = u·v_rel − Σ_k [u_k·(ω_k × ρ_k) + (g / (1 + g t)) u_k·ρ_k] (u_i = u, u_j = −u),
    which with n = Y⁻¹ r and the dζ/dt formula of ``pair_eval`` is
    ḟ = u·v_rel (1 − 1/μ) + ζ̇ / (2 λ (1 − λ) μ |n|).
    """
    d = x.shape[1]
    if d != 2:
        return _pair_scalars3(x, v, q, w, tloc, a, g, i, j, shift, t, lam0)
    scale = 1.0 + g * t
    gs = g / scale
    dti = t - tloc[i]
    dtj = t - tloc[j]
    r0 = (x[j, 0] + v[j, 0] * dtj + shift[0]) - (x[i, 0] + v[i, 0] * dti)
    r1 = (x[j, 1] + v[j, 1] * dtj + shift[1]) - (x[i, 1] + v[i, 1] * dti)
    a00, a01, a11 = _pmat2(q, w, a, i, dti, scale)
    b00, b01, b11 = _pmat2(q, w, a, j, dtj, scale)
    lam, flag = _pw_lambda2(r0, r1, a00, a01, a11, b00, b01, b11, lam0)
    y00 = lam * b00 + (1.0 - lam) * a00
    y01 = lam * b01 + (1.0 - lam) * a01
    y11 = lam * b11 + (1.0 - lam) * a11
    det = y00 * y11 - y01 * y01
    n0 = (y11 * r0 - y01 * r1) / det
    n1 = (-y01 * r0 + y00 * r1) / det
    sl = lam * (1.0 - lam)
    zeta = sl * (r0 * n0 + r1 * n1) - 1.0
    pa0 = a00 * n0 + a01 * n1
    pa1 = a01 * n0 + a11 * n1
    pb0 = b00 * n0 + b01 * n1
    pb1 = b01 * n0 + b11 * n1
    vn = (v[j, 0] - v[i, 0]) * n0 + (v[j, 1] - v[i, 1]) * n1
    term = 2.0 * vn
    # n·(ω × u) = ω (n1 u0 − n0 u1) in 2D
    term -= lam * (2.0 * w[j, 0] * (n1 * pb0 - n0 * pb1) + 2.0 * gs * (n0 * pb0 + n1 * pb1))
    term -= (1.0 - lam) * (2.0 * w[i, 0] * (n1 * pa0 - n0 * pa1)
                           + 2.0 * gs * (n0 * pa0 + n1 * pa1))
    zdot = sl * term
    nn = np.sqrt(n0 * n0 + n1 * n1)
    rn = (r0 * n0 + r1 * n1) / nn
    vu = vn / nn
    fdot = -np.inf
    if zeta > -1.0:
        mu = np.sqrt(1.0 + zeta)
        h = rn * (1.0 - 1.0 / mu)
        if sl > 0.0:
            fdot = vu * (1.0 - 1.0 / mu) + zdot / (2.0 * sl * mu * nn)
    else:
        h = -np.inf
    if flag == 1:
        zeta = -1.0
        h = -np.inf
    return zeta, zdot, h, lam, vu, fdot, n0 / nn, n1 / nn, 0.0


@_jit_inline
def _pair_frames(x, v, q, w, tloc, a, g, i, j, shift, t):
    """r = r_j − r_i and the shape matrices X⁻¹ of i and j at time t, as 3×3 upper
    triangles (00, 01, 02, 11, 12, 22); in 2D r₂ = 0 and the third row and column are
    the identity's, so the 3×3 algebra is the 2×2 one."""
    scale = 1.0 + g * t
    dti = t - tloc[i]
    dtj = t - tloc[j]
    r0 = (x[j, 0] + v[j, 0] * dtj + shift[0]) - (x[i, 0] + v[i, 0] * dti)
    r1 = (x[j, 1] + v[j, 1] * dtj + shift[1]) - (x[i, 1] + v[i, 1] * dti)
    if x.shape[1] == 2:
        a00, a01, a11 = _pmat2(q, w, a, i, dti, scale)
        b00, b01, b11 = _pmat2(q, w, a, j, dtj, scale)
        return r0, r1, 0.0, (a00, a01, 0.0, a11, 0.0, 1.0), (b00, b01, 0.0, b11, 0.0, 1.0)
    r2 = (x[j, 2] + v[j, 2] * dtj + shift[2]) - (x[i, 2] + v[i, 2] * dti)
    qa = _orient3(q[i], w[i], dti)
    A = _pmat3(qa[0], qa[1], qa[2], qa[3], (scale * a[i, 0]) ** 2, (scale * a[i, 1]) ** 2,
               (scale * a[i, 2]) ** 2)
    qb = _orient3(q[j], w[j], dtj)
    B = _pmat3(qb[0], qb[1], qb[2], qb[3], (scale * a[j, 0]) ** 2, (scale * a[j, 1]) ** 2,
               (scale * a[j, 2]) ** 2)
    return r0, r1, r2, A, B


@_jit_inline
def _fixed_gap(x, v, q, w, tloc, a, g, i, j, shift, t, u0, u1, u2):
    """Projection gap f(u, t) = u·r − h_i(u) − h_j(−u) along a given unit u, u·v_rel and
    the exact rate ḟ, in closed form (no λ solve).

    h_k(u) = √(uᵀ X_k⁻¹ u) (the support function of the ellipsoid X_k, Eq. 2 of the
    paper; h(−u) = h(u)); with Ẋ⁻¹ = [ω]× X⁻¹ − X⁻¹ [ω]× + 2 (g / (1 + g t)) X⁻¹,
    ḣ_k = ω_k·(X_k⁻¹ u × u) / h_k + (g / (1 + g t)) h_k.  For any unit u, f(u, t) is a
    lower bound of the Euclidean distance of the pair (a separating axis), so the rate
    bounds of ``_ellipsoid_time`` apply to it as to the PW normal's.  In 2D u₂ = 0 and
    ω = (0, 0, ω).
    """
    r0, r1, r2, A, B = _pair_frames(x, v, q, w, tloc, a, g, i, j, shift, t)
    gs = g / (1.0 + g * t)
    pa0, pa1, pa2 = _mv3(A, u0, u1, u2)
    pb0, pb1, pb2 = _mv3(B, u0, u1, u2)
    ha = np.sqrt(u0 * pa0 + u1 * pa1 + u2 * pa2)
    hb = np.sqrt(u0 * pb0 + u1 * pb1 + u2 * pb2)
    vu = (v[j, 0] - v[i, 0]) * u0 + (v[j, 1] - v[i, 1]) * u1
    if x.shape[1] == 2:
        rot = (w[i, 0] * (pa0 * u1 - pa1 * u0) / ha + w[j, 0] * (pb0 * u1 - pb1 * u0) / hb)
    else:
        vu += (v[j, 2] - v[i, 2]) * u2
        rot = ((w[i, 0] * (pa1 * u2 - pa2 * u1) + w[i, 1] * (pa2 * u0 - pa0 * u2)
                + w[i, 2] * (pa0 * u1 - pa1 * u0)) / ha
               + (w[j, 0] * (pb1 * u2 - pb2 * u1) + w[j, 1] * (pb2 * u0 - pb0 * u2)
                  + w[j, 2] * (pb0 * u1 - pb1 * u0)) / hb)
    f = (r0 * u0 + r1 * u1 + r2 * u2) - ha - hb
    return f, vu, vu - rot - gs * (ha + hb)


@_jit_inline
def _ca_step(h, vn, fd, wb, m2):
    """Conservative-advancement step from a projection gap h ≥ 0 along a fixed u with
    u·v_rel = vn and rate ḟ ≥ fd: the first time the lower bound
    max(h − (wb − vn) τ, h + fd τ − m2 τ²/2) of f(u, t + τ) can reach 0 (see
    ``_ellipsoid_time`` for wb = W and m2 = M); inf when it never does."""
    cs = wb - vn  # closing-rate bound of the gap along u
    if cs <= 0.0:
        return np.inf
    dt = h / cs
    if m2 > 0.0:
        disc = np.sqrt(fd * fd + 2.0 * m2 * h)
        dt = max(dt, (fd + disc) / m2 if fd > 0.0 else 2.0 * h / (disc - fd))
    elif fd >= 0.0:
        return np.inf
    return dt


@_jit_nonrt
def _ellipsoid_time(x, v, q, w, tloc, a, rb, sph, fpar, istate, i, j, shift, t0, t_end,
                    lamc, uc, kk):
    """First contact time in [t0, t_end) of an ellipse/ellipsoid pair; inf if none.

    Conservative advancement on the gap along a fixed direction.  At time t the PW
    solution (Eq. 25–27) gives the separating plane of the μ-scaled pair, unit normal
    n̂ (i → j), and h = (r·n̂)(1 − 1/μ): the gap between the projections of the two
    unscaled particles on n̂, a lower bound of their Euclidean distance.  For the fixed
    u = n̂(t) the projection gap f(u, t') = u·r(t') − h_i(u, t') − h_j(u, t') (h_k the
    support functions) bounds the distance at every t' from below, and in free flight
    it changes at a rate ≥ u·v_rel − W with

        W = (1 + g t_end) (|ω_i| (a_i,max − a_i,min) + |ω_j| (a_j,max − a_j,min))
            + g (R_i + R_j):

    a rotation moves a support function by u·(ω × s) = ω·(s × u), and an ellipsoid's
    support point s (from its centre) lies off the axis u by |s × u| ≤ a_max − a_min
    (|s × u|² = Var(a²)/E(a²) under the weights u_k² of the body frame, largest on the
    two extreme semiaxes); growth adds g h(u) ≤ g R.  So no contact occurs within
    h / (W − u·v_rel), and none before t_end when u·v_rel ≥ W.  (The isotropic
    |v_rel| + W, used while touching, is never smaller.)

    Second order: with ḟ the exact rate of that f at t (``_pair_scalars``),
    f(u, t + τ) ≥ h + ḟ τ − M τ² / 2 for τ ≤ t_end − t, where
    M = Σ_k [2 g |ω_k| (a_max − a_min) + (1 + g t_end) |ω_k|² C_k] bounds |f''|: with the
    body-frame direction u_b rotating at |ω|, h = (1 + g t) H(u_b), H = √(u_bᵀ D u_b),
    H'' = (u̇_bᵀ D u̇_b − (s·u̇_b)²)/H − H |u̇_b|² + s_⊥·ü_b (s_⊥ ⊥ u_b, |s_⊥| ≤ a_max −
    a_min), so |H''| ≤ |ω|² C_k, C_k = (a_max − a_min)(2 a_max + a_min)/a_min (0 for a
    sphere).  ``lamc[i, kk]`` holds the pair's last PW λ (a warm start for the λ solve,
    which converges to ~2 ulp from any start; −1: none) and ``uc[i, kk]`` its last
    normal n̂; both are updated.  Before any λ solve the search steps on f along that
    stored n̂ (``_fixed_gap``: any fixed unit vector gives a rigorous lower bound, so
    its staleness costs only tightness), when ``fpar[FP_DIR_BOUND]`` is 1: a pair that
    cannot close along it before t_end is done without a λ solve (``IS_NDIR_SKIP``);
    otherwise the PW search starts from the time that step reached.  The step is
    the first root of that quadratic when it is longer than
    the first-order one: for pairs that separate along n̂ it is ≈ 2 ḟ / M, and for a
    closing pair it is a Newton step on f from below, so the gap shrinks quadratically
    (h → ≈ M h² / (2 ḟ²)) and the contact is reached in a few steps without the
    sign-checked Newton jumps on ζ used before (they could jump over a root when ζ(t)
    is not monotone: tests/test_md_ca.py has such a pair).  Every step is rigorous up
    to rounding; the one exception is a touching pair with zdot ≥ 0 but ḟ ≤ 0 (rounding
    noise between the two rates), which falls back to the former step doubling and is
    counted (``IS_NCA_FALLBACK``).
    """
    g = fpar[FP_G]
    tol = fpar[FP_TOL] * min(rb[i], rb[j])
    scale0 = 1.0 + g * t0
    sig = (rb[i] + rb[j]) * scale0
    d = x.shape[1]
    c2 = 0.0
    for k in range(d):
        dk = (x[j, k] + v[j, k] * (t0 - tloc[j]) + shift[k]) - (x[i, k] + v[i, k] * (t0 - tloc[i]))
        c2 += dk * dk
    if c2 <= sig * sig:
        tb = 0.0  # bounding spheres already overlap: search from now
    else:
        tb = _sphere_pair_time(x, v, tloc, i, j, shift, t0, sig, (rb[i] + rb[j]) * g)
    t = t0 + tb
    if t >= t_end:
        return np.inf
    # t_end is infinite only without growth (g > 0 makes every transfer time finite)
    scale_end = 1.0 + g * t_end if np.isfinite(t_end) else 1.0
    wi = _norm(w[i]) if sph[i] == 0 else 0.0
    wj = _norm(w[j]) if sph[j] == 0 else 0.0
    vr2 = 0.0
    ami = rb[i]
    amj = rb[j]
    for k in range(d):
        vr2 += (v[j, k] - v[i, k]) ** 2
        ami = min(ami, a[i, k])
        amj = min(amj, a[j, k])
    wb = (wi * (rb[i] - ami) + wj * (rb[j] - amj)) * scale_end + (rb[i] + rb[j]) * g
    vb = np.sqrt(vr2) + wb
    m2 = (2.0 * g * (wi * (rb[i] - ami) + wj * (rb[j] - amj))
          + scale_end * (wi * wi * (rb[i] - ami) * (2.0 * rb[i] + ami) / ami
                         + wj * wj * (rb[j] - amj) * (2.0 * rb[j] + amj) / amj))
    fmargin = MD_RATE_MARGIN * vb
    if vb <= 0.0:
        return np.inf
    dt_prev = 0.0
    lam = lamc[i, kk]
    if fpar[FP_DIR_BOUND] == 1.0 and 0.0 < lam < 1.0:
        istate[IS_NDIR] += 1
        f, vn, fdot = _fixed_gap(x, v, q, w, tloc, a, g, i, j, shift, t, uc[i, kk, 0],
                                 uc[i, kk, 1], uc[i, kk, 2])
        if f >= tol:
            t += _ca_step(f, vn, fdot - fmargin, wb, m2)
            if t >= t_end:
                istate[IS_NDIR_SKIP] += 1
                return np.inf
    istate[IS_NSEARCH] += 1
    near = CA_NEAR_GAP * min(rb[i], rb[j])
    for it in range(MAX_CA_ITER):
        istate[IS_NCA] += 1
        zeta, zdot, h, lam, vn, fdot, u0, u1, u2 = _pair_scalars(x, v, q, w, tloc, a, g, i, j,
                                                                 shift, t, lam)
        lamc[i, kk] = lam
        uc[i, kk, 0] = u0
        uc[i, kk, 1] = u1
        uc[i, kk, 2] = u2
        if h < near:
            istate[IS_NCA_NEAR] += 1
        fd = fdot - fmargin
        if h < tol:
            if zdot < 0.0:
                istate[IS_NHIT] += 1
                return t
            # touching (or a rounding-level overlap) and separating: f > 0 from just
            # after now until the second root of h⁺ + ḟ τ − M τ²/2
            if fd > 0.0 and m2 > 0.0:
                dt = (fd + np.sqrt(fd * fd + 2.0 * m2 * max(h, 0.0))) / m2
            elif fd > 0.0:
                istate[IS_NCA_MISS] += it + 1
                return np.inf
            else:
                istate[IS_NCA_FALLBACK] += 1
                dt = max(max(h, tol) / vb, 2.0 * dt_prev)
        else:
            dt = _ca_step(h, vn, fd, wb, m2)
            if not np.isfinite(dt):
                istate[IS_NCA_MISS] += it + 1
                return np.inf
        dt_prev = dt
        t += dt
        if t >= t_end:
            istate[IS_NCA_MISS] += it + 1
            return np.inf
    istate[IS_MAXITER] += 1
    return t


@_jit_inline
def _pair_time(x, v, q, w, tloc, a, rb, sph, fpar, istate, i, j, sh, t0, t_end, lamc, uc,
               kk):
    istate[IS_NPAIR] += 1
    if sph[i] == 1 and sph[j] == 1:
        g = fpar[FP_G]
        sig = (a[i, 0] + a[j, 0]) * (1.0 + g * t0)
        return t0 + _sphere_pair_time(x, v, tloc, i, j, sh, t0, sig, (a[i, 0] + a[j, 0]) * g)
    return _ellipsoid_time(x, v, q, w, tloc, a, rb, sph, fpar, istate, i, j, sh, t0, t_end,
                           lamc, uc, kk)


@_jit_inline
def _transfer_time(x, v, tloc, nc, nrho, rb, g, i, t0):
    """Lower bound of the time at which i's bounding sphere leaves its neighbourhood."""
    d = x.shape[1]
    dist2 = 0.0
    v2 = 0.0
    for k in range(d):
        dk = x[i, k] + v[i, k] * (t0 - tloc[i]) - nc[i, k]
        dist2 += dk * dk
        v2 += v[i, k] * v[i, k]
    room = nrho[i] - rb[i] * (1.0 + g * t0) - np.sqrt(dist2)
    speed = np.sqrt(v2) + rb[i] * g
    if room <= 0.0:
        return t0
    if speed <= 0.0:
        return np.inf
    return t0 + room / speed


@_jit_inline
def _pair_wanted(inv_m, inv_I, i, j):
    """False for pairs that can never collide (both particles immobile)."""
    return not (inv_m[i] == 0.0 and inv_m[j] == 0.0 and inv_I[i] == 0.0 and inv_I[j] == 0.0)


@_jit_inline
def predict(S, i, skip, t0):
    """Set i's event: the earliest of its transfer and its collisions (all neighbours but
    ``skip``), searched only up to the earliest found so far.

    Correctness (one event per particle): a collision of a pair is found by whichever
    of the two was predicted last with both current states; the other's event is at
    or before it, and an event whose partner changed since (its counter) re-predicts
    the particle when popped.  Pair searches stop at the partner's transfer (it then
    re-predicts itself) and, for ellipses/ellipsoids, at t0 + FP_HORIZON (a few mean
    collision times): the event is then a re-check at that time, which re-predicts i.
    """
    d = S.x.shape[1]
    zero = S.ibuf[0:d]
    for m in range(d):
        zero[m] = 0
    sh = S.fbuf[BUF_PREDICT:BUF_PREDICT + d]
    istate = S.istate
    x, v, q, w, tloc, a, rb, sph, fpar = S.x, S.v, S.q, S.w, S.tloc, S.a, S.rb, S.sph, S.fpar
    tt = _transfer_time(S.x, S.v, S.tloc, S.nc, S.nrho, S.rb, S.fpar[FP_G], i, t0)
    S.ttrans[i] = tt
    istate[IS_NPREDICT] += 1
    best = tt
    btyp = EV_TRANSFER
    bk = -1
    tstop = S.fpar[FP_TSTOP]
    t_hz = t0 + S.fpar[FP_HORIZON]
    capped = False
    for k in range(S.nb_n[i]):
        j = S.nb_j[i, k]
        if j == skip or not _pair_wanted(S.inv_m, S.inv_I, i, j):
            continue
        t_end = min(min(best, S.ttrans[j]), tstop)
        if not (sph[i] == 1 and sph[j] == 1) and t_hz < t_end:
            t_end = t_hz
            capped = True
        _shift_into(sh, S.box, S.periodic, S.nb_img[i, k])
        tc = _pair_time(x, v, q, w, tloc, a, rb, sph, fpar, istate, i, j, sh, t0, t_end,
                        S.nb_lam, S.nb_u, k)
        if tc < t_end:
            best = tc
            btyp = EV_COLLISION
            bk = k
    if capped and t_hz < best:
        best = t_hz
        btyp = EV_RECHECK
        bk = -1
    if bk >= 0:
        _set_event(S, i, best, btyp, S.nb_j[i, bk], S.nb_img[i, bk])
    else:
        _set_event(S, i, best, btyp, -1, zero)


# ------------------------------------------------------------------ neighbourhoods


@_jit_inline
def _wrap(S, i):
    """Wrap particle i (and its state) into the primary cell; True if it moved."""
    if not S.periodic:
        return False
    d = S.x.shape[1]
    moved = False
    for k in range(d):
        fk = 0.0
        for c in range(d):
            fk += S.x[i, c] * S.boxinv[c, k]
        m = np.floor(fk)
        if m != 0.0:
            moved = True
            for c in range(d):
                S.x[i, c] -= m * S.box[k, c]
    return moved


@_jit_inline
def _cell_of(S, p):
    d = S.x.shape[1]
    idx = 0
    mult = 1
    for k in range(d):
        fk = 0.0
        for m in range(d):
            fk += p[m] * S.boxinv[m, k]
        fk = fk - np.floor(fk)
        c = int(fk * S.ncell[k])
        if c >= S.ncell[k]:
            c = S.ncell[k] - 1
        if c < 0:
            c = 0
        idx += c * mult
        mult *= S.ncell[k]
    return idx


@_jit_inline
def _cell_insert(S, i):
    c = _cell_of(S, S.nc[i])
    S.cellof[i] = c
    S.prv[i] = -1
    S.nxt[i] = S.head[c]
    if S.head[c] >= 0:
        S.prv[S.head[c]] = i
    S.head[c] = i


@_jit_inline
def _cell_remove(S, i):
    c = S.cellof[i]
    if c < 0:
        return
    if S.prv[i] >= 0:
        S.nxt[S.prv[i]] = S.nxt[i]
    else:
        S.head[c] = S.nxt[i]
    if S.nxt[i] >= 0:
        S.prv[S.nxt[i]] = S.prv[i]
    S.cellof[i] = -1


@_jit_inline
def _use_grid(S):
    if not S.periodic:
        return False
    for k in range(S.ncell.shape[0]):
        if S.ncell[k] < 3:
            return False
    return True


@_jit
def _search(S, i):
    """Neighbourhoods overlapping i's: fills S.scratch_j / scratch_n; returns the count."""
    d = S.x.shape[1]
    n = S.x.shape[0]
    cap = S.scratch_j.shape[0]
    cnt = 0
    ci = S.nc[i]
    img = S.ibuf[8:8 + d]
    for k in range(d):
        img[k] = 0
    sh = S.fbuf[BUF_SEARCH:BUF_SEARCH + d]
    nc, nrho, head, nxt = S.nc, S.nrho, S.head, S.nxt
    if _use_grid(S):
        base = S.ibuf[12:12 + d]
        for k in range(d):
            fk = 0.0
            for m in range(d):
                fk += ci[m] * S.boxinv[m, k]
            fk = fk - np.floor(fk)
            c = int(fk * S.ncell[k])
            base[k] = min(max(c, 0), S.ncell[k] - 1)
        ncomb = 3**d
        for comb in range(ncomb):
            rem = comb
            cidx = 0
            mult = 1
            for k in range(d):
                dk = rem % 3 - 1
                rem //= 3
                c = base[k] + dk
                img[k] = 0
                if c < 0:
                    c += S.ncell[k]
                    img[k] = -1
                elif c >= S.ncell[k]:
                    c -= S.ncell[k]
                    img[k] = 1
                cidx += c * mult
                mult *= S.ncell[k]
            j = head[cidx]
            _shift_into(sh, S.box, S.periodic, img)
            while j >= 0:
                if j != i:
                    dist2 = 0.0
                    for m in range(d):
                        dm = nc[j, m] + sh[m] - ci[m]
                        dist2 += dm * dm
                    lim = nrho[i] + nrho[j]
                    if dist2 < lim * lim:
                        if cnt >= cap:
                            S.istate[IS_STATUS] = ST_NB_OVERFLOW
                            return cnt
                        S.scratch_j[cnt] = j
                        for c_ in range(S.x.shape[1]):
                            S.scratch_n[cnt, c_] = img[c_]
                        cnt += 1
                j = nxt[j]
        return cnt
    if not S.periodic:
        for j in range(n):
            if j == i:
                continue
            dist2 = 0.0
            for m in range(d):
                dist2 += (S.nc[j, m] - ci[m]) ** 2
            if np.sqrt(dist2) < S.nrho[i] + S.nrho[j]:
                if cnt >= cap:
                    S.istate[IS_STATUS] = ST_NB_OVERFLOW
                    return cnt
                S.scratch_j[cnt] = j
                for c_ in range(S.x.shape[1]):
                    S.scratch_n[cnt, c_] = img[c_]
                cnt += 1
        return cnt
    # small periodic box: brute force over particles; per particle only the images
    # whose fractional offset can be within reach (|Δf_k + n_k| ≤ (ρ_i + ρ_j) |Λ⁻ᵀ e_k|,
    # since f_k = r·(column k of boxinv)), enumerated in the order of the full image
    # box (k = 0 fastest) so the neighbour lists are those of the full enumeration
    lo = S.ibuf[16:16 + d]
    width = S.ibuf[20:20 + d]
    for j in range(n):
        ncomb = 1
        for k in range(d):
            colk = 0.0
            dfk = 0.0
            for m in range(d):
                colk += S.boxinv[m, k] ** 2
                dfk += (S.nc[j, m] - ci[m]) * S.boxinv[m, k]
            xk = (S.nrho[i] + S.nrho[j]) * np.sqrt(colk) * (1.0 + MD_IMAGE_REACH_SLACK)
            lo[k] = int(np.ceil(-dfk - xk))
            width[k] = int(np.floor(-dfk + xk)) - lo[k] + 1
            if width[k] < 0:
                width[k] = 0
            ncomb *= width[k]
        for comb in range(ncomb):
            rem = comb
            zero = True
            for k in range(d):
                img[k] = rem % width[k] + lo[k]
                rem //= width[k]
                if img[k] != 0:
                    zero = False
            if j == i and zero:
                continue
            _shift_into(sh, S.box, S.periodic, img)
            dist2 = 0.0
            for m in range(d):
                dist2 += (S.nc[j, m] + sh[m] - ci[m]) ** 2
            if np.sqrt(dist2) < S.nrho[i] + S.nrho[j]:
                if cnt >= cap:
                    S.istate[IS_STATUS] = ST_NB_OVERFLOW
                    return cnt
                S.scratch_j[cnt] = j
                for c_ in range(S.x.shape[1]):
                    S.scratch_n[cnt, c_] = img[c_]
                cnt += 1
    return cnt


@_jit_inline
def _new_neighbourhood(S, i, t):
    """Re-centre i's neighbourhood at its (wrapped) position.

    Returns 0 if a regrid is needed, 2 if wrapping moved the particle by a lattice
    vector (its images relative to others changed), else 1.
    """
    g = S.fpar[FP_G]
    rb_now = S.rb[i] * (1.0 + g * t)
    cap = S.fpar[FP_RHO_CAP]
    if rb_now * (1.0 + S.fpar[FP_SKIN_MIN]) > cap:
        S.istate[IS_STATUS] = ST_REGRID
        return 0
    moved = _wrap(S, i)
    for c_ in range(S.x.shape[1]):
        S.nc[i, c_] = S.x[i, c_]
    S.nrho[i] = min(rb_now * (1.0 + S.fpar[FP_SKIN]), cap)
    return 2 if moved else 1


@_jit_inline
def _remove_from_list(nb_j, nb_img, nb_n, nb_lam, nb_u, j, i):
    k = 0
    d = nb_img.shape[2]
    while k < nb_n[j]:
        if nb_j[j, k] == i:
            last = nb_n[j] - 1
            nb_j[j, k] = nb_j[j, last]
            nb_lam[j, k] = nb_lam[j, last]
            for m in range(3):
                nb_u[j, k, m] = nb_u[j, last, m]
            for m in range(d):
                nb_img[j, k, m] = nb_img[j, last, m]
            nb_n[j] = last
        else:
            k += 1


@_jit_inline
def transfer(S, i, t):
    """Transfer event: new neighbourhood and neighbour list for i, then re-predict i."""
    advance(S, i, t)
    use_grid = _use_grid(S)
    for k in range(S.nb_n[i]):
        j = S.nb_j[i, k]
        if j != i:
            _remove_from_list(S.nb_j, S.nb_img, S.nb_n, S.nb_lam, S.nb_u, j, i)
    S.nb_n[i] = 0
    if use_grid:
        _cell_remove(S, i)
    moved = _new_neighbourhood(S, i, t)
    if moved == 0:
        return
    if use_grid:
        _cell_insert(S, i)
    cnt = _search(S, i)
    if S.istate[IS_STATUS] == ST_NB_OVERFLOW:
        return
    cap = S.nb_j.shape[1]
    if cnt > cap:
        S.istate[IS_STATUS] = ST_NB_OVERFLOW
        return
    for k in range(cnt):
        j = S.scratch_j[k]
        S.nb_j[i, k] = j
        S.nb_lam[i, k] = -1.0
        for c_ in range(S.x.shape[1]):
            S.nb_img[i, k, c_] = S.scratch_n[k, c_]
        if j != i:
            m = S.nb_n[j]
            if m >= cap:
                S.istate[IS_STATUS] = ST_NB_OVERFLOW
                return
            S.nb_j[j, m] = i
            S.nb_lam[j, m] = -1.0
            for c in range(S.nb_img.shape[2]):
                S.nb_img[j, m, c] = -S.scratch_n[k, c]
            S.nb_n[j] = m + 1
    S.nb_n[i] = cnt
    if moved == 2:
        # others' events with i hold its old image; only then must they be re-predicted
        S.cnt[i] += 1
    S.istate[IS_NTRANSFER] += 1
    predict(S, i, -1, t)


@_jit
def rebuild(S):
    """All particles synchronised at t = 0: neighbourhoods, lists, cells and the event heap."""
    n = S.x.shape[0]
    S.fstate[FS_T] = 0.0
    S.istate[IS_HSIZE] = 0
    S.istate[IS_STATUS] = ST_COUNT
    for c in range(S.head.shape[0]):
        S.head[c] = -1
    use_grid = _use_grid(S)
    for i in range(n):
        S.tloc[i] = 0.0
        S.cellof[i] = -1
        if _new_neighbourhood(S, i, 0.0) == 0:
            return
        if use_grid:
            _cell_insert(S, i)
    cap = S.nb_j.shape[1]
    for i in range(n):
        cnt = _search(S, i)
        if S.istate[IS_STATUS] != ST_COUNT:
            return
        if cnt > cap:
            S.istate[IS_STATUS] = ST_NB_OVERFLOW
            return
        for k in range(cnt):
            S.nb_j[i, k] = S.scratch_j[k]
            S.nb_lam[i, k] = -1.0
            for c_ in range(S.x.shape[1]):
                S.nb_img[i, k, c_] = S.scratch_n[k, c_]
        S.nb_n[i] = cnt
    for i in range(n):
        S.ttrans[i] = _transfer_time(S.x, S.v, S.tloc, S.nc, S.nrho, S.rb, S.fpar[FP_G], i,
                                     0.0)
    for i in range(n):
        S.cnt[i] += 1
        S.ev_t[i] = np.inf
        S.hp[i] = i
        S.hpos[i] = i
    for i in range(n):
        predict(S, i, -1, 0.0)


# ------------------------------------------------------------------ collisions


@_jit_inline
def _cross3_into(out, r, n):
    """out = r × n (3D), without allocation."""
    out[0] = r[1] * n[2] - r[2] * n[1]
    out[1] = r[2] * n[0] - r[0] * n[2]
    out[2] = r[0] * n[1] - r[1] * n[0]


@_jit
def _contact_geometry(x, v, q, w, tloc, a, g, i, j, shift, t, fb):
    """Normal, contact point and centres of a colliding pair into ``fb``; returns h.

    The quantities of ``pair_eval`` without allocation: λ from ``_pair_scalars`` (the
    same PW iteration), then n = Y⁻¹ r, n̂ = n/|n| and r_C = r_i + (1 − λ) X_i⁻¹ n.
    """
    d = x.shape[1]
    zeta, zdot, h, lam, vn, fdot, _, _, _ = _pair_scalars(x, v, q, w, tloc, a, g, i, j, shift, t,
                                                          -1.0)
    dti = t - tloc[i]
    dtj = t - tloc[j]
    for m in range(d):
        fb[BUF_XI + m] = x[i, m] + v[i, m] * dti
        fb[BUF_XJ + m] = x[j, m] + v[j, m] * dtj + shift[m]
    r0, r1, r2, A, B = _pair_frames(x, v, q, w, tloc, a, g, i, j, shift, t)
    # in 2D the third row/column is the identity, so the 3×3 algebra is the 2×2 one
    G = _inv3(*_lin3(lam, A, B))
    n0, n1, n2 = _mv3(G, r0, r1, r2)
    nn = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    pa0, pa1, pa2 = _mv3(A, n0, n1, n2)
    fb[BUF_N] = n0 / nn
    fb[BUF_N + 1] = n1 / nn
    fb[BUF_RC] = fb[BUF_XI] + (1.0 - lam) * pa0
    fb[BUF_RC + 1] = fb[BUF_XI + 1] + (1.0 - lam) * pa1
    if d == 3:
        fb[BUF_N + 2] = n2 / nn
        fb[BUF_RC + 2] = fb[BUF_XI + 2] + (1.0 - lam) * pa2
    return h


@_jit_inline
def collide(S, i, j, img, t):
    """Process the collision of i with image ``img`` of j at time t; re-predict both."""
    d = S.x.shape[1]
    advance(S, i, t)
    advance(S, j, t)
    g = S.fpar[FP_G]
    scale = 1.0 + g * t
    gs = g / scale
    fb = S.fbuf
    shift = fb[BUF_SHIFT:BUF_SHIFT + d]
    _shift_into(shift, S.box, S.periodic, img)
    r = fb[BUF_R:BUF_R + d]
    nhat = fb[BUF_N:BUF_N + d]
    rho_i = fb[BUF_RHOI:BUF_RHOI + d]
    rho_j = fb[BUF_RHOJ:BUF_RHOJ + d]
    touching = True
    if S.sph[i] == 1 and S.sph[j] == 1:
        for m in range(d):
            r[m] = S.x[j, m] + shift[m] - S.x[i, m]
        rr = _norm(r)
        for m in range(d):
            nhat[m] = r[m] / rr
            rho_i[m] = S.a[i, 0] * scale * nhat[m]
            rho_j[m] = -S.a[j, 0] * scale * nhat[m]
    else:
        h = _contact_geometry(S.x, S.v, S.q, S.w, S.tloc, S.a, g, i, j, shift, t, fb)
        for m in range(d):
            r[m] = fb[BUF_XJ + m] - fb[BUF_XI + m]
            rho_i[m] = fb[BUF_RC + m] - fb[BUF_XI + m]
            rho_j[m] = fb[BUF_RC + m] - fb[BUF_XJ + m]
        # a "check" event from an unconverged search, or a grazing miss
        if h > 1e3 * S.fpar[FP_TOL] * min(S.rb[i], S.rb[j]):
            touching = False
    if touching:
        # normal relative velocity of the contact points: n·(v_j + ω_j × ρ_j − v_i − ω_i × ρ_i)
        wrel = 0.0
        for m in range(d):
            wrel += nhat[m] * (S.v[j, m] - S.v[i, m])
        if d == 2:
            wrel += S.w[j, 0] * (rho_j[0] * nhat[1] - rho_j[1] * nhat[0])
            wrel -= S.w[i, 0] * (rho_i[0] * nhat[1] - rho_i[1] * nhat[0])
        else:
            ci = fb[BUF_CI:BUF_CI + 3]
            cj = fb[BUF_CJ:BUF_CJ + 3]
            _cross3_into(ci, rho_i, nhat)
            _cross3_into(cj, rho_j, nhat)
            # n·(ω × ρ) = ω·(ρ × n)
            wrel += S.w[j, 0] * cj[0] + S.w[j, 1] * cj[1] + S.w[j, 2] * cj[2]
            wrel -= S.w[i, 0] * ci[0] + S.w[i, 1] * ci[1] + S.w[i, 2] * ci[2]
        grow = gs * _dot(nhat, r)
        if wrel - grow < 0.0:
            sc2 = scale * scale
            if d == 2:
                ci0 = rho_i[0] * nhat[1] - rho_i[1] * nhat[0]
                cj0 = rho_j[0] * nhat[1] - rho_j[1] * nhat[0]
                cci = ci0 * ci0
                ccj = cj0 * cj0
            else:
                cci = _dot(ci, ci)
                ccj = _dot(cj, cj)
            kinv = (S.inv_m[i] + S.inv_m[j] + S.inv_I[i] / sc2 * cci + S.inv_I[j] / sc2 * ccj)
            if kinv > 0.0:
                dw = 2.0 * (grow - wrel)
                J = dw / kinv
                for m in range(d):
                    S.v[j, m] += S.inv_m[j] * J * nhat[m]
                    S.v[i, m] -= S.inv_m[i] * J * nhat[m]
                if d == 2:
                    S.w[j, 0] += S.inv_I[j] / sc2 * J * cj0
                    S.w[i, 0] -= S.inv_I[i] / sc2 * J * ci0
                else:
                    for m in range(3):
                        S.w[j, m] += S.inv_I[j] / sc2 * J * cj[m]
                        S.w[i, m] -= S.inv_I[i] / sc2 * J * ci[m]
                S.fstate[FS_VIRIAL] += J * _dot(nhat, r)
                S.fstate[FS_IMPULSE] += J
                S.istate[IS_NCOLL] += 1
                if S.istate[IS_LOG_ON] == 1:
                    k = S.istate[IS_NLOG]
                    if k < S.log_i.shape[0]:
                        S.log_i[k, 0] = i
                        S.log_i[k, 1] = j
                        S.log_f[k, 0] = J
                        for m in range(d):
                            S.log_f[k, 1 + m] = r[m]
                        S.istate[IS_NLOG] = k + 1
                    if k + 1 >= S.log_i.shape[0]:
                        S.istate[IS_STATUS] = ST_LOG_FULL
        else:
            touching = False
    if not touching:
        S.istate[IS_NCHECK] += 1
    S.cnt[i] += 1
    S.cnt[j] += 1
    predict(S, i, j if i != j else -2, t)
    if j != i:
        predict(S, j, -2, t)


# ------------------------------------------------------------------ main loop


@_jit_nonrt
def run(S, max_coll):
    """Process events until ``max_coll`` collisions, t_stop, or a stop condition."""
    d = S.x.shape[1]
    img = S.ibuf[4:4 + d]
    S.istate[IS_STATUS] = ST_COUNT
    tstop = S.fpar[FP_TSTOP]
    max_events = S.fpar[FP_MAX_EVENTS]
    n_events = 0
    while True:
        n_events += 1
        if n_events > max_events:
            S.istate[IS_STATUS] = ST_EVENTS
            return
        if S.istate[IS_NCOLL] >= max_coll:
            S.istate[IS_STATUS] = ST_COUNT
            return
        i = S.hp[0]
        t = S.ev_t[i]
        if t == np.inf:
            S.istate[IS_STATUS] = ST_EMPTY
            return
        if t > tstop:
            S.istate[IS_STATUS] = ST_TIME
            return
        S.istate[IS_NPOP] += 1
        S.fstate[FS_T] = t
        typ = S.ev_typ[i]
        j = S.ev_j[i]
        if typ == EV_TRANSFER:
            transfer(S, i, t)
        elif typ == EV_RECHECK:
            S.istate[IS_NRECHECK] += 1
            predict(S, i, -1, t)
        elif S.ev_cj[i] != S.cnt[j]:
            # the partner moved differently since: i's own state is unchanged
            S.istate[IS_NSTALE] += 1
            predict(S, i, -1, t)
        else:
            for m in range(d):
                img[m] = S.ev_img[i, m]
            collide(S, i, j, img, t)
        if S.istate[IS_STATUS] != ST_COUNT:
            return
