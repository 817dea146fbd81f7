"""Tests of the event-driven MD (jamcert.md): conservation, no overlaps, jamming numbers.

Reference values: binary disks (1 : 1.4, one third large) jam at φ_J ≈ 0.84 and
monodisperse spheres at φ_J ≈ 0.64, both isostatic (Z̄ = 2d after rattler removal)
— Donev et al., PRE 75, 051304 (2007), Sec. I.A and VI; O'Hern et al., PRE 68, 011306.
"""

import numpy as np
import pytest
from naive import naive_min_zeta

from jamcert.geometry.contacts import remove_rattlers
from jamcert.md import MDEngine, generate_packing, network
from jamcert.md import _kernels as K
from jamcert.md import generate as G
from jamcert.packing import Packing

#: Energy and momentum are conserved to rounding: collisions conserve them exactly
#: in exact arithmetic, so drift over ~1e4 collisions stays ~1e-12 relative.
CONSERVATION_RTOL = 1e-9

#: Overlap tolerance on ζ: collisions are located to a gap of CONTACT_TOL·R ≈ 1e-12 R,
#: ζ ≈ 2h/(r·n) so rounding-level overlaps are |ζ| ≲ 1e-11.
OVERLAP_TOL = 1e-9


def naive_sphere_time(r0, vr, sig, gsig, tmax=100.0, n=200001):
    """First τ at which |r0 + vr τ| − (sig + gsig τ) changes sign, by dense sampling."""
    tau = np.linspace(0.0, tmax, n)
    gap = np.linalg.norm(r0[None, :] + tau[:, None] * vr[None, :], axis=1) - (sig + gsig * tau)
    idx = np.flatnonzero(gap <= 0.0)
    return np.inf if idx.size == 0 else tau[idx[0]]


def small_engine(dim, n_side, ratio=1.0, spacing=3.0, rng=0, frozen=None, periodic=True):
    rng = np.random.default_rng(rng)
    grid = np.stack(np.meshgrid(*([np.arange(n_side)] * dim), indexing="ij"), -1)
    centers = grid.reshape(-1, dim) * spacing + 0.5 * spacing
    n = centers.shape[0]
    one = np.array([ratio, 1.0]) if dim == 2 else np.array([ratio, np.sqrt(ratio), 1.0])
    a = np.tile(one, (n, 1))
    orient = G.random_orientations(n, dim, rng)
    box = np.eye(dim) * spacing * n_side if periodic else None
    om = rng.normal(size=(n,) if dim == 2 else (n, 3))
    e = MDEngine(dim, centers, a, orient, box=box, frozen=frozen,
                 velocities=rng.normal(size=(n, dim)), omegas=om)
    e.thermostat(1.0)
    return e


def test_sphere_time_matches_naive():
    rng = np.random.default_rng(3)
    for _ in range(30):
        r0 = rng.normal(size=2) * 3
        vr = rng.normal(size=2)
        sig = 1.0
        if np.linalg.norm(r0) < 1.2:
            continue
        gsig = abs(rng.normal()) * 0.1
        x = np.array([[0.0, 0.0], r0])
        v = np.array([[0.0, 0.0], vr])
        tau = K._sphere_pair_time(x, v, np.zeros(2), 0, 1, np.zeros(2), 0.0, sig, gsig)
        ref = naive_sphere_time(r0, vr, sig, gsig)
        if np.isinf(ref):
            assert tau > 99.9
        else:
            assert tau == pytest.approx(ref, abs=1e-3)


@pytest.mark.parametrize("dim,ratio", [(2, 1.0), (3, 1.0), (2, 2.0), (3, 1.8)])
def test_conservation_and_no_overlap(dim, ratio):
    e = small_engine(dim, 4 if dim == 2 else 3, ratio=ratio, spacing=2.0 * ratio + 0.4)
    et0, er0 = e.kinetic()
    p0 = e.momentum()
    for _ in range(5):
        res = e.run_cycle(400)
        assert res["collisions"] > 0
        assert e.min_zeta() > -OVERLAP_TOL
        et, er = e.kinetic()
        assert et + er == pytest.approx(et0 + er0, rel=CONSERVATION_RTOL)
        assert np.allclose(e.momentum(), p0, atol=CONSERVATION_RTOL * np.sqrt(et0))
    assert e.totals["maxiter"] == 0


