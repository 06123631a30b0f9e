"""Reading spec files as YAML, safely and with the line of every field; writing them back.

A spec file is hostile until read: it may be huge, nest a thousand levels, expand aliases
into gigabytes ("billion laughs"), carry tags that construct other types, control
characters or unpaired surrogates. ``read_docs`` refuses each of these by name, with its
line, before anything is built:

* a regular file of at most ``MAX_BYTES``, with at most ``MAX_NODES`` YAML values and
  ``MAX_DEPTH`` levels of nesting (checked on the parser's events, which PyYAML produces
  without recursion; the data is built from them in the same pass, without recursion);
* no anchors or aliases (``&name``, ``*name``) and no merge keys (``<<``): write the
  values out;
* explicit tags only for the plain types (``!!str``, ``!!int``, ``!!float``, ``!!bool``,
  ``!!null``, ``!!seq``, ``!!map``), each on its kind of node (``!!seq abc`` is an error),
  and a value its tag cannot read (``!!float abc``) is an error, not a crash;
* no control characters (but tab, newline, carriage return) and no unpaired surrogates,
  in the text or in an escaped string;
* every number finite (``.inf``, ``.nan``, ``1e400`` are refused: no field takes them) and
  every whole number within ±2**63;
* dates read as text (no implicit timestamps); ``1e-3`` reads as a number (YAML 1.2 style).

The result is a list of ``Doc``: the plain data of each ``---`` document and the 1-based
line of every path in it, so later checks can point at lines.
"""
from __future__ import annotations

import math
import re
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .errors import SpecError

MAX_BYTES = 1 << 20        # a spec file is at most 1 MiB (the PR2 ones are ~2 kB)
MAX_DEPTH = 100            # levels of nesting (a deep plan tree needs ~40)
MAX_NODES = 20_000         # YAML values, lists, mappings and documents (Table 2.3 has ~150): PyYAML
                           # reads ~20,000 a second, so a file within MAX_BYTES still reads in ~1 s
_INT_LIMIT = 2 ** 63

PathKey = tuple[str | int, ...]

_TAG = "tag:yaml.org,2002:"
PLAIN_TAGS = frozenset(_TAG + t for t in ("str", "int", "float", "bool", "null", "seq", "map"))

#: Characters a spec may not hold: C0 controls but tab, LF, CR; DEL and C1 controls; surrogates.
_BAD_CHAR = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\ud800-\udfff]")
_CHAR_NAMES = {0: "NUL", 7: "BEL", 8: "BS", 0x1b: "ESC", 0x7f: "DEL"}


class _Loader(yaml.SafeLoader):
    """SafeLoader with the plain scalars of YAML 1.2's core schema: ``1e-3`` is a float,
    ``010`` is ten (not YAML 1.1's octal eight), ``1:30`` and ``1_000`` are text (not YAML
    1.1's 90 and 1000), ``yes``/``no``/``on``/``off`` are text (only ``true``/``false`` are
    booleans), dates are text."""


_INT_RE = re.compile(r"^(?:[-+]?[0-9]+|0o[0-7]+|0x[0-9a-fA-F]+)$")
_FLOAT_RE = re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?"
                       r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$")
