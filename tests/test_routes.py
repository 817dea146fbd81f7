"""certify(method=...): the fixed routes, the fallbacks of "auto", and checks.route (issue 15 item 3).

Each fallback is provoked by making one route fail (a backend that returns an undecided
answer, a sparse eigensolve that resolves nothing) and checked twice: "auto" must reach
the verdict of the construction through the next route and log the switch; a fixed
method must not switch, and says ``inconclusive`` instead.
"""

import importlib
from dataclasses import replace

import numpy as np
import pytest

from jamcert import certify
from jamcert.opt import lp
from jamcert.pipeline import routes
from jamcert.scenes import SCENES, fig5_near_concurrent, scene

C = importlib.import_module("jamcert.pipeline.certify")
F = importlib.import_module("jamcert.pipeline.first_order")


def test_method_is_checked():
    with pytest.raises(ValueError, match="method must be one of .*'fast'"):
        certify(scene("fig5"), method="fast")


def test_dense_beyond_its_limit_is_refused(monkeypatch):
    monkeypatch.setattr(routes, "DENSE_DOF_LIMIT", 10)
    with pytest.raises(ValueError, match=r"method='dense'.*N_f = 48"):
        certify(scene("rectangular_lattice"), method="dense")
    assert certify(scene("rectangular_lattice"), method="sparse").verdict == "jammed"


@pytest.mark.parametrize("name", list(SCENES))
@pytest.mark.parametrize("method", ["dense", "sparse"])
def test_fixed_routes_run_their_route_and_reach_the_scene_verdict(name, method):
    cert = certify(scene(name), method=method)
    route = cert.checks["route"]
    assert route["method"] == method and route["fallbacks"] == []
    if "null_spaces" in route:
        assert route["null_spaces"].startswith("dense" if method == "dense" else "sparse")
    expected, order = SCENES[name][1], SCENES[name][2]
    assert cert.verdict == expected, cert.reason
    if order is not None:
        assert cert.order == order
    if method == "dense" and cert.n_stresses and cert.n_stresses > 1 and cert.order == 2:
        assert "sdp" in cert.checks and "bundle" not in cert.checks


def test_route_record_names_every_stage():
    cert = certify(scene("rectangular_lattice"), rigorous=True)
    route = cert.checks["route"]
    assert route["method"] == "auto" and route["null_spaces"] == "dense SVD"
    assert route["self_stress"] == "LP (13), clarabel" and route["lp"] == "clarabel"
    assert route["second_order"] == "pre-stress SDP, clarabel"
    assert route["proof"]["method"] == "rump" and route["proof"]["k"] == cert.rigorous["k"]
    assert certify(scene("fig5")).checks["route"]["second_order"] == "H_V (dense floppy basis)"


def _failing(real, bad_solver, make_bad):
    """``real`` (an opt.lp function) whose answers from ``bad_solver`` are made undecided."""
    calls = []

    def wrapped(*a, solver="clarabel", **kw):
        calls.append(solver)
        res = real(*a, solver=solver, **kw)
        return make_bad(res) if solver == bad_solver else res

    return wrapped, calls


def _undecided_lp13(res):
    return replace(res, kind=None, f=None, status="inaccurate", message="made undecided by the test")


def test_lp13_falls_back_to_the_next_backend(monkeypatch):
    wrapped, calls = _failing(lp.strict_self_stress, "clarabel", _undecided_lp13)
    monkeypatch.setattr(lp, "strict_self_stress", wrapped)
    cert = certify(scene("rectangular_lattice"))
    assert (cert.verdict, cert.order) == ("jammed", 2), cert.reason
    route = cert.checks["route"]
    assert calls[:2] == ["clarabel", "highs"] and route["lp"] == "highs"
    assert route["fallbacks"][0] == {"stage": "lp13", "tried": "clarabel", "then": "highs",
                                     "why": "LP (13) left the self-stress undecided (inaccurate: made "
                                            "undecided by the test)"}
    # the stress that decided is a strict self-stress of A (re-checked here, not by certify)
    A = cert.details["system"].A
    f = cert.self_stress
    assert f.min() > 0 and np.linalg.norm(A @ f) <= 1e-12 * np.linalg.norm(abs(A) @ f)


