"""The plan tree: what runs a task, what ``kb show`` prints and what ``events.jsonl`` reports.

After py_trees' behaviours and CRAM's plan language. A task's plan (``knowledge.spec.PlanNode``,
the ``plan:`` of SPEC-FORMAT, or the Table 2.2 shorthand compiled by ``task_plan``) becomes
a tree of nodes: segment leaves and the composites ``sequence``, ``try_in_order``,
``retry``, ``repeat_until`` and ``timeout``.

Every node has one life cycle:

* ``setup(run)`` once before the run: leaves bind their primitive and compile their
  conditions against the world, so a task that would fail at start-up fails here, before
  any motion (the preflight);
* ``initialise(tick)`` when it starts (again on every retry or cycle);
* ``update(tick)`` every control tick while it runs, returning a status;
* ``terminate(status)`` once when it ends: ``succeeded``, ``failed``, ``timed_out``, or
  ``preempted`` (its parent stopped it, e.g. a ``timeout``), ``halted`` (Ctrl-C),
  ``safety_stop`` (the safety envelope).

``tick`` drives that cycle; ``stop(status)`` ends a running node from outside, its running
children first. The runner ticks the root once per control tick; the running leaf leaves
its command in ``tick.command`` and the runner steps the world with it. A composite moves
on to its next child within the same tick, so no control tick is lost between segments.

Paths name nodes in events and reasons: ``plan/<root>``, then one element per node, where a
composite with a list of children shows which child is taken, 0-based like the YAML
(``plan/repeat_until/sequence[1]/try_in_order[1]/retry/segment 4``).
"""
from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from knowexec.knowledge.spec import Condition, PlanNode, SegmentSpec, TaskSpec, task_plan

from .binding import attractor_in_world, bind_segment, primitive_name
from .conditions import Check, ConditionContext, ConditionError, compile_condition, default_stop, describe_condition
from .errors import SetupError
from .frames import current_phase, is_perceived, segment_object_pose
from .trace import BASE_COLUMNS

if TYPE_CHECKING:  # pragma: no cover
    from knowexec.world.interface import Command, Observation

    from .runner import RunContext

RUNNING = "running"
SUCCEEDED, FAILED, TIMED_OUT = "succeeded", "failed", "timed_out"
PREEMPTED, HALTED, SAFETY_STOP = "preempted", "halted", "safety_stop"

#: Statuses no composite recovers from: they end the whole run.
FATAL = frozenset({HALTED, SAFETY_STOP})

#: Used when a segment gives no timeout: a runaway segment still ends.
DEFAULT_SEGMENT_TIMEOUT = 60.0


class PlanError(SetupError):
    """A plan that cannot run as specified (names the task, the node and the fix)."""


class TickState:
    """What passes through the tree each control tick: the observation in, the command out."""

    __slots__ = ("obs", "command")

    def __init__(self) -> None:
        self.obs: Observation | None = None
        self.command: Command | None = None


# ----------------------------------------------------------------------------- the node

