"""The bulb in its threaded socket (world/bulb.py) and the bulb_socket scene: the screw
advances pitch x turns, the thread's resistance follows its law (flat, then rising after
phi 0.8), the seat stops it, it unscrews, the hand's fingertips touch the globe, the
friction ratio of the slip test; the free bulb's fingertip contacts stay in DART's friction
pyramid, a twist through them turns the bulb below 2 mu N r and slips above it, and the
socket's springs keep the axis on the socket's under a side push."""
from __future__ import annotations

import math

import numpy as np
import pytest

from knowexec.world.allegro import allegro_model, squeeze_configuration
from knowexec.world.bulb import (
    PINCH_Q,
    BulbError,
    BulbParams,
    BulbSocketWorld,
    bulb_object,
    fingertip_contact_forces,
    friction_ratio,
    resistance_torque,
)
from knowexec.world.interface import Command
from knowexec.world.scenes import SceneError, build_scene

BULB = BulbParams()


@pytest.fixture(scope="module")
def world() -> BulbSocketWorld:
    return BulbSocketWorld(bulb=BULB)


def _turn(world: BulbSocketWorld, torque: float, steps: int) -> list[float]:
    """Apply ``torque`` N m screwing in (clockwise seen from above: about -z) for ``steps``; phi each step."""
    world.set_external_wrench(torque=(0.0, 0.0, -torque))
    phis = []
    for _ in range(steps):
        world.step(Command())
        phis.append(world.object.phi)
    world.set_external_wrench()
    return phis


def _breakaway(world: BulbSocketWorld, phi: float, rate: float = 0.02) -> float:
    """The torque (N m) of a slow ramp (``rate`` N m/s) at which the bulb starts turning from ``phi``."""
    world.object.set_angle(phi * BULB.home_angle)
    start = world.object.angle
    for k in range(1, 20_000):
        torque = rate * k * world.dt
        world.set_external_wrench(torque=(0.0, 0.0, -torque))
        world.step(Command())
        if world.object.angle - start > 1e-3:
            world.set_external_wrench()
            return torque
    raise AssertionError(f"the bulb did not turn from phi {phi}")


def test_the_bulb_is_an_e27_a60_of_30_g():
    obj = bulb_object(BULB)
    assert obj.mesh.is_watertight
    lo, hi = obj.mesh.bounds
    np.testing.assert_allclose(hi - lo, [0.060, 0.060, 0.105], atol=1e-4)
    assert obj.mass == pytest.approx(0.030) and obj.friction == pytest.approx(0.9)
    assert [p.shape for p in obj.collision] == ["cylinder", "convex", "sphere"]
    assert obj.collision[2].size == (0.030,)


def test_a_torque_screws_it_home_pitch_times_turns_and_the_seat_stops_it(world):
    world.object.set_angle(0.0)
    z0 = world.object.pose()[2, 3]
    phis = _turn(world, 0.3, 2500)                           # well over the seat's 0.12 N m
    assert phis[0] < 0.01 and phis[-1] == 1.0
    assert np.all(np.diff(phis) >= -1e-9)                    # phi goes 0 -> 1
    assert world.object.home()
    advance = z0 - world.object.pose()[2, 3]
    assert advance == pytest.approx(BULB.pitch * BULB.start_turns, rel=0.05)   # 6.3 mm
    assert world.object.angle == pytest.approx(BULB.home_angle, abs=1e-3)
    _turn(world, 0.3, 300)                                   # pushed on: the seat holds
    assert world.object.angle == pytest.approx(BULB.home_angle, abs=1e-3)
    assert world.truth()["bulb_home"] == 1.0 and world.outcome()["home"] is True


def test_the_resistance_is_flat_then_rises_toward_the_seat(world):
    assert resistance_torque(0.0) == pytest.approx(0.02) and resistance_torque(0.8) == pytest.approx(0.02)
    assert resistance_torque(0.9) == pytest.approx(0.07) and resistance_torque(1.0) == pytest.approx(0.12)
    low = _breakaway(world, 0.0)
    assert low == pytest.approx(BULB.friction_torque, rel=0.05)           # the ramp starts it at the friction level
    assert _breakaway(world, 0.5) == pytest.approx(low, rel=0.05)
    high = _breakaway(world, 0.9)
    assert high == pytest.approx(resistance_torque(0.9, BULB), rel=0.05)  # 3.5 times as much near home
    assert high > 3.0 * low


