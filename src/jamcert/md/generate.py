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
import secrets
import sys
import time

import numpy as np

from ..errors import GenerationInterrupted
from ..geometry.contacts import remove_rattlers
from ..packing import Packing
from ..tolerances import MD_CONTACT_NETWORK_MIN_PRESSURE
from . import network
from ._kernels import ST_COUNT, ST_EMPTY, ST_EVENTS, ST_TIME
from .checkpoint import check_resume, code_version, load_checkpoint, save_checkpoint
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

#: Beyond this pressure the packing is locked in its jamming basin (cages ~ d/p of a
#: diameter; φ is within ~1e-4 of φ_J) and the growth rate speeds up again as
#: κ = final · sqrt(p / P_LOCK), up to ``growth_rate``.  Collisions per decade of
#: pressure scale as 1/κ (LS at constant κ: ≈ 1.9e3 per particle per decade for 500
#: spheres at κ = 2e-3), while κ ≪ 1 keeps each cage near equilibrium (it shrinks by
#: κ of its width per collision), so the fast end costs no density.  Measured in
#: docs/md.md (φ_J and collisions per particle, several seeds).  ``inf``: the old
#: schedule (κ stays at ``final_growth_rate``).
P_LOCK = 1e4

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
    def __init__(self, enabled, coll0=0):
        self.enabled = enabled
        self.t0 = time.perf_counter()
        self.last = 0.0
        self.coll0 = coll0  # collisions of a resumed state: not part of this run's rate

    def update(self, coll, p, phi, force=False):
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self.last < 0.5:
            return
        self.last = now
        el = now - self.t0
        rate = (coll - self.coll0) / el if el > 0 else 0.0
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


def growth_kappa(p, growth_rate=DEFAULT_GROWTH_RATE, final_growth_rate=DEFAULT_FINAL_GROWTH_RATE,
                 p_lock=None):
    """Dimensionless growth rate κ of the schedule at reduced pressure p.

    κ = growth_rate below ``P_SLOW``; max(final, growth_rate sqrt(P_SLOW/p)) up to
    ``P_LOCK`` (slow: local relaxation sets φ_J there); beyond, min(growth_rate,
    final sqrt(p/P_LOCK)) (the locked packing is compressed fast to its target).
    """
    p_lock = P_LOCK if p_lock is None else p_lock
    if p < P_SLOW:
        return growth_rate
    if p < p_lock:
        return max(final_growth_rate, growth_rate * np.sqrt(P_SLOW / p))
    return max(final_growth_rate, min(growth_rate, final_growth_rate * np.sqrt(p / p_lock)))


