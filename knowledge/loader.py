"""YAML spec files -> typed specs (``knowledge.spec``), with validation that points at lines.

What a file is (one YAML document, or several separated by ``---``, each one spec):

* a **task** if the document has the key ``task:``;
* otherwise an **object** if it has both ``object:`` and ``kind:``;
* otherwise a **segment** if it has ``id:`` (a segment's ``object:`` is its object of
  interest, and segments have no ``kind:``);
* anything else is an error.

Each document is checked against the JSON schema of its kind (``knowledge/schemas``,
draft 2020-12) and then by the checks a schema cannot express (rigid transforms, model
files that exist and parse, sequence ids, increasing phase bounds, static >= Coulomb
friction). Every problem becomes a ``SpecError`` naming the file, the line and the field;
a bad file yields nothing.

YAML details: numbers like ``1e-3`` are read as floats (PyYAML alone reads them as
strings); ``<<`` merge keys and duplicate keys are errors.
"""
from __future__ import annotations

import difflib
import json
import os
import re
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Iterator

import jsonschema
import numpy as np
import yaml
from referencing import Registry, Resource

from knowexec.transforms import RIGID_EXPECTED, rigid_defect

from .errors import SpecError
from .gmm import read_lasa_gmm
from .spec import (
    PLAN_KINDS, Condition, FrictionSpec, IOSpec, Limits, Model, ModelFile, ObjectSpec,
    PhaseSpec, PlanNode, SegmentSpec, Spec, TaskSpec,
)
from .vocabulary import COMBINATORS, CONDITION_SCHEMA_ID, ConditionVocabulary, fingerprint

SCHEMA_DIR = Path(__file__).with_name("schemas")

#: Model types whose ``.gmm``/``.txt`` files are read as LASA-layout GMMs while loading.
GMM_MODELTYPES = ("CDS", "GMR")
GMM_SUFFIXES = (".gmm", ".txt")

#: Object fields allowed per kind, beyond ``object`` and ``kind``. Fields that ObjectSpec has
#: no attribute for go in ``extra``, as written: drawers/trays ``closing_contact`` {force (N),
#: zone (m)}; dough ``volume`` (m^3), ``yield_pressure`` (Pa), ``viscosity`` (Pa*s/m, world.dough),
#: ``initial_radius`` (m). A rigid object's ``mesh`` is ObjectSpec.mesh. Other keys are errors.
KIND_FIELDS: dict[str, tuple[str, ...]] = {
    "drawer": ("pose", "mass", "load", "friction", "travel", "closing_contact"),
    "tray": ("pose", "mass", "load", "friction", "travel", "closing_contact"),
    "dough": ("pose", "mass", "volume", "yield_pressure", "viscosity", "initial_radius"),
    "rigid": ("pose", "mass", "load", "mesh"),
}
_OBJECT_ATTRS = ("pose", "mass", "load", "friction", "travel", "mesh")

Path_ = tuple[str | int, ...]


# ----------------------------------------------------------------------------- YAML with lines

