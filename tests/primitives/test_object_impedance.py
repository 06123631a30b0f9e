"""The object-level impedance controller (Appendix C eqs. 4-7, Appendix E eq. 17): the virtual
frame on numbers computed by hand, the torques by the Jacobian transpose, and in DART a planned
grasp of the cola can (Table I's 0.066 kg) lifted and held by it for 2 s at K and 2K."""
from __future__ import annotations

import numpy as np
import pytest

from knowexec.primitives.base import ParameterError, parameters_from
from knowexec.primitives.object_impedance import (
    ObjectImpedance,
    ObjectImpedanceError,
    ObjectImpedanceParameters,
    distribute_wrench,
    finger_torques,
    fingertip_distances,
    fingertips_and_jacobians,
    spring_forces,
    virtual_frame,
)
from knowexec.primitives.registry import PRIMITIVES
from knowexec.world.allegro import allegro_model
from knowexec.world.interface import Command

FILL = 0.05                 # kg of pepper: the can at 0.066 kg, one of Table I's weights
LIFT = 0.08                 # m the palm rises
HOLD_STEPS = 2000           # 2 s at 1 ms after the 0.5 s lift
K = 50.0                    # N/m; 2K = 100 (the thumb's joints saturate at 0.7 N m from about 150)


def test_the_virtual_frame_of_three_points_is_eq_7_and_eq_17():
    p = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 0.0]])
    origin, r = virtual_frame(p)
    # eq. 7: the mean (1, 1/3, 0); eq. 17: x = (p3 - p1)/|.| = e_x; z ~ (p2 - p1) x e_x = (1,1,0) x (1,0,0) = (0,0,-1)
    np.testing.assert_allclose(origin, [1.0, 1.0 / 3.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(r[:, 0], [1.0, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(r[:, 2], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(r[:, 1], [0.0, -1.0, 0.0], atol=1e-15)        # y = z x x
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0)
    # distances to the origin: sqrt(1 + 1/9), 2/3, sqrt(1 + 1/9)
    np.testing.assert_allclose(fingertip_distances(p, origin), [np.sqrt(10) / 3, 2.0 / 3.0, np.sqrt(10) / 3])


def test_collinear_fingertips_have_no_frame():
    with pytest.raises(ObjectImpedanceError, match="collinear"):
        virtual_frame(np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0]]))


def test_the_grasp_springs_are_eq_5_and_squeeze_toward_the_origin():
    p = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [2.0, 0.0, 0.0]])
    origin, _ = virtual_frame(p)
    k, rest = np.array([10.0, 20.0, 30.0]), np.array([0.5, 0.5, 0.5])
    f = spring_forces(p, origin, k, rest)
    d = fingertip_distances(p, origin)
    for i in range(3):
        u = (origin - p[i]) / d[i]
        np.testing.assert_allclose(f[i], k[i] * (d[i] - rest[i]) * u, atol=1e-14)
        assert f[i] @ (origin - p[i]) > 0.0                   # stretched past L: pulled in
    # at L = 0.5 |dp_i| with one K the springs' sum is zero (sum of dp_i is zero: internal forces)
    assert np.abs(spring_forces(p, origin, np.full(3, 7.0), 0.5 * d).sum(axis=0)).max() < 1e-14


def test_the_object_wrench_is_shared_with_its_sum_and_moment():
    p = np.array([[0.01, 0.02, 0.0], [0.03, -0.01, 0.01], [-0.02, 0.0, 0.02]])
    force, torque = np.array([0.1, -0.2, 0.6]), np.array([0.003, -0.001, 0.002])
    f = distribute_wrench(p, force, torque)
    r = p - p.mean(axis=0)
    np.testing.assert_allclose(f.sum(axis=0), force, atol=1e-14)
    np.testing.assert_allclose(np.cross(r, f).sum(axis=0), torque, atol=1e-14)


