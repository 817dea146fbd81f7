"""Tests of jamcert.plot: what is drawn, and the atomic write of save_figure."""

import os

import numpy as np
import pytest
from matplotlib.patches import Ellipse

from jamcert import plot, scenes


def _by_gid(fig, prefix):
    ax = fig.axes[0]
    arts = list(ax.patches) + list(ax.lines)
    return [a for a in arts if (a.get_gid() or "").startswith(prefix)]


def test_particles_contacts_and_colours():
    p = scenes.fig5()
    fig = plot.plot_packing(p, title="fig5")
    ells = [a for a in _by_gid(fig, "particle-") if isinstance(a, Ellipse)]
    assert len(ells) == p.n
    e0 = ells[0]
    assert e0.width == pytest.approx(2 * p.semiaxes[0, 0])
    assert e0.height == pytest.approx(2 * p.semiaxes[0, 1])
    faces = {tuple(e.get_facecolor()) for e in ells[1:]}
    assert len(faces) == 1 and tuple(e0.get_facecolor()) not in faces  # frozen colour differs
    assert len(_by_gid(fig, "contact-")) == len(p.contacts)
    assert fig.axes[0].get_title() == "fig5"


def test_ellipse_angles_follow_the_first_semiaxis():
    from jamcert.packing import Packing

    p = Packing(dim=2, centers=[[0, 0]], semiaxes=[[1.0, 3.0]], orientations=[0.3])
    e = _by_gid(plot.plot_packing(p, contacts=[]), "particle-")[0]
    # the long axis (3) lies along θ + 90°
    assert e.width == pytest.approx(6.0) and e.height == pytest.approx(2.0)
    assert np.mod(e.angle - np.degrees(0.3 + np.pi / 2), 180) == pytest.approx(0, abs=1e-9)


def test_force_widths_are_proportional():
    p = scenes.ellipse_among_four()
    f = np.array([1.0, 1.0, 2.0, 4.0])
    lines = _by_gid(plot.plot_packing(p, forces=f), "contact-")
    w = np.array([ln.get_linewidth() for ln in lines])
    np.testing.assert_allclose(w / w.max(), f / f.max())
    # a zero force stays visible, dotted
    lines = _by_gid(plot.plot_packing(p, forces=[0.0, 0.0, 2.0, 2.0]), "contact-")
    assert [ln.get_linestyle() for ln in lines] == [":", ":", "-", "-"]
    assert min(ln.get_linewidth() for ln in lines) > 0
    with pytest.raises(ValueError, match="forces"):
        plot.plot_packing(p, forces=[1.0, 2.0])


def test_motion_arrows():
    p = scenes.rectangular_lattice(4, 4)
    v = np.zeros((p.n, 3))
    mobile = np.flatnonzero(~p.frozen)
    v[mobile[0], :2] = (1.0, 0.5)
    v[mobile, 2] = [1.0, -1.0, 0.5, 0.0]
    v[mobile[1], :2] = 1e-14  # rounding noise: not drawn
    fig = plot.plot_packing(p, motion={"velocity": v, "acceleration": v})
    assert len(_by_gid(fig, "translation-")) == 1
    assert len(_by_gid(fig, "rotation-head-")) == 3
    with pytest.raises(ValueError, match="motion"):
        plot.plot_packing(p, motion=np.zeros((p.n, 2)))


def test_periodic_and_3d():
    fig = plot.plot_packing(scenes.triangular_lattice_disks())
    assert len(_by_gid(fig, "box")) == 1
    p3 = scenes.sphere_among_four()
    fig = plot.plot_packing(p3, motion=np.ones((p3.n, 6)))
    assert len(_by_gid(fig, "particle-")) == p3.n


def test_draws_into_given_axes():
    from matplotlib.figure import Figure

    fig = Figure()
    ax1, ax2 = fig.subplots(1, 2)
    out = plot.plot_packing(scenes.disk_among_three(), ax=ax2)
    assert out is fig and len(ax2.patches) == 4 and len(ax1.patches) == 0


def test_save_figure_atomic(tmp_path):
    fig = plot.plot_packing(scenes.fig5())
    target = tmp_path / "out.png"
    target.write_bytes(b"old")
    assert plot.save_figure(fig, target) == os.fspath(target)
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(os.listdir(tmp_path)) == ["out.png"]  # no temporary left behind
    plot.save_figure(fig, tmp_path / "out.svg")
    assert (tmp_path / "out.svg").read_text().lstrip().startswith("<?xml")


def test_save_figure_failure_leaves_old_file(tmp_path):
    fig = plot.plot_packing(scenes.fig5())
    target = tmp_path / "out.nosuchformat"
    target.write_bytes(b"old")
    with pytest.raises(ValueError):
        plot.save_figure(fig, target)
    assert target.read_bytes() == b"old"
    assert sorted(os.listdir(tmp_path)) == ["out.nosuchformat"]


EXAMPLES = os.path.join(os.path.dirname(__file__), os.pardir, "examples")


@pytest.mark.slow
@pytest.mark.parametrize(("script", "expect"), [
    ("fig5.py", ["verdict:   jammed (order 2)", "verdict:   not_jammed (order 2)",
                 "predicts [0.2, -0.3, 1.0]"]),
    ("rectangular_lattice.py", ["verdict:   jammed (order 2)", "<- r_c",
                                "uniform self-stress:"]),
])
def test_examples_run(tmp_path, script, expect):
    import subprocess
    import sys

    pytest.importorskip("jamcert.pipeline.certify")
    out = tmp_path / "out.png"
    env = dict(os.environ)
    src = os.path.join(os.path.dirname(__file__), os.pardir, "src")
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")])
    res = subprocess.run([sys.executable, os.path.join(EXAMPLES, script), str(out)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0, res.stderr
    for text in expect:
        assert text in res.stdout
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_certificate_floppy_mode_is_the_rotation_about_I():
    from jamcert.pipeline.certify import certify

    p = scenes.fig5()
    cert = certify(p)
    fig = plot.plot_certificate(p, cert)
    arrows = _by_gid(fig, "floppy-0-translation-")
    assert len(arrows) == 1 and len(_by_gid(fig, "floppy-0-rotation-head-")) == 1
    # the floppy mode of Fig. 5 is the rotation about I: translation ∝ (I_y, −I_x) per unit rate
    point = scenes.fig5_point(2.0)
    mode = plot.certificate_parts(p, cert)["floppy"][0, 0]
    np.testing.assert_allclose(mode[:2] / mode[2], [point[1], -point[0]], atol=1e-8)
    # the JSON dict holds no floppy basis: nothing drawn, and False turns them off
    assert not _by_gid(plot.plot_certificate(p, cert.to_dict()), "floppy-")
    assert not _by_gid(plot.plot_certificate(p, cert, floppy=False), "floppy-")
    flexible = scenes.fig5_flexible()
    fcert = certify(flexible)
    assert fcert.unjamming_motion is not None and fcert.n_floppy == 1
    assert not _by_gid(plot.plot_certificate(flexible, fcert), "floppy-")  # the motion is drawn
    assert _by_gid(plot.plot_certificate(flexible, fcert, floppy=True), "floppy-0-translation-")