def test_a_fixed_method_does_not_fall_back(monkeypatch):
    wrapped, calls = _failing(lp.strict_self_stress, "clarabel", _undecided_lp13)
    monkeypatch.setattr(lp, "strict_self_stress", wrapped)
    cert = certify(scene("rectangular_lattice"), method="dense")
    assert cert.verdict == "inconclusive" and "LP (13) left the self-stress undecided" in cert.reason
    assert calls == ["clarabel"] and cert.checks["route"]["fallbacks"] == []


def test_every_backend_failing_is_inconclusive(monkeypatch):
    calls, real = [], lp.strict_self_stress

    def always_undecided(*a, solver="clarabel", **kw):
        calls.append(solver)
        return _undecided_lp13(real(*a, solver=solver, **kw))

    monkeypatch.setattr(lp, "strict_self_stress", always_undecided)
    cert = certify(scene("rectangular_lattice"))
    assert cert.verdict == "inconclusive"
    assert calls == list(routes.LP_FALLBACK) and "osqp" not in calls
    assert [f["then"] for f in cert.checks["route"]["fallbacks"]
            if f["stage"] == "lp13"] == ["highs", "scs"]


def test_lp14_falls_back_when_its_flex_is_missing(monkeypatch):
    wrapped, calls = _failing(lp.flex_strict_on_set, "clarabel",
                              lambda r: replace(r, found=False, q=None, status="error",
                                                message="made to fail by the test"))
    monkeypatch.setattr(lp, "flex_strict_on_set", wrapped)
    cert = certify(scene("three_contacts_nonconcurrent"))
    assert (cert.verdict, cert.evidence) == ("not_jammed", "witness"), cert.reason
    assert cert.checks["route"]["fallbacks"][0]["stage"] == "lp14"
    assert cert.checks["lp14"]["solver"] == "highs"
    fixed = certify(scene("three_contacts_nonconcurrent"), method="dense")
    assert fixed.verdict == "inconclusive" and "LP (14) found no strict flex" in fixed.reason


def _sparse_resolves_nothing(real):
    def wrapped(A, **kw):
        return replace(real(A, **kw), complete=False)

    return wrapped


@pytest.mark.parametrize("name", ["fig5", "fig5_flexible", "triangular_lattice_disks",
                                  "square_lattice_disks", "rectangular_lattice"])
def test_an_incomplete_sparse_null_space_falls_back_to_dense(monkeypatch, name):
    monkeypatch.setattr(C, "SPARSE_FIRST_DOF", 0)
    monkeypatch.setattr(F, "sparse_self_stresses", _sparse_resolves_nothing(F.sparse_self_stresses))
    cert = certify(scene(name))
    assert (cert.verdict, cert.order) == SCENES[name][1:3], cert.reason
    route = cert.checks["route"]
    assert route["null_spaces"] == "dense SVD"
    assert route["fallbacks"][0]["stage"] == "null_spaces"
    assert (route["fallbacks"][0]["tried"], route["fallbacks"][0]["then"]) == ("sparse", "dense")
    fixed = certify(scene(name), method="sparse")
    assert fixed.verdict == "inconclusive" and "every computed eigenvalue" in fixed.reason


def test_sdp_fallback_to_scs_is_logged(monkeypatch):
    from jamcert.opt import sdp

    real = sdp.prestress_stability

    def clarabel_fails(S, G, *, solver="clarabel", **kw):
        res = real(S, G, solver=solver, **kw)
        return replace(res, status="error", t=None, f=None, message="made to fail") \
            if solver == "clarabel" else res

    monkeypatch.setattr(sdp, "prestress_stability", clarabel_fails)
    cert = certify(scene("rectangular_lattice"), method="dense")
    assert (cert.verdict, cert.order) == ("jammed", 2), cert.reason
    route = cert.checks["route"]
    assert route["sdp"] == "scs" and route["fallbacks"][0]["stage"] == "sdp"


