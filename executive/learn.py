"""``knowexec learn LEARNER``: from demonstrations to specs and models in the knowledge base.

A learner is declared once (``Learner``: its name, what it learns, the function that
does it) and gathered in the vocabulary (``Vocabulary.learners``), so ``knowexec learn``
never switches on names. The executive's part is what the learners room may not do
(DESIGN.md): look at the demonstrations' images with the world's perception, and load what
was learned into the knowledge base. The learning itself is ``knowexec.learners``'.

``dough_rolling`` (seed Chapter 2): the twelve variables of every demonstration are
segmented by the BP-HMM (``learners.bphmm``); the dough in the images at the beginning
and end of every roll is perceived (``world.perception``); ``learners.dough_task`` learns
the sequence, direction, constraints, phases, stop metric and models and writes the
segment- and task-level specs with their model files into a folder, which is then loaded.
"""
from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import SetupError


class LearnError(SetupError):
    """Demonstrations a learner cannot learn from (names the folder and the fix)."""


@dataclass
class LearnRequest:
    """What ``knowexec learn`` was asked."""

    demos: Path                     # the folder holding demonstration folders
    out: Path                       # where the learned specs and model files go
    task_name: str                  # the task the learned specs describe
    seed: int = 0
    plots: bool = False
    overwrite: bool = False
    say: Callable[[str], None] = lambda _: None
    options: dict[str, Any] = field(default_factory=dict)   # learner-specific (e.g. iterations, chains)


@dataclass
class LearnOutcome:
    """What a learner wrote and what it says of it."""

    task_file: Path                 # the learned task spec (loaded into the knowledge base)
    files: list[Path]               # every file written (specs, models)
    summary: list[str]              # lines for the terminal
    plots: list[Path] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)   # wall s per stage


@dataclass(frozen=True)
class Learner:
    """A learner ``knowexec learn NAME`` runs: ``learn(request) -> LearnOutcome``."""

    name: str
    doc: str
    learn: Callable[[LearnRequest], LearnOutcome]


# ----------------------------------------------------------------------------- perception

def dough_views(demo: Any) -> list[Any]:
    """The dough in every image of ``demo`` (a ``Demonstration`` read with its images), as
    the learners' ``DoughView``: the world's perception, with the demonstration's own camera
    calibration (``metadata.camera.homography``) and table height (``metadata.world.table_z``)."""
    from knowexec.learners.types import DoughView
    from knowexec.world.dough_table import DoughTableParams
    from knowexec.world.perception import PerceptionError, detect_dough

    camera = demo.metadata.get("camera") or {}
    if "homography" not in camera:
        raise LearnError(f"demonstration {demo.name}: metadata.json has no camera homography, so its images "
                         "cannot be measured; record it with `knowexec demo record` or add camera.homography "
                         "(docs/demonstrations.md)")
    if not demo.images:
        raise LearnError(f"demonstration {demo.name}: no images; the dough's area and principal directions "
                         "come from the top camera's images at the beginning and end of every roll")
    homography = np.asarray(camera["homography"], dtype=float)
    world = demo.metadata.get("world") or {}
    table_z = float(world.get("table_z", DoughTableParams().table_z))
    roi = tuple(world.get("table_xy", DoughTableParams().table_xy))
    views = []
    for image in demo.images:
        try:
            p = detect_dough(image.pixels, homography, table_z, roi_xy=roi)
        except PerceptionError as exc:
            raise LearnError(f"demonstration {demo.name}, image {image.file}: {exc}") from None
        views.append(DoughView.from_percept(p, t=float(image.t), label=image.label, roll=int(image.roll)))
    return views


def read_demonstrations(root: Path, say: Callable[[str], None], *, task: str = "dough_rolling",
                        at_least: int = 2, images: bool = True) -> list[Any]:
    """Every demonstration folder under ``root`` (at least ``at_least``; with their images when
    ``images``), or one message naming ``--demos`` and how to record them for ``task``."""
    from knowexec.knowledge.demos import DemonstrationError
    from knowexec.knowledge.demos.folder import list_demonstrations, read_demonstration

    try:
        folders = list_demonstrations(root)
    except DemonstrationError as exc:
        raise LearnError(f"--demos {root}: {exc}") from None
    if len(folders) < at_least:
        raise LearnError(f"--demos {root}: {len(folders)} demonstration folder(s) found; learning needs at least "
                         f"{at_least} (record them with `knowexec demo record {task} --n 3`)")
    demos = []
    for folder in folders:
        demos.append(read_demonstration(folder, load_images=images))
        shown = f", {len(demos[-1].images)} images" if images else ""
        say(f"read {folder} ({demos[-1].n_samples} samples{shown})")
    return demos


# ----------------------------------------------------------------------------- dough rolling

