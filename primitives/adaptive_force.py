"""Adaptive force control for opening/closing a drawer or tray (seed Chapter 1, App. A).

The plant, 1-D along the slide's pull/open axis (eq. 1.2):  m x'' = u - F_fr(x').
The adaptive controller (eq. 1.6) with the friction basis of eq. 1.5,

    u = m^ x''_d + Psi_s(x')^T theta^ - K e - K2 E~ e',    e = x - x_d,  e' = x' - x'_d,

with K = m^ omega^2 (App. A), E~ = E - E_d, E_d = 0, and the update laws (App. A)

    m^'     = -omega_m x''_d e'          (eq. 1.7a)
    theta^' = -Gamma Psi_s(x') e'        (eq. 1.7b)

integrated at the control rate (trapezoidal rule over the measured tick interval).

E in eq. 1.7 is 1/2 m e'^2 + 1/2 K e^2 + 1/2 m~^2/omega_m + 1/2 theta~^T Gamma^-1 theta~;
the controller cannot know m, m~ or theta~ (App. A says so), so it damps with the
*computable* part E~_c = 1/2 m^ e'^2 + 1/2 K e^2. With that substitution the true E obeys
E' = -K2 E~_c e'^2 (<= 0 while m^ >= 0) when K is constant, plus 1/2 K' e^2 when
K = m^ omega^2 varies (a term the seed's derivation leaves out).

Case I (Figure 1.2, App. A Fig. 1.1): the spring-damper is attached to the desired state
of an LQR policy that assumes no friction (``LqrPolicy``). Case II (App. A Fig. 1.2): it
is attached to the final position (x_d = goal, x'_d = x''_d = 0); note that then
x''_d = 0 and m^ does not adapt (eq. 1.7a). The PD-only baseline (App. A Fig. 1.5):
u = -K e - D e', K = m0 omega^2, D = 2 xi m0 omega, regulating to the goal.

The 1-D hot loop uses Python floats, not numpy: ~10x faster for 4-vectors.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Any, Protocol

import numpy as np

from knowexec.primitives.base import CARTESIAN_FORCE, ResolvedSegment
from knowexec.transforms import is_identity_rotation
from knowexec.world.interface import Command, Observation, Panel

CASES = ("I", "II", "pd")


# -- the friction basis ---------------------------------------------------------------
def sign(v: float) -> float:
    """sign(v) with sign(0) = 0."""
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


def friction_basis(v: float) -> tuple[float, float, float, float]:
    """Psi_s(x') = [sign x', x', x'|x'|, sqrt|x'| sign x'] (eq. 1.5)."""
    s = sign(v)
    a = abs(v)
    return (s, v, v * a, math.sqrt(a) * s)


# -- gains and options ----------------------------------------------------------------
def _four(value: float | Sequence[float], what: str) -> tuple[float, float, float, float]:
    if isinstance(value, (int, float)):
        return (float(value),) * 4
    out = tuple(float(v) for v in value)
    if len(out) != 4:
        raise ValueError(f"{what} needs 4 values (one per basis function), got {len(out)}")
    return out  # type: ignore[return-value]


@dataclass(frozen=True)
class AdaptiveGains:
    """Gains of eq. 1.6/1.7 (defaults: App. A's simulations).

    ``gamma`` is the diagonal of Gamma (a scalar means gamma*I). ``fixed_stiffness``
    holds K constant (for analysis); None gives K = m^ omega^2 as in App. A.
    ``mass_min``: None is the seed's law exactly (m^ unbounded); a number projects m^
    onto [mass_min, inf) -- with K = m^ omega^2 an m^ below 0 makes K < 0 and the loop
    unstable, which the seed's analysis does not exclude.
    ``velocity_deadband`` (m/s): 0 is the seed's law exactly; a positive value sets the
    friction basis to zero while |x'| is below it (the dead-zone modification of robust
    adaptive control, not in the seed). With a noisy velocity, sign(x') flips at rest,
    so the command dithers by +-theta^_0 and theta^ drifts (E[sign(n) n] > 0).
    ``adaptation_deadband`` (m/s): 0 is the seed's law exactly; a positive value suspends
    the update laws 1.7a/b while the slide is at rest *and* meant to be (|x'| and |x'_d|
    both below it), so sensor noise at rest cannot drive the estimates (the dead zone on
    adaptation of Peterson & Narendra 1982, not in the seed). The law is unchanged while
    the slide moves or is meant to (a stuck drawer with x'_d > 0 still adapts: that is how
    it breaks free). Set it above the sensed speed's noise at rest.
    """

    gamma: float | tuple[float, float, float, float] = 100.0
    omega_m: float = 300.0
    omega: float = 20.0
    k2: float = 5.0
    mass_estimate0: float = 1.0
    theta0: float | tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    fixed_stiffness: float | None = None
    mass_min: float | None = None
    velocity_deadband: float = 0.0
    adaptation_deadband: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "gamma", _four(self.gamma, "gamma"))
        if not self.velocity_deadband >= 0.0 or not self.adaptation_deadband >= 0.0:
            raise ValueError("velocity_deadband and adaptation_deadband must be >= 0")
        object.__setattr__(self, "theta0", _four(self.theta0, "theta0"))
        if min(self.gamma) < 0.0 or self.omega_m < 0.0 or self.k2 < 0.0:
            raise ValueError("gamma, omega_m and k2 must be >= 0")
        if not self.omega > 0.0:
            raise ValueError("omega must be > 0")


