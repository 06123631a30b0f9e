"""Live progress of a run on the terminal: one status line, refreshed a few times a second."""
from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Prints ``message`` at most every ``interval`` wall seconds; in place on a TTY."""

    def __init__(self, stream: TextIO | None = None, interval: float = 0.25, enabled: bool = True):
        self.stream = stream or sys.stderr
        self.interval = interval
        self.enabled = enabled
        self.tty = getattr(self.stream, "isatty", lambda: False)()
        self._last = 0.0
        self._width = 0

    def due(self) -> bool:
        """Cheap check for the hot loop: is it time to print again?"""
        return self.enabled and time.perf_counter() - self._last >= self.interval

    def show(self, message: str) -> None:
        if not self.enabled:
            return
        self._last = time.perf_counter()
        if self.tty:
            pad = max(0, self._width - len(message))
            self.stream.write("\r" + message + " " * pad)
            self._width = len(message)
        else:
            self.stream.write(message + "\n")
        self.stream.flush()

    def line(self, message: str) -> None:
        """A permanent line (an event): ends the in-place status line first."""
        if not self.enabled:
            return
        if self.tty and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0
        self.stream.write(message + "\n")
        self.stream.flush()