def test_hk_resolves_a_negative_eigenvalue_the_solve_near_zero_missed(monkeypatch):
    """When the LDLᵀ inertia counts a negative eigenvalue of H_k that the shift-invert solve
    near 0 did not return (seen on an MD ellipse packing: −0.089 missed, +0.0067 returned),
    hk_test solves again below the spectrum and tests that direction."""
    S2 = importlib.import_module("jamcert.pipeline.second_order")
    real = S2.smallest_eigs_shift_invert
    shifts = []

    def misses_negatives_near_zero(M, k=6, shift=-1.0, **kw):
        shifts.append(shift)
        w, X = real(M, k=k, shift=shift, **kw)
        if len(shifts) == 1:  # the solve near zero: lose what lies below 0
            keep = w >= 0
            return w[keep], X[:, keep]
        return w, X

    monkeypatch.setattr(S2, "smallest_eigs_shift_invert", misses_negatives_near_zero)
    cert = certify(scene("fig5_flexible"), method="sparse")
    assert (cert.verdict, cert.order, cert.evidence) == ("not_jammed", 2, "witness"), cert.reason
    assert len(shifts) == 2 and shifts[1] < shifts[0] < 0
    assert cert.checks["H_k"]["smallest_eigs"][0] < 0


def test_a_sparse_inconclusive_goes_to_dense_unless_dense_would_repeat_it(monkeypatch):
    """fig5_flexible on the sparse route with every motion check failing: H_k's floppy
    eigenvector was tested, the dense route would test the same direction — no fallback.
    The same scene with the sparse second order undecided ("zero within tolerance"): the
    dense route decides it."""
    S2 = importlib.import_module("jamcert.pipeline.second_order")
    monkeypatch.setattr(C, "SPARSE_FIRST_DOF", 0)
    with monkeypatch.context() as m:
        m.setattr(S2, "find_witness", lambda *a, **kw: (None, {"failed": "made to fail by the test"}))
        cert = certify(scene("fig5_flexible"))
    assert cert.verdict == "inconclusive" and cert.checks["route"]["fallbacks"] == []
    assert cert.checks["H_k"]["floppy_residual"] < 1e-8
    real = S2.smallest_eigs_shift_invert

    def undecided(M, **kw):  # the eigenvalues of H_k near 0 come back as zeros
        w, X = real(M, **kw)
        return np.zeros_like(w), X

    monkeypatch.setattr(S2, "smallest_eigs_shift_invert", undecided)
    monkeypatch.setattr(S2, "ldl_inertia", lambda *a, **kw: 0)
    cert = certify(scene("fig5_flexible"))
    assert (cert.verdict, cert.order, cert.evidence) == ("not_jammed", 2, "witness"), cert.reason
    fb = cert.checks["route"]["fallbacks"]
    assert [(f["stage"], f["tried"], f["then"]) for f in fb] == [("second_order", "sparse", "dense")]
    assert "zero within tolerance" in fb[0]["why"]