def test_the_compiled_kinematics_agree_with_the_hand_model_and_eq_6_is_the_transpose():
    model = allegro_model()
    rng = np.random.default_rng(0)
    for q in rng.uniform(model.q_lower, model.q_upper, size=(20, 12)):
        tips, jac = fingertips_and_jacobians(model, q)
        np.testing.assert_allclose(tips, model.fingertip_positions(q), atol=1e-14)
        np.testing.assert_allclose(jac, model.fingertip_jacobians(q), atol=1e-14)
    forces = rng.normal(size=(3, 3))
    tau = finger_torques(jac, forces)
    for f in range(3):
        np.testing.assert_allclose(tau[4 * f:4 * f + 4], jac[f].T @ forces[f], atol=1e-15)


def test_parameters_are_checked_and_the_primitive_is_registered():
    assert PRIMITIVES["object_impedance"] is ObjectImpedance
    params = parameters_from(ObjectImpedanceParameters, {"grasp_stiffness": [10, 20, 30], "rest_length": [0.02, 0.02, 0.03]})
    assert params.grasp_stiffness == (10.0, 20.0, 30.0) and params.rest_length == (0.02, 0.02, 0.03)
    with pytest.raises(ParameterError, match="grasp_stiffness"):
        parameters_from(ObjectImpedanceParameters, {"grasp_stiffness": [10, 20]})
    with pytest.raises(ParameterError, match="max_torque"):
        parameters_from(ObjectImpedanceParameters, {"max_torque": 0})


# ----------------------------------------------------------------------------- in DART

def _cache_dir(tmp_path_factory):
    """One reachability-table cache for the module (the table is built once, ~4 s)."""
    base = tmp_path_factory.getbasetemp() / "object_impedance_cache"
    base.mkdir(exist_ok=True)
    return base


#: A planned HFTS grasp of the cola can (``plan_usable_grasp``, 2*10^4-entry table, seed 0, the
#: hierarchy of 2026-12-20), kept as data: these tests are of the controller, and a planner that
#: changes must not change the grasp they hold (object frame; q in the hand's joint order).
CAN_GRASP = dict(
    q=[0.47, 1.0766840837984155, 0.044067352243630564, 0.7284822666141946, 0.23309143589065984, 1.062108011006583,
       0.11880773590277782, 0.6967599718903885, 1.3043914241572754, 0.018081040690968175, 0.15806658047820235,
       0.4457014565958827],
    palm_pose=[[-0.1403436667099422, -0.0753656786920033, -0.9872303022545966, 0.021781975123057764],
               [0.9835969296185315, 0.10350501630968346, -0.14772877730398165, -0.1148734135937869],
               [0.11331696810013005, -0.9917694924094141, 0.059603176648297944, 0.10898177871086413],
               [0.0, 0.0, 0.0, 1.0]],
    contacts=[[-0.030927128290964005, -0.011745619921946717, 0.02643763575917553],
              [-0.03126568510489837, -0.010846096045157634, 0.09903732853168101],
              [0.030755995788218783, 0.012200308074653178, 0.06846322758723485]],
    normals=[[-0.935905926757326, -0.35225004792123293, 0.0], [-0.935905926757326, -0.35225004792123293, 0.0],
             [0.9359059267573263, 0.3522500479212321, -0.0]],
)


@pytest.fixture(scope="module")
def can_grasp():
    """The cola can (0.066 kg) and the planned grasp of it above (as data)."""
    from types import SimpleNamespace

    from knowexec.world.allegro import allegro_model
    from knowexec.world.objects import grasp_object

    plan = SimpleNamespace(**{k: np.array(v, dtype=float) for k, v in CAN_GRASP.items()})
    return grasp_object("cola_can", fill_mass=FILL), plan, allegro_model()


