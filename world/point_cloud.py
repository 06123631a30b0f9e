"""Point clouds with normals of a graspable object, in the object frame (what HFTS plans on).

* ``surface_cloud``: points sampled uniformly over the whole surface, normals of the faces
  they lie on (outward).
* ``cloud_for_planning``: a whole-surface cloud with roughly even spacing (a Poisson-disk
  sample), about area / spacing^2 points; at the default 4 mm spacing (seed 0) the six
  test objects get bottle1 2565, bottle2 3903, jug 5582, rivella 2579, milk 4332, spray
  3441 points (the seed's Fig. 14 counts 2273-3207 fingertip units *after* its curvature
  filter; HFTS's eq. 1 keeps 2173, 3482, 4477, 2236, 2833, 2654 of these). The jug is a
  real 1.5 l jug and so larger than the seed's (2671 units): pass a larger spacing to match.
* ``thin_cloud``: at most one point per ``spacing`` cube, for dense camera clouds.
* ``camera_cloud``: what a depth camera sees from one side (a partial view): one ray per
  pixel through its centre, the first hit on the mesh, depth noise, normals estimated
  from the noisy points.

Camera conventions (as ``world/camera.py``): ``camera_pose`` is the 4x4 transform
camera -> object frame; its rotation's columns are the camera axes, x to the right of the
image, y down, z along the optical axis (OpenCV). Pixel (u, v) = (column, row), centre of
pixel [r, c] at (c, r), principal point at the image centre ((W - 1) / 2, (H - 1) / 2),
square pixels, ``fov`` is the horizontal field of view.

Depth noise model: the axial (depth) noise of a structured-light Kinect (v1) measured by
Nguyen, Izadi and Lovell, "Modeling Kinect Sensor Noise for Improved 3D Reconstruction and
Tracking" (3DIMPVT 2012, eq. for surface angles below 60 deg):
sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2 m (1.2 mm at 0.5 m). The noise moves each point
along its pixel's ray (the depth z is perturbed, the pixel stays); the lateral noise
(~1 pixel) and depth quantisation are not modelled. A RealSense-like stereo sensor is the
same form with other numbers (``DepthNoise``).

Normals of a camera cloud: PCA over the k nearest neighbours (scipy's cKDTree), the
eigenvector of the smallest eigenvalue, oriented toward the camera.

Ray casting: trimesh's ``RayMeshIntersector`` (rtree-backed; embree is not installed),
the first hit per ray, for the pixels inside the image of the mesh's vertices, cast in
projective image coordinates where every ray is parallel to one axis (``_first_hits``).
Measured (seed 0, 320 x 240, camera_looking_at((0, 0, 0.12), 0.5, 0.3, 0.3); 2 shared,
loaded cores): bottle1 3752 points in 0.30 s, bottle2 6134 / 0.31 s, jug 7716 / 0.62 s,
rivella 3878 / 0.32 s, milk 6939 / 0.23 s, spray 5031 / 0.33 s; the hand-written caster
it replaces took 0.06-0.28 s for the same hit counts. Planning clouds (4 mm): 0.14-0.40 s.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from knowexec.transforms import as_rigid
from knowexec.world.objects import GraspObject


class PointCloudError(ValueError):
    """A request for a cloud that cannot be made (bad counts, a camera that sees nothing)."""


@dataclass(frozen=True)
class PointCloud:
    """Points on an object's surface with unit normals, in the object frame."""

    points: np.ndarray      # (n, 3) m
    normals: np.ndarray     # (n, 3) unit, outward (surface) / toward the camera (camera)
    source: str             # how it was made, e.g. "surface:bottle1" or "camera:bottle1"

    def __post_init__(self) -> None:
        p, n = np.asarray(self.points), np.asarray(self.normals)
        if p.ndim != 2 or p.shape[1] != 3 or n.shape != p.shape:
            raise PointCloudError(f"a point cloud needs points and normals of shape (n, 3), got "
                                  f"{p.shape} and {n.shape}")

    def __len__(self) -> int:
        return len(self.points)


@dataclass(frozen=True)
class DepthNoise:
    """Axial depth noise sigma(z) = constant + quadratic * (z - reference)^2 (metres)."""

    constant: float
    quadratic: float
    reference: float = 0.0

    def sigma(self, depth: np.ndarray) -> np.ndarray:
        return self.constant + self.quadratic * (np.asarray(depth) - self.reference) ** 2


#: Nguyen, Izadi, Lovell 2012: Kinect v1 axial noise (see the module docstring).
KINECT_V1 = DepthNoise(0.0012, 0.0019, 0.4)
#: No noise at all (exact first hits).
NO_NOISE = DepthNoise(0.0, 0.0, 0.0)


