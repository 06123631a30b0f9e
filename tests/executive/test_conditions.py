"""Each stop condition, compiled against a segment context and fed observations."""
import numpy as np
import pytest

from knowexec.executive.conditions import ConditionContext, ConditionError, compile_condition
from knowexec.knowledge.spec import Condition
from knowexec.world.interface import ObjectState, Observation

DRAWER_POSE = np.array([[0, -1, 0, 0.5], [1, 0, 0, 0.0], [0, 0, 1, 0.4], [0, 0, 0, 1.0]])  # x axis = world y


def ctx(**kw):
    base = dict(t_start=1.0, attractor_position=np.array([0.5, 0.1, 0.4]), threshold=0.002,
                object_poses={"drawer": DRAWER_POSE}, start_position=np.array([0.5, 0.0, 0.4]),
                where="task t, segment 1, stop")
    base.update(kw)
    return ConditionContext(**base)


def obs(t=1.0, p=(0.5, 0.0, 0.4), v=(0.0, 0.0, 0.0), f=(0.0, 0.0, 0.0), area=None):
    objects = {"drawer": ObjectState(pose=DRAWER_POSE)}
    if area is not None:
        objects["dough"] = ObjectState(pose=np.eye(4), area=area)
    return Observation(t, np.array(p, float), np.array(v, float), np.array(f, float), objects)


def test_attractor_reached_uses_segment_threshold_by_default():
    check = compile_condition(Condition("attractor_reached"), ctx())
    assert not check(obs(p=(0.5, 0.097, 0.4)), {})
    assert check(obs(p=(0.5, 0.0985, 0.4)), {})


def test_attractor_reached_own_threshold():
    check = compile_condition(Condition("attractor_reached", {"threshold": 0.01}), ctx())
    assert check(obs(p=(0.5, 0.092, 0.4)), {})
    assert not check(obs(p=(0.5, 0.08, 0.4)), {})


def test_force_above_and_below_world_axis_and_norm():
    above = compile_condition(Condition("force_above", {"axis": "z", "value": 5.0}), ctx())
    below = compile_condition(Condition("force_below", {"axis": "z", "value": 5.0}), ctx())
    assert above(obs(f=(0, 0, 6.0)), {}) and not below(obs(f=(0, 0, 6.0)), {})
    assert not above(obs(f=(9.0, 0, 4.0)), {}) and below(obs(f=(9.0, 0, 4.0)), {})
    norm = compile_condition(Condition("force_above", {"axis": "norm", "value": 5.0}), ctx())
    assert norm(obs(f=(3.0, 4.0, 0.1)), {})


def test_force_in_object_frame():
    # the drawer's x axis is the world's y axis: a pull along world y is +x in the drawer frame
    check = compile_condition(Condition("force_above", {"axis": "x", "value": 5.0, "frame": "drawer"}), ctx())
    assert check(obs(f=(0.0, 6.0, 0.0)), {})
    assert not check(obs(f=(6.0, 0.0, 0.0)), {})


def test_position_past_in_direction_from_start():
    opening = compile_condition(Condition("position_past", {"axis": "x", "value": 0.10, "object": "drawer"}), ctx())
    assert not opening(obs(p=(0.5, 0.05, 0.4)), {})
    assert opening(obs(p=(0.5, 0.101, 0.4)), {})
    closing = compile_condition(Condition("position_past", {"axis": "x", "value": 0.01, "object": "drawer"}),
                                ctx(start_position=np.array([0.5, 0.10, 0.4])))
    assert not closing(obs(p=(0.5, 0.05, 0.4)), {})
    assert closing(obs(p=(0.5, 0.005, 0.4)), {})


