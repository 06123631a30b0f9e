"""grasp_hold (Appendix D Sections II-III, Appendix E Sections IV-B and V): the object-level
impedance hold with the grasp-stability estimator in the loop.

Off line: the parameters, the model's resolution from a segment, the shaking strokes. In DART,
on the cola can's planned training grasp with a model fitted here on its own simulated trials
(Appendix D's procedure, ``executive.grasp_training``): as pepper is poured in the log-likelihood
falls and the verdict turns unstable; forced into each adaptation, the stiffness goes to
E{K | L, S} (eq. 6) at its rate, Appendix D's exploration lowers eq. 7's J, Alg. 2 moves the
fingertip it chose toward its new contact, and the shaken palm follows the strokes."""
from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from knowexec.learners import grasp_stability as gs
from knowexec.primitives.base import ParameterError, parameters_from
from knowexec.primitives.grasp_adaptation import (
    RELOCATION,
    STABLE,
    STIFFNESS,
    GraspHold,
    GraspHoldError,
    GraspHoldParameters,
    stability_model_of,
    stroke,
    stroke_state,
)
from knowexec.primitives.registry import PRIMITIVES
from knowexec.world.interface import Command

WEIGHT = 0.05          # kg, the can with pepper (Table I's 50 g)


# ----------------------------------------------------------------------------- off line

def test_parameters_are_checked_and_the_primitive_is_registered():
    assert PRIMITIVES["grasp_hold"] is GraspHold
    p = parameters_from(GraspHoldParameters, {"adaptation": "local_exploration", "grasp_stiffness": [30, 30, 30],
                                              "shake_direction": [0, 0, 1]})
    assert p.adaptation == "local_exploration" and p.grasp_stiffness == (30.0, 30.0, 30.0)
    for bad, field in (({"adaptation": "pray"}, "adaptation"), ({"relocate_fingers": [2]}, "thumb"),
                       ({"stiffness_range": [50, 10]}, "stiffness_range"), ({"shake_direction": [0, 0, 0]}, "non-zero"),
                       ({"shake_acceleration": [8, 2]}, "shake_acceleration"), ({"max_torque": 0}, "max_torque")):
        with pytest.raises(ParameterError, match=field):
            parameters_from(GraspHoldParameters, bad)


def test_the_unstable_level_is_given_or_the_fall_level_plus_the_margin_or_te():
    from knowexec.primitives.grasp_adaptation import unstable_below

    model = SimpleNamespace(threshold=21.0, fall_loglik=-18.5)
    assert unstable_below(GraspHoldParameters(unstable_below=-100.0, fall_margin=30.0), model) == -100.0
    assert unstable_below(GraspHoldParameters(fall_margin=30.0), model) == pytest.approx(11.5)   # -130 + 30 in the seed
    assert unstable_below(GraspHoldParameters(), model) == 21.0
    assert unstable_below(GraspHoldParameters(fall_margin=30.0), SimpleNamespace(threshold=5.0, fall_loglik=None)) == 5.0


def test_a_segment_without_its_stability_model_is_refused_with_the_fix(tmp_path):
    seg = SimpleNamespace(id=2.0, models=())
    with pytest.raises(GraspHoldError, match="modeltype grasp_stability.*knowexec grasp train"):
        stability_model_of(seg)
    (tmp_path / "gmm.txt").write_text("1\n2\n")
    files = (SimpleNamespace(path=tmp_path / "gmm.txt"), SimpleNamespace(path=tmp_path / "stability.json"))
    seg = SimpleNamespace(id=2.0, models=(SimpleNamespace(modeltype="grasp_stability", modelfile=files),))
    with pytest.raises(GraspHoldError, match="segment 2: model grasp_stability: .*stability.json") as err:
        stability_model_of(seg)
    assert err.value.field == "model"                    # kb validate points at the segment's model:


@pytest.mark.parametrize("a", [2.0, 8.0])
def test_a_shaking_stroke_accelerates_then_decelerates_at_a_within_the_speed_cap(a):
    length, cap = 0.1, 0.5
    duration, t_top = stroke(length, a, cap)
    t = np.linspace(0.0, duration, 4001)
    x, v = np.array([stroke_state(s, length, a, cap) for s in t]).T
    assert x[0] == 0.0 and v[0] == 0.0 and x[-1] == pytest.approx(length) and abs(v[-1]) < 1e-12
    assert v.max() <= cap + 1e-12
    acc = np.diff(v) / np.diff(t)
    assert np.abs(acc).max() == pytest.approx(a, rel=1e-6)
    np.testing.assert_allclose(np.gradient(x, t), v, atol=a * (t[1] - t[0]) * 2)
    if a * np.sqrt(length / a) <= cap:           # no cruise: the seed's profile, speeding up over the first half
        assert t_top == pytest.approx(duration / 2)
        assert stroke_state(duration / 2, length, a, cap)[0] == pytest.approx(length / 2)


