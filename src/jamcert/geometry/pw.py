"""Perram–Wertheim (PW) contact function and its exact derivatives (numba kernels).

Notation (Eq. 25–27 of Donev et al. 2007, with r = r_B − r_A):

    P_A = X_A⁻¹ = R_A diag(a²) R_Aᵀ,  Y(λ) = λ P_B + (1 − λ) P_A,  G = Y⁻¹,
    F(λ) = λ(1 − λ) rᵀ G r − 1,       ζ = μ² − 1 = max_{0≤λ≤1} F(λ),
    n = G r (unnormalised normal, pointing from A to B),
    r_C = r_A + (1 − λ) P_A n = r_B − λ P_B n.

F is concave in λ with F'(0) > 0 > F'(1) (for r ≠ 0), so the maximiser λ* is the
unique root of F' in (0, 1); it is found by Newton's method safeguarded by bisection.

Derivatives (derived here; the paper's Section VI.A is kept as a cross-check in the
tests).  The pair's local coordinates are x = [r_A, φ_A, r_B, φ_B] with rotations in
the exponential chart P(φ) = E P Eᵀ, E = exp([φ]×).  With generators L_i (L = [[0, −1],
[1, 0]] in 2D, L_i = [e_i]× in 3D):

    ∂P/∂φ_i = L_i P − P L_i,
    ∂²P/∂φ_i∂φ_j = ½(L_iL_j + L_jL_i)P + ½P(L_iL_j + L_jL_i) − L_i P L_j − L_j P L_i.

By the envelope theorem ∇ζ = F_x at λ*, and by implicit differentiation of F_λ = 0,
∇²ζ = F_xx − F_xλ F_λxᵀ / F_λλ.  With s = λ(1 − λ), s' = 1 − 2λ, Y_λ = P_B − P_A,
r_x = ∂r/∂x, Y_x = ∂Y/∂x and w_x = r_x − Y_x n:

    F_x   = s (2 r_xᵀ n − nᵀ Y_x n)
    F_xy  = s (2 w_xᵀ G w_y − nᵀ Y_xy n)
    F_λx  = s' (2 r_xᵀ n − nᵀ Y_x n) − s (2 w_xᵀ G Y_λ n + nᵀ Y_xλ n)
    F_λλ  = −2 rᵀ G r − 2 s' nᵀ Y_λ n + 2 s nᵀ Y_λ G Y_λ n   (< 0).

Every kernel here is pure: no exceptions, failures reported through a returned flag;
:func:`raise_for_flags` is the one Python helper, turning flags into exceptions for the
wrappers (``geometry.contacts``, ``rigidity.assembly``).
"""

import numba as nb
import numpy as np

from ..errors import InvalidPackingError

#: Newton iterations after which λ is declared unconverged (flag FLAG_NO_CONVERGENCE).
MAX_NEWTON = 100

FLAG_OK = 0
FLAG_COINCIDENT = 1  # centres coincide: ζ = −1 for every λ, normal undefined
FLAG_NO_CONVERGENCE = 2

_jit = nb.njit(cache=True, nogil=True)


@_jit
def inv_sym(Y):
    """Inverse of a symmetric 2×2 or 3×3 matrix by cofactors (symmetrised in 3D)."""
    d = Y.shape[0]
    G = np.empty((d, d))
    if d == 2:
        det = Y[0, 0] * Y[1, 1] - Y[0, 1] * Y[1, 0]
        G[0, 0] = Y[1, 1] / det
        G[1, 1] = Y[0, 0] / det
        G[0, 1] = -Y[0, 1] / det
        G[1, 0] = -Y[1, 0] / det
        return G
    c00 = Y[1, 1] * Y[2, 2] - Y[1, 2] * Y[2, 1]
    c01 = Y[1, 2] * Y[2, 0] - Y[1, 0] * Y[2, 2]
    c02 = Y[1, 0] * Y[2, 1] - Y[1, 1] * Y[2, 0]
    det = Y[0, 0] * c00 + Y[0, 1] * c01 + Y[0, 2] * c02
    G[0, 0] = c00 / det
    G[1, 0] = c01 / det
    G[2, 0] = c02 / det
    G[0, 1] = (Y[0, 2] * Y[2, 1] - Y[0, 1] * Y[2, 2]) / det
    G[1, 1] = (Y[0, 0] * Y[2, 2] - Y[0, 2] * Y[2, 0]) / det
    G[2, 1] = (Y[0, 1] * Y[2, 0] - Y[0, 0] * Y[2, 1]) / det
    G[0, 2] = (Y[0, 1] * Y[1, 2] - Y[0, 2] * Y[1, 1]) / det
    G[1, 2] = (Y[0, 2] * Y[1, 0] - Y[0, 0] * Y[1, 2]) / det
    G[2, 2] = (Y[0, 0] * Y[1, 1] - Y[0, 1] * Y[1, 0]) / det
    # symmetrise: Y is symmetric, so is its inverse
    for i in range(3):
        for j in range(i + 1, 3):
            v = 0.5 * (G[i, j] + G[j, i])
            G[i, j] = v
            G[j, i] = v
    return G