@pytest.mark.parametrize("dim,ratio", [(2, 1.0), (2, 2.0), (3, 1.0)])
def test_growth_never_overlaps(dim, ratio):
    e = small_engine(dim, 4 if dim == 2 else 3, ratio=ratio, spacing=2.0 * ratio + 0.4)
    phi0 = e.packing_fraction()
    for _ in range(6):
        e.thermostat(1.0)
        e.run_cycle(300, g=0.02, t_stop=1.0)
        assert e.min_zeta() > -OVERLAP_TOL
    assert e.packing_fraction() > phi0


def test_frozen_particles_do_not_move():
    frozen = np.zeros(16, bool)
    frozen[[0, 5, 10]] = True
    e = small_engine(2, 4, ratio=1.0, spacing=2.4, frozen=frozen)
    x0 = e.x[frozen].copy()
    et0, er0 = e.kinetic()
    for _ in range(4):
        e.run_cycle(300)
        assert e.min_zeta() > -OVERLAP_TOL
    assert np.array_equal(e.x[frozen], x0)
    et, er = e.kinetic()
    assert et + er == pytest.approx(et0 + er0, rel=CONSERVATION_RTOL)


def test_nonperiodic_with_frozen_cage():
    # one mobile disk among three frozen ones, no box: it can never escape
    # frozen centres 2.3 from the origin: gaps 0.3 to the mobile disk, and 1.98 < 2
    # between frozen neighbours, so the mobile disk cannot slip out
    c = np.array([[0.0, 0.0], [2.3, 0.0], [-1.15, 1.99186], [-1.15, -1.99186]])
    e = MDEngine(2, c, np.ones((4, 2)), np.zeros(4), box=None,
                 frozen=np.array([False, True, True, True]), velocities=[[1.0, 0.3]] + [[0, 0]] * 3)
    e.run_cycle(2000)
    assert e.min_zeta() > -OVERLAP_TOL
    assert np.linalg.norm(e.x[0]) < 1.0
    assert e.kinetic()[0] == pytest.approx(0.5 * (1.0 + 0.09), rel=CONSERVATION_RTOL)


def test_count_gap_split():
    counts = np.array([300, 250, 40, 12, 9, 1, 1])
    assert network.split_by_count_gap(counts).tolist() == [True] * 5 + [False] * 2
    assert network.split_by_count_gap(np.array([300, 100, 30, 10, 3])).all()


def test_rattlers_recursive():
    # chain 0-1-2 hanging off a triangle 3-4-5 where each has 3 contacts
    ci = np.array([0, 1, 2, 3, 3, 4, 3, 4, 5])
    cj = np.array([1, 2, 3, 4, 5, 5, 6, 6, 6])
    rat, keep = remove_rattlers(7, 2, ci, cj, np.zeros(7, bool))
    assert rat.tolist() == [True, True, True, False, False, False, False]
    assert keep.tolist() == [False, False, False] + [True] * 6


def test_binary_disks_jam():
    pk, contacts, f, st = generate_packing(120, 2, mixture="binary", target_pressure=1e6, rng=7)
    assert st["converged"]
    assert 0.825 < st["phi"] < 0.850
    assert 3.85 < st["z_mean"] < 4.1
    assert len(contacts) == f.shape[0]
    assert f.mean() == pytest.approx(1.0)
    assert np.all(f > 0)
    assert st["residual_rel"] < 0.05
    # with one self-stress (M = d N_b − d + 1) the forces are A's null vector; with more
    # (a backbone one or two contacts above isostatic) they are one vector of a null
    # space and the correlation with one singular vector means nothing
    n_b = 120 - st["n_rattlers"]
    if len(contacts) == 2 * n_b - 2 + 1:
        assert st["correlation"] > 0.9
    # the packing carries its contacts and has no overlaps
    from jamcert.geometry.contacts import contact_network

    net = contact_network(pk, tol=1e-2)
    assert net.m == len(contacts)
    # gaps of contacts ~ D/p: ζ ≈ 2h/D ~ 1e-6; the weakest contacts sit a little further
    assert np.median(net.zeta) < 1e-5
    assert net.zeta.max() < 1e-3
    assert net.zeta.min() > -OVERLAP_TOL


