"""Fuzz target 3: the demonstration parsers (``knowledge.demos``).

Two kinds of case:

* **a user's CSV** for ``import_recording``: named columns in any order, aliases and units
  in the header (``x [mm]``, ``roll_deg``, ``tau_x_Nmm``, quaternions), unread columns,
  delimiters, comments, a BOM; rows with odd cells (empty, ``nan``, ``1e400``, quotes, a
  bare ``\\r``, NUL) and odd times (repeats, steps in ms); ``rate_hz`` odd too; then text
  and byte mutations;
* **a demonstration folder** for ``read_demonstration`` (and ``read_ground_truth``,
  ``list_demonstrations``, ``import_recording`` of the folder): a valid folder written by
  ``write_demonstration`` with images and labels, then ``metadata.json`` mutated as data
  (keys dropped, added, renamed; huge numbers, deep nesting) or as text, ``recording.csv``
  and ``labels.csv`` as text, images removed, truncated, replaced by garbage or by a PNG
  that decodes to hundreds of megabytes.

The property: each read returns or raises a user error; what reads with its images writes
back (also over itself) without leaving a partial folder.
"""
from __future__ import annotations

import json
import math
import struct
import zlib
from dataclasses import dataclass
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import strategies as st

from fuzz_common import (
    OK, Target, encoded, file_names, mutated_bytes, mutated_data, mutated_text, outcome_of,
)

# ----------------------------------------------------------------------------- CSV cases

#: Header names per quantity (aliases of docs/demonstrations.md §6, and near misses).
NAMES = {
    "t": ("t", "time", "timestamp", "stamp", "Time", "TIME", "t_s"),
    "x": ("x", "px", "p_x", "pos_x", "position_x", "pos-x", "Pos X"),
    "y": ("y", "py", "pos_y", "position y"),
    "z": ("z", "pz", "pos_z"),
    "roll": ("roll", "Roll"), "pitch": ("pitch",), "yaw": ("yaw", "YAW"),
    "fx": ("fx", "f_x", "force_x"), "fy": ("fy", "force_y"), "fz": ("fz", "force-z"),
    "tx": ("tx", "tau_x", "torque_x", "mx", "moment_x"), "ty": ("ty", "taux", "m_y"), "tz": ("tz", "tau_z"),
    "qw": ("qw", "q_w", "quat_w"), "qx": ("qx", "quaternion_x"), "qy": ("qy",), "qz": ("qz", "q_z"),
}
UNITS = {"t": ("s", "ms", "sec", "min", "h"), "x": ("m", "mm", "cm", "in", "N"), "roll": ("rad", "deg", "°", "grad"),
         "fx": ("N", "kN", "m"), "tx": ("Nm", "N·m", "N*m", "Nmm", "N.m", "N m", "ft-lb"), "qw": ("1", "-", "m")}
FACTOR = {"ms": 1e3, "mm": 1e3, "cm": 1e2, "deg": 180 / math.pi, "°": 180 / math.pi, "Nmm": 1e3}
EXTRA_COLUMNS = ("index", "joint_1", "rx", "ry", "rz", "x_in", "fx [kN]", "", "t", "x [mm]", "qx", "#", '"x"')
ODD_CELLS = ("", " ", "nan", "NaN", "inf", "-inf", "1e400", "-1e400", "abc", "1,5", "0x10", "1_0", '"1"', '"',
             "1\r2", "\r", "\x00", "1e308", "-1e308", "5e-324", "١", "1e", "--1", "9" * 400)


def _unit_of(q: str) -> str:
    return {"y": "x", "z": "x", "pitch": "roll", "yaw": "roll", "fy": "fx", "fz": "fx", "ty": "tx", "tz": "tx",
            "qx": "qw", "qy": "qw", "qz": "qw"}.get(q, q)


@st.composite
def header_cell(draw, q: str) -> tuple[str, float]:
    """A header naming quantity ``q`` (with a unit, often), and the factor its values take."""
    name = draw(st.sampled_from(NAMES[q]))
    form = draw(st.sampled_from(("plain", "bracket", "paren", "underscore")))
    if form == "plain":
        return name, 1.0
    unit = draw(st.sampled_from(UNITS[_unit_of(q)]))
    cell = {"bracket": f"{name} [{unit}]", "paren": f"{name} ({unit})", "underscore": f"{name}_{unit}"}[form]
    return cell, FACTOR.get(unit, 1.0)