class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads ``1e-3`` / ``2E5`` as floats (YAML 1.2 style)."""


_FLOAT_RE = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE, list("-+0123456789."))


class _Dumper(yaml.SafeDumper):
    """SafeDumper that quotes what ``_Loader`` would read back as a number; flow style for
    lists and mappings of scalars."""


_Dumper.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE, list("-+0123456789."))


def _scalar(x: Any) -> bool:
    return not isinstance(x, (list, tuple, dict))


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data,
                                     flow_style=all(_scalar(x) for x in data))


def _represent_dict(dumper: yaml.SafeDumper, data: dict) -> yaml.Node:
    flow = all(_scalar(v) for v in data.values()) or not data
    return dumper.represent_mapping("tag:yaml.org,2002:map", data.items(), flow_style=flow)


_Dumper.add_representer(list, _represent_list)
_Dumper.add_representer(tuple, _represent_list)
_Dumper.add_representer(dict, _represent_dict)


@dataclass(frozen=True)
class _Doc:
    """One YAML document: its data and the 1-based line of every path in it."""

    path: Path
    data: Any
    lines: dict[Path_, int]
    index: int = 0

    def line(self, p: Path_) -> int | None:
        """Line of ``p``, or of its nearest ancestor that has one."""
        p = tuple(p)
        while p not in self.lines and p:
            p = p[:-1]
        return self.lines.get(p)

    def err(self, p: Path_, expected: str, got: Any = ..., **kw: Any) -> SpecError:
        args = () if got is ... else (got,)
        return SpecError(self.path, self.line(p), fmt_path(p) or None, expected, *args, **kw)


def fmt_path(p: Path_) -> str:
    """``('segments', 0, 'threshold')`` -> ``segments[0].threshold``."""
    out = ""
    for part in p:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _build(loader: _Loader, node: yaml.Node, p: Path_, doc_lines: dict[Path_, int],
           file: Path, depth: int = 0) -> Any:
    if depth > 100:
        raise SpecError(file, node.start_mark.line + 1, fmt_path(p) or None,
                        "a tree of at most 100 levels", problem="nesting too deep (recursive alias?)")
    if isinstance(node, yaml.ScalarNode):
        return loader.construct_object(node)
    if isinstance(node, yaml.SequenceNode):
        out = []
        for i, child in enumerate(node.value):
            doc_lines[p + (i,)] = child.start_mark.line + 1
            out.append(_build(loader, child, p + (i,), doc_lines, file, depth + 1))
        return out
    if isinstance(node, yaml.MappingNode):
        result: dict[Any, Any] = {}
        for knode, vnode in node.value:
            line = knode.start_mark.line + 1
            if knode.tag == "tag:yaml.org,2002:merge":
                raise SpecError(file, line, fmt_path(p) or None, "plain keys",
                                problem="YAML merge keys (<<) are not supported; write the keys out")
            if not isinstance(knode, yaml.ScalarNode):
                raise SpecError(file, line, fmt_path(p) or None, "a plain key",
                                problem="a mapping key must be a plain value, not a list or mapping")
            key = loader.construct_object(knode)
            if key in result:
                raise SpecError(file, line, fmt_path(p + (key,)), "each key once",
                                problem=f"duplicate key {key!r} (first at line {doc_lines[p + (key,)]})")
            doc_lines[p + (key,)] = line
            result[key] = _build(loader, vnode, p + (key,), doc_lines, file, depth + 1)
        return result
    raise SpecError(file, node.start_mark.line + 1, fmt_path(p) or None, "YAML data")  # pragma: no cover


def _read_docs(path: Path) -> list[_Doc]:
    """All YAML documents of ``path`` with line marks; SpecError on syntax errors."""
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(path, None, None, "an existing file", problem="file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SpecError(path, None, None, "a readable UTF-8 file", problem=f"cannot read: {exc}") from None
    loader = _Loader(text)
    docs: list[_Doc] = []
    try:
        while loader.check_node():
            node = loader.get_node()
            if node is None:  # pragma: no cover
                continue
            lines: dict[Path_, int] = {(): node.start_mark.line + 1}
            data = _build(loader, node, (), lines, path)
            if data is None:
                continue
            docs.append(_Doc(path, data, lines, len(docs)))
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        what = " ".join(x for x in (exc.context, exc.problem) if x)
        raise SpecError(path, line, None, "valid YAML", problem=f"YAML syntax error: {what}") from None
    except yaml.YAMLError as exc:
        raise SpecError(path, None, None, "valid YAML", problem=f"YAML error: {exc}") from None
    finally:
        loader.dispose()
    if not docs:
        raise SpecError(path, 1, None, "a task, segment or object spec", problem="the file holds no spec")
    return docs


# ----------------------------------------------------------------------------- schemas

def _validators(vocabulary: ConditionVocabulary) -> dict[str, jsonschema.protocols.Validator]:
    """One Draft 2020-12 validator per top-level kind, for this vocabulary's condition kinds."""
    return _validators_for(fingerprint(vocabulary))


