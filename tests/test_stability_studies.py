"""The stability studies of issue 15 pinned on both sides of their breaking points.

docs/stability.md ("The sphere point", "The stiffness k", "Distance to jamming",
"Conditioning", "Solver tolerances") has the sweeps (benchmarks/stability_*.py); each
test here takes a point at least a decade away from the break it names, so no assertion
hinges on rounding.  The references are the scenes' constructions (jamcert.scenes: Fig. 5
is jammed at order 2 for every α > 1, its flexible variant is not jammed, the ellipse among
four is jammed, Fig. 5 with non-concurrent normals is not jammed), the snapped packing's
verdict and contacts, SVDs of A and a dense eigenvalue computation of H_k.
"""

from __future__ import annotations

import functools
import warnings

import numpy as np
import pytest

from jamcert import certify, scenes
from jamcert.errors import InaccurateSolveWarning
from jamcert.geometry import contact_network
from jamcert.packing import Packing


def _certify(p, **kw):
    with warnings.catch_warnings():
        # the SDP near the sphere point warns of its own inaccuracy; the re-checks decide
        warnings.simplefilter("ignore", InaccurateSolveWarning)
        return certify(p, **kw)


# ------------------------------------------------------------------ the sphere point
# Breaks measured (docs/stability.md): the H_V test of Fig. 5 stops deciding below
# α − 1 ≈ 4e-9 (margin 3.6 (α − 1) against 10 × 1.5e-9); the witness of the flexible
# variant fails below α − 1 ≈ 1e-5; the SDP of the ellipse among four below ≈ 1e-8.
@pytest.mark.parametrize("name, eps, verdict", [
    ("fig5", 1e-2, "jammed"),
    ("fig5", 1e-7, "jammed"),
    ("ellipse_among_four", 1e-2, "jammed"),
    ("ellipse_among_four", 1e-6, "jammed"),
    ("fig5_flexible", 1e-2, "not_jammed"),
    ("fig5_flexible", 1e-4, "not_jammed"),
])
def test_sphere_point_decided_before_the_break(name, eps, verdict):
    c = _certify(scenes.scene(name, alpha=1.0 + eps), rigorous=True)
    assert (c.verdict, c.order) == (verdict, 2), c.reason
    if verdict == "jammed":
        assert c.evidence == "rigorous"
        # the certified margin is a lower bound of the float one, and not far below it
        margin = abs(c.max_eig_HV)
        assert 0.5 * margin < c.rigorous["lower_bound"] <= margin * (1 + 1e-6)


@pytest.mark.parametrize("name, eps, truth", [
    ("fig5", 1e-11, "jammed"),
    ("ellipse_among_four", 1e-10, "jammed"),
    ("fig5_flexible", 1e-7, "not_jammed"),
    ("fig5_flexible", 1e-11, "not_jammed"),
])
def test_sphere_point_past_the_break_is_never_wrong(name, eps, truth):
    c = _certify(scenes.scene(name, alpha=1.0 + eps), rigorous=True)
    assert c.verdict in (truth, "inconclusive"), c.reason
    if c.verdict == "inconclusive":
        assert c.reason


@pytest.mark.parametrize("eps, scale", [(1e-14, 1.0), (1e-15, 1.0), (1e-14, 0.7)])
def test_shape_rtol_merge_gives_no_false_jammed(eps, scale):
    """α − 1 within SHAPE_RTOL: the ellipse was analysed as a disk (no rotation), and the
    flexible variant, which the rotation about I unjams, came out ``jammed``, order 1,
    rigorous.  It must be ``inconclusive`` with the merged particle named (also when
    certify rescales the packing to its length unit, here 0.7)."""
    c = _certify(scenes.fig5_flexible(alpha=1.0 + eps).rescaled(scale), rigorous=True)
    assert c.verdict == "inconclusive", c.reason
    assert [r["particle"] for r in c.checks["merged_shapes"]] == [0]
    assert "shape_rtol" in c.reason
    assert "merged shape model only" in c.summary()  # the proof line says whose proof it is


