"""The shipped task grasp_and_hold (issue 11): plan, reach, close (hfts_grasp), then lift and hold
with the learned stability estimator in the loop (grasp_hold) while pepper is poured in, until
adaptation gives out. Here on the cola can (its training grasp: the 2*10^4 table) with a fast
pour, through the CLI as a user runs it: the run fails by the seed's criterion, says what it
held, and every adaptation decision is in events.jsonl."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from knowexec.executive.cli import main

HAND = Path(__file__).resolve().parents[2] / "knowledge" / "shipped" / "hand"


def _task(tmp_path: Path, adaptation: str) -> Path:
    text = (HAND / "grasp_and_hold.yaml").read_text(encoding="utf-8")
    text = text.replace("bottle1", "cola_can").replace("adaptation: hfts", f"adaptation: {adaptation}")
    text = text.replace("pour_start: 4.0, pour_rate: 0.004, pour_limit: 0.25", "pour_start: 4.0, pour_rate: 0.05, pour_limit: 0.4")
    text = text.replace("parameters: {seed: 0, max_runs: 10}", "parameters: {seed: 0, max_runs: 10, table_size: 20000}")
    text = text.replace("      adaptation:", "      relocation_table_size: 20000\n      adaptation:")
    text = text.replace("task: grasp_and_hold", f"task: hold_{adaptation}")
    folder = tmp_path / adaptation
    folder.mkdir()
    shutil.copytree(HAND / "models", folder / "models")
    path = folder / "task.yaml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture()
def kb(tmp_path, monkeypatch):
    monkeypatch.setenv("KNOWEXEC_KB", str(tmp_path / "kb"))
    monkeypatch.setenv("KNOWEXEC_CACHE", str(tmp_path / "cache"))
    return tmp_path


def test_the_hold_lasts_while_pepper_is_poured_until_adaptation_gives_out(kb, capsys):
    path = _task(kb, "hfts")
    assert main(["kb", "load", str(path)]) == 0
    code = main(["run", "hold_hfts", "--quiet", "--no-plots", "--runs", str(kb / "runs")])
    out = capsys.readouterr().out
    assert code != 0                                                  # the pour outlasts the grasp
    assert "abort condition holds" in out
    held = next(line for line in out.splitlines() if line.strip().startswith("cola_can:"))
    grams = float(held.split(" at ")[1].split(" g")[0])
    (folder,) = (kb / "runs").iterdir()
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["outcome"]["mass_kg"] * 1e3 == pytest.approx(grams, abs=0.05)
    assert grams > 16.0 + 10.0                                        # the empty can (16 g) and pepper poured in
    events = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
    verdicts = [e for e in events if e["kind"] == "stability"]
    assert verdicts and all(e["segment"] == 2 for e in verdicts)
    assert {"verdict", "log_likelihood", "gate"} <= set(verdicts[0])
    # the adaptation acted on an unstable verdict: a stiffness change or a relocation
    assert any(e["kind"] in ("stiffness", "relocation") for e in events)
    header = (folder / "trace.csv").read_text().splitlines()[0].split(",")
    rows = np.genfromtxt(folder / "trace.csv", delimiter=",", skip_header=1)
    ll = rows[:, header.index("log_likelihood")]
    assert np.isfinite(ll).any()