def test_speed_below_must_hold_for_its_duration():
    check = compile_condition(Condition("speed_below", {"value": 0.01, "for": 0.2}), ctx())
    assert not check(obs(t=1.0, v=(0.0, 0.005, 0)), {})
    assert not check(obs(t=1.1, v=(0.0, 0.005, 0)), {})
    assert not check(obs(t=1.15, v=(0.0, 0.05, 0)), {})     # broken: timer restarts
    assert not check(obs(t=1.2, v=(0.0, 0.001, 0)), {})
    assert not check(obs(t=1.35, v=(0.0, 0.001, 0)), {})
    assert check(obs(t=1.4, v=(0.0, 0.001, 0)), {})


def test_elapsed_counts_from_segment_start():
    check = compile_condition(Condition("elapsed", {"seconds": 2.0}), ctx(t_start=1.0))
    assert not check(obs(t=2.9), {})
    assert check(obs(t=3.0), {})


def test_area_at_least_reads_object_area():
    check = compile_condition(Condition("area_at_least", {"object": "dough", "value": 0.045}), ctx())
    assert not check(obs(area=0.02), {})
    assert check(obs(area=0.046), {})
    with pytest.raises(ConditionError, match="no area"):
        check(obs(), {})


def test_stable_below_reads_primitive_signal():
    check = compile_condition(Condition("stable_below", {"log_likelihood": -100.0, "for": 0.0}), ctx())
    assert check(obs(), {"log_likelihood": -150.0})
    assert not check(obs(), {"log_likelihood": -50.0})
    with pytest.raises(ConditionError, match="log_likelihood"):
        check(obs(), {})


def test_all_and_any_evaluate_every_child():
    leaf_a = Condition("attractor_reached", {"threshold": 0.01})
    leaf_b = Condition("speed_below", {"value": 0.01, "for": 0.1})
    both = compile_condition(Condition("all", children=(leaf_a, leaf_b)), ctx())
    either = compile_condition(Condition("any", children=(leaf_a, leaf_b)), ctx())
    far_slow = dict(p=(0.5, 0.0, 0.4), v=(0, 0, 0))
    near_slow = dict(p=(0.5, 0.1, 0.4), v=(0, 0, 0))
    assert not both(obs(t=1.0, **far_slow), {}) and not either(obs(t=1.0, **far_slow), {})
    # the speed timer kept running inside both combinators although the first child failed
    assert either(obs(t=1.1, **far_slow), {})
    assert both(obs(t=1.1, **near_slow), {})
    assert "and" in both.describe() and "or" in either.describe()


def test_nested_combination():
    cond = Condition("any", children=(
        Condition("elapsed", {"seconds": 100.0}),
        Condition("all", children=(Condition("attractor_reached"), Condition("force_below", {"axis": "norm", "value": 1.0}))),
    ))
    check = compile_condition(cond, ctx())
    assert check(obs(p=(0.5, 0.1, 0.4), f=(0.1, 0, 0)), {})
    assert not check(obs(p=(0.5, 0.1, 0.4), f=(2.0, 0, 0)), {})


@pytest.mark.parametrize("cond, message", [
    (Condition("force_above", {"axis": "w", "value": 1.0}), "axis must be"),
    (Condition("force_above", {"axis": "x", "value": "high"}), "must be a number"),
    (Condition("position_past", {"axis": "x", "value": 0.1, "object": "fridge"}), "not an object of this task"),
    (Condition("all"), "non-empty"),
    (Condition("teleported"), "unknown condition"),
])
def test_unresolvable_conditions_name_the_segment(cond, message):
    with pytest.raises(ConditionError, match=message) as err:
        compile_condition(cond, ctx())
    assert "task t, segment 1, stop" in str(err.value)


def test_force_above_on_the_commanded_force():
    from knowexec.world.interface import Command

    check = compile_condition(Condition("force_above", {"axis": "norm", "value": 150.0, "source": "command"}), ctx())
    assert "commanded force norm > 150 N" == check.describe()
    sensed_small = obs(f=(1.0, 0.0, 0.0))
    assert check(sensed_small, {}, Command(force=np.array([0.0, 200.0, 0.0])))      # the command counts
    assert not check(obs(f=(500.0, 0, 0)), {}, Command(force=np.array([10.0, 0.0, 0.0])))  # not the sensed
    assert not check(sensed_small, {}, None)                                        # before any command
    sensed = compile_condition(Condition("force_above", {"axis": "norm", "value": 150.0, "source": "sensed"}), ctx())
    assert sensed(obs(f=(500.0, 0, 0)), {}, Command(force=np.zeros(3)))


