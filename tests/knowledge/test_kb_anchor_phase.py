"""The spec's additions for learned tasks: a model's phase, a segment's anchor, the world frame."""
from __future__ import annotations

import pytest

from kb_helpers import SEGMENT
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.dump import dump_spec_yaml
from knowexec.knowledge.loader import load_spec_file, load_task_file
from knowexec.knowledge.rdf import specs_to_graph, task_from_rdf

VOCAB = default_vocabulary()

PHASED = SEGMENT.replace("""- modeltype: GMR
  modelfile:""", """- modeltype: GMR
  phase: 2
  modelfile:""") + "anchor: far\n"

TASK = """\
task: rolled
name: [dough]
sequence: [1, 2]
sequence_direction: {object: dough, principal_component: 2}
phase: {by: {area: dough}, bounds: [0.012, 0.018, 0.045]}
segments:
- roll.yaml
- {id: 2, object: world, attractor: [[1,0,0,0.5],[0,1,0,0],[0,0,1,0.6],[0,0,0,1]], threshold: 0.01}
"""


def test_phase_anchor_and_world_load_and_round_trip(write):
    write("roll.yaml", PHASED.replace("id: 2.0", "id: 1.0"))
    task = load_task_file(write("task.yaml", TASK), VOCAB)
    roll, home = task.segment(1.0), task.segment(2.0)
    assert roll.anchor == "far" and [m.phase for m in roll.model] == [None, 2]
    assert home.object == "world" and home.anchor is None
    (again,) = load_spec_file(write("again.yaml", dump_spec_yaml(task)), VOCAB)
    assert again.segment(1.0).anchor == "far" and [m.phase for m in again.segment(1.0).model] == [None, 2]
    back = task_from_rdf(specs_to_graph([task], "urn:test:g"), "rolled")
    assert back.segment(1.0) == roll and back.segment(2.0) == home


@pytest.mark.parametrize("change, words", [
    (lambda t: t.replace("bounds: [0.012, 0.018, 0.045]", "bounds: [0.012]"),
     "model[1] has phase 2 but the task has 1 phase(s)"),
    (lambda t: t.replace("phase: {by: {area: dough}, bounds: [0.012, 0.018, 0.045]}\n", ""),
     "has phase 2 but the task has no phase:"),
    (lambda t: t.replace("sequence_direction: {object: dough, principal_component: 2}\n", ""),
     "anchor: far on object 'dough', which needs the task's sequence_direction"),
    (lambda t: t.replace("sequence_direction: {object: dough", "sequence_direction: {object: pan"),
     "sequence_direction names object 'pan', which is not in the task's name: list"),
    (lambda t: t.replace("object: world,", "object: world, anchor: near,"),
     "is in the 'world' frame, which has no anchor"),
])
def test_each_mistake_is_named_and_all_are_listed(write, change, words):
    write("roll.yaml", PHASED.replace("id: 2.0", "id: 1.0"))
    with pytest.raises(SpecError) as e:
        load_task_file(write("task.yaml", change(TASK)), VOCAB)
    assert words in str(e.value), str(e.value)


def test_an_unknown_anchor_is_refused_with_the_choices(write):
    with pytest.raises(SpecError) as e:
        load_spec_file(write("seg.yaml", SEGMENT + "anchor: middle\n"), VOCAB)
    assert "near, far, centroid" in str(e.value), str(e.value)
