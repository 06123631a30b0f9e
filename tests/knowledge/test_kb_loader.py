"""YAML specs -> typed specs: good files, and every kind of error naming file, line, field."""
from __future__ import annotations

import numpy as np
import pytest

from kb_helpers import SEGMENT, TABLE_2_3
from knowexec.knowledge.errors import KnowledgeError, SpecError
from knowexec.knowledge.dump import dump_spec_yaml
from knowexec.knowledge.loader import load_spec_file, load_task_file, parse_condition
from knowexec.knowledge.spec import Condition, ObjectSpec, SegmentSpec, TaskSpec
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()


def err(path, needle=None):
    with pytest.raises(SpecError) as e:
        load_spec_file(path, VOCAB)
    if needle:
        assert needle in str(e.value), str(e.value)
    return e.value


# ----------------------------------------------------------------------------- good files

def test_segment_loads_with_fields(write, spec_dir):
    (seg,) = load_spec_file(write("seg.yaml", SEGMENT), VOCAB)
    assert isinstance(seg, SegmentSpec)
    assert seg.id == 2.0 and seg.object == "dough" and seg.threshold == 0.002
    assert seg.attractor.shape == (4, 4) and seg.attractor[2, 2] == -1.0
    cds, gmr = seg.model
    assert cds.modeltype == "CDS" and [f.gmmtype for f in cds.modelfile] == ["Master", "Slave", "Coupling"]
    assert cds.modelfile[2].input.dim == ("*", "*") and cds.modelfile[0].dt == 0.02
    assert gmr.modelfile[0].dt is None and gmr.modelfile[0].gmmtype is None      # the PR2 form: no dt
    assert gmr.modelfile[0].path == (spec_dir / "force.txt").resolve()
    assert seg.stop is None and seg.primitive is None and seg.parameters == {}
    assert seg.source == (spec_dir / "seg.yaml").resolve()


def test_table_2_3_example_loads():
    (seg,) = load_spec_file(TABLE_2_3, VOCAB)
    assert seg.id == 2.0 and seg.object == "dough" and seg.threshold == 0.002
    assert [m.modeltype for m in seg.model] == ["CDS", "GMR", "GMR"]
    assert [f.name for m in seg.model for f in m.modelfile] == [
        "masterGMM.txt", "slaveGMM.txt", "cplGMM.txt", "stiffnessGMM.txt", "forceGMM.txt"]
    assert seg.model[2].modelfile[0].output == seg.model[2].modelfile[0].output.__class__("Force", ("z",))
    assert all(f.path.is_file() for m in seg.model for f in m.modelfile)


def test_optional_fields_and_conditions(write):
    p = write("seg.yaml", SEGMENT + """\
primitive: roll
stop: {all: [{attractor_reached: {}}, {any: [{speed_below: {value: 0.001, for: 0.2}}, {elapsed: {seconds: 5}}]}]}
abort: {force_above: {axis: z, value: 60.0, frame: tool}}
timeout: 20
parameters: {gains: {k: [1, 2, 3]}, case: I}
""")
    (seg,) = load_spec_file(p, VOCAB)
    assert seg.primitive == "roll" and seg.timeout == 20.0 and isinstance(seg.timeout, float)
    assert seg.stop == Condition("all", {}, (
        Condition("attractor_reached", {}),
        Condition("any", {}, (Condition("speed_below", {"value": 0.001, "for": 0.2}),
                              Condition("elapsed", {"seconds": 5})))))
    assert seg.abort == Condition("force_above", {"axis": "z", "value": 60.0, "frame": "tool"})
    assert seg.parameters == {"gains": {"k": [1, 2, 3]}, "case": "I"}


def test_task_with_file_and_inline_segments(write):
    write("segs/reach.yaml", SEGMENT.replace("id: 2.0", "id: 1.0").replace("name: ", "name: ../"))
    p = write("task.yaml", """\
        task: dough_rolling
        name: [dough]
        sequence: [1, 2]
        sequence_direction: {object: dough, principal_component: 2}
        phase: {by: {area: dough}, bounds: [0.012, 0.018, 0.045]}
        stop: {area_at_least: {object: dough, value: 0.045}}
        cycles: 20
        robot: lwr
        world: dough_table
        initial_state: {dough: {radius: 0.05}}
        segments:
        - segs/reach.yaml
        - id: 2
          object: dough
          attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]
          threshold: 0.01
        """)
    t = load_task_file(p, VOCAB)
    assert isinstance(t, TaskSpec) and t.task == "dough_rolling" and t.name == ("dough",)
    assert t.sequence == (1.0, 2.0) and t.cycles == 20 and t.phase.bounds == (0.012, 0.018, 0.045)
    assert t.segment(1.0).source == (p.parent / "segs/reach.yaml").resolve()
    assert t.segment(2.0).source == p.resolve() and t.segment(2.0).model == ()
    assert t.segment(1.0).model[0].modelfile[0].path == (p.parent / "master.gmm").resolve()
    assert t.initial_state == {"dough": {"radius": 0.05}}
    assert t.stop == Condition("area_at_least", {"object": "dough", "value": 0.045})


