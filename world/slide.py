"""A drawer or printer tray on a prismatic joint, simulated in DART (dartpy).

The scene of the seed's Chapter 1 (Figure 1.2): the robot's end effector is rigidly
attached to the handle of a slide, so the task is 1-D along the pull/open direction,

    m x'' = u - F_fr(x', x)            with  m = m_x + m_obj          (eq. 1.1, 1.2)

where ``u`` is the commanded force after the *Delay* block and ``F_fr`` is the
*Disturbance Load & Friction* block.

Modelling choices (each one place in this file):

* **End effector.** Its mass ``m_x`` (``ee_mass``) is folded into the slide's one body
  (rigid 1-D attachment, as in the seed's simulations): the moving mass is
  ``mass + load + ee_mass``. The robot is assumed to compensate the gravity of its own
  end effector, so gravity along a tilted axis acts on ``mass + load`` only.
* **Friction.** DART's joint Coulomb friction (a velocity-level constraint, so sticking
  is exact: no drift below the breakaway force) whose level is set *every step* from a
  Stribeck curve of the velocity at the start of the step,
  ``F(v) = F_c + (F_s - F_c) exp(-(|v|/v_s)^2)``; with ``F_s > F_c`` the motion starts
  abruptly (the seed's Figure 1.8). Viscous friction is DART's joint damping
  (integrated implicitly by DART). Near the closed end an optional *closing contact*
  adds ``closing_contact * max(0, 1 - q/closing_contact_zone)`` newtons (the seed:
  pushing a tray back in needs a higher force at the end).
* **Limits.** ``[0, travel]`` enforced by DART's joint-limit constraint.
* **Delay.** A FIFO of ``delay_ticks`` control ticks between command and actuation:
  the force applied during step ``k`` is the one commanded at step ``k - delay_ticks``
  (zero before that).
* **Sensors.** Position (3 components), velocity (3 components) and interaction force
  (3 components) each get independent white Gaussian noise of the configured std. The
  velocity has its *own* std (an encoder-based velocity estimate), it is not a
  differentiated noisy position. The sensed force is the force the end effector
  exerts on the handle, ``(u - m_x a) * axis``, with ``a`` the acceleration of the last
  step; command components off the axis are held by the robot and not sensed.

Speed: the dartpy ``Joint`` methods cost ~2 µs a call here, ``DegreeOfFreedom``
methods ~0.13 µs, so the hot loop only talks to the DOF; the state is kept in Python
floats and noise is pre-drawn in blocks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from knowexec.transforms import as_rigid
from knowexec.world.interface import EE_COLUMNS, Command, ObjectState, Observation, Panel

KINDS = ("drawer", "tray")
_GRAVITY = (0.0, 0.0, -9.81)
_NOISE_BLOCK = 4096          # rows of pre-drawn noise (9 normals a row)


def _identity_pose() -> tuple[tuple[float, ...], ...]:
    return _as_pose(np.eye(4))


def _as_pose(pose: Any) -> tuple[tuple[float, ...], ...]:
    """A 4x4 rigid transform (``knowexec.transforms.RIGID_TOL``) as a tuple of row tuples
    (hashable, immutable); ValueError if it is not one."""
    return tuple(map(tuple, as_rigid(pose, "slide pose").tolist()))


@dataclass(frozen=True)
class SlideParams:
    """A drawer or tray: its frame, masses, friction (Stribeck) and travel.

    ``pose``: 4x4 world frame of the slide; its x axis is the pull/open direction and its
    origin is the handle when closed (q = 0). Stored as a tuple of rows; use
    :meth:`pose_matrix` for an array.
    """

    name: str
    kind: str = "drawer"
    pose: Any = field(default_factory=_identity_pose)
    mass: float = 2.0                 # kg, moving part
    load: float = 0.0                 # kg added (paper, pepper, ...)
    static_friction: float = 8.0      # N, breakaway F_s
    coulomb_friction: float = 5.0     # N, sliding F_c
    viscous: float = 2.0              # N s/m
    stribeck_velocity: float = 0.01   # m/s, v_s of the Stribeck curve
    travel: float = 0.30              # m, limits [0, travel]
    closing_contact: float = 0.0      # N, extra friction at q = 0 (ramps to 0 ...)
    closing_contact_zone: float = 0.01  # m, ... at q = closing_contact_zone

    def __post_init__(self) -> None:
        object.__setattr__(self, "pose", _as_pose(self.pose))
        if self.kind not in KINDS:
            raise ValueError(f"slide kind must be one of {KINDS}, got {self.kind!r}")
        for name in ("mass", "load", "static_friction", "coulomb_friction", "viscous",
                     "closing_contact"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("stribeck_velocity", "travel", "closing_contact_zone"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")
        if self.static_friction < self.coulomb_friction:
            raise ValueError("static_friction must be >= coulomb_friction (Stribeck)")

    def pose_matrix(self) -> np.ndarray:
        return np.array(self.pose, dtype=float)

    @property
    def axis(self) -> np.ndarray:
        """The pull/open direction in the world (the pose's x axis)."""
        return self.pose_matrix()[:3, 0].copy()

    @property
    def origin(self) -> np.ndarray:
        """The handle's position when closed, in the world."""
        return self.pose_matrix()[:3, 3].copy()


@dataclass(frozen=True)
class SensorNoise:
    """White Gaussian sensor noise (independent per component and per reading)."""

    position_std: float = 5e-5        # m
    velocity_std: float = 1e-3        # m/s, its own std (encoder-based estimate)
    force_std: float = 0.2            # N

    def __post_init__(self) -> None:
        for name in ("position_std", "velocity_std", "force_std"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0")


NO_NOISE = SensorNoise(0.0, 0.0, 0.0)


def stribeck_friction(speed: float, static: float, coulomb: float,
                      stribeck_velocity: float) -> float:
    """Friction level at ``|v|``: F_c + (F_s - F_c) exp(-(|v|/v_s)^2) (Stribeck)."""
    r = speed / stribeck_velocity
    return coulomb + (static - coulomb) * math.exp(-r * r)


def closing_contact_friction(q: float, force: float, zone: float) -> float:
    """Extra friction of the closing contact: force * max(0, 1 - q/zone)."""
    return force * (1.0 - q / zone) if q < zone else 0.0


#: The true state a slide world reports (``truth``), in this order; traced as ``true_<name>``.
TRUTH = ("t", "q", "v", "a", "applied_force", "friction_force", "limit_force", "viscous_force",
         "moving_mass", "friction_level")


class SlideWorld:
    """One slide (drawer or tray) with the end effector attached to its handle: the
    ``World`` protocol for the seed's Appendix A point end effector."""

    robot = "point"
    senses = frozenset({"position", "velocity", "force"})
    trace_columns = EE_COLUMNS + tuple(f"true_{n}" for n in TRUTH)
    plot_panels: tuple[Panel, ...] = ()     # the slide's position is in the primitive's panels

    def __init__(self, params: SlideParams, *, ee_mass: float = 1.0, dt: float = 0.001,
                 delay_ticks: int = 2, noise: SensorNoise = SensorNoise(), seed: int = 0,
                 initial_position: float = 0.0) -> None:
        import dartpy as dart  # local: importing world.slide stays cheap

        if not ee_mass >= 0.0:
            raise ValueError("ee_mass must be >= 0")
        if not dt > 0.0:
            raise ValueError("dt must be > 0")
        if int(delay_ticks) != delay_ticks or delay_ticks < 0:
            raise ValueError("delay_ticks must be an integer >= 0")
        if not 0.0 <= initial_position <= params.travel:
            raise ValueError(f"initial_position must be in [0, {params.travel}]")
        self.params = params
        self.noise = noise
        self._dt = float(dt)
        self._ee_mass = float(ee_mass)
        self._moving_mass = params.mass + params.load + self._ee_mass
        if self._moving_mass <= 0.0:
            raise ValueError("the moving mass (mass + load + ee_mass) must be > 0")

        pose = params.pose_matrix()
        self._axis_t = tuple(float(v) for v in pose[:3, 0])
        self._origin_t = tuple(float(v) for v in pose[:3, 3])
        self._axis = np.array(self._axis_t)
        self._axis.flags.writeable = False
        self._origin = np.array(self._origin_t)
        self._origin.flags.writeable = False
        self._pose_ro = pose
        self._pose_ro.flags.writeable = False
        g_along = sum(g * a for g, a in zip(_GRAVITY, self._axis_t))
        self._ee_gravity_compensation = -self._ee_mass * g_along  # robot holds its EE
        self._gravity_along = (params.mass + params.load) * g_along  # on the slide

        self._world, self._skeleton, self._dof = self._build_dart(dart, params, dt,
                                                                  self._moving_mass)
        self._dof.setPosition(float(initial_position))

        self._delay = int(delay_ticks)
        self._fifo = [0.0] * self._delay
        self._fifo_i = 0

        self._rng = np.random.default_rng(seed)
        self._noise_scale = np.array([noise.position_std] * 3 + [noise.velocity_std] * 3
                                     + [noise.force_std] * 3)
        self._noise_rows: list[list[float]] = []
        self._noise_i = 0

        self._n = 0
        self._q = float(initial_position)
        self._v = 0.0
        self._a = 0.0
        self._u_applied = 0.0
        self._level = self._friction_level(self._q, 0.0)
        self._constraint = 0.0

    # -- construction -----------------------------------------------------------------
    @staticmethod
    def _build_dart(dart: Any, params: SlideParams, dt: float,
                    moving_mass: float) -> tuple[Any, Any, Any]:
        world = dart.simulation.World()
        world.setTimeStep(dt)
        world.setGravity(list(_GRAVITY))
        skeleton = dart.dynamics.Skeleton(params.name)
        joint_props = dart.dynamics.PrismaticJointProperties()
        joint_props.mAxis = [1.0, 0.0, 0.0]        # x of the slide frame
        joint_props.mName = f"{params.name}_slide"
        joint, body = skeleton.createPrismaticJointAndBodyNodePair(
            None, joint_props, dart.dynamics.BodyNodeProperties())
        body.setName(f"{params.name}_body")
        iso = dart.math.Isometry3()
        iso.set_matrix(params.pose_matrix())
        joint.setTransformFromParentBodyNode(iso)
        body.setMass(moving_mass)                   # slide + load + end effector
        joint.setLimitEnforcement(True)
        world.addSkeleton(skeleton)
        dof = skeleton.getDof(0)
        dof.setPositionLowerLimit(0.0)
        dof.setPositionUpperLimit(float(params.travel))
        dof.setDampingCoefficient(float(params.viscous))
        return world, skeleton, dof

    # -- physics ----------------------------------------------------------------------
    def _friction_level(self, q: float, v: float) -> float:
        p = self.params
        return (stribeck_friction(abs(v), p.static_friction, p.coulomb_friction,
                                  p.stribeck_velocity)
                + closing_contact_friction(q, p.closing_contact, p.closing_contact_zone))

    def _delayed(self, u: float) -> float:
        """The Delay block of Figure 1.2: returns the command of delay_ticks ago."""
        if self._delay == 0:
            return u
        i = self._fifo_i
        out = self._fifo[i]
        self._fifo[i] = u
        self._fifo_i = (i + 1) % self._delay
        return out

    def step(self, cmd: Command) -> None:
        """Project ``cmd.force`` on the axis, delay it, apply it, step DART once."""
        try:
            fx, fy, fz = cmd.force.tolist()
        except AttributeError:                      # a plain sequence
            fx, fy, fz = (float(c) for c in cmd.force)
        ax, ay, az = self._axis_t
        u = self._delayed(ax * fx + ay * fy + az * fz)
        dof = self._dof
        level = self._friction_level(self._q, self._v)
        dof.setCoulombFriction(level)
        dof.setForce(u + self._ee_gravity_compensation)
        self._world.step()
        v_old = self._v
        self._q = dof.getPosition()
        self._v = dof.getVelocity()
        self._a = (self._v - v_old) / self._dt
        self._constraint = dof.getConstraintImpulse() / self._dt
        self._u_applied = u
        self._level = level
        self._n += 1

    # -- sensing ----------------------------------------------------------------------
    def _noise_row(self) -> list[float]:
        if self._noise_i >= len(self._noise_rows):
            block = self._rng.standard_normal((_NOISE_BLOCK, 9)) * self._noise_scale
            self._noise_rows = block.tolist()
            self._noise_i = 0
        row = self._noise_rows[self._noise_i]
        self._noise_i += 1
        return row

    def observe(self) -> Observation:
        """Sensed end-effector state (world frame) and the true joint state."""
        n = self._noise_row()
        q, v = self._q, self._v
        ax, ay, az = self._axis_t
        ox, oy, oz = self._origin_t
        f = self._u_applied - self._ee_mass * self._a
        return Observation(
            t=self._n * self._dt,
            position=np.array((ox + q * ax + n[0], oy + q * ay + n[1], oz + q * az + n[2])),
            velocity=np.array((v * ax + n[3], v * ay + n[4], v * az + n[5])),
            force=np.array((f * ax + n[6], f * ay + n[7], f * az + n[8])),
            objects={self.params.name: ObjectState(pose=self._pose_ro, joint_position=q,
                                                   joint_velocity=v)},
        )

    def _truth_values(self) -> list[float]:
        """True state of the last step, in the order of ``TRUTH``.

        ``friction_force`` and ``limit_force`` split DART's constraint force: away from
        the limits it is all friction; at a limit the friction takes up to its level and
        the limit the rest (the split is not unique there; this is the convention).
        ``viscous_force`` is what DART's (implicit) joint damping did: the force balance's rest.
        """
        c = self._constraint
        q = self._q
        at_limit = q <= 1e-9 or q >= self.params.travel - 1e-9
        friction = max(-self._level, min(self._level, c)) if at_limit else c
        return [self._n * self._dt, q, self._v, self._a, self._u_applied, friction, c - friction,
                self._moving_mass * self._a - self._u_applied - self._gravity_along - c,
                self._moving_mass, self._level]

    def truth(self) -> dict[str, float]:
        """True state of the last step (for traces and tests), by name (``TRUTH``)."""
        return dict(zip(TRUTH, self._truth_values()))

    def trace_values(self, obs: Observation, command: Command) -> list[float]:
        """This tick's trace row: the sensed end effector, the command, the true state."""
        return [*obs.position.tolist(), *obs.velocity.tolist(), *obs.force.tolist(),
                *command.force.tolist(), *self._truth_values()]

    def perceive(self) -> None:
        """No slow percepts: the slide world has no camera."""

    def hold_command(self, obs: Observation) -> Command:
        """Hold still: no force (the robot holds its own end effector's gravity)."""
        return Command(force=np.zeros(3))

    # -- properties -------------------------------------------------------------------
    @property
    def t(self) -> float:
        return self._n * self._dt

    @property
    def dt(self) -> float:
        return self._dt

    @property
    def q(self) -> float:
        """True stroke after the last step (m)."""
        return self._q

    @property
    def v(self) -> float:
        """True slide velocity after the last step (m/s)."""
        return self._v

    @property
    def dart_world(self) -> Any:
        """The DART world (to add a robot to: ``world.arm_slide``)."""
        return self._world

    @property
    def axis(self) -> np.ndarray:
        """Unit pull/open direction (world frame), read-only."""
        return self._axis

    @property
    def origin(self) -> np.ndarray:
        """Handle position when closed (world frame), read-only."""
        return self._origin

    @property
    def moving_mass(self) -> float:
        return self._moving_mass

    @property
    def delay_ticks(self) -> int:
        return self._delay
