"""A fast first start: compile the numba kernels ahead, and say so when a run has to.

Every kernel is ``@numba.njit(cache=True)``: compiled on its first call, then loaded from
numba's on-disk cache (an index ``<module>.<function>-<line>.pyXY.nbi`` and data files
``.nbc`` in the ``__pycache__`` beside the module, or under ``NUMBA_CACHE_DIR``, or in the
user's cache directory when the package's own folder is not writable). On a fresh install
the first command pays for all the kernels it needs at once (tens of seconds, more for
``--rigorous``), so

- :func:`warmup` (``jamcert warmup``) runs tiny inputs through the public entry points
  (certify of 2D, 3D and periodic scenes, rigorous included; a 20-particle generate cycle
  in 2D and 3D with a snap and a certify of the result), which compiles and caches every
  kernel for the argument types real runs use;
- :func:`announce_compiling` prints one line on stderr at the start of a command whose
  kernels are not cached yet (a cheap look at the index files, no numba import), and
  listens to numba's ``numba:compile`` event for any compilation the look did not foresee.

docs/first_run.md has the measured times.  Only the top layer (cli) imports this module;
its own imports of the package happen inside the functions, so that the cold-cache look
costs milliseconds.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

#: The line printed once when a command has to compile (ASCII: any terminal encoding).
COMPILING_LINE = "jamcert: compiling kernels (first run only; `jamcert warmup` does it ahead)..."

PACKAGE = Path(__file__).resolve().parent

#: Every module of the package that holds numba kernels (tests/test_warmup.py checks the
#: list against the source tree).
KERNEL_MODULES = (
    "geometry/pw.py", "md/_kernels.py", "verify/cholesky.py", "verify/interval.py",
    "verify/matrix_enclosure.py", "verify/pw_interval.py", "verify/rump.py",
)

#: Kernels every run of a command calls, as (module, function): when one has no fresh
#: cache entry the command will compile.  The PW batches serve contacts, A and H(f);
#: the rigorous proof encloses the PW derivatives, assembles H_k in intervals and runs
#: Rump's bound; the generator's event loop is ``run`` after ``rebuild``.
_CERTIFY = (("geometry/pw.py", "pw_contact_batch"), ("geometry/pw.py", "pw_derivatives_batch"))
_RIGOROUS = (("verify/pw_interval.py", "reduced_enclosure_batch"),
             ("verify/matrix_enclosure.py", "_aat_lower"), ("verify/rump.py", "certified_sigma"))
_GENERATE = (("md/_kernels.py", "rebuild"), ("md/_kernels.py", "run"))


def sentinel_kernels(command: str, *, rigorous: bool = False, snap: bool = False) -> tuple:
    """The (module, function) kernels a run of ``jamcert <command>`` surely calls.

    Parameters
    ----------
    command : str
        The subcommand (``certify``, ``generate``; others compile nothing).
    rigorous, snap : bool
        The options that add kernels (``--rigorous``; ``--snap`` of ``generate``).
    """
    if command == "certify":
        return _CERTIFY + (_RIGOROUS if rigorous else ())
    if command == "generate":
        return _GENERATE + (_CERTIFY if snap else ())
    return ()


# --------------------------------------------------------------------------- the cache look
def _numba_version() -> str | None:
    try:
        return metadata.version("numba")
    except metadata.PackageNotFoundError:
        return None


def _user_cache_dir() -> Path:
    """numba's user-wide cache folder (its appdirs ``user_cache_dir("numba")``)."""
    if sys.platform == "win32":
        return Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"), "numba", "Cache")
    if sys.platform == "darwin":
        return Path.home() / "Library" / "Caches" / "numba"
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache", "numba")


def _subpath(source: Path) -> str:
    """numba's folder name for a source file's cache outside the tree: parent + sha1 of the dir."""
    parent = os.path.dirname(os.path.abspath(source))
    return "_".join([os.path.split(parent)[-1], hashlib.sha1(parent.encode()).hexdigest()])