@dataclass(frozen=True)
class PdGains:
    """The PD-only baseline (App. A Fig. 1.5): K = m0 omega^2, D = 2 xi m0 omega."""

    omega: float = 20.0
    xi: float = 1.0
    mass0: float = 1.0


@dataclass(frozen=True)
class LqrOptions:
    """The Case-I policy: LQR of a frictionless double integrator of nominal mass.

    Cost  integral of q_position (x-goal)^2 + q_velocity x'^2 + r u^2. The defaults
    (with a 1 kg nominal mass) give a critically damped motion, natural frequency
    4 rad/s: 10 cm in ~1.5 s. ``nominal_mass`` None: the gains' initial mass estimate.
    """

    q_position: float = 256.0
    q_velocity: float = 32.0
    r: float = 1.0
    nominal_mass: float | None = None


def _coerce(cls: type, value: Any) -> Any:
    """A dataclass instance from an instance, a mapping of its fields, or None."""
    if value is None:
        return cls()
    if isinstance(value, cls):
        return value
    if isinstance(value, Mapping):
        known = {f.name for f in fields(cls)}
        unknown = set(value) - known
        if unknown:
            raise ValueError(f"unknown {cls.__name__} field(s) {sorted(unknown)}; "
                             f"known: {sorted(known)}")
        return cls(**value)
    raise TypeError(f"expected {cls.__name__} or a mapping, got {type(value).__name__}")


# -- desired-state generators ---------------------------------------------------------
class Reference(Protocol):
    """Produces the desired state (x_d, x'_d, x''_d) tick by tick."""

    def reset(self, x0: float, v0: float, goal: float) -> None: ...

    def advance(self, h: float) -> tuple[float, float, float]:
        """The desired state ``h`` seconds after the previous call (h = 0 first)."""
        ...


class Setpoint:
    """Case II: x_d = goal (the attractor), x'_d = x''_d = 0."""

    def __init__(self) -> None:
        self.goal = 0.0

    def reset(self, x0: float, v0: float, goal: float) -> None:
        self.goal = float(goal)

    def advance(self, h: float) -> tuple[float, float, float]:
        return (self.goal, 0.0, 0.0)


