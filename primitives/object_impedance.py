"""Object-level impedance control of a three-fingertip grasp (Appendix C, Section III;
Appendix D, Section I; Appendix E, Section IV-A): the ``object_impedance`` primitive.

The controller never sees the object: it controls the **virtual frame** (VF) of the three
fingertips (index, middle, thumb = p1, p2, p3), all in the palm frame, where the hand
model's fingertip Jacobians are:

* the VF's origin is the fingertips' mean, ``p_o = (p1 + p2 + p3) / 3`` (Appendix C eq. 7);
  its orientation ``R_o = [v_x, v_y, v_z]`` with ``v_x`` along ``p3 - p1``, ``v_z`` along
  ``(p2 - p1) x v_x`` and ``v_y = v_z x v_x`` (Appendix E eq. 17; Appendix C's eq. 8 writes
  ``(p3 - p1) x r_x``, which is the zero vector: a misprint eq. 17 corrects);
* the **grasp impedance** (eq. 5): one spring per fingertip between it and the VF origin,
  ``f_g,i = K_i (|dp_i| - L_i) dp_i / |dp_i|``, ``dp_i = p_o - p_i``: with ``|dp_i| > L_i``
  the fingertip is pulled toward the centre, the squeeze; plus a damper on the spring's
  length rate, ``D_g d|dp_i|/dt`` along the same direction;
* the **object (manipulation) impedance** (eq. 4 with ``M_0 = M``): ``f_o = K_t (x_r - p_o)
  - D_t dp_o/dt`` and ``tau_o = K_r log(R_r R_o^T) - D_r omega_o``, the reference ``x_r, R_r``
  the VF when the segment starts (held in the palm frame: the object goes where the palm
  goes). The object's weight is what ``K_t`` carries: the grasp springs are internal forces
  (fingertips moving together leave every ``|dp_i|`` unchanged), so without ``K_t`` a held
  object sinks. The wrench is shared out as ``f_o / 3 + lambda x r_i`` (``r_i = p_i - p_o``,
  ``A lambda = tau_o``, ``A = sum(|r_i|^2 I - r_i r_i^T)``): the least-norm fingertip forces
  with that net force and torque about ``p_o``;
* the finger torques are the Jacobian transpose of the fingertip's force (eq. 6), ``tau_i =
  J_i^T (f_g,i + f_o,i) - d q_dot_i``, capped at ``max_torque``; the world adds gravity
  compensation (``Command.hand_torques`` without ``hand_q``: the joints' PD is off).

The rest lengths ``L_i`` are given (``rest_length``) or taken from the grasp when the segment
starts, ``L_i = rest_fraction * |dp_i|`` (Appendix C, Section V-B: ``L_i = 0.5 |dp_i|``).
The palm holds where it is or moves by ``palm_displacement`` (world frame), like
``hand_move``. Signals: ``K1..K3``, ``L1..L3``, the VF origin in the world ``vf_x, vf_y,
vf_z``, the fingertip distances ``dist1..dist3`` (``|dp_i|``, m) and the grasp springs'
forces ``spring1..spring3`` (N, ``K_i (|dp_i| - L_i)``).

Measured on the planned grasp of the cola can (tests/primitives/test_object_impedance.py): with
``L_i = 0.5 |dp_i|`` it holds at K = 50 and 100 N/m; from about 150 N/m the thumb's joints reach
``max_torque`` (the thumb opposes two fingers and its |dp| is about twice theirs, so its
spring pulls about twice as hard) and the can slips out.

**Eq. 10's workspace in the run** (Appendix C, Section IV-A): with ``stiffness_frame: object``
and a segment model of modeltype ``object_workspace`` (``learners.object_stiffness.Workspace``'s
folder, loaded by ``from_segment``: a missing or malformed file is refused at bind time, so at
``kb validate``, naming ``model``), the held object's pose in the palm frame
``workspace_reference_after`` s into the segment is the workspace's reference x_r; every tick
its displacement (object frame, m and deg: eq. 9's units) goes through ``Workspace.stiffener``:
K (the diagonal, N/m and N m/deg) raised by ``workspace_gain * s * k_g`` along the
log-likelihood's gradient (the way back in), s the ramp from 0 deep inside to 1 at the
2-sigma boundary; the translational and rotational blocks of that 6x6 K' are the gains of
eq. 4 (their cross terms dropped: each diagonal block of a PSD matrix is PSD). The instance
then also reports ``obj_dx..obj_dyaw`` (mm, deg) and ``workspace_s``. Measured on the glass
(tests/executive/test_impedance_demos.py: the workspace learned from one 3 s demonstration, one
push and one twist the demonstration never had): the log-likelihood's deficit below the
threshold summed over the samples is 71 % smaller with gain 1 than with 0 (163e3 against
560e3), the share of samples outside 72 % against 95 %. Outside is still most of the run: the
glass slips in the fingertips (mm, degrees about its stem) and the controller, which holds the
fingertips' frame, cannot undo a slip, so after a push the object sits outside the tight
demonstrated workspace and s stays near 1 (eq. 10 then acts as a doubled stiffness along one
direction). In ``benchmarks/robust_grasp.py`` (50 perturbations) it
survives 43/50 against 44/50 without it: no gain in survival.

A fingertip here is its sphere's centre (the model's fingertip), not the contact point the
seed reads from the BioTac: ``|dp_i|`` is then the contact's distance plus about the radius.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numba
import numpy as np

from knowexec.primitives.base import HAND_JOINTS, ResolvedSegment
from knowexec.transforms import cross3, matrix_to_rpy, rotation_error
from knowexec.world.interface import Command, Observation, Panel

N_TIPS = 3
STIFFNESS_FRAMES = ("vf", "object")
SIGNALS = (*(f"K{i}" for i in range(1, 4)), *(f"L{i}" for i in range(1, 4)), "vf_x", "vf_y", "vf_z",
           *(f"dist{i}" for i in range(1, 4)), *(f"spring{i}" for i in range(1, 4)))
PANELS = (Panel("fingertip distance |dp_i| and rest length L_i (m)",
                (*((f"dist{i}", f"|dp{i}|") for i in range(1, 4)), *((f"L{i}", f"L{i}") for i in range(1, 4)))),
          Panel("grasp spring force K_i (|dp_i| - L_i) (N)", tuple((f"spring{i}", f"F{i}") for i in range(1, 4))),
          Panel("grasp stiffness K_i (N/m)", tuple((f"K{i}", f"K{i}") for i in range(1, 4))),
          Panel("virtual frame origin (m, world)", (("vf_x", "x"), ("vf_y", "y"), ("vf_z", "z"))))


class ObjectImpedanceError(ValueError):
    """A world or grasp the controller cannot work with (names what is missing; ``field``: the
    spec's field at fault, when it is one)."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.field = field


#: The segment model eq. 10's workspace comes in (``learners.object_stiffness.Workspace``'s folder).
WORKSPACE_MODELTYPE = "object_workspace"
#: With ``stiffness_frame: object``: the held object's displacement about the workspace reference
#: (its frame; mm, deg as roll-pitch-yaw; NaN before the reference is taken) and eq. 10's ramp s.
OBJECT_SIGNALS = ("obj_dx", "obj_dy", "obj_dz", "obj_droll", "obj_dpitch", "obj_dyaw", "workspace_s")


# ----------------------------------------------------------------------------- the formulas

def virtual_frame(tips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) fingertip positions p1, p2, p3 (rows) -> the VF's origin (3,) and rotation (3, 3).

    Origin: Appendix C eq. 7; axes: Appendix E eq. 17 (the module doc). ObjectImpedanceError
    if the three points are (nearly) collinear: the frame is then undefined."""
    p = np.asarray(tips, dtype=float)
    if p.shape != (N_TIPS, 3):
        raise ObjectImpedanceError(f"virtual_frame needs 3 fingertip positions (3, 3), got shape {p.shape}")
    origin = p.mean(axis=0)                                     # eq. 7
    x = p[2] - p[0]
    nx = float(np.linalg.norm(x))
    if nx < 1e-9:
        raise ObjectImpedanceError("virtual_frame: fingertips 1 and 3 coincide; the frame's x axis is undefined")
    vx = x / nx                                                 # eq. 17
    z = cross3(p[1] - p[0], vx)
    nz = float(np.linalg.norm(z))
    if nz < 1e-9 * max(1.0, nx):
        raise ObjectImpedanceError("virtual_frame: the three fingertips are collinear; the frame's z axis is undefined")
    vz = z / nz
    vy = cross3(vz, vx)
    return origin, np.column_stack([vx, vy, vz])


def fingertip_distances(tips: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """(3,) |dp_i| = |p_o - p_i|: each fingertip's distance to the VF origin (the rest lengths' measure)."""
    return np.linalg.norm(np.asarray(origin)[None, :] - np.asarray(tips), axis=1)


def spring_forces(tips: np.ndarray, origin: np.ndarray, stiffness: np.ndarray, rest: np.ndarray,
                  length_rate: np.ndarray | None = None, damping: float = 0.0) -> np.ndarray:
    """(3, 3) the grasp springs' forces on the fingertips (eq. 5), plus a damper on the length rate:
    ``f_g,i = (K_i (|dp_i| - L_i) + D_g d|dp_i|/dt) dp_i / |dp_i|``, ``dp_i = p_o - p_i``."""
    dp = np.asarray(origin)[None, :] - np.asarray(tips)
    dist = np.linalg.norm(dp, axis=1)
    u = dp / np.maximum(dist, 1e-12)[:, None]
    mag = np.asarray(stiffness, dtype=float) * (dist - np.asarray(rest, dtype=float))   # eq. 5
    if length_rate is not None:
        mag = mag + damping * np.asarray(length_rate, dtype=float)
    return mag[:, None] * u


def length_rates(tips: np.ndarray, tip_velocities: np.ndarray) -> np.ndarray:
    """(3,) d|dp_i|/dt from the fingertips' velocities (the VF origin's is their mean)."""
    p, v = np.asarray(tips), np.asarray(tip_velocities)
    dp = p.mean(axis=0)[None, :] - p
    dv = v.mean(axis=0)[None, :] - v
    return np.einsum("ij,ij->i", dp, dv) / np.maximum(np.linalg.norm(dp, axis=1), 1e-12)


def _spread_matrix(r: np.ndarray) -> np.ndarray:
    """A = sum_i (|r_i|^2 I - r_i r_i^T): maps lambda to sum_i r_i x (lambda x r_i)."""
    return np.einsum("ij,ij->", r, r) * np.eye(3) - r.T @ r


def vf_angular_velocity(tips: np.ndarray, tip_velocities: np.ndarray) -> np.ndarray:
    """(3,) the VF's angular velocity: the rigid motion's least squares, A omega = sum r_i x r_i_dot."""
    p, v = np.asarray(tips), np.asarray(tip_velocities)
    r, dr = p - p.mean(axis=0), v - v.mean(axis=0)
    return np.linalg.solve(_spread_matrix(r), cross3(r, dr).sum(axis=0))


def distribute_wrench(tips: np.ndarray, force: np.ndarray, torque: np.ndarray) -> np.ndarray:
    """(3, 3) the least-norm fingertip forces whose sum is ``force`` and whose moment about the
    VF origin is ``torque``: ``f_o,i = force / 3 + lambda x r_i``, ``A lambda = torque``."""
    p = np.asarray(tips)
    r = p - p.mean(axis=0)
    lam = np.linalg.solve(_spread_matrix(r), np.asarray(torque, dtype=float))
    return np.asarray(force, dtype=float)[None, :] / N_TIPS + cross3(lam[None, :], r)


@numba.njit(cache=True)
def _chain_kinematics(q: np.ndarray, origins: np.ndarray, axes: np.ndarray, tip_offsets: np.ndarray,
                      tips: np.ndarray, jac: np.ndarray) -> None:
    """Fill ``tips`` (F, 3) and ``jac`` (F, 3, 4) from the chains' stacked joint origins
    (F, 4, 4, 4), joint axes (F, 4, 3) and tip offsets (F, 3): Rodrigues per joint."""
    for f in range(origins.shape[0]):
        rot = np.eye(3)
        pos = np.zeros(3)
        a = np.empty((4, 3))
        p = np.empty((4, 3))
        for j in range(4):
            o = origins[f, j]
            pos = pos + rot @ np.ascontiguousarray(o[:3, 3])
            rot = rot @ np.ascontiguousarray(o[:3, :3])
            x, y, z = axes[f, j, 0], axes[f, j, 1], axes[f, j, 2]
            a[j] = rot @ np.ascontiguousarray(axes[f, j])
            p[j] = pos
            c, s = np.cos(q[4 * f + j]), np.sin(q[4 * f + j])
            t = 1.0 - c
            r = np.array([[c + x * x * t, x * y * t - z * s, x * z * t + y * s],
                          [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
                          [z * x * t - y * s, z * y * t + x * s, c + z * z * t]])
            rot = rot @ r
        tip = pos + rot @ np.ascontiguousarray(tip_offsets[f])
        tips[f] = tip
        for j in range(4):
            d = tip - p[j]
            jac[f, 0, j] = a[j, 1] * d[2] - a[j, 2] * d[1]
            jac[f, 1, j] = a[j, 2] * d[0] - a[j, 0] * d[2]
            jac[f, 2, j] = a[j, 0] * d[1] - a[j, 1] * d[0]


def stacked_chains(model: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The hand model's chains as the compiled kinematics takes them: joint origins (F, 4, 4, 4),
    joint axes (F, 4, 3) and tip offsets (F, 3) (the primitive stacks them once a segment)."""
    chains = model.chains
    return (np.ascontiguousarray(np.stack([c.joint_origins for c in chains]), dtype=float),
            np.ascontiguousarray(np.stack([c.axes for c in chains]), dtype=float),
            np.ascontiguousarray(np.stack([c.tip for c in chains]), dtype=float))


