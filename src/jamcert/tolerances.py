"""Every decision threshold of jamcert, named for what it decides, with the measurement or
argument that set it.  One home: modules import these names, none defines its own.

Imports nothing from jamcert (every layer may import it).  Values are plain floats, ints
and tuples so that numba kernels can read them as compile-time constants.
"""

# ──── Packing ─────────────────────────────────────────────────────────────────

#: Relative tolerance under which two semiaxes count as equal when detecting the
#: shape class.  Deliberately tiny (docs/architecture.md): near-spheres with α − 1 ≈ 1e-6 are a
#: regime the paper studies, and calling them spheres would change the verdict.
SHAPE_RTOL = 1e-14

#: Quaternions whose norm differs from 1 by more than this are normalised with a warning.
QUATERNION_NORM_TOL = 1e-12

#: A file's quaternion whose norm differs from 1 by more than this is refused, not
#: normalised: rounding (float32 files: 1e-7; six printed digits: 1e-6) stays far below,
#: while another convention (Euler angles, an axis times an angle) is far above.
QUATERNION_NOT_UNIT_TOL = 1e-3

#: A periodic packing's centre is kept exactly as stored while its fractional coordinates
#: lie within this many cells of [0, 1): particles moved by a snap or a witness drift out
#: of the cell, the analysis uses images of the stored centres exactly, and a file written
#: by jamcert must read back bit for bit.  Further out (an unwrapping MD code, or a box
#: that does not match the centres) it is wrapped into the cell with a warning.
CELL_DRIFT_MAX = 1.0

# ──── Other tools' file formats ──────────────────────────────────────────────

#: A 2D particle stored as a quaternion (GSD, LAMMPS, extended XYZ) must rotate about z:
#: its x and y components may differ from 0 by rounding (float32: ~1e-7) but not more;
#: above this the particle is tilted out of the plane and the file is refused.
PLANAR_QUATERNION_TOL = 1e-6

#: A float32 box entry (the HOOMD schema stores the box so) on a grid of this spacing is
#: taken as exact (a box of 10 or 12.25 is); off it, the box is rounded to ~1e-7 L and the
#: reader warns, as for float32 positions.
FLOAT32_EXACT_BOX_GRID = 2.0**-10

# ──── Contacts ────────────────────────────────────────────────────────────────

#: Default contact tolerance on ζ.  Canonical scenes built exactly have |ζ| ~ 1e-15;
#: MD packings at reduced pressure p have gaps ~ 1/p, so pass ``tol`` ≈ 10/p for them.
DEFAULT_CONTACT_TOL = 1e-9

#: Candidate pairs are those whose bounding spheres come within this fraction of their
#: radii sum; the non-contacts among them are reported as "near" pairs.
NEAR_MARGIN = 0.25

# ──── Null spaces ─────────────────────────────────────────────────────────────

#: Singular values below RANK_RTOL · σ_max count as zero.  Exactly constructed scenes
#: give ~1e-15; MD packings at reduced pressure 1e6–1e9 give the self-stress singular
#: value 3–6 decades below the next one (paper Sec. VI.B), so 1e-9 separates both.
RANK_RTOL = 1e-9

#: An approximate self-stress (the auto rank rule counted σ > RANK_RTOL·σ_max as zero)
#: is explained by gaps when the contacts' max |ζ| reaches GAP_EXPLAINS_DEFECT × its
#: defect ‖A f‖/‖|A| |f|‖ (with the decision band): MD packings, whose gaps ε give a
#: defect ~ε (disks) to ~√ε (ellipses along soft modes), sit at ζ/defect ≳ 3e-5 up to
#: p = 1e9; touching geometry without a self-stress at ≤ 3e-7 (the snapped rectangular
#: lattice: |ζ| 9e-14, defect 3e-7; near-concurrent normals: 2e-16 against ~0.1 δ).
#: Unexplained, a `jammed` on it becomes `inconclusive` (`pipeline.certify.unexplained_stress`).
GAP_EXPLAINS_DEFECT = 1e-5

#: A numerical null space whose gap σ_{nonzero}/σ_{zero} is below this is ambiguous.
MIN_GAP = 1e3

#: With ``rank_rtol=None`` ("auto") a drop by at least MIN_GAP between consecutive
#: singular values below AUTO_MAX_RTOL·σ_max also ends the range: packings from MD at
#: reduced pressure p have an approximate self-stress with σ ~ 1/p (Sec. VI.B).
AUTO_MAX_RTOL = 1e-3

#: Eigenvalues of AᵀA/σ_max² are accurate to ~1e-16 absolute, so singular values below
#: ~1e-8 σ_max cannot be told apart through AᵀA: the sparse route's rank threshold is
#: max(rank_rtol, sqrt(SPARSE_EIG_FLOOR)) = 1e-7 by default.
SPARSE_EIG_FLOOR = 1e-14

#: The sparse route resolves at most this many self-stresses (eigsh with k this large
#: is slower than the dense SVD of the packings that have them).
MAX_SPARSE_STRESSES = 1536

# ──── LP re-checks ────────────────────────────────────────────────────────────

#: Relative primal residual (equalities and inequality violations). Clarabel's
#: default ``tol_feas`` is 1e-8; one decade of margin for the recomputation in
#: a different norm (∞ here, 2-norm scaled in Clarabel).
PRIMAL_RTOL = 1e-7

#: Relative dual residual ``‖c + A_eqᵀy + Gᵀz‖∞`` and sign violation of ``z``.
#: Looser than PRIMAL_RTOL: Clarabel checks its 1e-8 in the equilibrated space,
#: and its "optimal" answers to LP (13) on jittered triangular nets measured
#: 1.2e-7 (N_f = 648) and 1.7e-7 (N_f = 2888) here, unscaled.
DUAL_RTOL = 1e-6

#: Relative duality gap ``|cᵀx − (−b_eqᵀy − hᵀz)| / (1 + |p| + |d|)``. Clarabel's
#: default ``tol_gap_rel`` is 1e-8, plus one decade.
GAP_RTOL = 1e-7

#: Relative complementarity ``max_i |z_i (h − Gx)_i| / (1 + |p| + |d|)``.
COMPL_RTOL = 1e-7

