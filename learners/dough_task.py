"""The dough-rolling learner (seed Chapter 2): from segmented demonstrations to the
segment-level specs (Table 2.1), the task-level spec (Table 2.2) and their model files,
written into one folder.

The steps, each in its own module:

1. **sequence** (``learners.sequence``): Prim_Idx, the repeated patterns, eq. 2.1 and the
   most probable pattern; its primitives become segments 1..K in that order;
2. **direction and frames** (``learners.sequence``): the principal component the rolls
   follow and each segment's frame (world, or the dough's near/far/centroid direction
   frame) with its attractor, the mean of the demonstrated ends there;
3. **constraints** (``learners.constraints``): per segment and axis of its frame, position
   or force, and λ over the segment; the force-controlled segment's phases by area;
4. **stop metric**: the largest demonstrated area;
5. **models** (``learners.cds``, ``learners.gmm``): per segment a CDS (master, slave,
   coupling) on the position and orientation errors to its attractor, and a GMR of the
   stiffness λ·K_max against the position error; per phase of a force-controlled segment
   a GMR of its force axes against the position error along x (Figure 2.10), on the
   instances' samples every ``model_dt``.

**Conventions of the written models** (those ``primitives.ds_motion`` runs them by). All on
the axes of the segment's frame (the object frame: x along the rolling direction, z up, for
a dough direction frame; the base frame for ``world``), with the position error
``e = p - p_a`` (tool position minus attractor) along them: the CDS (``learners.cds``'s
``rotvec`` layout) on ``e`` and ``o``, the rotation vector of ``R_a^T R_tool``; the
stiffness GMR from ``e`` to λ·K_max (N/m) per axis; the force GMRs from ``e_x`` to the force
the tool applies on the force axes, the feed-forward (pressing down is negative f_z: minus
what the recording's sensor reads, which is what the dough exerts on the pin).

**What else is learned from the data** (documented rules, no constant of the teacher):

* a segment that starts free and ends in contact on an axis stops on that force as well as
  on its attractor (the seed: "the stopping condition does not require only reaching an
  attractor ... but also force information"). The force *at a demonstrated end* is the
  force at the segment's boundary, the first sample of the next segment (sampled at
  100 Hz, the segment's own last sample is often still on the rising flank, anywhere
  between free and touching). "Starts free": the mean force's norm at the segment's start
  below ``contact_force``; "ends in contact": the median over instances of the boundary
  force's magnitude on its largest axis at least ``contact_force``. The stop fires at half
  that median (halfway up the demonstrated contact, so it fires as the force rises
  through the contact rather than after it), on the force the tool *exerts*, which is
  what stop conditions watch (``Observation.force``; minus the recording's reading): a pin
  pressing down on the dough stops on ``force_below: {axis: z, value: -F}``. The attractor on that axis is the end furthest along the approach (so
  the demonstrated contacts happen before it) and the threshold the seed's 2 mm;
* other thresholds: twice the ends' RMS spread, within [2 mm, 30 mm];
* timeout: three times the longest demonstrated instance, at least 5 s; abort: a force
  norm above 1.5 times the largest demonstrated in the segment or the one before it (a
  segment starts where the previous one left the tool), at least 20 N;
* the task's limits: 1.5 times the largest demonstrated force norm and speed; cycles:
  twice the most passes a demonstration made;
* ``cds_motion``'s parameters: ``stiffness`` (its fallback where no model gives one) and
  ``max_stiffness`` (its cap on what the stiffness GMR gives) at K_max, the stiffness
  λ = 1 stands for.
"""
from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from knowexec.knowledge.folders import fresh_dir, swap_into_place
from knowexec.knowledge.gmm import write_lasa_gmm
from knowexec.knowledge.yamlfile import dump_all
from knowexec.transforms import rpy_to_matrix

from . import constraints as cs
from . import sequence as sq
from .gmm import FitError
from .types import LearnerInputError, SegmentedDemo