def _mesh_and_name(obj_or_mesh: GraspObject | trimesh.Trimesh) -> tuple[trimesh.Trimesh, str]:
    if isinstance(obj_or_mesh, GraspObject):
        return obj_or_mesh.mesh, obj_or_mesh.name
    if isinstance(obj_or_mesh, trimesh.Trimesh):
        return obj_or_mesh, "mesh"
    raise TypeError(f"expected a GraspObject or a trimesh.Trimesh, got {type(obj_or_mesh).__name__}")


def surface_cloud(obj_or_mesh: GraspObject | trimesh.Trimesh, n_points: int, *,
                  seed: int) -> PointCloud:
    """``n_points`` points sampled uniformly by area over the whole surface; each normal is
    its face's (outward for a closed mesh)."""
    mesh, name = _mesh_and_name(obj_or_mesh)
    if n_points < 1:
        raise PointCloudError(f"n_points must be >= 1, got {n_points}")
    points, faces = trimesh.sample.sample_surface(mesh, int(n_points), seed=seed)
    return PointCloud(np.asarray(points), np.asarray(mesh.face_normals[faces]), f"surface:{name}")


def cloud_for_planning(obj: GraspObject | trimesh.Trimesh, *, seed: int,
                       spacing: float = 0.004) -> PointCloud:
    """A whole-surface cloud with roughly even spacing: a Poisson-disk sample (no two points
    closer than ~0.55 spacing) with about area / spacing^2 points (within ~10 %)."""
    mesh, name = _mesh_and_name(obj)
    if not spacing > 0:
        raise PointCloudError(f"spacing must be > 0 m, got {spacing}")
    target = mesh.area / spacing ** 2
    # A saturated Poisson-disk sample has n ~ c / r^2 points: one sample at a first guess of
    # the radius, then one at the radius that scales its count to the target.
    radius = 0.55 * spacing
    # (trimesh's sample_surface_even, without its log line for a sample it deems short)
    candidates, faces = trimesh.sample.sample_surface(mesh, 3 * (int(4 * target) + 16), seed=seed)
    for _ in range(2):
        points, mask = trimesh.points.remove_close(candidates, radius)
        radius *= np.sqrt(len(points) / target)
    faces = faces[mask]
    return PointCloud(np.asarray(points), np.asarray(mesh.face_normals[faces]),
                      f"planning:{name}:{spacing:g}")


