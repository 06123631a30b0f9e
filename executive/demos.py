"""Recording demonstrations from the simulated teacher, and importing a user's own.

``record_demonstrations`` runs the teacher of a task in a fresh world per demonstration,
built by the task's scene like any run (its dough from the knowledge base's object spec),
turns each ``TeacherRecording`` into a ``knowledge.demos.Demonstration`` (the open format
of docs/demonstrations.md),
writes it with the teacher's phase labels and settings kept apart in ``ground_truth/``
(``labels.csv``, and ``teacher.json``: the rolling axis and the other settings a learner
must find for itself, never in ``recording.csv`` or ``metadata.json``), and plots it
(Figures 2.3 and 2.1). This is the one place where the world's recordings meet the format,
so ``world/`` and ``knowledge/`` stay leaves.
"""
from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from knowexec.executive.errors import SetupError
from knowexec.knowledge.demos import (
    DemoImage,
    Demonstration,
    PhaseLabel,
    image_file,
    read_ground_truth,
    write_demonstration,
)
from knowexec.knowledge.spec import ObjectSpec
from knowexec.world.dough import DoughParams
from knowexec.world.dough_table import DoughTableWorld
from knowexec.world.scenes import SceneError
from knowexec.world.teacher import Teacher, TeacherParams, TeacherRecording

#: The teacher's settings, beside its labels: ground truth a learner must not read.
TEACHER_TRUTH = "ground_truth/teacher.json"


@dataclass
class DemoRequest:
    """What ``knowexec demo record TASK`` was asked: ``options`` are the demonstrator's own
    (the dough teacher's ``target_area``, ``max_rolls``, ``roll_axis``), None when not given."""

    task: str
    n: int
    out: Path
    seed: int = 0
    obj: ObjectSpec | None = None           # the knowledge base's spec of the demonstrator's object, if any
    plots: bool = True
    overwrite: bool = False
    say: Callable[[str], None] = lambda _: None
    vocabulary: Any = None
    options: dict[str, Any] | None = None


@dataclass(frozen=True)
class DemoSummary:
    """One recorded demonstration as the CLI lists it: its folder, a table row, and what is
    worth a warning (a teacher that stopped short)."""

    folder: Path
    row: dict[str, str]
    warning: str = ""


@dataclass(frozen=True)
class Demonstrator:
    """A simulated teacher ``knowexec demo record TASK`` runs, declared once: the scene it
    demonstrates in, the knowledge-base object it uses when the store has it, and
    ``record(request) -> [DemoSummary]``."""

    task: str
    scene: str
    object: str | None
    description: str
    record: Callable[[DemoRequest], list[DemoSummary]]


class DemoSetupError(SetupError):
    """A demonstration cannot be recorded as asked (names the task or object and the fix)."""


@dataclass(frozen=True)
class RecordedDemo:
    folder: Path
    rolls: int
    areas: list[float]                 # perceived area after each roll (m^2)
    reached_target: bool
    sim_time: float                    # s
    wall_time: float                   # s
    volume_drift: float                # relative change of the dough's true volume
    plots: list[Path]
    start_area: float = 0.0            # perceived area before the first roll (m^2)


def to_demonstration(rec: TeacherRecording, world: DoughTableWorld, *, name: str, task: str,
                     seed: int) -> tuple[Demonstration, list[PhaseLabel]]:
    """A teacher's recording in the open format, and its ground-truth labels apart."""
    cam = world.camera
    images = [DemoImage(file=image_file(im.roll, im.label), t=im.t, label=im.label, roll=im.roll,
                        pixels=im.pixels) for im in rec.images]
    metadata = {
        "task": task, "frame": "base", "source": "simulated teacher", "seed": seed,
        "camera": {"intrinsics": cam.K.tolist(), "pose": np.asarray(cam.pose).tolist(),
                   "homography": world.homography.tolist(), "image_size": [cam.width, cam.height]},
        "world": {"dough": {f.name: getattr(world.params.dough, f.name) for f in fields(DoughParams)},
                  "dough_xy": list(world.params.dough_xy), "table_z": world.params.table_z,
                  "areas_after_roll_m2": rec.areas, "reached_target": rec.reached_target,
                  "true_volume_m3": list(rec.true_volume),
                  "ft_sensor": {name: getattr(world.params.arm, name) for name in
                                ("ft_force_std", "ft_torque_std", "ft_force_drift", "ft_torque_drift")}},
        "notes": "recorded by knowexec's simulated teacher in the DART dough-table world; "
                 "forces and torques are what the dough and table exert on the rolling pin, as a "
                 "wrist F/T sensor reads them (white noise and a bias drifting from zero: "
                 "world.ft_sensor, N, N m and per square-root second)",
    }
    demo = Demonstration(t=rec.t, data=rec.data, rate_hz=rec.rate_hz, images=images,
                         metadata=metadata, name=name)
    labels = [PhaseLabel(lab.t_start, lab.t_end, lab.phase, lab.roll) for lab in rec.labels]
    return demo, labels


