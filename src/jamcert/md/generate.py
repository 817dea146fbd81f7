"""Jammed packings by Lubachevsky–Stillinger compression: `generate_packing`.

Protocol (Donev et al. 2007, Sec. I.A; Donev, Torquato & Stillinger, J. Comput. Phys.
202, 737 (2005)):

1. random non-overlapping start at low density in a periodic box (random sequential
   placement of bounding spheres), random orientations, Maxwell velocities at kT = 1;
2. compression in cycles: the dimensionless growth rate κ = g · D̄ / v_th (D̄ the mean
   particle diameter, v_th = sqrt(kT/m)) starts at ``growth_rate`` and is slowed down as
   κ = max(final_growth_rate, growth_rate · sqrt(p_slow / p)) once the reduced
   pressure p exceeds ``p_slow``; velocities are rescaled to kT = 1 after every cycle;
3. stop at ``target_pressure`` (or ``target_density``);
4. a fixed-density run (g = 0) at the final state records collision counts and momentum
   transfer per pair: contacts, rattlers and forces (:mod:`jamcert.md.network`).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from ..geometry.contacts import remove_rattlers
from ..io import atomic_write
from ..packing import Packing
from . import network
from ._kernels import ST_COUNT, ST_EMPTY, ST_EVENTS, ST_TIME
from .engine import MDEngine, particle_volumes

#: Size ratio and number fraction of large particles of the binary mixture, as in the
#: paper's disordered packings (1 : 1.4, one third large; Donev et al. 2007 Sec. VI).
BINARY_SIZE_RATIO = 1.4
BINARY_LARGE_FRACTION = 1.0 / 3.0

#: Packing fraction of the random start; low enough for random placement of bounding
#: spheres to succeed quickly even for aspect ratios ~4.
START_DENSITY = 0.05

#: Collisions per mobile particle in one compression cycle (between thermostat and
#: growth-rate updates) and a cap on the relative growth per cycle.
COLLISIONS_PER_CYCLE = 10
MAX_GROWTH_PER_CYCLE = 0.05

#: Default growth-rate schedule (dimensionless κ = g D̄ / v_th): fast at low pressure
#: (suppresses crystallisation), slowed to κ_final near jamming (local relaxation).
DEFAULT_GROWTH_RATE = 0.03
DEFAULT_FINAL_GROWTH_RATE = 2e-3
P_SLOW = 20.0

#: Collisions per mobile particle of the fixed-density run that measures the contact
#: network; with contacts colliding ~p times more often than other pairs, a few
#: hundred per particle separate them cleanly at p ≥ 1e5 and give the weakest contacts
#: (forces ~1e-2 of the mean) a few collisions each.
FINAL_COLLISIONS_PER_PARTICLE = 500

#: Seconds of wall time between checkpoints.
CHECKPOINT_INTERVAL = 30.0


def make_semiaxes(n, dim, *, semiaxes=None, ratio=1.0, beta=0.5, mixture="mono", rng=None):
    """Semiaxes (N, d) of the small particles' shape 1 : α (2D) or 1 : α^β : α (3D).

    The smallest semiaxis of a small particle is 1; large particles of a binary mixture
    are 1.4× larger (the first ``round(N/3)`` of a random permutation).
    """
    if semiaxes is not None:
        a = np.asarray(semiaxes, dtype=float)
        base = np.broadcast_to(a, (n, dim)).astype(float).copy() if a.ndim == 1 else a.copy()
        if base.shape != (n, dim):
            raise ValueError(f"generate_packing: semiaxes must have shape ({dim},) or "
                             f"({n}, {dim}) (got {a.shape})")
    else:
        if not ratio >= 1.0:
            raise ValueError(f"generate_packing: ratio must be >= 1 (got {ratio!r})")
        one = np.array([ratio, 1.0]) if dim == 2 else np.array([ratio, ratio**beta, 1.0])
        base = np.tile(one, (n, 1))
    if mixture == "binary":
        rng = np.random.default_rng(rng)
        large = rng.permutation(n)[: int(round(BINARY_LARGE_FRACTION * n))]
        base[large] *= BINARY_SIZE_RATIO
    elif mixture != "mono":
        raise ValueError(f"generate_packing: mixture must be 'mono' or 'binary' (got {mixture!r})")
    return base


def random_orientations(n, dim, rng):
    if dim == 2:
        return rng.uniform(0.0, 2.0 * np.pi, n)
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return np.where(q[:, :1] < 0, -q, q)


def random_start(semiaxes, box, rng, density=START_DENSITY, max_sweeps=200):
    """Random centres with non-overlapping bounding spheres at packing fraction ``density``.

    Returns the centres and the scale s applied to ``semiaxes``.
    """
    from scipy.spatial import cKDTree

    n, d = semiaxes.shape
    V = abs(np.linalg.det(box))
    s = (density * V / particle_volumes(d, semiaxes).sum()) ** (1.0 / d)
    rb = semiaxes.max(axis=1) * s
    frac = rng.uniform(size=(n, d))
    orth = np.allclose(box, np.diag(np.diag(box)))
    for _ in range(max_sweeps):
        pos = frac @ box
        if orth:
            tree = cKDTree(np.mod(pos, np.diag(box)), boxsize=np.diag(box))
            pairs = tree.query_pairs(2.0 * rb.max(), output_type="ndarray")
            if pairs.size:
                dv = pos[pairs[:, 1]] - pos[pairs[:, 0]]
                dv -= np.rint(dv / np.diag(box)) * np.diag(box)
                dist = np.linalg.norm(dv, axis=1)
                bad = pairs[dist < rb[pairs[:, 0]] + rb[pairs[:, 1]]]
            else:
                bad = pairs
        else:
            from ..geometry.contacts import candidate_pairs

            p = Packing(d, pos, semiaxes * s, np.zeros(n) if d == 2 else np.tile([1.0, 0, 0, 0], (n, 1)),
                        box=box)
            i, j, img = candidate_pairs(p, margin=0.0)
            bad = np.stack([i, j], axis=1)
        if bad.size == 0:
            return frac @ box, s
        redo = np.unique(bad[:, 1])
        frac[redo] = rng.uniform(size=(redo.size, d))
    raise RuntimeError("random_start: could not place the particles without overlap")


class _Progress:
    def __init__(self, enabled):
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, coll, p, phi, force=False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.5:
            return
        self.last = now
        el = now - self.t0
        rate = coll / el if el > 0 else 0.0
        phis = f"{phi:.5f}" if phi is not None else "  -  "
        sys.stderr.write(f"\r[md] {coll:>11d} coll  {rate:9.3g} coll/s  p = {p:9.3g}  "
                         f"phi = {phis}  {el:7.1f} s")
        sys.stderr.flush()

    def close(self):
        if self.enabled:
            sys.stderr.write("\n")
            sys.stderr.flush()


def mean_diameter(semiaxes):
    """Mean over particles of 2 × the geometric mean of the semiaxes."""
    a = np.asarray(semiaxes, dtype=float)
    return float(2.0 * np.exp(np.log(a).mean(axis=1)).mean())


def reduced_pressure(virial, dim, n_mobile, kT, t):
    """Reduced pressure p = PV/(N kT) = 1 + Σ J n·r_AB / (d N kT t) of a run of length t.

    ``virial`` is the collision virial Σ J n·r_AB of the run (``MDEngine.run_cycle``),
    N the number of mobile particles; NaN if t, N or kT is not positive.
    """
    if not (t > 0 and n_mobile > 0 and kT > 0):
        return np.nan
    return 1.0 + virial / (dim * n_mobile * kT * t)


def compress(engine, *, target_pressure=1e6, target_density=None,
             growth_rate=DEFAULT_GROWTH_RATE, final_growth_rate=DEFAULT_FINAL_GROWTH_RATE,
             max_collisions=None, max_cycles=None, progress=False, checkpoint=None,
             state=None, extra_checkpoint=None):
    """Lubachevsky–Stillinger compression of ``engine`` until the target pressure.

    Returns a dict of statistics: ``pressure`` (last cycle), ``collisions``,
    ``cycles``, ``converged``, ``history`` ((cycles, 4) array of [collisions, p, φ, κ]).
    """
    st = {"cycle": 0, "p": 1.0, "collisions": 0} if state is None else dict(state)
    hist = list(st.get("history", []))
    n_mob = int((~engine.frozen).sum())
    per_cycle = max(COLLISIONS_PER_CYCLE * n_mob, 10)
    bar = _Progress(progress)
    last_ck = time.perf_counter()
    converged = False
    while True:
        p = st["p"]
        phi = engine.packing_fraction()
        if p >= target_pressure or (target_density is not None and phi is not None
                                    and phi >= target_density):
            converged = True
            break
        if max_collisions is not None and st["collisions"] >= max_collisions:
            break
        if max_cycles is not None and st["cycle"] >= max_cycles:
            break
        engine.thermostat(1.0)
        kappa = growth_rate if p < P_SLOW else max(final_growth_rate,
                                                    growth_rate * np.sqrt(P_SLOW / p))
        g = kappa / mean_diameter(engine.a)  # v_th = 1 at kT = 1, m = 1
        t_stop = MAX_GROWTH_PER_CYCLE / g
        et0 = engine.temperature()
        res = engine.run_cycle(per_cycle, g=g, t_stop=t_stop)
        et1 = engine.temperature()
        T = 0.5 * (et0 + et1)
        if res["t"] > 0 and n_mob > 0 and T > 0:
            p = reduced_pressure(res["virial"], engine.dim, n_mob, T, res["t"])
        st["p"] = float(p)
        st["cycle"] += 1
        st["collisions"] += res["collisions"]
        phi = engine.packing_fraction()
        hist.append([st["collisions"], p, np.nan if phi is None else phi, kappa])
        bar.update(st["collisions"], p, phi)
        if res["collisions"] == 0 and res["status"] == ST_EMPTY:
            break  # nothing can move
        if checkpoint is not None and time.perf_counter() - last_ck > CHECKPOINT_INTERVAL:
            st["history"] = hist
            save_checkpoint(checkpoint, engine, st, extra_checkpoint)
            last_ck = time.perf_counter()
    bar.update(st["collisions"], st["p"], engine.packing_fraction(), force=True)
    bar.close()
    st["history"] = hist
    return {"pressure": st["p"], "collisions": st["collisions"], "cycles": st["cycle"],
            "converged": converged, "history": np.array(hist).reshape(-1, 4), "state": st}


def save_checkpoint(path, engine, st, extra=None):
    """Write the engine state and protocol counters to ``path`` (npz, atomic)."""
    arrays = {f"engine_{k}": v for k, v in engine.state_dict().items()}
    arrays["proto_cycle"] = np.array(st["cycle"])
    arrays["proto_p"] = np.array(st["p"])
    arrays["proto_collisions"] = np.array(st["collisions"])
    arrays["proto_history"] = np.array(st.get("history", []), dtype=float).reshape(-1, 4)
    for k, v in (extra or {}).items():
        arrays[f"extra_{k}"] = np.asarray(v)
    with atomic_write(path, "wb") as fh:
        np.savez(fh, **arrays)


def load_checkpoint(path):
    z = np.load(path, allow_pickle=False)
    eng = {k[len("engine_"):]: z[k] for k in z.files if k.startswith("engine_")}
    st = {"cycle": int(z["proto_cycle"]), "p": float(z["proto_p"]),
          "collisions": int(z["proto_collisions"]),
          "history": [list(r) for r in z["proto_history"]]}
    extra = {k[len("extra_"):]: z[k] for k in z.files if k.startswith("extra_")}
    return eng, st, extra


def measure_network(engine, *, n_collisions=None, kT=1.0):
    """Fixed-density run at the current state: contacts, rattlers, forces.

    Returns
    -------
    dict with ``i, j, image`` (all contacts before rattler removal), ``counts``,
    ``f_euclid`` (time-averaged momentum transfer per contact), ``rattlers`` (bool N),
    ``keep`` (contacts among non-rattlers), ``pressure`` (from this run), ``t``.
    """
    n_mob = int((~engine.frozen).sum())
    if n_collisions is None:
        n_collisions = FINAL_COLLISIONS_PER_PARTICLE * max(n_mob, 1)
    engine.thermostat(kT)
    engine.logging = True
    engine.take_log()
    done = 0
    t_total = 0.0
    virial = 0.0
    T0 = engine.temperature()
    while done < n_collisions:
        res = engine.run_cycle(n_collisions - done, g=0.0)
        done += res["collisions"]
        t_total += res["t"]
        virial += res["virial"]
        if res["status"] == ST_EMPTY or (res["collisions"] == 0
                                         and res["status"] in (ST_COUNT, ST_TIME, ST_EVENTS)):
            break
    engine.logging = False
    log_i, log_f = engine.take_log()
    centers = engine.wrapped_centers()
    engine._arr["x"][...] = centers
    pairs, img, counts, impulse = network.aggregate_collisions(log_i, log_f, centers,
                                                               engine.box)
    sel = network.split_by_count_gap(counts)
    ci, cj, cimg = pairs[sel, 0], pairs[sel, 1], img[sel]
    f_e = impulse[sel] / t_total if t_total > 0 else impulse[sel]
    rattlers, keep = remove_rattlers(engine.n, engine.dim, ci, cj, engine.frozen)
    p = reduced_pressure(virial, engine.dim, n_mob, T0, t_total)
    cnt_sorted = np.sort(counts)[::-1]
    return {"i": ci, "j": cj, "image": cimg, "counts": counts[sel], "f_euclid": f_e,
            "rattlers": rattlers, "keep": keep, "pressure": float(p), "t": t_total,
            "collisions": done, "count_gap": (float(counts[sel].min()) if sel.any() else None,
                                              float(counts[~sel].max()) if (~sel).any() else None),
            "n_pairs_seen": int(counts.size), "counts_sorted": cnt_sorted}


def engine_packing(engine, contacts=None):
    """The engine's current configuration as a :class:`~jamcert.packing.Packing`."""
    return Packing(engine.dim, engine.wrapped_centers(), engine.a.copy(), engine.orientations,
                   box=engine.box, frozen=engine.frozen.copy(), contacts=contacts)


