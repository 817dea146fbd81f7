"""`jamcert.opt.solve.solve_box_lp` (HiGHS called directly): its re-checks, the Farkas check
of an infeasibility claim included, on hand-made LPs whose answers are known by construction."""

import numpy as np
import pytest
import scipy.sparse as sp

from jamcert.opt.solve import box_farkas, solve_box_lp


def test_feasible_box_lp_optimum():
    # min −x₁ − x₂ s.t. x₁ + 2x₂ ≥ 1, 0 ≤ x ≤ 1: the optimum is x = (1, 1), value −2
    res = solve_box_lp(np.array([-1.0, -1.0]), sp.csc_matrix([[1.0, 2.0]]), np.array([1.0]),
                       np.zeros(2), np.ones(2))
    assert res.status == "optimal"
    np.testing.assert_allclose(res.x, [1.0, 1.0], atol=1e-9)


@pytest.mark.parametrize("scale", [1.0, 1e-9, 1e6])
def test_infeasible_box_lp_has_a_verified_certificate(scale):
    # x₁ + x₂ ≥ 3 with 0 ≤ x ≤ 1: the box gives at most 2; y = 1 is a certificate
    # (max over the box of x₁ + x₂ = 2 < 3).  ``scale`` multiplies every datum (as the
    # snap's LPs with bounds ~1e-9).
    G = sp.csc_matrix([[1.0, 1.0], [1.0, -1.0]])
    g = scale * np.array([3.0, -5.0])
    res = solve_box_lp(np.array([1.0, 0.0]), G, g, np.zeros(2), scale * np.ones(2))
    assert res.status == "infeasible", res.backend_status
    assert res.x is None
    y = res.y
    assert np.all(y >= 0) and y[0] > 0
    # recomputed here by hand: yᵀG x ≤ yᵀg fails everywhere in the box
    v = G.T @ y
    box_max = scale * np.maximum(v, 0.0).sum()
    assert box_max < y @ g - 1e-6 * abs(y @ g)
    assert res.residuals["farkas_margin"] > 0.1
    # unchecked (the snap's setting), the same claim is an error, as before the check
    assert solve_box_lp(np.array([1.0, 0.0]), G, g, np.zeros(2), scale * np.ones(2),
                        farkas=False).status == "error"


def test_a_wrong_ray_is_refuted():
    # feasible (x = (1, 0) meets x₁ + x₂ ≥ 1): no ray can prove infeasibility
    G = sp.csc_matrix([[1.0, 1.0]])
    for ray in (np.array([1.0]), np.array([-1.0]), np.array([0.0])):
        _, failures, _ = box_farkas(G, np.array([1.0]), np.zeros(2), np.ones(2), ray)
        assert failures
    # touching, not infeasible: x₁ + x₂ ≥ 2 is met exactly at the corner (margin 0)
    _, failures, _ = box_farkas(G, np.array([2.0]), np.zeros(2), np.ones(2), np.array([1.0]))
    assert failures and "farkas_margin" in failures[-1]
    # and the true certificate passes
    res, failures, _ = box_farkas(G, np.array([3.0]), np.zeros(2), np.ones(2), np.array([2.0]))
    assert not failures and res["farkas_margin"] == pytest.approx(1.0 / 5.0)


@pytest.mark.parametrize("backend", ["clarabel", "clarabel-faer"])
@pytest.mark.parametrize("scale", [1.0, 1e-9])
def test_clarabel_backend_agrees_with_the_highs_vertex(scale, backend):
    # a random box LP with a unique optimum (generic cost): both backends (Clarabel with
    # either KKT solver) must return the same x and value, and multipliers that reproduce
    # c = Gᵀy + z (the re-check); the rows HiGHS's vertex leaves inactive carry (almost)
    # nothing in Clarabel's answer
    rng = np.random.default_rng(3)
    m, n = 40, 25
    G = sp.random(m, n, density=0.3, random_state=4, format="csc") - sp.random(
        m, n, density=0.1, random_state=5, format="csc")
    g = -scale * rng.uniform(0.1, 1.0, m)   # x = 0 is feasible
    c = rng.normal(size=n)
    lo, up = -scale * np.ones(n), scale * np.ones(n)
    h = solve_box_lp(c, G, g, lo, up)
    k = solve_box_lp(c, G, g, lo, up, backend=backend)
    assert h.status == k.status == "optimal", (h.backend_status, k.backend_status)
    assert "clarabel" in k.backend_status
    assert c @ k.x == pytest.approx(c @ h.x, rel=1e-7, abs=1e-12 * scale)
    np.testing.assert_allclose(k.x, h.x, atol=1e-6 * scale)
    inactive = h.y == 0
    assert np.all(k.y >= -1e-9 * np.abs(k.y).max())
    assert np.abs(k.y[inactive]).max(initial=0.0) <= 1e-6 * np.abs(k.y).max()


def test_unknown_box_lp_backend_is_refused():
    with pytest.raises(ValueError, match="backend"):
        solve_box_lp(np.ones(1), sp.csc_matrix([[1.0]]), np.zeros(1), np.zeros(1), np.ones(1),
                     backend="osqp")

def _random_lp(seed):
    """min cᵀx s.t. A_eq x = b, G x ≤ h with singleton bound rows, feasible and bounded
    by construction (x0 strictly feasible, |x| ≤ 2 as rows)."""
    rng = np.random.default_rng(seed)
    n = 12
    x0 = rng.uniform(-0.5, 0.5, n)
    A_eq = sp.csr_matrix(rng.standard_normal((3, n)))
    G = sp.vstack([sp.csr_matrix(rng.standard_normal((20, n))), sp.identity(n), -2.0 * sp.identity(n)],
                  format="csr")
    h = np.concatenate([G[:20] @ x0 + rng.uniform(0.1, 1.0, 20), np.full(n, 2.0), np.full(n, 4.0)])
    return rng.standard_normal(n), A_eq, A_eq @ x0, G, h


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_highs_direct_agrees_with_cvxpy_and_passes_the_same_kkt_check(seed):
    from jamcert.opt.solve import solve_lp

    c, A_eq, b, G, h = _random_lp(seed)
    d = solve_lp(c, A_eq, b, G, h, solver="highs_direct")
    ref = solve_lp(c, A_eq, b, G, h, solver="clarabel")
    assert d.status == "optimal" and ref.status == "optimal", (d.message, ref.message)
    assert d.kkt.ok and d.objective == pytest.approx(ref.objective, rel=1e-7, abs=1e-9)
    # cvxpy's convention for the multipliers, bound rows included: c + A_eqᵀy + Gᵀz = 0
    assert np.abs(c + A_eq.T @ d.y + G.T @ d.z).max() < 1e-8 and d.z.min() > -1e-12


def test_highs_direct_without_a_certificate_never_says_infeasible():
    from jamcert.opt.solve import solve_lp

    # x ≤ -1 and -x ≤ -1 (x ≥ 1): infeasible; no dual ray is asked for
    G = sp.csr_matrix([[1.0], [-1.0]])
    r = solve_lp(np.zeros(1), None, None, G, np.array([-1.0, -1.0]), solver="highs_direct")
    assert r.status == "inaccurate" and r.x is None
