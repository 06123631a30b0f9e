"""open_drawer / close_drawer on the DART slide (Stribeck friction, 2-tick delay, noise)."""
from __future__ import annotations


import numpy as np
import pytest

from knowexec.primitives.adaptive_force import ADAPTIVE_SIGNALS, LqrPolicy
from knowexec.primitives.slide_force import CloseDrawer, OpenDrawer
from knowexec.primitives.registry import PRIMITIVES, make_primitive
from knowexec.world.interface import Observation
from knowexec.world.scenes import build_scene, example_drawer, example_tray

GOAL = 0.10
STATIC = 8.0        # example_drawer's breakaway force (N)


def run(world, primitive, seconds: float) -> list[dict[str, float]]:
    obs = world.observe()
    primitive.initialise(obs)
    trace = []
    for _ in range(int(round(seconds / world.dt))):
        world.step(primitive.update(obs))
        obs = world.observe()
        trace.append(world.truth())
    primitive.terminate("succeeded")
    return trace


def open_drawer(case: str, load: float, seed: int = 0, **kw):
    world = build_scene("drawer_cabinet", {"drawer": example_drawer(load)}, seed=seed)
    prim = OpenDrawer(axis=world.axis, origin=world.origin, goal=GOAL, case=case, **kw)
    trace = run(world, prim, 6.0)
    return trace, prim.internals()


def settled(trace: list[dict[str, float]]) -> bool:
    last = [s["q"] for s in trace[-500:]]
    return max(last) - min(last) < 5e-4          # < 0.5 mm over the last 0.5 s


@pytest.mark.parametrize("load", [0.0, 5.0])
def test_case_I_opens_the_drawer_10_cm(load):
    trace, i = open_drawer("I", load)
    e = trace[-1]["q"] - GOAL
    assert settled(trace)
    assert abs(e) <= STATIC / i["K"] + 1e-3     # the stiction dead band (no integral action)
    assert abs(e) < 0.006                       # within a few mm
    assert i["m_hat"] > 1.5                     # the mass estimate grew toward m = 3 + load


@pytest.mark.parametrize("load", [0.0, 5.0])
def test_case_II_opens_the_drawer_10_cm(load):
    # Case II never adapts m^ (x''_d = 0 in eq. 1.7a), so K = m^(0) omega^2 throughout:
    # with a nominal 3 kg (drawer + end effector) the stiction band is 8 N / 1200 N/m.
    trace, i = open_drawer("II", load, mass_estimate0=3.0)
    e = trace[-1]["q"] - GOAL
    assert i["m_hat"] == 3.0
    assert abs(e) <= STATIC / i["K"] + 1e-3
    assert abs(e) < 0.005


@pytest.mark.parametrize("load", [0.0, 5.0])
def test_case_II_with_the_seed_defaults_stays_in_its_stiction_band(load):
    trace, i = open_drawer("II", load)
    assert abs(trace[-1]["q"] - GOAL) <= STATIC / i["K"] + 1e-3    # 2 cm at K = 400


@pytest.mark.parametrize("load", [0.0, 5.0])
def test_pd_baseline_ends_with_the_static_friction_error(load):
    trace, i = open_drawer("pd", load)
    e = trace[-1]["q"] - GOAL
    assert settled(trace)
    assert i["K"] == pytest.approx(400.0)
    assert abs(e) <= STATIC / i["K"] + 1e-3
    assert i["feedforward"] == 0.0 and "energy_damping" not in i and np.isnan(i["m_hat"])


def test_close_tray_pushes_it_home_against_the_closing_contact():
    world = build_scene("printer", {"tray": example_tray(load=2.5)}, initial_position=0.1)
    # the attractor 2 cm behind the stop keeps pressing the tray home (seed, Fig. 1.9)
    prim = CloseDrawer(axis=world.axis, origin=world.origin, goal=-0.02, case="I")
    trace = run(world, prim, 6.0)
    assert trace[-1]["q"] < 1e-3
    assert prim.status == "succeeded"


