"""The extension points: a plugin (docs/examples/track_plugin.py) registers a toy world, a toy
primitive and a toy condition; a task on them (docs/examples/toy_reach.yaml) runs through the
CLI entry point, and no project file is edited."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from knowexec.executive.cli import main

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
PLUGIN = str(EXAMPLES / "track_plugin.py")
TASK = (EXAMPLES / "toy_reach.yaml").read_text()


@pytest.fixture
def kb(tmp_path, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    monkeypatch.delenv("KNOWEXEC_PLUGINS", raising=False)
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "toy.yaml"
    path.write_text(TASK)
    return path


def test_a_task_on_a_toy_world_primitive_and_condition_runs_through_the_cli(kb, tmp_path, capsys):
    assert main(["--plugin", PLUGIN, "kb", "load", str(kb)]) == 0
    code = main(["--plugin", PLUGIN, "run", "toy_reach", "--quiet", "--runs", str(tmp_path / "runs")])
    out, err = capsys.readouterr()
    assert code == 0, out + err
    assert "toy_reach: succeeded" in out
    (folder,) = (tmp_path / "runs").iterdir()
    header = (folder / "trace.csv").read_text().splitlines()[0].split(",")
    # the world's and the primitive's columns, and no drawer columns
    assert header == ["t", "cycle", "segment", "pos_x", "vel_x", "cmd_vx", "true_x", "error", "v_cmd"]
    rows = np.loadtxt(folder / "trace.csv", delimiter=",", skiprows=1)
    assert abs(rows[-1, header.index("true_x")] - 0.5) < 0.011
    # the envelope saturated the commanded speed at the task's limit (3 m/s^-1 x 0.5 m asked for 1.5 m/s)
    assert np.abs(rows[:, header.index("cmd_vx")]).max() == pytest.approx(0.25)
    assert np.abs(rows[:, header.index("v_cmd")]).max() > 1.0
    events = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
    started = [e for e in events if e["kind"] == "segment_started"]
    assert [e["path"] for e in started] == ["plan/sequence[0]/go"]
    assert "within 0.01 m of beacon" in started[0]["stop"]
    # the primitive's own event (its optional events()), once, tagged with its segment, before the end
    (halfway,) = [e for e in events if e["kind"] == "halfway"]
    assert halfway["segment"] == 1 and 0.2 < halfway["x"] < 0.3 and "halfway to 0.5 m" in halfway["message"]
    assert events.index(halfway) < events.index(next(e for e in events if e["kind"] == "segment_ended"))


def test_without_the_plugin_the_toy_vocabulary_is_refused_at_load(kb, capsys):
    code = main(["kb", "validate", str(kb)])
    err = capsys.readouterr().err
    assert code == 2 and "near_object" in err and "Traceback" not in err


def test_the_plugin_can_be_named_in_the_environment(kb, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_PLUGINS", PLUGIN)
    assert main(["kb", "load", str(kb)]) == 0
    assert main(["run", "toy_reach", "--quiet", "--no-plots", "--runs", str(tmp_path / "runs")]) == 0


def test_a_missing_plugin_is_one_clear_error(kb, capsys):
    code = main(["--plugin", "no_such_module_anywhere", "kb", "list"])
    err = capsys.readouterr().err
    assert code == 2 and "no_such_module_anywhere" in err and "Traceback" not in err


def test_a_plugin_that_fails_says_where_in_one_line(kb, tmp_path, capsys):
    broken = tmp_path / "broken_plugin.py"
    broken.write_text("def register(vocabulary):\n    vocabulary.add_primitive(object)\n")
    code = main(["--plugin", str(broken), "kb", "list"])
    err = capsys.readouterr().err
    assert code == 2 and "lacks name, Parameters" in err and "Traceback" not in err
    broken.write_text("import math\nx = 1 / 0\n")
    code = main(["--plugin", str(broken), "kb", "list"])
    err = capsys.readouterr().err
    assert code == 2 and "ZeroDivisionError" in err and "broken_plugin.py:2" in err
