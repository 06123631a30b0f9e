"""Stop conditions: data from the knowledge base, compiled once per segment, checked every tick.

A ``Condition`` (``knowledge.spec``) is resolved against the segment that starts
(its attractor in the world frame, its threshold, the object frames) into a
``Check``: a small object whose ``__call__(obs, signals)`` answers "does it hold now?"
in a few microseconds. ``signals`` are the primitive's internals of the last tick
(e.g. a grasp's log-likelihood), so conditions can watch what a controller estimates.

Semantics (documented in the README's spec reference):
- ``attractor_reached``: end-effector distance to the attractor position <= threshold.
- ``force_above`` / ``force_below``: the sensed force component along ``axis``
  (x|y|z, or ``norm``) in ``frame`` (``world`` or an object's name) is above/below ``value``.
- ``position_past``: the end-effector coordinate along ``axis`` of ``object``'s frame
  (default world) has crossed ``value`` in the direction it lay from the start.
- ``speed_below``: end-effector speed below ``value`` held for ``for`` seconds (default 0).
- ``elapsed``: at least ``seconds`` since the segment (or task) started.
- ``area_at_least``: the object's reported area is at least ``value`` (m^2).
- ``stable_below``: the primitive's ``log_likelihood`` signal below the given value,
  held for ``for`` seconds (a grasp predicted unstable).
- ``all`` / ``any``: every / some child holds (all children are evaluated every tick,
  so held-for timers stay correct).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from knowexec.executive.errors import SetupError
from knowexec.knowledge.spec import Condition
from knowexec.world.interface import Observation

_AXES = {"x": 0, "y": 1, "z": 2}


class ConditionError(SetupError):
    """A condition that cannot be resolved for this segment (names the condition and the fix)."""


@dataclass(frozen=True)
class ConditionContext:
    """What a condition is resolved against when its segment starts."""

    t_start: float                   # s, when the segment (or task) started
    attractor_position: np.ndarray | None  # (3,) the segment's attractor (world); None for a task
    threshold: float                 # the segment's reaching threshold (m)
    object_poses: Mapping[str, np.ndarray]  # 4x4 world poses of the known objects
    start_position: np.ndarray       # (3,) end-effector position when the segment starts
    where: str = "condition"         # for messages: e.g. "task drawer_opening, segment 1.0, stop"


class Check:
    """A compiled condition. ``__call__`` returns True when it holds; ``describe`` says what it is."""

    text: str = ""

    def __call__(self, obs: Observation, signals: Mapping[str, float]) -> bool:  # pragma: no cover
        raise NotImplementedError

    def describe(self) -> str:
        return self.text


class _AttractorReached(Check):
    def __init__(self, target: np.ndarray, threshold: float):
        self.tx, self.ty, self.tz = (float(v) for v in target)
        self.threshold = threshold
        self.text = f"attractor within {threshold:g} m"

    def __call__(self, obs, signals):
        p = obs.position
        return math.dist((p[0], p[1], p[2]), (self.tx, self.ty, self.tz)) <= self.threshold


class _ForceCompare(Check):
    def __init__(self, rotation: np.ndarray | None, axis: int | None, value: float, above: bool, text: str):
        self.rotation_t = None if rotation is None else rotation.T.copy()  # world -> frame
        self.axis, self.value, self.above, self.text = axis, value, above, text

    def __call__(self, obs, signals):
        f = obs.force if self.rotation_t is None else self.rotation_t @ obs.force
        component = math.hypot(f[0], f[1], f[2]) if self.axis is None else f[self.axis]
        return component > self.value if self.above else component < self.value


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

    def __call__(self, obs, signals):
        c = self._coordinate(obs.position)
        return c >= self.value if self.increasing else c <= self.value


class _HeldFor(Check):
    """Holds once ``predicate`` has been true for ``duration`` seconds without a break."""

    def __init__(self, predicate, duration: float, text: str):
        self.predicate, self.duration, self.text = predicate, duration, text
        self.since: float | None = None

    def __call__(self, obs, signals):
        if not self.predicate(obs, signals):
            self.since = None
            return False
        if self.since is None:
            self.since = obs.t
        return obs.t - self.since >= self.duration - 1e-12


class _Elapsed(Check):
    def __init__(self, t_start: float, seconds: float):
        self.t_end = t_start + seconds
        self.text = f"{seconds:g} s elapsed"

    def __call__(self, obs, signals):
        return obs.t >= self.t_end - 1e-12


class _AreaAtLeast(Check):
    def __init__(self, obj: str, value: float, where: str):
        self.obj, self.value, self.where = obj, value, where
        self.text = f"area of {obj} >= {value:g} m^2"

    def __call__(self, obs, signals):
        state = obs.objects.get(self.obj)
        if state is None or state.area is None:
            raise ConditionError(
                f"{self.where}: area_at_least watches the area of {self.obj!r}, "
                "but this world reports no area for it; use an object of kind 'dough'")
        return state.area >= self.value


class _Combine(Check):
    def __init__(self, children: list[Check], every: bool):
        self.children, self.every = children, every
        joiner = " and " if every else " or "
        self.text = "(" + joiner.join(c.describe() for c in children) + ")"

    def __call__(self, obs, signals):
        results = [c(obs, signals) for c in self.children]  # evaluate all: timers stay right
        return all(results) if self.every else any(results)


def _number(cond: Condition, key: str, ctx: ConditionContext, default: float | None = None) -> float:
    value = cond.args.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConditionError(f"{ctx.where}: {cond.kind}.{key} must be a number, got {value!r}")
    return float(value)


def _axis(cond: Condition, ctx: ConditionContext, allow_norm: bool) -> int | None:
    axis = str(cond.args.get("axis", "norm" if allow_norm else "x"))
    if allow_norm and axis == "norm":
        return None
    if axis not in _AXES:
        choices = "x, y, z" + (" or norm" if allow_norm else "")
        raise ConditionError(f"{ctx.where}: {cond.kind}.axis must be {choices}, got {axis!r}")
    return _AXES[axis]


def _frame_pose(name: str | None, ctx: ConditionContext, cond: Condition, key: str) -> np.ndarray | None:
    if name in (None, "world"):
        return None
    if name not in ctx.object_poses:
        known = ", ".join(["world", *ctx.object_poses]) or "world"
        raise ConditionError(
            f"{ctx.where}: {cond.kind}.{key} names {name!r}, which is not an object of this task "
            f"(known frames: {known})")
    return np.asarray(ctx.object_poses[name], dtype=float)


def compile_condition(cond: Condition, ctx: ConditionContext) -> Check:
    """Resolve ``cond`` against the segment that starts; raises ConditionError with a fix."""
    kind = cond.kind
    if kind in ("all", "any"):
        if not cond.children:
            raise ConditionError(f"{ctx.where}: '{kind}' needs a non-empty list of conditions")
        return _Combine([compile_condition(c, ctx) for c in cond.children], every=kind == "all")
    if kind == "attractor_reached":
        if ctx.attractor_position is None:
            raise ConditionError(f"{ctx.where}: attractor_reached needs a segment's attractor; a task's stop "
                                 "may watch positions, forces, areas or time instead (e.g. position_past)")
        threshold = _number(cond, "threshold", ctx, default=ctx.threshold)
        return _AttractorReached(ctx.attractor_position, threshold)
    if kind in ("force_above", "force_below"):
        axis = _axis(cond, ctx, allow_norm=True)
        value = _number(cond, "value", ctx)
        frame = cond.args.get("frame", "world")
        if frame == "tool":
            frame = None  # the 1-D end effector keeps the world orientation; see README
        pose = _frame_pose(frame, ctx, cond, "frame")
        rotation = None if pose is None else pose[:3, :3]
        above = kind == "force_above"
        text = f"force {cond.args.get('axis', 'norm')} {'>' if above else '<'} {value:g} N"
        return _ForceCompare(rotation, axis, value, above, text)
    if kind == "position_past":
        axis = _axis(cond, ctx, allow_norm=False)
        value = _number(cond, "value", ctx)
        pose = _frame_pose(cond.args.get("object"), ctx, cond, "object")
        pose = np.eye(4) if pose is None else pose
        frame = cond.args.get("object", "world")
        return _PositionPast(pose, axis, value, ctx.start_position,
                             f"position {cond.args.get('axis', 'x')} in {frame} past {value:g} m")
    if kind == "speed_below":
        value = _number(cond, "value", ctx)
        duration = _number(cond, "for", ctx, default=0.0)

        def slow(obs, signals, v=value):
            u = obs.velocity
            return math.hypot(u[0], u[1], u[2]) < v

        return _HeldFor(slow, duration, f"speed < {value:g} m/s for {duration:g} s")
    if kind == "elapsed":
        return _Elapsed(ctx.t_start, _number(cond, "seconds", ctx))
    if kind == "area_at_least":
        obj = cond.args.get("object")
        if not isinstance(obj, str):
            raise ConditionError(f"{ctx.where}: area_at_least.object must name an object")
        return _AreaAtLeast(obj, _number(cond, "value", ctx), ctx.where)
    if kind == "stable_below":
        value = _number(cond, "log_likelihood", ctx)
        duration = _number(cond, "for", ctx, default=0.0)
        where = ctx.where

        def unstable(obs, signals, v=value):
            if "log_likelihood" not in signals:
                raise ConditionError(
                    f"{where}: stable_below watches a grasp-stability estimate, but this "
                    "segment's primitive reports no 'log_likelihood'")
            return signals["log_likelihood"] < v

        return _HeldFor(unstable, duration,
                        f"grasp log-likelihood < {value:g} for {duration:g} s")
    raise ConditionError(f"{ctx.where}: unknown condition {kind!r}")


def default_stop() -> Condition:
    """The segment stop when the spec gives none: the attractor within the segment's threshold."""
    return Condition("attractor_reached")
