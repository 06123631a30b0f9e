"""Store backends behind one small graph-level interface (``Backend``): the embedded
Oxigraph store, an rdflib Dataset in memory, and a remote SPARQL 1.1 endpoint.

Prefixes: a query that does not start with ``PREFIX``/``BASE`` may use the standard
prefixes (kx, SOMA, soma, dul, rdf, rdfs, owl, xsd) without declaring them.
Default graph: for ``query(..., union_default=True)`` the embedded and rdflib stores read
the union of all graphs as the default graph; a remote endpoint does what it is configured
to do (``oxigraph serve --union-default-graph`` gives the same behaviour). knowexec's own
queries name their graphs (``GRAPH ?g``) and do not depend on it.
"""
from __future__ import annotations

import json
import random
import socket
import time
import urllib.error
import urllib.parse
import urllib.request
from pathlib import Path
from typing import Any, Mapping, Protocol, Sequence

import pyoxigraph as ox
from rdflib import BNode, Dataset, Graph, Literal, URIRef

from . import queries as Q
from .errors import KnowledgeError
from .sparql import (
    _VAR_RE, _XSD_STRING, QueryResult, Term, _from_ox, _has_prologue, _nt_lines, _to_ox, as_term,
    inject_values,
)

SERVE_HINT = ("start an endpoint with `oxigraph serve --location DIR --bind 127.0.0.1:7878`"
              " (pip install oxigraph), or choose another store with --kb / KNOWEXEC_KB")


#: A graph's name in ``replace_graphs``: a named graph's IRI, or DEFAULT_GRAPH.
GraphName = URIRef | None
DEFAULT_GRAPH: GraphName = None


class Backend(Protocol):
    """Graph-level operations every store offers."""

    def query(self, sparql: str, bindings: Mapping[str, Any] | None = None, *,
              union_default: bool = True) -> QueryResult: ...

    def update(self, sparql: str) -> None: ...

    def replace_graphs(self, graphs: Mapping[GraphName, Graph], drop: Sequence[GraphName] = ()) -> None:
        """Replace each named graph by the given triples, and drop ``drop`` (atomic where
        the backend allows it: all at once embedded, per graph remote). The key
        ``DEFAULT_GRAPH`` (None) stands for the default graph."""

    def graph_names(self) -> set[URIRef]: ...

    def dump_nquads(self) -> str: ...

    def close(self) -> None: ...


#: How long an embedded store waits for another process's lock by default (s): not at all.
NO_WAIT = 0.0
_IN_USE_HINT = ("wait for the other knowexec or `oxigraph serve` to finish, or serve the folder"
                " with `oxigraph serve --location DIR` and use --kb http://127.0.0.1:7878")


def _is_lock_error(exc: OSError) -> bool:
    return "lock" in str(exc).lower()


def _open_writable(path: Path, lock_wait: float) -> ox.Store | None:
    """The store at ``path`` for writing, waiting up to ``lock_wait`` s (backing off) while
    another process holds its lock; None if it still does."""
    deadline = time.monotonic() + lock_wait
    delay = 0.02
    while True:
        try:
            return ox.Store(str(path))
        except OSError as exc:
            if not _is_lock_error(exc):
                raise
        left = deadline - time.monotonic()
        if left <= 0:
            return None
        time.sleep(min(left, delay * random.uniform(0.5, 1.5)))
        delay = min(delay * 2, 0.5)


