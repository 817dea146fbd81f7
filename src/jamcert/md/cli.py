"""The ``jamcert generate`` subcommand (hooked into :mod:`jamcert.cli`).

Example::

    jamcert generate 1000 --dim 2 --ratio 2 --mixture binary --pressure 1e6 --seed 1 \\
        -o packing.json --checkpoint packing.ck.npz --resume

Exit status: 0 a target reached (files written); 2 invalid arguments or a checkpoint of
another run (one line, before any work); 3 a budget (``--max-collisions``, ``--max-time``)
or a stall stopped the run before its target (files written, the miss recorded);
130 / 143 SIGINT / SIGTERM in the MD (checkpoint written, the resume command printed) or
in the ``--snap`` (the unsnapped packing written); 1 an internal failure. A signal while
the files are written lets the writes finish (exit as if none came, with a note).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shlex
import signal
import sys
import tempfile

from ..errors import GenerationInterrupted, InvalidPackingError, ResumeMismatchError
from ..io import atomic_write, json_ready, save_packing
from ..tolerances import DENSEST_DISK_FRACTION, DENSEST_SPHERE_FRACTION

#: Exit status of a run stopped by a budget before its target (docs/md.md).
EXIT_TARGET_MISSED = 3

#: Output formats by file extension (jamcert.io.save_packing).
PACKING_EXTENSIONS = (".json", ".npz")


def add_generate_parser(subparsers):
    """Add the ``generate`` subcommand to an argparse ``subparsers`` object."""
    g = subparsers.add_parser(
        "generate", help="generate a jammed packing by event-driven MD (Lubachevsky-Stillinger)",
        epilog="exit status: 0 target reached; 2 invalid arguments or a checkpoint of another "
               "run; 3 stopped by --max-collisions/--max-time before the target (files written, "
               "reached_target false in the --forces stats); 130/143 SIGINT/SIGTERM (checkpoint "
               "written); 1 internal failure")
    g.add_argument("n", type=int, help="number of particles (>= 2)")
    g.add_argument("--dim", type=int, choices=(2, 3), default=2)
    g.add_argument("--ratio", type=float, default=1.0,
                   help="aspect ratio alpha >= 1 (1: disks/spheres; 3D shape 1 : alpha^beta : alpha)")
    g.add_argument("--beta", type=float, default=0.5,
                   help="3D middle-axis exponent in [0, 1] (default 0.5)")
    g.add_argument("--mixture", choices=("mono", "binary"), default="mono",
                   help="binary: one third of the particles 1.4x larger")
    g.add_argument("--pressure", type=float, default=1e6,
                   help="target reduced pressure PV/(NkT), finite and > 1 (default 1e6)")
    g.add_argument("--density", type=float, default=None,
                   help="or stop at this packing fraction, in (0, 1)")
    g.add_argument("--seed", type=int, default=None,
                   help="random seed (default: drawn and reported; a resume reuses the checkpoint's)")
    g.add_argument("--max-collisions", type=int, default=None,
                   help="budget of compression collisions; missing the target then exits 3")
    g.add_argument("--max-time", type=float, default=None,
                   help="budget of compression wall seconds; missing the target then exits 3")
    g.add_argument("-o", "--output", required=True, help="packing file (.json or .npz)")
    g.add_argument("--checkpoint", default=None,
                   help="checkpoint file (npz): written every 30 s, at the end and on Ctrl-C")
    g.add_argument("--resume", action="store_true",
                   help="continue from --checkpoint if it exists (same parameters only)")
    g.add_argument("--force-resume", action="store_true",
                   help="with --resume: accept new targets, schedule or code version")
    g.add_argument("--forces", default=None,
                   help="also write the contact forces and statistics to this JSON file")
    g.add_argument("--snap", action="store_true",
                   help="write the packing snapped to the jamming point of its contact network "
                        "(jamcert.snap); on failure the MD state is written and a warning printed")
    g.add_argument("--quiet", action="store_true", help="no progress line on stderr")
    g.set_defaults(handler=run_generate)
    return g


def _bad(option, value, accepted):
    return InvalidPackingError(f"generate: {option} {value}: {accepted}")


def check_writable(option, path):
    """Raise unless ``path`` can be written: its folder exists and takes a new file."""
    folder = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(path):
        raise _bad(option, path, "is a directory; give a file name")
    if not os.path.isdir(folder):
        raise _bad(option, path, f"directory {folder} does not exist")
    try:  # os.access ignores root's rights and read-only mounts; a probe does not
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".jamcert-probe-")
    except OSError as exc:
        raise _bad(option, path, f"directory {folder} is not writable ({exc.strerror})") from None
    os.close(fd)
    os.unlink(probe)


def densest_known(dim, ratio, mixture):
    """The proved densest packing fraction of the system, or None when none is known."""
    if ratio == 1.0 and mixture == "mono":
        return DENSEST_DISK_FRACTION if dim == 2 else DENSEST_SPHERE_FRACTION
    return None


def check_arguments(args):
    """Every check that needs no work, in the order of ``--help``; returns warnings."""
    warnings = []
    if args.n < 2:
        raise _bad("n", args.n, "accepted: an integer >= 2")
    if not (math.isfinite(args.ratio) and args.ratio >= 1.0):
        raise _bad("--ratio", args.ratio, "accepted: a finite number >= 1")
    if not 0.0 <= args.beta <= 1.0:
        raise _bad("--beta", args.beta, "accepted: a number in [0, 1]")
    if not (math.isfinite(args.pressure) and args.pressure > 1.0):
        raise _bad("--pressure", args.pressure, "accepted: a finite number > 1 (1 is the "
                   "ideal-gas value of the reduced pressure PV/(NkT))")
    if args.density is not None:
        if not 0.0 < args.density < 1.0:
            raise _bad("--density", args.density, "accepted: a packing fraction in (0, 1)")
        limit = densest_known(args.dim, args.ratio, args.mixture)
        shape = "disks" if args.dim == 2 else "spheres"
        if limit is not None and args.density >= limit:
            raise _bad("--density", args.density, f"accepted: below {limit:.4f}, the densest "
                       f"packing of equal {shape}")
        mono = DENSEST_DISK_FRACTION if args.dim == 2 else DENSEST_SPHERE_FRACTION
        if limit is None and args.density >= mono:
            warnings.append(f"--density {args.density}: above the densest packing of equal "
                            f"{shape} ({mono:.4f}); no bound is known for this system, the "
                            "target may be unreachable")
    if args.max_collisions is not None and args.max_collisions < 1:
        raise _bad("--max-collisions", args.max_collisions, "accepted: an integer >= 1")
    if args.max_time is not None and not (math.isfinite(args.max_time) and args.max_time > 0):
        raise _bad("--max-time", args.max_time, "accepted: a finite number of seconds > 0")
    if not args.output.endswith(PACKING_EXTENSIONS):
        raise _bad("-o", args.output, "the format comes from the extension: .json or .npz")
    check_writable("-o", args.output)
    if args.forces is not None:
        check_writable("--forces", args.forces)
    if args.checkpoint is not None:
        check_writable("--checkpoint", args.checkpoint)
    if args.resume and args.checkpoint is None:
        raise InvalidPackingError("generate: --resume needs --checkpoint FILE")
    if args.force_resume and not args.resume:
        raise InvalidPackingError("generate: --force-resume needs --resume")
    return warnings


class SignalStop:
    """What SIGINT/SIGTERM do in each phase of ``jamcert generate``.

    Called, it returns the signal received so far (None before any): the MD's
    ``should_stop``, polled between cycles. With ``immediate`` set (the snap, which polls
    nothing) the handler raises :class:`KeyboardInterrupt` at once instead. The first
    signal restores the default action, so a second one ends the process at once.
    """

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signum = None
        self.immediate = False

    def __call__(self):
        return self.signum

    def handler(self, signum, frame):
        self.signum = signum
        for s in self.SIGNALS:
            signal.signal(s, signal.SIG_DFL)
        if self.immediate:
            raise KeyboardInterrupt


@contextlib.contextmanager
def stop_on_signals():
    """Install a :class:`SignalStop` for SIGINT/SIGTERM for the whole command (a signal
    between the MD's end and the last write must not kill the process half-way)."""
    stop = SignalStop()
    try:
        old = {s: signal.signal(s, stop.handler) for s in SignalStop.SIGNALS}
    except ValueError:  # not the main thread: no handlers, Ctrl-C raises as usual
        yield stop
        return
    try:
        yield stop
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def resume_command(args, seed):
    """The ``jamcert generate`` command line that resumes this run."""
    words = ["jamcert", "generate", str(args.n), "--dim", str(args.dim), "--ratio", repr(args.ratio)]
    if args.dim == 3:
        words += ["--beta", repr(args.beta)]
    words += ["--mixture", args.mixture, "--pressure", repr(args.pressure)]
    if args.density is not None:
        words += ["--density", repr(args.density)]
    if seed is not None:
        words += ["--seed", str(seed)]
    for opt, val in (("--max-collisions", args.max_collisions), ("--max-time", args.max_time),
                     ("-o", args.output), ("--checkpoint", args.checkpoint),
                     ("--forces", args.forces)):
        if val is not None:
            words += [opt, str(val)]
    words += ["--resume"] + [f for f, on in (("--snap", args.snap), ("--quiet", args.quiet)) if on]
    return shlex.join(words)


def run_generate(args):
    """Handler of ``jamcert generate``: check, generate, write atomically, exit honestly."""
    for w in check_arguments(args):
        print(f"jamcert generate: warning: {w}", file=sys.stderr)
    with stop_on_signals() as stop:
        return _generate(args, stop)


def _generate(args, stop):
    """The run under ``stop``: a signal in the MD leaves a checkpoint; in the snap it
    stops the snap and the unsnapped packing is written; in the writes it waits for them."""
    from .generate import generate_packing

    try:
        packing, contacts, forces, stats = generate_packing(
            args.n, args.dim, ratio=args.ratio, beta=args.beta, mixture=args.mixture,
            target_pressure=args.pressure, target_density=args.density,
            rng=_seed(args), progress=not args.quiet, checkpoint=args.checkpoint,
            resume=args.resume, force_resume=args.force_resume,
            max_collisions=args.max_collisions, max_time=args.max_time,
            should_stop=stop)
    except ResumeMismatchError as exc:
        print(f"jamcert generate: error: {exc}", file=sys.stderr)
        return 2
    except GenerationInterrupted as exc:
        return _interrupted(args, exc)
    for name, old, new in stats["resume_changes"]:
        print(f"jamcert generate: warning: --force-resume: {name} {old!r} -> {new!r}",
              file=sys.stderr)
    summary = {k: json_ready(v) for k, v in stats.items() if k not in ("history",)}
    snap_stopped = None
    if args.snap and stats["contact_network"]:
        packing, forces, snap_stopped = _snap(packing, forces, stop, summary)
        contacts = list(packing.contacts)
    elif args.snap:
        print("jamcert generate: warning: not snapped: no contact network", file=sys.stderr)
    write_packing(packing, args.output, metadata=run_metadata(args, summary))
    if args.forces:
        with atomic_write(args.forces, "w", encoding="utf-8") as fh:
            json.dump({"contacts": [[i, j, list(n)] for i, j, n in contacts],
                       "forces": [float(x) for x in forces], "stats": summary}, fh)
    print(summary_line(args.output, packing.n, summary), file=sys.stdout)
    if "snap" in summary:
        sn = summary["snap"]
        print(f"snapped ({sn['method']}): max |zeta| {sn['zeta_before']:.3g} -> "
              f"{sn['zeta_after']:.3g}, sizes x {sn['scale']:.9g}, max move "
              f"{sn['max_translation']:.3g} semiaxes / {sn['max_rotation']:.3g} rad, "
              f"{len(sn['added'])} contact(s) added, {len(sn['dropped'])} dropped",
              file=sys.stdout)
    if snap_stopped is not None:
        name = signal.Signals(snap_stopped).name
        print(f"jamcert generate: {name}: the snap was stopped; the unsnapped packing is "
              f"in {args.output} (snap it with: jamcert certify {args.output} --snap)",
              file=sys.stderr)
        return 128 + snap_stopped
    if stop.signum is not None:  # arrived after the MD: the files are complete, say so
        print(f"jamcert generate: {signal.Signals(stop.signum).name} after the run had "
              "finished: the files were completed", file=sys.stderr)
    if not stats["reached_target"]:
        print(f"jamcert generate: {missed_line(args, stats)}", file=sys.stderr)
        return EXIT_TARGET_MISSED
    return 0


def _snap(packing, forces, stop, summary):
    """Snap the MD result (``--snap``); a signal stops it at once and keeps the MD result.

    Returns the packing, its forces and the signal that stopped the snap (or None)."""
    from ..snap import SnapError, snap_to_contact

    if stop.signum is not None:
        return packing, forces, stop.signum
    stop.immediate = True
    try:
        snap = snap_to_contact(packing, forces=forces)
    except KeyboardInterrupt:
        return packing, forces, stop.signum if stop.signum is not None else signal.SIGINT
    except SnapError as exc:  # keep the (expensive) MD result
        print(f"jamcert generate: warning: not snapped: {exc}", file=sys.stderr)
        return packing, forces, None
    finally:
        stop.immediate = False
    summary["snap"] = json_ready(snap.as_dict())
    summary["phi"] = snap.packing.volume_fraction()
    return snap.packing, snap.forces, None


def _seed(args):
    """The seed of the run: --seed, else the checkpoint's on a resume, else None (drawn)."""
    if args.seed is not None or not (args.resume and args.checkpoint
                                     and os.path.exists(args.checkpoint)):
        return args.seed
    from .checkpoint import load_checkpoint

    return load_checkpoint(args.checkpoint)[2].get("seed")


def summary_line(path, n, s):
    """One line: φ and p always; contacts and Z̄ only with a contact network."""
    head = f"wrote {path}: N = {n}, phi = {s['phi']:.6f}, "
    tail = f", seed {s['seed']}, {s['collisions']} collisions in {s['wall_time']:.1f} s"
    if s["contact_network"]:
        return (head + f"p = {s['pressure_final']:.3g}, Z = {s['z_mean']:.3f}, rattlers = "
                f"{s['n_rattlers']}, contacts = {s['n_contacts']} (pairs above the collision-"
                f"count gap of the fixed-density run)" + tail)
    p = s["pressure_final"] if s["pressure_final"] is not None else s["pressure"]
    why = (f"p < {s['contact_network_min_pressure']:.3g}: not near jamming"
           if s["reached_target"] else "target not reached")
    return head + f"p = {p:.3g} (no contact network: {why})" + tail


def missed_line(args, stats):
    """Which target the run missed, by how much, and what stopped it."""
    m = stats["target_missed"]
    budget = {"max_collisions": f"--max-collisions {args.max_collisions} "
                                f"({stats['compression_collisions']} collisions run)",
              "max_time": f"--max-time {args.max_time} s",
              "stalled": "a stall (no particle could move)"}.get(m["stop_reason"], m["stop_reason"])
    line = (f"target not reached: pressure {m['pressure_reached']:.3g} of {m['pressure_target']:.3g} "
            f"({m['pressure_factor_short']:.3g}x short)")
    if "density_target" in m:
        line += f", density {m['density_reached']:.6f} of {m['density_target']:.6f}"
    line += f"; stopped by {budget}; exit {EXIT_TARGET_MISSED}"
    if args.checkpoint:
        line += f"; continue with: {resume_command(args, stats['seed'])}"
    return line


def _interrupted(args, exc):
    code = 128 + exc.signum if exc.signum else 130
    name = signal.Signals(exc.signum).name if exc.signum else "interrupt"
    if exc.checkpoint is not None:
        where = (f"checkpoint of cycle {exc.cycle} ({exc.collisions} collisions) in "
                 f"{exc.checkpoint}" if exc.cycle or exc.collisions else
                 f"checkpoint in {exc.checkpoint}")
        print(f"jamcert generate: {name}: {where}; resume with: "
              f"{resume_command(args, exc.parameters.get('seed', args.seed))}", file=sys.stderr)
    else:
        print(f"jamcert generate: {name}: stopped, nothing saved (no --checkpoint)",
              file=sys.stderr)
    return code


def write_packing(packing, path, metadata=None):
    """Write the packing with its contacts atomically (jamcert.io's native writer)."""
    save_packing(packing, path, metadata=metadata)


def run_metadata(args, summary) -> dict:
    """The packing file's ``metadata.generate``: how the run ended, so that a file from a run
    that missed its target says so (``reached_target``, the pressure and φ reached, what was
    missed) without its ``--forces`` statistics."""
    keys = ("reached_target", "stop_reason", "target_missed", "pressure", "pressure_final", "phi",
            "collisions", "seed")
    return {"generate": json_ready({"n": args.n, "dim": args.dim, "ratio": args.ratio,
                                    "mixture": args.mixture, "target_pressure": args.pressure,
                                    "target_density": args.density,
                                    **{k: summary.get(k) for k in keys if k in summary}})}
