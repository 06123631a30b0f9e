"""Mesh builders for graspable objects: revolved silhouettes, extruded profiles and
implicit (signed-distance) shapes meshed by marching tetrahedra.

Everything here is in an object frame with z up and metres. The builders return
watertight, winding-consistent ``trimesh.Trimesh`` objects with outward normals.

Why an implicit mesher: an object with a handle or a trigger head (the jug, the spray) is
a union of a revolved body and other parts. trimesh's booleans need the ``manifold3d``
(or Blender) engine, which is not a dependency of this project, and a plain
concatenation of overlapping parts leaves surface inside the object (a point cloud sampled
from it would have points inside the jug). So these shapes are written as signed-distance
functions, joined by a smooth minimum (which also gives the fillet a moulded part has), and
meshed by marching tetrahedra on a regular grid (Freudenthal's six-tetrahedron split of
each cube, so neighbouring cubes share faces and the result is closed). skimage's marching
cubes would do the same, but skimage is not a dependency either.
"""
from __future__ import annotations

from collections.abc import Callable
from itertools import permutations

import numpy as np
import trimesh

SDF = Callable[[np.ndarray], np.ndarray]     # (n, 3) points -> (n,) signed distance, < 0 inside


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


# ------------------------------------------------------------------ implicit shapes

def sdf_revolved(sil: np.ndarray) -> SDF:
    """A revolved silhouette (flat bottom and top) as an implicit function. It is the max of
    the radial excess and the two caps: not a Euclidean distance across the edges, but its
    zero set is exact and it is smooth near the side wall, which is what the mesher needs."""
    zs, rs = sil[:, 1], sil[:, 0]
    z_lo, z_hi = zs[0], zs[-1]

    def f(p: np.ndarray) -> np.ndarray:
        rho = np.hypot(p[:, 0], p[:, 1])
        side = rho - np.interp(p[:, 2], zs, rs)
        return np.maximum(side, np.maximum(z_lo - p[:, 2], p[:, 2] - z_hi))
    return f


def sdf_tube(path: np.ndarray, radius: float, y_scale: float = 1.0) -> SDF:
    """A tube of the given radius around a polyline ``path`` (m, 3); ``y_scale`` > 1 widens it
    along y (a flat handle: radius in the path's plane, radius * y_scale across it)."""
    a = path[:-1] / [1.0, y_scale, 1.0]
    b = path[1:] / [1.0, y_scale, 1.0]
    ab = b - a
    ab2 = np.einsum("ij,ij->i", ab, ab)

    margin = 0.02                                  # beyond any blend radius used with it
    lo = path.min(axis=0) - radius * max(y_scale, 1.0) - margin
    hi = path.max(axis=0) + radius * max(y_scale, 1.0) + margin

    def f(p: np.ndarray) -> np.ndarray:
        near = np.all((p >= lo) & (p <= hi), axis=1)
        out = np.full(len(p), margin)              # far from the tube: only "outside" matters
        q = p[near] / [1.0, y_scale, 1.0]
        dist = np.empty(len(q))
        for s in range(0, len(q), 20000):          # chunks keep the (n, m, 3) block small
            qs = q[s:s + 20000, None, :]
            t = np.clip(np.einsum("nmk,mk->nm", qs - a, ab) / ab2, 0.0, 1.0)
            d = qs - (a + t[..., None] * ab)
            dist[s:s + 20000] = np.sqrt(np.einsum("nmk,nmk->nm", d, d).min(axis=1))
        out[near] = dist - radius
        return out
    return f


def sdf_rounded_box(lower: tuple[float, float, float], upper: tuple[float, float, float],
                    rounding: float) -> SDF:
    """An axis-aligned box from ``lower`` to ``upper`` with edges rounded by ``rounding``
    (exact Euclidean distance)."""
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    centre, half = (lo + hi) / 2.0, (hi - lo) / 2.0 - rounding

    def f(p: np.ndarray) -> np.ndarray:
        q = np.abs(p - centre) - half
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside - rounding
    return f


def sdf_cylinder_x(x0: float, x1: float, y: float, z: float, radius: float) -> SDF:
    """A cylinder along x from x0 to x1 with its axis at (y, z) (a nozzle)."""
    def f(p: np.ndarray) -> np.ndarray:
        radial = np.hypot(p[:, 1] - y, p[:, 2] - z) - radius
        axial = np.maximum(x0 - p[:, 0], p[:, 0] - x1)
        return np.maximum(radial, axial)
    return f


def smooth_union(k: float, *sdfs: SDF) -> SDF:
    """The polynomial smooth minimum of several shapes (a fillet of size ~k where they meet)."""
    def f(p: np.ndarray) -> np.ndarray:
        d = sdfs[0](p)
        for g in sdfs[1:]:
            e = g(p)
            h = np.maximum(k - np.abs(d - e), 0.0) / k
            d = np.minimum(d, e) - h * h * k / 4.0
        return d
    return f


# ------------------------------------------------------------------ marching tetrahedra

