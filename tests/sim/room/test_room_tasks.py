"""Room tasks (paper 5.2.1, B.3): instructions and params both ways, draws from the seed, bad input."""

import numpy as np
import pytest

from language.scenes import TRAINING_FOODS, UNSEEN_FOODS
from schemas.tasks import TaskParams, TaskSpec
from services.sim.errors import SceneError
from services.sim.objects.room import BOX_COLORS
from services.sim.tasks.room import (
    FINISH_RANGE_M,
    food_instruction,
    make_room_task,
    parse_food_list,
    parse_move_box,
)


def task(**spec):
    return make_room_task(TaskSpec(**spec), np.random.default_rng(0))


def test_instructions_are_the_papers_phrasing():
    assert task(task="obstacle_avoidance", params=TaskParams(finish_distance_m=15)).instruction == (
        "Reach the finish line which is 15m in front of you"
    )
    assert task(task="move_box", params=TaskParams(box="red")).instruction == "Move the red box from place A to place B"
    assert task(task="prepare_food", params=TaskParams(foods=["apple", "banana", "lemon"])).instruction == (
        "Put the apple, banana and lemon on the plate"
    )
    assert food_instruction(["apple", "green apple"]) == "Put the apple and green apple on the plate"


def test_instruction_parses_back_into_params():
    assert (
        task(
            task="obstacle_avoidance", instruction="Reach the finish line which is 12m in front of you"
        ).finish_distance_m
        == 12
    )
    assert task(task="move_box", instruction="Move the blue box from place A to place B").box == "blue box"
    foods = task(task="prepare_food", instruction="Put the apple, green apple and lemon on the plate").foods
    assert foods == ("apple", "green apple", "lemon")
    assert parse_move_box("move the purple box from place a to place b.") == "purple"
    assert parse_food_list("Put the pizza and shrimp on the plate") == ["pizza", "shrimp"]


def test_left_out_params_are_drawn_from_the_seed_within_the_papers_ranges():
    for seed in range(30):
        rng = np.random.default_rng(seed)
        finish = make_room_task(TaskSpec(task="obstacle_avoidance", seed=seed), rng).finish_distance_m
        assert FINISH_RANGE_M[0] <= finish <= FINISH_RANGE_M[1]
        assert make_room_task(TaskSpec(task="move_box"), rng).box.removesuffix(" box") in BOX_COLORS
        foods = make_room_task(TaskSpec(task="prepare_food"), rng).foods
        assert 2 <= len(foods) <= 5 and set(foods) <= set(TRAINING_FOODS)
        unseen = make_room_task(TaskSpec(task="prepare_food", params=TaskParams(unseen=True)), rng).foods
        assert set(unseen) <= set(UNSEEN_FOODS)


@pytest.mark.parametrize(
    ("spec", "field", "words"),
    [
        ({"task": "move_box", "params": TaskParams(box="pink")}, "params.box", "unknown box colour"),
        ({"task": "move_box", "instruction": "Move the red box to the kitchen"}, "instruction", "expected"),
        (
            {
                "task": "move_box",
                "instruction": "Move the red box from place A to place B",
                "params": TaskParams(box="blue"),
            },
            "instruction",
            "params.box",
        ),
        (
            {"task": "prepare_food", "params": TaskParams(foods=["apple", "sushi"])},
            "params.foods",
            "unknown food 'sushi'",
        ),
        ({"task": "prepare_food", "params": TaskParams(foods=["apple", "apple"])}, "params.foods", "named twice"),
        ({"task": "obstacle_avoidance", "instruction": "Run"}, "instruction", "finish line"),
    ],
)
def test_bad_task_input_names_the_field(spec, field, words):
    with pytest.raises(SceneError) as err:
        task(**spec)
    assert err.value.field == field
    assert words in err.value.reason
