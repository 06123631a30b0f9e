"""Algorithm 1 (Appendix C, Section V-C): the two-fingertip turn's formulas, the ramp after the
slip, the parameters refused, and on the DART bulb socket: no slip while the thread runs, a
slip when its resistance rises, the bulb home after four ramped turns, and not home when the
stiffness stays constant."""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from knowexec.primitives.base import ParameterError, parameters_from
from knowexec.primitives.bulb_turn import (
    BulbTurn,
    BulbTurnParameters,
    initial_grasp,
    null_space_posture,
    pinch_angle,
    rolling_ratio,
    turning_forces,
)
from knowexec.world.allegro import allegro_model
from knowexec.world.bulb import PINCH_Q, BulbParams, BulbSocketWorld


def test_the_pinch_angle_is_the_turn_about_the_axis_whatever_the_tilt():
    axis = np.array([0.0, 0.0, 1.0])
    u0 = np.array([1.0, 0.0, 0.3])
    for deg in (-50.0, -10.0, 0.0, 25.0, 170.0):
        u = Rotation.from_rotvec(math.radians(deg) * axis).apply(u0) + np.array([0.0, 0.0, 0.2])
        assert pinch_angle(u0, u, axis) == pytest.approx(math.radians(deg), abs=1e-12)


def test_the_turning_forces_give_the_torque_about_the_midpoint_and_no_net_force():
    rng = np.random.default_rng(0)
    axis = np.array([0.0, 0.0, -1.0])
    tips = rng.normal(size=(2, 3)) * 0.05
    f = turning_forces(tips, axis, 0.07)
    mid = tips.mean(axis=0)
    assert np.allclose(f.sum(axis=0), 0.0, atol=1e-12)
    moment = np.cross(tips - mid, f).sum(axis=0)
    assert moment @ axis == pytest.approx(0.07, rel=1e-9)
    assert np.allclose(f @ axis, 0.0, atol=1e-12)                # across the axis only


def test_the_posture_pull_is_in_the_null_space_of_the_fingertip():
    model = allegro_model()
    jac = model.fingertip_jacobians(PINCH_Q)[2]                   # the thumb's (3, 4)
    tau = null_space_posture(jac, np.array([0.3, -0.2, 0.1, 0.4]))
    assert np.linalg.norm(tau) > 0.05                            # it does pull ...
    assert np.allclose(np.linalg.pinv(jac.T) @ tau, 0.0, atol=1e-10)   # ... with no fingertip force


def test_the_initial_grasp_turns_the_pinch_within_the_fingers_reach():
    model = allegro_model()
    axis = np.array([0.0, 0.0, 1.0])
    q = initial_grasp(model, PINCH_Q, axis, math.radians(12.0))
    before, after = model.fingertip_positions(PINCH_Q)[[0, 2]], model.fingertip_positions(q)[[0, 2]]
    assert pinch_angle(before[1] - before[0], after[1] - after[0], axis) == pytest.approx(math.radians(12.0), abs=0.02)
    assert np.linalg.norm(after.mean(axis=0) - before.mean(axis=0)) < 2e-3
    assert np.all(q >= model.q_lower - 1e-12) and np.all(q <= model.q_upper + 1e-12)
    assert np.array_equal(q[4:8], PINCH_Q[4:8])                   # the middle finger stays curled


def test_the_ramp_after_the_slip_is_the_seeds():
    p = BulbTurnParameters(rotational_stiffness=1.0, rotational_stiffness_max=4.0, grasp_stiffness=12.0,
                           grasp_stiffness_step=2.5)
    # Algorithm 1: k_ry = (1 + 0.75 i) 1e-3 N m/deg, K_g = 12 + 2.5 i N/m for i = 1..4
    assert [p.ramp(i) for i in range(5)] == [(1.0, 12.0), (1.75, 14.5), (2.5, 17.0), (3.25, 19.5), (4.0, 22.0)]


