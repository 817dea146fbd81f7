"""δ̃(ΔQ) of Eq. (28) and the jamming basins of Figs. 7 and 8, against independent references.

Fig. 7 (disk among three fixed disks): δ̃ is compared point by point with the closed
form for equal disks (μ = distance / 2R), and the basin J(δ) with the analytic curved
triangle (three circle arcs of radius 2R(1 − δ) about the fixed centres).  Fig. 8 (the
ellipse of Fig. 5): the basin in the plane of the floppy mode is closed and not convex.
"""

import numpy as np
import pytest
from scipy import ndimage

from jamcert import plot, scenes


def _component_at_centre(mask):
    """The connected component of ``mask`` holding the grid's centre, and whether it is closed."""
    labels, _ = ndimage.label(mask)
    c = labels[mask.shape[0] // 2, mask.shape[1] // 2]
    assert c > 0, "ΔQ = 0 lies outside J(δ)"
    comp = labels == c
    border = comp[0].any() or comp[-1].any() or comp[:, 0].any() or comp[:, -1].any()
    return comp, not border


def _disk_triangle(delta, R=1.0):
    """Area and vertex distance of J(δ) for a disk among three at 120° (analytic)."""
    rho = 2 * R * (1 - delta)  # the fixed disk's exclusion circle for shrunk particles
    # vertices on the bisectors, |t u − c_k|² = ρ² with u·c_k = 2R cos 60°
    t = R * (1 - np.sqrt(rho**2 / R**2 - 3))
    chord = np.sqrt(3) * t
    alpha = 2 * np.arcsin(chord / (2 * rho))
    segment = 0.5 * rho**2 * (alpha - np.sin(alpha))
    return 3 * np.sqrt(3) / 4 * t**2 - 3 * segment, t


def test_disk_delta_matches_the_closed_form():
    p = scenes.disk_among_three()
    bm = plot.basin_map(p, extent=0.2, n=41)
    U, W = np.meshgrid(bm.u, bm.w)
    pts = np.stack([U, W], axis=-1)
    dist = np.linalg.norm(pts[:, :, None, :] - p.centers[None, None, 1:], axis=-1)
    np.testing.assert_allclose(bm.delta, 1 - dist.min(axis=-1) / 2.0, atol=1e-12)
    assert plot.delta_tilde(p, [[0.0, 0.0, 0.0]])[0] == pytest.approx(0.0, abs=1e-14)


def test_fig7_basin_is_the_closed_curved_triangle():
    p = scenes.disk_among_three()
    delta = 0.01
    area, t = _disk_triangle(delta)
    bm = plot.basin_map(p, extent=0.06, n=401)
    comp, closed = _component_at_centre(bm.basin(delta))
    assert closed
    # the grid's area is within 0.1% of the arcs' (measured 0.07%); the straight triangle of
    # the linearised Eq. (29) is 1% smaller, so this tolerance tells the two apart
    assert comp.sum() * bm.cell_area() == pytest.approx(area, rel=0.004)
    # the lowest vertex lies on −y at distance t (fixed disks at 90°, 210°, 330°)
    h = bm.w[1] - bm.w[0]
    rows, cols = np.nonzero(comp)
    assert bm.w[rows.min()] == pytest.approx(-t, abs=1.5 * h)
    assert bm.u[cols[rows == rows.min()]].mean() == pytest.approx(0.0, abs=1.5 * h)
    # the linearised Eq. (29) for equal disks, n_k·x ≤ 2Rδ: a triangle of inradius 2Rδ
    lin_area = 3 * np.sqrt(3) * (2 * delta) ** 2
    assert abs(comp.sum() * bm.cell_area() / lin_area - 1) > 0.008


def test_fig8_basin_is_a_closed_banana():
    p = scenes.fig5()
    # the floppy mode: rotation about I, (I_y, −I_x, 1) in (x, y, θ) (scenes.fig5)
    point = scenes.fig5_point(2.0)
    v = np.array([point[1], -point[0], 1.0])
    delta = 0.0035
    bm = plot.basin_map(p, axes=(v, "x"), extent=(0.3, 0.08), n=(241, 161))
    comp, closed = _component_at_centre(bm.basin(delta))
    assert closed
    rows, cols = np.nonzero(comp)
    # elongated along the floppy mode: ~√δ along v against ~δ across
    span_v = np.ptp(bm.u[cols]) * np.linalg.norm(v)
    span_x = np.ptp(bm.w[rows])
    assert span_v > 2 * span_x
    # not convex: the midpoint of the two tips lies outside J(δ) (exact δ̃ there)
    left = (bm.u[cols.min()], bm.w[rows[cols == cols.min()]].mean())
    right = (bm.u[cols.max()], bm.w[rows[cols == cols.max()]].mean())
    mid = 0.5 * (np.array(left) + np.array(right))
    q = mid[0] * v + mid[1] * np.array([1.0, 0.0, 0.0])
    assert plot.delta_tilde(p, [q])[0] > delta
    # at fixed orientation the slice is a closed curved triangle again (Section VII.B)
    flat = plot.basin_map(p, axes=("x", "y"), extent=0.15, n=201)
    _, closed = _component_at_centre(flat.basin(delta))
    assert closed


def test_basin_refusals():
    with pytest.raises(ValueError, match="mobile"):
        plot.basin_map(scenes.rectangular_lattice(4, 4))
    p = scenes.fig5()
    with pytest.raises(ValueError, match="axis"):
        plot.basin_map(p, axes=("x", "phi_z"))
    with pytest.raises(ValueError, match="extent"):
        plot.basin_map(p, extent=0.0)
    bm = plot.basin_map(scenes.rectangular_lattice(4, 4), particle=5, extent=0.01, n=5)
    assert bm.particle == 5 and bm.delta.shape == (5, 5)


def test_basin_picture_fills_the_basin():
    from matplotlib.colors import to_rgb

    p = scenes.disk_among_three()
    bm = plot.basin_map(p, extent=0.06, n=101)
    fig = plot.plot_basin(bm, delta=0.01)
    fig.canvas.draw()
    img = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].astype(float)
    ax = fig.axes[0]
    x, y = ax.transData.transform((0.0, 0.0))
    px = img[int(fig.canvas.get_width_height()[1] - y), int(x)]
    np.testing.assert_allclose(px, 255 * np.array(to_rgb("#08306b")), atol=3)
    assert len(fig.axes) == 2  # the colourbar