def _hold(can_grasp, k: float) -> dict:
    """Close the planned grasp (position control, like hfts_grasp's stage 3), then hand over to
    object_impedance: lift LIFT in 0.5 s and hold 2 s. What was measured."""
    from knowexec.world.allegro import squeeze_configuration
    from knowexec.world.hand import GraspTableParams, GraspTableWorld

    obj, plan, model = can_grasp
    palm = plan.palm_pose.copy()
    world = GraspTableWorld(GraspTableParams(obj=obj, palm_pose=palm, q0=tuple(plan.q.tolist())), model)
    close = squeeze_configuration(model, plan.q, -(plan.normals @ palm[:3, :3]), 0.012)
    for _ in range(300):
        world.step(Command(hand_q=close, hand_pose=palm))
    prim = ObjectImpedance(ObjectImpedanceParameters(grasp_stiffness=(k, k, k), palm_displacement=(0.0, 0.0, LIFT)))
    prim.initialise(world.observe())
    z0 = world.object.pose()[2, 3]
    rise, norms, contacts = [], [], []
    for n in range(500 + HOLD_STEPS):
        world.step(prim.update(world.observe()))
        if n >= 500:
            touching, forces = world.fingertip_contacts()
            rise.append(world.object.pose()[2, 3] - z0)
            norms.append(np.linalg.norm(forces, axis=1))
            contacts.append(touching)
    touching, forces = world.fingertip_contacts()
    s = prim.state
    rot = world.hand.palm_pose()[:3, :3]
    return dict(rise=np.array(rise), norms=np.array(norms), contacts=np.array(contacts), sensed=forces,
                commanded=(s.spring + s.manipulation) @ rot.T, distances=s.distances, rest=prim.rest.copy(),
                start=prim.start_distances.copy(), torques=s.torques, internals=prim.internals(),
                weight=obj.total_mass * 9.81, progress=prim.progress_text())


@pytest.fixture(scope="module")
def holds(can_grasp):
    return {k: _hold(can_grasp, k) for k in (K, 2 * K)}


@pytest.mark.parametrize("k", [K, 2 * K])
def test_the_controller_holds_the_lifted_can_for_2_s(holds, k):
    h = holds[k]
    # three fingertips on it throughout: every tick but DART's one-step contact flicker (seen at 2K: one tick of 2000)
    assert np.all(h["contacts"].mean(axis=0) > 0.995), h["contacts"].mean(axis=0)
    assert h["contacts"][-1].all()
    assert h["rise"].min() > 0.8 * LIFT                              # it came up with the palm
    assert np.ptp(h["rise"]) < 0.005                                 # and stayed there 2 s
    assert np.abs(h["torques"]).max() < 0.7                          # no joint at its cap
    springs = k * (h["distances"] - h["rest"])                       # eq. 5's K_i (|dp_i| - L_i), from the state
    assert h["progress"] == "grasp springs (" + ", ".join(f"{f:.2f}" for f in springs) + ") N"   # the live line


def test_the_contact_forces_grow_with_k(holds):
    f1 = holds[K]["norms"][-500:].mean(axis=0)
    f2 = holds[2 * K]["norms"][-500:].mean(axis=0)
    ratio = f2 / f1
    assert np.all(ratio > 1.5), ratio
    assert np.all(ratio < 2.5), ratio


@pytest.mark.parametrize("k", [K, 2 * K])
def test_at_rest_the_fingertip_forces_balance_the_springs_and_the_weight(holds, k):
    """The equilibrium, stated: each finger is static, so the contact force on its fingertip is
    minus what the controller commands (eq. 6's transpose: tau = J^T f); the can is static, so
    the commanded forces sum to its weight, upward (the object impedance's K_t carries it: the
    springs' forces are internal). The distances moved toward L_i from where they started and
    stopped where the springs' stretch K_i (|dp_i| - L_i) presses the can."""
    h = holds[k]
    sensed, commanded, w = h["sensed"], h["commanded"], h["weight"]
    scale = np.linalg.norm(commanded, axis=1)
    assert np.all(np.linalg.norm(sensed + commanded, axis=1) < 0.25 * scale + 0.1), (sensed, commanded)
    total = commanded.sum(axis=0)
    assert total[2] == pytest.approx(w, rel=0.3)
    # sideways the sum is not quite zero: eq. 6 maps the force at the fingertip's centre, the can
    # is touched 14 mm from it, and the friction forces' moment there is carried by the joints
    assert np.linalg.norm(total[:2]) < 0.1 * scale.sum()
    moved = h["start"] - h["distances"]
    assert np.all(moved >= -0.002)                                  # none went away from L
    assert np.all(h["distances"] > h["rest"])                       # the can keeps them out: squeezing
    stretch = k * (h["distances"] - h["rest"])
    assert np.all(stretch > 0.3)                                     # N: a real squeeze
    signals = h["internals"]
    np.testing.assert_allclose([signals[f"spring{i}"] for i in (1, 2, 3)], stretch, rtol=1e-9)
    np.testing.assert_allclose([signals[f"K{i}"] for i in (1, 2, 3)], [k] * 3)