@_jit
def _quad(u, M, v):
    d = u.shape[0]
    acc = 0.0
    for i in range(d):
        t = 0.0
        for j in range(d):
            t += M[i, j] * v[j]
        acc += u[i] * t
    return acc


@_jit
def matvec(M, v):
    """M v for a small dense matrix (a fresh array)."""
    d = v.shape[0]
    out = np.zeros(d)
    for i in range(d):
        for j in range(d):
            out[i] += M[i, j] * v[j]
    return out


@_jit
def f_lambda_derivatives(lam, rGr, nYn, nYGYn):
    """F'(λ) and F''(λ) of the PW contact function from its three quadratic forms.

    With s = λ(1 − λ), s' = 1 − 2λ, n = G r and Y_λ = P_B − P_A (module docstring;
    F of Eq. 26 of Donev et al. 2007):

        F'(λ)  = s' rᵀGr − s nᵀY_λn,
        F''(λ) = −2 rᵀGr − 2 s' nᵀY_λn + 2 s nᵀY_λGY_λn.

    The one float copy of the formula: :func:`pw_lambda`, :func:`pw_derivatives` and the
    MD kernels' allocation-free iterations compute the forms their own way and call this.
    (``verify.pw_interval`` keeps an interval copy: outward-rounded arithmetic.)

    Parameters
    ----------
    lam : float
    rGr, nYn, nYGYn : float
        rᵀGr, nᵀY_λn and nᵀY_λGY_λn at λ.

    Returns
    -------
    F1, F2 : float
    """
    s = lam * (1.0 - lam)
    sp = 1.0 - 2.0 * lam
    F1 = sp * rGr - s * nYn
    F2 = -2.0 * rGr - 2.0 * sp * nYn + 2.0 * s * nYGYn
    return F1, F2


@_jit
def _f_derivs(lam, r, PA, PB):
    """F'(λ), F''(λ) at fixed geometry."""
    d = r.shape[0]
    Y = lam * PB + (1.0 - lam) * PA
    G = inv_sym(Y)
    n = matvec(G, r)
    YL = PB - PA
    rGr = 0.0
    for i in range(d):
        rGr += r[i] * n[i]
    m = matvec(YL, n)
    nYn = 0.0
    for i in range(d):
        nYn += n[i] * m[i]
    return f_lambda_derivatives(lam, rGr, nYn, _quad(m, G, m))


@_jit
def safeguarded_newton_step(lam, lo, hi, F1, F2):
    """One step of the bracketed Newton iteration on F'(λ) = 0 (F concave).

    Returns ``(lam_new, lo, hi, done)``: the bracket [lo, hi] is updated by the sign of
    F1 = F'(λ); the Newton step −F1/F2 is taken inside the bracket, else bisection;
    ``done`` when λ has converged to ~2 ulp.  Shared by :func:`pw_lambda` and the MD
    collision search's allocation-free evaluations.
    """
    eps2 = 2.0 * 2.220446049250313e-16
    if F1 > 0.0:
        lo = lam
    elif F1 < 0.0:
        hi = lam
    else:
        return lam, lo, hi, True
    step = -F1 / F2 if F2 < 0.0 else 0.0
    # Converged: test the Newton step before the bracket.  Otherwise a sub-ulp step
    # rounds to new == lam == hi (or lo), fails `lo < new < hi`, and a needless
    # bisection throws λ back to the bracket midpoint (~40 extra iterations).
    if F2 < 0.0 and abs(step) <= eps2 * max(lam, 1.0 - lam):
        return lam + step, lo, hi, True
    new = lam + step
    if not (lo < new < hi) or F2 >= 0.0:
        new = 0.5 * (lo + hi)
    if abs(new - lam) <= eps2 * max(new, 1.0 - new):
        return new, lo, hi, True
    if hi - lo <= eps2 * max(lo, 1.0 - hi):
        return 0.5 * (lo + hi), lo, hi, True
    return new, lo, hi, False