class Node:
    """A behaviour of the plan: its life cycle is in the module docstring."""

    kind = "node"
    symbol = "[ ]"
    lists_children = False        # its path shows which child runs: sequence[1]/...

    def __init__(self, children: tuple[Node, ...] = (), name: str | None = None) -> None:
        self.children = list(children)
        self.name = name
        self.parent: Node | None = None
        self.path = "plan"
        self.status: str | None = None       # None until first ticked
        self.reason = ""
        self.run: RunContext | None = None
        for child in self.children:
            child.parent = self

    # -- naming ------------------------------------------------------------------------
    @property
    def label(self) -> str:
        return self.name or self.kind

    def _assign_paths(self, path: str) -> None:
        self.path = path
        for i, child in enumerate(self.children):
            here = f"{path}[{i}]" if self.lists_children else path
            child._assign_paths(f"{here}/{child.label}")

    def walk(self) -> Iterator[Node]:
        yield self
        for child in self.children:
            yield from child.walk()

    # -- life cycle --------------------------------------------------------------------
    def setup(self, run: RunContext) -> None:
        """Once, before the run: this node and all below it (raises at the first SetupError)."""
        for node in self.walk():
            node.setup_self(run)

    def setup_self(self, run: RunContext) -> None:
        """This node's own part of the setup (the preflight calls it node by node)."""
        self.run = run

    def initialise(self, tick: TickState) -> None:
        """Called when the node starts running (again after it ended)."""

    def update(self, tick: TickState) -> str:  # pragma: no cover - every node defines it
        raise NotImplementedError

    def terminate(self, status: str) -> None:
        """Called once when the node ends, with its final status."""

    def tick(self, tick: TickState) -> str:
        if self.status != RUNNING:
            self.status, self.reason = RUNNING, ""
            self.initialise(tick)
        status = self.update(tick)
        if status != RUNNING:
            self.status = status
            self.terminate(status)
        return status

    def stop(self, status: str, reason: str = "") -> None:
        """End this node from outside (preempted, halted, safety_stop), running children first."""
        if self.status != RUNNING:
            return
        for child in self.children:
            child.stop(status, reason)
        self.status, self.reason = status, reason or self.reason
        self.terminate(status)

    def describe(self) -> str:
        """One line for ``kb show``."""
        return self.label

    def cycle(self) -> int:
        """The iteration of the nearest enclosing ``repeat_until`` (1 without one)."""
        node = self.parent
        while node is not None:
            if isinstance(node, RepeatUntil):
                return node.iteration
            node = node.parent
        return 1


class Composite(Node):
    """A node with children; its events are node_started / node_ended (the root's are the
    task's, task_started / task_ended, written by the runner)."""

    def initialise(self, tick: TickState) -> None:
        if self.parent is not None:
            self.run.trace.event(self.run.world.t, "node_started", f"{self.path} started",
                                 path=self.path, node=self.kind)

    def terminate(self, status: str) -> None:
        if self.parent is not None:
            self.run.trace.event(self.run.world.t, "node_ended", f"{self.path} {status}: {self.reason}",
                                 path=self.path, node=self.kind, status=status, reason=self.reason)

    @staticmethod
    def _failure(child: Node, status: str) -> str:
        return f"{child.path} {status}: {child.reason}"


class Sequence(Composite):
    """Children in order; fails (with the child's status) at the first that does not succeed."""

    kind, symbol, lists_children = "sequence", "[-]", True

    def initialise(self, tick: TickState) -> None:
        self.index = 0
        super().initialise(tick)

    def update(self, tick: TickState) -> str:
        children = self.children
        while self.index < len(children):
            child = children[self.index]
            status = child.tick(tick)
            if status == RUNNING:
                return RUNNING
            if status != SUCCEEDED:
                self.reason = self._failure(child, status)
                return status
            self.index += 1
        self.reason = f"all {len(children)} step(s) of the sequence succeeded"
        return SUCCEEDED


class TryInOrder(Composite):
    """The first child that succeeds; fails when every child failed."""

    kind, symbol, lists_children = "try_in_order", "[?]", True

    def initialise(self, tick: TickState) -> None:
        self.index = 0
        self.failures: list[str] = []
        super().initialise(tick)

    def update(self, tick: TickState) -> str:
        children = self.children
        while self.index < len(children):
            child = children[self.index]
            status = child.tick(tick)
            if status == RUNNING:
                return RUNNING
            if status == SUCCEEDED:
                self.reason = f"{child.path} succeeded"
                return SUCCEEDED
            if status in FATAL:
                self.reason = self._failure(child, status)
                return status
            self.failures.append(self._failure(child, status))
            self.index += 1
        self.reason = f"all {len(children)} alternative(s) failed: " + "; ".join(self.failures)
        return FAILED


