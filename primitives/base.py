"""What every primitive is: a life cycle, typed parameters, and a way to build itself.

The executive builds a primitive from its *resolved* segment (``ResolvedSegment``: the
attractor in the world frame, the object's frame and kind, the primitive's parameters
already typed), calls ``initialise`` with the observation when the segment starts,
``update`` every control tick, and ``terminate`` once with the final status. A primitive
never queries the knowledge base and never decides when it is done: stop conditions are
data, evaluated by the executive.

A primitive class declares (class attributes):

* ``name`` (what specs write in ``primitive:``), ``Parameters`` (a dataclass: the
  segment's ``parameters:``, checked by ``parameters_from``), ``output`` (the command
  interface it produces: ``cartesian_force``, ``cartesian_velocity`` or ``joint_torques``;
  a robot taking another one is reached through an adapter), ``object_kinds`` (the object
  kinds it acts on, None for any), ``signals`` (the names of its internals: trace columns)
  and ``plot_panels`` (how its internals are plotted);
* ``from_segment(segment) -> primitive`` (a classmethod): the one way the executive builds it.
"""
from __future__ import annotations

import difflib
import types
import typing
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields, is_dataclass
from typing import Any, ClassVar, Literal, Protocol, Union, get_args, get_origin, get_type_hints

import numpy as np

from knowexec.world.interface import Command, Observation, Panel

#: The command interfaces a primitive may produce and a robot may take.
CARTESIAN_FORCE, CARTESIAN_VELOCITY, JOINT_TORQUES = "cartesian_force", "cartesian_velocity", "joint_torques"
HAND_JOINTS = "hand_joints"        # a hand's palm pose and joint set points (Command.hand_pose, hand_q)


@dataclass(frozen=True)
class ResolvedSegment:
    """A segment spec resolved for its primitive: everything in the world frame, SI.

    ``models`` are the segment's learned models as the knowledge base describes them
    (``modeltype`` and ``modelfile`` entries with resolved ``path``), read by attribute."""

    id: float
    attractor: np.ndarray            # (4, 4) the attractor in the world frame
    attractor_local: np.ndarray      # (4, 4) the attractor relative to its object (as in the spec)
    threshold: float                 # m
    object_name: str
    object_kind: str
    object_pose: np.ndarray          # (4, 4) the object's frame in the world
    parameters: Any                  # an instance of the primitive's Parameters
    models: tuple[Any, ...] = ()
    phase: int | None = None         # the task's current phase (1-based; None: the task has none)


class Primitive(Protocol):
    name: ClassVar[str]
    Parameters: ClassVar[type]
    output: ClassVar[str]
    object_kinds: ClassVar[tuple[str, ...] | None]
    signals: ClassVar[tuple[str, ...]]
    plot_panels: ClassVar[tuple[Panel, ...]]

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "Primitive":
        """Build the primitive for ``segment`` (ValueError naming the field if it cannot)."""

    def initialise(self, obs: Observation) -> None:
        """Reset internal state at the start of a segment."""

    def update(self, obs: Observation) -> Command:
        """One control tick: the command for the next world step."""

    def internals(self) -> dict[str, float]:
        """Controller internals of the last tick (for the trace and plots), flat floats."""

    def terminate(self, status: str) -> None:
        """Called once when the segment ends (succeeded | failed | timed_out | preempted | ...)."""

    # Optional: ``events() -> list[tuple[str, str, dict]]``, the (kind, message, data) of what the
    # primitive decided since the last call (an adaptation's verdict, a stiffness change): the
    # executive drains it after every tick and at the end into the run's events.jsonl.
    # Optional: ``progress_text() -> str``, the primitive's own progress line (else the distance
    # to the attractor and the commanded force).


# ----------------------------------------------------------------------------- typed parameters

class ParameterError(ValueError):
    """A segment's ``parameters:`` that do not fit the primitive's Parameters (names the field)."""

    def __init__(self, field_path: str, problem: str) -> None:
        self.field = field_path
        self.problem = problem
        super().__init__(f"parameters.{field_path}: {problem}" if field_path else f"parameters: {problem}")


def parameters_from(cls: type, given: Mapping[str, Any] | None, path: str = "") -> Any:
    """An instance of the dataclass ``cls`` from a spec's mapping: unknown names (with a
    did-you-mean), missing required fields and wrong types are ``ParameterError``s naming the
    field; the dataclass's own ``__post_init__`` checks ranges (its ValueError is re-raised
    as a ParameterError)."""
    given = {} if given is None else given
    if not isinstance(given, Mapping):
        raise ParameterError(path, f"expected a mapping of {cls.__name__} fields, got {given!r}")
    hints = get_type_hints(cls)
    known = [f.name for f in fields(cls) if f.init]
    unknown = [k for k in given if k not in known]
    if unknown:
        hints_text = []
        for k in unknown:
            close = difflib.get_close_matches(str(k), known, n=1, cutoff=0.6)
            hints_text.append(f"{k}" + (f" (did you mean {close[0]!r}?)" if close else ""))
        raise ParameterError(_join(path, str(unknown[0])),
                             f"unknown parameter(s) {', '.join(hints_text)}; known: {', '.join(known)}")
    values: dict[str, Any] = {}
    for f in fields(cls):
        if not f.init or f.name not in given:
            if f.init and f.default is MISSING and f.default_factory is MISSING:
                raise ParameterError(_join(path, f.name), "missing required parameter")
            continue
        values[f.name] = _coerce(hints[f.name], given[f.name], _join(path, f.name))
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, ParameterError):
            raise
        raise ParameterError(path, str(exc)) from None


def _join(path: str, name: str) -> str:
    return f"{path}.{name}" if path else name


def _coerce(hint: Any, value: Any, path: str) -> Any:
    """``value`` as type ``hint`` (float, int, bool, str, Literal, tuple[...], Optional, unions,
    nested dataclasses, Any); ParameterError if it is not one."""
    origin = get_origin(hint)
    if hint is Any:
        return value
    if origin in (Union, types.UnionType):
        options = get_args(hint)
        if value is None and type(None) in options:
            return None
        problems = []
        for option in options:
            if option is type(None):
                continue
            try:
                return _coerce(option, value, path)
            except ParameterError as exc:
                problems.append(str(exc).split(": ", 1)[-1])
        raise ParameterError(path, " or ".join(dict.fromkeys(problems)))
    if origin is Literal:
        choices = get_args(hint)
        if value not in choices:
            raise ParameterError(path, f"expected one of {', '.join(map(str, choices))}, got {value!r}")
        return value
    if origin in (tuple, typing.Tuple):  # noqa: UP006
        args = get_args(hint)
        if not isinstance(value, (list, tuple)):
            raise ParameterError(path, f"expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{path}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise ParameterError(path, f"expected a list of {len(args)}, got {len(value)} item(s)")
        return tuple(_coerce(a, v, f"{path}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
    if is_dataclass(hint):
        return parameters_from(hint, value, path)
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not np.isfinite(value):
            raise ParameterError(path, f"expected a finite number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ParameterError(path, f"expected a whole number, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ParameterError(path, f"expected true or false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ParameterError(path, f"expected a text, got {value!r}")
        return value
    raise TypeError(f"parameters_from: unsupported field type {hint!r} at {path}")  # a programming error