# The Freudenthal (Kuhn) split of the unit cube: one tetrahedron per axis order, all
# sharing the diagonal 000 -> 111; cubes split alike share their faces' diagonals.
_CUBE_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
_TETS: list[list[int]] = []
for _order in permutations(range(3)):
    _c = np.zeros(3, dtype=int)
    _tet = [0]
    for _axis in _order:
        _c[_axis] = 1
        _tet.append(int(_c[0] * 4 + _c[1] * 2 + _c[2]))
    _TETS.append(_tet)
_TETS_A = np.array(_TETS)      # (6, 4) corner indices into _CUBE_CORNERS


def _case_edges() -> dict[int, list[tuple[tuple[int, int], ...]]]:
    """For each inside-mask of a tetrahedron (bit i: vertex i inside), the triangles as
    triples of tetrahedron edges (vertex pairs) whose crossing points make them."""
    cases: dict[int, list[tuple[tuple[int, int], ...]]] = {}
    for mask in range(1, 15):
        inside = [i for i in range(4) if mask >> i & 1]
        outside = [i for i in range(4) if not mask >> i & 1]
        if len(inside) in (1, 3):
            lone, others = (inside[0], outside) if len(inside) == 1 else (outside[0], inside)
            cases[mask] = [tuple((lone, o) for o in others)]
        else:
            (a, b), (c, d) = inside, outside
            cases[mask] = [((a, c), (a, d), (b, d)), ((a, c), (b, d), (b, c))]
    return cases


_CASES = _case_edges()


def mesh_from_sdf(sdf: SDF, lower: np.ndarray, upper: np.ndarray, spacing: float) -> trimesh.Trimesh:
    """The zero set of ``sdf`` inside the box [lower, upper] as a closed triangle mesh,
    by marching tetrahedra on a grid of the given spacing. The shape must lie strictly
    inside the box. Vertices sit on grid edges (linear interpolation), so a planar face
    of the shape is reproduced exactly."""
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    axes = [np.arange(lo, hi + spacing, spacing) for lo, hi in zip(lower, upper)]
    shape = tuple(len(a) for a in axes)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = sdf(grid)
    # No value exactly (or nearly) zero: crossing points of one vertex's edges would merge
    # into degenerate triangles. Moving the surface by 1e-3 spacing is far below anything
    # that matters.
    tiny = 1e-3 * spacing
    values = np.where(np.abs(values) < tiny, np.where(values < 0, -tiny, tiny), values)
    vol = values.reshape(shape)
    if (vol[0].min() < 0 or vol[-1].min() < 0 or vol[:, 0].min() < 0 or vol[:, -1].min() < 0
            or vol[:, :, 0].min() < 0 or vol[:, :, -1].min() < 0):
        raise MeshBuildError("the implicit shape reaches the edge of its meshing box")

    nx, ny, nz = shape
    ids = np.arange(nx * ny * nz).reshape(shape)
    corner_ids = np.stack([ids[i:nx - 1 + i, j:ny - 1 + j, k:nz - 1 + k].ravel()
                           for i, j, k in _CUBE_CORNERS], axis=1)        # (cubes, 8)
    cv = values[corner_ids]
    crossing = (cv.min(axis=1) < 0) & (cv.max(axis=1) > 0)
    corner_ids = corner_ids[crossing]
    tets = corner_ids[:, _TETS_A].reshape(-1, 4)                         # (tets, 4) grid ids
    tv = values[tets]
    masks = ((tv < 0) * (1 << np.arange(4))).sum(axis=1)

    edge_a, edge_b, tri_tet = [], [], []
    for mask, triangles in _CASES.items():
        sel = np.nonzero(masks == mask)[0]
        if len(sel) == 0:
            continue
        for tri in triangles:
            edge_a.append(np.stack([tets[sel, e[0]] for e in tri], axis=1))
            edge_b.append(np.stack([tets[sel, e[1]] for e in tri], axis=1))
            tri_tet.append(sel)
    ea, eb = np.vstack(edge_a), np.vstack(edge_b)                        # (tris, 3) grid ids
    lo_id, hi_id = np.minimum(ea, eb), np.maximum(ea, eb)
    keys = lo_id.astype(np.int64) * (nx * ny * nz) + hi_id
    unique_keys, faces = np.unique(keys.ravel(), return_inverse=True)
    faces = faces.reshape(-1, 3)
    ua, ub = unique_keys // (nx * ny * nz), unique_keys % (nx * ny * nz)
    fa, fb = values[ua], values[ub]
    t = fa / (fa - fb)
    verts = grid[ua] + t[:, None] * (grid[ub] - grid[ua])

    # Orientation: each triangle's normal points from the tetrahedron's inside vertices to
    # its outside ones.
    tt = np.concatenate(tri_tet)
    inside = tv[tt] < 0
    pts = grid[tets[tt]]                                                  # (tris, 4, 3)
    c_in = (pts * inside[..., None]).sum(1) / inside.sum(1, keepdims=True)
    c_out = (pts * ~inside[..., None]).sum(1) / (~inside).sum(1, keepdims=True)
    tri = verts[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, c_out - c_in) < 0
    faces[flip] = faces[flip][:, ::-1]
    mesh = trimesh.Trimesh(verts, faces, process=False)
    return _checked(mesh, "implicit shape")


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
    distance; trimesh's own proximity queries need rtree, which is not a dependency)."""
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
