"""Ground truth through the shared checker: holding(X), on(X, Y), near(X), "no obstacle in the front"."""

import pytest

from language import Predicate, render_constraint
from services.sim import predicates
from services.sim.predicates import ConstraintCheckError
from services.sim.scenes.room_obstacles import APPEAR_AHEAD_M
from tests.sim.room.conftest import room_session, run_skill

OBSTACLE_FREE = "no obstacle in the front"


def satisfied(session, *texts: str) -> list[bool]:
    return [r.satisfied for r in session.check(list(texts)).results]


def test_admissible_constraints_are_canonical_texts_the_checker_understands():
    for task in ("obstacle_avoidance", "move_box", "prepare_food"):
        session = room_session(task, 1)
        texts = session.info().admissible_constraints
        assert texts and len(texts) == len(set(texts))
        assert len(session.check(texts[:32]).results) == min(32, len(texts))
    assert OBSTACLE_FREE in room_session("obstacle_avoidance", 1).info().admissible_constraints


def test_holding_and_on_follow_a_move_box_episode():
    session = room_session("move_box", 3)
    box = session.scene.task_def.box
    holding = render_constraint(Predicate("holding", (box,)))
    on_a, on_b = f"The {box} is on place A", f"The {box} is on place B"
    assert satisfied(session, holding, on_a, on_b) == [False, True, False]
    run_skill(session, f"Go to {box}")
    assert satisfied(session, f"The robot is near {box}", "The robot is near place B") == [True, False]
    run_skill(session, f"Pick up {box}")
    assert satisfied(session, holding, on_a, "The robot is not holding " + box) == [True, False, False]
    run_skill(session, "Go to place B")
    run_skill(session, f"Put {box} on place B")
    session.step(0.4)
    assert satisfied(session, holding, on_b) == [False, True]


def test_predicates_in_the_state_use_display_names():
    state = room_session("move_box", 0).state()
    names = {(p.name, tuple(p.args)) for p in state.predicates}
    assert any(args[-1:] == ("place B",) for _, args in names)
    assert all(a != "place b" for _, args in names for a in args)


def test_an_obstacle_appearing_ahead_makes_the_constraint_false_within_one_tick():
    session = room_session("obstacle_avoidance", 0, obstacle_density=1.0, params={"finish_distance_m": 12})
    assert satisfied(session, OBSTACLE_FREE) == [True]
    session.start_skill("Go forward")
    appeared_at = None
    while appeared_at is None and session.sim_time < 20:
        step = session.step(0.2)  # the monitor's period (Δt = 0.2 s)
        events = [e for e in step.events if e.kind == "obstacle_appeared"]
        if events:
            appeared_at = events[0].sim_time_s
            assert step.sim_time_s - appeared_at <= 0.2 + 1e-9
            assert satisfied(session, OBSTACLE_FREE, "There is an obstacle in the front") == [False, True]
        else:
            assert satisfied(session, OBSTACLE_FREE) == [True]
    assert appeared_at is not None


def test_stopping_on_detection_leaves_room_and_a_turn_clears_the_path():
    session = room_session("obstacle_avoidance", 0, obstacle_density=1.0, params={"finish_distance_m": 12})
    session.start_skill("Go forward")
    while satisfied(session, OBSTACLE_FREE) == [True]:
        session.step(0.2)
    session.abort()
    session.step(1.0)
    obstacle = next(b for b in session.state().bodies if b.name.startswith("obstacle"))
    gap = obstacle.pos[0] - session.scene.robot.xy()[0]
    assert gap > APPEAR_AHEAD_M - 0.8  # stopped well short of it
    status, _ = run_skill(session, "Turn left")
    assert status.state == "succeeded"
    assert satisfied(session, OBSTACLE_FREE) == [True]
    x_obstacle = obstacle.pos[0]
    status, events = run_skill(session, "Go forward 6m")
    assert status.state == "succeeded"
    assert "collision" not in [e.kind for e in events]
    assert session.scene.robot.xy()[0] > x_obstacle


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("The apple is in the plate", "no containers"),
        ("The robot is holding plate", "cannot be held"),
        ("The apple is on the banana", "nothing is put on the banana"),
        ("The robot is holding sushi", "unknown object"),
    ],
)
def test_constraints_the_room_cannot_judge_are_refused_with_the_reason(text, words):
    scene = room_session("prepare_food", 0, params={"foods": ["apple", "banana"]}).scene
    with pytest.raises(ConstraintCheckError) as err:
        predicates.check(scene, ["The robot is holding apple", text])
    assert err.value.index == 1 and words in err.value.reason
