"""Named scenes and the robots in them: one way to build each world.

A ``Scene`` declares, once: its name, the robots it can hold (the first is the default)
and how each builds the world, the object kinds it takes, and the mapping from an object
description (a knowledge-base object spec, read by attribute: ``object``, ``kind``,
``pose``, ``mass``, ``load``, ``friction``, ``travel``, ``extra``) to the world's own
parameters. ``run``, ``demo record`` and the benchmarks all build worlds through it:

* ``scene.world(objects, robot=..., seed=..., initial_state=..., **options)`` from object
  descriptions (what the executive does), or
* ``build_scene(name, params, robot=..., **options)`` from world parameters
  (``SlideParams``, ``PlacedDough``; what tests and scripts do).

A ``Robot`` declares the command interface it takes (``cartesian_force`` for the seed's
Appendix A point end effector, ``joint_torques`` for the LWR): a primitive commanding
something else reaches it through an adapter (``knowexec.primitives.adapters``).
Mistakes raise ``SceneError`` (a ValueError) naming the object and field.
"""
from __future__ import annotations

import inspect
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from .arm_slide import ArmSlideWorld
from .bulb import BulbError, BulbParams, BulbSocketWorld, bulb_object
from .dough import DoughParams
from .dough_table import DoughTableParams, DoughTableWorld
from .hand import GraspTableParams, GraspTableWorld, HandWorldError, Pour, bottle_cylinder
from .objects import OBJECTS, GraspObject, MeshError, MeshWarning, UnknownObjectError, load_mesh_object
from .objects import grasp_object as shipped_object
from .perturbation import PerturbationError, PerturbationParams, PerturbationSchedule
from .kitchen import OVEN_POSE, KitchenParams, KitchenWorld
from .slide import SlideParams, SlideWorld


class SceneError(ValueError):
    """A scene cannot be built as asked (names the scene, object or field). ``obj``: the object
    whose spec is at fault (None: the task's), ``field``: the field at fault in that spec."""

    def __init__(self, message: str, *, obj: str | None = None, field: str | None = None) -> None:
        super().__init__(message)
        self.obj, self.field = obj, field


@dataclass(frozen=True)
class Robot:
    """A robot a scene can hold: the command interface it takes, and what it is."""

    name: str
    accepts: str                    # "cartesian_force" | "joint_torques" | ...
    doc: str


ROBOTS: Mapping[str, Robot] = {r.name: r for r in (
    Robot("point", "cartesian_force",
          "the seed's Appendix A simulation: an end effector of ee_mass (1 kg) rigidly on the handle, "
          "taking Cartesian force commands"),
    Robot("lwr", "joint_torques",
          "the 7-joint KUKA LWR 4 model (published DH lengths, limits, 16 kg, wrist F/T sensor), "
          "torque controlled"),
    Robot("allegro", "hand_joints",
          "the Allegro hand, index/middle/thumb, free-floating, joint position/torque control "
          "(Command.hand_q / hand_torques, the palm driven to Command.hand_pose)"),
)}


@dataclass(frozen=True)
class PlacedDough:
    """A dough on the table: its material and where it lies (robot base frame)."""

    params: Any                     # world.dough.DoughParams
    xy: tuple[float, float] = (0.55, 0.0)
    table_z: float = 0.0