#: Relative stationarity residual of a Farkas certificate normalised to
#: ``b_eqᵀy + hᵀz = −1``. Interior-point certificates are approximate: measured
#: 1.9e-6 (Clarabel) and 5.9e-6 (OSQP) on 6×9 random LP (13) instances, 1e-16
#: for HiGHS. A certificate is a numerical statement only; witnesses (flexes)
#: derived from it are checked separately.
FARKAS_RTOL = 1e-5

#: A box Farkas certificate (`opt.solve.box_farkas`, HiGHS's dual ray) must have a value
#: below −FARKAS_MARGIN_RTOL × the size of its terms: its rounding error is ~(m + n)·eps of
#: that size (≤ 1e-11 at 10⁵ rows), so rounding cannot decide the claim.
FARKAS_MARGIN_RTOL = 1e-9

#: Classification threshold on ε* of LP (13) with the normalisation eᵀf = M
#: (mean force 1): "strict" above, "none" below −tol, "non_strict" between.
#: Ten times the solvers' 1e-8 accuracy on ε; a contact carrying less than 1e-7
#: of the mean force cannot be told from an unstressed one by these solvers.
STRESS_EPS_TOL = 1e-7

#: A flex q is strict on contact c when (Aᵀq)_c > FLEX_RTOL · (|A|ᵀ|q|)_c, i.e.
#: clearly above the LP's 1e-8 accuracy relative to the size of the terms.
#: The same threshold, relative to the largest value the boxed LP can reach,
#: decides "a flex exists" from an LP objective.
FLEX_RTOL = 1e-7

#: A contact is active under load when f_c > ACTIVE_RTOL · max(f) (LP (21)).
#: Interior-point solvers leave inactive forces at ~1e-9 · max(f).
ACTIVE_RTOL = 1e-7

# ──── Pre-stress SDP ──────────────────────────────────────────────────────────

#: method="auto" solves the SDP directly up to this many floppy modes, and uses
#: the cutting plane beyond. Measured on 2 shared cores (see docs/lp_sdp.md):
#: direct Clarabel 0.1 s at n = 30, 2 s at n = 60, 23 s at n = 100 (docs/architecture.md:
#: 128 s at 150); the cutting plane 0.5–2 s at n = 60 and 0.45 s (3 iterations)
#: against 23 s direct on the 10×10 rectangular lattice (n = 64, n_ss = 16).
SDP_DIRECT_MAX_N = 40

#: t counts as positive (pre-stress stable) only when t > SDP_EIG_RTOL · ‖Σ w_k G_k‖₂.
#: LAPACK's symmetric eigensolvers have backward error ~ n·eps·‖X‖ (≈ 2e-13 at
#: n = 1000); 1e-10 keeps a ≥ 500× margin up to n ≈ 2000. It is a floating-point
#: statement only: rigorous proofs are the verify module's job.
SDP_EIG_RTOL = 1e-10

#: A returned f with min f ≥ −SDP_F_NEG_TOL (mean force 1) is taken as feasible
#: before repair. Interior-point SDP solvers return f ≈ −1e-9 on the boundary.
SDP_F_NEG_TOL = 1e-7

#: The returned f is pushed (by a convex combination with the strictly positive
#: f₀ of LP (13)) to min f ≥ SDP_F_STRICT_TOL when it is smaller, so that f is a
#: strict self-stress; SDP_F_STRICT_TOL is above lp.STRESS_EPS_TOL.
SDP_F_STRICT_TOL = 1e-6

#: The cutting-plane method stops when (t_upper − t_lower) ≤ SDP_CP_GAP_RTOL · ‖Σ w_k G_k‖₂.
#: Small SDPs are solved to ~1e-8 by Clarabel; 1e-6 leaves two decades.
SDP_CP_GAP_RTOL = 1e-6

#: G_k must be symmetric to within SDP_SYM_RTOL · ‖G_k‖_max (then they are symmetrised).
SDP_SYM_RTOL = 1e-10

#: S must have full column rank: σ_min(S) > SDP_S_RANK_RTOL · σ_max(S). With dependent
#: columns w is unbounded along null(S) and the SDP need not be bounded.
SDP_S_RANK_RTOL = 1e-10

#: The cutting plane adds a new top eigenvector (unit norm) to the subspace P only when
#: its part outside span(P) (after Gram–Schmidt twice) has norm above this: eigenvectors
#: of the nearly converged iterates are accurate to about sqrt(eps) ≈ 1e-8, so a smaller
#: remainder is a direction already in P and the subspace has stalled.
SDP_CP_NEW_DIRECTION_TOL = 1e-8

#: The repair weight θ is enlarged to θ (1 + SDP_REPAIR_THETA_RTOL) + SDP_REPAIR_THETA_ATOL
#: so that rounding in (1 − θ) w + θ w₀ and in the renormalisation eᵀf = M cannot leave
#: min f a few ulps below SDP_F_STRICT_TOL; both are far below any effect on t.
SDP_REPAIR_THETA_RTOL = 1e-9

SDP_REPAIR_THETA_ATOL = 1e-15

#: An eigenvector of the SDP's dual Z (tr Z = 1) is a candidate flex direction when its
#: eigenvalue exceeds this fraction of λ_max(Z): interior-point duals leave ~1e-8 on the
#: directions outside the optimal face (measured 1e-9…1e-8 on the periodic 6×6 lattice,
#: against 1e-2…0.7 inside it), and 1e-4 keeps two decades from both.
SDP_DUAL_RANK_RTOL = 1e-4

#: Random directions x = Z^{1/2} g (g Gaussian, a fixed seed) drawn from the dual's range
#: when no single eigenvector of Z is a flex (Z of rank > 1).  On the periodic 6×6 lattice
#: (α = 1.5, rank Z = 3) the best of 64 had LP (19) ε = 0.016 where every eigenvector of Z
#: had ε ≤ 1.4e-7; 64 samples cost ~1 ms of dense algebra at n_floppy = 46.
SDP_FLEX_SAMPLES = 64

#: Seed of those samples: the candidates, and so the verdict, are the same on every run.
SDP_FLEX_SEED = 20070516

# ──── Certification ───────────────────────────────────────────────────────────

#: Relative size (to max |eig|, and to ‖H‖) below which an eigenvalue of H_V counts as 0.
HV_EIG_RTOL = 1e-9