AXES = ("x", "y", "z")
SEED_THRESHOLD = 0.002          # m, Table 2.3's reaching threshold
FLOOR_MARGIN = 0.002            # m below the lowest demonstrated height a pressing segment may go
FORCE_GAIN = 0.5                # cds_motion's force feedback on a pressing segment (chosen: 5 of 5 fresh
                                # balls to the area with it, 4 of 5 without; NOTES.md)
CLEARANCE_STEP = 0.01           # m between the horizontal distances of a learned clearance
CLEARANCE_MARGIN = 0.005        # m below the lowest demonstrated height at that distance


@dataclass(frozen=True)
class LearnerParams:
    """The learner's settings (module docstring)."""

    min_duration: float = 0.15     # s: runs of a state shorter than this are flicker
    k_max: float = 2000.0          # N/m: the stiffness λ = 1 stands for
    max_phases: int = 3
    min_per_phase: int = 2
    max_components: int = 8        # GMM components tried by BIC (stiffness, force)
    cds_components: int = 6        # ... for each CDS mixture
    model_dt: float = 0.02         # s: the models' sampling period (Table 2.3's dt); data resampled to it
    object_name: str = "dough"
    robot: str = "lwr"
    world: str = "dough_table"
    criterion: cs.CriterionParams = field(default_factory=cs.CriterionParams)


@dataclass(frozen=True, eq=False)
class LearnedSegment:
    """One learned segment: where it goes, what it constrains, how it stops, its files."""

    id: float
    state: int                       # the segmentation's state
    role: str                        # reach | roll | back | segment_<id>
    frame: sq.FrameChoice
    constraints: cs.SegmentConstraints
    instances: tuple[sq.Instance, ...]
    positions: np.ndarray = field(repr=False)     # (M, P, 3) resampled, in the segment's frame
    forces: np.ndarray = field(repr=False)        # (M, P, 3)
    attractor: np.ndarray = field(repr=False)     # (4, 4) as written
    threshold: float = SEED_THRESHOLD
    contact: tuple[str, float] | None = None      # (axis, force the tool exerts) of a contact stop
    timeout: float = 0.0
    abort_force: float = 0.0
    spec_file: Path | None = None
    model_files: tuple[Path, ...] = ()

    @property
    def object(self) -> str:
        return "world" if self.frame.frame == sq.WORLD else "dough"


@dataclass(frozen=True, eq=False)
class LearnedTask:
    """What ``learn_dough_task`` learned and wrote."""

    task_name: str
    sequence: sq.SequenceModel
    direction: sq.Direction
    segments: tuple[LearnedSegment, ...]
    phases: cs.Phases | None
    force_models: dict[int, np.ndarray]          # phase -> (N, 1 + F) training rows of the force GMR
    stop_area: float
    limits: dict[str, float]
    cycles: int
    out_dir: Path
    task_file: Path
    files: tuple[Path, ...]
    params: LearnerParams = field(default_factory=LearnerParams)
    demo_names: tuple[str, ...] = ()

    def segment(self, role: str) -> LearnedSegment:
        for s in self.segments:
            if s.role == role:
                return s
        raise KeyError(role)


# ----------------------------------------------------------------------------- the learner

