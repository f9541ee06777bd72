"""Constraint-set bookkeeping (paper D, Table 10) shared by every backend."""

from schemas.planner import Feedback, HistoryEntry
from services.planner.constraint_sets import corrected_constraints, diff
from services.planner.grounding import ground_constraints
from tests.planner.conftest import D3_INSTRUCTION


def test_without_misalignment_the_last_set_is_monitored_next():
    history = [HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"])]
    assert corrected_constraints(D3_INSTRUCTION, history) == ["The robot is holding red block"]


def test_after_d3_detector_report_nothing_false_stays_monitored(d3_history):
    assert corrected_constraints(D3_INSTRUCTION, d3_history) == []


def test_a_drop_while_walking_drops_only_the_holding_constraint():
    history = [
        HistoryEntry(step="Pick up apple", constraints=["The robot is holding apple"]),
        HistoryEntry(
            step="Go to plate",
            constraints=["The robot is holding apple"],
            feedback=[Feedback(kind="violation", text="The robot is not holding apple")],
        ),
    ]
    assert corrected_constraints("Put the apple on the plate", history) == []


def test_what_stood_on_a_fallen_block_is_dropped_too():
    history = [
        HistoryEntry(
            step="Place the green block on the red block",
            constraints=["The red block is on the blue block", "The green block is on the red block"],
        ),
        HistoryEntry(
            step="Pick the yellow block",
            constraints=[
                "The robot is holding yellow block",
                "The red block is on the blue block",
                "The green block is on the red block",
            ],
            feedback=[Feedback(kind="violation", text="The red block is not on the blue block")],
        ),
    ]
    assert corrected_constraints("Stack blocks in the order of blue, red, green, and yellow", history) == []


def test_diff_compares_predicates_not_spelling():
    added, removed = diff(
        ["The robot is holding red block"], ["the red block is on the blue block", "robot is holding red block"]
    )
    assert added == ["the red block is on the blue block"] and removed == []


def test_grounding_uses_the_scene_phrase_for_the_same_predicate():
    assert ground_constraints(["red block on blue block"], ["The red block is on the blue block"]) == [
        "The red block is on the blue block"
    ]
    assert ground_constraints(["red block on blue block"], []) == ["The red block is on the blue block"]


def test_phrase_conflicts_one_gripper_one_support():
    from services.planner.grounding import phrase_conflicts

    phrases = [
        "The robot is holding red block",
        "The robot is holding green block",
        "The red block is on the blue block",
        "The red block is in the fixture",
        "The green block is on the red block",
        "The red block is not on the blue block",
    ]
    conflicts = phrase_conflicts(phrases)
    assert conflicts[0] == {1, 2, 3}
    assert conflicts[2] == {0, 3, 5}
    assert conflicts[4] == {1}
