"""Batches: certify many packings, or many frames of trajectories, in a pool of processes or
on a Dask cluster, with results written as JSON lines as they finish (docs/batches.md).

- :func:`certify_many` is the library entry point, and what ``jamcert certify A B … --jobs N``
  runs.  Each packing becomes a *task* keyed by its path, its frame, a SHA-256 of the file's
  bytes and a SHA-256 of the options that can change a verdict (:func:`options_digest`).
- Rows are appended to the results file one whole line per ``write`` as they finish; a
  rerun of the same batch reads the file, drops a torn last line (a kill mid-write), and
  certifies only the tasks whose key has no final row (:class:`ResultsFile`).
- A local pool starts its workers from a fresh interpreter (``forkserver`` preloading the
  numeric stack, else ``spawn``) with one BLAS thread each (the variables are in the
  environment before numpy loads there, and threadpoolctl limits the pools too when it is
  installed); the numba cache is warmed once in the parent
  first (:mod:`jamcert.warmup`), so that the workers load the kernels instead of compiling
  them side by side.  ``scheduler="tcp://…"`` sends the same tasks to a ``dask.distributed``
  cluster (the ``jamcert[dask]`` extra).

Top layer (beside cli and warmup); numpy and the pipeline are imported inside the functions,
so that the command line and the pool's children reach their own set-up first.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime
import hashlib
import json
import os
import signal
import socket
import sys
import time
import warnings
from collections.abc import Iterable, Iterator

from .errors import InvalidPackingError, JamcertError, MissingExtraError

ROW_FORMAT = "jamcert.batch-row"
ROW_VERSION = 1

#: The options of `jamcert.certify` a batch passes on, and with them the ones that choose
#: how a file is read or moved first: all of them can change a verdict, so all are in the key.
CERTIFY_OPTIONS = ("contact_tol", "gap_tol", "solver", "rigorous", "keep_rattlers", "rank_rtol",
                   "trust_contacts", "method")

#: The variables that size the BLAS/OpenMP thread pools, set to 1 in every worker.
THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                    "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")

#: Exit statuses of a batch (cli's EXIT_*; docs/batches.md): interrupted by SIGTERM is 128 + 15.
EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


@dataclasses.dataclass(frozen=True)
class Task:
    """One packing of a batch.

    Attributes
    ----------
    index : int
        Its place in the batch (rows are returned in this order).
    label : str
        ``path`` or ``path[frame]``; ``packing[k]`` for an in-memory packing.
    key : str
        SHA-256 of (path, frame, file digest, options digest): what resume matches.
    path : str or None
    frame : int or None
        The frame to read (None: the reader's default, the last).
    file_sha256 : str or None
    packing : Packing or None
        For a packing given in memory.
    """

    index: int
    label: str
    key: str
    path: str | None = None
    frame: int | None = None
    file_sha256: str | None = None
    packing: object = None


class BatchInterrupted(JamcertError):
    """SIGINT or SIGTERM stopped a batch; ``signum`` says which.  The rows finished before
    are in the results file, and the same call resumes from them."""

    def __init__(self, message, signum=signal.SIGINT, done=0, total=0):
        super().__init__(message)
        self.signum, self.done, self.total = signum, done, total


class WorkerDied(JamcertError, RuntimeError):
    """A worker process of the local pool died (killed, or out of memory); the unfinished
    tasks have no row, and the same call resumes them."""


# --------------------------------------------------------------------------- keys
def _sha256_file(path: str) -> str:
    """SHA-256 of a file's bytes; of a folder (packing-generation), of each file's name and bytes."""
    h = hashlib.sha256()
    files = [path] if not os.path.isdir(path) else sorted(
        os.path.join(path, f) for f in os.listdir(path) if os.path.isfile(os.path.join(path, f)))
    for name in files:
        if files != [path]:
            h.update(os.path.basename(name).encode() + b"\0")
        with open(name, "rb") as fh:
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def options_digest(options: dict) -> str:
    """SHA-256 of the options that can change a verdict (sorted JSON, with jamcert's version)."""
    from importlib import metadata

    try:  # the distribution's version (the package's own __init__ is above this module's reach)
        version = metadata.version("jamcert")
    except metadata.PackageNotFoundError:
        version = None
    return hashlib.sha256(json.dumps({"jamcert": version, **options}, sort_keys=True,
                                     default=str).encode()).hexdigest()


def _task_key(path, frame, file_sha, opt_sha) -> str:
    return hashlib.sha256(json.dumps([path, frame, file_sha, opt_sha]).encode()).hexdigest()


# --------------------------------------------------------------------------- frames
def parse_frames(text: str):
    """``--frames``: ``all``, or comma-separated indices and ``start:stop:step`` slices
    (Python's rules; negative counts from the end).  Returns a list of ints and slices."""
    if text.strip() == "all":
        return [slice(None)]
    parts = []
    for piece in text.split(","):
        piece = piece.strip()
        try:
            if ":" in piece:
                bounds = [int(b) if b.strip() else None for b in piece.split(":")]
                if len(bounds) > 3 or bounds[2:] == [0]:
                    raise ValueError
                parts.append(slice(*bounds))
            else:
                parts.append(int(piece))
        except ValueError:
            raise InvalidPackingError(f"--frames: expected 'all', K, or start:stop:step (comma-separated; "
                                      f"step not 0) (got {text!r})") from None
    return parts


def select_frames(selection, n_frames: int) -> list[int]:
    """The frame numbers of ``range(n_frames)`` a `parse_frames` selection picks, in order,
    each once; an index out of range raises InvalidPackingError."""
    out: list[int] = []
    for part in selection:
        if isinstance(part, slice):
            picked = list(range(n_frames))[part]
        elif -n_frames <= part < n_frames:
            picked = [part % n_frames]
        else:
            raise InvalidPackingError(f"--frames: frame {part} is out of range (the file has {n_frames})")
        out += [k for k in picked if k not in out]
    return out


def _n_frames(path, format, dim) -> int:
    """How many frames the file holds (1 for a format without trajectories)."""
    from .io import read_packing

    with warnings.catch_warnings():  # the "reading the last frame" note: each task reads its own
        warnings.simplefilter("ignore")
        source = read_packing(path, format, dim=dim).metadata.get("source", {})
    return int(source.get("n_frames", 1))


# --------------------------------------------------------------------------- rows
def _now() -> str:
    return datetime.datetime.now(datetime.UTC).isoformat(timespec="milliseconds")


def _base_row(task: Task, opt_sha: str) -> dict:
    return {"format": ROW_FORMAT, "version": ROW_VERSION, "key": task.key, "label": task.label,
            "path": task.path, "frame": task.frame, "file_sha256": task.file_sha256,
            "options_sha256": opt_sha, "status": None, "error": None}


def _worker() -> dict:
    """Where a row was computed: host, process id, and the OpenMP thread count it ran with."""
    return {"host": socket.gethostname(), "pid": os.getpid(),
            "omp_threads": os.environ.get("OMP_NUM_THREADS")}


def error_row(task: Task, opt_sha: str, kind: str, message: str) -> dict:
    """The row of a task that gave no certificate; ``kind`` is ``input`` (the file or packing,
    final on resume) or ``internal`` (redone on resume)."""
    return {**_base_row(task, opt_sha), "status": "error", "error": {"kind": kind, "message": message},
            "worker": _worker(), "started": _now(),
            "finished": _now(), "time": 0.0}


def certify_packing(packing, *, snap=False, **options):
    """`jamcert.certify`, after `jamcert.snap_to_contact` when ``snap``; what the command line
    does for one packing.

    A packing that cannot be snapped is valid input: it is certified as given, and the
    certificate's reason says so (``checks.snap`` holds ``ok: false`` and the error).

    Returns
    -------
    (Certificate, dict or None, Packing)
        The certificate, the snap's record (``checks.snap``; None without ``snap``), and the
        packing certified (the snapped one when the snap succeeded).
    """
    from .pipeline.certify import certify

    record = None
    if snap:
        from .errors import SnapError
        from .io import json_ready
        from .snap import snap_to_contact

        try:
            result = snap_to_contact(packing)
        except SnapError as exc:
            record = {"ok": False, "error": str(exc)}
        else:
            packing, record = result.packing, {"ok": True, **json_ready(result.as_dict())}
    cert = certify(packing, **options)
    if record is not None:
        cert.checks["snap"] = record
        if not record["ok"]:
            cert = dataclasses.replace(cert, reason=f"the snap failed ({record['error']}), so the packing "
                                       f"was certified as given: {cert.reason}")
    return cert, record, packing


def certify_task(task: Task, options: dict, opt_sha: str) -> dict:
    """Certify one task and return its row (never raises for a bad file or packing).

    ``options``: `CERTIFY_OPTIONS` plus ``snap``, ``format`` and ``dim``.  An invalid file,
    packing or missing extra gives ``status: "error"`` of kind ``input``; any other exception
    one of kind ``internal``.  The row's ``time`` is the wall time of reading and certifying
    in the worker; ``warnings`` holds the first line of each warning raised meanwhile.
    """
    row = {**_base_row(task, opt_sha), "worker": _worker(), "started": _now()}
    t0 = time.perf_counter()
    certify_options = {k: options[k] for k in CERTIFY_OPTIONS if k in options}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            packing, source = task.packing, {}
            if packing is None:
                from .io import read_packing

                pf = read_packing(task.path, options.get("format"), frame=task.frame, dim=options.get("dim"))
                packing, source = pf.packing, pf.metadata.get("source", {})
            cert, snap, _ = certify_packing(packing, snap=bool(options.get("snap")), **certify_options)
        except (InvalidPackingError, MissingExtraError, OSError) as exc:
            row.update(status="error", error={"kind": "input", "message": _first_line(exc)})
        except Exception as exc:  # noqa: BLE001 - one packing must not stop the batch
            if _RECEIVED:  # a signal, turned into another exception on its way up
                raise _interrupt(_RECEIVED[-1]) from exc
            row.update(status="error", error={"kind": "internal",
                                              "message": f"{type(exc).__name__}: {_first_line(exc)}"})
        else:
            n = cert.n_particles
            row.update(status="ok", verdict=cert.verdict, order=cert.order, evidence=cert.evidence,
                       reason=cert.reason, n_particles=n, n_dof=cert.n_dof, n_contacts=cert.n_contacts,
                       n_stresses=cert.n_stresses, n_floppy=cert.n_floppy, n_rattlers=len(cert.rattlers),
                       z_mean=2.0 * cert.n_contacts / n if n else None,
                       certify_time=float(sum(v for v in cert.timings.values()
                                              if isinstance(v, (int, float)))),
                       frame_read=source.get("frame"), n_frames=source.get("n_frames"),
                       snap=None if snap is None else {"ok": snap["ok"], "error": snap.get("error")})
    row["warnings"] = [str(w.message).splitlines()[0] for w in caught]
    row["finished"] = _now()
    row["time"] = time.perf_counter() - t0
    return row


def _first_line(exc) -> str:
    return (str(exc).splitlines() or [type(exc).__name__])[0]


def is_final(row: dict) -> bool:
    """Whether a row ends its task: a certificate, or an input error (the same file and options
    would fail the same way).  Internal errors are redone on resume."""
    return row.get("status") == "ok" or (row.get("error") or {}).get("kind") == "input"


# --------------------------------------------------------------------------- the results file
class ResultsFile:
    """The JSON-lines file of a batch: read (for resume), then appended to, one row a line.

    Each row is written by one ``os.write`` of the whole line on a file opened with
    ``O_APPEND``, then the next is started: a process killed mid-write leaves at most a torn
    last line without its newline, which :meth:`load` drops (and truncates away, so that the
    next row starts on a line of its own).  Any other line that is not a row is an error:
    the file is someone else's, and is not overwritten.
    """

    def __init__(self, path):
        self.path = os.fspath(path)
        self.torn = 0
        self._fd = None

    def load(self) -> dict[str, dict]:
        """Key -> the last row of that key in the file (empty if there is no file)."""
        if not os.path.exists(self.path):
            return {}
        with open(self.path, "rb") as fh:
            data = fh.read()
        lines = data.split(b"\n")
        tail = lines.pop()  # b"" when the file ends with a newline
        rows: dict[str, dict] = {}
        for no, line in enumerate(lines, 1):
            if not line.strip():
                continue
            row = self._parse(line)
            if row is None:
                raise InvalidPackingError(f"--results: {self.path} line {no} is not a {ROW_FORMAT} row; "
                                          "give a new file, or delete this one to start over")
            rows[row["key"]] = row
        if tail.strip():
            row = self._parse(tail)
            if row is None:  # torn by a kill mid-write: dropped, and cut off before appending
                self.torn = 1
                with open(self.path, "r+b") as fh:
                    fh.truncate(len(data) - len(tail))
            else:  # a whole row whose newline was lost: keep it, and end its line
                rows[row["key"]] = row
                with open(self.path, "ab") as fh:
                    fh.write(b"\n")
        return rows

    @staticmethod
    def _parse(line: bytes):
        try:
            row = json.loads(line)
        except ValueError:
            return None
        return row if isinstance(row, dict) and row.get("format") == ROW_FORMAT and "key" in row else None

    def append(self, row: dict) -> None:
        """Write ``row`` as one line, whole, and flush it to the operating system."""
        if self._fd is None:
            self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        data = (json.dumps(row, allow_nan=False, default=_json_default) + "\n").encode()
        view = memoryview(data)
        while view:  # a regular file takes it in one write; a short write is finished, not torn
            view = view[os.write(self._fd, view):]

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _json_default(value):
    from .io import json_ready

    return json_ready(value)


# --------------------------------------------------------------------------- progress
class Progress:
    """A tqdm bar on a terminal (when tqdm is installed), else one line per finished packing:
    ``jamcert: [k/n] label: verdict (t s)``."""

    def __init__(self, total: int, done: int = 0, stream=None, enabled: bool = True):
        self.stream = sys.stderr if stream is None else stream
        self.total, self.done, self.enabled = total, done, enabled
        self.bar = None
        if enabled and _isatty(self.stream):
            try:
                from tqdm import tqdm
            except ImportError:
                pass
            else:
                self.bar = tqdm(total=total, initial=done, unit="packing", file=self.stream,
                                desc="jamcert certify", dynamic_ncols=True)

    def update(self, row: dict) -> None:
        self.done += 1
        if self.bar is not None:
            self.bar.update(1)
        elif self.enabled:
            what = row.get("verdict") or f"error ({row['error']['message']})"
            print(f"jamcert: [{self.done}/{self.total}] {row['label']}: {what} ({row['time']:.3g} s)",
                  file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _isatty(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


# --------------------------------------------------------------------------- planning
def plan(items: Iterable, *, frames=None, frame=None, format=None, dim=None, options_sha=""):
    """The tasks of a batch, and the error rows of the paths that give none.

    Parameters
    ----------
    items : iterable of path or Packing
    frames : str or list, optional
        A `parse_frames` selection: one task per selected frame of each file (the file is
        read once here to count its frames).
    frame : int, optional
        The one frame to read of every file (``--frame``).
    format, dim
        How files are read (`jamcert.io.read_packing`).
    options_sha : str
        `options_digest` of the batch's options.

    Returns
    -------
    (list of Task, list of dict)
        The tasks in order (a task whose key repeats an earlier one is left out), and one
        error row per path that cannot be hashed or whose frames cannot be counted.
    """
    from .packing import Packing

    if isinstance(frames, str):
        frames = parse_frames(frames)
    tasks: list[Task] = []
    errors: list[dict] = []
    seen: set[str] = set()

    def add(**kw):
        key = kw.pop("key")
        if key not in seen:
            seen.add(key)
            tasks.append(Task(index=len(tasks) + len(errors), key=key, **kw))

    for k, item in enumerate(items):
        if isinstance(item, Packing):
            from .io import packing_to_dict

            sha = hashlib.sha256(json.dumps(packing_to_dict(item), sort_keys=True).encode()).hexdigest()
            add(label=f"packing[{k}]", key=_task_key(None, None, sha, options_sha), packing=item,
                file_sha256=sha)
            continue
        path = os.fspath(item)
        key_path = os.path.abspath(path)
        try:
            if not os.path.exists(path):
                raise InvalidPackingError(f"{path}: no such file")
            sha = _sha256_file(path)
            picked = [frame] if frames is None else select_frames(frames, _n_frames(path, format, dim))
            if not picked:
                raise InvalidPackingError(f"{path}: --frames selects no frame")
        except (InvalidPackingError, MissingExtraError, OSError) as exc:
            stub = Task(index=len(tasks) + len(errors), label=path, path=path, frame=frame,
                        key=_task_key(key_path, frame, None, options_sha))
            errors.append(error_row(stub, options_sha, "input", _first_line(exc)) | {"index": stub.index})
            continue
        for f in picked:
            label = path if frames is None and f is None else f"{path}[{f}]"
            add(label=label, key=_task_key(key_path, f, sha, options_sha), path=path, frame=f,
                file_sha256=sha)
    return tasks, errors


# --------------------------------------------------------------------------- running
def _worker_init():
    """A pool worker: one BLAS thread, and SIGINT left to the parent (it stops the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    pin_blas_threads()


def pin_blas_threads() -> None:
    """Limit the BLAS/OpenMP pools already loaded in this process to one thread, when
    threadpoolctl is installed (the variables of `THREAD_VARIABLES`, read when numpy loads,
    are set before the workers start: `_one_thread_children`)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


@contextlib.contextmanager
def _one_thread_children():
    """The parent's environment with `THREAD_VARIABLES` = 1 while the pool spawns its workers
    (a spawned child reads them before it imports numpy); restored afterwards."""
    saved = {name: os.environ.get(name) for name in THREAD_VARIABLES}
    os.environ.update({name: "1" for name in THREAD_VARIABLES})
    try:
        yield
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like SIGINT's KeyboardInterrupt: no ``except Exception`` of a task takes it."""


#: The signals received by the running batch's main thread (`_signals_as_interrupt`).
_RECEIVED: list[int] = []


def _interrupt(signum):
    return _Terminated() if signum == signal.SIGTERM else KeyboardInterrupt()


@contextlib.contextmanager
def _signals_as_interrupt():
    """SIGINT and SIGTERM raise KeyboardInterrupt / `_Terminated` in the main thread, and are
    recorded in `_RECEIVED`: library code that turns the raised interrupt into an ordinary
    exception (an ``except BaseException`` that re-raises another type, as a compiler may)
    cannot make a signal into an internal-error row — `certify_task` and the loop of
    `certify_many` look at the record."""
    import threading

    _RECEIVED.clear()
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        _RECEIVED.append(signum)
        raise _interrupt(signum)

    previous = {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


def _run_serial(tasks, options, opt_sha) -> Iterator[dict]:
    for task in tasks:
        yield certify_task(task, options, opt_sha)


#: What the forkserver imports once, so that each forked worker starts with the numeric
#: stack loaded (a spawned worker pays ~3 s of imports; docs/batches.md, "Workers").
PRELOAD = ("jamcert.batch", "jamcert.pipeline.certify", "jamcert.io", "jamcert.snap")


def _pool_context():
    """The ``forkserver`` start method where there is one (POSIX), preloading `PRELOAD`;
    else ``spawn``.  Both start workers from a fresh interpreter, not a fork of this
    process (which may hold threads and the user's state); the server is started, with the
    one-thread environment, by the first pool and serves every later one.
    ``JAMCERT_START_METHOD=spawn`` chooses spawn."""
    import multiprocessing

    method = os.environ.get("JAMCERT_START_METHOD", "forkserver")
    if method not in multiprocessing.get_all_start_methods():
        method = "spawn"
    ctx = multiprocessing.get_context(method)
    if method == "forkserver":
        ctx.set_forkserver_preload(list(PRELOAD))
    return ctx


def _run_pool(tasks, options, opt_sha, jobs) -> Iterator[dict]:
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    with _one_thread_children():
        pool = ProcessPoolExecutor(max_workers=jobs, mp_context=_pool_context(), initializer=_worker_init)
        try:
            pending = {pool.submit(certify_task, t, options, opt_sha) for t in tasks}
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for fut in done:
                    try:
                        yield fut.result()
                    except BrokenProcessPool:
                        raise WorkerDied("a worker process died (killed, or out of memory); the "
                                         "finished rows are kept, and the same command resumes") from None
        except BaseException:
            # stop now: queued tasks are cancelled and running ones killed (their rows are not
            # written; resume redoes them).  Python < 3.14 has no public way to kill the workers.
            procs = list((getattr(pool, "_processes", None) or {}).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in procs:
                proc.terminate()
            raise
        pool.shutdown(wait=True)


def _run_dask(tasks, options, opt_sha, scheduler) -> Iterator[dict]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise MissingExtraError("--scheduler needs dask.distributed: pip install 'jamcert[dask]'") from None
    with Client(scheduler) as client:
        client.run(pin_blas_threads)  # the nanny sets the variables too (pre-spawn-environ)
        futures = {client.submit(certify_task, t, options, opt_sha, pure=False): t for t in tasks}
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: this task kills workers
                    yield error_row(futures[fut], opt_sha, "internal", f"{type(exc).__name__}: "
                                    f"{_first_line(exc)}")
        except BaseException:
            client.cancel(list(futures))
            raise


def _warm_numba(options, stream) -> None:
    """Compile certify's kernels once here when they are not cached, before the workers
    would all compile them at once (jamcert.warmup)."""
    from .warmup import cached, sentinel_kernels, warm_certify

    rigorous = bool(options.get("rigorous"))
    kernels = sentinel_kernels("certify", rigorous=rigorous)
    if os.environ.get("NUMBA_DISABLE_JIT", "0") not in ("", "0") or all(cached(*k) for k in kernels):
        return
    print("jamcert: warming the numba cache once before the workers start", file=stream, flush=True)
    warm_certify(rigorous=rigorous, stream=stream)


def _certify_defaults() -> dict:
    """`jamcert.certify`'s defaults of `CERTIFY_OPTIONS`: an option left out and the same
    option given at its default make the same key."""
    import inspect

    from .pipeline.certify import certify

    params = inspect.signature(certify).parameters
    return {k: params[k].default for k in CERTIFY_OPTIONS}


def certify_many(items: Iterable, *, jobs: int = 1, results=None, frames=None, frame: int | None = None,
                 format: str | None = None, dim: int | None = None, scheduler: str | None = None,
                 snap: bool = False, progress: bool = False, stream=None, warm: bool = True,
                 **options) -> list[dict]:
    """Certify many packings (files, frames of trajectories, or `Packing` objects); one row each.

    Parameters
    ----------
    items : iterable of path or Packing
    jobs : int
        Worker processes of the local pool (1: in this process).  Ignored with ``scheduler``.
    results : path, optional
        The JSON-lines results file: rows are appended as they finish; when the file exists,
        the tasks it already holds a final row for (`is_final`) are not redone.
    frames : str or list, optional
        Frames of each trajectory (`parse_frames`: ``"all"``, ``"0:10:2"``, ``"3,-1"``).
    frame : int, optional
        The single frame of each file (default: the reader's, the last).
    format, dim
        How files are read (`jamcert.io.read_packing`).
    scheduler : str, optional
        A ``dask.distributed`` scheduler address (``tcp://host:8786``): the tasks run there.
    snap : bool
        Snap each packing to its contact network first (`certify_packing`).
    progress : bool
        Show progress on ``stream`` (`Progress`).
    stream : file, optional
        Where progress and notes go (default ``sys.stderr``).
    warm : bool
        With workers: compile certify's kernels here first when they are not cached
        (jamcert.warmup; False leaves each worker to compile what it needs).
    **options
        `CERTIFY_OPTIONS` for `jamcert.certify`.

    Returns
    -------
    list of dict
        One row per task in input order (docs/batches.md, "Rows"), resumed ones included.

    Raises
    ------
    BatchInterrupted
        On SIGINT or SIGTERM (``signum`` says which); the rows finished so far are in
        ``results``.
    WorkerDied
        When a local worker process dies.
    """
    unknown = set(options) - set(CERTIFY_OPTIONS)
    if unknown:
        raise TypeError(f"certify_many: unknown option(s) {', '.join(sorted(unknown))}")
    if not isinstance(jobs, int) or jobs < 1:
        raise InvalidPackingError(f"--jobs: must be an integer >= 1 (got {jobs!r})")
    if frames is not None and frame is not None:
        raise InvalidPackingError("--frames and --frame: give one of them")
    stream = sys.stderr if stream is None else stream
    keyed = {**_certify_defaults(), **options, "snap": bool(snap), "format": format, "dim": dim}
    opt_sha = options_digest(keyed)
    tasks, failed = plan(items, frames=frames, frame=frame, format=format, dim=dim, options_sha=opt_sha)
    store = None if results is None else ResultsFile(results)
    old = {} if store is None else store.load()
    reused = [dict(old[t.key], index=t.index) for t in tasks if t.key in old and is_final(old[t.key])]
    todo = [t for t in tasks if not (t.key in old and is_final(old[t.key]))]
    if store is not None and (reused or store.torn):
        torn = " (a torn last line was dropped)" if store.torn else ""
        print(f"jamcert: resuming from {store.path}: {len(reused)} of {len(tasks)} packings already "
              f"done{torn}", file=stream, flush=True)
    if store is not None:  # the paths that gave no task are rows of the file too
        for row in failed:
            if row["key"] not in old:
                store.append({k: v for k, v in row.items() if k != "index"})
    rows = failed + reused
    if warm and todo and (scheduler is not None or jobs > 1):
        _warm_numba(options, stream)
    bar = Progress(len(tasks) + len(failed), done=len(rows), stream=stream, enabled=progress)
    index = {t.key: t.index for t in todo}
    options_all = {**options, "snap": bool(snap), "format": format, "dim": dim}
    if scheduler is not None:
        runner = _run_dask(todo, options_all, opt_sha, scheduler)
    elif jobs > 1 and len(todo) > 1:
        runner = _run_pool(todo, options_all, opt_sha, min(jobs, len(todo)))
    else:
        runner = _run_serial(todo, options_all, opt_sha)
    try:
        with _signals_as_interrupt():
            for row in runner:
                if _RECEIVED:  # a row computed while a signal came is not kept
                    raise _interrupt(_RECEIVED[-1])
                if store is not None:
                    store.append(row)
                rows.append(dict(row, index=index[row["key"]]))
                bar.update(row)
    except KeyboardInterrupt as exc:
        term = isinstance(exc, _Terminated)
        raise BatchInterrupted("terminated" if term else "interrupted",
                               signal.SIGTERM if term else signal.SIGINT, len(rows), len(tasks)) from None
    finally:
        runner.close()
        bar.close()
        if store is not None:
            store.close()
    return sorted(rows, key=lambda r: r["index"])


# --------------------------------------------------------------------------- the report
def exit_status(rows: list[dict]) -> int:
    """0 when every row holds a certificate (whatever its verdict); 1 when any row is an
    internal error; else 2 when any is an input error (docs/batches.md, "Exit status")."""
    kinds = {(r.get("error") or {}).get("kind") for r in rows if r.get("status") != "ok"}
    return EXIT_INTERNAL if "internal" in kinds else EXIT_INPUT if kinds else EXIT_OK


def summary_table(rows: list[dict]) -> str:
    """One line per row (packing, verdict, order, evidence, Zbar = 2M/N, floppy modes, time),
    the error messages under the table, and a count of the verdicts."""
    head = ("packing", "verdict", "order", "evidence", "Zbar", "N_floppy", "time/s")
    body = []
    for r in rows:
        if r.get("status") == "ok":
            z = "-" if r.get("z_mean") is None else f"{r['z_mean']:.3f}"
            body.append((r["label"], r["verdict"], str(r["order"] or "-"), str(r["evidence"] or "-"), z,
                         "-" if r.get("n_floppy") is None else str(r["n_floppy"]), f"{r['time']:.3f}"))
        else:
            body.append((r["label"], "error", "-", "-", "-", "-", f"{r.get('time', 0.0):.3f}"))
    widths = [max(len(x) for x in col) for col in zip(head, *body)]
    lines = ["  ".join(c.ljust(w) if k < 4 else c.rjust(w) for k, (c, w) in enumerate(zip(line, widths)))
             .rstrip() for line in [head, *body]]
    errors = [f"error: {_named(r['label'], r['path'], r['error']['message'])}" for r in rows
              if r.get("status") != "ok"]
    counts = {v: sum(r.get("verdict") == v for r in rows) for v in ("jammed", "not_jammed", "inconclusive")}
    n_err = sum(r.get("status") != "ok" for r in rows)
    total = ", ".join(f"{n} {v}" for v, n in counts.items())
    return "\n".join(lines + errors + [f"{len(rows)} packings: {total}, {n_err} error(s)"])


def _named(label, path, message) -> str:
    """``label: message``, unless the message names the file already."""
    return message if path and message.startswith(path) and label == path else f"{label}: {message}"


# --------------------------------------------------------------------------- the command line
def add_batch_options(parser) -> None:
    """The options of ``jamcert certify`` that make a batch (docs/batches.md)."""
    g = parser.add_argument_group("batches (docs/batches.md)")
    g.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="certify the files in N worker processes (default 1)")
    g.add_argument("--frames", default=None, metavar="SEL",
                   help="frames of each trajectory: 'all', K, or start:stop:step, comma-separated")
    g.add_argument("--results", default=None, metavar="OUT.jsonl",
                   help="write one JSON row per packing as it finishes; if the file exists, the "
                        "packings it holds are not redone (resume)")
    g.add_argument("--scheduler", default=None, metavar="ADDR",
                   help="run on a dask.distributed cluster (tcp://host:8786; jamcert[dask])")
    g.add_argument("--no-progress", action="store_true", help="no progress bar or progress lines")


#: The options of a single certificate that a batch refuses (the rows hold the results).
_SINGLE_ONLY = (("json", "--json"), ("output", "--output"), ("snapped_output", "--snapped-output"),
                ("plot", "--plot"))


def is_batch(args) -> bool:
    """Whether ``jamcert certify`` was given a batch: several files or a batch option."""
    return len(args.files or []) > 1 or any(
        getattr(args, name) not in (None, False) for name in ("jobs", "frames", "results", "scheduler"))


def run_batch(args) -> int:
    """``jamcert certify FILE… [--jobs N] [--frames SEL] [--results R] [--scheduler ADDR]``:
    the table on stdout, progress on stderr; the status of `exit_status`, 130 on SIGINT and
    143 on SIGTERM (the finished rows are in ``--results``)."""
    if args.scene:
        raise InvalidPackingError("--jobs, --frames, --results and --scheduler take FILEs, not a --scene")
    for dest, option in _SINGLE_ONLY:
        if getattr(args, dest):
            raise InvalidPackingError(f"{option}: one certificate per run; a batch writes its rows with "
                                      "--results (docs/batches.md)")
    if args.results is not None:
        folder = os.path.dirname(os.path.abspath(args.results))
        if not os.path.isdir(folder):
            raise InvalidPackingError(f"--results: folder {folder} does not exist (got {args.results!r})")
        if os.path.isdir(args.results):
            raise InvalidPackingError(f"--results: is a directory (got {args.results!r})")
    from .tolerances import DEFAULT_CONTACT_TOL

    try:
        rows = certify_many(
            args.files, jobs=1 if args.jobs is None else args.jobs, results=args.results,
            frames=args.frames, frame=args.frame, format=args.format_in, dim=args.dim,
            scheduler=args.scheduler, snap=args.snap, progress=not args.no_progress,
            contact_tol=DEFAULT_CONTACT_TOL if args.contact_tol is None else args.contact_tol,
            gap_tol=args.gap_tol, solver=args.solver, rigorous=args.rigorous,
            keep_rattlers=args.keep_rattlers, rank_rtol=args.rank_rtol, trust_contacts=args.trust_contacts,
            method=args.method)
    except BatchInterrupted as exc:
        kept = (f"; the finished rows are in {args.results}, and the same command resumes"
                if args.results else "")
        print(f"jamcert: {exc} after {exc.done} of {exc.total} packings{kept}", file=sys.stderr)
        return EXIT_TERMINATED if exc.signum == signal.SIGTERM else EXIT_INTERRUPTED
    except WorkerDied as exc:
        print(f"jamcert: error: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    print(summary_table(rows))
    return exit_status(rows)