def _writable(folder: Path) -> bool:
    """numba's test of the in-tree cache: the folder exists or can be made, and is writable."""
    return os.access(folder if folder.exists() else folder.parent, os.W_OK)


def cache_dir(source: Path) -> Path:
    """The folder numba keeps the cache of the kernels in ``source`` in (its locators' order).

    ``NUMBA_CACHE_DIR`` when set; else the ``__pycache__`` beside the module when it is
    writable; else the user-wide folder.
    """
    source = Path(source)
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"]) / _subpath(source)
    tree = source.parent / "__pycache__"
    return tree if _writable(tree) else _user_cache_dir() / _subpath(source)


def describe_cache() -> str:
    """Where this install's kernel cache goes, in words (numba's choice of locator)."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return f"under NUMBA_CACHE_DIR={os.environ['NUMBA_CACHE_DIR']}"
    if _writable(PACKAGE / "geometry" / "__pycache__"):
        return f"in the __pycache__ folders of {PACKAGE}"
    return f"in numba's user cache {_user_cache_dir()} ({PACKAGE} is read-only)"


def _stem(source: Path, function: str) -> str:
    abi = getattr(sys, "abiflags", "")
    return f"{source.stem}.{function}-*.py{sys.version_info[0]}{sys.version_info[1]}{abi}.nbi"


def _fresh(index: Path, source: Path, digest: bytes, version: str | None) -> bool:
    """Whether numba would use ``index``: written by this numba, for this source text.

    numba's index is ``pickle(version)`` then the pickled ``(source stamp, overloads)``;
    the stamp is the source's sha256 (numba >= 0.6x) or its (mtime, size) before: the
    digest found in the bytes, or an index newer than the source, means fresh.
    """
    try:
        with open(index, "rb") as f:
            written_by = pickle.load(f)  # a plain str, numba's own first record
            body = f.read()
        if version is not None and written_by != version:
            return False
        return digest in body or index.stat().st_mtime >= source.stat().st_mtime
    except (OSError, pickle.UnpicklingError, EOFError, ValueError):
        return False


def is_cached(source, function: str) -> bool:
    """Whether numba has a fresh cache index for ``function`` defined in the file ``source``."""
    source = Path(source)
    try:
        digest = hashlib.sha256(source.read_bytes()).digest()
    except OSError:
        return False
    version = _numba_version()
    return any(_fresh(index, source, digest, version)
               for index in sorted(cache_dir(source).glob(_stem(source, function))))


def cached(module: str, function: str) -> bool:
    """:func:`is_cached` for a kernel of the package (``module`` as in :data:`KERNEL_MODULES`)."""
    return is_cached(PACKAGE / module, function)


def cached_kernels() -> dict[str, list[str]]:
    """Folder -> the kernel index files in it that numba would use, over :data:`KERNEL_MODULES`."""
    version = _numba_version()
    out: dict[str, list[str]] = {}
    for module in KERNEL_MODULES:
        source = PACKAGE / module
        digest = hashlib.sha256(source.read_bytes()).digest()
        folder = cache_dir(source)
        fresh = [p.name for p in sorted(folder.glob(_stem(source, "*")))
                 if _fresh(p, source, digest, version)]
        if fresh:
            out.setdefault(str(folder), []).extend(fresh)
    return out


# --------------------------------------------------------------------------- the announcement
class _Once:
    printed = False
    listening = False
    stream = None  # None: sys.stderr at the time of printing


def _say(stream=None) -> None:
    if not _Once.printed:
        _Once.printed = True
        print(COMPILING_LINE, file=sys.stderr if stream is None else stream, flush=True)


def announce_compiling(args, stream=None) -> bool:
    """Print :data:`COMPILING_LINE` now if the command's kernels are not cached, or later at
    numba's first compilation; at most once per process.  Returns whether it printed now.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line (``command``, and ``rigorous``/``snap`` where present).
    stream : file, optional
        Where to print (default ``sys.stderr``).
    """
    command = getattr(args, "command", None)
    if command == "warmup" or os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0"):
        return False  # warmup prints its own progress; without the JIT nothing compiles
    kernels = sentinel_kernels(command, rigorous=bool(getattr(args, "rigorous", False)),
                               snap=bool(getattr(args, "snap", False)))
    cold = any(not cached(m, f) for m, f in kernels)
    if cold:
        _say(stream)
    if kernels:
        listen_for_compiles(stream)
    return cold


def listen_for_compiles(stream=None) -> None:
    """Print :data:`COMPILING_LINE` (once) when numba starts compiling any function.

    numba triggers ``numba:compile`` only on a cache miss, so a warm run never prints.
    """
    _Once.stream = stream
    if _Once.listening:
        return
    _Once.listening = True
    from numba.core import event

    class _Listener(event.Listener):
        def on_start(self, ev):
            _say(_Once.stream)

        def on_end(self, ev):
            pass

    event.register("numba:compile", _Listener())


# --------------------------------------------------------------------------- the warm-up
def _certify_scenes(names_rigorous):
    from .pipeline.certify import certify
    from .scenes import scene

    for name, rigorous in names_rigorous:
        certify(scene(name), rigorous=rigorous)


#: The scenes of the certify stages, with whether each is proved (rigorous where jammed).
CERTIFY_SCENES_2D = (("fig5", True), ("fig5_flexible", False), ("three_contacts_nonconcurrent", False),
                     ("disk_among_three", True), ("square_lattice_disks", False),
                     ("triangular_lattice_disks", True))
CERTIFY_SCENES_3D = (("sphere_among_four", True), ("ellipsoid_among_six", True))


def warm_certify(rigorous: bool = True, stream=None) -> float:
    """Compile certify's kernels in this process: the scenes of the stages ``scenes-2d`` and
    ``scenes-3d``, with the proof only when ``rigorous`` (its interval kernels are the larger
    part of the compile time).  What `jamcert.batch` runs before its workers start, so that
    they load the kernels instead of each compiling them.  Returns the seconds it took.
    """
    stream = sys.stderr if stream is None else stream
    t0 = time.perf_counter()
    _certify_scenes([(name, proved and rigorous) for name, proved in CERTIFY_SCENES_2D + CERTIFY_SCENES_3D])
    seconds = time.perf_counter() - t0
    print(f"  certify kernels{' (rigorous too)' if rigorous else ''}: {seconds:6.1f} s", file=stream,
          flush=True)
    return seconds


def _generate_cycle(dim):
    """generate (periodic box) -> snap -> certify --rigorous, as a user's first MD run does."""
    import numpy as np

    from .errors import JamcertError
    from .md.generate import generate_packing
    from .pipeline.certify import certify
    from .snap import snap_to_contact

    packing, _, forces, _ = generate_packing(20, dim, ratio=1.5, target_pressure=1e4,
                                             rng=np.random.default_rng(1))
    try:
        packing = snap_to_contact(packing, forces=forces).packing
    except JamcertError:  # the kernels are compiled by now; the verdict is not the point
        pass
    certify(packing, rank_rtol=1e-3, rigorous=True)


