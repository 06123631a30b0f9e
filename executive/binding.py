"""From a resolved segment spec to the primitive that runs it (the executive's one factory).

A primitive never reads the knowledge base: this module hands it plain arguments
derived from the segment spec (attractor, parameters) and its object (frame, kind).
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from knowexec.executive.errors import SetupError
from knowexec.knowledge.spec import ObjectSpec, SegmentSpec, TaskSpec
from knowexec.primitives.adaptive_force import AdaptiveGains, SlideForcePrimitive
from knowexec.primitives.base import Primitive
from knowexec.primitives.force_relay import ForceThroughImpedance
from knowexec.primitives.registry import PRIMITIVES
from knowexec.transforms import is_identity_rotation

#: The primitive a segment gets when its spec names none, by its first model's type.
DEFAULT_PRIMITIVE_BY_MODELTYPE = {"CDS": "cds_motion", "GMR": "cds_motion"}

_GAIN_FIELDS = tuple(f.name for f in fields(AdaptiveGains))
_SLIDE_PARAMETERS = ("case", "lqr", "pd", *_GAIN_FIELDS)


class BindingError(SetupError):
    """A segment whose primitive cannot be built (names the task, segment, field and fix)."""


@dataclass
class Binding:
    name: str                        # the primitive's name
    primitive: Primitive
    attractor_position: np.ndarray   # (3,) the attractor in the world frame


def primitive_name(segment: SegmentSpec) -> str:
    """The primitive that runs ``segment``: its ``primitive:`` field or the default for its models."""
    if segment.primitive:
        return segment.primitive
    for model in segment.model:
        if model.modeltype in DEFAULT_PRIMITIVE_BY_MODELTYPE:
            return DEFAULT_PRIMITIVE_BY_MODELTYPE[model.modeltype]
    return "unspecified"


def attractor_in_world(segment: SegmentSpec, obj: ObjectSpec) -> np.ndarray:
    """The attractor pose (relative to its object, Table 2.1) in the world frame."""
    return np.asarray(obj.pose, dtype=float) @ np.asarray(segment.attractor, dtype=float)


def bind_segment(task: TaskSpec, segment: SegmentSpec, objects: dict[str, ObjectSpec], world) -> Binding:
    where = f"task {task.task}, segment {segment.id:g}"
    if segment.object not in objects:
        raise BindingError(f"{where}: object {segment.object!r} is not in the knowledge base; load its spec")
    obj = objects[segment.object]
    name = primitive_name(segment)
    attractor = attractor_in_world(segment, obj)
    cls = PRIMITIVES.get(name)
    if cls is not None and issubclass(cls, SlideForcePrimitive):
        primitive = _slide_primitive(cls, segment, obj, where)
        if task.robot == "lwr":   # the same primitive on the arm: its force through impedance
            primitive = ForceThroughImpedance(primitive, np.asarray(obj.pose, dtype=float)[:3, 0])
    else:
        known = ", ".join(sorted(PRIMITIVES))
        raise BindingError(f"{where}: primitive {name!r} is not available in this version of knowexec "
                           f"(available: {known}); set the segment's 'primitive:' field")
    return Binding(name, primitive, attractor[:3, 3].copy())


def _slide_primitive(cls: type[SlideForcePrimitive], segment: SegmentSpec, obj: ObjectSpec,
                     where: str) -> Primitive:
    name = cls.name
    if obj.kind not in ("drawer", "tray"):
        raise BindingError(f"{where}: {name} acts on a drawer or tray; object {obj.object} is a {obj.kind}")
    params: dict[str, Any] = dict(segment.parameters)
    unknown = sorted(set(params) - set(_SLIDE_PARAMETERS))
    if unknown:
        raise BindingError(f"{where}: unknown parameter(s) {', '.join(unknown)} for {name} "
                           f"(known: {', '.join(_SLIDE_PARAMETERS)})")
    rotation = segment.attractor[:3, :3]
    if not is_identity_rotation(rotation):
        raise BindingError(f"{where}: {name} moves along the slide only; its attractor's rotation must be "
                           "the identity (the end effector is attached rigidly to the handle)")
    offset = segment.attractor[:3, 3]
    if abs(offset[1]) > 1e-9 or abs(offset[2]) > 1e-9:
        raise BindingError(f"{where}: {name} moves along the slide's x axis; the attractor's y and z "
                           f"translations must be 0, got {offset[1]:g}, {offset[2]:g}")
    gains = {k: params.pop(k) for k in _GAIN_FIELDS if k in params}
    pose = np.asarray(obj.pose, dtype=float)
    try:
        return cls(
            axis=pose[:3, 0], origin=pose[:3, 3], goal=float(offset[0]),
            case=str(params.get("case", "I")), gains=gains or None,
            lqr=params.get("lqr"), pd=params.get("pd"))
    except (TypeError, ValueError) as exc:
        raise BindingError(f"{where}: parameters: {exc}") from None
