"""The witness check (issue 10): check times from both terms of the expansion (9), openings
that scale as predicted, motions that must move, unlisted touching pairs, near pairs, and
printed bounds rounded toward safety.  Motions are re-checked by the independent mover."""

from decimal import Decimal

import numpy as np
import pytest
from naive import naive_min_zeta, naive_move, naive_pair_zetas

from jamcert import Packing, certify
from jamcert.opt import lp
from jamcert.pipeline.certificate import format_bound
from jamcert.pipeline.witness import check_motion, expansion_terms, find_witness
from jamcert.scenes import SCENES, normal_feet, scene, tangent_center
from jamcert.tolerances import DEFAULT_CONTACT_TOL, NEAR_PAIR_BAND

#: ζ is evaluated to ~1e-16; a witness must keep every pair at ζ ≥ −ZETA_ROUNDOFF.
ZETA_ROUNDOFF = 1e-13


def _pmat(axes, th):
    c, s = np.cos(th), np.sin(th)
    R = np.array([[c, -s], [s, c]])
    return R @ np.diag(np.asarray(axes, float) ** 2) @ R.T


def concurrent_ellipse(alpha, point, feet, fixed_axes, fixed_turns):
    """A mobile ellipse (α, 1) at the origin touched by three fixed ellipses of other shapes
    (``fixed_axes``) and orientations (normal angle + ``fixed_turns``) at three of the feet
    of the normals through ``point`` (`normal_feet`): concurrent normals, so the torque
    about the point vanishes and there is one self-stress and one floppy mode (Fig. 5's
    construction with varied curvatures)."""
    ts = normal_feet(alpha, 1.0, point)
    PA = _pmat((alpha, 1.0), 0.0)
    centers, angles, axes = [np.zeros(2)], [0.0], [(alpha, 1.0)]
    for k, f in enumerate(feet):
        t = ts[f]
        x = np.array([alpha * np.cos(t), np.sin(t)])
        n = np.array([np.cos(t) / alpha, np.sin(t)])
        n /= np.linalg.norm(n)
        th = float(np.arctan2(n[1], n[0]) + fixed_turns[k])
        centers.append(tangent_center(np.zeros(2), PA, _pmat(fixed_axes[k], th), x, n)[0])
        angles.append(th)
        axes.append(tuple(fixed_axes[k]))
    return Packing(2, np.array(centers), np.array(axes, float), np.array(angles),
                   frozen=[False, True, True, True])


#: Found by a random scan of `concurrent_ellipse` (300 scenes): second-order flexible with a
#: small relative margin or |Q̈| ≫ |Q̇|; the check at times scaled by |Q̇| alone rejected them.
FLEXIBLE = {
    "small_margin_a": (1.993, (-0.535, -0.532), (0, 1, 3), ((2.99, 1.07), (2.15, 1.62), (1.98, 1.9)),
                       (2.72, 0.51, 2.25)),
    "small_margin_b": (2.175, (-0.728, -0.139), (0, 1, 3), ((1.66, 0.89), (2.69, 1.28), (1.24, 0.92)),
                       (2.23, 0.93, 2.3)),
    "large_qddot": (3.823, (-1.013, 0.358), (0, 2, 3), ((1.26, 0.32), (1.53, 1.42), (1.56, 0.63)),
                    (0.07, 1.26, 0.71)),
}


def _reduced(dof, local):
    """The reduced DOF vector whose expansion is the per-particle motion ``local``."""
    E = dof.expand(np.eye(dof.n_dof)).reshape(-1, dof.n_dof)
    return np.linalg.lstsq(E, np.asarray(local).reshape(-1), rcond=None)[0]


def _confirm_motion(p, cert):
    """The reported motion, moved by the independent mover at the reported times: no pair
    overlaps and every contact has opened."""
    v = np.asarray(cert.unjamming_motion["velocity"])
    a = np.asarray(cert.unjamming_motion["acceleration"])
    times = cert.checks["witness"]["times"]
    assert len(times) >= 2 and min(times) > 0
    pairs = [tuple(c[:2]) for c in cert.contacts]
    for t in times:
        moved = naive_move(p, v * t + 0.5 * a * t * t)
        assert naive_min_zeta(moved) >= -ZETA_ROUNDOFF
        z = naive_pair_zetas(moved, cutoff=2.5, skip_frozen_pairs=True)
        assert all(z[(i, j, (0, 0))] > 0 for i, j in pairs)
    return v, a


