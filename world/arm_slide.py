"""A drawer or printer tray opened by the LWR arm (the seed's Section 1.1 set-up).

The slide is ``world.slide``'s DART prismatic joint with its Stribeck friction, in the
same DART world as an ``LwrArm`` whose handle grip holds the handle. The grip is the
seed's "metallic piece rigidly attached": a stiff spring-damper between the TCP and the grip point on the handle, computed here each step
and applied equal and opposite to the tool and the slide, so the slide's friction and
limits stay exactly those of ``SlideWorld`` and the wrist F/T sensor reads the grip's
wrench. The arm is torque controlled (``Command.joint_torques``): a force-level
primitive reaches it through the Cartesian impedance controller (as on the HRP-4 in
Section 1.2, where the adaptive controller feeds an impedance entity).

The base is placed so the whole stroke stays in the arm's comfortable workspace: beyond
the open end of the slide, off to one side, the flange pointing down onto the handle.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from knowexec.transforms import rotation_error
from knowexec.world.arm import ArmParams, LwrArm, handle_grip
from knowexec.world.interface import EE_COLUMNS, Command, ObjectState, Observation, Panel
from knowexec.world.slide import NO_NOISE, TRUTH, SensorNoise, SlideParams, SlideWorld


@dataclass(frozen=True)
class GripParams:
    """The attachment of the tool to the handle, as a stiff spring-damper.

    Translational only by default: the wrist's rotational inertia is ~1e-4 kg m^2, so a
    rotational spring stiff enough to matter would be unstable at a 1 kHz explicit step;
    the arm's own impedance holds the tool's orientation."""

    stiffness: float = 2.0e4          # N/m
    damping: float = 150.0            # N s/m
    rot_stiffness: float = 0.0        # N m/rad
    rot_damping: float = 0.0          # N m s/rad


def base_pose_for(slide: SlideParams, along: float = 0.60, aside: float = 0.35,
                  below: float = 0.10) -> np.ndarray:
    """Where the arm stands: ``along`` m out along the slide's open direction from the
    closed handle, ``aside`` m to its left, ``below`` m under it, facing back along -axis."""
    pose = slide.pose_matrix()
    axis = pose[:3, 0] / np.linalg.norm(pose[:3, 0])
    lateral = np.cross([0.0, 0.0, 1.0], axis)
    if np.linalg.norm(lateral) < 1e-6:
        raise ValueError("the arm needs a slide whose axis is not vertical")
    lateral /= np.linalg.norm(lateral)
    base = np.eye(4)
    facing = -axis[:2] / np.linalg.norm(axis[:2])
    base[:3, :3] = np.array([[facing[0], -facing[1], 0.0], [facing[1], facing[0], 0.0], [0.0, 0.0, 1.0]])
    base[:3, 3] = pose[:3, 3] + along * axis + aside * lateral - np.array([0.0, 0.0, below])
    return base


def grip_pose(slide: SlideParams, q: float) -> np.ndarray:
    """The TCP pose holding the handle at stroke ``q``: tool z pointing down, tool x along the slide."""
    pose = slide.pose_matrix()
    axis = pose[:3, 0] / np.linalg.norm(pose[:3, 0])
    z = np.array([0.0, 0.0, -1.0])
    x = axis - (axis @ z) * z
    x /= np.linalg.norm(x)
    out = np.eye(4)
    out[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    out[:3, 3] = pose[:3, 3] + q * axis
    return out


#: What the arm's grip adds to the slide's true state (``truth``), traced as ``true_<name>``.
GRIP_TRUTH = ("grip_force", "grip_stretch")


class ArmSlideWorld:
    """An LWR holding the handle of a drawer or tray: the ``World`` protocol with an arm."""

    robot = "lwr"
    senses = frozenset({"position", "velocity", "force", "orientation"})
    trace_columns = EE_COLUMNS + tuple(f"true_{n}" for n in TRUTH + GRIP_TRUTH)
    plot_panels: tuple[Panel, ...] = ()

    def __init__(self, params: SlideParams, *, arm: ArmParams | None = None,
                 grip: GripParams = GripParams(), dt: float = 0.001, delay_ticks: int = 1,
                 noise: SensorNoise = SensorNoise(), seed: int = 0,
                 initial_position: float = 0.0) -> None:
        self.params = params
        self.grip = grip
        self.noise = noise
        # the slide alone: no end-effector mass of its own (the arm is the end effector),
        # no delay and no noise of its own (they are the arm's, below)
        self.slide = SlideWorld(params, ee_mass=0.0, dt=dt, delay_ticks=0, noise=NO_NOISE,
                                seed=seed, initial_position=initial_position)
        arm = arm or ArmParams(tool=handle_grip())
        arm = replace(arm, base_pose=base_pose_for(params), seed=seed, ft_force_std=noise.force_std)
        self.arm = LwrArm(self.slide.dart_world, arm)
        target = grip_pose(params, initial_position)
        self.arm.reset(self.arm.solve_ik(target, np.asarray(arm.q_home)))
        self._grip_rotation = target[:3, :3].copy()
        self._grip_origin = target[:3, 3] - initial_position * self.slide.axis  # grip point at q = 0
        self._axis = self.slide.axis
        self._delay = int(delay_ticks)
        self._fifo = [np.zeros(self.arm.n_dofs) for _ in range(self._delay)]
        self._fifo_i = 0
        self._rng = np.random.default_rng(seed + 7919)
        self._wrench = np.zeros(6)
        self._slide_pose = params.pose_matrix()
        self._slide_pose.flags.writeable = False

    # -- protocol ---------------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self.slide.t

    @property
    def dt(self) -> float:
        return self.slide.dt

    @property
    def axis(self) -> np.ndarray:
        return self._axis

    @property
    def origin(self) -> np.ndarray:
        return self.slide.origin

    def _grip_wrench(self) -> np.ndarray:
        """The grip's wrench on the tool (world, [f; tau about the TCP])."""
        q, v = self.slide.q, self.slide.v
        pose = self.arm.tool_pose()
        twist = self.arm.tool_twist()
        g = self.grip
        f = g.stiffness * (self._grip_origin + q * self._axis - pose[:3, 3]) \
            + g.damping * (v * self._axis - twist[:3])
        tau = g.rot_stiffness * rotation_error(self._grip_rotation, pose[:3, :3]) - g.rot_damping * twist[3:]
        return np.concatenate([f, tau])

    def step(self, cmd: Command) -> None:
        if cmd.joint_torques is None:
            raise ValueError("the arm is torque controlled: Command.joint_torques is required "
                             "(run force primitives through the Cartesian impedance controller)")
        tau = np.asarray(cmd.joint_torques, dtype=float)
        if self._delay:                       # the Delay block of Figure 1.2, on the torques
            i = self._fifo_i
            tau, self._fifo[i] = self._fifo[i], tau
            self._fifo_i = (i + 1) % self._delay
        wrench = self._grip_wrench()
        self.arm.apply_torques(tau)
        self.arm.apply_tool_wrench(wrench)
        self.slide.step(Command(force=-wrench[:3]))   # the handle gets the opposite force; steps DART
        self._wrench = wrench

    def observe(self) -> Observation:
        s = self.arm.state(self._wrench)
        n = self.noise
        p = s.tool_pose[:3, 3] + n.position_std * self._rng.standard_normal(3)
        v = s.tool_twist[:3] + n.velocity_std * self._rng.standard_normal(3)
        return Observation(t=self.t, position=p, velocity=v, force=-s.wrench[:3],
                           objects={self.params.name: ObjectState(
                               pose=self._slide_pose, joint_position=self.slide.q,
                               joint_velocity=self.slide.v)}, arm=s, orientation=s.tool_pose[:3, :3])

    def _grip_values(self) -> list[float]:
        """The grip's force on the handle along the slide (N) and its stretch (m)."""
        pose = self.arm.tool_pose()
        stretch = self._grip_origin + self.slide.q * self._axis - pose[:3, 3]
        return [float(-self._wrench[:3] @ self._axis), float(np.linalg.norm(stretch))]

    def truth(self) -> dict[str, float]:
        out = self.slide.truth()
        out.update(zip(GRIP_TRUTH, self._grip_values()))
        return out

    def trace_values(self, obs: Observation, command: Command) -> list[float]:
        return [*obs.position.tolist(), *obs.velocity.tolist(), *obs.force.tolist(),
                *command.force.tolist(), *self.slide._truth_values(), *self._grip_values()]

    def perceive(self) -> None:
        """No slow percepts: no camera here."""

    def hold_command(self, obs: Observation) -> Command:
        """Hold still: gravity compensation with joint damping (tau = g(q) - D q')."""
        return Command(joint_torques=self.arm.hand_guiding_torques())
