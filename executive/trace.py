"""The trace of a run: every tick's time, state, command and controller internals, plus events.

Recording is one tuple append per tick (the hot loop stays cheap); columns are named per
segment, because each primitive reports its own internals. ``write`` produces open
formats: ``trace.csv`` (one row per tick, the union of all columns, empty where a
segment has no such column) and ``events.jsonl`` (one JSON object per event).
"""
from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

#: Columns every tick has, in this order, before the world truth and the primitive internals.
BASE_COLUMNS = (
    "t", "cycle", "segment",
    "pos_x", "pos_y", "pos_z", "vel_x", "vel_y", "vel_z",
    "force_x", "force_y", "force_z", "cmd_x", "cmd_y", "cmd_z",
)


@dataclass
class SegmentTrace:
    """The rows of one segment run; ``columns`` name the tuple entries of ``rows``."""

    cycle: int
    segment_id: float
    columns: tuple[str, ...]
    rows: list[tuple] = field(default_factory=list)


@dataclass(frozen=True)
class Event:
    t: float
    kind: str          # task_started | segment_started | segment_ended | task_ended | fault | ...
    message: str
    data: dict[str, Any] = field(default_factory=dict)


class Trace:
    def __init__(self) -> None:
        self.segments: list[SegmentTrace] = []
        self.events: list[Event] = []

    def begin_segment(self, cycle: int, segment_id: float, extra_columns: Iterable[str]) -> SegmentTrace:
        seg = SegmentTrace(cycle, segment_id, BASE_COLUMNS + tuple(extra_columns))
        self.segments.append(seg)
        return seg

    def event(self, t: float, kind: str, message: str, **data: Any) -> Event:
        ev = Event(t, kind, message, data)
        self.events.append(ev)
        return ev

    @property
    def ticks(self) -> int:
        return sum(len(s.rows) for s in self.segments)

    def columns(self) -> list[str]:
        """The union of all segments' columns, base columns first, then in first-seen order."""
        seen: dict[str, None] = {}
        for s in self.segments:
            seen.update(dict.fromkeys(s.columns))
        return list(seen) if seen else list(BASE_COLUMNS)

    def table(self) -> tuple[list[str], np.ndarray]:
        """All ticks as one float array (NaN where a segment lacks a column)."""
        names = self.columns()
        index = {n: i for i, n in enumerate(names)}
        out = np.full((self.ticks, len(names)), np.nan)
        row = 0
        for s in self.segments:
            if not s.rows:
                continue
            block = np.asarray(s.rows, dtype=float)
            cols = [index[c] for c in s.columns]
            out[row:row + len(block)][:, cols] = block
            row += len(block)
        return names, out

    def write(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        names, data = self.table()
        with open(folder / "trace.csv", "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(names)
            for r in data:
                writer.writerow(["" if math.isnan(v) else repr(float(v)) for v in r])
        with open(folder / "events.jsonl", "w") as fh:
            for ev in self.events:
                fh.write(json.dumps({"t": ev.t, "kind": ev.kind, "message": ev.message, **ev.data},
                                    default=_jsonable) + "\n")


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    return str(value)


def read_trace_csv(path: Path) -> tuple[list[str], np.ndarray]:
    """Read a ``trace.csv`` back (empty cells become NaN)."""
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        names = next(reader)
        rows = [[float(v) if v else math.nan for v in r] for r in reader]
    return names, np.asarray(rows, dtype=float).reshape(-1, len(names))
