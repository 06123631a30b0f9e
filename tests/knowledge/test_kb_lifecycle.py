"""The knowledge base's lifecycle: strict locations, portable graph names, removing specs,
reloading, refreshing the shipped specs, checked SPARQL updates, the preflight hook and
waiting for another process's lock."""
from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path

import pytest
from rdflib import Literal, URIRef

from kb_helpers import SEGMENT, SHIPPED, quads
from knowexec.knowledge import rdf as rdf_module
from knowexec.knowledge import store as store_module
from knowexec.knowledge.errors import KnowledgeError, SpecError
from knowexec.knowledge.rdf import (
    file_graph_iri, object_iri, source_graph_iri, specs_to_graph, standalone_segment_iri,
    task_iri, task_segment_iri,
)
from knowexec.knowledge.loader import load_file
from knowexec.knowledge.spec import ObjectSpec, TaskSpec
from knowexec.knowledge.store import (
    LIFECYCLE_GRAPH, KnowledgeBase, OxigraphBackend, endpoint_url,
)
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

pytestmark = pytest.mark.filterwarnings("ignore:Dataset.*is deprecated:DeprecationWarning")

OBJECTS = "object: cup\nkind: rigid\nmesh: cup1\n---\nobject: plate\nkind: rigid\nmesh: plate1\n"
BARE_SEGMENT = SEGMENT[:SEGMENT.index("model:")]         # no model files


@pytest.fixture
def shipped(tmp_path, monkeypatch) -> Path:
    """A copy of the shipped specs that the store takes as the shipped ones (to change them)."""
    root = tmp_path / "install" / "knowledge" / "shipped"
    shutil.copytree(SHIPPED, root)
    monkeypatch.setattr(rdf_module, "SHIPPED_DIR", root)
    monkeypatch.setattr(store_module, "SHIPPED_DIR", root)
    return root


def graphs(kb) -> set[str]:
    return {str(g) for g in kb.backend.graph_names()}


# ----------------------------------------------------------------------------- locations

@pytest.mark.parametrize("location, scheme", [("ftp://host/kb", "ftp"), ("file:///tmp/kb", "file"),
                                              ("sftp://me@host", "sftp")])
def test_a_url_of_another_scheme_is_an_error_naming_it(tmp_path, monkeypatch, location, scheme):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(KnowledgeError) as e:
        KnowledgeBase.open(location, VOCAB)
    assert f"scheme '{scheme}'" in str(e.value) and "http:// or https://" in str(e.value)
    assert list(tmp_path.iterdir()) == []                  # no folder named 'ftp:'


@pytest.mark.parametrize("location", ["http://[::1", "http://127.0.0.1:abc", "http://", "https:///kb",
                                      "http:/127.0.0.1", "http://127.0.0.1:99999", "http://a b:7878"])
def test_a_malformed_url_is_one_clear_error(tmp_path, monkeypatch, location):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(KnowledgeError, match="is not a valid URL") as e:
        KnowledgeBase.open(location, VOCAB)
    assert "--kb" in str(e.value)
    assert list(tmp_path.iterdir()) == []


def test_schemes_are_case_insensitive_and_paths_are_paths(tmp_path, monkeypatch):
    assert endpoint_url("HTTP://Host:7878/x") == "http://Host:7878/x"
    assert endpoint_url("HttpS://h") == "https://h"
    assert endpoint_url("my:kb") is None and endpoint_url("C:\\kb") is None and endpoint_url("kb") is None
    monkeypatch.chdir(tmp_path)
    with KnowledgeBase.open("my:kb", VOCAB) as k:           # a folder whose name has a colon
        assert isinstance(k.backend, OxigraphBackend) and (tmp_path / "my:kb").is_dir()
    with KnowledgeBase.open(":memory:", VOCAB) as k:
        assert k.backend.path is None
    with pytest.raises(KnowledgeError, match="is empty"):
        KnowledgeBase.open("", VOCAB)


# ----------------------------------------------------------------------------- graph names

def test_graph_names_are_portable(kb, task_file, write):
    (rep,) = kb.load([task_file])
    assert rep.graph == URIRef(f"https://w3id.org/knowexec/kb/graph/file/{rep.graph.split('/')[-2]}/task.yaml")
    assert len(rep.graph.split("/")[-2]) == 16
    sync = kb.ensure_shipped()
    assert str(source_graph_iri(SHIPPED / "drawer" / "drawer_opening.yaml")) == \
        "https://w3id.org/knowexec/kb/graph/shipped/drawer/drawer_opening.yaml"
    assert source_graph_iri(SHIPPED / "drawer" / "drawer_opening.yaml") in {r.graph for r in sync.reports}
    for line in kb.export("nquads").splitlines():           # no graph is named by a machine path
        graph = line.rsplit(" ", 2)[-2]
        assert "file:" not in graph and str(task_file.parent) not in graph, line
    assert kb.task("roll").source == task_file.resolve()    # kx:sourceFile keeps the path


