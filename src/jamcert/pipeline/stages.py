"""The records handed from one stage of `certify` to the next (frozen dataclasses).

A packing goes `Backbone` → `NullSpaceResult` → `SelfStress` → `Outcome`; the stages
that produce them live in `first_order`, `second_order` and `rigorous`, and
`certify.certify` turns the last `Outcome` into the `Certificate`.  Each record carries
the ``checks`` entries of the stage that made it.  `Stopwatch` collects the seconds per
stage and the route fallbacks taken: the one mutable object of a run, passed explicitly.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field, replace

import numpy as np

from ..geometry.contacts import ContactNetwork, remove_rattlers
from ..packing import DOFModel, Packing, dof_model


class Stopwatch:
    """Seconds per stage (``timings`` of the certificate), summed over repeated stages, and
    the route fallbacks of the run in order (``checks.route.fallbacks``, `routes`)."""

    def __init__(self):
        self.timings = {}
        self.fallbacks = []

    def fell_back(self, stage, tried, then, why):
        """Log that ``stage`` left route ``tried`` for ``then`` because ``why``."""
        self.fallbacks.append({"stage": stage, "tried": tried, "then": then, "why": why})

    @contextmanager
    def __call__(self, name):
        """Time the ``with`` block and add it to ``timings[name]``."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.timings[name] = self.timings.get(name, 0.0) + time.perf_counter() - t0


@dataclass(frozen=True, eq=False)
class Backbone:
    """The packing as analysed: rattlers frozen, and the contacts that remain.

    Attributes
    ----------
    packing : Packing
        The input packing with its rattlers frozen (and no declared contacts).
    network : ContactNetwork
        Every contact of the input packing.
    keep : (M_all,) bool array
        The contacts of ``network`` that are analysed.
    rattlers : (N,) bool array
        Particles excluded as rattlers (Section IV.A).
    dof : DOFModel
        The degrees of freedom of ``packing``.
    """

    packing: Packing
    network: ContactNetwork
    keep: np.ndarray
    rattlers: np.ndarray
    dof: DOFModel

    @property
    def contacts(self) -> ContactNetwork:
        """The analysed contacts (``network`` restricted to ``keep``)."""
        return self.network.select(self.keep)

    @property
    def mobile(self) -> bool:
        """Whether any particle is left to move."""
        return bool((~self.packing.frozen).any())


def make_backbone(packing: Packing, network: ContactNetwork, rattlers, keep) -> Backbone:
    """The `Backbone` of ``packing`` with ``rattlers`` frozen and the contacts ``keep``.

    Frozen rattlers are no reference frame: the global translations of a periodic packing
    are pinned iff the input has no frozen particle.
    """
    frozen = packing.replace(frozen=packing.frozen | rattlers, contacts=None)
    dof = dof_model(frozen, remove_global_translations=not packing.frozen.any())
    return Backbone(frozen, network, keep, rattlers, dof)


def drop_idle(packing: Packing, backbone: Backbone, idle) -> Backbone:
    """``backbone`` with the ``idle`` particles (no force in any self-stress) as rattlers.

    Rattlers are removed recursively again (fewer than d + 1 contacts left), starting from
    the input ``packing``.
    """
    net = backbone.network
    start = packing.frozen.copy() | backbone.rattlers | idle
    more, keep = remove_rattlers(packing.n, packing.dim, net.i, net.j, start)
    rattlers = backbone.rattlers | idle | more
    keep = backbone.keep & keep & ~(rattlers[net.i] | rattlers[net.j])
    return make_backbone(packing, net, rattlers, keep)


@dataclass(frozen=True, eq=False)
class NullSpaceResult:
    """The self-stress and floppy-mode spaces of A (Section VI.B), from either route.

    Attributes
    ----------
    n_stresses, n_floppy : int
    S : (M, n_stresses) float array or None
        Self-stress basis (None when the sparse route did not form it).
    V : (N_f, n_floppy) float array or None
        Orthonormal floppy basis (dense route only).
    sigma_max, gap, zero_rtol : float
        σ_max of A, the singular-value gap, the largest singular value counted as zero
        relative to σ_max.
    complete : bool
        False when the sparse route found only zero eigenvalues (more may exist).
    checks : dict
        ``{"null_spaces": ...}`` for the certificate.
    """

    n_stresses: int
    n_floppy: int
    S: np.ndarray | None = None
    V: np.ndarray | None = None
    sigma_max: float = 0.0
    gap: float = np.inf
    zero_rtol: float = 0.0
    complete: bool = True
    checks: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class SelfStress:
    """A non-negative self-stress f (A f = 0, mean 1): ``kind`` "strict" or "non_strict"."""

    f: np.ndarray
    kind: str
    checks: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class Outcome:
    """What a stage decided: the verdict and the evidence that goes into the certificate.

    Attributes
    ----------
    verdict, order, evidence, reason
        As in `Certificate`.
    f : (M,) float array or None
        The self-stress behind the verdict.
    motion : dict or None
        The checked unjamming motion (``{"velocity", "acceleration"}``).
    max_eig : float or None
        Largest eigenvalue of H_V.
    rigorous : dict or None
        The proof record (None: no proof attempted).
    checks : dict
        The ``checks`` entries of the stages that led here.
    """

    verdict: str
    order: int | None
    evidence: str
    reason: str
    f: np.ndarray | None = None
    motion: dict | None = None
    max_eig: float | None = None
    rigorous: dict | None = None
    checks: dict = field(default_factory=dict)


def inconclusive(order, reason, checks, **evidence) -> Outcome:
    """An ``inconclusive`` outcome with ``numerical`` evidence."""
    return Outcome("inconclusive", order, "numerical", reason, checks=checks, **evidence)


def preceded_by(checks: dict, outcome: Outcome) -> Outcome:
    """``outcome`` with the ``checks`` of earlier stages before its own."""
    return replace(outcome, checks={**checks, **outcome.checks})
