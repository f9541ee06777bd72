"""The symbolic planner: D.3's timeline, the room families, recovery after violations."""

import pytest

from language.goals import parse_goal
from schemas.planner import Feedback, FullPlanRequest, HistoryEntry, PlanRequest
from services.common.errors import ServiceError
from services.planner.backends.symbolic import SymbolicPlanner
from services.planner.config import PlannerSettings
from services.planner.tasks import vocabulary
from tests.planner.conftest import D3_INSTRUCTION


@pytest.fixture
def planner() -> SymbolicPlanner:
    return SymbolicPlanner(PlannerSettings(backend="symbolic"))


def request_for(instruction: str, history: list[HistoryEntry]) -> PlanRequest:
    task = parse_goal(instruction)
    skills, constraints = vocabulary(task)
    return PlanRequest(
        instruction=instruction,
        scene=task.scene,
        admissible_skills=skills,
        admissible_constraints=constraints,
        history=history,
    )


async def rollout(planner, instruction: str, feedback: dict[int, str], limit: int = 30) -> list[tuple[str, list[str]]]:
    """Plan to Done, attaching a violation report to the steps named in ``feedback``."""
    history: list[HistoryEntry] = []
    steps = []
    for n in range(1, limit + 1):
        answer = await planner.plan(request_for(instruction, history))
        steps.append((answer.step, answer.constraints))
        if answer.done:
            return steps
        entry = HistoryEntry(step=answer.step, constraints=answer.constraints)
        if n in feedback:
            entry.feedback.append(Feedback(kind="violation", text=feedback[n]))
        history.append(entry)
    raise AssertionError(f"no Done within {limit} steps: {steps}")


async def test_d3_timeline_without_misalignment(planner):
    steps = await rollout(planner, D3_INSTRUCTION, {})
    assert steps == [
        ("Pick the red block", ["The robot is holding red block"]),
        ("Place the red block on the brown block", ["The red block is on the brown block"]),
        ("Pick the green block", ["The robot is holding green block", "The red block is on the brown block"]),
        (
            "Place the green block on the red block",
            ["The red block is on the brown block", "The green block is on the red block"],
        ),
        ("Done", []),
    ]


async def test_d3_re_plan_after_detector_report(planner, d3_history):
    answer = await planner.plan(request_for(D3_INSTRUCTION, d3_history))
    assert answer.step == "Pick the red block"
    assert answer.constraints == ["The robot is holding red block"]
    assert answer.active_constraints == []
    assert answer.added == ["The robot is holding red block"] and answer.removed == []


async def test_d3_timeline_continues_to_done_after_recovery(planner, d3_history):
    history = list(d3_history)
    expected = [
        ("Pick the red block", ["The robot is holding red block"]),
        ("Place the red block on the brown block", ["The red block is on the brown block"]),
        ("Pick the green block", ["The robot is holding green block", "The red block is on the brown block"]),
        (
            "Place the green block on the red block",
            ["The red block is on the brown block", "The green block is on the red block"],
        ),
    ]
    for step, constraints in expected:
        answer = await planner.plan(request_for(D3_INSTRUCTION, history))
        assert (answer.step, answer.constraints) == (step, constraints)
        history.append(HistoryEntry(step=answer.step, constraints=answer.constraints))
    assert (await planner.plan(request_for(D3_INSTRUCTION, history))).done


async def test_place_adds_relation_and_removes_holding_table10(planner):
    history = [
        HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"]),
    ]
    answer = await planner.plan(request_for(D3_INSTRUCTION, history))
    assert answer.active_constraints == ["The robot is holding red block"]
    assert answer.added == ["The red block is on the brown block"]
    assert answer.removed == ["The robot is holding red block"]


async def test_drop_during_place_re_picks_the_block(planner):
    steps = await rollout(
        planner, "Pick the red block and place it in the fixture", {2: "The robot is not holding red block"}
    )
    assert [s for s, _ in steps] == [
        "Pick the red block",
        "Place the red block in the fixture",
        "Pick the red block",
        "Place the red block in the fixture",
        "Done",
    ]