def test_exactly_equal_semiaxes_are_no_merge():
    c = _certify(scenes.disk_among_three())
    assert (c.verdict, c.order) == ("jammed", 1)
    assert "merged_shapes" not in c.checks


# ------------------------------------------------------------------ the stiffness k
# Fig. 5 at α − 1 = 1e-6 (margin λ_min(H_k) → 3.59e-6 for large k, k_ref = 0.33):
# measured (docs/stability.md), H_k is indefinite up to k ≈ 3 k_ref and positive definite
# from 30 k_ref on; Rump's test proves up to k = 1e8 (3e8 k_ref) and fails from 1e9
# (its shift c ≈ 1e-5 exceeds the margin); certify's k is PAPER_K·k_ref = 3.3e5.
SMALL_MARGIN = 1e-6


def _jammed_system(p):
    c = _certify(p)
    assert (c.verdict, c.order) == ("jammed", 2)
    return c, c.details["system"], np.asarray(c.self_stress, dtype=float)


def _dense_lmin(system, f, k):
    Hk = k * system.gram().toarray() - system.stress_matrix(f).toarray()
    return float(np.linalg.eigvalsh(Hk)[0])


@pytest.mark.parametrize("build", [lambda: scenes.fig5(alpha=1.0 + SMALL_MARGIN),
                                   lambda: scenes.rectangular_lattice(4, 4)])
def test_chosen_k_proves_within_the_window(build):
    p = build()
    c = _certify(p, rigorous=True)
    assert (c.verdict, c.evidence) == ("jammed", "rigorous"), c.reason
    _, system, _ = _jammed_system(p)
    k = c.rigorous["k"]
    lmin = _dense_lmin(system, np.asarray(c.self_stress), k)
    # a lower bound, and a tight one: the chosen k is not at the edge of the window
    assert 0.9 * lmin < c.rigorous["lower_bound"] <= lmin * (1 + 1e-6)


def test_k_far_too_small_does_not_prove_and_says_why():
    from jamcert.verify import prove_jammed, reference_stiffness

    p = scenes.fig5(alpha=1.0 + SMALL_MARGIN)
    _, system, f = _jammed_system(p)
    k = 0.1 * reference_stiffness(system.A, H=system.stress_matrix(f))
    assert _dense_lmin(system, f, k) < -0.1  # H_k indefinite: the reason it cannot prove
    r = prove_jammed(system, f, k=k)
    assert not r["proved"] and "Cholesky" in r["message"]
    c = _certify(p, rigorous=True, k=k)
    # the verdict stays the float test's; the reason says the proof failed
    assert (c.verdict, c.evidence) == ("jammed", "numerical")
    assert "rigorous proof failed" in c.reason


def test_k_far_too_large_gives_no_false_verdict():
    p = scenes.fig5(alpha=1.0 + SMALL_MARGIN)
    _, system, f = _jammed_system(p)
    lmin = _dense_lmin(system, f, 1e6)
    c = _certify(p, rigorous=True, k=1e13)  # 4 decades past the measured break
    assert c.verdict == "jammed"
    if c.evidence == "rigorous":
        assert c.rigorous["lower_bound"] <= lmin * (1 + 1e-3)
    else:
        assert "rigorous proof failed" in c.reason


@pytest.mark.parametrize("method", ["rump", "interval_cholesky"])
def test_no_k_proves_the_flexible_variant(method):
    """Second-order flexible with a unique stress: H_k is indefinite for every k (its floppy
    direction has curvature +H_V), and no k of 1e0 … 1e12 may give a proof."""
    from jamcert.verify import prove_jammed

    c = _certify(scenes.fig5_flexible())
    assert c.verdict == "not_jammed"
    system, f = c.details["system"], np.asarray(c.self_stress, dtype=float)
    for e in range(0, 13, 2):
        k = 10.0**e
        assert _dense_lmin(system, f, k) < 0
        assert not prove_jammed(system, f, k=k, method=method)["proved"]


