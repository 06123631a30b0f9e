"""Named scenes: build a world from its name, its objects of interest and its robot.

``build_scene(name, objects, robot=..., **options)``: ``objects`` maps object names to
their parameters (``SlideParams`` for the slide scenes, ``DoughParams`` for the dough
table), ``robot`` is one of the scene's robots (``ROBOTS[name]``, the first is the
default), ``options`` go to the world's constructor (for ``SlideWorld``: ee_mass, dt,
delay_ticks, noise, seed, initial_position; ``ArmSlideWorld`` the same but ee_mass, plus
arm and grip). ``example_objects(name)`` gives a ready set of objects per scene.

Robots: ``point`` is the seed's Appendix A simulation, a point end effector of mass
``ee_mass`` rigidly on the handle taking Cartesian force commands; ``lwr`` is the
7-joint KUKA LWR 4 model (``world.arm``), torque controlled.
"""
from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from knowexec.world.slide import SlideParams, SlideWorld


def _slide_scene(kind: str) -> Callable[..., Any]:
    def build(objects: Mapping[str, Any], robot: str = "point", **options: Any) -> Any:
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
        if robot == "lwr":
            from knowexec.world.arm_slide import ArmSlideWorld
            cls: type = ArmSlideWorld
        else:
            cls = SlideWorld
        _check_options(cls, options)
        return cls(params, **options)

    return build


def _dough_scene(objects: Mapping[str, Any], robot: str = "lwr", **options: Any) -> Any:
    from knowexec.world.dough import DoughParams
    from knowexec.world.dough_table import DoughTableParams, DoughTableWorld

    if len(objects) != 1:
        raise ValueError(f"the dough table holds exactly one dough, got {len(objects)}: {sorted(objects)}")
    (key, spec), = objects.items()
    dough, xy, table_z = spec if isinstance(spec, tuple) else (spec, (0.55, 0.0), 0.0)
    if not isinstance(dough, DoughParams):
        raise ValueError(f"object {key!r}: expected DoughParams, got {type(dough).__name__}")
    allowed = {"seed", "dt", "image_noise_std", "camera_height", "home"}
    unknown = set(options) - allowed
    if unknown:
        raise ValueError(f"unknown scene option(s) {sorted(unknown)}; known: {sorted(allowed)}")
    return DoughTableWorld(DoughTableParams(dough=dough, dough_xy=xy, table_z=table_z, **options))


def _check_options(cls: type, options: Mapping[str, Any]) -> None:
    allowed = set(inspect.signature(cls).parameters) - {"params"}
    unknown = set(options) - allowed
    if unknown:
        raise ValueError(f"unknown scene option(s) {sorted(unknown)}; known: {sorted(allowed)}")


SCENES: dict[str, Callable[..., Any]] = {
    "drawer_cabinet": _slide_scene("drawer"),
    "printer": _slide_scene("tray"),
    "dough_table": _dough_scene,
}

#: The robots each scene can hold; the first is the default.
ROBOTS: dict[str, tuple[str, ...]] = {
    "drawer_cabinet": ("point", "lwr"),
    "printer": ("point", "lwr"),
    "dough_table": ("lwr",),
}


def build_scene(name: str, objects: Mapping[str, Any] | None = None, robot: str | None = None,
                **options: Any) -> Any:
    """The world of scene ``name`` holding ``objects`` (default: its example objects),
    run by ``robot`` (default: the scene's first robot)."""
    if name not in SCENES:
        raise KeyError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(SCENES))}")
    robot = robot or ROBOTS[name][0]
    if robot not in ROBOTS[name]:
        raise ValueError(f"scene {name} has no robot {robot!r}; its robots: {', '.join(ROBOTS[name])}")
    if objects is None:
        objects = example_objects(name)
    return SCENES[name](objects, robot=robot, **options)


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
    if name == "dough_table":
        from knowexec.world.dough import DoughParams
        return {"dough": DoughParams()}
    examples = {"drawer_cabinet": example_drawer, "printer": example_tray}
    if name not in examples:
        raise KeyError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(SCENES))}")
    params = examples[name]()
    return {params.name: params}
