"""Shared fixtures of the executive tests."""
from __future__ import annotations

from pathlib import Path

import pytest

from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.loader import load_spec_file

SHIPPED = Path(__file__).resolve().parents[2] / "knowledge" / "shipped" / "drawer"


@pytest.fixture(scope="module")
def drawer():
    """The shipped drawer, as the tasks' objects of interest."""
    (obj,) = load_spec_file(SHIPPED / "drawer.yaml", default_vocabulary())
    return {"drawer": obj}
