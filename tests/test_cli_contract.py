"""The command-line contract (issue 11): every path works or prints one line, with the
documented exit status (jamcert.cli's docstring, README "Command line"); never a traceback.

The option sweep reads the options from the parser that prints ``--help``, so an option
added later is swept too (a sample value is needed for one that takes a value).  The CLI
runs in-process (``cli.main(argv)``); a few subprocess runs cover the broken pipe.
"""

import argparse
import itertools
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from jamcert import cli
from jamcert.io import save_packing
from jamcert.scenes import SCENES, scene

ROOT = Path(__file__).resolve().parents[1]


def run(argv, capsys, progress=False):
    """(exit status, stdout, stderr) of ``jamcert argv``, asserting the one-line contract
    (``progress``: stderr may hold progress lines too)."""
    rc = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err + out, (argv, err)
    assert rc in (0, 1, 2, 130, 141), (argv, rc)
    for line in [] if progress else err.splitlines():
        assert line.startswith("jamcert"), (argv, err)  # warnings and errors: one line each
    assert rc != 1, (argv, err)  # no input may cause an internal failure
    if rc == 2:
        assert len(err.strip().splitlines()) >= 1 and "error" in err.strip().splitlines()[-1]
    return rc, out, err


def subcommands():
    ap = cli.build_parser()
    action = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def options(name):
    """The optional arguments of a subcommand (as ``--help`` lists them), without help/debug."""
    return [a for a in subcommands()[name]._actions
            if a.option_strings and a.dest not in ("help", "debug") and a.dest != "scene"]


# sample values of the options that take one (by dest), and the status each gives alone
def certify_value(action, tmp):
    return {
        "output": [tmp / "cert.json"], "contact_tol": [1e-9], "gap_tol": [1e-12],
        "rank_rtol": [1e-9], "solver": ["highs"], "method": ["sparse"],
        "snapped_output": [tmp / "snapped.json"],
        "plot": [tmp / "fig.png"], "format_in": ["json"], "frame": [0], "dim": [2],
        "jobs": [2], "frames": ["all"], "results": [tmp / "rows.jsonl"], "scheduler": ["tcp://127.0.0.1:1"],
    }.get(action.dest, [])


def certify_expected(dests, packing):
    """The documented status of ``certify`` with these options (independent of the run)."""
    if {"format_in", "frame", "dim", "jobs", "frames", "results", "scheduler"} & set(dests):
        return {2}  # how a FILE is read, or a batch of FILEs: refused with --scene
    if "snapped_output" in dests and "snap" not in dests:
        return {2}  # --snapped-output needs --snap
    if "snap" in dests:
        return {0, 2}  # a packing with no jamming point near it cannot be snapped: one line, 2
    return {0}


def _argv(dests, tmp):
    acts = {a.dest: a for a in options("certify")}
    argv = []
    for d in dests:
        argv += [acts[d].option_strings[-1], *certify_value(acts[d], tmp)]
    return argv


def test_sweep_knows_every_certify_option():
    for a in options("certify"):
        takes_value = a.nargs != 0
        assert not takes_value or certify_value(a, Path("/tmp")), f"no sample value for {a.dest}"


@pytest.mark.parametrize("name", list(SCENES))
def test_certify_each_option_alone(name, tmp_path, capsys):
    p = scene(name)
    for a in options("certify"):
        if a.dest in ("rigorous", "plot", "snap") and name not in ("fig5", "sphere_among_four"):
            continue  # the slow ones on two scenes (one 2D, one 3D)
        rc, out, err = run(["certify", "--scene", name, *_argv([a.dest], tmp_path)], capsys)
        assert rc in certify_expected({a.dest}, p), (name, a.dest, rc, err)
        if rc == 0 and a.dest == "json":
            assert json.loads(out)["verdict"] == SCENES[name].verdict


@pytest.mark.parametrize("name", ["fig5", "rattler_in_cage", "sphere_among_four"])
def test_certify_options_in_pairs(name, tmp_path, capsys):
    p = scene(name)
    dests = [a.dest for a in options("certify")]
    slow = {"rigorous", "plot", "snap"}
    for pair in itertools.combinations(dests, 2):
        if name != "fig5" and slow & set(pair):
            continue
        rc, out, err = run(["certify", "--scene", name, *_argv(pair, tmp_path)], capsys)
        assert rc in certify_expected(set(pair), p), (name, pair, rc, err)
        if rc == 0 and "json" in pair:
            cert = json.loads(out)
            assert cert["verdict"] == SCENES[name].verdict or "keep_rattlers" in pair or "snap" in pair
        if rc == 0 and "output" in pair:
            assert json.loads((tmp_path / "cert.json").read_text())["format"] == "jamcert.certificate"


