"""The small observation/command interface between a world and the primitives acting in it.

A world produces an ``Observation`` every control tick and consumes a ``Command``.
Primitives import only these types from ``world`` (DESIGN.md: primitives see the world
only through this interface); the executive owns the loop that passes them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from knowexec.transforms import rotation_error  # noqa: F401  re-exported: world/arm.py imports it here


@dataclass(frozen=True)
class ObjectState:
    """What the world reports of one object of interest."""

    pose: np.ndarray                 # 4x4 pose of the object's frame in the world
    joint_position: float | None = None   # drawer/tray stroke from closed (m)
    joint_velocity: float | None = None   # m/s
    area: float | None = None        # dough: top-view area (m^2)


@dataclass(frozen=True)
class ArmState:
    """What an arm reports every tick (world frame, SI), enough for a torque-level controller.

    The tool centre point (TCP) is the frame the task is expressed in (the rolling pin's
    centre, the handle grip). ``jacobian`` maps joint velocities to the TCP twist
    ``[v; omega]``; ``bias_forces`` are DART's Coriolis + gravity joint forces, so
    ``M ddq + bias = tau + J^T w_ext``. ``wrench`` is the wrist F/T sensor: the force (N)
    and torque (N m, about the TCP) the environment exerts on the tool, with its noise.
    """

    q: np.ndarray                    # (n,) rad
    dq: np.ndarray                   # (n,) rad/s
    tool_pose: np.ndarray            # (4, 4) TCP pose in the world
    tool_twist: np.ndarray           # (6,) [v (m/s); omega (rad/s)]
    jacobian: np.ndarray             # (6, n) TCP Jacobian, world frame, linear rows first
    mass_matrix: np.ndarray          # (n, n)
    bias_forces: np.ndarray          # (n,) Coriolis + gravity
    gravity_forces: np.ndarray       # (n,) gravity alone
    wrench: np.ndarray               # (6,) sensed [f; tau] on the tool, world frame
    q_lower: np.ndarray              # (n,) joint limits (rad)
    q_upper: np.ndarray              # (n,)


@dataclass(frozen=True)
class Observation:
    """Sensed state of the end effector (world frame, SI) at time ``t``.

    ``position``/``velocity``/``force`` are what the sensors report, with their noise;
    ``force`` is the interaction force the end effector exerts on the object (N).
    """

    t: float
    position: np.ndarray             # (3,) m
    velocity: np.ndarray             # (3,) m/s
    force: np.ndarray                # (3,) N
    objects: dict[str, ObjectState] = field(default_factory=dict)
    arm: ArmState | None = None      # set by worlds with an arm (None for a bare end effector)


@dataclass(frozen=True)
class Command:
    """What a primitive asks of the robot for the next control tick.

    ``force`` is the Cartesian force (N, world frame) the end effector applies. A world
    with an arm takes ``joint_torques`` instead (what a torque-level controller such as
    the Cartesian impedance controller computes); it refuses a command without them.
    """

    force: np.ndarray = field(default_factory=lambda: np.zeros(3))   # (3,) N
    joint_torques: np.ndarray | None = None                         # (n,) N m
