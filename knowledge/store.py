"""The knowledge store: backends (embedded Oxigraph, a remote SPARQL 1.1 endpoint, rdflib in
memory) behind one small graph-level interface, and the ``KnowledgeBase`` facade.

The API speaks rdflib terms (URIRef, Literal, BNode); pyoxigraph and SPARQL-JSON terms are
converted at the boundary. Specs live in named graphs, one per loaded source file (the
file's URI); reloading a file replaces its graph atomically. Queries with parameters bind
them as data (pyoxigraph ``substitutions=``, rdflib ``initBindings``, or a ``VALUES`` block
built from ``term.n3()`` for remote endpoints) - never by pasting strings into SPARQL.

Prefixes: a query that does not start with ``PREFIX``/``BASE`` may use the standard
prefixes kx, SOMA (or soma), dul, rdf, rdfs, owl, xsd without declaring them.

Default graph: for ``query()`` the embedded store and the rdflib store read the union of
all graphs as the default graph. A remote endpoint does what it is configured to do
(``oxigraph serve --union-default-graph`` gives the same behaviour); knowexec's own queries
name their graphs and do not depend on it.
"""
from __future__ import annotations

import hashlib
import json
import os
import re
import urllib.parse
from dataclasses import dataclass
from datetime import datetime, timezone
from difflib import get_close_matches
from pathlib import Path
from typing import Any, Iterable, Mapping

import pyoxigraph as ox
from rdflib import RDF, XSD, Graph, Literal, URIRef

from . import queries as Q
from .backends import (  # noqa: F401 - re-exported: the store's public API
    SERVE_HINT, Backend, OxigraphBackend, RdflibMemoryBackend, SparqlEndpointBackend,
)
from .errors import KnowledgeError, SpecError
from .loader import LoadedFile, load_file
from .rdf import (
    KB, KX, ONTOLOGY_FILE, ONTOLOGY_GRAPH, SOMA, file_graph_iri, object_from_rdf, object_iri,
    path_of_file_graph, specs_to_graph, task_from_rdf, task_iri,
)
from .spec import ObjectSpec, SegmentSpec, TaskSpec
from .vocabulary import ConditionVocabulary, fingerprint, ontology_triples
from .sparql import QueryResult, Term, as_term, inject_values, values_clause  # noqa: F401 - re-exported

SHIPPED_DIR = Path(__file__).with_name("shipped")
_EXPORT_PREFIXES = dict(Q.PREFIXES)


# ----------------------------------------------------------------------------- the facade

@dataclass(frozen=True)
class LoadReport:
    """What loading (or validating) one source file did."""

    path: Path                       # the source file (absolute)
    graph: URIRef                    # its named graph
    tasks: tuple[str, ...]
    segments: tuple[float, ...]      # ids of segments loaded on their own (not in a task)
    objects: tuple[str, ...]
    files: tuple[Path, ...]          # every spec file read (the file, then referenced segment files)
    model_files: tuple[Path, ...]
    triples: int
    replaced: bool                   # the graph existed before
    stale_dropped: tuple[URIRef, ...] = ()   # graphs of moved/deleted files that defined the same names
    written: bool = True             # False for validate()

    def __str__(self) -> str:
        parts = []
        if self.tasks:
            parts.append("task " + ", ".join(self.tasks))
        if self.segments:
            parts.append("segment " + ", ".join(str(s) for s in self.segments))
        if self.objects:
            parts.append("object " + ", ".join(self.objects))
        verb = ("reloaded" if self.replaced else "loaded") if self.written else "valid"
        extra = f", {len(self.files) - 1} segment file(s)" if len(self.files) > 1 else ""
        return (f"{verb} {self.path}: {'; '.join(parts) or 'nothing'} ({self.triples} triples,"
                f" {len(self.model_files)} model file(s){extra})")


def default_location() -> str | Path:
    """``KNOWEXEC_KB`` if set, else the user data folder ``<user_data_dir>/knowexec/kb``."""
    env = os.environ.get("KNOWEXEC_KB")
    if env:
        return env
    import platformdirs
    return Path(platformdirs.user_data_dir("knowexec")) / "kb"


