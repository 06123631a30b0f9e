"""The format documentation (docs/spec-format.md) covers what the vocabulary declares."""
from dataclasses import fields
from pathlib import Path

import pytest

from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.spec import PLAN_KINDS

DOCS = Path(__file__).resolve().parents[1] / "docs"
SPEC = (DOCS / "spec-format.md").read_text()
VOCAB = default_vocabulary()


def _row(first_cell: str) -> str:
    """The table row of docs/spec-format.md whose first cell is ``first_cell``."""
    rows = [line for line in SPEC.splitlines() if line.startswith(f"| {first_cell} |")]
    assert len(rows) == 1, f"docs/spec-format.md has {len(rows)} rows for {first_cell}"
    return rows[0]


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
    assert f"`{name}`" in SPEC
    for f in fields(cls.Parameters):
        _row(f"`{f.name}`")


def test_every_scene_and_robot_is_documented():
    for name in [*VOCAB.scenes, *VOCAB.robots]:
        assert f"`{name}`" in SPEC, name