class OxigraphBackend:
    """The embedded store: pyoxigraph, persistent at ``path`` or in memory when None.

    Another process (a running knowexec, ``oxigraph serve``) may hold a persistent store's
    lock: opening waits up to ``lock_wait`` s for it, then reads the store as it is
    (``if_locked="read"``: writing raises a clear error) or raises (``if_locked="error"``)."""

    def __init__(self, path: Path | None = None, *, lock_wait: float = NO_WAIT, if_locked: str = "read") -> None:
        self.path = Path(path) if path is not None else None
        self.read_only = False
        try:
            self._store = ox.Store() if self.path is None else self._open(lock_wait, if_locked)
        except OSError as exc:
            raise KnowledgeError(
                f"cannot open the knowledge base at {self.path}: {exc}",
                hint="if another knowexec or `oxigraph serve` uses this folder, close it or"
                     " point --kb at that server's URL (e.g. http://127.0.0.1:7878)") from None
        self._vars: dict[str, ox.Variable] = {}
        self._prefixes = dict(Q.USER_PREFIXES)

    def _open(self, lock_wait: float, if_locked: str) -> ox.Store:
        assert self.path is not None
        if self.path.exists() and not self.path.is_dir():
            raise KnowledgeError(f"the knowledge base location {self.path} is a file, not a folder",
                                 hint="give a folder (it is created if missing) or remove the file")
        self.path.mkdir(parents=True, exist_ok=True)
        store = _open_writable(self.path, lock_wait)
        if store is not None:
            return store
        if if_locked != "read":
            raise KnowledgeError(
                f"the knowledge base at {self.path} stayed in use by another process for {lock_wait:g} s",
                hint=_IN_USE_HINT)
        self.read_only = True
        return ox.Store.read_only(str(self.path))

    def _var(self, name: str) -> ox.Variable:
        try:
            return self._vars[name]
        except KeyError:
            if not _VAR_RE.match(name):
                raise KnowledgeError(f"not a valid SPARQL variable name for a binding: {name!r}") from None
            v = self._vars[name] = ox.Variable(name)
            return v

    def query(self, sparql: str, bindings: Mapping[str, Any] | None = None, *,
              union_default: bool = True) -> QueryResult:
        store = self._live()
        prefixes = None if _has_prologue(sparql) else self._prefixes
        try:
            if bindings:
                var = self._var
                subs = {var(k): _to_ox(as_term(v)) for k, v in bindings.items()}
                try:
                    res = store.query(sparql, use_default_graph_as_union=union_default,
                                      substitutions=subs, prefixes=prefixes)
                except RuntimeError as exc:
                    if "projection" not in str(exc):
                        raise
                    # a bound variable is not projected: bind it with VALUES instead
                    res = store.query(inject_values(sparql, {k: as_term(v) for k, v in bindings.items()}),
                                      use_default_graph_as_union=union_default, prefixes=prefixes)
            else:
                res = store.query(sparql, use_default_graph_as_union=union_default, prefixes=prefixes)
        except SyntaxError as exc:
            raise KnowledgeError(f"SPARQL syntax error: {exc}") from None
        except (OSError, RuntimeError) as exc:
            raise KnowledgeError(f"query failed: {exc}") from None
        if type(res) is ox.QuerySolutions:
            variables = tuple(v.value for v in res.variables)
            idx = range(len(variables))
            rows = [tuple([_from_ox(sol[i]) for i in idx]) for sol in res]
            return QueryResult(variables, rows)
        if isinstance(res, ox.QueryBoolean):
            return QueryResult((), [], bool(res))
        return QueryResult(("subject", "predicate", "object"),
                           [(_from_ox(t.subject), _from_ox(t.predicate), _from_ox(t.object)) for t in res])

    def update(self, sparql: str) -> None:
        if self.read_only:
            raise KnowledgeError(
                f"the knowledge base at {self.path} is in use by another process, so this one may only"
                " read it (loading, editing and recording runs need it to itself)", hint=_IN_USE_HINT)
        prefixes = None if _has_prologue(sparql) else self._prefixes
        try:
            self._live().update(sparql, prefixes=prefixes)
        except SyntaxError as exc:
            raise KnowledgeError(f"SPARQL update syntax error: {exc}") from None
        except (OSError, RuntimeError) as exc:
            raise KnowledgeError(f"update failed: {exc}") from None

    def replace_graphs(self, graphs: Mapping[GraphName, Graph], drop: Sequence[GraphName] = ()) -> None:
        # one SPARQL update = one transaction: every graph is replaced, or nothing changes
        ops = ["DROP SILENT DEFAULT" if g is None else f"DROP SILENT GRAPH <{g}>" for g in [*drop, *graphs]]
        for g, triples in graphs.items():
            if len(triples):
                body = _nt_lines(triples)
                inner = body if g is None else f"GRAPH <{g}> {{\n{body}\n}}"
                ops.append(f"INSERT DATA {{\n{inner}\n}}")
        if ops:
            self.update(" ;\n".join(ops))

    def graph_names(self) -> set[URIRef]:
        return {URIRef(g.value) for g in self._live().named_graphs() if isinstance(g, ox.NamedNode)
                and next(iter(self._live().quads_for_pattern(None, None, None, g)), None) is not None}

    def dump_nquads(self) -> str:
        return self._live().dump(format=ox.RdfFormat.N_QUADS).decode("utf-8")

    def _live(self) -> ox.Store:
        if self._store is None:
            raise KnowledgeError("the knowledge base is closed")
        return self._store

    def close(self) -> None:
        if getattr(self, "_store", None) is not None:
            if not self.read_only:
                try:
                    self._store.flush()
                except (OSError, RuntimeError):
                    pass
            self._store = None  # the store (and its lock) is released when dropped


