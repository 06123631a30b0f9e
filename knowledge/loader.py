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
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Callable, Iterator, TypeVar

import jsonschema
import numpy as np
from referencing import Registry, Resource

from knowexec.transforms import RIGID_EXPECTED, rigid_defect

from .errors import SpecError
from .gmm import read_lasa_gmm
from .spec import (
    PLAN_KINDS, Condition, FrictionSpec, IOSpec, Limits, Model, ModelFile, ObjectSpec,
    PhaseSpec, PlanNode, SegmentSpec, SourceMap, Spec, TaskSpec, WORLD_FRAME,
)
from .vocabulary import COMBINATORS, CONDITION_SCHEMA_ID, ConditionVocabulary, fingerprint
from .yamlfile import Doc as _Doc
from .yamlfile import PathKey as Path_
from .yamlfile import bad_character, fmt_path, read_docs

SCHEMA_DIR = Path(__file__).with_name("schemas")

#: Model types whose ``.gmm``/``.txt`` files are read as LASA-layout GMMs while loading.
GMM_MODELTYPES = ("CDS", "GMR", "grasp_stability")   # their .txt/.gmm files are LASA-layout GMMs
GMM_SUFFIXES = (".gmm", ".txt")

#: Object fields allowed per kind, beyond ``object`` and ``kind``. Fields that ObjectSpec has
#: no attribute for go in ``extra``, as written: drawers/trays ``closing_contact`` {force (N),
#: zone (m)}; dough ``volume`` (m^3), ``yield_pressure`` (Pa), ``viscosity`` (Pa*s/m, world.dough),
#: ``initial_radius`` (m); a rigid bulb's ``thread`` {pitch, start_turns, ...} (world.bulb). A rigid
#: object's ``mesh`` is ObjectSpec.mesh. Other keys are errors.
KIND_FIELDS: dict[str, tuple[str, ...]] = {
    "drawer": ("pose", "mass", "load", "friction", "travel", "closing_contact"),
    "tray": ("pose", "mass", "load", "friction", "travel", "closing_contact"),
    "dough": ("pose", "mass", "volume", "yield_pressure", "viscosity", "initial_radius"),
    "rigid": ("pose", "mass", "load", "mesh", "thread"),
}
_OBJECT_ATTRS = ("pose", "mass", "load", "friction", "travel", "mesh")

#: Longest file name (one path component) and path a spec may reference, in UTF-8 bytes.
MAX_NAME, MAX_PATH = 255, 1024
_PATH_MAX = 4096           # the longest absolute path the OS opens (Linux PATH_MAX, with its NUL)


def _is_file(doc: _Doc, p: Path_, path: Path, what: str) -> bool:
    """``path.is_file()``, a SpecError if the OS refuses to look (a name too long, ...)."""
    try:
        return path.is_file()
    except OSError as exc:
        raise doc.err(p, f"a readable {what}", problem=f"cannot open the {what} {path}: {exc.strerror or exc}") from None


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


#: Schema errors after which a document can still be built (and checked further).
_NON_BLOCKING = frozenset({"additionalProperties"})


def _schema_errors(doc: _Doc, kind: str, vocabulary: ConditionVocabulary) -> tuple[list[SpecError], bool]:
    """The document's schema errors, sorted by line, and whether they keep it from being
    built (an unknown key does not: the other checks still run and are reported too)."""
    validator = _validators(vocabulary)[kind]
    out: list[tuple[int, str, SpecError]] = []
    blocking = False
    for e in validator.iter_errors(doc.data):
        blocking = blocking or e.validator not in _NON_BLOCKING
        for se in _translate(doc, tuple(e.absolute_path), e):
            out.append((se.line or 0, se.field or "", se))
    out.sort(key=lambda t: (t[0], t[1]))
    seen, result = set(), []
    for _, _, se in out:
        key = str(se)
        if key not in seen:
            seen.add(key)
            result.append(se)
    return result, blocking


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

T = TypeVar("T")


def _raise_all(errors: list[SpecError]) -> None:
    if errors:
        raise errors[0].with_others(errors[1:])


@dataclass
class LoadedFile:
    """What loading one file gave: its specs and every file that was read for them."""

    path: Path
    specs: list[Spec]
    files: list[Path] = field(default_factory=list)   # spec files read (the file itself first)
    model_files: list[Path] = field(default_factory=list)