GEN_VALUES = {"dim": ["3"], "ratio": ["1.5"], "beta": ["0.5"], "mixture": ["binary"],
              "pressure": ["5"], "density": ["0.3"], "seed": ["1"], "max_collisions": ["100000"],
              "max_time": ["60"]}


def test_generate_each_option_alone(tmp_path, capsys):
    """`generate` on 4 disks to reduced pressure 5 (reached in a few collisions)."""
    base = ["generate", "4", "--pressure", "5", "--seed", "3", "-o", tmp_path / "g.json"]
    for a in options("generate"):
        if a.dest in ("output", "pressure", "seed"):
            continue  # in the base command
        if a.dest in ("checkpoint", "forces"):
            ext = "npz" if a.dest == "checkpoint" else "json"
            extra = [a.option_strings[-1], tmp_path / f"{a.dest}.{ext}"]
        elif a.nargs == 0:
            extra = [a.option_strings[-1]]
        elif a.choices:
            extra = [a.option_strings[-1], str(list(a.choices)[-1])]
        else:
            assert a.dest in GEN_VALUES, f"no sample value for generate {a.option_strings[-1]}"
            extra = [a.option_strings[-1], *GEN_VALUES[a.dest]]
        rc, out, err = run(base + extra, capsys, progress=True)
        needs_checkpoint = a.dest in ("resume", "force_resume")
        assert rc == (2 if needs_checkpoint else 0), (extra, rc, err)


def test_scenes_and_help(capsys):
    rc, out, _ = run(["scenes"], capsys)
    assert rc == 0 and set(SCENES) <= {line.split()[0] for line in out.splitlines()}
    for name in ["", *subcommands()]:
        rc, out, _ = run([name, "--help"] if name else ["--help"], capsys)
        assert rc == 0 and "usage: jamcert" in out


def test_version(capsys):
    import jamcert

    rc, out, _ = run(["--version"], capsys)
    assert rc == 0 and out.strip() == f"jamcert {jamcert.__version__}"


