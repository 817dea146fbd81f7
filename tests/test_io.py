"""Native JSON/NPZ I/O: exact round trips, atomic writes, errors naming file and key."""

import json

import numpy as np
import pytest

from jamcert import InvalidPackingError, Packing
from jamcert.io import atomic_write, load_packing, save_packing


def _packing3d():
    rng = np.random.default_rng(3)
    q = rng.normal(size=(4, 4))
    q /= np.linalg.norm(q, axis=1)[:, None]
    return Packing(3, rng.normal(size=(4, 3)) * 5, rng.uniform(0.5, 2, (4, 3)), q,
                   box=np.diag([20.0, 21.0, 22.0]) + 0.5 * np.triu(np.ones((3, 3)), 1),
                   frozen=[False, True, False, False], contacts=[(0, 1), (2, 3, (1, 0, -1))])


@pytest.mark.parametrize("ext", [".json", ".npz"])
def test_round_trip_is_exact(tmp_path, ext):
    p = _packing3d()
    path = tmp_path / f"p{ext}"
    save_packing(p, path)
    q = load_packing(path)
    for name in ("centers", "semiaxes", "orientations", "box", "frozen"):
        np.testing.assert_array_equal(getattr(p, name), getattr(q, name))
    assert q.contacts == p.contacts


def test_json_keys_are_exactly_the_design_ones(tmp_path):
    save_packing(_packing3d(), tmp_path / "p.json")
    data = json.loads((tmp_path / "p.json").read_text())
    assert set(data) == {"format", "version", "dim", "box", "centers", "semiaxes",
                         "orientations", "frozen", "contacts"}
    assert data["format"] == "jamcert.packing" and data["version"] == 1


def test_design_example_loads(tmp_path):
    text = """{"format": "jamcert.packing", "version": 1, "dim": 2, "box": null,
      "centers": [[0.0, 0.0], [2.1, 0.3]], "semiaxes": [[2.0, 1.0], [2.0, 1.0]],
      "orientations": [0.0, 1.2], "frozen": [false, true], "contacts": [[0, 1]]}"""
    (tmp_path / "d.json").write_text(text)
    p = load_packing(tmp_path / "d.json")
    assert p.n == 2 and p.frozen.tolist() == [False, True] and p.contacts == ((0, 1, (0, 0)),)


@pytest.mark.parametrize("mutate, needle", [
    (lambda d: d.pop("centers"), "centers"),
    (lambda d: d.update(dim=4), "dim"),
    (lambda d: d.update(semiaxes=[[2.0, -1.0], [2.0, 1.0]]), "semiaxes"),
    (lambda d: d.update(contacts=[[0, 5]]), "contacts"),
    (lambda d: d.update(format="xyz"), "format"),
    (lambda d: d.update(version=7), "version"),
])
def test_bad_files_name_the_key(tmp_path, mutate, needle):
    data = {"format": "jamcert.packing", "version": 1, "dim": 2, "box": None,
            "centers": [[0.0, 0.0], [2.1, 0.3]], "semiaxes": [[2.0, 1.0], [2.0, 1.0]],
            "orientations": [0.0, 1.2]}
    mutate(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InvalidPackingError, match=needle) as exc:
        load_packing(path)
    assert str(path) in str(exc.value)


def test_invalid_json_names_line(tmp_path):
    path = tmp_path / "broken.json"
    path.write_text('{"dim": 2,\n "centers": [1, }')
    with pytest.raises(InvalidPackingError, match="line 2"):
        load_packing(path)


def test_missing_file():
    with pytest.raises(InvalidPackingError, match="no such file"):
        load_packing("/nonexistent/p.json")


def test_atomic_write_keeps_old_contents_on_failure(tmp_path):
    path = tmp_path / "keep.txt"
    path.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_write(path) as fh:
            fh.write("new, half written")
            raise RuntimeError("interrupted")
    assert path.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["keep.txt"]


# ──── readers that validate (issue 11) ────────────────────────────────────────

def _design_dict(**changes):
    data = {"format": "jamcert.packing", "version": 1, "dim": 2, "box": None,
            "centers": [[0.0, 0.0], [2.1, 0.3]], "semiaxes": [[2.0, 1.0], [2.0, 1.0]],
            "orientations": [0.0, 1.2]}
    data.update(changes)
    return data