def test_objects(write):
    drawer, dough, rigid = load_spec_file(write("objs.yaml", """\
        object: drawer
        kind: drawer
        mass: 2
        friction: {static: 8.0, coulomb: 5.0, viscous: 2.0}
        travel: 0.30
        pose: [[1,0,0,0.6],[0,1,0,0],[0,0,1,0.4],[0,0,0,1]]
        closing_contact: {force: 8.0, zone: 0.01}
        ---
        object: dough
        kind: dough
        volume: 0.0002
        yield_pressure: 2000
        viscosity: 50.0
        initial_radius: 0.05
        ---
        object: bottle
        kind: rigid
        mesh: bottle1
        """), VOCAB)
    assert isinstance(drawer, ObjectSpec) and drawer.mass == 2.0 and drawer.load == 0.0
    assert drawer.friction.stribeck_velocity == 0.01 and drawer.friction.viscous == 2.0
    assert drawer.pose[0, 3] == 0.6 and drawer.extra == {"closing_contact": {"force": 8.0, "zone": 0.01}}
    assert dough.extra == {"volume": 0.0002, "yield_pressure": 2000.0, "viscosity": 50.0, "initial_radius": 0.05}
    assert np.array_equal(dough.pose, np.eye(4))
    assert rigid.mesh == "bottle1" and rigid.extra == {}


def test_exponent_floats_without_dot(write):
    (seg,) = load_spec_file(write("s.yaml", SEGMENT.replace("threshold: 0.002", "threshold: 2e-3")), VOCAB)
    assert seg.threshold == 0.002


def test_dump_round_trip(write):
    for text in (SEGMENT, SEGMENT + "stop: {any: [{force_below: {axis: norm, value: 1}}]}\nparameters: {a: '1e3'}\n"):
        p = write("seg.yaml", text)
        specs = load_spec_file(p, VOCAB)
        out = dump_spec_yaml(specs[0])
        q = write("seg2.yaml", out)
        assert load_spec_file(q, VOCAB) == specs
        assert dump_spec_yaml(load_spec_file(q, VOCAB)[0]) == out
    assert "dim: ['*', '*']" in out


def test_parse_condition_helper():
    assert parse_condition({"elapsed": {"seconds": 2}}, VOCAB) == Condition("elapsed", {"seconds": 2})
    with pytest.raises(SpecError, match="unknown condition kind"):
        parse_condition({"elapsd": {"seconds": 2}}, VOCAB)


# ----------------------------------------------------------------------------- errors

def test_error_str_format():
    e = SpecError("drawer.yaml", 12, "segments[0].threshold", "a positive number", "abc")
    assert str(e) == "drawer.yaml:12: field 'segments[0].threshold': expected a positive number, got 'abc'"


def test_gmmttype_typo_is_an_error_with_suggestion(write):
    p = write("seg.yaml", SEGMENT.replace("gmmtype: Slave", "gmmttype: Slave"))
    e = err(p, "did you mean 'gmmtype'")
    assert e.line == 14 and e.field == "model[0].modelfile[1].gmmttype" and e.file.endswith("seg.yaml")
    assert str(e).startswith(f"{p}:14: field 'model[0].modelfile[1].gmmttype': unknown key")


def test_wrong_type_names_line_and_field(write):
    e = err(write("seg.yaml", SEGMENT.replace("threshold: 0.002", "threshold: abc")))
    assert (e.line, e.field, e.got) == (8, "threshold", "abc")
    assert "expected a positive number" in str(e) and "got 'abc'" in str(e)


def test_missing_required_field(write):
    e = err(write("seg.yaml", SEGMENT.replace("threshold: 0.002\n", "")), "missing required field")
    assert e.field == "threshold" and e.line == 1