@_jit
def pw_lambda(r, PA, PB, lam0):
    """Maximiser λ* of F on [0, 1] by bracketed (safeguarded) Newton iteration.

    Parameters
    ----------
    r : (d,) float array
        r_B − r_A.
    PA, PB : (d, d) float arrays
        X_A⁻¹ and X_B⁻¹.
    lam0 : float
        Starting guess in (0, 1); pass a value outside (0, 1) for the built-in guess
        (exact for spheres).

    Returns
    -------
    lam : float
    flag : int
        FLAG_OK, FLAG_COINCIDENT or FLAG_NO_CONVERGENCE.
    """
    d = r.shape[0]
    rr = 0.0
    for i in range(d):
        rr += r[i] * r[i]
    if rr == 0.0:
        return 0.5, FLAG_COINCIDENT
    if not (0.0 < lam0 < 1.0):
        sa = np.sqrt(_quad(r, PA, r) / rr)
        sb = np.sqrt(_quad(r, PB, r) / rr)
        lam0 = sa / (sa + sb)
    lo, hi = 0.0, 1.0
    lam = lam0
    for _ in range(MAX_NEWTON):
        F1, F2 = _f_derivs(lam, r, PA, PB)
        lam, lo, hi, done = safeguarded_newton_step(lam, lo, hi, F1, F2)
        if done:
            return lam, FLAG_OK
    return lam, FLAG_NO_CONVERGENCE


@_jit
def pw_contact(rA, PA, rB, PB, lam0):
    """PW contact function of one pair.

    Returns
    -------
    zeta : float
        ζ = μ² − 1 (> 0 apart, 0 touching, < 0 overlapping).
    lam : float
    normal : (d,) float array
        Unit common normal, from A towards B.
    rC : (d,) float array
        Contact point r_A + (1 − λ) P_A n (of the particles scaled by μ).
    gap : float
        Euclidean gap estimate h ≈ (r·n̂)(1 − 1/μ) (exact for spheres; first order in ζ
        otherwise); negative when overlapping.
    flag : int
    """
    d = rA.shape[0]
    r = rB - rA
    lam, flag = pw_lambda(r, PA, PB, lam0)
    normal = np.zeros(d)
    rC = rA.copy()
    if flag == FLAG_COINCIDENT:
        return -1.0, lam, normal, rC, -np.inf, flag
    Y = lam * PB + (1.0 - lam) * PA
    G = inv_sym(Y)
    n = matvec(G, r)
    rGr = 0.0
    nn = 0.0
    for i in range(d):
        rGr += r[i] * n[i]
        nn += n[i] * n[i]
    zeta = lam * (1.0 - lam) * rGr - 1.0
    nrm = np.sqrt(nn)
    pn = matvec(PA, n)
    rn = 0.0
    for i in range(d):
        normal[i] = n[i] / nrm
        rC[i] = rA[i] + (1.0 - lam) * pn[i]
        rn += r[i] * normal[i]
    mu = np.sqrt(max(1.0 + zeta, 0.0))
    gap = rn * (1.0 - 1.0 / mu) if mu > 0.0 else -np.inf
    return zeta, lam, normal, rC, gap, flag


@_jit
def _generators(d):
    if d == 2:
        L = np.zeros((1, 2, 2))
        L[0, 0, 1] = -1.0
        L[0, 1, 0] = 1.0
        return L
    L = np.zeros((3, 3, 3))
    # [e_i]× : L_i v = e_i × v
    L[0, 1, 2] = -1.0
    L[0, 2, 1] = 1.0
    L[1, 0, 2] = 1.0
    L[1, 2, 0] = -1.0
    L[2, 0, 1] = -1.0
    L[2, 1, 0] = 1.0
    return L


