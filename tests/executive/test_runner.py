"""The executive: sequencing, cycles and the task stop, and every way a segment can end."""
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from knowexec.executive.errors import SetupError
from knowexec.executive.runner import FAILED, HALTED, SUCCEEDED, TIMED_OUT, RunOptions, run_task, write_run_folder
from knowexec.executive.trace import read_trace_csv
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.spec import Condition
from knowexec.world.slide import SlideWorld
from knowexec.executive.vocabulary import default_vocabulary

VOCAB = default_vocabulary()

SHIPPED = Path(__file__).resolve().parents[2] / "knowledge" / "shipped" / "drawer"


@pytest.fixture(scope="module")
def opening():
    (task,) = load_spec_file(SHIPPED / "drawer_opening.yaml", VOCAB)
    return task


@pytest.fixture(scope="module")
def closing():
    (task,) = load_spec_file(SHIPPED / "drawer_closing.yaml", VOCAB)
    return task


def open_close(opening, closing, **task_fields):
    """A two-segment task: open (id 1) then close (id 2)."""
    close_seg = dataclasses.replace(closing.segments[0], id=2.0)
    return dataclasses.replace(opening, task="open_close", segments=(opening.segments[0], close_seg),
                               sequence=(1.0, 2.0), **task_fields)


def with_segment(task, **fields):
    return dataclasses.replace(task, segments=(dataclasses.replace(task.segments[0], **fields),))


def test_drawer_opening_succeeds_and_writes_its_run_folder(opening, drawer, tmp_path):
    result = run_task(opening, drawer, RunOptions(seed=0))
    assert result.status == SUCCEEDED, result.reason
    assert result.segments[0].final_distance <= opening.segments[0].threshold
    folder = write_run_folder(result, tmp_path)
    names, data = read_trace_csv(folder / "trace.csv")
    for column in ("t", "pos_x", "force_x", "cmd_x", "true_q", "m_hat", "theta_0", "feedforward", "u"):
        assert column in names
    assert len(data) == result.ticks > 100
    assert np.all(np.diff(data[:, names.index("t")]) > 0)
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["status"] == "succeeded" and summary["segments"][0]["status"] == "succeeded"
    records = [json.loads(line) for line in (folder / "events.jsonl").read_text().splitlines()]
    assert [e["kind"] for e in records] == ["task_started", "segment_started", "segment_ended", "task_ended"]
    assert records[2]["held"] == ["attractor within 0.01 m", "speed < 0.005 m/s for 0.2 s"]
    png = folder / "plots" / "overview.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.glob("*.partial"))


def test_segments_run_in_sequence_order(opening, closing, drawer):
    task = open_close(opening, closing)
    result = run_task(task, drawer)
    assert result.status == SUCCEEDED, result.reason
    assert [s.segment_id for s in result.segments] == [1.0, 2.0]
    assert [s.primitive for s in result.segments] == ["open_drawer", "close_drawer"]
    q = result.world.truth()["q"]
    assert q < 0.011  # closed again
    started = [e.data["segment"] for e in result.trace.events if e.kind == "segment_started"]
    assert started == [1.0, 2.0]


def test_cycles_repeat_until_the_task_stop_and_then_fail(opening, closing, drawer):
    never = Condition("elapsed", {"seconds": 1e6})
    task = open_close(opening, closing, stop=never, cycles=2)
    result = run_task(task, drawer)
    assert result.status == FAILED
    assert "after 2 cycle(s)" in result.reason
    assert [(s.cycle, s.segment_id) for s in result.segments] == [(1, 1.0), (1, 2.0), (2, 1.0), (2, 2.0)]


def test_task_stop_ends_the_repetition(opening, closing, drawer):
    soon = Condition("elapsed", {"seconds": 0.5})  # holds after the first cycle
    result = run_task(open_close(opening, closing, stop=soon, cycles=5), drawer)
    assert result.status == SUCCEEDED and result.cycles_run == 1
    assert "task stop holds" in result.reason


