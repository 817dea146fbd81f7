"""Canonical packings from Donev, Connelly, Stillinger & Torquato (PRE 75, 051304, 2007).

Every scene is built analytically so that each listed contact has |ζ| at the level of
floating-point rounding (≲ 1e-15): a fixed particle is placed externally tangent to a
boundary point of the mobile one *along the normal* there (closed form for ellipses,
then a few Newton steps on the PW ζ itself along the normal to reach full precision).

Each builder returns a :class:`~jamcert.packing.Packing` with an explicit contact list.
The registry :data:`SCENES` maps a name to a :class:`Scene` ``(build, verdict, order,
description)``; :func:`scene` builds one by name (the CLI uses both).

Expected verdicts follow the sign convention of docs/architecture.md ("Signs"): second-order
jammed ⇔ H_V = Vᵀ H(f) V negative definite for some strict self-stress f.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.optimize import brentq

from .geometry.pw import pw_contact
from .packing import Packing

__all__ = [
    "SCENES", "Scene", "disk_among_three", "ellipse_among_four", "ellipsoid_among_six", "fig5",
    "fig5_flexible", "fig5_near_concurrent", "fig5_point", "lattice_critical_ratio", "normal_feet",
    "periodic_rectangular_lattice",
    "rattler_in_cage", "rectangular_lattice", "scene", "sphere_among_four",
    "square_lattice_disks", "tangent_center", "three_contacts_nonconcurrent",
    "triangular_lattice_disks",
]

#: Target |ζ| for a constructed contact; one or two ulps of 1 (ζ = μ² − 1).
ZETA_TARGET = 4e-16

#: Newton steps allowed on ζ(δ) when refining a tangency along the normal.
_MAX_REFINE = 8


# --------------------------------------------------------------------------- helpers
def _rot2(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _pmat2(semiaxes, theta):
    """P = X⁻¹ = R diag(a²) Rᵀ of an ellipse."""
    R = _rot2(theta)
    return R @ np.diag(np.asarray(semiaxes, float) ** 2) @ R.T


def _zeta(rA, PA, rB, PB):
    return pw_contact(np.asarray(rA, float), PA, np.asarray(rB, float), PB, -1.0)[0]


def _support_offset(P, u):
    """Boundary point (relative to the centre) of the ellipsoid P = X⁻¹ with outward normal u."""
    Pu = P @ u
    return Pu / np.sqrt(u @ Pu)


def tangent_center(rA, PA, PB, point, normal):
    """Centre of particle B externally tangent to A at ``point`` with normal ``normal``.

    B's boundary point whose outward normal is −``normal`` is put at ``point`` (closed
    form ``point + P_B n / sqrt(nᵀ P_B n)``), then B is moved along the normal by Newton
    steps on δ ↦ ζ_AB(δ) until |ζ| ≤ :data:`ZETA_TARGET` (or no further improvement).

    Parameters
    ----------
    rA : (d,) float array
        Centre of A.
    PA, PB : (d, d) float arrays
        X⁻¹ of A and of B (B's orientation is already chosen).
    point : (d,) float array
        A boundary point of A.
    normal : (d,) float array
        Unit outward normal of A at ``point``.

    Returns
    -------
    rB : (d,) float array
    zeta : float
        The PW ζ of the final configuration.
    """
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    rA = np.asarray(rA, float)
    rB = np.asarray(point, float) + _support_offset(PB, n)
    z = _zeta(rA, PA, rB, PB)
    scale = np.linalg.norm(rB - rA)
    h = 1e-7 * scale
    for _ in range(_MAX_REFINE):
        if abs(z) <= ZETA_TARGET:
            break
        slope = (_zeta(rA, PA, rB + h * n, PB) - _zeta(rA, PA, rB - h * n, PB)) / (2 * h)
        cand = rB - (z / slope) * n
        zc = _zeta(rA, PA, cand, PB)
        if abs(zc) >= abs(z):
            break
        rB, z = cand, zc
    return rB, float(z)


def normal_feet(a, b, point):
    """Boundary parameters t whose normal line passes through ``point``.

    For the ellipse (a cos t, b sin t) (axis-aligned, centred at the origin) the normal
    at t is ∝ (cos t / a, sin t / b); it passes through I = (I_x, I_y) when

        a I_x sin t − b I_y cos t − (a² − b²) sin t cos t = 0,

    which has 2 or 4 roots in [0, 2π) (4 when I lies inside the evolute, the astroid
    |a x|^{2/3} + |b y|^{2/3} = (a² − b²)^{2/3}).  Roots are bracketed on a fine grid and
    polished with Brent's method to full precision.

    Parameters
    ----------
    a, b : float
        Semiaxes along x and y.
    point : (2,) float array
        The point I.

    Returns
    -------
    (k,) float array
        The roots t in [0, 2π), increasing.
    """
    ix, iy = float(point[0]), float(point[1])

    def g(t):
        return a * ix * np.sin(t) - b * iy * np.cos(t) - (a * a - b * b) * np.sin(t) * np.cos(t)

    ts = np.linspace(0.0, 2 * np.pi, 20001)
    gv = g(ts)
    roots = []
    for k in range(ts.size - 1):
        if gv[k] == 0.0:
            roots.append(ts[k])
        elif gv[k] * gv[k + 1] < 0.0:
            roots.append(brentq(g, ts[k], ts[k + 1], xtol=1e-300, rtol=8.9e-16, maxiter=200))
    return np.array(roots)


def _ellipse_point_normal(a, b, t):
    p = np.array([a * np.cos(t), b * np.sin(t)])
    n = np.array([np.cos(t) / a, np.sin(t) / b])
    return p, n / np.linalg.norm(n)


_SIDES = {"right": 0.0, "top": 0.5 * np.pi, "left": np.pi, "bottom": 1.5 * np.pi}


def _pick_feet(ts, which):
    """Map side names ('right', 'top', 'left', 'bottom') or ints to roots of normal_feet."""
    out = []
    for w in which:
        if isinstance(w, str):
            if w not in _SIDES:
                raise ValueError(f"fig5: contacts: unknown side {w!r} (use {sorted(_SIDES)})")
            d = np.abs(np.angle(np.exp(1j * (ts - _SIDES[w]))))
            k = int(np.argmin(d))
            if d[k] > 0.25 * np.pi:
                raise ValueError(f"fig5: contacts: no normal through the point on side {w!r}")
            out.append(ts[k])
        else:
            out.append(ts[int(w)])
    if len({round(float(t), 12) for t in out}) != len(out):
        raise ValueError(f"fig5: contacts: {which!r} names the same foot twice")
    return out


def _positive_span_forces(normals):
    """Strictly positive f with Σ f_k n_k = 0 for three 2D normals, or None."""
    n = np.asarray(normals, float)
    # null vector of the 2×3 matrix [n_1 n_2 n_3]: cross-product formula
    f = np.array([
        n[1, 0] * n[2, 1] - n[1, 1] * n[2, 0],
        n[2, 0] * n[0, 1] - n[2, 1] * n[0, 0],
        n[0, 0] * n[1, 1] - n[0, 1] * n[1, 0],
    ])
    if np.all(f > 0) or np.all(f < 0):
        f = np.abs(f)
        return f / f.mean()
    return None


def _mobile_among_fixed(semiaxes, feet_t, alpha, fixed, fixed_semiaxes, name):
    """One mobile axis-aligned ellipse at the origin, fixed ellipses tangent at ``feet_t``."""
    a, b = semiaxes
    PA = _pmat2(semiaxes, 0.0)
    centers, angles = [np.zeros(2)], [0.0]
    fs = np.asarray(fixed_semiaxes, float)
    if isinstance(fixed, str):
        if fixed not in ("flat", "tip"):
            raise ValueError(f"{name}: fixed must be 'flat', 'tip' or angles (got {fixed!r})")
        fixed = [fixed] * len(feet_t)
    for k, t in enumerate(feet_t):
        p, n = _ellipse_point_normal(a, b, t)
        phi = np.arctan2(n[1], n[0])
        mode = fixed[k]
        if mode == "flat":
            th = phi + 0.5 * np.pi  # long axis along the tangent: B touches with its flat side
        elif mode == "tip":
            th = phi  # long axis along the normal: B touches with its tip
        else:
            th = float(mode)
        th = float(np.mod(th, np.pi))
        rB, _ = tangent_center(np.zeros(2), PA, _pmat2(fs, th), p, n)
        centers.append(rB)
        angles.append(th)
    m = len(feet_t)
    return Packing(
        dim=2,
        centers=np.array(centers),
        semiaxes=np.vstack([np.asarray(semiaxes, float)] + [fs] * m),
        orientations=np.array(angles),
        frozen=np.array([False] + [True] * m),
        contacts=[(0, k + 1) for k in range(m)],
    )


# --------------------------------------------------------------------------- scenes
def fig5_point(alpha):
    """Default point I of :func:`fig5`: (0.2 (α² − 1)/α, min(0.2, (α² − 1)/15)).

    The evolute of the ellipse (α, 1) reaches (α² − 1)/α along x and α² − 1 along y;
    this I stays well inside it (so four normals pass through I) and inside the
    ellipse for every α > 1, and is (0.3, 0.2) for α = 2.

    Parameters
    ----------
    alpha : float

    Returns
    -------
    (2,) float array
    """
    e = float(alpha) ** 2 - 1.0
    return np.array([0.2 * e / float(alpha), min(0.2, e / 15.0)])


def fig5(alpha=2.0, point=None, contacts=("top", "bottom", "left"), fixed="flat"):
    """An ellipse trapped by three fixed ellipses with concurrent normals (Fig. 5).

    Source: Fig. 5 and Section IV.B.2 of Donev et al. 2007 (a mobile ellipse jammed
    between three fixed identical ellipses, aspect ratio α = 2, whose contact normals
    meet at one point I).  The paper's geometry came from an LS run and is not given;
    this one is built exactly: the mobile ellipse has semiaxes (α, 1), centre 0 and
    angle 0; for the point I the boundary points whose normal lines pass through I are
    found (:func:`normal_feet`), three of them are chosen (``contacts``), and at each a
    fixed ellipse of semiaxes (α, 1) is placed externally tangent along the normal.
    Torques about I vanish identically, so N_stresses = N_floppy = 1; the floppy mode
    is the rotation about I, v ∝ (I_y, −I_x, 1) in (x, y, θ).

    Whether the rotation about I is blocked is decided by curvature (second order).
    In 2D, rotating the mobile particle about a point at signed distance s along the
    outward normal of a contact changes the gap by ≈ ω²/2 · (s + ρ_A)(s − ρ_B)/(ρ_A + ρ_B)
    (ρ_A, ρ_B the radii of curvature): contacts on the flat sides of the mobile ellipse
    (I closer than ρ_A = α²) close, contacts at its tips (ρ_A = 1/α, I farther) open.
    The default — two flat contacts (top, bottom) carrying the large forces and one
    tip (left) carrying a small one, I = (0.3, 0.2) for α = 2 — is second-order jammed
    (H_V < 0), like the paper's figure; with the default I this holds for every α
    tried (1.05 … 5, H_V = −0.18 … −6.9).  Choosing two tips and one flat side, as in
    :func:`fig5_flexible`, makes it second-order flexible.

    Expected verdict: ``jammed`` at order 2 (default parameters).

    Parameters
    ----------
    alpha : float
        Aspect ratio α > 1; every ellipse has semiaxes (α, 1).
    point : (2,) float array, optional
        The common point I of the normals; default :func:`fig5_point`.  It must lie
        inside the evolute (so that four feet exist) for the side names to resolve.
    contacts : sequence of 3 str or int
        Feet used for the three contacts: side names ``'right'``, ``'top'``, ``'left'``,
        ``'bottom'`` (the foot nearest that axis end) or indices into
        :func:`normal_feet`.  The three normals must positively span the plane.
    fixed : {'flat', 'tip'} or sequence
        Orientation of each fixed ellipse: ``'flat'`` touches with its long side (long
        axis along the tangent), ``'tip'`` with the end of its long axis; or angles.

    Returns
    -------
    Packing
        Particle 0 mobile, particles 1–3 frozen, contacts (0, k).

    Raises
    ------
    ValueError
        When the normals of the chosen feet do not positively span the plane (no
        strictly positive equilibrium forces), or a side name does not resolve.
    """
    alpha = float(alpha)
    if not alpha > 1.0:
        raise ValueError(f"fig5: alpha must be > 1 (got {alpha!r})")
    if point is None:
        point = fig5_point(alpha)
    point = np.asarray(point, float)
    if len(contacts) != 3:
        raise ValueError(f"fig5: contacts must name 3 feet (got {contacts!r})")
    ts = normal_feet(alpha, 1.0, point)
    feet_t = _pick_feet(ts, contacts)
    normals = [_ellipse_point_normal(alpha, 1.0, t)[1] for t in feet_t]
    if _positive_span_forces(normals) is None:
        raise ValueError(
            f"fig5: the normals at feet {contacts!r} for I = {point.tolist()} do not positively "
            "span the plane (no strictly positive self-stress)"
        )
    return _mobile_among_fixed((alpha, 1.0), feet_t, alpha, fixed, (alpha, 1.0), "fig5")


def fig5_flexible(alpha=2.0, point=None, fixed=("flat", "flat", "tip")):
    """Fig. 5's construction with two tip contacts and one flat one: second-order flexible.

    Source: the construction of :func:`fig5` (Fig. 5 / Section IV.B.2 of Donev et al.
    2007) with ``contacts=('left', 'right', 'top')``: the normals still meet at I, so
    N_stresses = N_floppy = 1, but now the two tip contacts carry most of the force and
    the rotation about I opens them at second order faster than it closes the flat one.

    Expected verdict: ``not_jammed`` at order 2 (H_V > 0; the unique self-stress cannot
    block the rotation about I).

    Parameters
    ----------
    alpha : float
    point : (2,) float array, optional
        Default :func:`fig5_point`.
    fixed : {'flat', 'tip'} or sequence
        As in :func:`fig5`; by default the ellipse on the flat side stands on its tip,
        which keeps the fixed ellipses apart from each other for every α (with all
        three ``'flat'`` the top one overlaps the right one for α ≳ 2.5).

    Returns
    -------
    Packing
    """
    return fig5(alpha=alpha, point=point, contacts=("left", "right", "top"), fixed=fixed)


def three_contacts_nonconcurrent(alpha=2.0, feet=(0.5 * np.pi + 0.25, 1.5 * np.pi + 0.25, np.pi),
                                 fixed=("flat", "flat", "tip")):
    """An ellipse touching three fixed ellipses whose normals do *not* meet in a point.

    Source: the counter-example implicit in Section IV.B.2 / Fig. 5 of Donev et al. 2007
    ("if the normal contact vectors intersect at a single point, three ellipses can
    trap another ellipse"): without concurrency no torque balance exists, A (3 × 3) is
    nonsingular, there is no self-stress, and v = A⁻ᵀ 1 opens all three contacts at
    first order.

    Expected verdict: ``not_jammed`` at order 1.

    Parameters
    ----------
    alpha : float
        Aspect ratio; all ellipses have semiaxes (α, 1).
    feet : sequence of 3 floats
        Boundary parameters t of the contacts on the mobile ellipse (a cos t, b sin t).
    fixed : sequence of 3 {'flat', 'tip'} or angles
        Orientation of each fixed ellipse, as in :func:`fig5` (the default keeps the
        fixed ellipses apart from each other).

    Returns
    -------
    Packing
    """
    alpha = float(alpha)
    return _mobile_among_fixed((alpha, 1.0), list(feet), alpha, list(fixed), (alpha, 1.0),
                               "three_contacts_nonconcurrent")


def fig5_near_concurrent(alpha=2.0, delta=1e-3):
    """Fig. 5 with the normals *almost* concurrent: the third one misses I by ``delta``.

    Source: :func:`fig5` (Fig. 5 of Donev et al. 2007) with its "left" contact foot moved
    along the mobile ellipse's boundary (first-order in the foot parameter, so the miss is
    ``delta`` to relative O(delta)) so that its normal line passes at distance ``delta``
    from the common point I of the "top" and "bottom" normals; each fixed ellipse
    touches with its flat side, as in :func:`fig5`.  For every ``delta`` > 0 the normals
    are not concurrent: A (3 × 3) is nonsingular with σ_min ∝ ``delta``, there is no
    self-stress, and v = A⁻ᵀ 1 opens all three contacts at first order — but only over a
    window of motion that shrinks with ``delta`` (the rotation about I closes the flat
    contacts at second order).  ``delta`` = 0 is :func:`fig5` (jammed, 2).  The stability
    study "Conditioning" (docs/stability.md) sweeps ``delta`` to find where the certifier
    can still tell the two apart.

    Expected verdict: ``not_jammed`` at order 1 for every ``delta`` > 0.

    Parameters
    ----------
    alpha : float
        Aspect ratio α > 1 (every ellipse has semiaxes (α, 1)).
    delta : float
        Distance of the third normal line from I, in units of the short semiaxis.

    Returns
    -------
    Packing
    """
    alpha = float(alpha)
    point = fig5_point(alpha)
    top, bottom, left = _pick_feet(normal_feet(alpha, 1.0, point), ("top", "bottom", "left"))

    def miss(t):  # signed distance of I from the normal line at foot t
        foot, n = _ellipse_point_normal(alpha, 1.0, t)
        d = point - foot
        return d[0] * n[1] - d[1] * n[0]

    h = 1e-6  # central difference of the miss in t (exact to O(h²) ~ 1e-12 relative)
    slope = (miss(left + h) - miss(left - h)) / (2 * h)
    return _mobile_among_fixed((alpha, 1.0), [top, bottom, left + float(delta) / slope], alpha,
                               "flat", (alpha, 1.0), "fig5_near_concurrent")


def disk_among_three(radius=1.0):
    """A mobile disk touching three fixed equal disks at 120° (Fig. 7).

    Source: Fig. 7 and Section VII.A of Donev et al. 2007.  The fixed disks sit at
    distance 2R in the directions 90°, 210°, 330°; the unique self-stress is uniform and
    A (2 × 3) has full row rank: N_stresses = 1, N_floppy = 0.

    Expected verdict: ``jammed`` at order 1.

    Parameters
    ----------
    radius : float

    Returns
    -------
    Packing
    """
    R = float(radius)
    ang = np.deg2rad([90.0, 210.0, 330.0])
    centers = np.vstack([[0.0, 0.0], 2 * R * np.column_stack([np.cos(ang), np.sin(ang)])])
    return Packing(dim=2, centers=centers, semiaxes=np.full((4, 2), R),
                   orientations=np.zeros(4), frozen=np.array([False, True, True, True]),
                   contacts=[(0, 1), (0, 2), (0, 3)])


def rectangular_lattice(nx=6, ny=6, alpha=2.0, r=1.0, periodic=False):
    """The rectangular lattice of ellipses with a frozen boundary ring (Fig. 17, App. A).

    Source: Appendix A and Fig. 17 of Donev et al. 2007: the affine stretch by α along x
    of the square lattice of disks of radius r.  Ellipses of semiaxes (α r, r), angle 0,
    at (2 α r i, 2 r j); horizontal neighbours touch tip to tip ("curved" contacts, along
    the long semiaxis), vertical neighbours touch flat side to flat side ("flat"
    contacts, along the short semiaxis).  The outer ring is frozen.  Every mobile
    ellipse has Z = 4 < 2 d_f = 6; N_floppy = number of mobile ellipses (each one's
    rotation about its centre), N_stresses = (nx − 2) + (ny − 2) (one per row and column
    chain).  The flat contacts block the rotations through curvature.  For the chain
    stresses f = f_curv on horizontal and f_flat on vertical contacts (PW scaling),
    H_V < 0 exactly when f_flat / f_curv exceeds :func:`lattice_critical_ratio` — 1 for
    3 × 3 (:func:`ellipse_among_four`), growing to α² for large lattices (the slowest
    collective rotation, all ellipses turning the same way, is the hardest to block).
    The uniform self-stress (ratio 1) therefore does *not* prove jamming for nx, ny ≥ 4,
    while a flat-loaded one does.

    Expected verdict: ``jammed`` at order 2.

    With ``periodic=True`` the same ellipses fill the periodic box 2αr·nx × 2r·ny, nothing
    is frozen and every ellipse has Z = 4 (the contacts across the box use the images
    ±1 along x or y).  Rows can then slide along x and columns along y (rigid chains
    carry their tip or flat contacts along); the uniform chain stresses are strict, so no
    first-order flex exists, but the slides open the contacts they shear at second
    order: see :func:`periodic_rectangular_lattice`.

    Parameters
    ----------
    nx, ny : int
        Ellipses per row and per column, ≥ 3 (the boundary ring included).
    alpha : float
        Aspect ratio α > 1.
    r : float
        Short semiaxis.
    periodic : bool
        A periodic box and nothing frozen instead of the frozen ring.

    Returns
    -------
    Packing
        Particle index ``i * ny + j`` is at column i, row j.
    """
    nx, ny = int(nx), int(ny)
    if nx < 3 or ny < 3:
        raise ValueError(f"rectangular_lattice: nx, ny must be >= 3 (got {nx}, {ny})")
    alpha, r = float(alpha), float(r)
    ii, jj = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    ii, jj = ii.ravel(), jj.ravel()
    centers = np.column_stack([2 * alpha * r * ii, 2 * r * jj]).astype(float)
    semi = np.tile([alpha * r, r], (nx * ny, 1))
    if periodic:
        # neighbour (i + 1, j) and (i, j + 1), wrapped, with the image of the wrap
        contacts = [c for i in range(nx) for j in range(ny) for c in (
            (i * ny + j, ((i + 1) % nx) * ny + j, (int(i + 1 == nx), 0)),
            (i * ny + j, i * ny + (j + 1) % ny, (0, int(j + 1 == ny))))]
        return Packing(dim=2, centers=centers, semiaxes=semi, orientations=np.zeros(nx * ny),
                       box=np.diag([2 * alpha * r * nx, 2 * r * ny]), contacts=contacts)
    frozen = (ii == 0) | (ii == nx - 1) | (jj == 0) | (jj == ny - 1)
    contacts = []
    for i in range(nx):
        for j in range(ny):
            k = i * ny + j
            if i + 1 < nx and not (frozen[k] and frozen[k + ny]):
                contacts.append((k, k + ny))
            if j + 1 < ny and not (frozen[k] and frozen[k + 1]):
                contacts.append((k, k + 1))
    return Packing(dim=2, centers=centers, semiaxes=semi, orientations=np.zeros(nx * ny),
                   frozen=frozen, contacts=contacts)


def periodic_rectangular_lattice(nx=4, ny=4, alpha=1.5, r=1.0):
    """The rectangular lattice of ellipses in a periodic box, nothing frozen: not jammed.

    Source: the lattice of Appendix A / Fig. 17 of Donev et al. 2007
    (:func:`rectangular_lattice` with ``periodic=True``).  N_f = 3·nx·ny − 2 (the global
    translation is pinned), M = 2·nx·ny, N_stresses = nx + ny (one per row and column
    chain), N_floppy = nx·ny + nx + ny − 2 (the rotations and the row and column slides).
    Several self-stresses and none blocks every floppy mode (the pre-stress SDP has t* < 0:
    −1.10 for the 4×4 default, −1.18 for 6×6): the tip stresses of the rows cannot block
    the sliding of the rows against each other, whose flat contacts open at second order.  Whether a single
    Q̇ opens every contact is the question of LP (18): directions from the SDP's dual give
    one (docs/lp_sdp.md).

    Expected verdict: ``not_jammed`` at order 2 (the strict uniform chain stress excludes a
    first-order flex).

    Parameters
    ----------
    nx, ny : int
        Ellipses per row and per column, ≥ 3.
    alpha : float
        Aspect ratio α > 1.
    r : float
        Short semiaxis.

    Returns
    -------
    Packing
    """
    return rectangular_lattice(nx, ny, alpha, r, periodic=True)


def lattice_critical_ratio(nx, ny, alpha):
    """Critical f_flat / f_curv above which the chain stresses block all rotations.

    Derived here for :func:`rectangular_lattice` (App. A of Donev et al. 2007 gives the
    3 × 3 case): to second order in the rotation angles ω, a tip ("curved") contact
    between neighbours turning by ω₁, ω₂ has ζ = (α² − 1)[(ω₁ + ω₂)² + (ω₁ − ω₂)²/α²]/4
    and a flat contact ζ = −(α² − 1)[(ω₁ + ω₂)²/α² + (ω₁ − ω₂)²]/4.  With the boundary
    frozen the rotation modes are sin(k_x i) sin(k_y j); the hardest to block is the
    slowest, k_x = π/(nx − 1), k_y = π/(ny − 1), giving

        r_c = [α² cos²(k_x/2) + sin²(k_x/2)] / [cos²(k_y/2) + α² sin²(k_y/2)],

    which is 1 for nx = ny = 3 and tends to α² for large lattices.  The tests check it
    against the largest eigenvalue of H_V computed from the PW Hessians.

    Parameters
    ----------
    nx, ny : int
    alpha : float

    Returns
    -------
    float
    """
    kx, ky = np.pi / (int(nx) - 1), np.pi / (int(ny) - 1)
    a2 = float(alpha) ** 2
    cx, sx = np.cos(kx / 2) ** 2, np.sin(kx / 2) ** 2
    cy, sy = np.cos(ky / 2) ** 2, np.sin(ky / 2) ** 2
    return float((a2 * cx + sx) / (cy + a2 * sy))


def ellipse_among_four(alpha=2.0, r=1.0):
    """One ellipse among four fixed ones: two flat and two curved contacts (App. A).

    Source: Appendix A of Donev et al. 2007 — the smallest case of the rectangular
    lattice (Fig. 17) with the boundary frozen (it is ``rectangular_lattice(3, 3)``
    reindexed): fixed ellipses tip to tip at (±2 α r, 0) ("curved" contacts) and flat
    side to flat side at (0, ±2 r) ("flat" contacts).  Two self-stresses (the horizontal
    and the vertical pair), one floppy mode (rotation).  With the PW-scaled forces,
    H_V = f_curv h_curv + f_flat h_flat with h_flat = −h_curv < 0, so the packing is
    pre-stress stable exactly for the self-stresses with f_flat > f_curv.

    Expected verdict: ``jammed`` at order 2.

    Parameters
    ----------
    alpha : float
    r : float

    Returns
    -------
    Packing
        Particle 0 mobile; 1, 2 the curved (left, right) and 3, 4 the flat (bottom,
        top) neighbours; contacts (0, 1), (0, 2), (0, 3), (0, 4).
    """
    alpha, r = float(alpha), float(r)
    centers = np.array([[0, 0], [-2 * alpha * r, 0], [2 * alpha * r, 0], [0, -2 * r],
                        [0, 2 * r]], dtype=float)
    return Packing(dim=2, centers=centers, semiaxes=np.tile([alpha * r, r], (5, 1)),
                   orientations=np.zeros(5), frozen=np.array([False] + [True] * 4),
                   contacts=[(0, 1), (0, 2), (0, 3), (0, 4)])


def rattler_in_cage(n_cage=6, radius=1.0, rattler_radius=0.5):
    """A small disk with no contact inside a ring of frozen touching disks.

    Source: the rattlers of Section IV.A of Donev et al. 2007.  ``n_cage`` frozen disks
    of radius R touch their neighbours around a ring of radius R / sin(π / n_cage); the
    rattler at the centre has no contact, so the backbone has no mobile particle.

    Expected verdict: ``not_jammed`` at order 1.

    Parameters
    ----------
    n_cage : int
    radius, rattler_radius : float

    Returns
    -------
    Packing
        Particle 0 is the rattler; ``contacts`` is the empty list.
    """
    n_cage = int(n_cage)
    R = float(radius)
    ring = R / np.sin(np.pi / n_cage)
    if not rattler_radius < ring - R:
        raise ValueError(f"rattler_in_cage: rattler_radius must be < {ring - R} (a rattler)")
    ang = 2 * np.pi * np.arange(n_cage) / n_cage
    centers = np.vstack([[0.0, 0.0], ring * np.column_stack([np.cos(ang), np.sin(ang)])])
    semi = np.vstack([[rattler_radius] * 2, np.full((n_cage, 2), R)])
    return Packing(dim=2, centers=centers, semiaxes=semi, orientations=np.zeros(n_cage + 1),
                   frozen=np.array([False] + [True] * n_cage), contacts=[])


def square_lattice_disks(n=4, radius=1.0):
    """The square lattice of touching disks in an n × n periodic box.

    Source: the standard unjammed example (Section IV.A of Donev et al. 2007 and
    Torquato & Stillinger's jamming categories): a row can slide along itself; the
    contacts with the neighbouring rows are tangent to the motion and open at second
    order (disks: every H_ij ⪰ 0, Section V.B.2).

    Expected verdict: ``not_jammed`` at order 2 (no first-order unjamming motion exists,
    since the uniform self-stress is strict; the sliding rows are a second-order one).

    Parameters
    ----------
    n : int
        Disks per side, ≥ 2.
    radius : float

    Returns
    -------
    Packing
        Periodic box 2 R n × 2 R n; particle ``i * n + j`` at (2 R i, 2 R j).
    """
    n = int(n)
    if n < 2:
        raise ValueError(f"square_lattice_disks: n must be >= 2 (got {n})")
    R = float(radius)
    ii, jj = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    ii, jj = ii.ravel(), jj.ravel()
    centers = 2 * R * np.column_stack([ii, jj]).astype(float)
    contacts = []
    for i in range(n):
        for j in range(n):
            k = i * n + j
            kx = ((i + 1) % n) * n + j
            contacts.append((k, kx, (1 if i + 1 == n else 0, 0)))
            ky = i * n + (j + 1) % n
            contacts.append((k, ky, (0, 1 if j + 1 == n else 0)))
    return Packing(dim=2, centers=centers, semiaxes=np.full((n * n, 2), R),
                   orientations=np.zeros(n * n), box=2 * R * n * np.eye(2), contacts=contacts)


def triangular_lattice_disks(nx=4, ny=4, radius=1.0):
    """The triangular lattice of touching disks in a periodic box.

    Source: the collectively jammed example of Section IV.A of Donev et al. 2007 (and
    Torquato & Stillinger 2001): every disk touches six neighbours; with the box fixed
    no nontrivial motion keeps the packing non-overlapping.

    Expected verdict: ``jammed`` at order 1.

    Parameters
    ----------
    nx : int
        Disks per row, ≥ 2.
    ny : int
        Rows, even and ≥ 2 (the box is periodic only for an even row count).
    radius : float

    Returns
    -------
    Packing
        Box rows (2 R nx, 0) and (0, √3 R ny); particle ``j * nx + i`` at
        (2 R i + R (j mod 2), √3 R j).
    """
    nx, ny = int(nx), int(ny)
    if nx < 2 or ny < 2 or ny % 2:
        raise ValueError(f"triangular_lattice_disks: need nx >= 2, even ny >= 2 (got {nx}, {ny})")
    R = float(radius)
    h = np.sqrt(3.0) * R
    centers = np.array([[2 * R * i + R * (j % 2), h * j] for j in range(ny) for i in range(nx)])
    contacts = []

    def idx(i, j):
        # wrapped index and image of lattice site (i, j)
        return (j % ny) * nx + (i % nx), (i // nx, j // ny)

    for j in range(ny):
        for i in range(nx):
            k = j * nx + i
            # neighbours: right, upper-right, upper-left (odd rows are shifted right by R)
            up_l, up_r = (i - 1 + j % 2, j + 1), (i + j % 2, j + 1)
            for site in ((i + 1, j), up_r, up_l):
                m, img = idx(*site)
                contacts.append((k, m, img))
    box = np.array([[2 * R * nx, 0.0], [0.0, h * ny]])
    return Packing(dim=2, centers=centers, semiaxes=np.full((nx * ny, 2), R),
                   orientations=np.zeros(nx * ny), box=box, contacts=contacts)


def sphere_among_four(radius=1.0):
    """A mobile sphere touching four fixed spheres at the vertices of a tetrahedron (3D).

    Source: the 3D analogue of Fig. 7 of Donev et al. 2007 (Section VII.A): the d + 1 = 4
    contact normals positively span R³, the uniform self-stress is unique and A (3 × 4)
    has full row rank: N_stresses = 1, N_floppy = 0.

    Expected verdict: ``jammed`` at order 1.

    Parameters
    ----------
    radius : float

    Returns
    -------
    Packing
    """
    R = float(radius)
    v = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]], float) / np.sqrt(3.0)
    centers = np.vstack([np.zeros(3), 2 * R * v])
    q = np.tile([1.0, 0.0, 0.0, 0.0], (5, 1))
    return Packing(dim=3, centers=centers, semiaxes=np.full((5, 3), R), orientations=q,
                   frozen=np.array([False] + [True] * 4),
                   contacts=[(0, 1), (0, 2), (0, 3), (0, 4)])


def ellipsoid_among_six(semiaxes=(2.0, 1.5, 1.0)):
    """A mobile ellipsoid among six fixed identical ones, face-centred on its axes (3D).

    Source: the 3D analogue of Appendix A of Donev et al. 2007 (one cell of the
    affinely stretched simple-cubic lattice).  The mobile ellipsoid (semiaxes
    a > b > c along x, y, z, identity orientation) touches fixed copies at ±2a e_x,
    ±2b e_y, ±2c e_z.  All six normals pass through the centre: three self-stresses
    (one per opposite pair, forces f_x, f_y, f_z in PW scaling) and three floppy modes
    (the rotations).  Rotating about z only involves the xy cross-sections, so by the
    2D result (:func:`ellipse_among_four`) it is blocked exactly when f_y > f_x; likewise
    about y when f_z > f_x and about x when f_z > f_y.  H_V is diagonal in the rotation
    basis, and negative definite exactly when f_z > f_y > f_x — such stresses exist.

    Expected verdict: ``jammed`` at order 2.

    Parameters
    ----------
    semiaxes : (3,) floats
        Semiaxes along x, y, z; a > b > c gives a general ellipsoid (6 DOF).  Two equal
        ones give a spheroid (5 DOF: the spin about its symmetry axis is no DOF), whose
        two remaining rotations are blocked by the analogous strict orderings.

    Returns
    -------
    Packing
        Particle 0 mobile; 1, 2 along ∓x, 3, 4 along ∓y, 5, 6 along ∓z.
    """
    a = np.asarray(semiaxes, float)
    if a.shape != (3,) or not np.all(a > 0):
        msg = f"ellipsoid_among_six: semiaxes must be 3 positive floats (got {semiaxes!r})"
        raise ValueError(msg)
    centers = [np.zeros(3)]
    for k in range(3):
        for sgn in (-1.0, 1.0):
            c = np.zeros(3)
            c[k] = sgn * 2 * a[k]
            centers.append(c)
    q = np.tile([1.0, 0.0, 0.0, 0.0], (7, 1))
    return Packing(dim=3, centers=np.array(centers), semiaxes=np.tile(a, (7, 1)), orientations=q,
                   frozen=np.array([False] + [True] * 6), contacts=[(0, k) for k in range(1, 7)])


# --------------------------------------------------------------------------- registry
class Scene(NamedTuple):
    """An entry of :data:`SCENES` (a tuple: ``entry[1]`` is still the verdict).

    Attributes
    ----------
    build : callable
        The builder; keyword arguments override its defaults.
    verdict : {"jammed", "not_jammed"}
        The expected verdict of :func:`jamcert.certify` with default settings.
    order : int
        The order (1 or 2) at which it is decided.
    description : str
        One line for ``jamcert scenes``.
    """

    build: Callable[..., Packing]
    verdict: str
    order: int
    description: str


#: name → Scene(build, verdict, order, description)
SCENES: dict[str, Scene] = {
    "fig5": Scene(fig5, "jammed", 2,
                  "Fig. 5: ellipse (alpha=2) among 3 fixed ellipses, concurrent normals, "
                  "2 flat + 1 tip contact"),
    "fig5_flexible": Scene(fig5_flexible, "not_jammed", 2,
                           "Fig. 5 construction with 2 tip + 1 flat contact: rotation about I "
                           "opens the contacts at second order"),
    "three_contacts_nonconcurrent": Scene(three_contacts_nonconcurrent, "not_jammed", 1,
                                          "ellipse among 3 fixed ellipses, normals not concurrent"),
    "disk_among_three": Scene(disk_among_three, "jammed", 1, "Fig. 7: disk among 3 fixed disks"),
    "rectangular_lattice": Scene(rectangular_lattice, "jammed", 2,
                                 "Fig. 17 / App. A: 6x6 rectangular lattice of ellipses "
                                 "(alpha=2), boundary frozen, Z=4"),
    "periodic_rectangular_lattice": Scene(periodic_rectangular_lattice, "not_jammed", 2,
                                          "periodic 4x4 rectangular lattice of ellipses (alpha=1.5), "
                                          "nothing frozen: rows and columns slide"),
    "ellipse_among_four": Scene(ellipse_among_four, "jammed", 2,
                                "App. A: ellipse among 4 fixed ones, 2 flat + 2 curved contacts"),
    "rattler_in_cage": Scene(rattler_in_cage, "not_jammed", 1,
                             "disk with no contact inside a ring of frozen disks"),
    "square_lattice_disks": Scene(square_lattice_disks, "not_jammed", 2,
                                  "periodic 4x4 square lattice of disks: rows slide"),
    "triangular_lattice_disks": Scene(triangular_lattice_disks, "jammed", 1,
                                      "periodic 4x4 triangular lattice of disks"),
    "sphere_among_four": Scene(sphere_among_four, "jammed", 1,
                               "3D: sphere among 4 fixed spheres at tetrahedron vertices"),
    "ellipsoid_among_six": Scene(ellipsoid_among_six, "jammed", 2,
                                 "3D: ellipsoid (2, 1.5, 1) among 6 fixed copies along its axes"),
}


def scene(name: str, **kw) -> Packing:
    """Build the registered scene ``name`` with keyword overrides of its builder.

    Parameters
    ----------
    name : str
        A key of :data:`SCENES`.
    **kw
        Passed to the builder.

    Returns
    -------
    Packing

    Raises
    ------
    KeyError
        For an unknown name (the message lists the known ones).
    """
    try:
        builder = SCENES[name].build
    except KeyError:
        known = ", ".join(sorted(SCENES))
        raise KeyError(f"scene: unknown scene {name!r} (known: {known})") from None
    return builder(**kw)