@cache
def _validators_for(condition_schema_text: str) -> dict[str, jsonschema.protocols.Validator]:
    """Built once per vocabulary: the shipped schemas plus the generated condition schema
    (``fingerprint`` is that schema's JSON text)."""
    schemas = {p.stem: json.loads(p.read_text(encoding="utf-8")) for p in SCHEMA_DIR.glob("*.json")}
    schemas["condition"] = json.loads(condition_schema_text)
    assert schemas["condition"]["$id"] == CONDITION_SCHEMA_ID
    registry: Registry = Registry()
    for s in schemas.values():
        registry = registry.with_resource(s["$id"], Resource.from_contents(s))
    cls = jsonschema.Draft202012Validator
    for s in schemas.values():
        cls.check_schema(s)
    return {k: cls(schemas[k], registry=registry) for k in ("task", "segment", "object", "condition")}


_TYPE_WORDS = {"object": "a mapping", "array": "a list", "string": "a text", "number": "a number",
               "integer": "a whole number", "boolean": "true or false", "null": "nothing"}


def _expected(schema: Any) -> str:
    if isinstance(schema, dict):
        if "description" in schema:
            return str(schema["description"])
        t = schema.get("type")
        if isinstance(t, str):
            return _TYPE_WORDS.get(t, t)
        if isinstance(t, list):
            return " or ".join(_TYPE_WORDS.get(x, x) for x in t)
        if "enum" in schema:
            return "one of " + ", ".join(map(str, schema["enum"]))
    return "a valid value"


def _schema_errors(doc: _Doc, kind: str, vocabulary: ConditionVocabulary, base: Path_ = (),
                   data: Any = None) -> list[SpecError]:
    validator = _validators(vocabulary)[kind]
    data = doc.data if data is None else data
    out: list[tuple[int, str, SpecError]] = []
    for e in validator.iter_errors(data):
        for se in _translate(doc, base + tuple(e.absolute_path), e):
            out.append((se.line or 0, se.field or "", se))
    out.sort(key=lambda t: (t[0], t[1]))
    seen, result = set(), []
    for _, _, se in out:
        key = str(se)
        if key not in seen:
            seen.add(key)
            result.append(se)
    return result


def _is_condition_schema(schema: dict) -> bool:
    return schema.get("title") == "condition"


def _is_plan_schema(schema: dict) -> bool:
    return schema.get("title") == "plan node"


