"""A second opinion: contact forces computed by another code, checked with jamcert's
rigidity matrix and compared with its self-stress (docs/exports.md).

The forces come from

* a LAMMPS *local* dump (``dump local``) of ``compute property/local patom1 patom2`` and
  ``compute pair/local force``: ``ITEM: ENTRIES`` names the columns (``c_1[1] c_1[2]
  c_2[1]``, or ``patom1 patom2 force`` after ``dump_modify colname``); the columns of i, j
  and f are given (``columns={"i": "c_1[1]", "j": "c_1[2]", "f": "c_2[2]"}``) or found by
  the names of `LAMMPS_DEFAULT_COLUMNS`; atom IDs are 1-based;
* a CSV with a header naming ``i, j, f`` (or ``force``) and, optionally, the periodic
  image as ``image_x, image_y[, image_z]`` or one ``image`` cell of d integers —
  jamcert's own contact table (``.contacts.csv``) reads back as is.

The forces are matched to the certificate's contacts by pair (and image, when the list
gives one), converted to the PW scaling of Section III.C when they are Euclidean normal
forces (f_c = F_c / ‖∇_{r_i} ζ_c‖: the PW gradient is normal to both surfaces at the
contact point, so a normal force F_c is the generalised force f_c ∇ζ_c), and judged by

* the relative equilibrium residual ‖A f‖₂ / (‖A‖₂ ‖f‖₂) (Eq. 5, A f = 0 for a
  self-stress), with jamcert's own self-stress's for reference;
* the cosine between f and jamcert's self-stress, and the least-squares factor between
  them;
* the relative distance ‖f − S Sᵀ f‖ / ‖f‖ to the self-stress space (S an orthonormal
  basis of null(A)), which is the measure that matters when there are several;
* the pairs one list has and the other not.
"""

from __future__ import annotations

import csv
import os
import re
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidPackingError
from ..geometry.contacts import candidate_pairs, canonical_pairs, pair_geometry
from ..io.conventions import number
from ..packing import Packing
from ..pipeline.fit import certificate_network
from ..rigidity.spectral import null_spaces, sigma_max_estimate
from ..tolerances import DENSE_DOF_LIMIT
from .tables import backbone_system, certificate_unit, gradient_norms, network_forces

__all__ = ["LAMMPS_DEFAULT_COLUMNS", "OtherForces", "SecondOpinion", "read_force_csv",
           "read_lammps_local", "read_forces", "second_opinion"]

#: Column names found without a mapping in a LAMMPS local dump: the names ``dump_modify
#: colname`` gives them.  Compute columns (``c_1[1]``, ``c_2[2]``) are never guessed: which
#: of ``compute pair/local dist eng force`` is the force depends on the compute's keywords.
LAMMPS_DEFAULT_COLUMNS = {"i": ("patom1",), "j": ("patom2",), "f": ("force",)}

SCALINGS = ("normal", "pw")


@dataclass(frozen=True, eq=False)
class OtherForces:
    """Contact forces from another code.

    Attributes
    ----------
    i, j : (K,) int arrays
        Particle indices (0-based, jamcert's numbering).
    image : (K, d) int array or None
        Periodic image of j, when the list gives it.
    f : (K,) float array
        Forces (compressive positive).
    where : list of str
        Where each entry was read (file and line), for messages.
    scaling : {"normal", "pw"}
        ``normal``: Euclidean normal force magnitudes; ``pw``: already in jamcert's scaling.
    source : str
    """

    i: np.ndarray
    j: np.ndarray
    image: np.ndarray | None
    f: np.ndarray
    where: list
    scaling: str
    source: str


def _column(names, header, wanted, given, where):
    if given is not None:
        if given not in header:
            raise InvalidPackingError(f"{where}: column {given!r} for {wanted} is not in the header "
                                      f"({' '.join(header)})")
        return header.index(given)
    for name in names:
        if name in header:
            return header.index(name)
    raise InvalidPackingError(f"{where}: no column for {wanted} (tried {', '.join(names)}; header: "
                              f"{' '.join(header)}); name it with columns={{'{wanted}': NAME}} "
                              "(--columns)")


def _index(text, offset, where):
    try:
        v = float(text)
    except ValueError:
        raise InvalidPackingError(f"{where}: {text!r} is not a particle ID") from None
    if v != int(v):
        raise InvalidPackingError(f"{where}: {text!r} is not an integer ID")
    k = int(v) - offset
    if k < 0:  # beyond the packing: checked by `second_opinion`, which knows its size
        raise InvalidPackingError(f"{where}: ID {text} is particle {k} < 0 (id_offset {offset})")
    return k


