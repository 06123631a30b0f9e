"""The bulb replacement from a fresh store (Appendix C, Section V-C): `knowexec demo record
bulb_replacement`, `knowexec learn bulb_replacement --demos`, `knowexec run bulb_replacement`,
in that order; the recording's format and truth, the learned K(phi) against the
demonstrator's, the learned stiffness in the knowledge base and in the run."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import yaml

from knowexec.executive.cli import main
from knowexec.executive.learn_bulb import angle_and_torque
from knowexec.knowledge.demos import read_demonstration

ROLLING = (0.030 / 0.044) ** 2        # the demonstrator's pinch-line stiffness as the bulb feels it


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """One demonstration 0.4 turns out, learned, in a store of its own."""
    root = tmp_path_factory.mktemp("bulb")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("KNOWEXEC_KB", str(root / "kb"))
        assert main(["demo", "record", "bulb_replacement", "--n", "1", "--turns", "0.4", "--out",
                     str(root / "demos"), "--quiet", "--seed", "3"]) == 0
        assert main(["learn", "bulb_replacement", "--demos", str(root / "demos"), "--out", str(root / "learned"),
                     "--quiet"]) == 0
    return root


def test_the_demonstration_is_the_tracked_bulb_and_the_fingertips_torque(chain):
    folder = chain / "demos" / "demo_001"
    demo = read_demonstration(folder)
    assert demo.rate_hz == 240.0 and demo.metadata["world"]["home"] is True
    x, f, held = angle_and_torque(demo)
    assert x[-1] - x[0] == pytest.approx(0.4 * 360.0, abs=3.0)   # deg: home from 0.4 turns out
    assert 0.5 < held.mean() < 0.95                              # held, and released to regrasp
    assert np.median(f[held]) > 0.01                             # N m, screwing in
    truth = json.loads((folder / "ground_truth" / "teacher.json").read_text())
    assert {"stiffness", "break_point", "stiffness_ratio"} <= set(truth)
    assert str(round(truth["stiffness"], 4)) not in (folder / "metadata.json").read_text()


def test_the_learned_stiffness_is_the_demonstrators_as_the_bulb_feels_it(chain):
    truth = json.loads((chain / "demos" / "demo_001" / "ground_truth" / "teacher.json").read_text())
    (task,) = yaml.safe_load_all((chain / "learned" / "bulb_replacement.yaml").read_text())
    p = task["segments"][0]["parameters"]
    assert p["stiffness_frame"] == "object"
    # eqs. 13-14 see the demonstrator's k through the fingertips' contacts (a series compliance):
    # measured 0.72 of it in the bulb's frame on the shipped bulb (benchmarks/bulb_replacement.py)
    assert 0.5 < p["rotational_stiffness"] / (truth["stiffness"] * ROLLING) < 1.2
    assert p["rotational_stiffness_max"] > 1.5 * p["rotational_stiffness"]     # it rises in the last phase
    model = json.loads((chain / "learned" / "models" / "phase_stiffness.json").read_text())
    assert model["format"] == "knowexec.phase_stiffness/1" and 0.3 <= model["phi_break"] < 1.0
    assert model["k_flat"] * 180 / math.pi == pytest.approx(p["rotational_stiffness"], rel=1e-3)


def test_the_learned_task_runs_algorithm_1_on_the_stores_bulb(chain, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("KNOWEXEC_KB", str(chain / "kb"))
    assert main(["kb", "validate", str(chain / "learned" / "bulb_replacement.yaml")]) == 0
    short = tmp_path / "bulb.yaml"                              # a smaller bulb: 0.15 turns out, rising from 0.5 to 0.08 N m
    short.write_text("object: bulb\nkind: rigid\nthread: {start_turns: 0.15, break_phase: 0.5, seat_torque: 0.08, "
                     "thread_damping: 0.03}\n")
    assert main(["kb", "remove", "bulb"]) == 0 and main(["kb", "load", str(short)]) == 0
    capsys.readouterr()
    assert main(["run", "bulb_replacement", "--runs", str(tmp_path / "runs"), "--no-plots", "--quiet"]) == 0
    assert "bulb_replacement: succeeded" in capsys.readouterr().out
    (run,) = (tmp_path / "runs").iterdir()
    outcome = json.loads((run / "summary.json").read_text())["outcome"]
    assert outcome["turns_left"] < 0.02                          # in: within 7 deg of the seat (the benchmark's)
    rows = list(csv.DictReader((run / "trace.csv").open()))
    (task,) = yaml.safe_load_all((chain / "learned" / "bulb_replacement.yaml").read_text())
    assert float(rows[0]["k"]) == pytest.approx(task["segments"][0]["parameters"]["rotational_stiffness"])
    assert float(rows[-1]["turns_after_slip"]) == 4.0 and float(rows[-1]["done"]) == 1.0
    events = [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines()]
    assert any(e["kind"] == "slip" for e in events)
