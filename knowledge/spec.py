"""Typed specs: the seed's Tables 2.1-2.3 and the project's objects and conditions.

These dataclasses are what the rest of knowexec sees of a spec. YAML files become
these objects (``knowledge.loader``); these objects become RDF and back
(``knowledge.rdf``). Field names are the seed's (see ``SPEC-FORMAT.md``).
Everything is SI. A pose is a 4x4 homogeneous matrix (numpy, float64).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: The condition kinds a spec may name, with their argument names. ``all``/``any``
#: combine a list of conditions (``Condition.children``); the others are leaves.
CONDITION_KINDS: dict[str, tuple[str, ...]] = {
    "attractor_reached": ("threshold",),
    "force_above": ("axis", "value", "frame"),
    "force_below": ("axis", "value", "frame"),
    "position_past": ("axis", "value", "object"),
    "speed_below": ("value", "for"),
    "elapsed": ("seconds",),
    "area_at_least": ("object", "value"),
    "stable_below": ("log_likelihood", "for"),
    "all": (),
    "any": (),
}


@dataclass(frozen=True)
class Condition:
    """A stop / abort / task-stop condition: one kind with its arguments, or all/any of children.

    ``args`` holds the YAML arguments as given (e.g. ``{"axis": "z", "value": 5.0}``);
    ``for`` is kept under its YAML name. ``children`` is non-empty only for all/any.
    """

    kind: str
    args: dict[str, Any] = field(default_factory=dict)
    children: tuple["Condition", ...] = ()


@dataclass(frozen=True)
class IOSpec:
    """Input or output of a model: its type (Position, Velocity, Force, ...) and dims."""

    type: str
    dim: tuple[str, ...]


@dataclass(frozen=True)
class ModelFile:
    """One file of a model (Table 2.1: model file, dt, gmm type, input/output type and dim)."""

    name: str                      # as written in the spec (relative to the spec file)
    path: Path                     # resolved absolute path of the file
    input: IOSpec
    output: IOSpec
    dt: float | None = None        # sampling period at which the model is queried (s)
    gmmtype: str | None = None     # Master | Slave | Coupling for CDS models


@dataclass(frozen=True)
class Model:
    """A learned model of a segment: CDS (master/slave/coupling GMMs), GMR, ..."""

    modeltype: str
    modelfile: tuple[ModelFile, ...]


@dataclass(frozen=True)
class SegmentSpec:
    """Segment-level spec (Table 2.1) with the project's optional additions."""

    id: float
    object: str
    attractor: np.ndarray          # 4x4 pose relative to the object
    threshold: float               # reaching threshold on the distance to the attractor (m)
    model: tuple[Model, ...] = ()
    primitive: str | None = None   # which primitive runs it (default from the model types)
    stop: Condition | None = None  # success condition (default: attractor within threshold)
    abort: Condition | None = None  # failure conditions (safety)
    timeout: float | None = None   # s; reaching it fails the segment
    parameters: dict[str, Any] = field(default_factory=dict)  # primitive parameters
    source: Path | None = None     # the file this segment was loaded from

    def __eq__(self, other: object) -> bool:  # numpy arrays need an explicit comparison
        if not isinstance(other, SegmentSpec):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f), getattr(other, f)) if f == "attractor"
            else getattr(self, f) == getattr(other, f)
            for f in self.__dataclass_fields__ if f != "source"
        )

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True)
class PhaseSpec:
    """How the current phase is chosen each cycle (Table 2.2 ``phase``)."""

    by: dict[str, Any]             # e.g. {"area": "dough"}
    bounds: tuple[float, ...]      # phase i while the value is below bounds[i]


@dataclass(frozen=True)
class TaskSpec:
    """Task-level spec (Table 2.2) with the project's additions."""

    task: str                      # the name users run
    name: tuple[str, ...]          # object(s) of interest (the seed's field name)
    sequence: tuple[float, ...]    # learned order of segment ids
    segments: tuple[SegmentSpec, ...]
    sequence_direction: dict[str, Any] | None = None
    phase: PhaseSpec | None = None
    stop: Condition | None = None  # task-level stop; None: one pass of the sequence
    cycles: int = 1                # most repetitions of the sequence before the task fails
    robot: str | None = None
    world: str | None = None
    initial_state: dict[str, dict[str, float]] = field(default_factory=dict)
    # ^ project addition: the objects' state when the task starts, e.g. {drawer: {position: 0.10}}
    source: Path | None = None

    def segment(self, segment_id: float) -> SegmentSpec:
        for s in self.segments:
            if s.id == segment_id:
                return s
        raise KeyError(f"task {self.task!r} has no segment with id {segment_id}")


@dataclass(frozen=True)
class FrictionSpec:
    """Friction of a sliding part: static above Coulomb gives the stiction transition."""

    static: float                  # N, breakaway force
    coulomb: float                 # N, dynamic (sliding) friction
    viscous: float = 0.0           # N*s/m
    stribeck_velocity: float = 0.01  # m/s, how fast friction falls from static to Coulomb


@dataclass(frozen=True)
class ObjectSpec:
    """An object of the world: a drawer, a tray, the dough or a rigid object."""

    object: str
    kind: str                      # drawer | tray | dough | rigid
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))  # in the world
    mass: float | None = None      # kg, moving part
    load: float = 0.0              # kg added (paper, pepper)
    friction: FrictionSpec | None = None
    travel: float | None = None    # m, stroke of a drawer/tray
    mesh: str | None = None        # rigid objects: shipped shape name or a path
    extra: dict[str, Any] = field(default_factory=dict)  # kind-specific fields, kept verbatim
    source: Path | None = None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ObjectSpec):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, f), getattr(other, f)) if f == "pose"
            else getattr(self, f) == getattr(other, f)
            for f in self.__dataclass_fields__ if f != "source"
        )

    __hash__ = None  # type: ignore[assignment]


Spec = TaskSpec | SegmentSpec | ObjectSpec
