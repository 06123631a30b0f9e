"""The plan tree on the drawer: every composite's semantics, preemption distinct from halt,
node paths in the events, and the same tree printed by kb show."""
import dataclasses
from pathlib import Path

import pytest

from knowexec.executive.runner import (FAILED, HALTED, PREEMPTED, SUCCEEDED, TIMED_OUT, RunOptions,
                                        run_task)
from knowexec.executive.tree import PlanError, build_tree, render
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.spec import Condition, PlanNode
from knowexec.world.slide import SlideWorld

SHIPPED = Path(__file__).resolve().parents[2] / "knowledge" / "shipped" / "drawer"
VOCAB = default_vocabulary()


def _load(name):
    return load_spec_file(SHIPPED / name, VOCAB)


@pytest.fixture(scope="module")
def plan_task():
    (task,) = _load("drawer_open_close_plan.yaml")
    return task


def seg(n):
    return PlanNode("segment", segment=float(n))


def with_plan(task, plan, changes=None):
    """``task`` with another plan; ``changes``: {segment id: {field: value}}."""
    changes = changes or {}
    segments = tuple(dataclasses.replace(s, **changes.get(s.id, {})) for s in task.segments)
    return dataclasses.replace(task, plan=plan, segments=segments)


def events(result, kind=None):
    return [e for e in result.trace.events if kind is None or e.kind == kind]


def test_the_shipped_plan_task_opens_and_closes_the_drawer(plan_task, drawer):
    assert plan_task.plan is not None and plan_task.sequence == ()
    result = run_task(plan_task, drawer, RunOptions(seed=0))
    assert result.status == SUCCEEDED, result.reason
    # the first alternative (segment 1) succeeded, so the retry branch never ran
    assert [(s.segment_id, s.status) for s in result.segments] == [(1.0, SUCCEEDED), (3.0, SUCCEEDED)]
    assert result.world.truth()["q"] < 0.011
    paths = [e.data["path"] for e in events(result, "segment_started")]
    assert paths == ["plan/sequence[0]/try_in_order[0]/timeout/open_lqr", "plan/sequence[1]/segment 3"]
    assert [e.data["path"] for e in events(result, "node_started")] == [
        "plan/sequence[0]/try_in_order", "plan/sequence[0]/try_in_order[0]/timeout"]


def test_try_in_order_falls_back_to_the_next_alternative(plan_task, drawer):
    fail_fast = {1.0: {"abort": Condition("force_above", {"axis": "norm", "value": 0.5})}}
    result = run_task(with_plan(plan_task, plan_task.plan, fail_fast), drawer)
    assert result.status == SUCCEEDED, result.reason
    assert [(s.segment_id, s.status) for s in result.segments] == [
        (1.0, FAILED), (2.0, SUCCEEDED), (3.0, SUCCEEDED)]
    assert result.segments[1].path == "plan/sequence[0]/try_in_order[1]/retry/segment 2"


def test_retry_runs_more_attempts_then_fails_with_the_childs_status(plan_task, drawer):
    plan = PlanNode("retry", (seg(1),), times=2)
    hasty = {1.0: {"timeout": 0.05}}
    result = run_task(with_plan(plan_task, plan, hasty), drawer)
    assert result.status == TIMED_OUT
    assert [s.status for s in result.segments] == [TIMED_OUT] * 3
    assert len(events(result, "retry")) == 2
    assert "attempt 3 of 3" in result.reason and "plan/retry/segment 1 timed_out" in result.reason


def test_retry_continues_where_the_failed_attempt_left_the_world(plan_task, drawer):
    """Each attempt runs in the same world: a half-opened drawer is opened further."""
    plan = PlanNode("retry", (seg(1),), times=5)
    short = {1.0: {"timeout": 0.45, "stop": Condition("position_past", {"axis": "x", "value": 0.08,
                                                                        "object": "drawer"})}}
    result = run_task(with_plan(plan_task, plan, short), drawer)
    assert result.status == SUCCEEDED, result.reason
    statuses = [s.status for s in result.segments]
    assert statuses[-1] == SUCCEEDED and TIMED_OUT in statuses
    assert result.world.truth()["q"] >= 0.08 - 1e-3      # position_past reads the sensed position


