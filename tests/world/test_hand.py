"""The Allegro hand in DART (world/allegro_dart.py, world/hand.py): model agreement, joint and palm control,
a cylinder grasped and lifted, no contacts far away, the scene and its trace."""
from __future__ import annotations

import numpy as np
import pytest

from knowexec.world.allegro import allegro_model, hand_pose_for_contacts, squeeze_configuration
from knowexec.world.allegro_dart import HandWorldError, hand_mass
from knowexec.world.hand import GraspTableParams, GraspTableWorld, bottle_cylinder
from knowexec.world.interface import Command
from knowexec.world.scenes import ROBOTS, build_scene

# An opposition grasp of the bottle cylinder (r 35 mm, h 0.2 m) standing at the origin:
# index and middle on its -x side 44 mm apart in height, the thumb on its +x side. The
# configuration was found once by least squares on the fingertip centres (contacts pushed
# out by r = 14 mm) with the links kept 4 mm off the cylinder, and is free of self-collision.
GRASP_Q = np.array([-0.113, 0.496, 0.67, 0.676, 0.01, 0.686, 0.712, 0.659, 0.78, 0.624, 0.555, 0.722])
GRASP_CONTACTS = np.array([[-0.035, 0.0, 0.142, -1.0, 0.0, 0.0],     # index
                           [-0.035, 0.0, 0.098, -1.0, 0.0, 0.0],     # middle
                           [0.035, 0.0, 0.130, 1.0, 0.0, 0.0]])      # thumb


@pytest.fixture(scope="module")
def model():
    return allegro_model()


def _world(**kwargs) -> GraspTableWorld:
    return GraspTableWorld(GraspTableParams(obj=bottle_cylinder(), **kwargs))


def test_the_dart_hand_and_the_model_agree_on_the_fingertips(model):
    world = _world()
    for q in np.random.default_rng(0).uniform(model.q_lower, model.q_upper, (6, 12)):
        world.hand.reset(q)
        expected = world.hand.palm_pose() @ model.fingertip_frames(q)
        np.testing.assert_allclose(world.hand.fingertip_poses(), expected, atol=1e-9)
    assert hand_mass() == pytest.approx(1.08, abs=0.005)     # the Allegro's published weight


def test_the_hand_holds_a_commanded_configuration(model):
    world = _world()
    q_target = (model.q_lower + model.q_upper) / 2
    palm = world.hand.palm_pose()
    cmd = Command(hand_q=q_target)
    for _ in range(500):
        world.step(cmd)
    held = []
    for _ in range(300):                                    # and keeps it (gravity compensated)
        world.step(Command())
        held.append(world.hand.q)
    assert np.abs(np.array(held) - q_target).max() < 5e-3   # rad; joint friction 0.002 N m over kp 3
    np.testing.assert_allclose(world.hand.palm_pose(), palm, atol=1e-9)
    obs = world.observe()
    assert not any(tip.contact for tip in obs.hand.fingertips.values())


def test_torque_control_turns_the_joint_it_drives(model):
    world = _world()
    q0 = world.hand.q
    tau = np.zeros(12)
    tau[5] = 0.02                                           # middle flexion J1
    for _ in range(100):
        world.step(Command(hand_torques=tau))
    moved = world.hand.q - q0
    assert moved[5] > 0.1
    assert np.abs(np.delete(moved, [5, 6, 7])).max() < 1e-3  # other fingers stay (the middle's distal links swing)


