"""Optimisation: the paper's linear programs and the pre-stress SDP, on one verified-solve layer.

Modules, low to high:

- `results` — the result records: `SolverStats`, `KKTReport` and the frozen results, all
  derived from one `SolveResult` (status, message, residuals, solver_stats).
- `checks` — the re-checks of solver answers (KKT residuals, Farkas certificates, strict
  flexes), pure numpy.
- `solve` — the verified-solve layer: the backend table (names, default options, status
  maps), the Clarabel retry rule, the standard-form LP solve (`solve_lp`), the snap's QP
  (`solve_qp`) and `LP_SOLVERS` / `SDP_SOLVERS`.
- `lp` — LPs (10), (13), (14)/(15), (18)/(19), (21) of Donev et al. (2007) and their input
  validation.
- `sdp` — the pre-stress stability SDP (Section V.B) for several self-stresses.
- `bundle` — the same question without a floppy basis: max over self-stresses of
  λ_min(k A Aᵀ − H(S w)) by a proximal bundle method (sparse eigensolves of H_k, its
  master QP and bound LP through `solve`).

Every solver answer is re-checked against the original sparse matrices before it can
support a verdict.  cvxpy is imported only where a problem is solved.
May import: errors, tolerances, rigidity (`bundle` reads a `RigidSystem`); never the pipeline.
"""