class Decorator(Composite):
    """A composite of one child (``retry``, ``repeat_until``, ``timeout``)."""

    def __init__(self, child: Node, name: str | None = None) -> None:
        super().__init__((child,), name)

    @property
    def child(self) -> Node:
        return self.children[0]


class Retry(Decorator):
    """Its child, and up to ``times`` more attempts after a failure."""

    kind, symbol = "retry", "[R]"

    def __init__(self, child: Node, times: int, name: str | None = None) -> None:
        super().__init__(child, name)
        self.times = times

    def initialise(self, tick: TickState) -> None:
        self.attempt = 1
        super().initialise(tick)

    def update(self, tick: TickState) -> str:
        child = self.child
        while True:
            status = child.tick(tick)
            if status == RUNNING:
                return RUNNING
            if status == SUCCEEDED:
                self.reason = f"succeeded at attempt {self.attempt}"
                return SUCCEEDED
            if status in FATAL or self.attempt > self.times:
                self.reason = f"attempt {self.attempt} of {self.times + 1}: " + self._failure(child, status)
                return status
            self.run.trace.event(self.run.world.t, "retry", f"{self.path}: attempt {self.attempt} {status}, "
                                 f"trying again", path=self.path, attempt=self.attempt + 1)
            self.attempt += 1

    def describe(self) -> str:
        return f"{self.label}  up to {self.times} more attempt(s) after a failure"


class RepeatUntil(Decorator):
    """Its child again and again until ``stop`` holds after a clean pass; fails after ``cycles``.

    Before each check the world perceives (the robot looks at the dough when it is back,
    Section 2.2) and the observation is refreshed."""

    kind, symbol = "repeat_until", "[o]"

    def __init__(self, child: Node, stop: Condition, cycles: int, name: str | None = None,
                 stop_label: str = "stop", where: str = "stop") -> None:
        super().__init__(child, name)
        self.stop_condition, self.cycles = stop, cycles
        self.stop_label = stop_label         # "task stop" for the Table 2.2 shorthand
        self.where = where                   # the spec field of the condition, for messages
        self.iteration = 1
        self._check: Check | None = None

    def _compile(self, tick_obs: Any) -> Check:
        run = self.run
        ctx = ConditionContext(tick_obs.t, None, 0.0, run.object_poses, tick_obs.position,
                               where=f"task {run.task.task}, {self.where}", senses=run.world.senses,
                               signals=frozenset(), field=self.where)
        try:
            return compile_condition(self.stop_condition, ctx, run.vocabulary.conditions)
        except ConditionError as exc:
            raise PlanError(str(exc), field=exc.field, detail=exc.detail) from None

    def setup_self(self, run: RunContext) -> None:
        super().setup_self(run)
        self._compile(run.world.observe())

    def initialise(self, tick: TickState) -> None:
        self.iteration = 1
        self._check = self._compile(tick.obs)
        super().initialise(tick)

    def update(self, tick: TickState) -> str:
        child, run = self.child, self.run
        while True:
            status = child.tick(tick)
            if status == RUNNING:
                return RUNNING
            if status != SUCCEEDED:
                self.reason = f"cycle {self.iteration}: " + self._failure(child, status)
                return status
            run.world.perceive()                       # back home: look again before deciding
            tick.obs = run.world.observe()
            areas = {n: round(float(o.area), 6) for n, o in (tick.obs.objects or {}).items() if o.area is not None}
            if areas:
                run.trace.event(tick.obs.t, "perceived", f"cycle {self.iteration}: perceived "
                                + ", ".join(f"{n} area {a * 1e4:.0f} cm^2" for n, a in areas.items()),
                                cycle=self.iteration, area=areas, path=self.path)
            try:
                holds = self._check(tick.obs, {}, None)
            except ConditionError as exc:
                self.reason = str(exc)
                return FAILED
            if holds:
                self.reason = f"{self.stop_label} holds: {self._check.describe()}"
                return SUCCEEDED
            if self.iteration >= self.cycles:
                self.reason = (f"{self.stop_label} not reached after {self.cycles} cycle(s) "
                               f"({self._check.describe()})")
                return FAILED
            self.iteration += 1

    def describe(self) -> str:
        return f"{self.label}  until {describe_condition(self.stop_condition)}, at most {self.cycles} cycle(s)"


