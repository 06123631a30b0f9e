"""Demonstrations on disk: kinesthetic recordings of the end effector, with camera images.

A demonstration is a folder (the format is specified in ``docs/demonstrations.md``)::

    demo_001/
      recording.csv            t,x,y,z,roll,pitch,yaw,fx,fy,fz,tx,ty,tz (s, m, rad, N, N·m)
      metadata.json            format, version, rate_hz, units, conventions, images, ...
      images/roll_01_begin.png top-camera images at the beginning/end of each roll sequence
      ground_truth/labels.csv  optional: the simulated teacher's phase labels (never read
                               by ``read_demonstration``; ``read_ground_truth`` reads it)

The twelve channels are those of the seed's Section 2.2: position, orientation
(roll-pitch-yaw, extrinsic XYZ: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``), force and torque
of the end effector (the rolling tool) in the robot base frame, in SI units. Numbers are
written with ``repr`` (shortest exact decimal), so a write/read round trip is bit-exact.

``import_recording`` reads a user's own robot log: a folder of this format, or a bare CSV
with named columns in any order, units in the header (``x [mm]``, ``roll_deg``) and common
aliases (``time``, ``tau_x``, ``force_x``, quaternions ``qw,qx,qy,qz``), converted to SI.

Every problem a user can cause raises ``DemonstrationError`` naming the file, the line
(1-based, as an editor shows it) or key, the column, and the fix. Writing is atomic: the
folder is built under a hidden temporary name beside the target and renamed into place.
"""
from __future__ import annotations

import csv
import difflib
import json
import math
import os
import re
import secrets
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from knowexec.transforms import RIGID_EXPECTED, quaternion_to_rpy, rigid_defect
from knowexec.transforms import rpy_to_matrix  # noqa: F401  re-exported: the format's API

from .errors import KnowledgeError

FORMAT_NAME = "knowexec-demonstration"
FORMAT_VERSION = 1

CHANNELS: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw",
                             "fx", "fy", "fz", "tx", "ty", "tz")
#: The columns of ``recording.csv``, in this order.
COLUMNS: tuple[str, ...] = ("t",) + CHANNELS
#: SI unit of every column of ``recording.csv`` (time and the twelve channels).
UNITS: Mapping[str, str] = MappingProxyType({
    "t": "s", "x": "m", "y": "m", "z": "m", "roll": "rad", "pitch": "rad", "yaw": "rad",
    "fx": "N", "fy": "N", "fz": "N", "tx": "N·m", "ty": "N·m", "tz": "N·m"})
#: Orientation convention token in ``metadata.json``: roll-pitch-yaw as extrinsic rotations
#: about the base x, y, z axes, i.e. ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
ORIENTATION = "rpy_extrinsic_xyz"
PHASES: tuple[str, ...] = ("reach", "roll", "back")
IMAGE_LABELS: tuple[str, ...] = ("begin", "end")

RECORDING = "recording.csv"
METADATA = "metadata.json"
IMAGES_DIR = "images"
GROUND_TRUTH = "ground_truth/labels.csv"
LABEL_COLUMNS: tuple[str, ...] = ("t_start", "t_end", "phase", "roll")

#: Largest relative disagreement between a stated rate and 1 / median time step.
RATE_TOL = 0.05
#: Unlabelled positions beyond this (m) are taken for millimetres.
MM_SLIP_M = 5.0
#: Unlabelled angles beyond this (rad) are taken for degrees.
DEG_SLIP_RAD = 2 * math.pi * 1.01
#: An unlabelled time column whose median step is at least this (s) is taken for milliseconds.
MS_SLIP_S = 0.5
#: Largest |norm - 1| of an imported quaternion.
QUAT_NORM_TOL = 0.01
#: Keys of ``metadata.json`` the writer derives from the Demonstration's fields.
STRUCTURAL_KEYS: tuple[str, ...] = ("format", "version", "rate_hz", "units", "orientation",
                                    "images")
#: Keys a Demonstration's ``metadata`` dict may hold (all optional).
DESCRIPTIVE_KEYS: tuple[str, ...] = ("task", "frame", "source", "seed", "camera", "notes",
                                     "world", "import")
CAMERA_KEYS: tuple[str, ...] = ("intrinsics", "pose", "homography", "image_size", "distortion")


