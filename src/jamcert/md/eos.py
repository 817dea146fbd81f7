"""Free-volume equation of state of a nearly jammed packing: `equation_of_state`.

Near a jamming point every non-rattling particle is trapped in a cage whose linear
size is proportional to the jamming gap, so the configurational free volume of the
backbone scales like δ^{N_f} and the reduced pressure diverges like

    p = PV/(N kT) ≈ C / (1 − φ/φ_J),   C = d_f  (Salsburg & Wood 1962),

with d_f = d for disks and spheres (Donev, Connelly, Stillinger & Torquato, PRE 75,
051304 (2007), Eq. (30); verified by MD for jammed disordered sphere packings by
Donev, Torquato & Stillinger, PRE 71, 011105 (2005)).  This module measures it by
event-driven MD at fixed density (g = 0) after shrinking a jammed state uniformly.
"""

from __future__ import annotations

import numbers

import numpy as np

from ..packing import Packing
from ..tolerances import EOS_PHI_SLACK, EOS_SPHERE_RTOL
from ._kernels import ST_EMPTY
from .engine import MDEngine, particle_volumes
from .generate import COLLISIONS_PER_CYCLE, reduced_pressure

__all__ = ["equation_of_state"]



def _fail(arg, msg, value):
    return ValueError(f"equation_of_state: {arg} {msg} (got {value!r})")


def _int_arg(name, value, lo):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < lo:
        raise _fail(name, f"must be an integer >= {lo}", value)
    return int(value)


def _base_state(state):
    """(dim, centres, semiaxes, orientations, box, frozen, mass, skin, contacts)."""
    if isinstance(state, Packing):
        return (state.dim, np.array(state.centers), np.array(state.semiaxes),
                np.array(state.orientations), state.box, np.array(state.frozen), 1.0,
                None, state.contacts)
    if isinstance(state, MDEngine):
        return (state.dim, state.wrapped_centers(), state.a.copy(), state.orientations,
                state.box, state.frozen.copy(), state.mass, state.skin, None)
    raise TypeError("equation_of_state: state must be a jamcert.packing.Packing or a "
                    f"jamcert.md.MDEngine (got {type(state).__name__})")


def _weighted_line(x, y, sigma):
    """Weighted least squares y = a + b x: (a, b, cov (2, 2), χ²/dof or nan)."""
    w = 1.0 / sigma**2
    A = np.stack([np.ones_like(x), x], axis=1)
    # centre x for conditioning (φ varies by ~1e-2 around ~0.8)
    x0 = float(np.average(x, weights=w))
    Ac = np.stack([np.ones_like(x), x - x0], axis=1)
    M = Ac.T @ (w[:, None] * Ac)
    cov_c = np.linalg.inv(M)
    ac, b = cov_c @ (Ac.T @ (w * y))
    a = ac - b * x0
    T = np.array([[1.0, -x0], [0.0, 1.0]])  # (a, b) = T (a_c, b)
    cov = T @ cov_c @ T.T
    res = y - (A @ np.array([a, b]))
    dof = x.size - 2
    chi2 = float((w * res**2).sum() / dof) if dof > 0 else np.nan
    return float(a), float(b), cov, chi2


