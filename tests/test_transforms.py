"""knowexec.transforms: the one rigid-transform check (RIGID_TOL) and the rotation helpers,
against scipy and known values."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from knowexec.transforms import (
    RIGID_TOL,
    as_rigid,
    as_rotation,
    cross3,
    is_identity_rotation,
    matrix_to_rpy,
    quaternion_to_rpy,
    rigid_defect,
    rotation_defect,
    rotation_error,
    rotvec_to_matrix,
    rpy_to_matrix,
)


def rx(a: float) -> np.ndarray:
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def ry(a: float) -> np.ndarray:
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def rz(a: float) -> np.ndarray:
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def pose_off_by(eps: float) -> np.ndarray:
    """A pose whose rotation is off orthonormal by exactly ``eps`` (max |R R^T - I|), det 1."""
    m = np.eye(4)
    m[:3, :3] = rz(0.4) @ ry(-0.2)
    m[0, :3] += eps * m[1, :3]          # R R^T - I = eps (E01 + E10) + eps^2 E00
    m[:3, 3] = (0.5, -0.1, 0.8)
    return m


# ----------------------------------------------------------------------------- checks

def test_the_tolerance_is_the_spec_formats():
    assert RIGID_TOL == 1e-3


def test_a_pose_off_by_2e_3_is_refused_with_the_size_of_the_defect():
    defect = rigid_defect(pose_off_by(2e-3))
    assert defect is not None and defect.row is None
    assert "off orthonormal by 0.002" in str(defect)
    with pytest.raises(ValueError, match=r"drawer pose must be a rigid transform .*off orthonormal by 0\.002"):
        as_rigid(pose_off_by(2e-3), "drawer pose")


def test_a_pose_off_by_5e_4_is_accepted():
    m = pose_off_by(5e-4)
    assert rigid_defect(m) is None and rotation_defect(m[:3, :3]) is None
    out = as_rigid(m.tolist(), "pose")
    assert out.dtype == float and out.shape == (4, 4) and np.array_equal(out, m)


@pytest.mark.parametrize("matrix, words, row", [
    (np.diag([-1.0, 1.0, 1.0, 1.0]), "determinant -1", None),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "off orthonormal by 3", None),
    ([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]], "the last row is [0.0, 0.0, 1.0, 1.0]", 3),
    (np.eye(3), "not a 4x4 matrix of numbers (got shape (3, 3))", None),
    ([[1, 0], [0]], "not a 4x4 matrix of numbers", None),
    (np.full((4, 4), np.nan), "inf or nan", None),
])
def test_rigid_defects_say_what_is_wrong(matrix, words, row):
    defect = rigid_defect(matrix)
    assert defect is not None and words in str(defect) and defect.row == row


def test_the_last_row_uses_the_same_tolerance():
    m = np.eye(4)
    m[3, 3] = 1.0 + 5e-4
    assert rigid_defect(m) is None
    m[3, 3] = 1.0 + 2e-3
    assert rigid_defect(m).row == 3


def test_rotations_are_checked_and_returned_as_floats():
    r = Rotation.from_rotvec([0.2, -0.5, 1.0]).as_matrix()
    assert rotation_defect(r) is None and np.array_equal(as_rotation(r.tolist()), r)
    with pytest.raises(ValueError, match="stiffness frame must be a rotation matrix .*determinant -1"):
        as_rotation(np.diag([1.0, 1.0, -1.0]), "stiffness frame")
    with pytest.raises(ValueError, match=r"got shape \(4, 4\)"):
        as_rotation(np.eye(4), "frame")


def test_identity_within_the_tolerance():
    assert is_identity_rotation(np.eye(3))
    assert is_identity_rotation(rz(5e-4))
    assert not is_identity_rotation(rz(2e-3))


# ----------------------------------------------------------------------------- rotations

def test_rpy_is_extrinsic_xyz_and_matches_scipy():
    r, p, y = 0.3, -0.7, 2.1
    np.testing.assert_allclose(rpy_to_matrix([r, p, y]), rz(y) @ ry(p) @ rx(r), atol=1e-15)
    rng = np.random.default_rng(0)
    angles = np.column_stack([rng.uniform(-math.pi, math.pi, 40), rng.uniform(-1.5, 1.5, 40),
                              rng.uniform(-math.pi, math.pi, 40)]).reshape(5, 8, 3)
    mats = rpy_to_matrix(angles)
    assert mats.shape == (5, 8, 3, 3)
    np.testing.assert_allclose(mats[2, 3], Rotation.from_euler("xyz", angles[2, 3]).as_matrix(), atol=1e-15)
    np.testing.assert_allclose(matrix_to_rpy(mats), angles, atol=1e-12)    # round trip


def test_matrix_to_rpy_known_values_and_ranges():
    np.testing.assert_allclose(matrix_to_rpy(rz(math.pi / 2)), [0.0, 0.0, math.pi / 2], atol=1e-15)
    np.testing.assert_allclose(matrix_to_rpy(rz(0.2) @ rx(math.pi)), [math.pi, 0.0, 0.2], atol=1e-12)
    rpy = matrix_to_rpy(Rotation.random(200, random_state=2).as_matrix())
    assert np.all(np.abs(rpy[:, [0, 2]]) <= math.pi) and np.all(np.abs(rpy[:, 1]) <= math.pi / 2)


def test_quaternion_to_rpy_is_scalar_first_and_sign_blind():
    np.testing.assert_allclose(quaternion_to_rpy([math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]),
                               [0, 0, math.pi / 2], atol=1e-15)
    rot = Rotation.random(30, random_state=3)
    xyzw = rot.as_quat()
    wxyz = np.column_stack([xyzw[:, 3], xyzw[:, :3]])
    np.testing.assert_allclose(quaternion_to_rpy(wxyz), rot.as_euler("xyz"), atol=1e-12)
    np.testing.assert_allclose(quaternion_to_rpy(-wxyz), quaternion_to_rpy(wxyz), atol=1e-12)


def test_rotvec_to_matrix_matches_rodrigues():
    axis = np.array([1.0, 2.0, -2.0]) / 3.0
    angle = 0.9
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rodrigues = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    np.testing.assert_allclose(rotvec_to_matrix(angle * axis), rodrigues, atol=1e-15)
    assert np.array_equal(rotvec_to_matrix(np.zeros(3)), np.eye(3))
    assert rotvec_to_matrix(np.zeros((4, 3))).shape == (4, 3, 3)


def test_rotation_error_is_the_rotation_vector_of_rd_rt():
    rots = Rotation.random(10, random_state=4).as_matrix()
    rng = np.random.default_rng(5)
    for r in rots:
        for angle in (0.0, 1e-7, 0.5, 2.5, math.pi - 1e-6):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            rd = rotvec_to_matrix(angle * axis) @ r
            np.testing.assert_allclose(rotation_error(rd, r), angle * axis, atol=1e-6)


def test_best_fit_transform_recovers_a_rigid_motion_and_honours_the_weights():
    from scipy.spatial.transform import Rotation

    from knowexec.transforms import best_fit_transform

    rng = np.random.default_rng(3)
    src = rng.normal(size=(6, 3))
    t = np.eye(4)
    t[:3, :3] = Rotation.from_rotvec([0.3, -0.5, 1.1]).as_matrix()
    t[:3, 3] = (0.1, -0.2, 0.4)
    dst = src @ t[:3, :3].T + t[:3, 3]
    assert np.allclose(best_fit_transform(src, dst), t, atol=1e-12)
    moved = dst.copy()
    moved[0] += 5.0                                    # an outlier with (almost) no weight
    w = np.array([1e-12, 1, 1, 1, 1, 1.0])
    assert np.allclose(best_fit_transform(src, moved, w), t, atol=1e-9)
    mirrored = src * np.array([1.0, 1.0, -1.0])        # no rotation maps a set onto its mirror image
    assert np.linalg.det(best_fit_transform(src, mirrored)[:3, :3]) == pytest.approx(1.0)


def test_cross3_is_numpys_cross_row_wise():
    rng = np.random.default_rng(0)
    for shape in [(3,), (5, 3), (2, 4, 3)]:
        a, b = rng.normal(size=shape), rng.normal(size=shape)
        np.testing.assert_allclose(cross3(a, b), np.cross(a, b), rtol=0, atol=1e-15)
        assert cross3(a, b).shape == shape


def test_one_rotation_to_rpy_is_the_batchs_also_near_gimbal_lock():
    from scipy.spatial.transform import Rotation

    rs = Rotation.random(500, random_state=3).as_matrix()
    rs = np.concatenate([rs, Rotation.from_euler("xyz", [[0.3, np.pi / 2 - 1e-7, 0.2], [0.3, -np.pi / 2 + 1e-4, -1.0],
                                                         [0.0, np.pi / 2, 0.5]]).as_matrix()])
    one = np.array([matrix_to_rpy(r) for r in rs])        # the closed form, scipy within 1e-6 of the lock
    np.testing.assert_allclose(one, matrix_to_rpy(rs), rtol=0, atol=1e-12)
    np.testing.assert_allclose(rpy_to_matrix(one[:500]), rs[:500], rtol=0, atol=1e-12)   # away from the lock
