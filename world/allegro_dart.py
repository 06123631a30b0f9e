"""The Allegro hand (index, middle, thumb) as a DART skeleton with its joint and palm
controllers; ``world.hand`` puts it on the grasp table.

Modelling choices:

* **One source of truth.** The skeleton is built from ``world.allegro.HandModel``: the
  same joint origins, axes, limits, link boxes, palm box and fingertip spheres
  (r = 0.014 m) the planner uses, so the DART fingertips and the model agree to rounding.
* **Masses** (:data:`LINK_MASSES`): the vendor URDF's link masses (finger links 0.0119,
  0.065, 0.0355, 0.0096 kg and a 0.0168 kg fingertip; thumb 0.0176, 0.0119, 0.038,
  0.0388 kg and the fingertip), the palm 0.68 kg (the URDF's 0.4154 kg plus the ring
  finger this three-finger hand leaves out and the cabling the URDF omits), 1.08 kg in
  all, the Allegro's published weight. Each link is a solid box for its inertia; the
  fingertip sphere's mass sits on link 3.
* **Mounted** on an arm (``AllegroHand(..., mount=body)``), the palm's free joint is
  passive and a ``WeldJointConstraint`` holds it to the arm's body; no scene uses this
  yet (the LWR's controllers do not know the hand's 1.08 kg).
* **The palm** is the root of the skeleton on a ``FreeJoint`` whose six DOFs are
  VELOCITY actuated: DART drives them to the commanded twist exactly (a kinematic base,
  as if on an arm infinitely stiffer than the grasp), so contacts cannot push the palm
  and a stiff PD on a free body (unstable against the fingers' 10 g links at 1 ms) is
  not needed. Each step the commanded twist is ``palm_gain`` times the pose error
  (capped at ``palm_speed`` m/s and ``palm_turn`` rad/s) towards ``Command.hand_pose``.
* **Finger joints.** Position control is a PD per joint with gravity compensation,
  ``tau = kp (q_s - q) - kd dq + g(q)``, its P and D parts as DART's joint spring and
  damping (integrated implicitly, stable at any gain on links of grams) and ``g(q)`` as
  a joint force; the set point ``q_s`` moves to ``Command.hand_q`` at ``joint_speed``
  rad/s at most (a step to a closed hand would otherwise throw 3 N m at 10 g links: the
  object was hit at 2.9 m/s). Torque control applies ``Command.hand_torques`` plus ``g(q)`` (the
  Allegro firmware compensates gravity too). Always on: viscous joint damping
  ``joint_damping`` and Coulomb joint friction ``joint_friction``. Joint limits are
  enforced by DART's limit constraint. The P and D forces are not saturated (DART does
  not clip spring forces): kp = 3 N m/rad gives the Allegro's ~0.7 N m at 0.23 rad of error.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from knowexec.transforms import as_rigid, rotation_error
from knowexec.world.allegro import HandModel
from knowexec.world.interface import Command

GRAVITY = (0.0, 0.0, -9.81)
_HAND_FRICTION = 1.0

#: Link masses (kg): per finger links 0-3 and the fingertip (URDF), and the palm (see module doc).
LINK_MASSES: dict[str, tuple[float, ...]] = {
    "index": (0.0119, 0.065, 0.0355, 0.0096, 0.0168),
    "middle": (0.0119, 0.065, 0.0355, 0.0096, 0.0168),
    "thumb": (0.0176, 0.0119, 0.038, 0.0388, 0.0168),
}
PALM_MASS = 0.68


class HandWorldError(ValueError):
    """A hand world built or commanded wrongly (names the parameter or command field)."""


def hand_mass() -> float:
    """The hand's total mass (kg): palm and three fingers."""
    return PALM_MASS + sum(sum(m) for m in LINK_MASSES.values())


