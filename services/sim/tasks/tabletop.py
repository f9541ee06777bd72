"""Tabletop tasks (paper 5.1): pick-and-place into the fixture, and stacking blocks in order.

Each task turns an instruction into parameters and parameters into an instruction (both ways),
names the blocks the scene must contain, judges its goal from ground-truth predicates, and sets
the episode's time limit (published as ``SessionInfo.time_limit_s``).
"""

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from language import Predicate
from language.goals import GoalError, canonical_instruction, goal_of, parse_goal
from schemas.tasks import TaskSpec
from services.sim.errors import SceneError

Evaluate = Callable[[Predicate], bool]

# The one definition of the tabletop tasks' episode limit (paper 5.1): sim seconds an episode may
# run before it ends as failed. The sim publishes it on every session; the orchestrator, the demos,
# data collection and evaluation read it from there.
TIME_LIMIT_S = 20.0


def stack_instruction(colors: list[str]) -> str:
    """['blue', 'red', 'green'] → 'Stack blocks in the order of blue, red, and green' (D.2, first = bottom)."""
    return canonical_instruction(goal_of("stack_in_order", tuple(f"{c} block" for c in colors)))


def pick_place_instruction(color: str) -> str:
    return canonical_instruction(goal_of("pick_place", (f"{color} block",)))


@dataclass(frozen=True)
class TabletopTask:
    """A tabletop task instance: the named blocks (colours), the instruction and the goal."""

    name: str
    colors: tuple[str, ...]
    instruction: str

    @property
    def time_limit_s(self) -> float:
        return TIME_LIMIT_S

    @property
    def goal(self) -> str:
        if self.name == "pick_place":
            return f"the {self.colors[0]} block is in the fixture"
        tower = ", ".join(f"the {a} block on the {b} block" for b, a in zip(self.colors, self.colors[1:]))
        return f"the {self.colors[0]} block on the table, {tower}"

    def satisfied(self, evaluate: Evaluate) -> bool:
        blocks = [f"{c} block" for c in self.colors]
        if self.name == "pick_place":
            return evaluate(Predicate("in", (blocks[0], "fixture")))
        return evaluate(Predicate("on", (blocks[0], "table"))) and all(
            evaluate(Predicate("on", (upper, lower))) for lower, upper in zip(blocks, blocks[1:])
        )


def parse_instruction(task: str, instruction: str) -> list[str]:
    """Instruction → block colours (the shared parser of goals); raises :class:`SceneError` on field 'instruction'."""
    try:
        goal = parse_goal(instruction)
    except GoalError as exc:
        raise SceneError("instruction", exc.reason) from None
    if goal.family != task:
        raise SceneError("instruction", f"the instruction asks for {goal.family}, not {task}")
    if goal.target != goal_of(task, goal.objects).target or not all(o.endswith(" block") for o in goal.objects):
        raise SceneError(
            "instruction",
            f"{task} puts blocks in the fixture: {canonical_instruction(goal_of(task, ('red block',)))!r}",
        )
    return [o.removesuffix(" block") for o in goal.objects]


def make_task(
    spec: TaskSpec, palette: dict[str, tuple[float, float, float]], rng: np.random.Generator, seen: list[str]
) -> TabletopTask:
    """Task from the spec: params, else the instruction, else colours drawn from the seed.

    ``palette`` is every colour the scene can render; ``seen`` the set drawn from when the spec
    names none. When both instruction and params are given they must agree.
    """
    params = spec.params
    if spec.task == "pick_place":
        named = [params.block] if params.block else None
        field = "params.block"
    else:
        named = list(params.blocks) if params.blocks else None
        field = "params.blocks"
    from_text = parse_instruction(spec.task, spec.instruction) if spec.instruction else None
    if named is not None and from_text is not None and [c.lower() for c in named] != from_text:
        raise SceneError("instruction", f"the instruction names {from_text} but {field} says {named}")
    colors = [c.strip().lower() for c in (named or from_text or [])]
    if not colors:
        k = 1 if spec.task == "pick_place" else 3
        colors = [str(c) for c in rng.choice(seen, size=k, replace=False)]
        field = "params"
    for c in colors:
        if c not in palette:
            raise SceneError(
                field if named else "instruction", f"unknown block colour {c!r}; colours: {', '.join(palette)}"
            )
    if len(set(colors)) != len(colors):
        raise SceneError(field if named else "instruction", f"a block colour is named twice: {colors}")
    if spec.task == "stack_in_order" and not 2 <= len(colors) <= 4:
        raise SceneError(field if named else "instruction", f"stack_in_order takes 2 to 4 blocks, got {len(colors)}")
    instruction = spec.instruction or (
        pick_place_instruction(colors[0]) if spec.task == "pick_place" else stack_instruction(colors)
    )
    return TabletopTask(spec.task, tuple(colors), instruction)