@dataclass
class _Load:
    """One file being loaded: where references may point, the vocabulary, and every problem
    found so far (checks go on after one fails, so a file's errors are reported together)."""

    out: LoadedFile
    vocabulary: ConditionVocabulary
    root: Path                        # references must stay below this folder ...
    allow_outside: bool = False       # ... unless the user allows otherwise
    errors: list[SpecError] = field(default_factory=list)
    #: (id of a document, n) -> the document's lines grouped by the first n parts of their paths
    line_index: dict[tuple[int, int], dict[Path_, list[tuple[Path_, int]]]] = field(default_factory=dict)

    def lines_below(self, doc: _Doc, p: Path_) -> list[tuple[Path_, int]]:
        """The (path, line) pairs of ``doc`` at or below ``p``; grouped once per document and
        depth, so a task of many segments is not read once per segment."""
        index = self.line_index.get((id(doc), len(p)))
        if index is None:
            index = {}
            for k, line in doc.lines.items():
                if len(k) >= len(p) and line is not None:
                    index.setdefault(k[:len(p)], []).append((k, line))
            self.line_index[(id(doc), len(p))] = index
        return index.get(p, [])

    def add(self, exc: SpecError) -> None:
        self.errors.extend((exc, *exc.others))

    def attempt(self, fn: Callable[[], T], default: T) -> T:
        """``fn()``, or ``default`` with its SpecError recorded."""
        try:
            return fn()
        except SpecError as exc:
            self.add(exc)
            return default


def _source_map(ld: _Load, doc: _Doc, p: Path_) -> SourceMap:
    """The lines of the spec at ``p`` in ``doc``, keyed by field paths relative to it."""
    n = len(p)
    lines = {fmt_path(k[n:]): line for k, line in ld.lines_below(doc, p)}
    return SourceMap(doc.path.resolve(), fmt_path(p), lines)


def _reference(ld: _Load, doc: _Doc, p: Path_, name: str, what: str) -> Path:
    """The file ``name`` (relative to ``doc``'s folder) as an absolute path: a sensible name,
    below the loaded file's folder unless outside references are allowed; SpecError otherwise."""
    bad = bad_character(name)
    if bad:
        raise doc.err(p, f"a {what} name", problem=f"the {what} name holds {bad}")
    longest = max((len(part.encode("utf-8")) for part in Path(name).parts), default=0)   # as the OS counts
    if len(name.encode("utf-8")) > MAX_PATH or longest > MAX_NAME:
        raise doc.err(p, f"a {what} name", problem=f"the {what} name is too long ({len(name)} characters; at most "
                                                   f"{MAX_NAME} bytes a name and {MAX_PATH} a path, in UTF-8)")
    path = (doc.path.parent / name).resolve()
    if len(str(path).encode("utf-8")) >= _PATH_MAX:
        raise doc.err(p, f"a {what} name", problem=f"the {what} path is too long ({path})")
    root = ld.root.resolve()
    if not ld.allow_outside and not path.is_relative_to(root):
        raise doc.err(p, f"a {what} below the spec's folder",
                      problem=f"{what} {name} is outside the folder of the loaded spec ({root}); keep it beside "
                              "or below the spec, or load with --allow-outside")
    return path


def _matrix(doc: _Doc, p: Path_, rows: list) -> np.ndarray:
    """A 4x4 rigid transform from schema-valid rows; SpecError if it is not rigid."""
    m = np.array(rows, dtype=float)
    if not np.all(np.isfinite(m)):
        raise doc.err(p, "a 4x4 rigid transform of finite numbers", problem="contains inf or nan")
    defect = rigid_defect(m)
    if defect is not None:
        field_ = p + (defect.row,) if defect.row is not None else p
        raise doc.err(field_, RIGID_EXPECTED, problem=f"expected {RIGID_EXPECTED}; {defect}")
    return m


def _condition(data: Any) -> Condition:
    """Schema-valid condition data -> Condition (leaf: one key with args; all/any of a list)."""
    (kind, value), = data.items()
    if kind in COMBINATORS:
        return Condition(kind, {}, tuple(_condition(c) for c in value))
    # an unknown kind is already an error of its own (a non-blocking one): its value may be anything
    return Condition(kind, dict(value) if isinstance(value, dict) else {})


