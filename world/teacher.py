"""A simulated human teacher who demonstrates dough rolling kinesthetically (seed Section 2.1).

The robot is in hand-guiding mode (gravity compensation and joint damping,
``LwrArm.hand_guiding_torques``); the teacher's hand holds the wrist, above the F/T
sensor, and pulls it like a spring-damper toward where the teacher means the pin to be,
and during a roll pushes down with a force pattern. So the sensor records only what the
dough and table do to the pin, as in the seed's set-up. One rolling sequence (Figure 2.4):

1. **look** at the dough from home (an image: the sequence's ``begin``) and find its
   centroid and principal directions (the teacher sees what the camera sees);
2. **reach**: move above the start of the dough's 2nd principal direction (the end
   nearer home), the pin's axis along the 1st, and lower it until the pin touches
   (the reach ends in contact: seed Figure 2.8);
3. **roll** across along the 2nd principal direction to its other end, pressing with a
   force pattern whose amplitude grows with the dough's area (a bigger dough needs more
   force to yield; seed Figure 2.10);
4. **back**: lift the pin and return home, then look again (the ``end`` image); stop
   when the area reaches the target.

Human-like variability, all from one seed: noise on the start and end points (the
attractors), on the speed of each phase, and on the force amplitude of each roll.
The teacher's own phase labels are kept apart from the recording (ground truth for
evaluating a segmentation; the learners never read them).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from knowexec.transforms import matrix_to_rpy, rotation_error, rotvec_to_matrix
from knowexec.world.dough_table import DoughTableWorld, pin_pose
from knowexec.world.interface import Command
from knowexec.world.perception import DoughPercept

CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw", "fx", "fy", "fz", "tx", "ty", "tz")
PHASES = ("reach", "roll", "back")


@dataclass(frozen=True)
class TeacherStyle:
    """How much one demonstration differs from the next (standard deviations)."""

    attractor_noise: float = 0.006      # m, on the start and end points of a roll
    speed_variation: float = 0.15       # relative, on each phase's duration
    force_variation: float = 0.10       # relative, on each roll's force amplitude


@dataclass(frozen=True)
class TeacherParams:
    """The teacher's task knowledge and hand (SI units)."""

    target_area: float = 0.045          # m^2: stop when the dough is this large (seed: 0.045)
    max_rolls: int = 8                  # give up after this many rolling sequences
    reach_duration: float = 1.6         # s, home to above the start point
    hover_height: float = 0.04          # m, above the dough's top before lowering the pin
    lower_speed: float = 0.04           # m/s, lowering the pin onto the dough
    contact_force: float = 2.0          # N: the pin touches (ends the reach)
    roll_speed: float = 0.04            # m/s, average along the roll (slower flattens more)
    roll_overshoot: float = 0.03        # m beyond the far end of the 2nd principal direction
    start_inset: float = 0.03           # m inside the near end where the pin is put down
    force_base: float = 30.0            # N, force amplitude on a tiny dough
    force_per_area: float = 900.0       # N/m^2: + this x area (0.045 m^2 -> +40.5 N)
    lift_height: float = 0.06           # m, lifting the pin off the dough
    lift_duration: float = 0.5          # s
    back_duration: float = 1.4          # s, from lifted to home
    settle_time: float = 0.3            # s at home before looking
    hand_stiffness: float = 1500.0      # N/m, the teacher's grip on the wrist
    hand_damping: float = 140.0         # N s/m
    hand_rot_stiffness: float = 40.0    # N m/rad
    hand_rot_damping: float = 3.0       # N m s/rad
    press_damping: float = 60.0         # N s/m, vertical, while pressing (no vertical spring)
    record_rate_hz: float = 100.0
    style: TeacherStyle = field(default_factory=TeacherStyle)

    def __post_init__(self) -> None:
        for name in ("target_area", "reach_duration", "lower_speed", "roll_speed",
                     "record_rate_hz", "hand_stiffness", "back_duration", "lift_duration"):
            if not getattr(self, name) > 0:
                raise ValueError(f"TeacherParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.max_rolls < 1:
            raise ValueError("TeacherParams.max_rolls must be >= 1")


@dataclass(frozen=True)
class TeacherImage:
    t: float
    label: str                          # "begin" | "end"
    roll: int                           # 1-based rolling sequence
    pixels: np.ndarray                  # (H, W, 3) uint8
    area: float                         # perceived area (m^2)


@dataclass(frozen=True)
class TeacherLabel:
    t_start: float
    t_end: float
    phase: str                          # reach | roll | back
    roll: int


@dataclass
class TeacherRecording:
    """What a demonstration leaves: the twelve variables, the images, the teacher's labels."""

    t: np.ndarray                       # (N,) s
    data: np.ndarray                    # (N, 12) in CHANNELS order (angles unwrapped)
    images: list[TeacherImage]
    labels: list[TeacherLabel]          # ground truth only: never given to a learner
    rate_hz: float
    areas: list[float]                  # perceived area after each roll (m^2)
    true_volume: tuple[float, float]    # dough volume at the start and end (m^3)
    reached_target: bool


def rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw with R = Rz(yaw) Ry(pitch) Rx(roll) (extrinsic XYZ; ``matrix_to_rpy``)."""
    roll, pitch, yaw = matrix_to_rpy(rotation).tolist()
    return roll, pitch, yaw


def min_jerk(s: float) -> float:
    """The minimum-jerk time scaling 10 s^3 - 15 s^4 + 6 s^5 on [0, 1] (Flash & Hogan 1985)."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


class Teacher:
    """Demonstrates dough rolling on a :class:`DoughTableWorld` (one demonstration a call)."""

    def __init__(self, params: TeacherParams = TeacherParams(), seed: int = 0) -> None:
        self.params = params
        self._rng = np.random.default_rng(seed)

    # -- the hand -------------------------------------------------------------------------
    def _hand_wrench(self, world: DoughTableWorld, target: np.ndarray, push: float,
                     pressing: bool) -> np.ndarray:
        """Spring-damper from the wrist toward ``target`` (a TCP pose), plus a downward push."""
        p = self.params
        pose = world.tool_pose()
        twist = world.tool_twist()
        stiffness = np.full(3, p.hand_stiffness)
        damping = np.full(3, p.hand_damping)
        if pressing:                     # the teacher presses with force, not position
            stiffness[2], damping[2] = 0.0, p.press_damping
        f = stiffness * (target[:3, 3] - pose[:3, 3]) - damping * twist[:3]
        f[2] -= push
        tau = p.hand_rot_stiffness * rotation_error(target[:3, :3], pose[:3, :3]) \
            - p.hand_rot_damping * twist[3:]
        return np.concatenate([f, tau])

    def _run(self, world: DoughTableWorld, target_at: Callable[[float], tuple[np.ndarray, float, bool]],
             until: Callable[[float], bool], recorder: _Recorder, max_time: float) -> None:
        """Step the world with the hand following ``target_at(elapsed)`` until ``until(elapsed)``."""
        t0 = world.t
        arm = world.arm
        while True:
            elapsed = world.t - t0
            if until(elapsed) or elapsed > max_time:
                return
            target, push, pressing = target_at(elapsed)
            world.set_hand_wrench(self._hand_wrench(world, target, push, pressing))
            world.step(Command(joint_torques=arm.hand_guiding_torques()))
            recorder.tick(world)

    # -- one demonstration -------------------------------------------------------------------
    def demonstrate(self, world: DoughTableWorld, progress: Callable[[str], None] | None = None
                    ) -> TeacherRecording:
        """Roll the dough of ``world`` until its area reaches the target (or max_rolls)."""
        p, st, rng = self.params, self.params.style, self._rng
        recorder = _Recorder(world, p.record_rate_hz)
        images: list[TeacherImage] = []
        labels: list[TeacherLabel] = []
        areas: list[float] = []
        volume0 = world.dough.volume()
        home = np.array(world.params.home, dtype=float)
        reached = False
        image = world.capture()
        percept = world.look(image)
        for roll in range(1, p.max_rolls + 1):
            images.append(TeacherImage(world.t, "begin", roll, image, percept.area))
            start, end, axis1 = self._plan(world, percept, home)
            speed = lambda: max(0.5, 1.0 + st.speed_variation * rng.standard_normal())
            amplitude = (p.force_base + p.force_per_area * percept.area) \
                * max(0.5, 1.0 + st.force_variation * rng.standard_normal())
            # reach: home -> above the start, then down until the pin touches
            t_reach0 = world.t
            top = world.params.table_z + world.dough.max_height()
            pose0 = world.tool_pose()
            hover = pin_pose(np.array([start[0], start[1], top + world.pin_radius + p.hover_height]), axis1)
            t_move = p.reach_duration * speed()
            self._run(world, _blend(pose0, hover, t_move), lambda e: e >= t_move, recorder, t_move + 1)
            lower = _lowering(hover, p.lower_speed * speed())
            self._run(world, lower, lambda e: world.contact.force[2] >= p.contact_force,
                      recorder, 10.0)
            t_roll0 = world.t
            labels.append(TeacherLabel(t_reach0, t_roll0, "reach", roll))
            # roll: across along the 2nd principal direction, pressing with the pattern
            z_contact = world.tool_pose()[2, 3]
            length = float(np.linalg.norm(end[:2] - start[:2]))
            t_roll = max(0.5, length / (p.roll_speed * speed()))
            a = pin_pose(np.array([start[0], start[1], z_contact]), axis1)
            b = pin_pose(np.array([end[0], end[1], z_contact]), axis1)
            self._run(world, _rolling(a, b, t_roll, amplitude, p.contact_force),
                      lambda e: e >= t_roll, recorder, t_roll + 1)
            t_back0 = world.t
            labels.append(TeacherLabel(t_roll0, t_back0, "roll", roll))
            # back: lift, then home, settle
            pose1 = world.tool_pose()
            lifted = pose1.copy()
            lifted[2, 3] += p.lift_height
            t_lift = p.lift_duration * speed()
            self._run(world, _blend(pose1, lifted, t_lift), lambda e: e >= t_lift, recorder, t_lift + 1)
            t_home = p.back_duration * speed()
            home_pose = pin_pose(home, axis1)
            self._run(world, _blend(lifted, home_pose, t_home), lambda e: e >= t_home + p.settle_time,
                      recorder, t_home + p.settle_time + 1)
            labels.append(TeacherLabel(t_back0, world.t, "back", roll))
            image = world.capture()
            percept = world.look(image)
            images.append(TeacherImage(world.t, "end", roll, image, percept.area))
            areas.append(percept.area)
            if progress:
                progress(f"roll {roll}: area {percept.area * 1e4:.0f} cm² "
                         f"(target {p.target_area * 1e4:.0f} cm²), force {amplitude:.0f} N")
            if percept.area >= p.target_area:
                reached = True
                break
        t, data = recorder.table()
        return TeacherRecording(t=t, data=data, images=images, labels=labels,
                                rate_hz=p.record_rate_hz, areas=areas,
                                true_volume=(volume0, world.dough.volume()), reached_target=reached)

    def _plan(self, world: DoughTableWorld, percept: DoughPercept, home: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Start and end of the roll on the 2nd principal direction (Figure 2.7), with noise,
        and the pin's axis (the 1st principal direction)."""
        p, rng = self.params, self._rng
        ends = percept.axis_end_points(1)           # (2, 3): negative end, positive end
        near = int(np.argmin(np.linalg.norm(ends[:, :2] - home[:2], axis=1)))
        start, end = ends[near].copy(), ends[1 - near].copy()
        direction = (end - start) / max(np.linalg.norm(end - start), 1e-9)
        start += p.start_inset * direction
        end += p.roll_overshoot * direction
        noise = p.style.attractor_noise
        start[:2] += noise * rng.standard_normal(2)
        end[:2] += noise * rng.standard_normal(2)
        axis1 = percept.axes[:, 0]
        current = world.tool_pose()[:3, 1][:2]
        if float(axis1 @ current) < 0.0:            # the pin is symmetric: turn the short way
            axis1 = -axis1
        return start, end, axis1


# -- target trajectories of the hand ------------------------------------------------------------
def _blend(a: np.ndarray, b: np.ndarray, duration: float):
    """Minimum-jerk from pose ``a`` to pose ``b`` (rotation about the axis of b a^T)."""
    rot = rotation_error(b[:3, :3], a[:3, :3])

    def target(elapsed: float) -> tuple[np.ndarray, float, bool]:
        s = min_jerk(elapsed / duration)
        pose = np.eye(4)
        pose[:3, 3] = a[:3, 3] + s * (b[:3, 3] - a[:3, 3])
        pose[:3, :3] = rotvec_to_matrix(s * rot) @ a[:3, :3]
        return pose, 0.0, False

    return target


def _lowering(hover: np.ndarray, speed: float):
    def target(elapsed: float) -> tuple[np.ndarray, float, bool]:
        pose = hover.copy()
        pose[2, 3] -= speed * elapsed
        return pose, 0.0, False

    return target


def _rolling(a: np.ndarray, b: np.ndarray, duration: float, amplitude: float, contact: float):
    """Across from ``a`` to ``b``: the hand leads in x, y and presses down with
    ``contact + (amplitude - contact) sin(pi s)^0.5``-shaped force (rises fast, eases at the end)."""

    def target(elapsed: float) -> tuple[np.ndarray, float, bool]:
        s = min(elapsed / duration, 1.0)
        pose = a.copy()
        pose[:3, 3] = a[:3, 3] + min_jerk(s) * (b[:3, 3] - a[:3, 3])
        push = contact + (amplitude - contact) * math.sqrt(max(math.sin(math.pi * s), 0.0))
        return pose, push, True

    return target


class _Recorder:
    """Samples the twelve variables at the recording rate (from the world's sensors); the
    tool's rotations are kept as matrices and turned into roll, pitch, yaw at the end, in
    one vectorised call."""

    def __init__(self, world: DoughTableWorld, rate_hz: float) -> None:
        self._every = max(1, round(1.0 / (rate_hz * world.dt)))
        self._k = 0
        self._rows: list[list[float]] = []
        self._rotations: list[np.ndarray] = []

    def tick(self, world: DoughTableWorld) -> None:
        self._k += 1
        if self._k % self._every == 0:
            self._sample(world)

    def _sample(self, world: DoughTableWorld) -> None:
        obs = world.observe()
        s = obs.arm
        pose = s.tool_pose
        self._rows.append([obs.t, *pose[:3, 3], *s.wrench])
        self._rotations.append(pose[:3, :3].copy())

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        rows = np.asarray(self._rows, dtype=float)
        angles = np.unwrap(matrix_to_rpy(np.asarray(self._rotations)), axis=0)  # no +-pi jumps
        data = np.column_stack([rows[:, 1:4], angles, rows[:, 4:]])
        return rows[:, 0], data