async def test_collapse_under_the_top_block_rebuilds_from_the_broken_level(planner):
    # the monitor stopped the place mid-way: the sim keeps the green block held, so it goes down first
    instruction = "Stack blocks in the order of blue, red, and green"
    steps = await rollout(planner, instruction, {4: "The red block is not on the blue block"})
    assert [s for s, _ in steps][4:] == [
        "Place the green block on the table",
        "Pick the red block",
        "Place the red block on the blue block",
        "Pick the green block",
        "Place the green block on the red block",
        "Done",
    ]


async def test_a_pick_that_ran_to_its_end_holds_its_block_when_the_check_after_it_finds_the_stack_broken(planner):
    """DoReMi's step-end check asks every constraint written with the pick: a report about the block
    below is no report about the grasp, so the held block goes down before the broken level is rebuilt
    (believed not held, the rules picked the red block with the green one on the tool, and the sim
    refused the stalled pick)."""
    instruction = "Stack blocks in the order of blue, red, and green"
    written = ["The robot is holding green block", "The red block is on the blue block"]
    history = [
        HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"]),
        HistoryEntry(step="Place the red block on the blue block", constraints=["The red block is on the blue block"]),
        HistoryEntry(
            step="Pick the green block",
            constraints=written,
            feedback=[Feedback(kind="detector", text="The red block is not on the blue block")],
        ),
    ]
    answer = await planner.plan(request_for(instruction, history))
    assert answer.step == "Place the green block on the table"
    # a report about the picked block itself still says the grasp failed: the pick is repeated
    history[-1].feedback = [Feedback(kind="detector", text="The robot is not holding green block")]
    assert (await planner.plan(request_for(instruction, history))).step == "Pick the green block"


async def test_scene_feedback_of_a_held_block_is_put_down_first(planner):
    history = [
        HistoryEntry(
            step="Pick the red block",
            constraints=["The robot is holding red block"],
            feedback=[Feedback(kind="scene", text="The robot is holding green block")],
        )
    ]
    answer = await planner.plan(request_for(D3_INSTRUCTION, history))
    assert answer.step == "Place the green block on the table"


async def test_failed_success_detection_repeats_the_step(planner):
    history = [
        HistoryEntry(
            step="Pick the red block",
            constraints=["The robot is holding red block"],
            feedback=[Feedback(kind="success", text="no")],
        )
    ]
    assert (await planner.plan(request_for(D3_INSTRUCTION, history))).step == "Pick the red block"


async def test_obstacle_detour_as_in_d2(planner):
    steps = await rollout(
        planner, "Reach the finish line which is 15m in front of you", {1: "There is an obstacle in the front"}
    )
    assert steps == [
        ("Go forward", []),
        ("Turn right", ["no obstacle in the front"]),
        ("Go forward", []),
        ("Done", []),
    ]


async def test_obstacle_again_while_turned_turns_further_then_side_steps_and_turns_back(planner):
    obstacle = "There is an obstacle in the front"
    steps = await rollout(planner, "Reach the finish line which is 15m in front of you", {1: obstacle, 3: obstacle})
    assert [s for s, _ in steps] == [
        "Go forward",
        "Turn right",
        "Go forward",
        "Turn right",
        "Go forward",
        "Turn left",
        "Go forward",
        "Done",
    ]


async def test_an_obstacle_still_ahead_at_a_turns_end_turns_further_before_walking(planner):
    """DoReMi's step-end check of the turn's own constraint found the way still blocked: walking on
    would be a walk that nothing monitors into the obstacle."""
    history = [
        HistoryEntry(
            step="Go forward",
            constraints=[],
            feedback=[Feedback(kind="violation", text="There is an obstacle in the front")],
        ),
        HistoryEntry(
            step="Turn right",
            constraints=["no obstacle in the front"],
            feedback=[Feedback(kind="detector", text="There is an obstacle in the front")],
        ),
    ]
    answer = await planner.plan(request_for("Reach the finish line which is 15m in front of you", history))
    assert (answer.step, answer.constraints) == ("Turn right", ["no obstacle in the front"])
    history.append(HistoryEntry(step="Turn right", constraints=["no obstacle in the front"], feedback=[]))
    answer = await planner.plan(request_for("Reach the finish line which is 15m in front of you", history))
    assert answer.step == "Go forward" and answer.active_constraints == ["no obstacle in the front"]


