"""The README and the docs run: every shell command in them (the two set-up commands aside)
runs, in order, on a fresh store, and ends with exit 0; every query returns rows.

A ``bash`` block after ``<!-- readme-test: skip (why) -->`` is left out (the benchmarks:
minutes each). Commands run in a fresh folder where ``knowledge``, ``docs`` and ``tests``
point at the repository's, as if typed at its root.
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path


REPO = Path(__file__).resolve().parents[1]
DOCUMENTS = [REPO / "README.md", *sorted((REPO / "docs").glob("*.md"))]
_BLOCK = re.compile(r"(<!-- readme-test: skip[^>]*-->\s*)?```(?:bash|sh)\n(.*?)```", re.S)
_COMMENT = re.compile(r"\s{2,}#\s.*$")            # a trailing "   # what it does"


def commands(path: Path) -> list[str]:
    out = []
    for skip, block in _BLOCK.findall(path.read_text()):
        if skip:
            continue
        for line in block.splitlines():
            line = _COMMENT.sub("", line).strip()
            if not line or line.startswith("#") or "python3 -m venv" in line:
                continue
            out.append(line)
    return out


def test_the_docs_have_commands():
    assert len(commands(REPO / "README.md")) >= 15
    assert commands(REPO / "docs" / "extending.md")


def test_every_command_of_the_readme_and_the_docs_runs(tmp_path):
    for name in ("knowledge", "docs", "tests"):
        (tmp_path / name).symlink_to(REPO / name)
    env = {**os.environ, "KNOWEXEC_KB": str(tmp_path / "kb"), "KNOWEXEC_CACHE": str(tmp_path / "cache")}
    env.pop("KNOWEXEC_PLUGINS", None)
    ran = []
    for doc in DOCUMENTS:
        for line in commands(doc):
            argv = shlex.split(line)
            assert argv[0] in ("knowexec", ".venv/bin/knowexec"), f"{doc.name}: not a knowexec command: {line}"
            proc = subprocess.run([sys.executable, "-m", "knowexec", *argv[1:]], cwd=tmp_path, env=env,
                                  capture_output=True, text=True, timeout=300)
            assert proc.returncode == 0, f"{doc.name}: `{line}` exited {proc.returncode}:\n{proc.stderr[-2000:]}"
            assert "Traceback" not in proc.stderr
            if argv[1:3] == ["kb", "query"] and "--update" not in argv:
                rows = [r for r in proc.stdout.splitlines() if r.strip()]
                assert len(rows) >= 2, f"{doc.name}: `{line}` returned no rows:\n{proc.stdout}"
            ran.append(line)
    assert any("demo record" in c for c in ran) and any(c.startswith("knowexec run") for c in ran)
