"""Speed against accuracy, four stages (issue 15, item 1; docs/speed_vs_accuracy.md).

The competing methods of each stage run on the same packings in one run, and each answer's
accuracy is recomputed here, never taken from the method:

1. **Self-stress and null spaces** (Sec. V.C, LP (13)): the dense SVD
   (`jamcert.rigidity.spectral.null_spaces`), shift-invert on AᵀA
   (`sparse_self_stresses(A)`) and on AAᵀ (`sparse_self_stresses(Aᵀ)`: floppy modes, the
   stresses by rank-nullity); each basis route then LP (13) on its basis (``f = S w``,
   Clarabel); LP (13) in the A form through cvxpy with every installed backend among
   Clarabel, HiGHS, OSQP, SCS (`jamcert.opt.lp.strict_self_stress`, which re-checks), and
   through the direct HiGHS call of the solver layer (`jamcert.opt.solve.solve_box_lp`,
   ``A f ≥ 0, −A f ≥ 0`` and a box ‖f‖∞ ≤ M that a strict stress of mean 1 never touches).
   Accuracy: ‖A f‖/(‖A‖₂‖f‖) on the original A (‖A S‖₂/‖A‖₂ for a basis), min f / max f,
   and the support {f > 1e-6 max f} against the dense-SVD route's.
2. **Proofs** (Sec. VI.B): on H_k = k A Aᵀ − H(f) (k = PAPER_K·k_ref, the enclosure of
   `jamcert.verify` with the geometry radii when they can be enclosed) of every packing the
   certifier calls jammed: float λ_min (dense eigvalsh), float Cholesky (LAPACK), sparse
   LDLᵀ inertia (qdldl), and the certified lower bound on λ_min by Rump's test and by
   interval Cholesky, dense and sparse (`certified_lower_bound`).  Accuracy: certified
   bound / float λ_min (1 is the best a proof can do).
3. **Geometry** (Eqs. 25-27): the PW λ* by the safeguarded Newton of `jamcert.geometry.pw`
   against bisection on F'(λ) (written here, numba), on random ellipse and ellipsoid pairs
   with aspect ratios 1 … 10 and ζ from 1e-12 (near touching) to 1; ζ, λ, ∂ζ and ∂²ζ
   against mpmath at 50 digits (λ* by mpmath's root finder; the derivatives of
   ζ(x) = F(λ*(x), x) − 1 by the envelope theorem, ∇ζ = F_x and
   ∇²ζ = F_xx − F_xλ F_λx / F_λλ, from central differences of F at 50 digits).
4. **Second order** (Sec. V.B, VI.A–B), on every jammed packing with floppy modes and on
   10 × 10 … 30 × 30 rectangular lattices, for the LP (13) stress: −λ_max(H_V) with V from
   the dense SVD; the eigenvalues of H_k = k A Aᵀ − H(f) nearest the shift of `hk_test` by
   ARPACK shift-invert (qdldl), the smallest by unpreconditioned LOBPCG, and the LDLᵀ
   counts below 0 and below DECISION_BAND·tol; with several self-stresses the pre-stress
   SDP (`jamcert.opt.sdp`, direct and cutting plane) against the bundle
   (`jamcert.opt.bundle.maximise_min_eig`).  Accuracy: against dense eigh of the same
   matrix (for the SDP and the bundle: of H_V(f), H_k(f) assembled anew from the returned
   f), eigenpair residuals, and the verdict by the margins rule.

Packings: scenes fig5, ellipse_among_four, sphere_among_four, ellipsoid_among_six, the
6 × 6 rectangular lattice, and MD packings (`jamcert.md.generate_packing`, snapped to
contact) of disks and ellipses at N = 100 and 1000, spheres at N = 100 and 1000 and
ellipsoids at N = 100, cached in ``~/.cache/jamcert-bench/sva`` (``--cache``).
``--quick``: the scenes only and fewer geometry pairs.  Usage: ``PYTHONPATH=src python3
benchmarks/speed_vs_accuracy.py [--quick]``; prints markdown tables and writes
``docs/img/sva_{stress,proofs,second_order,geometry}.png``
(with ``--quick``: ``benchmarks/out/``).
Times are ``time.process_time`` (CPU seconds of this process, shared cores).
"""

from __future__ import annotations

import argparse
import os
import time
import warnings

import numba as nb
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from stability_common import IMG, markdown_table, pyplot, save_figure, timed  # noqa: E402  (this folder is on sys.path)

from jamcert import certify, scenes
from jamcert.errors import EnclosureError
from jamcert.geometry.pw import f_lambda_derivatives, inv_sym, matvec, pw_derivatives, pw_lambda
from jamcert.opt import lp
from jamcert.opt.solve import solve_box_lp
from jamcert.pipeline.margins import sign_class
from jamcert.rigidity.spectral import (
    ldl_inertia,
    ldl_inverse_operator,
    null_spaces,
    projected_stress,
    sigma_max_estimate,
    sparse_self_stresses,
    sparse_zero_floor,
)
from jamcert.tolerances import (
    BUNDLE_F_MIN,
    DECISION_BAND,
    HK_SHIFT_RTOL,
    HV_EIG_RTOL,
)
from jamcert.verify import certified_lower_bound
from jamcert.verify.geometry_enclosure import derivative_radii
from jamcert.verify.matrix_enclosure import PAPER_K, enclose_stiffness_hessian, reference_stiffness

CACHE = os.path.expanduser("~/.cache/jamcert-bench/sva")
SUPPORT_RTOL = 1e-6  # f_c > SUPPORT_RTOL·max f counts as carrying force
MD_SET = (("disks", 100, 1e6, 1), ("ellipses", 100, 1e6, 1), ("spheres", 100, 1e6, 1),
          ("ellipsoids", 100, 1e4, 1), ("disks", 1000, 1e6, 1), ("ellipses", 1000, 1e4, 1),
          ("spheres", 1000, 1e6, 3))  # (shape, N, p, seed): seed 3 is bench_snap's cached spheres
#: --heavy adds these: 1000 MD ellipsoids (p = 1e4, bench_snap's cached packing; stage 1
#: only, on the MD list) and 10⁴ MD binary disks (p = 1.2e9, snapped by the LP chain in 40 LPs,
#: 334 CPU s, docs/snap.md; cached after the first run)
HEAVY_MD_SET = (("ellipsoids", 1000, 1e4, 1), ("disks", 10000, 1e9, 1))
#: packings whose snap is not tried and that are not certified: the snap of the 1000 MD
#: ellipsoids had not finished after 8 CPU min and certify's LP (14) on their MD list after
#: 3 CPU min (trial runs, stopped); stage 1 runs on the backbone of the MD list (`md_list_system`)
NO_SNAP = {("ellipsoids", 1000)}
NOT_SNAPPED = ", MD list, not snapped"
#: above this many contacts OSQP is not run on LP (13) in the A form (measured here: 12 s at
#: M = 281 and 68 s at M = 551, for answers that failed the re-check, "inaccurate")
OSQP_MAX_M = 300
#: above this many contacts SCS is not run on LP (13) (measured: > 8 CPU min on the 10⁴ MD
#: disks' list, M = 18,548, killed; 0.4 s at M = 5,536)
SCS_MAX_M = 10_000
#: HiGHS through cvxpy on LP (13) stops after this many wall seconds (its own time_limit;
#: the row then says what HiGHS reported): on one machine's list of the 1000 MD ellipsoids
#: (M = 5,533, no exact stress) it took 81 s, on another's it ran > 20 min and was killed
CVXPY_HIGHS_TIME_LIMIT = 300.0
#: dense interval Cholesky (O(N_f³) in interval arithmetic) only up to this N_f
DENSE_INTERVAL_MAX_NF = 700
#: stage 2's dense rows (eigvalsh, LAPACK Cholesky, dense Rump) only up to this N_f: the
#: issue's "dense methods up to N_f ≈ 5000" (a dense H_k of the 10⁴ MD disks, N_f = 19,012,
#: is 2.9 GB and an O(N_f³) eigvalsh)
DENSE_PROOF_MAX_NF = 5000


def _quiet(fn, *a, **kw):
    """(result, CPU seconds); a raised error is the result (a failing method is a measurement)."""
    out, t, exc = timed(fn, *a, catch=Exception, **kw)
    return (out if exc is None else exc), t