def parse_condition(data: Any, vocabulary: ConditionVocabulary, where: str = "<condition>") -> Condition:
    """Validate and parse a condition given as Python data (e.g. from a CLI option)."""
    doc = _Doc(Path(where), data, {(): None})  # type: ignore[dict-item]
    _raise_all(_schema_errors(doc, "condition", vocabulary)[0])
    return _condition(data)


def _plan(ld: _Load, doc: _Doc, p: Path_, data: dict, ids: dict[float, int] | None) -> PlanNode:
    """Schema-valid plan data -> PlanNode; each node has exactly one kind, every segment leaf
    names a segment of the task (``ids``; None: not known, unchecked); problems recorded."""
    kinds = [k for k in data if k in PLAN_KINDS]
    if len(kinds) != 1:
        found = ", ".join(map(str, kinds)) or "none"
        ld.add(doc.err(p, "one plan node kind", problem=f"a plan node has exactly one of {', '.join(PLAN_KINDS)} "
                                                         f"(and optionally name); found: {found}"))
        return PlanNode("sequence")
    kind = kinds[0]
    value, here = data[kind], p + (kind,)
    name = data.get("name")
    if kind == "segment":
        if ids is not None and float(value) not in ids:
            ld.add(doc.err(here, "the id of one of the task's segments", value,
                           problem=f"plan segment {value} is not a segment of this task"
                                   f" (segment ids: {', '.join(f'{i:g}' for i in ids)})"))
        return PlanNode("segment", segment=float(value), name=name)
    if kind in ("sequence", "try_in_order"):
        return PlanNode(kind, tuple(_plan(ld, doc, here + (i,), c, ids) for i, c in enumerate(value)), name=name)
    child = (_plan(ld, doc, here + ("do",), value["do"], ids),)
    if kind == "retry":
        return PlanNode(kind, child, times=int(value["times"]), name=name)
    if kind == "timeout":
        return PlanNode(kind, child, seconds=float(value["seconds"]), name=name)
    return PlanNode(kind, child, stop=_condition(value["stop"]), cycles=int(value["cycles"]), name=name)


def _json_compatible(ld: _Load, doc: _Doc, p: Path_, value: Any) -> None:
    """Free-form mappings are stored as JSON: string keys, JSON values only."""
    if isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str):
                ld.add(doc.err(p + (k,), "text keys", problem=f"keys must be text, got {k!r}"))
                continue
            _json_compatible(ld, doc, p + (k,), v)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _json_compatible(ld, doc, p + (i,), v)
    elif not (value is None or isinstance(value, (str, bool, int, float))):
        ld.add(doc.err(p, "a number, text, true/false, a list or a mapping", value))


def _model_file(ld: _Load, doc: _Doc, q: Path_, modeltype: str, mf: dict) -> ModelFile:
    path = _reference(ld, doc, q + ("name",), mf["name"], "model file")
    if not _is_file(doc, q + ("name",), path, "model file"):
        raise doc.err(q + ("name",), "an existing model file",
                      problem=f"model file not found: {path} (names are relative to {doc.path.parent})")
    if modeltype in GMM_MODELTYPES and path.suffix.lower() in GMM_SUFFIXES:
        try:
            read_lasa_gmm(path)
        except SpecError as exc:
            raise doc.err(q + ("name",), "a GMM file in the LASA text layout",
                          problem=f"model file does not parse: {exc}") from None
    return ModelFile(name=mf["name"], path=path,
                     input=IOSpec(mf["input"]["type"], tuple(mf["input"]["dim"])),
                     output=IOSpec(mf["output"]["type"], tuple(mf["output"]["dim"])),
                     dt=float(mf["dt"]) if "dt" in mf else None, gmmtype=mf.get("gmmtype"))


def _model(ld: _Load, doc: _Doc, p: Path_, data: dict) -> Model:
    files = [ld.attempt(lambda j=j, mf=mf: _model_file(ld, doc, p + ("modelfile", j), data["modeltype"], mf), None)
             for j, mf in enumerate(data["modelfile"])]
    return Model(data["modeltype"], tuple(f for f in files if f is not None),
                 phase=int(data["phase"]) if "phase" in data else None)