def test_ldl_inertia_counts_the_negative_eigenvalues_that_shift_invert_misses():
    """At too small a k, shift-invert near −HK_SHIFT_RTOL·max|H| returns the eigenvalue
    nearest the shift (measured on the 100-ellipse MD packing at k = 1e2: +0.0203 while
    λ_min = −0.0285), so the sparse route's H_k test rests on the LDLᵀ inertia: it must
    count exactly the negative eigenvalues of the dense reference, at every k."""
    from jamcert.rigidity.spectral import ldl_inertia
    from jamcert.verify import reference_stiffness

    _, system, f = _jammed_system(scenes.rectangular_lattice(4, 4))
    H = system.stress_matrix(f)
    k_ref = reference_stiffness(system.A, H=H)
    counts = []
    for g in (0.1, 1.0, 10.0, 1e3, 1e6):
        Hk = (g * k_ref * system.gram() - H).tocsc()
        w = np.linalg.eigvalsh(Hk.toarray())
        # no eigenvalue near 0 (the count must not hinge on rounding)
        assert np.min(np.abs(w)) > 1e-8 * np.max(np.abs(w))
        counts.append(int(np.sum(w < 0)))
        assert ldl_inertia(Hk, 0.0) == counts[-1]
    assert counts[0] > 0 and counts[-1] == 0  # both sides of the window


@pytest.mark.parametrize("semiaxes, dof", [((1.0 + 1e-15, 1.0, 1.0), 3),  # a sphere: no rotation
                                           ((2.0, 1.5, 1.5 * (1 + 1e-15)), 5)])  # a spheroid: 2 of 3
def test_shape_rtol_merge_in_3d(semiaxes, dof):
    """The same in 3D: the ellipsoid among six counted as a sphere or a spheroid."""
    c = _certify(scenes.ellipsoid_among_six(semiaxes=semiaxes), rigorous=True)
    assert c.n_dof == dof
    assert c.verdict == "inconclusive", c.reason
    (row,) = c.checks["merged_shapes"]
    assert row["particle"] == 0 and 0 < row["relative_difference"] < 1e-14
    assert c.rigorous.get("merged_shapes") is True


