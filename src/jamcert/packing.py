"""The `Packing` model: particles, their shapes, orientations, box and DOF model.

Conventions (docs/architecture.md, fixed):

* 2D orientation is an angle θ; the first semiaxis lies along (cos θ, sin θ).
* 3D orientation is a unit quaternion (w, x, y, z) rotating body to lab frame;
  semiaxis k lies along R(q) e_k.  Shape matrix X = R diag(a⁻²) Rᵀ (Eq. 23–24).
* Degrees of freedom per particle, ordered [translation (d), rotation]:
  disk 2, sphere 3, ellipse 3, spheroid 5 (spin about the symmetry axis removed),
  general ellipsoid 6; frozen particles have none.  Rotations are rotation vectors
  in the exponential chart R(t) = exp([φ(t)]×) R₀.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from .errors import InvalidPackingError
from .tolerances import QUATERNION_NORM_TOL, SHAPE_RTOL


class Shape(IntEnum):
    """Shape class of a particle; it fixes the particle's DOF count."""

    DISK = 0
    ELLIPSE = 1
    SPHERE = 2
    SPHEROID = 3
    ELLIPSOID = 4


#: Degrees of freedom of a mobile particle of each shape class.
SHAPE_DOF = {Shape.DISK: 2, Shape.ELLIPSE: 3, Shape.SPHERE: 3, Shape.SPHEROID: 5, Shape.ELLIPSOID: 6}

#: The same, indexed by the class's integer value (for arrays of classes).
_DOF_BY_CLASS = np.array([SHAPE_DOF[Shape(c)] for c in range(len(Shape))], dtype=np.int64)


def _err(field_name, msg, index=None, value=None):
    where = f"{field_name}[{index}]" if index is not None else field_name
    tail = f" (got {value!r})" if value is not None else ""
    return InvalidPackingError(f"Packing: {where}: {msg}{tail}")


def quaternion_to_matrix(q):
    """Rotation matrices from unit quaternions ``(w, x, y, z)``.

    Parameters
    ----------
    q : (N, 4) float array

    Returns
    -------
    (N, 3, 3) float array
    """
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def matrix_to_quaternion(R):
    """Unit quaternions ``(w, x, y, z)`` (w ≥ 0) from rotation matrices ``(N, 3, 3)``."""
    R = np.asarray(R, dtype=float)
    out = np.empty(R.shape[:-2] + (4,))
    for idx in np.ndindex(R.shape[:-2]):
        m = R[idx]
        t = np.trace(m)
        if t > 0:
            s = 2.0 * np.sqrt(1.0 + t)
            q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
        else:
            k = int(np.argmax(np.diag(m)))
            i, j = (k + 1) % 3, (k + 2) % 3
            s = 2.0 * np.sqrt(1.0 + m[k, k] - m[i, i] - m[j, j])
            q = [0.0, 0.0, 0.0, 0.0]
            q[0] = (m[j, i] - m[i, j]) / s
            q[1 + k] = 0.25 * s
            q[1 + i] = (m[i, k] + m[k, i]) / s
            q[1 + j] = (m[j, k] + m[k, j]) / s
        q = np.array(q)
        out[idx] = q if q[0] >= 0 else -q
    return out


def rotation_matrices(dim, orientations):
    """Body-to-lab rotation matrices ``(N, d, d)`` from angles (2D) or quaternions (3D)."""
    if dim == 2:
        th = np.asarray(orientations, dtype=float)
        c, s = np.cos(th), np.sin(th)
        R = np.empty((th.shape[0], 2, 2))
        R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1] = c, -s, s, c
        return R
    return quaternion_to_matrix(orientations)


def classify_shapes(dim, semiaxes, rtol=SHAPE_RTOL):
    """Shape class of each particle from exact (to ``rtol``) equality of semiaxes.

    A 3D particle with exactly two equal semiaxes is a spheroid whose symmetry axis
    is the third (distinct) one.
    """
    a = np.asarray(semiaxes, dtype=float)
    n = a.shape[0]
    out = np.empty(n, dtype=np.int64)

    def eq(u, v):
        return np.abs(u - v) <= rtol * np.maximum(np.abs(u), np.abs(v))

    if dim == 2:
        out[:] = np.where(eq(a[:, 0], a[:, 1]), Shape.DISK, Shape.ELLIPSE)
        return out
    e01, e02, e12 = eq(a[:, 0], a[:, 1]), eq(a[:, 0], a[:, 2]), eq(a[:, 1], a[:, 2])
    n_eq = e01.astype(int) + e02 + e12
    out[:] = Shape.ELLIPSOID
    out[(n_eq == 1)] = Shape.SPHEROID
    out[(n_eq >= 2)] = Shape.SPHERE
    return out


