"""A demonstration folder on disk: written atomically (built under a hidden temporary
name beside the target and renamed into place), read back with its images, its ground
truth read apart, and the demonstration folders under a root listed."""
from __future__ import annotations

import json
import re
import shutil
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..folders import fresh_dir, swap_into_place
from .checks import (
    _check_images, _check_increasing, _check_labels, _check_metadata, _check_rate, _check_series,
    _is_number, _jsonable, _short,
)
from .demonstration import Demonstration
from .format import (
    CHANNELS, COLUMNS, FORMAT_NAME, FORMAT_VERSION, GROUND_TRUTH, IMAGES_DIR, LABEL_COLUMNS,
    METADATA, ORIENTATION, ORIENTATIONS, RECORDING, STRUCTURAL_KEYS, UNITS, DemoImage,
    DemonstrationError, PhaseLabel,
)
from .tables import _format_rows, _numbers, _read_table, _read_text, _table_err
from .units import _DIMENSION, _UNITS, _unit_key

#: Most pixels of an image read (4096 x 4096; the top camera's are 640 x 480): a small PNG can
#: claim a size that would take gigabytes to decode.
MAX_IMAGE_PIXELS = 4096 * 4096
#: Most levels of objects and lists in metadata.json.
MAX_JSON_DEPTH = 100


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
            raise DemonstrationError(folder, "already exists", hint="pass --overwrite (or overwrite=True) to"
                                     " replace it, or write to another folder")
        if not folder.is_dir() or folder.is_symlink():
            raise DemonstrationError(folder, "exists and is not a folder; refusing to replace it",
                                     hint="remove it or write to another folder")
        if not (folder / METADATA).is_file() and any(folder.iterdir()):
            raise DemonstrationError(folder, f"is not a demonstration folder (no {METADATA});"
                                     " refusing to replace it", hint="write to another folder")
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = fresh_dir(folder.parent, f".{folder.name}.", ".tmp")
    except OSError as exc:
        raise DemonstrationError(folder, f"cannot be created: {exc.strerror or exc}",
                                 hint="check the path and write permission") from None
    try:
        _write_contents(tmp, demo, meta, labels)
        swap_into_place(tmp, folder)
    except OSError as exc:
        raise DemonstrationError(folder, f"could not be written: {exc.strerror or exc}",
                                 hint="check free disk space and write permission; nothing"
                                 " was written") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return folder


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

def _depth(value: Any) -> int:
    """How many levels of lists and objects ``value`` nests (without recursion)."""
    deepest, stack = 0, [(value, 0)]
    while stack:
        v, d = stack.pop()
        if isinstance(v, (dict, list)):
            d += 1
            deepest = max(deepest, d)
            stack.extend((c, d) for c in (v.values() if isinstance(v, dict) else v))
    return deepest


def _png_size(path: Path) -> tuple[int, int] | None:
    """(width, height) from a PNG's header, None if it does not start like a PNG."""
    with open(path, "rb") as f:
        head = f.read(24)
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        return None
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def _read_png(path: Path) -> np.ndarray:
    import warnings

    from PIL import Image, UnidentifiedImageError
    try:
        size = _png_size(path)
        if size is not None and size[0] * size[1] > MAX_IMAGE_PIXELS:
            raise DemonstrationError(path, f"the image is {size[0]} x {size[1]} pixels; at most"
                                     f" {MAX_IMAGE_PIXELS:,} pixels are read", hint="a top-camera image is"
                                     f" 640 x 480: replace the file, or remove its entry from {METADATA}")
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            im_file = Image.open(path)          # reads the header only
        with im_file as im:
            if im.width * im.height > MAX_IMAGE_PIXELS:     # not a PNG header we could read above
                raise DemonstrationError(path, f"the image is {im.width} x {im.height} pixels; at most"
                                         f" {MAX_IMAGE_PIXELS:,} pixels are read")
            im.load()
            if im.mode not in ("L", "RGB", "RGBA"):
                im = im.convert("RGBA" if "A" in im.mode or "transparency" in im.info else
                                "L" if im.mode in ("1", "I;16", "I", "F") else "RGB")
            return np.asarray(im, dtype=np.uint8).copy()
    except DemonstrationError:
        raise
    except (OSError, UnidentifiedImageError, ValueError, Image.DecompressionBombError,
            Image.DecompressionBombWarning) as exc:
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
                                 hint="a bare CSV recording is read with `knowexec demo import FILE.csv` (import_recording)")
    def no_constants(name: str) -> Any:
        raise DemonstrationError(path, f"{name} is not a JSON number",
                                 hint="use null or a finite number")
    try:
        data = json.loads(_read_text(path, METADATA), parse_constant=no_constants)
    except json.JSONDecodeError as exc:
        raise DemonstrationError(path, f"not valid JSON: {exc.msg}", line=exc.lineno) from None
    except ValueError as exc:      # e.g. an integer of more than 4300 digits
        raise DemonstrationError(path, f"not valid JSON: {exc}") from None
    except RecursionError:
        raise DemonstrationError(path, f"not valid JSON: it nests deeper than {MAX_JSON_DEPTH} levels") from None
    depth = _depth(data)
    if depth > MAX_JSON_DEPTH:
        raise DemonstrationError(path, f"nests {depth} levels deep; at most {MAX_JSON_DEPTH}",
                                 hint="metadata is a few levels of objects and lists")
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
    if data["orientation"] != ORIENTATIONS[v]:     # a version-1 folder is read onto the branch
        raise DemonstrationError(path, f"expected {ORIENTATIONS[v]!r} (R = Rz(yaw) Ry(pitch)"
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
