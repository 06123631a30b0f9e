"""``cds_motion``: the dynamical-system primitive of the seed's Chapter 2 (Table 2.1 segments).

A segment's models drive it (its ``model:`` list, ``learners``' files): a **CDS** for the
motion (master: position -> velocity, slave: orientation -> its rate, a coupling between
them; ``learners.cds``), a **GMR** for the stiffness (``Position Error [x, y, z] ->
Stiffness [x, y, z]``) and GMRs for the force (``Position Error [x] -> Force [z]``), the
force model chosen by the task's phase. Executed through a Cartesian impedance law, as the
seed says ("by learning a stiffness modulation profile for each phase, we can use a single
Cartesian impedance controller to execute the task"). The segment's stop is its spec's
(by default the attractor within its threshold; a reach that ends in contact adds a force
condition): the executive evaluates it, the primitive only moves.

**Frames.** ``R_obj`` is the segment's object frame, ``p_a``/``R_a`` the attractor in the
world (``ResolvedSegment.attractor``).

* The models' position error: ``e = R_F^T (p - p_a)``, velocities likewise rotated, with
  ``R_F = R_obj`` (the object frame's orientation, origin at the attractor). Files of the
  LASA layout (the PR2 pancake files) were learned in the attractor's frame, as the LASA
  ``CDSExecution`` runs them (target frame = object frame x attractor): for them
  ``R_F = R_a``. ``parameters.model_frame`` overrides the choice.
* Orientation: the error rotation ``R_a^T R_tool``, as a rotation vector (``rotvec`` and
  ``norm`` layouts) or as (unit axis, angle) (``lasa``), the PR2 files' representation.
* Stiffness GMR: input the position error in the object frame (the named axes), output
  the translational stiffness per object axis (N/m). Force GMR: the feed-forward force
  (N) along the named object axis ("Force [z]" of the dough: the table normal, pressing
  down is negative). Axes with a force model are the **force axes**.

**Each tick.** The CDS is queried every ``query period`` (a model file's ``dt``, else
``parameters.query_period``) at the *desired* state ``(x_d, o)``, and the desired pose is
integrated every tick with the velocities held between queries:

    v_d = R_F f_m(R_F^T (x_d - p_a)),  o_d = g(Psi(e_d)),  o' = f_s(o - o_d) [+ o_d']
    x_d += v_d dt,  o += o' dt,  R_d = R_a R(o)

(``learners.cds``: the convergence corrections, so x_d reaches p_a and R_d reaches R_a
whatever the fit; speeds capped at ``max_speed``, ``max_angular_speed``). The force on the
tool is the impedance law along the object axes,

    F = R_obj (K (R_obj^T (x_d - p)) + D (R_obj^T (v_d - p')) + f_ff)
    D_i = max(2 zeta sqrt(K_i Lambda_ii), damping_floor)

with K from the stiffness GMR (fallback ``parameters.stiffness``), ``Lambda`` the arm's
task-space inertia along the object axes (``nominal_mass`` without an arm) and f_ff the
force GMR's feed-forward on the force axes. Off the force axes the desired position is
kept within ``max_lead`` of the tool (a perturbed tool replans from near where it is); on
force axes it is not (pressing into a surface is the point).

**Output.** ``cartesian_force`` (the whole translational force) with ``Command.orientation``
= R_d: the task's safety envelope (``executive.envelope.Guard``) saturates that force, so
its force limit bounds everything the primitive asks of the tool. On the arm the
``WrenchThroughImpedance`` adapter feeds the force forward (no stiffness of its own) and
holds R_d with ``rotational_stiffness``. The envelope's speed limit saturates commanded
velocities, which this primitive does not command: its speed is bounded by its own
``max_speed``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from knowexec.knowledge.errors import SpecError
from knowexec.knowledge.gmm import read_lasa_gmm
from knowexec.learners.cds import CDSModel, Convergence, CoupledDS, cds_layout, orientation_rotation, orientation_state
from knowexec.learners.gmr import GMR
from knowexec.primitives.base import CARTESIAN_FORCE, ResolvedSegment
from knowexec.world.interface import Command, Observation, Panel

_AXES = "xyz"


def _three(value: tuple[float, float, float], what: str, *, positive: bool = False) -> None:
    if len(value) != 3 or any(not math.isfinite(v) or v < 0.0 or (positive and v == 0.0) for v in value):
        raise ValueError(f"{what} needs 3 finite numbers {'> 0' if positive else '>= 0'}, got {list(value)}")


@dataclass(frozen=True)
class CDSMotionParameters:
    """The ``parameters:`` of ``cds_motion`` (module doc for the law they enter).

    * ``stiffness`` (N/m, per object axis): used where no stiffness model gives one;
      ``max_stiffness`` (N/m) caps what a stiffness model gives (a GMR can overshoot).
    * ``damping_ratio`` zeta and ``damping_floor`` (N s/m, the least damping of an axis, so
      a force axis of near-zero stiffness is still damped); ``nominal_mass`` (kg): the
      inertia of the damping law when the robot reports no arm.
    * ``rotational_stiffness`` (N m/rad) and ``rotational_damping`` (N m s/rad): how the arm
      holds the desired orientation (the damping explicit: 2 zeta sqrt(k I) for a wrist of
      I ~ 2e-3 kg m^2; one derived from the task-space inertia destabilised a tilted tool).
    * ``max_speed`` (m/s), ``max_angular_speed`` (rad/s, of the slave state's rate): caps of
      the CDS (the PR2 flipping model alone would ask for ~4 m/s).
    * ``converge_radius`` (m), ``attractor_gain`` (1/s), ``min_rate`` (1/s): the convergence
      corrections of ``learners.cds`` (blend toward -k e inside the radius; |e| decays at
      least as exp(-rate t)).
    * ``max_lead`` (m): how far the desired position may run ahead of the tool off the
      force axes.
    * ``approach_speed`` (m/s) and ``approach_radius`` (m): the desired speed is capped at
      ``approach_speed * max(1, d / approach_radius)`` (``d``: the lesser distance of the tool
      and of the desired point to the attractor; 0: no cap), so a segment that ends in
      contact slows down along a slope (``approach_speed / approach_radius``, 1/s) and touches
      at the speed it was demonstrated to (a pin arriving at 0.7 m/s instead of 0.15 m/s meets
      the dough with ~5x the impact force);
    * ``floor_height`` (m, ``None``: no floor) and ``floor_stiffness`` (N/m): while the object
      frame's z is a force axis, the least height of the tool above the object frame's origin
      (a pin's centre above the table). Below it a one-sided spring-damper,
      ``F_z >= k_floor (h_floor - h) - D_floor h'``, overrides a downward push, and just above it
      a fast descent is braked (``CDSMotion._hold_floor``): a pin rolled off the far end of the
      dough is caught above the table instead of driven into it by the feed-forward force
      (the learner sets it from the lowest demonstrated height);
    * ``force_gain`` k_f (dimensionless): explicit force feedback on the force axes while the
      tool touches (sensed force beyond ``FORCE_CONTACT``), ``F_i += k_f (f_ff,i - f_i)``: the
      feed-forward alone lags the model by ~25 % while the pin climbs and rolls (0: off, the
      seed's impedance law with feed-forward only);
    * ``clearance`` (``[[r, h], ...]``, r increasing, m): the least height ``h`` of the desired
      point above the attractor (object z) at horizontal distance ``r`` from it, linearly
      interpolated (no floor beyond the last ``r``): the learned field may cut the corner of a
      demonstrated approach ("above the start, then down") and touch an obstacle the person
      went over; with a clearance it stays as high as the person ever was that far away (the
      learner sets it for a segment that ends in contact, from its demonstrations);
    * ``query_period`` (s): how often the models are queried when their files give no ``dt``.
    * ``model_frame``: ``auto`` (the attractor's frame for LASA-layout CDS files, the
      object's otherwise), ``object`` or ``attractor``: the frame of the CDS's e.
    """

    stiffness: tuple[float, float, float] = (1500.0, 1500.0, 1500.0)
    max_stiffness: float = 5000.0
    damping_ratio: float = 0.8
    damping_floor: float = 10.0
    nominal_mass: float = 2.0
    rotational_stiffness: float = 100.0
    rotational_damping: float = 0.6
    max_speed: float = 0.5
    max_angular_speed: float = 2.0
    converge_radius: float = 0.01
    attractor_gain: float = 2.0
    min_rate: float = 0.2
    max_lead: float = 0.05
    query_period: float = 0.004
    approach_speed: float = 0.0
    approach_radius: float = 0.0
    floor_height: float | None = None
    floor_stiffness: float = 5000.0
    clearance: tuple[tuple[float, float], ...] = ()
    force_gain: float = 0.0
    model_frame: Literal["auto", "object", "attractor"] = "auto"

    def __post_init__(self) -> None:
        _three(self.stiffness, "stiffness")
        for name in ("max_stiffness", "damping_floor", "damping_ratio", "approach_speed", "approach_radius",
                     "force_gain"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {getattr(self, name)!r}")
        if self.floor_height is not None and not math.isfinite(self.floor_height):
            raise ValueError(f"floor_height must be a finite number (m) or absent, got {self.floor_height!r}")
        r = [c[0] for c in self.clearance]
        if any(not (math.isfinite(a) and math.isfinite(b)) for a, b in self.clearance) or \
                any(b <= a for a, b in zip(r, r[1:])) or (r and r[0] < 0.0):
            raise ValueError("clearance needs [r, h] pairs of finite numbers with r >= 0 increasing, got "
                             f"{[list(c) for c in self.clearance]}")
        for name in ("nominal_mass", "floor_stiffness", "rotational_stiffness", "rotational_damping", "max_speed", "max_angular_speed", "converge_radius",
                     "attractor_gain", "min_rate", "max_lead", "query_period"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"{name} must be a finite number > 0, got {getattr(self, name)!r}")

    def convergence(self) -> Convergence:
        return Convergence(self.converge_radius, self.attractor_gain, self.min_rate)


# ----------------------------------------------------------------------------- the models

@dataclass(frozen=True)
class AxisModel:
    """A GMR model of the segment: its file, the object axes it reads (inputs) and gives
    (outputs), what it gives (``stiffness`` | ``force``), its phase and query period."""

    path: Path
    gmr: GMR
    inputs: tuple[int, ...]
    outputs: tuple[int, ...]
    kind: str
    phase: int | None
    dt: float | None


def _axis(name: str, path: Path, where: str) -> int:
    """The object axis a dimension names: x, y, z (also the seed's \\hat{x})."""
    cleaned = re.sub(r"\\|hat|[{}^_ ]", "", str(name)).lower()
    if cleaned not in ("x", "y", "z"):
        raise ValueError(f"{path}: the {where} dimension {name!r} is not an axis; use x, y or z")
    return _AXES.index(cleaned)


def _read(path: Path) -> Any:
    try:
        return read_lasa_gmm(path)
    except SpecError as exc:
        raise ValueError(f"{exc}; fix the model file or fit it again") from None


def _gmr_model(model: Any, index: int) -> list[AxisModel]:
    out = []
    for f in model.modelfile:
        path = Path(f.path)
        kind = f.output.type.strip().lower()
        if kind not in ("stiffness", "force"):
            raise ValueError(f"{path}: cds_motion runs GMR models whose output type is Stiffness or Force, "
                             f"not {f.output.type!r} (model {index}); change the model's output type")
        if f.input.type.strip().lower() not in ("position error", "position"):
            raise ValueError(f"{path}: a {f.output.type} GMR of cds_motion takes the Position Error as input, "
                             f"not {f.input.type!r} (model {index}); change the model's input type")
        inputs = tuple(_axis(d, path, "input") for d in f.input.dim)
        outputs = tuple(_axis(d, path, "output") for d in f.output.dim)
        gmm = _read(path)
        if gmm.dim != len(inputs) + len(outputs):
            raise ValueError(f"{path}: a GMR of input {list(f.input.dim)} and output {list(f.output.dim)} needs a "
                             f"{len(inputs) + len(outputs)}-dimensional mixture (inputs first), the file has D = "
                             f"{gmm.dim}; fix the spec's dims or fit the model again")
        try:
            gmr = GMR(gmm, range(len(inputs)), range(len(inputs), gmm.dim))
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None
        out.append(AxisModel(path, gmr, inputs, outputs, kind, getattr(model, "phase", None), f.dt))
    return out


def _cds_model(model: Any, index: int) -> tuple[CDSModel, float | None, tuple[Path, ...]]:
    files: dict[str, Any] = {}
    for f in model.modelfile:
        kind = (f.gmmtype or "").strip().lower()
        if kind not in ("master", "slave", "coupling"):
            raise ValueError(f"{f.path}: a CDS model file needs gmmtype Master, Slave or Coupling, got "
                             f"{f.gmmtype!r} (model {index}); set its gmmtype")
        if kind in files:
            raise ValueError(f"{f.path}: model {index} has two {f.gmmtype} files ({files[kind].path} too); "
                             "give one master, one slave and one coupling")
        files[kind] = f
    missing = [k for k in ("master", "slave", "coupling") if k not in files]
    if missing:
        raise ValueError(f"CDS model {index} has no {', '.join(missing)} file; a CDS needs master, slave and "
                         "coupling files")
    paths = tuple(Path(files[k].path) for k in ("master", "slave", "coupling"))
    mixtures = [_read(p) for p in paths]
    try:
        cds_layout(*(g.dim for g in mixtures))
    except ValueError as exc:
        raise ValueError(f"{paths[0].parent}: {exc}; fit the CDS again (learners.cds.fit_cds)") from None
    dts = [files[k].dt for k in ("master", "slave", "coupling") if files[k].dt is not None]
    return CDSModel(*mixtures), (min(dts) if dts else None), paths


def select_phase(models: list[AxisModel], phase: int | None) -> list[AxisModel]:
    """The models of ``phase``: those whose phase equals it, else those without a phase; with
    no phase known (None) those without a phase, else the lowest phase's. One per axis."""
    if not models:
        return []
    chosen = [m for m in models if phase is not None and m.phase == phase] or \
        [m for m in models if m.phase is None]
    if not chosen:
        first = min(m.phase for m in models)
        chosen = [m for m in models if m.phase == first] if phase is None else []
    seen: dict[int, Path] = {}
    for m in chosen:
        for axis in m.outputs:
            if axis in seen:
                raise ValueError(f"{m.path}: two {m.kind} models give axis {_AXES[axis]} in phase {phase} "
                                 f"({seen[axis]} too); give each axis one model per phase")
            seen[axis] = m.path
    return chosen


# ----------------------------------------------------------------------------- the primitive

#: The arm's task-space inertia (for the damping) is computed every this many queries.
INERTIA_EVERY = 25
FLOOR_BAND = 0.01        # m above floor_height where a fast descent is braked
FLOOR_SPEED = 0.05       # m/s: the descent the brake lets through
FORCE_CONTACT = 2.0      # N sensed along a force axis: touching (the force feedback acts)

SIGNALS = ("ds_speed", "stiffness_x", "stiffness_y", "stiffness_z", "force_ff_x", "force_ff_y", "force_ff_z",
           "position_error", "angle_error")
PANELS = (
    Panel("desired speed (m/s)", (("ds_speed", "|v_d| (CDS)"),)),
    Panel("stiffness (N/m, object axes)", (("stiffness_x", "K_x"), ("stiffness_y", "K_y"), ("stiffness_z", "K_z"))),
    Panel("feed-forward force (N, object axes)", (("force_ff_x", "f_x"), ("force_ff_y", "f_y"),
                                                  ("force_ff_z", "f_z"))),
    Panel("error to the attractor", (("position_error", "|p - p_a| (m)"), ("angle_error", "angle (rad)"))),
)


class CDSMotion:
    """Move to the segment's attractor with its CDS, stiffness and force models (module doc)."""

    name = "cds_motion"
    Parameters = CDSMotionParameters
    output = CARTESIAN_FORCE
    object_kinds = None
    signals = SIGNALS
    plot_panels = PANELS
    commands_orientation = True          # the arm's adapter holds Command.orientation

    def __init__(self, attractor: np.ndarray, object_pose: np.ndarray, cds: CDSModel | None,
                 axis_models: list[AxisModel], params: CDSMotionParameters = CDSMotionParameters(),
                 phase: int | None = None, period: float | None = None) -> None:
        self.params = params
        self._p_a = np.array(attractor[:3, 3], dtype=float)
        self._r_a = np.array(attractor[:3, :3], dtype=float)
        self._r_obj = np.array(object_pose[:3, :3], dtype=float)
        self._o_obj = np.array(object_pose[:3, 3], dtype=float)
        self.ds = CoupledDS(cds, params.convergence()) if cds is not None else None
        layout = self.ds.layout if self.ds is not None else "rotvec"
        self.layout = layout
        frame = params.model_frame if params.model_frame != "auto" else ("attractor" if layout == "lasa" else "object")
        self._r_f = self._r_a if frame == "attractor" else self._r_obj
        self.model_frame = frame
        self.phase = phase
        self.stiffness_models = select_phase([m for m in axis_models if m.kind == "stiffness"], phase)
        self.force_models = select_phase([m for m in axis_models if m.kind == "force"], phase)
        self.force_axes = tuple(sorted({a for m in self.force_models for a in m.outputs}))
        self._free = np.array([0.0 if a in self.force_axes else 1.0 for a in range(3)])
        self._floor = params.floor_height if 2 in self.force_axes else None
        self._force_gain = params.force_gain if self.force_axes else 0.0
        self._clear_r = np.array([c[0] for c in params.clearance])
        self._clear_h = np.array([c[1] for c in params.clearance])
        self._world_axes = bool(np.array_equal(self._r_obj, np.eye(3)))   # skip the rotations
        self.period = float(period if period is not None else params.query_period)
        self._t: float | None = None

    @classmethod
    def from_segment(cls, segment: ResolvedSegment) -> "CDSMotion":
        """Every model file read and checked now (a bad one fails at ``kb validate``)."""
        cds, cds_dt, axis_models = None, None, []
        for i, model in enumerate(segment.models):
            kind = model.modeltype.strip().upper()
            if kind == "CDS":
                if cds is not None:
                    raise ValueError(f"segment {segment.id:g} has two CDS models (model {i} too); cds_motion "
                                     "runs one")
                cds, cds_dt, _ = _cds_model(model, i)
            elif kind == "GMR":
                axis_models += _gmr_model(model, i)
            else:
                raise ValueError(f"cds_motion runs CDS and GMR models; model {i} is {model.modeltype!r}: set the "
                                 "segment's 'primitive:' to one that runs it")
        dts = [d for d in [cds_dt, *(m.dt for m in axis_models)] if d is not None]
        params: CDSMotionParameters = segment.parameters
        return cls(segment.attractor, segment.object_pose, cds, axis_models, params,
                   phase=getattr(segment, "phase", None), period=min(dts) if dts else None)

    @property
    def rotational_stiffness(self) -> float:
        return self.params.rotational_stiffness

    @property
    def rotational_damping(self) -> float:
        return self.params.rotational_damping

    # -- life cycle -------------------------------------------------------------------
    def initialise(self, obs: Observation) -> None:
        self._t = obs.t
        self._next = obs.t
        self._x_d = np.array(obs.position, dtype=float)
        r_tool = obs.orientation if obs.orientation is not None else self._r_a
        self._o = orientation_state(self._r_a.T @ r_tool, self.layout)
        self._o_d_prev: np.ndarray | None = None
        self._t_query = obs.t
        self._v_d = np.zeros(3)
        self._o_rate = np.zeros_like(self._o)
        self._k = np.array(self.params.stiffness)
        self._d = np.full(3, self.params.damping_floor)
        self._f = np.zeros(3)
        self._r_d = self._r_a @ orientation_rotation(self._o, self.layout)
        self.status: str | None = None
        self._internals = dict.fromkeys(SIGNALS, 0.0)
        self._queries = 0
        self._query(obs)

    def _query(self, obs: Observation) -> None:
        """Query the models at the desired state (CDS) and the tool's position (GMRs)."""
        p = self.params
        e_obj = self._r_obj.T @ (obs.position - self._p_a)
        if self.ds is not None:
            e_f = self._r_f.T @ (self._x_d - self._p_a)
            v = self.ds.master_velocity(e_f)
            o_d = self.ds.desired_orientation(e_f, self._o)
            held = obs.t - self._t_query
            rate = None if (self._o_d_prev is None or held <= 0.0) else (o_d - self._o_d_prev) / held
            self._o_d_prev, self._t_query = o_d, obs.t
            w = self.ds.slave_velocity(self._o, o_d, rate)
        else:                                  # no CDS: the linear field -k e toward the attractor
            e_f = self._r_f.T @ (self._x_d - self._p_a)
            v, w = -p.attractor_gain * e_f, -p.attractor_gain * self._o
        speed = float(np.linalg.norm(v))
        cap = p.max_speed
        if p.approach_speed > 0.0:                     # the demonstrated contact speed, and a slope to it
            near = min(float(np.linalg.norm(e_f)), float(np.linalg.norm(e_obj)))
            cap = min(cap, p.approach_speed * max(1.0, near / p.approach_radius))
        if speed > cap:
            v = v * (cap / speed)
        turn = float(np.linalg.norm(w))
        if turn > p.max_angular_speed:
            w = w * (p.max_angular_speed / turn)
        self._v_d, self._o_rate = self._r_f @ v, w
        if self._clear_r.size:
            self._v_d = self._slide_on_clearance(self._v_d)
        k = np.array(p.stiffness)
        for m in self.stiffness_models:
            k[list(m.outputs)] = m.gmr.predict_one(e_obj[list(m.inputs)])
        self._k = np.clip(k, 0.0, p.max_stiffness)
        f = np.zeros(3)
        for m in self.force_models:
            f[list(m.outputs)] = m.gmr.predict_one(e_obj[list(m.inputs)])
        self._f = f
        if self._queries % INERTIA_EVERY == 0:            # the arm's inertia changes slowly
            self._lam = self._inertia(obs)
        self._queries += 1
        self._d = np.maximum(2.0 * p.damping_ratio * np.sqrt(self._k * self._lam), p.damping_floor)
        r_tool = obs.orientation if obs.orientation is not None else self._r_d
        angle = float(np.linalg.norm(orientation_state(self._r_a.T @ r_tool, "rotvec")))
        vals = (min(speed, p.max_speed), *self._k.tolist(), *f.tolist(), float(np.linalg.norm(e_obj)), angle)
        self._internals = dict(zip(SIGNALS, vals))

    def _inertia(self, obs: Observation) -> np.ndarray:
        """Lambda_ii along the object axes: the arm's translational task-space inertia
        (J_v M^-1 J_v^T)^-1 (Khatib 1987; the tool's rotation free), or the nominal mass
        without an arm."""
        arm = obs.arm
        if arm is None:
            return np.full(3, self.params.nominal_mass)
        jac = arm.jacobian[:3]
        lam = np.linalg.inv(jac @ np.linalg.solve(arm.mass_matrix, jac.T) + 1e-6 * np.eye(3))
        return np.abs(np.einsum("ji,jk,ki->i", self._r_obj, lam, self._r_obj))

    def update(self, obs: Observation) -> Command:
        if self._t is None:
            raise RuntimeError(f"{self.name}: update() before initialise()")
        h = obs.t - self._t
        self._t = obs.t
        if obs.t >= self._next - 1e-12:
            self._query(obs)
            self._next = obs.t + self.period
        if h > 0.0:
            self._x_d += self._v_d * h
            if self._clear_r.size:
                self._keep_clearance()
            if self._o_rate.any():
                self._o = self._o + self._o_rate * h
                self._r_d = self._r_a @ orientation_rotation(self._o, self.layout)
        r = self._r_obj
        lead = self._x_d - obs.position
        dv = self._v_d - obs.velocity
        if not self._world_axes:
            lead, dv = r.T @ lead, r.T @ dv
        free = lead * self._free
        run = math.sqrt(float(free @ free))
        if run > self.params.max_lead:             # replan from near the tool off the force axes
            lead -= free * (1.0 - self.params.max_lead / run)
            self._x_d = obs.position + (lead if self._world_axes else r @ lead)
        force = self._k * lead + self._d * dv + self._f
        if self._force_gain:
            sensed = obs.force if self._world_axes else r.T @ obs.force
            for a in self.force_axes:
                if abs(sensed[a]) > FORCE_CONTACT:
                    force[a] += self._force_gain * (self._f[a] - sensed[a])
        if self._floor is not None:
            self._hold_floor(obs, force)
        if not self._world_axes:
            force = r @ force
        return Command(force=force, orientation=self._r_d)

    def _keep_clearance(self) -> None:
        """The desired point no lower above the attractor than ``clearance`` at its horizontal
        distance (object axes)."""
        e = self._r_obj.T @ (self._x_d - self._p_a)
        r = math.hypot(e[0], e[1])
        if r > self._clear_r[-1]:
            return
        least = float(np.interp(r, self._clear_r, self._clear_h))
        if e[2] < least:
            e[2] = least
            self._x_d = self._p_a + self._r_obj @ e

    def _slide_on_clearance(self, v_d: np.ndarray) -> np.ndarray:
        """On the clearance surface, a desired velocity that points below it is turned, at the
        same speed, down the surface toward the attractor (the field slides along the
        demonstrated envelope instead of stalling against it)."""
        e = self._r_obj.T @ (self._x_d - self._p_a)
        r = math.hypot(e[0], e[1])
        if r > self._clear_r[-1] or r < 1e-6:
            return v_d
        least = float(np.interp(r, self._clear_r, self._clear_h))
        if e[2] > least + 1e-4:
            return v_d
        k = int(np.clip(np.searchsorted(self._clear_r, r) - 1, 0, max(self._clear_r.size - 2, 0)))
        slope = (float((self._clear_h[k + 1] - self._clear_h[k]) / (self._clear_r[k + 1] - self._clear_r[k]))
                 if self._clear_r.size > 1 else 0.0)
        v = self._r_obj.T @ v_d
        inward = -(e[0] * v[0] + e[1] * v[1]) / r                 # -dr/dt
        if v[2] >= -slope * inward:                                 # it stays above the surface
            return v_d
        tangent = np.array([-e[0] / r, -e[1] / r, -slope]) / math.sqrt(1.0 + slope * slope)
        return self._r_obj @ (tangent * float(np.linalg.norm(v)))

    def _hold_floor(self, obs: Observation, force: np.ndarray) -> None:
        """The floor on the object's z (``floor_height``): within ``FLOOR_BAND`` above it a
        descent faster than ``FLOOR_SPEED`` is braked, ``F_z += D_floor (-h' - v_floor)``; below it
        ``F_z >= k_floor (h_floor - h) - D_floor h'`` may push up, never down; ``D_floor`` is
        critical for ``k_floor`` on the axis' inertia. Rolling on the dough (h' ~ 0) is untouched."""
        z = self._r_obj[:, 2]
        h = float(z @ (obs.position - self._o_obj))
        if h >= self._floor + FLOOR_BAND:
            return
        k = self.params.floor_stiffness
        d = 2.0 * math.sqrt(k * float(self._lam[2]))
        rate = float(z @ obs.velocity)
        if -rate > FLOOR_SPEED:
            force[2] += d * (-rate - FLOOR_SPEED)
        if h < self._floor:
            force[2] = max(force[2], k * (self._floor - h) - d * rate)

    def internals(self) -> dict[str, float]:
        return self._internals

    def terminate(self, status: str) -> None:
        self.status = status
