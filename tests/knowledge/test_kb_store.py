"""The knowledge base: loading, atomic reloads, reading tasks back from RDF, queries, episodes."""
from __future__ import annotations

import json
from datetime import datetime, timedelta, timezone
from pathlib import Path

import pytest
from rdflib import Dataset, Graph, Literal, URIRef

from kb_helpers import SEGMENT, SHIPPED, TASK, quads
from knowexec.knowledge import queries as Q
from knowexec.knowledge.errors import KnowledgeError, SpecError
from knowexec.knowledge.loader import load_spec_file, load_task_file
from knowexec.knowledge.rdf import KX, ONTOLOGY_GRAPH, SOMA, source_graph_iri, task_iri, task_segment_iri
from knowexec.knowledge.store import (
    KnowledgeBase, OxigraphBackend, QueryResult, RdflibMemoryBackend, default_location, inject_values,
)
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

pytestmark = pytest.mark.filterwarnings("ignore:Dataset.*is deprecated:DeprecationWarning")

HOSTILE = "x'\" } ; DROP ALL ; INSERT DATA { <a:b> <a:c> <a:d> } #"



def test_open_locations(tmp_path, monkeypatch):
    with KnowledgeBase.open(":memory:", VOCAB) as k:
        assert isinstance(k.backend, OxigraphBackend) and k.backend.path is None
        assert k.is_empty()
    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "envkb"))
    with KnowledgeBase.open(None, VOCAB) as k:
        assert k.backend.path == tmp_path / "envkb"
    monkeypatch.delenv("KNOWEXEC_KB")
    loc = Path(default_location())
    assert loc.parts[-2:] == ("knowexec", "kb")
    (tmp_path / "afile").write_text("x")
    with pytest.raises(KnowledgeError, match="is a file, not a folder"):
        KnowledgeBase.open(tmp_path / "afile", VOCAB)


def test_ontology_graph_present(kb):
    assert ONTOLOGY_GRAPH in kb.backend.graph_names()
    assert kb.query("ASK { GRAPH ?g { kx:Task rdfs:subClassOf dul:Task } }").boolean


def test_load_and_read_task_from_rdf(kb, task_file):
    (rep,) = kb.load([task_file])
    assert rep.tasks == ("roll",) and rep.graph == source_graph_iri(task_file) and not rep.replaced
    assert len(rep.files) == 2 and len(rep.model_files) == 4 and "loaded" in str(rep)
    assert kb.task("roll") == load_task_file(task_file, VOCAB)
    assert kb.tasks() == [{"task": "roll", "objects": "dough", "segments": 2, "sequence": "1, 2",
                           "source": str(task_file.resolve())}]
    rows = kb.segments()
    assert [(r["task"], r["id"], r["models"]) for r in rows] == [("roll", 1.0, "CDS, GMR"), ("roll", 2.0, "")]
    models = kb.models()
    assert [m["file"] for m in models] == ["master.gmm", "slave.gmm", "cpl.gmm", "force.txt"]
    assert models[2]["input"] == "Other [*, *]"
    assert not kb.is_empty()


def test_reload_replaces_the_graph(kb, task_file):
    kb.load([task_file])
    n = len(quads(kb))
    (rep,) = kb.load([task_file])
    assert rep.replaced and len(quads(kb)) == n            # no duplicate triples
    task_file.write_text(TASK.replace("threshold: 0.01", "threshold: 0.02"))
    kb.load([task_file])
    assert kb.task("roll").segment(2.0).threshold == 0.02
    seg = task_segment_iri("roll", 2.0)
    assert len(kb.query(Q.SEGMENT_THRESHOLD, {"segment": seg}).rows) == 1


def test_segment_file_change_is_picked_up_by_task_reload(kb, task_file):
    kb.load([task_file])
    (task_file.parent / "reach.yaml").write_text(SEGMENT.replace("id: 2.0", "id: 1.0").replace("0.002", "0.004"))
    kb.load([task_file])
    assert kb.task("roll").segment(1.0).threshold == 0.004


