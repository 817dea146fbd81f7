"""The paper's Figs. 1 and 2 from jamcert's generator: φ_J(α) and Z̄(α), one command.

Donev et al., PRE 75, 051304 (2007), Sec. I.A:

* Fig. 1 — monodisperse ellipsoids with semiaxes 1 : α^β : α, β = 0 (prolate), 1/2
  (self-dual), 1 (oblate);
* Fig. 2 — binary ellipses 1 : α, one third 1.4× larger (``mixture="binary"``).

Every point is ``jamcert.md.generate_packing(N, d, ratio=α, beta=β, mixture=…,
target_pressure=p, rng=seed)``; φ_J is ``stats["phi"]`` at the target pressure and Z̄
is ``stats["z_mean"]``: 2M / (N − N_r) over the backbone, rattlers excluded, as in the
paper (its sphere value Z̄ = 6 is the backbone's). Besides, per packing: Z̄ with the
rattlers counted (2M / N), the global bond order Q6 of the contact bonds (3D; ψ6 in 2D)
against its value for independent random bonds (1/√M), and the nematic order S of the
particles' distinguished axis (crystallisation and orientational-order checks).

Each packing (``.npz``, with its backbone contacts) and its statistics (``.json``) are
cached atomically under ``--cache`` (default ``~/.cache/jamcert-bench/figs12``), keyed by
every parameter of the run; generation runs with a checkpoint there, so an interrupted
sweep resumes mid-run and a rerun only redraws.  It writes ``docs/img/fig1.png``,
``docs/img/fig2.png`` and the tables between the markers of ``docs/figs12.md``.

Run (from the repository root):

    PYTHONPATH=src python3 benchmarks/fig1_fig2.py [--quick] [--jobs 1] [--seeds 1 2 3]
        [--n2 200] [--n3 150] [--pressure 1e6] [--max-minutes M] [--only fig1|fig2]
        [--cache DIR] [--docs DIR] [--report]

``--report`` generates nothing and draws what the cache holds; ``--max-minutes``
starts no new packing after that many minutes (the figures are drawn from what is done).
The sweep is seed-major (every shape of seed 1 first), so a budget-stopped sweep still
covers every α.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

from jamcert.io.atomic import atomic_write

ELLIPSE_RATIOS = (1.0, 1.02, 1.05, 1.1, 1.2, 1.3, 1.5, 1.75, 2.0, 2.5)
ELLIPSOID_RATIOS = (1.0, 1.1, 1.2, 1.35, 1.5, 1.75, 2.0)
BETAS = (0.0, 0.5, 1.0)
QUICK_ELLIPSE_RATIOS = (1.0, 1.5)
QUICK_ELLIPSOID_RATIOS = (1.0, 1.5)

#: The paper's numbers that its text gives (Sec. I.A, IX.D and Sec. IX.C / Fig. 15).
PAPER = {
    "fig1_phi_sphere": 0.64, "fig1_phi_max_selfdual": 0.74,
    "fig1_z_plateau_spheroid": 10.0, "fig1_z_max_nonspheroid": 11.4,
    "fig1_z_iso_spheroid": 10.0, "fig1_z_iso_general": 12.0, "fig1_n": 10000,
    "fig2_phi_disk": 0.84, "fig2_z_disk": 4.0, "fig2_z_iso": 6.0, "fig2_n": 1000,
    "s_phi": 0.454,
}

#: Ellipse ratios used for the slope s_φ of φ_J/φ_J(1) = 1 + s_φ (α − 1) (Eq. 35): the
#: theory is first order in α − 1, and the chord slope already falls by 1/7 from
#: α = 1.05 to 1.1 (docs/figs12.md), so α − 1 ≤ 0.05.
SLOPE_RATIOS = (1.0, 1.02, 1.05)

DEFAULT_CACHE = Path.home() / ".cache" / "jamcert-bench" / "figs12"
REPO = Path(__file__).resolve().parents[1]
TABLE_BEGIN = "<!-- figs12:table:begin (written by benchmarks/fig1_fig2.py) -->"
TABLE_END = "<!-- figs12:table:end -->"


# ---------------------------------------------------------------------------- tasks
def make_tasks(*, seeds=(1, 2, 3), n2=200, n3=150, pressure=1e6, quick=False, only=None,
               ellipse_ratios=None, ellipsoid_ratios=None, betas=BETAS):
    """The sweep's runs, seed-major; α = 1 ellipsoids (spheres) once for all β."""
    if quick:
        ellipse_ratios = ellipse_ratios or QUICK_ELLIPSE_RATIOS
        ellipsoid_ratios = ellipsoid_ratios or QUICK_ELLIPSOID_RATIOS
    ellipse_ratios = ellipse_ratios or ELLIPSE_RATIOS
    ellipsoid_ratios = ellipsoid_ratios or ELLIPSOID_RATIOS
    tasks = []
    for seed in seeds:
        if only in (None, "fig2"):
            tasks += [dict(fig="fig2", dim=2, mixture="binary", ratio=float(a), beta=None,
                           n=int(n2), pressure=float(pressure), seed=int(seed))
                      for a in ellipse_ratios]
        if only in (None, "fig1"):
            for a in ellipsoid_ratios:
                for b in ((None,) if a == 1.0 else betas):
                    tasks.append(dict(fig="fig1", dim=3, mixture="mono", ratio=float(a),
                                      beta=None if b is None else float(b), n=int(n3),
                                      pressure=float(pressure), seed=int(seed)))
    return tasks


