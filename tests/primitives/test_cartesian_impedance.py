"""Cartesian impedance on the simulated LWR: tracking, compliance, frames, null space."""
from __future__ import annotations

import math

import numpy as np
import pytest

from knowexec.primitives.cartesian_impedance import (
    CartesianImpedance,
    ImpedanceGains,
    rotation_error,
)
from knowexec.world.arm import ArmParams, ArmWorld
from knowexec.world.interface import Command

STIFF = {"translational": 2000.0, "rotational": 150.0}


def make_world() -> ArmWorld:
    return ArmWorld(ArmParams(ft_force_std=0.05, ft_torque_std=0.002, seed=3))


def run(world: ArmWorld, ctrl: CartesianImpedance, seconds: float,
        each_tick=None) -> tuple[np.ndarray, np.ndarray]:
    """Close the loop for ``seconds``; TCP positions and joint angles of every tick."""
    ps, qs = [], []
    for _ in range(round(seconds / world.dt)):
        obs = world.observe()
        if each_tick is not None:
            each_tick(world.t, ctrl)
        world.step(Command(joint_torques=ctrl.torques(obs.arm)))
        ps.append(obs.position)
        qs.append(obs.arm.q)
    return np.array(ps), np.array(qs)


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def test_rotation_error_is_the_axis_angle_of_rd_rt():
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(0)
    rots = Rotation.random(20, random_state=1).as_matrix()
    for r in rots:
        for angle in (1e-7, 0.3, 2.0, math.pi - 1e-3, math.pi):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            rd = Rotation.from_rotvec(angle * axis).as_matrix() @ r
            err = rotation_error(rd, r)
            np.testing.assert_allclose(Rotation.from_rotvec(err).as_matrix(), rd @ r.T,
                                       atol=1e-7)
            assert np.linalg.norm(err) == pytest.approx(angle, abs=1e-7)


def test_stiff_axes_track_a_5cm_step_within_2mm():
    world = make_world()
    ctrl = CartesianImpedance(ImpedanceGains(**STIFF))
    start = world.arm.tool_pose()
    target = start.copy()
    target[:3, 3] += [0.05, 0.0, 0.0]
    ctrl.set_target(target)
    ps, _ = run(world, ctrl, 1.5)
    assert np.linalg.norm(ps[-1] - target[:3, 3]) < 2e-3
    assert ps[:, 0].max() - target[0, 3] < 0.1 * 0.05          # zeta = 0.7: little overshoot
    assert np.max(np.abs(ps[:, 1:] - start[1:3, 3])) < 5e-3     # the other axes held
    err = ctrl.error(world.observe().arm)
    assert np.linalg.norm(err[3:]) < 1e-2                        # and the orientation


def test_stiff_axes_track_a_slow_circle():
    world = make_world()
    ctrl = CartesianImpedance(ImpedanceGains(**STIFF))
    start = world.arm.tool_pose()
    centre, radius, omega = start[:3, 3] - [0.05, 0, 0], 0.05, 2 * math.pi / 3.0

    def follow(t: float, c: CartesianImpedance) -> None:
        pose = start.copy()
        pose[:3, 3] = centre + radius * np.array([math.cos(omega * t), math.sin(omega * t), 0])
        twist = np.zeros(6)
        twist[:3] = radius * omega * np.array([-math.sin(omega * t), math.cos(omega * t), 0])
        c.set_target(pose, twist)

    ps, _ = run(world, ctrl, 3.0, follow)
    t = np.arange(len(ps)) * world.dt
    ref = centre + radius * np.stack([np.cos(omega * t), np.sin(omega * t), 0 * t], axis=1)
    err = np.linalg.norm(ps - ref, axis=1)
    assert err.max() < 3e-3
    assert np.sqrt(np.mean(err[500:] ** 2)) < 1.5e-3


def test_a_soft_axis_complies_as_force_over_stiffness():
    world = make_world()
    ctrl = CartesianImpedance(ImpedanceGains(translational=(500.0, 2000.0, 2000.0),
                                             rotational=150.0))
    p0 = world.arm.tool_pose()[:3, 3]
    world.set_external_wrench([10.0, 0, 0, 0, 0, 0])
    ps, _ = run(world, ctrl, 2.0)
    d = ps[-1] - p0
    assert d[0] == pytest.approx(10.0 / 500.0, rel=0.1)
    assert np.max(np.abs(ps[:, 1:] - p0[1:])) < 1e-3
    assert world.observe().force[0] == pytest.approx(-10.0, abs=0.5)   # tool pushes back