def test_a_torque_the_other_way_unscrews_it(world):
    world.object.set_angle(0.5 * BULB.home_angle)
    z0 = world.object.pose()[2, 3]
    world.set_external_wrench(torque=(0.0, 0.0, 0.05))       # counterclockwise seen from above
    for _ in range(500):
        world.step(Command())
    world.set_external_wrench()
    turned = world.object.angle - 0.5 * BULB.home_angle
    assert turned < -1.0                                     # rad, out
    assert world.object.pose()[2, 3] - z0 == pytest.approx(-turned * BULB.pitch / (2 * math.pi), rel=1e-3)
    assert world.object.phi < 0.5
    for _ in range(300):                                     # let go: the thread holds it where it is
        world.step(Command())
    assert world.object.angular_velocity == pytest.approx(0.0, abs=1e-6)


def test_index_and_thumb_pinch_the_globe():
    w = BulbSocketWorld(bulb=BULB)
    w.step(Command())
    assert w.hand_contacts() == []                           # the pinch start is clear of everything
    palm, tips = w.hand.palm_pose(), w.hand.fingertip_poses()
    centre = w.object.pose()[:3, 3] + (0.0, 0.0, BULB.globe_centre_z)
    gaps = np.linalg.norm(tips[[0, 2], :3, 3] - centre, axis=1) - 0.030 - 0.014
    np.testing.assert_allclose(gaps, 0.004, atol=1e-3)       # 4 mm of air each side
    inward = np.zeros((3, 3))
    for f in (0, 2):
        inward[f] = palm[:3, :3].T @ (centre - tips[f, :3, 3])
    q = squeeze_configuration(allegro_model(), PINCH_Q, inward, 0.012)
    q[4:8] = PINCH_Q[4:8]                                    # the middle finger stays curled
    for _ in range(300):
        w.step(Command(hand_q=q))
    touching = {h for h, _ in w.hand_contacts()}
    assert touching == {"allegro_index_tip", "allegro_thumb_tip"}
    assert {o for _, o in w.hand_contacts()} == {"object_piece2"}          # the globe
    obs = w.observe()
    assert obs.hand.fingertips["index"].contact and obs.hand.fingertips["thumb"].contact
    for name in ("index", "thumb"):                          # the observed contact point: on the globe,
        tip = obs.hand.fingertips[name]                      # a fingertip's radius from its centre
        assert np.linalg.norm(tip.contact_point - centre) == pytest.approx(0.030, abs=1.5e-3)
        assert np.linalg.norm(tip.contact_point - tip.pose[:3, 3]) == pytest.approx(0.014, abs=1.5e-3)
    assert np.isnan(obs.hand.fingertips["middle"].contact_point).all()
    cf = fingertip_contact_forces(w)
    assert cf[0, 2] > 0.2 and cf[2, 2] > 0.2                 # pressing in (N)
    assert np.isnan(cf[1]).all()
    reading, _ = w.tactile()
    idle = BulbSocketWorld(bulb=BULB)
    idle.step(Command())
    assert reading[0].mean() > idle.tactile()[0][0].mean() + 5.0          # the index's electrodes feel it


def test_friction_ratio_is_shear_over_normal():
    n = np.array([0.0, 0.0, 1.0])
    assert friction_ratio([0.3, 0.4, 1.0], n) == pytest.approx(0.5)
    assert friction_ratio([0.0, 0.9, 1.0], n) == pytest.approx(0.9)
    assert friction_ratio([1.0, 0.0, -1.0], n) == np.inf      # pulling: no friction cone
    tilted = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0)
    f = 2.0 * tilted + 1.0 * np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(friction_ratio(np.stack([f, f]), tilted), [0.5, 0.5])


def test_the_bulb_socket_scene_builds_the_world():
    w = build_scene("bulb_socket")
    assert isinstance(w, BulbSocketWorld) and w.robot == "allegro"
    obs = w.observe()
    assert set(obs.objects) == {"bulb"}
    assert len(w.trace_values(obs, w.hold_command(obs))) == len(w.trace_columns)
    assert {"true_bulb_phi", "true_bulb_angle", "true_bulb_home"} <= set(w.trace_columns)
    slow = build_scene("bulb_socket", {"bulb": BulbParams(start_turns=1.5, seat_torque=0.2)}, seed=3)
    assert slow.bulb.home_angle == pytest.approx(3.0 * math.pi)
    with pytest.raises(SceneError, match="exactly one bulb"):
        build_scene("bulb_socket", {})
    from types import SimpleNamespace

    from knowexec.world.scenes import SCENES
    placed = np.eye(4)
    placed[:3, 3] = (0.1, -0.05, 0.0)
    spec = SimpleNamespace(object="lamp", kind="rigid", pose=placed, mass=0.04, load=0.0, friction=None,
                           travel=None, extra={"pitch": 0.004}, source=None)
    lamp = SCENES["bulb_socket"].world({"lamp": spec})
    assert lamp.bulb.pitch == 0.004 and lamp.object.mass == pytest.approx(0.04)
    np.testing.assert_allclose(lamp.object.pose()[:2, 3], (0.1, -0.05), atol=1e-12)   # the socket where the spec puts it
    lamp.step(Command())
    assert lamp.hand_contacts() == []                        # the pinch start follows the socket
    assert set(lamp.observe().objects) == {"lamp"}
    with pytest.raises(SceneError, match="unknown bulb field") as info:
        SCENES["bulb_socket"].world({"lamp": SimpleNamespace(**{**vars(spec), "extra": {"pich": 0.004}})})
    assert info.value.field == "pich"
    with pytest.raises(BulbError, match="seat_torque"):
        BulbParams(friction_torque=0.2, seat_torque=0.1)
    with pytest.raises(BulbError, match="object_pose"):
        from knowexec.world.hand import GraspTableParams
        BulbSocketWorld(GraspTableParams(obj=bulb_object(), object_pose=np.eye(4)))