def task_key(t):
    """File stem naming every parameter that shapes the run."""
    b = "-" if t["beta"] is None else f"{t['beta']:g}"
    return (f"{t['fig']}_d{t['dim']}_{t['mixture']}_a{t['ratio']:g}_b{b}_n{t['n']}"
            f"_p{t['pressure']:g}_s{t['seed']}")


def cache_paths(task, cache):
    """(record .json, packing .npz) of a task; by concatenation, since α's dot is not a
    suffix (``Path.with_suffix`` would map α = 1.05 and 1.1 to one file)."""
    stem = str(Path(cache) / task_key(task))
    return Path(stem + ".json"), Path(stem + ".npz")


# ------------------------------------------------------------------ order parameters
def _rotation_matrices(q):
    """(N, 3, 3) rotation matrices of unit quaternions (w, x, y, z), body → lab."""
    w, x, y, z = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def contact_bonds(packing):
    """(M, d) unit centre-to-centre vectors of ``packing.contacts`` (periodic images)."""
    if not packing.contacts:
        return np.zeros((0, packing.dim))
    c = np.asarray(packing.centers)
    ij = np.array([k[:2] for k in packing.contacts], dtype=int)
    img = np.array([k[2] for k in packing.contacts], dtype=float).reshape(len(ij), packing.dim)
    r = c[ij[:, 1]] + img @ np.asarray(packing.box) - c[ij[:, 0]]
    return r / np.linalg.norm(r, axis=1, keepdims=True)


def bond_order(bonds):
    """Global bond order of unit bonds: Q6 (3D, Steinhardt) or |ψ6| (2D).

    Independent random bonds give ≈ 1/√M; an FCC crystal Q6 = 0.575, a triangular
    one ψ6 = 1.
    """
    m, d = bonds.shape
    if m == 0:
        return float("nan")
    if d == 2:
        return float(abs(np.exp(6j * np.arctan2(bonds[:, 1], bonds[:, 0])).mean()))
    from scipy.special import sph_harm_y

    polar = np.arccos(np.clip(bonds[:, 2], -1.0, 1.0))
    azim = np.arctan2(bonds[:, 1], bonds[:, 0])
    s = sum(abs(sph_harm_y(6, mm, polar, azim).mean()) ** 2 for mm in range(-6, 7))
    return float(math.sqrt(4.0 * math.pi / 13.0 * s))


