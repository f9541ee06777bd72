"""The success detector's question of a step (CLIPort / Inner Monologue) is one the sim can judge."""

import pytest

from language import parse_constraint
from orchestrator.policies.feedback import success_constraint


@pytest.mark.parametrize(
    ("skill", "question"),
    [
        ("Pick the red block", "The robot is holding red block"),
        ("Place the red block in the fixture", "The red block is in the fixture"),
        ("Place the red block on the blue block", "The red block is on the blue block"),
        ("Put apple on plate", "The apple is on the plate"),  # the room has no containers: 'in the plate' is refused
        ("Put red box on place B", "The red box is on place B"),
        ("Go to purple box", "The robot is near the purple box"),
    ],
)
def test_success_question_of_each_skill(skill, question):
    assert success_constraint(skill) == question
    parse_constraint(question)


def test_skills_without_a_checkable_effect_have_none():
    assert success_constraint("Turn left") is None
    assert success_constraint("juggle") is None
