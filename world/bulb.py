"""A light bulb in a threaded socket on the grasp table (Appendix C, Section V-C: the bulb
replacement, "the resistance torque between the bulb and the socket increases significantly
at the last phase"; the slip of a fingertip by the friction cone, mu = 0.9, Fig. 14).

**The bulb** (``BulbParams``, ``bulb_object``): an E27 / A60-like bulb, 30 g: a base
(the thread) a cylinder of D 26.5 mm, 25 mm high, a straight neck tangent to the globe, the
globe a sphere of D 60 mm, 105 mm tall in all (bulb frame: the base's bottom centre, z up).
Its ``GraspObject`` has the revolved mesh (the camera's, watertight; the inertia is the
mesh's at 30 g) and three collision pieces: the base cylinder, the neck's convex hull and
the globe as an exact sphere (the fingertips touch a sphere). Friction 0.9 against a
fingertip: the seed's mu, so DART's cone and the primitive's slip test agree.

**The thread** (``BulbBody``): the bulb is a *free* DART body (6 DOF, like any grasped
object) held on the socket by forces of our own, added every step just before DART steps
(``BulbBody.apply_thread``, from ``BulbSocketWorld._apply_external_wrench``). Its angle
``angle`` (rad since the start, screwing in, clockwise seen from above, positive) is the
unwrapped twist about the socket's axis (the swing-twist decomposition, 2 atan2(q_z, q_w)):
 - radial springs-dampers (``radial_stiffness`` 5 kN/m) pull the axis point at the centre
   of mass's height onto the socket's axis, a tilt spring (``tilt_stiffness`` 4 N m/rad)
   the bulb's axis onto it (torque -k (z x a)); at the centre of mass they do not couple;
 - the screw: the height tied to the angle, z = z_start - pitch theta / 2 pi, by a spring on
   e = z - z(theta) (``screw_stiffness`` 5 kN/m): its force -k e along the axis and, by the
   virtual work of U = k e^2 / 2, the lead's torque k e pitch / 2 pi about it (a push down
   screws it in; the weight's share, 1.7e-4 N m, is under the friction: nearly self-locking).
   The weight sinks it ``sag`` = m g / k (0.06 mm) below the thread's line;
 - these three are explicit, critically damped (``damping_ratio``), checked stable at the
   step when built (symplectic Euler: (w dt)^2 + 4 zeta w dt kept under 2; at 1 kHz w dt is
   0.41, 0.43, 0.41);
 - the thread's friction on theta: a bristle (sigma0 ``bristle_stiffness`` 1000 N m/rad,
   sigma1 critical) whose level is tau_f(phi), advanced over the step's turn by
   ``world.slide.bristle_update`` (elasto-plastic: no drift); its torque is that of the
   sticking bristle by backward Euler (stable at any stiffness) with the torques on theta
   known this step (the external one, the lead's, and the hand's contacts as the last step's
   angular acceleration gives them, I_zz alpha minus what was applied), clipped to +-tau_f:
   it sticks below the level and turns above it;
 - the seat (home) and the thread's end (``thread_turns`` = 2.5 out) are one-sided stops on
   theta (``stop_stiffness`` 1000 N m/rad, critically damped, solved with the bristle by
   backward Euler: only pushing out).
It starts ``start_turns`` = 1.75 turns from home (6.3 mm out). ``phi`` = angle / angle to
home, clipped to [0, 1] (the seed's completion: "the ratio between current rotational angle
and maximal rotational angle").

**The resistance** (``resistance_torque``): the thread's friction level, set each step from phi:

    tau_f(phi) = tau_0                                            phi <= phi_b
    tau_f(phi) = tau_0 + (tau_s - tau_0) ((phi - phi_b) / (1 - phi_b))^p   phi > phi_b

tau_0 = 0.02 N m, tau_s = 0.12 N m at the seat, phi_b = 0.8 (the seed's break point of the
learned stiffness, Fig. 12), p = 1 (a linear rise, like the seed's stiffness model): six
times the running torque at home. For scale: two fingertips on the globe (r 30 mm) hold
0.02 N m with 0.33 N of shear each and 0.12 N m with 2 N each (2.2 N of normal force at mu
0.9), what the Allegro's fingertips press with: the last phase is where they slip.

**The socket** is a cylinder (D 40 mm, 30 mm high) on the table; the bulb's base sits in
it (the base's bottom 5 mm above the table at home), the pair bulb-table out of the
collision check (the joint is their contact); the hand collides with both.

**The world** (``BulbSocketWorld``): a ``GraspTableWorld`` whose object is this bulb:
the same hand, fingertip contacts, forces and tactile (``world.hand``), the same external
wrench and perturbation. It is built as a grasp table of the bulb and then its free body is
swapped for a ``BulbBody`` (``world.hand`` has no hook to build another kind of object).
Its contact solver is PGS (DART's secondary solver made the primary; DART warns that it
ignores the request, yet reports PGS as the primary and the cone holds). Its truth adds the
bulb's angle, phi and home; ``outcome()`` says how far in it is.

**Slip by the friction cone** (``friction_ratio``, ``fingertip_contact_forces``): the
world-side truth of the seed's test ``sqrt(f_cx^2 + f_cy^2) > mu f_cz``: each fingertip's
contact force in its contact frame (z the normal pressing into the fingertip, x, y
tangential) and |f_t| / f_n. The observation's ``FingertipState`` carries the force in the
world frame and the contact point (the normal is the point's direction from the fingertip's
centre, as ``contact_frames`` forms it).

**The friction cone, now held.** On the old bulb (a DART ScrewJoint with joint Coulomb
friction) the index-thumb pinch held a static |f_t| / f_n of 1.46 and 5.3, above DART's
pyramid (sqrt(2) 0.9 = 1.27). The free body alone does not cure it: with Dantzig the same
pinch, where the curling fingers lift the bulb against the thread (~2 N), gave 0.72 and
2.34 (DART's own contact normals). With PGS it gives 0.77 and 0.90: the fingertips slide up
until the shear is in the cone. PGS alone (no fallback) zeroes every impulse when it does not
converge and the grip fails: keep the secondary as it is.

Measured (``tests/world/test_bulb.py``, 1 kHz, 10 tests in 15 s): 0.3 N m screws it home
from 1.75 turns: advance pitch x turns within 5 %, then the seat holds it within 1e-3 rad;
a torque ramp of 0.02 N m/s starts the turn at the law's level within 5 % at phi 0, 0.5
and 0.9; +0.05 N m about z unscrews it, the rise pitch x turns to 1e-3, and let go it
stops. The index-thumb pinch (12 mm squeeze, N 1.10 and 1.15 N) holds still at ratios 0.77
and 0.90; twisting the palm 20 deg about the socket's axis turns the bulb 16.1 deg at phi 0.4
(0.02 N m under 2 mu N r = 0.061 N m; the contacts move 0.8 mm on the glass) and 0.14 deg
at phi 0.97 (0.105 N m over it: both fingertips reach 1.27, the pyramid's corner, and slide
4.7-6.4 mm over the globe). A 1 N side push at the globe's centre: tilt 0.17 deg, the axis
0.05 mm off at the thread and 0.20 mm at the centre of mass. Building 0.3 s, a step 0.6 ms.
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import trimesh

from knowexec.world.allegro import FINGERS, HandModel, allegro_model
from knowexec.world.allegro_dart import GRAVITY, HandWorldError, add_shape, isometry, translation
from knowexec.world.hand import TRUTH, GraspTableParams, GraspTableWorld, ObjectBody, _object_inertia
from knowexec.world.interface import EE_COLUMNS, Command, Panel
from knowexec.world.meshes import revolved_solid
from knowexec.world.objects import CollisionPiece, GraspObject
from knowexec.world.slide import bristle_update


class BulbError(ValueError):
    """A bulb or socket set up wrongly (names the parameter and the fix)."""


@dataclass(frozen=True)
class BulbParams:
    """An E27 bulb in its socket and the thread's resistance (SI; module doc)."""

    globe_diameter: float = 0.060       # m (A60)
    base_diameter: float = 0.0265       # m (E27 thread)
    base_height: float = 0.025          # m
    height: float = 0.105               # m, base bottom to globe top
    mass: float = 0.030                 # kg
    friction: float = 0.9               # Coulomb, glass against a fingertip (the seed's mu)
    pitch: float = 0.0036               # m per turn (E27)
    start_turns: float = 1.75           # turns from home at the start
    thread_turns: float = 2.5           # turns from home where the thread ends (the lower stop)
    friction_torque: float = 0.02       # N m, tau_0: the running torque up to break_phase
    seat_torque: float = 0.12           # N m, tau_s: at home
    break_phase: float = 0.8            # phi_b
    rise_power: float = 1.0             # p: the rise's shape after phi_b (1 linear)
    thread_damping: float = 0.0         # N m s/rad, the thread's viscous friction while it turns (grease)
    socket_diameter: float = 0.040      # m
    socket_height: float = 0.030        # m, the socket on the table; its top is flush with the base's at home
    socket_xy: tuple[float, float] = (0.0, 0.0)   # m, where the socket stands on the table
    # the socket's hold on the free bulb (module doc): explicit springs, critically damped at damping_ratio 1
    radial_stiffness: float = 5000.0    # N/m, the axis at the centre of mass's height onto the socket's
    tilt_stiffness: float = 4.0         # N m/rad, the bulb's axis onto the socket's
    screw_stiffness: float = 5000.0     # N/m, the height onto the thread's z(theta)
    damping_ratio: float = 1.0          # of the three springs above
    # the turns' friction and stops (implicit, so stiff at any step)
    bristle_stiffness: float = 1000.0   # N m/rad, sigma0 of the thread's bristle
    bristle_damping: float | None = None   # N m s/rad, sigma1; None: critical, 2 sqrt(sigma0 I_theta)
    stop_stiffness: float = 1000.0      # N m/rad, the seat and the thread's end (critically damped)

    def __post_init__(self) -> None:
        positive = ("globe_diameter", "base_diameter", "base_height", "height", "mass", "pitch",
                    "start_turns", "socket_diameter", "socket_height", "radial_stiffness", "tilt_stiffness",
                    "screw_stiffness", "damping_ratio", "bristle_stiffness", "stop_stiffness")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise BulbError(f"BulbParams.{name} must be a number > 0, got {v!r}")
        for name in ("friction", "friction_torque", "seat_torque", "thread_damping"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise BulbError(f"BulbParams.{name} must be a number >= 0, got {v!r}")
        if self.bristle_damping is not None and not (isinstance(self.bristle_damping, (int, float))
                                                     and math.isfinite(self.bristle_damping)
                                                     and self.bristle_damping >= 0.0):
            raise BulbError(f"BulbParams.bristle_damping must be a number >= 0 (N m s/rad) or None (critical), "
                            f"got {self.bristle_damping!r}")
        if self.seat_torque < self.friction_torque:
            raise BulbError(f"BulbParams.seat_torque ({self.seat_torque} N m) must be >= friction_torque "
                            f"({self.friction_torque} N m): the resistance rises toward the seat")
        if not 0.0 <= self.break_phase < 1.0:
            raise BulbError(f"BulbParams.break_phase must be in [0, 1), got {self.break_phase!r}")
        if not self.rise_power > 0.0:
            raise BulbError(f"BulbParams.rise_power must be > 0, got {self.rise_power!r}")
        if not self.thread_turns >= self.start_turns:
            raise BulbError(f"BulbParams.thread_turns ({self.thread_turns}) must be >= start_turns "
                            f"({self.start_turns}): the bulb starts on the thread")
        if not self.base_diameter < self.globe_diameter:
            raise BulbError(f"BulbParams.base_diameter ({self.base_diameter} m) must be < globe_diameter "
                            f"({self.globe_diameter} m)")
        if not self.height > self.base_height + self.globe_diameter:
            raise BulbError(f"BulbParams.height ({self.height} m) must exceed base_height + globe_diameter "
                            f"({self.base_height + self.globe_diameter} m): the neck joins them")
        if not self.socket_diameter > self.base_diameter:
            raise BulbError(f"BulbParams.socket_diameter ({self.socket_diameter} m) must be > base_diameter "
                            f"({self.base_diameter} m)")
        if not self.socket_height >= self.base_height:
            raise BulbError(f"BulbParams.socket_height ({self.socket_height} m) must be >= base_height "
                            f"({self.base_height} m): the base sits in the socket")

    @property
    def home_angle(self) -> float:
        """The angle (rad) from the start to home."""
        return 2.0 * math.pi * self.start_turns

    @property
    def globe_centre_z(self) -> float:
        """The globe's centre above the bulb frame (m)."""
        return self.height - self.globe_diameter / 2.0

    @property
    def seat_z(self) -> float:
        """The bulb frame's height above the socket's foot at home (m)."""
        return self.socket_height - self.base_height


def resistance_torque(phi: Any, params: BulbParams = BulbParams()) -> np.ndarray | float:
    """The thread's friction torque (N m) at completion ``phi`` (module doc's law)."""
    p = params
    x = np.clip((np.asarray(phi, dtype=float) - p.break_phase) / (1.0 - p.break_phase), 0.0, 1.0)
    tau = p.friction_torque + (p.seat_torque - p.friction_torque) * x ** p.rise_power
    return float(tau) if np.ndim(tau) == 0 else tau


# ----------------------------------------------------------------------------- the bulb's shape

def _neck_tangent(p: BulbParams) -> tuple[float, float]:
    """(r, z) where the straight neck from the base's top edge meets the globe tangentially."""
    rb, zb = p.base_diameter / 2.0, p.base_height
    rg, zc = p.globe_diameter / 2.0, p.globe_centre_z
    dr, dz = rb, zb - zc
    length = math.hypot(dr, dz)
    theta = math.atan2(dz, dr) + math.acos(rg / length)
    return rg * math.cos(theta), zc + rg * math.sin(theta)


def _ring(r: float, z: float, n: int = 48) -> np.ndarray:
    a = 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([r * np.cos(a), r * np.sin(a), np.full(n, z)])


def bulb_object(params: BulbParams = BulbParams(), name: str = "bulb") -> GraspObject:
    """The bulb as a ``GraspObject``: its revolved mesh and collision pieces (module doc)."""
    p = params
    rb, hb, rg, zc = p.base_diameter / 2.0, p.base_height, p.globe_diameter / 2.0, p.globe_centre_z
    rt, zt = _neck_tangent(p)
    theta0 = math.atan2(zt - zc, rt)
    arc = np.linspace(theta0, math.pi / 2.0, 40)
    outline = np.vstack([[(0.0, 0.0), (rb, 0.0), (rb, hb)],
                         np.column_stack([rg * np.cos(arc), zc + rg * np.sin(arc)])])
    outline[-1, 0] = 0.0
    mesh = revolved_solid(outline, 96)
    pieces = (CollisionPiece("cylinder", (rb, hb), translation((0.0, 0.0, hb / 2.0))),
              CollisionPiece("convex", (), np.eye(4),
                             trimesh.convex.convex_hull(np.vstack([_ring(rb, hb), _ring(rt, zt)]))),
              CollisionPiece("sphere", (rg,), translation((0.0, 0.0, zc))))
    return GraspObject(name, mesh, pieces, mass=p.mass, friction=p.friction)


def socket_pose(params: BulbParams, table_z: float = 0.0) -> np.ndarray:
    """The socket's foot on the table (world)."""
    return translation((params.socket_xy[0], params.socket_xy[1], table_z))


def start_pose(params: BulbParams, table_z: float = 0.0) -> np.ndarray:
    """The bulb frame at the start: ``start_turns`` x pitch above its seat."""
    return socket_pose(params, table_z) @ translation((0.0, 0.0, params.seat_z + params.start_turns * params.pitch))


# ----------------------------------------------------------------------------- the thread

def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _twist_about_z(rot: np.ndarray) -> float:
    """The twist (rad, about world +z) of the swing-twist decomposition of ``rot``: 2 atan2(q_z, q_w)."""
    return math.atan2(rot[1, 0] - rot[0, 1], rot[0, 0] + rot[1, 1])


def _implicit(springs: list[tuple[float, float, float]], w: float, known: float, inertia: float,
              dt: float) -> list[float]:
    """Spring-dampers (stiffness k, damping c, deflection x) on one coordinate over one step, by
    backward Euler with the other torques ``known`` (stable at any stiffness; at rest they balance
    ``known`` with their own static stiffness): w' = (w + dt (known - sum k x) / I) / (1 + dt sum h / I),
    h = k dt + c, and each torque -(k (x + dt w') + c w')."""
    h = [k * dt + c for k, c, _ in springs]
    w1 = (w + dt * (known - sum(k * x for k, _, x in springs)) / inertia) / (1.0 + dt * sum(h) / inertia)
    return [-k * x - hi * w1 for (k, _, x), hi in zip(springs, h)]


class BulbBody(ObjectBody):
    """The bulb as a free DART body held on its thread by the forces of ``apply_thread``
    (``ObjectBody``'s interface; module doc)."""

    def __init__(self, world: Any, obj: GraspObject, params: BulbParams, table_z: float = 0.0,
                 name: str = "object", dt: float = 0.001) -> None:
        self.bulb = params
        self._dt = float(dt)
        self._axis_xy = np.asarray(params.socket_xy, dtype=float)
        super().__init__(world, obj, start_pose(params, table_z), name)
        self._com_z0 = float(self._com_world()[2])     # the centre of mass's height at the start
        self._check_stability()
        self._theta = 0.0                  # turned in since the start (rad), unwrapped
        self._psi = 0.0                    # the last twist read (rad, about +z)
        self._bristle = 0.0                # the thread's bristle deflection (rad, in positive)
        self._other = 0.0                  # torque about z of everything but the thread (N m), last step's
        self._ours = 0.0                   # the thread's torque about z applied in the last step (N m)
        self._ext = 0.0                    # the external torque about z in the last step (N m)
        self._wz = 0.0                     # angular velocity about z before the last step (rad/s)
        self._theta_before = 0.0
        self._level = self.resistance()
        self._wrench = np.zeros(6)         # the thread's [force; torque] on the bulb in the last step
        self.set_angle(0.0)                # at rest on the thread: sunk by its weight on the screw spring

    # -- the body's mass properties, re-read when they change (set_fill_mass)
    def _set_inertia(self) -> None:
        super()._set_inertia()
        com, moment = _object_inertia(replace(self.obj, fill_mass=self._fill))
        self._m = float(self.mass)
        self._ixx = float(moment[0, 0])
        lead = self.bulb.pitch / (2.0 * math.pi)
        self._izz = float(moment[2, 2])
        self._itheta = self._izz + self._m * lead ** 2           # the turn drags the mass along the lead
        self._me = 1.0 / (1.0 / self._m + lead ** 2 / self._izz)  # the screw error's own mass
        self._com_local = np.asarray(com, dtype=float)

    def _check_stability(self) -> None:
        """The explicit springs (radial, tilt, screw) at their damping ratio must be stable at dt:
        symplectic Euler's (w dt)^2 + 4 zeta w dt < 4 (kept under half of it)."""
        p, dt = self.bulb, self._dt
        for name, k, m in (("radial_stiffness", p.radial_stiffness, self._m),
                           ("tilt_stiffness", p.tilt_stiffness, self._ixx),
                           ("screw_stiffness", p.screw_stiffness, self._me)):
            x = math.sqrt(k / m) * dt
            if x * x + 4.0 * p.damping_ratio * x > 2.0:
                limit = m * (2.0 / (2.0 * p.damping_ratio + math.sqrt(4.0 * p.damping_ratio ** 2 + 2.0)) / dt) ** 2
                raise BulbError(f"BulbParams.{name} ({k:g}) is not stable at the step dt = {dt:g} s for the "
                                f"bulb's {'mass' if name != 'tilt_stiffness' else 'inertia'} {m:.3g}: "
                                f"lower it below {limit:.3g} or the step")

    @property
    def sag(self) -> float:
        """How far (m) the weight sinks the bulb below the thread's line at rest: m g / screw_stiffness."""
        return -self._m * GRAVITY[2] / self.bulb.screw_stiffness

    def _com_world(self) -> np.ndarray:
        return np.asarray(self._body.getCOM())

    @property
    def joint(self) -> Any:
        """The bulb's DART joint: a free joint (the thread is ``apply_thread``'s forces)."""
        return self._body.getParentJoint()

    def _track(self) -> float:
        psi = _twist_about_z(self.pose()[:3, :3])
        self._theta -= _wrap(psi - self._psi)                 # in: clockwise seen from above, about -z
        self._psi = psi
        return self._theta

    @property
    def angle(self) -> float:
        """The angle turned in since the start (rad; negative: unscrewed past it)."""
        return self._track()

    @property
    def angular_velocity(self) -> float:
        """rad/s, screwing in positive."""
        return -float(np.asarray(self._body.getAngularVelocity())[2])

    @property
    def phi(self) -> float:
        """The completion in [0, 1]: angle / angle to home."""
        return min(1.0, max(0.0, self.angle / self.bulb.home_angle))

    @property
    def advance(self) -> float:
        """How far (m) the bulb has gone in along the thread since the start (its centre of mass's drop)."""
        return self._com_z0 - float(self._com_world()[2])

    def home(self, tol: float = 0.01) -> bool:
        """Seated: within ``tol`` rad of home."""
        return self.angle >= self.bulb.home_angle - tol

    @property
    def limits(self) -> tuple[float, float]:
        """The thread's end and the seat (rad from the start): the turns' one-sided stops."""
        return self.bulb.home_angle - 2.0 * math.pi * self.bulb.thread_turns, self.bulb.home_angle

    def set_angle(self, angle: float) -> None:
        """Put the bulb at ``angle`` (rad from the start) on the thread, at rest (tests, a scene's start)."""
        import dartpy as dart

        lo, hi = self.limits
        if not lo <= angle <= hi:
            raise BulbError(f"bulb angle must be within the thread, [{lo:.3f}, {hi:.3f}] rad; got {angle!r}")
        c, s = math.cos(-angle), math.sin(-angle)
        pose = start_pose(self.bulb, 0.0)
        pose[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        pose[2, 3] = self._com_z0 - angle * self.bulb.pitch / (2.0 * math.pi) - self._com_local[2] - self.sag
        pose[:2, 3] = self._axis_xy
        self._skel.setPositions(dart.dynamics.FreeJoint.convertToPositions(isometry(dart, pose)))
        self._skel.setVelocities(np.zeros(6))
        self._theta, self._psi = float(angle), _twist_about_z(pose[:3, :3])
        self._bristle = self._other = self._ours = self._ext = self._wz = 0.0
        self._theta_before = self._theta
        self._level = self.resistance()

    def resistance(self) -> float:
        """The thread's friction torque now (N m)."""
        return float(resistance_torque(self.phi, self.bulb))

    def update_friction(self) -> None:
        """Set the thread's friction level from phi (``apply_thread`` does it every step)."""
        self._level = self.resistance()

    def thread_wrench(self) -> np.ndarray:
        """(6,) the thread's [force; torque] on the bulb in the last step (world, force at the centre of mass)."""
        return self._wrench.copy()

    @property
    def bristle(self) -> float:
        """The thread's bristle deflection (rad): the friction torque at rest is sigma0 times it."""
        return self._bristle

    def apply_thread(self, external_torque_z: float) -> None:
        """Add the socket's forces for the coming step (module doc): the radial and tilt
        springs, the screw coupling, the thread's friction and the stops; the external torque
        about z of this step (``external_torque_z``, N m) is known, the hand's contacts are
        estimated from the last step's angular acceleration."""
        p, dt = self.bulb, self._dt
        lead = p.pitch / (2.0 * math.pi)
        theta = self._track()
        rot = self.pose()[:3, :3]
        com = self._com_world()
        v = np.asarray(self._body.getCOMLinearVelocity())
        w = np.asarray(self._body.getAngularVelocity())
        w_in = -w[2]
        # the radial springs at the centre of mass's height, the tilt spring (rotation vector z x a)
        cr = 2.0 * p.damping_ratio * math.sqrt(p.radial_stiffness * self._m)
        force = np.zeros(3)
        force[:2] = -p.radial_stiffness * (com[:2] - self._axis_xy) - cr * v[:2]
        ct = 2.0 * p.damping_ratio * math.sqrt(p.tilt_stiffness * self._ixx)
        torque = -p.tilt_stiffness * np.array([-rot[1, 2], rot[0, 2], 0.0]) - ct * np.array([w[0], w[1], 0.0])  # z x a
        # the screw: e = z - z(theta), z(theta) = z_start - lead theta; its force along the axis and
        # the torque of the lead (virtual work: dU/dtheta = k e lead)
        cs = 2.0 * p.damping_ratio * math.sqrt(p.screw_stiffness * self._me)
        e = com[2] - (self._com_z0 - lead * theta)
        pull = p.screw_stiffness * e + cs * (v[2] + lead * w_in)
        force[2] = -pull
        screw_z = pull * lead
        # the thread's friction (a bristle of level tau(phi)) and the stops, on theta (in positive)
        self._level = level = self.resistance()
        known = -(external_torque_z + screw_z + self._other)      # about theta
        sigma1 = p.bristle_damping if p.bristle_damping is not None \
            else 2.0 * math.sqrt(p.bristle_stiffness * self._itheta)
        lo, hi = self.limits
        wall = ((theta - hi, 1.0) if theta + dt * w_in > hi else (theta - lo, -1.0) if theta + dt * w_in < lo
                else None)                                        # a stop the turn reaches this step
        friction, stop = self._turn_torques(known, w_in, wall, level, sigma1)
        ours_z = screw_z - (friction + stop)
        torque[2] = ours_z
        self._body.addExtForce(force, self._com_local, False, True)
        self._body.addExtTorque(torque, False)
        self._wrench = np.concatenate([force, torque])
        self._ours, self._ext, self._wz, self._theta_before = ours_z, float(external_torque_z), float(w[2]), theta

    def _turn_torques(self, known: float, w: float, wall: tuple[float, float] | None, level: float,
                      sigma1: float) -> tuple[float, float]:
        """The thread's friction and the stop's torque on theta this step (N m, in positive): the
        bristle sticking (implicit, with the stop if one is reached) unless that needs more than
        ``level``, then sliding at +-level; a stop only pushes out (``wall``: depth past it, side)."""
        p, dt, inertia = self.bulb, self._dt, self._itheta
        bristle = (p.bristle_stiffness, sigma1, self._bristle)
        if wall is not None:
            depth, side = wall
            stop = (p.stop_stiffness, 2.0 * math.sqrt(p.stop_stiffness * inertia), depth)
            friction, push = _implicit([bristle, stop], w, known, inertia, dt)
            if abs(friction) <= level and side * push < 0.0:
                return friction, push
        friction, = _implicit([bristle], w, known, inertia, dt)
        if abs(friction) > level:                                 # sliding: Coulomb, plus the grease
            friction = math.copysign(level, friction)
            if p.thread_damping > 0.0:
                friction += _implicit([(0.0, p.thread_damping, 0.0)], w, known + friction, inertia, dt)[0]
        if wall is None:
            return friction, 0.0
        push, = _implicit([stop], w, known + friction, inertia, dt)
        return friction, (push if side * push < 0.0 else 0.0)

    def after_step(self) -> None:
        """Advance the bristle over the step's turn and estimate the other torques from it."""
        theta = self._track()
        wz = float(np.asarray(self._body.getAngularVelocity())[2])
        self._other = self._izz * (wz - self._wz) / self._dt - self._ours - self._ext
        self._bristle = bristle_update(self._bristle, theta - self._theta_before, self._level,
                                       self.bulb.bristle_stiffness, "elasto_plastic")


# ----------------------------------------------------------------------------- the world

#: The bulb socket's truth: the grasp table's and the bulb's angle (rad), phi, home (0/1), resistance (N m).
BULB_TRUTH = (*TRUTH, "bulb_angle", "bulb_phi", "bulb_home", "bulb_resistance")


class BulbSocketWorld(GraspTableWorld):
    """The grasp table with a bulb screwed part way into a socket instead of a free object."""

    trace_columns = (*EE_COLUMNS, *(f"q{i}" for i in range(12)), *(f"q_cmd{i}" for i in range(12)),
                     *(f"true_{n}" for n in BULB_TRUTH), *(f"tactile_{f}" for f in FINGERS))
    plot_panels = (
        Panel("bulb completion phi", (("true_bulb_phi", "phi"),)),
        Panel("thread resistance (N m)", (("true_bulb_resistance", "tau_f"),)),
        *GraspTableWorld.plot_panels[1:],
    )

    def __init__(self, params: GraspTableParams | None = None, bulb: BulbParams = BulbParams(),
                 model: HandModel | None = None) -> None:
        if not isinstance(bulb, BulbParams):
            raise BulbError(f"BulbSocketWorld's bulb must be BulbParams, got {type(bulb).__name__}")
        self.bulb = bulb
        base = params if params is not None else GraspTableParams(obj=bulb_object(bulb))
        if not isinstance(base, GraspTableParams):
            raise HandWorldError(f"BulbSocketWorld's params must be GraspTableParams, got {type(base).__name__}")
        if base.object_pose is not None:
            raise BulbError("GraspTableParams.object_pose is not used on the bulb socket: the bulb starts on "
                            "its thread; place the socket with BulbParams.socket_xy")
        obj = replace(bulb_object(bulb, base.object_name), fill_mass=0.0)
        if base.palm_pose is None:
            palm, q0 = pinch_start(bulb, base.table_z)
            base = replace(base, palm_pose=palm, q0=base.q0 if base.q0 is not None else tuple(q0.tolist()))
        super().__init__(replace(base, obj=obj, object_pose=start_pose(bulb, base.table_z)), model)
        # swap the free body the grasp table built for the bulb on its thread
        self._world.removeSkeleton(self.object._skel)
        self.object = BulbBody(self._world, obj, bulb, base.table_z, dt=self.dt)
        self._object_shapes = frozenset(id(s) for s in self.object.piece_shapes)
        solver = self._world.getConstraintSolver()
        filt = solver.getCollisionOption().collisionFilter
        filt.addBodyNodePairToBlackList(self._table_body, self.object.body)
        # PGS as the contact solver: Dantzig's boxed LCP lets a pinching fingertip hold shear past
        # the friction cone (module doc); PGS keeps it in (measured: 0.75 and 0.89 against mu 0.9)
        pgs = solver.getSecondaryBoxedLcpSolver()
        if pgs is not None:
            with _native_stderr_silenced():     # DART warns "same as the secondary ... Ignoring", then sets it
                solver.setBoxedLcpSolver(pgs)

    def _add_table(self, dart: Any) -> None:
        super()._add_table(dart)
        p, b = self.params, self.bulb
        table = self._world.getSkeleton("table").getBodyNode(0)
        socket = socket_pose(b, p.table_z) @ translation((0.0, 0.0, b.socket_height / 2.0))
        add_shape(table, dart.dynamics.CylinderShape(b.socket_diameter / 2.0, b.socket_height), "socket",
                  socket, p.table_friction, dart)
        self._table_body = table

    def _apply_external_wrench(self) -> None:
        # the grasp table's step calls this just before DART steps: the external wrench, then the socket's hold
        super()._apply_external_wrench()
        self.object.apply_thread(float(self._applied_wrench[5]))

    def step(self, command: Command) -> None:
        """The grasp table's step with the socket's forces on the bulb (``BulbBody.apply_thread``)."""
        super().step(command)
        self.object.after_step()

    def _truth_values(self) -> list[float]:
        o = self.object
        return [*super()._truth_values(), o.angle, o.phi, float(o.home()), o.resistance()]

    def truth(self) -> dict[str, float]:
        """The grasp table's truth and the bulb's angle (rad), phi, home (1/0) and resistance (N m)."""
        return dict(zip(BULB_TRUTH, self._truth_values()))

    def outcome(self) -> dict[str, Any]:
        """How far the bulb is in: phi, turns to go, seated or not; the fingertips on it."""
        o = self.object
        touching = int(self._tip_contact.sum())
        turns_left = (self.bulb.home_angle - o.angle) / (2.0 * math.pi)
        home = o.home()
        text = (f"{self.params.object_name}: {'home' if home else 'not home'}, phi {o.phi:.3f} "
                f"({turns_left:.2f} turns to go of {self.bulb.start_turns:g}); {touching} fingertip(s) on it")
        return {"object": self.params.object_name, "home": home, "phi": o.phi, "angle": o.angle,
                "turns_left": turns_left, "fingertips_touching": touching, "text": text}


# ----------------------------------------------------------------------------- the pinch start

#: A pinch pre-shape of index and thumb (the middle finger curled out of the way), found once by
#: least squares on the model's fingertip frames: the index and thumb tips 96 mm apart (the
#: globe's 60 mm, two 14 mm fingertips and 4 mm of air each side), pads facing each other.
PINCH_Q = np.array([0.171, 1.009, 0.481, 0.022, 0.0, 1.5, 1.5, 1.2, 1.209, 0.046, 0.358, -0.115])


def pinch_start(params: BulbParams = BulbParams(), table_z: float = 0.0,
                model: HandModel | None = None, q: np.ndarray = PINCH_Q) -> tuple[np.ndarray, np.ndarray]:
    """The palm pose (world) and joints ``q`` that put the index and thumb tips either side of
    the globe's centre at the start, level (the pinch line along world x), the palm above."""
    model = model or allegro_model()
    tips = model.fingertip_positions(q)
    index, thumb = tips[FINGERS.index("index")], tips[FINGERS.index("thumb")]
    a = (thumb - index) / np.linalg.norm(thumb - index)
    mid = 0.5 * (index + thumb)
    up = np.asarray(model.palm_box_centre) - mid          # toward the palm, palm frame
    up = up - (up @ a) * a
    up /= np.linalg.norm(up)
    src = np.column_stack([a, up, np.cross(a, up)])       # palm-frame axes ...
    dst = np.column_stack([(1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)])   # ... onto world x, z, -y
    rot = dst @ src.T
    centre = start_pose(params, table_z)[:3, 3] + (0.0, 0.0, params.globe_centre_z)
    pose = np.eye(4)
    pose[:3, :3] = rot
    pose[:3, 3] = centre - rot @ mid
    return pose, np.asarray(q, dtype=float).copy()


# ----------------------------------------------------------------------------- the slip test's truth

def friction_ratio(contact_force: Any, normal: Any) -> np.ndarray | float:
    """|f_t| / f_n of contact forces (..., 3) against their unit normals (..., 3) (the normal
    the force presses along, e.g. into the fingertip): f_n = f . n, f_t = f - f_n n. The seed's
    slip test is ratio > mu (Section V-C); ``inf`` where f_n <= 0 (pulling or no contact)."""
    f = np.asarray(contact_force, dtype=float)
    n = np.asarray(normal, dtype=float)
    if f.shape[-1:] != (3,) or n.shape[-1:] != (3,):
        raise ValueError(f"friction_ratio takes forces and normals of shape (..., 3), got {f.shape} and {n.shape}")
    n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    fn = np.sum(f * n, axis=-1)
    ft = np.linalg.norm(f - fn[..., None] * n, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(fn > 0.0, ft / np.where(fn > 0.0, fn, 1.0), np.inf)
    return float(ratio) if ratio.ndim == 0 else ratio


def contact_frames(world: GraspTableWorld) -> np.ndarray:
    """(3, 3, 3) each fingertip's contact frame in the world (columns x, y, z; NaN out of
    contact): z the normal into the fingertip at its contact location (the object's outward
    normal there), x the fingertip's axis (its frame's z, along the finger) made tangent, y = z x x."""
    tips = world.hand.fingertip_poses()
    local = world.fingertip_contact_points()                     # fingertip frame, NaN rows off contact
    out = np.full((len(FINGERS), 3, 3), np.nan)
    for f in range(len(FINGERS)):
        if not np.isfinite(local[f]).all():
            continue
        rot = tips[f, :3, :3]
        z = -rot @ (local[f] / np.linalg.norm(local[f]))
        x = rot[:, 2] - (rot[:, 2] @ z) * z
        if np.linalg.norm(x) < 1e-6:                              # touching on the very tip
            x = rot[:, 0] - (rot[:, 0] @ z) * z
        x /= np.linalg.norm(x)
        out[f] = np.column_stack([x, np.cross(z, x), z])
    return out


def fingertip_contact_forces(world: GraspTableWorld) -> np.ndarray:
    """(3, 3) the force on each fingertip in its contact frame (``contact_frames``): tangential
    x, y and normal z (pressing in positive), the SynTouch's [f_cx, f_cy, f_cz]; NaN off contact."""
    frames = contact_frames(world)
    _, force = world.fingertip_contacts()
    return np.einsum("fji,fj->fi", frames, force)                # R^T f per fingertip


@contextlib.contextmanager
def _native_stderr_silenced():
    """File descriptor 2 to /dev/null for the block: DART's C++ warnings bypass Python's
    ``sys.stderr`` (``setBoxedLcpSolver`` with the secondary solver warns that it ignores the
    request, yet sets it: ``getBoxedLcpSolver().getType()`` is then PGS)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
