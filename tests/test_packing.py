"""Tests of ``jamcert.packing``: validation at the boundary, shape classes, DOF model."""

import re
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from jamcert.errors import InvalidPackingError
from jamcert.packing import (
    QUATERNION_NORM_TOL,
    SHAPE_RTOL,
    Packing,
    Shape,
    classify_shapes,
    dof_model,
    matrix_to_quaternion,
    quaternion_to_matrix,
    symmetry_axis_index,
)

Q_ID = [1.0, 0.0, 0.0, 0.0]


def p2(**kw):
    """A valid 3-ellipse packing; keywords override fields."""
    base = dict(
        dim=2,
        centers=[[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]],
        semiaxes=[[1.0, 0.5], [1.0, 0.5], [1.0, 1.0]],
        orientations=[0.0, 0.3, 0.0],
    )
    base.update(kw)
    return Packing(**base)


def p3(**kw):
    base = dict(
        dim=3,
        centers=[[0.0, 0.0, 0.0], [3.0, 0.0, 0.0]],
        semiaxes=[[1.0, 0.5, 0.3], [1.0, 1.0, 1.0]],
        orientations=[Q_ID, Q_ID],
    )
    base.update(kw)
    return Packing(**base)


def raises_naming(*fragments):
    """pytest.raises(InvalidPackingError) whose message holds every fragment literally."""
    return pytest.raises(InvalidPackingError, match=".*".join(re.escape(f) for f in fragments))


# ------------------------------------------------------------------- valid inputs
def test_valid_packings_are_frozen_and_read_only():
    p = p2()
    assert p.n == 3 and p.dim == 2 and not p.periodic
    assert p.frozen.dtype == bool and not p.frozen.any()
    for arr in (p.centers, p.semiaxes, p.orientations, p.frozen, p.shapes):
        with pytest.raises(ValueError):
            arr[0] = 1
    with pytest.raises(AttributeError):
        p.dim = 3
    q = p3(box=np.eye(3) * 10)
    assert q.periodic and not q.box.flags.writeable


def test_input_arrays_are_copied():
    c = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    p = p2(centers=c)
    c[0, 0] = 99.0
    assert p.centers[0, 0] == 0.0


# -------------------------------------------------------------------- bad inputs
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize(
    "field,value_at",
    [
        ("centers", lambda v: [[0.0, 0.0], [3.0, v], [0.0, 3.0]]),
        ("semiaxes", lambda v: [[1.0, 0.5], [1.0, 0.5], [v, 1.0]]),
        ("orientations", lambda v: [0.0, v, 0.0]),
        ("box", lambda v: [[10.0, 0.0], [0.0, v]]),
    ],
)
def test_non_finite_numbers_named(field, value_at, bad):
    idx = {"centers": "[1, 1]", "semiaxes": "[2, 0]", "orientations": "[1]", "box": "[1, 1]"}
    with raises_naming(field + idx[field], "non-finite", repr(float(bad))):
        p2(**{field: value_at(bad)})


def test_non_finite_quaternion_named():
    with raises_naming("orientations[1, 2]", "non-finite", "nan"):
        p3(orientations=[Q_ID, [1.0, 0.0, np.nan, 0.0]])


@pytest.mark.parametrize("value", [0.0, -1.0, -1e-300])
def test_non_positive_semiaxes_named(value):
    with raises_naming("semiaxes[1, 0]", "positive", repr(value)):
        p2(semiaxes=[[1.0, 0.5], [value, 0.5], [1.0, 1.0]])
    with raises_naming("semiaxes[0, 2]", "positive", repr(value)):
        p3(semiaxes=[[1.0, 0.5, value], [1.0, 1.0, 1.0]])


def test_zero_quaternion_named():
    with raises_naming("orientations[1]", "zero quaternion", "[0.0, 0.0, 0.0, 0.0]"):
        p3(orientations=[Q_ID, [0.0, 0.0, 0.0, 0.0]])


