"""The ``jamcert`` command.

Every path ends in one of these exit statuses (README, "Command line"), with at most one
line on stderr for a failure (``--debug`` adds the traceback):

====  ==============================================================================
0     the command did its work; for ``certify``: a certificate, whatever the verdict
1     internal failure: nothing was written
2     invalid input: an option, a file or a packing (the line names it and the value)
130   interrupted (Ctrl-C)
141   stdout was closed early (a broken pipe, e.g. ``| head -1``); files are complete
====  ==============================================================================

A batch of ``certify`` (several files, ``--jobs``, ``--frames``, ``--results``,
``--scheduler``) takes the worst of its rows (`jamcert.batch.exit_status`: 0 every packing
certified, 2 some invalid input, 1 some internal error or a dead worker), 130 on SIGINT
and 143 on SIGTERM (docs/batches.md).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import math
import os
import sys
import traceback
import warnings

from .errors import InvalidPackingError, JamcertError, MissingExtraError
from .opt.solve import LP_SOLVERS as SOLVERS
from .opt.solve import SDP_SOLVERS
from .pipeline.routes import METHODS

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_BROKEN_PIPE = 0, 1, 2, 130, 141
FIGURE_EXTS = (".png", ".pdf", ".svg", ".eps", ".ps", ".jpg", ".jpeg", ".tif", ".tiff", ".webp")


class UsageError(Exception):
    """A command-line argument argparse refused (exit 2, one line)."""


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors: ``jamcert certify: error: … (see --help)``."""

    def error(self, message):
        raise UsageError(f"{self.prog}: error: {message} (see `{self.prog} --help`)")


def _version():
    """The installed distribution's version (the package's own __init__ is above cli's reach)."""
    try:
        return importlib.metadata.version("jamcert")
    except importlib.metadata.PackageNotFoundError:  # run from a source tree
        return "(not installed)"


def build_parser():
    ap = Parser(prog="jamcert", description="Certify that packings of hard disks, spheres, ellipses "
                "and ellipsoids are jammed (Donev et al., Phys. Rev. E 75, 051304, 2007).")
    ap.add_argument("--version", action="version", version=f"jamcert {_version()}")
    ap.add_argument("--debug", action="store_true", help="show the traceback of an internal failure")
    # on the subcommands too, without overwriting the top-level flag when absent
    debug = Parser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the traceback of an internal failure")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    c = sub.add_parser("certify", parents=[debug], help="certify a packing file or a built-in scene",
                       description="Certify whether a packing is jammed (Section V.C of the paper).")
    src = c.add_mutually_exclusive_group(required=True)
    src.add_argument("files", nargs="*", default=[], metavar="FILE",
                     help="packing file: jamcert's .json/.npz, or GSD, LAMMPS data or dump, extended "
                     "XYZ, packing-generation .xyzd (docs/formats.md); several make a batch")
    src.add_argument("--scene", help="a built-in scene (see `jamcert scenes`)")
    _add_read_options(c, "--format")
    c.add_argument("--json", action="store_true", help="print the certificate JSON instead of the summary")
    c.add_argument("-o", "--output", metavar="CERT.json", help="also write the certificate JSON to this file")
    c.add_argument("--contact-tol", type=float, default=None, metavar="X",
                   help="contacts are pairs with |zeta| <= X (default 1e-9)")
    c.add_argument("--gap-tol", type=float, default=None, metavar="H",
                   help="also count pairs with Euclidean gap <= H (length units) as contacts")
    c.add_argument("--rank-rtol", type=float, default=None, metavar="R",
                   help="singular values of A below R*sigma_max are zero (default: 1e-9 plus the gap "
                        "rule; MD packings at finite pressure need ~1e-3, see docs/md.md)")
    c.add_argument("--solver", choices=SOLVERS, default="clarabel",
                   help=f"LP backend; the pre-stress SDP uses it if it solves SDPs "
                        f"({', '.join(SDP_SOLVERS)}), else clarabel (recorded in checks.route)")
    c.add_argument("--method", choices=METHODS, default="auto",
                   help="the route: dense (SVD, H_V, pre-stress SDP), sparse (shift-invert, H_k, "
                        "bundle method) or auto (default: measured rules with fallbacks, "
                        "docs/auto.md; checks.route records what ran)")
    c.add_argument("--rigorous", action="store_true",
                   help="attempt a rigorous positive-definiteness proof for 'jammed'")
    c.add_argument("--keep-rattlers", action="store_true", help="do not exclude rattlers")
    c.add_argument("--trust-contacts", action="store_true",
                   help="analyse an explicit contact list as given even when it leaves out touching "
                        "pairs (checks.unlisted_touching); by default a 'not_jammed' of such a list "
                        "is reported 'inconclusive'")
    c.add_argument("--snap", action="store_true",
                   help="first move the particles to the jamming point of the packing's contact "
                        "network (jamcert.snap; for nearly jammed packings, e.g. from MD)")
    c.add_argument("--snapped-output", metavar="FILE",
                   help="with --snap: write the snapped packing to FILE (any format of docs/formats.md, "
                        "by extension)")
    c.add_argument("--plot", metavar="OUT.png",
                   help="draw the packing, forces and motion (3D: shadows on the xy plane; see jamcert plot)")
    from .batch import add_batch_options

    add_batch_options(c)  # several files, --jobs, --frames, --results, --scheduler: jamcert.batch

    v = sub.add_parser("convert", parents=[debug], help="convert a packing file to another format",
                       description="Read a packing in one format and write it in another (docs/formats.md); "
                       "the output is written atomically.")
    v.add_argument("input", metavar="IN", help="the packing file to read")
    v.add_argument("output", metavar="OUT", help="the file to write (its extension chooses the format)")
    _add_read_options(v, "--format-in")
    v.add_argument("--format-out", choices=_format_names(), default=None, metavar="G",
                   help="the output's format, when its extension does not say")

    _add_export_parsers(sub, debug)

    sub.add_parser("scenes", parents=[debug], help="list the built-in scenes",
                   description="List the built-in scenes with their expected verdicts.")
    _add_plot_parser(sub, debug)
    from .md.cli import add_generate_parser
    from .warmup import add_warmup_parser

    for added in (add_generate_parser(sub), add_warmup_parser(sub)):
        added.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                           help="show the traceback of an internal failure")
    return ap