def test_compliance_follows_a_rotated_stiffness_frame():
    """K = R diag(k) R^T: a world-x force on a frame turned 45 deg moves x and y."""
    world = make_world()
    frame = rot_z(math.pi / 4)
    k = np.array([400.0, 4000.0, 4000.0])
    ctrl = CartesianImpedance(ImpedanceGains(translational=k, rotational=150.0, frame=frame))
    p0 = world.arm.tool_pose()[:3, 3]
    force = np.array([8.0, 0.0, 0.0])
    world.set_external_wrench(np.concatenate((force, np.zeros(3))))
    ps, _ = run(world, ctrl, 2.0)
    expect = frame @ np.diag(1.0 / k) @ frame.T @ force
    np.testing.assert_allclose(ps[-1] - p0, expect, atol=0.05 * np.linalg.norm(expect))
    assert (ps[-1] - p0)[1] > 0.003                             # pulled off the force line


def test_a_soft_rotational_axis_complies_to_a_torque():
    world = make_world()
    ctrl = CartesianImpedance(ImpedanceGains(translational=2000.0, rotational=(150, 150, 40)))
    r0 = world.arm.tool_pose()[:3, :3]
    world.set_external_wrench([0, 0, 0, 0, 0, 0.8])
    run(world, ctrl, 2.0)
    rot = rotation_error(world.arm.tool_pose()[:3, :3], r0)
    assert rot[2] == pytest.approx(0.8 / 40.0, rel=0.1)
    assert np.max(np.abs(rot[:2])) < 1e-3


def test_zero_stiffness_and_a_feedforward_force_moves_along_that_axis_only():
    world = make_world()
    ctrl = CartesianImpedance(ImpedanceGains(translational=(2000.0, 2000.0, 0.0),
                                             rotational=150.0))
    p0 = world.arm.tool_pose()[:3, 3]
    ctrl.set_feedforward([0, 0, -5.0, 0, 0, 0])
    ps, _ = run(world, ctrl, 0.4)
    dz = ps[:, 2] - p0[2]
    assert dz[-1] < -0.02                                        # pressed down a lot
    assert np.all(np.diff(dz[10:]) < 0)                          # and still moving
    assert np.max(np.abs(ps[:, :2] - p0[:2])) < 1e-3             # x, y hold


def test_stiffness_changed_at_run_time_takes_effect():
    world = make_world()
    ctrl = CartesianImpedance(ImpedanceGains(translational=(500.0, 2000.0, 2000.0),
                                             rotational=150.0))
    p0 = world.arm.tool_pose()[:3, 3]
    world.set_external_wrench([10.0, 0, 0, 0, 0, 0])
    soft, _ = run(world, ctrl, 1.5)
    ctrl.set_stiffness(translational=(2500.0, 2000.0, 2000.0))
    stiff, _ = run(world, ctrl, 1.5)
    assert soft[-1, 0] - p0[0] == pytest.approx(0.02, rel=0.1)
    assert stiff[-1, 0] - p0[0] == pytest.approx(0.004, rel=0.1)


def test_null_space_posture_moves_the_elbow_not_the_tcp():
    world = make_world()
    q0 = world.arm.q.copy()
    ctrl = CartesianImpedance(ImpedanceGains(**STIFF))     # K_n = 10, D_n = 5
    p0 = world.arm.tool_pose()[:3, 3]
    q_null = q0.copy()
    q_null[0] += 0.3                       # swing the elbow sideways (A1 and A3 redundancy)
    q_null[2] -= 0.3
    ctrl.set_null_posture(q_null)
    ps, qs = run(world, ctrl, 2.0)
    assert np.max(np.linalg.norm(ps - p0, axis=1)) < 1e-3
    assert np.abs(qs[-1, 2] - q0[2]) > 0.1                       # the posture did move
    assert np.linalg.norm(ctrl.error(world.observe().arm)[3:]) < 1e-2


def test_without_a_target_it_holds_the_first_pose():
    world = make_world()
    ctrl = CartesianImpedance()
    p0 = world.arm.tool_pose()[:3, 3]
    world.set_external_wrench([0, 0, -20.0, 0, 0, 0])
    ps, _ = run(world, ctrl, 1.0)
    assert ps[-1, 2] - p0[2] == pytest.approx(-20.0 / 2000.0, rel=0.1)
    np.testing.assert_allclose(ctrl.target[:3, 3], p0)


def test_explicit_damping_is_used_and_bad_gains_are_refused():
    g = ImpedanceGains(damping=[50, 50, 50, 2, 2, 2])
    assert g.damping == (50.0, 50.0, 50.0, 2.0, 2.0, 2.0)
    world = make_world()
    ctrl = CartesianImpedance(g)
    target = world.arm.tool_pose()
    target[:3, 3] += [0, 0.03, 0]
    ctrl.set_target(target)
    ps, _ = run(world, ctrl, 1.5)
    assert np.linalg.norm(ps[-1] - target[:3, 3]) < 2e-3
    with pytest.raises(ValueError, match="translational stiffness"):
        ImpedanceGains(translational=(-1.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="stiffness frame"):
        ImpedanceGains(frame=np.diag([1.0, 1.0, -1.0]))
