"""Rigorous positive-definiteness proofs for jamcert (issue #4).

Interval arithmetic in numba (outward rounding without changing the rounding mode),
Alefeld-Mayer interval Cholesky (dense and sparse), Rump's shifted floating-point
Cholesky test, certified lower bounds on lambda_min, and the enclosure of
H_k = k A A^T - H(f) used by the second-order jamming test of Donev et al. (2007).
See docs/verify.md.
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