def test_non_unit_quaternion_normalised_with_warning():
    q = np.array([2.0, 0.0, 2.0, 0.0])
    with pytest.warns(UserWarning, match=r"orientations.*non-unit.*index 1.*norm 2\.82843"):
        p = p3(orientations=[Q_ID, q])
    np.testing.assert_allclose(p.orientations[1], q / np.linalg.norm(q), rtol=0, atol=1e-16)
    np.testing.assert_allclose(np.linalg.norm(p.orientations, axis=1), 1.0, atol=1e-16)


def test_nearly_unit_quaternion_is_silent():
    q = np.array([1.0 + 0.5 * QUATERNION_NORM_TOL, 0.0, 0.0, 0.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        p3(orientations=[Q_ID, q])


@pytest.mark.parametrize(
    "kw,fragments",
    [
        (dict(dim=4), ("dim", "2 or 3", "4")),
        (dict(dim=2.0), ("dim", "2 or 3")),
        (dict(centers=[[0.0, 0.0, 0.0]] * 3), ("centers", "(N, 2)", "(3, 3)")),
        (dict(centers=[0.0, 1.0, 2.0]), ("centers", "2-D", "(3,)")),
        (dict(centers=[["a", 0.0]] * 3), ("centers", "not a numeric array")),
        (dict(semiaxes=[[1.0, 0.5]] * 2), ("semiaxes", "(3, 2)", "(2, 2)")),
        (dict(orientations=[0.0, 0.0]), ("orientations", "(3,)", "(2,)")),
        (dict(orientations=[[0.0]] * 3), ("orientations", "1-D", "(3, 1)")),
        (dict(box=np.eye(3)), ("box", "(2, 2)", "(3, 3)")),
        (dict(frozen=[True, False]), ("frozen", "(3,)", "(2,)")),
        (dict(frozen=[0, 1, 2]), ("frozen", "booleans")),
    ],
)
def test_wrong_shapes_named(kw, fragments):
    with raises_naming(*fragments):
        p2(**kw)


def test_wrong_quaternion_shape_named():
    with raises_naming("orientations", "(2, 4)", "(2, 3)"):
        p3(orientations=[[1.0, 0.0, 0.0]] * 2)
    with raises_naming("orientations", "2-D"):
        p3(orientations=[0.0, 0.0])


@pytest.mark.parametrize(
    "box",
    [
        [[1.0, 0.0], [2.0, 0.0]],  # parallel rows
        [[0.0, 0.0], [0.0, 1.0]],  # zero row
        [[1.0, 1.0], [1.0, 1.0 + 1e-14]],  # numerically singular
    ],
)
def test_singular_boxes_named(box):
    with raises_naming("box", "singular"):
        p2(box=box)


def test_singular_box_3d_named():
    with raises_naming("box", "singular"):
        p3(box=[[1.0, 0, 0], [0, 1.0, 0], [1.0, 1.0, 0]])


def test_sheared_box_is_accepted():
    p = p2(box=[[10.0, 0.0], [7.0, 0.5]])
    assert p.periodic


@pytest.mark.parametrize(
    "contacts,fragments",
    [
        ([[0, 1], [1, 3]], ("contacts[1]", "missing particle", "N = 3", "[1, 3]")),
        ([[-1, 1]], ("contacts[0]", "missing particle", "[-1, 1]")),
        ([[0, 1, 2, 3]], ("contacts[0]", "[i, j] or [i, j, image]")),
        ([5], ("contacts[0]", "[i, j] or [i, j, image]")),
        ([[0.0, 1]], ("contacts[0]", "integers", "[0.0, 1]")),
        ([[True, 1]], ("contacts[0]", "integers")),
        ([[1, 1]], ("contacts[0]", "cannot touch itself")),
    ],
)
def test_bad_contacts_named(contacts, fragments):
    with raises_naming(*fragments):
        p2(contacts=contacts)


@pytest.mark.parametrize(
    "image,fragments",
    [
        ([1], ("contacts[0]", "image must be 2 integers")),
        ([0.5, 0], ("contacts[0]", "image must be 2 integers")),
        ([0, 0, 0], ("contacts[0]", "image must be 2 integers")),
    ],
)
def test_bad_images_named(image, fragments):
    with raises_naming(*fragments):
        p2(contacts=[[0, 1, image]], box=np.eye(2) * 10)


def test_nonzero_image_needs_box():
    with raises_naming("contacts[0]", "periodic box"):
        p2(contacts=[[0, 1, [1, 0]]])
    p = p2(contacts=[[0, 1, [0, 0]], [0, 2]])  # zero images are fine without a box
    assert p.contacts == ((0, 1, (0, 0)), (0, 2, (0, 0)))


def test_self_image_contact_allowed_in_box():
    p = p2(contacts=[[1, 1, [1, 0]], [0, 1, np.array([0, -1])]], box=np.eye(2) * 10)
    assert p.contacts == ((1, 1, (1, 0)), (0, 1, (0, -1)))


# ------------------------------------------------------------ shape classification
def test_shape_classes_2d():
    a = [[1.0, 1.0], [1.0, 1.0 + 1e-6], [2.0, 2.0 * (1 + 0.5 * SHAPE_RTOL)], [1.0, 3.0]]
    s = classify_shapes(2, a)
    assert list(s) == [Shape.DISK, Shape.ELLIPSE, Shape.DISK, Shape.ELLIPSE]


def test_shape_classes_3d():
    a = [
        [1.0, 1.0, 1.0],
        [1.0, 1.0, 1.0 + 1e-6],  # α − 1 = 1e-6: a spheroid, NOT a sphere
        [1.0 + 1e-6, 1.0, 1.0 + 2e-6],  # near-sphere general ellipsoid
        [1.0, 1.0 + 1e-15, 1.0 - 1e-15],  # equal within 1e-14: sphere
        [2.0, 1.0, 1.0],
        [1.0, 2.0, 1.0],
        [1.0, 2.0, 3.0],
    ]
    s = classify_shapes(3, a)
    expect = [
        Shape.SPHERE,
        Shape.SPHEROID,
        Shape.ELLIPSOID,
        Shape.SPHERE,
        Shape.SPHEROID,
        Shape.SPHEROID,
        Shape.ELLIPSOID,
    ]
    assert list(s) == expect


def test_shape_rtol_is_relative_and_overridable():
    a = [[1e-8, 1e-8 * (1 + 1e-6)], [1e8, 1e8 + 1e-7]]  # relative 1e-6 and 1e-15
    assert list(classify_shapes(2, a)) == [Shape.ELLIPSE, Shape.DISK]
    assert list(classify_shapes(2, a, rtol=1e-5)) == [Shape.DISK, Shape.DISK]
    p = p2(semiaxes=[[1.0, 1.0 + 1e-6]] * 3)
    assert np.all(p.shapes == Shape.ELLIPSE)
    p = p2(semiaxes=[[1.0, 1.0 + 1e-6]] * 3, shape_rtol=1e-5)
    assert np.all(p.shapes == Shape.DISK)


def test_symmetry_axis_index():
    a = np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0], [1.0, 1.0, 2.0], [1.0, 1.0, 1.0 + 1e-6]])
    assert list(symmetry_axis_index(a)) == [0, 1, 2, 2]


