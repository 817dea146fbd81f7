"""Matplotlib figures of packings, contact forces and (un)jamming motions.

Figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas directly,
so nothing here touches pyplot's global state or needs a display.

* Particles are drawn as :class:`matplotlib.patches.Ellipse` (3D packings: the outline
  of each ellipsoid's projection on the xy plane, whose shape matrix is the upper-left
  2 × 2 block of X⁻¹); frozen particles in a different colour.
* Contacts are segments between the centres (to the periodic image of j when the
  contact has an image); with forces, line width ∝ |force| and colour from
  FORCE_CMAP (0 … max |force|, with a colourbar).
* Rattlers (a certificate's ``rattlers``) get a marker at their centre.
* A motion (one row per particle, [translation (d), rotation], as in a certificate's
  ``unjamming_motion["velocity"]``) is drawn as translation arrows and, for the
  rotation about z, a curved arrow around the centre whose sweep ∝ the angular rate.
"""

from __future__ import annotations

import os

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Ellipse, FancyArrowPatch, Polygon

from ..io import atomic_write
from ..packing import local_width
from ..tolerances import PLOT_MOTION_RTOL

__all__ = ["certificate_parts", "motion_rows", "new_figure", "plot_certificate", "plot_packing",
           "projected_ellipses", "save_figure"]

#: Colours: mobile particles, frozen particles, contacts, motion arrows.
MOBILE_COLOR = "#7fc97f"
FROZEN_COLOR = "#fdc086"
CONTACT_COLOR = "#d7301f"
MOTION_COLOR = "#1f4e9c"
#: Floppy modes (directions that keep every contact at first order): drawn dashed, in this colour.
FLOPPY_COLOR = "#252525"
#: A certificate's floppy modes are drawn when it has at most this many (more only clutter).
FLOPPY_SHOWN = 2
#: Colormap of contact forces (0 … max |f|); its top is the largest force.
FORCE_CMAP = "plasma"
#: Rattler marker: style, colour and size (points).
RATTLER_MARKER, RATTLER_COLOR, RATTLER_SIZE = "X", "#e7298a", 11.0

#: Contact line widths (points): without forces, and the range used for forces.
CONTACT_WIDTH = 1.0
FORCE_WIDTH_MAX = 5.0
#: Contacts whose force-scaled width falls below this are drawn dotted at this width.
ZERO_FORCE_WIDTH = 0.5

#: The longest translation arrow is this fraction of the median particle size.
ARROW_FRACTION = 0.8
#: The largest rotation arc sweeps this angle (radians).
ARC_MAX_SWEEP = 1.5 * np.pi


def new_figure(figsize=(6.0, 6.0)):
    """A Figure on its own Agg canvas (no pyplot state, no display)."""
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


#: The picture plane of a 3D packing projected along an axis: its two coordinates, and
#: the index of the rotation (about the projection axis) drawn as an arc.
PLANES = {"z": ((0, 1), 2), "y": ((2, 0), 1), "x": ((1, 2), 0)}


def _plane(packing, axis):
    if axis not in PLANES:
        raise ValueError(f"plot_packing: axis must be one of {', '.join(PLANES)} (got {axis!r})")
    if packing.dim == 2 and axis != "z":
        raise ValueError(f"plot_packing: axis projects 3D packings; this one is 2D (got {axis!r})")
    return PLANES[axis]


def projected_ellipses(packing, axis="z"):
    """Centres (N, 2), semiaxes (N, 2) and angles (N,) of the outlines in the picture plane.

    The shadow of {x | xᵀ X x ≤ 1} along an axis is the ellipse whose inverse shape
    matrix is the 2 × 2 block of X⁻¹ on the other two coordinates.
    """
    (a, b), _ = _plane(packing, axis)
    P = packing.shape_matrices_inv()[:, [a, b]][:, :, [a, b]]
    w, U = np.linalg.eigh(P)  # ascending eigenvalues: U[:, :, 1] is the long axis
    semi = np.sqrt(np.maximum(w[:, ::-1], 0.0))
    angle = np.arctan2(U[:, 1, 1], U[:, 0, 1])
    return packing.centers[:, [a, b]], semi, angle


def _contact_arrays(packing, contacts):
    """(i, j, image) arrays from a ContactNetwork, a list of tuples, or the packing."""
    d = packing.dim
    if contacts is None:
        if packing.contacts is not None:
            contacts = packing.contacts
        else:
            from ..geometry.contacts import contact_network

            contacts = contact_network(packing)
    if hasattr(contacts, "i") and hasattr(contacts, "image"):
        return np.asarray(contacts.i), np.asarray(contacts.j), np.asarray(contacts.image)
    i = np.array([c[0] for c in contacts], dtype=int)
    j = np.array([c[1] for c in contacts], dtype=int)
    img = np.array([c[2] if len(c) > 2 and c[2] is not None else (0,) * d for c in contacts],
                   dtype=int).reshape(-1, d)
    return i, j, img