def _spans(p, axes, extent, delta, n=241):
    bm = plot.basin_map(p, axes=axes, extent=extent, n=n)
    comp, closed = _component_at_centre(bm.basin(delta))
    assert closed
    rows, cols = np.nonzero(comp)
    return np.ptp(bm.u[cols]), np.ptp(bm.w[rows])


def test_basin_extents_scale_like_the_paper_says():
    # Section VII.B: along the floppy mode the basin grows like √δ, across it like δ;
    # the disk (no floppy mode, Section VII.A) like δ both ways.  δ → δ/4 below.
    p = scenes.fig5()
    point = scenes.fig5_point(2.0)
    v = np.array([point[1], -point[0], 1.0])
    big = _spans(p, (v, "x"), (0.3, 0.08), 0.0035)
    small = _spans(p, (v, "x"), (0.15, 0.02), 0.0035 / 4)
    along, across = big[0] / small[0], big[1] / small[1]
    assert 1.7 < along < 2.4, along    # measured 1.97
    assert 3.4 < across < 4.6, across  # measured 4.1
    disk = scenes.disk_among_three()
    big = _spans(disk, ("x", "y"), 0.06, 0.01)
    small = _spans(disk, ("x", "y"), 0.015, 0.0025)
    np.testing.assert_allclose(np.divide(big, small), 4.0, rtol=0.1)


def test_sphere_and_periodic_lattice_against_brute_force():
    # 3D: a sphere's δ̃ does not depend on its rotation; translations match the closed form
    p = scenes.sphere_among_four()
    bm = plot.basin_map(p, axes=("x", "phi_z"), extent=(0.05, 0.5), n=21)
    np.testing.assert_allclose(bm.delta, bm.delta[:1].repeat(21, axis=0), atol=1e-13)
    dist = np.linalg.norm(np.array([[u, 0, 0] for u in bm.u])[:, None] - p.centers[None, 1:], axis=-1)
    np.testing.assert_allclose(bm.delta[0], 1 - dist.min(axis=1) / 2.0, atol=1e-12)
    # periodic: one disk of the triangular lattice mobile, neighbours through the images
    lat = scenes.triangular_lattice_disks()
    frozen = np.ones(lat.n, bool)
    frozen[5] = False
    lat = lat.replace(frozen=frozen)
    bm = plot.basin_map(lat, extent=0.2, n=9)
    U, W = np.meshgrid(bm.u, bm.w)
    pts = lat.centers[5] + np.stack([U, W], axis=-1).reshape(-1, 2)
    shifts = np.array([[a, b] for a in (-1, 0, 1) for b in (-1, 0, 1)]) @ lat.box
    others = (lat.centers[np.arange(lat.n) != 5][:, None] + shifts[None]).reshape(-1, 2)
    ref = 1 - np.linalg.norm(pts[:, None] - others[None], axis=-1).min(axis=1) / 2.0
    np.testing.assert_allclose(bm.delta.ravel(), ref, atol=1e-12)
