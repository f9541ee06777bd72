"""Prompt rendering in the paper's format (appendix D.2, D.3)."""

from schemas.planner import Feedback, HistoryEntry
from services.planner.prompt import build_prompt, few_shot, header, render_step_line, render_task
from tests.planner.conftest import D3_INSTRUCTION

# D.3, "Planning and constraint generation for step 5", with the paper's duplicated text removed.
D3_STEP5 = (
    "Task: Stack blocks in the order of brown, red, and green. "
    "(1) Pick the red block, [Constraint: The robot is holding red block], "
    "(2) Place the red block on the brown block, [Constraint: The red block is on the brown block], "
    "(3) Pick the green block, [Constraint: The robot is holding green block, the red block is on the brown block], "
    "(4) Place the green block on the red block, [Constraint: The red block is on the brown block, "
    "the green block is on the red block], [Detector: the red block is not on the brown block], (5)"
)


def test_step1_prompt_ends_with_the_first_blank():
    assert render_task(D3_INSTRUCTION, []) == "Task: Stack blocks in the order of brown, red, and green. (1)"


def test_step2_prompt_matches_d3():
    history = [HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"])]
    assert render_task(D3_INSTRUCTION + ".", history) == (
        "Task: Stack blocks in the order of brown, red, and green. "
        "(1) Pick the red block, [Constraint: The robot is holding red block], (2)"
    )


def test_re_planning_prompt_after_detector_report_matches_d3(d3_history):
    assert render_task(D3_INSTRUCTION, d3_history) == D3_STEP5


def test_full_prompt_is_header_then_examples_then_task(d3_history):
    prompt = build_prompt("tabletop", D3_INSTRUCTION, d3_history)
    assert prompt.startswith(header())
    assert header().startswith("The robot performs manipulation tasks.")
    assert few_shot("tabletop") in prompt
    assert prompt.endswith(D3_STEP5)


def test_every_feedback_kind_renders_with_its_label():
    entry = HistoryEntry(
        step="Go to plate",
        constraints=["The robot is holding apple"],
        feedback=[
            Feedback(kind="violation", text="The robot is not holding apple"),
            Feedback(kind="success", text="no"),
            Feedback(kind="scene", text="the apple is on the floor"),
        ],
    )
    assert render_task("Put the apple on the plate", [entry]) == (
        "Task: Put the apple on the plate. (1) Go to plate, [Constraint: The robot is holding apple], "
        "[Constraint violation: The robot is not holding apple], [Success: no], [Scene: the apple is on the floor], (2)"
    )


def test_empty_constraint_set_renders_as_in_d2():
    entry = HistoryEntry(step="Turn right", constraints=[])
    assert render_task("Go forward", [entry]).endswith("(1) Turn right, [Constraint:], (2)")


def test_few_shot_examples_cover_both_scenes_and_show_recovery():
    tabletop, room = few_shot("tabletop"), few_shot("room")
    assert "Task: Stack blocks in the order of" in tabletop and "in the fixture" in tabletop
    assert "Task: Reach the finish line" in room and "Task: Move the" in room and "on the plate" in room
    for examples in (tabletop, room):
        assert "[Constraint violation:" in examples
        assert all(paragraph.rstrip().endswith("Done.") for paragraph in examples.split("\n\n"))


def test_step_line_is_what_a_model_continues_with():
    assert render_step_line("Pick the red block", ["The robot is holding red block"]) == (
        "Pick the red block, [Constraint: The robot is holding red block]"
    )
    assert render_step_line("Done", []) == "Done."