def motion_rows(packing, motion):
    """The (N, d + n_rot) velocity of a motion array or `unjamming_motion` dict, or None."""
    if motion is None:
        return None
    if isinstance(motion, dict):
        motion = motion.get("velocity")
        if motion is None:
            return None
    v = np.asarray(motion, dtype=float)
    n_local = local_width(packing.dim)
    if v.shape != (packing.n, n_local):
        raise ValueError(
            f"plot_packing: motion must have shape ({packing.n}, {n_local}) "
            f"[translation, rotation] per particle (got {v.shape})"
        )
    return v


def plot_packing(packing, *, contacts=None, forces=None, motion=None, rattlers=None, floppy=None,
                 ax=None, title=None, show_box=True, label=False, colorbar=True, axis="z"):
    """Draw a packing with its contacts, contact forces and a motion.

    Parameters
    ----------
    packing : Packing
    contacts : ContactNetwork or list of (i, j) / (i, j, image), optional
        Default: the packing's explicit contacts, else the detected network.  Pass an
        empty list to draw none.
    forces : (M,) float array, optional
        One value per contact (e.g. a self-stress); line widths are ∝ |force| and the
        colour is FORCE_CMAP at |force| / max |force| (negative values are drawn dashed,
        near-zero ones as thin dotted lines).
    motion : (N, d + n_rot) float array or dict, optional
        Per-particle velocity [translation, rotation] (a certificate's
        ``unjamming_motion`` dict is accepted; its ``"velocity"`` is drawn).
        Translations become arrows, the z rotation a curved arrow around the centre.
    rattlers : sequence of int, optional
        Particles marked as rattlers (Section IV.A): a RATTLER_MARKER at the centre.
    floppy : (N, d + n_rot) float array or sequence of them, optional
        Floppy modes (Section V.A.2), drawn like ``motion`` but dashed in FLOPPY_COLOR
        (gids ``floppy-{m}-translation-{k}`` …).
    ax : matplotlib Axes, optional
        Draw into this axes; default: a new figure.
    title : str, optional
    show_box : bool
        Outline the periodic box, if any.
    label : bool
        Write particle indices at the centres.
    colorbar : bool
        With forces: add a colourbar of the force scale.
    axis : {"z", "y", "x"}
        3D packings: the axis they are projected along (the picture plane is (x, y),
        (z, x) or (y, z)); the rotation about it is drawn as an arc.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if ax is None:
        fig = new_figure()
        ax = fig.add_subplot(1, 1, 1)
    else:
        fig = ax.figure
    (pa, pb), rot_index = _plane(packing, axis)
    centers, semi, angle = projected_ellipses(packing, axis)
    frozen = np.asarray(packing.frozen, bool)
    for k in range(packing.n):
        ax.add_patch(Ellipse(
            centers[k], 2 * semi[k, 0], 2 * semi[k, 1], angle=np.degrees(angle[k]),
            facecolor=FROZEN_COLOR if frozen[k] else MOBILE_COLOR, edgecolor="0.2",
            linewidth=0.8, alpha=0.9, zorder=1, gid=f"particle-{k}",
        ))
        if label:
            ax.text(*centers[k], str(k), ha="center", va="center", fontsize=7, zorder=5)
    lo = (centers - semi[:, :1]).min(axis=0)
    hi = (centers + semi[:, :1]).max(axis=0)

    ci, cj, img = _contact_arrays(packing, contacts)
    if ci.size:
        rb = packing.centers[cj] + (img @ packing.box if packing.periodic else 0.0)
        segs = np.stack([packing.centers[ci][:, [pa, pb]], rb[:, [pa, pb]]], axis=1)
        colors = [CONTACT_COLOR] * ci.size
        if forces is not None:
            f = np.asarray(forces, dtype=float)
            if f.shape != (ci.size,):
                raise ValueError(f"plot_packing: forces must have shape ({ci.size},) "
                                 f"(got {f.shape})")
            fmax = np.abs(f).max()
            scaled = np.abs(f) / fmax if fmax > 0 else np.zeros(ci.size)
            widths = FORCE_WIDTH_MAX * scaled
            norm = Normalize(0.0, fmax if fmax > 0 else 1.0)
            cmap = colormaps[FORCE_CMAP]
            colors = [cmap(norm(abs(x))) for x in f]
            styles = ["--" if x < 0 else "-" for x in f]
            # contacts carrying (almost) no force stay visible as thin dotted lines
            weak = widths < ZERO_FORCE_WIDTH
            widths = np.where(weak, ZERO_FORCE_WIDTH, widths)
            styles = [":" if w else st for w, st in zip(weak, styles, strict=True)]
            if colorbar:
                fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8,
                             label="contact force |f| (PW scaling)")
        else:
            widths = np.full(ci.size, CONTACT_WIDTH)
            styles = ["-"] * ci.size
        for k in range(ci.size):
            ax.plot(segs[k, :, 0], segs[k, :, 1], color=colors[k], lw=widths[k],
                    ls=styles[k], solid_capstyle="round", zorder=3, gid=f"contact-{k}")

    if rattlers is not None and len(rattlers):
        r = np.asarray(rattlers, dtype=int)
        if r.min() < 0 or r.max() >= packing.n:
            raise ValueError(f"plot_packing: rattlers must be particle indices in [0, {packing.n}) "
                             f"(got {r.tolist()})")
        ax.plot(centers[r, 0], centers[r, 1], ls="none", marker=RATTLER_MARKER, ms=RATTLER_SIZE,
                color=RATTLER_COLOR, mec="black", mew=0.5, zorder=6, gid="rattlers")

    v = motion_rows(packing, motion)
    if v is not None:
        _draw_motion(ax, packing, centers, semi, v, (pa, pb), rot_index)
    if floppy is not None:
        modes = np.asarray(floppy, dtype=float)
        for m, mode in enumerate(modes[None] if modes.ndim == 2 else modes):
            _draw_motion(ax, packing, centers, semi, motion_rows(packing, mode), (pa, pb), rot_index,
                         color=FLOPPY_COLOR, ls="--", prefix=f"floppy-{m}-")

    if packing.periodic and show_box:
        B = packing.box[[pa, pb]][:, [pa, pb]]
        corners = np.array([[0, 0], B[0], B[0] + B[1], B[1]])
        ax.add_patch(Polygon(corners, closed=True, fill=False, ls="--", ec="0.4", lw=0.8,
                             zorder=0, gid="box"))
        lo = np.minimum(lo, corners.min(axis=0))
        hi = np.maximum(hi, corners.max(axis=0))
    pad = 0.05 * max(hi - lo) + 1e-12
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    if title:
        ax.set_title(title)
    return fig


def _draw_motion(ax, packing, centers, semi, v, plane, rot_index, color=MOTION_COLOR, ls="-", prefix=""):
    d = packing.dim
    trans = v[:, list(plane)]
    rot = v[:, d + rot_index] if d == 3 else v[:, d]  # rotation about the projection axis
    size = float(np.median(semi[:, 0]))
    # components below PLOT_MOTION_RTOL of the whole motion are rounding noise: not drawn
    floor = PLOT_MOTION_RTOL * np.abs(v).max()
    tlen = np.linalg.norm(trans, axis=1)
    if tlen.max() > floor:
        scale = ARROW_FRACTION * size / tlen.max()
        for k in np.flatnonzero(tlen > floor):
            ax.add_patch(FancyArrowPatch(
                centers[k], centers[k] + scale * trans[k], arrowstyle="-|>", mutation_scale=10,
                color=color, lw=1.5, ls=ls, zorder=4, gid=f"{prefix}translation-{k}",
            ))
    rmax = np.abs(rot).max()
    if rmax > floor:
        for k in np.flatnonzero(np.abs(rot) > floor):
            rad = 0.5 * semi[k, 1]
            sweep = ARC_MAX_SWEEP * rot[k] / rmax
            t = np.pi / 2 - sweep / 2 + np.linspace(0.0, sweep, 40)
            arc = centers[k] + rad * np.column_stack([np.cos(t), np.sin(t)])
            ax.plot(arc[:-1, 0], arc[:-1, 1], color=color, lw=1.2, ls=ls, zorder=4,
                    gid=f"{prefix}rotation-{k}")
            # arrowhead on the last piece, pointing in the sense of rotation
            ax.add_patch(FancyArrowPatch(
                arc[-3], arc[-1], arrowstyle="-|>", mutation_scale=9, color=color,
                lw=1.2, zorder=4, gid=f"{prefix}rotation-head-{k}",
            ))


def certificate_parts(packing, cert):
    """What a certificate adds to a picture, checked against the packing.

    Parameters
    ----------
    packing : Packing
    cert : Certificate or dict
        A :class:`~jamcert.pipeline.certificate.Certificate`, or its JSON dict (the file
        ``jamcert certify -o C.json`` writes, format ``jamcert.certificate``).

    Returns
    -------
    dict
        ``contacts`` (list of (i, j, image)), ``forces`` ((M,) array or None),
        ``motion`` (the ``unjamming_motion`` dict or None), ``rattlers`` (list of int),
        ``floppy`` ((k, N, d + n_rot) array of the floppy modes, in the user's units, or
        None: only a Certificate object holds its floppy basis, in ``details``), ``title``
        (verdict, order, evidence).

    Raises
    ------
    ValueError
        A field that does not fit the packing (named, with the value).
    """
    get = cert.get if isinstance(cert, dict) else (lambda key, default=None: getattr(cert, key, default))
    if isinstance(cert, dict) and cert.get("format") != "jamcert.certificate":
        raise ValueError(f"certificate: format must be 'jamcert.certificate' (got {cert.get('format')!r})")
    contacts = get("contacts") or []
    d = packing.dim
    rows = []
    for c in contacts:
        i, j = int(c[0]), int(c[1])
        if not (0 <= i < packing.n and 0 <= j < packing.n):
            raise ValueError(f"certificate: contacts names particle {max(i, j)} but the packing has "
                             f"{packing.n} (got {list(c)!r}): is it the certificate of this packing?")
        img = tuple(int(x) for x in c[2]) if len(c) > 2 and c[2] is not None else (0,) * d
        rows.append((i, j, img))
    forces = get("self_stress")
    if forces is not None:
        forces = np.asarray(forces, dtype=float)
        if forces.shape != (len(rows),):
            raise ValueError(f"certificate: self_stress has {forces.size} entries for {len(rows)} contacts")
    motion = get("unjamming_motion")
    if motion is not None:
        v = np.asarray(motion.get("velocity"), dtype=float)
        if v.shape != (packing.n, local_width(d)):
            raise ValueError(f"certificate: unjamming_motion.velocity has shape {v.shape}, the packing "
                             f"needs ({packing.n}, {local_width(d)})")
    rattlers = [int(r) for r in (get("rattlers") or [])]
    if any(not 0 <= r < packing.n for r in rattlers):
        raise ValueError(f"certificate: rattlers must be particle indices < {packing.n} (got {rattlers})")
    order = get("order")
    title = f"{get('verdict')} (order {order}, {get('evidence')})" if order else f"{get('verdict')}"
    return {"contacts": rows, "forces": forces, "motion": motion, "rattlers": rattlers,
            "floppy": _floppy_modes(packing, cert), "title": title}


def _floppy_modes(packing, cert):
    """The floppy basis V of a Certificate object as per-particle rows (k, N, d + n_rot)."""
    details = getattr(cert, "details", None) or {}
    V, dof = details.get("floppy_basis"), details.get("dof")
    if V is None or dof is None or np.ndim(V) != 2 or V.shape[1] == 0:
        return None
    rows = np.moveaxis(dof.expand(np.asarray(V, dtype=float)), -1, 0)
    if rows.shape[1] != packing.n:
        return None
    # the certifier works in lengths / length_unit: translations back to the user's units
    rows[:, :, :packing.dim] *= float(cert.checks.get("length_unit", 1.0))
    return rows


def plot_certificate(packing, cert, *, ax=None, title=None, axis="z", floppy="auto",
                     colorbar=True):
    """Draw a packing with a certificate's contacts, self-stress, rattlers and unjamming motion.

    Parameters
    ----------
    packing : Packing
    cert : Certificate or dict
        Uses ``contacts``, ``self_stress``, ``rattlers`` and ``unjamming_motion``
        (:func:`certificate_parts`; a dict is the certificate's JSON).
    ax : matplotlib Axes, optional
    title : str, optional
        Default: the verdict, order and evidence.
    axis : {"z", "y", "x"}
        3D packings: the projection axis (:func:`plot_packing`).
    floppy : {"auto", True, False}
        Draw the floppy modes (a Certificate object only): ``"auto"`` when there are at
        most FLOPPY_SHOWN of them and no unjamming motion is drawn (a second-order motion
        starts along a floppy mode: the arrows would coincide).
    colorbar : bool
        Draw the force colourbar (:func:`plot_packing`; panels sharing one scale omit it).

    Returns
    -------
    matplotlib.figure.Figure
    """
    parts = certificate_parts(packing, cert)
    modes = parts["floppy"]
    if modes is not None:
        crowded = len(modes) > FLOPPY_SHOWN or parts["motion"] is not None
        if floppy is False or (floppy == "auto" and crowded):
            modes = None
    return plot_packing(packing, contacts=parts["contacts"], forces=parts["forces"],
                        motion=parts["motion"], rattlers=parts["rattlers"], floppy=modes, ax=ax,
                        title=parts["title"] if title is None else title, axis=axis,
                        colorbar=colorbar)


def save_figure(fig, path, *, dpi=150):
    """Write ``fig`` to ``path`` atomically (:func:`jamcert.io.atomic_write`).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        The format comes from the suffix (``.png``, ``.pdf``, ``.svg``, …).
    dpi : float

    Returns
    -------
    str
        The path written.
    """
    path = os.fspath(path)
    fmt = os.path.splitext(path)[1][1:].lower() or "png"
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format=fmt, dpi=dpi, bbox_inches="tight")
    return path
