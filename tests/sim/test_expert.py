"""The scripted expert's decisions, from ground-truth states (no physics)."""

from schemas.sim import PredicateValue, SkillStatus, StateResponse
from services.sim.experts.tabletop import next_skill, task_blocks

BLOCKS = ["blue block", "red block", "green block"]


def _state(true: list[tuple], held: str | None = None, goal: bool = False) -> StateResponse:
    preds = [PredicateValue(name=n, args=list(a), value=True) for n, *a in true]
    return StateResponse(
        sim_time_s=0.0, bodies=[], held=held, predicates=preds, goal_satisfied=goal, skill=SkillStatus()
    )


def test_stack_from_scratch_picks_the_second_block_onto_the_first():
    on_table = [("on", b, "table") for b in BLOCKS]
    assert next_skill("stack_in_order", BLOCKS, _state(on_table)) == "Pick the red block"
    assert (
        next_skill("stack_in_order", BLOCKS, _state(on_table, held="red block"))
        == "Place the red block on the blue block"
    )


def test_stack_rebuilds_after_a_collapse():
    # green fell off red onto the table: red is still on blue, so green goes back on red.
    state = _state([("on", "blue block", "table"), ("on", "red block", "blue block"), ("on", "green block", "table")])
    assert next_skill("stack_in_order", BLOCKS, state) == "Pick the green block"
    # red is on the table and green sits on blue: clear green first.
    state = _state([("on", "blue block", "table"), ("on", "green block", "blue block"), ("on", "red block", "table")])
    assert next_skill("stack_in_order", BLOCKS, state) == "Pick the green block"
    state = _state([("on", "blue block", "table"), ("on", "red block", "table")], held="green block")
    assert next_skill("stack_in_order", BLOCKS, state) == "Place the green block on the table"


def test_stack_moves_a_buried_bottom_block():
    state = _state([("on", "red block", "table"), ("on", "blue block", "red block"), ("on", "green block", "table")])
    assert next_skill("stack_in_order", BLOCKS, state) == "Pick the blue block"
    state = _state([("on", "red block", "table"), ("on", "green block", "table")], held="blue block")
    assert next_skill("stack_in_order", BLOCKS, state) == "Place the blue block on the table"


def test_pick_place_and_done():
    assert next_skill("pick_place", ["red block"], _state([("on", "red block", "table")])) == "Pick the red block"
    assert next_skill("pick_place", ["red block"], _state([], held="red block")) == "Place the red block in the fixture"
    assert next_skill("pick_place", ["red block"], _state([("on", "blue block", "red block")])) == "Pick the blue block"
    assert next_skill("pick_place", ["red block"], _state([("in", "red block", "fixture")], goal=True)) is None


def test_task_blocks_from_the_instruction():
    assert task_blocks("stack_in_order", "Stack blocks in the order of blue, red, and green") == BLOCKS
    assert task_blocks("pick_place", "Pick the red block and place it in the fixture") == ["red block"]
