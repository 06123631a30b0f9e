"""Building the world a task names, through its scene in the vocabulary.

The scene (``world.scenes.Scene``) owns the mapping from the task's object specs to its
world parameters; this is where a scene's errors become errors naming the task.
"""
from __future__ import annotations

from typing import Any

from knowexec.knowledge.spec import ObjectSpec, TaskSpec
from knowexec.world.scenes import SceneError

from .errors import SetupError


class WorldSetupError(SetupError):
    """The task's world cannot be built from its specs (names the task, object, field);
    ``obj`` names the object whose spec is at fault (None: the task's)."""

    obj: str | None = None


def build_world(task: TaskSpec, objects: dict[str, ObjectSpec], vocabulary: Any = None, *,
                seed: int = 0, **options: Any) -> Any:
    """The scene ``task.world`` holding the task's objects of interest, run by ``task.robot``."""
    if vocabulary is None:
        from .vocabulary import default_vocabulary
        vocabulary = default_vocabulary()
    scenes = vocabulary.scenes

    def fail(field: str, detail: str, obj: str | None = None) -> WorldSetupError:
        error = WorldSetupError(f"task {task.task}: {detail}", field=field, detail=detail)
        error.obj = obj
        return error

    if task.world is None:
        raise fail("world", f"no 'world:' given (known worlds: {', '.join(scenes)})")
    scene = scenes.get(task.world)
    if scene is None:
        raise fail("world", f"unknown world {task.world!r} (known worlds: {', '.join(scenes)})")
    robot = task.robot or scene.default_robot
    if robot not in scene.robots:
        raise fail("robot", f"world {task.world} has no robot {robot!r}; set 'robot:' to one of "
                            f"{', '.join(scene.robots)}")
    missing = [n for n in task.name if n not in objects]
    if missing:
        raise fail("name", f"object(s) {', '.join(missing)} are not in the knowledge base; load their object "
                           "specs with `knowexec kb load FILE`")
    try:
        return scene.world({n: objects[n] for n in task.name}, robot, seed=seed,
                           initial_state=task.initial_state, **options)
    except SceneError as exc:
        raise fail(exc.field or "world", f"world {task.world}: {exc}", exc.obj) from None