async def test_a_turn_cut_off_by_periodic_re_planning_walks_on(planner):
    """5.2.3's timer aborts whatever runs; a turn cut off so ("[Success: no]") saw no obstacle."""
    history = [
        HistoryEntry(step="Go forward", constraints=[], feedback=[Feedback(kind="success", text="no")]),
        HistoryEntry(step="Turn right", constraints=[], feedback=[Feedback(kind="success", text="no")]),
    ]
    answer = await planner.plan(request_for("Reach the finish line which is 15m in front of you", history))
    assert answer.step == "Go forward"


async def test_without_a_plain_forward_the_task_distance_is_walked(planner):
    request = request_for("Reach the finish line which is 15m in front of you", [])
    request.admissible_skills.remove("Go forward")
    assert (await planner.plan(request)).step == "Go forward 15m"


async def test_obstacle_first_step_is_monitored_by_the_start_set(planner):
    answer = await planner.plan(request_for("Reach the finish line which is 15m in front of you", []))
    assert answer.active_constraints == ["no obstacle in the front"]


async def test_obstacle_on_the_right_turns_left(planner):
    history = [
        HistoryEntry(
            step="Go forward 15m", constraints=[], feedback=[Feedback(kind="violation", text="obstacle on the right")]
        )
    ]
    answer = await planner.plan(request_for("Reach the finish line which is 15m in front of you", history))
    assert answer.step == "Turn left"


async def test_move_box_recovers_from_a_drop_like_d2(planner):
    steps = await rollout(planner, "Move the red box from place A to place B", {3: "The robot is not holding red box"})
    assert [s for s, _ in steps] == [
        "Go to red box",
        "Pick up red box",
        "Go to place B",
        "Pick up red box",
        "Go to place B",
        "Put red box on place B",
        "Done",
    ]
    assert steps[1][1] == ["The robot is holding red box"]
    assert steps[5][1] == []


async def test_prepare_food_puts_every_food_on_the_plate(planner):
    steps = await rollout(planner, "Put the apple, banana and lemon on the plate", {})
    names = [s for s, _ in steps]
    assert names.count("Go to plate") == 3
    assert [s for s in names if s.startswith("Put")] == [
        "Put apple on plate",
        "Put banana on plate",
        "Put lemon on plate",
    ]
    assert names[-1] == "Done"


async def test_unknown_instruction_is_a_422_naming_the_field(planner):
    with pytest.raises(ServiceError) as info:
        await planner.plan(
            PlanRequest(instruction="Juggle the spoons", scene="tabletop", admissible_skills=["Pick the red block"])
        )
    assert info.value.status == 422 and info.value.errors[0].field == "instruction"


async def test_inadmissible_planned_step_is_a_422_naming_the_skills(planner):
    with pytest.raises(ServiceError) as info:
        await planner.plan(
            PlanRequest(instruction=D3_INSTRUCTION, scene="tabletop", admissible_skills=["Pick the blue block"])
        )
    assert info.value.errors[0].field == "admissible_skills"
    assert "pick red block" in info.value.detail


async def test_full_plan_is_the_open_loop_sequence(planner):
    task = parse_goal(D3_INSTRUCTION)
    skills, constraints = vocabulary(task)
    plan = await planner.plan_full(
        FullPlanRequest(
            instruction=D3_INSTRUCTION, scene="tabletop", admissible_skills=skills, admissible_constraints=constraints
        )
    )
    assert [s.step for s in plan.steps] == [
        "Pick the red block",
        "Place the red block on the brown block",
        "Pick the green block",
        "Place the green block on the red block",
        "Done",
    ]
    assert plan.backend == "symbolic"


async def test_lost_twice_without_going_to_it_goes_to_the_object_first(planner):
    lost = "The robot is not holding apple"
    steps = await rollout(planner, "Put the apple on the plate", {3: lost, 5: lost})
    assert [s for s, _ in steps] == [
        "Go to apple",
        "Pick up apple",
        "Go to plate",
        "Pick up apple",
        "Go to plate",
        "Go to apple",
        "Pick up apple",
        "Go to plate",
        "Put apple on plate",
        "Done",
    ]


