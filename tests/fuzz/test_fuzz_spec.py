"""The spec parser under fuzzing (fast subset of ``benchmarks/fuzz.py``), and the defects
the fuzzing found, each as a regression test."""
from __future__ import annotations

import time
from pathlib import Path

import pytest
from hypothesis import given

import fuzz_spec
from fuzz_common import USER_ERROR, fast, run_case
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge import loader
from knowexec.knowledge.errors import MAX_SHOWN, SpecError
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.yamlfile import MAX_NODES

VOCAB = default_vocabulary()
IDENTITY = "[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]"
SEGMENT = f"id: 1.0\nobject: drawer\nattractor: {IDENTITY}\nthreshold: 0.01\n"


@fast(80)
@given(fuzz_spec.structure_case())
def test_mutated_spec_data_loads_or_fails_cleanly(case):
    run_case(fuzz_spec.TARGET, case)


@fast(80)
@given(fuzz_spec.text_case())
def test_mutated_spec_text_loads_or_fails_cleanly(case):
    run_case(fuzz_spec.TARGET, case)


def test_the_seeds_are_the_real_specs():
    labels = [label for label, _, _ in fuzz_spec.seeds()]
    assert "knowledge/shipped/drawer/drawer_opening.yaml" in labels
    assert any(label.startswith("README.md example") for label in labels)
    assert any(label.startswith("spec-format.md example") for label in labels)


# ----------------------------------------------------------------------------- regressions

def refused(tmp_path: Path, text: str | bytes, *words: str) -> SpecError:
    path = tmp_path / "s.yaml"
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    with pytest.raises(SpecError) as info:
        load_spec_file(path, VOCAB)
    for w in words:
        assert w in str(info.value), str(info.value)
    return info.value


@pytest.mark.parametrize("args", ["[1, 2]", "ab", "5", "[{x: 1}]"])
def test_an_unknown_condition_kind_with_arguments_that_are_not_a_mapping(tmp_path, args):
    # was: TypeError / ValueError from dict(args) after the (non-blocking) unknown-kind error
    refused(tmp_path, SEGMENT + f"stop: {{bogus: {args}}}\n", "unknown condition kind 'bogus'")
    refused(tmp_path, SEGMENT + f"abort: {{all: [{{bogus: {args}}}]}}\n", "field 'abort.all[0].bogus'")


def test_a_seq_or_map_tag_on_a_plain_value_is_refused(tmp_path):
    # was: TypeError (unhashable list) for a key; a silently empty list for a value
    refused(tmp_path, "!!seq task: drawer_opening\n" + SEGMENT, "is a plain value, not a seq")
    refused(tmp_path, SEGMENT + "primitive: !!seq abc\n", "field 'primitive'", "not a seq")
    refused(tmp_path, SEGMENT + "parameters: !!map x\n", "not a map")
    refused(tmp_path, SEGMENT + "parameters: !!seq {a: 1}\n", "the YAML tag !!seq is on a mapping")


def test_a_model_file_name_too_long_in_bytes(tmp_path):
    # was: OSError (File name too long): 204 characters, but 404 bytes in UTF-8
    name = "é" * 200 + ".txt"
    text = SEGMENT + ("model:\n- modeltype: CDS\n  modelfile:\n  - {name: " + name
                      + ", input: {type: Position, dim: [x]}, output: {type: Velocity, dim: [x]}}\n")
    refused(tmp_path, text, "the model file name is too long")


def test_a_segment_file_name_too_long_in_bytes(tmp_path):
    text = "task: t\nname: d\nsequence: [1]\nsegments: [" + "ü" * 130 + ".yaml]\n"
    refused(tmp_path, text, "the segment file name is too long")


def test_a_file_of_many_values_is_refused_quickly(tmp_path):
    # was: a 500 kB list of 250,000 numbers read for 30 s (PyYAML parses ~20,000 values a second)
    t0 = time.perf_counter()
    refused(tmp_path, SEGMENT + "parameters: {x: [" + ",".join(["1"] * 250_000) + "]}\n",
            f"more than {MAX_NODES:,} YAML values")
    refused(tmp_path, "---\n" * 200_000, f"more than {MAX_NODES:,} YAML values")
    assert time.perf_counter() - t0 < 6.0


def test_a_spec_within_the_limits_still_loads(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(SEGMENT + "parameters: {x: [" + ",".join(["1"] * (MAX_NODES // 2)) + "]}\n")
    (spec,) = load_spec_file(path, VOCAB)
    assert len(spec.parameters["x"]) == MAX_NODES // 2


def test_the_lines_of_a_task_are_grouped_once_not_once_per_segment(tmp_path, monkeypatch):
    # was: every inline segment scanned the lines of the whole file (a 9,000-segment task: 576 s)
    reads = []

    class CountingLines(dict):
        def items(self):
            reads.append(1)
            return super().items()

    real = loader.read_docs

    def counting_read_docs(path):
        return [type(d)(d.path, d.data, CountingLines(d.lines), d.index) for d in real(path)]

    monkeypatch.setattr(loader, "read_docs", counting_read_docs)
    segments = "".join(f"- {{id: {i}, object: d, attractor: {IDENTITY}, threshold: 1}}\n" for i in range(300))
    path = tmp_path / "t.yaml"
    path.write_text("task: t\nname: d\nsequence: [1]\nsegments:\n" + segments)
    (task,) = load_spec_file(path, VOCAB)
    assert len(task.segments) == 300 and task.segments[299].origin.lines["threshold"] == 304
    assert len(reads) <= 3


def test_a_device_is_not_read_as_a_spec():
    # was: read /dev/zero until memory ran out
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero here")
    with pytest.raises(SpecError, match="not a regular file"):
        load_spec_file("/dev/zero", VOCAB)


def test_the_message_of_many_problems_is_capped(tmp_path):
    # was: 70,000 unknown keys made a 12 MB message (every problem, each listing the known keys)
    e = refused(tmp_path, SEGMENT + "".join(f"k{i}: {i}\n" for i in range(300)), "unknown key 'k0'",
                f"and {300 - MAX_SHOWN} more problem(s)")
    assert len(e.others) == 299 and len(str(e).splitlines()) == MAX_SHOWN + 1


def test_a_fuzzed_case_outcome_is_a_user_error(tmp_path):
    case = ("knowledge/shipped/drawer/drawer.yaml", b"object: [\n")
    assert fuzz_spec.check(case, tmp_path) == USER_ERROR
