"""The `jamcert` command: exit codes, output formats, one-line errors."""

import json
import subprocess
import sys

import pytest

from jamcert.cli import main
from jamcert.io import save_packing
from jamcert.scenes import scene


def test_certify_scene_summary(capsys):
    assert main(["certify", "--scene", "fig5"]) == 0
    out = capsys.readouterr().out
    assert "verdict:   jammed (order 2)" in out


def test_certify_file_json(tmp_path, capsys):
    path = tmp_path / "p.json"
    save_packing(scene("three_contacts_nonconcurrent"), path)
    out_file = tmp_path / "cert.json"
    assert main(["certify", str(path), "--json", "-o", str(out_file)]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["verdict"] == "not_jammed" and data["evidence"] == "witness"
    assert json.loads(out_file.read_text())["verdict"] == "not_jammed"


def test_scenes_lists_registry(capsys):
    assert main(["scenes"]) == 0
    out = capsys.readouterr().out
    assert "fig5" in out and "rectangular_lattice" in out


@pytest.mark.parametrize("args, needle", [
    (["certify", "/no/such/file.json"], "no such file"),
    (["certify", "--scene", "nope"], "unknown scene"),
    (["certify", "--scene", "fig5", "--contact-tol", "-1"], "contact-tol"),
    (["certify", "--scene", "fig5", "--rank-rtol", "2"], "rank-rtol"),
])
def test_invalid_input_exit_2_one_line(capsys, args, needle):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_bad_packing_file_names_field(tmp_path, capsys):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"dim": 2, "centers": [[0, 0], [1, "x"]], "semiaxes": [[1, 1], [1, 1]],
                                "orientations": [0, 0]}))
    assert main(["certify", str(path)]) == 2
    err = capsys.readouterr().err
    assert "centers" in err


def test_overlap_is_invalid_input(tmp_path, capsys):
    from jamcert import Packing

    p = Packing(2, [[0.0, 0.0], [1.0, 0.0]], [[1.0, 1.0], [1.0, 1.0]], [0.0, 0.0])
    path = tmp_path / "ov.json"
    save_packing(p, path)
    assert main(["certify", str(path)]) == 2
    err = capsys.readouterr().err
    assert "overlapping" in err and "(0, 1" in err


def test_console_script_runs():
    res = subprocess.run([sys.executable, "-m", "jamcert.cli", "certify", "--scene", "disk_among_three",
                          "--json"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["verdict"] == "jammed"


def test_plot_writes_png(tmp_path, capsys):
    out = tmp_path / "fig.png"
    assert main(["certify", "--scene", "fig5_flexible", "--plot", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_certify_snap_failure_writes_the_unsnapped_certificate(tmp_path, capsys, monkeypatch):
    """A snap that fails is not invalid input (issue 10 item 5): the packing is certified as
    given, the reason and checks.snap say why, and the exit code is a certificate's (0)."""
    import jamcert.snap
    from jamcert.errors import SnapError

    def failing(packing, **kw):
        raise SnapError("snap_to_contact: damped Newton did not converge (test)")

    monkeypatch.setattr(jamcert.snap, "snap_to_contact", failing)
    path = tmp_path / "p.json"
    save_packing(scene("fig5"), path)
    out_file = tmp_path / "cert.json"
    assert main(["certify", str(path), "--snap", "-o", str(out_file)]) == 0
    out = capsys.readouterr().out
    assert "snap:      failed: snap_to_contact: damped Newton" in out
    data = json.loads(out_file.read_text())
    assert data["verdict"] == "jammed" and data["order"] == 2
    assert data["checks"]["snap"] == {"ok": False, "error": "snap_to_contact: damped Newton did not "
                                      "converge (test)"}
    assert data["reason"].startswith("the snap failed (snap_to_contact: damped Newton")


def test_certify_trust_contacts_flag(tmp_path, capsys):
    """An explicit contact list that leaves out a touching pair: never `not_jammed` (the
    motion check moves the particles against every pair, listed or not), and the reason names
    the unlisted pair unless --trust-contacts says the list is meant as given."""
    p = scene("three_contacts_nonconcurrent")
    path = tmp_path / "short.json"
    save_packing(p.replace(contacts=list(p.contacts[:2])), path)
    assert main(["certify", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["verdict"] != "not_jammed" and data["checks"]["unlisted_touching"]
    assert "missing from the explicit contact list" in data["reason"]
    assert main(["certify", str(path), "--json", "--trust-contacts"]) == 0
    trusted = json.loads(capsys.readouterr().out)
    assert trusted["verdict"] != "not_jammed"
    assert "missing from the explicit contact list" not in trusted["reason"]
