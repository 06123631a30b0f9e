"""Hold a grasp and keep it under perturbation: the ``grasp_hold`` primitive (Appendix D,
Sections II-III; Appendix E, Sections IV-B and V).

``grasp_hold`` is the object-level impedance controller of ``object_impedance`` (it lifts by
``palm_displacement`` and holds) with the learned grasp-stability estimator in the loop:

* every tactile sample (``estimate_every``, 100 Hz) the grasp ``X = (K, L, S)`` (stiffness,
  rest lengths measured as the fingertip centres' distances to the virtual frame's origin,
  the 57 tactile channels) is scored by the GMM, ``log p(X | Omega)`` (eq. 1 / eq. 18); the
  grasp is unstable below ``unstable_below`` (default: the model's threshold ``te``; Appendix
  E uses -100, 30 above the -130 where its objects began to fall);
* an unstable grasp whose query ``q = (L, S)`` lies within ``gate_distance`` (2) of some
  component (the Mahalanobis gate, eqs. 4-5) gets the stiffness the model expects,
  ``E{K | L, S}`` (GMR, eq. 6), approached at ``stiffness_rate`` and kept in ``stiffness_range``;
* otherwise a fingertip is relocated toward the rest lengths ``L*`` of the closest component
  (by eq. 4), by one of two strategies (``adaptation``):
  - ``local_exploration`` (Appendix D, III-B, the seed's [5]): finger 1 steps along the
    gradient of ``J = sum (L_i - L*_i)^2`` projected on its tangent plane (eqs. 7-8, alpha
    0.03), at most ``N_max`` = 5 steps before the closest component is chosen again; the
    tangent plane's normal is the sensed contact force's direction;
  - ``hfts`` (Appendix E, V, Alg. 2): index and middle fingertip are optimised side by side
    in the object's HFTS (eq. 19 objective, eq. 20 pruning; the better wins); the new contact
    comes from the object's point cloud, so it exists (Fig. 18);
  the fingertip is pulled to its target by a virtual spring of stiffness ``k = d Gamma`` (d
  its distance to the target) superimposed on the grasp controller (Appendix E, V-B); the
  relocation ends when the target is reached, after ``relocation_timeout``, or when the grasp
  is predicted stable again (as in the seed's Fig. 12); the finger's rest length then takes
  the new geometry with the spring's stretch it had;
* ``adaptation: none`` only estimates (the seed's "without adaptation" baseline).

Every decision is an event (``events()``): the verdict when it changes (``stability``: the
log-likelihood, the gate's distance and the verdict), the stiffness set (``stiffness``, at
most every ``report_every`` s), each relocation's start (``relocation``: finger, target,
eq. 19 cost, nodes explored, computation time) and end (``relocated``). Signals add
``log_likelihood``, ``gate`` (the smallest eq. 4 distance), ``mode`` (0 stable, 1 unstable
and not adapting, 2 stiffness adaptation, 3 relocation) and ``relocating`` (the finger, or -1).

The model is the segment's ``model:`` of ``modeltype: grasp_stability`` (its ``gmm.txt`` and
``stability.json``, written by ``knowexec grasp train``).

Measured (``benchmarks/grasp_hold.py``, the shipped ``grasp_and_hold`` on the six test objects,
10 g/s of pepper): with no adaptation bottle1 held 96 g and the milk carton 160 g; Appendix D's
exploration 104 and 71 g, Alg. 2 90 and 38 g. In this DART hand a relocating fingertip mostly
drags the object (the object impedance's share on that finger opposes the slide) and the gate
passes almost no grasp, so the seed's gains (Fig. 17) do not appear; NOTES.md has what was tried.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from knowexec.learners import grasp_stability as gs
from knowexec.primitives.base import ResolvedSegment
from knowexec.primitives.object_impedance import (
    N_TIPS,
    PANELS,
    SIGNALS,
    ObjectImpedance,
    ObjectImpedanceError,
    ObjectImpedanceParameters,
    fingertips_and_jacobians,
    virtual_frame,
)
from knowexec.world.interface import Command, Observation, Panel

MODELTYPE = "grasp_stability"
STABLE, UNSTABLE, STIFFNESS, RELOCATION = 0, 1, 2, 3
MODE_NAMES = {STABLE: "stable", UNSTABLE: "unstable (no adaptation)", STIFFNESS: "stiffness adaptation",
              RELOCATION: "fingertip relocation"}
HOLD_SIGNALS = (*SIGNALS, "log_likelihood", "gate", "mode", "relocating", "shake_acceleration")
HOLD_PANELS = (*PANELS,
               Panel("grasp stability log p(X) (eq. 1)", (("log_likelihood", "log-likelihood"),)),
               Panel("adaptation: mode (0 stable, 2 stiffness, 3 relocation), relocating finger",
                     (("mode", "mode"), ("relocating", "finger"))),
               Panel("shaking: the stroke's acceleration (m/s^2)", (("shake_acceleration", "a"),)))


@dataclass(frozen=True)
class GraspHoldParameters(ObjectImpedanceParameters):
    """The ``parameters:`` of ``grasp_hold``: those of ``object_impedance`` and the adaptation's."""

    adaptation: Literal["none", "local_exploration", "hfts"] = "hfts"
    unstable_below: float | None = None      # log-likelihood; None: the model's fall level + fall_margin, else te
    fall_margin: float | None = None         # above the model's fall_loglik (Appendix E: 30)
    gate_distance: float = gs.GATE_DISTANCE  # eq. 4: likely enough if some f_i is below this
    estimate_every: float = 0.01             # s between estimates (the tactile rate)
    stiffness_range: tuple[float, float] = (10.0, 140.0)   # N/m, where GMR's K is kept (the thumb saturates ~150)
    stiffness_rate: float = 100.0            # N/m per s, the fastest change of K
    spring_gain: float = 100000.0            # Gamma (N/m^2): Alg. 2's relocation spring k = d Gamma
    exploration_stiffness: float = 1000.0    # N/m, Appendix D's fingertip impedance to P1*
    exploration_lead: float = 0.01           # m, the farthest P1* runs ahead of the finger (its steps add up)
    max_spring_force: float = 1.5            # N, either spring's cap
    relocate_after: float = 0.3              # s the verdict "relocate" must hold before a fingertip moves
    relocation_squeeze: float = 1.0          # the share of its squeeze (spring stretch) a finger keeps while it slides
    relocation_reached: float = 0.002        # m: the fingertip centre this close to its target: done
    relocation_timeout: float = 1.0          # s
    exploration_alpha: float = 0.03          # Appendix D's step size alpha
    exploration_steps: int = 5               # Appendix D's N_max
    relocate_fingers: tuple[int, ...] = (0, 1)   # Appendix E: F1 and F2 (relocating the thumb is riskier)
    relocation_epsilon: float | None = None  # eps_R of Alg. 2 (None: its default)
    relocation_beta: float | None = None     # beta of eq. 19 (None: its default)
    relocation_reuse: float = 0.002          # m: contacts this near ones Alg. 2 saw share their R (its memo)
    relocation_table_size: int = 1_000_000   # the reachability table Alg. 2 scores R with (the planner's)
    report_every: float = 0.5                # s between stiffness events
    adapt_after: float = 1.0                 # s after the segment starts (the lift, settling) before judging
    verdict_hold: float = 0.1                # s a verdict must hold before its event (the tactile noise flickers it)
    shake_direction: tuple[float, float, float] | None = None   # world; None: no shaking (Appendix E, Fig. 21)
    shake_frame: Literal["world", "palm"] = "world"   # shake_direction in the world's or the palm's frame (at the start)
    shake_travel: float = 0.1                # m end to end (the seed's 10 cm: accelerate 5, decelerate 5)
    shake_acceleration: tuple[float, float] = (2.0, 8.0)   # m/s^2, from the first to the last (Fig. 22)
    shake_ramp: float = 30.0                 # s over which the acceleration rises
    shake_start: float = 2.0                 # s after the segment starts (after the lift)
    shake_speed: float = 0.5                 # m/s, the palm's top speed (the hand's palm_speed)
    palm_lag: float = 0.05                   # s, the palm's tracking lag (1 / the world's palm gain), led

    def __post_init__(self) -> None:
        super().__post_init__()
        for n in ("gate_distance", "estimate_every", "stiffness_rate", "spring_gain", "exploration_stiffness",
                  "exploration_lead", "max_spring_force",
                  "relocation_reached", "relocation_timeout", "exploration_alpha", "report_every",
                  "verdict_hold"):
            v = getattr(self, n)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"{n} must be a finite number > 0, got {v!r}")
        lo, hi = self.stiffness_range
        if not (0.0 <= lo < hi and math.isfinite(hi)):
            raise ValueError(f"stiffness_range must be [low, high] with 0 <= low < high (N/m), got {[lo, hi]}")
        if self.exploration_steps < 1:
            raise ValueError(f"exploration_steps must be >= 1, got {self.exploration_steps}")
        if self.shake_direction is not None:
            d = np.asarray(self.shake_direction, dtype=float)
            if not (np.all(np.isfinite(d)) and np.linalg.norm(d) > 0.0):
                raise ValueError(f"shake_direction must be a non-zero vector (world), got {list(self.shake_direction)}")
        a0, a1 = self.shake_acceleration
        if not (0.0 < a0 <= a1 and math.isfinite(a1)):
            raise ValueError(f"shake_acceleration must be [first, last] with 0 < first <= last (m/s^2), "
                             f"got {[a0, a1]}")
        for n in ("shake_travel", "shake_ramp", "shake_speed"):
            if not (math.isfinite(getattr(self, n)) and getattr(self, n) > 0.0):
                raise ValueError(f"{n} must be a finite number > 0, got {getattr(self, n)!r}")
        if not 0.0 <= self.relocation_squeeze <= 1.0:
            raise ValueError(f"relocation_squeeze must be in [0, 1], got {self.relocation_squeeze!r}")
        for n in ("shake_start", "palm_lag", "adapt_after", "relocate_after"):
            if not (math.isfinite(getattr(self, n)) and getattr(self, n) >= 0.0):
                raise ValueError(f"{n} must be a finite number >= 0, got {getattr(self, n)!r}")
        if not self.relocate_fingers or any(f not in (0, 1) for f in self.relocate_fingers):
            raise ValueError(f"relocate_fingers must list fingertips 0 (index) and/or 1 (middle) (Appendix E "
                             f"keeps the thumb), got {list(self.relocate_fingers)}")
        if self.relocation_table_size < 1000:
            raise ValueError(f"relocation_table_size must be >= 1000, got {self.relocation_table_size}")