def equation_of_state(state, eps, *, phi_j=None, p_state=None, collisions=200,
                      equilibration=20, blocks=10, mobile=None, rattlers=None, kT=1.0,
                      rng=None):
    r"""Reduced pressure of a (nearly) jammed state expanded by relative amounts ε.

    For every ε, all semiaxes of ``state`` are multiplied by one factor so that the
    packing fraction becomes φ = φ_J (1 − ε), Maxwell velocities at ``kT`` are drawn,
    the MD runs at fixed density (g = 0) for ``equilibration`` collisions per mobile
    particle (thermostat between cycles) and then for ``collisions`` collisions per
    mobile particle, in ``blocks`` cycles.  The reduced pressure is the collision
    virial p = 1 + Σ J n·r_AB / (d N kT t) (`jamcert.md.generate.reduced_pressure`,
    the formula of the compression), N the number of *mobile* particles, and the
    free-volume coefficient is C = p (1 − φ/φ_J).

    Free-volume theory (Salsburg & Wood, J. Chem. Phys. 37, 798 (1962); Donev,
    Torquato & Stillinger, PRE 71, 011105 (2005) for jammed disordered packings;
    Donev et al., PRE 75, 051304 (2007), Eq. (30)): near φ_J the backbone is trapped
    in a jamming polytope whose volume scales like δ^{N_f}, so

    .. math:: p \approx \frac{C}{1 - \phi/\phi_J}, \qquad
              C \approx d\,\Bigl(1 - \frac{N_r}{N}\Bigr)

    for disks and spheres: the polytope has N_f = d (N − N_r − 1) dimensions
    (global translation excluded; the kinetic temperature of a run with zero total
    momentum has the same d (N − 1) factor, so a crystal gives C = d exactly).
    Rattlers (``N_r`` of them) count in N but sit in cages that do not close at φ_J,
    so as ε → 0 each adds O(1) to pV/kT instead of ~ d/(1 − φ/φ_J).  At finite ε two
    small effects of opposite sign remain (measured, docs/md.md): rattler cages only a
    few ε wide make the rattlers partly caged (+1–5 % on N C for N = 100 disks), and
    pairs of the backbone that are not in contact but closer than ~ε (near contacts)
    cut the polytope, so the backbone alone gives C ≈ 0.95–0.97 d at ε = 10⁻³–10⁻⁴,
    approaching d slowly.  A state whose rattlers are frozen (``mobile`` excluding
    them) has N = N − N_r and ``c_expected`` = d.

    φ_J matters at small ε: with φ_J = φ_s, the packing fraction of a state at finite
    pressure p_s, the true gap is ε + ~C/p_s, and C is biased low by a relative
    ~d/(p_s ε) (2 % at p_s = 10⁶, ε = 10⁻⁴); ``p_state`` removes it.  The fit of
    1/p = (1 − φ/φ_J*)/C* (linear in φ, root φ_J*) assumes C independent of ε; since
    C creeps up as ε → 0, φ_J* comes out slightly low (~10⁻⁶ relative here).  At
    large ε the particles may leave the jamming basin (rearrange into a denser
    packing: p drifts down during the run; see ``drift_z``).  For
    ellipses/ellipsoids d_f is larger and hypostatic packings violate the scaling
    (Donev et al. 2007, Sec. VII.C): ``c_expected`` is then None.

    Parameters
    ----------
    state : Packing or MDEngine
        The jammed (or nearly jammed) configuration, periodic; it is not modified.
        ``generate_packing`` returns a Packing with no frozen particle, whose backbone
        contacts give the rattlers.
    eps : float or sequence of float
        Relative expansions ε, each in (0, 1): φ = φ_J (1 − ε).
    phi_j : float, optional
        Jamming packing fraction; default the packing fraction φ_s of ``state``.  It
        must satisfy φ_J (1 − ε) ≤ φ_s for every ε (particles are only shrunk).
    p_state : float, optional
        Reduced pressure of ``state`` (e.g. ``stats["pressure_final"]`` of
        ``generate_packing``); instead of ``phi_j``, sets φ_J = φ_s / (1 − c/p_state),
        the free-volume extrapolation from the state itself, with c = ``c_expected``
        (d when the rattlers are unknown).  This removes the ~d/(p_state ε) bias.
    collisions : int
        Measured collisions per mobile particle, per ε.
    equilibration : int
        Collisions per mobile particle before the measurement (the cages widen from
        the jammed-state configuration in a few collisions).
    blocks : int
        Number of cycles of the measurement; the standard error of p is the scatter
        of the block pressures / sqrt(blocks) (≥ 2).
    mobile : (N,) bool array, optional
        Particles that move; default those not frozen in ``state``.  Pass
        ``np.ones(N, bool)`` to release particles frozen in the input (e.g. rattlers
        frozen for the certifier), so that they rattle as in the MD that made it.
    rattlers : (N,) bool array or index array, optional
        Rattlers of the state, for ``c_expected``.  Default: the mobile particles in
        no contact of ``state.contacts`` (a Packing with contacts, as returned by
        ``generate_packing``); unknown (None) otherwise.
    kT : float
        Temperature (p is independent of it for hard particles; it sets the time scale).
    rng : numpy.random.Generator, int or None
        Seeds the velocities.

    Returns
    -------
    dict
        ``eps``, ``phi``, ``p``, ``p_err``, ``C``, ``C_err`` ((K,) arrays, one per ε);
        ``phi_j`` (used), ``phi_state``, ``dim``, ``n_mobile``, ``n_rattlers`` (or
        None), ``c_expected`` = d (1 − N_r/N) (None if unknown or not disks/spheres),
        ``collisions`` (per ε), ``t`` (MD time per ε), ``p_blocks`` ((K, blocks)
        pressures of the measurement cycles), ``drift`` (relative change of p from the
        first to the second half of the blocks) and ``drift_z`` (that change in
        standard errors; |drift_z| ≳ 4 means the state left its jamming basin
        during the run, i.e. rearranged to a denser one), and from the weighted fit of
        1/p = (1 − φ/φ_J*)/C*: ``phi_j_fit``, ``phi_j_fit_err``, ``c_fit``,
        ``c_fit_err``, ``chi2_fit`` (χ² per degree of freedom; None with < 2 ε), and
        ``C_refit`` = p (1 − φ/φ_J*).

    Examples
    --------
    >>> packing, contacts, forces, stats = generate_packing(
    ...     100, 2, mixture="binary", target_pressure=1e6, rng=1)      # doctest: +SKIP
    >>> eos = equation_of_state(packing, [1e-3, 3e-4], collisions=2000,
    ...                         p_state=stats["pressure_final"], rng=0)  # doctest: +SKIP
    >>> eos["C"], eos["c_expected"]          # ≈ [1.81, 1.85], 1.86    # doctest: +SKIP
    """
    try:
        eps_arr = None if isinstance(eps, str) else np.atleast_1d(np.asarray(eps, dtype=float))
    except (TypeError, ValueError):
        eps_arr = None
    if eps_arr is None or eps_arr.ndim != 1 or eps_arr.size == 0:
        raise _fail("eps", "must be a non-empty 1-D sequence of floats in (0, 1)", eps)
    for e in eps_arr:
        if not (0.0 < e < 1.0):
            raise _fail("eps", "must be in (0, 1)", float(e))
    collisions = _int_arg("collisions", collisions, 1)
    equilibration = _int_arg("equilibration", equilibration, 0)
    blocks = _int_arg("blocks", blocks, 2)
    if not (isinstance(kT, numbers.Real) and np.isfinite(kT) and kT > 0):
        raise _fail("kT", "must be positive and finite", kT)

    dim, x, a, orient, box, frozen, mass, skin, contacts = _base_state(state)
    n = x.shape[0]
    if box is None:
        raise ValueError("equation_of_state: state must be periodic (a box is needed for "
                         "the pressure; got box=None)")
    if mobile is None:
        mob = ~np.asarray(frozen, bool)
    else:
        mob = np.asarray(mobile)
        if mob.shape != (n,) or not (mob.dtype == bool or np.all(np.isin(mob, (0, 1)))):
            raise _fail("mobile", f"must be a boolean array of shape ({n},)",
                        getattr(mob, "shape", mob))
        mob = mob.astype(bool)
    n_mob = int(mob.sum())
    if n_mob == 0:
        raise _fail("mobile", "selects no particle", int(n_mob))

    if rattlers is not None:
        r = np.asarray(rattlers)
        if r.dtype == bool:
            if r.shape != (n,):
                raise _fail("rattlers", f"as a mask must have shape ({n},)", r.shape)
            rat = r.copy()
        else:
            if r.size and (not np.issubdtype(r.dtype, np.integer) or r.min() < 0
                           or r.max() >= n):
                raise _fail("rattlers", f"as indices must be integers in [0, {n})",
                            r.tolist()[:5])
            rat = np.zeros(n, bool)
            rat[r.astype(np.int64)] = True
        rat &= mob
    elif contacts is not None:
        touched = np.zeros(n, bool)
        for c in contacts:
            touched[c[0]] = touched[c[1]] = True
        rat = mob & ~touched
    else:
        rat = None
    n_rat = None if rat is None else int(rat.sum())
    spheres = bool(np.all(np.abs(a - a[:, :1]) <= EOS_SPHERE_RTOL * a[:, :1]))
    c_expected = dim * (1.0 - n_rat / n_mob) if (n_rat is not None and spheres) else None

    phi_s = float(particle_volumes(dim, a).sum() / abs(np.linalg.det(box)))
    if p_state is not None:
        if phi_j is not None:
            raise _fail("p_state", "cannot be combined with phi_j", p_state)
        c0 = dim if c_expected is None else c_expected
        if not (isinstance(p_state, numbers.Real) and np.isfinite(p_state) and p_state > c0):
            raise _fail("p_state", f"must be finite and > {c0:g}", p_state)
        phi_j = phi_s / (1.0 - c0 / float(p_state))
    if phi_j is None:
        phi_j = phi_s
    else:
        if not (isinstance(phi_j, numbers.Real) and 0.0 < phi_j < 1.0):
            raise _fail("phi_j", "must be in (0, 1)", phi_j)
        phi_j = float(phi_j)
        worst = float(eps_arr.min())
        if phi_j * (1.0 - worst) > phi_s * (1.0 + EOS_PHI_SLACK):
            raise _fail("eps", f"must be >= {1.0 - phi_s / phi_j:.3g} with phi_j = "
                        f"{phi_j:.10g} > the state's packing fraction {phi_s:.10g} "
                        "(particles are only shrunk)", worst)

    rng = np.random.default_rng(rng)
    per_cycle = COLLISIONS_PER_CYCLE * n_mob
    K = eps_arr.size
    out = {k: np.zeros(K) for k in ("phi", "p", "p_err", "t")}
    p_blocks = np.zeros((K, blocks))
    drift = np.zeros(K)
    drift_z = np.zeros(K)
    ncoll = np.zeros(K, dtype=np.int64)
    for k, e in enumerate(eps_arr):
        scale = (phi_j * (1.0 - e) / phi_s) ** (1.0 / dim)
        vel = rng.normal(size=(n, dim))
        om = rng.normal(size=(n,) if dim == 2 else (n, 3))
        kw = {} if skin is None else {"skin": skin}
        eng = MDEngine(dim, x, a * scale, orient, box=box, frozen=~mob, velocities=vel,
                       omegas=om, mass=mass, **kw)
        eng.thermostat(kT)
        left = equilibration * n_mob
        while left > 0:
            res = eng.run_cycle(min(per_cycle, left), g=0.0)
            if res["status"] == ST_EMPTY or res["collisions"] == 0:
                raise RuntimeError(f"equation_of_state: no collisions at eps = {e!r}")
            left -= res["collisions"]
            eng.thermostat(kT)
        T = eng.temperature()
        per_block = max(collisions * n_mob // blocks, 1)
        vir = np.zeros(blocks)
        tb = np.zeros(blocks)
        for b in range(blocks):
            res = eng.run_cycle(per_block, g=0.0)
            if res["status"] == ST_EMPTY or res["collisions"] == 0:
                raise RuntimeError(f"equation_of_state: no collisions at eps = {e!r}")
            vir[b], tb[b] = res["virial"], res["t"]
            ncoll[k] += res["collisions"]
        pb = np.array([reduced_pressure(vir[b], dim, n_mob, T, tb[b]) for b in range(blocks)])
        p_blocks[k] = pb
        h1, h2 = pb[: blocks // 2], pb[blocks // 2:]
        se = np.sqrt(h1.var(ddof=1) / h1.size + h2.var(ddof=1) / h2.size) if blocks >= 4 else 0.0
        drift[k] = (h2.mean() - h1.mean()) / pb.mean()
        drift_z[k] = (h2.mean() - h1.mean()) / se if se > 0 else 0.0
        out["p"][k] = reduced_pressure(vir.sum(), dim, n_mob, T, tb.sum())
        out["p_err"][k] = pb.std(ddof=1) / np.sqrt(blocks)
        out["t"][k] = tb.sum()
        out["phi"][k] = eng.packing_fraction()
    gap = 1.0 - out["phi"] / phi_j
    result = {"eps": eps_arr.copy(), "phi": out["phi"], "p": out["p"], "p_err": out["p_err"],
              "C": out["p"] * gap, "C_err": out["p_err"] * gap, "phi_j": phi_j,
              "phi_state": phi_s, "dim": dim, "n_mobile": n_mob, "n_rattlers": n_rat,
              "c_expected": c_expected, "collisions": ncoll, "t": out["t"], "p_blocks": p_blocks,
              "drift": drift, "drift_z": drift_z,
              "phi_j_fit": None, "phi_j_fit_err": None, "c_fit": None, "c_fit_err": None,
              "chi2_fit": None, "C_refit": None}
    if K >= 2 and np.all(out["p_err"] > 0):
        y = 1.0 / out["p"]
        sy = out["p_err"] / out["p"] ** 2
        A0, B0, cov, chi2 = _weighted_line(out["phi"], y, sy)
        # 1/p = 1/C* − φ/(C* φ_J*): C* = 1/A0, φ_J* = −A0/B0
        pj = -A0 / B0
        gpj = np.array([-1.0 / B0, A0 / B0**2])
        result["phi_j_fit"] = float(pj)
        result["phi_j_fit_err"] = float(np.sqrt(gpj @ cov @ gpj))
        result["c_fit"] = float(1.0 / A0)
        result["c_fit_err"] = float(np.sqrt(cov[0, 0]) / A0**2)
        result["chi2_fit"] = chi2
        result["C_refit"] = out["p"] * (1.0 - out["phi"] / pj)
    return result
