"""`MDEngine`: Python driver of the event-driven MD kernels (state, cycles, thermostat).

The engine runs the dynamics in *cycles*.  A cycle starts from a synchronised state at
t = 0 (all particles at the same time), rebuilds the neighbourhoods and the event heap,
and processes events with a fixed growth rate ``g`` (semiaxes ``a (1 + g t)``) until a
number of collisions or a time limit is reached.  The engine then brings every particle
to the final time, folds the growth into the semiaxes and resets t = 0.  Everything the
protocol changes (growth rate, thermostat) changes only between cycles, so a checkpoint
written between cycles resumes bit-for-bit.
"""

from __future__ import annotations

import numpy as np

from ..packing import n_rotations
from ..tolerances import MD_CONTACT_TOL, MD_OVERLAP_CHECK_MARGIN
from . import _kernels as K

#: Default relative skin of the neighbourhoods (radius = bounding radius × (1 + skin)).
#: 0.2–0.3 is the usual sweet spot for dense hard-particle systems (Donev et al. 2005).
DEFAULT_SKIN = 0.25

#: A neighbourhood may be re-centred with a skin down to this fraction before the engine
#: asks for a regrid (cells sized for particles grown by ``GRID_GROWTH_MARGIN``).
SKIN_MIN = 0.05
GRID_GROWTH_MARGIN = 0.05

#: At most this many cells per particle (very dilute starts would otherwise allocate
#: huge grids); cells are then larger than needed, which is harmless.
MAX_CELLS_PER_PARTICLE = 4

#: Events (collisions + transfers + stale pops) allowed per cycle before `run_cycle`
#: returns anyway (status ST_EVENTS); a dense cycle needs a few events per collision.
MAX_EVENTS_PER_COLLISION_BUDGET = 1e9

#: Ellipsoid collision searches look ahead this many mean times between collisions of
#: one particle (then a re-check event resumes them).  Measured on 60 binary ellipses
#: (α = 1.5) compressed to p = 1e5: 1.0e3 collisions/s searching up to the transfer
#: time, 3.9e3 with a factor 10.  On 40 binary ellipses (α = 1.5) at p = 1e6, g = 0
#: (CPU time): factor 0.25 / 0.5 / 1 / 2 / 3 / 10 / 30 gave 6.0 / 7.5 / 8.1 / 7.5 / 7.0 /
#: 5.9 / 5.3 e3 collisions/s.  Since the CA steps on the projection gap (a separating
#: pair is done in one step), a long search is cheap and the re-checks were a third of
#: the predictions: 150 binary ellipses (α = 2) to p = 1e4, factor 1 / 4 / 16: 14.9 /
#: 11.3 / 11.6 CPU µs per collision (predictions 3.42 / 2.47 / 2.41, re-checks 1.04 /
#: 0.03 / 0); 150 ellipsoids 1 : 1.22 : 1.5 to p = 1e3, factor 1 / 4: 72–75 / 64–66.
HORIZON_COLLISION_TIMES = 4.0

#: The counters of ``MDEngine.totals``, in the order a checkpoint stores them.
TOTALS_KEYS = ("collisions", "transfers", "checks", "maxiter", "time")

#: Initial capacities; doubled on overflow.  (The event heap holds one event per
#: particle; ``heap_cap`` is only kept in checkpoints' ``caps`` for their format.)
INITIAL_NEIGHBOURS = 24
HEAP_EVENTS_PER_PARTICLE = 64
LOG_CAPACITY = 1 << 18


def particle_volumes(dim, semiaxes):
    """Areas (2D) or volumes (3D) of ellipses/ellipsoids with the given semiaxes."""
    a = np.asarray(semiaxes, dtype=float)
    if dim == 2:
        return np.pi * a[:, 0] * a[:, 1]
    return 4.0 / 3.0 * np.pi * a[:, 0] * a[:, 1] * a[:, 2]


def isotropic_inertia(dim, semiaxes, mass):
    """Isotropic moment of inertia per particle.

    2D: the exact I = m (a² + b²) / 4 of an ellipse.  3D: one third of the trace of
    the inertia tensor, m · 2 (a² + b² + c²) / 15 (exact, 2 m R² / 5, for spheres).
    """
    a = np.asarray(semiaxes, dtype=float)
    if dim == 2:
        return mass * (a[:, 0] ** 2 + a[:, 1] ** 2) / 4.0
    return mass * 2.0 * (a**2).sum(axis=1) / 15.0


