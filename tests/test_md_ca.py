"""The ellipse/ellipsoid collision search of the MD against brute force.

The conservative advancement (``_kernels._ellipsoid_time``) steps on a lower bound of
the projection gap f(u, t) = u·r − h_i(u) − h_j(−u) along the PW normal u (h_k the
support functions).  Here the bound and the search are checked against references
that share none of the kernel's code: shape matrices from scipy's rotations and expm,
ζ from ``geometry.pw.pw_contact`` (tested in test_pw.py), support functions
√(uᵀ P u) written out, a dense scan of ζ(t) for the first root, and the distance a
particle must be translated to touch the other (bisection on ``pw_contact``), an upper
bound of the Euclidean distance that no separating-axis bound may exceed.
"""

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.spatial.transform import Rotation

from jamcert.geometry.pw import pw_contact, pw_contact_batch
from jamcert.md import _kernels as K
from jamcert.tolerances import MD_CONTACT_TOL

#: The second-order bound may be undercut by rounding of h and ḟ only (~1e-15 of the
#: gap scale); the pairs here have gaps and times of order 1.
BOUND_ATOL = 1e-12

#: Points of the dense ζ(t) scan over [0, T_END]; the first root found by the kernel
#: must lie within one scan interval of the scan's first sign change.
N_SCAN = 4000
T_END = 1.5

#: Bisection steps of the translation distance; its upper end always overlaps, so fewer
#: steps only loosen the upper bound (2⁻⁴⁰ |r| ≈ 1e-12 |r| here).
N_BISECT = 40

#: Two first roots of the same pair found by searches started at different times agree
#: to the location accuracy of the root (gap MD_CONTACT_TOL R at closing speeds ~1).
ROOT_T_TOL = 1e-6

#: |ζ| at a root the kernel reports: it locates contact to a gap of MD_CONTACT_TOL R
#: (ζ ≈ 2 h / (r·n)); 1e-9 leaves room for the Illinois bracket's last step.
ROOT_ZETA_TOL = 1e-9


def _skew(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def random_pair(rng, dim, ratio):
    """Kernel arrays of two ellipses/ellipsoids near contact, closing on average."""
    one = np.array([ratio, 1.0]) if dim == 2 else np.array([ratio, np.sqrt(ratio), 1.0])
    a = np.stack([one * rng.uniform(0.8, 1.4), one * rng.uniform(0.8, 1.4)])
    rb = a.max(axis=1)
    dirn = rng.normal(size=dim)
    dirn /= np.linalg.norm(dirn)
    x = np.stack([np.zeros(dim), dirn * (rb.sum() * rng.uniform(0.7, 1.1))])
    v = rng.normal(size=(2, dim))
    v[1] -= dirn * rng.uniform(0.0, 2.0)  # bias towards approach
    if dim == 2:
        q = rng.uniform(-np.pi, np.pi, size=(2, 1))
        w = rng.normal(size=(2, 1)) * 2.0
    else:
        q = Rotation.random(2, random_state=rng.integers(2**31)).as_quat()[:, [3, 0, 1, 2]]
        w = rng.normal(size=(2, 3)) * 2.0
    g = rng.choice([0.0, 1e-3, 0.05])
    return x, v, q, w, a, rb, g


def lab_state(x, v, q, w, a, g, k, t):
    """Centre and shape matrix P = R diag((1 + g t)² a²) Rᵀ of particle k at time t."""
    dim = x.shape[1]
    if dim == 2:
        th = q[k, 0] + w[k, 0] * t
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    else:
        R0 = Rotation.from_quat(q[k, [1, 2, 3, 0]]).as_matrix()
        R = sla.expm(_skew(w[k]) * t) @ R0
    return x[k] + v[k] * t, R @ np.diag(((1.0 + g * t) * a[k]) ** 2) @ R.T


def lab_states(x, v, q, w, a, g, k, ts):
    """``lab_state`` at many times at once (scipy's rotation vectors for the rotation)."""
    dim = x.shape[1]
    if dim == 2:
        th = q[k, 0] + w[k, 0] * ts
        c, s = np.cos(th), np.sin(th)
        R = np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)
    else:
        R0 = Rotation.from_quat(q[k, [1, 2, 3, 0]])
        R = (Rotation.from_rotvec(ts[:, None] * w[k][None, :]) * R0).as_matrix()
    D = ((1.0 + g * ts)[:, None] * a[k][None, :]) ** 2
    return x[k] + v[k] * ts[:, None], np.einsum("tij,tj,tkj->tik", R, D, R)


