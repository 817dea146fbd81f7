"""The ellipse/ellipsoid collision search of the MD against brute force.

The conservative advancement (``_kernels._ellipsoid_time``) steps on a lower bound of
the projection gap f(u, t) = u·r − h_i(u) − h_j(−u) along the PW normal u (h_k the
support functions).  Here the bound and the search are checked against references
that share none of the kernel's code: shape matrices from scipy's rotations and expm,
ζ from ``geometry.pw.pw_contact`` (tested in test_pw.py), support functions
√(uᵀ P u) written out, and a dense scan of ζ(t) for the first root.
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
        zeta, zdot, h, lam, vu, fdot = K._pair_scalars(
            x, v, q, w, np.zeros(2), a, g, 0, 1, np.zeros(dim), t, -1.0)
        assert zeta == pytest.approx(z, rel=1e-9, abs=1e-12)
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


@pytest.mark.parametrize("dim, ratio", [(2, 2.0), (2, 1.2), (3, 1.5), (3, 1.22)])
def test_first_root_matches_dense_scan(dim, ratio):
    """The first contact time of ``_ellipsoid_time`` is the first sign change of ζ(t) on a
    dense scan (never later), and no contact is reported when the scan finds none."""
    rng = np.random.default_rng(100 + dim * 10 + int(ratio * 10))
    tgrid = np.linspace(0.0, T_END, N_SCAN + 1)
    step = tgrid[1]
    hits = misses = 0
    for _ in range(60):
        x, v, q, w, a, rb, g = random_pair(rng, dim, ratio)
        state = (x, v, q, w, a, g)
        if zeta_at(state, 0.0)[0] <= 0.0:
            continue
        args = kernel_args(x, v, q, w, a, rb, g)
        tk = K._ellipsoid_time(*args, 0, 1, np.zeros(dim), 0.0, T_END, np.full((2, 1), -1.0), 0)
        assert args[-1][K.IS_MAXITER] == 0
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
    assert hits >= 10 and misses >= 3, (hits, misses)
