"""Tests of jamcert.warmup: the kernels compiled ahead, and the one-line notice of a cold cache.

The references are numba itself: its own cache locator and index file names, the index
it writes for a freshly compiled function, and its ``numba:compile`` event (fired only
when a function is really compiled, never on a cache load).
"""

import hashlib
import importlib
import io
import os
import pickle
import subprocess
import sys
import textwrap
import time
from argparse import Namespace
from pathlib import Path

import numba
import pytest

from jamcert import warmup as W
from jamcert.cli import main

SRC = Path(__file__).resolve().parents[1] / "src"

#: Counts numba's real compilations in a child process, after running ``CODE``.
COUNT_COMPILES = textwrap.dedent("""
    from numba.core import event
    n = [0]
    class L(event.Listener):
        def on_start(self, ev): n[0] += 1
        def on_end(self, ev): pass
    event.register("numba:compile", L())
    {code}
    print("compiles", n[0])
""")


def _env(**extra):
    env = dict(os.environ, PYTHONPATH=str(SRC) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.update(extra)
    return env


def _dispatcher(module, function):
    mod = importlib.import_module("jamcert." + module.removesuffix(".py").replace("/", "."))
    return getattr(mod, function)


@pytest.fixture
def fresh_notice(monkeypatch):
    """Forget that the notice was printed in this process (it prints once per process)."""
    monkeypatch.setattr(W._Once, "printed", False)
    monkeypatch.setattr(W._Once, "stream", None)


def test_kernel_modules_are_all_the_numba_modules():
    found = {p.relative_to(W.PACKAGE).as_posix() for p in W.PACKAGE.rglob("*.py")
             if "njit" in p.read_text() and p.name != "warmup.py"}
    assert found == set(W.KERNEL_MODULES)


@pytest.mark.parametrize("command, rigorous", [("certify", False), ("certify", True), ("generate", False)])
def test_sentinels_are_cached_numba_kernels_where_numba_puts_them(command, rigorous):
    kernels = W.sentinel_kernels(command, rigorous=rigorous)
    assert kernels and (rigorous is False or len(kernels) > len(W.sentinel_kernels(command)))
    for module, function in kernels:
        disp = _dispatcher(module, function)
        assert isinstance(disp, numba.core.registry.CPUDispatcher), (module, function)
        # numba's own locator and index name (its private fields: the reference)
        folder, index = Path(disp._cache._cache_path), disp._cache._cache_file._index_name
        assert folder == W.cache_dir(W.PACKAGE / module)
        assert Path(index).match(W._stem(W.PACKAGE / module, function))


def test_other_commands_need_no_kernel():
    assert W.sentinel_kernels("scenes") == W.sentinel_kernels("warmup") == ()
    assert W.announce_compiling(Namespace(command="scenes"), io.StringIO()) is False


def test_a_new_kernel_is_cold_until_numba_compiles_it_and_stale_after_an_edit(tmp_path, fresh_notice):
    source = tmp_path / "warm_probe_kernel.py"
    source.write_text("import numba\n\n\n@numba.njit(cache=True)\ndef probe(x):\n    return x + 1\n")
    sys.path.insert(0, str(tmp_path))
    try:
        mod = importlib.import_module("warm_probe_kernel")
        assert not W.is_cached(source, "probe")
        out = io.StringIO()
        W.listen_for_compiles(out)
        assert mod.probe(1) == 2  # numba compiles and writes its index
        assert W.is_cached(source, "probe")
        assert out.getvalue() == W.COMPILING_LINE + "\n"
        assert mod.probe(2.5) == 3.5  # a second compilation: the notice stays one line
        assert out.getvalue().count("\n") == 1
        later = time.time() + 5  # an edited source: numba's stamp no longer matches
        source.write_text(source.read_text() + "# edited\n")
        os.utime(source, (later, later))
        assert not W.is_cached(source, "probe")
    finally:
        sys.path.remove(str(tmp_path))
        sys.modules.pop("warm_probe_kernel", None)


def test_an_index_of_another_numba_version_is_cold(tmp_path):
    source = tmp_path / "k.py"
    source.write_text("x = 1\n")
    (tmp_path / "__pycache__").mkdir()
    index = tmp_path / "__pycache__" / Path(W._stem(source, "f").replace("*", "3"))
    digest = hashlib.sha256(source.read_bytes()).digest()
    index.write_bytes(pickle.dumps(numba.__version__) + pickle.dumps((digest, {})))
    assert W.is_cached(source, "f")
    index.write_bytes(pickle.dumps("0.0.1") + pickle.dumps((digest, {})))
    assert not W.is_cached(source, "f")


def _compiles_in_a_new_process(code):
    run = subprocess.run([sys.executable, "-c", COUNT_COMPILES.format(code=code)], env=_env(),
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr
    assert W.COMPILING_LINE not in run.stderr
    return int(run.stdout.split("compiles")[-1])


def test_the_scene_stages_cache_certify_and_a_new_process_compiles_nothing(capsys):
    W.run_stages(["scenes-2d", "scenes-3d"])
    assert "  scenes-2d:" in capsys.readouterr().err
    for module, function in W.sentinel_kernels("certify", rigorous=True):
        assert W.cached(module, function), (module, function)
    assert _compiles_in_a_new_process("from jamcert.cli import main; main(['certify', '--scene', "
                                      "'ellipsoid_among_six', '--rigorous'])") == 0


@pytest.mark.slow
def test_jamcert_warmup_caches_every_stage_and_generate_then_compiles_nothing(tmp_path, capsys):
    assert main(["warmup"]) == 0  # two child processes
    assert "jamcert warmup: done" in capsys.readouterr().err
    for command, rigorous in [("certify", True), ("generate", False)]:
        for module, function in W.sentinel_kernels(command, rigorous=rigorous):
            assert W.cached(module, function), (module, function)
    # many kernels, not a handful (88 on 2026-12-17: the MD's ~30 hot helpers are inlined
    # into its event loop, so they have no cache files of their own)
    assert sum(len(v) for v in W.cached_kernels().values()) >= 80
    out = tmp_path / "g.json"
    generate = ["generate", "8", "--dim", "3", "--ratio", "1.3", "--pressure", "1e3", "--quiet",
                "-o", str(out)]
    assert _compiles_in_a_new_process(f"from jamcert.cli import main; main({generate!r})") == 0


def test_no_notice_when_warm(fresh_notice):
    W.run_stages(["scenes-2d"], io.StringIO())  # fig5 certified in this cache: warm
    out = io.StringIO()
    assert W.announce_compiling(Namespace(command="certify", rigorous=True), out) is False
    run = subprocess.run([sys.executable, "-m", "jamcert.cli", "certify", "--scene", "fig5"], env=_env(),
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0 and W.COMPILING_LINE not in run.stderr and not out.getvalue()


def test_warmup_refuses_zero_jobs(capsys):
    assert main(["warmup", "--jobs", "0"]) == 2
    assert "--jobs" in capsys.readouterr().err


@pytest.mark.slow
def test_notice_first_on_an_empty_cache_then_silent(tmp_path):
    """With an empty NUMBA_CACHE_DIR the notice is the first line, long before the verdict;
    the second run with the same folder loads everything and prints no notice."""
    cmd = [sys.executable, "-m", "jamcert.cli", "certify", "--scene", "fig5"]
    env = _env(NUMBA_CACHE_DIR=str(tmp_path))
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = proc.stderr.readline()
    t_line = time.perf_counter() - t0
    out, rest = proc.communicate(timeout=900)
    t_done = time.perf_counter() - t0
    assert first.rstrip("\n") == W.COMPILING_LINE, first + rest
    assert "verdict:   jammed" in out and W.COMPILING_LINE not in rest
    assert t_line < t_done / 3  # before the compilation, not after it
    again = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0 and W.COMPILING_LINE not in again.stderr
