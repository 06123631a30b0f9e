"""SPARQL plumbing shared by the backends: query results, rdflib <-> pyoxigraph terms, and
binding parameters as data (a ``VALUES`` block built from serialised rdflib terms)."""
from __future__ import annotations

import csv
import io
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Mapping

import pyoxigraph as ox
from rdflib import XSD, BNode, Literal, URIRef
from rdflib.term import Node

from . import queries as Q
from .errors import KnowledgeError

Term = URIRef | Literal | BNode
_XSD_STRING = str(XSD.string)


# ----------------------------------------------------------------------------- results

@dataclass(slots=True)
class QueryResult:
    """Result of a query: SELECT rows (tuples of rdflib terms, None when unbound), the
    answer of an ASK in ``boolean``, or CONSTRUCT/DESCRIBE triples as rows (s, p, o)."""

    variables: tuple[str, ...]
    rows: list[tuple[Term | None, ...]]
    boolean: bool | None = None

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __bool__(self) -> bool:
        return bool(self.boolean) if self.boolean is not None else bool(self.rows)

    def dicts(self) -> list[dict[str, Term | None]]:
        """Rows as dicts keyed by variable name."""
        return [dict(zip(self.variables, r)) for r in self.rows]

    def column(self, name: str) -> list[Term | None]:
        i = self.variables.index(name)
        return [r[i] for r in self.rows]

    def to_table(self, max_width: int = 60) -> str:
        """A plain-text table (terms shown as in Turtle, long cells shortened)."""
        if self.boolean is not None:
            return "yes" if self.boolean else "no"
        cells = [[_cell(t, max_width) for t in r] for r in self.rows]
        widths = [max([len(v)] + [len(r[i]) for r in cells]) for i, v in enumerate(self.variables)]
        line = lambda vals: "  ".join(v.ljust(w) for v, w in zip(vals, widths)).rstrip()  # noqa: E731
        out = [line(self.variables), line(["-" * w for w in widths])] + [line(r) for r in cells]
        out.append(f"({len(self.rows)} row{'s' if len(self.rows) != 1 else ''})")
        return "\n".join(out)

    def to_json(self) -> str:
        """SPARQL 1.1 Query Results JSON."""
        if self.boolean is not None:
            return json.dumps({"head": {}, "boolean": self.boolean})
        bindings = [{v: _json_term(t) for v, t in zip(self.variables, r) if t is not None} for r in self.rows]
        return json.dumps({"head": {"vars": list(self.variables)}, "results": {"bindings": bindings}},
                          ensure_ascii=False, indent=1)

    def to_csv(self) -> str:
        """SPARQL 1.1 Query Results CSV (plain values)."""
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\r\n")
        if self.boolean is not None:
            w.writerow(["boolean"])
            w.writerow(["true" if self.boolean else "false"])
            return buf.getvalue()
        w.writerow(self.variables)
        for r in self.rows:
            w.writerow(["" if t is None else (f"_:{t}" if isinstance(t, BNode) else str(t)) for t in r])
        return buf.getvalue()


def _cell(t: Term | None, width: int) -> str:
    if t is None:
        return ""
    if isinstance(t, Literal) and (t.datatype is None or t.datatype in (XSD.double, XSD.integer)) \
            and not t.language:
        s = str(t)
    elif isinstance(t, URIRef):
        s = _qname(t)
    else:
        s = t.n3()
    return s if len(s) <= width else s[: width - 3] + "..."


def _qname(u: URIRef) -> str:
    s = str(u)
    for k, v in Q.PREFIXES.items():
        if s.startswith(v) and re.fullmatch(r"[A-Za-z_][\w\-]*", s[len(v):]):
            return f"{k}:{s[len(v):]}"
    return f"<{s}>"


def _json_term(t: Term) -> dict[str, str]:
    if isinstance(t, URIRef):
        return {"type": "uri", "value": str(t)}
    if isinstance(t, BNode):
        return {"type": "bnode", "value": str(t)}
    d = {"type": "literal", "value": str(t)}
    if t.language:
        d["xml:lang"] = t.language
    elif t.datatype is not None:
        d["datatype"] = str(t.datatype)
    return d


# ----------------------------------------------------------------------------- term conversion

def _from_ox(t: Any) -> Term | None:
    """pyoxigraph term -> rdflib term."""
    if t is None:
        return None
    cls = type(t)
    if cls is ox.NamedNode:
        return URIRef(t.value)
    if cls is ox.Literal:
        if t.language:
            return Literal(t.value, lang=t.language)
        dt = t.datatype.value
        if dt == _XSD_STRING:
            return Literal(t.value)
        return Literal(t.value, datatype=URIRef(dt))
    if cls is ox.BlankNode:
        return BNode(t.value)
    raise KnowledgeError(f"unsupported RDF term in a result: {t!r} (RDF-star triples are not supported)")


def _to_ox(t: Node) -> Any:
    """rdflib term -> pyoxigraph term."""
    if isinstance(t, URIRef):
        try:
            return ox.NamedNode(str(t))
        except ValueError as exc:
            raise KnowledgeError(f"not a valid IRI: {str(t)!r} ({exc})") from None
    if isinstance(t, Literal):
        if t.language:
            return ox.Literal(str(t), language=t.language)
        if t.datatype is not None:
            return ox.Literal(str(t), datatype=ox.NamedNode(str(t.datatype)))
        return ox.Literal(str(t))
    if isinstance(t, BNode):
        return ox.BlankNode(str(t))
    raise KnowledgeError(f"not an RDF term: {t!r}")


_VAR_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_BAD_IRI_CHARS = re.compile(r'[\x00-\x20<>"{}|^`\\]')