def test_missing_io_dim(write):
    e = err(write("seg.yaml", SEGMENT.replace("input: {type: Orientation, dim: [x, y, z]}",
                                              "input: {type: Orientation}")), "missing required field")
    assert e.field == "model[0].modelfile[1].input.dim" and e.line == 15


def test_unknown_top_level_key(write):
    e = err(write("seg.yaml", SEGMENT + "colour: red\n"), "unknown key 'colour'")
    assert e.line == 22


@pytest.mark.parametrize("rows, words", [
    ("[[2,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", "off orthonormal"),
    ("[[-1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]", "determinant -1"),
    ("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,1,1]]", "last row"),
    ("[[1,0,0,0],[0,1,0,0],[0,0,1,0]]", "got 3 items"),
    ("[[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,'one']]", "got 'one'"),
])
def test_attractor_must_be_rigid(write, rows, words):
    text = SEGMENT.split("attractor:")[0] + f"attractor: {rows}\n" + "threshold: 0.002\n"
    e = err(write("seg.yaml", text), words)
    assert e.field.startswith("attractor") and e.line == 3


def test_object_pose_must_be_rigid(write):
    e = err(write("o.yaml", "object: d\nkind: drawer\npose: [[1,0,0,0],[0,1,0,0],[0,0,1.1,0],[0,0,0,1]]\n"),
            "rigid transform")
    assert e.field == "pose" and e.line == 3


def test_model_file_missing(write, spec_dir):
    e = err(write("seg.yaml", SEGMENT.replace("name: cpl.gmm", "name: nothere.gmm")), "model file not found")
    assert e.field == "model[0].modelfile[2].name" and e.line == 16 and "nothere.gmm" in str(e)


def test_model_file_does_not_parse(write, spec_dir):
    (spec_dir / "cpl.gmm").write_text("3\n3\n0.5 0.5\n")
    e = err(write("seg.yaml", SEGMENT), "model file does not parse")
    assert e.field == "model[0].modelfile[2].name" and "cpl.gmm" in str(e) and e.line == 16


def test_other_model_files_only_need_to_exist(write, spec_dir):
    (spec_dir / "policy.onnx").write_bytes(b"\x00binary")
    (seg,) = load_spec_file(write("seg.yaml", SEGMENT + """\
- modeltype: DMP
  modelfile:
  - {name: policy.onnx, input: {type: Time, dim: [t]}, output: {type: Position, dim: [x]}}
"""), VOCAB)
    assert seg.model[2].modeltype == "DMP"


@pytest.mark.parametrize("cond, words, field", [
    ("{forse_above: {axis: z, value: 1}}", "did you mean 'force_above'", "stop.forse_above"),
    ("{force_above: {axis: z}}", "missing required field", "stop.force_above.value"),
    ("{force_above: {axis: z, value: high}}", "got 'high'", "stop.force_above.value"),
    ("{force_above: {axis: w, value: 1}}", "x, y, z or norm", "stop.force_above.axis"),
    ("{force_above: {axis: z, value: 1, colour: red}}", "unknown key 'colour'", "stop.force_above.colour"),
    ("{all: []}", "non-empty list", "stop.all"),
    ("{any: {elapsed: {seconds: 1}}}", "got {'elapsed'", "stop.any"),
    ("{all: [{elapsed: {seconds: 1}, speed_below: {value: 1}}]}", "exactly one key", "stop.all[0]"),
    ("attractor_reached", "expected a condition", "stop"),
    ("{all: [{any: [{elapsed: {seconds: -1}}]}]}", "positive duration", "stop.all[0].any[0].elapsed.seconds"),
])
def test_bad_conditions(write, cond, words, field):
    e = err(write("seg.yaml", SEGMENT + f"stop: {cond}\n"), words)
    assert e.field == field and e.line == 22


@pytest.mark.parametrize("old, new, words, field", [
    ("threshold: 0.002", "threshold: 0", "positive number", "threshold"),
    ("threshold: 0.002", "threshold: -1", "positive number", "threshold"),
    ("id: 2.0", "id: two", "got 'two'", "id"),
    ("dt: 0.02, gmmtype: Master", "dt: 0, gmmtype: Master", "positive sampling period", "model[0].modelfile[0].dt"),
    ("gmmtype: Master", "gmmtype: Boss", "one of Master, Slave, Coupling", "model[0].modelfile[0].gmmtype"),
    ("dim: ['*']", "dim: []", "non-empty list", "model[0].modelfile[2].output.dim"),
])
def test_field_checks(write, old, new, words, field):
    e = err(write("seg.yaml", SEGMENT.replace(old, new, 1)), words)
    assert e.field == field