class GraspHoldError(ObjectImpedanceError):
    """A segment ``grasp_hold`` cannot run (names the field and the fix; ``field``: the spec's)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


def stability_model_of(segment: ResolvedSegment) -> gs.StabilityModel:
    """The segment's ``grasp_stability`` model (the folder of its model files), loaded."""
    models = [m for m in segment.models if getattr(m, "modeltype", None) == MODELTYPE]
    if len(models) != 1 or not models[0].modelfile:
        raise GraspHoldError(
            f"segment {segment.id:g}: grasp_hold needs one model of modeltype {MODELTYPE} "
            f"(model: [{{modeltype: {MODELTYPE}, modelfile: [{{name: DIR/gmm.txt, ...}}, "
            f"{{name: DIR/stability.json, ...}}]}}]; `knowexec grasp train` writes DIR); got "
            f"{len(models)}", field="model")
    folder = Path(models[0].modelfile[0].path).parent
    try:
        return gs.load(folder)
    except gs.StabilityError as exc:
        raise GraspHoldError(f"segment {segment.id:g}: model {MODELTYPE}: {exc}", field="model") from None


def unstable_below(params: GraspHoldParameters, model: gs.StabilityModel) -> float | None:
    """The log-likelihood below which a grasp is unstable: ``unstable_below`` if given; else the
    model's fall level plus ``fall_margin`` (Appendix E: objects fell below -130, unstable below
    -100); else the model's ROC threshold te."""
    if params.unstable_below is not None:
        return float(params.unstable_below)
    fall = getattr(model, "fall_loglik", None)
    if params.fall_margin is not None and fall is not None:
        return float(fall) + float(params.fall_margin)
    return None if model.threshold is None else float(model.threshold)


