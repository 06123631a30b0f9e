"""The DART slide: Stribeck stick-slip, limits, delay, sensor noise, speed."""
from __future__ import annotations


import numpy as np
import pytest

from knowexec.world.interface import Command
from knowexec.world.slide import (NO_NOISE, SensorNoise, SlideParams, SlideWorld,
                         closing_contact_friction, stribeck_friction)

DT = 0.001


def drawer(**kw) -> SlideParams:
    base = dict(name="drawer", kind="drawer", mass=2.0, load=0.0, static_friction=8.0,
                coulomb_friction=5.0, viscous=2.0, stribeck_velocity=0.01, travel=0.30)
    base.update(kw)
    return SlideParams(**base)


def push(world: SlideWorld, force: float, seconds: float) -> list[dict[str, float]]:
    cmd = Command(force=world.axis * force)
    out = []
    for _ in range(int(round(seconds / world.dt))):
        world.step(cmd)
        out.append(world.truth())
    return out


def test_below_static_friction_the_slide_sticks():
    world = SlideWorld(drawer(), noise=NO_NOISE, delay_ticks=0)
    trace = push(world, 0.95 * 8.0, 1.0)
    assert abs(trace[-1]["q"]) < 1e-9
    assert abs(trace[-1]["v"]) < 1e-9
    assert trace[-1]["friction_level"] == pytest.approx(8.0)   # static, at rest


def test_above_static_friction_it_breaks_away_then_slides_on_coulomb():
    params = drawer()
    world = SlideWorld(params, noise=NO_NOISE, delay_ticks=0)
    force = 8.3
    trace = push(world, force, 0.5)
    q = np.array([s["q"] for s in trace])
    a = np.array([s["a"] for s in trace])
    level = np.array([s["friction_level"] for s in trace])
    assert q[-1] > 0.01                                  # it moves
    # abrupt start (Figure 1.8): the acceleration grows as friction drops to Coulomb
    moving = np.flatnonzero(np.abs([s["v"] for s in trace]) > 5 * params.stribeck_velocity)
    assert moving.size > 0
    k = moving[0] + 20
    assert a[k] > 5 * a[5]
    assert level[-1] == pytest.approx(params.coulomb_friction, rel=1e-3)
    # sliding: m a = F - F_c - c v (friction acting = -F_c)
    last = trace[-1]
    expected = (force - params.coulomb_friction - params.viscous * last["v"]) / world.moving_mass
    assert last["a"] == pytest.approx(expected, rel=0.02)
    assert last["friction_force"] == pytest.approx(-params.coulomb_friction, rel=1e-3)


def test_stribeck_and_closing_contact_laws():
    assert stribeck_friction(0.0, 8.0, 5.0, 0.01) == pytest.approx(8.0)
    assert stribeck_friction(0.01, 8.0, 5.0, 0.01) == pytest.approx(5.0 + 3.0 / np.e)
    assert stribeck_friction(1.0, 8.0, 5.0, 0.01) == pytest.approx(5.0)
    assert closing_contact_friction(0.0, 6.0, 0.015) == pytest.approx(6.0)
    assert closing_contact_friction(0.0075, 6.0, 0.015) == pytest.approx(3.0)
    assert closing_contact_friction(0.02, 6.0, 0.015) == 0.0


def test_closing_contact_raises_the_breakaway_force_near_closed():
    params = drawer(closing_contact=6.0, closing_contact_zone=0.015)
    world = SlideWorld(params, noise=NO_NOISE, delay_ticks=0)
    assert push(world, 10.0, 0.3)[-1]["q"] < 1e-9      # 10 N < 8 + 6 N at q = 0
    world = SlideWorld(params, noise=NO_NOISE, delay_ticks=0, initial_position=0.1)
    assert push(world, 10.0, 0.3)[-1]["q"] > 0.11      # 10 N > 8 N away from the stop


def test_position_limits_hold():
    world = SlideWorld(drawer(), noise=NO_NOISE, delay_ticks=0)
    trace = push(world, 60.0, 2.0)
    assert max(s["q"] for s in trace) <= 0.30 + 1e-6
    assert trace[-1]["q"] == pytest.approx(0.30, abs=1e-6)
    assert trace[-1]["limit_force"] < 0.0              # the stop pushes back
    trace = push(world, -60.0, 2.0)
    assert min(s["q"] for s in trace) >= -1e-6
    assert trace[-1]["q"] == pytest.approx(0.0, abs=1e-6)


@pytest.mark.parametrize("delay", [0, 1, 2, 5])
def test_delay_is_exactly_delay_ticks(delay):
    world = SlideWorld(drawer(), noise=NO_NOISE, delay_ticks=delay)
    applied = []
    for k in range(12):
        world.step(Command(force=world.axis * float(k + 1)))
        applied.append(world.truth()["applied_force"])
    expected = [0.0] * delay + [float(k + 1) for k in range(12 - delay)]
    assert applied == expected


