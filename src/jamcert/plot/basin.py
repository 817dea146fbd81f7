"""Maps of δ̃(ΔQ), Eq. (28): the jamming basin of one mobile particle (Figs. 7 and 8).

δ̃(ΔQ) is how much every particle must shrink (about its own centre) for the
displacement ΔQ to be free of overlap.  Scaling two particles by s scales the PW
contact function μ² = 1 + ζ by 1/s² (Eq. 25–27), so the pair touches at s = μ and

    δ̃(ΔQ) = 1 − min_pairs μ(ΔQ) = 1 − √(1 + min ζ(ΔQ)),

exactly, for any shape.  The paper prints Eq. (28) as √(1 + min ζ) − 1; with ζ > 0
apart (docs/architecture.md) that has the opposite sign of the one its own definition
J(δ) = {ΔQ | δ̃(ΔQ) ≤ δ} needs (δ ≥ 0 is the jamming gap), which is the sign used here:
δ̃ < 0 where the particles are apart (they could even grow), 0 at a contact.

The map is a 2D slice ΔQ = ΔQ₀ + u e₁ + w e₂ through the local coordinates
[translation (d), rotation] of one particle, the others held fixed; rotations are
applied in the exponential chart R = exp([φ]×) R₀ (2D: θ = θ₀ + φ), as in
:func:`jamcert.packing.move`.  Every grid point is evaluated with the exact PW contact
function (:func:`jamcert.geometry.pw.pw_contact_batch`), one batch for the whole grid.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.contacts import candidate_pairs
from ..geometry.pw import pw_contact_batch
from ..packing import local_width, rotation_matrices, rotvec_to_matrix
from ..tolerances import NEAR_MARGIN
from .packing import new_figure

__all__ = ["BasinMap", "basin_map", "delta_tilde", "plot_basin"]

#: Names of the local coordinates of a particle, per dimension.
COORDINATES = {2: ("x", "y", "theta"), 3: ("x", "y", "z", "phi_x", "phi_y", "phi_z")}

#: Colormap of δ̃ and the colour of the basin J(δ).
BASIN_CMAP = "viridis"
BASIN_COLOR = "#08306b"


@dataclass(frozen=True)
class BasinMap:
    """δ̃ on a grid of a 2D slice of one particle's local coordinates.

    Attributes
    ----------
    u, w : (n_u,), (n_w,) float arrays
        Grid coordinates along ``axes[0]`` and ``axes[1]``.
    delta : (n_w, n_u) float array
        δ̃(ΔQ₀ + u e₁ + w e₂); rows follow ``w``, columns ``u`` (``imshow`` order).
    axes : (2, d + n_rot) float array
        The slice's directions e₁, e₂ in the particle's local coordinates.
    origin : (d + n_rot,) float array
        ΔQ₀, the slice's offset.
    labels : tuple of 2 str
    particle : int
    """

    u: np.ndarray
    w: np.ndarray
    delta: np.ndarray
    axes: np.ndarray
    origin: np.ndarray
    labels: tuple
    particle: int

    def basin(self, delta):
        """Boolean (n_w, n_u) mask of J(δ) = {δ̃ ≤ δ} on the grid (every component)."""
        return self.delta <= delta

    def cell_area(self):
        """Area of one grid cell in the slice's coordinates."""
        return float((self.u[1] - self.u[0]) * (self.w[1] - self.w[0]))


def _mobile_particle(packing, particle):
    if particle is not None:
        k = int(particle)
        if not 0 <= k < packing.n:
            raise ValueError(f"basin_map: particle must be in [0, {packing.n}) (got {particle!r})")
        return k
    mobile = np.flatnonzero(~np.asarray(packing.frozen, bool))
    if mobile.size != 1:
        raise ValueError(f"basin_map: the packing has {mobile.size} mobile particles; the map of "
                         "Eq. (28) is drawn for one (pass particle=K to move K, the others held fixed)")
    return int(mobile[0])