def distinguished_axes(packing):
    """(N, d) unit vectors of each particle's distinguished axis: the symmetry axis of a
    spheroid (long for prolate, short for oblate), else the longest semiaxis."""
    a = np.asarray(packing.semiaxes)[0]
    order = np.argsort(a)
    if packing.dim == 3 and np.isclose(a[order[2]], a[order[1]]) and not np.isclose(a[order[0]], a[order[1]]):
        k = order[0]  # oblate: the short axis is the symmetry axis
    else:
        k = order[-1]
    if packing.dim == 2:
        th = np.asarray(packing.orientations) + (0.0 if k == 0 else np.pi / 2)
        return np.stack([np.cos(th), np.sin(th)], axis=1)
    return _rotation_matrices(np.asarray(packing.orientations))[:, :, k]


def nematic_order(axes):
    """Nematic order S: largest eigenvalue of ⟨(d u uᵀ − I)/(d − 1)⟩ (0 isotropic, 1 aligned)."""
    n, d = axes.shape
    Q = (d * np.einsum("ni,nj->ij", axes, axes) / n - np.eye(d)) / (d - 1)
    return float(np.linalg.eigvalsh(Q)[-1])


def nematic_random(n, d, draws=400, rng=0):
    """Mean nematic S of ``n`` independent isotropic axes (the finite-N floor, ~1/√n)."""
    rng = np.random.default_rng(rng)
    u = rng.normal(size=(draws, n, d))
    u /= np.linalg.norm(u, axis=2, keepdims=True)
    return float(np.mean([nematic_order(x) for x in u]))


# --------------------------------------------------------------------------- one run
def _json_default(x):
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.floating):
        return float(x)
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))


def run_task(task, cache=DEFAULT_CACHE, *, final_collisions=None, progress=False):
    """Generate (or load from ``cache``) one packing; returns its record (a dict).

    The record says ``"cached": True`` when it was read, not generated.
    """
    from jamcert.io import save_packing

    cache = Path(cache)
    cache.mkdir(parents=True, exist_ok=True)
    rec_path, pack_path = cache_paths(task, cache)
    if rec_path.exists() and pack_path.exists():
        rec = json.loads(rec_path.read_text(encoding="utf-8"))
        rec["cached"] = True
        return rec
    from jamcert.md import generate_packing

    ckpt = str(cache / task_key(task)) + ".ckpt.npz"
    t0, c0 = time.perf_counter(), time.process_time()
    packing, contacts, forces, st = generate_packing(
        task["n"], task["dim"], ratio=task["ratio"], beta=0.5 if task["beta"] is None else task["beta"],
        mixture=task["mixture"], target_pressure=task["pressure"], rng=task["seed"],
        checkpoint=ckpt, resume=True, final_collisions=final_collisions, progress=progress)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    bonds = contact_bonds(packing) if st["contact_network"] else np.zeros((0, task["dim"]))
    m = len(contacts)
    hist = np.asarray(st["history"])
    above = None  # fraction of compression collisions spent above p = target/10
    if hist.size and st["compression_collisions"]:
        k = np.flatnonzero(hist[:, 1] >= task["pressure"] / 10.0)
        if k.size:
            above = 1.0 - hist[k[0], 0] / st["compression_collisions"]
    rec = dict(task, key=task_key(task), phi=float(st["phi"]), z_mean=st["z_mean"],
               z_with_rattlers=2.0 * m / task["n"] if st["contact_network"] else None,
               n_contacts=st["n_contacts"], n_rattlers=st["n_rattlers"],
               pressure_reached=float(st["pressure"]), pressure_final=st["pressure_final"],
               contact_network=bool(st["contact_network"]), reached_target=bool(st["reached_target"]),
               residual_rel=st["residual_rel"], bond_order=bond_order(bonds),
               bond_order_random=1.0 / math.sqrt(m) if m else None,
               nematic=nematic_order(distinguished_axes(packing)) if task["ratio"] > 1 else None,
               collisions=int(st["collisions"]),
               collisions_per_particle=st["collisions"] / task["n"],
               fraction_collisions_last_decade=above,
               cpu_s=cpu, wall_s=wall, resumed=bool(st["resumed"]), load=os.getloadavg()[0],
               code_version=st["parameters"].get("code_version"), cached=False)
    save_packing(packing, pack_path)
    with atomic_write(rec_path, "w", encoding="utf-8") as fh:
        json.dump(rec, fh, indent=1, default=_json_default)
    if os.path.exists(ckpt):
        os.unlink(ckpt)
    return rec