# ----------------------------------------------------------------------------- the free bulb's contacts

def _pinch(phi: float, squeeze: float = 0.012, steps: int = 400) -> tuple[BulbSocketWorld, np.ndarray, np.ndarray]:
    """A world with the bulb at ``phi``, the pinch start moved down with it, index and thumb
    squeezed ``squeeze`` m into the globe and held ``steps``: (world, q, palm pose)."""
    w = BulbSocketWorld(bulb=BULB)
    w.object.set_angle(phi * BULB.home_angle)
    palm = w.hand.palm_pose().copy()
    palm[2, 3] -= phi * BULB.start_turns * BULB.pitch + w.object.sag
    w.hand.reset(PINCH_Q, palm)
    w.step(Command(hand_pose=palm))
    tips = w.hand.fingertip_poses()
    centre = w.object.pose()[:3, 3] + (0.0, 0.0, BULB.globe_centre_z)
    inward = np.zeros((3, 3))
    for f in (0, 2):
        inward[f] = palm[:3, :3].T @ (centre - tips[f, :3, 3])
    q = squeeze_configuration(allegro_model(), PINCH_Q, inward, squeeze)
    q[4:8] = PINCH_Q[4:8]
    for _ in range(steps):
        w.step(Command(hand_q=q, hand_pose=palm))
    return w, q, palm


def _ratios(w: BulbSocketWorld) -> np.ndarray:
    cf = fingertip_contact_forces(w)[[0, 2]]
    return np.array([friction_ratio(f, (0.0, 0.0, 1.0)) for f in cf])


def _on_globe(w: BulbSocketWorld) -> np.ndarray:
    """(2, 3) the index's and thumb's contact points in the bulb frame."""
    inv = np.linalg.inv(w.object.pose())
    pts = np.array([w.observe().hand.fingertips[n].contact_point for n in ("index", "thumb")])
    return pts @ inv[:3, :3].T + inv[:3, 3]


def test_the_pinch_holding_still_keeps_every_fingertip_in_the_friction_pyramid():
    w, q, palm = _pinch(0.0)
    worst = 0.0
    for _ in range(200):
        w.step(Command(hand_q=q, hand_pose=palm))
        r = _ratios(w)
        assert np.isfinite(r).all()                          # both on the globe, pressing in
        worst = max(worst, float(r.max()))
    assert worst <= math.sqrt(2.0) * BULB.friction           # DART's pyramid: 1.27
    assert abs(w.object.angle) < 2e-3                        # the thread holds the bulb still


def _twist(w: BulbSocketWorld, q: np.ndarray, palm: np.ndarray, degrees: float, steps: int = 1000):
    """Turn the palm clockwise seen from above (screwing in) ``degrees`` about the socket's axis
    through the globe's centre over 800 steps, hold it 200; the bulb's turn (deg) and the ratios."""
    centre = w.object.pose()[:3, 3] + (0.0, 0.0, BULB.globe_centre_z)
    start = w.object.angle
    ratios = []
    for k in range(1, steps + 1):
        a = -math.radians(degrees) * min(1.0, k / 800)
        c, s = math.cos(a), math.sin(a)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        target = palm.copy()
        target[:3, :3] = rz @ palm[:3, :3]
        target[:3, 3] = centre + rz @ (palm[:3, 3] - centre)
        w.step(Command(hand_q=q, hand_pose=target))
        ratios.append(_ratios(w))
    return math.degrees(w.object.angle - start), np.array(ratios)