class _Dataset(Dataset):
    """rdflib 7.6's Dataset cannot ``INSERT DATA``/``DELETE DATA`` into its default graph
    (``ds += triples`` expects quads); accept plain triples there."""

    def __iadd__(self, other):  # type: ignore[override]
        items = list(other)
        for t in items:
            self.add(t)            # a triple goes to the default graph, a quad to its graph
        return self

    def __isub__(self, other):  # type: ignore[override]
        for t in list(other):
            self.remove(t if len(t) == 4 else (*t, self.default_graph))
        return self


class RdflibMemoryBackend:
    """An rdflib Dataset in memory (tests, and the benchmark against Oxigraph)."""

    def __init__(self) -> None:
        self._ds = _Dataset(default_union=True)

    def query(self, sparql: str, bindings: Mapping[str, Any] | None = None, *,
              union_default: bool = True) -> QueryResult:
        self._ds.default_union = union_default
        init = {k: as_term(v) for k, v in (bindings or {}).items()}
        for k in init:
            if not _VAR_RE.match(k):
                raise KnowledgeError(f"not a valid SPARQL variable name for a binding: {k!r}")
        if not _has_prologue(sparql):
            sparql = Q.PROLOGUE + sparql
        try:
            res = self._ds.query(sparql, initBindings=init)
        except Exception as exc:  # rdflib raises pyparsing errors and others
            raise KnowledgeError(f"query failed: {exc}") from None
        finally:
            self._ds.default_union = True
        if res.type == "ASK":
            return QueryResult((), [], bool(res.askAnswer))
        if res.type in ("CONSTRUCT", "DESCRIBE"):
            return QueryResult(("subject", "predicate", "object"), [tuple(t) for t in res.graph])
        variables = tuple(str(v) for v in res.vars)
        return QueryResult(variables, [tuple(r) for r in res])

    def update(self, sparql: str) -> None:
        if not _has_prologue(sparql):
            sparql = Q.PROLOGUE + sparql
        try:
            self._ds.update(sparql)
        except Exception as exc:
            raise KnowledgeError(f"update failed: {exc}") from None

    def replace_graphs(self, graphs: Mapping[GraphName, Graph], drop: Sequence[GraphName] = ()) -> None:
        for g in [*drop, *graphs]:
            if g is None:
                self._ds.default_graph.remove((None, None, None))
            else:
                self._ds.remove_graph(g)
        for g, triples in graphs.items():
            ctx = self._ds.default_graph if g is None else self._ds.graph(g)
            for t in triples:
                ctx.add(t)

    def graph_names(self) -> set[URIRef]:
        return {c.identifier for c in self._ds.graphs()
                if isinstance(c.identifier, URIRef) and len(c) and not str(c.identifier).startswith("urn:x-rdflib:")}

    def dump_nquads(self) -> str:
        lines = []
        for s, p, o, g in self._ds.quads((None, None, None, None)):
            gid = g.identifier if isinstance(g, Graph) else g
            tail = "" if gid is None or str(gid).startswith("urn:x-rdflib:") else f" {gid.n3()}"
            lines.append(f"{s.n3()} {p.n3()} {o.n3()}{tail} .")
        return "\n".join(lines) + ("\n" if lines else "")

    def close(self) -> None:
        pass