def test_bad_file_in_a_multi_file_load_changes_nothing(kb, task_file, write):
    kb.load([task_file])
    before = quads(kb)
    good = write("obj.yaml", "object: dough\nkind: dough\n")
    bad = write("bad.yaml", SEGMENT.replace("threshold: 0.002", "threshold: abc"))
    task_file.write_text(TASK.replace("threshold: 0.01", "threshold: 0.05"))
    with pytest.raises(SpecError) as e:
        kb.load([good, task_file, bad])
    assert "bad.yaml:8: field 'threshold'" in str(e.value)
    assert quads(kb) == before
    assert kb.objects() == []


def test_validate_changes_nothing(kb, task_file):
    before = quads(kb)
    (rep,) = kb.validate([task_file])
    assert not rep.written and rep.tasks == ("roll",) and str(rep).startswith("valid")
    assert quads(kb) == before


def test_edit_in_the_kb_changes_the_next_run(kb, task_file):
    kb.load([task_file])
    g = source_graph_iri(task_file)
    seg = task_segment_iri("roll", 2.0)
    kb.update(f"""DELETE {{ GRAPH <{g}> {{ <{seg}> kx:threshold ?t }} }}
                  INSERT {{ GRAPH <{g}> {{ <{seg}> kx:threshold "0.007"^^xsd:double }} }}
                  WHERE  {{ GRAPH <{g}> {{ <{seg}> kx:threshold ?t }} }}""")
    assert kb.task("roll").segment(2.0).threshold == 0.007
    before = quads(kb)
    with pytest.raises(KnowledgeError, match="update was undone.*task 'roll'.*2 values of kx:threshold"):
        kb.update(f'INSERT DATA {{ <{seg}> kx:threshold "0.009"^^xsd:double }}')   # a second value
    assert quads(kb) == before and kb.task("roll").segment(2.0).threshold == 0.007
    kb.backend.update(f'INSERT DATA {{ <{seg}> kx:threshold "0.009"^^xsd:double }}')   # unchecked
    with pytest.raises(KnowledgeError, match="2 values of kx:threshold"):
        kb.task("roll")


def test_unknown_task_message(kb, task_file):
    kb.load([task_file])
    with pytest.raises(KnowledgeError) as e:
        kb.task("rol")
    msg = str(e.value)
    assert "'rol'" in msg and "known tasks: roll" in msg and "knowexec kb list" in msg and "did you mean 'roll'" in msg
    with pytest.raises(KnowledgeError, match="unknown object 'nope'"):
        kb.object("nope")


def test_objects(kb, write):
    p = write("o.yaml", "object: drawer\nkind: drawer\nmass: 2.0\nfriction: {static: 8, coulomb: 5}\n")
    kb.load([p])
    assert kb.object("drawer") == load_spec_file(p, VOCAB)[0]
    assert kb.objects() == [{"object": "drawer", "kind": "drawer", "mass": 2.0, "source": str(p.resolve())}]


def test_name_conflicts(kb, write, task_file):
    kb.load([task_file])
    other = write("other/task.yaml", TASK.replace("- reach.yaml", "- ../reach.yaml"))
    with pytest.raises(KnowledgeError, match="already defined by"):
        kb.load([other], allow_outside=True)
    with pytest.raises(KnowledgeError, match="defined by both"):
        KnowledgeBase(RdflibMemoryBackend(), VOCAB).load([task_file, other], allow_outside=True)
    # the first file was moved away: its stale graph is replaced
    task_file.unlink()
    (rep,) = kb.load([other], allow_outside=True)
    assert rep.stale_dropped == (source_graph_iri(task_file),)
    assert kb.task("roll").source == other.resolve()
    assert source_graph_iri(task_file) not in kb.backend.graph_names()


def test_unload(kb, task_file):
    kb.load([task_file])
    assert kb.unload([task_file]) == [source_graph_iri(task_file)]
    assert kb.is_empty()
    with pytest.raises(KnowledgeError, match="nothing is loaded"):
        kb.unload([task_file])


def test_folder_load_keeps_referenced_segments_in_their_task(kb, task_file):
    reps = kb.load([task_file.parent])
    assert [r.path.name for r in reps] == ["task.yaml"]


