"""The format's checks: a time series (shape, finite, increasing, rate), metadata (keys,
JSON values, the camera's calibration), images and phase labels. Each raises a
``DemonstrationError`` naming the file or demonstration, the key or column and the fix."""
from __future__ import annotations

import difflib
import math
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from knowexec.transforms import RIGID_EXPECTED, rigid_defect

from .format import (
    CAMERA_KEYS, CHANNELS, DESCRIPTIVE_KEYS, IMAGE_LABELS, IMAGES_DIR, PHASES, RATE_TOL,
    STRUCTURAL_KEYS, DemoImage, DemonstrationError, PhaseLabel, image_file,
)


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
    except (TypeError, ValueError, OverflowError, RecursionError):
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
    """A finite int or float (not a bool; not an int too large for a float)."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(v)
    except OverflowError:          # an int beyond 1.8e308 (JSON has no limit)
        return False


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