def learn_dough_task(demos: Sequence[SegmentedDemo], transitions: Sequence[np.ndarray] | None,
                     kappa: float, out_dir: Path, *, task_name: str = "dough_rolling", seed: int = 0,
                     progress: Callable[[str], None] | None = None, overwrite: bool = False,
                     params: LearnerParams = LearnerParams()) -> LearnedTask:
    """Learn the task from ``demos`` and write its specs and models into ``out_dir``
    (atomically: built in a hidden folder beside it and renamed into place; an existing
    ``out_dir`` is replaced only with ``overwrite``). ``transitions`` are the segmenter's
    π^j, one per demonstration (None: the sticky prior's posterior mean of the states,
    ``sequence.transitions_from_states``); ``kappa`` its sticky parameter."""
    say = progress or (lambda _: None)
    out_dir = Path(out_dir)
    demos = list(demos)
    _check_inputs(demos, task_name, out_dir, overwrite)
    dt = float(np.median(np.concatenate([np.diff(d.t) for d in demos])))
    min_length = max(1, int(round(params.min_duration / dt)))
    states = [d.states for d in demos]
    if transitions is None:
        n_states = int(max(s.max() for s in states)) + 1
        transitions = sq.transitions_from_states(states, n_states, kappa=kappa if kappa > 0 else 10.0)

    say("learning the sequence (Prim_Idx, eq. 2.1)")
    model = sq.learn_sequence(states, transitions, kappa, min_length=min_length)
    pass_list = sq.passes(demos, model.sequence, min_length=min_length)
    if len(pass_list) < 2:
        raise LearnerInputError(f"the learned sequence {model.sequence} is done in full only {len(pass_list)} "
                                "time(s) in the demonstrations; the constraints compare at least 2: record more")
    say(f"sequence {model.sequence} in {len(pass_list)} passes; finding the direction and frames")
    direction = sq.choose_frames(demos, pass_list)

    say("extracting the constraints (Section 2.3)")
    per_segment = []
    for j, state in enumerate(model.sequence):
        insts = tuple(p[j] for p in pass_list)
        fc = direction.frames[state]
        pos, frc = _in_frame(demos, insts, fc.frame, direction.principal_component, params.criterion.n_points)
        per_segment.append((state, insts, fc, pos, frc, cs.extract_constraints(pos, frc, params.criterion)))
    roles = _roles([c for *_, c in per_segment])
    stop = sq.stop_area(demos)

    # phases of the force-controlled segments (Figure 2.10)
    phases = None
    force_seg = next((k for k, (*_, c) in enumerate(per_segment) if c.force_axes), None)
    if force_seg is not None:
        _, insts, _, _, frc, c = per_segment[force_seg]
        if all(i.view is not None for i in insts):
            amplitude = np.linalg.norm(frc[:, :, list(c.force_axes)].mean(axis=1), axis=1)
            phases = cs.split_phases([i.view.area for i in insts], amplitude, stop,
                                     max_phases=params.max_phases, min_per_phase=params.min_per_phase)

    peaks = [max(float(np.max(np.linalg.norm(demos[i.demo].data[i.slice(), 6:9], axis=1))) for i in insts)
             for _, insts, *_ in per_segment]
    tmp = _fresh_dir(out_dir)
    try:
        segments, force_rows = [], {}
        for k, (state, insts, fc, pos, frc, c) in enumerate(per_segment):
            role = roles[k]
            seg_id = float(k + 1)
            say(f"segment {seg_id:g} ({role}): fitting its models")
            abort_force = float(max(20.0, 1.5 * max(peaks[k], peaks[k - 1])))   # k - 1: cyclically
            try:
                seg, rows = _learn_segment(demos, seg_id, role, state, insts, fc, pos, frc, c, direction,
                                           phases if k == force_seg else None, tmp, dt, seed, params, abort_force)
            except FitError as exc:
                raise LearnerInputError(f"segment {seg_id:g} ({role}): its models could not be fitted: {exc}",
                                        hint="record more or longer demonstrations of it") from None
            segments.append(seg)
            force_rows.update(rows)
        limits, cycles = _task_limits(demos, pass_list)
        task_data = _task_data(task_name, segments, direction, phases, stop, limits, cycles, params)
        (tmp / f"{task_name}.yaml").write_text(_yaml(task_data), encoding="utf-8")
        swap_into_place(tmp, out_dir)                 # out_dir was checked by _check_inputs
    except OSError as exc:
        raise LearnerInputError(f"{out_dir} could not be written: {exc.strerror or exc}; check free disk "
                                "space and write permission (nothing was written)") from None
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    final = [LearnedSegment(**{**s.__dict__, "spec_file": out_dir / s.spec_file.name,
                               "model_files": tuple(out_dir / m.name for m in s.model_files)})
             for s in segments]
    files = [out_dir / f"{task_name}.yaml"] + [f for s in final for f in (s.spec_file, *s.model_files)]
    return LearnedTask(task_name=task_name, sequence=model, direction=direction, segments=tuple(final),
                       phases=phases, force_models=force_rows, stop_area=stop, limits=limits, cycles=cycles,
                       out_dir=out_dir, task_file=out_dir / f"{task_name}.yaml", files=tuple(files),
                       params=params, demo_names=tuple(d.name for d in demos))