def read_lammps_local(path, *, columns=None, id_offset=1, frame=None, scaling="normal") -> OtherForces:
    """Read one frame (default: the last) of a LAMMPS local dump of pair forces.

    Parameters
    ----------
    path : str or path
    columns : dict, optional
        ``{"i": name, "j": name, "f": name}`` (any subset) naming the ENTRIES columns;
        the others are found by `LAMMPS_DEFAULT_COLUMNS`.
    id_offset : int
        Particle index = atom ID − id_offset (LAMMPS IDs start at 1).
    frame : int, optional
        Negative counts from the end.
    scaling : {"normal", "pw"}

    Raises
    ------
    InvalidPackingError
        A missing ``ITEM: ENTRIES`` or column, a short line, a bad number; the message
        names the line.
    """
    path = os.fspath(path)
    with open(path, encoding="utf-8") as fh:
        lines = fh.read().splitlines()
    frames, k = [], 0
    while k < len(lines):
        if lines[k].startswith("ITEM: NUMBER OF ENTRIES"):
            try:
                count = int(lines[k + 1].split()[0])
            except (IndexError, ValueError):
                raise InvalidPackingError(f"{path}:{k + 2}: NUMBER OF ENTRIES is not an integer") from None
            e = next((m for m in range(k + 2, len(lines)) if lines[m].startswith("ITEM: ENTRIES")), None)
            if e is None:
                raise InvalidPackingError(f"{path}:{k + 1}: no 'ITEM: ENTRIES' line after NUMBER OF ENTRIES")
            frames.append((e, count))
            k = e + 1 + count
        else:
            k += 1
    if not frames:
        raise InvalidPackingError(f"{path}: no 'ITEM: NUMBER OF ENTRIES' (not a LAMMPS local dump)")
    pick = len(frames) - 1 if frame is None else frame
    if not -len(frames) <= pick < len(frames):
        raise InvalidPackingError(f"{path}: frame {frame}: the file has {len(frames)} frame(s)")
    e, count = frames[pick]
    header = lines[e].split()[2:]
    cols = dict(columns or {})
    unknown = set(cols) - {"i", "j", "f"}
    if unknown:
        raise InvalidPackingError(f"columns: keys are i, j, f (got {', '.join(sorted(unknown))})")
    at = {w: _column(LAMMPS_DEFAULT_COLUMNS[w], header, w, cols.get(w), f"{path}:{e + 1}")
          for w in ("i", "j", "f")}
    rows = lines[e + 1:e + 1 + count]
    if len(rows) < count:
        raise InvalidPackingError(f"{path}:{e + 1}: NUMBER OF ENTRIES says {count}, the file has {len(rows)}")
    i, j, f, where = [], [], [], []
    for m, line in enumerate(rows):
        loc = f"{path}:{e + 2 + m}"
        parts = line.split()
        if len(parts) < len(header):
            raise InvalidPackingError(f"{loc}: {len(parts)} values for {len(header)} columns")
        i.append(_index(parts[at["i"]], id_offset, loc))
        j.append(_index(parts[at["j"]], id_offset, loc))
        f.append(number(parts[at["f"]], f"{loc}: force"))
        where.append(loc)
    return _other(i, j, None, f, where, scaling, path)


def _image_cells(header, row, loc):
    """The image of one CSV row: image_x.. columns, or one ``image`` cell; None if absent."""
    named = [h for h in header if re.fullmatch(r"image_[xyz0-2]", h)]
    if named:
        try:
            return [int(row[h]) for h in named]
        except ValueError:
            raise InvalidPackingError(f"{loc}: image {[row[h] for h in named]!r} is not integers") from None
    if "image" in header and row["image"].strip():
        try:
            return [int(v) for v in re.split(r"[\s,;]+", row["image"].strip(" []()")) if v]
        except ValueError:
            raise InvalidPackingError(f"{loc}: image {row['image']!r} is not integers") from None
    return None


