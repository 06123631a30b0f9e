"""The hand's primitives (Chapter 3; Appendix E, Section VI-A): ``hfts_grasp`` plans a fingertip
grasp on the object's perceived point cloud in the Hierarchical Fingertip Space, reaches it
and closes the fingers on it; ``hand_move`` moves the palm while the fingers keep their grip.

``hfts_grasp``, in three stages (its ``stage`` signal: 1, 2, 3):

1. **plan** (at ``initialise``, on the cloud the world perceives of the segment's object, its
   own frame): Alg. 1 (``primitives.hfts.plan_grasp``), run again with the next seed until a
   grasp is stable (force closure) and collision free, at most ``max_runs`` times (Figure 14's
   "runs"); the reachability table of the hand comes from its disk cache (built once);
2. **reach**: the palm to the pre-grasp pose, ``approach_distance`` back from the planned palm
   pose along the approach (palm -> the contacts' centroid), the fingers open
   (``open_distance`` out along the contact normals); then the palm to the planned pose;
3. **close**: the fingers to the planned configuration pushed ``squeeze`` m on along minus the
   normals (``world.allegro.squeeze_configuration``): a position-controlled finger presses with
   about its joint stiffness times the joint error when it meets the surface.

The segment's stop (a spec field, e.g. ``fingertips_touching: {count: 3}``) ends it; the
primitive only moves. If no run gave a usable grasp, the hand holds still (``stage`` 0,
``plan_usable`` 0) and the segment ends at its timeout: reaching for an unusable grasp pushes
the object off. Signals: the stage, the plan's Q, residual, runs, planning time and usability.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from knowexec.primitives.base import HAND_JOINTS, ResolvedSegment
from knowexec.world.interface import Command, Observation, Panel

GRASP_SIGNALS = ("stage", "grasp_quality", "grasp_residual", "plan_runs", "plan_time", "plan_usable")
GRASP_PANELS = (Panel("grasp plan", (("grasp_quality", "Q"), ("grasp_residual", "residual"))),
                Panel("stage (0 no usable grasp, 2 reach, 3 close)", (("stage", "stage"),)))


def _positive(params: Any, names: tuple[str, ...]) -> None:
    for n in names:
        v = getattr(params, n)
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{n} must be a finite number > 0, got {v!r}")


@dataclass(frozen=True)
class HFTSGraspParameters:
    """The ``parameters:`` of ``hfts_grasp`` (module doc)."""

    seed: int = 0                       # Alg. 1's random start (run k uses seed + k)
    max_iter: int = 100                 # Alg. 1's iterations per level (Figure 14: 100)
    max_runs: int = 10                  # Alg. 1 runs until a stable, collision-free grasp
    table_size: int = 1_000_000         # hand configurations in the reachability table (cached)
    mu: float = 0.5                     # friction coefficient the grasp is planned with
    approach_distance: float = 0.06     # m the pre-grasp palm stands back along the approach
    open_distance: float = 0.02         # m the fingertips stand out along the normals while reaching
    squeeze: float = 0.012              # m past the contacts the closing fingertips are aimed
    arrived: float = 0.003              # m: the palm counts as at a pose within this (and ARRIVED_ANGLE)
    support_clearance: float = 0.005    # m every link of the planned hand keeps above the surface the object stands on

    def __post_init__(self) -> None:
        for n in ("max_iter", "max_runs", "table_size", "seed"):
            v = getattr(self, n)
            if v < (0 if n in ("seed", "max_iter") else 1):
                raise ValueError(f"{n} must be a whole number >= {0 if n in ('seed', 'max_iter') else 1}, got {v}")
        _positive(self, ("mu", "approach_distance", "open_distance", "squeeze", "arrived", "support_clearance"))


ARRIVED_ANGLE = 0.05                    # rad: the palm counts as turned to a pose within this

#: The eight corners of a unit box's half extents (signs).
_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)


def above_support(model: Any, q: np.ndarray, palm_pose: np.ndarray, clearance: float) -> bool:
    """Whether every link box and fingertip of the hand at ``q``, palm at ``palm_pose`` (object
    frame), stays ``clearance`` above the plane z = 0 the object stands on (its bottom face):
    a grasp HFTS finds under the object (the planner checks the hand against the object only)
    cannot be reached on a table."""
    poses, half = model.link_boxes(q)
    world = palm_pose @ poses                                         # (L, 4, 4)
    corners = np.einsum("lij,lkj->lki", world[:, :3, :3], _CORNERS[None] * half[:, None, :]) + world[:, None, :3, 3]
    tips = (palm_pose @ model.fingertip_frames(q))[:, 2, 3]
    return bool(corners[..., 2].min() > clearance and tips.min() > model.fingertip_radius + clearance)


def _turned(a: np.ndarray, b: np.ndarray) -> float:
    """The angle (rad) between two poses' rotations."""
    c = (np.trace(a[:3, :3].T @ b[:3, :3]) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, c))))


