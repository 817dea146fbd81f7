"""The `Certificate`: a verdict with its evidence, serialisable to JSON (docs/certificate.md)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from decimal import ROUND_CEILING, ROUND_FLOOR, Decimal

import numpy as np

from ..errors import InvalidPackingError
from ..io import atomic_write, json_ready
from ..tolerances import BOUND_DIGITS, NEAR_PAIR_SUGGEST_FACTOR, OPEN_CONTACT_HINT

FORMAT = "jamcert.certificate"
VERSION = 1

VERDICTS = ("jammed", "not_jammed", "inconclusive")
EVIDENCE = ("rigorous", "witness", "numerical")



def format_bound(x, kind, digits=BOUND_DIGITS) -> str:
    """A bound printed with ``digits`` significant digits, rounded toward safety.

    A lower bound is rounded down, an upper bound up (3.526 as a lower bound prints
    "3.52", −3.526 as an upper bound "-3.52"), from the exact binary value of ``x``, so
    the printed number is a bound whenever ``x`` is.

    Parameters
    ----------
    x : float
    kind : {"lower", "upper"}
    digits : int

    Returns
    -------
    str
    """
    if kind not in ("lower", "upper"):
        raise ValueError(f"format_bound: kind must be 'lower' or 'upper' (got {kind!r})")
    x = float(x)
    if not np.isfinite(x) or x == 0.0:
        return f"{x:g}"
    d = Decimal(x)  # exact
    q = Decimal(1).scaleb(d.adjusted() - digits + 1)
    r = d.quantize(q, rounding=ROUND_FLOOR if kind == "lower" else ROUND_CEILING)
    # r has at most ``digits`` significant digits: printing its double with as many gives r
    return f"{float(r):.{digits}g}"


def suggested_contact_tol(near_pairs) -> str:
    """The contact tolerance that would include every near pair (``checks.near_pairs``):
    NEAR_PAIR_SUGGEST_FACTOR times their largest |ζ|, rounded up."""
    return format_bound(NEAR_PAIR_SUGGEST_FACTOR * max(abs(p["zeta"]) for p in near_pairs), "upper")


@dataclass(frozen=True, eq=False)
class Certificate:
    """Outcome of :func:`jamcert.certify`.

    Attributes
    ----------
    verdict : {"jammed", "not_jammed", "inconclusive"}
    order : int or None
        1 or 2: the order of the expansion (9) at which the verdict was decided.
    evidence : {"rigorous", "witness", "numerical"} or None
        ``rigorous``: a proof for the enclosed matrices; ``witness``: an unjamming motion
        checked by moving the particles with the exact contact function; ``numerical``:
        floating-point eigenvalues/solver output with the tolerances in ``checks``.
    reason : str
        One or two sentences saying why.
    n_particles, n_dof, n_contacts, n_stresses, n_floppy : int
        For the backbone (rattlers removed unless kept).
    contacts : list
        ``[i, j, image]`` per contact, in the original particle numbering.
    self_stress : (M,) array or None
        The self-stress used (mean 1), one entry per contact.
    unjamming_motion : dict or None
        ``{"velocity": (N, d + n_rot), "acceleration": (N, d + n_rot)}`` per particle,
        [translation, rotation], zeros for frozen particles and rattlers.
    max_eig_HV : float or None
        Largest eigenvalue of H_V = Vᵀ H(f) V (negative ⇔ second-order jammed).
    rattlers : list of int
    rigorous : dict or None
        Proof data: method, k, certified lower bound σ ≤ λ_min(H_k), enclosure width,
        equilibrium defect ‖A f‖; or a note that no proof was attempted / why it failed.
    timings : dict
        Seconds per stage.
    checks : dict
        Residuals and tolerances behind the verdict (‖A f‖, ‖Aᵀ V‖, singular-value gap,
        solver statuses, witness check, …).
    details : dict
        Non-serialised objects for further analysis: ``network`` (ContactNetwork),
        ``system`` (RigidSystem), ``stress_basis`` S, ``floppy_basis`` V, ``backbone``.
    """

    verdict: str
    order: int | None
    evidence: str | None
    reason: str
    n_particles: int
    n_dof: int
    n_contacts: int
    n_stresses: int | None
    n_floppy: int | None
    contacts: list
    self_stress: np.ndarray | None
    unjamming_motion: dict | None
    max_eig_HV: float | None
    rattlers: list
    rigorous: dict | None
    timings: dict
    checks: dict = field(default_factory=dict)
    details: dict = field(default_factory=dict, repr=False)

    def __post_init__(self):
        if self.verdict not in VERDICTS:
            raise ValueError(f"Certificate: verdict must be one of {VERDICTS} (got {self.verdict!r})")
        if self.evidence is not None and self.evidence not in EVIDENCE:
            raise ValueError(f"Certificate: evidence must be one of {EVIDENCE} (got {self.evidence!r})")
        if self.verdict == "jammed" and self.evidence not in ("rigorous", "numerical"):
            raise ValueError("Certificate: a 'jammed' verdict needs rigorous or numerical evidence")
        if self.verdict == "not_jammed" and self.evidence != "witness" and self.n_dof > 0:
            raise ValueError("Certificate: a 'not_jammed' verdict needs a checked witness")

    def to_dict(self) -> dict:
        """The JSON-ready dict (format ``jamcert.certificate``, version 1)."""
        out = {"format": FORMAT, "version": VERSION}
        for key in ("verdict", "order", "evidence", "reason", "n_particles", "n_dof", "n_contacts",
                    "n_stresses", "n_floppy", "contacts", "self_stress", "unjamming_motion",
                    "max_eig_HV", "rattlers", "rigorous", "timings", "checks"):
            out[key] = json_ready(getattr(self, key))
        return out

    @classmethod
    def from_dict(cls, data, source="certificate") -> Certificate:
        """The certificate of a JSON dict written by `to_dict` (``details`` stays empty).

        Raises
        ------
        InvalidPackingError
            Not a ``jamcert.certificate`` of a known version, or a missing field; the
            message names ``source`` and the field.
        """
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            got = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise InvalidPackingError(f"{source}: format: not a {FORMAT!r} file (got {got!r})")
        if data.get("version") != VERSION:
            raise InvalidPackingError(f"{source}: version: {FORMAT} version {VERSION} is read "
                                      f"(got {data.get('version')!r})")
        need = ("verdict", "order", "evidence", "reason", "n_particles", "n_dof", "n_contacts",
                "contacts", "rattlers")
        missing = [k for k in need if k not in data]
        if missing:
            raise InvalidPackingError(f"{source}: missing field(s) {', '.join(missing)}")
        f = data.get("self_stress")
        motion = data.get("unjamming_motion")
        try:
            return cls(
                verdict=data["verdict"], order=data["order"], evidence=data["evidence"],
                reason=data["reason"], n_particles=int(data["n_particles"]), n_dof=int(data["n_dof"]),
                n_contacts=int(data["n_contacts"]), n_stresses=data.get("n_stresses"),
                n_floppy=data.get("n_floppy"), contacts=list(data["contacts"]),
                self_stress=None if f is None else np.asarray(f, dtype=float),
                unjamming_motion=None if motion is None else
                {k: np.asarray(v, dtype=float) for k, v in motion.items()},
                max_eig_HV=data.get("max_eig_HV"), rattlers=[int(i) for i in data["rattlers"]],
                rigorous=data.get("rigorous"), timings=dict(data.get("timings") or {}),
                checks=dict(data.get("checks") or {}))
        except (TypeError, ValueError) as exc:
            raise InvalidPackingError(f"{source}: {exc}") from None

    @classmethod
    def load(cls, path) -> Certificate:
        """Read a certificate JSON file (`save`, ``jamcert certify -o``)."""
        path = os.fspath(path)
        with open(path, encoding="utf-8") as fh:
            try:
                data = json.load(fh)
            except json.JSONDecodeError as exc:
                raise InvalidPackingError(f"{path}: not JSON ({exc})") from None
        return cls.from_dict(data, path)

    def to_json(self, indent=1) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    def save(self, path) -> None:
        """Write the certificate JSON atomically."""
        with atomic_write(path, "w", encoding="utf-8") as fh:
            fh.write(self.to_json())
            fh.write("\n")

    def summary(self) -> str:
        """A short human-readable report."""
        lines = [
            f"verdict:   {self.verdict}" + (f" (order {self.order})" if self.order else ""),
            f"evidence:  {self.evidence}",
            f"reason:    {self.reason}",
            f"particles: {self.n_particles} ({len(self.rattlers)} rattler(s) excluded)",
            f"DOFs:      {self.n_dof}   contacts: {self.n_contacts}   "
            f"self-stresses: {self.n_stresses}   floppy modes: {self.n_floppy}",
        ]
        if self.max_eig_HV is not None:
            lines.append(f"max eig H_V: {self.max_eig_HV:.6g}")
        if self.rigorous:
            r = self.rigorous
            if r.get("proved"):
                what = (f"lambda_min(A A^T) >= {format_bound(r.get('lower_bound'), 'lower')} (first "
                        "order: A of full row rank)" if r.get("matrix") == "A A^T" else
                        f"with k = {r.get('k'):.3g}: lambda_min(H_k) >= "
                        f"{format_bound(r.get('lower_bound'), 'lower')}")
                lines.append(f"proof:     {r.get('method')} {what}"
                             + (" (for the merged shape model only)" if r.get("merged_shapes") else ""))
            else:
                lines.append(f"proof:     {r.get('message', 'not attempted')}")
        if self.self_stress is not None and len(self.self_stress):
            f = np.asarray(self.self_stress)
            lines.append(f"self-stress: min {f.min():.4g}, max {f.max():.4g} (mean 1)")
        if self.unjamming_motion is not None:
            lines.append("unjamming motion: checked by moving the particles (see --json)")
        gap = self.checks.get("contact_zeta_max")
        if gap is not None and gap > OPEN_CONTACT_HINT and "snap" not in self.checks:
            lines.append(f"note:      the contacts are open by up to zeta = {gap:.2g}; a packing "
                         "at finite pressure (e.g. from MD) is better snapped first "
                         "(--snap, jamcert.snap_to_contact; docs/snap.md)")
        near = self.checks.get("near_pairs")
        if near:
            z = max(abs(p["zeta"]) for p in near)
            lines.append(f"note:      {len(near)} pair(s) lie just outside the contact tolerance (|zeta| up "
                         f"to {z:.3g}, checks.near_pairs, e.g. {near[0]['pair'][:2]}); contact_tol "
                         f"(--contact-tol) = {suggested_contact_tol(near)} would "
                         "include them and may change the verdict")
        unlisted = self.checks.get("unlisted_touching")
        if unlisted:
            lines.append(f"note:      {len(unlisted)} touching pair(s) are missing from the explicit "
                         "contact list (checks.unlisted_touching); trust_contacts=True (--trust-contacts) "
                         "analyses the list as given")
        t = sum(v for v in self.timings.values() if isinstance(v, (int, float)))
        lines.append(f"time:      {t:.3f} s")
        return "\n".join(lines)