def zetas(state, ts):
    x, v, q, w, a, g = state
    ci, Pi = lab_states(x, v, q, w, a, g, 0, ts)
    cj, Pj = lab_states(x, v, q, w, a, g, 1, ts)
    return pw_contact_batch(ci, Pi, cj, Pj)[0]


def zeta_at(state, t):
    x, v, q, w, a, g = state
    ci, Pi = lab_state(x, v, q, w, a, g, 0, t)
    cj, Pj = lab_state(x, v, q, w, a, g, 1, t)
    z, lam, normal, rC, gap, flag = pw_contact(ci, Pi, cj, Pj, -1.0)
    return z, normal, gap


def proj_gap(state, u, t):
    """f(u, t) = u·(c_j − c_i) − h_i(u) − h_j(−u), support functions h = √(uᵀ P u)."""
    x, v, q, w, a, g = state
    ci, Pi = lab_state(x, v, q, w, a, g, 0, t)
    cj, Pj = lab_state(x, v, q, w, a, g, 1, t)
    return u @ (cj - ci) - np.sqrt(u @ Pi @ u) - np.sqrt(u @ Pj @ u)


def proj_gaps(state, u, ts):
    """``proj_gap`` at many times at once."""
    x, v, q, w, a, g = state
    ci, Pi = lab_states(x, v, q, w, a, g, 0, ts)
    cj, Pj = lab_states(x, v, q, w, a, g, 1, ts)
    return ((cj - ci) @ u - np.sqrt(np.einsum("i,tij,j->t", u, Pi, u))
            - np.sqrt(np.einsum("i,tij,j->t", u, Pj, u)))


def kernel_args(x, v, q, w, a, rb, g):
    fpar = np.zeros(K.N_FPAR)
    fpar[K.FP_G] = g
    fpar[K.FP_TOL] = MD_CONTACT_TOL
    return (x, v, q, w, np.zeros(2), a, rb, np.zeros(2, dtype=np.int8), fpar,
            np.zeros(K.N_ISTATE, dtype=np.int64))


@pytest.mark.parametrize("dim, ratio", [(2, 2.0), (2, 1.3), (3, 1.5), (3, 2.0)])
def test_projection_gap_rate_and_second_order_bound(dim, ratio):
    """h and ḟ of ``_pair_scalars`` against pw_contact and finite differences of f(u, ·),
    and f(u, t + τ) above h + ḟ τ − M τ²/2 (M of the kernel's docstring) and above the
    first-order h − (W − u·v_rel) τ, on a grid of τ."""
    rng = np.random.default_rng(dim * 10 + int(ratio * 10))
    checked = 0
    for _ in range(80):
        x, v, q, w, a, rb, g = random_pair(rng, dim, ratio)
        state = (x, v, q, w, a, g)
        t = rng.uniform(0.0, 0.3)
        z, u, gap = zeta_at(state, t)
        if z <= 0.0:
            continue
        zeta, zdot, h, lam, vu, fdot, *un = K._pair_scalars(
            x, v, q, w, np.zeros(2), a, g, 0, 1, np.zeros(dim), t, -1.0)
        assert zeta == pytest.approx(z, rel=1e-9, abs=1e-12)
        assert np.allclose(un[:dim], u, atol=1e-9) and (dim == 3 or un[2] == 0.0)
        assert h == pytest.approx(proj_gap(state, u, t), rel=1e-9, abs=1e-12)
        assert vu == pytest.approx(u @ (v[1] - v[0]), rel=1e-9, abs=1e-12)
        dlt = 1e-6
        fd = (proj_gap(state, u, t + dlt) - proj_gap(state, u, t - dlt)) / (2 * dlt)
        assert fdot == pytest.approx(fd, rel=1e-6, abs=1e-7)
        wn = np.linalg.norm(w, axis=1)
        amin = a.min(axis=1)
        taus = np.linspace(0.0, 1.0, 201)[1:]
        scale_end = 1.0 + g * (t + taus[-1])
        spread = rb - amin
        W = scale_end * (wn @ spread) + g * rb.sum()
        M = np.sum(2 * g * wn * spread + scale_end * wn**2 * spread * (2 * rb + amin) / amin)
        f = proj_gaps(state, u, t + taus)
        assert np.all(f >= h + fdot * taus - 0.5 * M * taus**2 - BOUND_ATOL)
        assert np.all(f >= h - (W - vu) * taus - BOUND_ATOL)
        checked += 1
    assert checked >= 20


