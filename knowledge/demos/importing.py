"""``import_recording``: a user's own robot log (a demonstration folder, or a bare CSV with
named columns in any order, units in the header and common aliases) as a Demonstration in
SI units, with every unit slip or missing column reported at its line and column."""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from knowexec.transforms import quaternion_to_rpy

from .checks import _check_increasing, _check_rate, _is_number, _rate_of
from .demonstration import Demonstration
from .folder import read_demonstration
from .format import CHANNELS, RECORDING, DemoImage, DemonstrationError
from .tables import _numbers, _read_table, _Table, _table_err
from .units import QUATERNION, _UNITS, _Column, _map_columns, _missing_error, _unit_key

#: Unlabelled positions beyond this (m) are taken for millimetres.
MM_SLIP_M = 5.0
#: Unlabelled angles beyond this (rad) are taken for degrees.
DEG_SLIP_RAD = 2 * math.pi * 1.01
#: An unlabelled time column whose median step is at least this (s) is taken for milliseconds.
MS_SLIP_S = 0.5
#: Largest |norm - 1| of an imported quaternion.
QUAT_NORM_TOL = 0.01


def import_recording(path: str | Path, *, rate_hz: float | None = None) -> Demonstration:
    """A user's own recording as a Demonstration with t starting at 0 (the original start
    time is kept in ``metadata["import"]["time_offset_s"]``).

    ``path`` is a demonstration folder (read with its images) or a bare CSV with named
    columns (any order; aliases and units in the header, converted to SI; quaternion
    columns qw, qx, qy, qz converted to roll-pitch-yaw). ``rate_hz``, if given, must agree
    with the time stamps within 5 % (and supplies them when the CSV has no time column);
    otherwise the rate is 1 / median time step. See docs/demonstrations.md."""
    path = Path(path)
    if rate_hz is not None and not (_is_number(rate_hz) and rate_hz > 0):
        raise DemonstrationError(path, f"rate_hz must be a positive number (Hz), got {rate_hz!r}")
    if path.is_dir():
        return _import_folder(path, rate_hz)
    return _import_csv(path, rate_hz)


def _import_folder(folder: Path, rate_hz: float | None) -> Demonstration:
    demo = read_demonstration(folder, load_images=True)
    rate = demo.rate_hz
    if rate_hz is not None:
        def err(problem: str, i: int | None, column: str | None, hint: str | None):
            return DemonstrationError(folder / RECORDING, problem, column="t", hint=hint)
        _check_rate(rate_hz, demo.t, err, "the given rate_hz")
        rate = float(rate_hz)
    t0 = float(demo.t[0])
    meta = dict(demo.metadata)
    if t0 != 0.0:
        imp = dict(meta.get("import") or {})
        imp["time_offset_s"] = float(imp.get("time_offset_s", 0.0)) + t0
        meta["import"] = imp
    images = [DemoImage(im.file, float(im.t) - t0, im.label, im.roll, im.pixels)
              for im in demo.images]
    return Demonstration(demo.t - t0, demo.data, rate, images, meta, name=demo.name)