class LqrPolicy:
    """Case I: LQR policy of a frictionless double integrator ``m0 x'' = u``.

    The gains come from the continuous algebraic Riccati equation (solved once). Each
    tick the policy rolls out its own desired state from the segment's start toward the
    goal: the closed loop x''_d = -(k_p (x_d - goal) + k_v x'_d)/m0 is linear, so the
    rollout is exact (matrix exponential of the tick interval, cached).
    """

    def __init__(self, nominal_mass: float = 1.0, q_position: float = 256.0,
                 q_velocity: float = 32.0, r: float = 1.0) -> None:
        from scipy.linalg import expm, solve_continuous_are

        if not nominal_mass > 0.0 or not r > 0.0:
            raise ValueError("nominal_mass and r must be > 0")
        self.nominal_mass = float(nominal_mass)
        a = np.array([[0.0, 1.0], [0.0, 0.0]])
        b = np.array([[0.0], [1.0 / nominal_mass]])
        q = np.diag([float(q_position), float(q_velocity)])
        p = solve_continuous_are(a, b, q, np.array([[float(r)]]))
        k = (b.T @ p) / r
        self.k_position = float(k[0, 0])
        self.k_velocity = float(k[0, 1])
        self._a_closed = a - b @ k
        self._expm = expm
        self._phi_h = -1.0
        self._phi = (1.0, 0.0, 0.0, 1.0)
        self.goal = 0.0
        self._x = 0.0                 # x_d - goal
        self._v = 0.0

    def reset(self, x0: float, v0: float, goal: float) -> None:
        self.goal = float(goal)
        self._x = float(x0) - self.goal
        self._v = float(v0)

    def _transition(self, h: float) -> tuple[float, float, float, float]:
        if abs(h - self._phi_h) > 1e-12:
            phi = self._expm(self._a_closed * h)
            self._phi = (float(phi[0, 0]), float(phi[0, 1]), float(phi[1, 0]),
                         float(phi[1, 1]))
            self._phi_h = h
        return self._phi

    def acceleration(self, x_rel: float, v: float) -> float:
        """The policy's command over the nominal mass: x''_d."""
        return -(self.k_position * x_rel + self.k_velocity * v) / self.nominal_mass

    def advance(self, h: float) -> tuple[float, float, float]:
        if h > 0.0:
            p00, p01, p10, p11 = self._transition(h)
            self._x, self._v = p00 * self._x + p01 * self._v, p10 * self._x + p11 * self._v
        return (self._x + self.goal, self._v, self.acceleration(self._x, self._v))


class MultiSineReference:
    """x_d(tau) = x0 + sum_i A_i (1 - cos(w_i tau)): starts at rest at x0 with
    x''_d(0) != 0 (persistent excitation for identification)."""

    def __init__(self, amplitudes: Sequence[float], frequencies_hz: Sequence[float]) -> None:
        if len(amplitudes) != len(frequencies_hz) or not amplitudes:
            raise ValueError("need as many amplitudes as frequencies (at least one)")
        self._terms = [(float(a), 2.0 * math.pi * float(f))
                       for a, f in zip(amplitudes, frequencies_hz)]
        self._x0 = 0.0
        self._tau = 0.0

    def reset(self, x0: float, v0: float, goal: float) -> None:
        self._x0 = float(x0)
        self._tau = 0.0

    def advance(self, h: float) -> tuple[float, float, float]:
        self._tau += h
        x, v, a = self._x0, 0.0, 0.0
        for amp, w in self._terms:
            s, c = math.sin(w * self._tau), math.cos(w * self._tau)
            x += amp * (1.0 - c)
            v += amp * w * s
            a += amp * w * w * c
        return (x, v, a)


# -- controllers ----------------------------------------------------------------------
INTERNAL_KEYS = ("x", "x_d", "xd_dot", "xd_ddot", "e", "e_dot", "u", "feedforward",
                 "feedback", "energy_damping", "damping", "m_hat", "theta_0", "theta_1",
                 "theta_2", "theta_3", "K", "E_tilde")


_ZERO_BASIS = (0.0, 0.0, 0.0, 0.0)