def test_same_seed_same_result():
    a = generate_packing(40, 2, mixture="binary", target_pressure=1e4, rng=11, check=False)
    b = generate_packing(40, 2, mixture="binary", target_pressure=1e4, rng=11, check=False)
    assert np.array_equal(a[0].centers, b[0].centers)
    assert a[1] == b[1]
    assert np.array_equal(a[2], b[2])


@pytest.mark.parametrize("dim, shape", [(2, dict(mixture="binary")),
                                        (2, dict(mixture="binary", ratio=1.5)),
                                        (3, dict(semiaxes=[1.5, 1.22, 1.0]))],
                         ids=["disks", "ellipses", "ellipsoids"])
def test_checkpoint_resume_reproduces(dim, shape, tmp_path, monkeypatch):
    """An interrupted, resumed run ends bit for bit where the uninterrupted one does (for
    ellipses and ellipsoids with the engine's default ``MDEngine.dir_bound``: the stored
    normals are rebuilt with the neighbour lists, so a resume sees the same ones)."""
    kw = dict(target_pressure=1e4, rng=5, check=False, **shape)
    ref = generate_packing(40, dim, **kw)
    ck = tmp_path / "state.npz"
    # interrupted run: stop after some collisions with a checkpoint written every cycle
    monkeypatch.setattr(G, "CHECKPOINT_INTERVAL", 0.0)
    part = generate_packing(40, dim, checkpoint=str(ck), max_collisions=3000, **kw)
    assert not part[3]["converged"]
    assert ck.exists()
    res = generate_packing(40, dim, checkpoint=str(ck), resume=True, **kw)
    assert res[3]["converged"]
    assert res[3]["collisions"] == ref[3]["collisions"]
    assert np.array_equal(res[0].centers, ref[0].centers)
    assert np.array_equal(res[0].orientations, ref[0].orientations)
    assert np.array_equal(res[2], ref[2])


@pytest.mark.slow
def test_mono_spheres_jam():
    pk, contacts, f, st = generate_packing(150, 3, target_pressure=1e6, rng=2)
    assert 0.625 < st["phi"] < 0.655
    assert 5.8 < st["z_mean"] < 6.1
    assert st["residual_rel"] < 0.05


@pytest.mark.slow
def test_ellipses_denser_and_more_contacts_than_disks():
    # Donev et al. 2007 (Sec. VI, Fig. 14): φ_J and Z̄ rise from the disk values
    # (0.84, 4) as α grows from 1; at α = 1.5 φ_J ≈ 0.89 and 4 < Z̄ < 6 (hypostatic)
    pk, contacts, f, st = generate_packing(60, 2, ratio=1.5, mixture="binary",
                                           target_pressure=1e5, rng=3)
    assert st["converged"]
    assert 0.86 < st["phi"] < 0.91
    assert 4.2 < st["z_mean"] < 6.0
    assert st["residual_rel"] < 0.1
    assert pk.contacts is not None and len(pk.contacts) == len(contacts)


def test_ellipse_packing_short_run():
    # quick 2D ellipse compression: no overlaps, forces consistent with A (at p = 1e3 the
    # collision counts define no contact network: tolerances.MD_CONTACT_NETWORK_MIN_PRESSURE)
    pk, contacts, f, st = generate_packing(24, 2, ratio=2.0, mixture="binary",
                                           target_pressure=1e4, rng=4)
    assert st["converged"] and st["contact_network"] and len(contacts) > 0
    from jamcert.geometry.contacts import contact_network

    net = contact_network(pk, tol=0.1)
    assert net.zeta.min() > -OVERLAP_TOL
    assert len(contacts) == f.shape[0]


