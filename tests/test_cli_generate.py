"""`jamcert generate` as a user meets it (issue 11): arguments checked before any work,
honest exits (code 3 and the miss recorded), resume only of the same run, interrupts that
leave a checkpoint, files with the umask's mode.

References are independent of the code under test: an uninterrupted in-process run for
the resumed ones, the process umask for file modes, the parameter that was changed for
the refusal's message.
"""

import argparse
import json
import os
import random
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from jamcert.cli import main
from jamcert.errors import GenerationInterrupted, ResumeMismatchError
from jamcert.io import atomic_write, load_packing
from jamcert.md import generate_packing
from jamcert.md.cli import add_generate_parser, check_arguments, stop_on_signals
from jamcert.tolerances import MD_CONTACT_NETWORK_MIN_PRESSURE

SRC = Path(__file__).resolve().parents[1] / "src"

#: The small run of these tests: 40 binary disks to p = 1e4 (about 1 s warm).
RUN = dict(n=40, dim=2, mixture="binary", target_pressure=1e4, rng=5, check=False)
RUN_ARGS = ["40", "--mixture", "binary", "--pressure", "1e4", "--seed", "5"]


def generate(tmp_path, *args):
    return main(["generate", *args, "--quiet"])


# ──── arguments checked before any work ──────────────────────────────────────