@pytest.mark.parametrize("name", list(FLEXIBLE))
def test_second_order_flex_with_large_acceleration_is_found(name):
    p = concurrent_ellipse(*FLEXIBLE[name])
    cert = certify(p)
    assert (cert.verdict, cert.order, cert.evidence) == ("not_jammed", 2, "witness"), cert.reason
    assert cert.n_stresses == 1 and cert.n_floppy == 1
    v, a = _confirm_motion(p, cert)
    w = cert.checks["witness"]
    assert w["ok"] and w["scaling"] <= 1.5 and w["window"] <= 1.0
    if name == "large_qddot":
        assert np.abs(a).max() > 10 * np.abs(v).max()


def test_first_order_flex_with_small_margin_is_found():
    """Same family, normals not positively spanning: LP (14) flex with a small margin."""
    p = concurrent_ellipse(3.06, (0.168, 0.253), (0, 2, 3), ((1.93, 0.37), (2.29, 1.19), (2.53, 1.43)),
                           (1.71, 1.79, 2.13))
    cert = certify(p)
    assert (cert.verdict, cert.order) == ("not_jammed", 1), cert.reason
    _confirm_motion(p, cert)


def test_openings_must_scale_as_predicted():
    """A second-order opening described as first order fails the ratio test (a test of the
    test: with the right prediction the same motion passes)."""
    cert = certify(concurrent_ellipse(*FLEXIBLE["large_qddot"]))
    bb_dof, system = cert.details["dof"], cert.details["system"]
    p = concurrent_ellipse(*FLEXIBLE["large_qddot"]).replace(frozen=[False, True, True, True])
    qd = _reduced(bb_dof, cert.unjamming_motion["velocity"])
    qdd = _reduced(bb_dof, cert.unjamming_motion["acceleration"])
    net = cert.details["network"]
    pairs = (net.i, net.j, net.image)
    terms = expansion_terms(system, qd, qdd)
    window = cert.checks["witness"]["window"]
    good = check_motion(p, bb_dof, pairs, qd, qdd, window=window, predicted=(terms["z1"], terms["z2"]))
    assert good.ok and good.scaling < 1.1
    wrong = check_motion(p, bb_dof, pairs, qd, qdd, window=window,
                         predicted=(terms["z2"], np.zeros_like(terms["z2"])))
    assert not wrong.ok and wrong.scaling > 2.5


@pytest.mark.parametrize("name", [n for n in SCENES if SCENES[n][1] == "jammed"])
def test_no_motion_of_a_jammed_scene_passes(name):
    """Along ± every floppy mode, with LP (18)'s best q̈ or none, no witness passes."""
    cert = certify(scene(name))
    V = cert.details["floppy_basis"]
    if V is None or V.shape[1] == 0:
        pytest.skip("no floppy mode")
    system, net, dof = cert.details["system"], cert.details["network"], cert.details["dof"]
    p = scene(name)
    for k in range(min(V.shape[1], 3)):
        for sign in (1.0, -1.0):
            qd = sign * V[:, k]
            res = lp.second_order_flex(system.A, system.quadratic_forms(qd))
            for qdd in (None, res.qdd):
                motion, record = find_witness(p.replace(contacts=None), dof, net, system, qd, qdd)
                assert motion is None and not record["ok"], (name, k, sign)


UNLISTED = ["fig5", "rectangular_lattice", "ellipsoid_among_six", "disk_among_three"]


@pytest.mark.parametrize("name", UNLISTED)
def test_unlisted_touching_pairs_never_give_not_jammed(name):
    p = scene(name)
    touching = {k for k, z in naive_pair_zetas(p, cutoff=2.5, skip_frozen_pairs=True).items()
                if abs(z) <= DEFAULT_CONTACT_TOL}
    cert = certify(p, contacts=[])
    assert cert.verdict == "inconclusive", cert.reason
    listed = {(q["pair"][0], q["pair"][1], tuple(q["pair"][2])) for q in cert.checks["unlisted_touching"]}
    assert listed == touching
    assert "trust_contacts" in cert.reason and "trust-contacts" in cert.summary()
    # trusting the (empty) list: still no motion, since none moves the particles measurably
    trusted = certify(p, contacts=[], trust_contacts=True)
    assert trusted.verdict == "inconclusive", trusted.reason
    assert "measurably" in trusted.checks["witness"]["message"]


