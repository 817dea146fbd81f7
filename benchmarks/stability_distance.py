"""Stability study: distance to jamming (issue 15, item 2; docs/stability.md, same title).

An MD packing at reduced pressure p sits a distance ~1/p from its jamming point: the gaps
of its contacts are ζ ~ 1/p (free-volume theory: the mean gap is d/p of the diameter), so
the certifier's contact rule (|ζ| ≤ ``contact_tol`` = 1e-9 when no list is given) and
the approximate self-stress (a singular value of A that is only ~1/p, not 0) both depend
on p.  For binary disks and binary ellipses (α = 1.5) at p = 1e3 … 1e10 (one MD run per
decade, seed fixed) the script records:

- the gaps of the reference contacts (the contact set of ``snap_to_contact(packing)``, the
  network at the jamming point) measured in the unsnapped packing, and the smallest gap
  of the other pairs; the slope of log(median gap) against log p;
- the false and missing contacts, against that reference, of the default detection rule
  (the packing without its list, ``contact_tol`` = 1e-9) and of the MD list that
  ``generate_packing`` attaches (rattlers removed);
- the singular-value gap of the approximate stress that ``certify`` reports
  (``checks.null_spaces``: σ_min, zero_rtol, gap);
- the verdicts of ``certify(packing)`` (with the MD list), of ``certify`` of the packing
  without its list, and of ``certify(snap_to_contact(packing).packing)`` (the reference
  verdict), and the CPU times of each step.

The packings are cached outside the repository (``~/.cache/jamcert-bench/stability``;
``JAMCERT_BENCH_CACHE`` overrides the root).  Usage:
``PYTHONPATH=src python3 benchmarks/stability_distance.py [--quick]`` (``--quick``: disks
only, p = 1e3, 1e6, 1e10); prints markdown tables and writes
``docs/img/stability_distance.png``.  Times are ``time.process_time`` (CPU seconds).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
from stability_common import loglog_slope, markdown_table, pyplot, quick_parser, save_figure, write_chart  # noqa: E402
from stability_common import timed as timed_call  # noqa: E402

from jamcert import certify
from jamcert.geometry import contact_network
from jamcert.io import atomic_write, json_ready, load_packing, save_packing

IMG = Path(__file__).resolve().parent.parent / "docs" / "img"
CACHE = Path(os.environ.get("JAMCERT_BENCH_CACHE", Path.home() / ".cache" / "jamcert-bench")) / "stability"

#: the packings: N, ratio (α); one third of the particles 1.4× larger (mixture="binary")
KINDS = {"disks": (60, 1.0), "ellipses": (60, 1.5)}
SEED = 1


def cached_packing(kind, pressure):
    """The MD packing of ``kind`` at reduced pressure ``pressure`` and its run stats (cached)."""
    from jamcert.md import generate_packing

    n, ratio = KINDS[kind]
    stem = CACHE / f"{kind}-n{n}-p{pressure:.0e}-s{SEED}"
    path, meta = stem.with_suffix(".json"), stem.with_suffix(".stats.json")
    if path.exists() and meta.exists():
        return load_packing(path), json.loads(meta.read_text())
    CACHE.mkdir(parents=True, exist_ok=True)
    t = time.process_time()
    p, _, _, stats = generate_packing(n, 2, ratio=ratio, target_pressure=pressure, rng=SEED,
                                      mixture="binary")
    keep = {k: stats.get(k) for k in ("phi", "pressure", "pressure_final", "reached_target",
                                      "stop_reason", "target_missed", "contact_network",
                                      "n_contacts", "n_rattlers", "collisions")}
    keep["md_cpu_s"] = time.process_time() - t
    save_packing(p, path)
    with atomic_write(meta) as fh:
        json.dump(json_ready(keep), fh)
    return p, keep


def contact_keys(i, j, image):
    """Each contact as (i, j, image) with i < j (a pair [j, i, −n] is the pair [i, j, n])."""
    out = set()
    for a, b, n in zip(np.asarray(i).tolist(), np.asarray(j).tolist(), np.asarray(image).tolist(),
                       strict=True):
        n = tuple(int(v) for v in np.atleast_1d(n))
        out.add((a, b, n) if a < b or (a == b and n > tuple(-v for v in n)) else (b, a, tuple(-v for v in n)))
    return out


def list_keys(contacts):
    if not contacts:
        return set()
    return contact_keys([c[0] for c in contacts], [c[1] for c in contacts], [c[2] for c in contacts])


def timed(fn, *a, **kw):
    """`stability_common.timed` with the refusal as "Type: message"."""
    out, t, exc = timed_call(fn, *a, **kw)
    return out, t, None if exc is None else f"{type(exc).__name__}: {exc}"


def verdict_of(c, err):
    return "error" if c is None else f"{c.verdict} ({c.order})"


def row_for(kind, pressure):
    """One packing of the sweep: gaps, contact rules, σ gap, verdicts and times."""
    from jamcert.snap import snap_to_contact

    p, stats = cached_packing(kind, pressure)
    row = {"kind": kind, "p": pressure, "p_final": stats.get("pressure_final"), "n": p.n,
           "md_s": stats.get("md_cpu_s"), "md_list": p.contacts is not None}
    snap, row["t_snap"], row["snap_error"] = timed(snap_to_contact, p)
    c_md, row["t_cert"], err_md = timed(certify, p)
    bare = p.replace(contacts=None)
    c_bare, row["t_cert_bare"], err_bare = timed(certify, bare)
    row["v_unsnapped"] = verdict_of(c_md, err_md)
    row["v_bare"] = verdict_of(c_bare, err_bare)
    row["reason_unsnapped"] = (c_md.reason if c_md else err_md)[:160]
    row["reason_bare"] = (c_bare.reason if c_bare else err_bare)[:160]
    if c_md is not None:
        ns = c_md.checks.get("null_spaces", {})
        row.update({"sigma_min": ns.get("sigma_min"), "zero_rtol": ns.get("zero_rtol"),
                    "sigma_gap": ns.get("gap"), "n_stresses": c_md.n_stresses,
                    "zeta_max_md": c_md.checks.get("contact_zeta_max")})
    if snap is None:
        row["v_snapped"] = "error"
        return row
    ref = snap.packing
    c_ref, row["t_cert_snapped"], err_ref = timed(certify, ref)
    row["v_snapped"] = verdict_of(c_ref, err_ref)
    row["m_ref"] = len(ref.contacts)
    # the reference contacts' gaps in the unsnapped packing, and every other pair's
    net = contact_network(bare.replace(contacts=ref.contacts), tol=certify.__kwdefaults__["contact_tol"],
                          n_near=None, check_overlaps=False)
    z = net.zeta
    row.update({"gap_median": float(np.median(z)), "gap_max": float(z.max()),
                "gap_min": float(z.min()),
                "other_min": float(net.near["zeta"].min()) if net.near["zeta"].size else None,
                "false_rule": int(net.unlisted["i"].size) if net.unlisted else 0,
                "missing_rule": int(np.sum(z > net.tol))})
    ref_keys = list_keys(ref.contacts)
    md_keys = list_keys(p.contacts)
    row["false_md"] = len(md_keys - ref_keys) if p.contacts is not None else None
    row["missing_md"] = len(ref_keys - md_keys) if p.contacts is not None else None
    # the unsnapped packing with the reference network: the right contacts, gaps ~1/p
    c_net, row["t_cert_refnet"], err_net = timed(certify, p, contacts=ref.contacts)
    row["v_refnet"] = verdict_of(c_net, err_net)
    row["reason_refnet"] = (c_net.reason if c_net else err_net)[:160]
    if c_net is not None:
        ns = c_net.checks.get("null_spaces", {})
        row.update({"sigma_min_refnet": ns.get("sigma_min"), "zero_rtol_refnet": ns.get("zero_rtol"),
                    "sigma_gap_refnet": ns.get("gap")})
    move = ref.centers - p.centers
    move -= move.mean(axis=0)  # a periodic packing's snap may translate it
    row["snap_move_median"] = float(np.median(np.linalg.norm(move, axis=1))) / p.length_unit()
    return row


def plot(rows, path):
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for kind, mk in (("disks", "o"), ("ellipses", "s")):
        rs = [r for r in rows if r["kind"] == kind and r.get("gap_median") is not None]
        if not rs:
            continue
        p = [r["p"] for r in rs]
        ax.loglog(p, [max(r["gap_median"], 1e-17) for r in rs], mk + "-",
                  label=f"{kind}: median ζ of the reference contacts")
        ax.loglog(p, [r["other_min"] for r in rs], mk + ":", label=f"{kind}: smallest ζ of the other pairs")
        bx.loglog(p, [r["sigma_min_refnet"] for r in rs], mk + "-",
                  label=f"{kind}: σ_min/σ_max, reference network")
        bx.loglog(p, [r["sigma_min"] or np.nan for r in rs], mk + ":", label=f"{kind}: σ_min/σ_max, MD list")
    pp = np.array([1e3, 1e10])
    ax.loglog(pp, 1.0 / pp, "k--", lw=0.8, label="1/p")
    ax.axhline(1e-9, color="grey", lw=0.8, label="contact_tol = 1e-9")
    ax.set_xlabel("reduced pressure p (target)")
    ax.set_ylabel("ζ in the unsnapped packing")
    ax.legend(fontsize=7)
    bx.set_xlabel("reduced pressure p (target)")
    bx.set_ylabel("smallest singular value of A (relative)")
    bx.legend(fontsize=7)
    save_figure(fig, path)


def main(argv=None):
    ap = quick_parser(__doc__, "disks only, p = 1e3, 1e6, 1e10")
    args = ap.parse_args(argv)
    kinds = ["disks"] if args.quick else list(KINDS)
    exps = [3, 6, 10] if args.quick else range(3, 11)
    t0 = time.process_time()
    rows = [row_for(kind, 10.0 ** e) for kind in kinds for e in exps]
    fmt = {"p": ".0e", "p_final": ".2e"}
    print("## Gaps and contact rules\n")
    print(markdown_table(rows, ["kind", "p", "p_final", "m_ref", "gap_median", "gap_max", "other_min",
                                "missing_rule", "false_rule", "missing_md", "false_md",
                                "snap_move_median"], fmt))
    for kind in kinds:
        rs = [r for r in rows if r["kind"] == kind and r.get("gap_median", 0) > 0]
        if len(rs) >= 2:
            p, gap, p_final = ([r[k] for r in rs] for k in ("p", "gap_median", "p_final"))
            print(f"\n{kind}: slope of log(median gap) against log p: {loglog_slope(p, gap):.3f} "
                  f"(against log p_final: {loglog_slope(p_final, gap):.3f})")
    print("\n## Approximate stress and verdicts\n")
    print(markdown_table(rows, ["kind", "p", "sigma_min", "sigma_gap", "sigma_min_refnet",
                                "zero_rtol_refnet", "sigma_gap_refnet", "v_unsnapped", "v_bare",
                                "v_refnet", "v_snapped"], fmt))
    print("\n## Reasons\n")
    print(markdown_table(rows, ["kind", "p", "reason_unsnapped", "reason_bare", "reason_refnet"], fmt))
    print("\n## CPU times (s)\n")
    print(markdown_table(rows, ["kind", "p", "md_s", "t_snap", "t_cert", "t_cert_bare", "t_cert_refnet",
                                "t_cert_snapped"], {**fmt, **dict.fromkeys(
                                    ["md_s", "t_snap", "t_cert", "t_cert_bare", "t_cert_refnet",
                                     "t_cert_snapped"], ".2f")}))
    write_chart(plot, (rows,), "stability_distance.png", t0)


if __name__ == "__main__":
    main()