class AdaptiveForceController:
    """Eq. 1.6 with the update laws 1.7a/1.7b; 1-D, pure floats."""

    def __init__(self, gains: AdaptiveGains, reference: Reference) -> None:
        self.gains = gains
        self.reference = reference
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x0: float, v0: float, goal: float) -> None:
        g = self.gains
        self.reference.reset(x0, v0, goal)
        self.m_hat = float(g.mass_estimate0)
        if g.mass_min is not None:
            self.m_hat = max(self.m_hat, float(g.mass_min))
        self.theta = list(g.theta0)
        self._rate_m = 0.0                        # m^' and theta^' of the previous tick
        self._rate_theta = [0.0, 0.0, 0.0, 0.0]
        self._started = False
        self.x = self.x_d = self.xd_dot = self.xd_ddot = 0.0
        self.e = self.e_dot = self.u = 0.0
        self.feedforward = self.feedback = self.energy_damping = 0.0
        self.K = self.stiffness()
        self.E_tilde = 0.0

    def stiffness(self) -> float:
        """K = m^ omega^2 (App. A), or the fixed stiffness."""
        g = self.gains
        if g.fixed_stiffness is not None:
            return float(g.fixed_stiffness)
        return self.m_hat * g.omega * g.omega

    def _adapt(self, h: float, xd_dot: float, xd_ddot: float, v: float, psi: tuple[float, ...],
               e_dot: float) -> None:
        """Integrate eq. 1.7a/1.7b over the tick interval h (trapezoidal rule)."""
        g = self.gains
        band = g.adaptation_deadband
        if band and abs(v) < band and abs(xd_dot) < band:                # at rest, meant to be
            rate_m, rate_theta = 0.0, [0.0, 0.0, 0.0, 0.0]
        else:
            rate_m = -g.omega_m * xd_ddot * e_dot                        # eq. 1.7a
            rate_theta = [-gi * p * e_dot for gi, p in zip(g.gamma, psi)]  # eq. 1.7b
        if self._started and h > 0.0:
            half = 0.5 * h
            self.m_hat += half * (self._rate_m + rate_m)
            if g.mass_min is not None and self.m_hat < g.mass_min:
                self.m_hat = g.mass_min                                  # projection
            th, old = self.theta, self._rate_theta
            for i in range(4):
                th[i] += half * (old[i] + rate_theta[i])
        self._rate_m = rate_m
        self._rate_theta = rate_theta
        self._started = True

    def update(self, h: float, x: float, v: float) -> float:
        """One tick, ``h`` seconds after the previous one: returns u (eq. 1.6)."""
        x_d, xd_dot, xd_ddot = self.reference.advance(h)
        e = x - x_d                                                   # eq. 1.3a
        e_dot = v - xd_dot                                            # eq. 1.3b
        psi = friction_basis(v) if abs(v) >= self.gains.velocity_deadband else _ZERO_BASIS  # eq. 1.5
        self._adapt(h, xd_dot, xd_ddot, v, psi, e_dot)
        th = self.theta
        k = self.stiffness()
        m_hat = self.m_hat
        e_tilde = 0.5 * m_hat * e_dot * e_dot + 0.5 * k * e * e       # computable E~, E_d = 0
        feedforward = (m_hat * xd_ddot + psi[0] * th[0] + psi[1] * th[1]
                       + psi[2] * th[2] + psi[3] * th[3])             # m^ x''_d + Psi^T theta^
        feedback = -k * e
        energy_damping = -self.gains.k2 * e_tilde * e_dot
        u = feedforward + feedback + energy_damping                   # eq. 1.6
        self.x, self.x_d, self.xd_dot, self.xd_ddot = x, x_d, xd_dot, xd_ddot
        self.e, self.e_dot, self.u, self.K, self.E_tilde = e, e_dot, u, k, e_tilde
        self.feedforward, self.feedback, self.energy_damping = (feedforward, feedback,
                                                                energy_damping)
        return u

    def internals(self) -> dict[str, float]:
        th = self.theta
        return {"x": self.x, "x_d": self.x_d, "xd_dot": self.xd_dot,
                "xd_ddot": self.xd_ddot, "e": self.e, "e_dot": self.e_dot, "u": self.u,
                "feedforward": self.feedforward, "feedback": self.feedback,
                "energy_damping": self.energy_damping, "damping": 0.0,
                "m_hat": self.m_hat, "theta_0": th[0], "theta_1": th[1],
                "theta_2": th[2], "theta_3": th[3], "K": self.K, "E_tilde": self.E_tilde}


