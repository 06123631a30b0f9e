"""Column names and units of a user's recording: aliases (``time``, ``pos_x``, ``tau_x``,
quaternions ``qw, qx, qy, qz``), unit tokens in the header (``x [mm]``, ``roll_deg``) and
their factors to SI, and the header parsing that maps columns to channels."""
from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from .format import DemonstrationError
from .tables import _Table


#: Column-name aliases (after lower-casing; spaces and hyphens read as "_").
_ALIASES: Mapping[str, str] = MappingProxyType({
    **{a: "t" for a in ("t", "time", "timestamp", "stamp")},
    **{a: c for c in "xyz" for a in (c, f"p{c}", f"p_{c}", f"pos_{c}", f"position_{c}")},
    **{c: c for c in ("roll", "pitch", "yaw")},
    **{a: f"f{c}" for c in "xyz" for a in (f"f{c}", f"f_{c}", f"force_{c}")},
    **{a: f"t{c}" for c in "xyz" for a in (f"t{c}", f"tau_{c}", f"tau{c}", f"torque_{c}",
                                            f"m{c}", f"m_{c}", f"moment_{c}")},
    **{a: f"q{c}" for c in "wxyz" for a in (f"q{c}", f"q_{c}", f"quat_{c}", f"quaternion_{c}")},
})
QUATERNION = ("qw", "qx", "qy", "qz")

#: Normalised unit token -> (dimension, factor to SI).
_UNITS: Mapping[str, tuple[str, float]] = MappingProxyType({
    **{u: ("time", 1.0) for u in ("s", "sec", "second", "seconds")},
    **{u: ("time", 1e-3) for u in ("ms", "msec", "millisecond", "milliseconds")},
    **{u: ("length", 1.0) for u in ("m", "meter", "meters", "metre", "metres")},
    **{u: ("length", 1e-3) for u in ("mm", "millimeter", "millimeters", "millimetre", "millimetres")},
    **{u: ("length", 1e-2) for u in ("cm", "centimeter", "centimeters", "centimetre", "centimetres")},
    **{u: ("angle", 1.0) for u in ("rad", "radian", "radians")},
    **{u: ("angle", math.pi / 180) for u in ("deg", "degree", "degrees", "°")},
    **{u: ("force", 1.0) for u in ("n", "newton", "newtons")},
    "nm": ("torque", 1.0), "nmm": ("torque", 1e-3),
    "1": ("none", 1.0), "-": ("none", 1.0),
})
_ACCEPTED = {"time": "s, ms", "length": "m, mm, cm", "angle": "rad, deg", "force": "N",
             "torque": "N·m (Nm), N·mm (Nmm)", "none": "1 (or no unit)"}
_DIMENSION: Mapping[str, str] = MappingProxyType({
    "t": "time", **{c: "length" for c in "xyz"}, **{c: "angle" for c in ("roll", "pitch", "yaw")},
    **{f"f{c}": "force" for c in "xyz"}, **{f"t{c}": "torque" for c in "xyz"},
    **{q: "none" for q in QUATERNION}})
_DIM_NAME = {"time": "a time", "length": "a position", "angle": "an angle", "force": "a force",
             "torque": "a torque", "none": "dimensionless"}
_DIM_WORD = {"time": "a time", "length": "a length", "angle": "an angle", "force": "a force",
             "torque": "a torque", "none": "a dimensionless"}


def _unit_key(unit: str) -> str:
    return re.sub(r"[\s·⋅*.×]+", "", unit.strip().lower())


def _norm_name(name: str) -> str:
    return re.sub(r"[\s\-]+", "_", name.strip().lower())


_BRACKET = re.compile(r"^(?P<name>.*?)\s*[\[(](?P<unit>[^\])]*)[\])]\s*$")


@dataclass(frozen=True)
class _Column:
    index: int
    header: str                 # as written
    channel: str | None         # "t", a channel, a quaternion part, or None (not read)
    unit: str | None            # as written; None when unlabelled
    near_miss: str | None = None  # "x with unit 'in'" for an unread column that nearly matched


