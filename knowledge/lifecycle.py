"""The knowledge base's lifecycle, as plain data and small functions the store composes.

What loading, removing, updating and refreshing the shipped specs decide and report:
the reports (``LoadReport``, ``ShippedSync``, ``Removal``, ``UpdateReport``), the store's
state as the lifecycle sees it (``Document``: a loaded file's graph; ``Entry``: a spec in
the catalog; ``Write``: a graph about to be written), content hashes, which graphs a file
replaces or displaces, and how a user's name for a spec (``task:NAME``, ``FILE#ID``) is
resolved. The shipped root is read as ``rdf.SHIPPED_DIR`` each time (tests point it at a copy).
"""
from __future__ import annotations

import hashlib
import urllib.parse
from dataclasses import dataclass
from difflib import get_close_matches
from pathlib import Path, PurePosixPath
from typing import Iterable, Mapping

import pyoxigraph as ox
from rdflib import Graph, Literal, URIRef

from . import rdf
from .backends import DEFAULT_GRAPH, GraphName
from .errors import KnowledgeError
from .loader import LoadedFile
from .rdf import KB, KX, SHIPPED_GRAPHS, file_graph_iri, path_of_file_graph, source_graph_iri
from .spec import ObjectSpec, Spec, TaskSpec
from .sparql import Term, _from_ox

#: What the store remembers of its lifecycle: the hash of the shipped files it last took
#: (``SHIPPED_ROOT kx:contentHash``) and the specs the user removed (``<spec> kx:removedAt``).
LIFECYCLE_GRAPH = URIRef(f"{KB}graph/lifecycle")
SHIPPED_ROOT = URIRef(SHIPPED_GRAPHS)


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
    replaced: bool                   # the file's graph existed before (under this or an older name)
    stale_dropped: tuple[URIRef, ...] = ()   # graphs of moved/deleted files that defined the same names
    written: bool = True             # False for validate()
    kept: tuple[str, ...] = ()       # specs of the file left to the other file that defines them

    def __str__(self) -> str:
        parts = []
        if self.tasks:
            parts.append("task " + ", ".join(self.tasks))
        if self.segments:
            parts.append("segment " + ", ".join(str(s) for s in self.segments))
        if self.objects:
            parts.append("object " + ", ".join(self.objects))
        kept = f"left to the files that define them: {', '.join(self.kept)}" if self.kept else ""
        if self.written and not parts:
            return f"skipped {self.path}: {kept or 'nothing to load'}"
        verb = ("reloaded" if self.replaced else "loaded") if self.written else "valid"
        extra = f", {len(self.files) - 1} segment file(s)" if len(self.files) > 1 else ""
        kept = f"; {kept}" if kept else ""
        return (f"{verb} {self.path}: {'; '.join(parts) or 'nothing'} ({self.triples} triples,"
                f" {len(self.model_files)} model file(s){extra}){kept}")


@dataclass(frozen=True)
class ShippedSync:
    """What ``ensure_shipped`` did. Paths are relative to ``knowledge/shipped/``."""

    first: bool = False                      # the store held no shipped spec: it got them all
    refreshed: tuple[str, ...] = ()          # files reloaded because they changed or are new
    kept: tuple[str, ...] = ()               # changed files whose specs the user edited or defines
    dropped: tuple[str, ...] = ()            # graphs of files that are no longer shipped
    reports: tuple[LoadReport, ...] = ()

    def message(self) -> str | None:
        """One line for the user, or None when there is nothing to say."""
        if self.first:
            return None
        parts = []
        if self.refreshed:
            parts.append(f"refreshed {len(self.refreshed)} shipped spec file(s) that changed: "
                         + ", ".join(self.refreshed))
        if self.dropped:
            parts.append(f"dropped {len(self.dropped)} that are no longer shipped: " + ", ".join(self.dropped))
        if self.kept:
            parts.append(f"kept your version of {len(self.kept)} changed shipped file(s): " + ", ".join(self.kept)
                         + " (`knowexec kb load --shipped` takes the shipped ones)")
        return "knowexec: " + "; ".join(parts) if parts else None