class PdController:
    """The PD-only baseline (App. A Fig. 1.5): u = -K e - D e', regulating to the goal."""

    def __init__(self, gains: PdGains) -> None:
        self.gains = gains
        self.K = gains.mass0 * gains.omega ** 2
        self.D = 2.0 * gains.xi * gains.mass0 * gains.omega
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x0: float, v0: float, goal: float) -> None:
        self.goal = float(goal)
        self.x = self.e = self.e_dot = self.u = self.feedback = self.damping = 0.0

    def update(self, h: float, x: float, v: float) -> float:
        e = x - self.goal
        feedback, damping = -self.K * e, -self.D * v
        self.x, self.e, self.e_dot = x, e, v
        self.feedback, self.damping = feedback, damping
        self.u = feedback + damping
        return self.u

    def internals(self) -> dict[str, float]:
        m0 = self.gains.mass0
        return {"x": self.x, "x_d": self.goal, "xd_dot": 0.0, "xd_ddot": 0.0,
                "e": self.e, "e_dot": self.e_dot, "u": self.u, "feedforward": 0.0,
                "feedback": self.feedback, "energy_damping": 0.0, "damping": self.damping,
                "m_hat": m0, "theta_0": 0.0, "theta_1": 0.0, "theta_2": 0.0,
                "theta_3": 0.0, "K": self.K,
                "E_tilde": 0.5 * m0 * self.e_dot ** 2 + 0.5 * self.K * self.e ** 2}


def make_controller(case: str, gains: AdaptiveGains | None = None,
                    lqr: LqrOptions | None = None,
                    pd: PdGains | None = None) -> AdaptiveForceController | PdController:
    """The controller of a case: 'I' (LQR-tracking), 'II' (regulation), 'pd' (baseline)."""
    if case not in CASES:
        raise ValueError(f"unknown case {case!r}; known cases: {', '.join(CASES)}")
    if case == "pd":
        return PdController(pd or PdGains())
    gains = gains or AdaptiveGains()
    if case == "II":
        return AdaptiveForceController(gains, Setpoint())
    lqr = lqr or LqrOptions()
    m0 = gains.mass_estimate0 if lqr.nominal_mass is None else lqr.nominal_mass
    return AdaptiveForceController(gains, LqrPolicy(m0, lqr.q_position, lqr.q_velocity,
                                                    lqr.r))


# -- the primitives -------------------------------------------------------------------
def _unit3(value: Any, what: str) -> tuple[float, float, float]:
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be 3 finite numbers, got {value!r}")
    return (float(a[0]), float(a[1]), float(a[2]))


@dataclass(frozen=True)
class SlideForceParameters(AdaptiveGains):
    """The ``parameters:`` of ``open_drawer`` / ``close_drawer``: the case, the gains of
    eq. 1.6/1.7 (``AdaptiveGains``), and the Case-I policy or the PD baseline's gains."""

    case: str = "I"
    lqr: LqrOptions | None = None
    pd: PdGains | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.case not in CASES:
            raise ValueError(f"unknown case {self.case!r}; known cases: {', '.join(CASES)}")

    def gains(self) -> AdaptiveGains:
        return AdaptiveGains(**{f.name: getattr(self, f.name) for f in fields(AdaptiveGains)})


#: The plots of Figures 1.3-1.6: (panel, ((trace column, legend), ...)).
PANELS = (
    Panel("position (m)", (("x", "x"), ("x_d", "x_d (desired)"), ("true_q", "q (true)"))),
    Panel("force (N)", (("feedforward", "feed-forward m^x''_d + Psi^T theta^"), ("feedback", "feedback -K e"),
                        ("energy_damping", "energy damping -K2 E~ e'"), ("u", "u (command)"))),
    Panel("mass estimate m^ (kg)", (("m_hat", "m^"),)),
    Panel("friction estimates theta^", (("theta_0", "Coulomb sign(x')"), ("theta_1", "viscous x'"),
                                        ("theta_2", "drag x'|x'|"), ("theta_3", "sqrt |x'| sign(x')"))),
    Panel("energy E~_c (J)", (("E_tilde", "E~_c"),)),
)


