"""Grounding free-form instructions (POST /v1/ground): paraphrases in, goals out; refusals with reasons."""

import pytest

from language.goals import GoalError, canonical_instruction, check_grounding, goal_of, parse_goal, to_wire
from language.scenes import scene_vocabulary
from schemas.planner import GroundRequest, GroundResponse
from services.common.testing import running_app
from services.planner.backends.symbolic import SymbolicPlanner
from services.planner.candidates import candidate_goals, candidate_instructions
from services.planner.config import PlannerSettings
from services.planner.main import create_app
from services.planner.paraphrase import ground_by_rules

TABLETOP, ROOM = scene_vocabulary("tabletop"), scene_vocabulary("room")
BRG = goal_of("stack_in_order", ("blue block", "red block", "green block"))

PARAPHRASES = [
    ("Stack the blocks so that blue is at the bottom, then red, then green on top.", BRG),
    ("Put the red block on the blue block, then the green block on the red block.", BRG),
    ("stack blue red green", BRG),
    ("Stack blocks in the order of blue, red, and green please", BRG),
    ("Stack blocks in the order of blue, red, and green, please.", BRG),
    ("Put green on top, then red, then blue at the bottom", BRG),
    ("Stack them from top to bottom: green, red, blue", BRG),
    ("Build a tower with blue at the base, red in the middle and green on top", BRG),
    ("Put the green block on top of the red block which is on the blue block", BRG),
    ("Stack the blocks with blue at the bottom, green on top and red in the middle", BRG),
    ("Green goes on top and blue at the bottom; stack red, blue and green", BRG),
    ("Stack the red block on the blue block", goal_of("stack_in_order", ("blue block", "red block"))),
    ("Put the red block in the fixture please", goal_of("pick_place", ("red block",))),
    ("Could you place the yellow block into the fixture?", goal_of("pick_place", ("yellow block",))),
    ("Pick up the teal block and drop it in the fixture.", goal_of("pick_place", ("teal block",))),
    ("Put the apple, the banana and the lemon on the plate.", goal_of("prepare_food", ("apple", "banana", "lemon"))),
    ("Please bring the green apple and the strawberry to the plate", goal_of("prepare_food", ("green apple", "strawberry"))),  # noqa: E501
    ("Move the red box to place B", goal_of("move_box", ("red box",))),
    ("Carry the blue box from place A over to place B, please", goal_of("move_box", ("blue box",))),
    ("Could you move the yellow one from place A to place B?", goal_of("move_box", ("yellow box",))),
    ("Move the orange one from place A to place B", goal_of("move_box", ("orange box",))),  # the box, not the fruit
    ("Walk to the finish line 12 m ahead", goal_of("obstacle_avoidance", distance_m=12.0)),
    ("Reach the finish line, which is 10 meters in front of you.", goal_of("obstacle_avoidance", distance_m=10.0)),
]  # fmt: skip

REFUSALS = [
    ("Stack blocks in the order of violet, red, and green", "stack_in_order", "has no violet"),
    ("Stack violet and red please", "stack_in_order", "has no violet"),
    ("Stack the blocks in any order", "stack_in_order", "leaves the order of the stack open"),
    ("Put the red block and the green block on the blue block", "stack_in_order", "order is ambiguous"),
    ("Put the blue block at the bottom and the blue block on top", "stack_in_order", "ambiguous"),
    ("Move the red box from place A to place B", "stack_in_order", "asks for move_box, not stack_in_order"),
    ("Put the red and blue blocks in the fixture", "pick_place", "puts one block in the fixture"),
    ("Pick the red block and place it in the fixture", "stack_in_order", "asks for pick_place"),
    ("Put the grape on the plate", "prepare_food", "has no grape"),
    ("Put the apple on the plate next to the white cup", "prepare_food", "names the white cup"),
    ("Bring the red box to place A", "move_box", "target place B, not place A"),
    ("Walk to the finish line", "obstacle_avoidance", "how far"),
    ("Juggle the spoons", None, "names no task"),
]


