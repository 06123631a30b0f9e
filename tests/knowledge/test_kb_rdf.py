"""Typed specs <-> RDF: lossless round trips, IRIs, and the ontology."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rdflib import RDF, RDFS, Graph, URIRef

from kb_helpers import SEGMENT, SHIPPED
from knowexec.knowledge.dump import dump_spec_yaml
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.rdf import (
    DUL, KX, OBJECT_CLASSES, PLAN_CLASSES, SOMA, file_graph_iri, graph_to_specs,
    object_from_rdf, object_iri, segment_from_rdf, spec_iri, spec_to_graph, specs_to_graph,
    task_from_rdf, task_iri, task_segment_iri,
)
from knowexec.knowledge.spec import (
    Condition, FrictionSpec, IOSpec, Limits, Model, ModelFile, ObjectSpec, PhaseSpec, PlanNode, SegmentSpec,
    TaskSpec,
)
from knowexec.knowledge.store import ontology_graph
from knowexec.knowledge.vocabulary import COMBINATORS, condition_class
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

G = URIRef("file:///tmp/specs/x.yaml")


def round_trip(spec):
    g = spec_to_graph(spec, G)
    g2 = Graph().parse(data=g.serialize(format="nt"), format="nt")   # through text, as a store would
    (back,) = graph_to_specs(g2)
    return back


NESTED = Condition("any", {}, (
    Condition("all", {}, (Condition("force_above", {"axis": "z", "value": 5, "frame": "tool"}),
                          Condition("speed_below", {"value": 0.001, "for": 0.2}))),
    Condition("elapsed", {"seconds": 10.0}),
    Condition("all", {}, (Condition("attractor_reached", {"threshold": 0.002}),)),
))


def full_segment(sid: float = 1.0, **kw) -> SegmentSpec:
    a = np.eye(4)
    a[:3, 3] = [0.1 + 0.2, -1e-300, 123456.789]
    base = dict(
        id=sid, object="dough", attractor=a, threshold=0.30000000000000004,
        model=(Model("CDS", (
            ModelFile("m.gmm", Path("/d/m.gmm"), IOSpec("Position", ("x", "y", "z")), IOSpec("Velocity", ("z", "y", "x")),
                      dt=0.02, gmmtype="Master"),
            ModelFile("c.gmm", Path("/d/c.gmm"), IOSpec("Other", ("*", "*")), IOSpec("Other", ("*",)))),),
            Model("GMR", (ModelFile("f.txt", Path("/d/f.txt"), IOSpec("Position Error", ("x",)), IOSpec("Force", ("z",)),
                                    dt=0.01),))),
        primitive="roll", stop=NESTED, abort=Condition("force_above", {"axis": "norm", "value": 60.0}),
        timeout=20.0, parameters={"gains": {"k": [1, 2.5, "x"]}, "flag": True, "none": None},
        source=Path("/d/seg.yaml"))
    base.update(kw)
    return SegmentSpec(**base)


def test_segment_round_trip_all_fields():
    s = full_segment()
    back = round_trip(s)
    assert back == s and back.source == s.source
    assert back.attractor[0, 3] == 0.1 + 0.2 and back.threshold == 0.30000000000000004
    assert [c.kind for c in back.stop.children] == ["all", "elapsed", "all"]
    assert type(back.stop.children[0].children[0].args["value"]) is int     # as written
    assert dump_spec_yaml(back) == dump_spec_yaml(s)


def test_segment_round_trip_optional_fields_absent():
    a = np.eye(4)
    s = SegmentSpec(id=3.0, object="oven", attractor=a, threshold=0.002)
    back = round_trip(s)
    assert back == s and back.stop is None and back.abort is None and back.primitive is None
    assert back.timeout is None and back.model == () and back.source is None


def test_task_round_trip():
    segs = (full_segment(1.0), full_segment(2.5, stop=None, parameters={}), full_segment(3.0, abort=None))
    t = TaskSpec(task="dough rolling/ä?#", name=("dough", "pin"), sequence=(1.0, 2.5, 1.0, 3.0), segments=segs,
                 sequence_direction={"object": "dough", "principal_component": 2},
                 phase=PhaseSpec({"area": "dough"}, (0.012, 0.018, 0.045)),
                 stop=Condition("area_at_least", {"object": "dough", "value": 0.045}), cycles=20,
                 robot="lwr", world="dough_table", initial_state={"dough": {"radius": 0.05}},
                 source=Path("/d/task.yaml"))
    back = round_trip(t)
    assert back == t and [s.id for s in back.segments] == [1.0, 2.5, 3.0]
    assert dump_spec_yaml(back) == dump_spec_yaml(t)
    minimal = TaskSpec(task="t", name=("a",), sequence=(1.0,), segments=(full_segment(1.0),))
    back = round_trip(minimal)
    assert back == minimal and back.phase is None and back.stop is None and back.initial_state == {}


def test_object_round_trip():
    pose = np.eye(4)
    pose[:3, 3] = [0.6, 0.0, 0.45]
    objs = [
        ObjectSpec("drawer", "drawer", pose, mass=3.0, load=0.5, friction=FrictionSpec(10.0, 6.0, 3.0, 0.005),
                   travel=0.35, extra={"closing_contact": {"force": 8.0, "zone": 0.01}}, source=Path("/d/o.yaml")),
        ObjectSpec("dough", "dough", extra={"volume": 2e-4, "yield_pressure": 2000.0}),
        ObjectSpec("bottle", "rigid", mesh="bottle1"),
        ObjectSpec("tray", "tray"),
    ]
    for o in objs:
        back = round_trip(o)
        assert back == o and back.source == o.source
        assert dump_spec_yaml(back) == dump_spec_yaml(o)


def test_yaml_typed_rdf_typed_yaml(write):
    write("reach.yaml", SEGMENT.replace("id: 2.0", "id: 1.0"))
    p = write("task.yaml", """\
        task: roll
        name: dough
        sequence: [1, 2]
        stop: {any: [{area_at_least: {object: dough, value: 0.045}}, {all: [{elapsed: {seconds: 5}}]}]}
        segments:
        - reach.yaml
        - {id: 2, object: dough, attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]], threshold: 0.01,
           stop: {all: [{attractor_reached: {}}, {speed_below: {value: 0.005, for: 0.2}}]}}
        """)
    specs = load_spec_file(p, VOCAB)
    g = specs_to_graph(specs, file_graph_iri(p))
    back = graph_to_specs(Graph().parse(data=g.serialize(format="nt"), format="nt"))
    assert back == specs and dump_spec_yaml(back) == dump_spec_yaml(specs)
    assert "- reach.yaml" in dump_spec_yaml(back)     # referenced segment files stay references


@pytest.mark.parametrize("path", sorted(SHIPPED.rglob("*.yaml")), ids=lambda p: p.name)
def test_shipped_specs_round_trip(path):
    specs = load_spec_file(path, VOCAB)
    g = specs_to_graph(specs, file_graph_iri(path))
    assert graph_to_specs(g) == specs


def test_multi_document_file_keeps_order(write):
    p = write("objs.yaml", "object: b\nkind: tray\n---\nobject: a\nkind: drawer\n---\n" + SEGMENT)
    specs = load_spec_file(p, VOCAB)
    assert graph_to_specs(specs_to_graph(specs, file_graph_iri(p))) == specs


def test_pose_is_one_literal_and_parameters_one_literal():
    g = spec_to_graph(full_segment(), G)
    seg = spec_iri(full_segment(), G)
    assert len(list(g.objects(seg, KX.attractor))) == 1
    lit = g.value(seg, KX.attractor)
    assert lit.datatype == KX.Matrix4 and str(lit).startswith("[[")
    assert len(list(g.objects(seg, KX.parameters))) == 1
    assert len(g) < 120       # no triple per matrix element or per GMM number


def test_iris_are_deterministic_and_encoded():
    assert task_iri("a b/c?#") == URIRef("https://w3id.org/knowexec/kb/task/a%20b%2Fc%3F%23")
    assert object_iri("drawer") == URIRef("https://w3id.org/knowexec/kb/object/drawer")
    assert task_segment_iri("t", 2) == URIRef("https://w3id.org/knowexec/kb/task/t/segment/2.0")
    assert spec_iri(full_segment(), G) == URIRef(f"{G}#segment-1.0")
    assert file_graph_iri("/tmp/a b.yaml") == URIRef("file:///tmp/a%20b.yaml")


def test_models_point_to_files_with_soma():
    g = spec_to_graph(full_segment(), G)
    files = list(g.subjects(RDF.type, KX.ModelFile))
    assert len(files) == 3
    assert {str(g.value(f, SOMA.hasFilePath)) for f in files} == {"/d/m.gmm", "/d/c.gmm", "/d/f.txt"}
    assert {str(g.value(f, SOMA.hasDataFormat)) for f in files} == {"LASA-GMM"}


def test_task_workflow_steps():
    t = TaskSpec(task="t", name=("a",), sequence=(2.0, 1.0, 2.0), segments=(full_segment(1.0), full_segment(2.0)))
    g = spec_to_graph(t, G)
    wf = g.value(task_iri("t"), KX.hasWorkflow)
    assert (wf, RDF.type, KX.Workflow) in g
    assert g.value(wf, SOMA.hasFirstStep) == task_segment_iri("t", 2.0)
    assert set(g.objects(wf, SOMA.hasStep)) == {task_segment_iri("t", 1.0), task_segment_iri("t", 2.0)}


def test_readers_by_iri():
    s = full_segment()
    g = spec_to_graph(s, G)
    assert segment_from_rdf(g, spec_iri(s, G)) == s
    o = ObjectSpec("d", "drawer")
    assert object_from_rdf(spec_to_graph(o, G), "d") == o
    t = TaskSpec(task="t", name=("a",), sequence=(1.0,), segments=(s,))
    assert task_from_rdf(spec_to_graph(t, G), "t") == t


def test_ontology_alignment():
    onto = ontology_graph(VOCAB)
    sub = lambda a, b: (a, RDFS.subClassOf, b) in onto  # noqa: E731
    assert sub(KX.Task, DUL.Task) and sub(KX.Workflow, DUL.Workflow) and sub(KX.Segment, DUL.Task)
    assert sub(KX.MotionModel, SOMA.MotionDescription) and sub(KX.StopCondition, SOMA.Threshold)
    assert sub(KX.PlanNode, DUL.Plan)
    for kind in [*VOCAB.conditions, *COMBINATORS]:
        cls = condition_class(kind)
        assert sub(cls, KX.StopCondition) and str(onto.value(cls, KX.conditionKind)) == kind
    for kind, cls in OBJECT_CLASSES.items():
        assert sub(cls, KX.Object) and str(onto.value(cls, KX.objectKind)) == kind
    for kind, cls in PLAN_CLASSES.items():
        assert sub(cls, KX.PlanNode) and str(onto.value(cls, KX.planKind)) == kind
    # every kx: term the mapping writes is declared in the ontology
    s = full_segment()
    plan = PlanNode("repeat_until", (PlanNode("try_in_order", (
        PlanNode("timeout", (PlanNode("segment", segment=s.id, name="a"),), seconds=2.0),
        PlanNode("retry", (PlanNode("segment", segment=s.id),), times=1))),),
        stop=Condition("elapsed", {"seconds": 1.0}), cycles=3)
    task = TaskSpec(task="t", name=("a",), sequence=(), segments=(s,), plan=plan, limits=Limits(10.0, 0.2, 0.1))
    g = spec_to_graph(task, G)
    used = {p for p in g.predicates() if str(p).startswith(str(KX))}
    used |= {o for o in g.objects(None, RDF.type) if str(o).startswith(str(KX))}
    declared = set(onto.subjects(RDF.type, None))
    assert used <= declared, used - declared


def test_every_kx_term_the_store_writes_is_declared(tmp_path):
    """Loading, removing, editing and recording a run write only terms the ontology declares."""
    from datetime import datetime, timezone

    import pyoxigraph as ox

    from knowexec.knowledge.store import KnowledgeBase

    with KnowledgeBase.open(":memory:", VOCAB) as kb:
        kb.ensure_shipped()
        kb.remove(["tray_closing"])
        kb.update('DELETE { GRAPH ?g { ?s kx:timeout ?t } } INSERT { GRAPH ?g { ?s kx:timeout 12.0e0 } } '
                  'WHERE { GRAPH ?g { ?task kx:name "drawer_opening" ; kx:hasSegment ?s . ?s kx:timeout ?t } }')
        now = datetime.now(timezone.utc)
        kb.record_episode("drawer_opening", "succeeded", now, now, tmp_path, {"status": "succeeded"})
        quads = list(ox.parse(kb.export("nquads").encode(), format=ox.RdfFormat.N_QUADS))
    onto = ontology_graph(VOCAB)
    declared = {str(s) for s in onto.subjects(RDF.type, None)}
    used = {q.predicate.value for q in quads if q.predicate.value.startswith(str(KX))}
    used |= {q.object.value for q in quads if q.predicate.value == str(RDF.type) and q.object.value.startswith(str(KX))}
    assert used <= declared, sorted(used - declared)