class MDEngine:
    """Event-driven MD of growing hard ellipses/ellipsoids (disks/spheres exactly).

    Parameters
    ----------
    dim : int
        2 or 3.
    centers : (N, d) float array
    semiaxes : (N, d) float array
    orientations : (N,) angles (2D) or (N, 4) unit quaternions (3D)
    box : (d, d) float array or None
        Rows are lattice vectors; None for no periodicity (neighbour search is then
        all-pairs, meant for small scenes such as Fig. 5 of Donev et al. 2007).
    frozen : (N,) bool array, optional
        Frozen particles have infinite mass and no velocity.
    velocities, omegas : arrays, optional
        Initial (angular) velocities; default zero.  ``omegas`` is (N,) in 2D, (N, 3)
        in 3D, lab frame.
    mass : float
        Mass of every mobile particle.
    skin : float
        Relative neighbourhood skin.
    """

    #: ellipsoid searches first try the projection gap along the pair's last normal (no
    #: λ solve, ``_kernels.FP_DIR_BOUND``; 15–32 % less CPU per collision, docs/md.md).
    #: On, the trajectories differ from those without it in the last bits (an equally
    #: valid float path; φ_J and Z̄ agree within the seed spread); off reproduces them
    dir_bound = True

    def __init__(self, dim, centers, semiaxes, orientations, box=None, frozen=None,
                 velocities=None, omegas=None, mass=1.0, skin=DEFAULT_SKIN):
        d = int(dim)
        x = np.array(centers, dtype=float).reshape(-1, d)
        n = x.shape[0]
        self.dim = d
        self.n = n
        self.frozen = np.zeros(n, bool) if frozen is None else np.asarray(frozen, bool).copy()
        a = np.array(semiaxes, dtype=float).reshape(n, d)
        q = np.zeros((n, 4))
        if d == 2:
            q[:, 0] = np.asarray(orientations, dtype=float).reshape(n)
        else:
            q[:, :] = np.asarray(orientations, dtype=float).reshape(n, 4)
            q /= np.linalg.norm(q, axis=1, keepdims=True)
        v = np.zeros((n, d)) if velocities is None else np.array(velocities, float).reshape(n, d)
        w = np.zeros((n, 3))
        if omegas is not None:
            om = np.asarray(omegas, dtype=float)
            if d == 2:
                w[:, 0] = om.reshape(n)
            else:
                w[:, :] = om.reshape(n, 3)
        sph = np.all(a == a[:, :1], axis=1).astype(np.int8)
        inv_m = np.where(self.frozen, 0.0, 1.0 / mass)
        inertia = isotropic_inertia(d, a, mass)
        inv_I = np.where(self.frozen | (sph == 1), 0.0, 1.0 / inertia)
        v[self.frozen] = 0.0
        w[self.frozen] = 0.0
        w[sph == 1] = 0.0
        if box is not None:
            box = np.array(box, dtype=float).reshape(d, d)
            boxinv = np.linalg.inv(box)
            periodic = 1
        else:
            box = np.eye(d)
            boxinv = np.eye(d)
            periodic = 0
        self.mass = float(mass)
        self.skin = float(skin)
        self._arr = dict(x=x, v=v, q=q, w=w, a=a, sph=sph, inv_m=inv_m, inv_I=inv_I,
                         box=box, boxinv=boxinv)
        self.periodic = periodic
        self.nb_cap = INITIAL_NEIGHBOURS
        self.heap_cap = HEAP_EVENTS_PER_PARTICLE * max(n, 16)
        self.log_cap = LOG_CAPACITY
        self.cnt = np.zeros(n, dtype=np.int64)
        #: event budget per cycle (guards against endless flights without a box)
        self.max_events = float(MAX_EVENTS_PER_COLLISION_BUDGET)
        #: look-ahead of ellipsoid collision searches (updated from each cycle's rate)
        self.horizon = np.inf
        self.S = None
        self.logging = False
        self._log_chunks = []
        self.totals = {k: 0.0 if k == "time" else 0 for k in TOTALS_KEYS}
        #: profile counters of the kernels (``_kernels.PROFILE_KEYS``), summed over the
        #: cycles of this engine object; not checkpointed (they do not shape the run)
        self.profile = dict.fromkeys(K.PROFILE_KEYS, 0)

    # ------------------------------------------------------------------ state access
    @property
    def x(self):
        return self._arr["x"]

    @property
    def v(self):
        return self._arr["v"]

    @property
    def q(self):
        return self._arr["q"]

    @property
    def w(self):
        return self._arr["w"]

    @property
    def a(self):
        return self._arr["a"]

    @property
    def box(self):
        return self._arr["box"] if self.periodic else None

    @property
    def orientations(self):
        """2D angles wrapped to [0, 2π), or unit quaternions (w ≥ 0) in 3D."""
        if self.dim == 2:
            return np.mod(self.q[:, 0], 2.0 * np.pi)
        q = self.q / np.linalg.norm(self.q, axis=1, keepdims=True)
        return np.where(q[:, :1] < 0, -q, q)

    def omegas(self):
        return self.w[:, 0].copy() if self.dim == 2 else self.w.copy()

    def wrapped_centers(self):
        if not self.periodic:
            return self.x.copy()
        f = self.x @ self._arr["boxinv"]
        return (f - np.floor(f)) @ self._arr["box"]

    def volume(self):
        return abs(np.linalg.det(self._arr["box"])) if self.periodic else None

    def packing_fraction(self):
        V = self.volume()
        return None if V is None else float(particle_volumes(self.dim, self.a).sum() / V)

    def kinetic(self):
        """(translational, rotational) kinetic energy of the mobile particles."""
        mob = ~self.frozen
        et = 0.5 * self.mass * float((self.v[mob] ** 2).sum())
        inv_I = self._arr["inv_I"]
        rot = mob & (inv_I > 0)
        if self.dim == 2:
            er = 0.5 * float((self.w[rot, 0] ** 2 / inv_I[rot]).sum())
        else:
            er = 0.5 * float(((self.w[rot] ** 2).sum(axis=1) / inv_I[rot]).sum())
        return et, er

    def n_rot_dof(self):
        rot = (~self.frozen) & (self._arr["inv_I"] > 0)
        return int(rot.sum()) * n_rotations(self.dim)

    def n_trans_dof(self):
        return int((~self.frozen).sum()) * self.dim

    def temperature(self):
        et, _ = self.kinetic()
        nt = self.n_trans_dof()
        return 2.0 * et / nt if nt else 0.0

    def momentum(self):
        mob = ~self.frozen
        return self.mass * self.v[mob].sum(axis=0)

    def thermostat(self, kT=1.0, remove_drift=None):
        """Rescale velocities so that translational and rotational kT equal ``kT``."""
        mob = ~self.frozen
        if remove_drift is None:
            remove_drift = bool(self.periodic) and not self.frozen.any()
        if remove_drift and mob.sum() > 1:
            self.v[mob] -= self.v[mob].mean(axis=0)
        et, er = self.kinetic()
        nt, nr = self.n_trans_dof(), self.n_rot_dof()
        if nt and et > 0:
            self.v[mob] *= np.sqrt(0.5 * nt * kT / et)
        if nr and er > 0:
            self.w[mob] *= np.sqrt(0.5 * nr * kT / er)

    # ------------------------------------------------------------------ kernel state
    def _grid(self):
        d = self.dim
        rb = self.a.max(axis=1)
        rho_cap = rb.max() * (1.0 + self.skin) * (1.0 + GRID_GROWTH_MARGIN)
        if not self.periodic:
            return np.ones(d, dtype=np.int64), rho_cap
        boxinv = self._arr["boxinv"]
        widths = 1.0 / np.linalg.norm(boxinv, axis=0)  # distances between lattice planes
        V = self.volume()
        cell = max(2.0 * rho_cap, (V / (MAX_CELLS_PER_PARTICLE * self.n)) ** (1.0 / d))
        ncell = np.maximum(np.floor(widths / cell).astype(np.int64), 1)
        if np.any(ncell < 3):
            # brute-force search: neighbourhoods only limited by the image reach
            return np.ones(d, dtype=np.int64), rho_cap
        rho_cap = 0.5 * float(np.min(widths / ncell))
        return ncell, rho_cap

    def _make_state(self, g, t_stop, tol):
        d, n = self.dim, self.n
        ncell, rho_cap = self._grid()
        A = self._arr
        fpar = np.zeros(K.N_FPAR)
        fpar[K.FP_G] = g
        fpar[K.FP_RHO_CAP] = rho_cap
        fpar[K.FP_SKIN] = self.skin
        fpar[K.FP_TOL] = tol
        fpar[K.FP_TSTOP] = t_stop
        fpar[K.FP_SKIN_MIN] = SKIN_MIN
        fpar[K.FP_MAX_EVENTS] = self.max_events
        fpar[K.FP_HORIZON] = self.horizon
        fpar[K.FP_DIR_BOUND] = 1.0 if self.dir_bound else 0.0
        istate = np.zeros(K.N_ISTATE, dtype=np.int64)
        istate[K.IS_LOG_ON] = 1 if self.logging else 0
        S = K.MDState(
            x=A["x"], v=A["v"], q=A["q"], w=A["w"], tloc=np.zeros(n), a=A["a"],
            rb=A["a"].max(axis=1).copy(), sph=A["sph"], inv_m=A["inv_m"], inv_I=A["inv_I"],
            cnt=self.cnt, ttrans=np.zeros(n), box=A["box"], boxinv=A["boxinv"],
            periodic=self.periodic, nc=np.zeros((n, d)), nrho=np.zeros(n),
            nb_j=np.zeros((n, self.nb_cap), dtype=np.int64),
            nb_img=np.zeros((n, self.nb_cap, d), dtype=np.int64),
            nb_n=np.zeros(n, dtype=np.int64), nb_lam=np.full((n, self.nb_cap), -1.0),
            nb_u=np.zeros((n, self.nb_cap, 3)),
            ncell=ncell,
            head=np.full(int(np.prod(ncell)), -1, dtype=np.int64),
            nxt=np.full(n, -1, dtype=np.int64), prv=np.full(n, -1, dtype=np.int64),
            cellof=np.full(n, -1, dtype=np.int64), ev_t=np.full(n, np.inf),
            ev_typ=np.zeros(n, dtype=np.int64), ev_j=np.full(n, -1, dtype=np.int64),
            ev_cj=np.zeros(n, dtype=np.int64), ev_img=np.zeros((n, d), dtype=np.int64),
            hp=np.arange(n, dtype=np.int64), hpos=np.arange(n, dtype=np.int64), fbuf=np.zeros(K.N_FBUF),
            ibuf=np.zeros(K.N_IBUF, dtype=np.int64), fpar=fpar,
            fstate=np.zeros(K.N_FSTATE), istate=istate,
            log_i=np.zeros((self.log_cap if self.logging else 1, 2), dtype=np.int64),
            log_f=np.zeros((self.log_cap if self.logging else 1, 1 + d)),
            scratch_j=np.zeros(4 * self.nb_cap, dtype=np.int64),
            scratch_n=np.zeros((4 * self.nb_cap, d), dtype=np.int64),
        )
        return S

    def _drain_log(self, S):
        k = int(S.istate[K.IS_NLOG])
        if k:
            self._log_chunks.append((S.log_i[:k].copy(), S.log_f[:k].copy()))
        S.istate[K.IS_NLOG] = 0

    def take_log(self):
        """Collision log since the last call: (pairs (L, 2) int, [J, r_AB] (L, 1 + d))."""
        if not self._log_chunks:
            return np.zeros((0, 2), np.int64), np.zeros((0, 1 + self.dim))
        li = np.concatenate([c[0] for c in self._log_chunks])
        lf = np.concatenate([c[1] for c in self._log_chunks])
        self._log_chunks = []
        return li, lf

    def run_cycle(self, max_coll, g=0.0, t_stop=np.inf, tol=MD_CONTACT_TOL):
        """One cycle: rebuild, run up to ``max_coll`` collisions or ``t_stop``, sync, grow.

        Returns
        -------
        dict
            ``t`` (cycle duration), ``collisions``, ``virial`` (Σ J n·r), ``impulse``,
            ``status`` (the kernel's stop code), ``transfers``.
        """
        while True:
            S = self._make_state(g, t_stop, tol)
            K.rebuild(S)
            st = int(S.istate[K.IS_STATUS])
            if st == K.ST_NB_OVERFLOW:
                self.nb_cap *= 2
                continue
            break
        if st == K.ST_REGRID:  # cannot happen right after _grid(), kept as a guard
            raise RuntimeError("MDEngine: neighbourhood larger than the cell size at rebuild")
        while True:
            K.run(S, max_coll)
            st = int(S.istate[K.IS_STATUS])
            if st == K.ST_LOG_FULL:
                self._drain_log(S)
                continue
            break
        if st == K.ST_NB_OVERFLOW:
            self.nb_cap *= 2
        if self.logging:
            self._drain_log(S)
        t_end = float(S.fstate[K.FS_T])
        if st == K.ST_TIME:
            t_end = float(t_stop)
        elif st == K.ST_EMPTY and np.isfinite(t_stop):
            t_end = float(t_stop)
        K.advance_all(S, t_end)
        growth = 1.0 + g * t_end
        A = self._arr
        A["a"] *= growth
        A["inv_I"] /= growth**2
        if self.periodic:  # keep the stored centres in the primary cell
            f = A["x"] @ A["boxinv"]
            A["x"] -= np.floor(f) @ A["box"]
        ncoll = int(S.istate[K.IS_NCOLL])
        n_mob = int((~self.frozen).sum())
        if ncoll >= n_mob and t_end > 0:
            # mean time between two collisions of one particle: t · N / (2 collisions)
            self.horizon = HORIZON_COLLISION_TIMES * t_end * n_mob / (2.0 * ncoll)
        self.totals["collisions"] += ncoll
        self.totals["transfers"] += int(S.istate[K.IS_NTRANSFER])
        self.totals["checks"] += int(S.istate[K.IS_NCHECK])
        self.totals["maxiter"] += int(S.istate[K.IS_MAXITER])
        self.totals["time"] += t_end
        for k, key in enumerate(K.PROFILE_KEYS):
            self.profile[key] += int(S.istate[K.IS_NPREDICT + k])
        return {"t": t_end, "collisions": ncoll, "virial": float(S.fstate[K.FS_VIRIAL]),
                "impulse": float(S.fstate[K.FS_IMPULSE]), "status": st,
                "transfers": int(S.istate[K.IS_NTRANSFER])}

    # ------------------------------------------------------------------ snapshots
    def state_dict(self):
        A = self._arr
        return {"x": A["x"].copy(), "v": A["v"].copy(), "q": A["q"].copy(),
                "w": A["w"].copy(), "a": A["a"].copy(), "inv_I": A["inv_I"].copy(),
                "cnt": self.cnt.copy(), "horizon": np.array(self.horizon),
                "caps": np.array([self.nb_cap, self.heap_cap, self.log_cap], dtype=np.int64),
                "totals": np.array([float(self.totals[k]) for k in TOTALS_KEYS])}

    def load_state(self, st):
        A = self._arr
        for k in ("x", "v", "q", "w", "a", "inv_I"):
            A[k][...] = st[k]
        self.cnt[...] = st["cnt"]
        self.horizon = float(st["horizon"])
        self.nb_cap, self.heap_cap, self.log_cap = (int(c) for c in st["caps"])
        if "totals" in st:  # counters are cumulative over resumes
            for k, v in zip(TOTALS_KEYS, st["totals"], strict=True):
                self.totals[k] = float(v) if k == "time" else int(v)

    def min_zeta(self):
        """Smallest PW ζ over all pairs of non-frozen-pair particles (overlap check)."""
        from ..geometry.contacts import candidate_pairs, pair_geometry
        from ..packing import Packing

        p = Packing(self.dim, self.wrapped_centers(), self.a.copy(), self.orientations,
                    box=self.box, frozen=self.frozen)
        i, j, img = candidate_pairs(p, margin=MD_OVERLAP_CHECK_MARGIN)
        keep = ~(self.frozen[i] & self.frozen[j])
        i, j, img = i[keep], j[keep], img[keep]
        if i.size == 0:
            return np.inf
        zeta = pair_geometry(p, i, j, img)[0]
        return float(zeta.min())
