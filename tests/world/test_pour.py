"""Pepper poured into the held object (the supported-weight test of Appendix D Table II and
Appendix E Fig. 17): the grasp table's ``Pour``, set from a task's ``initial_state``, and the
world's account of the end of a run (``outcome``)."""
from __future__ import annotations

import pytest

from knowexec.world.hand import GraspTableParams, GraspTableWorld, HandWorldError, Pour, bottle_cylinder
from knowexec.world.scenes import SCENES, SceneError


def test_the_fill_grows_at_the_rate_from_the_start_until_the_limit():
    pour = Pour(start=1.0, rate=0.01, limit=0.05)
    assert pour.fill(0.5, 0.002) == 0.002                          # not started
    assert pour.fill(2.0, 0.002) == pytest.approx(0.012)           # 1 s at 10 g/s
    assert pour.fill(100.0, 0.002) == pytest.approx(0.05)          # stops at the limit
    assert Pour(limit=0.01).fill(10.0, 0.03) == 0.03               # already past the limit: nothing poured
    with pytest.raises(HandWorldError, match="rate"):
        Pour(rate=-1.0)
    with pytest.raises(HandWorldError, match="every"):
        Pour(every=0.0)


def test_the_world_pours_into_the_body_and_reports_its_weight():
    obj = bottle_cylinder(mass=0.1)
    world = GraspTableWorld(GraspTableParams(obj=obj, pour=Pour(start=0.05, rate=0.02, limit=1.0)))
    hold = world.hold_command(world.observe())
    for _ in range(150):
        world.step(hold)
    # 0.15 s - 0.05 s at 20 g/s = 2 g, applied every 10 ms
    assert world.object.fill_mass == pytest.approx(0.002, abs=2e-4)
    assert world.truth()["object_mass"] == pytest.approx(0.1 + world.object.fill_mass)
    out = world.outcome()
    assert out["held"] is False and out["lifted"] is False          # it stands on the table, untouched
    assert out["mass_kg"] == pytest.approx(0.1 + world.object.fill_mass)
    assert "not held at 102.0 g (100.0 g empty + 2.0 g poured in)" in out["text"]


def test_initial_state_gives_the_pour_and_refuses_what_it_does_not_know():
    scene = SCENES["grasp_table"]
    params = {"bottle": bottle_cylinder()}
    options = scene.state_options({"bottle": {"pour_rate": 0.004, "pour_start": 3.0, "pour_limit": 0.2}}, params)
    assert options == {"pour": Pour(start=3.0, rate=0.004, limit=0.2)}
    with pytest.raises(SceneError, match="pour_rate kg/s"):
        scene.state_options({"bottle": {"position": 0.1}}, params)
    with pytest.raises(SceneError, match="pour_rate kg/s"):
        scene.state_options({"cup": {"pour_rate": 0.1}}, params)
    with pytest.raises(SceneError, match="limit must be a number >= 0"):
        scene.state_options({"bottle": {"pour_limit": -1.0}}, params)
