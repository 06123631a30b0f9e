"""The simulated teacher demonstrates one rolling sequence like the seed's human (Section 2.1)."""
import dataclasses

import numpy as np
import pytest

from knowexec.world.dough_table import DoughTableParams, DoughTableWorld
from knowexec.world.teacher import CHANNELS, PHASES, Teacher, TeacherParams, min_jerk, rpy

ONE_ROLL = TeacherParams(max_rolls=1)


def _demonstrate(seed: int, params: TeacherParams = ONE_ROLL):
    world = DoughTableWorld(DoughTableParams(seed=seed))
    before = world.look()
    rec = Teacher(params, seed=seed).demonstrate(world)
    return world, before, rec


@pytest.fixture(scope="module")
def one_roll():
    return _demonstrate(3)


def test_the_recording_holds_the_twelve_variables_at_the_recording_rate(one_roll):
    _, _, rec = one_roll
    assert rec.data.shape == (len(rec.t), len(CHANNELS)) == (len(rec.t), 12)
    steps = np.diff(rec.t)
    assert np.allclose(steps, 1.0 / ONE_ROLL.record_rate_hz, atol=1e-9)
    assert np.all(np.isfinite(rec.data))
    assert np.max(np.abs(np.diff(rec.data[:, 3:6], axis=0))) < 0.5   # angles unwrapped: no 2 pi jumps


def test_the_phases_are_reach_roll_back_in_order_and_tile_the_recording(one_roll):
    _, _, rec = one_roll
    assert [lab.phase for lab in rec.labels] == list(PHASES)
    assert rec.labels[0].t_start == pytest.approx(0.0)
    for a, b in zip(rec.labels, rec.labels[1:]):
        assert a.t_end == pytest.approx(b.t_start)
        assert a.t_end > a.t_start
    assert rec.labels[-1].t_end == pytest.approx(rec.t[-1], abs=0.02)


def test_the_reach_ends_in_contact_and_the_roll_presses(one_roll):
    _, _, rec = one_roll
    reach, roll, back = rec.labels
    fz = rec.data[:, CHANNELS.index("fz")]
    in_reach = (rec.t > reach.t_start + 0.2) & (rec.t < reach.t_end - 0.5)
    assert np.max(np.abs(fz[in_reach])) < 1.0                        # free motion: noise only
    end_of_reach = np.argmin(np.abs(rec.t - reach.t_end))
    assert fz[end_of_reach] > ONE_ROLL.contact_force - 0.5            # the pin touches the dough
    in_roll = (rec.t > roll.t_start + 0.3) & (rec.t < roll.t_end - 0.3)
    assert np.median(fz[in_roll]) > 10.0                              # the dough pushes back on the pin
    after = rec.t > back.t_start + 1.0
    assert np.max(np.abs(fz[after])) < 1.0                           # lifted off


def test_the_roll_goes_along_the_second_principal_direction_with_the_pin_along_the_first(one_roll):
    _, before, rec = one_roll
    roll = rec.labels[1]
    i0, i1 = (np.argmin(np.abs(rec.t - t)) for t in (roll.t_start, roll.t_end))
    motion = rec.data[i1, :2] - rec.data[i0, :2]
    motion /= np.linalg.norm(motion)
    pc2 = before.axes[:, 1]
    assert abs(motion @ pc2) > np.cos(np.radians(15))
    yaw = rec.data[(i0 + i1) // 2, CHANNELS.index("yaw")]
    pin_axis = np.array([-np.sin(yaw), np.cos(yaw)])                  # tool y of R = Rz(yaw) Rx(pi)
    assert abs(pin_axis @ before.axes[:, 0]) > np.cos(np.radians(15))


def test_rolling_flattens_the_dough_and_keeps_its_volume(one_roll):
    world, before, rec = one_roll
    assert rec.areas[0] > 1.2 * before.area
    assert abs(rec.true_volume[1] / rec.true_volume[0] - 1.0) < 1e-9
    assert [im.label for im in rec.images] == ["begin", "end"]
    assert rec.images[0].pixels.shape == (world.camera.height, world.camera.width, 3)
    assert abs(rec.images[-1].area - world.dough.area()) < 0.03 * world.dough.area()   # the camera sees it


def test_same_seed_same_demonstration_other_seed_another(one_roll):
    _, _, rec = one_roll
    _, _, again = _demonstrate(3)
    np.testing.assert_array_equal(rec.data, again.data)
    _, _, other = _demonstrate(4)
    n = min(len(rec.t), len(other.t))
    assert np.max(np.abs(rec.data[:n, :3] - other.data[:n, :3])) > 0.005   # human-like variability


def test_teacher_parameters_are_checked():
    with pytest.raises(ValueError, match="roll_speed"):
        dataclasses.replace(TeacherParams(), roll_speed=0.0)
    with pytest.raises(ValueError, match="max_rolls"):
        TeacherParams(max_rolls=0)


def test_min_jerk_and_rpy():
    assert min_jerk(0.0) == 0.0 and min_jerk(1.0) == 1.0 and min_jerk(0.5) == pytest.approx(0.5)
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    assert rpy(r) == pytest.approx((0.0, 0.0, np.pi / 2))