def compress(engine, *, target_pressure=1e6, target_density=None,
             growth_rate=DEFAULT_GROWTH_RATE, final_growth_rate=DEFAULT_FINAL_GROWTH_RATE,
             max_collisions=None, max_cycles=None, max_time=None, progress=False,
             checkpoint=None, state=None, parameters=None, should_stop=None):
    """Lubachevsky–Stillinger compression of ``engine`` until the target pressure.

    Parameters
    ----------
    max_collisions : int, optional
        Budget of compression collisions, counted from the start of the run (a resumed
        state brings its count): the last cycle is shortened to end exactly there.
    max_time : float, optional
        Budget of wall seconds of this call, checked between cycles (one cycle may end
        after it).
    checkpoint : path, optional
        Written every ``CHECKPOINT_INTERVAL`` s, at the end, and on a stop request; it
        always holds a state between two *full* cycles (before a budget-shortened last
        cycle), so resuming it continues the uninterrupted run bit for bit.
    state : dict, optional
        Protocol counters of a checkpoint (:func:`jamcert.md.checkpoint.load_checkpoint`).
    parameters : dict, optional
        The run's parameters, stored in the checkpoint.
    should_stop : callable, optional
        Called between cycles; a true value (e.g. a signal number) writes the checkpoint
        and raises :class:`~jamcert.errors.GenerationInterrupted`.

    Returns
    -------
    dict
        ``pressure`` (last cycle), ``collisions``, ``cycles``, ``converged`` (a target
        reached), ``stop_reason`` (``"target"``, ``"max_collisions"``, ``"max_time"``,
        ``"max_cycles"`` or ``"stalled"``: nothing can move), ``history`` ((cycles, 4)
        array of [collisions, p, φ, κ]) and ``state`` (the counters, for a checkpoint).
    """
    st = {"cycle": 0, "p": 1.0, "collisions": 0, "wall_time": 0.0} if state is None else dict(state)
    hist = list(st.get("history", []))
    n_mob = int((~engine.frozen).sum())
    per_cycle = max(COLLISIONS_PER_CYCLE * n_mob, 10)
    bar = _Progress(progress, st["collisions"])
    t0 = last_ck = time.perf_counter()
    wall0 = float(st.get("wall_time", 0.0))

    def counters():
        st["history"] = hist
        st["wall_time"] = wall0 + time.perf_counter() - t0
        return st

    partial = False  # a cycle was shortened by the budget: the state left the full-cycle path
    while True:
        p = st["p"]
        phi = engine.packing_fraction()
        if p >= target_pressure or (target_density is not None and phi is not None
                                    and phi >= target_density):
            reason = "target"
            break
        signum = should_stop() if should_stop is not None else None
        if signum:
            bar.close()
            if checkpoint is not None:
                save_checkpoint(checkpoint, engine, counters(), parameters)
            raise GenerationInterrupted(
                f"generate_packing: stopped on request after cycle {st['cycle']} "
                f"({st['collisions']} collisions)", checkpoint=checkpoint,
                signum=signum if type(signum) is int else None,
                cycle=st["cycle"], collisions=st["collisions"], parameters=parameters)
        if max_collisions is not None and st["collisions"] >= max_collisions:
            reason = "max_collisions"
            break
        if max_cycles is not None and st["cycle"] >= max_cycles:
            reason = "max_cycles"
            break
        if max_time is not None and time.perf_counter() - t0 >= max_time:
            reason = "max_time"
            break
        n_cycle = per_cycle
        if max_collisions is not None and max_collisions - st["collisions"] < per_cycle:
            n_cycle = max_collisions - st["collisions"]
            if checkpoint is not None and not partial:  # a larger budget resumes from here
                save_checkpoint(checkpoint, engine, counters(), parameters)
            partial = True
        engine.thermostat(1.0)
        kappa = growth_kappa(p, growth_rate, final_growth_rate)
        g = kappa / mean_diameter(engine.a)  # v_th = 1 at kT = 1, m = 1
        t_stop = MAX_GROWTH_PER_CYCLE / g
        et0 = engine.temperature()
        res = engine.run_cycle(n_cycle, g=g, t_stop=t_stop)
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
            reason = "stalled"  # nothing can move
            break
        if (checkpoint is not None and not partial
                and time.perf_counter() - last_ck > CHECKPOINT_INTERVAL):
            save_checkpoint(checkpoint, engine, counters(), parameters)
            last_ck = time.perf_counter()
    bar.update(st["collisions"], st["p"], engine.packing_fraction(), force=True)
    bar.close()
    counters()
    if checkpoint is not None and not partial:
        save_checkpoint(checkpoint, engine, st, parameters)
    return {"pressure": st["p"], "collisions": st["collisions"], "cycles": st["cycle"],
            "converged": reason == "target", "stop_reason": reason,
            "history": np.array(hist).reshape(-1, 4), "state": st}


def measure_network(engine, *, n_collisions=None, kT=1.0, should_stop=None):
    """Fixed-density run at the current state: contacts, rattlers, forces.

    The run goes in chunks of ``COLLISIONS_PER_CYCLE`` · N collisions so that a stop
    request (``should_stop``, checked between chunks) is answered within one chunk; it
    raises :class:`~jamcert.errors.GenerationInterrupted` (the compression's checkpoint
    is the state to resume from).

    Returns
    -------
    dict with ``i, j, image`` (all contacts before rattler removal), ``counts``,
    ``f_euclid`` (time-averaged momentum transfer per contact), ``rattlers`` (bool N),
    ``keep`` (contacts among non-rattlers), ``pressure`` (from this run), ``t``.
    """
    n_mob = int((~engine.frozen).sum())
    if n_collisions is None:
        n_collisions = FINAL_COLLISIONS_PER_PARTICLE * max(n_mob, 1)
    chunk = max(COLLISIONS_PER_CYCLE * n_mob, 10)
    engine.thermostat(kT)
    engine.logging = True
    engine.take_log()
    done = 0
    t_total = 0.0
    virial = 0.0
    T0 = engine.temperature()
    while done < n_collisions:
        signum = should_stop() if should_stop is not None else None
        if signum:
            engine.logging = False
            raise GenerationInterrupted(
                f"generate_packing: stopped on request in the measurement run ({done} of "
                f"{n_collisions} collisions)", signum=signum if type(signum) is int else None)
        res = engine.run_cycle(min(chunk, n_collisions - done), g=0.0)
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
    contacts = [(int(a), int(b), tuple(int(v) for v in n)) for a, b, n in zip(ci, cj, cimg, strict=True)]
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