def test_without_an_object_the_distances_settle_at_l(can_grasp):
    """No object in reach (it stands 0.3 m away): nothing but the springs, so |dp_i| -> L_i:
    exactly with the joints' Coulomb friction and the object impedance off (nothing else pulls);
    with both on (HandParams' 0.002 N m; the VF held where it started), until the springs'
    remaining force K |dp_i - L_i| is what the friction holds at the fingertip (0.1 N)."""
    from knowexec.world.hand import GraspTableParams, GraspTableWorld, HandParams, default_palm_pose

    obj, plan, model = can_grasp
    away = np.eye(4)
    away[:2, 3] = (0.3, 0.3)
    tips, _ = fingertips_and_jacobians(model, plan.q)
    origin, _ = virtual_frame(tips)
    start = fingertip_distances(tips, origin)
    rest = 0.85 * start
    k = 2 * K
    bare = {"object_stiffness": 0.0, "object_rotational_stiffness": 0.0}
    for friction, gains, tolerance in ((0.0, bare, 5e-5), (0.002, {}, 0.1 / k)):
        world = GraspTableWorld(GraspTableParams(obj=obj, object_pose=away, palm_pose=default_palm_pose(0.3),
                                                 q0=tuple(plan.q.tolist()), hand=HandParams(joint_friction=friction)),
                                model)
        prim = ObjectImpedance(ObjectImpedanceParameters(grasp_stiffness=(k, k, k), rest_length=tuple(rest.tolist()),
                                                         **gains))
        prim.initialise(world.observe())
        for _ in range(1000):
            world.step(prim.update(world.observe()))
        assert not world.fingertip_contacts()[0].any()
        np.testing.assert_allclose(prim.state.distances, rest, atol=tolerance, err_msg=f"joint friction {friction}")
        assert np.all(np.abs(prim.state.distances - rest) < 0.15 * (start - rest))


SPEC = """\
object: can
kind: rigid
mesh: cola_can
---
task: grasp_and_lift_can
name: [can]
world: grasp_table
robot: allegro
sequence: [1, 2]
segments:
  - id: 1
    object: can
    primitive: hfts_grasp
    attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]
    threshold: 0.01
    stop: {fingertips_touching: {count: 3, force: 0.3}}
    timeout: 8
    parameters: {table_size: 20000, seed: 0, max_runs: 10}
  - id: 2
    object: can
    primitive: object_impedance
    attractor: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]
    threshold: 0.01
    stop: {object_raised: {object: can, height: 0.04}}
    timeout: 3
    parameters: {grasp_stiffness: [50, 50, 50], palm_displacement: [0, 0, 0.08]}
"""


def test_under_the_plan_tree_hfts_grasp_then_object_impedance_lifts_the_can(tmp_path, tmp_path_factory, monkeypatch,
                                                                            can_grasp):
    from knowexec.executive.runner import SUCCEEDED, RunOptions, run_task
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.loader import load_spec_file

    monkeypatch.setenv("KNOWEXEC_CACHE", str(_cache_dir(tmp_path_factory)))     # the table can_grasp built
    path = tmp_path / "lift.yaml"
    path.write_text(SPEC, encoding="utf-8")
    obj, task = load_spec_file(path, default_vocabulary())
    result = run_task(task, {"can": obj}, RunOptions(seed=0))
    assert result.status == SUCCEEDED, result.reason
    grasp, lift = result.segments
    assert lift.status == SUCCEEDED
    assert result.world.truth()["object_z"] > 0.04
    signals = lift.final_internals
    assert set(ObjectImpedance.signals) <= set(signals)
    assert [signals[f"K{i}"] for i in (1, 2, 3)] == [50.0, 50.0, 50.0]
    assert all(signals[f"dist{i}"] > signals[f"L{i}"] > 0.0 for i in (1, 2, 3))


