"""The dough table: the arm, the dough coupled to the pin, and the calibrated camera."""
import numpy as np
import pytest

from knowexec.primitives.cartesian_impedance import CartesianImpedance, ImpedanceGains
from knowexec.world.dough_table import DoughTableParams, DoughTableWorld, pin_pose
from knowexec.world.interface import Command
from knowexec.world.scenes import build_scene


@pytest.fixture(scope="module")
def world():
    return DoughTableWorld(DoughTableParams(seed=2))


def test_the_arm_starts_at_home_with_the_pin_level(world):
    pose = world.arm.tool_pose()
    assert np.allclose(pose[:3, 3], world.params.home, atol=1e-3)
    assert abs(pose[2, 1]) < 1e-3                                    # the pin's axis is horizontal
    assert pose[2, 2] < -0.999                                       # tool z points down


def test_the_camera_sees_the_dough_the_model_has(world):
    percept = world.look()
    truth = world.dough.area()
    assert percept.area == pytest.approx(truth, rel=0.03)
    centroid, _, axes = world.dough.principal_axes()
    assert np.allclose(percept.centroid[:2], centroid, atol=2e-3)
    obs = world.observe()
    assert obs.objects["dough"].area == percept.area                # the last look travels in the observation
    assert np.allclose(obs.objects["dough"].pose, percept.frame)


def test_pressing_the_dough_with_the_impedance_controller_flattens_it_at_constant_volume():
    world = DoughTableWorld(DoughTableParams(seed=5))
    volume0, area0 = world.dough.volume(), world.dough.area()
    top = world.dough.max_height()
    x, y = world.params.dough_xy
    ctrl = CartesianImpedance(ImpedanceGains(translational=(1500.0, 1500.0, 0.0), rotational=100.0))
    ctrl.set_target(pin_pose(np.array([x, y - 0.04, top + 0.05]), np.array([1.0, 0.0])))
    fz = []
    for k in range(6000):
        obs = world.observe()
        if k == 1500:   # above the dough: now push down 35 N with a soft z and roll along +y
            ctrl.set_feedforward(np.array([0.0, 0.0, -35.0, 0.0, 0.0, 0.0]))
        if k >= 1500:
            ctrl.set_target(pin_pose(np.array([x, y - 0.04 + 0.08 * min(1.0, (k - 1500) / 3000),
                                               top + 0.05]), np.array([1.0, 0.0])))
        world.step(Command(joint_torques=ctrl.torques(obs.arm)))
        fz.append(world.contact.force[2])
    assert max(fz[:1500]) == 0.0                                     # no contact in the air
    assert np.median(fz[3000:]) > 20.0                               # the dough carries the push
    assert world.dough.volume() == pytest.approx(volume0, rel=1e-9)
    assert world.dough.area() > 1.1 * area0
    obs = world.observe()
    assert obs.force[2] < -20.0                                      # the tool pushes down (sensed)


def test_a_command_without_joint_torques_is_refused(world):
    with pytest.raises(ValueError, match="joint_torques"):
        world.step(Command(force=np.zeros(3)))


def test_the_scene_builds_from_its_name():
    w = build_scene("dough_table")
    assert isinstance(w, DoughTableWorld)
    with pytest.raises(ValueError, match="no robot 'point'"):
        build_scene("dough_table", robot="point")
