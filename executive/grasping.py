"""``knowexec grasp plan OBJECT_OR_MESH``: plan a fingertip grasp in the Hierarchical Fingertip
Space (Appendix E, Section III and VI-A), print it, draw it like Figure 13, and optionally try
it in DART (collision free, holds when lifted).

The object is, in this order: a ``rigid`` object spec of the knowledge base (its ``mesh``,
``mass``, ``load``), a shipped object (``knowexec.world.objects.OBJECTS``) or a mesh file.
Planning goes through ``primitives.grasp.plan_usable_grasp``, as the ``hfts_grasp`` segment's.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .errors import SetupError


class GraspCommandError(SetupError):
    """An object that cannot be planned on (names it and the fix)."""


@dataclass(frozen=True)
class GraspRequest:
    ref: str                                 # an object spec's name, a shipped object, or a mesh path
    partial: bool = False                    # the single-view depth camera's cloud instead of the whole surface
    seed: int = 0
    max_runs: int = 10
    max_iter: int = 100
    table_size: int = 1_000_000
    mu: float = 0.5
    mass: float | None = None                # a mesh file's empty mass (kg)
    scale: float = 1.0                       # a mesh file's units to metres
    execute: bool = False                    # try the grasp in DART
    picture: Path | None = None


@dataclass
class GraspReport:
    name: str
    source: str                              # "knowledge base", "shipped", or the file
    n_points: int
    n_units: int
    levels: int
    nodes: int
    found: Any                               # primitives.grasp.UsableGrasp
    trial: Any = None                        # world.hand.GraspTrial when executed
    picture: Path | None = None
    warnings: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        from knowexec.world.allegro import FINGERS

        plan = self.found.plan
        out = [f"object {self.name} ({self.source}): cloud {self.n_points} points, fingertip space "
               f"{self.n_units} units, HFTS {self.levels} levels, {self.nodes} nodes",
               f"grasp: Q = {plan.quality:.4f} ({'force closure' if plan.force_closure else 'NOT force closure'}), "
               f"residual {plan.residual:.4f}, {'collision free' if plan.collision_free else 'IN COLLISION'}, "
               f"{self.found.runs} run(s) of Alg. 1, {self.found.seconds:.2f} s"
               + ("" if self.found.usable else "  -- no usable grasp within the runs: the best found")]
        out.append("contacts (object frame, m; outward normal):")
        for f, p, n in zip(FINGERS, plan.contacts, plan.normals):
            out.append(f"  {f:6s} ({p[0]:+.4f}, {p[1]:+.4f}, {p[2]:+.4f})  n ({n[0]:+.3f}, {n[1]:+.3f}, {n[2]:+.3f})")
        out.append("hand configuration (rad): " + " ".join(f"{v:+.3f}" for v in plan.q))
        palm = plan.palm_pose[:3, 3]
        out.append(f"palm at ({palm[0]:+.4f}, {palm[1]:+.4f}, {palm[2]:+.4f}) m in the object frame")
        if self.trial is not None:
            t = self.trial
            out.append(f"in DART: {'collision free' if t.collision_free else 'collides: ' + str(t.collisions[:3])}, "
                       f"{sum(t.contacts)} fingertips touch once closed, lifted {t.lifted * 1e3:.0f} mm of "
                       f"{t.lift * 1e3:.0f} mm: {'holds' if t.holds else 'does not hold'}")
        return out + [f"note: {w}" for w in self.warnings]


def resolve_object(request: GraspRequest, lookup: Callable[[str], Any] | None) -> tuple[str, str, Any, list[str]]:
    """(name, where it came from, GraspObject, warnings) for the request's object."""
    import warnings

    from knowexec.world.objects import OBJECTS, MeshError, MeshWarning, grasp_object, load_mesh_object
    from knowexec.world.scenes import SceneError, placed_object

    ref = request.ref
    spec = lookup(ref) if lookup is not None else None
    if spec is not None:
        if spec.kind != "rigid":
            raise GraspCommandError(f"object {ref} in the knowledge base is a {spec.kind}; the hand grasps rigid "
                                    "objects (kind: rigid, mesh: ...)")
        try:
            return ref, "knowledge base", placed_object(spec).obj, []
        except SceneError as exc:
            raise GraspCommandError(str(exc)) from None
    if ref in OBJECTS:
        return ref, "shipped", grasp_object(ref), []
    path = Path(ref).expanduser()
    if not path.exists() and not path.suffix:
        raise GraspCommandError(f"{ref!r} is no object of the knowledge base, no shipped object "
                                f"({', '.join(OBJECTS)}) and no file; give one of those or a mesh path (STL, OBJ, PLY)")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", MeshWarning)
        try:
            obj = load_mesh_object(path, mass=request.mass, scale=request.scale)
        except MeshError as exc:
            raise GraspCommandError(str(exc)) from None
    return obj.name, str(path), obj, [str(w.message) for w in caught if issubclass(w.category, MeshWarning)]


