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


@pytest.mark.parametrize("eps", [1e-14, 1e-15])
def test_shape_rtol_merge_gives_no_false_jammed(eps):
    """α − 1 within SHAPE_RTOL: the ellipse was analysed as a disk (no rotation), and the
    flexible variant, which the rotation about I unjams, came out ``jammed``, order 1,
    rigorous.  It must be ``inconclusive`` with the merged particle named."""
    c = _certify(scenes.fig5_flexible(alpha=1.0 + eps), rigorous=True)
    assert c.verdict == "inconclusive", c.reason
    assert [r["particle"] for r in c.checks["merged_shapes"]] == [0]
    assert "shape_rtol" in c.reason


def test_exactly_equal_semiaxes_are_no_merge():
    c = _certify(scenes.disk_among_three())
    assert (c.verdict, c.order) == ("jammed", 1)
    assert "merged_shapes" not in c.checks