@pytest.mark.parametrize("args, option", [
    (["20", "--pressure", "inf"], "--pressure inf"),
    (["20", "--pressure", "nan"], "--pressure nan"),
    (["20", "--pressure", "1"], "--pressure 1.0"),
    (["20", "--density", "-0.5"], "--density -0.5"),
    (["20", "--density", "1.2"], "--density 1.2"),
    (["20", "--density", "0.91"], "densest packing of equal disks"),
    (["20", "--dim", "3", "--density", "0.75"], "densest packing of equal spheres"),
    (["1"], "n 1"),
    (["20", "--ratio", "0.5"], "--ratio 0.5"),
    (["20", "--beta", "-0.1"], "--beta -0.1"),
    (["20", "--max-collisions", "0"], "--max-collisions 0"),
    (["20", "--max-time", "-1"], "--max-time -1.0"),
    (["20", "--resume"], "--resume needs --checkpoint"),
])
def test_bad_arguments_exit_2_before_any_work(tmp_path, capsys, monkeypatch, args, option):
    import jamcert.md.generate as gen

    def no_compression(*a, **k):  # (was a 2 s time limit: imports alone take 5 s under load)
        raise AssertionError("generate_packing ran on bad arguments")

    monkeypatch.setattr(gen, "generate_packing", no_compression)
    out = tmp_path / "p.json"
    assert main(["generate", *args, "-o", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and option in err
    assert "accepted" in err or "needs" in err or "densest" in err
    assert not out.exists()


@pytest.mark.parametrize("kind", ["missing", "not_a_directory", "extension"])
def test_bad_output_path_refused_first(tmp_path, capsys, kind):
    (tmp_path / "plain").write_text("x")
    path = {"missing": tmp_path / "nodir" / "p.json",
            "not_a_directory": tmp_path / "plain" / "p.json",  # unwritable even for root
            "extension": tmp_path / "p.txt"}[kind]
    assert main(["generate", "20", "-o", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and ".tmp" not in err


def test_density_above_disks_for_ellipses_warns_only():
    ap = argparse.ArgumentParser()
    add_generate_parser(ap.add_subparsers(dest="command"))
    args = ap.parse_args(["generate", "20", "--ratio", "1.5", "--density", "0.92", "-o", "p.json"])
    warnings = check_arguments(args)
    assert len(warnings) == 1 and "no bound is known" in warnings[0]


# ──── honest exits ───────────────────────────────────────────────────────────


def test_max_collisions_is_a_budget_and_exit_3(tmp_path, capsys):
    out, stats_file = tmp_path / "p.json", tmp_path / "s.json"
    assert generate(tmp_path, "20", "--max-collisions", "100", "--seed", "1", "-o", str(out),
                    "--forces", str(stats_file)) == 3
    cap = capsys.readouterr()
    assert "target not reached" in cap.err and "--max-collisions 100" in cap.err
    assert "Z =" not in cap.out and "contacts" not in cap.out.split("(")[0]
    st = json.loads(stats_file.read_text())["stats"]
    assert st["collisions"] <= 100 and st["compression_collisions"] == st["collisions"]
    assert st["reached_target"] is False and st["stop_reason"] == "max_collisions"
    assert st["target_missed"]["pressure_reached"] == st["pressure"] < 1e6
    assert st["z_mean"] is None and st["n_contacts"] is None
    assert load_packing(out).contacts is None
    # the packing file itself says so (metadata.generate), without the --forces statistics
    from jamcert.io.native import read_packing

    meta = read_packing(out).metadata["generate"]
    assert meta["reached_target"] is False and meta["stop_reason"] == "max_collisions"
    assert meta["target_pressure"] == 1e6 and meta["pressure"] == st["pressure"]


def test_a_gas_gets_pressure_and_phi_not_contacts(tmp_path, capsys):
    out = tmp_path / "p.json"
    assert generate(tmp_path, "20", "--pressure", "5", "--seed", "2", "-o", str(out)) == 0
    line = capsys.readouterr().out
    assert "no contact network" in line and "Z =" not in line
    pk, contacts, f, st = generate_packing(20, 2, target_pressure=5, rng=2, check=False)
    assert st["pressure_final"] < MD_CONTACT_NETWORK_MIN_PRESSURE
    assert contacts == [] and st["z_mean"] is None and pk.contacts is None
    assert np.array_equal(load_packing(out).centers, pk.centers)


# ──── resume means the same run ──────────────────────────────────────────────


@pytest.fixture(scope="module")
def reference():
    """The uninterrupted run."""
    return generate_packing(**RUN)


def assert_same_packing(a, b):
    assert np.array_equal(a[0].centers, b[0].centers)
    assert np.array_equal(a[0].semiaxes, b[0].semiaxes)
    assert a[1] == b[1]
    assert np.array_equal(a[2], b[2])


def test_interrupt_at_a_random_cycle_resumes_bit_for_bit(tmp_path, reference):
    ck = tmp_path / "ck.npz"
    n_cycles = reference[3]["history"].shape[0]
    stop_at = random.Random().randrange(0, n_cycles)  # any cycle, the first included
    calls = iter(range(10**9))
    with pytest.raises(GenerationInterrupted) as exc:
        generate_packing(**RUN, checkpoint=str(ck),
                         should_stop=lambda: signal.SIGINT if next(calls) >= stop_at else None)
    assert ck.exists() and exc.value.cycle == stop_at, f"stop_at = {stop_at}"
    assert exc.value.checkpoint == str(ck)
    res = generate_packing(**RUN, checkpoint=str(ck), resume=True)
    assert_same_packing(res, reference)
    # statistics are cumulative and exact
    assert res[3]["collisions"] == reference[3]["collisions"]
    assert res[3]["totals"]["collisions"] == reference[3]["totals"]["collisions"]
    assert np.array_equal(res[3]["history"], reference[3]["history"])
    assert res[3]["resumed"]


def test_budget_stop_then_resume_is_the_uninterrupted_run(tmp_path, reference):
    ck = tmp_path / "ck.npz"
    part = generate_packing(**RUN, checkpoint=str(ck), max_collisions=3000)
    assert not part[3]["reached_target"] and part[3]["compression_collisions"] == 3000
    res = generate_packing(**RUN, checkpoint=str(ck), resume=True)
    assert res[3]["reached_target"]
    assert_same_packing(res, reference)
    assert res[3]["collisions"] == reference[3]["collisions"]


@pytest.fixture
def checkpoint(tmp_path):
    ck = tmp_path / "ck.npz"
    generate_packing(**RUN, checkpoint=str(ck), max_collisions=500)
    return ck


@pytest.mark.parametrize("change, name", [
    (dict(rng=6), "seed"), (dict(n=41), "n"), (dict(ratio=1.5), "ratio"),
    (dict(mixture="mono"), "mixture"), (dict(target_pressure=1e5), "target_pressure"),
])
def test_resume_with_other_parameters_refused_listing_them(checkpoint, change, name):
    with pytest.raises(ResumeMismatchError) as exc:
        generate_packing(**{**RUN, **change}, checkpoint=str(checkpoint), resume=True)
    assert [d[0] for d in exc.value.differences] == [name]
    assert name in str(exc.value)


def test_force_resume_only_where_meaningful(checkpoint):
    res = generate_packing(**{**RUN, "target_pressure": 2e4}, checkpoint=str(checkpoint),
                           resume=True, force_resume=True)
    assert res[3]["reached_target"] and res[3]["pressure"] >= 2e4
    assert res[3]["resume_changes"] == [["target_pressure", 1e4, 2e4]]
    with pytest.raises(ResumeMismatchError, match="cannot be changed"):
        generate_packing(**{**RUN, "rng": 6}, checkpoint=str(checkpoint), resume=True,
                         force_resume=True)


def test_cli_resume_refusal_exit_2_lists_differences(tmp_path, checkpoint, capsys):
    out = tmp_path / "p.json"
    code = main(["generate", "40", "--mixture", "binary", "--pressure", "1e4", "--seed", "9",
                 "--ratio", "1.2", "-o", str(out), "--checkpoint", str(checkpoint), "--resume",
                 "--quiet"])
    assert code == 2
    err = capsys.readouterr().err
    assert "seed: checkpoint 5, now 9" in err and "ratio: checkpoint 1.0, now 1.2" in err
    assert not out.exists()


def test_signal_handler_asks_to_stop_and_then_restores_default():
    # restored to what it was: default_int_handler, or SIG_IGN in a job started in the
    # background by a shell without job control (a CI run under nohup failed on that)
    before = signal.getsignal(signal.SIGINT)
    with stop_on_signals() as should_stop:
        assert should_stop() is None
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        assert should_stop() == signal.SIGTERM
        # a second signal would now end the process at once
        assert signal.getsignal(signal.SIGINT) is signal.SIG_DFL
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
    assert signal.getsignal(signal.SIGINT) is before


def _signal_self(sig):
    os.kill(os.getpid(), sig)
    time.sleep(0.05)  # the handler runs at the next bytecode of the main thread


def test_a_signal_while_writing_lets_the_writes_finish(tmp_path, monkeypatch, capsys):
    """A signal after the MD (here: during the packing's write) must not kill the command
    half-way: the atomic writes finish, the command says so and exits as if none came."""
    from jamcert.md import cli as md_cli

    real = md_cli.write_packing

    def write(*a, **k):
        _signal_self(signal.SIGTERM)
        real(*a, **k)

    monkeypatch.setattr(md_cli, "write_packing", write)
    out, f = tmp_path / "p.json", tmp_path / "f.json"
    assert main(["generate", "20", "--pressure", "5", "--seed", "1", "-o", str(out),
                 "--forces", str(f), "--quiet"]) == 0
    assert "SIGTERM after the run had finished" in capsys.readouterr().err
    assert load_packing(out).n == 20 and "stats" in json.loads(f.read_text())
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored (pytest's default)


def test_a_signal_during_the_snap_stops_it_and_keeps_the_md_result(tmp_path, monkeypatch,
                                                                    capsys):
    import jamcert.snap

    def snap(*a, **k):
        _signal_self(signal.SIGINT)
        time.sleep(5)  # interrupted at once by the handler
        raise AssertionError("the snap was not interrupted")

    monkeypatch.setattr(jamcert.snap, "snap_to_contact", snap)
    out = tmp_path / "p.json"
    assert main(["generate", "20", "--pressure", "1e4", "--seed", "1", "-o", str(out),
                 "--snap", "--quiet"]) == 130
    err = capsys.readouterr().err
    assert "SIGINT: the snap was stopped" in err and f"jamcert certify {out} --snap" in err
    pk = load_packing(out)  # the MD result, unsnapped
    assert pk.n == 20 and "snap" not in json.loads(out.read_text())["metadata"]["generate"]


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_in_a_subprocess_checkpoints_and_resumes_bit_for_bit(tmp_path, reference, sig,
                                                                    code):
    ck, out = tmp_path / "ck.npz", tmp_path / "p.json"
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    cmd = [sys.executable, "-m", "jamcert.cli", "generate", *RUN_ARGS, "-o", str(out),
           "--checkpoint", str(ck)]
    proc = subprocess.Popen(cmd, env=env, stderr=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    proc.stderr.read(4)  # "[md]": the first progress line, the compression is running
    # a random time: the 40 disks compress in ~0.4 s, so a late signal lands after the MD
    # (the writes then finish and the run exits 0: skipped here, tested above)
    time.sleep(random.uniform(0.0, 0.1))
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=120)
    if out.exists():  # the run had finished; a signal in the interpreter's teardown, after
        # main() restored the handlers, still ends the process by the default action
        assert proc.returncode in (0, -sig), stderr
        assert load_packing(out).n == 40
        pytest.skip("the run ended before the signal")
    assert proc.returncode == code, stderr
    assert "checkpoint of cycle" in stderr or "checkpoint in" in stderr
    assert "resume with: jamcert generate 40" in stderr and "--resume" in stderr
    assert "Traceback" not in stderr and ck.exists() and not out.exists()
    resumed = stderr.split("resume with: ")[1].split()[2:]
    assert main(["generate", *resumed]) == 0
    pk = load_packing(out)
    assert np.array_equal(pk.centers, reference[0].centers)
    assert list(pk.contacts) == reference[1]


# ──── files like other tools write them ──────────────────────────────────────


@pytest.mark.parametrize("mask", [0o022, 0o027, 0o077])
def test_file_mode_follows_the_umask(tmp_path, mask):
    old = os.umask(mask)
    try:
        path = tmp_path / "f.json"
        with atomic_write(path) as fh:
            fh.write("{}")
        assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask
        path.chmod(0o664)  # an existing file keeps its mode, as with `>` in a shell
        with atomic_write(path) as fh:
            fh.write("{}")
        assert stat.S_IMODE(path.stat().st_mode) == 0o664
    finally:
        os.umask(old)


def test_write_errors_name_the_users_path(tmp_path):
    path = tmp_path / "nodir" / "p.json"
    with pytest.raises(OSError) as exc, atomic_write(path) as fh:
        fh.write("x")
    assert exc.value.filename == str(path) and ".tmp" not in str(exc.value)
    assert list(tmp_path.iterdir()) == []


def test_generate_writes_umask_modes(tmp_path):
    old = os.umask(0o022)
    try:
        out, f = tmp_path / "p.json", tmp_path / "f.json"
        assert main(["generate", "20", "--pressure", "5", "--seed", "1", "-o", str(out),
                     "--forces", str(f), "--checkpoint", str(tmp_path / "c.npz"), "--quiet"]) == 0
        for p in (out, f, tmp_path / "c.npz"):
            assert stat.S_IMODE(p.stat().st_mode) == 0o644
    finally:
        os.umask(old)
