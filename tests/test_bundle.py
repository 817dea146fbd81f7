"""Pre-stress stability by the bundle method (issue 14, item 1): max_w λ_min(k A Aᵀ − H(S w)).

References independent of the code under test: dense LAPACK eigenvalues of H_k(w) on a
sample of stresses (brute force over the feasible set), the dense pre-stress SDP of
`jamcert.opt.sdp` on the same lattices, the verdicts known by construction (frozen rings
jammed at order 2, periodic lattices not jammed, docs/scenes.md), and a forged bundle
answer that the pipeline's re-check must refuse.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from jamcert import certify
from jamcert.geometry.contacts import contact_network
from jamcert.opt import bundle, sdp
from jamcert.pipeline import first_order, second_order
from jamcert.pipeline.stages import make_backbone
from jamcert.rigidity.assembly import assemble
from jamcert.rigidity.spectral import null_spaces, projected_stress
from jamcert.scenes import periodic_rectangular_lattice, rectangular_lattice
from jamcert.tolerances import PAPER_K


def _quiet(fn, *a, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # solver accuracy notes: every answer is re-checked
        return fn(*a, **kw)


def _system(p):
    net = contact_network(p)
    bb = make_backbone(p, net, np.zeros(p.n, dtype=bool), np.ones(net.m, dtype=bool))
    system = assemble(bb.packing, bb.contacts, bb.dof)
    ns = null_spaces(system.A)
    return system, ns


def _start(S):
    """A strictly positive start: the uniform-chain stress of the lattice is in span(S) and
    the least-squares combination of the all-ones force reproduces it (checked)."""
    m = S.shape[0]
    w0 = S.T @ np.ones(m)
    assert np.allclose(S @ w0, 1.0, atol=1e-10)
    return w0


def _phi_dense(system, S, k, W):
    """λ_min(k AAᵀ − H(S w)) by dense LAPACK for every row w of W."""
    K = k * system.gram().toarray()
    return np.array([np.linalg.eigvalsh(K - system.stress_matrix(S @ w).toarray())[0] for w in W])


def _feasible_samples(S, n, seed):
    """Random stresses f = S w ≥ 0 of mean 1: a Gaussian w, mixed with the uniform stress
    (in span(S) for these lattices, see `_start`) just enough to make f non-negative."""
    rng = np.random.default_rng(seed)
    m = S.shape[0]
    out = []
    while len(out) < n:
        w = rng.standard_normal(S.shape[1])
        f = S @ w
        f *= m / f.sum()  # mean 1 (a negative sum flips the sign)
        if f.min() < 0:
            theta = -f.min() / (1.0 - f.min())  # (1 − θ) min f + θ = 0
            f = (1 - theta) * f + theta * np.ones(m)
        out.append(S.T @ f)
    return np.array(out)


def test_cuts_are_exact_affine_bounds():
    # uᵀH_k(w)u = a − bᵀw for any unit u and any w: the model's cuts are exact, hence valid
    system, ns = _system(rectangular_lattice(4, 5, 2.0))
    S = ns.S
    k = 3.7
    rng = np.random.default_rng(1)
    U = rng.standard_normal((system.A.shape[0], 3))
    U /= np.linalg.norm(U, axis=0)
    a, B = bundle.cut_planes(system, S, k, U)
    for _ in range(3):
        w = rng.standard_normal(S.shape[1])
        Hk = k * system.gram().toarray() - system.stress_matrix(S @ w).toarray()
        direct = np.einsum("ij,ik,kj->j", U, Hk, U)
        np.testing.assert_allclose(a - B @ w, direct, rtol=1e-10, atol=1e-10 * np.abs(Hk).max())


def test_concave_and_the_maximum_beats_a_brute_force_sample():
    # a tiny frozen ring (6 mobile ellipses, 5 self-stresses): φ on 400 feasible stresses by
    # dense eigenvalues; φ is concave along segments, the bundle's maximum is at least the
    # best sample (less its 1 % stopping gap) and never above the true optimum, which the
    # samples bound from below
    system, ns = _system(rectangular_lattice(4, 5, 2.0))
    S = ns.S
    w0 = _start(S)
    k = bundle.min_eig_stiffness(system, S @ w0, PAPER_K)
    W = _feasible_samples(S, 400, seed=3)
    phi = _phi_dense(system, S, k, W)
    mid = _phi_dense(system, S, k, 0.5 * (W[:-1] + W[1:]))
    assert np.all(mid >= 0.5 * (phi[:-1] + phi[1:]) - 1e-9 * np.abs(phi).max())
    res = _quiet(bundle.maximise_min_eig, system, S, w0, k, f_min=1e-4)
    assert res.status == "positive"
    best = float(phi.max())
    assert res.lam >= best - 0.02 * abs(best)
    # the bundle's value is the true λ_min at its own stress
    assert abs(_phi_dense(system, S, k, res.w[None, :])[0] - res.lam) <= 1e-9 * abs(res.lam) + 1e-9
    assert (S @ res.w).min() >= 1e-4 * (1 - 1e-9)
    np.testing.assert_allclose((S @ res.w).mean(), 1.0, rtol=1e-12)


def test_upper_bound_bounds_every_sample_of_a_flexible_lattice():
    # periodic 4×4 (not jammed, SDP t* < 0): the bundle ends non-positive, and its
    # cutting-plane upper bound is above φ at every sampled stress
    system, ns = _system(periodic_rectangular_lattice(4, 4))
    S = ns.S
    w0 = _start(S)
    k = bundle.min_eig_stiffness(system, S @ w0, PAPER_K)
    res = _quiet(bundle.maximise_min_eig, system, S, w0, k, f_min=1e-4)
    assert res.status == "nonpositive" and res.lam < 0
    assert res.upper is not None and res.upper >= res.lam
    phi = _phi_dense(system, S, k, _feasible_samples(S, 200, seed=5))
    assert np.all(phi <= res.upper + 1e-9 * abs(res.upper))
    assert res.dual is not None and res.dual.shape[0] == system.A.shape[0]


@pytest.mark.parametrize("nx, periodic", [(6, False), (10, False), (4, True), (6, True)])
def test_agrees_with_the_dense_sdp(nx, periodic):
    # t* of the SDP (on H_V = VᵀHV) and max λ_min(H_k) have the same sign; λ_min(H_k) ≤
    # λ_min(−H_V(f)) ≤ t* at every f (Courant–Fischer on null(Aᵀ)), and the bundle comes
    # within its stopping gap (plus the O(1/k) difference) of t*
    p = periodic_rectangular_lattice(nx, nx) if periodic else rectangular_lattice(nx, nx, 2.0)
    system, ns = _system(p)
    S = ns.S
    G = np.stack([projected_stress(ns.V, system.stress_matrix(S[:, q])) for q in range(S.shape[1])])
    ref = _quiet(sdp.prestress_stability, S, G)
    w0 = _start(S)
    k = bundle.min_eig_stiffness(system, S @ w0, PAPER_K)
    res = _quiet(bundle.maximise_min_eig, system, S, w0, k, f_min=1e-4)
    assert np.sign(res.lam) == np.sign(ref.t) != 0
    assert res.lam <= ref.t + 1e-6 * abs(ref.t)
    assert res.lam >= ref.t - 0.03 * abs(ref.t)
    if periodic:
        assert res.upper >= ref.t - 1e-6 * abs(ref.t)  # the LP bound is an upper bound on t*


def _force_bundle(monkeypatch, sparse=False):
    monkeypatch.setattr(first_order, "PRESTRESS_SDP_MAX_FLOPPY", 0)
    monkeypatch.setattr(second_order, "PRESTRESS_SDP_MAX_FLOPPY", 0)
    if sparse:
        from jamcert.pipeline import certify as C

        monkeypatch.setattr(C, "SPARSE_FIRST_DOF", 0)


@pytest.mark.parametrize("sparse", [False, True])
@pytest.mark.parametrize("nx, periodic", [(6, False), (10, False), (4, True), (6, True)])
def test_certify_verdicts_agree_with_the_sdp_route(monkeypatch, nx, periodic, sparse):
    p = periodic_rectangular_lattice(nx, nx) if periodic else rectangular_lattice(nx, nx, 2.0)
    monkeypatch.setattr(first_order, "PRESTRESS_SDP_MAX_FLOPPY", 10**9)
    monkeypatch.setattr(second_order, "PRESTRESS_SDP_MAX_FLOPPY", 10**9)
    ref = _quiet(certify, p)
    assert "sdp" in ref.checks and "bundle" not in ref.checks
    _force_bundle(monkeypatch, sparse)
    cert = _quiet(certify, p)
    assert "bundle" in cert.checks and "sdp" not in cert.checks
    expected = ("not_jammed", 2) if periodic else ("jammed", 2)
    assert (ref.verdict, ref.order) == expected == (cert.verdict, cert.order), cert.reason
    if sparse:
        assert cert.checks["null_spaces"]["route"].startswith("sparse")
    if periodic:
        assert cert.evidence == "witness" and cert.unjamming_motion is not None
        assert cert.checks["bundle"]["upper_bound"] < 0
    else:
        b = cert.checks["bundle"]
        assert b["n_negative_ldl"] == 0 and b["lambda_min"] > 0 and b["min_f"] > 0


def test_rigorous_proof_of_the_bundle_stress(monkeypatch):
    _force_bundle(monkeypatch, sparse=True)
    cert = _quiet(certify, rectangular_lattice(10, 10, 2.0), rigorous=True)
    assert (cert.verdict, cert.order, cert.evidence) == ("jammed", 2, "rigorous"), cert.reason
    assert cert.rigorous["proved"] and cert.rigorous["lower_bound"] > 0


@pytest.mark.parametrize("forgery", ["off_equilibrium", "negative_force", "uniform_stress"])
def test_a_forged_bundle_answer_is_not_jammed(monkeypatch, forgery):
    # the bundle's answer passes only the pipeline's own re-checks: a stress outside null(A),
    # one with a negative force, or the uniform stress (which does not make H_k positive
    # definite on a 6×6 ring: its ratio 1 is below the critical one) claimed with λ > 0
    _force_bundle(monkeypatch)
    real = bundle.maximise_min_eig

    def forged(system, S, w0, k, **kw):
        res = real(system, S, w0, k, **kw)
        m = S.shape[0]
        if forgery == "off_equilibrium":
            f = res.f + 1e-3 * np.random.default_rng(0).standard_normal(m)
        elif forgery == "negative_force":
            f = res.f.copy()
            f[0] = -0.5
        else:
            f = np.ones(m)
        from dataclasses import replace

        return replace(res, f=f * (m / f.sum()), lam=abs(res.lam), status="positive")

    monkeypatch.setattr(bundle, "maximise_min_eig", forged)
    cert = _quiet(certify, rectangular_lattice(6, 6, 2.0))
    assert cert.verdict != "jammed", cert.reason
    assert "bundle method" in cert.reason


def test_rotated_40x40_frozen_lattice_is_jammed_at_second_order():
    # issue 14: the rotated copy did not finish in 25 minutes on the dense SDP; now 7 s
    # (one BLAS thread) to 20 s (threaded BLAS on 2 loaded cores)
    p = rectangular_lattice(40, 40, 2.0)
    th = 0.37
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    q = p.replace(centers=p.centers @ R.T, orientations=p.orientations + th)
    cert = _quiet(certify, q)
    assert (cert.verdict, cert.order) == ("jammed", 2), cert.reason
    assert cert.checks["null_spaces"]["route"].startswith("sparse")
    assert cert.checks["bundle"]["lambda_min"] > 0


def test_every_bundle_candidate_failing_is_inconclusive_with_numbers(monkeypatch):
    # a flexible lattice whose motions all fail the check: no false "not_jammed", and the
    # reason names the bundle's numbers and the tries
    _force_bundle(monkeypatch, sparse=True)
    monkeypatch.setattr(second_order, "find_witness",
                        lambda *a, **k: (None, {"ok": False, "message": "forced failure"}))
    # the sparse route alone: "auto" would hand this inconclusive to the dense SDP
    cert = _quiet(certify, periodic_rectangular_lattice(6, 6), method="sparse")
    assert (cert.verdict, cert.order) == ("inconclusive", 2), cert.reason
    assert "bundle method" in cert.reason and "candidate flexes" in cert.reason
    tries = cert.checks["flex_search"]["tries"]
    assert 1 <= len(tries) <= cert.checks["flex_search"]["n_candidates"]
    assert all({"kind", "screen", "lp18_epsilon"} <= set(t) for t in tries)
    assert cert.checks["bundle"]["upper_bound"] < 0


def test_distinct_rows_groups_equal_stress_rows_only():
    """The master's stress rows: rows equal to rounding are one constraint, others stay apart."""
    rng = np.random.default_rng(3)
    base = rng.standard_normal((5, 4))
    S = np.vstack([base, base[[0, 2]] * (1 + 1e-15), base[[1]] + 1e-6])
    rep = bundle.distinct_rows(S)
    assert rep[5] == rep[0] and rep[6] == rep[2]
    assert rep[7] != rep[1] and len(set(rep[:5])) == 5
    assert all(np.allclose(S[i], S[rep[i]], rtol=0, atol=1e-12) for i in range(len(S)))