# ------------------------------------------------------------------ distance to jamming
# Measured (docs/stability.md, "Distance to jamming"; 60 binary disks/ellipses α = 1.5,
# seed 1): the median ζ of the jamming point's contacts in the MD packing is ≈ 2/p up to
# p ≈ 1e8 (where the generator's pressure saturates); certify on the MD list is right
# (disks: jammed) at p = 1e4, 1e5 and inconclusive from 1e6 (the list misses 5-10
# contacts of the jamming point); the default contact rule (|ζ| ≤ 1e-9) misses almost
# every contact at every p; the snap works from p = 1e4 (ellipses) and refuses at 1e3.
class TestDistanceToJamming:
    @staticmethod
    @functools.cache
    def md(ratio, pressure):
        from jamcert.md import generate_packing

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return generate_packing(60, 2, ratio=ratio, target_pressure=pressure, rng=1,
                                    mixture="binary")

    @staticmethod
    @functools.cache
    def snapped(ratio, pressure):
        from jamcert import snap_to_contact

        return snap_to_contact(TestDistanceToJamming.md(ratio, pressure)[0]).packing

    @pytest.mark.parametrize("ratio, pressure, order", [(1.0, 1e4, 1), (1.0, 1e7, 1), (1.5, 1e4, 2)])
    def test_snapped_packing_is_jammed_and_its_gaps_scale_like_one_over_p(self, ratio, pressure, order):
        p, _, _, stats = self.md(ratio, pressure)
        ref = self.snapped(ratio, pressure)
        c = _certify(ref)
        assert (c.verdict, c.order) == ("jammed", order), c.reason
        # free volume: the gaps of the jamming point's contacts are ~d/p (measured 1.6 … 2.5)
        z = contact_network(p.replace(contacts=ref.contacts), n_near=0, check_overlaps=False).zeta
        assert 0.5 < np.median(z) * stats["pressure_final"] < 5

    def test_md_list_is_right_a_decade_before_its_break(self):
        p = self.md(1.0, 1e4)[0]
        c = _certify(p)
        assert (c.verdict, c.order) == ("jammed", 1), c.reason

    @pytest.mark.parametrize("ratio, pressure", [(1.0, 1e7), (1.5, 1e7)])
    def test_md_list_past_its_break_is_inconclusive_or_the_snapped_verdict(self, ratio, pressure):
        # past p ~ 1e6 the MD list misses contacts of the jamming point (5-10 for disks) or
        # not, depending on the trajectory, which depends on the CPU numba compiles for:
        # on one machine the disks' list at 1e7 had 97 contacts on 98 DOFs (inconclusive),
        # on another a strict self-stress. Either way no verdict the jamming point (the
        # snap) contradicts, and a `jammed` says that its listed contacts are open
        c = _certify(self.md(ratio, pressure)[0])
        assert c.verdict in ("inconclusive", "jammed"), c.reason
        if c.verdict == "jammed":
            assert "listed contact(s) are open" in c.reason and "--snap" in c.reason, c.reason
            ref = _certify(self.snapped(ratio, pressure))
            assert (ref.verdict, ref.order) == ("jammed", c.order), ref.reason

    @pytest.mark.parametrize("ratio, pressure", [(1.0, 1e4), (1.0, 1e7), (1.5, 1e7)])
    def test_default_contact_rule_is_never_jammed_off_the_jamming_point(self, ratio, pressure):
        # without the list, |ζ| ≤ 1e-9 finds (almost) no contact: rattlers moved by a checked
        # motion (true of the packing as given: its gaps are open) with the snap hint
        c = _certify(self.md(ratio, pressure)[0].replace(contacts=None))
        assert c.verdict in ("not_jammed", "inconclusive"), c.reason
        if c.verdict == "not_jammed":
            assert c.evidence == "witness" and "not at a jamming point" in c.reason

    def test_below_where_the_snap_works_nothing_is_called_jammed(self):
        # ellipses at p = 1e3 (no MD list: the proposal from the gaps): the chain refused
        # as a climb on one machine's trajectory, and on another returned a touching
        # packing whose one self-stress has both signs (inconclusive: the LP (14) flex
        # fails its motion check); a `jammed` there would need its proof
        from jamcert import snap_to_contact
        from jamcert.errors import NotNearJammingError

        try:
            out = snap_to_contact(self.md(1.5, 1e3)[0]).packing
        except NotNearJammingError as exc:
            assert "climbs" in str(exc)
            return
        c = _certify(out, rigorous=True)
        assert c.verdict in ("inconclusive", "not_jammed") or c.evidence == "rigorous", c.reason
        if c.verdict == "not_jammed":
            assert c.evidence == "witness", c.reason


