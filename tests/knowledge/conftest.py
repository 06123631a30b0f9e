"""Fixtures of the knowledge tests: small spec files written into tmp_path."""
from __future__ import annotations

import textwrap
from pathlib import Path
from typing import Callable

import pytest

from kb_helpers import SEGMENT, TASK, tiny_gmm
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.gmm import write_lasa_gmm
from knowexec.knowledge.store import KnowledgeBase, OxigraphBackend, RdflibMemoryBackend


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


@pytest.fixture(params=["oxigraph", "rdflib"])
def kb(request):
    """A knowledge base in memory, on both in-memory backends."""
    backend = OxigraphBackend(None) if request.param == "oxigraph" else RdflibMemoryBackend()
    k = KnowledgeBase(backend, default_vocabulary())
    yield k
    k.close()


@pytest.fixture
def task_file(write):
    """TASK with its segment file reach.yaml (segment 1), in the spec folder."""
    write("reach.yaml", SEGMENT.replace("id: 2.0", "id: 1.0"))
    return write("task.yaml", TASK)
