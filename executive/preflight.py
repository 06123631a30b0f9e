"""The preflight: everything a run checks before any motion, run when specs are validated or loaded.

``knowexec kb validate`` and ``kb load`` call ``preflight(specs, lookup_object, vocabulary)``
(the knowledge base's preflight hook), so a spec that validates runs and one that would fail
at start-up fails at load. For every task it does what ``run_task`` does before the first
tick: resolves the objects (from the same load or the knowledge base), builds the world
through its scene, builds the plan tree and sets every node up (each segment bound to its
primitive, its parameters typed, every stop and abort compiled against the world, every
``repeat_until`` stop too). Every problem is collected, node by node, and each becomes a
``SpecError`` naming the file, the line and the field, from the spec's ``SourceMap``.
Standalone segments (no task, no world) get their primitive and parameters checked.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.spec import WORLD_FRAME, ObjectSpec, SegmentSpec, Spec, TaskSpec, world_frame_object
from knowexec.primitives.base import ParameterError, parameters_from

from .binding import primitive_name
from .errors import SetupError
from .frames import direction_problem, phase_problem
from .progress import Progress
from .trace import Trace
from .tree import SegmentLeaf, build_tree
from .worlds import WorldSetupError, build_world


def _located(spec: Any, field: str | None, detail: str) -> SpecError:
    """A SpecError at ``field`` of ``spec`` (relative to it), from its SourceMap if it has one."""
    origin = getattr(spec, "origin", None)
    if origin is None:
        return SpecError(getattr(spec, "source", None), None, field or None, "a spec that runs", problem=detail)
    rel = field or ""
    return SpecError(origin.file, origin.line(rel), origin.field_path(rel) or None, "a spec that runs",
                     problem=detail)


def _from_setup(task: TaskSpec, exc: SetupError, segment: SegmentSpec | None,
                objects: dict[str, ObjectSpec]) -> SpecError:
    obj = getattr(exc, "obj", None)
    if obj is not None and obj in objects:
        return _located(objects[obj], exc.field, exc.detail)
    return _located(segment if segment is not None else task, exc.field, exc.detail)


def check_task(task: TaskSpec, lookup_object: Callable[[str], ObjectSpec | None], vocabulary: Any) -> list[SpecError]:
    """Every problem ``run_task`` would meet before the first tick of ``task``."""
    from .runner import RunContext

    errors: list[SpecError] = []
    objects: dict[str, ObjectSpec] = {}
    wanted: dict[str, Any] = {}                    # object -> where it is first named
    for name, where in [(n, "name") for n in task.name] + [(s.object, ("segment", s)) for s in task.segments]:
        wanted.setdefault(name, where)
    for name, where in wanted.items():
        obj = world_frame_object() if name == WORLD_FRAME else lookup_object(name)
        if obj is not None:
            objects[name] = obj
            continue
        spec, field = (where[1], "object") if isinstance(where, tuple) else (task, "name")
        errors.append(_located(spec, field, f"object {name!r} is in neither this load nor the knowledge base; "
                                            "load its object spec too"))
    if errors:
        return errors
    try:
        world = build_world(task, objects, vocabulary)
    except WorldSetupError as exc:             # no world to bind in: what the segments alone show too
        return [_from_setup(task, exc, None, objects), *(e for s in task.segments for e in check_segment(s, vocabulary))]
    world.perceive()
    obs = world.observe()
    for field, problem in (("sequence_direction", direction_problem(task, obs)), ("phase", phase_problem(task, obs))):
        if problem:
            errors.append(_located(task, field, f"task {task.task}: {problem} (world {task.world})"))
    if errors:
        return errors
    run = RunContext(task, objects, world, vocabulary, Trace(), Progress(enabled=False))
    root = build_tree(task)
    nodes = list(root.walk())
    planned = {n.segment_id for n in nodes if isinstance(n, SegmentLeaf)}
    nodes += [SegmentLeaf(s.id) for s in task.segments if s.id not in planned]   # unplanned: check them too
    for node in nodes:
        problems: list[SetupError] = []
        try:
            node.bind(run) if isinstance(node, SegmentLeaf) else node.setup_self(run)
        except SetupError as exc:
            problems.append(exc)
        if isinstance(node, SegmentLeaf):              # its conditions, whether it bound or not
            problems += node.condition_problems(run)
        segment = node.segment if isinstance(node, SegmentLeaf) else None
        errors += [_from_setup(task, exc, segment, objects) for exc in problems]
    unique: dict[str, SpecError] = {}                # a segment run by two leaves: its errors once
    for e in errors:
        unique.setdefault(str(e), e)
    return list(unique.values())


def check_segment(segment: SegmentSpec, vocabulary: Any) -> list[SpecError]:
    """What can be checked of a segment without its task: its primitive and parameters."""
    name = primitive_name(segment)
    cls = vocabulary.primitives.get(name)
    if cls is None:
        if segment.primitive is None:           # no primitive named: bound when a task uses it
            return []
        return [_located(segment, "primitive", f"primitive {name!r} is not available in this version of knowexec "
                                               f"(available: {', '.join(sorted(vocabulary.primitives))})")]
    try:
        parameters_from(cls.Parameters, segment.parameters)
    except ParameterError as exc:
        return [_located(segment, f"parameters.{exc.field}" if exc.field else "parameters", f"{name}: {exc}")]
    return []


def preflight(specs: Sequence[Spec], lookup_object: Callable[[str], ObjectSpec | None],
              vocabulary: Any) -> list[SpecError]:
    """The SpecErrors of ``specs`` a run would meet at start-up (empty: they run).
    ``lookup_object(name)``: an object spec of the same load or the knowledge base, or None."""
    errors: list[SpecError] = []
    for spec in specs:
        if isinstance(spec, TaskSpec):
            errors += check_task(spec, lookup_object, vocabulary)
        elif isinstance(spec, SegmentSpec):
            errors += check_segment(spec, vocabulary)
    return errors


def preflight_for(vocabulary: Any) -> Callable[[Sequence[Spec], Callable[[str], ObjectSpec | None]], list[SpecError]]:
    """The knowledge base's preflight hook for ``vocabulary``."""
    return lambda specs, lookup_object: preflight(specs, lookup_object, vocabulary)
