"""A knowexec plugin: a toy world, primitive and condition (docs/extending.md).

A point on a track (a velocity-commanded integrator, no DART) must reach a beacon:
``toy_go`` commands a velocity toward the attractor; ``near_object`` holds when the point is
within a distance of an object of the task. Run the example task with

    knowexec --plugin docs/examples/track_plugin.py kb load docs/examples/toy_reach.yaml
    knowexec --plugin docs/examples/track_plugin.py run toy_reach

(``tests/executive/test_extension_points.py`` does the same through the CLI entry point).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from knowexec.executive.conditions import Check
from knowexec.knowledge.vocabulary import Arg, ConditionKind, name, number
from knowexec.primitives.base import CARTESIAN_VELOCITY
from knowexec.world.interface import Command, ObjectState, Observation, Panel
from knowexec.world.scenes import Robot, Scene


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
        self.halfway, self._events = False, []

    def update(self, obs):
        self.error = self.goal - float(obs.position[0])
        self.v = self.gain * self.error
        if not self.halfway and abs(self.error) < 0.5 * abs(self.goal):
            self.halfway = True
            self._events.append(("halfway", f"halfway to {self.goal:g} m", {"x": float(obs.position[0])}))
        return Command(velocity=np.array([self.v, 0.0, 0.0]))

    def internals(self):
        return {"error": self.error, "v_cmd": self.v}

    def events(self):                 # optional: what the primitive decided, into events.jsonl
        out, self._events = self._events, []
        return out

    def progress_text(self):          # optional: the primitive's own progress line
        return f"error={self.error:+.3f} m"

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