def read_force_csv(path, *, columns=None, id_offset=0, scaling="pw") -> OtherForces:
    """Read a CSV of contact forces with a header naming ``i, j, f`` (or ``force``) and,
    optionally, the image (``image_x, image_y[, image_z]`` or one ``image`` cell).

    Raises
    ------
    InvalidPackingError
        A missing column, a bad number or image; the message names the line.
    """
    path = os.fspath(path)
    cols = dict(columns or {})
    with open(path, encoding="utf-8", newline="") as fh:
        reader = csv.DictReader(fh)
        header = [h.strip() for h in (reader.fieldnames or [])]
        reader.fieldnames = header
        at = {w: header[_column(names, header, w, cols.get(w), f"{path}:1")]
              for w, names in (("i", ("i",)), ("j", ("j",)), ("f", ("f", "force")))}
        i, j, img, f, where = [], [], [], [], []
        for m, row in enumerate(reader):
            loc = f"{path}:{m + 2}"
            i.append(_index(row[at["i"]], id_offset, loc))
            j.append(_index(row[at["j"]], id_offset, loc))
            if row[at["f"]] is None or not row[at["f"]].strip():
                raise InvalidPackingError(f"{loc}: empty force")
            f.append(number(row[at["f"]], f"{loc}: force"))
            img.append(_image_cells(header, row, loc))
            where.append(loc)
    has = [x is not None for x in img]
    if any(has) and not all(has):
        k = has.index(False)
        raise InvalidPackingError(f"{where[k]}: no image, while other lines give one")
    if any(has) and len({len(x) for x in img}) > 1:
        raise InvalidPackingError(f"{path}: images of different lengths")
    return _other(i, j, img if all(has) and img else None, f, where, scaling, path)


def _other(i, j, img, f, where, scaling, source):
    if scaling not in SCALINGS:
        raise InvalidPackingError(f"scaling: one of {', '.join(SCALINGS)} (got {scaling!r})")
    return OtherForces(i=np.array(i, dtype=np.int64), j=np.array(j, dtype=np.int64),
                       image=None if img is None else np.array(img, dtype=np.int64).reshape(len(i), -1),
                       f=np.array(f, dtype=float), where=where, scaling=scaling, source=source)


def read_forces(path, *, format=None, columns=None, id_offset=None, frame=None, scaling=None) -> OtherForces:
    """`read_lammps_local` or `read_force_csv`, by ``format`` (``lammps``, ``csv``) or the
    file: a CSV by its extension, else a LAMMPS local dump.  Defaults: LAMMPS IDs from 1
    and normal forces; CSV indices from 0 and the PW scaling."""
    path = os.fspath(path)
    if format is None:
        format = "csv" if path.lower().endswith(".csv") else "lammps"
    if format == "csv":
        if frame is not None:
            raise InvalidPackingError(f"{path}: frame {frame}: a CSV of forces holds one frame")
        return read_force_csv(path, columns=columns, id_offset=0 if id_offset is None else id_offset,
                              scaling=scaling or "pw")
    if format == "lammps":
        return read_lammps_local(path, columns=columns, id_offset=1 if id_offset is None else id_offset,
                                 frame=frame, scaling=scaling or "normal")
    raise InvalidPackingError(f"format: 'lammps' or 'csv' (got {format!r})")


@dataclass(frozen=True, eq=False)
class SecondOpinion:
    """The other code's forces against jamcert's analysis (all norms 2-norms).

    Attributes
    ----------
    n_contacts, n_other, n_matched : int
        jamcert's contacts, the other list's distinct pairs, and those in both.
    missing : list of dict
        jamcert contacts the other list lacks: ``pair`` [i, j, image], ``force`` (jamcert's).
    extra : list of dict
        Other pairs that are no jamcert contact: ``pair``, ``force``, ``zeta`` (in a periodic
        box without the image: the smallest over the near images; None: not even near), ``rattler_or_frozen``
        (touches a rattler or a frozen particle), ``where`` (file and line).
    duplicates : int
        Entries of the other list for a pair already listed (their forces are averaged).
    forces : (M,) array
        The other forces on jamcert's contacts in PW scaling (0 where missing), scaled to mean 1.
    residual : float
        ‖A f‖ / (‖A‖ ‖f‖) of ``forces`` on the backbone.
    residual_jamcert : float or None
        The same for jamcert's self-stress.
    cosine : float or None
        f · f_jamcert / (‖f‖ ‖f_jamcert‖).
    factor : float or None
        The least-squares c in f ≈ c f_jamcert.
    distance : float or None
        ‖f − S Sᵀ f‖ / ‖f‖, S an orthonormal basis of the self-stresses (None beyond the
        dense limit).
    n_stresses : int or None
    scaling : str
    notes : list of str
    """

    n_contacts: int
    n_other: int
    n_matched: int
    missing: list
    extra: list
    duplicates: int
    forces: np.ndarray
    residual: float
    residual_jamcert: float | None
    cosine: float | None
    factor: float | None
    distance: float | None
    n_stresses: int | None
    scaling: str
    notes: list = field(default_factory=list)

    def as_dict(self) -> dict:
        out = {k: getattr(self, k) for k in ("n_contacts", "n_other", "n_matched", "missing", "extra",
                                             "duplicates", "residual", "residual_jamcert", "cosine",
                                             "factor", "distance", "n_stresses", "scaling", "notes")}
        out["forces"] = self.forces.tolist()
        return out

    def report(self, shown=5) -> str:
        """A short human-readable report."""
        def g(x):
            return "n/a" if x is None else f"{x:.3g}"

        lines = [
            f"contacts:  jamcert {self.n_contacts}, other {self.n_other}, matched {self.n_matched}"
            + (f" ({self.duplicates} duplicate entries averaged)" if self.duplicates else ""),
            f"balance:   |A f|/(|A| |f|) = {g(self.residual)} (jamcert's self-stress: "
            f"{g(self.residual_jamcert)}; forces in {self.scaling} scaling)",
            f"agreement: cosine with jamcert's self-stress {g(self.cosine)}, factor {g(self.factor)}; "
            f"distance to the self-stress space ({self.n_stresses} dim) {g(self.distance)}",
        ]
        for name, rows in (("missing", self.missing), ("extra", self.extra)):
            if rows:
                shown_rows = "; ".join(_describe(r) for r in rows[:shown])
                more = f" (+{len(rows) - shown} more)" if len(rows) > shown else ""
                lines.append(f"{name + ':':<10} {len(rows)} pair(s): {shown_rows}{more}")
        lines += [f"note:      {n}" for n in self.notes]
        return "\n".join(lines)


