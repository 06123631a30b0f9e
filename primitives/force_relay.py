"""A force-level primitive run on a torque-controlled arm, through Cartesian impedance.

The seed's Section 1.2: on the HRP-4 the adaptive controller's force feeds an impedance
entity. Here the wrapped primitive (e.g. ``open_drawer``) computes its Cartesian force
``u`` from the sensed TCP state exactly as on the bare end effector; the relay hands it
to a :class:`CartesianImpedance` as feed-forward force, with zero stiffness along the
primitive's axis (the force there is the primitive's alone) and stiff axes across it
(holding the handle's line and the tool's orientation where the segment started).
"""
from __future__ import annotations

from typing import Any

import numpy as np

from knowexec.primitives.base import Primitive
from knowexec.primitives.cartesian_impedance import CartesianImpedance, ImpedanceGains
from knowexec.world.interface import Command, Observation


def axis_frame(axis: Any) -> np.ndarray:
    """A rotation whose x column is the unit ``axis`` (y, z completing a right-handed frame)."""
    x = np.asarray(axis, dtype=float)
    x = x / np.linalg.norm(x)
    helper = np.array([0.0, 0.0, 1.0]) if abs(x[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    y = np.cross(helper, x)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


class ForceThroughImpedance:
    """Run ``inner`` (a force primitive acting along ``axis``) on an arm.

    ``across``/``rotational``: stiffness (N/m, N m/rad) holding the TCP off the axis and
    its orientation. Commands carry both the inner force and the joint torques.
    """

    def __init__(self, inner: Primitive, axis: Any, *, across: float = 2000.0,
                 rotational: float = 150.0) -> None:
        self.inner = inner
        self.name = inner.name
        self.axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
        self.impedance = CartesianImpedance(ImpedanceGains(
            translational=(0.0, across, across), rotational=rotational, frame=axis_frame(self.axis)))
        self._last_force = np.zeros(3)

    def initialise(self, obs: Observation) -> None:
        if obs.arm is None:
            raise ValueError(f"{self.name}: this world has no arm to run the impedance controller on")
        self.inner.initialise(obs)
        self.impedance.set_target(obs.arm.tool_pose)          # hold where the segment starts
        self.impedance.set_null_posture(obs.arm.q)

    def update(self, obs: Observation) -> Command:
        force = np.asarray(self.inner.update(obs).force, dtype=float)
        self._last_force = force
        self.impedance.set_feedforward(np.concatenate([force, np.zeros(3)]))
        return Command(force=force, joint_torques=self.impedance.torques(obs.arm))

    def internals(self) -> dict[str, float]:
        return self.inner.internals()

    def terminate(self, status: str) -> None:
        self.inner.terminate(status)
