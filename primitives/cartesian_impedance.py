"""Cartesian impedance control at torque level for a redundant arm (7 joints).

The control law (Albu-Schaeffer, Ott, Frese, Hirzinger, ICRA 2003, "Cartesian impedance
control of redundant robots: recent results with the DLR light-weight arms", eq. 1-4;
Ott 2008, "Cartesian Impedance Control of Redundant and Flexible-Joint Robots", ch. 3):

    tau = J^T (K e + D (xd'_d - x') + F_ff) + c(q, q') + g(q)
          + N (K_n (q_n - q) - D_n q')

* ``e = [p_d - p; log(R_d R^T)]``: position error and the axis-angle vector of
  ``R_d R^T`` (world frame), so ``K e`` is a world-frame wrench ``[f; tau about TCP]``.
* ``K = blockdiag(R_s diag(k_t) R_s^T, R_s diag(k_r) R_s^T)``: diagonal stiffness along
  the axes of the stiffness frame ``R_s`` (world axes by default).
* ``D``: explicit (6,) along the stiffness-frame axes, or from a damping ratio,
  ``D_i = 2 zeta sqrt(K_i Lambda_ii)`` with ``Lambda = (J M^-1 J^T)^-1`` the task-space
  inertia expressed in the stiffness frame and only its diagonal used (the diagonal
  version of the "double diagonalization" design of Albu-Schaeffer et al. 2003, sec. III);
  each ``D_i`` is at least ``damping_floor`` so a zero-stiffness axis is still damped.
* ``c + g``: ``ArmState.bias_forces`` (DART's Coriolis and gravity forces).
* ``N = I - J^T Lambda J M^-1``: the dynamically consistent null-space projector
  (Khatib 1987): torques ``N tau_0`` give no TCP acceleration, so the posture task
  ``K_n (q_n - q) - D_n q'`` does not disturb the Cartesian impedance.

The controller is stateful only in its set-points and gains: no target given means
"hold the TCP pose of the first call"; no null-space posture given means "hold the joint
angles of the first call".
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from knowexec.transforms import as_rotation, rotation_error
from knowexec.world.interface import ArmState

_EYE3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def _vector(value: Any, n: int, what: str, *, nonneg: bool = True) -> tuple[float, ...]:
    """A scalar (broadcast) or n values as a tuple of floats, checked."""
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{what} needs {n} values, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)) or (nonneg and np.any(arr < 0.0)):
        raise ValueError(f"{what} must be finite{' and >= 0' if nonneg else ''}, "
                         f"got {arr.tolist()}")
    return tuple(float(v) for v in arr)


def _rotation(value: Any, what: str) -> tuple[tuple[float, ...], ...]:
    """A 3x3 rotation (``knowexec.transforms.RIGID_TOL``) as a tuple of row tuples."""
    return tuple(map(tuple, as_rotation(value, what).tolist()))


@dataclass(frozen=True)
class ImpedanceGains:
    """Stiffness along the stiffness-frame axes, damping, and the null-space posture task.

    ``translational`` (N/m) and ``rotational`` (N m/rad): 3 values each (or one for all)
    along the columns of ``frame`` (a 3x3 rotation, world axes by default).
    ``damping``: explicit (6,) ``[N s/m x3; N m s/rad x3]`` along the same axes, or None
    to derive it from ``damping_ratio`` and the task-space inertia (module doc);
    ``damping_floor``: (translational, rotational) lower bounds of the derived damping.
    ``null_posture`` (rad, None = the joint angles at the first control call),
    ``null_stiffness`` (N m/rad) and ``null_damping`` (N m s/rad) of the posture task.
    """

    translational: Any = (2000.0, 2000.0, 2000.0)
    rotational: Any = (150.0, 150.0, 150.0)
    frame: Any = _EYE3
    damping: Any = None
    damping_ratio: float = 0.7
    damping_floor: tuple[float, float] = (10.0, 0.5)
    null_posture: Any = None
    null_stiffness: float = 10.0
    null_damping: float = 5.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "translational", _vector(self.translational, 3,
                                                          "translational stiffness"))
        object.__setattr__(self, "rotational", _vector(self.rotational, 3,
                                                       "rotational stiffness"))
        object.__setattr__(self, "frame", _rotation(self.frame, "stiffness frame"))
        if self.damping is not None:
            object.__setattr__(self, "damping", _vector(self.damping, 6, "damping"))
        object.__setattr__(self, "damping_floor", _vector(self.damping_floor, 2,
                                                          "damping_floor"))
        if self.null_posture is not None:
            object.__setattr__(self, "null_posture", _vector(self.null_posture,
                                                             len(np.atleast_1d(self.null_posture)),
                                                             "null_posture", nonneg=False))
        for name in ("damping_ratio", "null_stiffness", "null_damping"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")


class CartesianImpedance:
    """Torque-level Cartesian impedance on the arm's TCP with a null-space posture task."""

    def __init__(self, gains: ImpedanceGains = ImpedanceGains(), *,
                 inertia_regularization: float = 1e-6) -> None:
        self._reg = float(inertia_regularization) * np.eye(6)
        self._target: np.ndarray | None = None
        self._target_twist = np.zeros(6)
        self._ff = np.zeros(6)
        self.set_gains(gains)

    # -- set-points and gains ---------------------------------------------------------
    @property
    def gains(self) -> ImpedanceGains:
        return self._gains

    @property
    def target(self) -> np.ndarray | None:
        """The desired TCP pose (4x4), None until set or the first call."""
        return None if self._target is None else self._target.copy()

    def set_gains(self, gains: ImpedanceGains) -> None:
        self._gains = gains
        rs = np.array(gains.frame)
        self._rs6 = np.zeros((6, 6))                      # blockdiag(R_s, R_s)
        self._rs6[:3, :3] = rs
        self._rs6[3:, 3:] = rs
        self._k_s = np.array(gains.translational + gains.rotational)   # stiffness frame
        # K = R diag(k) R^T in the world (module doc)
        self._k_world = (self._rs6 * self._k_s) @ self._rs6.T
        self._floor = np.repeat(np.array(gains.damping_floor), 3)
        self._d_explicit = (None if gains.damping is None
                            else (self._rs6 * np.array(gains.damping)) @ self._rs6.T)
        self._q_null = None if gains.null_posture is None else np.array(gains.null_posture)
        self._world_axes = bool(np.array_equal(rs, np.eye(3)))   # diagonal K, D: vectors

    def set_stiffness(self, translational: Any = None, rotational: Any = None,
                      frame: Any = None) -> None:
        """Change stiffness (N/m, N m/rad) and/or its frame (3x3) at run time."""
        changes = {k: v for k, v in (("translational", translational),
                                     ("rotational", rotational), ("frame", frame))
                   if v is not None}
        self.set_gains(replace(self._gains, **changes))

    def set_damping(self, damping: Any = None, damping_ratio: float | None = None) -> None:
        """Explicit (6,) damping along the stiffness axes, or None plus a damping ratio."""
        ratio = self._gains.damping_ratio if damping_ratio is None else damping_ratio
        self.set_gains(replace(self._gains, damping=damping, damping_ratio=ratio))

    def set_null_posture(self, q: Any) -> None:
        self.set_gains(replace(self._gains, null_posture=q))

    def set_target(self, pose: Any, twist: Any = None) -> None:
        """Desired TCP pose (4x4, world) and optionally its twist [v; omega] (6,)."""
        m = np.asarray(pose, dtype=float)
        if m.shape != (4, 4):
            raise ValueError(f"target pose must be 4x4, got shape {m.shape}")
        self._target = m.copy()
        self._target_twist = np.zeros(6) if twist is None else np.array(
            _vector(twist, 6, "target twist", nonneg=False))

    def set_feedforward(self, wrench: Any) -> None:
        """Feed-forward wrench [f (N); tau (N m)] on the TCP, world frame."""
        self._ff = np.array(_vector(wrench, 6, "feed-forward wrench", nonneg=False))

    # -- the control law --------------------------------------------------------------
    def error(self, arm: ArmState) -> np.ndarray:
        """e = [p_d - p; log(R_d R^T)] (world frame); zero before a target exists."""
        if self._target is None:
            return np.zeros(6)
        pose = arm.tool_pose
        return np.concatenate((self._target[:3, 3] - pose[:3, 3],
                               rotation_error(self._target[:3, :3], pose[:3, :3])))

    def torques(self, arm: ArmState) -> np.ndarray:
        """Joint torques (N m) of the impedance law for this tick (module doc)."""
        if self._target is None:
            self._target = np.array(arm.tool_pose, dtype=float)
        if self._q_null is None:
            self._q_null = np.array(arm.q, dtype=float)
        g = self._gains
        jac = arm.jacobian
        # X = M^-1 J^T; Lambda = (J M^-1 J^T)^-1 (task-space inertia, Khatib 1987)
        x = np.linalg.solve(arm.mass_matrix, jac.T)
        lam = np.linalg.inv(jac @ x + self._reg)
        e = self.error(arm)
        dv = self._target_twist - arm.tool_twist
        if self._d_explicit is not None:
            wrench = self._k_world @ e + self._d_explicit @ dv
        elif self._world_axes:
            # D_i = max(2 zeta sqrt(k_i Lambda_ii), floor), world axes: K, D diagonal
            d = np.maximum(2.0 * g.damping_ratio * np.sqrt(self._k_s * np.abs(lam.diagonal())),
                           self._floor)
            wrench = self._k_s * e + d * dv
        else:
            # the same along the stiffness axes: Lambda_s = R^T Lambda R, D = R diag(d) R^T
            lam_s = np.einsum("ij,ik,kj->j", self._rs6, lam, self._rs6)
            d = np.maximum(2.0 * g.damping_ratio * np.sqrt(self._k_s * np.abs(lam_s)),
                           self._floor)
            wrench = self._k_world @ e + ((self._rs6 * d) @ self._rs6.T) @ dv
        wrench += self._ff
        tau = jac.T @ wrench + arm.bias_forces
        # posture task projected with N = I - J^T Lambda J M^-1 (J M^-1 = X^T, M = M^T)
        tau0 = g.null_stiffness * (self._q_null - arm.q) - g.null_damping * arm.dq
        tau += tau0 - jac.T @ (lam @ (x.T @ tau0))
        return tau
