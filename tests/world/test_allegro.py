"""The Allegro kinematic model: the published offsets at zero, limits, Jacobians, boxes, hand pose."""
from __future__ import annotations

import math
import time

import fcl
import numpy as np
import pytest

from knowexec.world.allegro import FINGERS, HandModelError, allegro_model, hand_pose_for_contacts


@pytest.fixture(scope="module")
def model():
    return allegro_model()


def test_joint_names_and_published_limits(model):
    assert FINGERS == ("index", "middle", "thumb")
    assert model.joint_names[:4] == ("index_j0", "index_j1", "index_j2", "index_j3")
    assert model.joint_names[8] == "thumb_j0"
    finger_lo, finger_hi = [-0.47, -0.196, -0.174, -0.227], [0.47, 1.61, 1.709, 1.618]
    np.testing.assert_array_equal(model.q_lower, finger_lo * 2 + [0.263, -0.105, -0.189, -0.162])
    np.testing.assert_array_equal(model.q_upper, finger_hi * 2 + [1.396, 1.163, 1.644, 1.719])
    assert model.fingertip_radius == 0.014


def test_zero_configuration_puts_fingertips_at_the_published_offsets(model):
    length = 0.0164 + 0.054 + 0.0384 + 0.0267              # J0 -> J1 -> J2 -> J3 -> tip, all along z
    roll = 0.0873
    index = (0.0, 0.0435 + length * math.sin(roll), -0.001542 + length * math.cos(roll))  # Rx(-roll) z
    middle = (0.0, 0.0, 0.0007 + length)
    # thumb: origin + Rz(-pi/2) Ry(-1.65806) (J13 offset + (0, 0, 0.0177 + 0.0514 + 0.0423))
    v = (-0.027, 0.005, 0.0399 + 0.0177 + 0.0514 + 0.0423)
    cp, sp = math.cos(-1.65806), math.sin(-1.65806)
    ry = (cp * v[0] + sp * v[2], v[1], -sp * v[0] + cp * v[2])
    rz = (ry[1], -ry[0], ry[2])                             # Rz(-pi/2): (x, y) -> (y, -x)
    thumb = (-0.0182 + rz[0], 0.019333 + rz[1], -0.045987 + rz[2])
    tips = model.fingertip_positions(np.zeros(12))
    np.testing.assert_allclose(tips, [index, middle, thumb], atol=2e-6)   # 2e-6: -1.5708 vs -pi/2


def test_frames_positions_agree_and_batch_shapes(model):
    rng = np.random.default_rng(1)
    q = rng.uniform(model.q_lower, model.q_upper, (4, 5, 12))
    frames = model.fingertip_frames(q)
    assert frames.shape == (4, 5, 3, 4, 4)
    np.testing.assert_allclose(frames[..., :3, 3], model.fingertip_positions(q), atol=1e-15)
    rot = frames[..., :3, :3]
    np.testing.assert_allclose(rot @ np.swapaxes(rot, -1, -2), np.broadcast_to(np.eye(3), rot.shape), atol=1e-12)
    np.testing.assert_allclose(model.fingertip_positions(q[2, 3]), model.fingertip_positions(q)[2, 3])
    assert model.fingertip_jacobians(q).shape == (4, 5, 3, 3, 4)
    with pytest.raises(HandModelError, match=r"\(\.\.\., 12\)"):
        model.fingertip_positions(np.zeros(11))


def test_jacobians_agree_with_finite_differences(model):
    rng = np.random.default_rng(2)
    eps = 1e-6
    for q in rng.uniform(model.q_lower, model.q_upper, (5, 12)):
        jac = model.fingertip_jacobians(q)
        for f in range(3):
            for j in range(4):
                dq = np.zeros(12)
                dq[4 * f + j] = eps
                fd = (model.fingertip_positions(q + dq) - model.fingertip_positions(q - dq)) / (2 * eps)
                np.testing.assert_allclose(fd[f], jac[f, :, j], atol=1e-8)
                others = [g for g in range(3) if g != f]
                np.testing.assert_allclose(fd[others], 0.0, atol=1e-12)   # a finger moves only its tip


def test_a_large_batch_is_fast(model):
    q = np.random.default_rng(3).uniform(model.q_lower, model.q_upper, (100_000, 12))
    t0 = time.perf_counter()
    model.fingertip_positions(q)
    assert time.perf_counter() - t0 < 0.6


def _boxes_collide(model, q, pairs):
    poses, half = model.link_boxes(q)
    objs = [fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform(p[:3, :3], p[:3, 3])) for p, h in zip(poses, half)]
    return [(int(i), int(j)) for i, j in pairs
            if fcl.collide(objs[i], objs[j], fcl.CollisionRequest(), fcl.CollisionResult())]