def fingertips_and_jacobians(model: Any, q: np.ndarray,
                             chains: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                             ) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) fingertip centres and (3, 3, 4) their Jacobians (palm frame) at one configuration.

    The same chains as ``model.fingertip_positions`` / ``fingertip_jacobians`` (their joint
    origins, axes and tips: the model stays the one source of truth; a test checks they
    agree), compiled (numba) for one ``q``: ~15 us a call where the model's batch code takes
    ~0.6 ms for the Jacobians of a batch of one, and the controller runs every 1 ms tick.
    ``chains``: ``stacked_chains(model)``, if already made. Column j: a_j x (p_tip - p_j)."""
    origins, axes, tip_offsets = stacked_chains(model) if chains is None else chains
    tips = np.empty((origins.shape[0], 3))
    jac = np.empty((origins.shape[0], 3, 4))
    _chain_kinematics(np.ascontiguousarray(q, dtype=float), origins, axes, tip_offsets, tips, jac)
    return tips, jac


def finger_torques(jacobians: np.ndarray, forces: np.ndarray) -> np.ndarray:
    """(12,) joint torques tau_i = J_i^T f_i (eq. 6), finger-major, from the (3, 3, 4) fingertip
    Jacobians and the (3, 3) fingertip forces, both in the palm frame."""
    return np.einsum("fkj,fk->fj", np.asarray(jacobians), np.asarray(forces)).reshape(-1)


# ----------------------------------------------------------------------------- the primitive

def _finite(name: str, v: float, lower: float = 0.0, strict: bool = False) -> None:
    if not math.isfinite(v) or v < lower or (strict and v == lower):
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} {lower}, got {v!r}")


@dataclass(frozen=True)
class ObjectImpedanceParameters:
    """The ``parameters:`` of ``object_impedance`` (module doc; SI)."""

    grasp_stiffness: tuple[float, float, float] = (80.0, 80.0, 80.0)   # N/m, K_i of eq. 5
    rest_length: tuple[float, float, float] | None = None                 # m, L_i; None: from the grasp
    rest_fraction: float = 0.5               # L_i = this * |dp_i| at the segment's start (rest_length None)
    grasp_damping: float = 2.0               # N s/m, on each spring's length rate
    object_stiffness: float | tuple[float, float, float] = 400.0   # N/m, K_t of eq. 4: holds the VF origin
                                             # (and the weight); 3 numbers: diagonal in the object (VF) frame
    object_damping: float = 4.0              # N s/m, D_t
    object_rotational_stiffness: float | tuple[float, float, float] = 0.3   # N m/rad, K_r: holds the VF's
                                             # orientation; 3 numbers: diagonal in the object (VF) frame
    object_rotational_damping: float = 0.003  # N m s/rad, D_r
    finger_damping: float = 0.01             # N m s/rad, joint damping of the fingers
    max_torque: float = 0.7                  # N m per joint (the Allegro's)
    palm_displacement: tuple[float, float, float] = (0.0, 0.0, 0.0)    # m, world; zero: hold
    stiffness_frame: str = "vf"              # where 3-number stiffnesses are diagonal: "vf" (the virtual
                                             # frame at the start) or "object" (the object's own axes then,
                                             # as perception gave them: what eq. 9 learns from tracking)
    workspace_gain: float = 1.0              # eq. 10 (a segment model of modeltype object_workspace): the
                                             # stiffness along the way back is x(1 + gain) at the 2-sigma boundary
    workspace_reference_after: float = 2.5   # s into the segment: the held object's pose then (palm frame) is
                                             # the workspace's reference x_r (the lift done, the grasp settled)

    def __post_init__(self) -> None:
        if len(self.grasp_stiffness) != N_TIPS:
            raise ValueError(f"grasp_stiffness needs 3 numbers (N/m, index, middle, thumb), got {list(self.grasp_stiffness)}")
        for i, k in enumerate(self.grasp_stiffness):
            _finite(f"grasp_stiffness[{i}]", k)
        if self.rest_length is not None:
            if len(self.rest_length) != N_TIPS:
                raise ValueError(f"rest_length needs 3 numbers (m), got {list(self.rest_length)}")
            for i, v in enumerate(self.rest_length):
                _finite(f"rest_length[{i}]", v)
        _finite("rest_fraction", self.rest_fraction)
        for n in ("object_stiffness", "object_rotational_stiffness"):
            v = getattr(self, n)
            values = (v,) if isinstance(v, (int, float)) else tuple(v)
            if len(values) not in (1, 3):
                raise ValueError(f"{n} needs one number or 3 (the diagonal in the object frame), got {list(values)}")
            for i, k in enumerate(values):
                _finite(n if len(values) == 1 else f"{n}[{i}]", k)
        for n in ("grasp_damping", "object_damping", "object_rotational_damping", "finger_damping"):
            _finite(n, getattr(self, n))
        _finite("max_torque", self.max_torque, strict=True)
        _finite("workspace_gain", self.workspace_gain)
        _finite("workspace_reference_after", self.workspace_reference_after)
        if self.stiffness_frame not in STIFFNESS_FRAMES:
            raise ValueError(f"stiffness_frame must be one of {', '.join(STIFFNESS_FRAMES)}, got {self.stiffness_frame!r}")
        if len(self.palm_displacement) != 3 or not all(math.isfinite(v) for v in self.palm_displacement):
            raise ValueError(f"palm_displacement needs 3 finite numbers (m), got {list(self.palm_displacement)}")


def axis_gains(k: float | tuple[float, float, float], frame: np.ndarray) -> np.ndarray:
    """A stiffness as a 3x3 matrix in the palm frame: k I for one number, ``frame diag(k)
    frame^T`` for three (diagonal in the object frame ``frame``: Appendix C, Section V-B)."""
    if isinstance(k, (int, float)):
        return float(k) * np.eye(3)
    return frame @ np.diag(np.asarray(k, dtype=float)) @ frame.T


@dataclass(frozen=True)
class ImpedanceState:
    """One tick of the controller, palm frame: what ``object_impedance_torques`` computed."""

    origin: np.ndarray          # (3,) VF origin
    rotation: np.ndarray        # (3, 3) VF axes
    distances: np.ndarray       # (3,) |dp_i|
    spring: np.ndarray          # (3, 3) grasp spring + damper forces (eq. 5)
    manipulation: np.ndarray    # (3, 3) the object impedance's share per fingertip (eq. 4)
    torques: np.ndarray         # (12,) eq. 6, capped


def object_impedance_torques(model: Any, q: np.ndarray, dq: np.ndarray, params: ObjectImpedanceParameters,
                             stiffness: np.ndarray, rest: np.ndarray, reference: tuple[np.ndarray, np.ndarray],
                             chains: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                             gain_frame: np.ndarray | None = None,
                             gains: tuple[np.ndarray, np.ndarray] | None = None) -> ImpedanceState:
    """The finger torques of one tick (module doc), palm frame: ``stiffness`` the K_i, ``rest``
    the L_i, ``reference`` the VF pose (origin, rotation) the object impedance holds; the
    other gains from ``params``; ``gain_frame``: the axes 3-number object stiffnesses are
    diagonal in (palm frame; None: the reference VF's); ``gains``: the (3, 3) K_t and K_r
    themselves in the palm frame (eq. 10's stiffened ones), instead of the parameters'."""
    p = params
    tips, jac = fingertips_and_jacobians(model, q, chains)      # (3, 3), (3, 3, 4)
    tip_v = np.einsum("fkj,fj->fk", jac, np.asarray(dq).reshape(N_TIPS, 4))
    origin, rot = virtual_frame(tips)
    spring = spring_forces(tips, origin, stiffness, rest,
                           length_rates(tips, tip_v), p.grasp_damping)
    x_r, r_r = reference
    frame = r_r if gain_frame is None else gain_frame
    k_t, k_r = ((axis_gains(p.object_stiffness, frame), axis_gains(p.object_rotational_stiffness, frame))
                if gains is None else gains)
    f_o = k_t @ (x_r - origin) - p.object_damping * tip_v.mean(axis=0)                                # eq. 4
    t_o = (k_r @ rotation_error(r_r, rot)
           - p.object_rotational_damping * vf_angular_velocity(tips, tip_v))
    manip = distribute_wrench(tips, f_o, t_o)
    tau = finger_torques(jac, spring + manip) - p.finger_damping * np.asarray(dq)                    # eq. 6
    tau = np.clip(tau, -p.max_torque, p.max_torque)
    return ImpedanceState(origin, rot, fingertip_distances(tips, origin), spring, manip, tau)


def workspace_of(segment: ResolvedSegment) -> Any:
    """The segment's eq. 10 workspace (``learners.object_stiffness.Workspace``) from its model of
    modeltype ``object_workspace`` (the folder of its files), or None without one;
    ObjectImpedanceError naming the ``model`` field if it cannot be read."""
    from knowexec.learners.object_stiffness import StiffnessError, Workspace

    models = [m for m in segment.models if getattr(m, "modeltype", None) == WORKSPACE_MODELTYPE]
    if not models:
        return None
    form = (f"model: [{{modeltype: {WORKSPACE_MODELTYPE}, modelfile: [{{name: DIR/gmm.txt, ...}}, "
            "{name: DIR/workspace.json, ...}]}]; `knowexec learn robust_grasp_glass` writes DIR")
    if len(models) != 1 or not models[0].modelfile:
        raise ObjectImpedanceError(f"segment {segment.id:g}: object_impedance takes one model of modeltype "
                                   f"{WORKSPACE_MODELTYPE} ({form}); got {len(models)}", field="model")
    folder = Path(models[0].modelfile[0].path).parent
    try:
        return Workspace.load(folder)
    except (StiffnessError, OSError, KeyError, TypeError, ValueError) as exc:
        raise ObjectImpedanceError(f"segment {segment.id:g}: model {WORKSPACE_MODELTYPE} ({folder}): {exc}; {form}",
                                   field="model") from None


class ObjectImpedance:
    """Hold a three-fingertip grasp with the object-level impedance controller (module doc)."""

    name = "object_impedance"
    Parameters = ObjectImpedanceParameters
    output = HAND_JOINTS
    object_kinds = None
    signals = SIGNALS
    plot_panels = PANELS

    def __init__(self, params: ObjectImpedanceParameters = ObjectImpedanceParameters(), workspace: Any = None) -> None:
        if workspace is not None and params.stiffness_frame != "object":
            raise ObjectImpedanceError(f"{self.name}: a workspace model (eq. 10) needs stiffness_frame: object "
                                       f"(it is learned in the object's frame), got {params.stiffness_frame!r}",
                                       field="parameters.stiffness_frame")
        self.params = params
        self.workspace = workspace
        self.stiffness = np.asarray(params.grasp_stiffness, dtype=float)
        self.state: ImpedanceState | None = None
        if params.stiffness_frame == "object":          # the instance reports the held object too
            self.signals = SIGNALS + OBJECT_SIGNALS

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "ObjectImpedance":
        return cls(segment.parameters, workspace_of(segment))

    def set_stiffness(self, stiffness: Any) -> None:
        """Change the grasp stiffness K (N/m per fingertip) from the next tick on (adaptation)."""
        k = np.asarray(stiffness, dtype=float).reshape(-1)
        if k.shape != (N_TIPS,) or not np.all(np.isfinite(k)) or np.any(k < 0.0):
            raise ObjectImpedanceError(f"{self.name}: stiffness needs 3 finite numbers >= 0 (N/m), got {k.tolist()}")
        self.stiffness = k

    def set_rest_length(self, rest: Any) -> None:
        """Change the rest lengths L (m per fingertip) from the next tick on (adaptation)."""
        r = np.asarray(rest, dtype=float).reshape(-1)
        if r.shape != (N_TIPS,) or not np.all(np.isfinite(r)) or np.any(r < 0.0):
            raise ObjectImpedanceError(f"{self.name}: rest length needs 3 finite numbers >= 0 (m), got {r.tolist()}")
        self.rest = r

    def initialise(self, obs: Observation) -> None:
        hand = obs.hand
        if hand is None or hand.model is None or hand.palm_pose is None:
            raise ObjectImpedanceError(f"{self.name}: the world has no hand reporting its kinematic model and palm pose")
        q = np.asarray(hand.q, dtype=float)
        if q.shape != (4 * N_TIPS,):
            raise ObjectImpedanceError(f"{self.name}: needs a three-finger hand of 12 joints, got {q.shape[0]}")
        self._chains = stacked_chains(hand.model)
        tips, _ = fingertips_and_jacobians(hand.model, q, self._chains)
        origin, rot = virtual_frame(tips)
        self.reference = (origin, rot)
        self.start_distances = fingertip_distances(tips, origin)
        p = self.params
        self.rest = (np.asarray(p.rest_length, dtype=float) if p.rest_length is not None
                     else p.rest_fraction * self.start_distances)
        self.stiffness = np.asarray(p.grasp_stiffness, dtype=float)
        start = np.asarray(hand.palm_pose, dtype=float).copy()
        self._gain_frame = None
        self._t0, self._held_ref, self._disp, self._ramp = obs.t, None, np.full(6, np.nan), 0.0
        self._k6 = None
        if p.stiffness_frame == "object":
            if len(obs.objects) != 1:
                raise ObjectImpedanceError(f"{self.name}: stiffness_frame object needs the one object the hand holds "
                                           f"in the observation, got {len(obs.objects)}")
            (held,) = obs.objects.values()
            self._gain_frame = start[:3, :3].T @ np.asarray(held.pose, dtype=float)[:3, :3]   # object axes, palm frame
            self._held = next(iter(obs.objects))
            if self.workspace is not None:                # eq. 10's K in its units (N/m, N m/deg), object frame
                k_t, k_r = (np.broadcast_to(np.asarray(v, dtype=float), (3,))
                            for v in (p.object_stiffness, p.object_rotational_stiffness))
                self._k6 = np.diag(np.concatenate([k_t, k_r * (math.pi / 180.0)]))
                self._stiffen = self.workspace.stiffener(self._k6, p.workspace_gain)
        self._palm_target = start.copy()
        self._palm_target[:3, 3] += np.asarray(p.palm_displacement, dtype=float)
        self._palm = start
        self.state = None
        self._internals = self._signals()

    def update(self, obs: Observation) -> Command:
        hand = obs.hand
        gains = None
        if self.params.stiffness_frame == "object":
            self._track(obs)
            if self._k6 is not None and self._held_ref is not None:
                gains = self._stiffened()
        self.state = object_impedance_torques(hand.model, hand.q, hand.dq, self.params, self.stiffness,
                                              self.rest, self.reference, self._chains, self._gain_frame, gains)
        self._palm = np.asarray(hand.palm_pose, dtype=float)
        self._internals = self._signals()
        return Command(hand_torques=self.state.torques, hand_pose=self._palm_target)

    def _track(self, obs: Observation) -> None:
        """The held object's displacement about the workspace reference: its pose in the palm
        frame ``workspace_reference_after`` s into the segment (the object goes where the palm goes)."""
        held = obs.objects.get(self._held)
        if held is None:
            return
        palm = np.asarray(obs.hand.palm_pose, dtype=float)
        in_palm = np.linalg.inv(palm) @ np.asarray(held.pose, dtype=float)
        if self._held_ref is None:
            if obs.t - self._t0 < self.params.workspace_reference_after - 1e-9:
                return
            self._held_ref = in_palm
        ref = self._held_ref
        rel = ref[:3, :3].T @ in_palm[:3, :3]
        self._disp = np.concatenate([ref[:3, :3].T @ (in_palm[:3, 3] - ref[:3, 3]),
                                     np.degrees(matrix_to_rpy(rel))])          # eq. 9 / 10's units: m, deg

    def _stiffened(self) -> tuple[np.ndarray, np.ndarray]:
        """Eq. 10: K raised along the log-likelihood's gradient as the object nears the 2-sigma
        boundary (``Workspace.stiffening``), the translational and rotational blocks of it
        (their cross terms dropped: each block of a PSD K stays PSD) back in the palm frame."""
        k6, self._ramp = self._stiffen(self._disp)
        f = self._gain_frame
        return f @ k6[:3, :3] @ f.T, f @ (k6[3:, 3:] * (180.0 / math.pi)) @ f.T

    def _signals(self) -> dict[str, float]:
        s = self.state
        origin, dist = (self.reference[0], self.start_distances) if s is None else (s.origin, s.distances)
        spring = self.stiffness * (dist - self.rest)
        world = self._palm[:3, :3] @ origin + self._palm[:3, 3]
        values = (*self.stiffness, *self.rest, *world, *dist, *spring)
        if self.params.stiffness_frame == "object":
            d = getattr(self, "_disp", np.full(6, np.nan))
            values = (*values, *(1e3 * d[:3]), *d[3:], getattr(self, "_ramp", 0.0))
        return dict(zip(self.signals, (float(v) for v in values)))

    def internals(self) -> dict[str, float]:
        return self._internals

    def progress_text(self) -> str:
        """The live line: each grasp spring's force (eq. 5) and, in the object's frame, how far
        the held object is from its workspace reference (eq. 10's s)."""
        i = self._internals                                  # this tick's signals: nothing computed again
        line = "grasp springs (" + ", ".join(f"{i[f'spring{n}']:.2f}" for n in range(1, 4)) + ") N"
        d = getattr(self, "_disp", None)
        if self.params.stiffness_frame == "object" and d is not None and np.isfinite(d).all():
            line += (f"  held object {1e3 * np.linalg.norm(d[:3]):5.1f} mm, {np.linalg.norm(d[3:]):5.1f} deg "
                     f"from its reference, workspace s {i['workspace_s']:.2f}")
        return line

    def terminate(self, status: str) -> None:
        self.status = status