#: A self-stress entry below −STRESS_SIGN_RTOL·max|f| makes a unique self-stress
#: "of both signs"; entries within ±STRESS_SIGN_RTOL·max|f| count as zero.
STRESS_SIGN_RTOL = 1e-8

#: LP (13) is written in the self-stress basis (f = S w) up to this many stresses; the
#: triangular 32x32 lattice (1026 stresses) took 98 s that way.
LP13_BASIS_MAX = 64

#: Above this N_f the null spaces are counted by the sparse route first; the dense SVD is
#: still used up to DENSE_DOF_LIMIT when H_V or the SDP needs the floppy basis, and when
#: the sparse route is inconclusive.  Measured in one run (benchmarks/bench_auto.py, one
#: BLAS thread, docs/auto.md): whole certificates dense/sparse ≈ 1.0 at N_f = 184–298,
#: 1.3 at 597, 2.3–2.9 at 870–898 (MD spheres, ellipses), 14–18 at 1900 (MD disks).
#: It was 1000 (the 32x32 triangular lattice, N_f = 2046: 16 s dense, 0.3 s sparse) until
#: the held-out set showed auto 2.3–2.9x slower than the sparse route at N_f ≈ 900.
SPARSE_FIRST_DOF = 500

#: Largest N_f for which the dense SVD route is used (SVD of 5000 × 5000 ≈ 30 s here).
DENSE_DOF_LIMIT = 5000

# ──── LP backends of method="auto" (benchmarks/bench_lp14.py, docs/auto.md) ──────

#: LP (14) of a 3D packing with LP14_DIRECT_M[0] ≤ M ≤ LP14_DIRECT_M[1] contacts goes to
#: HiGHS called directly first (no cvxpy).  bench_lp14.py, one run, best of 2: on every 3D
#: MD list with 545 ≤ M ≤ 2919 (spheres N = 300, 1000; ellipsoids N = 100) it was
#: 1.4–4.8× as fast as Clarabel; at M ≈ 280 a wash (0.64–1.02, both ≤ 0.03 s); at
#: M = 5536 (1000 ellipsoids) 0.39×.  In 2D Clarabel stays first: direct was 0.17–1.07×
#: on 11 of 13 lists (1.8–2× only on the p = 10⁴ ellipses, M = 2861, one packing).
LP14_DIRECT_M = (500, 3000)

#: The LP fallback chain of "auto" (clarabel → highs → scs) tries SCS, a first-order
#: method, only up to this many contacts: on LP (14) it took 1.5 s at M = 1899 (Clarabel
#: 0.08 s) and 8–36 s at M = 2861 (Clarabel 1.9–6 s), and > 10 CPU min at M ≈ 18 500.
SCS_FALLBACK_MAX_M = 1000

#: Largest |ζ| over the contacts above which the summary suggests snapping (exactly
#: constructed packings touch to ~1e-15; MD packings at pressure p are open by ~1/p).
OPEN_CONTACT_HINT = 1e-9

#: A self-stress passes the equilibrium re-check when ‖A f‖/(σ_max ‖f‖) is at most this
#: many times the largest singular value counted as zero (at least RANK_RTOL): a residual
#: MIN_GAP = 10³ times larger would lie beyond the gap that separates zero singular values.
STRESS_RESIDUAL_FACTOR = 1e3

#: Each restart after a non-strict self-stress freezes at least one idle particle, so the
#: loop ends by itself; the bound caps the cost (every pass repeats the null spaces and
#: LP (13)) on a network whose idle particles keep cascading — it is then inconclusive.
MAX_RATTLER_RESTARTS = 10

#: The sparse second-order route asks for the eigenvalues of H_k nearest
#: −HK_SHIFT_RTOL·max|H(f)|: never exactly on an eigenvalue (the factorisation of
#: H_k − σI must exist), and close to 0, where the sign that decides lies.
HK_SHIFT_RTOL = 1e-3

#: An eigenvector of H_k, projected on null(Aᵀ), is a floppy mode when
#: ‖Aᵀq̇‖/(√max|AAᵀ| ‖q̇‖) is below this: one decade under the sparse route's own
#: resolution of singular values (√SPARSE_EIG_FLOOR = 1e-7).
HK_FLOPPY_RTOL = 1e-8

#: The stress returned by the pre-stress SDP is f = S w, so ‖A f‖/(σ_max ‖f‖) inherits
#: ‖A S‖ ~ 1e-15 whatever the solver's accuracy on w; a residual above the solvers' own
#: 1e-6 accuracy means f left the self-stress space and is rejected.
SDP_STRESS_RESIDUAL_RTOL = 1e-6

#: Non-contacts with contact_tol < |ζ| ≤ NEAR_PAIR_BAND·contact_tol are "near pairs": a
#: slightly larger tolerance would make them contacts, change the network and possibly
#: the verdict, so the certificate lists them (``checks.near_pairs``).  Two decades: the
#: band is about the network (MD gaps ~1/p spread over a few decades), not about the
#: decision margins of the other thresholds.
NEAR_PAIR_BAND = 100.0

#: At most this many near pairs are listed in checks.near_pairs (the closest ones).
NEAR_PAIRS_SHOWN = 10

#: Printed bounds keep this many significant digits, rounded toward safety (lower bounds
#: down, upper bounds up: `certificate.format_bound`); three match the old ".3g" output.
BOUND_DIGITS = 3

#: The tolerance suggested to include the near pairs is their largest |ζ| times this,
#: rounded up: a margin so that rounding in the user's file cannot leave one just outside.
NEAR_PAIR_SUGGEST_FACTOR = 1.5

#: Decision margin (docs/stability.md): a quantity within this factor of the threshold it
#: is compared with, on either side, is *undecided by that test* and goes to a more
#: accurate step (a polished self-stress) or to ``inconclusive`` with the reason.  The
#: quantities of the stability harness (docs/stability.md, 287 certifications of perturbed
#: scenes) stay ≥ 9e4 times away from their thresholds (|max eig H_V|/tol ≥ 6.7e8), while
#: last-digit changes move a quantity by far less than a factor 10: inside the band the side
#: of the threshold is the rounding's, not the packing's.
DECISION_BAND = 10.0