@pytest.mark.slow
def test_ellipsoid_packing_short_run():
    # 3D ellipsoids 1 : 1.22 : 1.5 through the whole pipeline (rotations, PW forces); the
    # contact network is measured only above MD_CONTACT_NETWORK_MIN_PRESSURE (5e3)
    pk, contacts, f, st = generate_packing(20, 3, ratio=1.5, target_pressure=1e4, rng=2)
    assert st["converged"]
    assert 0.6 < st["phi"] < 0.8
    from jamcert.geometry.contacts import contact_network

    assert contact_network(pk, tol=0.1).zeta.min() > -OVERLAP_TOL
    assert len(contacts) == f.shape[0] and st["residual_rel"] < 0.1


@pytest.mark.parametrize("dim", [2, 3])
def test_triclinic_box(dim):
    # a sheared lattice: cells in fractional coordinates, images from the lattice rows
    rng = np.random.default_rng(8)
    n = 40 if dim == 2 else 30
    base = np.ones((n, dim))
    phi = 0.3 if dim == 2 else 0.15
    L = (G.particle_volumes(dim, base).sum() / phi) ** (1.0 / dim)
    box = np.eye(dim) * L
    box[1, 0] = 0.37 * L
    if dim == 3:
        box[2, 1] = -0.21 * L
    c, s = G.random_start(base, box, rng, density=phi)
    e = MDEngine(dim, c, base * s, G.random_orientations(n, dim, rng), box=box,
                 velocities=rng.normal(size=(n, dim)))
    e.thermostat(1.0)
    E0 = sum(e.kinetic())
    for _ in range(3):
        e.run_cycle(20 * n)
        assert e.min_zeta() > -OVERLAP_TOL
    assert sum(e.kinetic()) == pytest.approx(E0, rel=CONSERVATION_RTOL)
    for _ in range(3):
        e.run_cycle(20 * n, g=0.01, t_stop=2.0)
        assert e.min_zeta() > -OVERLAP_TOL


def test_cli_generate_writes_packing(tmp_path, capsys):
    import argparse

    from jamcert.io import load_packing
    from jamcert.md.cli import add_generate_parser

    ap = argparse.ArgumentParser()
    add_generate_parser(ap.add_subparsers(dest="command"))
    out = tmp_path / "p.json"
    args = ap.parse_args(["generate", "30", "--dim", "2", "--mixture", "binary",
                          "--pressure", "1e4", "--seed", "3", "-o", str(out), "--quiet",
                          "--forces", str(tmp_path / "f.json")])
    assert args.handler(args) == 0
    pk = load_packing(out)
    assert pk.n == 30 and pk.contacts is not None and len(pk.contacts) > 30
    assert "phi =" in capsys.readouterr().out


def naive_disk_collisions(x, v, a, L, k):
    """The first k collisions of equal-mass disks in a periodic square box, by brute force.

    At each step every pair and every image within one box is solved exactly for its
    first contact, the earliest is taken, all disks move there and the pair collides
    elastically.  Returns the (sorted) pairs and the impulses J = −v_rel·n.
    """
    x, v = x.copy(), v.copy()
    n = x.shape[0]
    pairs, impulses = [], []
    shifts = [np.array([p, q]) * L for p in (-1, 0, 1) for q in (-1, 0, 1)]
    for _ in range(k):
        best = (np.inf, None, None, None)
        for i in range(n):
            for j in range(i + 1, n):
                for sh in shifts:
                    r0 = x[j] + sh - x[i]
                    vr = v[j] - v[i]
                    b = r0 @ vr
                    vv = vr @ vr
                    sig = a[i] + a[j]
                    disc = b * b - vv * (r0 @ r0 - sig * sig)
                    if b < 0 and disc > 0:
                        tau = (-b - np.sqrt(disc)) / vv
                        if tau < best[0]:
                            best = (tau, i, j, sh)
        tau, i, j, sh = best
        x += v * tau
        r = x[j] + sh - x[i]
        nh = r / np.linalg.norm(r)
        J = -(v[j] - v[i]) @ nh
        v[i] -= J * nh
        v[j] += J * nh
        pairs.append((i, j))
        impulses.append(J)
    return pairs, np.array(impulses)