class Timeout(Decorator):
    """Fails its child (preempted) after ``seconds``; otherwise its child's status."""

    kind, symbol = "timeout", "[T]"

    def __init__(self, child: Node, seconds: float, name: str | None = None) -> None:
        super().__init__(child, name)
        self.seconds = seconds

    def initialise(self, tick: TickState) -> None:
        self.t_end = tick.obs.t + self.seconds
        super().initialise(tick)

    def update(self, tick: TickState) -> str:
        child = self.child
        if tick.obs.t >= self.t_end - 1e-12:
            child.stop(PREEMPTED, f"preempted by {self.path} after {self.seconds:g} s")
            self.reason = f"{self.seconds:g} s passed before {child.path} ended"
            return TIMED_OUT
        status = child.tick(tick)
        if status not in (RUNNING, SUCCEEDED):
            self.reason = self._failure(child, status)
        return status

    def describe(self) -> str:
        return f"{self.label}  fails its child after {self.seconds:g} s"


# ----------------------------------------------------------------------------- the leaf

@dataclass
class SegmentOutcome:
    """How one run of a segment ended (the summary's per-segment record)."""

    cycle: int
    segment_id: float
    primitive: str
    status: str
    reason: str
    t_start: float
    t_end: float
    final_distance: float            # end-effector distance to the attractor at the end (m)
    final_internals: dict[str, float]
    path: str = ""