#: With several self-stresses and no blocking one, at most this many candidate flexes
#: (`sdp.flex_directions`, best screened first) get LP (18) and a motion check before the
#: answer is ``inconclusive``: each try costs one LP (18) and up to a few motion checks
#: (~0.1 s on the periodic 6×6 lattice), and the periodic lattices needed 1–2 (docs/lp_sdp.md).
SDP_FLEX_MAX_TRIES = 8

# ──── Witness motions ─────────────────────────────────────────────────────────

#: Witness motions are tried as computed (None), then rounded to these many significant
#: digits (see `witness.find_witness`): 8 removes rounding noise; 3 also removes small admixtures of
#: other modes from eigenvectors of a degenerate H_V (e.g. lattices).
WITNESS_ROUND_DIGITS = (None, 8, 3)

#: Path parameters at which a witness is checked, relative to a motion normalised so that
#: max(|Q̇|, √|Q̈|) is one particle size (translations) or one radian, and then multiplied by
#: the relative margin of the expansion (9) (`witness.expansion_window`: the leading term
#: of each contact over the scale it cancels from).  Measured on the mobile ellipses of
#: tests/test_witness.py: unscaled, the openings fell below half the prediction at 1/5 of
#: the largest time; scaled, observed and predicted ratios agree within 2 %.
WITNESS_TIMES = (1e-2, 3e-3, 1e-3, 3e-4)

#: A contact counts as opened at time t when ζ(t) exceeds this (ζ is ~1e-16 accurate).
WITNESS_OPEN_TOL = 1e-14

#: A candidate motion opens contact c in the expansion (9) when (Aᵀq̇)_c exceeds this
#: times max|A|·max|q̇|, or is zero within that and the second-order term exceeds this
#: times its largest value: rounding of a sum of O(N) terms is ~1e-13 relative, and the
#: motion check with the exact ζ decides in the end (same argument as HV_EIG_RTOL).
WITNESS_EXPANSION_RTOL = 1e-9

#: Along the path no displacement exceeds this fraction of ζ₀ of the nearest
#: non-contact (when ζ₀ < 1/WITNESS_GAP_FRACTION): "small t" must stay below the gaps.
WITNESS_GAP_FRACTION = 0.1

#: A motion whose checked openings do not scale like the expansion predicts (Δζ ∝ t at
#: first order, ∝ t² at second) is outside the range of the expansion: the ratio of the
#: opening at the two largest times must match the predicted ratio within this factor.
#: Measured within 1.02 on the scaled times of every passing witness of the tests.
WITNESS_SCALING_FACTOR = 1.5

#: When the openings do not scale as predicted, the check times move down by a decade,
#: at most this many times (the asymptotic range may start lower than the estimate).
WITNESS_WINDOW_SHIFTS = 3

#: A witness must move a particle measurably at the smallest checked time: by at least
#: this fraction of a particle size (translations) or this many radians, and by at least
#: WITNESS_MIN_ULPS units in the last place of the largest coordinate.  A motion that
#: does not move (t ~ 1e-302 when an unlisted contact has ζ₀ = 0) opens nothing.  The
#: opening it must show is ≳ the displacement (|∇ζ| ~ 1 per particle size), checked
#: against WITNESS_OPEN_TOL = 1e-14: 1e-13 leaves a decade.  Genuine witnesses can be small:
#: Fig. 5 with its ellipse shrunk by 1e-7 (gaps ~2e-7) is checked at displacements ~3e-12.
WITNESS_MIN_DISPLACEMENT = 1e-13

#: ... and 100 ulps of the largest coordinate: a displacement of a few ulps is rounding of
#: the coordinates, not motion (the moved coordinates must differ by far more than their
#: own rounding error).
WITNESS_MIN_ULPS = 100.0

# ──── Proofs ──────────────────────────────────────────────────────────────────

# Geometric grid of stiffnesses tried by choose_k, as multiples of the reference
# stiffness k_ref = max|H(f)| / max|A A^T| (scale-free): 10^0 ... 10^8 brackets the
# paper's k = 10^6 (Sec. VIII.B, where k_ref ~ 1) by two decades on each side.
DEFAULT_K_GRID = tuple(10.0**e for e in range(0, 9))

# The paper's stiffness (Sec. VIII.B), tried first by prove_jammed, times k_ref.
PAPER_K = 1e6

# Safety factor on Rump's shift c over the a-priori error bound (diagonal of A, our
# AMD row counts).  Soundness never depends on it (sigma is checked a posteriori);
# it only trades proofs of tiny margins (c small) against a retry when CHOLMOD's
# supernodal padding makes the actual row counts larger.  1.25 measured: one retry
# was never needed on the benchmark matrices; 2.0 lost a factor 2 in the smallest
# provable lambda_min.
RUMP_SHIFT_FACTOR = 1.25

# Relative margin of the retry shift over the a-posteriori error of the first try.
RUMP_RETRY_MARGIN = 2.0**-10

# Rump's margin search tries the shift c = RUMP_ESTIMATE_FACTOR x (a float estimate of
# lambda_min) first, and bisects only when that fails.  The estimates certify passes are
# within ~1e-5 relative of lambda_min (ARPACK shift-invert and LAPACK to rounding, the
# bundle's eigensolves to 1e-10, -lambda_max(H_V) above lambda_min(H_k) by O(1/k), 1e-5
# at 10^6 k_ref), so 0.1% below clears them: one factorisation, and the certified margin
# keeps three digits (Fig. 5: >= 3.52; 0.97 printed 3.42).
RUMP_ESTIMATE_FACTOR = 0.999

# Default relative tolerance of the bisection on shifts (certified_lower_bound): the
# bound is within ~0.1% of the best one the method can certify; tighter costs more
# factorisations for no practical gain.
BISECTION_RTOL = 1e-3

#: A spheroid basis column from the DOF model must match the interval rotation column
#: to this absolute tolerance (both are unit vectors computed from the same quaternion;
#: a mismatch means the DOF model changed and the enclosure would describe other bases).
BASIS_MATCH_TOL = 1e-12

#: Default cap on factorisations in the bisection on shifts (certified_lower_bound):
#: 30 halvings leave 2^-30 of the bracket, far below BISECTION_RTOL.
BISECTION_MAX_ITER = 30

#: The bisection switches from geometric to arithmetic midpoints once hi/lo is below
#: this ratio: geometric steps find the binade of lambda_min in ~log2(52) trials even
#: when it is 1e-15 of the diagonal, arithmetic steps then refine the mantissa.
BISECTION_GEOMETRIC_RATIO = 4.0