@dataclass(frozen=True)
class Removal:
    """One spec ``remove`` takes out (or would, on a dry run)."""

    kind: str                        # task | object | segment | graph (a graph holding no spec)
    name: str                        # a segment's is FILE#ID
    triples: int
    graph: URIRef
    source: str | None
    graph_dropped: bool              # nothing else was left in its graph, so it went whole


@dataclass(frozen=True)
class UpdateReport:
    """What a checked SPARQL update changed."""

    graphs: tuple[GraphName, ...]
    added: int
    removed: int
    checked: int                     # specs read back afterwards

    def __str__(self) -> str:
        if not self.graphs:
            return "the update changed nothing"
        names = ", ".join("the default graph" if g is None else f"<{g}>" for g in self.graphs)
        return (f"updated {len(self.graphs)} graph(s) ({self.added} triple(s) added, {self.removed} removed):"
                f" {names}; all {self.checked} spec(s) read back")


def content_hash(ld: LoadedFile) -> str:
    """sha256 of every file a load read (the spec file, its segment files, its model files)."""
    h = hashlib.sha256()
    for f in ld.files + ld.model_files:
        try:
            h.update(Path(f).read_bytes())
        except OSError:
            pass
    return h.hexdigest()


def shipped_tree_hash(root: Path | None = None) -> str:
    """One sha256 over every file below the shipped root (names and contents): if it is the
    one the store took last, no shipped file changed."""
    root = rdf.SHIPPED_DIR if root is None else root
    h = hashlib.sha256()
    files = sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts)
    for f in files:
        h.update(f.relative_to(root).as_posix().encode("utf-8") + b"\0")
        h.update(hashlib.sha256(f.read_bytes()).digest())
    return h.hexdigest()


def shipped_relative(graph: URIRef, source: str | None) -> PurePosixPath | None:
    """The path below ``knowledge/shipped/`` of a graph loaded from a shipped file - of this
    installation, or of another clone (an old store's file URI) - else None."""
    if str(graph).startswith(SHIPPED_GRAPHS):
        return PurePosixPath(urllib.parse.unquote(str(graph)[len(SHIPPED_GRAPHS):]))
    parts = Path(source).parts if source else ()
    for i in range(len(parts) - 2, 0, -1):
        if parts[i - 1:i + 1] == ("knowledge", "shipped"):
            return PurePosixPath(*parts[i + 1:])
    return None


def shipped_path(path: Path) -> str:
    return path.relative_to(rdf.SHIPPED_DIR.resolve()).as_posix()


def is_shipped(path: Path) -> bool:
    return path.is_relative_to(rdf.SHIPPED_DIR.resolve())


def spec_label(spec: Spec) -> str:
    if isinstance(spec, TaskSpec):
        return f"task {spec.task!r}"
    if isinstance(spec, ObjectSpec):
        return f"object {spec.object!r}"
    return f"segment {spec.id:g}"


def is_below(subject: Term, iri: URIRef) -> bool:
    s = str(subject)
    return s == str(iri) or s.startswith(f"{iri}/")


def graph_sets(nquads: str) -> dict[GraphName, set[ox.Triple]]:
    """The store's triples per graph (DEFAULT_GRAPH for the default graph)."""
    out: dict[GraphName, set[ox.Triple]] = {}
    for q in ox.parse(nquads.encode("utf-8"), format=ox.RdfFormat.N_QUADS):
        key = URIRef(q.graph_name.value) if isinstance(q.graph_name, ox.NamedNode) else DEFAULT_GRAPH
        out.setdefault(key, set()).add(q.triple)
    return out