def closest_rest_lengths(model: gs.StabilityModel, X: np.ndarray) -> tuple[int, np.ndarray]:
    """The component closest to the normalised grasp X by eq. 4 and its rest lengths L* (m)."""
    f = gs.mahalanobis_to_components(model, X[None])[0]
    i = int(np.argmin(f))
    mean = model.x_norm.invert(model.gmm.means[i])
    return i, mean[N_TIPS:2 * N_TIPS].copy()


def stroke(length: float, acceleration: float, top_speed: float) -> tuple[float, float]:
    """A stroke of ``length`` m from rest to rest accelerating and decelerating at
    ``acceleration`` (the seed's shaking: speed up over the first half, slow down over the
    second), cruising at ``top_speed`` if it would be passed: (duration s, time to top speed s)."""
    t_half = math.sqrt(length / acceleration)
    if acceleration * t_half <= top_speed:
        return 2.0 * t_half, t_half
    t_acc = top_speed / acceleration
    cruise = (length - acceleration * t_acc ** 2) / top_speed
    return 2.0 * t_acc + cruise, t_acc


def stroke_state(t: float, length: float, acceleration: float, top_speed: float) -> tuple[float, float]:
    """(position m, velocity m/s) ``t`` s into the stroke of ``stroke``."""
    duration, t_acc = stroke(length, acceleration, top_speed)
    t = min(max(t, 0.0), duration)
    v_top = acceleration * t_acc
    if t <= t_acc:
        return 0.5 * acceleration * t * t, acceleration * t
    if t <= duration - t_acc:
        return 0.5 * acceleration * t_acc ** 2 + v_top * (t - t_acc), v_top
    r = duration - t
    return length - 0.5 * acceleration * r * r, acceleration * r


