"""The one parser of goals: canonical instructions both ways, the sim's spellings, the checks' reasons."""

import pytest

from language.goals import GoalError, canonical_instruction, check_goal, goal_of, mentions, parse_goal
from language.scenes import scene_vocabulary

TABLETOP, ROOM = scene_vocabulary("tabletop"), scene_vocabulary("room")


@pytest.mark.parametrize(
    ("text", "goal"),
    [
        ("Stack blocks in the order of blue, red, and green", goal_of("stack_in_order", ("blue block", "red block", "green block"))),  # noqa: E501
        ("stack the blocks in order of blue and red.", goal_of("stack_in_order", ("blue block", "red block"))),
        ("Pick the red block and place it in the fixture", goal_of("pick_place", ("red block",))),
        ("Place the red block into the fixture", goal_of("pick_place", ("red block",))),
        ("Reach the finish line which is 15m in front of you", goal_of("obstacle_avoidance", distance_m=15.0)),
        ("reach finish line that is 12 meters ahead", goal_of("obstacle_avoidance", distance_m=12.0)),
        ("Move the red box from place A to place B", goal_of("move_box", ("red box",))),
        ("Collect the apple, banana and lemon onto the plate", goal_of("prepare_food", ("apple", "banana", "lemon"))),
    ],
)  # fmt: skip
def test_the_sims_spellings_parse_to_their_goal_and_the_canonical_wording_reads_back(text, goal):
    assert parse_goal(text) == goal
    assert parse_goal(canonical_instruction(goal)) == goal
    check_goal(goal, TABLETOP if goal.scene == "tabletop" else ROOM)


def test_a_free_form_instruction_is_no_canonical_one():
    with pytest.raises(GoalError, match="is not a canonical instruction"):
        parse_goal("stack blue red green")


@pytest.mark.parametrize(
    ("goal", "reason"),
    [
        (goal_of("stack_in_order", ("violet block", "red block")), "has no violet block"),
        (goal_of("stack_in_order", ("red block",)), "takes 2 to 4 objects, not 1"),
        (goal_of("stack_in_order", ("red block", "red block")), "named twice"),
        (goal_of("pick_place", ("red block",), target="table"), "has its target fixture, not table"),
        (goal_of("prepare_food", ("white cup",)), "takes a food, and the white cup is not one"),
        (goal_of("move_box", ("red box",)), "task of the room scene, not the tabletop"),
        (goal_of("obstacle_avoidance", distance_m=40.0), "1 to 30 m"),
    ],
)
def test_a_goal_the_scene_cannot_hold_is_refused_with_the_reason(goal, reason):
    with pytest.raises(GoalError) as err:
        check_goal(goal, TABLETOP if goal.family in ("stack_in_order", "pick_place", "move_box") else ROOM)
    assert reason in err.value.reason


def test_mentions_read_full_names_before_colours_and_flag_unknown_words():
    found = mentions("Put the green apple, the orange and a violet grape on the plate", ROOM)
    assert [(m.name, m.known) for m in found] == [
        ("green apple", True),
        ("orange", True),
        ("violet", False),
        ("grape", False),
    ]
    assert [m.name for m in mentions("stack blue red green", TABLETOP)] == ["blue block", "red block", "green block"]


def test_a_name_with_no_word_in_it_is_never_found_and_never_hangs_the_search():
    from language.goals import mentions
    from language.scenes import SceneVocabulary

    vocabulary = SceneVocabulary("tabletop", ("", " ", "-", "red block"), ("fixture",))
    found = mentions("put the red block in the fixture", vocabulary)
    assert [m.name for m in found] == ["red block"]
