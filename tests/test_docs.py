"""The user guide's examples run and say what the guide says (docs/guide.md)."""

import contextlib
import io
import re
import subprocess
import sys
from pathlib import Path

from jamcert.cli import main

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "guide.md"


def _blocks(lang):
    return re.findall(rf"```{lang}\n(.*?)```", GUIDE.read_text(encoding="utf-8"), re.S)


def test_the_first_python_example_runs_and_prints_its_comments(tmp_path):
    code = _blocks("python")[0]
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600, check=True).stdout.split("\n")
    verdict, order, evidence, max_eig = out[0].split()
    assert (verdict, order, evidence) == ("jammed", "2", "rigorous")
    assert float(max_eig) < 0
    assert out[1] == "jammed"  # the disk among three, built by hand
    assert (tmp_path / "fig5.cert.json").exists()


def test_the_first_certificate_shown_is_what_the_command_prints():
    shown = _blocks("text")[0].splitlines()
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["certify", "--scene", "fig5", "--rigorous"]) == 0
    printed = buf.getvalue().splitlines()
    # every line but the timing, and the proof line up to its k
    for line in shown:
        if line.startswith("time:"):
            continue
        if line.startswith("proof:"):
            assert any(p.startswith("proof:     rump") and p.endswith(">= 3.52") for p in printed)
            continue
        assert line in printed, line