@pytest.mark.parametrize("argv, needle", [
    ([], "required"),
    (["nope"], "invalid choice"),
    (["certify"], "required"),
    (["certify", "--scene", "fig5", "--solver", "cplex"], "--solver"),
    (["certify", "--scene", "fig5", "--contact-tol", "abc"], "--contact-tol"),
    (["certify", "--scene", "fig5", "--contact-tol", "inf"], "--contact-tol"),
    (["certify", "--scene", "fig5", "--gap-tol", "-1"], "--gap-tol"),
    (["certify", "--scene", "fig5", "--gap-tol", "nan"], "--gap-tol"),
    (["certify", "--scene", "fig5", "--rank-rtol", "1"], "--rank-rtol"),
    (["certify", "--scene", "fig5", "-o", "/no/such/dir/c.json"], "--output"),
    (["certify", "--scene", "fig5", "-o", "cert.txt"], "--output"),
    (["certify", "--scene", "fig5", "--snap", "--snapped-output", "s.pdb"], "--snapped-output"),
    (["certify", "--scene", "fig5", "--plot", "fig.bmpx"], "--plot"),
    (["certify", "--scene", "fig5", "--bogus"], "--bogus"),
    (["certify", "--scene", "nope"], "nope"),
])
def test_bad_arguments_one_line_exit_2(argv, needle, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, out, err = run(argv, capsys)
    assert rc == 2 and len(err.strip().splitlines()) == 1 and needle in err, err
    assert not list(tmp_path.iterdir())  # refused before any work


def test_readonly_output_folder(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if os.access(ro, os.W_OK):
            pytest.skip("running as a user who may write anywhere")
        rc, _, err = run(["certify", "--scene", "fig5", "-o", ro / "c.json"], capsys)
        assert rc == 2 and "not writable" in err
    finally:
        ro.chmod(0o700)


# ──── malformed files: exit 2, one line naming the field ──────────────────────

GOOD = {"format": "jamcert.packing", "version": 1, "dim": 2, "box": None,
        "centers": [[0.0, 0.0], [2.1, 0.3]], "semiaxes": [[2.0, 1.0], [2.0, 1.0]],
        "orientations": [0.0, 1.2]}

MALFORMED_JSON = {
    "empty_packing": ({**GOOD, "centers": [], "semiaxes": [], "orientations": []}, "centers"),
    "no_centers": ({k: v for k, v in GOOD.items() if k != "centers"}, "centers"),
    "no_dim": ({k: v for k, v in GOOD.items() if k != "dim"}, "dim"),
    "ragged": ({**GOOD, "centers": [[0.0], [2.1, 0.3]]}, "centers"),
    "string_value": ({**GOOD, "semiaxes": [[2.0, "a"], [2.0, 1.0]]}, "semiaxes"),
    "bool_value": ({**GOOD, "orientations": [0.0, True]}, "orientations"),
    "negative_axis": ({**GOOD, "semiaxes": [[2.0, -1.0], [2.0, 1.0]]}, "semiaxes"),
    "nan": ({**GOOD, "centers": [[0.0, 0.0], [float("nan"), 0.3]]}, "centers"),
    "box_shape": ({**GOOD, "box": [1.0, 2.0]}, "box"),
    "box_singular": ({**GOOD, "box": [[1.0, 0.0], [2.0, 0.0]]}, "box"),
    "frozen_shape": ({**GOOD, "frozen": [True]}, "frozen"),
    "contact_index": ({**GOOD, "contacts": [[0, 7]]}, "contacts"),
    "contact_form": ({**GOOD, "contacts": [[0]]}, "contacts"),
    "contact_not_list": ({**GOOD, "contacts": 5}, "contacts"),
    "wrong_format": ({**GOOD, "format": "xyz"}, "format"),
    "wrong_version": ({**GOOD, "version": 9}, "version"),
    "top_level_list": ([1, 2], "top level"),
    "dim_4": ({**GOOD, "dim": 4}, "dim"),
    "quaternion": ({**GOOD, "dim": 3, "centers": [[0, 0, 0], [9, 0, 0]], "semiaxes": [[1, 1, 2]] * 2,
                    "orientations": [[1, 0, 0, 0], [3, 0, 0, 0]]}, "orientations"),
    "overlap": ({**GOOD, "centers": [[0.0, 0.0], [1.0, 0.0]]}, "ζ"),
}


@pytest.mark.parametrize("name", list(MALFORMED_JSON))
def test_malformed_json_exit_2_names_field(name, tmp_path, capsys):
    data, needle = MALFORMED_JSON[name]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    for extra in ([], ["--snap"], ["--json"]):
        rc, out, err = run(["certify", path, *extra], capsys)
        # the snap refuses a packing without a contact list before it looks for overlaps
        named = needle in err or (name == "overlap" and extra == ["--snap"] and "contact list" in err)
        assert rc == 2 and named and out == "", (name, extra, err)
        assert len(err.strip().splitlines()) == 1


def test_overlap_message_names_pairs_and_zeta(tmp_path, capsys):
    save_packing(scene("fig5").replace(centers=scene("fig5").centers * 0.9), tmp_path / "o.json")
    rc, _, err = run(["certify", tmp_path / "o.json"], capsys)
    assert rc == 2 and re.search(r"\(\d+, \d+, image \[0, 0\]\): ζ = -\d", err), err


@pytest.mark.parametrize("content", [b"", b"\x00\xff\xfe", b"{", b"PK\x03\x04broken"])
@pytest.mark.parametrize("ext", [".json", ".npz", ".dat"])
def test_unreadable_files_exit_2(content, ext, tmp_path, capsys):
    path = tmp_path / f"x{ext}"
    path.write_bytes(content)
    rc, _, err = run(["certify", path], capsys)
    assert rc == 2 and str(path) in err


def test_missing_file_and_directory(tmp_path, capsys):
    assert run(["certify", tmp_path / "none.json"], capsys)[0] == 2
    rc, _, err = run(["certify", tmp_path], capsys)
    assert rc == 2 and "directory" in err


def test_input_warnings_one_line_and_analysis_runs(tmp_path, capsys):
    path = tmp_path / "w.npz"
    p = scene("fig5")
    np.savez(path, dim=np.array(2), centers=p.centers.astype(np.float32), semiaxes=p.semiaxes,
             orientations=p.orientations, frozen=p.frozen, colour=np.arange(4))
    rc, out, err = run(["certify", path, "--contact-tol", "1e-5"], capsys)
    assert rc == 0 and "verdict:" in out
    assert re.search(r"jamcert: warning: .*centers: float32.*--snap", err)
    assert re.search(r"jamcert: warning: .*unknown field\(s\) \['colour'\]", err)


# ──── the rows of the table that belong to certify ────────────────────

@pytest.mark.parametrize("solver", ["highs", "osqp"])
def test_lp_only_solver_on_an_sdp_scene(solver, capsys):
    rc, out, _ = run(["certify", "--scene", "rectangular_lattice", "--solver", solver, "--json"], capsys)
    cert = json.loads(out)
    assert rc == 0 and cert["verdict"] == SCENES["rectangular_lattice"].verdict
    route = cert["checks"]["route"]
    assert route["sdp"] == "clarabel" and route["second_order"] == "pre-stress SDP, clarabel"
    # LP (13) ran on the backend asked for, or on the next one after a logged fallback
    lp13 = [f for f in route["fallbacks"] if f["stage"] == "lp13"]
    assert route["lp"] == (lp13[-1]["then"] if lp13 else solver)
    assert not lp13 or lp13[0]["tried"] == solver


def test_keep_rattlers_on_a_packing_with_rattlers(capsys):
    rc, out, _ = run(["certify", "--scene", "rattler_in_cage", "--keep-rattlers", "--json"], capsys)
    cert = json.loads(out)
    assert rc == 0 and cert["verdict"] == "not_jammed" and cert["evidence"] == "witness"
    assert cert["rattlers"] == []


@pytest.mark.parametrize("radius", [0.5, 0.3])  # touching its own images, or not
def test_one_particle_periodic(radius, tmp_path, capsys):
    """Its only motion is a global translation: trivial (docs/architecture.md), so jammed."""
    data = {**GOOD, "centers": [[0.5, 0.5]], "semiaxes": [[radius, radius]], "orientations": [0.0],
            "box": [[1.0, 0.0], [0.0, 1.0]]}
    (tmp_path / "one.json").write_text(json.dumps(data))
    for extra in ([], ["--keep-rattlers"]):
        rc, out, _ = run(["certify", tmp_path / "one.json", "--json", *extra], capsys)
        cert = json.loads(out)
        assert rc == 0 and (cert["verdict"], cert["order"], cert["n_dof"]) == ("jammed", 1, 0)


def _numbers(text):
    return re.findall(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?(?![\w.(])", text)


def _json_numbers(obj, out):
    if isinstance(obj, dict):
        for v in obj.values():
            _json_numbers(v, out)
    elif isinstance(obj, list):
        out.append(float(len(obj)))
        for v in obj:
            _json_numbers(v, out)
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        out.append(float(obj))
    return out


def _printed_as(value, text):
    """Whether ``value`` printed with the digits of ``text`` reads ``text`` — as significant
    digits (``.3g``) or as fixed decimals (``.3f``: "0.010" is 0.00952 to three decimals)."""
    x = float(text)
    digits = len(re.sub(r"e.*|[-+.]", "", text).lstrip("0")) or 1
    if math.isclose(float(f"{value:.{digits}g}"), x, rel_tol=1e-12, abs_tol=1e-300):
        return True
    decimals = len(text.split(".")[1]) if "." in text and "e" not in text.lower() else None
    return decimals is not None and f"{value:.{decimals}f}" == text.lstrip("+")


def assert_report_in_json(text, cert):
    """Every number of every report line (the reason is prose) is a number of the JSON."""
    values = _json_numbers(cert, [])
    values.append(sum(v for v in cert["timings"].values() if isinstance(v, (int, float))))
    if cert["self_stress"]:
        values += [min(cert["self_stress"]), max(cert["self_stress"]), 1.0]  # min, max, mean 1
    for line in text.splitlines():
        if line.startswith("reason:"):
            continue
        for num in _numbers(line):
            assert any(_printed_as(v, num) for v in values), (line, num)


@pytest.mark.parametrize("name", ["fig5", "fig5_flexible", "rectangular_lattice", "rattler_in_cage",
                                  "ellipsoid_among_six"])
def test_report_numbers_are_in_the_json(name, tmp_path, capsys):
    rc, text, _ = run(["certify", "--scene", name, "-o", tmp_path / "c.json"], capsys)
    assert rc == 0
    assert_report_in_json(text, json.loads((tmp_path / "c.json").read_text()))


def test_snap_report_truthful(tmp_path, capsys):
    """A packing with open contacts: the snap's route, its contact changes and the largest
    move are printed, each number the one in checks.snap."""
    p = scene("fig5")
    mobile = ~p.frozen
    open_ = p.replace(semiaxes=np.where(mobile[:, None], p.semiaxes * (1 - 1e-6), p.semiaxes))
    save_packing(open_, tmp_path / "open.json")
    rc, text, _ = run(["certify", tmp_path / "open.json", "--snap", "-o", tmp_path / "c.json",
                       "--snapped-output", tmp_path / "s.json"], capsys)
    cert = json.loads((tmp_path / "c.json").read_text())
    snap = cert["checks"]["snap"]
    assert rc == 0 and snap["scale"] > 1
    lines = text.splitlines()
    route = "SQP" if snap["method"] == "sqp" else "Newton"
    assert lines[0].startswith(f"snapped:   by {route}")
    assert f"{len(snap['added'])} added, {len(snap['dropped'])} dropped" in lines[1]
    assert lines[2].startswith("snap move: max")
    assert_report_in_json("\n".join(lines), cert)
    meta = json.loads((tmp_path / "s.json").read_text())["metadata"]
    assert meta["snap"]["scale"] == snap["scale"]


def test_snap_report_names_the_sqp_route():
    snap = {"method": "sqp", "newton_error": "singular KKT", "sqp_iterations": 7, "iterations": 3,
            "zeta_before": 1e-3, "zeta_after": 1e-16, "added": [[0, 1, [0, 0]]], "dropped": [],
            "scale": 1.01, "max_translation": 0.02, "max_rotation": 0.003}
    lines = cli.snap_report(snap)
    assert "SQP (tried before: singular KKT): 7 SQP steps, then 3 Newton steps" in lines[0]
    assert "1 added, 0 dropped" in lines[1] and "0.02" in lines[2] and "0.003" in lines[2]


# ──── subprocess: the console entry, the pipe, --debug ────────────────────────

def _env():
    return {**os.environ, "PYTHONPATH": str(ROOT / "src")}


def test_broken_pipe_is_quiet():
    r, w = os.pipe()
    os.close(r)  # the reader is gone before anything is written
    proc = subprocess.run([sys.executable, "-m", "jamcert.cli", "scenes"], stdout=w,
                          stderr=subprocess.PIPE, text=True, env=_env(), timeout=300)
    os.close(w)
    assert proc.returncode == 141 and proc.stderr == "", proc.stderr


def test_pipe_to_head_is_quiet():
    proc = subprocess.run(f"{sys.executable} -m jamcert.cli certify --scene fig5 --json | head -1",
                          shell=True, capture_output=True, text=True, env=_env(), timeout=300)
    assert proc.stdout.strip() == "{" and "Traceback" not in proc.stderr and proc.stderr == ""


def test_debug_shows_the_traceback_of_an_internal_failure(tmp_path):
    """An internal failure (here: a certify that raises) exits 1 with one line; --debug
    adds the traceback."""
    code = ("import sys, jamcert.pipeline.certify as c\n"
            "def boom(*a, **k): raise RuntimeError('boom')\n"
            "c.certify = boom\n"
            "from jamcert.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    for debug in ([], ["--debug"]):
        proc = subprocess.run([sys.executable, "-c", code, *debug, "certify", "--scene", "fig5",
                               "-o", tmp_path / "c.json"], capture_output=True, text=True,
                              env=_env(), timeout=300)
        assert proc.returncode == 1
        assert ("Traceback" in proc.stderr) == bool(debug)
        assert proc.stderr.strip().splitlines()[-1].startswith("jamcert: internal error: RuntimeError: boom")
        assert not (tmp_path / "c.json").exists()


# ──── the README lists every subcommand and option of --help ─────────────────

def test_readme_lists_every_subcommand_and_option():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("### Command line"):]
    section = section[:section.index("\n## ")]
    for name, parser in subcommands().items():
        assert f"jamcert {name}" in section, name
        for a in parser._actions:
            if a.option_strings and a.dest != "help":
                assert any(o in section for o in a.option_strings), (name, a.option_strings)
    for code in ("0", "1", "2", "130", "141"):
        assert re.search(rf"\|\s*{code}\s*\|", section), code
    assert "--version" in section