def test_shipped(kb):
    assert kb.is_empty()
    sync = kb.ensure_shipped()
    assert sync.first and sync.message() is None
    assert {r.path.name for r in sync.reports} >= {"table_2_3_rolling.yaml"}
    assert kb.ensure_shipped().reports == ()
    for p in SHIPPED.rglob("*.yaml"):
        for spec in load_spec_file(p, VOCAB):
            if hasattr(spec, "task"):
                assert kb.task(spec.task) == spec
            elif hasattr(spec, "kind"):
                assert kb.object(spec.object) == spec


def test_parameterised_query_treats_hostile_text_as_data(kb, write):
    p = write("o.yaml", f"object: ok\nkind: rigid\nmesh: '{HOSTILE.replace(chr(39), chr(39) * 2)}'\n")
    kb.load([p])
    before = quads(kb)
    q = "SELECT ?o ?mesh WHERE { GRAPH ?g { ?o kx:mesh ?mesh } }"
    res = kb.query(q, {"mesh": HOSTILE})
    assert [str(r[0]) for r in res.rows] == ["https://w3id.org/knowexec/kb/object/ok"]
    assert kb.query(q, {"mesh": Literal(HOSTILE + "x")}).rows == []
    assert kb.query(Q.TASK_NAMES.replace("?task ?name", "?name"), {"name": HOSTILE}).rows == []
    assert quads(kb) == before
    with pytest.raises(KnowledgeError):
        kb.query(q, {"bad name": "x"})
    with pytest.raises(KnowledgeError):
        kb.query(q, {"mesh": URIRef("http://x/> } ; DROP ALL ; <y")})
    assert quads(kb) == before


def test_query_result_formats(kb, task_file):
    kb.load([task_file])
    res = kb.query(Q.TASK_NAMES)
    assert res.variables == ("task", "name") and len(res) == 1
    assert "roll" in res.to_table() and "(1 row)" in res.to_table()
    data = json.loads(res.to_json())
    assert data["results"]["bindings"][0]["name"] == {"type": "literal", "value": "roll"}
    assert res.to_csv().splitlines() == ["task,name", f"{task_iri('roll')},roll"]
    ask = kb.query("ASK { ?s a kx:Task }")
    assert ask.boolean is True and ask.to_table() == "yes"
    con = kb.query("CONSTRUCT { ?t kx:name ?n } WHERE { ?t a kx:Task ; kx:name ?n }")
    assert con.variables == ("subject", "predicate", "object") and len(con) == 1
    with pytest.raises(KnowledgeError, match="(?i)syntax|failed"):
        kb.query("SELECT WHERE {")


def test_export_is_exact(kb, task_file):
    kb.load([task_file])
    ttl = kb.export("turtle")
    g = Graph().parse(data=ttl, format="turtle")
    thr = {float(o) for o in g.objects(None, KX.threshold)}
    assert thr == {0.002, 0.01}
    ds = Dataset()
    ds.parse(data=kb.export("nquads"), format="nquads")
    assert URIRef(str(source_graph_iri(task_file))) in {c.identifier for c in ds.graphs()}
    assert f"<{source_graph_iri(task_file)}>" in kb.export("trig")     # trig keeps the graph names
    with pytest.raises(KnowledgeError, match="unknown export format"):
        kb.export("xml")


def test_record_episode(kb):
    t0 = datetime(2025, 1, 2, 3, 4, 5, 678000, tzinfo=timezone.utc)
    ep = kb.record_episode("roll", "succeeded", t0, t0 + timedelta(seconds=3), "/runs/1", {"ticks": 3000, "rms": 0.5})
    kb.record_episode("other", "timed_out", t0 + timedelta(hours=1), t0 + timedelta(hours=2), Path("/runs/2"), {})
    rows = kb.episodes("roll", summary=True)
    assert len(rows) == 1 and rows[0]["episode"] == str(ep) and rows[0]["state"] == "ExecutionState_Succeeded"
    assert rows[0]["started"] == t0 and rows[0]["summary"] == {"ticks": 3000, "rms": 0.5}
    assert [r["task"] for r in kb.episodes()] == ["other", "roll"]        # newest first
    assert kb.episodes()[0]["state"] == "ExecutionState_Failed"
    graphs = [r[0] for r in kb.query("SELECT ?g WHERE { GRAPH ?g { ?e a SOMA:Episode } }").rows]
    assert len(set(graphs)) == 2 and all(g not in (ONTOLOGY_GRAPH,) for g in graphs)
    dt = kb.query("SELECT ?t WHERE { ?e kx:startedAt ?t ; kx:taskName 'roll' }").rows[0][0]
    assert str(dt.datatype) == "http://www.w3.org/2001/XMLSchema#dateTime"
    assert (ep, SOMA.hasExecutionState, SOMA.ExecutionState_Succeeded) in Graph().parse(
        data=kb.export("turtle"), format="turtle")
    with pytest.raises(KnowledgeError, match="unknown run outcome"):
        kb.record_episode("roll", "exploded", t0, t0, "/r", {})
    assert kb.is_empty()              # runs are not specs: the store still holds no task, segment, object


