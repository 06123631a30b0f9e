"""Rigid objects to grasp (Chapter 3): a full trimesh mesh for point clouds, HFTS and
pictures, and a few collision pieces DART handles well (DESIGN.md: primitives or convex
pieces that follow the mesh).

Object frame: origin at the centre of the object's bottom face, z up, metres.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh


@dataclass(frozen=True)
class CollisionPiece:
    """One piece of an object's collision geometry, in the object frame."""

    shape: str                        # "box" | "cylinder" | "sphere" | "convex"
    size: tuple[float, ...]           # box: full extents (x, y, z); cylinder: (radius, height) along z; sphere: (radius,); convex: ()
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))   # (4, 4) piece frame in the object frame
    mesh: trimesh.Trimesh | None = None                           # convex: the hull's vertices and faces


@dataclass(frozen=True)
class GraspObject:
    """An object the hand grasps: its surface, its collision pieces and its mass."""

    name: str
    mesh: trimesh.Trimesh             # the whole surface, object frame, metres
    collision: tuple[CollisionPiece, ...]
    mass: float                       # empty mass (kg)
    fill_mass: float = 0.0            # what was poured in (the experiments' pepper), kg
    friction: float = 0.5             # Coulomb coefficient against a fingertip

    @property
    def total_mass(self) -> float:
        return self.mass + self.fill_mass