# ------------------------------------------------------------------------ aggregate
def _mean_sd(vals):
    v = np.array([x for x in vals if x is not None], dtype=float)
    if v.size == 0:
        return None, None
    return float(v.mean()), (float(v.std(ddof=1)) if v.size > 1 else None)


def aggregate(records):
    """One row per (fig, β, α, N, p): means and sample standard deviations over seeds.

    The α = 1 sphere packings of Fig. 1 are one row (β = None), drawn at the start of
    every β line.
    """
    groups = {}
    for r in records:
        groups.setdefault((r["fig"], r["beta"], r["ratio"], r["n"], r["pressure"]), []).append(r)
    rows = []
    for (fig, beta, ratio, n, p), rs in sorted(
            groups.items(), key=lambda kv: (kv[0][0], -1 if kv[0][1] is None else kv[0][1], kv[0][2])):
        rs = sorted(rs, key=lambda r: r["seed"])
        ok = [r for r in rs if r["contact_network"]]
        row = dict(fig=fig, beta=beta, ratio=ratio, n=n, pressure=p,
                   seeds=[r["seed"] for r in rs], n_ok=len(ok))
        for name in ("phi", "z_mean", "z_with_rattlers", "bond_order", "nematic", "cpu_s",
                     "collisions_per_particle", "pressure_final"):
            row[name], row[name + "_sd"] = _mean_sd([r[name] for r in (ok if name != "cpu_s" else rs)])
        row["rattler_fraction"], row["rattler_fraction_sd"] = _mean_sd(
            [r["n_rattlers"] / r["n"] for r in ok])
        row["bond_order_random"], _ = _mean_sd([r["bond_order_random"] for r in ok])
        row["nematic_random"] = nematic_random(n, rs[0]["dim"]) if ratio > 1 else None
        row["phi_min"] = min((r["phi"] for r in ok), default=None)
        row["phi_max"] = max((r["phi"] for r in ok), default=None)
        rows.append(row)
    return rows


def slope_s_phi(records, ratios=SLOPE_RATIOS):
    """Least-squares s_φ of φ_J/φ_J(1) − 1 = s_φ (α − 1) over the binary ellipses
    (Eq. 35), per-seed points, φ_J(1) the seed-mean of the disks; None when missing."""
    recs = [r for r in records if r["fig"] == "fig2" and r["contact_network"]
            and any(np.isclose(r["ratio"], a) for a in ratios)]
    disks = [r["phi"] for r in recs if r["ratio"] == 1.0]
    pts = [(r["ratio"] - 1.0, r["phi"]) for r in recs if r["ratio"] > 1.0]
    if not disks or not pts:
        return None
    phi0 = float(np.mean(disks))
    eps, phi = np.array(pts).T
    s = float(np.dot(eps, phi / phi0 - 1.0) / np.dot(eps, eps))
    return {"s_phi": s, "phi_disk": phi0, "n_points": int(eps.size),
            "ratios": [a for a in ratios if a > 1.0]}


# ------------------------------------------------------------------------ table
def _pm(x, sd, spec):
    if x is None:
        return "—"
    return format(x, spec) + ("" if sd is None else " ± " + format(sd, spec))


def _shape(row):
    if row["fig"] == "fig2":
        return "binary disks" if row["ratio"] == 1.0 else "binary ellipses"
    if row["beta"] is None:
        return "spheres"
    return {0.0: "prolate (β = 0)", 0.5: "self-dual (β = 1/2)", 1.0: "oblate (β = 1)"}.get(
        row["beta"], f"β = {row['beta']:g}")