def _describe(row):
    i, j, img = row["pair"]
    text = f"({i}, {j}" + (f", {img}" if img is not None and any(img) else "") + f") f = {row['force']:.3g}"
    if "zeta" in row:
        text += ", not near" if row["zeta"] is None else f", zeta = {row['zeta']:.3g}"
        if row.get("rattler_or_frozen"):
            text += ", a rattler or frozen particle"
    return text


def _keys(i, j, image, d):
    """Standard-order keys (i, j, image tuple or None)."""
    if image is None:
        lo, hi = np.minimum(i, j), np.maximum(i, j)
        return [(int(a), int(b), None) for a, b in zip(lo, hi, strict=True)]
    if image.shape[1] != d:
        raise InvalidPackingError(f"image: {image.shape[1]} components for a {d}D packing")
    ci, cj, cn = canonical_pairs(i, j, image)
    return [(int(a), int(b), tuple(n.tolist())) for a, b, n in zip(ci, cj, cn, strict=True)]


def _pair_zeta(packing, pairs):
    """ζ of each pair (i, j, image): directly when the image is known (or there is no box),
    else the smallest over the candidate images (None: not even a candidate pair)."""
    d = packing.dim
    direct = [k for k, (_a, _b, img) in enumerate(pairs) if img is not None or not packing.periodic]
    out = [None] * len(pairs)
    if direct:
        i = np.array([pairs[k][0] for k in direct])
        j = np.array([pairs[k][1] for k in direct])
        img = np.array([pairs[k][2] or (0,) * d for k in direct]).reshape(-1, d)
        for k, z in zip(direct, pair_geometry(packing, i, j, img)[0], strict=True):
            out[k] = float(z)
    rest = [k for k in range(len(pairs)) if out[k] is None and k not in direct]
    if rest:
        ci, cj, cn = candidate_pairs(packing)
        zeta = pair_geometry(packing, ci, cj, cn)[0] if ci.size else np.zeros(0)
        best = {}
        for a, b, z in zip(np.minimum(ci, cj), np.maximum(ci, cj), zeta, strict=True):
            best[(int(a), int(b))] = min(best.get((int(a), int(b)), np.inf), float(z))
        for k in rest:
            out[k] = best.get(pairs[k][:2])
    return out


