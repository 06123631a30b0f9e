"""Stop conditions: data from the knowledge base, compiled once per segment, checked every tick.

Each kind is declared once, here: its name, its typed arguments and its compile function
(``ConditionKind``; the knowledge base derives the JSON schema, the RDF class and the
ontology terms from the same declaration). ``BUILTIN`` lists the kinds knowexec ships;
a plugin adds its own to a ``Vocabulary`` (``executive.vocabulary``).

A ``Condition`` (``knowledge.spec``) is resolved against the segment that starts (its
attractor in the world frame, its threshold, the object frames, what the world senses and
what the primitive reports) into a ``Check``: ``check(obs, signals, command)`` answers
"does it hold now?" in a few microseconds. ``signals`` are the primitive's internals of
the last tick (e.g. a grasp's log-likelihood); ``command`` is the primitive's last command
as it asked for it, before the safety envelope saturated it (None before the first one).
``all`` / ``any`` evaluate every child every tick, so held-for timers stay right.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

import numpy as np

from knowexec.knowledge.spec import Condition
from knowexec.knowledge.vocabulary import COMBINATORS, Arg, ArgType, ConditionKind, choice, name, number

from .errors import SetupError

_AXES = {"x": 0, "y": 1, "z": 2}


class ConditionError(SetupError):
    """A condition that cannot be resolved for this segment (names the condition and the fix)."""


@dataclass(frozen=True)
class ConditionContext:
    """What a condition is resolved against when its segment (or plan node) starts."""

    t_start: float                   # s, when the segment (or node) started
    attractor_position: np.ndarray | None  # (3,) the segment's attractor (world); None outside a segment
    threshold: float                 # the segment's reaching threshold (m)
    object_poses: Mapping[str, np.ndarray]  # 4x4 world poses of the known objects
    start_position: np.ndarray       # (3,) end-effector position when the segment starts
    where: str = "condition"         # for messages: e.g. "task drawer_opening, segment 1, stop"
    senses: frozenset[str] | None = None   # what the world senses (World.senses); None: unchecked
    signals: frozenset[str] | None = None  # what the primitive reports; None: unchecked
    field: str | None = None         # the condition's spec field (``stop``, ``abort.any[1].force_above``)

    def error(self, detail: str, arg: str | None = None) -> "ConditionError":
        """A ConditionError naming ``where`` and the field (``arg``: one of the condition's arguments)."""
        field = self.field if arg is None or self.field is None else f"{self.field}.{arg}"
        return ConditionError(f"{self.where}: {detail}", field=field, detail=detail)


class Check:
    """A compiled condition. ``__call__`` returns True when it holds; ``describe`` says what it
    is; ``explain`` how far it is from holding now, and ``holding`` which of its leaves hold
    (both for messages and events at a segment's end, not for the control tick)."""

    text: str = ""

    def __call__(self, obs: Any, signals: Mapping[str, float], command: Any = None) -> bool:  # pragma: no cover
        raise NotImplementedError

    def describe(self) -> str:
        return self.text

    def explain(self, obs: Any, signals: Mapping[str, float], command: Any = None) -> str:
        """What the condition watches reads now (default: whether it holds)."""
        return f"{self.text}: {'holds' if self(obs, signals, command) else 'does not hold'}"

    def holding(self, obs: Any, signals: Mapping[str, float], command: Any = None) -> list[str]:
        """The leaves that hold now (re-evaluated with the same observation: timers unchanged)."""
        return [self.text] if self(obs, signals, command) else []


def _closeness(value: float, limit: float, unit: str, scale: float = 1.0) -> str:
    """``value`` against the ``limit`` it must pass, saying when it is just outside (within 10 %)."""
    shown = f"{value * scale:.3g} {unit} (limit {limit * scale:.3g} {unit})"
    near = limit != 0.0 and abs(value - limit) <= 0.1 * abs(limit)
    return shown + (", just outside" if near else "")


class _HeldFor(Check):
    """Holds once ``predicate`` has been true for ``duration`` seconds without a break."""

    def __init__(self, predicate: Callable[..., bool], duration: float, text: str):
        self.predicate, self.duration, self.text = predicate, duration, text
        self.since: float | None = None

    def __call__(self, obs, signals, command=None):
        if not self.predicate(obs, signals, command):
            self.since = None
            return False
        if self.since is None:
            self.since = obs.t
        return obs.t - self.since >= self.duration - 1e-12


class _Combine(Check):
    """``all`` / ``any`` of the children; every child is evaluated every tick (timers stay right)."""

    def __init__(self, children: list[Check], every: bool):
        self.children, self.every = tuple(children), every
        joiner = " and " if every else " or "
        self.text = "(" + joiner.join(c.describe() for c in children) + ")"

    def __call__(self, obs, signals, command=None):
        held = self.every
        if held:
            for c in self.children:
                if not c(obs, signals, command):
                    held = False
        else:
            for c in self.children:
                if c(obs, signals, command):
                    held = True
        return held

    def explain(self, obs, signals, command=None):
        joiner = "; and " if self.every else "; or "
        return "(" + joiner.join(c.explain(obs, signals, command) for c in self.children) + ")"

    def holding(self, obs, signals, command=None):
        return [text for c in self.children for text in c.holding(obs, signals, command)]


# ----------------------------------------------------------------------------- compiling

@dataclass(frozen=True)
class Args:
    """A condition's arguments with the declared defaults filled in, checked against their types."""

    values: Mapping[str, Any]
    kind: str
    ctx: ConditionContext

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def error(self, message: str, arg: str | None = None) -> ConditionError:
        return self.ctx.error(f"{self.kind}: {message}", arg)

    def frame_pose(self, key: str) -> np.ndarray | None:
        """The 4x4 pose of the object named by argument ``key`` (None for the world frame)."""
        frame = self.values[key]
        if frame in (None, "world"):
            return None
        if frame not in self.ctx.object_poses:
            known = ", ".join(["world", *self.ctx.object_poses])
            raise self.ctx.error(f"{self.kind}.{key} names {frame!r}, which is not an object of this task "
                                 f"(known frames: {known})", key)
        return np.asarray(self.ctx.object_poses[frame], dtype=float)


def _problem(value: Any, t: ArgType) -> str | None:
    """Why ``value`` is not of type ``t`` (None if it is); the schema fragment says what it must be."""
    s = t.schema
    if s.get("type") == "number":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            return f"must be a number ({t.text})"
        if "minimum" in s and value < s["minimum"] or "exclusiveMinimum" in s and value <= s["exclusiveMinimum"]:
            return f"must be {t.text}"
    elif "enum" in s:
        if value not in s["enum"]:
            return f"must be {t.text}"
    elif s.get("type") == "string":
        if not isinstance(value, str) or not value:
            return f"must be {t.text}"
    return None


def _resolve_args(kind: ConditionKind, cond: Condition, ctx: ConditionContext) -> Args:
    given = dict(cond.args)
    known = [a.name for a in kind.args]
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise ctx.error(f"{kind.name} has no argument(s) {', '.join(unknown)} "
                        f"(its arguments: {', '.join(known) or 'none'})", unknown[0])
    values: dict[str, Any] = {}
    for a in kind.args:
        if a.name not in given:
            if a.required:
                raise ctx.error(f"{kind.name}.{a.name} is required ({a.type.text})", a.name)
            values[a.name] = a.default
            continue
        problem = _problem(given[a.name], a.type)
        if problem:
            raise ctx.error(f"{kind.name}.{a.name} {problem}, got {given[a.name]!r}", a.name)
        values[a.name] = given[a.name]
    return Args(values, kind.name, ctx)


def compile_condition(cond: Condition, ctx: ConditionContext,
                      kinds: Mapping[str, ConditionKind] | None = None) -> Check:
    """Resolve ``cond`` against the segment that starts; raises ConditionError with a fix.
    ``kinds``: the condition kinds of the vocabulary (default: the built-in ones)."""
    kinds = BUILTIN if kinds is None else kinds
    here = None if ctx.field is None else f"{ctx.field}.{cond.kind}"
    if cond.kind in COMBINATORS:
        if not cond.children:
            raise replace(ctx, field=here).error(f"'{cond.kind}' needs a non-empty list of conditions")
        return _Combine([compile_condition(c, replace(ctx, field=None if here is None else f"{here}[{i}]"), kinds)
                         for i, c in enumerate(cond.children)], every=cond.kind == "all")
    kind = kinds.get(cond.kind)
    if kind is None:
        raise replace(ctx, field=here).error(f"unknown condition {cond.kind!r} "
                                             f"(known: {', '.join([*kinds, *COMBINATORS])})")
    check = kind.compile(_resolve_args(kind, cond, replace(ctx, field=here)))
    return check if isinstance(check, Check) else _Foreign(check)


class _Foreign(Check):
    """A plugin's check that is not a ``Check``: any callable with ``describe()``."""

    def __init__(self, check: Any) -> None:
        self.check = check
        self.text = check.describe() if hasattr(check, "describe") else repr(check)

    def __call__(self, obs, signals, command=None):
        return self.check(obs, signals, command)


def default_stop() -> Condition:
    """The segment stop when the spec gives none: the attractor within the segment's threshold."""
    return Condition("attractor_reached")


def describe_condition(cond: Condition | None, default: str = "") -> str:
    """One line for a condition, in the spec's own terms (for ``kb show``)."""
    if cond is None:
        return default
    if cond.kind in COMBINATORS:
        joiner = " and " if cond.kind == "all" else " or "
        return "(" + joiner.join(describe_condition(c) for c in cond.children) + ")"
    args = ", ".join(f"{k}={v}" for k, v in cond.args.items())
    return f"{cond.kind}({args})"


def _needs_sense(args: Args, sense: str, what: str) -> None:
    senses = args.ctx.senses
    if senses is not None and sense not in senses:
        raise args.error(f"it watches {what}, but this world does not sense {sense} "
                         f"(it senses: {', '.join(sorted(senses)) or 'nothing'})")


def _needs_signal(args: Args, signal: str, what: str) -> None:
    signals = args.ctx.signals
    if signals is not None and signal not in signals:
        raise args.error(f"it watches {what}, but this segment's primitive reports no {signal!r} "
                         f"(it reports: {', '.join(sorted(signals)) or 'nothing'})")


# ----------------------------------------------------------------------------- the kinds

class _AttractorReached(Check):
    def __init__(self, target: np.ndarray, threshold: float):
        self.tx, self.ty, self.tz = (float(v) for v in target)
        self.threshold = threshold
        self._threshold2 = threshold * threshold
        self.text = f"attractor within {threshold:g} m"

    def __call__(self, obs, signals, command=None):
        x, y, z = obs.position.tolist()
        x, y, z = x - self.tx, y - self.ty, z - self.tz
        return x * x + y * y + z * z <= self._threshold2

    def explain(self, obs, signals, command=None):
        d = math.dist(obs.position.tolist(), (self.tx, self.ty, self.tz))
        return f"attractor at {_closeness(d, self.threshold, 'mm', 1e3)}"


def _attractor_reached(args: Args) -> Check:
    ctx = args.ctx
    if ctx.attractor_position is None:
        raise ctx.error("attractor_reached needs a segment's attractor; a task's stop may watch positions, "
                        "forces, areas or time instead (e.g. position_past)")
    threshold = ctx.threshold if args["threshold"] is None else float(args["threshold"])
    return _AttractorReached(ctx.attractor_position, threshold)


class _ForceCompare(Check):
    """The sensed (or commanded) force, in a fixed frame (``rotation_t``: world -> frame) or the tool's."""

    def __init__(self, rotation_t: np.ndarray | None, tool: bool, axis: int | None, value: float,
                 above: bool, text: str, commanded: bool = False):
        self.rotation_t, self.tool, self.commanded = rotation_t, tool, commanded
        self.axis, self.value, self.above, self.text = axis, value, above, text

    def __call__(self, obs, signals, command=None):
        component = self._component(obs, command)
        return component > self.value if self.above else component < self.value

    def _component(self, obs, command) -> float:
        if self.commanded:        # what the primitive asked for (zero before its first command)
            f = _ZERO3 if command is None else command.force
        else:
            f = obs.force
        if self.tool and obs.orientation is not None:
            f = obs.orientation.T @ f
        elif self.rotation_t is not None:
            f = self.rotation_t @ f
        x, y, z = f.tolist()
        return math.sqrt(x * x + y * y + z * z) if self.axis is None else (x, y, z)[self.axis]

    def explain(self, obs, signals, command=None):
        return f"{self.text}: now {_closeness(self._component(obs, command), self.value, 'N')}"


def _force_compare(above: bool) -> Callable[[Args], Check]:
    def compile_force(args: Args) -> Check:
        axis_name = args["axis"]
        axis = None if axis_name == "norm" else _AXES[axis_name]
        value = float(args["value"])
        tool = args["frame"] == "tool"   # the TCP frame: the world's for a bare end effector
        pose = None if tool else args.frame_pose("frame")
        rotation_t = None if pose is None else pose[:3, :3].T.copy()
        commanded = args["source"] == "command"
        text = f"{'commanded ' if commanded else ''}force {axis_name} {'>' if above else '<'} {value:g} N"
        return _ForceCompare(rotation_t, tool, axis, value, above, text, commanded)
    return compile_force


class _PositionPast(Check):
    def __init__(self, pose: np.ndarray, axis: int, value: float, start: np.ndarray, text: str):
        self.direction = pose[:3, axis].astype(float).copy()
        self.offset = float(self.direction @ pose[:3, 3])
        self.value = value
        self.increasing = self._coordinate(start) < value
        self.text = text

    def _coordinate(self, p) -> float:
        d = self.direction
        return d[0] * p[0] + d[1] * p[1] + d[2] * p[2] - self.offset

    def __call__(self, obs, signals, command=None):
        c = self._coordinate(obs.position)
        return c >= self.value if self.increasing else c <= self.value

    def explain(self, obs, signals, command=None):
        return f"{self.text}: at {_closeness(self._coordinate(obs.position), self.value, 'm')}"


def _position_past(args: Args) -> Check:
    pose = args.frame_pose("object")
    value = float(args["value"])
    frame = args["object"] or "world"
    return _PositionPast(np.eye(4) if pose is None else pose, _AXES[args["axis"]], value,
                         args.ctx.start_position, f"position {args['axis']} in {frame} past {value:g} m")


class _SpeedBelow(Check):
    """The end-effector speed below ``value``, held for ``duration`` s without a break."""

    def __init__(self, value: float, duration: float) -> None:
        self._value2, self.duration = value * value, duration
        self.since: float | None = None
        self.text = f"speed < {value:g} m/s for {duration:g} s"

    def __call__(self, obs, signals, command=None):
        x, y, z = obs.velocity.tolist()
        if x * x + y * y + z * z >= self._value2:
            self.since = None
            return False
        if self.since is None:
            self.since = obs.t
        return obs.t - self.since >= self.duration - 1e-12

    def explain(self, obs, signals, command=None):
        speed = float(np.linalg.norm(obs.velocity))
        held = 0.0 if self.since is None else obs.t - self.since
        return (f"speed {_closeness(speed, math.sqrt(self._value2), 'mm/s', 1e3)}, below it for {held:.3g} s "
                f"of {self.duration:g} s")


def _speed_below(args: Args) -> Check:
    return _SpeedBelow(float(args["value"]), float(args["for"]))


class _Elapsed(Check):
    def __init__(self, t_start: float, seconds: float):
        self.t_end = t_start + seconds
        self.text = f"{seconds:g} s elapsed"

    def __call__(self, obs, signals, command=None):
        return obs.t >= self.t_end - 1e-12

    def explain(self, obs, signals, command=None):
        return f"{self.text}: {max(0.0, self.t_end - obs.t):.3g} s to go"


def _elapsed(args: Args) -> Check:
    return _Elapsed(args.ctx.t_start, float(args["seconds"]))


class _AreaAtLeast(Check):
    def __init__(self, obj: str, value: float, where: str):
        self.obj, self.value, self.where = obj, value, where
        self.text = f"area of {obj} >= {value:g} m^2"

    def __call__(self, obs, signals, command=None):
        state = obs.objects.get(self.obj)
        if state is None or state.area is None:
            raise ConditionError(
                f"{self.where}: area_at_least watches the area of {self.obj!r}, "
                "but this world reports no area for it; use an object of kind 'dough'")
        return state.area >= self.value

    def explain(self, obs, signals, command=None):
        state = obs.objects.get(self.obj)
        area = None if state is None else state.area
        return f"{self.text}: " + ("no area perceived" if area is None else
                                   f"now {_closeness(area, self.value, 'cm^2', 1e4)}")


def _area_at_least(args: Args) -> Check:
    obj = args["object"]
    _needs_sense(args, "area", f"the area of {obj!r}")
    return _AreaAtLeast(obj, float(args["value"]), args.ctx.where)


def _stable_below(args: Args) -> Check:
    value, duration, where = float(args["log_likelihood"]), float(args["for"]), args.ctx.where
    _needs_signal(args, "log_likelihood", "a grasp-stability estimate")

    def unstable(obs, signals, command, v=value):
        if "log_likelihood" not in signals:
            raise ConditionError(f"{where}: stable_below watches a grasp-stability estimate, but this "
                                 "segment's primitive reports no 'log_likelihood'")
        return signals["log_likelihood"] < v

    return _HeldFor(unstable, duration, f"grasp log-likelihood < {value:g} for {duration:g} s")


class _SignalAtLeast(Check):
    """The primitive's signal ``signal`` at least ``value``."""

    def __init__(self, signal: str, value: float, where: str):
        self.signal, self.value, self.where = signal, value, where
        self.text = f"{signal} >= {value:g}"

    def __call__(self, obs, signals, command=None):
        if self.signal not in signals:
            raise ConditionError(f"{self.where}: signal_at_least watches {self.signal!r}, but this segment's "
                                 "primitive reports no such signal")
        return signals[self.signal] >= self.value

    def explain(self, obs, signals, command=None):
        return f"{self.text}: {signals.get(self.signal, float('nan')):g} now"


def _signal_at_least(args: Args) -> Check:
    _needs_signal(args, str(args["signal"]), f"the signal {args['signal']!r}")
    return _SignalAtLeast(str(args["signal"]), float(args["value"]), args.ctx.where)


class _FingertipsTouching(Check):
    """At least ``count`` fingertips in contact, each pressing at least ``force`` N."""

    def __init__(self, count: float, force: float, where: str):
        self.count, self.force, self.where = count, force, where
        self.text = f"{count:g} fingertips touching with >= {force:g} N"

    def _touching(self, obs) -> int:
        if obs.hand is None:
            raise ConditionError(f"{self.where}: fingertips_touching watches a hand's fingertips, but this "
                                 "world has no hand")
        return sum(1 for tip in obs.hand.fingertips.values()
                   if tip.contact and float(np.linalg.norm(tip.force)) >= self.force)

    def __call__(self, obs, signals, command=None):
        return self._touching(obs) >= self.count

    def explain(self, obs, signals, command=None):
        return f"{self.text}: {self._touching(obs)} touching now"


def _fingertips_touching(args: Args) -> Check:
    _needs_sense(args, "contact", "the fingertips' contacts")
    touching = _FingertipsTouching(float(args["count"]), float(args["force"]), args.ctx.where)
    duration = float(args["for"])
    if duration <= 0.0:
        return touching
    return _HeldFor(touching, duration, f"{touching.text} for {duration:g} s")


class _ObjectRaised(Check):
    """The object's frame at least ``height`` above where it was when the segment started."""

    def __init__(self, obj: str, height: float, where: str):
        self.obj, self.height, self.where = obj, height, where
        self.z0: float | None = None            # the object's height at the segment's first tick
        self.text = f"{obj} raised by {height:g} m"

    def _rise(self, obs) -> float:
        state = obs.objects.get(self.obj) if obs.objects else None
        if state is None:
            raise ConditionError(f"{self.where}: object_raised watches {self.obj!r}, which this world does not report")
        z = float(state.pose[2, 3])
        if self.z0 is None:
            self.z0 = z
        return z - self.z0

    def __call__(self, obs, signals, command=None):
        return self._rise(obs) >= self.height

    def explain(self, obs, signals, command=None):
        return f"{self.text}: raised {_closeness(self._rise(obs), self.height, 'mm', 1e3)}"


def _object_raised(args: Args) -> Check:
    if args.frame_pose("object") is None:
        raise args.error("object must name an object of the task, not the world frame", "object")
    return _ObjectRaised(args["object"], float(args["height"]), args.ctx.where)


class _ObjectDropped(Check):
    """The object has left the hand: its frame moved more than ``distance`` relative to the palm
    since ``after`` s into the segment (a slip that let go, or a fall; a lift's lag before that)."""

    def __init__(self, obj: str, distance: float, after: float, where: str):
        self.obj, self.distance, self.after, self.where = obj, distance, after, where
        self.start: np.ndarray | None = None    # the object's origin in the palm frame, ``after`` s in
        self.t0: float | None = None
        self.text = f"{obj} moved {distance:g} m in the hand" + (f" (after {after:g} s)" if after else "")

    def _moved(self, obs) -> float:
        state = obs.objects.get(self.obj) if obs.objects else None
        if state is None:
            raise ConditionError(f"{self.where}: object_dropped watches {self.obj!r}, which this world does not report")
        if obs.hand is None or obs.hand.palm_pose is None:
            raise ConditionError(f"{self.where}: object_dropped watches the object in the hand, but this world "
                                 "reports no palm pose")
        palm = obs.hand.palm_pose
        here = palm[:3, :3].T @ (state.pose[:3, 3] - palm[:3, 3])
        if self.t0 is None:
            self.t0 = obs.t
        if self.start is None:
            if obs.t - self.t0 < self.after - 1e-12:
                return 0.0
            self.start = here
        return float(np.linalg.norm(here - self.start))

    def __call__(self, obs, signals, command=None):
        return self._moved(obs) > self.distance

    def explain(self, obs, signals, command=None):
        return f"{self.text}: moved {self._moved(obs) * 1e3:.1f} mm (limit {self.distance * 1e3:g} mm)"


def _object_dropped(args: Args) -> Check:
    if args.frame_pose("object") is None:
        raise args.error("object must name an object of the task, not the world frame", "object")
    return _ObjectDropped(args["object"], float(args["distance"]), float(args["after"]), args.ctx.where)


_AXIS = choice("x", "y", "z", text="an axis: x, y or z")
_FORCE_ARGS = (
    Arg("axis", choice("x", "y", "z", "norm", text="an axis: x, y, z or norm"), required=True),
    Arg("value", number("a force (N)"), required=True),
    Arg("frame", name("a frame name (world, tool, or an object of the task)"), default="world"),
    Arg("source", choice("sensed", "command"), default="sensed",
        doc="the sensed force (F/T), or the force the primitive commands (before the envelope)"),
)
_ZERO3 = np.zeros(3)
_DURATION = number("a duration >= 0 (s)", minimum=0)

BUILTIN: Mapping[str, ConditionKind] = MappingProxyType({k.name: k for k in (
    ConditionKind("attractor_reached", (Arg("threshold", number("a positive number (m)", above=0)),),
                  "The end effector within threshold (m; default the segment's) of the attractor.",
                  _attractor_reached),
    ConditionKind("force_above", _FORCE_ARGS,
                  "The sensed (source: sensed) or commanded (source: command) force along axis (in frame) "
                  "above value (N).", _force_compare(True)),
    ConditionKind("force_below", _FORCE_ARGS,
                  "The sensed (source: sensed) or commanded (source: command) force along axis (in frame) "
                  "below value (N).", _force_compare(False)),
    ConditionKind("position_past", (Arg("axis", _AXIS, required=True),
                                    Arg("value", number("a number (m)"), required=True),
                                    Arg("object", name("an object name"))),
                  "The end-effector coordinate along axis of object's frame (default the world's) has "
                  "crossed value (m), in the direction it lay from the start.", _position_past),
    ConditionKind("speed_below", (Arg("value", number("a speed >= 0 (m/s)", minimum=0), required=True),
                                  Arg("for", _DURATION, default=0.0)),
                  "The end-effector speed below value (m/s), held for 'for' seconds.", _speed_below),
    ConditionKind("elapsed", (Arg("seconds", number("a positive duration (s)", above=0), required=True),),
                  "At least seconds since the segment (or plan node) started.", _elapsed),
    ConditionKind("area_at_least", (Arg("object", name("an object name"), required=True),
                                    Arg("value", number("a positive area (m^2)", above=0), required=True)),
                  "The perceived area of object (a dough) at least value (m^2).", _area_at_least),
    ConditionKind("fingertips_touching", (Arg("count", number("a number of fingertips >= 1", minimum=1),
                                              required=True),
                                          Arg("force", number("a force >= 0 (N)", minimum=0), default=0.3),
                                          Arg("for", _DURATION, default=0.0)),
                  "At least count of the hand's fingertips in contact, each pressing at least force (N), "
                  "held for 'for' seconds (a closed grasp; 'for': the squeeze has settled).", _fingertips_touching),
    ConditionKind("object_raised", (Arg("object", name("an object name"), required=True),
                                    Arg("height", number("a positive height (m)", above=0), required=True)),
                  "The object's frame at least height (m) above where it was when the segment started "
                  "(a lift that took the object with it).", _object_raised),
    ConditionKind("object_dropped", (Arg("object", name("an object name"), required=True),
                                     Arg("distance", number("a positive distance (m)", above=0), default=0.02),
                                     Arg("after", _DURATION, default=0.0)),
                  "The object moved more than distance (m) in the hand (relative to the palm) since 'after' "
                  "seconds into the segment (default its start): it slipped out or fell.", _object_dropped),
    ConditionKind("signal_at_least", (Arg("signal", name("the name of a signal the primitive reports"),
                                          required=True),
                                      Arg("value", number("a number"), required=True)),
                  "The primitive's reported signal at least value (e.g. an algorithm's 'done' flag reaching 1); "
                  "the segment's primitive must report it.", _signal_at_least),
    ConditionKind("stable_below", (Arg("log_likelihood", number("a log-likelihood (a number)"), required=True),
                                   Arg("for", _DURATION, default=0.0)),
                  "The primitive's grasp-stability log-likelihood below log_likelihood, held for 'for' "
                  "seconds (the grasp predicted unstable).", _stable_below),
)})
