"""Rotations and rigid transforms, written once for every room (numpy and scipy only).

The one shared leaf below the rooms: ``knowledge`` (spec poses, demonstration cameras),
``world`` (object, camera and tool poses, the teacher's hand), ``primitives`` (the
impedance controller's stiffness frame) and ``executive`` (binding) all check and convert
poses here, with the one tolerance ``RIGID_TOL``.

* Checks: ``rigid_defect`` / ``rotation_defect`` say what keeps a 4x4 / 3x3 from being a
  rigid transform / rotation (a ``Defect``, or None), so each caller builds its own error
  (the loader a ``SpecError`` naming file, line and field); ``as_rigid`` / ``as_rotation``
  return the float array or raise ``ValueError`` naming the thing; ``is_identity_rotation``.
* ``rotation_error``: the axis-angle vector of R_d R^T (the impedance loop's orientation
  error), hand-written for speed.
* Conversions in the demonstration format's convention (``docs/demonstrations.md``):
  roll, pitch, yaw are extrinsic rotations about the base x, y, z axes,
  ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``; quaternions are (w, x, y, z), scalar first.
  ``rpy_to_matrix``, ``matrix_to_rpy``, ``quaternion_to_rpy``, ``rotvec_to_matrix``
  (scipy's ``Rotation``, vectorised over leading axes).
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

#: The SPEC-FORMAT tolerance of a rigid transform: rotation orthonormal within 1e-3
#: (max |R R^T - I|), determinant +1 within 1e-3, last row 0 0 0 1 within 1e-3 (the real
#: PR2 files are within 1.5e-4). One number for every pose the project checks.
RIGID_TOL = 1e-3

#: What a rigid transform is, for messages.
RIGID_EXPECTED = (f"a rigid transform (rotation orthonormal within {RIGID_TOL:g}, determinant +1,"
                  " last row 0 0 0 1)")
#: What a rotation is, for messages.
ROTATION_EXPECTED = f"a rotation matrix (orthonormal within {RIGID_TOL:g}, determinant +1)"

#: The rpy convention for scipy: lower-case axes are extrinsic (about the fixed base axes).
_RPY_AXES = "xyz"
_GIMBAL_SIN = 1.0 - 1e-6                # |sin(pitch)| past this: scipy's gimbal-lock convention


# ----------------------------------------------------------------------------- checks

@dataclass(frozen=True)
class Defect:
    """What keeps a matrix from being a rotation or a rigid transform.

    ``problem`` reads as a clause (``the rotation is off orthonormal by 0.002``);
    ``row`` is the row at fault when it is one row (3: the last row of a 4x4), else None.
    """

    problem: str
    row: int | None = None

    def __str__(self) -> str:
        return self.problem


def _as_float_array(value: Any) -> np.ndarray | None:
    try:
        return np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        return None


def rotation_defect(r: Any) -> Defect | None:
    """None if ``r`` is a 3x3 rotation within ``RIGID_TOL``; else what is wrong with it."""
    m = _as_float_array(r)
    if m is None or m.shape != (3, 3):
        return Defect(f"is not a 3x3 matrix of numbers (got {_shape_of(m, r)})")
    if not np.isfinite(m).all():
        return Defect("contains inf or nan")
    off = float(np.max(np.abs(m @ m.T - np.eye(3))))
    if off > RIGID_TOL:
        return Defect(f"the rotation is off orthonormal by {off:.3g}")
    det = float(np.linalg.det(m))
    if abs(det - 1.0) > RIGID_TOL:
        return Defect(f"the rotation has determinant {det:.4g}")
    return None


def rigid_defect(m: Any) -> Defect | None:
    """None if ``m`` is a 4x4 rigid transform within ``RIGID_TOL`` (last row checked first,
    then the rotation block); else what is wrong with it."""
    a = _as_float_array(m)
    if a is None or a.shape != (4, 4):
        return Defect(f"is not a 4x4 matrix of numbers (got {_shape_of(a, m)})")
    if not np.isfinite(a).all():
        return Defect("contains inf or nan")
    last_off = float(np.max(np.abs(a[3] - (0.0, 0.0, 0.0, 1.0))))
    if last_off > RIGID_TOL:
        return Defect(f"the last row is {a[3].tolist()}", row=3)
    return rotation_defect(a[:3, :3])


def _shape_of(array: np.ndarray | None, value: Any) -> str:
    return f"shape {array.shape}" if array is not None else f"a {type(value).__name__}"


def as_rigid(value: Any, what: str = "pose") -> np.ndarray:
    """``value`` as a (4, 4) float array; ``ValueError`` naming ``what`` if it is not rigid."""
    defect = rigid_defect(value)
    if defect is not None:
        raise ValueError(f"{what} must be {RIGID_EXPECTED}: {defect}")
    return np.array(value, dtype=float)


def as_rotation(value: Any, what: str = "rotation") -> np.ndarray:
    """``value`` as a (3, 3) float array; ``ValueError`` naming ``what`` if it is not a rotation."""
    defect = rotation_defect(value)
    if defect is not None:
        raise ValueError(f"{what} must be {ROTATION_EXPECTED}: {defect}")
    return np.array(value, dtype=float)


def is_identity_rotation(r: Any) -> bool:
    """Whether the 3x3 ``r`` is the identity within ``RIGID_TOL`` (elementwise)."""
    return bool(np.max(np.abs(np.asarray(r, dtype=float) - np.eye(3))) <= RIGID_TOL)


# ----------------------------------------------------------------------------- orientation error

def best_fit_transform(src: np.ndarray, dst: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """The rigid transform T (4x4) minimising sum_i w_i |T src_i - dst_i|^2 over (n, 3) point
    sets (Kabsch / Umeyama without scale: SVD of the weighted cross-covariance, det fixed to +1)."""
    src, dst = np.asarray(src, dtype=float), np.asarray(dst, dtype=float)
    w = np.full(len(src), 1.0 / len(src)) if weights is None else np.asarray(weights, dtype=float) / np.sum(weights)
    ms, md = w @ src, w @ dst
    u, _, vt = np.linalg.svd(((src - ms) * w[:, None]).T @ (dst - md))
    d = np.sign(np.linalg.det(vt.T @ u.T)) or 1.0
    r = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
    out = np.eye(4)
    out[:3, :3] = r
    out[:3, 3] = md - r @ ms
    return out


def rotation_error(r_desired: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Axis-angle vector (world frame) of R_d R^T, the rotation taking R to R_d.

    Hand-written on purpose: it runs every tick of the 1 kHz impedance loop, where scipy's
    ``Rotation.from_matrix(R_e).as_rotvec()`` costs ~4x as much (~180 vs ~40 us a call here).

    Log map of SO(3) (Murray, Li, Sastry 1994, eq. 2.17): theta = acos((tr R_e - 1)/2),
    axis from the skew part; near theta = pi from (R_e + R_e^T)/2 - cos(theta) I =
    (1 - cos theta) a a^T instead.
    """
    re = r_desired @ r.T
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = re.tolist()   # floats: fast
    c = min(1.0, max(-1.0, 0.5 * (a00 + a11 + a22 - 1.0)))
    theta = math.acos(c)
    if c > -0.9:
        s = math.sin(theta)
        k = 0.5 if s < 1e-9 else 0.5 * theta / s
        return np.array((k * (a21 - a12), k * (a02 - a20), k * (a10 - a01)))
    w = np.array((a21 - a12, a02 - a20, a10 - a01))
    aat = (0.5 * (re + re.T) - c * np.eye(3)) / (1.0 - c)
    i = int(np.argmax(np.diag(aat)))
    axis = aat[:, i] / math.sqrt(aat[i, i])
    if float(axis @ w) < 0.0:
        axis = -axis
    return theta * axis


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (..., 3) arrays: np.cross's overhead (~20 us a call) dominates at this
    size in the controllers' 1 ms loops and the planner's inner loop."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