def _npz(path, **arrays):
    base = dict(dim=np.array(2), centers=np.array([[0.0, 0.0], [2.1, 0.3]]),
                semiaxes=np.array([[2.0, 1.0], [2.0, 1.0]]), orientations=np.array([0.0, 1.2]))
    base.update(arrays)
    np.savez(path, **{k: v for k, v in base.items() if v is not None})
    return path


@pytest.mark.parametrize("changes, needle", [
    ({"centers": []}, "centers: no particles"),
    ({"centers": [[0.0, 0.0], [1.0]]}, "centers"),
    ({"centers": [[0.0, 0.0], [True, 1.0]]}, "centers"),
    ({"centers": [[0.0, 0.0], [2 ** 60, 1.0]]}, "centers"),
    ({"semiaxes": [[2.0, 1.0]]}, "semiaxes"),
    ({"orientations": None}, "orientations"),
    ({"dim": 2.5}, "dim"),
    ({"dim": True}, "dim"),
    ({"box": [[1.0, 0.0]]}, "box"),
    ({"box": [[float("inf"), 0.0], [0.0, 1.0]]}, "box"),
    ({"frozen": [0, 2]}, "frozen"),
    ({"frozen": [True]}, "frozen"),
    ({"contacts": "0 1"}, "contacts"),
    ({"metadata": [1, 2]}, "metadata"),
    ({"version": "1"}, "version"),
])
def test_json_fields_validated(tmp_path, changes, needle):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(_design_dict(**changes)))
    with pytest.raises(InvalidPackingError, match=needle) as exc:
        load_packing(path)
    assert str(path) in str(exc.value)


def test_missing_field_named_and_listed(tmp_path):
    data = _design_dict()
    del data["semiaxes"]
    (tmp_path / "m.json").write_text(json.dumps(data))
    with pytest.raises(InvalidPackingError, match="semiaxes: missing"):
        load_packing(tmp_path / "m.json")


def test_quaternion_far_from_unit_refused_close_normalised(tmp_path):
    q = np.array([[1.0, 0, 0, 0], [0.6, 0.8, 0, 0]])
    data = {"dim": 3, "centers": [[0, 0, 0], [5, 0, 0]], "semiaxes": [[1, 2, 3]] * 2}
    (tmp_path / "far.json").write_text(json.dumps({**data, "orientations": (q * [[1], [1.5]]).tolist()}))
    with pytest.raises(InvalidPackingError, match=r"orientations\[1\]: not a unit quaternion"):
        load_packing(tmp_path / "far.json")
    (tmp_path / "near.json").write_text(json.dumps({**data, "orientations": (q * (1 + 1e-7)).tolist()}))
    with pytest.warns(UserWarning, match="normalised"):
        p = load_packing(tmp_path / "near.json")
    np.testing.assert_allclose(np.linalg.norm(p.orientations, axis=1), 1.0, rtol=0, atol=1e-15)


def test_npz_integers_exact_float32_warned(tmp_path):
    from jamcert.errors import InputWarning

    p = load_packing(_npz(tmp_path / "i.npz", centers=np.array([[0, 0], [5, 1]]),
                          semiaxes=np.array([[2, 1], [2, 1]], dtype=np.int32)))
    assert p.centers.dtype == np.float64 and p.centers.tolist() == [[0.0, 0.0], [5.0, 1.0]]
    c32 = np.array([[0.1, 0.2], [2.1, 0.3]], dtype=np.float32)
    with pytest.warns(InputWarning, match=r"centers: float32.*unresolved below ~1e-07.*--snap"):
        p = load_packing(_npz(tmp_path / "f.npz", centers=c32))
    assert np.array_equal(p.centers, c32.astype(np.float64))  # exact, no second rounding


@pytest.mark.parametrize("arrays, needle", [
    ({"dim": None}, "dim: missing"),
    ({"centers": np.array([[0, 0], [1, 1]], dtype=np.longdouble)}, "centers"),
    ({"centers": np.array([[1 + 0j, 0], [1, 1]])}, "centers"),
    ({"centers": np.array([[2 ** 60, 0], [1, 1]], dtype=np.int64)}, "centers"),
    ({"orientations": np.array([0.0])}, "orientations"),
    ({"contacts_ij": np.array([[0, 1]])}, "contacts_image: missing"),
    ({"contacts_ij": np.array([[0.0, 1.0]]), "contacts_image": np.zeros((1, 2), int)}, "contacts_ij"),
    ({"format": np.array(3)}, "format"),
])
def test_npz_fields_validated(tmp_path, arrays, needle):
    if "longdouble" in repr(arrays) and np.finfo(np.longdouble).eps == np.finfo(np.float64).eps:
        pytest.skip("longdouble is float64 on this platform")
    path = _npz(tmp_path / "bad.npz", **arrays)
    with pytest.raises(InvalidPackingError, match=needle) as exc:
        load_packing(path)
    assert str(path) in str(exc.value)