def markdown_table(rows, records, *, command=None):
    """The sweep's tables (markdown): per (shape, α) means ± sd, the slope s_φ, totals."""
    head = ("| fig | shape | α | N | seeds | φ_J | Z̄ (backbone) | Z̄ (rattlers counted) "
            "| rattlers / N | bond order (random) | nematic S (random) | p (measurement) "
            "| collisions / particle | CPU s |")
    lines = []
    if command:
        lines += [f"Generated by `{command}`.", ""]
    lines += [head, "|" + "---|" * (head.count("|") - 1)]
    for r in rows:
        bo = ("—" if r["bond_order"] is None else
              f"{r['bond_order']:.3f} ({r['bond_order_random']:.3f})")
        nem = "—" if r["nematic"] is None else f"{r['nematic']:.3f} ({r['nematic_random']:.3f})"
        lines.append(
            f"| {r['fig'][-1]} | {_shape(r)} | {r['ratio']:g} | {r['n']} | {r['n_ok']}/{len(r['seeds'])} "
            f"| {_pm(r['phi'], r['phi_sd'], '.4f')} | {_pm(r['z_mean'], r['z_mean_sd'], '.3f')} "
            f"| {_pm(r['z_with_rattlers'], r['z_with_rattlers_sd'], '.3f')} "
            f"| {_pm(r['rattler_fraction'], r['rattler_fraction_sd'], '.3f')} | {bo} "
            f"| {nem} "
            f"| {'—' if r['pressure_final'] is None else format(r['pressure_final'], '.2g')} "
            f"| {_pm(r['collisions_per_particle'], None, '.0f')} | {_pm(r['cpu_s'], None, '.0f')} |")
    s = slope_s_phi(records)
    lines.append("")
    if s is not None:
        lines.append(
            f"Slope near the disk point (Eq. 35, least squares over {s['n_points']} packings at "
            f"α ∈ {{{', '.join(f'{a:g}' for a in s['ratios'])}}}, φ_J(1) = {s['phi_disk']:.4f}): "
            f"s_φ = {s['s_phi']:.3f} (paper: {PAPER['s_phi']}).")
        disk = [r for r in rows if r["fig"] == "fig2" and r["ratio"] == 1.0][0]
        chords = [f"{r['ratio']:g}: {(r['phi'] / disk['phi'] - 1) / (r['ratio'] - 1):.3f}"
                  for r in rows if r["fig"] == "fig2" and 1.0 < r["ratio"] <= 1.5]
        lines.append(f"Chord slopes (φ̄_J(α)/φ̄_J(1) − 1)/(α − 1), α ≤ 1.5: {'; '.join(chords)}.")
    cpu = sum(r["cpu_s"] for r in records)
    by_fig = {f: sum(r["cpu_s"] for r in records if r["fig"] == f) for f in ("fig1", "fig2")}
    lines.append(
        f"{len(records)} packings; generation CPU time {cpu / 60:.1f} min (Fig. 1: "
        f"{by_fig['fig1'] / 60:.1f}, Fig. 2: {by_fig['fig2'] / 60:.1f}), one worker, 2 shared cores.")
    return "\n".join(lines) + "\n"


def write_table(text, path):
    """Put ``text`` between the markers of ``path`` (created with them if absent)."""
    path = Path(path)
    old = path.read_text(encoding="utf-8") if path.exists() else (
        "# Figs. 1 and 2 of Donev et al. (2007) from jamcert's generator\n\n"
        f"{TABLE_BEGIN}\n{TABLE_END}\n")
    if TABLE_BEGIN not in old or TABLE_END not in old:
        old = old.rstrip("\n") + f"\n\n{TABLE_BEGIN}\n{TABLE_END}\n"
    pre, rest = old.split(TABLE_BEGIN, 1)
    _, post = rest.split(TABLE_END, 1)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "w", encoding="utf-8") as fh:
        fh.write(f"{pre}{TABLE_BEGIN}\n{text}{TABLE_END}{post}")


# ------------------------------------------------------------------------ figures
def _series(rows, fig):
    """{label: (α, φ, φ_sd, Z, Z_sd)} of one figure; Fig. 1's spheres start every β line."""
    rows = [r for r in rows if r["fig"] == fig and r["phi"] is not None]
    if fig == "fig2":
        groups = {"binary ellipses": rows}
    else:
        sph = [r for r in rows if r["beta"] is None]
        groups = {}
        for b in sorted({r["beta"] for r in rows if r["beta"] is not None}):
            groups[_shape({"fig": fig, "beta": b, "ratio": 2.0})] = sph + [r for r in rows if r["beta"] == b]
    out = {}
    for label, rs in groups.items():
        rs = sorted(rs, key=lambda r: r["ratio"])
        sd = lambda x: 0.0 if x is None else x  # noqa: E731
        out[label] = tuple(np.array(v, dtype=float) for v in (
            [r["ratio"] for r in rs], [r["phi"] for r in rs], [sd(r["phi_sd"]) for r in rs],
            [r["z_mean"] for r in rs], [sd(r["z_mean_sd"]) for r in rs]))
    return out