def _translate(doc: _Doc, p: Path_, e: jsonschema.ValidationError) -> Iterator[SpecError]:
    """One jsonschema error -> user-facing SpecErrors."""
    kw, schema, inst = e.validator, e.schema, e.instance
    if kw == "additionalProperties":
        known = list(schema.get("properties", {}))
        for key in inst:
            if key in known:
                continue
            close = difflib.get_close_matches(str(key), known, n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            if _is_condition_schema(schema):
                msg = f"unknown condition kind {key!r}{hint} (known: {', '.join(known)})"
            elif _is_plan_schema(schema):
                msg = f"unknown plan node kind {key!r}{hint} (known: {', '.join(PLAN_KINDS)}; a node may add name)"
            else:
                msg = f"unknown key {key!r}{hint} (known keys here: {', '.join(known)})"
            yield doc.err(p + (key,), "a known key", problem=msg)
        return
    if kw == "required":
        for name in e.validator_value:
            if name not in inst:
                sub = schema.get("properties", {}).get(name, {})
                yield doc.err(p + (name,), _expected(sub),
                              problem=f"missing required field; expected {_expected(sub)}")
        return
    if kw in ("minProperties", "maxProperties") and _is_condition_schema(schema):
        keys = ", ".join(map(str, inst)) or "none"
        yield doc.err(p, _expected(schema),
                      problem=f"a condition has exactly one key (its kind) or all:/any: of a list;"
                              f" found keys: {keys}")
        return
    if kw == "type":
        yield doc.err(p, _expected(schema), inst)
        return
    if kw == "enum":
        yield doc.err(p, _expected(schema), inst)
        return
    if kw in ("minItems", "maxItems") and isinstance(inst, list):
        yield doc.err(p, _expected(schema), problem=f"expected {_expected(schema)}, got {len(inst)} items")
        return
    if kw in ("minimum", "exclusiveMinimum", "maximum", "exclusiveMaximum", "minLength", "pattern",
              "minProperties", "maxProperties"):
        yield doc.err(p, _expected(schema), inst)
        return
    yield doc.err(p, _expected(schema), problem=f"expected {_expected(schema)}: {e.message}")


# ----------------------------------------------------------------------------- detection

def detect_kind(data: Any) -> str | None:
    """``'task'``, ``'object'``, ``'segment'`` or None, by the rule in the module docstring."""
    if not isinstance(data, dict):
        return None
    if "task" in data:
        return "task"
    if "object" in data and "kind" in data:
        return "object"
    if "id" in data:
        return "segment"
    return None


def _kind_or_error(doc: _Doc) -> str:
    kind = detect_kind(doc.data)
    if kind is None:
        got = type(doc.data).__name__ if not isinstance(doc.data, dict) else "keys " + ", ".join(map(str, doc.data))
        raise doc.err((), "a spec", problem=(
            "cannot tell what this file is: a task needs 'task:', a segment 'id:', an object"
            f" 'object:' and 'kind:' (found {got})"))
    return kind


# ----------------------------------------------------------------------------- checks and building

def _raise_all(errors: list[SpecError]) -> None:
    if errors:
        raise errors[0].with_others(errors[1:])


def _matrix(doc: _Doc, p: Path_, rows: list) -> np.ndarray:
    """A 4x4 rigid transform from schema-valid rows; SpecError if it is not rigid."""
    m = np.array(rows, dtype=float)
    if not np.all(np.isfinite(m)):
        raise doc.err(p, "a 4x4 rigid transform of finite numbers", problem="contains inf or nan")
    defect = rigid_defect(m)
    if defect is not None:
        field = p + (defect.row,) if defect.row is not None else p
        raise doc.err(field, RIGID_EXPECTED, problem=f"expected {RIGID_EXPECTED}; {defect}")
    return m


def _condition(data: Any) -> Condition:
    """Schema-valid condition data -> Condition (leaf: one key with args; all/any of a list)."""
    (kind, value), = data.items()
    if kind in COMBINATORS:
        return Condition(kind, {}, tuple(_condition(c) for c in value))
    return Condition(kind, dict(value or {}))


def parse_condition(data: Any, vocabulary: ConditionVocabulary, where: str = "<condition>") -> Condition:
    """Validate and parse a condition given as Python data (e.g. from a CLI option)."""
    doc = _Doc(Path(where), data, {(): None})  # type: ignore[dict-item]
    _raise_all(_schema_errors(doc, "condition", vocabulary))
    return _condition(data)


def _plan(doc: _Doc, p: Path_, data: dict, ids: dict[float, int]) -> PlanNode:
    """Schema-valid plan data -> PlanNode; each node has exactly one kind, every segment leaf
    names a segment of the task."""
    kinds = [k for k in data if k in PLAN_KINDS]
    if len(kinds) != 1:
        found = ", ".join(map(str, kinds)) or "none"
        raise doc.err(p, "one plan node kind", problem=f"a plan node has exactly one of {', '.join(PLAN_KINDS)} "
                                                        f"(and optionally name); found: {found}")
    kind = kinds[0]
    value, here = data[kind], p + (kind,)
    name = data.get("name")
    if kind == "segment":
        if float(value) not in ids:
            raise doc.err(here, "the id of one of the task's segments", value,
                          problem=f"plan segment {value} is not a segment of this task"
                                  f" (segment ids: {', '.join(f'{i:g}' for i in ids)})")
        return PlanNode("segment", segment=float(value), name=name)
    if kind in ("sequence", "try_in_order"):
        return PlanNode(kind, tuple(_plan(doc, here + (i,), c, ids) for i, c in enumerate(value)), name=name)
    child = (_plan(doc, here + ("do",), value["do"], ids),)
    if kind == "retry":
        return PlanNode(kind, child, times=int(value["times"]), name=name)
    if kind == "timeout":
        return PlanNode(kind, child, seconds=float(value["seconds"]), name=name)
    return PlanNode(kind, child, stop=_condition(value["stop"]), cycles=int(value["cycles"]), name=name)


def _json_compatible(doc: _Doc, p: Path_, value: Any) -> None:
    """Free-form mappings are stored as JSON: string keys, JSON values only."""
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                raise doc.err(p + (k,), "text keys", problem=f"keys must be text, got {k!r}")
            _json_compatible(doc, p + (k,), v)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _json_compatible(doc, p + (i,), v)
    elif not (value is None or isinstance(value, (str, bool, int, float))):
        raise doc.err(p, "a number, text, true/false, a list or a mapping", value)


def _model(doc: _Doc, p: Path_, data: dict) -> Model:
    files = []
    for j, mf in enumerate(data["modelfile"]):
        q = p + ("modelfile", j)
        path = (doc.path.parent / mf["name"]).resolve()
        if not path.is_file():
            raise doc.err(q + ("name",), "an existing model file",
                          problem=f"model file not found: {path} (names are relative to {doc.path.parent})")
        if data["modeltype"] in GMM_MODELTYPES and path.suffix.lower() in GMM_SUFFIXES:
            try:
                read_lasa_gmm(path)
            except SpecError as exc:
                raise doc.err(q + ("name",), "a GMM file in the LASA text layout",
                              problem=f"model file does not parse: {exc}") from None
        files.append(ModelFile(
            name=mf["name"], path=path,
            input=IOSpec(mf["input"]["type"], tuple(mf["input"]["dim"])),
            output=IOSpec(mf["output"]["type"], tuple(mf["output"]["dim"])),
            dt=float(mf["dt"]) if "dt" in mf else None,
            gmmtype=mf.get("gmmtype"),
        ))
    return Model(data["modeltype"], tuple(files))


def _segment(doc: _Doc, p: Path_, data: dict, source: Path) -> SegmentSpec:
    """Schema-valid segment data -> SegmentSpec (checks the attractor and the model files)."""
    if "parameters" in data:
        _json_compatible(doc, p + ("parameters",), data["parameters"])
    return SegmentSpec(
        id=float(data["id"]),
        object=data["object"],
        attractor=_matrix(doc, p + ("attractor",), data["attractor"]),
        threshold=float(data["threshold"]),
        model=tuple(_model(doc, p + ("model", i), m) for i, m in enumerate(data.get("model", []))),
        primitive=data.get("primitive"),
        stop=_condition(data["stop"]) if "stop" in data else None,
        abort=_condition(data["abort"]) if "abort" in data else None,
        timeout=float(data["timeout"]) if "timeout" in data else None,
        parameters=dict(data.get("parameters", {})),
        source=source,
    )


@dataclass
class LoadedFile:
    """What loading one file gave: its specs and every file that was read for them."""

    path: Path
    specs: list[Spec]
    files: list[Path] = field(default_factory=list)   # spec files read (the file itself first)
    model_files: list[Path] = field(default_factory=list)


def _segment_file(path: Path, ref: _Doc, ref_path: Path_, out: LoadedFile,
                  vocabulary: ConditionVocabulary) -> SegmentSpec:
    """A segment referenced from a task's ``segments:`` list."""
    if not path.is_file():
        raise ref.err(ref_path, "an existing segment file",
                      problem=f"segment file not found: {path} (names are relative to {ref.path.parent})")
    docs = _read_docs(path)
    if len(docs) != 1 or _kind_or_error(docs[0]) != "segment":
        kinds = ", ".join(detect_kind(d.data) or "?" for d in docs)
        raise ref.err(ref_path, "a file holding one segment",
                      problem=f"{path} is not a segment file (it holds: {kinds})")
    doc = docs[0]
    _raise_all(_schema_errors(doc, "segment", vocabulary))
    seg = _segment(doc, (), doc.data, path.resolve())
    out.files.append(path.resolve())
    return seg


def _task(doc: _Doc, out: LoadedFile, source: Path, vocabulary: ConditionVocabulary) -> TaskSpec:
    data = doc.data
    segments: list[SegmentSpec] = []
    first_at: dict[float, int] = {}
    for i, entry in enumerate(data["segments"]):
        if isinstance(entry, str):
            seg = _segment_file(doc.path.parent / entry, doc, ("segments", i), out, vocabulary)
        else:
            seg = _segment(doc, ("segments", i), entry, source)
        if seg.id in first_at:
            raise doc.err(("segments", i), "segment ids unique within the task",
                          problem=f"duplicate segment id {seg.id} (also segments[{first_at[seg.id]}])")
        first_at[seg.id] = i
        segments.append(seg)
    table_2_2 = [k for k in ("sequence", "stop", "cycles") if k in data]
    if "plan" in data and table_2_2:
        raise doc.err((table_2_2[0],), "plan: or sequence:, not both",
                      problem=f"a task gives either plan: or the Table 2.2 form (sequence:, stop:, cycles:), "
                              f"not both; move {', '.join(table_2_2)} into the plan (a repeat_until node)")
    if "plan" not in data and "sequence" not in data:
        raise doc.err((), "a plan", problem="a task needs sequence: (Table 2.2: with stop: and cycles:) "
                                            "or plan: (a tree of plan nodes)")
    plan = _plan(doc, ("plan",), data["plan"], first_at) if "plan" in data else None
    for i, sid in enumerate(data.get("sequence", ())):
        if float(sid) not in first_at:
            raise doc.err(("sequence", i), "the id of one of the task's segments", sid,
                          problem=f"sequence id {sid} is not a segment of this task"
                                  f" (segment ids: {', '.join(str(s) for s in first_at)})")
    if "initial_state" in data:
        _json_compatible(doc, ("initial_state",), data["initial_state"])
    phase = None
    if "phase" in data:
        bounds = [float(b) for b in data["phase"]["bounds"]]
        for i in range(1, len(bounds)):
            if not bounds[i] > bounds[i - 1]:
                raise doc.err(("phase", "bounds", i), "bounds increasing", data["phase"]["bounds"][i],
                              problem=f"expected bounds increasing: bounds[{i}] = {bounds[i]} is not"
                                      f" above bounds[{i - 1}] = {bounds[i - 1]}")
        phase = PhaseSpec(dict(data["phase"]["by"]), tuple(bounds))
    limits = None
    if "limits" in data:
        lim = data["limits"]
        limits = Limits(force=float(lim["force"]) if "force" in lim else None,
                        speed=float(lim["speed"]) if "speed" in lim else None,
                        duration=float(lim.get("for", 0.0)))
    name = data["name"]
    return TaskSpec(
        task=data["task"],
        name=(name,) if isinstance(name, str) else tuple(name),
        sequence=tuple(float(s) for s in data.get("sequence", ())),
        segments=tuple(segments),
        sequence_direction=dict(data["sequence_direction"]) if "sequence_direction" in data else None,
        phase=phase,
        stop=_condition(data["stop"]) if "stop" in data else None,
        cycles=int(data.get("cycles", 1)),
        robot=data.get("robot"),
        world=data.get("world"),
        initial_state={obj: {k: float(v) for k, v in st.items()}
                       for obj, st in data.get("initial_state", {}).items()},
        plan=plan,
        limits=limits,
        source=source,
    )


def _object(doc: _Doc, source: Path) -> ObjectSpec:
    data = doc.data
    kind = data["kind"]
    allowed = KIND_FIELDS[kind]
    for key in data:
        if key not in ("object", "kind") and key not in allowed:
            owners = [k for k, v in KIND_FIELDS.items() if key in v]
            raise doc.err((key,), f"a field of a {kind}",
                          problem=f"{key!r} is not a field of a {kind} object (it is for: "
                                  f"{', '.join(owners)}); fields of a {kind}: {', '.join(allowed)}")
    friction = None
    if "friction" in data:
        f = data["friction"]
        if f["static"] < f["coulomb"]:
            raise doc.err(("friction", "static"), "static >= coulomb", f["static"],
                          problem=f"expected static >= coulomb (stiction), got static {f['static']}"
                                  f" < coulomb {f['coulomb']}")
        friction = FrictionSpec(float(f["static"]), float(f["coulomb"]), float(f.get("viscous", 0.0)),
                                float(f.get("stribeck_velocity", 0.01)))
    extra = {k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
             for k, v in data.items() if k not in ("object", "kind") + _OBJECT_ATTRS}
    return ObjectSpec(
        object=data["object"], kind=kind,
        pose=_matrix(doc, ("pose",), data["pose"]) if "pose" in data else np.eye(4),
        mass=float(data["mass"]) if "mass" in data else None,
        load=float(data.get("load", 0.0)),
        friction=friction,
        travel=float(data["travel"]) if "travel" in data else None,
        mesh=data.get("mesh"),
        extra=extra,
        source=source,
    )


def load_file(path: str | Path, vocabulary: ConditionVocabulary) -> LoadedFile:
    """A file's specs and every file read for them (SpecError if anything is wrong).
    ``vocabulary``: the condition kinds a spec may name (``executive.vocabulary``)."""
    shown = Path(path)               # errors name the file as the user wrote it
    path = shown.resolve()
    out = LoadedFile(path, [], [path])
    for doc in _read_docs(shown):
        kind = _kind_or_error(doc)
        _raise_all(_schema_errors(doc, kind, vocabulary))
        if kind == "task":
            out.specs.append(_task(doc, out, path, vocabulary))
        elif kind == "segment":
            out.specs.append(_segment(doc, (), doc.data, path))
        else:
            out.specs.append(_object(doc, path))
    for spec in out.specs:
        for seg in (spec.segments if isinstance(spec, TaskSpec) else
                    (spec,) if isinstance(spec, SegmentSpec) else ()):
            out.model_files += [mf.path for m in seg.model for mf in m.modelfile]
    return out


# ----------------------------------------------------------------------------- public API

def load_spec_file(path: str | Path, vocabulary: ConditionVocabulary) -> list[Spec]:
    """All specs of one file (a task, a segment or an object; several if ``---``-separated).

    A task's ``segments:`` entries that are strings are segment files relative to the
    task file. Raises SpecError (file, line, field, what was expected) and returns nothing
    if anything in the file - or in a file it references - is wrong.
    """
    return list(load_file(path, vocabulary).specs)


def load_task_file(path: str | Path, vocabulary: ConditionVocabulary) -> TaskSpec:
    """The one task of a task file (segments resolved); SpecError otherwise."""
    specs = load_spec_file(path, vocabulary)
    if len(specs) != 1 or not isinstance(specs[0], TaskSpec):
        kinds = ", ".join(type(s).__name__ for s in specs)
        raise SpecError(path, 1, None, "a task file", problem=f"expected one task (task: ...), found {kinds}")
    return specs[0]


def referenced_files(path: str | Path, vocabulary: ConditionVocabulary) -> list[Path]:
    """Absolute paths of the segment files a (valid) file references, without the file itself."""
    return load_file(path, vocabulary).files[1:]


# ----------------------------------------------------------------------------- YAML out

def condition_to_data(c: Condition) -> dict[str, Any]:
    """Condition -> its YAML form."""
    if c.kind in COMBINATORS:
        return {c.kind: [condition_to_data(ch) for ch in c.children]}
    return {c.kind: dict(c.args)}


def _matrix_rows(m: np.ndarray) -> list[list[float]]:
    return [[float(x) for x in row] for row in np.asarray(m, dtype=float)]


def segment_to_data(s: SegmentSpec) -> dict[str, Any]:
    """SegmentSpec -> its YAML form (keys in Table 2.1 order, None fields left out)."""
    d: dict[str, Any] = {"id": float(s.id), "object": s.object, "attractor": _matrix_rows(s.attractor),
                         "threshold": float(s.threshold)}
    if s.model:
        d["model"] = []
        for m in s.model:
            files = []
            for mf in m.modelfile:
                f: dict[str, Any] = {"name": mf.name}
                if mf.dt is not None:
                    f["dt"] = float(mf.dt)
                if mf.gmmtype is not None:
                    f["gmmtype"] = mf.gmmtype
                f["input"] = {"type": mf.input.type, "dim": list(mf.input.dim)}
                f["output"] = {"type": mf.output.type, "dim": list(mf.output.dim)}
                files.append(f)
            d["model"].append({"modeltype": m.modeltype, "modelfile": files})
    if s.primitive is not None:
        d["primitive"] = s.primitive
    if s.stop is not None:
        d["stop"] = condition_to_data(s.stop)
    if s.abort is not None:
        d["abort"] = condition_to_data(s.abort)
    if s.timeout is not None:
        d["timeout"] = float(s.timeout)
    if s.parameters:
        d["parameters"] = dict(s.parameters)
    return d


def plan_to_data(p: PlanNode) -> dict[str, Any]:
    """PlanNode -> its YAML form."""
    d: dict[str, Any] = {"name": p.name} if p.name is not None else {}
    if p.kind == "segment":
        d["segment"] = float(p.segment)
    elif p.kind in ("sequence", "try_in_order"):
        d[p.kind] = [plan_to_data(c) for c in p.children]
    elif p.kind == "retry":
        d["retry"] = {"times": int(p.times), "do": plan_to_data(p.children[0])}
    elif p.kind == "timeout":
        d["timeout"] = {"seconds": float(p.seconds), "do": plan_to_data(p.children[0])}
    else:
        d["repeat_until"] = {"stop": condition_to_data(p.stop), "cycles": int(p.cycles),
                             "do": plan_to_data(p.children[0])}
    return d


def limits_to_data(lim: Limits) -> dict[str, Any]:
    d: dict[str, Any] = {}
    if lim.force is not None:
        d["force"] = float(lim.force)
    if lim.speed is not None:
        d["speed"] = float(lim.speed)
    d["for"] = float(lim.duration)
    return d


def task_to_data(t: TaskSpec) -> dict[str, Any]:
    """TaskSpec -> its YAML form (the plan in the form it was given). Segments loaded from their
    own file are written as that file's name relative to the task file; the others inline."""
    d: dict[str, Any] = {"task": t.task, "name": list(t.name)}
    if t.plan is None:
        d["sequence"] = [float(x) for x in t.sequence]
    if t.sequence_direction is not None:
        d["sequence_direction"] = dict(t.sequence_direction)
    if t.phase is not None:
        d["phase"] = {"by": dict(t.phase.by), "bounds": [float(b) for b in t.phase.bounds]}
    if t.plan is not None:
        d["plan"] = plan_to_data(t.plan)
    else:
        if t.stop is not None:
            d["stop"] = condition_to_data(t.stop)
        d["cycles"] = int(t.cycles)
    if t.limits is not None:
        d["limits"] = limits_to_data(t.limits)
    if t.robot is not None:
        d["robot"] = t.robot
    if t.world is not None:
        d["world"] = t.world
    if t.initial_state:
        d["initial_state"] = {obj: {k: float(v) for k, v in st.items()} for obj, st in t.initial_state.items()}
    segs: list[Any] = []
    for s in t.segments:
        if t.source is not None and s.source is not None and Path(s.source) != Path(t.source):
            segs.append(Path(os.path.relpath(s.source, Path(t.source).parent)).as_posix())
        else:
            segs.append(segment_to_data(s))
    d["segments"] = segs
    return d


def object_to_data(o: ObjectSpec) -> dict[str, Any]:
    """ObjectSpec -> its YAML form (kind-specific ``extra`` fields at the top level)."""
    d: dict[str, Any] = {"object": o.object, "kind": o.kind}
    if o.mass is not None:
        d["mass"] = float(o.mass)
    if o.kind in ("drawer", "tray") or o.load:
        d["load"] = float(o.load)
    if o.friction is not None:
        f = o.friction
        d["friction"] = {"static": float(f.static), "coulomb": float(f.coulomb),
                         "viscous": float(f.viscous), "stribeck_velocity": float(f.stribeck_velocity)}
    if o.travel is not None:
        d["travel"] = float(o.travel)
    d["pose"] = _matrix_rows(o.pose)
    if o.mesh is not None:
        d["mesh"] = o.mesh
    d.update(o.extra)
    return d


def spec_to_data(spec: Spec) -> dict[str, Any]:
    if isinstance(spec, TaskSpec):
        return task_to_data(spec)
    if isinstance(spec, SegmentSpec):
        return segment_to_data(spec)
    if isinstance(spec, ObjectSpec):
        return object_to_data(spec)
    raise TypeError(f"not a spec: {type(spec).__name__}")


def dump_spec_yaml(spec: Spec | list[Spec]) -> str:
    """The SPEC-FORMAT YAML of a spec (or ``---``-separated specs); loads back to equal specs."""
    specs = spec if isinstance(spec, list) else [spec]
    return yaml.dump_all([spec_to_data(s) for s in specs], Dumper=_Dumper, sort_keys=False,
                         allow_unicode=True, width=100, default_flow_style=False)
