"""An animation of a motion Q(t) = Q̇ t + Q̈ t²/2: the particles moved, frame by frame.

Each frame is the packing moved by :func:`jamcert.packing.move` — the exponential chart
of the project's conventions, the same map the witness check (`pipeline.witness`) moves
the particles with — and drawn as :func:`plot_packing` draws it (3D: the projected
outlines, recomputed per frame).  GIF through matplotlib's PillowWriter; MP4 through
FFMpegWriter when an ``ffmpeg`` executable is present.  The file is written atomically.

The amplitude is for the eye: the witness check verifies the motion for small t only,
and the animation goes on to ANIMATE_AMPLITUDE of a particle size, where particles may
meet again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
from matplotlib import animation

from ..io import atomic_path
from ..packing import Packing, local_width, move
from ..pipeline.witness import motion_size
from .packing import plot_packing, projected_ellipses

__all__ = ["Animation", "animate_motion", "ANIMATION_EXTS", "motion_path"]

#: The largest displacement of the last frame: this many particle sizes (mean largest
#: semiaxis) for translations, radians for rotations.
ANIMATE_AMPLITUDE = 0.3

#: Output suffixes and the matplotlib writer for each.
ANIMATION_EXTS = {".gif": "pillow", ".mp4": "ffmpeg"}


@dataclass(frozen=True)
class Animation:
    """What :func:`animate_motion` wrote.

    Attributes
    ----------
    path : str
    times : (F,) float array
        Path parameter t of each frame.
    figure : matplotlib.figure.Figure
        The figure, left at the last frame (its transforms map the frames' pixels).
    dpi : float
    """

    path: str
    times: np.ndarray
    figure: object
    dpi: float


def _motion_terms(packing, motion):
    """Velocity and acceleration rows (N, d + n_rot) from an array or a motion dict."""
    shape = (packing.n, local_width(packing.dim))
    if isinstance(motion, dict):
        v = motion.get("velocity")
        a = motion.get("acceleration")
    else:
        v, a = motion, None
    if v is None:
        raise ValueError("animate_motion: the motion has no velocity")
    v = np.asarray(v, dtype=float)
    a = np.zeros(shape) if a is None else np.asarray(a, dtype=float)
    for name, x in (("velocity", v), ("acceleration", a)):
        if x.shape != shape or not np.isfinite(x).all():
            raise ValueError(f"animate_motion: {name} must be finite with shape {shape} [translation, "
                             f"rotation] per particle (got {x.shape})")
    return v, a


def motion_path(packing: Packing, motion, frames, amplitude=ANIMATE_AMPLITUDE):
    """Times and local displacements of the frames of a motion.

    Parameters
    ----------
    packing : Packing
    motion : (N, d + n_rot) array or dict with ``velocity`` (and ``acceleration``)
    frames : int
    amplitude : float
        The last frame's displacement, as in ANIMATE_AMPLITUDE; t_max = amplitude /
        max(|Q̇|, √|Q̈|), the witness check's measure of a motion.

    Returns
    -------
    times : (frames,) float array
    local : (frames, N, d + n_rot) float array
        Q̇ t + Q̈ t²/2 per frame, for :func:`jamcert.packing.move`.
    """
    v, a = _motion_terms(packing, motion)
    mag = max(motion_size(packing, v), np.sqrt(motion_size(packing, a)))
    if not mag > 0:
        raise ValueError("animate_motion: the motion is zero (nothing moves)")
    times = np.linspace(0.0, amplitude / mag, int(frames))
    local = v[None] * times[:, None, None] + 0.5 * a[None] * times[:, None, None] ** 2
    return times, local


def animate_motion(packing, motion, path, *, frames=40, fps=20, dpi=80, amplitude=ANIMATE_AMPLITUDE,
                   title=None):
    """Write an animation of the particles moving along a motion.

    Parameters
    ----------
    packing : Packing
    motion : (N, d + n_rot) array or dict
        A velocity, or a certificate's ``unjamming_motion`` dict (``velocity`` and
        ``acceleration``), per particle [translation, rotation].
    path : str or os.PathLike
        ``.gif`` (Pillow) or ``.mp4`` (needs ffmpeg).
    frames : int
        Number of frames (≥ 2), from t = 0 to the amplitude.
    fps : float
    dpi : float
    amplitude : float
        See :func:`motion_path`.
    title : str, optional

    Returns
    -------
    Animation

    Raises
    ------
    ValueError
        A bad motion, suffix or frame count; MP4 without ffmpeg.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in ANIMATION_EXTS:
        raise ValueError(f"animate_motion: the format comes from the suffix: {', '.join(ANIMATION_EXTS)} "
                         f"(got {path!r})")
    writer_name = ANIMATION_EXTS[ext]
    if not animation.writers.is_available(writer_name):
        raise ValueError(f"animate_motion: {ext} needs the {writer_name} writer (no ffmpeg executable "
                         "found); write a .gif instead")
    if int(frames) < 2:
        raise ValueError(f"animate_motion: frames must be >= 2 (got {frames!r})")
    times, local = motion_path(packing, motion, frames, amplitude)
    moved = [move(packing, q) for q in local]
    fig = plot_packing(packing, contacts=[], title=title)
    ax = fig.axes[0]
    _fit_limits(ax, moved)
    patches = {a.get_gid(): a for a in ax.patches if (a.get_gid() or "").startswith("particle-")}
    writer = animation.writers[writer_name](fps=fps)
    with atomic_path(path) as tmp, writer.saving(fig, tmp, dpi):
        for p in moved:
            centers, semi, angle = projected_ellipses(p)
            for k in range(p.n):
                e = patches[f"particle-{k}"]
                e.set_center(centers[k])
                e.width, e.height = 2 * semi[k, 0], 2 * semi[k, 1]
                e.angle = np.degrees(angle[k])
            writer.grab_frame()
    return Animation(path, times, fig, float(dpi))


def _fit_limits(ax, moved):
    """Widen the axes to hold every frame (fixed limits: the frames do not jump)."""
    lo = np.array([ax.get_xlim()[0], ax.get_ylim()[0]])
    hi = np.array([ax.get_xlim()[1], ax.get_ylim()[1]])
    for p in moved:
        centers, semi, _ = projected_ellipses(p)
        lo = np.minimum(lo, (centers - semi[:, :1]).min(axis=0))
        hi = np.maximum(hi, (centers + semi[:, :1]).max(axis=0))
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
