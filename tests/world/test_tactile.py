"""The BioTac-like tactile sensor (world/tactile.py) and its readings in the DART grasp
table (world/hand.py): baseline without contact, the nearest electrodes respond most,
monotone in the normal force, the pattern follows the contact and the shear, seeded
noise, 100 Hz sampling held in between, and the arrays of a grasped cylinder."""
from __future__ import annotations

import numpy as np
import pytest

from knowexec.world.allegro import allegro_model, hand_pose_for_contacts, squeeze_configuration
from knowexec.world.hand import GraspTableParams, GraspTableWorld, HandWorldError, bottle_cylinder
from knowexec.world.interface import Command
from knowexec.world.tactile import (
    N_ELECTRODES,
    BioTacModel,
    BioTacParams,
    TactileError,
    TactileSampler,
    electrode_directions,
)

R = 0.014
# The opposition grasp of tests/world/test_hand.py (index, middle on the cylinder's -x side, thumb on +x).
GRASP_Q = np.array([-0.113, 0.496, 0.67, 0.676, 0.01, 0.686, 0.712, 0.659, 0.78, 0.624, 0.555, 0.722])
GRASP_CONTACTS = np.array([[-0.035, 0.0, 0.142, -1.0, 0.0, 0.0],
                           [-0.035, 0.0, 0.098, -1.0, 0.0, 0.0],
                           [0.035, 0.0, 0.130, 1.0, 0.0, 0.0]])


def _on_sphere(theta: float, phi: float) -> np.ndarray:
    """A point on the fingertip sphere: polar angle from the tip axis (+z), azimuth from the pad (+x)."""
    return R * np.array([np.sin(theta) * np.cos(phi), np.sin(theta) * np.sin(phi), np.cos(theta)])


def _press(point: np.ndarray, newtons: float) -> np.ndarray:
    """A pure normal load on the fingertip at ``point`` (the force on the fingertip points inward)."""
    return -newtons * point / np.linalg.norm(point)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1.0, 1.0))))


@pytest.fixture(scope="module")
def model() -> BioTacModel:
    return BioTacModel()


def test_the_layout_is_19_electrodes_on_the_pad_and_tip():
    e = electrode_directions(R)
    assert e.shape == (N_ELECTRODES, 3)
    np.testing.assert_allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-12)
    assert np.all(e[:, 0] > 0.0)                     # all on the pad's hemisphere (+x), none on the nail side
    assert np.all(e[:, 2] > 0.0)                     # and distal of the sphere's equator (the link is behind)
    gaps = np.linalg.norm(e[:, None] - e[None], axis=2) + 10.0 * np.eye(N_ELECTRODES)
    assert gaps.min() * R > 0.002                    # distinct electrodes, > 2 mm apart on the 14 mm sphere


def test_no_contact_reads_the_baseline_within_the_noise(model):
    rng = np.random.default_rng(1)
    zero = np.zeros((500, 3))
    points = np.tile(_on_sphere(1.0, 0.0), (500, 1))
    np.testing.assert_array_equal(model.change(zero, points), 0.0)
    reading = model.read(zero, points, rng)
    assert reading.shape == (500, N_ELECTRODES)
    noise = reading - 3000.0
    assert np.abs(noise).max() < 6.0 * model.params.noise_std
    assert noise.std() == pytest.approx(model.params.noise_std, rel=0.05)
    assert abs(noise.mean()) < 0.1
    pulling = model.change(-_press(_on_sphere(1.0, 0.0), 5.0), _on_sphere(1.0, 0.0))   # pulling out: no load
    np.testing.assert_array_equal(pulling, 0.0)


def test_the_electrodes_nearest_the_contact_respond_most(model):
    rng = np.random.default_rng(2)
    e = model.electrodes
    for k in range(N_ELECTRODES):                    # pressed right over electrode k: k responds most
        change = model.change(_press(R * e[k], 3.0), R * e[k])
        assert int(np.argmax(change)) == k
    for _ in range(20):                              # anywhere on the pad: response order = nearness order
        p = _on_sphere(rng.uniform(0.2, 1.4), rng.uniform(-1.2, 1.2))
        change = model.change(_press(p, 4.0), p)
        nearest = np.argsort(np.linalg.norm(R * e - p, axis=1))[:5]
        np.testing.assert_array_equal(np.argsort(-change)[:5], nearest)