# ----------------------------------------------------------------------------- in DART

@pytest.fixture(scope="module")
def can(tmp_path_factory):
    """The cola can's planned training grasp, and a stability model fitted on three of its own
    positive trials (K 40-60 N/m, the rest lengths walking) at WEIGHT: what `grasp train` does,
    small."""
    from knowexec.executive.grasp_training import TrialSpec, plan_training_grasp, run_trial

    cache = tmp_path_factory.mktemp("grasp_hold_cache")
    grasp = plan_training_grasp("cola_can", cache_dir=cache)
    records = [run_trial(TrialSpec(grasp, WEIGHT, stiffness=(k, k, k), rest_fraction=(f, f, f), duration=1.0,
                                   seed=i))
               for i, (k, f) in enumerate(((40, 0.45), (50, 0.5), (60, 0.48)))]
    assert all(r.lifted and r.labels.all() for r in records), [r.reason for r in records]
    K, L, S = (np.concatenate([getattr(r, n) for r in records]) for n in "KLS")
    model = gs.fit_stability(K, L, S, max_components=3, seed=0)
    ll = model.log_likelihood(model.features(K, L, S))
    return grasp, model.with_threshold(float(np.percentile(ll, 5))), records


def _world(grasp, fill: float = 0.0, pour=None, perceive: bool = False):
    from knowexec.executive.grasp_training import CLOSE_STEPS, SQUEEZE
    from knowexec.world.allegro import allegro_model, squeeze_configuration
    from knowexec.world.hand import GraspTableParams, GraspTableWorld
    from knowexec.world.objects import grasp_object

    q, palm, _, normals = grasp.arrays()
    model = allegro_model()
    world = GraspTableWorld(GraspTableParams(obj=grasp_object("cola_can", fill_mass=fill), palm_pose=palm,
                                             q0=tuple(q), pour=pour), model)
    close = squeeze_configuration(model, q, -(normals @ palm[:3, :3]), SQUEEZE)
    for _ in range(CLOSE_STEPS):
        world.step(Command(hand_q=close, hand_pose=palm))
    if perceive:
        world.perceive()
    return world


def _hold(world, prim, seconds: float) -> tuple[list[dict], list[tuple]]:
    """Run the primitive ``seconds``: its internals every 10 ms, and its events."""
    prim.initialise(world.observe())
    rows, events = [], []
    for n in range(int(round(seconds * 1000))):
        world.step(prim.update(world.observe()))
        events += prim.events()
        if n % 10 == 0:
            rows.append({**prim.internals(), "fill": world.object.fill_mass, "t": world.t,
                         "tips": prim._tips(world.observe())[0].copy()})
    return rows, events


def _empty_can_mass() -> float:
    from knowexec.world.objects import grasp_object

    return grasp_object("cola_can").mass


def test_poured_in_pepper_lowers_the_likelihood_until_the_grasp_is_unstable(can):
    from knowexec.world.hand import Pour

    grasp, model, _ = can
    empty = _empty_can_mass()
    world = _world(grasp, fill=WEIGHT - empty, pour=Pour(start=1.8, rate=0.1, limit=0.25))
    prim = GraspHold(GraspHoldParameters(grasp_stiffness=(60, 60, 60), rest_fraction=0.48,
                                         palm_displacement=(0, 0, 0.08), adaptation="none"), model, "object")
    rows, events = _hold(world, prim, 3.0)
    ll = np.array([r["log_likelihood"] for r in rows])
    fill = np.array([r["fill"] for r in rows])
    before = ll[(fill == fill[0]) & (np.arange(len(rows)) > 100)]        # held, lifted, before the pour
    assert np.median(before) > model.threshold                           # as trained: stable
    heavy = ll[fill > fill[0] + 0.05]                                      # 50 g more in it
    assert heavy.size and np.median(heavy) < model.threshold
    verdicts = [e for e in events if e[0] == "stability"]
    assert verdicts and "unstable (no adaptation)" in verdicts[-1][1]
    assert all(r["K1"] == 60.0 for r in rows)                             # none adapts nothing