def symmetry_axis_index(semiaxes):
    """For spheroids: index (0, 1, 2) of the body axis of symmetry (the distinct semiaxis)."""
    a = np.asarray(semiaxes, dtype=float)
    d01 = np.abs(a[:, 0] - a[:, 1])
    d02 = np.abs(a[:, 0] - a[:, 2])
    d12 = np.abs(a[:, 1] - a[:, 2])
    # the two equal semiaxes are the closest pair; the symmetry axis is the remaining one
    return np.argmin(np.stack([d12, d02, d01], axis=1), axis=1)


@dataclass(frozen=True, eq=False)
class Packing:
    """A packing of hard ellipses/ellipsoids (disks/spheres as special cases).

    Parameters
    ----------
    dim : int
        Space dimension, 2 or 3.
    centers : (N, d) float array
        Particle centroids.
    semiaxes : (N, d) float array
        Semiaxes in the body frame, all > 0.
    orientations : (N,) float array (2D angles) or (N, 4) float array (3D quaternions)
        Non-unit quaternions are normalised with a warning; zero ones are rejected.
    box : None or (d, d) float array
        Rows are the lattice vectors of the periodic box; ``None`` for no periodicity.
    frozen : (N,) bool array, optional
        Frozen particles (infinite mass, no degrees of freedom).
    contacts : None or list of (i, j) / (i, j, image)
        Explicit contact list; ``image`` (length d ints) names the periodic image of j,
        at ``centers[j] + box.T @ image``.
    shape_rtol : float
        Relative tolerance for semiaxis equality in the shape classification.
    """

    dim: int
    centers: np.ndarray
    semiaxes: np.ndarray
    orientations: np.ndarray
    box: np.ndarray | None = None
    frozen: np.ndarray | None = None
    contacts: tuple | None = None
    shape_rtol: float = SHAPE_RTOL
    shapes: np.ndarray = field(init=False, repr=False)

    def __post_init__(self):
        dim = self.dim
        if not isinstance(dim, (int, np.integer)) or dim not in (2, 3):
            raise _err("dim", "must be 2 or 3", value=dim)
        dim = int(dim)
        centers = self._array("centers", self.centers, 2)
        n = centers.shape[0]
        if centers.shape[1] != dim:
            raise _err("centers", f"must have shape (N, {dim})", value=centers.shape)
        semiaxes = self._array("semiaxes", self.semiaxes, 2)
        if semiaxes.shape != (n, dim):
            raise _err("semiaxes", f"must have shape ({n}, {dim})", value=semiaxes.shape)
        bad = np.argwhere(~(semiaxes > 0))
        if bad.size:
            i, k = bad[0]
            raise _err("semiaxes", "must be positive", index=f"{i}, {k}", value=float(semiaxes[i, k]))
        if dim == 2:
            ori = self._array("orientations", self.orientations, 1)
            if ori.shape != (n,):
                raise _err("orientations", f"2D angles must have shape ({n},)", value=ori.shape)
        else:
            ori = self._array("orientations", self.orientations, 2)
            if ori.shape != (n, 4):
                raise _err("orientations", f"3D quaternions must have shape ({n}, 4)", value=ori.shape)
            norms = np.linalg.norm(ori, axis=1)
            zero = np.flatnonzero(norms == 0)
            if zero.size:
                raise _err("orientations", "zero quaternion", index=int(zero[0]), value=ori[zero[0]].tolist())
            off = np.flatnonzero(np.abs(norms - 1) > QUATERNION_NORM_TOL)
            if off.size:
                warnings.warn(
                    f"Packing: orientations: {off.size} non-unit quaternion(s) normalised "
                    f"(first: index {off[0]}, norm {norms[off[0]]:.6g})",
                    stacklevel=3,
                )
            ori = ori / norms[:, None]
        box = self.box
        if box is not None:
            box = self._array("box", box, 2)
            if box.shape != (dim, dim):
                raise _err("box", f"must be a ({dim}, {dim}) matrix of lattice rows", value=box.shape)
            vol = abs(np.linalg.det(box))
            scale = np.prod(np.linalg.norm(box, axis=1))
            if not vol > 1e-12 * scale:
                raise _err("box", "lattice vectors are singular (zero volume)", value=box.tolist())
        frozen = self.frozen
        if frozen is None:
            frozen = np.zeros(n, dtype=bool)
        else:
            frozen = np.asarray(frozen)
            if frozen.shape != (n,):
                raise _err("frozen", f"must have shape ({n},)", value=frozen.shape)
            if frozen.dtype != bool:
                if not np.all(np.isin(frozen, (0, 1))):
                    raise _err("frozen", "must be booleans", value=frozen.tolist()[:5])
                frozen = frozen.astype(bool)
        contacts = self.contacts
        if contacts is not None:
            contacts = _validate_contacts(contacts, n, dim, box is not None)
        for name, val in (("centers", centers), ("semiaxes", semiaxes), ("orientations", ori)):
            val.setflags(write=False)
            object.__setattr__(self, name, val)
        frozen = frozen.copy()
        frozen.setflags(write=False)
        object.__setattr__(self, "frozen", frozen)
        object.__setattr__(self, "dim", dim)
        if box is not None:
            box.setflags(write=False)
        object.__setattr__(self, "box", box)
        object.__setattr__(self, "contacts", contacts)
        shapes = classify_shapes(dim, semiaxes, self.shape_rtol)
        shapes.setflags(write=False)
        object.__setattr__(self, "shapes", shapes)

    @staticmethod
    def _array(name, value, ndim):
        try:
            arr = np.array(value, dtype=float)
        except (TypeError, ValueError) as exc:
            raise _err(name, f"not a numeric array ({exc})") from None
        if arr.ndim != ndim:
            raise _err(name, f"must be a {ndim}-D array", value=arr.shape)
        bad = np.argwhere(~np.isfinite(arr))
        if bad.size:
            idx = tuple(int(v) for v in bad[0])
            raise _err(name, "non-finite value", index=", ".join(map(str, idx)), value=float(arr[idx]))
        return arr

    # ------------------------------------------------------------------ properties
    @property
    def n(self) -> int:
        """Number of particles N."""
        return self.centers.shape[0]

    @property
    def periodic(self) -> bool:
        return self.box is not None

    @property
    def rotations(self) -> np.ndarray:
        """Body-to-lab rotation matrices, (N, d, d)."""
        return rotation_matrices(self.dim, self.orientations)

    def shape_matrices_inv(self) -> np.ndarray:
        """X⁻¹ = R diag(a²) Rᵀ for every particle, (N, d, d) (Eq. 24)."""
        R = self.rotations
        return np.einsum("nik,nk,njk->nij", R, self.semiaxes**2, R)

    @property
    def round(self) -> bool:
        """Every particle a disk or sphere (all its semiaxes equal)."""
        return bool(np.all(self.semiaxes == self.semiaxes[:, :1]))

    def merged_shapes(self) -> np.ndarray:
        """Particles whose shape class came from ``shape_rtol``, not from equal semiaxes.

        Their class has fewer DOF than the stored semiaxes give (an ellipse with α − 1 =
        1e-14 counted as a disk loses its rotation): a verdict resting on that model is
        about the merged shape, not the stored one.

        Returns
        -------
        (K,) int array
            Indices, ascending.
        """
        exact = classify_shapes(self.dim, self.semiaxes, 0.0)
        return np.flatnonzero(_DOF_BY_CLASS[self.shapes] < _DOF_BY_CLASS[exact])

    @property
    def bounding_radii(self) -> np.ndarray:
        """Largest semiaxis of each particle (radius of a bounding sphere)."""
        return self.semiaxes.max(axis=1)

    def volume_fraction(self) -> float:
        """φ = Σ particle volumes / box volume (periodic packings only)."""
        if self.box is None:
            raise InvalidPackingError("Packing.volume_fraction: box is None (no periodic box)")
        vols = np.prod(self.semiaxes, axis=1) * (np.pi if self.dim == 2 else 4 * np.pi / 3)
        return float(vols.sum() / abs(np.linalg.det(self.box)))

    def replace(self, **changes) -> Packing:
        """A copy with some fields replaced (validated again)."""
        kw = dict(
            dim=self.dim, centers=self.centers, semiaxes=self.semiaxes,
            orientations=self.orientations, box=self.box, frozen=self.frozen,
            contacts=self.contacts, shape_rtol=self.shape_rtol,
        )
        kw.update(changes)
        return Packing(**kw)

    def rescaled(self, factor: float) -> Packing:
        """A copy with every length (centres, semiaxes, box) multiplied by ``factor``.

        With ``factor`` a power of two the copy is exact: every ζ, λ* and shape class is the
        same to the bit, and so is the verdict."""
        return self.replace(centers=self.centers * factor, semiaxes=self.semiaxes * factor,
                            box=None if self.box is None else self.box * factor)

    def length_unit(self) -> float:
        """The median smallest semiaxis of the mobile particles (of all particles when none
        is mobile): the length unit in which jamcert computes.

        Translations and rotations share one DOF vector, so the floppy modes, H_V and the
        motion checks depend on how a length compares with a radian; measuring lengths in a
        particle size makes them independent of the user's unit (issue 10).  The canonical
        scenes and the generator's packings have a unit of exactly 1."""
        mob = ~self.frozen if (~self.frozen).any() else np.ones(self.n, dtype=bool)
        if not mob.any():
            return 1.0
        return float(np.median(self.semiaxes[mob].min(axis=1)))

    def subset(self, keep) -> Packing:
        """The packing restricted to particles ``keep`` (indices or mask); contacts remapped."""
        keep = np.asarray(keep)
        if keep.dtype == bool:
            keep = np.flatnonzero(keep)
        remap = -np.ones(self.n, dtype=np.int64)
        remap[keep] = np.arange(keep.size)
        contacts = None
        if self.contacts is not None:
            contacts = tuple(
                (int(remap[c[0]]), int(remap[c[1]]), c[2])
                for c in self.contacts
                if remap[c[0]] >= 0 and remap[c[1]] >= 0
            )
        return Packing(
            dim=self.dim, centers=self.centers[keep], semiaxes=self.semiaxes[keep],
            orientations=self.orientations[keep], box=self.box, frozen=self.frozen[keep],
            contacts=contacts, shape_rtol=self.shape_rtol,
        )


