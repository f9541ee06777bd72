"""The tabletop's scripted expert (paper 5.1): the next skill for a task from the ground-truth state.

Reusable beside the API (the demo, the benchmark, collecting labelled detector frames): it reads
only a :class:`schemas.sim.StateResponse` and the session's task, so it works the same on a
:class:`services.sim.session.Session` in process and over HTTP. It recovers from disturbances:
a dropped block is picked again, a collapsed stack is rebuilt from the first wrong level, a
block in the way is put on the table. Its steps carry no constraints: it chooses every skill
afresh from the state, so it needs no monitor to notice a drop.
"""

from collections.abc import Iterable

from schemas.sim import PredicateValue, StateResponse
from services.sim.experts.base import Step

TABLE = "table"
FIXTURE = "fixture"


class Truth:
    """Predicate look-ups over a state's ground truth."""

    def __init__(self, predicates: Iterable[PredicateValue]) -> None:
        self._true = {(p.name, tuple(p.args)) for p in predicates if p.value}

    def holds(self, name: str, *args: str) -> bool:
        return (name, args) in self._true

    def on_top_of(self, block: str) -> str | None:
        """The block resting on ``block``, if any."""
        for name, args in self._true:
            if name == "on" and len(args) == 2 and args[1] == block:
                return args[0]
        return None


def block_names(colors_or_names: list[str]) -> list[str]:
    """'red' or 'red block' → 'red block'."""
    return [c if c.endswith(" block") else f"{c} block" for c in colors_or_names]


def task_blocks(task: str, instruction: str) -> list[str]:
    """The blocks a tabletop instruction names, bottom first ('Stack blocks in the order of ...')."""
    from services.sim.tasks.tabletop import parse_instruction

    return block_names(parse_instruction(task, instruction))


class TabletopExpert:
    """:func:`next_skill` behind the :class:`services.sim.experts.base.Expert` interface."""

    constrained = False

    def __init__(self, task: str, blocks: list[str]) -> None:
        self.task = task
        self.blocks = blocks

    def next_step(self, state: StateResponse) -> Step | None:
        skill = next_skill(self.task, self.blocks, state)
        return Step(skill) if skill is not None else None

    def observe(self, skill: str, end_state: str) -> None:
        """Nothing to remember: every choice comes from the state."""


def next_skill(task: str, blocks: list[str], state: StateResponse) -> str | None:
    """The expert's next skill string, or None when the goal holds.

    ``blocks``: the task's named blocks ('red block' or 'red'), bottom first for stack_in_order.
    """
    if state.goal_satisfied:
        return None
    truth = Truth(state.predicates)
    names = block_names(blocks)
    if task == "pick_place":
        return _pick_place(names[0], state.held, truth)
    if task == "stack_in_order":
        return _stack(names, state.held, truth)
    raise ValueError(f"the expert knows no task {task!r}")


def _pick_place(block: str, held: str | None, truth: Truth) -> str:
    if held == block:
        return f"Place the {block} in the {FIXTURE}"
    if held is not None:
        return f"Place the {held} on the {TABLE}"
    above = truth.on_top_of(block)
    if above is not None:
        return f"Pick the {above}"
    return f"Pick the {block}"


def _correct_levels(tower: list[str], truth: Truth) -> int:
    """How many blocks from the bottom already stand where the goal wants them."""
    if not truth.holds("on", tower[0], TABLE):
        return 0
    levels = 1
    while levels < len(tower) and truth.holds("on", tower[levels], tower[levels - 1]):
        levels += 1
    return levels


def _stack(tower: list[str], held: str | None, truth: Truth) -> str:
    levels = _correct_levels(tower, truth)
    if held is not None:
        if held in tower and tower.index(held) == levels and levels > 0:
            return f"Place the {held} on the {tower[levels - 1]}"
        return f"Place the {held} on the {TABLE}"
    if levels > 0:
        intruder = truth.on_top_of(tower[levels - 1])
        if intruder is not None and (levels == len(tower) or intruder != tower[levels]):
            return f"Pick the {_top_of(intruder, truth)}"
    wanted = tower[levels]
    above = truth.on_top_of(wanted)
    if above is not None:
        return f"Pick the {_top_of(above, truth)}"
    return f"Pick the {wanted}"


def _top_of(block: str, truth: Truth) -> str:
    seen = {block}
    while (above := truth.on_top_of(block)) is not None and above not in seen:
        seen.add(above)
        block = above
    return block
