"""The scene registry."""
from __future__ import annotations

import pytest

from knowexec.world.scenes import build_scene, example_drawer, example_objects, example_tray
from knowexec.world.slide import NO_NOISE, SlideWorld


def test_known_scenes_build_one_slide_world():
    world = build_scene("drawer_cabinet", {"drawer": example_drawer(load=5.0)},
                        noise=NO_NOISE, seed=1, delay_ticks=3)
    assert isinstance(world, SlideWorld)
    assert world.delay_ticks == 3
    assert world.moving_mass == pytest.approx(2.0 + 5.0 + 1.0)
    printer = build_scene("printer", {"tray": example_tray()})
    assert "tray" in printer.observe().objects
    assert isinstance(build_scene("printer"), SlideWorld)          # example objects
    assert set(example_objects("drawer_cabinet")) == {"drawer"}


def test_unknown_scene_names_the_known_ones():
    with pytest.raises(KeyError) as info:
        build_scene("kitchen", {})
    assert "drawer_cabinet" in str(info.value) and "printer" in str(info.value)


def test_wrong_objects_or_options_are_clear_errors():
    with pytest.raises(ValueError, match="needs a 'tray'"):
        build_scene("printer", {"drawer": example_drawer()})
    with pytest.raises(ValueError, match="exactly one object"):
        build_scene("drawer_cabinet", {})
    with pytest.raises(ValueError, match="unknown scene option"):
        build_scene("drawer_cabinet", {"drawer": example_drawer()}, gravity=0.0)
    with pytest.raises(ValueError, match="differs from its name"):
        build_scene("drawer_cabinet", {"cabinet": example_drawer()})


def test_every_scene_builds_worlds_of_its_declared_robots():
    from knowexec.world.scenes import ROBOTS, SCENES

    for scene in SCENES.values():
        for robot in scene.robots:
            assert robot in ROBOTS
            world = scene.build(robot=robot)
            assert world.robot == robot
            assert set(world.trace_columns) >= {"pos_x", "force_x", "cmd_x"}
            assert len(world.trace_values(world.observe(), world.hold_command(world.observe()))) \
                == len(world.trace_columns)
