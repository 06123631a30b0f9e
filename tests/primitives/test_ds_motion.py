"""cds_motion on the LWR: a learned CDS reaches its attractor, the force model presses,
the phase picks its model, bad model files fail when the segment is bound, and the PR2
pancake specs run to convergence in the kitchen."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from knowexec.executive.binding import BindingError, bind_segment
from knowexec.executive.runner import SUCCEEDED, RunOptions, run_task
from knowexec.executive.vocabulary import default_vocabulary
from knowexec.knowledge.gmm import write_lasa_gmm
from knowexec.knowledge.loader import load_spec_file
from knowexec.knowledge.spec import IOSpec, Model, ModelFile, ObjectSpec, SegmentSpec, TaskSpec
from knowexec.learners.cds import exp_so3, fit_cds, log_so3, write_cds
from knowexec.learners.gmm import fit_gmm
from knowexec.primitives.adapters import WrenchThroughImpedance
from knowexec.primitives.base import ResolvedSegment
from knowexec.primitives.ds_motion import CDSMotion, CDSMotionParameters
from knowexec.world.dough_table import DoughTableParams, DoughTableWorld
from knowexec.world.kitchen import OVEN_POSE, KitchenParams, KitchenWorld

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "learners"))
from cds_demos import demonstrations  # noqa: E402

PANCAKE = REPO.parent / "shared" / "data" / "robohow-pancake"
VOCAB = default_vocabulary()
XYZ = ("x", "y", "z")


def _cds(folder: Path, dt: float | None = None) -> Model:
    names = write_cds(folder, fit_cds(*demonstrations(6, seed=1, dt=0.02), 0.02, seed=0))
    kinds = (("Master", "Position", "Velocity"), ("Slave", "Orientation", "Velocity"), ("Coupling", "Other", "Other"))
    return Model("CDS", tuple(ModelFile(n, folder / n, IOSpec(i, XYZ), IOSpec(o, XYZ), dt, g)
                              for n, (g, i, o) in zip(names, kinds)))


def _gmr(folder: Path, name: str, inputs: tuple[str, ...], output: str, dims: tuple[str, ...],
         data: np.ndarray, phase: int | None = None) -> Model:
    write_lasa_gmm(folder / name, fit_gmm(data, max_components=2, seed=0))
    return Model("GMR", (ModelFile(name, folder / name, IOSpec("Position Error", inputs), IOSpec(output, dims)),),
                 phase=phase)


def _force_model(folder: Path, name: str, newtons: float, phase: int | None = None) -> Model:
    """Position Error [x] -> Force [z]: a constant push of ``newtons`` (negative: down)."""
    rng = np.random.default_rng(len(name))
    x = rng.uniform(-0.3, 0.3, 400)
    return _gmr(folder, name, ("x",), "Force", ("z",), np.column_stack([x, newtons + rng.normal(0, 0.2, 400)]), phase)


def _segment(models, attractor, object_pose=np.eye(4), phase=None, **params) -> ResolvedSegment:
    return ResolvedSegment(id=1.0, attractor=attractor, attractor_local=attractor, threshold=0.002,
                           object_name="table", object_kind="rigid", object_pose=object_pose,
                           parameters=CDSMotionParameters(**params), models=tuple(models), phase=phase)


def _run(world, relay, seconds: float):
    obs = world.observe()
    relay.initialise(obs)
    rows = []
    for _ in range(int(round(seconds / world.dt))):
        cmd = relay.update(obs)
        world.step(cmd)
        obs = world.observe()
        rows.append((obs.t, *obs.position, *obs.force))
    return obs, np.array(rows)


def test_a_learned_cds_reaches_its_attractor_on_the_lwr(tmp_path):
    world = KitchenWorld(KitchenParams(seed=1))            # free space: the LWR with a spatula
    start = world.arm.tool_pose()
    # the attractor where the demonstrations' mean start is seen from it: e0 = (0.15, 0.05, 0.10)
    attractor = np.eye(4)
    attractor[:3, 3] = start[:3, 3] - np.array([0.15, 0.05, 0.10])
    o0 = demonstrations(1, seed=1, dt=0.02)[1][0][0]
    attractor[:3, :3] = start[:3, :3] @ exp_so3(o0).T            # R_a^T R_tool = exp(o0)
    primitive = CDSMotion.from_segment(_segment([_cds(tmp_path)], attractor))
    assert primitive.layout == "rotvec" and primitive.model_frame == "object"
    relay = WrenchThroughImpedance(primitive, rotational=primitive.rotational_stiffness,
                                   rotational_damping=primitive.rotational_damping)
    obs, rows = _run(world, relay, 3.5)
    assert np.linalg.norm(obs.position - attractor[:3, 3]) < 0.002          # the segment's threshold
    assert np.linalg.norm(log_so3(attractor[:3, :3].T @ obs.orientation)) < 0.05
    assert primitive.internals()["ds_speed"] < 0.01
    # the path is the learned one: the demonstrations pass e(1 s) ~ 0.05 m from the attractor
    e1 = np.linalg.norm(rows[999, 1:4] - attractor[:3, 3])
    assert 0.02 < e1 < 0.09


def test_the_force_model_presses_on_the_force_axis(tmp_path):
    world = DoughTableWorld(DoughTableParams(seed=2))
    start = world.arm.tool_pose()
    attractor = start.copy()
    attractor[:3, 3] = (0.30, 0.25, 0.015)              # beside the dough, 1 cm into the table (pin radius 2.5 cm)
    e = np.random.default_rng(0).uniform(-0.3, 0.3, (400, 3))
    soft_z = np.column_stack([e, np.full(400, 1500.0), np.full(400, 1500.0), np.full(400, 20.0)])
    soft_z[:, 3:] += np.random.default_rng(1).normal(0, 1.0, (400, 3))
    models = [_force_model(tmp_path, "force.txt", -20.0),
              _gmr(tmp_path, "stiff.txt", XYZ, "Stiffness", XYZ, soft_z)]
    primitive = CDSMotion.from_segment(_segment(models, attractor, attractor_gain=3.0))
    assert primitive.force_axes == (2,) and primitive.ds is None
    relay = WrenchThroughImpedance(primitive)
    obs, rows = _run(world, relay, 3.0)
    pressing = rows[rows[:, 0] > 2.5]
    # the tool pushes the table with the model's 20 N (plus K_z * 1 cm = 0.2 N of spring), sensed by the F/T
    assert np.mean(pressing[:, 6]) == pytest.approx(-20.0, abs=1.5)
    assert np.max(np.abs(pressing[:, 6] + 20.0)) < 3.0
    assert np.linalg.norm(obs.position[:2] - attractor[:2, 3]) < 0.002       # x, y still reached
    i = primitive.internals()
    assert i["force_ff_z"] == pytest.approx(-20.0, abs=0.5) and i["stiffness_z"] == pytest.approx(20.0, abs=2.0)
    assert i["stiffness_x"] == pytest.approx(1500.0, abs=5.0)


def test_the_floor_catches_a_push_that_finds_nothing_to_press(tmp_path):
    """The same 20 N push with ``floor_height`` 35 mm above the table (the pin's radius is
    25 mm): the tool stops at the floor, 1 cm above the table, and presses nothing."""
    world = DoughTableWorld(DoughTableParams(seed=2))
    attractor = world.arm.tool_pose().copy()
    attractor[:3, 3] = (0.30, 0.25, 0.015)
    primitive = CDSMotion.from_segment(_segment([_force_model(tmp_path, "force.txt", -20.0)], attractor,
                                                attractor_gain=3.0, stiffness=(1500.0, 1500.0, 20.0),
                                                floor_height=0.035, max_speed=0.15))   # a rolling pace
    obs, rows = _run(world, WrenchThroughImpedance(primitive), 3.0)
    held = rows[rows[:, 0] > 2.5]
    assert np.all(np.abs(held[:, 3] - 0.035) < 0.003)             # at the floor, not on the table (z = 0.025)
    assert np.max(np.abs(held[:, 6])) < 1.0                        # nothing sensed: the push was caught
    assert rows[:, 3].min() > 0.028                                # caught 3 mm above the table on the way down
    assert primitive.internals()["force_ff_z"] == pytest.approx(-20.0, abs=0.5)   # the model still asks 20 N


@pytest.mark.parametrize("gain, expected", [(0.0, -15.0), (1.0, -17.5)])
def test_force_feedback_shrinks_what_the_spring_takes_off_the_push(tmp_path, gain, expected):
    """The attractor 1 cm above where the pin rests on the table, K_z = 500 N/m: the spring
    takes 5 N off the model's 20 N; with the force feedback k_f the tool presses
    f_ff + K e / (1 + k_f) (statics of F = f_ff + K e + k_f (f_ff - F))."""
    world = DoughTableWorld(DoughTableParams(seed=2))
    attractor = world.arm.tool_pose().copy()
    attractor[:3, 3] = (0.30, 0.25, 0.035)
    primitive = CDSMotion.from_segment(_segment([_force_model(tmp_path, "force.txt", -20.0)], attractor,
                                                attractor_gain=3.0, stiffness=(1500.0, 1500.0, 500.0),
                                                max_speed=0.15, force_gain=gain))
    obs, rows = _run(world, WrenchThroughImpedance(primitive), 3.0)
    pressing = rows[rows[:, 0] > 2.5]
    assert np.mean(pressing[:, 6]) == pytest.approx(expected, abs=0.8)


def test_the_phase_picks_its_force_model(tmp_path):
    models = [_force_model(tmp_path, "f1.txt", -10.0, phase=1), _force_model(tmp_path, "f2.txt", -25.0, phase=2),
              _force_model(tmp_path, "f0.txt", -5.0)]
    attractor = np.eye(4)
    picked = {}
    for phase in (1, 2, 3, None):
        p = CDSMotion.from_segment(_segment(models, attractor, phase=phase))
        (m,) = p.force_models
        picked[phase] = (m.path.name, float(m.gmr.predict_one(np.zeros(1))[0]))
    assert picked[1][0] == "f1.txt" and picked[1][1] == pytest.approx(-10.0, abs=0.2)
    assert picked[2][0] == "f2.txt" and picked[2][1] == pytest.approx(-25.0, abs=0.2)
    assert picked[3][0] == picked[None][0] == "f0.txt"     # no model of that phase: the one without a phase
    only_phased = CDSMotion.from_segment(_segment(models[:2], attractor, phase=None))
    assert [m.path.name for m in only_phased.force_models] == ["f1.txt"]      # no phase known: the first


def test_bad_model_files_fail_when_the_segment_is_bound(tmp_path):
    good = _force_model(tmp_path, "force.txt", -20.0)
    (tmp_path / "broken.txt").write_text("2\n2\n0.5 0.5\n")
    broken = Model("GMR", (ModelFile("broken.txt", tmp_path / "broken.txt", IOSpec("Position Error", ("x",)),
                                     IOSpec("Force", ("z",))),))
    with pytest.raises(ValueError, match=r"broken.txt.*expected 16 numbers.*fix the model file"):
        CDSMotion.from_segment(_segment([good, broken], np.eye(4)))
    wrong_dims = Model("GMR", (ModelFile("force.txt", tmp_path / "force.txt", IOSpec("Position Error", XYZ),
                                         IOSpec("Force", ("z",))),))
    with pytest.raises(ValueError, match=r"force.txt: a GMR of input \['x', 'y', 'z'\].*needs a 4-dimensional"):
        CDSMotion.from_segment(_segment([wrong_dims], np.eye(4)))
    two_z = [good, _force_model(tmp_path, "force2.txt", -5.0)]
    with pytest.raises(ValueError, match="two force models give axis z"):
        CDSMotion.from_segment(_segment(two_z, np.eye(4)))
    # through the executive's binding (what kb validate's preflight runs): one error naming the file
    seg = SegmentSpec(id=1.0, object="world", attractor=np.eye(4), threshold=0.002, model=(broken,))
    task = TaskSpec(task="t", name=(), sequence=(1.0,), segments=(seg,), robot="lwr", world="dough_table")
    world = DoughTableWorld(DoughTableParams(seed=0))
    with pytest.raises(BindingError, match="broken.txt"):
        bind_segment(task, seg, {"world": ObjectSpec(object="world", kind="frame")}, world, VOCAB)


@pytest.fixture(scope="module")
def pancake():
    if not (PANCAKE / "reaching" / "constraints.yaml").is_file():
        pytest.skip(f"reference data absent: {PANCAKE} (the PR2 pancake specs of ../shared/data)")
    return PANCAKE


def test_the_pr2_pancake_specs_run_to_their_attractors_in_the_kitchen(pancake):
    names = ("reaching", "swipping", "flipping", "back")
    segments = tuple(load_spec_file(pancake / n / "constraints.yaml", VOCAB)[0] for n in names)
    task = TaskSpec(task="pancake_pr2", name=("oven",), sequence=(1.0, 2.0, 3.0, 4.0), segments=segments,
                    robot="lwr", world="pancake_kitchen")
    result = run_task(task, {"oven": ObjectSpec(object="oven", kind="rigid", pose=OVEN_POSE.copy())},
                      RunOptions(seed=0), VOCAB)
    assert result.status == SUCCEEDED, result.reason
    assert [s.segment_id for s in result.segments] == [1.0, 2.0, 3.0, 4.0]
    for s in result.segments:
        assert s.status == SUCCEEDED and s.final_distance < 0.002       # each spec's own threshold
        assert s.t_end - s.t_start < 10.0
    # back: the attractor's orientation too (at the position stop it is still converging; the
    # null space pulling toward the arm's rest posture leaves ~0.075 rad, ~0.01 without it)
    assert result.segments[-1].final_internals["angle_error"] < 0.1
