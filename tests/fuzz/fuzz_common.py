"""What every fuzz target shares: the oracle, the settings, and the generic strategies.

The oracle (issue 8, item 5) for every generated case:

* no exception but a user error (``USER_ERRORS``), whose message is printable text without
  a traceback;
* no partial write left behind (``partial_writes``: ``*.partial`` files, the hidden
  ``.NAME.xxxx.tmp`` / ``.old`` folders of an atomic write);
* no hang past ``CASE_SECONDS`` and no memory past ``MEMORY_MB`` (the tests bound the time
  with hypothesis' deadline; ``benchmarks/fuzz.py`` bounds both in a child process).

A target (``Target``) is a strategy of cases and a ``check(case, folder)`` that runs one case
in an empty folder and returns ``"ok"`` or ``"user error"`` (anything else raises). The
test modules (``test_fuzz_*.py``) run a few hundred cases derandomized; the benchmark runs
the same targets at scale.
"""
from __future__ import annotations

import copy
import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import timedelta
from pathlib import Path
from typing import Any

from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from knowexec.executive.errors import SetupError
from knowexec.knowledge.errors import KnowledgeError, SpecError

#: What a user can cause (DemonstrationError is a KnowledgeError).
USER_ERRORS: tuple[type[BaseException], ...] = (SpecError, KnowledgeError, SetupError)
CASE_SECONDS = 10.0
MEMORY_MB = 500

OK, USER_ERROR = "ok", "user error"


class PartialWrite(AssertionError):
    """A case left a partial write behind."""


def outcome_of(fn: Callable[[], Any]) -> str:
    """``"ok"`` if ``fn()`` returns, ``"user error"`` if it raises one of ``USER_ERRORS`` with a
    printable message; any other exception propagates (the oracle fails)."""
    try:
        fn()
    except USER_ERRORS as exc:
        text = str(exc)
        assert text.strip(), f"{type(exc).__name__} with an empty message"
        assert "Traceback" not in text, text
        return USER_ERROR
    return OK


def partial_writes(folder: Path) -> list[Path]:
    """What an interrupted or failed write leaves: ``*.partial`` files and the hidden
    ``.NAME.xxxxxxxx.tmp`` / ``.old`` folders of an atomic folder write."""
    left = []
    for p in folder.rglob("*"):
        name = p.name
        if name.endswith(".partial") or (name.startswith(".") and name.endswith((".tmp", ".old"))):
            left.append(p)
    return left


@dataclass(frozen=True)
class Target:
    """A fuzz target: its cases and the property every case must hold."""

    name: str
    cases: st.SearchStrategy
    check: Callable[[Any, Path], str]          # (case, empty folder) -> OK | USER_ERROR
    describe: Callable[[Any], str] = field(default=lambda case: repr(case)[:2000])
    warm: Callable[[], None] = field(default=lambda: None)   # imports, one-time set-up


def run_case(target: Target, case: Any, base: Path | None = None) -> str:
    """One case in a fresh folder (under ``base``), with the partial-write check."""
    with tempfile.TemporaryDirectory(prefix=f"fuzz-{target.name}-", dir=base) as d:
        folder = Path(d)
        result = target.check(case, folder)
        left = partial_writes(folder)
        if left:
            raise PartialWrite(f"partial writes left behind: {[str(p.relative_to(folder)) for p in left]}")
    return result


def fast(max_examples: int) -> settings:
    """Settings of the fast subset: reproducible (derandomized), a few hundred cases in all,
    the oracle's 10 s as the deadline."""
    return settings(max_examples=max_examples, derandomize=True, database=None,
                    deadline=timedelta(seconds=CASE_SECONDS), print_blob=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.filter_too_much, HealthCheck.large_base_example])


# ----------------------------------------------------------------------------- values

