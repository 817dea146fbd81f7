"""Rigidity: the linear algebra of a contact network (Donev et al. 2007, Sections III–V).

`assembly` builds the sparse rigidity matrix A = ∇_Q ζ (N_f × M), the stress matrix
H(f) = Σ f_c H_c (Eq. 20) and H_k = k A Aᵀ − H(f) from the Perram–Wertheim derivatives;
`spectral` computes null spaces (self-stresses, floppy modes), H_V = Vᵀ H V and the
eigenvalues of H_k.  May import: packing, geometry, errors, tolerances.
"""

from .assembly import RigidSystem, assemble, pair_derivatives

__all__ = ["RigidSystem", "assemble", "pair_derivatives"]