def test_command_is_projected_on_the_axis_and_positions_are_in_the_world_frame():
    pose = np.array([[0.0, -1.0, 0.0, 0.5], [1.0, 0.0, 0.0, 0.2], [0.0, 0.0, 1.0, 0.3],
                     [0.0, 0.0, 0.0, 1.0]])                # pull direction = world y
    world = SlideWorld(drawer(pose=pose), noise=NO_NOISE, delay_ticks=0)
    np.testing.assert_allclose(world.axis, (0.0, 1.0, 0.0))
    np.testing.assert_allclose(world.origin, (0.5, 0.2, 0.3))
    for _ in range(300):
        world.step(Command(force=np.array([100.0, 20.0, -50.0])))  # only y = 20 N acts
    obs = world.observe()
    q = world.truth()["q"]
    assert q > 0.01
    np.testing.assert_allclose(obs.position, world.origin + q * world.axis, atol=1e-12)
    state = obs.objects["drawer"]
    assert state.joint_position == q
    assert state.joint_velocity == world.truth()["v"]
    np.testing.assert_allclose(state.pose, pose)


def test_gravity_acts_along_a_tilted_slide_but_not_on_the_held_end_effector():
    tilt = np.radians(30.0)                          # the pull direction points downhill
    pose = np.eye(4)
    pose[:3, :3] = [[np.cos(tilt), 0.0, np.sin(tilt)], [0.0, 1.0, 0.0],
                    [-np.sin(tilt), 0.0, np.cos(tilt)]]
    params = drawer(pose=pose, static_friction=0.0, coulomb_friction=0.0, viscous=0.0)
    world = SlideWorld(params, noise=NO_NOISE, ee_mass=1.0)
    trace = push(world, 0.0, 0.1)
    assert trace[-1]["a"] == pytest.approx(9.81 * np.sin(tilt) * 2.0 / 3.0)
    body = world._skeleton.getBodyNode(0).getWorldTransform().translation()
    np.testing.assert_allclose(body, world.observe().position, atol=1e-12)


def test_sensed_force_is_what_the_end_effector_exerts_on_the_handle():
    params = drawer()
    world = SlideWorld(params, noise=NO_NOISE, delay_ticks=0, ee_mass=1.5)
    push(world, 20.0, 0.2)
    obs, truth = world.observe(), world.truth()
    assert obs.force[0] == pytest.approx(20.0 - 1.5 * truth["a"], rel=1e-9)
    # that force moves the slide: (m + load) a = F_handle + friction + viscous
    handle = obs.force[0]
    assert (params.mass + params.load) * truth["a"] == pytest.approx(
        handle + truth["friction_force"] + truth["viscous_force"], rel=1e-6)


def test_noise_has_the_configured_std_and_the_seed_fixes_it():
    noise = SensorNoise(position_std=5e-5, velocity_std=1e-3, force_std=0.2)
    world = SlideWorld(drawer(), noise=noise, seed=7)
    cmd = Command(force=np.zeros(3))
    pos, vel, force = [], [], []
    for _ in range(20000):
        world.step(cmd)                       # at rest: all readings are pure noise
        obs = world.observe()
        pos.append(obs.position - world.origin)
        vel.append(obs.velocity)
        force.append(obs.force)
    for data, std in ((pos, 5e-5), (vel, 1e-3), (force, 0.2)):
        arr = np.asarray(data)
        np.testing.assert_allclose(arr.std(axis=0), std, rtol=0.03)
        np.testing.assert_allclose(arr.mean(axis=0), 0.0, atol=4 * std / np.sqrt(len(arr)))

    def readings(seed: int) -> np.ndarray:
        w = SlideWorld(drawer(), noise=noise, seed=seed)
        out = []
        for k in range(500):
            w.step(Command(force=w.axis * (12.0 if k > 100 else 0.0)))
            o = w.observe()
            out.append(np.concatenate([o.position, o.velocity, o.force]))
        return np.asarray(out)

    np.testing.assert_array_equal(readings(3), readings(3))
    assert not np.array_equal(readings(3), readings(4))


def test_params_are_validated():
    with pytest.raises(ValueError, match="static_friction"):
        drawer(static_friction=2.0, coulomb_friction=5.0)
    with pytest.raises(ValueError, match="orthonormal"):
        drawer(pose=np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="kind"):
        drawer(kind="door")
    with pytest.raises(ValueError, match="initial_position"):
        SlideWorld(drawer(), initial_position=0.5)
    assert drawer() == drawer()                       # frozen, comparable, hashable
    assert hash(drawer()) == hash(drawer())