#: Relative floor of the geometric search when the lower end is 0: 2^-52 of the upper
#: end, below which no shift is distinguishable from 0 in the diagonal.
BISECTION_GEOMETRIC_FLOOR = 2.0**-52

#: Bisection iterations per k inside choose_k: 2^-12 of the bracket is enough to rank
#: the k's (the chosen k is re-certified with BISECTION_MAX_ITER).
CHOOSE_K_MAX_ITER = 12

#: Largest |θ| (radians) that the rigorous cos/sin accepts: the Cody–Waite reduction by
#: fdlibm's 33-bit splits of π/2 is exact for |k| < 2^20, i.e. |θ| < 2^20·π/2 ≈ 1.6e6.
IV_COS_SIN_MAX_ARG = 1e6

#: Interval Newton on F'(λ) = 0 tries the boxes λ₀ ± δ with δ = IV_NEWTON_RADIUS0 ·
#: IV_NEWTON_RADIUS_GROWTH^t, t < IV_NEWTON_TRIES (capped at half the distance to 0 or
#: 1): 1e-10 is far above the float λ₀'s error (~1e-15 after the safeguarded Newton,
#: more for needles) yet keeps F'' tight over the box; the tries reach δ = 1e-1.
IV_NEWTON_RADIUS0 = 1e-10

IV_NEWTON_RADIUS_GROWTH = 1000.0

IV_NEWTON_TRIES = 4

# ──── Sparse solves ───────────────────────────────────────────────────────────

#: A solve by the unpivoted LDLᵀ (jamcert.rigidity.ldl) is accepted at this normwise
#: backward error after refinement; SuperLU with partial pivoting reaches ~1e-16 on the
#: snap's KKT matrices (measured: 1.7e-12 relative residual, i.e. backward error ≲ 1e-15).
LDL_BACKWARD_RTOL = 1e-14

#: Iterative-refinement steps on the LDLᵀ answer (measured: 3 bring the KKT matrix of
#: 1000 MD spheres from a residual of 1.3e-3 to 4e-12).
LDL_REFINE_STEPS = 6

#: Static regularisation of the second LDLᵀ attempt, relative to ‖K‖∞: K + δ S with
#: S = sign(diag K) (+1 on a zero diagonal, e.g. the size row of the snap's KKT matrix,
#: where the unpivoted factorisation meets a zero pivot).  Refinement against K itself
#: converges at the rate ~δ‖K⁻¹‖: measured on the KKT matrices of 100 MD ellipsoids and
#: spheres, 1e-12 gives a backward error ≤ 1e-15 in 2–4 steps; a stall means
#: cond(K) ≳ 1/δ.
LDL_REGULARISATION = 1e-12

#: Unknowns above which a solve that neither LDLᵀ attempt reaches is declared
#: numerically singular instead of handed to SuperLU: COLAMD + partial pivoting fills
#: the snap's KKT matrices in almost densely (5,888 unknowns of 1000 MD spheres:
#: 1.0e7 nonzeros in L + U, 4.8 s CPU per factorisation; UMFPACK 2.4 s) and on those
#: matrices returned |x| ~ 1e10–1e45, a singular system's answer; the failed Newton
#: polishes spent 67 % of a 310 s snap there.
LDL_PIVOTED_MAX_N = 3000

# ──── Snap ────────────────────────────────────────────────────────────────────

#: Converged when every contact has |ζ| ≤ tol and ‖A f‖ ≤ tol · ‖|A| |f|‖.
SNAP_TOL = 1e-13

#: When the optimality system stalls with every |ζ| below this, the geometry is at
#: the (degenerate) jamming point up to POLISH_ZETA and Gauss–Newton on ζ = 0 alone
#: closes the last gaps; the reported multipliers are then the least-squares stress.
POLISH_ZETA = 1e-9

#: Largest step, relative to the smallest semiaxis (translations) or in radians
#: (rotations) and log-size: longer Newton steps are shortened to this (damped
#: Newton), at most MAX_DAMPED times in a round — snapping is a small correction,
#: never a rearrangement.
SNAP_MAX_STEP = 0.05

#: Pairs with ζ below SQP_NEAR (or 10 × the trust radius) enter each QP as constraints
#: ζ_p + ∇ζ_pᵀ δQ + c_p δt ≥ 0; the trust radius starts at SQP_DELTA0 and never exceeds
#: SNAP_MAX_STEP (same units as SNAP_MAX_STEP).  The number of QPs is bounded by
#: ``snap.SQP_MAX_ITER`` (``sqp_max_iter``).
SQP_NEAR = 1e-2

#: The SQP hands over to the Newton polish once its active set (duals above
#: SQP_ACTIVE × the largest) has not changed for two accepted steps and the last step
#: was below SQP_POLISH_STEP (units of SNAP_MAX_STEP).
SQP_ACTIVE = 1e-6

#: Trust radius below which the SQP gives up (no step of that size increases t).
SQP_MIN_DELTA = 1e-13

#: The SQP is at its end point when a QP predicts a gain in t below SQP_T_TOL (rounding
#: of ζ) or a step below SQP_DONE_STEP; it then polishes, at most SQP_MAX_POLISH times.
SQP_T_TOL = 1e-14

SQP_DONE_STEP = 1e-9

#: Newton iterations without a gain of SNAP_STALL_RATIO in max(max |ζ|, residual) after
#: which the equations count as inconsistent (or, with POLISH_ZETA, degenerate):
#: quadratic convergence gains far more than a factor 2 in 4 steps.
SNAP_STALL_ITER = 4
SNAP_STALL_RATIO = 0.5

#: Active-set rounds (contacts dropped for negative multipliers / added for overlaps)
#: before the snap gives up: each round changes the list of a nearly jammed packing
#: only by its few spurious or missing contacts.
SNAP_MAX_ROUNDS = 4

#: Damped Newton steps (longer than SNAP_MAX_STEP) allowed per round: more means the
#: start is not a small correction away from a jamming point.
SNAP_MAX_DAMPED = 10

#: Initial SQP trust radius (same units as SNAP_MAX_STEP): a fifth of the largest step.
SQP_DELTA0 = 1e-2