def request(instruction: str, task: str | None, vocabulary=None) -> dict:
    vocabulary = vocabulary or (
        ROOM if task and task in ("move_box", "prepare_food", "obstacle_avoidance") else TABLETOP
    )
    return {
        "instruction": instruction,
        "scene": vocabulary.scene,
        "task": task,
        "objects": list(vocabulary.objects),
        "places": list(vocabulary.places),
    }


@pytest.fixture
async def client():
    async with running_app(create_app(PlannerSettings(backend="symbolic"))) as c:
        yield c


@pytest.mark.parametrize(("instruction", "goal"), PARAPHRASES)
async def test_paraphrases_ground_to_their_goal_over_http(client, instruction, goal):
    r = await client.post("/v1/ground", json=request(instruction, goal.family))
    assert r.status_code == 200, r.json()
    data = r.json()
    assert data["goal"] == to_wire(goal).model_dump()
    assert data["instruction"] == canonical_instruction(goal) and parse_goal(data["instruction"]) == goal
    assert data["grounded_by"] == "rules" and data["backend"] == "symbolic"


@pytest.mark.parametrize(("instruction", "task", "reason"), REFUSALS)
async def test_ungroundable_instructions_are_refused_naming_the_field_and_reason(client, instruction, task, reason):
    r = await client.post("/v1/ground", json=request(instruction, task))
    assert r.status_code == 422
    problem = r.json()
    assert problem["title"] == "Instruction not grounded"
    assert problem["errors"][0]["field"] == "instruction"
    assert reason in problem["errors"][0]["reason"], problem


def test_every_canonical_instruction_reads_back_to_its_goal():
    for vocabulary in (TABLETOP, ROOM):
        among = [*vocabulary.objects[:4], "apple", "banana", "lemon"]
        for goal in candidate_goals(vocabulary, among=among):
            text = canonical_instruction(goal)
            assert parse_goal(text) == goal, text
            assert check_grounding(text, goal, vocabulary) == text


def test_candidates_cover_what_the_rules_ground_and_only_the_scenes_objects():
    stack = set(
        candidate_instructions(TABLETOP, families=["stack_in_order"], among=["blue block", "red block", "green block"])
    )
    assert len(stack) == 3 * 2 + 3 * 2 * 1  # ordered pairs and triples of three blocks
    assert canonical_instruction(ground_by_rules(PARAPHRASES[0][0], TABLETOP)) in stack
    room = list(candidate_instructions(ROOM, families=["move_box", "obstacle_avoidance"]))
    assert (
        "Move the red box from place A to place B" in room
        and "Reach the finish line which is 8m in front of you" in room
    )
    assert not list(candidate_goals(ROOM, families=["stack_in_order"])), "no tabletop family in the room"


class _WrongGrounder(SymbolicPlanner):
    """A backend whose grounding drops an object the instruction names (as a careless model might)."""

    async def ground(self, request: GroundRequest) -> GroundResponse:
        answer = await super().ground(request)
        return answer.model_copy(update={"goal": to_wire(goal_of("pick_place", ("red block",)))})


async def test_the_route_checks_a_backends_answer_whoever_grounded_it():
    app = create_app(PlannerSettings(backend="symbolic"))
    async with running_app(app) as c:
        app.state.backend = _WrongGrounder(PlannerSettings(backend="symbolic"))
        r = await c.post("/v1/ground", json=request("Put the blue block in the fixture", "pick_place"))
    assert r.status_code == 422
    assert "names the blue block, which the goal" in r.json()["errors"][0]["reason"]


def test_check_refuses_a_goal_that_reads_back_differently():
    odd = goal_of("pick_place", ("red block",), target="table")
    with pytest.raises(GoalError, match="has its target fixture"):
        check_grounding("Put the red block on the table", odd, TABLETOP)


async def test_plan_responses_show_the_goal_of_the_instruction(client):
    r = await client.post(
        "/v1/plan",
        json={
            "instruction": canonical_instruction(BRG),
            "scene": "tabletop",
            "admissible_skills": ["Pick the red block"],
        },
    )
    assert r.status_code == 200 and r.json()["goal"] == to_wire(BRG).model_dump()
