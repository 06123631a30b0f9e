"""What the hand's simulated demonstrators (the perturbed glass, the bulb) record alike: the
fingertips' wrench on the held object and the tracked pose as the open format's channels."""
from __future__ import annotations

from typing import Any

import numpy as np

from knowexec.transforms import matrix_to_rpy
from knowexec.world.tracker import quaternion_xyzw_to_matrix

from .demos import DemoSetupError


def fingertip_wrench(obs: Any, origin: np.ndarray) -> np.ndarray:
    """The fingertips' contact forces on the held object (an observation's), summed, and their
    torque about ``origin`` (world frame; N, N m)."""
    force, torque = np.zeros(3), np.zeros(3)
    for tip in obs.hand.fingertips.values():
        if not tip.contact:
            continue
        f = -np.asarray(tip.force, dtype=float)          # the fingertip's force on the object
        force += f
        torque += np.cross(np.asarray(tip.contact_point, dtype=float) - origin, f)
    return np.concatenate([force, torque])


def tracked_channels(rows: np.ndarray, wrench: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray, int]:
    """The tracker's rows (t, x, y, z, qx, qy, qz, qw; a lost sample is NaN) and the wrench per
    row as the open format's (t from 0, [x y z roll pitch yaw fx fy fz tx ty tz], rows lost):
    lost samples dropped, the angles unwrapped."""
    ok = np.isfinite(rows).all(axis=1)
    rows, wrench = rows[ok], wrench[ok]
    if len(rows) < 2:
        raise DemoSetupError(f"{name}: the tracker kept {len(rows)} sample(s); record longer")
    rpy = np.unwrap(np.array([matrix_to_rpy(quaternion_xyzw_to_matrix(r[4:8])) for r in rows]), axis=0)
    return rows[:, 0] - rows[0, 0], np.column_stack([rows[:, 1:4], rpy, wrench]), int((~ok).sum())