def demo_folders(out: Path, n: int, overwrite: bool) -> list[Path]:
    """``out/demo_001`` ... ``demo_n``; DemoSetupError if one exists and ``overwrite`` is not given."""
    folders = [Path(out) / f"demo_{i:03d}" for i in range(1, n + 1)]
    clash = [f for f in folders if f.exists()]
    if clash and not overwrite:
        raise DemoSetupError(f"{clash[0]} already exists; pass --overwrite to replace it, or "
                             "choose another --out")
    return folders


def record_demonstrations(task: str, n: int, out: Path, *, dough: ObjectSpec | None = None,
                          seed: int = 0, teacher: TeacherParams | None = None,
                          plots: bool = True, overwrite: bool = False,
                          say: Callable[[str], None] = lambda _: None,
                          vocabulary: Any = None) -> list[RecordedDemo]:
    """Record ``n`` demonstrations of ``task`` into ``out/demo_001`` ...; demonstration
    ``i`` uses seed ``seed + i`` for its dough, teacher and sensors. ``dough``: the object
    spec of the dough (None: the scene's example dough); ``teacher``: its settings (None:
    the defaults), written to each folder's ``ground_truth/teacher.json``."""
    teacher = TeacherParams() if teacher is None else teacher
    if task != "dough_rolling":
        raise DemoSetupError(f"the dough teacher demonstrates dough_rolling, not {task!r}; "
                             f"demonstrators: {', '.join(sorted(DEMONSTRATORS))}")
    if vocabulary is None:
        from knowexec.executive.vocabulary import default_vocabulary
        vocabulary = default_vocabulary()
    scene = vocabulary.scenes[DEMONSTRATORS[task].scene]
    if n < 1:
        raise DemoSetupError(f"--n must be at least 1, got {n}")
    folders = demo_folders(out, n, overwrite)
    def build(demo_seed: int) -> DoughTableWorld:
        try:
            if dough is None:
                return scene.build(seed=demo_seed)
            return scene.world({dough.object: dough}, seed=demo_seed)
        except SceneError as exc:
            raise DemoSetupError(f"task {task}: {exc}") from None

    build(seed)                                   # a bad dough spec fails before anything is written
    results = []
    for i, folder in enumerate(folders):
        demo_seed = seed + i
        say(f"demonstration {i + 1}/{n} (seed {demo_seed}) -> {folder}")
        wall0 = time.perf_counter()
        world = build(demo_seed)
        rec = Teacher(teacher, seed=demo_seed).demonstrate(world, progress=lambda m: say("  " + m))
        demo, labels = to_demonstration(rec, world, name=folder.name, task=task, seed=demo_seed)
        write_demonstration(folder, demo, labels, overwrite=overwrite)
        write_teacher_truth(folder, teacher, seed=demo_seed)
        written = plot_demonstration(folder, demo, labels, rec) if plots else []
        v0, v1 = rec.true_volume
        results.append(RecordedDemo(folder, len(rec.areas), rec.areas, rec.reached_target,
                                    float(world.t), time.perf_counter() - wall0, v1 / v0 - 1.0, written,
                                    rec.images[0].area if rec.images else 0.0))
    return results


def _record_dough(request: DemoRequest) -> list[DemoSummary]:
    """The dough teacher (Chapter 2) behind the registry: its options are TeacherParams fields."""
    from dataclasses import replace

    options = {k: v for k, v in (request.options or {}).items() if v is not None}
    if "seconds" in options or "turns" in options:
        flag = "--seconds" if "seconds" in options else "--turns"
        raise DemoSetupError(f"{flag} is another demonstrator's (robust_grasp_glass, bulb_replacement); the dough "
                             "teacher rolls until the target area or --max-rolls")
    for name, value in options.items():                  # each refusal names its flag
        try:
            replace(TeacherParams(), **{name: value})
        except (TypeError, ValueError) as exc:
            raise DemoSetupError(f"--{name.replace('_', '-')} {value}: {exc}") from None
    teacher = replace(TeacherParams(), **options)
    results = record_demonstrations(request.task, request.n, request.out, dough=request.obj, seed=request.seed,
                                    teacher=teacher, plots=request.plots, overwrite=request.overwrite,
                                    say=request.say, vocabulary=request.vocabulary)
    return [DemoSummary(r.folder, {
        "demonstration": str(r.folder), "rolls": str(r.rolls),
        "final area cm2": f"{r.areas[-1] * 1e4:.0f}" if r.areas else "-",
        "target reached": "yes" if r.reached_target else "NO",
        "sim s": f"{r.sim_time:.1f}", "wall s": f"{r.wall_time:.1f}", "volume drift": f"{r.volume_drift:+.1e}"},
        "" if r.reached_target else "stopped at the roll limit before the target area") for r in results]


def _record_bulb(request: DemoRequest) -> list[DemoSummary]:
    from .bulb_demos import record_bulb_demos               # the hand's: imported when asked for

    return record_bulb_demos(request)


def _record_perturbation(request: DemoRequest) -> list[DemoSummary]:
    from .impedance_demos import record_perturbation_demos     # the hand's: imported when asked for

    return record_perturbation_demos(request)


