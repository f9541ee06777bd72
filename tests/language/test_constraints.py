"""The constraint texts of the paper's prompts (D.2, D.3, Table 10) parse onto predicates."""

import pytest

from language import (
    ConstraintParseError,
    Predicate,
    SkillParseError,
    ended_by_own_effect,
    parse_constraint,
    parse_constraints,
    parse_skill,
    question_for,
    render_constraint,
    satisfied_from_answer,
)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("The robot is holding red block", Predicate("holding", ("red block",))),
        ("the red block is on the blue block", Predicate("on", ("red block", "blue block"))),
        ("red block on blue block", Predicate("on", ("red block", "blue block"))),
        ("The robot is not holding meat", Predicate("holding", ("meat",), negated=True)),
        ("The green block is not on the red block", Predicate("on", ("green block", "red block"), negated=True)),
        ("The red block is in the fixture", Predicate("in", ("red block", "fixture"))),
        ("no obstacle in the front", Predicate("obstacle_ahead", (), negated=True)),
        ("There is an obstacle in the front", Predicate("obstacle_ahead", ())),
        ("{agent} hold block", Predicate("holding", ("block",))),
        ("box on table", Predicate("on", ("box", "table"))),
        ("The red box is on place B", Predicate("on", ("red box", "place b"))),
        ("The robot is near the apple", Predicate("near", ("apple",))),
    ],
)
def test_paper_phrasings_parse(text, expected):
    assert parse_constraint(text) == expected


def test_comma_joined_lists_split_into_constraints():
    pairs = parse_constraints("The robot is holding green block, the red block is on the blue block")
    assert [p for _, p in pairs] == [
        Predicate("holding", ("green block",)),
        Predicate("on", ("red block", "blue block")),
    ]
    assert parse_constraints([""]) == []


@pytest.mark.parametrize(
    "text",
    [
        "The robot is holding green block is not on the red block",  # D.3's garbled text: two clauses run together
        "Place meat in plate",  # a skill, not a constraint
        "the sky is blue",
        "",
    ],
)
def test_unparseable_texts_say_why(text):
    with pytest.raises(ConstraintParseError) as info:
        parse_constraint(text)
    assert info.value.reason


def test_rendering_round_trips_and_questions_follow_table_10():
    for text in [
        "The robot is holding red block",
        "The red block is on the blue block",
        "The robot is not holding meat",
    ]:
        p = parse_constraint(text)
        assert render_constraint(p) == text
        assert parse_constraint(render_constraint(p)) == p
    assert (
        question_for(parse_constraint("The robot is holding red block"))
        == "Question: Is the robot holding the red block? Answer:"
    )
    assert (
        question_for(parse_constraint("no obstacle in the front"))
        == "Question: Is there any obstacle in the front? Answer:"
    )
    assert question_for(parse_constraint("The red box is on place B")) == "Question: Is the red box on place B? Answer:"


def test_negated_constraints_are_satisfied_by_no():
    holding = parse_constraint("The robot is holding red block")
    not_holding = parse_constraint("The robot is not holding red block")
    clear = parse_constraint("no obstacle in the front")
    assert satisfied_from_answer(holding, True) and not satisfied_from_answer(holding, False)
    assert satisfied_from_answer(not_holding, False) and not satisfied_from_answer(not_holding, True)
    assert satisfied_from_answer(clear, False) and not satisfied_from_answer(clear, True)


@pytest.mark.parametrize(
    ("text", "verb", "obj", "target"),
    [
        ("Pick the red block", "pick", "red block", None),
        ("Place the red block on the blue block", "place", "red block", "blue block"),
        ("Place the red block in the fixture", "place", "red block", "fixture"),
        ("Pick up red box", "pick", "red box", None),
        ("Put red box on place B", "place", "red box", "place b"),
        ("Go to place A", "go_to", None, "place a"),
        ("Done", "done", None, None),
    ],
)
def test_skills_parse(text, verb, obj, target):
    skill = parse_skill(text)
    assert (skill.verb, skill.obj, skill.target) == (verb, obj, target)


def test_forward_and_turn_skills():
    assert parse_skill("Go forward 15m").distance_m == 15.0
    assert parse_skill("Go forward").distance_m is None
    assert parse_skill("Turn right").direction == "right"
    with pytest.raises(SkillParseError):
        parse_skill("juggle the red block")


def test_a_place_that_releases_its_block_ends_holding_but_a_drop_does_not():
    place = parse_skill("Place the red block on the blue block")
    holding = parse_constraint("The robot is holding red block")
    assert ended_by_own_effect(place, holding, "released", "red block")
    assert not ended_by_own_effect(place, holding, "drop", "red block")
    assert not ended_by_own_effect(place, parse_constraint("The robot is holding green block"), "released", "red block")
    pick = parse_skill("Pick the red block")
    on = parse_constraint("The red block is on the brown block")
    assert ended_by_own_effect(pick, on, "grasped", "red block")
    assert not ended_by_own_effect(
        pick, parse_constraint("The green block is on the red block"), "grasped", "red block"
    )
