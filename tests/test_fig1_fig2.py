"""benchmarks/fig1_fig2.py: the Fig. 1/2 sweep caches, reruns without regenerating, draws.

The order parameters it reports are checked against textbook values (a triangular
lattice has ψ6 = 1, FCC's twelve bonds Q6 = 0.5745, random bonds ≈ 1/√M) and its
quaternion rotation against scipy's.
"""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "fig1_fig2.py"


@pytest.fixture(scope="module")
def figs():
    spec = importlib.util.spec_from_file_location("fig1_fig2", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def swept(figs, tmp_path_factory):
    """Two α of 30 binary ellipses to p = 2·10⁴, seed 1, then drawn."""
    root = tmp_path_factory.mktemp("figs12")
    tasks = figs.make_tasks(seeds=(1,), n2=30, pressure=2e4, only="fig2",
                            ellipse_ratios=(1.0, 1.5))
    records = figs.sweep(tasks, root / "cache", log=lambda *a: None)
    paths = figs.draw(records, root / "docs", command="test")
    return figs, root, tasks, records, paths


def test_the_sweep_makes_the_rows_asked_for_with_contact_networks(swept):
    figs, root, tasks, records, _ = swept
    assert [r["key"] for r in records] == [figs.task_key(t) for t in tasks]
    assert all(r["contact_network"] and not r["cached"] for r in records)
    table = (root / "docs" / "figs12.md").read_text(encoding="utf-8")
    rows = [ln for ln in table.splitlines() if ln.startswith("| 2 |")]
    assert [ln.split("|")[2].strip() for ln in rows] == ["binary disks", "binary ellipses"]
    assert [float(ln.split("|")[3]) for ln in rows] == [1.0, 1.5]
    assert "2 packings" in table  # no α in (1, 1.1]: no slope line


def test_ellipses_jam_denser_and_with_more_contacts_than_disks(swept):
    """Fig. 2 / Fig. 14: φ_J(α = 1.5) ≈ 0.89 against ≈ 0.84 for disks (seed scatter at
    N = 30: ~0.01); Z̄ rises from the isostatic 4 towards 6 and stays below 6."""
    disks, ell = swept[3]
    assert 0.80 < disks["phi"] < 0.87 and ell["phi"] > disks["phi"] + 0.02
    assert 3.5 < disks["z_mean"] <= 4.5 < ell["z_mean"] < 6.0


def test_a_rerun_reads_the_cache_and_does_not_generate(swept, monkeypatch):
    figs, root, tasks, records, _ = swept
    import jamcert.md

    def refuse(*a, **k):
        raise AssertionError("generate_packing called on a cached task")

    monkeypatch.setattr(jamcert.md, "generate_packing", refuse)
    again = figs.sweep(tasks, root / "cache", log=lambda *a: None)
    assert all(r["cached"] for r in again)
    for a, b in zip(again, records, strict=True):
        assert a["phi"] == b["phi"] and a["z_mean"] == b["z_mean"]  # the same stored numbers
    # an interrupted write leaves no record: only finished runs are in the cache
    assert sorted(p.name for p in (root / "cache").iterdir()) == sorted(
        f"{figs.task_key(t)}{ext}" for t in tasks for ext in (".json", ".npz"))
    assert len(figs.cached_records(root / "cache")) == len(tasks)


def test_the_pngs_are_written_and_are_pngs(swept):
    paths = swept[4]
    png = [p for p in paths if p.suffix == ".png"]
    assert [p.name for p in png] == ["fig2.png"]
    data = png[0].read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_the_table_keeps_the_text_around_its_markers(figs, tmp_path):
    p = tmp_path / "t.md"
    p.write_text(f"intro\n\n{figs.TABLE_BEGIN}\nold\n{figs.TABLE_END}\n\nafter\n", encoding="utf-8")
    figs.write_table("new\n", p)
    assert p.read_text(encoding="utf-8") == (
        f"intro\n\n{figs.TABLE_BEGIN}\nnew\n{figs.TABLE_END}\n\nafter\n")


def test_bond_order_of_textbook_lattices(figs):
    tri = np.array([[np.cos(k * np.pi / 3), np.sin(k * np.pi / 3)] for k in range(6)])
    assert figs.bond_order(tri) == pytest.approx(1.0, abs=1e-12)
    fcc = np.array([v for v in np.ndindex(3, 3, 3) if sum(abs(np.array(v) - 1)) == 2]) - 1.0
    assert len(fcc) == 12
    assert figs.bond_order(fcc / np.linalg.norm(fcc, axis=1, keepdims=True)) == pytest.approx(
        0.57452, abs=1e-4)
    rng = np.random.default_rng(0)
    b = rng.normal(size=(4000, 3))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    assert figs.bond_order(b) < 3.0 / np.sqrt(4000)


def test_rotation_and_nematic_order_against_scipy(figs):
    rng = np.random.default_rng(1)
    q = rng.normal(size=(50, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    ref = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()  # scipy: scalar last
    assert np.abs(figs._rotation_matrices(q) - ref).max() < 1e-12
    axes = ref[:, :, 0]
    assert figs.nematic_order(axes) < 0.5
    assert figs.nematic_order(np.tile([0.0, 0.0, 1.0], (10, 1))) == pytest.approx(1.0)
    assert figs.nematic_order(np.tile([0.0, 1.0], (10, 1))) == pytest.approx(1.0)


def test_the_slope_is_a_least_squares_fit(figs):
    recs = [dict(fig="fig2", contact_network=True, ratio=a, phi=0.84 * (1 + 0.4 * (a - 1)))
            for a in (1.0, 1.05, 1.1, 1.5)]
    s = figs.slope_s_phi(recs, ratios=(1.0, 1.05, 1.1))
    assert s["s_phi"] == pytest.approx(0.4, rel=1e-9) and s["n_points"] == 2  # α = 1.5 unused


def test_the_record_is_json(swept):
    figs, root, tasks, _, _ = swept
    rec = json.loads((root / "cache" / (figs.task_key(tasks[1]) + ".json")).read_text())
    assert rec["n"] == 30 and rec["ratio"] == 1.5 and rec["n_rattlers"] == 0


def test_every_task_of_the_full_sweep_has_its_own_cache_files(figs, tmp_path):
    """α = 1.05 and 1.1 once shared a file (``Path.with_suffix`` cut at α's dot)."""
    tasks = figs.make_tasks()
    paths = [figs.cache_paths(t, tmp_path) for t in tasks]
    assert len({p for pair in paths for p in pair}) == 2 * len(tasks)
    assert len(tasks) == 3 * (len(figs.ELLIPSE_RATIOS) + 1 + 3 * (len(figs.ELLIPSOID_RATIOS) - 1))