class DemonstrationError(KnowledgeError, ValueError):
    """A bad demonstration file or folder.

    ``str()`` reads ``run.csv:17: column 'x [mm]': value 'abc' is not a number`` followed by
    ``hint: <the fix>``; ``file``, ``line``, ``column`` and ``key`` are kept as attributes.
    For an in-memory Demonstration, ``file`` is ``demonstration 'NAME'``.
    """

    def __init__(self, file: str | Path | None, problem: str, *, line: int | None = None,
                 column: str | None = None, key: str | None = None,
                 hint: str | None = None) -> None:
        self.file = str(file) if file is not None else None
        self.line, self.column, self.key, self.problem = line, column, key, problem
        where = self.file or "<demonstration>"
        if line is not None:
            where += f":{line}"
        if column is not None:
            where += f": column '{column}'"
        elif key is not None:
            where += f": key '{key}'"
        super().__init__(f"{where}: {problem}", hint)


# ----------------------------------------------------------------------------- data types

@dataclass(frozen=True, eq=False)
class DemoImage:
    """A top-camera image: ``file`` relative to the demonstration folder
    (``images/roll_01_begin.png``), its time ``t`` (s, on the recording's clock), ``label``
    (``begin``/``end`` of the rolling sequence) and ``roll`` (1-based sequence index).
    ``pixels`` is uint8 (H, W), (H, W, 3) RGB or (H, W, 4) RGBA, or None when not loaded."""

    file: str
    t: float
    label: str
    roll: int
    pixels: np.ndarray | None = None


def image_file(roll: int, label: str) -> str:
    """The conventional image path: ``image_file(1, "begin") == "images/roll_01_begin.png"``."""
    return f"{IMAGES_DIR}/roll_{roll:02d}_{label}.png"


@dataclass(frozen=True)
class PhaseLabel:
    """One labelled phase of the simulated teacher: [t_start, t_end) s, phase, roll index."""

    t_start: float
    t_end: float
    phase: str
    roll: int


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration: times ``t`` (N,) s, samples ``data`` (N, 12) in ``CHANNELS`` order
    (SI), nominal ``rate_hz``, ``images``, descriptive ``metadata`` (keys
    ``DESCRIPTIVE_KEYS``: task, frame, source, seed, camera, notes, world, import) and
    ``name`` (the folder or file it came from). Checked on construction."""

    t: np.ndarray
    data: np.ndarray
    rate_hz: float
    images: list[DemoImage] = field(default_factory=list)
    metadata: dict[str, Any] = field(default_factory=dict)
    name: str = "demonstration"

    def __post_init__(self) -> None:
        where = f"demonstration {self.name!r}"
        t = np.array(self.t, dtype=float)
        data = np.array(self.data, dtype=float)
        _check_series(t, data, float(self.rate_hz), where)
        meta = _check_metadata(_jsonable(dict(self.metadata), where, ""), where)
        images = list(self.images)
        _check_images(images, t, float(self.rate_hz), where)
        object.__setattr__(self, "t", t)
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "rate_hz", float(self.rate_hz))
        object.__setattr__(self, "images", images)
        object.__setattr__(self, "metadata", meta)

    def channel(self, name: str) -> np.ndarray:
        """The samples (N,) of one channel of ``CHANNELS`` (a view of ``data``)."""
        if name not in CHANNELS:
            raise DemonstrationError(f"demonstration {self.name!r}", f"unknown channel {name!r}",
                                     hint=f"channels are {', '.join(CHANNELS)}")
        return self.data[:, CHANNELS.index(name)]

    @property
    def n_samples(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """t[-1] - t[0] (s)."""
        return float(self.t[-1] - self.t[0])

    @property
    def positions(self) -> np.ndarray:
        """(N, 3) x, y, z (m)."""
        return self.data[:, 0:3]

    @property
    def orientations(self) -> np.ndarray:
        """(N, 3) roll, pitch, yaw (rad); ``rpy_to_matrix`` turns them into rotations."""
        return self.data[:, 3:6]

    @property
    def forces(self) -> np.ndarray:
        """(N, 3) fx, fy, fz (N)."""
        return self.data[:, 6:9]

    @property
    def torques(self) -> np.ndarray:
        """(N, 3) tx, ty, tz (N·m)."""
        return self.data[:, 9:12]


# ----------------------------------------------------------------------------- checks

def _check_series(t: np.ndarray, data: np.ndarray, rate_hz: float, where: str) -> None:
    """t (N,) strictly increasing, data (N, 12), all finite, N >= 2, rate_hz agrees with t."""
    def err(problem: str, i: int | None = None, column: str | None = None,
            hint: str | None = None) -> DemonstrationError:
        if i is not None:
            problem = f"sample {i}: {problem}"
        return DemonstrationError(where, problem, column=column, hint=hint)

    if t.ndim != 1 or t.shape[0] < 2:
        raise err(f"t must be a 1-D array of at least 2 times, got shape {t.shape}",
                  hint="a demonstration is a time series of two or more samples")
    if data.shape != (t.shape[0], len(CHANNELS)):
        raise err(f"data must have shape ({t.shape[0]}, {len(CHANNELS)}) (one column per"
                  f" channel), got {data.shape}", hint=f"columns are {', '.join(CHANNELS)}")
    for name, a in (("t", t[:, None]), ("data", data)):
        bad = ~np.isfinite(a)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            col = "t" if name == "t" else CHANNELS[j]
            raise err(f"{a[i, j]} is not a finite number", int(i), col,
                      hint="every value must be a finite number: fill or drop the sample")
    _check_increasing(t, err)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise err(f"rate_hz must be a positive number, got {rate_hz}")
    _check_rate(rate_hz, t, err)


def _check_increasing(t: np.ndarray, err: Any,
                      show: Callable[[int], str] | None = None) -> None:
    """Strictly increasing time; ``err(problem, i, column, hint)`` builds the error at row i;
    ``show(i)`` is time i as written in the file (for the message)."""
    show = show or (lambda i: repr(float(t[i])))
    d = np.diff(t)
    bad = ~(d > 0)
    if bad.any():
        i = int(np.argmax(bad)) + 1
        hint = "time must strictly increase, one row per sample: sort the rows by time or" \
               " remove the repeated row"
        if d[i - 1] == 0:
            raise err(f"time {show(i)} repeats the previous row's ({show(i - 1)})", i,
                      "t", hint)
        raise err(f"time goes backwards: {show(i)} after {show(i - 1)}", i, "t", hint)


def _rate_of(t: np.ndarray) -> float:
    """1 / median time step, to 6 significant digits."""
    return float(f"{1.0 / float(np.median(np.diff(t))):.6g}")


def _check_rate(rate_hz: float, t: np.ndarray, err: Any, what: str = "rate_hz") -> None:
    step = float(np.median(np.diff(t)))
    if abs(rate_hz * step - 1.0) > RATE_TOL:
        raise err(f"{what} = {rate_hz:g} Hz disagrees with the time stamps (median step"
                  f" {step:.6g} s = {1 / step:.6g} Hz) by more than {RATE_TOL:.0%}", None, None,
                  f"state the recording's true rate ({1 / step:.6g} Hz), or leave it out to"
                  " take it from the time stamps")


def _jsonable(value: Any, where: str, path: str) -> Any:
    """A JSON-native copy (numpy arrays -> lists); non-finite numbers are errors."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    elif isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise DemonstrationError(where, f"metadata keys must be strings, got {k!r}",
                                         key=path or None)
            out[k] = _jsonable(v, where, f"{path}.{k}" if path else k)
        return out
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, where, f"{path}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, float) and not math.isfinite(value):
        raise DemonstrationError(where, f"metadata holds {value}; JSON has no NaN/inf",
                                 key=path, hint="use null or a finite number")
    if value is None or isinstance(value, (str, bool, int, float)):
        return value
    raise DemonstrationError(where, f"metadata value of type {type(value).__name__} cannot"
                             " be stored in JSON", key=path,
                             hint="use strings, numbers, booleans, lists and dicts")