# ------------------------------------------------------------------ conditioning
# Measured (docs/stability.md, "Conditioning"): no break up to aspect ratio 10 or size
# ratio 10 (cond(A) ≤ 17 in the scenes, margins grow with α); near-concurrent normals
# (scenes.fig5_near_concurrent, truth not_jammed for every δ > 0) are decided by a
# checked motion down to δ = 1e-4; below, σ_min ≈ 0.09 δ σ_max is counted as zero (by
# the auto rank rule's gap for δ ≳ 1e-8, by the fixed floor RANK_RTOL below) and the
# ellipse is analysed as Fig. 5.
class TestConditioning:
    @pytest.mark.parametrize("name", ["fig5", "ellipse_among_four"])
    @pytest.mark.parametrize("alpha", [1.5, 10.0])
    def test_aspect_ratio_up_to_ten_is_proved(self, name, alpha):
        c = _certify(scenes.scene(name, alpha=alpha), rigorous=True)
        assert (c.verdict, c.order, c.evidence) == ("jammed", 2, "rigorous"), c.reason

    def test_lattice_of_aspect_ratio_ten_is_proved(self):
        c = _certify(scenes.rectangular_lattice(4, 4, alpha=10.0), rigorous=True)
        assert (c.verdict, c.order, c.evidence) == ("jammed", 2, "rigorous"), c.reason

    @pytest.mark.parametrize("ratio", [1.4, 10.0])
    def test_small_disk_among_three_large_ones_is_proved(self, ratio):
        R = ratio
        ang = np.deg2rad([90.0, 210.0, 330.0])
        centers = np.vstack([[0.0, 0.0], (1.0 + R) * np.column_stack([np.cos(ang), np.sin(ang)])])
        p = Packing(dim=2, centers=centers, semiaxes=np.vstack([[1.0, 1.0]] + [[R, R]] * 3),
                    orientations=np.zeros(4), frozen=np.array([False, True, True, True]),
                    contacts=[(0, 1), (0, 2), (0, 3)])
        c = _certify(p, rigorous=True)
        assert (c.verdict, c.order, c.evidence) == ("jammed", 1, "rigorous"), c.reason

    @pytest.mark.parametrize("delta", [1e-2, 1e-3])
    def test_near_concurrent_normals_unjam_by_a_checked_motion(self, delta):
        # δ = 1e-3 was `jammed`, order 2, evidence rigorous before the fix: the auto rank
        # rule counted σ = 9e-5 σ_max as zero and the proof ran on an approximate stress
        p = scenes.fig5_near_concurrent(2.0, delta)
        for kw in ({}, {"rigorous": True}):
            c = _certify(p, **kw)
            assert (c.verdict, c.order, c.evidence) == ("not_jammed", 1, "witness"), c.reason
        # the independent reference: A is 3 × 3 and nonsingular, σ_min ∝ δ
        A = c.details["system"].A
        s = np.linalg.svd(A.toarray() if hasattr(A, "toarray") else np.asarray(A), compute_uv=False)
        assert 0.02 * delta < s[-1] / s[0] < 0.5 * delta

    def test_approximate_stress_is_never_rigorous(self):
        c = _certify(scenes.fig5_near_concurrent(2.0, 1e-6), rigorous=True)
        assert c.evidence != "rigorous", c.reason
        rec = c.checks["approximate_stress"]
        assert rec["zero_rtol"] > 1e-8 and rec["fixed_floor_verdict"] == "inconclusive"

    @pytest.mark.parametrize("delta", [1e-5, 1e-6, 1e-7])
    def test_near_concurrent_normals_in_the_gap_band_are_not_jammed(self, delta):
        # was `jammed` (numerical), a strict xfail: the gap rule's approximate stress has a
        # defect ~0.1 delta while the contacts touch to rounding, so no nearby network
        # explains it (GAP_EXPLAINS_DEFECT); the truth is not_jammed for every delta > 0
        c = _certify(scenes.fig5_near_concurrent(2.0, delta))
        assert c.verdict == "inconclusive", c.reason
        rec = c.checks["approximate_stress"]
        assert rec["max_contact_zeta"] < 1e-14 and 0.01 * delta < rec["defect"] < delta
        assert "no exact self-stress" in c.reason

    def test_an_approximate_stress_explained_by_gaps_still_decides(self):
        # the other side of the rule: the same contacts listed with the ellipse shrunk by
        # 1e-5 (gaps |zeta| ~1.3e-5 against a defect ~1e-7, as in an MD list) keep the gap
        # rule's verdict about the listed network closed at its jamming point
        from jamcert.geometry.contacts import pair_keys

        p = scenes.fig5_near_concurrent(2.0, 1e-6)
        net = certify(p).details["network"]
        semi = p.semiaxes.copy()
        semi[~p.frozen] *= 1 - 1e-5
        c = _certify(p.replace(semiaxes=semi, contacts=pair_keys(net.i, net.j, net.image)))
        assert (c.verdict, c.order) == ("jammed", 2), c.reason
        rec = c.checks["approximate_stress"]
        assert rec["max_contact_zeta"] > 1e2 * rec["defect"]
        assert "open" in c.reason and "no exact self-stress" not in c.reason

    def test_below_the_rank_floor_it_is_fig5(self):
        # σ_min ≈ 9e-13 σ_max < RANK_RTOL: the certifier's resolution ends; the stored Fig. 5
        # itself is non-concurrent by ~1e-16, so it is the same verdict by the same rule
        c = _certify(scenes.fig5_near_concurrent(2.0, 1e-11), rigorous=True)
        ref = _certify(scenes.fig5(2.0), rigorous=True)
        assert (c.verdict, c.order, c.evidence) == (ref.verdict, ref.order, ref.evidence)
        assert c.checks["null_spaces"]["zero_rtol"] < 1e-10