# ----------------------------------------------------------------------------- conversions

def rpy_to_matrix(rpy: Any) -> np.ndarray:
    """(..., 3) roll, pitch, yaw (rad) -> (..., 3, 3) ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    a = np.asarray(rpy, dtype=float)
    m = Rotation.from_euler(_RPY_AXES, a.reshape(-1, 3)).as_matrix()
    return m.reshape(a.shape[:-1] + (3, 3))


def matrix_to_rpy(r: Any) -> np.ndarray:
    """(..., 3, 3) rotations -> (..., 3) roll, pitch, yaw with ``R = Rz(yaw) Ry(pitch) Rx(roll)``;
    roll, yaw in [-pi, pi], pitch in [-pi/2, pi/2] (continuity over a series is the
    caller's: ``np.unwrap``). At gimbal lock (pitch = +-pi/2) yaw is 0 (scipy's choice)."""
    m = np.asarray(r, dtype=float)
    if m.shape == (3, 3) and abs(m[2, 0]) < _GIMBAL_SIN:
        # one rotation, away from gimbal lock: the closed form (scipy's from_matrix costs ~0.3 ms
        # a call, a third of the object impedance's tick); R[2,0] = -sin(pitch), R[2,1:] = cos(pitch) (sin, cos)(roll),
        # R[:2,0] = cos(pitch) (cos, sin)(yaw)
        return np.array([math.atan2(m[2, 1], m[2, 2]), math.asin(-m[2, 0]), math.atan2(m[1, 0], m[0, 0])])
    return _as_rpy(Rotation.from_matrix(m.reshape(-1, 3, 3))).reshape(m.shape[:-2] + (3,))


def quaternion_to_rpy(q: Any) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3) roll, pitch, yaw of the same rotation
    (ranges as ``matrix_to_rpy``); q and -q give the same angles."""
    a = np.asarray(q, dtype=float)
    xyzw = a.reshape(-1, 4)[:, [1, 2, 3, 0]]          # scipy's order is scalar last
    return _as_rpy(Rotation.from_quat(xyzw)).reshape(a.shape[:-1] + (3,))


def rotvec_to_matrix(rotvec: Any) -> np.ndarray:
    """(..., 3) rotation vectors (axis * angle, rad) -> (..., 3, 3) rotation matrices."""
    a = np.asarray(rotvec, dtype=float)
    return Rotation.from_rotvec(a.reshape(-1, 3)).as_matrix().reshape(a.shape[:-1] + (3, 3))


def _as_rpy(rotation: Rotation) -> np.ndarray:
    with warnings.catch_warnings():          # gimbal lock: documented above, not news
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        return rotation.as_euler(_RPY_AXES)