def _check_inputs(demos: list[SegmentedDemo], task_name: str, out_dir: Path, overwrite: bool) -> None:
    if not demos:
        raise LearnerInputError("no demonstrations given: record some with "
                                "`knowexec demo record dough_rolling --n 3`")
    if not task_name or any(ch.isspace() or ch in "/\\" for ch in task_name):
        raise LearnerInputError(f"task name {task_name!r} must be a non-empty word without spaces or slashes")
    if not any(d.views for d in demos):
        raise LearnerInputError("the demonstrations have no dough views: the direction, attractors, phases and "
                                "stop area come from the images at the begin and end of every roll")
    if out_dir.exists() and not overwrite:
        raise LearnerInputError(f"{out_dir} already exists; pass overwrite (--overwrite) to replace it, or "
                                "write to another folder")
    if out_dir.exists() and not out_dir.is_dir():
        raise LearnerInputError(f"{out_dir} exists and is not a folder; choose another output folder")


# ----------------------------------------------------------------------------- per segment

def _frames(demos, insts, frame: str, pc: int) -> list[np.ndarray]:
    return [sq.frame_of(i, demos, frame, pc) for i in insts]


def _in_frame(demos, insts, frame: str, pc: int, n_points: int) -> tuple[np.ndarray, np.ndarray]:
    """(M, P, 3) positions and forces of the instances, resampled, in their frames."""
    pos, frc = [], []
    for i, f in zip(insts, _frames(demos, insts, frame, pc)):
        d = demos[i.demo]
        r, o = f[:3, :3], f[:3, 3]
        sl = i.closed(len(d.t))                        # up to its end boundary
        pos.append(cs.resample(d.t[sl], (d.data[sl, 0:3] - o) @ r, n_points))
        frc.append(cs.resample(d.t[sl], d.data[sl, 6:9] @ r, n_points))
    return np.stack(pos), np.stack(frc)


def _roles(cons: Sequence[cs.SegmentConstraints]) -> list[str]:
    """reach / roll / back when one segment holds a force-controlled axis with one segment
    before and one after it (Figure 2.4); segment_<k> otherwise."""
    force = [k for k, c in enumerate(cons) if c.force_axes]
    if len(cons) == 3 and force == [1]:
        return ["reach", "roll", "back"]
    return [f"segment_{k + 1}" for k in range(len(cons))]


def _boundary_force(demos, insts, frames) -> np.ndarray:
    """(M, 3) the force at each instance's end boundary (the next sample; the last one at
    the end of a recording), in the instance's frame."""
    out = []
    for i, f in zip(insts, frames):
        d = demos[i.demo]
        out.append(d.data[min(i.stop, len(d.t) - 1), 6:9] @ f[:3, :3])
    return np.array(out)


def _contact(c: cs.SegmentConstraints, boundary: np.ndarray, contact_force: float) -> int | None:
    """The axis a segment that starts free ends in contact on (module docstring), or None."""
    if np.linalg.norm(c.mean_force[0]) >= contact_force:
        return None
    level = np.median(np.abs(boundary), axis=0)
    axis = int(np.argmax(level))
    return axis if level[axis] >= contact_force else None


