"""Fixtures of the knowledge tests: small spec files written into tmp_path."""
from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Callable

import pytest

from kb_helpers import tiny_gmm
from knowexec.knowledge.gmm import write_lasa_gmm


@pytest.fixture
def spec_dir(tmp_path: Path) -> Path:
    """A folder with the model files SEGMENT names."""
    for name, (k, d) in {"master.gmm": (2, 6), "slave.gmm": (1, 8), "cpl.gmm": (3, 3),
                         "force.txt": (2, 2)}.items():
        write_lasa_gmm(tmp_path / name, tiny_gmm(k, d, seed=k * 10 + d))
    return tmp_path


@pytest.fixture
def write(spec_dir: Path) -> Callable[[str, str], Path]:
    """write(name, yaml_text) -> path (text dedented)."""
    def _write(name: str, text: str) -> Path:
        p = spec_dir / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(textwrap.dedent(text))
        return p
    return _write