def test_standalone_segment_iris_are_stable_per_file(kb, write):
    p = write("seg.yaml", SEGMENT)
    kb.load([p])
    iri = standalone_segment_iri(source_graph_iri(p), 2.0)
    assert kb.query("ASK { GRAPH ?g { ?s a kx:Segment } }", {"s": iri}).boolean
    p.write_text(SEGMENT.replace("threshold: 0.002", "threshold: 0.003"))
    kb.load([p])
    assert kb.query("SELECT ?s ?t WHERE { GRAPH ?g { ?s kx:threshold ?t } }", {"s": iri}).rows[0][1] \
        == Literal("0.003", datatype=URIRef("http://www.w3.org/2001/XMLSchema#double"))


def _legacy_load(kb, path: Path) -> URIRef:
    """Load ``path`` as stores before portable names did: the graph named by the file's URI."""
    ld = load_file(path, VOCAB)
    old = file_graph_iri(path)
    g = specs_to_graph(ld.specs, old)
    KnowledgeBase._document_triples(g, old, ld)
    kb.backend.replace_graphs({old: g})
    return old


def test_an_old_stores_file_graph_is_replaced_when_its_file_is_loaded_again(kb, task_file):
    old = _legacy_load(kb, task_file)
    (rep,) = kb.load([task_file])
    assert rep.replaced and rep.graph == source_graph_iri(task_file)
    assert str(old) not in graphs(kb) and str(rep.graph) in graphs(kb)
    assert [r["task"] for r in kb.tasks()] == ["roll"]


def test_loading_a_file_again_replaces_what_it_defined(kb, write):
    p = write("things.yaml", OBJECTS)
    kb.load([p])
    p.write_text("object: cup\nkind: rigid\nmesh: cup2\n")
    (rep,) = kb.load([p])
    assert rep.replaced and [o["object"] for o in kb.objects()] == ["cup"]
    assert kb.object("cup").mesh == "cup2"


# ----------------------------------------------------------------------------- remove

def test_remove_one_spec_of_a_multi_spec_file_then_the_last(kb, write):
    p = write("things.yaml", OBJECTS)
    kb.load([p])
    graph = source_graph_iri(p)
    cup = kb.query("SELECT ?s ?p ?o WHERE { GRAPH ?g { ?s ?p ?o } FILTER(?s = ?cup) }", {"cup": object_iri("cup")})
    (r,) = kb.remove(["cup"])
    assert (r.kind, r.name, r.graph, r.source, r.graph_dropped) == ("object", "cup", graph, str(p.resolve()), False)
    assert r.triples == len(cup) > 5
    assert [o["object"] for o in kb.objects()] == ["plate"] and kb.object("plate").mesh == "plate1"
    assert str(graph) in graphs(kb)
    (r,) = kb.remove(["object:plate"])
    assert r.graph_dropped and str(graph) not in graphs(kb) and kb.is_empty()


def test_remove_tasks_segments_and_sources(kb, task_file, write):
    seg = write("seg.yaml", SEGMENT)
    kb.load([task_file, seg, write("things.yaml", OBJECTS)])
    before = quads(kb)
    dry = kb.remove(["roll", "seg.yaml#2"], dry_run=True)
    assert {(r.kind, r.name) for r in dry} == {("segment", "seg.yaml#2"), ("task", "roll")}
    assert quads(kb) == before
    removed = kb.remove(["segment:2"], sources=[task_file])
    assert {(r.kind, r.name) for r in removed} == {("segment", "seg.yaml#2"), ("task", "roll")}
    assert all(r.graph_dropped for r in removed)
    assert kb.tasks() == [] and [o["object"] for o in kb.objects()] == ["cup", "plate"]
    with pytest.raises(KnowledgeError, match="nothing is loaded from"):
        kb.remove(sources=[task_file])
    assert kb.unload([write("things.yaml", OBJECTS)]) == [source_graph_iri(write("things.yaml", OBJECTS))]