def network_result(engine, net, *, check=True):
    """Packing with backbone contacts, PW-scaled forces (mean 1) and agreement stats."""
    keep = net["keep"]
    ci, cj, cimg = net["i"][keep], net["j"][keep], net["image"][keep]
    contacts = [(int(a), int(b), tuple(int(v) for v in n)) for a, b, n in zip(ci, cj, cimg)]
    packing = engine_packing(engine, contacts=contacts if contacts else None)
    f_e = net["f_euclid"][keep]
    if len(contacts):
        scale = network.pw_force_scale(packing, ci, cj, cimg)
        f = f_e / scale
        f = f / f.mean()
    else:
        f = np.zeros(0)
    stats = {}
    if check and len(contacts):
        stats.update(network.self_stress_agreement(packing, f))
    return packing, contacts, f, stats


def generate_packing(n, dim, *, semiaxes=None, ratio=1.0, beta=0.5, mixture="mono",
                     target_pressure=1e6, target_density=None, rng=None, progress=False,
                     checkpoint=None, resume=False, max_collisions=None,
                     growth_rate=DEFAULT_GROWTH_RATE,
                     final_growth_rate=DEFAULT_FINAL_GROWTH_RATE, box=None,
                     final_collisions=None, check=True):
    """Generate a jammed packing by Lubachevsky–Stillinger compression.

    Parameters
    ----------
    n : int
        Number of particles.
    dim : int
        2 or 3.
    semiaxes : (d,) or (N, d) array, optional
        Explicit shapes (overrides ``ratio``/``beta``).
    ratio : float
        Aspect ratio α ≥ 1: ellipses 1 : α, ellipsoids 1 : α^β : α (α = 1: disks/spheres).
    beta : float
        Exponent of the middle semiaxis (3D); 0.5 gives self-dual ellipsoids.
    mixture : {"mono", "binary"}
        Binary: one third of the particles 1.4× larger.
    target_pressure : float
        Stop when the reduced pressure p = PV/(NkT) exceeds this (1e6–1e9 typical).
    target_density : float, optional
        Stop earlier at this packing fraction.
    rng : numpy.random.Generator, int or None
    progress : bool
        Progress line on stderr (collisions/s, pressure, density).
    checkpoint : path, optional
        npz file written atomically every ``CHECKPOINT_INTERVAL`` s of compression.
    resume : bool
        Continue from ``checkpoint`` if it exists.
    max_collisions : int, optional
        Stop the compression after this many collisions (``stats["converged"]`` False).
    growth_rate, final_growth_rate : float
        Dimensionless growth rates κ = g D̄ / v_th of the schedule (module docstring).
    box : (d, d) array, optional
        Lattice vectors (rows); default a square/cube holding the particles at unit
        packing fraction of the input shapes (the final scale then sets the size).
    final_collisions : int, optional
        Collisions of the fixed-density measurement run (default 500 per particle).
    check : bool
        Compare the forces with the rigidity matrix (dense SVD for M ≤ ``MD_DENSE_SVD_MAX``).

    Returns
    -------
    packing : Packing
        Final configuration, with the backbone contacts (rattlers removed) attached.
    contacts : list of (i, j, image)
    forces : (M,) float array
        PW-scaled forces, mean 1, one per contact.
    stats : dict
        ``phi``, ``pressure`` (compression end), ``pressure_final`` (measurement run),
        ``z_mean`` (backbone mean coordination), ``rattlers``, ``n_rattlers``,
        ``collisions``, ``collision_rate``, ``wall_time``, ``residual``,
        ``residual_rel``, ``correlation``, ``converged``, ``history``.
    """
    if dim not in (2, 3):
        raise ValueError(f"generate_packing: dim must be 2 or 3 (got {dim!r})")
    n = int(n)
    if n < 2:
        raise ValueError(f"generate_packing: n must be >= 2 (got {n!r})")
    t_start = time.perf_counter()
    rng = np.random.default_rng(rng)
    base = make_semiaxes(n, dim, semiaxes=semiaxes, ratio=ratio, beta=beta, mixture=mixture,
                         rng=rng)
    if box is None:
        L = particle_volumes(dim, base).sum() ** (1.0 / dim)
        box = np.eye(dim) * L
    box = np.asarray(box, dtype=float)
    centers, s = random_start(base, box, rng)
    orient = random_orientations(n, dim, rng)
    vel = rng.normal(size=(n, dim))
    om = rng.normal(size=(n,) if dim == 2 else (n, 3))
    engine = MDEngine(dim, centers, base * s, orient, box=box, velocities=vel, omegas=om)
    engine.thermostat(1.0)
    state = None
    if resume and checkpoint is not None and os.path.exists(checkpoint):
        eng, state, _ = load_checkpoint(checkpoint)
        engine.load_state(eng)
    comp = compress(engine, target_pressure=target_pressure, target_density=target_density,
                    growth_rate=growth_rate, final_growth_rate=final_growth_rate,
                    max_collisions=max_collisions, progress=progress, checkpoint=checkpoint,
                    state=state)
    if checkpoint is not None:
        save_checkpoint(checkpoint, engine, comp["state"])
    t_comp = time.perf_counter() - t_start
    net = measure_network(engine, n_collisions=final_collisions)
    packing, contacts, forces, agree = network_result(engine, net, check=check)
    rat = net["rattlers"]
    mob = ~rat
    m = len(contacts)
    wall = time.perf_counter() - t_start
    ncoll = comp["collisions"] + net["collisions"]
    stats = {
        "phi": engine.packing_fraction(),
        "pressure": comp["pressure"],
        "pressure_final": net["pressure"],
        "z_mean": 2.0 * m / max(int(mob.sum()), 1),
        "rattlers": np.flatnonzero(rat),
        "n_rattlers": int(rat.sum()),
        "n_contacts": m,
        "collisions": ncoll,
        "collision_rate": ncoll / wall if wall > 0 else None,
        "wall_time": wall,
        "compression_time": t_comp,
        "converged": comp["converged"],
        "history": comp["history"],
        "count_gap": net["count_gap"],
        "residual": agree.get("residual"),
        "residual_rel": agree.get("residual_rel"),
        "correlation": agree.get("correlation"),
        "sigma_min": agree.get("sigma_min"),
        "totals": dict(engine.totals),
    }
    return packing, contacts, forces, stats
