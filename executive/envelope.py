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
from dataclasses import replace
from typing import Any

from knowexec.knowledge.spec import Limits


def _norm3(v: Any) -> float:
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


class Guard:
    """A primitive inside the envelope: same life cycle, commands saturated, violations noted.

    ``requested`` is the primitive's last command as it asked for it; ``violation`` is None
    or the reason the envelope was broken."""

    def __init__(self, inner: Any, limits: Limits) -> None:
        self.inner = inner
        self.name = inner.name
        self.limits = limits
        self._force = math.inf if limits.force is None else float(limits.force)
        self._speed = math.inf if limits.speed is None else float(limits.speed)
        self._for = float(limits.duration)
        self.requested: Any = None
        self.violation: str | None = None
        self.saturated_ticks = 0

    def initialise(self, obs: Any) -> None:
        self._cmd_since: float | None = None      # since when the commanded force is above the limit
        self._sensed_since: float | None = None   # ... the sensed force
        self.requested, self.violation, self.saturated_ticks = None, None, 0
        self.inner.initialise(obs)

    def update(self, obs: Any) -> Any:
        cmd = self.inner.update(obs)
        self.requested = cmd
        limit, t = self._force, obs.t
        f_cmd, f_sensed = _norm3(cmd.force), _norm3(obs.force)
        if f_cmd > limit:
            if self._cmd_since is None:
                self._cmd_since = t
            if t - self._cmd_since >= self._for - 1e-12:
                self.violation = self._reason("commanded", f_cmd, t - self._cmd_since)
        else:
            self._cmd_since = None
        if f_sensed > limit:
            if self._sensed_since is None:
                self._sensed_since = t
            if self.violation is None and t - self._sensed_since >= self._for - 1e-12:
                self.violation = self._reason("sensed", f_sensed, t - self._sensed_since)
        else:
            self._sensed_since = None
        velocity = cmd.velocity
        speed = 0.0 if velocity is None else _norm3(velocity)
        if f_cmd <= limit and speed <= self._speed:
            return cmd
        self.saturated_ticks += 1
        changes: dict[str, Any] = {}
        if f_cmd > limit:
            changes["force"] = cmd.force * (limit / f_cmd)
        if speed > self._speed:
            changes["velocity"] = velocity * (self._speed / speed)
        return replace(cmd, **changes)

    def _reason(self, which: str, force: float, held: float) -> str:
        return (f"safety envelope: {which} force {force:.1f} N above the limit {self._force:g} N "
                f"for {held:g} s (limit for {self._for:g} s)")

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