class SparqlEndpointBackend:
    """A remote SPARQL 1.1 endpoint: ``<url>/query``, ``<url>/update`` and the Graph Store
    Protocol at ``<url>/store`` (the layout of ``oxigraph serve``). urllib only."""

    def __init__(self, url: str, timeout: float = 10.0) -> None:
        self.url = url.rstrip("/")
        self.timeout = timeout

    def _request(self, method: str, path: str, body: bytes | None, headers: dict[str, str]) -> tuple[str, bytes]:
        req = urllib.request.Request(self.url + path, data=body, method=method, headers=headers)
        try:
            with urllib.request.urlopen(req, timeout=self.timeout) as resp:
                return resp.headers.get("Content-Type", ""), resp.read()
        except urllib.error.HTTPError as exc:
            detail = exc.read().decode("utf-8", "replace").strip()[:500]
            if exc.code == 404 and method == "DELETE":
                return "", b""
            if exc.code == 400:
                raise KnowledgeError(f"the SPARQL endpoint at {self.url} rejected the request: {detail}") from None
            raise KnowledgeError(f"the SPARQL endpoint at {self.url} answered {exc.code} {exc.reason}"
                                 f" to {method} {path.split('?')[0]}: {detail}") from None
        except (urllib.error.URLError, ConnectionError, socket.timeout, TimeoutError) as exc:
            reason = getattr(exc, "reason", exc)
            raise KnowledgeError(f"cannot reach the SPARQL endpoint at {self.url}: {reason}",
                                 hint=SERVE_HINT) from None

    def query(self, sparql: str, bindings: Mapping[str, Any] | None = None, *,
              union_default: bool = True) -> QueryResult:
        if bindings:
            sparql = inject_values(sparql, {k: as_term(v) for k, v in bindings.items()})
        if not _has_prologue(sparql):
            sparql = Q.USER_PROLOGUE + sparql
        ctype, body = self._request("POST", "/query", sparql.encode("utf-8"), {
            "Content-Type": "application/sparql-query; charset=utf-8",
            "Accept": "application/sparql-results+json, application/n-triples;q=0.9"})
        if "json" in ctype:
            data = json.loads(body.decode("utf-8"))
            if "boolean" in data:
                return QueryResult((), [], bool(data["boolean"]))
            variables = tuple(data["head"].get("vars", []))
            rows = [tuple(_from_json(b.get(v)) for v in variables) for b in data["results"]["bindings"]]
            return QueryResult(variables, rows)
        g = Graph().parse(data=body.decode("utf-8"), format="nt")
        return QueryResult(("subject", "predicate", "object"), [tuple(t) for t in g])

    def update(self, sparql: str) -> None:
        if not _has_prologue(sparql):
            sparql = Q.USER_PROLOGUE + sparql
        self._request("POST", "/update", sparql.encode("utf-8"),
                      {"Content-Type": "application/sparql-update; charset=utf-8"})

    def _store_path(self, g: GraphName) -> str:
        return "/store?default" if g is None else "/store?graph=" + urllib.parse.quote(str(g), safe="")

    def replace_graphs(self, graphs: Mapping[GraphName, Graph], drop: Sequence[GraphName] = ()) -> None:
        for g in drop:
            self._request("DELETE", self._store_path(g), None, {})
        for g, triples in graphs.items():
            if not len(triples):
                self._request("DELETE", self._store_path(g), None, {})
                continue
            body = (_nt_lines(triples) + "\n").encode("utf-8")   # PUT replaces the graph atomically
            self._request("PUT", self._store_path(g), body, {"Content-Type": "application/n-triples"})

    def graph_names(self) -> set[URIRef]:
        return {r[0] for r in self.query(Q.NAMED_GRAPHS).rows if isinstance(r[0], URIRef)}

    def dump_nquads(self) -> str:
        _, body = self._request("GET", "/store", None, {"Accept": "application/n-quads"})
        return body.decode("utf-8")

    def close(self) -> None:
        pass


def _from_json(b: dict[str, str] | None) -> Term | None:
    if b is None:
        return None
    t = b.get("type")
    if t == "uri":
        return URIRef(b["value"])
    if t in ("literal", "typed-literal"):
        if "xml:lang" in b:
            return Literal(b["value"], lang=b["xml:lang"])
        dt = b.get("datatype")
        return Literal(b["value"], datatype=URIRef(dt)) if dt and dt != _XSD_STRING else Literal(b["value"])
    if t == "bnode":
        return BNode(b["value"])
    raise KnowledgeError(f"unsupported term in the endpoint's answer: {b}")
