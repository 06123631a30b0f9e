"""Errors a user can cause, each with a message that says what to fix.

``SpecError`` points into a file (file, line, field, what was expected);
``KnowledgeError`` is everything else a user can get wrong with the knowledge base
(an unknown task, an endpoint that does not answer, a store in use, ...).
"""
from __future__ import annotations

from pathlib import Path
from typing import Any

_NOTHING: Any = object()

#: Most problems one SpecError's message lists (all of them stay in ``others``).
MAX_SHOWN = 100


def _show(value: Any, limit: int = 60) -> str:
    """A short, readable rendering of an offending value."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class SpecError(Exception):
    """A problem inside a spec or model file.

    ``str()`` reads ``drawer.yaml:12: field 'segments[0].threshold': expected a positive
    number, got 'abc'``. ``problem`` replaces the ``expected ..., got ...`` part when the
    message is not of that shape (e.g. an unknown key). ``others`` holds further problems
    found in the same pass (shown after the first one, up to ``MAX_SHOWN`` lines in all).
    """

    def __init__(
        self,
        file: str | Path | None,
        line: int | None,
        field: str | None,
        expected: str,
        got: Any = _NOTHING,
        *,
        problem: str | None = None,
        others: tuple["SpecError", ...] = (),
    ) -> None:
        self.file = str(file) if file is not None else None
        self.line = line
        self.field = field
        self.expected = expected
        self.got = None if got is _NOTHING else got
        self.has_got = got is not _NOTHING
        self.problem = problem
        self.others = tuple(others)
        super().__init__(self._first_line())

    def _first_line(self) -> str:
        where = self.file or "<spec>"
        if self.line is not None:
            where += f":{self.line}"
        what = self.problem or (
            f"expected {self.expected}" + (f", got {_show(self.got)}" if self.has_got else "")
        )
        return f"{where}: field '{self.field}': {what}" if self.field else f"{where}: {what}"

    def __str__(self) -> str:
        lines = [self._first_line()]
        lines += [o._first_line() for o in self.others[:MAX_SHOWN - 1]]
        if len(self.others) >= MAX_SHOWN:
            lines.append(f"... and {len(self.others) - MAX_SHOWN + 1} more problem(s) in the same file(s)")
        return "\n".join(lines)

    def with_others(self, others: list["SpecError"]) -> "SpecError":
        """This error with more problems attached (for one message listing them all)."""
        return SpecError(self.file, self.line, self.field, self.expected,
                         self.got if self.has_got else _NOTHING,
                         problem=self.problem, others=tuple(others))


class KnowledgeError(Exception):
    """A user error outside a file: unknown task, unreachable endpoint, store in use, ..."""

    def __init__(self, message: str, hint: str | None = None) -> None:
        self.message = message
        self.hint = hint
        super().__init__(message if not hint else f"{message}\n  hint: {hint}")