def _validate_contacts(contacts, n, dim, periodic):
    out = []
    for k, c in enumerate(contacts):
        try:
            c = list(c)
        except TypeError:
            raise _err("contacts", "each contact must be [i, j] or [i, j, image]", index=k, value=c) from None
        if len(c) not in (2, 3):
            raise _err("contacts", "each contact must be [i, j] or [i, j, image]", index=k, value=c)
        i, j = c[0], c[1]
        for v in (i, j):
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool):
                raise _err("contacts", "particle indices must be integers", index=k, value=c)
            if not 0 <= v < n:
                raise _err("contacts", f"names a missing particle (N = {n})", index=k, value=c)
        if len(c) == 3 and c[2] is not None:
            img = np.asarray(c[2])
            if img.shape != (dim,) or not np.all(np.equal(np.mod(img, 1), 0)):
                raise _err("contacts", f"image must be {dim} integers", index=k, value=c)
            img = tuple(int(v) for v in img)
            if any(img) and not periodic:
                raise _err("contacts", "a nonzero image needs a periodic box", index=k, value=c)
        else:
            img = (0,) * dim
        if i == j and not any(img):
            raise _err("contacts", "a particle cannot touch itself", index=k, value=c)
        out.append((int(i), int(j), img))
    return tuple(out)