def test_remove_unknown_or_ambiguous_names_changes_nothing(kb, task_file, write):
    kb.load([task_file, write("roll.yaml", "object: roll\nkind: rigid\n"),
             write("a/seg.yaml", BARE_SEGMENT), write("b/seg.yaml", BARE_SEGMENT)])
    before = quads(kb)
    with pytest.raises(KnowledgeError) as e:
        kb.remove(["cup", "rol"])                           # 'cup' is unknown: nothing goes
    assert "'cup'" in str(e.value) and "nothing was removed" in str(e.value)
    with pytest.raises(KnowledgeError, match="did you mean 'roll'"):
        kb.remove(["rol"])
    with pytest.raises(KnowledgeError, match="names both a object and a task|task:roll or"):
        kb.remove(["roll"])
    with pytest.raises(KnowledgeError, match="in more than one file"):
        kb.remove(["segment:2"])
    assert quads(kb) == before
    (r,) = kb.remove(["task:roll"])
    assert r.kind == "task" and kb.object("roll")
    (r,) = kb.remove([f"{task_file.parent / 'a' / 'seg.yaml'}#2"])
    assert r.source == str((task_file.parent / "a" / "seg.yaml").resolve())


def test_a_task_defined_in_two_graphs_is_removed_from_both(kb, task_file):
    kb.load([task_file])
    g = source_graph_iri(task_file)
    kb.backend.update(f"""INSERT {{ GRAPH <urn:copy> {{ ?s ?p ?o }} }} WHERE {{ GRAPH <{g}> {{ ?s ?p ?o }}
                          FILTER(STRSTARTS(STR(?s), "{task_iri('roll')}")) }}""")
    removed = kb.remove(["roll"])
    assert {str(r.graph) for r in removed} == {str(g), "urn:copy"} and kb.tasks() == []


# ----------------------------------------------------------------------------- the shipped specs

def _drawer_opening_timeout(kb) -> float:
    return kb.task("drawer_opening").segments[0].timeout


def test_shipped_specs_refresh_when_their_content_changed(kb, shipped):
    first = kb.ensure_shipped()
    assert first.first and first.message() is None and _drawer_opening_timeout(kb) == 10.0
    assert kb.ensure_shipped().reports == ()                # nothing changed: nothing loaded
    target = shipped / "drawer" / "drawer_opening.yaml"
    target.write_text(target.read_text().replace("timeout: 10.0", "timeout: 12.0"))
    (shipped / "drawer" / "extra.yaml").write_text("object: extra_box\nkind: rigid\n")
    sync = kb.ensure_shipped()
    assert sync.refreshed == ("drawer/drawer_opening.yaml", "drawer/extra.yaml")
    assert sync.message() == ("knowexec: refreshed 2 shipped spec file(s) that changed: "
                              "drawer/drawer_opening.yaml, drawer/extra.yaml")
    assert _drawer_opening_timeout(kb) == 12.0 and kb.object("extra_box")
    assert kb.ensure_shipped().message() is None
    (shipped / "drawer" / "extra.yaml").unlink()
    sync = kb.ensure_shipped()
    assert sync.dropped == ("drawer/extra.yaml",) and "extra_box" not in {o["object"] for o in kb.objects()}


def test_the_users_specs_never_change_behind_their_back(kb, shipped, write):
    kb.ensure_shipped()
    # removed by the user: stays out when its file changes; `load --shipped` brings it back
    kb.remove(["tray_closing"])
    assert kb.query("ASK { GRAPH ?l { ?t kx:removedAt ?when } }",
                    {"l": LIFECYCLE_GRAPH, "t": task_iri("tray_closing")}).boolean
    # defined by the user's own file instead
    kb.remove(["drawer"])
    mine = write("my_drawer.yaml", (shipped / "drawer" / "drawer.yaml").read_text().replace("mass: 3.0", "mass: 4.0"))
    kb.load([mine])
    # edited by a SPARQL update
    seg = task_segment_iri("drawer_closing", 1.0)
    kb.update(f"""DELETE {{ GRAPH ?g {{ <{seg}> kx:timeout ?t }} }} INSERT {{ GRAPH ?g {{ <{seg}> kx:timeout 11.0e0 }} }}
                  WHERE {{ GRAPH ?g {{ <{seg}> kx:timeout ?t }} }}""")
    for name in ("tray_closing", "drawer", "drawer_closing", "drawer_opening"):
        f = shipped / "drawer" / f"{name}.yaml"
        f.write_text(f.read_text() + "\n# changed upstream\n")
    sync = kb.ensure_shipped()
    assert sync.refreshed == ("drawer/drawer_opening.yaml",)
    assert sync.kept == ("drawer/drawer.yaml", "drawer/drawer_closing.yaml")
    assert "kept your version of 2 changed shipped file(s)" in sync.message()
    assert "tray_closing" not in {t["task"] for t in kb.tasks()}
    assert kb.object("drawer").mass == 4.0 and kb.object("drawer").source == mine.resolve()
    assert kb.task("drawer_closing").segments[0].timeout == 11.0
    # the next open says nothing more
    assert kb.ensure_shipped().message() is None
    reports = kb.load_shipped()
    assert "tray_closing" in {t["task"] for t in kb.tasks()}
    assert kb.object("drawer").mass == 4.0                  # still the user's file
    assert any("object 'drawer'" in r.kept for r in reports)
    assert kb.task("drawer_closing").segments[0].timeout != 11.0