@pytest.mark.parametrize("delta, falls_back", [(1e-2, False), (1e-5, True)])
def test_no_stress_and_a_failed_flex_go_to_dense_only_near_the_rank_floor(monkeypatch, delta,
                                                                           falls_back):
    """fig5_near_concurrent (no self-stress; σ_min/σ_max ≈ 0.09 δ) on the sparse route with
    LP (14)'s flex made to fail its motion check: the dense route would solve the same
    LP (14) on the same A, so there is no fallback, unless σ_min lies within DECISION_BAND
    of the sparse zero floor (1e-7), where the SVD might count a stress the sparse
    spectrum did not."""
    monkeypatch.setattr(C, "SPARSE_FIRST_DOF", 0)
    monkeypatch.setattr(F, "find_witness", lambda *a, **kw: (None, {"failed": "made to fail by the test"}))
    cert = certify(fig5_near_concurrent(2.0, delta))
    assert cert.verdict == "inconclusive", cert.reason
    fb = cert.checks["route"]["fallbacks"]
    # (a fallback per analysis pass: the dense route's answer may restart it)
    assert bool(fb) is falls_back
    assert all((f["stage"], f["tried"], f["then"]) == ("second_order", "sparse", "dense") for f in fb)
    if not falls_back:
        assert "LP (14) flex failed the motion check" in cert.reason
        assert cert.checks["route"]["null_spaces"].startswith("sparse")


def test_a_decided_no_flex_is_not_asked_again(monkeypatch):
    """LP (14) 'optimal' with no strict flex is an answer, not a failure: no other backend."""
    wrapped, calls = _failing(lp.flex_strict_on_set, "clarabel",
                              lambda r: replace(r, found=False, q=None, status="optimal"))
    monkeypatch.setattr(lp, "flex_strict_on_set", wrapped)
    cert = certify(scene("three_contacts_nonconcurrent"))
    assert cert.verdict == "inconclusive" and "LP (14) found no strict flex" in cert.reason
    assert calls == ["clarabel"] and cert.checks["route"]["fallbacks"] == []


def test_sparse_null_spaces_that_disagree_fall_back_to_dense(monkeypatch):
    """The sparse counts of A and Aᵀ disagreeing (forced: the floppy-mode count of the Aᵀ
    solve made one too many) is an inconclusive of the sparse route: auto re-analyses on
    the dense SVD."""
    monkeypatch.setattr(C, "SPARSE_FIRST_DOF", 0)
    real = F.sparse_self_stresses

    def extra_stress(A, **kw):  # the Aᵀ call (M × N_f, M > N_f) returns one mode too many
        spec = real(A, **kw)
        if A.shape[0] < A.shape[1]:
            return spec
        S = np.hstack([spec.S, np.eye(spec.S.shape[0], 1)])
        return replace(spec, S=S)

    monkeypatch.setattr(F, "sparse_self_stresses", extra_stress)
    name = "triangular_lattice_disks"  # M > N_f: the AAᵀ branch, whose S count is re-checked
    fixed = certify(scene(name), method="sparse")
    assert fixed.verdict == "inconclusive" and "disagree" in fixed.reason
    cert = certify(scene(name))
    assert (cert.verdict, cert.order) == SCENES[name][1:3], cert.reason
    fb = cert.checks["route"]["fallbacks"]
    assert fb[0]["stage"] == "null_spaces" and "disagree" in fb[0]["why"]


def _restarting_packing():
    """Fig. 7's jammed disk, and far from it a mobile disk on three small fixed disks whose
    normals (0°, 45°, 90°) span a quarter plane only: its three contacts carry a self-stress
    of both signs, so LP (13) finds a non-strict stress, the disk is idle, and certify
    restarts with it a rattler — on the core alone, whose self-stress is unique."""
    from jamcert.packing import Packing

    ang = np.deg2rad([90.0, 210.0, 330.0])
    core = np.vstack([[0.0, 0.0], 2.0 * np.column_stack([np.cos(ang), np.sin(ang)])])
    loose_at, r = np.array([10.0, 0.0]), 0.5
    a2 = np.deg2rad([0.0, 45.0, 90.0])
    loose = np.vstack([loose_at, loose_at + (1.0 + r) * np.column_stack([np.cos(a2), np.sin(a2)])])
    return Packing(dim=2, centers=np.vstack([core, loose]),
                   semiaxes=np.array([[1.0, 1.0]] * 5 + [[r, r]] * 3), orientations=np.zeros(8),
                   frozen=np.array([False, True, True, True, False, True, True, True]))