def test_event_order_matches_brute_force():
    """One event per particle (indexed heap, searches cut at the earliest event, stale
    partners re-predicted) processes exactly the collisions of an all-pairs search."""
    rng = np.random.default_rng(3)
    n, L = 12, 12.0
    x = (np.stack(np.meshgrid(np.arange(4), np.arange(3), indexing="ij"), -1).reshape(-1, 2)
         * [3.0, 4.0] + 1.5 + rng.uniform(-0.2, 0.2, (n, 2)))  # closest centres 2.6 apart
    v = rng.normal(size=(n, 2))
    a = np.where(np.arange(n) % 3 == 0, 1.2, 1.0)
    e = MDEngine(2, x, np.stack([a, a], 1), np.zeros(n), box=np.eye(2) * L, velocities=v)
    e.logging = True
    k = 60
    res = e.run_cycle(k, g=0.0)
    li, lf = e.take_log()
    assert res["collisions"] == k and li.shape[0] == k
    ref_pairs, ref_J = naive_disk_collisions(x, v, a, L, k)
    got = [tuple(sorted(p)) for p in li.tolist()]
    assert got == ref_pairs
    assert np.allclose(lf[:, 0], ref_J, rtol=1e-6, atol=1e-9)


def test_growth_schedule_slows_then_speeds_up_when_locked():
    k0, kf = G.DEFAULT_GROWTH_RATE, G.DEFAULT_FINAL_GROWTH_RATE
    assert G.growth_kappa(5.0) == k0  # fluid: fast, no crystallisation
    assert G.growth_kappa(G.P_SLOW * 4) == pytest.approx(k0 / 2)  # κ0 sqrt(P_SLOW/p)
    assert G.growth_kappa(G.P_LOCK / 2) == kf  # near jamming: slow (sets φ_J)
    assert G.growth_kappa(G.P_LOCK * 4) == pytest.approx(2 * kf)  # locked: speeds up
    assert G.growth_kappa(1e12) == k0  # never faster than the fluid's rate
    assert G.growth_kappa(1e8, p_lock=np.inf) == kf  # the former schedule
    ps = np.logspace(0, 12, 200)
    ks = np.array([G.growth_kappa(p) for p in ps])
    assert np.all((ks >= kf) & (ks <= k0))


@pytest.mark.parametrize("dim,ratio", [(2, 2.0), (3, 1.5)])
def test_stored_direction_bound_never_overlaps(dim, ratio, monkeypatch):
    """Growth cycles of ellipses/ellipsoids with the stored-direction bound
    (``MDEngine.dir_bound``, searches that end without a λ solve): ζ of every pair by brute
    force (tests/naive.py) stays ≥ 0 after every cycle, the bound ends searches, and the
    first collisions are those of the same run without it (same pairs, same impulses)."""
    runs = {}
    for on in (False, True):
        monkeypatch.setattr(MDEngine, "dir_bound", on)
        e = small_engine(dim, 4 if dim == 2 else 3, ratio=ratio, spacing=2.0 * ratio + 0.4)
        e.logging = True
        zmin = np.inf
        for _ in range(6):
            e.thermostat(1.0)
            e.run_cycle(300, g=0.02, t_stop=1.0)
            p = Packing(dim, e.wrapped_centers(), e.a.copy(), e.orientations, box=e.box)
            zmin = min(zmin, naive_min_zeta(p))
        runs[on] = (e.take_log(), dict(e.profile), zmin)
    (li_on, lf_on), prof_on, zmin_on = runs[True]
    (li_off, lf_off), prof_off, _ = runs[False]
    assert zmin_on > -OVERLAP_TOL
    assert prof_off["dir_tests"] == 0 and prof_on["dir_skips"] > 0.05 * prof_on["pair_times"]
    assert prof_on["ca_steps"] < prof_off["ca_steps"]
    k = 40
    assert li_on.shape[0] >= k and li_off.shape[0] >= k
    assert np.array_equal(np.sort(li_on[:k], axis=1), np.sort(li_off[:k], axis=1))
    # the log holds (i, j, J, r_j − r_i) as seen by whichever of the two predicted it
    sign = np.where(li_on[:k, 0] == li_off[:k, 0], 1.0, -1.0)
    assert np.allclose(lf_on[:k, 0], lf_off[:k, 0], rtol=1e-6, atol=1e-9)
    assert np.allclose(lf_on[:k, 1:], sign[:, None] * lf_off[:k, 1:], rtol=1e-6, atol=1e-9)
