"""`jamcert plot` through cli.main: the files it writes, and its exit status 2 on bad input."""

import json

import pytest

from jamcert import cli, scenes
from jamcert.io import write_packing


@pytest.fixture
def flexible(tmp_path):
    from jamcert.pipeline.certify import certify

    p = scenes.fig5_flexible()
    path = tmp_path / "p.json"
    write_packing(p, path)
    cert = tmp_path / "c.json"
    certify(p).save(cert)
    return path, cert


def test_plot_writes_picture_animation_and_basin(tmp_path, flexible, capsys):
    from PIL import Image

    path, cert = flexible
    out, gif = tmp_path / "a.png", tmp_path / "a.gif"
    rc = cli.main(["plot", str(path), "--certificate", str(cert), "-o", str(out), "--animate", str(gif),
                   "--frames", "5"])
    assert rc == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    assert Image.open(gif).n_frames == 5
    assert "a.png, " in capsys.readouterr().out
    svg = tmp_path / "b.svg"
    assert cli.main(["plot", "--scene", "fig5", "--basin", "--basin-axes", "y,theta", "--delta", "0.0035",
                     "-o", str(svg)]) == 0
    assert svg.read_text().lstrip().startswith("<?xml")
    lattice = tmp_path / "l.png"
    assert cli.main(["plot", "--scene", "rectangular_lattice", "--basin", "--particle", "14", "--extent",
                     "0.02", "-o", str(lattice)]) == 0


@pytest.mark.parametrize(("argv", "message"), [
    (["--scene", "fig5"], "nothing to write"),
    (["--scene", "fig5", "-o", "x.jpgg"], "--output"),
    (["--scene", "fig5", "--animate", "x.gif"], "--animate: needs --certificate"),
    (["--scene", "rectangular_lattice", "--basin", "-o", "x.png"], "--basin"),
    (["--scene", "fig5", "--basin", "--particle", "9", "-o", "x.png"], "particle"),
    (["--scene", "fig5", "--basin-axes", "x,q", "-o", "x.png"], "--basin-axes"),
    (["--scene", "fig5", "--axis", "x", "-o", "x.png"], "--axis"),
    (["--scene", "fig5", "--frames", "1", "-o", "x.png"], "--frames"),
])
def test_plot_refusals(tmp_path, monkeypatch, capsys, argv, message):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["plot", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert list(tmp_path.iterdir()) == []


def test_plot_certificate_of_another_packing(tmp_path, flexible, capsys):
    path, cert = flexible
    other = tmp_path / "big.json"
    write_packing(scenes.disk_among_three(), other)
    data = json.loads(cert.read_text())
    data["contacts"][0][1] = 9
    cert.write_text(json.dumps(data))
    assert cli.main(["plot", str(other), "--certificate", str(cert), "-o", str(tmp_path / "x.png")]) == 2
    assert "certificate" in capsys.readouterr().err
    assert cli.main(["plot", str(path), "--certificate", str(path), "-o", str(tmp_path / "x.png")]) == 2
    assert "jamcert.certificate" in capsys.readouterr().err
    # a jammed packing's certificate has no motion to animate
    from jamcert.pipeline.certify import certify

    jam = tmp_path / "j.json"
    certify(scenes.fig5()).save(jam)
    write_packing(scenes.fig5(), tmp_path / "f5.json")
    assert cli.main(["plot", str(tmp_path / "f5.json"), "--certificate", str(jam), "-o",
                     str(tmp_path / "x.png"), "--animate", str(tmp_path / "x.gif")]) == 2
    assert "no unjamming motion" in capsys.readouterr().err
    assert not (tmp_path / "x.gif").exists() and not (tmp_path / "x.png").exists()


def test_plot_reads_other_formats(tmp_path, capsys):
    from PIL import Image

    data = tmp_path / "p.data"  # LAMMPS data, atom_style ellipsoid (docs/formats.md)
    write_packing(scenes.fig5().replace(contacts=None), data)
    out = tmp_path / "p.png"
    assert cli.main(["plot", str(data), "--dim", "2", "-o", str(out)]) == 0
    assert Image.open(out).size[0] > 100
    sphere = tmp_path / "s.json"
    write_packing(scenes.sphere_among_four(), sphere)
    assert cli.main(["plot", str(sphere), "--axis", "x", "--basin", "-o", str(tmp_path / "s.pdf")]) == 0
    assert (tmp_path / "s.pdf").read_bytes()[:4] == b"%PDF"


def test_certify_plot_draws_a_3d_packing(tmp_path):
    out = tmp_path / "s.png"
    assert cli.main(["certify", "--scene", "sphere_among_four", "--plot", str(out)]) == 0
    assert out.stat().st_size > 0