def run_parameters(n, dim, *, semiaxes, ratio, beta, mixture, seed, box, target_pressure,
                   target_density, growth_rate, final_growth_rate, final_collisions):
    """Every parameter that shapes a run (what a checkpoint stores and a resume repeats).

    Parameters that cannot matter are normalised away: ``beta`` in 2D or for α = 1,
    ``ratio``/``beta`` with explicit ``semiaxes`` (stored as their exact values).
    """
    explicit = semiaxes is not None
    return {
        "n": int(n), "dim": int(dim), "mixture": mixture,
        "semiaxes": np.asarray(semiaxes, dtype=float).tolist() if explicit else None,
        "ratio": None if explicit else float(ratio),
        "beta": None if explicit or dim == 2 or ratio == 1.0 else float(beta),
        "seed": seed, "box": None if box is None else np.asarray(box, dtype=float).tolist(),
        "target_pressure": float(target_pressure),
        "target_density": None if target_density is None else float(target_density),
        "growth_rate": float(growth_rate), "final_growth_rate": float(final_growth_rate),
        "final_collisions": None if final_collisions is None else int(final_collisions),
        "schedule": {"start_density": START_DENSITY, "collisions_per_cycle": COLLISIONS_PER_CYCLE,
                     "max_growth_per_cycle": MAX_GROWTH_PER_CYCLE, "p_slow": P_SLOW,
                     "p_lock": P_LOCK,
                     "final_collisions_per_particle": FINAL_COLLISIONS_PER_PARTICLE},
        "code_version": code_version(),
    }


def target_missed(comp, phi, target_pressure, target_density):
    """What a stopped compression missed: ``None`` when a target was reached."""
    if comp["converged"]:
        return None
    out = {"stop_reason": comp["stop_reason"], "pressure_target": float(target_pressure),
           "pressure_reached": float(comp["pressure"]),
           "pressure_factor_short": float(target_pressure / comp["pressure"])}
    if target_density is not None:
        out.update(density_target=float(target_density), density_reached=phi)
    return out