def test_quaternion_round_trip():
    rng = np.random.default_rng(0)
    R = Rotation.random(200, random_state=rng).as_matrix()
    q = matrix_to_quaternion(R)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(quaternion_to_matrix(q), R, atol=1e-14)
    # scipy uses (x, y, z, w)
    qs = Rotation.from_matrix(R).as_quat()
    qs = np.where(qs[:, 3:] < 0, -qs, qs)
    np.testing.assert_allclose(q, qs[:, [3, 0, 1, 2]], atol=1e-14)


def test_orientation_conventions():
    """2D: the first semiaxis lies along (cos θ, sin θ); 3D: semiaxis k along R(q) e_k."""
    p = p2(orientations=[0.5, 0.0, 0.0])
    Pinv = p.shape_matrices_inv()[0]
    u = np.array([np.cos(0.5), np.sin(0.5)])
    assert np.isclose(u @ Pinv @ u, 1.0)  # a₁² along the first axis
    q = Rotation.from_rotvec([0, 0, np.pi / 2]).as_quat()[[3, 0, 1, 2]]
    p = p3(orientations=[q, Q_ID])
    Pinv = p.shape_matrices_inv()[0]
    np.testing.assert_allclose(Pinv, np.diag([0.25, 1.0, 0.09]), atol=1e-15)