def test_readings_grow_monotonically_with_the_normal_force(model):
    forces = np.linspace(0.05, 30.0, 200)
    for p in (_on_sphere(0.3, 0.0), _on_sphere(1.1, 0.6), _on_sphere(0.9, -1.0)):
        change = model.change(-forces[:, None] * p / R, np.tile(p, (len(forces), 1)))   # (200, 19)
        assert np.all(np.diff(change, axis=0) > 0.0)
        assert change[-1].max() > 400.0 and change[0].max() < 30.0     # tens of counts to hundreds
        assert change[-1].max() < model.params.gain * 1e3 * model.params.fluid   # the fluid's saturation


def test_moving_the_contact_moves_the_response_pattern(model):
    tip, pad = _on_sphere(0.15, 0.0), _on_sphere(1.2, 0.0)
    left, right = _on_sphere(0.9, -0.9), _on_sphere(0.9, 0.9)
    where = {"tip": tip, "pad": pad, "left": left, "right": right}
    felt, peak = {}, {}
    for name, p in where.items():
        reading = model.read(_press(p, 5.0), p, np.random.default_rng(3))
        felt[name], peak[name] = model.contact_direction(reading), int(np.argmax(reading))
        assert _angle(felt[name], p) < 25.0, name    # the pattern's centroid follows the contact
    assert len(set(peak.values())) == 4              # four contacts, four different peak electrodes
    for a, b in (("tip", "pad"), ("pad", "tip"), ("left", "right"), ("right", "left")):
        assert _angle(felt[a], where[a]) < _angle(felt[a], where[b]), (a, b)
        assert _angle(felt[a], felt[b]) > 30.0, (a, b)
    assert model.contact_direction(model.read(np.zeros(3), tip, np.random.default_rng(3))) is None


def test_shear_drags_the_pattern_its_way(model):
    p = _on_sphere(0.8, 0.0)
    n = p / R
    along = np.array([np.cos(0.8), 0.0, -np.sin(0.8)])      # the tangent towards the pad's proximal end
    plain = model.contact_direction(model.read(_press(p, 4.0), p))
    sheared = model.contact_direction(model.read(_press(p, 4.0) + 2.0 * along, p))
    assert (sheared - plain) @ along > 0.0
    assert (sheared - plain) @ n == pytest.approx(0.0, abs=0.05)


def test_the_same_seed_gives_the_same_readings():
    f = np.array([_press(_on_sphere(0.5, 0.2), 2.0), np.zeros(3), _press(_on_sphere(1.0, -0.3), 6.0)])
    p = np.array([_on_sphere(0.5, 0.2), _on_sphere(0.0, 0.0), _on_sphere(1.0, -0.3)])

    def run(seed: int) -> np.ndarray:
        s = TactileSampler(3, seed=seed)
        return np.stack([s.reading.copy(), *(s.reading.copy() for t in (0.01, 0.02, 0.03) if s.update(t, f, p))])

    a, b, c = run(7), run(7), run(8)
    assert a.shape == (4, 3, N_ELECTRODES)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_the_sampler_refreshes_every_period_and_holds_in_between():
    s = TactileSampler(1, seed=0)
    f, p = _press(_on_sphere(0.5, 0.0), 3.0)[None], _on_sphere(0.5, 0.0)[None]
    first = s.reading.copy()
    sampled = [t for t in np.arange(1, 51) * 0.001 if s.update(t, f, p)]
    np.testing.assert_allclose(sampled, [0.01, 0.02, 0.03, 0.04, 0.05], atol=1e-9)
    assert not np.allclose(s.reading, first)