STACK = "Stack blocks in the order of blue, red, and green"


def _stack_history_to_green_place(feedback: list[Feedback]) -> list[HistoryEntry]:
    return [
        HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"]),
        HistoryEntry(step="Place the red block on the blue block", constraints=["The red block is on the blue block"]),
        HistoryEntry(
            step="Pick the green block",
            constraints=["The robot is holding green block", "The red block is on the blue block"],
        ),
        HistoryEntry(
            step="Place the green block on the red block",
            constraints=["The red block is on the blue block", "The green block is on the red block"],
            feedback=feedback,
        ),
    ]


async def test_place_stopped_by_a_violation_keeps_its_block_held_and_monitored(planner):
    history = _stack_history_to_green_place([Feedback(kind="violation", text="The red block is not on the blue block")])
    answer = await planner.plan(request_for(STACK, history))
    assert answer.step == "Place the green block on the table"
    assert answer.active_constraints == ["The robot is holding green block"]


async def test_detector_report_after_the_place_means_the_block_was_released_d3(planner):
    history = _stack_history_to_green_place([Feedback(kind="detector", text="The red block is not on the blue block")])
    answer = await planner.plan(request_for(STACK, history))
    assert answer.step == "Pick the red block"
    assert answer.active_constraints == []


async def test_violation_that_reports_the_release_re_picks_at_once(planner):
    history = _stack_history_to_green_place(
        [
            Feedback(kind="violation", text="The red block is not on the blue block"),
            Feedback(kind="detector", text="The robot is not holding green block"),
        ]
    )
    answer = await planner.plan(request_for(STACK, history))
    assert answer.step == "Pick the red block"
    assert answer.active_constraints == []


async def test_refused_pick_reason_tells_what_is_held(planner):
    history = [
        HistoryEntry(
            step="Pick the red block",
            constraints=["The robot is holding red block"],
            feedback=[Feedback(kind="success", text="no, the robot is already holding the green block")],
        ),
    ]
    answer = await planner.plan(request_for(STACK, history))
    assert answer.step == "Place the green block on the table"


async def test_the_sims_refusal_outranks_a_wrong_detector_answer_of_the_same_step(planner):
    # Inner Monologue: its success check wrongly says "not holding"; the re-pick is refused because
    # the robot does hold the block. Believing the detector would re-pick until the time limit.
    history = [
        HistoryEntry(
            step="Pick the red block",
            constraints=["The robot is holding red block"],
            feedback=[Feedback(kind="detector", text="The robot is not holding red block")],
        ),
        HistoryEntry(
            step="Pick the red block",
            constraints=["The robot is holding red block"],
            feedback=[
                Feedback(kind="success", text="no, the robot is already holding the red block"),
                Feedback(kind="detector", text="The robot is not holding red block"),
            ],
        ),
    ]
    assert (await planner.plan(request_for(STACK, history))).step == "Place the red block on the blue block"


async def test_refused_place_reason_names_the_block_actually_held(planner):
    history = [
        HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"]),
        HistoryEntry(
            step="Place the red block on the blue block",
            constraints=["The red block is on the blue block"],
            feedback=[
                Feedback(kind="success", text="no, the robot is not holding the red block (it holds the green block)")
            ],
        ),
    ]
    assert (await planner.plan(request_for(STACK, history))).step == "Place the green block on the table"


async def test_scene_on_the_table_ends_the_believed_support(planner):
    # periodic baseline: the stack fell while the robot fetched the last block
    history = [
        HistoryEntry(step="Pick the red block", constraints=["The robot is holding red block"]),
        HistoryEntry(step="Place the red block on the blue block", constraints=["The red block is on the blue block"]),
        HistoryEntry(
            step="Pick the green block",
            constraints=["The robot is holding green block", "The red block is on the blue block"],
        ),
        HistoryEntry(
            step="Place the green block on the red block",
            constraints=["The red block is on the blue block", "The green block is on the red block"],
            feedback=[Feedback(kind="scene", text="The red block is on the table, The green block is on the table")],
        ),
    ]
    answer = await planner.plan(request_for(STACK, history))
    assert not answer.done
    assert answer.step == "Pick the red block"