@dataclass(frozen=True)
class HandParams:
    """The hand's controller and joint physics (SI; gains per joint or one for all)."""

    kp: float | tuple[float, ...] = 3.0          # N m/rad, joint PD stiffness
    kd: float | tuple[float, ...] = 0.03         # N m s/rad, joint PD damping
    joint_damping: float = 0.002                 # N m s/rad, viscous friction (always on)
    joint_friction: float = 0.002                # N m, Coulomb friction (always on)
    palm_gain: float = 20.0                      # 1/s, palm twist per unit pose error
    palm_speed: float = 0.5                      # m/s, palm speed cap
    palm_turn: float = 3.0                       # rad/s, palm turn-rate cap
    joint_speed: float = 3.0                     # rad/s, the PD's set point moves to hand_q at most this fast
    fingertip_radius: float = 0.014              # m (SynTouch)

    def gains(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        kp = np.broadcast_to(np.asarray(self.kp, dtype=float), (n,)).copy()
        kd = np.broadcast_to(np.asarray(self.kd, dtype=float), (n,)).copy()
        if np.any(kp < 0.0) or np.any(kd < 0.0):
            raise HandWorldError(f"HandParams.kp and kd must be >= 0 (got kp={self.kp}, kd={self.kd})")
        if not self.joint_speed > 0.0:
            raise HandWorldError(f"HandParams.joint_speed must be > 0 rad/s (got {self.joint_speed})")
        return kp, kd


def isometry(dart: Any, m: np.ndarray) -> Any:
    iso = dart.math.Isometry3()
    iso.set_matrix(np.asarray(m, dtype=float))
    return iso


def translation(p: Any) -> np.ndarray:
    t = np.eye(4)
    t[:3, 3] = p
    return t


def box_moment(mass: float, size: np.ndarray) -> np.ndarray:
    x, y, z = size
    return mass / 12.0 * np.diag([y * y + z * z, x * x + z * z, x * x + y * y])


def add_shape(body: Any, shape: Any, name: str, pose: np.ndarray, friction: float, dart: Any) -> Any:
    node = body.createShapeNode(shape)
    node.setName(name)
    node.createVisualAspect()
    node.createCollisionAspect()
    node.createDynamicsAspect().setFrictionCoeff(float(friction))
    node.setRelativeTransform(isometry(dart, pose))
    return node


class AllegroHand:
    """The hand's skeleton in a DART world, its controller and its fingertip sensing."""

    def __init__(self, world: Any, model: HandModel, params: HandParams = HandParams(),
                 palm_pose: np.ndarray | None = None, q0: np.ndarray | None = None,
                 name: str = "allegro", mount: Any | None = None, mount_offset: np.ndarray | None = None) -> None:
        """``mount``: a DART body (an arm's flange or tool) to carry the hand, the palm at
        ``mount_offset`` (4x4, default identity) in its frame, held by a weld constraint
        (the palm's free joint is then passive and ``palm_pose`` / ``Command.hand_pose``
        are not used); without it the palm is driven free-floating (module doc)."""
        import dartpy as dart

        self._dart = dart
        self.model = model
        self.params = params
        self.name = name
        self._dt = float(world.getTimeStep())
        n = len(model.joint_names)
        self._kp, self._kd = params.gains(n)
        skel = dart.dynamics.Skeleton(name)
        root, palm = skel.createFreeJointAndBodyNodePair(None)
        root.setName(f"{name}_palm_pose")
        palm.setName(f"{name}_palm")
        palm.setInertia(dart.dynamics.Inertia(PALM_MASS, list(model.palm_box_centre),
                                              box_moment(PALM_MASS, model.palm_box_size)))
        add_shape(palm, dart.dynamics.BoxShape(list(model.palm_box_size)), f"{name}_palm_box",
                   translation(model.palm_box_centre), _HAND_FRICTION, dart)
        self._mount = mount
        if mount is None:
            root.setActuatorType(dart.dynamics.ActuatorType.VELOCITY)
        else:
            offset = np.eye(4) if mount_offset is None else as_rigid(mount_offset, "mount_offset")
            palm_pose = np.asarray(mount.getWorldTransform().matrix()) @ offset
        self._links: list[Any] = []
        self._tips: list[Any] = []
        for f, ch in enumerate(model.chains):
            parent = palm
            masses = LINK_MASSES[ch.name]
            for j in range(4):
                props = dart.dynamics.RevoluteJointProperties()
                props.mAxis = list(map(float, ch.axes[j]))
                props.mName = model.joint_names[4 * f + j]
                joint, body = skel.createRevoluteJointAndBodyNodePair(
                    parent, props, dart.dynamics.BodyNodeProperties())
                body.setName(f"{name}_{ch.name}_link{j}")
                joint.setTransformFromParentBodyNode(isometry(dart, ch.joint_origins[j]))
                joint.setLimitEnforcement(True)
                joint.setPositionLowerLimit(0, float(ch.q_lower[j]))
                joint.setPositionUpperLimit(0, float(ch.q_upper[j]))
                joint.setCoulombFriction(0, float(params.joint_friction))
                size, centre = ch.box_sizes[j], ch.box_centres[j]
                m, com, moment = masses[j], centre, box_moment(masses[j], size)
                if j == 3:                            # the fingertip's mass sits on link 3
                    m_tip = masses[4]
                    com = (masses[j] * centre + m_tip * ch.tip) / (masses[j] + m_tip)
                    moment = (box_moment(masses[j], size)
                              + _point_moment(masses[j], centre - com) + _point_moment(m_tip, ch.tip - com)
                              + 0.4 * m_tip * params.fingertip_radius ** 2 * np.eye(3))
                    m = masses[j] + m_tip
                body.setInertia(dart.dynamics.Inertia(m, list(com), moment))
                add_shape(body, dart.dynamics.BoxShape(list(size)), f"{name}_{ch.name}_box{j}",
                           translation(centre), _HAND_FRICTION, dart)
                if j == 3:
                    tip = add_shape(body, dart.dynamics.SphereShape(float(params.fingertip_radius)),
                                     f"{name}_{ch.name}_tip", translation(ch.tip), _HAND_FRICTION, dart)
                    self._tips.append(tip)
                self._links.append(body)
                parent = body
        skel.enableSelfCollisionCheck()
        skel.disableAdjacentBodyCheck()
        world.addSkeleton(skel)
        self._skel = skel
        self._root = root
        self._palm = palm
        self._n = n
        self.tip_names = tuple(t.getName() for t in self._tips)
        self.tip_shapes = tuple(t.getShape() for t in self._tips)   # dartpy hands back these same objects
        self._palm_target = np.eye(4) if palm_pose is None else as_rigid(palm_pose, "palm pose")
        q_start = self.open_configuration() if q0 is None else self._check_q(q0, "q0")
        self._q_target = q_start.copy()
        self._torques: np.ndarray | None = None
        self._position_mode = True
        self.reset(q_start, self._palm_target)
        if mount is not None:                    # the weld holds the relative pose it is made at
            world.getConstraintSolver().addConstraint(dart.constraint.WeldJointConstraint(mount, palm))

    # -- construction helpers ---------------------------------------------------------
    def open_configuration(self) -> np.ndarray:
        """The open hand: every joint at 0 but the thumb's opposition (J12) at its lower limit."""
        q = np.zeros(self._n)
        return self.model.clip(q)

    def blacklist_in(self, filt: Any) -> None:
        """Add to a DART ``BodyNodeCollisionFilter`` the hand's link pairs that touch by
        design (all but ``HandModel.self_collision_pairs``)."""
        bodies = [*self._links, self._palm]          # link_boxes order: finger links, then palm
        checked = {tuple(p) for p in self.model.self_collision_pairs().tolist()}
        for i in range(len(bodies)):
            for j in range(i + 1, len(bodies)):
                if (i, j) not in checked:
                    filt.addBodyNodePairToBlackList(bodies[i], bodies[j])

    def _check_q(self, q: Any, what: str) -> np.ndarray:
        a = np.asarray(q, dtype=float)
        if a.shape != (self._n,) or not np.isfinite(a).all():
            raise HandWorldError(f"{what} must be {self._n} finite joint angles "
                                 f"({', '.join(self.model.joint_names)}), got shape {a.shape}")
        return a

    # -- state ------------------------------------------------------------------------
    @property
    def skeleton(self) -> Any:
        return self._skel

    @property
    def palm_body(self) -> Any:
        return self._palm

    def reset(self, q: Any, palm_pose: Any | None = None) -> None:
        """Put the hand at ``q`` (and the palm at ``palm_pose``), at rest, targets there."""
        q = self._check_q(q, "q")
        if palm_pose is not None:
            self._palm_target = as_rigid(palm_pose, "palm pose")
        positions = np.concatenate([self._dart.dynamics.FreeJoint.convertToPositions(
            isometry(self._dart, self._palm_target)), q])
        self._skel.setPositions(positions)
        self._skel.setVelocities(np.zeros(6 + self._n))
        self._q_target = q.copy()
        self._rest = q.copy()
        self._position_mode = True
        self._apply_mode()

    @property
    def q(self) -> np.ndarray:
        return np.asarray(self._skel.getPositions())[6:]

    @property
    def dq(self) -> np.ndarray:
        return np.asarray(self._skel.getVelocities())[6:]

    def palm_pose(self) -> np.ndarray:
        return np.asarray(self._palm.getWorldTransform().matrix())

    def palm_target(self) -> np.ndarray:
        return self._palm_target.copy()

    def q_target(self) -> np.ndarray:
        return self._q_target.copy()

    def palm_twist(self) -> np.ndarray:
        """[v; omega] of the palm frame's origin, world frame."""
        v = np.asarray(self._palm.getLinearVelocity())
        w = np.asarray(self._palm.getAngularVelocity())
        return np.concatenate([v, w])

    def fingertip_poses(self) -> np.ndarray:
        """(3, 4, 4) fingertip frames (the sphere centres, link 3's axes), world frame."""
        return np.stack([np.asarray(t.getWorldTransform().matrix()) for t in self._tips])

    # -- control ----------------------------------------------------------------------
    def command(self, cmd: Command) -> None:
        """Take a command's hand fields (each held until the next command that has it)."""
        if cmd.hand_pose is not None:
            self._palm_target = as_rigid(cmd.hand_pose, "Command.hand_pose")
        before = (self._position_mode, self._q_target)
        if cmd.hand_q is not None:
            self._q_target = self.model.clip(self._check_q(cmd.hand_q, "Command.hand_q"))
            if not self._position_mode:
                self._rest = self.q                  # the set point starts where the joints are
            self._position_mode = True
        if cmd.hand_torques is not None:
            self._torques = self._check_q(cmd.hand_torques, "Command.hand_torques")
            if cmd.hand_q is None:
                self._position_mode = False
        elif cmd.hand_q is not None:
            self._torques = None
        if before[0] != self._position_mode or not np.array_equal(before[1], self._q_target):
            self._apply_mode()                   # the joint springs change only when asked to

    def _apply_mode(self) -> None:
        kp = self._kp if self._position_mode else np.zeros(self._n)
        kd = self._kd if self._position_mode else np.zeros(self._n)
        for i in range(self._n):
            dof = self._skel.getDof(6 + i)
            dof.setSpringStiffness(float(kp[i]))
            dof.setRestPosition(float(self._rest[i]))
            dof.setDampingCoefficient(float(kd[i] + self.params.joint_damping))

    def before_step(self) -> np.ndarray:
        """Set this step's joint forces (gravity compensation + torques) and palm twist;
        returns the joint forces applied."""
        skel = self._skel
        tau = np.asarray(skel.getGravityForces())[6:].copy()   # g(q): M ddq + c + g = tau
        if self._torques is not None:
            tau += self._torques
        if self._position_mode and not np.array_equal(self._rest, self._q_target):
            step = self.params.joint_speed * self._dt
            moved = np.clip(self._q_target - self._rest, -step, step)
            self._rest = self._rest + moved
            for i in np.flatnonzero(moved):
                skel.getDof(6 + int(i)).setRestPosition(float(self._rest[i]))
        if self._mount is not None:                             # carried: the palm's joint is passive
            skel.setCommands(np.concatenate([np.zeros(6), tau]))
            return tau
        p = self.params
        pose = self.palm_pose()
        v = p.palm_gain * (self._palm_target[:3, 3] - pose[:3, 3])
        w = p.palm_gain * rotation_error(self._palm_target[:3, :3], pose[:3, :3])
        v *= min(1.0, p.palm_speed / max(float(np.linalg.norm(v)), 1e-12))
        w *= min(1.0, p.palm_turn / max(float(np.linalg.norm(w)), 1e-12))
        commands = np.concatenate([w, v, tau])          # dartpy 6.20's FreeJoint velocity: [omega; v], world frame

        skel.setCommands(commands)
        return tau


def _point_moment(mass: float, r: np.ndarray) -> np.ndarray:
    """Parallel-axis term of a point mass at ``r`` from the centre of mass."""
    return mass * (float(r @ r) * np.eye(3) - np.outer(r, r))