def _segment(ld: _Load, doc: _Doc, p: Path_, data: dict, source: Path) -> SegmentSpec:
    """Schema-valid segment data -> SegmentSpec (checks the attractor and the model files)."""
    if "parameters" in data:
        _json_compatible(ld, doc, p + ("parameters",), data["parameters"])
    return SegmentSpec(
        id=float(data["id"]),
        object=data["object"],
        attractor=ld.attempt(lambda: _matrix(doc, p + ("attractor",), data["attractor"]), np.eye(4)),
        threshold=float(data["threshold"]),
        model=tuple(_model(ld, doc, p + ("model", i), m) for i, m in enumerate(data.get("model", []))),
        primitive=data.get("primitive"),
        stop=_condition(data["stop"]) if "stop" in data else None,
        abort=_condition(data["abort"]) if "abort" in data else None,
        timeout=float(data["timeout"]) if "timeout" in data else None,
        parameters=dict(data.get("parameters", {})),
        anchor=data.get("anchor"),
        source=source,
        origin=_source_map(ld, doc, p),
    )


def _segment_file(ld: _Load, ref: _Doc, ref_path: Path_, name: str) -> SegmentSpec | None:
    """A segment referenced from a task's ``segments:`` list (None if it cannot be read)."""
    path = _reference(ld, ref, ref_path, name, "segment file")
    if not _is_file(ref, ref_path, path, "segment file"):
        raise ref.err(ref_path, "an existing segment file",
                      problem=f"segment file not found: {path} (names are relative to {ref.path.parent})")
    docs = read_docs(path)
    if len(docs) != 1 or _kind_or_error(docs[0]) != "segment":
        kinds = ", ".join(detect_kind(d.data) or "?" for d in docs)
        raise ref.err(ref_path, "a file holding one segment",
                      problem=f"{path} is not a segment file (it holds: {kinds})")
    doc = docs[0]
    errors, blocking = _schema_errors(doc, "segment", ld.vocabulary)
    for e in errors:
        ld.add(e)
    if blocking:
        return None
    ld.out.files.append(path)
    return _segment(ld, doc, (), doc.data, path)


def _task(ld: _Load, doc: _Doc, source: Path) -> TaskSpec:
    data = doc.data
    segments: list[SegmentSpec] = []
    first_at: dict[float, int] = {}
    complete = True                  # every segment read: only then are the ids below checked
    for i, entry in enumerate(data["segments"]):
        if isinstance(entry, str):
            seg = ld.attempt(lambda i=i, entry=entry: _segment_file(ld, doc, ("segments", i), entry), None)
        else:
            seg = _segment(ld, doc, ("segments", i), entry, source)
        if seg is None:
            complete = False
            continue
        if seg.id in first_at:
            ld.add(doc.err(("segments", i), "segment ids unique within the task",
                           problem=f"duplicate segment id {seg.id} (also segments[{first_at[seg.id]}])"))
            continue
        first_at[seg.id] = i
        segments.append(seg)
    table_2_2 = [k for k in ("sequence", "stop", "cycles") if k in data]
    if "plan" in data and table_2_2:
        ld.add(doc.err((table_2_2[0],), "plan: or sequence:, not both",
                       problem=f"a task gives either plan: or the Table 2.2 form (sequence:, stop:, cycles:), "
                               f"not both; move {', '.join(table_2_2)} into the plan (a repeat_until node)"))
    if "plan" not in data and "sequence" not in data:
        ld.add(doc.err((), "a plan", problem="a task needs sequence: (Table 2.2: with stop: and cycles:) "
                                             "or plan: (a tree of plan nodes)"))
    plan = _plan(ld, doc, ("plan",), data["plan"], first_at if complete else None) if "plan" in data else None
    for i, sid in enumerate(data.get("sequence", ()) if complete else ()):
        if float(sid) not in first_at:
            ld.add(doc.err(("sequence", i), "the id of one of the task's segments", sid,
                           problem=f"sequence id {sid} is not a segment of this task"
                                   f" (segment ids: {', '.join(str(s) for s in first_at)})"))
    if "initial_state" in data:
        _json_compatible(ld, doc, ("initial_state",), data["initial_state"])
    phase = None
    if "phase" in data:
        bounds = [float(b) for b in data["phase"]["bounds"]]
        for i in range(1, len(bounds)):
            if not bounds[i] > bounds[i - 1]:
                ld.add(doc.err(("phase", "bounds", i), "bounds increasing", data["phase"]["bounds"][i],
                               problem=f"expected bounds increasing: bounds[{i}] = {bounds[i]} is not"
                                       f" above bounds[{i - 1}] = {bounds[i - 1]}"))
        phase = PhaseSpec(dict(data["phase"]["by"]), tuple(bounds))
    _check_phases_and_anchors(ld, doc, data, segments, phase)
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
        origin=_source_map(ld, doc, ()),
    )