def test_the_object_stiffness_may_be_diagonal_in_the_object_frame():
    # Appendix C, Section V-B: a diagonal stiffness in the object's frame (k_tx, k_ty, k_tz).
    from scipy.spatial.transform import Rotation

    from knowexec.primitives.object_impedance import ObjectImpedanceParameters, axis_gains

    frame = Rotation.from_euler("xyz", (0.3, -0.5, 1.1)).as_matrix()
    k = (20.0, 240.0, 30.0)
    gains = axis_gains(k, frame)
    np.testing.assert_allclose(gains @ frame[:, 1], 240.0 * frame[:, 1])      # stiff along the object's y
    np.testing.assert_allclose(gains @ frame[:, 0], 20.0 * frame[:, 0])
    np.testing.assert_allclose(gains, gains.T)
    np.testing.assert_allclose(axis_gains(50.0, frame), 50.0 * np.eye(3))
    ObjectImpedanceParameters(object_stiffness=k, object_rotational_stiffness=(0.07, 0.34, 0.07))
    with pytest.raises(ValueError, match="object_stiffness needs one number or 3"):
        ObjectImpedanceParameters(object_stiffness=(1.0, 2.0))
    with pytest.raises(ValueError, match=r"object_rotational_stiffness\[1\]"):
        ObjectImpedanceParameters(object_rotational_stiffness=(0.1, -1.0, 0.1))


def test_the_workspace_needs_the_object_frame_and_its_gain_is_checked(tmp_path):
    # eq. 10's workspace is learned in the object's frame: a VF-frame controller refuses it
    from types import SimpleNamespace

    from knowexec.learners.object_stiffness import fit_workspace
    from knowexec.primitives.object_impedance import WORKSPACE_MODELTYPE, workspace_of

    with pytest.raises(ValueError, match="workspace_gain"):
        ObjectImpedanceParameters(workspace_gain=-1.0)
    samples = np.random.default_rng(0).normal(size=(500, 6)) * np.array([1e-3] * 3 + [1.0] * 3)
    fit_workspace(samples, max_components=1).save(tmp_path / "ws")
    files = (SimpleNamespace(path=str(tmp_path / "ws" / "gmm.txt")), SimpleNamespace(path=str(tmp_path / "ws" / "workspace.json")))
    seg = SimpleNamespace(id=2.0, models=(SimpleNamespace(modeltype=WORKSPACE_MODELTYPE, modelfile=files),))
    ws = workspace_of(seg)
    assert ws is not None and ws.gmm.dim == 6
    assert workspace_of(SimpleNamespace(id=2.0, models=())) is None
    with pytest.raises(ObjectImpedanceError, match="stiffness_frame: object") as info:
        ObjectImpedance(ObjectImpedanceParameters(), ws)
    assert info.value.field == "parameters.stiffness_frame"
    prim = ObjectImpedance(ObjectImpedanceParameters(stiffness_frame="object"), ws)
    assert prim.signals[-1] == "workspace_s" and "obj_dyaw" in prim.signals
    assert "workspace_s" not in ObjectImpedance().signals                  # the VF-frame controller's are as before
    (tmp_path / "ws" / "workspace.json").write_text("[]")
    with pytest.raises(ObjectImpedanceError, match="object_workspace") as info:
        workspace_of(seg)
    assert info.value.field == "model"
    (tmp_path / "ws" / "workspace.json").unlink()
    fit_workspace(samples, max_components=1).save(tmp_path / "ws")
    (tmp_path / "ws" / "gmm.txt").write_text("1 2 3\n")                    # a GMM file that does not parse
    with pytest.raises(ObjectImpedanceError, match="gmm.txt") as info:
        workspace_of(seg)
    assert info.value.field == "model"
