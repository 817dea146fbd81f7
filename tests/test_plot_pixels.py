"""The pictures looked at: pixels of Agg renderings (and GIF frames) at known places.

Each test renders a figure to an RGBA array (``fig.canvas.buffer_rgba()``) and reads
the pixel where a feature must be, found through the axes' data transform.
"""

import numpy as np
import pytest
from matplotlib import colormaps
from matplotlib.colors import to_rgb

from jamcert import plot, scenes
from jamcert.packing import move
from jamcert.plot import packing as drawing


def _render(fig):
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[:, :, :3].astype(float)


def _pixel_index(fig, ax, xy):
    """(row, column) of the pixel under the data point ``xy``."""
    x, y = ax.transData.transform(xy)
    h = fig.canvas.get_width_height()[1]
    return int(h - y), int(x)


def _rgb255(color, alpha=1.0):
    """A colour painted with ``alpha`` over white, in 0..255."""
    return 255.0 * (alpha * np.array(to_rgb(color)) + (1.0 - alpha))


def _near(px, color, tol=3.0):
    return float(np.abs(px - color).max()) <= tol


def test_particle_centres_have_their_fill():
    p = scenes.disk_among_three()
    fig = plot.plot_packing(p, contacts=[])
    img, ax = _render(fig), fig.axes[0]
    for k in range(p.n):
        fill = drawing.FROZEN_COLOR if p.frozen[k] else drawing.MOBILE_COLOR
        px = img[_pixel_index(fig, ax, p.centers[k])]
        assert _near(px, _rgb255(fill, 0.9)), (k, px)
    # outside every particle: the background
    assert _near(img[_pixel_index(fig, ax, (3.0, -3.0))], _rgb255("white"))


def test_rattler_marker_sits_at_the_rattler():
    from jamcert.pipeline.certify import certify

    p = scenes.rattler_in_cage()
    cert = certify(p)
    assert cert.rattlers == [0]
    fig = plot.plot_certificate(p, cert)
    img, ax = _render(fig), fig.axes[0]
    marker = _rgb255(drawing.RATTLER_COLOR)
    assert _near(img[_pixel_index(fig, ax, p.centers[0])], marker, tol=4.0)
    # the cage particles carry no marker: their centres keep the frozen fill
    for k in range(1, p.n):
        assert not _near(img[_pixel_index(fig, ax, p.centers[k])], marker, tol=40.0)


def _run_width(img, rc, direction, color, tol=30.0, reach=40):
    """Pixels of ``color`` on the line through pixel ``rc`` along ``direction`` (row, col)."""
    count = 0
    for s in range(-reach, reach + 1):
        r = int(round(rc[0] + s * direction[0]))
        c = int(round(rc[1] + s * direction[1]))
        if np.abs(img[r, c] - color).max() <= tol:
            count += 1
    return count


def test_thickest_force_line_joins_the_largest_force_in_the_top_colour():
    p = scenes.ellipse_among_four()
    f = np.array([1.0, 1.5, 2.0, 4.0])
    fig = plot.plot_packing(p, forces=f)
    fig.dpi = 200  # the thinnest line (1.25 pt) covers whole pixels
    img, ax = _render(fig), fig.axes[0]
    cmap = colormaps[drawing.FORCE_CMAP]
    widths = []
    for k, (i, j, *_) in enumerate(p.contacts):
        # a quarter of the way from i to j: inside particle i, clear of the outlines
        a, b = p.centers[i], p.centers[j]
        q = a + 0.25 * (b - a)
        rc = _pixel_index(fig, ax, q)
        colour = 255.0 * np.array(cmap(f[k] / f.max())[:3])
        ra, rb = np.array(_pixel_index(fig, ax, a), float), np.array(_pixel_index(fig, ax, b), float)
        t = (rb - ra) / np.linalg.norm(rb - ra)
        # the line's colour within a pixel of the point (rounding of the pixel index)
        best = min(np.abs(img[rc[0] + dr, rc[1] + dc] - colour).max()
                   for dr in (-1, 0, 1) for dc in (-1, 0, 1))
        assert best <= 4.0, (k, img[rc], colour)
        # the width across the line, in pixels of that colour
        widths.append(_run_width(img, rc, (-t[1], t[0]), colour))
    assert int(np.argmax(widths)) == int(np.argmax(f))
    assert widths[3] > widths[0] + 3  # 4x the force: clearly thicker
    top = 255.0 * np.array(cmap(1.0)[:3])
    a, b = p.centers[p.contacts[3][0]], p.centers[p.contacts[3][1]]
    assert _near(img[_pixel_index(fig, ax, a + 0.25 * (b - a))], top, tol=4.0)
    assert len(fig.axes) == 2  # the colourbar