class SegmentLeaf(Node):
    """Runs one segment: its primitive (inside the safety envelope, adapted to the robot) until
    its stop holds (succeeded), its abort holds (failed) or its timeout passes (timed_out)."""

    kind, symbol = "segment", "-->"

    def __init__(self, segment_id: float, name: str | None = None) -> None:
        super().__init__((), name)
        self.segment_id = float(segment_id)
        self.segment: SegmentSpec | None = None

    @property
    def label(self) -> str:
        return self.name or f"segment {self.segment_id:g}"

    # -- setup: bind and compile once, before any motion ------------------------------
    def setup_self(self, run: RunContext) -> None:
        self.bind(run)
        self._compile_conditions(run.world.observe())   # every condition resolves now, or never

    def bind(self, run: RunContext, obs: Any = None) -> None:
        """Find the segment and bind its primitive (inside the envelope, adapted to the robot),
        its attractor placed by what the world perceives now (``executive.frames``)."""
        self.run = run
        task = run.task
        try:
            self.segment = task.segment(self.segment_id)
        except KeyError:
            detail = (f"{self.path}: no segment with id {self.segment_id:g} "
                      f"(segment ids: {', '.join(f'{s.id:g}' for s in task.segments)})")
            raise PlanError(f"task {task.task}, {detail}", field="plan", detail=detail) from None
        obs = run.world.observe() if obs is None else obs
        pose = segment_object_pose(task, self.segment, obs, run.objects[self.segment.object].pose) \
            if self.segment.object in run.objects else None
        self.binding = bind_segment(task, self.segment, run.objects, run.world, run.vocabulary,
                                    limits=task.limits, object_pose=pose, phase=current_phase(task, obs))
        self.primitive, self.guard = self.binding.primitive, self.binding.guard
        seg = self.segment
        self.timeout = seg.timeout if seg.timeout is not None else DEFAULT_SEGMENT_TIMEOUT
        self.columns = BASE_COLUMNS + run.world.trace_columns + tuple(self.binding.signals)
        self.panels = tuple(self.binding.plot_panels) + tuple(run.world.plot_panels)

    def _conditions(self) -> tuple[tuple[str, Condition], ...]:
        seg = self.segment
        return (("stop", seg.stop or default_stop()),) + ((("abort", seg.abort),) if seg.abort else ())

    def _context(self, obs: Any, field_name: str, attractor: Any, signals: frozenset[str] | None) -> ConditionContext:
        run, seg = self.run, self.segment
        return ConditionContext(obs.t, attractor, seg.threshold, run.object_poses, obs.position,
                                where=f"task {run.task.task}, segment {seg.id:g}, {field_name}",
                                senses=run.world.senses, signals=signals, field=field_name)

    def _compile_conditions(self, obs: Any) -> tuple[Check, Check | None]:
        b = self.binding
        checks: dict[str, Check] = {}
        for field_name, cond in self._conditions():
            try:
                checks[field_name] = compile_condition(
                    cond, self._context(obs, field_name, b.attractor_position, frozenset(b.signals)),
                    self.run.vocabulary.conditions)
            except ConditionError as exc:
                raise PlanError(str(exc), field=exc.field, detail=exc.detail) from None
        return checks["stop"], checks.get("abort")

    def condition_problems(self, run: RunContext) -> list[PlanError]:
        """Every stop and abort of this segment that does not compile (for the preflight; also
        when its primitive did not bind: then what a primitive reports is not checked)."""
        seg = self.segment if self.segment is not None else next(
            (s for s in run.task.segments if s.id == self.segment_id), None)
        if seg is None or seg.object not in run.objects:
            return []
        self.run, self.segment = run, seg
        b = getattr(self, "binding", None)
        attractor = b.attractor_position if b else attractor_in_world(seg, run.objects[seg.object])[:3, 3]
        signals = frozenset(b.signals) if b else None
        obs, problems = run.world.observe(), []
        for field_name, cond in self._conditions():
            try:
                compile_condition(cond, self._context(obs, field_name, attractor, signals), run.vocabulary.conditions)
            except ConditionError as exc:
                problems.append(PlanError(str(exc), field=exc.field, detail=exc.detail))
        return problems

    # -- the life cycle -----------------------------------------------------------------
    def initialise(self, tick: TickState) -> None:
        obs = tick.obs
        if is_perceived(self.run.task, self.segment, obs):     # the dough was looked at again
            self.bind(self.run, obs)
        run, seg, b = self.run, self.segment, self.binding
        self._cycle = self.cycle()
        self._phase = current_phase(run.task, obs)
        self.stop_check, self.abort_check = self._compile_conditions(obs)
        self.t0 = obs.t
        self.primitive.initialise(obs)
        self.signals = self.primitive.internals()
        if tuple(self.signals) != b.signals:      # the trace columns are the declared signals
            raise PlanError(f"primitive {b.name}: internals() gives {', '.join(self.signals) or 'nothing'} "
                            f"but it declares signals {', '.join(b.signals) or 'none'}; make them agree")
        self.requested = None                     # the primitive's last command, before the envelope
        self._append = run.trace.begin_segment(self._cycle, seg.id, self.columns, self.panels, self.path).rows.append
        self._trace_values = run.world.trace_values
        self._update, self._internals = self.primitive.update, self.primitive.internals
        core = _innermost(self.primitive)
        self._events = getattr(core, "events", None)             # optional: what the primitive decided
        self._progress_text = getattr(core, "progress_text", None)   # optional: its own progress line
        self._progress_due = run.progress.due
        self._t_timeout = obs.t + self.timeout
        self._last_obs = obs
        stop_text = self.stop_check.describe()
        abort_text = self.abort_check.describe() if self.abort_check else None
        run.trace.event(obs.t, "segment_started",
                        f"cycle {self._cycle}: segment {seg.id:g} ({b.name}) started",
                        cycle=self._cycle, segment=seg.id, primitive=b.name, stop=stop_text,
                        abort=abort_text, timeout=self.timeout, path=self.path,
                        attractor=[round(float(v), 5) for v in b.attractor_position], phase=self._phase)
        run.progress.line(f"  cycle {self._cycle} segment {seg.id:g} {b.name}: until {stop_text}"
                          + (f", abort if {abort_text}" if abort_text else "") + f", timeout {self.timeout:g} s")

    def update(self, tick: TickState) -> str:
        # the hot path: one call per control tick, so locals and bound methods throughout
        obs = tick.obs
        self._last_obs = obs
        signals, requested = self.signals, self.requested
        try:
            abort = self.abort_check
            if abort is not None and abort(obs, signals, requested):
                self.reason = f"abort condition holds: {abort.describe()}"
                return FAILED
            if self.stop_check(obs, signals, requested):
                self.reason = f"stop condition holds: {self.stop_check.describe()}"
                return SUCCEEDED
        except ConditionError as exc:               # a condition this world cannot answer now
            self.reason = str(exc)
            return FAILED
        if obs.t >= self._t_timeout:
            self.reason = (f"no stop after {self.timeout:g} s ({self.stop_check.describe()} not met; at the "
                           f"timeout: {self.stop_check.explain(obs, signals, requested)})")
            return TIMED_OUT
        command = self._update(obs)
        guard = self.guard
        if guard is None:
            self.requested = command
        else:
            self.requested = guard.requested
            if guard.violation:
                self.reason = guard.violation
                return SAFETY_STOP
        self.signals = signals = self._internals()
        if self._events is not None:
            self._record_events(obs.t)
        self._append((obs.t, self._cycle, self.segment_id, *self._trace_values(obs, command), *signals.values()))
        tick.command = command
        if self._progress_due():
            own = self._progress_text
            self.run.progress.show(
                f"  t={obs.t - self.t0:6.2f} s  " + (own() if own is not None else
                f"distance={_distance(obs.position, self.binding.attractor_position) * 1000:7.2f} mm"
                f"  force={_norm(command.force):7.2f} N"))
        return RUNNING

    def _record_events(self, t: float) -> None:
        """The primitive's own events since the last tick (``events()``: (kind, message, data)
        triples, e.g. an adaptation's decision) into ``events.jsonl``, tagged with the segment."""
        for kind, message, data in self._events():
            self.run.trace.event(t, kind, f"cycle {self._cycle}: segment {self.segment_id:g}: {message}",
                                 cycle=self._cycle, segment=self.segment_id, path=self.path, origin="primitive",
                                 **data)
            self.run.progress.line(f"  {message}")

    def terminate(self, status: str) -> None:
        run, seg, b = self.run, self.segment, self.binding
        self.primitive.terminate(status)
        if getattr(self, "_events", None) is not None:
            self._record_events(self._last_obs.t)
        obs = self._last_obs
        run.outcomes.append(SegmentOutcome(
            self._cycle, seg.id, b.name, status, self.reason, self.t0, obs.t,
            _distance(obs.position, b.attractor_position), dict(self.signals), self.path))
        held = {}
        if status == SUCCEEDED:                 # which branches of an any/all held
            held = {"held": self.stop_check.holding(obs, self.signals, self.requested)}
        elif status == FAILED and self.abort_check is not None and self.reason.startswith("abort"):
            held = {"held": self.abort_check.holding(obs, self.signals, self.requested)}
        run.trace.event(obs.t, "segment_ended",
                        f"cycle {self._cycle}: segment {seg.id:g} ({b.name}) {status}: {self.reason}",
                        cycle=self._cycle, segment=seg.id, status=status, reason=self.reason, path=self.path,
                        **held)
        run.progress.line(f"  cycle {self._cycle} segment {seg.id:g} {b.name} {status}: {self.reason}")

    def describe(self) -> str:
        return self.label