# ------------------------------------------------------------------------ DOF model
def test_dof_counts_2d():
    p = p2(semiaxes=[[1.0, 1.0], [1.0, 0.5], [1.0, 1.0 + 1e-6]])
    dof = dof_model(p)
    assert list(dof.ndof) == [2, 3, 3]  # disk, ellipse, near-disk ellipse
    assert list(dof.offsets) == [0, 2, 5, 8] and dof.n_dof == 8 and dof.pinned is None


def test_dof_counts_3d():
    a = [
        [1.0, 1.0, 1.0],
        [1.0, 1.0, 2.0],
        [2.0, 1.0, 1.0],
        [1.0, 2.0, 3.0],
        [1.0, 1.0, 1.0 + 1e-6],
        [1.0, 2.0, 3.0],
    ]
    c = np.arange(18, dtype=float).reshape(6, 3) * 5
    p = Packing(dim=3, centers=c, semiaxes=a, orientations=[Q_ID] * 6, frozen=[False] * 5 + [True])
    dof = dof_model(p)
    assert list(dof.ndof) == [3, 5, 5, 6, 5, 0]
    assert dof.n_dof == 24 and dof.pinned is None
    assert np.all(dof.basis[5] == 0)


def test_spheroid_rotation_basis_is_perpendicular_to_symmetry_axis():
    rng = np.random.default_rng(1)
    q = Rotation.random(3, random_state=rng).as_quat()[:, [3, 0, 1, 2]]
    a = [[1.0, 1.0, 2.0], [0.5, 2.0, 2.0], [3.0, 1.0, 3.0]]
    p = Packing(dim=3, centers=np.eye(3) * 10, semiaxes=a, orientations=q)
    dof = dof_model(p)
    R = p.rotations
    for i, k in enumerate(symmetry_axis_index(a)):
        B = dof.basis[i, :, : dof.ndof[i]]
        np.testing.assert_array_equal(B[:3, :3], np.eye(3))
        rot = B[3:, 3:]
        np.testing.assert_allclose(rot.T @ rot, np.eye(2), atol=1e-15)
        np.testing.assert_allclose(rot.T @ R[i][:, k], 0.0, atol=1e-15)
        assert np.all(B[3:, :3] == 0) and np.all(B[:3, 3:] == 0)


@pytest.mark.parametrize(
    "dim,a,full",
    [
        (2, [1.0, 0.5], 3),
        (2, [1.0, 1.0], 2),
        (3, [1.0, 1.0, 1.0], 3),
        (3, [1.0, 1.0, 2.0], 5),
        (3, [1.0, 2.0, 3.0], 6),
    ],
)
def test_periodic_pinned_particle(dim, a, full):
    n = 4
    c = np.arange(n * dim, dtype=float).reshape(n, dim)
    ori = np.zeros(n) if dim == 2 else [Q_ID] * n
    semi = [a] * n
    p = Packing(dim=dim, centers=c, semiaxes=semi, orientations=ori, box=np.eye(dim) * 50)
    dof = dof_model(p)
    assert dof.pinned == 0
    assert list(dof.ndof) == [full - dim] + [full] * (n - 1)
    assert dof.n_dof == n * full - dim
    # the pinned particle keeps its rotations only
    assert np.all(dof.basis[0, :dim, :] == 0)
    # no pinning when asked not to, when a particle is frozen, or without a box
    assert dof_model(p, remove_global_translations=False).pinned is None
    fr = p.replace(frozen=[False] * (n - 1) + [True])
    d2 = dof_model(fr)
    assert d2.pinned is None and list(d2.ndof) == [full] * (n - 1) + [0]
    assert dof_model(p.replace(box=None)).pinned is None


