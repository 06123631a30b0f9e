"""Hostile or odd spec files are refused by name, with their line, quickly and without a
traceback; every problem of a file is reported at once."""
from __future__ import annotations

import time

import pytest

from kb_helpers import SEGMENT, TASK
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.yamlfile import MAX_BYTES, MAX_DEPTH

VOCAB = default_vocabulary()

DRAWER = """\
object: d
kind: drawer
mass: 2.0
friction: {static: 8.0, coulomb: 5.0}
travel: 0.3
"""

#: The "billion laughs": nine levels of nine aliases (a 468-byte file that expands to 10^9 items).
BOMB = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{c}: &{c} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n" for p, c in zip("abcdefgh", "bcdefghi"))


def err(path, *words):
    with pytest.raises(SpecError) as info:
        load_spec_file(path, VOCAB)
    text = str(info.value)
    for w in words:
        assert w in text, text
    assert "Traceback" not in text
    return info.value


def test_an_alias_bomb_is_refused_at_once(write):
    path = write("bomb.yaml", BOMB)
    t0 = time.perf_counter()
    e = err(path, "YAML anchors (&a) are not supported")
    assert time.perf_counter() - t0 < 1.0 and e.line == 1


def test_aliases_and_anchors_are_refused(write):
    err(write("a.yaml", "object: d\nkind: drawer\npose: *p\n"), "YAML aliases (*p) are not supported")
    text = SEGMENT.replace("threshold: 0.002", "threshold: &t 0.002\ntimeout: *t")
    err(write("s.yaml", text), "YAML anchors (&t)")


@pytest.mark.parametrize("value, words", [
    ("!!float abc", "'abc' cannot be read as a float"),
    ("!!bool maybe", "'maybe' cannot be read as a bool"),
    ("!!int x", "'x' cannot be read as a int"),
    ("!!timestamp 2024-01-01", "the YAML tag !!timestamp is not supported"),
    ("!!python/object:os.system x", "the YAML tag !!python/object:os.system is not supported"),
    ("!custom 3", "the YAML tag !custom is not supported"),
])
def test_explicit_tags_other_than_the_plain_types_are_refused(write, value, words):
    e = err(write("o.yaml", DRAWER.replace("mass: 2.0", f"mass: {value}")), words)
    assert e.line == 3


def test_plain_tags_still_work(write):
    (obj,) = load_spec_file(write("o.yaml", DRAWER.replace("mass: 2.0", "mass: !!float 2")), VOCAB)
    assert obj.mass == 2.0


@pytest.mark.parametrize("text, words, line", [
    (DRAWER.replace("kind: drawer", "kind: drawer\x00"), "the control character U+0000 (NUL)", 2),
    (DRAWER + 'mesh_note: "\\ud800"\n', "an unpaired surrogate U+D800", 6),
    (DRAWER.replace("object: d", 'object: "d\\x07"'), "the control character U+0007 (BEL)", 1),
])
def test_control_characters_and_surrogates_are_refused_by_name(write, text, words, line):
    e = err(write("o.yaml", text), words)
    assert e.line == line


def test_deep_nesting_is_refused_before_it_is_built(write):
    deep = "parameters: " + "[" * 1000 + "]" * 1000 + "\n"
    e = err(write("s.yaml", SEGMENT + deep), f"nests deeper than {MAX_DEPTH} levels")
    assert e.line == 22


def test_a_huge_file_is_refused_by_its_size(write):
    path = write("big.yaml", DRAWER + "# " + "x" * MAX_BYTES + "\n")
    err(path, "a spec file is at most")


@pytest.mark.parametrize("old, new, field", [
    ("mass: 2.0", "mass: .inf", "mass"),
    ("static: 8.0", "static: .inf", "friction.static"),
    ("travel: 0.3", "travel: 1e400", "travel"),
    ("mass: 2.0", "mass: .NaN", "mass"),
])
def test_numbers_must_be_finite(write, old, new, field):
    e = err(write("o.yaml", DRAWER.replace(old, new)), "expected a finite number")
    assert e.field == field


def test_a_nan_in_free_parameters_is_refused_too(write):
    e = err(write("s.yaml", SEGMENT + "parameters: {case: I, gamma: .nan}\n"), "finite number")
    assert e.field == "parameters.gamma"


def test_huge_whole_numbers_are_refused(write):
    err(write("o.yaml", DRAWER.replace("mass: 2.0", "mass: " + "9" * 400)), "out of range")


def test_dates_read_as_text(write):
    (seg,) = load_spec_file(write("s.yaml", SEGMENT + "parameters: {recorded: 2024-01-01}\n"), VOCAB)
    assert seg.parameters["recorded"] == "2024-01-01"


def test_model_file_names_are_checked(write):
    long_name = "m" * 300 + ".gmm"
    e = err(write("s.yaml", SEGMENT.replace("name: master.gmm", f"name: {long_name}")), "name is too long")
    assert e.field == "model[0].modelfile[0].name"
    err(write("s.yaml", SEGMENT.replace("name: master.gmm", 'name: "ma\\0ster.gmm"')), "U+0000 (NUL)")


def test_references_must_stay_below_the_specs_folder_unless_allowed(write, spec_dir):
    outside = spec_dir.parent / f"{spec_dir.name}_elsewhere"
    outside.mkdir()
    (outside / "m.gmm").write_text((spec_dir / "master.gmm").read_text())
    text = SEGMENT.replace("name: master.gmm", f"name: ../{outside.name}/m.gmm")
    path = write("s.yaml", text)
    err(path, "is outside the folder of the loaded spec", "--allow-outside")
    (seg,) = load_spec_file(path, VOCAB, allow_outside=True)
    assert seg.model[0].modelfile[0].path == (outside / "m.gmm").resolve()


def test_two_documents_with_one_name_are_refused(write):
    e = err(write("two.yaml", DRAWER + "---\n" + DRAWER.replace("mass: 2.0", "mass: 3.0")),
             "object 'd' is defined twice in this file (also at line 1)")
    assert e.line == 7


def test_every_problem_of_a_file_is_reported_at_once(write):
    text = TASK.replace("threshold: 0.01", "threshold: 0.01, primitive: roll") + """\
---
object: d
kind: drawer
pose: [[1,0,0,0],[0,1,0,0],[0,0,2,0],[0,0,0,1]]
friction: {static: 1.0, coulomb: 2.0}
colour: red
"""
    path = write("many.yaml", text.replace("- reach.yaml", "- missing.yaml"))
    e = err(path, "segment file not found", "off orthonormal", "static >= coulomb", "unknown key 'colour'")
    assert len(e.others) == 3                          # the four, none twice, no consequence
    fields = [e.field, *(o.field for o in e.others)]
    assert {"segments[0]", "pose", "friction.static", "colour"} <= set(fields)
    lines = [e.line, *(o.line for o in e.others)]
    assert lines == sorted(lines)                      # in the order of the file


def test_scalars_read_as_yaml_1_2_core_not_yaml_1_1(write):
    """YAML 1.1 surprises are gone: 010 is ten, 1:30 and 1_000 are text, yes/on are text."""
    (seg,) = load_spec_file(write("s.yaml", SEGMENT + "parameters: {a: 010, b: 1:30, c: 1_000, d: yes, e: on, "
                                                      "f: true, g: 0x1f}\n"), VOCAB)
    assert seg.parameters == {"a": 10, "b": "1:30", "c": "1_000", "d": "yes", "e": "on", "f": True, "g": 31}
    err(write("o.yaml", DRAWER.replace("mass: 2.0", "mass: 1_0")), "positive mass")