def _translated(pose: np.ndarray, offset: np.ndarray) -> np.ndarray:
    out = pose.copy()
    out[:3, 3] += offset
    return out


@dataclass(frozen=True)
class UsableGrasp:
    """The grasp ``plan_usable_grasp`` settled on, and what it took."""

    plan: Any                   # primitives.hfts.GraspPlan (object frame)
    usable: bool                # force closure, collision free, reached, clear of the support
    runs: int                   # runs of Alg. 1
    seconds: float              # wall time, the table's loading and the HFTS included
    hfts: Any                   # the hierarchy it was planned in
    table: Any                  # the reachability table


def plan_usable_grasp(points: np.ndarray, normals: np.ndarray, model: Any, params: HFTSGraspParameters,
                      *, mesh: Any = None, progress: bool = True) -> UsableGrasp:
    """Alg. 1 on the cloud's HFTS (object frame), run with seeds ``seed``, ``seed + 1``, ... until
    a grasp is usable (module doc), at most ``max_runs`` times; else the best one found (usable
    first, then by Q). ``mesh``: the object's surface for the collision check (else the cloud).
    The same path as ``knowexec grasp plan``."""
    from knowexec.primitives.hfts import build_hfts, plan_grasp, reachability_table
    from knowexec.primitives.hfts.planner import ObjectCollider

    p = params
    t0 = time.perf_counter()
    table = reachability_table(model, size=p.table_size, progress=progress)
    hfts = build_hfts(points, normals, radius=model.fingertip_radius)
    collider = ObjectCollider(mesh=mesh) if mesh is not None else ObjectCollider(points=points)
    best, best_key, run = None, None, 0
    for run in range(p.max_runs):
        plan = plan_grasp(points, normals, hand_model=model, table=table, seed=p.seed + run,
                          max_iter=p.max_iter, hfts=hfts, collider=collider, mu=p.mu)
        usable = plan.success and above_support(model, plan.q, plan.palm_pose, p.support_clearance)
        key = (usable, plan.quality)
        if best is None or key > best_key:
            best, best_key = plan, key
        if usable:
            break
    return UsableGrasp(best, bool(best_key[0]), run + 1, time.perf_counter() - t0, hfts, table)


