"""Tests of jamcert.opt.sdp: pre-stress stability with several self-stresses (Section V.B)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from jamcert.opt import sdp
from jamcert.opt.sdp import prestress_stability


def random_orthogonal(n, rng):
    q, r = np.linalg.qr(rng.standard_normal((n, n)))
    return q * np.sign(np.diag(r))


def sym(rng, n, scale=1.0):
    x = rng.standard_normal((n, n)) * scale
    return 0.5 * (x + x.T)


def stable_instance(n, nss, m, *, delta=0.5, seed=0):
    """An instance with t* ≥ t(w*) > 0 whose individual G_k are all indefinite.

    The floppy space is split into nss groups of directions (a random
    orthonormal basis U); G_k is +1 on group k and −c on the others, c =
    (1 + 2·delta)/(nss − 1), plus a small random symmetric perturbation, so
    only a combination (w* ∝ e) blocks every direction. S has f* = S w* > 0.
    Returns S, G, w* (with eᵀS w* = M) and t(w*).
    """
    rng = np.random.default_rng(seed)
    U = random_orthogonal(n, rng)
    groups = np.array_split(rng.permutation(n), nss)
    c = (1.0 + 2.0 * delta) / (nss - 1)
    G = []
    for k in range(nss):
        d = np.full(n, -c)
        d[groups[k]] = 1.0
        R = sym(rng, n)
        G.append(U @ np.diag(d) @ U.T + 0.1 * delta * R / np.linalg.norm(R, 2))
    G = np.stack(G)
    S = rng.standard_normal((m, nss))
    w_star = np.ones(nss)
    f_star = 1.0 + rng.random(m)
    S[:, 0] = f_star - S[:, 1:] @ w_star[1:]
    w_star = w_star * m / f_star.sum()
    t_star = -np.linalg.eigvalsh(np.tensordot(w_star, G, 1))[-1]
    assert t_star > 0
    return S, G, w_star, t_star


def unstable_instance(n, nss, m, *, seed=0):
    """Traceless G_k: every combination has trace 0, so λ_max ≥ 0 and t* ≤ 0."""
    rng = np.random.default_rng(seed)
    S = np.abs(rng.standard_normal((m, nss))) + 0.1  # every w ≥ 0 is feasible
    G = np.stack([sym(rng, n) for _ in range(nss)])
    G -= (np.trace(G, axis1=1, axis2=2) / n)[:, None, None] * np.eye(n)[None]
    return S, G


# --------------------------------------------------------------------------
# n_ss = 2 by hand: G_1 = diag(−2, 1), G_2 = diag(1, −2), S = I
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["direct", "cutting_plane"])
def test_combination_needed(method):
    # each G_k has a positive eigenvalue, but w = (1, 1) gives diag(−1, −1):
    # t* = 1 at f = (1, 1) (eᵀf = M = 2)
    rng = np.random.default_rng(1)
    Q = random_orthogonal(2, rng)
    G = [Q @ np.diag([-2.0, 1.0]) @ Q.T, Q @ np.diag([1.0, -2.0]) @ Q.T]
    assert all(np.linalg.eigvalsh(g)[-1] > 0 for g in G)
    res = prestress_stability(np.eye(2), G, method=method)
    assert res.status == "optimal", res.message
    assert res.t == pytest.approx(1.0, abs=1e-6)
    assert res.f == pytest.approx([1.0, 1.0], abs=1e-5)
    assert res.prestress_stable
    assert res.max_eig == pytest.approx(np.linalg.eigvalsh(np.tensordot(res.w, np.stack(G), 1))[-1])


@pytest.mark.parametrize("method", ["direct", "cutting_plane"])
def test_constructed_stable(method):
    S, G, w_star, delta = stable_instance(12, 3, 20, seed=2)
    for g in G:
        ev = np.linalg.eigvalsh(g)
        assert ev[0] < 0 < ev[-1]  # no single self-stress would do
    res = prestress_stability(S, G, method=method)
    assert res.status == "optimal", res.message
    assert res.t >= delta - 1e-6
    assert res.f.min() > 0
    assert res.f.sum() == pytest.approx(S.shape[0])
    assert np.abs(S @ res.w - res.f).max() < 1e-12
    X = np.tensordot(res.w, G, 1)
    assert -np.linalg.eigvalsh(X)[-1] == pytest.approx(res.t, abs=1e-12)
    assert res.prestress_stable


@pytest.mark.parametrize("method", ["direct", "cutting_plane"])
def test_no_combination_works(method):
    S, G = unstable_instance(10, 3, 15, seed=3)
    res = prestress_stability(S, G, method=method)
    assert res.t <= 1e-8
    assert not res.prestress_stable
    assert res.f.min() >= 0
    assert res.max_eig == pytest.approx(np.linalg.eigvalsh(np.tensordot(res.w, G, 1))[-1])


def test_single_self_stress():
    rng = np.random.default_rng(4)
    s = -(1.0 + rng.random(6))  # a proper stress given with the "wrong" sign
    g = -np.diag([1.0, 2.0, 3.0])
    res = prestress_stability(s[:, None], [g])
    assert res.method == "single"
    assert res.f.min() > 0 and res.f.sum() == pytest.approx(6.0)
    w = 6.0 / s.sum()
    assert res.t == pytest.approx(-np.linalg.eigvalsh(w * g)[-1])
    # the sign of w is negative, so w g = positive-definite: not stable
    assert res.t < 0 and not res.prestress_stable
    res2 = prestress_stability(-s[:, None], [g])
    assert res2.t == pytest.approx(6.0 / (-s).sum() * 1.0)
    assert res2.prestress_stable


def test_single_self_stress_not_proper():
    s = np.array([1.0, -1.0, 2.0])
    res = prestress_stability(s[:, None], [np.eye(2)])
    assert res.status == "infeasible"
    assert res.t is None and not res.prestress_stable


def test_no_proper_self_stress():
    # two stresses whose every combination with eᵀf = M has a negative entry
    S = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    res = prestress_stability(S, [np.eye(2), -np.eye(2)])
    assert res.status == "infeasible"


def test_boundary_f_is_repaired_to_strict():
    # The optimum puts zero force on contact 1 (f = (2, 0, …)): the returned f
    # must be strictly positive (mixed with the LP (13) stress), t still > 0.
    S = np.eye(3)
    G = [-np.eye(2), np.diag([3.0, -1.0]), np.diag([-1.0, 3.0])]
    res = prestress_stability(S, G, method="direct")
    assert res.f.min() > 0
    assert res.repaired_theta >= 0
    assert res.t == pytest.approx(3.0, abs=1e-4)
    assert res.prestress_stable


def test_auto_uses_direct_below_threshold():
    S, G, _, _ = stable_instance(8, 2, 10, seed=5)
    res = prestress_stability(S, G)
    assert res.method == "direct"


def test_target_stops_early():
    S, G, _, delta = stable_instance(40, 4, 30, seed=6)
    res = prestress_stability(S, G, method="cutting_plane", target=0.0)
    assert res.t > 0 and res.prestress_stable


def test_validation():
    with pytest.raises(ValueError, match="one G_k per column"):
        prestress_stability(np.eye(3), [np.eye(2)])
    with pytest.raises(ValueError, match="symmetric"):
        prestress_stability(np.eye(2), [np.eye(2), np.array([[0.0, 1.0], [0.0, 0.0]])])
    with pytest.raises(ValueError, match="method"):
        prestress_stability(np.eye(2), [np.eye(2), np.eye(2)], method="bundle")
    with pytest.raises(ValueError, match="solver"):
        prestress_stability(np.eye(2), [np.eye(2), np.eye(2)], solver="mosek")


# --------------------------------------------------------------------------
# cutting plane vs direct
# --------------------------------------------------------------------------


@pytest.mark.parametrize("n,nss,seed", [(30, 4, 7), (40, 3, 8), (30, 6, 9)])
def test_cutting_plane_agrees_with_direct(n, nss, seed):
    S, G, _, _ = stable_instance(n, nss, 2 * n, delta=0.2, seed=seed)
    d = prestress_stability(S, G, method="direct")
    c = prestress_stability(S, G, method="cutting_plane")
    assert d.status == "optimal", d.message
    assert c.status == "optimal", c.message
    norm = np.abs(np.linalg.eigvalsh(np.tensordot(d.w, G, 1))).max()
    assert c.t == pytest.approx(d.t, abs=1e-5 * norm)
    # history: the lower bounds never decrease, the bounds bracket t*
    lows = [h[0] for h in c.history]
    assert all(b >= a for a, b in zip(lows, lows[1:], strict=False))
    assert c.t_upper >= d.t - 1e-5 * norm


@pytest.mark.parametrize("seed", [10, 11])
def test_cutting_plane_agrees_unstable(seed):
    S, G = unstable_instance(30, 4, 40, seed=seed)
    d = prestress_stability(S, G, method="direct")
    c = prestress_stability(S, G, method="cutting_plane")
    norm = np.abs(np.linalg.eigvalsh(np.tensordot(d.w, G, 1))).max()
    assert c.t == pytest.approx(d.t, abs=1e-5 * norm)
    assert d.t < 0 and c.t < 0


@pytest.mark.slow
def test_cutting_plane_agrees_with_direct_n60():
    S, G, _, _ = stable_instance(60, 5, 80, delta=0.1, seed=12)
    d = prestress_stability(S, G, method="direct")
    c = prestress_stability(S, G, method="cutting_plane")
    norm = np.abs(np.linalg.eigvalsh(np.tensordot(d.w, G, 1))).max()
    assert c.t == pytest.approx(d.t, abs=1e-5 * norm)


def test_inaccurate_is_a_warning_not_an_exception():
    S, G, _, _ = stable_instance(30, 3, 40, seed=13)
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = prestress_stability(S, G, method="cutting_plane", max_iter=1)
    if res.status == "inaccurate":
        assert any(issubclass(r.category, RuntimeWarning) for r in rec)
    assert res.t is not None  # a valid (recomputed) t even without convergence
    assert res.t == pytest.approx(-np.linalg.eigvalsh(np.tensordot(res.w, G, 1))[-1])


def test_constants_are_documented():
    # the thresholds the SDP decides with are named in tolerances.py and used by sdp
    from jamcert import tolerances

    for name in ("SDP_DIRECT_MAX_N", "SDP_EIG_RTOL", "SDP_F_NEG_TOL", "SDP_F_STRICT_TOL",
                 "SDP_CP_GAP_RTOL"):
        assert hasattr(sdp, name)
        assert getattr(sdp, name) == getattr(tolerances, name)


def test_auto_falls_back_when_direct_fails(monkeypatch):
    # If the direct SDP returns nothing, method="auto" must still answer (cutting plane).
    S, G, _, t_star = stable_instance(50, 3, 60, seed=14)
    monkeypatch.setattr(sdp, "SDP_DIRECT_MAX_N", 100)  # so that "auto" tries direct first
    real = sdp.solve_sdp
    calls = []

    def flaky(S_, Gp, *, solver, options):
        calls.append(Gp.shape[1])
        if Gp.shape[1] == G.shape[1]:  # the full-size (direct) SDP
            return sdp.SDPSolve(status="error", message="forced", backend_status="solver_error",
                                w=None, t=None)
        return real(S_, Gp, solver=solver, options=options)

    monkeypatch.setattr(sdp, "solve_sdp", flaky)
    res = prestress_stability(S, G, method="auto")
    assert res.method == "cutting_plane"
    assert "fell back" in res.message
    assert res.t >= t_star - 1e-6
    with pytest.warns(RuntimeWarning):
        bad = prestress_stability(S, G, method="direct")
    assert bad.status == "error" and bad.t is None


def test_clarabel_retry_on_solver_error(monkeypatch):
    # The SDP goes through the layer's retry rule: a Clarabel solver error is solved once
    # more with CLARABEL_RETRY (the 10×10 rectangular lattice needs it, docs/lp_sdp.md).
    from jamcert.opt import solve

    S, G, _, _ = stable_instance(8, 2, 10, seed=5)
    real = solve.solve_problem
    seen = []

    def flaky(prob, solver, options, **kw):
        seen.append(dict(options))
        if len(seen) == 1:
            return "solver_error", "forced", solve.solver_stats(solver, None, 0.0)
        return real(prob, solver, options, **kw)

    monkeypatch.setattr(sdp, "solve_problem", flaky)
    res = prestress_stability(S, G, method="direct")
    assert res.status == "optimal", res.message
    assert len(seen) == 2 and seen[1] == {**seen[0], **solve.CLARABEL_RETRY}


def test_dependent_S_columns_rejected():
    S = np.array([[1.0, 2.0], [1.0, 2.0], [1.0, 2.0]])
    with pytest.raises(ValueError, match="linearly dependent"):
        prestress_stability(S, [np.eye(2), np.eye(2)])


@pytest.mark.parametrize("method", ["direct", "cutting_plane"])
def test_scs_agrees_with_clarabel(method):
    S, G, _, _ = stable_instance(30, 4, 60, delta=0.2, seed=7)
    ref = prestress_stability(S, G, method="direct")
    res = prestress_stability(S, G, solver="scs", method=method)
    assert res.t == pytest.approx(ref.t, abs=1e-5)
    assert res.prestress_stable


def test_invariant_under_basis_change_and_contact_relabelling():
    # The SDP depends on span(S) and on the map w ↦ Σ w_k G_k only: replacing
    # S by S T and G by the same combination (G'_j = Σ_k T_kj G_k), and permuting
    # the contacts (rows of S), must leave t* unchanged.
    S, G, _, _ = stable_instance(20, 3, 25, delta=0.3, seed=15)
    rng = np.random.default_rng(16)
    T = rng.standard_normal((3, 3)) + 3 * np.eye(3)
    perm = rng.permutation(S.shape[0])
    S2 = (S @ T)[perm]
    G2 = np.einsum("kj,kab->jab", T, G)
    a = prestress_stability(S, G, method="direct")
    b = prestress_stability(S2, G2, method="direct")
    assert b.t == pytest.approx(a.t, abs=1e-6)
    assert b.f == pytest.approx(a.f[perm], abs=1e-3)


def test_no_floppy_modes():
    S = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    res = prestress_stability(S, [np.zeros((0, 0)), np.zeros((0, 0))])
    assert res.t == np.inf and res.f.min() > 0 and res.f.sum() == pytest.approx(3.0)
    res1 = prestress_stability(-np.ones((3, 1)), [np.zeros((0, 0))])
    assert res1.t == np.inf and res1.f == pytest.approx(np.ones(3))


# --------------------------------------------------------------------------
# The dual Z of the LMI (issue 10, item 3)
# --------------------------------------------------------------------------


@pytest.mark.parametrize("method", ["direct", "cutting_plane"])
def test_dual_bounds_every_proper_stress(method):
    # weak duality, checked on stresses the solver never saw: for every w with S w ≥ 0 and
    # eᵀS w = M, ⟨Σ w_k G_k, Z⟩ ≥ −t* (t* ≤ 0 here, so no stress blocks Z)
    n, nss, m = 12, 3, 8
    S, G = unstable_instance(n, nss, m, seed=4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = prestress_stability(S, G, method=method, block=4, max_subspace=12)
    Z = res.dual
    assert Z is not None
    assert np.trace(Z) == pytest.approx(1.0, abs=1e-12)
    assert np.linalg.eigvalsh(Z)[0] >= -1e-14
    assert np.allclose(Z, Z.T, atol=0.0)
    rng = np.random.default_rng(5)
    for _ in range(50):
        w = rng.random(nss)
        w *= m / (S @ w).sum()
        lhs = float(np.sum(np.tensordot(w, G, 1) * Z))
        assert lhs >= -res.t_upper - 1e-5 * max(1.0, abs(res.t_upper))


def test_rank_one_dual_is_the_flex():
    # every stress opens u (G_k u = c_k u, c_k > 0) and closes its complement: t* < 0,
    # and the dual concentrates on u, which flex_directions returns first, without samples
    rng = np.random.default_rng(7)
    n, nss = 6, 3
    u = rng.standard_normal(n)
    u /= np.linalg.norm(u)
    P = np.outer(u, u)
    G = np.stack([c * P - (np.eye(n) - P) for c in (0.5, 1.0, 2.0)])
    S = np.eye(nss)  # proper stresses are w ≥ 0: each one opens u
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = prestress_stability(S, G, method="direct")
    assert res.t < 0
    X, kinds = sdp.flex_directions(res.dual)
    assert kinds == ["dual_eigvec"]
    assert abs(X[:, 0] @ u) == pytest.approx(1.0, abs=1e-6)
    # and its curvature under each basis stress is c_k
    assert sdp.stress_curvatures(G, X)[:, 0] == pytest.approx([0.5, 1.0, 2.0], abs=1e-5)


def test_flex_directions_samples_a_larger_range_deterministically():
    rng = np.random.default_rng(8)
    Q = random_orthogonal(5, rng)
    Z = Q @ np.diag([0.0, 0.0, 0.2, 0.3, 0.5]) @ Q.T
    X1, k1 = sdp.flex_directions(Z, Q[:, :1], n_samples=10)
    X2, _ = sdp.flex_directions(Z, Q[:, :1], n_samples=10)
    assert k1 == ["hv_eigvec"] + ["dual_eigvec"] * 3 + ["dual_sample"] * 10
    assert np.array_equal(X1, X2)  # one seed: the same candidates on every run
    assert np.linalg.norm(X1, axis=0) == pytest.approx(np.ones(14))
    # the samples lie in the range of Z
    inside = Q[:, 2:] @ (Q[:, 2:].T @ X1[:, 4:])
    assert np.abs(inside - X1[:, 4:]).max() < 1e-12
    assert sdp.dual_point(-np.eye(3)) is None and sdp.dual_point(None) is None