def _learn_segment(demos, seg_id, role, state, insts, fc: sq.FrameChoice, pos, frc, c: cs.SegmentConstraints,
                   direction: sq.Direction, phases: cs.Phases | None, folder: Path, dt: float, seed: int,
                   params: LearnerParams, abort_force: float) -> tuple[LearnedSegment, dict[int, np.ndarray]]:
    from .cds import fit_cds, write_cds
    from .gmm import fit_gmm

    frames = _frames(demos, insts, fc.frame, direction.principal_component)
    attractor = fc.attractor.copy()
    threshold = float(np.clip(2.0 * fc.spread, SEED_THRESHOLD, 0.03))
    contact = None
    boundary = _boundary_force(demos, insts, frames)
    axis = _contact(c, boundary, params.criterion.contact_force)
    if axis is not None:
        sign = float(np.sign(np.median(boundary[:, axis])))
        value = 0.5 * float(np.median(np.abs(boundary[:, axis])))
        # approach against the force: the attractor at the end furthest along the approach
        attractor[axis, 3] = float(fc.ends[:, axis].min() if sign > 0 else fc.ends[:, axis].max())
        threshold = SEED_THRESHOLD
        contact = (AXES[axis], -sign * value)                       # as the tool exerts it (conditions')

    # CDS on the segment frame's axes, every ``step``-th sample
    ra, pa = attractor[:3, :3], attractor[:3, 3]
    step = max(1, int(round(params.model_dt / dt)))
    mdt = step * dt
    e_list, o_list = [], []
    for i, f in zip(insts, frames):
        d = demos[i.demo]
        sl = slice(i.start, i.stop, step)
        p_f = (d.data[sl, 0:3] - f[:3, 3]) @ f[:3, :3]
        r_f = np.einsum("ji,njk->nik", f[:3, :3], rpy_to_matrix(d.data[sl, 3:6]))
        e_list.append(p_f - pa)                                      # e = p - p_a, object axes
        o_list.append(_rotvec(np.einsum("ji,njk->nik", ra, r_f)))
    cds = fit_cds(e_list, o_list, mdt, seed=seed, max_components=params.cds_components)
    prefix = f"{role}_"
    cds_names = write_cds(folder, cds, prefix=prefix)

    # stiffness GMR: position error (segment frame axes) -> λ K_max
    rows = cs.stiffness_samples(pos, pa, c.lam, params.k_max)
    stiff = fit_gmm(rows, max_components=params.max_components, seed=seed)
    stiff_name = f"{role}_stiffnessGMM.txt"
    write_lasa_gmm(folder / stiff_name, stiff)

    models: list[dict[str, Any]] = [
        {"modeltype": "CDS", "modelfile": [
            _modelfile(cds_names[0], mdt, "Master", ("Position", AXES), ("Velocity", AXES)),
            _modelfile(cds_names[1], mdt, "Slave", ("Orientation", AXES), ("Velocity", AXES)),
            _modelfile(cds_names[2], mdt, "Coupling", ("Other", ("*", "*")), ("Other", ("*",)))]},
        {"modeltype": "GMR", "modelfile": [
            _modelfile(stiff_name, mdt, None, ("Position Error", AXES), ("Stiffness", AXES))]},
    ]
    names = [*cds_names, stiff_name]
    force_rows: dict[int, np.ndarray] = {}
    if c.force_axes:
        out_axes = tuple(AXES[a] for a in c.force_axes)
        samples = []                                  # (e_x, forces) every step-th sample of each instance
        for i, f in zip(insts, frames):
            d = demos[i.demo]
            sl = slice(i.start, i.stop, step)
            e_x = (d.data[sl, 0:3] - f[:3, 3]) @ f[:3, 0] - pa[0]
            applied = -(d.data[sl, 6:9] @ f[:3, :3])[:, list(c.force_axes)]   # the tool's force on the dough
            samples.append(np.column_stack([e_x, applied]))
        groups = (phases.assignment if phases is not None else np.ones(len(insts), dtype=int))
        for k in sorted(set(groups.tolist())):
            x = np.concatenate([smp for smp, g in zip(samples, groups) if g == k])
            gmm = fit_gmm(x, max_components=params.max_components, seed=seed)
            name = f"{role}_force_phase{k}GMM.txt"
            write_lasa_gmm(folder / name, gmm)
            names.append(name)
            force_rows[k] = x
            entry = {"modeltype": "GMR", "modelfile": [
                _modelfile(name, mdt, None, ("Position Error", ("x",)), ("Force", out_axes))]}
            if phases is not None:
                entry["phase"] = int(k)
            models.append(entry)

    durations = [demos[i.demo].t[i.stop - 1] - demos[i.demo].t[i.start] for i in insts]
    timeout = float(max(5.0, 3.0 * max(durations)))
    seg = LearnedSegment(id=seg_id, state=state, role=role, frame=fc, constraints=c, instances=insts,
                         positions=pos, forces=frc, attractor=attractor, threshold=threshold, contact=contact,
                         timeout=timeout, abort_force=abort_force, spec_file=folder / f"{role}.yaml",
                         model_files=tuple(folder / n for n in names))
    # cds_motion's parameters: the stiffness λ = 1 stands for, as its fallback and its cap;
    # the demonstrated speeds (never faster than the person; a contact approached as slowly)
    parameters = {"stiffness": [float(params.k_max)] * 3, "max_stiffness": float(params.k_max),
                  **_speeds(demos, insts, pa, frames, contact is not None, free=not c.force_axes)}
    if c.force_axes:
        parameters["force_gain"] = FORCE_GAIN
    if 2 in c.force_axes:
        parameters["floor_height"] = _floor_height(demos, insts, frames)
    if contact is not None and not c.force_axes:
        parameters["clearance"] = _clearance(demos, insts, pa, frames)
    (folder / f"{role}.yaml").write_text(_yaml(_segment_data(seg, models, parameters)), encoding="utf-8")
    return seg, force_rows


