"""Running a named task: sequence its segments, poll stop conditions, end with a clear status.

The plan is a repeat-until over the task's sequence (Table 2.2): each cycle runs the
segments in ``sequence`` order; after each cycle the task-level ``stop`` is checked; the
task fails when ``cycles`` run out first. A task without ``stop`` succeeds after one
clean pass. Each segment runs as a behaviour with a life cycle (initialise, update
every control tick, terminate with its status) and ends when its stop condition holds
(succeeded), an abort condition holds (failed), its timeout passes (timed_out) or the
user presses Ctrl-C (halted). Every run writes a run folder and an episode.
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

from knowexec.executive.binding import Binding, bind_segment
from knowexec.executive.errors import SetupError
from knowexec.executive.conditions import Check, ConditionContext, ConditionError, compile_condition, default_stop
from knowexec.executive.progress import Progress
from knowexec.executive.trace import Trace
from knowexec.executive.worlds import build_world
from knowexec.knowledge.spec import ObjectSpec, SegmentSpec, TaskSpec

SUCCEEDED, FAILED, TIMED_OUT, HALTED = "succeeded", "failed", "timed_out", "halted"

#: Used when a segment gives no timeout: a runaway segment still ends.
DEFAULT_SEGMENT_TIMEOUT = 60.0


class TaskSetupError(SetupError):
    """The task cannot start as specified (names the task, the segment, the field and the fix)."""


@dataclass(frozen=True)
class RunOptions:
    """How to run: the seed of every random process, scene options, live progress.
    Writing the run folder is a separate step (``write_run_folder``)."""

    seed: int = 0
    world_options: dict[str, Any] = field(default_factory=dict)  # passed to the scene builder
    progress: Progress | None = None


@dataclass(frozen=True)
class SegmentOutcome:
    cycle: int
    segment_id: float
    primitive: str
    status: str
    reason: str
    t_start: float
    t_end: float
    final_distance: float            # end-effector distance to the attractor at the end (m)
    final_internals: dict[str, float]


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
            "segments": [asdict(s) for s in self.segments],
        }


def run_task(task: TaskSpec, objects: dict[str, ObjectSpec], options: RunOptions = RunOptions()) -> RunResult:
    """Run ``task`` in a fresh world built from ``objects``; never raises on a task failure."""
    progress = options.progress or Progress(enabled=False)
    _check_objects(task, objects)
    world = build_world(task, objects, seed=options.seed, **options.world_options)
    trace = Trace()
    outcomes: list[SegmentOutcome] = []
    t_task0 = world.t
    trace.event(world.t, "task_started", f"task {task.task} started", seed=options.seed)
    progress.line(f"task {task.task}: {len(task.sequence)} segment(s) per cycle, at most {task.cycles} cycle(s)")
    status, reason, cycle = SUCCEEDED, "", 0
    _look(world)                       # a world with a camera perceives its objects before the plan starts
    _preflight(task, objects, world)  # every segment binds and its conditions resolve, before any motion
    wall0 = time.perf_counter()        # the real-time factor counts the run, not the set-up
    try:
        task_stop = _compile_task_stop(task, objects, world)
        for cycle in range(1, task.cycles + 1):
            for segment_id in task.sequence:
                outcome = _run_segment(task, task.segment(segment_id), cycle, objects, world, trace, progress)
                outcomes.append(outcome)
                if outcome.status != SUCCEEDED:
                    status = outcome.status
                    reason = f"segment {segment_id:g} ({outcome.primitive}) {outcome.status}: {outcome.reason}"
                    break
            if status != SUCCEEDED:
                break
            if task_stop is None:
                reason = f"the sequence ran once and all {len(task.sequence)} segment(s) succeeded"
                break
            _look(world)               # back home: look again (Section 2.2) before deciding
            obs = world.observe()
            if task_stop(obs, {}):
                reason = f"task stop holds: {task_stop.describe()}"
                break
        else:
            status, reason = FAILED, f"task stop not reached after {task.cycles} cycle(s)"
    except KeyboardInterrupt:
        status, reason = HALTED, "stopped by the user (Ctrl-C)"
    trace.event(world.t, "task_ended", f"task {task.task} {status}: {reason}", status=status)
    progress.line(f"task {task.task} {status}: {reason}")
    return RunResult(task.task, status, reason, cycle, outcomes, world.t - t_task0,
                     time.perf_counter() - wall0, trace.ticks, trace=trace, world=world)


def _look(world) -> None:
    """Refresh a world's camera percepts (the dough's frame and area), if it has a camera."""
    look = getattr(world, "look", None)
    if callable(look):
        look()


def _check_objects(task: TaskSpec, objects: dict[str, ObjectSpec]) -> None:
    needed = set(task.name) | {s.object for s in task.segments}
    missing = sorted(needed - set(objects))
    if missing:
        raise TaskSetupError(
            f"task {task.task}: object(s) {', '.join(missing)} are not in the knowledge base; "
            "load their object specs with `knowexec kb load FILE`")


def _preflight(task: TaskSpec, objects: dict[str, ObjectSpec], world) -> None:
    obs = world.observe()
    for segment_id in task.sequence:
        segment = task.segment(segment_id)
        _compile_segment_conditions(task, segment, bind_segment(task, segment, objects, world), objects, obs)


def _compile_task_stop(task: TaskSpec, objects: dict[str, ObjectSpec], world) -> Check | None:
    if task.stop is None:
        return None
    obs = world.observe()
    ctx = ConditionContext(obs.t, None, 0.0, {n: o.pose for n, o in objects.items()},
                           obs.position, where=f"task {task.task}, stop")
    try:
        return compile_condition(task.stop, ctx)
    except ConditionError as exc:
        raise TaskSetupError(str(exc)) from None


def _compile_segment_conditions(task: TaskSpec, segment: SegmentSpec, binding: Binding,
                                objects: dict[str, ObjectSpec], obs) -> tuple[Check, Check | None]:
    where = f"task {task.task}, segment {segment.id:g}"
    poses = {n: o.pose for n, o in objects.items()}

    def ctx(field_name: str) -> ConditionContext:
        return ConditionContext(obs.t, binding.attractor_position, segment.threshold, poses,
                                obs.position, where=f"{where}, {field_name}")

    try:
        stop = compile_condition(segment.stop or default_stop(), ctx("stop"))
        abort = compile_condition(segment.abort, ctx("abort")) if segment.abort else None
    except ConditionError as exc:
        raise TaskSetupError(str(exc)) from None
    return stop, abort


def _run_segment(task: TaskSpec, segment: SegmentSpec, cycle: int, objects: dict[str, ObjectSpec],
                 world, trace: Trace, progress: Progress) -> SegmentOutcome:
    binding = bind_segment(task, segment, objects, world)
    primitive = binding.primitive
    obs = world.observe()
    stop, abort = _compile_segment_conditions(task, segment, binding, objects, obs)
    timeout = segment.timeout if segment.timeout is not None else DEFAULT_SEGMENT_TIMEOUT
    t0 = obs.t
    primitive.initialise(obs)
    signals = primitive.internals()
    truth_names = tuple(world.truth())
    seg_trace = trace.begin_segment(cycle, segment.id,
                                    tuple(f"true_{n}" for n in truth_names) + tuple(signals))
    rows = seg_trace.rows
    trace.event(t0, "segment_started", f"cycle {cycle}: segment {segment.id:g} ({binding.name}) started",
                cycle=cycle, segment=segment.id, primitive=binding.name,
                stop=stop.describe(), abort=abort.describe() if abort else None, timeout=timeout)
    progress.line(f"  cycle {cycle} segment {segment.id:g} {binding.name}: until {stop.describe()}"
                  + (f", abort if {abort.describe()}" if abort else "") + f", timeout {timeout:g} s")
    status, reason = SUCCEEDED, ""
    target = binding.attractor_position
    try:
        while True:
            if abort is not None and abort(obs, signals):
                status, reason = FAILED, f"abort condition holds: {abort.describe()}"
                break
            if stop(obs, signals):
                reason = f"stop condition holds: {stop.describe()}"
                break
            if obs.t - t0 >= timeout:
                status, reason = TIMED_OUT, f"no stop after {timeout:g} s ({stop.describe()} not met)"
                break
            command = primitive.update(obs)
            signals = primitive.internals()
            truth = world.truth()
            rows.append((obs.t, cycle, segment.id, *obs.position.tolist(), *obs.velocity.tolist(),
                         *obs.force.tolist(), *command.force.tolist(), *truth.values(), *signals.values()))
            world.step(command)
            obs = world.observe()
            if progress.due():
                progress.show(f"  t={obs.t - t0:6.2f} s  distance={_distance(obs.position, target) * 1000:7.2f} mm"
                              f"  force={float(np.linalg.norm(command.force)):7.2f} N")
    except KeyboardInterrupt:
        primitive.terminate(HALTED)
        _end_segment(trace, progress, obs.t, cycle, segment, binding.name, HALTED, "stopped by the user")
        raise
    except ConditionError as exc:  # a condition that cannot be evaluated in this world
        status, reason = FAILED, str(exc)
    primitive.terminate(status)
    _end_segment(trace, progress, obs.t, cycle, segment, binding.name, status, reason)
    return SegmentOutcome(cycle, segment.id, binding.name, status, reason, t0, obs.t,
                          _distance(obs.position, target), dict(signals))


def _end_segment(trace: Trace, progress: Progress, t: float, cycle: int, segment: SegmentSpec,
                 name: str, status: str, reason: str) -> None:
    trace.event(t, "segment_ended", f"cycle {cycle}: segment {segment.id:g} ({name}) {status}: {reason}",
                cycle=cycle, segment=segment.id, status=status)
    progress.line(f"  cycle {cycle} segment {segment.id:g} {name} {status}: {reason}")


def _distance(p: np.ndarray, q: np.ndarray) -> float:
    return math.dist(p.tolist(), q.tolist())


def write_run_folder(result: RunResult, runs_dir: Path, plots: bool = True) -> Path:
    """Write trace.csv, events.jsonl, summary.json and the PNG plots; returns the folder."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%S%fZ")
    folder = runs_dir / f"{result.task}-{stamp}"
    partial = folder.with_name(folder.name + ".partial")
    result.trace.write(partial)
    summary = result.summary()
    (partial / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if plots:
        from knowexec.executive.report import plot_run  # matplotlib is slow to import: only when plotting
        plot_run(result.trace, partial / "plots", title=f"{result.task}: {result.status}")
    partial.rename(folder)  # a run folder appears whole or not at all
    result.run_dir = folder
    return folder