def plan_for(request: GraspRequest, lookup: Callable[[str], Any] | None = None) -> GraspReport:
    """Resolve, perceive, plan, and (if asked) execute and draw the request's grasp."""
    from knowexec.primitives.grasp import HFTSGraspParameters, plan_usable_grasp
    from knowexec.world.allegro import allegro_model
    from knowexec.world.point_cloud import camera_cloud, camera_looking_at, cloud_for_planning, thin_cloud

    name, source, obj, warns = resolve_object(request, lookup)
    if request.partial:
        height = float(obj.mesh.bounds[1, 2])
        camera = camera_looking_at((0.0, 0.0, 0.5 * height), 0.5, 0.3, 0.35)
        cloud = thin_cloud(camera_cloud(obj, camera, seed=request.seed), 0.004)
    else:
        cloud = cloud_for_planning(obj, seed=request.seed)
    model = allegro_model()
    try:
        params = HFTSGraspParameters(seed=request.seed, max_iter=request.max_iter, max_runs=request.max_runs,
                                     table_size=request.table_size, mu=request.mu)
    except ValueError as exc:
        raise GraspCommandError(f"grasp plan: {exc}") from None
    found = plan_usable_grasp(cloud.points, cloud.normals, model, params, mesh=obj.mesh)
    h = found.hfts
    report = GraspReport(name, source, len(cloud.points), int(h.n_units), int(h.n_levels), int(h.n_nodes), found,
                         warnings=warns)
    if request.execute:
        from knowexec.world.hand import try_grasp

        plan = found.plan
        report.trial = try_grasp(obj, plan.q, np.column_stack([plan.contacts, plan.normals]))
    if request.picture is not None:
        report.picture = grasp_picture(obj, cloud, found.plan, model, request.picture)
    return report


def grasp_picture(obj: Any, cloud: Any, plan: Any, model: Any, path: Path) -> Path:
    """The grasp on the object like Figure 13: the cloud, the three contacts with their normals,
    and the hand's links (boxes) and fingertips at the planned configuration."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from knowexec.world.allegro import FINGERS

    fig = plt.figure(figsize=(6.4, 6.4))
    ax = fig.add_subplot(projection="3d")
    pts = cloud.points[:: max(1, len(cloud.points) // 3000)]
    ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=2, c="0.35", alpha=0.6, linewidths=0)
    poses, half = model.link_boxes(plan.q)
    world = plan.palm_pose @ poses
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    faces = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]
    for pose, h in zip(world, half):
        corners = (pose[:3, :3] @ (signs * h).T).T + pose[:3, 3]
        ax.add_collection3d(Poly3DCollection([corners[list(f)] for f in faces], facecolor="tab:blue",
                                             edgecolor="navy", linewidths=0.3, alpha=0.25))
    colours = ("tab:red", "tab:green", "tab:orange")
    tips = (plan.palm_pose @ model.fingertip_frames(plan.q))[:, :3, 3]
    for f, p, n, tip, c in zip(FINGERS, plan.contacts, plan.normals, tips, colours):
        ax.scatter(*p, s=40, c=c, label=f"{f} contact")
        ax.quiver(*p, *(0.03 * n), color=c, linewidth=1.2)
        ax.scatter(*tip, s=120, facecolors="none", edgecolors=c)
    lo, hi = np.minimum(pts.min(0), world[:, :3, 3].min(0)), np.maximum(pts.max(0), world[:, :3, 3].max(0))
    centre, span = (lo + hi) / 2.0, float((hi - lo).max()) / 2.0 + 0.01
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - span, c + span)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{obj.name}: Q = {plan.quality:.3f}, residual {plan.residual:.3f}")
    ax.legend(loc="upper left", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