def as_term(value: Any) -> Term:
    """A binding value as an rdflib term: terms pass (IRIs checked), Paths become text,
    others Literal(value)."""
    if isinstance(value, URIRef):
        if _BAD_IRI_CHARS.search(str(value)):
            raise KnowledgeError(f"not a valid IRI for a query binding: {str(value)!r}")
        return value
    if isinstance(value, (Literal, BNode)):
        return value
    if isinstance(value, Path):
        return Literal(str(value))
    return Literal(value)




def _sparql_term(t: Term) -> str:
    """A term in SPARQL syntax, safe to place in a VALUES block."""
    if isinstance(t, URIRef):
        if _BAD_IRI_CHARS.search(str(t)):
            raise KnowledgeError(f"not a valid IRI for a query binding: {str(t)!r}")
        return f"<{t}>"
    if isinstance(t, Literal):
        return t.n3()
    raise KnowledgeError("blank nodes cannot be bound in a query (SPARQL VALUES does not allow them)")


def values_clause(bindings: Mapping[str, Term]) -> str:
    """``VALUES (?a ?b) { (<iri> "text") }`` from serialised rdflib terms."""
    names = list(bindings)
    for n in names:
        if not _VAR_RE.match(n):
            raise KnowledgeError(f"not a valid SPARQL variable name for a binding: {n!r}")
    vals = " ".join(_sparql_term(as_term(bindings[n])) for n in names)
    return f"VALUES ({' '.join('?' + n for n in names)}) {{ ({vals}) }}"


_IRI_AT = re.compile(r'<[^<>"{}|^`\\\x00-\x20]*>')
_WORD_AT = re.compile(r"[A-Za-z_][A-Za-z0-9_\-.:]*")


def _skip_string(q: str, i: int) -> int:
    quote = q[i]
    if q.startswith(quote * 3, i):
        end = i + 3
        while True:
            j = q.find(quote * 3, end)
            if j < 0:
                return len(q)
            if q[j - 1] != "\\":
                return j + 3
            end = j + 1
    j = i + 1
    while j < len(q):
        if q[j] == "\\":
            j += 2
            continue
        if q[j] == quote or q[j] == "\n":
            return j + 1
        j += 1
    return j


def inject_values(sparql: str, bindings: Mapping[str, Term]) -> str:
    """``sparql`` with a VALUES block binding ``bindings`` at the start of its WHERE group
    (or at the end of the query when it has no such group)."""
    clause = values_clause(bindings)
    q, i, depth, form, seen_where, template_seen = sparql, 0, 0, None, False, False
    while i < len(q):
        c = q[i]
        if c == "#":
            j = q.find("\n", i)
            i = len(q) if j < 0 else j + 1
            continue
        if c in "\"'":
            i = _skip_string(q, i)
            continue
        if c == "<":
            m = _IRI_AT.match(q, i)
            if m:
                i = m.end()
                continue
        if c in "?$":
            m = _WORD_AT.match(q, i + 1)
            i = m.end() if m else i + 1
            continue
        if c == "{":
            if depth == 0:
                if seen_where and not (form == "CONSTRUCT" and not template_seen):
                    return f"{q[:i + 1]} {clause} {q[i + 1:]}"
                if form in ("SELECT", "ASK", "DESCRIBE") and not seen_where:
                    return f"{q[:i + 1]} {clause} {q[i + 1:]}"
                if form == "CONSTRUCT":
                    template_seen = True
            depth += 1
        elif c == "}":
            depth -= 1
        elif c.isalpha() and depth == 0:
            m = _WORD_AT.match(q, i)
            word = m.group(0).upper()
            if word == "WHERE":
                seen_where = True
            elif word in ("SELECT", "ASK", "CONSTRUCT", "DESCRIBE") and form is None:
                form = word
            i = m.end()
            continue
        i += 1
    return f"{q}\n{clause}"


_PROLOGUE_RE = re.compile(r"\s*(?:PREFIX|BASE)\b", re.IGNORECASE)
_BLANK = re.compile(r"(?:\s+|#[^\n]*)*")
_DECLARATION = re.compile(r"(?:PREFIX\s+[A-Za-z0-9_.\-]*:\s*|BASE\s*)<[^<>]*>", re.IGNORECASE)
_KEYWORD = re.compile(r"[A-Za-z]+")
_UPDATE_FORMS = frozenset({"INSERT", "DELETE", "LOAD", "CLEAR", "CREATE", "DROP", "COPY", "MOVE", "ADD", "WITH"})


def sparql_form(sparql: str) -> str:
    """The first keyword after the prologue and comments, upper case (``SELECT``,
    ``INSERT``, ...; empty if there is none)."""
    i = _BLANK.match(sparql).end()
    while (m := _DECLARATION.match(sparql, i)) is not None:
        i = _BLANK.match(sparql, m.end()).end()
    m = _KEYWORD.match(sparql, i)
    return m.group(0).upper() if m else ""


def is_update(sparql: str) -> bool:
    """Is this a SPARQL update (INSERT, DELETE, DROP, ...) rather than a query?"""
    return sparql_form(sparql) in _UPDATE_FORMS


def _has_prologue(sparql: str) -> bool:
    """Does the query start with PREFIX/BASE (then it declares the prefixes it uses)?"""
    return _PROLOGUE_RE.match(sparql) is not None


def _nt_lines(triples: Iterable[tuple[Node, Node, Node]]) -> str:
    return "\n".join(f"{s.n3()} {p.n3()} {_sparql_term(o) if not isinstance(o, BNode) else o.n3()} ."
                     for s, p, o in triples)