@dataclass
class _Shake:
    """The palm's shaking: strokes between -travel/2 and +travel/2 along a direction."""

    direction: np.ndarray        # (3,) unit, world
    started: float               # s, the stroke's start
    origin: float                # m, where the stroke starts (along direction)
    goal: float                  # m, where it ends
    acceleration: float          # m/s^2 of this stroke


@dataclass
class _Relocation:
    """A fingertip on its way to a new place (palm frame), and why."""

    finger: int
    target: np.ndarray           # (3,) the fingertip centre's target: object frame (hfts), palm frame (local)
    rest_target: np.ndarray      # (3,) the fingertip distances |dp_i| it aims at (L* plus the stretch)
    started: float               # s
    stretch: float               # the finger's spring stretch |dp| - L when it started
    last_tip: np.ndarray | None = None   # (3,) the fingertip's centre at the last tick (the target's frame)
    step: int = 1                # local exploration's steps since the closest component was chosen (1..N_max)
    loops: int = 0               # ... and how often it was chosen again


class GraspHold(ObjectImpedance):
    """Hold, estimate stability, adapt stiffness or relocate a fingertip (module doc)."""

    name = "grasp_hold"
    Parameters = GraspHoldParameters
    object_kinds = ("rigid",)
    signals = HOLD_SIGNALS
    plot_panels = HOLD_PANELS

    def __init__(self, params: GraspHoldParameters, model: gs.StabilityModel, object_name: str) -> None:
        super().__init__(params)
        self.model = model
        self.object_name = object_name
        te = unstable_below(params, model)
        if te is None:
            raise GraspHoldError("grasp_hold: the stability model has no threshold and the segment gives no "
                                 "unstable_below; set parameters.unstable_below (a log-likelihood)")
        self.unstable_below = float(te)
        self._pending: list[tuple[str, str, dict]] = []

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "GraspHold":
        return cls(segment.parameters, stability_model_of(segment), segment.object_name)

    # -- life cycle -------------------------------------------------------------------
    def initialise(self, obs: Observation) -> None:
        super().initialise(obs)
        p = self.params
        self.log_likelihood, self.gate, self.mode = math.nan, math.nan, STABLE
        self._candidate, self._candidate_since, self._reported = STABLE, obs.t, STABLE
        self.relocation: _Relocation | None = None
        self._no_relocation_until = -math.inf     # after Alg. 2 found nothing better, wait a while
        self._next_estimate = obs.t
        self._last_report, self._reported_k = -math.inf, self.stiffness.copy()
        self._k_target = self.stiffness.copy()
        self._t, self._dt = obs.t, 0.001
        self._hfts = None
        if p.adaptation == "hfts":
            self._prepare_hfts(obs)
        self._t0 = obs.t
        self.shake: _Shake | None = None
        self.shake_now = 0.0                      # m/s^2 of the stroke under way (0: not shaking)
        self._hold_internals()

    def _prepare_hfts(self, obs: Observation) -> None:
        """The object's HFTS and the hand's reachability table for Alg. 2 (as the planner made them)."""
        from scipy.spatial import cKDTree

        from knowexec.primitives.hfts import build_hfts, reachability_table
        from knowexec.primitives.hfts.relocation import relocation_index

        state = obs.objects.get(self.object_name) if obs.objects else None
        if state is None or state.points is None:
            raise GraspHoldError(f"{self.name}: adaptation hfts needs the point cloud of {self.object_name!r}, "
                                 "which this world does not perceive; use adaptation: local_exploration")
        model = obs.hand.model
        self._cloud = (np.asarray(state.points, dtype=float), np.asarray(state.normals, dtype=float))
        self._cloud_tree = cKDTree(self._cloud[0])
        self._hfts = build_hfts(*self._cloud, radius=model.fingertip_radius)
        self._table = reachability_table(model, size=self.params.relocation_table_size, progress=False)
        self._relocation_index = relocation_index(self._hfts, model.fingertip_radius)

    def update(self, obs: Observation) -> Command:
        command = super().update(obs)
        self._dt, self._t = (obs.t - self._t if obs.t > self._t else 0.001), obs.t
        if obs.t >= self._next_estimate:
            self._next_estimate = obs.t + self.params.estimate_every
            self._estimate(obs)
        self._stiffness_toward_target()
        if self.relocation is not None:
            command = self._pull_fingertip(obs, command)
        if self.params.shake_direction is not None and obs.t - self._t0 >= self.params.shake_start:
            command = self._shaken(obs, command)
        self._hold_internals()
        return command

    def _shaken(self, obs: Observation, command: Command) -> Command:
        """The palm target moved along the shaking strokes (Appendix E, Fig. 21-22), led by the
        palm's tracking lag so that the palm itself follows the profile."""
        p = self.params
        half = 0.5 * p.shake_travel
        a0, a1 = p.shake_acceleration
        ramp = min(1.0, (obs.t - self._t0 - p.shake_start) / p.shake_ramp)
        sh = self.shake
        if sh is None:
            d = np.asarray(p.shake_direction, dtype=float)
            if p.shake_frame == "palm":                     # e.g. (1, 0, 0): perpendicular to the palm (Fig. 21)
                d = np.asarray(obs.hand.palm_pose, dtype=float)[:3, :3] @ d
            sh = self.shake = _Shake(d / np.linalg.norm(d), obs.t, 0.0, half, a0)
        length = abs(sh.goal - sh.origin)
        duration, _ = stroke(length, sh.acceleration, p.shake_speed)
        if obs.t - sh.started >= duration:                  # the next stroke, at the acceleration of now
            sh.started, sh.origin, sh.goal = obs.t, sh.goal, -sh.goal
            sh.acceleration = a0 + ramp * (a1 - a0)
            length = abs(sh.goal - sh.origin)
        x, v = stroke_state(obs.t - sh.started, length, sh.acceleration, p.shake_speed)
        sign = 1.0 if sh.goal > sh.origin else -1.0
        offset = sh.origin + sign * (x + v * p.palm_lag)
        self.shake_now = sh.acceleration
        target = np.array(command.hand_pose, dtype=float)
        target[:3, 3] += offset * sh.direction
        return Command(hand_torques=command.hand_torques, hand_pose=target)

    def progress_text(self) -> str:
        k = ", ".join(f"{v:.0f}" for v in self.stiffness)
        reloc = "" if self.relocation is None else f"  relocating F{self.relocation.finger + 1}"
        return (f"log p(X)={self.log_likelihood:8.1f}  gate={self.gate:8.2f}  K=({k}) N/m  "
                f"{MODE_NAMES[self.mode]}{reloc}")

    def events(self) -> list[tuple[str, str, dict]]:
        out, self._pending = self._pending, []
        return out

    # -- the estimate and the decision -------------------------------------------------
    def _grasp(self, obs: Observation) -> np.ndarray:
        """The normalised X = (K, L, S) of now (L: the measured rest lengths)."""
        tactile = [tip.tactile for tip in obs.hand.fingertips.values()]
        if any(t is None for t in tactile):
            raise GraspHoldError(f"{self.name}: the hand reports no tactile arrays; the estimator needs them")
        S = np.concatenate(tactile)[None]
        return self.model.features(self.stiffness[None], self.rest[None], S)[0], S

    def _estimate(self, obs: Observation) -> None:
        p = self.params
        if obs.t - self._t0 < p.adapt_after:           # lifting, settling: not judged yet
            self.log_likelihood, self.gate, self.mode = math.nan, math.nan, STABLE
            return
        X, S = self._grasp(obs)
        ll = float(self.model.log_likelihood(X[None])[0])
        gate = float(gs.mahalanobis_to_components(self.model, X[None])[0].min())
        self.log_likelihood, self.gate = ll, gate
        if ll >= self.unstable_below:
            mode = STABLE
        elif p.adaptation == "none":
            mode = UNSTABLE
        elif gate < p.gate_distance:                 # eqs. 4-5: likely enough: the stiffness by GMR (eq. 6)
            mode = STIFFNESS
        else:
            mode = RELOCATION
        if mode != self._candidate:
            self._candidate, self._candidate_since = mode, obs.t
        if (self.relocation is not None and mode != RELOCATION
                and obs.t - self._candidate_since >= p.verdict_hold - 1e-9):
            # stable again, or force adaptation can take over (for verdict_hold s): stop relocating
            # (the seed's Fig. 12, Sec. VI-A.2)
            self._end_relocation(obs, "the grasp is predicted stable" if mode == STABLE else "the gate passes")
        if mode == STIFFNESS:
            k = gs.predict_stiffness(self.model, self.rest[None], S)[0]
            self._k_target = np.clip(k, *p.stiffness_range)
        elif mode == RELOCATION:
            if self.relocation is None:
                held = self._candidate == RELOCATION and obs.t - self._candidate_since >= p.relocate_after - 1e-9
                if held and obs.t >= self._no_relocation_until:      # a dip of the noisy estimate moves nothing
                    self._start_relocation(obs, X)
            elif p.adaptation == "local_exploration":
                self._next_exploration_step(obs, X)
        self.mode = mode
        if self._candidate != self._reported and obs.t - self._candidate_since >= p.verdict_hold - 1e-9:
            self._reported = mode
            self._event("stability", f"grasp {MODE_NAMES[mode]}: log-likelihood {ll:.1f} "
                        f"({'>=' if ll >= self.unstable_below else '<'} {self.unstable_below:g}), "
                        f"gate distance {gate:.2f} ({'<' if gate < p.gate_distance else '>='} {p.gate_distance:g})",
                        verdict=MODE_NAMES[mode], log_likelihood=round(ll, 3), gate=round(gate, 3))

    def _stiffness_toward_target(self) -> None:
        p = self.params
        step = p.stiffness_rate * self._dt
        k = self.stiffness + np.clip(self._k_target - self.stiffness, -step, step)
        if np.any(k != self.stiffness):
            self.stiffness = k
            if self._t - self._last_report >= p.report_every and np.abs(k - self._reported_k).max() > 0.5:
                self._event("stiffness", "stiffness K = (" + ", ".join(f"{v:.1f}" for v in k) + ") N/m "
                            "(toward E{K | L, S}, eq. 6: (" + ", ".join(f"{v:.1f}" for v in self._k_target) + "))",
                            stiffness=[round(float(v), 3) for v in k],
                            target=[round(float(v), 3) for v in self._k_target])
                self._last_report, self._reported_k = self._t, k.copy()

    # -- relocation ---------------------------------------------------------------------
    def _tips(self, obs: Observation) -> tuple[np.ndarray, np.ndarray]:
        return fingertips_and_jacobians(obs.hand.model, obs.hand.q, self._chains)

    def _distance_target(self, X: np.ndarray) -> np.ndarray:
        """The fingertip distances |dp_i| the closest component's rest lengths L* (eq. 4) ask for:
        L* plus each spring's stretch now (|dp_i| - L_i), the squeeze kept where the finger goes."""
        _, rest_target = closest_rest_lengths(self.model, X)
        return rest_target + (self.state.distances - self.rest)

    def _start_relocation(self, obs: Observation, X: np.ndarray) -> None:
        p = self.params
        rest_target = self._distance_target(X)
        tips, _ = self._tips(obs)
        if p.adaptation == "local_exploration":
            finger, info = 0, {}
            target = self._exploration_target(obs, tips, rest_target, finger)
        else:
            found = self._hfts_target(obs, tips, rest_target)
            if found is None:
                return
            finger, target, info = found
        dist = self.state.distances
        here = self._in_target_frame(obs, tips[finger])
        self.relocation = _Relocation(finger, target, rest_target, obs.t, float(dist[finger] - self.rest[finger]),
                                      here)
        how = (f"Alg. 2: eq. 19 value {info['value']:.4f}, {info['explored']} nodes explored, {info['ms']:.2f} ms"
               if info else f"local exploration, alpha {p.exploration_alpha:g}, N_max {p.exploration_steps}")
        self._event("relocation", f"relocate fingertip F{finger + 1} toward the distances of L* (plus the "
                    "springs' stretch) (" + ", ".join(f"{v * 1e3:.1f}" for v in rest_target) + ") mm, now ("
                    + ", ".join(f"{v * 1e3:.1f}" for v in dist) + f") mm; target {np.linalg.norm(target - here) * 1e3:.1f} "
                    f"mm away ({how})",
                    finger=finger, strategy=p.adaptation, rest_target=[round(float(v), 5) for v in rest_target],
                    rest_now=[round(float(v), 5) for v in dist], target=[round(float(v), 5) for v in target], **info)

    def _exploration_target(self, obs: Observation, tips: np.ndarray, rest_target: np.ndarray,
                            finger: int, desired: np.ndarray | None = None) -> np.ndarray:
        """Appendix D's step for finger 1: P1* = P1 - alpha v*, v* the gradient of eq. 7 (eq. 8)
        on the tangent plane; P1 the desired position so far (the steps add up while the finger
        follows), the tangent plane's normal the sensed contact force's direction."""
        from knowexec.primitives.local_exploration import exploration_step

        tip = list(obs.hand.fingertips.values())[finger]
        palm = obs.hand.palm_pose
        f = palm[:3, :3].T @ np.asarray(tip.force, dtype=float)        # the contact force, palm frame
        # the surface normal (outward) is the direction the object pushes the fingertip; without a
        # contact, from the virtual frame's centre toward the fingertip
        out = f if float(np.linalg.norm(f)) > 1e-6 else tips[finger] - tips.mean(axis=0)
        normal = out / float(np.linalg.norm(out))
        at = tips.copy()
        if desired is not None:
            at[finger] = desired
        return exploration_step(at, normal, rest_target, alpha=self.params.exploration_alpha, finger=finger)

    def _palm_to_object(self, obs: Observation) -> np.ndarray:
        """(4, 4) palm frame -> the object's frame, as the world reports the object now."""
        obj = np.asarray(obs.objects[self.object_name].pose, dtype=float)
        return np.linalg.inv(obj) @ np.asarray(obs.hand.palm_pose, dtype=float)

    def _hfts_target(self, obs: Observation, tips: np.ndarray, rest_target: np.ndarray):
        """Alg. 2 for F1 and F2 side by side (the better eq. 19 wins): the target centre, palm frame."""
        from knowexec.primitives.hfts.relocation import plan_relocation

        p, model = self.params, obs.hand.model
        to_object = self._palm_to_object(obs)
        centres = tips @ to_object[:3, :3].T + to_object[:3, 3]
        _, idx = self._cloud_tree.query(centres)
        contacts, normals = self._cloud[0][idx], self._cloud[1][idx]
        kwargs = {}
        if p.relocation_epsilon is not None:
            kwargs["eps_R"] = p.relocation_epsilon
        if p.relocation_beta is not None:
            kwargs["beta"] = p.relocation_beta
        t0 = time.perf_counter()
        choice = plan_relocation(self._hfts, self._table, model, contacts, normals, rest_target,
                                 fingertips=tuple(f for f in p.relocate_fingers), index=self._relocation_index,
                                 reuse_within=p.relocation_reuse, **kwargs)
        ms = (time.perf_counter() - t0) * 1e3
        found = choice.best
        if not found.moved:                            # no reachable place beats where the fingertips are
            self._event("relocation_none", "Alg. 2 found no better place for F1 or F2 "
                        f"({sum(c.explored for c in choice.candidates)} nodes explored, {ms:.2f} ms)",
                        ms=round(ms, 3))
            self._no_relocation_until = obs.t + p.relocation_timeout
            return None
        target = np.asarray(found.point) + model.fingertip_radius * np.asarray(found.normal)   # object frame
        return int(found.fingertip), target, {"value": float(found.value),
                                              "explored": int(sum(c.explored for c in choice.candidates)),
                                              "ms": round(ms, 3), "moved": bool(found.moved)}

    def _in_target_frame(self, obs: Observation, point: np.ndarray) -> np.ndarray:
        """A palm-frame point in the frame relocation targets live in: the object's for Alg. 2
        (its contacts are on the object: they move with it), the palm's for Appendix D (it knows
        no object)."""
        if self.params.adaptation != "hfts":
            return np.asarray(point, dtype=float).copy()
        m = self._palm_to_object(obs)
        return m[:3, :3] @ point + m[:3, 3]

    def _next_exploration_step(self, obs: Observation, X: np.ndarray) -> None:
        """One more step of Appendix D's exploration; after N_max steps the closest component is
        chosen again (eq. 4) and the steps start over from where the finger is."""
        r = self.relocation
        tips, _ = self._tips(obs)
        if r.step >= self.params.exploration_steps:
            r.rest_target = self._distance_target(X)
            r.step, r.loops = 0, r.loops + 1
        desired = self._exploration_target(obs, tips, r.rest_target, r.finger, r.target)
        lead = desired - tips[r.finger]                  # the desired point runs ahead at most max_lead
        n = float(np.linalg.norm(lead))
        r.target = desired if n <= self.params.exploration_lead else tips[r.finger] + lead * (
            self.params.exploration_lead / n)
        r.step += 1

    def _pull_fingertip(self, obs: Observation, command: Command) -> Command:
        """Move the relocating fingertip: Alg. 2's virtual spring k = d Gamma (Appendix E, V-B),
        or Appendix D's fingertip impedance, as finger torques J^T f on top of the grasp
        controller's. Its rest length follows it (the same squeeze wherever it is)."""
        r, p = self.relocation, self.params
        tips, jac = self._tips(obs)
        here = self._in_target_frame(obs, tips[r.finger])
        to_palm = np.eye(3) if p.adaptation != "hfts" else self._palm_to_object(obs)[:3, :3].T
        delta = to_palm @ (r.target - here)                                # palm frame
        d = float(np.linalg.norm(delta))
        if p.adaptation == "hfts" and (d < p.relocation_reached or obs.t - r.started > p.relocation_timeout):
            self._end_relocation(obs, "reached" if d < p.relocation_reached else "timed out")
            return command
        if p.adaptation == "hfts":
            force = p.spring_gain * d * delta                              # k = d Gamma
        else:
            force = p.exploration_stiffness * delta                        # the fingertip impedance
        n = float(np.linalg.norm(force))
        if n > p.max_spring_force:
            force *= p.max_spring_force / n
        # the virtual frame moves with the fingertip's slide over the object (its origin a third of
        # it, its axes as the slide turns them): the object impedance holds the object, not the
        # fingertip's old place
        slide = to_palm @ (here - r.last_tip)                              # this tick's slide over the object
        before = tips.copy()
        before[r.finger] -= slide
        x_r, r_r = self.reference
        turn = virtual_frame(tips)[1] @ virtual_frame(before)[1].T
        self.reference = (x_r + slide / N_TIPS, turn @ r_r)
        r.last_tip = here
        origin = tips.mean(axis=0)
        rest = self.rest.copy()                           # lighter while it slides, the same squeeze wherever it is
        rest[r.finger] = max(0.0, float(np.linalg.norm(origin - tips[r.finger])) - p.relocation_squeeze * r.stretch)
        self.rest = rest
        tau = np.array(command.hand_torques, dtype=float)
        tau[4 * r.finger:4 * r.finger + 4] += jac[r.finger].T @ force
        tau = np.clip(tau, -p.max_torque, p.max_torque)
        return Command(hand_torques=tau, hand_pose=command.hand_pose)

    def _end_relocation(self, obs: Observation, why: str) -> None:
        r = self.relocation
        self.relocation = None
        tips, _ = self._tips(obs)
        origin, _ = virtual_frame(tips)
        dist = np.linalg.norm(origin[None] - tips, axis=1)
        rest = self.rest.copy()
        rest[r.finger] = max(0.0, float(dist[r.finger]) - r.stretch)        # the same squeeze at the new place
        self.set_rest_length(rest)
        err = float(np.linalg.norm(dist - r.rest_target))
        steps = f", {r.loops * self.params.exploration_steps + r.step} exploration steps" \
            if self.params.adaptation == "local_exploration" else ""
        self._event("relocated", f"fingertip F{r.finger + 1} relocated in {obs.t - r.started:.2f} s ({why}{steps}); "
                    f"rest lengths (" + ", ".join(f"{v * 1e3:.1f}" for v in dist) + ") mm, "
                    f"{err * 1e3:.1f} mm from L*", finger=r.finger, seconds=round(obs.t - r.started, 3),
                    rest_achieved=[round(float(v), 5) for v in dist], rest_error=round(err, 5), why=why)

    # -- signals and events -------------------------------------------------------------
    def _event(self, kind: str, message: str, **data: Any) -> None:
        self._pending.append((kind, message, data))

    def _hold_internals(self) -> None:
        self._internals = {**self._internals, "log_likelihood": float(self.log_likelihood), "gate": float(self.gate),
                           "mode": float(self.mode),
                           "relocating": float(-1 if self.relocation is None else self.relocation.finger),
                           "shake_acceleration": float(self.shake_now)}

    def internals(self) -> dict[str, float]:
        return self._internals