TASK = """\
task: t1
name: [dough]
sequence: [2]
segments: [seg.yaml]
"""


@pytest.mark.parametrize("extra, words, field, line", [
    ("cycles: 0\n", "whole number >= 1", "cycles", 5),
    ("cycles: 1.5\n", "whole number >= 1", "cycles", 5),
    ("phase: {by: {area: dough}, bounds: [0.02, 0.01]}\n", "bounds increasing", "phase.bounds[1]", 5),
    ("phase: {by: {volume: dough}, bounds: [1]}\n", "unknown key 'volume'", "phase.by.volume", 5),
    ("stop: {area_at_least: {object: dough}}\n", "missing required field", "stop.area_at_least.value", 5),
])
def test_task_checks(write, extra, words, field, line):
    write("seg.yaml", SEGMENT)
    e = err(write("task.yaml", TASK + extra), words)
    assert (e.field, e.line) == (field, line)


def test_sequence_ids_must_exist(write):
    write("seg.yaml", SEGMENT)
    e = err(write("task.yaml", TASK.replace("sequence: [2]", "sequence: [2, 3]")), "sequence id 3 is not a segment")
    assert (e.field, e.line) == ("sequence[1]", 3)


def test_duplicate_segment_ids(write):
    write("seg.yaml", SEGMENT)
    e = err(write("task.yaml", TASK.replace("[seg.yaml]", "[seg.yaml, seg.yaml]")), "duplicate segment id 2.0")
    assert e.field == "segments[1]"


def test_referenced_segment_file_missing(write):
    e = err(write("task.yaml", TASK), "segment file not found")
    assert (e.field, e.line) == ("segments[0]", 4)


def test_error_in_referenced_segment_file_names_that_file(write):
    write("seg.yaml", SEGMENT.replace("object: dough", "object: [dough]"))
    e = err(write("task.yaml", TASK))
    assert e.file.endswith("seg.yaml") and (e.field, e.line) == ("object", 2)


def test_referenced_file_must_be_a_segment(write):
    write("seg.yaml", "object: d\nkind: drawer\n")
    err(write("task.yaml", TASK), "is not a segment file")


def test_friction_static_below_coulomb(write):
    e = err(write("o.yaml", "object: d\nkind: drawer\nfriction: {static: 1.0, coulomb: 2.0}\n"),
            "static >= coulomb")
    assert (e.field, e.line) == ("friction.static", 3)


def test_object_kind_fields(write):
    err(write("o.yaml", "object: d\nkind: cupboard\n"), "one of drawer, tray, dough, rigid")
    e = err(write("o.yaml", "object: d\nkind: drawer\nmesh: m.obj\n"), "'mesh' is not a field of a drawer")
    assert e.line == 3
    err(write("o.yaml", "object: d\nkind: dough\nvolume: -1\n"), "positive volume")


def test_cannot_tell_what_the_file_is(write):
    err(write("x.yaml", "hello: 1\n"), "cannot tell what this file is")
    err(write("x.yaml", "- 1\n- 2\n"), "cannot tell what this file is")
    err(write("x.yaml", "# only a comment\n"), "holds no spec")


def test_yaml_syntax_error_has_line(write):
    e = err(write("x.yaml", "id: 1\nobject: [a\nthreshold: 1\n"), "YAML syntax error")
    assert e.line is not None and e.line >= 2


def test_duplicate_key(write):
    e = err(write("x.yaml", SEGMENT + "threshold: 0.1\n"), "duplicate key 'threshold'")
    assert e.line == 22


def test_missing_file(tmp_path):
    err(tmp_path / "nope.yaml", "file not found")


def test_all_problems_are_listed(write):
    e = err(write("seg.yaml", SEGMENT.replace("threshold: 0.002", "threshold: abc").replace("gmmtype: Slave", "gmmttype: Slave")))
    assert len(e.others) == 1 and len(str(e).splitlines()) == 2


def test_load_task_file_rejects_a_segment_file(write):
    with pytest.raises(SpecError, match="expected one task"):
        load_task_file(write("seg.yaml", SEGMENT), VOCAB)


def test_relative_path_is_shown_as_given(write, spec_dir, monkeypatch):
    write("seg.yaml", SEGMENT.replace("threshold: 0.002", "threshold: abc"))
    monkeypatch.chdir(spec_dir)
    e = err("seg.yaml")
    assert str(e).startswith("seg.yaml:8: field 'threshold'")
    assert not isinstance(e, KnowledgeError)
