"""The grasp table from knowledge-base object specs: a shipped object by name, a user's mesh
file by path (relative to the spec), the pepper as load; a bad mesh is refused naming the field."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from knowexec.knowledge.spec import ObjectSpec
from knowexec.world.scenes import SCENES, SceneError

SCENE = SCENES["grasp_table"]


def _spec(mesh, *, source: Path | None = None, **kw) -> ObjectSpec:
    return ObjectSpec(object=kw.pop("object", "thing"), kind="rigid", mesh=mesh, source=source, **kw)


def test_a_shipped_object_with_pepper_stands_where_its_spec_says():
    pose = np.eye(4)
    pose[:3, 3] = (0.05, -0.02, 0.0)
    world = SCENE.world({"spray": _spec("spray", object="spray", load=0.12, pose=pose)})
    assert world.params.obj.name == "spray" and world.params.obj.fill_mass == pytest.approx(0.12)
    assert np.allclose(world.params.object_pose, pose)
    assert world.truth()["object_mass"] == pytest.approx(world.params.obj.mass + 0.12)


def test_a_mesh_file_is_read_relative_to_its_spec(tmp_path):
    trimesh.creation.box((0.06, 0.06, 0.15)).export(tmp_path / "carton.stl")
    spec = _spec("carton.stl", source=tmp_path / "objects.yaml", mass=0.2)
    world = SCENE.world({"thing": spec})
    assert world.params.obj.mass == pytest.approx(0.2)
    assert np.ptp(world.params.obj.mesh.vertices[:, 2]) == pytest.approx(0.15)


@pytest.mark.parametrize("mesh, extra, says", [
    ("teapot", {}, "spray"),                                   # the known names are listed
    ("big.stl", {}, "scale"),                                  # millimetres: pass scale 0.001
    ("missing.stl", {}, "missing.stl"),
])
def test_a_bad_mesh_is_refused_naming_the_field(tmp_path, mesh, extra, says):
    trimesh.creation.box((60.0, 60.0, 150.0)).export(tmp_path / "big.stl")
    with pytest.raises(SceneError, match=says) as err:
        SCENE.world({"thing": _spec(mesh, source=tmp_path / "objects.yaml", mass=0.2, extra=extra)})
    assert err.value.field == "mesh" and err.value.obj == "thing"


def test_a_mesh_in_millimetres_reads_with_its_scale(tmp_path):
    trimesh.creation.box((60.0, 60.0, 150.0)).export(tmp_path / "big.stl")
    world = SCENE.world({"thing": _spec("big.stl", source=tmp_path / "o.yaml", mass=0.2, extra={"scale": 0.001})})
    assert np.ptp(world.params.obj.mesh.vertices[:, 2]) == pytest.approx(0.15)


@pytest.mark.parametrize("cloud", ["surface", "camera"])
def test_the_object_is_seen_under_its_name_as_a_cloud_once_perceived(cloud):
    world = SCENE.world({"spray": _spec("spray", object="spray")}, cloud=cloud)
    before = world.observe().objects["spray"]
    assert before.points is None and before.mesh is world.params.obj.mesh
    world.perceive()
    seen = world.observe().objects["spray"]
    assert seen.points.shape == seen.normals.shape and seen.points.shape[0] > 500
    assert np.allclose(np.linalg.norm(seen.normals, axis=1), 1.0)
    # points on (near) the surface, in the object's frame
    near = world.params.obj.mesh.bounds
    assert np.all(seen.points >= near[0] - 0.01) and np.all(seen.points <= near[1] + 0.01)
    if cloud == "camera":               # one side only: the camera is at azimuth 0.3 rad, +x side
        assert np.mean(seen.points[:, 0] * np.cos(0.3) + seen.points[:, 1] * np.sin(0.3) > -0.005) > 0.95
    hand = world.observe().hand
    assert hand.model is world.model and np.allclose(hand.q_target, world.hand.q_target())


def test_a_fixed_cloud_seed_gives_the_same_cloud_on_every_world_seed():
    """The repeats of a benchmark vary the tactile noise, not what is perceived (so not the plan)."""
    from knowexec.world.hand import GraspTableParams, GraspTableWorld, bottle_cylinder

    clouds = []
    for seed, cloud_seed in ((0, None), (1, None), (1, 0)):
        world = GraspTableWorld(GraspTableParams(obj=bottle_cylinder(), seed=seed, cloud_seed=cloud_seed))
        world.perceive()
        clouds.append(world.observe().objects["object"].points)
    assert not (clouds[0].shape == clouds[1].shape and np.allclose(clouds[0], clouds[1]))
    np.testing.assert_array_equal(clouds[2], clouds[0])