@dataclass(frozen=True)
class Scene:
    """A named scene: its robots (name -> builder of the world), object kinds and mappings."""

    name: str
    doc: str
    object_kinds: tuple[str, ...]
    robots: Mapping[str, Any]                         # robot -> make(params, **options) -> world
    params_of: Callable[[Any], Any]                   # object description -> world parameters
    examples: Callable[[], dict[str, Any]]
    check: Callable[[Mapping[str, Any]], None] = lambda params: None
    state_options: Callable[[Mapping[str, Mapping[str, float]], Mapping[str, Any]], dict[str, Any]] = \
        lambda state, params: _no_state(state)

    @property
    def default_robot(self) -> str:
        return next(iter(self.robots))

    def build(self, params: Mapping[str, Any] | None = None, robot: str | None = None, **options: Any) -> Any:
        """The world holding ``params`` (world parameters; default the examples), run by ``robot``."""
        robot = robot or self.default_robot
        if robot not in self.robots:
            raise SceneError(f"scene {self.name} has no robot {robot!r}; its robots: {', '.join(self.robots)}",
                             field="robot")
        params = self.examples() if params is None else params
        self.check(params)
        make = self.robots[robot]
        _check_options(make, options)
        return make(params, **options)

    def world(self, objects: Mapping[str, Any], robot: str | None = None, *, seed: int = 0,
              initial_state: Mapping[str, Mapping[str, float]] | None = None, **options: Any) -> Any:
        """The world of this scene from object descriptions (knowledge-base object specs)."""
        wrong = [f"{n} is a {o.kind}" for n, o in objects.items() if o.kind not in self.object_kinds]
        if wrong:
            raise SceneError(f"world {self.name} holds objects of kind {', '.join(self.object_kinds)}; "
                             + "; ".join(wrong), field="name")
        params = {n: self.params_of(o) for n, o in objects.items()}
        options.update(self.state_options(initial_state or {}, params))
        return self.build(params, robot, seed=seed, **options)


def _no_state(state: Mapping[str, Any]) -> dict[str, Any]:
    if state:
        raise SceneError(f"this scene takes no initial_state (got {dict(state)})", field="initial_state")
    return {}


def _check_options(make: Any, options: Mapping[str, Any]) -> None:
    """Options a world builder takes: its ``options`` attribute, else its keyword parameters."""
    allowed = getattr(make, "options", None)
    if allowed is None:
        allowed = set(inspect.signature(make).parameters) - {"params"}
    unknown = set(options) - set(allowed)
    if unknown:
        raise SceneError(f"unknown scene option(s) {sorted(unknown)}; known: {sorted(allowed)}")


def _where(obj: Any) -> str:
    source = getattr(obj, "source", None)
    return f"object {obj.object}" + (f" ({source})" if source else "")


# ----------------------------------------------------------------------------- the slide scenes

def slide_params(obj: Any) -> SlideParams:
    """A drawer/tray object description as the world's ``SlideParams``."""
    missing = [f for f in ("mass", "friction", "travel") if getattr(obj, f) is None]
    if missing:
        raise SceneError(f"{_where(obj)}: a {obj.kind} needs {', '.join(missing)}; add them to its spec",
                         obj=obj.object, field="")
    kwargs: dict[str, Any] = {}
    contact = obj.extra.get("closing_contact")   # shape checked by the spec loader
    if contact is not None:
        kwargs["closing_contact"] = float(contact["force"])
        if "zone" in contact:
            kwargs["closing_contact_zone"] = float(contact["zone"])
    f = obj.friction
    try:
        return SlideParams(name=obj.object, kind=obj.kind, pose=obj.pose, mass=obj.mass, load=obj.load,
                           static_friction=f.static, coulomb_friction=f.coulomb, viscous=f.viscous,
                           stribeck_velocity=f.stribeck_velocity, travel=obj.travel,
                           friction_model=f.model, bristle_stiffness=f.bristle_stiffness,
                           bristle_damping=f.bristle_damping,
                           breakaway_displacement=f.breakaway_displacement,
                           mu_static=f.mu_static, mu_coulomb=f.mu_coulomb, **kwargs)
    except ValueError as exc:
        raise SceneError(f"{_where(obj)}: {exc}", obj=obj.object, field="") from None


def _slide_check(kind: str) -> Callable[[Mapping[str, Any]], None]:
    def check(params: Mapping[str, Any]) -> None:
        if len(params) != 1:
            raise SceneError(f"a {kind} scene holds exactly one object, got {len(params)}: {sorted(params)}",
                             field="name")
        (key, p), = params.items()
        if not isinstance(p, SlideParams):
            raise SceneError(f"object {key!r}: expected SlideParams, got {type(p).__name__}")
        if p.kind != kind:
            raise SceneError(f"object {key!r} is a {p.kind!r}; this scene needs a {kind!r}")
        if p.name != key:
            raise SceneError(f"object key {key!r} differs from its name {p.name!r}")
    return check