def test_the_source_argument_is_in_the_generated_schema_and_refused_when_wrong(tmp_path):
    from knowexec.executive.vocabulary import default_vocabulary
    from knowexec.knowledge.errors import SpecError
    from knowexec.knowledge.loader import parse_condition
    from knowexec.knowledge.vocabulary import condition_schema

    vocab = default_vocabulary()
    args = condition_schema(vocab)["properties"]["force_above"]["properties"]
    assert args["source"]["enum"] == ["sensed", "command"]
    cond = {"force_above": {"axis": "norm", "value": 150.0, "source": "command"}}
    assert parse_condition(cond, vocab).args["source"] == "command"
    with pytest.raises(SpecError, match="one of sensed or command"):
        parse_condition({"force_above": {"axis": "norm", "value": 1.0, "source": "guess"}}, vocab)
    with pytest.raises(ConditionError, match="source must be one of sensed or command"):
        compile_condition(Condition("force_above", {"axis": "x", "value": 1.0, "source": "guess"}), ctx())


def test_explain_says_how_far_a_condition_is_and_when_it_is_just_outside():
    check = compile_condition(Condition("all", children=(
        Condition("attractor_reached", {"threshold": 0.01}), Condition("speed_below", {"value": 0.005, "for": 0.2}))),
        ctx())
    o = obs(p=(0.5, 0.1 - 0.0105, 0.4), v=(0.0, 0.001, 0.0))
    check(o, {})
    text = check.explain(o, {})
    assert "attractor at 10.5 mm (limit 10 mm), just outside" in text
    assert "speed 1 mm/s (limit 5 mm/s), below it for 0 s of 0.2 s" in text
    far = compile_condition(Condition("attractor_reached", {"threshold": 0.01}), ctx())
    assert "just outside" not in far.explain(obs(p=(0.5, 0.05, 0.4)), {})


def test_holding_names_the_branches_that_hold():
    either = compile_condition(Condition("any", children=(
        Condition("elapsed", {"seconds": 100.0}), Condition("force_above", {"axis": "z", "value": 5.0}))), ctx())
    o = obs(f=(0.0, 0.0, 6.0))
    assert either(o, {}) and either.holding(o, {}) == ["force z > 5 N"]


def _hand_obs(touching: list[float], object_z: float = 0.0):
    from knowexec.world.interface import FingertipState, HandState
    tips = {f"f{i}": FingertipState(pose=np.eye(4), contact=force > 0, force=np.array([0.0, 0.0, force]))
            for i, force in enumerate(touching)}
    pose = np.eye(4)
    pose[2, 3] = object_z
    o = obs()
    o.objects["spray"] = ObjectState(pose=pose)
    o.hand = HandState(q=np.zeros(12), dq=np.zeros(12), fingertips=tips)
    return o


def test_fingertips_touching_counts_the_tips_that_press_enough():
    check = compile_condition(Condition("fingertips_touching", {"count": 3, "force": 0.5}), ctx())
    assert not check(_hand_obs([1.0, 0.7, 0.0]), {})              # two touch
    assert not check(_hand_obs([1.0, 0.7, 0.2]), {})              # the third too lightly
    assert check(_hand_obs([1.0, 0.7, 0.6]), {})
    assert "2 touching" in check.explain(_hand_obs([1.0, 0.7, 0.0]), {})
    with pytest.raises(ConditionError, match="no hand"):
        check(obs(), {})
    with pytest.raises(ConditionError, match="contact"):
        compile_condition(Condition("fingertips_touching", {"count": 3}), ctx(senses=frozenset({"position"})))