EXTREME_NUMBERS = (0, -0.0, 1, -1, 0.5, 1e308, -1e308, 1.7976931348623157e308, 5e-324, 1e-300,
                   2 ** 31, 2 ** 53 + 1, 2 ** 63 - 1, 2 ** 63, -2 ** 63, 2 ** 64, 10 ** 30, -10 ** 30,
                   math.nan, math.inf, -math.inf)

ODD_STRINGS = ("", " ", "\t", "\x00", "a\x00b", "\x07", "\x1b[31m", "\x7f", "\x85", "\ufeff", "\u202e",
               "\ud800", "\udfff", "é" * 300, "👍" * 10, "../../etc/passwd", "*", "&a", "!!float", "null",
               "~", "yes", "no", "on", "1e3", "0x1F", "0o17", "1:30", "1_000", "2024-01-01", ".inf",
               ".nan", "<<", "---", "...", "%YAML 1.1", "a b", "- x", "{a: 1}", "[1, 2]", "'", '"',
               "#", "@", "`", "|", ">", "x" * 5000)


def odd_strings() -> st.SearchStrategy[str]:
    """Strings that trip parsers: empty, control characters, surrogates, YAML words, long."""
    return st.one_of(st.sampled_from(ODD_STRINGS), st.text(max_size=30),
                     st.text(alphabet=st.characters(codec="utf-8"), max_size=30))


def extreme_numbers() -> st.SearchStrategy[int | float]:
    return st.one_of(st.sampled_from(EXTREME_NUMBERS), st.floats(), st.integers(),
                     st.floats(-1e3, 1e3))


def scalars() -> st.SearchStrategy[Any]:
    return st.one_of(st.none(), st.booleans(), extreme_numbers(), odd_strings())


def keys() -> st.SearchStrategy[Any]:
    """Mapping keys: mostly texts, some numbers, null, booleans."""
    return st.one_of(odd_strings(), st.sampled_from((0, 1, 2.5, None, True, False, -1)))


def small_values() -> st.SearchStrategy[Any]:
    """Nested lists and mappings of scalars, a few levels deep."""
    return st.recursive(scalars(), lambda inner: st.lists(inner, max_size=4)
                        | st.dictionaries(keys(), inner, max_size=4), max_leaves=12)


def nested(value: Any, depth: int, kind: str) -> Any:
    """``value`` wrapped in ``depth`` lists (``kind`` "list") or one-key mappings ("dict")."""
    for _ in range(depth):
        value = [value] if kind == "list" else {"a": value}
    return value


def huge_values() -> st.SearchStrategy[Any]:
    """Big in size (not in memory of the generator): long lists and strings, deep nesting."""
    return st.one_of(
        st.integers(1_000, 40_000).map(lambda n: [1.5] * n),
        st.integers(1_000, 20_000).map(lambda n: {f"k{i}": i for i in range(n)}),
        st.integers(10_000, 300_000).map(lambda n: "a" * n),
        st.tuples(st.integers(50, 140), st.sampled_from(("list", "dict"))).map(lambda t: nested(1, *t)),
    )


def values() -> st.SearchStrategy[Any]:
    """Any replacement value: odd scalars, small structures, empty ones, big ones."""
    return st.one_of(scalars(), small_values(), st.sampled_from(([], {}, [[]], [{}], "")), huge_values())


# ----------------------------------------------------------------------------- structure mutation

PathKey = tuple[Any, ...]


def paths_of(data: Any, prefix: PathKey = (), limit: int = 2000) -> list[PathKey]:
    """Every path to a node of ``data`` (the root is ``()``), at most ``limit``."""
    out = [prefix]
    stack = [(prefix, data)]
    while stack and len(out) < limit:
        p, node = stack.pop()
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for k, v in items:
            out.append(p + (k,))
            stack.append((p + (k,), v))
    return out[:limit]


def get(data: Any, p: PathKey) -> Any:
    for k in p:
        data = data[k]
    return data