def _add_packing_source(p):
    """One packing: ``FILE`` (with the read options) or ``--scene NAME``."""
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("file", nargs="?", help="the packing file (any format of docs/formats.md)")
    src.add_argument("--scene", help="a built-in scene (see `jamcert scenes`)")
    _add_read_options(p, "--format")


# ──── export and second-opinion (jamcert.export, docs/exports.md) ─────────────

def _add_export_parsers(sub, debug):
    """``jamcert export`` and ``jamcert second-opinion``."""
    e = sub.add_parser("export", parents=[debug], help="write a certificate with its packing for other tools",
                       description="Write the analysis of a packing (contacts with forces, normals and "
                       "points; contact numbers, rattlers; floppy modes, unjamming motion) as CSV, NPZ, "
                       "GraphML, VTK .vtp (ParaView) or GSD with bonds (OVITO), by extension "
                       "(docs/exports.md).")
    _add_packing_source(e)
    e.add_argument("--certificate", metavar="C.json",
                   help="the certificate of this packing (jamcert certify -o); default: certify it now "
                        "with the default options")
    e.add_argument("-o", "--output", action="append", required=True, metavar="OUT",
                   help="a file to write, repeatable: .csv / .contacts.csv, .particles.csv, .modes.csv, "
                        ".npz, .graphml, .vtp, .gsd")
    e.set_defaults(handler=_cmd_export)
    s = sub.add_parser("second-opinion", parents=[debug], help="check another code's contact forces",
                       description="Read contact forces from another code (a LAMMPS local dump of "
                       "compute pair/local, or a CSV of i, j, [image,] f), match them to jamcert's "
                       "contacts and report |A f|/(|A| |f|), the unmatched pairs and the agreement "
                       "with jamcert's self-stress (docs/exports.md).")
    s.add_argument("file", metavar="PACKING", help="the packing file")
    s.add_argument("forces", metavar="FORCES", help="the forces: a LAMMPS local dump, or a .csv")
    _add_read_options(s, "--format")
    s.add_argument("--certificate", metavar="C.json", help="jamcert's certificate of the packing; default: "
                   "certify it now")
    s.add_argument("--forces-format", choices=("lammps", "csv"), default=None,
                   help="default: csv for .csv files, else lammps")
    s.add_argument("--columns", default=None, metavar="i=NAME,j=NAME,f=NAME",
                   help="the columns of i, j and f, e.g. i=c_1[1],j=c_1[2],f=c_2[2] (compute columns are "
                        "never guessed; found by name: patom1, patom2, force in LAMMPS, i, j, f or force "
                        "in CSV)")
    s.add_argument("--id-offset", type=int, default=None, metavar="K",
                   help="particle index = ID - K (default: 1 for LAMMPS, 0 for CSV)")
    s.add_argument("--forces-frame", type=int, default=None, metavar="K",
                   help="the frame of a LAMMPS dump (default: the last)")
    s.add_argument("--scaling", choices=("normal", "pw"), default=None,
                   help="normal: Euclidean normal forces (default for LAMMPS); pw: jamcert's PW scaling "
                        "(default for CSV)")
    s.add_argument("--json", action="store_true", help="print the comparison as JSON")
    s.set_defaults(handler=_cmd_second_opinion, scene=None)


