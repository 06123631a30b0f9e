"""``knowexec learn``: what it refuses (one line, exit 2, nothing left behind), and the learners' table."""
from __future__ import annotations

from pathlib import Path

import pytest

from knowexec.executive.cli import main
from knowexec.executive.learn import Learner, LearnOutcome
from knowexec.executive.vocabulary import PluginError, default_vocabulary


def cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".") or "learning" in p.name)


@pytest.mark.parametrize("args, words", [
    (["learn", "bread_baking"], "no learner 'bread_baking'; known: bulb_replacement, dough_rolling, robust_grasp_glass"),
    (["learn", "dough_rolling", "--name", "two words"], "a task name is letters, digits"),
    (["learn", "dough_rolling", "--iterations", "0"], "--iterations must be at least 1"),
    (["learn", "dough_rolling", "--chains", "0"], "--chains must be at least 1"),
])
def test_bad_arguments_are_one_line_and_exit_2(capsys, tmp_path, args, words):
    code, _, err = cli(capsys, "--kb", str(tmp_path / "kb"), *args)
    assert code == 2 and words in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_demonstrations_a_learner_cannot_use_are_named(capsys, tmp_path):
    kb = str(tmp_path / "kb")
    code, _, err = cli(capsys, "--kb", kb, "learn", "dough_rolling", "--demos", str(tmp_path / "nowhere"),
                       "--out", str(tmp_path / "learned"))
    assert code == 2 and "nowhere" in err and "not found" in err
    (tmp_path / "empty").mkdir()
    code, _, err = cli(capsys, "--kb", kb, "learn", "dough_rolling", "--demos", str(tmp_path / "empty"),
                       "--out", str(tmp_path / "learned"))
    assert code == 2 and "0 demonstration folder(s) found; learning needs at least 2" in err
    assert "demo record dough_rolling" in err
    assert not (tmp_path / "learned").exists() and _leftovers(tmp_path) == []


def test_an_existing_learned_folder_is_kept_without_overwrite(capsys, tmp_path):
    (tmp_path / "learned").mkdir()
    (tmp_path / "learned" / "mine.txt").write_text("keep me")
    code, _, err = cli(capsys, "--kb", str(tmp_path / "kb"), "learn", "dough_rolling", "--demos", str(tmp_path),
                       "--out", str(tmp_path / "learned"))
    assert code == 2 and "already exists; pass --overwrite" in err
    assert (tmp_path / "learned" / "mine.txt").read_text() == "keep me"


def test_a_learner_is_declared_once_and_a_plugin_adds_one():
    vocabulary = default_vocabulary()
    assert list(vocabulary.learners) == ["dough_rolling", "robust_grasp_glass", "bulb_replacement"]
    toy = Learner("toy", "learns nothing", lambda request: LearnOutcome(Path("t.yaml"), [], []))
    vocabulary.add_learner(toy)
    assert vocabulary.learners["toy"] is toy
    with pytest.raises(PluginError, match="learner 'toy' is already declared"):
        vocabulary.add_learner(Learner("toy", "another", toy.learn))
    with pytest.raises(PluginError, match="needs a name and learn"):
        vocabulary.add_learner(object())