#: Largest SQP step (same units as SNAP_MAX_STEP) after which a stable active set goes
#: to the Newton polish: steps that small mean the end point is near, where Newton
#: converges quadratically (a failed polish only costs one try).
SQP_POLISH_STEP = 1e-4

#: Newton polishes tried at the SQP's end point before it gives up.
SQP_MAX_POLISH = 5

#: Augmented-Lagrangian weight k of the QP model, relative to max |H(f)| / max |J_w J_wᵀ|;
#: large enough that μ (the proximal term keeping the model concave) stays small.
SQP_PENALTY = 1e5

#: Trust-region ratios of actual to predicted gain in t: below SQP_GOOD_RATIO the
#: second-order correction is tried and the radius does not grow; below
#: SQP_ACCEPT_RATIO the step is rejected (the usual 3/4 and 1/10 of trust-region methods).
SQP_GOOD_RATIO = 0.75
SQP_ACCEPT_RATIO = 0.1

#: A step counts as limited by the trust radius (which then doubles) when it is at
#: least this fraction of it (an interior-point QP ends within its tolerance of the
#: box, not on it).
SQP_AT_BOUNDARY = 0.99

#: Pairs with ζ below SQP_NEAR_RADII × the trust radius also enter the QP: a step of
#: the radius changes ζ by about twice the radius, so ten keeps a margin.
SQP_NEAR_RADII = 10.0

#: Size restorations per SQP trial: the closed form for two growing particles is exact,
#: pairs with a frozen partner take Newton steps (quadratic: 8 are many).
SQP_RESTORE_ITER = 8

#: Extra shrink (log-size) after a restoration, to land on the feasible side of the
#: rounding of ζ (a few ulps of 1).
SQP_RESTORE_MARGIN = 4e-16

#: The LP chain (jamcert.snap.lp_chain) accepts input overlaps down to ζ = −LP_MAX_OVERLAP:
#: packings of other tools store centres that are not exactly at their final diameters
#: (the packing-generation file of tests/data overlaps by ζ ≈ −1e-6 when its box is read
#: to the 7 digits of packing.nfo); deeper overlaps are not a nearly jammed packing.
LP_MAX_OVERLAP = 1e-5

#: Contacts are proposed only among pairs with ζ below this: the near-contact gaps of a
#: packing at reduced pressure p are ~1/p, and a snap is for p ≳ 10³.
LP_PROPOSE_MAX_ZETA = 1e-2

#: ζ below this counts as touching when the gap distribution is searched for its break
#: (ratios of values at the rounding level of ζ, ~1e-15, mean nothing).
LP_TOUCH_FLOOR = 1e-12

#: Smallest ratio ζ_{k+1}/ζ_k that counts as the break between the near-contact cluster
#: and the rest.  Measured on the packing-generation file: 5.0 at the break (7.5e-7 →
#: 3.8e-6), below 3.2 everywhere beyond the fewest contacts of a rigid backbone.
LP_BREAK_MIN_RATIO = 2.0

#: Initial trust radius ℓ of the LP chain: this many times the largest proposed ζ (the
#: moves to the jamming point are of the order of the gaps), at most SNAP_MAX_STEP.
LP_DELTA0_FACTOR = 10.0

#: Pairs with ζ below LP_NEAR_RADII × ℓ are linearised in each LP (a step of ℓ moves
#: each particle by ℓ smallest semiaxes, which changes ζ by at most about 2ℓ per particle,
#: 4ℓ per pair), besides the proposed contacts; a pair left out that closes anyway is
#: caught by the exact-ζ restoration.  10 made the LPs of the packing-generation climb
#: 2,700 rows instead of ~1,900.
LP_NEAR_RADII = 4.0

#: Cost, in δt per unit ℓ, of moving every DOF of the LP chain by ℓ (an L1 term): it
#: stops moves along floppy modes that gain nothing, and is far below the LP's gains
#: during a climb (≥ 1e-3 ℓ measured on the packing-generation file).
LP_MOVE_PENALTY = 1e-6

#: A pair is active (goes to the Newton polish) when its LP multiplier exceeds
#: LP_ACTIVE × the largest: simplex multipliers of inactive rows are exactly 0, those of
#: weak contacts ~1e-3 of the mean.
LP_ACTIVE = 1e-9

#: The same for the multipliers of an interior point without crossover (Clarabel, the LP
#: chain of disks): there inactive rows carry up to ~5e-8 of the largest and active ones
#: ≥ 3e-4 (1000 MD disks, two LPs: this split matches HiGHS's vertex exactly; 10⁴ disks:
#: 6-11 of ~18,900 rows differ, degenerate rows that the centre of the optimal face mixes).
LP_ACTIVE_IPM = 1e-6

#: A growing LP step is accepted when its gain after the size restoration is at least
#: this fraction of the LP's δt (the usual 1/10 of trust-region methods).
LP_ACCEPT_RATIO = 0.1

#: The chain polishes (Newton on the active pairs) once the LP predicts a gain below this
#: in log-size and the active set is that of the previous LP.
LP_DONE_DT = 1e-9

#: ... and the LP's δt is at most LP_DONE_SLOPE × ℓ: near a jamming point the LP gains
#: O(gaps) whatever ℓ, while along a growth flex δt ∝ ℓ (3e-3 ℓ measured on the
#: packing-generation file, where polishing at δt ≤ 1e-9 during the ramp of ℓ cost 52 s
#: of failing Newton steps).
LP_DONE_SLOPE = 1e-4

#: The chain also tries the polish after LP_REPOLISH_LPS LPs in a row that each predict
#: a gain below this (a creep): 40 MD ellipses with a spurious listed contact crept by
#: 2e-8 per LP for 140 LPs, the curvature taking back what the linear model promised.
LP_CREEP_DT = 1e-7

#: ... or a gain below this fraction of ℓ: 1000 MD ellipses (α = 1.5, p = 1e4) crept by
#: 1.2–1.7e-7 per LP at ℓ = 3.9e-4 (3.8e-4 ℓ) for 10+ LPs, never below LP_CREEP_DT; a
#: climb along a first-order flex gains ∝ ℓ with a larger slope (3e-3 ℓ measured on the
#: packing-generation file), a creep from curvature ∝ ℓ².
LP_CREEP_SLOPE = 1e-3