class HFTSGrasp:
    """Plan a fingertip grasp in the HFTS, reach it, close the fingers (module doc)."""

    name = "hfts_grasp"
    Parameters = HFTSGraspParameters
    output = HAND_JOINTS
    object_kinds = ("rigid",)
    signals = GRASP_SIGNALS
    plot_panels = GRASP_PANELS

    def __init__(self, object_name: str, params: HFTSGraspParameters = HFTSGraspParameters()) -> None:
        self.object_name = object_name
        self.params = params
        self.plan: Any = None

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "HFTSGrasp":
        return cls(segment.object_name, segment.parameters)

    # -- life cycle -------------------------------------------------------------------
    def initialise(self, obs: Observation) -> None:
        from knowexec.world.allegro import squeeze_configuration

        state = obs.objects.get(self.object_name) if obs.objects else None
        hand = obs.hand
        if hand is None or hand.model is None:
            raise ValueError(f"{self.name}: the world has no hand with a kinematic model")
        if state is None or state.points is None:
            raise ValueError(f"{self.name}: the world perceives no point cloud of {self.object_name!r}")
        p, model = self.params, hand.model
        found = plan_usable_grasp(state.points, state.normals, model, p, mesh=state.mesh)
        best = found.plan
        self.plan, self.runs, self.plan_time, self.usable = best, found.runs, found.seconds, found.usable
        if not found.usable:                   # nothing safe to reach for: hold still (the segment times out)
            self.stage = 0
            self._hold = Command(hand_pose=None if hand.palm_pose is None else np.asarray(hand.palm_pose).copy(),
                                 hand_q=None if hand.q_target is None else np.asarray(hand.q_target).copy())
            self._internals = self._signals()
            return
        obj_pose = np.asarray(state.pose, dtype=float)
        self._grasp_palm = obj_pose @ best.palm_pose
        centroid = obj_pose[:3, :3] @ best.contacts.mean(axis=0) + obj_pose[:3, 3]
        approach = centroid - self._grasp_palm[:3, 3]
        approach /= max(float(np.linalg.norm(approach)), 1e-9)
        self._pregrasp_palm = _translated(self._grasp_palm, -p.approach_distance * approach)
        start = np.asarray(hand.palm_pose, dtype=float) if hand.palm_pose is not None else self._pregrasp_palm
        self._above_pregrasp = self._pregrasp_palm.copy()          # over it first: never swept through the object
        self._above_pregrasp[2, 3] = max(float(start[2, 3]), float(self._pregrasp_palm[2, 3]))
        self._waypoints = [self._above_pregrasp, self._pregrasp_palm, self._grasp_palm]
        normals_palm = best.normals @ best.palm_pose[:3, :3]          # R_palm^T n, per row
        self._q_open = squeeze_configuration(model, best.q, normals_palm, p.open_distance)
        self._q_closed = squeeze_configuration(model, best.q, -normals_palm, p.squeeze)
        self.stage = 2
        self._leg = 0
        self._internals = self._signals()

    def _signals(self) -> dict[str, float]:
        plan = self.plan
        return dict(zip(GRASP_SIGNALS, (float(self.stage), float(plan.quality), float(plan.residual),
                                        float(self.runs), float(self.plan_time), float(self.usable))))

    def update(self, obs: Observation) -> Command:
        p = self.params
        if self.stage == 0:
            return self._hold
        palm = obs.hand.palm_pose if obs.hand.palm_pose is not None else None
        if self.stage == 2:
            target = self._waypoints[self._leg]
            if palm is not None and np.linalg.norm(palm[:3, 3] - target[:3, 3]) < p.arrived \
                    and _turned(palm, target) < ARRIVED_ANGLE:
                self._leg += 1
                if self._leg == len(self._waypoints):
                    self.stage = 3
                    self._internals = self._signals()
            return Command(hand_pose=target, hand_q=self._q_open)
        return Command(hand_pose=self._grasp_palm, hand_q=self._q_closed)

    def internals(self) -> dict[str, float]:
        return self._internals

    def terminate(self, status: str) -> None:
        self.status = status


# ----------------------------------------------------------------------------- hand_move

@dataclass(frozen=True)
class HandMoveParameters:
    """The ``parameters:`` of ``hand_move``: the palm's displacement (m, world frame) from
    where the segment starts; the fingers keep the joint set point they had then."""

    displacement: tuple[float, float, float] = (0.0, 0.0, 0.08)

    def __post_init__(self) -> None:
        if len(self.displacement) != 3 or not all(math.isfinite(v) for v in self.displacement):
            raise ValueError(f"displacement needs 3 finite numbers (m), got {list(self.displacement)}")


class HandMove:
    """Move the palm by ``displacement`` holding the grip (a lift, a carry)."""

    name = "hand_move"
    Parameters = HandMoveParameters
    output = HAND_JOINTS
    object_kinds = None
    signals = ("palm_rise",)
    plot_panels = (Panel("palm rise (m)", (("palm_rise", "rise"),)),)

    def __init__(self, params: HandMoveParameters = HandMoveParameters()) -> None:
        self.params = params

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "HandMove":
        return cls(segment.parameters)

    def initialise(self, obs: Observation) -> None:
        hand = obs.hand
        if hand is None or hand.palm_pose is None or hand.q_target is None:
            raise ValueError(f"{self.name}: the world has no hand reporting its palm and joint set point")
        self._start = np.asarray(hand.palm_pose, dtype=float).copy()
        self._target = _translated(self._start, np.asarray(self.params.displacement, dtype=float))
        self._grip = np.asarray(hand.q_target, dtype=float).copy()
        self._internals = {"palm_rise": 0.0}

    def update(self, obs: Observation) -> Command:
        self._internals = {"palm_rise": float(obs.hand.palm_pose[2, 3] - self._start[2, 3])}
        return Command(hand_pose=self._target, hand_q=self._grip)

    def internals(self) -> dict[str, float]:
        return self._internals

    def terminate(self, status: str) -> None:
        self.status = status