def test_forced_stiffness_adaptation_goes_to_eq_6_at_its_rate(can):
    grasp, model, _ = can
    empty = _empty_can_mass()
    world = _world(grasp, fill=WEIGHT - empty)
    rate = 40.0
    prim = GraspHold(GraspHoldParameters(grasp_stiffness=(40, 40, 40), palm_displacement=(0, 0, 0.08),
                                         adaptation="local_exploration", unstable_below=1e9, gate_distance=1e9,
                                         stiffness_rate=rate, stiffness_range=(10.0, 140.0), adapt_after=0.5),
                     model, "object")
    rows, events = _hold(world, prim, 2.0)
    k = np.array([[r["K1"], r["K2"], r["K3"]] for r in rows])
    assert all(r["mode"] == STIFFNESS for r in rows[60:])
    steps = np.abs(np.diff(k, axis=0)).max()
    assert steps <= rate * 0.01 + 1e-9                                     # at most rate x 10 ms a sample
    # where it settles: eq. 6's expectation of K given the grasp's L and S (the last estimate's)
    obs = world.observe()
    S = np.concatenate([t.tactile for t in obs.hand.fingertips.values()])[None]
    expected = np.clip(gs.predict_stiffness(model, prim.rest[None], S)[0], 10.0, 140.0)
    np.testing.assert_allclose(k[-1], expected, atol=8.0)
    assert abs(k[-1] - 40.0).max() > 5.0                                   # it did move
    assert any(e[0] == "stiffness" for e in events)


def test_forced_local_exploration_steps_finger_1_down_eq_7_on_its_tangent_plane(can):
    """Appendix D: P1* = P1 - alpha v*, v* the gradient of J (eq. 7, eq. 8) with its normal part
    removed; the steps add up on the desired point, which the fingertip impedance pulls on."""
    from knowexec.primitives.local_exploration import rest_length_objective

    grasp, model, _ = can
    world = _world(grasp, fill=WEIGHT - _empty_can_mass())
    prim = GraspHold(GraspHoldParameters(grasp_stiffness=(60, 60, 60), palm_displacement=(0, 0, 0.08),
                                         adaptation="local_exploration", unstable_below=1e9, gate_distance=1e-9,
                                         adapt_after=0.8), model, "object")
    prim.initialise(world.observe())
    desired, events = [], []
    for n in range(1500):
        obs = world.observe()
        world.step(prim.update(obs))
        events += prim.events()
        r = prim.relocation
        if r is not None and n % 10 == 9:
            tips = prim._tips(obs)[0]
            force = obs.hand.palm_pose[:3, :3].T @ obs.hand.fingertips["index"].force
            desired.append((r.target.copy(), tips, force / np.linalg.norm(force), r.rest_target.copy(), r.step))
    (start,) = [e for e in events if e[0] == "relocation"]            # one exploration, going on
    assert start[2]["finger"] == 0 and start[2]["strategy"] == "local_exploration"
    assert prim.mode == RELOCATION and prim.relocation is not None
    assert len(desired) >= 20
    for (before, _, _, _, _), (after, tips, normal, target, step) in zip(desired, desired[1:]):
        if step == 1:                                   # N_max steps done: a new closest component
            continue
        move = after - before
        assert abs(move @ normal) < 0.05 * np.linalg.norm(move) + 1e-7          # on the tangent plane
        at_before, at_after = tips.copy(), tips.copy()
        at_before[0], at_after[0] = before, after
        assert rest_length_objective(at_after, target) <= rest_length_objective(at_before, target) + 1e-12
    # the fingertip impedance pulls finger 1 toward its desired point: J^T k (P1* - P1) on its joints
    assert any(np.linalg.norm(d[0] - d[1][0]) > 1e-4 for d in desired)


