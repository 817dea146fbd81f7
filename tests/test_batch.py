"""Batches (issue 16, item 4): many packings and trajectory frames, ``--jobs``, resume, Dask.

The reference for every verdict is the scene registry (the paper's cases, docs/scenes.md),
not another run of the batch: a batch of 50 files mixing jammed, not jammed and an
unreadable file gives the registry's verdict and order for each packing with one process,
with a pool of two, and on a local Dask cluster, and an error row for the bad file.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jamcert import certify_many
from jamcert.batch import ResultsFile, exit_status, parse_frames, select_frames
from jamcert.errors import InvalidPackingError
from jamcert.io import save_packing
from jamcert.scenes import SCENES, scene

ROOT = Path(__file__).resolve().parents[1]
ENV_OMP = os.environ.get("OMP_NUM_THREADS")

#: Small scenes that certify in milliseconds: jammed (orders 1 and 2, 2D and 3D) and not.
MIX = ("disk_among_three", "rattler_in_cage", "ellipse_among_four", "three_contacts_nonconcurrent",
       "square_lattice_disks", "sphere_among_four", "triangular_lattice_disks")


def write_batch(folder: Path, n=50):
    """``n - 1`` scene files (each non-periodic one moved rigidly by its own offset, so that
    no two files are the same bytes) and one unreadable file; (paths, expected) where
    expected[path] is the registry's (verdict, order), None for the bad file."""
    paths, expected = [], {}
    for k in range(n - 1):
        name = MIX[k % len(MIX)]
        p = scene(name)
        if not p.periodic:  # a rigid translation leaves the verdict as it is
            p = p.replace(centers=p.centers + 0.125 * (k // len(MIX)))
        path = folder / f"p{k:02d}_{name}.json"
        save_packing(p, path)
        paths.append(str(path))
        expected[str(path)] = (SCENES[name].verdict, SCENES[name].order)
    bad = folder / "p49_bad.json"
    bad.write_text('{"dim": 2, "centers": [[0, 0]], "semiax')
    paths.append(str(bad))
    expected[str(bad)] = None
    return paths, expected


def check_rows(rows, expected):
    assert [r["path"] for r in rows] == list(expected)  # input order, one row each
    for r in rows:
        want = expected[r["path"]]
        if want is None:
            assert r["status"] == "error" and r["error"]["kind"] == "input"
            assert "p49_bad.json" in r["error"]["message"]
        else:
            assert r["status"] == "ok", r
            assert (r["verdict"], r["order"]) == want, r["label"]
    assert exit_status(rows) == 2  # one invalid file: status 2, the others certified


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    return write_batch(tmp_path_factory.mktemp("batch"))


def test_one_process_and_a_pool_of_two_give_the_registry_verdicts(batch, tmp_path):
    paths, expected = batch
    serial = certify_many(paths, jobs=1)
    check_rows(serial, expected)
    pooled = certify_many(paths, jobs=2, results=tmp_path / "rows.jsonl")
    check_rows(pooled, expected)
    # two worker processes, neither of them this one (spawned, not run in-process)
    pids = {r["worker"]["pid"] for r in pooled if r["status"] == "ok"}
    assert len(pids) == 2 and os.getpid() not in pids
    assert {r["worker"]["omp_threads"] for r in pooled} == {"1"}  # one BLAS thread per worker
    assert os.environ.get("OMP_NUM_THREADS") == ENV_OMP  # ... and this process's own left as it was
    lines = (tmp_path / "rows.jsonl").read_text().splitlines()
    assert sorted(json.loads(s)["key"] for s in lines) == sorted(r["key"] for r in pooled)
    # Z̄ = 2M/N from the row's own counts; the rattler of rattler_in_cage is not counted
    for r in pooled:
        if r["status"] == "ok" and r["n_particles"]:
            assert r["z_mean"] == pytest.approx(2 * r["n_contacts"] / r["n_particles"])
    cage = next(r for r in pooled if "rattler_in_cage" in r["path"])
    assert cage["n_rattlers"] == 1


@pytest.mark.slow  # ~25 s on two shared cores: the cluster's start and its workers' imports
def test_a_local_dask_cluster_gives_the_same_rows(batch):
    distributed = pytest.importorskip("distributed")
    paths, expected = batch
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        rows = certify_many(paths, scheduler=cluster.scheduler_address)
    check_rows(rows, expected)
    assert len({r["worker"]["pid"] for r in rows if r["status"] == "ok"}) == 2


# ──── resume ──────────────────────────────────────────────────────────────────

def _cli(args, **kw):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.Popen([sys.executable, "-m", "jamcert.cli", "certify", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, **kw)


def _lines(path):
    return path.read_text().splitlines() if path.exists() else []


@pytest.mark.parametrize("jobs, sig, code", [pytest.param(2, signal.SIGINT, 130, marks=pytest.mark.slow),
                                              (1, signal.SIGTERM, 143)])
def test_an_interrupted_batch_resumes_without_redoing_finished_packings(batch, tmp_path, jobs, sig, code):
    paths, expected = batch
    out = tmp_path / "rows.jsonl"
    args = [*paths, "--jobs", jobs, "--results", out, "--no-progress"]
    proc = _cli(args)
    k = 5
    deadline = time.monotonic() + 240
    while len(_lines(out)) < k and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    proc.send_signal(sig)
    table, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err + table + "".join(_lines(out)[-3:])
    first = _lines(out)
    assert k <= len(first) < len(paths), "the signal came too late to test a resume"
    assert "the same command resumes" in err.splitlines()[-1]
    rows = [json.loads(s) for s in first]  # whole lines only: no torn row after a signal
    proc = _cli(args)
    table, err = proc.communicate(timeout=300)
    assert proc.returncode == 2, err  # the unreadable file
    assert f"resuming from {out}: {len(first)} of {len(paths)} packings already done" in err
    after = _lines(out)
    assert after[: len(first)] == first  # the finished rows are kept as they were ...
    keys = [json.loads(s)["key"] for s in after]
    assert len(after) == len(paths) and len(set(keys)) == len(paths)  # ... and none is redone
    assert not {r["key"] for r in rows} & {json.loads(s)["key"] for s in after[len(first):]}
    by_path = {json.loads(s)["path"]: json.loads(s) for s in after}
    for path, want in expected.items():
        r = by_path[path]
        assert (r.get("verdict"), r.get("order")) == (want or (None, None))
    # the table: one line per packing, in the order given
    body = table.splitlines()[1: 1 + len(paths)]
    assert [line.split()[0] for line in body] == paths


@pytest.mark.slow  # two pools of spawned workers, ~25 s
def test_a_killed_worker_stops_the_batch_and_the_same_command_resumes(batch, tmp_path):
    paths, expected = batch
    out = tmp_path / "rows.jsonl"
    args = [*paths, "--jobs", 2, "--results", out, "--no-progress"]
    proc = _cli(args)
    deadline = time.monotonic() + 240
    while len(_lines(out)) < 3 and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    victim = next(r for r in map(json.loads, _lines(out)) if r["status"] == "ok")["worker"]["pid"]
    os.kill(victim, signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    first = _lines(out)
    if proc.returncode == 2 and len(first) == len(paths):
        pytest.skip("the batch finished before the kill landed")
    assert proc.returncode == 1 and "a worker process died" in err.splitlines()[-1], err
    proc = _cli(args)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 2 and f"{len(first)} of {len(paths)} packings already done" in err, err
    after = _lines(out)
    assert after[: len(first)] == first and len(after) == len(paths)
    assert len({json.loads(s)["key"] for s in after}) == len(paths)


def test_the_numba_cache_is_warmed_once_in_the_parent_before_a_pool(batch, monkeypatch):
    import jamcert.warmup

    calls = []
    monkeypatch.setattr(jamcert.warmup, "cached", lambda module, function: False)  # a cold cache
    monkeypatch.setattr(jamcert.warmup, "warm_certify", lambda **kw: calls.append((os.getpid(), kw)))
    paths, expected = batch
    certify_many(paths[:2], jobs=1)
    assert calls == []  # one process compiles what it needs as it goes
    certify_many(paths[:4], jobs=2, stream=sys.stderr)
    certify_many(paths[4:6], jobs=2, stream=sys.stderr, rigorous=True)
    assert [(pid, kw["rigorous"]) for pid, kw in calls] == [(os.getpid(), False), (os.getpid(), True)]


def test_progress_bar_on_a_terminal_and_lines_elsewhere(batch):
    import io

    pytest.importorskip("tqdm")

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    paths, _ = batch
    tty, log = Terminal(), io.StringIO()
    certify_many(paths[:3], progress=True, stream=tty)
    certify_many(paths[:3], progress=True, stream=log)
    assert "3/3" in tty.getvalue() and "\r" in tty.getvalue()
    assert log.getvalue().splitlines()[-1].startswith(f"jamcert: [3/3] {paths[2]}: ")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_that_library_code_turns_into_an_error_still_stops_the_batch(batch, tmp_path,
                                                                             monkeypatch, sig):
    """A compiler (numba, compiling a kernel for the 6th packing on a cold cache) may catch the
    raised interrupt and raise its own error: that must stop the batch, not become an
    internal-error row that lets it run on (CI once saw exit 1 instead of 143)."""
    import jamcert.batch as jb

    real, calls = jb.certify_packing, []

    def certify(packing, **kw):
        calls.append(1)
        if len(calls) == 3:
            try:
                os.kill(os.getpid(), sig)
                time.sleep(5)  # interrupted at once by the handler
            except BaseException as exc:
                raise RuntimeError("compilation failed") from exc
        return real(packing, **kw)

    monkeypatch.setattr(jb, "certify_packing", certify)
    paths, _ = batch
    out = tmp_path / "rows.jsonl"
    before = signal.getsignal(signal.SIGINT)  # SIG_IGN in a background job without job control
    with pytest.raises(jb.BatchInterrupted) as exc:
        certify_many(paths[:6], results=out, progress=False)
    assert exc.value.signum == sig and exc.value.done == 2
    assert len(_lines(out)) == 2  # the interrupted packing has no row: a rerun redoes it
    assert signal.getsignal(signal.SIGINT) is before  # handlers restored


def test_a_torn_last_line_is_dropped_and_its_packing_redone(batch, tmp_path, capsys):
    paths, expected = batch
    few = paths[:6]
    out = tmp_path / "rows.jsonl"
    done = certify_many(few[:5], results=out)
    whole = out.read_bytes()
    torn = json.dumps(certify_many(few[5:6])[0]).encode()[:150]  # a kill mid-write: no newline
    out.write_bytes(whole + torn)
    rows = certify_many(few, results=out, stream=sys.stderr)
    assert "a torn last line was dropped" in capsys.readouterr().err
    lines = out.read_bytes().splitlines(keepends=True)
    assert len(lines) == 6 and all(s.endswith(b"\n") for s in lines)
    assert b"".join(lines[:5]) == whole  # the five finished rows untouched
    assert [r["started"] for r in rows[:5]] == [r["started"] for r in done]  # not redone
    assert rows[5]["verdict"] == expected[few[5]][0]


def test_a_foreign_line_in_the_results_file_is_refused(tmp_path):
    out = tmp_path / "rows.jsonl"
    out.write_text('{"format": "jamcert.batch-row", "key": "a"}\nnot a row\n{"format": "x"}\n')
    with pytest.raises(InvalidPackingError, match="line 2 is not a jamcert.batch-row"):
        ResultsFile(out).load()
    assert out.read_text().count("\n") == 3  # left as it was


def test_the_key_holds_the_file_bytes_and_the_verdict_options(batch, tmp_path):
    paths, _ = batch
    out = tmp_path / "rows.jsonl"
    certify_many(paths[:2], results=out)
    certify_many(paths[:2], results=out, contact_tol=1e-8)  # another option: redone
    assert len(_lines(out)) == 4
    p = Path(paths[0])
    copy = tmp_path / p.name
    copy.write_bytes(p.read_bytes())
    certify_many([copy], results=out)
    assert len(_lines(out)) == 5
    save_packing(scene("fig5_flexible"), copy)  # new bytes at the same path: redone
    rows = certify_many([copy], results=out)
    assert len(_lines(out)) == 6 and rows[0]["verdict"] == "not_jammed"
    certify_many([copy], results=out)
    assert len(_lines(out)) == 6
    from jamcert.tolerances import DEFAULT_CONTACT_TOL

    certify_many([copy], results=out, contact_tol=DEFAULT_CONTACT_TOL, solver="clarabel")  # the defaults
    assert len(_lines(out)) == 6


# ──── frames of a trajectory ──────────────────────────────────────────────────

def _frame(gsd_hoomd, p):
    """A GSD frame of a 2D packing in HOOMD's schema, one type per particle."""
    f = gsd_hoomd.Frame()
    f.configuration.box = [40.0, 40.0, 0.0, 0.0, 0.0, 0.0]
    f.particles.N = p.n
    f.particles.position = np.column_stack([p.centers, np.zeros(p.n)])
    t = p.orientations
    f.particles.orientation = np.column_stack([np.cos(t / 2), 0 * t, 0 * t, np.sin(t / 2)])
    f.particles.types = [f"t{k}" for k in range(p.n)]
    f.particles.typeid = np.arange(p.n)
    f.particles.type_shapes = [{"type": "Ellipsoid", "a": float(a[0]), "b": float(a[1]), "c": float(a[1])}
                               for a in p.semiaxes]
    f.log["particles/jamcert/frozen"] = p.frozen.astype(np.uint8)
    f.log["jamcert/periodic"] = np.array([0], dtype=np.uint8)
    return f


def test_frames_of_a_gsd_trajectory(tmp_path, capsys):
    gsd_hoomd = pytest.importorskip("gsd.hoomd")
    names = ["disk_among_three", "three_contacts_nonconcurrent", "ellipse_among_four", "fig5_flexible",
             "disk_among_three"]
    path = tmp_path / "traj.gsd"
    with gsd_hoomd.open(str(path), mode="w", precision="double") as traj:
        for name in names:
            traj.append(_frame(gsd_hoomd, scene(name)))
    rows = certify_many([path], frames="all")
    assert [r["frame"] for r in rows] == [0, 1, 2, 3, 4]
    assert [r["verdict"] for r in rows] == [SCENES[n].verdict for n in names]
    assert [r["frame_read"] for r in rows] == [0, 1, 2, 3, 4] and rows[0]["n_frames"] == 5
    rows = certify_many([path], frames="1:5:2")
    assert [(r["label"], r["verdict"]) for r in rows] == [(f"{path}[1]", "not_jammed"),
                                                          (f"{path}[3]", "not_jammed")]
    # the command line: one table row per frame, status 0
    from jamcert.cli import main

    assert main(["certify", str(path), "--frames", "0,-1", "--no-progress"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert [line.split()[:2] for line in out[1:3]] == [[f"{path}[0]", "jammed"], [f"{path}[4]", "jammed"]]
    assert out[-1] == "2 packings: 2 jammed, 0 not_jammed, 0 inconclusive, 0 error(s)"


def test_frame_selections():
    assert select_frames(parse_frames("all"), 4) == [0, 1, 2, 3]
    assert select_frames(parse_frames("0:10:2"), 5) == [0, 2, 4]
    assert select_frames(parse_frames("-1,0,3,-1"), 4) == [3, 0]
    assert select_frames(parse_frames("::-1"), 3) == [2, 1, 0]
    with pytest.raises(InvalidPackingError, match="frame 7 is out of range"):
        select_frames(parse_frames("7"), 4)
    for bad in ("1:2:0", "a", "1:2:3:4", ""):
        with pytest.raises(InvalidPackingError, match="--frames"):
            parse_frames(bad)


# ──── the command line ────────────────────────────────────────────────────────

def test_command_line_batch_table_and_refusals(batch, tmp_path, capsys):
    from jamcert.cli import main

    paths, expected = batch
    assert main(["certify", *paths[:3], "--no-progress"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["packing", "verdict", "order", "evidence", "Zbar", "N_floppy", "time/s"]
    assert [line.split()[:3] for line in out[1:4]] == [[p, *map(str, expected[p])] for p in paths[:3]]
    for extra, needle in ((["--json"], "--json"), (["-o", tmp_path / "c.json"], "--output"),
                          (["--jobs", "0"], "--jobs"), (["--frames", "x"], "--frames"),
                          (["--frame", "0", "--frames", "all"], "--frames and --frame"),
                          (["--results", tmp_path / "no" / "r.jsonl"], "--results")):
        assert main(["certify", *paths[:2], *map(str, extra)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err
    assert not list(tmp_path.iterdir())
    # one file and no batch option: today's report, unchanged
    assert main(["certify", paths[0]]) == 0
    assert capsys.readouterr().out.startswith("verdict:   jammed (order 1)")


def test_packings_in_memory_and_their_keys(tmp_path):
    names = ["fig5_flexible", "sphere_among_four", "fig5_flexible"]
    out = tmp_path / "rows.jsonl"
    rows = certify_many([scene(n) for n in names], results=out)
    # the same packing twice is one task: its key is the SHA-256 of the packing's JSON form
    assert [(r["label"], r["verdict"]) for r in rows] == [("packing[0]", SCENES[names[0]].verdict),
                                                          ("packing[1]", SCENES[names[1]].verdict)]
    moved = scene("fig5_flexible")
    moved = moved.replace(centers=moved.centers + 0.5)
    rows = certify_many([scene("fig5_flexible"), moved], results=out)
    assert len(_lines(out)) == 3 and rows[1]["verdict"] == "not_jammed"  # only the moved one is new