_OUTCOME_STATES = {
    "succeeded": "ExecutionState_Succeeded", "success": "ExecutionState_Succeeded",
    "ok": "ExecutionState_Succeeded",
    "failed": "ExecutionState_Failed", "failure": "ExecutionState_Failed",
    "timed_out": "ExecutionState_Failed", "timeout": "ExecutionState_Failed",
    "aborted": "ExecutionState_Failed", "error": "ExecutionState_Failed",
    "halted": "ExecutionState_Cancelled", "preempted": "ExecutionState_Cancelled",
    "cancelled": "ExecutionState_Cancelled", "canceled": "ExecutionState_Cancelled",
    "stopped": "ExecutionState_Cancelled",
    "paused": "ExecutionState_Paused", "running": "ExecutionState_Active",
    "active": "ExecutionState_Active", "pending": "ExecutionState_Pending",
}


def _json_default(x: Any) -> Any:
    if hasattr(x, "item") and callable(x.item):    # numpy scalars
        return x.item()
    if hasattr(x, "tolist") and callable(x.tolist):  # numpy arrays
        return x.tolist()
    if isinstance(x, (Path, datetime)):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


def _dt_literal(t: datetime | float) -> Literal:
    if isinstance(t, (int, float)):
        t = datetime.fromtimestamp(float(t), tz=timezone.utc)
    return Literal(t.isoformat(), datatype=XSD.dateTime)


def _py(t: Term | None) -> Any:
    """A result term as a plain Python value (numbers, text, IRIs as text)."""
    if t is None:
        return None
    if isinstance(t, Literal):
        if t.datatype in (XSD.double, XSD.decimal, XSD.float):
            return float(str(t))
        if t.datatype == XSD.integer:
            return int(str(t))
        if t.datatype == RDF.JSON:
            return json.loads(str(t))
        if t.datatype == XSD.dateTime:
            v = t.toPython()
            return v if isinstance(v, datetime) else str(t)
        return str(t)
    return str(t)


def _yaml_files(paths: Iterable[str | Path]) -> list[tuple[Path, bool]]:
    """(file, explicit) for every path; folders give their *.yaml / *.yml files, sorted."""
    out: list[tuple[Path, bool]] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            found = sorted({*p.rglob("*.yaml"), *p.rglob("*.yml")})
            if not found:
                raise KnowledgeError(f"no YAML spec files (*.yaml, *.yml) in the folder {p}")
            out += [(f, False) for f in found]
        else:
            out.append((p, True))
    return out


def ontology_graph(vocabulary: ConditionVocabulary) -> Graph:
    """The ontology: the shipped ``knowexec.ttl`` and the terms of the vocabulary's condition
    kinds (generated from their declarations: ``knowledge.vocabulary.ontology_triples``)."""
    g = Graph().parse(ONTOLOGY_FILE, format="turtle")
    for triple in ontology_triples(vocabulary):
        g.add(triple)
    return g