# ------------------------------------------------------------------ packings
def md_packing(shape, n, pressure, cache=CACHE, seed=1):
    """(label, packing): the MD packing (bench_snap's generator settings) snapped to contact,
    cached; when the snap refuses or fails (hypostatic ellipses creep, docs/snap.md) the MD
    packing with its contact list as generated (the refusal is cached too)."""
    from bench_snap import our_packing

    from jamcert.errors import SnapError
    from jamcert.io import read_packing, save_packing
    from jamcert.snap import snap_to_contact

    stem = os.path.join(cache, f"{shape}-n{n}-p{pressure:g}-s{seed}")
    label = f"MD {shape} p={pressure:g}"
    if (shape, n) in NO_SNAP:
        return label + NOT_SNAPPED, our_packing(cache, shape, n, pressure, seed)[0]
    if os.path.exists(stem + ".snapped.json"):
        return label + ", snapped", read_packing(stem + ".snapped.json").packing
    os.makedirs(cache, exist_ok=True)
    p = our_packing(cache, shape, n, pressure, seed)[0]
    if not os.path.exists(stem + ".nosnap"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                q = snap_to_contact(p).packing
                save_packing(q, stem + ".snapped.json")
                return label + ", snapped", q
            except SnapError as exc:  # NotNearJammingError included
                with open(stem + ".nosnap", "w") as fh:
                    fh.write(str(exc))
    return label + ", MD list (snap refused)", p


def packings(quick, cache=CACHE, heavy=False):
    """(name, N, packing) of the benchmark set (fixed: the issue's rules are tuned on it), and
    with ``heavy`` the packings of HEAVY_MD_SET."""
    out = [("fig5", 1, scenes.fig5(2.0)), ("ellipse_among_four", 1, scenes.ellipse_among_four(2.0)),
           ("sphere_among_four", 1, scenes.sphere_among_four()),
           ("ellipsoid_among_six", 1, scenes.ellipsoid_among_six()),
           ("rectangular_lattice 6x6", 36, scenes.rectangular_lattice(6, 6, alpha=2.0))]
    if not quick:
        for shape, n, pressure, seed in MD_SET + (HEAVY_MD_SET if heavy else ()):
            label, p = md_packing(shape, n, pressure, cache, seed)
            out.append((label, n, p))
    return out


#: the lattices stage 4 adds (nx = ny, frozen ring): several self-stresses, N_f = 192 … 2352;
#: 10 × 10 is the largest whose floppy count (64) the direct SDP takes (SDP_DENSE_MAX_FLOPPY)
SO_LATTICES = (10, 20, 30)


#: the periodic lattices stage 4 adds (`scenes.periodic_rectangular_lattice`, α = 1.5): nothing
#: frozen, nx + ny self-stresses, nx·ny + nx + ny − 2 floppy modes (46, 118, 438), not jammed
#: (t* < 0: the row slides open the flat contacts at second order)
SO_PERIODIC = (6, 10, 20)


def second_order_packings(quick):
    """(name, N, packing) that stage 4 adds to the set: frozen-ring and periodic rectangular
    lattices (not in --quick)."""
    if quick:
        return []
    return ([(f"rectangular_lattice {nx}x{nx}", (nx - 2) ** 2, scenes.rectangular_lattice(nx, nx, alpha=2.0))
             for nx in SO_LATTICES]
            + [(f"periodic_rectangular_lattice {nx}x{nx}", nx * nx,
                scenes.periodic_rectangular_lattice(nx, nx))
               for nx in SO_PERIODIC])


def md_list_system(p):
    """The RigidSystem of the backbone of an MD contact list, without certifying: rattlers
    removed recursively and lengths in the particle size, as certify does before its stages."""
    from jamcert.geometry.contacts import contact_network, remove_rattlers
    from jamcert.pipeline.stages import make_backbone
    from jamcert.rigidity.assembly import assemble

    unit = p.length_unit()
    q = p if unit == 1.0 else p.rescaled(1.0 / unit)
    net = contact_network(q, n_near=None)
    rattlers, keep = remove_rattlers(q.n, q.dim, net.i, net.j, q.frozen)
    bb = make_backbone(q, net, rattlers, keep)
    return assemble(bb.packing, bb.contacts, bb.dof)


def systems(plist):
    """(name, N, packing, certificate, system, CPU s) per packing (the backbone's A, blocks);
    the certificate is None for the uncertified MD lists (NOT_SNAPPED: `md_list_system`)."""
    rows = []
    for name, n, p in plist:
        if name.endswith(NOT_SNAPPED):
            system, t = _quiet(md_list_system, p)
            rows.append((name, n, p, None, system, t))
            continue
        c, t = _quiet(certify, p)
        rows.append((name, n, p, c, c.details["system"], t))
    return rows


# ------------------------------------------------------------------ stage 1
def rel_residual(A, f, norm_a):
    return float(np.linalg.norm(A @ f) / (norm_a * np.linalg.norm(f)))


def support(f):
    f = np.asarray(f, float)
    return set(np.flatnonzero(f > SUPPORT_RTOL * f.max()).tolist())


def lp13_direct_highs(A):
    """LP (13) in the A form by HiGHS called directly (`solve_box_lp`): f or None, status."""
    nf, m = A.shape
    A = sp.csr_matrix(A)
    # variables (f, ε): A f ≥ 0, −A f ≥ 0, f − ε ≥ 0, ±(eᵀf − M) ≥ 0; max ε
    e = sp.csr_matrix(np.ones((1, m)))
    G = sp.bmat([[A, None], [-A, None], [sp.identity(m), -np.ones((m, 1))],
                 [e, None], [-e, None]], format="csc")
    g = np.concatenate([np.zeros(2 * nf + m), [m, -m]])
    c = np.zeros(m + 1)
    c[-1] = -1.0
    lower = np.concatenate([np.full(m, -float(m)), [-float(m)]])
    upper = np.concatenate([np.full(m, float(m)), [1.0]])
    r = solve_box_lp(c, G, g, lower, upper)
    status = r.status if r.status == "optimal" else f"{r.status} (HiGHS: {r.backend_status})"
    return (None if r.x is None else r.x[:m]), status


#: the shift of the LDLᵀ preconditioner of AᵀA/σ_max² (that of `sparse_self_stresses`'
#: shift-invert) and the residual at which the preconditioned LOBPCG stops (in a trial run
#: on the MD set ‖AS‖/‖A‖ reached 1e-8 … 2e-8 at tol 1e-8, 4e-12 at 1e-10, 7e-14 at 1e-12)
STRESS_PRECOND_SHIFT = 1e-6
STRESS_LOBPCG_TOL = 1e-12


def lobpcg_stresses(A, k=10, maxiter=500, precond=False):
    """Self-stresses from LOBPCG on AᵀA/σ_max², with the zero rule of `sparse_self_stresses`
    (σ/σ_max below its floor): no preconditioner (tol 1e-14), or with ``precond`` the qdldl
    LDLᵀ of AᵀA/σ_max² + STRESS_PRECOND_SHIFT·I (positive definite; its time is included).
    Returns (S, iterations run)."""
    from scipy.sparse.linalg import lobpcg

    AtA = (A.T @ A).tocsr()
    m = AtA.shape[0]
    M = (AtA / sigma_max_estimate(AtA) ** 2).tocsc()
    k = max(1, min(k, m // 5))  # scipy's lobpcg wants m ≥ 5k
    X = np.random.default_rng(0).standard_normal((m, k))
    T = ldl_inverse_operator(M, -STRESS_PRECOND_SHIFT) if precond else None
    out = lobpcg(M, X, M=T, largest=False, tol=STRESS_LOBPCG_TOL if precond else 1e-14, maxiter=maxiter,
                 retLambdaHistory=True)
    w, v = out[0], out[1]
    # on tiny matrices scipy solves densely and returns no history (0 iterations)
    iters = len(out[2]) if len(out) > 2 else 0
    zero = np.sqrt(np.maximum(w, 0.0)) <= sparse_zero_floor()
    return v[:, zero], iters


def stress_rows(name, n, A, solvers, echo=False):
    """Stage 1 on one rigidity matrix A (N_f × M); ``echo`` prints each row when it is done."""
    A = sp.csc_matrix(A)
    nf, m = A.shape
    dense = nf * m <= 4e6
    norm_a = float(sla.norm(A.toarray(), 2)) if dense else sigma_max_estimate((A.T @ A).tocsc())
    rows, ref = [], None

    def add(method, t, f=None, basis=None, n_ss=None, status=None):
        row = {"packing": name, "N": n, "M": m, "method": method, "t": t, "n_ss": n_ss,
               "status": status}
        if basis is not None and basis.size:
            row["rel_res"] = float(np.linalg.norm((A @ basis), 2) / norm_a)
        if f is not None and np.all(np.isfinite(f)) and np.linalg.norm(f) > 0:
            f = f / np.mean(f) if np.mean(f) != 0 else f
            row.update({"rel_res": rel_residual(A, f, norm_a), "min/max f": float(f.min() / f.max())})
            if ref is not None:
                row["support_diff"] = len(support(f) ^ ref)
        rows.append(row)
        if echo:
            show([row])
        return row

    def basis_lp(S):
        if S.shape[1] == 0:
            return None
        r = lp.strict_self_stress(A, S=S, solver="clarabel", find_flex=False)
        return r.f

    if dense:
        (ns, t1) = _quiet(null_spaces, A)
        (f, t2) = _quiet(basis_lp, ns.S)
        ref = support(f) if f is not None else None
        add("dense SVD", t1, basis=ns.S, n_ss=ns.n_stresses)
        add("dense SVD + LP13(S)", t1 + t2, f=f, n_ss=ns.n_stresses)
    spec, t1 = _quiet(sparse_self_stresses, A)
    if isinstance(spec, Exception):
        add("shift-invert AᵀA", t1, status=type(spec).__name__)
    else:
        add("shift-invert AᵀA", t1, basis=spec.S, n_ss=spec.S.shape[1])
        f, t2 = _quiet(basis_lp, spec.S)
        add("shift-invert AᵀA + LP13(S)", t1 + t2, f=f, n_ss=spec.S.shape[1])
    for precond, label in ((False, "LOBPCG AᵀA"), (True, "LOBPCG AᵀA (LDLᵀ of AᵀA + 10⁻⁶I)")):
        res, t1 = _quiet(lobpcg_stresses, A, precond=precond)
        if isinstance(res, Exception):
            add(label, t1, status=type(res).__name__)
        else:
            add(label, t1, basis=res[0], n_ss=res[0].shape[1], status=f"{res[1]} iterations")
    if m > nf:  # AAᵀ: floppy modes, the stresses by rank-nullity (certify's route when M > N_f)
        spec, t1 = _quiet(sparse_self_stresses, A.T.tocsc())
        if not isinstance(spec, Exception):
            row = add("shift-invert AAᵀ", t1, n_ss=m - nf + spec.S.shape[1])
            if spec.S.size:
                row["rel_res"] = float(np.linalg.norm(A.T @ spec.S, 2) / norm_a)
    for s in solvers:
        if (s == "osqp" and m > OSQP_MAX_M) or (s == "scs" and m > SCS_MAX_M):
            continue
        opts = {"highs_options": {"time_limit": CVXPY_HIGHS_TIME_LIMIT}} if s == "highs" else None
        r, t = _quiet(lp.strict_self_stress, A, solver=s, solver_options=opts, find_flex=False)
        if isinstance(r, Exception):
            add(f"LP13(A) cvxpy {s}", t, status=type(r).__name__)
        else:
            add(f"LP13(A) cvxpy {s}", t, f=r.f, status=f"{r.status}, {r.kind}" if r.kind else r.status)
    (res, t) = _quiet(lp13_direct_highs, A)
    if isinstance(res, Exception):
        add("LP13(A) HiGHS direct", t, status=type(res).__name__)
    else:
        add("LP13(A) HiGHS direct", t, f=res[0], status=res[1])
    return rows


# ------------------------------------------------------------------ stage 2
def hk_enclosure(p, c, system):
    """(H_mid, H_rad, k, enclosed) of H_k for the certificate's stress f."""
    f = np.asarray(c.self_stress, float)
    kw = dict(blocks=system.blocks, index=system.index, f=f)
    enclosed = True
    try:
        bb = p if p.length_unit() == 1.0 else p.rescaled(1.0 / p.length_unit())
        A_rad, blocks_rad = derivative_radii(bb, c.details["network"], system)
        kw.update(A_rad=A_rad, blocks_rad=blocks_rad)
    except (EnclosureError, ValueError):
        enclosed = False
    k = PAPER_K * reference_stiffness(system.A, **kw)
    mid, rad = enclose_stiffness_hessian(system.A, k, **kw)
    return mid, rad, k, enclosed


def proof_rows(name, n, p, c, system):
    """Stage 2: float tests and certified bounds on one H_k."""
    mid, rad, k, enclosed = hk_enclosure(p, c, system)
    nf = mid.shape[0]
    base = {"packing": name, "N": n, "N_f": nf, "k": k, "enclosed": enclosed}
    rows = []
    dense = nf <= DENSE_PROOF_MAX_NF
    if dense:
        dm = mid.toarray()
        lam, t = _quiet(lambda: float(sla.eigvalsh(dm, subset_by_index=[0, 0])[0]))
        rows.append({**base, "method": "float λ_min (eigvalsh)", "t": t, "value": lam})
        ch, t = _quiet(sla.cholesky, dm, lower=True)
        rows.append({**base, "method": "float Cholesky (LAPACK)", "t": t,
                     "proved": not isinstance(ch, Exception)})
    else:  # the eigenvalue nearest 0 by shift-invert: λ_min only if the inertia has no negative
        lam, t = _quiet(lambda: float(spla.eigsh(mid.tocsc(), k=1, sigma=0.0,
                                                 return_eigenvectors=False)[0]))
        rows.append({**base, "method": "float eigenvalue nearest 0 (shift-invert)", "t": t,
                     "value": lam})
    neg, t = _quiet(ldl_inertia, mid)
    rows.append({**base, "method": "sparse LDLᵀ inertia (qdldl)", "t": t, "proved": neg == 0})
    for method in ("rump", "interval_cholesky"):
        for sparse in (False, True):
            if not sparse and (not dense or (method == "interval_cholesky"
                                             and nf > DENSE_INTERVAL_MAX_NF)):
                continue
            pr, t = _quiet(certified_lower_bound, mid, rad, method=method, sparse=sparse)
            label = f"{method} {'sparse' if sparse else 'dense'}"
            row = {**base, "method": label, "t": t}
            if isinstance(pr, Exception):
                row["proved"] = type(pr).__name__
            else:
                row.update({"proved": pr.proved, "value": pr.lower_bound,
                            "ratio": pr.lower_bound / lam if pr.proved and lam > 0 else None})
            rows.append(row)
    return rows


# ------------------------------------------------------------------ stage 3
@nb.njit(cache=True)
def _fprime(lam, r, PA, PB):
    Y = lam * PB + (1.0 - lam) * PA
    G = inv_sym(Y)
    nv = matvec(G, r)
    m = matvec(PB - PA, nv)
    rGr = 0.0
    nYn = 0.0
    for i in range(r.shape[0]):
        rGr += r[i] * nv[i]
        nYn += nv[i] * m[i]
    return f_lambda_derivatives(lam, rGr, nYn, 0.0)[0]  # F' only (F'' is not used)


@nb.njit(cache=True)
def bisect_lambda(r, PA, PB):
    """λ* by bisection on F'(λ) (F is concave on [0, 1]) down to 2 ulp."""
    lo, hi = 0.0, 1.0
    while hi - lo > 4.440892098500626e-16 * max(lo, 1.0 - hi, 1e-300):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        if _fprime(mid, r, PA, PB) > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@nb.njit(cache=True)
def all_bisect(r, PA, PB):
    out = np.empty(r.shape[0])
    for k in range(r.shape[0]):
        out[k] = bisect_lambda(r[k], PA[k], PB[k])
    return out


@nb.njit(cache=True)
def all_newton(r, PA, PB):
    out = np.empty(r.shape[0])
    for k in range(r.shape[0]):
        out[k] = pw_lambda(r[k], PA[k], PB[k], -1.0)[0]
    return out


def rotation(dim, phi):
    """exp of the generator combination (2D angle; 3D Rodrigues) in numpy or mpmath."""
    import mpmath as mp

    if dim == 2:
        c, s = mp.cos(phi[0]), mp.sin(phi[0])
        return mp.matrix([[c, -s], [s, c]])
    th = mp.sqrt(sum(x * x for x in phi))
    K = mp.matrix([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if th == 0:
        return mp.eye(3)
    return mp.eye(3) + (mp.sin(th) / th) * K + ((1 - mp.cos(th)) / th**2) * (K * K)


def random_pairs(dim, count, rng):
    """(r_B − r_A, P_A, P_B, aspect, ζ target) of random pairs; ζ targets 1e-12 … 1."""
    from scipy.spatial.transform import Rotation

    out = []
    for q in range(count):
        aspect = float(np.exp(rng.uniform(0.0, np.log(10.0))))
        Ps = []
        for _ in range(2):
            a = np.sort(rng.uniform(1.0, aspect, dim))[::-1]
            a[0], a[-1] = aspect, 1.0
            if dim == 3:
                R = Rotation.random(random_state=rng).as_matrix()
            else:
                t = rng.uniform(0.0, np.pi)
                R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
            Ps.append(R @ np.diag(a**2) @ R.T)  # P = X⁻¹ (pw's convention)
        PA, PB = (0.5 * (P + P.T) for P in Ps)
        u = rng.standard_normal(dim)
        u /= np.linalg.norm(u)
        lam = pw_lambda(u, PA, PB, -1.0)[0]
        G = np.linalg.inv(lam * PB + (1 - lam) * PA)
        s0 = 1.0 / np.sqrt(lam * (1 - lam) * u @ G @ u)  # F ∝ |r|²: contact at |r| = s0
        zt = 10.0 ** rng.uniform(-12, 0) if q % 4 else 10.0 ** rng.uniform(-12, -8)
        out.append((s0 * np.sqrt(1.0 + zt) * u, PA, PB, aspect, zt))
    return out


def mp_reference(r, PA, PB, derivs, dps=50):
    """(λ*, ζ, ∇ζ, ∇²ζ or None) at ``dps`` digits, in pw_derivatives' coordinates."""
    import mpmath as mp

    mp.mp.dps = dps
    d = r.size
    nr = 1 if d == 2 else 3
    nl = d + nr
    rm = mp.matrix([mp.mpf(float(x)) for x in r])
    PAm, PBm = mp.matrix(PA.tolist()), mp.matrix(PB.tolist())

    def F(lam, x):
        # x = [δr_A, φ_A, δr_B, φ_B]; particles rotate as P → R P Rᵀ (exponential chart)
        RA, RB = rotation(d, x[d:nl]), rotation(d, x[nl + d:])
        pa, pb = RA * PAm * RA.T, RB * PBm * RB.T
        rr = rm + mp.matrix(x[nl:nl + d]) - mp.matrix(x[:d])
        Y = lam * pb + (1 - lam) * pa
        return lam * (1 - lam) * (rr.T * mp.lu_solve(Y, rr))[0]

    x0 = [mp.mpf(0)] * (2 * nl)
    lam = mp.findroot(lambda t: mp.diff(lambda s: F(s, x0), t), (mp.mpf("1e-30"), 1 - mp.mpf("1e-30")),
                      solver="anderson")
    zeta = F(lam, x0) - 1
    h = mp.mpf("1e-15")

    def shifted(i, hi, j=None, hj=0):
        x = list(x0)
        x[i] += hi
        if j is not None:
            x[j] += hj
        return x

    grad = [(F(lam, shifted(i, h)) - F(lam, shifted(i, -h))) / (2 * h) for i in range(2 * nl)]
    hess = None
    if derivs:
        nv = 2 * nl
        Fll = mp.diff(lambda s: F(s, x0), lam, 2)
        Fxl = [(mp.diff(lambda s, i=i: F(s, shifted(i, h)), lam)
                - mp.diff(lambda s, i=i: F(s, shifted(i, -h)), lam)) / (2 * h) for i in range(nv)]
        hess = np.empty((nv, nv))
        for i in range(nv):
            for j in range(i, nv):
                fxx = (F(lam, shifted(i, h, j, h)) - F(lam, shifted(i, h, j, -h))
                       - F(lam, shifted(i, -h, j, h)) + F(lam, shifted(i, -h, j, -h))) / (4 * h * h)
                hess[i, j] = hess[j, i] = float(fxx - Fxl[i] * Fxl[j] / Fll)
    return lam, zeta, np.array([float(g) for g in grad]), hess


#: working precision of the arb reference (bits; ~60 digits)
FLINT_PREC = 200


def have_flint():
    """python-flint is an optional extra of this benchmark only (``pip install python-flint``)."""
    try:
        import flint  # noqa: F401
    except ImportError:
        return False
    return True


def _skew(dim, phi):
    """[φ]× (3D) or φ·[[0, −1], [1, 0]] (2D): the generator combination of the exponential chart."""
    if dim == 2:
        return [[0.0, -phi[0]], [phi[0], 0.0]]
    return [[0.0, -phi[2], phi[1]], [phi[2], 0.0, -phi[0]], [-phi[1], phi[0], 0.0]]


def _ser_solve(Y, b):
    """Y⁻¹ b for a 2 × 2 or 3 × 3 matrix of arb series, by the adjugate (no pivoting needed:
    Y is positive definite, its determinant a ball away from 0)."""
    if len(b) == 2:
        det = Y[0][0] * Y[1][1] - Y[0][1] * Y[1][0]
        adj = [[Y[1][1], -Y[0][1]], [-Y[1][0], Y[0][0]]]
    else:
        def c(i, j):
            r = [q for q in range(3) if q != i]
            s = [q for q in range(3) if q != j]
            return Y[r[0]][s[0]] * Y[r[1]][s[1]] - Y[r[0]][s[1]] * Y[r[1]][s[0]]
        adj = [[c(j, i) * (1 if (i + j) % 2 == 0 else -1) for j in range(3)] for i in range(3)]
        det = Y[0][0] * adj[0][0] + Y[0][1] * adj[1][0] + Y[0][2] * adj[2][0]
    inv_det = 1 / det
    return [sum((adj[i][j] * b[j] for j in range(len(b))), 0 * det) * inv_det for i in range(len(b))]


def _ser_product(X, Y):
    """X Y of square matrices (lists of rows) of arb series or floats."""
    n = len(X)
    return [[sum(X[i][q] * Y[q][j] for q in range(1, n)) + X[i][0] * Y[0][j] for j in range(n)]
            for i in range(n)]


def _flint_F(lam, r, PA, PB, v, a):
    """The arb series in t of F(λ + a t, x₀ + t v) to order t² (Eq. 25-27), x = [δr_A, φ_A, δr_B,
    φ_B] as in `pw_derivatives`; rotations R = exp(t[v_φ]×) = I + tK + t²K²/2 + O(t³), P → R P Rᵀ."""
    import flint

    d = r.size
    nl = d + (1 if d == 2 else 3)

    def ser(c0, c1=0.0, c2=0.0):
        return flint.arb_series([c0, c1, c2], prec=3)

    def rotated(P, phi):
        K = np.array(_skew(d, phi))
        K2 = K @ K
        R = [[ser(float(i == j), K[i, j], 0.5 * K2[i, j]) for j in range(d)] for i in range(d)]
        Pf = [[float(x) for x in row] for row in P]
        return _ser_product(_ser_product(R, Pf), [list(col) for col in zip(*R, strict=True)])

    lt = flint.arb_series([lam, flint.arb(a)], prec=3)
    pa, pb = rotated(PA, v[d:nl]), rotated(PB, v[nl + d:])
    rr = [ser(float(r[i]), float(v[nl + i] - v[i])) for i in range(d)]
    Y = [[lt * pb[i][j] + (1 - lt) * pa[i][j] for j in range(d)] for i in range(d)]
    n = _ser_solve(Y, rr)
    return lt * (1 - lt) * sum((rr[i] * n[i] for i in range(d)), ser(0.0))


def _coef(series, k):
    """The t^k coefficient of an arb series (arb drops trailing exact zeros)."""
    import flint

    c = series.coeffs()
    return c[k] if k < len(c) else flint.arb(0)


def flint_reference(r, PA, PB, derivs, lam0, prec=FLINT_PREC):
    """Rigorous enclosures (arb balls) of λ*, ζ, ∇ζ and, with ``derivs``, ∇²ζ at the float data.

    λ* is refined by Newton on F′ from ``lam0`` and then *enclosed*: F′ > 0 at the lower end of
    the ball and F′ < 0 at its upper end, both certain in arb, and F concave on [0, 1], so the
    one root of F′ lies inside.  ζ = F(λ*) − 1 and, by the envelope theorem, ∇ζ = F_x(λ*) and
    ∇²ζ = F_xx − F_xλ F_λx / F_λλ are evaluated on that ball, their derivatives exact Taylor
    coefficients of `_flint_F` (no finite differences).  Returns (λ, ζ, [∂ζ], [[∂²ζ]] or None)
    as arb balls, or None when the enclosure of λ* fails.
    """
    import flint

    flint.ctx.prec = prec
    nv = 2 * (r.size + (1 if r.size == 2 else 3))
    zero = np.zeros(nv)
    lam = flint.arb(float(lam0))
    for _ in range(8):  # Newton on F′ at the midpoint: quadratic from a float start
        c = _flint_F(lam, r, PA, PB, zero, 1.0)
        lam = flint.arb((lam - _coef(c, 1) / (2 * _coef(c, 2))).mid())
    delta = flint.arb(2.0) ** (20 - prec)
    lo, hi = lam - delta, lam + delta
    if not (_coef(_flint_F(lo.mid(), r, PA, PB, zero, 1.0), 1) > 0
            and _coef(_flint_F(hi.mid(), r, PA, PB, zero, 1.0), 1) < 0):
        return None
    lam = lo.union(hi)
    zeta = _coef(_flint_F(lam, r, PA, PB, zero, 0.0), 0) - 1
    eye = np.eye(nv)
    grad = [_coef(_flint_F(lam, r, PA, PB, eye[i], 0.0), 1) for i in range(nv)]
    if not derivs:
        return lam, zeta, grad, None

    def d2(v, a):  # D²F[(v, a), (v, a)] = 2 · (coefficient of t²)
        return 2 * _coef(_flint_F(lam, r, PA, PB, v, a), 2)

    Fll = d2(zero, 1.0)
    dxx = [d2(eye[i], 0.0) for i in range(nv)]
    Fxl = [(d2(eye[i], 1.0) - dxx[i] - Fll) / 2 for i in range(nv)]
    hess = [[None] * nv for _ in range(nv)]
    for i in range(nv):
        for j in range(i, nv):
            fxx = dxx[i] if i == j else (d2(eye[i] + eye[j], 0.0) - dxx[i] - dxx[j]) / 2
            hess[i][j] = hess[j][i] = fxx - Fxl[i] * Fxl[j] / Fll
    return lam, zeta, grad, hess


def ball_error(x, balls):
    """(max |x − mid|, max radius) of float values against arb balls, elementwise."""
    x = np.asarray(x, float).ravel()
    b = [q for row in balls for q in (row if isinstance(row, list) else [row])]
    mids = np.array([float(q.mid()) for q in b])
    rads = np.array([float(q.rad()) for q in b])
    return np.abs(x - mids), rads


def geometry_rows(count, n_hess, seed=0, with_flint=None):
    """Stage 3: Newton against bisection, and float ζ and derivatives against mpmath (and,
    when python-flint is installed, against rigorous arb enclosures: `flint_reference`)."""
    with_flint = have_flint() if with_flint is None else with_flint
    rng = np.random.default_rng(seed)
    rows, pair_rows = [], []
    for dim in (2, 3):
        pairs = random_pairs(dim, count, rng)
        r = np.array([q[0] for q in pairs])
        PA = np.array([q[1] for q in pairs])
        PB = np.array([q[2] for q in pairs])
        all_newton(r[:1], PA[:1], PB[:1])
        all_bisect(r[:1], PA[:1], PB[:1])  # compiled before timing
        reps = 20
        t = time.process_time()
        for _ in range(reps):
            ln = all_newton(r, PA, PB)
        tn = (time.process_time() - t) / (reps * count)
        t = time.process_time()
        for _ in range(reps):
            lb = all_bisect(r, PA, PB)
        tb = (time.process_time() - t) / (reps * count)
        for q, (rq, pa, pb, aspect, _) in enumerate(pairs):
            t = time.process_time()
            lam_mp, z_mp, g_mp, h_mp = mp_reference(rq, pa, pb, q < n_hess)
            t_mp = time.process_time() - t
            z, lf, g, hs, _ = pw_derivatives(np.zeros(dim), pa, rq, pb, -1.0)
            e = {"dim": dim, "aspect": aspect, "zeta": float(z_mp), "t_mp": t_mp, "mp_hess": h_mp is not None,
                 "err_lam_newton": abs(float(ln[q] - lam_mp)), "err_lam_bisect": abs(float(lb[q] - lam_mp)),
                 "err_zeta": abs(float(z - z_mp)) / (1.0 + float(z_mp)),
                 "err_grad": float(np.abs(g - g_mp).max() / np.abs(g_mp).max())}
            if h_mp is not None:
                e["err_hess"] = float(np.abs(hs - h_mp).max() / np.abs(h_mp).max())
            if with_flint:
                e.update(flint_errors(rq, pa, pb, lf, ln[q], z, g, hs, lam_mp, z_mp, g_mp, h_mp))
            pair_rows.append(e)
        mine = [e for e in pair_rows if e["dim"] == dim]
        shape = "ellipses" if dim == 2 else "ellipsoids"
        base = {"pairs": shape, "count": count}
        rows.append({**base, "method": "λ* safeguarded Newton", "t_pair": tn,
                     "max_err": max(e["err_lam_newton"] for e in mine), "of": "λ*"})
        rows.append({**base, "method": "λ* bisection", "t_pair": tb,
                     "max_err": max(e["err_lam_bisect"] for e in mine), "of": "λ*"})
        rows.append({**base, "method": "ζ (pw_derivatives)", "max_err": max(e["err_zeta"] for e in mine),
                     "of": "ζ, relative to 1 + ζ"})
        rows.append({**base, "method": "∇ζ (pw_derivatives)", "max_err": max(e["err_grad"] for e in mine),
                     "of": "∇ζ, relative to ‖∇ζ‖∞"})
        hh = [e["err_hess"] for e in mine if "err_hess" in e]
        rows.append({**base, "count": len(hh), "method": "∇²ζ (pw_derivatives)",
                     "max_err": max(hh) if hh else None, "of": "∇²ζ, relative to max-entry of ∇²ζ"})
        rows.append({**base, "method": "λ* Newton vs bisection",
                     "max_err": float(np.abs(ln - lb).max()), "of": "λ_N − λ_B (abs)"})
        mp_h = [e["t_mp"] for e in mine if e["mp_hess"]]
        mp_g = [e["t_mp"] for e in mine if not e["mp_hess"]]
        rows.append({**base, "count": len(mp_h), "method": "reference: mpmath 50 digits, with ∇²ζ",
                     "t_pair": float(np.mean(mp_h)) if mp_h else None, "of": "time of the reference"})
        rows.append({**base, "count": len(mp_g), "method": "reference: mpmath 50 digits, no ∇²ζ",
                     "t_pair": float(np.mean(mp_g)) if mp_g else None, "of": "time of the reference"})
        if with_flint:
            fl = [e for e in mine if "t_flint" in e]
            rows.append({**base, "count": len(fl),
                         "method": f"reference: arb balls ({FLINT_PREC} bits), with ∇²ζ",
                         "t_pair": float(np.mean([e["t_flint"] for e in fl])),
                         "max_err": max(e["flint_rad"] for e in fl),
                         "of": f"largest radius, relative; {count - len(fl)} not enclosed"})
            for key, what in (("fl_err_lam", "λ* Newton"), ("fl_err_zeta", "ζ"), ("fl_err_grad", "∇ζ"),
                              ("fl_err_hess", "∇²ζ")):
                rows.append({**base, "count": len(fl), "method": f"{what} (float) against arb",
                             "max_err": max(e[key] for e in fl), "of": "as the mpmath row, every pair"})
            rows.append({**base, "count": len(fl), "method": "mpmath reference against arb",
                         "max_err": max(e["mp_vs_fl"] for e in fl), "of": "λ*, ζ at 50 digits"})
            rows.append({**base, "count": len(fl), "method": "mpmath reference against arb",
                         "max_err": max(e["mp_vs_fl_derivs"] for e in fl),
                         "of": "∇ζ, ∇²ζ as doubles, relative to the largest entry"})
    return rows, pair_rows


def flint_errors(r, PA, PB, lam_f, lam_newton, z, g, hs, lam_mp, z_mp, g_mp, h_mp):
    """The float results of one pair against the arb enclosures of `flint_reference` (with
    ∇²ζ on every pair), and the mpmath reference's own distance from them."""
    import mpmath as mp

    t = time.process_time()
    ref = flint_reference(r, PA, PB, True, lam_f)
    out = {"t_flint": time.process_time() - t}
    if ref is None:
        return out
    lam, zeta, grad, hess = ref

    def hi(ball):  # the midpoint at the mpmath working precision
        return mp.mpf(ball.mid().str(60, radius=False))

    eg, rg = ball_error(g, grad)
    eh, rh = ball_error(hs, hess)
    gmax = max(abs(float(q.mid())) for q in grad)
    hmax = max(abs(float(q.mid())) for row in hess for q in row)
    zf = float(zeta.mid())
    mp_vs = [abs(float(lam_mp - hi(lam))), abs(float(z_mp - hi(zeta))) / (1 + zf)]
    mp_derivs = [float(ball_error(g_mp, grad)[0].max() / gmax)]
    if h_mp is not None:
        mp_derivs.append(float(ball_error(h_mp, hess)[0].max() / hmax))
    out.update({"fl_err_lam": ball_error([lam_newton], [lam])[0][0],
                "fl_err_zeta": ball_error([z], [zeta])[0][0] / (1 + zf),
                "fl_err_grad": float(eg.max() / gmax), "fl_err_hess": float(eh.max() / hmax),
                "flint_rad": float(max(float(lam.rad()), float(zeta.rad()) / (1 + zf), rg.max() / gmax,
                                       rh.max() / hmax)),
                "mp_vs_fl": max(mp_vs), "mp_vs_fl_derivs": max(mp_derivs)})
    return out


# ------------------------------------------------------------------ stage 4
#: dense references (eigh of H_k, the floppy basis by SVD) only up to this N_f
DENSE_REF_MAX_NF = 2500
#: the direct (Clarabel) pre-stress SDP only up to this many floppy modes (n⁶: ~24 s at 100)
SDP_DENSE_MAX_FLOPPY = 70
#: the cutting plane of sdp.py only up to this many floppy modes: on the 30 × 30 lattice (784)
#: it took 71 CPU s and stopped "inaccurate" at t = 2.13, where the bundle found 3.02 in 1.6 s
SDP_CP_MAX_FLOPPY = 400
#: eigenpairs near the shift asked of shift-invert and LOBPCG (hk_test asks 4)
N_EIGS = 4
#: LOBPCG stops at residual LOBPCG_RTOL·‖H_k‖ (an absolute 1e-12 is below eps‖H_k‖ at
#: k ~ 10⁶·k_ref, so it ran to LOBPCG_MAXITER however close it was), or after LOBPCG_MAXITER
LOBPCG_RTOL = 1e-12
LOBPCG_MAXITER = 500
#: ILU preconditioner of H_k + ‖H‖∞I: SuperLU's drop tolerance (1e-4: accurate on every
#: trial packing, 40–500 iterations)
ILU_DROP_TOL = 1e-4


def margin_error(value, ref, tol):
    """|value − ref| / max(|ref|, tol): relative, except that an error below the zero
    tolerance ``tol`` of the decision (HV_EIG_RTOL·max|H|) counts against tol, not against a
    reference that is itself zero."""
    return abs(value - ref) / max(abs(ref), tol)


def eig_residual(M, lam, x, norm_m):
    """‖M x − λ x‖ / (‖M‖ ‖x‖) of one eigenpair."""
    return float(np.linalg.norm(M @ x - lam * x) / (norm_m * np.linalg.norm(x)))


def second_order_setup(p, c, system):
    """What stage 4 needs of one packing: A, H(·), the LP (13) stress, bases, H_k and references.

    The stress is the LP (13) one (mean 1): the certificate's with one self-stress, LP (13)
    on the basis S with several (the SDP and the bundle then look for a better one).
    k = PAPER_K·max|H(f)|/max|AAᵀ| as in `hk_test`.  The dense references: eigh of H_k and
    the SVD floppy basis, up to DENSE_REF_MAX_NF.
    """
    A = sp.csc_matrix(system.A)
    nf, m = A.shape
    (ns, t_svd) = _quiet(null_spaces, A) if nf <= DENSE_REF_MAX_NF else (None, None)
    S = ns.S if ns is not None else c.details.get("stress_basis")
    n_ss = S.shape[1] if S is not None else 1
    if n_ss > 1:
        f = np.asarray(lp.strict_self_stress(A, S=S, solver="clarabel", find_flex=False).f, float)
    else:
        f = np.asarray(c.self_stress, float)
    f = f * (m / f.sum())
    H = system.stress_matrix(f)
    AAt = system.gram()
    hmax = float(abs(H).max())
    k = PAPER_K * hmax / float(abs(AAt).max())
    Hk = (k * AAt - H).tocsc()
    out = {"A": A, "S": S, "n_ss": n_ss, "f": f, "H": H, "hmax": hmax, "k": k, "Hk": Hk,
           "AAt": AAt, "ns": ns, "t_svd": t_svd, "nf": nf, "m": m,
           # rank-nullity (N_f − rank A = N_f − M + n_ss) where no dense basis is computed
           "n_floppy": nf - m + c.n_stresses if ns is None else ns.V.shape[1],
           "shift": -HK_SHIFT_RTOL * hmax, "tol": HV_EIG_RTOL * hmax}
    if nf <= DENSE_REF_MAX_NF:
        out["ref_eigs"] = sla.eigvalsh(Hk.toarray())
        out["norm_hk"] = float(max(abs(out["ref_eigs"][0]), abs(out["ref_eigs"][-1])))
    else:
        out["norm_hk"] = sigma_max_estimate(Hk)
    return out


def hk_row_values(d, lam, X):
    """The claims of an eigen-method on H_k checked against the dense reference."""
    lam = np.asarray(lam, float)
    row = {"margin": float(lam.min()),
           "eig_res": max(eig_residual(d["Hk"], lam[j], X[:, j], d["norm_hk"]) for j in range(lam.size))}
    ref = d.get("ref_eigs")
    if ref is not None:
        # the reference eigenvalue nearest the smallest one claimed (the eigensolvers target
        # the shift, below which a jammed H_k has nothing)
        r = float(ref[np.argmin(np.abs(ref - row["margin"]))])
        row.update({"ref": float(ref[0]), "rel_err": margin_error(row["margin"], float(ref[0]), d["tol"]),
                    "nearest_ref_err": abs(row["margin"] - r) / d["norm_hk"]})  # relative to ‖H_k‖
    return row


def lobpcg_hk(Hk, norm_hk, precond=None, hinf=None, n_eigs=N_EIGS, maxiter=LOBPCG_MAXITER):
    """The smallest eigenpairs of H_k by LOBPCG, stopping at residual LOBPCG_RTOL·‖H_k‖:
    (λ, X, iterations, preconditioner label).  ``precond``: None (as stage 1), "ldl" or "ilu"
    (`hk_preconditioner`, with ``hinf`` = ‖H‖∞); building it is part of the time."""
    from scipy.sparse.linalg import lobpcg

    M, label = hk_preconditioner(Hk, precond, hinf) if precond else (None, None)
    X = np.random.default_rng(0).standard_normal((Hk.shape[0], n_eigs))
    out = lobpcg(Hk, X, M=M, largest=False, tol=LOBPCG_RTOL * norm_hk, maxiter=maxiter,
                 retLambdaHistory=True)
    return out[0], out[1], (len(out[2]) if len(out) > 2 else 0), label


def gershgorin_bound(H):
    """max_i Σ_j |H_ij| ≥ ‖H‖₂, so H_k + bound·I = k A Aᵀ + (bound·I − H) ⪰ 0."""
    return float(abs(H).sum(axis=1).max())


def hk_preconditioner(Hk, kind, hinf):
    """A symmetric positive-definite preconditioner T ≈ (H_k + σI)⁻¹ for LOBPCG, and its label.

    LOBPCG needs T ≻ 0 (Knyazev 2001).  H_k − (−σ)I is shifted by σ = 10⁻²·‖H‖∞ first, raised
    ×10 while the LDLᵀ inertia of H_k + σI counts a negative pivot (an indefinite H_k: the
    lattices), and capped at the Gershgorin bound ‖H‖∞ (`gershgorin_bound`), where
    H_k + σI ⪰ 0 holds for any k.  A σ just above −λ_min makes T close to shift-invert near
    λ_min (fast); σ = ‖H‖∞ is always safe (slower: 4–7× more iterations on the MD H_k in a
    trial run).  ``kind``: "ldl", T by the full qdldl LDLᵀ (`ldl_inverse_operator`);
    "ilu", T by SuperLU's incomplete LU of H_k + ‖H‖∞·I (drop tolerance ILU_DROP_TOL).
    """
    from scipy.sparse.linalg import LinearOperator, spilu

    n = Hk.shape[0]
    if kind == "ilu":
        il = spilu((Hk + hinf * sp.identity(n, format="csc")).tocsc(), drop_tol=ILU_DROP_TOL,
                   fill_factor=10)
        return LinearOperator((n, n), matvec=il.solve, dtype=float), "ILU, σ = ‖H‖∞"
    sigma, tries = 1e-2 * hinf, 1
    while sigma < hinf and ldl_inertia(Hk, -sigma) != 0:
        sigma, tries = min(10.0 * sigma, hinf), tries + 1
    return ldl_inverse_operator(Hk, -sigma), f"σ = {sigma / hinf:.0e}·‖H‖∞, {tries} LDLᵀ"


def shift_invert_hk(Hk, shift, n_eigs=N_EIGS):
    """ARPACK on (H_k − σI)⁻¹ by qdldl (`ldl_inverse_operator`), at every size (no dense cut)."""
    from scipy.sparse.linalg import eigsh

    n = Hk.shape[0]
    op = ldl_inverse_operator(Hk, shift)
    v0 = np.random.default_rng(0).standard_normal(n)
    return eigsh(Hk, k=min(n_eigs, n - 1), sigma=shift, which="LM", OPinv=op, v0=v0)


def stress_margins(d, V, f):
    """(−λ_max(H_V(f)), λ_min(H_k(f))) of the mean-1 stress f, by dense eigh on matrices
    assembled anew from f (the re-check of the SDP and the bundle; None where too large)."""
    f = np.asarray(f, float) * (d["m"] / np.sum(f))
    H = d["system"].stress_matrix(f)
    hv = None if V is None else -float(np.linalg.eigvalsh(projected_stress(V, H))[-1])
    hk = None
    if d["nf"] <= DENSE_REF_MAX_NF:
        hk = float(sla.eigvalsh((d["k"] * d["AAt"] - H).toarray(), subset_by_index=[0, 0])[0])
    return hv, hk


def second_order_rows(name, n, p, c, system, echo=False):
    """Stage 4 on one packing with floppy modes: H_V, H_k eigen-methods, LDLᵀ inertia, and with
    several self-stresses the pre-stress SDP against the cutting plane and the bundle
    (``echo``: each row printed when it is done)."""
    from jamcert.opt import sdp
    from jamcert.opt.bundle import maximise_min_eig

    nf, m = system.A.shape
    if nf - m + c.n_stresses == 0:  # rank-nullity: no floppy mode, nothing at second order
        return []
    d = second_order_setup(p, c, system)
    d["system"] = system
    base = {"packing": name, "N": n, "N_f": d["nf"], "n_floppy": d["n_floppy"], "n_ss": d["n_ss"],
            "k": d["k"]}
    tol, rows = d["tol"], []
    ref = d.get("ref_eigs")

    def add(method, t, **kw):
        row = {**base, "method": method, "t": t, **kw}
        if row.get("margin") is not None:
            row["verdict"] = sign_class(row["margin"], tol) or "undecided"
            if row.get("ref") is not None:
                row["agrees"] = row["verdict"] == (sign_class(row["ref"], tol) or "undecided")
        rows.append(row)
        if echo:
            show([row])
        return row

    ns = d["ns"]
    V = None if ns is None else ns.V
    if ref is not None:
        add("dense eigh H_k (reference)", None, margin=float(ref[0]), ref=float(ref[0]),
            n_neg=int(np.sum(ref < 0)), n_neg_ref=int(np.sum(ref < DECISION_BAND * tol)))
    if V is not None:
        def hv():
            w, X = np.linalg.eigh(projected_stress(V, d["H"]))
            return w, X
        (w, X), t = _quiet(hv)
        HV = projected_stress(V, d["H"])
        nrm = max(float(np.abs(w).max()), 1e-300)
        floppy = float(np.linalg.norm(d["A"].T @ V, 2) / sla.norm(d["A"].toarray(), 2))
        row = add("H_V = VᵀHV max eig (dense SVD basis)", d["t_svd"] + t, margin=-float(w[-1]),
                  eig_res=eig_residual(HV, w[-1], X[:, -1], nrm), floppy_res=floppy)
        if ref is not None:
            # H_V ≺ 0 ⟺ H_k ≻ 0 for large k, and λ_min(H_k) → −λ_max(H_V) as k → ∞
            row["ref"] = float(ref[0])
            row["rel_err"] = margin_error(row["margin"], float(ref[0]), tol)
    res, t = _quiet(shift_invert_hk, d["Hk"], d["shift"])
    if isinstance(res, Exception):
        add("H_k shift-invert (eigsh + qdldl)", t, status=type(res).__name__)
    else:
        add("H_k shift-invert (eigsh + qdldl)", t, **hk_row_values(d, *res))
    hinf = gershgorin_bound(d["H"])
    for precond, label in ((None, "H_k LOBPCG (no preconditioner)"),
                           ("ldl", "H_k LOBPCG (LDLᵀ of H_k + σI)"),
                           ("ilu", "H_k LOBPCG (ILU of H_k + ‖H‖∞I)")):
        res, t = _quiet(lobpcg_hk, d["Hk"], d["norm_hk"], precond, hinf)
        if isinstance(res, Exception):
            add(label, t, status=type(res).__name__)
        else:
            status = f"{res[2]} it" + (f", {res[3]}" if res[3] else "")
            add(label, t, status=status, **hk_row_values(d, res[0], res[1]))
    # the counts of hk_test: below 0 (one stress) and below DECISION_BAND·tol (several)
    for shift, label in ((0.0, "0"), (DECISION_BAND * tol, "10·tol")):
        neg, t = _quiet(ldl_inertia, d["Hk"], shift)
        row = add(f"H_k LDLᵀ inertia below {label} (qdldl)", t, n_neg=neg)
        if ref is not None:
            row["n_neg_ref"] = int(np.sum(ref < shift))
            row["agrees"] = neg == row["n_neg_ref"]
    if d["n_ss"] > 1:
        S = d["S"]
        if V is not None:
            G = np.stack([projected_stress(V, system.stress_matrix(S[:, q])) for q in range(S.shape[1])])
            methods = (("direct", "pre-stress SDP direct (Clarabel)"),
                       ("cutting_plane", "pre-stress SDP cutting plane (sdp.py)"))
            for method, label in methods:
                cap = SDP_DENSE_MAX_FLOPPY if method == "direct" else SDP_CP_MAX_FLOPPY
                if d["n_floppy"] > cap:
                    continue
                r, t = _quiet(sdp.prestress_stability, S, G, method=method)
                if isinstance(r, Exception) or r.f is None or r.t is None:
                    add(label, t, status=type(r).__name__ if isinstance(r, Exception) else r.status)
                    continue
                hv_ref, hk_ref = stress_margins(d, V, r.f)
                add(label, t, status=r.status, margin=float(r.t), ref=hv_ref,
                    rel_err=margin_error(r.t, hv_ref, tol), other=hk_ref)
        f0 = d["f"]
        w0 = np.linalg.lstsq(S, f0, rcond=None)[0]
        f_min = min(BUNDLE_F_MIN, 0.5 * float((S @ w0).min()) * d["m"] / float((S @ w0).sum()))
        r, t = _quiet(maximise_min_eig, system, S, w0, d["k"], f_min=f_min, floor=DECISION_BAND * tol)
        if isinstance(r, Exception):
            add("bundle max λ_min(H_k) (bundle.py)", t, status=type(r).__name__)
        else:
            hv_ref, hk_ref = stress_margins(d, V, r.f)
            row = add("bundle max λ_min(H_k) (bundle.py)", t, status=f"{r.status}, {r.iterations} it",
                      margin=float(r.lam), ref=hk_ref, other=hv_ref)
            if hk_ref is not None:
                row["rel_err"] = margin_error(r.lam, hk_ref, tol)
    return rows


# ------------------------------------------------------------------ charts
def plot(srows, prows, grows, pairs, orows=(), img=IMG):
    from matplotlib.colors import LogNorm

    plt = pyplot()

    img.mkdir(parents=True, exist_ok=True)
    norm = LogNorm(1, 1000)
    out = []
    # stage 2 on a log scale: 1 − bound/λ_min (0 is a perfect proof); a failed proof at 1
    for q in prows:
        if q["method"].startswith(("rump", "interval")):
            q["shortfall"] = 1.0 - q["ratio"] if q.get("ratio") is not None else 1.0
    charts = [(srows, "rel_res", "recomputed ‖Af‖/(‖A‖‖f‖)  (‖AS‖/‖A‖)", "sva_stress.png"),
              (prows, "shortfall", "1 − certified bound / float λ_min  (1: not proved)", "sva_proofs.png")]
    if orows:
        charts.append((orows, "rel_err", "|margin − dense eigh| / max(|dense|, zero tol)",
                       "sva_second_order.png"))
    for rows, ycol, ylabel, fname in charts:
        fig, ax = plt.subplots(figsize=(8, 5))
        methods = sorted({r["method"] for r in rows if r.get(ycol) is not None})
        marks = "os^vD<>pPX*h"
        for q, mth in enumerate(methods):
            rs = [r for r in rows if r["method"] == mth and r.get(ycol) is not None and (r.get("t") or 0) > 0]
            sc = ax.scatter([r["t"] for r in rs], [max(r[ycol], 1e-18) for r in rs], c=[r["N"] for r in rs],
                            cmap="viridis", norm=norm, marker=marks[q % len(marks)], label=mth, s=30)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("CPU s")
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=6)
        fig.colorbar(sc, ax=ax, label="N (particles)")
        save_figure(fig, img / fname, dpi=100)
        out.append(img / fname)
    fig, axs = plt.subplots(1, 2, figsize=(11, 4.2), layout="constrained")
    for ax, dim in zip(axs, (2, 3), strict=True):
        es = [e for e in pairs if e["dim"] == dim]
        for key, mk in (("err_lam_newton", "o"), ("err_lam_bisect", "x"), ("err_zeta", "s"),
                        ("err_grad", "^")):
            sc = ax.scatter([max(e["zeta"], 1e-13) for e in es], [max(e[key], 1e-20) for e in es],
                            c=[e["aspect"] for e in es], cmap="plasma", norm=LogNorm(1, 10), marker=mk,
                            s=10, label=key[4:])
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("ζ (distance from touching)")
        ax.set_ylabel("error against mpmath (50 digits)")
        ax.set_title(("ellipses" if dim == 2 else "ellipsoids")
                     + "; Newton {:.2g} µs, bisection {:.2g} µs per pair".format(
                         *[1e6 * r["t_pair"] for r in grows if r.get("t_pair") and
                           r["pairs"] == ("ellipses" if dim == 2 else "ellipsoids")]), fontsize=8)
        ax.legend(fontsize=6)
    fig.colorbar(sc, ax=axs, label="aspect ratio")
    fig.savefig(img / "sva_geometry.png", dpi=100)
    plt.close(fig)
    out.append(img / "sva_geometry.png")
    return out


def show(rows):
    """Print each row as it is finished (method, CPU s, the decisive columns), return them."""
    keys = ("status", "n_ss", "rel_res", "proved", "ratio", "margin", "rel_err", "n_neg")
    for r in rows:
        rest = ", ".join(f"{k} {r[k]:.3g}" if isinstance(r[k], float) else f"{k} {r[k]}"
                         for k in keys if r.get(k) is not None)
        t = r.get("t")
        print(f"  {r['method']}: " + ("" if t is None else f"{t:.3g} s, ") + rest, flush=True)
    return rows


def main(argv=None):
    import cvxpy

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="scenes only, fewer geometry pairs")
    ap.add_argument("--cache", default=CACHE)
    ap.add_argument("--no-plot", action="store_true")
    ap.add_argument("--heavy", action="store_true",
                    help="add HEAVY_MD_SET (1000 MD ellipsoids, stage 1 on the MD list, ~+5 CPU min: "
                         "HiGHS direct's dual ray took 187 s, cvxpy-HiGHS 81 s; 10^4 MD disks, "
                         "snapped, all stages)")
    args = ap.parse_args(argv)
    t0 = time.process_time()
    installed = set(cvxpy.installed_solvers())
    solvers = [s for s in ("clarabel", "highs", "osqp", "scs") if s.upper() in installed]
    print(f"cvxpy {cvxpy.__version__}; LP (13) backends: {solvers}\n")
    srows, prows, orows = [], [], []
    sysrows = systems(packings(args.quick, args.cache, args.heavy))
    sorows = systems(second_order_packings(args.quick))
    # warm-up (numba compilation, cvxpy's first canonicalisation) on the first scene, discarded
    name, n, p, c, system, _ = sysrows[0]
    stress_rows(name, n, system.A, solvers)
    proof_rows(name, n, p, c, system)
    second_order_rows(name, n, p, c, system)
    for name, n, p, c, system, tc in sysrows:
        said = "stage 1 only, not certified" if c is None else f"{c.verdict} (order {c.order}), certify"
        print(f"{name}: N = {n}, A {system.A.shape}, {said} {tc:.2f} s", flush=True)
        srows += stress_rows(name, n, system.A, solvers, echo=True)
        if c is not None and c.verdict == "jammed" and c.self_stress is not None:
            prows += show(proof_rows(name, n, p, c, system))
    # the benchmark set's jammed packings, and every added lattice with a strict self-stress
    # (the periodic ones are not jammed: their margins must come out negative)
    jammed = [r for r in sysrows if r[3] is not None and r[3].verdict == "jammed"]
    for name, n, p, c, system, _ in jammed + sorows:
        if c.self_stress is not None:
            print(f"stage 4, {name}: N_f = {system.A.shape[0]}", flush=True)
            orows += second_order_rows(name, n, p, c, system, echo=True)
    fmt = {"t": ".3g", "rel_res": ".1e", "min/max f": ".3g", "value": ".4g", "ratio": ".3g", "k": ".2g",
           "t_pair": ".2e", "max_err": ".1e", "margin": ".7g", "ref": ".7g", "rel_err": ".1e",
           "eig_res": ".1e", "floppy_res": ".1e", "other": ".7g"}
    print("\n## Stage 1: self-stress and null spaces\n")
    print(markdown_table(srows, ["packing", "N", "M", "method", "t", "n_ss", "status", "rel_res",
                                 "min/max f", "support_diff"], fmt))
    print("\n## Stage 2: proofs on H_k\n")
    print(markdown_table(prows, ["packing", "N", "N_f", "enclosed", "k", "method", "t", "proved", "value",
                                 "ratio"], fmt))
    print("\n## Stage 4: second order\n")
    print(markdown_table(orows, ["packing", "N", "N_f", "n_floppy", "n_ss", "method", "t", "status",
                                 "margin", "ref", "rel_err", "eig_res", "floppy_res", "other", "n_neg",
                                 "n_neg_ref", "verdict", "agrees"], fmt))
    grows, pairs = geometry_rows(24 if args.quick else 200, 4 if args.quick else 30)
    print("\n## Stage 3: geometry (PW contact function) against mpmath at 50 digits\n")
    print(markdown_table(grows, ["pairs", "count", "method", "t_pair", "of", "max_err"], fmt))
    if not args.no_plot:
        # --quick charts go to benchmarks/out/, never over the committed full-run ones
        img = IMG.parent.parent / "benchmarks" / "out" if args.quick else IMG
        for path in plot(srows, prows, grows, pairs, orows, img):
            print(f"wrote {path}")
    print(f"\n{time.process_time() - t0:.1f} CPU s in all")
    return srows, prows, grows, pairs, orows


if __name__ == "__main__":
    main()
