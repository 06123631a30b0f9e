"""The extension points: a toy world, a toy primitive and a toy condition, registered by this
module as a plugin (``register`` below), run a task through the CLI entry point, and no
project file is edited.

The toy: a point on a track (a velocity-commanded integrator, no DART) must reach a beacon;
``toy_go`` commands a velocity toward the attractor; ``near_object`` holds when the point is
within a distance of an object of the task.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from knowexec.executive.cli import main
from knowexec.executive.conditions import Check
from knowexec.knowledge.vocabulary import Arg, ConditionKind, name, number
from knowexec.primitives.base import CARTESIAN_VELOCITY
from knowexec.world.interface import Command, ObjectState, Observation, Panel
from knowexec.world.scenes import Robot, Scene

PLUGIN = str(Path(__file__).resolve())


# ----------------------------------------------------------------------------- the toy world

class TrackWorld:
    """A point on a track: x' = commanded velocity (with a first-order lag), no DART."""

    robot = "toy_point"
    senses = frozenset({"position", "velocity"})
    trace_columns = ("pos_x", "vel_x", "cmd_vx", "true_x")
    plot_panels = (Panel("track position (m)", (("pos_x", "x"), ("true_x", "x (true)"))),)

    def __init__(self, beacons: dict[str, np.ndarray], dt: float = 0.01, seed: int = 0) -> None:
        self.beacons, self.dt = beacons, dt
        self._n, self._x, self._v = 0, 0.0, 0.0
        self.perceived = 0

    @property
    def t(self) -> float:
        return self._n * self.dt

    def step(self, command: Command) -> None:
        v_cmd = 0.0 if command.velocity is None else float(command.velocity[0])
        self._v += (v_cmd - self._v) * 0.5
        self._x += self._v * self.dt
        self._n += 1

    def observe(self) -> Observation:
        objects = {n: ObjectState(pose=p) for n, p in self.beacons.items()}
        return Observation(self.t, np.array([self._x, 0.0, 0.0]), np.array([self._v, 0.0, 0.0]),
                           np.zeros(3), objects)

    def perceive(self) -> None:
        self.perceived += 1

    def truth(self) -> dict[str, float]:
        return {"x": self._x}

    def trace_values(self, obs: Observation, command: Command) -> tuple[float, ...]:
        v = 0.0 if command.velocity is None else float(command.velocity[0])
        return (float(obs.position[0]), float(obs.velocity[0]), v, self._x)

    def hold_command(self, obs: Observation) -> Command:
        return Command(velocity=np.zeros(3))


def _beacon_pose(obj) -> np.ndarray:
    return np.asarray(obj.pose, dtype=float)


TRACK = Scene("toy_track", "a point on a track and its beacons", ("rigid",),
              {"toy_point": lambda params, seed=0, dt=0.01: TrackWorld(dict(params), dt=dt, seed=seed)},
              _beacon_pose, lambda: {"beacon": np.eye(4)})


# ----------------------------------------------------------------------------- the toy primitive

@dataclass(frozen=True)
class GoParameters:
    gain: float = 2.0              # 1/s: commanded velocity per metre of error

    def __post_init__(self) -> None:
        if not self.gain > 0:
            raise ValueError("gain must be > 0")


class ToyGo:
    """Commands a velocity toward the attractor along x."""

    name = "toy_go"
    Parameters = GoParameters
    output = CARTESIAN_VELOCITY
    object_kinds = ("rigid",)
    signals = ("error", "v_cmd")
    plot_panels = (Panel("toy_go (m, m/s)", (("error", "error"), ("v_cmd", "commanded velocity"))),)

    def __init__(self, goal: float, gain: float) -> None:
        self.goal, self.gain = goal, gain
        self.error = self.v = 0.0

    @classmethod
    def from_segment(cls, segment):
        return cls(float(segment.attractor[0, 3]), segment.parameters.gain)

    def initialise(self, obs):
        self.error = self.v = 0.0

    def update(self, obs):
        self.error = self.goal - float(obs.position[0])
        self.v = self.gain * self.error
        return Command(velocity=np.array([self.v, 0.0, 0.0]))

    def internals(self):
        return {"error": self.error, "v_cmd": self.v}

    def terminate(self, status):
        pass


# ----------------------------------------------------------------------------- the toy condition

class _Near(Check):
    def __init__(self, position: np.ndarray, within: float, obj: str) -> None:
        self.position, self.within = position, within
        self.text = f"within {within:g} m of {obj}"

    def __call__(self, obs, signals, command=None):
        return math.dist(obs.position.tolist(), self.position.tolist()) <= self.within


def _compile_near(args):
    pose = args.frame_pose("object")
    if pose is None:
        raise args.error("object must name an object of the task")
    return _Near(pose[:3, 3].copy(), float(args["within"]), args["object"])


NEAR = ConditionKind("near_object", (Arg("object", name("an object name"), required=True),
                                     Arg("within", number("a positive distance (m)", above=0), required=True)),
                     "The end effector within a distance of an object's origin.", _compile_near)


def register(vocabulary) -> None:
    vocabulary.add_robot(Robot("toy_point", CARTESIAN_VELOCITY, "a point on a track, velocity commanded"))
    vocabulary.add_scene(TRACK)
    vocabulary.add_primitive(ToyGo)
    vocabulary.add_condition(NEAR)


# ----------------------------------------------------------------------------- the tests

TASK = """\
task: toy_reach
name: [beacon]
world: toy_track
robot: toy_point
limits: {speed: 0.25, for: 0.1}
plan:
  sequence:
  - name: go
    segment: 1
segments:
- id: 1
  object: beacon
  attractor: [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  threshold: 0.01
  primitive: toy_go
  parameters: {gain: 3.0}
  stop: {near_object: {object: beacon, within: 0.01}}
  timeout: 20.0
---
object: beacon
kind: rigid
pose: [[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
"""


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