class KnowledgeBase:
    """The knowledge base: specs in, typed specs out, runs recorded as episodes.

    ``vocabulary`` says which condition kinds specs may name (``executive.vocabulary``)."""

    def __init__(self, backend: Backend, vocabulary: ConditionVocabulary, location: str | None = None) -> None:
        self.backend = backend
        self.vocabulary = vocabulary
        self.location = location
        self._ensure_ontology()

    # -- opening ---------------------------------------------------------------------------

    @classmethod
    def open(cls, location: str | Path | None, vocabulary: ConditionVocabulary) -> "KnowledgeBase":
        """None: ``KNOWEXEC_KB`` or the user data folder; ``":memory:"``: in-memory Oxigraph;
        ``http(s)://...``: a remote SPARQL endpoint; anything else: a folder for a
        persistent Oxigraph store (created if missing)."""
        if location is None:
            location = default_location()
        text = str(location)
        if text == ":memory:":
            return cls(OxigraphBackend(None), vocabulary, text)
        if text.startswith(("http://", "https://")):
            return cls(SparqlEndpointBackend(text), vocabulary, text)
        path = Path(text).expanduser()
        return cls(OxigraphBackend(path), vocabulary, str(path))

    def close(self) -> None:
        self.backend.close()

    def __enter__(self) -> "KnowledgeBase":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _ensure_ontology(self) -> None:
        """Put the shipped ontology in its named graph if it is missing or changed."""
        if getattr(self.backend, "read_only", False):
            return
        text = ONTOLOGY_FILE.read_bytes() + fingerprint(self.vocabulary).encode("utf-8")
        digest = Literal(hashlib.sha256(text).hexdigest())
        stored = self.backend.query(Q.ONTOLOGY_HASH, union_default=False).rows
        if not stored or stored[0][0] != digest:
            g = ontology_graph(self.vocabulary)
            g.add((ONTOLOGY_GRAPH, KX.contentHash, digest))
            self.backend.replace_graphs({ONTOLOGY_GRAPH: g})

    # -- loading ---------------------------------------------------------------------------

    def _prepare(self, paths: Iterable[str | Path], on_conflict: str = "error"
                 ) -> list[tuple[LoadedFile, URIRef, Graph, tuple[URIRef, ...]]]:
        """Validate every file; build its graph; check names against the batch and the store."""
        entries = _yaml_files(paths)
        loaded: list[tuple[LoadedFile, bool]] = []
        errors: list[SpecError] = []
        for f, explicit in entries:
            try:
                loaded.append((load_file(f, self.vocabulary), explicit))
            except SpecError as exc:
                errors.append(exc)
        if errors:
            flat = [x for e in errors for x in (e, *e.others)]
            raise flat[0].with_others(flat[1:])
        # files found in a folder that a task of this batch references are part of that task
        referenced = {p for ld, _ in loaded for p in ld.files[1:]}
        loaded = [(ld, ex) for ld, ex in loaded if ex or ld.path not in referenced]
        seen_paths: dict[Path, int] = {}
        unique = []
        for ld, ex in loaded:
            if ld.path not in seen_paths:
                seen_paths[ld.path] = 1
                unique.append(ld)
        # names: unique in the batch, and not defined by another (existing) file in the store
        owners: dict[URIRef, Path] = {}
        out = []
        for ld in unique:
            graph_iri = file_graph_iri(ld.path)
            stale: list[URIRef] = []
            conflict = None
            for spec in ld.specs:
                if isinstance(spec, SegmentSpec):
                    continue
                iri = task_iri(spec.task) if isinstance(spec, TaskSpec) else object_iri(spec.object)
                label = f"task {spec.task!r}" if isinstance(spec, TaskSpec) else f"object {spec.object!r}"
                if iri in owners and owners[iri] != ld.path:
                    conflict = KnowledgeError(f"{label} is defined by both {owners[iri]} and {ld.path}",
                                              hint="rename one of them, or load only one")
                    break
                owners[iri] = ld.path
                for row in self.backend.query(Q.SPEC_GRAPH, {"spec": iri}, union_default=False).rows:
                    g = row[1]
                    if g == graph_iri:
                        continue
                    other = path_of_file_graph(g)
                    if other is not None and not other.exists():
                        stale.append(g)          # its file was moved or deleted: replace it
                        continue
                    conflict = KnowledgeError(
                        f"{label} in {ld.path} is already defined by {other or g} in the knowledge base",
                        hint=f"rename it, or `knowexec kb unload {other or g}` first")
                    break
                if conflict:
                    break
            if conflict is not None:
                if on_conflict == "skip":
                    continue
                raise conflict
            g = specs_to_graph(ld.specs, graph_iri)
            self._document_triples(g, graph_iri, ld)
            out.append((ld, graph_iri, g, tuple(dict.fromkeys(stale))))
        return out

    @staticmethod
    def _document_triples(g: Graph, graph_iri: URIRef, ld: LoadedFile) -> None:
        h = hashlib.sha256()
        for f in ld.files + ld.model_files:
            try:
                h.update(Path(f).read_bytes())
            except OSError:
                pass
        g.add((graph_iri, RDF.type, KX.SpecDocument))
        g.add((graph_iri, KX.sourceFile, Literal(str(ld.path))))
        g.add((graph_iri, KX.contentHash, Literal(h.hexdigest())))
        g.add((graph_iri, KX.loadedAt, _dt_literal(datetime.now(timezone.utc))))
        for f in ld.files[1:]:
            g.add((graph_iri, KX.readsFile, Literal(str(f))))

    def _reports(self, prepared, written: bool) -> list[LoadReport]:
        existing = self.backend.graph_names()
        return [LoadReport(
            path=ld.path, graph=gi,
            tasks=tuple(s.task for s in ld.specs if isinstance(s, TaskSpec)),
            segments=tuple(s.id for s in ld.specs if isinstance(s, SegmentSpec)),
            objects=tuple(s.object for s in ld.specs if isinstance(s, ObjectSpec)),
            files=tuple(ld.files), model_files=tuple(dict.fromkeys(ld.model_files)),
            triples=len(g), replaced=gi in existing, stale_dropped=stale, written=written,
        ) for ld, gi, g, stale in prepared]

    def validate(self, paths: Iterable[str | Path]) -> list[LoadReport]:
        """Check files as ``load`` would (SpecError / KnowledgeError), changing nothing."""
        return self._reports(self._prepare(paths), written=False)

    def load(self, paths: Iterable[str | Path], *, on_conflict: str = "error") -> list[LoadReport]:
        """Validate ALL files first (a bad one raises SpecError and nothing changes), then put
        each file's specs in its own named graph, replacing what that file loaded before.
        A task's referenced segment files are part of the task's graph. Folders load their
        YAML files. ``on_conflict='skip'`` skips files whose names another file defines."""
        prepared = self._prepare(paths, on_conflict)
        reports = self._reports(prepared, written=True)
        graphs = {gi: g for _, gi, g, _ in prepared}
        stale = [s for *_, st in prepared for s in st]
        if graphs or stale:
            self.backend.replace_graphs(graphs, drop=stale)
        return reports

    def unload(self, paths: Iterable[str | Path]) -> list[URIRef]:
        """Drop the graphs of the given source files (or graph IRIs); returns those dropped."""
        existing = self.backend.graph_names()
        drop = []
        for p in paths:
            s = str(p)
            g = URIRef(s) if isinstance(p, URIRef) or s.startswith("file:") or "://" in s else file_graph_iri(p)
            if g in existing and g != ONTOLOGY_GRAPH:
                drop.append(g)
            else:
                raise KnowledgeError(f"nothing is loaded from {p}",
                                     hint="`knowexec kb list` shows the loaded sources")
        self.backend.replace_graphs({}, drop=drop)
        return drop

    def is_empty(self) -> bool:
        """True if the store holds no task, segment or object."""
        return not self.backend.query(Q.ANY_SPEC, union_default=False).boolean

    def load_shipped(self) -> list[LoadReport]:
        """(Re)load every YAML file under ``knowledge/shipped/`` (skipping any whose names the
        user's own files already define)."""
        if not any(SHIPPED_DIR.rglob("*.yaml")) and not any(SHIPPED_DIR.rglob("*.yml")):
            return []
        return self.load([SHIPPED_DIR], on_conflict="skip")

    def ensure_shipped(self) -> list[LoadReport]:
        """If the store holds no task, load every YAML file under ``knowledge/shipped/``
        (skipping any whose names the user's own files already define)."""
        if self.backend.query(Q.ANY_TASK, union_default=False).boolean:
            return []
        return self.load_shipped()

    # -- reading ---------------------------------------------------------------------------

    def _rows(self, sparql: str, bindings: Mapping[str, Any] | None = None) -> list[dict[str, Any]]:
        return [{k: _py(v) for k, v in d.items()}
                for d in self.backend.query(sparql, bindings, union_default=False).dicts()]

    def tasks(self) -> list[dict[str, Any]]:
        """One row per task: task, objects, segments, sequence, source."""
        return [{"task": r["name"], "objects": ", ".join(r["objects"]), "segments": r["segments"],
                 "sequence": ("(plan)" if r["sequence"] is None else ", ".join(f"{x:g}" for x in r["sequence"])),
                 "source": r["source"]}
                for r in self._rows(Q.TASKS)]

    def segments(self) -> list[dict[str, Any]]:
        """One row per segment (in a task, or loaded on its own: task None): task, id, object,
        primitive, models, source."""
        out: dict[str, dict[str, Any]] = {}
        for r in self._rows(Q.SEGMENTS):
            row = out.setdefault(r["segment"], {
                "task": r["taskname"], "id": r["id"], "object": r["object"], "primitive": r["primitive"],
                "models": [], "source": r["source"]})
            if r["mtype"] is not None:
                row["models"].append(r["mtype"])
        for row in out.values():
            row["models"] = ", ".join(row["models"])
        return list(out.values())

    def objects(self) -> list[dict[str, Any]]:
        """One row per object: object, kind, mass, source."""
        kinds = {str(KX.Drawer): "drawer", str(KX.Tray): "tray", str(KX.Dough): "dough",
                 str(KX.RigidObject): "rigid"}
        return [{"object": r["name"], "kind": kinds.get(r["type"], r["type"]), "mass": r["mass"],
                 "source": r["source"]} for r in self._rows(Q.OBJECTS)]

    def models(self) -> list[dict[str, Any]]:
        """One row per model file: task, segment, modeltype, file, gmmtype, dt, input, output, path."""
        dims = lambda d: "[" + ", ".join(d) + "]"  # noqa: E731
        return [{"task": r["taskname"], "segment": r["id"], "modeltype": r["modeltype"], "file": r["file"],
                 "gmmtype": r["gmmtype"], "dt": r["dt"], "input": f"{r['intype']} {dims(r['indims'])}",
                 "output": f"{r['outtype']} {dims(r['outdims'])}", "path": r["path"]}
                for r in self._rows(Q.MODELS)]

    def _subtree(self, root: URIRef) -> Graph:
        g = Graph()
        res = self.backend.query(Q.SPEC_TRIPLES, {"root": root, "prefix": Literal(f"{root}/")},
                                 union_default=False)
        i_s, i_p, i_o = (res.variables.index(v) for v in ("s", "p", "o"))
        for r in res.rows:
            g.add((r[i_s], r[i_p], r[i_o]))
        return g

    def _unknown(self, what: str, name: str, known: list[str]) -> KnowledgeError:
        close = get_close_matches(name, known, n=1)
        listed = ", ".join(known) if known else f"none (the knowledge base holds no {what}s yet)"
        return KnowledgeError(
            f"unknown {what} {name!r}" + (f" - did you mean {close[0]!r}?" if close else "")
            + f"; known {what}s: {listed}",
            hint=f"`knowexec kb list` shows what the knowledge base holds; `knowexec kb load FILE` adds a {what}")

    def task(self, name: str) -> TaskSpec:
        """The task ``name``, read from the knowledge base (edits made there count)."""
        iri = task_iri(name)
        if not self.backend.query(Q.TASK_GRAPH, {"task": iri}, union_default=False).rows:
            raise self._unknown("task", name, [r["task"] for r in self.tasks()])
        return task_from_rdf(self._subtree(iri), iri)

    def object(self, name: str) -> ObjectSpec:
        """The object ``name``, read from the knowledge base."""
        iri = object_iri(name)
        if not self.backend.query(Q.SPEC_GRAPH, {"spec": iri}, union_default=False).rows:
            raise self._unknown("object", name, [r["object"] for r in self.objects()])
        return object_from_rdf(self._subtree(iri), iri)

    # -- SPARQL ----------------------------------------------------------------------------

    def query(self, sparql: str, bindings: Mapping[str, Any] | None = None) -> QueryResult:
        """Run a SPARQL query; ``bindings`` (name -> rdflib term or Python value) are bound
        as data, never pasted into the text."""
        return self.backend.query(sparql, bindings)

    def update(self, sparql: str) -> None:
        """Run a SPARQL update (edit specs in their file's graph to change the next run)."""
        self.backend.update(sparql)

    def export(self, fmt: str = "turtle", graph: str | URIRef | None = None) -> str:
        """The store (or one graph) as ``turtle`` (triples of all graphs merged), ``trig`` or
        ``nquads``. Numbers are written exactly."""
        quads = list(ox.parse(self.backend.dump_nquads().encode("utf-8"), format=ox.RdfFormat.N_QUADS))
        if graph is not None:
            gn = ox.NamedNode(str(graph))
            quads = [q for q in quads if q.graph_name == gn]
        if fmt == "nquads":
            return ox.serialize(quads, format=ox.RdfFormat.N_QUADS).decode("utf-8")
        if fmt == "trig":
            return ox.serialize(quads, format=ox.RdfFormat.TRIG, prefixes=_EXPORT_PREFIXES).decode("utf-8")
        if fmt == "turtle":
            triples = list(dict.fromkeys(q.triple for q in quads))
            return ox.serialize(triples, format=ox.RdfFormat.TURTLE, prefixes=_EXPORT_PREFIXES).decode("utf-8")
        raise KnowledgeError(f"unknown export format {fmt!r}; use turtle, trig or nquads")

    # -- episodes --------------------------------------------------------------------------

    def record_episode(self, task: str | TaskSpec, outcome: str, started: datetime | float,
                       ended: datetime | float, run_dir: str | Path, summary: Mapping[str, Any]) -> URIRef:
        """Record a run as a SOMA:Episode in its own named graph; returns the episode IRI."""
        name = task.task if isinstance(task, TaskSpec) else str(task)
        state = _OUTCOME_STATES.get(outcome)
        if state is None:
            raise KnowledgeError(f"unknown run outcome {outcome!r}; known: {', '.join(_OUTCOME_STATES)}")
        start_lit, end_lit = _dt_literal(started), _dt_literal(ended)
        try:
            summary_json = json.dumps(dict(summary), default=_json_default, ensure_ascii=False,
                                      separators=(",", ":"))
        except (TypeError, ValueError) as exc:
            raise KnowledgeError(f"the run summary cannot be stored as JSON: {exc}") from None
        start_dt = start_lit.toPython()
        if isinstance(start_dt, datetime) and start_dt.tzinfo is not None:
            start_dt = start_dt.astimezone(timezone.utc)
        stamp = start_dt.strftime("%Y%m%dT%H%M%S%f") if isinstance(start_dt, datetime) else \
            re.sub(r"[^0-9A-Za-z]", "", str(start_lit))
        digest = hashlib.sha1(f"{name}\n{start_lit}\n{run_dir}".encode()).hexdigest()[:8]
        tail = f"{urllib.parse.quote(name, safe='')}/{stamp}-{digest}"
        ep, gi = URIRef(f"{KB}episode/{tail}"), URIRef(f"{KB}graph/episode/{tail}")
        g = Graph()
        g.add((ep, RDF.type, SOMA.Episode))
        g.add((ep, KX.taskName, Literal(name)))
        g.add((ep, KX.ofTask, task_iri(name)))
        g.add((ep, SOMA.hasExecutionState, SOMA[state]))
        g.add((ep, KX.outcome, Literal(outcome)))
        g.add((ep, KX.startedAt, start_lit))
        g.add((ep, KX.endedAt, end_lit))
        g.add((ep, KX.runFolder, Literal(str(run_dir))))
        g.add((ep, KX.summary, Literal(summary_json, datatype=RDF.JSON)))
        self.backend.replace_graphs({gi: g})
        return ep

    def episodes(self, task: str | None = None, *, summary: bool = False) -> list[dict[str, Any]]:
        """Recorded runs, newest first (of one task if given): started, task, outcome, state,
        ended, run_dir, episode (its IRI); with ``summary=True`` also the run's summary dict."""
        rows = self._rows(Q.EPISODES, {"taskname": Literal(task)} if task is not None else None)
        out = []
        for r in rows:
            row = {"started": r["started"], "task": r["taskname"], "outcome": r["outcome"],
                   "state": (r["state"] or "").rsplit("#", 1)[-1] or None, "ended": r["ended"],
                   "run_dir": r["run"], "episode": r["episode"]}
            if summary:
                row["summary"] = r["summary"]
            out.append(row)
        return out