@st.composite
def csv_text(draw) -> str:
    """A user's recording: named columns in any order, rows of samples, odd cells here and there."""
    orientation = draw(st.sampled_from((("roll", "pitch", "yaw"), ("qw", "qx", "qy", "qz"), ("roll", "qw"), ())))
    quantities = [q for q in ("t", "x", "y", "z", *orientation, "fx", "fy", "fz", "tx", "ty", "tz")
                  if draw(st.integers(0, 30)) > 0]
    columns = [draw(header_cell(q)) for q in quantities]
    columns += [(c, 1.0) for c in draw(st.lists(st.sampled_from(EXTRA_COLUMNS), max_size=2))]
    order = draw(st.permutations(range(len(columns))))
    columns = [columns[i] for i in order]
    quantities_in_order = [quantities[i] if i < len(quantities) else None for i in order]
    n = draw(st.sampled_from((0, 1, 2, 3, 5, 20, 200)))
    step = draw(st.sampled_from((0.01, 0.001, 1e-9, 0.0, -0.01, 1e300)))
    t0 = draw(st.sampled_from((0.0, 1000.0, -5.0, 1e308)))
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    rows = []
    for i in range(n):
        row = []
        for (cell, factor), q in zip(columns, quantities_in_order):
            v = t0 + i * step if q == "t" else (1.0 if q == "qw" else 0.0 if q in ("qx", "qy", "qz")
                                                 else rng.normal() * 0.1)
            row.append(repr(float(v * factor)))
        rows.append(row)
    for _ in range(draw(st.integers(0, 2))):           # odd cells
        if rows:
            i, j = draw(st.integers(0, n - 1)), draw(st.integers(0, len(columns) - 1))
            rows[i][j] = draw(st.one_of(st.sampled_from(ODD_CELLS), st.floats().map(repr)))
    delim = draw(st.sampled_from((",", ";", "\t", ", ")))
    lines = [delim.join(c for c, _ in columns)] + [delim.join(r) for r in rows]
    if draw(st.booleans()):
        lines.insert(0, draw(st.sampled_from(("# exported from my arm", "", "#", "\ufeff# x"))))
    return "\n".join(lines) + draw(st.sampled_from(("\n", "", "\r\n", "\n\n#end\n")))


CSV_SNIPPETS = ("\r", "\r\n", "\n", ",", ";", "\t", '"', "'", "#", "\x00", "\ufeff", "\u2028", ",,,,", "nan",
                "1e400", "\n" * 3, ",".join(["1"] * 14) + "\n", "a" * 100_000)


@st.composite
def rate(draw) -> float | None:
    return draw(st.one_of(st.none(), st.sampled_from((100.0, 1000.0, 0.0, -1.0, math.nan, math.inf, 1e-300,
                                                      1e308, 10 ** 400, True, 99.0)), st.floats()))


@dataclass(frozen=True)
class CsvCase:
    data: bytes
    rate_hz: Any


@st.composite
def csv_case(draw) -> CsvCase:
    text = draw(csv_text())
    if draw(st.integers(0, 2)) == 0:
        text = draw(mutated_text(text, CSV_SNIPPETS))
    data = encoded(text)
    if draw(st.integers(0, 6)) == 0:
        data = draw(mutated_bytes(data))
    if draw(st.integers(0, 8)) == 0:
        data = b"\xef\xbb\xbf" + data
    return CsvCase(data, draw(rate()))


# ----------------------------------------------------------------------------- folder cases

def _png_chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body) & 0xFFFFFFFF)


def png(width: int, height: int, mode: int = 2, rows: bytes | None = None) -> bytes:
    """A PNG of ``width`` x ``height`` (colour type ``mode``: 0 grey, 2 RGB) of zeros, built
    row by row so a huge one costs no memory here (it compresses ~1000:1)."""
    channels = {0: 1, 2: 3, 6: 4}[mode]
    comp = zlib.compressobj(9)
    row = b"\x00" * (1 + width * channels)
    body = rows if rows is not None else b"".join(comp.compress(row) for _ in range(height)) + comp.flush()
    return (b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, mode, 0, 0, 0))
            + _png_chunk(b"IDAT", body) + _png_chunk(b"IEND", b""))