def test_bad_parameters_are_clear_errors(model):
    with pytest.raises(TactileError, match="BioTacParams.width"):
        BioTacParams(width=0.0)
    with pytest.raises(TactileError, match="BioTacParams.baseline"):
        BioTacParams(baseline=(3000.0, 2000.0))
    with pytest.raises(TactileError, match=r"shape \(\.\.\., 3\)"):
        model.change(np.zeros(2), np.zeros(3))
    with pytest.raises(HandWorldError, match="tactile.radius"):
        GraspTableWorld(GraspTableParams(obj=bottle_cylinder(), tactile=BioTacParams(radius=0.01)))


def test_a_grasped_cylinder_gives_tactile_arrays_at_100_hz():
    hand = allegro_model()
    palm = hand_pose_for_contacts(hand, GRASP_Q, GRASP_CONTACTS)
    world = GraspTableWorld(GraspTableParams(obj=bottle_cylinder(), palm_pose=palm, q0=tuple(GRASP_Q), seed=5))
    inward = -GRASP_CONTACTS[:, 3:] @ palm[:3, :3]
    close = squeeze_configuration(hand, GRASP_Q, inward, 0.02)
    for _ in range(300):
        world.step(Command(hand_q=close))
    model = BioTacModel()
    obs = world.observe()
    points = world.fingertip_contact_points()
    for i, (name, tip) in enumerate(obs.hand.fingertips.items()):
        assert tip.contact, name
        assert tip.tactile.shape == (N_ELECTRODES,), name
        assert (tip.tactile - 3000.0).max() > 100.0, name            # well above the 2-count noise
        assert np.linalg.norm(points[i]) == pytest.approx(R, abs=5e-4), name   # on the fingertip's skin
        felt = model.contact_direction(tip.tactile)
        assert _angle(felt, points[i]) < 30.0, name                  # the array feels where it is touched
    rows, times = [], []
    for _ in range(40):                                              # 40 ms of holding
        world.step(Command(hand_q=close))
        rows.append(np.stack([t.tactile for t in world.observe().hand.fingertips.values()]))
        times.append(world.t)
    rows, times = np.array(rows), np.array(times)
    window = np.floor(times / 0.01 + 1e-6).astype(int)
    for w in np.unique(window):                                      # constant within each 10 ms
        np.testing.assert_array_equal(rows[window == w], np.broadcast_to(rows[window == w][0], rows[window == w].shape))
    firsts = np.array([rows[window == w][0] for w in np.unique(window)])
    assert len(firsts) >= 4 and np.all(np.any(np.diff(firsts, axis=0) != 0.0, axis=(1, 2)))   # new each 10 ms
    assert world.tactile()[1] == pytest.approx(0.34, abs=1e-9)


def test_an_open_hand_far_from_the_object_reads_the_baseline():
    world = GraspTableWorld(GraspTableParams(obj=bottle_cylinder(), seed=3))
    for _ in range(25):
        world.step(world.hold_command(world.observe()))
    obs = world.observe()
    for name, tip in obs.hand.fingertips.items():
        assert not tip.contact, name
        assert np.abs(tip.tactile - 3000.0).max() < 6.0 * 2.0, name
    assert np.isnan(world.fingertip_contact_points()).all()
    assert "tactile" in world.senses
    twin = GraspTableWorld(GraspTableParams(obj=bottle_cylinder(), seed=3))
    for _ in range(25):
        twin.step(twin.hold_command(twin.observe()))
    np.testing.assert_array_equal(twin.tactile()[0], world.tactile()[0])


def test_per_electrode_baselines_and_whole_counts():
    base = tuple(2500.0 + 50.0 * k for k in range(N_ELECTRODES))
    m = BioTacModel(BioTacParams(baseline=base, quantise=True))
    p = _on_sphere(0.6, 0.1)
    quiet = m.read(np.zeros(3), p)
    np.testing.assert_array_equal(quiet, base)
    pressed = m.read(_press(p, 3.0), p, np.random.default_rng(4))
    np.testing.assert_array_equal(pressed, np.rint(pressed))
    assert np.all(pressed >= np.asarray(base) - 6.0 * m.params.noise_std)
