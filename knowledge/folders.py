"""Folders written whole or not at all: a fresh hidden folder beside the target is filled,
then swapped into place (an earlier folder of that name kept aside until the swap, or the
block that uses the new one, has succeeded). Demonstrations, learned tasks and the learn
command's staging all go through here."""
from __future__ import annotations

import os
import secrets
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def fresh_dir(parent: Path, prefix: str, suffix: str = "") -> Path:
    """A new, empty folder ``parent/PREFIX<random>SUFFIX`` (created with the umask's
    permissions, unlike mkdtemp's 0700); ``parent`` is created if missing."""
    parent.mkdir(parents=True, exist_ok=True)
    while True:
        path = parent / f"{prefix}{secrets.token_hex(4)}{suffix}"
        try:
            path.mkdir()
            return path
        except FileExistsError:
            continue


def _set_aside(folder: Path) -> Path | None:
    """Rename an existing ``folder`` to a hidden name beside it (None if it does not exist)."""
    if not folder.exists():
        return None
    old = fresh_dir(folder.parent, f".{folder.name}.", ".old")
    os.rmdir(old)
    os.rename(folder, old)
    return old


def swap_into_place(tmp: Path, folder: Path) -> None:
    """Move the finished ``tmp`` to ``folder``, replacing what was there; if the move fails
    the earlier folder is back in place and the error propagates."""
    with replaced_folder(tmp, folder):
        pass


@contextmanager
def replaced_folder(tmp: Path, folder: Path) -> Iterator[None]:
    """``tmp`` is ``folder`` for the ``with`` block (which may load it); if the block fails,
    the new folder is removed and the earlier one comes back, else the earlier one is deleted."""
    folder.parent.mkdir(parents=True, exist_ok=True)
    old = _set_aside(folder)
    try:
        os.rename(tmp, folder)
    except OSError:
        if old is not None:
            os.rename(old, folder)
        raise
    try:
        yield
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        if old is not None:
            os.rename(old, folder)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