def n_rotations(dim: int) -> int:
    """Rotational coordinates per particle in the exponential chart: 1 in 2D, 3 in 3D."""
    return 1 if dim == 2 else 3


def local_width(dim: int) -> int:
    """Width d + n_rot of a particle's local coordinate row [translation, rotation]."""
    return dim + n_rotations(dim)


def rotvec_to_matrix(phi):
    """exp([φ]×): the rotation matrix of a rotation vector φ (3,) (Rodrigues)."""
    th = np.linalg.norm(phi)
    K = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th**2 * K @ K


def move(packing: Packing, local) -> Packing:
    """The packing displaced by local coordinates ``local`` (N, d + n_rot) in the
    exponential chart R ← exp([φ]×) R (2D: θ ← θ + φ); any contact list is dropped.

    ``local`` is laid out as `DOFModel.expand` returns it: per particle [translation,
    rotation].  A motion Q(t) = Q̇ t + Q̈ t²/2 is applied as ``move(p, dof.expand(Q(t)))``.
    """
    d = packing.dim
    centers = packing.centers + local[:, :d]
    if d == 2:
        ori = packing.orientations + local[:, d]
    else:
        R = packing.rotations
        Rn = np.array([rotvec_to_matrix(local[i, d:]) @ R[i] for i in range(packing.n)])
        ori = matrix_to_quaternion(Rn)
    return packing.replace(centers=centers, orientations=ori, contacts=None)