def test_garbage_npz_one_message(tmp_path):
    (tmp_path / "g.npz").write_bytes(b"not a zip")
    with pytest.raises(InvalidPackingError, match="not a readable NPZ"):
        load_packing(tmp_path / "g.npz")


@pytest.mark.parametrize("ext", [".json", ".npz"])
def test_unknown_fields_kept_and_written_back(tmp_path, ext):
    from jamcert.errors import InputWarning
    from jamcert.io import read_packing

    src = tmp_path / f"src{ext}"
    if ext == ".json":
        src.write_text(json.dumps(_design_dict(colour=[1, 2], metadata={"made_by": "me", "p": 1e6})))
    else:
        _npz(src, colour=np.array([1, 2]), metadata=np.array(json.dumps({"made_by": "me", "p": 1e6})))
    with pytest.warns(InputWarning, match=r"unknown field\(s\) \['colour'\]"):
        pf = read_packing(src)
    assert pf.metadata == {"made_by": "me", "p": 1e6}
    assert np.asarray(pf.extra["colour"]).tolist() == [1, 2]
    for out_ext in (".json", ".npz"):
        out = tmp_path / f"out{out_ext}"
        save_packing(pf.packing, out, metadata=pf.metadata, extra=pf.extra)
        with pytest.warns(InputWarning, match="colour"):
            again = read_packing(out)
        assert again.metadata == pf.metadata and np.asarray(again.extra["colour"]).tolist() == [1, 2]
        np.testing.assert_array_equal(again.packing.centers, pf.packing.centers)


def test_metadata_alone_is_no_warning(tmp_path):
    import warnings

    path = tmp_path / "m.json"
    path.write_text(json.dumps(_design_dict(metadata={"reached_target": False})))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_packing(path)


def test_extra_cannot_overwrite_a_field(tmp_path):
    with pytest.raises(InvalidPackingError, match="centers"):
        save_packing(_packing3d(), tmp_path / "x.json", extra={"centers": [1]})


def test_periodic_centres_wrapped_contacts_follow(tmp_path):
    """Wrapped centres keep every listed contact's ζ (the PW function on the images, as
    tests/naive.py computes it)."""
    from jamcert.errors import InputWarning
    from jamcert.geometry.pw import pw_contact

    def zeta(p, i, j, n):
        P = p.shape_matrices_inv()
        return pw_contact(p.centers[i], P[i], p.centers[j] + np.array(n) @ p.box, P[j], -1.0)[0]

    p = _packing3d()
    shifts = np.array([[0, 0, 0], [2, -1, 0], [0, 0, 3], [-2, -2, -2]])
    moved = p.centers - p.centers @ np.linalg.inv(p.box) // 1 @ p.box + shifts @ p.box
    listed = [(0, 1, (0, 0, 0)), (2, 3, (1, 0, -1))]
    data = {**_design_dict(), "dim": 3, "box": p.box.tolist(), "centers": moved.tolist(),
            "semiaxes": p.semiaxes.tolist(), "orientations": p.orientations.tolist(),
            "contacts": [[i, j, list(n)] for i, j, n in listed]}
    (tmp_path / "w.json").write_text(json.dumps(data))
    with pytest.warns(InputWarning, match=r"centers: 3 particle\(s\) more than 1 cell"):
        q = load_packing(tmp_path / "w.json")
    frac = q.centers @ np.linalg.inv(q.box)
    assert ((frac >= 0) & (frac < 1)).all()
    unwrapped = Packing(3, moved, p.semiaxes, p.orientations, box=p.box)
    for (i, j, n0), (_, _, n1) in zip(listed, q.contacts, strict=True):
        assert zeta(q, i, j, n1) == pytest.approx(zeta(unwrapped, i, j, n0), rel=1e-9)
