"""Demonstrations of a held object under perturbation (Appendix C, Sections IV-A and V-B).

The seed: "an object is grasped by a human demonstrator with eyes closed ... perturbed by
another person randomly and the displacement of the object is recorded" by OptiTrack at
240 Hz. Here the demonstrator is the simulated hand holding the object with its own object
impedance (``PerturbationDemoParams.object_stiffness``, diagonal in the object's frame: the
demonstrator's, kept in ``ground_truth/teacher.json``, never in the recording), the second
person is ``world.perturbation``'s schedule of pushes and twists, and the tracker is
``world.tracker``'s.

**The demonstration is the learned task's run** (``demonstration_documents``,
``perturb_held_object``): the documents ``learn_impedance.task_documents`` writes for the
learned task, with the demonstrator's stiffness and the second person of the demonstration's
seed, run through the executive's ``run_task`` with the tracker attached to the grasp table's
world. So the grasp is ``hfts_grasp``'s -- the same cloud (seed ``cloud_seed`` 0, ``knowexec
run``'s default), the same Alg. 1 seed and table, reached and closed the same way -- and the
learned task run with ``--seed 0`` holds the very grasp the demonstrations held (a test checks
the plan's Q is the same). Measured before this: the demonstrator closed the training grasp
(``grasp_training.plan_training_grasp``, placed at the grasp) while the task's ``hfts_grasp``
planned another one with its default 1e6-entry table; that grasp lost all three contacts within
0.3 s of the handover to ``object_impedance`` (the glass turned ~70 deg) with the demonstrator's
stiffness, eq. 9's and a constant 400 N/m / 0.3 N m/rad alike: the drop of NOTES' first
measurement was the grasp, not the stiffness. With the 2e4 table (the training grasps') the
learned task holds the glass through 20 s of perturbation, even with eq. 9's raw k_rz 0.015.

Each demonstration is written in the open format (docs/demonstrations.md) with the world
as its ``base`` frame: the pose channels are the **tracked object's pose** (x, y, z in m,
roll-pitch-yaw in rad), one row per tracker sample at 240 Hz (a lost sample is no row),
and the wrench channels are **the fingertips' contact forces on the object** summed
(N, and N m about the object's origin): the manipulating force f_f,o of eq. 1, as the seed
measures it through the fingertip sensors. The perturbation's events and the
demonstrator's stiffness go to ``ground_truth/teacher.json``.

A stiffness K under pushes of isotropic spread gives displacements of covariance
proportional to K^-2, so eq. 9 (K ~ covariance^-1) keeps the demonstrator's ordering of
directions but squares its ratios (a property of eq. 9 the learner reports, not a defect
of this record).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from knowexec.knowledge.demos import Demonstration, write_demonstration
from knowexec.world.tracker import PoseTracker, TrackerParams

from .demos import DemoRequest, DemoSetupError, DemoSummary, demo_folders, write_truth
from .hand_demos import fingertip_wrench, tracked_channels

#: The glass's demonstrator: stiffest along the object's y, then z, then x (Fig. 6's ordering),
#: strong enough to carry 150 g on fingertips (N/m; N m/rad).
GLASS_STIFFNESS = (250.0, 900.0, 400.0)
GLASS_ROTATIONAL_STIFFNESS = (0.15, 0.45, 0.15)
#: The perceived cloud the grasp is planned on: ``knowexec run``'s default ``--seed``, so the
#: learned task run with it plans, reaches and closes the very grasp the demonstrations held.
GRASP_CLOUD_SEED = 0


@dataclass(frozen=True)
class PerturbationDemoParams:
    """One demonstration: the object, how long it is perturbed, the demonstrator's impedance
    (diagonal in the object's frame), the grasp (``hfts_grasp``'s Alg. 1 seed on the cloud of
    ``cloud_seed``), the second person (peaks up to ``perturb_force`` N / ``perturb_torque``
    N m, from a quarter of them: the grasp table's ``initial_state``) and the tracker."""

    object: str = "wine_glass"
    seconds: float = 20.0                                   # s perturbed, after the grasp settles
    object_stiffness: tuple[float, float, float] = GLASS_STIFFNESS
    rotational_stiffness: tuple[float, float, float] = GLASS_ROTATIONAL_STIFFNESS
    grasp_stiffness: float = 80.0                           # N/m, K_i of eq. 5
    lift: float = 0.05                                      # m the palm rises before the perturbations
    perturb_force: float = 2.0                              # N, the pushes' largest peak
    perturb_torque: float = 0.04                            # N m, the twists' largest peak
    perturb_start: float = 5.0                              # s of world time the pushes start (the learned task's)
    grasp_seed: int = 0                                     # hfts_grasp's seed (Alg. 1's first run)
    cloud_seed: int = GRASP_CLOUD_SEED                      # the perceived cloud's
    tracker: TrackerParams = field(default_factory=TrackerParams)

    def __post_init__(self) -> None:
        if not self.seconds > 0.0:
            raise ValueError(f"seconds must be > 0, got {self.seconds!r}")
        if not self.perturb_start >= 3.0:
            raise ValueError(f"perturb_start must be >= 3 s (the grasp takes ~2 s, the lift 0.5 s), "
                             f"got {self.perturb_start!r}")
        for name in ("object_stiffness", "rotational_stiffness"):
            v = getattr(self, name)
            if len(v) != 3 or not all(np.isfinite(v)) or min(v) <= 0.0:
                raise ValueError(f"{name} needs 3 numbers > 0 (the diagonal in the object frame), got {v!r}")


@dataclass
class PerturbationRecording:
    """What one demonstration gave: tracker rows (t, x, y, z, qx, qy, qz, qw; NaN when lost),
    the fingertips' wrench on the object at those times, and the schedule's events."""

    rows: np.ndarray               # (N, 8)
    wrench: np.ndarray             # (N, 6) N, N m (world frame, about the object's origin)
    events: list[dict[str, Any]]
    dropped: bool                  # the object fell out of the hand (the hold segment aborted)
    sim_time: float
    grasp: dict[str, Any] = field(default_factory=dict)    # the grasp the hand held (seeds, plan quality)


#: m the object may move in one tick (1 ms) before the simulation counts as diverged (DART puts
#: an identity in place of a non-finite transform: the object then jumps to the origin).
MAX_JUMP = 0.05


class _Diverged(Exception):
    """The simulation lost the object (a non-finite pose): the demonstration ends there."""


class _TrackedWorld:
    """A world observed by the tracker: every observation inside ``window`` (s) is offered to
    the tracker, and a kept sample stores the object's pose and the fingertips' wrench. A
    non-finite object pose (DART diverged, seen after a screwdriver fell) ends the run."""

    def __init__(self, world: Any, tracker: PoseTracker, window: tuple[float, float]) -> None:
        self._world, self._tracker, self._window = world, tracker, window
        self._last: np.ndarray | None = None
        self.rows: list[np.ndarray] = []
        self.wrenches: list[np.ndarray] = []

    def __getattr__(self, name: str) -> Any:
        return getattr(self._world, name)

    def observe(self) -> Any:
        obs = self._world.observe()
        t = self._world.t
        pose = self._world.object.pose()
        jump = self._last is not None and float(np.linalg.norm(pose[:3, 3] - self._last)) > MAX_JUMP
        if jump or not (np.isfinite(pose).all() and np.isfinite(obs.hand.q).all() and np.isfinite(obs.hand.dq).all()):
            raise _Diverged(f"the simulation diverged at t = {t:.3f} s (the object's pose or the hand's joints "
                            f"{'jumped' if jump else 'are not finite'})")
        self._last = pose[:3, 3].copy()
        if self._window[0] <= t <= self._window[1]:
            row = self._tracker.sample(t, pose)
            if row is not None:
                self.rows.append(row)
                self.wrenches.append(fingertip_wrench(obs, pose[:3, 3]))
        return obs


class _TrackedMaker:
    """The grasp table's world builder with the tracker attached to what it builds."""

    def __init__(self, make: Any, attach: Any) -> None:
        self._make, self._attach = make, attach
        self.options = make.options

    def __call__(self, params: Any, **options: Any) -> Any:
        return self._attach(self._make(params, **options))


def demonstration_documents(params: PerturbationDemoParams, seed: int) -> list[dict]:
    """The demonstration as a task: the learned task's documents (``learn_impedance.task_documents``)
    with the demonstrator's stiffness and the second person seeded by ``seed``, perturbing from
    ``params.perturb_start`` for ``params.seconds``."""
    from knowexec.executive.learn_impedance import task_documents

    start = params.perturb_start
    return task_documents(f"{params.object}_perturbation_demonstration", np.asarray(params.object_stiffness),
                          np.asarray(params.rotational_stiffness), hold=start + params.seconds - 1.5,
                          obj=params.object, perturb_start=start, perturb_end=start + params.seconds, perturb_seed=seed,
                          perturb_force=params.perturb_force, perturb_torque=params.perturb_torque,
                          grasp_seed=params.grasp_seed, grasp_stiffness=params.grasp_stiffness, lift=params.lift)


def perturb_held_object(params: PerturbationDemoParams, seed: int, *, say=lambda _: None) -> PerturbationRecording:
    """Run the demonstration task (``demonstration_documents``) through the executive's
    ``run_task`` -- the grasp planned, reached and closed by ``hfts_grasp`` on the cloud of
    ``params.cloud_seed`` exactly as the learned task's run plans it, then held by
    ``object_impedance`` with the demonstrator's stiffness -- and record the object under the
    second person's perturbations with the tracker (module doc)."""
    import tempfile

    import yaml

    from knowexec.executive.runner import RunOptions, run_task
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    vocab = default_vocabulary()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "demonstration.yaml"
        path.write_text(yaml.safe_dump_all(demonstration_documents(params, seed), sort_keys=False))
        obj_spec, task = load_spec_file(path, vocab)
    tracker = PoseTracker(params.tracker, seed=seed)
    tracked: list[_TrackedWorld] = []

    def attach(world: Any) -> _TrackedWorld:
        tracked.append(_TrackedWorld(world, tracker, (params.perturb_start, params.perturb_start + params.seconds)))
        return tracked[-1]

    scene = vocab.scenes["grasp_table"]
    vocab.scenes["grasp_table"] = replace(scene, robots={r: _TrackedMaker(m, attach) for r, m in scene.robots.items()})
    say(f"  grasp (hfts_grasp seed {params.grasp_seed}, cloud seed {params.cloud_seed}), hold, "
        f"{params.seconds:g} s perturbed")
    try:
        result = run_task(task, {obj_spec.object: obj_spec},
                          RunOptions(seed=seed, world_options={"cloud_seed": params.cloud_seed}), vocab)
    except _Diverged as exc:                     # recorded as a drop: what was tracked until then is kept
        say(f"  {exc}")
        (world,) = tracked
        return PerturbationRecording(np.asarray(world.rows, dtype=float).reshape(-1, 8),
                                     np.asarray(world.wrenches, dtype=float).reshape(-1, 6),
                                     world.params.perturbation.record(), True, float(world.t),
                                     {"hfts_seed": params.grasp_seed, "cloud_seed": params.cloud_seed,
                                      "quality": None, "diverged": str(exc)})
    (world,) = tracked
    cols = result.trace.series() if result.trace is not None else {}
    quality = np.asarray(cols.get("grasp_quality", []), dtype=float)
    quality = quality[np.isfinite(quality)]
    grasp = {"hfts_seed": params.grasp_seed, "cloud_seed": params.cloud_seed,
             "quality": float(quality[-1]) if quality.size else None}
    if result.status != "succeeded":
        say(f"  {result.status}: {result.reason}")
    return PerturbationRecording(np.asarray(world.rows, dtype=float).reshape(-1, 8),
                                 np.asarray(world.wrenches, dtype=float).reshape(-1, 6),
                                 world.params.perturbation.record(), result.status != "succeeded",
                                 float(result.sim_time), grasp)


def to_demonstration(rec: PerturbationRecording, *, name: str, task: str, seed: int,
                     params: PerturbationDemoParams) -> Demonstration:
    """The tracked poses and the fingertips' wrench in the open format (lost samples dropped)."""
    t, data, lost = tracked_channels(rec.rows, rec.wrench, name)
    meta = {"task": task, "frame": "base", "source": "simulated perturbation demonstration", "seed": seed,
            "notes": "knowexec's simulated demonstrator holds the object in the Allegro hand (DART) while a "
                     "second person pushes and twists it; x..yaw are the object's pose as an OptiTrack-like "
                     "tracker samples it (240 Hz, lost samples are missing rows), fx..tz the fingertips' "
                     "contact forces on the object summed (N) and their torque about its origin (N m)",
            "world": {"object": params.object, "tracker": asdict(params.tracker), "rows_lost": lost,
                      "dropped": rec.dropped, "grasp": rec.grasp}}
    return Demonstration(t=t, data=data, rate_hz=params.tracker.rate, metadata=meta,
                         name=name)


def write_teacher_truth(folder: Path, params: PerturbationDemoParams, rec: PerturbationRecording,
                        seed: int) -> Path:
    """``ground_truth/teacher.json``: the demonstrator's stiffness and the perturbation events."""
    return write_truth(folder, {"seed": seed, "object": params.object,
                                "object_stiffness": list(params.object_stiffness),
                                "rotational_stiffness": list(params.rotational_stiffness), "events": rec.events})


def record_perturbation_demos(request: DemoRequest, params: PerturbationDemoParams | None = None) -> list[DemoSummary]:
    """``knowexec demo record robust_grasp_glass``: ``request.n`` demonstrations, seeds seed + i."""
    given = {k: v for k, v in (request.options or {}).items() if v is not None}
    unknown = sorted(set(given) - {"seconds"})
    if unknown:
        raise DemoSetupError(f"{request.task}: --{unknown[0].replace('_', '-')} is the dough teacher's; this "
                             "demonstrator takes --seconds")
    if params is None:
        try:
            params = PerturbationDemoParams(**given)
        except ValueError as exc:
            raise DemoSetupError(f"--seconds {given.get('seconds')}: {exc}") from None
    folders = demo_folders(request.out, request.n, request.overwrite)
    out = []
    for i, folder in enumerate(folders):
        seed = request.seed + i
        request.say(f"demonstration {i + 1}/{request.n} (seed {seed}) -> {folder}")
        wall0 = time.perf_counter()
        rec = perturb_held_object(params, seed, say=request.say)
        demo = to_demonstration(rec, name=folder.name, task=request.task, seed=seed, params=params)
        write_demonstration(folder, demo, overwrite=request.overwrite)
        write_teacher_truth(folder, params, rec, seed)
        spread = 1e3 * np.nanstd(rec.rows[:, 1:4], axis=0)
        out.append(DemoSummary(folder, {
            "demonstration": str(folder), "samples": str(len(demo.t)),
            "lost": str(demo.metadata["world"]["rows_lost"]), "events": str(len(rec.events)),
            "spread mm (x, y, z)": ", ".join(f"{s:.1f}" for s in spread),
            "sim s": f"{rec.sim_time:.1f}", "wall s": f"{time.perf_counter() - wall0:.1f}"},
            "the object fell out of the hand" if rec.dropped else ""))
    return out
