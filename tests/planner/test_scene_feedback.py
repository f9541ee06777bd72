"""Inner Monologue's scene descriptions update the symbolic planner's belief without undoing a go-to."""

from schemas.planner import Feedback, HistoryEntry
from services.planner.backends.symbolic.belief import replay
from tests.planner.test_symbolic import planner, request_for  # noqa: F401  (pytest fixture)

MOVE_BOX = "Move the purple box from place A to place B"
SCENE = "The purple box is on place A, The robot is near the purple box, The robot is near place A"


def _after_go_to() -> list[HistoryEntry]:
    return [
        HistoryEntry(
            step="Go to purple box", feedback=[Feedback(kind="success", text="yes"), Feedback(kind="scene", text=SCENE)]
        )
    ]


def test_a_scene_near_several_things_keeps_the_go_to_target():
    assert replay(_after_go_to()).near == "purple box"


def test_a_scene_moves_the_robot_when_it_does_not_mention_the_target():
    history = [
        HistoryEntry(step="Go to purple box", feedback=[Feedback(kind="scene", text="The robot is near place B")])
    ]
    assert replay(history).near == "place b"


async def test_inner_monologue_picks_the_box_after_going_to_it(planner):  # noqa: F811
    response = await planner.plan(request_for(MOVE_BOX, _after_go_to()))
    assert response.step == "Pick up purple box"
