"""knowexec: a knowledge-base-centred task executive for compliant manipulation learned
from demonstration.

The import root of the five rooms (DESIGN.md): ``knowexec.knowledge``, ``knowexec.learners``,
``knowexec.world``, ``knowexec.primitives`` and ``knowexec.executive``. In the source tree
they are the top-level folders of the design card; ``pyproject.toml`` maps them under this
package, so no other distribution's ``world`` or ``knowledge`` can shadow them.
"""
from __future__ import annotations

from importlib import metadata as _metadata
from pathlib import Path as _Path

try:
    __version__ = _metadata.version("knowexec")
except _metadata.PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
    __version__ = "0+unknown"

# Imported from a source checkout (e.g. `python -m pytest` at its root, where this folder
# shadows an installed copy), the rooms are the checkout's top-level folders.
_CHECKOUT = _Path(__file__).resolve().parents[1]
if (_CHECKOUT / "pyproject.toml").is_file() and (_CHECKOUT / "executive" / "cli.py").is_file():
    __path__.append(str(_CHECKOUT))  # type: ignore[name-defined]  # noqa: F821