def test_the_lqr_policy_moves_10_cm_in_about_two_seconds():
    policy = LqrPolicy(1.0)
    policy.reset(0.0, 0.0, GOAL)
    states = [policy.advance(1e-3 if k else 0.0) for k in range(4000)]
    x = np.array([s[0] for s in states])
    reached = np.flatnonzero(np.abs(x - GOAL) < 0.002)[0] * 1e-3
    assert 1.0 <= reached <= 2.0
    assert x.max() <= GOAL + 1e-6                # critically damped: no overshoot
    # the rollout is exact: independent of the tick length
    coarse = LqrPolicy(1.0)
    coarse.reset(0.0, 0.0, GOAL)
    for _ in range(400):
        last = coarse.advance(1e-2)
    assert last[0] == pytest.approx(x[-1], abs=1e-9)


def _obs(t: float, x: float, v: float, axis=(0.0, 1.0, 0.0), origin=(1.0, 2.0, 0.5)):
    a, o = np.asarray(axis), np.asarray(origin)
    return Observation(t=t, position=o + x * a, velocity=v * a, force=np.zeros(3))


def test_primitive_interface_and_internals():
    prim = make_primitive("open_drawer", axis=[0.0, 2.0, 0.0], origin=[1.0, 2.0, 0.5],
                          case="II", k2=5.0, mass_estimate0=2.0)
    assert prim.name == "open_drawer" and prim.goal == pytest.approx(0.10)
    with pytest.raises(RuntimeError):
        prim.update(_obs(0.0, 0.0, 0.0))
    prim.initialise(_obs(0.0, 0.0, 0.0))
    cmd = prim.update(_obs(0.001, 0.02, 0.0))
    np.testing.assert_allclose(cmd.force[[0, 2]], 0.0)      # along the axis only
    i = prim.internals()
    assert tuple(i) == ADAPTIVE_SIGNALS + ("sensed_force",) == prim.signals
    assert all(type(v) is float for v in i.values())
    assert i["x"] == pytest.approx(0.02) and i["e"] == pytest.approx(-0.08)
    assert cmd.force[1] == pytest.approx(i["u"])
    assert i["u"] == pytest.approx(i["feedforward"] + i["feedback"] + i["energy_damping"])
    assert make_primitive("close_drawer", axis=(1, 0, 0), origin=(0, 0, 0)).goal == 0.0


def test_registry_and_argument_errors():
    assert set(PRIMITIVES) == {"open_drawer", "close_drawer", "cds_motion", "hfts_grasp", "hand_move", "object_impedance",
                               "grasp_hold", "bulb_turn"}
    with pytest.raises(ValueError, match="open_drawer"):
        make_primitive("open_door", axis=(1, 0, 0))
    with pytest.raises(ValueError, match="known cases"):
        OpenDrawer(axis=(1, 0, 0), case="III")
    with pytest.raises(ValueError, match="did you mean 'gamma'"):
        OpenDrawer(axis=(1, 0, 0), gama=1.0)
    with pytest.raises(ValueError, match="known controllers: adaptive, desired_quantities, ekf"):
        OpenDrawer(axis=(1, 0, 0), controller="lqg")
    with pytest.raises(ValueError, match="axis"):
        OpenDrawer(axis=(0, 0, 0))


def test_velocity_deadband_removes_the_dither_of_a_noisy_velocity_at_rest():
    """At rest with a noisy velocity, the seed's sign(x') flips every tick: the command
    dithers by +-theta^_0 and theta^_0 drifts down (E[sign(n) n] > 0). A dead band above
    the noise (not in the seed, off by default) removes both."""
    import numpy as _np
    from knowexec.primitives.adaptive_force import AdaptiveForceController, AdaptiveGains, Setpoint

    rng = _np.random.default_rng(0)
    noise = (1e-3 * rng.standard_normal(5000)).tolist()

    def hold(deadband):
        ctrl = AdaptiveForceController(AdaptiveGains(theta0=(3.0, 0, 0, 0), velocity_deadband=deadband), Setpoint())
        ctrl.reset(0.1, 0.0, 0.1)
        u = [ctrl.update(1e-3 if i else 0.0, 0.1, n) for i, n in enumerate(noise)]
        return _np.array(u), ctrl.theta[0]

    u_seed, theta_seed = hold(0.0)
    u_band, theta_band = hold(5e-3)
    assert _np.ptp(u_seed) > 5.0 and theta_seed < 3.0 - 0.2    # +-theta_0 dither and downward drift
    assert _np.ptp(u_band) < 0.1 and theta_band == 3.0
