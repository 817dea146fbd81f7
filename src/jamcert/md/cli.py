"""The ``jamcert generate`` subcommand (hooked into :mod:`jamcert.cli`).

Example::

    jamcert generate 1000 --dim 2 --ratio 2 --mixture binary --pressure 1e6 --seed 1 \\
        -o packing.json --checkpoint packing.ck.npz --resume
"""

from __future__ import annotations

import json
import sys

from ..io import atomic_write, json_ready, save_packing


def add_generate_parser(subparsers):
    """Add the ``generate`` subcommand to an argparse ``subparsers`` object."""
    g = subparsers.add_parser(
        "generate", help="generate a jammed packing by event-driven MD (Lubachevsky-Stillinger)")
    g.add_argument("n", type=int, help="number of particles")
    g.add_argument("--dim", type=int, choices=(2, 3), default=2)
    g.add_argument("--ratio", type=float, default=1.0,
                   help="aspect ratio alpha >= 1 (1: disks/spheres; 3D shape 1 : alpha^beta : alpha)")
    g.add_argument("--beta", type=float, default=0.5, help="3D middle-axis exponent (default 0.5)")
    g.add_argument("--mixture", choices=("mono", "binary"), default="mono",
                   help="binary: one third of the particles 1.4x larger")
    g.add_argument("--pressure", type=float, default=1e6,
                   help="target reduced pressure PV/(NkT) (default 1e6)")
    g.add_argument("--density", type=float, default=None, help="stop at this packing fraction")
    g.add_argument("--seed", type=int, default=None, help="random seed (reproducible runs)")
    g.add_argument("--max-collisions", type=int, default=None)
    g.add_argument("-o", "--output", required=True, help="packing file (.json or .npz)")
    g.add_argument("--checkpoint", default=None, help="checkpoint file (npz), written periodically")
    g.add_argument("--resume", action="store_true", help="continue from --checkpoint if it exists")
    g.add_argument("--forces", default=None,
                   help="also write the contact forces and statistics to this JSON file")
    g.add_argument("--snap", action="store_true",
                   help="write the packing snapped to the jamming point of its contact network "
                        "(jamcert.snap); on failure the MD state is written and a warning printed")
    g.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    g.set_defaults(handler=run_generate)
    return g


def run_generate(args):
    """Handler of ``jamcert generate``: generate, then write the packing atomically."""
    from ..errors import InvalidPackingError
    from .generate import generate_packing

    if args.n < 2:
        raise InvalidPackingError(f"generate: n must be >= 2 (got {args.n})")
    if not args.ratio >= 1.0:
        raise InvalidPackingError(f"generate: --ratio must be >= 1 (got {args.ratio})")
    if not args.pressure > 1.0:
        raise InvalidPackingError(f"generate: --pressure must be > 1 (got {args.pressure})")
    if args.resume and args.checkpoint is None:
        raise InvalidPackingError("generate: --resume needs --checkpoint FILE")
    packing, contacts, forces, stats = generate_packing(
        args.n, args.dim, ratio=args.ratio, beta=args.beta, mixture=args.mixture,
        target_pressure=args.pressure, target_density=args.density, rng=args.seed,
        progress=not args.quiet, checkpoint=args.checkpoint, resume=args.resume,
        max_collisions=args.max_collisions)
    summary = {k: json_ready(v) for k, v in stats.items() if k not in ("history",)}
    if args.snap:
        from ..snap import SnapError, snap_to_contact

        try:
            snap = snap_to_contact(packing, forces=forces)
        except SnapError as exc:  # keep the (expensive) MD result
            print(f"jamcert generate: warning: not snapped: {exc}", file=sys.stderr)
        else:
            packing, forces = snap.packing, snap.forces
            contacts = list(packing.contacts)
            summary["snap"] = json_ready(snap.as_dict())
            summary["phi"] = packing.volume_fraction()
    write_packing(packing, args.output)
    if args.forces:
        with atomic_write(args.forces, "w", encoding="utf-8") as fh:
            json.dump({"contacts": [[i, j, list(n)] for i, j, n in contacts],
                       "forces": [float(x) for x in forces], "stats": summary}, fh)
    phi = summary["phi"]
    print(f"wrote {args.output}: N = {packing.n}, phi = {phi:.6f}, "
          f"p = {stats['pressure_final']:.3g}, Z = {stats['z_mean']:.3f}, "
          f"rattlers = {stats['n_rattlers']}, contacts = {len(contacts)}, "
          f"{stats['collisions']} collisions in {stats['wall_time']:.1f} s", file=sys.stdout)
    if "snap" in summary:
        sn = summary["snap"]
        print(f"snapped ({sn['method']}): max |zeta| {sn['zeta_before']:.3g} -> "
              f"{sn['zeta_after']:.3g}, sizes x {sn['scale']:.9g}, max move "
              f"{sn['max_translation']:.3g} semiaxes / {sn['max_rotation']:.3g} rad, "
              f"{len(sn['added'])} contact(s) added, {len(sn['dropped'])} dropped",
              file=sys.stdout)
    return 0


def write_packing(packing, path):
    """Write the packing with its contacts atomically (jamcert.io's native writer)."""
    save_packing(packing, path)