def _certificate_for(args, packing):
    """The certificate named by --certificate, else one computed now (printed as a note)."""
    from .pipeline.certificate import Certificate

    if args.certificate:
        return Certificate.load(args.certificate)
    from .pipeline.certify import certify

    cert = certify(packing)
    print(f"certified: {cert.verdict}" + (f" (order {cert.order})" if cert.order else "")
          + " with the default options (--certificate reads a saved one)", file=sys.stderr)
    return cert


def _cmd_export(args):
    from .export import analysis_tables, export_analysis, export_kind

    kinds = [export_kind(path) for path in args.output]
    for path in args.output:
        _check_output("--output", path, tuple(e for x in _export_exts() for e in x))
    packing = _load(args)[0]
    cert = _certificate_for(args, packing)
    floppy = any(ex.name == "npz" or which == "modes" for ex, which in kinds)
    analysis = analysis_tables(packing, cert, floppy=floppy, source=args.certificate or "certificate")
    for path in args.output:
        print(f"{path}: {export_analysis(analysis, path)}, {analysis.m} contacts, {packing.n} particles")
    for note in analysis.notes:  # what the certificate does not store and was recomputed
        print(f"note: {note}")
    return EXIT_OK


def _export_exts():
    from .export import EXPORTS

    return [ex.extensions for ex in EXPORTS.values()]


def _cmd_second_opinion(args):
    import json

    from .export import read_forces, second_opinion

    columns = None
    if args.columns:
        try:
            columns = dict(item.split("=", 1) for item in args.columns.split(","))
        except ValueError:
            raise _bad("--columns", "must be i=NAME,j=NAME,f=NAME", args.columns) from None
    packing = _load(args)[0]
    other = read_forces(args.forces, format=args.forces_format, columns=columns, id_offset=args.id_offset,
                        frame=args.forces_frame, scaling=args.scaling)
    result = second_opinion(packing, other, _certificate_for(args, packing))
    if args.json:
        from .io import json_ready

        print(json.dumps(json_ready(result.as_dict()), indent=1))
    else:
        print(result.report())
    return EXIT_OK


def _format_names():
    from .io.formats import FORMATS

    return list(FORMATS)


def _add_read_options(parser, format_option):
    """--format (or --format-in), --frame and --dim: how a packing file is read."""
    parser.add_argument(format_option, dest="format_in", choices=_format_names(), default=None, metavar="F",
                        help=f"the file's format ({', '.join(_format_names())}); default: from the extension")
    parser.add_argument("--frame", type=int, default=None, metavar="K",
                        help="the frame of a trajectory (GSD, LAMMPS dump, extended XYZ); negative counts "
                             "from the end; default: the last")
    parser.add_argument("--dim", type=int, choices=(2, 3), default=None,
                        help="2 or 3, for LAMMPS and extended XYZ files that do not say (default: 2D when "
                             "every particle is at one z and rotates about z)")


def _cmd_scenes(args):
    from .scenes import SCENES

    width = max(len(k) for k in SCENES)
    for name, entry in SCENES.items():
        order = f", order {entry.order}" if entry.order else ""
        print(f"{name:<{width}}  {entry.verdict}{order}: {entry.description}")
    return EXIT_OK


def _bad(option, msg, value):
    return InvalidPackingError(f"{option}: {msg} (got {value!r})")


