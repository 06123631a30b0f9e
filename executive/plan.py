"""A readable picture of a task's plan (after py_trees' ascii trees)."""
from __future__ import annotations

from knowexec.knowledge.spec import Condition, TaskSpec

from knowexec.executive.binding import primitive_name


def describe_condition(cond: Condition | None, default: str = "") -> str:
    """One line for a condition, in the spec's own terms."""
    if cond is None:
        return default
    if cond.kind in ("all", "any"):
        joiner = " and " if cond.kind == "all" else " or "
        return "(" + joiner.join(describe_condition(c) for c in cond.children) + ")"
    args = ", ".join(f"{k}={v}" for k, v in cond.args.items())
    return f"{cond.kind}({args})"


def plan_tree(task: TaskSpec) -> str:
    """The task as a tree: repeat-until over a sequence of segment behaviours."""
    if task.stop is None:
        head = f"[once] {task.task}  (no task stop: one pass of the sequence)"
    else:
        head = f"[repeat] {task.task}  until {describe_condition(task.stop)}, at most {task.cycles} cycle(s)"
    lines = [head,
             f"    objects: {', '.join(task.name)}   world: {task.world}   robot: {task.robot}"]
    if task.phase is not None:
        lines.append(f"    phase by {task.phase.by}, bounds {list(task.phase.bounds)}")
    lines.append(f"    [sequence] {' -> '.join(f'{i:g}' for i in task.sequence)}")
    for seg_id in task.sequence:
        seg = task.segment(seg_id)
        stop_text = describe_condition(seg.stop, default="attractor_reached()")
        stop_text += f"  [threshold {seg.threshold:g} m]"
        line = f"        --> {seg.id:g} {primitive_name(seg)} on {seg.object}: until {stop_text}"
        if seg.abort is not None:
            line += f"; abort if {describe_condition(seg.abort)}"
        if seg.timeout is not None:
            line += f"; timeout {seg.timeout:g} s"
        lines.append(line)
    return "\n".join(lines)
