"""Fuzz target 1: the spec parser (``knowledge.loader.load_spec_file`` on ``yamlfile``).

Cases start from real, valid specs (``knowledge/shipped/**/*.yaml``, the YAML examples of
the README and the docs, the PR2 files of ``../shared/data`` when present), then either

* **structure-aware**: parsed to data, mutated (keys dropped, added, renamed; values
  replaced by odd scalars, extreme numbers, unicode, empty or huge lists and strings, deep
  nesting; documents added or dropped) and dumped back as YAML; or
* **text-level**: characters flipped, YAML syntax spliced in (anchors, aliases and alias
  bombs, explicit tags, merge keys, NUL and control characters, ``"\\ud800"`` escapes,
  1,000-deep nesting, ``---`` documents, very long lines), model-file names replaced by
  long ones, ones with NUL or ``..``; and raw bytes (invalid UTF-8).

The property: loading the file (in a folder holding the seed's model and segment files)
returns specs or raises a user error; what loads also dumps back (``kb show``).
"""
from __future__ import annotations

import json
import re
import shutil
from functools import cache
from pathlib import Path
from typing import Any

import yaml
from hypothesis import strategies as st

from fuzz_common import (
    Target, encoded, file_names, mutated_bytes, mutated_data, mutated_text, outcome_of,
)

REPO = Path(__file__).resolve().parents[2]
SHIPPED = REPO / "knowledge" / "shipped"
PANCAKE = REPO.parent / "shared" / "data" / "robohow-pancake"
DOCS = (REPO / "README.md", *sorted((REPO / "docs").glob("*.md")))

#: Field names of the format (so added and renamed keys are often real ones).
KNOWN_KEYS = ("task", "name", "sequence", "segments", "plan", "stop", "abort", "cycles", "limits",
              "robot", "world", "initial_state", "phase", "bounds", "by", "sequence_direction", "id",
              "object", "kind", "attractor", "threshold", "model", "modeltype", "modelfile", "dt",
              "gmmtype", "gmmttype", "input", "output", "type", "dim", "primitive", "timeout",
              "parameters", "mass", "load", "friction", "static", "coulomb", "viscous",
              "stribeck_velocity", "travel", "pose", "mesh", "volume", "closing_contact", "all", "any",
              "attractor_reached", "force_above", "speed_below", "elapsed", "area_at_least",
              "stable_below", "position_past", "value", "axis", "for", "seconds", "times", "do",
              "retry", "timeout", "try_in_order", "repeat_until", "segment", "<<", "case", "gamma")

#: The "billion laughs" (nine levels of nine aliases).
ALIAS_BOMB = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n' + "".join(
    f"{c}: &{c} [*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p},*{p}]\n" for p, c in zip("abcdefgh", "bcdefghi"))

#: YAML syntax to splice into a spec.
SNIPPETS = (
    ALIAS_BOMB, "&a ", "*a ", "x: &a 1\ny: *a\n", "<<: {threshold: 1}\n", "<<: *a\n", "- &a [*a]\n",
    "!!float abc ", "!!int x ", "!!bool maybe ", "!!timestamp x ", "!!null x ", "!!str ", "!!seq ",
    "!!python/object:os.system x ", "!!python/object/apply:os.system ['true'] ", "!!binary aGk= ",
    "!!set {a: null} ", "!!omap [a: 1] ", "!custom 3 ", "!<tag:yaml.org,2002:str> x ", "!!merge ",
    "\x00", "\x07", "\x1b", "\x7f", "\x85", "\u2028", "\ufeff", "\t",
    '"\\ud800"', '"\\udfff x"', '"\\x00"', '"\\u0007"', '"\\U0010FFFF"', '"\\ud83d\\ude00"', "\ud800",
    "[" * 1000 + "]" * 1000, "{a: " * 1000 + "1" + "}" * 1000, "- " * 300 + "x\n",
    "x:\n" + "".join(" " * i + "- \n" for i in range(1, 400)),
    "---\n", "...\n", "--- !!map\n", "%YAML 1.1\n---\n", "%TAG !e! tag:example.com,2000:\n---\n",
    "--- |\n  text\n", "---\n" * 50,
    "x: " + "a" * 200_000 + "\n", "1e400", ".inf", "-.inf", ".nan", "9" * 5000, "0x" + "f" * 40,
    "1:2:3:4", "2001-12-14t21:59:43.10-05:00", "? [a, b]\n: c\n", "? {a: 1}\n: 2\n", "=: 1\n",
    "k: v\nk: w\n", "id: 1\n", "'unterminated", '"unterminated', "  bad: indent\n",
    "segments: [reach.yaml]\n", "segments: ['../x.yaml', '" + "s" * 300 + ".yaml']\n",
)

