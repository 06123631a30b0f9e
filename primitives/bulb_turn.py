"""Algorithm 1 of Appendix C (Section V-C): turning a bulb into its socket with two fingertips
under an object-level impedance, regrasping every turn, until a fingertip slips; then four
more turns with the stiffness and the grasp gain ramped: the ``bulb_turn`` primitive.

**One turn** (Algorithm 1's inner block), three phases:

* ``close`` (SetGrasp): the two fingertips (index and thumb; the middle finger is held
  curled by a joint PD) are pulled together by the grasp springs of eq. 5 between each
  fingertip and their midpoint (the two-fingertip virtual frame's origin, eq. 7),
  ``f_g,i = K_g (|dp_i| - L_i) dp_i / |dp_i|`` with ``L_i = rest_fraction |dp_i|`` as the turn
  starts (the seed's ``L_i = 0.5 ||dp_i||``), while the rotational reference holds;
* ``turn``: the reference angle about the turning axis goes from 0 to ``turn_angle`` over
  ``turn_seconds`` (the seed's 1000-step Slerp of x_r = 60 deg), and the rotational object
  impedance about that axis (the seed's k_ry; k_t = k_rx = k_rz = 0 as Algorithm 1 sets them)
  gives the torque ``tau = k (theta_r - theta) - d_r theta_dot`` (eq. 4's rotational row), where
  theta is the angle the pinch line (thumb minus index) has turned about the axis since the turn
  began; it is shared out as the least-norm fingertip forces of that torque about the midpoint,
  ``f_i = tau (a x r_i) / sum |r_i|^2`` (r_i the fingertip from the midpoint, across the axis);
  the finger torques are J_i^T (f_g,i + f_i) (eq. 6) minus a joint damping, capped;
* ``open`` (Open Finger and move back to InitialGrasp): the fingers' joints go back to the
  pre-shape they had when the segment started (the joints' PD).

**Slip** (DetectSlip, Fig. 14): a fingertip in contact slips when its contact force's
tangential part exceeds mu times its normal part, ``sqrt(f_cx^2 + f_cy^2) > mu f_cz`` (mu =
``friction``, the seed's 0.9), the normal from the contact point to the fingertip's centre
(what the observation's ``contact_point`` gives), for ``slip_seconds`` on end (one noisy
sample is not a slip). Turns repeat with the learned constant stiffness ``k_0``
(``rotational_stiffness``) and grasp gain ``K_g0`` until a turn slips; then
``after_slip_turns`` (4) more turns with ``k_i = k_0 + i (k_max - k_0) / 4`` (the seed's
``k_ry = (1 + 0.75 i) 10^-3`` N m/deg reaches its learned upper bound 4 10^-3 at i = 4:
``k_max`` is ``rotational_stiffness_max``, the learned K(phi)'s value at phi = 1) and ``K_g,i =
K_g0 + i grasp_stiffness_step`` (the seed's 12 + 2.5 i N/m). Then the algorithm is done
(signal ``done`` = 1; the task stops on it with ``signal_at_least``), or, if no turn slipped
in ``max_turns``, it says so (signal ``gave_up`` = 1).

**Stall** (not the seed's; ``stall_ratio`` > 0, the learned task's 0.5): a turn before the
slip whose pinch turned less than ``stall_ratio`` times the largest turn so far starts the
ramp too (event ``stall``). With the learned k_0 half the bulbs stall against the rising
thread inside the friction cone, where no fingertip slips, and Algorithm 1 as written then
turns at k_0 until it gives up (benchmarks/bulb_replacement.py).

Units are SI (N m/rad; the seed writes N m/deg). The primitive never sees the bulb: only the
hand's joints, its fingertips' contacts and forces.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from knowexec.primitives.base import HAND_JOINTS, ResolvedSegment
from knowexec.primitives.object_impedance import fingertips_and_jacobians, stacked_chains
from knowexec.transforms import cross3
from knowexec.world.interface import Command, Observation, Panel

FINGER_NAMES = ("index", "middle", "thumb")
STIFFNESS_FRAMES = ("vf", "object")
PHASES = ("place", "close", "turn", "open", "done")
SIGNALS = ("turn", "phase", "theta", "theta_ref", "torque", "k", "k_vf", "rolling_ratio", "K_g", "K_g_scaled",
           "squeeze", "ratio_index",
           "ratio_thumb", "slipped", "turns_after_slip", "done", "gave_up")
PANELS = (
    Panel("pinch angle this turn (deg)", (("theta", "theta"), ("theta_ref", "theta_r"))),
    Panel("rotational impedance torque (N m)", (("torque", "tau"),)),
    Panel("friction ratio |f_t| / f_n (slip above mu)", (("ratio_index", "index"), ("ratio_thumb", "thumb"))),
    Panel("stiffness k (N m/rad) and grasp gain K_g (N/m / 1000)", (("k", "k"), ("K_g_scaled", "K_g / 1000"))),
    Panel("turns (after the slip)", (("turn", "turn"), ("turns_after_slip", "after slip"))),
)


class BulbTurnError(ValueError):
    """A world or hand the bulb turn cannot work with (names what is missing)."""


def _positive(name: str, v: float, strict: bool = True) -> None:
    if not math.isfinite(v) or v < 0.0 or (strict and v == 0.0):
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} 0, got {v!r}")


@dataclass(frozen=True)
class BulbTurnParameters:
    """The ``parameters:`` of ``bulb_turn`` (module doc; SI)."""

    rotational_stiffness: float = 0.2          # N m/rad, k_0: the learned constant stiffness (phase 1)
    rotational_stiffness_max: float = 0.8      # N m/rad, k_max: the learned upper bound (Fig. 12b)
    rotational_damping: float = 0.002          # N m s/rad, d_r
    grasp_stiffness: float = 50.0              # N/m, K_g0 of eq. 5, both fingertips
    grasp_stiffness_step: float = 35.0         # N/m added per turn after the slip (the seed's 2.5 on 12: too
                                               # little here to hold the seat's torque; see NOTES)
    grasp_damping: float = 0.5                 # N s/m, on each spring's length rate
    rest_fraction: float = 0.5                 # L_i = this * |dp_i| as each turn starts
    turn_angle: float = 35.0                   # deg, the reference's turn (the seed's x_r = 60 deg is past
                                               # this hand's reach: pulled on at a joint limit, a fingertip
                                               # shears off the bulb and the slip test fires on every turn)
    turn_seconds: float = 1.0                  # s, its interpolation (the seed's 1000 steps)
    reference_steps: int = 0                   # 0: the seed's smooth interpolation; n: a staircase of n
                                               # equal steps over the turn (a demonstrator's reference)
    close_seconds: float = 0.3                 # s, closing on the bulb before the turn
    open_seconds: float = 0.4                  # s, back to the pre-shape after it
    turn_axis: tuple[float, float, float] = (0.0, 0.0, -1.0)   # world; screwing in: clockwise seen from above
    initial_turn: float = -12.0                # deg the initial grasp is turned from the start's pinch (back:
                                               # the index reaches ~17 deg screwing in, the thumb ~10 out)
    stiffness_frame: str = "vf"                # "vf": k is about the pinch line (the virtual frame's turn);
                                               # "object": k is the bulb's own (what eqs. 13-14 learn from its
                                               # tracked angle and the torque on it), turned into the VF's
                                               # by the rolling contact's ratio, rho^2 (module doc)
    friction: float = 0.9                      # mu of the slip test (Fig. 14)
    slip_seconds: float = 0.005                # s the cone must be exceeded on end
    after_slip_turns: int = 4                  # Algorithm 1, line 4
    stall_ratio: float = 0.0                   # > 0: a turn whose pinch turns less than this times the
                                               # largest turn so far also starts the ramp (a stall inside
                                               # the friction cone; not the seed's: 0 is Algorithm 1 as written)
    max_turns: int = 60                        # turns before the slip after which it gives up
    finger_damping: float = 0.005              # N m s/rad
    curl_gain: float = 2.0                     # N m/rad, the middle finger's PD holding its pre-shape
    posture_gain: float = 0.5                  # N m/rad, the index's and thumb's pull to the initial grasp,
                                               # in their Jacobians' null space (no force at the fingertip)
    max_torque: float = 0.7                    # N m per joint (the Allegro's)

    def __post_init__(self) -> None:
        for n in ("rotational_stiffness", "turn_angle", "turn_seconds", "friction", "max_torque"):
            _positive(n, getattr(self, n))
        for n in ("rotational_damping", "grasp_stiffness", "grasp_stiffness_step", "grasp_damping",
                  "close_seconds", "open_seconds", "slip_seconds", "finger_damping", "curl_gain", "posture_gain"):
            _positive(n, getattr(self, n), strict=False)
        if not self.rotational_stiffness_max >= self.rotational_stiffness:
            raise ValueError(f"rotational_stiffness_max ({self.rotational_stiffness_max!r} N m/rad) must be at least "
                             f"rotational_stiffness ({self.rotational_stiffness!r}): the ramp after the slip rises to it")
        if not 0.0 < self.rest_fraction < 1.0:
            raise ValueError(f"rest_fraction must be in (0, 1) (the seed: 0.5), got {self.rest_fraction!r}")
        if len(self.turn_axis) != 3 or not np.isfinite(self.turn_axis).all() or np.linalg.norm(self.turn_axis) < 1e-9:
            raise ValueError(f"turn_axis needs 3 finite numbers, not all zero (world frame), got {list(self.turn_axis)}")
        if self.stiffness_frame not in STIFFNESS_FRAMES:
            raise ValueError(f"stiffness_frame must be one of {', '.join(STIFFNESS_FRAMES)}, got {self.stiffness_frame!r}")
        if not 0.0 <= self.stall_ratio < 1.0:
            raise ValueError(f"stall_ratio must be in [0, 1) (0: off, the seed's Algorithm 1), got {self.stall_ratio!r}")
        if self.reference_steps < 0:
            raise ValueError(f"reference_steps must be >= 0 (0: smooth), got {self.reference_steps}")
        if self.after_slip_turns < 0 or self.max_turns < 1:
            raise ValueError(f"after_slip_turns must be >= 0 and max_turns >= 1, got {self.after_slip_turns}, "
                             f"{self.max_turns}")

    def ramp(self, i: int) -> tuple[float, float]:
        """(k_i, K_g,i) of the i-th turn after the slip (Algorithm 1, line 4; i = 0 before it)."""
        n = max(self.after_slip_turns, 1)
        k = self.rotational_stiffness + min(i, n) * (self.rotational_stiffness_max - self.rotational_stiffness) / n
        return k, self.grasp_stiffness + i * self.grasp_stiffness_step


# ----------------------------------------------------------------------------- the formulas

def pinch_angle(u0: np.ndarray, u: np.ndarray, axis: np.ndarray) -> float:
    """The signed angle (rad) the pinch line ``u`` has turned from ``u0`` about the unit ``axis``
    (both projected across the axis; right-handed)."""
    a = axis
    p0, p = u0 - (u0 @ a) * a, u - (u @ a) * a
    return math.atan2(float(cross3(p0, p) @ a), float(p0 @ p))


def turning_forces(tips: np.ndarray, axis: np.ndarray, torque: float) -> np.ndarray:
    """(2, 3) the least-norm forces on two fingertips whose moment about their midpoint is
    ``torque`` about ``axis`` and whose sum is zero: ``f_i = tau (a x r_i) / sum |r_i|^2``."""
    r = tips - tips.mean(axis=0)
    r = r - np.outer(r @ axis, axis)                       # across the axis
    return torque * cross3(axis, r) / max(float(np.einsum("ij,ij->", r, r)), 1e-12)


def null_space_posture(jacobian: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """``torque`` projected into the null space of a finger's (3, 4) fingertip Jacobian,
    ``(I - J^T (J^T)^+) torque``: it moves the finger's redundant joint without a fingertip force."""
    jt = jacobian.T
    return torque - jt @ (np.linalg.pinv(jt) @ torque)