def _friction(ld: _Load, doc: _Doc, f: dict[str, Any], load: float) -> FrictionSpec:
    """An object's ``friction:`` mapping (its schema already checked) as a FrictionSpec;
    the checks across its fields each become one error naming the field."""
    model = f.get("model", "stribeck")
    mu_s, mu_c = float(f.get("mu_static", 0.0)), float(f.get("mu_coulomb", 0.0))
    if mu_s < mu_c:
        ld.add(doc.err(("friction", "mu_static"), "mu_static >= mu_coulomb", f["mu_static"],
                       problem=f"expected mu_static >= mu_coulomb (the load raises static friction at"
                               f" least as much as sliding friction), got mu_static {mu_s} < mu_coulomb"
                               f" {mu_c}"))
    stiffness = float(f.get("bristle_stiffness", 2.0e4))
    breakaway = f.get("breakaway_displacement")
    if breakaway is not None:
        if model != "elasto_plastic":
            ld.add(doc.err(("friction", "breakaway_displacement"), "model: elasto_plastic",
                           problem=f"breakaway_displacement is for model: elasto_plastic only (this"
                                   f" friction's model is {model}); remove it or set model:"
                                   f" elasto_plastic"))
        else:
            z_max = (float(f["static"]) + mu_s * load * 9.81) / stiffness
            if not float(breakaway) < z_max:
                ld.add(doc.err(("friction", "breakaway_displacement"), f"below {z_max:.6g} m", breakaway,
                               problem=f"expected breakaway_displacement below the bristle's deflection"
                                       f" at the static level, (static + mu_static load g) /"
                                       f" bristle_stiffness = {z_max:.6g} m, got {breakaway}"))
    damping = f.get("bristle_damping")
    return FrictionSpec(float(f["static"]), float(f["coulomb"]), float(f.get("viscous", 0.0)),
                        float(f.get("stribeck_velocity", 0.01)), model=model, bristle_stiffness=stiffness,
                        bristle_damping=float(damping) if damping is not None else None,
                        breakaway_displacement=float(breakaway) if breakaway is not None else None,
                        mu_static=mu_s, mu_coulomb=mu_c)


def _object(ld: _Load, doc: _Doc, source: Path) -> ObjectSpec:
    data = doc.data
    kind = data["kind"]
    allowed = KIND_FIELDS[kind]
    for key in data:
        owners = [k for k, v in KIND_FIELDS.items() if key in v]
        if key not in ("object", "kind") and key not in allowed and owners:   # others: the schema's
            ld.add(doc.err((key,), f"a field of a {kind}",
                           problem=f"{key!r} is not a field of a {kind} object (it is for: "
                                   f"{', '.join(owners)}); fields of a {kind}: {', '.join(allowed)}"))
    friction = None
    if "friction" in data:
        f = data["friction"]
        if f["static"] < f["coulomb"]:
            ld.add(doc.err(("friction", "static"), "static >= coulomb", f["static"],
                           problem=f"expected static >= coulomb (stiction), got static {f['static']}"
                                   f" < coulomb {f['coulomb']}"))
        friction = _friction(ld, doc, f, float(data.get("load", 0.0)))
    extra = {k: (float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else v)
             for k, v in data.items() if k not in ("object", "kind") + _OBJECT_ATTRS}
    return ObjectSpec(
        object=data["object"], kind=kind,
        pose=ld.attempt(lambda: _matrix(doc, ("pose",), data["pose"]), np.eye(4)) if "pose" in data else np.eye(4),
        mass=float(data["mass"]) if "mass" in data else None,
        load=float(data.get("load", 0.0)),
        friction=friction,
        travel=float(data["travel"]) if "travel" in data else None,
        mesh=data.get("mesh"),
        extra=extra,
        source=source,
        origin=_source_map(ld, doc, ()),
    )


def _spec_key(spec: Spec) -> tuple[str, Any] | None:
    """What a spec is named by within a file (tasks, objects, standalone segments)."""
    if isinstance(spec, TaskSpec):
        return ("task", spec.task)
    if isinstance(spec, ObjectSpec):
        return ("object", spec.object)
    if isinstance(spec, SegmentSpec):
        return ("segment", spec.id)
    return None


_BUILDERS: dict[str, Callable[[_Load, _Doc, Path], Spec]] = {
    "task": _task,
    "segment": lambda ld, doc, path: _segment(ld, doc, (), doc.data, path),
    "object": _object,
}