def test_gif_frames_and_the_moving_particle():
    from PIL import Image

    from jamcert.pipeline.certify import certify

    p = scenes.fig5_flexible()
    cert = certify(p)
    assert cert.verdict == "not_jammed"
    frames = 7

    def run(path):
        return plot.animate_motion(p, cert.unjamming_motion, path, frames=frames)

    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        an = run(f"{tmp}/m.gif")
        gif = Image.open(an.path)
        assert gif.n_frames == frames
        gif.seek(0)
        first = np.asarray(gif.convert("RGB"), float)
        gif.seek(frames - 1)
        last = np.asarray(gif.convert("RGB"), float)
    fig, ax = an.figure, an.figure.axes[0]
    fig.dpi = an.dpi  # the frames were grabbed at the animation's dpi
    assert first.shape[:2] == fig.canvas.get_width_height()[::-1]
    fill = _rgb255(drawing.MOBILE_COLOR, 0.9)

    def centroid(img):
        mask = np.abs(img - fill).max(axis=2) <= 25.0
        rows, cols = np.nonzero(mask)
        return np.array([rows.mean(), cols.mean()])

    # the mobile particle's centre moved by Q̇t + Q̈t²/2 at the last time, in pixels
    times, local = plot.motion_path(p, cert.unjamming_motion, frames)
    end = move(p, local[-1]).centers[0]
    expected = np.subtract(_pixel_index(fig, ax, end), _pixel_index(fig, ax, p.centers[0]))
    shift = centroid(last) - centroid(first)
    assert np.linalg.norm(expected) > 3  # the motion is visible
    np.testing.assert_allclose(shift, expected, atol=2.5)
    # a frozen particle's centre keeps its fill in every frame
    rc = _pixel_index(fig, ax, p.centers[2])
    frozen = _rgb255(drawing.FROZEN_COLOR, 0.9)
    assert _near(first[rc], frozen, tol=25) and _near(last[rc], frozen, tol=25)


def test_animation_refusals(tmp_path):
    p = scenes.fig5_flexible()
    with pytest.raises(ValueError, match="suffix"):
        plot.animate_motion(p, np.ones((p.n, 3)), tmp_path / "m.avi")
    with pytest.raises(ValueError, match="zero"):
        plot.animate_motion(p, np.zeros((p.n, 3)), tmp_path / "m.gif")
    with pytest.raises(ValueError, match="velocity"):
        plot.animate_motion(p, np.ones((p.n, 2)), tmp_path / "m.gif")
    from matplotlib import animation

    if not animation.writers.is_available("ffmpeg"):
        with pytest.raises(ValueError, match="ffmpeg"):
            plot.animate_motion(p, np.ones((p.n, 3)), tmp_path / "m.mp4")
    else:  # a machine with ffmpeg writes the MP4
        plot.animate_motion(p, np.ones((p.n, 3)), tmp_path / "m.mp4", frames=3)
        assert (tmp_path / "m.mp4").stat().st_size > 0
        (tmp_path / "m.mp4").unlink()
    assert list(tmp_path.iterdir()) == []


def test_3d_projection_axis():
    p = scenes.ellipsoid_among_six()
    for axis, (a, b) in (("z", (0, 1)), ("y", (2, 0)), ("x", (1, 2))):
        fig = plot.plot_packing(p, contacts=[], axis=axis)
        e = [x for x in fig.axes[0].patches if x.get_gid() == "particle-0"][0]
        # axis-aligned mobile ellipsoid (2, 1.5, 1): its shadow has the other two semiaxes
        assert sorted([e.width, e.height]) == pytest.approx(sorted([2 * p.semiaxes[0, a],
                                                                    2 * p.semiaxes[0, b]]))
        np.testing.assert_allclose(e.center, p.centers[0, [a, b]])
    with pytest.raises(ValueError, match="axis"):
        plot.plot_packing(scenes.fig5(), axis="x")


def test_3d_shadow_matches_brute_force_support():
    from jamcert.packing import Packing

    rng = np.random.default_rng(3)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    p = Packing(dim=3, centers=[[0.0, 0.0, 0.0]], semiaxes=[[2.0, 1.2, 0.5]], orientations=[q])
    # brute force: surface points R diag(a) s, projected, their support along directions u
    s = rng.normal(size=(200000, 3))
    s /= np.linalg.norm(s, axis=1, keepdims=True)
    pts = (p.rotations[0] @ (p.semiaxes[0][:, None] * s.T)).T
    for axis, (a, b) in (("z", (0, 1)), ("y", (2, 0)), ("x", (1, 2))):
        e = plot.plot_packing(p, contacts=[], axis=axis).axes[0].patches[0]
        th = np.radians(e.angle)
        R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
        half = np.array([e.width, e.height]) / 2
        for phi in np.linspace(0, np.pi, 7):
            u = np.array([np.cos(phi), np.sin(phi)])
            support = np.linalg.norm(half * (R.T @ u))  # of the drawn ellipse
            brute = (pts[:, [a, b]] @ u).max()
            assert support == pytest.approx(brute, rel=2e-3), (axis, phi)
