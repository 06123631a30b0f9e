"""The safety envelope the executive enforces around every primitive (a task's ``limits:``).

``limits: {force: F, speed: V, for: T}`` (SPEC-FORMAT, "Limits"):

* every commanded force (N, norm of ``Command.force``) is saturated at F and every
  commanded speed (m/s, norm of ``Command.velocity``, for primitives that command one) at
  V, keeping the direction;
* a commanded force (what the primitive asked for, before saturation) or a sensed force
  (``Observation.force``) above F for longer than T seconds is a violation: the segment ends
  as ``safety_stop`` with the reason, and the runner leaves the robot holding still.

The envelope sits between the primitive and the robot's adapter, so on an arm it bounds
the Cartesian force before the impedance controller turns it into joint torques.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from knowexec.knowledge.spec import Limits


@dataclass
class _OverTimer:
    """How long a quantity has been above its limit without a break."""

    since: float | None = None

    def update(self, above: bool, t: float) -> float:
        if not above:
            self.since = None
            return 0.0
        if self.since is None:
            self.since = t
        return t - self.since


def _norm3(v: Any) -> float:
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


class Guard:
    """A primitive inside the envelope: same life cycle, commands saturated, violations noted.

    ``requested`` is the primitive's last command as it asked for it; ``violation`` is None
    or the reason the envelope was broken."""

    def __init__(self, inner: Any, limits: Limits, where: str = "") -> None:
        self.inner = inner
        self.name = inner.name
        self.limits = limits
        self.where = where
        self._force = math.inf if limits.force is None else float(limits.force)
        self._speed = math.inf if limits.speed is None else float(limits.speed)
        self._for = float(limits.duration)
        self.requested: Any = None
        self.violation: str | None = None
        self.saturated_ticks = 0

    def initialise(self, obs: Any) -> None:
        self._commanded, self._sensed = _OverTimer(), _OverTimer()
        self.requested, self.violation, self.saturated_ticks = None, None, 0
        self.inner.initialise(obs)

    def update(self, obs: Any) -> Any:
        cmd = self.inner.update(obs)
        self.requested = cmd
        f_cmd = _norm3(cmd.force)
        f_sensed = _norm3(obs.force)
        limit = self._force
        over_cmd = self._commanded.update(f_cmd > limit, obs.t)
        over_sensed = self._sensed.update(f_sensed > limit, obs.t)
        if over_cmd >= self._for - 1e-12 and f_cmd > limit:
            self.violation = (f"safety envelope: commanded force {f_cmd:.1f} N above the limit {limit:g} N "
                              f"for {over_cmd:g} s (limit for {self._for:g} s)")
        elif over_sensed >= self._for - 1e-12 and f_sensed > limit:
            self.violation = (f"safety envelope: sensed force {f_sensed:.1f} N above the limit {limit:g} N "
                              f"for {over_sensed:g} s (limit for {self._for:g} s)")
        changes: dict[str, Any] = {}
        if f_cmd > limit:
            changes["force"] = cmd.force * (limit / f_cmd)
        velocity = getattr(cmd, "velocity", None)
        if velocity is not None:
            speed = _norm3(velocity)
            if speed > self._speed:
                changes["velocity"] = velocity * (self._speed / speed)
        if changes:
            self.saturated_ticks += 1
            return replace(cmd, **changes)
        return cmd

    def internals(self) -> dict[str, float]:
        return self.inner.internals()

    def terminate(self, status: str) -> None:
        self.inner.terminate(status)


def hold_still(world: Any, seconds: float) -> int:
    """Step ``world`` with its hold command (zero motion, gravity compensated) for ``seconds``;
    returns the ticks stepped. Used after a safety stop so the robot is left at rest."""
    ticks = int(round(seconds / world.dt))
    for _ in range(ticks):
        world.step(world.hold_command(world.observe()))
    return ticks
