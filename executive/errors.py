"""Errors a user can cause when a task is set up: each names the task, segment or field and the fix."""
from __future__ import annotations


class SetupError(ValueError):
    """The task cannot start as specified; the CLI prints it in one line and exits with 2.

    ``field`` is the spec field at fault, relative to the segment (``parameters.gamma``,
    ``stop``) or the task (``world``, ``plan.repeat_until.stop``) the message names, and
    ``detail`` the message without its "task ..., segment ...:" prefix: the preflight turns
    both into a ``SpecError`` naming the file, line and field."""

    def __init__(self, message: str, *, field: str | None = None, detail: str | None = None) -> None:
        super().__init__(message)
        self.field = field
        self.detail = detail if detail is not None else message