def rdflib_graph(triples: Iterable[ox.Triple]) -> Graph:
    g = Graph()
    for t in triples:
        g.add((_from_ox(t.subject), _from_ox(t.predicate), _from_ox(t.object)))
    return g


@dataclass(frozen=True)
class Document:
    """A loaded spec file's graph, as the store describes it."""

    source: str | None
    hash: str | None
    edited: bool


@dataclass(frozen=True)
class Entry:
    """A top-level spec in the store: a task, an object or a segment loaded on its own."""

    iri: URIRef
    kind: str
    name: str
    graph: URIRef
    source: str | None
    segment_id: float | None = None


@dataclass
class Write:
    """One file's graph, ready to write (``ld.specs`` empty: nothing of it is written)."""

    ld: LoadedFile
    graph: URIRef
    triples: Graph
    drop: tuple[URIRef, ...]         # the graphs it replaces: its own (older names), stale ones
    stale: tuple[URIRef, ...]
    replaced: bool
    kept: tuple[str, ...]            # specs left to the file that defines them
    withheld: tuple[str, ...]        # specs the user removed (an automatic refresh skips them)


@dataclass
class StoreState:
    """What a load plans against: who defines each task and object, the loaded files, the
    lifecycle graph (removed specs)."""

    owners: dict[URIRef, list[tuple[URIRef, str | None]]]
    documents: dict[URIRef, Document]
    lifecycle: Graph

    @property
    def removed(self) -> set[URIRef]:
        return {s for s in self.lifecycle.subjects(KX.removedAt, None) if isinstance(s, URIRef)}


def previous_graphs(path: Path, documents: Mapping[URIRef, Document]) -> set[URIRef]:
    """The graphs holding what ``path`` loaded before: its graph under today's name or an
    old store's file URI, any graph whose source is it, and for a shipped file the graphs of
    the same shipped file of another installation."""
    names = {source_graph_iri(path), file_graph_iri(path)}
    found = {g for g, d in documents.items() if g in names or d.source == str(path)}
    if is_shipped(path):
        rel = PurePosixPath(shipped_path(path))
        found |= {g for g, d in documents.items() if shipped_relative(g, d.source) == rel}
    return found


def no_longer_shipped(graph: URIRef, source: str | None) -> bool:
    rel = shipped_relative(graph, source)
    return rel is not None and not (rdf.SHIPPED_DIR / rel).is_file()


def is_stale(graph: URIRef, source: str | None) -> bool:
    """Was the graph loaded from a file that no longer exists?"""
    file = Path(source) if source else path_of_file_graph(graph)
    return file is not None and not file.exists()


def displaced_graphs(spec: Spec, path: Path, others: list[tuple[URIRef, str | None]], replacing: set[URIRef],
               mode: str) -> list[URIRef] | None:
    """The graphs (other than its file's) defining ``spec`` that loading it replaces, or None
    if it is left to them; a KnowledgeError if ``mode`` makes that conflict an error.
    ``replacing``: graphs the batch rewrites anyway."""
    actions = ["replace" if g in replacing else conflict_action(g, src, mode) for g, src in others]
    if "error" in actions:
        g, src = others[actions.index("error")]
        raise KnowledgeError(
            f"{spec_label(spec)} in {path} is already defined by {src or g} in the knowledge base",
            hint=f"rename it, or take the other one out first: `knowexec kb remove {removal_name(spec)}`")
    if "keep" in actions:
        return None
    return [g for (g, _), a in zip(others, actions) if a == "replace" and g not in replacing]


def conflict_action(graph: URIRef, source: str | None, mode: str) -> str:
    """``replace`` the other graph's spec, ``keep`` it (skip ours) or ``error``."""
    if mode == "keep":
        return "replace" if no_longer_shipped(graph, source) else "keep"
    if is_stale(graph, source):
        return "replace"
    return "keep" if mode == "skip" else "error"