def _set(data: Any, p: PathKey, value: Any) -> Any:
    """``data`` with the node at ``p`` replaced (the root if ``p`` is empty)."""
    if not p:
        return value
    get(data, p[:-1])[p[-1]] = value
    return data


def _drop(draw, data: Any, p: PathKey) -> Any:
    if not p:
        return {}
    parent = get(data, p[:-1])
    del parent[p[-1]]
    return data


def _replace(draw, data: Any, p: PathKey, extra: st.SearchStrategy | None = None) -> Any:
    return _set(data, p, draw(values() if extra is None else st.one_of(values(), extra)))


def _swap_type(draw, data: Any, p: PathKey) -> Any:
    """The same value in another type: text, a one-item list, a mapping, a number."""
    v = get(data, p)
    options = [str(v), [v], {"value": v}, 1, None, True]
    return _set(data, p, draw(st.sampled_from(options)))


def _add_key(draw, data: Any, p: PathKey, known: tuple[str, ...]) -> Any:
    node = get(data, p)
    if isinstance(node, dict):
        node[draw(st.one_of(st.sampled_from(known), keys()))] = draw(values())
    elif isinstance(node, list):
        node.insert(draw(st.integers(0, len(node))), draw(st.one_of(values(), st.just(copy.deepcopy(node)))))
    return data


def _rename_key(draw, data: Any, p: PathKey, known: tuple[str, ...]) -> Any:
    node = get(data, p)
    if isinstance(node, dict) and node:
        old = draw(st.sampled_from(sorted(node, key=repr)))
        if isinstance(old, str) and old:
            typo = st.sampled_from((old[:-1], old + "s", old.upper(), old.replace("_", "-"), " " + old))
        else:
            typo = st.sampled_from(("x",))
        new = draw(st.one_of(typo, st.sampled_from(known), keys()))
        node[new] = node.pop(old)
    return data


def _rekey(draw, data: Any, p: PathKey, known: tuple[str, ...]) -> Any:
    """A key replaced by another, with another value (an unknown condition kind with a list)."""
    node = get(data, p)
    if isinstance(node, dict) and node:
        del node[draw(st.sampled_from(sorted(node, key=repr)))]
        node[draw(st.one_of(st.sampled_from(known), keys()))] = draw(values())
    return data


def _duplicate(draw, data: Any, p: PathKey) -> Any:
    """A list item twice (duplicate ids, names), or a mapping as a list of itself."""
    node = get(data, p)
    if isinstance(node, list) and node:
        node.append(copy.deepcopy(draw(st.sampled_from(node))))
        return data
    return _set(data, p, [node, copy.deepcopy(node)])


def _deepen(draw, data: Any, p: PathKey) -> Any:
    return _set(data, p, nested(get(data, p), draw(st.integers(1, 140)), draw(st.sampled_from(("list", "dict")))))


@st.composite
def mutated_data(draw, data: Any, known: tuple[str, ...] = (), most: int = 3,
                 extra: st.SearchStrategy | None = None) -> Any:
    """``data`` (parsed from a real, valid file) with 1..``most`` structural mutations: keys
    dropped, added (``known`` names among others), renamed; values replaced (by ``values()``
    or ``extra``), retyped, duplicated, nested deeper."""
    data = copy.deepcopy(data)
    for _ in range(draw(st.integers(1, most))):
        p = draw(st.sampled_from(paths_of(data)))
        op = draw(st.sampled_from(("drop", "replace", "swap", "add", "rename", "rekey", "duplicate",
                                        "deepen")))
        if op == "drop":
            data = _drop(draw, data, p)
        elif op == "replace":
            data = _replace(draw, data, p, extra)
        elif op == "swap":
            data = _swap_type(draw, data, p)
        elif op == "add":
            data = _add_key(draw, data, p, known)
        elif op == "rename":
            data = _rename_key(draw, data, p, known)
        elif op == "rekey":
            data = _rekey(draw, data, p, known)
        elif op == "duplicate":
            data = _duplicate(draw, data, p)
        else:
            data = _deepen(draw, data, p)
    return data


