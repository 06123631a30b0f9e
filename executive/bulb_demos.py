"""Demonstrations of the bulb replacement (Appendix C, Section V-C): a simulated demonstrator
turns a bulb into its socket with two fingertips, tracked like the seed's OptiTrack and felt
through the fingertips' sensors.

The seed's demonstrator is a person turning the bulb with two fingers; the impedance it is
learned from is theirs. Here the demonstrator is the simulated hand's index and thumb under
``primitives.bulb_turn``'s two-fingertip object impedance with **the demonstrator's own
schedule** (``BulbTeacherParams``, kept in ``ground_truth/teacher.json``, never in the
recording): the person sees the bulb, so its stiffness follows the true completion phi, flat
at k_0 up to the break point phi_b and rising linearly to ``stiffness_ratio`` k_0 at the seat
(Fig. 12's shape), and it squeezes harder as it goes (the grasp gain rising the same way), so
it does not slip; it moves its reference in steps (``steps_per_turn`` a turn: a person sets a
point and lets the bulb come, which is what eqs. 13-14 can identify; a reference that the
bulb follows at a constant lag cannot separate K from x_r) and regrasps every turn, until the
bulb is home. Each demonstration draws its k_0, phi_b and ratio around the defaults (seeded).

The recording is in the open format (docs/demonstrations.md) with the world as its ``base``
frame: the pose channels the **tracked bulb's pose** (world.tracker: 240 Hz, noise, dropouts
as missing rows), the wrench channels **the fingertips' contact forces on the bulb** summed
(N) and their torque about the bulb's origin (N m; tz is about the socket's axis: screwing
in, clockwise seen from above, is negative yaw and negative tz).
"""
from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from knowexec.knowledge.demos import Demonstration, write_demonstration
from knowexec.world.tracker import PoseTracker, TrackerParams

from .demos import DemoRequest, DemoSetupError, DemoSummary, demo_folders, write_truth
from .hand_demos import fingertip_wrench, tracked_channels

TASK = "bulb_replacement"