def rolling_ratio(obs: Observation, axis: np.ndarray, fingers: tuple[str, ...] = ("index", "thumb")) -> float | None:
    """rho = (the fingertips' centres' distance from their midpoint) / (their contact points'),
    across ``axis`` (world): a turn theta of the pinch line turns a rolling-contact object by
    rho theta, and a torque about the midpoint puts 1 / rho of it on the object, so an object
    stiffness k is rho^2 k about the pinch line. None unless every named fingertip touches."""
    tips = [obs.hand.fingertips[n] for n in fingers]
    if not all(t.contact and t.contact_point is not None and np.isfinite(t.contact_point).all() for t in tips):
        return None
    centres = np.array([np.asarray(t.pose, dtype=float)[:3, 3] for t in tips])
    points = np.array([np.asarray(t.contact_point, dtype=float) for t in tips])
    mid = centres.mean(axis=0)

    def across(v: np.ndarray) -> np.ndarray:
        return np.linalg.norm(v - np.outer(v @ axis, axis), axis=1)

    inner = float(across(points - mid).mean())
    return float(across(centres - mid).mean()) / inner if inner > 1e-6 else None


def friction_ratios(obs: Observation, fingers: tuple[str, ...]) -> np.ndarray:
    """|f_t| / f_n of each named fingertip's contact force (the slip test's, Fig. 14); NaN off
    contact or when it does not press (the normal from the contact point to the fingertip's centre)."""
    out = np.full(len(fingers), np.nan)
    for j, name in enumerate(fingers):
        tip = obs.hand.fingertips[name]
        if not tip.contact or tip.contact_point is None or not np.isfinite(tip.contact_point).all():
            continue
        n = np.asarray(tip.pose, dtype=float)[:3, 3] - np.asarray(tip.contact_point, dtype=float)
        n /= max(float(np.linalg.norm(n)), 1e-12)
        f = np.asarray(tip.force, dtype=float)
        fn = float(f @ n)
        if fn > 1e-6:
            out[j] = float(np.linalg.norm(f - fn * n)) / fn
    return out