def test_timeout_ends_the_segment_as_timed_out(opening, drawer):
    result = run_task(with_segment(opening, timeout=0.05), drawer)
    assert result.status == TIMED_OUT
    assert "no stop after 0.05 s" in result.reason
    assert "at the timeout: (attractor at " in result.reason and "speed" in result.reason
    assert result.sim_time == pytest.approx(0.05, abs=2e-3)


def test_abort_condition_fails_the_task(opening, drawer):
    abort = Condition("force_above", {"axis": "norm", "value": 3.0})
    result = run_task(with_segment(opening, abort=abort), drawer)
    assert result.status == FAILED
    assert "abort condition holds" in result.reason and "force norm > 3 N" in result.reason
    assert result.sim_time < 0.5


def test_ctrl_c_halts_cleanly_and_the_trace_is_still_written(opening, drawer, tmp_path, monkeypatch):
    real_step = SlideWorld.step
    calls = {"n": 0}

    def step(self, cmd):
        calls["n"] += 1
        if calls["n"] == 150:
            raise KeyboardInterrupt
        real_step(self, cmd)

    monkeypatch.setattr(SlideWorld, "step", step)
    result = run_task(opening, drawer)
    assert result.status == HALTED and "Ctrl-C" in result.reason
    folder = write_run_folder(result, tmp_path)
    names, data = read_trace_csv(folder / "trace.csv")
    assert 140 <= len(data) <= 150
    assert json.loads((folder / "summary.json").read_text())["status"] == "halted"


def test_editing_the_stop_condition_changes_the_run(opening, drawer):
    """Stop conditions are data: a different stop, no code change, a different run."""
    early = with_segment(opening, stop=Condition("position_past", {"axis": "x", "value": 0.03, "object": "drawer"}))
    result = run_task(early, drawer)
    assert result.status == SUCCEEDED
    q = result.world.truth()["q"]
    assert 0.03 <= q < 0.06


@pytest.mark.parametrize("change, message", [
    (dict(primitive="teleport"), "primitive 'teleport' is not available"),
    (dict(parameters={"case": "I", "gamma_typo": 1.0}), "unknown parameter(s) gamma_typo"),
    (dict(parameters={"case": "III"}), "unknown case"),
    (dict(stop=Condition("position_past", {"axis": "x", "value": 0.1, "object": "fridge"})), "fridge"),
])
def test_setup_errors_name_the_segment_before_any_motion(opening, drawer, change, message):
    with pytest.raises(SetupError, match="segment 1") as err:
        run_task(with_segment(opening, **change), drawer)
    assert message in str(err.value)


def test_unknown_world_names_the_known_ones(opening, drawer):
    with pytest.raises(SetupError, match="known worlds: drawer_cabinet, printer"):
        run_task(dataclasses.replace(opening, world="kitchen"), drawer)


def test_same_seed_same_run(opening, drawer):
    a = run_task(opening, drawer, RunOptions(seed=7)).trace.table()[1]
    b = run_task(opening, drawer, RunOptions(seed=7)).trace.table()[1]
    c = run_task(opening, drawer, RunOptions(seed=8)).trace.table()[1]
    assert np.array_equal(a, b, equal_nan=True)
    assert a.shape != c.shape or not np.array_equal(a, c, equal_nan=True)


def test_a_task_stop_cannot_watch_an_attractor(opening, closing, drawer):
    task = open_close(opening, closing, stop=Condition("attractor_reached"), cycles=2)
    with pytest.raises(SetupError, match="task open_close, stop: attractor_reached needs a segment"):
        run_task(task, drawer)


@pytest.mark.parametrize("cond, words", [
    (Condition("area_at_least", {"object": "drawer", "value": 0.04}), "this world does not sense area"),
    (Condition("stable_below", {"log_likelihood": -100.0}), "reports no 'log_likelihood'"),
])
def test_a_condition_the_world_or_primitive_cannot_answer_fails_before_any_motion(opening, drawer, cond, words):
    with pytest.raises(SetupError, match="segment 1") as err:
        run_task(with_segment(opening, abort=cond), drawer)
    assert words in str(err.value)