# ----------------------------------------------------------------------------- text mutation

#: Characters that mean something to YAML, CSV or JSON (and some that mean trouble).
SYNTAX_CHARS = ":-[]{},\"'#&*!|>%@`?\n\r\t ;\\\x00\x1b\x7f\u2028\ufeff"


@st.composite
def flipped(draw, text: str) -> str:
    """One character replaced, deleted or inserted, at a random place."""
    if not text:
        return draw(st.sampled_from(SYNTAX_CHARS))
    i = draw(st.integers(0, len(text) - 1))
    c = draw(st.one_of(st.sampled_from(SYNTAX_CHARS), st.characters()))
    how = draw(st.sampled_from(("replace", "delete", "insert")))
    if how == "replace":
        return text[:i] + c + text[i + 1:]
    if how == "delete":
        return text[:i] + text[i + 1:]
    return text[:i] + c + text[i:]


@st.composite
def spliced(draw, text: str, snippets: tuple[str, ...]) -> str:
    """A snippet inserted at a line start (or anywhere), or a slice cut, doubled or truncated."""
    how = draw(st.sampled_from(("line", "anywhere", "cut", "double", "truncate")))
    n = len(text)
    if how in ("line", "anywhere"):
        snippet = draw(st.sampled_from(snippets))
        if how == "line":
            starts = [0] + [i + 1 for i, ch in enumerate(text) if ch == "\n"]
            i = draw(st.sampled_from(starts))
        else:
            i = draw(st.integers(0, n))
        return text[:i] + snippet + text[i:]
    i = draw(st.integers(0, n))
    j = draw(st.integers(i, n))
    if how == "cut":
        return text[:i] + text[j:]
    if how == "double":
        return text[:j] + text[i:j] + text[j:]
    return text[:i]


@st.composite
def mutated_text(draw, text: str, snippets: tuple[str, ...], most: int = 3) -> str:
    """``text`` with 1..``most`` character flips or snippet splices."""
    for _ in range(draw(st.integers(1, most))):
        text = draw(st.one_of(flipped(text), spliced(text, snippets)))
    return text


def encoded(text: str) -> bytes:
    """UTF-8 bytes of ``text``; lone surrogates become the (invalid) bytes they would be."""
    return text.encode("utf-8", "surrogatepass")


@st.composite
def mutated_bytes(draw, data: bytes) -> bytes:
    """``data`` with a few raw bytes inserted or overwritten (invalid UTF-8, BOMs, NULs)."""
    junk = draw(st.one_of(st.binary(min_size=1, max_size=6),
                          st.sampled_from((b"\xff", b"\xfe\xff", b"\xef\xbb\xbf", b"\x00", b"\xc3", b"\xed\xa0\x80"))))
    i = draw(st.integers(0, len(data)))
    if draw(st.booleans()):
        return data[:i] + junk + data[i:]
    return data[:i] + junk + data[i + len(junk):]


#: File names a spec or a command line may give: long, NUL, parent folders, absolute, odd.
ODD_FILE_NAMES = ("a" * 300 + ".txt", "é" * 200 + ".txt", "x/" * 600 + "m.txt", "m\x00.txt", "..",
                  "../m.txt", "../../../../etc/passwd", "/etc/passwd", "/dev/zero", "/proc/self/mem",
                  "sub/../../m.txt", ".", "", " ", "-", "--help", "~/m.txt", "m.txt/", "m\nx.txt",
                  "\ud800.txt", "CON", "*.txt", "m.txt;rm -rf x", "%2e%2e/m.txt", "file:///etc/passwd")


def file_names(valid: tuple[str, ...] = ()) -> st.SearchStrategy[str]:
    return st.one_of(st.sampled_from(ODD_FILE_NAMES + valid), st.text(max_size=20))