def generate_packing(n, dim, *, semiaxes=None, ratio=1.0, beta=0.5, mixture="mono",
                     target_pressure=1e6, target_density=None, rng=None, progress=False,
                     checkpoint=None, resume=False, force_resume=False, max_collisions=None,
                     max_time=None, growth_rate=DEFAULT_GROWTH_RATE,
                     final_growth_rate=DEFAULT_FINAL_GROWTH_RATE, box=None,
                     final_collisions=None, check=True, should_stop=None):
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
    rng : int, numpy.random.Generator or None
        An int is the seed; ``None`` draws one (``stats["seed"]``: the run can be repeated
        and resumed); a Generator gives an unrecorded seed (``None``).
    progress : bool
        Progress line on stderr (collisions/s, pressure, density).
    checkpoint : path, optional
        npz file written atomically every ``CHECKPOINT_INTERVAL`` s of compression, at
        its end and on a stop request (:mod:`jamcert.md.checkpoint`).
    resume : bool
        Continue from ``checkpoint`` if it exists.  Its parameters must equal this call's
        (:func:`run_parameters`), else :class:`~jamcert.errors.ResumeMismatchError`.
    force_resume : bool
        Accept changes of the parameters in ``checkpoint.OVERRIDABLE`` (targets, schedule,
        measurement length, code version); ``stats["resume_changes"]`` lists them.
    max_collisions : int, optional
        Budget of compression collisions (the whole run's, across resumes).
    max_time : float, optional
        Budget of compression wall seconds of this call (checked between cycles).
    growth_rate, final_growth_rate : float
        Dimensionless growth rates κ = g D̄ / v_th of the schedule (module docstring).
    box : (d, d) array, optional
        Lattice vectors (rows); default a square/cube holding the particles at unit
        packing fraction of the input shapes (the final scale then sets the size).
    final_collisions : int, optional
        Collisions of the fixed-density measurement run (default 500 per particle).
    check : bool
        Compare the forces with the rigidity matrix (dense SVD for M ≤ ``MD_DENSE_SVD_MAX``).
    should_stop : callable, optional
        Polled between cycles; a true value ends the run with the checkpoint written and
        :class:`~jamcert.errors.GenerationInterrupted` raised (the CLI's SIGINT/SIGTERM).

    Returns
    -------
    packing : Packing
        Final configuration, with the backbone contacts (rattlers removed) attached when
        ``stats["contact_network"]``.
    contacts : list of (i, j, image)
        Empty without a contact network.
    forces : (M,) float array
        PW-scaled forces, mean 1, one per contact.
    stats : dict
        ``phi``, ``pressure`` (compression end), ``pressure_final`` (measurement run;
        None when a budget stopped the compression), ``reached_target``, ``stop_reason``,
        ``target_missed`` (None, or what was missed and by how much), ``contact_network``
        (a target was reached and ``pressure_final`` ≥
        ``tolerances.MD_CONTACT_NETWORK_MIN_PRESSURE``: only then are ``z_mean``,
        ``n_contacts``, ``rattlers``, ``n_rattlers`` numbers, else None), ``seed``,
        ``parameters``, ``collisions`` (compression + measurement, cumulative over
        resumes), ``collision_rate``, ``wall_time``, ``compression_time``, ``residual``,
        ``residual_rel``, ``correlation``, ``history``.
    """
    if dim not in (2, 3):
        raise ValueError(f"generate_packing: dim must be 2 or 3 (got {dim!r})")
    n = int(n)
    if n < 2:
        raise ValueError(f"generate_packing: n must be >= 2 (got {n!r})")
    t_start = time.perf_counter()
    if rng is None:
        seed = secrets.randbits(63)
    elif isinstance(rng, (int, np.integer)):
        seed = int(rng)
    else:
        seed = None
    rng = np.random.default_rng(rng if seed is None else seed)
    params = run_parameters(n, dim, semiaxes=semiaxes, ratio=ratio, beta=beta, mixture=mixture,
                            seed=seed, box=box, target_pressure=target_pressure,
                            target_density=target_density, growth_rate=growth_rate,
                            final_growth_rate=final_growth_rate,
                            final_collisions=final_collisions)
    state, changes = None, []
    if resume and checkpoint is not None and os.path.exists(checkpoint):
        eng, state, saved = load_checkpoint(checkpoint)
        changes = check_resume(checkpoint, saved, params, force=force_resume)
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
    if state is not None:
        engine.load_state(eng)
    wall0 = 0.0 if state is None else state["wall_time"]
    comp = compress(engine, target_pressure=target_pressure, target_density=target_density,
                    growth_rate=growth_rate, final_growth_rate=final_growth_rate,
                    max_collisions=max_collisions, max_time=max_time, progress=progress,
                    checkpoint=checkpoint, state=state, parameters=params,
                    should_stop=should_stop)
    t_comp = comp["state"]["wall_time"]
    phi = engine.packing_fraction()
    missed = target_missed(comp, phi, target_pressure, target_density)
    net = None
    if missed is None:  # the measurement run belongs to a state at its target only
        try:
            net = measure_network(engine, n_collisions=final_collisions, should_stop=should_stop)
        except GenerationInterrupted as exc:  # the compression's checkpoint is the state
            raise GenerationInterrupted(str(exc), checkpoint=checkpoint, signum=exc.signum,
                                        cycle=comp["cycles"], collisions=comp["collisions"],
                                        parameters=params) from None
    network_ok = net is not None and net["pressure"] >= MD_CONTACT_NETWORK_MIN_PRESSURE
    if network_ok:
        packing, contacts, forces, agree = network_result(engine, net, check=check)
    else:  # a fluid or a stopped compression: no contact network to report
        packing, contacts, forces, agree = engine_packing(engine), [], np.zeros(0), {}
    wall = wall0 + (time.perf_counter() - t_start)  # earlier calls: up to their checkpoint
    ncoll = comp["collisions"] + (net["collisions"] if net is not None else 0)
    rat = net["rattlers"] if network_ok else None
    m = len(contacts)
    stats = {
        "phi": phi,
        "pressure": comp["pressure"],
        "pressure_final": net["pressure"] if net is not None else None,
        "reached_target": missed is None,
        "stop_reason": comp["stop_reason"],
        "target_missed": missed,
        "contact_network": network_ok,
        "contact_network_min_pressure": MD_CONTACT_NETWORK_MIN_PRESSURE,
        "z_mean": 2.0 * m / max(int((~rat).sum()), 1) if network_ok else None,
        "rattlers": np.flatnonzero(rat) if network_ok else None,
        "n_rattlers": int(rat.sum()) if network_ok else None,
        "n_contacts": m if network_ok else None,
        "collisions": ncoll,
        "compression_collisions": comp["collisions"],
        "measurement_collisions": net["collisions"] if net is not None else 0,
        "collision_rate": ncoll / wall if wall > 0 else None,
        "wall_time": wall,
        "compression_time": t_comp,
        "converged": comp["converged"],
        "history": comp["history"],
        "count_gap": net["count_gap"] if net is not None else None,
        "residual": agree.get("residual"),
        "residual_rel": agree.get("residual_rel"),
        "correlation": agree.get("correlation"),
        "sigma_min": agree.get("sigma_min"),
        "totals": dict(engine.totals),
        "profile": dict(engine.profile),
        "seed": seed,
        "parameters": params,
        "resumed": state is not None,
        "resume_changes": [list(c) for c in changes],
    }
    return packing, contacts, forces, stats
