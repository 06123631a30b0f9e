"""The format documentation (docs/spec-format.md) covers what the vocabulary declares."""
import re
from dataclasses import fields
from pathlib import Path

import pytest

from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.spec import PLAN_KINDS

DOCS = Path(__file__).resolve().parents[1] / "docs"
SPEC = (DOCS / "spec-format.md").read_text()
VOCAB = default_vocabulary()


def _row(first_cell: str, text: str = SPEC) -> str:
    """The table row of ``text`` (docs/spec-format.md) whose first cell is ``first_cell``."""
    rows = [line for line in text.splitlines() if line.startswith(f"| {first_cell} |")]
    assert len(rows) == 1, f"docs/spec-format.md has {len(rows)} rows for {first_cell}"
    return rows[0]


def _leading_names(line: str) -> list[str]:
    """The backticked names a paragraph's first line starts with ("`open_drawer`, `close_drawer` (")."""
    m = re.match(r"((?:`\w+`(?:, | and )?)+)[ :(]", line)
    return re.findall(r"`(\w+)`", m.group(1)) if m else []


def _primitive_section(name: str) -> str:
    """The part of docs/spec-format.md about primitive ``name``: from the paragraph whose first
    line starts with its name (alone or in a list) to the next such paragraph of another
    primitive, or the next heading."""
    lines = SPEC.splitlines()
    heads = [i for i, line in enumerate(lines) if (i == 0 or not lines[i - 1].strip())
             and set(_leading_names(line)) & set(VOCAB.primitives)]
    mine = [i for i in heads if name in _leading_names(lines[i])]
    assert mine, f"docs/spec-format.md has no paragraph starting with `{name}`"
    end = next((i for i in range(mine[0] + 1, len(lines))
                if (i in heads and name not in _leading_names(lines[i])) or lines[i].startswith("## ")), len(lines))
    return "\n".join(lines[mine[0]:end])


@pytest.mark.parametrize("kind", sorted(VOCAB.conditions))
def test_every_condition_kind_and_argument_is_documented(kind):
    row = _row(f"`{kind}`")
    for arg in VOCAB.conditions[kind].args:
        if kind != "force_below":        # documented "as force_above"
            assert f"`{arg.name}`" in row, f"{kind}.{arg.name} is not in its docs row"


@pytest.mark.parametrize("kind", PLAN_KINDS)
def test_every_plan_node_is_documented(kind):
    assert any(line.startswith(f"| `{kind}") for line in SPEC.splitlines()), kind


@pytest.mark.parametrize("name", sorted(VOCAB.primitives))
def test_every_primitive_parameter_is_documented(name):
    cls = VOCAB.primitives[name]
    section = _primitive_section(name)
    inherited = [other for other in VOCAB.primitives if f"`{other}` (all its parameters" in section]
    for f in fields(cls.Parameters):
        if inherited and f"| `{f.name}` |" not in section:
            _row(f"`{f.name}`", _primitive_section(inherited[0]))
        else:
            _row(f"`{f.name}`", section)


def test_every_scene_and_robot_is_documented():
    for name in [*VOCAB.scenes, *VOCAB.robots]:
        assert f"`{name}`" in SPEC, name