class SlideForcePrimitive:
    """Adaptive force control along a slide's axis (base of open/close drawer).

    ``axis``/``origin``: the slide's pull/open direction and closed-handle position in
    the world; ``goal``: the attractor's translation along the slide's x axis (m).
    ``gains``/``lqr``/``pd`` accept the dataclasses or mappings of their fields.
    """

    name = "slide_force"
    default_goal = 0.0
    Parameters = SlideForceParameters
    output = CARTESIAN_FORCE
    object_kinds = ("drawer", "tray")
    signals = INTERNAL_KEYS
    plot_panels = PANELS

    def __init__(self, axis: Any, origin: Any = (0.0, 0.0, 0.0), goal: float | None = None,
                 case: str = "I", gains: AdaptiveGains | Mapping[str, Any] | None = None,
                 lqr: LqrOptions | Mapping[str, Any] | None = None,
                 pd: PdGains | Mapping[str, Any] | None = None) -> None:
        ax = _unit3(axis, "axis")
        norm = math.sqrt(ax[0] ** 2 + ax[1] ** 2 + ax[2] ** 2)
        if norm < 1e-9:
            raise ValueError("axis must not be zero")
        self.axis = (ax[0] / norm, ax[1] / norm, ax[2] / norm)
        self.origin = _unit3(origin, "origin")
        self.goal = float(self.default_goal if goal is None else goal)
        self.case = case
        self.controller = make_controller(case, _coerce(AdaptiveGains, gains),
                                          _coerce(LqrOptions, lqr), _coerce(PdGains, pd))
        self.status: str | None = None
        self._t = None

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "SlideForcePrimitive":
        """Along the slide's x axis to the attractor's x translation: the attractor's rotation
        must be the identity and its y, z translations 0 (the end effector is on the handle)."""
        if not is_identity_rotation(segment.attractor_local[:3, :3]):
            raise ValueError(f"{cls.name} moves along the slide only; its attractor's rotation must be the "
                             "identity (the end effector is attached rigidly to the handle)")
        offset = segment.attractor_local[:3, 3]
        if abs(offset[1]) > 1e-9 or abs(offset[2]) > 1e-9:
            raise ValueError(f"{cls.name} moves along the slide's x axis; the attractor's y and z "
                             f"translations must be 0, got {offset[1]:g}, {offset[2]:g}")
        p: SlideForceParameters = segment.parameters
        pose = segment.object_pose
        return cls(axis=pose[:3, 0], origin=pose[:3, 3], goal=float(offset[0]), case=p.case,
                   gains=p.gains(), lqr=p.lqr, pd=p.pd)

    @property
    def force_axis(self) -> tuple[float, float, float]:
        """The direction this primitive pushes along (an arm leaves it compliant)."""
        return self.axis

    def _project(self, obs: Observation) -> tuple[float, float]:
        px, py, pz = obs.position.tolist()
        vx, vy, vz = obs.velocity.tolist()
        ax, ay, az = self.axis
        ox, oy, oz = self.origin
        return (ax * (px - ox) + ay * (py - oy) + az * (pz - oz),
                ax * vx + ay * vy + az * vz)

    def initialise(self, obs: Observation) -> None:
        x, v = self._project(obs)
        self.controller.reset(x, v, self.goal)
        self.status = None
        self._t = obs.t

    def update(self, obs: Observation) -> Command:
        if self._t is None:
            raise RuntimeError(f"{self.name}: update() before initialise()")
        x, v = self._project(obs)
        h = obs.t - self._t
        self._t = obs.t
        u = self.controller.update(h if h > 0.0 else 0.0, x, v)
        ax, ay, az = self.axis
        return Command(force=np.array((u * ax, u * ay, u * az)))

    def internals(self) -> dict[str, float]:
        return self.controller.internals()

    def terminate(self, status: str) -> None:
        self.status = status


class OpenDrawer(SlideForcePrimitive):
    """Open a drawer or tray to ``goal`` (default 0.10 m, the seed's task)."""

    name = "open_drawer"
    default_goal = 0.10


class CloseDrawer(SlideForcePrimitive):
    """Close a drawer or tray to ``goal`` (default 0.0 m, the closed end stop)."""

    name = "close_drawer"
    default_goal = 0.0
