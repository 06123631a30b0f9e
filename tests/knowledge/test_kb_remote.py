"""The knowledge base through a remote SPARQL 1.1 endpoint: a real `oxigraph serve`."""
from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from rdflib import Graph, Literal

from kb_helpers import SEGMENT, TASK
from knowexec.knowledge import queries as Q
from knowexec.knowledge.errors import KnowledgeError, SpecError
from knowexec.knowledge.loader import load_task_file
from knowexec.knowledge.rdf import KX, source_graph_iri, task_segment_iri
from knowexec.knowledge.store import KnowledgeBase, SparqlEndpointBackend
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()



def _oxigraph_binary() -> str | None:
    here = Path(sys.executable).parent / "oxigraph"
    return str(here) if here.is_file() else shutil.which("oxigraph")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def endpoint(tmp_path_factory):
    binary = _oxigraph_binary()
    if binary is None:
        pytest.skip("the `oxigraph` server binary is not installed (pip install oxigraph)")
    port = _free_port()
    loc = tmp_path_factory.mktemp("oxserve")
    log = open(loc.parent / f"oxigraph-{port}.log", "wb")
    proc = subprocess.Popen([binary, "serve", "--location", str(loc / "db"), "--bind", f"127.0.0.1:{port}"],
                            stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                req = urllib.request.Request(url + "/query", data=b"ASK {}", method="POST",
                                             headers={"Content-Type": "application/sparql-query"})
                with urllib.request.urlopen(req, timeout=1):
                    break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    pytest.fail(f"oxigraph serve did not start (exit {proc.poll()}); see {log.name}")
                time.sleep(0.1)
        yield url
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        log.close()


@pytest.fixture
def kb(endpoint):
    k = KnowledgeBase.open(endpoint, VOCAB)
    assert isinstance(k.backend, SparqlEndpointBackend)
    yield k
    for g in k.backend.graph_names():      # leave the server empty for the next test
        k.backend.replace_graphs({}, drop=[g])
    k.close()


def _count(kb, graph) -> int:
    return int(kb.query(f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH <{graph}> {{ ?s ?p ?o }} }}").rows[0][0])


def test_load_query_reload_export_episode(kb, write):
    write("reach.yaml", SEGMENT.replace("id: 2.0", "id: 1.0"))
    task_file = write("task.yaml", TASK)
    obj = write("dough.yaml", "object: dough\nkind: dough\nvolume: 0.0002\n")
    reps = kb.load([task_file, obj])
    assert [r.replaced for r in reps] == [False, False]
    assert kb.task("roll") == load_task_file(task_file, VOCAB)
    assert kb.object("dough").extra == {"volume": 0.0002}
    assert [r["task"] for r in kb.tasks()] == ["roll"]
    assert kb.segments()[0]["models"] == "CDS, GMR"
    n = _count(kb, source_graph_iri(task_file))

    # reload: the graph is replaced (PUT), no duplicates; a change shows in the next read
    task_file.write_text(TASK.replace("threshold: 0.01", "threshold: 0.03"))
    (rep,) = kb.load([task_file])
    assert rep.replaced and _count(kb, source_graph_iri(task_file)) == n
    assert kb.task("roll").segment(2.0).threshold == 0.03
    rows = kb.query(Q.SEGMENT_THRESHOLD, {"segment": task_segment_iri("roll", 2.0)}).rows
    assert [float(r[1]) for r in rows] == [0.03]

    # a bad file in the batch changes nothing
    before = set(kb.export("nquads").splitlines())
    bad = write("bad.yaml", SEGMENT.replace("gmmtype: Master", "gmmttype: Master"))
    with pytest.raises(SpecError, match="did you mean 'gmmtype'"):
        kb.load([obj, bad])
    assert set(kb.export("nquads").splitlines()) == before

    # export
    g = Graph().parse(data=kb.export("turtle"), format="turtle")
    assert {float(o) for o in g.objects(None, KX.threshold)} == {0.002, 0.03}
    assert f"<{source_graph_iri(task_file)}>" in kb.export("nquads")

    # episodes
    ep = kb.record_episode("roll", "halted", 100.0, 101.5, "/runs/r1", {"ticks": 1500})
    (row,) = kb.episodes("roll", summary=True)
    assert row["episode"] == str(ep) and row["state"] == "ExecutionState_Cancelled"
    assert row["summary"] == {"ticks": 1500} and row["run_dir"] == "/runs/r1"


def test_hostile_binding_is_data(kb, write):
    kb.load([write("o.yaml", "object: cup\nkind: rigid\nmesh: cup1\n")])
    before = set(kb.export("nquads").splitlines())
    for hostile in ['x" } ; DROP ALL ; #', "x' } } DROP ALL", 'cup1"^^<http://e/x> } DROP ALL {', "{}\\"]:
        res = kb.query("SELECT ?o WHERE { GRAPH ?g { ?o kx:mesh ?m } }", {"m": Literal(hostile)})
        assert res.rows == []
    assert [str(r[0]).rsplit("/", 1)[1] for r in
            kb.query("SELECT ?o WHERE { GRAPH ?g { ?o kx:mesh ?m } }", {"m": "cup1"}).rows] == ["cup"]
    assert set(kb.export("nquads").splitlines()) == before


def test_unreachable_endpoint_is_a_clear_error():
    url = f"http://127.0.0.1:{_free_port()}"
    with pytest.raises(KnowledgeError) as e:
        KnowledgeBase.open(url, VOCAB)
    assert url in str(e.value) and "oxigraph serve --location DIR --bind 127.0.0.1:7878" in str(e.value)


def test_lifecycle_on_a_remote_endpoint(kb, write):
    """remove, a checked update (undone when it breaks a spec, also in the default graph) and
    the shipped specs' first load, through the Graph Store Protocol."""
    things = write("things.yaml", "object: cup\nkind: rigid\nmesh: cup1\n---\nobject: plate\nkind: rigid\n")
    kb.load([things])
    (r,) = kb.remove(["cup"])
    assert not r.graph_dropped and [o["object"] for o in kb.objects()] == ["plate"]
    before = set(kb.export("nquads").splitlines())
    plate = "https://w3id.org/knowexec/kb/object/plate"
    with pytest.raises(KnowledgeError, match="update was undone.*'plate'.*2 values of kx:load"):
        kb.update(f'INSERT DATA {{ <{plate}> kx:load "1.0"^^xsd:double }}')        # into the default graph
    assert set(kb.export("nquads").splitlines()) == before
    rep = kb.update(f'DELETE {{ GRAPH ?g {{ <{plate}> kx:load ?l }} }} INSERT {{ GRAPH ?g {{ <{plate}> kx:load 2.0e0 }} }}'
                    f' WHERE {{ GRAPH ?g {{ <{plate}> kx:load ?l }} }}')
    assert rep.added == rep.removed == 1 and kb.object("plate").load == 2.0
    sync = kb.ensure_shipped()
    assert sync.first and "drawer_opening" in {t["task"] for t in kb.tasks()}
    assert kb.ensure_shipped().reports == ()
