"""The proof wing: rigorous statements about the matrices of the second-order test.

Holds interval arithmetic in numba (outward rounding without changing the rounding mode,
:mod:`~jamcert.verify.interval`), Alefeld–Mayer interval Cholesky, dense and sparse
(:mod:`~jamcert.verify.cholesky`), Rump's shifted floating-point Cholesky test
(:mod:`~jamcert.verify.rump`), positive-definiteness proofs and certified lower bounds on
λ_min of interval matrices (:mod:`~jamcert.verify.proof`), the enclosure of
H_k = k A Aᵀ − H(f) and the choice of k of the second-order jamming test of Donev et
al. (2007), Sections VI.B and VIII.B (:mod:`~jamcert.verify.matrix_enclosure`), and
rigorous enclosures of the PW derivatives from the stored geometry
(:mod:`~jamcert.verify.pw_interval`, :mod:`~jamcert.verify.geometry_enclosure`).
This module is the package's public API.  See docs/verify.md and docs/verify_geometry.md.

May import: packing, geometry, rigidity, errors, tolerances (never opt, pipeline, snap,
md or above).
"""

from .interval import (
    check_interval,
    interval_add,
    interval_div,
    interval_mul,
    interval_sqr,
    interval_sqrt,
    interval_sub,
)
from .matrix_enclosure import (
    DEFAULT_K_GRID,
    PAPER_K,
    KChoice,
    choose_k,
    enclose_stiffness_hessian,
    enclose_stress_matrix,
    prove_full_row_rank,
    prove_jammed,
    reference_stiffness,
)
from .proof import Proof, certified_lower_bound, prove_positive_definite

__all__ = [
    "Proof",
    "prove_positive_definite",
    "certified_lower_bound",
    "enclose_stiffness_hessian",
    "enclose_stress_matrix",
    "choose_k",
    "KChoice",
    "prove_jammed",
    "prove_full_row_rank",
    "DEFAULT_K_GRID",
    "PAPER_K",
    "reference_stiffness",
    "interval_add",
    "interval_sub",
    "interval_mul",
    "interval_div",
    "interval_sqr",
    "interval_sqrt",
    "check_interval",
]