def initial_grasp(model: Any, q: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """The joints that put the index and thumb fingertips of ``q`` turned by ``angle`` (rad)
    about ``axis`` (palm frame) through their midpoint, within the joint limits (least squares
    on the eight joints; the middle finger's stay): Algorithm 1's InitialGrasp()."""
    from scipy.optimize import least_squares

    q = np.asarray(q, dtype=float)
    if angle == 0.0:
        return q.copy()
    tips = model.fingertip_positions(q)[[0, 2]]
    mid = tips.mean(axis=0)
    goal = (tips - mid) @ Rotation.from_rotvec(angle * axis).as_matrix().T + mid
    idx = np.r_[0:4, 8:12]
    lo, hi = np.asarray(model.q_lower)[idx], np.asarray(model.q_upper)[idx]

    def residual(x: np.ndarray) -> np.ndarray:
        trial = q.copy()
        trial[idx] = x
        return (model.fingertip_positions(trial)[[0, 2]] - goal).ravel()

    fit = least_squares(residual, np.clip(q[idx], lo, hi), bounds=(lo, hi))
    out = q.copy()
    out[idx] = fit.x
    return out


class BulbTurn:
    """Algorithm 1: turn, regrasp, until a slip; then four ramped turns (module doc)."""

    name = "bulb_turn"
    Parameters = BulbTurnParameters
    output = HAND_JOINTS
    object_kinds = None
    signals = SIGNALS
    plot_panels = PANELS

    def __init__(self, params: BulbTurnParameters = BulbTurnParameters()) -> None:
        self.params = params
        self._events: list[tuple[str, str, dict]] = []

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "BulbTurn":
        return cls(segment.parameters)

    # -- life cycle -----------------------------------------------------------------------------
    def initialise(self, obs: Observation) -> None:
        hand = obs.hand
        if hand is None or hand.model is None or hand.palm_pose is None:
            raise BulbTurnError(f"{self.name}: the world has no hand reporting its kinematic model and palm pose")
        if tuple(sorted(hand.fingertips)) != tuple(sorted(FINGER_NAMES)) or len(hand.q) != 12:
            raise BulbTurnError(f"{self.name}: needs the three-finger hand (index, middle, thumb; 12 joints)")
        self._chains = stacked_chains(hand.model)
        self._palm = np.asarray(hand.palm_pose, dtype=float).copy()
        a = np.asarray(self.params.turn_axis, dtype=float)
        self._axis_world = a / np.linalg.norm(a)
        self._axis = self._palm[:3, :3].T @ self._axis_world                # palm frame
        self._rho = 1.0
        self._pre = initial_grasp(hand.model, np.asarray(hand.q, dtype=float), self._axis,
                                  math.radians(self.params.initial_turn))                    # InitialGrasp()
        self.turn, self.after_slip, self.slipped = 0, 0, False
        self._turned_most = 0.0                                           # the largest pinch turn so far (rad)
        self.done = self.gave_up = False
        self._ratios = np.full(2, np.nan)
        self._theta = self._theta_ref = self._torque = self._squeeze_mean = 0.0
        self.k, self.K_g = self.params.ramp(0)
        self.phase, self._phase_t0 = "place", obs.t                       # InitialGrasp() first

    def _start_turn(self, obs: Observation) -> None:
        self.phase, self._phase_t0 = "close", obs.t
        self.k, self.K_g = self.params.ramp(self.after_slip + 1 if self.slipped else 0)
        tips, _ = fingertips_and_jacobians(obs.hand.model, np.asarray(obs.hand.q, dtype=float), self._chains)
        pair = tips[[0, 2]]
        self._u0 = pair[1] - pair[0]
        self._rest = self.params.rest_fraction * np.linalg.norm(pair - pair.mean(axis=0), axis=1)
        self._over_since: float | None = None
        self._turn_slipped = False
        self._turned = 0.0

    def update(self, obs: Observation) -> Command:
        p = self.params
        elapsed = obs.t - self._phase_t0
        if self.phase == "done":
            return Command(hand_q=self._pre, hand_pose=self._palm)
        if self.phase in ("place", "open"):
            if elapsed >= p.open_seconds:
                if self.phase == "open":
                    self._end_of_turn(obs)
                else:
                    self._start_turn(obs)
            return Command(hand_q=self._pre, hand_pose=self._palm)
        if self.phase == "close":
            self._theta_ref = 0.0
            if elapsed >= p.close_seconds:
                self.phase, self._phase_t0 = "turn", obs.t
                rho = rolling_ratio(obs, self._axis_world) if p.stiffness_frame == "object" else None
                self._rho = rho if rho is not None else self._rho
        else:                                                              # turn: Slerp of x_r
            s = min(1.0, elapsed / p.turn_seconds)
            if p.reference_steps:
                s = min(1.0, math.floor(s * p.reference_steps + 1.0) / p.reference_steps)
            self._theta_ref = math.radians(p.turn_angle) * s
            self._turned = max(self._turned, self._theta)
            self._ratios = friction_ratios(obs, ("index", "thumb"))
            over = bool(np.nan_to_num(self._ratios, nan=0.0).max() > p.friction)
            self._over_since = (self._over_since if self._over_since is not None else obs.t) if over else None
            if self._over_since is not None and obs.t - self._over_since >= p.slip_seconds \
                    and not self._turn_slipped:
                self._turn_slipped = True
                self._events.append(("slip", f"turn {self.turn + 1}: a fingertip slipped (|f_t|/f_n "
                                     f"{np.nanmax(self._ratios):.2f} > mu {p.friction:g})",
                                     {"turn": self.turn + 1, "ratios": np.nan_to_num(self._ratios).tolist()}))
            if elapsed >= p.turn_seconds:
                self.phase, self._phase_t0 = "open", obs.t
        return Command(hand_torques=self._torques(obs), hand_pose=self._palm)

    @property
    def k_vf(self) -> float:
        """The stiffness about the pinch line (N m/rad): k, or k rho^2 for an object-frame k."""
        return self.k * (self._rho ** 2 if self.params.stiffness_frame == "object" else 1.0)

    def _stalled(self) -> bool:
        """This turn's pinch turned less than ``stall_ratio`` times the largest turn so far (and
        the event said): the bulb resists inside the friction cone, where no fingertip slips."""
        r = self.params.stall_ratio
        if r <= 0.0 or self._turned_most <= 0.0 or self._turned > r * self._turned_most:
            return False
        self._events.append(("stall", f"turn {self.turn}: the pinch turned {math.degrees(self._turned):.1f} deg, under "
                             f"{r:g} x the largest turn ({math.degrees(self._turned_most):.1f} deg)",
                             {"turn": self.turn, "turned": self._turned, "largest": self._turned_most}))
        return True

    def _end_of_turn(self, obs: Observation) -> None:
        p = self.params
        self.turn += 1
        if self.slipped:
            self.after_slip += 1
        elif self._turn_slipped or self._stalled():
            self.slipped = True
            cause = "slip" if self._turn_slipped else "stall"
            self._events.append(("stiffness", f"{cause} detected on turn {self.turn}: {p.after_slip_turns} more turns "
                                 "with the stiffness and grasp gain ramped", {"turn": self.turn, "cause": cause}))
        self._turned_most = max(self._turned_most, self._turned)
        if self.slipped and self.after_slip >= p.after_slip_turns:
            self.phase, self.done = "done", True
            self._events.append(("done", f"Algorithm 1 done after {self.turn} turns", {"turns": self.turn}))
            return
        if not self.slipped and self.turn >= p.max_turns:
            self.phase, self.gave_up = "done", True
            self._events.append(("gave_up", f"no slip in {self.turn} turns (max_turns): the bulb never resisted",
                                 {"turns": self.turn}))
            return
        self._start_turn(obs)

    def _torques(self, obs: Observation) -> np.ndarray:
        p, hand = self.params, obs.hand
        q, dq = np.asarray(hand.q, dtype=float), np.asarray(hand.dq, dtype=float)
        tips, jac = fingertips_and_jacobians(hand.model, q, self._chains)
        pair, jp = tips[[0, 2]], jac[[0, 2]]
        v = np.einsum("fkj,fj->fk", jp, dq.reshape(3, 4)[[0, 2]])
        u, du = pair[1] - pair[0], v[1] - v[0]
        self._theta = pinch_angle(self._u0, u, self._axis)
        across = u - (u @ self._axis) * self._axis
        rate = float(cross3(across, du) @ self._axis) / max(float(across @ across), 1e-12)
        self._torque = self.k_vf * (self._theta_ref - self._theta) - p.rotational_damping * rate  # eq. 4, k_ry row
        mid = pair.mean(axis=0)
        dp = mid[None, :] - pair
        dist = np.linalg.norm(dp, axis=1)
        unit = dp / np.maximum(dist, 1e-12)[:, None]
        length_rate = np.einsum("ij,ij->i", unit, v.mean(axis=0)[None, :] - v)
        squeeze = self.K_g * (dist - self._rest)
        self._squeeze_mean = float(squeeze.mean())
        spring = (squeeze + p.grasp_damping * length_rate)[:, None] * unit                  # eq. 5
        force = spring + turning_forces(pair, self._axis, self._torque)
        tau = np.zeros(12)
        for j, sl in ((0, slice(0, 4)), (1, slice(8, 12))):
            tau[sl] = jp[j].T @ force[j] + null_space_posture(jp[j], p.posture_gain * (self._pre[sl] - q[sl]))  # eq. 6
        tau[4:8] = p.curl_gain * (self._pre[4:8] - q[4:8])
        tau -= p.finger_damping * dq
        return np.clip(tau, -p.max_torque, p.max_torque)

    def set_gains(self, k: float, grasp_stiffness: float) -> None:
        """Set the rotational stiffness k (N m/rad) and the grasp gain K_g (N/m) from the next tick
        on (a demonstrator's own schedule; Algorithm 1 sets them itself at every turn)."""
        if not (math.isfinite(k) and k >= 0.0 and math.isfinite(grasp_stiffness) and grasp_stiffness >= 0.0):
            raise BulbTurnError(f"{self.name}: gains must be finite and >= 0, got k {k!r}, K_g {grasp_stiffness!r}")
        self.k, self.K_g = float(k), float(grasp_stiffness)

    # -- reporting ------------------------------------------------------------------------------
    def internals(self) -> dict[str, float]:
        r = self._ratios
        return {"turn": float(self.turn), "phase": float(PHASES.index(self.phase)),
                "theta": math.degrees(self._theta), "theta_ref": math.degrees(self._theta_ref),
                "torque": float(self._torque), "k": float(self.k), "k_vf": self.k_vf, "rolling_ratio": self._rho,
                "K_g": float(self.K_g),
                "K_g_scaled": float(self.K_g) / 1000.0,
                "squeeze": self._squeeze_mean,
                "ratio_index": float(r[0]), "ratio_thumb": float(r[1]), "slipped": float(self.slipped),
                "turns_after_slip": float(self.after_slip), "done": float(self.done), "gave_up": float(self.gave_up)}

    def events(self) -> list[tuple[str, str, dict]]:
        out, self._events = self._events, []
        return out

    def progress_text(self) -> str:
        state = f"after the slip {self.after_slip}/{self.params.after_slip_turns}" if self.slipped else "no slip yet"
        return f"turn {self.turn + 1} ({self.phase}), k {self.k:.3f} N m/rad, K_g {self.K_g:.0f} N/m, {state}"

    def terminate(self, status: str) -> None:
        self.status = status

