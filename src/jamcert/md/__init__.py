"""Event-driven hard-particle MD (Lubachevsky–Stillinger compression) for jamcert.

``generate_packing`` produces jammed packings of disks, spheres, ellipses and
ellipsoids with their contact networks and PW-scaled contact forces;
``equation_of_state`` measures the free-volume pressure p ≈ C/(1 − φ/φ_J) near jamming.
"""

from .engine import MDEngine
from .eos import equation_of_state
from .generate import generate_packing

__all__ = ["MDEngine", "equation_of_state", "generate_packing"]