def _import_csv(path: Path, rate_hz: float | None) -> Demonstration:
    table = _read_table(path, "recording", "time [s],x [m],y [m],z [m],roll [rad],...")
    used, unread = _map_columns(table)
    err = _table_err(table)
    has_rpy = any(c in used for c in ("roll", "pitch", "yaw"))
    has_quat = any(c in used for c in QUATERNION)
    if has_rpy and has_quat:
        raise DemonstrationError(table.path, "both roll/pitch/yaw and quaternion columns"
                                 f" ({', '.join(used[c].header for c in QUATERNION if c in used)})",
                                 line=table.header_line, hint="keep one orientation: drop the"
                                 " quaternion or the roll/pitch/yaw columns")
    orientation = (list(QUATERNION) if has_quat else ["roll", "pitch", "yaw"] if has_rpy
                   else ["roll, pitch, yaw (or a quaternion qw, qx, qy, qz)"])
    needed = (["t"] if rate_hz is None else []) + ["x", "y", "z"] + orientation \
        + [f"f{c}" for c in "xyz"] + [f"t{c}" for c in "xyz"]
    missing = [c for c in needed if c not in used]
    if missing == ["t"]:
        raise DemonstrationError(table.path, "no time column", line=table.header_line,
                                 hint="add a column 't [s]' (or 'time', 'timestamp'), or pass"
                                 " rate_hz for evenly spaced samples")
    if missing:
        raise _missing_error(table, missing, unread)
    if len(table.body) < 2:
        raise err("only one data row: a demonstration needs at least two samples", 0, None,
                  "record (or keep) at least two samples")
    # numbers, in the file's column order (the first bad column in the file is reported)
    order = sorted(used, key=lambda c: used[c].index)
    raw = dict(zip(order, _numbers(table, [used[c].index for c in order])))
    si = {c: raw[c] * _UNITS[_unit_key(used[c].unit)][1] if used[c].unit else raw[c] for c in raw}
    # time
    imp: dict[str, Any] = {"file": path.name}
    if "t" in used:
        _check_increasing(raw["t"], err, lambda i: table.cell(i, used["t"].index))
        if used["t"].unit is None and float(np.median(np.diff(raw["t"]))) >= MS_SLIP_S:
            raise DemonstrationError(table.path, f"time steps of {np.median(np.diff(raw['t'])):g}"
                                     " (median) look like milliseconds, not seconds",
                                     line=table.header_line, column=used["t"].header,
                                     hint=f"label the column '{used['t'].header} [ms]' or"
                                     " convert it to seconds")
        t = si["t"]
        t0 = float(t[0])
        t = t - t0
        imp["time_offset_s"] = t0
    else:
        t = np.arange(len(table.body), dtype=float) / float(rate_hz)   # type: ignore[arg-type]
        imp["time_offset_s"] = 0.0
        imp["time_from"] = "rate_hz (no time column)"
    # obvious unit slips in unlabelled columns
    for c in ("x", "y", "z"):
        _slip(table, used[c], raw[c], MM_SLIP_M, "millimetres", "mm", "metres")
    for c in ("roll", "pitch", "yaw"):
        if c in used:
            _slip(table, used[c], raw[c], DEG_SLIP_RAD, "degrees", "deg", "radians")
    # orientation
    if has_quat:
        q = np.column_stack([si[c] for c in QUATERNION])
        norm = np.linalg.norm(q, axis=1)
        bad = np.abs(norm - 1.0) > QUAT_NORM_TOL
        if bad.any():
            i = int(np.argmax(bad))
            raise DemonstrationError(table.path, f"quaternion (qw, qx, qy, qz) has norm"
                                     f" {norm[i]:.6g}; expected a unit quaternion",
                                     line=table.lines[i], hint="check that qw is the scalar"
                                     " part and that the four columns are the quaternion's")
        rpy = quaternion_to_rpy(q / norm[:, None])
        for k, c in enumerate(("roll", "pitch", "yaw")):
            si[c] = rpy[:, k]
        imp["orientation_from"] = "quaternion (qw, qx, qy, qz)"
    else:
        imp["orientation_from"] = "roll, pitch, yaw"
    # continuous angles: a step of more than pi between samples is a wrap, not a motion
    for c in ("roll", "pitch", "yaw"):
        si[c] = np.unwrap(si[c])
    # rate
    if rate_hz is not None and "t" in used:
        def rate_err(problem: str, i: int | None, column: str | None, hint: str | None):
            return DemonstrationError(table.path, problem, line=table.header_line,
                                      column=used["t"].header, hint=hint)
        _check_rate(rate_hz, t, rate_err, "the given rate_hz")
    rate = float(rate_hz) if rate_hz is not None else _rate_of(t)
    imp["columns"] = {col.header: c for c, col in sorted(used.items(), key=lambda kv: kv[1].index)}
    imp["units"] = {col.header: col.unit or "(none: SI assumed)" for col in
                    sorted(used.values(), key=lambda col: col.index)}
    imp["unread_columns"] = [col.header for col in unread]
    imp["rate_from"] = "given" if rate_hz is not None else "time stamps (1 / median step)"
    data = np.column_stack([si[c] for c in CHANNELS])
    meta = {"task": None, "frame": "base", "source": "imported", "seed": None, "import": imp}
    return Demonstration(t, data, rate, [], meta, name=path.stem)


def _slip(table: _Table, col: _Column, values: np.ndarray, limit: float, looks: str,
          unit: str, si: str) -> None:
    """An unlabelled column beyond ``limit`` looks like ``looks``: an error at its row."""
    if col.unit is not None:
        return
    over = np.abs(values) > limit
    if over.any():
        i = int(np.argmax(over))
        raise DemonstrationError(table.path, f"value {table.cell(i, col.index)} looks like"
                                 f" {looks} (unlabelled, so read as {si})", line=table.lines[i],
                                 column=col.header, hint=f"label the column '{col.header}"
                                 f" [{unit}]' or convert it to {si}")