def _slide_state(state: Mapping[str, Mapping[str, float]], params: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name, values in state.items():
        if name not in params or set(values) - {"position"}:
            raise SceneError(f"initial_state may give the 'position' (m) of the task's drawers and trays "
                             f"({', '.join(params)}); got {name}: {dict(values)}", field="initial_state")
        out["initial_position"] = float(values["position"])
    return out


def _one(params: Mapping[str, Any]) -> Any:
    return next(iter(params.values()))


class _Maker:
    """Builds a world class from the scene's one object; ``options`` are its keyword arguments."""

    def __init__(self, world_cls: type, to_args: Callable[[Any], dict[str, Any]] | None = None,
                 option_names: frozenset[str] | None = None) -> None:
        self.world_cls, self.to_args = world_cls, to_args
        self.options = option_names if option_names is not None else \
            frozenset(inspect.signature(world_cls).parameters) - {"params"}

    def __call__(self, params: Mapping[str, Any], **options: Any) -> Any:
        if self.to_args is None:
            return self.world_cls(_one(params), **options)
        return self.world_cls(**self.to_args(_one(params)), **options)


def _pose(x: float, y: float, z: float) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, 3] = (x, y, z)
    return pose


def example_drawer(load: float = 0.0) -> SlideParams:
    """A kitchen drawer (SPEC-FORMAT.md's example object): 2 kg, F_s 8 N, F_c 5 N."""
    return SlideParams(name="drawer", kind="drawer", pose=_pose(0.6, 0.0, 0.4), mass=2.0,
                       load=load, static_friction=8.0, coulomb_friction=5.0, viscous=2.0,
                       stribeck_velocity=0.01, travel=0.30)


def example_tray(load: float = 0.0) -> SlideParams:
    """A printer's paper tray: light, abrupt breakaway, harder to push home at the end."""
    return SlideParams(name="tray", kind="tray", pose=_pose(0.55, 0.0, 0.25), mass=0.5,
                       load=load, static_friction=6.0, coulomb_friction=2.5, viscous=1.0,
                       stribeck_velocity=0.005, travel=0.25, closing_contact=6.0,
                       closing_contact_zone=0.015)


# ----------------------------------------------------------------------------- the dough table

def dough_placement(obj: Any) -> PlacedDough:
    """A dough object description as the world's dough (its defaults where the spec is silent)."""
    known = {f.name for f in fields(DoughParams)}
    given = {k: v for k, v in obj.extra.items() if k in known}
    try:
        params = DoughParams(**given)
    except ValueError as exc:
        raise SceneError(f"{_where(obj)}: {exc}", obj=obj.object, field="") from None
    pose = np.asarray(obj.pose, dtype=float)
    return PlacedDough(params, (float(pose[0, 3]), float(pose[1, 3])), float(pose[2, 3]))


def _dough_check(params: Mapping[str, Any]) -> None:
    if len(params) != 1:
        raise SceneError(f"the dough table holds exactly one dough, got {len(params)}: {sorted(params)}",
                         field="name")
    (key, p), = params.items()
    if not isinstance(p, (PlacedDough, DoughParams)):
        raise SceneError(f"object {key!r}: expected PlacedDough or DoughParams, got {type(p).__name__}")


def _dough_params(placed: Any, **options: Any) -> Any:
    """DoughTableParams of a placed dough (a bare DoughParams lies at the default place)."""
    placed = placed if isinstance(placed, PlacedDough) else PlacedDough(placed)
    return DoughTableParams(dough=placed.params, dough_xy=placed.xy, table_z=placed.table_z, **options)


class _DoughTableMaker(_Maker):
    def __init__(self) -> None:
        super().__init__(DoughTableWorld, option_names=frozenset(
            f.name for f in fields(DoughTableParams)) - {"dough", "dough_xy", "table_z"})

    def __call__(self, params: Mapping[str, Any], **options: Any) -> Any:
        return DoughTableWorld(_dough_params(_one(params), **options))


def _example_dough() -> dict[str, Any]:
    return {"dough": PlacedDough(DoughParams())}