def unit_of(u):
    return u / np.linalg.norm(u)


def unit(rng, dim):
    return unit_of(rng.normal(size=dim))


def translation_gap(state, t, e):
    """Smallest s ≥ 0 at which j moved by −s e touches i, by bisection on pw_contact; an
    upper bound of the Euclidean distance (moving by less than it keeps the pair apart).
    None when the line of j's centre does not pass within the inscribed spheres' reach
    of i's (the overlapping s then need not include s* = r·e, where the bisection ends).
    """
    x, v, q, w, a, g = state
    ci, Pi = lab_state(x, v, q, w, a, g, 0, t)
    cj, Pj = lab_state(x, v, q, w, a, g, 1, t)
    r = cj - ci
    hi = r @ e
    if hi <= 0.0 or np.linalg.norm(r - hi * e) >= (1.0 + g * t) * a.min(axis=1).sum():
        return None
    lo = 0.0
    for _ in range(N_BISECT):
        mid = 0.5 * (lo + hi)
        if pw_contact(ci, Pi, cj - mid * e, Pj, -1.0)[0] > 0.0:
            lo = mid
        else:
            hi = mid
    return hi


def fixed_gap(state, t, u):
    x, v, q, w, a, g = state
    u3 = np.zeros(3)
    u3[:len(u)] = u
    return K._fixed_gap(x, v, q, w, np.zeros(2), a, g, 0, 1, np.zeros(len(u)), t, *u3)


@pytest.mark.parametrize("dim, ratio", [(2, 2.0), (2, 1.3), (3, 1.5)])
def test_fixed_direction_gap_is_a_lower_bound(dim, ratio):
    """``_fixed_gap`` along a stale PW normal (from an earlier time) or any unit vector:
    f is the written-out projection gap, its ḟ the finite difference, and f never exceeds
    the distance j must be translated (along the current normal, the centre line or a
    perturbed normal) to touch i; along the current normal it is the PW gap h."""
    rng = np.random.default_rng(200 + dim * 10 + int(ratio * 10))
    checked = tight = 0
    for _ in range(30):
        x, v, q, w, a, rb, g = random_pair(rng, dim, ratio)
        state = (x, v, q, w, a, g)
        t = rng.uniform(0.1, 0.3)
        z, n_now, gap = zeta_at(state, t)
        if z <= 0.0:
            continue
        n_old = zeta_at(state, t - rng.uniform(0.01, 0.1))[1]
        r = lab_state(x, v, q, w, a, g, 1, t)[0] - lab_state(x, v, q, w, a, g, 0, t)[0]
        dirs = [n_now, r / np.linalg.norm(r)]
        dirs += [unit_of(n_now + 0.05 * unit(rng, dim)) for _ in range(3)]
        s_up = [s for s in (translation_gap(state, t, e) for e in dirs) if s is not None]
        assert s_up  # the normal's line passes through i's inscribed sphere near contact
        for u in (n_now, n_old, unit(rng, dim), -unit(rng, dim)):
            f, vu, fdot = fixed_gap(state, t, u)
            assert f == pytest.approx(proj_gap(state, u, t), rel=1e-9, abs=1e-12)
            assert vu == pytest.approx(u @ (v[1] - v[0]), rel=1e-9, abs=1e-12)
            dlt = 1e-6
            fd = (proj_gap(state, u, t + dlt) - proj_gap(state, u, t - dlt)) / (2 * dlt)
            assert fdot == pytest.approx(fd, rel=1e-6, abs=1e-7)
            assert f <= min(s_up) + BOUND_ATOL, (f, s_up)
        f_now = fixed_gap(state, t, n_now)[0]
        assert f_now == pytest.approx(gap, rel=1e-9, abs=1e-12)
        tight += f_now > 0.5 * min(s_up)  # the bound is not vacuous near contact
        checked += 1
    assert checked >= 10 and tight >= checked // 2, (checked, tight)