def test_every_way_a_run_ends_is_recorded_as_an_episode(kb):
    """The executive's terminal statuses (a safety stop was once refused) all map to a state."""
    from knowexec.executive import tree

    t0 = datetime(2025, 1, 2, tzinfo=timezone.utc)
    ended = (tree.SUCCEEDED, tree.FAILED, tree.TIMED_OUT, tree.PREEMPTED, tree.HALTED, tree.SAFETY_STOP)
    for i, status in enumerate(ended):
        kb.record_episode(f"t{i}", status, t0, t0 + timedelta(seconds=1), f"/runs/{i}", {})
    states = {r["task"]: r["state"] for r in kb.episodes()}
    assert states["t0"] == "ExecutionState_Succeeded" and states["t5"] == "ExecutionState_Failed"
    assert states["t4"] == "ExecutionState_Cancelled" and len(states) == len(ended)


def test_persistent_store_survives_reopen(tmp_path, task_file):
    loc = tmp_path / "kb"
    with KnowledgeBase.open(loc, VOCAB) as k:
        k.load([task_file])
        k.record_episode("roll", "failed", 0.0, 1.0, "/r", {})
        expected = k.task("roll")
    with KnowledgeBase.open(loc, VOCAB) as k:
        assert k.task("roll") == expected
        assert len(k.episodes()) == 1


def test_store_in_use_opens_read_only(tmp_path, task_file):
    loc = tmp_path / "kb"
    with KnowledgeBase.open(loc, VOCAB) as k:
        k.load([task_file])
        with KnowledgeBase.open(loc, VOCAB) as other:          # the folder is locked by `k`
            assert other.backend.read_only and other.task("roll") == k.task("roll")
            with pytest.raises(KnowledgeError) as e:
                other.load([task_file])
            assert str(loc) in str(e.value) and "another process" in str(e.value)


@pytest.mark.parametrize("query, expect", [
    ("SELECT ?x WHERE { ?x ?p ?o }", "SELECT ?x WHERE { VALUES"),
    ("PREFIX a: <http://a/{x}> SELECT * { ?x ?p ?o }", "SELECT * { VALUES"),
    ("SELECT ?x WHERE { ?x ?p \"}{\" . { SELECT ?y WHERE { ?y ?p ?o } } }", "WHERE { VALUES"),
    ("CONSTRUCT { ?x ?p ?o } WHERE { ?x ?p ?o }", "WHERE { VALUES"),
    ("ASK { ?x ?p ?o }", "ASK { VALUES"),
    ("# where {\nSELECT ?where WHERE { ?where ?p ?o }", "?where WHERE { VALUES"),
    ("DESCRIBE ?x", "DESCRIBE ?x\nVALUES"),
])
def test_inject_values(query, expect):
    out = inject_values(query, {"x": URIRef("http://e/x")})
    assert expect in out and "VALUES (?x) { (<http://e/x>) }" in out


def test_values_binding_on_every_backend(kb, task_file):
    kb.load([task_file])
    # ?segment is not projected: the embedded store falls back to a VALUES block
    q = "SELECT ?threshold WHERE { GRAPH ?g { ?segment kx:threshold ?threshold } }"
    rows = kb.query(q, {"segment": task_segment_iri("roll", 2.0)}).rows
    assert [float(r[0]) for r in rows] == [0.01]
    assert isinstance(kb.query("SELECT * { ?s ?p ?o } LIMIT 1"), QueryResult)
