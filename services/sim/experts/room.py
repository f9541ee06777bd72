"""The scripted expert of the room tasks (paper 5.2.1), whose steps carry constraints to monitor.

It reads only a :class:`schemas.sim.StateResponse` (and remembers its own last skill), so it runs
the same on an in-process :class:`services.sim.session.Session` and over HTTP. Each skill comes
with the constraints the paper's LLM would attach to it (D.2: "no obstacle in the front" while
going forward, "The robot is holding X" while carrying X); the runners (``services.sim.runner``,
``services.sim.demo``) check them against ground truth every 0.2 s and abort the skill on a
violation, so the expert recovers from obstacles and drops the way DoReMi does with a perfect
detector.
"""

import math

from language import Predicate, render_constraint
from schemas.sim import StateResponse
from services.sim.experts.base import Step
from services.sim.tasks.room import parse_food_list, parse_move_box

PLATE = "plate"
PLACE_B = "place B"
OBSTACLE_FREE = render_constraint(Predicate("obstacle_ahead", (), negated=True))


def _holding(obj: str) -> str:
    return render_constraint(Predicate("holding", (obj,)))


class RoomExpert:
    """The next skill for ``obstacle_avoidance``, ``move_box`` or ``prepare_food``."""

    constrained = True

    def __init__(self, task: str, *, box: str | None = None, foods: list[str] | None = None) -> None:
        self.task = task
        self.box = box
        self.foods = list(foods or [])
        self.last: str | None = None
        self.last_state: str | None = None

    def observe(self, skill: str, state: str) -> None:
        """The end state of the skill it proposed last."""
        self.last, self.last_state = skill, state

    def next_step(self, state: StateResponse) -> Step | None:
        if state.goal_satisfied:
            return None
        truth = {(p.name, tuple(p.args)): p.value for p in state.predicates}
        if self.task == "obstacle_avoidance":
            return self._obstacle(truth, state)
        if self.task == "move_box":
            return self._carry(self.box or "", PLACE_B, state.held)
        for food in self.foods:
            if not truth.get(("on", (food, PLATE)), False) or state.held == food:
                return self._carry(food, PLATE, state.held)
        return None

    def _went_to(self, target: str) -> bool:
        return self.last == f"Go to {target}" and self.last_state == "succeeded"

    def _carry(self, obj: str, receptacle: str, held: str | None) -> Step:
        """Go to the object, pick it up, go to the receptacle holding it, put it on."""
        if held is not None:
            if self._went_to(receptacle):
                return Step(f"Put {held} on {receptacle}")
            return Step(f"Go to {receptacle}", [_holding(held)])
        if self._went_to(obj):
            return Step(f"Pick up {obj}")
        return Step(f"Go to {obj}")

    def _obstacle(self, truth: dict, state: StateResponse) -> Step:
        if truth.get(("obstacle_ahead", ()), False):
            yaw = _robot_yaw(state)
            return Step("Turn right" if yaw > 0.05 else "Turn left")
        return Step("Go forward", [OBSTACLE_FREE])


def _robot_yaw(state: StateResponse) -> float:
    for body in state.bodies:
        if body.name == "humanoid":
            w, x, y, z = body.quat
            return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return 0.0


def task_objects(task: str, instruction: str) -> dict:
    """The expert's arguments from a session's instruction (box colour, foods)."""
    if task == "move_box" and (color := parse_move_box(instruction)):
        return {"box": f"{color} box"}
    if task == "prepare_food" and (foods := parse_food_list(instruction)):
        return {"foods": foods}
    return {}