def _innermost(primitive: Any) -> Any:
    """The primitive itself inside the envelope's guard and a robot's relay (their ``inner``)."""
    while hasattr(primitive, "inner"):
        primitive = primitive.inner
    return primitive


def _distance(p: Any, q: Any) -> float:
    return math.dist(p.tolist(), q.tolist())


def _norm(v: Any) -> float:
    x, y, z = v.tolist()
    return math.sqrt(x * x + y * y + z * z)


# ----------------------------------------------------------------------------- building

#: Plan node kind -> how to build its behaviour from a ``PlanNode`` and its built children.
BUILDERS: dict[str, Callable[[PlanNode, list[Node], dict[str, str]], Node]] = {
    "segment": lambda p, kids, how: SegmentLeaf(p.segment, p.name),
    "sequence": lambda p, kids, how: Sequence(tuple(kids), p.name),
    "try_in_order": lambda p, kids, how: TryInOrder(tuple(kids), p.name),
    "retry": lambda p, kids, how: Retry(kids[0], p.times, p.name),
    "repeat_until": lambda p, kids, how: RepeatUntil(kids[0], p.stop, p.cycles, p.name, **how),
    "timeout": lambda p, kids, how: Timeout(kids[0], p.seconds, p.name),
}


def build_tree(task: TaskSpec) -> Node:
    """The behaviour tree of ``task``: its ``plan:``, or its Table 2.2 fields compiled to
    ``repeat_until(stop, cycles, sequence(...))`` (just the sequence without a task stop)."""
    shorthand = task.plan is None

    def build(p: PlanNode, field_path: str) -> Node:
        kids = [build(c, f"{field_path}.{p.kind}[{i}]" if p.kind in ("sequence", "try_in_order")
                      else f"{field_path}.{p.kind}.do") for i, c in enumerate(p.children)]
        how = {}
        if p.kind == "repeat_until":
            how = ({"stop_label": "task stop", "where": "stop"} if shorthand
                   else {"stop_label": "stop", "where": f"{field_path}.repeat_until.stop"})
        return BUILDERS[p.kind](p, kids, how)

    root = build(task_plan(task), "plan")
    root._assign_paths(f"plan/{root.label}")
    return root