#: name -> (what it runs, the call).  Two groups of nearly disjoint kernels, so that two
#: processes compile in parallel without doing the same work twice.
STAGES = {
    "scenes-2d": ("certify fig5, fig5_flexible, three_contacts_nonconcurrent, disk_among_three, "
                  "square/triangular lattices (periodic), rigorous where jammed",
                  lambda: _certify_scenes(CERTIFY_SCENES_2D)),
    "scenes-3d": ("certify sphere_among_four, ellipsoid_among_six, rigorous",
                  lambda: _certify_scenes(CERTIFY_SCENES_3D)),
    "generate-2d": ("generate 20 ellipses (periodic), snap, certify --rigorous",
                    lambda: _generate_cycle(2)),
    "generate-3d": ("generate 20 ellipsoids (periodic), snap, certify --rigorous",
                    lambda: _generate_cycle(3)),
}

#: The stages split in two lists for two processes: certify's kernels / the generator's.
_GROUPS = (("scenes-2d", "scenes-3d"), ("generate-2d", "generate-3d"))

#: ``--only COMMAND``: the group that compiles that command's kernels.
ONLY = {"certify": _GROUPS[0], "generate": _GROUPS[1]}


def run_stages(names, stream=None) -> dict[str, float]:
    """Run the named :data:`STAGES` in this process, printing one line each; name -> seconds."""
    stream = sys.stderr if stream is None else stream
    times = {}
    for name in names:
        what, call = STAGES[name]
        t0 = time.perf_counter()
        call()
        times[name] = time.perf_counter() - t0
        print(f"  {name}: {times[name]:6.1f} s  ({what})", file=stream, flush=True)
    return times