@_jit
def _rot_terms(P, n, L):
    """(∂P/∂φ_i) n and nᵀ(∂²P/∂φ_i∂φ_j) n without forming the matrices.

    With a_i = L_i n, b_i = L_i P n (L_i skew): (∂P/∂φ_i) n = b_i − P a_i and
    nᵀ(∂²P/∂φ_i∂φ_j) n = 2 a_iᵀ P a_j − a_i·(L_j P n) − a_j·(L_i P n)  (from the
    second-derivative formula in the module docstring).
    """
    nr = L.shape[0]
    d = n.shape[0]
    p = matvec(P, n)
    a = np.zeros((nr, d))
    b = np.zeros((nr, d))
    for i in range(nr):
        for r in range(d):
            for c in range(d):
                a[i, r] += L[i, r, c] * n[c]
                b[i, r] += L[i, r, c] * p[c]
    v = np.empty((nr, d))
    Pa = np.zeros((nr, d))
    for i in range(nr):
        for r in range(d):
            for c in range(d):
                Pa[i, r] += P[r, c] * a[i, c]
        for r in range(d):
            v[i, r] = b[i, r] - Pa[i, r]
    q2 = np.empty((nr, nr))
    for i in range(nr):
        for j in range(i, nr):
            t = 0.0
            for r in range(d):
                t += 2.0 * a[i, r] * Pa[j, r] - a[i, r] * b[j, r] - a[j, r] * b[i, r]
            q2[i, j] = t
            q2[j, i] = t
    return v, q2


@_jit
def pw_derivatives(rA, PA, rB, PB, lam0):
    """ζ with its exact gradient and Hessian in the pair's local coordinates.

    Parameters
    ----------
    rA, rB : (d,) float arrays
        Centres (rB already shifted to the periodic image in contact).
    PA, PB : (d, d) float arrays
        X⁻¹ of each particle.
    lam0 : float
        Warm start for λ (outside (0, 1) for the default guess).

    Returns
    -------
    zeta : float
    lam : float
    grad : (2 n_local,) float array
        ∂ζ/∂[r_A, φ_A, r_B, φ_B] (n_local = d + n_rot).
    hess : (2 n_local, 2 n_local) float array
        Symmetric Hessian in the same coordinates (exponential chart).
    flag : int
    """
    d = rA.shape[0]
    L = _generators(d)
    nr = L.shape[0]
    nl = d + nr
    nv = 2 * nl
    r = rB - rA
    grad = np.zeros(nv)
    hess = np.zeros((nv, nv))
    lam, flag = pw_lambda(r, PA, PB, lam0)
    if flag == FLAG_COINCIDENT:
        return -1.0, lam, grad, hess, flag
    Y = lam * PB + (1.0 - lam) * PA
    G = inv_sym(Y)
    n = matvec(G, r)
    YL = PB - PA
    m = matvec(YL, n)  # Y_λ n
    Gm = matvec(G, m)  # G Y_λ n
    rGr = 0.0
    nYn = 0.0
    for i in range(d):
        rGr += r[i] * n[i]
        nYn += n[i] * m[i]
    s = lam * (1.0 - lam)
    sp = 1.0 - 2.0 * lam
    _, Fll = f_lambda_derivatives(lam, rGr, nYn, _quad(m, G, m))
    zeta = s * rGr - 1.0

    VA, QA = _rot_terms(PA, n, L)
    VB, QB = _rot_terms(PB, n, L)
    # per-variable quantities: rx·n, nᵀY_x n, w_x, nᵀY_xλ n
    W = np.zeros((nv, d))
    rxn = np.zeros(nv)
    nYxn = np.zeros(nv)
    nYxln = np.zeros(nv)
    for k in range(d):
        # r_A,k: r_x = −e_k ; r_B,k: r_x = +e_k
        W[k, k] = -1.0
        rxn[k] = -n[k]
        W[nl + k, k] = 1.0
        rxn[nl + k] = n[k]
    for i in range(nr):
        va = VA[i]
        vb = VB[i]
        ia = d + i
        ib = nl + d + i
        qa = 0.0
        qb = 0.0
        for k in range(d):
            qa += n[k] * va[k]
            qb += n[k] * vb[k]
            W[ia, k] = -(1.0 - lam) * va[k]
            W[ib, k] = -lam * vb[k]
        nYxn[ia] = (1.0 - lam) * qa
        nYxn[ib] = lam * qb
        nYxln[ia] = -qa
        nYxln[ib] = qb
    Flx = np.zeros(nv)
    for x in range(nv):
        grad[x] = s * (2.0 * rxn[x] - nYxn[x])
        wGm = 0.0
        for k in range(d):
            wGm += W[x, k] * Gm[k]
        Flx[x] = sp * (2.0 * rxn[x] - nYxn[x]) - s * (2.0 * wGm + nYxln[x])
    GW = np.zeros((nv, d))
    for x in range(nv):
        for r in range(d):
            for c in range(d):
                GW[x, r] += G[r, c] * W[x, c]
    for x in range(nv):
        for y in range(x, nv):
            wgw = 0.0
            for r in range(d):
                wgw += W[x, r] * GW[y, r]
            h = 2.0 * s * wgw - Flx[x] * Flx[y] / Fll
            hess[x, y] = h
            hess[y, x] = h
    for i in range(nr):
        for j in range(nr):
            hess[d + i, d + j] -= s * (1.0 - lam) * QA[i, j]
            hess[nl + d + i, nl + d + j] -= s * lam * QB[i, j]
    return zeta, lam, grad, hess, flag