def second_opinion(packing: Packing, other: OtherForces, certificate=None) -> SecondOpinion:
    """Check another code's contact forces on ``packing`` against jamcert's analysis.

    Parameters
    ----------
    packing : Packing
    other : OtherForces
        From `read_forces` (or built directly).
    certificate : Certificate, optional
        jamcert's; default: ``certify(packing)``.

    Raises
    ------
    InvalidPackingError
        A particle index beyond the packing, a pair of several periodic contacts matched
        without an image, or a certificate of another packing.
    """
    if certificate is None:
        from ..pipeline.certify import certify

        certificate = certify(packing)
    n, d = packing.n, packing.dim
    for name, idx in (("i", other.i), ("j", other.j)):
        bad = np.flatnonzero((idx < 0) | (idx >= n))
        if bad.size:
            k = int(bad[0])
            raise InvalidPackingError(f"{other.where[k]}: {name} = {int(idx[k])} is beyond the packing's "
                                      f"{n} particles")
    net = certificate_network(packing, certificate)
    jam_full = _keys(net.i, net.j, net.image, d)
    jam = jam_full if other.image is not None else [(a, b, None) for a, b, _ in jam_full]
    by_key = {}
    for c, key in enumerate(jam):
        by_key.setdefault(key, []).append(c)
    theirs = _keys(other.i, other.j, other.image, d)
    values, first = {}, {}
    for k, key in enumerate(theirs):
        if key[0] == key[1] and key[2] is None:
            raise InvalidPackingError(f"{other.where[k]}: a particle's contact with its own image needs "
                                      "the image (image_x, ... columns)")
        values.setdefault(key, []).append(other.f[k])
        first.setdefault(key, k)
    duplicates = sum(len(v) - 1 for v in values.values())
    f = np.zeros(net.m)
    got = np.zeros(net.m, dtype=bool)
    extra_keys = []
    for key, vals in values.items():
        hit = by_key.get(key)
        if hit is None:
            extra_keys.append(key)
            continue
        if len(hit) > 1:
            raise InvalidPackingError(f"{other.where[first[key]]}: pair ({key[0]}, {key[1]}) touches at "
                                      f"{len(hit)} periodic images; the list must give the image")
        f[hit[0]], got[hit[0]] = float(np.mean(vals)), True
    unit = certificate_unit(packing, certificate)
    system, _unit = backbone_system(packing, net, certificate.rattlers, unit)
    notes = []
    if other.scaling == "normal" and net.m:
        # f_c = F_c / ‖∇_{r_i} ζ_c‖: the generalised force of a normal force F_c is F_c ∇ζ_c / ‖∇_{r_i} ζ_c‖
        f = f / gradient_norms(packing, net)
    mean = f[got].mean() if got.any() else 0.0
    if mean != 0:
        f = f / mean
    jf = network_forces(net, certificate, packing)
    A = system.A
    if system.n_dof <= DENSE_DOF_LIMIT:
        rank_rtol = (certificate.checks.get("null_spaces") or {}).get("rank_rtol")
        spaces = null_spaces(A, rank_rtol=rank_rtol)  # one SVD: σ_max and the stress basis S
        norm_a = float(spaces.sigma[0]) if spaces.sigma.size else 0.0
        S = spaces.S
    else:
        norm_a, S = sigma_max_estimate((A.T @ A).tocsr()), None
        notes.append(f"N_f = {system.n_dof} > DENSE_DOF_LIMIT: no self-stress basis, no distance")

    def residual(x):
        nx_ = np.linalg.norm(x)
        return None if nx_ == 0 or norm_a == 0 else float(np.linalg.norm(A @ x) / (norm_a * nx_))

    nf = np.linalg.norm(f)
    cosine = factor = distance = None
    if jf is not None and nf > 0 and np.linalg.norm(jf) > 0:
        cosine = float(f @ jf / (nf * np.linalg.norm(jf)))
        factor = float(f @ jf / (jf @ jf))
    if S is not None and nf > 0:
        distance = float(np.linalg.norm(f - S @ (S.T @ f)) / nf)
    missing = [{"pair": [int(net.i[c]), int(net.j[c]), net.image[c].tolist()],
                "force": None if jf is None else float(jf[c])} for c in np.flatnonzero(~got)]
    zetas = _pair_zeta(packing, extra_keys)
    stuck = packing.frozen.copy()
    stuck[np.asarray(certificate.rattlers, dtype=np.int64)] = True
    extra = [{"pair": [a, b, None if img is None else list(img)],
              "force": float(np.mean(values[(a, b, img)])),
              "zeta": z, "rattler_or_frozen": bool(stuck[a] or stuck[b]),
              "where": other.where[first[(a, b, img)]]}
             for (a, b, img), z in zip(extra_keys, zetas, strict=True)]
    if missing and jf is None:
        for row in missing:
            row["force"] = float("nan")
    return SecondOpinion(
        n_contacts=net.m, n_other=len(values), n_matched=int(got.sum()), missing=missing, extra=extra,
        duplicates=duplicates, forces=f, residual=residual(f) if nf > 0 else float("nan"),
        residual_jamcert=None if jf is None else residual(jf), cosine=cosine, factor=factor,
        distance=distance, n_stresses=None if S is None else int(S.shape[1]), scaling=other.scaling,
        notes=notes)

