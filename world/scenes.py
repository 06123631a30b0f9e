"""Named scenes: build a world from its name and its objects of interest.

``build_scene(name, objects, **options)``: ``objects`` maps object names to their
parameters (``SlideParams`` for the slide scenes), ``options`` go to the world's
constructor (for ``SlideWorld``: ee_mass, dt, delay_ticks, noise, seed,
initial_position). ``example_objects(name)`` gives a ready set of objects per scene.
"""
from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from world.slide import SlideParams, SlideWorld


def _slide_scene(kind: str) -> Callable[..., SlideWorld]:
    def build(objects: Mapping[str, Any], **options: Any) -> SlideWorld:
        if len(objects) != 1:
            raise ValueError(f"a {kind} scene holds exactly one object, got "
                             f"{len(objects)}: {sorted(objects)}")
        (key, params), = objects.items()
        if not isinstance(params, SlideParams):
            raise ValueError(f"object {key!r}: expected SlideParams, got "
                             f"{type(params).__name__}")
        if params.kind != kind:
            raise ValueError(f"object {key!r} is a {params.kind!r}; this scene needs a "
                             f"{kind!r}")
        if params.name != key:
            raise ValueError(f"object key {key!r} differs from its name {params.name!r}")
        allowed = set(inspect.signature(SlideWorld).parameters) - {"params"}
        unknown = set(options) - allowed
        if unknown:
            raise ValueError(f"unknown scene option(s) {sorted(unknown)}; known: "
                             f"{sorted(allowed)}")
        return SlideWorld(params, **options)

    return build


SCENES: dict[str, Callable[..., Any]] = {
    "drawer_cabinet": _slide_scene("drawer"),
    "printer": _slide_scene("tray"),
}


def build_scene(name: str, objects: Mapping[str, Any] | None = None,
                **options: Any) -> Any:
    """The world of scene ``name`` holding ``objects`` (default: its example objects)."""
    if name not in SCENES:
        raise KeyError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(SCENES))}")
    if objects is None:
        objects = example_objects(name)
    return SCENES[name](objects, **options)


def _pose(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = (x, y, z)
    return pose


def example_drawer(load: float = 0.0) -> SlideParams:
    """A kitchen drawer (SPEC-FORMAT.md's example object): 2 kg, F_s 8 N, F_c 5 N."""
    return SlideParams(name="drawer", kind="drawer", pose=_pose(0.6, 0.0, 0.4), mass=2.0,
                       load=load, static_friction=8.0, coulomb_friction=5.0, viscous=2.0,
                       stribeck_velocity=0.01, travel=0.30)


def example_tray(load: float = 0.0) -> SlideParams:
    """A printer's paper tray: light, abrupt breakaway, harder to push home at the end."""
    return SlideParams(name="tray", kind="tray", pose=_pose(0.55, 0.0, 0.25), mass=0.5,
                       load=load, static_friction=6.0, coulomb_friction=2.5, viscous=1.0,
                       stribeck_velocity=0.005, travel=0.25, closing_contact=6.0,
                       closing_contact_zone=0.015)


def example_objects(name: str) -> dict[str, Any]:
    """Example objects of a scene (``KeyError`` naming the scenes if unknown)."""
    examples = {"drawer_cabinet": example_drawer, "printer": example_tray}
    if name not in examples:
        raise KeyError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(SCENES))}")
    params = examples[name]()
    return {params.name: params}