def test_an_edited_shipped_spec_is_reported_only_when_its_file_changes(kb, shipped):
    kb.ensure_shipped()
    kb.update("DELETE { GRAPH ?g { ?o kx:mass ?m } } INSERT { GRAPH ?g { ?o kx:mass 5.0e0 } }"
              ' WHERE { GRAPH ?g { ?o kx:name "drawer" ; kx:mass ?m } }')
    target = shipped / "drawer" / "drawer_opening.yaml"
    target.write_text(target.read_text() + "\n# changed upstream\n")
    sync = kb.ensure_shipped()
    assert (sync.refreshed, sync.kept) == (("drawer/drawer_opening.yaml",), ())
    (shipped / "drawer" / "drawer.yaml").write_text((shipped / "drawer" / "drawer.yaml").read_text() + "\n#\n")
    assert kb.ensure_shipped().kept == ("drawer/drawer.yaml",) and kb.object("drawer").mass == 5.0


def test_a_store_whose_shipped_specs_were_all_removed_hears_of_new_ones(kb, shipped):
    kb.ensure_shipped()
    kb.remove([t["task"] for t in kb.tasks()] + [o["object"] for o in kb.objects()] + ["table_2_3_rolling.yaml#2"])
    assert kb.is_empty()
    (shipped / "drawer" / "extra.yaml").write_text("object: extra_box\nkind: rigid\n")
    sync = kb.ensure_shipped()
    assert sync.refreshed == ("drawer/extra.yaml",) and "refreshed 1" in sync.message()
    assert [o["object"] for o in kb.objects()] == ["extra_box"]


def test_an_old_stores_shipped_graphs_are_renamed_quietly(kb, shipped, tmp_path):
    other_clone = tmp_path / "old_clone" / "knowledge" / "shipped"
    shutil.copytree(shipped, other_clone)
    for f in sorted(other_clone.rglob("*.yaml")):
        _legacy_load(kb, f)
    shutil.rmtree(other_clone)                               # that clone is gone
    sync = kb.ensure_shipped()
    assert not sync.first and sync.message() is None
    assert not [g for g in graphs(kb) if g.startswith("file:")]
    shipped_tasks = sum(line.startswith("task:") for f in shipped.rglob("*.yaml")
                        for line in f.read_text(encoding="utf-8").splitlines())
    assert _drawer_opening_timeout(kb) == 10.0 and len(kb.tasks()) == shipped_tasks == 10


# ----------------------------------------------------------------------------- checked updates

def test_a_checked_update_edits_a_spec(kb, task_file):
    kb.load([task_file])
    seg = task_segment_iri("roll", 2.0)
    rep = kb.update(f"""DELETE {{ GRAPH ?g {{ <{seg}> kx:threshold ?t }} }}
                        INSERT {{ GRAPH ?g {{ <{seg}> kx:threshold "0.007"^^xsd:double }} }}
                        WHERE  {{ GRAPH ?g {{ <{seg}> kx:threshold ?t }} }}""")
    assert rep.graphs == (source_graph_iri(task_file),) and (rep.added, rep.removed) == (1, 1)
    assert "updated 1 graph(s)" in str(rep) and rep.checked == 1
    assert kb.task("roll").segment(2.0).threshold == 0.007
    assert kb.query("ASK { GRAPH ?g { ?g kx:editedAt ?t } }", {"g": source_graph_iri(task_file)}).boolean
    assert str(kb.update("DELETE DATA { <urn:a> <urn:b> <urn:c> }")) == "the update changed nothing"