def test_the_palm_goes_to_its_commanded_pose():
    world = _world()
    target = world.hand.palm_pose()
    target[:3, 3] += (0.05, -0.03, 0.02)
    c, s = np.cos(0.3), np.sin(0.3)
    target[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ target[:3, :3]
    for _ in range(600):
        world.step(Command(hand_pose=target))
    np.testing.assert_allclose(world.hand.palm_pose(), target, atol=1e-4)


def test_a_hand_far_from_the_object_reports_no_contacts():
    world = _world()
    for _ in range(200):
        world.step(Command(hand_q=world.hand.q))
    obs = world.observe()
    for tip in obs.hand.fingertips.values():
        assert tip.contact is False
        np.testing.assert_array_equal(tip.force, 0.0)
    assert world.hand_contacts() == []
    assert obs.objects["object"].pose[2, 3] == pytest.approx(0.0, abs=1e-4)   # standing on the table


def test_a_closed_grasp_holds_the_cylinder_when_the_palm_lifts(model):
    palm = hand_pose_for_contacts(model, GRASP_Q, GRASP_CONTACTS)
    world = _world(palm_pose=palm, q0=tuple(GRASP_Q))
    world.step(Command(hand_q=GRASP_Q))
    assert {h for h, _ in world.hand_contacts()} <= {"allegro_index_tip", "allegro_middle_tip", "allegro_thumb_tip"}
    inward = -GRASP_CONTACTS[:, 3:] @ palm[:3, :3]          # minus the normals, palm frame
    close = squeeze_configuration(model, GRASP_Q, inward, 0.02)
    for _ in range(300):
        world.step(Command(hand_q=close))
    obs = world.observe()
    for name, tip in obs.hand.fingertips.items():
        assert tip.contact, name
        assert np.linalg.norm(tip.force) > 1.0, name
    assert world.hand_contacts() and all(h.endswith("_tip") for h, _ in world.hand_contacts())
    z0 = obs.objects["object"].pose[2, 3]
    lift = palm.copy()
    lift[2, 3] += 0.05
    heights = []
    for _ in range(1000):
        world.step(Command(hand_pose=lift))
        heights.append(world.object.pose()[2, 3] - z0)
    assert heights[-1] > 0.04
    assert abs(heights[-1] - heights[300]) < 0.005          # no slipping out over the second
    obs = world.observe()
    assert all(tip.contact for tip in obs.hand.fingertips.values())
    # held at rest by the fingertips alone: their forces carry the object's weight
    assert world.hand_contacts() and all(h.endswith("_tip") for h, _ in world.hand_contacts())
    weight = 0.3 * 9.81
    assert sum(tip.force[2] for tip in obs.hand.fingertips.values()) == pytest.approx(-weight, rel=0.05)
    assert obs.force[2] == pytest.approx(weight, rel=0.05)      # the hand's force on the object


def test_fill_mass_changes_the_object_body():
    world = _world()
    assert world.truth()["object_mass"] == pytest.approx(0.3)
    world.set_fill_mass(0.2)
    assert world.object.body.getMass() == pytest.approx(0.5)
    assert world.truth()["object_mass"] == pytest.approx(0.5)
    with pytest.raises(HandWorldError, match="fill mass"):
        world.set_fill_mass(-1.0)


def test_bad_commands_are_clear_errors():
    world = _world()
    with pytest.raises(HandWorldError, match=r"Command\.hand_q"):
        world.step(Command(hand_q=np.zeros(11)))
    with pytest.raises(HandWorldError, match="joint_torques"):
        world.step(Command(joint_torques=np.zeros(7)))
    with pytest.raises(ValueError, match=r"Command\.hand_pose"):
        world.step(Command(hand_pose=np.zeros((4, 4))))


def test_the_scene_builds_the_hand_world_and_its_trace_rows_fit():
    assert ROBOTS["allegro"].accepts == "hand_joints"
    world = build_scene("grasp_table", robot="allegro", seed=3)
    assert world.robot == "allegro"
    obs = world.observe()
    cmd = world.hold_command(obs)
    world.step(cmd)
    obs = world.observe()
    assert len(world.trace_values(obs, cmd)) == len(world.trace_columns)
    columns = set(world.trace_columns)
    for panel in world.plot_panels:
        assert {c for c, _ in panel.series} <= columns
    assert set(obs.hand.fingertips) == {"index", "middle", "thumb"}
    with pytest.raises(ValueError, match="GraspObject"):
        build_scene("grasp_table", {"object": "bottle"}, robot="allegro")


def test_an_object_of_box_and_convex_pieces_rests_on_the_table():
    import trimesh

    from knowexec.world.objects import CollisionPiece, GraspObject

    lower = trimesh.creation.box((0.06, 0.08, 0.06))
    lower.apply_translation((0.0, 0.0, 0.03))
    upper = trimesh.creation.icosphere(subdivisions=1, radius=0.03)
    upper.apply_translation((0.0, 0.0, 0.085))
    mesh = trimesh.util.concatenate([lower, upper])
    box_pose = np.eye(4)
    box_pose[2, 3] = 0.03
    obj = GraspObject("box_and_ball", mesh.convex_hull,
                      (CollisionPiece("box", (0.06, 0.08, 0.06), box_pose),
                       CollisionPiece("convex", (), np.eye(4), upper)), mass=0.2)
    start = np.eye(4)
    start[2, 3] = 0.01                                   # dropped from 1 cm
    world = GraspTableWorld(GraspTableParams(obj=obj, object_pose=start))
    for _ in range(600):
        world.step(Command())
    pose = world.object.pose()
    assert pose[2, 3] == pytest.approx(0.0, abs=5e-4)   # the box's bottom on the table
    np.testing.assert_allclose(pose[:2, 3], 0.0, atol=1e-3)
    ball = world.object.body.getShapeNode(1).getShape()
    assert ball.getBoundingBox().computeFullExtents()[2] == pytest.approx(upper.extents[2], rel=1e-6)


def test_try_grasp_reports_a_holding_grasp_and_a_colliding_one():
    from knowexec.world.hand import try_grasp

    good = try_grasp(bottle_cylinder(), GRASP_Q, GRASP_CONTACTS, lift_steps=600)
    assert good.collision_free and all(good.contacts) and good.holds
    assert good.lifted > 0.04
    sunk = GRASP_CONTACTS.copy()
    sunk[:, :3] -= 0.02 * sunk[:, 3:]                       # contacts 2 cm inside the surface
    bad = try_grasp(bottle_cylinder(), GRASP_Q, sunk, close_steps=50, lift_steps=50)
    assert not bad.collision_free and not bad.holds
    assert any(o.startswith("object") for _, o in bad.collisions)
    shifted = GRASP_CONTACTS.copy()
    shifted[:, 0] -= 0.004                                  # the hand 4 mm towards -x: the thumb 4 mm in
    thumb_in = try_grasp(bottle_cylinder(), GRASP_Q, shifted, close_steps=1, lift_steps=1)
    assert thumb_in.collisions == (("allegro_thumb_tip", "object_piece0"),)
    assert try_grasp(bottle_cylinder(), GRASP_Q, shifted, close_steps=1, lift_steps=1,
                     max_tip_depth=0.01).collision_free


def test_a_hand_mounted_on_the_lwr_moves_with_its_flange(model):
    import dartpy as dart

    from knowexec.world.arm import ArmParams, LwrArm
    from knowexec.world.allegro_dart import AllegroHand

    world = dart.simulation.World()
    world.setTimeStep(0.001)
    world.setGravity([0.0, 0.0, -9.81])
    arm = LwrArm(world, ArmParams())
    offset = np.eye(4)
    offset[2, 3] = 0.05                                     # the palm 5 cm beyond the tool body
    hand = AllegroHand(world, model, mount=arm.tool_body, mount_offset=offset)
    hand.blacklist_in(world.getConstraintSolver().getCollisionOption().collisionFilter)
    q_target = (model.q_lower + model.q_upper) / 2
    hand.command(Command(hand_q=q_target))
    tau = np.zeros(7)
    tau[0] = 5.0                                            # turn the arm about A1
    for _ in range(300):
        arm.apply_torques(np.asarray(arm.skeleton.getGravityForces()) + tau)
        hand.before_step()
        world.step()
    flange = np.asarray(arm.tool_body.getWorldTransform().matrix())
    assert abs(arm.q[0]) > 0.05                              # the arm moved
    np.testing.assert_allclose(hand.palm_pose(), flange @ offset, atol=1e-3)
    assert np.abs(hand.q - q_target).max() < 0.02            # the fingers still at their targets


def test_the_set_point_moves_at_the_joint_speed(model):
    from knowexec.world.allegro_dart import HandParams

    world = _world(hand=HandParams(joint_speed=2.0))
    q0 = world.hand.q
    target = q0.copy()
    target[1] = 1.5                                         # index J1: 1.5 rad away
    for _ in range(250):
        world.step(Command(hand_q=target))
    assert world.hand.q[1] == pytest.approx(0.5, abs=0.05)  # 2 rad/s for 0.25 s, lagging a little
    with pytest.raises(HandWorldError, match="joint_speed"):
        _world(hand=HandParams(joint_speed=0.0))