@dataclass(frozen=True)
class BulbTeacherParams:
    """The demonstrator's impedance schedule (module doc; SI) and its variation between demonstrations."""

    stiffness: float = 0.2                  # N m/rad, k_0 before the break point
    stiffness_ratio: float = 4.0            # k at the seat over k_0 (the seed's 4 N mm/deg upper bound on ~1)
    break_point: float = 0.8                # phi_b, the seed's
    grasp_stiffness: float = 50.0           # N/m, K_g before the break point
    grasp_stiffness_home: float = 190.0     # N/m, K_g at the seat
    stiffness_spread: float = 0.1           # relative std of k_0 between demonstrations
    break_spread: float = 0.02              # std of phi_b
    ratio_spread: float = 0.1               # relative std of the ratio
    steps_per_turn: int = 5                 # the reference's steps in a turn
    turn_angle: float = 35.0                # deg a turn's reference goes
    turn_seconds: float = 1.25              # s
    hold_seconds: float = 0.5               # s recorded after the bulb is home
    max_seconds: float = 120.0              # s of simulation before giving up
    tracker: TrackerParams = field(default_factory=TrackerParams)

    def __post_init__(self) -> None:
        for name in ("stiffness", "grasp_stiffness", "turn_angle", "turn_seconds", "max_seconds"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{name} must be a number > 0, got {v!r}")
        if not self.stiffness_ratio >= 1.0:
            raise ValueError(f"stiffness_ratio must be >= 1 (the stiffness rises after the break), got "
                             f"{self.stiffness_ratio!r}")
        if not 0.0 < self.break_point < 1.0:
            raise ValueError(f"break_point must be in (0, 1), got {self.break_point!r}")
        if self.steps_per_turn < 1:
            raise ValueError(f"steps_per_turn must be >= 1, got {self.steps_per_turn!r}")

    def draw(self, seed: int) -> "TeacherSchedule":
        """This demonstration's schedule: k_0, phi_b and the ratio drawn around the defaults."""
        rng = np.random.default_rng(seed)
        k0 = self.stiffness * float(np.exp(self.stiffness_spread * rng.standard_normal()))
        pb = float(np.clip(self.break_point + self.break_spread * rng.standard_normal(), 0.5, 0.95))
        ratio = max(1.0, self.stiffness_ratio * float(np.exp(self.ratio_spread * rng.standard_normal())))
        return TeacherSchedule(k0, ratio, pb, self.grasp_stiffness, self.grasp_stiffness_home)


@dataclass(frozen=True)
class TeacherSchedule:
    """One demonstration's k(phi) and K_g(phi): flat to ``break_point``, then linear to the seat."""

    stiffness: float
    stiffness_ratio: float
    break_point: float
    grasp_stiffness: float
    grasp_stiffness_home: float

    def rise(self, phi: float) -> float:
        """0 before the break point, 1 at the seat."""
        return max(0.0, (min(phi, 1.0) - self.break_point) / (1.0 - self.break_point))

    def stiffness_at(self, phi: float) -> float:
        return self.stiffness * (1.0 + (self.stiffness_ratio - 1.0) * self.rise(phi))

    def grasp_at(self, phi: float) -> float:
        return self.grasp_stiffness + (self.grasp_stiffness_home - self.grasp_stiffness) * self.rise(phi)


@dataclass
class BulbRecording:
    """What one demonstration gave: tracker rows (t, x, y, z, qx, qy, qz, qw; NaN when lost),
    the fingertips' wrench on the bulb at those times, the true phi there, and how it ended."""

    rows: np.ndarray
    wrench: np.ndarray
    phi: np.ndarray
    home: bool
    turns: int
    sim_time: float


def demonstrate_bulb(world: Any, schedule: TeacherSchedule, params: BulbTeacherParams, seed: int,
                     say=lambda _: None) -> BulbRecording:
    """Turn the bulb of ``world`` (a ``BulbSocketWorld``) home with ``schedule`` (module doc)."""
    from knowexec.primitives.bulb_turn import BulbTurn, BulbTurnParameters

    prim = BulbTurn(BulbTurnParameters(
        rotational_stiffness=schedule.stiffness, rotational_stiffness_max=schedule.stiffness_at(1.0),
        grasp_stiffness=schedule.grasp_stiffness, grasp_stiffness_step=0.0, turn_angle=params.turn_angle,
        turn_seconds=params.turn_seconds, reference_steps=params.steps_per_turn, initial_turn=-12.0,
        max_turns=10_000, after_slip_turns=10_000))
    obs = world.observe()
    prim.initialise(obs)
    tracker = PoseTracker(params.tracker, seed=seed)
    rows, wrenches, phis = [], [], []
    home_since: float | None = None
    next_say = 5.0
    while world.t < params.max_seconds:
        phi = world.object.phi                       # the person sees the bulb
        prim.set_gains(schedule.stiffness_at(phi), schedule.grasp_at(phi))
        world.step(prim.update(obs))
        obs = world.observe()
        pose = world.object.pose()
        row = tracker.sample(world.t, pose)
        if row is not None:
            rows.append(row)
            wrenches.append(fingertip_wrench(obs, pose[:3, 3]))
            phis.append(world.object.phi)
        if world.object.home():
            home_since = world.t if home_since is None else home_since
            if world.t - home_since >= params.hold_seconds:
                break
        if world.t >= next_say:
            say(f"  {world.t:.0f} s: phi {world.object.phi:.2f}, turn {prim.turn + 1}")
            next_say += 5.0
    return BulbRecording(np.asarray(rows, dtype=float), np.asarray(wrenches, dtype=float), np.asarray(phis),
                         bool(world.object.home()), prim.turn, float(world.t))


def to_demonstration(rec: BulbRecording, *, name: str, seed: int, bulb: Any,
                     params: BulbTeacherParams) -> Demonstration:
    """The tracked bulb and the fingertips' wrench in the open format (lost samples dropped)."""
    t, data, lost = tracked_channels(rec.rows, rec.wrench, name)
    meta = {"task": TASK, "frame": "base", "source": "simulated bulb demonstration", "seed": seed,
            "notes": "knowexec's simulated demonstrator turns an E27 bulb into its socket with the index and "
                     "thumb of the Allegro hand (DART), regrasping every turn; x..yaw are the bulb's pose as an "
                     "OptiTrack-like tracker samples it (240 Hz, lost samples are missing rows; screwing in is "
                     "negative yaw), fx..tz the fingertips' contact forces on the bulb summed (N) and their "
                     "torque about the bulb's origin on the socket's axis (N m)",
            "world": {"bulb": {k: getattr(bulb, k) for k in ("pitch", "start_turns", "friction_torque",
                                                              "seat_torque", "break_phase")},
                      "tracker": asdict(params.tracker), "rows_lost": lost, "home": rec.home,
                      "turns": rec.turns}}
    return Demonstration(t=t, data=data, rate_hz=params.tracker.rate, metadata=meta,
                         name=name)


def write_teacher_truth(folder: Path, schedule: TeacherSchedule, params: BulbTeacherParams, seed: int) -> Path:
    """``ground_truth/teacher.json``: the demonstrator's schedule (what the learner must find)."""
    return write_truth(folder, {
        "seed": seed, "units": {"stiffness": "N m/rad", "grasp_stiffness": "N/m"}, **asdict(schedule),
        "stiffness_home": schedule.stiffness_at(1.0), "steps_per_turn": params.steps_per_turn,
        "turn_angle": params.turn_angle})


def record_bulb_demos(request: DemoRequest, params: BulbTeacherParams | None = None) -> list[DemoSummary]:
    """``knowexec demo record bulb_replacement``: ``request.n`` demonstrations, seeds seed + i, on
    the knowledge base's bulb (``request.obj``; else the scene's example) or ``--turns`` out."""
    from knowexec.world.scenes import SceneError, bulb_params, build_scene

    given = {k: v for k, v in (request.options or {}).items() if v is not None}
    unknown = sorted(set(given) - {"turns"})
    if unknown:
        raise DemoSetupError(f"{request.task}: --{unknown[0].replace('_', '-')} is another demonstrator's; the "
                             "bulb demonstrator takes --turns (how many turns out the bulb starts)")
    params = params or BulbTeacherParams()
    try:
        bulb = bulb_params(request.obj) if request.obj is not None else bulb_params(_example_bulb())
        if "turns" in given:
            bulb = replace(bulb, start_turns=float(given["turns"]))
    except (SceneError, ValueError) as exc:
        raise DemoSetupError(f"{request.task}: the bulb: {exc}") from None
    folders = demo_folders(request.out, request.n, request.overwrite)
    out = []
    for i, folder in enumerate(folders):
        seed = request.seed + i
        schedule = params.draw(seed)
        request.say(f"demonstration {i + 1}/{request.n} (seed {seed}) -> {folder}")
        wall0 = time.perf_counter()
        try:
            world = build_scene("bulb_socket", {"bulb": bulb}, seed=seed)
        except SceneError as exc:
            raise DemoSetupError(f"{request.task}: {exc}") from None
        rec = demonstrate_bulb(world, schedule, params, seed, say=request.say)
        demo = to_demonstration(rec, name=folder.name, seed=seed, bulb=bulb, params=params)
        write_demonstration(folder, demo, overwrite=request.overwrite)
        write_teacher_truth(folder, schedule, params, seed)
        out.append(DemoSummary(folder, {
            "demonstration": str(folder), "samples": str(len(demo.t)), "turns": str(rec.turns),
            "home": "yes" if rec.home else "NO", "k_0 N m/rad": f"{schedule.stiffness:.3f}",
            "phi_b": f"{schedule.break_point:.2f}", "sim s": f"{rec.sim_time:.1f}",
            "wall s": f"{time.perf_counter() - wall0:.1f}"},
            "" if rec.home else f"the bulb was not home after {params.max_seconds:g} s"))
    return out


def _example_bulb() -> Any:
    """The shipped bulb's description (knowledge/shipped/hand/bulb.yaml's thread) when no store is given."""
    from knowexec.world.bulb import BulbParams

    return BulbParams(start_turns=1.0, seat_torque=0.15, thread_damping=0.03)
