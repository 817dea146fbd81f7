"""Tests of jamcert.opt.lp: the LPs (10), (13), (14), (18), (21) of Donev et al. 2007.

Small rigidity matrices are built by hand from disks touching fixed disks:
for mobile disk i at r_i touching disk j (radii R_i, R_j) the column is
2 (r_i − r_j)/(R_i + R_j)² on i's rows and its negative on j's rows
(the gradient of ζ = |r_i − r_j|²/(R_i + R_j)² − 1, Eq. (4)).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import scipy.sparse as sp

from jamcert.opt import checks, lp, solve
from jamcert.opt.lp import (
    active_contacts_under_load,
    flex_strict_on_contact,
    flex_strict_on_set,
    kkt_report,
    second_order_flex,
    strict_self_stress,
)

# --------------------------------------------------------------------------
# small frameworks
# --------------------------------------------------------------------------


def disk_rigidity(centers, radii, mobile, contacts):
    """Rigidity matrix (2·n_mobile, M) of disks; ``mobile`` lists mobile disk indices."""
    centers = np.asarray(centers, float)
    row = {p: k for k, p in enumerate(mobile)}
    rows, cols, vals = [], [], []
    for c, (i, j) in enumerate(contacts):
        g = 2.0 * (centers[i] - centers[j]) / (radii[i] + radii[j]) ** 2
        for p, sgn in ((i, 1.0), (j, -1.0)):
            if p in row:
                for d in range(2):
                    rows.append(2 * row[p] + d)
                    cols.append(c)
                    vals.append(sgn * g[d])
    return sp.csc_matrix((vals, (rows, cols)), shape=(2 * len(mobile), len(contacts)))


def disk_among(angles_deg):
    """One unit disk at the origin touching fixed unit disks at the given angles."""
    ang = np.deg2rad(np.asarray(angles_deg, float))
    centers = np.vstack([[0.0, 0.0], 2.0 * np.column_stack([np.cos(ang), np.sin(ang)])])
    radii = np.ones(len(centers))
    contacts = [(0, k + 1) for k in range(len(ang))]
    return disk_rigidity(centers, radii, [0], contacts)


def perturbed_triangular(nx, ny, *, rng, jitter=0.02):
    """Triangular net of disks with a frozen boundary ring, jittered: a packing-like A.

    Contacts are nearest-neighbour bonds with at least one mobile end. For small
    jitter the (uniform) strict self-stress of the perfect net survives.
    """
    pts, frozen = [], []
    for j in range(ny):
        for i in range(nx):
            pts.append([i + 0.5 * (j % 2), j * np.sqrt(3) / 2])
            frozen.append(i in (0, nx - 1) or j in (0, ny - 1))
    pts = np.asarray(pts) + jitter * rng.standard_normal((len(pts), 2))
    frozen = np.asarray(frozen)
    from scipy.spatial import cKDTree

    pairs = cKDTree(pts).query_pairs(1.3, output_type="ndarray")
    pairs = pairs[~(frozen[pairs[:, 0]] & frozen[pairs[:, 1]])]
    mobile = list(np.flatnonzero(~frozen))
    radii = 0.5 * np.ones(len(pts))
    return disk_rigidity(pts, radii, mobile, [tuple(p) for p in pairs])


# Jammed: a disk among three fixed disks at 120° (equal forces, f = e).
A_JAM = disk_among([90, 210, 330])
# No self-stress: two contacts at a right angle (A is 2×2 invertible).
A_FREE = disk_among([0, 90])
# Non-strict: a disk squeezed between 0° and 180°, plus a contact at 90°
# that no self-stress loads.
A_NONSTRICT = disk_among([0, 180, 90])

SOLVERS_ALL = ["clarabel", "highs", "osqp", "scs"]


# --------------------------------------------------------------------------
# kkt_report on textbook LPs
# --------------------------------------------------------------------------


def test_kkt_report_textbook_lp():
    # min −x1 − x2  s.t. x1 + 2 x2 ≤ 4, 3 x1 + x2 ≤ 6, x ≥ 0: optimum (8/5, 6/5),
    # value −14/5, multipliers z = (2/5, 1/5, 0, 0).
    c = np.array([-1.0, -1.0])
    G = sp.csr_matrix([[1.0, 2.0], [3.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    h = np.array([4.0, 6.0, 0.0, 0.0])
    rep = kkt_report(c, None, None, G, h, np.array([1.6, 1.2]), None,
                     np.array([0.4, 0.2, 0.0, 0.0]))
    assert rep.ok, rep.failures
    assert rep.primal_objective == pytest.approx(-2.8)
    assert rep.dual_objective == pytest.approx(-2.8)
    # a wrong multiplier breaks dual feasibility, a wrong point the gap
    bad = kkt_report(c, None, None, G, h, np.array([1.6, 1.2]), None,
                     np.array([0.5, 0.2, 0.0, 0.0]))
    assert not bad.ok and any("dual_residual" in f for f in bad.failures)
    bad = kkt_report(c, None, None, G, h, np.array([1.0, 1.0]), None,
                     np.array([0.4, 0.2, 0.0, 0.0]))
    assert any("gap" in f for f in bad.failures)
    assert any("complementarity" in f for f in bad.failures)
    bad = kkt_report(c, None, None, G, h, np.array([2.0, 2.0]), None,
                     np.array([0.4, 0.2, 0.0, 0.0]))
    assert any("primal_ineq" in f for f in bad.failures)


@pytest.mark.parametrize("solver", SOLVERS_ALL)
def test_generic_solve_textbook_lp(solver):
    # min x1 + 2 x2 s.t. x1 + x2 = 1, x ≥ 0 → x = (1, 0), y = −1, value 1.
    res = solve.solve_lp(np.array([1.0, 2.0]), sp.csr_matrix([[1.0, 1.0]]), np.array([1.0]),
                         -sp.identity(2, format="csr"), np.zeros(2), solver=solver,
                         solver_options=None)
    assert res.status == "optimal", res.message
    assert res.x == pytest.approx([1.0, 0.0], abs=1e-7)
    assert res.y == pytest.approx([-1.0], abs=1e-7)
    assert res.objective == pytest.approx(1.0, abs=1e-7)
    assert res.kkt.ok


@pytest.mark.parametrize("solver", SOLVERS_ALL)
def test_generic_solve_infeasible_certificate(solver):
    # x1 + x2 = −1, x ≥ 0 is infeasible: the Farkas certificate must check.
    res = solve.solve_lp(np.array([1.0, 2.0]), sp.csr_matrix([[1.0, 1.0]]), np.array([-1.0]),
                         -sp.identity(2, format="csr"), np.zeros(2), solver=solver,
                         solver_options=None)
    assert res.status == "infeasible", res.message
    assert res.residuals["farkas_stationarity"] <= lp.FARKAS_RTOL
    assert res.x is None


def test_optimal_with_bad_residuals_becomes_inaccurate():
    # OSQP with a loose tolerance and no polishing: cvxpy says "optimal", the
    # recomputed residuals do not, so the status must be demoted and named.
    A = perturbed_triangular(6, 6, rng=np.random.default_rng(3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", lp.InaccurateSolveWarning)
        res = strict_self_stress(A, solver="osqp",
                                 solver_options={"eps_abs": 1e-3, "eps_rel": 1e-3,
                                                 "polishing": False})
    assert res.lp.backend_status in ("optimal", "optimal_inaccurate")
    assert res.status == "inaccurate"
    assert "RTOL" in res.message


def test_inaccurate_emits_warning():
    A = perturbed_triangular(6, 6, rng=np.random.default_rng(3))
    with pytest.warns(lp.InaccurateSolveWarning):
        strict_self_stress(A, solver="osqp", solver_options={"eps_abs": 1e-3, "eps_rel": 1e-3,
                                                             "polishing": False})


# --------------------------------------------------------------------------
# LP (13)
# --------------------------------------------------------------------------


@pytest.mark.parametrize("solver", SOLVERS_ALL)
def test_strict_self_stress_jammed_disk(solver):
    res = strict_self_stress(A_JAM, solver=solver)
    assert res.status == "optimal", res.message
    assert res.kind == "strict"
    assert res.epsilon == pytest.approx(1.0, abs=1e-6)
    assert res.f == pytest.approx(np.ones(3), abs=1e-6)
    assert np.abs(A_JAM @ res.f).max() < 1e-7
    assert res.flex is None


@pytest.mark.parametrize("solver", SOLVERS_ALL)
def test_no_self_stress_gives_strict_flex(solver):
    res = strict_self_stress(A_FREE, solver=solver)
    assert res.kind == "none", res.message
    assert res.flex is not None
    assert np.min(A_FREE.T @ res.flex) > 0.0
    assert np.abs(res.flex).max() == pytest.approx(1.0)


def test_no_self_stress_infeasible_uses_farkas():
    # A_FREE: A f = 0 forces f = 0, so eᵀf = M is infeasible: the flex comes
    # from the Farkas certificate, Aᵀq ∝ e.
    res = strict_self_stress(A_FREE)
    assert res.status == "infeasible"
    assert res.flex_source == "farkas"
    r = A_FREE.T @ res.flex
    assert r == pytest.approx(np.full(2, r[0]), rel=1e-6)


def improper_stress_A():
    """A = [a0, a1, 2 a0]: its only stresses are s·(−2, 0, 1), which are not proper."""
    a = disk_among([0, 60]).toarray()
    return sp.csc_matrix(np.column_stack([a, 2.0 * a[:, 0]]))


def test_no_self_stress_optimal_negative_eps_uses_dual():
    # LP (13) is feasible (f = (6, 0, −3)) with ε* = −3 < 0: the Gordan flex is
    # read off the multipliers of A f = 0.
    A = improper_stress_A()
    res = strict_self_stress(A)
    assert res.status == "optimal", res.message
    assert res.epsilon == pytest.approx(-3.0, abs=1e-6)
    assert res.kind == "none"
    assert res.flex_source == "dual"
    assert np.min(A.T @ res.flex) > 0.0  # fails if the Gordan flex is wrong


@pytest.mark.parametrize("solver", ["clarabel", "highs", "scs"])
def test_non_strict_self_stress(solver):
    res = strict_self_stress(A_NONSTRICT, solver=solver)
    assert res.status == "optimal", res.message
    assert res.kind == "non_strict"
    assert abs(res.epsilon) <= lp.STRESS_EPS_TOL
    assert res.f[:2] == pytest.approx([1.5, 1.5], abs=1e-5)


def test_self_stress_with_basis_S():
    rng = np.random.default_rng(0)
    A = perturbed_triangular(8, 8, rng=rng)
    # spectral null-space basis of A
    _, s, vt = np.linalg.svd(A.toarray())
    rank = int(np.sum(s > 1e-10 * s[0]))
    S = vt[rank:].T
    full = strict_self_stress(A)
    viaS = strict_self_stress(A, S=S)
    assert full.kind == viaS.kind == "strict", (full.message, viaS.message)
    assert viaS.epsilon == pytest.approx(full.epsilon, abs=1e-6)
    assert viaS.residuals["rel_Af"] < 1e-10
    assert viaS.w.shape == (S.shape[1],)


def test_self_stress_with_wrong_S_is_caught():
    A = A_JAM
    S = np.ones((3, 1)) + np.array([[0.3], [0.0], [0.0]])  # not in null(A)
    with pytest.warns(lp.InaccurateSolveWarning):
        res = strict_self_stress(A, S=S)
    assert res.status == "inaccurate"
    assert "S" in res.message and res.kind != "strict"


def test_no_self_stress_with_S_falls_back_to_lp14():
    # With S there are no multipliers of A f = 0: the flex comes from LP (14).
    A = improper_stress_A()
    S = np.array([[-2.0], [0.0], [1.0]]) / np.sqrt(5.0)
    res = strict_self_stress(A, S=S)
    assert res.kind == "none"
    assert res.flex_source == "lp14"
    assert np.min(A.T @ res.flex) > 0.0


# --------------------------------------------------------------------------
# LP (10)/(11)
# --------------------------------------------------------------------------


@pytest.mark.parametrize("solver", SOLVERS_ALL)
def test_flex_strict_on_contact(solver):
    # In A_NONSTRICT contact 2 (90°) carries no stress: a flex strict on it
    # exists (move down). Contacts 0, 1 carry the stress (1, 1, 0): no flex.
    res = flex_strict_on_contact(A_NONSTRICT, 2, solver=solver)
    assert res.status == "optimal", res.message
    assert res.exists is True
    r = A_NONSTRICT.T @ res.q
    assert r[2] > 0.5 and r.min() >= -1e-7
    res0 = flex_strict_on_contact(A_NONSTRICT, 0, solver=solver)
    assert res0.status == "optimal", res0.message
    assert res0.exists is False
    f = res0.certificate.copy()
    f[0] += 1.0
    assert np.abs(A_NONSTRICT @ f).max() < 1e-6
    assert res0.certificate.min() >= 0.0
    # f̃ = (s − 1, s, 0) for any s ≥ 1: LP (11) is a feasibility problem
    assert res0.certificate[1] - res0.certificate[0] == pytest.approx(1.0, abs=1e-6)
    assert res0.certificate[2] == pytest.approx(0.0, abs=1e-6)


def test_flex_strict_on_contact_box_scales_strength():
    r1 = flex_strict_on_contact(A_NONSTRICT, 2, box=1.0)
    r2 = flex_strict_on_contact(A_NONSTRICT, 2, box=3.0)
    assert r2.strength == pytest.approx(3.0 * r1.strength, rel=1e-6)


def test_flex_strict_on_contact_validation():
    with pytest.raises(ValueError, match="contact index"):
        flex_strict_on_contact(A_JAM, 3)
    with pytest.raises(ValueError, match="box"):
        flex_strict_on_contact(A_JAM, 0, box=-1.0)
    with pytest.raises(ValueError, match="solver"):
        flex_strict_on_contact(A_JAM, 0, solver="gurobi")


# --------------------------------------------------------------------------
# LP (14)/(15)
# --------------------------------------------------------------------------


@pytest.mark.parametrize("solver", ["clarabel", "highs", "osqp", "scs"])
def test_flex_strict_on_set(solver):
    mask = np.array([False, False, True])
    res = flex_strict_on_set(A_NONSTRICT, mask, solver=solver)
    assert res.status == "optimal", res.message
    assert res.found is True
    # q = (0, −1) is optimal: ζ̇_2 = 2·0.5·... = |A e_2|₁ = 1; contacts 0, 1 unchanged
    assert res.epsilon == pytest.approx(1.0, abs=1e-6)
    assert np.min((A_NONSTRICT.T @ res.q)[mask]) == pytest.approx(res.epsilon, abs=1e-6)
    none = flex_strict_on_set(A_NONSTRICT, np.array([True, False, False]), solver=solver)
    assert none.status == "optimal", none.message
    assert none.found is False
    assert none.epsilon == pytest.approx(0.0, abs=1e-6)
    # dual LP (15): A f = 0, ẽᵀf = 1, f ≥ 0
    assert none.f == pytest.approx([1.0, 1.0, 0.0], abs=1e-5)


def test_flex_strict_on_set_validation():
    with pytest.raises(ValueError, match="no contact"):
        flex_strict_on_set(A_JAM, np.zeros(3, dtype=bool))
    with pytest.raises(ValueError, match="bool"):
        flex_strict_on_set(A_JAM, np.ones(3))


# --------------------------------------------------------------------------
# LP (18)/(19)
# --------------------------------------------------------------------------


def test_second_order_flex_blocked_and_unblocked():
    # Jammed disk: the stress is e/3 after eᵀf = 1. With HQ = −e (every contact
    # closes at second order) ε* = −1/3·3 … = HQᵀf = −1: blocked.
    res = second_order_flex(A_JAM, -np.ones(3))
    assert res.status == "optimal", res.message
    assert res.found is False
    assert res.epsilon == pytest.approx(-1.0, abs=1e-6)
    assert res.f == pytest.approx(np.ones(3) / 3, abs=1e-6)
    assert res.box_binding is False
    # HQ = (3, −1, −1): HQᵀf = 1/3 > 0 → a strict second-order flex exists
    res = second_order_flex(A_JAM, np.array([3.0, -1.0, -1.0]), box=10.0)
    assert res.found is True
    assert res.epsilon == pytest.approx(1.0 / 3.0, abs=1e-6)
    assert np.min(A_JAM.T @ res.qdd + np.array([3.0, -1.0, -1.0])) > 0.3


def test_second_order_flex_box_grows():
    # Need |q̈| ≈ 1.6 to reach the optimum 1/3: box = 0.01 binds, and is grown.
    res = second_order_flex(A_JAM, np.array([3.0, -1.0, -1.0]), box=0.01, max_box_growth=4)
    assert res.found is True
    assert res.box > 0.01


@pytest.mark.parametrize("solver", ["clarabel", "highs"])
def test_second_order_flex_solvers_agree(solver):
    rng = np.random.default_rng(5)
    A = perturbed_triangular(6, 6, rng=rng)
    HQ = rng.standard_normal(A.shape[1])
    ref = second_order_flex(A, HQ, box=100.0)
    res = second_order_flex(A, HQ, box=100.0, solver=solver)
    assert res.status == ref.status == "optimal"
    assert res.epsilon == pytest.approx(ref.epsilon, abs=1e-6)


# --------------------------------------------------------------------------
# LP (21)
# --------------------------------------------------------------------------


@pytest.mark.parametrize("solver", SOLVERS_ALL)
def test_active_contacts_under_load(solver):
    # Push the jammed disk down (B = (0, −1)): the two lower contacts (210°,
    # 330°) resist, the upper one goes slack. Net force A f = −B.
    B = np.array([0.0, -1.0])
    res = active_contacts_under_load(A_JAM, B, solver=solver)
    assert res.status == "optimal", res.message
    assert list(res.active) == [False, True, True]
    assert np.abs(A_JAM @ res.f + B).max() < 1e-7
    assert res.objective == pytest.approx(res.f.sum())
    assert res.lp.kkt.ok


def test_load_that_cannot_be_resisted():
    # A_FREE: a disk touching disks at 0° and 90°; pull it away (B = (−1, −1))
    B = np.array([-1.0, -1.0])
    res = active_contacts_under_load(A_FREE, B)
    assert res.status == "infeasible", res.message
    q = res.certificate
    assert np.min(A_FREE.T @ q) >= -1e-9
    assert B @ q == pytest.approx(1.0)


def test_load_validation():
    with pytest.raises(ValueError, match="B must have length 2"):
        active_contacts_under_load(A_JAM, np.ones(3))


# --------------------------------------------------------------------------
# Agreement between solvers on packing-like A
# --------------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1])
def test_solvers_agree_lp13(seed):
    A = perturbed_triangular(7, 6, rng=np.random.default_rng(seed))
    out = {s: strict_self_stress(A, solver=s) for s in ["clarabel", "highs", "scs"]}
    kinds = {s: r.kind for s, r in out.items()}
    assert set(kinds.values()) == {"strict"}, {s: r.message for s, r in out.items()}
    eps = [r.epsilon for r in out.values()]
    assert max(eps) - min(eps) < 1e-5
    for r in out.values():
        assert r.lp.kkt.ok
        assert r.residuals["rel_Af"] < 1e-7


@pytest.mark.parametrize("seed", range(4))
def test_random_A_classification_consistent(seed):
    # Random sparse A: the three outcomes of LP (13) and Gordan's alternative.
    rng = np.random.default_rng(seed)
    nf, m = 6, int(rng.integers(3, 10))
    A = sp.random(nf, m, density=0.6, random_state=rng, format="csc") - 0.3 * sp.random(
        nf, m, density=0.6, random_state=rng, format="csc")
    res_c = strict_self_stress(A)
    res_h = strict_self_stress(A, solver="highs")
    assert res_c.kind == res_h.kind, (res_c.message, res_h.message)
    if res_c.kind == "none":
        assert np.min(A.T @ res_c.flex) > 0
    elif res_c.kind == "strict":
        assert res_c.f.min() > 0 and np.abs(A @ res_c.f).max() < 1e-7
        # a strict self-stress forbids strict flexes on every contact (LP (10))
        assert flex_strict_on_contact(A, 0).exists is False


def test_input_validation():
    with pytest.raises(ValueError, match="2-D"):
        strict_self_stress(np.ones(3))
    with pytest.raises(ValueError, match="non-finite"):
        strict_self_stress(np.array([[np.nan, 1.0]]))
    with pytest.raises(ValueError, match="S must have shape"):
        strict_self_stress(A_JAM, S=np.ones((2, 1)))
    with pytest.raises(ValueError, match="HQ"):
        second_order_flex(A_JAM, np.ones(2))


# --------------------------------------------------------------------------
# Invariances (hypothesis, deterministic)
# --------------------------------------------------------------------------

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10_000), scale=st.floats(1e-3, 1e3))
def test_lp13_invariant_under_relabelling_and_scaling(seed, scale):
    # Relabelling contacts (columns), relabelling DOFs (rows) and scaling A by a
    # positive factor leave ε* of LP (13) unchanged (f is permuted).
    rng = np.random.default_rng(seed)
    A = perturbed_triangular(5, 5, rng=rng, jitter=0.05)
    pc = rng.permutation(A.shape[1])
    pr = rng.permutation(A.shape[0])
    B = (scale * A)[pr][:, pc]
    a = strict_self_stress(A)
    b = strict_self_stress(B)
    assert a.kind == b.kind == "strict"
    assert b.epsilon == pytest.approx(a.epsilon, abs=1e-6)


def test_strict_flex_check():
    # (0, −1) opens the 90° contact of A_NONSTRICT but leaves the other two at
    # ζ̇ = 0: a flex, not a strict one. For A_FREE, (−1, −1) opens both contacts.
    ok, worst = checks.strict_flex_check(A_NONSTRICT, np.array([0.0, -1.0]))
    assert not ok and worst == -np.inf  # ζ̇ = 0 exactly on contacts 0, 1
    ok, worst = checks.strict_flex_check(A_FREE, np.array([-1.0, -1.0]))
    assert ok and worst == pytest.approx(1.0)
    ok, _ = checks.strict_flex_check(A_FREE, np.array([1.0, -1.0]))
    assert not ok
    # a contact closing at 20% of its term size, and one opening below FLEX_RTOL
    A = sp.csc_matrix(np.array([[1.0, 1.0], [1.0, -0.5]]))
    ok, worst = checks.strict_flex_check(A, np.array([1.0, 3.0]))
    assert not ok and worst == pytest.approx(-0.2)
    ok, worst = checks.strict_flex_check(A, np.array([1.0, 2.0 - 4e-9]))
    assert not ok and 0 < worst < lp.FLEX_RTOL
    ok, _ = checks.strict_flex_check(A, np.array([1.0, 1.0]))
    assert ok


def test_farkas_check_rejects_bad_certificates():
    # System x1 + x2 = 1, −x ≤ 0 is feasible: no certificate may pass.
    A_eq = sp.csr_matrix([[1.0, 1.0]])
    G = -sp.identity(2, format="csr")
    b, h = np.array([1.0]), np.zeros(2)
    # value bᵀy + hᵀz = 1 > 0 (stationary: A_eqᵀy + Gᵀz = 0 with y = 1, z = 1)
    _, failures, _, _ = checks.farkas_residuals(A_eq, b, G, h, np.array([1.0]), np.ones(2))
    assert any("not negative" in f for f in failures)
    # negative value but not stationary
    _, failures, _, _ = checks.farkas_residuals(A_eq, b, G, h, np.array([-1.0]), np.zeros(2))
    assert any("stationarity" in f for f in failures)
    # a genuine certificate of x1 + x2 = −1, x ≥ 0
    _, failures, y, z = checks.farkas_residuals(A_eq, -b, G, h, np.array([2.0]), 2 * np.ones(2))
    assert not failures and y == pytest.approx([1.0])


def test_clarabel_retry_on_error_only(monkeypatch):
    real = solve.solve_lp_once
    seen = []

    def flaky(*args, solver_options=None, **kw):
        seen.append(dict(solver_options or {}))
        res = real(*args, solver_options=solver_options, **kw)
        if len(seen) == 1:
            return lp.LPResult(status="error", message="forced", x=None, y=None, z=None,
                               objective=None, kkt=None, residuals={},
                               solver_stats=res.solver_stats, backend_status="solver_error")
        return res

    monkeypatch.setattr(solve, "solve_lp_once", flaky)
    res = strict_self_stress(A_JAM)
    assert res.kind == "strict" and "retried" in res.message
    assert seen[1] == solve.CLARABEL_RETRY
    seen.clear()
    monkeypatch.setattr(solve, "solve_lp_once", real)
    res = strict_self_stress(A_JAM)  # no error: one solve, no retry
    assert "retried" not in res.message


def test_input_matrix_not_modified():
    # _as_rigidity prunes explicit zeros: it must do so on a copy.
    A = A_JAM.copy()
    A.data[0] = 0.0  # an explicitly stored zero
    nnz = A.nnz
    strict_self_stress(A)
    assert A.nnz == nnz
