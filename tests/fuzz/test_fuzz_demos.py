"""The demonstration parsers under fuzzing (fast subset of ``benchmarks/fuzz.py``), and the
defects the fuzzing found, each as a regression test."""
from __future__ import annotations

import json
import time
from pathlib import Path

import pytest
from hypothesis import given

import fuzz_demos
from fuzz_common import fast, run_case
from knowexec.knowledge.demos import DemonstrationError, import_recording, read_demonstration


@fast(70)
@given(fuzz_demos.csv_case())
def test_recordings_import_or_fail_cleanly(case):
    run_case(fuzz_demos.TARGET, case)


@fast(60)
@given(fuzz_demos.folder_case())
def test_demonstration_folders_read_or_fail_cleanly(case):
    run_case(fuzz_demos.TARGET, case)


# ----------------------------------------------------------------------------- regressions

def folder(tmp_path: Path, metadata: dict | None = None, raw: bytes | None = None, **files: bytes) -> Path:
    """The fuzzer's valid base folder, with metadata.json changed (``metadata`` keys merged,
    or ``raw`` bytes) and other files replaced."""
    case = fuzz_demos.FolderCase(raw, None, None, None, True)
    demo = fuzz_demos.write_folder(case, tmp_path)
    if metadata is not None:
        meta = json.loads((demo / "metadata.json").read_text()) | metadata
        (demo / "metadata.json").write_text(json.dumps(meta))
    for name, data in files.items():
        (demo / name.replace("__", "/").replace("/csv", ".csv").replace("/png", ".png")).write_bytes(data)
    return demo


def refused(demo: Path, *words: str) -> DemonstrationError:
    with pytest.raises(DemonstrationError) as info:
        read_demonstration(demo, load_images=True)
    for w in words:
        assert w in str(info.value), str(info.value)
    return info.value


BIG = 10 ** 400          # JSON integers have no limit; a float stops at 1.8e308


@pytest.mark.parametrize("metadata, words", [
    ({"rate_hz": BIG}, ("rate_hz", "expected a positive number")),
    ({"images": [{"file": "images/roll_01_begin.png", "t": BIG, "label": "begin", "roll": 1}]},
     ("images[0].t", "expected a time in s")),
    ({"camera": {"intrinsics": [[BIG, 0, 0], [0, 1, 0], [0, 0, 1]]}}, ("camera.intrinsics", "finite numbers")),
])
def test_integers_too_large_for_a_float(tmp_path, metadata, words):
    # was: OverflowError (int too large to convert to float)
    refused(folder(tmp_path, metadata), *words)


def test_a_rate_too_large_for_a_float_is_refused(tmp_path):
    # was: OverflowError
    path = tmp_path / "r.csv"
    path.write_text("t,x,y,z,roll,pitch,yaw,fx,fy,fz,tx,ty,tz\n" + "0," * 12 + "0\n" + "0.01," + "0," * 11 + "0\n")
    with pytest.raises(DemonstrationError, match="rate_hz must be a positive number"):
        import_recording(path, rate_hz=BIG)


def test_metadata_nested_too_deep(tmp_path):
    # was: RecursionError from the JSON decoder
    base = fuzz_demos.base_files()["metadata.json"][:-2]
    refused(folder(tmp_path, raw=base + b', "notes": ' + b"[" * 100_000 + b"]" * 100_000 + b"}\n"), "nests deeper")
    refused(folder(tmp_path / "b", raw=base + b', "notes": ' + b"[" * 500 + b"]" * 500 + b"}\n"),
            "nests 501 levels deep")


def test_metadata_with_an_integer_of_5000_digits(tmp_path):
    # was: ValueError (Exceeds the limit (4300 digits) for integer string conversion)
    refused(folder(tmp_path, raw=fuzz_demos.base_files()["metadata.json"][:-2] + b', "seed": ' + b"9" * 5000 + b"}\n"),
            "not valid JSON")


def test_a_lone_carriage_return_in_a_recording(tmp_path):
    # was: _csv.Error (new-line character seen in unquoted field); a lone CR ends a line
    rows = fuzz_demos.base_files()["recording.csv"].replace(b"\n0.01,0.0,", b"\n0.01,0\r.0,", 1)
    refused(folder(tmp_path, recording__csv=rows), "recording.csv:3", "2 cells")
    old_mac = fuzz_demos.base_files()["recording.csv"].replace(b"\n", b"\r")
    assert read_demonstration(folder(tmp_path / "mac", recording__csv=old_mac)).n_samples == 20


def test_a_quote_does_not_run_on_into_the_next_line(tmp_path):
    # was: the quote ran on into the next line (rows merged: an error naming the wrong cell, or an
    # IndexError where numpy's parser lost a row)
    from knowexec.knowledge.demos import read_ground_truth

    labels = b't_start,t_end,phase,roll\n0.0,0.05,reach,"1\n0.05,0.15,roll,1\n'
    assert [lab.phase for lab in read_ground_truth(folder(tmp_path, ground_truth__labels__csv=labels))] == \
        ["reach", "roll"]


def test_a_png_claiming_a_huge_size(tmp_path):
    # was: PIL.Image.DecompressionBombError (60000 x 60000 pixels claimed by a 100-byte file)
    demo = folder(tmp_path, images__roll_01_end__png=fuzz_demos.header_only_png(60000, 60000))
    refused(demo, "roll_01_end.png", "60000 x 60000 pixels")


def test_a_png_that_decodes_to_432_megabytes_is_refused_before_decoding(tmp_path):
    # was: decoded (432 MB, and as much again for the array) from a ~400 kB file
    demo = folder(tmp_path, images__roll_01_end__png=fuzz_demos.bomb_png())
    t0 = time.perf_counter()
    refused(demo, "12000 x 12000 pixels")
    assert time.perf_counter() - t0 < 1.0