# ----------------------------------------------------------------------------- the kitchen

def rigid_pose(obj: Any) -> np.ndarray:
    """A rigid object's description as its pose in the world (the kitchen's objects are frames)."""
    return np.asarray(obj.pose, dtype=float)


class _KitchenMaker:
    """The kitchen from object poses: ``oven`` (default ``OVEN_POSE``) and any other frames."""

    options = frozenset({"seed", "dt", "start"})

    def __call__(self, params: Mapping[str, Any], **options: Any) -> Any:
        poses = {n: np.asarray(p, dtype=float) for n, p in params.items()}
        oven = poses.get("oven", OVEN_POSE)
        return KitchenWorld(KitchenParams(oven_pose=oven, **options), objects=poses or {"oven": oven})


# ----------------------------------------------------------------------------- the grasp table

@dataclass(frozen=True)
class PlacedObject:
    """A rigid object on the grasp table: what it is and where it stands (world frame)."""

    obj: GraspObject
    pose: np.ndarray | None = None      # its frame (bottom-face centre); None: at the origin


def placed_object(obj: Any) -> PlacedObject:
    """A rigid object spec as the grasp table's object: ``mesh:`` is one of the shipped objects
    (``knowexec.world.objects.OBJECTS``) or a mesh file (STL, OBJ, PLY; relative to the spec's
    folder), ``mass:`` its empty mass (a file's default: its volume at 300 kg/m^3),
    ``load:`` what was poured in (kg), ``scale:`` for a file not in metres (0.001 for mm)."""
    if isinstance(obj, (GraspObject, PlacedObject)):
        return obj if isinstance(obj, PlacedObject) else PlacedObject(obj)
    mesh = getattr(obj, "mesh", None)
    if not mesh:
        raise SceneError(f"{_where(obj)}: a rigid object on the grasp table needs mesh: (one of "
                         f"{', '.join(OBJECTS)}, or a mesh file)", obj=obj.object, field="mesh")
    load = float(getattr(obj, "load", 0.0) or 0.0)
    scale = (getattr(obj, "extra", None) or {}).get("scale", 1.0)
    try:
        if mesh in OBJECTS or not (Path(mesh).suffix or "/" in mesh):      # a name, not a file
            built = shipped_object(mesh, fill_mass=load)
            if obj.mass is not None or scale != 1.0:
                raise SceneError(f"{_where(obj)}: mesh {mesh!r} is a shipped object with its own mass and size; "
                                 "leave out mass: and scale: (or give a mesh file)", obj=obj.object, field="mass")
        else:
            path = Path(mesh).expanduser()
            if not path.is_absolute() and getattr(obj, "source", None) is not None:
                path = Path(obj.source).parent / path
            if not isinstance(scale, (int, float)) or isinstance(scale, bool) or not scale > 0:
                raise SceneError(f"{_where(obj)}: scale must be a positive number, got {scale!r}",
                                 obj=obj.object, field="scale")
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", MeshWarning)      # an open mesh is allowed; mass: then required
                built = replace(load_mesh_object(path, mass=obj.mass, scale=float(scale), name=obj.object),
                                fill_mass=load)
    except (MeshError, UnknownObjectError) as exc:
        raise SceneError(f"{_where(obj)}: mesh: {exc}", obj=obj.object, field="mesh") from None
    return PlacedObject(built, np.asarray(obj.pose, dtype=float))


def _grasp_check(params: Mapping[str, Any]) -> None:
    if len(params) != 1:
        raise SceneError(f"the grasp table holds exactly one object, got {len(params)}: {sorted(params)}",
                         field="name")
    (key, p), = params.items()
    if not isinstance(p, (GraspObject, PlacedObject)):
        raise SceneError(f"object {key!r}: expected a GraspObject, got {type(p).__name__}")


#: ``initial_state`` keys of the grasp table's object: the pour (Pour's fields, SI).
_POUR_KEYS = {"pour_start": "start", "pour_rate": "rate", "pour_limit": "limit"}


_PERTURB_KEYS = ("perturb_start", "perturb_end", "perturb_force", "perturb_torque", "perturb_seed")


