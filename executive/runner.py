"""Running a named task: build its world and plan tree, tick it at the control rate, end clearly.

``run_task`` builds the world (its scene, from the task's object specs), lets it perceive
(a camera looks before the plan starts), sets the plan tree up (every segment bound to its
primitive and every condition compiled, before any motion: a task that cannot start fails
here with a ``SetupError``), then ticks the root once per control tick and steps the world
with the command the running segment left (``executive.tree``). It ends when the root
does: ``succeeded``, ``failed``, ``timed_out``, ``halted`` (Ctrl-C: the running nodes
terminate as halted, the trace is kept) or ``safety_stop`` (the task's safety envelope:
the robot is then held still for ``RunOptions.hold_seconds``). Every run writes a run
folder (``write_run_folder``) and, through the CLI, an episode.
"""
from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from knowexec.knowledge.spec import WORLD_FRAME, ObjectSpec, TaskSpec

from .envelope import hold_still
from .progress import Progress
from .trace import Trace
from .tree import (
    FAILED, HALTED, PREEMPTED, RUNNING, SAFETY_STOP, SUCCEEDED, TIMED_OUT, SegmentOutcome, TickState, build_tree,
)
from .worlds import build_world

__all__ = ["FAILED", "HALTED", "PREEMPTED", "SAFETY_STOP", "SUCCEEDED", "TIMED_OUT", "RunContext", "RunOptions",
           "RunResult", "SegmentOutcome", "run_task", "write_run_folder"]


@dataclass(frozen=True)
class RunOptions:
    """How to run: the seed of every random process, scene options, live progress, how long
    the robot is held still after a safety stop. Writing the run folder is a separate step."""

    seed: int = 0
    world_options: dict[str, Any] = field(default_factory=dict)  # passed to the scene's world
    progress: Progress | None = None
    hold_seconds: float = 0.5


@dataclass
class RunContext:
    """What every node of the plan tree shares for one run."""

    task: TaskSpec
    objects: dict[str, ObjectSpec]
    world: Any
    vocabulary: Any
    trace: Trace
    progress: Progress
    outcomes: list[SegmentOutcome] = field(default_factory=list)

    @property
    def object_poses(self) -> dict[str, np.ndarray]:
        return {n: o.pose for n, o in self.objects.items()}


@dataclass
class RunResult:
    task: str
    status: str
    reason: str
    cycles_run: int
    segments: list[SegmentOutcome]
    sim_time: float
    wall_time: float
    ticks: int
    run_dir: Path | None = None
    trace: Trace | None = None
    world: Any = None
    perceived: dict[str, dict[str, float]] = field(default_factory=dict)   # last percept per object (area)
    outcome: dict[str, Any] = field(default_factory=dict)   # the world's own account of the end (``outcome()``)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    def summary(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "status": self.status,
            "reason": self.reason,
            "cycles_run": self.cycles_run,
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
            "real_time_factor": self.real_time_factor,
            "ticks": self.ticks,
            "perceived": self.perceived,
            "outcome": self.outcome,
            "segments": [asdict(s) for s in self.segments],
        }


def run_task(task: TaskSpec, objects: dict[str, ObjectSpec], options: RunOptions = RunOptions(),
             vocabulary: Any = None) -> RunResult:
    """Run ``task`` in a fresh world built from ``objects``; never raises on a task failure
    (a ``SetupError`` if it cannot start). ``vocabulary``: default the built-in one."""
    if vocabulary is None:
        from .vocabulary import default_vocabulary
        vocabulary = default_vocabulary()
    progress = options.progress or Progress(enabled=False)
    _check_objects(task, objects)
    world = build_world(task, objects, vocabulary, seed=options.seed, **options.world_options)
    trace = Trace()
    run = RunContext(task, objects, world, vocabulary, trace, progress)
    root = build_tree(task)
    world.perceive()                     # a world with a camera perceives before the plan starts
    root.setup(run)                      # the preflight: every segment binds, every condition resolves
    t_task0 = world.t
    trace.event(world.t, "task_started", f"task {task.task} started", seed=options.seed, path=root.path)
    progress.line(f"task {task.task}: plan {root.path}, {len(task.segments)} segment(s)")
    tick = TickState()
    step, observe = world.step, world.observe
    wall0 = time.perf_counter()          # the real-time factor counts the run, not the set-up
    try:
        obs = observe()
        while True:
            tick.obs = obs
            status = root.tick(tick)
            if status != RUNNING:
                break
            step(tick.command)
            obs = observe()
        reason = root.reason
    except KeyboardInterrupt:
        root.stop(HALTED, "stopped by the user (Ctrl-C)")
        status, reason = HALTED, "stopped by the user (Ctrl-C)"
    wall = time.perf_counter() - wall0
    if status == SAFETY_STOP:
        ticks = hold_still(world, options.hold_seconds)
        obs = world.observe()
        speed = float(np.linalg.norm(obs.velocity))
        trace.event(world.t, "safety_hold", f"held still for {ticks * world.dt:g} s: speed {speed:.4f} m/s",
                    seconds=ticks * world.dt, speed=speed)
    trace.event(world.t, "task_ended", f"task {task.task} {status}: {reason}", status=status, path=root.path)
    progress.line(f"task {task.task} {status}: {reason}")
    cycles = max((s.cycle for s in run.outcomes), default=0)
    perceived = {name: {"area": float(state.area)} for name, state in (world.observe().objects or {}).items()
                 if state.area is not None}
    outcome = world.outcome() if hasattr(world, "outcome") else {}    # optional in the World protocol
    return RunResult(task.task, status, reason, cycles, run.outcomes, world.t - t_task0, wall,
                     trace.ticks, trace=trace, world=world, perceived=perceived, outcome=outcome)


def _check_objects(task: TaskSpec, objects: dict[str, ObjectSpec]) -> None:
    from .tree import PlanError

    needed = (set(task.name) | {s.object for s in task.segments}) - {WORLD_FRAME}
    missing = sorted(needed - set(objects))
    if missing:
        raise PlanError(f"task {task.task}: object(s) {', '.join(missing)} are not in the knowledge base; "
                        "load their object specs with `knowexec kb load FILE`")


def write_run_folder(result: RunResult, runs_dir: Path, plots: bool = True) -> Path:
    """Write trace.csv, events.jsonl, summary.json and the PNG plots; returns the folder."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%fZ")
    folder = runs_dir / f"{result.task}-{stamp}"
    partial = folder.with_name(folder.name + ".partial")
    result.trace.write(partial)
    summary = result.summary()
    (partial / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if plots:
        from .report import plot_run  # matplotlib is slow to import: only when plotting
        plot_run(result.trace, partial / "plots", title=f"{result.task}: {result.status}")
    partial.rename(folder)  # a run folder appears whole or not at all
    result.run_dir = folder
    return folder