def load_file(path: str | Path, vocabulary: ConditionVocabulary, *, allow_outside: bool = False) -> LoadedFile:
    """A file's specs and every file read for them. Every problem of the file is found
    before one SpecError is raised listing them all (file, line, field each). Files it
    references must lie in or below its folder unless ``allow_outside``.
    ``vocabulary``: the condition kinds a spec may name (``executive.vocabulary``)."""
    shown = Path(path)               # errors name the file as the user wrote it
    path = shown.resolve()
    ld = _Load(LoadedFile(path, [], [path]), vocabulary, path.parent, allow_outside)
    defined: dict[tuple[str, Any], int | None] = {}
    for doc in read_docs(shown):
        kind = ld.attempt(lambda doc=doc: _kind_or_error(doc), None)
        if kind is None:
            continue
        errors, blocking = _schema_errors(doc, kind, vocabulary)
        for e in errors:
            ld.add(e)
        if blocking:
            continue
        spec = _BUILDERS[kind](ld, doc, path)
        key = _spec_key(spec)
        line = doc.line(())
        if key in defined:
            ld.add(doc.err((), f"each {key[0]} once in a file",
                           problem=f"{key[0]} {key[1]!r} is defined twice in this file (also at line {defined[key]}); "
                                   "give one of them another name"))
            continue
        defined[key] = line
        ld.out.specs.append(spec)
    _raise_all(sorted(ld.errors, key=lambda e: (e.file != str(shown), e.file or "", e.line or 0)))
    out = ld.out
    for spec in out.specs:
        for seg in (spec.segments if isinstance(spec, TaskSpec) else
                    (spec,) if isinstance(spec, SegmentSpec) else ()):
            out.model_files += [mf.path for m in seg.model for mf in m.modelfile]
    return out


# ----------------------------------------------------------------------------- public API

def load_spec_file(path: str | Path, vocabulary: ConditionVocabulary, *, allow_outside: bool = False) -> list[Spec]:
    """All specs of one file (a task, a segment or an object; several if ``---``-separated).

    A task's ``segments:`` entries that are strings are segment files relative to the
    task file. Raises SpecError (file, line, field, what was expected) and returns nothing
    if anything in the file - or in a file it references - is wrong.
    """
    return list(load_file(path, vocabulary, allow_outside=allow_outside).specs)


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


def _check_phases_and_anchors(ld: _Load, doc: _Doc, data: dict, segments: list[SegmentSpec],
                              phase: PhaseSpec | None) -> None:
    """A model's ``phase`` names one of the task's phases; an ``anchor`` near/far needs the
    task's ``sequence_direction`` on the segment's object (SPEC-FORMAT additions)."""
    direction = data.get("sequence_direction") or {}
    n_phases = len(phase.bounds) if phase is not None else 0
    for i, seg in enumerate(segments):
        where = ("segments", i)
        for j, m in enumerate(seg.model):
            if m.phase is not None and m.phase > n_phases:
                have = f"the task has {n_phases} phase(s)" if n_phases else "the task has no phase:"
                ld.add(doc.err(where, "model phases within the task's phases",
                               problem=f"segment {seg.id:g}, model[{j}] has phase {m.phase} but {have}; "
                                       "give the task a phase: with enough bounds, or drop the model's phase"))
        if seg.anchor in ("near", "far") and direction.get("object") != seg.object:
            ld.add(doc.err(where, "a sequence_direction for the anchored object",
                           problem=f"segment {seg.id:g} has anchor: {seg.anchor} on object {seg.object!r}, "
                                   "which needs the task's sequence_direction: {object: "
                                   f"{seg.object}, principal_component: N}}"))
        if seg.anchor is not None and seg.object == WORLD_FRAME:
            ld.add(doc.err(where, "an anchor on a perceived object",
                           problem=f"segment {seg.id:g} is in the {WORLD_FRAME!r} frame, which has no anchor; "
                                   "drop anchor: or name the perceived object"))
    if direction and direction.get("object") not in (data["name"] if isinstance(data["name"], list)
                                                     else [data["name"]]):
        ld.add(doc.err(("sequence_direction", "object"), "one of the task's objects (name:)",
                       direction.get("object"),
                       problem=f"sequence_direction names object {direction.get('object')!r}, which is not in "
                               "the task's name: list; add it there"))