def _grasp_state(state: Mapping[str, Mapping[str, float]], params: Mapping[str, Any]) -> dict[str, Any]:
    """``initial_state: {OBJECT: {pour_rate: kg/s, pour_start: s, pour_limit: kg}}``: pepper poured
    into the held object while the task runs (the supported-weight test); and/or ``perturb_start``,
    ``perturb_end`` (s), ``perturb_force`` (N), ``perturb_torque`` (N m), ``perturb_seed``: a second
    person's pushes and twists on it (``world.perturbation``; peaks up to the force and torque given,
    from a quarter of them)."""
    out: dict[str, Any] = {}
    known = set(_POUR_KEYS) | set(_PERTURB_KEYS)
    for name, values in state.items():
        if name not in params or not values or set(values) - known:
            raise SceneError(f"initial_state of the grasp table may give the pour into {', '.join(params)} "
                             "(pour_rate kg/s, pour_start s, pour_limit kg) or a second person's perturbation "
                             "(perturb_start s, perturb_end s, perturb_force N, perturb_torque N m, perturb_seed); "
                             f"got {name}: {dict(values or {})}", field="initial_state")
        pour = {k: v for k, v in values.items() if k in _POUR_KEYS}
        perturb = {k: v for k, v in values.items() if k in _PERTURB_KEYS}
        try:
            if pour:
                out["pour"] = Pour(**{_POUR_KEYS[k]: float(v) for k, v in pour.items()})
            if perturb:
                out["perturbation"] = _perturbation(perturb)
        except (HandWorldError, PerturbationError, TypeError, ValueError) as exc:
            raise SceneError(f"initial_state {name}: {exc}", field="initial_state") from None
    return out


def _perturbation(values: Mapping[str, float]) -> PerturbationSchedule:
    force = float(values.get("perturb_force", 1.5))
    torque = float(values.get("perturb_torque", 0.03))
    seed = values.get("perturb_seed", 0)
    if float(seed) != int(seed) or int(seed) < 0:
        raise ValueError(f"perturb_seed must be a whole number >= 0, got {seed!r}")
    params = PerturbationParams(start=float(values.get("perturb_start", 0.5)),
                                end=float(values.get("perturb_end", 10.0)),
                                force_range=(0.25 * force, force), torque_range=(0.25 * torque, torque))
    return PerturbationSchedule(params, seed=int(seed))


class _GraspTableMaker:
    """The grasp table from its one ``GraspObject``; options are ``GraspTableParams`` fields."""

    options = frozenset(f.name for f in fields(GraspTableParams)) - {"obj"}

    def __call__(self, params: Mapping[str, Any], **options: Any) -> Any:
        (name, obj), = params.items()
        placed = placed_object(obj)
        if placed.pose is not None:
            options.setdefault("object_pose", placed.pose)
        options.setdefault("object_name", name)
        return GraspTableWorld(GraspTableParams(obj=placed.obj, **options))


# ----------------------------------------------------------------------------- the bulb socket

def bulb_params(obj: Any) -> BulbParams:
    """A bulb's description as ``BulbParams``: ``mass:`` its mass (kg), ``pose:`` where its
    socket stands (x, y of its translation), ``thread:`` (or ``extra`` directly) any of
    BulbParams' fields (``pitch``, ``start_turns``, ``friction_torque``, ``seat_torque``,
    ``break_phase``, ...); the rest the E27 defaults."""
    if isinstance(obj, BulbParams):
        return obj
    known = {f.name for f in fields(BulbParams)}
    extra = dict(getattr(obj, "extra", None) or {})
    thread = extra.pop("thread", None) or {}
    if not isinstance(thread, Mapping):
        raise SceneError(f"{_where(obj)}: thread must be a mapping of BulbParams fields, got {thread!r}",
                         obj=obj.object, field="thread")
    extra.update(thread)
    unknown = sorted(set(extra) - known - {"mesh", "scale"})
    if unknown:
        raise SceneError(f"{_where(obj)}: unknown bulb field(s) {unknown}; a bulb takes {', '.join(sorted(known))}",
                         obj=obj.object, field=unknown[0])
    given = {k: v for k, v in extra.items() if k in known}
    if getattr(obj, "mass", None) is not None:
        given["mass"] = obj.mass
    pose = getattr(obj, "pose", None)
    if pose is not None and "socket_xy" not in given:
        given["socket_xy"] = (float(np.asarray(pose)[0, 3]), float(np.asarray(pose)[1, 3]))
    try:
        return BulbParams(**given)
    except (BulbError, TypeError) as exc:
        raise SceneError(f"{_where(obj)}: {exc}", obj=obj.object, field="") from None