def _segment_demonstrations(demos: list[Any], request: LearnRequest) -> tuple[list[np.ndarray], Any]:
    """The BP-HMM's state of every sample of every demonstration (seed Section 2.2: all twelve
    variables), and the fit (its transitions and kappa feed eq. 2.1)."""
    from knowexec.learners.bphmm import BPHMMConfig, fit_bphmm

    config = BPHMMConfig(**request.options.get("bphmm", {}))
    fit = fit_bphmm([d.data for d in demos], config, seed=request.seed, progress=request.say)
    states = [np.asarray(s, dtype=int) for s in fit.states]
    for demo, s in zip(demos, states):
        if s.shape[0] != demo.n_samples:
            raise LearnError(f"the segmentation of {demo.name} has {s.shape[0]} states for {demo.n_samples} "
                             "samples (a bug: report it)")
    return states, fit


#: The teacher's phase names as states, when learning from labelled phases.
LABELLED_STATES = {"reach": 0, "roll": 1, "back": 2}


def _states_from_labels(demos: list[Any], request: LearnRequest) -> list[np.ndarray]:
    """Each demonstration's phase labels (``ground_truth/labels.csv``) as states: learning
    from labelled phases instead of the BP-HMM (a labelled recording, or a reference)."""
    from knowexec.knowledge.demos import DemonstrationError
    from knowexec.knowledge.demos.folder import read_ground_truth
    from knowexec.learners.types import states_from_labels

    states = []
    for demo in demos:
        folder = request.demos / demo.name
        try:
            labels = read_ground_truth(folder)
        except DemonstrationError as exc:
            raise LearnError(f"--segmentation labels: {exc}") from None
        unknown = sorted({lab.phase for lab in labels} - set(LABELLED_STATES))
        if unknown:
            raise LearnError(f"--segmentation labels: {folder}: phase(s) {', '.join(unknown)} are not "
                             f"{', '.join(LABELLED_STATES)}")
        states.append(states_from_labels(demo.t, labels, LABELLED_STATES))
    return states


def learn_dough_rolling(request: LearnRequest) -> LearnOutcome:
    """Segment, perceive, learn and write the dough-rolling task (seed Chapter 2)."""
    from knowexec.learners.dough_task import learn_dough_task, plot_learned_task, summary_lines
    from knowexec.learners.types import SegmentedDemo

    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    demos = read_demonstrations(request.demos, request.say)
    views = [dough_views(d) for d in demos]
    timings["read and perceive"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    if request.options.get("segmentation", "bphmm") == "labels":
        states, fit = _states_from_labels(demos, request), None
        timings["segment (labels)"] = time.perf_counter() - t0
    else:
        request.say(f"segmenting {len(demos)} demonstrations with the BP-HMM (twelve variables)")
        states, fit = _segment_demonstrations(demos, request)
        timings["segment (BP-HMM)"] = time.perf_counter() - t0
    segmented = [SegmentedDemo(name=d.name, t=d.t, data=d.data, states=s, views=tuple(v))
                 for d, s, v in zip(demos, states, views)]
    t0 = time.perf_counter()
    learned = learn_dough_task(segmented, fit.transitions if fit else None, fit.kappa if fit else 10.0,
                               request.out, task_name=request.task_name,
                               seed=request.seed, progress=request.say, overwrite=request.overwrite)
    timings["learn and write"] = time.perf_counter() - t0
    plots: list[Path] = []
    if request.plots:
        t0 = time.perf_counter()
        plots = plot_learned_task(learned, segmented, request.out / "plots")
        timings["plots"] = time.perf_counter() - t0
    head = (f"segmentation: {fit.features.shape[1]} primitive(s) over {len(demos)} demonstrations "
            f"(BP-HMM log probability {fit.log_prob:.1f}, chain {fit.chain})" if fit else
            f"segmentation: the labelled phases of {len(demos)} demonstrations (ground_truth/labels.csv)")
    summary = [head, *summary_lines(learned)]
    return LearnOutcome(task_file=learned.task_file, files=list(learned.files), summary=summary, plots=plots,
                        timings=timings)


def learn_robust_grasp_glass(request: LearnRequest) -> LearnOutcome:
    from .learn_impedance import learn_robust_grasp    # the hand's: imported when asked for

    return learn_robust_grasp(request)


def learn_bulb_replacement(request: LearnRequest) -> LearnOutcome:
    from .learn_bulb import learn_bulb_replacement as learn    # the hand's: imported when asked for

    return learn(request)


#: The learners ``knowexec learn`` knows, by name (plugins add theirs: ``vocabulary.add_learner``).
LEARNERS: dict[str, Learner] = {learner.name: learner for learner in (
    Learner("dough_rolling",
            "the dough-rolling task of the seed's Chapter 2 from demonstrations: BP-HMM segmentation, the learned "
            "sequence, rolling direction, task constraints, phase force models and stop area, CDS/GMR models",
            learn_dough_rolling),
    Learner("robust_grasp_glass",
            "the wine glass's relative object stiffness from perturbation demonstrations (Appendix C, eq. 9), "
            "held by the object-level impedance while a second person perturbs it",
            learn_robust_grasp_glass),
    Learner("bulb_replacement",
            "the bulb's variable impedance K(phi) from two-finger demonstrations (Appendix C, eqs. 13-14, Fig. 12), "
            "run by Algorithm 1: turns with the learned constant stiffness until a fingertip slips, then four ramped",
            learn_bulb_replacement),
)}