def test_forced_hfts_relocation_asks_alg_2_and_pulls_by_the_virtual_spring(can, tmp_path, monkeypatch):
    """Appendix E: Alg. 2 chooses F1 or F2 and a contact on the object's cloud; the fingertip is
    pulled toward it by k = d Gamma (capped), the torques J^T f on top of the grasp controller's."""
    monkeypatch.setenv("KNOWEXEC_CACHE", str(tmp_path))
    grasp, model, _ = can
    world = _world(grasp, fill=WEIGHT - _empty_can_mass(), perceive=True)
    gamma, cap = 100000.0, 1.5
    prim = GraspHold(GraspHoldParameters(grasp_stiffness=(60, 60, 60), palm_displacement=(0, 0, 0.08),
                                         adaptation="hfts", unstable_below=1e9, gate_distance=1e-9, adapt_after=0.8,
                                         relocation_table_size=20_000, spring_gain=gamma, max_spring_force=cap),
                     model, "object")
    prim.initialise(world.observe())
    events, checked = [], 0
    for n in range(2400):
        obs = world.observe()
        command = prim.update(obs)
        events += prim.events()
        r = prim.relocation
        if r is not None and n % 50 == 0 and checked < 5:
            # the same tick without the pull: the difference is J_f^T f on the relocating finger only
            base = Command(hand_torques=prim.state.torques, hand_pose=command.hand_pose)
            saved = (r.last_tip.copy(), prim.reference, prim.rest.copy())
            again = prim._pull_fingertip(obs, base)
            r.last_tip, prim.reference, prim.rest = saved
            tips, jac = prim._tips(obs)
            to_palm = prim._palm_to_object(obs)[:3, :3].T
            delta = to_palm @ (r.target - prim._in_target_frame(obs, tips[r.finger]))
            d = np.linalg.norm(delta)
            f = gamma * d * delta * min(1.0, cap / (gamma * d * d))
            expected = np.clip(prim.state.torques[4 * r.finger:4 * r.finger + 4] + jac[r.finger].T @ f, -0.7, 0.7)
            np.testing.assert_allclose(again.hand_torques[4 * r.finger:4 * r.finger + 4], expected, atol=1e-9)
            others = [i for i in range(12) if i // 4 != r.finger]
            np.testing.assert_allclose(again.hand_torques[others], prim.state.torques[others], atol=1e-12)
            checked += 1
        world.step(command)
    assert checked >= 2
    assert prim.mode == RELOCATION != STABLE
    starts = [e for e in events if e[0] == "relocation"]
    first = starts[0][2]
    assert first["finger"] in (0, 1) and first["strategy"] == "hfts" and first["explored"] > 0 and first["ms"] > 0
    # the target is a fingertip centre over a point of the cloud: its point plus r along that point's normal
    points, normals = prim._cloud
    target = np.array(first["target"])
    i = np.argmin(np.linalg.norm(points + 0.014 * normals - target, axis=1))
    assert np.linalg.norm(points[i] + 0.014 * normals[i] - target) < 1e-5        # (the event rounds to 10 um)
    assert [e for e in events if e[0] == "relocated"]                     # each ends (reached or timed out)


def test_the_shaken_palm_follows_the_strokes_at_the_ramped_acceleration(can):
    """Fig. 21-22: 10 cm strokes, speeding up over the first half and slowing over the second, the
    acceleration ramped 2 -> 8 m/s^2 (here in 2 s); the palm itself follows (its lag led), within
    the palm's 0.5 m/s."""
    grasp, model, _ = can
    world = _world(grasp, fill=WEIGHT - _empty_can_mass())
    prim = GraspHold(GraspHoldParameters(grasp_stiffness=(50, 50, 50), palm_displacement=(0, 0, 0.08),
                                         adaptation="none", unstable_below=-1e9, shake_direction=(0, 0, 2),
                                         shake_ramp=2.0, shake_start=0.8), model, "object")
    prim.initialise(world.observe())
    t, z, a_cmd = [], [], []
    for _ in range(4000):
        obs = world.observe()
        world.step(prim.update(obs))
        t.append(obs.t)
        z.append(obs.hand.palm_pose[2, 3])
        a_cmd.append(prim.internals()["shake_acceleration"])
    t, z, a_cmd = map(np.asarray, (t, z, a_cmd))
    late = t > t[0] + 3.0                                   # past the ramp: 8 m/s^2 strokes
    assert a_cmd[t < t[0] + 0.8].max() == 0.0 and a_cmd[late].min() == pytest.approx(8.0)
    assert np.ptp(z[late]) == pytest.approx(0.1, abs=0.004)             # end to end
    v = np.gradient(z, t)
    assert np.abs(v[late]).max() == pytest.approx(0.5, abs=0.03)        # cruising at the palm's cap
    acc = np.convolve(np.gradient(v, t), np.ones(15) / 15, mode="same")  # 15 ms mean
    assert 6.0 < np.abs(acc[late]).max() < 10.0