def _first_roots(dim, ratio, seed, stored=None, trials=60):
    """Check ``_ellipsoid_time`` against a dense scan of ζ on random pairs; ``stored``
    (rng, state) → unit vector gives the pair's stored direction (λ set to 0.5), which
    the search tries first.  Returns (hits, misses, searches ended by that direction)."""
    rng = np.random.default_rng(seed)
    tgrid = np.linspace(0.0, T_END, N_SCAN + 1)
    step = tgrid[1]
    hits = misses = skips = 0
    for _ in range(trials):
        x, v, q, w, a, rb, g = random_pair(rng, dim, ratio)
        state = (x, v, q, w, a, g)
        if zeta_at(state, 0.0)[0] <= 0.0:
            continue
        args = kernel_args(x, v, q, w, a, rb, g)
        lamc, uc = np.full((2, 1), -1.0), np.zeros((2, 1, 3))
        if stored is not None:
            lamc[0, 0] = 0.5
            uc[0, 0, :dim] = stored(rng, state)
            args[-2][K.FP_DIR_BOUND] = 1.0
        tk = K._ellipsoid_time(*args, 0, 1, np.zeros(dim), 0.0, T_END, lamc, uc, 0)
        assert args[-1][K.IS_MAXITER] == 0
        skips += args[-1][K.IS_NDIR_SKIP]
        if stored is not None:
            # the same search from the PW normal alone finds the same root
            args0 = kernel_args(x, v, q, w, a, rb, g)
            t0 = K._ellipsoid_time(*args0, 0, 1, np.zeros(dim), 0.0, T_END,
                                   np.full((2, 1), -1.0), np.zeros((2, 1, 3)), 0)
            assert np.isfinite(tk) == np.isfinite(t0)
            if np.isfinite(tk):
                assert tk == pytest.approx(t0, abs=ROOT_T_TOL)
        zs = zetas(state, tgrid)
        neg = np.flatnonzero(zs < 0.0)
        if neg.size == 0:
            # no contact on the scan: the kernel may only report a grazing one
            if np.isfinite(tk):
                assert abs(zeta_at(state, tk)[0]) < ROOT_ZETA_TOL
            misses += 1
            continue
        t_scan = tgrid[neg[0]]
        assert tk <= t_scan, (tk, t_scan)
        # not earlier than the scan either, unless the kernel found a real (grazing) root
        if tk < t_scan - step:
            assert abs(zeta_at(state, tk)[0]) < ROOT_ZETA_TOL
        assert zeta_at(state, tk)[0] > -ROOT_ZETA_TOL
        hits += 1
    return hits, misses, skips


@pytest.mark.parametrize("dim, ratio", [(2, 2.0), (2, 1.2), (3, 1.5), (3, 1.22)])
def test_first_root_matches_dense_scan(dim, ratio):
    """The first contact time of ``_ellipsoid_time`` is the first sign change of ζ(t) on a
    dense scan (never later), and no contact is reported when the scan finds none."""
    hits, misses, _ = _first_roots(dim, ratio, 100 + dim * 10 + int(ratio * 10))
    assert hits >= 10 and misses >= 3, (hits, misses)


def _stale_normal(rng, state):
    return zeta_at(state, -rng.uniform(0.0, 0.2))[1]


def _random_direction(rng, state):
    return unit(rng, state[0].shape[1])


@pytest.mark.parametrize("dim, ratio", [(2, 2.0), (3, 1.5)])
@pytest.mark.parametrize("stored", [_stale_normal, _random_direction])
def test_first_root_with_a_stored_direction(dim, ratio, stored):
    """A search that starts from a stored direction (a stale normal, or any unit vector)
    still finds the first root of the dense scan, the same one as the PW search alone."""
    hits, misses, _ = _first_roots(dim, ratio, 300 + dim * 10 + int(ratio * 10), stored, 40)
    assert hits >= 8 and misses >= 2, (hits, misses)