_NAME_FIELD = re.compile(r"(\bname:\s*)([^,}\n]+)")


@cache
def seeds() -> tuple[tuple[str, str, Path], ...]:
    """(label, text, folder of its model and segment files) of every real spec."""
    out = [(str(p.relative_to(REPO)), p.read_text(encoding="utf-8"), p.parent)
           for p in sorted(SHIPPED.rglob("*.yaml"))]
    for doc in DOCS:
        for i, m in enumerate(re.finditer(r"```yaml\n(.*?)```", doc.read_text(encoding="utf-8"), re.S)):
            out.append((f"{doc.name} example {i + 1}", m.group(1), SHIPPED / "examples"))
    if PANCAKE.is_dir():
        out += [(f"robohow-pancake/{p.parent.name}", p.read_text(encoding="utf-8"), p.parent)
                for p in sorted(PANCAKE.glob("*/constraints.yaml"))]
    return tuple(out)


@cache
def _parsed(text: str) -> list[Any]:
    return [d for d in yaml.safe_load_all(text) if d is not None]


def _dump(docs: Any) -> str | None:
    docs = docs if isinstance(docs, list) else [docs]
    try:
        return yaml.dump_all(docs, Dumper=yaml.SafeDumper, sort_keys=False, allow_unicode=True, width=100)
    except (RecursionError, yaml.YAMLError):
        return None


def _quoted(name: str) -> str:
    """A YAML double-quoted scalar of ``name`` (JSON escapes are YAML escapes)."""
    return json.dumps(name, ensure_ascii=False)


@st.composite
def renamed_files(draw, text: str) -> str:
    """One ``name:`` value (model files, objects) replaced by an odd file name."""
    spots = list(_NAME_FIELD.finditer(text))
    if not spots:
        return text
    m = draw(st.sampled_from(spots))
    new = draw(file_names(("masterGMM.txt", "forceGMM.txt", "masterDyn.gmm")))
    quoted = draw(st.sampled_from((_quoted(new), new)))
    return text[:m.start(2)] + quoted + text[m.end(2):]


@st.composite
def structure_case(draw) -> tuple[str, bytes]:
    label, text, _ = draw(st.sampled_from(seeds()))
    docs = draw(mutated_data(_parsed(text), KNOWN_KEYS, extra=file_names(("masterGMM.txt",))))
    dumped = _dump(docs)
    if dumped is None:                     # too deep for PyYAML's (recursive) emitter: say so as text
        dumped = text + "\nx: " + "[" * 150 + "]" * 150 + "\n"
    return label, encoded(dumped)


@st.composite
def text_case(draw) -> tuple[str, bytes]:
    label, text, _ = draw(st.sampled_from(seeds()))
    how = draw(st.sampled_from(("rename", "mutate", "both")))
    if how != "mutate":
        text = draw(renamed_files(text))
    if how != "rename":
        text = draw(mutated_text(text, SNIPPETS))
    data = encoded(text)
    if draw(st.integers(0, 4)) == 0:
        data = draw(mutated_bytes(data))
    return label, data


def cases() -> st.SearchStrategy[tuple[str, bytes]]:
    return st.one_of(structure_case(), text_case())


def _seed_folder(label: str) -> Path:
    return next(folder for name, _, folder in seeds() if name == label)


def write_case(case: tuple[str, bytes], folder: Path, name: str = "case.yaml") -> Path:
    """The case's spec file in ``folder``, beside copies of its seed's model and segment files."""
    label, data = case
    for p in _seed_folder(label).iterdir():
        if p.is_file():
            shutil.copyfile(p, folder / p.name)
    path = folder / name
    path.write_bytes(data)
    return path


def check(case: tuple[str, bytes], folder: Path) -> str:
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.dump import dump_spec_yaml
    from knowexec.knowledge.loader import load_spec_file

    path = write_case(case, folder)

    def load_and_dump() -> None:
        specs = load_spec_file(path, default_vocabulary())
        dump_spec_yaml(specs)

    return outcome_of(load_and_dump)


def describe(case: tuple[str, bytes]) -> str:
    label, data = case
    return f"seed {label}, {len(data)} bytes: {data[:1500]!r}"


def warm() -> None:
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    seeds()
    load_spec_file(SHIPPED / "drawer" / "drawer_opening.yaml", default_vocabulary())


TARGET = Target("spec", cases(), check, describe, warm)