def render(root: Node, task: TaskSpec) -> str:
    """The tree as text (after py_trees' ascii trees), in the spec's own terms."""
    repeats = isinstance(root, RepeatUntil)
    head = (f"[repeat] {task.task}" if repeats else f"[once] {task.task}  (no task stop: one pass of the plan)"
            if task.plan is None and task.stop is None else f"[once] {task.task}")
    lines = [head, f"    objects: {', '.join(task.name)}   world: {task.world}   robot: {task.robot}"]
    if task.limits is not None:
        lines.append(f"    limits: {task.limits.describe()}")
    if task.phase is not None:
        lines.append(f"    phase by {task.phase.by}, bounds {list(task.phase.bounds)}")

    def add(node: Node, depth: int) -> None:
        pad = "    " * depth
        if isinstance(node, SegmentLeaf):
            lines.append(f"{pad}--> {_segment_line(task, node)}")
            return
        lines.append(f"{pad}{node.symbol} {node.describe()}")
        for child in node.children:
            add(child, depth + 1)

    add(root, 1)
    return "\n".join(lines)


def _segment_line(task: TaskSpec, leaf: SegmentLeaf) -> str:
    try:
        seg = task.segment(leaf.segment_id)
    except KeyError:
        return f"{leaf.label}: no such segment in the task"
    text = describe_condition(seg.stop, default="attractor_reached()") + f"  [threshold {seg.threshold:g} m]"
    line = f"{leaf.label} {primitive_name(seg)} on {seg.object}: until {text}"
    if leaf.name:
        line = f"{leaf.name} (segment {seg.id:g}) {primitive_name(seg)} on {seg.object}: until {text}"
    if seg.abort is not None:
        line += f"; abort if {describe_condition(seg.abort)}"
    if seg.timeout is not None:
        line += f"; timeout {seg.timeout:g} s"
    return line