# The batch kernels are serial: parallel=True tripled the cold compile time (the cold
# `jamcert certify` target is ~15 s) for at most a 2x gain on the 2-core machines.
@_jit
def pw_contact_batch(rA, PA, rB, PB):
    """Vectorised :func:`pw_contact` over pairs: arrays ``(M, d)`` and ``(M, d, d)``."""
    m, d = rA.shape
    zeta = np.empty(m)
    lam = np.empty(m)
    normal = np.empty((m, d))
    rC = np.empty((m, d))
    gap = np.empty(m)
    flag = np.empty(m, dtype=np.int64)
    for k in range(m):
        z, lm, nr, rc, g, f = pw_contact(rA[k], PA[k], rB[k], PB[k], -1.0)
        zeta[k] = z
        lam[k] = lm
        normal[k] = nr
        rC[k] = rc
        gap[k] = g
        flag[k] = f
    return zeta, lam, normal, rC, gap, flag


@_jit
def pw_derivatives_batch(rA, PA, rB, PB):
    """Vectorised :func:`pw_derivatives`: ζ (M,), λ (M,), grad (M, 2n_l), hess (M, 2n_l, 2n_l)."""
    m, d = rA.shape
    nl = 3 if d == 2 else 6
    zeta = np.empty(m)
    lam = np.empty(m)
    grad = np.empty((m, 2 * nl))
    hess = np.empty((m, 2 * nl, 2 * nl))
    flag = np.empty(m, dtype=np.int64)
    for k in range(m):
        z, lm, g, h, f = pw_derivatives(rA[k], PA[k], rB[k], PB[k], -1.0)
        zeta[k] = z
        lam[k] = lm
        grad[k] = g
        hess[k] = h
        flag[k] = f
    return zeta, lam, grad, hess, flag


def raise_for_flags(fn, flag, i, j, image):
    """Turn the kernels' per-pair flags into an exception naming the first bad pair.

    Parameters
    ----------
    fn : str
        Name of the calling function (starts the message).
    flag : (M,) int array
        Flags of a batch kernel.
    i, j : (M,) int arrays
        Particle indices of the pairs.
    image : (M, d) int array
        Periodic image of particle j.

    Raises
    ------
    InvalidPackingError
        FLAG_COINCIDENT (coincident centres) or FLAG_NO_CONVERGENCE (λ not found).
    """
    bad = np.flatnonzero(flag == FLAG_COINCIDENT)
    if bad.size:
        k = bad[0]
        raise InvalidPackingError(
            f"{fn}: particles {i[k]} and {j[k]} (image {image[k].tolist()}) have coincident centres"
        )
    bad = np.flatnonzero(flag == FLAG_NO_CONVERGENCE)
    if bad.size:
        k = bad[0]
        raise InvalidPackingError(f"{fn}: PW λ did not converge for pair ({i[k]}, {j[k]})")
