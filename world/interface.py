"""The small observation/command interface between a world and the primitives acting in it.

A world produces an ``Observation`` every control tick and consumes a ``Command``.
Primitives import only these types from ``world`` (DESIGN.md: primitives see the world
only through this interface); the executive owns the loop that passes them.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class ObjectState:
    """What the world reports of one object of interest."""

    pose: np.ndarray                 # 4x4 pose of the object's frame in the world
    joint_position: float | None = None   # drawer/tray stroke from closed (m)
    joint_velocity: float | None = None   # m/s
    area: float | None = None        # dough: top-view area (m^2)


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


@dataclass(frozen=True)
class Command:
    """What a primitive asks of the robot for the next control tick.

    ``force`` is the Cartesian force (N, world frame) the end effector applies.
    """

    force: np.ndarray                # (3,) N