def warmup(jobs: int = 2, stream=None, only: str | None = None) -> dict[str, list[str]]:
    """Compile and cache every kernel real runs use (``jamcert warmup``).

    Parameters
    ----------
    jobs : {1, 2}
        1: every stage in this process; 2: certify's kernels and the generator's compiled
        side by side in two child processes (docs/first_run.md has both times).
    only : {"certify", "generate"}, optional
        Only that command's kernels (`ONLY`), in this process.
    stream : file, optional
        Where the progress goes (default ``sys.stderr``).

    Returns
    -------
    dict
        Cache folder -> the kernel index files in it afterwards (:func:`cached_kernels`).
    """
    stream = sys.stderr if stream is None else stream
    if only is not None:
        run_stages(ONLY[only], stream)
        return cached_kernels()
    if jobs <= 1:
        run_stages([n for group in _GROUPS for n in group], stream)
        return cached_kernels()
    # One child per group, printing its lines on the inherited stderr (they interleave whole).
    children = [(group, subprocess.Popen([sys.executable, "-m", "jamcert.warmup", *group]))
                for group in _GROUPS]
    failed = [" ".join(group) for group, child in children if child.wait() != 0]
    if failed:
        from .errors import JamcertError

        raise JamcertError(f"warmup: the stages {'; '.join(failed)} failed (see above)")
    return cached_kernels()


def add_warmup_parser(subparsers):
    """Add ``jamcert warmup`` to an argparse ``subparsers`` object."""
    w = subparsers.add_parser(
        "warmup", help="compile and cache the numba kernels now (once per install; a few minutes)")
    w.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                   help="1: compile in this process; 2: certify's and generate's kernels side by side "
                        "(default: 2, or 1 on one core)")
    w.add_argument("--only", choices=sorted(ONLY), default=None,
                   help="compile only the kernels of this command (certify: ~half the time)")
    w.set_defaults(handler=run_warmup)
    return w


def run_warmup(args) -> int:
    """Handler of ``jamcert warmup``."""
    from .errors import InvalidPackingError

    if args.jobs not in (1, 2):
        raise InvalidPackingError(f"warmup: --jobs must be 1 or 2 (got {args.jobs})")
    err = sys.stderr
    procs = 1 if args.only else args.jobs
    what = "the numba kernels" if args.only is None else f"the numba kernels of {args.only}"
    print(f"jamcert warmup: compiling {what} {describe_cache()}, {procs} process(es)",
          file=err, flush=True)
    t0 = time.perf_counter()
    found = warmup(jobs=args.jobs, stream=err, only=args.only)
    n = sum(len(v) for v in found.values())
    print(f"jamcert warmup: done in {time.perf_counter() - t0:.1f} s; {n} kernels cached in "
          f"{len(found)} folders" if n else "jamcert warmup: done, but no kernel cache was written "
          "(is any cache folder writable? see docs/first_run.md)", file=err)
    return 0


if __name__ == "__main__":  # a stage group in a child process of warmup(jobs=2)
    run_stages(sys.argv[1:])
