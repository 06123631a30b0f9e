"""Building the world a task names, from the object specs in the knowledge base.

This is the one place where knowledge-base object specs become world parameters, so
``world/`` stays a leaf that knows nothing of specs.
"""
from __future__ import annotations

from dataclasses import fields
from typing import Any

import numpy as np

from knowexec.executive.errors import SetupError
from knowexec.knowledge.spec import ObjectSpec, TaskSpec
from knowexec.world.dough import DoughParams
from knowexec.world.scenes import ROBOTS, SCENES, build_scene
from knowexec.world.slide import SlideParams


class WorldSetupError(SetupError):
    """The task's world cannot be built from its specs (names the task, object, field)."""


def slide_params(obj: ObjectSpec, task: str) -> SlideParams:
    """A drawer/tray object spec as the world's ``SlideParams``."""
    where = f"task {task}: object {obj.object}" + (f" ({obj.source})" if obj.source else "")
    if obj.mass is None or obj.friction is None or obj.travel is None:
        missing = [f for f in ("mass", "friction", "travel") if getattr(obj, f) is None]
        raise WorldSetupError(f"{where}: a {obj.kind} needs {', '.join(missing)}; add them to its spec")
    kwargs: dict[str, Any] = {}
    contact = obj.extra.get("closing_contact")  # shape checked by the loader's schema
    if contact is not None:
        kwargs["closing_contact"] = float(contact["force"])
        if "zone" in contact:
            kwargs["closing_contact_zone"] = float(contact["zone"])
    try:
        return SlideParams(
            name=obj.object, kind=obj.kind, pose=obj.pose, mass=obj.mass, load=obj.load,
            static_friction=obj.friction.static, coulomb_friction=obj.friction.coulomb,
            viscous=obj.friction.viscous, stribeck_velocity=obj.friction.stribeck_velocity,
            travel=obj.travel, **kwargs)
    except ValueError as exc:
        raise WorldSetupError(f"{where}: {exc}") from None


def dough_params(obj: ObjectSpec | None, task: str = "") -> tuple[DoughParams, tuple[float, float], float]:
    """A dough object spec as the world's dough (defaults where the spec is silent):
    its parameters, where it lies on the table (xy of its pose) and the table height."""
    if obj is None:
        return DoughParams(), (0.55, 0.0), 0.0
    where = (f"task {task}: " if task else "") + f"object {obj.object}" + (f" ({obj.source})" if obj.source else "")
    if obj.kind != "dough":
        raise WorldSetupError(f"{where} is a {obj.kind}; the dough table needs an object of kind dough")
    known = {f.name for f in fields(DoughParams)}
    given = {k: v for k, v in obj.extra.items() if k in known}
    try:
        params = DoughParams(**given)
    except ValueError as exc:
        raise WorldSetupError(f"{where}: {exc}") from None
    pose = np.asarray(obj.pose, dtype=float)
    return params, (float(pose[0, 3]), float(pose[1, 3])), float(pose[2, 3])


def build_world(task: TaskSpec, objects: dict[str, ObjectSpec], *, seed: int = 0, **options: Any):
    """The scene ``task.world`` with the task's objects of interest in it, run by ``task.robot``."""
    if task.world is None:
        raise WorldSetupError(f"task {task.task}: no 'world:' given (known worlds: {', '.join(SCENES)})")
    if task.world not in SCENES:
        raise WorldSetupError(f"task {task.task}: unknown world {task.world!r} "
                              f"(known worlds: {', '.join(SCENES)})")
    robots = ROBOTS[task.world]
    robot = task.robot or robots[0]
    if robot not in robots:
        raise WorldSetupError(f"task {task.task}: world {task.world} has no robot {robot!r}; "
                              f"set 'robot:' to one of {', '.join(robots)}")
    if task.world == "dough_table":
        doughs = [objects[n] for n in task.name if objects[n].kind == "dough"]
        if len(doughs) != 1:
            raise WorldSetupError(f"task {task.task}: world dough_table needs exactly one object of kind "
                                  f"dough in 'name:', got {', '.join(task.name) or 'none'}")
        try:
            return build_scene(task.world, {doughs[0].object: dough_params(doughs[0], task.task)},
                               robot=robot, seed=seed, **options)
        except (TypeError, ValueError) as exc:
            raise WorldSetupError(f"task {task.task}: world {task.world}: {exc}") from None
    params = {}
    for name in task.name:
        obj = objects[name]
        if obj.kind not in ("drawer", "tray"):
            raise WorldSetupError(f"task {task.task}: world {task.world} holds drawers and trays; "
                                  f"object {name} is a {obj.kind}")
        params[name] = slide_params(obj, task.task)
    for name, state in task.initial_state.items():
        if name not in params or set(state) - {"position"}:
            raise WorldSetupError(f"task {task.task}: initial_state may give the 'position' (m) of the task's "
                                  f"drawers and trays ({', '.join(params)}); got {name}: {state}")
        options.setdefault("initial_position", float(state["position"]))
    try:
        return build_scene(task.world, params, robot=robot, seed=seed, **options)
    except (TypeError, ValueError) as exc:
        raise WorldSetupError(f"task {task.task}: world {task.world}: {exc}") from None