def _axis_vector(dim, axis):
    names = COORDINATES[dim]
    if isinstance(axis, str):
        if axis not in names:
            raise ValueError(f"basin_map: axis must be one of {names} or a vector (got {axis!r})")
        e = np.zeros(len(names))
        e[names.index(axis)] = 1.0
        return e, axis
    e = np.asarray(axis, dtype=float)
    if e.shape != (len(names),) or not np.isfinite(e).all() or not np.any(e):
        raise ValueError(f"basin_map: a vector axis must be a nonzero ({len(names)},) array in "
                         f"{names} (got {axis!r})")
    return e, "(" + ", ".join(f"{c:.2g}" for c in e) + ")"


def _partners(packing, k, reach):
    """Pairs (k, j, image) of particle k with every particle it can meet within ``reach``."""
    d = packing.dim
    if not packing.periodic:
        j = np.array([m for m in range(packing.n) if m != k], dtype=np.int64)
        return j, np.zeros((j.size, d), np.int64)
    margin = NEAR_MARGIN + reach / (2.0 * float(packing.bounding_radii.max()))
    pi, pj, pn = candidate_pairs(packing, margin=margin)
    first, second = pi == k, (pj == k) & (pi != k)
    j = np.concatenate([pj[first], pi[second]])
    img = np.concatenate([pn[first], -pn[second]])
    return j, img


def delta_tilde(packing, local, *, particle=None):
    """δ̃ of Eq. (28) for displacements of one particle, the others held fixed.

    Parameters
    ----------
    packing : Packing
    local : (G, d + n_rot) float array
        Displacements [translation, rotation] of the particle (exponential chart).
    particle : int, optional
        Default: the packing's only mobile particle.

    Returns
    -------
    (G,) float array
        1 − min_j μ_kj: > 0 where the displaced particle overlaps a neighbour (it is the
        shrinkage that removes the overlap), 0 touching, < 0 apart.
    """
    k = _mobile_particle(packing, particle)
    d = packing.dim
    local = np.atleast_2d(np.asarray(local, dtype=float))
    if local.shape[1] != local_width(d):
        raise ValueError(f"delta_tilde: local must have {local_width(d)} columns (got {local.shape})")
    g = local.shape[0]
    centre = packing.centers[k] + local[:, :d]
    a2 = packing.semiaxes[k] ** 2
    if d == 2:
        R = rotation_matrices(2, packing.orientations[k] + local[:, 2])
    else:
        R0 = packing.rotations[k]
        R = np.array([rotvec_to_matrix(phi) @ R0 for phi in local[:, d:]])
    PA = np.einsum("gik,k,gjk->gij", R, a2, R)
    reach = float(np.abs(local[:, :d]).max()) if g else 0.0
    j, img = _partners(packing, k, reach)
    if not j.size:
        return np.full(g, -np.inf)
    rB = packing.centers[j] + (img @ packing.box if packing.periodic else 0.0)
    PB = packing.shape_matrices_inv()[j]
    m = j.size
    zeta = pw_contact_batch(
        np.ascontiguousarray(np.repeat(centre, m, axis=0)), np.ascontiguousarray(np.repeat(PA, m, axis=0)),
        np.ascontiguousarray(np.tile(rB, (g, 1))), np.ascontiguousarray(np.tile(PB, (g, 1, 1))),
    )[0].reshape(g, m)
    # coincident centres give ζ = −1: the particle must shrink to nothing (δ̃ = 1)
    return 1.0 - np.sqrt(np.maximum(1.0 + zeta.min(axis=1), 0.0))