def _speeds(demos, insts, p_a: np.ndarray, frames, contact: bool, free: bool) -> dict[str, float]:
    """``max_speed``: the largest 95th-percentile speed of the instances (never faster than the person); for a free
    motion (no force axis) ``min_rate``: 3 / the median duration of an instance (the error
    shrinks to 5 % in one demonstrated duration at least, as the person's motions did; a
    pass under force keeps the learned field's pace, which sets how much it thins); with a contact
    stop also ``approach_speed`` (1.2 x the median over instances of the mean speed in the
    last 0.1 s before the end boundary) and ``approach_radius`` (1.5 x the median distance
    to the attractor at which an instance last moved faster than twice that speed, at least
    2 cm: where the slow approach began)."""
    peaks, finals, starts = [], [], []
    for i, f in zip(insts, frames):
        d = demos[i.demo]
        sl = i.closed(len(d.t))
        t = d.t[sl]
        p = (d.data[sl, 0:3] - f[:3, 3]) @ f[:3, :3]
        if len(t) < 3:
            continue
        v = np.linalg.norm(np.gradient(p, t, axis=0), axis=1)
        peaks.append(float(np.percentile(v, 95)))
        last = t >= t[-1] - 0.1
        finals.append(float(v[last].mean()))
        starts.append((p, v))
    out = {"max_speed": _num(max(0.05, max(peaks)))} if peaks else {}
    durations = [float(demos[i.demo].t[i.closed(len(demos[i.demo].t))][-1] - demos[i.demo].t[i.start]) for i in insts]
    if free and durations and np.median(durations) > 0:      # a rolling pass keeps the DS's own pace
        # the DS's least contraction rate: |e| to 5 % (ln 20 ~ 3) within one demonstrated duration
        out["min_rate"] = _num(3.0 / float(np.median(durations)))
    if contact and finals:
        v_f = float(np.median(finals))
        dist = []
        for p, v in starts:
            fast = np.flatnonzero(v > 2.0 * v_f)
            dist.append(float(np.linalg.norm(p[fast[-1]] - p_a)) if fast.size else 0.0)
        out["approach_speed"] = _num(max(0.01, 1.2 * v_f))
        out["approach_radius"] = _num(max(0.02, 1.5 * float(np.median(dist))))
    return out


def _clearance(demos, insts, p_a: np.ndarray, frames) -> list[list[float]]:
    """``clearance`` of a segment that ends in contact: at horizontal distances r = 0, 1, 2, ...
    cm from the attractor (up to the farthest demonstrated), the lowest height above it of
    any demonstrated sample at least that far away, less ``CLEARANCE_MARGIN`` (so the
    executed approach is never lower, that far out, than the person ever was)."""
    e = np.concatenate([(demos[i.demo].data[i.start:i.stop, 0:3] - f[:3, 3]) @ f[:3, :3] - p_a
                        for i, f in zip(insts, frames)])
    r, z = np.hypot(e[:, 0], e[:, 1]), e[:, 2]
    order = np.argsort(r)[::-1]
    lowest_beyond = np.minimum.accumulate(z[order])[::-1]      # min of z over samples with r' >= r
    r_sorted = r[order][::-1]
    grid = np.arange(0.0, float(r.max()), CLEARANCE_STEP)
    at = np.searchsorted(r_sorted, grid, side="left")
    return [[_num(g), _num(float(lowest_beyond[k]) - CLEARANCE_MARGIN)] for g, k in zip(grid, at)]