def _meta_err(file: str | Path | None, where: str, key: str, problem: str,
              hint: str | None = None) -> DemonstrationError:
    return DemonstrationError(file if file is not None else where, problem, key=key, hint=hint)


def _matrix(value: Any, shape: tuple[int, int], file: str | Path | None, where: str,
            key: str) -> np.ndarray:
    try:
        m = np.array(value, dtype=float)
    except (TypeError, ValueError):
        m = np.zeros(0)
    if m.shape != shape or not np.isfinite(m).all():
        raise _meta_err(file, where, key, f"expected a {shape[0]}x{shape[1]} matrix of finite"
                        f" numbers (a list of {shape[0]} rows), got {_short(value)}")
    return m


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _check_camera(cam: Any, file: str | Path | None, where: str) -> None:
    if not isinstance(cam, dict):
        raise _meta_err(file, where, "camera", f"expected an object, got {_short(cam)}")
    for k in cam:
        if k not in CAMERA_KEYS:
            raise _meta_err(file, where, f"camera.{k}", "unknown camera key" + _did_you_mean(
                k, CAMERA_KEYS), hint=f"camera keys are {', '.join(CAMERA_KEYS)}")
    if "intrinsics" in cam:
        k = _matrix(cam["intrinsics"], (3, 3), file, where, "camera.intrinsics")
        if not (k[0, 0] > 0 and k[1, 1] > 0 and np.allclose(k[2], [0, 0, 1])):
            raise _meta_err(file, where, "camera.intrinsics", "expected K = [[fx, s, cx],"
                            " [0, fy, cy], [0, 0, 1]] with fx, fy > 0 (pixels)")
    if "pose" in cam:
        defect = rigid_defect(_matrix(cam["pose"], (4, 4), file, where, "camera.pose"))
        if defect is not None:
            raise _meta_err(file, where, "camera.pose", f"expected {RIGID_EXPECTED}, the"
                            f" translation in m; {defect}")
    if "homography" in cam:
        h = _matrix(cam["homography"], (3, 3), file, where, "camera.homography")
        if abs(np.linalg.det(h)) < 1e-12 * max(1.0, float(np.abs(h).max()) ** 3):
            raise _meta_err(file, where, "camera.homography", "the homography is singular")
    if "image_size" in cam:
        s = cam["image_size"]
        if not (isinstance(s, list) and len(s) == 2
                and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in s)):
            raise _meta_err(file, where, "camera.image_size", "expected [width, height] in"
                            f" pixels, got {_short(s)}")
    if "distortion" in cam:
        d = cam["distortion"]
        if not (isinstance(d, list) and all(_is_number(v) for v in d)):
            raise _meta_err(file, where, "camera.distortion", "expected a list of numbers"
                            f" (OpenCV order k1, k2, p1, p2[, k3]), got {_short(d)}")


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _did_you_mean(word: str, known: Sequence[str]) -> str:
    close = difflib.get_close_matches(word, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def _check_metadata(meta: dict[str, Any], where: str,
                    file: str | Path | None = None) -> dict[str, Any]:
    """The descriptive metadata, checked; defaults filled (frame "base")."""
    for k in meta:
        if k in STRUCTURAL_KEYS:
            raise _meta_err(file, where, k, "is set from the Demonstration's fields, not its"
                            " metadata", hint="remove it from metadata (use rate_hz / images)")
        if k not in DESCRIPTIVE_KEYS:
            raise _meta_err(file, where, k, "unknown metadata key" + _did_you_mean(
                k, DESCRIPTIVE_KEYS + STRUCTURAL_KEYS), hint="put free information under"
                " 'notes' or 'world'")
    out = {"task": None, "frame": "base", "source": "unspecified", "seed": None, **meta}
    if out["task"] is not None and not (isinstance(out["task"], str) and out["task"]):
        raise _meta_err(file, where, "task", f"expected a task name or null, got {_short(out['task'])}")
    for k in ("frame", "source"):
        if not (isinstance(out[k], str) and out[k]):
            raise _meta_err(file, where, k, f"expected a non-empty string, got {_short(out[k])}")
    seed = out["seed"]
    if seed is not None and (not isinstance(seed, int) or isinstance(seed, bool)):
        raise _meta_err(file, where, "seed", f"expected a whole number or null, got {_short(seed)}")
    if "camera" in out:
        _check_camera(out["camera"], file, where)
    for k in ("world", "import"):
        if k in out and not isinstance(out[k], dict):
            raise _meta_err(file, where, k, f"expected an object, got {_short(out[k])}")
    return out


_IMAGE_RE = re.compile(rf"^{IMAGES_DIR}/[^/\\]+\.png$")


def _check_images(images: list[DemoImage], t: np.ndarray, rate_hz: float, where: str,
                  file: str | Path | None = None) -> None:
    seen: dict[Any, int] = {}
    slack = 1.0 / rate_hz
    for i, im in enumerate(images):
        key = f"images[{i}]"
        if not isinstance(im, DemoImage):
            raise _meta_err(file, where, key, f"expected a DemoImage, got {type(im).__name__}")
        if not (isinstance(im.file, str) and _IMAGE_RE.match(im.file) and ".." not in im.file):
            raise _meta_err(file, where, f"{key}.file", f"expected a PNG file name inside"
                            f" {IMAGES_DIR}/, got {_short(im.file)}",
                            hint=f"e.g. {image_file(1, 'begin')!r}")
        if im.label not in IMAGE_LABELS:
            raise _meta_err(file, where, f"{key}.label", f"expected 'begin' or 'end', got"
                            f" {_short(im.label)}")
        if not isinstance(im.roll, (int, np.integer)) or isinstance(im.roll, bool) or im.roll < 1:
            raise _meta_err(file, where, f"{key}.roll", "expected the rolling sequence's"
                            f" 1-based index, got {_short(im.roll)}")
        if not _is_number(im.t):
            raise _meta_err(file, where, f"{key}.t", f"expected a time in s, got {_short(im.t)}")
        if not (t[0] - slack <= im.t <= t[-1] + slack):
            raise _meta_err(file, where, f"{key}.t", f"time {im.t!r} s lies outside the"
                            f" recording ({t[0]!r} .. {t[-1]!r} s)",
                            hint="image times are on the recording's clock, in seconds")
        for what, k in (("file", im.file), ("roll and label", (int(im.roll), im.label))):
            if k in seen:
                raise _meta_err(file, where, key, f"same {what} as images[{seen[k]}]: {k!r}")
            seen[k] = i
        if im.pixels is not None:
            p = im.pixels
            ok = (isinstance(p, np.ndarray) and p.dtype == np.uint8 and p.size > 0
                  and (p.ndim == 2 or (p.ndim == 3 and p.shape[2] in (3, 4))))
            if not ok:
                raise _meta_err(file, where, f"{key}.pixels", "expected a uint8 array (H, W),"
                                f" (H, W, 3) or (H, W, 4), got "
                                f"{getattr(p, 'dtype', type(p).__name__)} {getattr(p, 'shape', '')}")


def _check_labels(labels: Sequence[PhaseLabel], span: tuple[float, float] | None,
                  err: Any) -> None:
    """Phase labels: known phase, roll >= 1, t_start < t_end, ordered, no overlap, inside
    ``span`` (s) if given. ``err(problem, i, column, hint)`` builds the error for label i."""
    for i, lab in enumerate(labels):
        if lab.phase not in PHASES:
            raise err(f"unknown phase {lab.phase!r}", i, "phase", f"phases are {', '.join(PHASES)}")
        if not isinstance(lab.roll, (int, np.integer)) or isinstance(lab.roll, bool) or lab.roll < 1:
            raise err(f"roll must be a 1-based whole number, got {lab.roll!r}", i, "roll", None)
        if not (_is_number(lab.t_start) and _is_number(lab.t_end) and lab.t_start < lab.t_end):
            raise err(f"t_start {lab.t_start!r} must be before t_end {lab.t_end!r}", i,
                      "t_end", None)
        if span is not None and not (span[0] <= lab.t_start and lab.t_end <= span[1]):
            raise err(f"[{lab.t_start!r}, {lab.t_end!r}] s lies outside the recording"
                      f" ({span[0]!r} .. {span[1]!r} s)", i, "t_start", None)
        if i and lab.t_start < labels[i - 1].t_end:
            raise err(f"starts at {lab.t_start!r} s, before the previous phase ends"
                      f" ({labels[i - 1].t_end!r} s)", i, "t_start",
                      "labels are ordered by time and do not overlap")


# ----------------------------------------------------------------------------- CSV tables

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
        """Every data line's cells, stripped (parsed with the csv module, once)."""
        if self._rows is None:
            self._rows = [[c.strip() for c in cells] for cells in
                          csv.reader(self.body, delimiter=self.delim)]
        return self._rows

    def cell(self, i: int, j: int) -> str:
        """Row i, column j, as written."""
        return self.rows()[i][j] if self._rows is not None else \
            next(csv.reader([self.body[i]], delimiter=self.delim))[j].strip()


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
    lines = text.split("\n")
    keep = [i for i, s in enumerate(lines) if s.strip() and not s.lstrip().startswith("#")]
    if not keep:
        raise DemonstrationError(path, "the file is empty", hint=f"expected a header line"
                                 f" naming the columns (e.g. '{example}') and one row per sample")
    start = keep[0]
    head = lines[start].rstrip("\r")
    delim = next((d for d in (",", ";", "\t") if d in head), ",")
    header = [c.strip() for c in next(csv.reader([head], delimiter=delim))]
    body = [lines[i].rstrip("\r") for i in keep[1:]]
    table = _Table(path, header, start + 1, delim, body, [i + 1 for i in keep[1:]])
    if not body:
        raise DemonstrationError(path, "no data rows after the header", line=start + 1,
                                 hint="add one row per sample below the header")
    n = len(header) - 1
    for i, s in enumerate(body):
        if s.count(delim) != n or '"' in s:        # maybe ragged: ask the csv module
            cells = next(csv.reader([s], delimiter=delim))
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
        arr = np.loadtxt(table.body, delimiter=table.delim, usecols=list(cols), ndmin=2,
                         dtype=float, comments=None, quotechar='"')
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


# ----------------------------------------------------------------------------- write

def write_demonstration(folder: str | Path, demo: Demonstration,
                        labels: Sequence[PhaseLabel] | None = None,
                        overwrite: bool = False) -> Path:
    """Write ``demo`` (and the teacher's ``labels``, if given, to ``ground_truth/``) as the
    folder ``folder``; returns it. Atomic: built under a hidden temporary name beside
    ``folder`` and renamed into place, so a failure leaves nothing behind (and an existing
    folder untouched). Every image needs its ``pixels``. An existing ``folder`` is refused
    unless ``overwrite``, and even then only if it is a demonstration folder (or empty)."""
    folder = Path(folder)
    where = f"demonstration {demo.name!r}"
    _check_series(demo.t, demo.data, demo.rate_hz, where)   # arrays may have been edited
    _check_images(demo.images, demo.t, demo.rate_hz, where)
    for i, im in enumerate(demo.images):
        if im.pixels is None:
            raise DemonstrationError(where, f"image {im.file!r} has no pixels",
                                     key=f"images[{i}].pixels", hint="read the demonstration"
                                     " with load_images=True before writing it elsewhere")
    meta = _check_metadata(_jsonable(dict(demo.metadata), where, ""), where)
    if labels is not None:
        labels = list(labels)

        def err(problem: str, i: int | None, column: str | None, hint: str | None):
            return DemonstrationError(where, f"labels[{i}]: {problem}", column=column, hint=hint)
        slack = 1.0 / demo.rate_hz
        _check_labels(labels, (demo.t[0] - slack, demo.t[-1] + slack), err)
    if folder.exists() or folder.is_symlink():
        if not overwrite:
            raise DemonstrationError(folder, "already exists", hint="pass overwrite=True to"
                                     " replace it, or write to another folder")
        if not folder.is_dir() or folder.is_symlink():
            raise DemonstrationError(folder, "exists and is not a folder; refusing to replace it",
                                     hint="remove it or write to another folder")
        if not (folder / METADATA).is_file() and any(folder.iterdir()):
            raise DemonstrationError(folder, f"is not a demonstration folder (no {METADATA});"
                                     " refusing to replace it", hint="write to another folder")
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = _fresh_dir(folder.parent, f".{folder.name}.", ".tmp")
    except OSError as exc:
        raise DemonstrationError(folder, f"cannot be created: {exc.strerror or exc}",
                                 hint="check the path and write permission") from None
    try:
        _write_contents(tmp, demo, meta, labels)
        _move_into_place(tmp, folder)
    except OSError as exc:
        raise DemonstrationError(folder, f"could not be written: {exc.strerror or exc}",
                                 hint="check free disk space and write permission; nothing"
                                 " was written") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return folder


def _fresh_dir(parent: Path, prefix: str, suffix: str) -> Path:
    """A new, empty folder (created with the umask's permissions, unlike mkdtemp's 0700)."""
    while True:
        p = parent / f"{prefix}{secrets.token_hex(4)}{suffix}"
        try:
            p.mkdir()
            return p
        except FileExistsError:
            continue


def _move_into_place(tmp: Path, folder: Path) -> None:
    if not folder.exists():
        os.rename(tmp, folder)
        return
    old = _fresh_dir(folder.parent, f".{folder.name}.", ".old")
    os.rmdir(old)
    os.rename(folder, old)
    try:
        os.rename(tmp, folder)
    except OSError:
        os.rename(old, folder)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _metadata_json(demo: Demonstration, meta: dict[str, Any]) -> str:
    out: dict[str, Any] = {
        "format": FORMAT_NAME, "version": FORMAT_VERSION, "task": meta["task"],
        "rate_hz": demo.rate_hz, "frame": meta["frame"], "units": dict(UNITS),
        "orientation": ORIENTATION, "source": meta["source"], "seed": meta["seed"],
        "images": [{"file": im.file, "t": float(im.t), "label": im.label, "roll": int(im.roll)}
                   for im in demo.images],
    }
    out.update({k: v for k, v in meta.items() if k not in out})
    return _dump_json(out) + "\n"


def _dump_json(value: Any, indent: int = 0) -> str:
    """JSON, indented by 2, with a list or object of scalars on one line if it fits 100
    characters (matrix rows, image entries)."""
    one = json.dumps(value, ensure_ascii=False, allow_nan=False)
    if not isinstance(value, (dict, list)) or not value:
        return one
    items = value.values() if isinstance(value, dict) else value
    if all(not isinstance(v, (dict, list)) for v in items) and indent + len(one) <= 100:
        return one
    pad = " " * (indent + 2)
    if isinstance(value, dict):
        body = [f"{pad}{json.dumps(k, ensure_ascii=False)}: {_dump_json(v, indent + 2)}"
                for k, v in value.items()]
        return "{\n" + ",\n".join(body) + "\n" + " " * indent + "}"
    body = [pad + _dump_json(v, indent + 2) for v in value]
    return "[\n" + ",\n".join(body) + "\n" + " " * indent + "]"


def _write_contents(tmp: Path, demo: Demonstration, meta: dict[str, Any],
                    labels: list[PhaseLabel] | None) -> None:
    with open(tmp / RECORDING, "w", encoding="utf-8", newline="\n") as f:
        f.write(",".join(COLUMNS) + "\n")
        f.write(_format_rows([demo.t] + [demo.data[:, j] for j in range(len(CHANNELS))]))
    if demo.images:
        (tmp / IMAGES_DIR).mkdir()
        for im in demo.images:
            assert im.pixels is not None
            _write_png(tmp / im.file, im.pixels)
    if labels is not None:
        gt = tmp / GROUND_TRUTH
        gt.parent.mkdir()
        with open(gt, "w", encoding="utf-8", newline="\n") as f:
            f.write(",".join(LABEL_COLUMNS) + "\n")
            f.write(_format_rows([np.array([lab.t_start for lab in labels], dtype=float),
                                  np.array([lab.t_end for lab in labels], dtype=float),
                                  [lab.phase for lab in labels],
                                  [str(int(lab.roll)) for lab in labels]]))
    (tmp / METADATA).write_text(_metadata_json(demo, meta), encoding="utf-8")


def _write_png(path: Path, pixels: np.ndarray) -> None:
    from PIL import Image
    Image.fromarray(np.ascontiguousarray(pixels)).save(path, format="PNG")


# ----------------------------------------------------------------------------- read

def _read_png(path: Path) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError
    try:
        with Image.open(path) as im:
            im.load()
            if im.mode not in ("L", "RGB", "RGBA"):
                im = im.convert("RGBA" if "A" in im.mode or "transparency" in im.info else
                                "L" if im.mode in ("1", "I;16", "I", "F") else "RGB")
            return np.asarray(im, dtype=np.uint8).copy()
    except (OSError, UnidentifiedImageError, ValueError) as exc:
        raise DemonstrationError(path, f"not a readable PNG image: {exc}",
                                 hint="replace the file, or remove its entry from"
                                 f" {METADATA}") from None


def _load_metadata(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """metadata.json -> (structural keys, descriptive keys), both checked."""
    path = folder / METADATA
    if not folder.is_dir():
        raise DemonstrationError(folder, "not found" if not folder.exists() else
                                 "is a file, not a demonstration folder",
                                 hint="give the demonstration's folder (it holds"
                                 f" {RECORDING} and {METADATA})")
    if not path.is_file():
        raise DemonstrationError(folder, f"not a demonstration folder: {METADATA} not found",
                                 hint="a bare CSV recording is read with import_recording")
    def no_constants(name: str) -> Any:
        raise DemonstrationError(path, f"{name} is not a JSON number",
                                 hint="use null or a finite number")
    try:
        data = json.loads(_read_text(path, METADATA), parse_constant=no_constants)
    except json.JSONDecodeError as exc:
        raise DemonstrationError(path, f"not valid JSON: {exc.msg}", line=exc.lineno) from None
    if not isinstance(data, dict):
        raise DemonstrationError(path, "expected a JSON object at the top level")
    where = str(path)
    for k in ("format", "version", "rate_hz", "units", "orientation", "images"):
        if k not in data:
            raise DemonstrationError(path, f"missing key {k!r}", key=k,
                                     hint=f"see docs/demonstrations.md for the {METADATA} keys")
    if data["format"] != FORMAT_NAME:
        raise DemonstrationError(path, f"expected {FORMAT_NAME!r}, got {_short(data['format'])}",
                                 key="format")
    v = data["version"]
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise DemonstrationError(path, f"expected a version number, got {_short(v)}", key="version")
    if v > FORMAT_VERSION:
        raise DemonstrationError(path, f"format version {v} is newer than this knowexec reads"
                                 f" ({FORMAT_VERSION})", key="version", hint="upgrade knowexec")
    if not (_is_number(data["rate_hz"]) and data["rate_hz"] > 0):
        raise DemonstrationError(path, f"expected a positive number (Hz), got"
                                 f" {_short(data['rate_hz'])}", key="rate_hz")
    units = data["units"]
    if not isinstance(units, dict) or set(units) != set(COLUMNS):
        raise DemonstrationError(path, f"expected one unit per column ({', '.join(COLUMNS)}),"
                                 f" got {_short(units)}", key="units")
    for c in COLUMNS:
        u = _UNITS.get(_unit_key(str(units[c])))
        if u is None or u[0] != _DIMENSION[c] or u[1] != 1.0:
            raise DemonstrationError(path, f"the format stores SI units: {c!r} must be in"
                                     f" {UNITS[c]}, got {_short(units[c])}", key=f"units.{c}",
                                     hint="convert the column to SI, or read the data with"
                                     " import_recording from a bare CSV with units in its header")
    if data["orientation"] != ORIENTATION:
        raise DemonstrationError(path, f"expected {ORIENTATION!r} (R = Rz(yaw) Ry(pitch)"
                                 f" Rx(roll)), got {_short(data['orientation'])}", key="orientation",
                                 hint="convert the angles to this convention")
    if not isinstance(data["images"], list):
        raise DemonstrationError(path, "expected a list", key="images")
    structural = {k: data[k] for k in STRUCTURAL_KEYS}
    descriptive = _check_metadata({k: v for k, v in data.items() if k not in STRUCTURAL_KEYS},
                                  where, file=path)
    return structural, descriptive


def read_demonstration(folder: str | Path, load_images: bool = False) -> Demonstration:
    """Read a demonstration folder (``recording.csv`` + ``metadata.json`` + images).
    ``load_images`` loads the PNGs' pixels (else only their files are checked to exist).
    Never reads ``ground_truth/``."""
    folder = Path(folder)
    structural, meta = _load_metadata(folder)
    mpath = folder / METADATA
    table = _read_table(folder / RECORDING, RECORDING, ",".join(COLUMNS))
    if table.header != list(COLUMNS):
        raise DemonstrationError(table.path, "the header must be exactly '" + ",".join(COLUMNS)
                                 + f"', got '{','.join(table.header)}'", line=table.header_line,
                                 hint="a recording with other columns or units is read with"
                                 " import_recording")
    cols = _numbers(table, range(len(COLUMNS)))
    t, data = cols[0], np.column_stack(cols[1:])
    err = _table_err(table)
    if t.shape[0] < 2:
        raise err("only one data row: a demonstration needs at least two samples", 0, None,
                  "record (or keep) at least two samples")
    _check_increasing(t, err, lambda i: table.cell(i, 0))
    rate = float(structural["rate_hz"])

    def meta_err(problem: str, i: int | None, column: str | None, hint: str | None):
        return DemonstrationError(mpath, problem, key="rate_hz", hint=hint)
    _check_rate(rate, t, meta_err)
    images = []
    for i, entry in enumerate(structural["images"]):
        key = f"images[{i}]"
        if not isinstance(entry, dict) or set(entry) != {"file", "t", "label", "roll"}:
            raise DemonstrationError(mpath, "expected an object with keys file, t, label, roll,"
                                     f" got {_short(entry)}", key=key)
        images.append(DemoImage(entry["file"], entry["t"], entry["label"], entry["roll"]))
    _check_images(images, t, rate, str(mpath), file=mpath)
    for i, im in enumerate(images):
        p = folder / im.file
        if not p.is_file():
            raise DemonstrationError(mpath, f"image {im.file!r} not found in {folder}",
                                     key=f"images[{i}].file",
                                     hint="restore the file or remove its entry")
        if load_images:
            images[i] = DemoImage(im.file, float(im.t), im.label, int(im.roll), _read_png(p))
    return Demonstration(t, data, rate, images, meta, name=folder.name)


def read_ground_truth(folder: str | Path) -> list[PhaseLabel]:
    """The simulated teacher's phase labels of a demonstration folder (for evaluating
    segmentations; learners must not read them)."""
    folder = Path(folder)
    path = folder / GROUND_TRUTH
    if not path.is_file():
        raise DemonstrationError(folder, f"has no ground truth ({GROUND_TRUTH} not found)",
                                 hint="only demonstrations of the simulated teacher carry phase"
                                 " labels; imported recordings have none")
    table = _read_table(path, GROUND_TRUTH, ",".join(LABEL_COLUMNS))
    if table.header != list(LABEL_COLUMNS):
        raise DemonstrationError(path, "the header must be exactly '" + ",".join(LABEL_COLUMNS)
                                 + f"', got '{','.join(table.header)}'", line=table.header_line)
    starts, ends = _numbers(table, (0, 1))
    labels = []
    for i, row in enumerate(table.rows()):
        if not re.fullmatch(r"[0-9]+", row[3]):
            raise DemonstrationError(path, f"roll must be a whole number >= 1, got {row[3]!r}",
                                     line=table.lines[i], column="roll")
        labels.append(PhaseLabel(float(starts[i]), float(ends[i]), row[2], int(row[3])))
    _check_labels(labels, None, _table_err(table))
    return labels


def _natural_key(name: str) -> list[Any]:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", name)]


def list_demonstrations(root: str | Path) -> list[Path]:
    """The demonstration folders directly under ``root`` (those holding ``metadata.json``;
    hidden ones skipped), in natural order (demo_2 before demo_10)."""
    root = Path(root)
    if not root.is_dir():
        raise DemonstrationError(root, "not found" if not root.exists() else "is not a folder",
                                 hint="give the folder that holds the demonstration folders")
    found = [p for p in root.iterdir()
             if p.is_dir() and not p.name.startswith(".") and (p / METADATA).is_file()]
    return sorted(found, key=lambda p: (_natural_key(p.name), p.name))


# ----------------------------------------------------------------------------- import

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