def test_timeout_preempts_its_child_which_ends_as_preempted(plan_task, drawer):
    plan = PlanNode("sequence", (PlanNode("timeout", (seg(1),), seconds=0.3),))
    slow = {1.0: {"stop": Condition("elapsed", {"seconds": 5.0}), "timeout": 10.0}}
    result = run_task(with_plan(plan_task, plan, slow), drawer)
    assert result.status == TIMED_OUT
    assert result.sim_time == pytest.approx(0.3, abs=2e-3)
    (outcome,) = result.segments
    assert outcome.status == PREEMPTED and "preempted by plan/sequence[0]/timeout" in outcome.reason
    ended = events(result, "segment_ended")[0]
    assert ended.data["status"] == PREEMPTED


def test_ctrl_c_halts_the_running_nodes_as_halted_not_preempted(plan_task, drawer, monkeypatch):
    real_step, calls = SlideWorld.step, {"n": 0}

    def step(self, cmd):
        calls["n"] += 1
        if calls["n"] == 120:
            raise KeyboardInterrupt
        real_step(self, cmd)

    monkeypatch.setattr(SlideWorld, "step", step)
    result = run_task(plan_task, drawer)
    assert result.status == HALTED
    (outcome,) = result.segments
    assert outcome.status == HALTED
    ended = {e.data["path"]: e.data["status"] for e in events(result) if e.kind in ("node_ended", "segment_ended")}
    assert set(ended.values()) == {HALTED}
    assert "plan/sequence[0]/try_in_order" in ended


def test_repeat_until_in_the_plan_form_checks_after_each_clean_pass(plan_task, drawer):
    never = Condition("elapsed", {"seconds": 1e6})
    plan = PlanNode("repeat_until", (PlanNode("sequence", (seg(1), seg(3))),), stop=never, cycles=2)
    result = run_task(with_plan(plan_task, plan), drawer)
    assert result.status == FAILED and "stop not reached after 2 cycle(s)" in result.reason
    assert [(s.cycle, s.segment_id) for s in result.segments] == [(1, 1.0), (1, 3.0), (2, 1.0), (2, 3.0)]


def test_a_plan_naming_a_missing_segment_fails_before_any_motion(plan_task, drawer):
    with pytest.raises(PlanError, match="no segment with id 7"):
        run_task(with_plan(plan_task, PlanNode("sequence", (seg(1), seg(7)))), drawer)


def test_the_table_2_2_form_compiles_to_repeat_until_over_a_sequence(plan_task):
    (opening,) = _load("drawer_opening.yaml")
    lines = [line.strip() for line in render(build_tree(opening), opening).splitlines()]
    assert lines[0] == "[once] drawer_opening  (no task stop: one pass of the plan)"
    assert lines[-2:] == ["[-] sequence", lines[-1]] and lines[-1].startswith("--> segment 1 open_drawer")
    task = dataclasses.replace(opening, stop=Condition("elapsed", {"seconds": 2.0}), cycles=4)
    root = build_tree(task)
    assert root.kind == "repeat_until" and root.cycles == 4 and root.children[0].kind == "sequence"
    assert [n.path for n in root.walk()] == ["plan/repeat_until", "plan/repeat_until/sequence",
                                             "plan/repeat_until/sequence[0]/segment 1"]


def test_render_prints_the_tree_kb_show_shows(plan_task):
    text = render(build_tree(plan_task), plan_task)
    lines = [line.strip() for line in text.splitlines()]
    assert lines[0].startswith("[once] drawer_open_close_plan")
    assert "[?] try_in_order" in lines and "[T] timeout  fails its child after 3 s" in lines
    assert "[R] retry  up to 2 more attempt(s) after a failure" in lines
    assert any(line.startswith("--> open_lqr (segment 1) open_drawer on drawer") for line in lines)