@pytest.mark.parametrize("update, why", [
    ("DELETE {{ GRAPH ?g {{ ?s kx:threshold ?t }} }} WHERE {{ GRAPH ?g {{ ?s kx:threshold ?t }} }}",
     "no kx:threshold"),   # (rdflib 7.6 ignores DELETE WHERE { GRAPH ?g ... })
    ('INSERT DATA {{ <{seg}> kx:threshold "0.5"^^xsd:double }}', "2 values of kx:threshold"),     # default graph
    ("INSERT {{ GRAPH <urn:copy> {{ ?s ?p ?o }} }} WHERE {{ GRAPH ?g {{ ?s ?p ?o }} FILTER(?s = <{task}>) }}",
     "defined in 2 graphs"),
])
def test_an_update_that_breaks_a_spec_is_undone(kb, task_file, update, why):
    kb.load([task_file])
    before = quads(kb)
    with pytest.raises(KnowledgeError) as e:
        kb.update(update.format(seg=task_segment_iri("roll", 2.0), task=task_iri("roll")))
    assert "the update was undone" in str(e.value) and why in str(e.value) and "'roll'" in str(e.value)
    assert quads(kb) == before


def test_update_refuses_a_query(kb):
    with pytest.raises(KnowledgeError, match="not a SPARQL update"):
        kb.update("SELECT * WHERE { ?s ?p ?o }")


# ----------------------------------------------------------------------------- the preflight hook

class StubPreflight:
    """Refuses every object whose mesh is 'bad'; says which objects the tasks' segments find."""

    def __init__(self) -> None:
        self.calls: list[list[str]] = []
        self.found: dict[str, ObjectSpec | None] = {}

    def __call__(self, specs, lookup_object):
        self.calls.append([getattr(s, "task", None) or getattr(s, "object", None) or f"segment {s.id:g}" for s in specs])
        for s in specs:
            if isinstance(s, TaskSpec):
                for seg in s.segments:
                    self.found[seg.object] = lookup_object(seg.object)
        return [SpecError(s.source, 1, "mesh", "a good mesh", s.mesh) for s in specs
                if isinstance(s, ObjectSpec) and s.mesh == "bad"]


def test_the_preflight_runs_on_the_whole_batch_before_anything_is_written(task_file, write):
    stub = StubPreflight()
    kb = KnowledgeBase(OxigraphBackend(None), VOCAB, preflight=stub)
    kb.load([write("dough.yaml", "object: dough\nkind: dough\n")])
    before = quads(kb)
    bad = write("bad.yaml", "object: a\nkind: rigid\nmesh: bad\n---\nobject: b\nkind: rigid\nmesh: bad\n")
    with pytest.raises(SpecError) as e:
        kb.load([task_file, bad])
    assert stub.calls[-1] == ["roll", "a", "b"]
    assert "bad.yaml:1: field 'mesh'" in str(e.value) and len(e.value.others) == 1
    assert quads(kb) == before
    assert stub.found["dough"] == kb.object("dough")         # found in the store
    with pytest.raises(SpecError):
        kb.validate([bad])
    kb.load([task_file, write("dough2.yaml", "object: dough\nkind: dough\nvolume: 0.0003\n")], on_conflict="skip")
    kb.remove(["dough"])
    stub.found.clear()
    kb.validate([task_file, write("dough3.yaml", "object: dough\nkind: dough\nvolume: 0.0004\n")])
    assert stub.found["dough"].extra == {"volume": 0.0004}  # the batch's own object comes first


def test_the_preflight_checks_what_an_update_touched(task_file, write):
    stub = StubPreflight()
    kb = KnowledgeBase.open(":memory:", VOCAB, preflight=stub)
    kb.load([task_file, write("cup.yaml", "object: cup\nkind: rigid\nmesh: cup1\n")])
    before = quads(kb)
    stub.calls.clear()
    with pytest.raises(SpecError, match="mesh"):
        kb.update(f"""DELETE {{ GRAPH ?g {{ ?o kx:mesh ?m }} }} INSERT {{ GRAPH ?g {{ ?o kx:mesh "bad" }} }}
                      WHERE {{ GRAPH ?g {{ ?o kx:mesh ?m }} FILTER(?o = <{object_iri('cup')}>) }}""")
    assert stub.calls == [["cup"]] and quads(kb) == before


# ----------------------------------------------------------------------------- waiting for a lock

def test_opening_waits_for_another_holder_of_the_lock(tmp_path, task_file):
    loc = tmp_path / "kb"
    holder = KnowledgeBase.open(loc, VOCAB)
    t0 = time.monotonic()
    with pytest.raises(KnowledgeError, match="stayed in use by another process for 0.3 s"):
        KnowledgeBase.open(loc, VOCAB, lock_wait=0.3, if_locked="error")
    assert time.monotonic() - t0 >= 0.3
    threading.Timer(0.3, holder.close).start()               # released while the next one waits
    with KnowledgeBase.open(loc, VOCAB, lock_wait=20.0, if_locked="error") as k:
        assert not k.read_only
        k.load([task_file])
