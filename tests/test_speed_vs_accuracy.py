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