def camera_looking_at(target: np.ndarray, distance: float, azimuth: float,
                      elevation: float) -> np.ndarray:
    """The 4x4 pose (camera -> object frame) of a camera at ``distance`` from ``target``,
    seen from direction (azimuth about z from +x, elevation above the x-y plane; radians),
    its optical axis through the target and the image's up toward +z."""
    target = np.asarray(target, float)
    if not distance > 0:
        raise PointCloudError(f"the camera distance must be > 0 m, got {distance}")
    direction = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                          np.sin(elevation)])
    eye = target + distance * direction
    z = -direction
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.999 else np.array([np.cos(azimuth), np.sin(azimuth), 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([x, y, z])
    pose[:3, 3] = eye
    return pose


def camera_cloud(obj_or_mesh: GraspObject | trimesh.Trimesh, camera_pose: np.ndarray, *,
                 width: int = 320, height: int = 240, fov: float = np.radians(58.0),
                 depth_noise: DepthNoise = KINECT_V1, k_normals: int = 16,
                 seed: int) -> PointCloud:
    """The partial cloud a depth camera at ``camera_pose`` sees: the first hit of each
    pixel's ray, its depth perturbed by ``depth_noise``, normals by PCA over ``k_normals``
    neighbours oriented toward the camera; points and normals in the object frame.
    Defaults: a Kinect-v1-like 58 deg horizontal field of view at 320 x 240."""
    mesh, name = _mesh_and_name(obj_or_mesh)
    pose = as_rigid(camera_pose, "camera_pose")
    if width < 1 or height < 1 or not 0 < fov < np.pi:
        raise PointCloudError(f"camera: width and height must be >= 1 and the horizontal fov in radians, 0 < fov < pi; got "
                              f"{width} x {height}, fov {fov}")
    rotation, eye = pose[:3, :3], pose[:3, 3]
    focal = (width / 2.0) / np.tan(fov / 2.0)
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    depth, u, v = _first_hits(mesh, rotation, eye, focal, cx, cy, width, height)
    if len(depth) < max(3, k_normals):
        raise PointCloudError(f"the camera sees {len(depth)} points of {name}: point it at the "
                              f"object (camera_looking_at) or come closer")
    rng = np.random.default_rng(seed)
    noisy = depth + depth_noise.sigma(depth) * rng.standard_normal(len(depth))
    rays = np.column_stack([(u - cx) / focal, (v - cy) / focal, np.ones(len(u))])
    cam_points = rays * noisy[:, None]
    normals = _pca_normals(cam_points, k_normals)
    towards = np.einsum("ij,ij->i", normals, -cam_points) < 0
    normals[towards] *= -1.0
    points = cam_points @ rotation.T + eye
    return PointCloud(points, normals @ rotation.T, f"camera:{name}")


def _first_hits(mesh: trimesh.Trimesh, rotation: np.ndarray, eye: np.ndarray, focal: float,
                cx: float, cy: float, width: int, height: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Depth (camera z) and pixel (u, v) of the first hit of each pixel ray that hits
    (trimesh's rtree-backed ray casting, one hit per ray)."""
    cam_verts = (np.asarray(mesh.vertices) - eye) @ rotation       # camera frame
    if cam_verts[:, 2].min() <= 1e-3:
        raise PointCloudError("part of the object is behind or at the camera: place the camera "
                              "outside the object, looking at it")
    # only the pixels inside the image of the mesh's vertices can see it
    uu = focal * cam_verts[:, 0] / cam_verts[:, 2] + cx
    vv = focal * cam_verts[:, 1] / cam_verts[:, 2] + cy
    u0, u1 = max(int(np.ceil(uu.min())), 0), min(int(np.floor(uu.max())), width - 1)
    v0, v1 = max(int(np.ceil(vv.min())), 0), min(int(np.floor(vv.max())), height - 1)
    if u1 < u0 or v1 < v0:
        return np.empty(0), np.empty(0), np.empty(0)
    pv, pu = np.mgrid[v0:v1 + 1, u0:u1 + 1]
    pu, pv = pu.ravel().astype(float), pv.ravel().astype(float)
    rays = np.column_stack([(pu - cx) / focal, (pv - cy) / focal, np.ones(len(pu))])
    # Cast in projective image coordinates (x/z, y/z, -1/z): a projective map keeps lines
    # straight and triangles planar, and it makes every pixel ray a line parallel to the third
    # axis, along which -1/z grows with depth. So each ray's bounding box (what the r-tree is
    # asked for candidate triangles) is a thin stick holding only the triangles on that pixel.
    # A ray from outside enters a closed surface through a triangle facing it, so for a
    # watertight mesh the back faces are left out (half the candidates).
    faces = np.asarray(mesh.faces)
    if mesh.is_watertight:
        tri = cam_verts[faces]
        facing = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), tri[:, 0]) < 0
        faces = faces[facing]
    inv_z = 1.0 / cam_verts[:, 2]
    image = trimesh.Trimesh(np.column_stack([cam_verts[:, 0] * inv_z, cam_verts[:, 1] * inv_z, -inv_z]),
                            faces, process=False)
    start = np.column_stack([rays[:, :2], np.full(len(rays), -inv_z.max() - 1.0)])
    locations, index_ray, _ = image.ray.intersects_location(
        start, np.broadcast_to([0.0, 0.0, 1.0], (len(rays), 3)), multiple_hits=False)
    depth = -1.0 / np.asarray(locations)[:, 2]
    order = np.argsort(index_ray)
    index_ray, depth = index_ray[order], depth[order]
    return depth, pu[index_ray], pv[index_ray]


def _pca_normals(points: np.ndarray, k: int) -> np.ndarray:
    """Unit normals: the least-variance direction of each point's k nearest neighbours."""
    k = min(k, len(points))
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[idx]                                               # (n, k, 3)
    centred = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", centred, centred)
    _, vecs = np.linalg.eigh(cov)
    return np.ascontiguousarray(vecs[:, :, 0])


def thin_cloud(cloud: PointCloud, spacing: float) -> PointCloud:
    """At most one point per cube of side ``spacing`` (the point nearest its cube's mean),
    normals kept: a dense camera cloud brought to a planning density (a 320 x 240 view at
    0.5 m has ~1.7 mm between points)."""
    if not spacing > 0:
        raise PointCloudError(f"spacing must be > 0 m, got {spacing}")
    cells = np.floor(cloud.points / spacing).astype(np.int64)
    _, cell, counts = np.unique(cells, axis=0, return_inverse=True, return_counts=True)
    cell = cell.ravel()
    means = np.column_stack([np.bincount(cell, cloud.points[:, k]) for k in range(3)]) / counts[:, None]
    off = np.linalg.norm(cloud.points - means[cell], axis=1)
    order = np.lexsort((off, cell))
    first = order[np.r_[True, cell[order][1:] != cell[order][:-1]]]
    keep = np.sort(first)
    return PointCloud(cloud.points[keep], cloud.normals[keep], f"{cloud.source}|thin:{spacing:g}")