@dataclass(frozen=True, eq=False)
class DOFModel:
    """Which coordinates of each particle are degrees of freedom.

    Each particle has ``n_local = d + n_rot`` local coordinates [translation (d),
    rotation vector (1 in 2D, 3 in 3D)] in the exponential chart.  ``basis[i]`` is an
    ``(n_local, ndof[i])`` matrix whose columns span particle i's DOFs: a motion with
    reduced coordinates ``u`` moves the local coordinates by ``basis[i] @ u``.

    Attributes
    ----------
    ndof : (N,) int array
        DOFs per particle (0 for frozen, 2 disk, 3 sphere/ellipse, 5 spheroid, 6 ellipsoid;
        minus d for the particle pinned to remove global translations).
    offsets : (N + 1,) int array
        Row offsets into the global DOF vector; ``N_f = offsets[-1]``.
    basis : (N, n_local, max_dof) float array
        Column-padded bases (columns beyond ``ndof[i]`` are zero).
    pinned : int or None
        The particle whose translation was removed (periodic box, no frozen particle).
    """

    ndof: np.ndarray
    offsets: np.ndarray
    basis: np.ndarray
    pinned: int | None

    @property
    def n_dof(self) -> int:
        return int(self.offsets[-1])

    def expand(self, Q):
        """Global reduced vector(s) ``(N_f,)``/``(N_f, k)`` → per-particle local ``(N, n_local)``
        (or ``(N, n_local, k)``), zeros for frozen particles."""
        Q = np.asarray(Q, dtype=float)
        squeeze = Q.ndim == 1
        if squeeze:
            Q = Q[:, None]
        n, n_local, kmax = self.basis.shape
        # gather each particle's reduced coordinates into a zero-padded (N, kmax, k) array
        ar = np.arange(kmax)
        idx = self.offsets[:-1, None] + ar[None, :]
        valid = ar[None, :] < self.ndof[:, None]
        U = np.where(valid[:, :, None], Q[np.where(valid, idx, 0)], 0.0)
        out = np.einsum("nlk,nkc->nlc", self.basis, U)
        return out[..., 0] if squeeze else out


def dof_model(packing: Packing, *, remove_global_translations: bool | None = None) -> DOFModel:
    """The DOF model of docs/architecture.md for ``packing``.

    Disks and spheres have no rotation DOF; a spheroid's spin about its symmetry axis
    is removed (its rotation DOFs are the two lab-frame axes perpendicular to the
    symmetry axis); frozen particles have none.  In a periodic box without any frozen
    particle the d global translations are removed by pinning the centroid of the first
    particle with the most DOFs.  ``remove_global_translations`` forces (True) or
    prevents (False) the pinning; None decides by the rule above.  (The certifier passes
    True when it freezes rattlers of a packing that had no frozen particle: rattlers
    are no reference frame.)
    """
    dim, n = packing.dim, packing.n
    n_rot = n_rotations(dim)
    n_local = dim + n_rot
    shapes = packing.shapes
    ndof = np.where(packing.frozen, 0, _DOF_BY_CLASS[shapes])
    pinned = None
    if remove_global_translations is None:
        remove_global_translations = not packing.frozen.any()
    if remove_global_translations and packing.periodic and n > 0 and ndof.max() > 0:
        pinned = int(np.argmax(ndof))
    basis = np.zeros((n, n_local, n_local))
    mobile = ~packing.frozen
    trans = mobile.copy()
    if pinned is not None:
        trans[pinned] = False
    # columns are filled left to right: translations (unless pinned), then rotations
    for k in range(dim):
        basis[trans, k, k] = 1.0
    col0 = np.where(trans, dim, 0)
    ar = np.arange(n)
    rot_full = mobile & np.isin(shapes, (Shape.ELLIPSE, Shape.ELLIPSOID))
    for q in range(n_rot):
        basis[ar[rot_full], dim + q, col0[rot_full] + q] = 1.0
    sph = mobile & (shapes == Shape.SPHEROID)
    if sph.any():
        # rotation DOFs of a spheroid: the lab-frame axes ⟂ its symmetry axis R e_k
        R = packing.rotations[sph]
        k = symmetry_axis_index(packing.semiaxes[sph])
        idx = ar[sph]
        for q, shift in enumerate((1, 2)):
            m = (k + shift) % 3
            basis[idx, dim:, col0[sph] + q] = R[np.arange(idx.size), :, m]
    n_rot_dof = np.where(rot_full, n_rot, 0) + np.where(sph, 2, 0)
    ndof = np.where(mobile, np.where(trans, dim, 0) + n_rot_dof, 0).astype(np.int64)
    offsets = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(ndof, out=offsets[1:])
    return DOFModel(ndof=ndof, offsets=offsets, basis=basis, pinned=pinned)
