"""The grasp-stability training data in simulation (Appendix D, Section IV-A): a positive trial
of the cola can holds while its K ramps to 125 % with 10 % noise and its rest lengths walk; a
negative trial (K cut to a fifth, or pepper to three times Table I's heaviest) slips and its
labels turn 0 there; the slip rule on numbers made by hand; a sweep is the same on 2 workers as
on 1; the dataset round-trips through its file."""
from __future__ import annotations

import numpy as np
import pytest

from knowexec.executive.grasp_training import (
    SAMPLE_STEPS,
    SLIP_DISTANCE,
    Dataset,
    PlannedGrasp,
    TrainingError,
    TrialSpec,
    run_trial,
    slip_labels,
    small_config,
    sweep,
)

#: A planned HFTS grasp of the cola can (plan_training_grasp: seed 0, 2*10^4-entry table), kept
#: as data: these tests are of the trial, not of the planner.
CAN = PlannedGrasp.from_arrays(
    "cola_can",
    q=[0.0673094090043424, 0.9897645959889158, 0.05734450690136496, 0.6420637500717634, -0.07494274630147274,
       0.41275556947244, 1.4971275344018082, 0.2643029363894237, 1.3560796524557992, 0.17001588072100474,
       0.17611920743360057, 0.5336930727299884],
    palm_pose=[[-0.10414693665109763, 0.40576682388527224, -0.9080235130327028, 0.0015039112477900195],
               [0.8847586825660484, -0.3792058429531861, -0.27093357542791535, -0.07818737424668716],
               [-0.45426367806614554, -0.8315985890465559, -0.31951259362597184, 0.1422901711295485],
               [0.0, 0.0, 0.0, 1.0]],
    contacts=[[-0.029028291612974592, -0.015871153997915805, 0.029040928378663247],
              [-0.03126568510489837, -0.010846096045157634, 0.09903732853168101],
              [0.027703934277045594, 0.018096228370582317, 0.06678134390002505]],
    normals=[[-0.8819212643483555, -0.471396736825997, 0.0], [-0.935905926757326, -0.35225004792123293, 0.0],
             [0.8492021815265786, 0.5280678506503685, -0.0]])
K = 60.0              # N/m: holds the can at 50 g (its minimal stiffness on this grasp is below)
WEIGHT = 0.050        # kg, Table I


@pytest.fixture(scope="module")
def positive():
    return run_trial(TrialSpec(CAN, WEIGHT, stiffness=(K, K, K), rest_fraction=(0.45, 0.5, 0.42), duration=1.0,
                               seed=3))


def test_a_positive_trial_of_the_can_stays_stable_while_k_ramps_to_125_percent(positive):
    r = positive
    assert r.lifted and r.slip_time is None and r.reason == ""
    assert r.n == 100 and np.all(r.labels == 1)
    np.testing.assert_allclose(np.diff(r.t), SAMPLE_STEPS * 1e-3)                 # 100 Hz
    ramp = 1.0 + 0.25 * r.t / 1.0                                                  # 100 % -> 125 %
    ratio = r.K / (K * ramp[:, None])
    assert np.all(np.abs(ratio - 1.0) <= 0.10 + 1e-12)                             # within the 10 % noise
    assert ratio.std() > 0.04                                                       # and the noise is there (uniform: 0.058)
    assert r.K[-10:].mean() / K == pytest.approx(1.0 + 0.25 * r.t[-10:].mean(), abs=0.04)
    # the rest lengths start at the trial's fractions of |dp| and walk within the trial
    walk = r.L / r.L[0]
    assert np.all(np.ptp(walk, axis=0) > 0.005) and np.all(np.abs(walk - 1.0) < 0.2)
    # the fingertips press: the tactile reading is above its 3000-count baseline on every fingertip
    rise = r.S.reshape(-1, 3, 19).mean(axis=2) - 3000.0
    assert np.all(rise.mean(axis=0) > 5.0), rise.mean(axis=0)


@pytest.mark.parametrize("change", [dict(negative="stiffness", stiffness_fraction=0.15),
                                    dict(negative="weight", final_weight=0.24, pour_time=0.5)])
