"""The two stability studies of issue 15 pinned on both sides of their breaking points.

docs/stability.md ("The sphere point", "The stiffness k") has the sweeps
(benchmarks/stability_sphere_point.py, benchmarks/stability_stiffness.py); each test here
takes a point at least a decade away from the break it names, so no assertion hinges on
rounding.  The references are the scenes' constructions (jamcert.scenes: Fig. 5 is jammed
at order 2 for every α > 1, its flexible variant is not jammed, the ellipse among four is
jammed) and a dense eigenvalue computation of H_k.
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from jamcert import certify, scenes
from jamcert.errors import InaccurateSolveWarning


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