def test_pinned_particle_is_the_first_with_most_dofs():
    p = Packing(
        dim=2,
        centers=[[0.0, 0], [3, 0], [6, 0]],
        semiaxes=[[1.0, 1], [1, 0.5], [1, 0.5]],
        orientations=[0.0, 0, 0],
        box=np.eye(2) * 20,
    )
    dof = dof_model(p)
    assert dof.pinned == 1 and list(dof.ndof) == [2, 1, 3]


def test_expand_places_reduced_coordinates():
    p = Packing(
        dim=3,
        centers=np.eye(3) * 5,
        semiaxes=[[1, 1, 1], [1, 2, 3], [1, 1, 2]],
        orientations=[Q_ID] * 3,
        frozen=[False, False, False],
    )
    dof = dof_model(p)
    Q = np.arange(1.0, dof.n_dof + 1)
    loc = dof.expand(Q)
    assert loc.shape == (3, 6)
    np.testing.assert_array_equal(loc[0], [1, 2, 3, 0, 0, 0])  # sphere: no rotation
    np.testing.assert_array_equal(loc[1], [4, 5, 6, 7, 8, 9])
    np.testing.assert_array_equal(loc[2, :3], [10, 11, 12])
    # spheroid with symmetry axis z (identity orientation): rotations about x and y
    np.testing.assert_allclose(loc[2, 3:], [13, 14, 0])
    both = dof.expand(np.stack([Q, 2 * Q], axis=1))
    np.testing.assert_array_equal(both[..., 1], 2 * loc)


# ----------------------------------------------------------------- replace / subset
def test_replace_revalidates():
    p = p2()
    with raises_naming("semiaxes[0, 1]", "positive"):
        p.replace(semiaxes=[[1.0, -0.5], [1.0, 0.5], [1.0, 1.0]])


def test_subset_remaps_contacts():
    p = p2(contacts=[[0, 1], [1, 2], [0, 2]], frozen=[False, True, False])
    s = p.subset([1, 2])
    assert s.n == 2 and s.contacts == ((0, 1, (0, 0)),)
    assert list(s.frozen) == [True, False]
    s2 = p.subset(np.array([True, False, True]))
    assert s2.contacts == ((0, 1, (0, 0)),)


def test_volume_fraction():
    p = p2(box=np.array([[10.0, 0.0], [3.0, 5.0]]))
    expect = np.pi * (0.5 + 0.5 + 1.0) / 50.0
    assert np.isclose(p.volume_fraction(), expect)
    with raises_naming("volume_fraction", "box"):
        p2().volume_fraction()


def test_merged_shapes_names_the_tolerance_merges():
    """Classes decided by shape_rtol (fewer DOF than exact equality) and no others."""
    a = [[1.0, 1.0], [1.0, 1.0 + 1e-15], [1.0, 1.0 + 1e-6], [2.0, 2.0]]
    p = Packing(dim=2, centers=[[5.0 * k, 0.0] for k in range(4)], semiaxes=a, orientations=np.zeros(4))
    assert p.merged_shapes().tolist() == [1]
    assert Packing(dim=2, centers=p.centers, semiaxes=a, orientations=np.zeros(4),
                   shape_rtol=1e-5).merged_shapes().tolist() == [1, 2]
    b = [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0 + 1e-15], [1.0, 1.0 + 1e-15, 2.0], [1.0, 1.5, 2.0]]
    q = Packing(dim=3, centers=[[5.0 * k, 0.0, 0.0] for k in range(4)], semiaxes=b,
                orientations=np.tile([1.0, 0.0, 0.0, 0.0], (4, 1)))
    assert q.merged_shapes().tolist() == [1, 2]