def test_route_records_only_the_final_pass_after_a_rattler_restart(monkeypatch):
    calls = []
    real = lp.strict_self_stress

    def counted(*a, **kw):
        calls.append(kw.get("solver"))
        return real(*a, **kw)

    monkeypatch.setattr(lp, "strict_self_stress", counted)
    cert = certify(_restarting_packing())
    assert (cert.verdict, cert.order) == ("jammed", 1), cert.reason
    assert cert.rattlers == [4] and calls == ["clarabel"]  # the first pass ran LP (13)
    route = cert.checks["route"]
    assert route["self_stress"] == "the unique self-stress" and "lp" not in route


def test_hk_one_stress_counts_eigenvalues_below_the_margin(monkeypatch):
    """One self-stress on the sparse route: the LDLᵀ inertia is of H_k − DECISION_BAND·tol·I
    (the margins rule), as with several stresses — not of H_k itself."""
    from jamcert.tolerances import DECISION_BAND

    S2 = importlib.import_module("jamcert.pipeline.second_order")
    shifts, real = [], S2.ldl_inertia

    def spy(M, shift, *a, **kw):
        shifts.append(shift)
        return real(M, shift, *a, **kw)

    monkeypatch.setattr(S2, "ldl_inertia", spy)
    cert = certify(scene("fig5"), method="sparse")
    assert (cert.verdict, cert.order) == ("jammed", 2), cert.reason
    tol = cert.checks["H_k"]["zero_tol"]
    assert shifts == [pytest.approx(DECISION_BAND * tol)] and tol > 0


def test_lp14_chain_rules():
    chain = routes.lp_solvers("auto", "clarabel")
    assert routes.for_size(chain, 10) == ("clarabel", "highs", "scs")
    big = routes.SCS_FALLBACK_MAX_M + 1
    assert routes.for_size(chain, big) == ("clarabel", "highs")
    assert routes.for_size(("scs",), big) == ("scs",)  # a chosen backend is kept
    lo, hi = routes.LP14_DIRECT_M
    assert routes.lp14_solvers(chain, lo, 3) == ("highs_direct", "clarabel", "highs", "scs")
    assert routes.lp14_solvers(chain, hi, 3) == ("highs_direct", "clarabel", "highs")
    assert routes.lp14_solvers(chain, hi + 1, 3) == ("clarabel", "highs")
    assert routes.lp14_solvers(chain, lo - 1, 3) == chain
    assert routes.lp14_solvers(chain, lo, 2) == chain
    assert routes.lp14_solvers(("clarabel",), lo, 3) == ("clarabel",)


def test_a_flex_failing_its_motion_check_is_not_asked_of_another_backend(monkeypatch):
    wrapped, calls = _failing(lp.flex_strict_on_set, "none", lambda r: r)
    monkeypatch.setattr(lp, "flex_strict_on_set", wrapped)
    monkeypatch.setattr(F, "find_witness", lambda *a, **kw: (None, {"failed": "made to fail by the test"}))
    cert = certify(scene("three_contacts_nonconcurrent"))
    assert cert.verdict == "inconclusive" and "failed the motion check" in cert.reason
    assert calls == ["clarabel"] and cert.checks["route"]["fallbacks"] == []


def test_highs_direct_flex_matches_clarabel_on_lp14():
    cert = certify(scene("three_contacts_nonconcurrent"))
    A = cert.details["system"].A
    mask = np.ones(A.shape[1], dtype=bool)
    d = lp.flex_strict_on_set(A, mask, solver="highs_direct")
    ref = lp.flex_strict_on_set(A, mask, solver="clarabel")
    assert d.status == "optimal" and d.found and ref.found
    assert d.epsilon == pytest.approx(ref.epsilon, rel=1e-6)
    assert (A.T @ d.q).min() > 0.99 * d.epsilon  # strict on every contact, re-checked here