def _parse_header_cell(j: int, cell: str, table: _Table) -> _Column:
    m = _BRACKET.match(cell)
    if m:
        name, unit = _norm_name(m["name"]), m["unit"].strip()
        channel = _ALIASES.get(name)
        if channel is None:
            return _Column(j, cell, None, unit or None)
        if not unit:
            return _Column(j, cell, channel, None)
        _check_unit(channel, unit, cell, table)
        return _Column(j, cell, channel, unit)
    raw = cell.strip().lower()
    if _norm_name(raw) in _ALIASES:
        return _Column(j, cell, _ALIASES[_norm_name(raw)], None)
    near = None
    for i, ch in enumerate(raw):
        if ch != "_":
            continue
        channel = _ALIASES.get(_norm_name(raw[:i]))
        if channel is None:
            continue
        unit = cell.strip()[i + 1:]
        if _unit_key(unit) in _UNITS:
            _check_unit(channel, unit, cell, table)
            return _Column(j, cell, channel, unit)
        near = near or f"{channel} with unit {unit!r}, which is not accepted" \
                       f" (use {_ACCEPTED[_DIMENSION[channel]]})"
    return _Column(j, cell, None, None, near)


def _check_unit(channel: str, unit: str, cell: str, table: _Table) -> None:
    dim = _DIMENSION[channel]
    known = _UNITS.get(_unit_key(unit))
    example = f"{channel} [{_ACCEPTED[dim].split(',')[0].split(' ')[0]}]"
    if known is None:
        raise DemonstrationError(table.path, f"unknown unit {unit!r} for {channel} ("
                                 f"{_DIM_NAME[dim]})", line=table.header_line, column=cell,
                                 hint=f"accepted units: {_ACCEPTED[dim]}, e.g. '{example}';"
                                 " the values are converted to SI")
    if known[0] != dim:
        raise DemonstrationError(table.path, f"{channel} is {_DIM_NAME[dim]} but {unit!r} is"
                                 f" {_DIM_WORD[known[0]]} unit",
                                 line=table.header_line, column=cell,
                                 hint=f"label the column in {_ACCEPTED[dim]}, e.g. '{example}',"
                                 " or check that the column is the one you meant")


def _map_columns(table: _Table) -> tuple[dict[str, _Column], list[_Column]]:
    """channel -> column, and the columns not read."""
    used: dict[str, _Column] = {}
    unread: list[_Column] = []
    for j, cell in enumerate(table.header):
        col = _parse_header_cell(j, cell, table)
        if col.channel is None:
            unread.append(col)
            continue
        if col.channel in used:
            raise DemonstrationError(table.path, f"columns {used[col.channel].header!r} and"
                                     f" {cell!r} both give {col.channel}",
                                     line=table.header_line, column=cell, hint="keep one of them")
        used[col.channel] = col
    return used, unread


def _missing_error(table: _Table, missing: list[str], unread: list[_Column]) -> DemonstrationError:
    found = ", ".join(repr(h) for h in table.header)
    notes = [f"{c.header!r} looks like {c.near_miss}" for c in unread if c.near_miss]
    if any(_norm_name(c.header) in ("rx", "ry", "rz") for c in unread):
        notes.append("'rx', 'ry', 'rz' are not read as orientation (they are often a rotation"
                     " vector): give roll, pitch, yaw or qw, qx, qy, qz")
    hint = ("name the columns t, x, y, z, roll, pitch, yaw, fx, fy, fz, tx, ty, tz (or"
            " aliases such as time, pos_x, force_x, tau_x; units such as 'x [mm]', 'roll_deg';"
            " see docs/demonstrations.md)")
    return DemonstrationError(table.path, f"missing column{'s' * (len(missing) > 1)}:"
                              f" {', '.join(missing)}; found {found}"
                              + "".join(f"; {n}" for n in notes), line=table.header_line,
                              hint=hint)