def test_a_negative_trial_slips_and_its_labels_turn_0_at_the_slip(change):
    r = run_trial(TrialSpec(CAN, WEIGHT, kind="negative", stiffness=(K, K, K), duration=2.0, seed=5, **change))
    assert r.lifted                                   # held at K before the change
    assert r.slip_time is not None and r.reason
    first = int(np.argmin(r.labels))
    assert r.labels[first] == 0 and np.all(r.labels[:first] == 1) and np.all(r.labels[first:] == 0)
    assert r.t[first] == pytest.approx(r.slip_time)
    assert 0.05 < r.slip_time < 1.8                  # after the change began, well before the trial's end
    if change["negative"] == "stiffness":
        assert r.K[-1].max() < 0.2 * K
    else:
        assert r.fill[-1] > r.fill[0] + 0.05
    # the object went: the trial ended 0.1 s after it was lost, or the slip went on
    assert r.n < 200 or r.reason != "contact lost"


def test_the_slip_rule_on_numbers_made_by_hand():
    n = 50
    tips = np.zeros((n, 3, 3))
    poses = np.tile(np.eye(4), (n, 1, 1))
    lost = np.zeros(n, dtype=bool)
    labels, first, reason = slip_labels(tips, poses, lost)
    assert first is None and labels.all()
    # a creep of 0.3 mm a sample (3 cm/s) from sample 30: over 1 mm within 0.2 s at its 4th sample
    creep = tips.copy()
    creep[30:, 2, 0] = 0.0003 * np.arange(1, n - 29)
    labels, first, reason = slip_labels(creep, poses, lost)
    assert (first, reason) == (33, "sliding") and labels[:33].all() and not labels[33:].any()
    # a creep that stops is stable again: 0.3 mm a sample for 10 samples from 30, then still
    stops = tips.copy()
    stops[30:, 2, 0] = 0.0003 * np.minimum(np.arange(1, n - 29), 10)
    labels = slip_labels(stops, poses, lost)[0]
    assert labels[:33].all() and not labels[33:40 + 20].any() and labels[40 + 21:].all()
    # a drift of 2 mm/s is neither; at 4 mm/s (0.8 mm in 0.2 s) it has gone 1 cm by sample 251
    long = np.zeros((300, 3, 3))
    long[:, 0, 1] = 0.00002 * np.arange(300)
    assert slip_labels(long, np.tile(np.eye(4), (300, 1, 1)), np.zeros(300, bool))[1] is None
    long[:, 0, 1] = 0.00004 * np.arange(300)
    labels, first, reason = slip_labels(long, np.tile(np.eye(4), (300, 1, 1)), np.zeros(300, bool))
    assert (first, reason) == (251, "slid") and labels[:251].all() and not labels[251:].any()
    assert 0.00004 * 251 > SLIP_DISTANCE >= 0.00004 * 250
    # contact lost at sample 10: unstable from there, even if it came back
    gone = lost.copy()
    gone[10:12] = True
    labels, first, reason = slip_labels(tips, poses, gone)
    assert (first, reason) == (10, "contact lost") and not labels[10:].any() and labels[:10].all()
    # turned 10 degrees about z at sample 20
    turned = poses.copy()
    c, s = np.cos(np.radians(10)), np.sin(np.radians(10))
    turned[20:, :2, :2] = [[c, -s], [s, c]]
    assert slip_labels(tips, turned, lost)[1:] == (20, "tilted")


def test_a_spec_a_user_gets_wrong_names_the_field():
    with pytest.raises(TrainingError, match="stiffness"):
        TrialSpec(CAN, WEIGHT, stiffness=(10.0, 10.0))
    with pytest.raises(TrainingError, match="final_weight"):
        TrialSpec(CAN, WEIGHT, kind="negative", negative="weight")
    with pytest.raises(TrainingError, match="kind"):
        TrialSpec(CAN, WEIGHT, kind="maybe")


@pytest.fixture(scope="module")
def sweeps():
    config = small_config(seed=7)
    lines: list[str] = []
    one = sweep(config, workers=1, grasps={"cola_can": CAN}, progress=lines.append)
    two = sweep(config, workers=2, grasps={"cola_can": CAN}, progress=None)
    return one, two, lines


def test_the_sweep_on_2_workers_equals_the_sweep_on_1(sweeps):
    one, two, lines = sweeps
    assert list(one.trial_kind) == ["positive", "positive", "negative"]
    assert one.n == two.n > 0
    for f in ("K", "L", "S", "labels", "trial", "t", "trial_seed", "trial_slip"):
        np.testing.assert_array_equal(getattr(one, f), getattr(two, f), err_msg=f)
    assert len(set(one.trial_seed.tolist())) == 3                    # every trial its own seed
    assert any(line.startswith("[3/3]") for line in lines) and lines[-1].startswith("sweep: 3 trials")
    # the small config's positives hold the can; its negative (K cut) slips
    pos = one.sample_kind() == "positive"
    assert one.labels[pos].all() and not one.labels[~pos].all()