def _floor_height(demos, insts, frames) -> float:
    """``floor_height`` of a segment pressing along the table normal: the lowest height of the
    tool above the table (the frame's z) over the instances, less ``FLOOR_MARGIN``: the pin
    is never let lower than the thinnest demonstrated sheet allowed."""
    lowest = min(float(((demos[i.demo].data[i.start:i.stop, 0:3] - f[:3, 3]) @ f[:3, 2]).min())
                 for i, f in zip(insts, frames))
    return _num(lowest - FLOOR_MARGIN)


def _rotvec(r: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations -> (N, 3) rotation vectors."""
    from scipy.spatial.transform import Rotation
    return Rotation.from_matrix(r).as_rotvec()


def _modelfile(name: str, dt: float, gmmtype: str | None, inp: tuple[str, Sequence[str]],
               out: tuple[str, Sequence[str]]) -> dict[str, Any]:
    d: dict[str, Any] = {"name": name, "dt": round(float(dt), 6)}
    if gmmtype is not None:
        d["gmmtype"] = gmmtype
    d["input"] = {"type": inp[0], "dim": list(inp[1])}
    d["output"] = {"type": out[0], "dim": list(out[1])}
    return d


# ----------------------------------------------------------------------------- specs

def _num(x: float, digits: int = 6) -> float:
    v = round(float(x), digits)
    return 0.0 if v == 0 else v


def _segment_data(seg: LearnedSegment, models: list[dict[str, Any]], parameters: dict[str, Any]) -> dict[str, Any]:
    d: dict[str, Any] = {"id": seg.id, "object": seg.object}
    if seg.object != "world":
        d["anchor"] = seg.frame.frame
    d["attractor"] = [[_num(v) for v in row] for row in seg.attractor]
    d["threshold"] = _num(seg.threshold)
    d["model"] = models
    if seg.contact is not None:
        axis, value = seg.contact
        kind = "force_above" if value > 0 else "force_below"
        d["stop"] = {"any": [{"attractor_reached": {}}, {kind: {"axis": axis, "value": _num(value, 3)}}]}
    else:
        d["stop"] = {"attractor_reached": {}}
    d["abort"] = {"force_above": {"axis": "norm", "value": _num(seg.abort_force, 1)}}
    d["timeout"] = _num(seg.timeout, 2)
    d["parameters"] = dict(parameters)
    return d


def _task_limits(demos: Sequence[SegmentedDemo], pass_list) -> tuple[dict[str, float], int]:
    force = max(float(np.max(np.linalg.norm(d.data[:, 6:9], axis=1))) for d in demos)
    speed = 0.0
    for d in demos:
        v = np.gradient(d.data[:, 0:3], d.t, axis=0)
        k = min(5, len(d.t))
        v = np.column_stack([np.convolve(v[:, a], np.ones(k) / k, mode="same") for a in range(3)])
        speed = max(speed, float(np.max(np.linalg.norm(v, axis=1))))
    per_demo: dict[int, int] = {}
    for p in pass_list:
        per_demo[p[0].demo] = per_demo.get(p[0].demo, 0) + 1
    cycles = 2 * max(per_demo.values())
    return {"force": _num(1.5 * force, 1), "speed": _num(1.5 * speed, 3), "for": 0.05}, cycles


def _task_data(task_name, segments, direction: sq.Direction, phases, stop, limits, cycles,
               params: LearnerParams) -> dict[str, Any]:
    obj = params.object_name
    d: dict[str, Any] = {"task": task_name, "name": [obj],
                         "sequence": [s.id for s in segments]}
    if direction.principal_component:
        d["sequence_direction"] = {"object": obj, "principal_component": int(direction.principal_component)}
    if phases is not None:
        d["phase"] = {"by": {"area": obj}, "bounds": [_num(b, 6) for b in phases.bounds]}
    d["stop"] = {"area_at_least": {"object": obj, "value": _num(stop, 6)}}
    d["cycles"] = int(cycles)
    d["robot"] = params.robot
    d["world"] = params.world
    d["limits"] = dict(limits)
    d["segments"] = [s.spec_file.name for s in segments]
    return d


def _yaml(data: dict[str, Any]) -> str:
    return ("# learned by knowexec's dough-rolling learner (learners/dough_task.py) from demonstrations\n"
            + dump_all([data]))


# ----------------------------------------------------------------------------- files

def _fresh_dir(out_dir: Path) -> Path:
    try:
        return fresh_dir(out_dir.parent, f".{out_dir.name}.", ".tmp")
    except OSError as exc:
        raise LearnerInputError(f"{out_dir} cannot be created: {exc.strerror or exc}; check the path and "
                                "write permission") from None


# ----------------------------------------------------------------------------- for people

def summary_lines(learned: LearnedTask) -> list[str]:
    """What was learned, for the terminal (the CLI prints these lines)."""
    m = learned.sequence
    role_of = {s.state: s.role for s in learned.segments}
    lines = []
    for name, idx in zip(learned.demo_names, m.prim_idx):
        lines.append(f"Prim_Idx {name}: {{{', '.join(str(s) for s in idx)}}}")
    pats = "; ".join(f"{{{', '.join(role_of.get(s, str(s)) for s in p)}}} x{c} P={prob:.4g}"
                     for p, c, prob in m.patterns)
    lines.append(f"patterns of {len(m.sequence)} primitives (eq. 2.1, kappa {m.kappa:g}): {pats}")
    lines.append("sequence: " + " -> ".join(f"{s.role} (segment {s.id:g}, state {s.state})" for s in learned.segments))
    d = learned.direction
    if d.principal_component:
        other = {n: f"{v * 100:.1f}" for n, v in d.scores.items()}
        lines.append(f"direction: principal component {d.principal_component} of the dough "
                     f"(ends spread, summed over segments, cm: " +
                     ", ".join(f"PC{n} {v}" for n, v in other.items()) + ")")
    for s in learned.segments:
        where = "world frame" if s.object == "world" else f"dough, {s.frame.frame} end" \
            if s.frame.frame != "centroid" else "dough centroid"
        p = s.attractor[:3, 3]
        lam = s.constraints.lam.mean(axis=0)
        cons = ", ".join(f"{a} {v} (λ {l:.2f})" for a, v, l in zip(AXES, s.constraints.variables, lam))
        stop = f"attractor within {s.threshold * 1e3:.0f} mm"
        if s.contact is not None:
            stop += (f" or the tool's f_{s.contact[0]} {'above' if s.contact[1] > 0 else 'below'} "
                     f"{s.contact[1]:.2f} N")
        lines.append(f"segment {s.id:g} {s.role}: {where}, attractor ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, "
                     f"ends spread {s.frame.spread * 1e3:.1f} mm, {len(s.instances)} instances")
        lines.append(f"  constraints: {cons}; stop: {stop}")
    if learned.phases is not None:
        ph = learned.phases
        counts = np.bincount(ph.assignment, minlength=ph.n_phases + 1)[1:]
        lines.append(f"phases: {ph.n_phases} by area, bounds " + ", ".join(f"{b:.4f}" for b in ph.bounds) +
                     " m² (" + ", ".join(f"phase {k + 1}: {n} rolls" for k, n in enumerate(counts)) + ")")
    lines.append(f"stop: dough area at least {learned.stop_area:.4f} m² (the largest demonstrated)")
    lines.append(f"limits: force {learned.limits['force']:g} N, speed {learned.limits['speed']:g} m/s; "
                 f"at most {learned.cycles} cycles")
    lines.append(f"wrote {learned.task_file} and {len(learned.files) - 1} segment and model files")
    return lines


def plot_learned_task(learned: LearnedTask, demos: Sequence[SegmentedDemo], out_dir: Path) -> list[Path]:
    """The learned task's figures (counterparts of the seed's Figures 2.5-2.12); see
    ``learners.plots``."""
    from .plots import plot_learned_task as plot
    return plot(learned, demos, out_dir)
