"""Several self-stresses and no blocking one: the flex from the SDP's dual (issue 10, item 3).

References are independent of the code paths under test: the brute-force ζ over all pairs
and periodic images and the plain mover of tests/naive.py, and the counting of the
lattice's chains (one self-stress per row and per column, a rotation per ellipse and a
slide per row and column).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from naive import naive_canonical, naive_min_zeta, naive_move, naive_pair_zetas

from jamcert import certify
from jamcert.scenes import periodic_rectangular_lattice, rectangular_lattice

#: ζ is evaluated to ~1e-16; a witness must keep every pair at ζ ≥ −ZETA_ROUNDOFF.
ZETA_ROUNDOFF = 1e-13


@pytest.fixture(autouse=True)
def _sdp_route(monkeypatch):
    """These tests are about the SDP's dual: keep the dense SDP route at every size (beyond
    PRESTRESS_SDP_MAX_FLOPPY the pipeline uses the bundle method, tests/test_bundle.py)."""
    from jamcert.pipeline import first_order, second_order

    monkeypatch.setattr(first_order, "PRESTRESS_SDP_MAX_FLOPPY", 10**9)
    monkeypatch.setattr(second_order, "PRESTRESS_SDP_MAX_FLOPPY", 10**9)


def _certify(p):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # solver accuracy notes: the certificate re-checks them
        return certify(p)


def _confirm_motion(p, cert):
    """Move ``p`` by the reported motion with the naive mover at the reported times: no pair
    overlaps and every listed contact (with its periodic image) has opened."""
    v = np.asarray(cert.unjamming_motion["velocity"])
    a = np.asarray(cert.unjamming_motion["acceleration"])
    times = cert.checks["witness"]["times"]
    assert len(times) >= 2 and min(times) > 0
    keys = [naive_canonical(c[0], c[1], tuple(c[2])) for c in cert.contacts]
    for t in times:
        moved = naive_move(p, v * t + 0.5 * a * t * t)
        assert naive_min_zeta(moved) >= -ZETA_ROUNDOFF
        z = naive_pair_zetas(moved, cutoff=2.5)
        assert all(z[k] > 0 for k in keys)
    # it is a motion: something moved by more than rounding at the smallest time
    assert np.abs(v * min(times) + 0.5 * a * min(times) ** 2).max() > 1e-9


@pytest.mark.parametrize("nx, ny, alpha", [(6, 6, 1.5), (4, 4, 2.0), (5, 7, 1.2)])
def test_periodic_rectangular_lattice_unjams_at_second_order(nx, ny, alpha):
    p = periodic_rectangular_lattice(nx, ny, alpha)
    # the builder's contacts touch: brute force over every pair and image
    zetas = naive_pair_zetas(p, cutoff=2.5)
    for c in p.contacts:
        assert abs(zetas[naive_canonical(c[0], c[1], tuple(c[2]))]) < 1e-12
    assert naive_min_zeta(p) >= -1e-12
    cert = _certify(p)
    assert (cert.verdict, cert.order, cert.evidence) == ("not_jammed", 2, "witness"), cert.reason
    # one self-stress per row and column chain; rotations + slides − the pinned translation
    assert cert.n_stresses == nx + ny
    assert cert.n_floppy == nx * ny + nx + ny - 2
    # a strict self-stress exists, so no first-order flex: order 2 is the right order
    assert cert.checks["self_stress"]["kind"] == "strict"
    assert cert.checks["sdp"]["t"] < 0  # no self-stress blocks every floppy mode
    flex = cert.checks["sdp_flex"]
    assert flex["dual_epsilon"] > 0  # the dual Z itself: no stress blocks it (LP 19)
    assert flex["tries"] and flex["tries"][-1]["lp18_epsilon"] > 0
    _confirm_motion(p, cert)


def test_periodic_option_keeps_the_geometry():
    a = rectangular_lattice(5, 4, 1.5, periodic=True)
    b = rectangular_lattice(5, 4, 1.5)
    assert np.array_equal(a.centers, b.centers) and np.array_equal(a.semiaxes, b.semiaxes)
    assert not a.frozen.any() and a.periodic and len(a.contacts) == 2 * 5 * 4
    assert b.frozen.sum() == 2 * 5 + 2 * 4 - 4 and not b.periodic


@pytest.mark.parametrize("nx, ny, alpha", [(6, 6, 2.0), (4, 4, 1.5), (3, 3, 2.0)])
def test_frozen_ring_lattices_stay_jammed(nx, ny, alpha):
    cert = _certify(rectangular_lattice(nx, ny, alpha))
    assert (cert.verdict, cert.order) == ("jammed", 2), cert.reason
    assert "sdp_flex" not in cert.checks
    assert cert.max_eig_HV < 0


def test_every_candidate_failing_is_inconclusive_with_numbers(monkeypatch):
    # no motion check passes: the search must say inconclusive and report what it tried
    from jamcert.pipeline import second_order

    monkeypatch.setattr(second_order, "find_witness",
                        lambda *a, **k: (None, {"ok": False, "message": "forced failure"}))
    cert = _certify(periodic_rectangular_lattice(4, 4, 2.0))
    assert cert.verdict == "inconclusive" and cert.order == 2
    flex = cert.checks["sdp_flex"]
    assert 1 <= len(flex["tries"]) <= flex["n_candidates"]
    assert all({"kind", "hv_curvature", "lp18_epsilon", "screen"} <= set(t) for t in flex["tries"])
    assert "candidate flexes" in cert.reason
    assert cert.checks["witness"]["message"] == "forced failure"