def test_link_boxes_and_self_collision_pairs(model):
    poses, half = model.link_boxes(np.zeros(12))
    assert poses.shape == (13, 4, 4) and half.shape == (13, 3)
    np.testing.assert_allclose(half[-1], [0.0204, 0.0565, 0.0475])            # palm 0.0408 x 0.1130 x 0.095
    np.testing.assert_allclose(poses[-1, :3, 3], [-0.0093, 0.0, -0.0475])
    np.testing.assert_allclose(half[5], [0.0098, 0.01375, 0.027])              # middle link 1: 0.054 long
    np.testing.assert_allclose(poses[5, :3, 3], [0.0, 0.0, 0.0007 + 0.0164 + 0.027], atol=1e-12)
    np.testing.assert_array_equal(model.link_finger(), [0] * 4 + [1] * 4 + [2] * 4 + [-1])
    pairs = model.self_collision_pairs()
    fin = model.link_finger()
    assert not np.any(fin[pairs[:, 0]] == fin[pairs[:, 1]])          # no pair within one finger
    # open hands are free of self-collision; index and middle abducted into each other are not
    open_q = np.zeros(12)
    open_q[8] = 0.263
    assert _boxes_collide(model, open_q, pairs) == []
    assert _boxes_collide(model, (model.q_lower + model.q_upper) / 2, pairs) == []
    crossed = open_q.copy()
    crossed[[1, 5]] = 1.0                                              # flexed (abduction acts on a bent finger)
    assert _boxes_collide(model, crossed, pairs) == []
    crossed[0], crossed[4] = -0.47, 0.47                              # index towards middle, middle towards index
    hits = _boxes_collide(model, crossed, pairs)
    assert hits and all(fin[i] == 0 and fin[j] == 1 for i, j in hits)


def test_hand_pose_for_contacts_recovers_a_known_pose(model):
    rng = np.random.default_rng(4)
    q = rng.uniform(model.q_lower, model.q_upper, 12)
    rot, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rot *= np.sign(np.linalg.det(rot))
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, [0.1, -0.2, 0.3]
    centres = model.fingertip_positions(q) @ rot.T + pose[:3, 3]
    normals = rng.normal(size=(3, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    contacts = np.hstack([centres - 0.014 * normals, 2.0 * normals])   # normals need not be unit
    np.testing.assert_allclose(hand_pose_for_contacts(model, q, contacts), pose, atol=1e-12)
    with pytest.raises(HandModelError, match=r"\(3, 6\)"):
        hand_pose_for_contacts(model, q, contacts[:2])


def test_squeeze_configuration_moves_each_fingertip_along_its_direction(model):
    from knowexec.world.allegro import squeeze_configuration

    q = (model.q_lower + model.q_upper) / 2
    d = np.array([[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    moved = model.fingertip_positions(squeeze_configuration(model, q, d, 0.002)) - model.fingertip_positions(q)
    np.testing.assert_allclose(moved, 0.002 * d, atol=5e-5)     # one linear step: second order error


def test_distal_boxes_stop_where_the_fingertip_sphere_begins(model):
    poses, half = model.link_boxes(np.zeros(12))
    tips = model.fingertip_positions(np.zeros(12))
    for f, box in enumerate((3, 7, 11)):
        far_end = poses[box, :3, 3] + poses[box, :3, 2] * half[box, 2]
        assert np.linalg.norm(tips[f] - far_end) == pytest.approx(0.014, abs=1e-12)


def test_self_collision_agrees_with_fcl(model):
    pairs, fin = model.self_collision_pairs(), model.link_finger()

    def fcl_says(q):
        if _boxes_collide(model, q, pairs):
            return True
        poses, half = model.link_boxes(q)
        boxes = [fcl.CollisionObject(fcl.Box(*(2 * h)), fcl.Transform(p[:3, :3], p[:3, 3])) for p, h in zip(poses, half)]
        tips = [fcl.CollisionObject(fcl.Sphere(model.fingertip_radius), fcl.Transform(t))
                for t in model.fingertip_positions(q)]
        hit = lambda a, b: fcl.collide(a, b, fcl.CollisionRequest(), fcl.CollisionResult()) > 0  # noqa: E731
        return (any(hit(tips[f], tips[g]) for f, g in ((0, 1), (0, 2), (1, 2)))
                or any(hit(tips[f], boxes[k]) for f in range(3) for k in range(13) if fin[k] != f))

    q = np.random.default_rng(5).uniform(model.q_lower, model.q_upper, (150, 12))
    mine = model.self_collision(q)
    expected = np.array([fcl_says(x) for x in q])
    assert 0.1 < expected.mean() < 0.9                       # both kinds are in the sample
    np.testing.assert_array_equal(mine, expected)
    assert model.self_collision(q.reshape(3, 50, 12)).shape == (3, 50)