@cache
def bomb_png() -> bytes:
    """A ~400 kB PNG that decodes to 12000 x 12000 RGB: 432 MB."""
    return png(12000, 12000)


def header_only_png(width: int, height: int) -> bytes:
    """A PNG header claiming a size its (empty) data does not have."""
    return png(width, height, rows=zlib.compress(b""))


IMAGE_DAMAGE = ("delete", "truncate", "garbage", "empty", "grey16", "huge_header", "bomb", "folder")


@dataclass(frozen=True)
class FolderCase:
    metadata: bytes | None          # None: as written
    recording: bytes | None
    labels: bytes | None
    image: str | None               # an IMAGE_DAMAGE, or None
    load_images: bool


@cache
def base_files() -> dict[str, bytes]:
    """The files of a valid demonstration folder (two images, labels), written once."""
    import tempfile

    from knowexec.knowledge.demos import DemoImage, Demonstration, PhaseLabel, write_demonstration

    t = np.arange(20) / 100.0
    data = np.zeros((20, 12))
    data[:, 3] = np.pi
    images = [DemoImage("images/roll_01_begin.png", 0.0, "begin", 1, np.zeros((4, 5, 3), np.uint8)),
              DemoImage("images/roll_01_end.png", 0.19, "end", 1, np.full((4, 5), 7, np.uint8))]
    meta = {"task": "dough_rolling", "seed": 3, "camera": {
        "intrinsics": [[600.0, 0.0, 320.0], [0.0, 600.0, 240.0], [0.0, 0.0, 1.0]],
        "pose": [[1, 0, 0, 0.5], [0, -1, 0, 0.0], [0, 0, -1, 1.2], [0, 0, 0, 1]],
        "homography": [[0.0012, 0, -0.38], [0, -0.0012, 0.29], [0, 0, 1]], "image_size": [640, 480]},
        "world": {"dough": {"volume": 0.0003}}, "notes": ["free", {"x": 1}]}
    labels = [PhaseLabel(0.0, 0.05, "reach", 1), PhaseLabel(0.05, 0.15, "roll", 1), PhaseLabel(0.15, 0.19, "back", 1)]
    with tempfile.TemporaryDirectory() as d:
        folder = write_demonstration(Path(d) / "demo_001", Demonstration(t, data, 100.0, images, meta), labels)
        return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


METADATA_KEYS = ("format", "version", "task", "rate_hz", "frame", "units", "orientation", "source", "seed",
                 "images", "camera", "notes", "world", "import", "file", "t", "label", "roll", "intrinsics",
                 "pose", "homography", "image_size", "distortion")
JSON_SNIPPETS = ("NaN", "Infinity", "-Infinity", "1e400", "9" * 5000, "[" * 100_000, '"\\ud800"', '"\\u0000"',
                 "\x00", "{", "}", ",", '"', "null", "true", '{"a": 1, "a": 2}', "\ufeff", "//", "\n")


def _json_bytes(data: Any) -> bytes | None:
    try:
        return json.dumps(data, ensure_ascii=False, allow_nan=True).encode("utf-8", "surrogatepass")
    except (RecursionError, ValueError, TypeError):
        return None


@st.composite
def metadata_bytes(draw) -> bytes | None:
    text = base_files()["metadata.json"].decode()
    how = draw(st.sampled_from(("as written", "data", "data", "text", "deep")))
    if how == "data":
        meta = draw(mutated_data(json.loads(text), METADATA_KEYS,
                                 extra=file_names(("images/roll_01_begin.png", "images/../recording.csv"))))
        out = _json_bytes(meta)
        return out if out is not None else b"[" * 100_000
    if how == "text":
        return encoded(draw(mutated_text(text, JSON_SNIPPETS)))
    if how == "deep":
        depth = draw(st.sampled_from((500, 5_000, 100_000)))
        return text[:-2].encode() + b', "notes": ' + b"[" * depth + b"]" * depth + b"}\n"
    return None