#: LPs between two polish attempts after a failed one (each costs a few KKT
#: factorisations), and LPs of a creep before one.
LP_REPOLISH_LPS = 4

#: ℓ grows by LP_FAST_GROWTH (instead of 2) after a step at the boundary whose gain kept
#: LP_LINEAR_RATIO of the LP's prediction: the model is linear at that scale, and ℓ starts
#: at the gaps (1e-10) while the moves to a jamming point may be 1e-2.
LP_FAST_GROWTH = 8.0
LP_LINEAR_RATIO = 0.9

#: Trust radius below which the LP chain gives up.
LP_MIN_DELTA = 1e-13

#: After this many accepted LPs in a row at the largest trust radius (SNAP_MAX_STEP) with
#: the loaded particles moving by at least half of it, the chain stops: the state is not
#: near a jamming point.  Measured on the packing-generation file: 30+ such LPs in a row,
#: each gaining 2e-6–1.8e-5 in log-size with no slowing (docs/snap.md).
LP_CLIMB_LPS = 10

#: A slow climb: this many LPs in a row in a creep (LP_CREEP_DT / LP_CREEP_SLOPE) whose
#: gains do not decay over the last LP_SLOW_CLIMB_LPS of them (the last third's mean ≥
#: half the first third's) while at least two polishes tried in the creep failed, and the
#: chain stops: the state densifies along a soft collective mode, far from a jamming
#: point.  Measured on 1000 MD ellipses (α = 1.5, p = 1e4; seed 1): 1.2–1.7e-7 per LP at
#: ℓ = 3.9e-4 from LP 13 to LP 100+, every Newton polish asking for steps of 0.7–1.1
#: particle sizes; the same seed's trajectory on another CPU crept from 1e-6 down to a
#: plateau of 2.7–4.3e-8 per LP at ℓ = 2e-4 from LP 17 to LP 150, which a test over the
#: whole creep (the first third still held the early gains) never stopped.
LP_SLOW_CLIMB_LPS = 24

# ──── Generator ───────────────────────────────────────────────────────────────

#: Relative gap (in units of the pair's bounding radius) below which the conservative
#: advancement declares contact.  Positions are ~1e-16 relative to a box of ~10-100
#: diameters, so 1e-12 leaves three to four digits of headroom at p = 1e9 (gaps ~1e-9).
MD_CONTACT_TOL = 1e-12

#: The exact rate ḟ of the projection gap (second-order conservative step) is lowered by
#: this fraction of the pair's speed bound: λ converges to ~2 ulp, so the computed ḟ is
#: off by ~1e-15 of it; 1e-9 covers that with room and shortens no step measurably.
MD_RATE_MARGIN = 1e-9

#: The small-box neighbour search tries, per particle, the periodic images whose
#: fractional offset is within this relative margin beyond the neighbourhoods' reach, so
#: that rounding of the offset never drops an image that the distance test would keep.
MD_IMAGE_REACH_SLACK = 1e-9

#: A gap in the sorted collision counts separates contacts from other pairs only when
#: the counts on its two sides differ by at least this factor.  Contact counts are
#: broad (∝ force, and forces are roughly exponentially distributed), so neighbouring
#: counts among contacts differ by far less; non-contact pairs at reduced pressure p
#: collide ~p times less often.
COUNT_GAP_RATIO = 8.0

#: The MD forces are compared with a dense SVD of A (``stats["correlation"]``,
#: ``"sigma_min"``) only up to this many contacts (the dense SVD then takes seconds).
MD_DENSE_SVD_MAX = 4000

#: ``MDEngine.min_zeta`` checks the pairs whose bounding spheres come within this
#: fraction of their radii sum; overlapping pairs have intersecting bounding spheres
#: (margin 0), so this is only a margin for rounding.
MD_OVERLAP_CHECK_MARGIN = 0.05

#: ``equation_of_state`` predicts C = d (1 − rattlers/N) only when all semiaxes agree to
#: this relative tolerance (spheres); the prediction is compared with the fit, never
#: used for a verdict, so it need not be as strict as SHAPE_RTOL.
EOS_SPHERE_RTOL = 1e-12

#: ``equation_of_state`` only shrinks particles: φ_J (1 − ε) may exceed the state's φ
#: by this relative slack, for the rounding of φ (volumes over a determinant, ~1e-15).
EOS_PHI_SLACK = 1e-12

#: Densest packing fractions known (proved) for congruent disks, π/√12 (Thue; L. Fejes
#: Tóth 1940), and spheres, π/√18 (Kepler's conjecture, Hales, Ann. Math. 162, 1065
#: (2005)).  A ``generate --density`` target at or above them can never be reached.
#: Ellipses, ellipsoids and mixtures have no proved bound (ellipsoids beat 0.7405:
#: Donev et al., PRL 92, 255506 (2004)): above these values they only get a warning.
DENSEST_DISK_FRACTION = 0.9068996821171089
DENSEST_SPHERE_FRACTION = 0.7404804896930611

#: Below this reduced pressure of the fixed-density measurement run the collision counts
#: do not define a contact network: non-contact neighbours still collide.  Measured on 30
#: binary disks with 500 N collisions (two seeds each): p ≈ 1e3 gave 66–67 "contacts"
#: (Z̄ = 4.4–4.5, not isostatic), p ≈ 1e2 77 (Z̄ = 5.1), p ≈ 3 683 (a gas); p ≈ 1e4 gave
#: the isostatic 60 (Z̄ = 4.00) in both.  Such states get their pressure and φ only.
MD_CONTACT_NETWORK_MIN_PRESSURE = 5e3

# ──── Pictures ────────────────────────────────────────────────────────────────

#: Motion components below this fraction of the largest one are not drawn.
PLOT_MOTION_RTOL = 1e-9

# ──── Pre-stress bundle (several self-stresses without a floppy basis) ───────────

#: Bottom eigenvectors of H_k(w) computed per iterate of `opt.bundle.maximise_min_eig`,
#: each a cut of the model: near the optimum λ_min is multiple (lattices: many floppy
#: modes at the same curvature) and one supergradient per iterate zig-zags.
BUNDLE_N_EIGS = 8

#: Iterations of the bundle method before it gives up (``max_iter``).
BUNDLE_MAX_ITER = 200

