"""Reading spec files as YAML, safely and with the line of every field; writing them back.

A spec file is hostile until read: it may be huge, nest a thousand levels, expand aliases
into gigabytes ("billion laughs"), carry tags that construct other types, control
characters or unpaired surrogates. ``read_docs`` refuses each of these by name, with its
line, before anything is built:

* at most ``MAX_BYTES`` per file and ``MAX_DEPTH`` levels of nesting (checked on the
  parser's events, which PyYAML produces without recursion, before the recursive composer
  runs);
* no anchors or aliases (``&name``, ``*name``) and no merge keys (``<<``): write the
  values out;
* explicit tags only for the plain types (``!!str``, ``!!int``, ``!!float``, ``!!bool``,
  ``!!null``, ``!!seq``, ``!!map``), and a value their tag cannot read (``!!float abc``) is
  an error, not a crash;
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
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from .errors import SpecError

MAX_BYTES = 1 << 20        # a spec file is at most 1 MiB (the PR2 ones are ~2 kB)
MAX_DEPTH = 100            # levels of nesting (a deep plan tree needs ~40)
_INT_LIMIT = 2 ** 63

PathKey = tuple[str | int, ...]

_TAG = "tag:yaml.org,2002:"
PLAIN_TAGS = frozenset(_TAG + t for t in ("str", "int", "float", "bool", "null", "seq", "map"))

#: Characters a spec may not hold: C0 controls but tab, LF, CR; DEL and C1 controls; surrogates.
_BAD_CHAR = re.compile("[\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\ud800-\udfff]")
_CHAR_NAMES = {0: "NUL", 7: "BEL", 8: "BS", 0x1b: "ESC", 0x7f: "DEL"}


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-3`` / ``2E5`` as floats and dates as text."""


_FLOAT_RE = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")
_Loader.add_implicit_resolver(_TAG + "float", _FLOAT_RE, list("-+0123456789."))
_Loader.yaml_implicit_resolvers = {              # no implicit timestamps: a date is a text
    k: [(tag, rx) for tag, rx in v if tag != _TAG + "timestamp"]
    for k, v in _Loader.yaml_implicit_resolvers.items()}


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
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise SpecError(path, None, None, "a spec file", problem=f"the file is {size:,} bytes; a spec file "
                                                                       f"is at most {MAX_BYTES:,} bytes")
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SpecError(path, None, None, "an existing file", problem="file not found") from None
    except UnicodeDecodeError as exc:
        raise SpecError(path, None, None, "a UTF-8 text file",
                        problem=f"not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except (OSError, ValueError) as exc:     # ValueError: a NUL in the file name
        raise SpecError(path, None, None, "a readable file", problem=f"cannot read: {exc}") from None


def _check_events(path: Path, text: str, loader_cls: type) -> None:
    """Refuse deep nesting, anchors/aliases and non-plain tags on the parser's events."""
    depth = 0
    for event in yaml.parse(text, Loader=loader_cls):
        line = event.start_mark.line + 1
        if isinstance(event, yaml.AliasEvent):
            raise SpecError(path, line, None, "plain values", problem=f"YAML aliases (*{event.anchor}) are not "
                                                                       "supported; write the value out")
        if isinstance(event, yaml.NodeEvent) and event.anchor is not None:
            raise SpecError(path, line, None, "plain values", problem=f"YAML anchors (&{event.anchor}) are not "
                                                                       "supported; write the value out")
        tag = getattr(event, "tag", None)
        if tag is not None and tag not in PLAIN_TAGS and isinstance(event, yaml.NodeEvent):
            shown = "!!" + tag[len(_TAG):] if tag.startswith(_TAG) else tag
            raise SpecError(path, line, None, "plain values", problem=f"the YAML tag {shown} is not supported "
                                                                       "(only !!str, !!int, !!float, !!bool, !!null)")
        if isinstance(event, yaml.CollectionStartEvent):
            depth += 1
            if depth > MAX_DEPTH:
                raise SpecError(path, line, None, f"at most {MAX_DEPTH} levels of nesting",
                                problem=f"the file nests deeper than {MAX_DEPTH} levels")
        elif isinstance(event, yaml.CollectionEndEvent):
            depth -= 1


def _scalar_value(loader: _Loader, node: yaml.ScalarNode, p: PathKey, file: Path) -> Any:
    line = node.start_mark.line + 1
    where = fmt_path(p) or None
    try:
        value = loader.construct_object(node)
    except (ValueError, KeyError, TypeError, yaml.YAMLError):
        tag = node.tag[len(_TAG):] if node.tag.startswith(_TAG) else node.tag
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


def _build(loader: _Loader, node: yaml.Node, p: PathKey, lines: dict[PathKey, int], file: Path) -> Any:
    """Plain data from a composed node, recording the line of every path."""
    if isinstance(node, yaml.ScalarNode):
        return _scalar_value(loader, node, p, file)
    if isinstance(node, yaml.SequenceNode):
        out = []
        for i, child in enumerate(node.value):
            lines[p + (i,)] = child.start_mark.line + 1
            out.append(_build(loader, child, p + (i,), lines, file))
        return out
    result: dict[Any, Any] = {}
    for knode, vnode in node.value:
        line = knode.start_mark.line + 1
        if knode.tag == _TAG + "merge":
            raise SpecError(file, line, fmt_path(p) or None, "plain keys",
                            problem="YAML merge keys (<<) are not supported; write the keys out")
        if not isinstance(knode, yaml.ScalarNode):
            raise SpecError(file, line, fmt_path(p) or None, "a plain key",
                            problem="a mapping key must be a plain value, not a list or mapping")
        key = _scalar_value(loader, knode, p, file)
        if key in result:
            raise SpecError(file, line, fmt_path(p + (key,)), "each key once",
                            problem=f"duplicate key {key!r} (first at line {lines[p + (key,)]})")
        lines[p + (key,)] = line
        result[key] = _build(loader, vnode, p + (key,), lines, file)
    return result


def read_docs(path: Path) -> list[Doc]:
    """All YAML documents of ``path`` with line marks; SpecError for anything unsafe or not YAML."""
    text = _read_text(path)
    bad = bad_character(text)
    if bad:
        index = _BAD_CHAR.search(text).start()
        raise SpecError(path, _line_of(text, index), None, "text", problem=f"the file holds {bad}")
    docs: list[Doc] = []
    try:
        _check_events(path, text, _Loader)
        loader = _Loader(text)
        try:
            while loader.check_node():
                node = loader.get_node()
                lines: dict[PathKey, int] = {(): node.start_mark.line + 1}
                data = _build(loader, node, (), lines, path)
                if data is not None:
                    docs.append(Doc(path, data, lines, len(docs)))
        finally:
            loader.dispose()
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