RECORDING_SNIPPETS = CSV_SNIPPETS + ("t,x,y,z,roll,pitch,yaw,fx,fy,fz,tx,ty,tz\n", "0.0," + "0," * 11 + "0\n")


@st.composite
def folder_case(draw) -> FolderCase:
    files = base_files()
    recording = labels = None
    if draw(st.integers(0, 2)) == 0:
        recording = encoded(draw(mutated_text(files["recording.csv"].decode(), RECORDING_SNIPPETS)))
    if draw(st.integers(0, 3)) == 0:
        labels = encoded(draw(mutated_text(files["ground_truth/labels.csv"].decode(), RECORDING_SNIPPETS)))
    image = draw(st.one_of(st.none(), st.sampled_from(IMAGE_DAMAGE)))
    return FolderCase(draw(metadata_bytes()), recording, labels, image, draw(st.booleans()))


def _damage_image(path: Path, how: str, draw_bytes: bytes) -> None:
    if how == "delete":
        path.unlink()
    elif how == "truncate":
        path.write_bytes(path.read_bytes()[: len(draw_bytes) % 60])
    elif how == "garbage":
        path.write_bytes(draw_bytes)
    elif how == "empty":
        path.write_bytes(b"")
    elif how == "grey16":
        from PIL import Image
        Image.fromarray(np.full((3, 3), 1000, np.uint16)).save(path, format="PNG")
    elif how == "huge_header":
        path.write_bytes(header_only_png(60000, 60000))
    elif how == "bomb":
        path.write_bytes(bomb_png())
    elif how == "folder":
        path.unlink()
        path.mkdir()


def write_folder(case: FolderCase, folder: Path) -> Path:
    demo = folder / "demo_001"
    for name, data in base_files().items():
        (demo / name).parent.mkdir(parents=True, exist_ok=True)
        (demo / name).write_bytes(data)
    for name, data in (("metadata.json", case.metadata), ("recording.csv", case.recording),
                       ("ground_truth/labels.csv", case.labels)):
        if data is not None:
            (demo / name).write_bytes(data)
    if case.image is not None:
        _damage_image(demo / "images" / "roll_01_end.png", case.image, case.metadata or b"\x89PNG\r\n")
    return demo


def cases() -> st.SearchStrategy[CsvCase | FolderCase]:
    return st.one_of(csv_case(), folder_case())


def check(case: CsvCase | FolderCase, folder: Path) -> str:
    from knowexec.knowledge.demos import (
        import_recording, list_demonstrations, read_demonstration, read_ground_truth, write_demonstration,
    )

    if isinstance(case, CsvCase):
        path = folder / "recording.csv"
        path.write_bytes(case.data)
        return outcome_of(lambda: import_recording(path, rate_hz=case.rate_hz))
    demo_dir = write_folder(case, folder)
    read: list = []
    result = outcome_of(lambda: read.append(read_demonstration(demo_dir, load_images=case.load_images)))
    outcome_of(lambda: read_ground_truth(demo_dir))
    outcome_of(lambda: list_demonstrations(folder))
    outcome_of(lambda: import_recording(demo_dir))
    if result == OK and case.load_images:        # what reads with its images writes back, also over itself
        write_demonstration(folder / "copy", read[0])
        write_demonstration(folder / "copy", read[0], overwrite=True)
        read_demonstration(folder / "copy", load_images=True)
    return result


def describe(case: CsvCase | FolderCase) -> str:
    if isinstance(case, CsvCase):
        return f"import_recording(rate_hz={case.rate_hz!r}) of {len(case.data)} bytes: {case.data[:1500]!r}"
    return (f"folder: image {case.image}, load_images {case.load_images}, metadata "
            f"{None if case.metadata is None else case.metadata[:800]!r}, recording "
            f"{None if case.recording is None else case.recording[:300]!r}, labels "
            f"{None if case.labels is None else case.labels[:300]!r}")


def warm() -> None:
    base_files()


TARGET = Target("demos", cases(), check, describe, warm)