def basin_map(packing, *, axes=("x", "y"), extent=0.1, n=201, particle=None, origin=None):
    """δ̃(ΔQ) of Eq. (28) on a 2D slice of one particle's configuration space.

    Parameters
    ----------
    packing : Packing
    axes : pair of str or (d + n_rot,) arrays
        The slice's directions: coordinate names (2D ``'x'``, ``'y'``, ``'theta'``; 3D
        ``'x'``, ``'y'``, ``'z'``, ``'phi_x'``, ``'phi_y'``, ``'phi_z'``) or vectors in
        the particle's local coordinates [translation, rotation] (used as given, not
        normalised).
    extent : float or pair of float
        The grid spans [−extent, extent] along each axis (translations in length units,
        rotations in radians).
    n : int or pair of int
        Grid points per axis.
    particle : int, optional
        The particle moved; default the packing's only mobile one.
    origin : (d + n_rot,) float array, optional
        ΔQ₀, the offset of the slice (default 0).

    Returns
    -------
    BasinMap
    """
    k = _mobile_particle(packing, particle)
    d = packing.dim
    if len(axes) != 2:
        raise ValueError(f"basin_map: axes must name 2 directions (got {axes!r})")
    (e1, l1), (e2, l2) = (_axis_vector(d, a) for a in axes)
    ext = np.broadcast_to(np.asarray(extent, dtype=float), (2,))
    nn = np.broadcast_to(np.asarray(n, dtype=int), (2,))
    if not (np.all(ext > 0) and np.all(np.isfinite(ext))):
        raise ValueError(f"basin_map: extent must be finite and > 0 (got {extent!r})")
    if np.any(nn < 3):
        raise ValueError(f"basin_map: n must be >= 3 (got {n!r})")
    q0 = np.zeros(local_width(d)) if origin is None else np.asarray(origin, dtype=float)
    u = np.linspace(-ext[0], ext[0], nn[0])
    w = np.linspace(-ext[1], ext[1], nn[1])
    U, W = np.meshgrid(u, w)
    local = q0 + U.reshape(-1, 1) * e1 + W.reshape(-1, 1) * e2
    delta = delta_tilde(packing, local, particle=k).reshape(W.shape)
    return BasinMap(u, w, delta, np.array([e1, e2]), q0, (l1, l2), k)


def plot_basin(bm, *, delta=None, levels=12, ax=None, title=None, vmax=None):
    """Colour plot of δ̃ with its contours (level sets) and, optionally, the basin J(δ).

    Parameters
    ----------
    bm : BasinMap
    delta : float, optional
        Fill J(δ) = {δ̃ ≤ δ} in a solid colour (the paper's dark-blue region of Fig. 8).
    levels : int or sequence of float
        Contour levels of δ̃ (an int: that many between 0 and ``vmax``).
    ax : matplotlib Axes, optional
    title : str, optional
    vmax : float, optional
        Top of the colour scale (default: the map's 95th percentile of δ̃ ≥ 0).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig = new_figure((6.0, 5.0))
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    D = bm.delta
    if vmax is None:
        pos = D[D >= 0]
        vmax = float(np.percentile(pos, 95)) if pos.size else 1.0
    ext = (bm.u[0], bm.u[-1], bm.w[0], bm.w[-1])
    im = ax.imshow(np.clip(D, 0.0, vmax), origin="lower", extent=ext, cmap=BASIN_CMAP, vmin=0.0,
                   vmax=vmax, aspect="auto", interpolation="nearest", gid="delta-map")
    if isinstance(levels, int):
        levels = np.linspace(0.0, vmax, levels + 1)[1:]
    ax.contour(bm.u, bm.w, D, levels=levels, colors="white", linewidths=0.6)
    if delta is not None:
        ax.contourf(bm.u, bm.w, D, levels=[-np.inf, delta], colors=[BASIN_COLOR])
        ax.contour(bm.u, bm.w, D, levels=[delta], colors="black", linewidths=1.0)
    fig.colorbar(im, ax=ax, label=r"$\tilde\delta(\Delta Q)$, Eq. (28)")
    ax.set_xlabel(f"Δ{bm.labels[0]}")
    ax.set_ylabel(f"Δ{bm.labels[1]}")
    if title:
        ax.set_title(title)
    return fig
