"""What docs/speed_vs_accuracy.md claims of its methods, on small cases (benchmarks/speed_vs_accuracy.py).

The benchmark's stage functions run on one scene; each check is a claim of the doc's
tables that could fail: the recomputed residual of every route below the doc's bound, the
certified margins below the float λ_min and close to it, bisection and Newton λ* within
the stated digits, and the 50-digit reference agreeing with the float ζ and derivatives —
after the reference itself is checked on spheres, where λ*, ζ and ∇ζ are known in closed
form.
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
sva = pytest.importorskip("speed_vs_accuracy")
pytest.importorskip("mpmath")

from jamcert import certify, scenes  # noqa: E402

#: the bounds docs/speed_vs_accuracy.md states for the scenes
STRESS_REL_RES = 1e-10
LAMBDA_AGREE = 1e-13
ZETA_REL, GRAD_REL, HESS_REL = 1e-13, 1e-12, 1e-11


@pytest.fixture(scope="module")
def fig5_system():
    p = scenes.fig5(2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = certify(p)
    return p, c, c.details["system"]


def test_every_self_stress_route_meets_the_stated_residual(fig5_system):
    p, c, system = fig5_system
    rows = sva.stress_rows("fig5", 1, system.A, ["clarabel", "highs"])
    methods = {r["method"] for r in rows}
    assert {"dense SVD", "shift-invert AᵀA", "LP13(A) cvxpy clarabel", "LP13(A) HiGHS direct"} <= methods
    for r in rows:
        if r["method"].startswith("LOBPCG"):  # the doc holds it to no bound (1e-9 … 1e-8 on MD)
            continue
        assert np.isfinite(r["rel_res"]) and r["rel_res"] < STRESS_REL_RES, r
        if "min/max f" in r:  # a strict stress: every contact carries force, as the SVD route's
            assert r["min/max f"] > 0.01, r
            assert r.get("support_diff", 0) == 0, r
        if r["n_ss"] is not None:
            assert r["n_ss"] == c.n_stresses


def test_preconditioned_lobpcg_finds_the_eight_lattice_stresses():
    """With the LDLᵀ preconditioner LOBPCG finds all 8 self-stresses of the 6 × 6 lattice to
    ‖AS‖/‖A‖ < 1e-12 (the doc: ≤ 7e-14 on the MD set), in far fewer iterations than without."""
    p = scenes.rectangular_lattice(6, 6, alpha=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        A = certify(p).details["system"].A
        S, its = sva.lobpcg_stresses(A, precond=True)
        _, its_plain = sva.lobpcg_stresses(A)
    assert S.shape[1] == 8
    A = A.toarray()
    assert np.linalg.norm(A @ S, 2) / np.linalg.norm(A, 2) < 1e-12
    assert np.linalg.matrix_rank(S, tol=1e-8) == 8  # eight independent stresses, not one repeated
    assert its < its_plain


def test_the_residual_column_sees_a_wrong_stress(fig5_system):
    """rel_residual is not blind: a perturbed f scores far above the bound."""
    _, c, system = fig5_system
    f = np.asarray(c.self_stress, float)
    A = system.A.toarray()
    norm_a = np.linalg.norm(A, 2)
    assert sva.rel_residual(A, f, norm_a) < STRESS_REL_RES
    assert sva.rel_residual(A, f + np.array([0.1, 0.0, 0.0]), norm_a) > 1e-3


def test_certified_margins_lie_below_the_float_lambda_min_and_near_it(fig5_system):
    p, c, system = fig5_system
    rows = sva.proof_rows("fig5", 1, p, c, system)
    lam = next(r["value"] for r in rows if r["method"].startswith("float λ_min"))
    # the float λ_min against an independent dense eigensolver on the same midpoint
    mid = sva.hk_enclosure(p, c, system)[0].toarray()
    assert lam == pytest.approx(np.linalg.eigvalsh(mid)[0], rel=1e-9)
    proofs = [r for r in rows if r["method"].startswith(("rump", "interval"))]
    assert len(proofs) == 4
    for r in proofs:
        assert r["proved"] is True, r
        assert r["value"] <= lam * (1 + 1e-9), r  # a lower bound above λ_min would be false
        assert r["ratio"] > 0.99, r


def test_mpmath_reference_is_exact_on_spheres():
    """Spheres: λ* = a_A/(a_A + a_B), ζ = (|r|/(a_A + a_B))² − 1, ∂ζ/∂r_B = 2r/(a_A + a_B)²."""
    aA, aB = 1.0, 2.5
    r = np.array([1.2, -2.0, 2.9])
    lam, zeta, grad, hess = sva.mp_reference(r, aA**2 * np.eye(3), aB**2 * np.eye(3), True)  # P = X⁻¹
    s = aA + aB
    assert float(lam) == pytest.approx(aA / s, abs=1e-30)
    assert float(zeta) == pytest.approx(r @ r / s**2 - 1, rel=1e-15)
    assert np.allclose(grad[6:9], 2 * r / s**2, rtol=1e-14, atol=0)
    assert np.allclose(grad[0:3], -2 * r / s**2, rtol=1e-14, atol=0)
    assert np.abs(grad[3:6]).max() < 1e-30 and np.abs(grad[9:]).max() < 1e-30  # rotation: no change
    assert np.allclose(hess[6:9, 6:9], 2 * np.eye(3) / s**2, atol=1e-14)


def test_newton_bisection_and_float_derivatives_agree_with_mpmath_to_the_stated_digits():
    rows, pairs = sva.geometry_rows(6, 2, seed=3)
    assert {e["dim"] for e in pairs} == {2, 3}
    assert min(e["zeta"] for e in pairs) < 1e-7  # near-touching pairs are in the sample
    for e in pairs:
        assert e["err_lam_newton"] < LAMBDA_AGREE and e["err_lam_bisect"] < LAMBDA_AGREE, e
        assert e["err_zeta"] < ZETA_REL and e["err_grad"] < GRAD_REL, e
        if "err_hess" in e:
            assert e["err_hess"] < HESS_REL, e
    agree = [r for r in rows if r["method"] == "λ* Newton vs bisection"]
    assert len(agree) == 2 and all(r["max_err"] < LAMBDA_AGREE for r in agree)


def test_arb_reference_encloses_the_sphere_values():
    """The arb balls contain the closed forms of spheres (λ* = a_A/(a_A + a_B), ζ, ∂ζ/∂r_B and
    ∂²ζ/∂r_B² = 2I/(a_A + a_B)², rotations inert), and their radii are below 1e-45."""
    flint = pytest.importorskip("flint")
    aA, aB = 1.0, 2.5
    r = np.array([1.2, -2.0, 2.9])
    lam, zeta, grad, hess = sva.flint_reference(r, aA**2 * np.eye(3), aB**2 * np.eye(3), True, 0.3)
    s = flint.arb(aA + aB)
    rr = [flint.arb(float(x)) for x in r]
    assert lam.contains(flint.arb(aA) / s)
    assert zeta.contains(sum(x * x for x in rr) / s**2 - 1)
    for i in range(3):
        assert grad[6 + i].contains(2 * rr[i] / s**2) and grad[i].contains(-2 * rr[i] / s**2)
        assert grad[3 + i].contains(0) and grad[9 + i].contains(0)
        for j in range(3):
            assert hess[6 + i][6 + j].contains(2 * float(i == j) / s**2)
    assert max(float(b.rad()) for b in [lam, zeta, *grad, *sum(hess, [])]) < 1e-45


def test_float_results_and_the_mpmath_reference_lie_within_the_stated_bounds_of_the_arb_balls():
    pytest.importorskip("flint")
    rows, pairs = sva.geometry_rows(4, 1, seed=5, with_flint=True)
    for e in pairs:
        assert e["flint_rad"] < 1e-45, e  # every pair enclosed, tightly
        assert e["mp_vs_fl"] < 1e-40, e  # mpmath's 50-digit λ*, ζ agree with the balls
        # its derivatives as doubles: rounding, and its second differences' 1e-50/h² ~ 1e-20
        assert e["mp_vs_fl_derivs"] < 1e-15, e
        assert e["fl_err_lam"] < LAMBDA_AGREE and e["fl_err_zeta"] < ZETA_REL, e
        assert e["fl_err_grad"] < GRAD_REL and e["fl_err_hess"] < HESS_REL, e
    # the arb ∇²ζ of the one pair mpmath also did agrees with mpmath's error measure
    for e in pairs:
        if "err_hess" in e:
            assert abs(e["err_hess"] - e["fl_err_hess"]) < 1e-18, e


# ------------------------------------------------------------------ stage 4
#: the bounds docs/speed_vs_accuracy.md states for stage 4
SDP_RECHECK_REL = 1e-10  # the SDP's t against −λ_max(H_V(f)) recomputed from f
BUNDLE_RECHECK_REL = 1e-8  # the bundle's λ against dense λ_min(H_k(f))
BUNDLE_VS_SDP_REL = 1e-3  # the bundle's λ_min(H_k) below the SDP's t* by at most this
K_LIMIT_REL = 1e-5  # −λ_max(H_V) against λ_min(H_k) at k = PAPER_K·k_ref (an O(1/k) gap)


@pytest.fixture(scope="module")
def lattice_rows():
    """Stage 4 on the 6 × 6 lattice: eight self-stresses, the LP (13) stress not enough."""
    p = scenes.rectangular_lattice(6, 6, alpha=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = certify(p)
        system = c.details["system"]
        d = sva.second_order_setup(p, c, system)
        rows = sva.second_order_rows("lattice", 36, p, c, system)
    return d, {r["method"]: r for r in rows}


def test_sdp_and_bundle_margins_agree_with_the_dense_recheck(lattice_rows):
    d, rows = lattice_rows
    assert d["n_ss"] == 8
    direct = rows["pre-stress SDP direct (Clarabel)"]
    cut = rows["pre-stress SDP cutting plane (sdp.py)"]
    bundle = rows["bundle max λ_min(H_k) (bundle.py)"]
    for r in (direct, cut):
        assert r["margin"] > 0 and r["rel_err"] < SDP_RECHECK_REL, r
        # its stress blocks H_k too (the dense λ_min of H_k(f), the other column)
        assert r["other"] == pytest.approx(r["margin"], rel=K_LIMIT_REL)
    assert cut["margin"] == pytest.approx(direct["margin"], rel=1e-7)
    assert bundle["rel_err"] < BUNDLE_RECHECK_REL, bundle
    # λ_min(H_k(f)) ≤ −λ_max(H_V(f)) (Rayleigh on the floppy space) ≤ t*
    assert bundle["margin"] <= direct["margin"] * (1 + 1e-9)
    assert bundle["margin"] > direct["margin"] * (1 - BUNDLE_VS_SDP_REL)
    assert all(r["verdict"] == "positive" and r["agrees"] for r in (direct, cut, bundle))


def test_the_lp13_stress_fails_on_the_lattice_and_every_eigen_method_says_so(lattice_rows):
    d, rows = lattice_rows
    ref = d["ref_eigs"]
    np.testing.assert_allclose(ref, np.linalg.eigvalsh(d["Hk"].toarray()), rtol=0, atol=1e-9 * d["norm_hk"])
    hv = rows["H_V = VᵀHV max eig (dense SVD basis)"]
    assert hv["margin"] < 0 and abs(hv["margin"] - ref[0]) < K_LIMIT_REL * abs(ref[0])
    assert hv["eig_res"] < 1e-12 and hv["floppy_res"] < 1e-12
    si = rows["H_k shift-invert (eigsh + qdldl)"]
    assert si["verdict"] == "negative" and si["agrees"] and si["eig_res"] < 1e-10
    # shift-invert finds an eigenvalue near its shift (to rounding, ~eps‖H_k‖), not λ_min
    assert si["nearest_ref_err"] < 1e-13
    assert si["rel_err"] > 0.5


def test_the_inertia_count_equals_the_number_of_negative_dense_eigenvalues(lattice_rows):
    from jamcert.rigidity.spectral import ldl_inertia

    d, rows = lattice_rows
    ref = d["ref_eigs"]
    row = rows["H_k LDLᵀ inertia below 10·tol (qdldl)"]
    assert row["n_neg"] == row["n_neg_ref"] == int(np.sum(ref < 10 * d["tol"])) > 0
    # and at shifts in the middle of spectral gaps, where rounding cannot decide
    gaps = np.flatnonzero(np.diff(ref[:16]) > 0.05 * d["hmax"])
    assert gaps.size >= 3
    for j in gaps[:4]:
        assert ldl_inertia(d["Hk"], 0.5 * (ref[j] + ref[j + 1])) == j + 1


#: preconditioned LOBPCG against dense eigh (docs/speed_vs_accuracy.md, stage 4: 2e-12 … 1e-8)
LOBPCG_PRECOND_REL = 1e-8


def test_preconditioned_lobpcg_finds_lambda_min_where_the_plain_one_does_not(lattice_rows):
    """On the indefinite H_k of the 6 × 6 lattice, LOBPCG with the LDLᵀ or ILU preconditioner
    returns the dense λ_min (which shift-invert does not); without one it stops short."""
    d, rows = lattice_rows
    for label in ("H_k LOBPCG (LDLᵀ of H_k + σI)", "H_k LOBPCG (ILU of H_k + ‖H‖∞I)"):
        r = rows[label]
        assert r["margin"] < 0 and r["rel_err"] < LOBPCG_PRECOND_REL, r
        assert r["eig_res"] < 1e-11 and r["agrees"], r
    assert rows["H_k LOBPCG (no preconditioner)"]["rel_err"] > 1e-3


def test_the_ldl_preconditioner_is_positive_definite_on_a_periodic_lattice():
    """The σ ladder stops at an H_k + σI with no negative pivot: the dense λ_min + σ > 0,
    and LOBPCG with it matches the dense λ_min of the periodic 4 × 4 lattice's H_k."""
    p = scenes.periodic_rectangular_lattice(4, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        c = certify(p)
        d = sva.second_order_setup(p, c, c.details["system"])
    hinf = sva.gershgorin_bound(d["H"])
    assert hinf >= np.abs(np.linalg.eigvalsh(d["H"].toarray())).max()
    ref = d["ref_eigs"][0]
    assert ref < 0
    T, label = sva.hk_preconditioner(d["Hk"], "ldl", hinf)
    sigma = float(label.split("σ = ")[1].split("·")[0]) * hinf
    assert ref + sigma > 0
    lam, X, _, _ = sva.lobpcg_hk(d["Hk"], d["norm_hk"], "ldl", hinf)
    assert abs(lam.min() - ref) < LOBPCG_PRECOND_REL * abs(ref)