def test_a_twist_through_the_fingertips_turns_the_bulb_or_slips_by_the_cone():
    mu, r = BULB.friction, BULB.globe_diameter / 2.0
    # phi 0.4: the thread's 0.02 N m is under the grip's 2 mu N r: the bulb turns with the fingers
    w, q, palm = _pinch(0.4)
    normal = fingertip_contact_forces(w)[[0, 2], 2]
    assert w.object.resistance() < 2.0 * mu * normal.min() * r
    before = _on_globe(w)
    turned, ratios = _twist(w, q, palm, 20.0)
    assert turned > 0.75 * 20.0                              # with the fingers (they lag by their compliance)
    assert np.linalg.norm(_on_globe(w) - before, axis=1).max() < 2e-3   # the contacts stay put on the glass
    # phi 0.97: 0.105 N m is over 2 mu N r: the fingertips slip over the globe, the bulb stays
    w, q, palm = _pinch(0.97)
    normal = fingertip_contact_forces(w)[[0, 2], 2]
    assert w.object.resistance() > 2.0 * mu * normal.max() * r
    before, start = _on_globe(w), w.object.angle
    turned, ratios = _twist(w, q, palm, 20.0)
    assert abs(turned) < 1.0                                 # deg
    assert np.nanmax(ratios[200:800], axis=0).min() > 0.8 * mu          # each fingertip reaches the cone
    finite = ratios[np.isfinite(ratios)]                     # (inf: a step a fingertip touched without pressing)
    assert finite.size > 0.95 * ratios.size
    assert finite.max() <= math.sqrt(2.0) * mu + 0.02        # and no further than DART's pyramid
    assert np.linalg.norm(_on_globe(w) - before, axis=1).min() > 3e-3   # they slid over the glass (m)
    assert w.object.angle - start == pytest.approx(0.0, abs=0.02)


def test_the_axis_stays_on_the_socket_under_a_side_push(world):
    world.object.set_angle(0.3 * BULB.home_angle)
    lever = (0.0, 0.0, BULB.globe_centre_z) - world.object.body.getLocalCOM()   # the push at the globe's centre
    push = np.array([1.0, 0.0, 0.0])
    world.set_external_wrench(force=push, torque=np.cross(lever, push))
    for _ in range(500):
        world.step(Command())
    world.set_external_wrench()
    pose = world.object.pose()
    axis = pose[:3, 2]
    tilt = math.degrees(math.acos(min(1.0, axis[2])))
    assert 0.05 < tilt < 1.0                                 # deg: it leans, a little
    for height in (BULB.base_height / 2.0, float(world.object.body.getLocalCOM()[2])):   # the thread, the centre of mass
        point = pose[:3, 3] + height * axis
        off = np.linalg.norm(point[:2] - np.asarray(BULB.socket_xy))
        assert 1e-5 < off < 5e-4                             # m
    assert world.object.angle == pytest.approx(0.3 * BULB.home_angle, abs=2e-3)   # and does not turn


def test_the_threads_grease_slows_a_turning_bulb_to_its_viscous_speed():
    greased = BulbSocketWorld(bulb=BulbParams(thread_damping=0.03))
    greased.object.set_angle(0.2 * greased.bulb.home_angle)
    greased.set_external_wrench(torque=(0.0, 0.0, -0.05))      # screwing in, 0.03 N m over the running 0.02
    for _ in range(400):
        greased.step(Command())
    greased.set_external_wrench()
    # Coulomb plus viscous: tau = tau_0 + c w, so w = (0.05 - 0.02) / 0.03 = 1 rad/s
    assert greased.object.angular_velocity == pytest.approx(1.0, rel=0.05)
    from types import SimpleNamespace

    from knowexec.world.scenes import bulb_params
    spec = SimpleNamespace(object="bulb", kind="rigid", pose=None, mass=None,
                           extra={"thread": {"start_turns": 1.0, "thread_damping": 0.03}})
    assert bulb_params(spec) == BulbParams(start_turns=1.0, thread_damping=0.03)
    with pytest.raises(SceneError, match="thread must be a mapping"):
        bulb_params(SimpleNamespace(**{**vars(spec), "extra": {"thread": 3}}))
    with pytest.raises(BulbError, match="thread_damping"):
        BulbParams(thread_damping=-1.0)


def test_the_contact_solver_is_pgs_and_building_the_world_prints_nothing(capfd):
    world = BulbSocketWorld(bulb=BULB)
    solver = world._world.getConstraintSolver()
    assert solver.getBoxedLcpSolver().getType() == "PgsBoxedLcpSolver"
    out, err = capfd.readouterr()
    assert "LCP" not in err and "Warning" not in err, err
    import sys

    print("still here", file=sys.stderr)              # fd 2 is given back
    assert "still here" in capfd.readouterr().err