#: The tasks a simulated teacher can demonstrate, by name (declared once).
DEMONSTRATORS: dict[str, Demonstrator] = {d.task: d for d in (
    Demonstrator("dough_rolling", "dough_table", "dough",
                 "rolling a dough ball to a target area with a pin (Chapter 2)", _record_dough),
    Demonstrator("robust_grasp_glass", "grasp_table", None,
                 "the wine glass held in the hand while a second person pushes and twists it, tracked at "
                 "240 Hz (Appendix C, Section IV-A)", _record_perturbation),
    Demonstrator("bulb_replacement", "bulb_socket", "bulb",
                 "an E27 bulb turned into its socket with two fingertips, regrasping every turn, tracked at 240 Hz "
                 "with the fingertips' forces (Appendix C, Section V-C)", _record_bulb),
)}


def record(request: DemoRequest) -> list[DemoSummary]:
    """Record ``request.n`` demonstrations of ``request.task`` with its demonstrator."""
    demonstrator = DEMONSTRATORS.get(request.task)
    if demonstrator is None:
        raise DemoSetupError(f"no simulated teacher for task {request.task!r}; "
                             f"known: {', '.join(sorted(DEMONSTRATORS))}")
    if request.n < 1:
        raise DemoSetupError(f"--n must be at least 1, got {request.n}")
    return demonstrator.record(request)


def write_teacher_truth(folder: Path, teacher: TeacherParams, *, seed: int) -> Path:
    """``ground_truth/teacher.json``: the teacher's settings (its rolling axis, target area,
    pace, style) and seed, written atomically (a temporary file renamed into place)."""
    return write_truth(folder, {"roll_axis": teacher.roll_axis, "seed": seed, "teacher": asdict(teacher)})


def write_truth(folder: Path, truth: dict[str, Any]) -> Path:
    """``folder/ground_truth/teacher.json``: what a simulated teacher did (what the learner must
    find), written atomically (a temporary file renamed into place)."""
    path = folder / TEACHER_TRUTH
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(truth, indent=2, default=float) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return path


def read_teacher_truth(folder: Path) -> dict[str, Any]:
    """The teacher's settings of a recorded demonstration (``ground_truth/teacher.json``),
    for evaluating a learner; learners must not read it."""
    path = Path(folder) / TEACHER_TRUTH
    if not path.is_file():
        raise DemoSetupError(f"{folder} has no {TEACHER_TRUTH}: only demonstrations recorded by "
                             "`knowexec demo record` carry the teacher's settings")
    return json.loads(path.read_text(encoding="utf-8"))


def plot_demonstration(folder: Path, demo: Demonstration, labels: list[PhaseLabel] | None = None,
                       rec: TeacherRecording | None = None) -> list[Path]:
    """``plots/recording.png`` (Figure 2.3) and ``plots/dough_evolution.png`` (Figure 2.1)."""
    from knowexec.knowledge.demos import DemonstrationError
    from knowexec.knowledge.demos.plots import plot_dough_evolution, plot_recording
    from knowexec.world.perception import PerceptionError, detect_dough

    if labels is None:
        try:
            labels = read_ground_truth(folder)
        except DemonstrationError:
            labels = []
    out = [plot_recording(demo, folder / "plots" / "recording.png", labels)]
    homography = (demo.metadata.get("camera") or {}).get("homography")
    frames = []
    table_z = float((demo.metadata.get("world") or {}).get("table_z", 0.0))
    chosen = [im for k, im in enumerate(demo.images) if im.pixels is not None
              and (k == 0 or im.label == "end")]   # the start, then the dough after each roll
    for k, im in enumerate(chosen):
        info: dict[str, Any] = {"label": "start" if k == 0 and im.label == "begin"
                                else f"after roll {im.roll}"}
        if homography is not None:
            try:
                info.update(_percept_in_pixels(detect_dough(_rgb(im.pixels), np.asarray(homography), table_z),
                                               np.asarray(homography)))
            except PerceptionError:
                pass
        frames.append((im.pixels, info))
    if frames:
        out.append(plot_dough_evolution(frames, folder / "plots" / "dough_evolution.png"))
    return out


def _rgb(pixels: np.ndarray) -> np.ndarray:
    """A demonstration image as (H, W, 3) uint8 RGB (the format allows grey and RGBA PNGs)."""
    img = np.asarray(pixels)
    if img.ndim == 2:
        img = np.repeat(img[:, :, None], 3, axis=2)
    if img.dtype != np.uint8:
        img = np.clip(img.astype(float) * (255.0 / max(1.0, float(img.max()))), 0, 255).astype(np.uint8)
    return img[:, :, :3]


def _percept_in_pixels(p, homography: np.ndarray) -> dict[str, Any]:
    """The percept's area, contour, centroid and principal axes (to the contour) in pixels."""
    from knowexec.world.camera import apply_homography

    to_px = np.linalg.inv(homography)
    centre = apply_homography(to_px, p.centroid[None, :2])[0]
    ends = [apply_homography(to_px, p.axis_end_points(k)[1:, :2])[0] - centre for k in (0, 1)]
    return {"area": p.area, "contour_px": p.contour_px, "centroid_px": centre,
            "axes_px": np.column_stack(ends)}