def _check_output(option, path, exts=None, format=None):
    """Refuse an output path before any work: unknown format (``exts``, else a packing
    format of jamcert.io.FORMATS), missing or read-only folder."""
    if path is None:
        return
    if exts is None:
        from .io import format_of

        try:
            format_of(path, format)
        except InvalidPackingError:
            from .io import FORMATS

            exts = tuple(e for f in FORMATS.values() for e in f.extensions)
            raise _bad(option, f"the format comes from the extension: {', '.join(exts)}", path) from None
    elif not path.lower().endswith(exts):
        raise _bad(option, f"the format comes from the extension: {', '.join(exts)}", path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise _bad(option, f"folder {folder} does not exist", path)
    if not os.access(folder, os.W_OK | os.X_OK):
        raise _bad(option, f"folder {folder} is not writable", path)
    if os.path.isdir(path):
        raise _bad(option, "is a directory", path)


def _check_certify_args(args):
    """Every option of ``certify`` checked before any work (exit 2 with one line)."""
    for option, value in (("--contact-tol", args.contact_tol), ("--gap-tol", args.gap_tol)):
        if value is not None and not (math.isfinite(value) and value >= 0):
            raise _bad(option, "must be a finite number >= 0", value)
    if args.rank_rtol is not None and not 0 <= args.rank_rtol < 1:
        raise _bad("--rank-rtol", "must be in [0, 1)", args.rank_rtol)
    if args.snapped_output and not args.snap:
        raise InvalidPackingError("--snapped-output needs --snap")
    _check_output("--output", args.output, (".json",))
    _check_output("--snapped-output", args.snapped_output)
    _check_output("--plot", args.plot, FIGURE_EXTS)


def _load(args):
    """The packing to certify, with the file's metadata and unknown fields (kept for
    --snapped-output)."""
    if args.scene:
        from .scenes import SCENES, scene

        for option, value in (("--format", args.format_in), ("--frame", args.frame), ("--dim", args.dim)):
            if value is not None:
                raise _bad(option, "reads a FILE, not a --scene", value)
        if args.scene not in SCENES:
            raise _bad("--scene", f"unknown scene (choose from {', '.join(SCENES)})", args.scene)
        return scene(args.scene), {}, {}
    from .io import read_packing

    return read_packing(args.file, args.format_in, frame=args.frame, dim=args.dim)


def snap_report(snap: dict) -> list[str]:
    """The report lines of a snap (``checks.snap``: every number printed is in it).

    Parameters
    ----------
    snap : dict
        `jamcert.snap.SnapResult.as_dict`.
    """
    if not snap.get("ok", True):
        return [f"snap:      failed: {snap['error']}", "snap:      the packing is certified as given"]
    after = f" (tried before: {snap['newton_error']})" if snap.get("newton_error") else ""
    if snap["method"] == "sqp":
        route = f"SQP{after}: {snap['sqp_iterations']} SQP steps, then {snap['iterations']} Newton steps"
    elif snap["method"] == "lp":
        route = f"LP chain{after}: {snap['lp_iterations']} LPs, then {snap['iterations']} Newton steps"
    else:
        route = f"Newton: {snap['iterations']} Newton steps"
    prop = snap.get("proposal")
    proposed = [] if not prop else [
        f"proposed:  {prop['proposed']} contacts from the gaps (zeta <= {prop['zeta_max']:.3g}, next "
        f"{'none' if prop['zeta_next'] is None else format(prop['zeta_next'], '.3g')}); "
        f"{prop['overlapping']} overlapping input pair(s), smallest zeta {prop['zeta_min']:.3g}"]
    return proposed + [
        f"snapped:   by {route}",
        f"snap:      max |zeta| {snap['zeta_before']:.3g} -> {snap['zeta_after']:.3g}; contacts: "
        f"{len(snap['added'])} added, {len(snap['dropped'])} dropped; sizes x {snap['scale']:.9g}",
        f"snap move: max {snap['max_translation']:.3g} (smallest semiaxes), {snap['max_rotation']:.3g} rad",
    ]


def _cmd_certify(args):
    from .batch import certify_packing, is_batch, run_batch
    from .tolerances import DEFAULT_CONTACT_TOL

    _check_certify_args(args)
    if is_batch(args):
        return run_batch(args)
    args.file = args.files[0] if args.files else None
    packing, metadata, extra = _load(args)
    tol = DEFAULT_CONTACT_TOL if args.contact_tol is None else args.contact_tol
    cert, snap, packing = certify_packing(
        packing, snap=args.snap, contact_tol=tol, gap_tol=args.gap_tol, solver=args.solver,
        rigorous=args.rigorous, keep_rattlers=args.keep_rattlers, rank_rtol=args.rank_rtol,
        trust_contacts=args.trust_contacts, method=args.method)
    if args.snapped_output and snap["ok"]:
        from .io import write_packing

        write_packing(packing, args.snapped_output, metadata={**metadata, "snap": snap}, extra=extra)
    if args.plot:
        from .plot import plot_certificate, save_figure

        save_figure(plot_certificate(packing, cert), args.plot)
    if args.output:
        cert.save(args.output)
    # the report is printed last: a closed stdout (broken pipe) leaves every file complete
    if args.json:
        print(cert.to_json())
    else:
        print("\n".join(([] if snap is None else snap_report(snap)) + [cert.summary()]))
    return EXIT_OK


def _cmd_convert(args):
    """``jamcert convert IN OUT``: read, then write atomically; one line on stdout."""
    from .io import format_of, read_packing, write_packing

    _check_output("OUT", args.output, format=args.format_out)
    fmt_in = format_of(args.input, args.format_in, option="--format-in")
    pf = read_packing(args.input, fmt_in.name, frame=args.frame, dim=args.dim)
    fmt_out = format_of(args.output, args.format_out, option="--format-out")
    write_packing(pf.packing, args.output, fmt_out.name, metadata=pf.metadata, extra=pf.extra)
    p = pf.packing
    frame = pf.metadata.get("source", {}).get("frame")
    where = f" frame {frame}" if frame is not None else ""
    print(f"{args.input} ({fmt_in.name}{where}) -> {args.output} ({fmt_out.name}): {p.n} particles, "
          f"{p.dim}D, {'periodic' if p.periodic else 'no box'}, {int(p.frozen.sum())} frozen")
    return EXIT_OK



# --------------------------------------------------------------------------- jamcert plot
def _add_plot_parser(sub, debug):
    """``jamcert plot FILE [--certificate C.json] [--animate A.gif] [--basin] -o OUT.png``."""
    from .plot.basin import COORDINATES

    names = sorted(set(COORDINATES[2] + COORDINATES[3]))
    p = sub.add_parser("plot", parents=[debug], help="draw a packing, its forces, motion and jamming basin",
                       description="Draw a packing with its contact network; with a certificate its "
                       "forces (width and colour), rattlers and unjamming motion; optionally an "
                       "animation of the motion and the map of delta~ of Eq. (28) (docs/pictures.md). "
                       "Files are written atomically; the format comes from the extension.")
    _add_packing_source(p)
    p.add_argument("--certificate", metavar="C.json", help="a certificate from `jamcert certify -o C.json`")
    p.add_argument("-o", "--output", metavar="OUT.png", help="the picture (.png, .svg, .pdf, ...)")
    p.add_argument("--animate", metavar="A.gif", help="an animation of the certificate's unjamming motion "
                   "(.gif; .mp4 when ffmpeg is present)")
    p.add_argument("--frames", type=int, default=40, help="frames of the animation (default 40)")
    p.add_argument("--basin", action="store_true", help="add the map of delta~ (Eq. 28) of the one "
                   "mobile particle beside the packing")
    p.add_argument("--basin-axes", default="x,y", metavar="A,B",
                   help=f"the slice of the basin map, two of {', '.join(names)} (default x,y)")
    p.add_argument("--extent", type=float, default=None, metavar="E",
                   help="the basin map spans [-E, E] on each axis (default 0.05 of the particle size, "
                        "0.3 rad for rotations)")
    p.add_argument("--particle", type=int, default=None, metavar="K",
                   help="the basin map moves particle K, the others held fixed (default: the only "
                        "mobile particle)")
    p.add_argument("--delta", type=float, default=None, metavar="D",
                   help="fill the jamming basin J(D) = {delta~ <= D} on the map")
    p.add_argument("--axis", choices=("x", "y", "z"), default="z",
                   help="3D packings: the axis they are projected along (default z)")
    p.set_defaults(handler=_cmd_plot)


def _check_plot_args(args):
    from .plot import ANIMATION_EXTS
    from .plot.basin import COORDINATES

    if not args.output and not args.animate:
        raise InvalidPackingError("jamcert plot: nothing to write: give -o OUT.png and/or --animate A.gif")
    _check_output("--output", args.output, FIGURE_EXTS)
    _check_output("--animate", args.animate, tuple(ANIMATION_EXTS))
    if args.animate and not args.certificate:
        raise _bad("--animate", "needs --certificate C.json with an unjamming motion "
                   "(`jamcert certify FILE -o C.json`)", args.animate)
    if args.frames < 2:
        raise _bad("--frames", "must be >= 2", args.frames)
    axes = tuple(a.strip() for a in args.basin_axes.split(","))
    known = set(COORDINATES[2] + COORDINATES[3])
    if len(axes) != 2 or not set(axes) <= known or axes[0] == axes[1]:
        raise _bad("--basin-axes", f"must be two different names of {', '.join(sorted(known))}",
                   args.basin_axes)
    for option, value in (("--extent", args.extent), ("--delta", args.delta)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise _bad(option, "must be a finite number > 0", value)
    return axes


def _read_certificate(path, packing):
    """The certificate JSON of ``jamcert certify -o``, checked against the packing."""
    import json

    from .plot import certificate_parts

    try:
        with open(path, encoding="utf-8") as fh:
            cert = json.load(fh)
    except json.JSONDecodeError as exc:
        raise _bad("--certificate", f"not JSON ({exc.msg} at line {exc.lineno})", path) from None
    if not isinstance(cert, dict):
        raise _bad("--certificate", "not a certificate (a JSON object of format jamcert.certificate)", path)
    try:
        certificate_parts(packing, cert)
    except (ValueError, TypeError, AttributeError) as exc:
        raise InvalidPackingError(f"--certificate {path}: {exc}") from None
    return cert


def _cmd_plot(args):
    """Draw, animate and map a packing; every file atomic, one line per file on stdout."""
    from .plot import animate_motion, basin_map, plot_basin, plot_certificate, plot_packing, save_figure
    from .plot.packing import new_figure

    axes = _check_plot_args(args)
    packing = _load(args)[0]
    if packing.dim == 2 and args.axis != "z":
        raise _bad("--axis", "projects 3D packings; this one is 2D", args.axis)
    cert = _read_certificate(args.certificate, packing) if args.certificate else None
    motion = None if cert is None else cert.get("unjamming_motion")
    if args.animate and motion is None:  # before any file is written
        raise _bad("--animate", f"the certificate has no unjamming motion (verdict {cert.get('verdict')})",
                   args.certificate)
    written = []
    if args.output:
        fig = new_figure((11.0, 5.0) if args.basin else (6.0, 6.0))
        ax = fig.add_subplot(1, 2 if args.basin else 1, 1)
        if cert is not None:
            plot_certificate(packing, cert, ax=ax, axis=args.axis)
        else:
            plot_packing(packing, ax=ax, axis=args.axis)
        if args.basin:
            size = float(packing.bounding_radii.min())
            rot = [a for a in axes if a in ("theta", "phi_x", "phi_y", "phi_z")]
            ext = args.extent if args.extent is not None else [0.3 if a in rot else 0.05 * size for a in axes]
            try:
                bm = basin_map(packing, axes=axes, extent=ext, n=201, particle=args.particle)
            except ValueError as exc:
                raise _bad("--basin", str(exc), args.file or args.scene) from None
            plot_basin(bm, ax=fig.add_subplot(1, 2, 2), delta=args.delta)
        save_figure(fig, args.output)
        written.append(args.output)
    if args.animate:
        try:
            animate_motion(packing, motion, args.animate, frames=args.frames)
        except ValueError as exc:
            raise _bad("--animate", str(exc), args.animate) from None
        written.append(args.animate)
    print(f"{args.file or args.scene}: {packing.n} particles, {packing.dim}D -> {', '.join(written)}")
    return EXIT_OK


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"jamcert: warning: {str(message).splitlines()[0]}", file=sys.stderr)


def _quiet_stdout():
    """After a broken pipe: send what is left of stdout to /dev/null, so that the
    interpreter's final flush does not print a second error."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no real file descriptor (in-process tests)
        pass


def main(argv=None):
    """Run ``jamcert`` with ``argv`` (default: the command line); returns the exit status."""
    ap = build_parser()
    try:
        args = ap.parse_args(argv)
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_INPUT
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else EXIT_OK
    from .warmup import announce_compiling

    announce_compiling(args)  # a cold numba cache: say so before paying for it
    try:
        with warnings.catch_warnings():
            if not args.debug:
                warnings.showwarning = _one_line_warning
            if args.command == "scenes":
                return _cmd_scenes(args)
            if args.command == "certify":
                return _cmd_certify(args)
            if args.command == "convert":
                return _cmd_convert(args)
            return args.handler(args)
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_BROKEN_PIPE
    except (InvalidPackingError, MissingExtraError, OSError) as exc:
        if args.debug:
            traceback.print_exc()
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"jamcert: error: {msg}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("jamcert: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # noqa: BLE001 - the last line of defence of a CLI
        if args.debug:
            traceback.print_exc()
        kind = "" if isinstance(exc, JamcertError) else f"{type(exc).__name__}: "
        msg = (str(exc).splitlines() or [""])[0]
        print(f"jamcert: internal error: {kind}{msg} (no certificate written; --debug shows the traceback)",
              file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
