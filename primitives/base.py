"""The life cycle every primitive follows (after py_trees' behaviours).

The executive builds a primitive from its resolved segment spec, calls ``initialise``
once with the first observation, ``update`` every control tick, and ``terminate`` once
with the final status. A primitive never queries the knowledge base and never decides
when it is done: stop conditions are data, evaluated by the executive.
"""
from __future__ import annotations

from typing import Protocol

from knowexec.world.interface import Command, Observation


class Primitive(Protocol):
    name: str

    def initialise(self, obs: Observation) -> None:
        """Reset internal state at the start of a segment."""

    def update(self, obs: Observation) -> Command:
        """One control tick: the command for the next world step."""

    def internals(self) -> dict[str, float]:
        """Controller internals of the last tick (for the trace and plots), flat floats."""

    def terminate(self, status: str) -> None:
        """Called once when the segment ends (succeeded | failed | timed_out | halted)."""
