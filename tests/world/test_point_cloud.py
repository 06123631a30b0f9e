"""Point clouds with normals: whole-surface samples, planning clouds, a simulated depth camera."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from knowexec.world.meshes import distance_to_surface
from knowexec.world.objects import grasp_object
from knowexec.world.point_cloud import (
    KINECT_V1,
    NO_NOISE,
    PointCloud,
    PointCloudError,
    camera_cloud,
    camera_looking_at,
    cloud_for_planning,
    surface_cloud,
    thin_cloud,
)

R, H = 0.04, 0.20          # the test cylinder: radius, height (bottom centre at the origin)


@pytest.fixture(scope="module")
def cylinder() -> trimesh.Trimesh:
    mesh = trimesh.creation.cylinder(R, H, sections=128)
    mesh.apply_translation((0.0, 0.0, H / 2.0))
    return mesh


@pytest.fixture(scope="module")
def bottle():
    return grasp_object("bottle1")


def _side(points: np.ndarray) -> np.ndarray:
    return (points[:, 2] > 0.005) & (points[:, 2] < H - 0.005)


def _radial(points: np.ndarray) -> np.ndarray:
    xy = np.column_stack([points[:, :2], np.zeros(len(points))])
    return xy / np.linalg.norm(xy, axis=1, keepdims=True)


def test_surface_cloud_lies_on_the_surface_with_outward_unit_normals(bottle, cylinder):
    cloud = surface_cloud(bottle, 1500, seed=3)
    assert isinstance(cloud, PointCloud) and len(cloud) == 1500 and cloud.source == "surface:bottle1"
    assert distance_to_surface(bottle.mesh, cloud.points).max() < 1e-6
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-9)
    cyl = surface_cloud(cylinder, 2000, seed=3)
    side = _side(cyl.points)
    assert side.sum() > 1000
    assert np.einsum("ij,ij->i", cyl.normals[side], _radial(cyl.points[side])).min() > 0.9
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    sph = surface_cloud(sphere, 1000, seed=0)
    outward = sph.points / np.linalg.norm(sph.points, axis=1, keepdims=True)
    assert np.einsum("ij,ij->i", sph.normals, outward).min() > 0.9


def test_surface_cloud_same_seed_same_cloud(bottle):
    a, b, c = (surface_cloud(bottle, 500, seed=s) for s in (7, 7, 8))
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_array_equal(a.normals, b.normals)
    assert np.abs(a.points - c.points).max() > 1e-3


def test_planning_cloud_is_evenly_spaced_with_about_area_over_spacing_squared_points():
    for name in ("bottle1", "spray"):
        obj = grasp_object(name)
        cloud = cloud_for_planning(obj, seed=0)
        target = obj.mesh.area / 0.004 ** 2
        assert 0.85 * target <= len(cloud) <= 1.15 * target
        assert 2000 <= len(cloud) <= 4500                  # the seed's Fig. 14 order: 2273-3207 units
        nn, _ = cKDTree(cloud.points).query(cloud.points, k=2)
        assert nn[:, 1].min() > 0.4 * 0.004                 # no clumps (Poisson disk)
        assert nn[:, 1].max() < 2.5 * 0.004                 # no holes
        assert distance_to_surface(obj.mesh, cloud.points[:400]).max() < 1e-6
        again = cloud_for_planning(obj, seed=0)
        np.testing.assert_array_equal(cloud.points, again.points)


def test_camera_looking_at_points_the_optical_axis_at_the_target():
    target = np.array([0.0, 0.0, 0.1])
    pose = camera_looking_at(target, 0.5, np.radians(30), np.radians(20))
    np.testing.assert_allclose(pose[:3, :3] @ pose[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(pose[:3, :3]) == pytest.approx(1.0)
    eye = pose[:3, 3]
    assert np.linalg.norm(eye - target) == pytest.approx(0.5)
    np.testing.assert_allclose(pose[:3, 2], (target - eye) / 0.5, atol=1e-12)
    assert pose[2, 1] < 0                                   # image down is world down
    top = camera_looking_at(target, 0.5, 0.0, np.pi / 2)    # straight down still works
    np.testing.assert_allclose(top[:3, 2], [0, 0, -1], atol=1e-12)


def test_noise_free_camera_hits_are_exact_and_cover_the_silhouette():
    radius, d = 0.05, 0.5
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    pose = camera_looking_at(np.zeros(3), d, 0.4, 0.3)
    cloud = camera_cloud(sphere, pose, width=320, height=240, depth_noise=NO_NOISE, seed=0)
    assert distance_to_surface(sphere, cloud.points).max() < 1e-8
    # every pixel inside the sphere's silhouette sees it: pi (f tan(asin(r / d)))^2 pixels
    focal = 160.0 / np.tan(np.radians(58.0) / 2.0)
    expected = np.pi * (focal * np.tan(np.arcsin(radius / d))) ** 2
    assert len(cloud) == pytest.approx(expected, rel=0.03)
    eye = pose[:3, 3]
    assert (cloud.points @ eye).min() > 0                   # the near hemisphere only


def test_camera_sees_one_side_with_noise_within_four_sigma(cylinder):
    pose = camera_looking_at(np.array([0.0, 0.0, H / 2.0]), 0.5, 0.0, 0.0)   # from +x, level
    cloud = camera_cloud(cylinder, pose, depth_noise=KINECT_V1, seed=1)
    assert cloud.source == "camera:mesh" and len(cloud) > 1000
    eye = pose[:3, 3]
    depth = (cloud.points - eye) @ pose[:3, 2]
    sigma = KINECT_V1.sigma(depth)
    # the noise moves points along their ray: off the surface by at most the depth error
    # times the ray's length per unit depth (< 1.02 in this field of view)
    assert (distance_to_surface(cylinder, cloud.points) < 4 * 1.02 * sigma).all()
    assert distance_to_surface(cylinder, cloud.points).mean() > 0.3 * sigma.mean()   # noise is there
    assert cloud.points[:, 0].min() > -0.005               # nothing of the far side (x < 0)
    assert np.abs(cloud.points[:, 1]).max() < R + 0.005
    # normals: unit, toward the camera, radial on the side wall away from the edges
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-9)
    assert (np.einsum("ij,ij->i", cloud.normals, eye - cloud.points) > 0).all()
    side = _side(cloud.points) & (np.abs(cloud.points[:, 1]) < 0.7 * R)
    cosines = np.einsum("ij,ij->i", cloud.normals[side], _radial(cloud.points[side]))
    assert np.median(cosines) > 0.95
    assert np.percentile(cosines, 10) > 0.85


def test_an_elevated_camera_sees_the_top_and_not_the_bottom(cylinder):
    pose = camera_looking_at(np.array([0.0, 0.0, H / 2.0]), 0.5, np.radians(120), np.radians(45))
    cloud = camera_cloud(cylinder, pose, depth_noise=NO_NOISE, seed=0)
    top = np.abs(cloud.points[:, 2] - H) < 1e-9
    assert top.sum() > 200
    assert (np.abs(cloud.points[:, 2]) < 1e-9).sum() == 0
    toward = np.array([np.cos(np.radians(120)), np.sin(np.radians(120))])
    assert (cloud.points[~top, :2] @ toward).min() > -1e-9


def test_camera_cloud_seed_and_object_frame(bottle):
    pose = camera_looking_at(np.array([0.0, 0.0, 0.1]), 0.6, 1.0, 0.2)
    a, b, c = (camera_cloud(bottle, pose, seed=s) for s in (4, 4, 5))
    np.testing.assert_array_equal(a.points, b.points)
    assert np.abs(a.points - c.points).max() > 1e-4
    assert a.source == "camera:bottle1"
    assert np.abs(a.points[:, :2]).max() < 0.04 and a.points[:, 2].max() < 0.215   # object frame


def test_camera_errors_name_the_problem(cylinder):
    inside = np.eye(4)
    inside[:3, 3] = (0.0, 0.0, H / 2.0)
    with pytest.raises(PointCloudError, match="behind or at the camera"):
        camera_cloud(cylinder, inside, seed=0)
    away = camera_looking_at(np.array([0.0, 0.0, H / 2.0]), 0.5, 0.0, 0.0)
    away[:3, :3] = away[:3, :3] @ np.diag([-1.0, 1.0, -1.0])      # turned round
    away[:3, 3] = (0.5, 0.0, H / 2.0)
    with pytest.raises(PointCloudError, match="behind"):
        camera_cloud(cylinder, away, seed=0)
    aside = camera_looking_at(np.array([0.0, 3.0, H / 2.0]), 0.5, 0.0, 0.0)    # looks past it
    with pytest.raises(PointCloudError, match="sees 0 points"):
        camera_cloud(cylinder, aside, seed=0)
    with pytest.raises(PointCloudError, match="n_points"):
        surface_cloud(cylinder, 0, seed=0)


def test_thinning_a_camera_cloud_keeps_one_measured_point_per_cube(bottle):
    pose = camera_looking_at(np.array([0.0, 0.0, 0.1]), 0.5, 0.3, 0.3)
    dense = camera_cloud(bottle, pose, seed=0)
    thin = thin_cloud(dense, 0.004)
    assert len(thin) < 0.5 * len(dense)
    rows = {tuple(p) for p in dense.points}
    assert all(tuple(p) in rows for p in thin.points)                    # a subset, normals kept
    cells = np.floor(thin.points / 0.004).astype(int)
    assert len(np.unique(cells, axis=0)) == len(thin)                    # one per cube
    gap, _ = cKDTree(thin.points).query(dense.points)
    assert gap.max() < 0.004 * np.sqrt(3)                                # nothing left uncovered
    assert thin.source.endswith("|thin:0.004")


def test_an_open_mesh_is_seen_through_its_opening():
    # a box without its lid, seen from straight above: the rays through the opening hit the
    # inside of the floor (a back face of an open surface, which is not culled)
    box = trimesh.creation.box((0.1, 0.1, 0.1))
    box.apply_translation((0.0, 0.0, 0.05))
    box.update_faces(box.face_normals[:, 2] < 0.5)               # drop the two lid triangles
    assert not box.is_watertight
    pose = camera_looking_at(np.array([0.0, 0.0, 0.05]), 0.5, 0.0, np.pi / 2)
    cloud = camera_cloud(box, pose, depth_noise=NO_NOISE, seed=0)
    floor = np.abs(cloud.points[:, 2]) < 1e-9
    # the opening (0.45 m away) frames the floor (0.55 m away) to (0.45 / 0.55)^2 of itself;
    # the rest of the opening shows the walls' inner faces
    assert floor.sum() / len(cloud) == pytest.approx((0.45 / 0.55) ** 2, rel=0.03)
    wall = np.abs(np.abs(cloud.points[~floor, :2]) - 0.05).min(axis=1) < 1e-9
    assert wall.all()
    assert (cloud.points[:, 2] < 0.1 - 1e-6).all()                 # no lid
