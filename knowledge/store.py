"""The knowledge store: backends (embedded Oxigraph, a remote SPARQL 1.1 endpoint, rdflib in
memory) behind one small graph-level interface, and the ``KnowledgeBase`` facade.

The API speaks rdflib terms (URIRef, Literal, BNode); pyoxigraph and SPARQL-JSON terms are
converted at the boundary. Specs live in named graphs, one per loaded source file
(``rdf.source_graph_iri``: portable names, no machine path); reloading a file replaces its
graph atomically. Queries with parameters bind them as data (pyoxigraph ``substitutions=``,
rdflib ``initBindings``, or a ``VALUES`` block built from ``term.n3()`` for remote
endpoints) - never by pasting strings into SPARQL.

Lifecycle: ``remove`` takes specs out by name (or whatever a file loaded), ``update`` runs a
SPARQL update and undoes it unless every spec still reads back, and ``ensure_shipped``
reloads the shipped spec files whose content changed - never a spec the user defines, edited
or removed. What the store remembers for that (the shipped files' hash, the removed specs)
is in the graph ``LIFECYCLE_GRAPH``.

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
import re
import urllib.parse
from dataclasses import replace
from datetime import datetime, timezone
from difflib import get_close_matches
from itertools import groupby
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import pyoxigraph as ox
from rdflib import RDF, XSD, Graph, Literal, URIRef

from . import queries as Q
from .backends import (  # noqa: F401 - re-exported: the store's public API
    DEFAULT_GRAPH, NO_WAIT, SERVE_HINT, Backend, GraphName, OxigraphBackend, RdflibMemoryBackend,
    SparqlEndpointBackend,
)
from .errors import KnowledgeError, SpecError
from .lifecycle import (  # noqa: F401 - LIFECYCLE_GRAPH, the reports re-exported
    LIFECYCLE_GRAPH, SHIPPED_ROOT, Document, Entry, LoadReport, Removal, ShippedSync, StoreState, UpdateReport,
    Write, content_hash, displaced_graphs, forget_removals, graph_sets, is_below, no_longer_shipped,
    previous_graphs, rdflib_graph, resolve_name, set_shipped_hash, shipped_path, shipped_relative,
    shipped_status, shipped_tree_hash, spec_label, undone_error,
)
from .loader import LoadedFile, load_file
from .location import default_location, endpoint_url, open_backend  # noqa: F401 - re-exported
from . import rdf
from .rdf import (  # noqa: F401 - SHIPPED_DIR re-exported
    KB, KX, ONTOLOGY_FILE, ONTOLOGY_GRAPH, SHIPPED_DIR, SHIPPED_GRAPHS, SOMA, file_graph_iri, name_of,
    object_from_rdf, object_iri, path_of_file_graph, segment_from_rdf, source_graph_iri, spec_iri,
    specs_to_graph, task_from_rdf, task_iri,
)
from .spec import ObjectSpec, SegmentSpec, Spec, TaskSpec
from .vocabulary import ConditionVocabulary, fingerprint, ontology_triples
from .sparql import (  # noqa: F401 - re-exported
    QueryResult, Term, _from_ox, as_term, inject_values, is_update, values_clause,
)

_EXPORT_PREFIXES = dict(Q.PREFIXES)

_RESERVED_GRAPHS = (ONTOLOGY_GRAPH, LIFECYCLE_GRAPH)

#: ``preflight(specs, lookup_object) -> errors``: checks a batch of specs before anything is
#: written; ``lookup_object(name)`` finds an object among the batch, then in the store.
ObjectLookup = Callable[[str], "ObjectSpec | None"]
Preflight = Callable[[list[Spec], ObjectLookup], list[SpecError]]

#: How ``load`` treats a spec another file already defines: ``error``; ``skip`` it (leave it
#: to that file); ``keep`` - as skip, and a graph whose file is gone counts as the user's too
#: (only a shipped file's graph that is no longer shipped is replaced): the automatic refresh.
CONFLICT_MODES = ("error", "skip", "keep")


# ----------------------------------------------------------------------------- small helpers

_OUTCOME_STATES = {
    "succeeded": "ExecutionState_Succeeded", "success": "ExecutionState_Succeeded",
    "ok": "ExecutionState_Succeeded",
    "failed": "ExecutionState_Failed", "failure": "ExecutionState_Failed",
    "timed_out": "ExecutionState_Failed", "timeout": "ExecutionState_Failed",
    "aborted": "ExecutionState_Failed", "error": "ExecutionState_Failed",
    "safety_stop": "ExecutionState_Failed",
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


def _now() -> Literal:
    return _dt_literal(datetime.now(timezone.utc))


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


def _text(t: Term | None) -> str | None:
    return None if t is None else str(t)


def _yaml_files(paths: Iterable[str | Path]) -> list[tuple[Path, bool]]:
    """(file, explicit) for every path; folders give their *.yaml / *.yml files, sorted."""
    out: list[tuple[Path, bool]] = []
    for p in paths:
        p = Path(p)
        try:
            is_dir = p.is_dir()
        except (OSError, ValueError) as exc:      # a name the OS refuses to look at (too long, NUL)
            raise SpecError(p, None, None, "a readable file", problem=f"cannot read: {exc}") from None
        if is_dir:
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

    ``vocabulary`` says which condition kinds specs may name (``executive.vocabulary``);
    ``preflight`` (optional) checks every batch of specs before it is written (``Preflight``)."""

    def __init__(self, backend: Backend, vocabulary: ConditionVocabulary, location: str | None = None,
                 preflight: Preflight | None = None) -> None:
        self.backend = backend
        self.vocabulary = vocabulary
        self.location = location
        self.preflight = preflight
        try:
            self._ensure_ontology()
        except BaseException:
            backend.close()
            raise

    # -- opening ---------------------------------------------------------------------------

    @classmethod
    def open(cls, location: str | Path | None, vocabulary: ConditionVocabulary,
             preflight: Preflight | None = None, *, lock_wait: float = NO_WAIT,
             if_locked: str = "read") -> "KnowledgeBase":
        """None: ``KNOWEXEC_KB`` or the user data folder; ``":memory:"``: in-memory Oxigraph;
        ``http(s)://...`` (any case): a remote SPARQL endpoint; another URL scheme, or a
        malformed URL, is a KnowledgeError; anything else is a folder for a persistent
        Oxigraph store (created if missing). While another process holds that folder's lock,
        wait up to ``lock_wait`` s, then read it as it is (``if_locked="read"``) or raise
        (``"error"``)."""
        text = str(default_location() if location is None else location)
        backend, shown = open_backend(text, lock_wait, if_locked)
        return cls(backend, vocabulary, shown, preflight)

    @property
    def read_only(self) -> bool:
        """True if another process held the store's lock when it was opened."""
        return bool(getattr(self.backend, "read_only", False))

    def close(self) -> None:
        self.backend.close()

    def __enter__(self) -> "KnowledgeBase":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _ensure_ontology(self) -> None:
        """Put the shipped ontology in its named graph if it is missing or changed."""
        if self.read_only:
            return
        text = ONTOLOGY_FILE.read_bytes() + fingerprint(self.vocabulary).encode("utf-8")
        digest = Literal(hashlib.sha256(text).hexdigest())
        stored = self.backend.query(Q.ONTOLOGY_HASH, union_default=False).rows
        if not stored or stored[0][0] != digest:
            g = ontology_graph(self.vocabulary)
            g.add((ONTOLOGY_GRAPH, KX.contentHash, digest))
            self.backend.replace_graphs({ONTOLOGY_GRAPH: g})

    # -- what the store holds ---------------------------------------------------------------

    def _graph(self, graph: URIRef) -> Graph:
        g = Graph()
        for _, s, p, o in self.backend.query(Q.GRAPH_TRIPLES, {"g": graph}, union_default=False).rows:
            g.add((s, p, o))
        return g

    def _lifecycle(self) -> Graph:
        return self._graph(LIFECYCLE_GRAPH)

    def _documents(self) -> dict[URIRef, Document]:
        out: dict[URIRef, Document] = {}
        for r in self.backend.query(Q.DOCUMENTS, union_default=False).dicts():
            out[r["g"]] = Document(_text(r["source"]), _text(r["hash"]), r["edited"] is not None)
        return out

    def _state(self) -> StoreState:
        owners: dict[URIRef, list[tuple[URIRef, str | None]]] = {}
        for r in self.backend.query(Q.SPEC_GRAPH, union_default=False).dicts():
            owners.setdefault(r["spec"], []).append((r["g"], _text(r["source"])))
        return StoreState(owners, self._documents(), self._lifecycle())

    def _catalog(self) -> list[Entry]:
        """Every task, object and standalone segment, one entry per graph defining it."""
        out: dict[tuple[URIRef, URIRef], Entry] = {}
        for r in self.backend.query(Q.CATALOG, union_default=False).dicts():
            iri, graph, kind, source = r["spec"], r["g"], str(r["kind"]), _text(r["source"])
            if kind == "segment":
                try:
                    sid = float(str(r["id"]))
                except ValueError:
                    sid = float("nan")
                name = f"{Path(source).name if source else graph}#{sid:g}"
            else:
                sid, name = None, str(r["name"]) if r["name"] is not None else name_of(iri)
            out.setdefault((iri, graph), Entry(iri, kind, name, graph, source, sid))
        return list(out.values())

    # -- loading ---------------------------------------------------------------------------

    def _parse(self, paths: Iterable[str | Path], allow_outside: bool = False) -> list[LoadedFile]:
        """Every file parsed and checked (all of their errors in one SpecError); folders give
        their YAML files, less those a task of the batch reads as its segment files.
        ``allow_outside``: files may reference files outside their folder."""
        loaded: list[tuple[LoadedFile, bool]] = []
        errors: list[SpecError] = []
        for f, explicit in _yaml_files(paths):
            try:
                loaded.append((load_file(f, self.vocabulary, allow_outside=allow_outside), explicit))
            except SpecError as exc:
                errors.append(exc)
        if errors:
            flat = [x for e in errors for x in (e, *e.others)]
            raise flat[0].with_others(flat[1:])
        referenced = {p for ld, _ in loaded for p in ld.files[1:]}
        unique: dict[Path, LoadedFile] = {}
        for ld, explicit in loaded:
            if explicit or ld.path not in referenced:
                unique.setdefault(ld.path, ld)
        return list(unique.values())

    def _plan(self, lds: list[LoadedFile], mode: str, state: StoreState | None = None) -> list[Write]:
        """Each file's graph, checked against the batch and the store, then the preflight."""
        if mode not in CONFLICT_MODES:
            raise ValueError(f"on_conflict must be one of {', '.join(CONFLICT_MODES)}, not {mode!r}")
        state = state or self._state()
        previous = {ld.path: previous_graphs(ld.path, state.documents) for ld in lds}
        replacing = set().union(*previous.values())
        claimed: dict[URIRef, Path] = {}
        writes = [self._plan_write(ld, previous[ld.path], replacing, claimed, state, mode) for ld in lds]
        self._preflight([spec for w in writes for spec in w.ld.specs])
        return writes

    def _plan_write(self, ld: LoadedFile, previous: set[URIRef], replacing: set[URIRef],
                    claimed: dict[URIRef, Path], state: StoreState, mode: str) -> Write:
        graph = source_graph_iri(ld.path)
        keep: list[Spec] = []
        kept: list[str] = []
        withheld: list[str] = []
        stale: list[URIRef] = []
        removed = state.removed if mode == "keep" else set()
        for spec in ld.specs:
            iri = spec_iri(spec, graph)
            owner = claimed.setdefault(iri, ld.path)
            if owner != ld.path:
                raise KnowledgeError(f"{spec_label(spec)} is defined by both {owner} and {ld.path}",
                                     hint="rename one of them, or load only one")
            if iri in removed:
                withheld.append(spec_label(spec))
                continue
            others = [(g, src) for g, src in state.owners.get(iri, []) if g not in previous]
            displaced = displaced_graphs(spec, ld.path, others, replacing, mode)
            if displaced is None:
                kept.append(spec_label(spec))
                continue
            stale += displaced
            keep.append(spec)
        ld = replace(ld, specs=keep)
        triples = specs_to_graph(keep, graph)
        self._document_triples(triples, graph, ld)
        stale = list(dict.fromkeys(stale))
        drop = tuple(dict.fromkeys([*sorted(previous - {graph}), *stale]))
        return Write(ld, graph, triples, drop, tuple(stale), bool(previous), tuple(kept), tuple(withheld))

    def _preflight(self, specs: list[Spec]) -> None:
        """Run the preflight hook on a batch: its errors raise (the first, the others attached)."""
        if self.preflight is None or not specs:
            return
        errors = list(self.preflight(specs, self._object_lookup(specs)))
        if errors:
            raise errors[0].with_others(errors[1:])

    def _object_lookup(self, specs: list[Spec]) -> ObjectLookup:
        batch = {s.object: s for s in specs if isinstance(s, ObjectSpec)}
        return lambda name: batch[name] if name in batch else self._find_object(name)

    @staticmethod
    def _document_triples(g: Graph, graph_iri: URIRef, ld: LoadedFile) -> None:
        g.add((graph_iri, RDF.type, KX.SpecDocument))
        g.add((graph_iri, KX.sourceFile, Literal(str(ld.path))))
        g.add((graph_iri, KX.contentHash, Literal(content_hash(ld))))
        g.add((graph_iri, KX.loadedAt, _now()))
        for f in ld.files[1:]:
            g.add((graph_iri, KX.readsFile, Literal(str(f))))

    def _commit(self, writes: list[Write], lifecycle: Graph | None = None,
                drop: Iterable[URIRef] = ()) -> None:
        """Write the planned graphs, drop what they replace and forget the removal of every
        spec written - one transaction on the embedded store. ``lifecycle``: the lifecycle
        graph to write as it is (after that), else it is written only if a removal is forgotten."""
        writes = [w for w in writes if w.ld.specs]
        graphs: dict[GraphName, Graph] = {w.graph: w.triples for w in writes}
        dropped = [g for g in dict.fromkeys([*drop, *(g for w in writes for g in w.drop)]) if g not in graphs]
        written = [spec_iri(s, w.graph) for w in writes for s in w.ld.specs]
        if lifecycle is not None:
            forget_removals(lifecycle, written)
            graphs[LIFECYCLE_GRAPH] = lifecycle
        elif written:
            current = self._lifecycle()
            if forget_removals(current, written):
                graphs[LIFECYCLE_GRAPH] = current
        if graphs or dropped:
            self.backend.replace_graphs(graphs, drop=dropped)

    def _reports(self, writes: list[Write], written: bool) -> list[LoadReport]:
        return [LoadReport(
            path=w.ld.path, graph=w.graph,
            tasks=tuple(s.task for s in w.ld.specs if isinstance(s, TaskSpec)),
            segments=tuple(s.id for s in w.ld.specs if isinstance(s, SegmentSpec)),
            objects=tuple(s.object for s in w.ld.specs if isinstance(s, ObjectSpec)),
            files=tuple(w.ld.files), model_files=tuple(dict.fromkeys(w.ld.model_files)),
            triples=len(w.triples), replaced=w.replaced, stale_dropped=w.stale, written=written,
            kept=w.kept,
        ) for w in writes if w.ld.specs or w.kept or not written]

    def validate(self, paths: Iterable[str | Path], *, allow_outside: bool = False) -> list[LoadReport]:
        """Check files as ``load`` would (SpecError / KnowledgeError), changing nothing."""
        return self._reports(self._plan(self._parse(paths, allow_outside), "error"), written=False)

    def load(self, paths: Iterable[str | Path], *, on_conflict: str = "error",
             allow_outside: bool = False) -> list[LoadReport]:
        """Validate ALL files first (a bad one raises SpecError and nothing changes), run the
        preflight on all their specs, then put each file's specs in its own named graph,
        replacing what that file loaded before (also under an old store's graph name). A
        task's referenced segment files are part of the task's graph. Folders load their
        YAML files. ``on_conflict``: see ``CONFLICT_MODES``; ``allow_outside``: files may
        reference segment and model files outside their folder."""
        writes = self._plan(self._parse(paths, allow_outside), on_conflict)
        self._commit(writes)
        return self._reports(writes, written=True)

    def unload(self, paths: Iterable[str | Path]) -> list[URIRef]:
        """Drop the graphs of the given source files (or graph IRIs); returns those dropped."""
        removals = self.remove(sources=paths)
        return list(dict.fromkeys(r.graph for r in removals))

    def is_empty(self) -> bool:
        """True if the store holds no task, segment or object."""
        return not self.backend.query(Q.ANY_SPEC, union_default=False).boolean

    # -- the shipped specs ------------------------------------------------------------------

    @staticmethod
    def _shipped_files() -> list[Path]:
        has_specs = any(rdf.SHIPPED_DIR.rglob("*.yaml")) or any(rdf.SHIPPED_DIR.rglob("*.yml"))
        return [rdf.SHIPPED_DIR] if has_specs else []

    def load_shipped(self) -> list[LoadReport]:
        """(Re)load every YAML file under ``knowledge/shipped/``, also the specs the user
        removed or edited, but none whose name a file of the user's defines."""
        lifecycle = self._lifecycle()
        lifecycle.remove((None, KX.removedAt, None))
        set_shipped_hash(lifecycle, shipped_tree_hash())
        writes = self._plan(self._parse(self._shipped_files()), "skip")
        self._commit(writes, lifecycle)
        return self._reports(writes, written=True)

    def ensure_shipped(self) -> ShippedSync:
        """Bring the shipped specs up to date: into a store that holds none, all of them; else
        the files whose content changed since the store took them, and new ones. Never a
        spec the user removed (``remove``), edited (``update``) or defines in a file of their
        own. Fast when nothing changed (one hash of the shipped folder); nothing on a store
        opened read-only."""
        if self.read_only or not self._shipped_files():
            return ShippedSync()
        tree = shipped_tree_hash()
        lifecycle = self._lifecycle()
        if lifecycle.value(SHIPPED_ROOT, KX.contentHash) == Literal(tree):
            return ShippedSync()
        state = self._state()
        first = lifecycle.value(SHIPPED_ROOT, KX.contentHash) is None and \
            not any(shipped_relative(g, d.source) for g, d in state.documents.items())
        status = [(ld, shipped_status(ld, state.documents)) for ld in self._parse(self._shipped_files())]
        writes = self._plan([ld for ld, st in status if st in ("new", "changed", "renamed")], "keep", state)
        orphans = [g for g, d in state.documents.items() if no_longer_shipped(g, d.source) and not d.edited]
        set_shipped_hash(lifecycle, tree)
        self._commit(writes, lifecycle, drop=orphans)
        loaded = {w.ld.path for w in writes if w.ld.specs}
        told = {ld.path for ld, st in status if st in ("new", "changed")}
        return ShippedSync(
            first=first,
            refreshed=tuple(shipped_path(p) for p in sorted(loaded & told)),
            kept=tuple(sorted([shipped_path(ld.path) for ld, st in status if st == "edited"]
                              + [shipped_path(w.ld.path) for w in writes if w.kept and w.ld.path in told])),
            dropped=tuple(str(shipped_relative(g, state.documents[g].source)) for g in orphans),
            reports=tuple(self._reports(writes, written=True)))

    # -- removing --------------------------------------------------------------------------

    def remove(self, names: Iterable[str] = (), *, sources: Iterable[str | Path] = (),
               dry_run: bool = False) -> list[Removal]:
        """Take specs out by name - ``NAME`` (a task or object), ``task:NAME``, ``object:NAME``,
        ``segment:ID`` or ``FILE#ID`` (a segment loaded on its own) - and everything the
        files (or graph IRIs) ``sources`` loaded. Only a spec's own triples go; a graph left
        with no spec is dropped whole. Unknown names raise before anything changes. A removed
        spec stays out of the automatic refresh of the shipped specs (``load`` brings it back).
        ``dry_run``: only say what would go."""
        catalog = self._catalog()
        chosen = [e for n in names for e in resolve_name(str(n), catalog)]
        chosen += [e for s in sources for e in self._resolve_source(s, catalog)]
        chosen = list(dict.fromkeys(chosen))
        removals, graphs, drop = self._removal_plan(chosen, catalog)
        if not dry_run and removals:
            lifecycle = self._lifecycle()
            stamp = _now()
            for e in chosen:
                if e.kind != "graph":
                    lifecycle.set((e.iri, KX.removedAt, stamp))
            graphs[LIFECYCLE_GRAPH] = lifecycle
            self.backend.replace_graphs(graphs, drop=drop)
        return removals

    def _resolve_source(self, source: str | Path, catalog: list[Entry]) -> list[Entry]:
        text = str(source)
        if "://" in text:
            wanted = {URIRef(text)}
        else:
            path = Path(text).expanduser().resolve()
            wanted = {g for g, d in self._documents().items() if d.source == str(path)}
            wanted |= {source_graph_iri(path), file_graph_iri(path)}
        wanted -= set(_RESERVED_GRAPHS)
        entries = [e for e in catalog if e.graph in wanted]
        bare = (wanted & self.backend.graph_names()) - {e.graph for e in entries}
        if not entries and not bare:
            raise KnowledgeError(f"nothing is loaded from {source}",
                                 hint="`knowexec kb list` shows the source file of every spec")
        return entries + [Entry(g, "graph", str(g), g, None) for g in sorted(bare)]

    def _removal_plan(self, chosen: list[Entry], catalog: list[Entry]
                      ) -> tuple[list[Removal], dict[GraphName, Graph], list[URIRef]]:
        """What goes: per graph, the chosen specs' triples, or the whole graph if no spec is left."""
        removals: list[Removal] = []
        graphs: dict[GraphName, Graph] = {}
        drop: list[URIRef] = []
        by_graph = lambda e: str(e.graph)  # noqa: E731
        for _, group in groupby(sorted(chosen, key=by_graph), key=by_graph):
            entries = list(group)
            graph = entries[0].graph
            content = self._graph(graph)
            whole = not [e for e in catalog if e.graph == graph and e not in entries]
            for e in entries:
                mine = [t for t in content if e.kind == "graph" or is_below(t[0], e.iri)]
                removals.append(Removal(e.kind, e.name, len(mine), graph, e.source, whole))
                for t in mine:
                    content.remove(t)
            if whole:
                drop.append(graph)
            else:
                graphs[graph] = content
        return removals, graphs, drop

    # -- SPARQL updates --------------------------------------------------------------------

    def update(self, sparql: str) -> UpdateReport:
        """Run a SPARQL update (edit specs in their file's graph to change the next run) with
        the safety of a load: afterwards every task, object and segment must still read back,
        nothing may be defined twice, and the specs of the graphs it changed must pass the
        preflight - else the store is put back as it was and the error says which spec broke
        and why. A graph of a loaded file that an update changed is marked edited
        (``kx:editedAt``): the automatic refresh of the shipped specs leaves it alone."""
        if not is_update(sparql):
            raise KnowledgeError("this is not a SPARQL update (INSERT, DELETE, DROP, ...)",
                                 hint="run queries (SELECT, ASK, CONSTRUCT, DESCRIBE) with `knowexec kb query`"
                                      " without --update")
        before = graph_sets(self.backend.dump_nquads())
        self.backend.update(sparql)
        after = graph_sets(self.backend.dump_nquads())
        changed = sorted((g for g in before.keys() | after.keys() if before.get(g) != after.get(g)),
                         key=lambda g: "" if g is None else str(g))
        if not changed:
            return UpdateReport((), 0, 0, 0)
        try:
            checked = self._check_after_update(changed)
        except (KnowledgeError, SpecError):
            self.backend.replace_graphs({g: rdflib_graph(before.get(g, ())) for g in changed})
            raise
        self._mark_edited([g for g in changed if g is not None])
        added = sum(len(after.get(g, set()) - before.get(g, set())) for g in changed)
        removed = sum(len(before.get(g, set()) - after.get(g, set())) for g in changed)
        return UpdateReport(tuple(changed), added, removed, checked)

    def _check_after_update(self, changed: list[GraphName]) -> int:
        catalog = self._catalog()
        named = [e for e in catalog if e.kind != "segment"]
        for _, group in groupby(sorted(named, key=lambda e: str(e.iri)), key=lambda e: e.iri):
            entries = list(group)
            if len(entries) > 1:
                raise undone_error(f"{entries[0].kind} {entries[0].name!r} would be defined in {len(entries)} graphs: "
                              + ", ".join(f"<{e.graph}>" for e in entries), "keep each spec in one graph")
        specs = [(e, self._read_back(e)) for e in catalog]
        everything = DEFAULT_GRAPH in changed
        self._preflight([spec for e, spec in specs if everything or e.graph in changed])
        return len(specs)

    def _read_back(self, e: Entry) -> Spec:
        reader = {"task": task_from_rdf, "object": object_from_rdf, "segment": segment_from_rdf}[e.kind]
        try:
            return reader(self._subtree(e.iri), e.iri)
        except KnowledgeError as exc:
            raise undone_error(f"{e.kind} {e.name!r} (graph <{e.graph}>) would no longer read back: {exc.message}",
                          exc.hint) from None

    def _mark_edited(self, graphs: list[URIRef]) -> None:
        documents = self._documents()
        ops = []
        for g in (g for g in graphs if g in documents):
            ops.append(f"DELETE WHERE {{ GRAPH <{g}> {{ <{g}> <{KX.editedAt}> ?t }} }}")
            ops.append(f"INSERT DATA {{ GRAPH <{g}> {{ <{g}> <{KX.editedAt}> {_now().n3()} }} }}")
        if ops:
            self.backend.update(" ;\n".join(ops))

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
        found = self._find_object(name)
        if found is None:
            raise self._unknown("object", name, [r["object"] for r in self.objects()])
        return found

    def _find_object(self, name: str) -> ObjectSpec | None:
        iri = object_iri(name)
        if not self.backend.query(Q.SPEC_GRAPH, {"spec": iri}, union_default=False).rows:
            return None
        return object_from_rdf(self._subtree(iri), iri)

    # -- SPARQL ----------------------------------------------------------------------------

    def query(self, sparql: str, bindings: Mapping[str, Any] | None = None) -> QueryResult:
        """Run a SPARQL query; ``bindings`` (name -> rdflib term or Python value) are bound
        as data, never pasted into the text."""
        return self.backend.query(sparql, bindings)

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

    def episode_of_run(self, run_dir: str | Path) -> str | None:
        """The IRI of the episode recorded for a run folder, if there is one."""
        rows = self.backend.query(Q.EPISODE_OF_RUN, {"run": Literal(str(run_dir))}, union_default=False).rows
        return str(rows[0][1]) if rows else None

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
