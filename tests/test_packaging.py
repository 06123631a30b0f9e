"""One import root: the rooms install under ``knowexec.`` and nothing of ours answers to a generic name."""
import subprocess
import sys
from pathlib import Path

import pytest

import knowexec

ROOMS = ("knowledge", "executive", "learners", "primitives", "world")


@pytest.mark.parametrize("room", ROOMS)
def test_generic_names_are_not_importable_outside_the_repository(room, tmp_path):
    proc = subprocess.run([sys.executable, "-c", f"import {room}"], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode != 0 and "ModuleNotFoundError" in proc.stderr


def test_the_rooms_import_under_the_root_outside_the_repository(tmp_path):
    code = "import " + ", ".join(f"knowexec.{r}" for r in ROOMS) + "; print('ok')"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_version_flag_prints_the_installed_version(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "knowexec", "--version"], cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0
    assert proc.stdout.strip() == f"knowexec {knowexec.__version__}"
    assert knowexec.__version__[0].isdigit()


def test_rooms_come_from_this_checkout():
    import knowexec.world
    assert Path(knowexec.world.__file__).resolve().parent == Path(__file__).resolve().parents[1] / "world"