def removal_name(spec: Spec) -> str:
    """How ``kb remove`` names a task or an object."""
    return spec.task if isinstance(spec, TaskSpec) else spec.object if isinstance(spec, ObjectSpec) \
        else f"segment:{spec.id:g}"


def forget_removals(lifecycle: Graph, specs: Iterable[URIRef]) -> bool:
    """Forget that the user removed ``specs`` (they are written again); True if any was."""
    found = [s for s in specs if (s, KX.removedAt, None) in lifecycle]
    for s in found:
        lifecycle.remove((s, KX.removedAt, None))
    return bool(found)


def set_shipped_hash(lifecycle: Graph, tree_hash: str) -> None:
    lifecycle.set((SHIPPED_ROOT, KX.contentHash, Literal(tree_hash)))


def shipped_status(ld: LoadedFile, documents: Mapping[URIRef, Document]) -> str:
    """A shipped file against the store: ``new``, ``changed``, ``edited`` (changed, but a
    SPARQL update edited the store's copy: the user's now), ``renamed`` (the same content
    under an old graph name) or ``same``."""
    previous = previous_graphs(ld.path, documents)
    if not previous:
        return "new"
    if any(documents[g].hash != content_hash(ld) for g in previous):
        return "edited" if any(documents[g].edited for g in previous) else "changed"
    return "same" if previous == {source_graph_iri(ld.path)} else "renamed"


def undone_error(problem: str, hint: str | None) -> KnowledgeError:
    return KnowledgeError(f"the update was undone (the knowledge base is as it was): {problem}",
                          hint=hint or "change the update so that every spec stays complete")


NAME_KINDS = ("task", "object", "segment")


def resolve_name(text: str, catalog: list[Entry]) -> list[Entry]:
    """The catalog entries ``text`` names (see ``KnowledgeBase.remove``); KnowledgeError if
    none, or if it could mean specs of two kinds or segments of two files."""
    kind, sep, rest = text.partition(":")
    wanted, name = (kind, rest) if sep and kind in NAME_KINDS and rest else (None, text)
    found = [e for e in catalog if e.kind in ("task", "object") and wanted in (None, e.kind) and e.name == name]
    if not found and wanted in (None, "segment"):
        found = [e for e in catalog if e.kind == "segment" and segment_matches(e, name)]
    if not found:
        raise unknown_name(text, catalog)
    kinds = sorted({e.kind for e in found})
    if len(kinds) > 1:
        raise KnowledgeError(f"{text!r} names both a {kinds[0]} and a {kinds[1]}",
                             hint=f"write {kinds[0]}:{name} or {kinds[1]}:{name}")
    if kinds == ["segment"] and len({e.graph for e in found}) > 1:
        raise KnowledgeError(f"segment {name!r} is in more than one file: " + ", ".join(e.name for e in found),
                             hint=f"name one of them as FILE#ID, e.g. {found[0].name}")
    return found


def segment_matches(e: Entry, text: str) -> bool:
    """Does ``ID`` or ``FILE#ID`` (FILE: the file's name, its path, or the graph IRI) name ``e``?"""
    file, sep, ident = text.rpartition("#")
    try:
        same_id = e.segment_id == float(ident)
    except ValueError:
        return False
    if not same_id or not sep:
        return same_id
    if file == str(e.graph):
        return True
    return e.source is not None and (file == Path(e.source).name
                                     or str(Path(file).expanduser().resolve()) == e.source)


def unknown_name(text: str, catalog: list[Entry]) -> KnowledgeError:
    known = sorted({e.name for e in catalog})
    close = get_close_matches(text, known, n=1)
    listed = ", ".join(known[:30]) + (", ..." if len(known) > 30 else "") if known else "nothing"
    return KnowledgeError(
        f"nothing named {text!r} in the knowledge base" + (f" - did you mean {close[0]!r}?" if close else "")
        + f"; it holds: {listed}",
        hint="`knowexec kb list` shows the tasks, objects and segments; nothing was removed")
