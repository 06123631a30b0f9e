"""Mesh builders for graspable objects: revolved silhouettes, extruded profiles, swept
tubes, rounded boxes and their boolean unions.

Everything here is in an object frame with z up and metres. The builders return
watertight, winding-consistent ``trimesh.Trimesh`` objects with outward normals.

An object with a handle or a trigger head (the jug, the spray) is the boolean union of a
revolved body and other parts, done by ``trimesh.boolean.union`` with the manifold3d engine
(a plain concatenation of overlapping parts would leave surface inside the object, and a
point cloud sampled from it points inside the jug). The joints are sharp creases (no
fillet). The handle's tube is manifold3d's extrusion of an ellipse warped onto the path.
Distances to a surface are python-fcl's (``distance_to_surface`` says why not trimesh's).
"""
from __future__ import annotations


import manifold3d
import numpy as np
import trimesh

class MeshBuildError(RuntimeError):
    """A builder produced a mesh that is not a closed surface (a bug here, not a user error)."""


# ------------------------------------------------------------------ silhouettes

def smooth_step(r0: float, r1: float, z0: float, z1: float, n: int = 12) -> np.ndarray:
    """(n, 2) silhouette points (r, z) going from radius r0 at z0 to r1 at z1 with zero slope
    at both ends (a cosine blend): the rounded shoulder of a bottle."""
    s = np.linspace(0.0, 1.0, n)
    w = 0.5 - 0.5 * np.cos(np.pi * s)
    return np.column_stack([r0 + (r1 - r0) * w, z0 + (z1 - z0) * s])


def silhouette(*parts: np.ndarray | tuple[float, float]) -> np.ndarray:
    """Concatenate silhouette pieces ((r, z) points or (n, 2) arrays) bottom to top,
    dropping repeated points. The result is the outer radius as a function of height."""
    pts = np.vstack([np.atleast_2d(np.asarray(p, dtype=float)) for p in parts])
    keep = np.ones(len(pts), dtype=bool)
    keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 1e-9, axis=1)
    pts = pts[keep]
    if np.any(np.diff(pts[:, 1]) < -1e-12):
        raise MeshBuildError("a silhouette must go up monotonically in z")
    return pts


def revolved_solid(outline: np.ndarray, sections: int = 96) -> trimesh.Trimesh:
    """The solid of revolution about z of an (r, z) outline that starts and ends on the
    axis (r = 0), bottom first. Watertight, outward normals."""
    outline = np.asarray(outline, dtype=float)
    if abs(outline[0, 0]) > 1e-12 or abs(outline[-1, 0]) > 1e-12:
        raise MeshBuildError("a revolved outline must start and end on the axis (r = 0)")
    mesh = trimesh.creation.revolve(outline, sections=sections)
    return _checked(mesh, "revolved solid")


def revolved_silhouette(sil: np.ndarray, sections: int = 96) -> trimesh.Trimesh:
    """A solid bounded by a flat bottom at the silhouette's first z, the side r(z) and a flat
    top at its last z."""
    outline = np.vstack([[0.0, sil[0, 1]], sil, [0.0, sil[-1, 1]]])
    return revolved_solid(outline, sections)


def extruded_profile(vertices_xz: np.ndarray, triangles: np.ndarray, depth: float) -> trimesh.Trimesh:
    """A prism: a triangulated polygon in the x-z plane extruded symmetrically along y."""
    prism = trimesh.creation.extrude_triangulation(np.asarray(vertices_xz, float),
                                                   np.asarray(triangles, np.int64), depth)
    # extrude_triangulation builds along +z from the polygon in the x-y plane: (x, y, z) ->
    # (x, z - depth/2, y) maps the profile's second coordinate to height; it mirrors, so
    # the faces are flipped back to outward.
    v = prism.vertices
    mapped = np.column_stack([v[:, 0], v[:, 2] - depth / 2.0, v[:, 1]])
    mesh = trimesh.Trimesh(mapped, prism.faces[:, ::-1], process=True)
    if mesh.volume < 0:
        mesh.invert()
    return _checked(mesh, "extruded profile")


# ------------------------------------------------------------------ parts and booleans

def _from_manifold(solid: manifold3d.Manifold, what: str) -> trimesh.Trimesh:
    out = solid.to_mesh()
    mesh = trimesh.Trimesh(np.asarray(out.vert_properties, float)[:, :3],
                           np.asarray(out.tri_verts, np.int64), process=True)
    return _checked(mesh, what)


