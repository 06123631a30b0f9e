"""The safety envelope (a task's limits:) around every primitive, and the arm holding the
drawer at its goal: the command stays small and the drawer stays where it stopped."""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from knowexec.executive.envelope import Guard
from knowexec.executive.runner import FAILED, SAFETY_STOP, SUCCEEDED, RunOptions, run_task
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.spec import Condition, Limits
from knowexec.world.interface import Command, Observation

SHIPPED = Path(__file__).resolve().parents[2] / "knowledge" / "shipped" / "drawer"
VOCAB = default_vocabulary()


def _load(name):
    return load_spec_file(SHIPPED / name, VOCAB)


def with_segment(task, **fields):
    return dataclasses.replace(task, segments=(dataclasses.replace(task.segments[0], **fields),))


def column(result, name):
    names, data = result.trace.table()
    return data[:, names.index(name)]


def test_every_shipped_task_declares_limits():
    tasks = [s for p in sorted(SHIPPED.glob("*.yaml")) for s in _load(p.name) if hasattr(s, "task")]
    assert len(tasks) >= 8
    assert all(t.limits is not None and t.limits.force is not None for t in tasks), \
        [t.task for t in tasks if t.limits is None]


def test_commanded_force_is_saturated_at_the_limit(drawer):
    (task,) = _load("drawer_opening.yaml")
    limited = dataclasses.replace(task, limits=Limits(force=12.0, duration=100.0))
    result = run_task(limited, drawer)
    assert result.status == SUCCEEDED, result.reason
    asked = np.abs(column(result, "u"))                       # what the controller asked for
    sent = np.hypot(column(result, "cmd_x"), column(result, "cmd_y"))
    assert asked.max() > 12.5                                 # it asked for more ...
    assert sent.max() == pytest.approx(12.0)                  # ... the drawer got at most the limit


def test_a_force_past_its_limit_for_longer_than_allowed_is_a_safety_stop(drawer):
    (task,) = _load("drawer_opening.yaml")
    limited = dataclasses.replace(task, limits=Limits(force=4.0, duration=0.05))
    result = run_task(limited, drawer)
    assert result.status == SAFETY_STOP
    assert "safety envelope: commanded force" in result.reason and "limit 4 N" in result.reason
    (outcome,) = result.segments
    assert outcome.status == SAFETY_STOP and outcome.t_end < 0.2
    hold = [e for e in result.trace.events if e.kind == "safety_hold"]
    assert len(hold) == 1 and hold[0].data["seconds"] == pytest.approx(0.5)
    assert result.world.truth()["v"] == pytest.approx(0.0, abs=1e-6)   # left holding still
    assert np.hypot(column(result, "cmd_x"), column(result, "cmd_y")).max() <= 4.0 + 1e-9


def test_the_guard_watches_the_sensed_force_too():
    class Push:
        name = "push"

        def initialise(self, obs):
            pass

        def update(self, obs):
            return Command(force=np.array([1.0, 0.0, 0.0]), velocity=np.array([0.0, 2.0, 0.0]))

        def internals(self):
            return {}

        def terminate(self, status):
            pass

    guard = Guard(Push(), Limits(force=50.0, speed=0.5, duration=0.05))

    def obs(t, f):
        return Observation(t, np.zeros(3), np.zeros(3), np.array([f, 0.0, 0.0]))

    guard.initialise(obs(0.0, 0.0))
    cmd = guard.update(obs(0.0, 80.0))
    assert np.linalg.norm(cmd.velocity) == pytest.approx(0.5)        # speed saturated
    assert guard.violation is None                                    # not yet for 0.05 s
    for k in range(1, 50):
        guard.update(obs(k * 1e-3, 80.0))
    assert guard.violation is None
    guard.update(obs(0.051, 80.0))
    assert guard.violation and "sensed force 80.0 N" in guard.violation
    guard.initialise(obs(1.0, 0.0))                                   # a new segment starts clean
    guard.update(obs(1.001, 80.0))
    assert guard.violation is None


HOLD = 60.0


def _hold_at_the_goal(task, seconds, **parameters):
    seg = task.segments[0]
    stop = Condition("elapsed", {"seconds": seconds})
    return with_segment(task, stop=stop, timeout=seconds + 5.0,
                        parameters={**seg.parameters, **parameters})


def _first_stop(result, seg):
    """Index of the tick where the shipped stop would have held (attractor within the
    threshold and speed < 5 mm/s for 0.2 s)."""
    q, v = column(result, "true_q"), column(result, "vel_x")
    goal = seg.attractor[0, 3]
    run = 0
    for i, ok in enumerate((np.abs(q - goal) <= seg.threshold) & (np.abs(v) < 0.005)):
        run = run + 1 if ok else 0
        if run >= 200:
            return i
    raise AssertionError("the shipped stop never held")


@pytest.mark.parametrize("name", ["drawer_opening_lwr", "drawer_closing_lwr"])
def test_the_arm_holds_the_drawer_at_its_goal_for_a_minute(drawer, name):
    """Issue 7: held 60 s at the goal, the command stays under 20 N and the drawer within
    1 mm of where it stopped (the adaptation dead zone of the shipped tasks)."""
    (task,) = _load(f"{name}.yaml")
    result = run_task(_hold_at_the_goal(task, HOLD), drawer, RunOptions(seed=0))
    assert result.status == SUCCEEDED, result.reason
    i = _first_stop(result, task.segments[0])
    q = column(result, "true_q")
    command = np.linalg.norm(np.c_[column(result, "cmd_x"), column(result, "cmd_y"), column(result, "cmd_z")],
                             axis=1)
    assert column(result, "t")[-1] >= HOLD - 0.01
    assert command[i:].max() < 20.0
    assert np.abs(q[i:] - q[i]).max() < 1e-3


def test_without_the_dead_zone_the_estimate_drifts_and_the_command_abort_fires(drawer):
    """The seed's law at rest on the arm: velocity noise drives theta^_0 down, the command
    dithers ever harder; an abort on the commanded force (source: command) ends it."""
    (task,) = _load("drawer_opening_lwr.yaml")
    held = _hold_at_the_goal(task, 40.0, adaptation_deadband=0.0)
    abort = Condition("force_above", {"axis": "norm", "value": 150.0, "source": "command"})
    result = run_task(with_segment(held, abort=abort), drawer, RunOptions(seed=0))
    assert result.status == FAILED
    assert "abort condition holds: commanded force norm > 150 N" in result.reason
    assert result.segments[0].final_internals["theta_0"] < -50.0
    assert result.sim_time < 40.0