@pytest.mark.parametrize("given, field", [
    ({"rotational_stiffness": 0.3, "rotational_stiffness_max": 0.2}, "rotational_stiffness_max"),
    ({"stiffness_frame": "palm"}, "stiffness_frame"),
    ({"turn_axis": [0, 0, 0]}, "turn_axis"),
    ({"rest_fraction": 1.0}, "rest_fraction"),
    ({"reference_steps": -1}, "reference_steps"),
    ({"friction": 0}, "friction"),
])
def test_bad_parameters_are_refused_naming_the_field(given, field):
    with pytest.raises(ParameterError) as info:
        parameters_from(BulbTurnParameters, given)
    assert field in str(info.value)


def test_the_rolling_ratio_is_the_centres_over_the_contacts_radius():
    def tip(centre, point):
        pose = np.eye(4)
        pose[:3, 3] = centre
        return SimpleNamespace(pose=pose, contact=True, contact_point=np.asarray(point, dtype=float))

    obs = SimpleNamespace(hand=SimpleNamespace(fingertips={
        "index": tip((-0.044, 0.0, 0.1), (-0.030, 0.0, 0.1)), "thumb": tip((0.044, 0.0, 0.1), (0.030, 0.0, 0.1))}))
    assert rolling_ratio(obs, np.array([0.0, 0.0, 1.0])) == pytest.approx(44.0 / 30.0)
    obs.hand.fingertips["thumb"].contact = False
    assert rolling_ratio(obs, np.array([0.0, 0.0, 1.0])) is None


# ----------------------------------------------------------------------------- on the DART bulb socket

BULB = BulbParams(start_turns=0.3, break_phase=0.5, seat_torque=0.15, thread_damping=0.03)
ALGORITHM_1 = dict(rotational_stiffness=0.2, rotational_stiffness_max=0.8, grasp_stiffness=50.0,
                   grasp_stiffness_step=35.0, turn_angle=35.0, initial_turn=-12.0, max_turns=12)


def _run(params: BulbTurnParameters, limit: float = 40.0) -> tuple[BulbSocketWorld, BulbTurn, list]:
    world = BulbSocketWorld(bulb=BULB)
    prim = BulbTurn(params)
    obs = world.observe()
    prim.initialise(obs)
    events = []
    while world.t < limit and not (prim.done or prim.gave_up):
        world.step(prim.update(obs))
        obs = world.observe()
        events += [(world.t, world.object.phi, kind, data) for kind, _, data in prim.events()]
    return world, prim, events


def test_algorithm_1_turns_until_the_slip_then_screws_it_home_with_the_ramp():
    world, prim, events = _run(BulbTurnParameters(**ALGORITHM_1))
    slips = [(t, phi) for t, phi, kind, _ in events if kind == "slip"]
    assert slips, "no fingertip slipped"
    phi_slip = slips[0][1]
    assert BULB.break_phase < phi_slip < BULB.break_phase + 0.2   # the thread's rise, not the fingers' reach
    assert prim.done and prim.after_slip == 4
    assert world.object.phi > 0.99                               # 1 deg of the seat or better
    assert [kind for _, _, kind, _ in events].count("stiffness") == 1
    # the same grasp with the stiffness held at k_0: the ramp's grasp gain alone does not screw it in
    world_c, prim_c, _ = _run(BulbTurnParameters(**{**ALGORITHM_1, "rotational_stiffness_max": 0.2}))
    assert prim_c.done and world_c.object.phi < world.object.phi - 0.02


def test_a_stall_starts_the_ramp_only_when_asked():
    """``stall_ratio``: a turn whose pinch turned less than that share of the largest turn so far
    counts as the trigger (an event says so); 0, the seed's Algorithm 1, never does."""
    import math

    with pytest.raises(ValueError, match="stall_ratio"):
        BulbTurnParameters(stall_ratio=1.0)
    for ratio, turned, stalls in ((0.0, 0.01, False), (0.5, 0.1, False), (0.5, 0.04, True)):
        prim = BulbTurn(BulbTurnParameters(stall_ratio=ratio))
        prim._events, prim.turn = [], 13
        prim._turned_most, prim._turned = math.radians(8.4), turned       # rad: the free turns', this one's
        assert prim._stalled() is stalls
        assert [e[0] for e in prim._events] == (["stall"] if stalls else [])
    prim._turned_most = 0.0                                              # no turn before: nothing to compare
    assert prim._stalled() is False
