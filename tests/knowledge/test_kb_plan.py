"""Plans and limits in the spec format: both plan forms load, refuse what is wrong with the
file, line and field, and go through RDF and YAML and back losslessly."""
from __future__ import annotations

import dataclasses

import pytest
from rdflib import Graph

from kb_helpers import SHIPPED
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.dump import dump_spec_yaml
from knowexec.knowledge.loader import load_spec_file, load_task_file
from knowexec.knowledge.rdf import spec_to_graph, task_from_rdf
from knowexec.knowledge.spec import Condition, Limits, PlanNode, task_plan
from knowexec.knowledge.store import KnowledgeBase

VOCAB = default_vocabulary()

HEAD = """\
task: t
name: [d]
"""
SEGMENTS = """\
segments:
- {id: 1, object: d, attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], threshold: 0.01}
- {id: 2, object: d, attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], threshold: 0.01}
- {id: 4, object: d, attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], threshold: 0.01}
"""
PLAN = """\
limits: {force: 80.0, speed: 0.5, for: 0.05}
plan:
  repeat_until:
    stop: {area_at_least: {object: d, value: 0.045}}
    cycles: 20
    do:
      sequence:
      - segment: 1
      - name: fallbacks
        try_in_order:
        - timeout: {seconds: 5.0, do: {segment: 2}}
        - retry: {times: 2, do: {segment: 4}}
      - segment: 1
"""


def _err(write, text, words):
    with pytest.raises(SpecError) as info:
        load_spec_file(write("t.yaml", text), VOCAB)
    assert words in str(info.value), str(info.value)
    return info.value


def test_the_plan_form_loads_into_its_tree(write):
    task = load_task_file(write("t.yaml", HEAD + PLAN + SEGMENTS), VOCAB)
    assert task.sequence == () and task.stop is None
    assert task.limits == Limits(force=80.0, speed=0.5, duration=0.05)
    root = task.plan
    assert root.kind == "repeat_until" and root.cycles == 20
    assert root.stop == Condition("area_at_least", {"object": "d", "value": 0.045})
    seq = root.children[0]
    assert [c.kind for c in seq.children] == ["segment", "try_in_order", "segment"]
    tio = seq.children[1]
    assert tio.name == "fallbacks"
    assert tio.children[0] == PlanNode("timeout", (PlanNode("segment", segment=2.0),), seconds=5.0)
    assert tio.children[1] == PlanNode("retry", (PlanNode("segment", segment=4.0),), times=2)
    assert root.segment_ids() == (1.0, 2.0, 4.0)
    assert task_plan(task) is root


def test_the_table_2_2_form_is_shorthand_for_repeat_until(write):
    text = HEAD + "sequence: [1, 2]\nstop: {elapsed: {seconds: 3}}\ncycles: 4\n" + SEGMENTS
    task = load_task_file(write("t.yaml", text), VOCAB)
    assert task.plan is None
    assert task_plan(task) == PlanNode("repeat_until", (PlanNode("sequence", (
        PlanNode("segment", segment=1.0), PlanNode("segment", segment=2.0))),),
        stop=Condition("elapsed", {"seconds": 3}), cycles=4)
    no_stop = load_task_file(write("u.yaml", HEAD + "sequence: [2]\n" + SEGMENTS), VOCAB)
    assert task_plan(no_stop) == PlanNode("sequence", (PlanNode("segment", segment=2.0),))


@pytest.mark.parametrize("text", [HEAD + PLAN + SEGMENTS,
                                  HEAD + "sequence: [1, 2]\nstop: {elapsed: {seconds: 3}}\ncycles: 4\n" + SEGMENTS])
def test_both_forms_round_trip_through_rdf_and_yaml(write, text):
    task = load_task_file(write("t.yaml", text), VOCAB)
    g = Graph().parse(data=spec_to_graph(task, "urn:g").serialize(format="nt"), format="nt")
    assert task_from_rdf(g, "t") == task
    again = load_task_file(write("again.yaml", dump_spec_yaml(task)), VOCAB)
    assert dataclasses.replace(again, source=task.source) == task
    assert ("plan:" in dump_spec_yaml(task)) == (task.plan is not None)


def test_a_plan_task_goes_through_the_knowledge_base(write):
    path = write("t.yaml", HEAD + PLAN + SEGMENTS)
    with KnowledgeBase.open(":memory:", VOCAB) as kb:
        kb.load([path])
        assert kb.task("t") == load_task_file(path, VOCAB)
        (row,) = [r for r in kb.tasks() if r["task"] == "t"]
        assert row["sequence"] == "(plan)"


def test_the_shipped_plan_task_loads():
    task = load_task_file(SHIPPED / "drawer" / "drawer_open_close_plan.yaml", VOCAB)
    kinds = [n.kind for n in task.plan.walk()]
    assert "try_in_order" in kinds and "retry" in kinds and "timeout" in kinds


@pytest.mark.parametrize("change, words, field", [
    (("plan:\n", "sequence: [1]\nplan:\n"), "either plan: or the Table 2.2 form", "sequence"),
    (("      - segment: 1\n", "      - segment: 3\n"), "plan segment 3 is not a segment of this task",
     "plan.repeat_until.do.sequence[0].segment"),
    (("        try_in_order:", "        try_in_ordr:"), "did you mean 'try_in_order'",
     "plan.repeat_until.do.sequence[1].try_in_ordr"),
    (("      - segment: 1\n      - name", "      - {segment: 1, sequence: [{segment: 2}]}\n      - name"),
     "exactly one of segment, sequence", "plan.repeat_until.do.sequence[0]"),
    (("    cycles: 20\n", ""), "missing required field", "plan.repeat_until.cycles"),
    (("retry: {times: 2,", "retry: {times: -1,"), "a whole number >= 0",
     "plan.repeat_until.do.sequence[1].try_in_order[1].retry.times"),
    (("timeout: {seconds: 5.0", "timeout: {seconds: 0"), "positive duration",
     "plan.repeat_until.do.sequence[1].try_in_order[0].timeout.seconds"),
    (("stop: {area_at_least:", "stop: {area_at_last:"), "did you mean 'area_at_least'",
     "plan.repeat_until.stop.area_at_last"),
    (("limits: {force: 80.0,", "limits: {force: -1,"), "a positive force", "limits.force"),
    (("limits: {force: 80.0,", "limits: {forse: 80.0,"), "unknown key 'forse'", "limits.forse"),
])
def test_bad_plans_name_the_file_line_and_field(write, change, words, field):
    old, new = change
    text = (HEAD + PLAN + SEGMENTS)
    assert old in text
    e = _err(write, text.replace(old, new, 1), words)
    assert field in [e.field, *(o.field for o in e.others)]


def test_a_task_needs_a_plan_or_a_sequence(write):
    _err(write, HEAD + SEGMENTS, "a task needs sequence:")