def _bulb_check(params: Mapping[str, Any]) -> None:
    if len(params) != 1:
        raise SceneError(f"the bulb socket holds exactly one bulb, got {len(params)}: {sorted(params)}", field="name")
    (key, p), = params.items()
    if not isinstance(p, BulbParams):
        raise SceneError(f"object {key!r}: expected BulbParams, got {type(p).__name__}")


class _BulbSocketMaker:
    """The bulb socket from its one ``BulbParams``; options are ``GraspTableParams`` fields
    (the palm and joints default to the index-thumb pinch around the globe, ``bulb.pinch_start``)."""

    options = frozenset(f.name for f in fields(GraspTableParams)) - {"obj", "object_pose"}

    def __call__(self, params: Mapping[str, Any], **options: Any) -> Any:
        (name, bulb), = params.items()
        options.setdefault("object_name", name)
        return BulbSocketWorld(GraspTableParams(obj=bulb_object(bulb, name), **options), bulb)


SCENES: Mapping[str, Scene] = {s.name: s for s in (
    Scene("drawer_cabinet", "a kitchen drawer on a prismatic slide with Stribeck friction (Chapter 1)",
          ("drawer",), {"point": _Maker(SlideWorld), "lwr": _Maker(ArmSlideWorld)}, slide_params,
          lambda: {"drawer": example_drawer()}, _slide_check("drawer"), _slide_state),
    Scene("printer", "a printer's paper tray: abrupt breakaway, a closing contact (Chapter 1)",
          ("tray",), {"point": _Maker(SlideWorld), "lwr": _Maker(ArmSlideWorld)}, slide_params,
          lambda: {"tray": example_tray()}, _slide_check("tray"), _slide_state),
    Scene("dough_table", "the LWR with a rolling pin, a plastic dough and a calibrated top camera (Chapter 2)",
          ("dough",), {"lwr": _DoughTableMaker()}, dough_placement, _example_dough, _dough_check),
    Scene("pancake_kitchen", "the LWR with a spatula beside an oven frame, for the RoboHow PR2 pancake specs",
          ("rigid",), {"lwr": _KitchenMaker()}, rigid_pose, lambda: {"oven": OVEN_POSE.copy()}),
    Scene("grasp_table", "a table with one rigid object to grasp (Chapter 3), the free-floating Allegro hand above",
          ("rigid",), {"allegro": _GraspTableMaker()}, placed_object, lambda: {"object": bottle_cylinder()},
          _grasp_check, _grasp_state),
    Scene("bulb_socket", "an E27 bulb 1.75 turns out of its socket on the table, the Allegro hand's index and thumb "
          "either side of the globe (Appendix C, Section V-C)",
          ("rigid",), {"allegro": _BulbSocketMaker()}, bulb_params, lambda: {"bulb": BulbParams()}, _bulb_check),
)}


def build_scene(name: str, params: Mapping[str, Any] | None = None, robot: str | None = None,
                *, scenes: Mapping[str, Scene] = SCENES, **options: Any) -> Any:
    """The world of scene ``name`` holding ``params`` (default: its example objects), run by
    ``robot`` (default: the scene's first robot)."""
    if name not in scenes:
        raise KeyError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(scenes))}")
    return scenes[name].build(params, robot, **options)


def example_objects(name: str) -> dict[str, Any]:
    """Example objects of a scene (``KeyError`` naming the scenes if unknown)."""
    if name not in SCENES:
        raise KeyError(f"unknown scene {name!r}; known scenes: {', '.join(sorted(SCENES))}")
    return SCENES[name].examples()