_BOOL_RE = re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$")
_Loader.yaml_implicit_resolvers = {              # YAML 1.1's int, float, bool, timestamp resolvers out
    k: [(tag, rx) for tag, rx in v if tag not in {_TAG + t for t in ("int", "float", "bool", "timestamp")}]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver(_TAG + "bool", _BOOL_RE, list("tTfF"))
_Loader.add_implicit_resolver(_TAG + "int", _INT_RE, list("-+0123456789"))
_Loader.add_implicit_resolver(_TAG + "float", _FLOAT_RE, list("-+0123456789."))


def _core_int(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> int:
    text = loader.construct_scalar(node)
    if not _INT_RE.match(text):
        raise ValueError(text)
    return int(text[2:], 8) if text.startswith("0o") else int(text[2:], 16) if text.startswith("0x") else int(text)


def _core_float(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> float:
    text = loader.construct_scalar(node)
    if not (_FLOAT_RE.match(text) or _INT_RE.match(text) and not text.startswith(("0o", "0x"))):
        raise ValueError(text)
    return float(text.lower().replace(".inf", "inf").replace(".nan", "nan"))


def _core_bool(loader: yaml.SafeLoader, node: yaml.ScalarNode) -> bool:
    text = loader.construct_scalar(node)
    if not _BOOL_RE.match(text):
        raise ValueError(text)
    return text.lower() == "true"


_Loader.add_constructor(_TAG + "int", _core_int)
_Loader.add_constructor(_TAG + "float", _core_float)
_Loader.add_constructor(_TAG + "bool", _core_bool)


class Dumper(yaml.SafeDumper):
    """SafeDumper that quotes what ``_Loader`` would read back as a number; flow style for
    lists and mappings of scalars."""


Dumper.add_implicit_resolver(_TAG + "float", _FLOAT_RE, list("-+0123456789."))


def _scalar(x: Any) -> bool:
    return not isinstance(x, (list, tuple, dict))


def _represent_list(dumper: yaml.SafeDumper, data: list) -> yaml.Node:
    return dumper.represent_sequence(_TAG + "seq", data, flow_style=all(_scalar(x) for x in data))


def _represent_dict(dumper: yaml.SafeDumper, data: dict) -> yaml.Node:
    flow = all(_scalar(v) for v in data.values()) or not data
    return dumper.represent_mapping(_TAG + "map", data.items(), flow_style=flow)


Dumper.add_representer(list, _represent_list)
Dumper.add_representer(tuple, _represent_list)
Dumper.add_representer(dict, _represent_dict)


def dump_all(documents: list[Any]) -> str:
    """YAML text of ``documents`` (``---``-separated) that ``read_docs`` reads back equal."""
    return yaml.dump_all(documents, Dumper=Dumper, sort_keys=False, allow_unicode=True, width=100,
                         default_flow_style=False)


@dataclass(frozen=True)
class Doc:
    """One YAML document: its data and the 1-based line of every path in it."""

    path: Path
    data: Any
    lines: dict[PathKey, int]
    index: int = 0

    def line(self, p: PathKey) -> int | None:
        """Line of ``p``, or of its nearest ancestor that has one."""
        p = tuple(p)
        while p not in self.lines and p:
            p = p[:-1]
        return self.lines.get(p)

    def err(self, p: PathKey, expected: str, got: Any = ..., **kw: Any) -> SpecError:
        args = () if got is ... else (got,)
        return SpecError(self.path, self.line(p), fmt_path(p) or None, expected, *args, **kw)


def fmt_path(p: PathKey) -> str:
    """``('segments', 0, 'threshold')`` -> ``segments[0].threshold``."""
    out = ""
    for part in p:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def bad_character(text: str) -> str | None:
    """Why ``text`` holds a character a spec may not (None if it holds none)."""
    m = _BAD_CHAR.search(text)
    if m is None:
        return None
    code = ord(m.group())
    if 0xD800 <= code <= 0xDFFF:
        return f"an unpaired surrogate U+{code:04X}"
    return f"the control character U+{code:04X}" + (f" ({_CHAR_NAMES[code]})" if code in _CHAR_NAMES else "")


def _line_of(text: str, index: int) -> int:
    return text.count("\n", 0, index) + 1


def _read_text(path: Path) -> str:
    try:
        st = path.stat()
        if not stat.S_ISREG(st.st_mode):       # a device (/dev/zero), a FIFO, a folder: never read
            raise SpecError(path, None, None, "a spec file", problem="not a regular file")
        if st.st_size > MAX_BYTES:
            raise SpecError(path, None, None, "a spec file", problem=f"the file is {st.st_size:,} bytes; a spec "
                                                                      f"file is at most {MAX_BYTES:,} bytes")
        with open(path, "rb") as f:
            data = f.read(MAX_BYTES + 1)        # the file may grow after stat
        if len(data) > MAX_BYTES:
            raise SpecError(path, None, None, "a spec file", problem=f"the file is over {MAX_BYTES:,} bytes; a "
                                                                      f"spec file is at most {MAX_BYTES:,} bytes")
        return data.decode("utf-8")
    except FileNotFoundError:
        raise SpecError(path, None, None, "an existing file", problem="file not found") from None
    except UnicodeDecodeError as exc:
        raise SpecError(path, None, None, "a UTF-8 text file",
                        problem=f"not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except (OSError, ValueError) as exc:     # ValueError: a NUL in the file name
        raise SpecError(path, None, None, "a readable file", problem=f"cannot read: {exc}") from None


def _scalar_value(loader: _Loader, node: yaml.ScalarNode, p: PathKey, file: Path) -> Any:
    line = node.start_mark.line + 1
    where = fmt_path(p) or None
    tag = node.tag[len(_TAG):] if node.tag.startswith(_TAG) else node.tag
    if node.tag in (_TAG + "seq", _TAG + "map"):   # their constructors would give an empty list or mapping
        raise SpecError(file, line, where, f"a {tag}", problem=f"{node.value!r} is a plain value, not a {tag}")
    try:
        value = loader.construct_object(node)
    except (ValueError, KeyError, TypeError, yaml.YAMLError):
        raise SpecError(file, line, where, f"a {tag}", problem=f"{node.value!r} cannot be read as a {tag}") from None
    if isinstance(value, str):
        bad = bad_character(value)
        if bad:
            raise SpecError(file, line, where, "text", problem=f"the text holds {bad}")
    elif isinstance(value, float) and not math.isfinite(value):
        raise SpecError(file, line, where, "a finite number", value)
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) >= _INT_LIMIT:
        raise SpecError(file, line, where, "a number of sensible size", problem=f"{node.value} is out of range")
    return value


@dataclass
class _Open:
    """A list or mapping being built: its path, and (mappings) the key waiting for its value."""

    value: list | dict
    path: PathKey
    key: Any = None
    has_key: bool = False


class _Reader:
    """Plain data and line marks of each document, built from the parser's events in one
    pass without recursion, refusing what a spec may not hold as soon as it is seen."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.loader = _Loader(text)
        self.events = 0

    def docs(self) -> list[Doc]:
        out: list[Doc] = []
        loader = self.loader
        try:
            loader.get_event()                                    # StreamStart
            while not loader.check_event(yaml.StreamEndEvent):
                self._next()                                      # DocumentStart
                lines: dict[PathKey, int] = {}
                data = self._document(lines)
                self._next()                                      # DocumentEnd
                if data is not None:
                    out.append(Doc(self.path, data, lines, len(out)))
        finally:
            loader.dispose()
        return out

    def _next(self) -> yaml.Event:
        self.events += 1
        if self.events > MAX_NODES:
            event = self.loader.peek_event()
            raise SpecError(self.path, event.start_mark.line + 1, None, f"at most {MAX_NODES:,} YAML values",
                            problem=f"the file holds more than {MAX_NODES:,} YAML values, lists, mappings and "
                                    "documents; a spec is far smaller (put large data in a model file)")
        return self.loader.get_event()

    def _refuse(self, event: yaml.Event, p: PathKey) -> None:
        """Aliases, anchors, tags other than the plain ones, a tag of another kind of node."""
        line, where = event.start_mark.line + 1, fmt_path(p) or None
        if isinstance(event, yaml.AliasEvent):
            raise SpecError(self.path, line, where, "plain values",
                            problem=f"YAML aliases (*{event.anchor}) are not supported; write the value out")
        if event.anchor is not None:
            raise SpecError(self.path, line, where, "plain values",
                            problem=f"YAML anchors (&{event.anchor}) are not supported; write the value out")
        tag = event.tag
        if tag is None or tag == "!":
            return
        shown = "!!" + tag[len(_TAG):] if tag.startswith(_TAG) else tag
        if tag not in PLAIN_TAGS:
            raise SpecError(self.path, line, where, "plain values", problem=f"the YAML tag {shown} is not supported "
                                                                            "(only !!str, !!int, !!float, !!bool, !!null)")
        kind = (_TAG + "seq" if isinstance(event, yaml.SequenceStartEvent) else
                _TAG + "map" if isinstance(event, yaml.MappingStartEvent) else None)
        if kind is not None and tag != kind:
            raise SpecError(self.path, line, where, "plain values",
                            problem=f"the YAML tag {shown} is on a {'list' if kind.endswith('seq') else 'mapping'}")

    def _scalar(self, event: yaml.ScalarEvent, p: PathKey) -> Any:
        tag = event.tag
        if tag is None or tag == "!":
            tag = self.loader.resolve(yaml.ScalarNode, event.value, event.implicit)
        node = yaml.ScalarNode(tag, event.value, event.start_mark, event.end_mark, style=event.style)
        return _scalar_value(self.loader, node, p, self.path), tag

    def _document(self, lines: dict[PathKey, int]) -> Any:
        """The plain data of one document (None if it is empty)."""
        stack: list[_Open] = []
        root: Any = None
        while True:
            event = self._next()
            top = stack[-1] if stack else None
            if isinstance(event, yaml.CollectionEndEvent):
                done = stack.pop()
                if not stack:
                    return done.value
                continue
            line = event.start_mark.line + 1
            # where this node goes: a list item, a mapping key, a mapping value, the root
            if top is None:
                p: PathKey = ()
                lines[()] = line
            elif isinstance(top.value, list):
                p = top.path + (len(top.value),)
                lines[p] = line
            elif not top.has_key:                              # a key
                p = top.path
                self._refuse(event, p)
                if not isinstance(event, yaml.ScalarEvent):
                    raise SpecError(self.path, line, fmt_path(p) or None, "a plain key",
                                    problem="a mapping key must be a plain value, not a list or mapping")
                key, tag = self._scalar(event, p)
                if tag == _TAG + "merge":
                    raise SpecError(self.path, line, fmt_path(p) or None, "plain keys",
                                    problem="YAML merge keys (<<) are not supported; write the keys out")
                if key in top.value:
                    raise SpecError(self.path, line, fmt_path(p + (key,)), "each key once",
                                    problem=f"duplicate key {key!r} (first at line {lines[p + (key,)]})")
                lines[p + (key,)] = line
                top.key, top.has_key = key, True
                continue
            else:                                              # the value of top.key
                p = top.path + (top.key,)
            self._refuse(event, p)
            if isinstance(event, yaml.ScalarEvent):
                value, _ = self._scalar(event, p)
            else:
                value = [] if isinstance(event, yaml.SequenceStartEvent) else {}
                if len(stack) >= MAX_DEPTH:
                    raise SpecError(self.path, line, None, f"at most {MAX_DEPTH} levels of nesting",
                                    problem=f"the file nests deeper than {MAX_DEPTH} levels")
            if top is None:
                root = value
            elif isinstance(top.value, list):
                top.value.append(value)
            else:
                top.value[top.key] = value
                top.has_key = False
            if isinstance(event, yaml.CollectionStartEvent):
                stack.append(_Open(value, p))
            elif top is None:
                return root


def read_docs(path: Path) -> list[Doc]:
    """All YAML documents of ``path`` with line marks; SpecError for anything unsafe or not YAML."""
    text = _read_text(path)
    bad = bad_character(text)
    if bad:
        index = _BAD_CHAR.search(text).start()
        raise SpecError(path, _line_of(text, index), None, "text", problem=f"the file holds {bad}")
    try:
        docs = _Reader(path, text).docs()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        what = " ".join(x for x in (exc.context, exc.problem) if x)
        raise SpecError(path, line, None, "valid YAML", problem=f"YAML syntax error: {what}") from None
    except yaml.YAMLError as exc:
        raise SpecError(path, None, None, "valid YAML", problem=f"YAML error: {exc}") from None
    if not docs:
        raise SpecError(path, 1, None, "a task, segment or object spec", problem="the file holds no spec")
    return docs