#: The method stops when the model predicts an increase of φ below this fraction of |φ|
#: (plus the caller's zero tolerance): the verdict needs the sign of φ with margin, and
#: the rigorous proof a margin of the order of φ itself, not φ to many digits.
BUNDLE_GAP_RTOL = 1e-2

#: A step is "serious" (the stability centre moves) when φ rises by at least this fraction
#: of the model's predicted increase (the usual descent parameter of proximal bundle
#: methods, 0.1).
BUNDLE_DESCENT_FRACTION = 0.1

#: The first step moves the stress by about this fraction of its norm (the proximal weight
#: ρ = ‖supergradient‖ / (fraction · ‖w‖)); ρ then halves after serious steps and doubles
#: after null steps.
BUNDLE_STEP_FRACTION = 0.1

#: The master QP keeps at most this many cuts (those with a zero multiplier are dropped
#: beyond): its dense rows cost n_ss each, so memory and time stay bounded.
BUNDLE_MAX_CUTS = 400

#: The eigensolve of H_k(w) shifts to −(1 + this)·(Gershgorin bound on λ_max(H)), strictly
#: below the spectrum: the LDLᵀ of H_k − σI then has positive pivots, and 10 % keeps the
#: nearest eigenvalue clear of σ whatever rounding does to the bound.
BUNDLE_SHIFT_MARGIN = 0.1

#: Each eigensolve shifts this fraction of |λ_min| of the previous iterate below it (the
#: LDLᵀ inertia checks that the shift is under the spectrum): the bottom eigenvalues are
#: then well separated in (H_k − σI)⁻¹.  Measured on the 40×40 lattice at its optimum
#: (eight eigenvalues within 0.2 %): 222/332/462 solves at 1/3/5 %, ~7000 far below;
#: 3 % leaves room for the next iterate's λ_min to drop without a second factorisation.
BUNDLE_SHIFT_GAP = 0.03

#: ARPACK's Lanczos basis is this many times the number of eigenpairs (scipy's default is
#: 2k + 1): on the clustered bottom of H_k, 5k needed 3× fewer solves (40×40 lattice).
BUNDLE_NCV_FACTOR = 5

#: ARPACK's relative accuracy on the eigenvalues (default: machine precision).  A cut is
#: valid for any vector, and the verdict is re-checked by an LDLᵀ inertia; 1e-10 halved the
#: solves against full precision on the 40×40 lattice.
BUNDLE_EIG_RTOL = 1e-10

#: Symmetric matrices up to this side get their eigenpairs from LAPACK's dense eigh (faster
#: than a factorisation plus ARPACK there, and exact-rank-safe); larger ones by shift-invert.
DENSE_EIG_MAX_N = 400

#: The master QP starts with the stress rows of the BUNDLE_STRESS_ROWS·n_ss smallest forces
#: and adds violated ones (constraint generation): with all M dense rows Clarabel took
#: 0.7 s per master on the 40×40 lattice (M = 2964, n_ss = 76), most of the run.
BUNDLE_STRESS_ROWS = 4

#: Stress rows of S equal to within BUNDLE_ROW_DUP_RTOL·max|S| are one constraint of the
#: master: a lattice's line stresses make every contact of a line the same row (the 40×40
#: ring: 2964 rows, 76 distinct; ~700 of them binding at f_min made each master a
#: 985-row QP, 0.5–0.7 s).  Near-duplicates differ by far less than BUNDLE_ROW_RTOL, and
#: every row is still checked on the master's answer (76 at 1e-8 and 1e-10, 84 at 1e-12).
BUNDLE_ROW_DUP_RTOL = 1e-10

#: A stress row outside the master counts as violated when (S w − f_min)_i is below
#: −BUNDLE_ROW_RTOL·max slack: Clarabel's own feasibility accuracy (1e-8) plus a decade.
BUNDLE_ROW_RTOL = 1e-7

#: The smallest force the bundle method allows (mean force 1), so that its answer is a
#: strict self-stress beyond the margins band of STRESS_SIGN_RTOL (min f / max f ≥ 1e-5 for
#: max f ≤ 10, against 10 × 1e-8); it costs at most this fraction of the optimum (concavity).
#: Lowered to half the LP (13) ε* when that is smaller.
BUNDLE_F_MIN = 1e-4

#: With several self-stresses, the pre-stress SDP on the dense floppy basis is used up to
#: this many floppy modes (its direct Clarabel regime, SDP_DIRECT_MAX_N, where it costs
#: ≤ 0.2 s and gives t* exactly); beyond, the bundle method on H_k (`opt.bundle`), which
#: needs no dense basis (and the sparse route then skips the dense SVD).  Measured in one
#: run (benchmarks/bench_prestress.py, docs/scale.md "Several self-stresses"): the bundle
#: was faster from 46 floppy modes on — SDP/bundle 1.28/0.03 s (periodic 6×6, n = 46),
#: 0.20/0.09 s (10×10, 64), 1.85/0.21 s (14×14, 144), 16/0.25 s (20×20, 324).
PRESTRESS_SDP_MAX_FLOPPY = 40

#: Block inverse iteration (`rigidity.spectral.block_shift_invert`, the sparse null space
#: of AᵀA once it has more than a handful of zero eigenvalues) stops when every wanted Ritz
#: pair has ‖Mx − θx‖ ≤ this × ‖M‖₁: a residual r puts the Ritz value within ~r² of a zero
#: eigenvalue, far below SPARSE_EIG_FLOOR = 1e-14, and 1e-10 is well above rounding (1e-16).
BLOCK_EIG_RTOL = 1e-10

#: ... or after this many block steps (each p sparse triangular solves and a QR of N × p).
BLOCK_EIG_MAX_ITER = 60

# ──── Exports and second opinions (jamcert.export, docs/exports.md) ──────────

#: An export lays a certificate's contacts on a packing; a contact open by more than this
#: (|ζ|) there means the certificate is of another packing (typically the snapped one of
#: ``certify --snap``).  Canonical scenes have |ζ| ~ 1e-15, and a snap leaves ~1e-13.
EXPORT_CONTACT_MISMATCH = 1e-6

#: ... or by more than this many times the largest |ζ| the certificate itself saw
#: (``checks.contact_zeta_max``), for packings certified with a large ``contact_tol``.
EXPORT_MISMATCH_FACTOR = 10.0
