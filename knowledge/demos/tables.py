"""Delimited text tables as written (header, data lines and their file line numbers), read
into numbers with errors that point at the line and column, and written back exactly
(floats with ``repr``, so a write/read round trip is bit-exact)."""
from __future__ import annotations

import csv
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .format import DemonstrationError


_LINE_END = re.compile(r"\r\n|\r|\n")


@dataclass
class _Table:
    """A delimited text table: its header cells and its data lines, as written."""

    path: Path
    header: list[str]
    header_line: int          # 1-based
    delim: str
    body: list[str]           # the data lines (blank and comment lines dropped)
    lines: list[int]          # 1-based file line of each data line
    _rows: list[list[str]] | None = None

    def rows(self) -> list[list[str]]:
        """Every data line's cells, stripped (each line parsed on its own with the csv module,
        once: a quote never joins two lines)."""
        if self._rows is None:
            self._rows = [[c.strip() for c in _cells(s, self.delim, self.path, n)]
                          for s, n in zip(self.body, self.lines)]
        return self._rows

    def cell(self, i: int, j: int) -> str:
        """Row i, column j, as written."""
        return self.rows()[i][j] if self._rows is not None else \
            _cells(self.body[i], self.delim, self.path, self.lines[i])[j].strip()


def _cells(line: str, delim: str, path: Path, line_no: int) -> list[str]:
    """The cells of one line (csv quoting); a line the csv module refuses is an error at it."""
    try:
        return next(csv.reader([line], delimiter=delim), [])
    except csv.Error as exc:
        raise DemonstrationError(path, f"cannot be split into cells: {exc}", line=line_no,
                                 hint="write one value per cell, separated by the delimiter,"
                                 " without quotes") from None


def _read_text(path: Path, what: str) -> str:
    if not path.exists():
        raise DemonstrationError(path, f"{what} not found")
    if not path.is_file():
        raise DemonstrationError(path, f"expected a {what} file, found a folder")
    try:
        return path.read_bytes().decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DemonstrationError(path, f"not UTF-8 text (byte {exc.start})",
                                 hint="save the file as UTF-8 CSV") from None
    except OSError as exc:
        raise DemonstrationError(path, f"cannot be read: {exc.strerror or exc}") from None


def _read_table(path: Path, what: str, example: str) -> _Table:
    """The first line that is not blank or a ``#`` comment is the header; the delimiter is
    the header's first of ``,`` ``;`` tab; later blank and ``#`` lines are skipped. A row
    with another number of cells than the header is an error."""
    text = _read_text(path, what)
    lines = _LINE_END.split(text)            # \n, \r\n, or a lone \r (old Mac files)
    keep = [i for i, s in enumerate(lines) if s.strip() and not s.lstrip().startswith("#")]
    if not keep:
        raise DemonstrationError(path, "the file is empty", hint=f"expected a header line"
                                 f" naming the columns (e.g. '{example}') and one row per sample")
    start = keep[0]
    head = lines[start]
    delim = next((d for d in (",", ";", "\t") if d in head), ",")
    header = [c.strip() for c in _cells(head, delim, path, start + 1)]
    body = [lines[i] for i in keep[1:]]
    table = _Table(path, header, start + 1, delim, body, [i + 1 for i in keep[1:]])
    if not body:
        raise DemonstrationError(path, "no data rows after the header", line=start + 1,
                                 hint="add one row per sample below the header")
    n = len(header) - 1
    for i, s in enumerate(body):
        if s.count(delim) != n or '"' in s:        # maybe ragged: ask the csv module
            cells = _cells(s, delim, path, table.lines[i])
            if len(cells) != len(header):
                raise DemonstrationError(path, f"{len(cells)} cells, but the header (line"
                                         f" {start + 1}) names {len(header)} columns",
                                         line=table.lines[i], hint="every row needs one value"
                                         f" per column, separated by {delim!r}")
    return table


def _numbers(table: _Table, cols: Sequence[int]) -> list[np.ndarray]:
    """Columns ``cols`` as floats; a non-numeric, empty or non-finite cell is an error at
    its line (the first in file order)."""
    try:   # fast path (numpy's parser); on any trouble, find the culprit cell by cell
        if any('"' in s for s in table.body):    # numpy lets a quote run on into the next line
            raise ValueError("quoted cells")
        arr = np.loadtxt(table.body, delimiter=table.delim, usecols=list(cols), ndmin=2,
                         dtype=float, comments=None)
        if arr.shape[0] != len(table.body):
            raise ValueError("rows lost")
        values = [arr[:, k] for k in range(len(cols))]
    except ValueError:
        values = [_numbers_slow(table, j) for j in cols]
    bad = [~np.isfinite(v) for v in values]
    if any(b.any() for b in bad):
        i = min(int(np.argmax(b)) for b in bad if b.any())
        k = next(k for k, b in enumerate(bad) if b[i])
        raise DemonstrationError(table.path, f"value {table.cell(i, cols[k])!r} is not a finite"
                                 " number", line=table.lines[i], column=table.header[cols[k]],
                                 hint="fill the missing value or drop the row")
    return values


def _numbers_slow(table: _Table, j: int) -> np.ndarray:
    col = [r[j] for r in table.rows()]
    try:
        return np.array(col, dtype=float)
    except ValueError:
        for i, s in enumerate(col):
            try:
                float(s)
            except ValueError:
                problem = "empty cell" if not s else f"value {s!r} is not a number"
                raise DemonstrationError(table.path, problem, line=table.lines[i],
                                         column=table.header[j], hint="every cell must be a"
                                         " number (decimal point '.')") from None
        raise  # pragma: no cover - numpy and float() disagree


def _table_err(table: _Table) -> Any:
    def err(problem: str, i: int | None, column: str | None, hint: str | None):
        line = table.header_line if i is None else table.lines[i]
        return DemonstrationError(table.path, problem, line=line, column=column, hint=hint)
    return err


def _format_rows(columns: Sequence[np.ndarray | list[str]]) -> str:
    """CSV rows from columns: float arrays written with ``repr`` (exact), strings as given."""
    if all(isinstance(c, np.ndarray) for c in columns):
        rows = np.column_stack([np.asarray(c, dtype=float) for c in columns]).tolist()
        return "".join([",".join(map(repr, row)) + "\n" for row in rows])
    cells = [list(map(repr, c.astype(float).tolist())) if isinstance(c, np.ndarray) else c
             for c in columns]
    return "".join(line + "\n" for line in map(",".join, zip(*cells)))