def swept_tube(path: np.ndarray, radius: float, y_scale: float = 1.0, sections: int = 24,
               divisions: int = 48) -> trimesh.Trimesh:
    """A tube of elliptic cross-section around a polyline ``path`` (m, 3) in the x-z plane:
    half-axis ``radius`` in that plane, ``radius * y_scale`` across it (a flat handle), ends
    capped square to the path. manifold3d extrudes the ellipse along a straight axis in
    ``divisions`` steps and warps it onto the path (trimesh's ``sweep_polygon`` would need
    shapely, which is not a dependency). The path's curvature radius must exceed ``radius``
    (in its plane) or the tube would fold onto itself: ``MeshBuildError``."""
    path = np.asarray(path, float)
    if np.abs(path[:, 1]).max() > 1e-12:
        raise MeshBuildError("a swept tube's path must lie in the x-z plane (y = 0)")
    step = np.diff(path, axis=0)
    length = np.linalg.norm(step, axis=1)
    unit = step / length[:, None]
    turn = np.arccos(np.clip(np.einsum("ij,ij->i", unit[1:], unit[:-1]), -1.0, 1.0))
    bend = 0.5 * (length[1:] + length[:-1]) / np.maximum(turn, 1e-12)    # curvature radius
    if bend.min() <= radius:
        raise MeshBuildError(f"a swept tube of radius {radius} m folds onto itself where its path "
                             f"bends with radius {bend.min():.3g} m")
    arc = np.concatenate([[0.0], np.cumsum(length)])
    tangent = np.gradient(path, arc, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    normal = np.column_stack([tangent[:, 2], np.zeros(len(path)), -tangent[:, 0]])   # (normal, y, tangent) right-handed
    section = manifold3d.CrossSection.circle(radius, sections).scale((1.0, y_scale))
    straight = manifold3d.Manifold.extrude(section, 1.0, n_divisions=divisions - 1)

    def onto_path(p: np.ndarray) -> np.ndarray:
        s = p[:, 2] * arc[-1]
        centre = np.column_stack([np.interp(s, arc, path[:, k]) for k in range(3)])
        n = np.column_stack([np.interp(s, arc, normal[:, k]) for k in (0, 2)])
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        return centre + np.column_stack([p[:, 0] * n[:, 0], p[:, 1], p[:, 0] * n[:, 1]])
    return _from_manifold(straight.warp_batch(onto_path), "swept tube")


def rounded_box(lower: tuple[float, float, float], upper: tuple[float, float, float],
                rounding: float, subdivisions: int = 2) -> trimesh.Trimesh:
    """An axis-aligned box from ``lower`` to ``upper`` with edges and corners rounded by
    ``rounding``: the convex hull of a sphere at each corner of the box shrunk by it (the
    Minkowski sum of that box and the sphere). Convex, so it is its own collision hull."""
    lo, hi = np.asarray(lower, float) + rounding, np.asarray(upper, float) - rounding
    if np.any(hi <= lo):
        raise MeshBuildError("a rounded box must be larger than twice its rounding")
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=rounding).vertices
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return _checked(trimesh.convex.convex_hull((corners[:, None, :] + sphere).reshape(-1, 3)),
                    "rounded box")


def cylinder_x(x0: float, x1: float, y: float, z: float, radius: float,
               sections: int = 32) -> trimesh.Trimesh:
    """A cylinder along x from x0 to x1 with its axis at (y, z) (a nozzle)."""
    mesh = trimesh.creation.cylinder(radius=radius, segment=[[x0, y, z], [x1, y, z]],
                                     sections=sections)
    return _checked(mesh, "cylinder")


def union(*parts: trimesh.Trimesh) -> trimesh.Trimesh:
    """The boolean union of closed meshes (trimesh with the manifold3d engine): one closed
    surface, nothing left inside."""
    return _checked(trimesh.boolean.union(list(parts), engine="manifold"), "union")


def _checked(mesh: trimesh.Trimesh, what: str) -> trimesh.Trimesh:
    if not (mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0):
        raise MeshBuildError(f"the {what} is not a closed outward surface "
                             f"(watertight={mesh.is_watertight}, volume={mesh.volume:.3g})")
    return mesh


def vertices_within(mesh: trimesh.Trimesh, lower: tuple[float, float, float],
                    upper: tuple[float, float, float]) -> np.ndarray:
    """The mesh's vertices inside an axis-aligned box (to hull one part of a shape)."""
    v = mesh.vertices
    sel = np.all((v >= lower) & (v <= upper), axis=1)
    return v[sel]


def distance_to_surface(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """The exact unsigned distance of each point to the mesh's triangles (python-fcl's BVH
    distance). Measured against ``trimesh.proximity.closest_point`` (rtree) on 3000 points
    within ~2 mm of the jug, spray and bottle1: fcl 0.13-0.19 s, trimesh 0.33-1.4 s, and
    trimesh's missed the nearest triangle by up to 32 um (a brute-force check agrees with
    fcl to 1e-17); ``signed_distance`` took 1.9-2.5 s."""
    import fcl

    bvh = fcl.BVHModel()
    bvh.beginModel(len(mesh.vertices), len(mesh.faces))
    bvh.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int32))
    bvh.endModel()
    surface = fcl.CollisionObject(bvh, fcl.Transform())
    probe = fcl.CollisionObject(fcl.Sphere(1e-9), fcl.Transform())
    request = fcl.DistanceRequest()
    out = np.empty(len(points))
    for i, p in enumerate(np.asarray(points, float)):
        probe.setTranslation(p)
        out[i] = fcl.distance(surface, probe, request, fcl.DistanceResult()) + 1e-9
    return out
