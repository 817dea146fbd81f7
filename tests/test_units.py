"""Verdicts do not depend on the length unit (issue 10, item 7).

Translations and rotations share one DOF vector, so floppy modes, H_V and motion checks
compare a length with a radian; the certifier computes with lengths in a particle size
(`Packing.length_unit`) and reports motions in the user's units.  Reference: the same
scene in its own units (a unit of 1), certified by the same code.
"""

import numpy as np
import pytest
from naive import naive_min_zeta, naive_move

import jamcert
from jamcert.scenes import SCENES, scene

#: Scales of the whole scene: SI-like, an odd factor (not a power of two), and large.
SCALES = (1e-8, 1e-6, 3.7e-3, 1e6, 1e8)

#: max eig H_V is dimensionless after the rescaling; the SDP's solver tolerance (~1e-9
#: relative on the lattices) is what remains.
MARGIN_RTOL = 1e-6


@pytest.fixture(scope="module")
def reference():
    return {name: jamcert.certify(scene(name)) for name in SCENES}


@pytest.mark.parametrize("name", list(SCENES))
@pytest.mark.parametrize("s", SCALES)
def test_scaled_scene_keeps_verdict_and_margin(reference, name, s):
    ref = reference[name]
    cert = jamcert.certify(scene(name).rescaled(s))
    assert (cert.verdict, cert.order, cert.evidence) == (ref.verdict, ref.order, ref.evidence), cert.reason
    assert (cert.n_contacts, cert.n_stresses, cert.n_floppy) == (ref.n_contacts, ref.n_stresses, ref.n_floppy)
    if ref.max_eig_HV is not None:
        assert cert.max_eig_HV == pytest.approx(ref.max_eig_HV, rel=MARGIN_RTOL)
    assert cert.checks["length_unit"] == pytest.approx(s * ref.checks["length_unit"], rel=1e-15)


@pytest.mark.parametrize("s", (1e-6, 3.7e-3, 1e6))
def test_unjamming_motion_is_reported_in_user_units(reference, s):
    """The witness of a flexible scene, scaled: translations scale with the unit, rotations
    do not, and moving the scaled packing along it opens every contact (independent mover)."""
    ref = reference["fig5_flexible"]
    p = scene("fig5_flexible").rescaled(s)
    cert = jamcert.certify(p)
    assert cert.verdict == "not_jammed" and cert.evidence == "witness"
    v, v0 = cert.unjamming_motion["velocity"], ref.unjamming_motion["velocity"]
    d = p.dim
    scale = np.abs(v0).max() / np.abs(v[:, d:]).max() if np.abs(v[:, d:]).max() else 1.0
    np.testing.assert_allclose(v[:, :d] * scale, s * v0[:, :d], rtol=1e-6, atol=1e-9 * s * np.abs(v0).max())
    np.testing.assert_allclose(v[:, d:] * scale, v0[:, d:], rtol=1e-6, atol=1e-9 * np.abs(v0).max())
    a = cert.unjamming_motion["acceleration"]
    t = 1e-3 / np.abs(v[:, d:]).max()
    moved = naive_move(p, v * t + 0.5 * a * t * t)
    assert naive_min_zeta(moved) > 0.0


def test_rigorous_proof_on_an_odd_unit(reference):
    """A unit that is not a power of two: the proof runs on an exact copy of the stored
    geometry and still succeeds (H_k of the two copies are congruent)."""
    cert = jamcert.certify(scene("fig5").rescaled(3.7e-3), rigorous=True)
    assert (cert.verdict, cert.order, cert.evidence) == ("jammed", 2, "rigorous")