def plot_figure(rows, fig, path, records=None):
    """φ_J(α) and Z̄(α) side by side, one line per β, error bars the seed scatter (sd)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    series = _series(rows, fig)
    f, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for label, (a, phi, phs, z, zs) in series.items():
        ax1.errorbar(a, phi, yerr=phs, marker="o", ms=4, capsize=3, label=label)
        ax2.errorbar(a, z, yerr=zs, marker="o", ms=4, capsize=3, label=label)
    n = sorted({r["n"] for r in rows if r["fig"] == fig})
    ns = ", ".join(map(str, n))
    if fig == "fig1":
        ax1.axhline(PAPER["fig1_phi_sphere"], color="0.6", ls=":", lw=1)
        ax1.axhline(PAPER["fig1_phi_max_selfdual"], color="0.6", ls="--", lw=1,
                    label="paper: max ≈ 0.74 (β = 1/2)")
        for zz, lab in ((10.0, "isoconstrained spheroids (10)"), (12.0, "isoconstrained (12)")):
            ax2.axhline(zz, color="0.5", ls="--", lw=1, label=lab)
        ax2.axhline(PAPER["fig1_z_max_nonspheroid"], color="0.6", ls=":", lw=1,
                    label="paper: max 11.4 (non-spheroids)")
        ax2.axhline(6.0, color="0.8", ls="-", lw=0.8)
        title = f"Fig. 1: monodisperse ellipsoids 1 : α^β : α, N = {ns} (paper: N = 10⁴)"
    else:
        s = slope_s_phi(records or [])
        if s is not None:
            aa = np.linspace(1.0, 1.15, 20)
            ax1.plot(aa, s["phi_disk"] * (1 + PAPER["s_phi"] * (aa - 1)), "k--", lw=1,
                     label=f"paper Eq. (35): s_φ = {PAPER['s_phi']}")
        ax2.axhline(4.0, color="0.6", ls=":", lw=1)
        ax2.axhline(6.0, color="0.5", ls="--", lw=1, label="isoconstrained (6)")
        title = f"Fig. 2: binary ellipses 1 : α (1/3 1.4× larger), N = {ns} (paper: N = 10³)"
    ax1.set_xlabel("aspect ratio α")
    ax1.set_ylabel("jamming density φ_J")
    ax2.set_xlabel("aspect ratio α")
    ax2.set_ylabel("Z̄ (backbone, rattlers excluded)")
    ax1.legend(fontsize=8)
    ax2.legend(fontsize=8, loc="lower right")
    f.suptitle(title + "; error bars: sd over seeds", fontsize=10)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path, "wb") as fh:
        f.savefig(fh, format="png", dpi=110)
    plt.close(f)


# ------------------------------------------------------------------------ sweep
_WARM = set()


def warm_up(dim):
    """Compile (or load from numba's cache) this process's MD kernels for ``dim`` with a
    tiny run, so that no packing's CPU time includes the JIT."""
    if dim in _WARM:
        return
    from jamcert.md import generate_packing

    generate_packing(12, dim, ratio=1.3, target_pressure=50.0, rng=0, final_collisions=100,
                     check=False)
    _WARM.add(dim)


def _needs_run(task, cache):
    return not all(p.exists() for p in cache_paths(task, cache))


def _run_logged(args):
    task, cache = args
    if _needs_run(task, cache):
        warm_up(task["dim"])
    return run_task(task, cache)


def sweep(tasks, cache=DEFAULT_CACHE, *, jobs=1, max_minutes=None, log=print):
    """Run (or load) every task; returns the records of those done.

    With ``max_minutes`` no task starts after that many minutes (a running one finishes).
    """
    t0 = time.perf_counter()
    records = []

    def report(rec):
        records.append(rec)
        tag = "cached" if rec["cached"] else f"{rec['cpu_s']:.0f} CPU s, {rec['wall_s']:.0f} s wall"
        z = "—" if rec["z_mean"] is None else f"{rec['z_mean']:.3f}"
        log(f"[figs12] {rec['key']}: phi = {rec['phi']:.4f}, Z = {z}, "
            f"rattlers = {rec['n_rattlers']} ({tag})")

    def out_of_time():
        return max_minutes is not None and time.perf_counter() - t0 > 60.0 * max_minutes

    if jobs <= 1:
        for t in tasks:
            if out_of_time() and _needs_run(t, cache):
                continue
            report(_run_logged((t, cache)))
        return records
    import concurrent.futures as cf
    import multiprocessing as mp

    with cf.ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn")) as ex:
        pending = list(tasks)
        running = set()
        while pending or running:
            while pending and len(running) < jobs and not out_of_time():
                running.add(ex.submit(_run_logged, (pending.pop(0), cache)))
            if not running:
                break
            done, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
            for fut in done:
                report(fut.result())
    return records


def cached_records(cache=DEFAULT_CACHE):
    """Every record in ``cache`` (for ``--report``)."""
    out = []
    for p in sorted(Path(cache).glob("fig[12]_*.json")):
        rec = json.loads(p.read_text(encoding="utf-8"))
        rec["cached"] = True
        out.append(rec)
    return out


def draw(records, docs, *, command=None):
    """Write the PNGs and the table into ``docs`` (``img/fig1.png``, ``img/fig2.png``,
    ``figs12.md``); returns the written paths."""
    docs = Path(docs)
    rows = aggregate(records)
    paths = []
    for fig in ("fig1", "fig2"):
        if any(r["fig"] == fig for r in rows):
            p = docs / "img" / f"{fig}.png"
            plot_figure(rows, fig, p, records)
            paths.append(p)
    p = docs / "figs12.md"
    write_table(markdown_table(rows, records, command=command), p)
    paths.append(p)
    return paths


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="α ∈ {1, 1.5}, seed 1, N = 40/30")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--seeds", type=int, nargs="+", default=None)
    ap.add_argument("--n2", type=int, default=None, help="ellipses per packing (200)")
    ap.add_argument("--n3", type=int, default=None, help="ellipsoids per packing (150)")
    ap.add_argument("--pressure", type=float, default=1e6)
    ap.add_argument("--only", choices=("fig1", "fig2"), default=None)
    ap.add_argument("--max-minutes", type=float, default=None)
    ap.add_argument("--cache", default=str(DEFAULT_CACHE))
    ap.add_argument("--docs", default=str(REPO / "docs"))
    ap.add_argument("--report", action="store_true", help="draw the cache only")
    a = ap.parse_args(argv)
    if a.jobs < 1:
        ap.error(f"--jobs must be >= 1 (got {a.jobs})")
    if not a.pressure > 1:
        ap.error(f"--pressure must be > 1 (got {a.pressure})")
    seeds = a.seeds or ([1] if a.quick else [1, 2, 3])
    n2 = a.n2 or (40 if a.quick else 200)
    n3 = a.n3 or (30 if a.quick else 150)
    shown = argv if argv is not None else sys.argv[1:]
    cmd = "PYTHONPATH=src python3 benchmarks/fig1_fig2.py " + " ".join(shown)
    if a.report:
        records = [r for r in cached_records(a.cache) if a.only in (None, r["fig"])]
    else:
        tasks = make_tasks(seeds=seeds, n2=n2, n3=n3, pressure=a.pressure, quick=a.quick,
                           only=a.only)
        records = sweep(tasks, a.cache, jobs=a.jobs, max_minutes=a.max_minutes)
    if not records:
        print("[figs12] nothing to draw", file=sys.stderr)
        return 1
    for p in draw(records, a.docs, command=cmd.strip()):
        print(f"[figs12] wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
