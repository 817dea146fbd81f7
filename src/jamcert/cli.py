"""The ``jamcert`` command.

Exit status: 0 when the analysis ran (whatever the verdict), 2 for invalid input (a
one-line message naming the problem), 1 for an internal failure.
"""

from __future__ import annotations

import argparse
import sys
import traceback

from .errors import InvalidPackingError, JamcertError

from .opt.solve import LP_SOLVERS as SOLVERS


def _build_parser():
    ap = argparse.ArgumentParser(prog="jamcert", description="Certify that packings of hard "
                                 "disks, spheres, ellipses and ellipsoids are jammed.")
    sub = ap.add_subparsers(dest="command", required=True)

    c = sub.add_parser("certify", help="certify a packing file or a built-in scene")
    src = c.add_mutually_exclusive_group(required=True)
    src.add_argument("file", nargs="?", help="packing file (.json or .npz, jamcert native format)")
    src.add_argument("--scene", help="a built-in scene (see `jamcert scenes`)")
    c.add_argument("--json", action="store_true", help="print the certificate JSON")
    c.add_argument("-o", "--output", help="also write the certificate JSON to this file")
    c.add_argument("--contact-tol", type=float, default=None,
                   help="contacts are pairs with |zeta| <= X (default 1e-9)")
    c.add_argument("--gap-tol", type=float, default=None,
                   help="also count pairs with Euclidean gap <= X (length units) as contacts")
    c.add_argument("--rank-rtol", type=float, default=None,
                   help="singular values of A below X*sigma_max are zero (default: 1e-9 plus the gap "
                        "rule; MD packings at finite pressure need ~1e-3, see docs/md.md)")
    c.add_argument("--solver", choices=SOLVERS, default="clarabel", help="LP/SDP backend")
    c.add_argument("--rigorous", action="store_true",
                   help="attempt a rigorous positive-definiteness proof for 'jammed'")
    c.add_argument("--keep-rattlers", action="store_true", help="do not exclude rattlers")
    c.add_argument("--snap", action="store_true",
                   help="first move the particles to the jamming point of the packing's contact "
                        "network (jamcert.snap; for nearly jammed packings, e.g. from MD)")
    c.add_argument("--snapped-output", metavar="FILE",
                   help="with --snap: write the snapped packing to FILE (.json or .npz)")
    c.add_argument("--plot", metavar="OUT.png", help="draw the packing, forces and motion (2D)")

    sub.add_parser("scenes", help="list the built-in scenes")
    try:
        from .md.cli import add_generate_parser
    except ImportError:  # the generator is optional at import time
        add_generate_parser = None
    if add_generate_parser is not None:
        add_generate_parser(sub)
    from .warmup import add_warmup_parser

    add_warmup_parser(sub)
    return ap


def _cmd_scenes(args):
    from .scenes import SCENES

    width = max(len(k) for k in SCENES)
    for name, entry in SCENES.items():
        expected, order, desc = entry[1], entry[2], entry[3]
        order = f", order {order}" if order else ""
        print(f"{name:<{width}}  {expected}{order}: {desc}")
    return 0


def _cmd_certify(args):
    from .pipeline.certify import certify
    from .tolerances import DEFAULT_CONTACT_TOL

    if args.scene:
        from .scenes import SCENES, scene

        if args.scene not in SCENES:
            raise InvalidPackingError(f"--scene: unknown scene {args.scene!r} "
                                      f"(choose from {', '.join(SCENES)})")
        packing = scene(args.scene)
    else:
        from .io import load_packing

        packing = load_packing(args.file)
    tol = DEFAULT_CONTACT_TOL if args.contact_tol is None else args.contact_tol
    if not tol >= 0:
        raise InvalidPackingError(f"--contact-tol must be >= 0 (got {args.contact_tol})")
    if args.rank_rtol is not None and not 0 <= args.rank_rtol < 1:
        raise InvalidPackingError(f"--rank-rtol must be in [0, 1) (got {args.rank_rtol})")
    if args.snapped_output and not args.snap:
        raise InvalidPackingError("--snapped-output needs --snap")
    snap = None
    if args.snap:
        from .snap import snap_to_contact

        snap = snap_to_contact(packing)
        packing = snap.packing
        print(f"snapped: max |zeta| {snap.zeta_before:.3g} -> {snap.zeta_after:.3g} in "
              f"{snap.iterations} Newton steps, sizes x {snap.scale:.9g}, max move "
              f"{snap.max_translation:.3g} (smallest semiaxes), {snap.max_rotation:.3g} rad",
              file=sys.stderr)
        if args.snapped_output:
            from .io import save_packing

            save_packing(packing, args.snapped_output)
    cert = certify(packing, contact_tol=tol, gap_tol=args.gap_tol, solver=args.solver,
                   rigorous=args.rigorous, keep_rattlers=args.keep_rattlers, rank_rtol=args.rank_rtol)
    if snap is not None:
        cert.checks["snap"] = snap.as_dict()
    if args.output:
        cert.save(args.output)
    print(cert.to_json() if args.json else cert.summary())
    if args.plot:
        from .plot import plot_certificate, save_figure

        if packing.dim != 2:
            raise InvalidPackingError(f"--plot: only 2D packings are drawn (this one is {packing.dim}D)")
        save_figure(plot_certificate(packing, cert), args.plot)
    return 0


def main(argv=None):
    ap = _build_parser()
    args = ap.parse_args(argv)
    from .warmup import announce_compiling

    announce_compiling(args)  # a cold numba cache: say so before paying for it
    try:
        if args.command == "scenes":
            return _cmd_scenes(args)
        if args.command == "certify":
            return _cmd_certify(args)
        return args.handler(args)
    except (InvalidPackingError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"jamcert: error: {msg}", file=sys.stderr)
        return 2
    except JamcertError as exc:
        print(f"jamcert: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("jamcert: interrupted", file=sys.stderr)
        return 130
    except Exception:  # noqa: BLE001 - the last line of defence of a CLI
        traceback.print_exc()
        print("jamcert: internal error (see the traceback above)", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