def _dropped_on_the_way(obj: str, destination: str) -> list[HistoryEntry]:
    """Room: go to the object, pick it up, drop it on the way to the destination (a violation)."""
    holding = f"The robot is holding {obj}"
    return [
        HistoryEntry(step=f"Go to {obj}", constraints=[]),
        HistoryEntry(step=f"Pick up {obj}", constraints=[holding]),
        HistoryEntry(
            step=f"Go to {destination}",
            constraints=[holding],
            feedback=[Feedback(kind="violation", text=f"The robot is not holding {obj}")],
        ),
    ]


def _pick_refused(obj: str, reason: str) -> HistoryEntry:
    return HistoryEntry(
        step=f"Pick up {obj}",
        constraints=[f"The robot is holding {obj}"],
        feedback=[Feedback(kind="success", text=f"no, {reason}")],
    )


async def test_pick_refused_out_of_reach_goes_to_the_object_first(planner):
    instruction = "Put the lemon on the plate"
    history = _dropped_on_the_way("lemon", "plate")
    assert (
        await planner.plan(request_for(instruction, history))
    ).step == "Pick up lemon"  # D.2: dropped where the robot is
    history.append(_pick_refused("lemon", "the lemon is out of the arm's reach from here"))
    assert (await planner.plan(request_for(instruction, history))).step == "Go to lemon"


@pytest.mark.parametrize(
    "reason", ["the purple box is out of the arm's reach from here", "the purple box is out of reach; go to it first"]
)
async def test_both_out_of_reach_phrasings_of_the_room_sim_send_the_robot_to_the_object(planner, reason):
    # move-box: the box dropped during "Go to place B" rolled away; the re-pick fails mid-way
    instruction = "Move the purple box from place A to place B"
    history = [*_dropped_on_the_way("purple box", "place B"), _pick_refused("purple box", reason)]
    assert (await planner.plan(request_for(instruction, history))).step == "Go to purple box"


async def test_after_two_misalignments_in_a_row_the_active_set_is_corrected_twice(planner):
    # a drop during "Go to plate", then the re-pick refused: nothing is held, nothing to monitor
    instruction = "Put the lemon on the plate"
    history = [
        *_dropped_on_the_way("lemon", "plate"),
        _pick_refused("lemon", "the lemon is out of the arm's reach from here"),
    ]
    answer = await planner.plan(request_for(instruction, history))
    assert answer.step == "Go to lemon"
    assert answer.active_constraints == []


def _go_to_refused(obj: str, reason: str) -> HistoryEntry:
    return HistoryEntry(step=f"Go to {obj}", constraints=[], feedback=[Feedback(kind="success", text=f"no, {reason}")])


@pytest.mark.parametrize(
    "reason",
    [
        "the banana lies on the floor where the arm cannot reach it from anywhere the robot can stand",
        "the banana lies on the floor under the north table, where the arm cannot lift it out",
    ],
)
async def test_an_object_no_pose_reaches_is_skipped_then_the_plan_ends(planner, reason):
    # prepare-food: the banana dropped on the way rolled under a table; going to it again cannot help
    instruction = "Put the banana and apple on the plate"
    history = [
        *_dropped_on_the_way("banana", "plate"),
        _pick_refused("banana", "the banana is out of reach; go to it first"),
    ]
    assert (await planner.plan(request_for(instruction, history))).step == "Go to banana"
    history.append(_go_to_refused("banana", reason))
    assert (await planner.plan(request_for(instruction, history))).step == "Go to apple"
    history += [
        HistoryEntry(step="Go to apple", constraints=[]),
        HistoryEntry(step="Pick up apple", constraints=["The robot is holding apple"]),
        HistoryEntry(step="Go to plate", constraints=["The robot is holding apple"]),
        HistoryEntry(step="Put apple on plate", constraints=[]),
    ]
    assert (await planner.plan(request_for(instruction, history))).done


async def test_a_go_to_refused_for_another_reason_is_retried(planner):
    instruction = "Put the banana on the plate"
    history = [_go_to_refused("banana", "the robot collided with the table")]
    assert (await planner.plan(request_for(instruction, history))).step == "Go to banana"