def test_fingertips_touching_held_for_a_while():
    from knowexec.world.interface import FingertipState, HandState

    check = compile_condition(Condition("fingertips_touching", {"count": 3, "force": 0.3, "for": 0.3}), ctx())
    tip = FingertipState(pose=np.eye(4), contact=True, force=np.array([0.0, 0.0, 0.5]))
    state = obs()
    state.hand = HandState(q=np.zeros(12), dq=np.zeros(12), fingertips={"a": tip, "b": tip, "c": tip})
    for t, expected in ((1.0, False), (1.2, False), (1.31, True)):
        state.t = t
        assert check(state, {}) is expected, t
    loose = FingertipState(pose=np.eye(4), contact=True, force=np.array([0.0, 0.0, 0.1]))
    state.hand.fingertips["c"] = loose
    state.t = 1.4
    assert not check(state, {})                                  # the timer starts over
    state.hand.fingertips["c"] = tip
    state.t = 1.5
    assert not check(state, {})
    assert "for 0.3 s" in check.describe()


def test_object_raised_from_where_it_was_at_the_first_tick():
    check = compile_condition(Condition("object_raised", {"object": "drawer", "height": 0.04}), ctx())
    state = obs()
    assert not check(state, {})                                   # its height now is the reference
    state.objects["drawer"] = ObjectState(pose=DRAWER_POSE + np.array([[0, 0, 0, 0]] * 2 + [[0, 0, 0, 0.039]] + [[0] * 4]))
    assert not check(state, {})
    state.objects["drawer"] = ObjectState(pose=DRAWER_POSE + np.array([[0, 0, 0, 0]] * 2 + [[0, 0, 0, 0.041]] + [[0] * 4]))
    assert check(state, {})
    with pytest.raises(ConditionError, match="not an object of this task"):
        compile_condition(Condition("object_raised", {"object": "cup", "height": 0.04}), ctx())


def _in_hand(palm_z: float, object_z: float):
    """An observation of a palm at height palm_z holding the 'drawer' (any task object) at object_z."""
    from knowexec.world.interface import HandState

    state = obs()
    palm = np.eye(4)
    palm[2, 3] = palm_z
    pose = DRAWER_POSE.copy()
    pose[2, 3] = object_z
    state.objects["drawer"] = ObjectState(pose=pose)
    state.hand = HandState(q=np.zeros(12), dq=np.zeros(12), palm_pose=palm)
    return state


def test_object_dropped_is_a_move_relative_to_the_palm():
    check = compile_condition(Condition("object_dropped", {"object": "drawer", "distance": 0.02}), ctx())
    assert not check(_in_hand(0.30, 0.20), {})                    # the reference: 10 cm below the palm
    assert not check(_in_hand(0.38, 0.28), {})                    # lifted together: not a drop
    assert not check(_in_hand(0.38, 0.261), {})                   # slipped 19 mm
    assert check(_in_hand(0.38, 0.259), {})                       # slipped 21 mm
    assert "moved 21.0 mm" in check.explain(_in_hand(0.38, 0.259), {})
    late = compile_condition(Condition("object_dropped", {"object": "drawer", "distance": 0.02, "after": 0.5}), ctx())
    first = _in_hand(0.30, 0.20)
    assert not late(first, {})                                      # t = 1.0: the segment's first tick
    lagging = _in_hand(0.38, 0.20)                                  # a lift's lag of 8 cm, 0.2 s in: not yet watched
    lagging.t = 1.2
    assert not late(lagging, {})
    settled = _in_hand(0.38, 0.28)
    settled.t = 1.5                                                 # 0.5 s in: the reference
    assert not late(settled, {})
    slipped = _in_hand(0.38, 0.259)
    slipped.t = 2.0
    assert late(slipped, {})
    with pytest.raises(ConditionError, match="no palm pose"):
        fresh = compile_condition(Condition("object_dropped", {"object": "drawer"}), ctx())
        fresh(obs(), {})
