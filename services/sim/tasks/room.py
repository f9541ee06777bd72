"""Room tasks (paper 5.2.1, B.3): obstacle avoidance, move box, prepare food.

Each task turns parameters into an instruction and an instruction into parameters (both ways),
draws what is left out from the seed, judges its goal from ground-truth predicates, and sets the
episode's time limit (published as ``SessionInfo.time_limit_s``).
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from language import Predicate
from language.goals import Goal, GoalError, canonical_instruction, goal_of, parse_goal
from language.scenes import TRAINING_FOODS, UNSEEN_FOODS
from schemas.tasks import TaskSpec
from services.sim.errors import SceneError
from services.sim.objects.room import BOX_COLORS, FOOD_KINDS, PLATE

Evaluate = Callable[[Predicate], bool]

FINISH_RANGE_M = (8, 16)  # B.3: "The finish line is 8m-16m far away from the robot"
FOODS_RANGE = (2, 5)  # 5.2.1: "collect 2-5 types of foods"
# The one definition of the room tasks' episode limit (5.2: the humanoid walks between tables, so
# far longer than the tabletop's): published on every session as SessionInfo.time_limit_s.
TIME_LIMIT_S = 90.0


def finish_instruction(distance_m: float) -> str:
    return canonical_instruction(goal_of("obstacle_avoidance", distance_m=distance_m))


def move_box_instruction(color: str) -> str:
    return canonical_instruction(goal_of("move_box", (f"{color} box",)))


def food_instruction(foods: list[str]) -> str:
    """['apple', 'banana', 'lemon'] → 'Put the apple, banana and lemon on the plate'."""
    return canonical_instruction(goal_of("prepare_food", tuple(foods)))


def _goal(task: str, instruction: str) -> Goal | None:
    try:
        goal = parse_goal(instruction)
    except GoalError:
        return None
    return goal if goal.family == task else None


def parse_move_box(instruction: str) -> str | None:
    """'Move the red box from place A to place B' → 'red'; None when it does not read so."""
    goal = _goal("move_box", instruction)
    if goal is None or goal != goal_of("move_box", goal.objects) or not goal.objects[0].endswith(" box"):
        return None
    return goal.objects[0].removesuffix(" box")


def parse_food_list(instruction: str) -> list[str] | None:
    """'Put the apple, banana and lemon on the plate' → ['apple', 'banana', 'lemon']."""
    goal = _goal("prepare_food", instruction)
    return list(goal.objects) if goal is not None else None


def _parse_finish(instruction: str) -> float | None:
    goal = _goal("obstacle_avoidance", instruction)
    return goal.distance_m if goal is not None else None


@dataclass(frozen=True)
class RoomTask:
    name: str
    instruction: str
    box: str | None = None  # "red box"
    foods: tuple[str, ...] = ()
    finish_distance_m: float | None = None

    @property
    def time_limit_s(self) -> float:
        return TIME_LIMIT_S

    @property
    def goal(self) -> str:
        if self.name == "obstacle_avoidance":
            return f"the robot crosses the finish line {self.finish_distance_m:g} m ahead without a collision"
        if self.name == "move_box":
            return f"the {self.box} is on place B"
        return ", ".join(f"the {f} is on the plate" for f in self.foods)

    def satisfied(self, evaluate: Evaluate, crossed_finish: bool) -> bool:
        if self.name == "obstacle_avoidance":
            return crossed_finish
        if self.name == "move_box":
            return evaluate(Predicate("on", (self.box or "", "place b")))
        return all(evaluate(Predicate("on", (f, PLATE))) for f in self.foods)


def make_room_task(spec: TaskSpec, rng: np.random.Generator) -> RoomTask:
    """Task from the spec: params, else the instruction, else drawn from the seed."""
    text = spec.instruction.strip().lower() if spec.instruction else None
    params = spec.params
    if spec.task == "obstacle_avoidance":
        from_text = None
        if text is not None:
            from_text = _parse_finish(text)
            if from_text is None:
                raise SceneError("instruction", "expected 'Reach the finish line which is 15m in front of you'")
        distance = params.finish_distance_m or from_text
        if params.finish_distance_m and from_text and abs(params.finish_distance_m - from_text) > 1e-6:
            raise SceneError(
                "instruction",
                f"the instruction says {from_text:g} m but params.finish_distance_m is {params.finish_distance_m:g}",
            )
        if distance is None:
            distance = float(rng.integers(FINISH_RANGE_M[0], FINISH_RANGE_M[1] + 1))
        return RoomTask(spec.task, spec.instruction or finish_instruction(distance), finish_distance_m=float(distance))
    if spec.task == "move_box":
        from_text = None
        if text is not None:
            from_text = parse_move_box(text)
            if from_text is None:
                raise SceneError("instruction", "expected 'Move the red box from place A to place B'")
        named = params.box.strip().lower().removesuffix(" box") if params.box else None
        if named and from_text and named != from_text:
            raise SceneError("instruction", f"the instruction names the {from_text} box but params.box is {named!r}")
        color = named or from_text or str(rng.choice(list(BOX_COLORS)))
        if color not in BOX_COLORS:
            raise SceneError(
                "params.box" if named else "instruction",
                f"unknown box colour {color!r}; colours: {', '.join(BOX_COLORS)}",
            )
        return RoomTask(spec.task, spec.instruction or move_box_instruction(color), box=f"{color} box")
    from_text = None
    if text is not None:
        from_text = parse_food_list(text)
        if from_text is None:
            raise SceneError("instruction", "expected 'Put the apple, banana and lemon on the plate'")
    named = [f.strip().lower() for f in params.foods] if params.foods else None
    if named and from_text and named != from_text:
        raise SceneError("instruction", f"the instruction names {from_text} but params.foods says {named}")
    foods = named or from_text
    field = "params.foods" if named else "instruction"
    if not foods:
        pool = UNSEEN_FOODS if params.unseen else TRAINING_FOODS
        k = int(rng.integers(FOODS_RANGE[0], FOODS_RANGE[1] + 1))
        foods = [str(f) for f in rng.choice(pool, size=k, replace=False)]
    for f in foods:
        if f not in FOOD_KINDS:
            raise SceneError(field, f"unknown food {f!r}; foods: {', '.join(FOOD_KINDS)}")
    if len(set(foods)) != len(foods):
        raise SceneError(field, f"a food is named twice: {foods}")
    return RoomTask(spec.task, spec.instruction or food_instruction(foods), foods=tuple(foods))
