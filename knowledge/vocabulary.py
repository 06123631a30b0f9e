"""The open part of the spec language: the kinds of stop condition a spec may name.

The grammar of a condition is fixed here (one kind with its arguments, or ``all:`` /
``any:`` of a list); the *kinds* are not. Each kind is declared once, beside the code that
evaluates it (``knowexec.executive.conditions``): its name, its typed arguments and its
compile function. The knowledge base is generic over those declarations and derives from
them what it needs:

* the JSON schema a condition is validated against (``condition_schema``),
* its RDF class, by one rule: ``force_above`` -> ``kx:ForceAbove`` (``condition_class``),
* the ontology terms of every kind (``ontology_triples``).

So adding a kind, or an argument of a kind, is one declaration; nothing here changes.
Functions that need the kinds take a *vocabulary*: anything with a ``conditions``
mapping (the executive's ``Vocabulary``).
"""
from __future__ import annotations

import json
import re
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

from rdflib import RDF, RDFS, Literal, Namespace, URIRef

KX = Namespace("https://w3id.org/knowexec#")

#: The combinators of the condition grammar (not kinds: they are the grammar).
COMBINATORS: dict[str, URIRef] = {"all": KX.AllOf, "any": KX.AnyOf}

#: A kind's name: lower-case words joined by "_" (so its class name maps back to it).
KIND_NAME = re.compile(r"^[a-z]+(?:_[a-z]+)*$")


# ----------------------------------------------------------------------------- argument types

@dataclass(frozen=True)
class ArgType:
    """The type of a condition argument: a JSON-schema fragment and how messages call it."""

    schema: Mapping[str, Any]
    text: str                       # e.g. "a force (N)", "one of x, y, z or norm"

    def describe(self) -> dict[str, Any]:
        return {**self.schema, "description": self.text}


def number(text: str = "a number", *, minimum: float | None = None,
           above: float | None = None) -> ArgType:
    """A finite number (``minimum``: >=, ``above``: >)."""
    schema: dict[str, Any] = {"type": "number"}
    if minimum is not None:
        schema["minimum"] = minimum
    if above is not None:
        schema["exclusiveMinimum"] = above
    return ArgType(schema, text)


def choice(*values: str, text: str | None = None) -> ArgType:
    """One of the given words."""
    words = ", ".join(values[:-1]) + f" or {values[-1]}" if len(values) > 1 else values[0]
    return ArgType({"enum": list(values)}, text or f"one of {words}")


def name(text: str = "a name") -> ArgType:
    """A non-empty name (an object, a frame)."""
    return ArgType({"type": "string", "minLength": 1}, text)


@dataclass(frozen=True)
class Arg:
    """One argument of a condition kind. ``default`` is what the evaluator assumes when the
    spec leaves it out (specs keep what was written; defaults are applied when compiling)."""

    name: str
    type: ArgType
    required: bool = False
    default: Any = None
    doc: str = ""


@dataclass(frozen=True)
class ConditionKind:
    """A stop-condition kind, declared once: name, typed arguments, and the function that
    compiles it against a segment (opaque here: the executive calls it)."""

    name: str
    args: tuple[Arg, ...]
    doc: str
    compile: Callable[..., Any] = field(compare=False, repr=False)

    def __post_init__(self) -> None:
        if not KIND_NAME.match(self.name) or self.name in COMBINATORS:
            raise ValueError(f"condition kind name {self.name!r}: use lower-case words joined by '_' "
                             f"(not {', '.join(COMBINATORS)})")
        names = [a.name for a in self.args]
        if len(set(names)) != len(names):
            raise ValueError(f"condition kind {self.name}: an argument is declared twice: {names}")

    def arg(self, arg_name: str) -> Arg:
        for a in self.args:
            if a.name == arg_name:
                return a
        raise KeyError(arg_name)


class ConditionVocabulary(Protocol):
    """What the knowledge base needs of a vocabulary: the condition kinds by name."""

    @property
    def conditions(self) -> Mapping[str, ConditionKind]: ...


# ----------------------------------------------------------------------------- derived: schema

CONDITION_SCHEMA_ID = "https://w3id.org/knowexec/schemas/condition.json"


def _args_schema(kind: ConditionKind) -> dict[str, Any]:
    required = [a.name for a in kind.args if a.required]
    listed = ", ".join(a.name for a in kind.args) or "none"
    out: dict[str, Any] = {
        "description": f"the arguments of {kind.name} ({listed})",
        "type": "object" if required else ["object", "null"],
        "properties": {a.name: a.type.describe() for a in kind.args},
        "additionalProperties": False,
    }
    if required:
        out["required"] = required
    return out


def condition_schema(vocabulary: ConditionVocabulary) -> dict[str, Any]:
    """The JSON schema (draft 2020-12) of a condition in this vocabulary."""
    listing = {"description": "a non-empty list of conditions", "type": "array", "minItems": 1,
               "items": {"$ref": "#"}}
    properties: dict[str, Any] = {k.name: _args_schema(k) for k in vocabulary.conditions.values()}
    properties.update({c: listing for c in COMBINATORS})
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": CONDITION_SCHEMA_ID,
        "title": "condition",
        "description": "a condition: one key (its kind) with its arguments, or all:/any: of a non-empty "
                       "list of conditions",
        "type": "object", "minProperties": 1, "maxProperties": 1,
        "properties": properties,
        "additionalProperties": False,
    }


def fingerprint(vocabulary: ConditionVocabulary) -> str:
    """A stable text of the vocabulary's declarations (to cache what is derived from it)."""
    return json.dumps(condition_schema(vocabulary), sort_keys=True)


# ----------------------------------------------------------------------------- derived: RDF

def condition_class(kind: str) -> URIRef:
    """The RDF class of a condition kind: ``force_above`` -> ``kx:ForceAbove``
    (combinators: ``kx:AllOf``, ``kx:AnyOf``)."""
    if kind in COMBINATORS:
        return COMBINATORS[kind]
    return KX["".join(word.capitalize() for word in kind.split("_"))]


def condition_kind_of(cls: URIRef) -> str | None:
    """The condition kind of an RDF class (inverse of ``condition_class``), None if it is not one."""
    for kind, iri in COMBINATORS.items():
        if cls == iri:
            return kind
    text = str(cls)
    if not text.startswith(str(KX)):
        return None
    local = text[len(str(KX)):]
    if not re.fullmatch(r"(?:[A-Z][a-z]+)+", local) or local in _NOT_KINDS:
        return None
    return "_".join(w.lower() for w in re.findall(r"[A-Z][a-z]+", local))


#: kx: classes that look like condition classes but are not (the base class).
_NOT_KINDS = frozenset({"StopCondition"})


def ontology_triples(vocabulary: ConditionVocabulary) -> Iterator[tuple[URIRef, URIRef, Any]]:
    """The ontology terms of every condition kind: its class under ``kx:StopCondition``, the
    spec key (``kx:conditionKind``), what it means and the JSON schema of its arguments."""
    for kind in vocabulary.conditions.values():
        cls = condition_class(kind.name)
        yield cls, RDF.type, URIRef("http://www.w3.org/2002/07/owl#Class")
        yield cls, RDFS.subClassOf, KX.StopCondition
        yield cls, KX.conditionKind, Literal(kind.name)
        yield cls, RDFS.comment, Literal(kind.doc)
        yield cls, KX.argumentSchema, Literal(json.dumps(_args_schema(kind), sort_keys=True),
                                              datatype=RDF.JSON)