def test_the_dataset_round_trips(sweeps, tmp_path):
    data = sweeps[0]
    back = Dataset.load(data.save(tmp_path / "d.npz"))
    for f in Dataset.__dataclass_fields__:
        if f == "info":
            assert back.info == data.info
        else:
            np.testing.assert_array_equal(getattr(back, f), getattr(data, f), err_msg=f)
    (tmp_path / "bad.npz").write_bytes(b"not a dataset")
    with pytest.raises(TrainingError, match="bad.npz"):
        Dataset.load(tmp_path / "bad.npz")


def test_datasets_join_with_their_trials_renumbered(sweeps):
    data = sweeps[0]
    both = Dataset.concatenate([data, data])
    assert both.n == 2 * data.n and len(both.trial_object) == 2 * len(data.trial_object)
    np.testing.assert_array_equal(both.trial[data.n:], data.trial + len(data.trial_object))
    np.testing.assert_array_equal(both.sample_object(), np.concatenate([data.sample_object()] * 2))
    np.testing.assert_array_equal(both.K[data.n:], data.K)
    assert both.info == {"parts": [data.info, data.info]}
    with pytest.raises(TrainingError, match="no datasets"):
        Dataset.concatenate([])


def test_a_sweep_takes_the_test_objects_at_their_empty_mass_plus_the_fills():
    from knowexec.executive.grasp_training import OTHER_FILLS, SweepConfig
    from knowexec.world.objects import TRAINING_WEIGHTS, grasp_object

    config = SweepConfig(objects=("cola_can", "bottle1"))
    weights = config.object_weights()
    assert weights["cola_can"] == TRAINING_WEIGHTS["cola_can"]
    np.testing.assert_allclose(weights["bottle1"], [grasp_object("bottle1").mass + f for f in OTHER_FILLS])
    with pytest.raises(TrainingError, match="no shipped object"):
        SweepConfig(objects=("teapot",))


def test_the_seed_split_holds_out_one_weight_of_three_objects_the_cup_and_every_unstable_sample():
    from knowexec.executive.grasp_fit import seed_split

    objects = ["cola_can", "food_box", "box", "cup"]
    rows = [(o, w, kind) for o in objects for w in (0.01, 0.02, 0.03) for kind in ("positive", "negative")]
    per = 4                                                   # samples a trial; a negative's last two unstable
    labels = np.tile([1, 1, 0, 0], len(rows)).astype(np.int8)
    labels[[i * per + j for i, r in enumerate(rows) if r[2] == "positive" for j in (2, 3)]] = 1
    labels[2] = 0                                             # one slip in a positive trial (cola_can 10 g)
    n = len(rows) * per
    data = Dataset(K=np.zeros((n, 3)), L=np.zeros((n, 3)), S=np.zeros((n, 57)), labels=labels,
                   trial=np.repeat(np.arange(len(rows)), per), t=np.tile(np.arange(per) * 0.01, len(rows)),
                   trial_object=np.array([r[0] for r in rows]), trial_weight=np.array([r[1] for r in rows]),
                   trial_kind=np.array([r[2] for r in rows]), trial_negative=np.array(["" if r[2] == "positive"
                                                                                          else "weight" for r in rows]),
                   trial_seed=np.arange(len(rows)), trial_stiffness=np.ones((len(rows), 3)),
                   trial_slip=np.full(len(rows), np.nan), trial_reason=np.array([""] * len(rows)))
    split = seed_split(data, seed=1)
    assert split.test_weights["cup"] == [0.01, 0.02, 0.03]
    assert all(len(split.test_weights[o]) == 1 for o in objects[:3])
    obj, w, kind = data.sample_object(), data.sample_weight(), data.sample_kind()
    held_out = np.array([w[i] in split.test_weights[obj[i]] for i in range(n)])
    assert set(split.train) == set(np.flatnonzero((labels == 1) & (kind == "positive") & ~held_out))
    assert set(split.test) == set(np.flatnonzero(((labels == 1) & (kind == "positive") & held_out) | (labels == 0)))
    assert seed_split(data, seed=1).test_weights == split.test_weights          # the same seed, the same split