# ------------------------------------------------------------------ solver tolerances
# Measured (docs/stability.md, "Solver tolerances"): at the project's default options every
# backend's answer is right; at settings ≥ 1e-6 the backends report `optimal` for LP (13)
# on fig5_near_concurrent(δ = 1e-6), which has no self-stress (σ_min/σ_max ≈ 1e-7), and
# for the SDP of the ellipse among four at α − 1 = 1e-6 (t* = 8e-6) with a t more than 10 %
# off or of the wrong sign; the re-checks of the solver layer call those answers inaccurate.
class TestSolverTolerances:
    def test_lp13_without_a_self_stress_is_infeasible_at_the_defaults(self):
        from jamcert.opt import lp

        A = certify(scenes.fig5_near_concurrent(2.0, 1e-6)).details["system"].A
        A = A.toarray() if hasattr(A, "toarray") else np.asarray(A)
        s = np.linalg.svd(A, compute_uv=False)
        assert s[-1] / s[0] > 1e-8  # the reference: A is nonsingular, no self-stress
        for solver in ("clarabel", "highs"):
            r = lp.strict_self_stress(A, solver=solver, find_flex=False)
            assert r.kind == "none" and r.f is None, r.message

    @pytest.mark.parametrize("solver, options", [
        ("clarabel", {"tol_feas": 1e-3, "tol_gap_abs": 1e-3, "tol_gap_rel": 1e-3}),
        ("highs", {"highs_options": {"primal_feasibility_tolerance": 1e-4,
                                     "dual_feasibility_tolerance": 1e-4}}),
    ])
    def test_lp13_optimal_at_a_loose_setting_is_not_taken(self, solver, options):
        from jamcert.opt import lp

        A = certify(scenes.fig5_near_concurrent(2.0, 1e-6)).details["system"].A
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InaccurateSolveWarning)
            r = lp.strict_self_stress(A, solver=solver, solver_options=options, find_flex=False)
        assert r.lp.backend_status == "optimal"  # the backend's claim, within its tolerance
        assert r.status != "optimal", r.message  # the re-check on the original A refuses it

    def _sdp_input(self):
        c = certify(scenes.ellipse_among_four(1.0 + 1e-6))
        d = c.details
        from jamcert.rigidity.spectral import projected_stress

        S, V, system = d["stress_basis"], d["floppy_basis"], d["system"]
        G = np.stack([projected_stress(V, system.stress_matrix(S[:, q])) for q in range(S.shape[1])])
        return S, G

    def test_sdp_at_the_defaults_finds_the_margin(self):
        from jamcert.opt import sdp

        S, G = self._sdp_input()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InaccurateSolveWarning)
            r = sdp.prestress_stability(S, G, solver="scs", method="direct")
        # t* = 8 (α − 1) to first order (H_V = f_curv h_curv + f_flat h_flat, h_flat = −h_curv)
        assert r.status == "optimal" and 7.9e-6 < r.t < 8.1e-6, r.message

    @pytest.mark.parametrize("solver", ["clarabel", "scs"])
    def test_sdp_at_a_loose_setting_is_inaccurate_and_its_t_a_lower_bound(self, solver):
        from jamcert.opt import sdp

        S, G = self._sdp_input()
        opts = ({"tol_feas": 1e-3, "tol_gap_abs": 1e-3, "tol_gap_rel": 1e-3} if solver == "clarabel"
                else {"eps_abs": 1e-3, "eps_rel": 1e-3})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", InaccurateSolveWarning)
            r = sdp.prestress_stability(S, G, solver=solver, method="direct", solver_options=opts)
        assert r.status != "optimal", r.message
        assert r.t is None or r.t < 8.1e-6  # recomputed from w: never above the optimum
