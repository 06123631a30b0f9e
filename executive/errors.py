"""Errors a user can cause when a task is set up: each names the task, segment or field and the fix."""
from __future__ import annotations


class SetupError(ValueError):
    """The task cannot start as specified; the CLI prints it in one line and exits with 2."""