def test_a_motion_that_does_not_move_fails():
    p = scene("fig5_flexible")
    cert = certify(p)
    dof, net = cert.details["dof"], cert.details["network"]
    qd = _reduced(dof, cert.unjamming_motion["velocity"])
    pairs = (net.i, net.j, net.image)
    assert check_motion(p, dof, pairs, qd, window=1.0).displacement > 1e-6
    tiny = check_motion(p, dof, pairs, qd, window=1e-290)
    assert not tiny.ok and "measurably" in tiny.message


def _open_contact(p, k, target):
    """``p`` with frozen particle k moved out along the contact normal until ζ(0, k) = target
    (secant steps on the independent ζ)."""
    n = p.centers[k] - p.centers[0]
    n /= np.linalg.norm(n)

    def zeta(delta):
        c = p.centers.copy()
        c[k] = c[k] + delta * n
        q = p.replace(centers=c, contacts=None)
        return q, naive_pair_zetas(q, cutoff=2.5)[(0, k, (0, 0))]

    d0, d1 = 0.0, 1e-9
    z0, z1 = zeta(d0)[1], zeta(d1)[1]
    q = p
    for _ in range(8):
        if abs(z1 - target) <= 1e-4 * target:
            break
        d0, d1, z0 = d1, d1 + (target - z1) * (d1 - d0) / (z1 - z0), z1
        q, z1 = zeta(d1)
    return q, z1


@pytest.mark.parametrize("name", ["disk_among_three", "fig5"])
def test_near_pair_is_named_with_the_tolerance_that_includes_it(name):
    tol = DEFAULT_CONTACT_TOL
    q, z = _open_contact(scene(name), 1, 2 * tol)
    assert abs(z - 2 * tol) < 0.01 * tol
    cert = certify(q)
    near = cert.checks["near_pairs"]
    assert [e["pair"][:2] for e in near] == [[0, 1]]
    assert abs(near[0]["factor"] - 2.0) < 0.02 and NEAR_PAIR_BAND >= near[0]["factor"]
    suggested = format_bound(1.5 * near[0]["zeta"], "upper")
    assert suggested in cert.reason and suggested in cert.summary() and "near_pairs" in cert.reason
    # the suggested tolerance does include the pair, and the original verdict comes back
    again = certify(q, contact_tol=float(suggested))
    assert "near_pairs" not in again.checks and again.n_contacts == certify(scene(name)).n_contacts
    assert again.verdict == SCENES[name][1]


def test_far_pairs_are_not_near():
    cert = certify(scene("fig5"))
    assert "near_pairs" not in cert.checks and "unlisted_touching" not in cert.checks


@pytest.mark.parametrize("x, kind, text", [(3.526, "lower", "3.52"), (-3.526, "upper", "-3.52"),
                                           (3.526, "upper", "3.53"), (-3.526, "lower", "-3.53"),
                                           (1.2345e-9, "upper", "1.24e-09"), (0.0, "lower", "0")])
def test_format_bound_examples(x, kind, text):
    assert format_bound(x, kind) == text


def test_format_bound_is_always_safe():
    """Against exact decimal comparison: lower bounds never above x, upper never below, and
    within one unit of the last printed digit."""
    rng = np.random.default_rng(3)
    for x in rng.standard_normal(300) * 10.0 ** rng.integers(-12, 12, 300):
        lo, hi = Decimal(format_bound(x, "lower")), Decimal(format_bound(x, "upper"))
        assert lo <= Decimal(float(x)) <= hi
        assert hi - lo <= Decimal(abs(float(x))) * Decimal("0.0101")
    with pytest.raises(ValueError, match="kind"):
        format_bound(1.0, "both")


def test_summary_prints_the_proved_bound_rounded_down():
    cert = certify(scene("fig5"), rigorous=True)
    lb = cert.rigorous["lower_bound"]
    line = next(s for s in cert.summary().splitlines() if "lambda_min(H_k) >=" in s)
    printed = Decimal(line.rsplit(">=", 1)[1].strip())
    assert printed <= Decimal(lb) and Decimal(lb) - printed < Decimal(lb) * Decimal("0.01")
